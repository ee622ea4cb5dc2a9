//! `cargo bench --bench render`: samples/s and ray-march steps/s of the
//! emission integrator over a 128³ grid (256×256, 16 spp) on 1 and 2 threads,
//! and of the single-scattering benchmark scene when ../shared is present.

use std::path::Path;
use std::time::Instant;

use murk::import::scene_file::{load_scene, parse_scene};
use murk::render::{render, Prepared, RenderSettings};

fn grid_scene(dir: &Path) -> murk::scene::Scene {
    // A smooth cloud over 128³ voxels, written to a raw file once.
    let n = 128usize;
    let raw = dir.join("cloud_128.raw");
    let mut bytes = Vec::with_capacity(n * n * n * 4);
    for z in 0..n {
        for y in 0..n {
            for x in 0..n {
                let p = [x, y, z].map(|v| (v as f32 + 0.5) / n as f32 * 2.0 - 1.0);
                let r = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
                let wobble = 0.15 * (5.0 * p[0]).sin() * (4.0 * p[1]).cos() * (3.0 * p[2]).sin();
                let d = (1.0 - (r + wobble) / 0.9).clamp(0.0, 1.0);
                bytes.extend_from_slice(&d.to_le_bytes());
            }
        }
    }
    std::fs::write(&raw, bytes).unwrap();
    let text = format!(
        r#"
[camera]
from = [0, 0.5, -4]
to = [0, 0, 0]
fov = 35
[film]
width = 256
height = 256
spp = 16
[integrator]
kind = "emission"
step = 0.02
[[volume]]
kind = "grid"
min = [-1, -1, -1]
max = [1, 1, 1]
sigma_a = [1, 1, 1]
le = [1, 0.6, 0.3]
density = {{ raw = {raw:?}, dims = [128, 128, 128] }}
"#
    );
    parse_scene(&text, Path::new("bench.toml"), dir).unwrap()
}

fn bench(name: &str, scene: &murk::scene::Scene, threads: usize) {
    let prep = Prepared::new(scene).unwrap();
    let rs = RenderSettings {
        spp: scene.film.spp,
        seed: 0,
        crop: None,
        window: None,
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let start = Instant::now();
    let (film, stats) = pool.install(|| render(&prep, &rs, &|_, _| {})).unwrap();
    let secs = start.elapsed().as_secs_f64();
    let mean: f64 =
        film.pixels.iter().map(|p| p.beauty.x as f64).sum::<f64>() / film.pixels.len() as f64;
    println!(
        "{name:<28} threads {threads}: {secs:7.3} s  {:>12.0} samples/s  {:>14.0} steps/s  {:>12.0} shadow rays/s  mean {mean:.6}",
        stats.samples as f64 / secs,
        stats.steps as f64 / secs,
        stats.shadow_rays as f64 / secs,
    );
}

fn main() {
    let dir = tempfile::tempdir().unwrap();
    let scene = grid_scene(dir.path());
    for t in [1, 2] {
        bench("emission, 128^3 grid", &scene, t);
    }
    let shared = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/bench/smoke64.toml");
    match load_scene(&shared) {
        Ok(mut smoke) => {
            // pbrt-v2's LookAt, as the pbrt-v2 timing (`render --handedness left`).
            smoke.camera.handedness = murk::scene::Handedness::Left;
            for t in [1, 2] {
                bench("single, shared smoke64", &smoke, t);
            }
        }
        Err(e) => println!("skipped smoke64: {e}"),
    }
}
