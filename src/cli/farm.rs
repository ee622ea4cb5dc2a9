//! `murk farm SCENE --tiles N --out-dir DIR`: job descriptions for existing
//! schedulers (see `crate::farm`); nothing is submitted or scheduled here.

use std::path::{Path, PathBuf};

use clap::Args;

use crate::error::{Error, Result};
use crate::farm::{write_farm, FarmJob};

#[derive(Args, Debug)]
pub struct FarmArgs {
    /// Scene file (.toml).
    pub scene: PathBuf,
    /// Number of row-band tiles (render tasks).
    #[arg(long)]
    pub tiles: u32,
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
    let scene = crate::import::scene_file::load_scene(&a.scene)?;
    if a.tiles == 0 || a.tiles > scene.film.height {
        return Err(Error::setting(
            "tiles",
            format!(
                "must be in 1..={} (the image's rows), got {}",
                scene.film.height, a.tiles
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
        tiles: a.tiles,
        out_dir,
        spp: a.spp,
        seed: a.seed,
        image: a.image,
        pvc: a.pvc,
        mount,
        prepass: scene.uses_dipole(),
    };
    for p in write_farm(&job)? {
        println!("{}", p.display());
    }
    Ok(0)
}
