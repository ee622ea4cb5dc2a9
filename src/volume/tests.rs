//! Closed-form and property tests of the volume regions.

use glam::{Affine3A, Vec3, Vec3A};

use super::*;
use crate::math::{Bounds3, Ray};
use crate::sampler::Sampler;
use crate::Rgb;

fn unit_box() -> Bounds3 {
    Bounds3::new(Vec3A::splat(-1.0), Vec3A::splat(1.0))
}

fn grid_region(dims: [usize; 3], f: impl Fn(usize, usize, usize) -> f32) -> Region {
    let mut data = Vec::new();
    for z in 0..dims[2] {
        for y in 0..dims[1] {
            for x in 0..dims[0] {
                data.push(f(x, y, z));
            }
        }
    }
    let mut r = Region::homogeneous(unit_box(), Rgb::splat(0.5), Rgb::splat(1.0), Rgb::ZERO);
    r.density = Density::Dense(DenseGrid::new(dims, data, "test").unwrap());
    r
}

fn random_ray(s: &mut Sampler) -> Ray {
    let o = Vec3A::new(s.next_1d() - 0.5, s.next_1d() - 0.5, -3.0) * Vec3A::new(2.0, 2.0, 1.0);
    let target = Vec3A::new(s.next_1d() - 0.5, s.next_1d() - 0.5, s.next_1d() - 0.5) * 1.6;
    Ray::new(o, (target - o).normalize())
}

#[test]
fn homogeneous_tau_is_beer_lambert() {
    let mut r = Region::homogeneous(
        unit_box(),
        Rgb::new(0.1, 0.2, 0.3),
        Rgb::splat(0.4),
        Rgb::ZERO,
    );
    r.to_world = Affine3A::from_scale_rotation_translation(
        Vec3::new(2.0, 1.0, 1.0),
        glam::Quat::from_rotation_y(0.3),
        Vec3::new(0.5, 0.0, 0.0),
    );
    let p = PreparedRegion::new(r);
    let ray = Ray::new(Vec3A::new(0.5, 0.0, -10.0), Vec3A::Z);
    let (t0, t1) = p.intersect(&ray, 0.0, f32::INFINITY).unwrap();
    let tau = p.tau(&ray, 0.0, f32::INFINITY, 0.1, 0.5);
    assert!(((tau - p.sigma_t * (t1 - t0)).abs()).max_element() < 1e-5);
    // The rotated, x-stretched box is longer than 2 along z.
    assert!(t1 - t0 > 2.0);
}

#[test]
fn exponential_tau_matches_quadrature() {
    let mut r = Region::homogeneous(unit_box(), Rgb::splat(0.3), Rgb::splat(0.2), Rgb::ZERO);
    r.density = Density::Exponential(ExponentialDensity {
        a: 2.0,
        b: 1.5,
        up: Vec3A::new(0.2, 1.0, 0.1).normalize(),
    });
    let p = PreparedRegion::new(r);
    let mut s = Sampler::for_domain(1, 0, 0);
    for _ in 0..50 {
        let ray = random_ray(&mut s);
        let closed = p.tau(&ray, 0.0, f32::INFINITY, 0.1, 0.5).x;
        let Some((t0, t1)) = p.intersect(&ray, 0.0, f32::INFINITY) else {
            continue;
        };
        let n = 20_000;
        let dt = (t1 - t0) as f64 / n as f64;
        let quad: f64 = (0..n)
            .map(|i| p.density(ray.at(t0 + ((i as f64 + 0.5) * dt) as f32)) as f64 * dt)
            .sum::<f64>()
            * 0.5;
        assert!(
            (closed as f64 - quad).abs() <= 1e-3 * quad.max(1e-3),
            "{closed} vs {quad}"
        );
    }
}

#[test]
fn constant_grid_equals_homogeneous() {
    let g = PreparedRegion::new(grid_region([5, 6, 7], |_, _, _| 1.0));
    let h = PreparedRegion::new(Region::homogeneous(
        unit_box(),
        Rgb::splat(0.5),
        Rgb::splat(1.0),
        Rgb::ZERO,
    ));
    let mut s = Sampler::for_domain(2, 0, 0);
    for _ in 0..100 {
        let p = Vec3A::new(s.next_1d(), s.next_1d(), s.next_1d()) * 2.0 - Vec3A::ONE;
        assert!((g.density(p) - 1.0).abs() < 1e-6);
        let ray = random_ray(&mut s);
        let (a, b) = (
            g.tau(&ray, 0.0, f32::INFINITY, 0.001, 0.5).x,
            h.tau(&ray, 0.0, f32::INFINITY, 0.1, 0.5).x,
        );
        assert!((a - b).abs() < 2e-3 * b.max(1.0), "{a} vs {b}");
    }
}

