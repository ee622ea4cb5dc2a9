//! Bad input through the CLI: one line naming the file and field, exit 2,
//! no panic, and no output file left behind.

use std::path::Path;
use std::process::Command;

use crate::support::{self, trial, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(good_scene_renders),
        trial!(missing_scene_file),
        trial!(unknown_and_misspelt_keys),
        trial!(wrong_array_length),
        trial!(nan_and_negative_coefficients),
        trial!(bad_grid_dims_and_sizes),
        trial!(unwritable_output_leaves_nothing),
        trial!(degenerate_settings_are_refused),
        trial!(tile_env_without_tile_placeholder_is_refused),
    ]
}

const GOOD: &str = support::SMALL_SCENE;

/// Run `murk render` on `scene` text and return (status, stderr, output exists).
fn render(dir: &Path, scene: &str, out: &Path) -> (i32, String, bool) {
    let sp = dir.join("scene.toml");
    std::fs::write(&sp, scene).unwrap();
    let o = Command::new(support::murk_bin())
        .args(["render", sp.to_str().unwrap(), "-o", out.to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    (o.status.code().unwrap_or(-1), err, out.exists())
}

fn expect_error(scene: &str, needles: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    expect_error_in(dir.path(), scene, needles);
}

/// As `expect_error`, with the scene written into `dir` (its asset root).
fn expect_error_in(dir: &Path, scene: &str, needles: &[&str]) {
    let out = dir.join("out.exr");
    let (code, err, exists) = render(dir, scene, &out);
    assert_eq!(code, 2, "stderr: {err}");
    assert!(!exists, "output left behind");
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
    for n in needles {
        assert!(err.contains(n), "expected {n:?} in: {err}");
    }
    let leftovers: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .filter(|n| n != "scene.toml" && !n.ends_with(".raw"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

fn good_scene_renders() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.exr");
    let (code, err, exists) = render(dir.path(), GOOD, &out);
    assert_eq!(code, 0, "{err}");
    assert!(exists);
    // Its pixels are the closed form of docs/dev/conventions.md#emission-only-integrator,
    // Lve·(1 − e^(−σt·d))/σt over each pixel ray's chord d through the box.
    let img = murk::output::exr_read::read_exr(&out).unwrap();
    let scene = support::scene(GOOD);
    let cam = murk::camera::Camera::new(&scene.camera, 8, 8);
    let (mut worst, mut hits) = (0.0f64, 0);
    for y in 0..8 {
        for x in 0..8 {
            let ray = &support::pixel_rays(&cam, scene.film.seed, x, y, 1)[0];
            let (o, d) = (ray.o.to_array(), ray.d.normalize().to_array());
            let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
            for a in 0..3 {
                let (p, q) = ((-1.0 - o[a]) / d[a], (1.0 - o[a]) / d[a]);
                t0 = t0.max(p.min(q) as f64);
                t1 = t1.min(p.max(q) as f64);
            }
            let chord = (t1 - t0).max(0.0);
            let want = 0.5 * (1.0 - (-chord).exp());
            let got = img.channel("R").unwrap()[(y * 8 + x) as usize] as f64;
            hits += (chord > 0.0) as usize;
            worst = worst.max((got - want).abs());
        }
    }
    eprintln!("good scene: {hits} of 64 pixels see the box, worst |error| {worst:.2e}");
    assert!(hits >= 16, "{hits}");
    // The march sums Lve·e^(−σt·t)·Δ at jittered steps Δ (0.05 by default): a
    // Riemann sum of a decreasing function, within Δ·Lve = 0.025 of the
    // integral on every ray, whatever the jitter (measured worst 0.0099).
    assert!(worst < 0.025, "worst |error| {worst}");
}

fn missing_scene_file() {
    let dir = tempfile::tempdir().unwrap();
    let o = Command::new(support::murk_bin())
        .args(["render", "no/such/scene.toml", "-o"])
        .arg(dir.path().join("o.exr"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("no/such/scene.toml"), "{err}");
}

fn unknown_and_misspelt_keys() {
    expect_error(
        &GOOD.replace("sigma_a", "sigma_aa"),
        &["scene.toml", "sigma_aa"],
    );
    expect_error(
        &GOOD.replace("[film]", "[film]\nwidht = 3"),
        &["scene.toml", "widht"],
    );
    expect_error(
        &format!("{GOOD}\n[bogus]\nx = 1\n"),
        &["scene.toml", "bogus"],
    );
}

fn wrong_array_length() {
    expect_error(
        &GOOD.replace("sigma_a = [1, 1, 1]", "sigma_a = [1, 1]"),
        &["scene.toml", "length"],
    );
}

fn nan_and_negative_coefficients() {
    expect_error(
        &GOOD.replace("sigma_a = [1, 1, 1]", "sigma_a = [nan, 1, 1]"),
        &["scene.toml", "volume[0].sigma_a"],
    );
    expect_error(
        &GOOD.replace("sigma_a = [1, 1, 1]", "sigma_a = [1, -1, 1]"),
        &["scene.toml", "volume[0].sigma_a"],
    );
    expect_error(
        &GOOD.replace("le = [0.5, 0.5, 0.5]", "le = [0.5, inf, 0.5]"),
        &["scene.toml", "volume[0].le"],
    );
}

fn bad_grid_dims_and_sizes() {
    let dir = tempfile::tempdir().unwrap();
    let raw = dir.path().join("d.raw");
    std::fs::write(&raw, vec![0u8; 4 * 8]).unwrap();
    let grid = |dims: &str| {
        GOOD.replace("kind = \"homogeneous\"", "kind = \"grid\"")
            .replace(
                "le = [0.5, 0.5, 0.5]",
                &format!(
                    "le = [0.5, 0.5, 0.5]\ndensity = {{ raw = {:?}, dims = {dims} }}",
                    raw
                ),
            )
    };
    expect_error_in(
        dir.path(),
        &grid("[0, 2, 2]"),
        &["volume[0].density.dims", "d.raw"],
    );
    expect_error_in(
        dir.path(),
        &grid("[-2, 2, 2]"),
        &["d.raw", "volume[0].density.dims"],
    );
    expect_error_in(
        dir.path(),
        &grid("[4, 4, 4]"),
        &["volume[0].density.dims", "256 bytes", "has 32"],
    );
}

fn unwritable_output_leaves_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("missing-folder").join("out.exr");
    let (code, err, exists) = render(dir.path(), GOOD, &out);
    assert_eq!(code, 2);
    assert!(!exists);
    assert!(err.contains("missing-folder"), "{err}");
}

fn degenerate_settings_are_refused() {
    expect_error(
        &GOOD.replace("height = 8", "height = 0"),
        &["scene.toml", "film.height"],
    );
    expect_error(
        &GOOD.replace(
            "spp = 1",
            "spp = 1\n[integrator]\nkind = \"emission\"\nstep = 1e-30",
        ),
        &["scene.toml", "integrator.step"],
    );
    let m = "transform = { matrix = [1,0,0,0, 0,1,0,0, 0,0,1,0, 1,0,0,1] }";
    expect_error(
        &GOOD.replace("sigma_a = [1, 1, 1]", &format!("sigma_a = [1, 1, 1]\n{m}")),
        &["volume[0].transform.matrix", "last row"],
    );
    let s = "transform = { scale = [1e-30, 1, 1] }";
    expect_error(
        &GOOD.replace("sigma_a = [1, 1, 1]", &format!("sigma_a = [1, 1, 1]\n{s}")),
        &["volume[0].transform.scale"],
    );
}

fn tile_env_without_tile_placeholder_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let sp = dir.path().join("scene.toml");
    std::fs::write(&sp, GOOD).unwrap();
    let out = dir.path().join("same.exr");
    let o = Command::new(support::murk_bin())
        .args([
            "render",
            sp.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--tile",
            "2",
            "--tile-env",
            "MURK_TEST_TILE",
        ])
        .env("MURK_TEST_TILE", "0")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("{tile}") && err.contains("output"), "{err}");
    assert!(!out.exists());
}
