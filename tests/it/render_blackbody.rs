//! Blackbody emission through the renderer: the homogeneous box's closed
//! form, the cutoff on a temperature ramp, scene-file keys and their errors,
//! the explosion fixture against OpenVDB, and one tiled fire render merged
//! bit for bit.

use std::path::{Path, PathBuf};

use crate::support::{pixel_rays, render_scene, scene, FIXTURES};
use murk::camera::Camera;
use murk::film::extras::NoExtras;
use murk::math::{exp3, Bounds3, Ray};
use murk::sampler::Sampler;
use murk::volume::blackbody::rec709;
use murk::volume::{BlackbodyEmission, DenseGrid, Density, Emission, Medium, Region};
use murk::Rgb;

use crate::support::{self, trial, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(constant_temperature_box_matches_the_closed_form_per_pixel),
        trial!(cutoff_darkens_the_cool_end_of_a_temperature_ramp),
        trial!(scene_keys_map_onto_the_emission_model),
        trial!(bad_emission_keys_name_the_field),
        trial!(explosion_fixture_reads_as_openvdb_writes_it, PyOpenVdb),
        trial!(explosion_glows_warm_where_it_is_hot),
        trial!(tiled_fire_render_merges_bit_identically),
    ]
}

fn box_scene(emission: &str) -> String {
    format!(
        r#"
[camera]
from = [0.3, 0.4, -5]
to = [0, 0, 0]
fov = 40
[film]
width = 48
height = 40
spp = 16
[integrator]
kind = "emission"
step = 0.02
[[volume]]
kind = "homogeneous"
min = [-1, -1, -1]
max = [1, 1, 1]
transform = {{ rotate = [10, 25, 0], translate = [0.1, 0, 0] }}
sigma_a = [0.4, 0.6, 0.8]
sigma_s = [0.2, 0.1, 0.0]
emission = {emission}
"#
    )
}

fn rgb(c: [f64; 3]) -> Rgb {
    Rgb::new(c[0] as f32, c[1] as f32, c[2] as f32)
}

fn constant_temperature_box_matches_the_closed_form_per_pixel() {
    // Lve = intensity·B̂(T) inside the box; per pixel the emission is
    // B̂(T)·intensity·(1 − e^(−σt·d))/σt averaged over the pixel's rays, with
    // B̂ from the exact Planck × CMF sum (the renderer reads the table).
    for (t, normalize, intensity) in [(3000.0, true, 2.0f32), (1500.0, false, 0.05)] {
        let text = box_scene(&format!(
            "{{ kind = \"blackbody\", temperature = {t}, intensity = {intensity}, normalize = {normalize} }}"
        ));
        let sc = scene(&text);
        let film = render_scene(&sc, 16, 5, None);
        let cam = Camera::new(&sc.camera, 48, 40);
        let r = &sc.volumes[0];
        let st = r.sigma_t();
        let le = rgb(rec709(t, normalize)) * intensity;
        let local = r.to_world.inverse();
        let (mut worst, mut n) = (0.0f32, 0);
        for y in 0..40 {
            for x in 0..48 {
                let lens: Vec<f32> = pixel_rays(&cam, 5, x, y, 16)
                    .iter()
                    .map(|ray| {
                        let l = ray.transformed(&local);
                        r.extent
                            .intersect(&l, 0.0, f32::INFINITY)
                            .map_or(0.0, |(a, b)| b - a)
                    })
                    .collect();
                if lens.contains(&0.0) {
                    continue;
                }
                let want: Rgb = lens
                    .iter()
                    .map(|d| le * (Rgb::ONE - exp3(-st * *d)) / st)
                    .sum::<Rgb>()
                    / 16.0;
                let got = film.get(x, y).emission;
                // Channels clipped to 0 (1500 K's blue) must stay exactly 0.
                for c in 0..3 {
                    if want[c] == 0.0 {
                        assert_eq!(got[c], 0.0, "{t} K pixel {x},{y}");
                    } else {
                        worst = worst.max(((got[c] - want[c]) / want[c]).abs());
                    }
                }
                n += 1;
            }
        }
        assert!(n > 300, "{n}");
        assert!(worst < 0.01, "{t} K: worst pixel off by {worst}");
    }
}

