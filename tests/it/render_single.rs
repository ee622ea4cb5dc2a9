//! The single-scattering integrator against an independent quadrature of the
//! single-scattering integral, the phase-function sign, shadows of meshes in
//! fog, and the AOV sum.

use crate::support::*;
use glam::Vec3A;
use murk::camera::Camera;
use murk::sampler::Sampler;

use crate::support::{trial, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(thin_medium_matches_quadrature_per_pixel),
        trial!(forward_scattering_brightens_a_medium_seen_against_the_light),
        trial!(a_sphere_casts_a_shadow_into_fog_and_aovs_add_up),
    ]
}

const THIN: &str = r#"
[camera]
from = [0, 0.2, -4]
to = [0, 0, 0]
fov = 45
[film]
width = 24
height = 20
[integrator]
kind = "single"
step = 0.02
[[light]]
kind = "point"
position = [1.5, 2.5, 0.5]
intensity = [20, 15, 10]
[[volume]]
kind = "homogeneous"
min = [-1, -1, -1]
max = [1, 1, 1]
sigma_a = [0.05, 0.05, 0.05]
sigma_s = [0.2, 0.3, 0.1]
phase = { kind = "hg", g = 0.4 }
"#;

/// ∫ Tr(eye→x)·σs·p(cosθ)·I/d²·Tr(x→light) dt along `ray`, by the midpoint
/// rule in f64: the single-scattering integral of docs/dev/conventions.md#single-scattering-integrator, written out
/// independently of the integrator (homogeneous box, one point light).
fn quadrature(
    ray: &murk::math::Ray,
    st: [f64; 3],
    ss: [f64; 3],
    phase: &dyn Fn(f64) -> f64,
    light: Vec3A,
    i: [f64; 3],
) -> [f64; 3] {
    let inside = |p: [f64; 3]| p.iter().all(|c| c.abs() <= 1.0);
    let (o, d) = (
        ray.o.to_array().map(|v| v as f64),
        ray.d.to_array().map(|v| v as f64),
    );
    let at = |t: f64| [o[0] + t * d[0], o[1] + t * d[1], o[2] + t * d[2]];
    // Length inside the unit box of the segment from p towards the light (exact slab test).
    let box_len = |p: [f64; 3], q: [f64; 3]| -> f64 {
        let dir = [q[0] - p[0], q[1] - p[1], q[2] - p[2]];
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        for a in 0..3 {
            let inv = 1.0 / dir[a];
            let (mut lo, mut hi) = ((-1.0 - p[a]) * inv, (1.0 - p[a]) * inv);
            if lo > hi {
                std::mem::swap(&mut lo, &mut hi);
            }
            t0 = t0.max(lo);
            t1 = t1.min(hi);
        }
        let len = (dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]).sqrt();
        (t1 - t0).max(0.0) * len
    };
    let n = 4000;
    let tmax = 8.0;
    let dt = tmax / n as f64;
    let lp = light.to_array().map(|v| v as f64);
    let mut out = [0.0; 3];
    for k in 0..n {
        let t = (k as f64 + 0.5) * dt;
        let p = at(t);
        if !inside(p) {
            continue;
        }
        let eye_len = box_len(o, p);
        let to_l = [lp[0] - p[0], lp[1] - p[1], lp[2] - p[2]];
        let d2 = to_l.iter().map(|v| v * v).sum::<f64>();
        let wl = to_l.map(|v| v / d2.sqrt());
        let cos = d[0] * wl[0] + d[1] * wl[1] + d[2] * wl[2];
        let ph = phase(cos);
        let light_len = box_len(p, lp);
        for c in 0..3 {
            let tr = (-st[c] * (eye_len + light_len)).exp();
            out[c] += tr * ss[c] * ph * i[c] / d2 * dt;
        }
    }
    out
}

