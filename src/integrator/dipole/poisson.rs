//! Poisson-disk sample points on translucent meshes for the dipole pre-pass
//! (docs/references.md#the-lecture, "Sample points": pbrt-v2's 3D dart throwing with Poisson sphere
//! tests, stopped after a run of rejections).
//!
//! Areas: pbrt-v2 gives each point π(d/2)², the disk that no other point
//! enters, but a dart-thrown set covers only about half of the surface with
//! those disks, so Σ area ≈ ½ mesh area and Mo comes out ~2× too dark. Here
//! every point gets the area of its (3D-distance) Voronoi region, estimated
//! by crediting many uniform area samples to their nearest point, each worth
//! total/M: the areas sum to the mesh area exactly, up to rounding.

use glam::Vec3A;
use rayon::prelude::*;

use super::hash_grid::PointGrid;
use crate::error::{Error, Result};
use crate::sampler::Sampler;
use crate::scene::TriangleMesh;

/// A surface sample of the pre-pass (pbrt-v2's SurfacePoint).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfacePoint {
    pub p: Vec3A,
    /// Unit shading normal (interpolated vertex normal, else face normal).
    pub n: Vec3A,
    /// Surface area this point stands for.
    pub area: f32,
    /// Where its shadow rays start: p lifted onto the smooth surface the
    /// vertex normals describe (Hanika 2021, docs/references.md), so that
    /// rays leaving a flat facet near the terminator clear the facet.
    pub origin: Vec3A,
}

/// Parameters of `poisson_points`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoissonParams {
    /// Minimum 3D distance between two points (pbrt-v2's minsampledistance).
    pub min_dist: f32,
    /// Stop after this many candidates in a row were rejected.
    pub max_rejections: u32,
    /// Uniform area samples per accepted point for the area estimate; the
    /// relative noise of one point's area is about 1/sqrt(this).
    pub area_samples_per_point: u32,
    /// Refuse settings that would produce more points than this.
    pub max_points: usize,
}

impl Default for PoissonParams {
    fn default() -> Self {
        PoissonParams {
            min_dist: 0.25,
            max_rejections: 2000,
            area_samples_per_point: 256,
            max_points: crate::limits::MAX_PREPASS_POINTS as usize,
        }
    }
}

const DOMAIN_DARTS: u64 = 0x6461_7274;
/// Candidates tested in parallel per round of dart throwing.
const DART_BATCH: u64 = 2048;

const DOMAIN_AREA: u64 = 0x6172_6561;

/// All triangles of the translucent meshes, with an area CDF for picking.
struct Surface {
    tris: Vec<[Vec3A; 3]>,
    normals: Vec<Option<[Vec3A; 3]>>,
    cdf: Vec<f64>,
    total: f64,
}

impl Surface {
    fn new(meshes: &[&TriangleMesh]) -> Result<Surface> {
        let mut s = Surface {
            tris: Vec::new(),
            normals: Vec::new(),
            cdf: Vec::new(),
            total: 0.0,
        };
        for m in meshes {
            let has_normals = m.normals.len() == m.positions.len();
            for (ti, t) in m.indices.iter().enumerate() {
                let get = |i: u32, v: &[[f32; 3]]| v.get(i as usize).map(|a| Vec3A::from(*a));
                let corner = |k: usize| {
                    get(t[k], &m.positions).ok_or_else(|| {
                        Error::setting(
                            format!("mesh \"{}\": indices[{ti}]", m.name),
                            format!(
                                "vertex {} out of range ({} positions)",
                                t[k],
                                m.positions.len()
                            ),
                        )
                    })
                };
                let tri = [corner(0)?, corner(1)?, corner(2)?];
                let area = 0.5 * ((tri[1] - tri[0]).cross(tri[2] - tri[0])).length() as f64;
                if !area.is_finite() {
                    return Err(Error::setting(
                        format!("mesh \"{}\": positions", m.name),
                        "non-finite vertex position",
                    ));
                }
                let n = has_normals
                    .then(|| [0, 1, 2].map(|k| get(t[k], &m.normals).unwrap_or(Vec3A::ZERO)));
                s.total += area;
                s.tris.push(tri);
                s.normals.push(n);
                s.cdf.push(s.total);
            }
        }
        Ok(s)
    }

    /// Area-uniform point: triangle by CDF, then uniform barycentrics
    /// (pbrt-v2 UniformSampleTriangle).
    fn sample(&self, u: [f32; 3]) -> (Vec3A, Vec3A, Vec3A) {
        let i = self.triangle(u[0] as f64 * self.total);
        self.on_triangle(i, u[1], u[2])
    }

