//! pbrt-v2's SingleScatteringIntegrator (docs/references.md#the-lecture, "Single scattering";
//! docs/dev/conventions.md#single-scattering-integrator): the shared march plus, at each step with σs ≠ 0, direct
//! light from one light picked uniformly (by power among area lights,
//! `LightPick`), attenuated along a shadow ray (area lights: at one point
//! sampled by their density, docs/dev/conventions.md#area-lights).

pub mod flow;
pub mod grey;
pub mod packet;

use glam::Vec3A;

use super::shadow_cache::{Cursor, ShadowCache};
use super::{march, Kernel, Source, StepRandom, Tapped, View, VolumeResult};
use crate::accel::Accel;
use crate::film::extras::Extras;
use crate::light::link::LightLinks;
use crate::light::{Light, LightPick, LightSample};
use crate::math::{exp3, Ray};
use crate::sampler::Sampler;
use crate::volume::flow_nodes::ShadowNodes;
use crate::volume::{Instant, Medium, Step};
use crate::world::World;
use crate::Rgb;

/// Transmittance from `p` towards a sampled light: 0 when a surface blocks
/// it, else e^(−τ) through every volume, τ marched with `step` (closed form
/// through homogeneous and exponential regions).
#[inline]
pub fn light_transmittance<O: Fn(&Ray, f32) -> bool>(
    medium: &Medium,
    occluded: &O,
    p: Vec3A,
    ls: &LightSample,
    step: impl Into<Step>,
    u: f32,
) -> Rgb {
    light_transmittance_at(medium, occluded, (p, Instant::FRAME), ls, step, u)
}

/// `light_transmittance` from `p` at time `at` (moving volumes met in
/// their pose then).
#[inline]
pub fn light_transmittance_at<O: Fn(&Ray, f32) -> bool>(
    medium: &Medium,
    occluded: &O,
    (p, at): (Vec3A, Instant),
    ls: &LightSample,
    step: impl Into<Step>,
    u: f32,
) -> Rgb {
    light_transmittance_along(medium, occluded, (p, at), ls, step, u, None)
}

/// `light_transmittance_at`; with `nodes`, through velocity fields whose
/// flow is piecewise linear along the ray (`flow`).
#[inline]
pub fn light_transmittance_along<O: Fn(&Ray, f32) -> bool>(
    medium: &Medium,
    occluded: &O,
    (p, at): (Vec3A, Instant),
    ls: &LightSample,
    step: impl Into<Step>,
    u: f32,
    nodes: Option<ShadowNodes>,
) -> Rgb {
    let step = step.into();
    shadowed(medium, occluded, p, ls, |r| {
        medium.tau_nodes(r, at, (0.0, ls.dist), step, u, nodes)
    })
}

/// 0 when `occluded`, else e^(−`tau`) along the shadow ray (1 without a medium).
#[inline(always)]
fn shadowed<O: Fn(&Ray, f32) -> bool>(
    medium: &Medium,
    occluded: &O,
    p: Vec3A,
    ls: &LightSample,
    tau: impl FnOnce(&Ray) -> Rgb,
) -> Rgb {
    let shadow = Ray::new(p, ls.wi);
    if occluded(&shadow, ls.dist) {
        return Rgb::ZERO;
    }
    if medium.is_empty() {
        return Rgb::ONE;
    }
    exp3(-tau(&shadow))
}

/// `light_transmittance` towards light `j` under its shadow link: only
/// the volumes and surfaces in it attenuate.
#[inline(never)]
pub fn linked_transmittance(
    world: &World,
    j: usize,
    (p, at): (Vec3A, Instant),
    ls: &LightSample,
    step: impl Into<Step>,
    u: f32,
) -> Rgb {
    let (links, medium, step) = (&world.links, &world.medium, step.into());
    let occluded = |r: &Ray, t: f32| links.occluded(&world.accel, j, r, t, at.frames);
    shadowed(medium, &occluded, p, ls, |r| {
        links.tau(medium, j, (r, at), (0.0, ls.dist), step, u)
    })
}

/// The single-scattering source term at a march step.
pub struct SingleScatter<'a, O> {
    pub medium: &'a Medium,
    pub lights: &'a [Light],
    /// By power among area lights (None: uniform).
    pub pick: Option<&'a LightPick>,
    pub shadow_step: Step,
    /// The volume part of shadow rays, where it covers the point.
    pub cache: Option<&'a ShadowCache>,
    /// Surfaces between a point and a light (`ray`, `tmax`) → blocked.
    pub occluded: O,
    /// The light the last step drew (light groups).
    pub last_light: usize,
    /// The cache corners of the last step (consecutive steps share them).
    pub cursor: Cursor,
    /// Light links and the surfaces they pass through (None: no light is
    /// linked, every light takes the plain path).
    pub linked: Option<(&'a LightLinks, &'a Accel)>,
    /// The camera sample's time: shadow rays meet moving volumes then.
    pub at: Instant,
    /// Shadow rays take velocity fields' flow at nodes this many voxels
    /// apart (`flow`; None: exact lookups).
    pub linear_flow: Option<f32>,
    /// The camera march's shift at the next point (`Source::flow_origin`).
    pub origin: Option<(usize, Vec3A)>,
}

