//! The grey march (`grey::march`) for up to `LANES` camera rays at once,
//! stepped in lockstep by step index: a pixel's samples, whose rays nearly
//! coincide (at 512² the 300³ cloud's pixel is 0.6 voxels wide). Packets of
//! coherent rays share their work (Wald et al. 2001, "Interactive rendering
//! with coherent ray tracing"); here:
//! - the lerps, the point light, Henyey–Greenstein, the cache's hit test
//!   and interpolation, the exp and the sums run 8 lanes wide
//!   (`wide::f32x8`: AVX2 and FMA on x86-64-v3);
//! - lanes in one density brick share its lookup and read their corners
//!   from it with scalar loads (gathers are slower here: README,
//!   "Benchmarks"); lanes whose corners straddle bricks take
//!   `SparseGrid::corners_index`;
//! - the cache cursors are eight slots that lanes share: a lane entering a
//!   sub-cell a slot already holds fetches nothing from the lattice (a fetch
//!   waits on memory).
//!
//! Each lane takes the scalar march's operations in the scalar march's
//! order, so with FMA every lane returns the scalar march's bits (tests).
//! Roulette, the DDA's walk, other lights and phase functions and the
//! exact-shadow fallback stay per lane, calling the scalar code. Scenes
//! with surfaces keep the scalar march (`render::packets::applies`).

use glam::Vec3A;
use wide::bytemuck::cast;
use wide::{f32x8, i32x8};

use super::grey::{partial_depth, GreyScene};
use super::light_transmittance;
use crate::integrator::shadow_cache::Cursor;
use crate::integrator::{MarchSteps, StepRandom, VolumeResult, RR_CONTINUE, RR_THRESHOLD};
use crate::light::{Light, LightSample};
use crate::math::{exp_neg, exp_neg_x8, Bounds3, Ray};
use crate::phase::PhaseFunction;
use crate::sampler::{dim, Sampler};
use crate::volume::sparse::{BrickRef, Corners, SparseGrid, LEAF_VOXELS};
use crate::volume::{Density, MediumRay};
use crate::Rgb;

/// The corners of lanes outside every leaf (their values are not used).
static ZERO_LEAF: [f32; LEAF_VOXELS] = [0.0; LEAF_VOXELS];

/// Rays per packet (AVX2's eight f32 lanes).
pub const LANES: usize = 8;
type F = [f32; LANES];
const Z: F = [0.0; LANES];

/// The grid a packet can march: a grey scene's sparse density.
#[inline]
pub fn sparse_grid<'a>(g: &GreyScene<'a>) -> Option<&'a SparseGrid> {
    match g.density {
        Density::Sparse(grid) => Some(grid),
        _ => None,
    }
}

/// Lane bits of a mask, lowest first.
#[inline(always)]
fn lanes(mask: f32x8) -> impl Iterator<Item = usize> {
    let mut bits = mask.to_bitmask();
    std::iter::from_fn(move || {
        (bits != 0).then(|| {
            let l = bits.trailing_zeros() as usize;
            bits &= bits - 1;
            l
        })
    })
}

/// A vector per axis, one lane per ray.
#[derive(Clone, Copy)]
struct V3 {
    x: f32x8,
    y: f32x8,
    z: f32x8,
}

impl V3 {
    const ZERO: V3 = V3 {
        x: f32x8::ZERO,
        y: f32x8::ZERO,
        z: f32x8::ZERO,
    };

    fn from_lanes(v: &[Vec3A; LANES]) -> V3 {
        V3 {
            x: f32x8::from_array(v.map(|v| v.x)),
            y: f32x8::from_array(v.map(|v| v.y)),
            z: f32x8::from_array(v.map(|v| v.z)),
        }
    }

    fn splat(v: Vec3A) -> V3 {
        V3 {
            x: f32x8::splat(v.x),
            y: f32x8::splat(v.y),
            z: f32x8::splat(v.z),
        }
    }

    /// `o + d·t` per lane (`Ray::at`).
    #[inline(always)]
    fn at(&self, d: &V3, t: f32x8) -> V3 {
        V3 {
            x: self.x + d.x * t,
            y: self.y + d.y * t,
            z: self.z + d.z * t,
        }
    }

    /// glam's `dot`: (x·x' + y·y') + z·z'.
    #[inline(always)]
    fn dot(&self, o: &V3) -> f32x8 {
        self.x * o.x + self.y * o.y + self.z * o.z
    }

