//! MCRT subsurface: a translucent mesh as a homogeneous medium behind a
//! smooth dielectric boundary of index η (docs/references.md#the-lecture, "Marble: MCRT versus
//! BSSRDF"; pbrt-v4 DielectricBxDF, §9.5).
//!
//! - The medium is σa and σs = σ's with g = 0: similarity theory (the
//!   lecture's reduced scattering, docs/references.md#the-lecture; Wyman et al. 1989) maps an anisotropic
//!   medium onto an isotropic one with the same diffusion, which is also
//!   what the dipole assumes, so both describe the same material.
//! - At the boundary the path reflects with the Fresnel probability F and
//!   refracts otherwise; refraction scales radiance by (ηi/ηt)² (pbrt-v4's
//!   radiance transport), undone for Russian roulette.
//! - Delta lights cannot be reached through a smooth boundary by sampling
//!   directions, so next-event estimation from inside connects through one
//!   planar face exactly (Walter et al. 2009, "Single scattering in
//!   refractive media with triangle mesh boundaries", for one facet): the
//!   refraction point solving Snell's law, and the irradiance with the
//!   refracted beam's spreading. Meshes with at most `MAX_PLANES` distinct
//!   face planes (slabs, boxes) try every face, which is exact; curved
//!   meshes iterate from the straight line to the light towards the facet
//!   that refracts, a first-order (tangent-plane) approximation that can
//!   miss light entering through a second facet. The environment reaches
//!   the inside by unidirectional sampling alone.

use glam::Vec3A;

use super::nee::{pick_light, transmittance, Roulette, Scatter};
use super::state::{Ctx, PathState, Radiance, Segment, Slot};
use super::{avg, dims};
use crate::accel::Hit;
use crate::bssrdf::fresnel_dielectric;
use crate::light::{spot_falloff, Light};
use crate::math::{exp3, Ray};
use crate::scene::TriangleMesh;
use crate::Rgb;

/// Meshes with more distinct face planes are treated as curved.
pub const MAX_PLANES: usize = 16;

/// A face plane: outward unit normal `n` and offset `d` (dot(n, p) = d).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plane {
    pub n: Vec3A,
    pub d: f32,
}

/// The medium inside one translucent mesh, in scene units.
#[derive(Clone, Debug)]
pub struct Interior {
    pub sigma_a: Rgb,
    pub sigma_s: Rgb,
    pub sigma_t: Rgb,
    pub eta: f32,
    /// Every face plane (None: more than `MAX_PLANES`, a curved mesh).
    pub planes: Option<Vec<Plane>>,
}

/// The distinct planes of `mesh`'s faces, normals oriented like the
/// accelerator's `Hit::ng` (towards the vertex normals), or None when there
/// are more than `MAX_PLANES`.
pub fn face_planes(mesh: &TriangleMesh) -> Option<Vec<Plane>> {
    let scale = mesh
        .positions
        .iter()
        .flat_map(|p| p.iter().map(|v| v.abs()))
        .fold(1.0f32, f32::max);
    let mut planes: Vec<Plane> = Vec::new();
    for t in &mesh.indices {
        let p = t.map(|i| Vec3A::from(mesh.positions[i as usize]));
        let Some(mut n) = (p[1] - p[0]).cross(p[2] - p[0]).try_normalize() else {
            continue;
        };
        let ns: Vec3A = t
            .iter()
            .map(|&i| Vec3A::from(mesh.normals[i as usize]))
            .sum();
        if n.dot(ns) < 0.0 {
            n = -n;
        }
        let d = n.dot(p[0]);
        let same = |q: &Plane| q.n.dot(n) > 1.0 - 1e-5 && (q.d - d).abs() <= 1e-5 * scale;
        if !planes.iter().any(same) {
            if planes.len() == MAX_PLANES {
                return None;
            }
            planes.push(Plane { n, d });
        }
    }
    Some(planes)
}