impl<'a, O> SingleScatter<'a, O> {
    /// The source term before a camera ray's first step.
    pub fn new(
        medium: &'a Medium,
        lights: &'a [Light],
        shadow_step: impl Into<Step>,
        cache: Option<&'a ShadowCache>,
        occluded: O,
    ) -> Self {
        SingleScatter {
            medium,
            lights,
            pick: None,
            shadow_step: shadow_step.into(),
            cache,
            occluded,
            last_light: usize::MAX,
            cursor: Cursor::default(),
            linked: None,
            at: Instant::FRAME,
            linear_flow: None,
            origin: None,
        }
    }

    /// Follow `world`'s light links (when some light is linked).
    pub fn with_links(mut self, world: &'a World) -> Self {
        if world.links.any() {
            self.linked = Some((&world.links, &world.accel));
        }
        self
    }
}

impl<O: Fn(&Ray, f32) -> bool> SingleScatter<'_, O> {
    /// Shadow rays' nodes: `linear_flow` apart, node 0 the camera's shift.
    #[inline(always)]
    fn nodes(&self) -> Option<ShadowNodes> {
        self.linear_flow.map(|voxels| ShadowNodes {
            voxels,
            origin: self.origin,
        })
    }

    /// A sampled light's term (area light, soft sun): one point or
    /// direction on it, shadowed exactly (the cache holds delta lights
    /// only), divided by its solid-angle density.
    #[inline(never)]
    fn sampled(
        &self,
        light: &Light,
        p: Vec3A,
        dir: Vec3A,
        ss: Rgb,
        r: &StepRandom,
        inv_pmf: f32,
    ) -> (Rgb, u32) {
        let ls = light.sample(p, r.area());
        if ls.li == Rgb::ZERO || !(ls.pdf > 0.0) {
            return (Rgb::ZERO, 0);
        }
        let seg = LightSample {
            wi: ls.wi,
            li: ls.li,
            dist: ls.dist,
        };
        let tr = light_transmittance_along(
            self.medium,
            &self.occluded,
            (p, self.at),
            &seg,
            self.shadow_step,
            r.shadow(),
            self.nodes(),
        );
        let phase = self.medium.phase_at(p, self.at, dir.dot(ls.wi));
        (ss * phase * ls.li * tr * (inv_pmf / ls.pdf), 1)
    }

    /// Light `j`'s term under its links: σs·p over the volumes it lights
    /// (zero: no shadow ray), shadowed by the objects in its shadow link.
    #[allow(clippy::too_many_arguments)]
    #[inline(never)]
    fn linked(
        &mut self,
        (lk, accel): (&LightLinks, &Accel),
        j: usize,
        p: Vec3A,
        dir: Vec3A,
        ss: Rgb,
        r: &StepRandom,
        inv_pmf: f32,
    ) -> (Rgb, u32) {
        let light = &self.lights[j].at(self.at.frames);
        let (ls, inv_pdf) = match light {
            _ if light.is_sampled() => {
                let s = light.sample(p, r.area());
                let inv = if s.pdf > 0.0 { 1.0 / s.pdf } else { 0.0 };
                let one = LightSample {
                    wi: s.wi,
                    li: s.li,
                    dist: s.dist,
                };
                (one, inv)
            }
            _ => (light.sample_li(p), 1.0),
        };
        if ls.li == Rgb::ZERO || inv_pdf == 0.0 {
            return (Rgb::ZERO, 0);
        }
        let cos = dir.dot(ls.wi);
        let sp = if lk.lights_all_volumes(j) {
            ss * self.medium.phase_at(p, self.at, cos)
        } else {
            lk.scattering(self.medium, j, p, cos)
        };
        if sp == Rgb::ZERO {
            return (Rgb::ZERO, 0);
        }
        let shadow = Ray::new(p, ls.wi);
        if lk.occluded(accel, j, &shadow, ls.dist, self.at.frames) {
            return (Rgb::ZERO, 1);
        }
        // The cache holds every volume's τ: only for lights all of them shadow.
        let cached = match self.cache {
            Some(c) if lk.all_volumes_shadow(j) => c.tau_at(j, p, &mut self.cursor),
            _ => None,
        };
        let tau = cached.unwrap_or_else(|| {
            lk.tau(
                self.medium,
                j,
                (&shadow, self.at),
                (0.0, ls.dist),
                self.shadow_step,
                r.shadow(),
            )
        });
        (sp * ls.li * exp3(-tau) * (inv_pmf * inv_pdf), 1)
    }
}

