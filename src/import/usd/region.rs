//! The region of a UsdVol Volume (`volume::read` gives its prim): each
//! field's grid streamed from its file and placed, the density and emission
//! bound by name, and the entry put through the scene file's own checks and
//! assembly, so the same values make the same region.

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

use super::read::Reader;
use super::volume::{matrix16, phase_kind, FieldPrim, VolumePrim};
use crate::error::{Error, Result};
use crate::import::scene_volume::{self, VolumeDensity};
use crate::import::vdb::GridRead;
use crate::scene::emission::EmissionGrid;
use crate::scene::file::{DensitySource, PhaseSettings, VolumeEntry, VolumeKind};
use crate::scene::fire::FireSyntax;
use crate::scene::{EmissionKind, Notices, Placement, TransformKey, TransformSettings};
use crate::volume::{Density, Region};

/// The region of a Volume moving by `keys` (`VolumePrim::motion`; empty:
/// still at its pose at the frame); `le` is its base emission (after the caller's
/// defaults). Grids stream from their files (a .usdz's are read through the
/// stage's resolver), each file folded into `hash` once. The entry goes
/// through the scene file's own checks and assembly
/// (`scene_volume::check_volume`, `assemble_region`), so the same values make
/// the same region; only the grids come from the Volume's fields. `fire`
/// (the CLI's `--fire`) overrides a blackbody's `murk:emission:fire`;
/// empty grids, the fire units' notes and level-set fields (which stay fog,
/// as Storm reads every field as density) go to `notices`.
pub fn region(
    r: &Reader,
    v: &VolumePrim,
    keys: &[(f64, glam::DMat4)],
    le: [f32; 3],
    cache: &mut GridCache,
    fire: Option<&str>,
    notices: &mut Notices,
) -> Result<Region> {
    let prim = v.path.as_str();
    let layer = r.layer_of(prim);
    let mv = &v.murk;
    let density = v.fields.iter().find(|f| f.role == "density");
    // The Volume's world transform places every field (each grid's own
    // index-to-world comes on top, in the grid).
    let world = v.world_m;
    let mut entry = VolumeEntry {
        // Cryptomatte names a USD volume by its prim path.
        name: Some(v.path.clone()),
        kind: match mv.kind.as_str() {
            "homogeneous" => VolumeKind::Homogeneous,
            "exponential" => VolumeKind::Exponential,
            _ => VolumeKind::Grid,
        },
        min: mv.min,
        max: mv.max,
        transform: placement(&world, keys),
        sigma_a: mv.sigma_a,
        sigma_s: mv.sigma_s,
        le,
        phase: PhaseSettings {
            kind: phase_kind(r, prim, mv)?,
            g: mv.g,
            k: mv.k,
        },
        density: None,
        density_scale: mv.density_scale,
        emission: mv.emission.clone().map(|mut e| {
            if e.kind == EmissionKind::Blackbody && fire.is_some() {
                e.fire = fire.map(str::to_string);
            }
            e
        }),
        emission_grid: None,
        velocity_grid: None,
        velocity_scale: 1.0,
        albedo_grid: None,
        emission_color_grid: None,
        as_fog: false,
        material: None,
        a: mv.a,
        b: mv.b,
        up: mv.up,
    };
    // Errors of the scene file's checks name murk:* attributes.
    let field = format!("{prim}.murk");
    let fix = |e: Error| match e {
        Error::Invalid {
            path,
            field,
            message,
        } => {
            let (p, rest) = field.split_once('.').unwrap_or((&field, ""));
            let rest = rest
                .replace('.', ":")
                .replace("murk:transform:matrix", "xformOp");
            Error::Invalid {
                path,
                field: format!("{p}.{rest}"),
                message,
            }
        }
        other => other,
    };
    if let (Some(raw), VolumeKind::Grid) = (&mv.raw, entry.kind) {
        if raw.resolved.contains('[') {
            return Err(r.err(prim, "murk:density:raw inside a .usdz is not supported"));
        }
        entry.density = Some(DensitySource {
            raw: Some(PathBuf::from(&raw.resolved)),
            vdb: None,
            grid: None,
            spec: mv.raw_spec.clone(),
        });
    }
    let blackbody = mv.emission.as_ref().map(|e| e.kind) == Some(EmissionKind::Blackbody);
    if blackbody && mv.le.is_some_and(|l| l != [0.0; 3]) {
        return Err(r.err(
            &format!("{prim}.murk:le"),
            "blackbody emission (field:temperature) takes its colour from the temperature: \
             drop murk:le (murk:emission:intensity scales it), or author \
             murk:emission:kind = \"grid\" for le × the grid",
        ));
    }
    // Colour grids: the bound fields' grids, read from their file (one
    // file for both, as a scene file's colour keys read the density's).
    let mut colour_file: Option<std::path::PathBuf> = None;
    for (key, binding) in [
        ("albedo_grid", &mv.albedo_grid),
        ("emission_color_grid", &mv.emission_color_grid),
    ] {
        let Some(b) = binding else { continue };
        let at = format!("{prim}.murk:{key}");
        let f = v.fields.iter().find(|f| &f.binding == b).ok_or_else(|| {
            r.err(
                &at,
                format!("names field:{b}, which the Volume does not bind"),
            )
        })?;
        let file = std::path::PathBuf::from(&f.file.as_ref().expect("fields have files").resolved);
        match &colour_file {
            Some(c) if *c != file => return Err(r.err(&at, "colour grids must come from one file")),
            _ => colour_file = Some(file),
        }
        let name = Some(f.field_name.clone().unwrap_or_else(|| b.clone()));
        match key {
            "albedo_grid" => entry.albedo_grid = name,
            _ => entry.emission_color_grid = name,
        }
    }
    // The velocity (motion blur): field:vel, field:velocity or field:v,
    // its grid read from its file (the colour grids' file, when there are
    // colour grids: the scene file's keys read one file).
    if let Some(f) = v.fields.iter().find(|f| f.role == "velocity") {
        let at = format!("{prim}.field:{}", f.binding);
        let file = std::path::PathBuf::from(&f.file.as_ref().expect("fields have files").resolved);
        match &colour_file {
            Some(c) if *c != file => {
                return Err(r.err(
                    &at,
                    "a velocity field must come from the colour grids' file",
                ))
            }
            _ => colour_file = Some(file),
        }
        entry.velocity_grid = Some(f.field_name.clone().unwrap_or_else(|| f.binding.clone()));
    }
    let c = scene_volume::check_volume(&entry, &field, &layer).map_err(fix)?;
    let mut grids = FieldGrids {
        r,
        cache,
        warnings: Vec::new(),
    };
    let d = if entry.kind != VolumeKind::Grid || entry.density.is_some() {
        scene_volume::volume_density(&c, Path::new(""), &mut grids.cache.hash)
            .map_err(fix)?
            .0
    } else {
        let f = density.expect("read() refuses a grid Volume without a density");
        let (file, g) = grids.read(f)?;
        let user = scene_volume::extent_keys(&entry, &field, &layer).map_err(fix)?;
        VolumeDensity {
            extent: user.unwrap_or_else(|| g.grid.default_extent()),
            empty: crate::import::vdb::empty_density(&file, &g),
            density: Density::Sparse(g.grid),
            grow: user.is_none(),
        }
    };
    // The emission's grids: the Volume's fields, by binding name.
    let load = |name: &str, key: &str| -> Result<EmissionGrid> {
        let f = v.fields.iter().find(|f| f.binding == name).ok_or_else(|| {
            let bound: Vec<&str> = v.fields.iter().map(|f| f.binding.as_str()).collect();
            Error::invalid(
                &layer,
                key,
                format!(
                    "names field:{name}, which the Volume does not bind (its fields: {})",
                    if bound.is_empty() {
                        "none".to_string()
                    } else {
                        bound.join(", ")
                    }
                ),
            )
        })?;
        let (file, g) = grids.read(f)?;
        Ok(crate::import::vdb::emission_grid(&file, g))
    };
    let region = scene_volume::assemble_region(
        &c,
        d,
        colour_file.as_deref(),
        FireSyntax::Usd,
        notices,
        load,
    )
    .map_err(fix);
    notices.warnings.append(&mut grids.warnings);
    region
}

