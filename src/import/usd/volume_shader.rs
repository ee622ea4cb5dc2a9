//! The volume shaders DCCs author, read into one `VolumeLook` in murk's
//! terms (coefficients per unit density, as the scene file's σ; docs/user/
//! usd.md#volume-materials has the table). Each mapping reads the shader's
//! own parameter names and, where unauthored, its own defaults:
//! - Arnold `arnold:standard_volume` (arnold-usd's node names);
//! - RenderMan `PxrVolume`;
//! - MaterialX `ND_volumematerial` → `ND_volume` with an `ND_anisotropic_vdf`
//!   or `ND_absorption_vdf` and an `ND_uniform_edf` (MaterialX pbrlib);
//! - Karma's `kma_volume`, and the Karma Pyro Shader, a NodeGraph read
//!   from its interface inputs.
//!
//! Other shaders get one warning naming their id; the Volume keeps murk's
//! default. A connected input is evaluated where it is a field read times
//! constants (`shader_input`); any other connection gets a warning and its
//! default.

use serde::Serialize;

use super::read::Reader;
use super::shader_input::{self, Eval};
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
    /// The fire preset of the temperature grid (`scene::fire`).
    pub fire: Option<String>,
}

/// The ids murk maps, as the warning for any other lists them.
pub const MAPPED: &str = "arnold:standard_volume, PxrVolume, MaterialX ND_volumematerial or \
                          ND_volume, Karma kma_volume and kma_pyroshader";

/// One shader's inputs, read with the warnings murk owes about them.
struct Inputs<'a> {
    r: &'a mut Reader,
    shader: String,
}

impl Inputs<'_> {
    /// `inputs:name` as a number or colour, followed through interface
    /// inputs; a field read or a connection murk does not evaluate gets
    /// one warning and the default.
    fn value(&mut self, name: &str, default: [f32; 3]) -> Result<[f32; 3]> {
        Ok(match self.coefficient(name, default)? {
            (c, None) => c,
            (_, Some(field)) => {
                let at = format!("{}.inputs:{name}", self.shader);
                self.r.warn(
                    &at,
                    format!("reads field {field:?}, which murk reads only as a coefficient; its default applies"),
                );
                default
            }
        })
    }
    /// A coefficient: its constant (or a field read's scale) and the field
    /// it reads, if any (`shader_input`).
    fn coefficient(&mut self, name: &str, default: [f32; 3]) -> Result<([f32; 3], Option<String>)> {
        Ok(match shader_input::eval(self.r, &self.shader, name)? {
            Eval::Default => (default, None),
            Eval::Constant(c) => (c, None),
            Eval::Field { field, scale } => (scale, Some(field)),
            Eval::Opaque(what) => {
                let at = format!("{}.inputs:{name}", self.shader);
                self.r.warn(
                    &at,
                    format!(
                        "connects to {what}, which murk does not evaluate; its default applies"
                    ),
                );
                (default, None)
            }
        })
    }
    fn f32(&mut self, name: &str, default: f32) -> Result<f32> {
        Ok(self.value(name, [default; 3])?[0])
    }
    fn rgb(&mut self, name: &str, default: [f32; 3]) -> Result<[f32; 3]> {
        self.value(name, default)
    }
    fn name(&mut self, name: &str, default: &str) -> Result<Option<String>> {
        let v = self
            .r
            .token(&self.shader, &format!("inputs:{name}"))?
            .unwrap_or_else(|| default.to_string());
        Ok((!v.is_empty()).then_some(v))
    }
    /// Authored and not `default`: a parameter murk does not model.
    fn unmodelled(&mut self, name: &str, default: f32, what: &str) -> Result<()> {
        let v = self.f32(name, default)?;
        if v != default {
            let at = format!("{}.inputs:{name}", self.shader);
            self.r.warn(&at, format!("is {v}: {what}"));
        }
        Ok(())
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
        "ND_volumematerial" | "ND_volume" => return materialx(i.r, l),
        "kma_volume" => kma_volume(&mut i, &mut l)?,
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

/// MaterialX: volumematerial.volumeshader ← volume (vdf, edf), or the
/// volume on the terminal itself (as Houdini writes it for Karma); the
/// VDF's absorption and scattering are coefficients (per unit density
/// here: the density field multiplies them), its anisotropy the HG g; the
/// EDF (uniform_edf) colour the emitted radiance.
fn materialx(r: &mut Reader, mut l: VolumeLook) -> Result<Option<VolumeLook>> {
    let shader = l.shader.clone();
    let volume = match l.id.as_str() {
        "ND_volume" => Some(shader.clone()),
        _ => upstream(r, &shader, "volumeshader")?,
    };
    let Some(volume) = volume else {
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
                coefficients(&mut i, &mut l, true)?;
                l.g = Some(i.f32("anisotropy", 0.0)?);
            }
            "ND_absorption_vdf" => coefficients(&mut i, &mut l, false)?,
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
            emission(&mut i, &mut l, "color", [1.0; 3])?;
        } else {
            r.warn(
                &edf,
                format!("EDF {id:?}: murk reads ND_uniform_edf only; no emission"),
            );
        }
    }
    Ok(Some(l))
}

