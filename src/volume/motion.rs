//! A region's motion over the shutter (docs/dev/conventions.md#shutter and
//! #velocity): transform keys interpolated as pbrt's AnimatedTransform, and
//! a velocity field advecting every lookup backwards (Eulerian blur).
//!
//! A moving region is rendered in its pose at the frame: a ray at time t
//! is first carried into that pose by the world → world map
//! D(t) = M(0)·M(t)⁻¹ (once per ray), then, with a velocity field, each
//! lookup point p is moved to p − v(p)·Δt, Δt the time from the frame in
//! seconds. A still region has no `PreparedMotion` and pays one branch.

use glam::{Affine3A, Vec3A};

use super::SparseVec3Grid;
use crate::animated_transform::AnimatedTransform;
use crate::math::{Bounds3, Ray};

/// When a sample sees the scene: its time from the frame in frames (what
/// keyframes are in) and in seconds (what velocities are per).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Instant {
    pub frames: f32,
    pub seconds: f32,
}

impl Instant {
    /// The frame itself: every region in its pose at the frame.
    pub const FRAME: Instant = Instant {
        frames: 0.0,
        seconds: 0.0,
    };

    /// `frames` from the frame at `fps` frames per second.
    #[inline]
    pub fn new(frames: f32, fps: f32) -> Instant {
        Instant {
            frames,
            seconds: frames / fps,
        }
    }
}

/// The shutter interval in frames from the frame, and frames per second.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shutter {
    pub open: f32,
    pub close: f32,
    pub fps: f32,
}

impl Shutter {
    /// Open for an interval (close > open): samples spread over it.
    pub fn is_open(&self) -> bool {
        self.close > self.open
    }

    /// The longest time from the frame any sample sees, in seconds.
    pub fn reach_seconds(&self) -> f32 {
        self.open.abs().max(self.close.abs()) / self.fps
    }
}

/// A velocity field of the scene IR: a vec3 grid in the region's volume
/// space (units of that space per second; the region's transform carries
/// it to the world as it carries positions) times `scale`.
#[derive(Clone, Debug)]
pub struct Velocity {
    pub grid: SparseVec3Grid,
    /// `velocity_scale`: multiplies every vector.
    pub scale: f32,
    /// The grid's name(s), for `info` and errors.
    pub name: String,
    /// The largest |v| over the grid's active voxels (before `scale`).
    largest: f32,
    /// The largest |component| per grid axis (`component_bounds`).
    axes: Vec3A,
}

impl Velocity {
    pub fn new(grid: SparseVec3Grid, scale: f32, name: String) -> Velocity {
        Velocity {
            largest: grid.magnitude_range().map_or(0.0, |(_, hi)| hi),
            axes: grid.component_bounds(),
            grid,
            scale,
            name,
        }
    }

    /// The largest |v| · scale over the active voxels (0 when none), in
    /// the volume's units per second.
    pub fn max_speed(&self) -> f32 {
        self.largest * self.scale
    }

    /// How far (world units, along any world axis) a lookup may move over
    /// `shutter` when the region's object → world map is `to_world`.
    pub fn reach(&self, to_world: &Affine3A, shutter: Shutter) -> f32 {
        let m = to_world.matrix3 * self.scale;
        reach_along(&m, self.axes, shutter.reach_seconds()).max_element()
    }
}

/// A region's motion in the scene IR; `Default` is none.
#[derive(Clone, Debug, Default)]
pub struct RegionMotion {
    /// (time in frames, object → world) keys, times increasing; empty or
    /// one key: the region's `to_world` holds at every time.
    pub keys: Vec<(f32, Affine3A)>,
    pub velocity: Option<Velocity>,
}

impl RegionMotion {
    /// No key moves and no velocity field.
    pub fn is_still(&self) -> bool {
        self.velocity.is_none() && AnimatedTransform::new(&self.keys).is_none()
    }
}

/// How far (in voxels) `VelocityField::interior` lies inside its voxel centres.
const INTERIOR_HAIR: f32 = 1.0 / 256.0;

