//! Pipeline conventions (docs/dev/conventions.md#handedness-and-camera): a right-handed glTF renders as authored
//! (through `murk render x.gltf` and through a scene file without
//! `[camera]`), the EXR header's camera space matches the image, the
//! orthographic camera and planar Z against closed forms, exposure, and the
//! `render` success line.

use std::path::Path;

use glam::{Vec3, Vec3A};
use murk::import::scene_file::parse_scene;
use murk::output::exr_read::{read_exr, ExrImage};
use serde_json::json;

use crate::support::{self, s, trial, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(right_handed_gltf_sphere_on_minus_x_lands_on_the_image_left),
        trial!(scene_without_a_camera_needs_a_gltf_camera),
        trial!(orthographic_view_of_a_slab_has_one_transmittance),
        trial!(planar_z_of_a_tilted_plane_matches_its_closed_form),
        trial!(exposure_scales_radiance_layers_only),
        trial!(handedness_left_lines_up_with_pbrt_v2, Shared),
    ]
}

fn murk(args: &[&str]) -> (i32, String) {
    let (code, _, err) = support::run_murk(args);
    (code, err)
}

/// The mean raster x of the covered pixels (alpha = 1) of a film or EXR.
fn coverage_x(alpha: &[f32], width: usize) -> f32 {
    let (mut sum, mut n) = (0.0, 0.0);
    for (i, a) in alpha.iter().enumerate() {
        if *a > 0.5 {
            sum += (i % width) as f32 + 0.5;
            n += 1.0;
        }
    }
    assert!(n > 0.0, "nothing covered");
    sum / n
}

/// worldToCamera from the header (Imath's row-vector layout, file order).
fn world_to_camera(img: &ExrImage) -> glam::Mat4 {
    let v: Vec<f32> = img.attributes["worldToCamera"]
        .split(' ')
        .map(|x| x.parse().unwrap())
        .collect();
    // Row-vector p·M is the column-vector Mᵀ·p: the file's rows are glam's columns.
    glam::Mat4::from_cols_array(&v.try_into().unwrap())
}

const SPHERE: [f32; 3] = [-0.6, 0.0, 0.0];

fn right_handed_gltf_sphere_on_minus_x_lands_on_the_image_left() {
    let dir = tempfile::tempdir().unwrap();
    let g = support::gltf::sphere_scene(dir.path(), "s.gltf", SPHERE, 0.3, None, json!({}));
    // 1. Direct render of the glTF, its camera as authored.
    let out = dir.path().join("d.exr");
    let size = ["--width", "48", "--height", "32", "--spp", "1"];
    let render =
        |extra: &[&str]| murk(&[&["render", s(&g), "-o", s(&out)], &size[..], extra].concat());
    let (code, err) = render(&[]);
    assert_eq!(code, 0, "{err}");
    // One success line and nothing else (no warnings for this file).
    let lines: Vec<&str> = err
        .lines()
        .filter(|l| !l.starts_with("progress: "))
        .collect();
    assert_eq!(lines.len(), 1, "{err}");
    assert!(
        lines[0].starts_with("murk: wrote ") && lines[0].contains("d.exr: 48x32, 1 spp, "),
        "{err}"
    );
    let img = read_exr(&out).unwrap();
    assert_eq!(img.display, (48, 32));
    let x = coverage_x(img.channel("A").unwrap(), 48);
    assert!(x < 20.0, "sphere at raster x {x} of 48: not on the left");
    // The header's camera space: the sphere centre's x has its image side's sign.
    let c = world_to_camera(&img).transform_point3(Vec3::from(SPHERE));
    assert!(c.x < 0.0 && c.z > 0.0, "camera-space centre {c}");
    let w2n: Vec<f32> = img.attributes["worldToNDC"]
        .split(' ')
        .map(|x| x.parse().unwrap())
        .collect();
    let ndc =
        glam::Mat4::from_cols_array(&w2n.try_into().unwrap()).project_point3(Vec3::from(SPHERE));
    assert!(
        (ndc.x - x / 48.0).abs() < 0.02,
        "NDC x {} vs image {}",
        ndc.x,
        x / 48.0
    );

    // 2. The same through a scene file that leaves [camera] to the glTF.
    let toml = format!(
        "[film]\nwidth = 48\nheight = 32\nspp = 1\n[[mesh]]\nfile = {:?}\n",
        s(&g)
    );
    let scene = parse_scene(&toml, Path::new("scene.toml"), dir.path()).unwrap();
    let film = support::render_scene(&scene, 1, 0, None);
    let alpha: Vec<f32> = film.pixels.iter().map(|p| p.alpha).collect();
    let x2 = coverage_x(&alpha, 48);
    assert!((x2 - x).abs() < 0.5, "scene file {x2} vs direct {x}");

    // 3. --handedness left mirrors it: pbrt's LookAt puts it on the right.
    let (code, err) = render(&["--handedness", "left"]);
    assert_eq!(code, 0, "{err}");
    let img = read_exr(&out).unwrap();
    let xl = coverage_x(img.channel("A").unwrap(), 48);
    assert!(
        (xl - (48.0 - x)).abs() < 1.0,
        "left-handed {xl} vs mirrored {}",
        48.0 - x
    );
    let c = world_to_camera(&img).transform_point3(Vec3::from(SPHERE));
    assert!(c.x > 0.0, "left-handed camera-space centre {c}");
}