/// A VDF's absorption and scattering: coefficients, so murk's σ per unit of
/// the field they read (a field read times constants, `shader_input`),
/// which becomes the density grid. Unread, they are per unit of the
/// Volume's density, as in a scene file.
fn coefficients(i: &mut Inputs, l: &mut VolumeLook, scattering: bool) -> Result<()> {
    let (a, fa) = i.coefficient("absorption", [0.0; 3])?;
    let (s, fs) = match scattering {
        true => i.coefficient("scattering", [0.0; 3])?,
        false => ([0.0; 3], None),
    };
    (l.sigma_a, l.sigma_s) = (Some(a), Some(s));
    let Some(field) = fs.clone().or(fa.clone()) else {
        return Ok(());
    };
    for (name, c, read) in [("absorption", a, fa), ("scattering", s, fs)] {
        let at = format!("{}.inputs:{name}", i.shader);
        match read {
            Some(g) if g != field => i.r.warn(
                &at,
                format!("reads field {g:?} where the other coefficient reads {field:?}: murk reads both per unit of {field:?}"),
            ),
            None if c != [0.0; 3] => i.r.warn(
                &at,
                format!("is a constant where the other coefficient reads field {field:?}: murk applies it per unit of {field:?}"),
            ),
            _ => {}
        }
    }
    l.density_field = Some(field);
    Ok(())
}

/// An emission colour `name`: Le per unit density, or × the grid it reads.
fn emission(i: &mut Inputs, l: &mut VolumeLook, name: &str, default: [f32; 3]) -> Result<()> {
    let (le, field) = i.coefficient(name, default)?;
    if le == [0.0; 3] {
        return Ok(());
    }
    l.le = Some(le);
    // Le × the density is murk's plain `le`.
    if field != l.density_field {
        l.emission_field = field;
    }
    Ok(())
}

/// Karma's `kma_volume` (Houdini's Karma Volume VOP): the anisotropic VDF
/// (absorption, scattering, anisotropy) and uniform EDF (emission) of
/// MaterialX in one native shader, read as `materialx` reads those; its
/// second lobe and its per-bounce modifiers murk does not model.
fn kma_volume(i: &mut Inputs, l: &mut VolumeLook) -> Result<()> {
    coefficients(i, l, true)?;
    l.g = Some(i.f32("anisotropy", 0.0)?);
    emission(i, l, "emission", [0.0; 3])?;
    i.unmodelled(
        "secondarymix",
        0.0,
        "murk renders the primary lobe (inputs:anisotropy) only",
    )?;
    for (name, default) in [("extinctionmodifier", 0.0), ("contributionmodifier", 1.0)] {
        i.unmodelled(name, default, "murk does not change a volume per bounce")?;
    }
    Ok(())
}

/// The interface inputs of Houdini's Karma Pyro Shader (`kma_pyroshader`),
/// which Houdini exports as a NodeGraph, not a Shader with an id.
const PYRO_INPUTS: [&str; 6] = [
    "inputs:densityscale",
    "inputs:smokecolor",
    "inputs:enablesmoke",
    "inputs:enablefire",
    "inputs:firecolormode",
    "inputs:fireintscale",
];

/// A NodeGraph that is a Karma Pyro Shader: named so, or with its interface.
fn is_pyro(r: &Reader, graph: &str) -> Result<bool> {
    let name = graph.rsplit('/').next().unwrap_or_default();
    let names = r.property_names(graph)?;
    Ok(name.starts_with("kma_pyroshader")
        || names.iter().any(|n| PYRO_INPUTS.contains(&n.as_str())))
}

/// The Karma Pyro Shader read from its interface, its inner graph unread:
/// smoke σt = densityscale per unit density with albedo smokecolor
/// (defaults 1 and white: Karma's bare volume), anisotropy the HG g;
/// `enablesmoke` 0 drops the smoke; `enablefire` 1 glows by blackbody from
/// the temperature grid in the `houdini` fire preset × fireintscale, in
/// place of its fire ramps (docs/user/usd.md#volume-materials).
fn pyro(r: &mut Reader, material: &str, graph: &str) -> Result<VolumeLook> {
    let mut l = VolumeLook {
        material: material.to_string(),
        shader: graph.to_string(),
        id: "kma_pyroshader".into(),
        ..VolumeLook::default()
    };
    let mut i = Inputs {
        r,
        shader: graph.to_string(),
    };
    let smoke = i.f32("enablesmoke", 1.0)? != 0.0;
    let colour = i.rgb("smokecolor", [1.0; 3])?;
    let (a, s) = split([1.0; 3], colour);
    (l.sigma_a, l.sigma_s) = match smoke {
        true => (Some(a), Some(s)),
        false => (Some([0.0; 3]), Some([0.0; 3])),
    };
    l.density_scale = Some(i.f32("densityscale", 1.0)?);
    l.g = Some(i.f32("anisotropy", 0.0)?);
    if i.f32("enablefire", 0.0)? != 0.0 {
        l.temperature_field = Some("temperature".into());
        l.fire = Some("houdini".into());
        l.blackbody_intensity = Some(i.f32("fireintscale", 1.0)?);
        if i.f32("firecolormode", 0.0)? == 0.0 {
            i.r.warn(
                graph,
                "the Karma Pyro Shader's fire colour ramp is not evaluated: murk glows by \
                 blackbody from the temperature grid (fire preset \"houdini\")",
            );
        }
    }
    Ok(l)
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
                "NodeGraph" if is_pyro(r, &prim)? => return Ok(Some(pyro(r, &material, &prim)?)),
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
