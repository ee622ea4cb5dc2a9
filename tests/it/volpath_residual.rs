//! Residual ratio tracking (Novák et al. 2014; volpath's shadow rays and
//! camera transmittance over a dense grid's per-cell minimum,
//! `integrator/volpath/tracking/single_grid.rs`): transmittance follows
//! Beer's law (exactly where the control is the whole density), a linear
//! ramp's closed form within noise, and a lumpy cloud under a sun and a
//! sky renders to the same mean as plain ratio tracking.

use std::sync::Arc;

use glam::Vec3A;

use crate::support::*;
use murk::render::{render, Prepared, RenderSettings};
use murk::volume::{DenseGrid, Density};

use crate::support::{trial, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(a_uniform_grid_gives_beers_law_exactly),
        trial!(a_ramp_gives_its_closed_form_transmittance),
        trial!(residual_tracking_keeps_the_mean_of_plain_ratio_tracking),
    ]
}

/// A box [−1, 1]³ of a dense n³ grid whose voxel (i, j, k) holds
/// `f(i, j, k)`, σa 0.4 and σs 1.6 at density 1, seen along +x by a
/// narrow camera (every ray crosses the box's full 2 units in x), under
/// `lights`.
fn box_scene(n: usize, f: impl Fn(usize, usize, usize) -> f32, lights: &str) -> murk::scene::Scene {
    let mut s = scene(&format!(
        r#"
[camera]
from = [-3, 0, 0]
to = [0, 0, 0]
fov = 0.5
handedness = "right"
[film]
width = 4
height = 4
[integrator]
kind = "volpath"
max_depth = 16
[[volume]]
kind = "homogeneous"
min = [-1, -1, -1]
max = [1, 1, 1]
sigma_a = [0.4, 0.4, 0.4]
sigma_s = [1.6, 1.6, 1.6]
{lights}
"#
    ));
    let mut data = Vec::with_capacity(n * n * n);
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                data.push(f(i, j, k));
            }
        }
    }
    s.volumes[0].density = Density::Dense(DenseGrid::new([n; 3], data, "test").unwrap());
    s
}

fn settings(spp: u32, seed: u64) -> RenderSettings {
    RenderSettings {
        spp,
        seed,
        crop: None,
        window: None,
    }
}

/// The camera transmittance AOV of every pixel (grey: its y channel).
fn transmittances(prep: &Prepared, spp: u32, seed: u64) -> Vec<f64> {
    let film = render(prep, &settings(spp, seed), &|_, _| {}).unwrap().0;
    film.pixels
        .iter()
        .map(|p| p.transmittance.y as f64)
        .collect()
}

/// The grid's majorant keeps a per-cell minimum (the residual tracker's
/// control), so the renders below do track the residual.
fn has_control(prep: &Prepared) -> bool {
    prep.world.medium.regions[0]
        .majorant
        .as_ref()
        .is_some_and(|m| m.has_min())
}

/// The same prepared scene with plain ratio tracking (no control).
fn plain(prep: &mut Prepared) {
    for r in &mut prep.world.medium.regions {
        if let Some(m) = &r.majorant {
            r.majorant = Some(Arc::new(m.without_min()));
        }
    }
}

fn mean_and_error(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0);
    (m, (var / n).sqrt())
}

/// Density 0.7 everywhere: each cell's minimum is its maximum, the residual
/// is zero, and every camera ray's transmittance is e^(−σt·0.7·2) with no
/// tentative collision at all (homogeneous Beer's law), to f32 rounding and
/// the rays' obliquity (within 0.35° of the axis: 2e-5 of their length).
fn a_uniform_grid_gives_beers_law_exactly() {
    let prep = Prepared::new(&box_scene(16, |_, _, _| 0.7, "")).unwrap();
    assert!(has_control(&prep));
    let want = (-2.0f64 * 0.7 * 2.0).exp();
    for t in transmittances(&prep, 16, 1) {
        assert!((t - want).abs() < 1e-4 * want, "{t} vs {want}");
    }
}

