//! The scene file: TOML, the scene IR's text form. Every table maps 1:1 onto
//! an IR settings struct; unknown keys are errors; relative paths resolve
//! against the scene file's folder.

use std::path::{Path, PathBuf};

use glam::{Affine3A, Vec3A};
use serde::Deserialize;

use crate::error::{Error, Result};
use crate::import::raw::{self, RawSpec};
use crate::math::Bounds3;
use crate::phase::PhaseFunction;
use crate::scene::settings::{finite3, non_negative3};
use crate::scene::*;
use crate::volume::{Density, ExponentialDensity, Region};

/// The scene file's tables as written (before any file they name is read).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    pub camera: CameraSettings,
    pub film: FilmSettings,
    #[serde(default)]
    pub integrator: IntegratorSettings,
    #[serde(default)]
    pub background: BackgroundSettings,
    #[serde(default)]
    pub volume: Vec<VolumeEntry>,
    #[serde(default)]
    pub light: Vec<LightSettings>,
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
    pub min: Option<[f32; 3]>,
    pub max: Option<[f32; 3]>,
    #[serde(default)]
    pub transform: TransformSettings,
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
    /// VDB grids: a second grid of the same file that scales `le`.
    pub emission_grid: Option<String>,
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
        p.validate().map_err(|e| match e {
            Error::Setting { message, .. } => Error::setting(format!("{field}.g"), message),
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
    #[serde(default)]
    pub transform: TransformSettings,
    pub material: Option<MaterialSettings>,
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

/// Read and validate a scene file into the IR.
pub fn load_scene(path: &Path) -> Result<Scene> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let base = path.parent().unwrap_or(Path::new(""));
    parse_scene(&text, path, base)
}

/// Parse scene text; `path` names it in errors, `base` resolves relative paths.
pub fn parse_scene(text: &str, path: &Path, base: &Path) -> Result<Scene> {
    let file = parse_tables(text, path)?;
    let mut hash = crate::scene::fnv1a(crate::scene::FNV_OFFSET, text.as_bytes());
    let mut volumes = Vec::new();
    for (i, v) in file.volume.iter().enumerate() {
        let field = format!("volume[{i}]");
        volumes.push(load_volume(v, &field, path, base, &mut hash)?);
    }
    let mut meshes = Vec::new();
    let mut lights = file.light.clone();
    for (i, m) in file.mesh.iter().enumerate() {
        let field = format!("mesh[{i}]");
        let loaded = crate::import::load_mesh_entry(m, &field, base, &mut hash)
            .map_err(|e| e.in_file(path))?;
        meshes.extend(loaded.meshes);
        lights.extend(loaded.lights);
    }
    for (i, l) in lights.iter().enumerate() {
        crate::light::validate(l, &format!("light[{i}]")).map_err(|e| e.in_file(path))?;
    }
    let scene = Scene {
        camera: file.camera,
        film: file.film,
        integrator: file.integrator,
        background: file.background,
        volumes,
        lights,
        meshes,
        hash,
    };
    scene.validate().map_err(|e| e.in_file(path))?;
    Ok(scene)
}

/// The scene file's tables (`path` names it in errors), nothing read yet.
pub fn parse_tables(text: &str, path: &Path) -> Result<SceneFile> {
    toml::from_str(text).map_err(|e| {
        let msg = e.message().to_string();
        let loc = e
            .span()
            .map(|s| {
                let line = text[..s.start].matches('\n').count() + 1;
                format!(" (line {line})")
            })
            .unwrap_or_default();
        Error::invalid(path, "scene", format!("{msg}{loc}"))
    })
}

fn resolve(base: &Path, p: &Path) -> PathBuf {
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        base.join(p)
    }
}

/// Fold a referenced file's bytes into the scene hash.
pub fn hash_file(hash: &mut u64, path: &Path) -> Result<()> {
    read_hashed(hash, path).map(|_| ())
}

/// Read a referenced file once: its bytes, folded into the scene hash too.
pub fn read_hashed(hash: &mut u64, path: &Path) -> Result<Vec<u8>> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    *hash = crate::scene::fnv1a(*hash, &bytes);
    Ok(bytes)
}

