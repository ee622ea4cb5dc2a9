//! `murk farm SCENE --tiles N --out-dir DIR`: job descriptions for existing
//! schedulers (see `crate::tools::farm`); nothing is submitted or scheduled here.

use std::path::{Path, PathBuf};

use clap::Args;

use crate::error::{Error, Result};
use crate::tools::farm::{write_farm, FarmJob};

#[derive(Args, Debug)]
pub struct FarmArgs {
    /// Scene file (.toml).
    pub scene: PathBuf,
    /// Number of row-band tiles (render tasks) of one frame.
    #[arg(long, required_unless_present = "frames", conflicts_with = "frames")]
    pub tiles: Option<u32>,
    /// A sequence FIRST-LAST[xSTEP] instead of tiles: one task per --chunk
    /// frames (the scene's asset paths hold #### patterns).
    #[arg(long)]
    pub frames: Option<String>,
    /// Frames per task with --frames [1].
    #[arg(long, requires = "frames", value_name = "N")]
    pub chunk: Option<u64>,
    /// Folder for the job files, the tiles and the merged `full.exr`.
    #[arg(long)]
    pub out_dir: PathBuf,
    /// Samples per pixel passed to every task.
    #[arg(long)]
    pub spp: Option<u32>,
    /// Seed passed to every task.
    #[arg(long)]
    pub seed: Option<u64>,
    /// murk binary the tasks run (default: this one).
    #[arg(long)]
    pub murk: Option<PathBuf>,
    /// Container image of the Kubernetes Jobs.
    #[arg(long, default_value = "murk:latest")]
    pub image: String,
    /// PersistentVolumeClaim holding the scene and the output folder.
    #[arg(long, default_value = "murk-data")]
    pub pvc: String,
    /// Where the pods mount the claim (default: the deepest folder holding
    /// both the scene and the output folder).
    #[arg(long)]
    pub mount: Option<PathBuf>,
    /// Also read assets from under DIR (passed on to every task).
    #[arg(long, value_name = "DIR")]
    pub asset_root: Vec<PathBuf>,
}

fn absolute(p: &Path) -> Result<PathBuf> {
    std::path::absolute(p).map_err(|e| Error::io(p, e))
}

fn common_ancestor(a: &Path, b: &Path) -> PathBuf {
    a.components()
        .zip(b.components())
        .take_while(|(x, y)| x == y)
        .map(|(x, _)| x)
        .collect()
}

pub fn run(a: FarmArgs) -> Result<i32> {
    // Load once so a broken scene fails here, not on N farm nodes.
    let root = super::asset_root(&a.scene, &a.asset_root)?;
    let frames = match &a.frames {
        None => None,
        Some(spec) => {
            let range = crate::sequence::FrameRange::parse(spec, "frames")?;
            let chunk = a.chunk.unwrap_or(1);
            if chunk == 0 {
                return Err(Error::setting("chunk", "must be at least 1 frame"));
            }
            let text = crate::fs::read_text(&a.scene)?;
            if !crate::import::scene_file::has_frame_patterns(&text, &a.scene)? {
                return Err(Error::setting(
                    "frames",
                    format!(
                        "{} has no asset path with a frame pattern (#### or $F4): every frame would be the same",
                        a.scene.display()
                    ),
                ));
            }
            Some(crate::tools::farm::frames::FrameChunks { range, chunk })
        }
    };
    let first = frames.map(|f| f.range.first);
    let scene = crate::import::scene_file::load_scene_at(&a.scene, &root, first)?;
    let tiles = a.tiles.unwrap_or(1);
    if tiles == 0 || tiles > scene.film.height {
        return Err(Error::setting(
            "tiles",
            format!(
                "must be in 1..={} (the image's rows), got {tiles}",
                scene.film.height
            ),
        ));
    }
    let scene_path = absolute(&a.scene)?;
    let out_dir = absolute(&a.out_dir)?;
    let murk = match a.murk {
        Some(m) => absolute(&m)?,
        None => std::env::current_exe().map_err(|e| Error::io("murk", e))?,
    };
    let mount = match a.mount {
        Some(m) => absolute(&m)?,
        None => common_ancestor(scene_path.parent().unwrap_or(&scene_path), &out_dir),
    };
    let job = FarmJob {
        murk,
        scene: scene_path,
        tiles,
        out_dir,
        spp: a.spp,
        seed: a.seed,
        image: a.image,
        pvc: a.pvc,
        mount,
        // A sequence lights each frame in its own render.
        prepass: frames.is_none() && scene.uses_dipole(),
        frames,
        asset_roots: a
            .asset_root
            .iter()
            .map(|r| absolute(r))
            .collect::<Result<_>>()?,
    };
    for p in write_farm(&job)? {
        super::log::result_line(&p.display().to_string())?;
    }
    Ok(0)
}
