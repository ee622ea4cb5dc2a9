//! The light-aligned deep shadow map (`deep_map`) against Beer's law and
//! exact shadow rays, its probe's fallback, and its thread-count
//! independence.

use super::tests::{on_threads, ones_box, rel_error, sweep_lights, wobbly_blob};
use super::*;
use crate::math::Ray;
use crate::sampler::Sampler;
use crate::volume::{Density, Region};

/// In the homogeneous box, the map's τ at points inside (two voxels from
/// the faces) is Beer's law: σt times the distance to the top face
/// towards the light, within 2e-3 (the shadow step 0.01 makes the exact
/// march's Jensen gap, which the map stores, 4e-6).
#[test]
fn map_is_beers_law_in_a_homogeneous_box() {
    let (medium, ext) = ones_box();
    let mut s = Sampler::for_domain(3, 1, 4);
    for light in sweep_lights(true) {
        for spacing in [1.0, 0.5] {
            let map = map_search::build_at(&medium, &light, Step::World(0.01), spacing, 1)
                .expect("a map over the box");
            let mut worst = 0.0f32;
            for _ in 0..2000 {
                let p =
                    (Vec3A::new(s.next_1d(), s.next_1d(), s.next_1d()) * 2.0 - Vec3A::ONE) * 0.75;
                let ls = light.sample_li(p);
                let (_, d) = ext.intersect(&Ray::new(p, ls.wi), 0.0, ls.dist).unwrap();
                let tau = map.tau(p).expect("inside the map").x;
                worst = worst.max((tau - d).abs());
            }
            assert!(worst < 2e-3, "{light:?} at {spacing}: {worst}");
        }
    }
}

/// A smooth blob lit from off every axis and by a point light: each light
/// gets a map, and its transmittance is the exact shadow ray's
/// expectation within twice the tolerance at random points with density.
#[test]
fn maps_follow_exact_shadow_rays_on_a_smooth_blob() {
    let (medium, lights) = (wobbly_blob(), sweep_lights(false));
    let step = 0.1;
    let (cache, outcomes) = ShadowCache::build_mapped(&medium, &lights, step);
    let cache = cache.expect("a cache");
    for (l, o) in outcomes.regions[0].lights.iter().enumerate() {
        assert!(matches!(o, Outcome::Mapped { .. }), "light {l}: {o:?}");
    }
    for (l, light) in lights.iter().enumerate() {
        let rel = rel_error(&medium, light, step, |p| {
            cache.tau(l, p).expect("points with density are mapped")
        });
        assert!(rel < 2.0 * TOLERANCE as f64, "light {l}: {rel}");
    }
}

/// A hard-edged box of two voxels a side, lit obliquely: τ's kinks across
/// the lines (where the entry face changes) miss the target at every
/// spacing, so no map is kept and the light is left to the lattice.
#[test]
fn a_map_that_misses_its_target_is_not_kept() {
    let ext = Bounds3::new(Vec3A::splat(-1.0), Vec3A::splat(1.0));
    let mut r = Region::homogeneous(ext, Rgb::splat(0.5), Rgb::splat(2.5), Rgb::ZERO);
    let ones = crate::volume::DenseGrid::new([2, 2, 2], vec![1.0; 8], "t").unwrap();
    r.density = Density::Dense(ones);
    let medium = Medium::new(vec![r]);
    let light = Light::Distant {
        direction: Vec3A::new(-0.5, -1.0, 0.7).normalize(),
        l: Rgb::ONE,
    };
    let none = |_, _| {};
    let progress = propagate::BuildProgress::new(&none);
    let found = map_search::search(
        &medium,
        &light,
        Step::World(0.05),
        1,
        (f64::INFINITY, 1.0),
        budget::MAX_BYTES,
        &progress,
    );
    let map_search::Found::Missed(record) = found else {
        panic!("kept a map")
    };
    // The search ran to the finest spacing (a small grid starts there).
    let finest = map_search::SPACINGS[map_search::SPACINGS.len() - 1];
    assert_eq!(record.missed, Some(Stop::Finest));
    assert!(record.tried[record.n - 1].built && record.tried[record.n - 1].spacing == finest);
    assert!(record.tried[..record.n].iter().all(|t| t.err > TOLERANCE));
    let (_, outcomes) = ShadowCache::build_mapped(&medium, &[light], 0.05);
    assert!(!matches!(
        outcomes.regions[0].lights[0],
        Outcome::Mapped { .. }
    ));
}

/// The maps are bit-identical built on 1 and 2 threads.
#[test]
fn maps_are_the_same_at_any_thread_count() {
    let (medium, lights) = (wobbly_blob(), sweep_lights(false));
    let run = |threads: usize| {
        on_threads(threads, || {
            let cache = ShadowCache::build_mapped(&medium, &lights, 0.1).0.unwrap();
            let mut s = Sampler::for_domain(5, 6, 7);
            (0..4000)
                .map(|_| {
                    let p = Vec3A::new(s.next_1d(), s.next_1d(), s.next_1d()) * 2.0 - Vec3A::ONE;
                    [0, 1].map(|l| cache.tau(l, p).map(|t| t.x.to_bits()))
                })
                .collect::<Vec<_>>()
        })
    };
    let one = run(1);
    assert!(one.iter().filter(|t| t[0].is_some()).count() > 100);
    assert_eq!(one, run(2));
}

