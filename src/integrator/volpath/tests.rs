//! Tracking against closed forms: free-flight distributions of exact,
//! superposed and grid regions, and unbiased chromatic ratio tracking.

use glam::{Affine3A, Vec3, Vec3A};

use super::tracking::*;
use crate::math::{Bounds3, Ray};
use crate::sampler::Sampler;
use crate::volume::{DenseGrid, Density, ExponentialDensity, Instant, Medium, Region};
use crate::Rgb;

fn unit_box() -> Bounds3 {
    Bounds3::new(Vec3A::splat(-1.0), Vec3A::splat(1.0))
}

fn exact() -> RegionTrack {
    RegionTrack {
        exact: true,
        grid: false,
        floor: 0.0,
        emits: false,
    }
}

fn exponential(sigma_t: Rgb) -> Region {
    let mut r = Region::homogeneous(unit_box(), sigma_t * 0.25, sigma_t * 0.75, Rgb::ZERO);
    r.density = Density::Exponential(ExponentialDensity {
        a: 1.5,
        b: 1.2,
        up: Vec3A::new(0.3, 1.0, -0.2).normalize(),
    });
    r.to_world = Affine3A::from_scale_rotation_translation(
        Vec3::new(1.5, 1.0, 0.8),
        glam::Quat::from_rotation_z(0.4),
        Vec3::ZERO,
    );
    r
}

fn lumpy_grid() -> Region {
    let n = 12;
    let mut data = Vec::new();
    for z in 0..n {
        for y in 0..n {
            for x in 0..n {
                let v = ((x * 7 + y * 3 + z * 5) % 11) as f32 / 10.0;
                data.push(if (x + y) % 5 == 0 { 0.0 } else { v });
            }
        }
    }
    let mut r = Region::homogeneous(
        unit_box(),
        Rgb::splat(0.5),
        Rgb::new(1.5, 2.5, 3.5),
        Rgb::ZERO,
    );
    r.density = Density::Dense(DenseGrid::new([n, n, n], data, "test").unwrap());
    r
}

fn grid_track() -> RegionTrack {
    RegionTrack {
        exact: false,
        grid: true,
        floor: 0.0,
        emits: false,
    }
}

/// First-collision distances of the hero channel follow
/// P(t* > t) = e^(−τ_h(t)): compare the empirical survival at a few
/// distances with the closed-form (or finely marched) optical depth.
fn check_free_flight(medium: &Medium, tracks: &[RegionTrack], ray: &Ray, hero: usize) {
    let n = 60_000;
    let probes = [0.5f32, 1.0, 1.5, 2.0, 2.5];
    let mut survive = [0u32; 5];
    let mut s = Sampler::for_domain(7, 3, hero as u64);
    for _ in 0..n {
        let mut tr = Tracker::new(medium, tracks, (ray, Instant::FRAME), 0.0, 6.0, hero, true);
        let t = loop {
            match tr.next(s.next_1d()) {
                Step::End { .. } => break f32::INFINITY,
                Step::Collision(c) => {
                    // A real collision with probability σt/σ̄ (hero).
                    let st = c.sigma_a[hero] + c.sigma_s[hero];
                    if s.next_1d() < st / c.sigma_maj[hero] {
                        break c.t;
                    }
                }
            }
        };
        for (k, &p) in probes.iter().enumerate() {
            survive[k] += (t > p) as u32;
        }
    }
    for (k, &p) in probes.iter().enumerate() {
        let tau = medium.tau(ray, 0.0, p, 1e-4, 0.5)[hero];
        let want = (-tau).exp();
        let got = survive[k] as f32 / n as f32;
        let sd = (want * (1.0 - want) / n as f32).sqrt();
        assert!(
            (got - want).abs() < 5.0 * sd + 1e-4,
            "t {p}: {got} vs {want}"
        );
    }
}

#[test]
fn exact_regions_sample_free_flights_in_closed_form() {
    let ray = Ray::new(
        Vec3A::new(0.1, -0.4, -2.0),
        Vec3A::new(0.05, 0.3, 1.0).normalize(),
    );
    let hom = Region::homogeneous(
        unit_box(),
        Rgb::new(0.2, 0.3, 0.1),
        Rgb::new(0.5, 0.9, 1.4),
        Rgb::ZERO,
    );
    for (m, tracks) in [
        (Medium::new(vec![hom.clone()]), vec![exact()]),
        (
            Medium::new(vec![exponential(Rgb::new(0.8, 1.6, 2.4))]),
            vec![exact()],
        ),
        // Overlapping: exact + exact + grid in one superposed process.
        (
            Medium::new(vec![hom, exponential(Rgb::splat(1.0)), lumpy_grid()]),
            vec![exact(), exact(), grid_track()],
        ),
    ] {
        for hero in 0..3 {
            check_free_flight(&m, &tracks, &ray, hero);
        }
    }
}

