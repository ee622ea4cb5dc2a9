//! One frame of a loaded scene, from settings to a film and its EXR
//! header: the worker pool, the subsurface pre-pass and the tile loop, as
//! `murk render` and the Python API both run them. Writing is the
//! caller's: the CLI writes the EXR, Python hands the film out as arrays
//! (and writes the same bytes when asked).

use std::sync::atomic::AtomicBool;

use crate::error::{Error, Result};
use crate::film::Film;
use crate::integrator::shadow_cache::Outcomes;
use crate::output::deep::DeepImage;
use crate::output::exr::flat::{ExrMetadata, ATTR_EXPOSURE, ATTR_SAMPLER};
use crate::render::{render_cancellable, Prepared, RenderSettings, RenderStats};
use crate::scene::Scene;

/// How to run a frame besides its `RenderSettings`: plain settings,
/// mapped 1:1 from `murk render`'s `--threads`, `--prepass` and
/// `--deep`/`--deep-samples`, and from `murk.render`'s arguments.
#[derive(Clone, Debug, Default)]
pub struct FrameOptions {
    /// Worker threads [all cores].
    pub threads: Option<usize>,
    /// A pre-pass written by `murk prepass` to reuse.
    pub prepass: Option<std::path::PathBuf>,
    /// Most samples per deep pixel, when a deep image is wanted.
    pub deep_samples: Option<usize>,
}

/// A rendered frame.
pub struct Frame {
    pub film: Film,
    pub deep: Option<DeepImage>,
    pub stats: RenderStats,
    /// The header of the frame's EXR (`exr_metadata`).
    pub meta: ExrMetadata,
    /// The shadow cache the frame used, if any.
    pub shadow_cache: Option<CacheSummary>,
    /// What the cache did per volume and light (`shadow_cache::budget::describe`).
    pub cache_outcomes: Outcomes,
    /// `--stats`' line on the march steps (`step_stats`).
    pub steps: String,
}

/// What `--stats` says of a shadow cache.
#[derive(Clone, Debug)]
pub struct CacheSummary {
    /// Lattice points per light.
    pub points: usize,
    /// Per region with a lattice: points per cell edge and probed error.
    pub levels: Vec<(i32, f32)>,
    pub memory_bytes: usize,
    /// Deep shadow maps: lights mapped, then their lines and samples
    /// filled by the render (they fill lazily) and in all.
    pub maps: (usize, [usize; 2], [usize; 2]),
}

/// A rayon pool of `threads` workers (all cores when None).
pub fn pool(threads: Option<usize>) -> Result<rayon::ThreadPool> {
    if threads == Some(0) {
        return Err(Error::setting("threads", "must be at least 1"));
    }
    if let Some(n) = threads.filter(|&n| n > crate::limits::MAX_THREADS) {
        return Err(Error::setting(
            "threads",
            format!("{n} is more than {}", crate::limits::MAX_THREADS),
        ));
    }
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()
        .map_err(|e| Error::setting("threads", e.to_string()))
}

/// Render `scene` with `rs`; `progress(done, total)` counts first the
/// shadow cache's lattice points as it is built (when one is), then the
/// pixels: a new total starts a new phase. Setting `cancel` stops the render
/// (`Error::Cancelled`). The prepared
/// state (grids, caches) is freed before this returns, so a caller that
/// then drops the scene holds only the film while it writes.
pub fn render_frame(
    scene: &Scene,
    rs: &RenderSettings,
    o: &FrameOptions,
    progress: &(dyn Fn(u64, u64) + Sync),
    cancel: &AtomicBool,
) -> Result<Frame> {
    let pool = pool(o.threads)?;
    // The subsurface pre-pass runs on the same pool and seed as the render.
    let prep = pool.install(|| Prepared::for_render(scene, rs, o.prepass.as_deref(), progress))?;
    let (film, deep, stats) =
        pool.install(|| render_cancellable(&prep, rs, o.deep_samples, progress, cancel))?;
    let shadow_cache = prep.shadow_cache().map(|c| CacheSummary {
        points: c.points,
        levels: c.levels.iter().flatten().copied().collect(),
        memory_bytes: c.memory_bytes(),
        maps: c
            .maps
            .iter()
            .flatten()
            .fold((0, [0; 2], [0; 2]), |(n, l, s), m| {
                let (fl, fs) = m.filled();
                (
                    n + 1,
                    [l[0] + fl, l[1] + m.used_lines],
                    [s[0] + fs, s[1] + m.samples()],
                )
            }),
    });
    Ok(Frame {
        film,
        deep,
        stats,
        meta: exr_metadata(&prep, rs),
        shadow_cache,
        cache_outcomes: prep.state.cache_outcomes().clone(),
        steps: step_stats(&prep),
    })
}

/// `--stats`' line on the march steps: the rule and, for voxel-derived
/// steps, their length in the finest volume.
pub fn step_stats(prep: &Prepared) -> String {
    use crate::volume::Step;
    let it = &prep.integrator;
    let medium = &prep.world.medium;
    let one = |s: Step| match s {
        Step::World(l) => format!("{l} world units"),
        Step::Voxels(k) => {
            let l = medium.finest_step(s);
            if l.is_finite() {
                format!("{k} voxels ({l:.4e} world units in the finest volume)")
            } else {
                format!("{k} voxels")
            }
        }
    };
    let flow = [
        medium.describe_camera_flow(),
        crate::integrator::single::flow::describe_shadows(&prep.state.flow_shadows()),
    ]
    .into_iter()
    .filter(|s| !s.is_empty())
    .collect::<Vec<_>>()
    .join("; ");
    format!(
        "murk: stats: march step {}, shadow step {} (step_rate {}){}{flow}",
        one(it.march_step()),
        one(it.shadow_march_step()),
        it.step_rate,
        if flow.is_empty() { "" } else { "; " },
    )
}

/// The EXR header of a render: camera matrices (row-major; OpenEXR's
/// camera space, `Camera::world_to_camera`), spp, seed, version, scene hash
/// and exposure.
pub fn exr_metadata(prep: &Prepared, rs: &RenderSettings) -> ExrMetadata {
    ExrMetadata {
        world_to_camera: prep.camera.world_to_camera().transpose().to_cols_array_2d(),
        world_to_ndc: prep.camera.world_to_ndc().transpose().to_cols_array_2d(),
        spp: rs.spp,
        seed: rs.seed,
        murk_version: env!("CARGO_PKG_VERSION").to_string(),
        scene_hash: prep.hash,
        extra: vec![
            (
                ATTR_EXPOSURE.to_string(),
                prep.camera.exposure().to_string(),
            ),
            (ATTR_SAMPLER.to_string(), prep.sampler.name().to_string()),
        ],
        render_seconds: None,
        owner: None,
    }
}
