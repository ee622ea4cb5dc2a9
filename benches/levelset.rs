//! `cargo bench --bench levelset`: level-set ray casting on 1 thread, per
//! CPU second (the process's user + system time from /proc/self/stat, so a
//! machine shared with other jobs does not skew it; wall time elsewhere):
//! camera rays/s of `Accel::intersect` alone (hits and misses over the
//! direct render's framing, 256², 4 rays a pixel), shadow rays/s of
//! `Accel::occluded` from the hits towards the key light, and the direct
//! render's samples/s, for the fixture sphere (10 voxels) and, when
//! ../shared is present, Houdini's (60 voxels).

use std::path::{Path, PathBuf};
use std::time::Instant;

use murk::app::direct::{build_scene, DirectArgs};
use murk::camera::Camera;
use murk::math::Ray;
use murk::render::{render, Prepared, RenderSettings};

const W: u32 = 256;

/// CPU seconds of this process so far (None off Linux: wall time is used).
fn cpu_seconds() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the parenthesised command name; utime and stime are the
    // 14th and 15th, in clock ticks (USER_HZ, 100 on Linux).
    let rest = &s[s.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split(' ').collect();
    let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

/// Runs `f` until it has taken at least a second; (runs, seconds), CPU
/// seconds where the OS says.
fn timed(mut f: impl FnMut()) -> (u32, f64) {
    let (c0, w0) = (cpu_seconds(), Instant::now());
    let mut n = 0;
    loop {
        f();
        n += 1;
        let secs = match (c0, cpu_seconds()) {
            (Some(a), Some(b)) => b - a,
            _ => w0.elapsed().as_secs_f64(),
        };
        if secs >= 1.0 {
            return (n, secs);
        }
    }
}

fn bench(name: &str, vdb: &Path) {
    let a = DirectArgs {
        width: Some(W),
        height: Some(W),
        ..Default::default()
    };
    let scene = build_scene(vdb, &a).unwrap();
    let prep = Prepared::new(&scene).unwrap();
    let cam = Camera::new(&scene.camera, W, W);
    let rays: Vec<Ray> = (0..W * W * 4)
        .map(|i| {
            let (p, k) = (i / 4, i % 4);
            let j = [(0.25, 0.25), (0.75, 0.25), (0.25, 0.75), (0.75, 0.75)][k as usize];
            cam.ray((p % W) as f32 + j.0, (p / W) as f32 + j.1)
        })
        .collect();
    let mut hits = Vec::new();
    let (n, cast) = timed(|| {
        hits = rays
            .iter()
            .filter_map(|r| prep.world.accel.intersect(r, f32::INFINITY))
            .collect();
    });
    let cast = cast / n as f64;
    let light = match scene.lights[0] {
        murk::scene::LightSettings::Point { position, .. } => glam::Vec3A::from(position),
        _ => unreachable!("the direct render's key light is a point light"),
    };
    let shadows: Vec<(Ray, f32)> = hits
        .iter()
        .map(|h| {
            let d = light - h.p;
            (Ray::new(h.p, d / d.length()), d.length())
        })
        .collect();
    let mut blocked = 0;
    let (n, shadow) = timed(|| {
        blocked = shadows
            .iter()
            .filter(|(r, t)| prep.world.accel.occluded(r, *t))
            .count();
    });
    let shadow = shadow / n as f64;
    let rs = RenderSettings {
        spp: 4,
        seed: 0,
        crop: None,
        window: None,
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let mut samples = 0;
    let (n, full) = timed(|| {
        samples = pool
            .install(|| render(&prep, &rs, &|_, _| {}))
            .unwrap()
            .1
            .samples;
    });
    println!(
        "{name:<8} camera rays {:>9.0}/s ({} of {} hit)  shadow rays {:>9.0}/s ({blocked} blocked)  render {:>9.0} samples/s",
        rays.len() as f64 / cast,
        hits.len(),
        rays.len(),
        shadows.len() as f64 / shadow,
        samples as f64 * n as f64 / full,
    );
}

fn main() {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    bench("fixture", &repo.join("fixtures/vdb/ls_sphere.vdb"));
    let shared: Option<PathBuf> = [repo.join("../shared"), PathBuf::from("/work/shared")]
        .into_iter()
        .find(|p| p.join("fixtures").is_dir());
    match shared {
        Some(s) => bench(
            "houdini",
            &s.join("fixtures/vdb/houdini_v222_half_ls_sphere.vdb"),
        ),
        None => println!("skipped: ../shared is not present (Houdini's sphere)"),
    }
}
