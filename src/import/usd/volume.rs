//! UsdVolVolume → one region, bound as Hydra's render delegates bind fields:
//! by relationship name. `field:density` (else the first other float field
//! that is not a fire field) is the density. The emission follows
//! `scene::emission::emission_from_fields` over the bindings:
//! `field:temperature` → blackbody (its intensity grid `field:flame` or
//! `field:heat`), `field:flame`/`field:heat` alone → Le × grid; the
//! `murk:emission:*` attributes override it key by key (the scene file's
//! `emission = {...}`, grids named by binding). Each field is an
//! OpenVDBAsset: `filePath` (resolved against the layer that authored it,
//! time samples at the render time), `fieldName` (default: the binding's
//! name) and `fieldIndex` (among grids of that name). Coefficients are the
//! scene file's `[[volume]]` keys as `murk:*` attributes on the Volume.
//! This file reads the prims; `region.rs` builds the region from them,
//! through the scene file's own checks and assembly.

use glam::DMat4;
use openusd::sdf::Value;
use serde::Serialize;

use super::read::{Asset, Reader};
use super::volume_shader::VolumeLook;
use crate::error::Result;
use crate::import::raw::{AxisOrder, ByteOrder, RawDtype, RawSpec};
use crate::scene::emission::{emission_from_fields, INTENSITY_FIELDS, TEMPERATURE_FIELD};
use crate::scene::file::PhaseKind;
use crate::scene::{EmissionKind, EmissionSettings};

/// One field of a Volume.
#[derive(Clone, Debug, Serialize)]
pub struct FieldPrim {
    /// The relationship's name after `field:`.
    pub binding: String,
    /// "density", "emission" (le × grid), "temperature" (blackbody),
    /// "intensity" (the blackbody's intensity grid), "albedo" or
    /// "emission_color" (colour grids), "velocity" or "unused".
    pub role: String,
    pub path: String,
    #[serde(rename = "type")]
    pub kind: String,
    pub file: Option<Asset>,
    pub field_name: Option<String>,
    pub field_index: Option<i64>,
    pub field_data_type: Option<String>,
    pub field_class: Option<String>,
    /// The field prim authors a transform of its own (ignored: a field is
    /// placed by the Volume that binds it).
    pub own_transform: bool,
}

/// σa and σs of a Volume with neither `murk:sigma_a`, `murk:sigma_s` nor a
/// volume material: a white, non-absorbing medium (albedo 1).
pub const DEFAULT_SIGMA_A: [f32; 3] = [0.0; 3];
pub const DEFAULT_SIGMA_S: [f32; 3] = [1.0; 3];

/// The murk:* attributes of a Volume, fallbacks applied.
#[derive(Clone, Debug, Serialize)]
pub struct MurkVolume {
    /// "grid" (fields or murk:density:raw), "homogeneous" or "exponential".
    pub kind: String,
    pub sigma_a: [f32; 3],
    pub sigma_s: [f32; 3],
    /// None: unauthored (1 with grid emission, 0 with blackbody, else 0 or
    /// the opacity preview).
    pub le: Option<[f32; 3]>,
    /// The emission model: the fire fields' (`emission_from_fields`) with
    /// the `murk:emission:*` attributes over it; None: le × density.
    pub emission: Option<EmissionSettings>,
    pub phase: Option<String>,
    pub g: Option<f32>,
    pub k: Option<f32>,
    pub density_scale: f32,
    pub min: Option<[f32; 3]>,
    pub max: Option<[f32; 3]>,
    pub a: Option<f32>,
    pub b: Option<f32>,
    pub up: Option<[f32; 3]>,
    /// `murk:albedo_grid`, `murk:emission_color_grid`: field bindings of
    /// vec3 colour grids (RGB media, as the scene file's keys).
    pub albedo_grid: Option<String>,
    pub emission_color_grid: Option<String>,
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
    /// The bound volume material, as murk read it.
    pub material: Option<VolumeLook>,
    #[serde(skip)]
    pub(super) world_m: DMat4,
    /// An instance of a PointInstancer's prototype: it moves by its
    /// instancer's arrays (`instancer::motion`).
    #[serde(skip)]
    pub(super) instance_of: Option<super::instancer::InstanceOf>,
}

