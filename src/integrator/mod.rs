//! Integrators: functions from a camera ray and a sampler to the terms of
//! an `AovSample` (`li`), reading the `World` and the state each prepared
//! for itself (`IntegratorState`, pbrt-v4's Integrator subclasses).
//!
//! Both of pbrt-v2's volume integrators share one ray march (`march`): they
//! differ only in the source term added at each step, passed as a closure so
//! the loop stays monomorphic. Extra outputs (light groups, Cryptomatte,
//! deep) come in as a type parameter (`film::extras::Extras`), zero-sized
//! in plain renders.

pub mod dipole;
pub mod emission;
pub mod li;
pub mod motion_vectors;
pub mod shadow_cache;
pub mod single;
pub mod surface;
pub mod volpath;

use glam::Vec3A;

use crate::camera::Camera;
use crate::error::Result;
use crate::film::extras::{Extras, ExtrasSetup};
use crate::film::LIT_SINGLE;
use crate::math::{exp3, luminance, Ray};
use crate::sampler::{dim, Sampler};
use crate::scene::{IntegratorKind, IntegratorSettings, Scene};
use crate::volume::{Instant, Medium, MediumRay, Step};
use crate::world::World;
use crate::Rgb;

pub use li::li;

/// Which single-scattering march a plain render runs, chosen once when the
/// render is prepared (renders with extra outputs run the general march).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kernel {
    /// `march` with `single::SingleScatter`.
    General,
    /// `single::grey`: one grid (grey or coloured) under cached delta lights.
    Grey,
    /// The grey march over a sparse or dense grid (grey or coloured, any
    /// delta lights), a pixel's samples as packets (`single::packet`),
    /// surfaces and clipping planes included.
    Packet,
}

/// What each integrator prepares once per render.
#[derive(Debug)]
pub enum IntegratorState {
    Emission,
    Single {
        /// Transmittance towards each light for shadow rays
        /// (`[integrator] shadow_cache`; None when off or nothing to cache).
        cache: Option<shadow_cache::ShadowCache>,
        kernel: Kernel,
        /// What became of each region's lattice, per light (`--stats`).
        outcomes: shadow_cache::Outcomes,
        /// How shadow rays cross velocity fields (`single::flow`).
        flow: single::flow::FlowShadows,
    },
    Volpath(volpath::VolpathState),
}

impl IntegratorState {
    /// The state `scene`'s integrator needs over `world` for rendering its
    /// frame at `spp` (the shadow cache's budget); `progress(done, total)`
    /// counts the shadow cache's lattice points as they are built.
    pub fn prepare(
        scene: &Scene,
        world: &World,
        spp: u32,
        progress: &(dyn Fn(u64, u64) + Sync),
    ) -> Result<IntegratorState> {
        let it = &scene.integrator;
        Ok(match it.kind {
            IntegratorKind::Emission => IntegratorState::Emission,
            IntegratorKind::Single => {
                // Caches and the grey kernels see the medium and the lights at the frame.
                let still = !world.medium.moves && !world.lights_move();
                let (cache, outcomes) = if it.shadow_cache && still {
                    let budget =
                        shadow_cache::Budget::of_render(scene, world, it.march_step(), spp);
                    shadow_cache::ShadowCache::build_within(
                        &world.medium,
                        &world.lights,
                        it.shadow_march_step(),
                        &budget,
                        progress,
                    )
                } else {
                    (None, shadow_cache::Outcomes::default())
                };
                let grey = match world.links.any() || !still || world.light_pick.is_tree() {
                    // The grey and packet marches know no links or time,
                    // and pick lights uniformly (not by the light BVH).
                    true => None,
                    false => {
                        single::grey::GreyScene::new(&world.medium, &world.lights, cache.as_ref())
                    }
                };
                let kernel = match grey {
                    None => Kernel::General,
                    Some(g) => {
                        // At any spp: from 1 to 4 a packet holds neighbouring
                        // pixels' samples (benches/README.md#packets-for-several-lights-coloured-media-and-neighbouring-pixels-2026-12-25-pack30).
                        if !world.medium.is_empty() && single::packet::grid(&g).is_some() {
                            Kernel::Packet
                        } else {
                            Kernel::Grey
                        }
                    }
                };
                let flow = single::flow::choose_shadow_nodes(
                    &world.medium,
                    &world.lights,
                    it.shadow_march_step(),
                    scene.camera.shutter_interval(),
                );
                IntegratorState::Single {
                    cache,
                    kernel,
                    outcomes,
                    flow,
                }
            }
            IntegratorKind::Volpath => {
                IntegratorState::Volpath(volpath::VolpathState::prepare(scene, world)?)
            }
        })
    }

