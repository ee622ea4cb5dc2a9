//! MCRT subsurface against the dipole (docs/user/volpath.md#mcrt-subsurface): a thick slab of the
//! measured Skin1 preset under a distant light. volpath with
//! `subsurface = "mcrt"` (isotropic σs = σ's inside a smooth dielectric,
//! η = 1.3) must match Chandrasekhar's semi-infinite solution with the
//! Fresnel boundary (`support::chandrasekhar::reflected_fresnel`) within 3 % per
//! channel; the dipole's radiance (1/π)·Ft·Fdt·E·Rd and its gap to MCRT are
//! printed, as the diffusion approximation is expected to differ.

#![allow(clippy::needless_range_loop)]

use std::fmt::Write as _;
use std::path::Path;

use crate::support::chandrasekhar::{reflected_fresnel, HFunction};
use glam::Vec3A;
use murk::bssrdf::{fresnel_dielectric, preset, DiffusionReflectance};
use murk::film::extras::NoExtras;
use murk::import::scene_file::parse_scene;
use murk::math::Ray;
use murk::render::{li, Prepared};
use murk::sampler::Sampler;
use murk::Rgb;

use crate::support::{self, need, trial, Peer, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(mcrt_slab_matches_chandrasekhar_with_fresnel_boundary),
        trial!(the_dipole_prepass_is_lit_by_the_environment),
        trial!(a_translucent_sphere_renders_by_mcrt),
        trial!(an_mcrt_sphere_under_the_sky_matches_mitsuba3, Mitsuba),
    ]
}

/// An OBJ box with outward per-face normals.
fn box_obj(lo: [f32; 3], hi: [f32; 3]) -> String {
    let mut s = String::new();
    let c = |i: usize| {
        [
            if i & 1 == 0 { lo[0] } else { hi[0] },
            if i & 2 == 0 { lo[1] } else { hi[1] },
            if i & 4 == 0 { lo[2] } else { hi[2] },
        ]
    };
    // Corners of each face, counter-clockwise seen from outside.
    let faces: [([usize; 4], [f32; 3]); 6] = [
        ([0, 4, 6, 2], [-1.0, 0.0, 0.0]),
        ([1, 3, 7, 5], [1.0, 0.0, 0.0]),
        ([0, 1, 5, 4], [0.0, -1.0, 0.0]),
        ([2, 6, 7, 3], [0.0, 1.0, 0.0]),
        ([0, 2, 3, 1], [0.0, 0.0, -1.0]),
        ([4, 5, 7, 6], [0.0, 0.0, 1.0]),
    ];
    for (f, (q, n)) in faces.iter().enumerate() {
        for &i in q {
            let v = c(i);
            writeln!(s, "v {} {} {}", v[0], v[1], v[2]).unwrap();
        }
        writeln!(s, "vn {} {} {}", n[0], n[1], n[2]).unwrap();
        let (b, k) = (f * 4, f + 1);
        writeln!(s, "f {}//{k} {}//{k} {}//{k}", b + 1, b + 2, b + 3).unwrap();
        writeln!(s, "f {}//{k} {}//{k} {}//{k}", b + 1, b + 3, b + 4).unwrap();
    }
    s
}

fn slab(dir: &Path, mu0: f32, e: f32) -> murk::scene::Scene {
    // Skin1 in mm: 1/σtr = 3.7 mm in red; 100 mm deep, 200 mm wide.
    std::fs::write(
        dir.join("slab.obj"),
        box_obj([-100.0, -100.0, -100.0], [100.0, 0.0, 100.0]),
    )
    .unwrap();
    let s0 = (1.0 - mu0 * mu0).sqrt();
    let text = format!(
        r#"
[camera]
from = [0, 5, -5]
to = [0, 0, 0]
[film]
width = 4
height = 4
[integrator]
kind = "volpath"
subsurface = "mcrt"
max_depth = 100000
[[light]]
kind = "distant"
direction = [{s0}, {m}, 0]
L = [{e}, {e}, {e}]
[[mesh]]
file = "slab.obj"
material = {{ kind = "subsurface", preset = "Skin1" }}
"#,
        m = -mu0
    );
    parse_scene(&text, &dir.join("slab.toml"), dir).unwrap()
}

