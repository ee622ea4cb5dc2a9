//! The single-scattering march for the commonest production case, a grey
//! grid under delta lights with a shadow cache (a cloud under the sun, a
//! key and a fill light): `march` with `SingleScatter` written out for it.
//! A coloured grid (σt or σs differing by channel) takes the same march
//! with a depth per channel (`Chan`). It takes the
//! same samples, random numbers, roulette and cache lookups as the general
//! march; it keeps the optical depth instead of the transmittance, so each
//! step takes one exp instead of two, and its sums round differently
//! (tests compare the two to 1e-5). `packet` marches it for a pixel's
//! samples eight at a time, grey or coloured, under any delta lights, to
//! the same bits. Measured on the 300³ cloud:
//! docs/perf-log.md#2026-12-17-the-grey-march.

use super::light_transmittance;
use crate::integrator::shadow_cache::{Cursor, ShadowCache};
use crate::integrator::{MarchSteps, StepRandom, VolumeResult, RR_CONTINUE, RR_THRESHOLD};
use crate::light::Light;
use crate::math::{exp_neg, luminance, Bounds3, Ray};
use crate::phase::PhaseFunction;
use crate::sampler::{dim, Sampler};
use crate::volume::{Density, Medium, MediumRay, Step};
use crate::Rgb;

/// What the march needs of a medium it applies to (`GreyScene::new`).
pub struct GreyScene<'a> {
    pub(super) medium: &'a Medium,
    /// The first light (the packets' shared cache slots serve one light).
    pub(super) light: &'a Light,
    /// Every light, all delta: a step picks one uniformly, as the general
    /// march does (`LightPick` is uniform without area lights).
    pub(super) lights: &'a [Light],
    pub(super) cache: &'a ShadowCache,
    pub(super) density: &'a Density,
    pub(super) extent: &'a Bounds3,
    pub(super) to_lookup: &'a glam::Affine3A,
    pub(super) phase: &'a PhaseFunction,
    pub(super) sigma_t: f32,
    pub(super) sigma_s: f32,
    /// σt and σs per channel; `coloured` where they differ between
    /// channels (the march then keeps a depth per channel, as do packets).
    pub(super) sigma_t3: Rgb,
    pub(super) sigma_s3: Rgb,
    pub(super) coloured: bool,
    /// The grid's voxel in world units (steps in voxels).
    voxel: f32,
}

impl<'a> GreyScene<'a> {
    /// One grid region (no albedo grid), no emission, delta lights and a
    /// cache; `None` otherwise (the general march).
    #[inline]
    pub fn new(
        medium: &'a Medium,
        lights: &'a [Light],
        cache: Option<&'a ShadowCache>,
    ) -> Option<Self> {
        let ([r], [light, ..], Some(cache)) = (medium.regions.as_slice(), lights, cache) else {
            return None;
        };
        let grey = |c: Rgb| c.x == c.y && c.y == c.z;
        let s = r.region.sigma_s;
        if !lights.iter().all(|l| l.is_delta())
            || !r.is_grid()
            || medium.emissive
            || r.albedo.is_some()
        {
            return None;
        }
        Some(GreyScene {
            medium,
            light,
            lights,
            cache,
            density: &r.region.density,
            extent: &r.lookup_extent,
            to_lookup: &r.to_lookup,
            phase: &r.region.phase,
            sigma_t: r.sigma_t.x,
            sigma_s: s.x,
            sigma_t3: r.sigma_t,
            sigma_s3: s,
            coloured: !grey(r.sigma_t) || !grey(s),
            voxel: r.voxel,
        })
    }

    /// The camera and shadow steps in world units: one grid, so one length
    /// each along every ray.
    #[inline]
    pub fn steps(&self, step: Step, shadow_step: Step) -> (f32, f32) {
        (
            step.for_voxel(self.voxel),
            shadow_step.for_voxel(self.voxel),
        )
    }
}

/// The density at `t` along the lookup-space ray (a function: LLVM called
/// a closure out of line).
#[inline(always)]
pub(super) fn density(g: &GreyScene, lookup: &Ray, t: f32) -> f32 {
    g.density.at_lookup(g.extent, lookup.at(t))
}

