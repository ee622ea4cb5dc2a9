//! Fire presets: the units each DCC stores a fire's temperature in, mapped
//! onto murk's blackbody emission T(p) = scale·t(p) + offset kelvin
//! (`volume::emission`). The table and detection rules are in
//! docs/user/fire-and-colour.md#fire-in-dcc-units.
//!
//! - `kelvin`: t is kelvin already (pbrt-v4's temperature grids, murk's own).
//! - `blender`: Principled Volume's T = Temperature × max(attribute, 0) with
//!   its Temperature input 1000 K by default (Cycles
//!   `svm_node_principled_volume`, github.com/blender/blender
//!   intern/cycles/kernel/svm/closure.h; the input's default in
//!   source/blender/nodes/shader/nodes/node_shader_volume_principled.cc;
//!   <https://docs.blender.org/manual/en/latest/render/shader_nodes/input/volume_info.html>:
//!   "Values in the range 0 - 1 map to 0 - 1000 kelvin"). A Mantaflow
//!   cache's `temperature` grid is its heat field (smoke_script.h allocates
//!   heat under `$NAME_TEMPERATURE$`), 0..1 for a flow source of 1.
//! - `houdini`: T = 5000 K × t, the "Temperature at 1 (K)" default of the
//!   Pyro Blackbody and Pyro Color Model VOPs, the pieces whose interface
//!   the classic pyro material promotes: the one temperature-to-kelvin
//!   default SideFX documents
//!   (<https://www.sidefx.com/docs/houdini/nodes/vop/pyroBlackbody.html>,
//!   <https://www.sidefx.com/docs/houdini/nodes/vop/pyroColorModel.html>).
//!
//! `auto` picks one from the file (`Provenance`) and the temperature grid's
//! range: a maximum above `KELVIN_ABOVE` is kelvin whoever wrote it.

/// The presets a user may name, in the order errors list them.
pub const PRESET_NAMES: &str = "auto, blender, houdini or kelvin";

/// A temperature grid whose largest value is above this is kelvin: DCC
/// units put a fire's hottest voxel near 1 (Blender) or 2 (Houdini pyro).
pub const KELVIN_ABOVE: f32 = 10.0;

/// Kelvin per unit of t under the Blender and Houdini presets.
pub const BLENDER_KELVIN: f32 = 1000.0;
pub const HOUDINI_KELVIN: f32 = 5000.0;

/// `fire = "..."`, `--fire`, `murk:emission:fire`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum FirePreset {
    /// From the file's metadata and the temperature's range.
    #[default]
    Auto,
    Kelvin,
    Blender,
    Houdini,
}

impl FirePreset {
    /// The preset named `s`, or the one-line complaint listing the presets.
    pub fn parse(s: &str) -> Result<FirePreset, String> {
        match s {
            "auto" => Ok(FirePreset::Auto),
            "kelvin" => Ok(FirePreset::Kelvin),
            "blender" => Ok(FirePreset::Blender),
            "houdini" => Ok(FirePreset::Houdini),
            _ => Err(format!("{s:?} is not a fire preset: want {PRESET_NAMES}")),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            FirePreset::Auto => "auto",
            FirePreset::Kelvin => "kelvin",
            FirePreset::Blender => "blender",
            FirePreset::Houdini => "houdini",
        }
    }

    /// Kelvin per unit of t (the preset's `scale`; every offset is 0).
    /// `Auto` has none until it is resolved.
    pub fn kelvin_per_unit(self) -> Option<f32> {
        match self {
            FirePreset::Auto => None,
            FirePreset::Kelvin => Some(1.0),
            FirePreset::Blender => Some(BLENDER_KELVIN),
            FirePreset::Houdini => Some(HOUDINI_KELVIN),
        }
    }

    /// What the preset reads t as, for notes and warnings.
    pub fn describe(self) -> &'static str {
        match self {
            FirePreset::Auto => "auto",
            FirePreset::Kelvin => "kelvin",
            FirePreset::Blender => "Blender's Principled Volume, T = 1000 K × temperature",
            FirePreset::Houdini => "Houdini's pyro shader, T = 5000 K × temperature",
        }
    }
}

