//! Material binding as UsdShade resolves it (UsdShadeMaterialBindingAPI,
//! "Material Resolution"): for a purpose, the closest binding up the
//! namespace wins unless an ancestor's binding says
//! `bindMaterialAs = "strongerThanDescendants"`; at each prim the
//! collection bindings (`material:binding:collection:NAME`, in name order)
//! come before the direct one. murk renders final frames, so it asks for
//! the `full` purpose, then the all-purpose binding, and as a last resort a
//! `preview` one (a stage that binds only a preview look).

use super::read::Reader;
use crate::error::Result;

/// The purposes murk asks for, in order ("" is all-purpose).
const PURPOSES: [&str; 3] = [":full", "", ":preview"];

/// The bound Material of `prim`, if any (its path, unchecked).
pub fn bound_material(r: &Reader, prim: &str) -> Result<Option<String>> {
    for purpose in PURPOSES {
        if let Some(m) = resolve(r, prim, purpose)? {
            return Ok(Some(m));
        }
    }
    Ok(None)
}

fn ancestors(prim: &str) -> impl Iterator<Item = &str> {
    let mut p = Some(prim);
    std::iter::from_fn(move || {
        let cur = p?;
        p = match cur.rfind('/') {
            Some(0) | None => None,
            Some(i) => Some(&cur[..i]),
        };
        Some(cur)
    })
}

fn resolve(r: &Reader, prim: &str, purpose: &str) -> Result<Option<String>> {
    let mut found: Option<String> = None;
    for at in ancestors(prim) {
        let Some((material, rel)) = binding_at(r, at, prim, purpose)? else {
            continue;
        };
        let stronger = matches!(
            r.metadata(at, &rel, "bindMaterialAs")?,
            Some(openusd::sdf::Value::Token(t)) if t.as_str() == "strongerThanDescendants"
        );
        if found.is_none() || stronger {
            found = Some(material);
        }
    }
    Ok(found)
}

/// The binding authored on `at` that applies to `prim` for `purpose`:
/// (material, relationship name).
fn binding_at(r: &Reader, at: &str, prim: &str, purpose: &str) -> Result<Option<(String, String)>> {
    let names = r.property_names(at)?;
    let coll = format!("material:binding{purpose}:collection:");
    let mut collections: Vec<&String> = names
        .iter()
        .filter(|n| {
            n.strip_prefix(&coll)
                .is_some_and(|rest| !rest.is_empty() && !rest.contains(':'))
        })
        .collect();
    collections.sort();
    for rel in collections {
        // [the collection, the material].
        let t = r.targets(at, rel)?;
        if let [collection, material] = t.as_slice() {
            if in_collection(r, collection, prim)? {
                return Ok(Some((material.clone(), rel.clone())));
            }
        }
    }
    let direct = format!("material:binding{purpose}");
    if names.contains(&direct) {
        if let Some(t) = r.targets(at, &direct)?.into_iter().next() {
            return Ok(Some((t, direct)));
        }
    }
    Ok(None)
}

/// Whether `prim` belongs to collection `path` (`/Owner.collection:NAME`):
/// included by itself or an ancestor (`expandPrims`, the fallback rule) and
/// not excluded by a closer path.
fn in_collection(r: &Reader, path: &str, prim: &str) -> Result<bool> {
    let Some((owner, prop)) = path.split_once('.') else {
        return Ok(false);
    };
    let covers = |t: &str| prim == t || (prim.starts_with(t) && prim[t.len()..].starts_with('/'));
    let closest = |rel: &str| -> Result<Option<usize>> {
        Ok(r.targets(owner, &format!("{prop}:{rel}"))?
            .iter()
            .filter(|t| covers(t))
            .map(|t| t.len())
            .max())
    };
    let rule = r.token(owner, &format!("{prop}:expansionRule"))?;
    let include_root = r.bool(owner, &format!("{prop}:includeRoot"))?;
    let included = match closest("includes")? {
        Some(_) if rule.as_deref() == Some("explicitOnly") => r
            .targets(owner, &format!("{prop}:includes"))?
            .iter()
            .any(|t| t == prim),
        Some(n) => Some(n) > closest("excludes")?,
        None => include_root == Some(true) && closest("excludes")?.is_none(),
    };
    Ok(included)
}
