//! The packet's per-channel quantities: `f32x8` (a depth per lane) for a
//! grey medium, `V3` (three) for a coloured one, with the scalar march's
//! `grey::Chan` operations in every lane, in its order.

use wide::f32x8;

use super::lanes::{bits, V3};
use crate::integrator::single::grey::{Chan, GreyScene};
use crate::math::exp_neg_x8;
use crate::Rgb;

/// `grey::Chan` eight lanes wide; `One` is a lane's value.
pub(super) trait Chan8: Copy {
    type One: Chan;
    const ZERO: Self;
    fn splat(c: Self::One) -> Self;
    /// σt and σs splat (`Chan::sigmas`).
    fn sigmas(g: &GreyScene) -> (Self, Self) {
        let (t, s) = Self::One::sigmas(g);
        (Self::splat(t), Self::splat(s))
    }
    /// `self · k` per channel (`Chan: Mul<f32>`, lane by lane).
    fn scale(self, k: f32x8) -> Self;
    /// `self · o` per channel.
    fn mul(self, o: Self) -> Self;
    fn add(self, o: Self) -> Self;
    fn select(m: f32x8, a: Self, b: Self) -> Self;
    fn lane(&self, l: usize) -> Self::One;
    /// `self` with lane `l` set to `f(l, lane l)` for each lane in `lanes`.
    fn map_lanes(self, lanes: u32, f: impl FnMut(usize, Self::One) -> Self::One) -> Self;
    /// The lanes with some channel ≠ 0 (`!Chan::is_zero`).
    fn nonzero(self) -> f32x8;
    /// e^x per channel, x ≤ 0 (`Chan::exp`, the same bits with FMA).
    fn exp(self) -> Self;
    fn neg(self) -> Self;
    /// `li` times this per channel (`Chan::times`).
    fn times(self, li: &V3) -> V3;
    /// The lanes where `Chan::below(depth, weight, rr_depth)`.
    fn below(self, weight: f32x8, rr_depth: f32x8, act: f32x8) -> f32x8;
}

impl Chan8 for f32x8 {
    type One = f32;
    const ZERO: f32x8 = f32x8::ZERO;
    #[inline(always)]
    fn splat(c: f32) -> f32x8 {
        f32x8::splat(c)
    }
    #[inline(always)]
    fn scale(self, k: f32x8) -> f32x8 {
        self * k
    }
    #[inline(always)]
    fn mul(self, o: f32x8) -> f32x8 {
        self * o
    }
    #[inline(always)]
    fn add(self, o: f32x8) -> f32x8 {
        self + o
    }
    #[inline(always)]
    fn select(m: f32x8, a: f32x8, b: f32x8) -> f32x8 {
        m.select(a, b)
    }
    #[inline(always)]
    fn lane(&self, l: usize) -> f32 {
        self.as_array()[l]
    }
    #[inline(always)]
    fn map_lanes(self, lanes: u32, mut f: impl FnMut(usize, f32) -> f32) -> f32x8 {
        let mut a = self.to_array();
        for l in bits(lanes) {
            a[l] = f(l, a[l]);
        }
        f32x8::from_array(a)
    }
    #[inline(always)]
    fn nonzero(self) -> f32x8 {
        self.simd_ne(f32x8::ZERO)
    }
    #[inline(always)]
    fn exp(self) -> f32x8 {
        exp_neg_x8(self)
    }
    #[inline(always)]
    fn neg(self) -> f32x8 {
        -self
    }
    #[inline(always)]
    fn times(self, li: &V3) -> V3 {
        V3 {
            x: li.x * self,
            y: li.y * self,
            z: li.z * self,
        }
    }
    #[inline(always)]
    fn below(self, _: f32x8, rr_depth: f32x8, act: f32x8) -> f32x8 {
        act & self.simd_gt(rr_depth)
    }
}

impl Chan8 for V3 {
    type One = Rgb;
    const ZERO: V3 = V3::ZERO;
    #[inline(always)]
    fn splat(c: Rgb) -> V3 {
        V3::splat(c)
    }
    #[inline(always)]
    fn scale(self, k: f32x8) -> V3 {
        V3 {
            x: self.x * k,
            y: self.y * k,
            z: self.z * k,
        }
    }
    #[inline(always)]
    fn mul(self, o: V3) -> V3 {
        V3 {
            x: self.x * o.x,
            y: self.y * o.y,
            z: self.z * o.z,
        }
    }
    #[inline(always)]
    fn add(self, o: V3) -> V3 {
        V3 {
            x: self.x + o.x,
            y: self.y + o.y,
            z: self.z + o.z,
        }
    }
    #[inline(always)]
    fn select(m: f32x8, a: V3, b: V3) -> V3 {
        V3 {
            x: m.select(a.x, b.x),
            y: m.select(a.y, b.y),
            z: m.select(a.z, b.z),
        }
    }
    #[inline(always)]
    fn lane(&self, l: usize) -> Rgb {
        V3::lane(self, l)
    }
    #[inline(always)]
    fn map_lanes(self, lanes: u32, mut f: impl FnMut(usize, Rgb) -> Rgb) -> V3 {
        let (mut x, mut y, mut z) = (self.x.to_array(), self.y.to_array(), self.z.to_array());
        for l in bits(lanes) {
            let v = f(l, Rgb::new(x[l], y[l], z[l]));
            (x[l], y[l], z[l]) = (v.x, v.y, v.z);
        }
        V3 {
            x: f32x8::from_array(x),
            y: f32x8::from_array(y),
            z: f32x8::from_array(z),
        }
    }
    #[inline(always)]
    fn nonzero(self) -> f32x8 {
        let z = f32x8::ZERO;
        !(self.x.simd_eq(z) & self.y.simd_eq(z) & self.z.simd_eq(z))
    }
    #[inline(always)]
    fn exp(self) -> V3 {
        V3 {
            x: exp_neg_x8(self.x),
            y: exp_neg_x8(self.y),
            z: exp_neg_x8(self.z),
        }
    }
    #[inline(always)]
    fn neg(self) -> V3 {
        V3 {
            x: -self.x,
            y: -self.y,
            z: -self.z,
        }
    }
    #[inline(always)]
    fn times(self, li: &V3) -> V3 {
        V3 {
            x: li.x * self.x,
            y: li.y * self.y,
            z: li.z * self.z,
        }
    }
    /// No channel's depth past `rr_depth`: not below (`Chan::below`'s
    /// first test, in every lane); past it, its luminance lane by lane.
    #[inline(always)]
    fn below(self, weight: f32x8, rr_depth: f32x8, act: f32x8) -> f32x8 {
        let deep = act & self.x.max(self.y).max(self.z).simd_gt(rr_depth);
        if deep.none() {
            return deep;
        }
        let (w, rd) = (weight.as_array(), rr_depth.as_array());
        let mut out = 0u32;
        for l in bits(deep.to_bitmask()) {
            out |= (Rgb::below(V3::lane(&self, l), w[l], rd[l]) as u32) << l;
        }
        super::lanes::mask(out)
    }
}
