//! The golden images of the homogeneous and exponential scenes (the
//! spot-lit fog with its sphere among them) against an
//! independent quadrature of the radiative-transfer integral
//! (docs/dev/conventions.md#emission-only-integrator and
//! #single-scattering-integrator): the scene's media and lights read from its
//! TOML here, not through murk's scene IR, the camera rays replayed from the
//! sampler (`support::pixel_rays`), and along each ray the emission and the
//! single scattering summed by the midpoint rule in f64, with τ towards the
//! light in closed form (a box's σt·length; an exponential region's
//! docs/dev/conventions.md#transmittance formula), and a mesh, read from
//! its OBJ here, an opaque occluder of both. So the goldens, which are
//! murk's own earlier output, are held to something murk did not compute.
//!
//! Each check is on the golden EXR itself (no render: the golden test holds
//! today's render to the golden). Both the per-pixel rel-RMSE (RMSE over
//! RGB divided by the quadrature's mean) and the mean ratio are bounded; the
//! bounds, set in `CASES` from what was measured, say why.

use std::path::{Path, PathBuf};

use glam::{Affine3A, Mat3A, Vec3A};
use murk::camera::Camera;
use murk::import::scene_file::load_scene;
use murk::output::exr_read::read_exr;
use rayon::prelude::*;
use toml::Value;

use crate::support::{pixel_rays, trial, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(homogeneous_goldens_match_their_quadrature),
        trial!(fog_shadow_golden_matches_its_quadrature),
    ]
}

const FOUR_PI: f64 = 4.0 * std::f64::consts::PI;

/// p(cos θ), docs/dev/conventions.md#phase-functions.
fn phase(v: Option<&Value>) -> Box<dyn Fn(f64) -> f64 + Sync> {
    let kind = v.and_then(|v| v["kind"].as_str()).unwrap_or("isotropic");
    let g = v.and_then(|v| v.get("g")).map(num).unwrap_or(0.0);
    match kind {
        "isotropic" => Box::new(|_| 1.0 / FOUR_PI),
        "rayleigh" => Box::new(|c| 3.0 / (4.0 * FOUR_PI) * (1.0 + c * c)),
        "mie_hazy" => Box::new(|c| (0.5 + 4.5 * ((1.0 + c) / 2.0).powi(8)) / FOUR_PI),
        "mie_murky" => Box::new(|c| (0.5 + 16.5 * ((1.0 + c) / 2.0).powi(32)) / FOUR_PI),
        "hg" => {
            Box::new(move |c| (1.0 - g * g) / (FOUR_PI * (1.0 + g * g - 2.0 * g * c).powf(1.5)))
        }
        "schlick" => {
            let k = 1.55 * g - 0.55 * g * g * g;
            Box::new(move |c| (1.0 - k * k) / (FOUR_PI * (1.0 - k * c).powi(2)))
        }
        k => panic!("no quadrature for phase {k}"),
    }
}

fn num(v: &Value) -> f64 {
    v.as_float()
        .or_else(|| v.as_integer().map(|i| i as f64))
        .unwrap()
}

fn vec3(v: Option<&Value>, default: [f64; 3]) -> [f64; 3] {
    v.map(|v| {
        let a = v.as_array().unwrap();
        [num(&a[0]), num(&a[1]), num(&a[2])]
    })
    .unwrap_or(default)
}

/// One region: a box in volume space, homogeneous or a·e^(−b·h) with h the
/// height along +y above its minimum (the scenes here use the default up).
struct Medium {
    to_local: Affine3A,
    lo: [f64; 3],
    hi: [f64; 3],
    sigma_t: [f64; 3],
    sigma_s: [f64; 3],
    le: [f64; 3],
    exp: Option<(f64, f64)>,
    phase: Box<dyn Fn(f64) -> f64 + Sync>,
}

