//! A velocity field's flow piecewise linear along a ray (docs/dev/conventions.md#velocity):
//! the shift s(x) = W·v(x)·Δt of a lookup at x − s(x) is looked up at
//! nodes a fixed spacing apart along the ray and interpolated between
//! them, one velocity lookup per node instead of one per sample. Exact
//! for a uniform or affine field (a drift, a rigid turn), otherwise biased
//! by how much the flow bends between nodes: shadow rays
//! (`integrator/single/flow.rs`) and camera rays (`CameraFlow`) take it
//! only where a prepare-time probe against exact advection passes.

use glam::Vec3A;

use super::probe::{hash01, probe_error, probe_row};
use super::{Instant, PreparedRegion, Shutter};
use crate::math::{luminance, Ray};

/// Camera-ray nodes a brick apart (8 voxels of the region).
pub const CAMERA_NODE_VOXELS: f32 = 8.0;
/// The camera probe's tolerance: the transmittance-weighted RMS error of
/// the looked-up density over its weighted mean (`CameraFlow::choose`).
pub const CAMERA_TOLERANCE: f32 = 0.005;
/// Probe lines per region, and their march step in voxels.
const CAMERA_PROBES: u64 = 512;
const PROBE_VOXELS: f32 = 2.0;

/// The shift at nodes `t0 + k·h` along a ray, the last one at `last`
/// (a shorter span), linear between them and constant past `last`. It
/// keeps the nodes of the span last read and the one before, so a march
/// reading a sample, the next one, then the first again (its Lve) looks no
/// node up twice.
#[derive(Clone, Copy, Debug)]
pub struct NodeShift {
    t0: f32,
    inv_h: f32,
    h: f32,
    last: f32,
    /// The span last read: from node `k` (at `tb`, shift `b`) to node
    /// `k + 1` (`c`), `inv_bc` over its length; where `back`, the span
    /// before it too (node `k − 1` at `ta`, shift `a`).
    k: u32,
    back: bool,
    a: Vec3A,
    b: Vec3A,
    c: Vec3A,
    ta: f32,
    tb: f32,
    inv_ab: f32,
    inv_bc: f32,
}

impl NodeShift {
    /// Nodes from `t0` `h` apart up to `last`; `node(t)` is the shift at
    /// the ray's point `t`.
    #[inline]
    pub fn new(t0: f32, h: f32, last: f32, node: impl Fn(f32) -> Vec3A) -> NodeShift {
        let mut n = NodeShift {
            t0,
            inv_h: 1.0 / h,
            h,
            last,
            k: 0,
            back: false,
            a: Vec3A::ZERO,
            b: Vec3A::ZERO,
            c: Vec3A::ZERO,
            ta: t0,
            tb: t0,
            inv_ab: 0.0,
            inv_bc: 0.0,
        };
        n.span(0, &node);
        n
    }

    #[inline(always)]
    fn node_t(&self, k: u32) -> f32 {
        (self.t0 + k as f32 * self.h).min(self.last)
    }

    /// Make span `k` current, its nodes looked up afresh.
    #[inline(always)]
    fn span(&mut self, k: u32, node: &impl Fn(f32) -> Vec3A) {
        let (tb, tc) = (self.node_t(k), self.node_t(k + 1));
        self.k = k;
        self.tb = tb;
        self.b = node(tb);
        self.c = node(tc);
        self.inv_bc = inv_len(tb, tc);
        self.back = false;
    }

    /// The interpolated shift at `t` (before `t0`: node 0's).
    #[inline(always)]
    pub fn at(&mut self, t: f32, node: impl Fn(f32) -> Vec3A) -> Vec3A {
        let k = ((t - self.t0) * self.inv_h).max(0.0) as u32;
        if k != self.k {
            if k == self.k + 1 {
                let tc = self.node_t(k + 1);
                let tb = self.node_t(k);
                (self.a, self.b, self.ta, self.inv_ab) = (self.b, self.c, self.tb, self.inv_bc);
                self.c = node(tc);
                (self.tb, self.inv_bc) = (tb, inv_len(tb, tc));
                self.back = true;
                self.k = k;
            } else if k + 1 == self.k && self.back {
                let f = ((t - self.ta) * self.inv_ab).clamp(0.0, 1.0);
                return self.a.lerp(self.b, f);
            } else {
                self.span(k, &node);
            }
        }
        let f = ((t - self.tb) * self.inv_bc).clamp(0.0, 1.0);
        self.b.lerp(self.c, f)
    }
}

/// 1 / (b − a), 0 for an empty span (its nodes are one).
#[inline(always)]
fn inv_len(a: f32, b: f32) -> f32 {
    if b > a {
        1.0 / (b - a)
    } else {
        0.0
    }
}

