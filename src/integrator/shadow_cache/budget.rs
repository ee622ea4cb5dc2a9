//! What a shadow cache must beat, and what became of it. Before anything
//! is built, a 16×16 grid of camera rays over the frame marches the medium
//! as the render would (its step, up to the first surface, Russian
//! roulette below 1e-3 taken as its expected two more steps) and keeps the
//! points where a step would trace a shadow ray (σs > 0), each standing
//! for `pixels × spp / 256` camera samples. Always the whole frame, never
//! a crop or a farm tile's window: every part of a frame makes the same
//! choice, so a crop's pixels are the full render's bit for bit. A region's
//! lattice is then weighed against the shadow rays of the points it covers
//! (single scattering picks one light per step, so a light gets 1/n of
//! them): the lattice is built only when its marches (points × offsets, plus
//! the probes, over every level tried) cost fewer.

use glam::Vec3A;

use crate::accel::region_bvh::RegionBvh;
use crate::camera::Camera;
use crate::light::Light;
use crate::math::{luminance, Bounds3, Ray};
use crate::scene::Scene;
use crate::volume::{Medium, MediumRay, Step};
use crate::world::World;

/// Probe rays per window axis.
const GRID: u32 = 16;

/// The most march steps `lookups_per_ray` counts along one ray: past it
/// the estimate only needs to say "far more than a cache lookup".
const ESTIMATE_STEPS: u32 = 1 << 16;
/// Bytes of lattice values and indices the whole cache may hold (every
/// region and light): a level that would pass it is not built.
pub const MAX_BYTES: usize = 256 << 20;

/// What the cache may spend: the render's shadow-ray points and the
/// memory cap.
#[derive(Clone, Debug)]
pub struct Budget {
    /// Points where the probe rays' steps trace a shadow ray.
    pub points: Vec<Vec3A>,
    /// Shadow rays of the render each point stands for (∞: no budget).
    pub rays_per_point: f64,
    /// `MAX_BYTES`, or less (tests).
    pub cap_bytes: usize,
}

impl Budget {
    /// No limit on marches (every level may be tried), `MAX_BYTES` of memory.
    pub fn unlimited() -> Budget {
        Budget {
            points: Vec::new(),
            rays_per_point: f64::INFINITY,
            cap_bytes: MAX_BYTES,
        }
    }

    /// The budget of rendering `scene`'s frame at `spp` over `world` with
    /// the camera march's `step`.
    pub fn of_render(scene: &Scene, world: &World, step: Step, spp: u32) -> Budget {
        let (w, h) = (scene.film.width, scene.film.height);
        let cam = Camera::new(&scene.camera, w, h);
        let (w, h) = (w as f32, h as f32);
        let medium = &world.medium;
        let mut points = Vec::new();
        for j in 0..GRID {
            for i in 0..GRID {
                let rx = (i as f32 + 0.5) / GRID as f32 * w;
                let ry = (j as f32 + 0.5) / GRID as f32 * h;
                let ray = cam.ray(rx, ry);
                let tmax = world
                    .accel
                    .intersect(&ray, f32::INFINITY)
                    .map_or(f32::INFINITY, |hit| hit.t);
                let Some((t0, t1, dt)) = medium.intersect_step(&ray, 0.0, tmax, step) else {
                    continue;
                };
                let mut mray = MediumRay::new(medium, &ray);
                let n = ((t1 - t0) / dt).ceil().max(1.0) as u32;
                let dt = (t1 - t0) / n as f32;
                let mut next = mray.next_nonempty(t0, t1);
                let mut tau = 0.0f32;
                for k in 0..n {
                    let t = t0 + (k as f32 + 0.5) * dt;
                    if t < next {
                        continue;
                    }
                    let p = ray.at(t);
                    if luminance(medium.sigma_s(p)) > 0.0 {
                        points.push(p);
                    }
                    tau += luminance(medium.sigma_t(p)) * dt;
                    // Roulette at 1e-3 keeps half the rays a step: two more on average.
                    if tau > 1e3f32.ln() {
                        points.extend([p, p]);
                        break;
                    }
                    next = mray.next_nonempty(t, t1);
                }
            }
        }
        let samples = w as f64 * h as f64 * spp as f64;
        Budget {
            points,
            rays_per_point: samples / (GRID * GRID) as f64,
            cap_bytes: MAX_BYTES,
        }
    }
}

