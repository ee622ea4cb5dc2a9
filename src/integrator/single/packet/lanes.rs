//! Lane helpers for the packet march: a vector per axis (`V3`), its
//! per-lane writable form (`A3`), bit masks and their lanes.

use glam::Vec3A;
use wide::bytemuck::cast;
use wide::{f32x8, i32x8};

use crate::math::Bounds3;

/// Rays per packet (AVX2's eight f32 lanes).
pub const LANES: usize = 8;
pub(super) type F = [f32; LANES];
pub(super) const Z: F = [0.0; LANES];

/// Lane bits of a mask, lowest first.
#[inline(always)]
pub(super) fn lanes(mask: f32x8) -> impl Iterator<Item = usize> {
    bits(mask.to_bitmask())
}

/// The set bits of `bits`, lowest first.
#[inline(always)]
pub(super) fn bits(mut bits: u32) -> impl Iterator<Item = usize> {
    std::iter::from_fn(move || {
        (bits != 0).then(|| {
            let l = bits.trailing_zeros() as usize;
            bits &= bits - 1;
            l
        })
    })
}

/// A vector per axis, one lane per ray.
#[derive(Clone, Copy)]
pub(super) struct V3 {
    pub(super) x: f32x8,
    pub(super) y: f32x8,
    pub(super) z: f32x8,
}

impl V3 {
    pub(super) const ZERO: V3 = V3 {
        x: f32x8::ZERO,
        y: f32x8::ZERO,
        z: f32x8::ZERO,
    };

    pub(super) fn from_lanes(v: &[Vec3A; LANES]) -> V3 {
        V3 {
            x: f32x8::from_array(v.map(|v| v.x)),
            y: f32x8::from_array(v.map(|v| v.y)),
            z: f32x8::from_array(v.map(|v| v.z)),
        }
    }

    pub(super) fn splat(v: Vec3A) -> V3 {
        V3 {
            x: f32x8::splat(v.x),
            y: f32x8::splat(v.y),
            z: f32x8::splat(v.z),
        }
    }

    /// `o + d·t` per lane (`Ray::at`).
    #[inline(always)]
    pub(super) fn at(&self, d: &V3, t: f32x8) -> V3 {
        V3 {
            x: self.x + d.x * t,
            y: self.y + d.y * t,
            z: self.z + d.z * t,
        }
    }

    /// `Bounds3::inside` in every lane (faces included).
    #[inline(always)]
    pub(super) fn inside(&self, b: &Bounds3) -> f32x8 {
        let (lo, hi) = (V3::splat(b.min), V3::splat(b.max));
        self.x.simd_ge(lo.x)
            & self.y.simd_ge(lo.y)
            & self.z.simd_ge(lo.z)
            & self.x.simd_le(hi.x)
            & self.y.simd_le(hi.y)
            & self.z.simd_le(hi.z)
    }

    /// glam's `dot`: (x·x' + y·y') + z·z'.
    #[inline(always)]
    pub(super) fn dot(&self, o: &V3) -> f32x8 {
        self.x * o.x + self.y * o.y + self.z * o.z
    }

    pub(super) fn lane(&self, l: usize) -> Vec3A {
        Vec3A::new(
            self.x.as_array()[l],
            self.y.as_array()[l],
            self.z.as_array()[l],
        )
    }
}

/// Lane arrays of a vector per axis, for per-lane writes.
#[derive(Clone, Copy, Default)]
pub(super) struct A3 {
    pub(super) x: F,
    pub(super) y: F,
    pub(super) z: F,
}

impl A3 {
    pub(super) fn set(&mut self, l: usize, v: Vec3A) {
        (self.x[l], self.y[l], self.z[l]) = (v.x, v.y, v.z);
    }

    pub(super) fn v(&self) -> V3 {
        V3 {
            x: f32x8::from_array(self.x),
            y: f32x8::from_array(self.y),
            z: f32x8::from_array(self.z),
        }
    }
}

/// A mask of the lanes whose bits are set.
#[inline(always)]
pub(super) fn mask(bits: u32) -> f32x8 {
    let lane = i32x8::from_array([1, 2, 4, 8, 16, 32, 64, 128]);
    cast::<i32x8, f32x8>((i32x8::splat(bits as i32) & lane).simd_eq(lane))
}
