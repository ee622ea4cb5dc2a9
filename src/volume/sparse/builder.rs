//! Building a sparse grid: voxels, whole leaves and tiles are collected,
//! then frozen in place into the hashed brick storage (no second copy of
//! the leaves: a dense cloud's leaves are most of the process's memory).

use std::sync::Arc;

use glam::Affine3A;

use super::storage::{FxMap, Key, Storage, Voxel};
use super::{leaf_offset, Leaf, SparseGrid, SparseVec3Grid, Tile, LEAF_VOXELS};
use crate::error::{Error, Result};

/// Collects voxels and tiles, then freezes them into a grid.
#[derive(Default)]
pub struct GridBuilder<V = f32> {
    leaves: Vec<Leaf<V>>,
    map: FxMap<u32>,
    tiles: Vec<Tile<V>>,
}

/// The scalar (density) builder.
pub type SparseGridBuilder = GridBuilder<f32>;

impl<V: Voxel> GridBuilder<V> {
    pub fn new() -> Self {
        GridBuilder {
            leaves: Vec::new(),
            map: FxMap::default(),
            tiles: Vec::new(),
        }
    }

    /// Room for `n` more leaves, so that a reader that knows its leaf count
    /// allocates them once, exactly.
    pub fn reserve_leaves(&mut self, n: usize) {
        self.leaves.reserve_exact(n);
        self.map.reserve(n);
    }

    fn slot(&mut self, origin: [i32; 3]) -> &mut Leaf<V> {
        let key = Key::of(origin, 3);
        let n = self.leaves.len() as u32;
        let slot = *self.map.entry(key).or_insert(n);
        if slot == n {
            self.leaves.push(Leaf {
                origin: [key.0 << 3, key.1 << 3, key.2 << 3],
                mask: [0; 8],
                values: [V::default(); LEAF_VOXELS],
            });
        }
        &mut self.leaves[slot as usize]
    }

    /// Set voxel `ijk` active with value `v`.
    pub fn set(&mut self, ijk: [i32; 3], v: V) {
        let leaf = self.slot(ijk);
        let off = leaf_offset(ijk[0], ijk[1], ijk[2]);
        leaf.values[off] = v;
        leaf.mask[off >> 6] |= 1 << (off & 63);
    }

    /// Add a whole 8³ leaf (values in VDB order; inactive ones are ignored
    /// and read as the background).
    pub fn set_leaf(&mut self, origin: [i32; 3], mask: [u64; 8], values: &[V; LEAF_VOXELS]) {
        let leaf = self.slot(origin);
        for (w, bits) in mask.iter().enumerate() {
            let mut b = *bits;
            while b != 0 {
                let off = w * 64 + b.trailing_zeros() as usize;
                leaf.values[off] = values[off];
                b &= b - 1;
            }
            leaf.mask[w] |= bits;
        }
    }

    /// Add a constant active tile; `log2` must be 3, 7 or 12.
    pub fn add_tile(&mut self, origin: [i32; 3], log2: u32, value: V) -> Result<()> {
        if !matches!(log2, 3 | 7 | 12) {
            return Err(Error::setting(
                "tile.log2",
                format!("must be 3, 7 or 12, got {log2}"),
            ));
        }
        let m = !((1i32 << log2) - 1);
        self.tiles.push(Tile {
            origin: origin.map(|c| c & m),
            log2,
            value,
        });
        Ok(())
    }

    /// Freeze: fully active constant leaves become 8³ tiles (a level set's
    /// filled interior would otherwise cost 2 KiB per brick), empty leaves
    /// go; the rest stay where they are.
    fn freeze(self) -> Storage<V> {
        let GridBuilder {
            mut leaves,
            map,
            tiles,
        } = self;
        drop(map);
        let mut const_leaves = Vec::new();
        leaves.retain(|l| {
            if l.mask.iter().all(|m| *m == u64::MAX) && l.values.iter().all(|v| *v == l.values[0]) {
                const_leaves.push((l.values[0], l.origin));
                return false;
            }
            l.mask.iter().any(|m| *m != 0)
        });
        leaves.shrink_to_fit();
        let mut g = Storage {
            bricks: FxMap::default(),
            leaves,
            tile8: Vec::new(),
            tile128: FxMap::default(),
            tile4096: FxMap::default(),
            bbox: None,
            index: Vec::new(),
            index_lo: [0; 3],
            index_dims: [0; 3],
        };
        g.bricks.reserve(g.leaves.len() + const_leaves.len());
        for (i, l) in g.leaves.iter().enumerate() {
            g.bricks.insert(Key::of(l.origin, 3), i as u32);
        }
        for (v, o) in const_leaves {
            g.push_tile8(o, v);
        }
        for t in tiles {
            let k = Key::of(t.origin, t.log2);
            match t.log2 {
                3 if !g.bricks.contains_key(&k) => g.push_tile8(t.origin, t.value),
                7 => drop(g.tile128.insert(k, t.value)),
                12 => drop(g.tile4096.insert(k, t.value)),
                _ => {}
            }
        }
        g.tile8.shrink_to_fit();
        g.bricks.shrink_to_fit();
        g.tile128.shrink_to_fit();
        g.tile4096.shrink_to_fit();
        g.bbox = g.compute_bbox();
        g.build_index();
        g
    }
}

impl GridBuilder<f32> {
    pub fn build(self, index_to_world: Affine3A) -> SparseGrid {
        SparseGrid::from_storage(Arc::new(self.freeze()), index_to_world)
    }
}

impl GridBuilder<[f32; 3]> {
    pub fn build(self, index_to_world: Affine3A) -> SparseVec3Grid {
        SparseVec3Grid::from_storage(Arc::new(self.freeze()), index_to_world)
    }
}
