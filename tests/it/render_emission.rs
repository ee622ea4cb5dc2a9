//! Whole renders through the public API against the closed forms of
//! docs/dev/conventions.md (#transmittance, #emission-only-integrator).

use crate::support::*;
use murk::camera::Camera;
use murk::film::extras::NoExtras;
use murk::sampler::Sampler;
use murk::Rgb;

use crate::support::{trial, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(homogeneous_transmittance_matches_beer_per_pixel),
        trial!(exponential_slab_transmittance_matches_closed_form),
        trial!(emission_box_converges_to_closed_form),
        trial!(background_is_attenuated_by_the_volume),
        trial!(grid_of_constant_density_renders_like_the_homogeneous_box),
        trial!(same_seed_is_bit_identical_across_threads_and_crops),
        trial!(emission_grid_glows_where_the_density_is_empty),
    ]
}

const BOX: &str = r#"
[camera]
from = [0.3, 0.4, -5]
to = [0, 0, 0]
fov = 40
[film]
width = 48
height = 40
spp = 4
[integrator]
kind = "emission"
step = 0.05
[[volume]]
kind = "homogeneous"
min = [-1, -1, -1]
max = [1, 1, 1]
transform = { rotate = [10, 25, 0], translate = [0.1, 0, 0] }
sigma_a = [0.4, 0.8, 1.2]
sigma_s = [0.2, 0.1, 0.0]
le = [0.5, 0.25, 1.0]
"#;

/// Path length of a world ray through the box of the BOX scene.
fn box_length(scene: &murk::scene::Scene, ray: &murk::math::Ray) -> f32 {
    let r = &scene.volumes[0];
    let local = ray.transformed(&r.to_world.inverse());
    r.extent
        .intersect(&local, 0.0, f32::INFINITY)
        .map_or(0.0, |(a, b)| b - a)
}

fn homogeneous_transmittance_matches_beer_per_pixel() {
    let scene = scene(BOX);
    let film = render_scene(&scene, 1, 3, None);
    let cam = Camera::new(&scene.camera, 48, 40);
    let st = scene.volumes[0].sigma_t();
    let mut hits = 0;
    for y in 0..40 {
        for x in 0..48 {
            let ray = pixel_rays(&cam, 3, x, y, 1)[0];
            let d = box_length(&scene, &ray);
            let want = murk::math::exp3(-st * d);
            let got = film.get(x, y).transmittance;
            let rel = ((got - want).abs() / want).max_element();
            assert!(rel < 1e-3, "pixel {x},{y}: {got} vs {want}");
            hits += (d > 0.0) as u32;
        }
    }
    assert!(hits > 300, "box covers too few pixels: {hits}");
}

fn exponential_slab_transmittance_matches_closed_form() {
    let text = r#"
[camera]
from = [0, 1, -6]
to = [0, 0.5, 0]
fov = 50
[film]
width = 32
height = 32
[integrator]
kind = "emission"
step = 0.1
[[volume]]
kind = "exponential"
min = [-2, 0, -2]
max = [2, 1.5, 2]
sigma_a = [0.5, 0.5, 0.5]
sigma_s = [0.5, 0.5, 0.5]
a = 1.5
b = 2.0
up = [0, 1, 0]
"#;
    let scene = scene(text);
    let film = render_scene(&scene, 1, 9, None);
    let cam = Camera::new(&scene.camera, 32, 32);
    let ext = scene.volumes[0].extent;
    for y in 0..32 {
        for x in 0..32 {
            let ray = pixel_rays(&cam, 9, x, y, 1)[0];
            // τ = σt·a·e^(−b·h0)·(1 − e^(−b·c·L))/(b·c) (docs/dev/conventions.md#transmittance), in f64.
            let want = match ext.intersect(&ray, 0.0, f32::INFINITY) {
                None => 1.0,
                Some((t0, t1)) => {
                    let h0 = (ray.at(t0).y - ext.min.y) as f64;
                    let c = ray.d.y as f64;
                    let l = (t1 - t0) as f64;
                    let d0 = 1.5 * (-2.0 * h0).exp();
                    let tau = if (2.0 * c).abs() < 1e-9 {
                        d0 * l
                    } else {
                        d0 * (1.0 - (-2.0 * c * l).exp()) / (2.0 * c)
                    };
                    (-tau).exp()
                }
            };
            let got = film.get(x, y).transmittance.x as f64;
            assert!(
                ((got - want) / want).abs() < 1e-3,
                "pixel {x},{y}: {got} vs {want}"
            );
        }
    }
}