impl VolumePrim {
    /// Place the Volume at `world` (instance `of`).
    pub fn set_world(&mut self, world: DMat4, of: super::instancer::InstanceOf) {
        self.world = super::camera::row_major(&world);
        self.world_m = world;
        self.instance_of = Some(of);
    }

    /// The Volume's keys over `shutter` (time codes from the frame): its
    /// world matrix at the shutter's ends and at the time samples of its
    /// own or an ancestor's xformOps inside it (`Reader::motion_samples`),
    /// or an instance's by its instancer's (`instancer::motion`); empty
    /// when it does not move.
    pub(super) fn motion(
        &self,
        r: &mut Reader,
        shutter: [f32; 2],
        cache: &mut super::instancer::MotionCache,
    ) -> Result<Vec<(f64, DMat4)>> {
        match &self.instance_of {
            Some(of) => super::instancer::motion(r, of, shutter, self.world_m, cache),
            None => r.motion_samples(&self.path, shutter, self.world_m),
        }
    }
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
    let look = super::volume_shader::bound_look(r, prim)?;
    // A grid a shader names: a field binding, else a field's grid name.
    let named = |name: &str| {
        let grid = |f: &FieldPrim| f.field_name.as_deref().unwrap_or(&f.binding) == name;
        fields
            .iter()
            .position(|f| f.binding == name)
            .or_else(|| fields.iter().position(grid))
            .map(|i| fields[i].binding.clone())
    };
    let look_fields = look.as_ref().map(|l| {
        let n = |f: &Option<String>| f.as_deref().and_then(named);
        (
            n(&l.density_field),
            n(&l.temperature_field),
            n(&l.emission_field),
            n(&l.albedo_field),
        )
    });
    // The density: the shader's density grid, else field:density, else the
    // first other float field.
    let is_float = |f: &FieldPrim| {
        f.field_data_type
            .as_deref()
            .is_none_or(|t| matches!(t, "float" | "half" | "double"))
    };
    let fire = |b: &str| b == TEMPERATURE_FIELD || INTENSITY_FIELDS.contains(&b);
    let shader_density = look_fields.as_ref().and_then(|f| f.0.clone());
    let density = shader_density
        .as_deref()
        .and_then(|d| fields.iter().position(|f| f.binding == d))
        .or_else(|| fields.iter().position(|f| f.binding == "density"))
        .or_else(|| fields.iter().position(|f| !fire(&f.binding) && is_float(f)));
    let bindings: Vec<&str> = fields.iter().map(|f| f.binding.as_str()).collect();
    let shaded = look.as_ref().zip(look_fields.as_ref());
    let murk = murk_attrs(r, prim, &bindings, shaded)?;
    let e = murk.emission.as_ref();
    let named = |n: &Option<String>, b: &str| n.as_deref() == Some(b);
    for (i, f) in fields.iter_mut().enumerate() {
        f.role = match e {
            _ if Some(i) == density => "density",
            Some(e) if named(&e.grid, &f.binding) => match e.kind {
                EmissionKind::Grid => "emission",
                EmissionKind::Blackbody => "temperature",
            },
            Some(e) if named(&e.intensity_grid, &f.binding) => "intensity",
            _ if named(&murk.albedo_grid, &f.binding) => "albedo",
            // Motion blur's velocity (field:vel, field:velocity, field:v).
            _ if crate::import::velocity::NAMES.contains(&f.binding.as_str()) => "velocity",
            _ if named(&murk.emission_color_grid, &f.binding) => "emission_color",
            _ => "unused",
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
                "{} not used (murk reads the density and the fields its emission names)",
                unused.join(", ")
            ),
        );
    }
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
        material: look,
        world_m,
        instance_of: None,
    })
}

