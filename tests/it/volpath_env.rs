//! The environment light: a lat-long map's orientation as the camera sees
//! it (Mitsuba's layout, `rotate`), a diffuse floor lit by it against the
//! closed form, its errors, and volpath's determinism across threads and
//! crops.

use std::path::Path;

use crate::support::*;
use murk::error::Error;
use murk::import::scene_file::parse_scene;
use murk::render::{render, Prepared, RenderSettings};

use crate::support::{trial, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(the_camera_sees_the_map_in_mitsubas_layout),
        trial!(a_diffuse_floor_under_the_sky_matches_the_closed_form),
        trial!(bad_environments_are_errors_naming_the_field),
        trial!(volpath_is_bit_identical_across_threads_and_crops),
    ]
}

/// A 15×7 map, each texel's colour naming its column and row (odd sizes put
/// texel centres on the axes).
fn write_map(path: &Path) {
    exr::prelude::write_rgb_file(path, 15, 7, |x, y| (x as f32 / 15.0, y as f32 / 7.0, 0.25))
        .unwrap();
}

fn camera_scene(map: &Path, rotate: &str) -> String {
    format!(
        r#"
[camera]
from = [0, 0, 0]
to = [0, 0, 1]
fov = 1
handedness = "right"
[film]
width = 1
height = 1
[integrator]
kind = "volpath"
[[light]]
kind = "environment"
map = "{}"
{rotate}
"#,
        map.display()
    )
}

fn the_camera_sees_the_map_in_mitsubas_layout() {
    let dir = tempfile::tempdir().unwrap();
    let map = dir.path().join("sky.exr");
    write_map(&map);
    let centre = |rotate: &str| {
        let f = render_scene(&scene(&camera_scene(&map, rotate)), 1, 0, None);
        f.pixels[0].beauty
    };
    // Looking down +Z: u = ½ (column 7), v = ½ (row 3).
    let c = centre("");
    assert!(
        (c.x - 7.0 / 15.0).abs() < 1e-6 && (c.y - 3.0 / 7.0).abs() < 1e-6,
        "{c}"
    );
    // Rotating the map 90° about +Y brings what looked along −X (u = ¾,
    // column 11) to +Z.
    let c = centre("rotate = [0, 90, 0]");
    assert!(
        (c.x - 11.0 / 15.0).abs() < 1e-6 && (c.y - 3.0 / 7.0).abs() < 1e-6,
        "{c}"
    );
    // 90° about +X turns the map's up (+Y, row 0) to +Z.
    let c = centre("rotate = [90, 0, 0]");
    assert!(c.y.abs() < 1e-6, "{c}");
}

fn a_diffuse_floor_under_the_sky_matches_the_closed_form() {
    // A Lambertian floor of albedo ρ under an environment of radiance L above
    // and 0 below reflects ρ·L (irradiance π·L, radiance ρ/π × it), with the
    // map sampled by luminance and MIS against cosine sampling.
    let dir = tempfile::tempdir().unwrap();
    let map = dir.path().join("half.exr");
    let (w, h) = (32usize, 16usize);
    exr::prelude::write_rgb_file(&map, w, h, |_, y| {
        if y < h / 2 {
            (1.0, 0.8, 0.6)
        } else {
            (0.0, 0.0, 0.0)
        }
    })
    .unwrap();
    let floor = dir.path().join("floor.obj");
    std::fs::write(
        &floor,
        "v -50 0 -50\nv 50 0 -50\nv 50 0 50\nv -50 0 50\nvn 0 1 0\nf 1//1 3//1 2//1\nf 1//1 4//1 3//1\n",
    )
    .unwrap();
    let text = format!(
        r#"
[camera]
from = [0, 1, -1]
to = [0, 0, 0]
fov = 5
[film]
width = 2
height = 2
[integrator]
kind = "volpath"
max_depth = 1
[[light]]
kind = "environment"
map = "{}"
[[mesh]]
file = "{}"
material = {{ kind = "diffuse", color = [0.5, 0.5, 0.5] }}
"#,
        map.display(),
        floor.display()
    );
    let s = parse_scene(&text, &dir.path().join("s.toml"), dir.path()).unwrap();
    let f = render_scene(&s, 4096, 1, None);
    let mean = f.pixels.iter().map(|p| p.surface).sum::<glam::Vec3A>() / 4.0;
    let want = glam::Vec3A::new(0.5, 0.4, 0.3);
    let rel = ((mean - want) / want).abs().max_element();
    assert!(rel < 0.01, "{mean} vs {want}");
}

