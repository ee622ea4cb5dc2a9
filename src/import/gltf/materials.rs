//! glTF materials → murk materials (docs/user/gltf.md#materials-and-extensions).
//!
//! - `extras.murk.subsurface` wins over everything (explicit dipole settings);
//! - KHR_materials_diffuse_transmission inside a KHR_materials_volume (with
//!   KHR_materials_volume_scatter where present) becomes a dipole subsurface
//!   material, its coefficients from `subsurface_from_volume`;
//! - otherwise a Lambertian of `baseColorFactor`;
//! - any of them emits emissiveFactor × KHR_materials_emissive_strength
//!   from its front faces (an emissive mesh is a light). Transmission and clear
//!   absorbing volumes render opaque with a warning: murk has no refraction.

use std::path::Path;

use serde::{Deserialize as _, Serialize};
use serde_json::Value;

use super::extensions::{
    material_ext, DiffuseTransmission, EmissiveStrength, Ior, Transmission, Volume, VolumeScatter,
};
use crate::bssrdf::inversion::reduced_albedo;
use crate::error::{Error, Result};
use crate::scene::settings::non_negative3;
use crate::scene::{Material, SubsurfaceSettings};

/// One material of the file, for the scene and for `murk info`.
#[derive(Clone, Debug, Serialize)]
pub struct MaterialInfo {
    pub name: String,
    /// "diffuse" or "subsurface".
    pub kind: String,
    /// Base colour (glTF) or Kd (OBJ), linear RGB.
    pub color: [f32; 3],
    /// A subsurface material's settings and where they came from.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub subsurface: Option<SubsurfaceSettings>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub source: Option<String>,
    pub extras_keys: Vec<String>,
    /// Front-face radiance: emissiveFactor × KHR_materials_emissive_strength.
    pub emission: [f32; 3],
    #[serde(skip)]
    pub material: Material,
    #[serde(skip)]
    pub extras: Option<Value>,
}

impl MaterialInfo {
    /// A Lambertian material without extras (OBJ materials, glTF's default).
    pub fn diffuse(name: String, color: [f32; 3]) -> Self {
        MaterialInfo {
            name,
            kind: "diffuse".into(),
            color,
            subsurface: None,
            source: None,
            extras_keys: Vec::new(),
            emission: [0.0; 3],
            material: Material::Diffuse { color },
            extras: None,
        }
    }
}

/// The highest reduced albedo a clear (KHR_materials_volume only) medium
/// is given: σ's = σa·α′/(1 − α′) stays finite (999·σa).
const MAX_ALBEDO: f32 = 0.999;

/// The dipole coefficients of a diffusely transmitting volume, per channel,
/// in the file's world units (`unit` = world units per file unit divides
/// them; `eta` from KHR_materials_ior, 1.5 by default):
/// - attenuation σ = −ln(attenuationColor)/attenuationDistance;
/// - with KHR_materials_volume_scatter, σ is the extinction σt (as that
///   draft reads it) and the multi-scatter colour is the dipole's total
///   diffuse reflectance Rd: α′ = Rd⁻¹(colour) (pbrt-v4's
///   SubsurfaceFromDiffuse), σs = α′σt/(1 − g + α′g), σ's = (1 − g)σs,
///   σa = σt − σs, so that σ's/(σa + σ's) = α′;
/// - without it, the volume only absorbs (KHR_materials_volume): σa = σ,
///   α′ = Rd⁻¹(baseColorFactor), σ's = σa·α′/(1 − α′).
///
/// Err(reason) when there is no mean free path to build a medium from.
pub fn subsurface_from_volume(
    base_color: [f32; 3],
    vol: &Volume,
    scatter: Option<&VolumeScatter>,
    eta: f32,
    unit: f32,
) -> std::result::Result<SubsurfaceSettings, String> {
    let mut sigma_a = [0f32; 3];
    let mut sigma_ps = [0f32; 3];
    for c in 0..3 {
        // A black attenuation colour is an opaque medium: a tiny colour
        // keeps σ finite.
        let col = vol.attenuation_color[c].clamp(1e-6, 1.0);
        let sigma = -col.ln() / vol.attenuation_distance / unit;
        if !(sigma.is_finite() && sigma > 0.0) {
            return Err(format!(
                "attenuationColor {:?} over attenuationDistance {} absorbs nothing in channel {c}: no mean free path for a subsurface medium",
                vol.attenuation_color, vol.attenuation_distance
            ));
        }
        match scatter {
            Some(s) => {
                let g = s.scatter_anisotropy;
                let a = reduced_albedo(s.multiscatter_color_factor[c], eta);
                let sigma_s = a * sigma / (1.0 - g + a * g);
                sigma_ps[c] = (1.0 - g) * sigma_s;
                sigma_a[c] = (sigma - sigma_s).max(0.0);
            }
            None => {
                let a = reduced_albedo(base_color[c], eta).min(MAX_ALBEDO);
                sigma_a[c] = sigma;
                sigma_ps[c] = sigma * a / (1.0 - a);
            }
        }
    }
    Ok(SubsurfaceSettings {
        preset: None,
        sigma_a: Some(sigma_a),
        sigma_prime_s: Some(sigma_ps),
        eta: Some(eta),
        scale: None,
    })
}