fn emission_box_converges_to_closed_form() {
    let scene = scene(BOX);
    let spp = 16;
    let film = render_scene(&scene, spp, 5, None);
    let cam = Camera::new(&scene.camera, 48, 40);
    let r = &scene.volumes[0];
    let st = r.sigma_t();
    let murk::volume::Emission::Density { le } = r.emission else {
        panic!("le × density expected: {:?}", r.emission)
    };
    let (mut err, mut n) = (0.0f64, 0);
    for y in 0..40 {
        for x in 0..48 {
            let rays = pixel_rays(&cam, 5, x, y, spp);
            let lens: Vec<f32> = rays.iter().map(|ray| box_length(&scene, ray)).collect();
            if lens.contains(&0.0) {
                continue;
            }
            // Le·(1 − e^(−σt·d))/σt averaged over the pixel's own rays.
            let want: Rgb = lens
                .iter()
                .map(|d| le * (Rgb::ONE - murk::math::exp3(-st * *d)) / st)
                .sum::<Rgb>()
                / spp as f32;
            let got = film.get(x, y).emission;
            err += ((got - want).abs() / want).max_element() as f64;
            n += 1;
            assert_eq!(
                film.get(x, y).beauty,
                got,
                "beauty = emission without background"
            );
        }
    }
    assert!(n > 300, "{n}");
    let mean = err / n as f64;
    assert!(mean < 0.01, "mean relative error {mean}");
}

fn background_is_attenuated_by_the_volume() {
    let text = format!("{BOX}\n[background]\nradiance = [1, 2, 3]\n");
    let scene = scene(&text);
    let film = render_scene(&scene, 2, 1, None);
    let p = film.get(24, 20);
    let want = p.transmittance * Rgb::new(1.0, 2.0, 3.0) + p.emission;
    assert!((p.beauty - want).abs().max_element() < 1e-6);
    let corner = film.get(0, 0);
    assert_eq!(corner.beauty, Rgb::new(1.0, 2.0, 3.0));
}

fn grid_of_constant_density_renders_like_the_homogeneous_box() {
    let dir = tempfile::tempdir().unwrap();
    let raw = dir.path().join("ones.raw");
    let ones: Vec<u8> = (0..4 * 4 * 4).flat_map(|_| 1.0f32.to_le_bytes()).collect();
    std::fs::write(&raw, ones).unwrap();
    let grid = BOX
        .replace("kind = \"homogeneous\"", "kind = \"grid\"")
        .replace(
            "le = [0.5, 0.25, 1.0]",
            &format!(
                "le = [0.5, 0.25, 1.0]\ndensity = {{ raw = {:?}, dims = [4, 4, 4] }}",
                raw
            ),
        );
    let (a, b) = (scene(BOX), scene(&grid));
    let (fa, fb) = (render_scene(&a, 4, 2, None), render_scene(&b, 4, 2, None));
    let (mut worst, mut sum) = (0f32, 0f64);
    for (pa, pb) in fa.pixels.iter().zip(&fb.pixels) {
        let d = (pa.beauty - pb.beauty).abs().max_element();
        worst = worst
            .max(d)
            .max((pa.transmittance - pb.transmittance).abs().max_element());
        sum += (pa.beauty - pb.beauty).x as f64;
    }
    // The march's trapezoid (midpoints on the end segments) is exact on a
    // constant grid: the same image as the box's closed form, pixel by
    // pixel, up to float rounding (pbrt-v2's randomly offset half-step
    // sub-march differed by up to 0.08 per pixel here).
    let bias = sum / fa.pixels.len() as f64;
    assert!(bias.abs() < 1e-5, "mean difference {bias}");
    assert!(worst < 1e-4, "{worst}");
}

