//! The command line: clap arguments mapped onto IR settings and nothing more.
//! Every error prints as one line and exits with status 2.

mod cancel;
pub mod convert;
mod convert_usda;
mod diff;
mod farm;
mod frames;
pub use crate::app::{asset_root, direct, direct_levelset, direct_mesh, render_input, usd};
pub use crate::camera::framing;
pub mod info;
pub mod log;
mod merge;
mod prepass;
mod preview;
pub mod render;

use clap::{Parser, Subcommand};

use crate::error::Result;

#[derive(Parser, Debug)]
#[command(
    name = "murk",
    version,
    about = "Converter and renderer for participating media"
)]
pub struct Cli {
    /// Print nothing but errors: no progress, warnings, notes or summaries
    /// (a command's own report, `info` or `diff`, still prints).
    #[arg(long, global = true)]
    pub quiet: bool,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Render a scene file (or a .vdb/.raw/.gltf/.glb directly) to a layered OpenEXR.
    Render(Box<render::RenderArgs>),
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
    // A panic left anywhere (a bug, or a dependency's) must still end as one
    // error line: its default text and backtrace are silenced, and the guard
    // below reports it.
    crate::error::silence_panics();
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => return usage_error(&e),
    };
    match crate::error::catch_panic(|| run(cli)) {
        Ok(Ok(code)) => code,
        Ok(Err(crate::error::Error::Cancelled)) => {
            eprintln!("murk: render cancelled (Ctrl-C): nothing written");
            130
        }
        Ok(Err(e)) => {
            eprintln!("murk: error: {}", crate::error::one_line(&e.to_string()));
            2
        }
        Err(panic) => {
            eprintln!(
                "murk: error: internal error (a bug; please report it with the input): {}",
                crate::error::one_line(&panic)
            );
            2
        }
    }
}

/// clap's message in clap's own format, its first line starting with
/// `murk: error:` like every other error (help and version print as is).
fn usage_error(e: &clap::Error) -> i32 {
    if !e.use_stderr() {
        let _ = e.print();
        return 0;
    }
    let text = e.render().to_string();
    let text = text.strip_prefix("error: ").unwrap_or(&text);
    eprint!("murk: error: {text}");
    2
}

fn run(cli: Cli) -> Result<i32> {
    // One command per process: no output may replace a file it read.
    crate::fs::guard_inputs();
    log::set_quiet(cli.quiet);
    match cli.command {
        Command::Render(a) => {
            // Ctrl-C from the start: one during the load stops the render
            // before its first tile.
            cancel::flag();
            frames::run(&a)
        }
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
