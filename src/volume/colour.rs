//! RGB media: a region's colour grids, VDB vec3 grids such as Houdini's
//! `Cd` or Blender's `color`, multiplying its coefficients per channel.
//!
//! - **Albedo colour** C(p) tints scattering and leaves extinction alone:
//!   σs(p) = d(p)·min(σs ⊙ C(p), σt), σa(p) = d(p)·σt − σs(p), σt(p) =
//!   d(p)·σt. What scattering loses is absorbed (as Blender's Principled
//!   Volume colour), so the density alone shapes the smoke and its shadows,
//!   C = 0 gives soot of the same opacity, not a hole, and transmittance,
//!   shadow rays and every majorant are exactly the uncoloured region's. The `min` keeps σs ≤ σt (albedo ≤ 1) where
//!   C > 1, so σa ≥ 0 and σt stays a true bound for any tracker.
//! - **Emission colour** multiplies Lve per channel, whatever the emission
//!   model: it can only zero emission where it was zero, so empty-space
//!   skipping holds as before.
//!
//! Colours away from the grid's active voxels are 0, as densities are.

use glam::{Affine3A, Vec3A};

use crate::volume::sparse::SparseVec3Grid;
use crate::Rgb;

/// The colour grids of a region (scene IR); `Default` is none.
#[derive(Clone, Debug, Default)]
pub struct ColourGrids {
    /// C(p) tinting σs (σt unchanged), in volume space.
    pub albedo: Option<SparseVec3Grid>,
    /// Multiplies Lve per channel, in volume space.
    pub emission: Option<SparseVec3Grid>,
}

/// A colour grid ready for lookups at world points.
#[derive(Clone, Debug)]
pub struct ColourField {
    grid: SparseVec3Grid,
    /// World → the grid's index space, through the region's transform.
    to_index: Affine3A,
}

impl ColourField {
    /// `grid` lives in volume space; `to_volume` maps world into it.
    pub fn new(grid: &SparseVec3Grid, to_volume: Affine3A) -> ColourField {
        ColourField {
            to_index: grid.world_to_index * to_volume,
            grid: grid.clone(),
        }
    }

    /// C(p) at a world point: trilinear per channel, ≥ 0 (the grid is).
    #[inline]
    pub fn at(&self, p: Vec3A) -> Rgb {
        self.grid.sample_index(self.to_index.transform_point3a(p))
    }
}

/// σs per unit density of a region tinted by C: σs ⊙ C, never above σt.
#[inline(always)]
pub fn tinted_sigma_s(sigma_s: Rgb, sigma_t: Rgb, c: Rgb) -> Rgb {
    (sigma_s * c).min(sigma_t)
}

/// The first active voxel or tile of `g` holding a negative or non-finite
/// component (a colour must be finite and ≥ 0), with its value.
pub fn first_invalid(g: &SparseVec3Grid) -> Option<([i32; 3], [f32; 3])> {
    g.find_value(|v| !v.iter().all(|c| c.is_finite() && *c >= 0.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tint_keeps_scattering_below_extinction() {
        let (ss, st) = (Rgb::new(2.0, 1.0, 0.5), Rgb::new(3.0, 3.0, 3.0));
        assert_eq!(
            tinted_sigma_s(ss, st, Rgb::new(0.5, 0.0, 1.0)),
            Rgb::new(1.0, 0.0, 0.5)
        );
        // C > 1 raises scattering up to albedo 1, no further.
        assert_eq!(
            tinted_sigma_s(ss, st, Rgb::new(4.0, 2.0, 100.0)),
            Rgb::new(3.0, 2.0, 3.0)
        );
        assert_eq!(tinted_sigma_s(ss, st, Rgb::ONE), ss);
    }

    #[test]
    fn invalid_colours_are_found_in_leaves_and_tiles() {
        let ok = SparseVec3Grid::from_voxels(
            [([0, 0, 0], [0.0, 1.0, 5.0]), ([9, 0, 0], [0.5; 3])],
            Affine3A::IDENTITY,
        );
        assert_eq!(first_invalid(&ok), None);
        let neg = SparseVec3Grid::from_voxels(
            [([0, 0, 0], [0.0, 1.0, 5.0]), ([9, 2, 1], [0.5, -0.1, 0.0])],
            Affine3A::IDENTITY,
        );
        assert_eq!(first_invalid(&neg), Some(([9, 2, 1], [0.5, -0.1, 0.0])));
        let mut b = crate::volume::sparse::GridBuilder::<[f32; 3]>::new();
        b.add_tile([0, 0, 0], 3, [1.0, f32::NAN, 1.0]).unwrap();
        let g: SparseVec3Grid = b.build(Affine3A::IDENTITY);
        assert!(first_invalid(&g).is_some_and(|(o, v)| o == [0, 0, 0] && v[1].is_nan()));
    }
}
