//! Motion blur's settings: the shutter interval and transform keyframes
//! (docs/dev/conventions.md#shutter). Times are in frames relative to the
//! frame being rendered; `fps` turns them into seconds.

use serde::{Deserialize, Serialize};

use super::settings::{positive, TransformSettings};
use crate::error::{Error, Result};

/// One keyframe of `transform = [{ t = 0, ... }, { t = 1, ... }]`: a
/// transform (`TransformSettings`' keys) at time `t`, in frames from the
/// frame being rendered.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TransformKey {
    pub t: f32,
    pub translate: Option<[f32; 3]>,
    pub rotate: Option<[f32; 3]>,
    pub scale: Option<[f32; 3]>,
    pub matrix: Option<Vec<f32>>,
}

impl TransformKey {
    fn transform(&self) -> TransformSettings {
        TransformSettings {
            translate: self.translate,
            rotate: self.rotate,
            scale: self.scale,
            matrix: self.matrix.clone(),
        }
    }
}

/// A volume's `transform`: one placement (`{ translate, ... }`), or
/// keyframes (`[{ t = 0, ... }, { t = 1, ... }]`) moving it.
#[derive(Clone, Debug, Serialize, PartialEq)]
#[serde(untagged)]
pub enum Placement {
    Fixed(TransformSettings),
    Keys(Vec<TransformKey>),
}

impl Default for Placement {
    fn default() -> Self {
        Placement::Fixed(TransformSettings::default())
    }
}

// By the value's shape (table or array), so each form keeps its own
// errors (an unknown key is named, not "matched no variant").
impl<'de> Deserialize<'de> for Placement {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Placement;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a transform table or an array of keyframes")
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                m: A,
            ) -> std::result::Result<Placement, A::Error> {
                let d = serde::de::value::MapAccessDeserializer::new(m);
                TransformSettings::deserialize(d).map(Placement::Fixed)
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                s: A,
            ) -> std::result::Result<Placement, A::Error> {
                let d = serde::de::value::SeqAccessDeserializer::new(s);
                Vec::<TransformKey>::deserialize(d).map(Placement::Keys)
            }
        }
        d.deserialize_any(V)
    }
}

impl Placement {
    /// The object → world map at the frame (t = 0, interpolated between
    /// keys as the render does) and the keys (empty for one placement),
    /// validated; errors name `field`.
    pub fn resolve(&self, field: &str) -> Result<(glam::Affine3A, Vec<(f32, glam::Affine3A)>)> {
        match self {
            Placement::Fixed(t) => Ok((t.to_affine(field)?, Vec::new())),
            Placement::Keys(k) => {
                let keys = keyframes(field, k)?;
                let Some((_, first)) = keys.first() else {
                    return Err(Error::setting(field, "needs at least one keyframe"));
                };
                let frame = crate::animated_transform::AnimatedTransform::new(&keys)
                    .map_or(*first, |m| m.at(0.0));
                Ok((frame, keys))
            }
        }
    }
}

/// `keys` as (time, map) pairs, validated: finite times in strictly
/// increasing order and valid transforms; errors name `field[i]`.
pub fn keyframes(field: &str, keys: &[TransformKey]) -> Result<Vec<(f32, glam::Affine3A)>> {
    let mut out: Vec<(f32, glam::Affine3A)> = Vec::with_capacity(keys.len());
    for (i, k) in keys.iter().enumerate() {
        let at = format!("{field}[{i}]");
        if !k.t.is_finite() {
            return Err(Error::setting(
                format!("{at}.t"),
                format!("must be finite, got {}", k.t),
            ));
        }
        if let Some((prev, _)) = out.last() {
            if k.t <= *prev {
                return Err(Error::setting(
                    format!("{at}.t"),
                    format!(
                        "keyframes out of order: t = {} follows t = {prev} (times must increase)",
                        k.t
                    ),
                ));
            }
        }
        out.push((k.t, k.transform().to_affine(&at)?));
    }
    Ok(out)
}

/// Resolved keys (an importer's): times strictly increasing, every time
/// and map finite; errors name `field[k].t` or `field`.
pub fn check_keys(field: &str, keys: &[(f32, glam::Affine3A)]) -> Result<()> {
    for (k, w) in keys.windows(2).enumerate() {
        if !(w[1].0 > w[0].0) {
            return Err(Error::setting(
                format!("{field}[{}].t", k + 1),
                format!(
                    "keyframes out of order: t = {} follows t = {} (times must increase)",
                    w[1].0, w[0].0
                ),
            ));
        }
    }
    if let Some((t, _)) = keys.iter().find(|(t, a)| !(t.is_finite() && a.is_finite())) {
        return Err(Error::setting(
            field,
            format!("the key at t = {t} is not finite"),
        ));
    }
    Ok(())
}

