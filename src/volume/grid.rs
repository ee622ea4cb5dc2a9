//! VolumeGrid: a dense nx·ny·nz density array with trilinear lookups
//! (docs/references.md#the-lecture, "VolumeGrid"; pbrt-v2 volumes/volumegrid.cpp).

use glam::{Affine3A, Vec3, Vec3A};

use crate::error::{Error, Result};
use crate::math::Bounds3;

/// Dense densities over `extent`, stored x fastest: `z·nx·ny + y·nx + x`.
#[derive(Clone, Debug)]
pub struct DenseGrid {
    pub nx: usize,
    pub ny: usize,
    pub nz: usize,
    /// Shared, so a world's and a deep map's copies of the medium read one
    /// buffer (cloning a region never copies voxels).
    pub data: std::sync::Arc<[f32]>,
}

impl DenseGrid {
    /// A grid from its values; errors name `field` when the size or a value is off.
    pub fn new(dims: [usize; 3], data: Vec<f32>, field: &str) -> Result<Self> {
        let [nx, ny, nz] = dims;
        if nx == 0 || ny == 0 || nz == 0 {
            return Err(Error::setting(
                format!("{field}.dims"),
                format!("must be positive, got {dims:?}"),
            ));
        }
        let want = nx * ny * nz;
        if data.len() != want {
            return Err(Error::setting(
                field,
                format!(
                    "dims {dims:?} need {want} values, the data holds {}",
                    data.len()
                ),
            ));
        }
        if let Some(i) = data.iter().position(|v| !v.is_finite() || *v < 0.0) {
            return Err(Error::setting(
                field,
                format!(
                    "density at index {i} is {} (must be finite and >= 0)",
                    data[i]
                ),
            ));
        }
        Ok(DenseGrid {
            nx,
            ny,
            nz,
            data: data.into(),
        })
    }

    /// The voxel at (x, y, z), clamped to the grid.
    #[inline(always)]
    pub(crate) fn d(&self, x: i32, y: i32, z: i32) -> f32 {
        // Clamped lookups (docs/dev/conventions.md#density-grid-lookup): the border voxel extends to the extent.
        let x = x.clamp(0, self.nx as i32 - 1) as usize;
        let y = y.clamp(0, self.ny as i32 - 1) as usize;
        let z = z.clamp(0, self.nz as i32 - 1) as usize;
        self.data[(z * self.ny + y) * self.nx + x]
    }

    /// Volume space → continuous voxel coordinates: v = (p − min)/(max − min)·n − 0.5,
    /// so voxel centres sit at (i + 0.5)/n of the extent (docs/dev/conventions.md#density-grid-lookup).
    pub fn volume_to_voxel(&self, extent: &Bounds3) -> Affine3A {
        let n = Vec3::new(self.nx as f32, self.ny as f32, self.nz as f32);
        let scale = n / Vec3::from(extent.max - extent.min);
        Affine3A::from_translation(Vec3::splat(-0.5))
            * Affine3A::from_scale(scale)
            * Affine3A::from_translation(-Vec3::from(extent.min))
    }

    /// Trilinear density at `p` in volume space; 0 outside `extent`.
    #[inline]
    pub fn density(&self, extent: &Bounds3, p: Vec3A) -> f32 {
        if !extent.inside(p) {
            return 0.0;
        }
        let n = Vec3A::new(self.nx as f32, self.ny as f32, self.nz as f32);
        let v = (p - extent.min) / (extent.max - extent.min) * n - Vec3A::splat(0.5);
        self.lookup(v)
    }

    /// Trilinear density at voxel coordinate `v`; 0 outside the extent,
    /// which in voxel space is [−0.5, n − 0.5] on each axis.
    #[inline(always)]
    pub fn density_voxel(&self, v: Vec3A) -> f32 {
        let hi = Vec3A::new(self.nx as f32, self.ny as f32, self.nz as f32) - Vec3A::splat(0.5);
        if v.cmplt(Vec3A::splat(-0.5)).any() || v.cmpgt(hi).any() {
            return 0.0;
        }
        self.lookup(v)
    }

    /// Trilinear interpolation at continuous voxel coordinate `v`
    /// (docs/references.md#the-lecture, "VolumeGrid"; pbrt-v2 VolumeGrid::Density).
    #[inline(always)]
    pub fn lookup(&self, v: Vec3A) -> f32 {
        // Callers keep v inside the grid's box (or its −1 border).
        let (f, [vx, vy, vz]) = crate::math::floor_i(v);
        let (dx, dy, dz) = (v.x - f.x, v.y - f.y, v.z - f.z);
        let lerp = |t: f32, a: f32, b: f32| a + t * (b - a);
        let interior = vx >= 0
            && vy >= 0
            && vz >= 0
            && vx < self.nx as i32 - 1
            && vy < self.ny as i32 - 1
            && vz < self.nz as i32 - 1;
        let [d000, d100, d010, d110, d001, d101, d011, d111] = if interior {
            // No clamping needed: the eight neighbours by strides.
            let (sy, sz) = (self.nx, self.nx * self.ny);
            let i = (vz as usize * self.ny + vy as usize) * self.nx + vx as usize;
            let c = &self.data[i..i + sz + sy + 2];
            [
                c[0],
                c[1],
                c[sy],
                c[sy + 1],
                c[sz],
                c[sz + 1],
                c[sz + sy],
                c[sz + sy + 1],
            ]
        } else {
            [
                self.d(vx, vy, vz),
                self.d(vx + 1, vy, vz),
                self.d(vx, vy + 1, vz),
                self.d(vx + 1, vy + 1, vz),
                self.d(vx, vy, vz + 1),
                self.d(vx + 1, vy, vz + 1),
                self.d(vx, vy + 1, vz + 1),
                self.d(vx + 1, vy + 1, vz + 1),
            ]
        };
        let d00 = lerp(dx, d000, d100);
        let d10 = lerp(dx, d010, d110);
        let d01 = lerp(dx, d001, d101);
        let d11 = lerp(dx, d011, d111);
        lerp(dz, lerp(dy, d00, d10), lerp(dy, d01, d11))
    }

    /// Largest value over the voxels `lo..=hi` (clamped to the grid).
    pub fn max_in(&self, lo: [i32; 3], hi: [i32; 3]) -> f32 {
        let c = |v: i32, n: usize| v.clamp(0, n as i32 - 1) as usize;
        let mut m = 0f32;
        for z in c(lo[2], self.nz)..=c(hi[2], self.nz) {
            for y in c(lo[1], self.ny)..=c(hi[1], self.ny) {
                let row = (z * self.ny + y) * self.nx;
                for x in c(lo[0], self.nx)..=c(hi[0], self.nx) {
                    m = m.max(self.data[row + x]);
                }
            }
        }
        m
    }
}

#[cfg(test)]
mod tests {
    use super::DenseGrid;

    /// A clone (the world's region, a deep map's source) reads the same
    /// voxels, so a lazy map over a dense grid costs no copy of it.
    #[test]
    fn clones_share_their_voxels() {
        let g = DenseGrid::new([2, 2, 2], (0..8).map(|i| i as f32).collect(), "density").unwrap();
        let c = g.clone();
        assert!(std::sync::Arc::ptr_eq(&g.data, &c.data));
        assert_eq!(c.d(1, 1, 1), 7.0);
    }
}
