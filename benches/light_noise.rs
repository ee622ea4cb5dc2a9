//! `cargo bench --bench light_noise [-- volume|rect|many]`: noise at equal
//! time of two light-sampling strategies against each other, each against
//! a high-spp reference. Not run in CI.
//!
//! `volume`: volpath with next-event estimation towards emitting volumes
//! against without it (paths alone meeting the emission), on a fire
//! lighting a separate smoke. The fire is a 64³ ball (a density grid, and
//! a temperature grid of 800–2000 K put into the parsed scene,
//! `normalize = false` so the hot core dominates; absorbing, not
//! scattering) beside a 64³ cloud of smoke it lights, 96×64, volpath to
//! depth 8. The reference is NEE.
//!
//! `rect`: a 2 × 2 m rect light 0.3 m above a scattering slab, sampled
//! by spherical rectangles (Ureña et al. 2013), against the same quad as an
//! emissive mesh, which is sampled uniformly by area (`light/mesh.rs`;
//! black, so it only emits; the two agree in the mean,
//! tests/it/light_emissive.rs), volpath, 96×64. The reference is the rect.
//!
//! `many`: `MURK_BENCH_LIGHTS` (default 64) point and rect lights spread
//! on a grid over an 8 × 1 × 8 m scattering slab, picked by the light
//! BVH (Conty Estevez & Kulla 2018, `light/bvh.rs`) against by power
//! (`light/pick.rs`), volpath to depth 4, 96×64. The reference is the BVH.
//!
//! The reference renders at `MURK_BENCH_REF_SPP` (default 4096) samples
//! per pixel; each variant at three spp on 2 threads (best of
//! `MURK_BENCH_RUNS`, default 3), reporting its rel-RMSE (RMSE over the
//! reference's mean) of the scattered light (single + multiple scatter
//! AOVs: what the light gives the medium) and of the beauty, its time, and
//! each rel-RMSE scaled to one second (error ∝ 1/√time): the noise at
//! equal time.

use std::path::Path;
use std::time::Instant;

use murk::film::Film;
use murk::import::scene_file::parse_scene;
use murk::integrator::IntegratorState;
use murk::light::LightPick;
use murk::render::{render, Prepared, RenderSettings};
use murk::volume::{DenseGrid, Density, Emission};

/// `f` at the voxel centres of an n³ grid over [−1, 1]³ (x fastest).
fn values(n: usize, f: impl Fn([f32; 3]) -> f32) -> Vec<f32> {
    let mut v = Vec::with_capacity(n * n * n);
    for z in 0..n {
        for y in 0..n {
            for x in 0..n {
                v.push(f([x, y, z].map(|c| (c as f32 + 0.5) / n as f32 * 2.0 - 1.0)));
            }
        }
    }
    v
}

/// `values` written as a raw f32 file in `dir`; its path.
fn grid(dir: &Path, name: &str, n: usize, f: impl Fn([f32; 3]) -> f32) -> String {
    let bytes: Vec<u8> = values(n, f).iter().flat_map(|v| v.to_le_bytes()).collect();
    let path = dir.join(name);
    std::fs::write(&path, bytes).unwrap();
    path.display().to_string()
}

