//! Volume integrators: functions from a camera ray and a sampler to the
//! terms of an `AovSample`.
//!
//! Both of pbrt-v2's volume integrators share one ray march (`march`): they
//! differ only in the source term added at each step, passed as a closure so
//! the loop stays monomorphic.

pub mod dipole;
pub mod emission;
pub mod shadow_cache;
pub mod single;
pub mod surface;
pub mod volpath;

use glam::Vec3A;

use crate::math::{exp3, luminance, Ray};
use crate::sampler::{dim, Sampler};
use crate::volume::{Medium, MediumRay};
use crate::Rgb;

/// What a volume integrator returns for one camera ray up to `tmax`.
#[derive(Clone, Copy, Debug)]
pub struct VolumeResult {
    /// Emitted radiance reaching the camera (`Lv·Δ` of the emission term).
    pub emission: Rgb,
    /// In-scattered direct light reaching the camera.
    pub scatter: Rgb,
    /// Transmittance from the camera to `tmax`.
    pub tr: Rgb,
    /// Ray-march steps evaluated (empty-space steps skipped are not counted).
    pub steps: u32,
    /// Shadow rays traced towards lights.
    pub shadow_rays: u32,
}

impl VolumeResult {
    pub const VACUUM: VolumeResult = VolumeResult {
        emission: Rgb::ZERO,
        scatter: Rgb::ZERO,
        tr: Rgb::ONE,
        steps: 0,
        shadow_rays: 0,
    };
}

/// Russian roulette below this transmittance luminance (pbrt-v2: 1e-3, p = 0.5).
pub const RR_THRESHOLD: f32 = 1e-3;
pub const RR_CONTINUE: f32 = 0.5;

/// One march step's random numbers, read lazily by key (`sampler::dim`):
/// a number a step does not need (roulette above the threshold, the light
/// choice with one light, the shadow offset of a cached shadow) costs nothing,
/// and the others do not move.
#[derive(Clone, Copy)]
pub struct StepRandom<'a> {
    s: &'a Sampler,
    block: u64,
    i: u32,
}

impl<'a> StepRandom<'a> {
    pub fn new(s: &'a Sampler, block: u64, i: u32) -> Self {
        StepRandom { s, block, i }
    }

    #[inline]
    fn get(&self, k: u64) -> f32 {
        self.s.get(dim::step(self.block, self.i, k))
    }

    /// The τ offset of the segment ending at this step.
    #[inline]
    pub fn tau(&self) -> f32 {
        self.get(dim::STEP_TAU)
    }

    #[inline]
    pub fn roulette(&self) -> f32 {
        self.get(dim::STEP_ROULETTE)
    }

    /// Picks the light.
    #[inline]
    pub fn light(&self) -> f32 {
        self.get(dim::STEP_LIGHT)
    }

    /// The shadow ray's march offset.
    #[inline]
    pub fn shadow(&self) -> f32 {
        self.get(dim::STEP_SHADOW)
    }
}

/// The per-step source term: called at sample point `p` with the camera-ray
/// direction; returns in-scattered radiance per unit length (before Tr) and
/// the shadow rays it traced.
pub trait Source {
    fn scatter(&mut self, p: Vec3A, dir: Vec3A, r: &StepRandom) -> (Rgb, u32);
}

/// pbrt-v2's volume march (lecture, "EmissionIntegrator::Li"; CONVENTIONS.md):
/// `n = ceil((t1 − t0)/step)` samples spaced Δ, the first at `t0 + u·Δ`;
/// Tr accumulated segment by segment (each segment's τ marched at half the
/// step, random offset); Russian roulette below 1e-3; `Lv += Tr·(Lve + S)`.
///
/// Two deliberate differences, neither changing the estimator's mean:
/// the returned Tr includes the last partial segment up to `t1` (pbrt-v2
/// stops at the last sample, biasing the camera-ray transmittance), and steps
/// whose whole segment lies in empty majorant cells are skipped (their τ,
/// Lve and σs are exactly zero; only the roulette still runs), with every
/// step's random numbers keyed by its index so skipping changes nothing else.
#[inline]
pub fn march<S: Source>(
    medium: &Medium,
    ray: &Ray,
    tmax: f32,
    step: f32,
    s: &Sampler,
    source: &mut S,
) -> VolumeResult {
    let Some((t0, t1)) = medium.intersect(ray, 0.0, tmax) else {
        return VolumeResult::VACUUM;
    };
    if t1 - t0 <= 0.0 {
        return VolumeResult::VACUUM;
    }
    let n = ((t1 - t0) / step).ceil().max(1.0) as u32;
    let dt = (t1 - t0) / n as f32;
    let u = s.get(dim::MARCH_OFFSET);
    let at = |i: u32| t0 + (u + i as f32) * dt;
    let mut out = VolumeResult::VACUUM;
    let mut tr = Rgb::ONE;
    let mut lv = Rgb::ZERO;
    let mut scatter = Rgb::ZERO;
    let mut t_prev = t0;
    let mut mray = MediumRay::new(medium, ray);
    // Where the next non-empty stretch of the medium starts.
    let mut next_dense = mray.next_nonempty(t0, t1);
    for i in 0..n {
        let t = at(i);
        let r = StepRandom::new(s, dim::block(0), i);
        let empty = t < next_dense;
        if !empty {
            tr *= exp3(-mray.tau(t_prev, t, 0.5 * step, r.tau()));
            out.steps += 1;
        }
        if luminance(tr) < RR_THRESHOLD {
            if r.roulette() > RR_CONTINUE {
                out.tr = Rgb::ZERO;
                out.emission = lv * dt;
                out.scatter = scatter * dt;
                return out;
            }
            tr /= RR_CONTINUE;
        }
        if !empty {
            let p = ray.at(t);
            if medium.emissive {
                lv += tr * medium.lve(p);
            }
            // Monomorphic: the emission integrator's source is a constant zero.
            let (ld, rays) = source.scatter(p, ray.d, &r);
            scatter += tr * ld;
            out.shadow_rays += rays;
            next_dense = mray.next_nonempty(t, t1);
        }
        t_prev = t;
    }
    // The stretch from the last sample to the exit (see above).
    if t_prev < t1 && next_dense < t1 {
        tr *= exp3(-mray.tau(t_prev, t1, 0.5 * step, s.get(dim::LAST_TAU)));
    }
    out.tr = tr;
    out.emission = lv * dt;
    out.scatter = scatter * dt;
    out
}