    /// Area-uniform point from a 2D point: u picks the triangle by CDF and,
    /// rescaled within that triangle's interval, is the first barycentric
    /// variable, so a stratified (u, v) set stays stratified over the
    /// surface (pbrt-v3 §13.6's reuse of a sample's remainder).
    fn sample_2d(&self, u: f32, v: f32) -> Vec3A {
        let target = u as f64 * self.total;
        let i = self.triangle(target);
        let lo = if i == 0 { 0.0 } else { self.cdf[i - 1] };
        let width = self.cdf[i] - lo;
        let r = if width > 0.0 {
            (((target - lo) / width) as f32).clamp(0.0, 1.0 - f32::EPSILON)
        } else {
            0.5
        };
        self.on_triangle(i, r, v).0
    }

    /// The triangle whose CDF interval holds `target`.
    fn triangle(&self, target: f64) -> usize {
        self.cdf
            .partition_point(|c| *c <= target)
            .min(self.tris.len() - 1)
    }

    /// The point of triangle `i` at (u1, u2) (uniform barycentrics), its
    /// shading normal and its shadow-ray origin.
    fn on_triangle(&self, i: usize, u1: f32, u2: f32) -> (Vec3A, Vec3A, Vec3A) {
        let su = u1.sqrt();
        let (b0, b1) = (1.0 - su, u2 * su);
        let b2 = 1.0 - b0 - b1;
        let [a, b, c] = self.tris[i];
        let p = a * b0 + b * b1 + c * b2;
        let face = (b - a).cross(c - a).normalize_or_zero();
        let Some([na, nb, nc]) = self.normals[i] else {
            return (p, face, p);
        };
        let n = (na * b0 + nb * b1 + nc * b2)
            .try_normalize()
            .unwrap_or(face);
        // Hanika 2021: p pushed up onto each vertex's tangent plane where it
        // lies below it, blended by the barycentrics.
        let lift = |x: Vec3A, nx: Vec3A| (p - x).dot(nx).min(0.0) * nx;
        let origin = p - (lift(a, na) * b0 + lift(b, nb) * b1 + lift(c, nc) * b2);
        (p, n, origin)
    }
}

/// The most points dart throwing at distance `d` can place on `area`: disks
/// of radius d/2 cannot overlap (a curved surface can pack a little denser,
/// hence the factor 2). `poisson_points` refuses a bound past its limit.
pub fn point_bound(area: f64, d: f32) -> f64 {
    2.0 * area / (std::f64::consts::PI * 0.25 * (d as f64).powi(2))
}

/// The smallest distance whose `point_bound` over `area` is at most
/// `max_points`: the inverse of `point_bound`, rounded up (a relative 1e-4,
/// also covering the f32 and f64 sums of one mesh's area) so that the
/// distance it gives always passes the check.
pub fn distance_for_bound(area: f64, max_points: f64) -> f32 {
    let d = (8.0 * area / (std::f64::consts::PI * max_points)).sqrt() * (1.0 + 1e-4);
    let mut d = d as f32;
    while point_bound(area, d) > max_points {
        d = f32::from_bits(d.to_bits() + 1);
    }
    d
}

