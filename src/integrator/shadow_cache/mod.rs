//! A per-light transmittance cache for single scattering: the volume's
//! transmittance from the points of a lattice to each delta light, marched
//! once at prepare time (in parallel) and read back by interpolation, so a
//! march step's shadow ray costs a lookup instead of a march: single
//! scattering in a dense medium goes from O(steps²) to O(steps) per camera
//! ray. It is a deep shadow map (Lokovic & Veach 2000) kept in world space,
//! as production volume renderers' light caches are (Wrenninge 2012,
//! "Production Volume Rendering", ch. 10).
//!
//! - *Lattice.* Each grid region's majorant cells are split into k³
//!   sub-cells; a lattice point belongs to the cell holding its lower
//!   corner, and only cells that touch an occupied cell hold points, so
//!   memory follows the occupied cells, never the box. Points of other
//!   regions, of empty cells (σs = 0 there: never queried) or outside every
//!   lattice fall back to the exact shadow ray.
//! - *What is stored.* τ_eff = −ln(¼ Σⱼ e^(−τ̂(uⱼ))) over four stratified
//!   march offsets uⱼ = (j + ½)/4 at the shadow step: the expectation of the
//!   exact shadow ray's e^(−τ̂) (random offset), so the cache tracks exact
//!   shadows including their Jensen gap, not a different estimator. τ is
//!   interpolated rather than e^(−τ): it is an integral of the density,
//!   smoother than its exponential.
//! - *Interpolation.* Trilinear, plus a curvature term: with Dₐ the lattice
//!   second difference of τ along axis a, τ(p) ≈ trilinear(τ) −
//!   ½ Σₐ wₐ(1 − wₐ)·trilinear(Dₐ), exact for quadratics. Plain trilinear
//!   under-estimates τ wherever the shadow ray crosses a concave core
//!   (Σₐ ∂²τ/∂a² = ∫ Δρ ds < 0), which brightens dense media systematically.
//! - *Resolution rule* (docs/user/sampling.md#shadow-cache): per region, the coarsest of
//!   k = 2, 4, 8, 12, 16 points per majorant-cell edge (4, 2, 1, ⅔, ½
//!   voxels at the finest majorant) whose error, probed against exact shadow rays at
//!   random points of the medium, stays under `TOLERANCE`, starting from
//!   the finest lattice within `CHEAP_POINTS` (a small grid's lattice costs
//!   little to build, so it is made fine: the camera march's noise is low).
//!
//! - *Budget* (`budget`): a level is built only where its build costs
//!   fewer than the shadow rays the render would trace from where it
//!   reaches, within `budget::MAX_BYTES`: marched point by point where
//!   the render pays for that, else by propagation along the light's
//!   rays (`propagate`, O(points)); a level whose error would still miss
//!   by the square of the spacing is not built, and a light still missing
//!   `TOLERANCE` at the last level tried keeps exact shadow rays.
//!
//! Only the volume part is cached: the caller still tests surfaces between
//! the point and the light exactly.

pub mod budget;
mod deep_map;
mod lattice;
mod map_march;
mod map_search;
mod propagate;

pub use budget::{Budget, MapSearch, MapTry, Outcome, Outcomes, RegionOutcome, Stop};

pub use deep_map::DeepMap;
pub use lattice::Cursor;
use lattice::Lattice;

use glam::Vec3A;
use rayon::prelude::*;
use std::sync::atomic::Ordering;

use crate::light::Light;
use crate::math::{exp3, luminance, Bounds3, Ray};
use crate::volume::{Medium, Step};
// The probes' hash and measure, shared with velocity blur's node probes.
pub(crate) use crate::volume::probe::{hash01, probe_error, probe_row};
use crate::Rgb;

