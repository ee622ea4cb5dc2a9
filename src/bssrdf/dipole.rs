//! Dipole diffusion reflectance (Jensen et al. 2001; docs/dev/conventions.md#dipole-diffusion-bssrdf;
//! pbrt-v2 core/reflection.cpp and core/volume.h).

use std::f32::consts::PI;

use glam::Vec3A;

use crate::math::exp3;
use crate::Rgb;

/// Diffuse Fresnel reflectance Fdr(η): Jensen et al. 2001's polynomial fit for
/// η ≥ 1; for η < 1 pbrt-v2's fit (Egan & Hilgeman), so the function is total.
#[inline]
pub fn fdr(eta: f32) -> f32 {
    if eta >= 1.0 {
        -1.440 / (eta * eta) + 0.710 / eta + 0.668 + 0.0636 * eta
    } else {
        -0.4399 + 0.7099 / eta - 0.3319 / (eta * eta) + 0.0636 / (eta * eta * eta)
    }
}

/// Unpolarised Fresnel reflectance of a dielectric interface, as pbrt-v2's
/// FresnelDielectric::Evaluate + FrDiel: `cos_i` > 0 means the light arrives
/// from the `eta_i` side, otherwise the indices swap; 1 under total internal
/// reflection.
#[inline]
pub fn fresnel_dielectric(cos_i: f32, eta_i: f32, eta_t: f32) -> f32 {
    let cos_i = cos_i.clamp(-1.0, 1.0);
    let (ei, et) = if cos_i > 0.0 {
        (eta_i, eta_t)
    } else {
        (eta_t, eta_i)
    };
    let sin_t = ei / et * (1.0 - cos_i * cos_i).max(0.0).sqrt();
    if sin_t >= 1.0 {
        return 1.0;
    }
    let cos_t = (1.0 - sin_t * sin_t).max(0.0).sqrt();
    let ci = cos_i.abs();
    let r_parl = (et * ci - ei * cos_t) / (et * ci + ei * cos_t);
    let r_perp = (ei * ci - et * cos_t) / (ei * ci + et * cos_t);
    0.5 * (r_parl * r_parl + r_perp * r_perp)
}

/// Rd(r) of the dipole for one medium, per RGB channel, with the per-channel
/// constants precomputed once (pbrt-v2's DiffusionReflectance).
#[derive(Clone, Copy, Debug)]
pub struct DiffusionReflectance {
    /// σtr = sqrt(3·σa·σ't).
    pub sigma_tr: Rgb,
    /// α' = σ's/σ't (0 where σ't = 0: no medium, no reflectance).
    pub alpha_prime: Rgb,
    /// Depth of the real source, 1/σ't.
    pub zr: Rgb,
    /// Height of the virtual source, zr·(1 + 4A/3).
    pub zv: Rgb,
    /// A = (1 + Fdr)/(1 − Fdr).
    pub a: f32,
    pub eta: f32,
}

impl DiffusionReflectance {
    pub fn new(sigma_a: Rgb, sigma_prime_s: Rgb, eta: f32) -> Self {
        let f = fdr(eta);
        let a = (1.0 + f) / (1.0 - f);
        let sigma_pt = sigma_a + sigma_prime_s;
        let has = sigma_pt.cmpgt(Vec3A::ZERO);
        // A channel without medium gets α' = 0 and finite depths, so Rd = 0
        // there instead of 0/0.
        let safe_pt = Vec3A::select(has, sigma_pt, Vec3A::ONE);
        let alpha_prime = Vec3A::select(has, sigma_prime_s / safe_pt, Vec3A::ZERO);
        let zr = safe_pt.recip();
        DiffusionReflectance {
            sigma_tr: (3.0 * sigma_a * sigma_pt).max(Vec3A::ZERO).sqrt(),
            alpha_prime,
            zr,
            zv: zr * (1.0 + 4.0 / 3.0 * a),
            a,
            eta,
        }
    }

    /// Rd at squared distance `r2` from the entry point (Jensen et al. 2001,
    /// eq. 4, real source below and virtual source above the surface).
    #[inline]
    pub fn rd(&self, r2: f32) -> Rgb {
        let dr = (Vec3A::splat(r2) + self.zr * self.zr).sqrt();
        let dv = (Vec3A::splat(r2) + self.zv * self.zv).sqrt();
        let real =
            self.zr * (self.sigma_tr * dr + 1.0) * exp3(-self.sigma_tr * dr) / (dr * dr * dr);
        let virt =
            self.zv * (self.sigma_tr * dv + 1.0) * exp3(-self.sigma_tr * dv) / (dv * dv * dv);
        (self.alpha_prime / (4.0 * PI) * (real + virt)).max(Vec3A::ZERO)
    }

