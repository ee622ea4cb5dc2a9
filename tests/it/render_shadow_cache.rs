//! The shadow-ray transmittance cache (`[integrator] shadow_cache`) against
//! exact shadow rays: the same image up to a small bias, surfaces still
//! shadowing exactly, and bit-identical renders at any thread count.

use crate::support::*;
use glam::Vec3A;
use murk::camera::Camera;
use murk::import::scene_file::parse_scene;
use murk::render::Prepared;

use crate::support::{trial, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(cached_shadows_follow_exact_shadow_rays),
        trial!(cached_renders_are_bit_identical_across_threads_and_crops),
        trial!(surfaces_still_shadow_a_cached_medium),
        trial!(render_stats_count_the_samples_and_the_cache),
    ]
}

/// A 24³ smooth blob written as a raw grid into `dir`.
pub(crate) fn blob_raw(dir: &std::path::Path) {
    let n = 24;
    let mut bytes = Vec::new();
    for z in 0..n {
        for y in 0..n {
            for x in 0..n {
                let p = [x, y, z].map(|v| (v as f32 + 0.5) / n as f32 * 2.0 - 1.0);
                let r = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
                let wob = 0.1 * (6.0 * p[0]).sin() * (5.0 * p[1]).cos();
                let d = (1.0 - (r + wob) / 0.85).clamp(0.0, 1.0);
                bytes.extend_from_slice(&d.to_le_bytes());
            }
        }
    }
    std::fs::write(dir.join("blob.raw"), bytes).unwrap();
}

fn blob_text(cache: bool) -> String {
    blob_text_at(cache, 64)
}

/// The blob under a point and a distant light, its film at `spp`.
pub(crate) fn blob_text_at(cache: bool, spp: u32) -> String {
    format!(
        r#"
[camera]
from = [0, 0.3, -4]
to = [0, 0, 0]
fov = 35
[film]
width = 32
height = 32
# The cache is weighed against the film's samples (shadow_cache::budget):
# at 64 spp it pays, as in the 64-spp renders below.
spp = {spp}
[integrator]
kind = "single"
step = 0.04
shadow_cache = {cache}
[[light]]
kind = "point"
position = [2, 2.5, -1.5]
intensity = [30, 30, 30]
[[light]]
kind = "distant"
direction = [-0.3, -1, 0.4]
L = [1, 0.8, 0.6]
[[volume]]
kind = "grid"
min = [-1, -1, -1]
max = [1, 1, 1]
sigma_a = [0.3, 0.3, 0.3]
sigma_s = [2.5, 2.5, 2.5]
phase = {{ kind = "hg", g = 0.3 }}
density = {{ raw = "blob.raw", dims = [24, 24, 24] }}
"#
    )
}

fn blob_scene(dir: &std::path::Path, cache: bool) -> murk::scene::Scene {
    parse_scene(&blob_text(cache), &dir.join("s.toml"), dir).unwrap()
}

fn single_scatter(film: &murk::film::Film) -> Vec<f64> {
    film.pixels
        .iter()
        .map(|p| p.single_scatter.y as f64)
        .collect()
}

/// rel-RMSE of `a` against `b` (RMSE over the mean of `b`).
fn rel_rmse(a: &[f64], b: &[f64]) -> f64 {
    let mse = a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>() / a.len() as f64;
    mse.sqrt() / (b.iter().sum::<f64>() / b.len() as f64)
}

