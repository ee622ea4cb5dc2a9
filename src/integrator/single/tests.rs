//! The grey march (`grey::march`) against the general march with
//! `SingleScatter`: the same result to rounding for every ray, and the
//! cases it refuses.

use super::*;
use crate::phase::PhaseFunction;

/// A smooth blob with a wobble on a dense 24³ grid over [−1, 1]³ with
/// (σa, σs) = `scale`·(1, 3), HG g = 0.4, under `light`.
fn blob(scale: f32, light: Light) -> (Medium, Vec<Light>) {
    let mut r =
        crate::integrator::test_blob(24, 0.85, 0.15, Rgb::splat(scale), Rgb::splat(3.0 * scale));
    r.phase = PhaseFunction::HenyeyGreenstein { g: 0.4 };
    (Medium::new(vec![r]), vec![light])
}

fn point() -> Light {
    Light::Point {
        position: Vec3A::new(2.0, 2.5, -1.5),
        i: Rgb::new(10.0, 8.0, 6.0),
    }
}

/// The general march, as `integrate` made it before the grey march.
fn general<O: Fn(&Ray, f32) -> bool>(
    medium: &Medium,
    lights: &[Light],
    cache: Option<&ShadowCache>,
    occluded: O,
    ray: &Ray,
    s: &Sampler,
) -> VolumeResult {
    let mut src = SingleScatter::new(medium, lights, 0.05, cache, occluded);
    march(
        medium,
        (ray, crate::volume::Instant::FRAME),
        f32::INFINITY,
        0.03,
        s,
        &mut src,
    )
}

/// Every ray of a fan through the blob, at several samples each: tr and
/// scatter to 1e-5 and the counters exactly (light, dense and
/// roulette-deep media; a surface shadowing half the blob; point and
/// distant lights).
#[test]
fn grey_march_matches_the_general_march() {
    let distant = Light::Distant {
        direction: Vec3A::new(0.3, -1.0, 0.2).normalize(),
        l: Rgb::new(1.0, 0.9, 0.7),
    };
    let mut rays = 0;
    let mut deep = 0;
    let mut worst = 0.0f32;
    for (scale, light, fill, colour) in [
        (1.0, point(), false, None),
        (6.0, point(), false, None),
        (2.0, distant.clone(), false, None),
        (2.0, distant.clone(), true, None),
        // Coloured: a red-absorbing smoke, dense enough for roulette, and
        // a blue-scattering one under two lights.
        (
            4.0,
            point(),
            false,
            Some((Rgb::new(3.0, 1.0, 0.5), Rgb::ONE)),
        ),
        (
            1.5,
            distant,
            true,
            Some((Rgb::ONE, Rgb::new(0.5, 1.0, 2.0))),
        ),
    ] {
        let (mut medium, mut lights) = blob(scale, light);
        if fill {
            // Two delta lights: a step picks one, uniformly.
            lights.push(point());
        }
        if let Some((a, s)) = colour {
            let mut r = medium.regions[0].region.clone();
            (r.sigma_a, r.sigma_s) = (r.sigma_a * a, r.sigma_s * s);
            medium = Medium::new(vec![r]);
        }
        let cache = ShadowCache::build(&medium, &lights, 0.05).unwrap();
        let g = grey::GreyScene::new(&medium, &lights, Some(&cache)).expect("a grey scene");
        // A plane at x = 0.2 blocks shadow rays that cross it.
        let wall = |r: &Ray, t: f32| {
            let tx = (0.2 - r.o.x) / r.d.x;
            tx > 0.0 && tx < t
        };
        for iy in 0..9 {
            for ix in 0..9 {
                let o = Vec3A::new(-0.9 + 0.2 * ix as f32, -0.9 + 0.2 * iy as f32, -3.0);
                let ray = Ray::new(o, (Vec3A::new(0.1, 0.05, 1.0)).normalize());
                for k in 0..3 {
                    let s = Sampler::new(7, ix, iy, k);
                    let want = general(&medium, &lights, Some(&cache), wall, &ray, &s);
                    let got = grey::march(&g, &wall, &ray, f32::INFINITY, 0.03, 0.05, &s);
                    // Relative to the largest channel (rounding, scaled).
                    let rel = |a: Rgb, b: Rgb| {
                        (a - b).abs().max_element() / b.abs().max_element().max(1e-30)
                    };
                    let (et, es) = (rel(got.tr, want.tr), rel(got.scatter, want.scatter));
                    assert!(et <= 1e-5, "tr {ix} {iy} {k}: {} vs {}", got.tr, want.tr);
                    assert!(
                        es <= 1e-5,
                        "scatter {ix} {iy} {k}: {} vs {}",
                        got.scatter,
                        want.scatter
                    );
                    worst = worst.max(et).max(es);
                    assert_eq!(got.emission, want.emission);
                    assert_eq!((got.steps, got.shadow_rays), (want.steps, want.shadow_rays));
                    rays += 1;
                    deep += (want.tr == Rgb::ZERO) as u32;
                }
            }
        }
    }
    assert_eq!(rays, 6 * 81 * 3);
    // Roulette ended some rays (the dense blob), so that path was compared.
    assert!(deep > 10, "{deep}");
    // The sums round differently, so some ray differs, by rounding.
    assert!(worst > 0.0, "{worst}");
}

