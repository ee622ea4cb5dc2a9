//! `murk merge TILES... -o FULL.exr`.

use std::path::PathBuf;

use clap::Args;

use crate::error::Result;

#[derive(Args, Debug)]
pub struct MergeArgs {
    /// Tile EXRs (any order).
    #[arg(required = true)]
    pub tiles: Vec<PathBuf>,
    /// Merged EXR path.
    #[arg(short, long)]
    pub output: PathBuf,
}

pub fn run(a: MergeArgs) -> Result<i32> {
    crate::tools::merge::merge(&a.tiles, &a.output)?;
    Ok(0)
}
