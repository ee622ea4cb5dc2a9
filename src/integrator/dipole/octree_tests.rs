//! The octree's Mo against the brute-force sum, on closed forms (uniform
//! irradiance on a slab), and the ratio estimator's limits (`normalise`).

use super::*;
use crate::integrator::dipole::poisson::test_meshes::{quad, sphere};
use crate::integrator::dipole::poisson::{poisson_points, PoissonParams};
use crate::sampler::Sampler;

fn params(d: f32) -> PoissonParams {
    PoissonParams {
        min_dist: d,
        max_rejections: 1000,
        area_samples_per_point: 64,
        ..PoissonParams::default()
    }
}

/// Points on a unit sphere lit by a directional light along +x (plus a
/// little ambient), as a pre-pass would give them.
fn lit_sphere(d: f32) -> Vec<IrradiancePoint> {
    let m = sphere(1.0, 32);
    poisson_points(&[&m], &params(d), 2)
        .unwrap()
        .into_iter()
        .map(|s| IrradiancePoint {
            p: s.p,
            n: s.n,
            e: Rgb::new(1.0, 0.8, 0.5) * (s.n.x.max(0.0) * 3.0 + 0.05),
            area: s.area,
        })
        .collect()
}

fn skin() -> DiffusionReflectance {
    // Skin1 in mm⁻¹ on a sphere of radius 1 (scene unit = 10 mm).
    DiffusionReflectance::new(
        Rgb::new(0.032, 0.17, 0.48) * 10.0,
        Rgb::new(0.74, 0.88, 1.01) * 10.0,
        1.3,
    )
}

fn rel_err(a: Rgb, b: Rgb) -> f32 {
    ((a - b).abs() / b.max(Rgb::splat(1e-30))).max_element()
}

#[test]
fn exact_when_max_error_zero() {
    let pts = lit_sphere(0.05);
    let tree = IrradianceOctree::build(pts.clone());
    assert_eq!(tree.len(), pts.len());
    assert!(tree.node_count() > pts.len() / LEAF_SIZE);
    let rd = skin();
    let mut s = Sampler::for_domain(4, 1, 0);
    for _ in 0..50 {
        let q = Vec3A::new(s.next_1d(), s.next_1d(), s.next_1d()) * 2.4 - 1.2;
        let n = q.normalize_or_zero();
        let h = tree.mo(q, n, &rd, 0.0);
        let b = tree.mo_brute_force(q, n, &rd);
        assert!(rel_err(h, b) < 1e-4, "{h} vs {b}");
    }
    assert!(tree.bounds().inside(pts[0].p));
}

#[test]
fn error_shrinks_with_max_error() {
    let mut tree = IrradianceOctree::build(lit_sphere(0.05));
    tree.soften(&skin());
    let rd = skin();
    let mut s = Sampler::for_domain(4, 2, 0);
    let queries: Vec<Vec3A> = (0..200)
        .map(|_| {
            // Points on the surface, where the renderer evaluates Mo.
            let z = 1.0 - 2.0 * s.next_1d();
            let phi = 2.0 * std::f32::consts::PI * s.next_1d();
            let r = (1.0 - z * z).sqrt();
            Vec3A::new(r * phi.cos(), r * phi.sin(), z)
        })
        .collect();
    let mean_err = |max_error: f32| {
        queries
            .iter()
            .map(|&q| {
                rel_err(
                    tree.mo(q, q, &rd, max_error),
                    tree.mo_brute_force(q, q, &rd),
                ) as f64
            })
            .sum::<f64>()
            / queries.len() as f64
    };
    let (e05, e20) = (mean_err(0.05), mean_err(0.2));
    assert!(e05 < e20, "{e05} vs {e20}");
    assert!(e05 < 0.01 && e20 < 0.05, "{e05} {e20}");
    assert!(e20 > 0.0);
}

