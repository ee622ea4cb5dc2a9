//! The shadow cache against exact shadow rays, its memory, and its
//! k = 2 corner rule against the general one.

use super::*;
use crate::sampler::Sampler;
use crate::volume::{Density, Region, SparseGrid};

/// A smooth blob on a dense 32³ grid over [−1, 1]³, lit by a point light.
fn blob() -> (Medium, Vec<Light>) {
    let r = crate::integrator::test_blob(32, 0.8, 0.0, Rgb::splat(1.0), Rgb::splat(3.0));
    let light = Light::Point {
        position: Vec3A::new(2.0, 2.5, -1.5),
        i: Rgb::splat(10.0),
    };
    (Medium::new(vec![r]), vec![light])
}

/// The k = 2 corner indices by bits are the general ones, in every
/// sub-cell of every occupied cell (interior and border alike).
#[test]
fn k2_corners_match_the_general_rule() {
    let (medium, _) = blob();
    let lat = Lattice::new(&medium.regions[0], 2).unwrap();
    let d = lat.dims;
    let mut checked = 0;
    for (i, _) in lat.occupied.iter().enumerate().filter(|(_, o)| **o) {
        let i = i as i32;
        let c = [i % d[0], i / d[0] % d[1], i / (d[0] * d[1])];
        let owner = ((c[2] * (d[1] + 1) + c[1]) * (d[0] + 1) + c[0]) as usize;
        for s in 0..8 {
            let l = [s & 1, s >> 1 & 1, s >> 2];
            assert_eq!(
                lat.corner_points_k2(owner, l),
                lat.corner_points(owner, l),
                "cell {c:?}, sub-cell {l:?}"
            );
            checked += 1;
        }
    }
    assert!(checked >= 8, "{checked}");
}

/// At random points with density, cached transmittance is the exact
/// shadow ray's expectation to well within the tolerance.
#[test]
fn cached_transmittance_follows_exact_shadow_rays() {
    let (medium, lights) = blob();
    let step = 0.1;
    let cache = ShadowCache::build(&medium, &lights, step).unwrap();
    let (k, probed) = cache.levels[0].unwrap();
    assert!(probed <= TOLERANCE, "k {k}: {probed}");
    let mut s = Sampler::for_domain(1, 2, 3);
    let (mut e2, mut w, mut tr, mut n) = (0.0f64, 0.0f64, 0.0f64, 0);
    while n < 1000 {
        let p = Vec3A::new(s.next_1d(), s.next_1d(), s.next_1d()) * 2.0 - Vec3A::ONE;
        let ss = medium.sigma_s(p).x as f64;
        if ss == 0.0 {
            continue;
        }
        let got = (-cache.tau(0, p).expect("points with density are cached").x as f64).exp();
        let want = mean_tr(&medium, &lights[0], p, step.into(), 64).x as f64;
        e2 += ss * (got - want).powi(2);
        tr += ss * want;
        w += ss;
        n += 1;
    }
    let rel = (e2 / w).sqrt() / (tr / w);
    assert!(rel < 2.0 * TOLERANCE as f64, "{rel}");
}

/// Two small blocks far apart: the lattice holds points near the blocks
/// only, and lookups elsewhere fall back to exact shadow rays.
#[test]
fn memory_follows_the_occupied_cells() {
    let mut v = Vec::new();
    for o in [0, 600] {
        for x in 0..4 {
            for y in 0..4 {
                for z in 0..4 {
                    v.push(([o + x, y, o + z], 1.0f32));
                }
            }
        }
    }
    let xf = glam::Affine3A::from_scale(glam::Vec3::splat(0.01));
    let g = SparseGrid::from_voxels(v, xf);
    let mut r = Region::homogeneous(g.world_bounds(), Rgb::ONE, Rgb::ONE, Rgb::ZERO);
    r.density = Density::Sparse(g);
    let medium = Medium::new(vec![r]);
    let lights = [Light::Distant {
        direction: -Vec3A::Y,
        l: Rgb::ONE,
    }];
    let cache = ShadowCache::build(&medium, &lights, 0.04).unwrap();
    // Each block's padded voxels touch at most 2³ majorant cells, whose
    // points live in at most 3³ owner cells, k³ each (the box: 76² cells).
    let (k, _) = cache.levels[0].unwrap();
    assert!(
        cache.points <= 2 * 27 * (k as usize).pow(3),
        "{}",
        cache.points
    );
    assert!(cache.tau(0, Vec3A::new(0.015, 0.015, 0.015)).is_some());
    assert!(cache.tau(0, Vec3A::new(3.0, 0.015, 3.0)).is_none());
}