/// The probed error a lattice may have: the σs-weighted RMS of
/// (cached − exact) transmittance over the σs-weighted mean transmittance.
/// With `CHEAP_POINTS`, 0.15 % keeps the image bias at most about a third
/// of the 16-spp noise on smoke64 and on the 300³ cloud
/// (benches/README.md#shadow-cache-bias).
pub const TOLERANCE: f32 = 0.0015;
/// Lattice points per light the level search starts within: the finest
/// level at most this size is tried first (2¹⁹ points, about 1.5 s of one
/// core to build; smoke64's 64³ grid gets k = 12, the 300³ cloud k = 2).
const CHEAP_POINTS: usize = 1 << 19;
/// Points per majorant-cell edge tried, coarsest first.
const LEVELS: [i32; 5] = [2, 4, 8, 12, 16];
/// March offsets averaged per lattice point.
pub const OFFSETS: usize = 4;
/// Probe points per region, level and delta light, and offsets per probe.
const PROBES: usize = 1024;
const PROBE_OFFSETS: usize = 16;
/// Lattice points per region and light at most (16 bytes per point and
/// light); a finer level that would exceed it is not tried.
pub const MAX_POINTS: usize = 1 << 23;
const NONE: u32 = u32::MAX;

/// τ towards every delta light on lattices over the grid regions.
#[derive(Debug)]
pub struct ShadowCache {
    /// One per medium region (`None`: no grid, no occupied cell).
    lattices: Vec<Option<Lattice>>,
    /// 1 when every region is grey (τ equal in all channels), else 3.
    channels: usize,
    /// Lattice points per light, summed over regions.
    pub points: usize,
    /// The first region with a lattice.
    first: usize,
    /// The chosen points per cell edge and the probed error, per region.
    pub levels: Vec<Option<(i32, f32)>>,
    /// Per light, its light-aligned deep shadow map (`deep_map`), which
    /// answers before the lattices; empty when no light has one.
    pub maps: Vec<Option<DeepMap>>,
}

/// The (x, y, z) index of cell `i` of a grid of `d` cells, x fastest.
pub(super) fn cell_of(i: usize, d: [i32; 3]) -> [i32; 3] {
    let i = i as i32;
    [i % d[0], i / d[0] % d[1], i / (d[0] * d[1])]
}

/// The item of `items` that probe `key`'s hash picks.
pub(super) fn probe_pick<T: Copy>(key: u64, items: &[T]) -> T {
    items[(hash01(key) * items.len() as f32) as usize % items.len()]
}

/// Probe `key`'s point in cell space: at hashed coordinates inside cell
/// `cell` of a grid of `d` cells.
pub(super) fn probe_in_cell(key: u64, cell: usize, d: [i32; 3]) -> Vec3A {
    let c = cell_of(cell, d).map(|v| v as f32);
    let u = [1, 2, 3].map(|j| hash01(key | j));
    Vec3A::new(c[0] + u[0], c[1] + u[1], c[2] + u[2])
}

/// e^(−τ̂) towards `light` from `p`, averaged over `n` stratified offsets.
fn mean_tr(medium: &Medium, light: &Light, p: Vec3A, step: Step, n: usize) -> Rgb {
    let ls = light.sample_li(p);
    let ray = Ray::new(p, ls.wi);
    let mut tr = Rgb::ZERO;
    for j in 0..n {
        let u = (j as f32 + 0.5) / n as f32;
        tr += exp3(-medium.tau(&ray, 0.0, ls.dist, step, u));
    }
    tr / n as f32
}

impl ShadowCache {
    /// Tests' cache of `medium` towards `lights`, marched with `step` (the
    /// shadow step), with no budget on marches and every lattice kept even
    /// where it misses the target (kernel comparisons need a cache, not an
    /// accurate one); `None` when no region has occupied cells.
    #[cfg(test)]
    pub(crate) fn build(
        medium: &Medium,
        lights: &[Light],
        step: impl Into<Step>,
    ) -> Option<ShadowCache> {
        let none = |_, _| {};
        let progress = propagate::BuildProgress::new(&none);
        Self::search(
            medium,
            lights,
            step.into(),
            &Budget::unlimited(),
            (true, false),
            &progress,
        )
        .0
    }

