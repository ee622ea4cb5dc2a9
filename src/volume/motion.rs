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
            axes: v.axes,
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

/// Per axis of a space, how far vectors `m`·v move over `seconds` when
/// |vⱼ| ≤ `axes`ⱼ (the absolute matrix times the bounds).
fn reach_along(m: &glam::Mat3A, axes: Vec3A, seconds: f32) -> Vec3A {
    let a = glam::Mat3A::from_cols(m.x_axis.abs(), m.y_axis.abs(), m.z_axis.abs());
    a * axes * seconds
}