/// τ over a partial segment `[a, b]` at the medium's face, by its
/// midpoint (`march`'s `partial_tau`), with σt `sigma_t` (a channel or
/// three).
#[inline(always)]
pub(super) fn partial_depth_in<C: Chan>(
    sigma_t: C,
    g: &GreyScene,
    lookup: &Ray,
    a: f32,
    b: f32,
) -> C {
    sigma_t * density(g, lookup, 0.5 * (a + b)) * (b - a)
}

/// `march(medium, ray, tmax, step, s, SingleScatter)` for a `GreyScene`.
pub fn march<O: Fn(&Ray, f32) -> bool>(
    g: &GreyScene,
    occluded: &O,
    ray: &Ray,
    tmax: f32,
    step: f32,
    shadow_step: f32,
    s: &Sampler,
) -> VolumeResult {
    if g.coloured {
        march_in::<Rgb, O>(g, occluded, ray, tmax, (step, shadow_step), s)
    } else {
        march_in::<f32, O>(g, occluded, ray, tmax, (step, shadow_step), s)
    }
}

/// A march's per-channel quantity: `f32` for a grey medium, `Rgb` for a
/// coloured one (three depths, three exps a step where the grey takes one).
pub(super) trait Chan:
    Copy
    + std::ops::Add<Output = Self>
    + std::ops::AddAssign
    + std::ops::Mul<f32, Output = Self>
    + std::ops::Mul<Self, Output = Self>
    + std::ops::Neg<Output = Self>
{
    const ZERO: Self;
    /// The grey scene's σt and σs.
    fn sigmas(g: &GreyScene) -> (Self, Self);
    /// The channel(s) of a transmittance-side colour (`x` when grey).
    fn of(c: Rgb) -> Self;
    fn is_zero(self) -> bool;
    /// e^x per channel, x ≤ 0 (`exp_neg`).
    fn exp(self) -> Self;
    /// `li` times this (grey: a scalar).
    fn times(self, li: Rgb) -> Rgb;
    fn rgb(self) -> Rgb;
    /// Whether Tr = `weight`·e^(−`depth`) has luminance below the roulette
    /// threshold; `rr_depth` = ln(weight / threshold) (luminance weighs
    /// channels to 1, so no channel's depth past it: not below).
    fn below(depth: Self, weight: f32, rr_depth: f32) -> bool;
}

impl Chan for f32 {
    const ZERO: f32 = 0.0;
    #[inline(always)]
    fn sigmas(g: &GreyScene) -> (f32, f32) {
        (g.sigma_t, g.sigma_s)
    }
    #[inline(always)]
    fn of(c: Rgb) -> f32 {
        c.x
    }
    #[inline(always)]
    fn is_zero(self) -> bool {
        self == 0.0
    }
    #[inline(always)]
    fn exp(self) -> f32 {
        exp_neg(self)
    }
    #[inline(always)]
    fn times(self, li: Rgb) -> Rgb {
        li * self
    }
    #[inline(always)]
    fn rgb(self) -> Rgb {
        Rgb::splat(self)
    }
    #[inline(always)]
    fn below(depth: f32, _: f32, rr_depth: f32) -> bool {
        depth > rr_depth
    }
}

impl Chan for Rgb {
    const ZERO: Rgb = Rgb::ZERO;
    #[inline(always)]
    fn sigmas(g: &GreyScene) -> (Rgb, Rgb) {
        (g.sigma_t3, g.sigma_s3)
    }
    #[inline(always)]
    fn of(c: Rgb) -> Rgb {
        c
    }
    #[inline(always)]
    fn is_zero(self) -> bool {
        self == Rgb::ZERO
    }
    #[inline(always)]
    fn exp(self) -> Rgb {
        Rgb::new(exp_neg(self.x), exp_neg(self.y), exp_neg(self.z))
    }
    #[inline(always)]
    fn times(self, li: Rgb) -> Rgb {
        li * self
    }
    #[inline(always)]
    fn rgb(self) -> Rgb {
        self
    }
    #[inline(always)]
    fn below(depth: Rgb, weight: f32, rr_depth: f32) -> bool {
        depth.max_element() > rr_depth && luminance(Chan::exp(-depth) * weight) < RR_THRESHOLD
    }
}