/// How camera rays cross a region's velocity field.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CameraFlow {
    /// No velocity field over an open shutter.
    None,
    /// At nodes `CAMERA_NODE_VOXELS` apart: the probed error is within
    /// `CAMERA_TOLERANCE`.
    Linear { err: f32 },
    /// An exact velocity lookup per sample: the nodes missed it.
    Exact { err: f32 },
}

impl CameraFlow {
    /// Nodes where `r`'s probe (random lines through it at random times
    /// of `shutter`) keeps them within `CAMERA_TOLERANCE`.
    pub fn choose(r: &PreparedRegion, shutter: Shutter) -> CameraFlow {
        if !r.advects() {
            return CameraFlow::None;
        }
        let err = probe(r, shutter);
        if err <= CAMERA_TOLERANCE {
            CameraFlow::Linear { err }
        } else {
            CameraFlow::Exact { err }
        }
    }

    pub fn is_linear(&self) -> bool {
        matches!(self, CameraFlow::Linear { .. })
    }
}

/// The transmittance-weighted RMS error of density looked up through the
/// nodes against exact advection, over the weighted mean exact density:
/// along `CAMERA_PROBES` lines through `r` (uniform points of its ray box,
/// uniform directions) at random times of `shutter`, samples 2 voxels apart.
fn probe(r: &PreparedRegion, shutter: Shutter) -> f32 {
    let Some(m) = r.motion.as_deref() else {
        return 0.0;
    };
    let (grid, extent) = (&r.region.density, &r.lookup_extent);
    let b = r.hit_extent;
    let diag = (b.max - b.min).length();
    let sigma_t = luminance(r.sigma_t);
    let mut rows = Vec::new();
    for i in 0..CAMERA_PROBES {
        let key = 0xca3e_u64 << 44 | i << 3;
        let u = Vec3A::new(hash01(key), hash01(key | 1), hash01(key | 2));
        let p = b.min + (b.max - b.min) * u;
        let (z, phi) = (
            1.0 - 2.0 * hash01(key | 3),
            std::f32::consts::TAU * hash01(key | 4),
        );
        let s = (1.0 - z * z).max(0.0).sqrt();
        let dv = Vec3A::new(s * phi.cos(), s * phi.sin(), z);
        let frames = shutter.open + (shutter.close - shutter.open) * hash01(key | 5);
        let at = Instant::new(frames, shutter.fps);
        // The line in the frame's pose, as a unit world ray.
        let w = r.region.to_world;
        let d = w.transform_vector3a(dv).normalize();
        let fr = Ray::new(w.transform_point3a(p) - d * diag, d);
        let Some((t0, t1)) = r.intersect(&fr, 0.0, f32::INFINITY) else {
            continue;
        };
        let Some(flow) = m.flow_in(&r.from_lookup, &r.to_lookup.matrix3, at) else {
            return 0.0;
        };
        let lr = fr.transformed(&r.to_lookup);
        let node = |t: f32| m.shift_in(&flow, lr.at(t));
        let Some((mut nodes, first, last)) = camera_nodes(r, &fr, node) else {
            continue;
        };
        let step = PROBE_VOXELS * r.voxel;
        let (mut tau, mut t) = (0.0f32, t0 + 0.5 * step);
        while t < t1 {
            let x = lr.at(t);
            let exact = grid.at_lookup(extent, m.advect_in(&flow, x));
            let linear = if t >= first && t <= last {
                grid.at_lookup(extent, x - nodes.at(t, node))
            } else {
                exact
            };
            let tr = (-sigma_t * tau).exp();
            if tr > 0.0 && (exact > 0.0 || linear > 0.0) {
                rows.push(probe_row(tr as f64, linear as f64, exact as f64));
            }
            tau += exact * step;
            t += step;
        }
    }
    probe_error(&rows)
}

/// The camera march's nodes of region `r` along its frame-pose world ray
/// `fr`, `node(t)` the shift at the ray's point `t`: inside the extent,
/// the first and last a voxel from its faces (there a fluid's velocity
/// falls to zero within a voxel, which a span across the face would
/// smear over a whole node spacing); with the first and last node's `t`,
/// outside which lookups stay exact. None where the ray misses the extent.
#[inline]
pub fn camera_nodes(
    r: &PreparedRegion,
    fr: &Ray,
    node: impl Fn(f32) -> Vec3A,
) -> Option<(NodeShift, f32, f32)> {
    let (tin, tout) =
        r.region
            .extent
            .intersect(&fr.transformed(&r.to_volume), 0.0, f32::INFINITY)?;
    let h = CAMERA_NODE_VOXELS * r.voxel;
    let last = (tout - r.voxel).max(tin);
    let first = (tin + r.voxel).min(last);
    Some((NodeShift::new(first, h, last, node), first, last))
}
