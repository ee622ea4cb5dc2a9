//! The glTF extensions murk reads: which ones, what a file that requires or
//! uses another gets, and the material extensions' fields with the
//! defaults of their specifications.

use std::path::Path;

use serde::de::DeserializeOwned;
use serde::Deserialize;

use crate::error::{Error, Result};

/// Read by murk: no "not read" warning for these.
pub const READ: [&str; 7] = [
    "KHR_lights_punctual",
    "KHR_materials_emissive_strength",
    "KHR_materials_diffuse_transmission",
    "KHR_materials_volume",
    "KHR_materials_volume_scatter",
    "KHR_materials_ior",
    // Read to say it renders opaque (murk has no refraction yet).
    "KHR_materials_transmission",
];

/// Honoured when a file lists them in `extensionsRequired`; any other
/// required extension is an error (glTF 2.0 §3.12: a loader must not load
/// an asset whose required extensions it does not support).
pub const HONOURED: [&str; 6] = [
    "KHR_lights_punctual",
    "KHR_materials_emissive_strength",
    "KHR_materials_diffuse_transmission",
    "KHR_materials_volume",
    "KHR_materials_volume_scatter",
    "KHR_materials_ior",
];

/// Refuses a required extension murk cannot honour; returns one warning line
/// per used extension murk does not read.
pub fn check(path: &Path, doc: &gltf::Document) -> Result<Vec<String>> {
    for (i, e) in doc.extensions_required().enumerate() {
        if !HONOURED.contains(&e) {
            return Err(Error::invalid(
                path,
                format!("extensionsRequired[{i}]"),
                format!(
                    "the file requires {e}, which murk cannot honour (it honours {})",
                    HONOURED.join(", ")
                ),
            ));
        }
    }
    Ok(doc
        .extensions_used()
        .filter(|e| !READ.contains(e))
        .map(|e| {
            format!(
                "{}: extensionsUsed: {e} is not read by murk; rendered without it",
                path.display()
            )
        })
        .collect())
}

/// The gltf crate's own validation, minus its refusal of required
/// extensions it has no typed support for (murk reads those from the raw
/// JSON, and `check` decides); the first remaining error names its path.
pub fn validate(path: &Path, doc: &gltf::Document) -> Result<()> {
    use gltf::json::validation::{Error as VError, Validate};
    let root = doc.as_json();
    let mut errors = Vec::new();
    root.validate(root, gltf::json::Path::new, &mut |p, e| {
        errors.push((p(), e))
    });
    let first = errors.into_iter().find(|(p, e)| {
        !(matches!(e, VError::Unsupported) && p.as_str().starts_with("extensionsRequired"))
    });
    match first {
        None => Ok(()),
        Some((p, e)) => Err(Error::invalid(path, p.as_str(), e.to_string())),
    }
}

fn ones() -> [f32; 3] {
    [1.0; 3]
}
fn infinity() -> f32 {
    f32::INFINITY
}
fn glass() -> f32 {
    1.5
}

/// KHR_materials_volume (ratified): a homogeneous absorbing interior.
#[derive(Clone, Debug, Deserialize)]
#[serde(rename_all = "camelCase")]
pub struct Volume {
    /// 0 (the default) makes the material thin-walled: no volume.
    #[serde(default)]
    pub thickness_factor: f32,
    /// World units; σ = −ln(attenuationColor)/attenuationDistance.
    #[serde(default = "infinity")]
    pub attenuation_distance: f32,
    #[serde(default = "ones")]
    pub attenuation_color: [f32; 3],
}

/// KHR_materials_diffuse_transmission (release candidate).
#[derive(Clone, Debug, Deserialize)]
#[serde(rename_all = "camelCase")]
pub struct DiffuseTransmission {
    #[serde(default)]
    pub diffuse_transmission_factor: f32,
    #[serde(default = "ones")]
    pub diffuse_transmission_color_factor: [f32; 3],
}

/// KHR_materials_volume_scatter (draft, KhronosGroup/glTF PR #2453):
/// scattering inside a KHR_materials_volume.
#[derive(Clone, Debug, Deserialize)]
#[serde(rename_all = "camelCase")]
pub struct VolumeScatter {
    /// The multi-scatter albedo (`multiscatterColor` in earlier drafts).
    #[serde(default, alias = "multiscatterColor")]
    pub multiscatter_color_factor: [f32; 3],
    #[serde(default)]
    pub scatter_anisotropy: f32,
}

/// KHR_materials_ior.
#[derive(Clone, Debug, Deserialize)]
pub struct Ior {
    #[serde(default = "glass")]
    pub ior: f32,
}

/// KHR_materials_emissive_strength (ratified): a factor on emissiveFactor.
#[derive(Clone, Debug, Deserialize)]
#[serde(rename_all = "camelCase")]
pub struct EmissiveStrength {
    #[serde(default = "one")]
    pub emissive_strength: f32,
}

fn one() -> f32 {
    1.0
}

/// KHR_materials_transmission.
#[derive(Clone, Debug, Deserialize)]
#[serde(rename_all = "camelCase")]
pub struct Transmission {
    #[serde(default)]
    pub transmission_factor: f32,
}

/// A material's extension `name` parsed as `T`, or an error naming
/// `{field}.extensions.{name}`.
pub fn material_ext<T: DeserializeOwned>(
    path: &Path,
    field: &str,
    m: &gltf::Material,
    name: &str,
) -> Result<Option<T>> {
    m.extension_value(name)
        .map(|v| {
            T::deserialize(v).map_err(|e| {
                Error::invalid(path, format!("{field}.extensions.{name}"), e.to_string())
            })
        })
        .transpose()
}
