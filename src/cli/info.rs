//! `murk info FILE`: the command line of `app::info`, which collects the
//! report (also the Python API's `murk.info`).

use std::path::PathBuf;

use clap::Args;

use crate::app::info::{collect, json, text};
use crate::error::{Error, Result};

#[derive(Args, Debug)]
pub struct InfoArgs {
    /// A .vdb, .nvdb, .raw (with its .raw.json sidecar), .gltf, .glb or .obj file, a scene file (.toml), or a USD stage.
    pub file: PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
    /// VDB, NanoVDB: also decode the values (ranges, level-set interiors, exact
    /// memory); without it only metadata and node masks are read.
    #[arg(long)]
    pub stats: bool,
    /// Scene files and USD stages: also read assets from under DIR, as
    /// render does (default: only the input's folder; repeatable).
    #[arg(long, value_name = "DIR")]
    pub asset_root: Vec<PathBuf>,
    /// USD stage flags (--frame: the time code read).
    #[command(flatten)]
    pub usd: crate::app::usd::UsdArgs,
}

pub fn run(a: InfoArgs) -> Result<i32> {
    if a.usd.camera.is_some() && crate::fs::FileKind::of(&a.file).is_usd() {
        return Err(Error::setting(
            "camera",
            "--camera applies to render, not to info",
        ));
    }
    let info = collect(&a.file, a.stats, &a.usd, &a.asset_root)?;
    let out = if a.json { json(&info) } else { text(&info) };
    super::print_stdout(&out)?;
    Ok(0)
}