impl Budget {
    /// For each region, the render's points that may lie in its majorant
    /// cells (a lattice covers no others), in order; `None` without a region
    /// BVH (few regions: each lattice tests every point).
    pub fn points_by_region(&self, medium: &Medium) -> Option<Vec<Vec<Vec3A>>> {
        if !medium.has_bvh() {
            return None;
        }
        let boxes: Vec<Bounds3> = medium
            .regions
            .iter()
            .map(|r| match &r.majorant {
                Some(m) => {
                    let d = m.dims().map(|v| v as f32);
                    let cells = Bounds3::new(Vec3A::ZERO, Vec3A::from(d));
                    cells.transformed(&r.to_cell.inverse())
                }
                // No lattice: no points.
                None => Bounds3::new(Vec3A::ZERO, Vec3A::ZERO),
            })
            .collect();
        let bvh = RegionBvh::new(&boxes)?;
        let mut by = vec![Vec::new(); boxes.len()];
        for p in &self.points {
            match bvh.around(*p) {
                Some(near) => near
                    .as_slice()
                    .iter()
                    .for_each(|&i| by[i as usize].push(*p)),
                None => by.iter_mut().for_each(|b| b.push(*p)),
            }
        }
        Some(by)
    }

    /// The density lookups of an exact shadow ray towards the delta lights
    /// `delta`, averaged over up to 256 of `points` (the render's, or a
    /// region's share of them) that `covers` accepts (a region's lattice):
    /// each region's samples at its shadow step in non-empty majorant
    /// cells. 1 when there are none.
    pub fn lookups_per_ray(
        points: &[Vec3A],
        medium: &Medium,
        lights: &[Light],
        delta: &[usize],
        step: Step,
        covers: impl Fn(Vec3A) -> bool,
    ) -> f64 {
        let pts: Vec<Vec3A> = points.iter().copied().filter(|p| covers(*p)).collect();
        if pts.is_empty() || delta.is_empty() {
            return 1.0;
        }
        let every = pts.len().div_ceil(256);
        let (mut sum, mut n) = (0.0f64, 0usize);
        for p in pts.iter().step_by(every) {
            for &l in delta {
                let ls = lights[l].sample_li(*p);
                let ray = Ray::new(*p, ls.wi);
                medium.each_along(&ray, 0.0, ls.dist, |_, r| {
                    let Some((t0, t1)) = r.intersect(&ray, 0.0, ls.dist) else {
                        return true;
                    };
                    let h = step.in_region(r);
                    let mut t = t0;
                    // An estimate: stop where a step no longer moves t (a step
                    // below t's precision) or past ESTIMATE_STEPS a ray.
                    let mut left = ESTIMATE_STEPS;
                    while t < t1 && left > 0 {
                        let next = r.next_nonempty(&ray, t, t1);
                        if next > t {
                            t = next;
                            continue;
                        }
                        sum += 1.0;
                        left -= 1;
                        if t + h <= t {
                            break;
                        }
                        t += h;
                    }
                    true
                });
                n += 1;
            }
        }
        (sum / n as f64).max(1.0)
    }
}

/// Why the level search stopped at a lattice that missed its target.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stop {
    /// The next level would cost more marches than the render's shadow rays.
    Budget,
    /// The next level would pass the memory cap.
    Cap,
    /// The next level would still miss the target, its error falling at
    /// best as the square of the spacing from the last one's.
    WouldMiss,
    /// There is no finer level.
    Finest,
}

/// What became of one light's shadows in one region (`--stats`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Outcome {
    /// Cached at `k` points per cell edge with probed error `err`.
    Cached { k: i32, err: f32 },
    /// Even the coarsest lattice would march more (`cost`) than the shadow
    /// rays the render traces from where it covers (`replaced`): exact shadows.
    NotWorthIt { cost: f64, replaced: f64 },
    /// The coarsest lattice would pass the memory cap: exact shadows.
    OverCap { bytes: usize, cap: usize },
    /// The last level tried (`k`) missed `TOLERANCE` with probed error
    /// `err`, and `stop` says why no finer one was tried: exact shadows.
    MissedTarget { k: i32, err: f32, stop: Stop },
    /// An area or environment light: no single shadow ray to cache.
    NotDelta,
    /// Cached in the light's deep shadow map (`deep_map`), its lines
    /// `spacing` voxels apart, with probed error `err`.
    Mapped { spacing: f32, err: f32 },
}

/// One spacing a deep shadow map's search weighed (`map_search`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MapTry {
    /// Lines apart, in voxels of the finest grid.
    pub spacing: f32,
    /// Its probed error, or (not `built`) the error predicted from the
    /// last one built, for which it was skipped.
    pub err: f32,
    pub built: bool,
}

