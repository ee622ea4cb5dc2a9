//! The work of a render, estimated before anything is built: the march
//! steps its camera samples, shadow rays and shadow cache will take, from
//! the volumes' bounds and the integrator's steps alone (no grid is
//! scanned). `murk render` refuses a render past `limits::MAX_WORK_STEPS`
//! unless `--no-work-limit` (docs/user/cli.md#work-limit).
//!
//! What is counted, per camera sample whose ray may meet the volumes (the
//! window's pixels inside the projected bounding box of their union, or
//! all of them when the camera is inside or beside it):
//! - the march: ⌈D/step⌉ steps, D the diagonal of the union (no chord is
//!   longer; the march spans the union, `integrator::MarchSteps`), a
//!   voxel-derived step taken in the finest volume;
//! - single scattering in a scattering medium: per march step and light, a
//!   shadow-cache lookup (delta lights over grids) or an exact shadow march
//!   of ⌈D/shadow_step⌉ steps; a surface hit's shadow rays the same;
//! - the shadow cache's build: its largest lattice per grid region and
//!   light, within the cache's memory cap over all regions, each point
//!   marched `OFFSETS` times;
//! - volpath: the camera segment and a shadow segment per light, each
//!   ⌈D/step⌉ null collisions where an emissive region needs them (σt does
//!   not bound its glow), else one event. Collisions that σt drives are
//!   bounded by the optical-depth cap and `max_depth`, not counted here.
//!
//! It over-counts empty space (a dense box's chords are shorter than D),
//! so a render under the limit is surely no slower than the estimate says.

use crate::camera::Camera;
use crate::light::Light;
use crate::math::Bounds3;
use crate::scene::{IntegratorKind, Scene};
use crate::volume::{Density, Step};

use super::RenderSettings;

/// The estimate, and the setting that governs its largest term.
#[derive(Clone, Debug, PartialEq)]
pub struct Work {
    /// March steps (camera, shadow and cache together).
    pub steps: f64,
    /// Camera samples whose rays may meet the volumes.
    pub samples: f64,
    /// The scene key of the step behind the largest term.
    pub field: &'static str,
    /// Its value.
    pub value: f32,
}

/// Pixels of `window` (`[x0, x1, y0, y1]`) whose rays may meet `b`.
fn covered_pixels(cam: &Camera, b: &Bounds3, window: [u32; 4]) -> f64 {
    let [x0, x1, y0, y1] = window.map(|v| v as f32);
    let all = ((x1 - x0) * (y1 - y0)) as f64;
    let (mut lo, mut hi) = ([f32::INFINITY; 2], [f32::NEG_INFINITY; 2]);
    for c in b.corners() {
        // A corner behind the camera: its rays may fan out anywhere.
        let Some(r) = cam.raster(c) else {
            return all;
        };
        for a in 0..2 {
            lo[a] = lo[a].min(r[a]);
            hi[a] = hi[a].max(r[a]);
        }
    }
    let w = (hi[0].ceil().min(x1) - lo[0].floor().max(x0)).max(0.0);
    let h = (hi[1].ceil().min(y1) - lo[1].floor().max(y0)).max(0.0);
    (w * h) as f64
}

/// The work of rendering `scene` with `rs`.
impl Work {
    /// Refuse a render past `limits::MAX_WORK_STEPS`, naming the step
    /// behind the largest term; `input` names the scene in the message.
    pub fn check(&self, input: &std::path::Path) -> crate::error::Result<()> {
        use crate::limits::MAX_WORK_STEPS;
        if self.steps <= MAX_WORK_STEPS {
            return Ok(());
        }
        let raise = self.field.rsplit('.').next().unwrap_or(self.field);
        Err(crate::error::Error::invalid(
            input,
            self.field,
            format!(
                "{:e} makes about {:.1e} march steps over {:.0} camera samples (limit {MAX_WORK_STEPS:e}); \
                 raise {raise}, lower spp or the resolution, or pass --no-work-limit",
                self.value, self.steps, self.samples
            ),
        ))
    }
}

pub fn estimate(scene: &Scene, rs: &RenderSettings) -> Work {
    let it = &scene.integrator;
    // The setting that governs a step: the given step, else `step_rate`.
    let step_field = match it.step {
        Some(s) => ("integrator.step", s),
        None => ("integrator.step_rate", it.step_rate),
    };
    let none = Work {
        steps: 0.0,
        samples: 0.0,
        field: step_field.0,
        value: step_field.1,
    };
    let Some(b) = scene.volume_bounds() else {
        return none;
    };
    let (w, h) = (scene.film.width, scene.film.height);
    let cam = Camera::new(&scene.camera, w, h);
    let samples = covered_pixels(&cam, &b, rs.window(w, h)) * rs.spp as f64;
    let reach = b.diagonal().length() as f64;
    let finest = |s: Step| {
        let v = scene.volumes.iter().map(|v| s.in_ir_region(v));
        v.fold(f32::INFINITY, f32::min) as f64
    };
    let march = (reach / finest(it.march_step())).ceil();
    let shadow_march = (reach / finest(it.shadow_march_step())).ceil();
    let lights: Vec<Light> = crate::light::build(scene);
    let scatters = scene.volumes.iter().any(|v| v.sigma_s.max_element() > 0.0);
    let grid = |d: &Density| matches!(d, Density::Dense(_) | Density::Sparse(_));
    let shadow_field = match it.shadow_step {
        Some(s) => ("integrator.shadow_step", s),
        None => step_field,
    };
    // (steps, governing setting) per term.
    let mut terms: Vec<(f64, (&'static str, f32))> = Vec::new();
    match it.kind {
        IntegratorKind::Emission => terms.push((samples * march, step_field)),
        IntegratorKind::Single => {
            terms.push((samples * march, step_field));
            let cached = it.shadow_cache && scene.volumes.iter().all(|v| grid(&v.density));
            let per_light = |l: &Light| {
                if cached && l.is_delta() {
                    1.0
                } else {
                    shadow_march
                }
            };
            let per_step: f64 = lights.iter().map(per_light).sum();
            if scatters {
                terms.push((samples * march * per_step, shadow_field));
            }
            if !scene.meshes.is_empty() {
                terms.push((samples * per_step, shadow_field));
            }
            if cached && scatters {
                use crate::integrator::shadow_cache::{budget::MAX_BYTES, MAX_POINTS, OFFSETS};
                let regions = scene.volumes.iter().filter(|v| grid(&v.density)).count();
                let delta = lights.iter().filter(|l| l.is_delta()).count();
                // Every lattice point per delta light, over all regions:
                // each region's largest lattice, but never past the cache's
                // memory cap (16 bytes a point and light, shared by every
                // region), twice over for the coarser levels tried first.
                let points = ((regions * delta) as f64 * MAX_POINTS as f64)
                    .min(2.0 * (MAX_BYTES / 16) as f64);
                terms.push((points * OFFSETS as f64 * shadow_march, shadow_field));
            }
        }
        IntegratorKind::Volpath => {
            let emits = scene
                .volumes
                .iter()
                .any(|v| !matches!(v.emission, crate::volume::Emission::None));
            let events = if emits { march } else { 1.0 };
            terms.push((samples * events * (1.0 + lights.len() as f64), step_field));
        }
    }
    let steps = terms.iter().map(|t| t.0).sum();
    let (_, (field, value)) = terms
        .into_iter()
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .unwrap_or((0.0, step_field));
    Work {
        steps,
        samples,
        field,
        value,
    }
}