fn load_err(text: &str) -> String {
    match parse_scene(text, Path::new("bad.toml"), Path::new("/nonexistent-dir")) {
        Err(e @ (Error::Invalid { .. } | Error::Io { .. })) => e.to_string(),
        other => panic!("expected an error, got {other:?}"),
    }
}

const BASE: &str = "[camera]\nfrom = [0, 0, -3]\nto = [0, 0, 0]\n[film]\nwidth = 4\nheight = 4\n[integrator]\nkind = \"volpath\"\n";

fn bad_environments_are_errors_naming_the_field() {
    let e = load_err(&format!("{BASE}[[light]]\nkind = \"environment\"\n"));
    assert!(e.contains("light[0].radiance"), "{e}");
    let e = load_err(&format!(
        "{BASE}[[light]]\nkind = \"environment\"\nradiance = [1, 1, 1]\nmap = \"sky.exr\"\n"
    ));
    assert!(e.contains("light[0].map") && e.contains("not both"), "{e}");
    let e = load_err(&format!(
        "{BASE}[[light]]\nkind = \"environment\"\nradiance = [1, -1, 1]\n"
    ));
    assert!(e.contains("light[0].radiance"), "{e}");
    let e = load_err(&format!(
        "{BASE}[[light]]\nkind = \"environment\"\nmap = \"sky.exr\"\n"
    ));
    assert!(e.contains("sky.exr"), "{e}");
    // BASE ends inside [integrator].
    let e = load_err(&format!("{BASE}max_depth = 99999999\n"));
    assert!(e.contains("integrator.max_depth"), "{e}");
    // A map with a NaN texel names the file, the key and the pixel.
    let dir = tempfile::tempdir().unwrap();
    let map = dir.path().join("nan.exr");
    exr::prelude::write_rgb_file(&map, 4, 2, |x, y| {
        if (x, y) == (2, 1) {
            (f32::NAN, 0.0, 0.0)
        } else {
            (1.0, 1.0, 1.0)
        }
    })
    .unwrap();
    let e = load_err(&format!(
        "{BASE}[[light]]\nkind = \"environment\"\nmap = \"{}\"\n",
        map.display()
    ));
    assert!(
        e.contains("nan.exr") && e.contains("light[0].map") && e.contains("(2, 1)"),
        "{e}"
    );
}

fn volpath_is_bit_identical_across_threads_and_crops() {
    let dir = tempfile::tempdir().unwrap();
    let map = dir.path().join("sky.exr");
    write_map(&map);
    let text = format!(
        r#"
[camera]
from = [0, 0.4, -3]
to = [0, 0, 0]
[film]
width = 20
height = 16
[integrator]
kind = "volpath"
[[light]]
kind = "environment"
map = "{}"
[[light]]
kind = "point"
position = [1, 2, -1]
intensity = [3, 3, 3]
[[volume]]
kind = "exponential"
min = [-1, -1, -1]
max = [1, 1, 1]
a = 2.0
b = 1.5
sigma_a = [0.1, 0.2, 0.3]
sigma_s = [1.0, 1.5, 2.5]
phase = {{ kind = "hg", g = 0.5 }}
[[volume]]
kind = "homogeneous"
min = [-0.5, -1.5, -0.5]
max = [0.5, -0.5, 0.5]
sigma_a = [0.5, 0.5, 0.5]
sigma_s = [0.5, 0.5, 0.5]
le = [0.2, 0.1, 0.0]
"#,
        map.display()
    );
    let s = parse_scene(&text, &dir.path().join("s.toml"), dir.path()).unwrap();
    let prep = Prepared::new(&s).unwrap();
    let run = |threads: usize, crop: Option<[f32; 4]>| {
        in_pool(threads, || {
            let rs = RenderSettings {
                spp: 4,
                seed: 9,
                crop,
                window: None,
            };
            render(&prep, &rs, &|_, _| {}).unwrap().0
        })
    };
    let one = run(1, None);
    let two = run(2, None);
    let crop = run(2, Some([0.25, 0.75, 0.5, 1.0]));
    for (a, b) in one.pixels.iter().zip(&two.pixels) {
        assert_eq!(a.beauty.to_array(), b.beauty.to_array());
        assert_eq!(a.multiple_scatter.to_array(), b.multiple_scatter.to_array());
    }
    for y in crop.y0..crop.y1 {
        for x in crop.x0..crop.x1 {
            assert_eq!(
                crop.get(x, y).beauty.to_array(),
                one.get(x, y).beauty.to_array()
            );
        }
    }
    assert!(one
        .pixels
        .iter()
        .any(|p| p.emission.x > 0.0 && p.multiple_scatter.z > 0.0));
}
