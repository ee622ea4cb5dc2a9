//! A large flat translucent slab under a distant light of known irradiance
//! E: Mo at the centre equals E × the dipole's total diffuse reflectance
//! (Jensen et al. 2001, eq. 5) — end to end through the scene file, the OBJ
//! importer, the Poisson pre-pass, the irradiance from the real light with
//! shadow rays, the octree, the traversal and the renderer's `li`.

use std::f32::consts::FRAC_1_PI;
use std::fmt::Write as _;
use std::path::Path;

use glam::Vec3A;
use murk::bssrdf::{fdr, fresnel_dielectric, DiffusionReflectance};
use murk::film::extras::NoExtras;
use murk::import::scene_file::parse_scene;
use murk::math::Ray;
use murk::render::{li, Prepared};
use murk::sampler::Sampler;
use murk::Rgb;

use crate::support::{trial, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(slab_centre_mo_equals_e_times_total_reflectance_default_spacing),
        trial!(slab_centre_mo_equals_e_times_total_reflectance_fine_spacing),
    ]
}

/// A box [-h, h] × [-depth, 0] × [-h, h] with per-face vertices and normals,
/// so every face is flat and its normal points out.
fn slab_obj(h: f32, depth: f32) -> String {
    let mut s = String::new();
    let faces: [([f32; 3], [[f32; 3]; 4]); 6] = [
        (
            [0., 1., 0.],
            [[-h, 0., -h], [-h, 0., h], [h, 0., h], [h, 0., -h]],
        ),
        (
            [0., -1., 0.],
            [
                [-h, -depth, -h],
                [h, -depth, -h],
                [h, -depth, h],
                [-h, -depth, h],
            ],
        ),
        (
            [1., 0., 0.],
            [[h, -depth, -h], [h, 0., -h], [h, 0., h], [h, -depth, h]],
        ),
        (
            [-1., 0., 0.],
            [[-h, -depth, -h], [-h, -depth, h], [-h, 0., h], [-h, 0., -h]],
        ),
        (
            [0., 0., 1.],
            [[-h, -depth, h], [h, -depth, h], [h, 0., h], [-h, 0., h]],
        ),
        (
            [0., 0., -1.],
            [[-h, -depth, -h], [-h, 0., -h], [h, 0., -h], [h, -depth, -h]],
        ),
    ];
    for (f, (n, q)) in faces.iter().enumerate() {
        for v in q {
            writeln!(s, "v {} {} {}", v[0], v[1], v[2]).unwrap();
        }
        writeln!(s, "vn {} {} {}", n[0], n[1], n[2]).unwrap();
        let b = f * 4;
        let k = f + 1;
        writeln!(s, "f {}//{k} {}//{k} {}//{k}", b + 1, b + 2, b + 3).unwrap();
        writeln!(s, "f {}//{k} {}//{k} {}//{k}", b + 1, b + 3, b + 4).unwrap();
    }
    s
}

const SIGMA_A: [f32; 3] = [0.1, 0.05, 0.2];
const SIGMA_PS: [f32; 3] = [1.0, 1.0, 0.8];
const L: [f32; 3] = [2.0, 1.0, 0.5];

fn slab_scene(dir: &Path, extra: &str) -> murk::scene::Scene {
    // σ't = 1.1, 1.05, 1.0 and 1/σtr = 1.74, 2.52, 1.29: the 40-unit-wide
    // top extends ≥ 7.9 diffusion lengths from the centre, the 10-deep sides
    // and bottom are unlit (the light is straight down) and far.
    std::fs::write(dir.join("slab.obj"), slab_obj(20.0, 10.0)).unwrap();
    let text = format!(
        r#"
[camera]
from = [0, 5, -5]
to = [0, 0, 0]
[film]
width = 8
height = 8
[integrator]
kind = "emission"
max_error = 0.05
{extra}
[[light]]
kind = "distant"
direction = [0, -1, 0]
L = {L:?}
[[mesh]]
file = "slab.obj"
material = {{ kind = "subsurface", sigma_a = {SIGMA_A:?}, sigma_prime_s = {SIGMA_PS:?}, eta = 1.3, scale = 1.0 }}
"#
    );
    parse_scene(&text, &dir.join("slab.toml"), dir).unwrap()
}

fn check_centre(extra: &str, tol: f32) -> usize {
    let dir = tempfile::tempdir().unwrap();
    let scene = slab_scene(dir.path(), extra);
    let prep = Prepared::new(&scene).unwrap();
    let d = prep.dipole.as_ref().unwrap();
    eprintln!("{extra}: {:?}", d.stats);
    let rd = DiffusionReflectance::new(Rgb::from(SIGMA_A), Rgb::from(SIGMA_PS), 1.3);
    // E = L·cos 0 on the top face.
    let expect = Rgb::from(L) * rd.total_reflectance();
    for q in [Vec3A::ZERO, Vec3A::new(0.37, 0.0, -0.21)] {
        let ray = Ray::new(q + Vec3A::new(0.0, 3.0, 0.0), -Vec3A::Y);
        let (out, _) = li(
            &prep.view(),
            &ray,
            f32::INFINITY,
            &mut Sampler::new(0, 0, 0, 0),
            &mut NoExtras,
        );
        let rel = ((out.mo - expect).abs() / expect).max_element();
        assert!(rel < tol, "{extra}: Mo {} vs E·Rd {expect} ({rel})", out.mo);
        // Normal view: Lo = (1/π)·(1 − Fr(1))·(1 − Fdr)·Mo, the whole beauty.
        let ft = 1.0 - fresnel_dielectric(1.0, 1.0, 1.3);
        let lo = out.mo * FRAC_1_PI * ft * (1.0 - fdr(1.3));
        assert!(((out.subsurface - lo).abs() / lo).max_element() < 1e-5);
        assert_eq!(out.beauty, out.subsurface);
        assert_eq!(out.surface, Rgb::ZERO);
    }
    d.num_points()
}

fn slab_centre_mo_equals_e_times_total_reflectance_default_spacing() {
    // Default min_sample_distance: half the smallest mean free path, 0.5/1.1.
    let n = check_centre("", 0.03);
    assert!(n > 10_000, "{n}");
}

fn slab_centre_mo_equals_e_times_total_reflectance_fine_spacing() {
    check_centre("min_sample_distance = 0.3", 0.03);
}