/// A velocity field ready for lookups at points of the region's frame pose.
#[derive(Clone, Debug)]
struct VelocityField {
    grid: SparseVec3Grid,
    /// Frame-pose world → the grid's index space.
    to_index: Affine3A,
    /// A grid vector → world units per second (the region's linear map at
    /// the frame times `scale`).
    to_world: glam::Mat3A,
    /// The largest |component| of a grid vector per grid axis.
    axes: Vec3A,
    /// Where the grid's lookups may be non-zero, in volume space.
    support: Bounds3,
    /// The box of its active voxels' centres, in its index space: a
    /// lookup inside blends voxels of the box only, so an affine field's
    /// lookups there are affine (past it they fall towards 0 over a voxel).
    interior: Bounds3,
    /// The open index-space box outside which every lookup is exactly 0:
    /// its non-zero stored values' box grown by the voxel a lookup blends.
    zero: Bounds3,
    /// Its affine fit per brick where within `fit::FIT_VOXELS` over the
    /// shutter (nodes read it, `shift_fit_in`).
    fits: Option<fit::BrickFits>,
}

/// A velocity field's lookups at one instant in another space S (a
/// region's lookup space), so a march in S advects its points without
/// going through the world: x ↦ x − `shift`·v(`to_index`·x).
#[derive(Clone, Copy, Debug)]
pub struct Flow {
    /// S → the velocity grid's index space.
    to_index: Affine3A,
    /// A grid vector → its displacement in S over the instant's Δt.
    shift: glam::Mat3A,
}

impl Flow {
    /// This flow (made at 1 s from the frame) `seconds` from the frame:
    /// the same bits as `flow_in` at that time.
    #[inline(always)]
    pub fn after(&self, seconds: f32) -> Flow {
        Flow {
            to_index: self.to_index,
            shift: self.shift * seconds,
        }
    }
}

/// A ray's ranges through a velocity field (`PreparedMotion::flow_ranges`).
#[derive(Clone, Copy, Debug)]
pub struct FlowRanges {
    /// Inside the active voxels' centres.
    pub interior: (f32, f32),
    /// Where lookups may be non-zero (None: nowhere).
    pub support: Option<(f32, f32)>,
    /// The ray's speed in the grid's voxels per unit `t`.
    pub speed: f32,
}

/// A region's motion prepared for rendering over one shutter.
#[derive(Clone, Debug)]
pub struct PreparedMotion {
    /// Object → world over time (None: the transform holds).
    transform: Option<AnimatedTransform>,
    /// Object → world at the frame: the pose the region is prepared in.
    frame: Affine3A,
    velocity: Option<VelocityField>,
    /// The shutter's longest reach from the frame, seconds.
    seconds: f32,
}

impl PreparedMotion {
    /// `motion` of a region at `to_world` (its pose at the frame) over
    /// `shutter`; None when nothing moves while it is open.
    pub fn new(
        motion: &RegionMotion,
        to_world: Affine3A,
        shutter: Shutter,
    ) -> Option<PreparedMotion> {
        if !shutter.is_open() {
            return None;
        }
        let transform = AnimatedTransform::new(&motion.keys);
        let velocity = motion.velocity.as_ref().map(|v| VelocityField {
            to_index: v.grid.world_to_index * to_world.inverse(),
            to_world: to_world.matrix3 * v.scale,
            fits: {
                // A grid vector → its index-space shift over the longest reach.
                let to_index = (v.grid.world_to_index * to_world.inverse()).matrix3;
                let k = to_index * to_world.matrix3 * (v.scale * shutter.reach_seconds());
                fit::BrickFits::of(&v.grid, &k)
            },
            axes: v.axes,
            support: support(&v.grid),
            interior: v.grid.index_bbox().map_or(Bounds3::EMPTY, |(lo, hi)| {
                // A hair inside the centres: a node on the box's face then
                // blends the voxels of one brick, not a gather across two.
                let f = |a: [i32; 3], d: f32| Vec3A::from(a.map(|c| c as f32 + d));
                Bounds3::new(f(lo, INTERIOR_HAIR), f(hi, -INTERIOR_HAIR))
            }),
            zero: nonzero_span(&v.grid).map_or(Bounds3::EMPTY, |(lo, hi)| {
                let f = |a: [i32; 3], d: f32| Vec3A::from(a.map(|c| c as f32 + d));
                Bounds3::new(f(lo, -1.0), f(hi, 1.0))
            }),
            grid: v.grid.clone(),
        });
        if transform.is_none() && velocity.is_none() {
            return None;
        }
        Some(PreparedMotion {
            transform,
            frame: to_world,
            velocity,
            seconds: shutter.reach_seconds(),
        })
    }

