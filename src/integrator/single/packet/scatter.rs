//! The packet's in-scattering at a step: the light, the phase function
//! and the shadow cache's slots and interpolation, in every lane.

use wide::bytemuck::cast;
use wide::{f32x8, i32x8};

use super::lanes::{bits, lanes, mask, A3, F, LANES, V3, Z};
use super::Surfaces;
use crate::integrator::shadow_cache::Cursor;
use crate::integrator::single::grey::GreyScene;
use crate::integrator::single::light_transmittance;
use crate::integrator::StepRandom;
use crate::light::{Light, LightSample};
use crate::math::{exp_neg, exp_neg_x8, Bounds3, Ray};
use crate::phase::PhaseFunction;
use crate::sampler::{dim, Sampler};

/// The packet's cache cursors: eight slots, each lane reading the one
/// that holds its sub-cell (lanes in one sub-cell share a slot, so a lane
/// entering a sub-cell a sibling already holds fetches nothing).
pub(super) struct Cursors {
    pub(super) slots: [Cursor; LANES],
    /// `origin_sub` of each slot, by slot.
    pub(super) os: [F; 7],
    /// Each lane's slot.
    pub(super) of: [usize; LANES],
}

impl Cursors {
    /// `N` values of each lit lane's slot (`get`), by lane: splats where
    /// the lit lanes share one slot (most steps), blends for two.
    #[inline(always)]
    fn by_lane<const N: usize>(&self, lit: u32, get: impl Fn(&Cursor) -> [f32; N]) -> [f32x8; N] {
        let of = i32x8::from_array(self.of.map(|s| s as i32));
        // The lanes among `bits` not reading slot `s`.
        let not_in = |s: usize, bits: u32| {
            (!cast::<i32x8, f32x8>(of.simd_eq(i32x8::splat(s as i32))) & mask(bits)).to_bitmask()
        };
        let first = self.of[(lit.trailing_zeros() as usize).min(LANES - 1)];
        let other = not_in(first, lit);
        let a = get(&self.slots[first]);
        if other == 0 {
            return a.map(f32x8::splat);
        }
        let second = self.of[other.trailing_zeros() as usize];
        if not_in(second, other) == 0 {
            let b = get(&self.slots[second]);
            let m = mask(other);
            return std::array::from_fn(|i| m.select(f32x8::splat(b[i]), f32x8::splat(a[i])));
        }
        let v: [[f32; N]; LANES] = std::array::from_fn(|l| get(&self.slots[self.of[l]]));
        std::array::from_fn(|i| f32x8::from_array(v.map(|x| x[i])))
    }
}

/// A cursor's cell origin and sub-cell, and whether it was filled
/// towards light 0 in the first lattice (`tag`).
fn origin_sub(c: &Cursor, tag: u64) -> [f32; 7] {
    let (t, o, s, _) = c.grey_state();
    [o.x, o.y, o.z, s.x, s.y, s.z, (t == tag) as u32 as f32]
}

/// A cursor's corners, component-major: τ, Dx, Dy, Dz of corners 0..8.
fn corners(c: &Cursor) -> [f32; 32] {
    let v = c.grey_state().3;
    std::array::from_fn(|i| v[i % 8].to_array()[i / 8])
}

/// One step's lane values that `in_scatter` reads; `C`: a depth per
/// channel (`Chan8`).
pub(super) struct Lanes<'a, C> {
    pub(super) i: u32,
    pub(super) shadow_step: f32,
    pub(super) t: f32x8,
    pub(super) ss: C,
    pub(super) depth: C,
    pub(super) weight: f32x8,
    pub(super) wo: &'a V3,
    pub(super) wd: &'a V3,
}

/// How a packet's lit lanes find their in-scattering at a step: the
/// shared slots of one grey light's lattice (`Slots`), or each lane's own
/// light and lookup (`lights::PerLane`).
pub(super) trait Shade<C> {
    /// The lit lanes' in-scattering added to `scatter`, and the lanes that
    /// traced a shadow ray.
    fn in_scatter<O: Fn(&Ray, f32) -> bool>(
        &mut self,
        g: &GreyScene,
        surfaces: Surfaces<O>,
        samplers: &[Sampler],
        st: &Lanes<C>,
        lit: f32x8,
        scatter: V3,
    ) -> (V3, f32x8);
}

/// One grey light's first lattice (`ShadowCache::first_lattice`) and the
/// packet's slots in it.
pub(super) struct Slots<'a> {
    pub(super) lat: (&'a glam::Affine3A, &'a Bounds3, f32, u64),
    pub(super) cur: Cursors,
}

impl<'a> Slots<'a> {
    pub(super) fn new(lat: (&'a glam::Affine3A, &'a Bounds3, f32, u64)) -> Slots<'a> {
        Slots {
            lat,
            cur: Cursors {
                slots: Default::default(),
                os: [Z; 7],
                of: std::array::from_fn(|l| l),
            },
        }
    }
}

