//! The path loop of pbrt-v4's VolPathIntegrator::Li (§14.3): delta tracking
//! through the medium (absorb, scatter or null at each tentative collision,
//! emission collected at every one), next-event estimation at each real
//! vertex, phase/BSDF sampling for the next direction, environment light on
//! escape with MIS, Russian roulette.
//!
//! `beta` is the path throughput over the hero channel's density, `r_u`
//! and `r_l` the rescaled densities of unidirectional and light sampling
//! per channel (pbrt-v4 §14.3.3); every estimate divides by their channel
//! average, which is spectral MIS by the balance heuristic.

use std::f32::consts::{FRAC_1_PI, PI};

use glam::Vec3A;

use super::light_pick::Weights;
use super::nee::{
    emission_nee, light_outside, light_pmf, light_weights, pick_light, power_over, weigh_emission,
    Scatter,
};
use super::state::{Ctx, PathState, Radiance, Segment};
use super::tracking::{Step, Tracker};
use super::{avg, dims};
use crate::accel::Hit;
use crate::light::Light;
use crate::math::Ray;
use crate::phase::orthonormal_basis;
use crate::scene::{Material, SubsurfaceMode};
use crate::Rgb;

/// Direct light at vertex `p`, already weighted, into `out` by light
/// group: every light (`VolpathState::all_lights`, outside translucent
/// meshes), else the one `pick_light` draws.
/// `w`: the medium vertex's light weights (`nee::light_weights`).
pub fn sample_ld(
    ctx: &mut Ctx,
    st: &PathState,
    p: Vec3A,
    sc: &Scatter,
    w: Option<&Weights>,
    out: &mut Radiance,
) {
    if ctx.vs.all_lights && st.inside.is_none() {
        for j in 0..ctx.world.lights.len() {
            let ld = light_outside(ctx, st, p, sc, j, 1.0, j as u64, 1.0);
            out.add(st.slot, st.depth, ld, ctx.film.group(j));
        }
        return;
    }
    let Some((j, pmf)) = pick_light(ctx, st, p, sc, w) else {
        return;
    };
    let ld = match st.inside {
        // Inside translucent mesh `m`: lit by the lights linked to it.
        Some(m) if !ctx.world.links.lights_surface(j, m) => Rgb::ZERO,
        Some(m) => {
            let light = &ctx.world.lights[j].at(ctx.at.frames);
            super::dielectric::nee_inside(ctx, st, m, p, sc, light, pmf)
        }
        // Drawn by contribution, any light's estimate is worth `worth`.
        None => light_outside(ctx, st, p, sc, j, pmf, 0, w.map_or(1.0, Weights::worth)),
    };
    out.add(st.slot, st.depth, ld, ctx.film.group(j));
}

/// Volume emission at vertex `p` by next-event estimation, into the
/// `other` light group as the emission paths meet (no one light's): at
/// every medium and diffuse vertex outside translucent meshes below the
/// depth limit, which are the vertices `nee::samples_emission` weighs.
#[inline]
fn sample_emission(ctx: &mut Ctx, st: &PathState, p: Vec3A, sc: &Scatter, out: &mut Radiance) {
    if st.inside.is_some() || st.depth >= ctx.it.max_depth || ctx.vs.emitters.is_empty() {
        return;
    }
    let le = emission_nee(ctx, st, p, sc);
    out.add(st.slot, st.depth, le, ctx.film.other);
}

