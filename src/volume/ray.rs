//! A world ray prepared against every region of a medium once, so that the
//! camera march's many short segments neither re-transform the ray nor
//! re-intersect the extents. `next_nonempty` returns exactly what
//! `Medium::next_nonempty` returns for the same world ray; `sample` and
//! `tau_closed` are the camera march's per-step reads.

use std::cell::{Cell, RefCell};

use glam::Vec3A;

use crate::math::Ray;
use crate::volume::flow_nodes::{camera_nodes, FlowAlong};
use crate::volume::majorant::Dda;
use crate::volume::motion::Flow;
use crate::volume::{Instant, Medium, PreparedRegion};
use crate::Rgb;

/// Regions one ray may cross without falling back to `Medium`'s per-call
/// path (a stage of many instances still keeps the fast path for rays that
/// cross a few of them).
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
    /// The region's index in the medium.
    index: usize,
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
    index: 0,
    dda: None,
};

pub struct MediumRay<'a> {
    medium: &'a Medium,
    ray: Ray,
    /// The regions the ray crosses, in the medium's order: `regions[..n]`.
    regions: [RegionRay; MAX_REGIONS],
    n: usize,
    /// The ray crosses more regions than `MAX_REGIONS`: every query goes
    /// to `Medium`.
    slow: bool,
    /// `next_nonempty(t)` is `t` for every `t` below this (a non-empty
    /// majorant cell the last call found the ray in).
    dense_until: f32,
    /// Whether the ray meets a region with a closed-form τ (grids alone:
    /// `tau_closed` is 0 without a call per step).
    closed: bool,
    /// The sample's time, and whether some region moves (its lookup rays
    /// are then in its frame pose, and points come from them).
    at: Instant,
    moving: bool,
    /// The last two advected lookups, (t, region slot, lookup point): the
    /// march reads a sample's density, then its Lve, one velocity lookup
    /// for both (NaN: none).
    memo: Cell<[(f32, usize, Vec3A); 2]>,
    /// The first crossed region's velocity field at the ray's time, in
    /// its lookup space (kept here, not in every `RegionRay`: the table is
    /// filled per camera ray).
    flow: Option<Flow>,
    /// That region's flow along the ray, at nodes where its probe chose
    /// them (`flow_nodes::CameraFlow`; None: lookups stay exact).
    nodes: RefCell<Option<FlowAlong>>,
}

impl<'a> MediumRay<'a> {
    /// `ray` against each region over `[0, ∞)`, at the frame.
    pub fn new(medium: &'a Medium, ray: &Ray) -> Self {
        MediumRay::at(medium, ray, Instant::FRAME)
    }

    /// `ray` against each region over `[0, ∞)` at time `at`: a moving
    /// region's rays are made in its pose at the frame (`frame_ray`); one
    /// with a velocity field advects each lookup-space point (`Flow`).
    pub fn at(medium: &'a Medium, ray: &Ray, at: Instant) -> Self {
        let mut regions = [NONE; MAX_REGIONS];
        let (mut n, mut slow) = (0, false);
        medium.each_along(ray, 0.0, f32::INFINITY, |index, r| {
            if slow {
                return false;
            }
            let ray = &r.frame_ray(ray, at);
            let Some((t0, t1)) = r.intersect(ray, 0.0, f32::INFINITY) else {
                return true;
            };
            if n == MAX_REGIONS {
                slow = true;
                return false;
            }
            regions[n] = RegionRay {
                lookup: ray.transformed(&r.to_lookup),
                cell: ray.transformed(&r.to_cell),
                t0,
                t1,
                index,
                dda: None,
            };
            n += 1;
            true
        });
        let closed = slow
            || regions[..n]
                .iter()
                .any(|rr| !medium.regions[rr.index].is_grid());
        let flow = (n > 0)
            .then(|| Self::flow_in(&medium.regions[regions[0].index], at))
            .flatten();
        let nodes = flow.and_then(|f| {
            let r = &medium.regions[regions[0].index];
            let (voxels, m) = (r.camera_flow.spacing()?, r.motion.as_deref()?);
            let (fr, lr) = (r.frame_ray(ray, at), regions[0].lookup);
            camera_nodes(r, (&fr, &lr), &f, voxels, |t| m.shift_fit_in(&f, lr.at(t)))
        });
        MediumRay {
            medium,
            ray: *ray,
            regions,
            n,
            slow,
            dense_until: f32::NEG_INFINITY,
            closed,
            at,
            moving: medium.moves,
            memo: Cell::new([(f32::NAN, 0, Vec3A::ZERO); 2]),
            flow,
            nodes: RefCell::new(nodes),
        }
    }

