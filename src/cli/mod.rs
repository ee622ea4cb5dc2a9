//! The command line: clap arguments mapped onto IR settings and nothing more.
//! Every error prints as one line and exits with status 2.

mod prepass;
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
        Command::Prepass(a) => prepass::run(a),
    }
}
