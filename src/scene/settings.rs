//! Plain settings structs, mapped 1:1 from the scene file's tables and from
//! the CLI's flags. Each has `validate()`; errors name the field.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::volume::{step, Step};

/// `[film]`: image size and samples per pixel.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FilmSettings {
    pub width: u32,
    pub height: u32,
    #[serde(default = "default_spp")]
    pub spp: u32,
    /// Seed of every random number of the render (`--seed` overrides it).
    #[serde(default)]
    pub seed: u64,
    /// Write `<aov>.<group>` layers per light group (`--light-groups`).
    #[serde(default)]
    pub light_groups: bool,
    /// Write `CryptoObject` and `CryptoMaterial` layers (`--cryptomatte`).
    #[serde(default)]
    pub cryptomatte: bool,
    /// Write the `motion` AOV, screen-space motion vectors in pixels per
    /// frame (`--motion-vectors`, docs/user/motion-blur.md#motion-vectors).
    #[serde(default)]
    pub motion_vectors: bool,
    /// Deep output (`--deep`): at most this many samples per pixel.
    #[serde(default = "default_deep_samples")]
    pub deep_samples: u32,
    /// `"stratified"` (default) or `"independent"` random numbers.
    #[serde(default)]
    pub sampler: crate::sampler::SamplerKind,
}

fn default_spp() -> u32 {
    16
}

fn default_deep_samples() -> u32 {
    32
}

/// The most samples a deep pixel may keep (`film.deep_samples`).
pub const MAX_DEEP_SAMPLES: u32 = 4096;

impl FilmSettings {
    /// A `width` × `height` film, every other key at its default.
    pub fn new(width: u32, height: u32) -> Self {
        FilmSettings {
            width,
            height,
            spp: default_spp(),
            seed: 0,
            light_groups: false,
            cryptomatte: false,
            motion_vectors: false,
            deep_samples: default_deep_samples(),
            sampler: Default::default(),
        }
    }
}

impl FilmSettings {
    pub fn validate(&self) -> Result<()> {
        use crate::limits::{MAX_FILM_AXIS, MAX_FILM_BYTES, MAX_SPP};
        for (field, v) in [("film.width", self.width), ("film.height", self.height)] {
            if v == 0 {
                return Err(Error::setting(field, "must be at least 1 pixel"));
            }
            if v > MAX_FILM_AXIS {
                return Err(Error::setting(
                    field,
                    format!("{v} is larger than {MAX_FILM_AXIS}"),
                ));
            }
        }
        // The total, not each axis: the film's samples and the planes written
        // from them.
        let bytes = self.width as u64 * self.height as u64 * film_bytes_per_pixel();
        if bytes > MAX_FILM_BYTES {
            return Err(Error::setting(
                "film.width",
                format!(
                    "{}x{} needs {:.1} GiB of film (limit {} GiB)",
                    self.width,
                    self.height,
                    bytes as f64 / (1u64 << 30) as f64,
                    MAX_FILM_BYTES >> 30
                ),
            ));
        }
        if self.spp == 0 {
            return Err(Error::setting("film.spp", "must be at least 1"));
        }
        if self.spp > MAX_SPP {
            return Err(Error::setting(
                "film.spp",
                format!("{} is more than {MAX_SPP}", self.spp),
            ));
        }
        if !(1..=MAX_DEEP_SAMPLES).contains(&self.deep_samples) {
            return Err(Error::setting(
                "film.deep_samples",
                format!(
                    "must be in 1..={MAX_DEEP_SAMPLES}, got {}",
                    self.deep_samples
                ),
            ));
        }
        Ok(())
    }
}

/// Film bytes per pixel: one accumulated sample and every AOV channel as f32
/// (at most 32 channels in the EXR).
pub fn film_bytes_per_pixel() -> u64 {
    std::mem::size_of::<crate::film::AovSample>() as u64 + 32 * 4
}

/// Which volume integrator renders the scene.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum IntegratorKind {
    /// pbrt-v2's EmissionIntegrator.
    Emission,
    /// pbrt-v2's SingleScatteringIntegrator.
    Single,
    /// Multiple scattering: pbrt-v4's VolPathIntegrator (null-scattering
    /// delta and ratio tracking), see `integrator::volpath`.
    Volpath,
}

/// How volpath shades translucent (subsurface) meshes.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum SubsurfaceMode {
    /// The dipole BSSRDF and its pre-pass (Jensen et al. 2001).
    #[default]
    Dipole,
    /// Monte Carlo radiative transfer: a homogeneous medium inside the mesh
    /// behind a smooth dielectric boundary.
    Mcrt,
}

/// Which lights a volpath vertex estimates directly (next-event
/// estimation): pbrt-v3's `UniformSampleOneLight` or
/// `UniformSampleAllLights` (Physically Based Rendering, 3rd ed., §14.3;
/// docs/user/sampling.md#light-strategy).
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum LightStrategy {
    /// One light per vertex, drawn by the light picker (pbrt-v4, Mitsuba 3).
    #[default]
    One,
    /// Every light at every vertex, a shadow ray each (Arnold's way): less
    /// noise where one light outshines the others, more work per vertex.
    All,
}