    /// The single-scattering shadow cache, if any.
    pub fn shadow_cache(&self) -> Option<&shadow_cache::ShadowCache> {
        match self {
            IntegratorState::Single { cache, .. } => cache.as_ref(),
            _ => None,
        }
    }

    /// What the shadow cache did per light's map and per region and light
    /// (empty: off, or another integrator).
    pub fn cache_outcomes(&self) -> &shadow_cache::Outcomes {
        static NONE: shadow_cache::Outcomes = shadow_cache::Outcomes {
            maps: Vec::new(),
            regions: Vec::new(),
        };
        match self {
            IntegratorState::Single { outcomes, .. } => outcomes,
            _ => &NONE,
        }
    }

    /// How single scattering's shadow rays cross velocity fields
    /// (`FlowShadows::None` for other integrators).
    pub fn flow_shadows(&self) -> single::flow::FlowShadows {
        match self {
            IntegratorState::Single { flow, .. } => *flow,
            _ => single::flow::FlowShadows::None,
        }
    }

    /// The node spacing (voxels) at which shadow rays take velocity
    /// fields' flow (`single::flow`; None: exact lookups).
    #[inline]
    pub fn linear_flow(&self) -> Option<f32> {
        self.flow_shadows().spacing()
    }

    /// The single-scattering kernel (`General` for other integrators).
    pub fn kernel(&self) -> Kernel {
        match self {
            IntegratorState::Single { kernel, .. } => *kernel,
            _ => Kernel::General,
        }
    }
}

/// What an integrator reads of a prepared render: the world, its settings
/// and state, the camera (depths), the dipole's irradiance samples and the
/// film's light groups. A few references, copied freely.
#[derive(Clone, Copy)]
pub struct View<'a> {
    pub world: &'a World,
    pub settings: &'a IntegratorSettings,
    pub state: &'a IntegratorState,
    pub camera: &'a Camera,
    pub dipole: Option<&'a dipole::DipoleState>,
    pub film: &'a ExtrasSetup,
    /// The camera sample's time (`Instant::FRAME` unless something moves
    /// over an open shutter).
    pub time: Instant,
}

/// What a volume integrator returns for one camera ray up to `tmax`.
#[derive(Clone, Copy, Debug)]
pub struct VolumeResult {
    /// Emitted radiance reaching the camera (`Lv·Δ` of the emission term).
    pub emission: Rgb,
    /// In-scattered direct light reaching the camera.
    pub scatter: Rgb,
    /// Transmittance from the camera to `tmax`.
    pub tr: Rgb,
    /// Ray-march steps evaluated (empty-space steps skipped are not counted).
    pub steps: u32,
    /// Shadow rays traced towards lights.
    pub shadow_rays: u32,
}

impl VolumeResult {
    pub const VACUUM: VolumeResult = VolumeResult {
        emission: Rgb::ZERO,
        scatter: Rgb::ZERO,
        tr: Rgb::ONE,
        steps: 0,
        shadow_rays: 0,
    };
}

/// Russian roulette below this transmittance luminance (pbrt-v2: 1e-3, p = 0.5).
pub const RR_THRESHOLD: f32 = 1e-3;
pub const RR_CONTINUE: f32 = 0.5;

/// One march step's random numbers, read lazily by key (`sampler::dim`):
/// a number a step does not need (roulette above the threshold, the light
/// choice with one light, the shadow offset of a cached shadow) costs nothing,
/// and the others do not move.
#[derive(Clone, Copy)]
pub struct StepRandom<'a> {
    s: &'a Sampler,
    block: u64,
    i: u32,
}

impl<'a> StepRandom<'a> {
    pub fn new(s: &'a Sampler, block: u64, i: u32) -> Self {
        StepRandom { s, block, i }
    }

    #[inline]
    fn get(&self, k: u64) -> f32 {
        self.s.get(dim::step(self.block, self.i, k))
    }

