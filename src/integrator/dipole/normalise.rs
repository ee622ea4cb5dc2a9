//! Local ratio normalisation of Mo (docs/dev/conventions.md#hierarchical-evaluation).
//!
//! Mo(p) = Σ Rd(rᵢ)·Eᵢ·Aᵢ is a quadrature of ∫ Rd·E dA over random sample
//! positions (Jensen & Buhler 2002). Where the spacing d is not small
//! against the width of Rd (wax on square metres: d ≫ the mean free path)
//! the weights Σ Rd(rᵢ)·Aᵢ alone scatter by 10–50 % around their integral,
//! and that scatter is the grain of the subsurface layer. The samples near
//! p (within `NEAR_SPACINGS` spacings, a smooth window φ) are therefore
//! summed as a ratio estimator: their E-weighted sum times the window's
//! planar integral T over their weight sum, Σφw·E · T / Σφw (Cochran 1977,
//! ch. 6, the ratio estimator; Shepard 1968's normalised weights;
//! docs/references.md). The samples beyond the window are
//! summed as before. So Mo is exact for uniform E on a plane, the far field
//! (where the surface's extent and curvature matter: small objects whose
//! extent is below the diffusion length keep their lower Mo) is untouched,
//! and as the samples get dense Σφw → T and Mo tends to the plain sum.
//!
//! What it assumes: the surface within the window (a few spacings) is a
//! plane, as sampled. Samples facing away from p (the far side of a sheet
//! thinner than the window, normals more than 120° apart) are left out of
//! the ratio and summed plainly, so light through a thin sheet is kept.
//! Within a window of an open mesh boundary the missing half-disk is
//! filled in (Mo up to 2× the plain sum's near part there): the plain sum
//! has grain of the same order at such spacings.

use crate::bssrdf::DiffusionReflectance;
use crate::Rgb;
use glam::Vec3A;

/// Window radius in sample spacings √(mean area): measured on the plane,
/// the residual scatter of Mo under uniform E is 2.4 % at 2, 1.2 % at 3 and
/// 0.6–0.9 % at 4 spacings (against 8–54 % for the plain sum).
pub const NEAR_SPACINGS: f32 = 4.0;
/// Simpson intervals for the window's planar integral (once per group).
const INTERVALS: usize = 512;

/// The near-field window of one group's octree.
#[derive(Clone, Copy, Debug)]
pub struct NearField {
    /// Squared window radius R².
    r2: f32,
    /// T = ∫ K(r)·φ(r) dA over the plane, K the softened kernel at the
    /// mean sample area (`IrradianceOctree::soften`), φ = (1 − r²/R²)².
    total: Rgb,
}

impl NearField {
    /// The window of radius `spacings`·√`mean_area` for samples of
    /// `mean_area` softened by s² = A/π with flux scale `norm` (None
    /// without area or window: nothing to normalise by).
    pub fn new(
        rd: &DiffusionReflectance,
        mean_area: f32,
        norm: Rgb,
        spacings: f32,
    ) -> Option<Self> {
        let r2 = spacings * spacings * mean_area;
        if !(r2 > 0.0 && r2.is_finite()) {
            return None;
        }
        let s2 = mean_area * std::f32::consts::FRAC_1_PI;
        // ∫₀^R K·φ·2πr dr = π ∫₀^{R²} K(√u)·φ du, Simpson in u = r².
        let h = r2 as f64 / INTERVALS as f64;
        let mut sum = [0f64; 3];
        for i in 0..=INTERVALS {
            let u = i as f64 * h;
            let c = if i == 0 || i == INTERVALS {
                1.0
            } else if i % 2 == 1 {
                4.0
            } else {
                2.0
            };
            let phi = (1.0 - u / r2 as f64).powi(2);
            let k = rd.rd(u as f32 + s2) * norm;
            for (s, kc) in sum.iter_mut().zip(k.to_array()) {
                *s += c * phi * kc as f64;
            }
        }
        let t = sum.map(|s| (s * h / 3.0 * std::f64::consts::PI) as f32);
        Some(NearField {
            r2,
            total: Vec3A::from_array(t),
        })
    }

    /// φ(r²) times the facing gate: 1 for normals up to 90° apart, falling
    /// to 0 at 120° (the back of a thin sheet).
    #[inline]
    fn window(&self, r2: f32, cos: f32) -> f32 {
        if r2 >= self.r2 {
            return 0.0;
        }
        let t = 1.0 - r2 / self.r2;
        t * t * (2.0 * cos + 1.0).clamp(0.0, 1.0)
    }
}