/// Refract the travel direction `d` at a boundary whose normal `n` faces
/// against `d`, with η = ηi/ηt; None on total internal reflection.
#[inline]
pub fn refract(d: Vec3A, n: Vec3A, eta: f32) -> Option<Vec3A> {
    let cos_i = -d.dot(n);
    let sin2_t = eta * eta * (1.0 - cos_i * cos_i).max(0.0);
    if sin2_t >= 1.0 {
        return None;
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    Some((d * eta + n * (eta * cos_i - cos_t)).normalize())
}

/// Track a ray segment inside translucent mesh `m`: exact free-flight
/// sampling of the homogeneous interior (σ̄ = σt, no null collisions).
pub fn interior_segment(
    ctx: &mut Ctx,
    m: u32,
    ray: &Ray,
    tmax: f32,
    st: &mut PathState,
    out: &mut Radiance,
) -> Segment {
    let Some(int) = ctx.vs.interior(m) else {
        return Segment::Passed;
    };
    if !tmax.is_finite() {
        // An open mesh: the interior has no far side.
        return Segment::Terminated;
    }
    let h = ctx.hero;
    let st_h = int.sigma_t[h];
    let u = ctx
        .s
        .get(dims::stream(st.path, st.seg, dims::STREAM_TRACK, 0));
    let t = if st_h > 0.0 {
        -(1.0 - u).ln() / st_h
    } else {
        f32::INFINITY
    };
    ctx.steps += 1;
    if t >= tmax {
        let tr = exp3(-int.sigma_t * tmax);
        let w = tr / tr[h];
        st.beta *= w;
        st.r_u *= w;
        st.r_l *= w;
        return Segment::Passed;
    }
    let tr = exp3(-int.sigma_t * t);
    let um = ctx
        .s
        .get(dims::stream(st.path, st.seg, dims::STREAM_TRACK, 1));
    if um >= int.sigma_s[h] / st_h {
        return Segment::Terminated;
    }
    if st.depth >= ctx.it.max_depth {
        return Segment::Terminated;
    }
    st.depth += 1;
    let pdf = tr[h] * int.sigma_s[h];
    let w = tr * int.sigma_s / pdf;
    st.beta *= w;
    st.r_u *= w;
    if !st.alive() {
        return Segment::Terminated;
    }
    let p = ray.at(t);
    let mix = super::tracking::PhaseMix::single(crate::phase::PhaseFunction::Isotropic);
    // `path::sample_ld` for a vertex inside mesh `m`.
    let sc = Scatter::Phase { mix, d: ray.d };
    // Lights as `LightPick` draws them (isotropic: no phase to favour).
    st.light_norm = None;
    let (ld, j) = match pick_light(ctx, st, p, &sc, None) {
        // Lit by the lights linked to mesh `m`.
        Some((j, _)) if !ctx.world.links.lights_surface(j, m) => (Rgb::ZERO, j),
        Some((j, pmf)) => {
            let light = &ctx.world.lights[j].at(ctx.at.frames);
            (nee_inside(ctx, st, m, p, &sc, light, pmf), j)
        }
        None => (Rgb::ZERO, usize::MAX),
    };
    out.add(st.slot, st.depth, ld, ctx.film.group(j));
    let (wi, pdf) = mix.sample(ray.d, 0.0, st.u2(ctx.s, dims::DIR_U0));
    st.r_l = st.r_u / pdf;
    // No light sampling reaches the environment from here.
    st.specular = true;
    Segment::Scattered(Ray::new(p, wi))
}

/// Reflect or refract at the boundary of translucent mesh `hit.mesh`.
pub fn scatter(ctx: &mut Ctx, ray: &Ray, hit: &Hit, st: &mut PathState) -> Option<Ray> {
    let int = ctx.vs.interior(hit.mesh)?;
    if st.depth >= ctx.it.max_depth {
        return None;
    }
    st.depth += 1;
    let entering = st.inside != Some(hit.mesh);
    let (eta_i, eta_t) = if entering {
        (1.0, int.eta)
    } else {
        (int.eta, 1.0)
    };
    // The shading normal, facing the side the ray comes from.
    let n = if hit.ns.dot(ray.d) < 0.0 {
        hit.ns
    } else {
        -hit.ns
    };
    let ng = if hit.ng.dot(ray.d) < 0.0 {
        hit.ng
    } else {
        -hit.ng
    };
    let lift = 2.0 * ctx.world.accel.epsilon();
    let cos_i = -ray.d.dot(n);
    let f = fresnel_dielectric(cos_i, eta_i, eta_t);
    st.specular = true;
    st.r_l = st.r_u;
    let refracted = if st.u(ctx.s, dims::PICK) < f {
        None
    } else {
        refract(ray.d, n, eta_i / eta_t)
    };
    let decided = |st: &mut PathState, slot: Slot| {
        if st.first_surface {
            st.slot = slot;
            st.first_surface = false;
        }
    };
    match refracted {
        Some(wt) if wt.dot(ng) < 0.0 => {
            // Radiance scales by (ηi/ηt)² across the boundary.
            let e = eta_i / eta_t;
            st.beta *= e * e;
            st.eta_scale /= e * e;
            st.inside = if entering { Some(hit.mesh) } else { None };
            decided(st, Slot::Subsurface);
            Some(Ray::new(hit.p - ng * lift, wt))
        }
        _ => {
            let wr = ray.d + n * (2.0 * cos_i);
            if wr.dot(ng) <= 0.0 {
                return None;
            }
            decided(st, Slot::Surface);
            Some(Ray::new(hit.p + ng * lift, wr.normalize()))
        }
    }
}

/// The refraction point for a point light: lateral distance `r2` from the
/// foot of the inside point towards the light's foot, where Snell's law
/// sinθ1 = η·sinθ2 holds (h1, h2: heights of light and point above and below
/// the plane, `d` the distance between their feet). The residual falls
/// monotonically from > 0 to < 0 on [0, d]: bisection in f64.
fn snell_point(h1: f64, h2: f64, d: f64, eta: f64) -> f64 {
    let g = |r: f64| (d - r) / (d - r).hypot(h1) - eta * r / r.hypot(h2);
    let (mut lo, mut hi) = (0.0, d);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if g(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// A connection through a face plane: the point on the plane, the
/// irradiance normal to the refracted beam inside, and the outside ray
/// towards the light (direction, distance).
struct Connection {
    y: Vec3A,
    e_perp: Rgb,
    out_dir: Vec3A,
    out_dist: f32,
}

/// Solve the refracted connection from inside point `x` to delta `light`
/// through `plane` (outward normal), index η inside.
fn connect(x: Vec3A, plane: Plane, light: &Light, eta: f32) -> Option<Connection> {
    let n = plane.n;
    let h2 = plane.d - n.dot(x);
    if !(h2 > 0.0) {
        return None;
    }
    match *light {
        Light::Distant { direction, l } => {
            let cos_i = -direction.dot(n);
            if cos_i <= 0.0 {
                return None;
            }
            let t = refract(direction, n, 1.0 / eta)?;
            let cos_t = -t.dot(n);
            // Back along the internal beam to the plane.
            let y = x - t * (h2 / cos_t);
            let ft = 1.0 - fresnel_dielectric(cos_i, 1.0, eta);
            // Flux per area of the face, per area normal to the beam inside.
            let e_perp = l * (ft * cos_i / cos_t);
            Some(Connection {
                y,
                e_perp,
                out_dir: -direction,
                out_dist: f32::INFINITY,
            })
        }
        Light::Point { position, i } => point_connection(x, n, h2, position, i, eta, None),
        Light::Spot {
            position,
            axis,
            i,
            cos_total,
            cos_falloff_start,
        } => point_connection(
            x,
            n,
            h2,
            position,
            i,
            eta,
            Some((axis, cos_total, cos_falloff_start)),
        ),
        Light::Environment(_) | Light::Area(_) | Light::Sun(_) | Light::Mesh(_) => None,
        // Posed at the sample's time by the caller (`Light::at`).
        Light::Moving(_) => None,
    }
}

/// A point (or spot) light of intensity `i` at `pos` through the plane
/// (n, at distance h2 from x). The irradiance normal to the ray at x is
/// I·Ft·dω/dA⊥ = I·Ft·sinθ1/(R·cosθ2·dR/dθ1), R = h1·tanθ1 + h2·tanθ2 the
/// lateral distance and dθ2/dθ1 = cosθ1/(η·cosθ2) from Snell's law.
fn point_connection(
    x: Vec3A,
    n: Vec3A,
    h2: f32,
    pos: Vec3A,
    i: Rgb,
    eta: f32,
    spot: Option<(Vec3A, f32, f32)>,
) -> Option<Connection> {
    let h1 = n.dot(pos - x) - h2;
    if !(h1 > 0.0) {
        return None;
    }
    let xp = x + n * h2;
    let pp = pos - n * h1;
    let lat = pp - xp;
    let d = lat.length() as f64;
    let (h1d, h2d, etad) = (h1 as f64, h2 as f64, eta as f64);
    let (r2, e) = if d > 1e-9 * (h1d + h2d) {
        (snell_point(h1d, h2d, d, etad), lat / d as f32)
    } else {
        (0.0, Vec3A::ZERO)
    };
    let y = xp + e * r2 as f32;
    let (a, b) = (d - r2, r2);
    let (l1, l2) = (a.hypot(h1d), b.hypot(h2d));
    let (cos1, cos2) = (h1d / l1, h2d / l2);
    let drdt = h1d / (cos1 * cos1) + h2d / (cos2 * cos2) * cos1 / (etad * cos2);
    // sinθ1/R, with its limit 1/(h1 + h2/η) straight below the light.
    let sin_over_r = if d > 1e-9 * (h1d + h2d) {
        (a / l1) / d
    } else {
        1.0 / (h1d + h2d / etad)
    };
    let geom = (sin_over_r / (cos2 * drdt)) as f32;
    let out = pos - y;
    let out_dist = out.length();
    let out_dir = out / out_dist;
    let ft = 1.0 - fresnel_dielectric(n.dot(out_dir), 1.0, eta);
    let falloff = match spot {
        Some((axis, ct, cs)) => spot_falloff((-out_dir).dot(axis), ct, cs),
        None => 1.0,
    };
    Some(Connection {
        y,
        e_perp: i * (ft * falloff * geom),
        out_dir,
        out_dist,
    })
}

/// Direct light from a delta `light` at `x` inside mesh `m`, through the
/// boundary (see the module comment), weighted like `nee::sample_ld`.
pub fn nee_inside(
    ctx: &mut Ctx,
    st: &PathState,
    m: u32,
    x: Vec3A,
    sc: &Scatter,
    light: &Light,
    pmf: f32,
) -> Rgb {
    if !light.is_delta() {
        return Rgb::ZERO;
    }
    let Some(int) = ctx.vs.interior(m) else {
        return Rgb::ZERO;
    };
    let mut total = Rgb::ZERO;
    match &int.planes {
        Some(planes) => {
            for (k, pl) in planes.iter().enumerate() {
                if let Ok(v) = through(ctx, st, m, int, x, *pl, sc, light, pmf, k as u64) {
                    total += v;
                }
            }
        }
        None => {
            // Start from the facet on the straight line to the light.
            let ls = light.sample_li(x);
            let Some(h0) = ctx
                .world
                .accel
                .intersect(&Ray::new(x, ls.wi), f32::INFINITY)
            else {
                return Rgb::ZERO;
            };
            if h0.mesh != m {
                return Rgb::ZERO;
            }
            let mut pl = Plane {
                n: h0.ng,
                d: h0.ng.dot(h0.p),
            };
            for k in 0..4 {
                match through(ctx, st, m, int, x, pl, sc, light, pmf, k) {
                    Ok(v) => {
                        total += v;
                        break;
                    }
                    Err(Some(next)) if next != pl => pl = next,
                    Err(_) => break,
                }
            }
        }
    }
    total
}

/// The contribution through one plane; Err(Some(plane)) when the line to
/// the refraction point meets another facet of the mesh first.
#[allow(clippy::too_many_arguments)]
fn through(
    ctx: &mut Ctx,
    st: &PathState,
    m: u32,
    int: &Interior,
    x: Vec3A,
    pl: Plane,
    sc: &Scatter,
    light: &Light,
    pmf: f32,
    k: u64,
) -> Result<Rgb, Option<Plane>> {
    let c = connect(x, pl, light, int.eta).ok_or(None)?;
    let seg = c.y - x;
    let dist_in = seg.length();
    if !(dist_in > 0.0) {
        return Err(None);
    }
    let wi = seg / dist_in;
    let (f, _) = sc.eval(wi);
    if f == Rgb::ZERO || c.e_perp == Rgb::ZERO {
        return Err(None);
    }
    let accel = &ctx.world.accel;
    let eps = accel.epsilon();
    ctx.shadow_rays += 1;
    let hit = accel
        .intersect(&Ray::new(x, wi), dist_in * 1.001 + 4.0 * eps)
        .ok_or(None)?;
    let plane_of = |h: &Hit| Plane {
        n: h.ng,
        d: h.ng.dot(h.p),
    };
    let tol = 1e-3 * dist_in.max(1.0) + 4.0 * eps;
    let on_plane = |h: &Hit| h.ng.dot(pl.n) > 1.0 - 1e-4 && (h.ng.dot(h.p) - pl.d).abs() <= tol;
    if hit.mesh != m || (hit.t - dist_in).abs() > tol || !on_plane(&hit) {
        return Err((hit.mesh == m).then(|| plane_of(&hit)));
    }
    // Outside: other surfaces block, the global medium attenuates.
    let y = c.y + pl.n * (2.0 * eps);
    let out = Ray::new(y, c.out_dir);
    if accel.occluded(&out, c.out_dist) {
        return Err(None);
    }
    let (path, sg) = (st.path, st.seg);
    let (t_out, r_l, _) = transmittance(ctx, &out, c.out_dist, Roulette::Window(1.0), |j| {
        dims::stream(path, sg, dims::stream_plane(k), j)
    });
    if t_out == Rgb::ZERO {
        return Err(None);
    }
    let t_in = exp3(-int.sigma_t * dist_in);
    let r_l = r_l * st.r_u * pmf;
    Ok(st.beta * f * t_in * t_out * c.e_perp / avg(r_l))
}

/// Total internal reflection's critical cosine for index η (tests).
pub fn critical_cos(eta: f32) -> f32 {
    (1.0 - 1.0 / (eta * eta)).max(0.0).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn snell_holds_at_the_point_connection() {
        let (h1, h2, d, eta) = (2.0, 0.7, 1.5, 1.3);
        let r2 = snell_point(h1, h2, d, eta);
        let s1 = (d - r2) / (d - r2).hypot(h1);
        let s2 = r2 / r2.hypot(h2);
        assert!((s1 - eta * s2).abs() < 1e-9, "{s1} {s2}");
    }

    #[test]
    fn point_irradiance_matches_inverse_square_without_refraction() {
        // η = 1: the beam does not bend, E = I·cos... normal to the ray: I/r².
        let x = Vec3A::new(0.3, -0.5, 0.1);
        let pos = Vec3A::new(-0.4, 1.2, 0.6);
        let c = point_connection(x, Vec3A::Y, 0.5, pos, Rgb::ONE, 1.0, None).unwrap();
        let want = 1.0 / (pos - x).length_squared();
        assert!(
            (c.e_perp.x - want).abs() < 1e-4 * want,
            "{} {want}",
            c.e_perp.x
        );
        // And the refraction point lies on the straight line.
        let t = (c.y - x).normalize();
        assert!((t - (pos - x).normalize()).length() < 1e-4);
    }

    #[test]
    fn point_irradiance_conserves_flux_through_the_plane() {
        // Integrate E⊥·cosθ2 over a large plane below the interface: the
        // flux that crosses it is I·∫Ft dω over the lower hemisphere.
        let (eta, h1, h2) = (1.4f32, 1.0f32, 0.6f32);
        let pos = Vec3A::new(0.0, h1, 0.0);
        let (n, rmax) = (2000, 60.0f64);
        let mut flux = 0.0f64;
        for k in 0..n {
            let r = (k as f64 + 0.5) / n as f64 * rmax;
            let x = Vec3A::new(r as f32, -h2, 0.0);
            let c = point_connection(x, Vec3A::Y, h2, pos, Rgb::ONE, eta, None).unwrap();
            let cos2 = (h2 / (c.y - x).length()) as f64;
            flux += c.e_perp.x as f64 * cos2 * 2.0 * std::f64::consts::PI * r * (rmax / n as f64);
        }
        let mut want = 0.0f64;
        let m = 20000;
        for k in 0..m {
            let th = (k as f64 + 0.5) / m as f64 * 0.5 * std::f64::consts::PI;
            let ft = 1.0 - fresnel_dielectric(th.cos() as f32, 1.0, eta) as f64;
            want += ft
                * th.sin()
                * 2.0
                * std::f64::consts::PI
                * (0.5 * std::f64::consts::PI / m as f64);
        }
        // The far tail beyond rmax carries a little grazing flux.
        assert!((flux - want).abs() < 0.01 * want, "{flux} vs {want}");
    }

    #[test]
    fn refraction_obeys_snell() {
        let d = Vec3A::new(0.6, -0.8, 0.0);
        let t = refract(d, Vec3A::Y, 1.0 / 1.5).unwrap();
        assert!((t.x - 0.6 / 1.5).abs() < 1e-6 && t.y < 0.0);
        // Beyond the critical angle from inside: total internal reflection.
        let c = critical_cos(1.5);
        let s = (1.0 - (c * 0.9).powi(2)).sqrt();
        assert!(refract(Vec3A::new(s, c * 0.9, 0.0), -Vec3A::Y, 1.5).is_none());
    }
}