/// `[integrator]`.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct IntegratorSettings {
    pub kind: IntegratorKind,
    /// Camera-ray march step in world units; None: half a voxel of the
    /// finest volume on each ray (docs/dev/conventions.md#scale-aware-steps).
    #[serde(default)]
    pub step: Option<f32>,
    /// Shadow-ray march step; pbrt-v2 uses 4× the camera step.
    #[serde(default)]
    pub shadow_step: Option<f32>,
    /// Multiplies every march step, given or voxel-derived (Cycles' step
    /// rate): 2 renders faster and coarser, 0.5 finer.
    #[serde(default = "default_step_rate")]
    pub step_rate: f32,
    /// Solid-angle criterion of the hierarchical Mo evaluation.
    #[serde(default = "default_max_error")]
    pub max_error: f32,
    /// Minimum distance between Poisson-disk irradiance samples (None: derived
    /// from the translucent meshes' mean free path).
    #[serde(default)]
    pub min_sample_distance: Option<f32>,
    /// Single scattering reads the volume part of each shadow ray from a
    /// per-light transmittance cache built at prepare time.
    #[serde(default = "default_shadow_cache")]
    pub shadow_cache: bool,
    /// volpath: the most real scattering events (medium or surface) a path may have.
    #[serde(default = "default_max_depth")]
    pub max_depth: u32,
    /// volpath: how translucent meshes are shaded.
    #[serde(default)]
    pub subsurface: SubsurfaceMode,
    /// volpath: which lights each vertex samples.
    #[serde(default)]
    pub light_strategy: LightStrategy,
}

/// pbrt-v4's VolPathIntegrator default is 5; clouds need far more bounces.
fn default_max_depth() -> u32 {
    128
}

/// Bounce indices key sampler dimensions (`integrator::volpath::dims`).
pub const MAX_DEPTH_LIMIT: u32 = 1 << 20;

/// The absolute step murk used before steps followed the voxels: the dipole
/// pre-pass still marches its shadow rays by it (`shadow_step`).
pub(crate) fn legacy_step() -> f32 {
    0.05
}
fn default_step_rate() -> f32 {
    1.0
}
fn default_max_error() -> f32 {
    0.05
}
fn default_shadow_cache() -> bool {
    true
}

impl Default for IntegratorSettings {
    fn default() -> Self {
        IntegratorSettings {
            kind: IntegratorKind::Emission,
            step: None,
            shadow_step: None,
            step_rate: default_step_rate(),
            max_error: default_max_error(),
            min_sample_distance: None,
            shadow_cache: default_shadow_cache(),
            max_depth: default_max_depth(),
            subsurface: SubsurfaceMode::Dipole,
            light_strategy: LightStrategy::One,
        }
    }
}

impl IntegratorSettings {
    /// The camera march's step: `step`, or `CAMERA_VOXELS` voxels, times
    /// `step_rate`.
    pub fn march_step(&self) -> Step {
        match self.step {
            Some(s) => Step::World(s),
            None => Step::Voxels(step::CAMERA_VOXELS),
        }
        .scaled(self.step_rate)
    }

    /// Shadow rays' step: `shadow_step`, else 4× the camera step (pbrt-v2),
    /// times `step_rate`.
    pub fn shadow_march_step(&self) -> Step {
        match self.shadow_step {
            Some(s) => Step::World(s * self.step_rate),
            None => self.march_step().scaled(step::SHADOW_FACTOR),
        }
    }

    /// The shadow step in world units where no volume is at hand to measure
    /// voxels by (the dipole pre-pass): `shadow_march_step` when it is one,
    /// else 4× the legacy absolute step.
    pub fn shadow_step(&self) -> f32 {
        match self.shadow_march_step() {
            Step::World(s) => s,
            Step::Voxels(_) => step::SHADOW_FACTOR * legacy_step() * self.step_rate,
        }
    }

    pub fn validate(&self) -> Result<()> {
        if let Some(s) = self.step {
            positive("integrator.step", s)?;
        }
        positive("integrator.step_rate", self.step_rate)?;
        if let Some(s) = self.shadow_step {
            positive("integrator.shadow_step", s)?;
        }
        if !(self.max_error >= 0.0 && self.max_error.is_finite()) {
            return Err(Error::setting(
                "integrator.max_error",
                format!("must be >= 0, got {}", self.max_error),
            ));
        }
        if let Some(d) = self.min_sample_distance {
            positive("integrator.min_sample_distance", d)?;
        }
        if self.max_depth > MAX_DEPTH_LIMIT {
            return Err(Error::setting(
                "integrator.max_depth",
                format!("must be at most {MAX_DEPTH_LIMIT}, got {}", self.max_depth),
            ));
        }
        Ok(())
    }
}

