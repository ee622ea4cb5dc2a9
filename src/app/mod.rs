//! What a front end runs, shared by the CLI (`cli/`) and the Python API
//! (`python/`): loading an input into the scene IR (`load`, with the direct
//! renders of a grid or a glTF and the USD stage flags), and rendering one
//! frame of it to a film and its EXR header (`frame`). The front ends map
//! their arguments onto these settings and do their own printing and
//! writing.
//!
//! - `load`: `LoadOptions`, `load`.
//! - `frame`: `FrameOptions`, `render_frame`, `exr_metadata`, `pool`.
//! - `render_input`: a scene file or a direct render, by the input's kind.
//! - `direct`, `direct_levelset`, `direct_mesh`: a scene built around one
//!   grid, level set or glTF from the direct-render settings.
//! - `usd`: the stage flags and a stage's load.

pub mod direct;
pub mod direct_levelset;
pub mod direct_mesh;
pub mod frame;
pub mod load;
pub mod render_input;
pub mod usd;

use crate::error::Result;

/// The asset root of a top-level input: its folder, widened by every
/// `--asset-root DIR`.
pub fn asset_root(
    input: &std::path::Path,
    extra: &[std::path::PathBuf],
) -> Result<crate::import::assets::AssetRoot> {
    // The input itself first: a missing file is named as such, and a FIFO
    // or device is refused before anything opens it.
    crate::fs::regular_file(input)?;
    let mut root = crate::import::assets::AssetRoot::of_input(input)?;
    for d in extra {
        root.widen(d)?;
    }
    Ok(root)
}
