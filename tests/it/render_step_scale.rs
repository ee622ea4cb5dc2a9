//! Scale-aware steps (docs/dev/conventions.md#scale-aware-steps): with no
//! step given, the same scene in metres, centimetres and kilometres
//! (geometry ×100 or ×0.01, σ scaled inversely, a point light's intensity
//! by the square) renders the same image within noise, and a homogeneous
//! region keeps its exact transmittance at every scale.

use crate::support::{trial, Test};
use murk::import::scene_file::parse_scene;

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(same_scene_in_m_cm_km_gives_the_same_image),
        trial!(an_absolute_step_would_not_be_scale_invariant),
        trial!(homogeneous_transmittance_stays_exact_at_every_scale),
        trial!(step_rate_scales_the_steps_taken),
    ]
}

const N: usize = 20;

/// A 20³ smooth blob with a wobble, written as a raw grid into `dir`.
fn blob_raw(dir: &std::path::Path) {
    let mut bytes = Vec::new();
    for z in 0..N {
        for y in 0..N {
            for x in 0..N {
                let p = [x, y, z].map(|v| (v as f32 + 0.5) / N as f32 * 2.0 - 1.0);
                let r = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
                let wob = 0.15 * (6.0 * p[0]).sin() * (5.0 * p[1]).cos();
                let d = (1.0 - (r + wob) / 0.85).clamp(0.0, 1.0);
                bytes.extend_from_slice(&d.to_le_bytes());
            }
        }
    }
    std::fs::write(dir.join("blob.raw"), bytes).unwrap();
}

/// The blob (a grid, scaled by its transform) over a thin homogeneous
/// ground fog (closed-form τ), under a point and a distant light, at scale
/// `s` (1: metres, 100: centimetres, 0.01: kilometres); `step` is an
/// `[integrator]` line or "".
fn scene_text(s: f32, step: &str, cache: bool) -> String {
    let v = |x: f32| x * s;
    let sig = |x: f32| x / s;
    format!(
        r#"
[camera]
from = [0, {cy}, {cz}]
to = [0, 0, 0]
fov = 35
[film]
width = 24
height = 24
[integrator]
kind = "single"
shadow_cache = {cache}
{step}
[[light]]
kind = "point"
position = [{lx}, {ly}, {lz}]
intensity = [{li}, {li}, {li}]
[[light]]
kind = "distant"
direction = [-0.3, -1, 0.4]
L = [1, 0.8, 0.6]
[[volume]]
kind = "grid"
min = [-1, -1, -1]
max = [1, 1, 1]
transform = {{ scale = [{s}, {s}, {s}] }}
sigma_a = [{ga}, {ga}, {ga}]
sigma_s = [{gs}, {gs}, {gs}]
phase = {{ kind = "hg", g = 0.3 }}
density = {{ raw = "blob.raw", dims = [{N}, {N}, {N}] }}
[[volume]]
kind = "homogeneous"
min = [{bx0}, {by0}, {bx0}]
max = [{bx1}, {by1}, {bx1}]
sigma_a = [{fa}, {fa}, {fa}]
sigma_s = [{fs}, {fs}, {fs}]
"#,
        cy = v(0.3),
        cz = v(-4.0),
        lx = v(2.0),
        ly = v(2.5),
        lz = v(-1.5),
        li = 30.0 * s * s,
        ga = sig(0.4),
        gs = sig(3.0),
        bx0 = v(-1.5),
        bx1 = v(1.5),
        by0 = v(-1.4),
        by1 = v(-0.9),
        fa = sig(0.05),
        fs = sig(0.4),
    )
}

fn render(dir: &std::path::Path, s: f32, step: &str, seed: u64) -> Vec<f64> {
    let scene = parse_scene(&scene_text(s, step, true), &dir.join("s.toml"), dir).unwrap();
    let film = crate::support::render_scene(&scene, 4, seed, None);
    film.pixels
        .iter()
        .map(|p| {
            let b = p.beauty;
            (b.x + b.y + b.z) as f64 / 3.0
        })
        .collect()
}

fn mean(a: &[f64]) -> f64 {
    a.iter().sum::<f64>() / a.len() as f64
}

/// Mean absolute per-pixel difference.
fn mad(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum::<f64>() / a.len() as f64
}

