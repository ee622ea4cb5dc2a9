//! Sparse vec3 grid (velocity, colour: OpenVDB's Vec3SGrid) in the same 8³
//! bricks and tiles as the scalar grid.
//!
//! Layout: each leaf holds its 512 values as `[f32; 3]`, interleaved (array
//! of structures). A colour lookup wants all three channels at once: one
//! hash lookup and eight 12-byte corners, where three scalar grids (one per
//! channel) would take three lookups and touch three leaves. `[f32; 3]`
//! rather than `Vec3A` keeps a voxel at 12 bytes, as OpenVDB's own leaves
//! (`Vec3A` would pad it to 16). Memory follows the active voxels: 6 KiB
//! per partially active brick, one entry per constant tile.

use std::sync::Arc;

use glam::{Affine3A, Vec3A};

use super::storage::{BrickRef, Gather, Storage};
use super::{leaf_offset, world_box, GridBuilder, Leaf, Tile};
use crate::math::Bounds3;

#[derive(Clone, Debug)]
pub struct SparseVec3Grid {
    /// Index → world (voxel size per axis and translation).
    pub index_to_world: Affine3A,
    pub world_to_index: Affine3A,
    s: Arc<Storage<[f32; 3]>>,
}

impl SparseVec3Grid {
    pub(super) fn from_storage(s: Arc<Storage<[f32; 3]>>, index_to_world: Affine3A) -> Self {
        SparseVec3Grid {
            index_to_world,
            world_to_index: index_to_world.inverse(),
            s,
        }
    }

    /// A grid whose active voxels are exactly the given ones.
    pub fn from_voxels(
        voxels: impl IntoIterator<Item = ([i32; 3], [f32; 3])>,
        index_to_world: Affine3A,
    ) -> Self {
        let mut b = GridBuilder::<[f32; 3]>::new();
        for (ijk, v) in voxels {
            b.set(ijk, v);
        }
        b.build(index_to_world)
    }

    pub fn leaves(&self) -> &[Leaf<[f32; 3]>] {
        &self.s.leaves
    }

    /// Every constant tile, 8³ ones included.
    pub fn tiles(&self) -> Vec<Tile<[f32; 3]>> {
        self.s.tiles()
    }

    pub fn active_count(&self) -> u64 {
        self.s.active_count()
    }

    /// Inclusive index box of the active voxels, `None` when empty.
    pub fn index_bbox(&self) -> Option<([i32; 3], [i32; 3])> {
        self.s.bbox
    }

    /// World box of every point with a non-zero lookup (index box ± 1 voxel).
    pub fn world_bounds(&self) -> Bounds3 {
        world_box(self.s.bbox, &self.index_to_world)
    }

    /// `sparse::emptiness` of this grid: no active voxels, or all of them 0.
    pub fn emptiness(&self) -> Option<String> {
        let zero = self.find_value(|v| *v != [0.0; 3]).is_none();
        super::emptiness(self.active_count(), zero)
    }

    /// Heap bytes held by the grid.
    pub fn memory_bytes(&self) -> usize {
        self.s.memory_bytes()
    }

    /// (min, max) of |v| over the active voxels, `None` when there are none.
    pub fn magnitude_range(&self) -> Option<(f32, f32)> {
        let len = |v: &[f32; 3]| Vec3A::from(*v).length();
        let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
        for l in &self.s.leaves {
            for o in (0..512).filter(|o| l.is_active(*o)) {
                lo = lo.min(len(&l.values[o]));
                hi = hi.max(len(&l.values[o]));
            }
        }
        for t in self.s.tiles() {
            lo = lo.min(len(&t.value));
            hi = hi.max(len(&t.value));
        }
        (lo <= hi).then_some((lo, hi))
    }

    /// The largest |component| per axis over the stored values (a leaf's
    /// inactive ones too: lookups blend them): a per-axis bound on every
    /// trilinear lookup.
    pub fn component_bounds(&self) -> Vec3A {
        let mut hi = Vec3A::ZERO;
        for l in &self.s.leaves {
            for v in &l.values {
                hi = hi.max(Vec3A::from(*v).abs());
            }
        }
        for t in self.s.tiles() {
            hi = hi.max(Vec3A::from(t.value).abs());
        }
        hi
    }

    /// The first active voxel, else tile origin, whose value `bad` flags.
    pub fn find_value(&self, bad: impl Fn(&[f32; 3]) -> bool) -> Option<([i32; 3], [f32; 3])> {
        let leaf = self.s.leaves.iter().find_map(|l| {
            (0..512)
                .find(|o| l.is_active(*o) && bad(&l.values[*o]))
                .map(|o| (l.coord(o), l.values[o]))
        });
        leaf.or_else(|| {
            self.s
                .tiles()
                .into_iter()
                .find(|t| bad(&t.value))
                .map(|t| (t.origin, t.value))
        })
    }

    /// Value of voxel `(x, y, z)` (0 where inactive).
    #[inline]
    pub fn voxel(&self, x: i32, y: i32, z: i32) -> Vec3A {
        Vec3A::from(
            self.s
                .brick(x >> 3, y >> 3, z >> 3)
                .at(leaf_offset(x, y, z)),
        )
    }

