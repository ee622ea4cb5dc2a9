//! The tile loop: the data window split into tiles run on rayon, each
//! pixel's samples drawn with a sampler keyed by (seed, pixel, sample) and
//! given to the integrator, the pixel's extra outputs fed alongside when on.
//! Progress goes through a callback; nothing here prints.

use std::sync::atomic::{AtomicBool, Ordering};

use rayon::prelude::*;

use super::{packets, Prepared, RenderSettings};
use crate::error::{Error, Result};
use crate::film::extras::{Extras, ExtrasTile, NoExtras, PixelExtras};
use crate::film::{AovSample, CryptoFilm, Film, PixelAccumulator, LIT_AOVS};
use crate::integrator::{li, View, VolumeResult};
use crate::output::deep::DeepImage;
use crate::sampler::Sampler;
use crate::scene::IntegratorKind;
use crate::Rgb;

/// Counters for benchmarks.
#[derive(Clone, Copy, Debug, Default)]
pub struct RenderStats {
    pub samples: u64,
    pub steps: u64,
    pub shadow_rays: u64,
}

/// Tile edge in pixels.
const TILE: u32 = 16;

/// Render the window into a film; `progress(done, total)` counts pixels.
pub fn render(
    prep: &Prepared,
    rs: &RenderSettings,
    progress: &(dyn Fn(u64, u64) + Sync),
) -> Result<(Film, RenderStats)> {
    let (film, _, stats) = render_with(prep, rs, None, progress)?;
    Ok((film, stats))
}

/// As `render`, plus a deep image of at most `deep_samples` samples per
/// pixel when asked (emission and single integrators).
pub fn render_with(
    prep: &Prepared,
    rs: &RenderSettings,
    deep_samples: Option<usize>,
    progress: &(dyn Fn(u64, u64) + Sync),
) -> Result<(Film, Option<DeepImage>, RenderStats)> {
    render_cancellable(prep, rs, deep_samples, progress, &AtomicBool::new(false))
}

/// As `render_with`, stopped when `cancel` is set: tiles not yet begun are
/// skipped, and the render ends in `Error::Cancelled` with no film. A tile
/// is the unit (about 100 ms of work at preview settings), so a cancel
/// takes effect within one tile per thread.
pub fn render_cancellable(
    prep: &Prepared,
    rs: &RenderSettings,
    deep_samples: Option<usize>,
    progress: &(dyn Fn(u64, u64) + Sync),
    cancel: &AtomicBool,
) -> Result<(Film, Option<DeepImage>, RenderStats)> {
    rs.validate_frame(prep.width, prep.height)?;
    if deep_samples.is_some() && prep.integrator.kind == IntegratorKind::Volpath {
        return Err(Error::setting(
            "deep",
            "deep output needs the emission or single integrator (volpath writes none yet)",
        ));
    }
    let window = rs.window(prep.width, prep.height);
    let [x0, x1, y0, y1] = window;
    let mut tiles = Vec::new();
    for ty in (y0..y1).step_by(TILE as usize) {
        for tx in (x0..x1).step_by(TILE as usize) {
            tiles.push([tx, (tx + TILE).min(x1), ty, (ty + TILE).min(y1)]);
        }
    }
    let total = ((x1 - x0) * (y1 - y0)) as u64;
    let done = std::sync::atomic::AtomicU64::new(0);
    // Each finished tile is copied into the film under a lock (a short
    // copy per tile), so memory holds one film, not a film's worth of tiles.
    let mut film0 = Film::new(prep.width, prep.height, window, prep.aovs());
    let n_px = film0.pixels.len();
    let ex = &prep.extras;
    film0.light_groups = ex.groups.clone();
    film0.group_pixels = vec![Rgb::ZERO; n_px * ex.groups.len() * LIT_AOVS.len()];
    if ex.cryptomatte {
        film0.crypto = Some(CryptoFilm {
            objects: ex.object_names.clone(),
            materials: ex.material_names.clone(),
            ranks: vec![Default::default(); n_px],
        });
    }
    let film = std::sync::Mutex::new(film0);
    let deep_tiles = std::sync::Mutex::new(Vec::new());
    let k = prep.camera.exposure_scale();
    let extras_on = ex.active(deep_samples);
    // The kernel was chosen when preparing; extra outputs need the general one.
    // The packet kernel writes no motion vectors.
    let packets = packets::Plan::new(prep, extras_on || prep.motion_vectors);
    let stats = tiles
        .par_iter()
        .map(|&[tx0, tx1, ty0, ty1]| {
            if cancel.load(Ordering::Relaxed) {
                return RenderStats::default();
            }
            let mut out = Vec::with_capacity(((tx1 - tx0) * (ty1 - ty0)) as usize);
            let mut stats = RenderStats::default();
            let mut ex_tile = ExtrasTile {
                deep: deep_samples
                    .map(|_| DeepImage::new(prep.width, prep.height, [tx0, tx1, ty0, ty1])),
                ..Default::default()
            };
            let tile = [tx0, tx1, ty0, ty1];
            if extras_on {
                let mut extras = PixelExtras::new(ex, deep_samples);
                render_tile(prep, rs, tile, None, &mut extras, &mut stats, |px, e| {
                    e.finish_pixel(px, rs.spp, k, &mut ex_tile);
                    out.push(*px);
                });
            } else {
                let plan = packets.as_ref();
                render_tile(prep, rs, tile, plan, &mut NoExtras, &mut stats, |px, _| {
                    out.push(*px);
                });
            }
            {
                let mut f = film
                    .lock()
                    .expect("no render thread panics holding the film");
                let w = tx1 - tx0;
                let per = f.light_groups.len() * LIT_AOVS.len();
                for (i, p) in out.iter().enumerate() {
                    let (x, y) = (tx0 + i as u32 % w, ty0 + i as u32 / w);
                    let j = f.index(x, y);
                    f.pixels[j] = *p;
                    if per > 0 {
                        f.group_pixels[j * per..(j + 1) * per]
                            .copy_from_slice(&ex_tile.groups[i * per..(i + 1) * per]);
                    }
                    if let Some(c) = &mut f.crypto {
                        c.ranks[j] = ex_tile.crypto[i];
                    }
                }
            }
            if let Some(d) = ex_tile.deep.take() {
                deep_tiles
                    .lock()
                    .expect("no render thread panics holding the deep tiles")
                    .push(d);
            }
            let n = out.len() as u64;
            let d = done.fetch_add(n, Ordering::Relaxed) + n;
            progress(d, total);
            stats
        })
        .reduce(RenderStats::default, |a, b| RenderStats {
            samples: a.samples + b.samples,
            steps: a.steps + b.steps,
            shadow_rays: a.shadow_rays + b.shadow_rays,
        });
    if cancel.load(Ordering::Relaxed) {
        return Err(Error::Cancelled);
    }
    let film = film
        .into_inner()
        .expect("no render thread panics holding the film");
    // The last guard: no render ends "successfully" with a NaN or an
    // infinity in any AOV (Z's +inf, "no surface", is a value).
    if let Some((aov, x, y, v)) = film.first_non_finite() {
        return Err(Error::setting(
            "render",
            format!(
                "AOV {} is {v} at pixel ({x}, {y}): the scene's values overflow f32 \
                 (lower the coefficients, radiances or scales)",
                aov.display_name()
            ),
        ));
    }
    let deep = match deep_samples {
        Some(_) => {
            let tiles = deep_tiles
                .into_inner()
                .expect("no render thread panics holding the deep tiles");
            Some(DeepImage::assemble(
                prep.width,
                prep.height,
                window,
                &tiles,
            )?)
        }
        None => None,
    };
    Ok((film, deep, stats))
}

