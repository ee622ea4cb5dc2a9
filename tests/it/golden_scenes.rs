//! Golden images: every `fixtures/scenes/NAME.toml` with a
//! `fixtures/golden/NAME.exr` is rendered at its committed spp and seed and
//! compared with the golden through `murk diff`'s code, at the thresholds of
//! `fixtures/golden/thresholds.toml` (measured noise, see that file). The
//! same scene with another seed must pass too (noise is not a failure), and
//! the render brightened by the scene's `detects` must fail (a real change is).
//! A scene with `mean` also holds every radiance layer's image mean to the
//! golden's within that relative bound, and fails when the radiance layers
//! alone are 5 % brighter or darker.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use murk::diff::{diff, DiffReport, DiffSettings, Verdict};
use murk::import::scene_file::load_scene;
use murk::output::exr::{write_exr, ExrMetadata};
use murk::output::exr_read::{read_exr, ExrImage};
use murk::render::{render, Prepared, RenderSettings};
use serde::Deserialize;

use crate::support::{trial, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(every_golden_has_a_scene_and_thresholds),
        trial!(renders_match_goldens_noise_passes_and_changes_fail),
        trial!(left_handed_scenes_keep_their_golden_images_bit_for_bit),
    ]
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Thresholds {
    warn: f32,
    warn_percent: f32,
    fail: f32,
    fail_percent: f32,
    detects: f32,
    /// Relative bound on each radiance layer's image mean (thresholds.toml).
    #[serde(default)]
    mean: Option<f64>,
}

impl Thresholds {
    fn settings(&self) -> DiffSettings {
        DiffSettings {
            warn: self.warn,
            warn_percent: self.warn_percent,
            fail: self.fail,
            fail_percent: self.fail_percent,
            ..DiffSettings::default()
        }
    }
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fixtures")
}

/// Golden scene names: scenes with a golden EXR beside the others.
fn goldens() -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(root().join("golden"))
        .unwrap()
        .filter_map(|e| {
            let p = e.unwrap().path();
            (p.extension()? == "exr").then(|| p.file_stem().unwrap().to_string_lossy().into())
        })
        .collect();
    v.sort();
    v
}

fn thresholds() -> BTreeMap<String, Thresholds> {
    let p = root().join("golden/thresholds.toml");
    toml::from_str(&std::fs::read_to_string(&p).unwrap()).expect("thresholds.toml parses")
}

/// Render `scene` at its committed spp with `seed` (None: its own) to a f32 EXR.
fn render_to(scene: &Path, seed: Option<u64>, out: &Path) -> ExrImage {
    let s = load_scene(scene).unwrap();
    let prep = Prepared::new(&s).unwrap();
    let rs = RenderSettings {
        spp: s.film.spp,
        seed: seed.unwrap_or(s.film.seed),
        crop: None,
        window: None,
    };
    let (film, _) = render(&prep, &rs, &|_, _| {}).unwrap();
    write_exr(out, &film, &ExrMetadata::default(), false).unwrap();
    read_exr(out).unwrap()
}

/// A radiance channel: not alpha, depth or transmittance.
fn radiance(channel: &str) -> bool {
    channel != "A" && channel != "Z" && !channel.starts_with("transmittance.")
}

/// The largest |mean(b)/mean(a) − 1| over the radiance channels that `a` lights.
fn worst_mean(a: &ExrImage, b: &ExrImage) -> (f64, String) {
    let mut worst = (0.0, String::new());
    for (ch, pa) in a.channels.iter().filter(|(c, _)| radiance(c)) {
        let pb = b.channel(ch).unwrap();
        let sum = |v: &[f32]| v.iter().map(|x| *x as f64).sum::<f64>();
        let (ma, mb) = (sum(pa), sum(pb));
        if ma > 0.0 && (mb / ma - 1.0).abs() > worst.0 {
            worst = ((mb / ma - 1.0).abs(), ch.clone());
        }
    }
    worst
}

fn check(name: &str, want: Verdict, r: &DiffReport, what: &str) {
    let ok = match want {
        Verdict::Fail => r.verdict == Verdict::Fail,
        _ => r.verdict != Verdict::Fail,
    };
    assert!(ok, "{name}: {what}: expected {want:?}\n{r}");
}

