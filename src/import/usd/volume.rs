//! UsdVolVolume → one region, bound as Hydra's render delegates bind fields:
//! by relationship name. `field:density` (else the first other float field)
//! is the density; `field:temperature`, `field:flame` or `field:heat` the
//! emission grid (Le × grid, the scene file's `emission_grid`). Each field
//! is an OpenVDBAsset: `filePath` (resolved against the layer that authored
//! it, time samples at the render time), `fieldName` (default: the binding's
//! name) and `fieldIndex` (among grids of that name). Coefficients are the
//! scene file's `[[volume]]` keys as `murk:*` attributes on the Volume.

use std::path::{Path, PathBuf};

use glam::{DMat4, Vec3A};
use openusd::sdf::Value;
use serde::Serialize;

use super::read::{Asset, Reader};
use crate::error::{Error, Result};
use crate::import::raw::{AxisOrder, ByteOrder, RawDtype, RawSpec};
use crate::import::scene_file::{
    self, DensitySource, PhaseKind, PhaseSettings, VolumeEntry, VolumeKind,
};
use crate::scene::TransformSettings;
use crate::volume::{Density, Region};

pub use crate::output::usda::EMISSION_FIELDS;

/// One field of a Volume.
#[derive(Clone, Debug, Serialize)]
pub struct FieldPrim {
    /// The relationship's name after `field:`.
    pub binding: String,
    /// "density", "emission" or "unused".
    pub role: String,
    pub path: String,
    #[serde(rename = "type")]
    pub kind: String,
    pub file: Option<Asset>,
    pub field_name: Option<String>,
    pub field_index: Option<i64>,
    pub field_data_type: Option<String>,
    pub field_class: Option<String>,
    pub world: [f64; 16],
    #[serde(skip)]
    world_m: DMat4,
}

/// The murk:* attributes of a Volume, fallbacks applied.
#[derive(Clone, Debug, Serialize)]
pub struct MurkVolume {
    /// "grid" (fields or murk:density:raw), "homogeneous" or "exponential".
    pub kind: String,
    pub sigma_a: [f32; 3],
    pub sigma_s: [f32; 3],
    /// None: unauthored (0, 1 with an emission grid, or the opacity preview).
    pub le: Option<[f32; 3]>,
    pub phase: Option<String>,
    pub g: Option<f32>,
    pub k: Option<f32>,
    pub density_scale: f32,
    pub min: Option<[f32; 3]>,
    pub max: Option<[f32; 3]>,
    pub a: Option<f32>,
    pub b: Option<f32>,
    pub up: Option<[f32; 3]>,
    /// `murk:density:raw` and its sidecar keys.
    pub raw: Option<Asset>,
    #[serde(skip)]
    pub raw_spec: RawSpec,
}

/// One Volume prim, as `murk info` reports it.
#[derive(Clone, Debug, Serialize)]
pub struct VolumePrim {
    pub path: String,
    pub world: [f64; 16],
    pub fields: Vec<FieldPrim>,
    pub murk: MurkVolume,
    #[serde(skip)]
    world_m: DMat4,
}

pub fn read(r: &mut Reader, prim: &str) -> Result<VolumePrim> {
    let world_m = r.world(prim)?;
    let mut fields = Vec::new();
    let mut names: Vec<String> = r
        .property_names(prim)?
        .into_iter()
        .filter_map(|n| n.strip_prefix("field:").map(str::to_string))
        .collect();
    names.sort();
    for binding in names {
        let rel = format!("field:{binding}");
        let Some(target) = r.targets(prim, &rel)?.into_iter().next() else {
            continue;
        };
        fields.push(field(r, prim, &binding, &target)?);
    }
    // The density: field:density, else the first other float field.
    let is_float = |f: &FieldPrim| {
        f.field_data_type
            .as_deref()
            .is_none_or(|t| matches!(t, "float" | "half" | "double"))
    };
    let density = fields
        .iter()
        .position(|f| f.binding == "density")
        .or_else(|| {
            fields
                .iter()
                .position(|f| !EMISSION_FIELDS.contains(&f.binding.as_str()) && is_float(f))
        });
    let emission = EMISSION_FIELDS
        .iter()
        .find_map(|e| fields.iter().position(|f| f.binding == *e));
    for (i, f) in fields.iter_mut().enumerate() {
        f.role = if Some(i) == density {
            "density"
        } else if Some(i) == emission {
            "emission"
        } else {
            "unused"
        }
        .into();
    }
    let unused: Vec<String> = fields
        .iter()
        .filter(|f| f.role == "unused")
        .map(|f| format!("field:{}", f.binding))
        .collect();
    if !unused.is_empty() {
        r.warn(
            prim,
            format!(
                "{} not used (murk reads a density and an emission grid)",
                unused.join(", ")
            ),
        );
    }
    let murk = murk_attrs(r, prim, !fields.is_empty())?;
    if murk.kind == "grid" && murk.raw.is_none() && density.is_none() {
        return Err(r.err(
            prim,
            "no field:density (nor another float field) to render; bind one, or give murk:kind",
        ));
    }
    Ok(VolumePrim {
        path: prim.to_string(),
        world: super::camera::row_major(&world_m),
        fields,
        murk,
        world_m,
    })
}

