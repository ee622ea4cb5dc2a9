//! Direct lighting of Lambertian surfaces (pbrt-v2's DirectLightingIntegrator:
//! every light sampled once, area lights at one point by their density),
//! with shadows through surfaces and volumes.

use std::f32::consts::FRAC_1_PI;

use glam::Vec3A;

use super::single::{light_transmittance_at, linked_transmittance};
use crate::accel::Hit;
use crate::light::LightSample;
use crate::math::Ray;
use crate::sampler::Sampler;
use crate::volume::{Instant, Step};
use crate::world::World;
use crate::Rgb;

/// Outgoing radiance of a Lambertian surface of `albedo` at `hit` in
/// `world`, seen along `wo_dir` (the camera ray's direction):
/// Σ (ρ/π)·Li·|cos θi|·Tr, each light's term also given to
/// `per_light(j, L)` (light groups), and the shadow rays traced; `at`:
/// the camera sample's time (shadows of moving volumes and meshes).
#[inline]
pub fn lambertian(
    world: &World,
    (hit, at): (&Hit, Instant),
    wo_dir: Vec3A,
    albedo: Rgb,
    shadow_step: Step,
    s: &Sampler,
    mut per_light: impl FnMut(usize, Rgb),
) -> (Rgb, u32) {
    let occluded = |r: &Ray, t: f32| world.accel.occluded_at(r, t, at.frames);
    // Shade the side the camera sees.
    let n = if hit.ng.dot(wo_dir) > 0.0 {
        -hit.ng
    } else {
        hit.ng
    };
    let ns = if hit.ns.dot(n) < 0.0 { -hit.ns } else { hit.ns };
    let mut l = Rgb::ZERO;
    let mut rays = 0;
    let links = &world.links;
    for (j, light) in world.lights.iter().enumerate() {
        // Unlinked: no sample, no shadow ray.
        if !links.lights_surface(j, hit.mesh) {
            continue;
        }
        let light = &light.at(at.frames);
        let (ls, inv_pdf) = match light {
            _ if light.is_sampled() => {
                let u = s.get_2d(crate::sampler::dim::SURFACE_AREA + 2 * j as u64);
                let ls = light.sample(hit.p, u);
                let one = LightSample {
                    wi: ls.wi,
                    li: ls.li,
                    dist: ls.dist,
                };
                (one, if ls.pdf > 0.0 { 1.0 / ls.pdf } else { 0.0 })
            }
            _ => (light.sample_li(hit.p), 1.0),
        };
        let cos = ns.dot(ls.wi);
        // Light below the geometric surface cannot reach this side.
        if cos <= 0.0 || n.dot(ls.wi) <= 0.0 || ls.li == Rgb::ZERO {
            continue;
        }
        let u = s.get(crate::sampler::dim::SURFACE + j as u64);
        let tr = if links.is_plain(j) {
            light_transmittance_at(&world.medium, &occluded, (hit.p, at), &ls, shadow_step, u)
        } else {
            linked_transmittance(world, j, (hit.p, at), &ls, shadow_step, u)
        };
        rays += 1;
        let lj = albedo * FRAC_1_PI * ls.li * (cos * inv_pdf) * tr;
        per_light(j, lj);
        l += lj;
    }
    (l, rays)
}
