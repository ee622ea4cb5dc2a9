//! volpath's light pick by contribution (docs/user/sampling.md#light-strategy,
//! `integrator/volpath/light_pick.rs`): at a medium vertex a delta light
//! is drawn by the phase function towards it × its irradiance, a sky by its
//! mean radiance. Single scattering from a sun and a point light through a
//! forward-scattering box keeps its quadrature (the pick changes the
//! noise, not the mean), and at the forward peak, where the pick favours
//! the sun, one light per vertex is nearly as quiet as every light. The
//! shadow rays' roulette scaled by what the drawn light is worth
//! (`nee::transmittance_to`) keeps the mean of deep multiple scattering.

use std::f64::consts::PI;

use crate::support::*;

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(single_scattering_from_two_delta_lights_keeps_its_quadrature),
        trial!(the_pick_favours_the_sun_where_the_phase_peaks),
        trial!(the_worth_scaled_roulette_keeps_the_mean_of_multiple_scattering),
    ]
}

const G: f64 = 0.8;
const SIGMA_S: f64 = 0.9;
const SIGMA_A: f64 = 0.1;
/// Towards the sun, travelling along −TO_SUN.
const TO_SUN: [f64; 3] = [0.3, 0.4, -0.866_025_4];
const POINT: [f64; 3] = [2.5, -1.5, 0.5];
const POINT_I: f64 = 6.0;
const SUN_E: f64 = 2.0;

/// A 1-pixel camera looking down +z through the centre of the unit box
/// [−1, 1]³, HG `G`, lit by the sun and a point light (and the sky when
/// `sky`).
fn toml(max_depth: u32, to_sun: [f64; 3], sky: bool) -> String {
    let n = (to_sun[0] * to_sun[0] + to_sun[1] * to_sun[1] + to_sun[2] * to_sun[2]).sqrt();
    let d = to_sun.map(|c| -c / n);
    let sky = if sky {
        "[[light]]\nkind = \"environment\"\nradiance = [0.3, 0.3, 0.3]\n"
    } else {
        ""
    };
    format!(
        r#"[camera]
from = [0, 0, -5]
to = [0, 0, 0]
fov = 0.05
[film]
width = 1
height = 1
[integrator]
kind = "volpath"
max_depth = {max_depth}
[[volume]]
kind = "homogeneous"
min = [-1, -1, -1]
max = [1, 1, 1]
sigma_a = [{SIGMA_A}, {SIGMA_A}, {SIGMA_A}]
sigma_s = [{SIGMA_S}, {SIGMA_S}, {SIGMA_S}]
phase = {{ kind = "hg", g = {G} }}
[[light]]
kind = "distant"
direction = [{}, {}, {}]
L = [{SUN_E}, {SUN_E}, {SUN_E}]
[[light]]
kind = "point"
position = [{}, {}, {}]
intensity = [{POINT_I}, {POINT_I}, {POINT_I}]
{sky}"#,
        d[0], d[1], d[2], POINT[0], POINT[1], POINT[2]
    )
}

fn hg(cos: f64) -> f64 {
    (1.0 - G * G) / (4.0 * PI * (1.0 + G * G - 2.0 * G * cos).powf(1.5))
}

/// Distance from `x` (inside the unit box) to its boundary along unit `w`.
fn exit(x: [f64; 3], w: [f64; 3]) -> f64 {
    (0..3)
        .filter(|&i| w[i] != 0.0)
        .map(|i| ((w[i].signum() - x[i]) / w[i]).max(0.0))
        .fold(f64::INFINITY, f64::min)
}

/// Single scattering along the centre ray by the midpoint rule:
/// ∫ σs e^(−σt s) [p(cos θs) E e^(−σt ℓs) + p(cos θp) I/r² e^(−σt ℓp)] ds.
fn quadrature(to_sun: [f64; 3]) -> f64 {
    let st = SIGMA_S + SIGMA_A;
    let n = (to_sun.iter().map(|c| c * c).sum::<f64>()).sqrt();
    let ws = to_sun.map(|c| c / n);
    let steps = 20_000;
    let h = 2.0 / steps as f64;
    (0..steps)
        .map(|k| {
            let s = (k as f64 + 0.5) * h;
            let x = [0.0, 0.0, -1.0 + s];
            let sun = hg(ws[2]) * SUN_E * (-st * exit(x, ws)).exp();
            let v = [POINT[0] - x[0], POINT[1] - x[1], POINT[2] - x[2]];
            let r2 = v.iter().map(|c| c * c).sum::<f64>();
            let wp = v.map(|c| c / r2.sqrt());
            let point = hg(wp[2]) * POINT_I / r2 * (-st * exit(x, wp)).exp();
            SIGMA_S * (-st * s).exp() * (sun + point) * h
        })
        .sum()
}

