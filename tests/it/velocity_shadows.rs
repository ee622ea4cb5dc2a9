//! Shadow rays through a velocity field with its flow at nodes
//! (docs/dev/conventions.md#velocity, `integrator/single/flow.rs`): where
//! the prepare-time probe keeps them, they match exact advected shadow
//! rays within the probe's bound (a turning and drifting flow, a uniform
//! one); a flow that bends too much between nodes keeps exact shadows.

use glam::{Affine3A, Vec3, Vec3A};
use murk::integrator::shadow_cache::TOLERANCE;
use murk::integrator::single::flow::{choose_shadow_nodes, describe_shadows, FlowShadows};
use murk::light::Light;
use murk::math::{exp3, luminance, Ray};
use murk::volume::flow_nodes::ShadowNodes;
use murk::volume::Step;
use murk::volume::{
    Density, Instant, Medium, Region, Shutter, SparseGrid, SparseVec3Grid, Velocity,
};
use murk::Rgb;

use crate::support::{trial, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(flow_at_nodes_matches_exact_advected_shadows_within_the_probe_bound),
        trial!(a_uniform_flow_at_nodes_stays_within_the_probe_bound),
        trial!(a_flow_that_bends_between_nodes_keeps_exact_shadows),
    ]
}

const N: i32 = 32;
/// ±½ frame at 24 fps.
const SHUTTER: Shutter = Shutter {
    open: -0.5,
    close: 0.5,
    fps: 24.0,
};

/// A soft blob over haze on an N³ grid of [−1, 1]³ (voxel 2/N), with the
/// velocity `v(p)` at the same voxels.
fn cloud(v: impl Fn(Vec3A) -> Vec3A) -> Medium {
    let s = 2.0 / N as f32;
    let to_world = Affine3A::from_translation(Vec3::splat(-1.0 + 0.5 * s))
        * Affine3A::from_scale(Vec3::splat(s));
    let centre = |i: i32, j: i32, k: i32| {
        to_world.transform_point3a(Vec3A::new(i as f32, j as f32, k as f32))
    };
    let all = || (0..N).flat_map(|i| (0..N).flat_map(move |j| (0..N).map(move |k| [i, j, k])));
    let grid = SparseGrid::from_voxels(
        all().map(|[i, j, k]| {
            let p = centre(i, j, k);
            let r2 = (p / Vec3A::new(0.7, 0.5, 0.6)).length_squared();
            ([i, j, k], 0.01 + (1.5 * (1.0 - r2)).clamp(0.0, 1.0))
        }),
        to_world,
    );
    let vel = SparseVec3Grid::from_voxels(
        all().map(|[i, j, k]| ([i, j, k], v(centre(i, j, k)).to_array())),
        to_world,
    );
    let mut r = Region::homogeneous(
        grid.default_extent(),
        Rgb::splat(1.0),
        Rgb::splat(5.0),
        Rgb::ZERO,
    );
    r.density = Density::Sparse(grid);
    r.motion.velocity = Some(Velocity::new(vel, 1.0, "vel".into()));
    Medium::over(vec![r], Some(SHUTTER))
}

fn sun() -> Vec<Light> {
    vec![Light::Distant {
        direction: Vec3A::new(-1.0, -1.0, 1.0).normalize(),
        l: Rgb::splat(3.0),
    }]
}