    /// `build`, each delta light first trying a light-aligned deep shadow
    /// map (kept only where it meets the target), as renders do.
    #[cfg(test)]
    pub(crate) fn build_mapped(
        medium: &Medium,
        lights: &[Light],
        step: impl Into<Step>,
    ) -> (Option<ShadowCache>, Outcomes) {
        let none = |_, _| {};
        let progress = propagate::BuildProgress::new(&none);
        let budget = Budget::unlimited();
        Self::search(
            medium,
            lights,
            step.into(),
            &budget,
            (false, true),
            &progress,
        )
    }

    /// The cache where it pays (`budget` module doc), and per region with
    /// occupied cells what became of each light. Per region, levels are
    /// tried coarsest-first from the finest within `CHEAP_POINTS`, each
    /// only while the marches spent so far plus its own stay under the
    /// shadow rays it replaces and the whole cache within the memory cap;
    /// the search stops when every delta light meets `TOLERANCE`. A light
    /// still missing it keeps exact shadow rays (its values are dropped),
    /// and a region with no light cached keeps no lattice. `progress(done,
    /// total)` counts lattice points built (the total grows when a finer
    /// level is tried).
    pub fn build_within(
        medium: &Medium,
        lights: &[Light],
        step: Step,
        budget: &Budget,
        progress: &(dyn Fn(u64, u64) + Sync),
    ) -> (Option<ShadowCache>, Outcomes) {
        let progress = propagate::BuildProgress::new(progress);
        Self::search(medium, lights, step, budget, (false, true), &progress)
    }

