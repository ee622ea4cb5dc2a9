//! Ray–surface acceleration: one obvhs CWBVH (compressed 8-wide BVH,
//! Ylitie et al. 2017) over every triangle of the scene's still meshes,
//! built once in parallel by obvhs's PLOC builder (Meister & Bittner 2018)
//! and shared read-only, beside the meshes moving over an open shutter
//! (`moving`: one BVH each in its pose at the frame, met at the ray's time)
//! and the scene's level sets (`levelset`: a few large primitives, each
//! with its own sparse structure, tested after the BVHs within their hit
//! distance). Surface ids (`Hit::mesh`) number the meshes first, then the
//! level sets.
//!
//! Ray epsilon. Hits closer than `epsilon()` world units to the ray origin are
//! ignored, so a ray spawned on a surface does not hit that surface again.
//! `epsilon()` = 1e-5 · max(largest |coordinate| of the scene, 1): float
//! rounding of a hit point grows with the coordinates' magnitude (an f32 ulp is
//! 6e-8 relative), so 1e-5 leaves ~170 ulps of margin yet stays far below any
//! feature size that matters to a render; a moving mesh counts by the box it
//! sweeps over the shutter. Shadow rays also stop `epsilon()`
//! short of `tmax`, so a ray aimed at a surface point is not blocked by it.

pub mod levelset;
mod moving;
pub mod region_bvh;

use std::time::{Duration, Instant};

use glam::Vec3A;
use obvhs::cwbvh::{builder::build_cwbvh_from_tris, CwBvh};
use obvhs::ray::RayHit;
use obvhs::rt_triangle::RtTriangle;
use obvhs::triangle::Triangle;
use obvhs::BvhBuildParams;
use rayon::prelude::*;

use crate::math::{Bounds3, Ray};
use crate::scene::{LevelSetSurface, MeshMotion, TriangleMesh};
use crate::volume::motion::Shutter;
pub use levelset::LevelSetPrim;
use moving::MovingMeshes;

/// Relative ray epsilon (see the module comment).
pub const RAY_EPSILON_REL: f32 = 1e-5;

/// Closest intersection of a ray with the scene's surfaces.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Ray parameter of the hit: `p = ray.o + t·ray.d`.
    pub t: f32,
    /// Surface id: the mesh's index in the slice given to `Accel::new`,
    /// or the mesh count plus the level set's index.
    pub mesh: u32,
    /// Index of the triangle in that mesh's `indices` (0 for a level set).
    pub prim: u32,
    /// Hit point, interpolated from the triangle's vertices (more precise
    /// than `o + t·d` far from the origin); a level set's is lifted off
    /// its crossing (`levelset::LIFT_VOXELS`), which `t` gives exactly.
    pub p: Vec3A,
    /// Unit geometric normal, turned to the side of the shading normal (pbrt-v3's
    /// rule), i.e. the winding's normal for meshes with computed normals.
    pub ng: Vec3A,
    /// Unit interpolated vertex normal (not flipped towards the ray).
    pub ns: Vec3A,
    /// Barycentric weights of vertices 1 and 2 (vertex 0 has 1 − u − v;
    /// 0 for a level set).
    pub u: f32,
    pub v: f32,
}

/// Vertex normals of one triangle, kept apart from the hot intersection data.
#[derive(Clone, Copy)]
struct Shading {
    n: [Vec3A; 3],
    mesh: u32,
    prim: u32,
}

/// Triangles in BVH leaf order plus their BVH: the still meshes' (in
/// world space), or one moving mesh's (in its pose at the frame).
pub(crate) struct TriangleSet {
    bvh: CwBvh,
    /// Triangles laid out in the BVH's `primitive_indices` order, so a leaf
    /// slot indexes them directly (no indirection per test).
    tris: Vec<RtTriangle>,
    shading: Vec<Shading>,
}

