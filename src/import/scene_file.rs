//! The scene file: TOML, the scene IR's text form. Every table maps 1:1 onto
//! an IR settings struct; unknown keys are errors; relative paths resolve
//! against the scene file's folder.

use std::path::{Path, PathBuf};

use glam::{Affine3A, Vec3A};
use serde::Deserialize;

use crate::error::{Error, Result};
use crate::import::assets::AssetRoot;
use crate::import::raw::{self, RawSpec};
use crate::import::scene_checks::{check_array_lengths, check_region_range, toml_error};
use crate::math::Bounds3;
use crate::phase::PhaseFunction;
use crate::scene::settings::{finite3, non_negative3};
use crate::scene::*;
use crate::volume::{ColourGrids, Density, Emission, ExponentialDensity, Region};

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
    /// The emission model; without one the volume emits `le × density`.
    pub emission: Option<EmissionSettings>,
    /// VDB grids: a second grid of the same file that scales `le` (the
    /// older spelling of `emission = { kind = "grid", grid = ... }`).
    pub emission_grid: Option<String>,
    /// VDB grids: a vec3 grid (`Cd`) tinting σs per channel, σt unchanged.
    pub albedo_grid: Option<String>,
    /// VDB grids: a vec3 grid multiplying the emission per channel.
    pub emission_color_grid: Option<String>,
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
    /// Object name (Cryptomatte) for every mesh of the file; default: the
    /// file's own object/node names.
    pub name: Option<String>,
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

/// Read and validate a scene file into the IR, its assets wherever it says
/// (the CLI confines them with `load_scene_in`).
pub fn load_scene(path: &Path) -> Result<Scene> {
    load_scene_in(path, &AssetRoot::any())
}

/// `load_scene` with assets allowed only under `root`.
pub fn load_scene_in(path: &Path, root: &AssetRoot) -> Result<Scene> {
    let text = crate::import::assets::read_text(path)?;
    let base = path.parent().unwrap_or(Path::new(""));
    parse_scene_in(&text, path, base, root)
}

/// Parse scene text; `path` names it in errors, `base` resolves relative
/// paths (assets anywhere, as `load_scene`).
pub fn parse_scene(text: &str, path: &Path, base: &Path) -> Result<Scene> {
    parse_scene_in(text, path, base, &AssetRoot::any())
}

/// `parse_scene` with assets allowed only under `root`.
pub fn parse_scene_in(text: &str, path: &Path, base: &Path, root: &AssetRoot) -> Result<Scene> {
    let file = parse_tables(text, path)?;
    let mut hash = crate::scene::fnv1a(crate::scene::FNV_OFFSET, text.as_bytes());
    let mut volumes = Vec::new();
    for (i, v) in file.volume.iter().enumerate() {
        let field = format!("volume[{i}]");
        volumes.push(load_volume(v, &field, path, base, root, &mut hash)?);
    }
    let mut meshes = Vec::new();
    let mut lights: Vec<LightSettings> = file.light.iter().map(|l| l.light.clone()).collect();
    let mut light_names: Vec<LightName> = file
        .light
        .iter()
        .map(|l| LightName {
            name: l.name.clone(),
            group: l.group.clone(),
        })
        .collect();
    let mut warnings = Vec::new();
    let mut file_camera = None;
    for (i, m) in file.mesh.iter().enumerate() {
        let field = format!("mesh[{i}]");
        let loaded = crate::import::load_mesh_entry(m, &field, base, root, &mut hash)
            .map_err(|e| e.in_file(path))?;
        meshes.extend(loaded.meshes);
        light_names.resize(lights.len(), LightName::default());
        light_names.extend(loaded.light_names);
        lights.extend(loaded.lights);
        light_names.resize(lights.len(), LightName::default());
        warnings.extend(loaded.warnings);
        file_camera = file_camera.or(loaded.camera);
    }
    // Without [camera], the first glTF camera of the [[mesh]] entries.
    let camera = match (file.camera, file_camera) {
        (Some(c), _) => c,
        (None, Some(c)) => {
            c.to_camera_settings(file.film.width as f32 / file.film.height.max(1) as f32)
        }
        (None, None) => {
            return Err(Error::invalid(
                path,
                "camera",
                "missing: give [camera], or a [[mesh]] glTF file that has a camera",
            ))
        }
    };
    for (i, l) in lights.iter_mut().enumerate() {
        // With radiance too, validation below reports the clash instead.
        if let LightSettings::Environment {
            map: Some(m),
            radiance: None,
            image,
            ..
        } = l
        {
            let field = format!("light[{i}].map");
            let mp = root.resolve(base, m, path, &field)?;
            let img = crate::import::envmap::load_envmap(&mp, &field, &mut hash)?;
            *image = Some(std::sync::Arc::new(img));
        }
        crate::light::validate(l, &format!("light[{i}]")).map_err(|e| e.in_file(path))?;
    }
    let scene = Scene {
        camera,
        film: file.film,
        integrator: file.integrator,
        background: file.background,
        volumes,
        lights,
        light_names,
        meshes,
        hash,
        warnings,
        notes: Vec::new(),
    };
    scene.validate().map_err(|e| e.in_file(path))?;
    Ok(scene)
}