/// A box with density 1, no extinction, and temperature T(x) rising linearly
/// with x from 0 to 3000 K (a dense 64×2×2 ramp).
fn ramp(cutoff: f32) -> (Medium, impl Fn(f32) -> f32) {
    let (nx, t_max) = (64usize, 3000.0f32);
    let value = |i: usize| t_max * i as f32 / (nx - 1) as f32;
    let data: Vec<f32> = (0..nx * 4).map(|k| value(k % nx)).collect();
    let grid = DenseGrid::new([nx, 2, 2], data, "ramp").unwrap();
    let extent = Bounds3::new(glam::Vec3A::splat(-1.0), glam::Vec3A::splat(1.0));
    let mut r = Region::homogeneous(extent, Rgb::ZERO, Rgb::ZERO, Rgb::ZERO);
    r.emission = Emission::Blackbody(BlackbodyEmission {
        temperature: Density::Dense(grid),
        scale: 1.0,
        offset: 0.0,
        cutoff,
        intensity: 1.0,
        intensity_grid: None,
        normalize: true,
    });
    // Trilinear along x: voxel coordinate v = (x + 1)/2·n − ½, clamped.
    let t_of = move |x: f32| {
        let v = ((x + 1.0) * 0.5 * nx as f32 - 0.5).clamp(0.0, (nx - 1) as f32);
        t_max * v / (nx - 1) as f32
    };
    (Medium::new(vec![r]), t_of)
}

fn cutoff_darkens_the_cool_end_of_a_temperature_ramp() {
    let cutoff = 1200.0;
    let (medium, t_of) = ramp(cutoff);
    for i in 0..200 {
        let x = -0.995 + i as f32 * 0.01;
        let l = medium.lve(glam::Vec3A::new(x, 0.0, 0.0));
        if t_of(x) < cutoff {
            assert_eq!(l, Rgb::ZERO, "x = {x}, T = {}", t_of(x));
        } else {
            assert!(l.x > 0.0, "x = {x}, T = {}", t_of(x));
        }
    }
    // Along the ramp the integrator sees exactly the part above the cutoff:
    // ∫ B̂(T(x)) dx over T(x) ≥ cutoff, by fine f64 quadrature.
    let ray = Ray::new(glam::Vec3A::new(-2.0, 0.0, 0.0), glam::Vec3A::X);
    let got = murk::integrator::emission::integrate(
        &medium,
        &ray,
        f32::INFINITY,
        0.002,
        &Sampler::new(3, 0, 0, 0),
        &mut NoExtras,
    );
    let n = 20_000;
    let mut want = [0.0f64; 3];
    for i in 0..n {
        let x = -1.0 + 2.0 * (i as f32 + 0.5) / n as f32;
        let t = t_of(x);
        if t >= cutoff {
            let c = rec709(t as f64, true);
            (0..3).for_each(|k| want[k] += c[k] * 2.0 / n as f64);
        }
    }
    let want = rgb(want);
    assert!(want.x > 0.5, "{want}");
    let err = ((got.emission - want).abs() / want.max(Rgb::splat(1e-3))).max_element();
    assert!(err < 0.01, "{} vs {want}", got.emission);
    // A cutoff above the hottest voxel: nothing at all.
    let (cold, _) = ramp(3500.0);
    let r = murk::integrator::emission::integrate(
        &cold,
        &ray,
        f32::INFINITY,
        0.01,
        &Sampler::new(3, 0, 0, 0),
        &mut NoExtras,
    );
    assert_eq!(r.emission, Rgb::ZERO);
}

fn explosion() -> PathBuf {
    Path::new(FIXTURES).join("vdb/explosion.vdb")
}

/// A grid volume over the explosion fixture with `emission`.
fn vdb_scene(extra: &str) -> String {
    format!(
        r#"
[camera]
from = [0, 0.2, -3.6]
to = [0, 0, 0]
[film]
width = 8
height = 8
[[volume]]
kind = "grid"
density = {{ vdb = {:?} }}
sigma_a = [1, 1, 1]
{extra}
"#,
        explosion()
    )
}

fn parse_err(text: &str) -> String {
    murk::import::scene_file::parse_scene(text, Path::new("fire.toml"), Path::new("."))
        .unwrap_err()
        .to_string()
}

