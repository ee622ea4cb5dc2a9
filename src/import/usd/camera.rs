//! UsdGeomCamera → murk's camera (CONVENTIONS.md, "Camera").
//!
//! A USD camera looks down its local −Z with +Y up and +X to the image's
//! right: right = cross(forward, up), murk's right-handed case. Lens and
//! film back are in tenths of a scene unit, so only their ratios matter to
//! a perspective camera. Everything goes through `camera_settings`, the one
//! place that knows both conventions.

use glam::{DMat4, DVec3, Vec3};
use serde::Serialize;

use super::read::Reader;
use crate::error::Result;
use crate::scene::CameraSettings;

/// A UsdGeomCamera's attributes at the render time, schema fallbacks applied.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct UsdLens {
    pub focal_length: f32,
    pub horizontal_aperture: f32,
    pub vertical_aperture: f32,
    pub horizontal_aperture_offset: f32,
    pub vertical_aperture_offset: f32,
    /// "perspective" or "orthographic".
    pub projection: String,
    /// Near and far, in scene units (USD's fallback (1, 1000000)).
    pub clipping_range: [f32; 2],
    /// Whether `clippingRange` is authored.
    pub clipping_authored: bool,
    /// Stops, applied by the camera (UsdGeomCamera `exposure`).
    pub exposure: f32,
}

/// One Camera prim, as `murk info` reports it.
#[derive(Clone, Debug, Serialize)]
pub struct CameraPrim {
    pub path: String,
    /// Camera → world, 16 numbers row-major, translation in the last column.
    pub world: [f64; 16],
    pub lens: UsdLens,
    /// The exact LookAt `murk convert` wrote (`murk:camera:*`), if any.
    pub hint: Option<CameraHint>,
    #[serde(skip)]
    pub world_m: DMat4,
}

/// `murk:camera:from/to/up/fov`: a scene file's LookAt, kept exactly.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct CameraHint {
    pub from: [f32; 3],
    pub to: [f32; 3],
    pub up: [f32; 3],
    pub fov: f32,
}

pub fn read(r: &mut Reader, prim: &str) -> Result<CameraPrim> {
    let f =
        |name: &str, fallback: f32| -> Result<f32> { Ok(r.f32(prim, name)?.unwrap_or(fallback)) };
    // UsdGeomCamera's schema fallbacks (35mm film back, 50mm lens).
    let clipping = match r.value(prim, "clippingRange")? {
        Some(openusd::sdf::Value::Vec2f(v)) => Some([v.x, v.y]),
        Some(openusd::sdf::Value::Vec2d(v)) => Some([v.x as f32, v.y as f32]),
        None => None,
        Some(_) => return Err(r.err(&format!("{prim}.clippingRange"), "must be a float2")),
    };
    let lens = UsdLens {
        focal_length: f("focalLength", 50.0)?,
        horizontal_aperture: f("horizontalAperture", 20.955)?,
        vertical_aperture: f("verticalAperture", 15.2908)?,
        horizontal_aperture_offset: f("horizontalApertureOffset", 0.0)?,
        vertical_aperture_offset: f("verticalApertureOffset", 0.0)?,
        projection: r
            .token(prim, "projection")?
            .unwrap_or_else(|| "perspective".into()),
        clipping_range: clipping.unwrap_or([1.0, 1_000_000.0]),
        clipping_authored: clipping.is_some(),
        exposure: f("exposure", 0.0)?,
    };
    let hint = match (
        r.vec3(prim, "murk:camera:from")?,
        r.vec3(prim, "murk:camera:to")?,
        r.vec3(prim, "murk:camera:up")?,
        r.f32(prim, "murk:camera:fov")?,
    ) {
        (Some(from), Some(to), Some(up), Some(fov)) => Some(CameraHint { from, to, up, fov }),
        _ => None,
    };
    let world_m = r.world(prim)?;
    Ok(CameraPrim {
        path: prim.to_string(),
        world: row_major(&world_m),
        lens,
        hint,
        world_m,
    })
}