/// The scene file's tables (`path` names it in errors), nothing read yet;
/// arrays longer than their keys take are refused (`check_array_lengths`).
pub fn parse_tables(text: &str, path: &Path) -> Result<SceneFile> {
    let value: toml::Table = toml::from_str(text).map_err(|e| toml_error(e, text, path))?;
    check_array_lengths(&toml::Value::Table(value), "", path)?;
    toml::from_str(text).map_err(|e| toml_error(e, text, path))
}

/// Fold a referenced file's bytes into the scene hash.
pub fn hash_file(hash: &mut u64, path: &Path) -> Result<()> {
    read_hashed(hash, path).map(|_| ())
}

/// Read a referenced file once: its bytes, folded into the scene hash too.
pub fn read_hashed(hash: &mut u64, path: &Path) -> Result<Vec<u8>> {
    let bytes = crate::import::assets::read_capped(path, crate::limits::MAX_BINARY_BYTES)?;
    *hash = crate::scene::fnv1a(*hash, &bytes);
    Ok(bytes)
}

/// One `[[volume]]` entry into a region; `field` names it in errors, `base`
/// resolves its grid paths, and every file read goes into `hash`. Three
/// steps, which a stage's Volume (import/usd/volume.rs) shares:
/// `check_volume`, the density (`volume_density` here), `assemble_region`.
pub fn load_volume(
    v: &VolumeEntry,
    field: &str,
    path: &Path,
    base: &Path,
    root: &AssetRoot,
    hash: &mut u64,
) -> Result<Region> {
    let c = check_volume(v, field, path)?;
    let (density, vdb) = volume_density_in(&c, base, root, hash)?;
    // The emission's grids are streamed from the density's file.
    let load = |name: &str, key: &str| -> Result<Density> {
        match &vdb {
            Some(vp) => Ok(Density::Sparse(
                crate::import::vdb::read_grid(vp, Some(name)).map_err(|e| e.for_key(key))?,
            )),
            None => Err(Error::invalid(
                path,
                key,
                "grid names belong to vdb sources (a homogeneous, exponential or raw \
                 volume takes temperature = K)",
            )),
        }
    };
    assemble_region(&c, density, vdb.as_deref(), load)
}

/// A `[[volume]]` entry whose coefficients, phase, transform and keys passed
/// `check_volume`; nothing it names has been read.
pub struct CheckedVolume<'a> {
    pub entry: &'a VolumeEntry,
    /// The entry in errors: `volume[0]`.
    pub field: &'a str,
    /// The file errors name.
    pub path: &'a Path,
    pub phase: PhaseFunction,
    pub to_world: Affine3A,
}

/// A volume's density and its extent in volume space.
pub struct VolumeDensity {
    pub density: Density,
    pub extent: Bounds3,
    /// The extent is the grid's own box (no min/max given), which a grid
    /// that glows where the density is zero widens.
    pub grow: bool,
}

