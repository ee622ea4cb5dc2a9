//! Emissive meshes as lights (pbrt-v4 `DiffuseAreaLight` on triangles, one
//! light per mesh): constant radiance leaving the front faces
//! (counter-clockwise winding, as glTF and UsdPreviewSurface emit), sampled
//! by area — a triangle picked in proportion to its area, a uniform point
//! on it (Shirley's square-root map) — and converted to solid angle,
//! pdf = d²/(|cos θx|·A) with A the mesh's whole area
//! (docs/dev/conventions.md#emissive-meshes). The mesh stays geometry: it
//! blocks rays and casts shadows, and paths that meet it see its radiance.

use std::f32::consts::PI;

use glam::Vec3A;

use super::area::area_pdf;
use super::LiSample;
use crate::scene::TriangleMesh;
use crate::Rgb;

/// One triangle: corner, edges to the other corners, unit winding normal
/// (zero for a degenerate triangle, which is never picked).
#[derive(Clone, Copy, Debug)]
struct Tri {
    p0: Vec3A,
    e1: Vec3A,
    e2: Vec3A,
    n: Vec3A,
}

#[derive(Clone, Debug)]
pub struct MeshLight {
    /// In the mesh's `indices` order, so a hit's `prim` indexes them.
    tris: Vec<Tri>,
    /// Cumulative area fractions (the last is 1).
    cdf: Vec<f32>,
    /// World-space area of the mesh.
    pub area: f32,
    /// Radiance of the front faces.
    pub l: Rgb,
}

impl MeshLight {
    /// The light of `mesh` (world space) emitting its `emission`.
    pub fn new(mesh: &TriangleMesh) -> MeshLight {
        let tris: Vec<Tri> = mesh
            .indices
            .iter()
            .map(|t| {
                let p = t.map(|k| Vec3A::from(mesh.positions[k as usize]));
                let (e1, e2) = (p[1] - p[0], p[2] - p[0]);
                let c = e1.cross(e2);
                // The BVH's rule for degenerates (`Accel::with_levelsets`).
                let n = if c.length_squared() > 0.0 && c.is_finite() {
                    c.normalize()
                } else {
                    Vec3A::ZERO
                };
                Tri {
                    p0: p[0],
                    e1,
                    e2,
                    n,
                }
            })
            .collect();
        let mut acc = 0.0f64;
        let mut cdf: Vec<f32> = tris
            .iter()
            .map(|t| {
                if t.n != Vec3A::ZERO {
                    acc += 0.5 * t.e1.cross(t.e2).length() as f64;
                }
                acc as f32
            })
            .collect();
        let area = acc as f32;
        if area > 0.0 {
            cdf.iter_mut().for_each(|c| *c = (*c as f64 / acc) as f32);
            if let Some(last) = cdf.last_mut() {
                *last = 1.0;
            }
        }
        MeshLight {
            tris,
            cdf,
            area,
            l: Rgb::from(mesh.emission),
        }
    }

    /// Light arriving at `p` from a point of the mesh drawn with `u` (the
    /// first number picks the triangle and is reused within it): pdf per
    /// solid angle; li = 0 when that point's back faces `p`.
    #[inline]
    pub fn sample(&self, p: Vec3A, u: (f32, f32)) -> LiSample {
        let none = LiSample::NONE;
        if !(self.area > 0.0) {
            return none;
        }
        let j = self
            .cdf
            .partition_point(|c| *c <= u.0)
            .min(self.cdf.len() - 1);
        let lo = if j > 0 { self.cdf[j - 1] } else { 0.0 };
        let u0 = ((u.0 - lo) / (self.cdf[j] - lo)).clamp(0.0, 1.0);
        let t = &self.tris[j];
        let su = u0.sqrt();
        let x = t.p0 + t.e1 * (su * (1.0 - u.1)) + t.e2 * (su * u.1);
        let d = x - p;
        let dist = d.length();
        let pdf = area_pdf(p, x, t.n, self.area);
        if !(dist > 0.0 && pdf > 0.0 && pdf.is_finite()) {
            return none;
        }
        let wi = d / dist;
        LiSample {
            wi,
            li: self.emitted(j as u32, -wi),
            dist,
            pdf,
            delta: false,
        }
    }

    /// Radiance leaving triangle `prim` in unit direction `w`: the front
    /// faces only.
    #[inline]
    pub fn emitted(&self, prim: u32, w: Vec3A) -> Rgb {
        match self.tris.get(prim as usize) {
            Some(t) if t.n.dot(w) > 0.0 => self.l,
            _ => Rgb::ZERO,
        }
    }

