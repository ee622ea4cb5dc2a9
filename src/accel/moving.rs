//! Moving meshes (pbrt's TransformedPrimitive over an AnimatedTransform,
//! Embree's motion-blurred instances): each moving mesh keeps its
//! triangles in its pose at the frame, in a BVH of its own, and a ray at
//! time t is carried into that pose by the world → world map
//! D(t) = M(0)·M(t)⁻¹ (M the keys' object → world map), as a moving
//! volume's is (`volume::motion`); a hit comes back by D(t)⁻¹, normals by
//! its inverse transpose D(t)ᵀ. The ray keeps its parametrisation, so `t`
//! and the epsilon window are the world ray's (PBR 3rd ed. §2.8.4,
//! docs/references.md).

use glam::{Affine3A, Vec3A};

use super::region_bvh::RegionBvh;
use super::{bvh_ray, Hit, TriangleSet};
use crate::animated_transform::AnimatedTransform;
use crate::math::{Bounds3, Ray};
use crate::scene::{MeshMotion, TriangleMesh};
use crate::volume::motion::Shutter;

/// Moving meshes past which rays find theirs through a BVH over the swept
/// boxes rather than a loop.
const BVH_MIN_MESHES: usize = 4;

/// Samples across the shutter a swept box is taken at (the keys besides).
const SWEEP_SAMPLES: usize = 64;

const STILL: u32 = u32::MAX;

/// One moving mesh.
struct MovingMesh {
    set: TriangleSet,
    motion: AnimatedTransform,
    /// M(0): object → world at the frame, the pose `set` is in.
    frame: Affine3A,
    /// The world box the mesh covers over the shutter.
    bounds: Bounds3,
}

impl MovingMesh {
    /// D(t): world at `time` → the frame's pose.
    #[inline]
    fn to_frame(&self, time: f32) -> Affine3A {
        self.frame * self.motion.at(time).inverse()
    }
}

/// The scene's moving meshes.
#[derive(Default)]
pub(super) struct MovingMeshes {
    meshes: Vec<MovingMesh>,
    /// Per mesh of the scene, its index in `meshes` (`STILL`: none);
    /// empty when nothing moves.
    slot: Vec<u32>,
    /// Over the swept boxes, when there are many meshes.
    bvh: Option<RegionBvh>,
}

impl MovingMeshes {
    /// The meshes of `motion` whose keys move, over the open `shutter`.
    pub(super) fn new(meshes: &[TriangleMesh], motion: &[MeshMotion], shutter: Shutter) -> Self {
        let mut out = MovingMeshes::default();
        for m in motion {
            let Some(at) = AnimatedTransform::new(&m.keys) else {
                continue;
            };
            let Some(mesh) = meshes.get(m.mesh) else {
                continue;
            };
            let one = std::slice::from_ref(mesh);
            let Some(set) = TriangleSet::build(one, m.mesh as u32, |_| true) else {
                continue;
            };
            let frame = at.at(0.0);
            let bounds = swept(&set.bounds(), &at, &frame, shutter);
            if out.slot.is_empty() {
                out.slot = vec![STILL; meshes.len()];
            }
            out.slot[m.mesh] = out.meshes.len() as u32;
            out.meshes.push(MovingMesh {
                set,
                motion: at,
                frame,
                bounds,
            });
        }
        if out.meshes.len() > BVH_MIN_MESHES {
            let boxes: Vec<Bounds3> = out.meshes.iter().map(|m| m.bounds).collect();
            out.bvh = RegionBvh::new(&boxes);
        }
        out
    }

    pub(super) fn is_empty(&self) -> bool {
        self.meshes.is_empty()
    }

    /// Whether scene mesh `mesh` is one of these.
    pub(super) fn has(&self, mesh: usize) -> bool {
        self.slot.get(mesh).is_some_and(|s| *s != STILL)
    }

    pub(super) fn num_triangles(&self) -> usize {
        self.meshes.iter().map(|m| m.set.tris.len()).sum()
    }

    /// The swept world boxes.
    pub(super) fn bounds(&self) -> impl Iterator<Item = Bounds3> + '_ {
        self.meshes.iter().map(|m| m.bounds)
    }

    /// The meshes whose swept boxes `ray` may meet within `[tmin, tmax]`,
    /// each given to `f` until it answers false.
    #[inline]
    fn each_along(&self, ray: &Ray, tmin: f32, tmax: f32, mut f: impl FnMut(&MovingMesh) -> bool) {
        let near = self.bvh.as_ref().and_then(|b| b.along(ray, tmin, tmax));
        let mut visit = |m: &MovingMesh| m.bounds.intersect(ray, tmin, tmax).is_none() || f(m);
        match near {
            Some(n) => {
                for &i in n.as_slice() {
                    if !visit(&self.meshes[i as usize]) {
                        return;
                    }
                }
            }
            None => {
                for m in &self.meshes {
                    if !visit(m) {
                        return;
                    }
                }
            }
        }
    }

    /// The closest hit within `[tmin, tmax)` at `time`, in world space.
    #[inline]
    pub(super) fn closest(&self, ray: &Ray, (tmin, tmax): (f32, f32), time: f32) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        self.each_along(ray, tmin, tmax, |m| {
            let t_best = best.as_ref().map_or(tmax, |h| h.t);
            let d = m.to_frame(time);
            let fr = ray.transformed(&d);
            if let Some(mut h) = m.set.closest(bvh_ray(&fr, tmin, t_best)) {
                // Back into the world at `time`: points by D⁻¹, normals by
                // (D⁻¹)⁻ᵀ = Dᵀ.
                let n = d.matrix3.transpose();
                h.p = d.inverse().transform_point3a(h.p);
                h.ns = (n * h.ns).try_normalize().unwrap_or(h.ns);
                h.ng = (n * h.ng).try_normalize().unwrap_or(h.ng);
                if h.ng.dot(h.ns) < 0.0 {
                    h.ng = -h.ng;
                }
                best = Some(h);
            }
            true
        });
        best
    }

    /// Whether any moving mesh lies within `[tmin, tmax]` at `time`.
    #[inline]
    pub(super) fn any(&self, ray: &Ray, (tmin, tmax): (f32, f32), time: f32) -> bool {
        let mut hit = false;
        self.each_along(ray, tmin, tmax, |m| {
            let fr = ray.transformed(&m.to_frame(time));
            hit = m.set.any(bvh_ray(&fr, tmin, tmax));
            !hit
        });
        hit
    }

    /// How fast the world point of `hit` moves at `time`, world units per
    /// frame: its object point's motion through the keys, differenced over
    /// `AnimatedTransform::rate_window` (0 on a still surface).
    pub(super) fn velocity(&self, hit: &Hit, time: f32) -> Vec3A {
        let Some(&i) = self.slot.get(hit.mesh as usize).filter(|s| **s != STILL) else {
            return Vec3A::ZERO;
        };
        let m = &self.meshes[i as usize];
        let (a, b) = m.motion.rate_window(time);
        if !(b > a) {
            return Vec3A::ZERO;
        }
        let o = m.motion.at(time).inverse().transform_point3a(hit.p);
        (m.motion.at(b).transform_point3a(o) - m.motion.at(a).transform_point3a(o)) / (b - a)
    }
}

