//! A velocity field's shift along one ray, piecewise linear
//! (docs/dev/conventions.md#velocity): at nodes a spacing apart over the
//! velocity grid's active box (`NodeShift`), ramping to 0 over the voxel
//! past its last centres where lookups fall to 0, and 0 beyond
//! (`FlowAlong`). Which spacing a region's rays take is `flow_nodes`'.

use glam::Vec3A;

use super::motion::{Flow, PreparedMotion};
use crate::math::Ray;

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
    /// Node 0's shift.
    s0: Vec3A,
}

impl NodeShift {
    /// Nodes from `t0` `h` apart up to `last`; `node(t)` is the shift at
    /// the ray's point `t` (node 0's is `start()`).
    #[inline]
    pub fn new(t0: f32, h: f32, last: f32, node: impl Fn(f32) -> Vec3A) -> NodeShift {
        NodeShift::starting(t0, h, last, None, node)
    }

    /// `new`, node 0's shift `s0` where given (else looked up).
    #[inline]
    pub fn starting(
        t0: f32,
        h: f32,
        last: f32,
        s0: Option<Vec3A>,
        node: impl Fn(f32) -> Vec3A,
    ) -> NodeShift {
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
            s0: Vec3A::ZERO,
        };
        let b = s0.unwrap_or_else(|| node(t0));
        n.s0 = b;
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

    /// Node 0's shift, at `t0`.
    #[inline]
    pub fn start(&self) -> Vec3A {
        self.s0
    }

    /// The last node's shift, at `last` (looked up where the march is not
    /// on the last span yet).
    #[inline]
    pub fn end(&mut self, node: impl Fn(f32) -> Vec3A) -> Vec3A {
        if self.hi < f32::INFINITY {
            self.at(self.last, &node);
        }
        self.c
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

/// The longest ramp (`FlowAlong`), in the velocity grid's voxels: a ray
/// crossing the last voxel past the centres at up to 75° from square-on.
/// A longer one grazes a face, where the field along it bends too much
/// for a line, and its samples look the flow up exactly.
pub const RAMP_VOXELS: f32 = 4.0;

/// Where along a ray (within the range it was made for) its flow goes
/// through nodes, `[first, last]`, and where it is 0: before `zin` and
/// after `zout` (`zin <= first <= last <= zout`); between, a ramp where
/// `ramp_in` (`ramp_out`), else exact lookups.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NodeSpan {
    pub zin: f32,
    pub first: f32,
    pub last: f32,
    pub zout: f32,
    pub ramp_in: bool,
    pub ramp_out: bool,
}

/// The nodes of `r`'s lookup-space ray `lr` within `[tmin, tmax]`: inside
/// the velocity grid's active box (`PreparedMotion::flow_ranges`; past
/// its last voxel centres a field falls to zero within a voxel, which a
/// node span across it would smear over the whole span), and where its
/// lookups may be non-zero. None: the ray misses the active box, lookups
/// all exact.
#[inline]
pub fn node_span(
    m: &PreparedMotion,
    flow: &Flow,
    lr: &Ray,
    (tmin, tmax): (f32, f32),
) -> Option<NodeSpan> {
    let f = m.flow_ranges(flow, lr, (tmin, tmax))?;
    let ((first, last), speed) = (f.interior, f.speed);
    let (zin, zout) = f
        .support
        .map_or((first, last), |(u, v)| (u.min(first), v.max(last)));
    let short = |len: f32| len * speed <= RAMP_VOXELS;
    Some(NodeSpan {
        zin,
        first,
        last,
        zout,
        ramp_in: short(first - zin),
        ramp_out: short(zout - last),
    })
}

/// A ray's shift along all of its `NodeSpan`: 0 before `zin`, a linear
/// ramp from 0 to node 0's shift up to `first`, the nodes (`NodeShift`)
/// up to `last`, a ramp from the last node's shift to 0 at `zout`, then
/// 0. The ramps stand for the trilinear fall to 0 past the last voxel
/// centres (exact across one face square-on; off by the face's variation
/// over that voxel otherwise), so no sample there looks the flow up.
#[derive(Clone, Copy, Debug)]
pub struct FlowAlong {
    span: NodeSpan,
    nodes: NodeShift,
    /// The last node's shift, once a ramp out asked for it.
    end: Option<Vec3A>,
}

impl FlowAlong {
    /// The shift along `span` with nodes `h` apart (`node(t)` the exact
    /// shift at the ray's point `t`).
    #[inline]
    pub fn new(span: NodeSpan, h: f32, node: impl Fn(f32) -> Vec3A) -> FlowAlong {
        FlowAlong::starting(span, h, None, node)
    }

    /// `new`, node 0's shift `s0` where given (else looked up).
    #[inline]
    pub fn starting(
        span: NodeSpan,
        h: f32,
        s0: Option<Vec3A>,
        node: impl Fn(f32) -> Vec3A,
    ) -> FlowAlong {
        FlowAlong {
            nodes: NodeShift::starting(span.first, h, span.last, s0, node),
            span,
            end: None,
        }
    }

