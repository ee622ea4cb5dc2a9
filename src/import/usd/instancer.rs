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
//!
//! Over an open shutter each instance moves by keys taken as a Volume's
//! are (`motion`): `velocities` and `angularVelocities` (per second: t
//! time codes after the frame an instance sits at p + v·t/tcps, turned by
//! |ω|·t/tcps degrees about ω after its orientation, tcps the stage's
//! timeCodesPerSecond, as UsdGeom extrapolates them), else the time
//! samples of `positions`, `orientations` and `scales`, and the
//! instancer's own time-sampled xformOps (a nested instancer moves by its
//! own arrays only).

use std::collections::HashMap;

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
    let trs = transforms(r, prim, n, None)?;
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
        instances.push((i, k as usize, trs[i]));
    }
    Ok(Instancer {
        path: prim.to_string(),
        world,
        prototypes,
        instances,
    })
}

/// The per-instance arrays that move instances, as UsdGeom reads them.
const MOVING_ARRAYS: [&str; 5] = [
    "positions",
    "orientations",
    "scales",
    "velocities",
    "angularVelocities",
];

/// Each of the `n` instances' translate × rotate × scale, at the render
/// time, or `dt` time codes after it (the keys of `motion`): with
/// `velocities` (`angularVelocities`), the frame's positions
/// (orientations) carried along them for dt/timeCodesPerSecond seconds;
/// without, the arrays' values at that time.
fn transforms(r: &mut Reader, prim: &str, n: usize, dt: Option<f64>) -> Result<Vec<DMat4>> {
    let at = |n: &str| format!("{prim}.{n}");
    let frame = r.time;
    let read = |r: &mut Reader, name: &str, when: f64| {
        r.time = when;
        let v = r.vec3s(prim, name);
        r.time = frame;
        v
    };
    let later = frame + dt.unwrap_or(0.0);
    let velocities = per_second(r, prim, "velocities", n)?;
    let spins = per_second(r, prim, "angularVelocities", n)?;
    let tcps = r.stage.time_codes_per_second();
    let seconds = dt.unwrap_or(0.0) / if tcps > 0.0 { tcps } else { 24.0 };
    let when = if velocities.is_some() { frame } else { later };
    let positions = read(r, "positions", when)?.unwrap_or_default();
    if positions.len() != n {
        return Err(r.err(
            &at("positions"),
            format!("has {} entries, protoIndices {n}", positions.len()),
        ));
    }
    r.time = if spins.is_some() { frame } else { later };
    let orientations = quats(r, prim, "orientations");
    r.time = frame;
    let orientations = orientations?;
    let scales = read(r, "scales", later)?;
    for (name, len) in [
        ("orientations", orientations.as_ref().map(Vec::len)),
        ("scales", scales.as_ref().map(Vec::len)),
    ] {
        if let Some(len) = len.filter(|l| *l != n) {
            return Err(r.err(&at(name), format!("has {len} entries, protoIndices {n}")));
        }
    }
    let v3 = |p: [f32; 3]| DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64);
    Ok((0..n)
        .map(|i| {
            let mut t = v3(positions[i]);
            if let Some(v) = &velocities {
                t += v3(v[i]) * seconds;
            }
            let mut q = orientations.as_ref().map_or(DQuat::IDENTITY, |o| o[i]);
            if let Some(w) = &spins {
                // Degrees a second about ω, after the orientation.
                let w = v3(w[i]);
                if let Some(axis) = w.try_normalize() {
                    q = DQuat::from_axis_angle(axis, (w.length() * seconds).to_radians()) * q;
                }
            }
            let s = scales.as_ref().map_or(DVec3::ONE, |s| v3(s[i]));
            DMat4::from_scale_rotation_translation(s, q, t)
        })
        .collect())
}