    /// How far a lookup may be advected along each axis of a space S
    /// whose map from the world (the frame's pose) is linear part `to_s`;
    /// 0 without velocity. Per axis, |(M·v)ᵢ| ≤ Σⱼ |Mᵢⱼ|·max|vⱼ|: a bound,
    /// never an underestimate, and tight for an axis-aligned M.
    pub fn reach_in(&self, to_s: &glam::Mat3A) -> Vec3A {
        match &self.velocity {
            None => Vec3A::ZERO,
            Some(f) => reach_along(&(*to_s * f.to_world), f.axes, self.seconds),
        }
    }

    /// `reach_in`, bounded per box of S: how far (per axis of S) a lookup
    /// at a point of the box may move, from the largest velocity
    /// components among the voxels a lookup there blends (`SpeedBounds`);
    /// S → world (the frame's pose) is `from_s`. None without velocity.
    pub fn reach_over(
        &self,
        from_s: &Affine3A,
        to_s: &glam::Mat3A,
    ) -> Option<impl Fn(&Bounds3) -> Vec3A + '_> {
        let f = self.velocity.as_ref()?;
        let bounds = SpeedBounds::of(&f.grid);
        let to_index = f.to_index * *from_s;
        let m = *to_s * f.to_world;
        Some(move |b: &Bounds3| {
            let v = b.transformed(&to_index);
            // A lookup at p blends voxels floor(p) and floor(p) + 1.
            let lim = Vec3A::splat(1.0e9);
            let lo = v.min.clamp(-lim, lim).floor();
            let hi = v.max.clamp(-lim, lim).floor() + Vec3A::ONE;
            let i = |a: Vec3A| [a.x as i32, a.y as i32, a.z as i32];
            reach_along(&m, bounds.max_in(i(lo), i(hi)), self.seconds)
        })
    }

    /// The volume-space box outside which the velocity field is 0 (so a
    /// lookup there is not carried); None without velocity.
    pub fn flow_support(&self) -> Option<Bounds3> {
        self.velocity.as_ref().map(|f| f.support)
    }

    /// The flow at `at` in a space S: S → world (the frame's pose) is
    /// `from_s`, world → S's linear part `to_s`; None without velocity.
    #[inline]
    pub fn flow_in(&self, from_s: &Affine3A, to_s: &glam::Mat3A, at: Instant) -> Option<Flow> {
        self.velocity.as_ref().map(|f| Flow {
            to_index: f.to_index * *from_s,
            shift: *to_s * f.to_world * at.seconds,
        })
    }

    /// How far (in S, a `flow_in` space) the flow at `x` carried its
    /// lookup: the shift s(x), 0 without velocity.
    #[inline(always)]
    pub fn shift_in(&self, flow: &Flow, x: Vec3A) -> Vec3A {
        match &self.velocity {
            None => Vec3A::ZERO,
            Some(f) => flow.shift * f.grid.sample_index(flow.to_index.transform_point3a(x)),
        }
    }

    /// `shift_in` from the velocity's brick fit where it has one
    /// (`fit::BrickFits`: within `fit::FIT_VOXELS` of the lookup), else
    /// exact: for nodes, which lie inside the active box.
    #[inline(always)]
    pub fn shift_fit_in(&self, flow: &Flow, x: Vec3A) -> Vec3A {
        match &self.velocity {
            None => Vec3A::ZERO,
            Some(f) => {
                let p = flow.to_index.transform_point3a(x);
                let v = match &f.fits {
                    Some(fits) => fits.at(p, |q| f.grid.sample_index(q)),
                    None => f.grid.sample_index(p),
                };
                flow.shift * v
            }
        }
    }

    /// The range of `ray` (in S, a `flow_in` space) within `[tmin, tmax]`
    /// inside the velocity grid's active box (`VelocityField::interior`),
    /// its range where lookups may be non-zero (outside it the shift is
    /// exactly 0; None: nowhere), and its speed in the grid's voxels per
    /// unit `t`; None outside the active box or without velocity.
    #[inline]
    pub fn flow_ranges(
        &self,
        flow: &Flow,
        ray: &Ray,
        (tmin, tmax): (f32, f32),
    ) -> Option<FlowRanges> {
        let f = self.velocity.as_ref()?;
        let ir = ray.transformed(&flow.to_index);
        let interior = f.interior.intersect(&ir, tmin, tmax)?;
        // An empty box's slabs bound nothing: ask it first.
        let support = (!f.zero.is_empty())
            .then(|| f.zero.intersect(&ir, tmin, tmax))
            .flatten();
        Some(FlowRanges {
            interior,
            support,
            speed: ir.d.length(),
        })
    }

    /// The point of S (a `flow_in` space) where the flow at `x` came from.
    #[inline(always)]
    pub fn advect_in(&self, flow: &Flow, x: Vec3A) -> Vec3A {
        x - self.shift_in(flow, x)
    }

    /// The world → world map from time `at` into the frame's pose, D(t).
    #[inline]
    pub fn to_frame(&self, at: Instant) -> Option<Affine3A> {
        self.transform
            .as_ref()
            .map(|m| self.frame * m.at(at.frames).inverse())
    }

    /// `ray` at time `at` in the frame's pose (the same `t` along it).
    #[inline]
    pub fn frame_ray(&self, ray: &Ray, at: Instant) -> Ray {
        match self.to_frame(at) {
            Some(d) => ray.transformed(&d),
            None => *ray,
        }
    }

    /// Whether lookups are advected per point (a velocity field).
    #[inline]
    pub fn advects(&self) -> bool {
        self.velocity.is_some()
    }

    /// Where the flow came from: the frame-pose point `p` looked up
    /// `at.seconds` after the frame, p − v(p)·Δt.
    #[inline]
    pub fn advect(&self, p: Vec3A, at: Instant) -> Vec3A {
        match &self.velocity {
            None => p,
            Some(f) => {
                let v = f.grid.sample_index(f.to_index.transform_point3a(p));
                p - f.to_world * v * at.seconds
            }
        }
    }

    /// How fast the world point `p` moves at `at`, world units per frame
    /// (`fps` frames a second): the keys' motion of the object point it is,
    /// differenced over `AnimatedTransform::rate_window`, plus the velocity
    /// field's vector there, carried from the frame's pose into `at`'s.
    pub fn velocity(&self, p: Vec3A, at: Instant, fps: f32) -> Vec3A {
        let d = self.to_frame(at);
        let q = d.map_or(p, |d| d.transform_point3a(p));
        let mut v = Vec3A::ZERO;
        if let Some(m) = &self.transform {
            let (a, b) = m.rate_window(at.frames);
            if b > a {
                let o = self.frame.inverse().transform_point3a(q);
                v = (m.at(b).transform_point3a(o) - m.at(a).transform_point3a(o)) / (b - a);
            }
        }
        if let Some(f) = &self.velocity {
            let flow = f.to_world * f.grid.sample_index(f.to_index.transform_point3a(q)) / fps;
            v += match d {
                Some(d) => d.inverse().transform_vector3a(flow),
                None => flow,
            };
        }
        v
    }

    /// The world point `p` at `at` as the frame's pose looks it up.
    #[inline]
    pub fn seen(&self, p: Vec3A, at: Instant) -> Vec3A {
        let q = match self.to_frame(at) {
            Some(d) => d.transform_point3a(p),
            None => p,
        };
        self.advect(q, at)
    }

    /// The world box the region's `extent` may cover over `shutter`: its
    /// box at the keys and at 64 times across the shutter, grown by the
    /// velocity's reach.
    pub fn world_bounds(&self, extent: &Bounds3, shutter: Shutter) -> Bounds3 {
        let mut b = extent.transformed(&self.frame);
        if let Some(m) = &self.transform {
            let n = 64;
            for i in 0..=n {
                let t = shutter.open + (shutter.close - shutter.open) * i as f32 / n as f32;
                b = b.union(&extent.transformed(&m.at(t)));
            }
        }
        let mut r = self.reach_in(&glam::Mat3A::IDENTITY);
        if self.transform.is_some() {
            // The keys may turn the frame's axes: a bound on the length.
            r = Vec3A::splat(r.length());
        }
        Bounds3::new(b.min - r, b.max + r)
    }
}