    /// Solid-angle density with which `sample` at `p` draws point `x` of
    /// triangle `prim`.
    #[inline]
    pub fn pdf(&self, p: Vec3A, x: Vec3A, prim: u32) -> f32 {
        match self.tris.get(prim as usize) {
            Some(t) if self.area > 0.0 => area_pdf(p, x, t.n, self.area),
            _ => 0.0,
        }
    }

    /// The box of its non-degenerate triangles and the cone of their
    /// normals, (axis, cos θo), for the light BVH (`bvh.rs`).
    pub fn bounds(&self) -> (Vec3A, Vec3A, (Vec3A, f32)) {
        let live = || self.tris.iter().filter(|t| t.n != Vec3A::ZERO);
        let (mut lo, mut hi) = (Vec3A::splat(f32::INFINITY), Vec3A::splat(f32::NEG_INFINITY));
        for t in live() {
            for v in [t.p0, t.p0 + t.e1, t.p0 + t.e2] {
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
        if !(lo.x <= hi.x) {
            (lo, hi) = (Vec3A::ZERO, Vec3A::ZERO);
        }
        (lo, hi, super::bvh::normal_cone(live().map(|t| t.n)))
    }

    /// Power (luminance-weighted flux, one side) for choosing lights.
    pub fn power(&self) -> f32 {
        PI * self.area * crate::math::luminance(self.l)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Material;

    fn quad() -> TriangleMesh {
        // A 2 × 1 quad in z = 0 facing +Z, split unevenly into three.
        TriangleMesh {
            name: "q".into(),
            positions: vec![
                [0.0, 0.0, 0.0],
                [2.0, 0.0, 0.0],
                [2.0, 1.0, 0.0],
                [0.0, 1.0, 0.0],
                [0.5, 0.0, 0.0],
            ],
            normals: vec![[0.0, 0.0, 1.0]; 5],
            indices: vec![[0, 4, 3], [4, 1, 2], [4, 2, 3], [0, 0, 1]],
            material: Material::Diffuse { color: [0.0; 3] },
            material_name: String::new(),
            material_extras: None,
            node_extras: None,
            emission: [2.0, 1.0, 0.5],
        }
    }

    #[test]
    fn samples_cover_the_mesh_uniformly_and_face_forward() {
        let m = MeshLight::new(&quad());
        assert!((m.area - 2.0).abs() < 1e-6);
        let p = Vec3A::new(1.0, 0.5, 3.0);
        // E[1/pdf] is the solid angle ∫ cosθx/d² dA: against a fine
        // quadrature of the quad.
        let n = 128;
        let mut est = 0.0f64;
        let mut left = 0;
        for i in 0..n {
            for k in 0..n {
                let u = ((i as f32 + 0.5) / n as f32, (k as f32 + 0.5) / n as f32);
                let s = m.sample(p, u);
                assert_eq!(s.li, m.l, "{u:?}");
                assert!((s.pdf - m.pdf(p, p + s.wi * s.dist, 0)).abs() < 1e-4 * s.pdf);
                est += (1.0 / s.pdf) as f64;
                let x = p + s.wi * s.dist;
                left += (x.x < 0.5) as usize;
            }
        }
        est /= (n * n) as f64;
        let mut want = 0.0f64;
        let q = 400;
        for i in 0..2 * q {
            for k in 0..q {
                let x = Vec3A::new(
                    (i as f32 + 0.5) / q as f32,
                    (k as f32 + 0.5) / q as f32,
                    0.0,
                );
                let d = x - p;
                want += (3.0 / d.length().powi(3)) as f64 / (q * q) as f64;
            }
        }
        assert!((est / want - 1.0).abs() < 1e-3, "{est} vs {want}");
        // The first triangle holds a quarter of the area.
        assert!((left as f64 / (n * n) as f64 - 0.25).abs() < 0.01, "{left}");
        // From behind: nothing.
        let s = m.sample(Vec3A::new(1.0, 0.5, -3.0), (0.3, 0.6));
        assert_eq!(s.li, Rgb::ZERO);
        assert_eq!(m.emitted(1, Vec3A::Z), m.l);
        assert_eq!(m.emitted(1, Vec3A::NEG_Z), Rgb::ZERO);
        assert_eq!(m.emitted(3, Vec3A::Z), Rgb::ZERO, "degenerate");
    }
}
