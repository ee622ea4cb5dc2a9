//! How density varies over a region's extent: constant, a dense or sparse
//! grid, or an exponential falloff (pbrt-v2's DensityRegion subclasses).

use glam::{Affine3A, Vec3A};

use super::{DenseGrid, ExponentialDensity, SparseGrid};
use crate::math::Bounds3;

/// How density varies over a region's extent (in volume space).
#[derive(Clone, Debug)]
pub enum Density {
    /// Homogeneous: density 1 everywhere inside the extent.
    Constant,
    /// VolumeGrid: dense trilinear grid over the extent.
    Dense(DenseGrid),
    /// Sparse VDB-style grid; volume space is the grid's world space.
    Sparse(SparseGrid),
    /// ExponentialDensity: a·e^(−b·h).
    Exponential(ExponentialDensity),
}

impl Density {
    /// Density at `p` in volume space.
    #[inline]
    pub fn at(&self, extent: &Bounds3, p: Vec3A) -> f32 {
        match self {
            Density::Constant => {
                if extent.inside(p) {
                    1.0
                } else {
                    0.0
                }
            }
            Density::Dense(g) => g.density(extent, p),
            Density::Sparse(g) => {
                if extent.inside(p) {
                    g.sample_world(p)
                } else {
                    0.0
                }
            }
            Density::Exponential(e) => e.density(extent, p),
        }
    }

    /// Volume space → this density's lookup space: voxel coordinates for a
    /// dense grid, index space for a sparse one, volume space otherwise.
    pub fn lookup_space(&self, extent: &Bounds3) -> Affine3A {
        match self {
            Density::Dense(g) => g.volume_to_voxel(extent),
            Density::Sparse(g) => g.world_to_index,
            Density::Constant | Density::Exponential(_) => Affine3A::IDENTITY,
        }
    }

    /// Density at `v` in lookup space (see `lookup_space`); `extent` is the
    /// region's extent in that space (the dense grid checks its own).
    #[inline(always)]
    pub fn at_lookup(&self, extent: &Bounds3, v: Vec3A) -> f32 {
        match self {
            Density::Dense(g) => g.density_voxel(v),
            Density::Sparse(g) => {
                if extent.inside(v) {
                    g.sample_index(v)
                } else {
                    0.0
                }
            }
            Density::Constant | Density::Exponential(_) => self.at(extent, v),
        }
    }

    pub fn kind_name(&self) -> &'static str {
        match self {
            Density::Constant => "homogeneous",
            Density::Dense(_) => "grid",
            Density::Sparse(_) => "vdb",
            Density::Exponential(_) => "exponential",
        }
    }
}