/// Track `ray` over `[0, tmax]` through the medium the path is in.
pub fn medium_segment(
    ctx: &mut Ctx,
    ray: &Ray,
    tmax: f32,
    st: &mut PathState,
    out: &mut Radiance,
) -> Segment {
    if let Some(m) = st.inside {
        return super::dielectric::interior_segment(ctx, m, ray, tmax, st, out);
    }
    let (world, it, film) = (ctx.world, ctx.it, ctx.film);
    if world.medium.is_empty() {
        return Segment::Passed;
    }
    // Built in place (`Tracker::start`): no copy of its kilobytes.
    let mut tr = Tracker::start(&world.medium, (ray, ctx.at), (0.0, tmax), ctx.hero);
    tr.take_regions(&ctx.vs.tracks, true, |_| true);
    if tr.is_empty() {
        return Segment::Passed;
    }
    let h = ctx.hero;
    let max_depth = it.max_depth;
    let emits = tr.emits();
    let mut k = 0u64;
    let result = loop {
        let u = ctx
            .s
            .get(dims::stream(st.path, st.seg, dims::STREAM_TRACK, 2 * k));
        let um = ctx
            .s
            .get(dims::stream(st.path, st.seg, dims::STREAM_TRACK, 2 * k + 1));
        k += 1;
        let c = match tr.next(u) {
            Step::End {
                t_maj,
                t_maj_tracked,
            } => {
                let th = t_maj[h];
                st.beta *= t_maj / th;
                st.r_u *= t_maj / th;
                st.r_l *= t_maj_tracked / th;
                break Segment::Passed;
            }
            Step::Collision(c) => c,
        };
        let pdf_event = c.t_maj[h] * c.sigma_maj[h];
        if emits && st.depth < max_depth {
            // The collision estimator of emission (pbrt-v4: L += β'·Le/r_e).
            let le = tr.lve(c.p);
            if le != Rgb::ZERO {
                let w = c.t_maj / pdf_event;
                let r_e = avg(st.r_u * c.sigma_maj * w);
                if r_e > 0.0 {
                    let mis = weigh_emission(ctx, st, c.p, r_e, c.t_maj_tracked / pdf_event);
                    out.add(st.slot, st.depth, st.beta * w * le * mis, film.other);
                }
            }
        }
        let p_absorb = c.sigma_a[h] / c.sigma_maj[h];
        let p_scatter = c.sigma_s[h] / c.sigma_maj[h];
        if um < p_absorb {
            break Segment::Terminated;
        }
        if um < p_absorb + p_scatter {
            if st.depth >= max_depth {
                break Segment::Terminated;
            }
            st.depth += 1;
            let pdf = c.t_maj[h] * c.sigma_s[h];
            let w = c.t_maj * c.sigma_s / pdf;
            st.beta *= w;
            st.r_u *= w;
            if !st.alive() {
                break Segment::Terminated;
            }
            let mix = tr.phase_mix(c.p, st.u(ctx.s, dims::PICK));
            let sc = Scatter::Phase { mix, d: ray.d };
            let w = light_weights(ctx, c.p, &sc);
            // Kept for the hits of the next segment (`light_pmf`).
            st.light_norm = w.map(|w| w.sum);
            sample_ld(ctx, st, c.p, &sc, w.as_ref(), out);
            sample_emission(ctx, st, c.p, &sc, out);
            let (wi, pdf) = mix.sample(ray.d, st.u(ctx.s, dims::PICK), st.u2(ctx.s, dims::DIR_U0));
            if !(pdf > 0.0) {
                break Segment::Terminated;
            }
            // The mixture samples its own density: p/pdf = 1.
            st.r_l = st.r_u / pdf;
            st.vertex = c.p;
            st.vertex_n = Vec3A::ZERO;
            st.specular = false;
            break Segment::Scattered(Ray::new(c.p, wi));
        }
        // Null collision.
        let pdf = c.t_maj[h] * c.sigma_n[h];
        if !(pdf > 0.0) {
            break Segment::Terminated;
        }
        let w = c.t_maj * c.sigma_n / pdf;
        st.beta *= w;
        st.r_u *= w;
        st.r_l *= c.t_maj_tracked * c.sigma_maj_tracked / pdf;
        if !st.alive() {
            break Segment::Terminated;
        }
    };
    ctx.steps += tr.steps;
    result
}

/// The nearest area light that `ray` reaches before `tmax` from its
/// emitting side: (light, distance).
#[inline]
fn area_crossing(ctx: &Ctx, ray: &Ray, tmax: f32) -> Option<(usize, f32)> {
    let eps = ctx.world.accel.epsilon();
    let mut best: Option<(usize, f32)> = None;
    for (j, light) in ctx.world.lights.iter().enumerate() {
        if let Light::Area(a) = &*light.at(ctx.at.frames) {
            let lim = best.map_or(tmax, |(_, t)| t);
            if let Some(t) = a.hit(ray, eps, lim) {
                best = Some((j, t));
            }
        }
    }
    best
}

