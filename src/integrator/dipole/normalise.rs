//! Near-field estimator of Mo (docs/dev/conventions.md#hierarchical-evaluation).
//!
//! Mo(p) = Σ Rd(rᵢ)·Eᵢ·Aᵢ is a quadrature of ∫ Rd·E dA over random sample
//! positions (Jensen & Buhler 2002). Where the spacing d is not small
//! against the width of Rd (wax on square metres: d ≫ the mean free path)
//! the weights Σ Rd(rᵢ)·Aᵢ alone scatter by 10–50 % around their integral,
//! and that scatter is the grain of the subsurface layer. So the samples
//! within a window of radius R (the kernel's reach, `NEAR_SPACINGS` to
//! `FAR_SPACINGS` spacings; φ flat over the inner half, smoothstep to 0 at
//! R) enter Mo as
//!
//!   Mo = Σ (1 − φᵢ)·wᵢEᵢ + T·c·a,
//!
//! T the window's planar integral of the kernel, a the irradiance at p
//! and c the window's covered fraction:
//! - a is a ratio estimator with a regression correction (Cochran 1977,
//!   ch. 6 and 7; docs/references.md): the kernel-weighted mean Ē = Σ vE/Σ v
//!   (vᵢ = φᵢwᵢ) less b·ū, ū the kernel-weighted mean offset from p in the
//!   tangent plane (0 for an even sampling) and b the gradient of E from a
//!   least-squares plane through the window's samples weighted by φᵢAᵢ
//!   (broad weights, so b is well posed even where one sample carries the
//!   kernel). Exact for E linear on a plane; as samples get dense, ū → 0
//!   and Σ v → T, so Mo tends to Jensen & Buhler's sum.
//! - c is the share of T over the surface that is there. The samples give
//!   the window's covered fraction c_φ = Σ φᵢAᵢ / ∫φ dA, a smooth sum (the
//!   kernel-weighted Σ vᵢ/T would be the grain again); it is read as a
//!   straight edge at the distance δ where a half-plane covers c_φ of the
//!   window, and c is the kernel's share of that half-plane, c_K(δ) (both
//!   tabulated once per group). So c = ½ on the straight edge of an open
//!   mesh or at the rim of a thin sheet (whose back is gated out below),
//!   where the window would otherwise be filled in (the near field 2× too
//!   bright), the edge's brightening follows the kernel's width rather than
//!   the window's, and in the interior, where c_φ's sampling noise (the
//!   Voronoi areas' Monte Carlo estimate, ~1 % over a window) reads as an
//!   edge near R, the kernel has nothing left there: c = 1 without grain.
//!   c_K's kernel is softened by `coverage::EDGE_BLUR`·R, as c_φ places the edge
//!   no better than that.
//!   Below ½ (a corner, a strip narrower than the window) the same table
//!   is read mirrored, c = 1 − c_K(δ) at c_φ(δ) = 1 − c_φ. Where the
//!   covered area is centred on p instead (a window wider than a small
//!   object, which holds its near side all round p), c is read towards
//!   the kernel's share of a centred disc, by the covered area's centroid
//!   (`coverage`).
//!
//! The far field (the object's extent and curvature: small objects whose
//! extent is below the diffusion length keep their lower Mo) stays the
//! plain sum. Samples facing away from p (normals more than 90° apart,
//! gone by 120°: the far side of a sheet thinner than the window) are left
//! out of the window and summed plainly, so light through a thin sheet is
//! kept.

mod coverage;

use crate::bssrdf::DiffusionReflectance;
use crate::Rgb;
use coverage::Coverage;
use glam::Vec3A;

/// Least window radius in sample spacings √(mean area): measured by
/// `cargo bench --bench prepass_noise` (benches/README.md).
pub const NEAR_SPACINGS: f32 = 8.0;
/// The window widens to the kernel's reach (`DiffusionReflectance::reach`:
/// where all but `REACH_TAIL` of it lies within), up to `FAR_SPACINGS`:
/// a window narrower than the kernel leaves its tail to the grainy plain
/// sum as the samples get dense, and one much wider than the spacing
/// fits E's plane over too wide a patch (benches/README.md#level-sets-nanovdb-the-subsurface-pre-pass).
pub const REACH_TAIL: f32 = 0.01;
pub const FAR_SPACINGS: f32 = 16.0;
/// φ = 1 for r² ≤ FLAT·R²: the kernel's core is wholly in the ratio.
const FLAT: f32 = 0.25;
/// ∫₀¹ φ du for the flat top and smoothstep shoulder (u = r²/R²).
const WINDOW_MEAN: f32 = (1.0 + FLAT) * 0.5;
/// Ridge on the gradient fit, in R²: keeps b finite where the window holds
/// one sample or a line of them (b then tends to 0: the ratio estimate).
const RIDGE: f32 = 1e-4;
/// Simpson intervals for the window's shoulder integral (once per group).
const INTERVALS: usize = 512;

