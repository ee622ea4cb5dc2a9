//! UsdLux ShapingAPI on area lights: a cone that cuts emission off beyond
//! a half-angle, softened by a smoothstep in the angle, and a focus lobe
//! cos^focus tinted off-axis — as OpenUSD's reference renderer (hdEmbree
//! `EvalAreaLight`) evaluates them (docs/references.md, OpenUSD ShapingAPI;
//! docs/dev/conventions.md#light-shaping).

use glam::Vec3A;

use crate::error::{Error, Result};
use crate::scene::AreaSettings;
use crate::Rgb;

/// A light's shaping in world space; `NONE` leaves emission as it is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shaping {
    /// Unit emission axis: the light's local −Z in world space.
    pub axis: Vec3A,
    /// Cone half-angle θc in radians (π: no cone).
    pub cone: f32,
    /// Where the softness ramp starts, θs = θc·(1 − softness).
    pub soft_start: f32,
    /// Focus exponent (0: no focus lobe).
    pub focus: f32,
    pub focus_tint: Rgb,
}

impl Shaping {
    pub const NONE: Shaping = Shaping {
        axis: Vec3A::NEG_Z,
        cone: std::f32::consts::PI,
        soft_start: std::f32::consts::PI,
        focus: 0.0,
        focus_tint: Rgb::ZERO,
    };

    /// The shaping of validated settings, `axis` the light's world −Z.
    pub fn new(a: &AreaSettings, axis: Vec3A) -> Shaping {
        let axis = axis.normalize_or_zero();
        if !is_shaped(a) || axis == Vec3A::ZERO {
            return Shaping::NONE;
        }
        let cone = a.cone_angle.unwrap_or(180.0).to_radians();
        Shaping {
            axis,
            cone,
            soft_start: cone * (1.0 - a.cone_softness),
            focus: a.focus,
            focus_tint: Vec3A::from(a.focus_tint),
        }
    }

    pub fn is_none(&self) -> bool {
        self.focus == 0.0 && self.cone >= std::f32::consts::PI
    }

    /// The factor on radiance leaving the light in unit direction `w`
    /// (from the light towards the lit point). hdEmbree: tint
    /// lerp(focusTint, 1, cos^focus), then 1 − smoothstep(θs, θc, θ).
    #[inline]
    pub fn factor(&self, w: Vec3A) -> Rgb {
        if self.is_none() {
            return Rgb::ONE;
        }
        let c = w.dot(self.axis).clamp(-1.0, 1.0);
        let cone = cone_factor(c.acos(), self.soft_start, self.cone);
        if cone == 0.0 {
            return Rgb::ZERO;
        }
        let mut f = Rgb::splat(cone);
        if self.focus > 0.0 {
            let ff = c.max(0.0).powf(self.focus);
            f *= self.focus_tint + (Rgb::ONE - self.focus_tint) * ff;
        }
        f
    }
}

/// 1 − smoothstep(θs, θc, θ): 1 up to θs, 0 past θc (and at θ > θc when
/// θs = θc, the hard cone).
#[inline]
pub fn cone_factor(theta: f32, soft_start: f32, cone: f32) -> f32 {
    if theta <= soft_start {
        return 1.0;
    }
    if theta >= cone {
        return 0.0;
    }
    let t = (theta - soft_start) / (cone - soft_start);
    1.0 - t * t * (3.0 - 2.0 * t)
}

/// Whether the settings shape emission at all.
pub fn is_shaped(a: &AreaSettings) -> bool {
    a.cone_angle.is_some_and(|c| c < 180.0) || a.focus > 0.0
}

/// Check the shaping keys; `f` makes a field name like `light[0].cone_angle`.
pub fn validate(a: &AreaSettings, f: &dyn Fn(&str) -> String) -> Result<()> {
    if let Some(c) = a.cone_angle {
        if !(0.0..=180.0).contains(&c) {
            return Err(Error::setting(
                f("cone_angle"),
                format!("must be in [0, 180] degrees, got {c}"),
            ));
        }
    }
    if !(0.0..=1.0).contains(&a.cone_softness) {
        return Err(Error::setting(
            f("cone_softness"),
            format!("must be in [0, 1], got {}", a.cone_softness),
        ));
    }
    if !(a.focus.is_finite() && a.focus >= 0.0) {
        return Err(Error::setting(
            f("focus"),
            format!("must be finite and >= 0, got {}", a.focus),
        ));
    }
    crate::scene::settings::non_negative3(&f("focus_tint"), a.focus_tint)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shaped(cone: Option<f32>, soft: f32, focus: f32) -> Shaping {
        let mut a = AreaSettings::with_radiance(1.0);
        a.cone_angle = cone;
        a.cone_softness = soft;
        a.focus = focus;
        Shaping::new(&a, Vec3A::NEG_Z)
    }

    fn at(deg: f32) -> Vec3A {
        let t = deg.to_radians();
        Vec3A::new(t.sin(), 0.0, -t.cos())
    }

    #[test]
    fn hard_cone_cuts_at_its_angle() {
        let s = shaped(Some(30.0), 0.0, 0.0);
        assert_eq!(s.factor(at(0.0)), Rgb::ONE);
        assert_eq!(s.factor(at(29.9)), Rgb::ONE);
        assert_eq!(s.factor(at(30.1)), Rgb::ZERO);
        assert_eq!(s.factor(at(150.0)), Rgb::ZERO);
    }

    #[test]
    fn softness_ramps_by_smoothstep_in_the_angle() {
        // θs = 30·(1 − 0.5) = 15°; at 22.5° t = ½ → 1 − ½ = ½.
        let s = shaped(Some(30.0), 0.5, 0.0);
        assert_eq!(s.factor(at(14.0)).x, 1.0);
        assert!((s.factor(at(22.5)).x - 0.5).abs() < 1e-5);
        let t: f32 = (27.0 - 15.0) / 15.0;
        let want = 1.0 - t * t * (3.0 - 2.0 * t);
        assert!((s.factor(at(27.0)).x - want).abs() < 1e-5);
        assert_eq!(s.factor(at(31.0)).x, 0.0);
    }

    #[test]
    fn focus_is_a_tinted_cosine_power() {
        let mut a = AreaSettings::with_radiance(1.0);
        a.focus = 4.0;
        a.focus_tint = [1.0, 0.5, 0.0];
        let s = Shaping::new(&a, Vec3A::NEG_Z);
        let c = 60f32.to_radians().cos();
        let ff = c.powf(4.0);
        let f = s.factor(at(60.0));
        assert!(
            (f - Vec3A::new(1.0, 0.5 + 0.5 * ff, ff))
                .abs()
                .max_element()
                < 1e-6
        );
        assert_eq!(s.factor(at(0.0)), Rgb::ONE);
        assert!(shaped(None, 0.0, 0.0).is_none());
        assert!(shaped(Some(180.0), 0.0, 0.0).is_none());
    }
}
