//! `[[light]]` tables: pbrt-v2's point, spot and distant lights, an
//! environment (infinite) light, and UsdLux's area lights (rect, disk,
//! sphere, cylinder).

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
        /// Angular diameter in degrees (UsdLux DistantLight `angle`): a
        /// soft sun whose cone gives a facing surface the irradiance L;
        /// 0 (the default) is a delta light with sharp shadows.
        #[serde(default)]
        angle: f32,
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
    /// A rectangle of `size` (width along local X, height along local Y)
    /// emitting down its local −Z (UsdLux RectLight).
    Rect(AreaSettings),
    /// A disk of `radius` in the local XY plane emitting down −Z (DiskLight).
    Disk(AreaSettings),
    /// A sphere of `radius` emitting outwards (SphereLight).
    Sphere(AreaSettings),
    /// A cylinder of `radius` and `length` along local X, emitting from its
    /// side outwards, caps dark (CylinderLight).
    Cylinder(AreaSettings),
    /// The emitting mesh `scene.meshes[mesh]` (its `emission`), added by
    /// the importers after the meshes (`scene::mesh_lights`), never written.
    #[serde(skip)]
    Mesh { mesh: usize },
}

/// An area light's keys: UsdLux's emission L = intensity · 2^exposure ·
/// colour (× the blackbody colour at `temperature`), ÷ area with
/// `normalize`; the shape in its local frame, placed by `transform`.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct AreaSettings {
    #[serde(default = "one")]
    pub intensity: f32,
    #[serde(default)]
    pub exposure: f32,
    #[serde(default = "white")]
    pub color: [f32; 3],
    /// Kelvin: multiplies `color` by the blackbody colour of luminance 1.
    #[serde(default)]
    pub temperature: Option<f32>,
    /// Divide the radiance by the light's world-space area.
    #[serde(default)]
    pub normalize: bool,
    /// Rect: [width, height] (UsdLux fallback 1 × 1).
    #[serde(default)]
    pub size: Option<[f32; 2]>,
    /// Disk, sphere, cylinder (fallback 0.5).
    #[serde(default)]
    pub radius: Option<f32>,
    /// Cylinder (fallback 1).
    #[serde(default)]
    pub length: Option<f32>,
    /// Rect and disk: emit from both faces (default: −Z only, as UsdLux).
    #[serde(default)]
    pub two_sided: bool,
    /// Rect: an OpenEXR image whose texels multiply L over the rect
    /// (UsdLux RectLight `inputs:texture:file`), read as the environment's map.
    #[serde(default)]
    pub texture: Option<PathBuf>,
    /// The texture's pixels, read by the importer (not a scene-file key).
    #[serde(skip)]
    pub texture_image: Option<Arc<EnvImage>>,
    /// UsdLux ShapingAPI: half-angle in degrees off the light's −Z beyond
    /// which it emits nothing (default: no cone).
    #[serde(default)]
    pub cone_angle: Option<f32>,
    /// [0, 1]: the cone's edge ramps down from cone_angle·(1 − softness).
    #[serde(default)]
    pub cone_softness: f32,
    /// Exponent of a cos^focus lobe about −Z (0: none).
    #[serde(default)]
    pub focus: f32,
    /// What the focus lobe leaves off-axis (default black).
    #[serde(default)]
    pub focus_tint: [f32; 3],
    #[serde(default)]
    pub transform: super::settings::TransformSettings,
}

impl AreaSettings {
    /// Settings of a light of radiance `l` (intensity 1, white) and no
    /// transform; the shape's keys unset.
    pub fn with_radiance(l: f32) -> AreaSettings {
        AreaSettings {
            intensity: l,
            exposure: 0.0,
            color: [1.0; 3],
            temperature: None,
            normalize: false,
            size: None,
            radius: None,
            length: None,
            two_sided: false,
            texture: None,
            texture_image: None,
            cone_angle: None,
            cone_softness: 0.0,
            focus: 0.0,
            focus_tint: [0.0; 3],
            transform: Default::default(),
        }
    }
}

/// An RGB image, row-major, row 0 at the top: an environment's lat-long
/// map (row 0 looks up, +Y) or a rect light's texture.
#[derive(Clone, Debug, PartialEq)]
pub struct EnvImage {
    pub width: u32,
    pub height: u32,
    pub texels: Vec<[f32; 3]>,
}

/// A light's name and light group (`[[light]] name`, `group`; a glTF
/// light's node name): `<aov>.<group>` layers collect what it lights;
/// and its light links.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct LightName {
    /// Default `light<i>`, by the light's index in the scene.
    pub name: Option<String>,
    /// Default: the light's name.
    pub group: Option<String>,
    /// The volumes and surfaces it lights (`link`, UsdLux `collection:lightLink`).
    pub link: LinkSettings,
    /// The volumes and surfaces that shadow it (`shadow_link`,
    /// `collection:shadowLink`).
    pub shadow_link: LinkSettings,
}

/// Which objects (volumes, meshes, level sets) a light link takes, as a
/// UsdCollectionAPI collection (expansionRule expandPrims): an object is
/// in when the longest of `includes` and `excludes` naming it or an
/// ancestor (`a` names `a/b`: USD prim paths) is an include, out when it
/// is an exclude, and `include_root` decides when neither names it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LinkSettings {
    pub include_root: bool,
    pub includes: Vec<String>,
    pub excludes: Vec<String>,
}