/// `[background]`: radiance seen where a camera ray leaves the scene.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BackgroundSettings {
    #[serde(default)]
    pub radiance: [f32; 3],
}

impl BackgroundSettings {
    pub fn validate(&self) -> Result<()> {
        non_negative3("background.radiance", self.radiance)
    }
}

/// `transform = { translate, rotate, scale }` or `{ matrix = [16] }`.
/// Applied as `translate · rotate · scale`; `rotate` is Euler degrees about
/// X, then Y, then Z. `matrix` is row-major with the translation in the
/// last column, as pbrt's `Transform [...]` reads when transposed.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TransformSettings {
    pub translate: Option<[f32; 3]>,
    pub rotate: Option<[f32; 3]>,
    pub scale: Option<[f32; 3]>,
    pub matrix: Option<Vec<f32>>,
}

impl TransformSettings {
    /// The object-to-world affine map, validated.
    pub fn to_affine(&self, field: &str) -> Result<glam::Affine3A> {
        use glam::{Affine3A, Mat4, Quat, Vec3};
        if let Some(m) = &self.matrix {
            if self.translate.is_some() || self.rotate.is_some() || self.scale.is_some() {
                return Err(Error::setting(
                    format!("{field}.matrix"),
                    "cannot be combined with translate/rotate/scale",
                ));
            }
            if m.len() != 16 {
                return Err(Error::setting(
                    format!("{field}.matrix"),
                    format!("needs 16 numbers, got {}", m.len()),
                ));
            }
            if m.iter().any(|v| !v.is_finite()) {
                return Err(Error::setting(format!("{field}.matrix"), "not finite"));
            }
            // An affine map: the last row must be 0 0 0 1 (no projection).
            if m[12..16] != [0.0, 0.0, 0.0, 1.0] {
                return Err(Error::setting(
                    format!("{field}.matrix"),
                    format!("last row must be [0, 0, 0, 1], got {:?}", &m[12..16]),
                ));
            }
            let mut a = [0f32; 16];
            a.copy_from_slice(m);
            let mat = Mat4::from_cols_array(&a).transpose();
            let aff = Affine3A::from_mat4(mat);
            if aff.matrix3.determinant().abs() < 1e-12 {
                return Err(Error::setting(format!("{field}.matrix"), "is singular"));
            }
            return Ok(aff);
        }
        let t = self.translate.unwrap_or([0.0; 3]);
        let r = self.rotate.unwrap_or([0.0; 3]);
        let s = self.scale.unwrap_or([1.0; 3]);
        finite3(&format!("{field}.translate"), t)?;
        finite3(&format!("{field}.rotate"), r)?;
        finite3(&format!("{field}.scale"), s)?;
        // The same singularity test as `matrix` (a zero or vanishing factor).
        if (s[0] * s[1] * s[2]).abs() < 1e-12 {
            return Err(Error::setting(
                format!("{field}.scale"),
                format!("{s:?} is singular"),
            ));
        }
        let q = Quat::from_euler(
            glam::EulerRot::ZYX,
            r[2].to_radians(),
            r[1].to_radians(),
            r[0].to_radians(),
        );
        Ok(Affine3A::from_scale_rotation_translation(
            Vec3::from(s),
            q,
            Vec3::from(t),
        ))
    }
}

/// A finite point or vector within `limits::MAX_COORD` (a coordinate of
/// 1e20 overflows every product of two coordinates to inf).
pub fn finite3(field: &str, v: [f32; 3]) -> Result<()> {
    use crate::limits::MAX_COORD;
    if !v.iter().all(|x| x.is_finite()) {
        return Err(Error::setting(field, format!("must be finite, got {v:?}")));
    }
    if v.iter().any(|x| x.abs() > MAX_COORD) {
        return Err(Error::setting(
            field,
            format!("must be finite and within ±{MAX_COORD:e}, got {v:?}"),
        ));
    }
    Ok(())
}

/// A coefficient or radiance: finite, >= 0 and at most `limits::MAX_VALUE`.
pub fn non_negative3(field: &str, v: [f32; 3]) -> Result<()> {
    use crate::limits::MAX_VALUE;
    if v.iter()
        .all(|x| x.is_finite() && *x >= 0.0 && *x <= MAX_VALUE)
    {
        Ok(())
    } else {
        Err(Error::setting(
            field,
            format!("must be finite and >= 0, at most {MAX_VALUE:e}, got {v:?}"),
        ))
    }
}

/// A scale factor: finite, >= 0 and at most `limits::MAX_VALUE`.
pub fn scale_factor(field: &str, v: f32) -> Result<()> {
    use crate::limits::MAX_VALUE;
    if v.is_finite() && (0.0..=MAX_VALUE).contains(&v) {
        Ok(())
    } else {
        Err(Error::setting(
            field,
            format!("must be finite and >= 0, at most {MAX_VALUE:e}, got {v}"),
        ))
    }
}

pub fn positive(field: &str, v: f32) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(Error::setting(field, format!("must be > 0, got {v}")))
    }
}
