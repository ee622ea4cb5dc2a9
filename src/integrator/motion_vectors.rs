//! The `motion` AOV: a camera sample's screen-space motion vector, in
//! pixels per frame as Nuke's VectorBlur reads it
//! (docs/user/motion-blur.md#motion-vectors).
//!
//! A volume has no one depth, so its vector is the opacity-weighted mean of
//! the projected motion of the points along the ray: a midpoint march
//! (no random numbers: the vector depends on the sample's ray and time
//! alone) gives each step the opacity it adds, w = T·(1 − e^(−σ·Δt)) with
//! σ the luminance of σt, split between the regions by their share of σ,
//! and each region's point its own motion (transform keys and velocity
//! field, `PreparedMotion::velocity`). A surface behind takes the
//! transmittance left, its point moving by its mesh's keys
//! (`Accel::velocity`) and the camera's motion. The sample keeps (Σw·u, Σw·v, Σw), so the pixel's vector is
//! the coverage-weighted mean of its samples.

use glam::Vec3A;

use super::View;
use crate::math::{luminance, Ray};

/// Past this transmittance the rest of the ray weighs nothing visible.
const OPAQUE: f32 = 1e-4;

/// (Σw·u, Σw·v, Σw) of the camera ray `ray` (the sample's, at
/// `view.time`) up to `tmax` (a far clipping plane, else infinity).
pub fn motion(view: &View, ray: &Ray, tmax: f32) -> [f32; 3] {
    let w = view.world;
    let (cam, at) = (view.camera, view.time);
    let fps = cam.fps();
    let hit = w.accel.intersect_at(ray, tmax, at.frames);
    let tmax = hit.as_ref().map_or(tmax, |h| h.t);
    let mut out = [0.0f32; 3];
    let mut add = |weight: f32, m: [f32; 2]| {
        out[0] += weight * m[0];
        out[1] += weight * m[1];
        out[2] += weight;
    };
    let mut tr = 1.0f32;
    let medium = &w.medium;
    let span = medium.intersect_step_at(ray, at, 0.0, tmax, view.settings.march_step());
    if let Some((a, b, step)) = span.filter(|s| s.2 > 0.0 && s.2.is_finite()) {
        let mut t = a;
        while t < b && tr > OPAQUE {
            t = medium.next_nonempty_at(ray, at, t, b);
            if t >= b {
                break;
            }
            let dt = step.min(b - t);
            let p = ray.at(t + 0.5 * dt);
            // Each region's σ there, and the motion of its point.
            let mut sigma = 0.0f32;
            let mut moved = [0.0f32; 2];
            for r in &medium.regions {
                let s = luminance(r.sigma_t_at(r.seen(p, at)));
                if s <= 0.0 {
                    continue;
                }
                let v = r
                    .motion
                    .as_ref()
                    .map_or(Vec3A::ZERO, |m| m.velocity(p, at, fps));
                let m = cam.screen_motion(p, v, at.frames);
                sigma += s;
                moved[0] += s * m[0];
                moved[1] += s * m[1];
            }
            if sigma > 0.0 {
                let opacity = tr * (1.0 - (-sigma * dt).exp());
                add(opacity, [moved[0] / sigma, moved[1] / sigma]);
                tr *= (-sigma * dt).exp();
            }
            t += dt;
        }
    }
    if let Some(h) = hit {
        if tr > 0.0 {
            add(
                tr,
                cam.screen_motion(ray.at(h.t), w.accel.velocity(&h, at.frames), at.frames),
            );
        }
    }
    out
}
