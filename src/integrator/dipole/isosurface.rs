//! A translucent level set's zero crossing for the pre-pass: triangles by
//! marching tetrahedra (Doi & Koide 1991) over the band's sign-change
//! cells, each voxel cube split into the six tetrahedra around its main
//! diagonal (Kuhn's triangulation, which neighbouring cubes share, so the
//! triangles meet without cracks), vertices where φ, linear along each
//! edge, is zero, normals from φ's gradient. `poisson_points` then places
//! the dipole's points on them with their Voronoi areas, as on any mesh,
//! and `onto_crossing` moves each point onto the trilinear crossing the
//! renderer intersects (the triangles are its chords, within about
//! h/(4R) of it on a sphere of R voxels).

use std::collections::HashSet;

use glam::Vec3A;

use crate::accel::levelset::LIFT_VOXELS;
use crate::scene::{LevelSetSurface, TriangleMesh};
use crate::volume::LevelSetGrid;

/// The six tetrahedra of a cube around its diagonal 0 → 7, corner n at
/// +(n & 1, n >> 1 & 1, n >> 2): one per order of the three axes.
const TETS: [[usize; 4]; 6] = [
    [0, 1, 3, 7],
    [0, 1, 5, 7],
    [0, 2, 3, 7],
    [0, 2, 6, 7],
    [0, 4, 5, 7],
    [0, 4, 6, 7],
];

/// The zero crossing of `l` as a world-space triangle mesh with its
/// material and name (empty without a crossing).
pub fn crossing_mesh(l: &LevelSetSurface) -> TriangleMesh {
    let g = &l.grid;
    let mut m = TriangleMesh {
        name: l.name.clone(),
        positions: Vec::new(),
        normals: Vec::new(),
        indices: Vec::new(),
        material: l.material.clone(),
        material_name: l.material_name.clone(),
        material_extras: None,
        node_extras: None,
        emission: [0.0; 3],
    };
    if !g.has_crossing() {
        return m;
    }
    let psi = g.psi();
    // Cubes by their lowest corner: a leaf's own voxels, and those of the
    // layer below it that no leaf owns (once each).
    let mut loose = HashSet::new();
    for leaf in psi.leaves() {
        let o = leaf.origin;
        for x in o[0] - 1..o[0] + 8 {
            for y in o[1] - 1..o[1] + 8 {
                for z in o[2] - 1..o[2] + 8 {
                    let c = [x, y, z];
                    let own = c.map(|v| v >> 3) == o.map(|v| v >> 3);
                    if !own {
                        let b = c.map(|v| v >> 3);
                        if g.brick_const(b[0], b[1], b[2]).is_none() || !loose.insert(c) {
                            continue;
                        }
                    }
                    cube(g, c, &mut m);
                }
            }
        }
    }
    m
}

/// The triangles of the cube at lowest corner `c`.
fn cube(g: &LevelSetGrid, c: [i32; 3], m: &mut TriangleMesh) {
    let corner = |n: usize| {
        [
            c[0] + (n & 1) as i32,
            c[1] + (n >> 1 & 1) as i32,
            c[2] + (n >> 2) as i32,
        ]
    };
    let v: [f32; 8] = std::array::from_fn(|n| g.phi_voxel(corner(n)));
    if v.iter().all(|x| *x < 0.0) || v.iter().all(|x| *x >= 0.0) {
        return;
    }
    let p: [Vec3A; 8] = std::array::from_fn(|n| Vec3A::from(corner(n).map(|x| x as f32)));
    for t in TETS {
        let (inside, outside): (Vec<usize>, Vec<usize>) = t.iter().partition(|&&n| v[n] < 0.0);
        // The zero of φ on edge a–b (opposite signs).
        let cut = |a: usize, b: usize| p[a] + (p[b] - p[a]) * (v[a] / (v[a] - v[b]));
        match (inside.len(), outside.len()) {
            (1, 3) | (3, 1) => {
                let (lone, rest) = if inside.len() == 1 {
                    (inside[0], &outside)
                } else {
                    (outside[0], &inside)
                };
                triangle(
                    g,
                    [cut(lone, rest[0]), cut(lone, rest[1]), cut(lone, rest[2])],
                    m,
                );
            }
            (2, 2) => {
                let (a, b, c2, d) = (inside[0], inside[1], outside[0], outside[1]);
                // The quad a–c, a–d, b–d, b–c around the tetrahedron.
                let q = [cut(a, c2), cut(a, d), cut(b, d), cut(b, c2)];
                triangle(g, [q[0], q[1], q[2]], m);
                triangle(g, [q[0], q[2], q[3]], m);
            }
            _ => {}
        }
    }
}

