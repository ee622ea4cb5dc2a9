//! The near-field window's integral and the estimator's sums (`normalise`).

use super::coverage::{EDGE_BLUR, EDGE_STEPS};
use super::*;

fn wax() -> DiffusionReflectance {
    DiffusionReflectance::new(Rgb::new(3.5, 4.6, 6.0), Rgb::new(2462.0, 516.0, 151.0), 1.5)
}

/// T is the window's share of the kernel: below Rd_total, approaching
/// it as the window outgrows the kernel, and a midpoint ring sum.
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
        let r = nf.radius() as f64;
        let n = 40000;
        let mut ring = [0f64; 3];
        for i in 0..n {
            let ri = (i as f64 + 0.5) / n as f64 * r;
            let phi = window((ri * ri / (r * r)) as f32) as f64;
            let k = rd.rd((ri * ri) as f32 + s2) * norm;
            for (s, kc) in ring.iter_mut().zip(k.to_array()) {
                *s += kc as f64 * phi * 2.0 * std::f64::consts::PI * ri * r / n as f64;
            }
        }
        for c in 0..3 {
            let t = nf.total()[c] as f64;
            assert!(
                (t - ring[c]).abs() < 1e-3 * ring[c],
                "{area}: {t} vs {}",
                ring[c]
            );
            // A wider window holds more of the kernel, never more than all
            // of it (up to f32 rounding, where the tail is gone).
            assert!(
                t > prev[c] && t < total[c] as f64 * (1.0 + 1e-5),
                "{area}: {t}"
            );
            prev[c] = t;
        }
    }
    // R = 25 cm against 1/σtr = 0.6, 1.2, 1.9 cm: all but the tail.
    assert!((0..3).all(|c| prev[c] > 0.97 * total[c] as f64), "{prev:?}");
    assert!(NearField::new(&rd, 0.0, Rgb::ONE, NEAR_SPACINGS).is_none());
    // ∫φ dA by rings.
    let nf = NearField::new(&rd, 1e-4, Rgb::ONE, NEAR_SPACINGS).unwrap();
    let r = nf.radius() as f64;
    let ring: f64 = (0..10000)
        .map(|i| {
            let ri = (i as f64 + 0.5) / 1e4 * r;
            window((ri * ri / (r * r)) as f32) as f64 * 2.0 * std::f64::consts::PI * ri * r / 1e4
        })
        .sum();
    assert!(
        (nf.area as f64 / ring - 1.0).abs() < 1e-4,
        "{} {ring}",
        nf.area
    );
}

fn term(d: Vec3A, e: f32, area: f32, cos: f32) -> Term {
    Term {
        d,
        k: Rgb::ONE,
        flux: Rgb::splat(e * area),
        weight: Rgb::splat(area),
        e: Rgb::splat(e),
        area,
        cos,
    }
}

#[test]
fn sums_finish() {
    let rd = wax();
    let nf = NearField::new(&rd, 1e-4, Rgb::ONE, NEAR_SPACINGS).unwrap();
    let r = nf.radius();
    // A ring of four samples covering the window, E = 2 + 10·x: the
    // kernel sits on the one at +x, the regression takes E back to p.
    let mut s = Sums::new(Vec3A::Z);
    let a = nf.area / 4.0;
    for (i, d) in [Vec3A::X, Vec3A::Y, -Vec3A::X, -Vec3A::Y]
        .iter()
        .enumerate()
    {
        let mut t = term(*d * 0.45 * r, 2.0 + 10.0 * d.x * 0.45 * r, a, 1.0);
        if i > 0 {
            t.k = Rgb::splat(1e-3);
        }
        s.add(Some(&nf), t);
    }
    let got = s.finish(Some(&nf));
    assert!(
        (got / (2.0 * nf.total()) - 1.0).abs().max_element() < 1e-3,
        "{got}"
    );
    // Without a window: the plain sum.
    let plain = s.finish(None);
    assert!(plain.x > 0.0 && (plain - got).abs().max_element() > 1e-3);
    // A term beyond the window or facing away only adds to the plain sum.
    let mut t = Sums::new(Vec3A::Z);
    t.add(Some(&nf), term(Vec3A::X * 2.0 * r, 1.0, 1.0, 1.0));
    t.add(Some(&nf), term(Vec3A::ZERO, 1.0, 1.0, -0.9));
    assert_eq!(t.finish(Some(&nf)), Rgb::splat(2.0));
}

