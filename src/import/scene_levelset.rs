//! VDB level sets as surfaces (`scene::LevelSetSurface`). The grid's class
//! decides, as in Houdini, where an SDF VDB is a surface: a `[[volume]]`
//! whose grid is a level set renders as a surface unless it says
//! `as_fog = true` (`scene_volume::level_set_entry`); `[[mesh]] file =
//! "x.vdb"` names one explicitly; a direct render of a level-set VDB frames
//! and lights the surface.

use std::path::Path;

use glam::Affine3A;

use crate::error::Result;
use crate::scene::LevelSetSurface;

/// Whether the grid `grid` of `path` (default "density", else the only
/// grid) renders as a level-set surface (`import::surface_class`).
pub fn is_level_set(path: &Path, grid: Option<&str>) -> Result<bool> {
    let class = crate::import::surface_class(path, None, grid).transpose()?;
    Ok(class.as_deref() == Some("level set"))
}

/// The surface of grid `grid` of `path`: through `to_world`, named `name`
/// (else the grid's name, else the file's stem), `entry` naming the scene
/// entry in messages ("" for none); the file folded into `hash`; a grid without a zero
/// crossing warned about in `warnings` (it renders as empty space).
pub fn load(
    path: &Path,
    grid: Option<&str>,
    to_world: &Affine3A,
    name: Option<&str>,
    entry: &str,
    hash: &mut u64,
    warnings: &mut Vec<String>,
) -> Result<LevelSetSurface> {
    crate::import::hash_file_streamed(path, hash)?;
    let (g, shown) = crate::import::vdb::read_level_set(path, grid)?;
    let g = if *to_world == Affine3A::IDENTITY {
        g
    } else {
        g.transformed(to_world)
    };
    let stem = || {
        path.file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default()
    };
    let name = match name {
        Some(n) => n.to_string(),
        None if !shown.is_empty() => shown.clone(),
        None => stem(),
    };
    let entry = if entry.is_empty() {
        String::new()
    } else {
        format!("{entry}: ")
    };
    let source = format!("{}: {entry}grid '{shown}'", path.display());
    let surface = LevelSetSurface::new(name, g, shown, source);
    warnings.extend(surface.crossing_warning());
    Ok(surface)
}
