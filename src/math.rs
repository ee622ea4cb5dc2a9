//! Rays, boxes and affine transforms in world or object space.

use glam::{Affine3A, Vec3A};

/// A ray `o + t·d`; `d` need not be normalised (object-space rays keep the
/// world ray's parametrisation, as pbrt's transformed rays do).
#[derive(Clone, Copy, Debug)]
pub struct Ray {
    pub o: Vec3A,
    pub d: Vec3A,
}

impl Ray {
    #[inline]
    pub fn new(o: Vec3A, d: Vec3A) -> Self {
        Ray { o, d }
    }

    #[inline]
    pub fn at(&self, t: f32) -> Vec3A {
        self.o + self.d * t
    }

    #[inline]
    pub fn transformed(&self, m: &Affine3A) -> Ray {
        Ray {
            o: m.transform_point3a(self.o),
            d: m.transform_vector3a(self.d),
        }
    }
}

/// Axis-aligned box, inclusive of its faces.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounds3 {
    pub min: Vec3A,
    pub max: Vec3A,
}

impl Bounds3 {
    pub const EMPTY: Bounds3 = Bounds3 {
        min: Vec3A::splat(f32::INFINITY),
        max: Vec3A::splat(f32::NEG_INFINITY),
    };

    pub fn new(min: Vec3A, max: Vec3A) -> Self {
        Bounds3 { min, max }
    }

    #[inline]
    pub fn inside(&self, p: Vec3A) -> bool {
        p.cmpge(self.min).all() && p.cmple(self.max).all()
    }

    pub fn is_empty(&self) -> bool {
        self.min.cmpgt(self.max).any()
    }

    pub fn union_point(&self, p: Vec3A) -> Bounds3 {
        Bounds3::new(self.min.min(p), self.max.max(p))
    }

    pub fn union(&self, b: &Bounds3) -> Bounds3 {
        Bounds3::new(self.min.min(b.min), self.max.max(b.max))
    }

    pub fn diagonal(&self) -> Vec3A {
        self.max - self.min
    }

    pub fn center(&self) -> Vec3A {
        (self.min + self.max) * 0.5
    }

    /// The eight corners (bit 0 of the index picks max x, bit 1 y, bit 2 z).
    pub fn corners(&self) -> [Vec3A; 8] {
        std::array::from_fn(|i| {
            Vec3A::new(
                if i & 1 == 0 { self.min.x } else { self.max.x },
                if i & 2 == 0 { self.min.y } else { self.max.y },
                if i & 4 == 0 { self.min.z } else { self.max.z },
            )
        })
    }

    /// World bounds of this box under `m` (the box of its eight corners).
    pub fn transformed(&self, m: &Affine3A) -> Bounds3 {
        let mut b = Bounds3::EMPTY;
        for c in self.corners() {
            b = b.union_point(m.transform_point3a(c));
        }
        b
    }

    /// Slab test: the parametric range `[t0, t1]` of `ray` inside the box,
    /// clipped to `[tmin, tmax]` (pbrt's BBox::IntersectP); `None` for an
    /// empty box, whose ±∞ faces would otherwise bound nothing.
    #[inline]
    pub fn intersect(&self, ray: &Ray, tmin: f32, tmax: f32) -> Option<(f32, f32)> {
        let inv = ray.d.recip();
        let ta = (self.min - ray.o) * inv;
        let tb = (self.max - ray.o) * inv;
        // 0·∞ (a ray lying in a face plane, parallel to it) is NaN: that axis
        // does not bound the ray (SIMD min/max would keep the NaN, or an ∞).
        let nan = ta.is_nan_mask() | tb.is_nan_mask();
        let t_near = Vec3A::select(nan, Vec3A::NEG_INFINITY, ta.min(tb));
        let t_far = Vec3A::select(nan, Vec3A::INFINITY, ta.max(tb));
        let t0 = tmin.max(t_near.max_element());
        let t1 = tmax.min(t_far.min_element());
        if t0 <= t1 && !self.is_empty() {
            Some((t0, t1))
        } else {
            None
        }
    }
}