/// Poisson-disk points on `meshes` (the translucent ones), deterministic for
/// a given `seed` whatever the thread count. Empty input gives no points.
pub fn poisson_points(
    meshes: &[&TriangleMesh],
    params: &PoissonParams,
    seed: u64,
) -> Result<Vec<SurfacePoint>> {
    let d = params.min_dist;
    if !d.is_finite() || d <= 0.0 {
        return Err(Error::setting(
            "integrator.min_sample_distance",
            format!("must be a positive finite distance, got {d}"),
        ));
    }
    if params.max_rejections == 0 || params.area_samples_per_point == 0 {
        return Err(Error::setting(
            "dipole.max_rejections",
            "max_rejections and area_samples_per_point must be at least 1",
        ));
    }
    let surf = Surface::new(meshes)?;
    if meshes.is_empty() || surf.tris.is_empty() {
        return Ok(Vec::new());
    }
    if surf.total <= 0.0 {
        return Err(Error::setting(
            format!("mesh \"{}\"", meshes[0].name),
            "translucent meshes have zero surface area",
        ));
    }
    let bound = point_bound(surf.total, d);
    if bound > params.max_points as f64 {
        return Err(Error::setting(
            "integrator.min_sample_distance",
            format!(
                "{d} is too small for {:.4} units² of translucent surface (up to {bound:.0} points, limit {}): \
                 set a larger min_sample_distance, or check the subsurface material's scale (it shrinks the mean free path the default derives from)",
                surf.total, params.max_points
            ),
        ));
    }

    // Cells of 2 d: a dart's witness is then mostly in its own cell, and
    // only the neighbours within d of it are probed.
    let mut grid = PointGrid::new(2.0 * d);
    let mut pts: Vec<SurfacePoint> = Vec::new();
    let mut rejections = 0u32;
    // Darts in batches: candidates are tested in parallel against the points
    // accepted before the batch, then the survivors in candidate order
    // against everything accepted so far. That accepts exactly the points
    // the sequential loop would, stopping at the same candidate.
    let mut base = 0u64;
    'darts: loop {
        let batch: Vec<(Vec3A, Vec3A, Vec3A, bool)> = (base..base + DART_BATCH)
            .into_par_iter()
            .map(|c| {
                let mut s = Sampler::for_domain(seed, DOMAIN_DARTS, c);
                let (p, n, origin) = surf.sample([s.next_1d(), s.next_1d(), s.next_1d()]);
                (p, n, origin, !grid.any_within(p, d))
            })
            .collect();
        base += DART_BATCH;
        for (p, n, origin, free) in batch {
            if !free || grid.any_within(p, d) {
                rejections += 1;
                if rejections >= params.max_rejections {
                    break 'darts;
                }
                continue;
            }
            rejections = 0;
            grid.insert(p, pts.len() as u32);
            pts.push(SurfacePoint {
                p,
                n,
                area: 0.0,
                origin,
            });
        }
    }

    // Voronoi areas: each sample's nearest point is a pure function of the
    // sample index, and counts are integers, so the result ignores threads.
    // The samples are one Owen-scrambled (0,2)-sequence over the surface:
    // a cell's count then errs by its boundary's discrepancy, not by
    // Poisson noise, and the window sums of `normalise` lose that noise.
    // The sequence's index is 32 bits: a cap far above the point cap's need.
    let m = (pts.len() as u64 * params.area_samples_per_point as u64).min(u32::MAX as u64);
    let area_key = crate::sampler::mix64(seed ^ DOMAIN_AREA);
    let frozen = grid.freeze();
    // In chunks, so the nearest indices held at once stay a few MB.
    const CHUNK: u64 = 1 << 20;
    let mut counts = vec![0u64; pts.len()];
    for start in (0..m).step_by(CHUNK as usize) {
        let nearest: Vec<u32> = (start..(start + CHUNK).min(m))
            .into_par_iter()
            .map(|j| {
                let (u, v) = Sampler::new(area_key, 0, 0, j as u32).get_2d(0);
                frozen.nearest(surf.sample_2d(u, v))
            })
            .collect();
        for i in nearest {
            counts[i as usize] += 1;
        }
    }
    let per_sample = surf.total / m as f64;
    for (pt, c) in pts.iter_mut().zip(counts) {
        pt.area = (c as f64 * per_sample) as f32;
    }
    Ok(pts)
}

/// Small meshes for the dipole tests.
#[cfg(test)]
pub(crate) mod test_meshes {
    use crate::scene::{Material, TriangleMesh};

    fn mesh(
        positions: Vec<[f32; 3]>,
        normals: Vec<[f32; 3]>,
        indices: Vec<[u32; 3]>,
    ) -> TriangleMesh {
        TriangleMesh {
            name: "test".into(),
            positions,
            normals,
            indices,
            material: Material::Diffuse { color: [1.0; 3] },
            material_name: String::new(),
            material_extras: None,
            node_extras: None,
            emission: [0.0; 3],
        }
    }

    /// Square of side `size` in z = 0 centred on the origin, normal +z,
    /// split into `n`×`n` cells of two triangles.
    pub fn quad(size: f32, n: u32) -> TriangleMesh {
        let mut p = Vec::new();
        for j in 0..=n {
            for i in 0..=n {
                let f = |k: u32| (k as f32 / n as f32 - 0.5) * size;
                p.push([f(i), f(j), 0.0]);
            }
        }
        let mut idx = Vec::new();
        for j in 0..n {
            for i in 0..n {
                let v = j * (n + 1) + i;
                idx.push([v, v + 1, v + n + 2]);
                idx.push([v, v + n + 2, v + n + 1]);
            }
        }
        let normals = vec![[0.0, 0.0, 1.0]; p.len()];
        mesh(p, normals, idx)
    }

