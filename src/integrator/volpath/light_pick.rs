//! Which light a medium vertex samples, by its unshadowed contribution
//! there: a delta light by the phase function towards it × the irradiance
//! it brings, an environment by its mean radiance (what ∫ p·L dω gives
//! for a constant sky, ∫ p dω = 1). An estimator picked in proportion to
//! what it returns loses the pick's variance; the uniform pick sent half a
//! cloud's vertices to a dim sky and gave the sun's forward peak (HG
//! g = 0.8: 45× the isotropic value) no more than its backward tail
//! (Veach 1997 §9.2's one-sample model with a vertex-dependent choice,
//! pbrt-v4 §12.6's light samplers; benches/README.md#the-light-pick-by-contribution-2026-12-25-vol30).
//!
//! Only where every light is a point, spot, distant or environment light:
//! the light a path can hit (the environment) then has a probability that
//! the vertex's sum of weights alone gives back (`PathState::light_norm`),
//! for its MIS weight. Area, mesh and soft-sun lights keep `LightPick`'s.

use std::f32::consts::{FRAC_1_PI, PI};

use glam::Vec3A;

use super::avg;
use super::phase_mix::PhaseMix;
use crate::light::Light;

/// The most lights the pick weighs (more: `LightPick`'s).
pub const MAX_LIGHTS: usize = 8;

/// Directions of the mean over an environment map (equal-area cells).
const MEAN_ROWS: usize = 32;
const MEAN_COLS: usize = 64;

/// The lights' weights that do not depend on the vertex.
#[derive(Clone, Debug)]
pub struct PhasePick {
    /// Per light: the mean radiance (channel average) of an environment;
    /// None for a delta light, weighed at each vertex.
    env_mean: Vec<Option<f32>>,
}

impl PhasePick {
    /// The pick for `lights`, None unless there are two to `MAX_LIGHTS`
    /// and each is a point, spot, distant or environment light.
    pub fn new(lights: &[Light]) -> Option<PhasePick> {
        if !(2..=MAX_LIGHTS).contains(&lights.len()) {
            return None;
        }
        let env_mean = lights
            .iter()
            .map(|l| match l.frame() {
                Light::Environment(e) => Some(Some(mean_radiance(|d| avg(e.le(d))))),
                Light::Point { .. } | Light::Spot { .. } | Light::Distant { .. } => Some(None),
                _ => None,
            })
            .collect::<Option<Vec<_>>>()?;
        Some(PhasePick { env_mean })
    }

    /// Light `j`'s weight at medium vertex `p` scattering by `mix` a path
    /// that arrived along `d`, `light` its pose at the sample's time.
    /// With it, the weight an isotropic phase function would give (what
    /// `Weights::iso` sums).
    #[inline]
    pub fn weight(
        &self,
        light: &Light,
        j: usize,
        p: Vec3A,
        mix: &PhaseMix,
        d: Vec3A,
    ) -> (f32, f32) {
        if let Some(m) = self.env_mean[j] {
            return (m, m);
        }
        let ls = light.sample_li(p);
        let li = avg(ls.li);
        (mix.eval(d.dot(ls.wi)) * li, li * (0.25 * FRAC_1_PI))
    }

    /// The weight of light `j` that a path can hit (an environment): the
    /// same at every vertex.
    #[inline]
    pub fn env_weight(&self, j: usize) -> f32 {
        self.env_mean[j].unwrap_or(0.0)
    }
}

/// The mean of `le` over the sphere, by the midpoint rule on cells of equal
/// solid angle (z = cos θ uniform).
fn mean_radiance(le: impl Fn(Vec3A) -> f32) -> f32 {
    let mut sum = 0.0f64;
    for r in 0..MEAN_ROWS {
        let z = 1.0 - 2.0 * (r as f32 + 0.5) / MEAN_ROWS as f32;
        let s = (1.0 - z * z).max(0.0).sqrt();
        for c in 0..MEAN_COLS {
            let phi = 2.0 * PI * (c as f32 + 0.5) / MEAN_COLS as f32;
            sum += le(Vec3A::new(s * phi.cos(), z, s * phi.sin())) as f64;
        }
    }
    (sum / (MEAN_ROWS * MEAN_COLS) as f64) as f32
}

/// The lights' weights at one vertex (the first `lights.len()`) and their
/// sum.
#[derive(Clone, Copy, Debug)]
pub struct Weights {
    pub w: [f32; MAX_LIGHTS],
    pub sum: f32,
    /// The sum an isotropic phase function would give: `sum / iso` is how
    /// much more than a typical vertex's the vertex's direct light is worth
    /// (the phase function averages 1/4π over the sphere).
    pub iso: f32,
}

impl Weights {
    /// The vertex's direct light over a typical vertex's (`iso`), which
    /// scales its shadow rays' roulette (`nee::transmittance_to`).
    #[inline]
    pub fn worth(&self) -> f32 {
        if self.iso > 0.0 {
            self.sum / self.iso
        } else {
            1.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mean_of_a_constant_and_of_a_linear_sky() {
        assert!((mean_radiance(|_| 0.25) - 0.25).abs() < 1e-6);
        // 1 + y over the sphere: mean 1 (the odd part averages out).
        assert!((mean_radiance(|d| 1.0 + d.y) - 1.0).abs() < 1e-5);
        // y² averages to 1/3.
        assert!((mean_radiance(|d| d.y * d.y) - 1.0 / 3.0).abs() < 1e-3);
    }
}