impl TriangleSet {
    /// The BVH over the non-degenerate triangles of the meshes `keep`
    /// accepts (zero-area triangles cannot be hit and are left out), mesh
    /// `i` of the slice being surface `base + i`; None when there are none.
    fn build(
        meshes: &[TriangleMesh],
        base: u32,
        keep: impl Fn(usize) -> bool + Sync,
    ) -> Option<TriangleSet> {
        let (tris, shading): (Vec<RtTriangle>, Vec<Shading>) = meshes
            .par_iter()
            .enumerate()
            .filter(|(mi, _)| keep(*mi))
            .flat_map_iter(|(mi, m)| {
                m.indices.iter().enumerate().filter_map(move |(ti, t)| {
                    let p = t.map(|k| Vec3A::from(m.positions[k as usize]));
                    let n = t.map(|k| Vec3A::from(m.normals[k as usize]));
                    let rt = RtTriangle::new(p[0], p[1], p[2]);
                    let ok = rt.ng.length_squared() > 0.0 && rt.ng.is_finite();
                    ok.then_some((
                        rt,
                        Shading {
                            n,
                            mesh: base + mi as u32,
                            prim: ti as u32,
                        },
                    ))
                })
            })
            .unzip();
        if tris.is_empty() {
            return None;
        }
        let plain: Vec<Triangle> = tris
            .iter()
            .map(|t| Triangle {
                v0: t.v0,
                v1: t.v0 - t.e1,
                v2: t.v0 + t.e2,
            })
            .collect();
        let bvh = build_cwbvh_from_tris(
            &plain,
            BvhBuildParams::medium_build(),
            &mut Duration::default(),
        );
        // medium_build does no spatial splits, so primitive_indices is a permutation.
        let tris = bvh
            .primitive_indices
            .iter()
            .map(|&i| tris[i as usize])
            .collect();
        let shading = bvh
            .primitive_indices
            .iter()
            .map(|&i| shading[i as usize])
            .collect();
        Some(TriangleSet { bvh, tris, shading })
    }

    /// The largest |coordinate| of any vertex.
    fn max_abs(&self) -> f32 {
        self.tris
            .par_iter()
            .map(|t| {
                t.v0.abs()
                    .max((t.v0 - t.e1).abs())
                    .max((t.v0 + t.e2).abs())
                    .max_element()
            })
            .reduce(|| 0.0, f32::max)
    }

    /// The vertices' box.
    fn bounds(&self) -> Bounds3 {
        self.tris.iter().fold(Bounds3::EMPTY, |b, t| {
            b.union_point(t.v0)
                .union_point(t.v0 - t.e1)
                .union_point(t.v0 + t.e2)
        })
    }

    /// Closest hit of `r` (in this set's space), its point and normals
    /// in that space.
    #[inline]
    fn closest(&self, r: obvhs::ray::Ray) -> Option<Hit> {
        let mut rh = RayHit::none();
        if !self
            .bvh
            .ray_traverse(r, &mut rh, |r, slot| hit_t(&self.tris[slot], r))
        {
            return None;
        }
        let slot = rh.primitive_id as usize;
        let tri = &self.tris[slot];
        let s = &self.shading[slot];
        // RtTriangle's layout (madmann91/bvh): p = (1−u−v)·v0 + u·v1 + v·v2.
        let uv = tri.compute_barycentric(&r);
        let (u, v) = (uv.x, uv.y);
        let w = 1.0 - u - v;
        let (v1, v2) = (tri.v0 - tri.e1, tri.v0 + tri.e2);
        let p = tri.v0 * w + v1 * u + v2 * v;
        let ns_raw = s.n[0] * w + s.n[1] * u + s.n[2] * v;
        let ns = ns_raw.try_normalize().unwrap_or(s.n[0]);
        let mut ng = tri.compute_normal();
        if ng.dot(ns) < 0.0 {
            ng = -ng;
        }
        Some(Hit {
            t: rh.t,
            mesh: s.mesh,
            prim: s.prim,
            p,
            ng,
            ns,
            u,
            v,
        })
    }

