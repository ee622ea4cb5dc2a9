//! Volume regions (docs/references.md#the-lecture, "Pbrt implementation"; pbrt-v2 core/volume.h).
//!
//! A `Region` is pbrt's DensityRegion: the grid types only answer
//! `density(p)`, and σa, σs, phase and transform are shared; what it emits
//! is an `Emission` (le × density, le × a grid, or a blackbody), and colour
//! grids may tint its scattering and emission per channel (`colour`).
//! Regions are a closed enum matched in the hot loop; `Medium` is pbrt's
//! AggregateVolume.
//!
//! `density` holds the density kinds, `region` a region and its prepared
//! form, `medium` the aggregate of regions, `step` the march step (world
//! units or voxels).

pub mod blackbody;
pub mod colour;
pub mod density;
pub mod emission;
pub mod emitter;
pub mod exponential;
pub mod flow_along;
pub mod flow_nodes;
pub mod grid;
pub mod levelset;
pub mod majorant;
pub mod medium;
pub mod motion;
pub(crate) mod probe;
pub mod ray;
pub mod region;
pub mod sparse;
pub mod step;
#[cfg(test)]
mod tests;

pub use colour::{ColourField, ColourGrids};
pub use density::Density;
pub use emission::{BlackbodyEmission, Emission};
pub use emitter::VolumeEmitters;
pub use exponential::ExponentialDensity;
pub use grid::DenseGrid;
pub use levelset::LevelSetGrid;
pub use majorant::MajorantGrid;
pub use medium::Medium;
pub use motion::{Instant, RegionMotion, Shutter, Velocity};
pub use ray::MediumRay;
pub use region::{march_plain, FieldSpace, PreparedRegion, Region};
pub use sparse::{SparseGrid, SparseVec3Grid};
pub use step::Step;
