//! The grey march (`grey::march`) for up to `LANES` camera rays at once,
//! stepped in lockstep by step index: a pixel's samples, whose rays nearly
//! coincide (at 512² the 300³ cloud's pixel is 0.6 voxels wide). Packets of
//! coherent rays share their work (Wald et al. 2001, "Interactive rendering
//! with coherent ray tracing"); here:
//! - the lerps, point and distant lights, Henyey–Greenstein, the cache's hit test
//!   and interpolation, the exp and the sums run 8 lanes wide
//!   (`wide::f32x8`: AVX2 and FMA on x86-64-v3);
//! - over a sparse grid the lanes read their density corners from a window
//!   of 2×2×2 bricks copied into one array (`density::Window`), with scalar
//!   loads at fixed offsets (gathers are slower here: docs/perf-log.md#2026-12-17-the-inlined-exp), whichever
//!   bricks the corners fall in; lanes too far from the others for one
//!   window take `SparseGrid::corners_index`; over a dense grid they read
//!   them by strides (`density::Dense`);
//! - the cache cursors are eight slots that lanes share: a lane entering a
//!   sub-cell a slot already holds fetches nothing from the lattice (a fetch
//!   waits on memory).
//!
//! Under several lights, in a coloured medium (a depth per channel:
//! `chan::Chan8`) or where a deep shadow map answers, each lane picks its
//! light as the scalar march does, the lights are sampled in every lane,
//! and each lane looks its τ up itself (`lights::PerLane`); the shared
//! slots serve one grey light's lattice (`scatter::Slots`).
//!
//! Each lane takes the scalar march's operations in the scalar march's
//! order, so with FMA every lane returns the scalar march's bits (tests).
//! Roulette, the DDA's walk, spot lights and other phase functions and the
//! exact-shadow fallback stay per lane, calling the scalar code, and so do
//! the surface tests of the shadow rays in scenes with surfaces.

mod chan;
mod density;
mod lanes;
mod lights;
mod scatter;

use glam::Vec3A;
use wide::bytemuck::cast;
use wide::{f32x8, i32x8};

use super::grey::{partial_depth_in, Chan, GreyScene};
use crate::integrator::{MarchSteps, StepRandom, VolumeResult, RR_CONTINUE, RR_THRESHOLD};
use crate::math::Ray;
use crate::sampler::{dim, Sampler};
use crate::volume::sparse::SparseGrid;
use crate::volume::{DenseGrid, Density, MediumRay, Step};
use crate::Rgb;
use chan::Chan8;
use density::{Lookups, Window};
pub use lanes::LANES;
use lanes::{lanes, mask, V3, Z};
use lights::PerLane;
use scatter::{Lanes, Shade, Slots};

/// The grid a packet can march: a grey scene's sparse or dense density.
#[derive(Clone, Copy)]
pub enum Grid<'a> {
    Sparse(&'a SparseGrid),
    Dense(&'a DenseGrid),
}

/// The grid `g`'s packets march (a sparse or dense one), grey or
/// coloured, under any of `grey::march`'s delta lights.
#[inline]
pub fn grid<'a>(g: &GreyScene<'a>) -> Option<Grid<'a>> {
    match g.density {
        Density::Sparse(grid) => Some(Grid::Sparse(grid)),
        Density::Dense(grid) => Some(Grid::Dense(grid)),
        _ => None,
    }
}

/// The surfaces a packet's shadow rays test: `occluded` as the scalar
/// march takes it, and whether there are any (without, the lanes skip it).
pub struct Surfaces<'o, O> {
    pub occluded: &'o O,
    pub any: bool,
}

// By hand: a derive would ask `O: Copy` of the closure behind the reference.
impl<O> Clone for Surfaces<'_, O> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<O> Copy for Surfaces<'_, O> {}

/// What a thread's packets reuse from one packet to the next: the sparse
/// grid's density window (16 KB, cleared once, not per packet).
pub struct Scratch {
    win: Window,
}