fn fire_scene(dir: &Path) -> murk::scene::Scene {
    let n = 64;
    let len = |p: [f32; 3]| (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
    let wobble = |p: [f32; 3]| 0.15 * (5.0 * p[0]).sin() * (4.0 * p[1]).cos() * (3.0 * p[2]).sin();
    let fire = grid(dir, "fire.raw", n, |p| {
        ((1.0 - (len(p) + wobble(p)) / 0.8) * 3.0).clamp(0.0, 1.0)
    });
    let smoke = grid(dir, "smoke.raw", n, |p| {
        let q = [p[0], p[1] / 0.7, p[2]];
        ((1.0 - (len(q) + wobble(q)) / 0.9) * 2.0).clamp(0.0, 1.0)
    });
    let text = format!(
        r#"
[camera]
from = [0.4, 0.3, -6]
to = [0.4, 0, 0]
fov = 36
[film]
width = 96
height = 64
[integrator]
kind = "volpath"
max_depth = 8
[[volume]]
name = "fire"
kind = "grid"
min = [-1.6, -0.5, -0.5]
max = [-0.6, 0.5, 0.5]
density = {{ raw = {fire:?}, dims = [{n}, {n}, {n}] }}
sigma_a = [1, 1, 1]
sigma_s = [0, 0, 0]
emission = {{ kind = "blackbody", temperature = 1500, normalize = false, intensity = 0.01 }}
[[volume]]
name = "smoke"
kind = "grid"
min = [-0.2, -1, -1]
max = [1.8, 1, 1]
density = {{ raw = {smoke:?}, dims = [{n}, {n}, {n}] }}
sigma_a = [0.2, 0.2, 0.2]
sigma_s = [4, 4, 4]
phase = {{ kind = "hg", g = 0.4 }}
"#
    );
    let mut scene = parse_scene(&text, Path::new("bench.toml"), dir).unwrap();
    // A raw source has no second grid: the temperature field goes in here.
    let t = values(n, |p| 800.0 + 1200.0 * (1.0 - len(p) / 0.8).clamp(0.0, 1.0));
    let Emission::Blackbody(b) = &mut scene.volumes[0].emission else {
        unreachable!()
    };
    b.temperature = Density::Dense(DenseGrid::new([n; 3], t, "temperature").unwrap());
    b.scale = 1.0;
    b.offset = 0.0;
    scene
}

fn prepared(scene: &murk::scene::Scene, nee: bool) -> Prepared {
    let mut prep = Prepared::new(scene).unwrap();
    if let IntegratorState::Volpath(vs) = &mut prep.state {
        if !nee {
            vs.emitters = Default::default();
        }
    }
    prep
}

fn run(prep: &Prepared, spp: u32, seed: u64) -> (Film, f64) {
    let rs = RenderSettings {
        spp,
        seed,
        crop: None,
        window: None,
    };
    let start = Instant::now();
    let (film, _) = render(prep, &rs, &|_, _| {}).unwrap();
    (film, start.elapsed().as_secs_f64())
}

/// The light the fire gives the smoke (and itself): the scattering AOVs.
fn lit(p: &murk::film::AovSample) -> glam::Vec3A {
    p.single_scatter + p.multiple_scatter
}

fn mean(f: &Film, v: impl Fn(&murk::film::AovSample) -> glam::Vec3A) -> f64 {
    f.pixels.iter().map(|p| v(p).x as f64).sum::<f64>() / f.pixels.len() as f64
}

/// RMSE of `v` over the reference's mean of it.
fn rel_rmse(a: &Film, r: &Film, v: impl Fn(&murk::film::AovSample) -> glam::Vec3A) -> f64 {
    let mse = a
        .pixels
        .iter()
        .zip(&r.pixels)
        .map(|(p, q)| ((v(p) - v(q)).length_squared() / 3.0) as f64)
        .sum::<f64>()
        / a.pixels.len() as f64;
    mse.sqrt() / mean(r, &v)
}

/// The rect light, or the same quad as a black emissive mesh.
fn rect_scene(dir: &Path, mesh: bool) -> murk::scene::Scene {
    // Counter-clockwise seen from below: the front faces look down (−Z).
    std::fs::write(
        dir.join("quad.obj"),
        "o lamp\nv -1 -1 0.6\nv -1 1 0.6\nv 1 1 0.6\nv 1 -1 0.6\nf 1 2 3\nf 1 3 4\n",
    )
    .unwrap();
    let light = if mesh {
        "[[mesh]]\nfile = \"quad.obj\"\nmaterial = { kind = \"diffuse\", color = [0, 0, 0] }\n\
         emission = { intensity = 4 }\n"
    } else {
        "[[light]]\nkind = \"rect\"\nsize = [2, 2]\nintensity = 4\n\
         transform = { translate = [0, 0, 0.6] }\n"
    };
    let text = format!(
        r#"
[camera]
from = [0, -4.5, -1.2]
to = [0, 0, 0]
fov = 40
[film]
width = 96
height = 64
[integrator]
kind = "volpath"
max_depth = 8
[[volume]]
kind = "homogeneous"
min = [-1.2, -1.2, -0.3]
max = [1.2, 1.2, 0.3]
sigma_a = [0.1, 0.1, 0.1]
sigma_s = [2, 2, 2]
{light}"#
    );
    parse_scene(&text, Path::new("bench.toml"), dir).unwrap()
}

/// `n` lights on a grid over the slab (0.5 thick): points 0.3–0.5 above
/// it, rects 0.5 above facing down, intensities 1–5 (none inside: a point
/// light in a medium gives either picker unbounded variance).
fn many_scene(dir: &Path, n: usize) -> murk::scene::Scene {
    let side = (n as f32).sqrt().ceil() as usize;
    let mut lights = String::new();
    for k in 0..n {
        let at = |c: usize| (c as f32 + 0.5) / side as f32 * 7.0 - 3.5;
        let (x, z) = (at(k % side), at(k / side));
        let i = 1 + k % 5;
        lights += &if k % 2 == 0 {
            let y = 0.8 + 0.05 * ((k * 7) % 5) as f32;
            format!("[[light]]\nkind = \"point\"\nposition = [{x}, {y}, {z}]\nintensity = [{i}, {i}, {i}]\n")
        } else {
            format!(
                "[[light]]\nkind = \"rect\"\nsize = [0.4, 0.4]\nintensity = {}\n\
                 transform = {{ translate = [{x}, 1, {z}], rotate = [-90, 0, 0] }}\n",
                4 * i
            )
        };
    }
    let text = format!(
        r#"
[camera]
from = [0, 4, -7]
to = [0, 0, 0]
fov = 55
[film]
width = 96
height = 64
[integrator]
kind = "volpath"
max_depth = 4
[[volume]]
kind = "homogeneous"
min = [-4, -0.5, -4]
max = [4, 0.5, 4]
sigma_a = [0.1, 0.1, 0.1]
sigma_s = [1, 1, 1]
{lights}"#
    );
    parse_scene(&text, Path::new("bench.toml"), dir).unwrap()
}

/// `scene` prepared with the light BVH (`tree`) or the power picker.
fn picked(scene: &murk::scene::Scene, tree: bool) -> Prepared {
    let mut prep = Prepared::new(scene).unwrap();
    let lights = &prep.world.lights;
    prep.world.light_pick = if tree {
        LightPick::tree(lights)
    } else {
        LightPick::power(lights)
    };
    prep
}

/// Render both variants at `spps` against `reference`, as a table.
fn compare(variants: [(&str, &Prepared); 2], reference: &Film, spps: [u32; 3], runs: u32) {
    println!(
        "mean beauty {:.5}, mean scattered {:.5}",
        mean(reference, |p| p.beauty),
        mean(reference, lit)
    );
    println!("| variant | spp | time (s) | rel-RMSE scattered | at 1 s | rel-RMSE beauty | at 1 s | mean scattered |");
    println!("| --- | --- | --- | --- | --- | --- | --- | --- |");
    for spp in spps {
        for (name, prep) in variants {
            let mut best = f64::INFINITY;
            let mut film = None;
            for _ in 0..runs {
                let (f, t) = run(prep, spp, 7);
                best = best.min(t);
                film = Some(f);
            }
            let f = film.unwrap();
            let e = rel_rmse(&f, reference, lit);
            let eb = rel_rmse(&f, reference, |p| p.beauty);
            println!(
                "| {name} | {spp} | {best:.3} | {:.2} % | {:.2} % | {:.2} % | {:.2} % | {:.5} |",
                100.0 * e,
                100.0 * e * best.sqrt(),
                100.0 * eb,
                100.0 * eb * best.sqrt(),
                mean(&f, lit)
            );
        }
    }
}

fn main() {
    let env = |k: &str, d: u32| {
        std::env::var(k)
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(d)
    };
    let ref_spp = env("MURK_BENCH_REF_SPP", 4096);
    let runs = env("MURK_BENCH_RUNS", 3);
    let which: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| a == "volume" || a == "rect" || a == "many")
        .collect();
    let on = |k: &str| which.is_empty() || which.iter().any(|a| a == k);
    let n_lights = env("MURK_BENCH_LIGHTS", 64) as usize;
    let dir = tempfile::tempdir().unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    pool.install(|| {
        if on("volume") {
            let scene = fire_scene(dir.path());
            let with = prepared(&scene, true);
            let without = prepared(&scene, false);
            if let IntegratorState::Volpath(vs) = &with.state {
                println!("volume: emitting cells: {}", vs.emitters.cell_count());
            }
            let (reference, t) = run(&with, ref_spp, 1 << 20);
            println!("volume: reference NEE, {ref_spp} spp, {t:.1} s");
            compare(
                [("NEE", &with), ("none", &without)],
                &reference,
                [16, 64, 256],
                runs,
            );
        }
        if on("rect") {
            let rect = prepared(&rect_scene(dir.path(), false), true);
            let quad = prepared(&rect_scene(dir.path(), true), true);
            let (reference, t) = run(&rect, ref_spp, 1 << 20);
            println!("rect: reference spherical rectangle, {ref_spp} spp, {t:.1} s");
            compare(
                [("spherical rect", &rect), ("uniform area", &quad)],
                &reference,
                [4, 16, 64],
                runs,
            );
        }
        if on("many") {
            let scene = many_scene(dir.path(), n_lights);
            let tree = picked(&scene, true);
            let power = picked(&scene, false);
            let (reference, t) = run(&tree, ref_spp, 1 << 20);
            println!("many: {n_lights} lights, reference light BVH, {ref_spp} spp, {t:.1} s");
            compare(
                [("light BVH", &tree), ("power", &power)],
                &reference,
                [4, 16, 64],
                runs,
            );
        }
    });
}
