//! The light BVH (src/light/bvh.rs, docs/user/lights.md#many-lights): its
//! pmf is a distribution at every point and agrees with what it samples;
//! a many-light scene has the same mean with it as with the power picker,
//! in single scattering and in volpath (whose MIS reads the pmf of the
//! light a path meets); scenes below the threshold pick as before.

use glam::Vec3A;
use murk::film::Film;
use murk::light::pick::TREE_MIN_LIGHTS;
use murk::light::LightPick;
use murk::render::{render, Prepared, RenderSettings};

use crate::support::*;
use crate::support::{trial, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(tree_pmf_sums_to_one_and_matches_its_samples),
        trial!(many_lights_single_scatter_mean_matches_power_picker),
        trial!(many_lights_volpath_mean_matches_power_picker),
        trial!(few_lights_keep_the_power_picker_bit_for_bit),
    ]
}

/// `n` lights over the slab on a grid 0.5 apart at y = 1: points and
/// downward rects in turn, powers 1–5, and every kind once among the
/// first ones when `mixed` (spot, disk, sphere, cylinder, a distant light).
fn lights(n: usize, mixed: bool) -> String {
    let mut s = String::new();
    let side = (n as f32).sqrt().ceil() as usize;
    for k in 0..n {
        let (x, z) = (
            (k % side) as f32 * 0.5 - 0.25 * (side - 1) as f32,
            (k / side) as f32 * 0.5 - 0.25 * (side - 1) as f32,
        );
        let i = 1 + k % 5;
        let t = format!("transform = {{ translate = [{x}, 1, {z}], rotate = [-90, 0, 0] }}");
        let light = match (mixed, k) {
            (true, 1) => format!(
                "kind = \"spot\"\nfrom = [{x}, 1, {z}]\nto = [{x}, 0, {z}]\nintensity = [{i}, {i}, {i}]\nconeangle = 40\nconedelta = 10"
            ),
            (true, 2) => format!("kind = \"disk\"\nradius = 0.2\nintensity = {i}\n{t}"),
            (true, 3) => format!("kind = \"sphere\"\nradius = 0.1\nintensity = {i}\n{t}"),
            (true, 5) => format!("kind = \"cylinder\"\nradius = 0.05\nlength = 0.4\nintensity = {i}\n{t}"),
            (true, 7) => "kind = \"distant\"\ndirection = [0.2, -1, 0.1]\nL = [0.3, 0.3, 0.3]".into(),
            _ if k % 2 == 0 => format!(
                "kind = \"point\"\nposition = [{x}, 1, {z}]\nintensity = [{i}, {i}, {i}]"
            ),
            _ => format!("kind = \"rect\"\nsize = [0.3, 0.2]\nintensity = {i}\n{t}"),
        };
        s += &format!("[[light]]\n{light}\n");
    }
    s
}

/// A thin isotropic slab (4 × 0.1 × 4 m, τ = 0.02 across) under `n`
/// lights, seen from above at an angle, `w` × `w`.
fn slab(n: usize, integrator: &str, w: u32) -> String {
    slab_of(0.2, n, integrator, w)
}

/// `slab` with scattering coefficient `sigma_s`.
fn slab_of(sigma_s: f32, n: usize, integrator: &str, w: u32) -> String {
    format!(
        r#"
[camera]
from = [0, 3, -4]
to = [0, 0, 0]
fov = 50
[film]
width = {w}
height = {w}
[integrator]
{integrator}
[[volume]]
kind = "homogeneous"
min = [-2, -0.05, -2]
max = [2, 0.05, 2]
sigma_s = [{sigma_s}, {sigma_s}, {sigma_s}]
{}"#,
        lights(n, true)
    )
}