impl Medium {
    fn from_toml(v: &Value) -> Medium {
        let kind = v["kind"].as_str().unwrap();
        assert!(kind == "homogeneous" || kind == "exponential", "{kind}");
        let t = v.get("transform");
        let deg = vec3(t.and_then(|t| t.get("rotate")), [0.0; 3]).map(|d| (d as f32).to_radians());
        let tr = vec3(t.and_then(|t| t.get("translate")), [0.0; 3]).map(|x| x as f32);
        assert!(
            t.and_then(|t| t.get("scale")).is_none(),
            "scale: not written out here"
        );
        // translate · rotate (about X, then Y, then Z): docs/user/scene-file.md.
        let rot = Mat3A::from_rotation_z(deg[2])
            * Mat3A::from_rotation_y(deg[1])
            * Mat3A::from_rotation_x(deg[0]);
        let to_world = Affine3A::from_mat3_translation(rot.into(), Vec3A::from(tr).into());
        let (sa, ss) = (
            vec3(v.get("sigma_a"), [0.0; 3]),
            vec3(v.get("sigma_s"), [0.0; 3]),
        );
        Medium {
            to_local: to_world.inverse(),
            lo: vec3(v.get("min"), [0.0; 3]),
            hi: vec3(v.get("max"), [0.0; 3]),
            sigma_t: [0, 1, 2].map(|c| sa[c] + ss[c]),
            sigma_s: ss,
            le: vec3(v.get("le"), [0.0; 3]),
            exp: (kind == "exponential").then(|| (num(&v["a"]), num(&v["b"]))),
            phase: phase(v.get("phase")),
        }
    }

    /// The ray (o, d) in volume space: the same t, as the map is rigid.
    fn local(&self, o: [f64; 3], d: [f64; 3]) -> ([f64; 3], [f64; 3]) {
        let f = |a: [f64; 3]| Vec3A::from(a.map(|x| x as f32));
        let lo = self.to_local.transform_point3a(f(o)).to_array();
        let ld = self.to_local.transform_vector3a(f(d)).to_array();
        (lo.map(|x| x as f64), ld.map(|x| x as f64))
    }

    /// The ray's parameter interval inside the box (slab test), within [0, tmax].
    fn clip(&self, o: [f64; 3], d: [f64; 3], tmax: f64) -> Option<(f64, f64)> {
        let (mut t0, mut t1) = (0.0f64, tmax);
        for a in 0..3 {
            if d[a] == 0.0 {
                if o[a] < self.lo[a] || o[a] > self.hi[a] {
                    return None;
                }
                continue;
            }
            let (mut p, mut q) = ((self.lo[a] - o[a]) / d[a], (self.hi[a] - o[a]) / d[a]);
            if p > q {
                std::mem::swap(&mut p, &mut q);
            }
            t0 = t0.max(p);
            t1 = t1.min(q);
        }
        (t0 < t1).then_some((t0, t1))
    }

    /// Density at local height y.
    fn density(&self, y: f64) -> f64 {
        self.exp
            .map_or(1.0, |(a, b)| a * (-b * (y - self.lo[1])).exp())
    }

    /// τ/σt along the local ray over [t0, t1] (∫ density dt, closed form).
    fn depth(&self, o: [f64; 3], d: [f64; 3], t0: f64, t1: f64) -> f64 {
        match self.exp {
            None => t1 - t0,
            Some((_, b)) => {
                let (y0, c) = (o[1] + t0 * d[1], d[1]);
                let len = t1 - t0;
                let x = b * c * len;
                let f = if x.abs() < 1e-4 {
                    1.0 - x / 2.0 + x * x / 6.0
                } else {
                    (1.0 - (-x).exp()) / x
                };
                self.density(y0) * len * f
            }
        }
    }
}

/// A delta light: direction towards it and its radiance-scaled value at p.
enum Light {
    Distant {
        to_light: [f64; 3],
        e: [f64; 3],
    },
    Point {
        at: [f64; 3],
        i: [f64; 3],
    },
    /// A point light in a cone of half-angle `coneangle` about `axis`,
    /// fading over the last `conedelta` degrees by a smoothstep in cos θ
    /// (pbrt-v4's SpotLight::I, as docs/user/scene-file.md's spot keys).
    Spot {
        at: [f64; 3],
        axis: [f64; 3],
        i: [f64; 3],
        cos_total: f64,
        cos_start: f64,
    },
}

struct Scene {
    media: Vec<Medium>,
    lights: Vec<Light>,
    background: [f64; 3],
    /// The meshes as opaque triangles, and a sphere bounding them all.
    occluder: Vec<[[f64; 3]; 3]>,
    bound: ([f64; 3], f64),
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// An OBJ's polygons, fanned into triangles, each vertex scaled by `scale`.
fn obj_triangles(path: &Path, scale: [f64; 3]) -> Vec<[[f64; 3]; 3]> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut v = Vec::new();
    let mut tris = Vec::new();
    for line in text.lines() {
        let mut w = line.split_whitespace();
        match w.next() {
            Some("v") => {
                let p: Vec<f64> = w.map(|x| x.parse().unwrap()).collect();
                v.push([0, 1, 2].map(|c| p[c] * scale[c]));
            }
            Some("f") => {
                let idx: Vec<usize> = w
                    .map(|x| x.split('/').next().unwrap().parse::<usize>().unwrap() - 1)
                    .collect();
                for k in 1..idx.len() - 1 {
                    tris.push([v[idx[0]], v[idx[k]], v[idx[k + 1]]]);
                }
            }
            _ => {}
        }
    }
    tris
}

