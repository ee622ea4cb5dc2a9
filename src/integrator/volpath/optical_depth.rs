//! The optical depth of a majorant piece and its inverse: the closed
//! forms and the root-finding of `Tracker::next` (pbrt-v4 §14.2.1's
//! SampleT_maj inverted per piece; docs/dev/conventions.md#null-collision-tracking).

use crate::math::exp3;
use crate::Rgb;

/// `−expm1(−q·x)/q`, i.e. ∫₀ˣ e^(−q·s) ds, stable as q → 0.
#[inline]
pub(super) fn exp_integral(q: f64, x: f64) -> f64 {
    if (q * x).abs() < 1e-9 {
        x
    } else {
        -(-q * x).exp_m1() / q
    }
}

/// e^(−τ) of all and of the tracked regions: one `exp` when the channels
/// agree (grey media) and the two depths are the same (no exact regions).
#[inline]
pub(super) fn transmittances(tau: Rgb, tau_tr: Rgb) -> (Rgb, Rgb) {
    let e = |v: Rgb| {
        if v.x == v.y && v.y == v.z {
            Rgb::splat((-v.x).exp())
        } else {
            exp3(-v)
        }
    };
    let t = e(tau);
    (t, if tau_tr == tau { t } else { e(tau_tr) })
}

/// The next f32 above `t` (so a walk always moves).
#[inline]
pub(super) fn next_up(t: f32) -> f32 {
    if t.is_finite() {
        let step = (t.abs() * f32::EPSILON).max(f32::MIN_POSITIVE);
        t + step
    } else {
        t
    }
}

/// The distance x ∈ [0, len] at which c·x + Σ A·(1 − e^(−q·x))/q reaches
/// `target` (hero channel): closed form without exponential terms, else
/// Newton's method safeguarded by bisection (the depth is increasing in x).
pub(super) fn solve_depth(c: f64, exps: &[(Rgb, f64)], h: usize, target: f64, len: f64) -> f64 {
    if exps.is_empty() {
        return (target / c).min(len);
    }
    if c == 0.0 && exps.len() == 1 {
        let (a, q) = (exps[0].0[h] as f64, exps[0].1);
        // A·(1 − e^(−q·x))/q = target ⇒ x = −ln(1 − q·target/A)/q.
        let arg = 1.0 - q * target / a;
        if q.abs() * target < 1e-9 * a {
            return (target / a).min(len);
        }
        return if arg > 0.0 {
            (-arg.ln() / q).min(len)
        } else {
            len
        };
    }
    let f = |x: f64| {
        let mut v = c * x - target;
        let mut d = c;
        for (a, q) in exps {
            v += a[h] as f64 * exp_integral(*q, x);
            d += a[h] as f64 * (-q * x).exp();
        }
        (v, d)
    };
    let (mut lo, mut hi) = (0.0, if len.is_finite() { len } else { 1e30 });
    let mut x = (target / f(0.0).1.max(1e-300)).min(hi);
    for _ in 0..64 {
        let (v, d) = f(x);
        if v.abs() <= 1e-12 * target.max(1e-30) {
            return x;
        }
        if v > 0.0 {
            hi = x;
        } else {
            lo = x;
        }
        let nx = x - v / d;
        x = if nx > lo && nx < hi && d > 0.0 {
            nx
        } else {
            0.5 * (lo + hi)
        };
        if hi - lo <= 1e-12 * hi {
            break;
        }
    }
    x
}