    /// The shift at `t`.
    #[inline(always)]
    pub fn at(&mut self, t: f32, node: impl Fn(f32) -> Vec3A) -> Vec3A {
        if t >= self.span.first && t <= self.span.last {
            return self.nodes.at(t, node);
        }
        match self.outside(t, &node) {
            Some((s, ds, _)) => s + ds * t,
            None => node(t),
        }
    }

    /// The line of the piece holding `t`: the shift there is `s + ds·t`,
    /// up to (and at) the returned end of the piece; None where the
    /// piece's lookups are exact (a grazing ramp).
    #[inline]
    pub fn line(&mut self, t: f32, node: impl Fn(f32) -> Vec3A) -> Option<(Vec3A, Vec3A, f32)> {
        if t >= self.span.first && t <= self.span.last {
            let (s, ds, end) = self.nodes.line(t, node);
            return Some((s, ds, end.min(self.span.last)));
        }
        self.outside(t, &node)
    }

    /// `line` off the nodes: a ramp, exact, or 0.
    #[inline(never)]
    fn outside(&mut self, t: f32, node: &impl Fn(f32) -> Vec3A) -> Option<(Vec3A, Vec3A, f32)> {
        let NodeSpan {
            zin,
            first,
            last,
            zout,
            ramp_in,
            ramp_out,
        } = self.span;
        if t >= zin && t < first {
            // 0 at zin, node 0's shift at first.
            let ds = self.nodes.start() / (first - zin);
            return ramp_in.then_some((-ds * zin, ds, first));
        }
        if t > last && t <= zout {
            if !ramp_out {
                return None;
            }
            let e = match self.end {
                Some(e) => e,
                None => *self.end.insert(self.nodes.end(node)),
            };
            let ds = -e / (zout - last);
            return Some((-ds * zout, ds, zout));
        }
        let end = if t < zin { zin } else { f32::INFINITY };
        Some((Vec3A::ZERO, Vec3A::ZERO, end))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::volume::flow_nodes::WHOLE;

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

    /// A uniform velocity over exactly the voxels 0..8 per axis: along a
    /// ray crossing its faces square-on, the shift is v·Δt inside, the
    /// ramps follow the trilinear fall to 0 over the voxel past the last
    /// centres (off by the interior's 1/256-voxel hair at most), and it
    /// is 0 beyond. A ray grazing a face for longer than `RAMP_VOXELS`
    /// looks the shift up exactly there.
    #[test]
    fn ramps_follow_the_trilinear_fall_past_the_last_centres() {
        use crate::volume::motion::{RegionMotion, Velocity};
        use crate::volume::{Instant, Shutter, SparseVec3Grid};
        use glam::{Affine3A, Mat3A};
        let v = [3.0f32, -1.5, 2.0];
        let vox =
            (0..8).flat_map(|x| (0..8).flat_map(move |y| (0..8).map(move |z| ([x, y, z], v))));
        let grid = SparseVec3Grid::from_voxels(vox, Affine3A::IDENTITY);
        let motion = RegionMotion {
            keys: Vec::new(),
            velocity: Some(Velocity::new(grid, 1.0, "vel".into())),
        };
        let shutter = Shutter {
            open: -0.5,
            close: 0.5,
            fps: 24.0,
        };
        let m = PreparedMotion::new(&motion, Affine3A::IDENTITY, shutter).unwrap();
        let flow = m
            .flow_in(
                &Affine3A::IDENTITY,
                &Mat3A::IDENTITY,
                Instant::new(0.5, 24.0),
            )
            .unwrap();
        let full = (Vec3A::from(v) * (0.5 / 24.0)).abs().max_element();
        let square = Ray::new(Vec3A::new(-3.0, 3.3, 4.6), Vec3A::X);
        let exact = |t: f32| m.shift_in(&flow, square.at(t));
        let span = node_span(&m, &flow, &square, (0.0, 14.0)).unwrap();
        assert!(span.ramp_in && span.ramp_out, "{span:?}");
        assert!((span.zin - 2.0).abs() < 1e-5 && (span.zout - 11.0).abs() < 1e-5);
        let mut a = FlowAlong::new(span, WHOLE, exact);
        for i in 0..=400 {
            let t = i as f32 * 0.035;
            let (got, want) = (a.at(t, exact), exact(t));
            let err = (got - want).abs().max_element();
            assert!(err <= 0.004 * full, "t {t}: {got} vs {want}");
            if !(t > 1.99 && t < 11.01) {
                assert_eq!(got, Vec3A::ZERO, "t {t}");
            }
        }
        // Into the box through the slab past z = 0, 6.5 voxels along it.
        let d = Vec3A::new(1.0, 0.0, 0.15).normalize();
        let grazing = Ray::new(Vec3A::new(-1.5, 3.3, -1.05), d);
        let exact = |t: f32| m.shift_in(&flow, grazing.at(t));
        let span = node_span(&m, &flow, &grazing, (0.0, 20.0)).unwrap();
        assert!(!span.ramp_in && span.ramp_out, "{span:?}");
        let mut a = FlowAlong::new(span, WHOLE, exact);
        let mut t = span.zin;
        while t < span.first {
            assert_eq!(a.at(t, exact), exact(t), "t {t}");
            t += 0.1;
        }
    }
}