/// Composite Simpson's weight of node `i` of `n` (even) intervals: 1, 4,
/// 2, 4, …, 4, 1; the sum of weight × f times h/3 is the integral.
#[inline]
pub fn simpson_weight(i: usize, n: usize) -> f64 {
    if i == 0 || i == n {
        1.0
    } else if i % 2 == 1 {
        4.0
    } else {
        2.0
    }
}

/// Relative luminance of linear Rec.709 RGB (pbrt-v2's Spectrum::y()).
#[inline]
pub fn luminance(c: Vec3A) -> f32 {
    0.212671 * c.x + 0.715160 * c.y + 0.072169 * c.z
}

/// `exp` per channel; grey input (equal channels: a grey medium's τ, or 0)
/// takes one `exp`, with the same bits as three.
#[inline]
pub fn exp3(v: Vec3A) -> Vec3A {
    if v.x == v.y && v.y == v.z {
        return Vec3A::splat(v.x.exp());
    }
    Vec3A::new(v.x.exp(), v.y.exp(), v.z.exp())
}

/// e^x for x ≤ 0 (a transmittance e^(−τ)), inlined: the march's one exp
/// per step, where libm's `expf` call cost ~10 % of a cloud's render with
/// the spills of every live vector register around it (SysV saves none).
/// Cody–Waite reduction x = n·ln 2 + r, |r| ≤ ½ ln 2, and Cephes' `expf`
/// polynomial for e^r (Moshier 1992); 2ⁿ by its exponent bits. Relative
/// error ≤ 2·10⁻⁷ (tests); 0 below −87.3 (e^x ≈ 2⁻¹²⁶ there, the least
/// normal f32); libm's `exp` for x > 0 and NaN.
#[inline(always)]
pub fn exp_neg(x: f32) -> f32 {
    if !(x <= 0.0) {
        // Positive or NaN (no march takes these): libm's.
        return x.exp();
    }
    if x < EXP_MIN {
        return 0.0;
    }
    exp_neg_core(x)
}

/// `exp_neg`'s constants: ln 2 = C1 − C2 with C1 = 355/512 (0.693_359_4
/// is its f32), so n·C1 is exact and r keeps its low bits; Cephes' `expf`
/// polynomial for e^r, highest power first; the range's low end.
const LN2_C1: f32 = 0.693_359_4;
const LN2_C2: f32 = 2.121_944_4e-4;
const EXP_P: [f32; 6] = [
    1.987_569_2e-4,
    1.398_2e-3,
    8.333_452e-3,
    4.166_579_6e-2,
    0.166_666_65,
    0.5,
];
const EXP_MIN: f32 = -87.3;

/// `exp_neg` in every lane of `x`, branch-free: the same bits as
/// `exp_neg` lane by lane where `mul_add` fuses (FMA builds; tests).
#[inline(always)]
pub fn exp_neg_x8(x: wide::f32x8) -> wide::f32x8 {
    use wide::{f32x8, i32x8, u32x8};
    // NaN and x > 0 reach the core as finite values in range.
    let v = x.max(f32x8::splat(EXP_MIN)).min(f32x8::ZERO);
    let n = (v * f32x8::splat(std::f32::consts::LOG2_E) + f32x8::splat(0.5)).floor();
    let r = n.mul_add(f32x8::splat(LN2_C2), n.mul_add(f32x8::splat(-LN2_C1), v));
    let p = EXP_P[1..].iter().fold(f32x8::splat(EXP_P[0]), |p, c| {
        p.mul_add(r, f32x8::splat(*c))
    });
    let er = p.mul_add(r * r, r) + f32x8::ONE;
    let bits: u32x8 = wide::bytemuck::cast((n.fast_trunc_int() + i32x8::splat(127)) << 23_i32);
    let e = x
        .simd_lt(f32x8::splat(EXP_MIN))
        .select(f32x8::ZERO, er * f32x8::from_bits(bits));
    // Positive or NaN lanes (no march makes these): libm's.
    let odd = !x.simd_le(f32x8::ZERO);
    if odd.any() {
        let (mut a, xs, o) = (e.to_array(), x.to_array(), odd.to_bitmask());
        for (l, v) in a.iter_mut().enumerate() {
            if o >> l & 1 != 0 {
                *v = xs[l].exp();
            }
        }
        return f32x8::from_array(a);
    }
    e
}