fn field(r: &mut Reader, volume: &str, binding: &str, target: &str) -> Result<FieldPrim> {
    let kind = r.type_name(target)?;
    let rel = format!("{volume}.field:{binding}");
    match kind.as_str() {
        "OpenVDBAsset" => {}
        "" => return Err(r.err(&rel, format!("targets {target}, which does not exist"))),
        other => {
            return Err(r.err(
                target,
                format!("{other} fields are not supported (murk reads OpenVDBAsset fields)"),
            ))
        }
    }
    let file = r.asset(target, "filePath")?;
    if file.is_none() {
        return Err(r.err(target, "has no filePath"));
    }
    let world_m = r.world(target)?;
    Ok(FieldPrim {
        binding: binding.to_string(),
        role: String::new(),
        path: target.to_string(),
        kind,
        file,
        field_name: r.token(target, "fieldName")?,
        field_index: r.int(target, "fieldIndex")?,
        field_data_type: r.token(target, "fieldDataType")?,
        field_class: r.token(target, "fieldClass")?,
        world: super::camera::row_major(&world_m),
        world_m,
    })
}

fn murk_attrs(r: &mut Reader, prim: &str, has_fields: bool) -> Result<MurkVolume> {
    let m = |k: &str| format!("murk:{k}");
    let raw = r.asset(prim, "murk:density:raw")?;
    let kind = r.token(prim, &m("kind"))?.unwrap_or_else(|| {
        if has_fields || raw.is_some() {
            "grid".into()
        } else {
            String::new()
        }
    });
    if !matches!(kind.as_str(), "grid" | "homogeneous" | "exponential") {
        return Err(r.err(
            &format!("{prim}.murk:kind"),
            if kind.is_empty() {
                "a Volume without fields needs murk:kind = \"homogeneous\" or \"exponential\""
                    .to_string()
            } else {
                format!("{kind:?}: want \"grid\", \"homogeneous\" or \"exponential\"")
            },
        ));
    }
    let token = |r: &Reader, k: &str| r.token(prim, &m(k));
    let raw_spec = RawSpec {
        dims: match r.value(prim, "murk:density:dims")? {
            None => None,
            Some(Value::Vec3i(v)) => Some([v.x as i64, v.y as i64, v.z as i64]),
            Some(_) => return Err(r.err(&format!("{prim}.murk:density:dims"), "must be an int3")),
        },
        dtype: parse_enum::<RawDtype>(r, prim, "murk:density:dtype", token(r, "density:dtype")?)?,
        byte_order: parse_enum::<ByteOrder>(
            r,
            prim,
            "murk:density:byte_order",
            token(r, "density:byte_order")?,
        )?,
        axis_order: parse_enum::<AxisOrder>(
            r,
            prim,
            "murk:density:axis_order",
            token(r, "density:axis_order")?,
        )?,
        min: r.vec3(prim, "murk:density:min")?,
        max: r.vec3(prim, "murk:density:max")?,
    };
    Ok(MurkVolume {
        kind,
        // The direct render's defaults: σa 1, σs 0, density scale 1, isotropic.
        sigma_a: r.rgb(prim, &m("sigma_a"))?.unwrap_or([1.0; 3]),
        sigma_s: r.rgb(prim, &m("sigma_s"))?.unwrap_or([0.0; 3]),
        le: r.rgb(prim, &m("le"))?,
        phase: token(r, "phase")?,
        g: r.f32(prim, &m("phase:g"))?,
        k: r.f32(prim, &m("phase:k"))?,
        density_scale: r.f32(prim, &m("density_scale"))?.unwrap_or(1.0),
        min: r.vec3(prim, &m("min"))?,
        max: r.vec3(prim, &m("max"))?,
        a: r.f32(prim, &m("a"))?,
        b: r.f32(prim, &m("b"))?,
        up: r.vec3(prim, &m("up"))?,
        raw,
        raw_spec,
    })
}

fn parse_enum<T: serde::de::DeserializeOwned>(
    r: &Reader,
    prim: &str,
    name: &str,
    v: Option<String>,
) -> Result<Option<T>> {
    v.map(|s| {
        serde_json::from_value(serde_json::Value::String(s.clone())).map_err(|_| {
            r.err(
                &format!("{prim}.{name}"),
                format!("{s:?} is not a valid value"),
            )
        })
    })
    .transpose()
}