/// Emission or no cache take the general march; coloured media and two
/// delta lights take the grey march, and packets.
#[test]
fn grey_march_refuses_what_it_does_not_handle() {
    let (medium, lights) = blob(1.0, point());
    let cache = ShadowCache::build(&medium, &lights, 0.05).unwrap();
    assert!(grey::GreyScene::new(&medium, &lights, Some(&cache)).is_some());
    assert!(grey::GreyScene::new(&medium, &lights, None).is_none());
    let two = [point(), point()];
    let g = grey::GreyScene::new(&medium, &two, Some(&cache)).expect("delta lights");
    assert!(packet::grid(&g).is_some(), "packets march two lights");
    let mut r = medium.regions[0].region.clone();
    r.sigma_a = Rgb::new(1.0, 2.0, 3.0);
    let coloured = Medium::new(vec![r]);
    let g = grey::GreyScene::new(&coloured, &lights, Some(&cache)).expect("coloured");
    assert!(packet::grid(&g).is_some(), "packets march coloured media");
    let mut r = medium.regions[0].region.clone();
    r.emission = crate::volume::Emission::Density { le: Rgb::ONE };
    let glowing = Medium::new(vec![r]);
    assert!(grey::GreyScene::new(&glowing, &lights, Some(&cache)).is_none());
}

/// `blob` with its density in a sparse grid (the packets' grid), voxel
/// centres where the dense grid has them.
fn sparse_blob(scale: f32, light: Light, phase: PhaseFunction) -> (Medium, Vec<Light>) {
    use crate::volume::{sparse::SparseGrid, Density};
    let n = 24;
    let mut r =
        crate::integrator::test_blob(n, 0.85, 0.15, Rgb::splat(scale), Rgb::splat(3.0 * scale));
    let Density::Dense(d) = &r.density else {
        unreachable!("test_blob is dense")
    };
    // x fastest, as `from_dense` reads it.
    let data = d.data.clone();
    let h = 2.0 / n as f32;
    let xf = glam::Affine3A::from_scale_rotation_translation(
        glam::Vec3::splat(h),
        glam::Quat::IDENTITY,
        glam::Vec3::splat(-1.0 + 0.5 * h),
    );
    r.density = Density::Sparse(SparseGrid::from_dense([n; 3], &data, [0; 3], xf).unwrap());
    r.phase = phase;
    (Medium::new(vec![r]), vec![light])
}