fn same_seed_is_bit_identical_across_threads_and_crops() {
    let scene = scene(BOX);
    let one = in_pool(1, || render_scene(&scene, 3, 11, None));
    let two = in_pool(2, || render_scene(&scene, 3, 11, None));
    let bits = |f: &murk::film::Film| -> Vec<u32> {
        f.pixels
            .iter()
            .flat_map(|p| {
                [
                    p.beauty.x,
                    p.beauty.y,
                    p.beauty.z,
                    p.transmittance.x,
                    p.emission.z,
                ]
            })
            .map(f32::to_bits)
            .collect()
    };
    assert_eq!(bits(&one), bits(&two));
    let crop = in_pool(2, || {
        render_scene(&scene, 3, 11, Some([0.3, 0.8, 0.1, 0.6]))
    });
    assert_eq!((crop.x0, crop.x1, crop.y0, crop.y1), (15, 39, 4, 24));
    for y in crop.y0..crop.y1 {
        for x in crop.x0..crop.x1 {
            let (c, f) = (crop.get(x, y), one.get(x, y));
            assert_eq!(
                c.beauty.to_array().map(f32::to_bits),
                f.beauty.to_array().map(f32::to_bits)
            );
        }
    }
    let other_seed = render_scene(&scene, 3, 12, None);
    assert_ne!(bits(&one), bits(&other_seed));
}

fn emission_grid_glows_where_the_density_is_empty() {
    use murk::math::Ray;
    use murk::volume::{Density, Emission, Medium, Region, SparseGrid};
    // Density in a block at x = 0..3, heat in a block at x = 30..33: the
    // majorant of the density must not hide the heat.
    let block = |x0: i32| {
        let mut v = Vec::new();
        for x in x0..x0 + 4 {
            for y in 0..4 {
                for z in 0..4 {
                    v.push(([x, y, z], 1.0f32));
                }
            }
        }
        v
    };
    let xf = glam::Affine3A::from_scale(glam::Vec3::splat(0.1));
    let density = SparseGrid::from_voxels(block(0), xf);
    let heat = SparseGrid::from_voxels(block(30), xf);
    let extent = density.world_bounds().union(&heat.world_bounds());
    let mut r = Region::homogeneous(extent, Rgb::splat(0.5), Rgb::ZERO, Rgb::ZERO);
    r.density = Density::Sparse(density);
    r.emission = Emission::grid(Rgb::splat(2.0), Density::Sparse(heat));
    let medium = Medium::new(vec![r]);
    let ray = Ray::new(glam::Vec3A::new(3.15, 0.15, -1.0), glam::Vec3A::Z);
    let s = Sampler::new(1, 0, 0, 0);
    let got = murk::integrator::emission::integrate(
        &medium,
        &ray,
        f32::INFINITY,
        0.01,
        &s,
        &mut NoExtras,
    )
    .emission
    .x;
    // No density along this ray: emission = ∫ Le·heat dt, by fine quadrature.
    let n = 100_000;
    let (t0, t1) = (0.5f32, 1.6f32);
    let dt = (t1 - t0) / n as f32;
    let want: f32 = (0..n)
        .map(|i| medium.lve(ray.at(t0 + (i as f32 + 0.5) * dt)).x * dt)
        .sum();
    assert!(want > 0.2, "{want}");
    assert!((got - want).abs() < 0.02 * want, "{got} vs {want}");
}
