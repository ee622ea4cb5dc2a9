//! Phase functions (docs/references.md#the-lecture, "Phase functions"; docs/dev/conventions.md#phase-functions; pbrt-v2 core/volume.cpp).
//!
//! `cos_theta` is always the cosine between the incoming and the outgoing
//! propagation directions, so forward scattering (g > 0) peaks at cosθ = +1.
//! Every function is sampled exactly (pdf = p), so every weight is 1.

use std::f32::consts::PI;

use glam::Vec3A;

use crate::error::{Error, Result};

pub const INV_4PI: f32 = 1.0 / (4.0 * PI);

/// |k| from `schlick_from_g` is kept below this: 1.55g − 0.55g³ reaches
/// 1.0016 at g ≈ 0.969, where Schlick's normalisation 1 − k² turns negative.
const SCHLICK_K_MAX: f32 = 0.9999;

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
    /// Schlick's approximation of HG (docs/references.md#the-lecture, "Schlick approximation"):
    /// k = 1.55g − 0.55g³, clamped inside (−1, 1) for valid g. An invalid g
    /// becomes k = g so that `validate` reports it (the cubic would map
    /// g = 1.5 to a plausible k = 0.47).
    pub fn schlick_from_g(g: f32) -> Self {
        let k = if g.is_finite() && g.abs() < 1.0 {
            (1.55 * g - 0.55 * g * g * g).clamp(-SCHLICK_K_MAX, SCHLICK_K_MAX)
        } else {
            g
        };
        PhaseFunction::Schlick { k }
    }

    /// Asymmetry parameters must be finite and strictly inside (−1, 1):
    /// at ±1 HG and Schlick degenerate into a delta and do not normalise.
    pub fn validate(&self) -> Result<()> {
        let (field, v) = match *self {
            PhaseFunction::HenyeyGreenstein { g } => ("phase.g", g),
            PhaseFunction::Schlick { k } => ("phase.k", k),
            _ => return Ok(()),
        };
        if !v.is_finite() || v <= -1.0 || v >= 1.0 {
            return Err(Error::setting(
                field,
                format!("must be finite and strictly between -1 and 1, got {v}"),
            ));
        }
        Ok(())
    }

    /// p(cosθ) per steradian (docs/dev/conventions.md#phase-functions).
    #[inline]
    pub fn eval(&self, cos_theta: f32) -> f32 {
        let c = cos_theta;
        match *self {
            PhaseFunction::Isotropic => INV_4PI,
            PhaseFunction::Rayleigh => 3.0 / (16.0 * PI) * (1.0 + c * c),
            PhaseFunction::MieHazy => (0.5 + 4.5 * (0.5 * (1.0 + c)).powi(8)) * INV_4PI,
            PhaseFunction::MieMurky => (0.5 + 16.5 * (0.5 * (1.0 + c)).powi(32)) * INV_4PI,
            PhaseFunction::HenyeyGreenstein { g } => {
                let denom = 1.0 + g * g - 2.0 * g * c;
                (1.0 - g * g) * INV_4PI / (denom * denom.sqrt())
            }
            PhaseFunction::Schlick { k } => {
                let d = 1.0 - k * c;
                (1.0 - k * k) * INV_4PI / (d * d)
            }
        }
    }

    /// Solid-angle density of `sample`: every sampler below inverts the
    /// exact distribution, so the pdf is the phase function itself.
    #[inline]
    pub fn pdf(&self, cos_theta: f32) -> f32 {
        self.eval(cos_theta)
    }

    /// Samples an outgoing propagation direction around `w` (the incoming
    /// propagation direction, unit length) from two uniform numbers.
    #[inline]
    pub fn sample(&self, w: Vec3A, u: (f32, f32)) -> PhaseSample {
        let cos_theta = self.sample_cos(u.0).clamp(-1.0, 1.0);
        let sin_theta = (1.0 - cos_theta * cos_theta).max(0.0).sqrt();
        let phi = 2.0 * PI * u.1;
        let (s, t) = orthonormal_basis(w);
        let wi = (w * cos_theta + (s * phi.cos() + t * phi.sin()) * sin_theta).normalize();
        PhaseSample {
            wi,
            pdf: self.pdf(cos_theta),
            // Exact inversion: p/pdf = 1 by construction.
            weight: 1.0,
        }
    }

    /// Inverts the CDF of cosθ (density 2π·p(cosθ) on [−1, 1]).
    #[inline]
    fn sample_cos(&self, u: f32) -> f32 {
        match *self {
            PhaseFunction::Isotropic => 1.0 - 2.0 * u,
            PhaseFunction::Rayleigh => {
                // CDF (3/8)(μ + μ³/3 + 4/3) = u gives μ³ + 3μ = 2q, q = 4u − 2;
                // Cardano's root of this depressed cubic is a − 1/a.
                let q = 4.0 * u - 2.0;
                let a = (q + (q * q + 1.0).sqrt()).cbrt();
                a - 1.0 / a
            }
            // Mie: each is ½ isotropic + ½ lobe ((1+μ)/2)^n normalised
            // (4.5·2/9 = 16.5·2/33 = ½), whose CDF ((1+μ)/2)^(n+1) inverts.
            PhaseFunction::MieHazy => mie_mixture(u, 9.0),
            PhaseFunction::MieMurky => mie_mixture(u, 33.0),
            PhaseFunction::HenyeyGreenstein { g } => {
                if g.abs() < 1e-3 {
                    1.0 - 2.0 * u
                } else {
                    // docs/dev/conventions.md#phase-functions, HG sampling.
                    let sq = (1.0 - g * g) / (1.0 - g + 2.0 * g * u);
                    (1.0 + g * g - sq * sq) / (2.0 * g)
                }
            }
            PhaseFunction::Schlick { k } => {
                // CDF (1−k²)/(2k)·(1/(1−kμ) − 1/(1+k)) = u solved for μ and
                // simplified so that k → 0 needs no special case.
                (2.0 * u - 1.0 + k) / (1.0 - k + 2.0 * k * u)
            }
        }
    }
}

