//! A distant light with an angular size (a soft sun, UsdLux DistantLight
//! `inputs:angle`): a cone of constant radiance about the direction towards
//! the light, sampled uniformly in solid angle (pbrt-v4 `SampleUniformCone`)
//! and normalised so that a surface facing it receives the irradiance the
//! light is given (docs/dev/conventions.md#distant-lights). Angle 0 stays
//! the delta `Light::Distant`.

use std::f32::consts::PI;

use glam::Vec3A;

use super::LiSample;
use crate::phase::orthonormal_basis;
use crate::Rgb;

/// The cosine-weighted solid angle ∫|cos θ| dω of a cap of angular
/// diameter `angle` degrees (UsdLux's size factor of a DistantLight):
/// π sin²θmax up to a hemisphere, π(2 − sin²θmax) beyond; 1 for angle 0
/// (a delta light's irradiance is its value).
pub fn size_factor(angle: f32) -> f32 {
    let t = (angle.to_radians() * 0.5).clamp(0.0, PI);
    if t == 0.0 {
        return 1.0;
    }
    let s2 = t.sin().powi(2);
    if t <= std::f32::consts::FRAC_PI_2 {
        PI * s2
    } else {
        PI * (2.0 - s2)
    }
}

/// A soft sun: radiance `l` from every direction within `θmax` of `to_sun`.
#[derive(Clone, Copy, Debug)]
pub struct Sun {
    /// Unit direction towards the light's centre (against its travel).
    pub to_sun: Vec3A,
    a: Vec3A,
    b: Vec3A,
    /// 1 − cos θmax, from the half-angle without cancellation.
    one_minus_cos: f32,
    /// sin²θmax (θmax ≤ 90°) for the rim test; cos θmax beyond.
    sin2_max: f32,
    cos_max: f32,
    /// Radiance inside the cone.
    pub l: Rgb,
}

impl Sun {
    /// The sun travelling along unit `direction` that gives irradiance `e`
    /// to a surface facing it, of angular diameter `angle` degrees (> 0).
    pub fn new(direction: Vec3A, e: Rgb, angle: f32) -> Sun {
        let to_sun = -direction;
        let (a, b) = orthonormal_basis(to_sun);
        let t = (angle as f64).to_radians() * 0.5;
        let t = t.clamp(0.0, std::f64::consts::PI);
        Sun {
            to_sun,
            a,
            b,
            one_minus_cos: (2.0 * (t * 0.5).sin().powi(2)) as f32,
            sin2_max: t.sin().powi(2) as f32,
            cos_max: t.cos() as f32,
            l: e / size_factor(angle),
        }
    }

    /// The same sun travelling along unit `direction` instead (a turning
    /// light's pose at a time).
    pub fn turned(&self, direction: Vec3A) -> Sun {
        let to_sun = -direction;
        let (a, b) = orthonormal_basis(to_sun);
        Sun {
            to_sun,
            a,
            b,
            ..*self
        }
    }

    /// The solid angle of the cone, 2π(1 − cos θmax).
    #[inline]
    pub fn solid_angle(&self) -> f32 {
        2.0 * PI * self.one_minus_cos
    }

    /// Whether unit `w` points into the cone (the rim by sin² while the
    /// cone is narrower than a hemisphere: accurate for small suns).
    #[inline]
    pub fn contains(&self, w: Vec3A) -> bool {
        let c = w.dot(self.to_sun);
        if self.cos_max >= 0.0 {
            c > 0.0 && w.cross(self.to_sun).length_squared() <= self.sin2_max
        } else {
            c >= self.cos_max
        }
    }

    /// A direction uniform in the cone (pbrt-v4 `SampleUniformCone`, in
    /// 1 − cos θ so that a 0.5° sun keeps its digits).
    #[inline]
    pub fn sample(&self, u: (f32, f32)) -> LiSample {
        let x = u.0 * self.one_minus_cos;
        let cos_t = 1.0 - x;
        let sin_t = (x * (2.0 - x)).max(0.0).sqrt();
        let (s, c) = (2.0 * PI * u.1).sin_cos();
        let wi = (self.a * (sin_t * c) + self.b * (sin_t * s) + self.to_sun * cos_t).normalize();
        LiSample {
            wi,
            li: self.l,
            dist: f32::INFINITY,
            pdf: 1.0 / self.solid_angle(),
            delta: false,
        }
    }

    /// Solid-angle density of `sample` choosing unit `wi`.
    #[inline]
    pub fn pdf(&self, wi: Vec3A) -> f32 {
        if self.contains(wi) {
            1.0 / self.solid_angle()
        } else {
            0.0
        }
    }

    /// Radiance reaching a ray that travels in direction `d` to infinity.
    #[inline]
    pub fn le(&self, d: Vec3A) -> Rgb {
        if self.contains(d) {
            self.l
        } else {
            Rgb::ZERO
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn size_factor_is_the_caps_cosine_weighted_solid_angle() {
        // Numerically: ∫ |cosθ| dω over the cap θ < θmax.
        for angle in [20.0f32, 250.0] {
            let tmax = (angle as f64 / 2.0).to_radians();
            let n = 20000;
            let mut sum = 0.0f64;
            for i in 0..n {
                let t = (i as f64 + 0.5) / n as f64 * tmax;
                sum += t.cos().abs() * t.sin() * 2.0 * std::f64::consts::PI * tmax / n as f64;
            }
            assert!((size_factor(angle) as f64 - sum).abs() < 1e-5, "{angle}");
        }
        assert_eq!(size_factor(0.0), 1.0);
    }

    #[test]
    fn samples_stay_in_the_cone_and_give_the_irradiance() {
        // A surface facing the sun: Σ L·cosθ/pdf / n → E.
        for angle in [0.53f32, 10.0, 120.0] {
            let dir = Vec3A::new(0.3, -1.0, 0.2).normalize();
            let sun = Sun::new(dir, Rgb::splat(2.0), angle);
            let n = 4096;
            let mut e = 0.0f64;
            for i in 0..n {
                let u = (
                    (i as f32 + 0.5) / n as f32,
                    ((i * 37 % n) as f32 + 0.5) / n as f32,
                );
                let s = sun.sample(u);
                assert!(sun.contains(s.wi) || u.0 > 0.999, "{angle} {u:?}");
                assert_eq!(sun.pdf(s.wi) > 0.0, sun.contains(s.wi));
                let c = s.wi.dot(-dir).max(0.0);
                e += (s.li.x * c / s.pdf) as f64 / n as f64;
            }
            assert!((e - 2.0).abs() < 2e-3 * 2.0, "{angle}: {e}");
            assert_eq!(sun.le(-dir), sun.l);
            assert_eq!(sun.le(dir), Rgb::ZERO);
        }
    }
}
