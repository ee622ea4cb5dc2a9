//! `murk render SCENE -o OUT.exr`.

use std::path::PathBuf;

use clap::Args;

use crate::app::frame::{CacheSummary, Frame, FrameOptions};
use crate::error::{Error, Result};
use crate::output::exr::flat::write_exr;
use crate::render::RenderSettings;
use crate::scene::{Handedness, Scene};

fn parse_handedness(s: &str) -> std::result::Result<Handedness, String> {
    s.parse()
}

// These comments are the --help text, where `[x]` is a default, not a link.
#[allow(rustdoc::broken_intra_doc_links)]
#[derive(Args, Debug, Clone)]
pub struct RenderArgs {
    /// Scene file (.toml), a USD stage (.usd, .usda, .usdc, .usdz), or a .vdb / .raw grid to render directly.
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
    /// Random numbers: stratified (default) or independent (overrides film.sampler).
    #[arg(long, value_enum)]
    pub sampler: Option<crate::sampler::SamplerKind>,
    /// Crop window as fractions X0,X1,Y0,Y1 (pbrt's cropwindow).
    #[arg(long, value_parser = parse_crop)]
    pub crop: Option<[f32; 4]>,
    /// Write 16-bit half floats instead of 32-bit floats.
    #[arg(long)]
    pub half: bool,
    /// Print pbrt-style counters after the render: camera samples, march steps and shadow rays.
    #[arg(long)]
    pub stats: bool,
    /// Camera handedness, overriding the scene's: right (USD, glTF, DCCs) or left (pbrt).
    #[arg(long, value_parser = parse_handedness)]
    pub handedness: Option<Handedness>,
    /// Exposure in stops, overriding `[camera] exposure`: radiance layers × 2^STOPS.
    #[arg(long, allow_hyphen_values = true)]
    pub exposure: Option<f32>,
    /// Multiplies every march step (overrides integrator.step_rate; default
    /// 1: half a voxel per camera step when no step is given).
    #[arg(long, allow_hyphen_values = true)]
    pub step_rate: Option<f32>,
    /// Direct-render flags (.vdb/.raw input), see cli/direct.rs.
    #[command(flatten)]
    pub direct: super::direct::DirectArgs,
    /// USD stage flags (--frame, --camera), see cli/usd.rs.
    #[command(flatten)]
    pub usd: super::usd::UsdArgs,
    /// Farm tile: the 0-based I-th of N row bands as `I/N`, or only `N`
    /// with --tile-env. `{tile}` in --output becomes I.
    #[arg(long, conflicts_with = "crop")]
    pub tile: Option<String>,
    /// Environment variable holding the tile index I (SLURM_ARRAY_TASK_ID,
    /// JOB_COMPLETION_INDEX, a farm's task index).
    #[arg(long, requires = "tile")]
    pub tile_env: Option<String>,
    /// Reuse the subsurface pre-pass written by `murk prepass` (same scene and seed).
    #[arg(long)]
    pub prepass: Option<PathBuf>,
    /// Also read assets from under DIR (default: only the input's folder;
    /// repeatable).
    #[arg(long, value_name = "DIR")]
    pub asset_root: Vec<PathBuf>,
    /// Write `<aov>.<group>` layers per light group (`[film] light_groups`).
    #[arg(long)]
    pub light_groups: bool,
    /// Write CryptoObject and CryptoMaterial layers (`[film] cryptomatte`).
    #[arg(long)]
    pub cryptomatte: bool,
    /// Write the `motion` AOV: screen-space motion vectors in pixels per
    /// frame, as Nuke's VectorBlur reads them (`[film] motion_vectors`).
    #[arg(long)]
    pub motion_vectors: bool,
    /// Also write a deep scanline EXR here (emission and single integrators).
    #[arg(long)]
    pub deep: Option<PathBuf>,
    /// Most samples per deep pixel (overrides film.deep_samples, default 32).
    #[arg(long)]
    pub deep_samples: Option<u32>,
    /// Render frames FIRST-LAST[xSTEP] in this process (a stage's time
    /// codes; a scene file's or grid's #### / $F4 paths); --output needs a
    /// #### pattern.
    #[arg(long, conflicts_with = "frame")]
    pub frames: Option<String>,
    /// With --frames: render only the chunk of SIZE frames whose 0-based
    /// index is in --chunk-env (farm tasks).
    #[arg(long, value_name = "SIZE", requires_all = ["frames", "chunk_env"])]
    pub chunk: Option<u64>,
    /// Environment variable holding the chunk index (SLURM_ARRAY_TASK_ID,
    /// JOB_COMPLETION_INDEX).
    #[arg(long, requires = "chunk")]
    pub chunk_env: Option<String>,
    /// Write the render time (murk:renderTime) and owner into the EXR
    /// header; without it the same render gives the same bytes.
    #[arg(long)]
    pub provenance: bool,
    /// Render even when the estimated march steps exceed the work limit (1e12).
    #[arg(long)]
    pub no_work_limit: bool,
    /// Turn motion blur off: the shutter closes on the frame (one instant).
    #[arg(long)]
    pub no_motion: bool,
    /// The shutter as OPEN,CLOSE in frames from the frame (`[camera]
    /// shutter`; e.g. -0.25,0.25 for a 180° shutter centred on the frame).
    #[arg(long, allow_hyphen_values = true, value_name = "OPEN,CLOSE")]
    pub shutter: Option<String>,
}