    /// Trilinear value at `p` in index space (voxel centres at integers),
    /// per component; 0 away from active data.
    #[inline]
    pub fn sample_index(&self, p: Vec3A) -> Vec3A {
        if !super::in_guard(p) {
            return Vec3A::ZERO;
        }
        let (f, [x, y, z]) = crate::math::floor_i(p);
        let t = p - f;
        if (x & 7) != 7 && (y & 7) != 7 && (z & 7) != 7 {
            // Inside one brick (most lookups): the corners blended where
            // they lie, not gathered into an array first (a velocity
            // lookup per advected march sample).
            return match self.s.brick(x >> 3, y >> 3, z >> 3) {
                BrickRef::Const(c) => Vec3A::from(c),
                BrickRef::Leaf(v) => {
                    let v = &v[leaf_offset(x, y, z)..][..74];
                    let c = |i: usize| Vec3A::from(v[i]);
                    let y0 = c(0).lerp(c(64), t.x).lerp(c(8).lerp(c(72), t.x), t.y);
                    let y1 = c(1).lerp(c(65), t.x).lerp(c(9).lerp(c(73), t.x), t.y);
                    y0.lerp(y1, t.z)
                }
            };
        }
        let c = match self.s.corners(x, y, z) {
            Gather::Const(c) => return Vec3A::from(c),
            Gather::Mixed(c) => c.map(Vec3A::from),
        };
        let y0 = c[0].lerp(c[1], t.x).lerp(c[2].lerp(c[3], t.x), t.y);
        let y1 = c[4].lerp(c[5], t.x).lerp(c[6].lerp(c[7], t.x), t.y);
        y0.lerp(y1, t.z)
    }

    /// Trilinear value at a world-space point (the vector is returned as
    /// stored: index-space components are not rotated into world space).
    #[inline]
    pub fn sample_world(&self, p: Vec3A) -> Vec3A {
        self.sample_index(self.world_to_index.transform_point3a(p))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn field(x: i32, y: i32, z: i32) -> [f32; 3] {
        let h = |a: i32| ((a.wrapping_mul(2654435761u32 as i32) >> 7) & 1023) as f32 / 1023.0;
        [h(x + 3 * y), h(y - 5 * z), h(z + 7 * x)]
    }

    #[test]
    fn trilinear_per_component_across_bricks_and_tiles() {
        let mut vox = Vec::new();
        for x in -6..11 {
            for y in -3..9 {
                for z in 0..10 {
                    vox.push(([x, y, z], field(x, y, z)));
                }
            }
        }
        let g = SparseVec3Grid::from_voxels(vox, Affine3A::IDENTITY);
        assert_eq!(g.active_count(), 17 * 12 * 10);
        assert_eq!(g.index_bbox(), Some(([-6, -3, 0], [10, 8, 9])));
        let dense = |x: i32, y: i32, z: i32| {
            if (-6..11).contains(&x) && (-3..9).contains(&y) && (0..10).contains(&z) {
                Vec3A::from(field(x, y, z))
            } else {
                Vec3A::ZERO
            }
        };
        for i in 0..3000 {
            let w = |a: f64, lo: f32, span: f32| ((i as f64 * a).fract() as f32) * span + lo;
            let p = Vec3A::new(
                w(0.618_033_988_7, -8.0, 21.0),
                w(0.754_877_666_2, -5.0, 16.0),
                w(0.569_840_290_9, -2.0, 14.0),
            );
            let f = p.floor();
            let t = p - f;
            let (x, y, z) = (f.x as i32, f.y as i32, f.z as i32);
            let mut want = Vec3A::ZERO;
            for (dx, dy, dz) in (0..8).map(|k| (k & 1, k >> 1 & 1, k >> 2)) {
                let wx = if dx == 1 { t.x } else { 1.0 - t.x };
                let wy = if dy == 1 { t.y } else { 1.0 - t.y };
                let wz = if dz == 1 { t.z } else { 1.0 - t.z };
                want += wx * wy * wz * dense(x + dx, y + dy, z + dz);
            }
            let got = g.sample_index(p);
            assert!(
                (got - want).abs().max_element() < 1e-5,
                "{p}: {got} vs {want}"
            );
        }
        assert_eq!(g.voxel(2, 3, 4), Vec3A::from(field(2, 3, 4)));
        assert_eq!(g.sample_index(Vec3A::splat(f32::NAN)), Vec3A::ZERO);
        // A 128³ tile is constant inside and blends at its face.
        let mut b = GridBuilder::<[f32; 3]>::new();
        b.add_tile([128, 0, 0], 7, [1.0, 2.0, 3.0]).unwrap();
        let g = b.build(Affine3A::IDENTITY);
        assert_eq!(
            g.sample_index(Vec3A::new(200.0, 5.5, 9.25)),
            Vec3A::new(1.0, 2.0, 3.0)
        );
        assert_eq!(
            g.sample_index(Vec3A::new(127.5, 5.0, 5.0)),
            Vec3A::new(0.5, 1.0, 1.5)
        );
        let (lo, hi) = g.magnitude_range().unwrap();
        assert!((lo - 14f32.sqrt()).abs() < 1e-6 && lo == hi);
        assert_eq!(g.active_count(), 1 << 21);
        // Memory follows the voxels: one leaf is 6 KiB and change.
        let one = SparseVec3Grid::from_voxels([([5000, 0, -77], [1.0; 3])], Affine3A::IDENTITY);
        assert!(one.memory_bytes() < 8 << 10, "{}", one.memory_bytes());
    }
}