    /// Where slot `k`'s region looks sample `t` up in its lookup space: on
    /// its lookup ray, then back along its flow when it has one.
    #[inline(always)]
    fn lookup_at(&self, k: usize, t: f32) -> Vec3A {
        let rr = &self.regions[k];
        let x = rr.lookup.at(t);
        let r = &self.medium.regions[rr.index];
        let Some(m) = r.motion.as_ref().filter(|m| m.advects()) else {
            return x;
        };
        let f = &match k {
            0 => self.flow,
            _ => Self::flow_in(r, self.at),
        };
        let Some(f) = f else {
            return x;
        };
        if k == 0 {
            if let Some(along) = &mut *self.nodes.borrow_mut() {
                return x - along.at(t, |u| m.shift_fit_in(f, rr.lookup.at(u)));
            }
        }
        let memo = self.memo.get();
        if let Some(&(_, _, y)) = memo.iter().find(|m| m.0 == t && m.1 == k) {
            return y;
        }
        let y = m.advect_in(f, x);
        self.memo.set([(t, k, y), memo[0]]);
        y
    }

    /// The shift region slot 0 took its lookup at sample `t` by (its
    /// lookup space; `lookup_at`), with the region's index in the medium:
    /// a shadow ray from that sample's point takes it as its node 0
    /// (`flow_nodes::ShadowNodes`). None where the region does not advect
    /// or the sample is not the last two looked up exactly.
    #[inline]
    pub fn flow_shift(&self, t: f32) -> Option<(usize, Vec3A)> {
        let f = self.flow.as_ref().filter(|_| !self.slow && self.n > 0)?;
        let rr = &self.regions[0];
        let m = self.medium.regions[rr.index].motion.as_deref()?;
        if let Some(along) = &mut *self.nodes.borrow_mut() {
            return Some((
                rr.index,
                along.at(t, |u| m.shift_fit_in(f, rr.lookup.at(u))),
            ));
        }
        let memo = self.memo.get();
        let &(_, _, y) = memo.iter().find(|m| m.0 == t && m.1 == 0)?;
        Some((rr.index, rr.lookup.at(t) - y))
    }

    /// Region `r`'s velocity field at `at` in its lookup space.
    fn flow_in(r: &PreparedRegion, at: Instant) -> Option<Flow> {
        r.flow_at(at)
    }

    /// Where region `r` looks the world point `p` up, given its lookup
    /// point `x` (`lookup_at`): `p` itself when still, else the frame
    /// pose's point there.
    #[inline(always)]
    fn point(&self, r: &PreparedRegion, x: Vec3A, p: Vec3A) -> Vec3A {
        if self.moving && r.motion.is_some() {
            r.from_lookup.transform_point3a(x)
        } else {
            p
        }
    }

    /// Lve at sample `t` of this ray (world point `p`): only the regions
    /// it crosses, each at the ray's time.
    #[inline(always)]
    pub fn lve(&self, t: f32, p: Vec3A) -> Rgb {
        if self.slow {
            return self.medium.lve_at(p, self.at);
        }
        let mut l = Rgb::ZERO;
        for (k, rr) in self.regions[..self.n].iter().enumerate() {
            let r = &self.medium.regions[rr.index];
            // A still region's point is `p`: no lookup point to make.
            let q = if self.moving && r.motion.is_some() {
                r.from_lookup.transform_point3a(self.lookup_at(k, t))
            } else {
                p
            };
            l += r.lve(q);
        }
        l
    }

