//! Next-event estimation: one light picked uniformly, its transmittance by
//! ratio tracking, and the weights of pbrt-v4's `SampleLd` — spectral MIS
//! by the balance heuristic over the colour channels, then the power
//! heuristic (Veach 1997, §9.2.4) between light sampling and phase/BSDF
//! sampling on the channel-averaged densities (the environment and area
//! lights can be reached both ways; delta lights only by light sampling).

use std::f32::consts::FRAC_1_PI;

use glam::Vec3A;

use super::light_pick::{Weights, MAX_LIGHTS};
use super::state::{Ctx, PathState};
use super::tracking::{PhaseMix, Step, Tracker};
use super::{avg, dims};
use crate::math::{exp3, Ray};
use crate::Rgb;

/// What scatters light at a path vertex (built on the stack per vertex and
/// passed by reference: the phase mixture's size costs no copies).
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug)]
pub enum Scatter {
    /// A medium collision: the phase mixture and the path's direction of
    /// travel into the vertex (so cosθ = dot(d, ωlight), docs/dev/conventions.md#phase-functions).
    Phase { mix: PhaseMix, d: Vec3A },
    /// A Lambertian surface (`mesh`, an `Accel` id): shading and geometric
    /// normals on the side the path arrived from.
    Lambert {
        ns: Vec3A,
        ng: Vec3A,
        albedo: Rgb,
        mesh: u32,
    },
}

impl Scatter {
    /// The normal light picking weighs incidence by: the shading normal
    /// at a surface, zero in a medium.
    #[inline]
    pub fn normal(&self) -> Vec3A {
        match *self {
            Scatter::Phase { .. } => Vec3A::ZERO,
            Scatter::Lambert { ns, .. } => ns,
        }
    }

    /// f (phase value or BRDF × cosine) towards `wi` and the density with
    /// which phase/BSDF sampling would pick `wi`.
    #[inline]
    pub fn eval(&self, wi: Vec3A) -> (Rgb, f32) {
        match *self {
            Scatter::Phase { mix, d } => {
                let p = mix.eval(d.dot(wi));
                (Rgb::splat(p), p)
            }
            Scatter::Lambert { ns, ng, albedo, .. } => {
                let c = ns.dot(wi);
                if c <= 0.0 || ng.dot(wi) <= 0.0 {
                    return (Rgb::ZERO, 0.0);
                }
                (albedo * (c * FRAC_1_PI), c * FRAC_1_PI)
            }
        }
    }
}

/// Power heuristic on channel-averaged ratios: the weight of the technique
/// with ratio `a` against one with `b`, divided by `a` (the estimator's 1/p).
#[inline]
pub fn power_over(a: f32, b: f32) -> f32 {
    let d = a * a + b * b;
    if d > 0.0 {
        a / d
    } else {
        0.0
    }
}

/// Below this estimate (×worth) a ratio-tracked ray plays roulette,
/// surviving with probability estimate / this, a weight window (Vorba &
/// Křivánek 2016, docs/references.md#papers; pbrt-v4's SampleLd plays it
/// below 0.05 at 1 in 4, on the estimate alone). With the worth, 0.5
/// gives the bench cloud 1.09× less squared error × instructions; without
/// it, none (benches/README.md#contribution-scaled-shadow-roulette-2026-12-25-vol31).
const ROULETTE_BELOW: f32 = 0.5;
/// The least probability of surviving it: one roulette's weight ≤ 10.
const ROULETTE_MIN_KEEP: f32 = 0.1;

/// How a ratio-tracked ray's roulette judges its estimate.
#[derive(Clone, Copy, Debug)]
pub enum Roulette {
    /// A weight window on the estimate × what the ray's light is worth at
    /// the vertex (`Weights::worth`; 1: unknown): shadow rays.
    Window(f32),
    /// pbrt-v4's SampleLd rule, 1 in 4 below 0.05: the camera ray, whose
    /// T is the `transmittance` AOV (the compositor's alpha), which a
    /// window would make noisy wherever T < 0.5.
    Low,
}

/// Ratio-tracking transmittance along `ray` over `[0, tmax]` through the
/// global medium: `(T_ray, r_l, r_u)` as pbrt-v4's SampleLd keeps them
/// (closed-form regions multiply T_ray and r_u by e^(−τ) and leave r_l).
/// `dim(k)` keys the k-th random number; `roulette` is its rule.
pub fn transmittance(
    ctx: &mut Ctx,
    ray: &Ray,
    tmax: f32,
    roulette: Roulette,
    dim: impl Fn(u64) -> u64,
) -> (Rgb, Rgb, Rgb) {
    transmittance_to(ctx, usize::MAX, ray, tmax, roulette, dim)
}

