//! `[camera]`: the LookAt placement, projection, exposure, lens and shutter
//! settings every camera source fills (docs/dev/conventions.md#handedness-and-camera).

use serde::{Deserialize, Serialize};

use super::settings::{finite3, positive};
use crate::error::{Error, Result};

/// `[camera] handedness`: which side of the view the image's right lies on
/// (docs/dev/conventions.md#handedness-and-camera).
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Handedness {
    /// The image's right is `normalize(cross(to − from, up))`: USD, glTF,
    /// Houdini, Blender, Nuke, Mitsuba.
    #[default]
    Right,
    /// pbrt's LookAt: the image's right is `normalize(cross(up, to − from))`.
    Left,
}

impl std::str::FromStr for Handedness {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "right" => Ok(Handedness::Right),
            "left" => Ok(Handedness::Left),
            _ => Err(format!("{s:?} is not \"right\" or \"left\"")),
        }
    }
}

/// `[camera] projection`.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Projection {
    /// Pinhole: rays from `from` through a screen window spanning `fov`.
    #[default]
    Perspective,
    /// Parallel rays along the view axis from a window of half-width
    /// `xmag` and half-height `ymag` (world units) centred on `from`, as
    /// glTF's orthographic camera.
    Orthographic,
}

/// `[camera]`: LookAt placement, projection and exposure
/// (docs/dev/conventions.md#handedness-and-camera). Every camera source (scene file, glTF, USD, direct render)
/// fills this struct; `Camera::new` is the one way from it to rays.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CameraSettings {
    pub from: [f32; 3],
    pub to: [f32; 3],
    #[serde(default = "default_up")]
    pub up: [f32; 3],
    /// Perspective: full field of view in degrees across the shorter image axis.
    #[serde(default = "default_fov")]
    pub fov: f32,
    #[serde(default)]
    pub handedness: Handedness,
    #[serde(default)]
    pub projection: Projection,
    /// Orthographic: half-width of the view in world units (default
    /// `ymag` × width/height).
    #[serde(default)]
    pub xmag: Option<f32>,
    /// Orthographic: half-height of the view (default `xmag` × height/width).
    #[serde(default)]
    pub ymag: Option<f32>,
    /// Stops: every radiance AOV is multiplied by 2^exposure (default 0).
    #[serde(default)]
    pub exposure: f32,
    /// Near and far clipping distances along the view axis (USD's
    /// clippingRange): camera rays start at the near plane and end at the far
    /// one (planar, as Z is). None: nothing is clipped.
    #[serde(default)]
    pub clip: Option<[f32; 2]>,
    /// Depth of field: the thin lens's radius in world units (0: a pinhole,
    /// everything sharp). USD's focalLength / (2 · fStop).
    #[serde(default)]
    pub aperture_radius: f32,
    /// Depth of field: the distance along the view axis that is sharp
    /// [the distance from `from` to `to`].
    #[serde(default)]
    pub focus_distance: Option<f32>,
    /// Motion blur: the shutter's open and close, in frames relative to
    /// the frame ([0, 0]: closed, one instant, no blur).
    #[serde(default)]
    pub shutter: [f32; 2],
    /// Frames per second: what turns shutter and keyframe times into
    /// seconds (velocities are per second); 24 by default.
    #[serde(default = "default_fps")]
    pub fps: f32,
    /// Camera motion: keyframes moving the LookAt camera (camera → world
    /// at time t is transform(t) · LookAt); empty: it stays put.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub transform: Vec<super::motion::TransformKey>,
}

fn default_up() -> [f32; 3] {
    [0.0, 1.0, 0.0]
}
fn default_fov() -> f32 {
    40.0
}
fn default_fps() -> f32 {
    24.0
}

/// |exposure| beyond this overflows or flushes f32 radiance: a typo.
pub const MAX_EXPOSURE: f32 = 64.0;

impl CameraSettings {
    /// A right-handed perspective camera, exposure 0: the base every
    /// importer and framing fills in before changing what it knows.
    pub fn look_at(from: [f32; 3], to: [f32; 3], up: [f32; 3], fov: f32) -> Self {
        CameraSettings {
            from,
            to,
            up,
            fov,
            handedness: Handedness::Right,
            projection: Projection::Perspective,
            xmag: None,
            ymag: None,
            exposure: 0.0,
            clip: None,
            aperture_radius: 0.0,
            focus_distance: None,
            shutter: [0.0; 2],
            fps: default_fps(),
            transform: Vec::new(),
        }
    }

    /// The sharp plane's distance along the view axis: `focus_distance`,
    /// else the LookAt distance.
    pub fn focus(&self) -> f32 {
        self.focus_distance
            .unwrap_or_else(|| (glam::Vec3::from(self.to) - glam::Vec3::from(self.from)).length())
    }