    #[inline]
    pub fn roulette(&self) -> f32 {
        self.get(dim::STEP_ROULETTE)
    }

    /// Picks one of `n` lights: the ray's first step's number shifted by
    /// i/n mod 1, systematic sampling along the ray (Cochran 1977, ch. 8;
    /// docs/references.md#books): a ray's steps take the lights in turn
    /// (by their shares of [0, 1) when picked by power), while each step's
    /// draw stays uniform, so the sum stays unbiased.
    #[inline]
    pub fn light(&self, n: usize) -> f32 {
        let u = self.s.get(dim::step(self.block, 0, dim::STEP_LIGHT));
        let v = u + (self.i as usize % n.max(1)) as f32 / n.max(1) as f32;
        if v >= 1.0 {
            v - 1.0
        } else {
            v
        }
    }

    /// The shadow ray's march offset.
    #[inline]
    pub fn shadow(&self) -> f32 {
        self.get(dim::STEP_SHADOW)
    }

    /// The point on an area light.
    #[inline]
    pub fn area(&self) -> (f32, f32) {
        self.s
            .get_2d(self.block + dim::STEP_AREA + 2 * self.i as u64)
    }
}

/// The per-step source term: called at sample point `p` with the camera-ray
/// direction; returns in-scattered radiance per unit length (before Tr) and
/// the shadow rays it traced.
pub trait Source {
    /// `sigma_s`: σs at `p`, read by the march with the step's density
    /// (zero unless `SCATTERS`).
    fn scatter(&mut self, p: Vec3A, dir: Vec3A, sigma_s: Rgb, r: &StepRandom) -> (Rgb, u32);

    /// Whether `scatter` uses σs (the emission integrator's does not, so
    /// the march skips albedo lookups for it).
    const SCATTERS: bool = true;

    /// Whether the march reports each step to `tap` (extra outputs); a
    /// constant, so plain renders compile the calls away.
    const TAPPED: bool = false;

    /// The light the last `scatter` drew (`usize::MAX`: none).
    #[inline]
    fn light(&self) -> usize {
        usize::MAX
    }

    /// A non-empty step over `[t0, t1)` of transmittance `step_tr`, adding
    /// `dl` to the camera's radiance, `ds` of it in-scattered (both × Δ);
    /// `t0 == t1` with `step_tr = 0`: roulette ended the march at `t0`.
    #[inline]
    fn tap(&mut self, _t0: f32, _t1: f32, _step_tr: Rgb, _dl: Rgb, _ds: Rgb) {}

    /// The velocity shift the march took at the next `scatter`'s point
    /// (`MediumRay::flow_shift`), for its shadow ray's first node.
    #[inline]
    fn flow_origin(&mut self, _origin: Option<(usize, Vec3A)>) {}
}

/// A source whose steps also feed a pixel's light groups and deep samples.
pub struct Tapped<'a, S, E> {
    pub inner: S,
    pub ex: &'a mut E,
}

impl<S: Source, E: Extras> Source for Tapped<'_, S, E> {
    const TAPPED: bool = true;
    const SCATTERS: bool = S::SCATTERS;

    #[inline]
    fn scatter(&mut self, p: Vec3A, dir: Vec3A, sigma_s: Rgb, r: &StepRandom) -> (Rgb, u32) {
        self.inner.scatter(p, dir, sigma_s, r)
    }

    #[inline]
    fn flow_origin(&mut self, origin: Option<(usize, Vec3A)>) {
        self.inner.flow_origin(origin);
    }

    #[inline]
    fn tap(&mut self, t0: f32, t1: f32, step_tr: Rgb, dl: Rgb, ds: Rgb) {
        let j = self.inner.light();
        if j != usize::MAX && ds != Rgb::ZERO {
            self.ex.add_light(j, LIT_SINGLE, ds);
        }
        self.ex.deep_step(t0, t1, step_tr, dl);
    }
}

/// The march's samples along a ray inside the medium's `[t0, t1]`
/// (pbrt-v2's): `n = ceil((t1 − t0)/step)` of them spaced Δ = (t1 − t0)/n,
/// sample i at `t0 + (u + i)·Δ`, u the ray's march offset; `step` in the
/// finest volume the ray meets (docs/dev/conventions.md#scale-aware-steps).
#[derive(Clone, Copy, Debug)]
pub struct MarchSteps {
    pub t0: f32,
    pub t1: f32,
    pub n: u32,
    pub dt: f32,
    /// The march offset in steps (`at`).
    pub u: f32,
}