/// `transmittance` towards light `j` (`usize::MAX`: through every
/// volume): only the volumes in its shadow link attenuate.
pub fn transmittance_to(
    ctx: &mut Ctx,
    j: usize,
    ray: &Ray,
    tmax: f32,
    roulette: Roulette,
    dim: impl Fn(u64) -> u64,
) -> (Rgb, Rgb, Rgb) {
    let medium = &ctx.world.medium;
    if medium.is_empty() {
        return (Rgb::ONE, Rgb::ONE, Rgb::ONE);
    }
    // One constructor and one filter type for linked and unlinked lights, so
    // the tracker is built once in place (no move of its kilobytes); the
    // filter short-circuits on `all` when every volume shadows.
    let links = &ctx.world.links;
    let all = j == usize::MAX || links.all_volumes_shadow(j);
    let keep = |r: usize| all || links.volume_shadows(j, r);
    let span = (0.0, tmax);
    let mut tr = Tracker::start(medium, (ray, ctx.at), span, ctx.hero);
    tr.take_regions(&ctx.vs.tracks, false, keep);
    if tr.is_empty() {
        return (Rgb::ONE, Rgb::ONE, Rgb::ONE);
    }
    let h = ctx.hero;
    let te = exp3(-tr.exact_tau());
    let (mut t_ray, mut r_l, mut r_u) = (te, Rgb::ONE, te);
    let mut k = 0u64;
    let out = loop {
        match tr.next(ctx.s.get(dim(2 * k))) {
            Step::End { t_maj_tracked, .. } => {
                let th = t_maj_tracked[h];
                let w = t_maj_tracked / th;
                t_ray *= w;
                r_l *= w;
                r_u *= w;
                break (t_ray, r_l, r_u);
            }
            Step::Collision(c) => {
                let pdf = c.t_maj_tracked[h] * c.sigma_maj_tracked[h];
                let wn = c.t_maj_tracked * c.sigma_n / pdf;
                t_ray *= wn;
                r_u *= wn;
                r_l *= c.t_maj_tracked * c.sigma_maj_tracked / pdf;
                // Roulette on the MIS-weighted estimate: for a shadow ray
                // × its worth, kept with probability ∝ it below
                // `ROULETTE_BELOW` (a weight window: light worth little is
                // tracked less).
                let est = (t_ray / avg(r_l + r_u)).max_element();
                let q = match roulette {
                    Roulette::Window(worth) if est * worth < ROULETTE_BELOW => {
                        (est * worth / ROULETTE_BELOW).max(ROULETTE_MIN_KEEP)
                    }
                    Roulette::Low if est < 0.05 => 0.25,
                    _ => 1.0,
                };
                if q < 1.0 {
                    if ctx.s.get(dim(2 * k + 1)) < q {
                        t_ray /= q;
                    } else {
                        t_ray = Rgb::ZERO;
                    }
                }
                if t_ray == Rgb::ZERO {
                    break (Rgb::ZERO, r_l, r_u);
                }
            }
        }
        k += 1;
    };
    ctx.steps += tr.steps;
    out
}

/// The light vertex `p` scattering by `sc` samples, drawn by its `LIGHT`
/// slot, and its probability; None without lights (or, for the light
/// BVH, none that can reach `p`). By `light_pick::PhasePick`'s weights `w`
/// where a medium vertex has them (`light_weights`), else by `LightPick`.
#[inline]
pub fn pick_light(
    ctx: &Ctx,
    st: &PathState,
    p: Vec3A,
    sc: &Scatter,
    w: Option<&Weights>,
) -> Option<(usize, f32)> {
    let n = ctx.world.lights.len();
    if n == 0 {
        return None;
    }
    let u = ctx.s.get(dims::slot(st.path, st.seg, dims::LIGHT));
    let Some(w) = w else {
        return ctx.world.light_pick.sample(u, n, p, sc.normal());
    };
    let mut x = u * w.sum;
    let mut last = None;
    for (j, &wj) in w.w[..n].iter().enumerate() {
        if wj > 0.0 {
            last = Some((j, wj / w.sum));
            if x < wj {
                break;
            }
            x -= wj;
        }
    }
    last
}

