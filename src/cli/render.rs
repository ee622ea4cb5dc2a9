//! `murk render SCENE -o OUT.exr`.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::Mutex;

use clap::Args;

use crate::error::{Error, Result};
use crate::output::exr::{write_exr, ExrMetadata};
use crate::render::{render, Prepared, RenderSettings};

#[derive(Args, Debug)]
pub struct RenderArgs {
    /// Scene file (.toml).
    pub scene: PathBuf,
    /// Output EXR path.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Samples per pixel (overrides film.spp).
    #[arg(long)]
    pub spp: Option<u32>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Random seed (overrides film.seed).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Crop window as fractions X0,X1,Y0,Y1 (pbrt's cropwindow).
    #[arg(long, value_parser = parse_crop)]
    pub crop: Option<[f32; 4]>,
    /// Write 16-bit half floats instead of 32-bit floats.
    #[arg(long)]
    pub half: bool,
    /// Reuse the subsurface pre-pass written by `murk prepass` (same scene and seed).
    #[arg(long)]
    pub prepass: Option<PathBuf>,
}

fn parse_crop(s: &str) -> std::result::Result<[f32; 4], String> {
    let v: Vec<f32> = s
        .split(',')
        .map(|x| x.trim().parse::<f32>().map_err(|e| format!("{x:?}: {e}")))
        .collect::<std::result::Result<_, _>>()?;
    <[f32; 4]>::try_from(v).map_err(|v| format!("needs 4 numbers X0,X1,Y0,Y1, got {}", v.len()))
}

/// A rayon pool of `threads` workers (all cores when None).
pub fn pool(threads: Option<usize>) -> Result<rayon::ThreadPool> {
    if threads == Some(0) {
        return Err(Error::setting("threads", "must be at least 1"));
    }
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()
        .map_err(|e| Error::setting("threads", e.to_string()))
}

/// Progress on stderr: a bar with ETA on a terminal, else one parseable
/// `progress: 37.5%` line per whole percent (for farm log parsers).
pub struct Progress {
    bar: Option<indicatif::ProgressBar>,
    last: Mutex<i64>,
}

impl Progress {
    pub fn new(total: u64) -> Self {
        let bar = std::io::stderr().is_terminal().then(|| {
            let b = indicatif::ProgressBar::new(total);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{bar:40} {percent:>3}% {elapsed_precise} ETA {eta}",
                )
                .expect("static template"),
            );
            b
        });
        Progress {
            bar,
            last: Mutex::new(-1),
        }
    }

    pub fn update(&self, done: u64, total: u64) {
        match &self.bar {
            Some(b) => b.set_position(done),
            None => {
                let pct = done as f64 * 100.0 / total.max(1) as f64;
                let mut last = self.last.lock().expect("progress lock");
                if pct.floor() as i64 > *last {
                    *last = pct.floor() as i64;
                    eprintln!("progress: {pct:.1}%");
                }
            }
        }
    }

    pub fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

pub fn run(a: RenderArgs) -> Result<i32> {
    let scene = crate::import::scene_file::load_scene(&a.scene)?;
    let rs = RenderSettings {
        spp: a.spp.unwrap_or(scene.film.spp),
        seed: a.seed.unwrap_or(scene.film.seed),
        crop: a.crop,
        window: None,
    };
    rs.validate()?;
    check_output_dir(&a.output)?;
    let pool = pool(a.threads)?;
    // The subsurface pre-pass runs on the same pool and seed as the render.
    let prep = pool.install(|| Prepared::with_prepass(&scene, rs.seed, a.prepass.as_deref()))?;
    let progress = Progress::new((prep.width * prep.height) as u64);
    let (film, _stats) = pool.install(|| render(&prep, &rs, &|d, t| progress.update(d, t)))?;
    progress.finish();
    let meta = exr_metadata(&prep, &rs);
    write_exr(&a.output, &film, &meta, a.half)?;
    Ok(0)
}

/// Fail before rendering when the output folder does not exist.
pub fn check_output_dir(out: &std::path::Path) -> Result<()> {
    let dir = match out.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => std::path::Path::new("."),
    };
    if !dir.is_dir() {
        return Err(Error::io(
            out,
            std::io::Error::new(std::io::ErrorKind::NotFound, "output folder does not exist"),
        ));
    }
    Ok(())
}

/// The EXR header of a render: camera matrices (row-major), spp, seed,
/// version and scene hash.
pub fn exr_metadata(prep: &Prepared, rs: &RenderSettings) -> ExrMetadata {
    ExrMetadata {
        world_to_camera: prep.camera.world_to_camera().transpose().to_cols_array_2d(),
        world_to_ndc: prep.camera.world_to_ndc().transpose().to_cols_array_2d(),
        spp: rs.spp,
        seed: rs.seed,
        murk_version: env!("CARGO_PKG_VERSION").to_string(),
        scene_hash: prep.hash,
        extra: Vec::new(),
    }
}
