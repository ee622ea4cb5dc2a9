//! glTF cameras (perspective and orthographic) and KHR_lights_punctual
//! lights, placed by their node's world transform.
//!
//! Light units. glTF gives photometric quantities, pbrt-v2 radiometric ones;
//! we convert once here with the luminous efficacy 683 lm/W (the SI
//! definition of the candela at 555 nm, as Blender's and Filament's exporters
//! use):
//! - point and spot `intensity` is in candela (lm/sr):
//!   pbrt `I` [W/sr] = color · intensity / 683;
//! - directional `intensity` is illuminance in lux (lm/m²):
//!   pbrt distant `L` [W/m², irradiance on a surface facing it] = color · intensity / 683;
//! - spot `innerConeAngle`/`outerConeAngle` are half-angles in radians:
//!   pbrt `coneangle` = degrees(outer), `conedelta` = degrees(outer − inner);
//! - lights sit at their node's world origin and shine down the node's −Z;
//!   `range` is dropped (pbrt lights have none) and node scale does not
//!   change intensity.

use std::path::Path;

use glam::Vec3A;
use gltf::khr_lights_punctual::Kind;
use serde::Serialize;
use serde_json::Value;

use crate::error::{Error, Result};
use crate::scene::{CameraSettings, LightSettings, Projection};

/// lm/W: converts glTF photometric light units to watts.
pub const LUMENS_PER_WATT: f32 = 683.0;

/// A glTF camera placed in world space. It looks down its node's −Z, +Y up,
/// +X to the image's right: a right-handed frame, `handedness = "right"`.
#[derive(Clone, Debug, Serialize)]
pub struct GltfCamera {
    pub name: String,
    pub position: [f32; 3],
    /// Unit viewing direction (the node's −Z).
    pub forward: [f32; 3],
    /// Unit up (the node's +Y, made perpendicular to `forward`).
    pub up: [f32; 3],
    #[serde(flatten)]
    pub projection: CameraProjection,
    pub extras: Option<Value>,
}

/// glTF's two projections, with the file's numbers.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(tag = "projection", rename_all = "snake_case")]
pub enum CameraProjection {
    Perspective {
        /// Full vertical field of view in degrees.
        yfov_degrees: f32,
        aspect_ratio: Option<f32>,
    },
    Orthographic {
        /// Half-width and half-height of the view in world units.
        xmag: f32,
        ymag: f32,
    },
}

impl GltfCamera {
    /// The camera's own width/height, when the file gives one.
    pub fn aspect(&self) -> Option<f32> {
        match self.projection {
            CameraProjection::Perspective { aspect_ratio, .. } => aspect_ratio,
            CameraProjection::Orthographic { xmag, ymag } => Some(xmag / ymag),
        }
    }

    /// Camera settings for an image of `aspect` = width/height. The vertical
    /// extent is the file's (yfov, ymag) and the horizontal one follows the
    /// image, as glTF says for a viewport of another aspect. `fov` spans the
    /// shorter axis, so a portrait image needs the horizontal angle
    /// 2·atan(tan(yfov/2)·aspect).
    pub fn to_camera_settings(&self, aspect: f32) -> CameraSettings {
        let p = Vec3A::from(self.position);
        let to = (p + Vec3A::from(self.forward)).into();
        match self.projection {
            CameraProjection::Perspective { yfov_degrees, .. } => {
                let fov = if aspect >= 1.0 {
                    yfov_degrees
                } else {
                    let half = (yfov_degrees.to_radians() * 0.5).tan() * aspect;
                    2.0 * half.atan().to_degrees()
                };
                CameraSettings::look_at(self.position, to, self.up, fov)
            }
            CameraProjection::Orthographic { ymag, .. } => CameraSettings {
                projection: Projection::Orthographic,
                ymag: Some(ymag),
                ..CameraSettings::look_at(self.position, to, self.up, 40.0)
            },
        }
    }
}

/// The camera of a node with world transform columns `origin`, `y` (+Y) and
/// `minus_z` (unit −Z), or an error naming `cameras[i]`.
pub fn camera(
    path: &Path,
    cam: &gltf::Camera,
    origin: [f32; 3],
    y: Vec3A,
    minus_z: Vec3A,
    extras: Option<Value>,
) -> Result<GltfCamera> {
    let cfield = format!("cameras[{}]", cam.index());
    let up = (y - minus_z * y.dot(minus_z)).normalize_or_zero();
    if minus_z == Vec3A::ZERO || up == Vec3A::ZERO {
        return Err(Error::invalid(path, cfield, "degenerate camera transform"));
    }
    let projection = match cam.projection() {
        gltf::camera::Projection::Perspective(p) => {
            if !(p.yfov() > 0.0 && p.yfov() < std::f32::consts::PI) {
                return Err(Error::invalid(
                    path,
                    format!("{cfield}.perspective.yfov"),
                    format!("must be in (0, π), got {}", p.yfov()),
                ));
            }
            let aspect_ratio = p.aspect_ratio().filter(|a| a.is_finite() && *a > 0.0);
            CameraProjection::Perspective {
                yfov_degrees: p.yfov().to_degrees(),
                aspect_ratio,
            }
        }
        gltf::camera::Projection::Orthographic(o) => {
            for (k, v) in [("xmag", o.xmag()), ("ymag", o.ymag())] {
                if !(v.is_finite() && v > 0.0) {
                    return Err(Error::invalid(
                        path,
                        format!("{cfield}.orthographic.{k}"),
                        format!("must be > 0, got {v}"),
                    ));
                }
            }
            CameraProjection::Orthographic {
                xmag: o.xmag(),
                ymag: o.ymag(),
            }
        }
    };
    Ok(GltfCamera {
        name: cam.name().unwrap_or("").into(),
        position: origin,
        forward: minus_z.into(),
        up: up.into(),
        projection,
        extras,
    })
}

/// A KHR_lights_punctual light at `origin`, shining down `minus_z`.
pub fn light(
    path: &Path,
    light: &gltf::khr_lights_punctual::Light,
    origin: [f32; 3],
    minus_z: Vec3A,
) -> Result<LightSettings> {
    let lfield = format!("extensions.KHR_lights_punctual.lights[{}]", light.index());
    let c = Vec3A::from(light.color()) * light.intensity() / LUMENS_PER_WATT;
    if !c.is_finite() || c.min_element() < 0.0 || minus_z == Vec3A::ZERO {
        return Err(Error::invalid(
            path,
            lfield,
            "negative or non-finite colour/intensity, or degenerate transform",
        ));
    }
    let c: [f32; 3] = c.into();
    Ok(match light.kind() {
        Kind::Point => LightSettings::Point {
            position: origin,
            intensity: c,
            scale: 1.0,
        },
        Kind::Spot {
            inner_cone_angle,
            outer_cone_angle,
        } => LightSettings::Spot {
            from: origin,
            to: (Vec3A::from(origin) + minus_z).into(),
            intensity: c,
            coneangle: outer_cone_angle.to_degrees(),
            conedelta: (outer_cone_angle - inner_cone_angle).to_degrees(),
            scale: 1.0,
        },
        Kind::Directional => LightSettings::Distant {
            direction: Some(minus_z.into()),
            from: None,
            to: None,
            l: c,
            scale: 1.0,
            angle: 0.0,
        },
    })
}