impl Default for Scratch {
    fn default() -> Self {
        Scratch {
            win: Window::new(Vec3A::X),
        }
    }
}

/// `grey::march(g, surfaces.occluded, rays[l], tmax[l], step, shadow_step,
/// samplers[l])` into `out[l]` for every lane `l` (at most `LANES`); `grid`
/// is `g`'s density (`grid`). The result does not depend on `scratch`.
#[allow(clippy::too_many_arguments)]
pub fn march<O: Fn(&Ray, f32) -> bool>(
    g: &GreyScene,
    grid: Grid,
    surfaces: Surfaces<O>,
    rays: &[Ray],
    tmax: &[f32],
    (step, shadow_step): (f32, f32),
    samplers: &[Sampler],
    out: &mut [VolumeResult],
    scratch: &mut Scratch,
) {
    let steps = (step, shadow_step);
    match grid {
        Grid::Sparse(grid) => {
            let lookups = move |d| {
                // Moved, not reborrowed: the lookups keep the window.
                let s = scratch;
                s.win.reset(d);
                density::Sparse {
                    grid,
                    win: &mut s.win,
                }
            };
            shaded(g, lookups, surfaces, rays, tmax, steps, samplers, out)
        }
        Grid::Dense(grid) => {
            let lookups = |_| density::Dense::new(grid);
            shaded(g, lookups, surfaces, rays, tmax, steps, samplers, out)
        }
    }
}

/// `march` with the lanes' in-scattering found by the shared slots where
/// one grey light has the first lattice, else lane by lane (several
/// lights, a coloured medium, deep shadow maps).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn shaded<O: Fn(&Ray, f32) -> bool, L: Lookups>(
    g: &GreyScene,
    lookups_for: impl FnOnce(Vec3A) -> L,
    surfaces: Surfaces<O>,
    rays: &[Ray],
    tmax: &[f32],
    steps: (f32, f32),
    samplers: &[Sampler],
    out: &mut [VolumeResult],
) {
    if g.coloured {
        let shade = PerLane::new(g, samplers);
        let a = (surfaces, rays, tmax, steps, samplers, out);
        return march_in::<V3, O, L, _>(g, lookups_for, shade, a);
    }
    let a = (surfaces, rays, tmax, steps, samplers, out);
    match g.cache.first_lattice(0).filter(|_| g.lights.len() == 1) {
        Some(lat) => march_in::<f32x8, O, L, _>(g, lookups_for, Slots::new(lat), a),
        None => march_in::<f32x8, O, L, _>(g, lookups_for, PerLane::new(g, a.4), a),
    }
}

/// `march`'s arguments after the grid: surfaces, rays, ends, steps,
/// samplers and results.
type Args<'s, 'o, O> = (
    Surfaces<'o, O>,
    &'s [Ray],
    &'s [f32],
    (f32, f32),
    &'s [Sampler],
    &'s mut [VolumeResult],
);

/// `march` ray by ray, by the scalar grey march.
#[inline(never)]
fn scalar<O: Fn(&Ray, f32) -> bool>(
    g: &GreyScene,
    surfaces: Surfaces<O>,
    rays: &[Ray],
    tmax: &[f32],
    (step, shadow_step): (f32, f32),
    samplers: &[Sampler],
    out: &mut [VolumeResult],
) {
    for (l, o) in out.iter_mut().enumerate() {
        let (r, s) = (&rays[l], &samplers[l]);
        *o = super::grey::march(g, surfaces.occluded, r, tmax[l], step, shadow_step, s);
    }
}

