//! Checks of a light's settings, as the scene file and the importers give
//! them: each bad field named by its path (`light[0].radius`), and the
//! local shape of an area light.

use glam::Vec3A;

use crate::error::{Error, Result};
use crate::scene::settings::{finite3, non_negative3};
use crate::scene::{AreaSettings, LightSettings};

use super::{area, area_radiance, distant_direction, shaping};

/// Check a light's settings; `field` is like `light[0]`.
pub fn validate(s: &LightSettings, field: &str) -> Result<()> {
    let f = |k: &str| format!("{field}.{k}");
    let scale_ok = |scale: f32| {
        if scale.is_finite() && scale >= 0.0 {
            Ok(())
        } else {
            Err(Error::setting(
                f("scale"),
                format!("must be >= 0, got {scale}"),
            ))
        }
    };
    match s {
        LightSettings::Point {
            position,
            intensity,
            scale,
        } => {
            finite3(&f("position"), *position)?;
            non_negative3(&f("intensity"), *intensity)?;
            scale_ok(*scale)
        }
        LightSettings::Spot {
            from,
            to,
            intensity,
            coneangle,
            conedelta,
            scale,
        } => {
            finite3(&f("from"), *from)?;
            finite3(&f("to"), *to)?;
            non_negative3(&f("intensity"), *intensity)?;
            if Vec3A::from(*to) == Vec3A::from(*from) {
                return Err(Error::setting(f("to"), "equals from"));
            }
            if !(*coneangle > 0.0 && *coneangle <= 180.0) {
                return Err(Error::setting(
                    f("coneangle"),
                    format!("must be in (0, 180], got {coneangle}"),
                ));
            }
            if !(*conedelta >= 0.0 && conedelta <= coneangle) {
                return Err(Error::setting(
                    f("conedelta"),
                    format!("must be in [0, coneangle], got {conedelta}"),
                ));
            }
            scale_ok(*scale)
        }
        LightSettings::Distant {
            direction,
            from,
            to,
            l,
            scale,
            angle,
        } => {
            non_negative3(&f("L"), *l)?;
            if !(angle.is_finite() && (0.0..=360.0).contains(angle)) {
                return Err(Error::setting(
                    f("angle"),
                    format!("must be in [0, 360] degrees, got {angle}"),
                ));
            }
            if direction.is_some() && (from.is_some() || to.is_some()) {
                return Err(Error::setting(
                    f("direction"),
                    "give direction or from/to, not both",
                ));
            }
            let d = distant_direction(*direction, *from, *to);
            if !d.is_finite() || d.length_squared() == 0.0 {
                return Err(Error::setting(
                    f("direction"),
                    "must be a non-zero finite vector",
                ));
            }
            scale_ok(*scale)
        }
        LightSettings::Environment {
            radiance,
            map,
            rotate,
            scale,
            image,
        } => {
            match (radiance, map) {
                (Some(_), Some(_)) => {
                    return Err(Error::setting(f("map"), "give radiance or map, not both"))
                }
                (None, None) => return Err(Error::setting(f("radiance"), "give radiance or map")),
                (Some(r), None) => non_negative3(&f("radiance"), *r)?,
                (None, Some(_)) => {
                    if image.is_none() {
                        return Err(Error::setting(f("map"), "was not read"));
                    }
                }
            }
            if let Some(r) = rotate {
                finite3(&f("rotate"), *r)?;
            }
            scale_ok(*scale)
        }
        LightSettings::Rect(a)
        | LightSettings::Disk(a)
        | LightSettings::Sphere(a)
        | LightSettings::Cylinder(a) => {
            validate_area(a, shape_kind(s).expect("an area light"), field)
        }
        // Its emission is checked with the meshes (`scene::validate_meshes`).
        LightSettings::Mesh { .. } => Ok(()),
    }
}

/// The local shape of an area light's settings (UsdLux's fallbacks: a
/// 1 × 1 rect, radius 0.5, length 1); None for the other lights.
pub fn shape_kind(s: &LightSettings) -> Option<area::ShapeKind> {
    use area::ShapeKind as K;
    let r = |a: &AreaSettings| a.radius.unwrap_or(0.5);
    Some(match s {
        LightSettings::Rect(a) => {
            let [w, h] = a.size.unwrap_or([1.0, 1.0]);
            K::Rect { w, h }
        }
        LightSettings::Disk(a) => K::Disk { r: r(a) },
        LightSettings::Sphere(a) => K::Sphere { r: r(a) },
        LightSettings::Cylinder(a) => K::Cylinder {
            r: r(a),
            length: a.length.unwrap_or(1.0),
        },
        _ => return None,
    })
}

fn validate_area(a: &AreaSettings, kind: area::ShapeKind, field: &str) -> Result<()> {
    use area::ShapeKind as K;
    let f = |k: &str| format!("{field}.{k}");
    let positive = |k: &str, v: f32| {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(Error::setting(f(k), format!("must be > 0, got {v}")))
        }
    };
    if !(a.intensity.is_finite() && a.intensity >= 0.0) {
        return Err(Error::setting(
            f("intensity"),
            format!("must be finite and >= 0, got {}", a.intensity),
        ));
    }
    if !a.exposure.is_finite() || a.exposure.abs() > 64.0 {
        return Err(Error::setting(
            f("exposure"),
            format!("must be finite, within ±64, got {}", a.exposure),
        ));
    }
    non_negative3(&f("color"), a.color)?;
    if let Some(t) = a.temperature {
        if !(t.is_finite() && t >= crate::volume::blackbody::T_MIN) {
            return Err(Error::setting(
                f("temperature"),
                format!(
                    "must be finite and >= {} K, got {t}",
                    crate::volume::blackbody::T_MIN
                ),
            ));
        }
    }
    let (allowed, others): (&[&str], _) = match kind {
        K::Rect { w, h } => {
            positive("size", w.min(h))?;
            (&["size"][..], [a.radius.is_some(), a.length.is_some()])
        }
        K::Disk { r } | K::Sphere { r } => {
            positive("radius", r)?;
            (&["radius"][..], [a.size.is_some(), a.length.is_some()])
        }
        K::Cylinder { r, length } => {
            positive("radius", r)?;
            positive("length", length)?;
            (&["radius", "length"][..], [a.size.is_some(), false])
        }
    };
    if others.iter().any(|o| *o) {
        let k = match kind {
            K::Rect { .. } => "radius",
            _ => {
                if a.size.is_some() {
                    "size"
                } else {
                    "length"
                }
            }
        };
        return Err(Error::setting(
            f(k),
            format!(
                "is not a key of this light (it takes {})",
                allowed.join(", ")
            ),
        ));
    }
    if a.texture.is_some() {
        if !matches!(kind, K::Rect { .. }) {
            return Err(Error::setting(f("texture"), "applies to rect lights only"));
        }
        if a.texture_image.is_none() {
            return Err(Error::setting(f("texture"), "was not read"));
        }
    }
    if a.two_sided && matches!(kind, K::Sphere { .. } | K::Cylinder { .. }) {
        return Err(Error::setting(
            f("two_sided"),
            "applies to rect and disk only",
        ));
    }
    shaping::validate(a, &f)?;
    let m = a.transform.to_affine(&f("transform"))?;
    let shape = area::Shape::new(kind, &m).map_err(|why| Error::setting(f("transform"), why))?;
    let l = area_radiance(a, shape.area());
    if !l.is_finite() {
        return Err(Error::setting(
            f("intensity"),
            format!("gives a radiance that is not finite: {l}"),
        ));
    }
    Ok(())
}