impl Shade<f32x8> for Slots<'_> {
    #[inline(always)]
    fn in_scatter<O: Fn(&Ray, f32) -> bool>(
        &mut self,
        g: &GreyScene,
        surfaces: Surfaces<O>,
        samplers: &[Sampler],
        st: &Lanes<f32x8>,
        lit: f32x8,
        scatter: V3,
    ) -> (V3, f32x8) {
        in_scatter(
            g,
            surfaces,
            samplers,
            st,
            self.lat,
            lit,
            &mut self.cur,
            scatter,
        )
    }
}

/// Point and distant lights in every lane (`Light::sample_li`), else
/// lane by lane.
#[inline(always)]
pub(super) fn sample_li(light: &Light, p: &V3, lit: f32x8) -> (V3, V3, f32x8) {
    if let Light::Distant { direction, l } = *light {
        return (
            V3::splat(-direction),
            V3::splat(l),
            f32x8::splat(f32::INFINITY),
        );
    }
    if let Light::Point { position, i } = *light {
        let d = V3 {
            x: f32x8::splat(position.x) - p.x,
            y: f32x8::splat(position.y) - p.y,
            z: f32x8::splat(position.z) - p.z,
        };
        let d2 = d.dot(&d);
        let dist = d2.sqrt();
        let wi = V3 {
            x: d.x / dist,
            y: d.y / dist,
            z: d.z / dist,
        };
        let li = V3 {
            x: f32x8::splat(i.x) / d2,
            y: f32x8::splat(i.y) / d2,
            z: f32x8::splat(i.z) / d2,
        };
        return (wi, li, dist);
    }
    let (mut wi, mut li, mut dist) = (A3::default(), A3::default(), Z);
    for l in lanes(lit) {
        let ls = light.sample_li(p.lane(l));
        wi.set(l, ls.wi);
        li.set(l, ls.li);
        dist[l] = ls.dist;
    }
    (wi.v(), li.v(), f32x8::from_array(dist))
}

/// Henyey–Greenstein in every lane (`PhaseFunction::eval`'s sums), else
/// lane by lane.
#[inline(always)]
pub(super) fn phase_eval(phase: &PhaseFunction, cos: f32x8, lit: f32x8) -> f32x8 {
    if let PhaseFunction::HenyeyGreenstein { g } = *phase {
        let denom = f32x8::splat(1.0 + g * g) - f32x8::splat(2.0 * g) * cos;
        let num = f32x8::splat((1.0 - g * g) * crate::phase::INV_4PI);
        return num / (denom * denom.sqrt());
    }
    let (c, mut p) = (cos.to_array(), Z);
    for l in lanes(lit) {
        p[l] = phase.eval(c[l]);
    }
    f32x8::from_array(p)
}

