//! ExponentialDensity: d(h) = a·e^(−b·h), h the height along `up` above the
//! extent's minimum corner (lecture, "Exponential density"; pbrt-v2
//! volumes/exponential.h).

use glam::Vec3A;

use crate::math::{Bounds3, Ray};

#[derive(Clone, Copy, Debug)]
pub struct ExponentialDensity {
    pub a: f32,
    pub b: f32,
    /// Unit up vector in volume space.
    pub up: Vec3A,
}

impl ExponentialDensity {
    #[inline]
    pub fn density(&self, extent: &Bounds3, p: Vec3A) -> f32 {
        if !extent.inside(p) {
            return 0.0;
        }
        let h = (p - extent.min).dot(self.up);
        self.a * (-self.b * h).exp()
    }

    /// ∫ d(x0 + tω) dt over `t ∈ [t0, t1]`, a segment already clipped to the
    /// extent, in closed form (CONVENTIONS.md, "Transmittance"). `ray.d` may
    /// be unnormalised: lengths are measured in its parametrisation's units
    /// times |d|.
    #[inline]
    pub fn integral(&self, extent: &Bounds3, ray: &Ray, t0: f32, t1: f32) -> f32 {
        let len = ray.d.length();
        if len == 0.0 || t1 <= t0 {
            return 0.0;
        }
        let l = (t1 - t0) * len;
        let h0 = (ray.at(t0) - extent.min).dot(self.up);
        let c = ray.d.dot(self.up) / len;
        let d0 = self.a * (-self.b * h0).exp();
        let bc = self.b * c;
        // The series of (1 − e^(−x))/x keeps small b·c·L accurate.
        let x = bc * l;
        if x.abs() < 1e-4 {
            d0 * l * (1.0 - 0.5 * x + x * x / 6.0)
        } else {
            d0 * (-(-x).exp_m1()) / bc
        }
    }
}