/// `[camera] shutter` and `fps`: a finite interval whose close is not
/// before its open, and a positive frame rate.
pub fn validate_shutter(shutter: [f32; 2], fps: f32) -> Result<()> {
    let [open, close] = shutter;
    if !(open.is_finite() && close.is_finite()) {
        return Err(Error::setting(
            "camera.shutter",
            format!("must be finite, got [{open}, {close}]"),
        ));
    }
    if close < open {
        return Err(Error::setting(
            "camera.shutter",
            format!(
                "closes before it opens: [{open}, {close}] (want [open, close], open <= close)"
            ),
        ));
    }
    positive("camera.fps", fps)
}

/// What moves over a scene's shutter, as `murk info` lists it.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct MotionReport {
    /// `[camera] shutter` (frames from the frame) and `fps`.
    pub shutter: [f32; 2],
    pub fps: f32,
    /// Whether the camera moves over the shutter.
    pub camera_moves: bool,
    pub moving: Vec<MovingObject>,
}

/// One moving volume, mesh or light.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct MovingObject {
    /// "volume", "mesh" or "light".
    pub kind: String,
    pub name: String,
    /// Transform keys (0: it moves by a velocity grid alone).
    pub keys: usize,
    /// The first and last key times (frames from the frame).
    pub key_range: Option<[f32; 2]>,
    /// The farthest a point of the object moves from its pose at the frame
    /// while the shutter is open, by its keys (world units).
    pub max_displacement: f32,
    /// A volume's velocity grid: its name and max speed (units per
    /// second, `velocity_scale` applied).
    pub velocity: Option<(String, f32)>,
}

/// Times a displacement is measured at across the shutter (keys besides).
const REPORT_SAMPLES: usize = 64;

/// The moving volumes, meshes and lights of `scene` over its shutter (none when
/// it is closed: nothing moves).
pub fn report(scene: &super::Scene) -> MotionReport {
    use crate::animated_transform::AnimatedTransform;
    let cam = &scene.camera;
    let sh = cam.shutter_interval();
    let mut out = MotionReport {
        shutter: cam.shutter,
        fps: cam.fps,
        camera_moves: sh.is_open() && AnimatedTransform::new(&cam_keys(cam)).is_some(),
        moving: Vec::new(),
    };
    if !sh.is_open() {
        return out;
    }
    let far = |keys: &[(f32, glam::Affine3A)], object: &crate::math::Bounds3| {
        let Some(m) = AnimatedTransform::new(keys) else {
            return 0.0;
        };
        let frame = m.at(0.0);
        let mut times: Vec<f32> = (0..=REPORT_SAMPLES)
            .map(|i| sh.open + (sh.close - sh.open) * i as f32 / REPORT_SAMPLES as f32)
            .collect();
        times.extend(
            keys.iter()
                .map(|k| k.0)
                .filter(|t| *t > sh.open && *t < sh.close),
        );
        let mut d = 0.0f32;
        for c in 0..8 {
            let o = glam::Vec3A::new(
                if c & 1 == 0 {
                    object.min.x
                } else {
                    object.max.x
                },
                if c & 2 == 0 {
                    object.min.y
                } else {
                    object.max.y
                },
                if c & 4 == 0 {
                    object.min.z
                } else {
                    object.max.z
                },
            );
            let p0 = frame.transform_point3a(o);
            for &t in &times {
                d = d.max((m.at(t).transform_point3a(o) - p0).length());
            }
        }
        d
    };
    let range = |keys: &[(f32, glam::Affine3A)]| {
        Some([keys.first()?.0, keys.last()?.0]).filter(|_| keys.len() > 1)
    };
    for (i, r) in scene.volumes.iter().enumerate() {
        let m = &r.motion;
        let moves = AnimatedTransform::new(&m.keys).is_some();
        let velocity = m.velocity.as_ref().map(|v| (v.name.clone(), v.max_speed()));
        if !moves && velocity.is_none() {
            continue;
        }
        out.moving.push(MovingObject {
            kind: "volume".into(),
            name: scene.volume_name(i),
            keys: if moves { m.keys.len() } else { 0 },
            key_range: range(&m.keys).filter(|_| moves),
            max_displacement: far(&m.keys, &r.extent),
            velocity,
        });
    }
    for mm in &scene.mesh_motion {
        let Some(mesh) = scene.meshes.get(mm.mesh) else {
            continue;
        };
        let Some(m) = AnimatedTransform::new(&mm.keys) else {
            continue;
        };
        // The frame-pose box, back in object space (a bound, if turned).
        let world = mesh
            .positions
            .iter()
            .fold(crate::math::Bounds3::EMPTY, |b, p| {
                b.union_point((*p).into())
            });
        let object = world.transformed(&m.at(0.0).inverse());
        out.moving.push(MovingObject {
            kind: "mesh".into(),
            name: mesh.name.clone(),
            keys: mm.keys.len(),
            key_range: range(&mm.keys),
            max_displacement: far(&mm.keys, &object),
            velocity: None,
        });
    }
    for lm in &scene.light_motion {
        let Some(s) = scene.lights.get(lm.light) else {
            continue;
        };
        let Some(m) = AnimatedTransform::new(&lm.keys) else {
            continue;
        };
        let world = light_extent(s);
        let object = world.transformed(&m.at(0.0).inverse());
        out.moving.push(MovingObject {
            kind: "light".into(),
            name: scene.light_name(lm.light).0,
            keys: lm.keys.len(),
            key_range: range(&lm.keys),
            max_displacement: if world.is_empty() {
                0.0
            } else {
                far(&lm.keys, &object)
            },
            velocity: None,
        });
    }
    out
}