    /// Whether `r` meets any triangle.
    #[inline]
    fn any(&self, r: obvhs::ray::Ray) -> bool {
        !self
            .bvh
            .ray_traverse_miss(r, |r, slot| hit_t(&self.tris[slot], r))
    }
}

/// The scene's still triangles and their BVH, its moving meshes (each with
/// its own BVH), and its level sets.
pub struct Accel {
    still: Option<TriangleSet>,
    moving: MovingMeshes,
    levelsets: Vec<LevelSetPrim>,
    epsilon: f32,
    build: Duration,
}

impl Accel {
    /// Builds the BVH over all non-degenerate triangles of `meshes`
    /// (zero-area triangles cannot be hit and are left out).
    pub fn new(meshes: &[TriangleMesh]) -> Accel {
        Accel::with_levelsets(meshes, &[])
    }

    /// `new`, plus `levelsets` as surfaces `meshes.len()..`.
    pub fn with_levelsets(meshes: &[TriangleMesh], levelsets: &[LevelSetSurface]) -> Accel {
        Accel::moving(meshes, levelsets, &[], None)
    }

    /// `with_levelsets`, the meshes of `motion` moving over `shutter`
    /// (None or closed: every mesh still, in one BVH). A moving mesh gets
    /// a BVH of its own over its pose at the frame, as pbrt and Embree
    /// instance moving geometry (`moving`).
    pub fn moving(
        meshes: &[TriangleMesh],
        levelsets: &[LevelSetSurface],
        motion: &[MeshMotion],
        shutter: Option<Shutter>,
    ) -> Accel {
        let start = Instant::now();
        let first = meshes.len() as u32;
        let levelsets: Vec<LevelSetPrim> = levelsets
            .iter()
            .enumerate()
            .map(|(i, l)| LevelSetPrim::new(l.grid.clone(), first + i as u32))
            .collect();
        let moving = match shutter.filter(|s| s.is_open()) {
            Some(s) => MovingMeshes::new(meshes, motion, s),
            None => MovingMeshes::default(),
        };
        let still = TriangleSet::build(meshes, 0, |mi| !moving.has(mi));
        let max_abs = still.as_ref().map_or(0.0, TriangleSet::max_abs);
        let max_abs = levelsets
            .iter()
            .map(|l| l.world_bounds())
            .chain(moving.bounds())
            .filter(|b| !b.is_empty())
            .map(|b| b.min.abs().max(b.max.abs()).max_element())
            .fold(max_abs, f32::max);
        let epsilon = RAY_EPSILON_REL * max_abs.max(1.0);
        Accel {
            still,
            moving,
            levelsets,
            epsilon,
            build: start.elapsed(),
        }
    }

    /// No triangle and no level set (a level set without a zero crossing
    /// still counts: the scene's surface layers do not depend on a frame's
    /// contents).
    pub fn is_empty(&self) -> bool {
        self.num_triangles() == 0 && self.levelsets.is_empty()
    }

    /// Level sets in the accel.
    pub fn num_levelsets(&self) -> usize {
        self.levelsets.len()
    }

    /// Triangles in the BVHs (degenerate ones excluded).
    pub fn num_triangles(&self) -> usize {
        self.still.as_ref().map_or(0, |s| s.tris.len()) + self.moving.num_triangles()
    }

    /// Whether a mesh moves over the shutter.
    pub fn moves(&self) -> bool {
        !self.moving.is_empty()
    }

    /// Wall-clock time `new` took, triangle gathering included.
    pub fn build_seconds(&self) -> f64 {
        self.build.as_secs_f64()
    }

    /// World-space distance below which hits are ignored (module comment).
    pub fn epsilon(&self) -> f32 {
        self.epsilon
    }