/// The nearest hit of o + t·d (d unit) on the occluder within (0, tmax):
/// Möller and Trumbore's test, behind a bounding-sphere test.
fn occluder_hit(sc: &Scene, o: [f64; 3], d: [f64; 3], tmax: f64) -> Option<f64> {
    let (c, r) = sc.bound;
    let oc = sub(o, c);
    let b = dot(oc, d);
    if sc.occluder.is_empty() || b * b - (dot(oc, oc) - r * r) < 0.0 {
        return None;
    }
    let mut best = None::<f64>;
    for [a, p, q] in &sc.occluder {
        let (e1, e2) = (sub(*p, *a), sub(*q, *a));
        let h = cross(d, e2);
        let det = dot(e1, h);
        if det.abs() < 1e-14 {
            continue;
        }
        let s = sub(o, *a);
        let u = dot(s, h) / det;
        let qv = cross(s, e1);
        let v = dot(d, qv) / det;
        let t = dot(e2, qv) / det;
        if u >= 0.0 && v >= 0.0 && u + v <= 1.0 && t > 1e-6 && t < best.unwrap_or(tmax) {
            best = Some(t);
        }
    }
    best
}

fn read_scene(path: &Path) -> Scene {
    let v: Value = toml::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let media = v["volume"]
        .as_array()
        .unwrap()
        .iter()
        .map(Medium::from_toml)
        .collect();
    let lights = v
        .get("light")
        .and_then(|l| l.as_array())
        .map(|a| a.as_slice())
        .unwrap_or(&[])
        .iter()
        .map(|l| match l["kind"].as_str().unwrap() {
            "distant" => {
                let d = vec3(l.get("direction"), [0.0, 0.0, 1.0]);
                let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                Light::Distant {
                    to_light: d.map(|x| -x / n),
                    e: vec3(l.get("L"), [1.0; 3]),
                }
            }
            "point" => Light::Point {
                at: vec3(l.get("position"), [0.0; 3]),
                i: vec3(l.get("intensity"), [1.0; 3]),
            },
            "spot" => {
                let (at, to) = (vec3(l.get("from"), [0.0; 3]), vec3(l.get("to"), [0.0; 3]));
                let a = sub(to, at);
                let n = dot(a, a).sqrt();
                let (cone, delta) = (num(&l["coneangle"]), num(&l["conedelta"]));
                Light::Spot {
                    at,
                    axis: a.map(|x| x / n),
                    i: vec3(l.get("intensity"), [1.0; 3]),
                    cos_total: cone.to_radians().cos(),
                    cos_start: (cone - delta).to_radians().cos(),
                }
            }
            k => panic!("no quadrature for a {k} light"),
        })
        .collect();
    let background = vec3(
        v.get("background").and_then(|b| b.get("radiance")),
        [0.0; 3],
    );
    let mut occluder = Vec::new();
    for m in v
        .get("mesh")
        .and_then(|m| m.as_array())
        .into_iter()
        .flatten()
    {
        let t = m.get("transform");
        assert!(
            t.is_none_or(|t| t.get("rotate").is_none() && t.get("translate").is_none()),
            "only a mesh's scale is written out here"
        );
        let scale = vec3(t.and_then(|t| t.get("scale")), [1.0; 3]);
        let file = path.parent().unwrap().join(m["file"].as_str().unwrap());
        occluder.extend(obj_triangles(&file, scale));
    }
    let vertices = occluder.iter().flatten();
    let n = (3 * occluder.len()).max(1) as f64;
    let c = [0, 1, 2].map(|k| vertices.clone().map(|p| p[k]).sum::<f64>() / n);
    let r = vertices
        .map(|p| dot(sub(*p, c), sub(*p, c)).sqrt())
        .fold(0.0, f64::max);
    Scene {
        media,
        lights,
        background,
        occluder,
        bound: (c, r * (1.0 + 1e-9)),
    }
}