/// One `[[volume]]` entry into a region; `field` names it in errors, `base`
/// resolves its grid paths, and every file read goes into `hash`.
pub fn load_volume(
    v: &VolumeEntry,
    field: &str,
    path: &Path,
    base: &Path,
    hash: &mut u64,
) -> Result<Region> {
    let set = |f: &str| format!("{field}.{f}");
    let (phase, to_world) = check_volume(v, field, path)?;
    let only = |name: &str, present: bool, kind: &str| -> Result<()> {
        if present {
            Err(Error::invalid(
                path,
                set(name),
                format!("is not a key of a {kind} volume"),
            ))
        } else {
            Ok(())
        }
    };
    if v.kind != VolumeKind::Exponential {
        only("a", v.a.is_some(), "non-exponential")?;
        only("b", v.b.is_some(), "non-exponential")?;
        only("up", v.up.is_some(), "non-exponential")?;
    }
    if v.kind != VolumeKind::Grid {
        only("density", v.density.is_some(), "non-grid")?;
        only("emission_grid", v.emission_grid.is_some(), "non-grid")?;
    }
    let extent_from_keys = || extent_keys(v, field, path);
    let (density, emission, extent) = match v.kind {
        VolumeKind::Homogeneous => {
            let ext = extent_from_keys()?.ok_or_else(|| {
                Error::invalid(path, set("min"), "a homogeneous volume needs min and max")
            })?;
            (Density::Constant, None, ext)
        }
        VolumeKind::Exponential => {
            let ext = extent_from_keys()?.ok_or_else(|| {
                Error::invalid(path, set("min"), "an exponential volume needs min and max")
            })?;
            let a = v.a.unwrap_or(1.0);
            let b = v.b.unwrap_or(1.0);
            if !(a.is_finite() && a >= 0.0) {
                return Err(Error::invalid(
                    path,
                    set("a"),
                    format!("must be >= 0, got {a}"),
                ));
            }
            if !b.is_finite() {
                return Err(Error::invalid(
                    path,
                    set("b"),
                    format!("must be finite, got {b}"),
                ));
            }
            // A density growing with height must stay within f32 over the extent.
            let reach = ext.diagonal().length();
            if b < 0.0 && -b * reach > 80.0 {
                return Err(Error::invalid(
                    path,
                    set("b"),
                    format!(
                        "{b} grows the density by e^{:.0} across the extent (limit e^80)",
                        -b * reach
                    ),
                ));
            }
            let up = Vec3A::from(v.up.unwrap_or([0.0, 1.0, 0.0]));
            if !up.is_finite() || up.length_squared() == 0.0 {
                return Err(Error::invalid(path, set("up"), "must be a non-zero vector"));
            }
            let e = ExponentialDensity {
                a,
                b,
                up: up.normalize(),
            };
            (Density::Exponential(e), None, ext)
        }
        VolumeKind::Grid => {
            let src = v.density.as_ref().ok_or_else(|| {
                Error::invalid(
                    path,
                    set("density"),
                    "a grid volume needs density = { raw = ... } or { vdb = ... }",
                )
            })?;
            load_grid(v, src, field, path, base, hash, extent_from_keys()?)?
        }
    };
    Ok(assemble_region(
        v, phase, to_world, density, emission, extent,
    ))
}

/// The checks of an entry's coefficients, phase and transform, done before
/// any grid is read: its phase function and volume → world map.
pub fn check_volume(
    v: &VolumeEntry,
    field: &str,
    path: &Path,
) -> Result<(PhaseFunction, Affine3A)> {
    let set = |f: &str| format!("{field}.{f}");
    let wrap = |e: Error| e.in_file(path);
    non_negative3(&set("sigma_a"), v.sigma_a).map_err(wrap)?;
    non_negative3(&set("sigma_s"), v.sigma_s).map_err(wrap)?;
    non_negative3(&set("le"), v.le).map_err(wrap)?;
    if !(v.density_scale.is_finite() && v.density_scale >= 0.0) {
        return Err(Error::invalid(
            path,
            set("density_scale"),
            format!("must be finite and >= 0, got {}", v.density_scale),
        ));
    }
    let phase = v.phase.to_phase(&set("phase")).map_err(wrap)?;
    let to_world = v.transform.to_affine(&set("transform")).map_err(wrap)?;
    Ok((phase, to_world))
}

