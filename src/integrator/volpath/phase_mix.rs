//! The phase function at a point where regions overlap: pbrt-v2's
//! AggregateVolume::p, a mixture weighted by luminance(σs)·density (as
//! `Medium::phase`), sampled by picking a component and inverting it.

use glam::Vec3A;

use crate::phase::PhaseFunction;

/// The most components a mixture holds (where more regions scatter at
/// one point, the tracker draws one of them).
pub const MAX_REGIONS: usize = 16;

/// The σs-weighted phase-function mixture at a collision (pbrt's
/// AggregateVolume::p, weights luminance(σs)·density as `Medium::phase`).
#[derive(Clone, Copy, Debug)]
pub struct PhaseMix {
    pub(super) n: usize,
    pub(super) w: [f32; MAX_REGIONS],
    pub(super) p: [PhaseFunction; MAX_REGIONS],
    pub(super) total: f32,
    /// The medium region of each component (`u32::MAX`: none), for light links.
    pub(super) region: [u32; MAX_REGIONS],
}

impl PhaseMix {
    pub fn single(p: PhaseFunction) -> PhaseMix {
        let mut m = PhaseMix {
            n: 1,
            w: [0.0; MAX_REGIONS],
            p: [PhaseFunction::Isotropic; MAX_REGIONS],
            total: 1.0,
            region: [u32::MAX; MAX_REGIONS],
        };
        m.w[0] = 1.0;
        m.p[0] = p;
        m
    }

    /// p(cosθ) of the mixture, which is also its sampling density.
    #[inline]
    pub fn eval(&self, cos_theta: f32) -> f32 {
        if self.n == 1 {
            return self.p[0].eval(cos_theta);
        }
        let mut s = 0.0;
        for k in 0..self.n {
            s += self.w[k] * self.p[k].eval(cos_theta);
        }
        if self.total > 0.0 {
            s / self.total
        } else {
            0.0
        }
    }

    /// p(cosθ) of the components whose region `keep` takes, over the whole
    /// mixture's weight: the share of the scattering that linked lights see.
    #[inline]
    pub fn eval_where(&self, cos_theta: f32, keep: impl Fn(usize) -> bool) -> f32 {
        let mut s = 0.0;
        for k in 0..self.n {
            let r = self.region[k];
            if r != u32::MAX && keep(r as usize) {
                s += self.w[k] * self.p[k].eval(cos_theta);
            }
        }
        if self.total > 0.0 {
            s / self.total
        } else {
            0.0
        }
    }

    /// A propagation direction around `w`: one component picked by weight
    /// with `pick`, then sampled exactly; returns it with the mixture's pdf.
    #[inline]
    pub fn sample(&self, w: Vec3A, pick: f32, u: (f32, f32)) -> (Vec3A, f32) {
        if self.n == 1 {
            let s = self.p[0].sample(w, u);
            return (s.wi, s.pdf);
        }
        let mut x = pick * self.total;
        let mut k = 0;
        while k + 1 < self.n && x >= self.w[k] {
            x -= self.w[k];
            k += 1;
        }
        let s = self.p[k].sample(w, u);
        (s.wi, self.eval(s.wi.dot(w)))
    }
}
