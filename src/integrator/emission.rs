//! pbrt-v2's EmissionIntegrator (lecture, "EmissionIntegrator::Li";
//! CONVENTIONS.md, "Emission-only integrator").

use crate::math::{exp3, luminance, Ray};
use crate::sampler::Sampler;
use crate::volume::Medium;
use crate::Rgb;

/// What a volume integrator returns for one camera ray up to `tmax`.
#[derive(Clone, Copy, Debug)]
pub struct VolumeResult {
    /// Emitted radiance reaching the camera (`Lv·Δ`).
    pub emission: Rgb,
    /// In-scattered direct light reaching the camera.
    pub scatter: Rgb,
    /// Transmittance from the camera to `tmax`.
    pub tr: Rgb,
    /// Ray-march steps taken (for benchmarks).
    pub steps: u32,
}

impl VolumeResult {
    pub const VACUUM: VolumeResult = VolumeResult {
        emission: Rgb::ZERO,
        scatter: Rgb::ZERO,
        tr: Rgb::ONE,
        steps: 0,
    };
}

/// Russian roulette below this transmittance luminance (pbrt-v2: 1e-3, p = 0.5).
pub const RR_THRESHOLD: f32 = 1e-3;
pub const RR_CONTINUE: f32 = 0.5;

/// Emission-only integration of `ray` (unit direction) over `[0, tmax]`.
///
/// Follows pbrt-v2 step for step: `n = ceil((t1 − t0)/step)` samples spaced
/// Δ, the first at `t0 + u·Δ`, transmittance accumulated segment by segment
/// (each segment's τ marched at half the step, random offset), Russian
/// roulette below 1e-3, `Lv += Tr·Lve`. One deliberate difference: the
/// returned Tr includes the last partial segment up to `t1`, so the camera
/// ray's transmittance is unbiased (pbrt-v2 stops at the last sample).
pub fn integrate(
    medium: &Medium,
    ray: &Ray,
    tmax: f32,
    step: f32,
    s: &mut Sampler,
) -> VolumeResult {
    let Some((t0, t1)) = medium.intersect(ray, 0.0, tmax) else {
        return VolumeResult::VACUUM;
    };
    if t1 - t0 <= 0.0 {
        return VolumeResult::VACUUM;
    }
    let n = ((t1 - t0) / step).ceil().max(1.0) as u32;
    let dt = (t1 - t0) / n as f32;
    let mut t_prev = t0;
    let mut t = t0 + s.next_1d() * dt;
    let mut tr = Rgb::ONE;
    let mut lv = Rgb::ZERO;
    let mut steps = 0;
    let mut alive = true;
    for _ in 0..n {
        let tau = medium.tau(ray, t_prev, t, 0.5 * step, s.next_1d());
        tr *= exp3(-tau);
        steps += 1;
        if luminance(tr) < RR_THRESHOLD {
            if s.next_1d() > RR_CONTINUE {
                tr = Rgb::ZERO;
                alive = false;
                break;
            }
            tr /= RR_CONTINUE;
        }
        lv += tr * medium.lve(ray.at(t));
        t_prev = t;
        t += dt;
    }
    if alive {
        // The stretch from the last sample to the exit (see above).
        let tau = medium.tau(ray, t_prev, t1, 0.5 * step, s.next_1d());
        tr *= exp3(-tau);
    }
    VolumeResult {
        emission: lv * dt,
        scatter: Rgb::ZERO,
        tr,
        steps,
    }
}
