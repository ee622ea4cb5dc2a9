//! Cameras and a key light placed around a bounding box, for the direct
//! renders (a grid or a glTF without a camera) and a USD stage without a
//! camera. The world is right-handed
//! with +Y up (glTF, Houdini, Maya) or +Z up (Blender, OpenUSD's smoke
//! frames); the views are those DCCs' front, side, top and perspective.

use clap::ValueEnum;
use glam::Vec3A;

use crate::math::Bounds3;
use crate::scene::{CameraSettings, LightSettings};

/// Where the framing camera looks from (named for a +Y-up world; `--up z`
/// turns the same views about X, as Blender's front, right and top).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ValueEnum)]
pub enum View {
    /// From +Z towards −Z, +Y up: +X is the image's right.
    #[default]
    Front,
    /// From +X towards −X, +Y up: −Z is the image's right.
    Side,
    /// From +Y looking down, +X right and −Z at the image's top.
    Top,
    /// Three-quarter view from front-right-above.
    Persp,
}

/// The data's up axis.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ValueEnum)]
pub enum Up {
    /// +Y up (glTF, Houdini, Maya, OpenVDB's default).
    #[default]
    Y,
    /// +Z up (Blender, many USD stages).
    Z,
}

/// Unit viewing direction and up of a view.
fn view_axes(view: View, up: Up) -> (Vec3A, Vec3A) {
    let (dir, top) = match view {
        View::Front => (Vec3A::NEG_Z, Vec3A::Y),
        View::Side => (Vec3A::NEG_X, Vec3A::Y),
        View::Top => (Vec3A::NEG_Y, Vec3A::NEG_Z),
        View::Persp => (Vec3A::new(-0.8, -0.6, -1.5).normalize(), Vec3A::Y),
    };
    match up {
        Up::Y => (dir, top),
        // +90° about X takes +Y to +Z (and +Z to −Y): a proper rotation, so
        // right-handed views stay right-handed.
        Up::Z => {
            let r = |v: Vec3A| Vec3A::new(v.x, -v.z, v.y);
            (r(dir), r(top))
        }
    }
}

/// Full field of view of the framing camera, degrees.
pub const FRAMING_FOV: f32 = 40.0;

/// A right-handed camera whose view holds the bounding sphere of `b`:
/// distance r / sin(fov/2) puts the sphere tangent to the frustum across the
/// shorter image axis (`fov` spans it, docs/dev/conventions.md#handedness-and-camera).
pub fn frame_camera(b: &Bounds3, view: View, up: Up, fov: f32) -> CameraSettings {
    let (dir, top) = view_axes(view, up);
    frame_sphere(b, dir, top, fov)
}

/// `frame_camera` looking along `dir` with `top` up (unit vectors).
pub fn frame_sphere(b: &Bounds3, dir: Vec3A, top: Vec3A, fov: f32) -> CameraSettings {
    let c = b.center();
    let r = (0.5 * b.diagonal().length()).max(1e-6);
    let dist = r / (0.5 * fov.to_radians()).sin();
    CameraSettings::look_at((c - dir * dist).into(), c.into(), top.into(), fov)
}

/// Key light: a point light above, left of and in front of the box's
/// centre as `cam` sees it, 4 radii away, with intensity E·d² so the
/// irradiance at the centre is `irradiance`.
pub fn key_light(b: &Bounds3, cam: &CameraSettings, irradiance: f32) -> LightSettings {
    let c = b.center();
    let r = (0.5 * b.diagonal().length()).max(1e-6);
    let (right, up, dir) = cam.basis();
    let offset = (-0.6 * right + 0.8 * up - 0.5 * dir).normalize() * (4.0 * r);
    let d2 = offset.length_squared();
    LightSettings::Point {
        position: (c + offset).into(),
        intensity: [irradiance * d2; 3],
        scale: 1.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::Camera;

    /// Every corner of the box projects inside the image for every view.
    #[test]
    fn framing_holds_the_whole_box() {
        let b = Bounds3::new(Vec3A::new(-3.0, 1.0, 10.0), Vec3A::new(5.0, 2.0, 14.0));
        for up in [Up::Y, Up::Z] {
            for view in [View::Front, View::Side, View::Top, View::Persp] {
                let s = frame_camera(&b, view, up, 40.0);
                s.validate().unwrap();
                let cam = Camera::new(&s, 64, 48);
                let ndc = cam.world_to_ndc();
                for p in b.corners().map(glam::Vec3::from) {
                    let q = ndc.project_point3(p);
                    assert!(
                        (0.0..=1.0).contains(&q.x) && (0.0..=1.0).contains(&q.y),
                        "{view:?}: corner {p} at ndc {q}"
                    );
                }
                // The centre projects to the image centre.
                let q = ndc.project_point3(b.center().into());
                assert!((q.x - 0.5).abs() < 1e-4 && (q.y - 0.5).abs() < 1e-4, "{q}");
            }
        }
    }

    /// The DCCs' views: which world axis is the image's right and which its top.
    #[test]
    fn views_match_the_dccs() {
        let b = Bounds3::new(Vec3A::splat(-1.0), Vec3A::splat(1.0));
        let cases = [
            (View::Front, Up::Y, Vec3A::X, Vec3A::Y),
            (View::Side, Up::Y, Vec3A::NEG_Z, Vec3A::Y),
            (View::Top, Up::Y, Vec3A::X, Vec3A::NEG_Z),
            // Blender: front from −Y, right view from +X, top from +Z.
            (View::Front, Up::Z, Vec3A::X, Vec3A::Z),
            (View::Side, Up::Z, Vec3A::Y, Vec3A::Z),
            (View::Top, Up::Z, Vec3A::X, Vec3A::Y),
        ];
        for (view, up, right, top) in cases {
            let (r, u, _) = frame_camera(&b, view, up, 40.0).basis();
            assert!((r - right).length() < 1e-6, "{view:?} {up:?}: right {r}");
            assert!((u - top).length() < 1e-6, "{view:?} {up:?}: up {u}");
        }
    }

    /// Irradiance at the centre is the one asked for, whatever the box size;
    /// the light is up, left (image side) and in front.
    #[test]
    fn key_light_irradiance_and_side() {
        let b = Bounds3::new(Vec3A::splat(-0.01), Vec3A::splat(0.03));
        let cam = frame_camera(&b, View::Front, Up::Y, 40.0);
        let LightSettings::Point {
            position,
            intensity,
            ..
        } = key_light(&b, &cam, 4.0 * std::f32::consts::PI)
        else {
            panic!("point light")
        };
        let d2 = (Vec3A::from(position) - b.center()).length_squared();
        let e = intensity[0] / d2;
        assert!((e - 4.0 * std::f32::consts::PI).abs() < 1e-3, "{e}");
        let p = Vec3A::from(position) - b.center();
        // Front view: image right is +X, the camera is on +Z.
        assert!(p.y > 0.0 && p.x < 0.0 && p.z > 0.0, "{p}");
        let ndc = Camera::new(&cam, 64, 64).world_to_ndc();
        assert!(ndc.project_point3(position.into()).x < 0.5);
    }
}
