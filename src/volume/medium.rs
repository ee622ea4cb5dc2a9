//! pbrt's AggregateVolume: the scene's regions, whose coefficients add.

use glam::Vec3A;

use super::flow_nodes::ShadowNodes;
use super::{Instant, PreparedRegion, Region, Shutter, Step};
use crate::accel::region_bvh::RegionBvh;
use crate::math::{Bounds3, Ray};
use crate::Rgb;

/// Above this many regions a still medium gets a BVH over them (below it,
/// testing every region's box costs less than a traversal).
const BVH_MIN_REGIONS: usize = 8;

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
    /// Over the regions' world boxes, for many regions that hold still:
    /// queries visit only the regions a ray or point meets, in the
    /// regions' order (so sums round as over every region).
    bvh: Option<RegionBvh>,
}

impl Medium {
    /// The regions, still.
    pub fn new(regions: Vec<Region>) -> Self {
        Medium::over(regions, None)
    }

    /// The regions moving over `shutter` (None or closed: still, every
    /// region in its pose at the frame). Bounds cover the motion.
    pub fn over(regions: Vec<Region>, shutter: Option<Shutter>) -> Self {
        let mut majorants = super::region::Majorants::default();
        let regions: Vec<PreparedRegion> = regions
            .into_iter()
            .map(|r| PreparedRegion::sharing(r, shutter, &mut majorants))
            .collect();
        let boxes: Vec<Bounds3> = regions
            .iter()
            .map(|r| match (&r.motion, shutter) {
                (Some(m), Some(s)) => m.world_bounds(&r.region.extent, s),
                _ => r.region.world_bounds(),
            })
            .collect();
        let bounds = boxes.iter().copied().reduce(|a, b| a.union(&b));
        let emissive = regions.iter().any(|r| !r.region.emission.is_none());
        let moves = regions.iter().any(|r| r.motion.is_some());
        // A moving region meets a ray in its pose at the ray's time, which
        // one box per region does not say: those loop over every region.
        let bvh = (regions.len() > BVH_MIN_REGIONS && !moves)
            .then(|| RegionBvh::new(&boxes))
            .flatten();
        Medium {
            moves,
            advects: regions.iter().any(|r| r.advects()),
            regions,
            bounds,
            emissive,
            bvh,
        }
    }

    /// `--stats`' words for how camera rays cross velocity fields
    /// (`flow_nodes::CameraFlow`; empty without one).
    pub fn describe_camera_flow(&self) -> String {
        use super::flow_nodes::{spacing_words, CameraFlow, CAMERA_TOLERANCE};
        let pct = |e: f32| e * 100.0;
        let tol = pct(CAMERA_TOLERANCE);
        let (mut lin, mut exact): (Option<(f32, f32)>, Option<f32>) = (None, None);
        for r in &self.regions {
            match r.camera_flow {
                // The worst error, and the finest spacing taken.
                CameraFlow::Linear { err, voxels } => {
                    let (e, v) = lin.unwrap_or((0.0, f32::INFINITY));
                    lin = Some((e.max(err), v.min(voxels)));
                }
                CameraFlow::Exact { err } => exact = Some(exact.unwrap_or(0.0).max(err)),
                CameraFlow::None => {}
            }
        }
        match (lin, exact) {
            (None, None) => String::new(),
            (Some((e, v)), None) => format!(
                "velocity camera rays through the flow {} (probed error {:.3} % <= {tol:.3} %)",
                spacing_words(v),
                pct(e)
            ),
            (lin, Some(e)) => format!(
                "velocity camera rays exact{} (the flow at nodes: probed error {:.3} % > {tol:.3} %)",
                if lin.is_some() { " in some volumes" } else { "" },
                pct(e)
            ),
        }
    }

    /// Whether queries go through the region BVH (tests, stats).
    pub fn has_bvh(&self) -> bool {
        self.bvh.is_some()
    }

    /// This medium without its region BVH: every query loops over every
    /// region (the reference of tests and A/B benchmarks).
    pub fn brute_force(mut self) -> Medium {
        self.bvh = None;
        self
    }

    /// `f(i, region i)` for the regions `ray` may meet within `[tmin,
    /// tmax]` (every region without a BVH), ascending, while it returns
    /// true; a region left out is one whose exact test fails.
    #[inline(always)]
    pub fn each_along(
        &self,
        ray: &Ray,
        tmin: f32,
        tmax: f32,
        mut f: impl FnMut(usize, &PreparedRegion) -> bool,
    ) {
        if let Some(near) = self.bvh.as_ref().and_then(|b| b.along(ray, tmin, tmax)) {
            for &i in near.as_slice() {
                if !f(i as usize, &self.regions[i as usize]) {
                    return;
                }
            }
            return;
        }
        for (i, r) in self.regions.iter().enumerate() {
            if !f(i, r) {
                return;
            }
        }
    }

    /// `f(region)` for the regions whose box may hold `p` (every region
    /// without a BVH), ascending; a region left out has no density at `p`.
    #[inline(always)]
    pub fn each_around(&self, p: Vec3A, mut f: impl FnMut(&PreparedRegion)) {
        if let Some(near) = self.bvh.as_ref().and_then(|b| b.around(p)) {
            for &i in near.as_slice() {
                f(&self.regions[i as usize]);
            }
            return;
        }
        self.regions.iter().for_each(f);
    }

    pub fn is_empty(&self) -> bool {
        self.regions.is_empty()
    }

