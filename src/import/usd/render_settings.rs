//! The RenderSettings prim: resolution, camera, aspect ratio conform
//! policy and the `murk:*` film and integrator settings, as authored (the
//! scene's defaults are applied in `scene.rs`).

use serde::Serialize;

use super::read::Reader;
use crate::error::Result;

/// A RenderSettings prim's resolution, camera and murk:* settings.
#[derive(Clone, Debug, Default, Serialize)]
pub struct RenderSettingsPrim {
    pub path: String,
    pub resolution: Option<[u32; 2]>,
    pub camera: Option<String>,
    pub aspect_ratio_conform_policy: String,
    pub spp: Option<u32>,
    pub seed: Option<u64>,
    pub integrator: Option<String>,
    pub step: Option<f32>,
    pub shadow_step: Option<f32>,
    pub max_error: Option<f32>,
    pub min_sample_distance: Option<f32>,
    pub background: Option<[f32; 3]>,
    pub max_depth: Option<u32>,
    pub subsurface: Option<String>,
    pub light_strategy: Option<String>,
    pub step_rate: Option<f32>,
    pub sampler: Option<String>,
    pub shadow_cache: Option<bool>,
}

pub(super) fn render_settings(r: &Reader, p: &str) -> Result<RenderSettingsPrim> {
    let resolution = match r.value(p, "resolution")? {
        None => None,
        Some(openusd::sdf::Value::Vec2i(v)) if v.x > 0 && v.y > 0 => Some([v.x as u32, v.y as u32]),
        Some(_) => {
            return Err(r.err(
                &format!("{p}.resolution"),
                "must be an int2 of positive sizes",
            ))
        }
    };
    let count = |name: &str| -> Result<Option<u64>> {
        match r.int(p, name)? {
            Some(v) if v < 0 => {
                Err(r.err(&format!("{p}.{name}"), format!("must be >= 0, got {v}")))
            }
            v => Ok(v.map(|v| v as u64)),
        }
    };
    Ok(RenderSettingsPrim {
        path: p.to_string(),
        resolution,
        camera: r.targets(p, "camera")?.into_iter().next(),
        aspect_ratio_conform_policy: r
            .token(p, "aspectRatioConformPolicy")?
            .unwrap_or_else(|| "expandAperture".into()),
        spp: count("murk:spp")?.map(|v| v.min(u32::MAX as u64) as u32),
        seed: count("murk:seed")?,
        integrator: r.token(p, "murk:integrator")?,
        step: r.f32(p, "murk:step")?,
        shadow_step: r.f32(p, "murk:shadow_step")?,
        max_error: r.f32(p, "murk:max_error")?,
        min_sample_distance: r.f32(p, "murk:min_sample_distance")?,
        background: r.rgb(p, "murk:background")?,
        max_depth: count("murk:max_depth")?.map(|v| v.min(u32::MAX as u64) as u32),
        subsurface: r.token(p, "murk:subsurface")?,
        light_strategy: r.token(p, "murk:light_strategy")?,
        step_rate: r.f32(p, "murk:step_rate")?,
        sampler: r.token(p, "murk:sampler")?,
        shadow_cache: r.bool(p, "murk:shadow_cache")?,
    })
}
