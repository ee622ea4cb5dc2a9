//! The scene's lights as UsdLux prims (`murk convert scene.toml x.usda`):
//! each kind with its transform, radiometric units, shaping and light-link
//! collections, so that the stage reads back to the same lights.

use std::path::Path;

use glam::{Affine3A, Vec3, Vec3A};

use super::{asset, d3, f, f3, matrix, quote, relative, Usda};
use crate::error::{Error, Result};
use crate::light::area::ShapeKind;
use crate::scene::{AreaSettings, LightSettings};

/// The transform of a light at `position` shining along `dir`: its local
/// −Z onto `dir`, +Y as close to world +Y as it can be (+Z when `dir` is
/// vertical).
pub fn light_frame(position: [f32; 3], dir: Vec3) -> Affine3A {
    let fw = dir.normalize();
    let up = if fw.y.abs() > 0.999 { Vec3::Z } else { Vec3::Y };
    let x = fw.cross(up).normalize();
    let y = x.cross(fw);
    Affine3A::from_cols(x.into(), y.into(), (-fw).into(), Vec3A::from(position))
}

/// The prim paths of the objects `link` takes (None: every object, the
/// collection's fallback); `paths` are the written objects' prims in
/// `objects`' order (level sets are not written).
pub(super) fn members(
    link: &crate::scene::LinkSettings,
    objects: &[String],
    paths: &[String],
) -> Option<Vec<String>> {
    let set = crate::light::link::ObjectSet::resolve(link, objects);
    if (0..objects.len()).all(|i| set.has(i)) {
        return None;
    }
    Some(
        paths
            .iter()
            .enumerate()
            .filter(|(i, _)| set.has(*i))
            .map(|(_, p)| p.clone())
            .collect(),
    )
}

