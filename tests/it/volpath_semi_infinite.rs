//! A semi-infinite isotropic medium under a distant light (docs/dev/conventions.md#semi-infinite-reference):
//! volpath's reflected radiance against Chandrasekhar's exact
//! I(μ, μ0) = (ω/4π)·E·μ0/(μ+μ0)·H(μ)·H(μ0), for two albedos and two pairs
//! of angles, within 2 %. The slab is τ = 60 deep and 400 mean free paths
//! wide; each case averages many paths of one ray aimed at its centre.

#![allow(clippy::needless_range_loop)]

use crate::support::chandrasekhar::{reflected, HFunction};
use crate::support::*;
use glam::Vec3A;
use murk::film::extras::NoExtras;
use murk::math::Ray;
use murk::render::{li, Prepared};
use murk::sampler::Sampler;

use crate::support::{trial, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(h_function_satisfies_its_integral_identity),
        trial!(reflection_matches_chandrasekhar),
    ]
}

fn h_function_satisfies_its_integral_identity() {
    for omega in [0.3, 0.5, 0.9, 0.99] {
        let h = HFunction::new(omega);
        let want = 2.0 / omega * (1.0 - (1.0f64 - omega).sqrt());
        assert!(
            (h.integral() - want).abs() < 1e-8,
            "{omega}: {}",
            h.integral()
        );
    }
    // Chandrasekhar (1950) tabulates H(1) = 2.9078 for ω = 1, the
    // conservative case, where the iteration converges slowest.
    let h1 = HFunction::new(0.9999999);
    assert!((h1.eval(1.0) - 2.9078).abs() < 2e-3, "{}", h1.eval(1.0));
}

fn slab(omega: f32, mu0: f32, e: f32) -> String {
    // Light travels down at angle θ0 from the normal (+Y), in the x-y plane.
    let s0 = (1.0 - mu0 * mu0).sqrt();
    format!(
        r#"
[camera]
from = [0, 5, -5]
to = [0, 0, 0]
[film]
width = 4
height = 4
[integrator]
kind = "volpath"
max_depth = 100000
[[light]]
kind = "distant"
direction = [{s0}, {neg_mu0}, 0]
L = [{e}, {e}, {e}]
[[volume]]
kind = "homogeneous"
min = [-200, -60, -200]
max = [200, 0, 200]
sigma_a = [{a}, {a}, {a}]
sigma_s = [{omega}, {omega}, {omega}]
"#,
        neg_mu0 = -mu0,
        a = 1.0 - omega
    )
}

fn reflection_matches_chandrasekhar() {
    let e = 2.0f32;
    for omega in [0.5f32, 0.9] {
        let h = HFunction::new(omega as f64);
        for (mu, mu0, phi_deg) in [(1.0f32, 0.6f32, 0.0f32), (0.5, 0.9, 120.0)] {
            let prep = Prepared::new(&scene(&slab(omega, mu0, e))).unwrap();
            // The viewing ray travels down towards the centre at θ from the normal.
            let s = (1.0 - mu * mu).sqrt();
            let phi = phi_deg.to_radians();
            let d = Vec3A::new(-s * phi.cos(), -mu, -s * phi.sin());
            let ray = Ray::new(-d * 10.0, d);
            let t = std::time::Instant::now();
            let n = 250_000u32;
            let (mut s1, mut s2) = (0.0f64, 0.0f64);
            for i in 0..n {
                let mut smp = Sampler::new(11, 0, 0, i);
                let (out, _) = li(&prep.view(), &ray, f32::INFINITY, &mut smp, &mut NoExtras);
                let v = out.beauty.y as f64;
                s1 += v;
                s2 += v * v;
            }
            let mean = s1 / n as f64;
            let se = ((s2 / n as f64 - mean * mean) / (n as f64 - 1.0)).sqrt();
            let want = reflected(&h, e as f64, mu as f64, mu0 as f64);
            let rel = (mean - want).abs() / want;
            eprintln!(
                "ω {omega} μ {mu} μ0 {mu0}: {mean:.5} ± {se:.5} vs {want:.5} ({:.2} %, {:.2} s)",
                rel * 100.0,
                t.elapsed().as_secs_f64()
            );
            assert!(rel < 0.02, "ω {omega} μ {mu} μ0 {mu0}: {mean} vs {want}");
            assert!(se < 0.005 * want, "too noisy to tell: {se}");
        }
    }
}