fn field(r: &mut Reader, volume: &str, binding: &str, target: &str) -> Result<FieldPrim> {
    let kind = r.type_name(target)?;
    let rel = format!("{volume}.field:{binding}");
    match kind.as_str() {
        "OpenVDBAsset" => {}
        // The abstract asset schemas by both names (UsdVol 26's
        // VolumeFieldAsset, the older FieldAsset), as some tools type a
        // field: read as OpenVDB when the file is a .vdb or .nvdb.
        "VolumeFieldAsset" | "FieldAsset" => {
            let vdb = r.asset(target, "filePath")?.is_some_and(|a| {
                let p = a
                    .resolved
                    .split('[')
                    .next()
                    .unwrap_or_default()
                    .to_lowercase();
                p.ends_with(".vdb") || p.ends_with(".nvdb")
            });
            if !vdb {
                return Err(r.err(
                    target,
                    format!("a {kind} field whose filePath is not a .vdb or .nvdb (murk reads OpenVDB fields)"),
                ));
            }
        }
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
    // UsdVol: a field's place in namespace has no relevance, so neither has
    // its parents' transforms; its own xform ops are ignored too, as Hydra's
    // volume field (filePath, fieldName, fieldIndex, no transform) has none.
    let own_transform = r.local(target)?.0 != DMat4::IDENTITY;
    if own_transform {
        r.warn(
            target,
            format!(
                "its own transform is ignored: a field is placed by the Volume that binds it \
                 ({volume}) times its grid's own transform"
            ),
        );
    }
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
        own_transform,
    })
}

/// The grids a shader names, as field bindings: density, temperature,
/// emission, albedo.
type LookFields = (
    Option<String>,
    Option<String>,
    Option<String>,
    Option<String>,
);

