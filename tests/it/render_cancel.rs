//! Cancelling a render: the library's flag (`render_cancellable`, which the
//! Python API's progress callback sets) and Ctrl-C on `murk render`. A
//! cancelled render returns no film and writes no file.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use murk::error::Error;
use murk::render::{render_cancellable, Prepared, RenderSettings};

use crate::support::{self, trial, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(a_set_flag_stops_the_render_with_no_film),
        trial!(a_flag_set_mid_render_skips_the_tiles_left),
        trial!(ctrl_c_stops_murk_render_and_writes_nothing),
    ]
}

fn smoke() -> murk::scene::Scene {
    let p = support::repo().join("fixtures/scenes/vdb_smoke.toml");
    let root = murk::cli::asset_root(&p, &[support::FIXTURES.into()]).unwrap();
    murk::import::scene_file::load_scene_at(&p, &root, None).unwrap()
}

fn settings(spp: u32) -> RenderSettings {
    RenderSettings {
        spp,
        seed: 0,
        crop: None,
        window: None,
    }
}

fn a_set_flag_stops_the_render_with_no_film() {
    let scene = smoke();
    let prep = Prepared::new(&scene).unwrap();
    let calls = AtomicU64::new(0);
    let r = render_cancellable(
        &prep,
        &settings(1),
        None,
        &|_, _| {
            calls.fetch_add(1, Ordering::Relaxed);
        },
        &AtomicBool::new(true),
    );
    assert!(matches!(r, Err(Error::Cancelled)), "{:?}", r.map(|_| ()));
    assert_eq!(calls.load(Ordering::Relaxed), 0, "no tile ran");
    // The same render, not cancelled, gives a film.
    let ok = render_cancellable(
        &prep,
        &settings(1),
        None,
        &|_, _| {},
        &AtomicBool::new(false),
    );
    assert!(ok.is_ok());
}

fn a_flag_set_mid_render_skips_the_tiles_left() {
    let scene = smoke();
    let prep = Prepared::new(&scene).unwrap();
    let cancel = AtomicBool::new(false);
    let last = AtomicU64::new(0);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    // One thread: the callback after the first tile sets the flag, and the
    // 63 tiles after it never start.
    let r = pool.install(|| {
        render_cancellable(
            &prep,
            &settings(1),
            None,
            &|d, t| {
                last.store(d, Ordering::Relaxed);
                assert_eq!(t, 128 * 128);
                cancel.store(true, Ordering::Relaxed);
            },
            &cancel,
        )
    });
    assert!(matches!(r, Err(Error::Cancelled)));
    assert_eq!(last.load(Ordering::Relaxed), 16 * 16, "one 16² tile ran");
}

fn ctrl_c_stops_murk_render_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("slow.exr");
    let scene = support::repo().join("fixtures/scenes/vdb_smoke.toml");
    // Long enough that SIGINT lands mid-render on any machine.
    let mut child = std::process::Command::new(support::murk_bin())
        .args(["render", support::s(&scene), "-o", support::s(&out)])
        .args(["--asset-root", support::FIXTURES, "--spp", "4096"])
        .args(["--threads", "1"])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // The handler is installed when the render starts: give the load time.
    std::thread::sleep(Duration::from_millis(1500));
    let pid = child.id().to_string();
    support::run_ok(std::process::Command::new("kill").args(["-INT", &pid]));
    let start = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if start.elapsed() > Duration::from_secs(60) {
            child.kill().unwrap();
            panic!("murk render did not stop within 60 s of SIGINT");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut err = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut err).unwrap();
    assert_eq!(status.code(), Some(130), "{err}");
    assert!(err.contains("render cancelled"), "{err}");
    let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert!(left.is_empty(), "files left: {left:?}");
}
