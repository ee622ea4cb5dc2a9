//! The obvhs-backed `Accel` against closed forms (a unit cube) and against
//! brute-force ray–triangle tests on the shared mesh fixtures.

use std::path::{Path, PathBuf};

use glam::{Affine3A, Vec3, Vec3A};
use murk::accel::Accel;
use murk::import::{gltf::load_gltf, obj::load_obj};
use murk::math::Ray;
use murk::sampler::Sampler;
use murk::scene::{Material, TriangleMesh};

use crate::support::{self, trial, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(unit_cube_hits_at_known_t_and_normal),
        trial!(occlusion_and_self_intersection_epsilon),
        trial!(empty_scene_never_hits),
        trial!(random_rays_match_brute_force_on_shared_fixtures, Shared),
        trial!(bvh_build_and_trace_figures, Shared).ignored(),
    ]
}

/// The shared fixtures (obj/, gltf/).
fn shared() -> PathBuf {
    support::shared_fixtures("")
}

/// [0,1]³ with outward counter-clockwise faces and per-face (split) vertices.
fn unit_cube() -> TriangleMesh {
    let mut positions = Vec::new();
    let mut normals = Vec::new();
    let mut indices = Vec::new();
    for axis in 0..3 {
        for side in [0.0f32, 1.0] {
            let n = Vec3A::from(std::array::from_fn::<f32, 3, _>(|i| {
                if i == axis {
                    2.0 * side - 1.0
                } else {
                    0.0
                }
            }));
            let (a, b) = (
                Vec3A::from(std::array::from_fn::<f32, 3, _>(|i| {
                    (i == (axis + 1) % 3) as u8 as f32
                })),
                Vec3A::from(std::array::from_fn::<f32, 3, _>(|i| {
                    (i == (axis + 2) % 3) as u8 as f32
                })),
            );
            let (a, b) = if side == 1.0 { (a, b) } else { (b, a) }; // a × b = n
            let o = n.max(Vec3A::ZERO);
            let base = positions.len() as u32;
            for q in [o, o + a, o + a + b, o + b] {
                // Corners of the face: offsets within [0,1] on the two other axes.
                let q = q.max(Vec3A::ZERO).min(Vec3A::ONE);
                positions.push(q.into());
                normals.push(n.into());
            }
            indices.push([base, base + 1, base + 2]);
            indices.push([base, base + 2, base + 3]);
        }
    }
    TriangleMesh {
        name: "cube".into(),
        positions,
        normals,
        indices,
        material: Material::Diffuse { color: [0.5; 3] },
        material_name: String::new(),
        material_extras: None,
        node_extras: None,
        emission: [0.0; 3],
    }
}

fn unit_cube_hits_at_known_t_and_normal() {
    let cube = unit_cube();
    assert!((cube.area() - 6.0).abs() < 1e-9);
    let a = Accel::new(std::slice::from_ref(&cube));
    assert_eq!(a.num_triangles(), 12);
    let cases = [
        (Vec3A::new(0.3, 0.6, -2.0), Vec3A::Z, 2.0, -Vec3A::Z),
        (
            Vec3A::new(3.0, 0.25, 0.75),
            Vec3A::new(-2.0, 0.0, 0.0),
            1.0,
            Vec3A::X,
        ),
        (Vec3A::new(0.5, 5.0, 0.5), -Vec3A::Y * 0.5, 8.0, Vec3A::Y),
        // From inside: the far face, whose outward normal faces away.
        (Vec3A::splat(0.5), Vec3A::new(0.0, 0.0, 1.0), 0.5, Vec3A::Z),
        // Diagonal through the corner region of the front face.
        (
            Vec3A::new(-1.0, -1.0, 0.5),
            Vec3A::new(1.0, 1.2, 0.0),
            1.0,
            -Vec3A::X,
        ),
    ];
    for (o, d, t, n) in cases {
        let h = a
            .intersect(&Ray::new(o, d), f32::INFINITY)
            .unwrap_or_else(|| panic!("{o} {d}"));
        assert!((h.t - t).abs() < 1e-5, "{o} {d}: t {}", h.t);
        assert!((h.ng - n).length() < 1e-5, "{o} {d}: ng {}", h.ng);
        assert!((h.ns - n).length() < 1e-5);
        assert!((h.p - (o + d * t)).length() < 1e-5);
        assert!(h.u >= 0.0 && h.v >= 0.0 && h.u + h.v <= 1.0 + 1e-6);
        // The triangle reported contains the point.
        let tri = cube.indices[h.prim as usize].map(|k| Vec3A::from(cube.positions[k as usize]));
        let q = tri[0] * (1.0 - h.u - h.v) + tri[1] * h.u + tri[2] * h.v;
        assert!((q - h.p).length() < 1e-5);
        // tmax just short of the hit: nothing.
        assert!(a.intersect(&Ray::new(o, d), t * 0.999).is_none());
    }
    assert!(a
        .intersect(
            &Ray::new(Vec3A::new(2.0, 2.0, 2.0), Vec3A::X),
            f32::INFINITY
        )
        .is_none());
    assert!(a
        .intersect(
            &Ray::new(Vec3A::new(0.5, 0.5, 2.0), Vec3A::Z),
            f32::INFINITY
        )
        .is_none());
}