/// Tr from p towards `l` through every medium, and the light's value there.
fn light_at(sc: &Scene, l: &Light, p: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    let towards = |at: &[f64; 3], i: &[f64; 3]| {
        let v = sub(*at, p);
        let d2 = dot(v, v);
        let n = d2.sqrt();
        (v.map(|x| x / n), n, i.map(|x| x / d2))
    };
    let (w, tmax, val) = match l {
        Light::Distant { to_light, e } => (*to_light, f64::INFINITY, *e),
        Light::Point { at, i } => towards(at, i),
        Light::Spot {
            at,
            axis,
            i,
            cos_total,
            cos_start,
        } => {
            let (w, n, val) = towards(at, i);
            let cos = -dot(w, *axis);
            let f = if cos < *cos_total {
                0.0
            } else if cos >= *cos_start {
                1.0
            } else {
                let t = (cos - cos_total) / (cos_start - cos_total);
                t * t * (3.0 - 2.0 * t)
            };
            (w, n, val.map(|x| x * f))
        }
    };
    if occluder_hit(sc, p, w, tmax).is_some() {
        return (w, [0.0; 3]);
    }
    let mut tau = [0.0; 3];
    for m in &sc.media {
        let (lo, ld) = m.local(p, w);
        if let Some((t0, t1)) = m.clip(lo, ld, tmax) {
            let k = m.depth(lo, ld, t0, t1);
            for (t, st) in tau.iter_mut().zip(m.sigma_t) {
                *t += st * k;
            }
        }
    }
    (w, [0, 1, 2].map(|c| val[c] * (-tau[c]).exp()))
}

/// Radiance along one camera ray: Tr·background + ∫ Tr·(Lve + σs·p·Ld) dt,
/// the midpoint rule over the pieces between region boundaries. A ray that
/// meets the occluder stops there and gets no background (its surface is
/// not written out: scenes with meshes are checked on the volume's layers).
fn radiance(sc: &Scene, o: [f64; 3], d: [f64; 3]) -> [f64; 3] {
    let locals: Vec<_> = sc.media.iter().map(|m| m.local(o, d)).collect();
    let hit = occluder_hit(sc, o, d, 1e30);
    let mut cuts = Vec::new();
    for (m, (lo, ld)) in sc.media.iter().zip(&locals) {
        if let Some((t0, t1)) = m.clip(*lo, *ld, hit.unwrap_or(1e30)) {
            cuts.extend([t0, t1]);
        }
    }
    cuts.sort_by(f64::total_cmp);
    let (mut tr, mut out) = ([1.0f64; 3], [0.0f64; 3]);
    for w in cuts.windows(2) {
        let (a, b) = (w[0], w[1]);
        const N: usize = 48;
        let dt = (b - a) / N as f64;
        if dt <= 0.0 {
            continue;
        }
        for k in 0..N {
            let t = a + (k as f64 + 0.5) * dt;
            let p = [o[0] + t * d[0], o[1] + t * d[1], o[2] + t * d[2]];
            let (mut st, mut src) = ([0.0; 3], [0.0; 3]);
            for (m, (lo, ld)) in sc.media.iter().zip(&locals) {
                let q = [0, 1, 2].map(|c| lo[c] + t * ld[c]);
                if (0..3).any(|c| q[c] < m.lo[c] || q[c] > m.hi[c]) {
                    continue;
                }
                let rho = m.density(q[1]);
                for c in 0..3 {
                    st[c] += m.sigma_t[c] * rho;
                    src[c] += m.le[c];
                }
                if m.sigma_s.iter().all(|&s| s == 0.0) {
                    continue;
                }
                for l in &sc.lights {
                    let (wl, ld) = light_at(sc, l, p);
                    let cos = d[0] * wl[0] + d[1] * wl[1] + d[2] * wl[2];
                    let ph = (m.phase)(cos);
                    for c in 0..3 {
                        src[c] += m.sigma_s[c] * rho * ph * ld[c];
                    }
                }
            }
            // Tr to the midpoint, the source there, Tr on to the step's end.
            for c in 0..3 {
                let half = (-st[c] * dt / 2.0).exp();
                out[c] += tr[c] * half * src[c] * dt;
                tr[c] *= half * half;
            }
        }
    }
    let bg = if hit.is_some() {
        [0.0; 3]
    } else {
        sc.background
    };
    [0, 1, 2].map(|c| out[c] + tr[c] * bg[c])
}