/// `exp_neg`'s body for −87.3 ≤ x ≤ 0.
#[inline(always)]
fn exp_neg_core(x: f32) -> f32 {
    let n = (x * std::f32::consts::LOG2_E + 0.5).floor();
    let r = n.mul_add(LN2_C2, n.mul_add(-LN2_C1, x));
    let p = EXP_P[1..].iter().fold(EXP_P[0], |p, c| p.mul_add(r, *c));
    let er = p.mul_add(r * r, r) + 1.0;
    er * f32::from_bits(((n as i32 + 127) << 23) as u32)
}

/// ⌊v⌋ as floats and as integers, for trilinear lookups whose callers
/// have checked |v| < 2³¹. On SSE4.1 one `roundps` and one `cvttps2dq`
/// (glam's portable floor and Rust's saturating casts cost ~30 more
/// instructions per lookup); elsewhere glam's floor and plain casts.
#[inline(always)]
pub fn floor_i(v: Vec3A) -> (Vec3A, [i32; 3]) {
    #[cfg(all(target_arch = "x86_64", target_feature = "sse4.1"))]
    {
        use std::arch::x86_64::{_mm_cvttps_epi32, _mm_floor_ps};
        // SAFETY: sse4.1 is enabled for the whole build (cfg above); the
        // transmute is __m128i → [i32; 4], same size, any bits valid.
        let (f, i): (_, [i32; 4]) = unsafe {
            let f = _mm_floor_ps(v.into());
            (
                f,
                std::mem::transmute::<std::arch::x86_64::__m128i, [i32; 4]>(_mm_cvttps_epi32(f)),
            )
        };
        (Vec3A::from(f), [i[0], i[1], i[2]])
    }
    #[cfg(not(all(target_arch = "x86_64", target_feature = "sse4.1")))]
    {
        let f = v.floor();
        (f, [f.x as i32, f.y as i32, f.z as i32])
    }
}