/// The world box the frame-pose box `b` covers over `shutter` as the keys
/// carry it (M(t)·M(0)⁻¹): its box at `SWEEP_SAMPLES` times and at the keys
/// inside, each widened by the farthest a corner moves to the next time, so
/// the arc a turning corner draws between samples stays inside.
fn swept(b: &Bounds3, m: &AnimatedTransform, frame: &Affine3A, shutter: Shutter) -> Bounds3 {
    let times = m.sweep_times(shutter.open, shutter.close, SWEEP_SAMPLES);
    let back = frame.inverse();
    let corners = b.corners();
    let at = |t: f32| m.at(t) * back;
    let mut out = *b;
    let mut prev: Option<Affine3A> = None;
    let mut pad = 0.0f32;
    for &t in &times {
        let w = at(t);
        out = out.union(&b.transformed(&w));
        if let Some(p) = prev {
            for c in &corners {
                let step = (w.transform_point3a(*c) - p.transform_point3a(*c)).length();
                pad = pad.max(step);
            }
        }
        prev = Some(w);
    }
    let r = Vec3A::splat(pad);
    Bounds3::new(out.min - r, out.max + r)
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    fn triangle() -> TriangleMesh {
        let p = [[1.0, 0.0, 0.0], [3.0, 0.0, 0.0], [1.0, 2.0, 0.0]];
        crate::accel::tests::tri_mesh(p, [[0.0, 0.0, 1.0]; 3])
    }

    /// Half a turn about z over the shutter, from a pose shifted along z.
    fn turning() -> (MovingMeshes, AnimatedTransform) {
        let keys = vec![
            (0.0, Affine3A::from_translation(Vec3::Z)),
            (
                1.0,
                Affine3A::from_rotation_translation(
                    glam::Quat::from_rotation_z(std::f32::consts::PI * 0.999),
                    Vec3::Z,
                ),
            ),
        ];
        let mut mesh = triangle();
        // The mesh is stored in its pose at the frame, M(0)·object.
        for p in &mut mesh.positions {
            p[2] += 1.0;
        }
        let shutter = Shutter {
            open: 0.0,
            close: 1.0,
            fps: 24.0,
        };
        let motion = [MeshMotion {
            mesh: 0,
            keys: keys.clone(),
        }];
        let m = MovingMeshes::new(std::slice::from_ref(&mesh), &motion, shutter);
        (m, AnimatedTransform::new(&keys).unwrap())
    }

    #[test]
    fn the_swept_box_holds_every_pose_and_rays_meet_the_pose_at_their_time() {
        let (m, anim) = turning();
        let b = m.meshes[0].bounds;
        for i in 0..=1000 {
            let t = i as f32 / 1000.0;
            for p in triangle().positions {
                let q = anim.at(t).transform_point3a(Vec3A::from(p));
                assert!(b.inside(q), "t = {t}: {q} outside {b:?}");
            }
        }
        // The triangle's centroid at time t, hit straight down the z axis.
        for t in [0.0f32, 0.3, 0.5, 0.9] {
            let c = Vec3A::new(5.0 / 3.0, 2.0 / 3.0, 0.0);
            let at = anim.at(t).transform_point3a(c);
            let ray = Ray::new(at + Vec3A::Z * 4.0, -Vec3A::Z);
            let h = m.closest(&ray, (1e-4, f32::INFINITY), t).expect("hit");
            assert!((h.p - at).length() < 1e-4, "t = {t}: {:?} vs {at}", h.p);
            assert!((h.t - 4.0).abs() < 1e-4);
            assert!((h.ns - Vec3A::Z).length() < 1e-4);
            assert!(m.any(&ray, (1e-4, 10.0), t));
            // A quarter turn away the triangle is elsewhere.
            let other = if t < 0.5 { t + 0.5 } else { t - 0.5 };
            assert!(m.closest(&ray, (1e-4, f32::INFINITY), other).is_none());
            // A point turning at π rad a frame at radius |c| moves π·|c|.
            let v = m.velocity(&h, t).length();
            let want = std::f32::consts::PI * 0.999 * c.length();
            assert!((v - want).abs() < 1e-2 * want, "{v} vs {want}");
        }
    }
}
