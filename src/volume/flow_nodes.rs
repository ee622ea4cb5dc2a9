//! A velocity field's flow piecewise linear along a ray (docs/dev/conventions.md#velocity):
//! the shift s(x) = W·v(x)·Δt of a lookup at x − s(x) is looked up at
//! nodes a spacing apart along the ray and interpolated between them, one
//! velocity lookup per node instead of one per sample. Exact for a
//! uniform or affine field (a drift, a rigid turn) wherever its trilinear
//! lookups blend stored voxels only (`node_span`), otherwise biased by how
//! much the flow bends between nodes: shadow rays
//! (`integrator/single/flow.rs`) and camera rays (`CameraFlow`) take the
//! coarsest spacing of `NODE_VOXELS` that a prepare-time probe against
//! exact advection keeps within its tolerance, else exact lookups.

use glam::Vec3A;

use super::majorant::DensityAlong;
use super::motion::{Flow, PreparedMotion};
use super::probe::{hash01, probe_error, probe_row};
use super::{Instant, PreparedRegion, Shutter};
use crate::math::{luminance, Ray};

/// Node spacings tried, coarsest first, in voxels of the region: the
/// probes take the coarsest that passes (`WHOLE`: nodes only at the ends
/// of the ray's span through the field, exact for an affine one).
pub const NODE_VOXELS: [f32; 5] = [WHOLE, 32.0, 16.0, 8.0, 4.0];
/// A spacing longer than any ray: one span from the first node to the last.
pub const WHOLE: f32 = 1.0e9;
/// The camera probe's tolerance: the transmittance-weighted RMS error of
/// the looked-up density over its weighted mean (`choose_camera_nodes`).
pub const CAMERA_TOLERANCE: f32 = 0.005;
/// Probe lines per region, and their march step in voxels.
const CAMERA_PROBES: u64 = 512;
const PROBE_VOXELS: f32 = 2.0;

/// `--stats`' words for a node spacing in voxels.
pub fn spacing_words(voxels: f32) -> String {
    if voxels >= WHOLE {
        "at the ends of each ray's span".into()
    } else {
        format!("at nodes {voxels} voxels apart")
    }
}

/// The shift at nodes `t0 + k·h` along a ray, the last one at `last`
/// (a shorter span), linear between them: on the span last read it is
/// `b + ds·(t − tb)`, one compare and a multiply-add per sample. It keeps
/// the span before too, so a march reading a sample, the next one, then
/// the first again (its Lve) looks no node up twice. Callers read it on
/// `[t0, last]` only (before `t0`: node 0's line, past `last`: the last
/// span's).
#[derive(Clone, Copy, Debug)]
pub struct NodeShift {
    t0: f32,
    inv_h: f32,
    h: f32,
    last: f32,
    /// The span last read, `k`: valid for `t` in `[lo, hi)`, from node
    /// `k` (at `tb`, shift `b`) with slope `ds`; `c` is node `k + 1`'s.
    k: u32,
    lo: f32,
    hi: f32,
    tb: f32,
    b: Vec3A,
    ds: Vec3A,
    c: Vec3A,
    /// The span before it (`[plo, phi)`, from `ptb`, `pb`, `pds`) where
    /// `back`.
    back: bool,
    plo: f32,
    phi: f32,
    ptb: f32,
    pb: Vec3A,
    pds: Vec3A,
}

impl NodeShift {
    /// Nodes from `t0` `h` apart up to `last`; `node(t)` is the shift at
    /// the ray's point `t`.
    #[inline]
    pub fn new(t0: f32, h: f32, last: f32, node: impl Fn(f32) -> Vec3A) -> NodeShift {
        // `WHOLE` voxels of a huge voxel overflow to ∞, and node 0 at
        // t0 + 0·∞ would be NaN: a finite h gives the same single span.
        let h = h.min(f32::MAX);
        let mut n = NodeShift {
            t0,
            inv_h: 1.0 / h,
            h,
            last,
            k: 0,
            lo: 0.0,
            hi: 0.0,
            tb: t0,
            b: Vec3A::ZERO,
            ds: Vec3A::ZERO,
            c: Vec3A::ZERO,
            back: false,
            plo: 0.0,
            phi: 0.0,
            ptb: 0.0,
            pb: Vec3A::ZERO,
            pds: Vec3A::ZERO,
        };
        let b = node(t0);
        n.set_span(0, b, &node);
        n
    }

    #[inline(always)]
    fn node_t(&self, k: u32) -> f32 {
        (self.t0 + k as f32 * self.h).min(self.last)
    }