fn thin_medium_matches_quadrature_per_pixel() {
    let scene = scene(THIN);
    let (spp, seed) = (64, 21);
    let film = render_scene(&scene, spp, seed, None);
    let cam = Camera::new(&scene.camera, 24, 20);
    let (mut err, mut n) = (0.0f64, 0);
    for y in 0..20 {
        for x in 0..24 {
            let mut want = [0.0f64; 3];
            for i in 0..spp {
                let mut s = Sampler::new(seed, x, y, i);
                let (jx, jy) = s.next_2d();
                let q = quadrature(
                    &cam.ray(x as f32 + jx, y as f32 + jy),
                    [0.25, 0.35, 0.15],
                    [0.2, 0.3, 0.1],
                    &|cos| hg(0.4, cos),
                    Vec3A::new(1.5, 2.5, 0.5),
                    [20.0, 15.0, 10.0],
                );
                for c in 0..3 {
                    want[c] += q[c] / spp as f64;
                }
            }
            if want[1] < 1e-4 {
                continue;
            }
            let got = film.get(x, y).single_scatter.to_array();
            for c in 0..3 {
                err += ((got[c] as f64 - want[c]) / want[c]).abs();
            }
            n += 3;
        }
    }
    assert!(n > 600, "{n}");
    let mean = err / n as f64;
    assert!(mean < 0.02, "mean relative error {mean}");
}

const FOUR_PI: f64 = 4.0 * std::f64::consts::PI;

/// Henyey–Greenstein (docs/dev/conventions.md#phase-functions).
fn hg(g: f64, cos: f64) -> f64 {
    (1.0 - g * g) / (FOUR_PI * (1.0 + g * g - 2.0 * g * cos).powf(1.5))
}

/// Schlick with k = 1.55g − 0.55g³ (docs/dev/conventions.md#phase-functions).
fn schlick(g: f64, cos: f64) -> f64 {
    let k = 1.55 * g - 0.55 * g * g * g;
    (1.0 - k * k) / (FOUR_PI * (1.0 - k * cos).powi(2))
}

const BACKLIT_SPP: u32 = 4;
const BACKLIT_SEED: u64 = 3;

fn backlit_scene(phase: &str) -> murk::scene::Scene {
    scene(&format!(
        r#"
[camera]
from = [0, 0, -4]
to = [0, 0, 0]
fov = 30
[film]
width = 16
height = 16
[integrator]
kind = "single"
step = 0.05
[[light]]
kind = "point"
position = [0, 0.3, 3]
intensity = [10, 10, 10]
[[volume]]
kind = "homogeneous"
min = [-1, -1, -1]
max = [1, 1, 1]
sigma_a = [0.1, 0.1, 0.1]
sigma_s = [0.4, 0.4, 0.4]
phase = {phase}
"#
    ))
}

/// (rendered, quadrature) mean single-scatter of a medium seen against a
/// light behind it, the quadrature over the render's own camera rays.
fn backlit_mean(phase: &str, p: &dyn Fn(f64) -> f64) -> (f64, f64) {
    let scene = backlit_scene(phase);
    let film = render_scene(&scene, BACKLIT_SPP, BACKLIT_SEED, None);
    let got = film
        .pixels
        .iter()
        .map(|p| p.single_scatter.y as f64)
        .sum::<f64>()
        / film.pixels.len() as f64;
    let cam = Camera::new(&scene.camera, 16, 16);
    let mut want = 0.0;
    for y in 0..16 {
        for x in 0..16 {
            for ray in pixel_rays(&cam, BACKLIT_SEED, x, y, BACKLIT_SPP) {
                want += quadrature(
                    &ray,
                    [0.5; 3],
                    [0.4; 3],
                    p,
                    Vec3A::new(0.0, 0.3, 3.0),
                    [10.0; 3],
                )[1];
            }
        }
    }
    (got, want / (256 * BACKLIT_SPP) as f64)
}