fn cached_shadows_follow_exact_shadow_rays() {
    let dir = tempfile::tempdir().unwrap();
    blob_raw(dir.path());
    let (cached, exact) = (blob_scene(dir.path(), true), blob_scene(dir.path(), false));
    let prep = Prepared::new(&cached).unwrap();
    assert!(prep.shadow_cache().is_some(), "a grid region is cached");
    // Each light in a lattice or its deep shadow map, within the target.
    use murk::integrator::shadow_cache::Outcome;
    for o in &prep.state.cache_outcomes().regions[0].lights {
        let (Outcome::Cached { err, .. } | Outcome::Mapped { err, .. }) = *o else {
            panic!("{o:?}")
        };
        assert!(err <= murk::integrator::shadow_cache::TOLERANCE, "{o:?}");
    }
    assert!(Prepared::new(&exact).unwrap().shadow_cache().is_none());
    // Same seed, same camera samples: at 64 spp the difference is the
    // cache's bias plus what is left of the exact rays' shadow-offset noise,
    // so it bounds the bias; it must stay under half the 16-spp noise (two
    // seeds' difference over √2). It was a third until the steps took the
    // two lights in turn (`StepRandom::light`), which cut that noise to
    // 0.41 % and left the bias (0.15 %, the cache's target) at 0.38 of it.
    let a = single_scatter(&render_scene(&cached, 64, 3, None));
    let b = single_scatter(&render_scene(&exact, 64, 3, None));
    let n0 = single_scatter(&render_scene(&exact, 16, 3, None));
    let n1 = single_scatter(&render_scene(&exact, 16, 4, None));
    let (bias, noise) = (rel_rmse(&a, &b), rel_rmse(&n1, &n0) / 2f64.sqrt());
    eprintln!("bias {bias:.3e} vs 16-spp noise {noise:.3e}");
    assert!(bias < noise / 2.0, "bias {bias} vs 16-spp noise {noise}");
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    assert!((mean(&a) / mean(&b) - 1.0).abs() < 0.002);
}

fn cached_renders_are_bit_identical_across_threads_and_crops() {
    let dir = tempfile::tempdir().unwrap();
    blob_raw(dir.path());
    let scene = blob_scene(dir.path(), true);
    let one = in_pool(1, || render_scene(&scene, 4, 9, None));
    let two = in_pool(2, || render_scene(&scene, 4, 9, None));
    assert_eq!(one.pixels.len(), two.pixels.len());
    for (p, q) in one.pixels.iter().zip(&two.pixels) {
        assert_eq!(p.beauty.to_array(), q.beauty.to_array());
    }
    let crop = in_pool(2, || render_scene(&scene, 4, 9, Some([0.3, 0.8, 0.2, 0.6])));
    for y in crop.y0..crop.y1 {
        for x in crop.x0..crop.x1 {
            assert_eq!(
                crop.get(x, y).beauty.to_array(),
                one.get(x, y).beauty.to_array()
            );
        }
    }
}