/// The DCC a file names as its writer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dcc {
    Blender,
    Houdini,
}

impl Dcc {
    pub fn preset(self) -> FirePreset {
        match self {
            Dcc::Blender => FirePreset::Blender,
            Dcc::Houdini => FirePreset::Houdini,
        }
    }

    fn cache(self) -> &'static str {
        match self {
            Dcc::Blender => "Blender smoke/Mantaflow cache",
            Dcc::Houdini => "Houdini pyro cache",
        }
    }
}

/// What a VDB file says about the tool that wrote it: its `creator` file
/// metadata and the names of its file and grid metadata.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Provenance {
    pub creator: Option<String>,
    pub keys: Vec<String>,
}

impl Provenance {
    /// The DCC and the evidence for it:
    /// - `creator` starting "Blender" (Blender 2.7x: "Blender/Smoke"), or a
    ///   metadata key under `blender/` (its `blender/smoke/*`), or
    ///   Mantaflow's grid metadata `file_voxel_size` / `file_base_resolution`
    ///   (Blender 2.82+ caches: github.com/blender/blender
    ///   extern/mantaflow/preprocessed/fileio/iovdb.cpp, META_VOXEL_SIZE and
    ///   META_BASE_RES);
    /// - `creator` starting "Houdini" ("Houdini/SOP_OpenVDB_Write",
    ///   "Houdini 17.5.425/GEO_VDBTranslator").
    pub fn dcc(&self) -> Option<(Dcc, String)> {
        if let Some(c) = &self.creator {
            let l = c.to_ascii_lowercase();
            if l.starts_with("blender") {
                return Some((Dcc::Blender, format!("creator {c:?}")));
            }
            if l.starts_with("houdini") {
                return Some((Dcc::Houdini, format!("creator {c:?}")));
            }
        }
        if let Some(k) = self.keys.iter().find(|k| k.starts_with("blender/")) {
            return Some((Dcc::Blender, format!("metadata {k}")));
        }
        let manta = ["file_voxel_size", "file_base_resolution"];
        if let Some(k) = self.keys.iter().find(|k| manta.contains(&k.as_str())) {
            return Some((Dcc::Blender, format!("Mantaflow's metadata {k}")));
        }
        None
    }
}

/// The units a blackbody's temperature is read in.
#[derive(Clone, Debug, PartialEq)]
pub struct FireUnits {
    /// Kelvin, Blender or Houdini (never Auto).
    pub preset: FirePreset,
    pub scale: f32,
    pub offset: f32,
    /// Auto's reason, for the note (None: the user chose).
    pub why: Option<String>,
}

/// The units of a temperature whose grid's largest value is `t_max` (None:
/// a constant `temperature = K`, or an empty grid). `asked` is the
/// preset given; `explicit` the scale and offset keys, which make the
/// mapping kelvin-as-given (a DCC preset with them is refused by
/// `check_explicit`).
pub fn resolve(
    asked: FirePreset,
    explicit: Option<(f32, f32)>,
    origin: Option<&(Dcc, String)>,
    t_max: Option<f32>,
) -> FireUnits {
    let fixed = |preset: FirePreset, why: Option<String>| {
        let k = preset.kelvin_per_unit().expect("a fixed preset");
        FireUnits {
            preset,
            scale: k,
            offset: 0.0,
            why,
        }
    };
    if let Some((scale, offset)) = explicit {
        return FireUnits {
            preset: FirePreset::Kelvin,
            scale,
            offset,
            why: None,
        };
    }
    match (asked, t_max) {
        (FirePreset::Auto, None) => fixed(FirePreset::Kelvin, None),
        (FirePreset::Auto, Some(t)) if t > KELVIN_ABOVE => fixed(FirePreset::Kelvin, None),
        (FirePreset::Auto, Some(t)) => match origin {
            Some((dcc, evidence)) => fixed(
                dcc.preset(),
                Some(format!(
                    "{evidence}, temperature max {} (not kelvin)",
                    short(t)
                )),
            ),
            None => fixed(
                FirePreset::Houdini,
                Some(format!(
                    "temperature max {} is not kelvin and the file names no DCC; \
                     Houdini's pyro units assumed",
                    short(t)
                )),
            ),
        },
        (p, _) => fixed(p, None),
    }
}

