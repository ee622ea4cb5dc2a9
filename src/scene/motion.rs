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
