//! The shadow cache against exact shadow rays, its memory, and its
//! k = 2 corner rule against the general one.

use super::*;
use crate::math::Ray;
use crate::sampler::Sampler;
use crate::volume::{Density, Region, SparseGrid};

/// A smooth blob on a dense 32³ grid over [−1, 1]³ with a wobble (σa
/// 0.5, σs 2.5): the scene the propagation and deep-map tests share.
pub(super) fn wobbly_blob() -> Medium {
    let r = crate::integrator::test_blob(32, 0.8, 0.05, Rgb::splat(0.5), Rgb::splat(2.5));
    Medium::new(vec![r])
}

/// A box [−1, 1]³ of σt = 1 (a dense 16³ grid of ones; σa 0.2, σs 0.8).
pub(super) fn ones_box() -> (Medium, Bounds3) {
    let ext = Bounds3::new(Vec3A::splat(-1.0), Vec3A::splat(1.0));
    let mut r = Region::homogeneous(ext, Rgb::splat(0.2), Rgb::splat(0.8), Rgb::ZERO);
    let n = 16;
    let ones = crate::volume::DenseGrid::new([n, n, n], vec![1.0; n * n * n], "t").unwrap();
    r.density = Density::Dense(ones);
    (Medium::new(vec![r]), ext)
}

/// The σs-weighted RMS of `cached(p)`'s transmittance against the exact
/// shadow ray's expectation (64 offsets at `step`) over the σs-weighted
/// mean of the latter, at 1000 points of [−1, 1]³ with σs > 0.
pub(super) fn rel_error(
    medium: &Medium,
    light: &Light,
    step: f32,
    cached: impl Fn(Vec3A) -> Rgb,
) -> f64 {
    let mut s = Sampler::for_domain(1, 2, 3);
    let (mut e2, mut w, mut tr, mut n) = (0.0f64, 0.0f64, 0.0f64, 0);
    while n < 1000 {
        let p = Vec3A::new(s.next_1d(), s.next_1d(), s.next_1d()) * 2.0 - Vec3A::ONE;
        let ss = medium.sigma_s(p).x as f64;
        if ss == 0.0 {
            continue;
        }
        let got = (-cached(p).x as f64).exp();
        let want = mean_tr(medium, light, p, step.into(), 64).x as f64;
        e2 += ss * (got - want).powi(2);
        tr += ss * want;
        w += ss;
        n += 1;
    }
    (e2 / w).sqrt() / (tr / w)
}

/// `f` run on a pool of `threads` threads.
pub(super) fn on_threads<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(f)
}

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
        let c = cell_of(i, d);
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
    let rel = rel_error(&medium, &lights[0], step, |p| {
        cache.tau(0, p).expect("points with density are cached")
    });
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

/// The delta lights the propagation and map tests sweep: a distant light off
/// every axis, one straight down, and a point light outside the volume
/// (`high`: above the box, so every ray leaves through its top face).
pub(super) fn sweep_lights(high: bool) -> [Light; 2] {
    if high {
        return [
            Light::Distant {
                direction: -Vec3A::Y,
                l: Rgb::ONE,
            },
            Light::Point {
                position: Vec3A::new(0.0, 12.0, 0.0),
                i: Rgb::splat(10.0),
            },
        ];
    }
    [
        Light::Distant {
            direction: Vec3A::new(-0.4, -1.0, 0.5).normalize(),
            l: Rgb::ONE,
        },
        Light::Point {
            position: Vec3A::new(2.0, 2.5, -1.5),
            i: Rgb::splat(10.0),
        },
    ]
}

/// Region 0's lattice of `medium` at `k`, its points' world positions
/// and (propagated, marched) τ towards `light`, both the exact
/// estimator's expectation; `jensen`: the propagated τ with its gap.
fn propagated_and_marched(
    medium: &Medium,
    light: &Light,
    k: i32,
    step: f32,
    jensen: bool,
) -> Vec<(Vec3A, f32, f32)> {
    let mut lat = Lattice::new(&medium.regions[0], 2).unwrap();
    lat.k = k;
    let none = |_, _| {};
    let progress = propagate::BuildProgress::new(&none);
    let step = Step::World(step);
    let mut tau = propagate::tau_points(&lat, medium, 0, light, step, 1, &progress);
    if jensen {
        tau = propagate::with_jensen(&lat, medium, step, 1, tau);
    }
    let marched = lat.march_points(medium, light, step, 1);
    let pts = lat.point_set();
    (0..tau.len())
        .map(|i| (pts.world(i), tau[i], marched[i]))
        .collect()
}