/// The tile of `--tile`/`--tile-env`, its pixel window and output path.
fn tile_of(
    a: &RenderArgs,
    width: u32,
    height: u32,
) -> Result<Option<(crate::tools::farm::TileIndex, [u32; 4], PathBuf)>> {
    let Some(t) = &a.tile else { return Ok(None) };
    // Every task of an array runs the same command: without {tile} in the
    // output they would all write, and overwrite, one file.
    if a.tile_env.is_some() && !a.output.to_string_lossy().contains("{tile}") {
        return Err(Error::setting(
            "output",
            format!(
                "{} needs {{tile}} with --tile-env (e.g. tile_{{tile}}.exr)",
                a.output.display()
            ),
        ));
    }
    let t =
        crate::tools::farm::tile_from_args(t, a.tile_env.as_deref(), |k| std::env::var(k).ok())?;
    let window = t.window(width, height)?;
    Ok(Some((
        t,
        window,
        crate::tools::farm::tile_path(&a.output, t),
    )))
}

fn parse_crop(s: &str) -> std::result::Result<[f32; 4], String> {
    let v: Vec<f32> = s
        .split(',')
        .map(|x| x.trim().parse::<f32>().map_err(|e| format!("{x:?}: {e}")))
        .collect::<std::result::Result<_, _>>()?;
    <[f32; 4]>::try_from(v).map_err(|v| format!("needs 4 numbers X0,X1,Y0,Y1, got {}", v.len()))
}

/// `--shutter OPEN,CLOSE` as [open, close] (unchecked: `validate_shutter`).
fn parse_shutter(s: &str) -> Result<[f32; 2]> {
    let v: Vec<Option<f32>> = s.split(',').map(|x| x.trim().parse().ok()).collect();
    let [Some(open), Some(close)] = v[..] else {
        return Err(Error::setting(
            "shutter",
            format!("wants OPEN,CLOSE in frames (e.g. -0.25,0.25), got {s:?}"),
        ));
    };
    Ok([open, close])
}

/// The shutter `--shutter` or `--no-motion` sets (None: the input's), which
/// a stage reads its time samples over.
pub fn shutter_of(a: &RenderArgs) -> Result<Option<[f32; 2]>> {
    if a.no_motion {
        return Ok(Some([0.0; 2]));
    }
    a.shutter.as_deref().map(parse_shutter).transpose()
}