#[test]
fn trilinear_is_exact_on_linear_ramps() {
    let n = [8usize, 9, 10];
    let ramp = |v: Vec3A| 0.5 + 2.0 * v.x + 3.0 * v.y - 1.0 * v.z + 20.0;
    let g = grid_region(n, |x, y, z| ramp(Vec3A::new(x as f32, y as f32, z as f32)));
    let mut s = Sampler::for_domain(3, 0, 0);
    let e = unit_box();
    for _ in 0..1000 {
        // Interior: voxel coordinates in [0, n−1] so no clamping applies.
        let v = Vec3A::new(s.next_1d() * 7.0, s.next_1d() * 8.0, s.next_1d() * 9.0);
        let nf = Vec3A::new(8.0, 9.0, 10.0);
        let p = e.min + (v + Vec3A::splat(0.5)) / nf * (e.max - e.min);
        let d = g.density.at(&e, p);
        assert!((d - ramp(v)).abs() < 1e-4, "{d} vs {}", ramp(v));
    }
    assert_eq!(g.density.at(&e, Vec3A::splat(1.5)), 0.0);
}

#[test]
fn majorant_skipping_is_bit_identical_to_plain_march() {
    // A sparse blob: most cells empty, the march must give the same bits.
    let g = grid_region([40, 40, 40], |x, y, z| {
        let d = Vec3A::new(x as f32 - 25.0, y as f32 - 12.0, z as f32 - 20.0).length();
        if d < 6.0 {
            1.0 - d / 6.0
        } else {
            0.0
        }
    });
    let p = PreparedRegion::new(g);
    let m = p.majorant.as_ref().expect("grid has a majorant");
    assert!(m.empty_fraction() > 0.5);
    let mut s = Sampler::for_domain(4, 0, 0);
    let mut nonzero = 0;
    for _ in 0..2000 {
        let ray = random_ray(&mut s);
        let Some((t0, t1)) = p.intersect(&ray, 0.0, f32::INFINITY) else {
            continue;
        };
        let r = ray.transformed(&p.to_lookup);
        let off = s.next_1d();
        let a = march_plain(&p, &r, t0, t1, 0.013, off);
        let b = m.march(&p, &r, t0, t1, 0.013, off);
        assert_eq!(a.to_bits(), b.to_bits(), "{a} vs {b}");
        nonzero += (a > 0.0) as u32;
    }
    assert!(nonzero > 50, "{nonzero}");
}

#[test]
fn medium_adds_overlapping_regions() {
    let a = Region::homogeneous(
        unit_box(),
        Rgb::splat(0.2),
        Rgb::splat(0.1),
        Rgb::splat(1.0),
    );
    let mut b = a.clone();
    b.to_world = Affine3A::from_translation(Vec3::new(0.5, 0.0, 0.0));
    let m = Medium::new(vec![a, b]);
    let ray = Ray::new(Vec3A::new(0.75, 0.0, -5.0), Vec3A::Z);
    let tau = m.tau(&ray, 0.0, f32::INFINITY, 0.1, 0.5);
    assert!((tau.x - 2.0 * 0.3 * 2.0).abs() < 1e-5);
    assert!((m.sigma_t(Vec3A::new(0.75, 0.0, 0.0)).x - 0.6).abs() < 1e-6);
    assert!((m.lve(Vec3A::new(-0.75, 0.0, 0.0)).x - 1.0).abs() < 1e-6);
}