/// The pixel's single scattering over `seeds` renders: mean and standard
/// error.
fn single(toml: &str, spp: u32, seeds: std::ops::Range<u64>) -> (f64, f64) {
    let s = scene(toml);
    let v: Vec<f64> = seeds
        .map(|seed| render_scene(&s, spp, seed, None).pixels[0].single_scatter.y as f64)
        .collect();
    mean_and_error(&v)
}

fn single_scattering_from_two_delta_lights_keeps_its_quadrature() {
    // The sun ahead of the camera ray (forward peak, cos θ 0.87) and
    // behind it (backward, the point light then gets most vertices).
    for to_sun in [[0.3, 0.4, 0.866_025_4], TO_SUN] {
        let want = quadrature(to_sun);
        let (got, err) = single(&toml(1, to_sun, false), 4096, 0..8);
        eprintln!(
            "to_sun {to_sun:?}: single_scatter {got:.5} ± {err:.5}, quadrature {want:.5} ({:+.2} σ)",
            (got - want) / err
        );
        assert!((got - want).abs() < 4.0 * err, "{got} ± {err} vs {want}");
        assert!(err < 0.01 * want, "noise {err} of {want}");
    }
}

fn the_pick_favours_the_sun_where_the_phase_peaks() {
    // The camera looks into the sun through the box: nearly all single
    // scattering is the sun's forward peak, so the pick sends nearly every
    // vertex's one shadow ray to the sun, and the sky's share is found by
    // phase sampling as well.
    let to_sun = [0.1, 0.15, 0.98];
    let spread = |strategy: &str| {
        let t = toml(1, to_sun, true).replace(
            "max_depth = 1",
            &format!("max_depth = 1\nlight_strategy = \"{strategy}\""),
        );
        single(&t, 256, 0..24)
    };
    let ((one, e_one), (all, e_all)) = (spread("one"), spread("all"));
    eprintln!("single_scatter: one {one:.5} ± {e_one:.5}, all {all:.5} ± {e_all:.5}");
    let e = (e_one * e_one + e_all * e_all).sqrt();
    assert!((one - all).abs() < 4.0 * e, "{one} vs {all}");
    // Uniformly (a third of the vertices each, at three times the weight)
    // it was 4.1x as noisy as sampling every light; by contribution the
    // sun gets ~92 % of them.
    assert!(e_one < 1.5 * e_all, "one {e_one} against all {e_all}");
}

fn the_worth_scaled_roulette_keeps_the_mean_of_multiple_scattering() {
    // An optically thick (τ = 20 across), albedo-0.99 HG box under a sun
    // behind the camera (120° from its ray) and a sky: one light per vertex, drawn by
    // contribution, plays its shadow ray's roulette on the estimate × the
    // light's worth there (from ~1/15 in the phase's backward tail to ~45
    // at its peak); every light per vertex plays it on the estimate alone.
    // Two roulettes of one unbiased estimator: the same mean.
    let t = |strategy: &str| {
        toml(128, [0.3, 0.8, -0.5], true)
            .replace(
                "max_depth = 128",
                &format!("max_depth = 128\nlight_strategy = \"{strategy}\""),
            )
            .replace("sigma_s = [0.9, 0.9, 0.9]", "sigma_s = [9.9, 9.9, 9.9]")
    };
    let beauty = |toml: &str| {
        let s = scene(toml);
        let v: Vec<f64> = (0..32)
            .map(|seed| {
                let p = &render_scene(&s, 4096, seed, None).pixels[0];
                (p.single_scatter.y + p.multiple_scatter.y) as f64
            })
            .collect();
        mean_and_error(&v)
    };
    let ((one, e_one), (all, e_all)) = (beauty(&t("one")), beauty(&t("all")));
    let e = (e_one * e_one + e_all * e_all).sqrt();
    eprintln!(
        "scatter: one {one:.5} ± {e_one:.5}, all {all:.5} ± {e_all:.5} ({:+.2} σ)",
        (one - all) / e
    );
    assert!(
        (one - all).abs() < 4.0 * e,
        "{one} ± {e_one} vs {all} ± {e_all}"
    );
    // Tight enough that a 3 % bias fails.
    assert!(e < 0.008 * all, "noise {e} of {all}");
}