    /// The ray parameters `[epsilon, tmax − shrink·epsilon]` in units of
    /// `ray.d` (None: degenerate or empty).
    #[inline]
    fn span(&self, ray: &Ray, tmax: f32, shrink: f32) -> Option<(f32, f32)> {
        let tmin = self.tmin(ray)?;
        let tmax = tmax - shrink * tmin;
        (tmax > tmin).then_some((tmin, tmax))
    }

    /// Closest hit with `t` in `[epsilon/|d|, tmax)` at the frame (the
    /// scene as a closed shutter sees it): `intersect_at` time 0.
    #[inline]
    pub fn intersect(&self, ray: &Ray, tmax: f32) -> Option<Hit> {
        self.intersect_at(ray, tmax, 0.0)
    }

    /// Closest hit with `t` in `[epsilon/|d|, tmax)`, triangles and level
    /// sets alike (nearest wins), moving meshes in their pose at `time`
    /// frames from the frame. Allocation-free: obvhs traverses with a
    /// fixed-size stack on the call stack.
    #[inline]
    pub fn intersect_at(&self, ray: &Ray, tmax: f32, time: f32) -> Option<Hit> {
        let mut best = self.intersect_triangles(ray, tmax);
        if !self.moving.is_empty() {
            if let Some((tmin, _)) = self.span(ray, tmax, 0.0) {
                let t_best = best.as_ref().map_or(tmax, |h| h.t);
                if let Some(h) = self.moving.closest(ray, (tmin, t_best), time) {
                    best = Some(h);
                }
            }
        }
        if !self.levelsets.is_empty() {
            let Some(tmin) = self.tmin(ray) else {
                return best;
            };
            for l in &self.levelsets {
                let t_best = best.as_ref().map_or(tmax, |h| h.t);
                if let Some(h) = l.intersect(ray, tmin, t_best) {
                    best = Some(h);
                }
            }
        }
        best
    }

    /// `epsilon` in units of `ray.d` (None for a degenerate ray).
    #[inline]
    fn tmin(&self, ray: &Ray) -> Option<f32> {
        let dl = ray.d.length();
        (ray.o.is_finite() && ray.d.is_finite() && dl > 0.0).then(|| self.epsilon / dl)
    }

    #[inline]
    fn intersect_triangles(&self, ray: &Ray, tmax: f32) -> Option<Hit> {
        let still = self.still.as_ref()?;
        let (tmin, tmax) = self.span(ray, tmax, 0.0)?;
        still.closest(bvh_ray(ray, tmin, tmax))
    }

    /// Whether anything lies in `[epsilon, tmax − epsilon]` (in world
    /// distance along `ray.d`) at the frame: `occluded_at` time 0.
    #[inline]
    pub fn occluded(&self, ray: &Ray, tmax: f32) -> bool {
        self.occluded_at(ray, tmax, 0.0)
    }

    /// Whether anything lies in `[epsilon, tmax − epsilon]` (in world
    /// distance along `ray.d`), moving meshes in their pose at `time`:
    /// the visibility test of shadow rays.
    #[inline]
    pub fn occluded_at(&self, ray: &Ray, tmax: f32, time: f32) -> bool {
        let span = self.span(ray, tmax, 1.0);
        if let Some((still, &(tmin, t1))) = self.still.as_ref().zip(span.as_ref()) {
            if still.any(bvh_ray(ray, tmin, t1)) {
                return true;
            }
        }
        if let Some(span) = span.filter(|_| !self.moving.is_empty()) {
            if self.moving.any(ray, span, time) {
                return true;
            }
        }
        if self.levelsets.is_empty() {
            return false;
        }
        let Some(tmin) = self.tmin(ray) else {
            return false;
        };
        self.levelsets
            .iter()
            .any(|l| l.occludes(ray, tmin, tmax - tmin))
    }

    /// How fast the point of `hit` moves at `time` (world units per
    /// frame): 0 on a still surface.
    pub fn velocity(&self, hit: &Hit, time: f32) -> Vec3A {
        self.moving.velocity(hit, time)
    }
}