/// Shirley & Chiu's concentric map of `u`, `v` ∈ [0, 1)² onto the unit disk
/// (docs/references.md#papers, "A low distortion map between disk and
/// square"): uniform in area, and strata stay compact (a lens sample).
#[inline]
pub fn concentric_disk(u: f32, v: f32) -> [f32; 2] {
    let (a, b) = (2.0 * u - 1.0, 2.0 * v - 1.0);
    if a == 0.0 && b == 0.0 {
        return [0.0, 0.0];
    }
    let (r, phi) = if a.abs() > b.abs() {
        (a, std::f32::consts::FRAC_PI_4 * (b / a))
    } else {
        (
            b,
            std::f32::consts::FRAC_PI_2 - std::f32::consts::FRAC_PI_4 * (a / b),
        )
    };
    [r * phi.cos(), r * phi.sin()]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An empty box is met by no ray; a flat one (a face) by those through it.
    #[test]
    fn slab_test_misses_the_empty_box() {
        let r = Ray::new(Vec3A::new(-2.0, 0.25, 0.5), Vec3A::X);
        assert_eq!(Bounds3::EMPTY.intersect(&r, 0.0, f32::INFINITY), None);
        let unit = Bounds3::new(Vec3A::ZERO, Vec3A::ONE);
        assert_eq!(unit.intersect(&r, 0.0, f32::INFINITY), Some((2.0, 3.0)));
        let flat = Bounds3::new(Vec3A::new(0.0, 0.0, 0.5), Vec3A::new(1.0, 1.0, 0.5));
        assert_eq!(flat.intersect(&r, 0.0, f32::INFINITY), Some((2.0, 3.0)));
    }

    /// `exp_neg` against f64's exp over [−87.3, 0] (every 2⁻¹⁴ near 0,
    /// then sweeps), its ends and its fallbacks.
    #[test]
    fn exp_neg_matches_exp() {
        let mut worst = 0.0f64;
        let mut check = |x: f32| {
            let want = (x as f64).exp();
            let got = exp_neg(x) as f64;
            let e = ((got - want) / want).abs();
            assert!(e <= 2e-7, "exp_neg({x}) = {got}, want {want} (rel {e:e})");
            worst = worst.max(e);
        };
        for i in 0..=(1 << 16) {
            check(-(i as f32) / 16384.0);
        }
        for i in 0..=2_000_000 {
            check(-87.29 * i as f32 / 2_000_000.0);
        }
        check(-0.0);
        check(-f32::MIN_POSITIVE);
        assert!(worst > 1e-9, "worst {worst:e}: the sweep compared nothing");
        assert_eq!(exp_neg(0.0), 1.0);
        assert_eq!(exp_neg(-90.0), 0.0);
        assert_eq!(exp_neg(f32::NEG_INFINITY), 0.0);
        assert!(exp_neg(f32::NAN).is_nan());
        assert_eq!(exp_neg(1.5), 1.5f32.exp());
    }

    /// `exp_neg_x8` gives `exp_neg`'s bits in every lane, ends included
    /// (with FMA; within 1 ulp-ish elsewhere, where `mul_add` may not fuse).
    #[test]
    fn exp_neg_x8_matches_exp_neg() {
        let mut xs: Vec<f32> = (0..=40_000).map(|i| -90.0 * i as f32 / 40_000.0).collect();
        xs.extend([
            -0.0,
            -87.3,
            -87.299_99,
            -87.300_01,
            f32::NEG_INFINITY,
            f32::NAN,
            1.5,
            f32::INFINITY,
        ]);
        for chunk in xs.chunks(8) {
            let mut x = [-1.0f32; 8];
            x[..chunk.len()].copy_from_slice(chunk);
            let got = exp_neg_x8(wide::f32x8::from_array(x)).to_array();
            for (v, got) in x.iter().zip(got) {
                let want = exp_neg(*v);
                let same = if cfg!(target_feature = "fma") {
                    got.to_bits() == want.to_bits()
                } else {
                    (got - want).abs() <= 1e-6 * want
                };
                assert!(
                    same || (got.is_nan() && want.is_nan()),
                    "exp_neg_x8({v}) = {got}, exp_neg gives {want}"
                );
            }
        }
    }

    /// `floor_i` agrees with glam's floor and a plain cast, at integers,
    /// just below them and on both sides of zero.
    #[test]
    fn floor_i_matches_floor() {
        for x in [
            -3.0f32,
            -2.5,
            -1.0,
            -0.999_999_9,
            -0.0,
            0.0,
            0.25,
            0.999_999_9,
            1.0,
            63.5,
            1.0e6 + 0.5,
        ] {
            let v = Vec3A::new(x, -x, x * 0.5);
            let (f, i) = floor_i(v);
            assert_eq!(f, v.floor(), "{v}");
            assert_eq!(i, [f.x as i32, f.y as i32, f.z as i32], "{v}");
        }
    }

    /// A ray in a face plane, parallel to it, is inside along that axis:
    /// the range comes from the other axes, finite (was ∞ through a NaN).
    #[test]
    fn ray_in_a_face_plane_is_clipped_by_the_other_axes() {
        let b = Bounds3::new(Vec3A::ZERO, Vec3A::new(6.0, 0.1, 6.0));
        for o in [Vec3A::new(5.9, 0.0, 6.0), Vec3A::new(0.0, 0.0, 0.0)] {
            let r = Ray::new(o, Vec3A::Y);
            let (t0, t1) = b.intersect(&r, 0.0, f32::INFINITY).unwrap();
            assert_eq!((t0, t1), (0.0, 0.1), "{o}");
        }
        let r = Ray::new(Vec3A::new(7.0, 0.0, 6.0), Vec3A::Y);
        assert!(b.intersect(&r, 0.0, f32::INFINITY).is_none());
    }
}
