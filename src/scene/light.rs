//! `[[light]]` tables: pbrt-v2's point, spot and distant lights.

use serde::{Deserialize, Serialize};

/// One light, in pbrt-v2's radiometric units (I for point and spot lights in
/// W/sr, L for distant lights as radiance·solid angle, i.e. irradiance on a
/// surface facing it).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum LightSettings {
    Point {
        position: [f32; 3],
        intensity: [f32; 3],
        #[serde(default = "one")]
        scale: f32,
    },
    Spot {
        from: [f32; 3],
        to: [f32; 3],
        intensity: [f32; 3],
        /// Full-intensity cone half-angle... pbrt: total cone angle in degrees.
        #[serde(default = "default_cone")]
        coneangle: f32,
        #[serde(default = "default_delta")]
        conedelta: f32,
        #[serde(default = "one")]
        scale: f32,
    },
    Distant {
        /// Direction the light travels in; or give `from`/`to` (pbrt's default
        /// from (0,0,0) to (0,0,1)).
        direction: Option<[f32; 3]>,
        from: Option<[f32; 3]>,
        to: Option<[f32; 3]>,
        #[serde(rename = "L")]
        l: [f32; 3],
        #[serde(default = "one")]
        scale: f32,
    },
}

fn one() -> f32 {
    1.0
}
fn default_cone() -> f32 {
    30.0
}
fn default_delta() -> f32 {
    5.0
}