fn occlusion_and_self_intersection_epsilon() {
    let a = Accel::new(&[unit_cube()]);
    let o = Vec3A::new(0.5, 0.5, -2.0);
    let d = Vec3A::new(0.0, 0.0, 5.0);
    assert!(a.occluded(&Ray::new(o, d), 1.0));
    assert!(!a.occluded(&Ray::new(o, d), 0.39)); // front face at t = 0.4
    assert!(!a.occluded(&Ray::new(o, -d), 1.0));
    // From a point on the z = 0 face: outwards is free, inwards the far face blocks.
    let p = Vec3A::new(0.25, 0.75, 0.0);
    assert!(!a.occluded(&Ray::new(p, -Vec3A::Z), f32::INFINITY));
    assert!(a.occluded(&Ray::new(p, Vec3A::Z), f32::INFINITY));
    assert!(a
        .intersect(&Ray::new(p, -Vec3A::Z), f32::INFINITY)
        .is_none());
    // A shadow ray ending exactly on the far face is not blocked by it.
    assert!(!a.occluded(&Ray::new(p, Vec3A::Z), 1.0));
    assert!(a.epsilon() > 0.0 && a.epsilon() < 1e-4);
}

fn empty_scene_never_hits() {
    let a = Accel::new(&[]);
    assert!(a.is_empty());
    assert_eq!(a.num_triangles(), 0);
    let r = Ray::new(Vec3A::ZERO, Vec3A::X);
    assert!(a.intersect(&r, f32::INFINITY).is_none());
    assert!(!a.occluded(&r, f32::INFINITY));
    let mut m = unit_cube();
    m.indices.clear();
    assert!(Accel::new(&[m]).is_empty());
}

/// Möller–Trumbore in f64: the reference closest hit over all triangles.
fn brute_force(meshes: &[TriangleMesh], o: Vec3A, d: Vec3A, tmin: f64) -> Option<(f64, u32, u32)> {
    let (o, d) = (o.as_dvec3(), d.as_dvec3());
    let mut best: Option<(f64, u32, u32)> = None;
    for (mi, m) in meshes.iter().enumerate() {
        for (ti, t) in m.indices.iter().enumerate() {
            let p = t.map(|k| Vec3::from(m.positions[k as usize]).as_dvec3());
            let (e1, e2) = (p[1] - p[0], p[2] - p[0]);
            let q = d.cross(e2);
            let det = e1.dot(q);
            if det.abs() < 1e-18 {
                continue;
            }
            let s = o - p[0];
            let u = s.dot(q) / det;
            let r = s.cross(e1);
            let v = d.dot(r) / det;
            let tt = e2.dot(r) / det;
            if u >= 0.0 && v >= 0.0 && u + v <= 1.0 && tt >= tmin && best.is_none_or(|b| tt < b.0) {
                best = Some((tt, mi as u32, ti as u32));
            }
        }
    }
    best
}

fn fixture_scene(dir: &Path) -> Vec<TriangleMesh> {
    // Every shared mesh, each moved to its own place so they do not overlap.
    let mut meshes = Vec::new();
    let objs = ["cube.obj", "cornell_box.obj", "catmark_torus_creases0.obj"];
    let gltfs = [
        "Box/Box.gltf",
        "Cube/Cube.gltf",
        "extras_issue261/issue-261.gltf",
        "box01/box01.glb",
    ];
    for (k, f) in objs.iter().enumerate() {
        let scale = if *f == "cornell_box.obj" { 0.003 } else { 0.5 };
        let m = Affine3A::from_scale_rotation_translation(
            Vec3::splat(scale),
            glam::Quat::from_rotation_y(k as f32),
            Vec3::new(k as f32 * 2.0, 0.0, 0.0),
        );
        meshes.extend(load_obj(&dir.join("obj").join(f), &m).unwrap().meshes);
    }
    for (k, f) in gltfs.iter().enumerate() {
        let m = Affine3A::from_translation(Vec3::new(k as f32 * 2.0, 2.0, 0.3 * k as f32));
        meshes.extend(load_gltf(&dir.join("gltf").join(f), &m).unwrap().meshes);
    }
    meshes
}

