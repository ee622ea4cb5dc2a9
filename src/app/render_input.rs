//! What `murk render INPUT` renders, picked by the input's kind: a scene
//! file, or a direct render of a grid (`direct.rs`) or a glTF
//! (`direct_mesh.rs`) built from the flags.

use std::path::Path;

use super::direct::DirectArgs;
use crate::error::{Error, Result};
use crate::fs::FileKind;
use crate::scene::Scene;

/// What `murk render INPUT` renders: a scene file (.toml), or a direct
/// render of a .vdb or .raw grid or a .gltf/.glb scene built from the flags.
pub fn load_render_input(
    path: &Path,
    a: &DirectArgs,
    root: &crate::import::assets::AssetRoot,
) -> Result<Scene> {
    load_render_input_at(path, a, root, None)
}

/// `load_render_input` with a scene file's frame patterns at `frame`
/// (`scene_file::load_scene_at`).
pub fn load_render_input_at(
    path: &Path,
    a: &DirectArgs,
    root: &crate::import::assets::AssetRoot,
    frame: Option<i64>,
) -> Result<Scene> {
    match FileKind::of(path) {
        FileKind::Toml => {
            if let Some(f) = a.given().first() {
                return Err(Error::setting(
                    f.trim_start_matches('-'),
                    format!(
                        "{f} applies to a direct render of a .vdb/.raw/.gltf/.glb file, not to the scene file {}",
                        path.display()
                    ),
                ));
            }
            crate::import::scene_file::load_scene_at(path, root, frame)
        }
        FileKind::Vdb | FileKind::NanoVdb | FileKind::Raw => super::direct::build_scene(path, a),
        FileKind::Gltf | FileKind::Glb => super::direct_mesh::build_scene(path, a, root),
        k => Err(Error::invalid(
            path,
            "extension",
            format!("{:?}: render takes a .toml scene, a USD stage (.usd, .usda, .usdc, .usdz), a .vdb, a .nvdb, a .raw (with .raw.json sidecar), a .gltf or a .glb", k.extension()),
        )),
    }
}