/// `PhasePick`'s weights of the lights at medium vertex `p`, which
/// `pick_light` draws by, or None where `LightPick` draws: at surfaces,
/// with every light sampled, with the light BVH, where a light is not a
/// point, spot, distant or environment light, and where no light reaches
/// `p` unshadowed.
pub fn light_weights(ctx: &Ctx, p: Vec3A, sc: &Scatter) -> Option<Weights> {
    let Scatter::Phase { mix, d } = sc else {
        return None;
    };
    if ctx.vs.all_lights {
        return None;
    }
    let pp = ctx.vs.phase_pick.as_ref()?;
    let mut w = Weights {
        w: [0.0; MAX_LIGHTS],
        sum: 0.0,
        iso: 0.0,
    };
    for (j, l) in ctx.world.lights.iter().enumerate() {
        let (wj, iso) = pp.weight(&l.at(ctx.at.frames), j, p, mix, *d);
        w.w[j] = wj;
        w.sum += wj;
        w.iso += iso;
    }
    (w.sum > 0.0 && w.sum.is_finite()).then_some(w)
}

/// The probability with which the path's last vertex sampled light `j`
/// (one a path can hit): 1 where it sampled them all, else
/// `pick_light`'s.
#[inline]
pub fn light_pmf(ctx: &Ctx, st: &PathState, j: usize) -> f32 {
    if ctx.vs.all_lights {
        return 1.0;
    }
    if let (Some(norm), Some(pp)) = (st.light_norm, &ctx.vs.phase_pick) {
        return pp.env_weight(j) / norm;
    }
    let n = ctx.world.lights.len();
    ctx.world.light_pick.pmf(j, n, st.vertex, st.vertex_n)
}

/// Direct light from light `j`, drawn with probability `pmf`, at vertex
/// `p` of a path outside translucent meshes, already weighted (pbrt-v4's
/// SampleLd). `key` is the light's draw at the vertex (0: the first or
/// only one), which keys its random numbers; `worth` scales its shadow
/// ray's roulette (`transmittance_to`).
#[allow(clippy::too_many_arguments)]
pub fn light_outside(
    ctx: &mut Ctx,
    st: &PathState,
    p: Vec3A,
    sc: &Scatter,
    j: usize,
    pmf: f32,
    key: u64,
    worth: f32,
) -> Rgb {
    let s = ctx.s;
    let light = &ctx.world.lights[j].at(ctx.at.frames);
    let (path, seg) = (st.path, st.seg);
    // The first draw takes the segment's stratified slots; the others the
    // top of their own shadow stream (`dims::shadow`).
    let u = match key {
        0 => st.u2(s, dims::LIGHT_U0),
        _ => s.get_2d(dims::shadow(path, seg, key, dims::SHADOW_LIGHT_U0)),
    };
    let ls = light.sample(p, u);
    if ls.pdf <= 0.0 || ls.li == Rgb::ZERO {
        return Rgb::ZERO;
    }
    let (mut f, scatter_pdf) = sc.eval(ls.wi);
    let links = &ctx.world.links;
    let plain = links.is_plain(j);
    if !plain {
        f = linked_f(ctx, sc, j, ls.wi, f);
    }
    // Unlinked: no shadow ray.
    if f == Rgb::ZERO {
        return Rgb::ZERO;
    }
    let shadow = Ray::new(p, ls.wi);
    ctx.shadow_rays += 1;
    let blocked = if plain {
        ctx.world.accel.occluded_at(&shadow, ls.dist, ctx.at.frames)
    } else {
        links.occluded(&ctx.world.accel, j, &shadow, ls.dist, ctx.at.frames)
    };
    if blocked {
        return Rgb::ZERO;
    }
    let roulette = Roulette::Window(worth);
    let (t_ray, mut r_l, mut r_u) = transmittance_to(ctx, j, &shadow, ls.dist, roulette, |k| {
        dims::shadow(path, seg, key, k)
    });
    if t_ray == Rgb::ZERO {
        return Rgb::ZERO;
    }
    r_l *= st.r_u * (pmf * ls.pdf);
    r_u *= st.r_u * scatter_pdf;
    let base = st.beta * f * t_ray * ls.li;
    // A linked light is sampled only here (the path's hits of it count
    // nothing, `path::nee_only`): full weight, as a delta light.
    if ls.delta || !plain {
        base / avg(r_l)
    } else {
        base * power_over(avg(r_l), avg(r_u))
    }
}

/// `f` of `sc` towards `wi` as light `j` sees it: the phase mixture's
/// components in volumes it lights, a surface it lights, else zero.
#[inline(never)]
fn linked_f(ctx: &Ctx, sc: &Scatter, j: usize, wi: Vec3A, f: Rgb) -> Rgb {
    let links = &ctx.world.links;
    match *sc {
        Scatter::Phase { mix, d } => {
            if links.lights_all_volumes(j) {
                f
            } else {
                Rgb::splat(mix.eval_where(d.dot(wi), |r| links.lights_volume(j, r)))
            }
        }
        Scatter::Lambert { mesh, .. } => {
            if links.lights_surface(j, mesh) {
                f
            } else {
                Rgb::ZERO
            }
        }
    }
}