    /// Make span `k` current, node `k`'s shift `b`, node `k + 1` looked up.
    #[inline(always)]
    fn set_span(&mut self, k: u32, b: Vec3A, node: &impl Fn(f32) -> Vec3A) {
        let (tb, tc) = (self.node_t(k), self.node_t(k + 1));
        let c = node(tc);
        self.k = k;
        self.tb = tb;
        self.b = b;
        self.c = c;
        self.ds = if tc > tb {
            (c - b) / (tc - tb)
        } else {
            Vec3A::ZERO
        };
        self.lo = if k == 0 { f32::NEG_INFINITY } else { tb };
        // The last span holds past `last` too.
        self.hi = if tc >= self.last { f32::INFINITY } else { tc };
    }

    /// The interpolated shift at `t`.
    #[inline(always)]
    pub fn at(&mut self, t: f32, node: impl Fn(f32) -> Vec3A) -> Vec3A {
        if t >= self.lo && t <= self.hi {
            return self.b + self.ds * (t - self.tb);
        }
        self.seek(t, &node)
    }

    /// The line of the span holding `t`: the shift there is
    /// `s + ds·t`, up to (and at) the returned end of the span.
    #[inline]
    pub fn line(&mut self, t: f32, node: impl Fn(f32) -> Vec3A) -> (Vec3A, Vec3A, f32) {
        self.at(t, &node);
        (self.b - self.ds * self.tb, self.ds, self.hi)
    }

    /// `at` off the current span: the one before, the next (one node
    /// looked up), or any other (two).
    #[inline(never)]
    fn seek(&mut self, t: f32, node: &impl Fn(f32) -> Vec3A) -> Vec3A {
        if self.back && t >= self.plo && t <= self.phi {
            return self.pb + self.pds * (t - self.ptb);
        }
        let k = ((t - self.t0) * self.inv_h).max(0.0) as u32;
        if k == self.k + 1 {
            (self.back, self.plo, self.phi) = (true, self.lo, self.hi);
            (self.ptb, self.pb, self.pds) = (self.tb, self.b, self.ds);
            self.set_span(k, self.c, node);
        } else {
            self.back = false;
            let b = node(self.node_t(k));
            self.set_span(k, b, node);
        }
        // Rounding may put `t` a hair outside the span `k` it floors to.
        (self.lo, self.hi) = (self.lo.min(t), self.hi.max(t));
        self.b + self.ds * (t - self.tb)
    }
}

/// The range of `r`'s lookup-space ray `lr` within `[tmin, tmax]` where
/// its flow goes through nodes: inside the extent and inside the velocity
/// grid's active box (`PreparedMotion::flow_interior`; past its last
/// voxel centres a field falls to zero within a voxel, which a span
/// across it would smear over the whole span). None: lookups all exact.
#[inline]
pub fn node_span(
    r: &PreparedRegion,
    m: &PreparedMotion,
    flow: &Flow,
    lr: &Ray,
    (tmin, tmax): (f32, f32),
) -> Option<(f32, f32)> {
    let (a, b) = r.lookup_extent.intersect(lr, tmin, tmax)?;
    m.flow_interior(flow, lr, a, b)
}

/// The density sum of region `r` along its lookup-space ray `lr` over
/// the march lattice (`step`, `offset`) of `[t0, t1]`, each sample where
/// `flow` came from: exactly, or with `nodes` (a spacing in voxels) the
/// shift at nodes that far apart over `node_span`, linear between them.
/// Empty cells of the (dilated) majorant are skipped.
pub fn advected_sum(
    r: &PreparedRegion,
    m: &PreparedMotion,
    flow: &Flow,
    lr: &Ray,
    (t0, t1): (f32, f32),
    (step, offset): (f32, f32),
    nodes: Option<f32>,
) -> f32 {
    let span = nodes.and_then(|v| Some((v, node_span(r, m, flow, lr, (t0, t1))?)));
    let Some((voxels, (a, b))) = span else {
        let exact = |t: f32| r.density_at(m.advect_in(flow, lr.at(t)));
        return march_by(r, lr, (t0, t1), (step, offset), exact);
    };
    let node = |t: f32| m.shift_in(flow, lr.at(t));
    let density = NodeDensity {
        r,
        m,
        flow,
        lr,
        span: (a, b),
        nodes: NodeShift::new(a, voxels * r.voxel, b, node),
        o: Vec3A::ZERO,
        d: Vec3A::ZERO,
        end: f32::NEG_INFINITY,
    };
    march_by(r, lr, (t0, t1), (step, offset), density)
}

