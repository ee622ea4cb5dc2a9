//! The volume shaders DCCs author, read into one `VolumeLook` in murk's
//! terms (coefficients per unit density, as the scene file's σ; docs/user/
//! usd.md#volume-materials has the table). Each mapping reads the shader's
//! own parameter names and, where unauthored, its own defaults:
//! - Arnold `arnold:standard_volume` (arnold-usd's node names);
//! - RenderMan `PxrVolume`;
//! - MaterialX `ND_volumematerial` → `ND_volume` with an `ND_anisotropic_vdf`
//!   or `ND_absorption_vdf` and an `ND_uniform_edf` (MaterialX pbrlib).
//!
//! Other shaders get one warning naming their id; the Volume keeps murk's
//! default. A connected (textured) input is not evaluated: its default
//! applies, with a warning.

use serde::Serialize;

use super::read::Reader;
use crate::error::Result;

/// A volume material in murk's terms; None: the shader does not say.
#[derive(Clone, Debug, Default, Serialize)]
pub struct VolumeLook {
    pub material: String,
    pub shader: String,
    /// The shader's `info:id` (for MaterialX, the VDF's).
    pub id: String,
    pub density_scale: Option<f32>,
    /// σa and σs per unit density.
    pub sigma_a: Option<[f32; 3]>,
    pub sigma_s: Option<[f32; 3]>,
    pub g: Option<f32>,
    /// Emitted radiance per unit density (× `emission_field` when given).
    pub le: Option<[f32; 3]>,
    /// Grids the shader reads, by name (a field binding or a grid name).
    pub density_field: Option<String>,
    pub emission_field: Option<String>,
    pub temperature_field: Option<String>,
    pub albedo_field: Option<String>,
    /// Blackbody: kelvin per unit of the temperature grid, and the
    /// multiplier of its colour.
    pub temperature_scale: Option<f32>,
    pub blackbody_intensity: Option<f32>,
}

/// The ids murk maps, as the warning for any other lists them.
pub const MAPPED: &str = "arnold:standard_volume, PxrVolume, MaterialX ND_volumematerial";

/// One shader's inputs, read with the warnings murk owes about them.
struct Inputs<'a> {
    r: &'a mut Reader,
    shader: String,
}

impl Inputs<'_> {
    fn connected(&mut self, name: &str) -> Result<bool> {
        let n = format!("inputs:{name}");
        if self.r.connection(&self.shader, &n)?.is_some() {
            let at = format!("{}.{n}", self.shader);
            self.r.warn(
                &at,
                "a connected input is not evaluated; its default applies",
            );
            return Ok(true);
        }
        Ok(false)
    }
    fn f32(&mut self, name: &str, default: f32) -> Result<f32> {
        if self.connected(name)? {
            return Ok(default);
        }
        Ok(self
            .r
            .f32(&self.shader, &format!("inputs:{name}"))?
            .unwrap_or(default))
    }
    fn rgb(&mut self, name: &str, default: [f32; 3]) -> Result<[f32; 3]> {
        if self.connected(name)? {
            return Ok(default);
        }
        Ok(self
            .r
            .rgb(&self.shader, &format!("inputs:{name}"))?
            .unwrap_or(default))
    }
    fn name(&mut self, name: &str, default: &str) -> Result<Option<String>> {
        let v = self
            .r
            .token(&self.shader, &format!("inputs:{name}"))?
            .unwrap_or_else(|| default.to_string());
        Ok((!v.is_empty()).then_some(v))
    }
}

fn scale(c: [f32; 3], k: f32) -> [f32; 3] {
    c.map(|x| x * k)
}

/// σa, σs from an extinction per unit density and an albedo (clamped to
/// [0, 1], so σa ≥ 0).
fn split(sigma_t: [f32; 3], albedo: [f32; 3]) -> ([f32; 3], [f32; 3]) {
    let a = albedo.map(|x| x.clamp(0.0, 1.0));
    let s = [sigma_t[0] * a[0], sigma_t[1] * a[1], sigma_t[2] * a[2]];
    ([sigma_t[0] - s[0], sigma_t[1] - s[1], sigma_t[2] - s[2]], s)
}

/// The look of shader prim `shader` of `material` (None: not a volume
/// shader murk maps, with one warning).
pub fn look(r: &mut Reader, material: &str, shader: &str) -> Result<Option<VolumeLook>> {
    let id = r.token(shader, "info:id")?.unwrap_or_default();
    let mut l = VolumeLook {
        material: material.to_string(),
        shader: shader.to_string(),
        id: id.clone(),
        ..VolumeLook::default()
    };
    let mut i = Inputs {
        r,
        shader: shader.to_string(),
    };
    match id.as_str() {
        "arnold:standard_volume" => arnold(&mut i, &mut l)?,
        "PxrVolume" => pxr_volume(&mut i, &mut l)?,
        "ND_volumematerial" => return materialx(i.r, l),
        _ => {
            r_warn_unknown(i.r, shader, &id);
            return Ok(None);
        }
    }
    Ok(Some(l))
}