    /// `build_within`; `keep_missed` keeps lattices that miss the target
    /// (tests), `use_maps` tries a deep shadow map per light first.
    fn search(
        medium: &Medium,
        lights: &[Light],
        step: Step,
        budget: &Budget,
        (keep_missed, use_maps): (bool, bool),
        progress: &propagate::BuildProgress,
    ) -> (Option<ShadowCache>, Outcomes) {
        let mut outcomes = Vec::new();
        let all_delta: Vec<usize> = (0..lights.len())
            .filter(|&l| lights[l].is_delta())
            .collect();
        if all_delta.is_empty() {
            return (None, Outcomes::default());
        }
        let grey = medium.regions.iter().all(|r| {
            let s = r.sigma_t;
            s.x == s.y && s.y == s.z
        });
        let ch = if grey { 1 } else { 3 };
        // Bytes the maps and the regions before this one keep.
        let mut used = 0usize;
        let (maps, mapped, searches) = if use_maps {
            map_search::per_light(medium, lights, step, budget, ch, progress)
        } else {
            (Vec::new(), vec![None; lights.len()], Vec::new())
        };
        used += maps
            .iter()
            .flatten()
            .map(|m| m.bound_bytes())
            .sum::<usize>();
        // The lights the lattices are for: delta lights without a map.
        let want = |l: usize| lights[l].is_delta() && mapped[l].is_none();
        let delta: Vec<usize> = all_delta.iter().copied().filter(|&l| want(l)).collect();
        let mut lattices = Vec::new();
        let mut levels = Vec::new();
        let by_region = budget.points_by_region(medium);
        for (ri, r) in medium.regions.iter().enumerate() {
            let near = by_region.as_ref().map_or(&budget.points, |b| &b[ri]);
            // One lattice serves every level: its bricks follow the occupied
            // cells whatever k is, and k³ points fill each.
            let Some(mut lat) = Lattice::new(r, LEVELS[0]) else {
                levels.push(None);
                lattices.push(None);
                continue;
            };
            let every = |o: Outcome| -> Vec<Outcome> {
                (0..lights.len())
                    .map(|l| match mapped[l] {
                        Some((spacing, err)) => Outcome::Mapped { spacing, err },
                        None if want(l) => o,
                        None => Outcome::NotDelta,
                    })
                    .collect()
            };
            if delta.is_empty() {
                outcomes.push(RegionOutcome {
                    region: ri,
                    lights: every(Outcome::NotDelta),
                });
                levels.push(None);
                lattices.push(None);
                continue;
            }
            let bricks = lat.bricks();
            let points = |k: i32| bricks * (k as usize).pow(3);
            // One level's work in shadow rays: its points' propagation (a few
            // lookups each, against the lookups of a shadow ray from where
            // the render's points are) and the probes, per delta light.
            let ray_lookups =
                Budget::lookups_per_ray(near, medium, lights, &delta, step, |p| lat.covers(p));
            let to_cell = lat.to_cell;
            let cost = |k: i32| {
                let per_point = propagate::lookups_per_point(medium, ri, &to_cell, k, step);
                (points(k) as f64 * per_point / ray_lookups + (PROBES * PROBE_OFFSETS) as f64)
                    * delta.len() as f64
            };
            let index_bytes = lat.index_bytes();
            // A level marched point by point: OFFSETS marches per point and
            // light, and the probes. It is more accurate than propagation
            // (whose hops round τ off across shadow edges, and that adds
            // up), so a level is marched wherever the render pays for that,
            // and propagated where only propagation pays.
            let march_cost =
                |k: i32| ((points(k) * OFFSETS + PROBES * PROBE_OFFSETS) * delta.len()) as f64;
            let bytes = |k: i32| points(k) * 16 * delta.len() + index_bytes;
            // The delta lights' share of the shadow rays from where the lattice reaches.
            let covered = near.iter().filter(|p| lat.covers(**p)).count();
            let replaced = if budget.rays_per_point.is_infinite() {
                f64::INFINITY
            } else {
                covered as f64 * budget.rays_per_point * delta.len() as f64 / lights.len() as f64
            };
            let fill_cost = |k: i32, spent: f64| {
                let m = march_cost(k);
                if spent + m < replaced {
                    (m, true)
                } else {
                    (cost(k), false)
                }
            };
            let cap = budget.cap_bytes.saturating_sub(used);
            let first = if fill_cost(LEVELS[0], 0.0).0 >= replaced {
                Some(Outcome::NotWorthIt {
                    cost: fill_cost(LEVELS[0], 0.0).0,
                    replaced,
                })
            } else if bytes(LEVELS[0]) > cap {
                Some(Outcome::OverCap {
                    bytes: bytes(LEVELS[0]),
                    cap,
                })
            } else {
                None
            };
            if let Some(o) = first {
                outcomes.push(RegionOutcome {
                    region: ri,
                    lights: every(o),
                });
                levels.push(None);
                lattices.push(None);
                continue;
            }
            // The finest level within the cheap size, the render's budget and the cap.
            let start = LEVELS
                .iter()
                .rposition(|&k| {
                    points(k) <= CHEAP_POINTS && march_cost(k) < replaced && bytes(k) <= cap
                })
                .or_else(|| {
                    LEVELS.iter().rposition(|&k| {
                        points(k) <= CHEAP_POINTS && cost(k) < replaced && bytes(k) <= cap
                    })
                })
                .unwrap_or(0);
            let mut spent = 0.0;
            let mut errs = vec![0.0f32; lights.len()];
            let mut stop = Stop::Finest;
            for (li, &k) in LEVELS.iter().enumerate().skip(start) {
                if li > start {
                    if points(k) > MAX_POINTS || bytes(k) > cap {
                        stop = Stop::Cap;
                        break;
                    }
                    if spent + fill_cost(k, spent).0 >= replaced {
                        stop = Stop::Budget;
                        break;
                    }
                    // The error falls at best as the square of the spacing
                    // (the interpolation's order): a level that would still
                    // miss by that is not built.
                    let worst = delta.iter().map(|&l| errs[l]).fold(0.0, f32::max);
                    let r = lat.k as f32 / k as f32;
                    if worst * r * r > TOLERANCE {
                        stop = Stop::WouldMiss;
                        break;
                    }
                }
                let (c, march) = fill_cost(k, spent);
                lat.k = k;
                progress
                    .total
                    .fetch_add((points(k) * delta.len()) as u64, Ordering::Relaxed);
                // Only delta lights are cached (an environment light has no
                // single shadow ray): the others keep no values and fall back.
                lat.values = lights
                    .iter()
                    .enumerate()
                    .map(|(li, l)| {
                        if want(li) {
                            let tau = if march {
                                let tau = lat.march_points(medium, l, step, ch);
                                progress.add(lat.points() as u64);
                                tau
                            } else {
                                let tau =
                                    propagate::tau_points(&lat, medium, ri, l, step, ch, progress);
                                propagate::with_jensen(&lat, medium, step, ch, tau)
                            };
                            lat.with_differences(&tau, ch)
                        } else {
                            Vec::new()
                        }
                    })
                    .collect();
                spent += c;
                errs = probe(medium, lights, ri, &lat, step, ch);
                if delta.iter().all(|&l| errs[l] <= TOLERANCE) {
                    break;
                }
            }
            let k = lat.k;
            let lights_out: Vec<Outcome> = (0..lights.len())
                .map(|l| {
                    if let Some((spacing, err)) = mapped[l] {
                        Outcome::Mapped { spacing, err }
                    } else if !want(l) {
                        Outcome::NotDelta
                    } else if errs[l] <= TOLERANCE || keep_missed {
                        Outcome::Cached { k, err: errs[l] }
                    } else {
                        // Never a cache worse than its target: this light marches.
                        lat.values[l] = Vec::new();
                        Outcome::MissedTarget {
                            k,
                            err: errs[l],
                            stop,
                        }
                    }
                })
                .collect();
            let kept: Vec<f32> = delta
                .iter()
                .filter(|&&l| !lat.values[l].is_empty())
                .map(|&l| errs[l])
                .collect();
            outcomes.push(RegionOutcome {
                region: ri,
                lights: lights_out,
            });
            if kept.is_empty() {
                levels.push(None);
                lattices.push(None);
                continue;
            }
            used += lat.memory_bytes();
            levels.push(Some((k, kept.iter().copied().fold(0.0, f32::max))));
            lattices.push(Some(lat));
        }
        let first = lattices.iter().position(|l| l.is_some());
        let outcomes = Outcomes {
            maps: searches,
            regions: outcomes,
        };
        if first.is_none() && maps.iter().all(|m| m.is_none()) {
            return (None, outcomes);
        }
        let points = lattices.iter().flatten().map(|l| l.points()).sum();
        let maps = if maps.iter().any(|m| m.is_some()) {
            maps
        } else {
            Vec::new()
        };
        let cache = ShadowCache {
            first: first.unwrap_or(0),
            lattices,
            channels: ch,
            points,
            levels,
            maps,
        };
        (Some(cache), outcomes)
    }

