//! Importers: each turns one file kind into IR values and nothing else.
//! Meshes and grids are picked by file extension.

pub mod gltf;
pub mod obj;
pub mod raw;
pub mod scene_file;
#[cfg(feature = "usd")]
pub mod usd;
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

/// Load the file of a `[[mesh]]` entry, picked by extension, with the
/// entry's transform and material override applied.
pub fn load_mesh_entry(
    m: &scene_file::MeshEntry,
    field: &str,
    base: &Path,
    hash: &mut u64,
) -> Result<LoadedMeshes> {
    let path = if m.file.is_absolute() {
        m.file.clone()
    } else {
        base.join(&m.file)
    };
    let to_world = m.transform.to_affine(&format!("{field}.transform"))?;
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
        .unwrap_or_default();
    let mut loaded = match ext.as_str() {
        "obj" => LoadedMeshes {
            meshes: obj::load_obj(&path, &to_world)?.meshes,
            lights: Vec::new(),
        },
        "gltf" | "glb" => {
            let g = gltf::load_gltf(&path, &to_world)?;
            LoadedMeshes {
                meshes: g.meshes,
                lights: g.lights,
            }
        }
        _ => {
            return Err(Error::setting(
                format!("{field}.file"),
                format!(
                    "{}: unknown mesh format (want .obj, .gltf or .glb)",
                    path.display()
                ),
            ))
        }
    };
    scene_file::hash_file(hash, &path)?;
    // Check translucent materials here, where the file they came from is known.
    for mesh in &loaded.meshes {
        if let crate::scene::Material::Subsurface(s) = &mesh.material {
            if m.material.is_none() {
                crate::bssrdf::material::resolve(s, &mesh.material_name)
                    .map_err(|e| e.in_file(&path))?;
            }
        }
    }
    if let Some(mat) = &m.material {
        let material = mat.to_material(&format!("{field}.material"))?;
        for mesh in &mut loaded.meshes {
            mesh.material = material.clone();
        }
    }
    Ok(loaded)
}

/// A VDB density grid (and optional emission grid) as volume-space densities
/// with the world box that holds them. Volume space is the VDB's world space.
pub fn load_vdb_density(
    path: &Path,
    bytes: &[u8],
    grid: Option<&str>,
    emission: Option<&str>,
) -> Result<(Density, Option<Density>, Bounds3)> {
    let g = vdb::read_grid_from(path, bytes, grid)?;
    let mut bounds = g.world_bounds();
    let e = match emission {
        Some(name) => {
            let e = vdb::read_grid_from(path, bytes, Some(name))?;
            bounds = bounds.union(&e.world_bounds());
            Some(Density::Sparse(e))
        }
        None => None,
    };
    Ok((Density::Sparse(g), e, bounds))
}
