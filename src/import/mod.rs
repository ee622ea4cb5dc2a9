//! Importers: each turns one file kind into IR values and nothing else.
//! Meshes and grids are picked by file extension: a grid file is NanoVDB
//! when it ends in .nvdb, else OpenVDB.

pub mod assets;
pub mod envmap;
pub mod gltf;
pub mod grid_cache;
pub mod grid_read;
pub mod nanovdb;
pub mod obj;
pub mod raw;
pub mod scene_checks;
pub mod scene_file;
pub mod scene_levelset;
pub mod scene_volume;
#[cfg(feature = "usd")]
pub mod usd;
pub mod vdb;
pub mod velocity;

use std::path::Path;

use crate::error::{Error, Result};
use crate::fs::FileKind;
use crate::math::Bounds3;
use crate::scene::{LevelSetSurface, LightSettings, TriangleMesh};
use crate::volume::sparse::SparseVec3Grid;
use crate::volume::{Density, SparseGrid};

/// What one `[[mesh]]` entry brings into the scene.
#[derive(Debug, Default)]
pub struct LoadedMeshes {
    pub meshes: Vec<TriangleMesh>,
    /// A .vdb file's level set, as a surface.
    pub levelsets: Vec<LevelSetSurface>,
    pub lights: Vec<LightSettings>,
    /// Names of `lights` (glTF node names).
    pub light_names: Vec<crate::scene::LightName>,
    /// The file's first camera (glTF), in world space.
    pub camera: Option<gltf::GltfCamera>,
    pub warnings: Vec<String>,
    /// The entry's transform keys (empty: still), which move each of
    /// `meshes` (placed at the keys' pose at the frame).
    pub keys: Vec<(f32, glam::Affine3A)>,
}

/// Load the file of a `[[mesh]]` entry, picked by extension, with the
/// entry's transform and material override applied.
pub fn load_mesh_entry(
    m: &scene_file::MeshEntry,
    field: &str,
    base: &Path,
    root: &assets::AssetRoot,
    hash: &mut u64,
) -> Result<LoadedMeshes> {
    let path = root.resolve(base, &m.file, Path::new(""), &format!("{field}.file"))?;
    let (to_world, keys) = m.transform.resolve(&format!("{field}.transform"))?;
    let kind = FileKind::of(&path);
    if kind == FileKind::Vdb && crate::animated_transform::AnimatedTransform::new(&keys).is_some() {
        return Err(Error::setting(
            format!("{field}.transform"),
            "keyframes move triangle meshes (.obj, .gltf, .glb), not level sets yet",
        ));
    }
    if m.grid.is_some() && kind != FileKind::Vdb {
        return Err(Error::setting(
            format!("{field}.grid"),
            format!("names a grid of a .vdb file, not of {}", path.display()),
        ));
    }
    let mut loaded = match kind {
        FileKind::Obj => LoadedMeshes {
            meshes: obj::load_obj_in(&path, &to_world, root)?.meshes,
            ..LoadedMeshes::default()
        },
        FileKind::Gltf | FileKind::Glb => {
            let g = gltf::load_gltf_in(&path, &to_world, root)?;
            LoadedMeshes {
                meshes: g.meshes,
                lights: g.lights,
                light_names: g.light_names,
                camera: g.camera,
                warnings: g.warnings,
                ..LoadedMeshes::default()
            }
        }
        FileKind::Vdb => {
            if !scene_levelset::is_level_set(&path, m.grid.as_deref())? {
                return Err(Error::setting(
                    format!("{field}.file"),
                    format!(
                        "{}: the grid is not a level set: a [[mesh]] takes a level set \
                         (a fog grid goes in a [[volume]])",
                        path.display()
                    ),
                ));
            }
            let mut warnings = Vec::new();
            let s = scene_levelset::load(
                &path,
                m.grid.as_deref(),
                &to_world,
                None,
                field,
                hash,
                &mut warnings,
            )?;
            LoadedMeshes {
                levelsets: vec![s],
                warnings,
                ..LoadedMeshes::default()
            }
        }
        _ => {
            return Err(Error::setting(
                format!("{field}.file"),
                format!(
                    "{}: unknown mesh format (want .obj, .gltf, .glb or a level-set .vdb)",
                    path.display()
                ),
            ))
        }
    };
    // A .vdb was folded in as it streamed.
    if kind != FileKind::Vdb {
        crate::fs::hash_file(hash, &path)?;
    }
    if m.material.is_none() {
        check_subsurface(&loaded.meshes, &path)?;
    }
    if let Some(mat) = &m.material {
        let material = mat.to_material(&format!("{field}.material"))?;
        for mesh in &mut loaded.meshes {
            mesh.material = material.clone();
        }
        for l in &mut loaded.levelsets {
            l.material = material.clone();
        }
    }
    if let Some(e) = &m.emission {
        let f = format!("{field}.emission");
        if !loaded.levelsets.is_empty() {
            return Err(Error::setting(f, "a level-set surface does not emit"));
        }
        let l = e.radiance(&f)?;
        for mesh in &mut loaded.meshes {
            mesh.emission = l;
        }
    }
    if let Some(name) = &m.name {
        for mesh in &mut loaded.meshes {
            mesh.name = name.clone();
        }
        for l in &mut loaded.levelsets {
            l.name = name.clone();
        }
    }
    if crate::animated_transform::AnimatedTransform::new(&keys).is_some() {
        loaded.keys = keys;
    }
    Ok(loaded)
}