    /// UV sphere of radius `r` with `n` rings; vertex normals are radial.
    pub fn sphere(r: f32, n: u32) -> TriangleMesh {
        let (mut p, mut nrm) = (Vec::new(), Vec::new());
        let seg = 2 * n;
        for j in 0..=n {
            let th = std::f32::consts::PI * j as f32 / n as f32;
            for i in 0..=seg {
                let ph = 2.0 * std::f32::consts::PI * i as f32 / seg as f32;
                let d = [th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()];
                nrm.push(d);
                p.push(d.map(|c| c * r));
            }
        }
        let mut idx = Vec::new();
        for j in 0..n {
            for i in 0..seg {
                let v = j * (seg + 1) + i;
                let w = v + seg + 1;
                if j != 0 {
                    idx.push([v, w, v + 1]);
                }
                if j != n - 1 {
                    idx.push([v + 1, w, w + 1]);
                }
            }
        }
        mesh(p, nrm, idx)
    }
}

#[cfg(test)]
mod tests {
    use super::test_meshes::{quad, sphere};
    use super::*;

    fn params(d: f32) -> PoissonParams {
        PoissonParams {
            min_dist: d,
            max_rejections: 1000,
            area_samples_per_point: 128,
            ..PoissonParams::default()
        }
    }

    fn check(pts: &[SurfacePoint], d: f32, area: f64) {
        assert!(pts.len() > 50, "{}", pts.len());
        for (i, a) in pts.iter().enumerate() {
            for b in &pts[i + 1..] {
                assert!(a.p.distance(b.p) >= d, "{:?} {:?}", a.p, b.p);
            }
            assert!((a.n.length() - 1.0).abs() < 1e-4);
        }
        let sum: f64 = pts.iter().map(|p| p.area as f64).sum();
        assert!((sum - area).abs() < 0.02 * area, "{sum} vs {area}");
        // pbrt-v2's π(d/2)² per point would cover much less than the mesh.
        let disks = pts.len() as f64 * std::f64::consts::PI * 0.25 * (d as f64).powi(2);
        assert!(disks < 0.75 * area, "{disks} vs {area}");
    }

    #[test]
    fn quad_min_distance_and_area() {
        let m = quad(4.0, 3);
        let pts = poisson_points(&[&m], &params(0.2), 1).unwrap();
        check(&pts, 0.2, m.area());
        assert!(pts.iter().all(|p| p.n == Vec3A::Z && p.p.z == 0.0));
        // Interior Voronoi cells are about the mean area (d² scale), with
        // the spread a Poisson-disk set and 128 samples per point allow.
        let mean = m.area() as f32 / pts.len() as f32;
        let inner: Vec<f32> = pts
            .iter()
            .filter(|p| p.p.x.abs() < 1.6 && p.p.y.abs() < 1.6)
            .map(|p| p.area / mean)
            .collect();
        assert!(inner.iter().all(|r| (0.2..2.5).contains(r)), "{inner:?}");
    }

    #[test]
    fn sphere_min_distance_area_and_normals() {
        let m = sphere(1.0, 24);
        let pts = poisson_points(&[&m], &params(0.15), 3).unwrap();
        check(&pts, 0.15, m.area());
        for p in &pts {
            // Interpolated vertex normals are close to radial.
            assert!(p.n.dot(p.p.normalize()) > 0.99);
        }
    }

    #[test]
    fn deterministic_and_seeded() {
        let m = sphere(1.0, 12);
        let a = poisson_points(&[&m], &params(0.3), 5).unwrap();
        let b = poisson_points(&[&m], &params(0.3), 5).unwrap();
        assert_eq!(a, b);
        let c = poisson_points(&[&m], &params(0.3), 6).unwrap();
        assert_ne!(a, c);
    }

    #[test]
    fn bad_settings_are_errors() {
        let m = quad(1.0, 1);
        for d in [0.0, -1.0, f32::NAN] {
            let e = poisson_points(&[&m], &params(d), 1).unwrap_err();
            assert!(
                e.to_string().starts_with("integrator.min_sample_distance"),
                "{e}"
            );
        }
        let e = poisson_points(&[&m], &params(1e-5), 1).unwrap_err();
        assert!(e.to_string().contains("too small"), "{e}");
        let mut broken = quad(1.0, 1);
        broken.indices[1] = [0, 1, 99];
        let e = poisson_points(&[&broken], &params(0.1), 1).unwrap_err();
        assert!(e.to_string().contains("mesh \"test\": indices[1]"), "{e}");
        assert!(poisson_points(&[], &params(0.1), 1).unwrap().is_empty());
    }
}
