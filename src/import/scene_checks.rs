//! Scene-file checks beyond the types serde enforces (docs/user/cli.md#inputs-outputs-and-limits): TOML
//! errors on one line, arrays no longer than their keys take, and a
//! volume's derived values (world box, σt and le at its densest point,
//! optical depth) within `limits`.

use std::path::Path;

use glam::Vec3A;

use crate::error::{Error, Result};
use crate::math::Bounds3;
use crate::scene::file::VolumeEntry;
use crate::volume::{Density, Region};

/// A TOML error as one line with its line number, naming the key it is at
/// with `keyed` (`integrator.step`, `light[1].kind`), else (a syntax
/// error, or no key to be told) `scene`.
pub(crate) fn toml_error(e: toml::de::Error, text: &str, path: &Path, keyed: bool) -> Error {
    let msg = e.message().trim().replace('\n', "; ");
    let Some(s) = e.span() else {
        return Error::invalid(path, "scene", msg);
    };
    let at = s.start.min(text.len());
    let line = text[..at].matches('\n').count() + 1;
    let field = keyed.then(|| key_at(text, at)).flatten();
    let field = field.unwrap_or_else(|| "scene".into());
    Error::invalid(path, &field, format!("{msg} (line {line})"))
}

/// The dotted key of the line holding byte `at` of a TOML text: its table
/// header's name (an array of tables with the element's index) and the
/// line's own key. A plain scan, not a parser: for error messages only.
fn key_at(text: &str, at: usize) -> Option<String> {
    let start = text[..at].rfind('\n').map_or(0, |i| i + 1);
    let end = text[at..].find('\n').map_or(text.len(), |i| at + i);
    let here = text[start..end].trim();
    let mut table: Option<String> = None;
    let mut counts: Vec<(String, usize)> = Vec::new();
    for l in text[..start].lines().map(str::trim).chain([here]) {
        // A line of a multi-line array is no header.
        let Some(h) = l.strip_prefix('[').filter(|_| !l.contains(',')) else {
            continue;
        };
        let (name, array) = match h.strip_prefix('[') {
            Some(a) => (a.split("]]").next()?.trim().to_string(), true),
            None => (h.split(']').next()?.trim().to_string(), false),
        };
        table = Some(if array {
            let n = match counts.iter_mut().find(|(k, _)| *k == name) {
                Some((_, n)) => {
                    *n += 1;
                    *n
                }
                None => {
                    counts.push((name.clone(), 0));
                    0
                }
            };
            format!("{name}[{n}]")
        } else {
            name
        });
    }
    let key = match here.split_once('=') {
        Some((k, _)) if !here.starts_with('[') => Some(k.trim().trim_matches('"').to_string()),
        _ => None,
    };
    match (table, key) {
        (Some(t), Some(k)) => Some(format!("{t}.{k}")),
        (None, Some(k)) => Some(k),
        (t, None) => t,
    }
}

/// Every key takes at most 3 numbers but a transform's `matrix` (16): serde
/// reads the first 3 of a longer array and drops the rest, so a 4th value
/// (a typo, or RGBA where RGB is meant) is refused here, naming the key.
pub(crate) fn check_array_lengths(v: &toml::Value, key: &str, path: &Path) -> Result<()> {
    match v {
        toml::Value::Table(t) => {
            for (k, x) in t {
                let sub = if key.is_empty() {
                    k.clone()
                } else {
                    format!("{key}.{k}")
                };
                check_array_lengths(x, &sub, path)?;
            }
        }
        toml::Value::Array(a) => {
            let tables = a.iter().all(|x| x.is_table());
            if !tables && a.len() > 3 && !key.ends_with("matrix") {
                return Err(Error::invalid(
                    path,
                    key,
                    format!("takes at most 3 values, got {}", a.len()),
                ));
            }
            for (i, x) in a.iter().enumerate() {
                check_array_lengths(x, &format!("{key}[{i}]"), path)?;
            }
        }
        _ => {}
    }
    Ok(())
}

/// The keys a volume's range check blames: where its extent, placement,
/// coefficients and emission came from (scene keys, or a direct render's flags).
pub(crate) struct RangeKeys {
    pub extent: String,
    pub transform: String,
    pub coefficient: String,
    pub le: String,
}

