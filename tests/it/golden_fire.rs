//! The fire goldens, `golden_explosion` and `golden_colour_smoke`, on their
//! emission layers against an independent quadrature: the VDB's voxels read
//! by OpenVDB itself (pyopenvdb under /usr/bin/python3, not murk's importer),
//! looked up trilinearly with voxel centres on the integer index points
//! (docs/dev/conventions.md#density-grid-lookup), and the normalised
//! blackbody computed here from Planck's law summed against the CIE 1931 2°
//! functions as Mitsuba 3 tabulates them (docs/dev/conventions.md#blackbody
//! says how murk sums and normalises its own table). Along each
//! of the golden's camera rays (`support::pixel_rays`) the emission layer
//! ∫ Tr·Lve dt (docs/dev/conventions.md#emission-only-integrator), with
//! Lve = intensity·B̂(T)·flame (⊙ Cd for the colour smoke) where T ≥ the
//! cutoff (docs/user/fire-and-colour.md), is summed by the midpoint rule at
//! a tenth of a voxel in f64. The single-scatter layers are not checked here.

use std::process::Command;

use murk::camera::Camera;
use murk::import::scene_file::load_scene;
use murk::output::exr_read::read_exr;
use rayon::prelude::*;

use crate::support::{need, pixel_rays, repo, trial, Peer, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![trial!(
        fire_goldens_emission_matches_its_quadrature,
        PyOpenVdb,
        Mitsuba
    )]
}

/// Each grid's active box padded by one voxel, as dense f32 (x fastest,
/// channels innermost) after a header: min ijk, dims, channels (i32), voxel
/// size and the world position of index 0 (f64).
const DUMP: &str = r#"
import sys, struct
import numpy as np
import pyopenvdb as vdb
path, out = sys.argv[1], sys.argv[2]
for g in vdb.readAll(path)[0]:
    if g.name not in ("density", "temperature", "flame", "Cd"):
        continue
    lo, hi = g.evalActiveVoxelBoundingBox()
    lo = [a - 1 for a in lo]
    dims = [b + 2 - a for a, b in zip(lo, hi)]
    ch = 3 if g.valueTypeName.startswith("vec3") else 1
    a = np.zeros(dims + ([3] if ch == 3 else []), dtype=np.float32)
    g.copyToArray(a, ijk=tuple(lo))
    a = a.transpose((2, 1, 0, 3) if ch == 3 else (2, 1, 0))
    t = g.transform
    vs, o = t.voxelSize(), t.indexToWorld((0, 0, 0))
    assert abs(vs[0] - vs[1]) < 1e-12 and abs(vs[0] - vs[2]) < 1e-12
    x = t.indexToWorld((1, 1, 1))
    assert all(abs(x[k] - o[k] - vs[0]) < 1e-9 for k in range(3)), "a scaled, unrotated map"
    with open(f"{out}/{g.name}.bin", "wb") as f:
        f.write(struct.pack("<7i4d", *lo, *dims, ch, vs[0], *o))
        f.write(np.ascontiguousarray(a).tobytes())
"#;

struct Grid {
    lo: [i32; 3],
    dims: [i32; 3],
    ch: usize,
    voxel: f64,
    origin: [f64; 3],
    v: Vec<f32>,
}

impl Grid {
    fn read(path: &std::path::Path) -> Grid {
        let b = std::fs::read(path).unwrap();
        let i = |k: usize| i32::from_le_bytes(b[4 * k..4 * k + 4].try_into().unwrap());
        let d = |k: usize| f64::from_le_bytes(b[28 + 8 * k..36 + 8 * k].try_into().unwrap());
        let v = b[60..]
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
            .collect();
        Grid {
            lo: [i(0), i(1), i(2)],
            dims: [i(3), i(4), i(5)],
            ch: i(6) as usize,
            voxel: d(0),
            origin: [d(1), d(2), d(3)],
            v,
        }
    }

    /// The world box outside which every value is the background, 0.
    fn world_box(&self) -> ([f64; 3], [f64; 3]) {
        let w = |k: usize, i: i32| self.origin[k] + i as f64 * self.voxel;
        (
            [0, 1, 2].map(|k| w(k, self.lo[k])),
            [0, 1, 2].map(|k| w(k, self.lo[k] + self.dims[k] - 1)),
        )
    }

    /// Trilinear over the eight voxel centres around p, channel c.
    fn at(&self, p: [f64; 3], c: usize) -> f64 {
        let v = [0, 1, 2].map(|k| (p[k] - self.origin[k]) / self.voxel - self.lo[k] as f64);
        let i0 = v.map(|x| x.floor());
        let f = [0, 1, 2].map(|k| v[k] - i0[k]);
        let mut sum = 0.0;
        for corner in 0..8 {
            let mut w = 1.0;
            let mut idx = [0i64; 3];
            for k in 0..3 {
                let up = (corner >> k) & 1;
                idx[k] = i0[k] as i64 + up as i64;
                w *= if up == 1 { f[k] } else { 1.0 - f[k] };
            }
            if (0..3).any(|k| idx[k] < 0 || idx[k] >= self.dims[k] as i64) || w == 0.0 {
                continue;
            }
            let n =
                ((idx[2] * self.dims[1] as i64 + idx[1]) * self.dims[0] as i64 + idx[0]) as usize;
            sum += w * self.v[n * self.ch + c] as f64;
        }
        sum
    }
}

