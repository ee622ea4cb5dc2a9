//! Helpers shared by the integration tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use murk::film::Film;
use murk::import::scene_file::parse_scene;
use murk::render::{render, Prepared, RenderSettings};
use murk::scene::Scene;

pub fn scene(toml: &str) -> Scene {
    parse_scene(toml, Path::new("test.toml"), Path::new(".")).expect("scene parses")
}

pub fn render_scene(scene: &Scene, spp: u32, seed: u64, crop: Option<[f32; 4]>) -> Film {
    let prep = Prepared::new(scene).unwrap();
    let rs = RenderSettings {
        spp,
        seed,
        crop,
        window: None,
    };
    render(&prep, &rs, &|_, _| {}).unwrap().0
}

pub fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}

/// The shared fixtures folder, or None (with the reason printed) when absent;
/// under MURK_REQUIRE_PEERS=1 a missing folder fails the test instead.
pub fn shared_dir() -> Option<PathBuf> {
    let here = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared");
    for p in [here, PathBuf::from("/work/shared")] {
        if p.join("fixtures").is_dir() {
            return Some(p);
        }
    }
    skip_or_fail("../shared is not present")
}

pub fn skip_or_fail<T>(reason: &str) -> Option<T> {
    if std::env::var("MURK_REQUIRE_PEERS").as_deref() == Ok("1") {
        panic!("required peer missing: {reason}");
    }
    eprintln!("skipped: {reason}");
    None
}

pub fn murk_bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_murk"))
}

/// The peer Python (env MURK_PY, default /opt/murk-venv/bin/python) if it
/// imports `modules` (e.g. "OpenEXR, OpenImageIO"); else None with the
/// reason printed, or a failure under MURK_REQUIRE_PEERS=1.
pub fn peer_python(modules: &str) -> Option<PathBuf> {
    let py = std::env::var_os("MURK_PY")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/opt/murk-venv/bin/python"));
    let ok = std::process::Command::new(&py)
        .args(["-c", &format!("import {modules}")])
        .status()
        .is_ok_and(|s| s.success());
    if ok {
        Some(py)
    } else {
        skip_or_fail(&format!("{}: no python with {modules}", py.display()))
    }
}
