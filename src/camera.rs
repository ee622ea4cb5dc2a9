//! Perspective camera placed with pbrt's LookAt (CONVENTIONS.md, "Camera").

use glam::{Mat4, Vec3, Vec3A, Vec4};

use crate::math::Ray;
use crate::scene::CameraSettings;

/// Camera rays for a `width × height` image.
#[derive(Clone, Debug)]
pub struct Camera {
    pub origin: Vec3A,
    right: Vec3A,
    up: Vec3A,
    forward: Vec3A,
    /// Screen window half-extents times tan(fov/2): the camera-space x and y
    /// of the image's right and top edges at z = 1.
    half_x: f32,
    half_y: f32,
    width: f32,
    height: f32,
}

impl Camera {
    pub fn new(s: &CameraSettings, width: u32, height: u32) -> Self {
        let from = Vec3A::from(s.from);
        let forward = (Vec3A::from(s.to) - from).normalize();
        // pbrt's LookAt: camera x = normalize(cross(up, dir)) is the image's
        // right; glTF cameras (+X right, looking down −Z) use the mirror.
        let up0 = Vec3A::from(s.up).normalize();
        let (right, up) = if s.right_handed {
            let r = forward.cross(up0).normalize();
            (r, r.cross(forward))
        } else {
            let r = up0.cross(forward).normalize();
            (r, forward.cross(r))
        };
        let tan_half = (s.fov.to_radians() * 0.5).tan();
        // pbrt-v2 screen window: [-1, 1] across the shorter axis.
        let aspect = width as f32 / height as f32;
        let (sx, sy) = if aspect > 1.0 {
            (aspect, 1.0)
        } else {
            (1.0, 1.0 / aspect)
        };
        Camera {
            origin: from,
            right,
            up,
            forward,
            half_x: sx * tan_half,
            half_y: sy * tan_half,
            width: width as f32,
            height: height as f32,
        }
    }

    /// The unit-direction ray through raster position (`rx`, `ry`), pixels
    /// from the top-left corner of the full frame.
    #[inline]
    pub fn ray(&self, rx: f32, ry: f32) -> Ray {
        let cx = (2.0 * rx / self.width - 1.0) * self.half_x;
        let cy = (1.0 - 2.0 * ry / self.height) * self.half_y;
        let d = (self.right * cx + self.up * cy + self.forward).normalize();
        Ray::new(self.origin, d)
    }

    /// World → camera (pbrt's left-handed camera space: +x right, +y up, +z forward).
    pub fn world_to_camera(&self) -> Mat4 {
        let cam_to_world = Mat4::from_cols(
            Vec4::from((Vec3::from(self.right), 0.0)),
            Vec4::from((Vec3::from(self.up), 0.0)),
            Vec4::from((Vec3::from(self.forward), 0.0)),
            Vec4::from((Vec3::from(self.origin), 1.0)),
        );
        cam_to_world.inverse()
    }

    /// World → NDC as pbrt-v4 writes it into EXR headers: screen space
    /// (perspective divide, screen window of the frame) remapped to [0, 1]²,
    /// with (0, 0) at the top-left of the image.
    pub fn world_to_ndc(&self) -> Mat4 {
        let (near, far) = (1e-2f32, 1000.0f32);
        // Perspective projection to screen space x/z, y/z in units of the window.
        let persp = Mat4::from_cols(
            Vec4::new(1.0 / self.half_x, 0.0, 0.0, 0.0),
            Vec4::new(0.0, 1.0 / self.half_y, 0.0, 0.0),
            Vec4::new(0.0, 0.0, far / (far - near), 1.0),
            Vec4::new(0.0, 0.0, -far * near / (far - near), 0.0),
        );
        // x: [-1, 1] → [0, 1]; y: [1, -1] → [0, 1] (row 0 is the top).
        let to_ndc = Mat4::from_cols(
            Vec4::new(0.5, 0.0, 0.0, 0.0),
            Vec4::new(0.0, -0.5, 0.0, 0.0),
            Vec4::new(0.0, 0.0, 1.0, 0.0),
            Vec4::new(0.5, 0.5, 0.0, 1.0),
        );
        to_ndc * persp * self.world_to_camera()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings() -> CameraSettings {
        CameraSettings {
            from: [0.0, 0.0, -5.0],
            to: [0.0, 0.0, 0.0],
            up: [0.0, 1.0, 0.0],
            fov: 40.0,
            right_handed: false,
            clip: None,
        }
    }

    #[test]
    fn right_is_cross_up_dir_and_row_zero_is_top() {
        let c = Camera::new(&settings(), 200, 100);
        let centre = c.ray(100.0, 50.0);
        assert!((centre.d - Vec3A::Z).length() < 1e-6);
        // cross(up, +z) = +x: the right edge looks towards +x.
        assert!(c.ray(200.0, 50.0).d.x > 0.0);
        assert!(c.ray(100.0, 0.0).d.y > 0.0);
        // fov spans the shorter (vertical) axis.
        let top = c.ray(100.0, 0.0).d;
        let half = top.y.atan2(top.z).to_degrees();
        assert!((half - 20.0).abs() < 1e-3, "{half}");
    }

    #[test]
    fn right_handed_cameras_mirror_pbrt() {
        let mut s = settings();
        s.right_handed = true;
        let c = Camera::new(&s, 200, 100);
        assert!(c.ray(200.0, 50.0).d.x < 0.0);
        assert!(c.ray(100.0, 0.0).d.y > 0.0);
    }

    #[test]
    fn ndc_maps_pixels_back() {
        let c = Camera::new(&settings(), 64, 48);
        let m = c.world_to_ndc();
        let r = c.ray(16.0, 12.0);
        let p = m.project_point3(Vec3::from(r.at(3.0)));
        assert!(
            (p.x - 0.25).abs() < 1e-4 && (p.y - 0.25).abs() < 1e-4,
            "{p}"
        );
    }
}
