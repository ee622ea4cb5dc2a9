//! The command line: clap arguments mapped onto IR settings and nothing more.
//! Every error prints as one line and exits with status 2.

pub mod convert;
pub mod direct;
pub mod info;
mod render;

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
    /// Render a scene file to a layered OpenEXR.
    Render(render::RenderArgs),
    /// Describe a .vdb, .raw, .gltf, .glb or .obj file.
    Info(info::InfoArgs),
    /// Convert .vdb → .raw (+ .raw.json sidecar) or .raw → .vdb.
    Convert(convert::ConvertArgs),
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
    }
}