/// A sphere above a cached grid of fog still casts its exact shadow: the
/// cache holds the volume part of the transmittance only.
fn surfaces_still_shadow_a_cached_medium() {
    let dir = tempfile::tempdir().unwrap();
    // A 16³ fog, constant inside and falling smoothly to 0 over the outer
    // quarter of each axis: the cache meets its target there (a hard-faced
    // box puts a kink in τ that no lattice level resolves to 0.15 %, and
    // such a cache is dropped: shadow_cache_budget).
    let n = 16;
    let edge = |i: usize| {
        let u = (i as f32 + 0.5) / n as f32;
        let d = (u.min(1.0 - u) / 0.25).clamp(0.0, 1.0);
        d * d * (3.0 - 2.0 * d)
    };
    let fog: Vec<u8> = (0..n * n * n)
        .flat_map(|i| (edge(i % n) * edge(i / n % n) * edge(i / (n * n))).to_le_bytes())
        .collect();
    std::fs::write(dir.path().join("fog.raw"), fog).unwrap();
    sphere_obj(&dir.path().join("sphere.obj"), [0.0, 0.7, 0.0], 0.6);
    let text = |cache: bool| {
        format!(
            r#"
[camera]
from = [0, 0, -5]
to = [0, 0, 0]
fov = 40
[film]
width = 40
height = 40
spp = 16
[integrator]
kind = "single"
step = 0.05
shadow_cache = {cache}
[[light]]
kind = "point"
position = [0, 3, 0]
intensity = [40, 40, 40]
[[volume]]
kind = "grid"
min = [-1.5, -1.5, -0.5]
max = [1.5, 1.5, 0.5]
sigma_a = [0.05, 0.05, 0.05]
sigma_s = [0.3, 0.3, 0.3]
density = {{ raw = "fog.raw", dims = [16, 16, 16] }}
[[mesh]]
file = "sphere.obj"
material = {{ kind = "diffuse", color = [0.5, 0.5, 0.5] }}
"#
        )
    };
    let scene = |c| parse_scene(&text(c), &dir.path().join("s.toml"), dir.path()).unwrap();
    let (cached, exact) = (scene(true), scene(false));
    assert!(Prepared::new(&cached).unwrap().shadow_cache().is_some());
    let (fc, fe) = (
        render_scene(&cached, 16, 1, None),
        render_scene(&exact, 16, 1, None),
    );
    let cam = Camera::new(&cached.camera, 40, 40);
    let pixel_of = |p: Vec3A| -> (u32, u32) {
        let q = cam.world_to_ndc().project_point3(glam::Vec3::from(p));
        ((q.x * 40.0) as u32, (q.y * 40.0) as u32)
    };
    let lum = |f: &murk::film::Film, p: Vec3A| {
        let (x, y) = pixel_of(p);
        f.get(x, y).single_scatter.y
    };
    let (below, side) = (Vec3A::new(0.0, -0.8, 0.0), Vec3A::new(0.9, -0.8, 0.0));
    assert!(
        lum(&fc, below) < 0.6 * lum(&fc, side),
        "the sphere's shadow"
    );
    for p in [below, side] {
        let (c, e) = (lum(&fc, p), lum(&fe, p));
        assert!(
            (c - e).abs() < 0.03 * lum(&fe, side),
            "{p}: cached {c} vs exact {e}"
        );
    }
}

/// `murk render --stats` reports the counters of the render it made: every
/// camera sample, and per volume and light what the cache did, weighed
/// against that render's samples (`--spp`, not the film's).
fn render_stats_count_the_samples_and_the_cache() {
    let dir = tempfile::tempdir().unwrap();
    blob_raw(dir.path());
    std::fs::write(dir.path().join("s.toml"), blob_text(true)).unwrap();
    let stats = |spp: &str| {
        let out = std::process::Command::new(murk_bin())
            .args(["render", "s.toml", "-o", "s.exr", "--spp", spp, "--stats"])
            .current_dir(dir.path())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr).to_string();
        assert!(out.status.success(), "{err}");
        std::fs::remove_file(dir.path().join("s.exr")).unwrap();
        err
    };
    let cache_line = |err: &str, light: usize| -> String {
        let head = format!("murk: stats: shadow cache volume[0] light[{light}]: ");
        let line = err.lines().find(|l| l.starts_with(&head)).expect(err);
        line[head.len()..].to_string()
    };
    // 32 × 32 pixels × 64 samples: both lights cached (here in deep shadow maps).
    let err = stats("64");
    assert!(err.contains("murk: stats: 65536 camera samples,"), "{err}");
    // The summary names the maps, and no lattice that was not built.
    let summary = err
        .lines()
        .find(|l| l.starts_with("murk: stats: shadow cache deep shadow maps for 2 lights ("))
        .expect(&err);
    assert!(summary.ends_with(" MB"), "{summary}");
    for light in [0, 1] {
        let what = cache_line(&err, light);
        assert!(
            what.starts_with("cached in a light-aligned deep shadow map, ")
                && what.contains("probed error"),
            "{what}"
        );
    }
    // One sample per pixel traces fewer shadow rays than the coarsest lattice marches.
    let err = stats("1");
    assert!(err.contains("murk: stats: 1024 camera samples,"), "{err}");
    for light in [0, 1] {
        let what = cache_line(&err, light);
        assert!(what.starts_with("exact shadows: not worth it"), "{what}");
    }
}
