//! Phase functions (lecture, "Phase functions"; CONVENTIONS.md).
//! PLACEHOLDER: evaluation only; sampling and tests arrive with the helper.

use glam::Vec3A;

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PhaseFunction {
    Isotropic,
    Rayleigh,
    MieHazy,
    MieMurky,
    HenyeyGreenstein { g: f32 },
    Schlick { k: f32 },
}

/// A sampled propagation direction and its weight p/pdf.
#[derive(Clone, Copy, Debug)]
pub struct PhaseSample {
    pub wi: Vec3A,
    pub pdf: f32,
    pub weight: f32,
}

impl PhaseFunction {
    pub fn eval(&self, cos_theta: f32) -> f32 {
        let _ = cos_theta;
        1.0 / (4.0 * std::f32::consts::PI)
    }
}

impl PhaseFunction {
    pub fn schlick_from_g(g: f32) -> Self {
        PhaseFunction::Schlick {
            k: 1.55 * g - 0.55 * g * g * g,
        }
    }

    pub fn validate(&self) -> crate::error::Result<()> {
        Ok(())
    }
}
