//! `[[light]]` tables: pbrt-v2's point, spot and distant lights, and an
//! environment (infinite) light.

use std::path::PathBuf;
use std::sync::Arc;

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
    /// Radiance arriving from infinitely far away in every direction: a
    /// constant `radiance`, or a lat-long `map` (+Y up, Mitsuba's layout).
    Environment {
        radiance: Option<[f32; 3]>,
        map: Option<PathBuf>,
        /// Euler degrees about X, then Y, then Z (as a volume's `rotate`).
        rotate: Option<[f32; 3]>,
        #[serde(default = "one")]
        scale: f32,
        /// The map's pixels, read by the importer (not a scene-file key).
        #[serde(skip)]
        image: Option<Arc<EnvImage>>,
    },
}

/// A lat-long environment image: row 0 looks up (+Y), RGB, row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct EnvImage {
    pub width: u32,
    pub height: u32,
    pub texels: Vec<[f32; 3]>,
}

/// A light's name and light group (`[[light]] name`, `group`; a glTF
/// light's node name): `<aov>.<group>` layers collect what it lights.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct LightName {
    /// Default `light<i>`, by the light's index in the scene.
    pub name: Option<String>,
    /// Default: the light's name.
    pub group: Option<String>,
}

/// One `[[light]]` table: the light plus its optional name and group
/// (the light's own keys still refuse unknown ones).
#[derive(Clone, Debug, Deserialize)]
pub struct LightEntry {
    #[serde(default)]
    pub name: Option<String>,
    #[serde(default)]
    pub group: Option<String>,
    #[serde(flatten)]
    pub light: LightSettings,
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