/// The checks of an entry done before any file it names is read:
/// coefficients, phase, transform, and the keys its kind takes.
pub fn check_volume<'a>(
    v: &'a VolumeEntry,
    field: &'a str,
    path: &'a Path,
) -> Result<CheckedVolume<'a>> {
    let set = |f: &str| format!("{field}.{f}");
    let wrap = |e: Error| e.in_file(path);
    non_negative3(&set("sigma_a"), v.sigma_a).map_err(wrap)?;
    non_negative3(&set("sigma_s"), v.sigma_s).map_err(wrap)?;
    non_negative3(&set("le"), v.le).map_err(wrap)?;
    crate::scene::settings::scale_factor(&set("density_scale"), v.density_scale).map_err(wrap)?;
    // The products the render uses, not only the inputs.
    for (key, c) in [("sigma_a", v.sigma_a), ("sigma_s", v.sigma_s), ("le", v.le)] {
        let scaled = c.map(|x| x * v.density_scale);
        if scaled.iter().any(|x| !(*x <= crate::limits::MAX_VALUE)) {
            return Err(Error::invalid(
                path,
                set("density_scale"),
                format!(
                    "{} × {key} {c:?} exceeds {:e}",
                    v.density_scale,
                    crate::limits::MAX_VALUE
                ),
            ));
        }
    }
    let phase = v.phase.to_phase(&set("phase")).map_err(wrap)?;
    let to_world = v.transform.to_affine(&set("transform")).map_err(wrap)?;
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
        only("albedo_grid", v.albedo_grid.is_some(), "non-grid")?;
        only(
            "emission_color_grid",
            v.emission_color_grid.is_some(),
            "non-grid",
        )?;
    }
    Ok(CheckedVolume {
        entry: v,
        field,
        path,
        phase,
        to_world,
    })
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

/// The density of a checked entry by its kind (a grid from its `density`
/// source), and the VDB file a grid came from (where its emission's grids
/// are).
pub fn volume_density(
    c: &CheckedVolume,
    base: &Path,
    hash: &mut u64,
) -> Result<(VolumeDensity, Option<PathBuf>)> {
    volume_density_in(c, base, &AssetRoot::any(), hash)
}

/// `volume_density` with grid files allowed only under `root`.
pub fn volume_density_in(
    c: &CheckedVolume,
    base: &Path,
    root: &AssetRoot,
    hash: &mut u64,
) -> Result<(VolumeDensity, Option<PathBuf>)> {
    let (v, field, path) = (c.entry, c.field, c.path);
    let set = |f: &str| format!("{field}.{f}");
    let extent_from_keys = || extent_keys(v, field, path);
    let fixed = |density: Density, extent: Bounds3| VolumeDensity {
        density,
        extent,
        grow: false,
    };
    Ok(match v.kind {
        VolumeKind::Homogeneous => {
            let ext = extent_from_keys()?.ok_or_else(|| {
                Error::invalid(path, set("min"), "a homogeneous volume needs min and max")
            })?;
            (fixed(Density::Constant, ext), None)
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
            (fixed(Density::Exponential(e), ext), None)
        }
        VolumeKind::Grid => {
            let src = v.density.as_ref().ok_or_else(|| {
                Error::invalid(
                    path,
                    set("density"),
                    "a grid volume needs density = { raw = ... } or { vdb = ... }",
                )
            })?;
            let user = extent_from_keys()?;
            let (density, vdb, file_ext) = load_grid(v, src, field, path, base, root, hash)?;
            let d = VolumeDensity {
                density,
                extent: user.unwrap_or(file_ext),
                grow: user.is_none(),
            };
            (d, vdb)
        }
    })
}