/// The half-plane tables against a midpoint grid over the disc, and the
/// coverage they give: ½ on the edge, 1 past the window, the kernel's
/// share (near 1 for a kernel narrow against R) where the window is half
/// way over the edge.
#[test]
fn half_plane_coverage() {
    let rd = wax();
    let area = 1e-4f32;
    let s2 = area * std::f32::consts::FRAC_1_PI;
    let nf = NearField::new(&rd, area, Rgb::ONE, NEAR_SPACINGS).unwrap();
    let r = nf.radius() as f64;
    // c_K's kernel carries the edge blur on top of the sample softening.
    let s2 = s2 + EDGE_BLUR * EDGE_BLUR * (r * r) as f32;
    let n = 1200;
    for j in [4usize, 16, 28] {
        let delta = j as f64 / EDGE_STEPS as f64 * r;
        let (mut cov, mut all) = ([0f64; 4], [0f64; 4]);
        // φ-weighted Σ x over x < δ and over x > δ: the centroids.
        let mut mom = [0f64; 2];
        for iy in 0..n {
            for ix in 0..n {
                let x = ((ix as f64 + 0.5) / n as f64 * 2.0 - 1.0) * r;
                let y = ((iy as f64 + 0.5) / n as f64 * 2.0 - 1.0) * r;
                let u = x * x + y * y;
                if u >= r * r {
                    continue;
                }
                let phi = window((u / (r * r)) as f32) as f64;
                let k = rd.rd(u as f32 + s2);
                let w = [phi, phi * k.x as f64, phi * k.y as f64, phi * k.z as f64];
                for c in 0..4 {
                    all[c] += w[c];
                    if x < delta {
                        cov[c] += w[c];
                    }
                }
                mom[usize::from(x >= delta)] += phi * x;
            }
        }
        let grid = |c: usize| (cov[c] / all[c]) as f32;
        assert!(
            (nf.cover.phi[j] - grid(0)).abs() < 2e-3,
            "{j}: {} vs {}",
            nf.cover.phi[j],
            grid(0)
        );
        let near = (-mom[0] / cov[0] / r) as f32;
        let far = (mom[1] / (all[0] - cov[0]) / r) as f32;
        assert!(
            (nf.cover.off[j] - near).abs() < 3e-3 && (nf.cover.off_far[j] - far).abs() < 3e-3,
            "{j}: centroids {} {} vs {near} {far}",
            nf.cover.off[j],
            nf.cover.off_far[j]
        );
        for c in 0..3 {
            let t = nf.cover.k[j][c];
            assert!(
                (t - grid(c + 1)).abs() < 5e-3,
                "{j} ch {c}: {t} vs {}",
                grid(c + 1)
            );
        }
    }
    assert!(
        (nf.coverage(0.5, 1.0) - Rgb::splat(0.5))
            .abs()
            .max_element()
            < 1e-6
    );
    assert_eq!(nf.coverage(1.02, 0.0), Rgb::ONE);
    assert_eq!(nf.coverage(0.0, 1.0), Rgb::ZERO);
    // Half way: the window's share at R/2 is well below 1, the kernel's
    // (1/σtr = 0.6, 1.2, 1.9 cm against R = 8 cm) close to it, red closest.
    let c = nf.coverage(nf.cover.phi[EDGE_STEPS / 2], 1.0);
    assert!(
        nf.cover.phi[EDGE_STEPS / 2] < 0.95,
        "{}",
        nf.cover.phi[EDGE_STEPS / 2]
    );
    assert!(
        c.x > 0.99 && c.x >= c.y && c.y >= c.z && c.z > nf.cover.phi[EDGE_STEPS / 2],
        "{c}"
    );
    // Monotone.
    assert!(nf.cover.phi.windows(2).all(|w| w[0] < w[1]));
}

/// The centred disc's tables against a midpoint ring sum, and c between
/// the two shapes: the disc's share where the covered area is centred
/// (off 0), the edge's where it is as far off as an edge's, and the disc's
/// share above the edge's (a radially falling kernel keeps most of itself
/// in the most compact covered area).
#[test]
fn centred_disc_coverage() {
    let rd = wax();
    let area = 1e-4f32;
    let s2 = area * std::f32::consts::FRAC_1_PI;
    let nf = NearField::new(&rd, area, Rgb::ONE, NEAR_SPACINGS).unwrap();
    let r = nf.radius() as f64;
    let n = 20000;
    let ring = |rho: f64| -> [f64; 4] {
        let mut s = [0f64; 4];
        for i in 0..n {
            let ri = (i as f64 + 0.5) / n as f64 * rho;
            let phi = window((ri * ri / (r * r)) as f32) as f64;
            let k = rd.rd((ri * ri) as f32 + s2);
            let w = [phi, phi * k.x as f64, phi * k.y as f64, phi * k.z as f64];
            for c in 0..4 {
                s[c] += w[c] * ri;
            }
        }
        s.map(|v| v * rho / n as f64)
    };
    let all = ring(r);
    for j in [4usize, 16, 28] {
        let part = ring(r * (j as f64 / EDGE_STEPS as f64).sqrt());
        let phi = (part[0] / all[0]) as f32;
        assert!(
            (nf.cover.disc_phi[j] - phi).abs() < 2e-3,
            "{j}: {} vs {phi}",
            nf.cover.disc_phi[j]
        );
        for c in 0..3 {
            let k = (part[c + 1] / all[c + 1]) as f32;
            let t = nf.cover.disc_k[j][c];
            assert!((t - k).abs() < 5e-3, "{j} ch {c}: {t} vs {k}");
        }
        let centred = nf.coverage(nf.cover.disc_phi[j], 0.0);
        assert!(
            (centred - nf.cover.disc_k[j]).abs().max_element() < 1e-4,
            "{j}: {centred}"
        );
    }
    for c_phi in [0.1f32, 0.3, 0.5, 0.7, 0.9] {
        let (disc, edge) = (nf.coverage(c_phi, 0.0), nf.coverage(c_phi, 1.0));
        assert!(disc.cmpge(edge).all(), "{c_phi}: disc {disc} < edge {edge}");
        let mid = nf.coverage(c_phi, 0.05);
        assert!(
            mid.cmple(disc).all() && mid.cmpge(edge).all(),
            "{c_phi}: {mid}"
        );
    }
}
