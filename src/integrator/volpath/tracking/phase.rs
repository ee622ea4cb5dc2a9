//! The phase function a collision scatters by: the mixture of the regions
//! that scatter there, weighted by their σs (docs/dev/conventions.md#null-collision-tracking).

use glam::Vec3A;

use crate::phase::PhaseFunction;

use super::{PhaseMix, Tracker, MAX_REGIONS};

impl Tracker<'_> {
    /// The phase-function mixture at the last collision, at `p`. Where
    /// more regions scatter there than a mixture holds, `pick` draws one
    /// of them by weight instead (a one-sample estimate of the mixture,
    /// as a layered BSDF picks a lobe: unbiased, with the light and
    /// phase sampling of the vertex both using that component).
    pub fn phase_mix(&self, p: Vec3A, pick: f32) -> PhaseMix {
        let entries = self.entries();
        if self.n == 1 {
            let r = entries[0].region;
            let mut m = PhaseMix::single(self.look.region(&entries[0]).region.phase);
            m.region[0] = r;
            return m;
        }
        let mut m = PhaseMix::single(PhaseFunction::Isotropic);
        m.n = 0;
        m.total = 0.0;
        let mut over = false;
        for (e, &d) in entries.iter().zip(self.densities()) {
            let r = self.look.region(e);
            // Weighted by the tinted σs, as `Medium::phase`.
            let q = self.look.point(e, self.t, p);
            let w = crate::math::luminance(r.sigma_s_given(q, d));
            if w > 0.0 {
                if m.n == MAX_REGIONS {
                    over = true;
                    break;
                }
                m.w[m.n] = w;
                m.p[m.n] = r.region.phase;
                m.region[m.n] = e.region;
                m.total += w;
                m.n += 1;
            }
        }
        if over {
            return self.phase_pick(p, pick);
        }
        if m.n == 0 {
            return PhaseMix::single(PhaseFunction::Isotropic);
        }
        m
    }

    /// One scattering component at `p` drawn with probability w/Σw by
    /// `pick` (`phase_mix` past the mixture's capacity).
    #[inline(never)]
    fn phase_pick(&self, p: Vec3A, pick: f32) -> PhaseMix {
        let weights = || {
            self.entries()
                .iter()
                .zip(self.densities())
                .map(move |(e, &d)| {
                    let r = self.look.region(e);
                    let q = self.look.point(e, self.t, p);
                    (e, crate::math::luminance(r.sigma_s_given(q, d)))
                })
                .filter(|(_, w)| *w > 0.0)
        };
        let total: f32 = weights().map(|(_, w)| w).sum();
        let mut x = pick * total;
        let mut chosen = None;
        for (e, w) in weights() {
            chosen = Some(e);
            if x < w {
                break;
            }
            x -= w;
        }
        let Some(e) = chosen else {
            return PhaseMix::single(PhaseFunction::Isotropic);
        };
        let mut m = PhaseMix::single(self.look.region(e).region.phase);
        m.region[0] = e.region;
        m
    }
}