/// What a delta light's deep shadow map search did (`--stats`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MapSearch {
    /// The spacings weighed, coarsest first: `tried[..n]`.
    pub tried: [MapTry; 4],
    pub n: usize,
    /// `None`: the last one built met the target and is kept; else why no
    /// finer spacing was tried (the light falls back to the world lattice).
    pub missed: Option<Stop>,
}

impl MapSearch {
    pub(super) fn push(&mut self, spacing: f32, err: f32, built: bool) {
        if self.n < self.tried.len() {
            self.tried[self.n] = MapTry {
                spacing,
                err,
                built,
            };
            self.n += 1;
        }
    }
}

/// What the shadow cache did: per light its deep shadow map's search
/// (`None`: no map tried, as for an area light), then per region with
/// occupied cells what became of each light there.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Outcomes {
    pub maps: Vec<Option<MapSearch>>,
    pub regions: Vec<RegionOutcome>,
}

/// The outcomes of one region with occupied cells, per light.
#[derive(Clone, Debug, PartialEq)]
pub struct RegionOutcome {
    pub region: usize,
    pub lights: Vec<Outcome>,
}

/// Up to this many (region, light) outcomes `describe` writes one line
/// each; past it (a stage of many instances), one line per light and kind.
pub const DESCRIBE_LINES: usize = 8;

/// `--stats`' lines on what the cache did: one per region and light, or,
/// past `DESCRIBE_LINES` of them, one per light and kind of outcome with
/// its volumes and the range of its figures.
pub fn describe(all: &Outcomes) -> Vec<String> {
    let mut lines: Vec<String> = (all.maps.iter().enumerate())
        .filter_map(|(l, m)| {
            Some(format!(
                "shadow cache light[{l}]: {}",
                describe_map(m.as_ref()?)
            ))
        })
        .collect();
    lines.extend(describe_regions(&all.regions));
    lines
}

/// A light's deep shadow map search in a line: each spacing weighed and its
/// error, and what was kept.
fn describe_map(m: &MapSearch) -> String {
    let target = 100.0 * super::TOLERANCE;
    let tries: Vec<String> = m.tried[..m.n]
        .iter()
        .map(|t| match t.built {
            true => format!("{:.2} voxels probed {:.3} %", t.spacing, 100.0 * t.err),
            false => format!(
                "{:.2} skipped (predicted {:.3} %)",
                t.spacing,
                100.0 * t.err
            ),
        })
        .collect();
    let tried = match tries.is_empty() {
        true => String::new(),
        false => format!("{} (target {target:.3} %): ", tries.join(", ")),
    };
    let built = m.tried[..m.n].iter().any(|t| t.built);
    let end = match (m.missed, built) {
        (None, _) => format!(
            "kept, lines {:.2} voxels apart",
            m.tried[m.n.max(1) - 1].spacing
        ),
        (Some(stop), _) => {
            let why = match (stop, built) {
                (Stop::Budget, false) => "the coarsest map would not pay",
                (Stop::Cap, false) => "the coarsest map would pass the memory cap",
                (Stop::Budget, true) => "a finer map would not pay",
                (Stop::Cap, true) => "a finer map would pass the memory cap",
                (Stop::WouldMiss, _) => "a finer map would still miss it",
                (Stop::Finest, _) => "no finer spacing",
            };
            let missed = if built {
                "missed its target"
            } else {
                "not built"
            };
            format!("{missed} ({why}); fell back to the world lattice")
        }
    };
    format!("deep shadow map: {tried}{end}")
}

/// `describe`'s lines on the regions' lattices.
fn describe_regions(outcomes: &[RegionOutcome]) -> Vec<String> {
    let total: usize = outcomes.iter().map(|r| r.lights.len()).sum();
    if total <= DESCRIBE_LINES {
        let mut lines = Vec::new();
        for r in outcomes {
            for (l, o) in r.lights.iter().enumerate() {
                let what = describe_group(&[*o]);
                lines.push(format!(
                    "shadow cache volume[{}] light[{l}]: {what}",
                    r.region
                ));
            }
        }
        return lines;
    }
    let lights = outcomes.iter().map(|r| r.lights.len()).max().unwrap_or(0);
    let mut lines = Vec::new();
    for l in 0..lights {
        // Kinds in order of first appearance, each with its regions.
        let mut groups: Vec<(Vec<usize>, Vec<Outcome>)> = Vec::new();
        for r in outcomes {
            let Some(o) = r.lights.get(l) else {
                continue;
            };
            match groups.iter_mut().find(|g| same_kind(&g.1[0], o)) {
                Some(g) => {
                    g.0.push(r.region);
                    g.1.push(*o);
                }
                None => groups.push((vec![r.region], vec![*o])),
            }
        }
        for (regions, os) in groups {
            let n = regions.len();
            let which = if n == 1 { "volume" } else { "volumes" };
            lines.push(format!(
                "shadow cache light[{l}], {n} {which} ({}): {}",
                index_ranges(&regions),
                describe_group(&os)
            ));
        }
    }
    lines
}

