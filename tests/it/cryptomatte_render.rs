//! Cryptomatte from the renderer (docs/user/outputs.md#cryptomatte): two boxes and two volumes
//! under an orthographic camera, decoded by the independent decoder
//! (tools/peers/cryptomatte_check.py: OpenEXR's bindings, PyPI mmh3, the
//! specification's conversion). Each object's matte has a closed form over
//! every region: a box in the clear is 1, a box behind fog T = e^(−σt·L),
//! the fog 1 − T, and two volumes along a ray share 1 − T by their optical
//! depths.
//!
//! The camera is offset by half a pixel, so every edge runs through pixel
//! centres and each pixel quarter lies wholly in one region. At 4 spp the
//! default sampler puts one pixel sample in each quarter (its positions
//! stratify every elementary interval: docs/user/sampling.md), and all
//! rays are parallel and cross the same lengths, so a pixel's coverage
//! estimate has no variance at all: it is the mean of its quarters' closed
//! forms, 0, ¼, ½, ¾ or 1 of each, exactly. The tolerance is float
//! rounding (1e-5, against the 1/spp = 0.25 an unstratified estimate would
//! need); an edge moved by a tenth of a pixel moves samples across it.

use std::path::Path;
use std::process::Command;

use crate::support::{self, trial, Peer, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![trial!(
        rendered_mattes_equal_the_known_coverage,
        OpenExr,
        Mmh3
    )]
}

const W: u32 = 32;
const SPP: u32 = 4;
/// Orthographic half-extent: pixels are 0.125 wide, every edge below lies
/// on a pixel boundary of the centred view.
const MAG: f64 = 2.0;
/// The view's shift (x right, y up): half a pixel, so edges run through
/// pixel centres.
const SHIFT: f64 = MAG / W as f64;

/// An axis-aligned box as OBJ (outward faces) using material `mtl`.
fn box_obj(name: &str, mtl: &str, lo: [f32; 3], hi: [f32; 3]) -> String {
    let mut s = format!("mtllib boxes.mtl\no {name}\nusemtl {mtl}\n");
    for i in 0..8 {
        let p = |k: usize| if i >> k & 1 == 1 { hi[k] } else { lo[k] };
        s += &format!("v {} {} {}\n", p(0), p(1), p(2));
    }
    for f in [
        [1, 3, 4, 2],
        [5, 6, 8, 7],
        [1, 2, 6, 5],
        [3, 7, 8, 4],
        [1, 5, 7, 3],
        [2, 4, 8, 6],
    ] {
        s += &format!("f {} {} {} {}\n", f[0], f[1], f[2], f[3]);
    }
    s
}

/// The closed-form coverages of the objects seen at (cx, cy).
fn coverage(cx: f64, cy: f64) -> [f64; 4] {
    let inside = |a: f64, b: f64, v: f64| v > a && v < b;
    let box_a = inside(-1.75, -0.25, cx) && inside(-1.75, -0.25, cy);
    let box_b = inside(0.25, 1.75, cx) && inside(-1.75, -0.25, cy);
    let fog = inside(0.0, 2.0, cx) && inside(-2.0, 2.0, cy);
    let mist = fog && inside(1.0, 2.0, cy);
    let (tau_fog, tau_mist) = (0.5 * fog as u8 as f64, 1.0 * mist as u8 as f64);
    let tau = tau_fog + tau_mist;
    let t = (-tau).exp();
    let share = |x: f64| if tau > 0.0 { (1.0 - t) * x / tau } else { 0.0 };
    [
        box_a as u8 as f64,
        if box_b { t } else { 0.0 },
        share(tau_fog),
        share(tau_mist),
    ]
}

/// The coverages at pixel (x, y)'s centre.
fn expected_whole(x: u32, y: u32) -> [f64; 4] {
    let px = 2.0 * MAG / W as f64;
    coverage(
        SHIFT - MAG + (x as f64 + 0.5) * px,
        SHIFT + MAG - (y as f64 + 0.5) * px,
    )
}