/// The scene `render` draws: the input as loaded (`frames::load_input`)
/// with the camera flags applied, its warnings printed.
pub fn finish_scene(a: &RenderArgs, mut scene: Scene) -> Result<Scene> {
    if let Some(h) = a.handedness {
        scene.camera.handedness = h;
    }
    if let Some(k) = a.sampler {
        scene.film.sampler = k;
    }
    if let Some(e) = a.exposure {
        scene.camera.exposure = e;
        scene.camera.validate().map_err(|e| match e {
            Error::Setting { message, .. } => Error::setting("exposure", message),
            other => other,
        })?;
    }
    if let Some(r) = a.step_rate {
        scene.integrator.step_rate = r;
        scene.integrator.validate().map_err(|e| match e {
            Error::Setting { message, .. } => Error::setting("step-rate", message),
            other => other,
        })?;
    }
    if let Some(s) = &a.shutter {
        scene.camera.shutter = parse_shutter(s)?;
        crate::scene::motion::validate_shutter(scene.camera.shutter, scene.camera.fps).map_err(
            |e| match e {
                Error::Setting { message, .. } => Error::setting("shutter", message),
                other => other,
            },
        )?;
    }
    if a.no_motion {
        scene.camera.shutter = [0.0; 2];
    }
    scene.film.light_groups |= a.light_groups;
    scene.film.cryptomatte |= a.cryptomatte;
    scene.film.motion_vectors |= a.motion_vectors;
    if let Some(n) = a.deep_samples {
        scene.film.deep_samples = n;
        scene.film.validate().map_err(|e| match e {
            Error::Setting { message, .. } => Error::setting("deep-samples", message),
            other => other,
        })?;
    }
    for w in &scene.warnings {
        super::log::warning(w);
    }
    for n in &scene.notes {
        super::log::note(n);
    }
    Ok(scene)
}

/// Render `scene` with `a`, whose paths are the frame's (`frames::at_frame`);
/// `start` is when the frame began (its load included).
pub fn render_frame(a: &RenderArgs, scene: Scene, start: std::time::Instant) -> Result<()> {
    let load = start.elapsed();
    let tile = tile_of(a, scene.film.width, scene.film.height)?;
    let rs = RenderSettings {
        spp: a.spp.unwrap_or(scene.film.spp),
        seed: a.seed.unwrap_or(scene.film.seed),
        crop: a.crop,
        window: tile.as_ref().map(|t| t.1),
    };
    rs.validate_frame(scene.film.width, scene.film.height)?;
    let work = crate::render::work::estimate(&scene, &rs);
    if !a.no_work_limit {
        work.check(&a.scene)?;
    }
    let output = tile.as_ref().map_or(a.output.clone(), |t| t.2.clone());
    crate::fs::check_output_dir(&output)?;
    crate::fs::check_extension(&output, &["exr"], "render")?;
    let mut inputs = vec![a.scene.as_path()];
    inputs.extend(a.prepass.as_deref());
    crate::fs::refuse_overwrite(&output, &inputs)?;
    let deep = a.deep.as_ref().map(|d| match &tile {
        Some((t, _, _)) => crate::tools::farm::tile_path(d, *t),
        None => d.clone(),
    });
    if let Some(d) = &deep {
        crate::fs::check_output_dir(d)?;
        crate::fs::check_extension(d, &["exr"], "render --deep")?;
        crate::fs::refuse_overwrite(d, &inputs)?;
        if *d == output {
            return Err(Error::setting("deep", "is the same path as --output"));
        }
    }
    let pixels = tile
        .as_ref()
        .map_or(scene.film.width * scene.film.height, |t| {
            let [x0, x1, y0, y1] = t.1;
            (x1 - x0) * (y1 - y0)
        });
    let progress = super::log::Progress::new(pixels as u64);
    let opts = FrameOptions {
        threads: a.threads,
        prepass: a.prepass.clone(),
        deep_samples: deep.as_ref().map(|_| scene.film.deep_samples as usize),
    };
    let frame = crate::app::frame::render_frame(
        &scene,
        &rs,
        &opts,
        &|d, t| progress.update(d, t),
        super::cancel::flag(),
    )?;
    progress.finish();
    let Frame {
        film,
        deep: deep_image,
        stats,
        mut meta,
        shadow_cache,
        cache_outcomes,
        steps: step_stats,
    } = frame;
    if a.provenance {
        meta.render_seconds = Some(start.elapsed().as_secs_f32());
        meta.owner = owner();
    }
    if let Some((t, _, _)) = &tile {
        meta.extra.push((
            crate::output::exr::flat::ATTR_TILE.to_string(),
            t.to_string(),
        ));
    }
    let full = (scene.film.width, scene.film.height);
    let cache_stats = shadow_cache.as_ref().map(cache_stats);
    // The grids (render_frame freed the prepared medium's share) are freed
    // before the EXR's channel buffers exist: peak memory is the larger of
    // the two phases, not their sum.
    drop(scene);
    if a.half {
        if let Some((n, ch, x, y, v)) = crate::output::exr::flat::half_overflow(&film) {
            eprintln!(
                "murk: warning: {}: --half: {n} value(s) above {}, the largest half (the first: \
                 {ch} = {v:e} at pixel ({x}, {y})), are stored as {}, not as infinity; render \
                 without --half to keep them",
                output.display(),
                crate::output::exr::flat::HALF_MAX,
                crate::output::exr::flat::HALF_MAX
            );
        }
    }
    // write_exr renders into a temp file and renames it: a re-run task
    // replaces its tile whole, a killed one leaves none.
    write_exr(&output, &film, &meta, a.half)?;
    if let (Some(d), Some(img)) = (&deep, &deep_image) {
        crate::output::exr::deep::write_deep(d, img, &meta, a.half)?;
        super::log::info(&format!("murk: wrote {}: deep", d.display()));
    }
    let of = if (film.width(), film.height()) == full {
        String::new()
    } else {
        format!(" of {}x{}", full.0, full.1)
    };
    super::log::info(&format!(
        "murk: wrote {}: {}x{}{of}, {} spp, {:.2} s",
        output.display(),
        film.width(),
        film.height(),
        rs.spp,
        start.elapsed().as_secs_f64()
    ));
    if a.stats {
        // pbrt's end-of-render statistics, per camera sample.
        let per = |n: u64| n as f64 / stats.samples.max(1) as f64;
        super::log::info(&format!(
            "murk: stats: {} camera samples, {} march steps ({:.1} per sample), {} shadow rays ({:.1} per sample)",
            stats.samples,
            stats.steps,
            per(stats.steps),
            stats.shadow_rays,
            per(stats.shadow_rays)
        ));
        super::log::info(&format!(
            "murk: stats: load {:.3} s (the scene and its grids, decoded on {} threads)",
            load.as_secs_f64(),
            a.threads.unwrap_or_else(rayon::current_num_threads)
        ));
        super::log::info(&step_stats);
        if let Some(line) = cache_stats {
            super::log::info(&line);
        }
        for line in crate::integrator::shadow_cache::budget::describe(&cache_outcomes) {
            super::log::info(&format!("murk: stats: {line}"));
        }
        if a.frames.is_some() {
            let g = crate::import::grid_cache::stats();
            super::log::info(&format!(
                "murk: stats: grids {} decoded, {} reused from earlier frames",
                g.loaded, g.reused
            ));
        }
        super::log::info(&format!(
            "murk: stats: work estimate {:.2e} march steps (limit {:e}; render::work)",
            work.steps,
            crate::limits::MAX_WORK_STEPS
        ));
    }
    Ok(())
}