/// `extras.murk.subsurface` (or a flat `"murk.subsurface"` key) → settings.
fn extras_subsurface(
    path: &Path,
    field: &str,
    extras: &Option<Value>,
) -> Result<Option<SubsurfaceSettings>> {
    let Some(Value::Object(x)) = extras else {
        return Ok(None);
    };
    let v = x
        .get("murk")
        .and_then(|m| m.get("subsurface"))
        .or_else(|| x.get("murk.subsurface"));
    v.map(|v| {
        SubsurfaceSettings::deserialize(v).map_err(|e| {
            Error::invalid(
                path,
                format!("{field}.extras.murk.subsurface"),
                e.to_string(),
            )
        })
    })
    .transpose()
}

/// One glTF material; `unit` is world units per file unit (the `[[mesh]]`
/// transform's scale); warnings about what murk cannot render go to `warn`.
pub fn material_info(
    path: &Path,
    m: &gltf::Material,
    unit: f32,
    warn: &mut Vec<String>,
) -> Result<MaterialInfo> {
    let field = match (m.index(), m.name()) {
        (Some(i), Some(n)) => format!("materials[{i}] {n:?}"),
        (Some(i), None) => format!("materials[{i}]"),
        (None, _) => "default material".into(),
    };
    let extras = super::extras_value(path, &field, m.extras())?;
    let c = m.pbr_metallic_roughness().base_color_factor();
    let color = [c[0], c[1], c[2]];
    non_negative3(
        &format!("{field}.pbrMetallicRoughness.baseColorFactor"),
        color,
    )
    .map_err(|e| e.in_file(path))?;
    let mut note = |what: &str| warn.push(format!("{}: {field}: {what}", path.display()));

    let dt: Option<DiffuseTransmission> =
        material_ext(path, &field, m, "KHR_materials_diffuse_transmission")?;
    let vol: Option<Volume> = material_ext(path, &field, m, "KHR_materials_volume")?;
    let scatter: Option<VolumeScatter> =
        material_ext(path, &field, m, "KHR_materials_volume_scatter")?;
    let ior: Option<Ior> = material_ext(path, &field, m, "KHR_materials_ior")?;
    let tr: Option<Transmission> = material_ext(path, &field, m, "KHR_materials_transmission")?;
    check_ranges(path, &field, dt.as_ref(), vol.as_ref(), scatter.as_ref())?;

    let (material, source) = if let Some(s) = extras_subsurface(path, &field, &extras)? {
        (
            Material::Subsurface(s),
            Some("extras murk.subsurface".to_string()),
        )
    } else {
        if tr.as_ref().is_some_and(|t| t.transmission_factor > 0.0) {
            note("KHR_materials_transmission is rendered opaque (murk has no refraction yet)");
        }
        let dt_on = dt
            .as_ref()
            .is_some_and(|d| d.diffuse_transmission_factor > 0.0);
        let vol = vol.filter(|v| v.thickness_factor > 0.0);
        match (dt_on, &vol) {
            (true, Some(v)) => {
                let eta = ior.map_or(1.5, |i| i.ior);
                // The dipole's boundary needs a denser medium than the outside.
                if !(eta.is_finite() && eta > 1.0) {
                    return Err(Error::invalid(
                        path,
                        format!("{field}.extensions.KHR_materials_ior.ior"),
                        format!("must be > 1 for a subsurface material, got {eta}"),
                    ));
                }
                match subsurface_from_volume(color, v, scatter.as_ref(), eta, unit) {
                    Ok(s) => {
                        let what = if scatter.is_some() {
                            "KHR_materials_diffuse_transmission + KHR_materials_volume + KHR_materials_volume_scatter"
                        } else {
                            "KHR_materials_diffuse_transmission + KHR_materials_volume"
                        };
                        crate::bssrdf::material::resolve(&s, m.name().unwrap_or(""))
                            .map_err(|e| e.in_file(path))?;
                        (Material::Subsurface(s), Some(what.to_string()))
                    }
                    Err(why) => {
                        note(&format!("{why}; rendered opaque"));
                        (Material::Diffuse { color }, None)
                    }
                }
            }
            (false, Some(_)) => {
                note("KHR_materials_volume without diffuse transmission (a clear absorbing object) is rendered opaque (murk has no refraction yet)");
                (Material::Diffuse { color }, None)
            }
            (true, None) => {
                note("KHR_materials_diffuse_transmission without a KHR_materials_volume (thicknessFactor > 0) is thin-walled, which murk does not render: opaque");
                (Material::Diffuse { color }, None)
            }
            (false, None) => {
                if scatter.is_some() {
                    note("KHR_materials_volume_scatter needs KHR_materials_volume and diffuse transmission; ignored");
                }
                (Material::Diffuse { color }, None)
            }
        }
    };
    let subsurface = match &material {
        Material::Subsurface(s) => Some(s.clone()),
        Material::Diffuse { .. } => None,
    };
    Ok(MaterialInfo {
        name: m.name().unwrap_or("").to_string(),
        kind: kind_name(&material).into(),
        color,
        subsurface,
        source,
        extras_keys: super::keys(&extras),
        emission: emission(path, &field, m, warn)?,
        material,
        extras,
    })
}