/// Pixel (x, y)'s coverages: the mean over its four quarters, one sample each.
fn expected(x: u32, y: u32) -> [f64; 4] {
    let px = 2.0 * MAG / W as f64;
    let (cx, cy) = (
        SHIFT - MAG + (x as f64 + 0.5) * px,
        SHIFT + MAG - (y as f64 + 0.5) * px,
    );
    let mut e = [0.0; 4];
    for (dx, dy) in [(-1.0, -1.0), (-1.0, 1.0), (1.0, -1.0), (1.0, 1.0)] {
        let c = coverage(cx + dx * px / 4.0, cy + dy * px / 4.0);
        for k in 0..4 {
            e[k] += c[k] / 4.0;
        }
    }
    e
}

fn rendered_mattes_equal_the_known_coverage() {
    let py = support::need(Peer::OpenExr);
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(
        d.join("boxes.mtl"),
        "newmtl red\nKd 0.8 0.1 0.1\nnewmtl blue\nKd 0.1 0.1 0.8\n",
    )
    .unwrap();
    let a = box_obj("a", "red", [-1.75, -1.75, -1.0], [-0.25, -0.25, 0.0]);
    let b = box_obj("b", "blue", [0.25, -1.75, -1.0], [1.75, -0.25, 0.0]);
    std::fs::write(d.join("a.obj"), a).unwrap();
    std::fs::write(d.join("b.obj"), b).unwrap();
    let toml = format!(
        r#"
[camera]
from = [{SHIFT}, {SHIFT}, 10.0]
to = [{SHIFT}, {SHIFT}, 0.0]
projection = "orthographic"
ymag = {MAG}

[film]
width = {W}
height = {W}
spp = {SPP}

[integrator]
kind = "single"
step = 0.1

[[volume]]
kind = "homogeneous"
name = "fog"
min = [0.0, -2.0, 0.5]
max = [2.0, 2.0, 1.5]
sigma_a = [0.2, 0.2, 0.2]
sigma_s = [0.3, 0.3, 0.3]

[[volume]]
kind = "homogeneous"
name = "mist"
min = [0.0, 1.0, 2.0]
max = [2.0, 2.0, 3.0]
sigma_a = [1.0, 1.0, 1.0]

[[mesh]]
file = "a.obj"
name = "boxA"

[[mesh]]
file = "b.obj"
name = "boxB"

[[light]]
kind = "distant"
direction = [0.2, -0.3, -1.0]
L = [2.0, 2.0, 2.0]
"#
    );
    let scene = d.join("s.toml");
    std::fs::write(&scene, toml).unwrap();
    let out = d.join("crypto.exr");
    let (code, _, err) = support::run_murk(&[
        "render",
        scene.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--cryptomatte",
    ]);
    assert_eq!(code, 0, "{err}");
    let mut mattes = vec![Vec::new(); 4];
    let (mut covered, mut partly) = ([0usize; 4], [0usize; 4]);
    for y in 0..W {
        for x in 0..W {
            let e = expected(x, y);
            let whole = expected_whole(x, y);
            for (k, m) in mattes.iter_mut().enumerate() {
                covered[k] += (e[k] > 0.0) as usize;
                partly[k] += (e[k] > 0.0 && e[k] != whole[k]) as usize;
                m.push(serde_json::json!(e[k]));
            }
        }
    }
    // Every object covers pixels wholly and at its edges.
    assert!(
        covered.iter().all(|&n| n >= 8) && partly.iter().all(|&n| n >= 8),
        "covered {covered:?}, at edges {partly:?}"
    );
    let [ma, mb, mf, mm] = [0, 1, 2, 3].map(|k| mattes[k].clone());
    let want = serde_json::json!({
        "hashes": {},
        "tolerance": 1e-5,
        "layers": {
            "CryptoObject": {
                "names": ["boxA", "boxB", "fog", "mist"],
                "mattes": {"boxA": ma, "boxB": mb, "fog": mf, "mist": mm},
            },
            // A volume is its own material; the boxes' come from the .mtl.
            "CryptoMaterial": {
                "names": ["blue", "fog", "mist", "red"],
                "mattes": {"red": ma, "blue": mb, "fog": mf, "mist": mm},
            },
        },
    });
    let json = d.join("want.json");
    std::fs::write(&json, want.to_string()).unwrap();
    let tool = Path::new(env!("CARGO_MANIFEST_DIR")).join("tools/peers/cryptomatte_check.py");
    let o = Command::new(&py)
        .arg(tool)
        .arg(&out)
        .arg(&json)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "decoder disagrees:\n{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}
