//! A scene file's `[[volume]]` entry into a region, in the three steps a
//! USD stage's Volume (import/usd/volume.rs) shares: `check_volume` (keys,
//! coefficients, extent), the density (`volume_density`: raw, VDB,
//! exponential or constant), and `assemble_region` (emission, colour grids,
//! transform); or, when its grid is a VDB level set, a surface
//! (`level_set_entry`).

use std::path::{Path, PathBuf};

use glam::{Affine3A, Vec3A};

use crate::error::{Error, Result};
use crate::fs::read_hashed;
use crate::import::assets::AssetRoot;
use crate::import::raw::{self, RawSpec};
use crate::import::scene_checks::check_region_range;
use crate::import::scene_levelset;
use crate::math::Bounds3;
use crate::phase::PhaseFunction;
use crate::scene::emission::{EmissionContext, EmissionGrid};
use crate::scene::file::{DensitySource, PhaseKind, VolumeEntry, VolumeKind};
use crate::scene::fire::FireSyntax;
use crate::scene::settings::{finite3, non_negative3};
use crate::scene::LevelSetSurface;
use crate::scene::*;
use crate::volume::{ColourGrids, Density, Emission, ExponentialDensity, Region, RegionMotion};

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
    notices: &mut Notices,
) -> Result<Region> {
    let c = check_volume(v, field, path)?;
    let (density, vdb) = volume_density_in(&c, base, root, hash)?;
    // The emission's grids are streamed from the density's file.
    let load = |name: &str, key: &str| -> Result<EmissionGrid> {
        match &vdb {
            Some(vp) => crate::import::read_density(vp, Some(name))
                .map(|r| crate::import::vdb::emission_grid(vp, r))
                .map_err(|e| e.for_key(key)),
            None => Err(Error::invalid(
                path,
                key,
                "grid names belong to vdb sources (a homogeneous, exponential or raw \
                 volume takes temperature = K)",
            )),
        }
    };
    assemble_region(
        &c,
        density,
        vdb.as_deref(),
        FireSyntax::Scene,
        notices,
        load,
    )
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
    /// The pose at the frame, and the transform keys moving it (empty:
    /// one placement).
    pub to_world: Affine3A,
    pub keys: Vec<(f32, Affine3A)>,
}

/// A volume's density and its extent in volume space.
pub struct VolumeDensity {
    pub density: Density,
    pub extent: Bounds3,
    /// The extent is the grid's own box (no min/max given), which a grid
    /// that glows where the density is zero widens.
    pub grow: bool,
    /// The warning for a density grid that is empty space.
    pub empty: Option<String>,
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
    crate::scene::settings::scale_factor(&set("velocity_scale"), v.velocity_scale).map_err(wrap)?;
    let (to_world, keys) = v.transform.resolve(&set("transform")).map_err(wrap)?;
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
        only("as_fog", v.as_fog, "non-grid")?;
        only("material", v.material.is_some(), "non-grid")?;
        only("density", v.density.is_some(), "non-grid")?;
        only("emission_grid", v.emission_grid.is_some(), "non-grid")?;
        only("velocity_grid", v.velocity_grid.is_some(), "non-grid")?;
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
        keys,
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
        empty: None,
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
            let (density, vdb, file_ext, empty) = load_grid(v, src, field, path, base, root, hash)?;
            let d = VolumeDensity {
                density,
                extent: user.unwrap_or(file_ext),
                grow: user.is_none(),
                empty,
            };
            (d, vdb)
        }
    })
}

/// The region of a checked entry and its density: the emission model
/// (`emission = {...}`, `emission_grid`, else `le × density`) with the
/// grids it names from `load(name, key)` (`key` names the asking field).
/// Empty grids and the fire units' notes go to `notices`, said in `syntax`.
pub fn assemble_region(
    c: &CheckedVolume,
    d: VolumeDensity,
    vdb: Option<&Path>,
    syntax: FireSyntax,
    notices: &mut Notices,
    load: impl FnMut(&str, &str) -> Result<EmissionGrid>,
) -> Result<Region> {
    let (v, field, path) = (c.entry, c.field, c.path);
    if let Some(w) = &d.empty {
        notices.warn(w.clone());
    }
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
        Some(e) => {
            let mut cx = EmissionContext {
                file: path,
                syntax,
                notices,
            };
            e.to_emission(field, le, k, &mut cx, load)
                .map_err(|e| e.in_file(path))?
        }
    };
    let colour = load_colour(v, vdb, &emission, field, path, notices)?;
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
        motion: RegionMotion {
            keys: c.keys.clone(),
            velocity: match vdb {
                Some(vp) if v.kind == VolumeKind::Grid => crate::import::velocity::load(
                    vp,
                    v.velocity_grid.as_deref(),
                    v.velocity_scale,
                    &set("velocity_grid"),
                )?,
                _ => None,
            },
        },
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
    notices: &mut Notices,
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
    let mut read = |name: &str, k: &str| match vdb {
        Some(vp) => {
            let g = crate::import::read_colour_grid(vp, name, &key(k))?;
            // No colour data: C = 0 everywhere, as away from active voxels.
            if let Some(why) = g.emptiness() {
                let what = "its colour is 0 everywhere";
                notices.warn(crate::scene::empty_grid_line(vp, name, &why, what));
            }
            Ok(g)
        }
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

/// The density, its VDB file, its default extent and the warning for an
/// empty one.
type Loaded = (Density, Option<PathBuf>, Bounds3, Option<String>);

fn load_grid(
    v: &VolumeEntry,
    src: &DensitySource,
    field: &str,
    path: &Path,
    base: &Path,
    root: &AssetRoot,
    hash: &mut u64,
) -> Result<Loaded> {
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
            let empty = g.empty_warning(&rp);
            Ok((Density::Dense(g.grid), None, ext, empty))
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
            let (d, b, empty) =
                crate::import::load_vdb_density_file(&vp, src.grid.as_deref(), hash)
                    .map_err(|e| e.for_key(&dfield))?;
            Ok((d, Some(vp), b, empty))
        }
        _ => Err(Error::invalid(
            path,
            dfield,
            "give exactly one of raw = \"...\" or vdb = \"...\"",
        )),
    }
}