    /// ∫ Rd(r)·2πr dr in closed form (Jensen et al. 2001, eq. 5; docs/dev/conventions.md#dipole-diffusion-bssrdf).
    pub fn total_reflectance(&self) -> Rgb {
        let s = (3.0 * (Vec3A::ONE - self.alpha_prime))
            .max(Vec3A::ZERO)
            .sqrt();
        self.alpha_prime * 0.5 * (Vec3A::ONE + exp3(-4.0 / 3.0 * self.a * s)) * exp3(-s)
    }

    /// ∫ Rd·2πr dr over r ≥ s (`s2` = s²), in closed form: with
    /// dr = √(r² + zr²), r·zr(1 + σtr·dr)·e^(−σtr·dr)/dr³ = −zr·d/dr[e^(−σtr·dr)/dr]
    /// (and likewise for the virtual source), so the tail is
    /// α'/2·[zr·e^(−σtr·Dr)/Dr + zv·e^(−σtr·Dv)/Dv] at Dr = √(s² + zr²),
    /// Dv = √(s² + zv²) (Jensen et al. 2001, eq. 4 integrated as their eq. 5;
    /// at s = 0 it is `total_reflectance`).
    pub fn rd_beyond(&self, s2: f32) -> Rgb {
        let dr = (Vec3A::splat(s2) + self.zr * self.zr).sqrt();
        let dv = (Vec3A::splat(s2) + self.zv * self.zv).sqrt();
        let real = self.zr * exp3(-self.sigma_tr * dr) / dr;
        let virt = self.zv * exp3(-self.sigma_tr * dv) / dv;
        (self.alpha_prime * 0.5 * (real + virt)).max(Vec3A::ZERO)
    }