fn r_warn_unknown(r: &mut Reader, shader: &str, id: &str) {
    r.warn(
        shader,
        format!(
            "volume shader {id:?} is not one murk maps ({MAPPED}); the Volume renders as murk's \
             default (white, albedo 1, isotropic)"
        ),
    );
}

/// Arnold standard_volume: extinction −ln(transparent)/transparent_depth
/// per unit density (the transmittance `transparent` over that depth; e⁻¹
/// over 1 by default, so σt = density), albedo scatter × scatter_color,
/// anisotropy scatter_anisotropy; emission_mode "blackbody" (the default)
/// glows at blackbody(temperature × channel × blackbody_kelvin) ×
/// emission × blackbody_intensity, "channel" at emission × emission_color
/// × the emission_channel grid, "density" the same × the density.
fn arnold(i: &mut Inputs, l: &mut VolumeLook) -> Result<()> {
    let density = i.f32("density", 1.0)?;
    let scatter = i.f32("scatter", 1.0)?;
    let color = i.rgb("scatter_color", [0.5; 3])?;
    let transparent = i.rgb("transparent", [(-1.0f32).exp(); 3])?;
    let depth = i.f32("transparent_depth", 1.0)?.max(1e-6);
    let sigma_t = transparent.map(|t| -t.clamp(1e-6, 1.0).ln() / depth);
    let (a, s) = split(sigma_t, scale(color, scatter));
    (l.sigma_a, l.sigma_s) = (Some(a), Some(s));
    l.density_scale = Some(density);
    l.g = Some(i.f32("scatter_anisotropy", 0.0)?);
    l.density_field = i.name("density_channel", "density")?;
    l.albedo_field = i.name("scatter_color_channel", "")?;
    let emission = i.f32("emission", 1.0)?;
    let emission_color = i.rgb("emission_color", [1.0; 3])?;
    match i.name("emission_mode", "blackbody")?.as_deref() {
        Some("blackbody") => {
            l.temperature_field = i.name("temperature_channel", "temperature")?;
            l.temperature_scale =
                Some(i.f32("temperature", 1.0)? * i.f32("blackbody_kelvin", 5000.0)?);
            l.blackbody_intensity = Some(emission * i.f32("blackbody_intensity", 1.0)?);
        }
        Some("channel") => {
            l.emission_field = i.name("emission_channel", "heat")?;
            l.le = Some(scale(emission_color, emission));
        }
        Some("density") => l.le = Some(scale(emission_color, emission)),
        _ => {}
    }
    Ok(())
}

/// RenderMan PxrVolume: extinction densityFloat × densityColor per unit of
/// the densityFloatPrimVar grid, albedo diffuseColor, anisotropy, emission
/// emitColor (× the density, or × emitColorPrimVar's grid when named).
fn pxr_volume(i: &mut Inputs, l: &mut VolumeLook) -> Result<()> {
    let density = i.f32("densityFloat", 1.0)?;
    let colour = i.rgb("densityColor", [1.0; 3])?;
    let (a, s) = split(colour, i.rgb("diffuseColor", [1.0; 3])?);
    (l.sigma_a, l.sigma_s) = (Some(a), Some(s));
    l.density_scale = Some(density);
    l.g = Some(i.f32("anisotropy", 0.0)?);
    l.density_field = i.name("densityFloatPrimVar", "")?;
    l.albedo_field = i.name("diffuseColorPrimVar", "")?;
    let emit = i.rgb("emitColor", [0.0; 3])?;
    if emit != [0.0; 3] {
        l.emission_field = i.name("emitColorPrimVar", "")?;
        l.le = Some(emit);
    }
    Ok(())
}