/// A DCC preset sets scale and offset itself: giving them too is refused
/// (kelvin takes them: `fire = "kelvin", scale = 1000`).
pub fn check_explicit(asked: FirePreset, explicit: bool) -> Result<(), String> {
    match asked {
        FirePreset::Blender | FirePreset::Houdini if explicit => Err(format!(
            "{} sets the temperature's scale and offset ({}); drop them, or give \
             the kelvin preset with them",
            asked.name(),
            asked.describe()
        )),
        _ => Ok(()),
    }
}

/// How the user would say a preset or a scale in this input kind.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FireSyntax {
    Scene,
    Direct,
    Usd,
}

impl FireSyntax {
    pub fn preset(self, p: FirePreset) -> String {
        match self {
            FireSyntax::Scene => format!("fire = \"{}\"", p.name()),
            FireSyntax::Direct => format!("--fire {}", p.name()),
            FireSyntax::Usd => format!("murk:emission:fire = \"{}\"", p.name()),
        }
    }

    fn scale(self, s: f32) -> String {
        match self {
            FireSyntax::Scene => format!("scale = {s}"),
            FireSyntax::Direct => format!("--temperature-scale {s}"),
            FireSyntax::Usd => format!("murk:emission:scale = {s}"),
        }
    }
}

/// The warning for a temperature that never reaches the cutoff under
/// `units` (None when some voxel does, or when the grid holds nothing
/// above 0): which preset, or which scale, would make it glow.
pub fn no_glow(
    units: &FireUnits,
    t_max: f32,
    cutoff: f32,
    origin: Option<&(Dcc, String)>,
    syntax: FireSyntax,
) -> Option<String> {
    let floor = cutoff.max(crate::volume::blackbody::T_MIN);
    let reach = units.scale * t_max + units.offset;
    if !(t_max > 0.0) || reach >= floor {
        return None;
    }
    let glows = |p: FirePreset| p.kelvin_per_unit().is_some_and(|k| k * t_max >= floor);
    let mut msg = format!(
        "temperature max {} never reaches the {} K cutoff ({}: {} K), so nothing glows",
        short(t_max),
        short(cutoff),
        units.preset.name(),
        short(reach)
    );
    let pick = match origin {
        Some((dcc, _)) if glows(dcc.preset()) && dcc.preset() != units.preset => {
            Some((dcc.preset(), dcc.cache()))
        }
        _ => [
            (FirePreset::Houdini, Dcc::Houdini),
            (FirePreset::Blender, Dcc::Blender),
        ]
        .into_iter()
        .find(|(p, _)| *p != units.preset && glows(*p))
        .map(|(p, d)| (p, d.cache())),
    };
    // The scale that lifts the hottest voxel to the cutoff, rounded up.
    let need = (floor / t_max).ceil();
    match pick {
        Some((p, cache)) if t_max <= KELVIN_ABOVE => msg.push_str(&format!(
            "; this looks like a {cache}: {} (or {})",
            syntax.preset(p),
            syntax.scale(need)
        )),
        _ => msg.push_str(&format!(
            "; a temperature scale of at least {need} would: {}",
            syntax.scale(need)
        )),
    }
    Some(msg)
}