/// The lit lanes' in-scattering at one step (`grey::march`'s `ss ≠ 0`
/// branch) added to `scatter`, and the lanes that traced a shadow ray.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn in_scatter<O: Fn(&Ray, f32) -> bool>(
    g: &GreyScene,
    surfaces: Surfaces<O>,
    samplers: &[Sampler],
    st: &Lanes<f32x8>,
    (to_cell, ext, k, tag): (&glam::Affine3A, &Bounds3, f32, u64),
    mut lit: f32x8,
    cur: &mut Cursors,
    scatter: V3,
) -> (V3, f32x8) {
    let p = st.wo.at(st.wd, st.t);
    let (wi, li, dist) = sample_li(g.light, &p, lit);
    let zero = li.x.simd_eq(f32x8::ZERO) & li.y.simd_eq(f32x8::ZERO) & li.z.simd_eq(f32x8::ZERO);
    lit &= !zero;
    // The cache's hit test (`tau_at` → `tau_in_cursor`) in every lane,
    // q = to_cell·p summed as glam's `transform_point3a` sums it.
    let (mx, my, mz) = (
        V3::splat(to_cell.matrix3.x_axis),
        V3::splat(to_cell.matrix3.y_axis),
        V3::splat(to_cell.matrix3.z_axis),
    );
    let tr = V3::splat(to_cell.translation);
    let q = V3 {
        x: mx.x * p.x + my.x * p.y + mz.x * p.z + tr.x,
        y: mx.y * p.x + my.y * p.y + mz.y * p.z + tr.y,
        z: mx.z * p.x + my.z * p.y + mz.z * p.z + tr.z,
    };
    let inside = q.inside(ext);
    let kv = f32x8::splat(k);
    let lit_bits = lit.to_bitmask();
    let os = cur.by_lane(lit_bits, |c| origin_sub(c, tag));
    let f = V3 {
        x: (q.x - os[0]) * kv,
        y: (q.y - os[1]) * kv,
        z: (q.z - os[2]) * kv,
    };
    let one = f32x8::ONE;
    let hit = os[6].simd_gt(f32x8::ZERO)
        & inside
        & f.x.simd_ge(os[3])
        & f.y.simd_ge(os[4])
        & f.z.simd_ge(os[5])
        & f.x.simd_lt(os[3] + one)
        & f.y.simd_lt(os[4] + one)
        & f.z.simd_lt(os[5] + one);
    // Misses: a slot that holds q's sub-cell, else a lattice lookup into a
    // slot no other lit lane reads (`fresh`: its τ as returned; `None`:
    // exact shadows).
    let mut fresh: [Option<Option<f32>>; LANES] = [None; LANES];
    let mut fresh_lanes = 0u32;
    let (in_ext, miss) = (inside.to_bitmask(), (lit & !hit).to_bitmask());
    let mut slots_os = cur.os.map(f32x8::from_array);
    for l in lanes(lit & !hit) {
        // The hit test against every slot at once, a slot per lane.
        let f = [0, 1, 2].map(|a| (f32x8::splat(q.lane(l)[a]) - slots_os[a]) * kv);
        let held = slots_os[6].simd_gt(f32x8::ZERO)
            & f[0].simd_ge(slots_os[3])
            & f[1].simd_ge(slots_os[4])
            & f[2].simd_ge(slots_os[5])
            & f[0].simd_lt(slots_os[3] + one)
            & f[1].simd_lt(slots_os[4] + one)
            & f[2].simd_lt(slots_os[5] + one);
        let held = held.to_bitmask();
        if held != 0 && in_ext >> l & 1 != 0 {
            cur.of[l] = held.trailing_zeros() as usize;
            continue;
        }
        let mut used = 0u32;
        for (j, &s) in cur.of.iter().enumerate() {
            used |= ((j != l && lit_bits >> j & 1 != 0) as u32) << s;
        }
        let s = (!used).trailing_zeros() as usize;
        let tau = g.cache.tau_at(0, p.lane(l), &mut cur.slots[s]).map(|t| t.x);
        cur.of[l] = s;
        for (i, v) in origin_sub(&cur.slots[s], tag).into_iter().enumerate() {
            cur.os[i][s] = v;
        }
        slots_os = cur.os.map(f32x8::from_array);
        fresh[l] = Some(tau);
        fresh_lanes |= 1 << l;
    }
    // `Cursor::interpolate` in every lane.
    let os = if miss == 0 {
        os
    } else {
        cur.by_lane(lit_bits, |c| origin_sub(c, tag))
    };
    let c = cur.by_lane(lit_bits, corners);
    let w = V3 {
        x: (q.x - os[0]) * kv - os[3],
        y: (q.y - os[1]) * kv - os[4],
        z: (q.z - os[2]) * kv - os[5],
    };
    let lerp = |a: f32x8, b: f32x8, s: f32x8| a * (f32x8::ONE - s) + b * s;
    let comp = |v: &[f32x8]| {
        let y0 = lerp(lerp(v[0], v[1], w.x), lerp(v[2], v[3], w.x), w.y);
        let y1 = lerp(lerp(v[4], v[5], w.x), lerp(v[6], v[7], w.x), w.y);
        lerp(y0, y1, w.z)
    };
    let (a, dx, dy, dz) = (
        comp(&c[0..8]),
        comp(&c[8..16]),
        comp(&c[16..24]),
        comp(&c[24..32]),
    );
    let (cx, cy, cz) = (w.x * (one - w.x), w.y * (one - w.y), w.z * (one - w.z));
    let tau = (a - f32x8::splat(0.5) * (cx * dx + cy * dy + cz * dz)).max(f32x8::ZERO);
    let mut tr = (st.weight * exp_neg_x8(-(st.depth + tau))).to_array();
    // Fresh lookups keep their own τ; no lattice point: exact shadows.
    let (wt, dp) = (st.weight.as_array(), st.depth.as_array());
    let mut exact = 0u32;
    for l in bits(fresh_lanes) {
        match fresh[l] {
            Some(Some(t)) => tr[l] = wt[l] * exp_neg(-(dp[l] + t)),
            Some(None) => {
                exact |= 1 << l;
                let ls = LightSample {
                    wi: wi.lane(l),
                    li: li.lane(l),
                    dist: dist.as_array()[l],
                };
                let r = StepRandom::new(&samplers[l], dim::block(0), st.i);
                let pl = p.lane(l);
                let tl = light_transmittance(
                    g.medium,
                    surfaces.occluded,
                    pl,
                    &ls,
                    st.shadow_step,
                    r.shadow(),
                );
                tr[l] = wt[l] * exp_neg(-dp[l]) * tl.x;
            }
            None => {}
        }
    }
    // The cached lanes' shadow rays behind a surface carry nothing (the
    // exact ones tested it on their way).
    if surfaces.any {
        for l in bits(lit.to_bitmask() & !exact) {
            let r = Ray::new(p.lane(l), wi.lane(l));
            if (surfaces.occluded)(&r, dist.as_array()[l]) {
                tr[l] = 0.0;
            }
        }
    }
    // pbrt-v2's p(w, −wo): cosθ = dot(ray.d, ωlight).
    let phase = phase_eval(g.phase, st.wd.dot(&wi), lit);
    let kf = st.ss * phase * f32x8::from_array(tr);
    let scatter = V3 {
        x: lit.select(scatter.x + li.x * kf, scatter.x),
        y: lit.select(scatter.y + li.y * kf, scatter.y),
        z: lit.select(scatter.z + li.z * kf, scatter.z),
    };
    (scatter, lit)
}