/// A Volume's `transform` as a scene file says it: its world matrix at
/// the frame, or its keys (times in frames from the frame, which time
/// codes are), so a moving Volume moves as a `[[volume]]` with the same keys.
pub(super) fn placement(world: &glam::DMat4, keys: &[(f64, glam::DMat4)]) -> Placement {
    if keys.is_empty() {
        return Placement::Fixed(TransformSettings {
            matrix: Some(matrix16(world)),
            ..TransformSettings::default()
        });
    }
    let mut out: Vec<TransformKey> = Vec::with_capacity(keys.len());
    for (t, m) in keys {
        let t = *t as f32;
        // Time samples closer than f32 can tell apart: the first stands.
        if out.last().is_some_and(|k| k.t >= t) {
            continue;
        }
        out.push(TransformKey {
            t,
            matrix: Some(matrix16(m)),
            ..TransformKey::default()
        });
    }
    Placement::Keys(out)
}

/// The grids read for a stage, by (resolved file, grid name): a field
/// shared by several Volumes, or a prototype's field under many instances,
/// is read once and its voxels shared (`SparseGrid` clones share them).
/// Each file is folded into the scene hash once.
pub struct GridCache {
    pub hash: u64,
    hashed: HashSet<String>,
    grids: HashMap<(String, String), (PathBuf, GridRead)>,
}

