//! White furnace (docs/user/volpath.md): a medium of albedo 1 inside a uniform
//! environment of radiance L scatters exactly as much light into each
//! camera ray as it takes out, so every pixel is L — for homogeneous and
//! grid media and every phase function. With albedo 0.5 every pixel that
//! sees the medium is strictly darker. Per-pixel means and standard errors
//! come from the library's per-sample `sample_pixel`.

#![allow(clippy::needless_range_loop)]

use std::path::Path;

use crate::support::*;
use murk::film::extras::NoExtras;
use murk::render::{sample_pixel, Prepared};
use murk::sampler::Sampler;

use crate::support::{trial, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(albedo_one_homogeneous_is_white_for_every_phase),
        trial!(albedo_one_grid_is_white_for_every_phase),
        trial!(chromatic_extinction_stays_white),
        trial!(a_constant_map_is_a_white_furnace_too),
        trial!(albedo_one_half_is_strictly_darker),
    ]
}

const L: [f32; 3] = [0.5, 0.7, 0.9];

const PHASES: [&str; 6] = [
    r#"{ kind = "isotropic" }"#,
    r#"{ kind = "rayleigh" }"#,
    r#"{ kind = "mie_hazy" }"#,
    r#"{ kind = "mie_murky" }"#,
    r#"{ kind = "hg", g = 0.7 }"#,
    r#"{ kind = "schlick", g = -0.5 }"#,
];

/// A 24³ raw grid: density 1 inside a sphere of radius 0.9, 0 outside.
fn sphere_grid(dir: &Path) -> String {
    let n = 24;
    let mut bytes = Vec::with_capacity(n * n * n * 4);
    for z in 0..n {
        for y in 0..n {
            for x in 0..n {
                let c = |i: usize| (i as f32 + 0.5) / n as f32 * 2.0 - 1.0;
                let r2 = c(x) * c(x) + c(y) * c(y) + c(z) * c(z);
                let d: f32 = if r2 < 0.81 { 1.0 } else { 0.0 };
                bytes.extend_from_slice(&d.to_le_bytes());
            }
        }
    }
    let p = dir.join("sphere.raw");
    std::fs::write(&p, bytes).unwrap();
    format!(
        r#"kind = "grid"
density = {{ raw = "{}", dims = [{n}, {n}, {n}] }}"#,
        p.display()
    )
}

fn furnace(volume: &str, phase: &str, sigma_a: f32, sigma_s: f32, light: &str) -> String {
    format!(
        r#"
[camera]
from = [0, 0.3, -3.5]
to = [0, 0, 0]
fov = 36
[film]
width = 6
height = 6
[integrator]
kind = "volpath"
max_depth = 100000
{light}
[[volume]]
{volume}
min = [-1, -1, -1]
max = [1, 1, 1]
sigma_a = [{sigma_a}, {sigma_a}, {sigma_a}]
sigma_s = [{sigma_s}, {sigma_s}, {sigma_s}]
phase = {phase}
"#
    )
}

fn constant_light() -> String {
    format!(
        "[[light]]\nkind = \"environment\"\nradiance = [{}, {}, {}]",
        L[0], L[1], L[2]
    )
}

/// Per pixel: mean and standard error of every channel over `spp` samples,
/// and the mean transmittance.
fn pixel_stats(prep: &Prepared, spp: u32, seed: u64) -> Vec<([f64; 3], [f64; 3], f32)> {
    let mut out = Vec::new();
    for y in 0..prep.height {
        for x in 0..prep.width {
            let (mut s1, mut s2, mut tr) = ([0.0f64; 3], [0.0f64; 3], 0.0f32);
            for i in 0..spp {
                let mut s = Sampler::new(seed, x, y, i);
                let (a, _) = sample_pixel(prep, x, y, &mut s, &mut NoExtras);
                for c in 0..3 {
                    let v = a.beauty[c] as f64;
                    s1[c] += v;
                    s2[c] += v * v;
                }
                tr += a.transmittance.y / spp as f32;
            }
            let n = spp as f64;
            let mean = s1.map(|v| v / n);
            let se =
                [0, 1, 2].map(|c| ((s2[c] / n - mean[c] * mean[c]).max(0.0) / (n - 1.0)).sqrt());
            out.push((mean, se, tr));
        }
    }
    out
}