/// A light's names and links as the stage writes them.
pub(super) struct LightItem<'a> {
    /// The prim's name.
    pub name: &'a str,
    /// murk's (kept as `murk:light:name` when the prim name had to change it).
    pub given: &'a str,
    pub group: Option<&'a str>,
    /// `collection:lightLink` and `collection:shadowLink` as their
    /// members' prim paths (None: everything, nothing written).
    pub links: [(&'static str, Option<Vec<String>>); 2],
    /// A moving light's keys (object → world, frames from the frame) and
    /// the shutter.
    pub motion: Option<(&'a [Key], [f32; 2])>,
}

/// A transform key: (time in frames from the frame, object → world).
pub(super) type Key = (f32, Affine3A);

/// A light prim's placement `frame` (its local → world map at the frame):
/// `still` writes it as it always has; a moving light's `xformOp:transform`
/// takes time samples of its pose as the render carries it,
/// M(t)·M(0)⁻¹·`frame` (`super::transform_op`).
fn place(u: &mut Usda, item: &LightItem, frame: &Affine3A, still: impl FnOnce(&mut Usda)) {
    let moving = item.motion.and_then(|(keys, shutter)| {
        let m = crate::animated_transform::AnimatedTransform::new(keys)?;
        Some((keys, shutter, m.at(0.0).inverse() * *frame))
    });
    match moving {
        Some((keys, shutter, post)) => {
            super::transform_op(u, super::FRAME, frame, keys, shutter, Some(&post))
        }
        None => still(u),
    }
}

/// UsdLux lights that read back to `l` exactly: `normalize` makes a sphere's
/// intensity I = L/4 (so intensity 4·scale and color = I) and a distant
/// light's irradiance E = L (intensity = scale, color = L).
pub(super) fn light(
    u: &mut Usda,
    item: &LightItem,
    l: &LightSettings,
    dir: &Path,
    out: &Path,
) -> Result<()> {
    let (name, given, group) = (item.name, item.given, item.group);
    let v = |a: [f32; 3]| Vec3::from(a);
    match l {
        // Written on the mesh's material (`scene::material`).
        LightSettings::Mesh { .. } => {}
        // UsdLux's dome follows OpenEXR's latlong layout, as murk's map does;
        // rotateXYZ turns about X, then Y, then Z, as murk's `rotate`.
        LightSettings::Environment {
            radiance,
            map,
            rotate,
            scale,
            ..
        } => {
            u.open("DomeLight", name, &[]);
            u.attr("color3f inputs:color", &f3(radiance.unwrap_or([1.0; 3])));
            u.attr("float inputs:intensity", &f(*scale));
            if let Some(m) = map {
                u.attr("asset inputs:texture:file", &texture(m, dir, out)?);
                u.attr("token inputs:texture:format", "\"latlong\"");
            }
            if let Some(r) = rotate {
                u.attr("float3 xformOp:rotateXYZ", &f3(*r));
                u.attr("uniform token[] xformOpOrder", "[\"xformOp:rotateXYZ\"]");
            }
        }
        LightSettings::Point {
            position,
            intensity,
            scale,
        } => {
            u.open("SphereLight", name, &[]);
            u.attr("color3f inputs:color", &f3(*intensity));
            u.attr("float inputs:intensity", &f(4.0 * scale));
            u.attr("bool inputs:normalize", "1");
            u.attr("bool treatAsPoint", "1");
            let at = Affine3A::from_translation(v(*position));
            place(u, item, &at, |u| {
                u.attr("double3 xformOp:translate", &d3(*position));
                u.attr("uniform token[] xformOpOrder", "[\"xformOp:translate\"]");
            });
        }
        LightSettings::Spot {
            from,
            to,
            intensity,
            coneangle,
            conedelta,
            scale,
        } => {
            u.open("SphereLight", name, &["ShapingAPI"]);
            u.attr("color3f inputs:color", &f3(*intensity));
            u.attr("float inputs:intensity", &f(4.0 * scale));
            u.attr("bool inputs:normalize", "1");
            u.attr("float inputs:shaping:cone:angle", &f(*coneangle));
            u.attr(
                "float inputs:shaping:cone:softness",
                &f(conedelta / coneangle),
            );
            u.attr("custom float murk:light:conedelta", &f(*conedelta));
            u.attr("custom float3 murk:light:from", &f3(*from));
            u.attr("custom float3 murk:light:to", &f3(*to));
            u.attr("bool treatAsPoint", "1");
            transform(u, item, &light_frame(*from, v(*to) - v(*from)));
        }
        LightSettings::Distant {
            direction,
            from,
            to,
            l,
            scale,
            angle,
        } => {
            let dir = match direction {
                Some(d) => v(*d),
                None => v(to.unwrap_or([0.0, 0.0, 1.0])) - v(from.unwrap_or([0.0; 3])),
            };
            u.open("DistantLight", name, &[]);
            u.attr("color3f inputs:color", &f3(*l));
            u.attr("float inputs:intensity", &f(*scale));
            u.attr("bool inputs:normalize", "1");
            // Authored even at 0: UsdLux's fallback is a 0.53° sun.
            u.attr("float inputs:angle", &f(*angle));
            if let Some(d) = direction {
                u.attr("custom float3 murk:light:direction", &f3(*d));
            }
            if let (Some(a), Some(b)) = (from, to) {
                u.attr("custom float3 murk:light:from", &f3(*a));
                u.attr("custom float3 murk:light:to", &f3(*b));
            }
            transform(u, item, &light_frame([0.0; 3], dir));
        }
        LightSettings::Rect(a)
        | LightSettings::Disk(a)
        | LightSettings::Sphere(a)
        | LightSettings::Cylinder(a) => area_light(u, item, l, a, dir, out)?,
    }
    if given != name {
        u.attr("custom string murk:light:name", &quote(given));
    }
    if let Some(g) = group {
        u.attr("custom string murk:light:group", &quote(g));
    }
    // UsdLux's links as explicit members: no root, these prims.
    for (c, m) in &item.links {
        if let Some(m) = m {
            u.attr(&format!("uniform bool collection:{c}:includeRoot"), "0");
            let targets: Vec<String> = m.iter().map(|p| format!("<{p}>")).collect();
            u.line(&format!(
                "rel collection:{c}:includes = [{}]",
                targets.join(", ")
            ));
        }
    }
    u.close();
    Ok(())
}

/// A rect, disk, sphere or cylinder light as its UsdLux prim: the same
/// inputs, the transform as one matrix.
/// An image file `m` of the scene file in `dir` as an asset path of the
/// stage `out` (relative to it where it can be).
fn texture(m: &Path, dir: &Path, out: &Path) -> Result<String> {
    let p = if m.is_absolute() {
        m.to_path_buf()
    } else {
        dir.join(m)
    };
    let p = std::fs::canonicalize(&p).map_err(|e| Error::io(&p, e))?;
    Ok(asset(&relative(&p, out)))
}

fn area_light(
    u: &mut Usda,
    item: &LightItem,
    l: &LightSettings,
    a: &AreaSettings,
    dir: &Path,
    out: &Path,
) -> Result<()> {
    let kind = match l {
        LightSettings::Rect(_) => "RectLight",
        LightSettings::Disk(_) => "DiskLight",
        LightSettings::Sphere(_) => "SphereLight",
        _ => "CylinderLight",
    };
    let shaped = crate::light::shaping::is_shaped(a);
    u.open(kind, item.name, if shaped { &["ShapingAPI"] } else { &[] });
    if shaped {
        u.attr(
            "float inputs:shaping:cone:angle",
            &f(a.cone_angle.unwrap_or(180.0)),
        );
        u.attr("float inputs:shaping:cone:softness", &f(a.cone_softness));
        u.attr("float inputs:shaping:focus", &f(a.focus));
        u.attr("color3f inputs:shaping:focusTint", &f3(a.focus_tint));
    }
    u.attr("color3f inputs:color", &f3(a.color));
    u.attr("float inputs:intensity", &f(a.intensity));
    u.attr("float inputs:exposure", &f(a.exposure));
    u.attr("bool inputs:normalize", if a.normalize { "1" } else { "0" });
    if let Some(t) = a.temperature {
        u.attr("bool inputs:enableColorTemperature", "1");
        u.attr("float inputs:colorTemperature", &f(t));
    }
    match crate::light::shape_kind(l) {
        Some(ShapeKind::Rect { w, h }) => {
            u.attr("float inputs:width", &f(w));
            u.attr("float inputs:height", &f(h));
            if let Some(t) = &a.texture {
                u.attr("asset inputs:texture:file", &texture(t, dir, out)?);
            }
        }
        Some(ShapeKind::Cylinder { r, length }) => {
            u.attr("float inputs:radius", &f(r));
            u.attr("float inputs:length", &f(length));
        }
        Some(ShapeKind::Disk { r } | ShapeKind::Sphere { r }) => {
            u.attr("float inputs:radius", &f(r));
        }
        None => {}
    }
    if a.two_sided {
        u.attr("custom bool murk:light:two_sided", "1");
    }
    transform(u, item, &a.transform.to_affine("transform")?);
    Ok(())
}

/// `place` for a prim written as one `xformOp:transform`.
fn transform(u: &mut Usda, item: &LightItem, m: &Affine3A) {
    place(u, item, m, |u| {
        u.attr("matrix4d xformOp:transform", &matrix(m));
        u.attr("uniform token[] xformOpOrder", "[\"xformOp:transform\"]");
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn light_frames_shine_down_minus_z() {
        let d = Vec3::new(0.3, -1.0, 0.2);
        let m = light_frame([1.0, 2.0, 3.0], d);
        let z = Vec3::from(m.transform_vector3a(Vec3A::NEG_Z));
        assert!((z - d.normalize()).length() < 1e-6);
        assert!((m.matrix3.determinant() - 1.0).abs() < 1e-6);
        let m = light_frame([0.0; 3], Vec3::NEG_Y);
        assert!((Vec3::from(m.transform_vector3a(Vec3A::NEG_Z)) - Vec3::NEG_Y).length() < 1e-6);
    }
}