/// `velocities` or `angularVelocities` at the render time: `n` vectors
/// (`Reader::vec3s` names a non-finite one), None when unauthored.
fn per_second(r: &Reader, prim: &str, name: &str, n: usize) -> Result<Option<Vec<[f32; 3]>>> {
    let Some(v) = r.vec3s(prim, name)? else {
        return Ok(None);
    };
    if v.len() != n {
        return Err(r.err(
            &format!("{prim}.{name}"),
            format!("has {} entries, protoIndices {n}", v.len()),
        ));
    }
    Ok(Some(v))
}

/// Where a PointInstancer's instance came from: what its motion over the
/// shutter is read from once the shutter is known (`motion`).
#[derive(Clone, Debug)]
pub struct InstanceOf {
    pub instancer: String,
    /// The instanced prim inside the prototype.
    pub prim: String,
    /// The instance's index in the instancer's arrays.
    pub index: usize,
    /// The outer instance's world transform, for an instancer nested in a
    /// prototype (which moves by its own arrays alone); None: the
    /// instancer's own world transform, at each key's time.
    pub outer: Option<DMat4>,
    /// Prototype root's parent → the instanced prim.
    pub local: DMat4,
}

/// Per instancer (and whether nested): its key times (time codes from the
/// frame) and, at each, (instancer-world ×) translate × rotate × scale
/// per instance.
#[derive(Default)]
pub struct MotionCache {
    keys: HashMap<(String, bool), Vec<KeyOfAll>>,
}

/// A key time (from the frame) and each instance's matrix then.
type KeyOfAll = (f64, Vec<DMat4>);

/// The keys (time from the frame, prim → world) of the instanced prim
/// `of` over `shutter` (time codes from the frame): at the shutter's ends
/// and at the time samples inside it of the instancer's arrays and (not
/// nested) xformOps; empty over a closed shutter, or where every key is
/// `at_frame` (still), as `Reader::motion_samples`.
pub fn motion(
    r: &mut Reader,
    of: &InstanceOf,
    [open, close]: [f32; 2],
    at_frame: DMat4,
    cache: &mut MotionCache,
) -> Result<Vec<(f64, DMat4)>> {
    let (open, close) = (open as f64, close as f64);
    if open.is_nan() || close.is_nan() || close <= open {
        return Ok(Vec::new());
    }
    let key = (of.instancer.clone(), of.outer.is_some());
    if !cache.keys.contains_key(&key) {
        let prim = of.instancer.as_str();
        let frame = r.time;
        let n = r.ints(prim, "protoIndices")?.unwrap_or_default().len();
        let (a, b) = (frame + open, frame + close);
        let mut inner = r.attr_times_within(prim, &MOVING_ARRAYS, a, b)?;
        if of.outer.is_none() {
            inner.extend(r.xform_times_within(prim, a, b));
        }
        inner.sort_by(f64::total_cmp);
        inner.dedup();
        let mut keys = Vec::with_capacity(inner.len() + 2);
        for t in std::iter::once(a).chain(inner).chain(std::iter::once(b)) {
            let world = match of.outer {
                Some(_) => DMat4::IDENTITY,
                None => r.world_at(prim, t)?,
            };
            let trs = transforms(r, prim, n, Some(t - frame))?;
            keys.push((t - frame, trs.into_iter().map(|m| world * m).collect()));
        }
        cache.keys.insert(key.clone(), keys);
    }
    let outer = of.outer.unwrap_or(DMat4::IDENTITY);
    let mut out: Vec<(f64, DMat4)> = cache.keys[&key]
        .iter()
        .filter_map(|(t, ms)| ms.get(of.index).map(|m| (*t, outer * *m * of.local)))
        .collect();
    if out.iter().all(|(_, m)| *m == at_frame) {
        out.clear();
    }
    if let Some((t, _)) = out.iter().find(|(_, m)| !m.is_finite()) {
        return Err(r.err(
            &of.instancer,
            format!(
                "instance {}'s transform at time code {} is not finite",
                of.index,
                r.time + t
            ),
        ));
    }
    Ok(out)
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