/// A medium between the camera and a light: forward scattering brightens
/// it, backward darkens it, each by the amount the phase function's
/// quadrature over the same camera rays gives, within 0.1 %. The march is
/// the only approximation (homogeneous τ is exact, the light a point):
/// seeds 0–7 put every image mean within 0.013 % of its quadrature, so the
/// bound is 8 times that; g = ±0.7 against isotropic differ by factors of
/// 6–9, and a flipped sign, a wrong k or a 5 % change in p fails.
fn forward_scattering_brightens_a_medium_seen_against_the_light() {
    let cases: [(&str, &dyn Fn(f64) -> f64); 4] = [
        (r#"{ kind = "hg", g = 0.7 }"#, &|c| hg(0.7, c)),
        (r#"{ kind = "isotropic" }"#, &|_| 1.0 / FOUR_PI),
        (r#"{ kind = "hg", g = -0.7 }"#, &|c| hg(-0.7, c)),
        (r#"{ kind = "schlick", g = 0.7 }"#, &|c| schlick(0.7, c)),
    ];
    let mut means = Vec::new();
    for (phase, p) in cases {
        let (got, want) = backlit_mean(phase, p);
        let rel = got / want - 1.0;
        eprintln!(
            "{phase}: render {got:.6}, quadrature {want:.6} ({:+.3} %)",
            rel * 100.0
        );
        assert!(
            rel.abs() < 0.001,
            "{phase}: render {got}, quadrature {want}"
        );
        means.push(want);
    }
    // The quadrature itself says which way each lobe goes.
    assert!(
        means[0] > 2.0 * means[1] && means[1] > 2.0 * means[2],
        "{means:?}"
    );
}

fn a_sphere_casts_a_shadow_into_fog_and_aovs_add_up() {
    let dir = tempfile::tempdir().unwrap();
    sphere_obj(&dir.path().join("sphere.obj"), [0.0, 0.7, 0.0], 0.6);
    let text = r#"
[camera]
from = [0, 0, -5]
to = [0, 0, 0]
fov = 40
[film]
width = 40
height = 40
[integrator]
kind = "single"
step = 0.05
[[light]]
kind = "point"
position = [0, 3, 0]
intensity = [40, 40, 40]
[[volume]]
kind = "homogeneous"
min = [-1.5, -1.5, -0.5]
max = [1.5, 1.5, 0.5]
sigma_a = [0.05, 0.05, 0.05]
sigma_s = [0.3, 0.3, 0.3]
[[mesh]]
file = "sphere.obj"
material = { kind = "diffuse", color = [0.5, 0.5, 0.5] }
"#;
    let scene = murk::import::scene_file::parse_scene(text, &dir.path().join("s.toml"), dir.path())
        .unwrap();
    assert_eq!(scene.meshes.len(), 1);
    let film = render_scene(&scene, 8, 1, None);
    // Below the sphere (x = 0, y ≈ −0.6) the fog is in its shadow; at the same
    // height to the side (x ≈ ±1) it is lit, though farther from the light.
    let cam = Camera::new(&scene.camera, 40, 40);
    let pixel_of = |p: Vec3A| -> (u32, u32) {
        let m = cam.world_to_ndc();
        let q = m.project_point3(glam::Vec3::from(p));
        ((q.x * 40.0) as u32, (q.y * 40.0) as u32)
    };
    let lum = |(x, y): (u32, u32)| film.get(x, y).single_scatter.y;
    let shadow = lum(pixel_of(Vec3A::new(0.0, -0.8, 0.0)));
    let lit = 0.5
        * (lum(pixel_of(Vec3A::new(-0.9, -0.8, 0.0))) + lum(pixel_of(Vec3A::new(0.9, -0.8, 0.0))));
    assert!(shadow < 0.6 * lit, "shadow {shadow} vs lit {lit}");
    // The sphere itself: Z is its distance, the surface AOV is lit from above.
    let (tx, ty) = pixel_of(Vec3A::new(0.0, 1.1, -0.4));
    let top = film.get(tx, ty);
    assert!(top.z.is_finite() && top.z > 4.0 && top.z < 5.0, "{}", top.z);
    assert!(top.surface.y > 0.0);
    for p in &film.pixels {
        // No background: beauty = surface + emission + single_scatter.
        let sum = p.surface + p.emission + p.single_scatter;
        assert!((p.beauty - sum).abs().max_element() <= 1e-6 * p.beauty.max_element().max(1.0));
    }
}
