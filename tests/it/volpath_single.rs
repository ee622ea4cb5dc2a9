//! volpath's `single_scatter` (light scattered once, found by delta
//! tracking and ratio-tracked shadow rays) equals the `single` integrator's
//! (pbrt-v2's ray march) on the lit smoke golden scene, within noise; and
//! the AOVs of a volpath render add up to its beauty.

use std::path::Path;

use crate::support::*;
use murk::film::Film;
use murk::import::scene_file::load_scene;
use murk::scene::IntegratorKind;

use crate::support::{trial, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(single_scatter_matches_the_single_integrator),
        trial!(aovs_sum_to_the_beauty_and_depth_adds_light),
        trial!(emission_follows_the_closed_form),
        trial!(volpath_z_is_planar_like_single),
    ]
}

fn smoke(kind: IntegratorKind, max_depth: u32) -> murk::scene::Scene {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/scenes/golden_smoke.toml");
    let mut s = load_scene(&p).unwrap();
    s.integrator.kind = kind;
    s.integrator.max_depth = max_depth;
    // A finer march keeps the reference's step error well below the noise.
    s.integrator.step = Some(0.02);
    s.film.width = 16;
    s.film.height = 16;
    s
}

fn channel(f: &Film, get: impl Fn(&murk::film::AovSample) -> glam::Vec3A) -> Vec<f64> {
    f.pixels.iter().map(|p| get(p).y as f64).collect()
}

fn rel_rmse(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len() as f64;
    let m = a.iter().sum::<f64>() / n;
    (a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>() / n).sqrt() / m
}

fn single_scatter_matches_the_single_integrator() {
    let ss = |f: &Film| channel(f, |p| p.single_scatter);
    let reference = [1, 4].map(|seed| {
        ss(&render_scene(
            &smoke(IntegratorKind::Single, 128),
            128,
            seed,
            None,
        ))
    });
    let vp = [2, 3].map(|seed| {
        ss(&render_scene(
            &smoke(IntegratorKind::Volpath, 1),
            512,
            seed,
            None,
        ))
    });
    // Each image's own noise, from two seeds: rel-RMSE(seed a, seed b)/√2.
    let noise_ref = rel_rmse(&reference[0], &reference[1]) / 2f64.sqrt();
    let noise_vp = rel_rmse(&vp[0], &vp[1]) / 2f64.sqrt();
    let expected = (noise_ref * noise_ref + noise_vp * noise_vp).sqrt();
    let got = rel_rmse(&reference[0], &vp[0]);
    eprintln!("noise: single {noise_ref:.4}, volpath {noise_vp:.4}");
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let (ma, mb) = (
        0.5 * (mean(&reference[0]) + mean(&reference[1])),
        0.5 * (mean(&vp[0]) + mean(&vp[1])),
    );
    eprintln!(
        "single_scatter mean: single {ma:.5}, volpath {mb:.5} ({:+.2} %); rel-RMSE {:.2} % against {:.2} % of noise",
        (mb / ma - 1.0) * 100.0,
        got * 100.0,
        expected * 100.0
    );
    // A bias adds to the noise in quadrature: 25 % headroom catches one of
    // about 0.75 × the noise per pixel.
    assert!(
        got < 1.25 * expected,
        "rel-RMSE {got} against noise {expected}"
    );
    // The image means agree within 1 % (their noise is ~0.2 %).
    assert!((mb / ma - 1.0).abs() < 0.01, "means {ma} vs {mb}");
    // max_depth = 1 leaves nothing for multiple_scatter.
    let deep = render_scene(&smoke(IntegratorKind::Volpath, 1), 4, 2, None);
    assert!(deep
        .pixels
        .iter()
        .all(|p| p.multiple_scatter == glam::Vec3A::ZERO));
}

fn aovs_sum_to_the_beauty_and_depth_adds_light() {
    let one = render_scene(&smoke(IntegratorKind::Volpath, 1), 16, 3, None);
    let deep = render_scene(&smoke(IntegratorKind::Volpath, 128), 16, 3, None);
    for f in [&one, &deep] {
        for p in &f.pixels {
            let bg = p.transmittance * glam::Vec3A::new(0.01, 0.01, 0.015);
            let sum = p.emission + p.single_scatter + p.multiple_scatter + p.surface + bg;
            assert!((sum - p.beauty).abs().max_element() <= 1e-5 * (1.0 + p.beauty.max_element()));
        }
    }
    let total =
        |f: &Film, g: &dyn Fn(&murk::film::AovSample) -> f32| f.pixels.iter().map(g).sum::<f32>();
    // The same seed: the first bounce is the same, the deeper ones add light.
    let s1 = total(&one, &|p| p.single_scatter.y);
    let s2 = total(&deep, &|p| p.single_scatter.y);
    assert!((s1 - s2).abs() <= 1e-3 * s1, "{s1} vs {s2}");
    assert!(total(&deep, &|p| p.multiple_scatter.y) > 0.2 * s1);
}

fn emission_follows_the_closed_form() {
    // One ray through the centre of a unit-thick glowing slab: absorbing
    // (Lve·(1 − e^(−σt·d))/σt), and non-absorbing (σt = 0: Lve·d, found by
    // the floor rate's null collisions).
    for (sigma_a, want) in [
        (1.5f32, 0.8 * (1.0 - (-1.5f32 * 2.0).exp()) / 1.5),
        (0.0, 0.8 * 2.0),
    ] {
        let toml = format!(
            r#"
[camera]
from = [0, 0, -5]
to = [0, 0, 0]
fov = 1
[film]
width = 1
height = 1
[integrator]
kind = "volpath"
step = 0.1
[[volume]]
kind = "homogeneous"
min = [-1, -1, -1]
max = [1, 1, 1]
sigma_a = [{sigma_a}, {sigma_a}, {sigma_a}]
le = [0.8, 0.8, 0.8]
"#
        );
        let f = render_scene(&scene(&toml), 20_000, 4, None);
        let got = f.pixels[0].emission.y;
        assert!(
            (got - want).abs() < 0.02 * want,
            "σa {sigma_a}: {got} vs {want}"
        );
        assert_eq!(f.pixels[0].beauty, f.pixels[0].emission);
    }
}

/// volpath's Z is the planar depth along the view axis, as the single and
/// emission integrators write it (OpenEXR's Z, what a compositor's ZDefocus
/// and deep merge expect), not the distance along the ray.
fn volpath_z_is_planar_like_single() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/scenes/golden_fog_shadow.toml");
    let mut s = load_scene(&p).unwrap();
    s.film.width = 24;
    s.film.height = 24;
    let single = render_scene(&s, 1, 3, None);
    s.integrator.kind = IntegratorKind::Volpath;
    let volpath = render_scene(&s, 1, 3, None);
    let hits: Vec<(f32, f32)> = single
        .pixels
        .iter()
        .zip(&volpath.pixels)
        .filter(|(a, _)| a.z.is_finite())
        .map(|(a, b)| (a.z, b.z))
        .collect();
    assert!(hits.len() > 20, "the sphere covers pixels: {}", hits.len());
    for (a, b) in hits {
        assert!((a - b).abs() <= 1e-5 * a, "single Z {a}, volpath Z {b}");
    }
}