/// A lazily filled map answers the same bits whichever points are looked
/// up first and on however many threads: forwards on one thread, backwards
/// in parallel, and after every chunk was filled first; a few points fill
/// only part of it.
#[test]
fn lazy_fill_does_not_depend_on_the_lookup_order() {
    use rayon::prelude::*;
    let medium = wobbly_blob();
    let mut s = Sampler::for_domain(8, 9, 10);
    let points: Vec<Vec3A> = (0..3000)
        .map(|_| Vec3A::new(s.next_1d(), s.next_1d(), s.next_1d()) * 2.0 - Vec3A::ONE)
        .collect();
    for light in sweep_lights(false) {
        let map = || map_search::build_at(&medium, &light, Step::World(0.1), 0.5, 1).unwrap();
        let bits = |t: Option<Rgb>| t.map(|t| t.x.to_bits());
        let few = map();
        few.tau(points[0]);
        let (lines, samples) = few.filled();
        assert!(
            lines > 0 && samples < few.samples() / 4,
            "{lines} {samples}"
        );
        let first = map();
        let forwards: Vec<_> = points.iter().map(|&p| bits(first.tau(p))).collect();
        assert!(forwards.iter().filter(|t| t.is_some()).count() > 100);
        let second = map();
        let mut backwards: Vec<_> = on_threads(2, || {
            points
                .par_iter()
                .rev()
                .map(|&p| bits(second.tau(p)))
                .collect()
        });
        backwards.reverse();
        assert_eq!(forwards, backwards);
        let whole = map();
        whole.fill_whole();
        assert_eq!(whole.filled().1, whole.samples());
        let after: Vec<_> = points.iter().map(|&p| bits(whole.tau(p))).collect();
        assert_eq!(forwards, after);
    }
}

/// Filled whole, every sample whose four near neighbour lines hold
/// samples at its depth stores the central second differences of their τ
/// (`differences`' straight path), bit for bit; the others hold a number.
#[test]
fn second_differences_are_central_where_the_near_lines_hold_samples() {
    use super::deep_map::{val, VALUES};
    let medium = wobbly_blob();
    for light in sweep_lights(false) {
        let map = map_search::build_at(&medium, &light, Step::World(0.1), 0.5, 1).unwrap();
        map.fill_whole();
        let line = |i: i32, j: i32| {
            let ok = i >= 0 && j >= 0 && i < map.nx && j < map.ny;
            ok.then(|| map.lines[(j * map.nx + i) as usize].l)
        };
        // τ of the line at (i, j) at depth m, where it holds a sample there.
        let tau = |i: i32, j: i32, m: i32| {
            let l = line(i, j)?;
            let k = m - l.m0;
            (k >= 0 && k < l.len as i32)
                .then(|| val(&map.values, (l.at as usize + k as usize) * VALUES))
        };
        let (mut central, mut other) = (0, 0);
        for j in 0..map.ny {
            for i in 0..map.nx {
                let l = line(i, j).unwrap();
                for k in 0..l.len as usize {
                    let (m, at) = (l.m0 + k as i32, (l.at as usize + k) * VALUES);
                    let (b, da, db) = (
                        val(&map.values, at),
                        val(&map.values, at + 2),
                        val(&map.values, at + 3),
                    );
                    let near = [
                        tau(i - 1, j, m),
                        tau(i + 1, j, m),
                        tau(i, j - 1, m),
                        tau(i, j + 1, m),
                    ];
                    if let [Some(a0), Some(a1), Some(b0), Some(b1)] = near {
                        assert_eq!(
                            da.to_bits(),
                            (a0 - 2.0 * b + a1).to_bits(),
                            "({i}, {j}) at {k}"
                        );
                        assert_eq!(
                            db.to_bits(),
                            (b0 - 2.0 * b + b1).to_bits(),
                            "({i}, {j}) at {k}"
                        );
                        central += 1;
                    } else {
                        assert!(da.is_finite() && db.is_finite());
                        other += 1;
                    }
                }
            }
        }
        assert!(central > 1000 && other > 0, "{central} {other}");
    }
}

/// `--stats`' lines for a mapped light: its search, then the region's
/// line; and for a light whose map missed, the fallback.
#[test]
fn describe_names_the_map_and_its_search() {
    let mut kept = MapSearch::default();
    kept.push(2.0, 0.00803, true);
    kept.push(1.0, 0.00201, false);
    kept.push(0.7, 0.00091, true);
    let mut missed = MapSearch::default();
    missed.push(2.0, 0.0301, true);
    missed.push(0.5, 0.0019, true);
    missed.missed = Some(Stop::Finest);
    let lines = budget::describe(&Outcomes {
        maps: vec![Some(kept), Some(missed), None],
        regions: vec![RegionOutcome {
            region: 0,
            lights: vec![
                Outcome::Mapped {
                    spacing: 0.7,
                    err: 0.00091,
                },
                Outcome::MissedTarget {
                    k: 4,
                    err: 0.002,
                    stop: Stop::Budget,
                },
                Outcome::NotDelta,
            ],
        }],
    });
    assert_eq!(
        lines,
        [
            "shadow cache light[0]: deep shadow map: 2.00 voxels probed 0.803 %, 1.00 skipped \
             (predicted 0.201 %), 0.70 voxels probed 0.091 % (target 0.150 %): kept, lines 0.70 \
             voxels apart",
            "shadow cache light[1]: deep shadow map: 2.00 voxels probed 3.010 %, 0.50 voxels \
             probed 0.190 % (target 0.150 %): missed its target (no finer spacing); fell back to \
             the world lattice",
            "shadow cache volume[0] light[0]: cached in a light-aligned deep shadow map, \
             lines 0.70 voxels apart, probed error 0.091 % (target 0.150 %)",
            "shadow cache volume[0] light[1]: exact shadows: missed its target (probed error \
             0.200 % > 0.150 % at 4 per cell edge; a finer cache would not pay)",
            "shadow cache volume[0] light[2]: exact shadows: not a delta light",
        ]
    );
}