fn mcrt_slab_matches_chandrasekhar_with_fresnel_boundary() {
    let dir = tempfile::tempdir().unwrap();
    let skin = preset("Skin1").unwrap();
    let (e, eta) = (3.0f32, skin.eta);
    let h: Vec<HFunction> = (0..3)
        .map(|c| {
            let (sa, ss) = (skin.sigma_a[c] as f64, skin.sigma_prime_s[c] as f64);
            HFunction::new(ss / (sa + ss))
        })
        .collect();
    for (mu, mu0) in [(1.0f32, 0.8f32), (0.7, 1.0)] {
        let prep = Prepared::new(&slab(dir.path(), mu0, e)).unwrap();
        let s = (1.0 - mu * mu).sqrt();
        let d = Vec3A::new(-s, -mu, 0.0);
        let ray = Ray::new(Vec3A::new(0.0, 0.0, 0.0) - d * 10.0, d);
        let n = 120_000u32;
        let (mut s1, mut s2) = ([0.0f64; 3], [0.0f64; 3]);
        for i in 0..n {
            let (out, _) = li(
                &prep.view(),
                &ray,
                f32::INFINITY,
                &mut Sampler::new(2, 0, 0, i),
                &mut NoExtras,
            );
            assert_eq!(out.beauty, out.subsurface + out.surface);
            for c in 0..3 {
                let v = out.subsurface[c] as f64;
                s1[c] += v;
                s2[c] += v * v;
            }
        }
        // The dipole: Lo = (1/π)·Ft(μ)·Fdt·Mo with Mo = E·μ0·Rd (docs/dev/conventions.md#dipole-diffusion-bssrdf).
        let rd =
            DiffusionReflectance::new(Rgb::from(skin.sigma_a), Rgb::from(skin.sigma_prime_s), eta);
        let ft = 1.0 - fresnel_dielectric(mu, 1.0, eta);
        let dipole = rd.total_reflectance() * (e * mu0 * ft * rd.fdt() / std::f32::consts::PI);
        for c in 0..3 {
            let mean = s1[c] / n as f64;
            let se = ((s2[c] / n as f64 - mean * mean) / (n as f64 - 1.0)).sqrt();
            let want = reflected_fresnel(&h[c], eta as f64, e as f64, mu as f64, mu0 as f64);
            let rel = (mean - want) / want;
            eprintln!(
                "μ {mu} μ0 {mu0} channel {c} (ω {:.3}): MCRT {mean:.5} ± {se:.5}, reference {want:.5} ({:+.2} %), dipole {:.5} ({:+.1} % from MCRT)",
                h[c].omega,
                rel * 100.0,
                dipole[c],
                (dipole[c] as f64 / mean - 1.0) * 100.0
            );
            assert!(rel.abs() < 0.03, "channel {c}: {mean} vs {want}");
            assert!(se < 0.006 * want, "channel {c}: too noisy ({se})");
        }
    }
}

fn the_dipole_prepass_is_lit_by_the_environment() {
    // Under a constant sky of radiance L a flat top face gets E = π·L, so the
    // slab centre's Mo is π·L·Rd (the dipole path of volpath, default mode).
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("slab.obj"),
        box_obj([-20.0, -10.0, -20.0], [20.0, 0.0, 20.0]),
    )
    .unwrap();
    let (sa, sps) = ([0.1f32, 0.05, 0.2], [1.0f32, 1.0, 0.8]);
    let text = format!(
        r#"
[camera]
from = [0, 5, -5]
to = [0, 0, 0]
[film]
width = 4
height = 4
[integrator]
kind = "volpath"
min_sample_distance = 0.6
[[light]]
kind = "environment"
radiance = [0.7, 0.7, 0.7]
[[mesh]]
file = "slab.obj"
material = {{ kind = "subsurface", sigma_a = {sa:?}, sigma_prime_s = {sps:?}, eta = 1.3 }}
"#
    );
    let s = parse_scene(&text, &dir.path().join("s.toml"), dir.path()).unwrap();
    let prep = Prepared::new(&s).unwrap();
    let ray = Ray::new(Vec3A::new(0.0, 3.0, 0.0), -Vec3A::Y);
    let (out, _) = li(
        &prep.view(),
        &ray,
        f32::INFINITY,
        &mut Sampler::new(0, 0, 0, 0),
        &mut NoExtras,
    );
    let rd = DiffusionReflectance::new(Rgb::from(sa), Rgb::from(sps), 1.3);
    let want = rd.total_reflectance() * (std::f32::consts::PI * 0.7);
    let rel = ((out.mo - want) / want).abs().max_element();
    eprintln!("Mo {} vs π·L·Rd {want} ({rel})", out.mo);
    assert!(rel < 0.05, "Mo {} vs π·L·Rd {want}", out.mo);
}

