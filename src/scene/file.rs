//! The scene file's schema: its TOML tables as serde reads them, before any
//! file they name is read (`import::scene_file` loads them into the IR).
//! Every table maps 1:1 onto an IR settings struct; unknown keys are errors.

use std::path::PathBuf;

use serde::Deserialize;

use crate::error::{Error, Result};
use crate::phase::PhaseFunction;
use crate::scene::raw::RawSpec;
use crate::scene::settings::non_negative3;
use crate::scene::*;

/// The scene file's tables as written (before any file they name is read).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    /// May be left out when a `[[mesh]]` glTF brings a camera.
    pub camera: Option<CameraSettings>,
    pub film: FilmSettings,
    #[serde(default)]
    pub integrator: IntegratorSettings,
    #[serde(default)]
    pub background: BackgroundSettings,
    #[serde(default)]
    pub volume: Vec<VolumeEntry>,
    #[serde(default)]
    pub light: Vec<LightEntry>,
    #[serde(default)]
    pub mesh: Vec<MeshEntry>,
}

#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum VolumeKind {
    Homogeneous,
    Grid,
    Exponential,
}

/// `[[volume]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VolumeEntry {
    pub kind: VolumeKind,
    /// Object name (Cryptomatte); default `volume<i>`.
    pub name: Option<String>,
    pub min: Option<[f32; 3]>,
    pub max: Option<[f32; 3]>,
    /// One placement, or keyframes moving the volume over the shutter.
    #[serde(default)]
    pub transform: Placement,
    #[serde(default)]
    pub sigma_a: [f32; 3],
    #[serde(default)]
    pub sigma_s: [f32; 3],
    #[serde(default)]
    pub le: [f32; 3],
    #[serde(default)]
    pub phase: PhaseSettings,
    /// Grids: where the densities come from.
    pub density: Option<DensitySource>,
    /// Grids: multiplies every density value.
    #[serde(default = "one")]
    pub density_scale: f32,
    /// The emission model; without one the volume emits `le × density`.
    pub emission: Option<EmissionSettings>,
    /// VDB grids: a second grid of the same file that scales `le` (the
    /// older spelling of `emission = { kind = "grid", grid = ... }`).
    pub emission_grid: Option<String>,
    /// VDB grids: the velocity grid (a vec3 grid, or `name.x/.y/.z`
    /// scalar grids); default the file's `vel`, `velocity` or `v`.
    pub velocity_grid: Option<String>,
    /// Multiplies every velocity (world units per second); 0 turns the
    /// velocity blur off.
    #[serde(default = "one")]
    pub velocity_scale: f32,
    /// VDB grids: a vec3 grid (`Cd`) tinting σs per channel, σt unchanged.
    pub albedo_grid: Option<String>,
    /// VDB grids: a vec3 grid multiplying the emission per channel.
    pub emission_color_grid: Option<String>,
    /// VDB grids of class level set: render the interior as fog (density
    /// 1 where φ < 0) instead of the surface (`--as-fog`).
    #[serde(default)]
    pub as_fog: bool,
    /// VDB level sets rendered as surfaces: their material (default a
    /// diffuse of `scene::levelset::DEFAULT_ALBEDO`).
    pub material: Option<MaterialSettings>,
    /// Exponential: d(h) = a·e^(−b·h) along `up`.
    pub a: Option<f32>,
    pub b: Option<f32>,
    pub up: Option<[f32; 3]>,
}

fn one() -> f32 {
    1.0
}

/// `phase = { kind = "hg", g = 0.3 }`.
#[derive(Clone, Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct PhaseSettings {
    #[serde(default)]
    pub kind: PhaseKind,
    pub g: Option<f32>,
    /// Schlick's k directly (instead of g).
    pub k: Option<f32>,
}

#[derive(Clone, Copy, Debug, Deserialize, serde::Serialize, Default, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum PhaseKind {
    #[default]
    Isotropic,
    Rayleigh,
    MieHazy,
    MieMurky,
    Hg,
    Schlick,
}

impl PhaseSettings {
    pub fn to_phase(&self, field: &str) -> Result<PhaseFunction> {
        let needs_g = matches!(self.kind, PhaseKind::Hg | PhaseKind::Schlick);
        if !needs_g && (self.g.is_some() || self.k.is_some()) {
            return Err(Error::setting(
                format!("{field}.g"),
                format!("{:?} takes no parameter", self.kind),
            ));
        }
        let p = match self.kind {
            PhaseKind::Isotropic => PhaseFunction::Isotropic,
            PhaseKind::Rayleigh => PhaseFunction::Rayleigh,
            PhaseKind::MieHazy => PhaseFunction::MieHazy,
            PhaseKind::MieMurky => PhaseFunction::MieMurky,
            PhaseKind::Hg => {
                if self.k.is_some() {
                    return Err(Error::setting(format!("{field}.k"), "hg takes g, not k"));
                }
                PhaseFunction::HenyeyGreenstein {
                    g: self.g.unwrap_or(0.0),
                }
            }
            PhaseKind::Schlick => match (self.g, self.k) {
                (Some(_), Some(_)) => {
                    return Err(Error::setting(
                        format!("{field}.k"),
                        "give g or k, not both",
                    ))
                }
                (_, Some(k)) => PhaseFunction::Schlick { k },
                (g, None) => PhaseFunction::schlick_from_g(g.unwrap_or(0.0)),
            },
        };
        // Blame the key the user gave: k for a Schlick k, else g.
        let key = if self.k.is_some() { "k" } else { "g" };
        p.validate().map_err(|e| match e {
            Error::Setting { message, .. } => Error::setting(format!("{field}.{key}"), message),
            other => other,
        })?;
        Ok(p)
    }
}

