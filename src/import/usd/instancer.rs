//! UsdGeomPointInstancer: instance i of prototype protoIndices[i] sits at
//! instancer-world × translate(positions[i]) × rotate(orientations[i]) ×
//! scale(scales[i]) × the prototype's own transform (UsdGeom's
//! ComputeInstanceTransformsAtTime, column-vector form), at the render
//! time. `invisibleIds` hide instances by `ids` (else by index). Prototypes
//! render only through their instances (Hydra's rule): `collect` skips
//! their subtrees. A Volume instance shares its prototype's grids (one read,
//! the voxels shared); a Mesh instance is its triangles placed again. A
//! prototype may hold PointInstancers of its own (nested instancing, as
//! UsdImaging draws it): each outer instance places the inner instancer's
//! instances again, up to `MAX_NESTING` levels.

use glam::{DMat4, DQuat, DVec3};

use super::read::Reader;
use crate::error::Result;

/// PointInstancers inside prototypes, inside prototypes, ...: deeper is
/// refused (a prototype that holds its own instancer would never end).
pub const MAX_NESTING: usize = 8;

/// One instancer at the render time.
pub struct Instancer {
    pub path: String,
    /// The instancer's own world transform, where it is not itself an
    /// instance.
    pub world: DMat4,
    /// Prototype root prims, by index.
    pub prototypes: Vec<String>,
    /// (index, prototype index, instancer-from-prototype-parent) per
    /// visible instance: translate × rotate × scale.
    pub instances: Vec<(usize, usize, DMat4)>,
}

fn quats(r: &Reader, prim: &str, name: &str) -> Result<Option<Vec<DQuat>>> {
    use openusd::sdf::Value;
    let q = |w: f64, x: f64, y: f64, z: f64| DQuat::from_xyzw(x, y, z, w).normalize();
    Ok(match r.value(prim, name)? {
        None => None,
        Some(Value::QuathVec(v)) => Some(
            v.iter()
                .map(|a| q(a.w.to_f64(), a.x.to_f64(), a.y.to_f64(), a.z.to_f64()))
                .collect(),
        ),
        Some(Value::QuatfVec(v)) => Some(
            v.iter()
                .map(|a| q(a.w as f64, a.x as f64, a.y as f64, a.z as f64))
                .collect(),
        ),
        Some(Value::QuatdVec(v)) => Some(v.iter().map(|a| q(a.w, a.x, a.y, a.z)).collect()),
        Some(_) => {
            return Err(r.err(
                &format!("{prim}.{name}"),
                "must be a quath[], quatf[] or quatd[]",
            ))
        }
    })
}

/// The instancer at `prim`: its prototypes and visible instances, each
/// checked against `limits::MAX_USD_INSTANCES` (`so_far` instances already
/// made by other instancers).
pub fn read(r: &mut Reader, prim: &str, so_far: usize) -> Result<Instancer> {
    let at = |n: &str| format!("{prim}.{n}");
    let prototypes = r.targets(prim, "prototypes")?;
    let indices = r.ints(prim, "protoIndices")?.unwrap_or_default();
    let n = indices.len();
    if so_far + n > crate::limits::MAX_USD_INSTANCES {
        return Err(r.err(
            &at("protoIndices"),
            format!(
                "{} instances over the stage, more than murk's {} (limits::MAX_USD_INSTANCES)",
                so_far + n,
                crate::limits::MAX_USD_INSTANCES
            ),
        ));
    }
    if let Some(i) = indices
        .iter()
        .position(|&k| k < 0 || k as usize >= prototypes.len())
    {
        return Err(r.err(
            &at("protoIndices"),
            format!(
                "index {} at {i} is outside the {} prototypes",
                indices[i],
                prototypes.len()
            ),
        ));
    }
    let positions = r.vec3s(prim, "positions")?.unwrap_or_default();
    if positions.len() != n {
        return Err(r.err(
            &at("positions"),
            format!("has {} entries, protoIndices {n}", positions.len()),
        ));
    }
    let orientations = quats(r, prim, "orientations")?;
    let scales = r.vec3s(prim, "scales")?;
    for (name, len) in [
        ("orientations", orientations.as_ref().map(Vec::len)),
        ("scales", scales.as_ref().map(Vec::len)),
    ] {
        if let Some(len) = len.filter(|l| *l != n) {
            return Err(r.err(&at(name), format!("has {len} entries, protoIndices {n}")));
        }
    }
    let ids = r.ints(prim, "ids")?;
    if let Some(len) = ids.as_ref().map(Vec::len).filter(|l| *l != n) {
        return Err(r.err(&at("ids"), format!("has {len} entries, protoIndices {n}")));
    }
    let invisible = r.ints(prim, "invisibleIds")?.unwrap_or_default();
    let world = r.world(prim)?;
    let mut instances = Vec::with_capacity(n);
    for (i, &k) in indices.iter().enumerate() {
        let id = ids.as_ref().map_or(i as i64, |ids| ids[i]);
        if invisible.contains(&id) {
            continue;
        }
        let p = positions[i];
        let t = DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64);
        let q = orientations.as_ref().map_or(DQuat::IDENTITY, |o| o[i]);
        let s = scales.as_ref().map_or(DVec3::ONE, |s| {
            DVec3::new(s[i][0] as f64, s[i][1] as f64, s[i][2] as f64)
        });
        instances.push((
            i,
            k as usize,
            DMat4::from_scale_rotation_translation(s, q, t),
        ));
    }
    Ok(Instancer {
        path: prim.to_string(),
        world,
        prototypes,
        instances,
    })
}

/// The transform from prototype root `root`'s parent to `prim` inside it
/// (the root's own transform included), for an instance to go on top of.
pub fn in_prototype(r: &mut Reader, root: &str, prim: &str) -> Result<DMat4> {
    let parent = match root.rfind('/') {
        Some(0) | None => "/",
        Some(i) => &root[..i],
    };
    let up = r.world(parent)?;
    Ok(up.inverse() * r.world(prim)?)
}
