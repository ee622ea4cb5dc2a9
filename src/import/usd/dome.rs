//! UsdLuxDomeLight (and DomeLight_1) → murk's environment light.
//!
//! - *Layout.* A latlong dome follows the OpenEXR latitude-longitude map
//!   (UsdLux DomeLight doc): +Y up, longitude 0 towards +Z, π/2 towards +X,
//!   pixel column 0 at longitude +π. That is murk's map layout
//!   (`light/environment.rs`), so only the prim's rotation applies.
//! - *Pole.* DomeLight_1's `poleAxis = "Z"` (or `"scene"` on a Z-up stage)
//!   turns the dome's +Y pole onto +Z: +90° about X, applied to the dome
//!   before its transform.
//! - *Radiance.* L = intensity · 2^exposure · color (· texel): the same
//!   normative UsdLux quantity as the other lights, no 683 lm/W. A colour
//!   tint of a textured dome multiplies its texels when the map is read.
//! - Scale and translation of the transform do not change a light at
//!   infinity; a mirroring transform is refused (it would flip the map).

use glam::{DMat3, DQuat, EulerRot};

use super::light::LightPrim;
use super::read::Reader;
use crate::error::Result;
use crate::scene::LightSettings;

/// True for the dome light types.
pub fn is_dome(type_name: &str) -> bool {
    matches!(type_name, "DomeLight" | "DomeLight_1")
}

pub fn read(r: &mut Reader, prim: &str, kind: &str, up_axis: &str) -> Result<LightPrim> {
    let world = r.world(prim)?;
    let intensity = r.f32(prim, "inputs:intensity")?.unwrap_or(1.0);
    let exposure = r.f32(prim, "inputs:exposure")?.unwrap_or(0.0);
    let color = r.rgb(prim, "inputs:color")?.unwrap_or([1.0; 3]);
    if intensity < 0.0 || color.iter().any(|c| *c < 0.0) {
        return Err(r.err(
            prim,
            format!("intensity {intensity} and color {color:?} must be >= 0"),
        ));
    }
    if r.bool(prim, "inputs:enableColorTemperature")? == Some(true) {
        r.warn(prim, "enableColorTemperature is ignored on a DomeLight");
    }
    let texture = r.asset(prim, "inputs:texture:file")?;
    if texture.is_some() {
        let format = r.token(prim, "inputs:texture:format")?;
        match format.as_deref() {
            None | Some("automatic") | Some("latlong") => {}
            Some(f) => {
                return Err(r.err(
                    &format!("{prim}.inputs:texture:format"),
                    format!("{f:?}: murk reads latlong maps only (\"latlong\" or \"automatic\")"),
                ))
            }
        }
    }
    let pole = if kind == "DomeLight_1" {
        r.token(prim, "poleAxis")?.unwrap_or_else(|| "scene".into())
    } else {
        "Y".into()
    };
    let z_up = match pole.as_str() {
        "Y" => false,
        "Z" => true,
        "scene" => up_axis == "Z",
        p => {
            return Err(r.err(
                &format!("{prim}.poleAxis"),
                format!("{p:?}: want \"scene\", \"Y\" or \"Z\""),
            ))
        }
    };
    let rotate = dome_rotation(DMat3::from_mat4(world), z_up).ok_or_else(|| {
        r.err(
            prim,
            "its transform mirrors or is singular (a dome takes a rotation)",
        )
    })?;
    let base = intensity * exposure.exp2();
    let light = match &texture {
        Some(t) => LightSettings::Environment {
            radiance: None,
            map: Some(t.resolved.clone().into()),
            rotate,
            scale: base,
            image: None,
        },
        None => LightSettings::Environment {
            radiance: Some(color.map(|c| c * base)),
            map: None,
            rotate,
            scale: 1.0,
            image: None,
        },
    };
    Ok(LightPrim {
        path: prim.to_string(),
        kind: kind.to_string(),
        world: super::camera::row_major(&world),
        intensity,
        exposure,
        color,
        normalize: false,
        radius: None,
        angle: None,
        cone_angle: None,
        cone_softness: None,
        light,
    })
}

/// murk's `rotate` (Euler degrees about X, then Y, then Z) of the dome's
/// frame: the transform's rotation, after +90° about X for a Z pole.
/// None for a mirroring or singular transform.
pub fn dome_rotation(m: DMat3, z_up: bool) -> Option<Option<[f32; 3]>> {
    let (sx, sy, sz) = (m.x_axis.length(), m.y_axis.length(), m.z_axis.length());
    if !(sx > 0.0 && sy > 0.0 && sz > 0.0) || m.determinant() <= 0.0 {
        return None;
    }
    let rot = DMat3::from_cols(m.x_axis / sx, m.y_axis / sy, m.z_axis / sz);
    let pole = if z_up {
        DMat3::from_rotation_x(std::f64::consts::FRAC_PI_2)
    } else {
        DMat3::IDENTITY
    };
    let q = DQuat::from_mat3(&(rot * pole));
    if q.angle_between(DQuat::IDENTITY) < 1e-9 {
        return Some(None);
    }
    // EulerRot::ZYX is Rz·Ry·Rx: X applied first, as `environment_rotation`.
    let (z, y, x) = q.to_euler(EulerRot::ZYX);
    Some(Some([x, y, z].map(|a| a.to_degrees() as f32)))
}

/// Reads a textured dome's map and tints it by the prim's colour.
pub fn load_map(l: &mut LightPrim, hash: &mut u64) -> Result<()> {
    let color = l.color;
    let field = format!("{}.inputs:texture:file", l.path);
    if let LightSettings::Environment {
        map: Some(m),
        image,
        ..
    } = &mut l.light
    {
        let mut img = crate::import::envmap::load_envmap(m, &field, hash)?;
        if color != [1.0; 3] {
            for t in &mut img.texels {
                for c in 0..3 {
                    t[c] *= color[c];
                }
            }
        }
        *image = Some(std::sync::Arc::new(img));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::light::environment_rotation;
    use glam::{Mat3A, Vec3A};

    fn close(a: Mat3A, b: Mat3A) -> bool {
        (0..3).all(|i| (a.col(i) - b.col(i)).length() < 1e-5)
    }

    #[test]
    fn dome_rotations_read_back_through_murks_euler_convention() {
        let m = DMat3::from_euler(EulerRot::YXZ, 0.7, -0.3, 1.2) * 2.5;
        let r = dome_rotation(m, false).unwrap();
        let want = Mat3A::from(m.as_mat3() * 0.4);
        assert!(close(environment_rotation(r), want));
        assert_eq!(dome_rotation(DMat3::IDENTITY * 3.0, false), Some(None));
        assert_eq!(
            dome_rotation(DMat3::from_diagonal((-1.0, 1.0, 1.0).into()), false),
            None
        );
    }

    #[test]
    fn a_z_pole_turns_the_domes_top_onto_z() {
        let r = environment_rotation(dome_rotation(DMat3::IDENTITY, true).unwrap());
        assert!((r * Vec3A::Y - Vec3A::Z).length() < 1e-6);
    }
}