/// (mean ratio golden / quadrature over RGB, rel-RMSE) of one golden
/// scene's `layer` (`""` the beauty, `"single_scatter."` a layer).
fn measure(name: &str, layer: &str) -> (f64, f64) {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fixtures");
    let path = root.join(format!("scenes/{name}.toml"));
    let ir = load_scene(&path).unwrap();
    let sc = read_scene(&path);
    let golden = read_exr(&root.join(format!("golden/{name}.exr"))).unwrap();
    let (w, h) = (ir.film.width, ir.film.height);
    let cam = Camera::new(&ir.camera, w, h);
    let (seed, spp) = (ir.film.seed, ir.film.spp);
    let want: Vec<[f64; 3]> = (0..w * h)
        .into_par_iter()
        .map(|i| {
            let mut acc = [0.0; 3];
            for ray in pixel_rays(&cam, seed, i % w, i / w, spp) {
                let n = ray.d.length();
                let (o, d) = (ray.o.to_array(), (ray.d / n).to_array());
                let l = radiance(&sc, o.map(|x| x as f64), d.map(|x| x as f64));
                for c in 0..3 {
                    acc[c] += l[c] / spp as f64;
                }
            }
            acc
        })
        .collect();
    let ch: Vec<&[f32]> = ["R", "G", "B"]
        .iter()
        .map(|c| golden.channel(&format!("{layer}{c}")).unwrap())
        .collect();
    let (mut sum_g, mut sum_q, mut se) = (0.0, 0.0, 0.0);
    for (i, q) in want.iter().enumerate() {
        for c in 0..3 {
            let g = ch[c][i] as f64;
            sum_g += g;
            sum_q += q[c];
            se += (g - q[c]).powi(2);
        }
    }
    let n = (3 * want.len()) as f64;
    let mean_q = sum_q / n;
    (sum_g / sum_q, (se / n).sqrt() / mean_q)
}

/// (scene, bound on |mean ratio − 1|, bound on rel-RMSE). Measured: the
/// golden's mean from the quadrature's +0.0007 %, +0.0072 %, +0.0185 %, its
/// rel-RMSE 1.13 %, 0.226 %, 0.063 %. The residual is the march alone (its
/// jittered steps, the shadow cache's lattice) and half-float rounding
/// (2^-11): the quadrature replays the golden's own camera rays. The mean
/// bound, 0.1 %, is five times the largest offset (the atmosphere's, a bias
/// of the cached shadow rays through its falloff: its pixels' noise alone
/// would put the mean within 0.001 %) and a tenth of a 1 % change. The
/// rel-RMSE bounds are 1.5 × the measured figure: regenerated with another
/// seed the figure moves by about 1/√(2·pixels) ≈ 1 % of itself, and a phase
/// function swapped or a box moved by a pixel moves it far more.
const CASES: [(&str, f64, f64); 3] = [
    ("golden_emission_box", 0.001, 0.017),
    ("golden_phases", 0.001, 0.0034),
    ("golden_atmosphere", 0.001, 0.00095),
];

fn homogeneous_goldens_match_their_quadrature() {
    for (name, mean_tol, rmse_tol) in CASES {
        let (ratio, rmse) = measure(name, "");
        eprintln!(
            "{name}: golden mean {:+.4} % from the quadrature's, rel-RMSE {:.4} %",
            (ratio - 1.0) * 100.0,
            rmse * 100.0
        );
        assert!((ratio - 1.0).abs() < mean_tol, "{name}: mean ratio {ratio}");
        assert!(rmse < rmse_tol, "{name}: rel-RMSE {rmse}");
    }
}

/// The spot-lit fog with the sphere's shadow in it, on its single_scatter
/// layer (the sphere's surface is not written out here). Measured: mean
/// +0.013 % from the quadrature's, rel-RMSE 1.92 % (the march's 0.08 step
/// jittered across the shadow's and the cone's edges, which the 48-point
/// midpoint rule resolves). The mean bound is the others' 0.1 %; the
/// rel-RMSE bound 1.5 × the measured figure, as above.
fn fog_shadow_golden_matches_its_quadrature() {
    let (ratio, rmse) = measure("golden_fog_shadow", "single_scatter.");
    eprintln!(
        "golden_fog_shadow single_scatter: mean {:+.4} % from the quadrature's, rel-RMSE {:.4} %",
        (ratio - 1.0) * 100.0,
        rmse * 100.0
    );
    assert!((ratio - 1.0).abs() < 0.001, "mean ratio {ratio}");
    assert!(rmse < 0.029, "rel-RMSE {rmse}");
}