/// `density(t)` summed over the lattice of `[t0, t1]` (times the step),
/// empty majorant cells along the lookup-space ray `lr` skipped.
#[inline(always)]
fn march_by(
    r: &PreparedRegion,
    lr: &Ray,
    (t0, t1): (f32, f32),
    (step, offset): (f32, f32),
    density: impl DensityAlong,
) -> f32 {
    match &r.majorant {
        Some(mj) => mj.march_by(lr, t0, t1, step, offset, density),
        None => super::majorant::march_samples(t0, t1, step, offset, density),
    }
}

/// The density where the flow at lookup-space point `x` came from (out
/// of line: the node march's rare exact samples).
#[inline(never)]
fn advected(r: &PreparedRegion, m: &PreparedMotion, flow: &Flow, x: Vec3A) -> f32 {
    r.density_at(m.advect_in(flow, x))
}

/// A shadow march's density through the flow at nodes (`advected_sum`):
/// over `span` the lookup point less the interpolated shift, exact
/// advection outside it. Within a node span the advected lookups lie on
/// a line, `o + d·t` up to `end`: a sample costs what a still one does.
struct NodeDensity<'a> {
    r: &'a PreparedRegion,
    m: &'a PreparedMotion,
    flow: &'a Flow,
    lr: &'a Ray,
    span: (f32, f32),
    nodes: NodeShift,
    o: Vec3A,
    d: Vec3A,
    /// The current node span's end (−∞ outside `span`).
    end: f32,
}

impl NodeDensity<'_> {
    /// A sample off the current line (marches run forward): the next node
    /// span's line, or an exact lookup outside `span`.
    #[inline(never)]
    fn off_line(&mut self, t: f32) -> f32 {
        let x = self.lr.at(t);
        if !(t >= self.span.0 && t <= self.span.1) {
            self.end = f32::NEG_INFINITY;
            return advected(self.r, self.m, self.flow, x);
        }
        let (m, f, lr) = (self.m, self.flow, self.lr);
        let (s, ds, end) = self.nodes.line(t, |u| m.shift_in(f, lr.at(u)));
        (self.o, self.d, self.end) = (lr.o - s, lr.d - ds, end.min(self.span.1));
        self.r.density_at(self.o + self.d * t)
    }
}

impl DensityAlong for NodeDensity<'_> {
    #[inline(always)]
    fn at(&mut self, t: f32) -> f32 {
        if t <= self.end {
            return self.r.density_at(self.o + self.d * t);
        }
        self.off_line(t)
    }
}

/// The node spacing a probe picked for rays through a velocity field:
/// camera rays (`choose_camera_nodes`) or single scattering's shadow rays
/// (`integrator::single::flow::choose_shadow_nodes`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum NodeChoice {
    /// No velocity field over an open shutter (or, for shadows, no light).
    None,
    /// At nodes `voxels` apart (`NODE_VOXELS`, the coarsest whose probed
    /// error is within the tolerance).
    Linear { err: f32, voxels: f32 },
    /// An exact velocity lookup per sample: every spacing missed it (`err`
    /// the finest's).
    Exact { err: f32 },
}

impl NodeChoice {
    /// The coarsest spacing of `NODE_VOXELS` whose `probe(voxels)` error
    /// is within `tolerance`, else exact lookups.
    pub fn coarsest(tolerance: f32, mut probe: impl FnMut(f32) -> f32) -> NodeChoice {
        let mut err = 0.0;
        for voxels in NODE_VOXELS {
            err = probe(voxels);
            if err <= tolerance {
                return NodeChoice::Linear { err, voxels };
            }
        }
        NodeChoice::Exact { err }
    }

    /// The node spacing in voxels, None for exact lookups.
    pub fn spacing(&self) -> Option<f32> {
        match *self {
            NodeChoice::Linear { voxels, .. } => Some(voxels),
            _ => None,
        }
    }
}

/// How camera rays cross a region's velocity field.
pub type CameraFlow = NodeChoice;

/// The coarsest nodes that `r`'s probe (random lines through it at random
/// times of `shutter`) keeps within `CAMERA_TOLERANCE`.
pub fn choose_camera_nodes(r: &PreparedRegion, shutter: Shutter) -> CameraFlow {
    if !r.advects() {
        return CameraFlow::None;
    }
    let lines = probe_lines(r, shutter);
    NodeChoice::coarsest(CAMERA_TOLERANCE, |voxels| probe(r, &lines, voxels))
}