/// Instances of one sparse grid share one majorant grid, the one the grid
/// gives alone; another grid's voxels (even equal ones) or another
/// dilation build their own.
#[test]
fn instances_of_a_grid_share_its_majorant() {
    let blob: Vec<f32> = (0..20 * 20 * 20)
        .map(|i| ((i % 20 + i / 20 % 20 + i / 400) as f32 - 25.0).max(0.0))
        .collect();
    let grid = || SparseGrid::from_dense([20; 3], &blob, [-3, 0, 2], Affine3A::IDENTITY).unwrap();
    let region = |g: &SparseGrid, x: f32| {
        let mut r = Region::homogeneous(g.world_bounds(), Rgb::ONE, Rgb::ZERO, Rgb::ZERO);
        r.density = Density::Sparse(g.clone());
        r.to_world = Affine3A::from_translation(Vec3::new(x, 0.0, 0.0));
        r
    };
    let (g, other) = (grid(), grid());
    let m = Medium::new(vec![
        region(&g, 0.0),
        region(&g, 30.0),
        region(&other, 60.0),
    ]);
    let maj = |i: usize| m.regions[i].majorant.clone().expect("grids have majorants");
    assert!(std::sync::Arc::ptr_eq(&maj(0), &maj(1)));
    assert!(!std::sync::Arc::ptr_eq(&maj(0), &maj(2)));
    let alone = MajorantGrid::of(&Density::Sparse(g.clone())).unwrap();
    let n: usize = alone.dims().iter().map(|&d| d as usize).product();
    assert_eq!(maj(1).dims(), alone.dims());
    assert!((0..n).all(|c| maj(1).cell_max(c).to_bits() == alone.cell_max(c).to_bits()));
    // The instances' own lookup-to-cell maps: each region's cell of a
    // world point is its own.
    let p = Vec3A::new(35.0, 5.0, 8.0);
    let (c0, c1) = (
        m.regions[0].to_cell.transform_point3a(p),
        m.regions[1].to_cell.transform_point3a(p),
    );
    assert!(
        (c0 - c1 - Vec3A::new(30.0 / 8.0, 0.0, 0.0))
            .abs()
            .max_element()
            < 1e-4
    );
    let mut ms = region::Majorants::default();
    let d = Density::Sparse(g);
    let (plain, wide) = (
        ms.of(&d, Vec3A::ZERO).unwrap(),
        ms.of(&d, Vec3A::splat(20.0)).unwrap(),
    );
    assert!(!std::sync::Arc::ptr_eq(&plain, &wide));
    assert!(std::sync::Arc::ptr_eq(
        &wide,
        &ms.of(&d, Vec3A::splat(20.0)).unwrap()
    ));
    // Along x only: another grid, which a y or z move past x's cells
    // would not need.
    let along_x = ms.of(&d, Vec3A::new(20.0, 0.0, 0.0)).unwrap();
    assert!(!std::sync::Arc::ptr_eq(&along_x, &wide));
    assert!((0..n).all(|c| along_x.cell_max(c) <= wide.cell_max(c)));
    assert!((0..n).any(|c| wide.cell_max(c) > plain.cell_max(c)));
}

/// A medium of more regions than a `MediumRay` keeps (a row of twelve
/// instanced grids): a ray that crosses two of them reads, per step, what
/// `Medium` reads over all twelve.
#[test]
fn medium_ray_of_many_regions_reads_the_ones_it_crosses() {
    let mut regions = Vec::new();
    for i in 0..12 {
        let mut r = grid_region([5, 6, 7], |x, y, z| ((x + 2 * y + 3 * z) % 4) as f32 * 0.25);
        r.emission = Emission::Density {
            le: Rgb::new(1.0, 0.5, 0.25),
        };
        r.to_world = Affine3A::from_translation(Vec3::new(3.0 * i as f32, 0.0, 0.0));
        regions.push(r);
    }
    let m = Medium::new(regions);
    // Along z through region 5, and a slanted ray through regions 5 and 6.
    for ray in [
        Ray::new(Vec3A::new(15.2, 0.1, -4.0), Vec3A::Z),
        Ray::new(
            Vec3A::new(14.5, 0.2, -0.3),
            Vec3A::new(1.0, 0.0, 0.05).normalize(),
        ),
    ] {
        let mut mr = MediumRay::new(&m, &ray);
        let (t0, t1) = m.intersect(&ray, 0.0, f32::INFINITY).unwrap();
        let mut t = t0;
        let mut checked = 0;
        while t < t1 {
            let p = ray.at(t);
            let (st, ss) = mr.sample(t, p, true);
            assert!((st - m.sigma_t(p)).abs().max_element() < 1e-5, "σt at {t}");
            assert!((ss - m.sigma_s(p)).abs().max_element() < 1e-5, "σs at {t}");
            assert!(
                (mr.lve(t, p) - m.lve(p)).abs().max_element() < 1e-5,
                "Le at {t}"
            );
            assert_eq!(
                mr.next_nonempty(t, t1),
                m.next_nonempty(&ray, t, t1),
                "at {t}"
            );
            checked += (st.x > 0.0) as u32;
            t += 0.01;
        }
        assert!(checked > 20, "{checked}");
    }
}

