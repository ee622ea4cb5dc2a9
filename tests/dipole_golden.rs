//! Golden image of a translucent glTF sphere under a point light
//! (fixtures/scenes/translucent_sphere.toml, the glTF from
//! tools/gen_translucent_sphere.py), compared through `murk::diff`.
//!
//! The golden is the scene rendered at seed 0 (`murk render
//! fixtures/scenes/translucent_sphere.toml -o fixtures/golden/translucent_sphere.exr`);
//! the test renders seed 1, so pre-pass points, their shadow rays and the
//! pixel jitter all differ. Thresholds come from the measured noise of two
//! renders with different seeds (seed 1 vs seed 2, 64×64, 8 spp; printed by
//! this test). Measured with a pixel failing above 1e-3 absolute and 10%
//! relative (×6 absolute for Mo):
//!   beauty, subsurface: 1.73% of pixels fail, max |Δ| 0.0242 (golden: 1.81%, 0.0243)
//!   Mo:                 1.83% of pixels fail, max |Δ| 0.186  (golden: 2.30%, 0.140)
//! (the beauty peaks at 0.061 in G). Thresholds are about twice that:
//! 4% of pixels, hard fail 0.05 (0.3 for Mo). A golden 10% too bright must
//! fail, which the test checks too.

mod common;

use std::path::Path;

use murk::diff::{diff, DiffSettings, Verdict};
use murk::import::scene_file::load_scene;
use murk::output::exr::{write_exr, ExrMetadata};
use murk::output::exr_read::{read_exr, ExrImage};
use murk::render::{render, Prepared, RenderSettings};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn render_seed(seed: u64, dir: &Path) -> ExrImage {
    let scene = load_scene(&root().join("fixtures/scenes/translucent_sphere.toml")).unwrap();
    let prep = Prepared::with_prepass(&scene, seed, None).unwrap();
    let rs = RenderSettings {
        spp: scene.film.spp,
        seed,
        crop: None,
        window: None,
    };
    let film = render(&prep, &rs, &|_, _| {}).unwrap().0;
    let path = dir.join(format!("seed{seed}.exr"));
    write_exr(&path, &film, &ExrMetadata::default(), false).unwrap();
    read_exr(&path).unwrap()
}

/// Per-layer thresholds from the measured seed-to-seed noise (see the
/// module comment): a pixel fails above `abs` and 10% relative; the layer
/// fails when more than `percent` % of pixels do or any pixel is off by more
/// than `hard`. Z is left out: at the silhouette one seed's closest sample
/// hits and the other's misses (finite against inf).
const LAYERS: [(&str, f32, f32, f32); 3] = [
    // (layer, abs, percent, hard)
    ("", ABS, PERCENT, HARD),
    ("subsurface", ABS, PERCENT, HARD),
    // Mo = π/(Ft·Fdt)·Lo ≈ 5.9·Lo head-on: thresholds scaled by 6.
    ("Mo", 6.0 * ABS, PERCENT, 6.0 * HARD),
];
const ABS: f32 = 1e-3;
const PERCENT: f32 = 4.0;
const HARD: f32 = 0.05;

fn settings(layer: &str, abs: f32, percent: f32, hard: f32) -> DiffSettings {
    DiffSettings {
        warn: abs,
        fail: abs,
        warn_relative: 0.1,
        fail_relative: 0.1,
        warn_percent: percent,
        fail_percent: percent,
        hard_warn: hard,
        hard_fail: hard,
        layer: Some(layer.to_string()),
        ..DiffSettings::default()
    }
}

#[test]
fn translucent_sphere_matches_golden() {
    let dir = tempfile::tempdir().unwrap();
    let a = render_seed(1, dir.path());
    let b = render_seed(2, dir.path());
    let golden = read_exr(&root().join("fixtures/golden/translucent_sphere.exr")).unwrap();
    for (layer, abs, percent, hard) in LAYERS {
        let s = settings(layer, abs, percent, hard);
        // The measurement the thresholds come from.
        let noise = diff(&a, &b, &s).unwrap();
        eprintln!(
            "layer {layer:?}: seed 1 vs 2: {:.3}% fail, max {:.4}",
            100.0 * noise.fail_pixels as f64 / noise.pixels as f64,
            noise.max_error
        );
        let r = diff(&a, &golden, &s).unwrap();
        eprintln!(
            "layer {layer:?}: seed 1 vs golden: {:.3}% fail, max {:.4}",
            100.0 * r.fail_pixels as f64 / r.pixels as f64,
            r.max_error
        );
        assert_ne!(r.verdict, Verdict::Fail, "{r}");
    }
    let peak = golden
        .channel("G")
        .unwrap()
        .iter()
        .fold(0.0f32, |m, v| m.max(*v));
    eprintln!("golden beauty peak G {peak}");
    assert!(peak > 0.01, "the sphere is lit: {peak}");
    // The thresholds catch a 10% brightness error.
    let mut bright = golden.clone();
    for (name, v) in &mut bright.channels {
        if name.as_str() != "A" && name.as_str() != "Z" {
            v.iter_mut().for_each(|x| *x *= 1.1);
        }
    }
    let (layer, abs, percent, hard) = LAYERS[0];
    let r = diff(&a, &bright, &settings(layer, abs, percent, hard)).unwrap();
    assert_eq!(r.verdict, Verdict::Fail, "{r}");
}
