//! Sparse voxel grid in 8³ leaf bricks, as OpenVDB stores fog volumes.
//! PLACEHOLDER API (the importer issue fills it in): index space has voxel
//! centres at integer coordinates.

use glam::{Affine3A, Vec3A};

use crate::math::Bounds3;

#[derive(Clone, Debug)]
pub struct SparseGrid {
    /// Index → world (voxel size per axis and translation).
    pub index_to_world: Affine3A,
}

impl SparseGrid {
    /// Trilinear value at `p` in index space; 0 away from active data.
    pub fn sample_index(&self, _p: Vec3A) -> f32 {
        0.0
    }

    /// World-space box that holds every point with a non-zero lookup.
    pub fn world_bounds(&self) -> Bounds3 {
        Bounds3::EMPTY
    }

    /// Inclusive index box of the active voxels, `None` when empty.
    pub fn index_bbox(&self) -> Option<([i32; 3], [i32; 3])> {
        None
    }

    /// Largest value over the voxels `lo..=hi` of index space.
    pub fn max_in(&self, _lo: [i32; 3], _hi: [i32; 3]) -> f32 {
        0.0
    }
}

impl SparseGrid {
    /// Multiply every stored value (voxels and tiles) by `s`.
    pub fn scale_values(&mut self, _s: f32) {}
}