/// The largest |component| per axis of a vec3 grid's stored values over
/// blocks of index space (8³ voxels, coarser for a huge span), a leaf's
/// inactive values too (lookups blend them): built at prepare time for
/// per-cell majorant dilation, then dropped.
struct SpeedBounds {
    /// Index of block 0's first voxel, voxels per block edge (a power of
    /// two ≥ 8), blocks per axis (x fastest).
    origin: [i32; 3],
    log2: u32,
    dims: [i32; 3],
    max: Vec<Vec3A>,
}

/// The voxel box (inclusive) of the blocks (first voxel, log2 of the
/// side) a grid stores: its leaves whole (inactive values included) and
/// its tiles; None for none.
fn stored_span(parts: impl Iterator<Item = ([i32; 3], u32)>) -> Option<([i32; 3], [i32; 3])> {
    let (mut lo, mut hi) = ([i32::MAX; 3], [i32::MIN; 3]);
    for (o, l) in parts {
        for a in 0..3 {
            lo[a] = lo[a].min(o[a]);
            hi[a] = hi[a].max(o[a].saturating_add((1 << l) - 1));
        }
    }
    (lo[0] <= hi[0]).then_some((lo, hi))
}

/// The index box (inclusive) of `grid`'s non-zero stored values, a leaf's
/// inactive ones too (lookups blend them); None when every value is 0.
fn nonzero_span(grid: &SparseVec3Grid) -> Option<([i32; 3], [i32; 3])> {
    let leaves = grid.leaves().iter().flat_map(|l| {
        // Most leaves hold no 0 at all: the whole leaf, one pass.
        let full = l
            .values
            .iter()
            .all(|v| v[0] != 0.0 || v[1] != 0.0 || v[2] != 0.0);
        let nz = l
            .values
            .iter()
            .enumerate()
            .filter(move |(_, v)| !full && **v != [0.0; 3]);
        let whole = full.then_some((l.origin, 3));
        whole.into_iter().chain(nz.map(|(o, _)| (l.coord(o), 0)))
    });
    let tiles = grid.tiles().into_iter().filter(|t| t.value != [0.0; 3]);
    stored_span(leaves.chain(tiles.map(|t| (t.origin, t.log2))))
}

