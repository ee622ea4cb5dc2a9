//! Which deep shadow map a light keeps (`deep_map`): the coarsest line
//! spacing whose probed error meets `TOLERANCE`, within the render's
//! shadow rays towards the light and the memory cap.

use rayon::prelude::*;

use super::budget::{Budget, MapSearch, Stop};
use super::deep_map::{cells, Cells, DeepMap, Source, DEPTH_VOXELS, MAX_REGIONS, OVERHEAD};
use super::propagate::BuildProgress;
use super::{
    mean_tr, probe_error, probe_in_cell, probe_pick, probe_row, PROBES, PROBE_OFFSETS, TOLERANCE,
};
use crate::light::Light;
use crate::math::{exp3, luminance};
use crate::volume::{Medium, Step};

/// Line spacings tried, in voxels of the finest grid, coarsest first.
pub const SPACINGS: [f32; 4] = [2.0, 1.0, 0.7, 0.5];
/// Samples per light the search starts within, as the lattice's
/// `CHEAP_POINTS`: the finest spacing at most this size is tried first
/// (about 0.3 s of one core; a small grid's map is made fine, its camera
/// march's noise being low: smoke64's 64³ gets 0.5 voxels).
const CHEAP_SAMPLES: usize = 1 << 21;

/// Per light, its deep shadow map where one meets `TOLERANCE` within the
/// render's shadow rays towards it and the memory cap, (spacing in voxels,
/// probed error) of the kept ones, and what each delta light's search did.
#[allow(clippy::type_complexity)]
pub(super) fn per_light(
    medium: &Medium,
    lights: &[Light],
    step: Step,
    budget: &Budget,
    ch: usize,
    progress: &BuildProgress,
) -> (
    Vec<Option<DeepMap>>,
    Vec<Option<(f32, f32)>>,
    Vec<Option<MapSearch>>,
) {
    let mut used = 0usize;
    let mut maps = Vec::with_capacity(lights.len());
    let mut mapped = vec![None; lights.len()];
    let mut searches = vec![None; lights.len()];
    for (l, light) in lights.iter().enumerate() {
        if !light.is_delta() {
            maps.push(None);
            continue;
        }
        // The light's share of the render's shadow rays (every point
        // with σs > 0 lies in an occupied cell a map covers).
        let replaced = if budget.rays_per_point.is_infinite() {
            f64::INFINITY
        } else {
            budget.points.len() as f64 * budget.rays_per_point / lights.len() as f64
        };
        let ray_lookups =
            Budget::lookups_per_ray(&budget.points, medium, lights, &[l], step, |_| true);
        let cap = budget.cap_bytes.saturating_sub(used);
        let found = search(
            medium,
            light,
            step,
            ch,
            (replaced, ray_lookups),
            cap,
            progress,
        );
        match found {
            Found::Kept(m, record) => {
                used += m.bound_bytes();
                mapped[l] = Some((m.spacing, record.tried[record.n - 1].err));
                searches[l] = Some(record);
                maps.push(Some(*m));
            }
            Found::Missed(record) => {
                searches[l] = Some(record);
                maps.push(None);
            }
            Found::Unsuitable => maps.push(None),
        }
    }
    (maps, mapped, searches)
}

/// What became of one light's map.
pub enum Found {
    /// Kept (the last spacing the record weighed).
    Kept(Box<DeepMap>, MapSearch),
    /// Every spacing tried missed the target, or none was affordable.
    Missed(MapSearch),
    /// No map for this light (not delta, a point light among the cells).
    Unsuitable,
}

/// The coarsest of `SPACINGS` whose map towards `light` meets `TOLERANCE`,
/// within `replaced` shadow rays' work (each exact ray `ray_lookups`
/// density lookups) and `cap` bytes. A spacing predicted to miss (the
/// error falling as the square of the spacing from the last one tried) is
/// skipped.
#[allow(clippy::too_many_arguments)]
pub fn search(
    medium: &Medium,
    light: &Light,
    step: Step,
    ch: usize,
    (replaced, ray_lookups): (f64, f64),
    cap: usize,
    progress: &BuildProgress,
) -> Found {
    if medium.regions.len() > MAX_REGIONS {
        return Found::Unsuitable;
    }
    let Some(cells) = cells(medium, light) else {
        return Found::Unsuitable;
    };
    let voxel = grid_voxel(medium);
    let probe_cost = (PROBES * PROBE_OFFSETS) as f64;
    let layout = |s: f32| laid_out(&cells, s, voxel, ch, cap);
    // What the maps march, shared by the spacings tried.
    let mut shared: Option<std::sync::Arc<Medium>> = None;
    // Finer layouts are larger: the first too large ends the scan (each
    // layout made once: the scan's are kept for the search).
    let mut layouts: Vec<Option<DeepMap>> = Vec::with_capacity(SPACINGS.len());
    for &s in &SPACINGS {
        let m = layout(s);
        let small = m.as_ref().is_some_and(|m| m.samples() <= CHEAP_SAMPLES);
        layouts.push(m);
        if !small {
            break;
        }
    }
    let start = layouts
        .iter()
        .take_while(|m| m.as_ref().is_some_and(|m| m.samples() <= CHEAP_SAMPLES))
        .count()
        .saturating_sub(1);
    let mut record = MapSearch::default();
    // The probe's points and their exact transmittance, the same at every spacing.
    let mut exact: Option<Vec<ProbePoint>> = None;
    let mut spent = 0.0;
    let mut last: Option<(f32, f32)> = None;
    let mut stop = Stop::Finest;
    for (i, &s) in SPACINGS.iter().enumerate().skip(start) {
        if let Some((ls, le)) = last {
            let predicted = le * (s / ls).powi(2);
            if predicted > TOLERANCE && s != SPACINGS[SPACINGS.len() - 1] {
                record.push(s, predicted, false);
                continue;
            }
        }
        let Some(mut map) = layouts
            .get_mut(i)
            .and_then(Option::take)
            .or_else(|| layout(s))
        else {
            stop = Stop::Cap;
            break;
        };
        // Two lookups a sample (Simpson's end and midpoint).
        let cost = map.samples() as f64 * 2.0 * OVERHEAD / ray_lookups + probe_cost;
        if spent + cost >= replaced {
            stop = Stop::Budget;
            break;
        }
        spent += cost;
        let medium = shared.get_or_insert_with(|| std::sync::Arc::new(medium.clone()));
        let src = Source {
            medium: medium.clone(),
            light: light.clone(),
            step,
        };
        map.attach(src);
        let points = exact.get_or_insert_with(|| probe_points(medium, light, step));
        let err = probe(&map, points, progress);
        record.push(s, err, true);
        if err <= TOLERANCE {
            return Found::Kept(Box::new(map), record);
        }
        last = Some((s, err));
    }
    record.missed = Some(stop);
    Found::Missed(record)
}