/// The world box of a light at the frame whose points' motion `murk info`
/// measures: a point's or spot's position, an area light's shape (its
/// local box placed by its transform); empty for a distant light, which
/// only turns.
fn light_extent(s: &super::LightSettings) -> crate::math::Bounds3 {
    use super::LightSettings as L;
    use crate::math::Bounds3;
    let at = |p: [f32; 3]| Bounds3::new(p.into(), p.into());
    match s {
        L::Point { position, .. } => at(*position),
        L::Spot { from, .. } => at(*from),
        L::Rect(a) | L::Disk(a) | L::Sphere(a) | L::Cylinder(a) => {
            let r = a.radius.unwrap_or(0.5);
            let half = match s {
                L::Rect(_) => {
                    let [w, h] = a.size.unwrap_or([1.0, 1.0]);
                    [0.5 * w, 0.5 * h, 0.0]
                }
                L::Disk(_) => [r, r, 0.0],
                L::Sphere(_) => [r; 3],
                _ => [0.5 * a.length.unwrap_or(1.0), r, r],
            };
            let h = glam::Vec3A::from(half);
            let m = a
                .transform
                .to_affine("transform")
                .unwrap_or(glam::Affine3A::IDENTITY);
            Bounds3::new(-h, h).transformed(&m)
        }
        _ => Bounds3::EMPTY,
    }
}

/// The camera's keys (validated with the scene; none where they fail).
fn cam_keys(cam: &super::CameraSettings) -> Vec<(f32, glam::Affine3A)> {
    keyframes("camera.transform", &cam.transform).unwrap_or_default()
}

impl MotionReport {
    /// `murk info`'s lines: the shutter, then one per moving object.
    pub fn text(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let [open, close] = self.shutter;
        if close <= open {
            let _ = writeln!(s, "motion: shutter closed [{open}, {close}]: nothing moves");
            return s;
        }
        let _ = writeln!(
            s,
            "motion: shutter [{open}, {close}] frames at {} fps: {} moving volume(s), mesh(es) and light(s){}",
            self.fps,
            self.moving.len(),
            if self.camera_moves { ", the camera moves" } else { "" }
        );
        for m in &self.moving {
            let _ = write!(s, "  moving {} {:?}:", m.kind, m.name);
            if let Some([a, b]) = m.key_range {
                let _ = write!(
                    s,
                    " {} keys over t = {a}..{b}, up to {} units from its pose at the frame",
                    m.keys, m.max_displacement
                );
            }
            if let Some((g, v)) = &m.velocity {
                let _ = write!(s, " velocity grid '{g}' up to {v} units/s");
            }
            s.push('\n');
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn out_of_order_keys_and_backwards_shutters_name_the_field() {
        let k = |t: f32| TransformKey {
            t,
            ..TransformKey::default()
        };
        let e = keyframes("camera.transform", &[k(0.0), k(1.0), k(0.5)])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("camera.transform[2].t") && e.contains("out of order"),
            "{e}"
        );
        assert!(keyframes("camera.transform", &[k(0.0), k(f32::NAN)]).is_err());
        assert_eq!(keyframes("x", &[k(-0.5), k(0.5)]).unwrap().len(), 2);
        let e = validate_shutter([0.5, 0.25], 24.0).unwrap_err().to_string();
        assert!(e.contains("camera.shutter"), "{e}");
        assert!(validate_shutter([0.0, 0.0], 24.0).is_ok());
        let e = validate_shutter([0.0, 0.5], 0.0).unwrap_err().to_string();
        assert!(e.contains("camera.fps"), "{e}");
    }
}