/// obvhs ray over `[tmin, tmax]` in units of `ray.d`.
#[inline]
fn bvh_ray(ray: &Ray, tmin: f32, tmax: f32) -> obvhs::ray::Ray {
    // obvhs's CWBVH misses rays with a −0.0 direction component (it takes
    // the octant from the sign bit); adding +0.0 turns −0.0 into +0.0.
    let d = ray.d + Vec3A::ZERO;
    obvhs::ray::Ray::new(ray.o, d, tmin, tmax)
}

/// Möller–Trumbore (1997) on obvhs's RtTriangle layout (e1 = v0 − v1,
/// e2 = v2 − v0, ng = e1 × e2), as RtTriangle::intersect but with a closed
/// edge test: obvhs rejects barycentrics of −0.0 by their sign bit, which
/// lets a ray through the shared diagonal of a quad miss both triangles.
#[inline(always)]
fn hit_t(tri: &RtTriangle, r: &obvhs::ray::Ray) -> f32 {
    let c = tri.v0 - r.origin;
    let rc = r.direction.cross(c);
    let det = tri.ng.dot(r.direction);
    let inv = 1.0 / det;
    let u = rc.dot(tri.e2) * inv;
    let v = rc.dot(tri.e1) * inv;
    let t = tri.ng.dot(c) * inv;
    // Written so NaN (det = 0) fails every comparison.
    if u >= 0.0 && v >= 0.0 && u + v <= 1.0 && t >= r.tmin && t <= r.tmax {
        t
    } else {
        f32::INFINITY
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Material;

    pub(super) fn tri_mesh(p: [[f32; 3]; 3], n: [[f32; 3]; 3]) -> TriangleMesh {
        TriangleMesh {
            name: "t".into(),
            positions: p.to_vec(),
            normals: n.to_vec(),
            indices: vec![[0, 1, 2]],
            material: Material::Diffuse { color: [0.5; 3] },
            material_name: String::new(),
            material_extras: None,
            node_extras: None,
            emission: [0.0; 3],
        }
    }

    #[test]
    fn barycentrics_weight_vertices_1_and_2() {
        let m = tri_mesh(
            [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        );
        let a = Accel::new(std::slice::from_ref(&m));
        let h = a
            .intersect(
                &Ray::new(Vec3A::new(0.2, 0.3, 1.0), Vec3A::new(0.0, 0.0, -2.0)),
                f32::INFINITY,
            )
            .unwrap();
        assert!((h.t - 0.5).abs() < 1e-6);
        assert!(
            (h.u - 0.2).abs() < 1e-6 && (h.v - 0.3).abs() < 1e-6,
            "{h:?}"
        );
        assert!((h.p - Vec3A::new(0.2, 0.3, 0.0)).length() < 1e-6);
        assert!((h.ng - Vec3A::Z).length() < 1e-6);
        let e = Vec3A::new(0.2, 0.3, 0.5).normalize();
        assert!((h.ns - e).length() < 1e-6);
    }

    #[test]
    fn ng_follows_shading_normals_and_degenerates_are_dropped() {
        let flipped = tri_mesh(
            [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            [[0.0, 0.0, -1.0]; 3],
        );
        let flat = tri_mesh(
            [[0.0; 3], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]],
            [[0.0, 0.0, 1.0]; 3],
        );
        let a = Accel::new(&[flat, flipped]);
        assert_eq!(a.num_triangles(), 1);
        // −Z has −0.0 in x and y, which obvhs alone misses.
        let h = a
            .intersect(
                &Ray::new(Vec3A::new(0.1, 0.1, 1.0), -Vec3A::Z),
                f32::INFINITY,
            )
            .unwrap();
        assert_eq!((h.mesh, h.prim), (1, 0));
        assert!((h.ng + Vec3A::Z).length() < 1e-6);
    }
}
