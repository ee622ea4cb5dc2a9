//! The near-field window's coverage c: the share of the window's kernel
//! integral T that lies over surface (docs/dev/conventions.md#hierarchical-evaluation).
//!
//! The samples give two smooth sums over the window (weights φ·A): the
//! covered fraction c_φ and the covered area's centroid ū in the tangent
//! plane. Two shapes of covered area are tabulated once per group, each by
//! its c_φ:
//! - a straight edge at distance δ from the centre (the rim of an open
//!   mesh or of a thin sheet; mirrored below ½, a corner or a strip off
//!   centre), whose kernel share c_K(δ) is low, as the kernel's core sits
//!   at the edge, and whose centroid lies |ū_e(δ)| off the centre;
//! - a disc centred on p of radius ρ (a small closed object: on a sphere
//!   of radius a, the surface within 3D distance r of p has area πr²
//!   exactly, Archimedes' hat-box theorem, so the window sees a full disc
//!   out to where the facing gate cuts it at r = √2·a), whose kernel share
//!   c_D(ρ) is the largest any shape with that c_φ can have, and whose
//!   centroid is the centre.
//!
//! c is read between them by how far off centre the measured centroid is:
//! c = c_D + (c_K − c_D)·min(1, |ū| / |ū_e|). So an edge reads as before,
//! and a window wider than a small sphere, which holds only the sphere's
//! near half around p, no longer reads as an edge (there the half-plane
//! alone made the layer 10–95 % too dark: benches/README.md#level-sets-nanovdb-the-subsurface-pre-pass).

use super::window;
use crate::bssrdf::DiffusionReflectance;
use crate::math::simpson_weight;
use crate::Rgb;

/// Distances from the window's centre to a straight edge tabulated for c
/// (0, R/EDGE_STEPS, …, R), and the finer steps they are integrated over.
pub(super) const EDGE_STEPS: usize = 32;
const EDGE_FINE: usize = 8;
/// The kernel of c_K softened further by this fraction of R: c_φ is known
/// to ~1 % (Poisson-disk counts and areas), which places an edge to ~1 % of
/// R, and a kernel narrower than that would turn it into noise on the edge
/// (measured on a half-plane at 10 mean free paths' spacing: the edge's
/// worst error 23 % unsoftened, 13 % at 0.2 R, while inside the edge the
/// softer c_K errs by up to 6–10 %, tests/it/dipole_near_field.rs).
pub(super) const EDGE_BLUR: f32 = 0.2;

/// The tables of one window, indexed by j = 0..=EDGE_STEPS.
#[derive(Clone, Copy, Debug)]
pub struct Coverage {
    /// The half-plane x < δ, δ = j·R/EDGE_STEPS: its share of ∫ φ dA
    /// (`phi`) and of the kernel (`k`), and its centroid's distance from
    /// the centre over R (`off`); `off_far` for the other side, x > δ.
    pub(super) phi: [f32; EDGE_STEPS + 1],
    pub(super) k: [Rgb; EDGE_STEPS + 1],
    pub(super) off: [f32; EDGE_STEPS + 1],
    pub(super) off_far: [f32; EDGE_STEPS + 1],
    /// The centred disc r² < j·R²/EDGE_STEPS: its share of ∫ φ dA and of
    /// the kernel.
    pub(super) disc_phi: [f32; EDGE_STEPS + 1],
    pub(super) disc_k: [Rgb; EDGE_STEPS + 1],
}