/// `density = { raw = "d.raw", dims = [...] }` or `{ vdb = "s.vdb", grid = "density" }`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DensitySource {
    pub raw: Option<PathBuf>,
    pub vdb: Option<PathBuf>,
    pub grid: Option<String>,
    #[serde(flatten)]
    pub spec: RawSpec,
}

/// `[[mesh]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeshEntry {
    pub file: PathBuf,
    /// .vdb files: the level-set grid (default "density", else the only grid).
    pub grid: Option<String>,
    /// Object name (Cryptomatte) for every mesh of the file; default: the
    /// file's own object/node names (a level set's grid name).
    pub name: Option<String>,
    /// One placement, or keyframes moving the file's meshes over the
    /// shutter (`[{ t = 0, ... }, ...]`, as a `[[volume]]`'s).
    #[serde(default)]
    pub transform: Placement,
    pub material: Option<MaterialSettings>,
    /// Every mesh of the file emits from its front faces (replacing the
    /// file's own emission): it becomes a light.
    pub emission: Option<MeshEmission>,
}

/// `[[mesh]] emission = { color = [...], intensity = 4 }`: radiance
/// L = intensity · 2^exposure · colour leaving the front faces
/// (counter-clockwise winding), as an area light's; and, as a
/// `[[light]]`'s, its light group and links.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeshEmission {
    #[serde(default = "white")]
    pub color: [f32; 3],
    #[serde(default = "one")]
    pub intensity: f32,
    #[serde(default)]
    pub exposure: f32,
    /// Light group (default: the mesh's name).
    pub group: Option<String>,
    pub link: Option<Vec<String>>,
    #[serde(default)]
    pub link_exclude: Vec<String>,
    pub shadow_link: Option<Vec<String>>,
    #[serde(default)]
    pub shadow_link_exclude: Vec<String>,
}

fn white() -> [f32; 3] {
    [1.0; 3]
}

impl MeshEmission {
    /// The radiance; `field` (`mesh[0].emission`) names the key at fault.
    pub fn radiance(&self, field: &str) -> Result<[f32; 3]> {
        non_negative3(&format!("{field}.color"), self.color)?;
        if !(self.intensity.is_finite() && self.intensity >= 0.0) {
            return Err(Error::setting(
                format!("{field}.intensity"),
                format!("must be finite and >= 0, got {}", self.intensity),
            ));
        }
        if !(self.exposure.is_finite() && self.exposure.abs() <= 64.0) {
            return Err(Error::setting(
                format!("{field}.exposure"),
                format!("must be finite, within ±64, got {}", self.exposure),
            ));
        }
        let k = self.intensity * self.exposure.exp2();
        let l = self.color.map(|c| c * k);
        if !l.iter().all(|c| c.is_finite()) {
            return Err(Error::setting(
                format!("{field}.intensity"),
                format!("gives a radiance that is not finite: {l:?}"),
            ));
        }
        Ok(l)
    }

    /// Its light name: the group, the links (the name is the mesh's).
    pub fn light_name(&self, mesh: &str) -> LightName {
        LightName {
            name: Some(mesh.to_string()),
            group: self.group.clone(),
            link: LinkSettings::from_lists(self.link.as_deref(), &self.link_exclude),
            shadow_link: LinkSettings::from_lists(
                self.shadow_link.as_deref(),
                &self.shadow_link_exclude,
            ),
        }
    }
}

/// `material = { kind = "diffuse", color = [...] }` or `{ kind = "subsurface", ... }`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialSettings {
    pub kind: MaterialKind,
    pub color: Option<[f32; 3]>,
    #[serde(flatten)]
    pub subsurface: SubsurfaceSettings,
}

impl MaterialSettings {
    /// The IR material; `field` names it in errors.
    pub fn to_material(&self, field: &str) -> Result<Material> {
        match self.kind {
            MaterialKind::Diffuse => {
                if self.subsurface != SubsurfaceSettings::default() {
                    return Err(Error::setting(field, "a diffuse material takes only color"));
                }
                let color = self.color.unwrap_or([0.8; 3]);
                non_negative3(&format!("{field}.color"), color)?;
                Ok(Material::Diffuse { color })
            }
            MaterialKind::Subsurface => {
                if self.color.is_some() {
                    return Err(Error::setting(
                        format!("{field}.color"),
                        "a subsurface material has no color (give sigma_a, sigma_prime_s or a preset)",
                    ));
                }
                crate::bssrdf::material::resolve(&self.subsurface, field)?;
                Ok(Material::Subsurface(self.subsurface.clone()))
            }
        }
    }
}

#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum MaterialKind {
    Diffuse,
    Subsurface,
}