fn a_translucent_sphere_renders_by_mcrt() {
    // The dipole golden's glTF sphere (Skimmilk) under a point light:
    // through a curved mesh the point light enters by the tangent-plane
    // connection (which Mitsuba 3 cannot follow through a smooth boundary:
    // the sky-lit sphere below is the reference for MCRT). The dipole's gap
    // to MCRT is printed, and the AOVs add up to the beauty.
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/scenes/translucent_sphere.toml");
    let mut s = murk::import::scene_file::load_scene(&p).unwrap();
    s.film.width = 12;
    s.film.height = 12;
    s.integrator.kind = murk::scene::IntegratorKind::Volpath;
    let dipole = support::render_scene(&s, 8, 1, None);
    s.integrator.subsurface = murk::scene::SubsurfaceMode::Mcrt;
    s.integrator.max_depth = 20_000;
    let mcrt = support::render_scene(&s, 32, 1, None);
    let mean = |f: &murk::film::Film| {
        f.pixels.iter().map(|p| p.subsurface.y as f64).sum::<f64>() / f.pixels.len() as f64
    };
    let (d, m) = (mean(&dipole), mean(&mcrt));
    eprintln!(
        "sphere subsurface: dipole {d:.5}, MCRT {m:.5} ({:.2}x)",
        m / d
    );
    assert!(m > 0.0, "MCRT lit nothing");
    for p in &mcrt.pixels {
        let sum = p.surface + p.subsurface + p.emission + p.single_scatter + p.multiple_scatter;
        assert!((sum - p.beauty).abs().max_element() <= 1e-5 * (1.0 + p.beauty.max_element()));
        assert_eq!(p.mo, Rgb::ZERO);
    }
    assert!(
        mcrt.aovs.contains(&murk::film::Aov::Subsurface)
            && !mcrt.aovs.contains(&murk::film::Aov::Mo)
    );
}

const SKY_MITSUBA: &str = r#"
import sys
import numpy as np
import mitsuba as mi
mi.set_variant("scalar_rgb")
spp, out, w, obj = int(sys.argv[1]), sys.argv[2], int(sys.argv[3]), sys.argv[4]
sa, ss = [float(x) for x in sys.argv[5:8]], [float(x) for x in sys.argv[8:11]]
eta = float(sys.argv[11])
st = [a + s for a, s in zip(sa, ss)]
T = mi.ScalarTransform4f
# One grey render per channel: an RGB medium's spectral MIS over hundreds of
# bounces at σt from 7 to 19 leaves fireflies that no small spp averages out.
def scene(c): return mi.load_dict({
    "type": "scene",
    "integrator": {"type": "volpath", "max_depth": -1, "hide_emitters": True},
    "sensor": {
        "type": "perspective", "fov": 36, "fov_axis": "y",
        "to_world": T().look_at(origin=[0, 0.6, -4], target=[0, 0, 0], up=[0, 1, 0]),
        "film": {"type": "hdrfilm", "width": w, "height": w, "rfilter": {"type": "box"},
                 "pixel_format": "rgb"},
        "sampler": {"type": "independent", "sample_count": spp},
    },
    "ball": {
        "type": "obj", "filename": obj,
        "bsdf": {"type": "dielectric", "int_ior": eta, "ext_ior": 1.0},
        "interior": {
            "type": "homogeneous",
            "sigma_t": {"type": "rgb", "value": [1, 1, 1]},
            "scale": st[c],
            "albedo": {"type": "rgb", "value": [ss[c] / st[c]] * 3},
            "phase": {"type": "isotropic"},
        },
    },
    "sky": {"type": "constant", "radiance": {"type": "rgb", "value": [1, 1, 1]}},
})
rgb = [np.array(mi.render(scene(c), seed=c))[..., c] for c in range(3)]
mi.Bitmap(np.ascontiguousarray(np.stack(rgb, -1), dtype=np.float32)).write(out)
"#;

