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

use crate::camera::Camera;
use crate::light::Light;
use crate::math::{luminance, Ray};
use crate::scene::Scene;
use crate::volume::{Medium, MediumRay, Step};
use crate::world::World;

/// Probe rays per window axis.
const GRID: u32 = 16;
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
    /// The density lookups of an exact shadow ray towards the delta lights
    /// `delta`, averaged over up to 256 of the render's points that
    /// `covers` accepts (a region's lattice): each region's samples at its
    /// shadow step in non-empty majorant cells. 1 when there are none.
    pub fn lookups_per_ray(
        &self,
        medium: &Medium,
        lights: &[Light],
        delta: &[usize],
        step: Step,
        covers: impl Fn(Vec3A) -> bool,
    ) -> f64 {
        let pts: Vec<Vec3A> = self.points.iter().copied().filter(|p| covers(*p)).collect();
        if pts.is_empty() || delta.is_empty() {
            return 1.0;
        }
        let every = pts.len().div_ceil(256);
        let (mut sum, mut n) = (0.0f64, 0usize);
        for p in pts.iter().step_by(every) {
            for &l in delta {
                let ls = lights[l].sample_li(*p);
                let ray = Ray::new(*p, ls.wi);
                for r in &medium.regions {
                    let Some((t0, t1)) = r.intersect(&ray, 0.0, ls.dist) else {
                        continue;
                    };
                    let h = step.in_region(r);
                    let mut t = t0;
                    while t < t1 {
                        let next = r.next_nonempty(&ray, t, t1);
                        if next > t {
                            t = next;
                            continue;
                        }
                        sum += 1.0;
                        t += h;
                    }
                }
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
}

/// The outcomes of one region with occupied cells, per light.
#[derive(Clone, Debug, PartialEq)]
pub struct RegionOutcome {
    pub region: usize,
    pub lights: Vec<Outcome>,
}

/// `--stats`' lines on what the cache did, one per region and light.
pub fn describe(outcomes: &[RegionOutcome]) -> Vec<String> {
    let target = 100.0 * super::TOLERANCE;
    let mut lines = Vec::new();
    for r in outcomes {
        for (l, o) in r.lights.iter().enumerate() {
            let what = match *o {
                Outcome::Cached { k, err } => format!(
                    "cached, {k} per cell edge, probed error {:.3} % (target {target:.3} %)",
                    100.0 * err
                ),
                Outcome::NotWorthIt { cost, replaced } => format!(
                    "exact shadows: not worth it (the coarsest cache costs about {cost:.2e} \
                     shadow rays' work, the render traces about {replaced:.2e} there)"
                ),
                Outcome::OverCap { bytes, cap } => format!(
                    "exact shadows: over the memory cap (the coarsest cache needs {:.1} MB, \
                     {:.1} MB left of the cap)",
                    bytes as f64 / 1e6,
                    cap as f64 / 1e6
                ),
                Outcome::MissedTarget { k, err, stop } => format!(
                    "exact shadows: missed its target (probed error {:.3} % > {target:.3} % at \
                     {k} per cell edge; {})",
                    100.0 * err,
                    match stop {
                        Stop::Budget => "a finer cache would not pay",
                        Stop::Cap => "a finer cache would pass the memory cap",
                        Stop::WouldMiss => "a finer cache would still miss it",
                        Stop::Finest => "no finer level",
                    }
                ),
                Outcome::NotDelta => "exact shadows: not a delta light".to_string(),
            };
            lines.push(format!(
                "shadow cache volume[{}] light[{l}]: {what}",
                r.region
            ));
        }
    }
    lines
}