/// Packets of up to eight rays (`packet::march`) against the grey march
/// ray by ray: every lane's result bit for bit, for pixel-like bundles
/// through thin and roulette-deep media, part packets, lanes that miss the
/// medium, and the lane-by-lane light and phase paths; over the sparse and
/// the dense grid, with and without a wall shadowing part of the blob;
/// under one light (the lattice's shared slots) and under a point and a
/// distant light, grey and coloured (each lane's own lookups).
#[test]
fn packets_give_the_grey_marchs_bits() {
    let distant = Light::Distant {
        direction: Vec3A::new(0.3, -1.0, 0.2).normalize(),
        l: Rgb::new(1.0, 0.9, 0.7),
    };
    let spot = Light::Spot {
        position: Vec3A::new(-1.5, 2.5, -1.0),
        axis: Vec3A::new(0.5, -1.0, 0.4).normalize(),
        i: Rgb::new(20.0, 18.0, 15.0),
        cos_total: 0.8,
        cos_falloff_start: 0.9,
    };
    let hg = PhaseFunction::HenyeyGreenstein { g: 0.4 };
    // A plane at x = 0.2 blocks shadow rays that cross it.
    let wall = |r: &Ray, t: f32| {
        let tx = (0.2 - r.o.x) / r.d.x;
        tx > 0.0 && tx < t
    };
    let (red, blue) = (
        Some((Rgb::new(3.0, 1.0, 0.5), Rgb::ONE)),
        Some((Rgb::ONE, Rgb::new(0.5, 1.0, 2.0))),
    );
    let (mut lanes, mut deep, mut missed, mut dense_lanes, mut walled) = (0, 0, 0, 0, 0);
    let (mut two_lights, mut coloured) = (0, 0);
    // (σ scale, light, phase, a distant fill light, colours (σa, σs)).
    for (k, (scale, light, phase, fill, colour)) in [
        (1.0, point(), hg, false, None),
        (6.0, point(), hg, false, None),
        (2.0, spot.clone(), PhaseFunction::Isotropic, false, None),
        (1.0, point(), hg, false, None),
        (6.0, point(), hg, false, None),
        (2.0, spot.clone(), PhaseFunction::Isotropic, false, None),
        (1.0, point(), hg, true, None),
        (6.0, point(), hg, true, red),
        (2.0, spot, PhaseFunction::Isotropic, true, blue),
        (4.0, point(), hg, false, red),
        (6.0, point(), hg, true, None),
        (1.5, distant.clone(), hg, true, blue),
    ]
    .into_iter()
    .enumerate()
    {
        // Three over the sparse grid, three over the dense one, by turns;
        // a wall in the second of each three.
        let (mut medium, mut lights) = match k / 3 % 2 == 0 {
            true => sparse_blob(scale, light, phase),
            false => {
                let (m, l) = blob(scale, light);
                let mut r = m.regions[0].region.clone();
                r.phase = phase;
                (Medium::new(vec![r]), l)
            }
        };
        if fill {
            lights.push(distant.clone());
        }
        if let Some((a, s)) = colour {
            let mut r = medium.regions[0].region.clone();
            (r.sigma_a, r.sigma_s) = (r.sigma_a * a, r.sigma_s * s);
            medium = Medium::new(vec![r]);
        }
        let any = k % 3 == 1;
        let cache = ShadowCache::build(&medium, &lights, 0.05).unwrap();
        let g = grey::GreyScene::new(&medium, &lights, Some(&cache)).expect("a grey scene");
        let grid = packet::grid(&g).expect("a grid packets march");
        assert!(
            cache.first_lattice(0).is_some(),
            "lanes share the lattice's slots, or look it up lane by lane"
        );
        assert_eq!(matches!(grid, packet::Grid::Dense(_)), k / 3 % 2 == 1);
        assert_eq!(g.coloured, colour.is_some());
        let occluded = |r: &Ray, t: f32| any && wall(r, t);
        let surfaces = packet::Surfaces {
            occluded: &occluded,
            any,
        };
        // One scratch for all the pixels, as a render's tile reuses it.
        let mut scratch = packet::Scratch::default();
        for iy in 0..7 {
            for ix in 0..7 {
                // A pixel's rays: jittered origins within a small footprint;
                // the first bundle's rays spread past the blob's side.
                let spread = if ix == 0 && iy == 0 { 1.5 } else { 0.01 };
                let m = [8, 5, 1][(ix + iy) % 3];
                let rays: Vec<Ray> = (0..m)
                    .map(|j| {
                        let (jx, jy) = ((j % 3) as f32 - 1.0, (j / 3) as f32 - 1.0);
                        let o = Vec3A::new(
                            -0.9 + 0.3 * ix as f32 + spread * jx,
                            -0.9 + 0.3 * iy as f32 + spread * jy,
                            -3.0,
                        );
                        Ray::new(o, Vec3A::new(0.1, 0.05, 1.0).normalize())
                    })
                    .collect();
                let samplers: Vec<Sampler> = (0..m as u32)
                    .map(|j| Sampler::new(3, ix as u32, iy as u32, j))
                    .collect();
                let tmax = vec![f32::INFINITY; m];
                let mut got = vec![VolumeResult::VACUUM; m];
                packet::march(
                    &g,
                    grid,
                    surfaces,
                    &rays,
                    &tmax,
                    (0.03, 0.05),
                    &samplers,
                    &mut got,
                    &mut scratch,
                );
                for l in 0..m {
                    let want = grey::march(
                        &g,
                        &occluded,
                        &rays[l],
                        f32::INFINITY,
                        0.03,
                        0.05,
                        &samplers[l],
                    );
                    let bits = |v: &VolumeResult| {
                        (
                            v.tr.to_array(),
                            v.scatter.to_array(),
                            v.steps,
                            v.shadow_rays,
                        )
                    };
                    if cfg!(target_feature = "fma") {
                        assert_eq!(
                            bits(&got[l]),
                            bits(&want),
                            "lane {l} of ({ix}, {iy}), scale {scale}"
                        );
                    } else {
                        // Unfused mul_add rounds the lanes' exp differently.
                        let rel = (got[l].scatter - want.scatter).abs().max_element()
                            / want.scatter.abs().max_element().max(1e-30);
                        assert!(rel <= 1e-5, "lane {l} of ({ix}, {iy}): {rel}");
                    }
                    assert_eq!(got[l].emission, want.emission);
                    lanes += 1;
                    deep += (want.tr == Rgb::ZERO) as u32;
                    missed += (want.steps == 0) as u32;
                    dense_lanes += (k / 3 % 2 == 1) as u32;
                    two_lights += fill as u32;
                    coloured += colour.is_some() as u32;
                    if any {
                        // Lanes the wall shadowed in part: occlusion was compared.
                        let open = |_: &Ray, _: f32| false;
                        let s = &samplers[l];
                        let lit = grey::march(&g, &open, &rays[l], f32::INFINITY, 0.03, 0.05, s);
                        walled += (lit.scatter != want.scatter) as u32;
                    }
                }
            }
        }
    }
    assert!(
        lanes > 1000 && dense_lanes > 500,
        "{lanes}, {dense_lanes} dense"
    );
    assert!(walled > 50, "the wall shadowed {walled} lanes");
    assert!(
        two_lights > 500 && coloured > 500,
        "{two_lights} under two lights, {coloured} coloured"
    );
    assert!(deep > 10, "roulette ended {deep} lanes");
    assert!(missed > 0, "{missed} lanes missed the blob");
}