#[test]
fn slab_under_uniform_irradiance() {
    // σ't = 1.1, zr = 0.91, σtr = 0.57: the 40×40 slab extends ~11
    // diffusion lengths from the centre; d = 0.3 resolves zr.
    let m = quad(40.0, 4);
    let e = Rgb::new(2.0, 1.0, 0.5);
    let pts: Vec<IrradiancePoint> = poisson_points(&[&m], &params(0.3), 9)
        .unwrap()
        .into_iter()
        .map(|s| IrradiancePoint {
            p: s.p,
            n: s.n,
            e,
            area: s.area,
        })
        .collect();
    let mut tree = IrradianceOctree::build(pts);
    let rd = DiffusionReflectance::new(Rgb::new(0.1, 0.05, 0.2), Rgb::new(1.0, 1.0, 0.8), 1.3);
    let expect = e * rd.total_reflectance();
    for soften in [false, true] {
        if soften {
            tree.soften(&rd);
        }
        for q in [Vec3A::ZERO, Vec3A::new(0.37, -0.21, 0.0)] {
            let b = tree.mo_brute_force(q, Vec3A::Z, &rd);
            assert!(rel_err(b, expect) < 0.03, "brute {b} vs {expect}");
            let h = tree.mo(q, Vec3A::Z, &rd, 0.05);
            assert!(rel_err(h, expect) < 0.03, "octree {h} vs {expect}");
        }
    }
}

/// Points of `m` at spacing `d` under uniform irradiance `e`.
fn uniform(m: &crate::scene::TriangleMesh, d: f32, e: Rgb, seed: u64) -> Vec<IrradiancePoint> {
    poisson_points(&[m], &params(d), seed)
        .unwrap()
        .into_iter()
        .map(|s| IrradiancePoint {
            p: s.p,
            n: s.n,
            e,
            area: s.area,
        })
        .collect()
}

/// Relative RMS and largest deviation of Mo from `expect` over
/// `queries` (at normal +z), hierarchical and brute force alike.
fn spread(
    tree: &IrradianceOctree,
    rd: &DiffusionReflectance,
    queries: &[Vec3A],
    expect: Rgb,
) -> (f32, f32) {
    let (mut sq, mut max) = (0.0f32, 0.0f32);
    for &q in queries {
        let h = tree.mo(q, Vec3A::Z, rd, 0.05);
        let b = tree.mo_brute_force(q, Vec3A::Z, rd);
        assert!(rel_err(h, b) < 0.02, "{h} vs {b}");
        let e = rel_err(h, expect);
        sq += e * e;
        max = max.max(e);
    }
    ((sq / queries.len() as f32).sqrt(), max)
}

/// Samples sparse against the mean free path (d = 10 mfp, about one
/// diffusion length): the plain sum is grainy under uniform light, the
/// ratio estimator gives Rd_total·E.
#[test]
fn ratio_removes_the_grain_of_sparse_samples() {
    let rd = DiffusionReflectance::new(Rgb::new(0.05, 0.1, 0.2), Rgb::splat(20.0), 1.3);
    let e = Rgb::new(1.0, 2.0, 0.5);
    let mut tree = IrradianceOctree::build(uniform(&quad(30.0, 4), 0.5, e, 3));
    tree.soften(&rd);
    let mut s = Sampler::for_domain(4, 3, 0);
    let queries: Vec<Vec3A> = (0..200)
        .map(|_| Vec3A::new(s.next_1d() - 0.5, s.next_1d() - 0.5, 0.0) * 10.0)
        .collect();
    let expect = e * rd.total_reflectance();
    let (rms, max) = spread(&tree, &rd, &queries, expect);
    tree.plain_sum();
    let (plain_rms, plain_max) = spread(&tree, &rd, &queries, expect);
    assert!(rms < 0.01 && max < 0.03, "ratio: rms {rms}, max {max}");
    assert!(
        plain_rms > 0.04 && plain_max > 0.08,
        "plain: rms {plain_rms}, max {plain_max}"
    );
}