/// A column-vector matrix as murk's scene file writes one: row-major,
/// translation in the last column.
pub fn row_major(m: &DMat4) -> [f64; 16] {
    m.transpose().to_cols_array()
}

/// The film back conformed to the image's aspect by RenderSettings'
/// `aspectRatioConformPolicy` (UsdRenderSettingsBase): (width, height).
pub fn conform(h: f64, v: f64, aspect: f64, policy: &str) -> (f64, f64) {
    let wider = aspect > h / v;
    match policy {
        "adjustApertureWidth" => (v * aspect, v),
        "adjustApertureHeight" => (h, h / aspect),
        "cropAperture" if wider => (h, h / aspect),
        "cropAperture" => (v * aspect, v),
        // "expandAperture", the fallback (and murk's stand-in for
        // adjustPixelAspectRatio: pixels stay square).
        _ if wider => (v * aspect, v),
        _ => (h, h / aspect),
    }
}

/// THE mapping of a USD camera onto `CameraSettings` for a `width × height`
/// image: position and frame from `world` (camera → world), the field of
/// view across the shorter image axis (as `CameraSettings::fov` is defined)
/// from the focal length and the conformed film back. A mirroring transform
/// (det < 0) gives the left-handed camera.
///
/// Orthographic cameras wait for the conventions issue's projection key:
/// then xmag = conformed horizontal aperture / 20 and ymag = vertical / 20
/// (apertures are in tenths of a scene unit; xmag/ymag are half-extents).
pub fn camera_settings(
    world: &DMat4,
    lens: &UsdLens,
    width: u32,
    height: u32,
    policy: &str,
) -> std::result::Result<CameraSettings, String> {
    if lens.projection != "perspective" {
        return Err(format!(
            "projection {:?}: murk renders perspective cameras only",
            lens.projection
        ));
    }
    if !(lens.focal_length > 0.0 && lens.horizontal_aperture > 0.0 && lens.vertical_aperture > 0.0)
    {
        return Err(format!(
            "focalLength {}, horizontalAperture {} and verticalAperture {} must be > 0",
            lens.focal_length, lens.horizontal_aperture, lens.vertical_aperture
        ));
    }
    let aspect = width as f64 / height as f64;
    let (h, v) = conform(
        lens.horizontal_aperture as f64,
        lens.vertical_aperture as f64,
        aspect,
        policy,
    );
    let shorter = if width >= height { v } else { h };
    let fov = 2.0 * (shorter / (2.0 * lens.focal_length as f64)).atan();
    let origin = world.transform_point3(DVec3::ZERO);
    let forward = world.transform_vector3(DVec3::NEG_Z).normalize();
    let up = world.transform_vector3(DVec3::Y).normalize();
    if !forward.is_finite() || !up.is_finite() || forward.cross(up).length_squared() < 1e-12 {
        return Err("its transform is singular".into());
    }
    Ok(CameraSettings {
        from: origin.as_vec3().into(),
        to: (origin + forward).as_vec3().into(),
        up: up.as_vec3().into(),
        fov: fov.to_degrees() as f32,
        right_handed: world.determinant() > 0.0,
        // Only an authored range clips: USD's fallback (1, 10⁶) would cut
        // into stages modelled in metres or closer than one unit.
        clip: lens.clipping_authored.then_some(lens.clipping_range),
    })
}

