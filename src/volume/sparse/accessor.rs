//! A value accessor for trilinear lookups near each other (a march along a
//! line): it keeps the bricks its last lookups read, as OpenVDB's
//! `ValueAccessor` keeps the node path of its last access (Museth 2013,
//! "VDB", docs/references.md#papers). Same values as
//! `SparseGrid::sample_index`, bit for bit; only the tree descents go.

use glam::Vec3A;

use super::storage::{across, Slab, Storage};
use super::{in_guard, leaf_offset, trilinear, SparseGrid};

/// Trilinear lookups in one grid through the last bricks they read: one
/// per parity of the brick coordinate (x & 1, y & 1, z & 1), so the up to
/// eight bricks of one cell never evict each other, and a line passing
/// into the next brick keeps the ones it still reads.
pub struct Accessor<'a> {
    s: &'a Storage<f32>,
    /// Entry `e`'s brick coordinate (parity `e`), and the brick.
    tags: [[i32; 3]; 8],
    slabs: [Slab<'a, f32>; 8],
}

/// The entry of brick `b`: its coordinates' parities.
#[inline(always)]
fn entry(b: [i32; 3]) -> usize {
    (b[0] & 1 | (b[1] & 1) << 1 | (b[2] & 1) << 2) as usize
}

impl SparseGrid {
    /// An accessor for lookups in this grid (`Accessor`).
    pub fn accessor(&self) -> Accessor<'_> {
        Accessor {
            s: &self.s,
            // Never a lookup's brick (|index| < 1e9 there): nothing held.
            tags: [[i32::MIN; 3]; 8],
            slabs: [Slab::background(); 8],
        }
    }
}

impl<'a> Accessor<'a> {
    /// `SparseGrid::sample_index` at `p` (index space).
    #[inline(always)]
    pub fn sample_index(&mut self, p: Vec3A) -> f32 {
        if !in_guard(p) {
            return 0.0;
        }
        self.sample_within(p)
    }

    /// `sample_index` at a `p` known to pass its guard (finite, every
    /// coordinate within ±1e9: a point inside a box that is), without it.
    #[inline(always)]
    pub fn sample_within(&mut self, p: Vec3A) -> f32 {
        debug_assert!(in_guard(p), "{p}");
        let (f, [x, y, z]) = crate::math::floor_i(p);
        let cross = ((x & 7) == 7) as usize
            | (((y & 7) == 7) as usize) << 1
            | (((z & 7) == 7) as usize) << 2;
        let c = if cross == 0 {
            let s = self.slab([x >> 3, y >> 3, z >> 3]);
            // A constant brick holds all eight: its value, as `corners` gives.
            if s.mask == 0 {
                return s.v[0];
            }
            let o = leaf_offset(x, y, z);
            let v = &s.v[o..o + 74];
            [v[0], v[64], v[8], v[72], v[1], v[65], v[9], v[73]]
        } else {
            self.across(x, y, z, cross)
        };
        trilinear(&c, p - f)
    }

