//! Importers: each turns one file kind into IR values and nothing else.
//! Meshes and grids are picked by file extension.

pub mod gltf;
pub mod obj;
pub mod raw;
pub mod scene_file;
pub mod vdb;

use std::path::Path;

use crate::error::{Error, Result};
use crate::math::Bounds3;
use crate::scene::{LightSettings, TriangleMesh};
use crate::volume::Density;

/// What one `[[mesh]]` entry brings into the scene.
#[derive(Debug, Default)]
pub struct LoadedMeshes {
    pub meshes: Vec<TriangleMesh>,
    pub lights: Vec<LightSettings>,
}

/// Load the file of a `[[mesh]]` entry, picked by extension.
pub fn load_mesh_entry(
    m: &scene_file::MeshEntry,
    field: &str,
    base: &Path,
    hash: &mut u64,
) -> Result<LoadedMeshes> {
    let _ = (base, hash);
    Err(Error::setting(
        format!("{field}.file"),
        format!("cannot load {} yet", m.file.display()),
    ))
}

/// A VDB density grid (and optional emission grid) as volume-space densities
/// with the world box that holds them.
pub fn load_vdb_density(
    path: &Path,
    grid: Option<&str>,
    emission: Option<&str>,
) -> Result<(Density, Option<Density>, Bounds3)> {
    let _ = (grid, emission);
    Err(Error::invalid(path, "vdb", "VDB import is not wired yet"))
}