/// On a smooth blob the propagated τ is the per-point march's where the
/// medium scatters, towards a distant and a point light: the σs-weighted
/// RMS transmittance difference within 0.5 % of the mean transmittance
/// (measured 0.2–0.3 % at k = 4: the hops' interpolation error adds up
/// across the blob's own shadow edges).
#[test]
fn propagation_follows_the_per_point_march_on_a_smooth_blob() {
    let medium = wobbly_blob();
    for light in sweep_lights(false) {
        let (mut e2, mut w, mut tr) = (0.0f64, 0.0f64, 0.0f64);
        for (p, got, want) in propagated_and_marched(&medium, &light, 4, 0.1, true) {
            let ss = medium.sigma_s(p).x as f64;
            let (g, m) = ((-got).exp() as f64, (-want).exp() as f64);
            e2 += ss * (g - m).powi(2);
            tr += ss * m;
            w += ss;
        }
        let rel = (e2 / w).sqrt() / (tr / w);
        assert!(rel < 5e-3, "{light:?}: {rel}");
    }
}

/// In a homogeneous box (a dense grid of ones, σt = 1) lit from straight
/// above, the propagated integral is Beer's law, e^(−σt·d) with d the
/// distance to the top face towards the light, at every point inside
/// within σt·h / 8 = 0.0125 (h the 0.1 step: the error of the exact march
/// with 4 stratified offsets that points next to the hard faces take;
/// measured 0.009). τ is smooth inside: no exit-face edge to interpolate across.
#[test]
fn propagation_is_beers_law_in_a_homogeneous_box() {
    let (medium, ext) = ones_box();
    for light in sweep_lights(true) {
        let mut worst = 0.0f32;
        for (p, got, _) in propagated_and_marched(&medium, &light, 4, 0.1, false) {
            if !ext.inside(p) {
                continue;
            }
            let ls = light.sample_li(p);
            let (_, d) = ext.intersect(&Ray::new(p, ls.wi), 0.0, ls.dist).unwrap();
            worst = worst.max(((-got).exp() - (-d).exp()).abs());
        }
        assert!(worst < 0.0125, "{light:?}: {worst}");
    }
}

/// The propagated lattice is bit-identical on 1 and 2 threads.
#[test]
fn propagation_is_the_same_at_any_thread_count() {
    let medium = wobbly_blob();
    let run = |threads: usize| {
        on_threads(threads, || {
            sweep_lights(false).map(|l| {
                propagated_and_marched(&medium, &l, 4, 0.1, true)
                    .into_iter()
                    .map(|r| r.1.to_bits())
                    .collect::<Vec<u32>>()
            })
        })
    };
    assert_eq!(run(1), run(2));
}

/// `--stats` of a stage of many volumes: one line per light and kind of
/// outcome, its volumes as ranges and its figures as spans; a few volumes
/// keep a line each.
#[test]
fn describe_groups_many_volumes_by_light_and_outcome() {
    use budget::{describe, Outcome, Outcomes, RegionOutcome, Stop};
    let outcomes: Vec<RegionOutcome> = (0..20)
        .map(|i| RegionOutcome {
            region: i + (i >= 10) as usize,
            lights: vec![
                if i % 5 == 3 {
                    Outcome::Cached {
                        k: 4 + 4 * (i % 2) as i32,
                        err: 0.001,
                    }
                } else {
                    Outcome::NotWorthIt {
                        cost: 1e3 * (i + 1) as f64,
                        replaced: 10.0,
                    }
                },
                Outcome::MissedTarget {
                    k: 4,
                    err: 0.002,
                    stop: if i == 0 { Stop::Cap } else { Stop::Budget },
                },
            ],
        })
        .collect();
    let of = |regions: &[RegionOutcome]| Outcomes {
        maps: Vec::new(),
        regions: regions.to_vec(),
    };
    let lines = describe(&of(&outcomes));
    let want = [
        "shadow cache light[0], 16 volumes (volume[0–2, 4–7, 9, 11–13, 15–18, 20]): \
         exact shadows: not worth it (the coarsest cache costs about 1.00e3–2.00e4 shadow \
         rays' work, the render traces about 1.00e1 there)",
        "shadow cache light[0], 4 volumes (volume[3, 8, 14, 19]): cached, 4–8 per cell edge, \
         probed error 0.100 % (target 0.150 %)",
        "shadow cache light[1], 1 volume (volume[0]): exact shadows: missed its target \
         (probed error 0.200 % > 0.150 % at 4 per cell edge; a finer cache would pass the \
         memory cap)",
        "shadow cache light[1], 19 volumes (volume[1–9, 11–20]): exact shadows: missed its \
         target (probed error 0.200 % > 0.150 % at 4 per cell edge; a finer cache would not \
         pay)",
    ];
    assert_eq!(lines, want);
    // Within `DESCRIBE_LINES`, a line per volume and light as before.
    let few = describe(&of(&outcomes[..4]));
    assert_eq!(few.len(), 8);
    assert!(few[7].starts_with("shadow cache volume[3] light[1]: exact shadows: missed"));
}
