//! The dipole pre-pass (docs/references.md#the-lecture, "Preprocess"): Poisson-disk points on each
//! group's meshes, then the direct irradiance at every point from every
//! light, E = Σ Li·max(0, n·ωi)·Tr, shadowed by surfaces and volumes (an
//! environment light by Monte Carlo over its sampled directions)
//! (docs/references.md#the-lecture, "Compute irradiance values at sample points": direct lighting
//! only, as pbrt-v2).
//!
//! Determinism: points come from `poisson_points` (sequential darts keyed by
//! candidate index, order-independent area estimate); each point's shadow-ray
//! offsets are keyed by (seed, group, point index); the parallel loops are
//! indexed and collected in order, so nothing depends on threads or timing.

use std::time::Instant;

use rayon::prelude::*;

use super::octree::IrradiancePoint;
use super::poisson::{poisson_points, PoissonParams, SurfacePoint};
use super::{isosurface, surface_mesh, Group};
use crate::error::Result;
use crate::integrator::single::{light_transmittance, linked_transmittance};
use crate::light::LightSample;
use crate::math::Ray;
use crate::sampler::{mix64, Sampler};
use crate::scene::{Scene, TriangleMesh};
use crate::world::World;
use crate::Rgb;
use glam::Vec3A;

/// Sampler domain of the irradiance shadow rays (plus the group index).
const DOMAIN_IRRADIANCE: u64 = 0x6972_7261_6400_0000;

/// Directions per point for an environment light (its density importance
/// samples the map; the octree then averages over many points).
pub const ENV_SAMPLES: u64 = 16;
/// Sampler dimensions of the environment samples (past the delta lights').
const DIM_ENV: u64 = 1 << 20;

/// Area samples per point for the Voronoi areas. They are stratified over
/// the surface (`poisson_points`), so a window's summed area errs far
/// below the ~1/sqrt(64 × points) of independent samples; the
/// nearest-point search dominates the pre-pass, so 4× fewer samples is
/// ~4× faster than 256 (benches/README.md#level-sets-nanovdb-the-subsurface-pre-pass).
pub const AREA_SAMPLES: u32 = 64;

/// Timings and counts of one pre-pass (zero when loaded from a cache).
#[derive(Clone, Copy, Debug, Default)]
pub struct PrepassStats {
    pub points: usize,
    pub poisson_seconds: f64,
    pub irradiance_seconds: f64,
    pub octree_seconds: f64,
    pub shadow_rays: u64,
}

/// The seed of group `g`'s dart throwing: groups get unrelated streams.
pub fn group_seed(seed: u64, g: usize) -> u64 {
    mix64(seed ^ mix64(0x7373_7300 + g as u64))
}

/// Points and irradiance of every group, in group order.
pub fn run(
    scene: &Scene,
    world: &World,
    groups: &[Group],
    seed: u64,
) -> Result<(PrepassStats, Vec<Vec<IrradiancePoint>>)> {
    let mut stats = PrepassStats::default();
    let mut out = Vec::with_capacity(groups.len());
    for (gi, g) in groups.iter().enumerate() {
        if world.lights.is_empty() {
            // pbrt-v2 skips the pre-pass without lights: Mo is 0 everywhere.
            out.push(Vec::new());
            continue;
        }
        let t = Instant::now();
        let owned: Vec<_> = g.meshes.iter().map(|&i| surface_mesh(scene, i)).collect();
        let meshes: Vec<&TriangleMesh> = owned.iter().map(|m| m.as_ref()).collect();
        let params = PoissonParams {
            min_dist: g.min_dist,
            area_samples_per_point: AREA_SAMPLES,
            ..PoissonParams::default()
        };
        let mut pts = poisson_points(&meshes, &params, group_seed(seed, gi))?;
        onto_levelsets(scene, g, &mut pts);
        stats.poisson_seconds += t.elapsed().as_secs_f64();
        let t = Instant::now();
        let (lit, rays) = irradiance(
            world,
            &pts,
            &g.meshes,
            scene.integrator.shadow_step(),
            seed,
            gi,
        );
        stats.irradiance_seconds += t.elapsed().as_secs_f64();
        stats.shadow_rays += rays;
        stats.points += lit.len();
        out.push(lit);
    }
    Ok((stats, out))
}

