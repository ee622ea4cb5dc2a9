//! What a shadow cache must beat: the shadow rays a render would trace
//! without one, estimated before anything is built from a 16×16 grid of
//! camera rays through the majorant (no density is read): each ray's
//! non-empty march steps, times the film's pixels and samples. Roulette
//! and σs = 0 are ignored, so the estimate leans towards building.

use crate::camera::Camera;
use crate::scene::Scene;
use crate::volume::{Medium, MediumRay};

/// Probe rays per film axis.
const GRID: u32 = 16;

/// Shadow rays of `scene`'s render over `medium` without a cache: one per
/// non-empty camera step, over `film.width × film.height × film.spp`.
pub fn shadow_rays(scene: &Scene, medium: &Medium) -> f64 {
    let (w, h) = (scene.film.width, scene.film.height);
    let cam = Camera::new(&scene.camera, w, h);
    let step = scene.integrator.march_step();
    let mut steps = 0u64;
    for j in 0..GRID {
        for i in 0..GRID {
            let rx = (i as f32 + 0.5) / GRID as f32 * w as f32;
            let ry = (j as f32 + 0.5) / GRID as f32 * h as f32;
            let ray = cam.ray(rx, ry);
            let Some((t0, t1, dt)) = medium.intersect_step(&ray, 0.0, f32::INFINITY, step) else {
                continue;
            };
            let mut mray = MediumRay::new(medium, &ray);
            let n = ((t1 - t0) / dt).ceil().max(1.0) as u32;
            let dt = (t1 - t0) / n as f32;
            let mut next = mray.next_nonempty(t0, t1);
            for k in 0..n {
                let t = t0 + (k as f32 + 0.5) * dt;
                if t >= next {
                    steps += 1;
                    next = mray.next_nonempty(t, t1);
                }
            }
        }
    }
    let per_ray = steps as f64 / (GRID * GRID) as f64;
    per_ray * w as f64 * h as f64 * scene.film.spp as f64
}