    fn lane(&self, l: usize) -> Vec3A {
        Vec3A::new(
            self.x.as_array()[l],
            self.y.as_array()[l],
            self.z.as_array()[l],
        )
    }
}

/// Lane arrays of a vector per axis, for per-lane writes.
#[derive(Clone, Copy, Default)]
struct A3 {
    x: F,
    y: F,
    z: F,
}

impl A3 {
    fn set(&mut self, l: usize, v: Vec3A) {
        (self.x[l], self.y[l], self.z[l]) = (v.x, v.y, v.z);
    }

    fn v(&self) -> V3 {
        V3 {
            x: f32x8::from_array(self.x),
            y: f32x8::from_array(self.y),
            z: f32x8::from_array(self.z),
        }
    }
}

/// The packet's cache cursors: eight slots, each lane reading the one
/// that holds its sub-cell (lanes in one sub-cell share a slot, so a lane
/// entering a sub-cell a sibling already holds fetches nothing).
struct Cursors {
    slots: [Cursor; LANES],
    /// `origin_sub` of each slot, by slot.
    os: [F; 7],
    /// Each lane's slot.
    of: [usize; LANES],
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

/// A mask of the lanes whose bits are set.
#[inline(always)]
fn mask(bits: u32) -> f32x8 {
    let lane = i32x8::from_array([1, 2, 4, 8, 16, 32, 64, 128]);
    cast::<i32x8, f32x8>((i32x8::splat(bits as i32) & lane).simd_eq(lane))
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

/// `grey::march(g, no surfaces, rays[l], tmax[l], step, shadow_step,
/// samplers[l])` into `out[l]` for every lane `l` (at most `LANES`); `grid`
/// is `g`'s density (`sparse_grid`).
#[allow(clippy::too_many_arguments)]
pub fn march(
    g: &GreyScene,
    grid: &SparseGrid,
    rays: &[Ray],
    tmax: &[f32],
    step: f32,
    shadow_step: f32,
    samplers: &[Sampler],
    out: &mut [VolumeResult],
) {
    let m = rays.len();
    assert!(m <= LANES && tmax.len() == m && samplers.len() == m && out.len() == m);
    let no_surfaces = |_: &Ray, _: f32| false;
    // Step counts past 2²⁴ are not exact in f32 lanes (no scene here
    // comes near); without a first lattice there is no slot to share.
    let long = (0..m).any(|l| {
        MarchSteps::new(g.medium, &rays[l], tmax[l], step, &samplers[l])
            .is_some_and(|s| s.n > 1 << 24)
    });
    let lattice = g.cache.first_lattice(0).filter(|_| !long);
    let Some(lat) = lattice else {
        for l in 0..m {
            let (r, s) = (&rays[l], &samplers[l]);
            out[l] = super::grey::march(g, &no_surfaces, r, tmax[l], step, shadow_step, s);
        }
        return;
    };
    let mut live = [false; LANES];
    let (mut n, mut t0, mut t1, mut dt, mut u) = (Z, Z, Z, Z, Z);
    let mut lookups = [Ray::new(Vec3A::ZERO, Vec3A::X); LANES];
    let mut world = [Ray::new(Vec3A::ZERO, Vec3A::X); LANES];
    let mut mrays: [Option<MediumRay>; LANES] = Default::default();
    let (mut next_dense, mut dense_until) = (Z, [f32::NEG_INFINITY; LANES]);
    for l in 0..m {
        out[l] = VolumeResult::VACUUM;
        let Some(s) = MarchSteps::new(g.medium, &rays[l], tmax[l], step, &samplers[l]) else {
            continue;
        };
        live[l] = true;
        (n[l], t0[l], t1[l], dt[l], u[l]) = (s.n as f32, s.t0, s.t1, s.dt, s.u);
        lookups[l] = rays[l].transformed(g.to_lookup);
        world[l] = rays[l];
        let mut mr = MediumRay::new(g.medium, &rays[l]);
        next_dense[l] = mr.next_nonempty(s.t0, s.t1);
        dense_until[l] = mr.dense_until();
        mrays[l] = Some(mr);
    }
    let lo = V3::from_lanes(&lookups.map(|r| r.o));
    let ld = V3::from_lanes(&lookups.map(|r| r.d));
    let wo = V3::from_lanes(&world.map(|r| r.o));
    let wd = V3::from_lanes(&world.map(|r| r.d));
    let mut live = mask((0..LANES).filter(|&l| live[l]).fold(0, |b, l| b | 1 << l));
    let mut next_dense = f32x8::from_array(next_dense);
    let t1v = f32x8::from_array(t1);
    let (n, t0v, dtv, uv) = (
        f32x8::from_array(n),
        f32x8::from_array(t0),
        f32x8::from_array(dt),
        f32x8::from_array(u),
    );
    let mut depth = f32x8::ZERO;
    let mut weight = f32x8::ONE;
    let mut rr_depth = f32x8::splat((1.0f32 / RR_THRESHOLD).ln());
    let mut scatter = V3::ZERO;
    let mut t_prev = t0v;
    let mut st_prev = f32x8::ZERO;
    let mut cur = Cursors {
        slots: Default::default(),
        os: [Z; 7],
        of: std::array::from_fn(|l| l),
    };
    let (sigma_t, sigma_s) = (f32x8::splat(g.sigma_t), f32x8::splat(g.sigma_s));
    let (mut steps, mut shadow_rays) = (i32x8::ZERO, i32x8::ZERO);
    let n_max = n.reduce_max() as u32;
    for i in 0..n_max {
        let fi = f32x8::splat(i as f32);
        let act = live & fi.simd_lt(n);
        if act.none() {
            break;
        }
        let t = t0v + (uv + fi) * dtv;
        let mut dense = act & !t.simd_lt(next_dense);
        let d = density(g, grid, &lo.at(&ld, t), dense);
        // Optical depth by the trapezoid rule (the first step's partial
        // segment by its midpoint, lane by lane).
        let st = sigma_t * d;
        if i == 0 {
            let mut dp = depth.to_array();
            for l in lanes(dense) {
                dp[l] += partial_depth(g, &lookups[l], t0[l], t.as_array()[l]);
            }
            depth = f32x8::from_array(dp);
        } else {
            let inc = f32x8::splat(0.5) * (st_prev + st) * (t - t_prev);
            depth = dense.select(depth + inc, depth);
        }
        st_prev = dense.select(st, f32x8::ZERO);
        // Counts: a mask lane is −1.
        steps -= cast::<f32x8, i32x8>(dense);
        // Russian roulette, per lane.
        let rr = act & depth.simd_gt(rr_depth);
        if rr.any() {
            let (mut wt, mut rd) = (weight.to_array(), rr_depth.to_array());
            let mut killed = 0u32;
            for l in lanes(rr) {
                let r = StepRandom::new(&samplers[l], dim::block(0), i);
                if r.roulette() > RR_CONTINUE {
                    out[l].tr = Rgb::ZERO;
                    out[l].scatter = scatter.lane(l) * dt[l];
                    killed |= 1 << l;
                    continue;
                }
                wt[l] /= RR_CONTINUE;
                rd[l] = (wt[l] / RR_THRESHOLD).ln();
            }
            (weight, rr_depth) = (f32x8::from_array(wt), f32x8::from_array(rd));
            if killed != 0 {
                live &= !mask(killed);
                dense &= !mask(killed);
            }
        }
        let ss = sigma_s * d;
        let lit = dense & ss.simd_ne(f32x8::ZERO);
        if lit.any() {
            let lane = Lanes {
                i,
                shadow_step,
                t,
                ss,
                depth,
                weight,
                wo: &wo,
                wd: &wd,
            };
            let traced;
            (scatter, traced) = in_scatter(g, samplers, &lane, lat, lit, &mut cur, scatter);
            shadow_rays -= cast::<f32x8, i32x8>(traced);
        }
        // `MediumRay::next_nonempty`'s inlined test in every lane; its
        // walk past a non-empty cell lane by lane.
        let stay = dense & t.simd_lt(f32x8::from_array(dense_until)) & t.simd_le(t1v);
        next_dense = stay.select(t, next_dense);
        let walk = dense & !stay;
        if walk.any() {
            let (ta, mut nd) = (t.to_array(), next_dense.to_array());
            for l in lanes(walk) {
                let mr = mrays[l].as_mut().expect("a live lane has its medium ray");
                nd[l] = mr.next_nonempty(ta[l], t1[l]);
                dense_until[l] = mr.dense_until();
            }
            next_dense = f32x8::from_array(nd);
        }
        t_prev = act.select(t, t_prev);
    }
    let (steps, shadow_rays) = (steps.to_array(), shadow_rays.to_array());
    for l in 0..m {
        (out[l].steps, out[l].shadow_rays) = (steps[l] as u32, shadow_rays[l] as u32);
    }
    let (tp, dp, wt) = (t_prev.to_array(), depth.to_array(), weight.to_array());
    let next_dense = next_dense.to_array();
    for l in lanes(live) {
        let mut depth = dp[l];
        if tp[l] < t1[l] && next_dense[l] < t1[l] {
            depth += partial_depth(g, &lookups[l], tp[l], t1[l]);
        }
        out[l].tr = Rgb::splat(wt[l] * exp_neg(-depth));
        out[l].scatter = scatter.lane(l) * dt[l];
    }
}

/// `Density::at_lookup` of a grey scene's sparse grid at `p` in the
/// `dense` lanes (0 in the others). Lanes whose eight corners lie in the
/// first such lane's brick share its lookup and read their corners from
/// it; the others take `SparseGrid::corners_index`. Then `trilinear`'s
/// lerps in every lane.
#[inline(always)]
fn density(g: &GreyScene, grid: &SparseGrid, p: &V3, dense: f32x8) -> f32x8 {
    let (lo, hi) = (V3::splat(g.extent.min), V3::splat(g.extent.max));
    let inside = p.x.simd_ge(lo.x)
        & p.y.simd_ge(lo.y)
        & p.z.simd_ge(lo.z)
        & p.x.simd_le(hi.x)
        & p.y.simd_le(hi.y)
        & p.z.simd_le(hi.z);
    // `corners_index`'s guard (finite, |p| < 1e9) and floor.
    let big = f32x8::splat(1.0e9);
    let small = |v: f32x8| v.abs().simd_lt(big);
    let ok = dense & inside & small(p.x) & small(p.y) & small(p.z);
    let f = V3 {
        x: p.x.floor(),
        y: p.y.floor(),
        z: p.z.floor(),
    };
    let zero = f32x8::ZERO;
    let w = V3 {
        x: ok.select(p.x - f.x, zero),
        y: ok.select(p.y - f.y, zero),
        z: ok.select(p.z - f.z, zero),
    };
    let (ix, iy, iz) = (
        ok.select(f.x, zero).fast_trunc_int(),
        ok.select(f.y, zero).fast_trunc_int(),
        ok.select(f.z, zero).fast_trunc_int(),
    );
    let seven = i32x8::splat(7);
    let edge =
        (ix & seven).simd_eq(seven) | (iy & seven).simd_eq(seven) | (iz & seven).simd_eq(seven);
    let within: f32x8 = ok & !cast::<i32x8, f32x8>(edge);
    let (bx, by, bz) = (ix >> 3_i32, iy >> 3_i32, iz >> 3_i32);
    // Lanes whose corners lie in one brick: the brick of each (one lookup
    // per distinct brick), then the corners at `leaf_offset` plus
    // `corners_index`'s strides.
    let mut base: [&[f32; LEAF_VOXELS]; LANES] = [&ZERO_LEAF; LANES];
    let (mut konst, mut konst_lanes) = (Z, 0u32);
    let (bxa, bya, bza) = (bx.to_array(), by.to_array(), bz.to_array());
    let mut todo = within.to_bitmask();
    while todo != 0 {
        let l0 = todo.trailing_zeros() as usize;
        let (kx, ky, kz) = (bxa[l0], bya[l0], bza[l0]);
        let same = bx.simd_eq(i32x8::splat(kx))
            & by.simd_eq(i32x8::splat(ky))
            & bz.simd_eq(i32x8::splat(kz));
        let same = cast::<i32x8, f32x8>(same).to_bitmask() & todo;
        let brick = grid.brick(kx, ky, kz);
        // Branch-free over the lanes (their patterns vary step to step).
        match brick {
            BrickRef::Leaf(v) => {
                for (l, b) in base.iter_mut().enumerate() {
                    *b = if same >> l & 1 != 0 { v } else { *b };
                }
            }
            BrickRef::Const(v) => {
                for (l, k) in konst.iter_mut().enumerate() {
                    *k = if same >> l & 1 != 0 { v } else { *k };
                }
                konst_lanes |= same;
            }
        }
        todo &= !same;
    }
    let o = cast::<f32x8, i32x8>(within)
        & ((ix & seven) << 6_i32 | (iy & seven) << 3_i32 | (iz & seven));
    let o = o.to_array().map(|o| o as usize);
    // One bounds check per lane (o + 73 < 512: no axis at 7), then the
    // corners in `corners_index`'s order.
    let rows: [&[f32; 74]; LANES] = std::array::from_fn(|l| {
        base[l][o[l]..o[l] + 74]
            .try_into()
            .expect("a 74-voxel window")
    });
    let mut c = [
        corner(&rows, 0),
        corner(&rows, 64),
        corner(&rows, 8),
        corner(&rows, 72),
        corner(&rows, 1),
        corner(&rows, 65),
        corner(&rows, 9),
        corner(&rows, 73),
    ];
    if konst_lanes != 0 {
        let (k, kv) = (mask(konst_lanes), f32x8::from_array(konst));
        c = c.map(|cn| k.select(kv, cn));
    }
    let rest = ok & !within;
    if rest.any() {
        let mut cs = [Z; 8];
        for l in lanes(rest) {
            match grid.corners_index(p.lane(l)) {
                Corners::Const(v) => cs.iter_mut().for_each(|cn| cn[l] = v),
                Corners::Mixed(v, _) => cs.iter_mut().zip(v).for_each(|(cn, x)| cn[l] = x),
            }
        }
        for (cn, s) in c.iter_mut().zip(cs) {
            *cn = rest.select(f32x8::from_array(s), *cn);
        }
    }
    trilinear(&c, &w)
}

/// The voxel at `off` in each lane's window.
#[inline(always)]
fn corner(rows: &[&[f32; 74]; LANES], off: usize) -> f32x8 {
    f32x8::from_array([
        rows[0][off],
        rows[1][off],
        rows[2][off],
        rows[3][off],
        rows[4][off],
        rows[5][off],
        rows[6][off],
        rows[7][off],
    ])
}

/// `sparse::trilinear` in every lane.
#[inline(always)]
fn trilinear(c: &[f32x8; 8], t: &V3) -> f32x8 {
    let lerp = |t: f32x8, a: f32x8, b: f32x8| a + t * (b - a);
    let y0 = lerp(t.y, lerp(t.x, c[0], c[1]), lerp(t.x, c[2], c[3]));
    let y1 = lerp(t.y, lerp(t.x, c[4], c[5]), lerp(t.x, c[6], c[7]));
    lerp(t.z, y0, y1)
}

/// One step's lane values that `in_scatter` reads.
struct Lanes<'a> {
    i: u32,
    shadow_step: f32,
    t: f32x8,
    ss: f32x8,
    depth: f32x8,
    weight: f32x8,
    wo: &'a V3,
    wd: &'a V3,
}

/// Point lights in every lane (`Light::sample_li`), else lane by lane.
#[inline(always)]
fn sample_li(light: &Light, p: &V3, lit: f32x8) -> (V3, V3, f32x8) {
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
fn phase_eval(phase: &PhaseFunction, cos: f32x8, lit: f32x8) -> f32x8 {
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
fn in_scatter(
    g: &GreyScene,
    samplers: &[Sampler],
    st: &Lanes,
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
    let (lo_, hi_) = (V3::splat(ext.min), V3::splat(ext.max));
    let inside = q.x.simd_ge(lo_.x)
        & q.y.simd_ge(lo_.y)
        & q.z.simd_ge(lo_.z)
        & q.x.simd_le(hi_.x)
        & q.y.simd_le(hi_.y)
        & q.z.simd_le(hi_.z);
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
    for l in (0..LANES).filter(|l| fresh_lanes >> l & 1 != 0) {
        match fresh[l] {
            Some(Some(t)) => tr[l] = wt[l] * exp_neg(-(dp[l] + t)),
            Some(None) => {
                let ls = LightSample {
                    wi: wi.lane(l),
                    li: li.lane(l),
                    dist: dist.as_array()[l],
                };
                let r = StepRandom::new(&samplers[l], dim::block(0), st.i);
                let no_surfaces = |_: &Ray, _: f32| false;
                let pl = p.lane(l);
                let tl = light_transmittance(
                    g.medium,
                    &no_surfaces,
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