impl MarchSteps {
    /// The samples of `ray` at time `at` over `[0, tmax]`; `None` where it
    /// misses the medium or meets it in an empty interval.
    #[inline]
    pub fn new(
        medium: &Medium,
        (ray, at): (&Ray, Instant),
        tmax: f32,
        step: Step,
        s: &Sampler,
    ) -> Option<Self> {
        let (t0, t1, step) = medium.intersect_step_at(ray, at, 0.0, tmax, step)?;
        if t1 - t0 <= 0.0 {
            return None;
        }
        let n = ((t1 - t0) / step).ceil().max(1.0) as u32;
        let dt = (t1 - t0) / n as f32;
        let u = s.get(dim::MARCH_OFFSET);
        Some(MarchSteps { t0, t1, n, dt, u })
    }

    /// Sample `i`'s `t`.
    #[inline(always)]
    pub fn at(&self, i: u32) -> f32 {
        self.t0 + (self.u + i as f32) * self.dt
    }
}

/// pbrt-v2's volume march (docs/references.md#the-lecture, "EmissionIntegrator::Li"; docs/dev/conventions.md#emission-only-integrator):
/// `n = ceil((t1 − t0)/step)` samples spaced Δ, the first at `t0 + u·Δ`;
/// Tr accumulated segment by segment; Russian roulette below 1e-3;
/// `Lv += Tr·(Lve + S)`.
///
/// Three deliberate differences from pbrt-v2, none changing what the
/// estimator converges to as the step shrinks:
/// - *Segment τ of grids by the trapezoid rule on the march's own samples*
///   (pbrt-v2 marches each segment again at half the step with a fresh
///   random offset). One density lookup per step serves both σt and σs, and
///   τ stays a smooth function of the one jittered offset `u` instead of
///   picking up independent noise at every step: smoke64 reaches pbrt-v2's
///   16-spp error at 4 spp instead of 8 (docs/perf-log.md#2026-12-16-the-trapezoid-march). With the
///   grid jittered by `u`, a density jump inside a segment is integrated
///   without bias. The first and last partial segments take their midpoint
///   (exact for a constant grid, O(Δ³) otherwise); homogeneous and
///   exponential regions keep their closed forms.
/// - The returned Tr includes the last partial segment up to `t1` (pbrt-v2
///   stops at the last sample, biasing the camera-ray transmittance).
/// - Steps whose whole segment lies in empty majorant cells are skipped
///   (their τ, Lve and σs are exactly zero; only the roulette still runs),
///   with every step's random numbers keyed by its index so skipping
///   changes nothing else.
///
/// `at`: the sample's time; moving regions are met in their pose then.
#[inline]
pub fn march<S: Source>(
    medium: &Medium,
    (ray, at): (&Ray, Instant),
    tmax: f32,
    step: impl Into<Step>,
    s: &Sampler,
    source: &mut S,
) -> VolumeResult {
    let Some(steps) = MarchSteps::new(medium, (ray, at), tmax, step.into(), s) else {
        return VolumeResult::VACUUM;
    };
    let MarchSteps { t0, t1, n, dt, .. } = steps;
    let t_of = |i: u32| steps.at(i);
    let mut out = VolumeResult::VACUUM;
    let mut tr = Rgb::ONE;
    let mut lv = Rgb::ZERO;
    let mut scatter = Rgb::ZERO;
    let mut t_prev = t0;
    let mut mray = MediumRay::at(medium, ray, at);
    // Where the next non-empty stretch of the medium starts.
    let mut next_dense = mray.next_nonempty(t0, t1);
    // The grids' σt at the previous sample: the trapezoid's left node
    // (exactly 0 after an empty step).
    let mut st_prev = Rgb::ZERO;
    // The next step's (σt, σs), read one step early (see below).
    let mut ahead: Option<(u32, (Rgb, Rgb))> = None;
    // τ over a partial segment [a, b] at the medium's face: grids by the
    // midpoint rule (exact for a constant grid), closed forms as they are.
    let partial_tau = |mray: &MediumRay, a: f32, b: f32| {
        let m = 0.5 * (a + b);
        mray.sample(m, ray.at(m), false).0 * (b - a) + mray.tau_closed(a, b)
    };
    for i in 0..n {
        let t = t_of(i);
        let r = StepRandom::new(s, dim::block(0), i);
        let empty = t < next_dense;
        let mut step_tr = Rgb::ONE;
        let p = ray.at(t);
        let mut ss = Rgb::ZERO;
        if !empty {
            let (st, ss_p) = match ahead {
                Some((j, v)) if j == i => v,
                _ => mray.sample(t, p, S::SCATTERS),
            };
            // The next sample, when surely non-empty, read now: its loads
            // overlap this step's source term instead of following it.
            ahead = None;
            let tn = t_of(i + 1);
            if i + 1 < n && tn < mray.dense_until() {
                ahead = Some((i + 1, mray.sample(tn, ray.at(tn), S::SCATTERS)));
            }
            let tau = if i == 0 {
                partial_tau(&mray, t0, t)
            } else {
                0.5 * (st_prev + st) * (t - t_prev) + mray.tau_closed(t_prev, t)
            };
            step_tr = exp3(-tau);
            tr *= step_tr;
            out.steps += 1;
            st_prev = st;
            ss = ss_p;
        } else {
            st_prev = Rgb::ZERO;
        }
        if luminance(tr) < RR_THRESHOLD {
            if r.roulette() > RR_CONTINUE {
                if S::TAPPED {
                    source.tap(t, t, Rgb::ZERO, Rgb::ZERO, Rgb::ZERO);
                }
                out.tr = Rgb::ZERO;
                out.emission = lv * dt;
                out.scatter = scatter * dt;
                return out;
            }
            tr /= RR_CONTINUE;
        }
        if !empty {
            let le = if medium.emissive {
                tr * mray.lve(t, p)
            } else {
                Rgb::ZERO
            };
            lv += le;
            if S::SCATTERS && medium.advects {
                source.flow_origin(mray.flow_shift(t));
            }
            // Monomorphic: the emission integrator's source is a constant zero.
            let (ld, rays) = source.scatter(p, ray.d, ss, &r);
            let ls = tr * ld;
            scatter += ls;
            out.shadow_rays += rays;
            if S::TAPPED {
                source.tap(t_prev, t, step_tr, (le + ls) * dt, ls * dt);
            }
            next_dense = mray.next_nonempty(t, t1);
        }
        t_prev = t;
    }
    // The stretch from the last sample to the exit (see above).
    if t_prev < t1 && next_dense < t1 {
        let step_tr = exp3(-partial_tau(&mray, t_prev, t1));
        tr *= step_tr;
        if S::TAPPED {
            source.tap(t_prev, t1, step_tr, Rgb::ZERO, Rgb::ZERO);
        }
    }
    out.tr = tr;
    out.emission = lv * dt;
    out.scatter = scatter * dt;
    out
}

/// A smooth blob for the integrators' unit tests: density 1 − r/`radius`
/// (plus a `wobble` of sines), clamped to [0, 1], on a dense n³ grid over
/// [−1, 1]³, with base σa and σs.
#[cfg(test)]
pub(crate) fn test_blob(
    n: usize,
    radius: f32,
    wobble: f32,
    sigma_a: Rgb,
    sigma_s: Rgb,
) -> crate::volume::Region {
    use crate::volume::{DenseGrid, Density, Region};
    let mut data = Vec::with_capacity(n * n * n);
    for z in 0..n {
        for y in 0..n {
            for x in 0..n {
                let p = [x, y, z].map(|v| (v as f32 + 0.5) / n as f32 * 2.0 - 1.0);
                let r = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
                let w = wobble * (5.0 * p[0]).sin() * (4.0 * p[1]).cos();
                data.push((1.0 - r / radius + w).clamp(0.0, 1.0));
            }
        }
    }
    let ext = crate::math::Bounds3::new(Vec3A::splat(-1.0), Vec3A::splat(1.0));
    let mut r = Region::homogeneous(ext, sigma_a, sigma_s, Rgb::ZERO);
    r.density = Density::Dense(DenseGrid::new([n, n, n], data, "t").unwrap());
    r
}