/// The front faces' radiance, emissiveFactor × KHR_materials_emissive_strength
/// (glTF 2.0 §3.9.5 and the extension: a unitless factor on the linear
/// emissive colour, rendered as radiance); an emissiveTexture is not read
/// (the factor alone, one warning).
fn emission(
    path: &Path,
    field: &str,
    m: &gltf::Material,
    warn: &mut Vec<String>,
) -> Result<[f32; 3]> {
    let factor = m.emissive_factor();
    non_negative3(&format!("{field}.emissiveFactor"), factor).map_err(|e| e.in_file(path))?;
    let strength =
        material_ext::<EmissiveStrength>(path, field, m, "KHR_materials_emissive_strength")?
            .map_or(1.0, |s| s.emissive_strength);
    if !(strength.is_finite() && strength >= 0.0) {
        return Err(Error::invalid(
            path,
            format!("{field}.extensions.KHR_materials_emissive_strength.emissiveStrength"),
            format!("must be finite and >= 0, got {strength}"),
        ));
    }
    if m.emissive_texture().is_some() && factor.iter().any(|c| *c > 0.0) {
        warn.push(format!(
            "{}: {field}: emissiveTexture is not read; the mesh emits emissiveFactor uniformly",
            path.display()
        ));
    }
    Ok(factor.map(|c| c * strength))
}