/// `load_vdb_density` streamed from the file, never held whole (a dense
/// cloud's file is most of its grid's size again); its bytes are folded
/// into `hash` as `scene::fnv1a` over the whole file would. A .nvdb is
/// mapped once, hashed and read in place.
pub fn load_vdb_density_file(
    path: &Path,
    grid: Option<&str>,
    hash: &mut u64,
) -> Result<(Density, Bounds3, Option<String>)> {
    let r = if is_nanovdb(path) {
        grid_cache::hashed(path, hash, |hash| {
            let f = nanovdb::NanoFile::open(path)?;
            *hash = crate::scene::fnv1a(*hash, f.bytes());
            Ok(())
        })?;
        // Mapped again on a cache miss: a map costs no read.
        nanovdb::read_density(path, grid)?
    } else {
        hash_file_streamed(path, hash)?;
        vdb::read_density(path, grid)?
    };
    Ok(vdb_density(path, r))
}

/// A density as read: the region's density, its default extent
/// (`SparseGrid::default_extent`: an empty grid keeps a box) and, for an
/// empty one, the warning (`vdb::empty_density`).
fn vdb_density(path: &Path, r: vdb::GridRead) -> (Density, Bounds3, Option<String>) {
    let warning = vdb::empty_density(path, &r);
    let bounds = r.grid.default_extent();
    (Density::Sparse(r.grid), bounds, warning)
}

/// A grid file is NanoVDB when its extension is .nvdb (any case).
pub fn is_nanovdb(path: &Path) -> bool {
    FileKind::of(path) == FileKind::NanoVdb
}

/// The class of grid `name` of a .vdb (read from `bytes` when given) as
/// the level-set surface reader sees it; None for a .nvdb, whose grids
/// render as fog whatever their class (that reader walks OpenVDB trees only).
pub fn surface_class(
    path: &Path,
    bytes: Option<&[u8]>,
    name: Option<&str>,
) -> Option<Result<String>> {
    if is_nanovdb(path) {
        return None;
    }
    Some(match bytes {
        Some(b) => vdb::grid_class_from(path, b, name),
        None => vdb::grid_class(path, name),
    })
}

/// The grids of a .vdb or .nvdb (`vdb::list_grids_with`).
pub fn list_grids(path: &Path, stats: bool) -> Result<Vec<vdb::GridInfo>> {
    if is_nanovdb(path) {
        nanovdb::list_grids_with(path, stats)
    } else {
        vdb::list_grids_with(path, stats)
    }
}