impl<O: Fn(&Ray, f32) -> bool> Source for SingleScatter<'_, O> {
    // Always inlined into the march, as before the tapped march existed
    // (a second instance made LLVM call it out of line).
    #[inline(always)]
    fn scatter(&mut self, p: Vec3A, dir: Vec3A, ss: Rgb, r: &StepRandom) -> (Rgb, u32) {
        let n = self.lights.len();
        if n == 0 {
            return (Rgb::ZERO, 0);
        }
        if ss == Rgb::ZERO {
            return (Rgb::ZERO, 0);
        }
        // 1/pmf: n exactly when uniform (the choice of before).
        let (j, inv_pmf) = match self.pick {
            Some(pk) if n > 1 => {
                // A medium point: no normal.
                let Some((j, pmf)) = pk.sample(r.light(n), n, p, Vec3A::ZERO) else {
                    self.last_light = usize::MAX;
                    return (Rgb::ZERO, 0);
                };
                (j, if pk.is_uniform() { n as f32 } else { 1.0 / pmf })
            }
            _ if n == 1 => (0, 1.0),
            _ => (((r.light(n) * n as f32) as usize).min(n - 1), n as f32),
        };
        self.last_light = j;
        if let Some(l) = self.linked {
            if !l.0.is_plain(j) {
                return self.linked(l, j, p, dir, ss, r, inv_pmf);
            }
        }
        let light = &self.lights[j].at(self.at.frames);
        if light.is_sampled() {
            return self.sampled(light, p, dir, ss, r, inv_pmf);
        }
        let ls = light.sample_li(p);
        if ls.li == Rgb::ZERO {
            return (Rgb::ZERO, 0);
        }
        let cached = match self.cache {
            Some(c) => c.tau_at(j, p, &mut self.cursor),
            None => None,
        };
        let tr = match cached {
            // Surfaces still shadow exactly; the cache holds the volume part.
            Some(tau) => {
                if (self.occluded)(&Ray::new(p, ls.wi), ls.dist) {
                    Rgb::ZERO
                } else {
                    exp3(-tau)
                }
            }
            None => light_transmittance_along(
                self.medium,
                &self.occluded,
                (p, self.at),
                &ls,
                self.shadow_step,
                r.shadow(),
                self.nodes(),
            ),
        };
        // pbrt-v2 evaluates p(w, −wo) with w = −ray.d: cosθ = dot(ray.d, ωlight).
        let phase = self.medium.phase_at(p, self.at, dir.dot(ls.wi));
        // Delta lights: pdf 1; the light choice weighs by 1/pmf.
        (ss * phase * ls.li * tr * inv_pmf, 1)
    }

    #[inline]
    fn light(&self) -> usize {
        self.last_light
    }

    #[inline(always)]
    fn flow_origin(&mut self, origin: Option<(usize, Vec3A)>) {
        self.origin = origin;
    }
}

/// Single-scattering integration of `ray` (unit direction) over
/// `[0, tmax]` through `view`'s world with the prepared `cache` and
/// `kernel`, feeding `ex`'s light groups and deep samples when it is on.
#[inline]
pub fn integrate<E: Extras>(
    view: &View,
    cache: Option<&ShadowCache>,
    kernel: Kernel,
    ray: &Ray,
    tmax: f32,
    s: &Sampler,
    ex: &mut E,
) -> VolumeResult {
    let (w, it) = (view.world, view.settings);
    let occluded = |r: &Ray, t: f32| w.accel.occluded_at(r, t, view.time.frames);
    let (step, shadow_step) = (it.march_step(), it.shadow_march_step());
    if E::ON {
        let linear = view.state.linear_flow();
        return tapped(
            w,
            (cache, linear),
            (ray, view.time),
            tmax,
            (step, shadow_step),
            s,
            ex,
        );
    }
    // Prepare chose the general kernel for a moving medium.
    if kernel != Kernel::General {
        if let Some(g) = grey::GreyScene::new(&w.medium, &w.lights, cache) {
            let (step, shadow_step) = g.steps(step, shadow_step);
            // No surfaces block a shadow ray: the march without the test
            // (as the packets skip it).
            if w.accel.is_empty() {
                let open = |_: &Ray, _: f32| false;
                return grey::march(&g, &open, ray, tmax, step, shadow_step, s);
            }
            return grey::march(&g, &occluded, ray, tmax, step, shadow_step, s);
        }
    }
    let mut src =
        SingleScatter::new(&w.medium, &w.lights, shadow_step, cache, occluded).with_links(w);
    src.pick = Some(&w.light_pick);
    src.at = view.time;
    src.linear_flow = view.state.linear_flow();
    march(&w.medium, (ray, view.time), tmax, step, s, &mut src)
}

/// The general march feeding extra outputs (kept out of line: the plain
/// march stays as small as it was); `steps`: (step, shadow step).
#[inline(never)]
fn tapped<E: Extras>(
    w: &World,
    (cache, linear_flow): (Option<&ShadowCache>, Option<f32>),
    (ray, at): (&Ray, Instant),
    tmax: f32,
    (step, shadow_step): (Step, Step),
    s: &Sampler,
    ex: &mut E,
) -> VolumeResult {
    let occluded = |r: &Ray, t: f32| w.accel.occluded_at(r, t, at.frames);
    let mut inner =
        SingleScatter::new(&w.medium, &w.lights, shadow_step, cache, occluded).with_links(w);
    inner.pick = Some(&w.light_pick);
    inner.at = at;
    inner.linear_flow = linear_flow;
    let mut t = Tapped { inner, ex };
    march(&w.medium, (ray, at), tmax, step, s, &mut t)
}

#[cfg(test)]
mod tests;