/// (exact, at nodes `voxels` apart) transmittance towards the sun from
/// `n` points of the blob at times across the shutter, four offsets each.
fn pairs(m: &Medium, n: usize, voxels: f32) -> Vec<(f32, f32)> {
    let wi = Vec3A::new(1.0, 1.0, -1.0).normalize();
    (0..n)
        .map(|i| {
            let f = |a: f64| ((i as f64 + 0.5) * a).fract() as f32;
            let p = (Vec3A::new(f(0.618_034), f(0.754_878), f(0.569_840)) - 0.5)
                * Vec3A::new(1.2, 0.8, 1.0);
            let at = Instant::new(
                SHUTTER.open + (SHUTTER.close - SHUTTER.open) * f(0.414_214),
                SHUTTER.fps,
            );
            let ray = Ray::new(p, wi);
            let tr = |nodes: Option<f32>| {
                (0..4)
                    .map(|j| {
                        let u = (j as f32 + 0.5) / 4.0;
                        let tau = m.tau_nodes(
                            &ray,
                            at,
                            (0.0, f32::INFINITY),
                            Step::Voxels(2.0),
                            u,
                            nodes.map(ShadowNodes::apart),
                        );
                        luminance(exp3(-tau))
                    })
                    .sum::<f32>()
                    / 4.0
            };
            (tr(None), tr(Some(voxels)))
        })
        .collect()
}

/// RMS of the differences over the mean exact transmittance.
fn relative_rms(p: &[(f32, f32)]) -> f32 {
    let n = p.len() as f32;
    let e2 = p.iter().map(|(a, b)| (a - b).powi(2)).sum::<f32>() / n;
    let mean = p.iter().map(|(a, _)| a).sum::<f32>() / n;
    e2.sqrt() / mean
}

fn flow_at_nodes_matches_exact_advected_shadows_within_the_probe_bound() {
    // A turn about y and a drift along x (the benchmark's flow), 6 units/s
    // at the edge: lookups move up to an eighth of a unit, 2 voxels.
    let m = cloud(|p| Vec3A::new(3.0 * (1.0 + p.z), 0.0, -3.0 * p.x));
    let chosen = choose_shadow_nodes(&m, &sun(), Step::Voxels(2.0), SHUTTER);
    let FlowShadows::Linear { err, voxels } = chosen else {
        panic!("the probe kept exact shadows: {chosen:?}");
    };
    assert!(err <= TOLERANCE);
    let p = pairs(&m, 400, voxels);
    let rms = relative_rms(&p);
    // The points here are not the probe's: allow twice its bound.
    assert!(rms <= 2.0 * TOLERANCE, "rms {rms} (probe {err})");
    // And the blur is there: the same rays of the still blob differ more.
    let still = cloud(|_| Vec3A::ZERO);
    let moved: Vec<(f32, f32)> = pairs(&still, 400, voxels)
        .iter()
        .zip(&p)
        .map(|(s, b)| (b.0, s.0))
        .collect();
    assert!(
        relative_rms(&moved) > 5.0 * rms,
        "{} vs {rms}",
        relative_rms(&moved)
    );
}

fn a_uniform_flow_at_nodes_stays_within_the_probe_bound() {
    // The shift at every node is the shift at every sample (past the
    // velocity grid's last voxel centres, where it falls to zero within a
    // voxel, lookups are exact): the probe keeps the nodes, and they stay
    // within its bound.
    let m = cloud(|_| Vec3A::new(4.0, 0.0, -2.0));
    let chosen = choose_shadow_nodes(&m, &sun(), Step::Voxels(2.0), SHUTTER);
    let FlowShadows::Linear { voxels, .. } = chosen else {
        panic!("the probe kept exact shadows: {chosen:?}");
    };
    let rms = relative_rms(&pairs(&m, 200, voxels));
    assert!(rms <= TOLERANCE, "rms {rms}");
}

fn a_flow_that_bends_between_nodes_keeps_exact_shadows() {
    // A velocity that changes sign every two voxels: nodes a brick apart
    // miss it, and the probe says so.
    let m = cloud(|p| Vec3A::new(40.0 * (p.y * std::f32::consts::PI * 8.0).sin(), 0.0, 0.0));
    let chosen = choose_shadow_nodes(&m, &sun(), Step::Voxels(2.0), SHUTTER);
    assert!(
        matches!(chosen, FlowShadows::Exact { err } if err > TOLERANCE),
        "{chosen:?}"
    );
    assert!(!describe_shadows(&chosen).is_empty());
}