    /// The union of the regions' ranges along `ray` within `[tmin, tmax]`.
    #[inline]
    pub fn intersect(&self, ray: &Ray, tmin: f32, tmax: f32) -> Option<(f32, f32)> {
        let mut out: Option<(f32, f32)> = None;
        self.each_along(ray, tmin, tmax, |_, r| {
            if let Some((a, b)) = r.intersect(ray, tmin, tmax) {
                out = Some(match out {
                    Some((x, y)) => (x.min(a), y.max(b)),
                    None => (a, b),
                });
            }
            true
        });
        out
    }

    /// `next_nonempty` of the world ray at time `at`.
    #[inline]
    pub fn next_nonempty_at(&self, ray: &Ray, at: Instant, t: f32, tmax: f32) -> f32 {
        let mut best = f32::INFINITY;
        self.each_along(ray, t, tmax, |_, r| {
            best = best.min(r.next_nonempty(&r.frame_ray(ray, at), t, tmax));
            best > t
        });
        if best <= t {
            t
        } else {
            best
        }
    }

    /// The first `t' ≥ t` where any region may have non-zero density (∞ if
    /// none before `tmax`): the medium is exactly empty on `[t, t')`.
    #[inline]
    pub fn next_nonempty(&self, ray: &Ray, t: f32, tmax: f32) -> f32 {
        let mut best = f32::INFINITY;
        self.each_along(ray, t, tmax, |_, r| {
            best = best.min(r.next_nonempty(ray, t, tmax));
            best > t
        });
        if best <= t {
            t
        } else {
            best
        }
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
        self.each_around(p, |r| {
            let w = crate::math::luminance(r.sigma_s_at(r.seen(p, at)));
            if w > 0.0 {
                num += w * r.region.phase.eval(cos_theta);
                den += w;
            }
        });
        if den > 0.0 {
            num / den
        } else {
            0.0
        }
    }

    /// σt at a world point, summed over regions.
    #[inline]
    pub fn sigma_t(&self, p: Vec3A) -> Rgb {
        // One region (the common case): its σt, without the sum's walk.
        if let [r] = self.regions.as_slice() {
            return r.sigma_t_at(p);
        }
        let mut s = Rgb::ZERO;
        self.each_around(p, |r| s += r.sigma_t_at(p));
        s
    }

    /// σs at a world point, summed over regions (albedo colours applied).
    #[inline]
    pub fn sigma_s(&self, p: Vec3A) -> Rgb {
        let mut s = Rgb::ZERO;
        self.each_around(p, |r| s += r.sigma_s_at(p));
        s
    }

    /// Lve at a world point, summed over regions.
    #[inline(always)]
    pub fn lve(&self, p: Vec3A) -> Rgb {
        let mut s = Rgb::ZERO;
        if !self.emissive {
            return s;
        }
        self.each_around(p, |r| s += r.lve(p));
        s
    }

    /// `lve` at the world point `p` at time `at`.
    #[inline]
    pub fn lve_at(&self, p: Vec3A, at: Instant) -> Rgb {
        let mut s = Rgb::ZERO;
        if !self.emissive {
            return s;
        }
        self.each_around(p, |r| s += r.lve(r.seen(p, at)));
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
        self.each_along(ray, tmin, tmax, |_, r| {
            if let Some((a, b)) = r.intersect(&r.frame_ray(ray, at), tmin, tmax) {
                let s = step.in_region(r);
                out = Some(match out {
                    Some((x, y, z)) => (x.min(a), y.max(b), z.min(s)),
                    None => (a, b, s),
                });
            }
            true
        });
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
    /// marched at its own `step` (inlined into shadow rays, as it was
    /// before `tau_nodes` put a second caller beside it).
    #[inline(always)]
    pub fn tau(&self, ray: &Ray, tmin: f32, tmax: f32, step: impl Into<Step>, offset: f32) -> Rgb {
        let step = step.into();
        if self.bvh.is_some() {
            return self.tau_near(ray, tmin, tmax, step, offset);
        }
        // Few regions: the loop shadow rays took before the BVH (inlined
        // into them).
        let mut s = Rgb::ZERO;
        for r in &self.regions {
            s += r.tau(ray, tmin, tmax, step, offset);
        }
        s
    }

    /// `tau` through the region BVH: the same sum over the regions met.
    #[inline(never)]
    fn tau_near(&self, ray: &Ray, tmin: f32, tmax: f32, step: Step, offset: f32) -> Rgb {
        let mut s = Rgb::ZERO;
        self.each_along(ray, tmin, tmax, |_, r| {
            s += r.tau(ray, tmin, tmax, step, offset);
            true
        });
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
        self.tau_nodes(ray, at, span, step, offset, None)
    }

    /// `tau_at` with `ShadowNodes`: velocity fields' flow is piecewise
    /// linear along the ray between nodes (node 0's shift given for the
    /// region the camera march took it in; `PreparedRegion::tau_nodes`).
    #[inline]
    pub fn tau_nodes(
        &self,
        ray: &Ray,
        at: Instant,
        span: (f32, f32),
        step: impl Into<Step>,
        offset: f32,
        nodes: Option<ShadowNodes>,
    ) -> Rgb {
        let step = step.into();
        if !self.moves {
            return self.tau(ray, span.0, span.1, step, offset);
        }
        self.tau_moving(ray, at, span, step, offset, nodes)
    }

    /// `tau_nodes` of a moving medium.
    #[inline]
    fn tau_moving(
        &self,
        ray: &Ray,
        at: Instant,
        span: (f32, f32),
        step: Step,
        offset: f32,
        nodes: Option<ShadowNodes>,
    ) -> Rgb {
        // Moving regions have no BVH.
        let mut s = Rgb::ZERO;
        for (i, r) in self.regions.iter().enumerate() {
            let nodes = nodes.map(|n| n.for_region(i));
            s += r.tau_nodes(ray, at, span, step, offset, nodes);
        }
        s
    }
}