/// Area light `j`'s radiance reaching the path at distance `t` along `ray`,
/// weighted against next-event estimation from the last vertex (pbrt-v4's
/// surface-emission MIS).
fn reach_area_light(ctx: &Ctx, ray: &Ray, j: usize, t: f32, st: &PathState, out: &mut Radiance) {
    let Light::Area(a) = &*ctx.world.lights[j].at(ctx.at.frames) else {
        return;
    };
    // Shaped by the direction it leaves the light towards the vertex.
    let le = a.emitted_at(ray.at(t), -ray.d.normalize_or_zero());
    add_light_hit(ctx, st, out, j, le, || {
        let d = ray.at(t) - st.vertex;
        let dist = d.length();
        a.pdf(st.vertex, d / dist, dist)
    });
}

/// An emissive mesh's radiance where the path meets its surface at `hit`,
/// weighted as `reach_area_light`'s.
fn reach_mesh_light(ctx: &Ctx, ray: &Ray, hit: &Hit, st: &PathState, out: &mut Radiance) {
    let Some((j, m)) = ctx.world.emitter(hit.mesh) else {
        return;
    };
    let le = m.emitted(hit.prim, -ray.d.normalize_or_zero());
    add_light_hit(ctx, st, out, j, le, || m.pdf(st.vertex, hit.p, hit.prim));
}

/// Light `j`'s radiance `le` met by the path, with its light-sampling
/// density `pdf()` from the last vertex for the power heuristic (full
/// weight after a vertex that samples no light).
#[inline]
fn add_light_hit(
    ctx: &Ctx,
    st: &PathState,
    out: &mut Radiance,
    j: usize,
    le: Rgb,
    pdf: impl FnOnce() -> f32,
) {
    if le == Rgb::ZERO || nee_only(ctx, st, j) {
        return;
    }
    let ru = avg(st.r_u);
    let v = if st.specular || st.depth == 0 {
        st.beta * le / ru
    } else {
        let rl = avg(st.r_l * (light_pmf(ctx, st, j) * pdf()));
        st.beta * le * power_over(ru, rl)
    };
    out.add(st.slot, st.depth, v, ctx.film.group(j));
}

/// Whether the path's hit of light `j` counts nothing: a linked light is
/// estimated by next-event estimation alone (its links and shadow links
/// apply to that shadow ray; a path through an unshadowing volume could
/// not honour them), except after a vertex that samples no light (the
/// camera, a specular or interior vertex), whose hits keep their whole
/// weight and ignore links.
#[inline]
fn nee_only(ctx: &Ctx, st: &PathState, j: usize) -> bool {
    !(st.specular || st.depth == 0 || ctx.world.links.is_plain(j))
}

/// Environment light and soft suns reaching a ray that left the scene.
fn escape(ctx: &Ctx, ray: &Ray, st: &PathState, out: &mut Radiance) {
    for (j, light) in ctx.world.lights.iter().enumerate() {
        let light = &light.at(ctx.at.frames);
        if !light.is_delta() {
            add_light_hit(ctx, st, out, j, light.le(ray.d), || light.pdf_li(ray.d));
        }
    }
}

/// Cosine-weighted direction about `n` (Malley's method).
#[inline]
fn cosine_hemisphere(n: Vec3A, u: (f32, f32)) -> (Vec3A, f32) {
    let r = u.0.sqrt();
    let (s, c) = (2.0 * PI * u.1).sin_cos();
    let z = (1.0 - u.0).max(0.0).sqrt();
    let (a, b) = orthonormal_basis(n);
    (
        (a * (r * c) + b * (r * s) + n * z).normalize(),
        z * FRAC_1_PI,
    )
}