/// `march` with the density `lookups` makes for the packet's lookup-space
/// direction, a depth per channel in `C` and the in-scattering `shade`
/// finds.
#[inline(always)]
fn march_in<C: Chan8, O: Fn(&Ray, f32) -> bool, L: Lookups, S: Shade<C>>(
    g: &GreyScene,
    lookups_for: impl FnOnce(Vec3A) -> L,
    mut shade: S,
    (surfaces, rays, tmax, (step, shadow_step), samplers, out): Args<O>,
) {
    let m = rays.len();
    assert!(m <= LANES && tmax.len() == m && samplers.len() == m && out.len() == m);
    // Step counts past 2²⁴ are not exact in f32 lanes (no scene here
    // comes near).
    let marches: [Option<MarchSteps>; LANES] = std::array::from_fn(|l| {
        (l < m)
            .then(|| {
                MarchSteps::new(
                    g.medium,
                    (&rays[l], crate::volume::Instant::FRAME),
                    tmax[l],
                    Step::World(step),
                    &samplers[l],
                )
            })
            .flatten()
    });
    if marches.iter().flatten().any(|s| s.n > 1 << 24) {
        return scalar(g, surfaces, rays, tmax, (step, shadow_step), samplers, out);
    }
    let mut live = 0u32;
    let (mut n, mut t0, mut t1, mut dt, mut u) = (Z, Z, Z, Z, Z);
    let mut lookups = [Ray::new(Vec3A::ZERO, Vec3A::X); LANES];
    let mut world = [Ray::new(Vec3A::ZERO, Vec3A::X); LANES];
    let mut mrays: [Option<MediumRay>; LANES] = Default::default();
    let (mut next_dense, mut dense_until) = (Z, [f32::NEG_INFINITY; LANES]);
    for l in 0..m {
        out[l] = VolumeResult::VACUUM;
        let Some(s) = marches[l] else {
            continue;
        };
        live |= 1 << l;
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
    let mut live = mask(live);
    let mut next_dense = f32x8::from_array(next_dense);
    let t1v = f32x8::from_array(t1);
    let (n, t0v, dtv, uv) = (
        f32x8::from_array(n),
        f32x8::from_array(t0),
        f32x8::from_array(dt),
        f32x8::from_array(u),
    );
    let mut look =
        lookups_for(lookups[(live.to_bitmask().trailing_zeros() as usize).min(LANES - 1)].d);
    let mut depth = C::ZERO;
    let mut weight = f32x8::ONE;
    let mut rr_depth = f32x8::splat((1.0f32 / RR_THRESHOLD).ln());
    let mut scatter = V3::ZERO;
    let mut t_prev = t0v;
    let mut st_prev = C::ZERO;
    let (sigma_t1, _) = C::One::sigmas(g);
    let (sigma_t, sigma_s) = C::sigmas(g);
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
        let d = look.at(g.extent, &lo.at(&ld, t), dense);
        // Optical depth by the trapezoid rule (the first step's partial
        // segment by its midpoint, lane by lane).
        let st = sigma_t.scale(d);
        if i == 0 {
            let ta = t.as_array();
            depth = depth.map_lanes(dense.to_bitmask(), |l, dp| {
                dp + partial_depth_in(sigma_t1, g, &lookups[l], t0[l], ta[l])
            });
        } else {
            let inc = st_prev.add(st).scale(f32x8::splat(0.5)).scale(t - t_prev);
            depth = C::select(dense, depth.add(inc), depth);
        }
        st_prev = C::select(dense, st, C::ZERO);
        // Counts: a mask lane is −1.
        steps -= cast::<f32x8, i32x8>(dense);
        // Russian roulette, per lane.
        let rr = depth.below(weight, rr_depth, act);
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
        let ss = sigma_s.scale(d);
        let lit = dense & ss.nonzero();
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
            (scatter, traced) = shade.in_scatter(g, surfaces, samplers, &lane, lit, scatter);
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
    let (tp, wt) = (t_prev.to_array(), weight.to_array());
    let next_dense = next_dense.to_array();
    for l in lanes(live) {
        let mut depth = depth.lane(l);
        if tp[l] < t1[l] && next_dense[l] < t1[l] {
            depth += partial_depth_in(sigma_t1, g, &lookups[l], tp[l], t1[l]);
        }
        out[l].tr = ((-depth).exp() * wt[l]).rgb();
        out[l].scatter = scatter.lane(l) * dt[l];
    }
}