/// 27 turned, overlapping blobs (more than `MediumRay` keeps along some
/// rays) under a point and a distant light: the general march gives the
/// same bits through the region BVH as looping over every region (exact
/// shadows; the cache's marches are `Medium::tau`, tested in `volume`).
#[test]
fn many_regions_render_the_same_bits_through_the_region_bvh() {
    let mut regions = Vec::new();
    for i in 0..27 {
        let mut r = crate::integrator::test_blob(12, 0.85, 0.15, Rgb::splat(0.8), Rgb::splat(2.0));
        r.phase = PhaseFunction::HenyeyGreenstein {
            g: 0.1 * (i % 5) as f32,
        };
        let (x, y, z) = ((i % 3) as f32, ((i / 3) % 3) as f32, (i / 9) as f32);
        let turn = glam::Quat::from_rotation_y(0.4 * i as f32);
        let at = glam::Vec3::new(1.6 * x, 1.6 * y, 1.6 * z) - 1.6;
        r.to_world = glam::Affine3A::from_rotation_translation(turn, at);
        regions.push(r);
    }
    let bvh = Medium::new(regions);
    assert!(bvh.has_bvh());
    let all = bvh.clone().brute_force();
    let distant = Light::Distant {
        direction: Vec3A::new(0.3, -1.0, 0.2).normalize(),
        l: Rgb::new(1.0, 0.9, 0.7),
    };
    let lights = vec![point(), distant];
    let no_surfaces = |_: &Ray, _: f32| false;
    let (mut lit, mut long) = (0, 0);
    for iy in 0..8 {
        for ix in 0..8 {
            let o = Vec3A::new(-2.6 + 0.7 * ix as f32, -2.6 + 0.7 * iy as f32, -6.0);
            let ray = Ray::new(o, Vec3A::new(0.15, 0.1, 1.0).normalize());
            for k in 0..2 {
                let s = Sampler::new(5, ix, iy, k);
                let want = general(&all, &lights, None, no_surfaces, &ray, &s);
                let got = general(&bvh, &lights, None, no_surfaces, &ray, &s);
                let bits = |v: &VolumeResult| {
                    (
                        v.tr.to_array(),
                        v.scatter.to_array(),
                        v.steps,
                        v.shadow_rays,
                    )
                };
                assert_eq!(bits(&got), bits(&want), "ray ({ix}, {iy}), sample {k}");
                lit += (want.scatter != Rgb::ZERO) as u32;
            }
            let crossed = all
                .regions
                .iter()
                .filter(|r| r.intersect(&ray, 0.0, 1e9).is_some());
            long += (crossed.count() > 8) as u32;
        }
    }
    assert!(lit > 60 && long > 0, "lit {lit}, long {long}");
}