/// 64 grids on a jittered, turned, overlapping lattice, homogeneous and
/// exponential boxes among them, and a row of 70 that a ray along it
/// crosses all of (more than a BVH query returns): every query answers
/// with the BVH exactly what it answers looping over every region.
#[test]
fn region_bvh_queries_match_every_region_bit_for_bit() {
    let mut regions = Vec::new();
    for i in 0..64 {
        let (x, y, z) = ((i % 4) as f32, ((i / 4) % 4) as f32, (i / 16) as f32);
        let mut r = match i % 9 {
            4 => Region::homogeneous(
                unit_box(),
                Rgb::splat(0.3),
                Rgb::new(0.2, 0.4, 0.1),
                Rgb::ZERO,
            ),
            7 => {
                let mut r =
                    Region::homogeneous(unit_box(), Rgb::splat(0.2), Rgb::splat(0.5), Rgb::ZERO);
                r.density = Density::Exponential(ExponentialDensity {
                    a: 1.5,
                    b: 0.8,
                    up: Vec3A::Y,
                });
                r
            }
            _ => grid_region([5, 6, 7], move |a, b, c| {
                ((a + 2 * b + 3 * c + i) % 5) as f32 * 0.2
            }),
        };
        r.emission = Emission::Density {
            le: Rgb::new(0.5, 0.25, 1.0),
        };
        r.phase = crate::phase::PhaseFunction::HenyeyGreenstein {
            g: 0.1 * (i % 7) as f32 - 0.3,
        };
        let turn = glam::Quat::from_rotation_y(0.3 * i as f32) * glam::Quat::from_rotation_x(0.2);
        let at = Vec3::new(1.7 * x + 0.1 * y, 1.7 * y, 1.7 * z - 0.2 * x);
        r.to_world = Affine3A::from_scale_rotation_translation(Vec3::splat(0.9), turn, at);
        regions.push(r);
    }
    for i in 0..70 {
        let mut r = grid_region([4, 4, 4], |a, b, c| ((a + b + c) % 3) as f32 * 0.5);
        r.to_world = Affine3A::from_translation(Vec3::new(1.5 * i as f32, -4.0, 0.0));
        regions.push(r);
    }
    let m = Medium::new(regions);
    assert!(m.has_bvh());
    let all = m.clone().brute_force();
    let mut s = Sampler::new(3, 1, 2, 0);
    let (mut crossed, mut many) = (0, 0);
    for k in 0..400 {
        let o = Vec3A::new(s.next_1d(), s.next_1d(), s.next_1d()) * 9.0 - 2.0;
        let d = Vec3A::new(s.next_1d(), s.next_1d(), s.next_1d()) * 2.0 - 1.0;
        let mut ray = Ray::new(o, d.normalize_or(Vec3A::Z));
        if k % 20 == 0 {
            // Along the row of 70.
            ray = Ray::new(Vec3A::new(-3.0, -4.1 + 0.01 * k as f32, 0.2), Vec3A::X);
        }
        let tmax = if k % 2 == 0 { f32::INFINITY } else { 6.0 };
        let bits = |c: Rgb| c.to_array().map(f32::to_bits);
        assert_eq!(
            m.intersect(&ray, 0.0, tmax),
            all.intersect(&ray, 0.0, tmax),
            "ray {k}"
        );
        let step = Step::World(0.05);
        assert_eq!(
            m.intersect_step(&ray, 0.0, tmax, step),
            all.intersect_step(&ray, 0.0, tmax, step)
        );
        let tau = m.tau(&ray, 0.0, tmax, 0.07, 0.3);
        assert_eq!(
            bits(tau),
            bits(all.tau(&ray, 0.0, tmax, 0.07, 0.3)),
            "τ of ray {k}"
        );
        crossed += (tau.x > 0.0) as u32;
        let Some((t0, t1)) = all.intersect(&ray, 0.0, tmax) else {
            continue;
        };
        let (mut mr, mut ar) = (MediumRay::new(&m, &ray), MediumRay::new(&all, &ray));
        let t1 = t1.min(t0 + 30.0);
        let mut t = t0;
        while t < t1 {
            let p = ray.at(t);
            assert_eq!(bits(m.sigma_t(p)), bits(all.sigma_t(p)));
            assert_eq!(bits(m.sigma_s(p)), bits(all.sigma_s(p)));
            assert_eq!(bits(m.lve(p)), bits(all.lve(p)));
            assert_eq!(m.phase(p, 0.3).to_bits(), all.phase(p, 0.3).to_bits());
            assert_eq!(m.next_nonempty(&ray, t, t1), all.next_nonempty(&ray, t, t1));
            let (a, b) = (mr.sample(t, p, true), ar.sample(t, p, true));
            assert_eq!(
                (bits(a.0), bits(a.1)),
                (bits(b.0), bits(b.1)),
                "ray {k} at {t}"
            );
            assert_eq!(bits(mr.lve(t, p)), bits(ar.lve(t, p)));
            assert_eq!(
                bits(mr.tau_closed(t, t + 0.1)),
                bits(ar.tau_closed(t, t + 0.1))
            );
            assert_eq!(mr.next_nonempty(t, t1), ar.next_nonempty(t, t1));
            t += 0.05;
        }
        let n = all
            .regions
            .iter()
            .filter(|r| r.intersect(&ray, 0.0, tmax).is_some());
        // More than a `MediumRay` keeps: its per-call path.
        many += (n.count() > 8) as u32;
    }
    assert!(crossed > 150 && many > 10, "{crossed} {many}");
}