/// ½ uniform on [−1, 1] + ½ lobe with CDF ((1+μ)/2)^m, one number reused.
#[inline]
fn mie_mixture(u: f32, m: f32) -> f32 {
    if u < 0.5 {
        1.0 - 4.0 * u
    } else {
        2.0 * (2.0 * u - 1.0).powf(1.0 / m) - 1.0
    }
}

/// Two unit vectors completing `n` to a right-handed orthonormal frame
/// (Duff et al. 2017, "Building an Orthonormal Basis, Revisited").
#[inline]
pub fn orthonormal_basis(n: Vec3A) -> (Vec3A, Vec3A) {
    let sign = 1.0f32.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    (
        Vec3A::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x),
        Vec3A::new(b, sign + n.y * n.y * a, -n.y),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampler::Sampler;

    fn all() -> Vec<PhaseFunction> {
        vec![
            PhaseFunction::Isotropic,
            PhaseFunction::Rayleigh,
            PhaseFunction::MieHazy,
            PhaseFunction::MieMurky,
            PhaseFunction::HenyeyGreenstein { g: 0.0 },
            PhaseFunction::HenyeyGreenstein { g: 0.7 },
            PhaseFunction::HenyeyGreenstein { g: -0.4 },
            PhaseFunction::Schlick { k: 0.0 },
            PhaseFunction::Schlick { k: 0.8 },
            PhaseFunction::Schlick { k: -0.5 },
        ]
    }

    /// ∫ 2π f(μ) p(μ) dμ over [a, b] by composite Simpson in f64.
    fn quad(p: &PhaseFunction, a: f64, b: f64, f: impl Fn(f64) -> f64) -> f64 {
        let n = 4000;
        let h = (b - a) / n as f64;
        let mut s = 0.0;
        for i in 0..=n {
            let x = a + h * i as f64;
            let wgt = crate::math::simpson_weight(i, n);
            s += wgt * f(x) * p.eval(x as f32) as f64;
        }
        2.0 * std::f64::consts::PI * s * h / 3.0
    }

    #[test]
    fn each_integrates_to_one() {
        for p in all() {
            let i = quad(&p, -1.0, 1.0, |_| 1.0);
            assert!((i - 1.0).abs() < 1e-3, "{p:?}: {i}");
        }
    }

    #[test]
    fn hg_mean_cosine_is_g() {
        for g in [-0.8f32, -0.3, 0.0, 0.2, 0.5, 0.9] {
            let p = PhaseFunction::HenyeyGreenstein { g };
            let m = quad(&p, -1.0, 1.0, |mu| mu);
            assert!((m - g as f64).abs() < 2e-3, "g={g}: {m}");
        }
    }

    #[test]
    fn forward_peak_along_propagation() {
        let hg = PhaseFunction::HenyeyGreenstein { g: 0.6 };
        assert!(hg.eval(1.0) > 10.0 * hg.eval(-1.0));
        let sc = PhaseFunction::schlick_from_g(0.6);
        assert!(sc.eval(1.0) > 10.0 * sc.eval(-1.0));
        let back = PhaseFunction::HenyeyGreenstein { g: -0.6 };
        assert!(back.eval(-1.0) > 10.0 * back.eval(1.0));
        // Sampled directions follow: mean dot(w, wi) ≈ g.
        let w = Vec3A::new(0.3, -0.4, 0.866).normalize();
        let mut s = Sampler::for_domain(5, 1, 0);
        let n = 50_000;
        let mean: f64 = (0..n)
            .map(|_| hg.sample(w, s.next_2d()).wi.dot(w) as f64)
            .sum::<f64>()
            / n as f64;
        assert!((mean - 0.6).abs() < 0.01, "{mean}");
    }

    #[test]
    fn g_zero_is_isotropic() {
        let hg = PhaseFunction::HenyeyGreenstein { g: 0.0 };
        let sc = PhaseFunction::schlick_from_g(0.0);
        assert_eq!(sc, PhaseFunction::Schlick { k: 0.0 });
        for c in [-1.0f32, -0.3, 0.0, 0.5, 1.0] {
            assert!((hg.eval(c) - INV_4PI).abs() < 1e-7);
            assert!((sc.eval(c) - INV_4PI).abs() < 1e-7);
        }
        let s = hg.sample(Vec3A::Z, (0.25, 0.1));
        assert!((s.wi.z - 0.5).abs() < 1e-6 && s.weight == 1.0);
    }

    fn samples(p: &PhaseFunction, n: usize, seed: u64) -> Vec<f32> {
        let w = Vec3A::new(-0.2, 0.9, 0.1).normalize();
        let mut s = Sampler::for_domain(seed, 0x9a5e, 0);
        (0..n).map(|_| p.sample(w, s.next_2d()).wi.dot(w)).collect()
    }

    /// Pearson χ² of sampled cosθ against `p`'s expected bin masses.
    fn chi_square(cosines: &[f32], p: &PhaseFunction, bins: usize) -> f64 {
        let mut count = vec![0usize; bins];
        for &c in cosines {
            let b = (((c + 1.0) * 0.5 * bins as f32) as usize).min(bins - 1);
            count[b] += 1;
        }
        let n = cosines.len() as f64;
        (0..bins)
            .map(|b| {
                let a = -1.0 + 2.0 * b as f64 / bins as f64;
                let e = n * quad(p, a, a + 2.0 / bins as f64, |_| 1.0);
                (count[b] as f64 - e).powi(2) / e
            })
            .sum()
    }

    #[test]
    fn sampled_histograms_match_pdf() {
        // 40 bins: χ²(39) exceeds 75 with probability ~5e-4.
        let threshold = 75.0;
        for p in all() {
            let c = samples(&p, 200_000, 11);
            let x2 = chi_square(&c, &p, 40);
            assert!(x2 < threshold, "{p:?}: chi2 = {x2}");
        }
        // The test has power: a slightly wrong parameter, or pbrt-v2's
        // mirrored HG convention, fails it.
        let c = samples(&PhaseFunction::HenyeyGreenstein { g: 0.5 }, 200_000, 11);
        for wrong in [0.45f32, 0.55, -0.5] {
            let x2 = chi_square(&c, &PhaseFunction::HenyeyGreenstein { g: wrong }, 40);
            assert!(x2 > 10.0 * threshold, "g={wrong}: {x2}");
        }
        let c = samples(&PhaseFunction::Schlick { k: 0.6 }, 200_000, 11);
        let x2 = chi_square(&c, &PhaseFunction::HenyeyGreenstein { g: 0.6 }, 40);
        assert!(x2 > 10.0 * threshold, "Schlick vs HG: {x2}");
    }

    #[test]
    fn weighted_mean_matches_quadrature() {
        // f(μ) = e^μ + μ²: smooth, not symmetric, so both lobes matter.
        let f = |mu: f64| mu.exp() + mu * mu;
        let w = Vec3A::new(0.5, 0.5, -0.7).normalize();
        for p in all() {
            let exact = quad(&p, -1.0, 1.0, f);
            let mut s = Sampler::for_domain(3, 7, 0);
            let n = 100_000;
            let mut sum = 0.0f64;
            for _ in 0..n {
                let ps = p.sample(w, s.next_2d());
                sum += ps.weight as f64 * f(ps.wi.dot(w) as f64);
            }
            let est = sum / n as f64;
            assert!(
                (est - exact).abs() < 0.01 * exact,
                "{p:?}: {est} vs {exact}"
            );
        }
    }

    #[test]
    fn sample_pdf_consistent_and_unit() {
        let w = Vec3A::new(0.0, 0.0, -1.0);
        for p in all() {
            let mut s = Sampler::for_domain(9, 2, 0);
            for _ in 0..2000 {
                let ps = p.sample(w, s.next_2d());
                assert!((ps.wi.length() - 1.0).abs() < 1e-5);
                let c = ps.wi.dot(w);
                let rel = (ps.pdf - p.pdf(c)).abs() / p.pdf(c);
                assert!(rel < 2e-3, "{p:?}: {} vs {}", ps.pdf, p.pdf(c));
                assert!((ps.weight - p.eval(c) / ps.pdf).abs() < 2e-3);
            }
        }
    }

    #[test]
    fn validate_and_schlick_from_g() {
        assert!(PhaseFunction::HenyeyGreenstein { g: 0.99 }
            .validate()
            .is_ok());
        for g in [1.0f32, -1.0, 1.5, f32::NAN, f32::INFINITY] {
            let e = PhaseFunction::HenyeyGreenstein { g }
                .validate()
                .unwrap_err();
            assert!(e.to_string().starts_with("phase.g"), "{e}");
            assert!(PhaseFunction::schlick_from_g(g).validate().is_err(), "{g}");
        }
        // k stays valid across (−1, 1), including near g = 0.969.
        for i in -99..100 {
            let g = i as f32 / 100.0;
            let p = PhaseFunction::schlick_from_g(g);
            assert!(p.validate().is_ok(), "{g}: {p:?}");
        }
        match PhaseFunction::schlick_from_g(0.5) {
            PhaseFunction::Schlick { k } => assert!((k - 0.70625).abs() < 1e-6),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn basis_is_orthonormal() {
        for n in [Vec3A::Z, -Vec3A::Z, Vec3A::new(1.0, 2.0, -3.0).normalize()] {
            let (s, t) = orthonormal_basis(n);
            assert!(s.dot(t).abs() < 1e-6 && s.dot(n).abs() < 1e-6 && t.dot(n).abs() < 1e-6);
            assert!((s.length() - 1.0).abs() < 1e-6 && (t.length() - 1.0).abs() < 1e-6);
        }
    }
}