/// The entry's `min`/`max` extent, checked (None when neither is given).
pub fn extent_keys(v: &VolumeEntry, field: &str, path: &Path) -> Result<Option<Bounds3>> {
    let set = |f: &str| format!("{field}.{f}");
    let wrap = |e: Error| e.in_file(path);
    match (v.min, v.max) {
        (None, None) => Ok(None),
        (Some(lo), Some(hi)) => {
            finite3(&set("min"), lo).map_err(wrap)?;
            finite3(&set("max"), hi).map_err(wrap)?;
            if (0..3).any(|i| !(hi[i] > lo[i])) {
                return Err(Error::invalid(
                    path,
                    set("max"),
                    format!("must exceed min on every axis: min {lo:?}, max {hi:?}"),
                ));
            }
            Ok(Some(Bounds3::new(Vec3A::from(lo), Vec3A::from(hi))))
        }
        _ => Err(Error::invalid(
            path,
            set(if v.min.is_none() { "min" } else { "max" }),
            "min and max go together",
        )),
    }
}

/// The region of a checked entry (`check_volume`) and its loaded densities.
pub fn assemble_region(
    v: &VolumeEntry,
    phase: PhaseFunction,
    to_world: Affine3A,
    density: Density,
    emission: Option<Density>,
    extent: Bounds3,
) -> Region {
    // σ(p) = scale·density(p)·σ_base: scaling the base values is the same
    // and leaves shared grid data untouched. Le follows the density unless a
    // separate emission grid drives it.
    let k = v.density_scale;
    let le_scale = if emission.is_some() { 1.0 } else { k };
    Region {
        density,
        emission,
        extent,
        to_world,
        sigma_a: Vec3A::from(v.sigma_a) * k,
        sigma_s: Vec3A::from(v.sigma_s) * k,
        le: Vec3A::from(v.le) * le_scale,
        phase,
    }
}

fn load_grid(
    v: &VolumeEntry,
    src: &DensitySource,
    field: &str,
    path: &Path,
    base: &Path,
    hash: &mut u64,
    extent: Option<Bounds3>,
) -> Result<(Density, Option<Density>, Bounds3)> {
    let dfield = format!("{field}.density");
    match (&src.raw, &src.vdb) {
        (Some(raw_path), None) => {
            if src.grid.is_some() || v.emission_grid.is_some() {
                return Err(Error::invalid(
                    path,
                    format!("{dfield}.grid"),
                    "grid names belong to vdb sources",
                ));
            }
            let rp = resolve(base, raw_path);
            let side = raw::read_sidecar(&rp)?.unwrap_or_default();
            let spec = src.spec.over(&side);
            let bytes = read_hashed(hash, &rp)?;
            let g = raw::load_raw_from(&rp, &bytes, &spec, &dfield)?;
            let ext = extent.unwrap_or(Bounds3::new(Vec3A::from(g.min), Vec3A::from(g.max)));
            Ok((Density::Dense(g.grid), None, ext))
        }
        (None, Some(vdb_path)) => {
            if src.spec != RawSpec::default() {
                return Err(Error::invalid(
                    path,
                    format!("{dfield}.dims"),
                    "raw keys (dims, dtype, ...) do not apply to a vdb source",
                ));
            }
            let vp = resolve(base, vdb_path);
            let bytes = read_hashed(hash, &vp)?;
            let (d, e, b) = crate::import::load_vdb_density(
                &vp,
                &bytes,
                src.grid.as_deref(),
                v.emission_grid.as_deref(),
            )?;
            Ok((d, e, extent.unwrap_or(b)))
        }
        _ => Err(Error::invalid(
            path,
            dfield,
            "give exactly one of raw = \"...\" or vdb = \"...\"",
        )),
    }
}
