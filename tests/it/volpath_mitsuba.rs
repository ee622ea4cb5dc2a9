//! The Mitsuba 3 peer (docs/user/volpath.md): a generated 32³ cloud under a point and a
//! distant light, rendered by murk's volpath and by Mitsuba 3's `volpath`
//! (scalar_rgb, the same grid as a Mitsuba .vol file, the same depth: a
//! Mitsuba max_depth of N + 1 is murk's N scattering events). The two
//! images agree within noise: rel-RMSE ≤ 2 %, mean within 1 %. The image is
//! tiny (4×4) so that tens of thousands of samples per pixel stay cheap;
//! its asymmetry catches a mirrored camera.

use std::path::Path;
use std::process::Command;

use crate::support::*;
use murk::output::exr_read::read_exr;

use crate::support::{trial, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![trial!(volpath_agrees_with_mitsuba3, Mitsuba)]
}

const N: usize = 32;
const MAX_DEPTH: u32 = 64;
const MURK_SPP: u32 = 80_000;
const MITSUBA_SPP: u32 = 40_000;

/// A lumpy ellipsoid, density in [0, 1], x fastest.
fn cloud() -> Vec<f32> {
    let c = |i: usize| (i as f32 + 0.5) / N as f32 * 2.0 - 1.0;
    let mut d = Vec::with_capacity(N * N * N);
    for z in 0..N {
        for y in 0..N {
            for x in 0..N {
                let (x, y, z) = (c(x), c(y), c(z));
                let r = ((x / 0.8).powi(2) + ((y + 0.1) / 0.6).powi(2) + (z / 0.75).powi(2)).sqrt();
                let v = (1.0 - r) * 3.0 + 0.4 * (5.0 * x + 2.0 * y).sin() * (4.0 * z - y).cos();
                d.push(v.clamp(0.0, 1.0));
            }
        }
    }
    d
}

const MITSUBA: &str = r#"
import sys
import mitsuba as mi
mi.set_variant("scalar_rgb")
spp, out, w, vol, depth = int(sys.argv[1]), sys.argv[2], int(sys.argv[3]), sys.argv[4], int(sys.argv[5])
T = mi.ScalarTransform4f
scene = mi.load_dict({
    "type": "scene",
    "integrator": {"type": "volpath", "max_depth": depth},
    "sensor": {
        "type": "perspective", "fov": 28, "fov_axis": "smaller",
        "to_world": T().look_at(origin=[0.3, 0.4, -3.5], target=[0, 0, 0], up=[0, 1, 0]),
        "film": {"type": "hdrfilm", "width": w, "height": w, "rfilter": {"type": "box"},
                 "pixel_format": "rgb"},
        "sampler": {"type": "independent", "sample_count": spp},
    },
    "cloud": {
        "type": "cube", "bsdf": {"type": "null"},
        "interior": {
            "type": "heterogeneous",
            "albedo": {"type": "rgb", "value": [0.9, 0.85, 0.8]},
            "sigma_t": {"type": "gridvolume", "filename": vol,
                        "to_world": T().translate([-1, -1, -1]).scale(2)},
            "scale": 8.0,
            "phase": {"type": "hg", "g": 0.3},
        },
    },
    "point": {"type": "point", "position": [1.5, 2.5, -4],
              "intensity": {"type": "rgb", "value": [40, 40, 40]}},
    "sun": {"type": "directional", "direction": [0.3, -0.5, 1],
            "irradiance": {"type": "rgb", "value": [1, 1, 1]}},
})
mi.Bitmap(mi.render(scene)).write(out)
"#;

fn scene_toml(raw: &Path, w: u32) -> String {
    // σt = 8 × density, albedo (0.9, 0.85, 0.8): σs = albedo·σt, σa = σt − σs.
    format!(
        r#"
[camera]
from = [0.3, 0.4, -3.5]
to = [0, 0, 0]
fov = 28
handedness = "right"
[film]
width = {w}
height = {w}
[integrator]
kind = "volpath"
max_depth = {MAX_DEPTH}
[[volume]]
kind = "grid"
min = [-1, -1, -1]
max = [1, 1, 1]
density = {{ raw = "{}", dims = [{N}, {N}, {N}] }}
sigma_a = [0.8, 1.2, 1.6]
sigma_s = [7.2, 6.8, 6.4]
phase = {{ kind = "hg", g = 0.3 }}
[[light]]
kind = "point"
position = [1.5, 2.5, -4]
intensity = [40, 40, 40]
[[light]]
kind = "distant"
direction = [0.3, -0.5, 1]
L = [1, 1, 1]
"#,
        raw.display()
    )
}

fn volpath_agrees_with_mitsuba3() {
    let py = need(Peer::Mitsuba);
    let dir = tempfile::tempdir().unwrap();
    let d = cloud();
    let raw = dir.path().join("cloud.raw");
    let vol = dir.path().join("cloud.vol");
    std::fs::write(
        &raw,
        d.iter().flat_map(|v| v.to_le_bytes()).collect::<Vec<u8>>(),
    )
    .unwrap();
    std::fs::write(&vol, mitsuba_vol(N, &d)).unwrap();
    let script = dir.path().join("mitsuba_cloud.py");
    std::fs::write(&script, MITSUBA).unwrap();
    let out = dir.path().join("mitsuba.exr");
    let w = 4u32;
    let st = Command::new(&py)
        .arg(&script)
        .args([
            MITSUBA_SPP.to_string(),
            out.display().to_string(),
            w.to_string(),
        ])
        .arg(&vol)
        .arg((MAX_DEPTH + 1).to_string())
        .status()
        .unwrap();
    assert!(st.success(), "mitsuba failed");
    let mi = read_exr(&out).unwrap();
    let film = render_scene(&scene(&scene_toml(&raw, w)), MURK_SPP, 1, None);
    let (ratio, rel_rmse) = beauty_against(&film, &mi);
    eprintln!(
        "murk / mitsuba mean {ratio:.4}, rel-RMSE {:.2} %",
        rel_rmse * 100.0
    );
    assert!((ratio - 1.0).abs() < 0.01, "means differ: {ratio}");
    assert!(rel_rmse < 0.02, "rel-RMSE {rel_rmse}");
}
