//! Distant lights with an angular size (docs/user/lights.md#soft-sun):
//! angle 0 is today's delta light bit for bit, closed forms of what a soft
//! sun gives a thin box and a facing surface, the width of its penumbra,
//! bad input.
//!
//! A sun of irradiance E and half-angle α has radiance L = E/(π sin²α)
//! over its cone (docs/dev/conventions.md#distant-lights), so a surface
//! facing it receives E, as from the delta light; an optically thin,
//! isotropic, albedo-1 box scatters (1 − T)·L·2π(1 − cos α)/(4π), which is
//! the delta light's (1 − T)·E/(4π) times 2/(1 + cos α).

use std::f64::consts::PI;

use crate::light_area::thin_box_scattering;
use crate::support::*;
use crate::support::{trial, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(angle_zero_is_the_delta_light_bit_for_bit),
        trial!(thin_box_under_a_soft_sun_matches_the_cone),
        trial!(facing_surface_receives_the_irradiance),
        trial!(penumbra_spans_the_suns_angle),
        trial!(bad_angles_name_light_and_field),
        #[cfg(feature = "usd")]
        trial!(usd_distant_light_angle),
    ]
}

const E: f64 = 3.0;

fn sun(angle: Option<f64>) -> String {
    let a = angle.map_or(String::new(), |a| format!("\nangle = {a}"));
    format!("kind = \"distant\"\ndirection = [0, 0, -1]\nL = [{E}, {E}, {E}]{a}")
}

fn angle_zero_is_the_delta_light_bit_for_bit() {
    for integ in [
        "kind = \"single\"\nstep = 0.01",
        "kind = \"volpath\"\nmax_depth = 4",
    ] {
        let thick =
            |light: &str| thin_box_scattering(4.0, light, integ).replace("fov = 0.05", "fov = 0.5");
        let a = render_scene(&scene(&thick(&sun(None))), 8, 3, None);
        let b = render_scene(&scene(&thick(&sun(Some(0.0)))), 8, 3, None);
        let bits = |f: &murk::film::Film| -> Vec<u32> {
            f.pixels
                .iter()
                .flat_map(|p| p.beauty.to_array().map(f32::to_bits))
                .collect()
        };
        assert_eq!(bits(&a), bits(&b), "{integ}");
        assert!(a.pixels.iter().any(|p| p.beauty.x > 0.0), "{integ}: unlit");
    }
    let sc = scene(&thin_box_scattering(
        0.01,
        &sun(Some(0.0)),
        "kind = \"single\"",
    ));
    assert!(matches!(
        murk::light::Light::new(&sc.lights[0]),
        murk::light::Light::Distant { .. }
    ));
}

fn thin_box_under_a_soft_sun_matches_the_cone() {
    let single = "kind = \"single\"\nstep = 0.01";
    for (angle, spp) in [(0.53, 4), (40.0, 16)] {
        let film = render_scene(
            &scene(&thin_box_scattering(0.01, &sun(Some(angle)), single)),
            spp,
            3,
            None,
        );
        let c = (angle / 2.0f64).to_radians().cos();
        let (mut got, mut want) = (0.0, 0.0);
        for p in &film.pixels {
            got += p.beauty.x as f64;
            want += (1.0 - p.transmittance.x as f64) * E / (4.0 * PI) * 2.0 / (1.0 + c);
        }
        let err = got / want - 1.0;
        eprintln!(
            "angle {angle}°: murk {got:.6e}, closed form {want:.6e}, error {:+.3} %",
            err * 100.0
        );
        assert!(err.abs() < 0.005, "{angle}: {got} vs {want}");
    }
}

/// A floor (y = 0, albedo 0.8) with, when `occluder`, a half-plane at
/// y = 1 over x < 0, seen straight down by an orthographic camera of
/// `w` × 1 pixels spanning x ∈ [−xmag, xmag], under a sun straight down.
fn floor_scene(dir: &std::path::Path, occluder: bool, light: &str, w: u32, xmag: f64) -> String {
    let mut obj =
        String::from("o floor\nv -10 0 -10\nv 10 0 -10\nv 10 0 10\nv -10 0 10\nf 1 2 3\nf 1 3 4\n");
    if occluder {
        obj += "o occluder\nv -10 1 -10\nv 0 1 -10\nv 0 1 10\nv -10 1 10\nf 5 6 7\nf 5 7 8\n";
    }
    std::fs::write(dir.join("floor.obj"), obj).unwrap();
    format!(
        r#"
[camera]
from = [0, 0.5, 0]
to = [0, 0, 0]
up = [0, 0, 1]
projection = "orthographic"
xmag = {xmag}
ymag = {}
[film]
width = {w}
height = 1
[integrator]
kind = "single"
[[mesh]]
file = "floor.obj"
material = {{ kind = "diffuse", color = [0.8, 0.8, 0.8] }}
[[light]]
{}
"#,
        xmag / w as f64,
        light.replace("direction = [0, 0, -1]", "direction = [0, -1, 0]")
    )
}

fn render_in(dir: &std::path::Path, toml: &str, spp: u32) -> murk::film::Film {
    let sc = murk::import::scene_file::parse_scene(toml, &dir.join("s.toml"), dir).unwrap();
    render_scene(&sc, spp, 5, None)
}