/// A `[[volume]]` entry as a surface when its grid is a VDB level set and
/// it does not ask for `as_fog`; None for every other entry (a region).
/// The entry's fog keys do not apply to a surface: each given is named in
/// one warning.
pub fn level_set_entry(
    v: &VolumeEntry,
    field: &str,
    path: &Path,
    base: &Path,
    root: &AssetRoot,
    hash: &mut u64,
    warnings: &mut Vec<String>,
) -> Result<Option<LevelSetSurface>> {
    let set = |f: &str| format!("{field}.{f}");
    let vdb = match (&v.kind, &v.density) {
        (VolumeKind::Grid, Some(d)) => d.vdb.as_ref().filter(|_| d.raw.is_none()),
        _ => None,
    };
    let Some(vdb) = vdb else {
        // check_volume refuses both keys on other kinds; a raw grid is fog.
        if v.kind == VolumeKind::Grid {
            for (key, on) in [("as_fog", v.as_fog), ("material", v.material.is_some())] {
                if on {
                    return Err(Error::invalid(
                        path,
                        set(key),
                        "applies to VDB level sets only (density = { vdb = ... })",
                    ));
                }
            }
        }
        return Ok(None);
    };
    let grid = v.density.as_ref().and_then(|d| d.grid.as_deref());
    let vp = root.resolve(base, vdb, path, &set("density.vdb"))?;
    let level_set =
        scene_levelset::is_level_set(&vp, grid).map_err(|e| e.for_key(&set("density")))?;
    if !level_set || v.as_fog {
        if v.material.is_some() {
            return Err(Error::invalid(
                path,
                set("material"),
                if level_set {
                    "a level set rendered as fog (as_fog = true) has no surface material"
                } else {
                    "applies to VDB level sets rendered as surfaces; this grid is fog"
                },
            ));
        }
        return Ok(None);
    }
    let (to_world, keys) = v
        .transform
        .resolve(&set("transform"))
        .map_err(|e| e.in_file(path))?;
    if !keys.is_empty() {
        return Err(Error::invalid(
            path,
            set("transform"),
            "a level set drawn as a surface does not move yet: give one transform",
        ));
    }
    let mut s = scene_levelset::load(
        &vp,
        grid,
        &to_world,
        v.name.as_deref(),
        field,
        hash,
        warnings,
    )
    .map_err(|e| e.for_key(&set("density")))?;
    if let Some(m) = &v.material {
        s.material = m
            .to_material(&set("material"))
            .map_err(|e| e.in_file(path))?;
    }
    let fog_keys = [
        ("sigma_a", v.sigma_a != [0.0; 3]),
        ("sigma_s", v.sigma_s != [0.0; 3]),
        ("le", v.le != [0.0; 3]),
        ("density_scale", v.density_scale != 1.0),
        (
            "phase",
            v.phase.kind != PhaseKind::Isotropic || v.phase.g.is_some() || v.phase.k.is_some(),
        ),
        ("emission", v.emission.is_some()),
        ("emission_grid", v.emission_grid.is_some()),
        ("albedo_grid", v.albedo_grid.is_some()),
        ("emission_color_grid", v.emission_color_grid.is_some()),
        ("min", v.min.is_some()),
        ("max", v.max.is_some()),
    ];
    let given: Vec<&str> = fog_keys.iter().filter(|k| k.1).map(|k| k.0).collect();
    if !given.is_empty() {
        warnings.push(format!(
            "{}: {field}: grid is a level set, rendered as an opaque surface: {} \
             do(es) not apply (as_fog = true renders its interior as fog)",
            path.display(),
            given.join(", ")
        ));
    }
    Ok(Some(s))
}