/// x̄, ȳ, z̄ at 360, 361, …, 830 nm: Mitsuba 3's CIE 1931 2° table.
fn cie_1931() -> Vec<[f64; 3]> {
    let code = "import mitsuba as mi\nmi.set_variant('scalar_rgb')\n\
                for nm in range(360, 831): print(*mi.cie1931_xyz(float(nm)))";
    let out = Command::new(need(Peer::Mitsuba))
        .args(["-c", code])
        .output()
        .unwrap();
    assert!(out.status.success(), "mitsuba's CIE table");
    let rows: Vec<[f64; 3]> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| {
            let v: Vec<f64> = l.split_whitespace().map(|x| x.parse().unwrap()).collect();
            [v[0], v[1], v[2]]
        })
        .collect();
    assert_eq!(rows.len(), 471);
    rows
}

/// Linear Rec.709 of a blackbody at `t` kelvin with luminance 1: Planck
/// against the CIE fit over 360–830 nm, pbrt-v2's XYZ→RGB, negative
/// channels clipped and the luminance restored.
fn blackbody(cie: &[[f64; 3]], t: f64) -> [f64; 3] {
    let (h, c, k) = (6.626_070_15e-34, 2.997_924_58e8, 1.380_649e-23);
    let mut xyz = [0.0; 3];
    for (nm, cmf) in (360..=830).zip(cie) {
        let l = nm as f64 * 1e-9;
        let b = 2.0 * h * c * c / l.powi(5) / ((h * c / (l * k * t)).exp() - 1.0);
        for i in 0..3 {
            xyz[i] += b * cmf[i];
        }
    }
    let m = [
        [3.240479, -1.537150, -0.498535],
        [-0.969256, 1.875991, 0.041556],
        [0.055648, -0.204043, 1.057311],
    ];
    let rgb = m.map(|r| (r[0] * xyz[0] + r[1] * xyz[1] + r[2] * xyz[2]) / xyz[1]);
    let y = |v: [f64; 3]| 0.212671 * v[0] + 0.715160 * v[1] + 0.072169 * v[2];
    let clipped = rgb.map(|x| x.max(0.0));
    let s = y(rgb) / y(clipped);
    clipped.map(|x| x * s)
}

/// The emission layer along one ray (unit d): midpoint rule at `dt`.
fn emission(
    g: &[Grid; 4],
    table: &[[f64; 3]],
    (cutoff, intensity, sigma_t, colour): (f64, f64, f64, bool),
    o: [f64; 3],
    d: [f64; 3],
) -> [f64; 3] {
    let [density, temperature, flame, cd] = g;
    let (lo, hi) = density.world_box();
    let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
    for k in 0..3 {
        let (p, q) = ((lo[k] - o[k]) / d[k], (hi[k] - o[k]) / d[k]);
        t0 = t0.max(p.min(q));
        t1 = t1.min(p.max(q));
    }
    let mut out = [0.0; 3];
    if t0 >= t1 {
        return out;
    }
    let dt = density.voxel / 10.0;
    let n = ((t1 - t0) / dt).ceil() as usize;
    let dt = (t1 - t0) / n as f64;
    let mut tau = 0.0;
    for s in 0..n {
        let t = t0 + (s as f64 + 0.5) * dt;
        let p = [0, 1, 2].map(|k| o[k] + t * d[k]);
        let st = sigma_t * density.at(p, 0);
        let tr = (-(tau + st * dt / 2.0)).exp();
        tau += st * dt;
        let temp = temperature.at(p, 0);
        if temp < cutoff.max(100.0) {
            continue;
        }
        let w = intensity * flame.at(p, 0);
        if w == 0.0 {
            continue;
        }
        let x = temp - cutoff.max(100.0);
        let (i, f) = (x.floor() as usize, x - x.floor());
        for c in 0..3 {
            let b = table[i][c] * (1.0 - f) + table[i + 1][c] * f;
            let tint = if colour { cd.at(p, c) } else { 1.0 };
            out[c] += tr * w * b * tint * dt;
        }
    }
    out
}