    /// Bytes held by the lattices and maps.
    pub fn memory_bytes(&self) -> usize {
        let maps: usize = self.maps.iter().flatten().map(|m| m.memory_bytes()).sum();
        maps + self
            .lattices
            .iter()
            .flatten()
            .map(|l| l.memory_bytes())
            .sum::<usize>()
    }

    /// τ from world point `p` to light `light` through the medium, or `None`
    /// where no lattice covers `p` (march the shadow ray instead).
    #[inline]
    pub fn tau(&self, light: usize, p: Vec3A) -> Option<Rgb> {
        self.tau_at(light, p, &mut Cursor::default())
    }

    /// `tau`, reusing `cur`'s corners when `p` is in the lattice cell of
    /// the last lookup made with it (a camera ray's consecutive steps).
    #[inline(always)]
    pub fn tau_at(&self, light: usize, p: Vec3A, cur: &mut Cursor) -> Option<Rgb> {
        // A light with a map reads it (no lattice holds it).
        if !self.maps.is_empty() {
            if let Some(m) = &self.maps[light] {
                return m.tau(p);
            }
        }
        // The first lattice, the one the search tries first: the cursor's
        // sub-cell (most lookups), else a fresh one (out of line).
        if let Some(lat) = &self.lattices[self.first] {
            let q = lat.to_cell.transform_point3a(p);
            if cur.tag == ((light as u64) << 32 | self.first as u64) {
                if let Some(tau) = lat.tau_in_cursor(q, self.channels, cur) {
                    return Some(tau);
                }
            }
            if let Some(tau) = self.tau_first(lat, light, q, cur) {
                return Some(tau);
            }
        }
        self.tau_search(light, p, cur)
    }