    /// The shutter as volumes move over it.
    pub fn shutter_interval(&self) -> crate::volume::Shutter {
        crate::volume::Shutter {
            open: self.shutter[0],
            close: self.shutter[1],
            fps: self.fps,
        }
    }

    /// The camera frame: unit (image right, image up, view direction).
    pub fn basis(&self) -> (glam::Vec3A, glam::Vec3A, glam::Vec3A) {
        use glam::Vec3A;
        let forward = (Vec3A::from(self.to) - Vec3A::from(self.from)).normalize();
        let up0 = Vec3A::from(self.up).normalize();
        match self.handedness {
            Handedness::Right => {
                let r = forward.cross(up0).normalize();
                (r, r.cross(forward), forward)
            }
            Handedness::Left => {
                let r = up0.cross(forward).normalize();
                (r, forward.cross(r), forward)
            }
        }
    }

    /// 2^exposure, exactly 1 at exposure 0.
    pub fn exposure_scale(&self) -> f32 {
        if self.exposure == 0.0 {
            1.0
        } else {
            self.exposure.exp2()
        }
    }

    /// Orthographic half-extents (x, y) of the view for an image of
    /// `aspect` = width/height.
    pub fn ortho_half_extents(&self, aspect: f32) -> (f32, f32) {
        match (self.xmag, self.ymag) {
            (Some(x), Some(y)) => (x, y),
            (Some(x), None) => (x, x / aspect),
            (None, Some(y)) => (y * aspect, y),
            (None, None) => (aspect, 1.0),
        }
    }

    pub fn validate(&self) -> Result<()> {
        finite3("camera.from", self.from)?;
        finite3("camera.to", self.to)?;
        finite3("camera.up", self.up)?;
        match self.projection {
            Projection::Perspective => {
                if !(self.fov > 0.0 && self.fov < 180.0) {
                    return Err(Error::setting(
                        "camera.fov",
                        format!("must be in (0, 180) degrees, got {}", self.fov),
                    ));
                }
                for (field, v) in [("camera.xmag", self.xmag), ("camera.ymag", self.ymag)] {
                    if v.is_some() {
                        return Err(Error::setting(
                            field,
                            "belongs to projection = \"orthographic\"",
                        ));
                    }
                }
            }
            Projection::Orthographic => {
                if self.xmag.is_none() && self.ymag.is_none() {
                    return Err(Error::setting(
                        "camera.ymag",
                        "an orthographic camera needs ymag or xmag (half the view's height or width)",
                    ));
                }
                for (field, v) in [("camera.xmag", self.xmag), ("camera.ymag", self.ymag)] {
                    if let Some(v) = v {
                        positive(field, v)?;
                        finite3(field, [v; 3])?;
                    }
                }
            }
        }
        if !(self.exposure.is_finite() && self.exposure.abs() <= MAX_EXPOSURE) {
            return Err(Error::setting(
                "camera.exposure",
                format!(
                    "must be within ±{MAX_EXPOSURE} stops, got {}",
                    self.exposure
                ),
            ));
        }
        if let Some([near, far]) = self.clip {
            if !(near >= 0.0 && far > near && far.is_finite()) {
                return Err(Error::setting(
                    "camera.clip",
                    format!("needs 0 <= near < far, finite, got [{near}, {far}]"),
                ));
            }
        }
        if !(self.aperture_radius >= 0.0 && self.aperture_radius.is_finite()) {
            return Err(Error::setting(
                "camera.aperture_radius",
                format!("must be finite and >= 0, got {}", self.aperture_radius),
            ));
        }
        if let Some(f) = self.focus_distance {
            if !(f > 0.0 && f.is_finite()) {
                return Err(Error::setting(
                    "camera.focus_distance",
                    format!("must be finite and > 0, got {f}"),
                ));
            }
        }
        super::motion::validate_shutter(self.shutter, self.fps)?;
        super::motion::keyframes("camera.transform", &self.transform)?;
        let dir = glam::Vec3::from(self.to) - glam::Vec3::from(self.from);
        if dir.length_squared() == 0.0 {
            return Err(Error::setting("camera.to", "equals camera.from"));
        }
        if dir.cross(glam::Vec3::from(self.up)).length_squared() == 0.0 {
            return Err(Error::setting(
                "camera.up",
                "is parallel to the viewing direction",
            ));
        }
        // Derived values, not only inputs: a frame that does not normalise
        // (vectors too small or too far apart in scale) gives NaN rays.
        let (r, u, f) = self.basis();
        if !(r.is_finite() && u.is_finite() && f.is_finite()) {
            return Err(Error::setting(
                "camera.up",
                "gives no finite camera frame with camera.from and camera.to",
            ));
        }
        Ok(())
    }
}