/// The region of a checked entry and its density: the emission model
/// (`emission = {...}`, `emission_grid`, else `le × density`) with the
/// grids it names from `load(name, key)` (`key` names the asking field).
pub fn assemble_region(
    c: &CheckedVolume,
    d: VolumeDensity,
    vdb: Option<&Path>,
    load: impl FnMut(&str, &str) -> Result<Density>,
) -> Result<Region> {
    let (v, field, path) = (c.entry, c.field, c.path);
    let set = |f: &str| format!("{field}.{f}");
    // σ(p) = scale·density(p)·σ_base: scaling the base values is the same
    // and leaves shared grid data untouched. Le follows the density (and its
    // scale) unless the emission model reads another grid.
    let k = v.density_scale;
    let le = Vec3A::from(v.le);
    let settings = match (&v.emission, &v.emission_grid) {
        (Some(_), Some(_)) => {
            return Err(Error::invalid(
                path,
                set("emission_grid"),
                "give emission = { ... } or emission_grid, not both",
            ))
        }
        (Some(e), None) => Some(e.clone()),
        (None, Some(name)) => Some(EmissionSettings::grid(name)),
        (None, None) => None,
    };
    let emission = match settings {
        None => Emission::density(le * k),
        Some(e) => e
            .to_emission(field, le, k, load)
            .map_err(|e| e.in_file(path))?,
    };
    let colour = load_colour(v, vdb, &emission, field, path)?;
    // A grid that glows where the density is zero widens the default extent.
    let extent = match emission.glow_grid() {
        Some(Density::Sparse(g)) if d.grow => d.extent.union(&g.world_bounds()),
        _ => d.extent,
    };
    let region = Region {
        density: d.density,
        emission,
        extent,
        to_world: c.to_world,
        sigma_a: Vec3A::from(v.sigma_a) * k,
        sigma_s: Vec3A::from(v.sigma_s) * k,
        phase: c.phase,
        colour,
        name: v.name.clone().unwrap_or_default(),
    };
    check_region_range(&region, v, field, path)?;
    Ok(region)
}

/// `albedo_grid` and `emission_color_grid`: vec3 grids of the volume's VDB
/// (`volume::colour`), the same grid read once when both name it.
fn load_colour(
    v: &VolumeEntry,
    vdb: Option<&Path>,
    emission: &Emission,
    field: &str,
    path: &Path,
) -> Result<ColourGrids> {
    let key = |k: &str| format!("{field}.{k}");
    // A tint of nothing is a mistake, as grid emission of le = 0 is.
    if v.albedo_grid.is_some() && v.sigma_s == [0.0; 3] {
        return Err(Error::invalid(
            path,
            key("albedo_grid"),
            "tints sigma_s, which is 0",
        ));
    }
    if v.emission_color_grid.is_some() && emission.is_none() {
        return Err(Error::invalid(
            path,
            key("emission_color_grid"),
            "tints the emission, which is 0 (set le or emission)",
        ));
    }
    let read = |name: &str, k: &str| match vdb {
        Some(vp) => crate::import::vdb::read_colour_grid(vp, name, &key(k)),
        None => Err(Error::invalid(
            path,
            key(k),
            "colour grids are vec3 grids of a vdb source (density = { vdb = ... })",
        )),
    };
    let albedo = v
        .albedo_grid
        .as_deref()
        .map(|n| read(n, "albedo_grid"))
        .transpose()?;
    let emission = match (&v.emission_color_grid, &v.albedo_grid) {
        (Some(e), Some(a)) if e == a => albedo.clone(),
        (Some(e), _) => Some(read(e, "emission_color_grid")?),
        (None, _) => None,
    };
    Ok(ColourGrids { albedo, emission })
}

fn load_grid(
    v: &VolumeEntry,
    src: &DensitySource,
    field: &str,
    path: &Path,
    base: &Path,
    root: &AssetRoot,
    hash: &mut u64,
) -> Result<(Density, Option<PathBuf>, Bounds3)> {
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
            let rp = root.resolve(base, raw_path, path, &format!("{dfield}.raw"))?;
            let side = raw::read_sidecar(&rp)?.unwrap_or_default();
            let spec = src.spec.over(&side);
            // The file's size against its dims before a byte is read.
            raw::check_size(&rp, &spec, &dfield)?;
            let bytes = read_hashed(hash, &rp)?;
            let g = raw::load_raw_from(&rp, &bytes, &spec, &dfield)?;
            let ext = Bounds3::new(Vec3A::from(g.min), Vec3A::from(g.max));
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
            let vp = root.resolve(base, vdb_path, path, &format!("{dfield}.vdb"))?;
            // Streamed: the file is never held whole; the emission's grids
            // are streamed from the same file later.
            let (d, b) = crate::import::load_vdb_density_file(&vp, src.grid.as_deref(), hash)
                .map_err(|e| e.for_key(&dfield))?;
            Ok((d, Some(vp), b))
        }
        _ => Err(Error::invalid(
            path,
            dfield,
            "give exactly one of raw = \"...\" or vdb = \"...\"",
        )),
    }
}
