//! Dipole subsurface integrator: pre-pass and shading.
//!
//! `poisson` places the irradiance sample points on translucent meshes and
//! `octree` clusters them for Jensen & Buhler 2002's hierarchical Mo.

pub mod octree;
pub mod poisson;