    /// The first lattice's world → cell transform, its extent in cell
    /// space, its points per cell edge and the tag of cursors filled there
    /// towards `light`: what `tau_at`'s hit path tests, for a packet of
    /// rays to test its lanes' cursors together.
    pub fn first_lattice(&self, light: usize) -> Option<(&glam::Affine3A, &Bounds3, f32, u64)> {
        let lat = self.lattices[self.first].as_ref()?;
        let tag = (light as u64) << 32 | self.first as u64;
        Some((&lat.to_cell, &lat.ext, lat.k as f32, tag))
    }

    /// `tau_at` in the first lattice `lat` at its cell-space point `q`,
    /// refreshing `cur`.
    #[inline(never)]
    fn tau_first(&self, lat: &Lattice, light: usize, q: Vec3A, cur: &mut Cursor) -> Option<Rgb> {
        lat.tau(self.first, light, q, self.channels, cur)
    }

    /// `tau_at` through the lattices after the first, refreshing `cur`.
    #[inline(never)]
    fn tau_search(&self, light: usize, p: Vec3A, cur: &mut Cursor) -> Option<Rgb> {
        let after = self.first + 1;
        self.lattices
            .iter()
            .enumerate()
            .skip(after)
            .find_map(|(id, lat)| {
                let lat = lat.as_ref()?;
                lat.tau(
                    id,
                    light,
                    lat.to_cell.transform_point3a(p),
                    self.channels,
                    cur,
                )
            })
    }
}

/// The probed error of region `ri`'s lattice towards each light (see
/// `TOLERANCE`; 0 for lights without values): per delta light, at
/// `PROBES` deterministic points with σs > 0 in its occupied cells, cached
/// against exact transmittance (`PROBE_OFFSETS` stratified offsets).
fn probe(
    medium: &Medium,
    lights: &[Light],
    ri: usize,
    lat: &Lattice,
    step: Step,
    ch: usize,
) -> Vec<f32> {
    let cells: Vec<usize> = (0..lat.occupied.len())
        .filter(|&i| lat.occupied[i])
        .collect();
    let from_cell = lat.to_cell.inverse();
    let d = lat.dims;
    (0..lights.len())
        .map(|l| {
            if lat.values[l].is_empty() {
                return 0.0;
            }
            let rows: Vec<(f64, f64, f64)> = (0..PROBES as u64)
                .into_par_iter()
                .filter_map(|i| {
                    // The same points towards every light.
                    let key = (ri as u64) << 40 | i << 2;
                    let q = probe_in_cell(key, probe_pick(key, &cells), d);
                    let p = from_cell.transform_point3a(q);
                    let w = luminance(medium.sigma_s(p)) as f64;
                    if w <= 0.0 {
                        return None;
                    }
                    let tau = lat.tau(ri, l, q, ch, &mut Cursor::default())?;
                    let cached = luminance(exp3(-tau)) as f64;
                    let exact =
                        luminance(mean_tr(medium, &lights[l], p, step, PROBE_OFFSETS)) as f64;
                    Some(probe_row(w, cached, exact))
                })
                .collect();
            probe_error(&rows)
        })
        .collect()
}

#[cfg(test)]
mod map_tests;
#[cfg(test)]
mod tests;