/// Points of the group's level sets (sampled on their crossing's
/// triangles, `isosurface`) moved onto the trilinear crossing the render
/// intersects, lifted off it as a hit is: a point within half a voxel of a
/// member level set's crossing belongs to it (translucent surfaces of one
/// medium a voxel apart would be one surface anyway).
fn onto_levelsets(scene: &Scene, g: &Group, pts: &mut [SurfacePoint]) {
    let n = scene.meshes.len();
    let members: Vec<_> = g
        .meshes
        .iter()
        .filter_map(|&i| scene.levelsets.get((i as usize).checked_sub(n)?))
        .map(|l| &l.grid)
        .collect();
    if members.is_empty() {
        return;
    }
    pts.par_iter_mut().for_each(|sp| {
        for grid in &members {
            if grid.phi_world(sp.p).abs() < 0.5 * grid.voxel_size() {
                if let Some((p, normal)) = isosurface::onto_crossing(grid, sp.p) {
                    (sp.p, sp.n, sp.origin) = (p, normal, p);
                }
                return;
            }
        }
    });
}

/// Direct irradiance at each point from all of `world`'s lights linked to
/// the group's `members` (shadow rays marched by `step`), and the
/// number of shadow rays traced.
pub fn irradiance(
    world: &World,
    pts: &[SurfacePoint],
    members: &[u32],
    step: f32,
    seed: u64,
    group: usize,
) -> (Vec<IrradiancePoint>, u64) {
    let occluded = |r: &Ray, t: f32| world.accel.occluded(r, t);
    let links = &world.links;
    // Start shadow rays just off the surface: the accel ignores hits within
    // epsilon of the origin, the offset keeps grazing rays off neighbours.
    let lift = 2.0 * world.accel.epsilon();
    let res: Vec<(IrradiancePoint, u32)> = pts
        .par_iter()
        .enumerate()
        .map(|(i, sp)| {
            let s = Sampler::for_domain(seed, DOMAIN_IRRADIANCE + group as u64, i as u64);
            let p = sp.origin + sp.n * lift;
            let mut e = Rgb::ZERO;
            let mut rays = 0;
            // No camera sample, no time: the points are lit by the lights,
            // and shadowed by what moves, in their pose at the frame (t = 0,
            // a still render's pose; the translucent mesh itself is held there).
            for (j, light) in world.lights.iter().enumerate() {
                let light = light.frame();
                // A group's points are lit by the lights linked to any member.
                if !links.lights_any_surface(j, members) {
                    continue;
                }
                let tr_j = |p: Vec3A, ls: &LightSample, u: f32| {
                    if links.is_plain(j) {
                        light_transmittance(&world.medium, &occluded, p, ls, step, u)
                    } else {
                        linked_transmittance(
                            world,
                            j,
                            (p, crate::volume::Instant::FRAME),
                            ls,
                            step,
                            u,
                        )
                    }
                };
                if !light.is_delta() {
                    // An environment: ENV_SAMPLES directions by its own density.
                    for k in 0..ENV_SAMPLES {
                        let d = DIM_ENV + (j as u64 * ENV_SAMPLES + k) * 3;
                        let ls = light.sample(p, (s.get(d), s.get(d + 1)));
                        let cos = sp.n.dot(ls.wi);
                        if cos <= 0.0 || ls.li == Rgb::ZERO || !(ls.pdf > 0.0) {
                            continue;
                        }
                        let one = LightSample {
                            wi: ls.wi,
                            li: ls.li,
                            dist: ls.dist,
                        };
                        let tr = tr_j(p, &one, s.get(d + 2));
                        rays += 1;
                        e += ls.li * (cos / (ls.pdf * ENV_SAMPLES as f32)) * tr;
                    }
                    continue;
                }
                let ls = light.sample_li(p);
                let cos = sp.n.dot(ls.wi);
                if cos <= 0.0 || ls.li == Rgb::ZERO {
                    continue;
                }
                let tr = tr_j(p, &ls, s.get(j as u64));
                rays += 1;
                e += ls.li * cos * tr;
            }
            (
                IrradiancePoint {
                    p: sp.p,
                    n: sp.n,
                    e,
                    area: sp.area,
                },
                rays,
            )
        })
        .collect();
    let rays = res.iter().map(|r| r.1 as u64).sum();
    (res.into_iter().map(|r| r.0).collect(), rays)
}