fn tree_pmf_sums_to_one_and_matches_its_samples() {
    let sc = scene(&slab(64, "kind = \"single\"", 2));
    let lights = murk::light::build(&sc);
    let pick = LightPick::new(&lights);
    assert!(pick.is_tree(), "64 lights pick by the BVH");
    let n = lights.len();
    // A fixed sequence of points over and around the slab, half of them
    // on a surface of some normal.
    let mut worst = 0.0f64;
    for k in 0..400u32 {
        let h = |a: u32| {
            ((k.wrapping_mul(2654435761).wrapping_add(a * 40503)) % 10007) as f32 / 10007.0
        };
        let p = Vec3A::new(6.0 * h(1) - 3.0, 3.0 * h(2) - 1.0, 6.0 * h(3) - 3.0);
        let nrm = if k % 2 == 0 {
            Vec3A::ZERO
        } else {
            Vec3A::new(h(4) - 0.5, h(5) - 0.5, h(6) - 0.5).normalize()
        };
        let sum: f64 = (0..n).map(|j| pick.pmf(j, n, p, nrm) as f64).sum();
        // A node whose children cannot light p loses its share: no light
        // is picked then (none that could light p goes without).
        assert!(sum < 1.0 + 1e-4, "at {p} n {nrm}: Σ pmf = {sum}");
        if p.y < 0.9 && nrm == Vec3A::ZERO {
            // Below every light: all of them can reach it.
            worst = worst.max((sum - 1.0).abs());
            assert!((sum - 1.0).abs() < 1e-4, "at {p}: Σ pmf = {sum}");
        }
        let m = if k % 5 == 0 { 1024 } else { 16 };
        let mut none = 0;
        for i in 0..m {
            let u = (i as f32 + h(7)) / m as f32;
            match pick.sample(u, n, p, nrm) {
                Some((j, pmf)) => {
                    assert_eq!(pmf, pick.pmf(j, n, p, nrm), "light {j} at {p}");
                    assert!(pmf > 0.0);
                }
                None => none += 1,
            }
        }
        if m == 1024 {
            let lost = none as f64 / m as f64;
            assert!(
                (lost - (1.0 - sum)).abs() < 0.01,
                "at {p}: {lost} picked none, Σ pmf {sum}"
            );
        }
    }
    eprintln!("64 lights, 400 points: below them |Σ pmf − 1| ≤ {worst:.2e}");
}

fn film_mean(f: &Film) -> f64 {
    f.pixels.iter().map(|p| p.beauty.x as f64).sum::<f64>() / f.pixels.len() as f64
}

/// Mean beauty of `toml` rendered with the picker it gets and with the
/// power picker forced, at `spp` (and whether the first was the BVH).
fn both_pickers(toml: &str, spp: u32) -> (f64, f64, bool) {
    let sc = scene(toml);
    let rs = RenderSettings {
        spp,
        seed: 5,
        crop: None,
        window: None,
    };
    let auto = Prepared::new(&sc).unwrap();
    let tree = auto.world.light_pick.is_tree();
    let (a, _) = render(&auto, &rs, &|_, _| {}).unwrap();
    let mut power = Prepared::new(&sc).unwrap();
    power.world.light_pick = LightPick::power(&power.world.lights);
    let (b, _) = render(&power, &rs, &|_, _| {}).unwrap();
    (film_mean(&a), film_mean(&b), tree)
}

fn many_lights_single_scatter_mean_matches_power_picker() {
    let (tree, power, is_tree) = both_pickers(&slab(64, "kind = \"single\"\nstep = 0.02", 8), 256);
    assert!(is_tree);
    let r = tree / power;
    eprintln!("single, 64 lights: BVH {tree:.6e}, power {power:.6e}, ratio {r:.4}");
    assert!((r - 1.0).abs() < 0.015, "{r}");
}

fn many_lights_volpath_mean_matches_power_picker() {
    // Denser than `slab` (τ = 0.4 across): volpath collides in it often.
    let toml = slab_of(4.0, 64, "kind = \"volpath\"\nmax_depth = 3", 16);
    let (tree, power, is_tree) = both_pickers(&toml, 2048);
    assert!(is_tree);
    let r = tree / power;
    eprintln!("volpath, 64 lights: BVH {tree:.6e}, power {power:.6e}, ratio {r:.4}");
    assert!((r - 1.0).abs() < 0.015, "{r}");
}

fn few_lights_keep_the_power_picker_bit_for_bit() {
    // Below the threshold the picker is the power picker, image for image;
    // at it, the BVH.
    let few = TREE_MIN_LIGHTS - 1;
    let toml = slab(few, "kind = \"single\"\nstep = 0.05", 4);
    let sc = scene(&toml);
    let rs = RenderSettings {
        spp: 4,
        seed: 3,
        crop: None,
        window: None,
    };
    let auto = Prepared::new(&sc).unwrap();
    assert!(!auto.world.light_pick.is_tree(), "{few} lights");
    let mut power = Prepared::new(&sc).unwrap();
    power.world.light_pick = LightPick::power(&power.world.lights);
    let (a, _) = render(&auto, &rs, &|_, _| {}).unwrap();
    let (b, _) = render(&power, &rs, &|_, _| {}).unwrap();
    for (p, q) in a.pixels.iter().zip(&b.pixels) {
        assert_eq!(p.beauty.to_array(), q.beauty.to_array());
    }
    let at = murk::light::build(&scene(&slab(TREE_MIN_LIGHTS + 1, "kind = \"single\"", 2)));
    // One of them is the distant light, outside the tree.
    assert!(LightPick::new(&at).is_tree());
    let below = murk::light::build(&scene(&slab(TREE_MIN_LIGHTS, "kind = \"single\"", 2)));
    assert!(!LightPick::new(&below).is_tree());
}