/// Density a + b·i along x (0.2 to 1.0): trilinear lookups follow the
/// ramp between the voxel centres and clamp to the border voxels in the
/// half voxels outside them, so with v = (x + 1)/2·n − ½ the optical depth
/// across the box is σt·(2/n)·∫ a + b·clamp(v, 0, n − 1) dv over
/// [−½, n − ½] = σt·(2a + b·(n − 1)). Both trackers' mean transmittance
/// is e^(−τ) within noise, the residual one's with less noise.
fn a_ramp_gives_its_closed_form_transmittance() {
    let n = 32;
    let (a, b) = (0.2f64, 0.8 / (n - 1) as f64);
    let ramp = move |i: usize, _: usize, _: usize| (a + b * i as f64) as f32;
    let want = (-2.0 * (2.0 * a + b * (n - 1) as f64)).exp();
    let mut errors = [0.0; 2];
    for (plain_tracking, error) in [false, true].into_iter().zip(&mut errors) {
        let mut prep = Prepared::new(&box_scene(n, ramp, "")).unwrap();
        assert!(has_control(&prep));
        if plain_tracking {
            plain(&mut prep);
        }
        let (m, e) = mean_and_error(&transmittances(&prep, 2048, 7));
        assert!(
            (m - want).abs() < 4.0 * e + 1e-4 * want,
            "plain {plain_tracking}: {m} ± {e} vs e^-τ = {want}"
        );
        *error = e;
    }
    assert!(errors[0] < errors[1], "noise {errors:?}");
}

/// A lumpy cloud (a smooth bump over a floor of density, so cells' minima
/// are well above 0) under a sun and a sky: shadow rays and the camera ray
/// track the residual, and the sky's MIS weighs the paths' null collisions
/// by the residual's density; the image keeps plain ratio tracking's mean
/// (beauty and transmittance), within the noise across seeds.
fn residual_tracking_keeps_the_mean_of_plain_ratio_tracking() {
    let n = 24;
    let lumpy = move |i: usize, j: usize, k: usize| {
        let p = Vec3A::new(i as f32, j as f32, k as f32) / (n - 1) as f32 * 2.0 - Vec3A::ONE;
        let bump = 0.3 + 1.2 * (-2.5 * p.length_squared()).exp();
        0.5 * (bump + 0.2 * (7.0 * p.x).sin() * (5.0 * p.y).cos())
    };
    let lights = r#"
[[light]]
kind = "distant"
direction = [0.3, -0.6, 0.7]
L = [3.0, 3.0, 3.0]
[[light]]
kind = "environment"
radiance = [0.2, 0.2, 0.2]
"#;
    let scene = box_scene(n, lumpy, lights);
    let residual = Prepared::new(&scene).unwrap();
    assert!(has_control(&residual));
    let mut plain_prep = Prepared::new(&scene).unwrap();
    plain(&mut plain_prep);
    // Per seed, the image means of the beauty and the transmittance.
    let means = |prep: &Prepared, seeds: std::ops::Range<u64>| -> (Vec<f64>, Vec<f64>) {
        seeds
            .map(|seed| {
                let film = render(prep, &settings(256, seed), &|_, _| {}).unwrap().0;
                let k = film.pixels.len() as f64;
                let b = film.pixels.iter().map(|p| p.beauty.y as f64).sum::<f64>() / k;
                let t = film
                    .pixels
                    .iter()
                    .map(|p| p.transmittance.y as f64)
                    .sum::<f64>()
                    / k;
                (b, t)
            })
            .unzip()
    };
    let (rb, rt) = means(&residual, 0..6);
    let (pb, pt) = means(&plain_prep, 10..16);
    for (what, r, p) in [("beauty", &rb, &pb), ("transmittance", &rt, &pt)] {
        let ((mr, er), (mp, ep)) = (mean_and_error(r), mean_and_error(p));
        let tol = 4.0 * (er * er + ep * ep).sqrt();
        assert!(
            (mr - mp).abs() < tol,
            "{what}: residual {mr} ± {er}, plain {mp} ± {ep}"
        );
        assert!(mr > 0.0 && tol < 0.1 * mr, "{what}: noise {tol} of {mr}");
    }
}