/// Dense samples: the ratio estimator is the plain sum.
#[test]
fn ratio_tends_to_the_plain_sum_when_dense() {
    let rd = DiffusionReflectance::new(Rgb::new(0.1, 0.05, 0.2), Rgb::new(1.0, 1.0, 0.8), 1.3);
    let mut tree = IrradianceOctree::build(lit_sphere(0.02));
    tree.soften(&rd);
    let plain = {
        let mut t = tree.clone();
        t.plain_sum();
        t
    };
    for q in [
        Vec3A::X,
        Vec3A::new(0.6, 0.0, 0.8),
        Vec3A::new(0.0, -0.6, 0.8),
    ] {
        let (r, p) = (tree.mo(q, q, &rd, 0.05), plain.mo(q, q, &rd, 0.05));
        assert!(rel_err(r, p) < 0.005, "{r} vs {p}");
    }
}

/// A sphere much smaller than the diffusion length keeps its lower Mo
/// (the kernel's tail beyond the sphere is missing from the far sum),
/// and light from the back of a thin sheet still arrives.
#[test]
fn small_objects_and_thin_sheets_keep_the_plain_sum() {
    let rd = DiffusionReflectance::new(Rgb::new(0.01, 0.02, 0.04), Rgb::splat(1.0), 1.3);
    let e = Rgb::ONE;
    let mut small = IrradianceOctree::build(uniform(&sphere(0.5, 32), 0.05, e, 4));
    small.soften(&rd);
    let q = Vec3A::new(0.0, 0.0, 0.5);
    let r = small.mo(q, Vec3A::Z, &rd, 0.05);
    let total = rd.total_reflectance();
    assert!((r / total).max_element() < 0.6, "{r} vs {total}");
    small.plain_sum();
    let p = small.mo(q, Vec3A::Z, &rd, 0.05);
    assert!(rel_err(r, p) < 0.02, "{r} vs {p}");
    // Two faces 0.1 apart, normals out.
    let front = uniform(&quad(20.0, 4), 0.5, e, 5);
    let back = front.iter().map(|ip| IrradiancePoint {
        p: ip.p - Vec3A::Z * 0.1,
        n: -Vec3A::Z,
        ..*ip
    });
    let mut sheet = IrradianceOctree::build(front.iter().copied().chain(back).collect());
    sheet.soften(&rd);
    let r = sheet.mo(Vec3A::ZERO, Vec3A::Z, &rd, 0.05);
    sheet.plain_sum();
    let p = sheet.mo(Vec3A::ZERO, Vec3A::Z, &rd, 0.05);
    assert!((r / total).min_element() > 1.3, "{r} vs {total}");
    assert!(rel_err(r, p) < 0.05, "{r} vs {p}");
}

#[test]
fn cluster_weights() {
    let a = (Vec3A::ZERO, Rgb::splat(3.0), 1.0);
    let b = (Vec3A::X, Rgb::splat(1.0), 1.0);
    let (p, e, area) = cluster([a, b].into_iter());
    assert_eq!(area, 2.0);
    assert!((e - Rgb::splat(2.0)).abs().max_element() < 1e-6);
    // Three times the power at the origin pulls the centre to x = 1/4.
    assert!((p - Vec3A::new(0.25, 0.0, 0.0)).length() < 1e-6);
    let dark = [(Vec3A::ZERO, Rgb::ZERO, 3.0), (Vec3A::X, Rgb::ZERO, 1.0)];
    let (p, e, _) = cluster(dark.into_iter());
    assert_eq!(e, Rgb::ZERO);
    assert!((p - Vec3A::new(0.25, 0.0, 0.0)).length() < 1e-6);
    assert_eq!(
        IrradianceOctree::build(Vec::new()).mo(Vec3A::ZERO, Vec3A::Z, &skin(), 0.1),
        Rgb::ZERO
    );
}