/// `light`'s map at `spacing` voxels of the finest grid (tests: no probe,
/// no budget), or `None` where it has none.
#[cfg(test)]
pub(super) fn build_at(
    medium: &Medium,
    light: &Light,
    step: Step,
    spacing: f32,
    ch: usize,
) -> Option<DeepMap> {
    let mut map = laid_out(
        &cells(medium, light)?,
        spacing,
        grid_voxel(medium),
        ch,
        usize::MAX,
    )?;
    let src = Source {
        medium: std::sync::Arc::new(medium.clone()),
        light: light.clone(),
        step,
    };
    map.attach(src);
    Some(map)
}

/// The map over `cells` with lines `spacing` voxels (of size `voxel`)
/// apart and depth samples `DEPTH_VOXELS` apart, not yet filled (`None`
/// past `max_bytes` filled whole).
fn laid_out(
    cells: &Cells,
    spacing: f32,
    voxel: f32,
    ch: usize,
    max_bytes: usize,
) -> Option<DeepMap> {
    let mut map = DeepMap::layout(cells, spacing * voxel, DEPTH_VOXELS * voxel, ch, max_bytes)?;
    map.spacing = spacing;
    Some(map)
}

/// A probe point: where, its weight (luminance of σs) and its exact
/// transmittance (luminance, `PROBE_OFFSETS` offsets).
type ProbePoint = (glam::Vec3A, f64, f64);

/// The probe's `PROBES` deterministic points with σs > 0 in the grids'
/// occupied cells, with their exact transmittance towards `light`.
fn probe_points(medium: &Medium, light: &Light, step: Step) -> Vec<ProbePoint> {
    let cells: Vec<(usize, usize)> = medium
        .regions
        .iter()
        .enumerate()
        .filter_map(|(ri, r)| Some((ri, r.majorant.as_ref()?)))
        .flat_map(|(ri, m)| {
            let n = m.dims().iter().product::<i32>() as usize;
            (0..n)
                .filter(|&i| m.cell_max(i) != 0.0)
                .map(move |i| (ri, i))
        })
        .collect();
    (0..PROBES as u64)
        .into_par_iter()
        .filter_map(|i| {
            let key = 0xdee9 << 40 | i << 2;
            let (ri, cell) = probe_pick(key, &cells);
            let r = &medium.regions[ri];
            let q = probe_in_cell(key, cell, r.majorant.as_ref()?.dims());
            let p = r.to_cell.inverse().transform_point3a(q);
            let w = luminance(medium.sigma_s(p)) as f64;
            if w <= 0.0 {
                return None;
            }
            let exact = luminance(mean_tr(medium, light, p, step, PROBE_OFFSETS)) as f64;
            Some((p, w, exact))
        })
        .collect()
}

/// The map's error at the probe's points (the lattice's measure,
/// `TOLERANCE`), counted in `progress` (the lookups fill the chunks they
/// reach: a lazy map's build).
fn probe(map: &DeepMap, points: &[ProbePoint], progress: &BuildProgress) -> f32 {
    progress
        .total
        .fetch_add(points.len() as u64, std::sync::atomic::Ordering::Relaxed);
    let rows: Vec<(f64, f64, f64)> = points
        .par_chunks(64)
        .flat_map_iter(|some| {
            let rows: Vec<_> = some
                .iter()
                .map(|&(p, w, exact)| {
                    // A point no line holds marches exactly: no error there.
                    let cached = map.tau(p).map_or(exact, |tau| luminance(exp3(-tau)) as f64);
                    probe_row(w, cached, exact)
                })
                .collect();
            progress.add(some.len() as u64);
            rows
        })
        .collect();
    probe_error(&rows)
}

/// The finest voxel of the medium's grid regions (those with a majorant),
/// the unit of a map's spacing and depth step; ∞ without grids.
fn grid_voxel(medium: &Medium) -> f32 {
    medium
        .regions
        .iter()
        .filter(|r| r.majorant.is_some())
        .map(|r| r.voxel)
        .fold(f32::INFINITY, f32::min)
}