    #[inline]
    fn each(&self) -> impl Iterator<Item = (&PreparedRegion, &RegionRay)> {
        self.regions[..self.n]
            .iter()
            .map(|rr| (&self.medium.regions[rr.index], rr))
    }

    /// At sample `t` of this ray (world point `p`), each region's density
    /// read once: the grid regions' σt (a node of the camera march's
    /// trapezoid) and, with `with_ss`, every region's σs (albedo applied).
    #[inline(always)]
    pub fn sample(&self, t: f32, p: Vec3A, with_ss: bool) -> (Rgb, Rgb) {
        let (mut st, mut ss) = (Rgb::ZERO, Rgb::ZERO);
        let mut add = |r: &PreparedRegion, d: f32, p: Vec3A| {
            if d == 0.0 {
                return;
            }
            if r.is_grid() {
                st += r.sigma_t * d;
            }
            if with_ss {
                ss += r.sigma_s_given(p, d);
            }
        };
        if self.slow {
            self.medium.each_around(p, |r| {
                let q = r.seen(p, self.at);
                add(r, r.density(q), q);
            });
        } else if self.n == 1 {
            // One region (most scenes): no iterator over the table.
            let rr = &self.regions[0];
            let r = &self.medium.regions[rr.index];
            let x = self.lookup_at(0, t);
            add(r, r.density_at(x), self.point(r, x, p));
        } else {
            for (k, rr) in self.regions[..self.n].iter().enumerate() {
                let r = &self.medium.regions[rr.index];
                let x = self.lookup_at(k, t);
                add(r, r.density_at(x), self.point(r, x, p));
            }
        }
        (st, ss)
    }

    /// τ over `[ta, tb]` of the regions with a closed form (homogeneous and
    /// exponential: Beer's law and its integral); grids are left to `sample`.
    #[inline]
    pub fn tau_closed(&self, ta: f32, tb: f32) -> Rgb {
        let mut tau = Rgb::ZERO;
        if !self.closed {
            return tau;
        }
        if self.slow {
            let step = crate::volume::Step::World(0.0);
            self.medium.each_along(&self.ray, ta, tb, |_, r| {
                if !r.is_grid() {
                    tau += r.tau_at(&self.ray, self.at, (ta, tb), step, 0.0);
                }
                true
            });
            return tau;
        }
        for (r, rr) in self.each() {
            if r.is_grid() {
                continue;
            }
            let (a, b) = (ta.max(rr.t0), tb.min(rr.t1));
            if a < b {
                tau += r.tau_in(&rr.lookup, a, b, 0.0, 0.0, false);
            }
        }
        tau
    }

    /// Every `t` below this is in a non-empty majorant cell (as far as the
    /// last `next_nonempty` call looked).
    #[inline]
    pub fn dense_until(&self) -> f32 {
        self.dense_until
    }

    /// `Medium::next_nonempty` from `t` to `tmax`, for `t` increasing from
    /// call to call (each region's DDA continues where the last call left it).
    #[inline(always)]
    pub fn next_nonempty(&mut self, t: f32, tmax: f32) -> f32 {
        // Still inside the non-empty cell found last time: no DDA step
        // (most calls; inlined, the walk below is not). A slow ray's
        // `dense_until` stays −∞.
        if t < self.dense_until && t <= tmax {
            return t;
        }
        self.walk(t, tmax)
    }

    /// `next_nonempty` past the last non-empty cell: each region's DDA on.
    #[inline(never)]
    fn walk(&mut self, t: f32, tmax: f32) -> f32 {
        if self.slow {
            return self.medium.next_nonempty_at(&self.ray, self.at, t, tmax);
        }
        let mut best = f32::INFINITY;
        let medium = self.medium;
        for rr in self.regions[..self.n].iter_mut() {
            let r = &medium.regions[rr.index];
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