fn scene_without_a_camera_needs_a_gltf_camera() {
    let dir = tempfile::tempdir().unwrap();
    let obj = dir.path().join("t.obj");
    std::fs::write(&obj, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
    let toml = "[film]\nwidth = 8\nheight = 8\n[[mesh]]\nfile = \"t.obj\"\n";
    let e = parse_scene(toml, Path::new("scene.toml"), dir.path())
        .unwrap_err()
        .to_string();
    assert!(e.contains("scene.toml: camera: missing"), "{e}");
}

/// A homogeneous slab seen orthographically: every ray crosses the same
/// depth, so every pixel has Tr = e^(−σt·d); a perspective view does not.
fn orthographic_view_of_a_slab_has_one_transmittance() {
    let scene = |proj: &str| {
        support::scene(&format!(
            r#"
[camera]
from = [0, 0, -3]
to = [0, 0, 0]
{proj}
[film]
width = 16
height = 12
[integrator]
kind = "emission"
step = 0.1
[[volume]]
kind = "homogeneous"
min = [-5, -5, 0]
max = [5, 5, 1]
sigma_a = [0.7, 0.2, 1.5]
"#
        ))
    };
    let ortho = scene("projection = \"orthographic\"\nymag = 1.5");
    let film = support::render_scene(&ortho, 2, 0, None);
    for (c, s) in [0.7f32, 0.2, 1.5].iter().enumerate() {
        let want = (-s).exp();
        for p in &film.pixels {
            assert!(
                (p.transmittance[c] - want).abs() < 1e-5,
                "{} vs {want}",
                p.transmittance[c]
            );
        }
    }
    // The test can fail: perspective rays at the corners cross more slab.
    let film = support::render_scene(&scene("fov = 60"), 2, 0, None);
    let spread = film
        .pixels
        .iter()
        .map(|p| p.transmittance[0])
        .fold((1f32, 0f32), |(lo, hi), v| (lo.min(v), hi.max(v)));
    assert!(spread.1 - spread.0 > 0.01, "{spread:?}");
}

/// Z of a plane tilted about the vertical axis, z = 4 + x/2, seen from the
/// origin down +Z: a pixel's planar depth is z = 4/(1 − ½·dx/dz) of its
/// sample ray, monotone across the pixel, so the nearest-sample Z lies
/// between the values at its left and right edges.
fn planar_z_of_a_tilted_plane_matches_its_closed_form() {
    let dir = tempfile::tempdir().unwrap();
    let z = |x: f32| 4.0 + 0.5 * x;
    let obj = format!(
        "v -10 -10 {}\nv 10 -10 {}\nv 10 10 {}\nv -10 10 {}\nf 1 2 3\nf 1 3 4\n",
        z(-10.0),
        z(10.0),
        z(10.0),
        z(-10.0)
    );
    std::fs::write(dir.path().join("plane.obj"), obj).unwrap();
    let toml = r#"
[camera]
from = [0, 0, 0]
to = [0, 0, 1]
fov = 40
[film]
width = 24
height = 8
[[mesh]]
file = "plane.obj"
"#;
    let scene = parse_scene(toml, Path::new("scene.toml"), dir.path()).unwrap();
    let cam = murk::camera::Camera::new(&scene.camera, 24, 8);
    let film = support::render_scene(&scene, 4, 0, None);
    let depth = |rx: f32, ry: f32| {
        let d = cam.ray(rx, ry).d;
        4.0 / (1.0 - 0.5 * d.x / d.z)
    };
    let mut off_centre = 0.0f32;
    for y in 0..8u32 {
        for x in 0..24u32 {
            let zp = film.get(x, y).z;
            let (a, b) = (
                depth(x as f32, y as f32 + 0.5),
                depth(x as f32 + 1.0, y as f32 + 0.5),
            );
            let (lo, hi) = (a.min(b), a.max(b));
            assert!(
                zp >= lo - 1e-4 && zp <= hi + 1e-4,
                "pixel ({x}, {y}): Z {zp} not in [{lo}, {hi}]"
            );
            // The camera distance differs by 1/cos: far outside at the edges.
            let d = cam.ray(x as f32 + 0.5, y as f32 + 0.5).d;
            off_centre = off_centre.max(zp / d.dot(Vec3A::Z) - zp);
        }
    }
    assert!(off_centre > 0.5, "{off_centre}");
}

/// `--exposure -1` halves every radiance layer exactly and leaves
/// transmittance, alpha and Z alone; the header records it.
fn exposure_scales_radiance_layers_only() {
    let scene =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/scenes/golden_fog_shadow.toml");
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a.exr"), dir.path().join("b.exr"));
    let root = support::FIXTURES;
    let base = [
        "render",
        s(&scene),
        "--asset-root",
        root,
        "--spp",
        "2",
        "--crop",
        "0.3,0.7,0.3,0.7",
    ];
    let (code, err) = murk(&[&base[..], &["-o", s(&a)]].concat());
    assert_eq!(code, 0, "{err}");
    let (code, err) = murk(&[&base[..], &["-o", s(&b), "--exposure", "-1"]].concat());
    assert_eq!(code, 0, "{err}");
    let (a, b) = (read_exr(&a).unwrap(), read_exr(&b).unwrap());
    assert_eq!(a.attributes["murk:exposure"], "0");
    assert_eq!(b.attributes["murk:exposure"], "-1");
    let mut radiance = 0;
    for (name, va) in &a.channels {
        let vb = b.channel(name).unwrap();
        let k = match name.as_str() {
            "A" | "Z" => 1.0,
            n if n.starts_with("transmittance.") => 1.0,
            _ => {
                radiance += 1;
                0.5
            }
        };
        for (x, y) in va.iter().zip(vb) {
            assert_eq!(x * k, *y, "{name}");
        }
    }
    // beauty RGB, surface, single_scatter, emission.
    assert_eq!(radiance, 12);
    let (code, err) = murk(&[
        "render",
        s(&scene),
        "-o",
        "x.exr",
        "--exposure",
        "nan",
        "--asset-root",
        root,
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("exposure"), "{err}");
}

/// The shared benchmark scene against pbrt-v2's own 64-spp, half-step render
/// of it (`../shared/bench/smoke64_pbrt_v2_ref64_step01.exr`), measured as
/// benches/README.md states it: `--handedness left` (pbrt's LookAt) at the
/// default stratified sampler and shadow cache, 4 spp, the whole 256² image.
/// - Its mean over RGB is the reference's within 0.15 %: seeds 0–3 measure
///   +0.043 … +0.047 % (the half-step reference's own mean is known far
///   better than that: its 65 536 pixels average a 0.24 % per-pixel noise),
///   so the bound is three times the offset, and a 1 % change is 20 times it.
/// - Its rel-RMSE (RMSE over RGB divided by the reference's mean) is at most
///   0.36 %: the benchmark table's 0.344 %, with seeds 0–3 at 0.344–0.348 %;
///   the floor is the reference's own noise (≈ 0.24 %), so the margin is
///   4 % of the figure, and pbrt-v2's own 16-spp error, 0.49 %, fails it.
/// - The default right-handed camera gives the mirror image, far off.
fn handedness_left_lines_up_with_pbrt_v2() {
    let shared = support::shared_dir();
    let bench = shared.join("bench");
    let reference = read_exr(&bench.join("smoke64_pbrt_v2_ref64_step01.exr")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let rgb = |img: &ExrImage| -> Vec<f64> {
        let c: Vec<&[f32]> = ["R", "G", "B"]
            .iter()
            .map(|c| img.channel(c).unwrap())
            .collect();
        (0..c[0].len())
            .flat_map(|i| c.iter().map(move |ch| ch[i] as f64))
            .collect()
    };
    let want = rgb(&reference);
    let want_mean = want.iter().sum::<f64>() / want.len() as f64;
    // (mean / reference mean, rel-RMSE) of a render at `spp`.
    let measure = |h: &str, spp: &str| {
        let out = dir.path().join(format!("{h}.exr"));
        let (code, err) = murk(&[
            "render",
            s(&bench.join("smoke64.toml")),
            "-o",
            s(&out),
            "--spp",
            spp,
            "--handedness",
            h,
        ]);
        assert_eq!(code, 0, "{err}");
        let got = rgb(&read_exr(&out).unwrap());
        assert_eq!(got.len(), want.len());
        let n = got.len() as f64;
        let mean = got.iter().sum::<f64>() / n;
        let mse = got
            .iter()
            .zip(&want)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            / n;
        (mean / want_mean, mse.sqrt() / want_mean)
    };
    let (ratio, err) = measure("left", "4");
    eprintln!(
        "smoke64, 4 spp, left-handed: mean {:+.3} % from pbrt-v2's, rel-RMSE {:.3} %",
        (ratio - 1.0) * 100.0,
        err * 100.0
    );
    assert!((ratio - 1.0).abs() < 0.0015, "mean ratio {ratio}");
    assert!(err < 0.0036, "rel-RMSE {:.4} %", err * 100.0);
    let (_, mirrored) = measure("right", "1");
    assert!(
        mirrored > 10.0 * err,
        "right-handed rel-RMSE {mirrored}, left {err}"
    );
}