impl Coverage {
    /// The tables for a window of radius² `r2` and the kernel
    /// Rd(√(r² + `s2`)), for the edge softened further by `EDGE_BLUR`·R, as
    /// c_φ places an edge no better than that. The disc's is not: its rim
    /// is far from the kernel's core, so its share is insensitive to where
    /// c_φ puts it, and a blur of 0.2 R on a window wider than the object
    /// would spread the kernel past the object itself (measured 30 % too
    /// dark on the sphere of tests/it/dipole_near_field.rs, 2.6 % unblurred).
    pub fn new(rd: &DiffusionReflectance, r2: f32, s2: f32) -> Self {
        let blurred = s2 + EDGE_BLUR * EDGE_BLUR * r2;
        let (phi, k, off, off_far) = half_plane(rd, r2, blurred);
        let (disc_phi, disc_k) = disc(rd, r2, s2);
        Coverage {
            phi,
            k,
            off,
            off_far,
            disc_phi,
            disc_k,
        }
    }

    /// c from the covered fraction `c_phi` and the covered area's centroid
    /// `off` window radii from the centre (module docs).
    #[inline]
    pub fn share(&self, c_phi: f32, off: f32) -> Rgb {
        if !(c_phi < self.phi[EDGE_STEPS]) {
            return Rgb::ONE;
        }
        let (edge, edge_off) = if c_phi < 0.5 {
            let (j, f) = invert(&self.phi, 1.0 - c_phi);
            (Rgb::ONE - lerp(&self.k, j, f), lerp(&self.off_far, j, f))
        } else {
            let (j, f) = invert(&self.phi, c_phi);
            (lerp(&self.k, j, f), lerp(&self.off, j, f))
        };
        let (j, f) = invert(&self.disc_phi, c_phi.max(0.0));
        let disc = lerp(&self.disc_k, j, f);
        let w = if edge_off > 0.0 {
            (off / edge_off).clamp(0.0, 1.0)
        } else {
            1.0
        };
        disc + (edge - disc) * w
    }
}

/// (j, f) with `t`[j − 1] + f·(`t`[j] − `t`[j − 1]) = `c`, `t` increasing.
#[inline]
fn invert(t: &[f32; EDGE_STEPS + 1], c: f32) -> (usize, f32) {
    let j = t.partition_point(|&v| v <= c).clamp(1, EDGE_STEPS);
    let f = ((c - t[j - 1]) / (t[j] - t[j - 1]).max(f32::MIN_POSITIVE)).clamp(0.0, 1.0);
    (j, f)
}

#[inline]
fn lerp<T>(t: &[T; EDGE_STEPS + 1], j: usize, f: f32) -> T
where
    T: Copy
        + std::ops::Add<Output = T>
        + std::ops::Sub<Output = T>
        + std::ops::Mul<f32, Output = T>,
{
    t[j - 1] + (t[j] - t[j - 1]) * f
}

type HalfPlane = (
    [f32; EDGE_STEPS + 1],
    [Rgb; EDGE_STEPS + 1],
    [f32; EDGE_STEPS + 1],
    [f32; EDGE_STEPS + 1],
);