fn an_mcrt_sphere_under_the_sky_matches_mitsuba3() {
    // The translucent sphere's mesh and medium (Skimmilk, scale 10: see
    // fixtures/scenes/translucent_sphere.toml) under a constant white sky,
    // which both renderers reach through the smooth boundary by sampling
    // directions alone: murk's MCRT (surface + subsurface AOVs) against
    // Mitsuba 3's volpath of the same dielectric-bounded medium (the sky
    // hidden from camera rays), mirrored (the scene is left-handed).
    let py = need(Peer::Mitsuba);
    let dir = tempfile::tempdir().unwrap();
    let gltf = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/gltf/translucent_sphere.gltf");
    let w = 12u32;
    let (spp_murk, spp_mi) = (256u32, 1024u32);
    let text = format!(
        r#"
[camera]
from = [0.0, 0.6, -4.0]
to = [0.0, 0.0, 0.0]
fov = 36
handedness = "left"
[film]
width = {w}
height = {w}
[integrator]
kind = "volpath"
subsurface = "mcrt"
max_depth = 100000
[background]
radiance = [0.0, 0.0, 0.0]
[[light]]
kind = "environment"
radiance = [1.0, 1.0, 1.0]
[[mesh]]
file = "{}"
"#,
        gltf.display()
    );
    let s = parse_scene(&text, &dir.path().join("sky.toml"), dir.path()).unwrap();
    let mesh = &s.meshes[0];
    let mut obj = String::new();
    for (p, n) in mesh.positions.iter().zip(&mesh.normals) {
        writeln!(
            obj,
            "v {} {} {}\nvn {} {} {}",
            p[0], p[1], p[2], n[0], n[1], n[2]
        )
        .unwrap();
    }
    for t in &mesh.indices {
        let [a, b, c] = t.map(|i| i + 1);
        writeln!(obj, "f {a}//{a} {b}//{b} {c}//{c}").unwrap();
    }
    let objp = dir.path().join("ball.obj");
    std::fs::write(&objp, obj).unwrap();
    let skim = preset("Skimmilk").unwrap();
    let (script, out) = (dir.path().join("sky.py"), dir.path().join("mitsuba.exr"));
    std::fs::write(&script, SKY_MITSUBA).unwrap();
    let mut cmd = std::process::Command::new(&py);
    cmd.arg(&script)
        .args([spp_mi.to_string(), out.display().to_string(), w.to_string()])
        .arg(&objp);
    for v in skim.sigma_a.iter().chain(&skim.sigma_prime_s) {
        cmd.arg((v * 10.0).to_string());
    }
    assert!(cmd.arg(skim.eta.to_string()).status().unwrap().success());
    let mi = murk::output::exr_read::read_exr(&out).unwrap();
    let film = support::render_scene(&s, spp_murk, 1, None);
    let (mut se, mut sum_m, mut sum_k) = (0.0f64, 0.0f64, 0.0f64);
    let wu = w as usize;
    for (c, name) in ["R", "G", "B"].iter().enumerate() {
        let k = mi.channel(name).unwrap();
        for y in 0..wu {
            for x in 0..wu {
                let p = &film.pixels[y * wu + (wu - 1 - x)];
                let m = (p.surface[c] + p.subsurface[c]) as f64;
                let r = k[y * wu + x] as f64;
                se += (m - r).powi(2);
                sum_m += m;
                sum_k += r;
            }
        }
    }
    let cnt = (3 * wu * wu) as f64;
    let (ratio, rel_rmse) = (sum_m / sum_k, (se / cnt).sqrt() / (sum_k / cnt));
    eprintln!(
        "MCRT sphere under the sky / mitsuba: mean {ratio:.5}, rel-RMSE {:.3} %",
        rel_rmse * 100.0
    );
    // Measured: the RGB mean 0.9970 at these spp (1.0205 at a quarter of
    // both); the bound is 4 %. Per channel the sums differ more (R 1.005,
    // G 0.955, B 1.040; over the inner 6×6 pixels the median ratio is 0.996,
    // 1.069, 1.038), and Mitsuba's G holds a firefly (6.0 beside ~0.9), so
    // the per-pixel rel-RMSE (57 %) is heavy-tailed and printed, not
    // bounded, and no per-channel bound is set until that gap is understood.
    assert!((ratio - 1.0).abs() < 0.04, "means differ: {ratio}");
}