/// A probe line: the lookup-space ray, its flow, its range inside `r`,
/// and per sample (`t`, transmittance, exact density).
pub(crate) struct ProbeLine {
    lr: Ray,
    flow: Flow,
    span: (f32, f32),
    samples: Vec<(f32, f32, f32)>,
}

/// `CAMERA_PROBES` lines through `r` (uniform points of its ray box,
/// uniform directions) at random times of `shutter`, samples 2 voxels
/// apart, with the exact advected density at each.
pub(crate) fn probe_lines(r: &PreparedRegion, shutter: Shutter) -> Vec<ProbeLine> {
    let Some(m) = r.motion.as_deref() else {
        return Vec::new();
    };
    let (grid, extent) = (&r.region.density, &r.lookup_extent);
    let b = r.hit_extent;
    let diag = (b.max - b.min).length();
    let sigma_t = luminance(r.sigma_t);
    let step = PROBE_VOXELS * r.voxel;
    let mut lines = Vec::new();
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
        let Some(flow) = r.flow_at(at) else {
            continue;
        };
        let lr = fr.transformed(&r.to_lookup);
        let mut samples = Vec::new();
        let (mut tau, mut t) = (0.0f32, t0 + 0.5 * step);
        while t < t1 {
            let exact = grid.at_lookup(extent, m.advect_in(&flow, lr.at(t)));
            samples.push((t, (-sigma_t * tau).exp(), exact));
            tau += exact * step;
            t += step;
        }
        lines.push(ProbeLine {
            lr,
            flow,
            span: (t0, t1),
            samples,
        });
    }
    lines
}

/// The transmittance-weighted RMS error of density looked up through
/// nodes `voxels` apart against exact advection along `lines`, over the
/// weighted mean exact density.
pub(crate) fn probe(r: &PreparedRegion, lines: &[ProbeLine], voxels: f32) -> f32 {
    let Some(m) = r.motion.as_deref() else {
        return 0.0;
    };
    let (grid, extent) = (&r.region.density, &r.lookup_extent);
    let mut rows = Vec::new();
    for l in lines {
        let node = |t: f32| m.shift_in(&l.flow, l.lr.at(t));
        let span = node_span(r, m, &l.flow, &l.lr, l.span);
        let mut nodes = span.map(|(a, b)| NodeShift::new(a, voxels * r.voxel, b, node));
        for &(t, tr, exact) in &l.samples {
            let linear = match (&mut nodes, span) {
                (Some(n), Some((a, b))) if t >= a && t <= b => {
                    grid.at_lookup(extent, l.lr.at(t) - n.at(t, node))
                }
                _ => exact,
            };
            if tr > 0.0 && (exact > 0.0 || linear > 0.0) {
                rows.push(probe_row(tr as f64, linear as f64, exact as f64));
            }
        }
    }
    probe_error(&rows)
}

/// The camera march's nodes `voxels` apart for region `r` along its
/// frame-pose world ray `fr` (lookup-space ray `lr`) through `flow`,
/// `node(t)` the shift at the ray's point `t`: over `node_span`, with the
/// first and last node's `t`, outside which lookups stay exact. None
/// where the ray misses that span.
#[inline]
pub fn camera_nodes(
    r: &PreparedRegion,
    (fr, lr): (&Ray, &Ray),
    flow: &Flow,
    voxels: f32,
    node: impl Fn(f32) -> Vec3A,
) -> Option<(NodeShift, f32, f32)> {
    let m = r.motion.as_deref()?;
    let (t0, t1) = r.intersect(fr, 0.0, f32::INFINITY)?;
    let (first, last) = node_span(r, m, flow, lr, (t0, t1))?;
    let h = voxels * r.voxel;
    Some((NodeShift::new(first, h, last, node), first, last))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One span from `t0` to `last`, also where `WHOLE` voxels of a huge
    /// voxel overflow h to ∞: an affine shift comes back exactly.
    #[test]
    fn a_whole_span_holds_for_any_voxel() {
        let shift = |t: f32| Vec3A::new(2.0 * t + 1.0, -t, 0.5);
        for h in [WHOLE * 0.1, WHOLE * 1e30, f32::INFINITY] {
            let mut n = NodeShift::new(1.0, h, 9.0, shift);
            for t in [1.0f32, 2.5, 9.0] {
                let got = n.at(t, shift);
                assert!(
                    (got - shift(t)).abs().max_element() < 1e-5,
                    "h {h}, t {t}: {got}"
                );
            }
        }
    }
}
