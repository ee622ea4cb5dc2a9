//! pbrt's AggregateVolume: the scene's regions, whose coefficients add.

use glam::Vec3A;

use super::{Instant, PreparedRegion, Region, Shutter, Step};
use crate::math::{Bounds3, Ray};
use crate::Rgb;

/// pbrt's AggregateVolume: overlapping regions whose coefficients add.
#[derive(Clone, Debug, Default)]
pub struct Medium {
    pub regions: Vec<PreparedRegion>,
    pub bounds: Option<Bounds3>,
    /// Some region emits: else `lve` is zero without a lookup.
    pub emissive: bool,
    /// Some region moves over the shutter: its queries need the sample's
    /// time (`Instant`), and caches built at the frame do not hold.
    pub moves: bool,
    /// Some region has a velocity field: lookups move per point.
    pub advects: bool,
}

impl Medium {
    /// The regions, still.
    pub fn new(regions: Vec<Region>) -> Self {
        Medium::over(regions, None)
    }

    /// The regions moving over `shutter` (None or closed: still, every
    /// region in its pose at the frame). Bounds cover the motion.
    pub fn over(regions: Vec<Region>, shutter: Option<Shutter>) -> Self {
        let regions: Vec<PreparedRegion> = regions
            .into_iter()
            .map(|r| PreparedRegion::over(r, shutter))
            .collect();
        let bounds = regions
            .iter()
            .map(|r| match (&r.motion, shutter) {
                (Some(m), Some(s)) => m.world_bounds(&r.region.extent, s),
                _ => r.region.world_bounds(),
            })
            .reduce(|a, b| a.union(&b));
        let emissive = regions.iter().any(|r| !r.region.emission.is_none());
        Medium {
            moves: regions.iter().any(|r| r.motion.is_some()),
            advects: regions.iter().any(|r| r.advects()),
            regions,
            bounds,
            emissive,
        }
    }

    pub fn is_empty(&self) -> bool {
        self.regions.is_empty()
    }

    /// The union of the regions' ranges along `ray` within `[tmin, tmax]`.
    #[inline]
    pub fn intersect(&self, ray: &Ray, tmin: f32, tmax: f32) -> Option<(f32, f32)> {
        let mut out: Option<(f32, f32)> = None;
        for r in &self.regions {
            if let Some((a, b)) = r.intersect(ray, tmin, tmax) {
                out = Some(match out {
                    Some((x, y)) => (x.min(a), y.max(b)),
                    None => (a, b),
                });
            }
        }
        out
    }

    /// `next_nonempty` of the world ray at time `at`.
    #[inline]
    pub fn next_nonempty_at(&self, ray: &Ray, at: Instant, t: f32, tmax: f32) -> f32 {
        let mut best = f32::INFINITY;
        for r in &self.regions {
            best = best.min(r.next_nonempty(&r.frame_ray(ray, at), t, tmax));
            if best <= t {
                return t;
            }
        }
        best
    }

    /// The first `t' ≥ t` where any region may have non-zero density (∞ if
    /// none before `tmax`): the medium is exactly empty on `[t, t')`.
    #[inline]
    pub fn next_nonempty(&self, ray: &Ray, t: f32, tmax: f32) -> f32 {
        let mut best = f32::INFINITY;
        for r in &self.regions {
            best = best.min(r.next_nonempty(ray, t, tmax));
            if best <= t {
                return t;
            }
        }
        best
    }

    /// σs-weighted mix of the regions' phase functions at `p` (pbrt's
    /// AggregateVolume::p; σs as tinted by albedo colours), for cosθ between
    /// the propagation directions.
    #[inline(always)]
    pub fn phase(&self, p: Vec3A, cos_theta: f32) -> f32 {
        self.phase_at(p, Instant::FRAME, cos_theta)
    }

    /// `phase` at the world point `p` at time `at`.
    #[inline(always)]
    pub fn phase_at(&self, p: Vec3A, at: Instant, cos_theta: f32) -> f32 {
        if let [only] = self.regions.as_slice() {
            return only.region.phase.eval(cos_theta);
        }
        self.phase_mix(p, at, cos_theta)
    }