/// The grids' names of a .vdb or .nvdb, as `murk info` shows them (a
/// NanoVDB file's from its metadata alone).
pub fn grid_names(path: &Path) -> Result<Vec<String>> {
    if is_nanovdb(path) {
        let f = nanovdb::NanoFile::open(path)?;
        let names = nanovdb::grid_names(path, f.bytes())?;
        Ok(names
            .iter()
            .map(|n| vdb::display_name(n).to_string())
            .collect())
    } else {
        Ok(vdb::list_grids(path)?.into_iter().map(|g| g.name).collect())
    }
}

/// One density grid of a .vdb or .nvdb (`vdb::read_grid`).
pub fn read_grid(path: &Path, name: Option<&str>) -> Result<SparseGrid> {
    if is_nanovdb(path) {
        nanovdb::read_grid(path, name)
    } else {
        vdb::read_grid(path, name)
    }
}

/// `read_grid` of a file already in memory.
pub fn read_grid_from(path: &Path, bytes: &[u8], name: Option<&str>) -> Result<SparseGrid> {
    if is_nanovdb(path) {
        nanovdb::read_grid_from(path, bytes, name)
    } else {
        vdb::read_grid_from(path, bytes, name)
    }
}

/// One density grid of a .vdb or .nvdb with its name and provenance
/// (`vdb::read_density`).
pub fn read_density(path: &Path, name: Option<&str>) -> Result<vdb::GridRead> {
    if is_nanovdb(path) {
        nanovdb::read_density(path, name)
    } else {
        vdb::read_density(path, name)
    }
}

/// `read_density` of a file already in memory.
pub fn read_density_from(path: &Path, bytes: &[u8], name: Option<&str>) -> Result<vdb::GridRead> {
    if is_nanovdb(path) {
        nanovdb::read_density_from(path, bytes, name)
    } else {
        vdb::read_density_from(path, bytes, name)
    }
}

/// A colour grid of a .vdb or .nvdb (`vdb::read_colour_grid`).
pub fn read_colour_grid(path: &Path, name: &str, key: &str) -> Result<SparseVec3Grid> {
    if is_nanovdb(path) {
        nanovdb::read_colour_grid(path, name, key)
    } else {
        vdb::read_colour_grid(path, name, key)
    }
}

/// Fold a file's bytes into `hash` (`scene::fnv1a`) in 1 MiB chunks.
pub fn hash_file_streamed(path: &Path, hash: &mut u64) -> Result<()> {
    use std::io::Read;
    grid_cache::hashed(path, hash, |hash| {
        let mut f = crate::fs::open(path)?;
        let mut buf = vec![0u8; 1 << 20];
        loop {
            let n = f.read(&mut buf).map_err(|e| Error::io(path, e))?;
            if n == 0 {
                return Ok(());
            }
            *hash = crate::scene::fnv1a(*hash, &buf[..n]);
        }
    })
}

/// Check the file's translucent materials where the file they came from is
/// known, so the error names it.
pub fn check_subsurface(meshes: &[TriangleMesh], path: &Path) -> Result<()> {
    for mesh in meshes {
        if let crate::scene::Material::Subsurface(s) = &mesh.material {
            crate::bssrdf::material::resolve(s, &mesh.material_name)
                .map_err(|e| e.in_file(path))?;
        }
    }
    Ok(())
}

/// A VDB density grid as a volume-space density with the world box that
/// holds it (`load_vdb_density_file`). Volume space is the VDB's world space.
pub fn load_vdb_density(
    path: &Path,
    bytes: &[u8],
    grid: Option<&str>,
) -> Result<(Density, Bounds3, Option<String>)> {
    Ok(vdb_density(
        path,
        vdb::read_density_from(path, bytes, grid)?,
    ))
}