/// The window at u = r²/R²: 1 on the flat top, smoothstep down to 0 at 1.
#[inline]
fn window(u: f32) -> f32 {
    if u <= FLAT {
        1.0
    } else if u >= 1.0 {
        0.0
    } else {
        let t = (u - FLAT) / (1.0 - FLAT);
        1.0 - t * t * (3.0 - 2.0 * t)
    }
}

/// The near-field window of one group's octree.
#[derive(Clone, Copy, Debug)]
pub struct NearField {
    /// Squared window radius R².
    r2: f32,
    /// T = ∫ K(r)·φ(r) dA over the plane, K the softened kernel at the
    /// mean sample area (`IrradianceOctree::soften`).
    total: Rgb,
    /// ∫ φ dA over the plane.
    area: f32,
    /// The covered share c's tables (`coverage`).
    cover: Coverage,
}

impl NearField {
    /// The window for samples of `mean_area` softened by s² = A/π with
    /// flux scale `norm`: the kernel's reach, kept between `spacings` and
    /// `FAR_SPACINGS` (at least `spacings`) spacings √`mean_area` (None
    /// without area or window: nothing to normalise by).
    pub fn new(
        rd: &DiffusionReflectance,
        mean_area: f32,
        norm: Rgb,
        spacings: f32,
    ) -> Option<Self> {
        let d = mean_area.max(0.0).sqrt();
        let (lo, hi) = (spacings * d, spacings.max(FAR_SPACINGS) * d);
        if !(lo > 0.0 && hi.is_finite()) {
            return None;
        }
        let s2 = mean_area * std::f32::consts::FRAC_1_PI;
        let r = rd.reach(REACH_TAIL, s2, hi).max(lo);
        let r2 = r * r;
        // The flat top in closed form (`rd_beyond`), where the softened
        // kernel peaks; the smooth shoulder by Simpson in u = r²:
        // ∫ K·φ·2πr dr = π ∫ K(√u)·φ du.
        let top = rd.rd_beyond(s2) - rd.rd_beyond(s2 + FLAT * r2);
        let (u0, u1) = (FLAT as f64 * r2 as f64, r2 as f64);
        let h = (u1 - u0) / INTERVALS as f64;
        let mut sum = [0f64; 3];
        for i in 0..=INTERVALS {
            let u = u0 + i as f64 * h;
            let c = crate::math::simpson_weight(i, INTERVALS);
            let phi = window((u / r2 as f64) as f32) as f64;
            let k = rd.rd(u as f32 + s2);
            for (s, kc) in sum.iter_mut().zip(k.to_array()) {
                *s += c * phi * kc as f64;
            }
        }
        let shoulder = sum.map(|s| (s * h / 3.0 * std::f64::consts::PI) as f32);
        Some(NearField {
            r2,
            total: (top + Vec3A::from_array(shoulder)) * norm,
            area: std::f32::consts::PI * r2 * WINDOW_MEAN,
            cover: Coverage::new(rd, r2, s2),
        })
    }

    /// c from the window's covered fraction `c_phi` and its centroid
    /// `off` window radii off the centre (`coverage`).
    #[inline]
    pub fn coverage(&self, c_phi: f32, off: f32) -> Rgb {
        self.cover.share(c_phi, off)
    }

    /// T, the window's share of the kernel.
    pub fn total(&self) -> Rgb {
        self.total
    }

    /// The window radius R.
    pub fn radius(&self) -> f32 {
        self.r2.sqrt()
    }

    /// φ(r²) times the facing gate: 1 for normals up to 90° apart, falling
    /// to 0 at 120° (the back of a thin sheet).
    #[inline]
    fn weight(&self, r2: f32, cos: f32) -> f32 {
        if r2 >= self.r2 {
            return 0.0;
        }
        window(r2 / self.r2) * (2.0 * cos + 1.0).clamp(0.0, 1.0)
    }
}

/// One term of Mo: a sample or a cluster standing in for its samples.
#[derive(Clone, Copy, Debug)]
pub struct Term {
    /// Offset of the term from the query point.
    pub d: Vec3A,
    /// Kernel value Rd(…).
    pub k: Rgb,
    /// Weighted flux w·E and weight w (the flux with E = 1).
    pub flux: Rgb,
    pub weight: Rgb,
    /// Irradiance and area.
    pub e: Rgb,
    pub area: f32,
    /// Cosine between the term's normal and the query's.
    pub cos: f32,
}