/// Adds an index-space triangle in world space, with gradient normals;
/// degenerate ones (a vertex on a voxel of φ = 0) are left out.
fn triangle(g: &LevelSetGrid, t: [Vec3A; 3], m: &mut TriangleMesh) {
    let w = t.map(|p| g.index_to_world().transform_point3a(p));
    if (w[1] - w[0]).cross(w[2] - w[0]).length_squared() <= 0.0 {
        return;
    }
    let k = m.positions.len() as u32;
    for (pi, pw) in t.iter().zip(w) {
        let n = g.world_normal(g.gradient_index(*pi)).unwrap_or(Vec3A::Y);
        m.positions.push(pw.into());
        m.normals.push(n.into());
    }
    m.indices.push([k, k + 1, k + 2]);
}

/// A point of the triangles moved onto the trilinear crossing (Newton's
/// method along the gradient) and lifted `LIFT_VOXELS` outwards as a hit
/// is, with the crossing's normal; None where the gradient vanishes.
pub fn onto_crossing(g: &LevelSetGrid, p: Vec3A) -> Option<(Vec3A, Vec3A)> {
    let mut pi = g.world_to_index().transform_point3a(p);
    for _ in 0..8 {
        let f = g.phi_index(pi);
        let grad = g.gradient_index(pi);
        let g2 = grad.length_squared();
        if !(g2 > 0.0) {
            return None;
        }
        let step = grad * (f / g2);
        pi -= step;
        if step.length() < 1e-5 {
            break;
        }
    }
    let grad = g.gradient_index(pi);
    let n = g.world_normal(grad)?;
    let lifted = pi + grad.try_normalize()? * LIFT_VOXELS;
    Some((g.index_to_world().transform_point3a(lifted), n))
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Affine3A;

    /// A sphere of 12 voxels: the triangles' area is its area within the
    /// chords' error, every vertex lies on φ = 0 of the voxels' edges, and
    /// points come back onto the trilinear crossing.
    #[test]
    fn sphere_area_and_projection() {
        let (r, h) = (12.0f32, 0.1f32);
        let m = Affine3A::from_scale(glam::Vec3::splat(h));
        let grid = LevelSetGrid::from_fn([-16; 3], [16; 3], 3.0 * h, m, |c| {
            (Vec3A::from(c.map(|v| v as f32)).length() - r) * h
        })
        .unwrap();
        let l = LevelSetSurface::new("s".into(), grid, "s".into(), "t".into());
        let mesh = crossing_mesh(&l);
        let want = 4.0 * std::f64::consts::PI * (r * h) as f64 * (r * h) as f64;
        let got = mesh.area();
        assert!((got / want - 1.0).abs() < 0.01, "area {got} against {want}");
        // Outward normals, and no vertex far from the sphere.
        for (p, n) in mesh.positions.iter().zip(&mesh.normals) {
            let (p, n) = (Vec3A::from(*p), Vec3A::from(*n));
            assert!((p.length() - r * h).abs() < 0.05 * h, "{p}");
            assert!(n.dot(p.normalize()) > 0.99);
        }
        let p = Vec3A::from(mesh.positions[7]);
        let (q, n) = onto_crossing(&l.grid, p).unwrap();
        let crossing = q - n * (LIFT_VOXELS * h);
        assert!(
            l.grid.phi_world(crossing).abs() < 1e-6,
            "{}",
            l.grid.phi_world(crossing)
        );
    }
}