fn facing_surface_receives_the_irradiance() {
    let dir = tempfile::tempdir().unwrap();
    let want = 0.8 / PI * E;
    for angle in [None, Some(30.0)] {
        let film = render_in(
            dir.path(),
            &floor_scene(dir.path(), false, &sun(angle), 4, 1.0),
            64,
        );
        let got: f64 =
            film.pixels.iter().map(|p| p.beauty.x as f64).sum::<f64>() / film.pixels.len() as f64;
        eprintln!("angle {angle:?}: floor radiance {got:.6}, ρE/π {want:.6}");
        assert!(
            (got / want - 1.0).abs() < 0.005,
            "{angle:?}: {got} vs {want}"
        );
    }
}

/// The occluder's edge over x = 0 at height h = 1: a sun of half-angle α
/// leaves x < −h·tan α dark, x > h·tan α lit, and the pixel centred on
/// x = 0 half lit (f(x) + f(−x) = 1 by the cone's symmetry); the delta sun
/// has no partial pixel but the middle one.
fn penumbra_spans_the_suns_angle() {
    let dir = tempfile::tempdir().unwrap();
    let alpha = 10.0f64.to_radians();
    let reach = alpha.tan();
    let lit = 0.8 / PI * E;
    for soft in [true, false] {
        let light = sun(soft.then_some(2.0 * alpha.to_degrees()));
        let toml = floor_scene(dir.path(), true, &light, 9, 3.0 * reach);
        let film = render_in(dir.path(), &toml, 256);
        let f: Vec<f64> = film
            .pixels
            .iter()
            .map(|p| p.beauty.x as f64 / lit)
            .collect();
        eprintln!("soft {soft}: lit fraction per pixel {f:.3?}");
        // Which image side is x < 0 depends on the camera's handedness.
        let dark = if f[0] < f[8] { 0 } else { 8 };
        for k in 0..3usize {
            let (d, b) = if dark == 0 { (k, 8 - k) } else { (8 - k, k) };
            assert!(f[d] == 0.0, "soft {soft}: pixel {d} lit {}", f[d]);
            assert!(
                (f[b] - 1.0).abs() < 0.01,
                "soft {soft}: pixel {b} at {}",
                f[b]
            );
        }
        assert!((f[4] - 0.5).abs() < 0.02, "soft {soft}: middle {}", f[4]);
        let (d3, b3) = if dark == 0 { (3, 5) } else { (5, 3) };
        if soft {
            assert!(
                f[d3] > 0.01 && f[d3] < 0.45,
                "penumbra pixel {d3}: {}",
                f[d3]
            );
            assert!(
                f[b3] > 0.55 && f[b3] < 0.99,
                "penumbra pixel {b3}: {}",
                f[b3]
            );
        } else {
            assert!(f[d3] == 0.0 && (f[b3] - 1.0).abs() < 1e-3, "delta: {f:?}");
        }
    }
}

fn bad_angles_name_light_and_field() {
    for (angle, needle) in [
        ("-1", "light[0].angle"),
        ("nan", "light[0].angle"),
        ("400", "light[0].angle"),
    ] {
        let toml = thin_box_scattering(
            0.01,
            &format!("{}\nangle = {angle}", sun(None)),
            "kind = \"single\"",
        );
        let e = murk::import::scene_file::parse_scene(
            &toml,
            std::path::Path::new("bad.toml"),
            std::path::Path::new("."),
        )
        .expect_err(angle)
        .to_string();
        assert!(e.contains(needle) && !e.contains('\n'), "{angle}: {e}");
    }
}

#[cfg(feature = "usd")]
fn usd_distant_light_angle() {
    use murk::scene::LightSettings;
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("sun.usda");
    let load = |angle: &str| {
        std::fs::write(
            &p,
            format!(
                "#usda 1.0\ndef Xform \"World\" {{\n    def Mesh \"Floor\" {{\n        point3f[] points = [(-1, 0, -1), (1, 0, -1), (1, 0, 1)]\n        int[] faceVertexCounts = [3]\n        int[] faceVertexIndices = [0, 1, 2]\n    }}\n    def DistantLight \"Sun\" {{\n        float inputs:intensity = 2\n        {angle}\n    }}\n}}\n"
            ),
        )
        .unwrap();
        murk::import::usd::load_stage(&p, &murk::import::usd::UsdOptions::default())
    };
    let angle_of = |sc: &murk::scene::Scene| match &sc.lights[0] {
        LightSettings::Distant { angle, l, .. } => (*angle, l[0]),
        other => panic!("{other:?}"),
    };
    // Unauthored: the fallback's irradiance, rendered as a delta light.
    let (a, e) = angle_of(&load("").unwrap());
    let want = 2.0 * murk::light::distant::size_factor(0.53);
    assert_eq!(a, 0.0);
    assert!((e - want).abs() < 1e-6 * want, "{e} vs {want}");
    // Authored: a soft sun whose cone radiance is the intensity.
    let sc = load("float inputs:angle = 5").unwrap();
    assert_eq!(angle_of(&sc).0, 5.0);
    let murk::light::Light::Sun(s) = murk::light::Light::new(&sc.lights[0]) else {
        panic!("not a soft sun")
    };
    assert!((s.l.x - 2.0).abs() < 1e-5, "{:?}", s.l);
    let e = load("float inputs:angle = -2").unwrap_err().to_string();
    assert!(
        e.contains("/World/Sun.inputs:angle") && !e.contains('\n'),
        "{e}"
    );
}
