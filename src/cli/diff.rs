//! `murk diff A.exr B.exr`: exit 0 pass (or warning), 1 fail, 2 error.

use std::path::PathBuf;

use clap::Args;

use crate::error::{Error, Result};
use crate::output::exr::read::read_exr;
use crate::tools::diff::{diff, write_diff_image, DiffSettings};

/// Thresholds and defaults are OpenImageIO idiff's.
#[derive(Args, Debug)]
pub struct DiffArgs {
    pub a: PathBuf,
    pub b: PathBuf,
    /// A pixel warns when a channel differs by more than this.
    #[arg(long, default_value_t = 1e-6)]
    pub warn: f32,
    /// A pixel fails when a channel differs by more than this.
    #[arg(long, default_value_t = 1e-6)]
    pub fail: f32,
    /// ...and by more than this times the mean magnitude of the two values.
    #[arg(long, default_value_t = 0.0)]
    pub warn_relative: f32,
    #[arg(long, default_value_t = 0.0)]
    pub fail_relative: f32,
    /// Percentage of warning pixels tolerated.
    #[arg(long, default_value_t = 0.0)]
    pub warn_percent: f32,
    /// Percentage of failing pixels tolerated.
    #[arg(long, default_value_t = 0.0)]
    pub fail_percent: f32,
    /// Failing pixels tolerated whatever their error.
    #[arg(long, default_value_t = 0)]
    pub allow_failures: u64,
    /// Warn if any difference exceeds this.
    #[arg(long, default_value_t = f32::INFINITY)]
    pub hard_warn: f32,
    /// Fail if any difference exceeds this.
    #[arg(long, default_value_t = f32::INFINITY)]
    pub hard_fail: f32,
    /// Compare this layer only (`beauty` for R,G,B,A).
    #[arg(long)]
    pub layer: Option<String>,
    /// Write |A − B| per channel to this EXR.
    #[arg(long)]
    pub diff_image: Option<PathBuf>,
    /// Print the report as JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

impl DiffArgs {
    pub fn settings(&self) -> DiffSettings {
        DiffSettings {
            warn: self.warn,
            fail: self.fail,
            warn_relative: self.warn_relative,
            fail_relative: self.fail_relative,
            warn_percent: self.warn_percent,
            fail_percent: self.fail_percent,
            allow_failures: self.allow_failures,
            hard_warn: self.hard_warn,
            hard_fail: self.hard_fail,
            layer: self.layer.clone(),
        }
    }
}

pub fn run(a: DiffArgs) -> Result<i32> {
    if let Some(out) = &a.diff_image {
        crate::fs::check_extension(out, &["exr"], "--diff-image")?;
        crate::fs::refuse_overwrite(out, &[a.a.as_path(), a.b.as_path()])?;
    }
    let (ia, ib) = (read_exr(&a.a)?, read_exr(&a.b)?);
    let report = diff(&ia, &ib, &a.settings())?;
    if a.json {
        let text = serde_json::to_string_pretty(&report)
            .map_err(|e| Error::setting("json", e.to_string()))?;
        println!("{text}");
    } else {
        println!("{report}");
    }
    if let Some(out) = &a.diff_image {
        write_diff_image(out, &ia, &ib)?;
    }
    Ok(report.verdict.exit_code())
}