/// The OpenEXR `owner` of `--provenance`: the login name, if known.
fn owner() -> Option<String> {
    ["USER", "LOGNAME", "USERNAME"]
        .iter()
        .find_map(|k| std::env::var(k).ok().filter(|v| !v.is_empty()))
}

/// `--stats`' line on the shadow cache: its lattice and its deep shadow
/// maps, whichever it holds.
fn cache_stats(c: &CacheSummary) -> String {
    let levels: Vec<String> = c
        .levels
        .iter()
        .map(|(k, e)| format!("{k} per cell edge, probed error {:.3} %", 100.0 * e))
        .collect();
    let (maps, lines, samples) = c.maps;
    let parts: Vec<String> = [
        (c.points > 0).then(|| format!("{} points per light ({})", c.points, levels.join("; "))),
        (maps > 0).then(|| {
            format!(
                "deep shadow maps for {maps} lights (filled {} of {} lines, {} of {} samples)",
                lines[0], lines[1], samples[0], samples[1]
            )
        }),
    ]
    .into_iter()
    .flatten()
    .collect();
    let held = if parts.is_empty() {
        "empty".to_string()
    } else {
        parts.join(", ")
    };
    format!(
        "murk: stats: shadow cache {held}, {:.1} MB",
        c.memory_bytes as f64 / 1e6
    )
}