/// (mean ratio golden / quadrature per channel and over RGB, rel-RMSE) of
/// one scene's emission layer.
fn measure(
    name: &str,
    g: &[Grid; 4],
    table: &[[f64; 3]],
    cutoff: f64,
    colour: bool,
) -> ([f64; 3], f64, f64) {
    let fx = repo().join("fixtures");
    let scene = std::fs::read_to_string(fx.join(format!("scenes/{name}.toml"))).unwrap();
    let v: toml::Value = toml::from_str(&scene).unwrap();
    let vol = &v["volume"][0];
    let num = |x: &toml::Value| x.as_float().unwrap();
    let sigma_t = num(&vol["sigma_a"][0]) + num(&vol["sigma_s"][0]);
    let e = &vol["emission"];
    assert_eq!(e["kind"].as_str(), Some("blackbody"));
    assert_eq!(e["intensity_grid"].as_str(), Some("flame"));
    assert_eq!(num(&e["cutoff"]), cutoff);
    assert!(e.get("scale").is_none_or(|s| num(s) == 1.0));
    assert!(e.get("offset").is_none_or(|s| num(s) == 0.0));
    assert_eq!(vol.get("emission_color_grid").is_some(), colour);
    let intensity = num(&e["intensity"]);
    let ir = load_scene(&fx.join(format!("scenes/{name}.toml"))).unwrap();
    let (w, h) = (ir.film.width, ir.film.height);
    let cam = Camera::new(&ir.camera, w, h);
    let (seed, spp) = (ir.film.seed, ir.film.spp);
    let want: Vec<[f64; 3]> = (0..w * h)
        .into_par_iter()
        .map(|i| {
            let mut acc = [0.0; 3];
            for ray in pixel_rays(&cam, seed, i % w, i / w, spp) {
                let d = ray.d.normalize();
                let (o, d) = (ray.o.to_array(), d.to_array());
                let l = emission(
                    g,
                    table,
                    (cutoff, intensity, sigma_t, colour),
                    o.map(|x| x as f64),
                    d.map(|x| x as f64),
                );
                for c in 0..3 {
                    acc[c] += l[c] / spp as f64;
                }
            }
            acc
        })
        .collect();
    let golden = read_exr(&fx.join(format!("golden/{name}.exr"))).unwrap();
    let (mut sum_g, mut sum_q, mut se) = ([0.0; 3], [0.0; 3], 0.0);
    for (c, ch) in ["R", "G", "B"].iter().enumerate() {
        let gc = golden.channel(&format!("emission.{ch}")).unwrap();
        for (i, q) in want.iter().enumerate() {
            sum_g[c] += gc[i] as f64;
            sum_q[c] += q[c];
            se += (gc[i] as f64 - q[c]).powi(2);
        }
    }
    let n = (3 * want.len()) as f64;
    let (g, q) = (sum_g.iter().sum::<f64>(), sum_q.iter().sum::<f64>());
    let per = [0, 1, 2].map(|c| sum_g[c] / sum_q[c]);
    (per, g / q, (se / n).sqrt() / (q / n))
}

fn fire_goldens_emission_matches_its_quadrature() {
    let py = need(Peer::PyOpenVdb);
    let dir = tempfile::tempdir().unwrap();
    let script = dir.path().join("dump.py");
    std::fs::write(&script, DUMP).unwrap();
    let st = Command::new(&py)
        .arg(&script)
        .arg(repo().join("fixtures/vdb/explosion.vdb"))
        .arg(dir.path())
        .status()
        .unwrap();
    assert!(st.success(), "pyopenvdb dump failed");
    let g = ["density", "temperature", "flame", "Cd"]
        .map(|n| Grid::read(&dir.path().join(format!("{n}.bin"))));
    let cutoff = 500.0;
    let cie = cie_1931();
    let t_max = g[1].v.iter().fold(0.0f32, |a, &b| a.max(b)) as f64;
    // B̂ every kelvin from the cutoff (linear between: far inside its noise).
    let table: Vec<[f64; 3]> = (0..(t_max - cutoff) as usize + 2)
        .into_par_iter()
        .map(|i| blackbody(&cie, cutoff + i as f64))
        .collect();
    // Measured: the golden's mean −0.0023 % and −0.0015 % from the
    // quadrature's, per channel within +0.004 % (R), −0.04 % (G), −0.15 %
    // (B, the faint channel of a red fire), rel-RMSE 0.219 % and 0.231 %:
    // the golden's half-voxel jittered march against a tenth-voxel midpoint
    // rule, and murk's blackbody table in ln T against the kelvin-by-kelvin
    // one here. The bounds: the mean over RGB within 0.1 %, each channel's
    // within 0.5 % (the CIE functions swapped for Wyman et al.'s analytic fit
    // move G by −5 %), the rel-RMSE under 1.5 × the measured figure (the
    // image shifted by a pixel gives 150 %).
    for (name, colour, rmse_tol) in [
        ("golden_explosion", false, 0.0033),
        ("golden_colour_smoke", true, 0.0035),
    ] {
        let (per, ratio, rmse) = measure(name, &g, &table, cutoff, colour);
        eprintln!(
            "{name} emission: golden mean {:+.4} % from the quadrature's (RGB {:+.3} %, {:+.3} %, {:+.3} %), rel-RMSE {:.4} %",
            (ratio - 1.0) * 100.0,
            (per[0] - 1.0) * 100.0,
            (per[1] - 1.0) * 100.0,
            (per[2] - 1.0) * 100.0,
            rmse * 100.0
        );
        assert!((ratio - 1.0).abs() < 0.001, "{name}: mean ratio {ratio}");
        assert!(
            per.iter().all(|r| (r - 1.0).abs() < 0.005),
            "{name}: per-channel mean ratios {per:?}"
        );
        assert!(rmse < rmse_tol, "{name}: rel-RMSE {rmse}");
    }
}
