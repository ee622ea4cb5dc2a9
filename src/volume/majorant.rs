//! Coarse max-density grid for empty-space skipping. PLACEHOLDER.

use crate::math::Ray;
use crate::volume::Region;

#[derive(Clone, Debug)]
pub struct MajorantGrid {}

impl MajorantGrid {
    pub fn build(_region: &Region) -> Option<MajorantGrid> {
        None
    }

    pub fn march(&self, region: &Region, r: &Ray, t0: f32, t1: f32, step: f32, offset: f32) -> f32 {
        crate::volume::march_plain(region, r, t0, t1, step, offset)
    }
}