/// Scatter at a surface hit; the next ray, or None when the path ends.
fn surface(
    ctx: &mut Ctx,
    ray: &Ray,
    hit: &Hit,
    st: &mut PathState,
    out: &mut Radiance,
) -> Option<Ray> {
    let (world, it, film, dipole) = (ctx.world, ctx.it, ctx.film, ctx.dipole);
    match &world.materials[hit.mesh as usize] {
        Material::Diffuse { color } => {
            if st.depth >= it.max_depth {
                return None;
            }
            st.depth += 1;
            // The side the path arrived from (as `surface::lambertian`).
            let ng = if hit.ng.dot(ray.d) > 0.0 {
                -hit.ng
            } else {
                hit.ng
            };
            let ns = if hit.ns.dot(ng) < 0.0 {
                -hit.ns
            } else {
                hit.ns
            };
            let albedo = Rgb::from(*color);
            let p = hit.p + ng * (2.0 * world.accel.epsilon());
            let sc = Scatter::Lambert {
                ns,
                ng,
                albedo,
                mesh: hit.mesh,
            };
            st.light_norm = None;
            sample_ld(ctx, st, p, &sc, None, out);
            sample_emission(ctx, st, p, &sc, out);
            let (wi, pdf) = cosine_hemisphere(ns, st.u2(ctx.s, dims::DIR_U0));
            if ng.dot(wi) <= 0.0 || !(pdf > 0.0) {
                return None;
            }
            // f·cos/pdf = albedo for the cosine-sampled Lambertian.
            st.beta *= albedo;
            st.r_l = st.r_u / pdf;
            st.vertex = p;
            st.vertex_n = ns;
            st.specular = false;
            Some(Ray::new(p, wi))
        }
        Material::Subsurface(_) => match it.subsurface {
            SubsurfaceMode::Dipole => {
                // The dipole's Lo is the material's whole radiance (pbrt-v2):
                // light that entered and left it, one bounce deeper.
                if let Some(d) = dipole {
                    let (_, lo) = d.shade(hit, ray.d);
                    // The pre-pass gathered every light: no one group.
                    out.add(st.slot, st.depth + 1, st.beta * lo, film.other);
                }
                None
            }
            SubsurfaceMode::Mcrt => super::dielectric::scatter(ctx, ray, hit, st),
        },
    }
}

/// pbrt-v4's Russian roulette on β·η²/avg(r_u) after the second bounce.
#[inline]
fn survives_roulette(ctx: &Ctx, st: &mut PathState) -> bool {
    if st.depth <= 1 {
        return true;
    }
    let rr = (st.beta * st.eta_scale / avg(st.r_u)).max_element();
    if rr >= 1.0 || !rr.is_finite() {
        return rr.is_finite();
    }
    let q = (1.0 - rr).max(0.0);
    if st.u(ctx.s, dims::ROULETTE) < q {
        return false;
    }
    st.beta /= 1.0 - q;
    true
}

/// Continue a path along `ray`. With `first`, the ray has already reached
/// that hit (its medium segment accounted for): start by scattering there.
pub fn trace(
    ctx: &mut Ctx,
    mut ray: Ray,
    st: &mut PathState,
    mut first: Option<Hit>,
    out: &mut Radiance,
) {
    let max_segments = ctx.it.max_depth as u64 * 4 + 64;
    loop {
        if st.seg as u64 > max_segments {
            return;
        }
        let (hit, skip_medium) = match first.take() {
            Some(h) => (Some(h), true),
            None => (
                ctx.world
                    .accel
                    .intersect_at(&ray, f32::INFINITY, ctx.at.frames),
                false,
            ),
        };
        let t_hit = hit.as_ref().map_or(f32::INFINITY, |h| h.t);
        // An area light before the surface ends the segment there.
        let crossing = if skip_medium {
            None
        } else {
            area_crossing(ctx, &ray, t_hit)
        };
        if !skip_medium {
            let tmax = crossing.map_or(t_hit, |(_, t)| t);
            match medium_segment(ctx, &ray, tmax, st, out) {
                Segment::Terminated => return,
                Segment::Scattered(next) => {
                    ray = next;
                    if !survives_roulette(ctx, st) {
                        return;
                    }
                    st.seg += 1;
                    continue;
                }
                Segment::Passed => {}
            }
        }
        if let Some((j, t)) = crossing {
            // Lights do not block: add what it emits, go on through it.
            reach_area_light(ctx, &ray, j, t, st, out);
            ray = Ray::new(ray.at(t), ray.d);
            st.seg += 1;
            continue;
        }
        let Some(h) = hit else {
            escape(ctx, &ray, st, out);
            return;
        };
        // The camera's own hit is the caller's (`volpath::li`).
        if !skip_medium {
            reach_mesh_light(ctx, &ray, &h, st, out);
        }
        match surface(ctx, &ray, &h, st, out) {
            Some(next) => ray = next,
            None => return,
        }
        if !st.alive() || !survives_roulette(ctx, st) {
            return;
        }
        st.seg += 1;
    }
}