/// The extensions' documented ranges; outside them is an error naming the field.
fn check_ranges(
    path: &Path,
    field: &str,
    dt: Option<&DiffuseTransmission>,
    vol: Option<&Volume>,
    scatter: Option<&VolumeScatter>,
) -> Result<()> {
    let bad = |ext: &str, key: &str, msg: String| {
        Err(Error::invalid(
            path,
            format!("{field}.extensions.{ext}.{key}"),
            msg,
        ))
    };
    let unit3 = |v: [f32; 3]| v.iter().all(|c| (0.0..=1.0).contains(c));
    if let Some(d) = dt {
        if !(0.0..=1.0).contains(&d.diffuse_transmission_factor) {
            let f = d.diffuse_transmission_factor;
            return bad(
                "KHR_materials_diffuse_transmission",
                "diffuseTransmissionFactor",
                format!("must be in [0, 1], got {f}"),
            );
        }
        if !unit3(d.diffuse_transmission_color_factor) {
            let c = d.diffuse_transmission_color_factor;
            return bad(
                "KHR_materials_diffuse_transmission",
                "diffuseTransmissionColorFactor",
                format!("must be in [0, 1], got {c:?}"),
            );
        }
    }
    if let Some(v) = vol {
        if !(v.thickness_factor.is_finite() && v.thickness_factor >= 0.0) {
            let t = v.thickness_factor;
            return bad(
                "KHR_materials_volume",
                "thicknessFactor",
                format!("must be >= 0, got {t}"),
            );
        }
        if !(v.attenuation_distance > 0.0) {
            let d = v.attenuation_distance;
            return bad(
                "KHR_materials_volume",
                "attenuationDistance",
                format!("must be > 0, got {d}"),
            );
        }
        if !unit3(v.attenuation_color) {
            let c = v.attenuation_color;
            return bad(
                "KHR_materials_volume",
                "attenuationColor",
                format!("must be in [0, 1], got {c:?}"),
            );
        }
    }
    if let Some(s) = scatter {
        if !(s.scatter_anisotropy > -1.0 && s.scatter_anisotropy < 1.0) {
            let g = s.scatter_anisotropy;
            return bad(
                "KHR_materials_volume_scatter",
                "scatterAnisotropy",
                format!("must be in (-1, 1), got {g}"),
            );
        }
        if !unit3(s.multiscatter_color_factor) {
            let c = s.multiscatter_color_factor;
            return bad(
                "KHR_materials_volume_scatter",
                "multiscatterColorFactor",
                format!("must be in [0, 1], got {c:?}"),
            );
        }
    }
    Ok(())
}

pub fn kind_name(m: &Material) -> &'static str {
    match m {
        Material::Diffuse { .. } => "diffuse",
        Material::Subsurface(_) => "subsurface",
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bssrdf::inversion::total_reflectance;

    fn vol(color: [f32; 3], d: f32) -> Volume {
        Volume {
            thickness_factor: 1.0,
            attenuation_distance: d,
            attenuation_color: color,
        }
    }

    #[test]
    fn clear_volume_keeps_sigma_a_and_reflects_the_base_colour() {
        let base = [0.8, 0.5, 0.2];
        let s = subsurface_from_volume(base, &vol([0.5, 0.25, 0.1], 2.0), None, 1.4, 1.0).unwrap();
        let (a, p) = (s.sigma_a.unwrap(), s.sigma_prime_s.unwrap());
        for c in 0..3 {
            let want = -[0.5f32, 0.25, 0.1][c].ln() / 2.0;
            assert!((a[c] - want).abs() < 1e-6);
            let alpha = p[c] / (a[c] + p[c]);
            assert!((total_reflectance(alpha as f64, 1.4) as f32 - base[c]).abs() < 1e-3);
        }
    }

    #[test]
    fn scattering_volume_splits_the_extinction_by_albedo() {
        let sc = VolumeScatter {
            multiscatter_color_factor: [0.9, 0.6, 0.3],
            scatter_anisotropy: 0.4,
        };
        let v = vol([0.2, 0.2, 0.2], 0.5);
        // A [[mesh]] scaled by 10 makes the mean free path 10× longer.
        let s = subsurface_from_volume([1.0; 3], &v, Some(&sc), 1.3, 10.0).unwrap();
        let (a, p) = (s.sigma_a.unwrap(), s.sigma_prime_s.unwrap());
        let sigma_t = -(0.2f32.ln()) / 0.5 / 10.0;
        for c in 0..3 {
            let sigma_s = p[c] / 0.6;
            assert!((a[c] + sigma_s - sigma_t).abs() < 1e-5);
            let alpha = p[c] / (a[c] + p[c]);
            let rd = total_reflectance(alpha as f64, 1.3) as f32;
            assert!((rd - sc.multiscatter_color_factor[c]).abs() < 1e-3, "{rd}");
        }
    }

    #[test]
    fn no_attenuation_has_no_medium() {
        let e = subsurface_from_volume([0.5; 3], &vol([1.0; 3], 1.0), None, 1.5, 1.0).unwrap_err();
        assert!(e.contains("no mean free path"), "{e}");
        assert!(
            subsurface_from_volume([0.5; 3], &vol([0.5; 3], f32::INFINITY), None, 1.5, 1.0)
                .is_err()
        );
    }
}