fn check_white(toml: &str, label: &str, spp: u32) {
    let prep = Prepared::new(&scene(toml)).unwrap();
    let stats = pixel_stats(&prep, spp, 3);
    let mut worst = 0.0f64;
    for (mean, se, _) in &stats {
        for c in 0..3 {
            // A floor on the error for pixels that are exactly L (no medium).
            let z = (mean[c] - L[c] as f64).abs() / se[c].max(1e-3 * L[c] as f64);
            worst = worst.max(z);
        }
    }
    // 36 pixels × 3 channels: |z| > 5 has probability ~6e-5 under Gaussian noise.
    assert!(worst < 5.0, "{label}: worst |z| = {worst:.2}");
    // And the image mean, whose error estimate is far more reliable.
    let n = stats.len() as f64;
    for c in 0..3 {
        let m = stats.iter().map(|s| s.0[c]).sum::<f64>() / n;
        let se = (stats.iter().map(|s| s.1[c] * s.1[c]).sum::<f64>()).sqrt() / n;
        let z = (m - L[c] as f64).abs() / se.max(1e-4);
        assert!(z < 4.0, "{label}: image mean {m} vs {} (z = {z:.2})", L[c]);
    }
}

fn albedo_one_homogeneous_is_white_for_every_phase() {
    for phase in PHASES {
        let toml = furnace(
            r#"kind = "homogeneous""#,
            phase,
            0.0,
            2.5,
            &constant_light(),
        );
        check_white(&toml, &format!("homogeneous {phase}"), 512);
    }
}

fn albedo_one_grid_is_white_for_every_phase() {
    let dir = tempfile::tempdir().unwrap();
    let grid = sphere_grid(dir.path());
    for phase in PHASES {
        let toml = furnace(&grid, phase, 0.0, 3.0, &constant_light());
        check_white(&toml, &format!("grid {phase}"), 512);
    }
}

fn chromatic_extinction_stays_white() {
    // σt differs per channel: hero-channel tracking with spectral MIS.
    let toml = furnace(
        r#"kind = "homogeneous""#,
        PHASES[4],
        0.0,
        2.0,
        &constant_light(),
    )
    .replace("sigma_s = [2, 2, 2]", "sigma_s = [0.4, 2.0, 5.0]");
    assert!(toml.contains("[0.4, 2.0, 5.0]"), "{toml}");
    check_white(&toml, "chromatic", 1024);
}

fn a_constant_map_is_a_white_furnace_too() {
    let dir = tempfile::tempdir().unwrap();
    let map = dir.path().join("sky.exr");
    let (w, h) = (16usize, 8usize);
    let px = |_: usize, _: usize| (L[0], L[1], L[2]);
    exr::prelude::write_rgb_file(&map, w, h, px).unwrap();
    let light = format!(
        "[[light]]\nkind = \"environment\"\nmap = \"{}\"\nrotate = [10, 40, 0]",
        map.display()
    );
    let dir2 = tempfile::tempdir().unwrap();
    let grid = sphere_grid(dir2.path());
    let toml = furnace(&grid, PHASES[4], 0.0, 3.0, &light);
    check_white(&toml, "map", 512);
}

fn albedo_one_half_is_strictly_darker() {
    let dir = tempfile::tempdir().unwrap();
    let grid = sphere_grid(dir.path());
    for (volume, phase) in [
        (r#"kind = "homogeneous""#, PHASES[0]),
        (grid.as_str(), PHASES[4]),
    ] {
        let toml = furnace(volume, phase, 1.25, 1.25, &constant_light());
        let prep = Prepared::new(&scene(&toml)).unwrap();
        for (mean, se, tr) in pixel_stats(&prep, 128, 5) {
            if tr > 0.6 {
                continue; // The ray (nearly) misses the medium.
            }
            for c in 0..3 {
                assert!(
                    mean[c] + 4.0 * se[c] < L[c] as f64,
                    "{volume}: {mean:?} ± {se:?} not below {L:?} (T = {tr})"
                );
            }
        }
    }
}