/// Whether `a` and `b` read as one line of `describe` (the same kind; a
/// missed target also by why the search stopped).
fn same_kind(a: &Outcome, b: &Outcome) -> bool {
    match (a, b) {
        (Outcome::MissedTarget { stop: x, .. }, Outcome::MissedTarget { stop: y, .. }) => x == y,
        _ => std::mem::discriminant(a) == std::mem::discriminant(b),
    }
}

/// `volume[0–3, 7, 9]`-style ranges of ascending indices, the first few.
fn index_ranges(ix: &[usize]) -> String {
    let mut runs: Vec<(usize, usize)> = Vec::new();
    for &i in ix {
        match runs.last_mut() {
            Some((_, b)) if *b + 1 == i => *b = i,
            _ => runs.push((i, i)),
        }
    }
    const SHOWN: usize = 6;
    let mut s: Vec<String> = runs
        .iter()
        .take(SHOWN)
        .map(|&(a, b)| {
            if a == b {
                format!("{a}")
            } else {
                format!("{a}–{b}")
            }
        })
        .collect();
    if runs.len() > SHOWN {
        s.push(format!("… {} more", runs.len() - SHOWN));
    }
    format!("volume[{}]", s.join(", "))
}

/// `lo–hi` of `v` formatted by `f` (one value when they agree).
fn span(v: impl Iterator<Item = f64>, f: impl Fn(f64) -> String) -> String {
    let (lo, hi) = v.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
        (a.min(x), b.max(x))
    });
    let (a, b) = (f(lo), f(hi));
    if a == b {
        a
    } else {
        format!("{a}–{b}")
    }
}

/// One `describe` line's text for outcomes of one kind (`same_kind`),
/// their figures as ranges.
fn describe_group(os: &[Outcome]) -> String {
    let target = 100.0 * super::TOLERANCE;
    let pct = |x: f64| format!("{:.3} %", 100.0 * x);
    let sci = |x: f64| format!("{x:.2e}");
    let mb = |x: f64| format!("{:.1} MB", x / 1e6);
    let int = |x: f64| format!("{x}");
    macro_rules! each {
        ($pat:pat => $e:expr) => {
            os.iter().filter_map(|o| match *o {
                $pat => Some($e as f64),
                _ => None,
            })
        };
    }
    match os[0] {
        Outcome::Cached { .. } => format!(
            "cached, {} per cell edge, probed error {} (target {target:.3} %)",
            span(each!(Outcome::Cached { k, .. } => k), int),
            span(each!(Outcome::Cached { err, .. } => err), pct)
        ),
        Outcome::NotWorthIt { .. } => format!(
            "exact shadows: not worth it (the coarsest cache costs about {} \
             shadow rays' work, the render traces about {} there)",
            span(each!(Outcome::NotWorthIt { cost, .. } => cost), sci),
            span(each!(Outcome::NotWorthIt { replaced, .. } => replaced), sci)
        ),
        Outcome::OverCap { .. } => format!(
            "exact shadows: over the memory cap (the coarsest cache needs {}, \
             {} left of the cap)",
            span(each!(Outcome::OverCap { bytes, .. } => bytes), mb),
            span(each!(Outcome::OverCap { cap, .. } => cap), mb)
        ),
        Outcome::MissedTarget { stop, .. } => format!(
            "exact shadows: missed its target (probed error {} > {target:.3} % at \
             {} per cell edge; {})",
            span(each!(Outcome::MissedTarget { err, .. } => err), pct),
            span(each!(Outcome::MissedTarget { k, .. } => k), int),
            match stop {
                Stop::Budget => "a finer cache would not pay",
                Stop::Cap => "a finer cache would pass the memory cap",
                Stop::WouldMiss => "a finer cache would still miss it",
                Stop::Finest => "no finer level",
            }
        ),
        Outcome::NotDelta => "exact shadows: not a delta light".to_string(),
        Outcome::Mapped { .. } => {
            format!(
            "cached in a light-aligned deep shadow map, lines {} voxels apart, probed error {} \
             (target {target:.3} %)",
            span(each!(Outcome::Mapped { spacing, .. } => spacing), |x| format!("{x:.2}")),
            span(each!(Outcome::Mapped { err, .. } => err), pct)
        )
        }
    }
}
