//! The packet's in-scattering under several delta lights or in a coloured
//! medium: each lane picks its light as the scalar march picks it (one
//! draw per ray, shifted by i/n per step: `StepRandom::light`), the lights
//! are sampled in every lane, and each lane's shadow lookup is its own
//! `ShadowCache::tau_at` (a deep shadow map, or a lattice with the lane's
//! cursor), as in `grey::march`.

use wide::f32x8;

use super::chan::Chan8;
use super::lanes::{bits, lanes, mask, LANES, V3, Z};
use super::scatter::{phase_eval, sample_li, Lanes, Shade};
use super::Surfaces;
use crate::integrator::shadow_cache::Cursor;
use crate::integrator::single::grey::{Chan, GreyScene};
use crate::integrator::single::light_transmittance;
use crate::integrator::StepRandom;
use crate::light::LightSample;
use crate::math::Ray;
use crate::sampler::{dim, Sampler};

/// Each lane's light draw and cache cursor.
pub(super) struct PerLane {
    /// `StepRandom::light`'s draw at step 0, per lane (its `u`: < 1).
    u: f32x8,
    cursors: [Cursor; LANES],
}

impl PerLane {
    pub(super) fn new(g: &GreyScene, samplers: &[Sampler]) -> PerLane {
        let n = g.lights.len();
        let mut u = Z;
        if n > 1 {
            for (l, s) in samplers.iter().enumerate() {
                u[l] = StepRandom::new(s, dim::block(0), 0).light(n);
            }
        }
        PerLane {
            u: f32x8::from_array(u),
            cursors: Default::default(),
        }
    }

    /// Each lane's light at step `i` (`grey::march`'s uniform pick).
    #[inline(always)]
    fn pick(&self, n: usize, i: u32) -> [usize; LANES] {
        if n == 1 {
            return [0; LANES];
        }
        // `StepRandom::light`: u + (i mod n)/n, wrapped into [0, 1).
        let v = self.u + f32x8::splat((i as usize % n) as f32 / n as f32);
        let v = v.simd_ge(f32x8::ONE).select(v - f32x8::ONE, v);
        // By hand: `array::map`'s closures can stay out of line (3.5 M
        // instructions on the production asset at 2 spp).
        let v = (v * f32x8::splat(n as f32)).to_array();
        let mut j = [0; LANES];
        for l in 0..LANES {
            j[l] = (v[l] as usize).min(n - 1);
        }
        j
    }
}

impl<C: Chan8> Shade<C> for PerLane {
    #[inline(always)]
    fn in_scatter<O: Fn(&Ray, f32) -> bool>(
        &mut self,
        g: &GreyScene,
        surfaces: Surfaces<O>,
        samplers: &[Sampler],
        st: &Lanes<C>,
        mut lit: f32x8,
        scatter: V3,
    ) -> (V3, f32x8) {
        let p = st.wo.at(st.wd, st.t);
        let n = g.lights.len();
        let pick = self.pick(n, st.i);
        // Every light some lit lane picked, in every lane, blended.
        let (mut wi, mut li, mut dist) = (V3::ZERO, V3::ZERO, f32x8::ZERO);
        let lit_bits = lit.to_bitmask();
        for (j, light) in g.lights.iter().enumerate() {
            let mut of = 0u32;
            for l in bits(lit_bits) {
                of |= ((pick[l] == j) as u32) << l;
            }
            if of == 0 {
                continue;
            }
            let m = mask(of);
            let (w, e, d) = sample_li(light, &p, m);
            wi = V3::select(m, w, wi);
            li = V3::select(m, e, li);
            dist = m.select(d, dist);
        }
        let z = f32x8::ZERO;
        lit &= !(li.x.simd_eq(z) & li.y.simd_eq(z) & li.z.simd_eq(z));
        // Each lane's τ to its light; lanes the cache does not cover (or
        // behind a surface) get their Tr·Tr_light here, the rest below.
        let mut tau = C::ZERO;
        let mut done = 0u32;
        let mut tr_done = C::ZERO;
        let (wt, dp) = (st.weight.as_array(), st.depth);
        let d = dist.as_array();
        for l in lanes(lit) {
            let (pl, j) = (p.lane(l), pick[l]);
            let wl = wi.lane(l);
            match g.cache.tau_at(j, pl, &mut self.cursors[l]) {
                Some(t) => {
                    if surfaces.any && (surfaces.occluded)(&Ray::new(pl, wl), d[l]) {
                        done |= 1 << l;
                        tr_done = tr_done.map_lanes(1 << l, |_, _| <C::One as Chan>::ZERO);
                    } else {
                        tau = tau.map_lanes(1 << l, |_, _| C::One::of(t));
                    }
                }
                None => {
                    let ls = LightSample {
                        wi: wl,
                        li: li.lane(l),
                        dist: d[l],
                    };
                    let r = StepRandom::new(&samplers[l], dim::block(0), st.i);
                    let tl = light_transmittance(
                        g.medium,
                        surfaces.occluded,
                        pl,
                        &ls,
                        st.shadow_step,
                        r.shadow(),
                    );
                    let v = (-dp.lane(l)).exp() * wt[l] * C::One::of(tl);
                    done |= 1 << l;
                    tr_done = tr_done.map_lanes(1 << l, |_, _| v);
                }
            }
        }
        // Tr·Tr_light: the camera's and the cached shadow ray's depths in
        // one exp per channel.
        let cached = st.depth.add(tau).neg().exp().scale(st.weight);
        let tr = C::select(mask(done), tr_done, cached);
        // pbrt-v2's p(w, −wo): cosθ = dot(ray.d, ωlight); 1/pmf = n.
        let phase = phase_eval(g.phase, st.wd.dot(&wi), lit);
        let k = st
            .ss
            .scale(phase)
            .mul(tr)
            .scale(f32x8::splat(n as f32))
            .times(&li);
        let scatter = V3 {
            x: lit.select(scatter.x + k.x, scatter.x),
            y: lit.select(scatter.y + k.y, scatter.y),
            z: lit.select(scatter.z + k.z, scatter.z),
        };
        (scatter, lit)
    }
}