    /// The kernel's reach: the smallest r whose tail ∫ Rd·2πr dr beyond
    /// √(r² + `s2`) is at most `tail` of the tail beyond √`s2`, in every
    /// channel that reflects (`rd_beyond` is monotone in r, so bisection);
    /// `limit` where no r up to it does (σa = 0: a 1/r tail).
    pub fn reach(&self, tail: f32, s2: f32, limit: f32) -> f32 {
        let base = self.rd_beyond(s2);
        let live = base.cmpgt(Vec3A::ZERO);
        let within = |r: f32| {
            let t = self.rd_beyond(r * r + s2);
            Vec3A::select(live, t, Vec3A::ZERO).cmple(base * tail).all()
        };
        if !(limit > 0.0) || !within(limit) {
            return limit.max(0.0);
        }
        let (mut lo, mut hi) = (0.0f32, limit);
        for _ in 0..40 {
            let mid = 0.5 * (lo + hi);
            if within(mid) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        hi
    }

    /// Diffuse Fresnel transmittance 1 − Fdr(η) (docs/references.md#the-lecture, "Li": Fdt).
    #[inline]
    pub fn fdt(&self) -> f32 {
        1.0 - fdr(self.eta)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ∫₀^∞ Rd(r)·2πr dr by Simpson in u = ln r, from far below zr to where
    /// the integrand has decayed, in f64.
    fn integrate(d: &DiffusionReflectance) -> [f64; 3] {
        integrate_from(d, 1e-6)
    }

    /// The same integral over r ≥ `from`.
    fn integrate_from(d: &DiffusionReflectance, from: f64) -> [f64; 3] {
        let (lo, hi) = (from.ln(), 1e4f64.ln());
        let n = 20_000;
        let h = (hi - lo) / n as f64;
        let mut s = [0.0f64; 3];
        for i in 0..=n {
            let r = (lo + h * i as f64).exp();
            let w = crate::math::simpson_weight(i, n);
            let v = d.rd((r * r) as f32);
            // dr = r du, so the integrand is Rd·2πr².
            let k = w * 2.0 * std::f64::consts::PI * r * r;
            s[0] += k * v.x as f64;
            s[1] += k * v.y as f64;
            s[2] += k * v.z as f64;
        }
        s.map(|x| x * h / 3.0)
    }

    /// The tail beyond s against Simpson in u = ln r from s on.
    #[test]
    fn tail_beyond_s_equals_closed_form() {
        let d = DiffusionReflectance::new(
            Vec3A::new(3.5, 4.6, 6.0),
            Vec3A::new(700.0, 300.0, 90.0),
            1.5,
        );
        let t0 = d.rd_beyond(0.0);
        let tot = d.total_reflectance();
        assert!(
            (t0 - tot).abs().max_element() < 1e-5 * tot.max_element(),
            "{t0} {tot}"
        );
        for s in [1e-3f64, 5e-3, 2e-2] {
            let acc = integrate_from(&d, s);
            let got = d.rd_beyond((s * s) as f32);
            for c in 0..3 {
                assert!(
                    (got[c] as f64 - acc[c]).abs() < 2e-3 * acc[c],
                    "s {s} ch {c}: {} vs {}",
                    got[c],
                    acc[c]
                );
            }
        }
    }

    #[test]
    fn quadrature_equals_closed_form() {
        for eta in [1.0f32, 1.3, 1.5] {
            // Channels give α' = 0.99, 0.8, 0.3 (σ't = 1, 2, 0.5 per unit).
            let sigma_ps = Vec3A::new(0.99, 1.6, 0.15);
            let sigma_a = Vec3A::new(0.01, 0.4, 0.35);
            let d = DiffusionReflectance::new(sigma_a, sigma_ps, eta);
            let q = integrate(&d);
            let t = d.total_reflectance();
            for (qi, ti) in q.iter().zip(t.to_array()) {
                let rel = (qi - ti as f64).abs() / ti as f64;
                assert!(
                    rel < 0.005,
                    "eta {eta}: quadrature {qi} vs closed form {ti}"
                );
            }
        }
    }

    #[test]
    fn fdr_hand_value() {
        // −1.44/1.69 + 0.71/1.3 + 0.668 + 0.0636·1.3 = 0.444763
        assert!((fdr(1.3) - 0.444763).abs() < 1e-5, "{}", fdr(1.3));
        let d = DiffusionReflectance::new(Vec3A::ONE, Vec3A::ONE, 1.3);
        assert!((d.fdt() - 0.555237).abs() < 1e-5);
        // A = 1.444763/0.555237; zv = zr(1 + 4A/3) with σ't = 2.
        let a = 1.444763 / 0.555237;
        assert!((d.a - a).abs() < 1e-4);
        assert!((d.zv.x - 0.5 * (1.0 + 4.0 * a / 3.0)).abs() < 1e-4);
    }

    #[test]
    fn fresnel_normal_incidence_and_tir() {
        for eta in [1.3f32, 1.5, 2.0] {
            let r0 = ((eta - 1.0) / (eta + 1.0)).powi(2);
            assert!((fresnel_dielectric(1.0, 1.0, eta) - r0).abs() < 1e-6);
            // Same from inside (cos < 0 swaps the indices).
            assert!((fresnel_dielectric(-1.0, 1.0, eta) - r0).abs() < 1e-6);
        }
        // Grazing from outside reflects everything; beyond the critical
        // angle from inside (sinθc = 1/1.5) is total internal reflection.
        assert!(fresnel_dielectric(1e-4, 1.0, 1.5) > 0.99);
        let cos_beyond = -(1.0f32 - 0.8 * 0.8).sqrt();
        assert_eq!(fresnel_dielectric(cos_beyond, 1.0, 1.5), 1.0);
        let f45 = fresnel_dielectric(std::f32::consts::FRAC_1_SQRT_2, 1.0, 1.5);
        // Hand value for 45° air→glass: (Rs + Rp)/2 = (0.0920 + 0.0085)/2.
        assert!((f45 - 0.0502).abs() < 5e-4, "{f45}");
    }

    #[test]
    fn no_medium_channel_is_black() {
        let d =
            DiffusionReflectance::new(Vec3A::new(0.0, 0.1, 0.0), Vec3A::new(0.0, 1.0, 2.0), 1.3);
        for r2 in [0.0, 0.01, 1.0] {
            let v = d.rd(r2);
            assert!(v.is_finite() && v.x == 0.0 && v.y > 0.0 && v.z > 0.0, "{v}");
        }
        assert_eq!(d.total_reflectance().x, 0.0);
        // σa = 0 (Spectralon-like): α' = 1, total = (1 + 1)/2·1 = 1.
        assert!((d.total_reflectance().z - 1.0).abs() < 1e-6);
    }

    #[test]
    fn reach_is_where_the_tail_falls_to_its_share() {
        // The bench's wax (murk info of a KHR_materials_volume sphere).
        let d = DiffusionReflectance::new(
            Vec3A::new(3.466, 4.581, 6.020),
            Vec3A::new(2462.0, 516.3, 151.3),
            1.5,
        );
        let s2 = 2e-5;
        let r = d.reach(0.005, s2, 10.0);
        let base = d.rd_beyond(s2);
        let at = d.rd_beyond(r * r + s2) / base;
        // The widest channel (blue) binds, at the share; the others are below.
        assert!((at.z - 0.005).abs() < 1e-5, "{at}");
        assert!(at.x < 0.005 && at.y < 0.005, "{at}");
        let inside = d.rd_beyond(0.99 * 0.99 * r * r + s2) / base;
        assert!(inside.z > 0.005, "{inside}");
        // σa = 0 in a channel: the tail falls as 1/r, so the limit holds.
        let clear =
            DiffusionReflectance::new(Vec3A::new(1.0, 1.0, 0.0), Vec3A::new(10.0, 10.0, 10.0), 1.3);
        assert_eq!(clear.reach(0.005, 0.0, 2.0), 2.0);
    }
}