fn phase_kind(r: &Reader, prim: &str, v: &MurkVolume) -> Result<PhaseKind> {
    Ok(match v.phase.as_deref() {
        None if v.g.is_some() => PhaseKind::Hg,
        None => PhaseKind::Isotropic,
        Some(s) => {
            parse_enum::<PhaseKind>(r, prim, "murk:phase", Some(s.to_string()))?.unwrap_or_default()
        }
    })
}

fn matrix16(m: &DMat4) -> Vec<f32> {
    super::camera::row_major(m)
        .iter()
        .map(|x| *x as f32)
        .collect()
}

/// The region of a Volume; `le` is its emission (after the caller's
/// defaults), grid bytes are read through the stage's resolver and folded
/// into `hash`. The entry goes through the scene file's own checks and
/// assembly, so the same values make the same region.
pub fn region(r: &Reader, v: &VolumePrim, le: [f32; 3], hash: &mut u64) -> Result<Region> {
    let prim = v.path.as_str();
    let layer = r.layer_of(prim);
    let mv = &v.murk;
    let density = v.fields.iter().find(|f| f.role == "density");
    let emission = v.fields.iter().find(|f| f.role == "emission");
    let world = density.map_or(v.world_m, |f| f.world_m);
    let mut entry = VolumeEntry {
        kind: match mv.kind.as_str() {
            "homogeneous" => VolumeKind::Homogeneous,
            "exponential" => VolumeKind::Exponential,
            _ => VolumeKind::Grid,
        },
        min: mv.min,
        max: mv.max,
        transform: TransformSettings {
            matrix: Some(matrix16(&world)),
            ..TransformSettings::default()
        },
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
        emission_grid: None,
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
    if entry.kind != VolumeKind::Grid || entry.density.is_some() {
        return scene_file::load_volume(&entry, &field, &layer, Path::new(""), hash).map_err(fix);
    }
    let (phase, to_world) = scene_file::check_volume(&entry, &field, &layer).map_err(fix)?;
    let d = density.expect("read() refuses a grid Volume without a density");
    let read = |f: &FieldPrim, hash: &mut u64| -> Result<(Vec<u8>, String, PathBuf)> {
        let a = f.file.as_ref().expect("fields have a filePath");
        let bytes = r.read_asset(&format!("{}.filePath", f.path), a)?;
        *hash = crate::scene::fnv1a(*hash, &bytes);
        Ok((bytes, grid_name(f), PathBuf::from(&a.resolved)))
    };
    let (bytes, name, file) = read(d, hash)?;
    let load = |file: &Path, bytes: &[u8], f: &FieldPrim, name: &str| {
        crate::import::vdb::read_grid_from(file, bytes, Some(name)).map_err(|e| at_field(r, f, e))
    };
    let (dens, em, bounds) = match emission {
        None => {
            let g = load(&file, &bytes, d, &name)?;
            let b = g.world_bounds();
            (Density::Sparse(g), None, b)
        }
        Some(e) => {
            if !same_space(&e.world_m, &world) {
                return Err(r.err(&e.path, "its transform differs from the density field's (one region has one volume space)"));
            }
            if e.file.as_ref().map(|a| &a.resolved) == d.file.as_ref().map(|a| &a.resolved) {
                // One file: read as a scene file's `emission_grid` is.
                crate::import::load_vdb_density(&file, &bytes, Some(&name), Some(&grid_name(e)))
                    .map_err(|err| at_field(r, d, err))?
            } else {
                let (eb, en, ef) = read(e, hash)?;
                let g = load(&file, &bytes, d, &name)?;
                let eg = load(&ef, &eb, e, &en)?;
                let b = g.world_bounds().union(&eg.world_bounds());
                (Density::Sparse(g), Some(Density::Sparse(eg)), b)
            }
        }
    };
    let extent = scene_file::extent_keys(&entry, &field, &layer)
        .map_err(fix)?
        .unwrap_or(bounds);
    Ok(scene_file::assemble_region(
        &entry, phase, to_world, dens, em, extent,
    ))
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

/// Two field transforms that agree to f32 precision.
fn same_space(a: &DMat4, b: &DMat4) -> bool {
    a.abs_diff_eq(
        *b,
        1e-6 * (1.0 + a.abs().to_cols_array().iter().cloned().fold(0.0, f64::max)),
    )
}

/// The smallest world-space voxel edge of a region's grids (None: no grid).
pub fn voxel_size(region: &Region) -> Option<f32> {
    let Density::Sparse(g) = &region.density else {
        return None;
    };
    let m = region.to_world.matrix3 * g.index_to_world.matrix3;
    Some(
        [m.x_axis, m.y_axis, m.z_axis]
            .map(Vec3A::length)
            .into_iter()
            .fold(f32::INFINITY, f32::min),
    )
}