/// Derived values of a volume within range (a scene file's volume, a USD
/// Volume through it): `check_region_limits` with the entry's keys.
pub(crate) fn check_region_range(
    r: &Region,
    v: &VolumeEntry,
    field: &str,
    path: &Path,
) -> Result<()> {
    let set = |f: &str| format!("{field}.{f}");
    let coefficient = if v.density_scale != 1.0 {
        "density_scale"
    } else if r.sigma_s.max_element() >= r.sigma_a.max_element() {
        "sigma_s"
    } else {
        "sigma_a"
    };
    let keys = RangeKeys {
        extent: set(if v.min.is_some() { "max" } else { "density" }),
        transform: set("transform"),
        coefficient: set(coefficient),
        le: set("le"),
    };
    let le = Vec3A::from(v.le).max_element() * v.density_scale;
    check_region_limits(r, le, &keys).map_err(|e| e.in_file(path))
}

/// Derived values of a region within range: its world box (the transform's
/// scale and translation applied), σt and `le` (radiance per unit density)
/// at its densest point, and the optical depth across it, which tracking
/// pays for in steps per ray. Errors are settings named by `keys`.
pub(crate) fn check_region_limits(r: &Region, le: f32, keys: &RangeKeys) -> Result<()> {
    use crate::limits::{MAX_COORD, MAX_OPTICAL_DEPTH, MAX_VALUE};
    let ext = r.extent;
    if !(ext.min.abs().max_element() <= MAX_COORD && ext.max.abs().max_element() <= MAX_COORD) {
        return Err(Error::setting(
            &keys.extent,
            format!("the volume's extent reaches beyond ±{MAX_COORD:e}"),
        ));
    }
    let wb = r.world_bounds();
    if !(wb.min.abs().max_element() <= MAX_COORD && wb.max.abs().max_element() <= MAX_COORD) {
        return Err(Error::setting(
            &keys.transform,
            format!("places the volume beyond ±{MAX_COORD:e}"),
        ));
    }
    let dmax = max_density(&r.density, &ext);
    let sigma_t = r.sigma_t().max_element() * dmax;
    let le = le * dmax;
    if !(sigma_t <= MAX_VALUE && le <= MAX_VALUE) {
        return Err(Error::setting(
            if le > MAX_VALUE {
                &keys.le
            } else {
                &keys.coefficient
            },
            format!("σt or le at the densest point (density {dmax}) exceeds {MAX_VALUE:e}"),
        ));
    }
    let depth = sigma_t * wb.diagonal().length();
    if !(depth <= MAX_OPTICAL_DEPTH) {
        return Err(Error::setting(
            &keys.coefficient,
            format!(
                "optical depth {depth:e} across the volume is over {MAX_OPTICAL_DEPTH:e} \
                 (a ray would take that many tracking steps; the volume is opaque long before)"
            ),
        ));
    }
    Ok(())
}

/// The largest density value of a field over its extent.
fn max_density(d: &Density, ext: &Bounds3) -> f32 {
    match d {
        Density::Constant => 1.0,
        Density::Dense(g) => g.data.iter().fold(0.0, |m, &x| m.max(x)),
        Density::Sparse(g) => g.value_stats().map_or(0.0, |s| s.1.max(0.0)),
        Density::Exponential(e) => {
            // a·e^(−b·h) is largest at a corner of the box (h is linear).
            ext.corners()
                .into_iter()
                .map(|c| e.density(ext, c))
                .fold(0.0, f32::max)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::key_at;

    #[test]
    fn a_tomls_offset_names_its_table_and_key() {
        let t = "[film]\nwidth = 8\n[[light]]\nkind = \"point\"\n[[light]]\nkind = \"sun\"\n[integrator]\nstep = -1\n";
        let at = |needle: &str| key_at(t, t.find(needle).unwrap()).unwrap();
        assert_eq!(at("8"), "film.width");
        assert_eq!(at("\"point\""), "light[0].kind");
        assert_eq!(at("\"sun\""), "light[1].kind");
        assert_eq!(at("-1"), "integrator.step");
        assert_eq!(at("[integrator]"), "integrator");
        assert_eq!(key_at("spp = 0\n", 6).unwrap(), "spp");
    }
}
