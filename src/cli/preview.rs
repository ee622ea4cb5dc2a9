//! `murk preview OUT.exr -o sheet.png`.

use std::path::PathBuf;

use clap::Args;

use crate::error::Result;

#[derive(Args, Debug)]
pub struct PreviewArgs {
    /// EXR to preview.
    pub input: PathBuf,
    /// Contact-sheet PNG path.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Exposure in stops: colour layers are scaled by 2^exposure before sRGB.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub exposure: f32,
}

pub fn run(a: PreviewArgs) -> Result<i32> {
    crate::tools::preview::preview(&a.input, &a.output, a.exposure)?;
    Ok(0)
}