    /// `phase` over several regions (out of line: one region is the rule).
    #[inline(never)]
    fn phase_mix(&self, p: Vec3A, at: Instant, cos_theta: f32) -> f32 {
        let (mut num, mut den) = (0.0, 0.0);
        for r in &self.regions {
            let w = crate::math::luminance(r.sigma_s_at(r.seen(p, at)));
            if w > 0.0 {
                num += w * r.region.phase.eval(cos_theta);
                den += w;
            }
        }
        if den > 0.0 {
            num / den
        } else {
            0.0
        }
    }

    /// σt at a world point, summed over regions.
    #[inline]
    pub fn sigma_t(&self, p: Vec3A) -> Rgb {
        let mut s = Rgb::ZERO;
        for r in &self.regions {
            s += r.sigma_t_at(p);
        }
        s
    }

    /// σs at a world point, summed over regions (albedo colours applied).
    #[inline]
    pub fn sigma_s(&self, p: Vec3A) -> Rgb {
        let mut s = Rgb::ZERO;
        for r in &self.regions {
            s += r.sigma_s_at(p);
        }
        s
    }

    /// Lve at a world point, summed over regions.
    #[inline(always)]
    pub fn lve(&self, p: Vec3A) -> Rgb {
        let mut s = Rgb::ZERO;
        if !self.emissive {
            return s;
        }
        for r in &self.regions {
            s += r.lve(p);
        }
        s
    }

    /// `lve` at the world point `p` at time `at`.
    #[inline]
    pub fn lve_at(&self, p: Vec3A, at: Instant) -> Rgb {
        let mut s = Rgb::ZERO;
        if !self.emissive {
            return s;
        }
        for r in &self.regions {
            s += r.lve(r.seen(p, at));
        }
        s
    }

    /// `intersect`, and the camera march's step along the ray: `step` in
    /// the finest region the ray meets there (docs/dev/conventions.md#scale-aware-steps).
    #[inline]
    pub fn intersect_step(
        &self,
        ray: &Ray,
        tmin: f32,
        tmax: f32,
        step: Step,
    ) -> Option<(f32, f32, f32)> {
        self.intersect_step_at(ray, Instant::FRAME, tmin, tmax, step)
    }

    /// `intersect_step` of the world ray at time `at`.
    #[inline]
    pub fn intersect_step_at(
        &self,
        ray: &Ray,
        at: Instant,
        tmin: f32,
        tmax: f32,
        step: Step,
    ) -> Option<(f32, f32, f32)> {
        let mut out: Option<(f32, f32, f32)> = None;
        for r in &self.regions {
            if let Some((a, b)) = r.intersect(&r.frame_ray(ray, at), tmin, tmax) {
                let s = step.in_region(r);
                out = Some(match out {
                    Some((x, y, z)) => (x.min(a), y.max(b), z.min(s)),
                    None => (a, b, s),
                });
            }
        }
        out
    }

    /// The finest step `step` takes in any region (estimates, limits).
    pub fn finest_step(&self, step: Step) -> f32 {
        self.regions
            .iter()
            .map(|r| step.in_region(r))
            .fold(f32::INFINITY, f32::min)
    }

    /// Optical depth summed over regions (τ is additive), each region
    /// marched at its own `step`.
    pub fn tau(&self, ray: &Ray, tmin: f32, tmax: f32, step: impl Into<Step>, offset: f32) -> Rgb {
        let step = step.into();
        let mut s = Rgb::ZERO;
        for r in &self.regions {
            s += r.tau(ray, tmin, tmax, step, offset);
        }
        s
    }

    /// `tau` of the world ray at time `at` (`tau` itself when still).
    #[inline]
    pub fn tau_at(
        &self,
        ray: &Ray,
        at: Instant,
        span: (f32, f32),
        step: impl Into<Step>,
        offset: f32,
    ) -> Rgb {
        let step = step.into();
        if !self.moves {
            return self.tau(ray, span.0, span.1, step, offset);
        }
        let mut s = Rgb::ZERO;
        for r in &self.regions {
            s += r.tau_at(ray, at, span, step, offset);
        }
        s
    }
}