/// The murk:* attributes over the bound material's look over the Storm
/// primvars over murk's default volume.
fn murk_attrs(
    r: &mut Reader,
    prim: &str,
    bindings: &[&str],
    look: Option<(&VolumeLook, &LookFields)>,
) -> Result<MurkVolume> {
    let m = |k: &str| format!("murk:{k}");
    let raw = r.asset(prim, "murk:density:raw")?;
    let kind = r.token(prim, &m("kind"))?.unwrap_or_else(|| {
        if !bindings.is_empty() || raw.is_some() {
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
    let (sigma_a, sigma_s) = (r.rgb(prim, &m("sigma_a"))?, r.rgb(prim, &m("sigma_s"))?);
    let l = look.map(|l| l.0);
    // Storm-style primvars: albedo (σs = albedo, σa = 1 − albedo per unit
    // density) and densityScale.
    let albedo = r.rgb(prim, "primvars:albedo")?;
    let (sigma_a, sigma_s) = match (sigma_a, sigma_s) {
        (None, None) => match (l.and_then(|l| l.sigma_a.zip(l.sigma_s)), albedo) {
            (Some(look), _) => look,
            (None, Some(c)) => {
                let c = c.map(|x| x.clamp(0.0, 1.0));
                (c.map(|x| 1.0 - x), c)
            }
            // murk's default USD volume: white, albedo 1 (σs 1, σa 0 per
            // unit density), isotropic, so a lit stage is never black.
            (None, None) => (DEFAULT_SIGMA_A, DEFAULT_SIGMA_S),
        },
        // One authored: the other keeps the direct render's default (σa 1, σs 0).
        (a, s) => (a.unwrap_or([1.0; 3]), s.unwrap_or([0.0; 3])),
    };
    let density_scale = match r.f32(prim, &m("density_scale"))? {
        Some(k) => k,
        None => match l.and_then(|l| l.density_scale) {
            Some(k) => k,
            None => r.f32(prim, "primvars:densityScale")?.unwrap_or(1.0),
        },
    };
    let g = r
        .f32(prim, &m("phase:g"))?
        .or(l.and_then(|l| l.g).filter(|g| *g != 0.0));
    Ok(MurkVolume {
        kind,
        sigma_a,
        sigma_s,
        le: r.rgb(prim, &m("le"))?.or(l.and_then(|l| l.le)),
        emission: emission(r, prim, bindings, look)?,
        phase: token(r, "phase")?,
        g,
        k: r.f32(prim, &m("phase:k"))?,
        density_scale,
        min: r.vec3(prim, &m("min"))?,
        max: r.vec3(prim, &m("max"))?,
        a: r.f32(prim, &m("a"))?,
        b: r.f32(prim, &m("b"))?,
        up: r.vec3(prim, &m("up"))?,
        albedo_grid: token(r, "albedo_grid")?.or(look.and_then(|l| l.1 .3.clone())),
        emission_color_grid: token(r, "emission_color_grid")?,
        raw,
        raw_spec,
    })
}

/// The emission of a Volume with field bindings `bindings`: the fire
/// fields' model (`emission_from_fields`, forced to `murk:emission:kind`
/// when authored) with each authored `murk:emission:*` attribute over its
/// key. An authored `temperature` without `grid` replaces the temperature
/// field; an empty `grid` or `intensity_grid` token unbinds it.
fn emission(
    r: &Reader,
    prim: &str,
    bindings: &[&str],
    look: Option<(&VolumeLook, &LookFields)>,
) -> Result<Option<EmissionSettings>> {
    let e = |k: &str| format!("murk:emission:{k}");
    let kind = parse_enum::<EmissionKind>(r, prim, &e("kind"), r.token(prim, &e("kind"))?)?;
    let grid = r.token(prim, &e("grid"))?;
    let intensity_grid = r.token(prim, &e("intensity_grid"))?;
    let temperature = r.f32(prim, &e("temperature"))?;
    let scale = r.f32(prim, &e("scale"))?;
    let offset = r.f32(prim, &e("offset"))?;
    let cutoff = r.f32(prim, &e("cutoff"))?;
    let intensity = r.f32(prim, &e("intensity"))?;
    let normalize = r.bool(prim, &e("normalize"))?;
    let fire = r.token(prim, &e("fire"))?;
    let authored = grid.is_some()
        || intensity_grid.is_some()
        || [temperature, scale, offset, cutoff, intensity]
            .iter()
            .any(Option::is_some)
        || normalize.is_some()
        || fire.is_some();
    // A shader's emission, when no murk:emission:* says otherwise.
    if let (Some((l, f)), None, false) = (look, kind, authored) {
        if let Some(t) = &f.1 {
            return Ok(Some(EmissionSettings {
                kind: EmissionKind::Blackbody,
                scale: l.temperature_scale,
                intensity: l.blackbody_intensity,
                fire: l.fire.clone(),
                ..EmissionSettings::grid(t)
            }));
        }
        if let (Some(e), Some(_)) = (&f.2, l.le) {
            return Ok(Some(EmissionSettings::grid(e)));
        }
        if l.le.is_some() {
            return Ok(None);
        }
    }
    let Some(mut s) = emission_from_fields(bindings, kind) else {
        if authored {
            return Err(r.err(
                &format!("{prim}.{}", e("kind")),
                "murk:emission:* attributes need murk:emission:kind = \"grid\" or \"blackbody\" \
                 (no field:temperature, field:flame or field:heat picks one)",
            ));
        }
        return Ok(None);
    };
    let binding = |t: String| (!t.is_empty()).then_some(t);
    match grid {
        Some(g) => s.grid = binding(g),
        None if temperature.is_some() => s.grid = None,
        None => {}
    }
    if let Some(g) = intensity_grid {
        s.intensity_grid = binding(g);
    }
    let over = |v: Option<f32>, d: Option<f32>| v.or(d);
    s.temperature = over(temperature, s.temperature);
    s.scale = over(scale, s.scale);
    s.offset = over(offset, s.offset);
    s.cutoff = over(cutoff, s.cutoff);
    s.intensity = over(intensity, s.intensity);
    s.normalize = normalize.or(s.normalize);
    s.fire = fire.or(s.fire);
    Ok(Some(s))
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

pub(super) fn phase_kind(r: &Reader, prim: &str, v: &MurkVolume) -> Result<PhaseKind> {
    Ok(match v.phase.as_deref() {
        None if v.g.is_some() => PhaseKind::Hg,
        None => PhaseKind::Isotropic,
        Some(s) => {
            parse_enum::<PhaseKind>(r, prim, "murk:phase", Some(s.to_string()))?.unwrap_or_default()
        }
    })
}

pub(super) fn matrix16(m: &DMat4) -> Vec<f32> {
    super::camera::row_major(m)
        .iter()
        .map(|x| *x as f32)
        .collect()
}