/// The volume-space box outside which `grid`'s lookups read 0: its stored
/// blocks grown by the voxel a trilinear lookup blends.
fn support(grid: &SparseVec3Grid) -> Bounds3 {
    let leaves = grid.leaves().iter().map(|l| (l.origin, 3));
    let tiles = grid.tiles().into_iter().map(|t| (t.origin, t.log2));
    match stored_span(leaves.chain(tiles)) {
        None => Bounds3::EMPTY,
        Some((lo, hi)) => {
            let f = |a: [i32; 3], d: f32| Vec3A::from(a.map(|c| c as f32 + d));
            Bounds3::new(f(lo, -1.0), f(hi, 1.0)).transformed(&grid.index_to_world)
        }
    }
}

/// Blocks a `SpeedBounds` holds at most (16 bytes each).
const MAX_SPEED_BLOCKS: i64 = 1 << 20;

impl SpeedBounds {
    fn of(grid: &SparseVec3Grid) -> SpeedBounds {
        // (first voxel, log2 of the side, the largest |component|).
        let leaves = grid.leaves().iter().map(|l| {
            let m = l
                .values
                .iter()
                .fold(Vec3A::ZERO, |m, v| m.max(Vec3A::from(*v).abs()));
            (l.origin, 3, m)
        });
        let tiles = grid.tiles().into_iter();
        let parts: Vec<([i32; 3], u32, Vec3A)> = leaves
            .chain(tiles.map(|t| (t.origin, t.log2, Vec3A::from(t.value).abs())))
            .collect();
        let Some((lo, hi)) = stored_span(parts.iter().map(|p| (p.0, p.1))) else {
            return SpeedBounds {
                origin: [0; 3],
                log2: 3,
                dims: [0; 3],
                max: Vec::new(),
            };
        };
        let mut log2 = 3;
        let count = |log2: u32| {
            [0, 1, 2].map(|a| ((hi[a] as i64 >> log2) - (lo[a] as i64 >> log2) + 1) as i32)
        };
        while count(log2).iter().map(|&d| d as i64).product::<i64>() > MAX_SPEED_BLOCKS {
            log2 += 1;
        }
        let dims = count(log2);
        let origin = lo.map(|v| (v >> log2) << log2);
        let mut b = SpeedBounds {
            origin,
            log2,
            dims,
            max: vec![Vec3A::ZERO; dims.iter().map(|&d| d as usize).product()],
        };
        for (o, l, m) in parts {
            let top = o.map(|v| v.saturating_add((1 << l) - 1));
            b.each_in(o, top, |v| *v = v.max(m));
        }
        b
    }

