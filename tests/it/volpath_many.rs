//! volpath through more volumes than its tracker holds inline (8): a ray
//! through 20 slabs and a stack of 20 overlapping boxes has the closed-form
//! transmittance, and 20 boxes render as the one or two boxes they add up
//! to (docs/user/volpath.md): side by side as one slab, and stacked (two
//! phase functions, so that more components scatter at a point than the
//! phase mixture holds) as the two-box mixture.

use murk::film::Film;

use crate::support::*;

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(twenty_slabs_and_a_stack_of_twenty_have_the_closed_form_transmittance),
        trial!(twenty_boxes_side_by_side_render_as_one_slab),
        trial!(a_stack_of_twenty_boxes_renders_as_its_two_box_mixture),
    ]
}

const HEAD: &str = r#"[camera]
from = [0.3, 0.4, -6]
to = [0, 0, 0]
fov = 30
[film]
width = 12
height = 12
[integrator]
kind = "volpath"
max_depth = 8
[[light]]
kind = "distant"
direction = [-0.4, -0.6, 0.7]
L = [3.0, 2.9, 2.7]
[[light]]
kind = "environment"
radiance = [0.12, 0.16, 0.25]
"#;

/// A homogeneous box `[min, max]` with σa, σs and HG `g`.
fn hbox(min: [f32; 3], max: [f32; 3], sigma_a: [f32; 3], sigma_s: [f32; 3], g: f32) -> String {
    format!(
        "[[volume]]\nkind = \"homogeneous\"\nmin = {min:?}\nmax = {max:?}\nsigma_a = {sigma_a:?}\nsigma_s = {sigma_s:?}\nphase = {{ kind = \"hg\", g = {g} }}\n"
    )
}

/// Box `i` of `n` side by side along x over [-1, 1]³.
fn side_by_side(i: usize, n: usize) -> ([f32; 3], [f32; 3]) {
    let w = 2.0 / n as f32;
    let x0 = -1.0 + w * i as f32;
    ([x0, -1.0, -1.0], [x0 + w, 1.0, 1.0])
}

fn mean(f: &Film, get: impl Fn(&murk::film::AovSample) -> glam::Vec3A) -> f64 {
    let s: f64 = f
        .pixels
        .iter()
        .map(|p| {
            let v = get(p);
            (v.x + v.y + v.z) as f64
        })
        .sum();
    s / f.pixels.len() as f64
}

fn beauty(f: &Film) -> Vec<f64> {
    f.pixels
        .iter()
        .flat_map(|p| [p.beauty.x as f64, p.beauty.y as f64, p.beauty.z as f64])
        .collect()
}

/// The mean of `b` over `a`'s, and the RMS of their difference over the
/// RMS expected from each one's noise (measured between two seeds).
fn agree(a: [&Film; 2], b: [&Film; 2]) -> (f64, f64) {
    let rms = |x: &[f64], y: &[f64]| {
        (x.iter().zip(y).map(|(p, q)| (p - q).powi(2)).sum::<f64>() / x.len() as f64).sqrt()
    };
    let [a0, a1, b0, b1] = [a[0], a[1], b[0], b[1]].map(beauty);
    let noise = ((rms(&a0, &a1).powi(2) + rms(&b0, &b1).powi(2)) / 2.0).sqrt();
    let m = |v: &[f64]| v.iter().sum::<f64>();
    let ratio = (m(&b0) + m(&b1)) / (m(&a0) + m(&a1));
    (ratio, rms(&a0, &b0) / noise)
}

