//! pbrt-v2's EmissionIntegrator (lecture, "EmissionIntegrator::Li";
//! CONVENTIONS.md, "Emission-only integrator"): the shared march with no
//! scattering term.

use glam::Vec3A;

use super::{march, Source, StepRandom, VolumeResult};
use crate::math::Ray;
use crate::sampler::Sampler;
use crate::volume::Medium;
use crate::Rgb;

struct NoScatter;

impl Source for NoScatter {
    #[inline]
    fn scatter(&mut self, _: Vec3A, _: Vec3A, _: &StepRandom) -> (Rgb, u32) {
        (Rgb::ZERO, 0)
    }
}

/// Emission-only integration of `ray` (unit direction) over `[0, tmax]`.
pub fn integrate(medium: &Medium, ray: &Ray, tmax: f32, step: f32, s: &Sampler) -> VolumeResult {
    march(medium, ray, tmax, step, s, &mut NoScatter)
}