fn every_golden_has_a_scene_and_thresholds() {
    let t = thresholds();
    let g = goldens();
    assert!(g.len() >= 5, "golden set shrank: {g:?}");
    for name in &g {
        assert!(
            root().join(format!("scenes/{name}.toml")).is_file(),
            "golden {name}.exr has no scene"
        );
        assert!(
            t.contains_key(name),
            "golden {name} has no thresholds entry"
        );
    }
    for name in t.keys() {
        assert!(g.contains(name), "thresholds for {name} but no golden");
    }
}

fn renders_match_goldens_noise_passes_and_changes_fail() {
    let table = thresholds();
    let dir = tempfile::tempdir().unwrap();
    for name in goldens() {
        let Some(t) = table.get(&name) else { continue };
        let s = t.settings();
        let scene = root().join(format!("scenes/{name}.toml"));
        let golden = read_exr(&root().join(format!("golden/{name}.exr"))).unwrap();

        let same = render_to(&scene, None, &dir.path().join(format!("{name}.exr")));
        let r = diff(&golden, &same, &s).unwrap();
        eprintln!("{name}:\n{r}");
        check(&name, Verdict::Pass, &r, "committed seed");

        let seed = load_scene(&scene).unwrap().film.seed + 1;
        let mut other = render_to(
            &scene,
            Some(seed),
            &dir.path().join(format!("{name}.1.exr")),
        );
        let r = diff(&golden, &other, &s).unwrap();
        check(&name, Verdict::Pass, &r, "another seed (noise)");

        if let Some(tol) = t.mean {
            for (img, what) in [(&same, "committed seed"), (&other, "another seed")] {
                let (w, ch) = worst_mean(&golden, img);
                eprintln!(
                    "{name}: {what}: worst radiance mean {:+.2} % ({ch})",
                    w * 100.0
                );
                assert!(
                    w < tol,
                    "{name}: {what}: {ch}'s mean is {w} from the golden's"
                );
            }
            for k in [0.95, 1.05] {
                let mut changed = other.clone();
                for (_, plane) in changed.channels.iter_mut().filter(|(c, _)| radiance(c)) {
                    plane.iter_mut().for_each(|v| *v *= k);
                }
                let (w, ch) = worst_mean(&golden, &changed);
                assert!(
                    w > tol,
                    "{name}: radiance × {k} passes the mean ({ch}: {w})"
                );
            }
        }

        for (_, plane) in &mut other.channels {
            for v in plane.iter_mut() {
                *v *= 1.0 + t.detects;
            }
        }
        let r = diff(&golden, &other, &s).unwrap();
        check(&name, Verdict::Fail, &r, "brightened by `detects`");
    }
}

/// Scenes made after pbrt-v2 say `handedness = "left"` (pbrt's LookAt) and
/// keep their images bit for bit: rendered to half floats as
/// `tools/golden/regen_goldens.sh` does, every layer equals the golden's; the same
/// scene right-handed does not.
fn left_handed_scenes_keep_their_golden_images_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let render_half = |s: &murk::scene::Scene, out: &Path| {
        let prep = Prepared::new(s).unwrap();
        let rs = RenderSettings {
            spp: s.film.spp,
            seed: s.film.seed,
            crop: None,
            window: None,
        };
        let (film, _) = render(&prep, &rs, &|_, _| {}).unwrap();
        write_exr(out, &film, &ExrMetadata::default(), true).unwrap();
        read_exr(out).unwrap()
    };
    for name in ["golden_emission_box", "golden_fog_shadow"] {
        let mut scene = load_scene(&root().join(format!("scenes/{name}.toml"))).unwrap();
        assert_eq!(scene.camera.handedness, murk::scene::Handedness::Left);
        let golden = read_exr(&root().join(format!("golden/{name}.exr"))).unwrap();
        let img = render_half(&scene, &dir.path().join("h.exr"));
        assert_eq!(img.layers(), golden.layers(), "{name}");
        for (ch, want) in &golden.channels {
            let got = img.channel(ch).unwrap();
            let same = got
                .iter()
                .zip(want)
                .all(|(a, b)| a.to_bits() == b.to_bits());
            assert!(same, "{name}: {ch} is not the golden's bit for bit");
        }
        scene.camera.handedness = murk::scene::Handedness::Right;
        let img = render_half(&scene, &dir.path().join("r.exr"));
        assert_ne!(
            img.channel("R").unwrap(),
            golden.channel("R").unwrap(),
            "{name}"
        );
    }
}