/// Pixels of `tile` (`[x0, x1, y0, y1]`), row-major: each pixel's `spp`
/// samples (as packets by `plan` when given) fed through `ex`, its mean
/// exposed, then given with `ex` to `finish`.
fn render_tile<E: Extras>(
    prep: &Prepared,
    rs: &RenderSettings,
    [tx0, tx1, ty0, ty1]: [u32; 4],
    plan: Option<&packets::Plan>,
    ex: &mut E,
    stats: &mut RenderStats,
    mut finish: impl FnMut(&mut AovSample, &mut E),
) {
    let k = prep.camera.exposure_scale();
    let mut done = |acc: PixelAccumulator, ex: &mut E| {
        let mut px = acc.mean();
        // Exposure: once per pixel, the one place it applies.
        if k != 1.0 {
            px.scale_radiance(k);
        }
        finish(&mut px, ex);
    };
    if let Some(plan) = plan {
        let tile = [tx0, tx1, ty0, ty1];
        plan.sample_tile(prep, rs.seed, rs.spp, tile, stats, |acc| done(acc, ex));
        return;
    }
    let view = prep.view();
    for y in ty0..ty1 {
        for x in tx0..tx1 {
            let mut acc = PixelAccumulator::default();
            for i in 0..rs.spp {
                let mut s = Sampler::with_kind(prep.sampler, rs.seed, x, y, i);
                let (sample, v) = sample_view(prep, &view, x, y, &mut s, ex);
                acc.add(&sample);
                stats.steps += v.steps as u64;
                stats.shadow_rays += v.shadow_rays as u64;
            }
            stats.samples += rs.spp as u64;
            done(acc, ex);
        }
    }
}

/// One camera sample of pixel (`x`, `y`): jittered ray, then the integrator,
/// feeding `ex` (`NoExtras` in plain renders).
#[inline]
pub fn sample_pixel<E: Extras>(
    prep: &Prepared,
    x: u32,
    y: u32,
    s: &mut Sampler,
    ex: &mut E,
) -> (AovSample, VolumeResult) {
    sample_view(prep, &prep.view(), x, y, s, ex)
}

/// `sample_pixel` with `prep`'s view made once per tile.
#[inline]
fn sample_view<E: Extras>(
    prep: &Prepared,
    view: &View,
    x: u32,
    y: u32,
    s: &mut Sampler,
    ex: &mut E,
) -> (AovSample, VolumeResult) {
    let (jx, jy) = s.next_2d();
    let (rx, ry) = (x as f32 + jx, y as f32 + jy);
    // The lens takes its own two dimensions, only when there is one: a
    // pinhole's samples stay the ones they were.
    let ray = if prep.camera.has_lens() {
        prep.camera
            .ray_lens(rx, ry, s.get_2d(crate::sampler::dim::LENS))
    } else {
        prep.camera.ray(rx, ry)
    };
    let (ray, tmax, near) = prep.clipped(ray);
    // Motion blur: the sample's time from its own dimension, drawn only
    // when something moves, so a still scene's samples stay the ones they
    // were (docs/dev/conventions.md#shutter). Clipping happened in the
    // frame's pose, which the camera's motion carries along.
    let (ray, at) = if prep.moves {
        let at = prep.camera.instant(s.get(crate::sampler::dim::TIME));
        (prep.camera.moved(ray, at.frames), at)
    } else {
        (ray, view.time)
    };
    let view = &View { time: at, ..*view };
    ex.begin_sample(&prep.camera, &ray, near);
    let (mut out, v) = li(view, &ray, tmax, s, ex);
    ex.end_sample();
    if prep.motion_vectors {
        out.motion = crate::integrator::motion_vectors::motion(view, &ray, tmax);
    }
    // Z is planar too: the near plane's depth plus the depth past it.
    out.z += near;
    (out, v)
}