fn scene_keys_map_onto_the_emission_model() {
    let sc = scene(&vdb_scene(
        "density_scale = 2\nemission = { kind = \"blackbody\", grid = \"temperature\", scale = 0.5, offset = 100, cutoff = 800, intensity = 3 }",
    ));
    let Emission::Blackbody(b) = &sc.volumes[0].emission else {
        panic!("{:?}", sc.volumes[0].emission)
    };
    assert!(matches!(b.temperature, Density::Sparse(_)) && b.intensity_grid.is_none());
    // Density-weighted: the density scale multiplies the intensity, as σ.
    assert_eq!(
        (b.scale, b.offset, b.cutoff, b.intensity, b.normalize),
        (0.5, 100.0, 800.0, 6.0, true)
    );
    let sc = scene(&vdb_scene(
        "density_scale = 2\nemission = { kind = \"blackbody\", grid = \"temperature\", intensity_grid = \"flame\", normalize = false }",
    ));
    let Emission::Blackbody(b) = &sc.volumes[0].emission else {
        panic!()
    };
    assert!(b.intensity_grid.is_some() && !b.normalize);
    assert_eq!((b.scale, b.cutoff, b.intensity), (1.0, 500.0, 1.0));
    // kind = "grid" and its older spelling give the same le × grid.
    for e in [
        "le = [1, 0.5, 0.2]\nemission = { kind = \"grid\", grid = \"flame\" }",
        "le = [1, 0.5, 0.2]\nemission_grid = \"flame\"",
    ] {
        let sc = scene(&vdb_scene(e));
        let Emission::Grid { le, grid } = &sc.volumes[0].emission else {
            panic!("{e}")
        };
        assert_eq!(*le, Rgb::new(1.0, 0.5, 0.2));
        assert!(matches!(grid, Density::Sparse(g) if g.active_count() > 0));
    }
    // No emission key and no le: nothing to look up.
    assert!(scene(&vdb_scene("")).volumes[0].emission.is_none());
}

