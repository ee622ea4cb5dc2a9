//! A velocity field's flow piecewise linear along a ray (docs/dev/conventions.md#velocity):
//! the shift s(x) = W·v(x)·Δt of a lookup at x − s(x) is looked up at
//! nodes a spacing apart along the ray and interpolated between them, one
//! velocity lookup per node instead of one per sample. Exact for a
//! uniform or affine field (a drift, a rigid turn) wherever its trilinear
//! lookups blend stored voxels only (`node_span`), otherwise biased by how
//! much the flow bends between nodes. Past the last voxel centres, where a
//! lookup falls to 0 over a voxel, the shift ramps linearly to 0 at the
//! box outside which every lookup is 0 (`FlowAlong`): no lookup there
//! either, exact for a ray crossing one face square-on. Shadow rays
//! (`integrator/single/flow.rs`) and camera rays (`CameraFlow`) take the
//! coarsest spacing of `NODE_VOXELS` that a prepare-time probe against
//! exact advection keeps within its tolerance, else exact lookups.

use glam::Vec3A;

pub use super::flow_along::{node_span, FlowAlong, NodeShift, NodeSpan, RAMP_VOXELS};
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

/// How a shadow ray takes a velocity field's flow at nodes: `voxels`
/// apart, and node 0's shift at the ray's origin where the camera march
/// already took it there (`origin`: the region's index in the medium and
/// its lookup-space shift; `MediumRay::flow_shift`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShadowNodes {
    pub voxels: f32,
    pub origin: Option<(usize, Vec3A)>,
}

impl ShadowNodes {
    /// Nodes `voxels` apart, every one looked up.
    pub fn apart(voxels: f32) -> ShadowNodes {
        ShadowNodes {
            voxels,
            origin: None,
        }
    }

    /// These nodes for the medium's region `i`: the origin's shift only
    /// where it is that region's.
    #[inline]
    pub fn for_region(self, i: usize) -> ShadowNodes {
        ShadowNodes {
            origin: self.origin.filter(|o| o.0 == i),
            ..self
        }
    }
}

/// The density sum of region `r` along its lookup-space ray `lr` over
/// the march lattice (`step`, `offset`) of `[t0, t1]`, each sample where
/// `flow` came from: exactly, or with `nodes` the shift at nodes that
/// far apart over `node_span`, linear between them (node 0's shift the
/// origin's, where given and node 0 is the ray's origin, t = 0). Empty
/// cells of the (dilated) majorant are skipped.
pub fn advected_sum(
    r: &PreparedRegion,
    m: &PreparedMotion,
    flow: &Flow,
    lr: &Ray,
    (t0, t1): (f32, f32),
    (step, offset): (f32, f32),
    nodes: Option<ShadowNodes>,
) -> f32 {
    let span = nodes.and_then(|n| Some((n, node_span(m, flow, lr, (t0, t1))?)));
    let Some((nodes, span)) = span else {
        let exact = |t: f32| r.density_at(m.advect_in(flow, lr.at(t)));
        return march_by(r, lr, (t0, t1), (step, offset), exact);
    };
    // Nodes lie inside the active box: the brick fit where it holds.
    let node = |t: f32| m.shift_fit_in(flow, lr.at(t));
    let s0 = nodes.origin.filter(|_| span.first == 0.0).map(|o| o.1);
    let density = NodeDensity {
        r,
        m,
        flow,
        lr,
        along: FlowAlong::starting(span, nodes.voxels * r.voxel, s0, node),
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

/// A shadow march's density through the flow at nodes (`advected_sum`):
/// the lookup point less the shift along the ray (`FlowAlong`). Within
/// each of its pieces the advected lookups lie on a line, `o + d·t` up
/// to `end`: a sample costs what a still one does.
struct NodeDensity<'a> {
    r: &'a PreparedRegion,
    m: &'a PreparedMotion,
    flow: &'a Flow,
    lr: &'a Ray,
    along: FlowAlong,
    o: Vec3A,
    d: Vec3A,
    /// The current piece's end (−∞ before the first sample).
    end: f32,
}

impl NodeDensity<'_> {
    /// A sample off the current line (marches run forward): the next
    /// piece's line, or an exact lookup in a grazing ramp.
    #[inline(never)]
    fn off_line(&mut self, t: f32) -> f32 {
        let (m, f, lr) = (self.m, self.flow, self.lr);
        let Some((s, ds, end)) = self.along.line(t, |u| m.shift_fit_in(f, lr.at(u))) else {
            self.end = f32::NEG_INFINITY;
            return self.r.density_at(m.advect_in(f, lr.at(t)));
        };
        (self.o, self.d, self.end) = (lr.o - s, lr.d - ds, end);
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
        let node = |t: f32| m.shift_fit_in(&l.flow, l.lr.at(t));
        let span = node_span(m, &l.flow, &l.lr, l.span);
        let mut along = span.map(|s| FlowAlong::new(s, voxels * r.voxel, node));
        for &(t, tr, exact) in &l.samples {
            let linear = match &mut along {
                Some(a) => grid.at_lookup(extent, l.lr.at(t) - a.at(t, node)),
                None => exact,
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
/// `node(t)` the shift at the ray's point `t`: the shift along its
/// `node_span` within the region (`FlowAlong`). None where the ray misses
/// the velocity's active box (lookups stay exact).
#[inline]
pub fn camera_nodes(
    r: &PreparedRegion,
    (fr, lr): (&Ray, &Ray),
    flow: &Flow,
    voxels: f32,
    node: impl Fn(f32) -> Vec3A,
) -> Option<FlowAlong> {
    let m = r.motion.as_deref()?;
    let (t0, t1) = r.intersect(fr, 0.0, f32::INFINITY)?;
    let span = node_span(m, flow, lr, (t0, t1))?;
    Some(FlowAlong::new(span, voxels * r.voxel, node))
}

/// The shift camera rays take at the world point `p` of region `r` at
/// `at`, along a line through it of direction `d` (unit), as `MediumRay`
/// takes it: through the camera's nodes where its probe chose them (the
/// region's whole span of that line), else exactly. For the shadow probe,
/// which reuses it as its rays' node 0 as the render does (`ShadowNodes`).
pub fn camera_shift(r: &PreparedRegion, p: Vec3A, d: Vec3A, at: Instant) -> Option<Vec3A> {
    let (m, flow) = (r.motion.as_deref()?, r.flow_at(at)?);
    let w = r.hit_extent.transformed(&r.region.to_world);
    let back = (w.max - w.min).length() + (p - w.center()).length();
    let fr = r.frame_ray(&Ray::new(p - d * back, d), at);
    let lr = fr.transformed(&r.to_lookup);
    let node = |t: f32| m.shift_fit_in(&flow, lr.at(t));
    let nodes = r.camera_flow.spacing();
    let along = nodes.and_then(|v| camera_nodes(r, (&fr, &lr), &flow, v, node));
    Some(match along {
        Some(mut a) => a.at(back, node),
        None => m.shift_in(&flow, lr.at(back)),
    })
}