/// Running sums of one Mo query.
#[derive(Clone, Copy, Debug, Default)]
pub struct Sums {
    /// Σ wᵢ·Eᵢ over every term: the plain Mo.
    all: Rgb,
    /// Σ φᵢ·wᵢ·Eᵢ and Σ φᵢ·wᵢ over the window.
    near_e: Rgb,
    near_1: Rgb,
}

impl Sums {
    /// Adds a term of kernel value `k` = Rd(…), weighted flux `flux` (w·E)
    /// and weight `weight` (w with E = 1) at squared distance `r2`, whose
    /// normal makes cosine `cos` with the query's.
    #[inline]
    pub fn add(
        &mut self,
        near: Option<&NearField>,
        r2: f32,
        k: Rgb,
        flux: Rgb,
        weight: Rgb,
        cos: f32,
    ) {
        let e = k * flux;
        self.all += e;
        if let Some(nf) = near {
            let phi = nf.window(r2, cos);
            if phi > 0.0 {
                self.near_e += phi * e;
                self.near_1 += phi * (k * weight);
            }
        }
    }

    /// Mo = Σw·E + Σφw·E·(T/Σφw − 1): the plain sum with its near part
    /// replaced by the ratio estimate; the plain sum where Σφw ≤ 0.
    #[inline]
    pub fn finish(&self, near: Option<&NearField>) -> Rgb {
        let Some(nf) = near else {
            return self.all;
        };
        let has = self.near_1.cmpgt(Vec3A::ZERO);
        let scale = nf.total / Vec3A::select(has, self.near_1, Vec3A::ONE) - Vec3A::ONE;
        Vec3A::select(has, self.all + self.near_e * scale, self.all)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wax() -> DiffusionReflectance {
        DiffusionReflectance::new(Rgb::new(3.5, 4.6, 6.0), Rgb::new(2462.0, 516.0, 151.0), 1.5)
    }

    /// T is the window's share of the kernel: below Rd_total, approaching
    /// it as the window outgrows the kernel, and a hand-summed ring sum.
    #[test]
    fn window_integral() {
        let rd = wax();
        let total = rd.total_reflectance();
        let mut prev = [0f64; 3];
        for area in [1e-6f32, 1e-4, 1e-3] {
            let s2 = area * std::f32::consts::FRAC_1_PI;
            let norm = total / rd.rd_beyond(s2);
            let nf = NearField::new(&rd, area, norm, NEAR_SPACINGS).unwrap();
            // Midpoint rings in r as an independent quadrature.
            let r = nf.r2.sqrt() as f64;
            let n = 20000;
            let mut ring = [0f64; 3];
            for i in 0..n {
                let ri = (i as f64 + 0.5) / n as f64 * r;
                let phi = (1.0 - ri * ri / (r * r)).powi(2);
                let k = rd.rd((ri * ri) as f32 + s2) * norm;
                for (s, kc) in ring.iter_mut().zip(k.to_array()) {
                    *s += kc as f64 * phi * 2.0 * std::f64::consts::PI * ri * r / n as f64;
                }
            }
            for c in 0..3 {
                let t = nf.total[c] as f64;
                assert!(
                    (t - ring[c]).abs() < 1e-3 * ring[c],
                    "{area}: {t} vs {}",
                    ring[c]
                );
                // A wider window holds more of the kernel.
                assert!(t > prev[c] && t < total[c] as f64, "{area}: {t}");
                prev[c] = t;
            }
        }
        // R = 13 cm against 1/σtr = 0.6, 1.2, 1.9 cm: measured 0.97, 0.94, 0.88.
        assert!((0..3).all(|c| prev[c] > 0.85 * total[c] as f64), "{prev:?}");
        assert!(NearField::new(&rd, 0.0, Rgb::ONE, NEAR_SPACINGS).is_none());
    }

    #[test]
    fn sums_finish() {
        let rd = wax();
        let nf = NearField::new(&rd, 1e-4, Rgb::ONE, NEAR_SPACINGS).unwrap();
        let mut s = Sums::default();
        // One near term of unit weight and E = 2: the ratio gives T·E.
        s.add(Some(&nf), 0.0, Rgb::ONE, Rgb::splat(2.0), Rgb::ONE, 1.0);
        assert!((s.finish(Some(&nf)) - 2.0 * nf.total).abs().max_element() < 1e-6);
        assert_eq!(s.finish(None), Rgb::splat(2.0));
        // A term beyond the window or facing away only adds to the plain sum.
        let mut t = Sums::default();
        t.add(Some(&nf), 2.0 * nf.r2, Rgb::ONE, Rgb::ONE, Rgb::ONE, 1.0);
        t.add(Some(&nf), 0.0, Rgb::ONE, Rgb::ONE, Rgb::ONE, -0.9);
        assert_eq!(t.finish(Some(&nf)), Rgb::splat(2.0));
    }
}