/// Whether `b` is `a`'s image within noise: pixels apart by well under two
/// independent renders of `a`'s scale (`noise`, their mean absolute
/// difference), image means within a quarter of the per-pixel noise.
fn within_noise(a: &[f64], b: &[f64], noise: f64) -> Result<(), String> {
    let d = mad(a, b);
    let dm = (mean(a) - mean(b)).abs();
    if d <= 0.25 * noise && dm <= 0.25 * noise {
        Ok(())
    } else {
        Err(format!(
            "per-pixel {d:.3e}, means {:.5} vs {:.5}; seed-to-seed noise {noise:.3e}",
            mean(a),
            mean(b)
        ))
    }
}

fn same_scene_in_m_cm_km_gives_the_same_image() {
    let dir = tempfile::tempdir().unwrap();
    blob_raw(dir.path());
    let m0 = render(dir.path(), 1.0, "", 0);
    let m1 = render(dir.path(), 1.0, "", 1);
    let noise = mad(&m0, &m1);
    assert!(noise > 0.0 && mean(&m0) > 0.01, "a lit image with noise");
    for s in [100.0, 0.01] {
        let img = render(dir.path(), s, "", 0);
        within_noise(&m0, &img, noise).unwrap_or_else(|e| panic!("scale {s}: {e}"));
    }
}

/// The check above can fail: the same scene with a fixed step of 0.1
/// (what suits metres) is no longer the metre image in kilometres.
fn an_absolute_step_would_not_be_scale_invariant() {
    let dir = tempfile::tempdir().unwrap();
    blob_raw(dir.path());
    let fixed = "step = 0.1";
    let m0 = render(dir.path(), 1.0, fixed, 0);
    let m1 = render(dir.path(), 1.0, fixed, 1);
    let km = render(dir.path(), 0.01, fixed, 0);
    assert!(within_noise(&m0, &km, mad(&m0, &m1)).is_err());
}

/// A ray through the homogeneous box alone: Tr = e^(−σt·d) to float
/// precision, whatever the scale (its τ is Beer's law, not a march).
fn homogeneous_transmittance_stays_exact_at_every_scale() {
    for s in [1.0f32, 100.0, 0.01] {
        let text = format!(
            "[camera]\nfrom = [0, 0, {}]\nto = [0, 0, 0]\nfov = 1\n[film]\nwidth = 1\n\
             height = 1\n[integrator]\nkind = \"single\"\n[[volume]]\nkind = \"homogeneous\"\n\
             min = [{a}, {a}, {a}]\nmax = [{b}, {b}, {b}]\nsigma_a = [{sa}, {sa}, {sa}]\n\
             sigma_s = [{ss}, {ss}, {ss}]\n[[light]]\nkind = \"distant\"\ndirection = [0, -1, 0]\n\
             L = [1, 1, 1]\n",
            -5.0 * s,
            a = -s,
            b = s,
            sa = 0.3 / s,
            ss = 0.9 / s,
        );
        let scene = crate::support::scene(&text);
        let film = crate::support::render_scene(&scene, 1, 0, None);
        let tr = film.pixels[0].transmittance.x as f64;
        // 2 units (scaled) of σt = 1.2 (scaled inversely); fov 1° keeps the
        // chord within 1e-4 of the box's depth.
        let want = (-2.4f64).exp();
        assert!(
            (tr - want).abs() < 2e-4 * want,
            "scale {s}: Tr {tr} vs {want}"
        );
    }
}

/// `step_rate` multiplies the steps: twice the rate, about half the march
/// steps, in the stats a render reports.
fn step_rate_scales_the_steps_taken() {
    let dir = tempfile::tempdir().unwrap();
    blob_raw(dir.path());
    let steps = |rate: &str| {
        let scene = parse_scene(
            &scene_text(1.0, rate, false),
            &dir.path().join("s.toml"),
            dir.path(),
        )
        .unwrap();
        let prep = murk::render::Prepared::new(&scene).unwrap();
        let rs = murk::render::RenderSettings {
            spp: 1,
            seed: 0,
            crop: None,
            window: None,
        };
        murk::render::render(&prep, &rs, &|_, _| {})
            .unwrap()
            .1
            .steps as f64
    };
    let (one, two) = (steps(""), steps("step_rate = 2"));
    assert!(one > 1000.0, "{one} steps");
    let ratio = one / two;
    assert!(
        (ratio - 2.0).abs() < 0.1,
        "{one} vs {two} steps: ratio {ratio}"
    );
}