    /// The indices of the blocks overlapping the voxels `lo..=hi`.
    fn blocks(&self, lo: [i32; 3], hi: [i32; 3]) -> impl Iterator<Item = usize> + '_ {
        let r = [0, 1, 2].map(|a| {
            let c = |v: i32| ((v as i64 - self.origin[a] as i64) >> self.log2) as i32;
            (c(lo[a]).max(0), c(hi[a]).min(self.dims[a] - 1))
        });
        let d = self.dims;
        (r[2].0..=r[2].1).flat_map(move |z| {
            (r[1].0..=r[1].1).flat_map(move |y| {
                (r[0].0..=r[0].1).map(move |x| ((z * d[1] + y) * d[0] + x) as usize)
            })
        })
    }

    /// `f` on every block overlapping the voxels `lo..=hi`.
    fn each_in(&mut self, lo: [i32; 3], hi: [i32; 3], mut f: impl FnMut(&mut Vec3A)) {
        let idx: Vec<usize> = self.blocks(lo, hi).collect();
        for i in idx {
            f(&mut self.max[i]);
        }
    }

    /// The largest |component| per axis of the values of voxels
    /// `lo..=hi` (0 where the grid stores none: lookups there read 0).
    fn max_in(&self, lo: [i32; 3], hi: [i32; 3]) -> Vec3A {
        self.blocks(lo, hi)
            .fold(Vec3A::ZERO, |m, i| m.max(self.max[i]))
    }
}

/// Per axis of a space, how far vectors `m`·v move over `seconds` when
/// |vⱼ| ≤ `axes`ⱼ (the absolute matrix times the bounds).
fn reach_along(m: &glam::Mat3A, axes: Vec3A, seconds: f32) -> Vec3A {
    let a = glam::Mat3A::from_cols(m.x_axis.abs(), m.y_axis.abs(), m.z_axis.abs());
    a * axes * seconds
}

#[cfg(test)]
#[path = "motion_tests.rs"]
mod tests;

#[path = "motion_fit.rs"]
pub mod fit;