fn random_rays_match_brute_force_on_shared_fixtures() {
    let dir = shared();
    let meshes = fixture_scene(&dir);
    let a = Accel::new(&meshes);
    let total: usize = meshes.iter().map(|m| m.indices.len()).sum();
    assert!(a.num_triangles() > 100 && a.num_triangles() <= total);
    let (mut hits, mut checked, mut grazes) = (0, 0, 0);
    for i in 0..20_000u64 {
        let mut s = Sampler::for_domain(7, 0xb0b, i);
        // Origins in a box around the scene, directions towards a random target
        // in it, so most rays pass near geometry; lengths vary.
        let o = Vec3A::new(
            -2.0 + 10.0 * s.next_1d(),
            -2.0 + 6.0 * s.next_1d(),
            -3.0 + 6.0 * s.next_1d(),
        );
        let target = Vec3A::new(
            -1.0 + 8.0 * s.next_1d(),
            -1.0 + 4.0 * s.next_1d(),
            -1.0 + 2.0 * s.next_1d(),
        );
        let mut d = (target - o) * (0.2 + 2.0 * s.next_1d());
        // A quarter of the rays run parallel to a coordinate plane, with +0.0
        // or −0.0 in that component (both signs must traverse alike).
        if i % 4 == 0 {
            d[(i / 4 % 3) as usize] = if i % 8 == 0 { 0.0 } else { -0.0 };
        }
        let tmin = (a.epsilon() / d.length()) as f64;
        let got = a.intersect(&Ray::new(o, d), f32::INFINITY);
        let want = brute_force(&meshes, o, d, tmin);
        match (got, want) {
            (Some(h), Some((t, _, _))) => {
                // Same closest t (another triangle at the same t, e.g. a shared edge, is fine).
                let tol = 1e-4 * t.max(1.0);
                assert!((h.t as f64 - t).abs() < tol, "ray {i}: {} vs {t}", h.t);
                assert!(a.occluded(&Ray::new(o, d), h.t * 1.01 + 1e-3));
                assert!(!a.occluded(&Ray::new(o, d), h.t * 0.99 - 1e-3) || h.t < 1e-2);
                hits += 1;
            }
            (None, None) => assert!(!a.occluded(&Ray::new(o, d), f32::INFINITY)),
            // A graze exactly on an edge may go either way; it must be an edge.
            (g, w) => {
                let t = g.map(|h| h.t as f64).or(w.map(|w| w.0)).unwrap();
                let p = o.as_dvec3() + d.as_dvec3() * t;
                let near_edge = meshes
                    .iter()
                    .flat_map(|m| {
                        m.indices.iter().map(move |tri| {
                            tri.map(|k| Vec3::from(m.positions[k as usize]).as_dvec3())
                        })
                    })
                    .any(|q| {
                        (0..3).any(|e| {
                            let (a0, b0) = (q[e], q[(e + 1) % 3]);
                            let ab = b0 - a0;
                            let x = ((p - a0).dot(ab) / ab.length_squared()).clamp(0.0, 1.0);
                            (a0 + ab * x - p).length() < 1e-4
                        })
                    });
                assert!(near_edge, "ray {i}: accel {g:?} vs brute {w:?}");
                grazes += 1;
            }
        }
        checked += 1;
    }
    assert_eq!(checked, 20_000);
    assert!(grazes < 20, "{grazes} edge disagreements");
    assert!(
        hits > 2_000,
        "only {hits} hits: the ray distribution misses the scene"
    );
}

/// Figures for the report: `cargo test --release --test it -- --ignored bvh_build_and_trace_figures`.
fn bvh_build_and_trace_figures() {
    let mut scenes: Vec<(String, Vec<TriangleMesh>)> = Vec::new();
    let dir = shared();
    let p = dir.join("obj/catmark_torus_creases0.obj");
    scenes.push((
        "torus fixture".into(),
        load_obj(&p, &Affine3A::IDENTITY).unwrap().meshes,
    ));
    scenes.push(("all shared fixtures".into(), fixture_scene(&dir)));
    // A synthetic 1M-triangle height field, since the fixtures are tiny.
    let n = 708u32;
    let mut m = unit_cube();
    m.positions = (0..=n)
        .flat_map(|j| {
            (0..=n).map(move |i| {
                let (x, z) = (i as f32 / n as f32, j as f32 / n as f32);
                [x, 0.05 * (20.0 * x).sin() * (17.0 * z).cos(), z]
            })
        })
        .collect();
    m.normals = vec![[0.0, 1.0, 0.0]; m.positions.len()];
    m.indices = (0..n)
        .flat_map(|j| {
            (0..n).flat_map(move |i| {
                let k = j * (n + 1) + i;
                [[k, k + n + 1, k + 1], [k + 1, k + n + 1, k + n + 2]]
            })
        })
        .collect();
    scenes.push(("height field".into(), vec![m]));
    for (name, meshes) in &scenes {
        let a = Accel::new(meshes);
        let rays = 1_000_000u64;
        let start = std::time::Instant::now();
        let mut hits = 0u64;
        for i in 0..rays {
            let mut s = Sampler::for_domain(1, 2, i);
            let o = Vec3A::new(s.next_1d(), 2.0, s.next_1d());
            let d = Vec3A::new(s.next_1d() - 0.5, -1.0, s.next_1d() - 0.5);
            hits += a.intersect(&Ray::new(o, d), f32::INFINITY).is_some() as u64;
        }
        let secs = start.elapsed().as_secs_f64();
        println!(
            "{name}: {} triangles, build {:.4} s, {:.2} Mrays/s closest hit (1 thread, {hits} hits)",
            a.num_triangles(),
            a.build_seconds(),
            rays as f64 / secs / 1e6
        );
    }
}
