//! Building a `SparseGrid`: voxels, whole leaves and tiles are collected,
//! then frozen into the hashed brick storage.

use std::sync::Arc;

use glam::Affine3A;

use super::{leaf_offset, FxMap, Key, Leaf, SparseGrid, Storage, Tile, LEAF_VOXELS};
use crate::error::{Error, Result};

/// Collects voxels and tiles, then freezes them into a `SparseGrid`.
#[derive(Default)]
pub struct SparseGridBuilder {
    leaves: Vec<Leaf>,
    map: FxMap<u32>,
    tiles: Vec<Tile>,
}

impl SparseGridBuilder {
    pub fn new() -> Self {
        Self::default()
    }

    /// Set voxel `ijk` active with value `v`.
    pub fn set(&mut self, ijk: [i32; 3], v: f32) {
        let key = Key(ijk[0] >> 3, ijk[1] >> 3, ijk[2] >> 3);
        let n = self.leaves.len() as u32;
        let slot = *self.map.entry(key).or_insert(n);
        if slot == n {
            self.leaves.push(Leaf {
                origin: [key.0 << 3, key.1 << 3, key.2 << 3],
                mask: [0; 8],
                values: [0.0; LEAF_VOXELS],
            });
        }
        let leaf = &mut self.leaves[slot as usize];
        let off = leaf_offset(ijk[0], ijk[1], ijk[2]);
        leaf.values[off] = v;
        leaf.mask[off >> 6] |= 1 << (off & 63);
    }

    /// Add a whole 8³ leaf (values in VDB order, inactive ones ignored → 0).
    pub fn set_leaf(&mut self, origin: [i32; 3], mask: [u64; 8], values: &[f32; LEAF_VOXELS]) {
        let mut leaf = Leaf {
            origin: origin.map(|c| c & !7),
            mask,
            values: [0.0; LEAF_VOXELS],
        };
        for (off, v) in values.iter().enumerate() {
            if leaf.is_active(off) {
                leaf.values[off] = *v;
            }
        }
        let key = Key(origin[0] >> 3, origin[1] >> 3, origin[2] >> 3);
        match self.map.get(&key) {
            Some(&slot) => {
                let old = &mut self.leaves[slot as usize];
                for off in 0..LEAF_VOXELS {
                    if leaf.is_active(off) {
                        old.values[off] = leaf.values[off];
                    }
                }
                for w in 0..8 {
                    old.mask[w] |= leaf.mask[w];
                }
            }
            None => {
                self.map.insert(key, self.leaves.len() as u32);
                self.leaves.push(leaf);
            }
        }
    }

    /// Add a constant active tile; `log2` must be 3, 7 or 12.
    pub fn add_tile(&mut self, origin: [i32; 3], log2: u32, value: f32) -> Result<()> {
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
    /// filled interior would otherwise cost 2 KiB per brick).
    pub fn build(self, index_to_world: Affine3A) -> SparseGrid {
        let mut g = Storage {
            leaves: Vec::new(),
            tile8: Vec::new(),
            bricks: FxMap::default(),
            tile128: FxMap::default(),
            tile4096: FxMap::default(),
            bbox: None,
        };
        for leaf in self.leaves {
            if leaf.mask.iter().all(|m| *m == u64::MAX)
                && leaf.values.iter().all(|v| *v == leaf.values[0])
            {
                g.push_tile8(leaf.origin, leaf.values[0]);
            } else if leaf.mask.iter().any(|m| *m != 0) {
                let k = Key(
                    leaf.origin[0] >> 3,
                    leaf.origin[1] >> 3,
                    leaf.origin[2] >> 3,
                );
                g.bricks.insert(k, g.leaves.len() as u32);
                g.leaves.push(leaf);
            }
        }
        for t in self.tiles {
            let k = Key(
                t.origin[0] >> t.log2,
                t.origin[1] >> t.log2,
                t.origin[2] >> t.log2,
            );
            match t.log2 {
                3 if !g.bricks.contains_key(&k) => g.push_tile8(t.origin, t.value),
                7 => drop(g.tile128.insert(k, t.value)),
                12 => drop(g.tile4096.insert(k, t.value)),
                _ => {}
            }
        }
        g.leaves.shrink_to_fit();
        g.tile8.shrink_to_fit();
        g.bricks.shrink_to_fit();
        g.bbox = g.compute_bbox();
        SparseGrid {
            index_to_world,
            world_to_index: index_to_world.inverse(),
            s: Arc::new(g),
        }
    }
}