/// The hint's exact LookAt when it describes the same camera as the
/// transform and lens (so a camera moved in another tool follows its
/// transform): positions within 1e-4 of the scene's size, directions within
/// ~0.1°, the field of view within 1e-3°.
pub fn with_hint(s: CameraSettings, hint: &CameraHint) -> CameraSettings {
    let v = |a: [f32; 3]| Vec3::from(a);
    let f0 = (v(s.to) - v(s.from)).normalize();
    let f1 = (v(hint.to) - v(hint.from)).normalize();
    let perp = |up: Vec3, f: Vec3| (up - f * up.dot(f)).normalize();
    let scale = 1.0 + v(s.from).length();
    let same = (v(s.from) - v(hint.from)).length() <= 1e-4 * scale
        && f0.dot(f1) > 1.0 - 2e-6
        && perp(v(s.up), f0).dot(perp(v(hint.up), f1)) > 1.0 - 2e-6
        && (s.fov - hint.fov).abs() <= 1e-3;
    if !same {
        return s;
    }
    CameraSettings {
        from: hint.from,
        to: hint.to,
        up: hint.up,
        fov: hint.fov,
        ..s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lens() -> UsdLens {
        UsdLens {
            focal_length: 50.0,
            horizontal_aperture: 36.0,
            vertical_aperture: 24.0,
            horizontal_aperture_offset: 0.0,
            vertical_aperture_offset: 0.0,
            projection: "perspective".into(),
            clipping_range: [1.0, 1e6],
            clipping_authored: false,
            exposure: 0.0,
        }
    }

    #[test]
    fn fov_spans_the_shorter_axis_of_the_conformed_film_back() {
        // 3:2 image on a 3:2 back: the vertical 24 units span the height.
        let s = camera_settings(&DMat4::IDENTITY, &lens(), 300, 200, "expandAperture").unwrap();
        let want = 2.0 * (24.0f64 / 100.0).atan().to_degrees();
        assert!((s.fov as f64 - want).abs() < 1e-4, "{}", s.fov);
        // A square image expands the back to 36 × 36: the fov is the horizontal one.
        let s = camera_settings(&DMat4::IDENTITY, &lens(), 200, 200, "expandAperture").unwrap();
        let want = 2.0 * (36.0f64 / 100.0).atan().to_degrees();
        assert!((s.fov as f64 - want).abs() < 1e-4, "{}", s.fov);
        // Portrait: the horizontal 36 spans the (shorter) width.
        let s = camera_settings(&DMat4::IDENTITY, &lens(), 100, 200, "cropAperture").unwrap();
        let want = 2.0 * (12.0f64 / 100.0).atan().to_degrees();
        assert!((s.fov as f64 - want).abs() < 1e-4, "{}", s.fov);
    }

    #[test]
    fn usd_cameras_look_down_minus_z_and_are_right_handed() {
        let s = camera_settings(&DMat4::IDENTITY, &lens(), 30, 20, "").unwrap();
        assert_eq!(
            (s.from, s.to, s.up),
            ([0.0; 3], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0])
        );
        assert!(s.right_handed);
        // The image's right is +X: cross(forward, up).
        let r = Vec3::from(s.to).cross(Vec3::from(s.up));
        assert_eq!(r, Vec3::X);
        let mirrored = DMat4::from_scale(DVec3::new(-1.0, 1.0, 1.0));
        assert!(
            !camera_settings(&mirrored, &lens(), 30, 20, "")
                .unwrap()
                .right_handed
        );
        let mut o = lens();
        o.projection = "orthographic".into();
        assert!(camera_settings(&DMat4::IDENTITY, &o, 30, 20, "").is_err());
    }

    #[test]
    fn hints_apply_only_to_the_same_camera() {
        let s = camera_settings(&DMat4::IDENTITY, &lens(), 30, 20, "").unwrap();
        let hint = CameraHint {
            from: [0.0; 3],
            to: [0.0, 0.0, -7.0],
            up: [0.0, 3.0, 0.1],
            fov: s.fov,
        };
        assert_eq!(with_hint(s.clone(), &hint).to, [0.0, 0.0, -7.0]);
        let moved = CameraHint {
            to: [0.0, 1.0, -7.0],
            ..hint
        };
        assert_eq!(with_hint(s.clone(), &moved), s);
    }
}