/// A number as a note prints it: 4 significant digits, no trailing zeros.
fn short(v: f32) -> String {
    let s = format!("{:.4}", v);
    let s = if v.abs() >= 1000.0 {
        format!("{}", v.round())
    } else {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    };
    if s == "-0" {
        "0".into()
    } else {
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn prov(creator: Option<&str>, keys: &[&str]) -> Provenance {
        Provenance {
            creator: creator.map(str::to_string),
            keys: keys.iter().map(|k| k.to_string()).collect(),
        }
    }

    #[test]
    fn the_writer_is_read_from_creator_and_keys() {
        let d = |p: Provenance| p.dcc().map(|(d, _)| d);
        assert_eq!(d(prov(Some("Blender/Smoke"), &[])), Some(Dcc::Blender));
        assert_eq!(
            d(prov(Some("Houdini 17.5.425/GEO_VDBTranslator"), &[])),
            Some(Dcc::Houdini)
        );
        assert_eq!(
            d(prov(Some("Houdini/SOP_OpenVDB_Write"), &[])),
            Some(Dcc::Houdini)
        );
        assert_eq!(d(prov(None, &["blender/smoke/dx"])), Some(Dcc::Blender));
        assert_eq!(
            d(prov(None, &["class", "file_voxel_size"])),
            Some(Dcc::Blender)
        );
        assert_eq!(d(prov(None, &["class", "file_bbox_min"])), None);
        assert_eq!(d(prov(Some("EmberGen"), &[])), None);
    }

    #[test]
    fn auto_reads_the_range_first_then_the_writer() {
        let hou = (Dcc::Houdini, "creator".to_string());
        let r = |t: Option<f32>, o: Option<&(Dcc, String)>| resolve(FirePreset::Auto, None, o, t);
        // Kelvin whoever wrote it once the range says so.
        assert_eq!(r(Some(2600.0), Some(&hou)).preset, FirePreset::Kelvin);
        assert_eq!(r(Some(1.8), Some(&hou)).scale, 5000.0);
        let b = (Dcc::Blender, "m".to_string());
        assert_eq!(r(Some(0.9), Some(&b)).scale, 1000.0);
        // Unknown writer, small range: Houdini's units, said in the note.
        let u = r(Some(1.8), None);
        assert_eq!(u.preset, FirePreset::Houdini);
        assert!(u.why.unwrap().contains("names no DCC"));
        // A constant temperature is kelvin; explicit keys win.
        assert_eq!(r(None, None).preset, FirePreset::Kelvin);
        let e = resolve(FirePreset::Auto, Some((2.0, 100.0)), Some(&hou), Some(1.0));
        assert_eq!(
            (e.preset, e.scale, e.offset),
            (FirePreset::Kelvin, 2.0, 100.0)
        );
        // A named preset is taken as named.
        assert_eq!(
            resolve(FirePreset::Kelvin, None, Some(&hou), Some(1.0)).scale,
            1.0
        );
        assert!(check_explicit(FirePreset::Houdini, true).is_err());
        assert!(check_explicit(FirePreset::Kelvin, true).is_ok());
    }

    #[test]
    fn no_glow_names_the_preset_that_would() {
        let kelvin = resolve(FirePreset::Kelvin, None, None, Some(1.8));
        let w = no_glow(&kelvin, 1.8, 500.0, None, FireSyntax::Direct).unwrap();
        assert_eq!(
            w,
            "temperature max 1.8 never reaches the 500 K cutoff (kelvin: 1.8 K), so nothing \
             glows; this looks like a Houdini pyro cache: --fire houdini (or \
             --temperature-scale 278)"
        );
        let b = (Dcc::Blender, "m".to_string());
        let w = no_glow(&kelvin, 0.8, 500.0, Some(&b), FireSyntax::Scene).unwrap();
        assert!(
            w.contains("Blender smoke/Mantaflow cache: fire = \"blender\""),
            "{w}"
        );
        // Blender's 1000 K per unit misses at 0.3; Houdini's 5000 reaches.
        let bl = resolve(FirePreset::Blender, None, None, Some(0.3));
        let w = no_glow(&bl, 0.3, 500.0, None, FireSyntax::Usd).unwrap();
        assert!(w.contains("murk:emission:fire = \"houdini\""), "{w}");
        // Reaching the cutoff, or nothing above 0: no warning.
        assert_eq!(no_glow(&bl, 0.6, 500.0, None, FireSyntax::Usd), None);
        assert_eq!(no_glow(&kelvin, 0.0, 500.0, None, FireSyntax::Usd), None);
        assert!(FirePreset::parse("embergen")
            .unwrap_err()
            .contains(PRESET_NAMES));
    }
}
