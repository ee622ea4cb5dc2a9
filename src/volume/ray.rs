//! A world ray prepared against every region of a medium once, so that the
//! camera march's many short segments neither re-transform the ray nor
//! re-intersect the extents. Every query returns exactly what the
//! corresponding `Medium` method returns for the same world ray.

use crate::math::Ray;
use crate::volume::majorant::Dda;
use crate::volume::{Medium, PreparedRegion};
use crate::Rgb;

/// Regions handled without falling back to `Medium`'s per-call path.
const MAX_REGIONS: usize = 8;

#[derive(Clone, Copy, Debug)]
struct RegionRay {
    /// The ray in the density's lookup space (same `t`).
    lookup: Ray,
    /// The ray in majorant cell coordinates.
    cell: Ray,
    /// The ray's parametric range inside the region's extent.
    t0: f32,
    t1: f32,
    hit: bool,
    /// The empty-space DDA, kept across `next_nonempty` calls.
    dda: Option<Dda>,
}

const NONE: RegionRay = RegionRay {
    lookup: Ray {
        o: glam::Vec3A::ZERO,
        d: glam::Vec3A::ZERO,
    },
    cell: Ray {
        o: glam::Vec3A::ZERO,
        d: glam::Vec3A::ZERO,
    },
    t0: 0.0,
    t1: 0.0,
    hit: false,
    dda: None,
};

pub struct MediumRay<'a> {
    medium: &'a Medium,
    ray: Ray,
    regions: [RegionRay; MAX_REGIONS],
    /// More regions than `MAX_REGIONS`: every query goes to `Medium`.
    slow: bool,
    /// `next_nonempty(t)` is `t` for every `t` below this (a non-empty
    /// majorant cell the last call found the ray in).
    dense_until: f32,
}

impl<'a> MediumRay<'a> {
    /// `ray` against each region over `[0, ∞)`.
    pub fn new(medium: &'a Medium, ray: &Ray) -> Self {
        let mut regions = [NONE; MAX_REGIONS];
        let slow = medium.regions.len() > MAX_REGIONS;
        if !slow {
            for (rr, r) in regions.iter_mut().zip(&medium.regions) {
                if let Some((t0, t1)) = r.intersect(ray, 0.0, f32::INFINITY) {
                    *rr = RegionRay {
                        lookup: ray.transformed(&r.to_lookup),
                        cell: ray.transformed(&r.to_cell),
                        t0,
                        t1,
                        hit: true,
                        dda: None,
                    };
                }
            }
        }
        MediumRay {
            medium,
            ray: *ray,
            regions,
            slow,
            dense_until: f32::NEG_INFINITY,
        }
    }

    #[inline]
    fn each(&self) -> impl Iterator<Item = (&PreparedRegion, &RegionRay)> {
        self.medium
            .regions
            .iter()
            .zip(&self.regions)
            .filter(|(_, rr)| rr.hit)
    }

    /// `Medium::tau` over `[ta, tb]` of this ray (`ta ≥ 0`).
    #[inline]
    pub fn tau(&self, ta: f32, tb: f32, step: f32, offset: f32) -> Rgb {
        if self.slow {
            return self.medium.tau(&self.ray, ta, tb, step, offset);
        }
        let mut tau = Rgb::ZERO;
        for (r, rr) in self.each() {
            // The same clip as the extent's slab test over [ta, tb].
            let (a, b) = (ta.max(rr.t0), tb.min(rr.t1));
            if a > b {
                continue;
            }
            // Camera-ray segments are a step or two long: no skipping.
            tau += r.tau_in(&rr.lookup, a, b, step, offset, false);
        }
        tau
    }

    /// `Medium::next_nonempty` from `t` to `tmax`, for `t` increasing from
    /// call to call (each region's DDA continues where the last call left it).
    #[inline]
    pub fn next_nonempty(&mut self, t: f32, tmax: f32) -> f32 {
        if self.slow {
            return self.medium.next_nonempty(&self.ray, t, tmax);
        }
        // Still inside the non-empty cell found last time: no DDA step.
        if t < self.dense_until && t <= tmax {
            return t;
        }
        let mut best = f32::INFINITY;
        for (r, rr) in self.medium.regions.iter().zip(self.regions.iter_mut()) {
            if !rr.hit {
                continue;
            }
            let (a, b) = (t.max(rr.t0), tmax.min(rr.t1));
            if a > b {
                continue;
            }
            let (t_ne, until) = r.next_nonempty_kept(&rr.cell, &mut rr.dda, a, b);
            best = best.min(t_ne);
            if best <= t {
                // This region's answer is t itself (t_ne ≥ a ≥ t).
                self.dense_until = until;
                return t;
            }
        }
        best
    }
}