/// Running sums of one Mo query.
#[derive(Clone, Copy, Debug)]
pub struct Sums {
    /// Tangent frame at the query.
    t: [Vec3A; 2],
    /// Σ (1 − φ)·k·flux: the plain part (everything, without a window).
    far: Rgb,
    /// Σ φ·k·flux, Σ v (v = φ·k·weight) and Σ v·u per tangent axis.
    near_e: Rgb,
    near_1: Rgb,
    near_u: [Rgb; 2],
    /// Broad moments with weights φ·A: Σ 1, Σ u, Σ uuᵀ (xx, xy, yy),
    /// Σ E, Σ E·u.
    m0: f32,
    m1: [f32; 2],
    m2: [f32; 3],
    me: Rgb,
    meu: [Rgb; 2],
    /// Range of E over the window (a is kept inside it).
    lo: Rgb,
    hi: Rgb,
}

impl Sums {
    /// Empty sums for a query whose surface normal is `n`.
    pub fn new(n: Vec3A) -> Self {
        let n = n.try_normalize().unwrap_or(Vec3A::Z);
        let a = if n.x.abs() < 0.9 { Vec3A::X } else { Vec3A::Y };
        let t0 = n.cross(a).normalize();
        Sums {
            t: [t0, n.cross(t0)],
            far: Rgb::ZERO,
            near_e: Rgb::ZERO,
            near_1: Rgb::ZERO,
            near_u: [Rgb::ZERO; 2],
            m0: 0.0,
            m1: [0.0; 2],
            m2: [0.0; 3],
            me: Rgb::ZERO,
            meu: [Rgb::ZERO; 2],
            lo: Rgb::splat(f32::INFINITY),
            hi: Rgb::ZERO,
        }
    }

    /// Adds one term.
    #[inline]
    pub fn add(&mut self, near: Option<&NearField>, t: Term) {
        let e = t.k * t.flux;
        let phi = near.map_or(0.0, |nf| nf.weight(t.d.length_squared(), t.cos));
        if phi <= 0.0 {
            self.far += e;
            return;
        }
        self.far += (1.0 - phi) * e;
        self.near_e += phi * e;
        let v = phi * (t.k * t.weight);
        self.near_1 += v;
        let u = [t.d.dot(self.t[0]), t.d.dot(self.t[1])];
        self.near_u[0] += v * u[0];
        self.near_u[1] += v * u[1];
        let a = phi * t.area.max(0.0);
        self.m0 += a;
        self.m1[0] += a * u[0];
        self.m1[1] += a * u[1];
        self.m2[0] += a * u[0] * u[0];
        self.m2[1] += a * u[0] * u[1];
        self.m2[2] += a * u[1] * u[1];
        self.me += a * t.e;
        self.meu[0] += (a * u[0]) * t.e;
        self.meu[1] += (a * u[1]) * t.e;
        self.lo = self.lo.min(t.e);
        self.hi = self.hi.max(t.e);
    }

    /// Mo = Σ (1 − φ)·wE + T·c·a (module docs); the plain sum without a
    /// window or where nothing of the window has weight.
    #[inline]
    pub fn finish(&self, near: Option<&NearField>) -> Rgb {
        let plain = self.far + self.near_e;
        let Some(nf) = near else {
            return plain;
        };
        if !(self.m0 > 0.0) {
            return plain;
        }
        let inv = 1.0 / self.m0;
        let ub = [self.m1[0] * inv, self.m1[1] * inv];
        let ridge = RIDGE * nf.r2;
        let c00 = self.m2[0] * inv - ub[0] * ub[0] + ridge;
        let c01 = self.m2[1] * inv - ub[0] * ub[1];
        let c11 = self.m2[2] * inv - ub[1] * ub[1] + ridge;
        let det = c00 * c11 - c01 * c01;
        let eb = self.me * inv;
        let cov0 = self.meu[0] * inv - eb * ub[0];
        let cov1 = self.meu[1] * inv - eb * ub[1];
        let b0 = (c11 * cov0 - c01 * cov1) / det;
        let b1 = (c00 * cov1 - c01 * cov0) / det;
        let has = self.near_1.cmpgt(Vec3A::ZERO);
        let n1 = Vec3A::select(has, self.near_1, Vec3A::ONE);
        let ev = self.near_e / n1;
        let a = (ev - b0 * (self.near_u[0] / n1) - b1 * (self.near_u[1] / n1))
            .clamp(self.lo.min(self.hi), self.hi);
        let off = (ub[0] * ub[0] + ub[1] * ub[1]).sqrt() / nf.radius();
        let c = nf.coverage(self.m0 / nf.area, off);
        let mo = self.far + nf.total * c * a;
        if det > 0.0 && mo.is_finite() {
            Vec3A::select(has, mo, plain)
        } else {
            plain
        }
    }
}

#[cfg(test)]
#[path = "normalise_tests.rs"]
mod tests;
