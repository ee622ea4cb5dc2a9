//! Velocity fields for motion blur (docs/dev/conventions.md#velocity): a
//! vec3 grid named as the DCCs write it — `vel` (Houdini), `velocity`
//! (Blender), `v` — or three scalar grids `name.x`, `name.y`, `name.z`,
//! read from the density's VDB file.

use std::collections::BTreeMap;
use std::path::Path;

use crate::error::{Error, Result};
use crate::volume::{SparseVec3Grid, Velocity};

/// The velocity grid names murk looks for, in order.
pub const NAMES: [&str; 3] = ["vel", "velocity", "v"];

/// How a velocity is stored in a file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Stored {
    /// One vec3 grid of this name.
    Vec3(String),
    /// Scalar grids `base.x`, `base.y`, `base.z`.
    Components(String),
}

impl Stored {
    /// The name `info` and errors show: `vel`, or `vel.x/.y/.z`.
    pub fn label(&self) -> String {
        match self {
            Stored::Vec3(n) => n.clone(),
            Stored::Components(n) => format!("{n}.x/.y/.z"),
        }
    }
}

/// Which velocity `grids` (name, is a vec3 grid) hold: `name` when given
/// (a vec3 grid, or its `.x/.y/.z`), else the first of `NAMES` present.
pub fn find(grids: &[(String, bool)], name: Option<&str>) -> Option<Stored> {
    let has = |n: &str, vec3: bool| grids.iter().any(|(g, v)| g == n && *v == vec3);
    let of = |n: &str| {
        if has(n, true) {
            Some(Stored::Vec3(n.to_string()))
        } else if ["x", "y", "z"]
            .iter()
            .all(|c| has(&format!("{n}.{c}"), false))
        {
            Some(Stored::Components(n.to_string()))
        } else {
            None
        }
    };
    match name {
        Some(n) => of(n),
        None => NAMES.iter().find_map(|n| of(n)),
    }
}

/// The velocity field of the VDB `vp` for the key `key`: the grid `name`
/// (an error when the file lacks it), else the first of `NAMES` it holds
/// (None when none); `scale` multiplies it (0: none). Every vector must be
/// finite; errors name the file, the key and the grid.
pub fn load(vp: &Path, name: Option<&str>, scale: f32, key: &str) -> Result<Option<Velocity>> {
    if scale == 0.0 || crate::fs::FileKind::of(vp) != crate::fs::FileKind::Vdb {
        return Ok(None);
    }
    let grids = crate::import::vdb::grid_kinds(vp)?;
    let Some(stored) = find(&grids, name) else {
        return match name {
            None => Ok(None),
            Some(n) => Err(Error::invalid(
                vp,
                key,
                format!("no vec3 grid '{n}' (nor scalar grids {n}.x/.y/.z) in the file"),
            )),
        };
    };
    let label = stored.label();
    let field = format!("{key}: grid '{label}'");
    let grid = match &stored {
        Stored::Vec3(n) => {
            crate::import::vdb::read_vec3_grid(vp, Some(n)).map_err(|e| e.for_key(&field))?
        }
        Stored::Components(n) => components(vp, n, &field)?,
    };
    if let Some((ijk, v)) = grid.find_value(|v| !v.iter().all(|c| c.is_finite())) {
        return Err(Error::invalid(
            vp,
            &field,
            format!("voxel {ijk:?} holds {v:?}; velocities must be finite"),
        ));
    }
    Ok(Some(Velocity::new(grid, scale, label)))
}

/// Three scalar grids `n.x/.y/.z` as one vec3 grid (they must share a
/// transform); a voxel active in any of them is active.
fn components(vp: &Path, n: &str, field: &str) -> Result<SparseVec3Grid> {
    let mut voxels: BTreeMap<[i32; 3], [f32; 3]> = BTreeMap::new();
    let mut xform = None;
    for (axis, c) in ["x", "y", "z"].iter().enumerate() {
        let g = crate::import::vdb::read_grid(vp, Some(&format!("{n}.{c}")))
            .map_err(|e| e.for_key(field))?;
        match xform {
            None => xform = Some(g.index_to_world),
            Some(m) if m != g.index_to_world => {
                return Err(Error::invalid(
                    vp,
                    field,
                    format!("{n}.{c} has another transform than {n}.x"),
                ))
            }
            _ => {}
        }
        for (ijk, v) in g.active_voxels() {
            voxels.entry(ijk).or_insert([0.0; 3])[axis] = v;
        }
    }
    let to_world = xform.unwrap_or(glam::Affine3A::IDENTITY);
    Ok(SparseVec3Grid::from_voxels(voxels, to_world))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_found_in_order_and_components_count() {
        let g = |v: &[(&str, bool)]| -> Vec<(String, bool)> {
            v.iter().map(|(n, b)| (n.to_string(), *b)).collect()
        };
        let both = g(&[("density", false), ("v", true), ("vel", true)]);
        assert_eq!(find(&both, None), Some(Stored::Vec3("vel".into())));
        let xyz = g(&[("vel.x", false), ("vel.y", false), ("vel.z", false)]);
        assert_eq!(find(&xyz, None), Some(Stored::Components("vel".into())));
        assert_eq!(find(&xyz[..2], None), None);
        // A scalar `vel` is no velocity.
        assert_eq!(find(&g(&[("vel", false)]), None), None);
        assert_eq!(
            find(&both, Some("v")).map(|s| s.label()),
            Some("v".to_string())
        );
    }
}