fn twenty_slabs_and_a_stack_of_twenty_have_the_closed_form_transmittance() {
    // 20 slabs across z ∈ [-1.9, 0.1] with gaps, then 20 boxes that all
    // hold z ∈ [0.6, 1.2] (overlapping 20 deep there): every camera ray
    // meets 40 regions.
    let mut boxes: Vec<([f32; 3], [f32; 3], [f32; 3])> = Vec::new();
    for i in 0..20 {
        let z0 = -1.9 + 0.1 * i as f32;
        let st = [0.2 + 0.05 * (i % 4) as f32, 0.4, 0.1 * (i % 3) as f32];
        boxes.push(([-1.0, -1.0, z0], [1.0, 1.0, z0 + 0.07], st));
    }
    for j in 0..20 {
        let z0 = 0.2 + 0.02 * j as f32;
        let st = [0.03, 0.05 + 0.002 * j as f32, 0.02];
        boxes.push(([-1.1, -1.1, z0], [1.1, 1.1, 1.2 + 0.01 * j as f32], st));
    }
    let mut toml = HEAD.to_string();
    for (min, max, st) in &boxes {
        // σt split between absorption and scattering.
        let sa = st.map(|v| v * 0.25);
        let ss = st.map(|v| v * 0.75);
        toml += &hbox(*min, *max, sa, ss, 0.3);
    }
    let scene = scene(&toml);
    let (w, h) = (scene.film.width, scene.film.height);
    let spp = 4;
    let film = render_scene(&scene, spp, 7, None);
    let cam = murk::camera::Camera::new(&scene.camera, w, h);
    let mut worst = 0.0f64;
    for y in 0..h {
        for x in 0..w {
            let mut want = [0.0f64; 3];
            for ray in pixel_rays(&cam, 7, x, y, spp) {
                let mut tau = [0.0f64; 3];
                for (min, max, st) in &boxes {
                    let b = murk::math::Bounds3::new((*min).into(), (*max).into());
                    if let Some((t0, t1)) = b.intersect(&ray, 0.0, f32::INFINITY) {
                        let len = ((t1 - t0) * ray.d.length()) as f64;
                        for c in 0..3 {
                            tau[c] += st[c] as f64 * len;
                        }
                    }
                }
                for c in 0..3 {
                    want[c] += (-tau[c]).exp() / spp as f64;
                }
            }
            let got = film.pixels[(y * w + x) as usize].transmittance;
            for c in 0..3 {
                worst = worst.max((got[c] as f64 - want[c]).abs() / want[c]);
            }
        }
    }
    eprintln!("transmittance through 40 boxes: worst relative error {worst:.2e}");
    assert!(worst < 1e-4, "worst relative error {worst}");
}

fn twenty_boxes_side_by_side_render_as_one_slab() {
    let (sa, ss) = ([0.1, 0.15, 0.2], [2.0, 1.5, 1.0]);
    let mut many = HEAD.to_string();
    for i in 0..20 {
        let (min, max) = side_by_side(i, 20);
        many += &hbox(min, max, sa, ss, 0.5);
    }
    let one = format!("{HEAD}{}", hbox([-1.0; 3], [1.0; 3], sa, ss, 0.5));
    let (many, one) = (scene(&many), scene(&one));
    let spp = 128;
    let a = [1, 2].map(|seed| render_scene(&one, spp, seed, None));
    let b = [3, 4].map(|seed| render_scene(&many, spp, seed, None));
    let (ratio, excess) = agree([&a[0], &a[1]], [&b[0], &b[1]]);
    let scatter = |f: &Film| mean(f, |p| p.multiple_scatter) / mean(f, |p| p.beauty);
    eprintln!(
        "20 boxes / one slab: mean {ratio:.4}, difference {excess:.2}× the noise; multiple scattering {:.2} of the beauty",
        scatter(&a[0])
    );
    assert!((ratio - 1.0).abs() < 0.02, "mean ratio {ratio}");
    assert!(excess < 1.25, "difference {excess}× the noise");
}

fn a_stack_of_twenty_boxes_renders_as_its_two_box_mixture() {
    // Ten boxes forward-scattering and ten back-scattering, each with a
    // twentieth of the coefficients, over the same box: the medium and
    // the phase mixture of two boxes with half each.
    let (sa, ss) = ([0.1f32, 0.15, 0.2], [2.0f32, 1.5, 1.0]);
    let part = |v: [f32; 3], k: f32| v.map(|x| x / k);
    let mut many = HEAD.to_string();
    for i in 0..20 {
        let g = if i % 2 == 0 { 0.7 } else { -0.4 };
        many += &hbox([-1.0; 3], [1.0; 3], part(sa, 20.0), part(ss, 20.0), g);
    }
    let two = format!(
        "{HEAD}{}{}",
        hbox([-1.0; 3], [1.0; 3], part(sa, 2.0), part(ss, 2.0), 0.7),
        hbox([-1.0; 3], [1.0; 3], part(sa, 2.0), part(ss, 2.0), -0.4)
    );
    let (many, two) = (scene(&many), scene(&two));
    let spp = 128;
    let a = [1, 2].map(|seed| render_scene(&two, spp, seed, None));
    let b = [3, 4].map(|seed| render_scene(&many, spp, seed, None));
    let (ratio, excess) = agree([&a[0], &a[1]], [&b[0], &b[1]]);
    eprintln!("20 stacked boxes / two: mean {ratio:.4}, difference {excess:.2}× the noise");
    assert!((ratio - 1.0).abs() < 0.02, "mean ratio {ratio}");
    assert!(excess < 1.25, "difference {excess}× the noise");
}