/// The half-plane shares of the window (weight φ) and of the softened
/// kernel (φ·Rd(√(r² + s2))) with the edge at δ = j·R/EDGE_STEPS, as
/// ½ + ∫₀^δ g dt / ∫ g dt (g the weight's integral along the line at
/// distance t from the centre; Simpson along the line, trapezoids across),
/// and the centroids' offsets ∫ t·g dt over the side, over its ∫ g dt.
fn half_plane(rd: &DiffusionReflectance, r2: f32, s2: f32) -> HalfPlane {
    let r = (r2 as f64).sqrt();
    let n = EDGE_STEPS * EDGE_FINE;
    // g(t) for t = i·R/n: [φ, φK per channel].
    let line = |t: f64| -> [f64; 4] {
        let m = 256;
        let y1 = (r * r - t * t).max(0.0).sqrt();
        let h = y1 / m as f64;
        let mut s = [0f64; 4];
        for i in 0..=m {
            let y = i as f64 * h;
            let c = simpson_weight(i, m);
            let u = t * t + y * y;
            let phi = window((u / r2 as f64) as f32) as f64;
            let k = rd.rd(u as f32 + s2);
            s[0] += c * phi;
            for (sc, kc) in s[1..].iter_mut().zip(k.to_array()) {
                *sc += c * phi * kc as f64;
            }
        }
        s.map(|v| 2.0 * v * h / 3.0)
    };
    let dt = r / n as f64;
    let g: Vec<[f64; 4]> = (0..=n).map(|i| line(i as f64 * dt)).collect();
    let mut cum = vec![[0f64; 4]; n + 1];
    // ∫₀^t s·g_φ(s) ds: the first moment of the window's weight.
    let mut mom = vec![0f64; n + 1];
    for i in 1..=n {
        for c in 0..4 {
            cum[i][c] = cum[i - 1][c] + 0.5 * (g[i - 1][c] + g[i][c]) * dt;
        }
        let (t0, t1) = ((i - 1) as f64 * dt, i as f64 * dt);
        mom[i] = mom[i - 1] + 0.5 * (t0 * g[i - 1][0] + t1 * g[i][0]) * dt;
    }
    // The whole disc is twice the half from the centre out.
    let half = cum[n];
    let share = |i: usize, c: usize| {
        if half[c] > 0.0 {
            (0.5 + 0.5 * cum[i][c] / half[c]) as f32
        } else {
            1.0
        }
    };
    // x < δ: moment −M(R) + M(δ) over weight H + C(δ); x > δ: M(R) − M(δ)
    // over H − C(δ).
    let offset = |m: f64, w: f64| if w > 0.0 { (m / w / r) as f32 } else { 0.0 };
    let mut phi = [0f32; EDGE_STEPS + 1];
    let mut k = [Rgb::ONE; EDGE_STEPS + 1];
    let mut off = [0f32; EDGE_STEPS + 1];
    let mut off_far = [0f32; EDGE_STEPS + 1];
    for j in 0..=EDGE_STEPS {
        let i = j * EDGE_FINE;
        phi[j] = share(i, 0);
        k[j] = Rgb::new(share(i, 1), share(i, 2), share(i, 3));
        let beyond = mom[n] - mom[i];
        off[j] = offset(beyond, half[0] + cum[i][0]);
        off_far[j] = offset(beyond, half[0] - cum[i][0]);
    }
    (phi, k, off, off_far)
}

/// The centred disc's shares of the window and of the softened kernel at
/// r² = j·R²/EDGE_STEPS: ∫₀^{u} w du / ∫₀^{R²} w du in u = r² (dA = π du),
/// by trapezoids over EDGE_FINE steps per entry.
fn disc(
    rd: &DiffusionReflectance,
    r2: f32,
    s2: f32,
) -> ([f32; EDGE_STEPS + 1], [Rgb; EDGE_STEPS + 1]) {
    let n = EDGE_STEPS * EDGE_FINE;
    let du = r2 as f64 / n as f64;
    let at = |i: usize| -> [f64; 4] {
        let u = i as f64 * du;
        let phi = window((u / r2 as f64) as f32) as f64;
        let k = rd.rd(u as f32 + s2);
        [phi, phi * k.x as f64, phi * k.y as f64, phi * k.z as f64]
    };
    let mut cum = vec![[0f64; 4]; n + 1];
    let mut prev = at(0);
    for i in 1..=n {
        let next = at(i);
        for c in 0..4 {
            cum[i][c] = cum[i - 1][c] + 0.5 * (prev[c] + next[c]) * du;
        }
        prev = next;
    }
    let all = cum[n];
    let share = |i: usize, c: usize| {
        if all[c] > 0.0 {
            (cum[i][c] / all[c]) as f32
        } else {
            1.0
        }
    };
    let mut phi = [0f32; EDGE_STEPS + 1];
    let mut k = [Rgb::ONE; EDGE_STEPS + 1];
    for j in 0..=EDGE_STEPS {
        let i = j * EDGE_FINE;
        phi[j] = share(i, 0);
        k[j] = Rgb::new(share(i, 1), share(i, 2), share(i, 3));
    }
    (phi, k)
}