/// `march` with its depths in `C`; `steps`: (camera step, shadow step).
#[inline(always)]
fn march_in<C: Chan, O: Fn(&Ray, f32) -> bool>(
    g: &GreyScene,
    occluded: &O,
    ray: &Ray,
    tmax: f32,
    (step, shadow_step): (f32, f32),
    s: &Sampler,
) -> VolumeResult {
    let (sigma_t, sigma_s) = C::sigmas(g);
    let Some(steps) = MarchSteps::new(
        g.medium,
        (ray, crate::volume::Instant::FRAME),
        tmax,
        Step::World(step),
        s,
    ) else {
        return VolumeResult::VACUUM;
    };
    let MarchSteps { t0, t1, n, dt, .. } = steps;
    let lookup = ray.transformed(g.to_lookup);
    let mut out = VolumeResult::VACUUM;
    // Tr = weight·e^(−depth): the optical depth summed, not the step
    // transmittances multiplied, so a step's Tr·Tr_light is one exp of a
    // sum; weight is roulette's 1/q per survival, and Tr is below the
    // roulette threshold exactly where depth passes `rr_depth`.
    let mut depth = C::ZERO;
    let mut weight = 1.0f32;
    let mut rr_depth = (weight / RR_THRESHOLD).ln();
    let mut scatter = Rgb::ZERO;
    let mut t_prev = t0;
    let mut st_prev = C::ZERO;
    let mut mray = MediumRay::new(g.medium, ray);
    let mut next_dense = mray.next_nonempty(t0, t1);
    let mut cursor = Cursor::default();
    for i in 0..n {
        let t = steps.at(i);
        let r = StepRandom::new(s, dim::block(0), i);
        let empty = t < next_dense;
        let mut d = 0.0;
        if !empty {
            d = density(g, &lookup, t);
            let st = sigma_t * d;
            depth += if i == 0 {
                partial_depth_in(sigma_t, g, &lookup, t0, t)
            } else {
                (st_prev + st) * 0.5 * (t - t_prev)
            };
            out.steps += 1;
            st_prev = st;
        } else {
            st_prev = C::ZERO;
        }
        if C::below(depth, weight, rr_depth) {
            if r.roulette() > RR_CONTINUE {
                out.tr = Rgb::ZERO;
                out.scatter = scatter * dt;
                return out;
            }
            weight /= RR_CONTINUE;
            rr_depth = (weight / RR_THRESHOLD).ln();
        }
        if !empty {
            let ss = sigma_s * d;
            if !ss.is_zero() {
                let p = ray.at(t);
                // `SingleScatter::scatter`'s uniform pick (1/pmf = n).
                let (j, inv_pmf) = match g.lights.len() {
                    1 => (0, 1.0),
                    n => (((r.light(n) * n as f32) as usize).min(n - 1), n as f32),
                };
                let ls = g.lights[j].sample_li(p);
                if ls.li != Rgb::ZERO {
                    out.shadow_rays += 1;
                    // Tr·Tr_light: the camera's and the cached shadow
                    // ray's depths in one exp (0 behind a surface).
                    let tr = match g.cache.tau_at(j, p, &mut cursor) {
                        Some(tau) => {
                            if occluded(&Ray::new(p, ls.wi), ls.dist) {
                                C::ZERO
                            } else {
                                (-(depth + C::of(tau))).exp() * weight
                            }
                        }
                        None => {
                            let tr_l = light_transmittance(
                                g.medium,
                                occluded,
                                p,
                                &ls,
                                shadow_step,
                                r.shadow(),
                            );
                            (-depth).exp() * weight * C::of(tr_l)
                        }
                    };
                    // pbrt-v2's p(w, −wo): cosθ = dot(ray.d, ωlight).
                    let phase = g.phase.eval(ray.d.dot(ls.wi));
                    scatter += (ss * phase * tr * inv_pmf).times(ls.li);
                }
            }
            next_dense = mray.next_nonempty(t, t1);
        }
        t_prev = t;
    }
    if t_prev < t1 && next_dense < t1 {
        depth += partial_depth_in(sigma_t, g, &lookup, t_prev, t1);
    }
    out.tr = ((-depth).exp() * weight).rgb();
    out.scatter = scatter * dt;
    out
}