    /// Brick `b`, found in the tree unless held.
    #[inline(always)]
    fn slab(&mut self, b: [i32; 3]) -> Slab<'a, f32> {
        let e = entry(b);
        if self.tags[e] != b {
            self.fill(e, b);
        }
        self.slabs[e]
    }

    /// Entry `e` becomes brick `b` (out of line: once per brick entered).
    #[inline(never)]
    fn fill(&mut self, e: usize, b: [i32; 3]) {
        self.tags[e] = b;
        self.slabs[e] = self.s.slab(b[0], b[1], b[2]);
    }

    /// The corners of cell (x, y, z) where they cross the brick faces
    /// `cross` (`storage::across`), from the held bricks; out of line.
    #[inline(never)]
    fn across(&mut self, x: i32, y: i32, z: i32, cross: usize) -> [f32; 8] {
        across(x, y, z, cross, |b| self.slab(b))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::volume::sparse::SparseGridBuilder;
    use glam::Affine3A;

    /// A grid with leaves, an 8³ tile and (`far`) a 128³ one, and empty
    /// space between; with the far tile its bricks are hashed, without it
    /// indexed flat.
    fn mixed_grid(far: bool) -> SparseGrid {
        let mut b = SparseGridBuilder::new();
        let mut h = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = || {
            h ^= h << 13;
            h ^= h >> 7;
            h ^= h << 17;
            h
        };
        // Leaves with random values in a 3×3×2 block of bricks, a gap.
        for _ in 0..6000 {
            let r = next();
            let ijk = [
                (r % 24) as i32 - 8,
                (r >> 8) as i32 % 24 - 8,
                (r >> 16) as i32 % 16,
            ];
            b.set(ijk, (r >> 32) as f32 / u32::MAX as f32);
        }
        b.add_tile([16, 0, 0], 3, 0.75).unwrap();
        if far {
            b.add_tile([128, 0, 0], 7, 0.25).unwrap();
        }
        b.build(Affine3A::IDENTITY)
    }

    #[test]
    fn accessor_reads_what_sample_index_reads_across_leaves_tiles_and_gaps() {
        for far in [false, true] {
            let g = mixed_grid(far);
            assert_eq!(g.tiles().iter().any(|t| t.log2 == 7), far);
            assert_eq!(g.s.index.is_empty(), far, "hashed only with the far tile");
            same_as_sample_index(&g);
        }
    }

    /// `sample_index` from the eight corners' `voxel`s, one brick lookup
    /// each (no gather): lerps of equal values give the value itself.
    fn voxelwise(g: &SparseGrid, p: Vec3A) -> f32 {
        if !in_guard(p) {
            return 0.0;
        }
        let (f, [x, y, z]) = crate::math::floor_i(p);
        let c = std::array::from_fn(|n| {
            g.voxel(
                x + (n & 1) as i32,
                y + (n >> 1 & 1) as i32,
                z + (n >> 2) as i32,
            )
        });
        trilinear(&c, p - f)
    }

    fn same_as_sample_index(g: &SparseGrid) {
        let (mut acc, mut within) = (g.accessor(), g.accessor());
        let mut h = 0x2545_f491_4f6c_dd1du64;
        let mut unit = || {
            h ^= h << 13;
            h ^= h >> 7;
            h ^= h << 17;
            (h >> 40) as f32 / (1u64 << 24) as f32
        };
        // Lines through the leaves, the tiles, their faces and empty
        // space, at steps from a tenth of a voxel to one and a half, with
        // jumps back (a new line) in between.
        let mut n = 0;
        for line in 0..400 {
            let o = Vec3A::new(
                -12.0 + 40.0 * unit(),
                -12.0 + 32.0 * unit(),
                -4.0 + 24.0 * unit(),
            );
            let o = if line % 5 == 0 {
                o + Vec3A::new(120.0, 0.0, 0.0)
            } else {
                o
            };
            let d = Vec3A::new(unit() - 0.5, unit() - 0.5, unit() - 0.5).normalize_or_zero();
            let dt = 0.1 + 1.4 * unit();
            for k in 0..60 {
                let p = o + d * (k as f32 * dt);
                let (want, got) = (g.sample_index(p), acc.sample_index(p));
                assert_eq!(want.to_bits(), voxelwise(g, p).to_bits(), "at {p}");
                assert_eq!(want.to_bits(), got.to_bits(), "at {p}");
                assert_eq!(want.to_bits(), within.sample_within(p).to_bits(), "at {p}");
                n += (want != 0.0) as usize;
            }
        }
        assert!(n > 2000, "only {n} lookups off the background");
        // Exactly on brick faces and cells' corners, and the guard.
        for p in [
            Vec3A::new(7.0, 7.0, 7.0),
            Vec3A::new(15.0, 7.5, 0.0),
            Vec3A::new(23.0, 23.0, 15.0),
            Vec3A::new(-1.0, -1.0, -1.0),
            Vec3A::new(127.0, 3.0, 3.0),
            Vec3A::new(2.0e9, 0.0, 0.0),
            Vec3A::new(f32::NAN, 0.0, 0.0),
        ] {
            assert_eq!(
                g.sample_index(p).to_bits(),
                acc.sample_index(p).to_bits(),
                "at {p}"
            );
        }
    }
}