#[test]
fn free_flights_through_more_regions_than_the_tracker_holds_inline() {
    // 20 thin slabs side by side, 18 boxes overlapping 18 deep and a grid
    // over them all: the ray meets 39 regions, up to 20 at a point.
    let mut regions = Vec::new();
    let mut tracks = Vec::new();
    for i in 0..20 {
        let z0 = -1.5 + 0.1 * i as f32;
        let b = Bounds3::new(Vec3A::new(-1.0, -1.0, z0), Vec3A::new(1.0, 1.0, z0 + 0.1));
        let st = 0.3 + 0.05 * (i % 5) as f32;
        regions.push(Region::homogeneous(
            b,
            Rgb::splat(0.2 * st),
            Rgb::new(0.8, 0.6, 1.0) * st,
            Rgb::ZERO,
        ));
        tracks.push(exact());
    }
    for j in 0..18 {
        let b = Bounds3::new(
            Vec3A::new(-1.0, -1.0, 0.01 * j as f32),
            Vec3A::new(1.0, 1.0, 1.0),
        );
        regions.push(Region::homogeneous(
            b,
            Rgb::splat(0.01),
            Rgb::new(0.04, 0.05, 0.03),
            Rgb::ZERO,
        ));
        tracks.push(exact());
    }
    let mut g = lumpy_grid();
    g.sigma_a *= 0.2;
    g.sigma_s *= 0.2;
    regions.push(g);
    tracks.push(grid_track());
    let m = Medium::new(regions);
    assert!(m.has_bvh());
    let ray = Ray::new(
        Vec3A::new(0.1, -0.4, -2.0),
        Vec3A::new(0.05, 0.15, 1.0).normalize(),
    );
    for hero in 0..3 {
        check_free_flight(&m, &tracks, &ray, hero);
    }
}

#[test]
fn exact_regions_have_no_null_collisions() {
    let m = Medium::new(vec![exponential(Rgb::splat(2.0))]);
    let ray = Ray::new(Vec3A::new(0.0, -0.3, -2.0), Vec3A::Z);
    let mut s = Sampler::for_domain(1, 1, 1);
    for _ in 0..2000 {
        let mut tr = Tracker::new(&m, &[exact()], (&ray, Instant::FRAME), 0.0, 6.0, 1, true);
        while let Step::Collision(c) = tr.next(s.next_1d()) {
            assert!(c.sigma_n.max_element() < 1e-6, "{:?}", c.sigma_n);
            let st = c.sigma_a + c.sigma_s;
            assert!(((c.sigma_maj - st) / st).abs().max_element() < 1e-3);
        }
    }
}

#[test]
fn ratio_tracking_is_unbiased_per_channel() {
    // T = Π(σn/σ̄)·(T̄/T̄_h) × e^(−τ_exact), averaged over many trackings
    // and the three heroes with spectral MIS, is e^(−τ) per channel.
    let m = Medium::new(vec![lumpy_grid(), exponential(Rgb::new(0.3, 0.6, 0.9))]);
    let tracks = [grid_track(), exact()];
    let ray = Ray::new(
        Vec3A::new(-0.2, 0.1, -2.0),
        Vec3A::new(0.1, -0.05, 1.0).normalize(),
    );
    let want = crate::math::exp3(-m.tau(&ray, 0.0, 5.0, 1e-4, 0.5));
    let mut sum = Rgb::ZERO;
    let n = 30_000;
    let mut s = Sampler::for_domain(2, 9, 4);
    for i in 0..n {
        let h = i % 3;
        let mut tr = Tracker::new(&m, &tracks, (&ray, Instant::FRAME), 0.0, 5.0, h, false);
        let te = crate::math::exp3(-tr.exact_tau());
        let (mut t, mut r_l) = (te, Rgb::ONE);
        loop {
            match tr.next(s.next_1d()) {
                Step::End { t_maj_tracked, .. } => {
                    t *= t_maj_tracked / t_maj_tracked[h];
                    r_l *= t_maj_tracked / t_maj_tracked[h];
                    break;
                }
                Step::Collision(c) => {
                    let pdf = c.t_maj_tracked[h] * c.sigma_maj_tracked[h];
                    t *= c.t_maj_tracked * c.sigma_n / pdf;
                    r_l *= c.t_maj_tracked * c.sigma_maj_tracked / pdf;
                }
            }
        }
        sum += t / ((r_l.x + r_l.y + r_l.z) / 3.0);
    }
    let got = sum / n as f32;
    assert!(
        ((got - want) / want).abs().max_element() < 0.02,
        "{got} vs {want}"
    );
}