fn bad_emission_keys_name_the_field() {
    let bb = |k: &str| vdb_scene(&format!("emission = {{ kind = \"blackbody\", {k} }}"));
    for (text, names) in [
        (bb("grid = \"temperature\", cutof = 500"), vec!["unknown field", "cutof"]),
        (bb("grid = \"temperature\", cutoff = -1"), vec!["volume[0].emission.cutoff", ">= 0"]),
        (bb("grid = \"temperature\", scale = nan"), vec!["volume[0].emission.scale"]),
        (bb("grid = \"temperature\", intensity = -2"), vec!["volume[0].emission.intensity"]),
        (bb("cutoff = 500"), vec!["volume[0].emission.grid", "needs grid"]),
        (bb("grid = \"temperature\", temperature = 900"), vec!["volume[0].emission.temperature", "not both"]),
        (bb("grid = \"temp\""), vec!["explosion.vdb", "no grid named 'temp'", "'temperature'"]),
        (bb("grid = \"vel\""), vec!["explosion.vdb", "vec3s"]),
        (
            vdb_scene("le = [1, 1, 1]\nemission = { kind = \"blackbody\", grid = \"temperature\" }"),
            vec!["volume[0].le", "emission.intensity"],
        ),
        (
            vdb_scene("emission = { kind = \"grid\", grid = \"flame\" }"),
            vec!["volume[0].le", "is 0"],
        ),
        (
            vdb_scene("le = [1, 1, 1]\nemission = { kind = \"grid\", grid = \"flame\", cutoff = 3 }"),
            vec!["volume[0].emission.cutoff", "blackbody key"],
        ),
        (
            vdb_scene("le = [1, 1, 1]\nemission_grid = \"flame\"\nemission = { kind = \"grid\", grid = \"flame\" }"),
            vec!["volume[0].emission_grid", "not both"],
        ),
        (
            box_scene("{ kind = \"blackbody\", grid = \"temperature\" }"),
            vec!["volume[0].emission.grid", "vdb sources", "temperature = K"],
        ),
        (
            box_scene("{ kind = \"sun\" }"),
            vec!["unknown variant", "blackbody"],
        ),
    ] {
        let e = parse_err(&text);
        assert!(!e.contains('\n'), "one line: {e}");
        for n in names {
            assert!(e.contains(n), "{n:?} not in: {e}");
        }
    }
    // Through the CLI: one line, exit 2, no output file.
    let d = tempfile::tempdir().unwrap();
    let (toml, out) = (d.path().join("fire.toml"), d.path().join("out.exr"));
    std::fs::write(&toml, bb("grid = \"temperature\", cutoff = -1")).unwrap();
    // The scene sits in a temp folder and names the fixture VDB: widen the root.
    let fixtures = support::FIXTURES;
    let o = support::farm::run(&[
        "render",
        toml.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--asset-root",
        fixtures,
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.starts_with("murk: error: ") && err.contains("fire.toml: volume[0].emission.cutoff"),
        "{err}"
    );
    assert!(!out.exists());
}

fn explosion_fixture_reads_as_openvdb_writes_it() {
    let f = explosion();
    let probe = support::vdb::probe(&f);
    let mut names: Vec<&str> = probe.iter().map(|p| p["name"].as_str().unwrap()).collect();
    names.sort();
    assert_eq!(names, ["Cd", "density", "flame", "temperature", "vel"]);
    for p in &probe {
        if p["type"] == "float" {
            assert!(support::vdb::compare(&f, p) > 10, "{}", p["name"]);
        } else {
            assert_eq!(p["type"], "vec3s");
        }
    }
    // Kelvin-like temperatures, flame in [0, 1].
    let t = murk::import::vdb::read_grid(&f, Some("temperature")).unwrap();
    let (lo, hi) = t.index_bbox().unwrap();
    let mut max = 0.0f32;
    for k in lo[2]..=hi[2] {
        for j in lo[1]..=hi[1] {
            for i in lo[0]..=hi[0] {
                max = max.max(t.voxel(i, j, k));
            }
        }
    }
    assert!((2000.0..=3000.0).contains(&max), "{max}");
}

fn explosion_glows_warm_where_it_is_hot() {
    let sc = murk::import::scene_file::load_scene(
        &Path::new(FIXTURES).join("scenes/golden_explosion.toml"),
    )
    .unwrap();
    let film = render_scene(&sc, 2, 1, None);
    let (w, h) = (sc.film.width, sc.film.height);
    let lum = |c: Rgb| murk::math::luminance(c);
    let mut px: Vec<Rgb> = (0..h)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .map(|(x, y)| film.get(x, y).emission)
        .collect();
    assert_eq!(film.get(0, 0).emission, Rgb::ZERO, "no fire in the corner");
    px.sort_by(|a, b| lum(*b).total_cmp(&lum(*a)));
    let glowing: Vec<Rgb> = px.into_iter().filter(|c| lum(*c) > 1e-3).collect();
    assert!(glowing.len() > 100, "{}", glowing.len());
    // Fire is warm everywhere: R ≥ G ≥ B.
    for c in &glowing {
        assert!(c.x >= c.y && c.y >= c.z, "{c}");
    }
    // The brightest fire is orange-yellow (G/R of a blackbody above ~1600 K),
    // the dimmest glow deep red (G/R below ~1200 K's, no blue): brightness
    // follows temperature, as the flame and temperature grids do.
    let hot = glowing[0];
    assert!(hot.y > 0.15 * hot.x && hot.z > 0.0, "{hot}");
    let dim = glowing[glowing.len() * 19 / 20];
    assert!(dim.y < 0.05 * dim.x && dim.z == 0.0, "{dim}");
}

fn tiled_fire_render_merges_bit_identically() {
    let d = tempfile::tempdir().unwrap();
    let sc = Path::new(FIXTURES).join("scenes/golden_explosion.toml");
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let whole = d.path().join("full.exr");
    support::farm::ok(&support::farm::run(&[
        "render",
        &s(&sc),
        "--spp",
        "2",
        "-o",
        &s(&whole),
    ]));
    let tiles: Vec<PathBuf> = (0..3)
        .map(|i| {
            let t = d.path().join(format!("tile_{i}.exr"));
            support::farm::ok(&support::farm::run(&[
                "render",
                &s(&sc),
                "--spp",
                "2",
                "--tile",
                &format!("{i}/3"),
                "-o",
                &s(&t),
            ]));
            t
        })
        .collect();
    let merged = d.path().join("merged.exr");
    let mut args = vec!["merge".to_string()];
    args.extend(tiles.iter().map(|t| s(t)));
    args.extend(["-o".to_string(), s(&merged)]);
    let a: Vec<&str> = args.iter().map(|x| x.as_str()).collect();
    support::farm::ok(&support::farm::run(&a));
    support::farm::assert_identical(&merged, &whole);
}
