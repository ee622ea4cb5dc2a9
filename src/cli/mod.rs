//! The command line: clap arguments mapped onto IR settings and nothing more.
//! Every error prints as one line and exits with status 2.

pub mod convert;
mod convert_usda;
mod diff;
pub mod direct;
pub mod direct_mesh;
mod farm;
pub mod framing;
pub mod info;
mod merge;
mod prepass;
mod preview;
mod render;
pub mod usd;

use clap::{Parser, Subcommand};

use crate::error::Result;

#[derive(Parser, Debug)]
#[command(
    name = "murk",
    version,
    about = "Converter and renderer for participating media"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Render a scene file (or a .vdb/.raw/.gltf/.glb directly) to a layered OpenEXR.
    Render(render::RenderArgs),
    /// Describe a .vdb, .raw, .gltf, .glb, .obj file or a USD stage.
    Info(info::InfoArgs),
    /// Convert .vdb → .raw (+ .raw.json sidecar), .raw → .vdb, .vdb (sequence) or .toml → .usda.
    Convert(convert::ConvertArgs),
    /// Compare two EXRs per layer and channel (exit 0 pass, 1 fail, 2 error).
    Diff(diff::DiffArgs),
    /// Assemble farm tiles into one EXR.
    Merge(merge::MergeArgs),
    /// Write a PNG contact sheet with one panel per EXR layer.
    Preview(preview::PreviewArgs),
    /// Write job descriptions (OpenJD, Slurm, Kubernetes) for a tiled render.
    Farm(farm::FarmArgs),
    /// Compute the subsurface (dipole) pre-pass of a scene once, for `render --prepass`.
    Prepass(prepass::PrepassArgs),
}

/// Run the CLI; returns the process exit status.
pub fn main() -> i32 {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return code;
        }
    };
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("murk: error: {e}");
            2
        }
    }
}

fn run(cli: Cli) -> Result<i32> {
    match cli.command {
        Command::Render(a) => render::run(a),
        Command::Info(a) => info::run(a),
        Command::Convert(a) => convert::run(a),
        Command::Diff(a) => diff::run(a),
        Command::Merge(a) => merge::run(a),
        Command::Preview(a) => preview::run(a),
        Command::Farm(a) => farm::run(a),
        Command::Prepass(a) => prepass::run(a),
    }
}

/// Write a command's report to stdout. A reader that closed the pipe early
/// (`murk info … | head`) has taken what it wanted: not an error, and no
/// panic as `println!` gives.
pub(crate) fn print_stdout(text: &str) -> Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
            Err(crate::error::Error::io("stdout", e))
        }
        _ => Ok(()),
    }
}