/// Whether the path's last vertex estimated volume emission by next-event
/// estimation (`emission_nee`), so that the emission the path itself meets
/// after it shares the weight (the camera, specular and interior vertices
/// sample none; `emission_nee` runs only below the depth limit, where
/// paths collect emission too).
#[inline]
pub fn samples_emission(ctx: &Ctx, st: &PathState) -> bool {
    !(st.specular || st.depth == 0 || ctx.vs.emitters.is_empty())
}

/// The unidirectional estimate of emission `v` (β·T̄/pdf·Lve) met at `p`
/// with ratio `r_e` (its channel-averaged density, pbrt-v4's r_e): 1/r_e,
/// or its power-heuristic weight against `emission_nee` from the last
/// vertex, whose ratio is r_l·T̄_tracked/pdf·pdf_V(p)·d² (the volume density
/// converted to solid angle × length, docs/dev/conventions.md#volume-emitters).
#[inline]
pub fn weigh_emission(
    ctx: &Ctx,
    st: &PathState,
    p: Vec3A,
    r_e: f32,
    t_maj_tracked_over_pdf: Rgb,
) -> f32 {
    if !samples_emission(ctx, st) {
        return 1.0 / r_e;
    }
    let pv = ctx.vs.emitters.pdf(p);
    if pv == 0.0 {
        return 1.0 / r_e;
    }
    let d2 = (p - st.vertex).length_squared();
    let r_l = avg(st.r_l * t_maj_tracked_over_pdf) * (pv * d2);
    power_over(r_e, r_l)
}

/// Next-event estimation towards volume emission at vertex `p` (outside
/// translucent meshes, below the depth limit), already weighted: a point
/// `y` drawn from the emitters by power (`volume/emitter.rs`), its Lve
/// carried back by ratio tracking, and the power heuristic against the
/// path's own collisions there, whose density is the phase or BSDF pdf ×
/// σ̄(y) × the null ratios (pbrt-v4 §14.3.3's r_u, r_l; Miller et al.
/// 2019's null-scattering path space, docs/references.md#papers).
pub fn emission_nee(ctx: &mut Ctx, st: &PathState, p: Vec3A, sc: &Scatter) -> Rgb {
    let s = ctx.s;
    let (path, seg) = (st.path, st.seg);
    let u0 = st.u(s, dims::EMITTER);
    let (u1, u2) = s.get_2d(dims::stream(path, seg, dims::STREAM_EMITTER, 0));
    let u3 = s.get(dims::stream(path, seg, dims::STREAM_EMITTER, 2));
    let Some(y) = ctx.vs.emitters.sample(u0, Vec3A::new(u1, u2, u3)) else {
        return Rgb::ZERO;
    };
    let world = ctx.world;
    // A drawn point that does not glow costs this lookup only.
    let le = world.medium.lve_at(y, ctx.at);
    if le == Rgb::ZERO {
        return Rgb::ZERO;
    }
    let d = y - p;
    let d2 = d.length_squared();
    let dist = d2.sqrt();
    if !(dist > 0.0) {
        return Rgb::ZERO;
    }
    let wi = d / dist;
    let (f, scatter_pdf) = sc.eval(wi);
    if f == Rgb::ZERO {
        return Rgb::ZERO;
    }
    let pv = ctx.vs.emitters.pdf(y);
    if !(pv > 0.0) {
        return Rgb::ZERO;
    }
    let shadow = Ray::new(p, wi);
    ctx.shadow_rays += 1;
    if world.accel.occluded_at(&shadow, dist, ctx.at.frames) {
        return Rgb::ZERO;
    }
    // σ̄ where the path's own tracker would have collided at y.
    let sigma_maj = {
        let t1 = dist + (dist * 4.0 * f32::EPSILON).max(1e-6);
        let mut tr = Tracker::start(&world.medium, (&shadow, ctx.at), (dist, t1), ctx.hero);
        tr.take_regions(&ctx.vs.tracks, true, |_| true);
        tr.majorant_at(dist)
    };
    let (t_ray, mut r_l, mut r_u) = transmittance(ctx, &shadow, dist, Roulette::Window(1.0), |k| {
        dims::stream(path, seg, dims::STREAM_EMITTER_SHADOW, k)
    });
    if t_ray == Rgb::ZERO {
        return Rgb::ZERO;
    }
    r_l *= st.r_u * (pv * d2);
    r_u *= st.r_u * sigma_maj * scatter_pdf;
    st.beta * f * t_ray * le * power_over(avg(r_l), avg(r_u))
}