impl GridCache {
    pub fn new(hash: u64) -> GridCache {
        GridCache {
            hash,
            hashed: HashSet::new(),
            grids: HashMap::new(),
        }
    }
}

/// Reads the grids of a Volume's fields through the stage's cache,
/// warning about level sets.
struct FieldGrids<'a> {
    r: &'a Reader,
    cache: &'a mut GridCache,
    /// One line per level-set field, read as fog.
    warnings: Vec<String>,
}

impl FieldGrids<'_> {
    /// The grid of `f` and its file, from the cache or read.
    fn read(&mut self, f: &FieldPrim) -> Result<(PathBuf, GridRead)> {
        let a = f.file.as_ref().expect("fields have a filePath");
        let key = (a.resolved.clone(), grid_name(f));
        if let Some(g) = self.cache.grids.get(&key) {
            return Ok(g.clone());
        }
        let g = self.read_new(f)?;
        self.cache.grids.insert(key, g.clone());
        Ok(g)
    }

    /// The grid of `f` and its file: streamed from the file, or read through
    /// the stage's resolver when it is packaged (inside a .usdz).
    fn read_new(&mut self, f: &FieldPrim) -> Result<(PathBuf, GridRead)> {
        let a = f.file.as_ref().expect("fields have a filePath");
        let file = PathBuf::from(&a.resolved);
        let name = grid_name(f);
        let first = self.cache.hashed.insert(a.resolved.clone());
        let g = if file.is_file() {
            if first {
                crate::import::hash_file_streamed(&file, &mut self.cache.hash)?;
            }
            let class = crate::import::surface_class(&file, None, Some(&name));
            crate::import::read_density(&file, Some(&name)).map(|g| (g, class))
        } else {
            let bytes = self.r.read_asset(&format!("{}.filePath", f.path), a)?;
            if first {
                self.cache.hash = crate::scene::fnv1a(self.cache.hash, &bytes);
            }
            let class = crate::import::surface_class(&file, Some(&bytes), Some(&name));
            crate::import::read_density_from(&file, &bytes, Some(&name)).map(|g| (g, class))
        };
        let (g, class) = g.map_err(|e| at_field(self.r, f, e))?;
        if class.is_some_and(|c| c.is_ok_and(|c| c == "level set")) {
            let line = format!(
                "{}: {}.filePath: grid '{name}' is a level set: rendered as fog, density 1 \
                 where phi < 0, as Storm renders a Volume's fields (a scene file's \
                 [[mesh]] file = \"{}\" renders it as a surface)",
                self.r.layer_of(&f.path).display(),
                f.path,
                file.display()
            );
            if !self.warnings.contains(&line) {
                self.warnings.push(line);
            }
        }
        Ok((file, g))
    }
}

/// The grid a field names: `fieldName` (default: the binding's name), the
/// `fieldIndex`-th of that name. OpenVDB stores duplicate names with a
/// "\x1e<n>" suffix, n counting from 0 in file order; the first also
/// answers to the bare name.
fn grid_name(f: &FieldPrim) -> String {
    let name = f.field_name.clone().unwrap_or_else(|| f.binding.clone());
    match f.field_index {
        Some(i) if i > 0 => format!("{name}\x1e{i}"),
        _ => name,
    }
}

/// A grid error, said at the field that named the grid.
fn at_field(r: &Reader, f: &FieldPrim, e: Error) -> Error {
    let at = format!("{}.filePath", f.path);
    let mut msg = e.to_string();
    if let Some(i) = f.field_index.filter(|i| *i > 0) {
        let name = f.field_name.as_deref().unwrap_or(&f.binding);
        msg = msg.replace(
            &format!("{name}\x1e{i}'"),
            &format!("{name}' with fieldIndex {i}"),
        );
    }
    let layer = f
        .file
        .as_ref()
        .map_or_else(|| r.layer_of(&at), |a| PathBuf::from(&a.layer));
    Error::invalid(layer, at, msg)
}
