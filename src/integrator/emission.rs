//! pbrt-v2's EmissionIntegrator (docs/references.md#the-lecture, "EmissionIntegrator::Li";
//! docs/dev/conventions.md#emission-only-integrator): the shared march with no
//! scattering term.

use glam::Vec3A;

use super::{march, Source, StepRandom, Tapped, VolumeResult};
use crate::film::extras::Extras;
use crate::math::Ray;
use crate::sampler::Sampler;
use crate::volume::{Medium, Step};
use crate::Rgb;

struct NoScatter;

impl Source for NoScatter {
    const SCATTERS: bool = false;

    #[inline]
    fn scatter(&mut self, _: Vec3A, _: Vec3A, _: Rgb, _: &StepRandom) -> (Rgb, u32) {
        (Rgb::ZERO, 0)
    }
}

/// Emission-only integration of `ray` (unit direction) over `[0, tmax]`,
/// feeding `ex`'s deep samples when it is on (a constant: each render
/// compiles one of the two marches).
#[inline]
pub fn integrate<E: Extras>(
    medium: &Medium,
    ray: &Ray,
    tmax: f32,
    step: impl Into<Step>,
    s: &Sampler,
    ex: &mut E,
) -> VolumeResult {
    integrate_at(
        medium,
        (ray, crate::volume::Instant::FRAME),
        tmax,
        step,
        s,
        ex,
    )
}

/// `integrate` at time `at` (moving volumes met in their pose then).
#[inline]
pub fn integrate_at<E: Extras>(
    medium: &Medium,
    ray: (&Ray, crate::volume::Instant),
    tmax: f32,
    step: impl Into<Step>,
    s: &Sampler,
    ex: &mut E,
) -> VolumeResult {
    let step = step.into();
    if E::ON {
        let mut t = Tapped {
            inner: NoScatter,
            ex,
        };
        march(medium, ray, tmax, step, s, &mut t)
    } else {
        march(medium, ray, tmax, step, s, &mut NoScatter)
    }
}