/// MaterialX: volumematerial.volumeshader ← volume (vdf, edf); the VDF's
/// absorption and scattering are coefficients (per unit density here: the
/// density field multiplies them), its anisotropy the HG g; the EDF
/// (uniform_edf) colour the emitted radiance.
fn materialx(r: &mut Reader, mut l: VolumeLook) -> Result<Option<VolumeLook>> {
    let shader = l.shader.clone();
    let Some(volume) = upstream(r, &shader, "volumeshader")? else {
        r.warn(
            &shader,
            "inputs:volumeshader is not connected; murk's default volume",
        );
        return Ok(None);
    };
    if let Some(vdf) = upstream(r, &volume, "vdf")? {
        let id = r.token(&vdf, "info:id")?.unwrap_or_default();
        let mut i = Inputs {
            r,
            shader: vdf.clone(),
        };
        match id.as_str() {
            "ND_anisotropic_vdf" => {
                l.sigma_a = Some(i.rgb("absorption", [0.0; 3])?);
                l.sigma_s = Some(i.rgb("scattering", [0.0; 3])?);
                l.g = Some(i.f32("anisotropy", 0.0)?);
            }
            "ND_absorption_vdf" => {
                l.sigma_a = Some(i.rgb("absorption", [0.0; 3])?);
                l.sigma_s = Some([0.0; 3]);
            }
            _ => {
                r_warn_unknown(i.r, &vdf, &id);
                return Ok(None);
            }
        }
        l.id = id;
        l.shader = vdf;
    }
    if let Some(edf) = upstream(r, &volume, "edf")? {
        let id = r.token(&edf, "info:id")?.unwrap_or_default();
        if id == "ND_uniform_edf" {
            let mut i = Inputs { r, shader: edf };
            l.le = Some(i.rgb("color", [1.0; 3])?);
        } else {
            r.warn(
                &edf,
                format!("EDF {id:?}: murk reads ND_uniform_edf only; no emission"),
            );
        }
    }
    Ok(Some(l))
}

/// The shader prim connected to `shader.inputs:name`.
fn upstream(r: &Reader, shader: &str, name: &str) -> Result<Option<String>> {
    Ok(r.connection(shader, &format!("inputs:{name}"))?
        .map(|c| c.split('.').next().unwrap_or_default().to_string()))
}

/// The renderers' volume terminals of a Material, in the order murk takes
/// them: the universal one, then MaterialX, Arnold, RenderMan; then any
/// other `outputs:<context>:volume`.
const TERMINALS: [&str; 4] = [
    "outputs:volume",
    "outputs:mtlx:volume",
    "outputs:arnold:volume",
    "outputs:ri:volume",
];

/// The look of the Material bound to Volume `volume` (None: no binding, or
/// a binding murk cannot follow, said in one warning; the Volume keeps
/// murk's default).
pub fn bound_look(r: &mut Reader, volume: &str) -> Result<Option<VolumeLook>> {
    let Some(material) = super::binding::bound_material(r, volume)? else {
        return Ok(None);
    };
    let fallback = "the Volume renders as murk's default (white, albedo 1, isotropic)";
    match r.type_name(&material)?.as_str() {
        "Material" => {}
        "" => {
            r.warn(
                volume,
                format!("material:binding targets {material}, which does not exist; {fallback}"),
            );
            return Ok(None);
        }
        t => {
            r.warn(
                volume,
                format!("material:binding targets {material}, a {t}, not a Material; {fallback}"),
            );
            return Ok(None);
        }
    }
    let names = r.property_names(&material)?;
    let others = names
        .iter()
        .filter(|n| n.starts_with("outputs:") && n.ends_with(":volume"))
        .filter(|n| !TERMINALS.contains(&n.as_str()))
        .cloned();
    let terminals: Vec<String> = TERMINALS
        .iter()
        .map(|t| t.to_string())
        .chain(others)
        .collect();
    for t in terminals {
        if !names.contains(&t) {
            continue;
        }
        // Through node-graph outputs to the shader, each prim once.
        let mut seen = vec![material.clone()];
        let mut at = (material.clone(), t.clone());
        while let Some(src) = r.connection(&at.0, &at.1)? {
            let (prim, output) = src.split_once('.').unwrap_or((&src, ""));
            let (prim, output) = (prim.to_string(), output.to_string());
            if seen.contains(&prim) {
                r.warn(
                    &material,
                    format!("{t} connects in a loop (through {prim}); {fallback}"),
                );
                return Ok(None);
            }
            seen.push(prim.clone());
            match r.type_name(&prim)?.as_str() {
                "Shader" => return look(r, &material, &prim),
                "NodeGraph" | "Material" => at = (prim, output),
                "" => {
                    r.warn(
                        &material,
                        format!("{t} connects to {src}, which does not exist; {fallback}"),
                    );
                    return Ok(None);
                }
                other => {
                    r.warn(&material, format!("{t} connects to a {other}; {fallback}"));
                    return Ok(None);
                }
            }
        }
    }
    r.warn(
        &material,
        format!(
            "has no volume output ({}); {fallback}",
            TERMINALS.join(", ")
        ),
    );
    Ok(None)
}