impl Default for LinkSettings {
    /// Every object: UsdLux's light links include the root.
    fn default() -> Self {
        LinkSettings {
            include_root: true,
            includes: Vec::new(),
            excludes: Vec::new(),
        }
    }
}

impl LinkSettings {
    /// The scene file's `link` (only these; absent: every object) and
    /// `link_exclude` (all but these).
    pub fn from_lists(only: Option<&[String]>, exclude: &[String]) -> LinkSettings {
        LinkSettings {
            include_root: only.is_none(),
            includes: only.map(<[String]>::to_vec).unwrap_or_default(),
            excludes: exclude.to_vec(),
        }
    }

    /// Whether it takes every object whatever their names.
    pub fn is_everything(&self) -> bool {
        self.include_root && self.excludes.is_empty()
    }
}

/// One `[[light]]` table: the light plus its optional name and group
/// (the light's own keys still refuse unknown ones).
#[derive(Clone, Debug, Deserialize)]
pub struct LightEntry {
    #[serde(default)]
    pub name: Option<String>,
    #[serde(default)]
    pub group: Option<String>,
    /// Only these volumes and meshes (by name) are lit (default: all).
    #[serde(default)]
    pub link: Option<Vec<String>>,
    /// These volumes and meshes are not lit.
    #[serde(default)]
    pub link_exclude: Vec<String>,
    /// Only these volumes and meshes cast shadows from it (default: all).
    #[serde(default)]
    pub shadow_link: Option<Vec<String>>,
    /// These volumes and meshes cast no shadow from it.
    #[serde(default)]
    pub shadow_link_exclude: Vec<String>,
    /// An area light's placement (its shape's `transform`), or keyframes
    /// moving any light but an environment (`[{ t = 0, ... }, ...]`, as a
    /// `[[volume]]`'s): a point's `position`, a spot's `from`/`to`, a
    /// distant light's direction are then in the light's object space.
    /// Read here, beside the flattened light, so one key serves every kind.
    #[serde(default)]
    pub transform: Option<super::Placement>,
    #[serde(flatten)]
    pub light: LightSettings,
}

/// A light that moves over the shutter: `Scene::lights[light]` is its
/// pose at the frame, `keys` its object → world maps at times in frames
/// from the frame (as `MeshMotion`'s), the pose at the frame being the
/// keys' at t = 0.
#[derive(Clone, Debug, PartialEq)]
pub struct LightMotion {
    pub light: usize,
    pub keys: Vec<(f32, glam::Affine3A)>,
}

impl LightEntry {
    /// The light in its pose at the frame and its keys (empty: still),
    /// `transform` applied; errors name `field.transform`.
    pub fn resolve(
        &self,
        field: &str,
    ) -> crate::error::Result<(LightSettings, Vec<(f32, glam::Affine3A)>)> {
        use crate::error::Error;
        let f = format!("{field}.transform");
        let Some(place) = &self.transform else {
            return Ok((self.light.clone(), Vec::new()));
        };
        if matches!(self.light, LightSettings::Environment { .. }) {
            return Err(Error::setting(
                f,
                "an environment light takes no transform (it turns by rotate)",
            ));
        }
        let (frame, keys) = place.resolve(&f)?;
        let mut light = self.light.clone();
        match &mut light {
            LightSettings::Rect(a)
            | LightSettings::Disk(a)
            | LightSettings::Sphere(a)
            | LightSettings::Cylinder(a) => {
                a.transform = match place {
                    super::Placement::Fixed(t) => t.clone(),
                    super::Placement::Keys(_) => super::TransformSettings {
                        matrix: Some(glam::Mat4::from(frame).transpose().to_cols_array().to_vec()),
                        ..Default::default()
                    },
                };
            }
            other => *other = placed(other, &frame),
        }
        Ok((light, keys))
    }
}

/// A point, spot or distant light's settings carried by the object →
/// world map `m` (points as points, a direction as a vector); other kinds
/// unchanged.
pub fn placed(s: &LightSettings, m: &glam::Affine3A) -> LightSettings {
    let p = |v: [f32; 3]| m.transform_point3(v.into()).to_array();
    let mut out = s.clone();
    match &mut out {
        LightSettings::Point { position, .. } => *position = p(*position),
        LightSettings::Spot { from, to, .. } => {
            (*from, *to) = (p(*from), p(*to));
        }
        LightSettings::Distant {
            direction,
            from,
            to,
            ..
        } => match direction {
            Some(d) => *d = m.transform_vector3((*d).into()).to_array(),
            // pbrt's defaults, from (0,0,0) to (0,0,1), carried as points.
            None => {
                *from = Some(p(from.unwrap_or([0.0; 3])));
                *to = Some(p(to.unwrap_or([0.0, 0.0, 1.0])));
            }
        },
        _ => {}
    }
    out
}

fn one() -> f32 {
    1.0
}
fn white() -> [f32; 3] {
    [1.0; 3]
}
fn default_cone() -> f32 {
    30.0
}
fn default_delta() -> f32 {
    5.0
}
