//! Direct render (`murk render GRID.vdb|GRID.raw` without a scene file):
//! closed forms for the emission preview and the key-lit single scattering
//! of a homogeneous raw cube, the VDB path end to end through the CLI, the
//! committed vdb_smoke scene, and flag errors.

use std::f32::consts::PI;
use std::path::Path;

use glam::Vec3A;
use murk::app::direct::{build_scene, DirectArgs, View};
use murk::output::exr_read::read_exr;
use murk::scene::{IntegratorKind, LightSettings};

use crate::support::{self, s, trial, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(emission_preview_is_opacity_of_a_homogeneous_cube),
        trial!(single_scattering_of_the_key_light_matches_quadrature),
        trial!(vdb_direct_render_through_the_cli),
        trial!(committed_vdb_smoke_scene_renders),
        trial!(flag_errors_are_one_line_exit_2),
        trial!(size_up_axis_and_emission_grid_flags),
        trial!(a_pyro_vdb_renders_as_fire_with_one_note),
    ]
}

fn murk(args: &[&str]) -> (i32, String) {
    let (code, _, err) = support::run_murk(args);
    (code, err)
}

/// A 16³ grid of ones over the unit cube.
fn unit_cube(dir: &Path) -> std::path::PathBuf {
    let p = dir.join("cube.raw");
    murk::import::raw::write_raw(&p, [16; 3], &[1.0; 4096], [0.0; 3], [1.0; 3]).unwrap();
    p
}

/// Mean of a channel over a film (window of the central crop).
fn mean(film: &murk::film::Film, f: impl Fn(&murk::film::AovSample) -> f32) -> f32 {
    film.pixels.iter().map(f).sum::<f32>() / film.pixels.len() as f32
}

const CENTRE: Option<[f32; 4]> = Some([0.495, 0.505, 0.495, 0.505]);

fn emission_preview_is_opacity_of_a_homogeneous_cube() {
    let dir = tempfile::tempdir().unwrap();
    let raw = unit_cube(dir.path());
    let a = DirectArgs {
        sigma_a: Some([1.5, 0.5, 3.0]),
        ..Default::default()
    };
    let scene = build_scene(&raw, &a).unwrap();
    assert_eq!(scene.integrator.kind, IntegratorKind::Emission);
    // No step: half a voxel (1/32 here), as a scene file without one.
    assert_eq!(scene.integrator.step, None);
    assert_eq!(
        scene.integrator.march_step(),
        murk::volume::Step::Voxels(0.5)
    );
    let film = support::render_scene(&scene, 16, 7, CENTRE);
    // The central ray crosses the unit depth: Tr = e^(−σa), and with Le = σa
    // the emission closed form Le·(1 − e^(−σt·d))/σt is 1 − Tr.
    for (c, sigma) in [1.5f32, 0.5, 3.0].iter().enumerate() {
        let tr = mean(&film, |p| p.transmittance[c]);
        let b = mean(&film, |p| p.beauty[c]);
        let want = (-sigma).exp();
        // Ray-marched τ with a random offset: e^(−τ̂) is biased low by
        // Jensen's inequality, a fraction of a percent at this step.
        assert!(
            (tr / want - 1.0).abs() < 0.01,
            "channel {c}: Tr {tr} vs {want}"
        );
        assert!(
            (b - (1.0 - want)).abs() < 0.01,
            "channel {c}: {b} vs {}",
            1.0 - want
        );
    }
}

/// Length of the segment x → x + t·d, t ∈ [0, len], inside the unit cube
/// (x is inside).
fn inside_len(x: Vec3A, d: Vec3A, len: f32) -> f32 {
    let mut t = len;
    for i in 0..3 {
        if d[i] > 0.0 {
            t = t.min((1.0 - x[i]) / d[i]);
        } else if d[i] < 0.0 {
            t = t.min(-x[i] / d[i]);
        }
    }
    t
}

fn single_scattering_of_the_key_light_matches_quadrature() {
    let dir = tempfile::tempdir().unwrap();
    let raw = unit_cube(dir.path());
    let (sa, ss, g) = (0.2f32, 0.8f32, 0.3f32);
    let a = DirectArgs {
        sigma_a: Some([sa; 3]),
        sigma_s: Some([ss; 3]),
        g: Some(g),
        density_scale: Some(1.0),
        ..Default::default()
    };
    let scene = build_scene(&raw, &a).unwrap();
    assert_eq!(scene.integrator.kind, IntegratorKind::Single);
    let LightSettings::Point {
        position,
        intensity,
        ..
    } = scene.lights[0].clone()
    else {
        panic!("key light is a point light")
    };
    let film = support::render_scene(&scene, 8, 3, CENTRE);
    let got = mean(&film, |p| p.single_scatter[0]);
    // ∫ Tr(eye→x)·σs·p_HG(cosθ)·I/r²·Tr(x→light) dz along the central ray
    // (the front view looks down −Z through x = y = 0.5, entering at z = 1),
    // cosθ = dot(ray dir, ω to light) (pbrt-v2).
    let st = sa + ss;
    let light = Vec3A::from(position);
    let n = 20_000;
    let mut want = 0.0f64;
    for i in 0..n {
        let z = (i as f32 + 0.5) / n as f32;
        let x = Vec3A::new(0.5, 0.5, z);
        let to_l = light - x;
        let r = to_l.length();
        let wi = to_l / r;
        let cos = -wi.z;
        let p = (1.0 - g * g) / (4.0 * PI * (1.0 + g * g - 2.0 * g * cos).powf(1.5));
        let tr = (-st * (1.0 - z)).exp() * (-st * inside_len(x, wi, r)).exp();
        want += (tr * ss * p * intensity[0] / (r * r)) as f64 / n as f64;
    }
    let want = want as f32;
    assert!(
        (got - want).abs() < 0.02 * want,
        "single scatter {got} vs quadrature {want}"
    );
    // Emission is off when σs > 0.
    assert_eq!(mean(&film, |p| p.emission[0]), 0.0);
}

fn vdb_direct_render_through_the_cli() {
    let vdb = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/vdb/smoke_blob.vdb");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("d.exr");
    let crop = "0.4,0.6,0.4,0.6";
    let args = [
        "render",
        s(&vdb),
        "-o",
        s(&out),
        "--spp",
        "2",
        "--crop",
        crop,
        "--view",
        "persp",
        "--sigma-a",
        "0.5",
        "--sigma-s",
        "2,3,4",
        "--g",
        "-0.2",
        "--density-scale",
        "2",
    ];
    let (code, err) = murk(&args);
    assert_eq!(code, 0, "{err}");
    let img = read_exr(&out).unwrap();
    assert_eq!(img.display, (512, 512));
    let ss = img
        .channel("single_scatter.B")
        .expect("single_scatter layer");
    let tr = img.channel("transmittance.R").unwrap();
    // The framed cloud covers the image centre: light scattered, light lost.
    assert!(ss.iter().sum::<f32>() > 0.0);
    assert!(tr.iter().cloned().fold(1.0, f32::min) < 0.9);
    // The CLI renders exactly the scene the library builds from the same flags.
    let a = DirectArgs {
        view: Some(View::Persp),
        sigma_a: Some([0.5; 3]),
        sigma_s: Some([2.0, 3.0, 4.0]),
        g: Some(-0.2),
        density_scale: Some(2.0),
        ..Default::default()
    };
    let mut scene = build_scene(&vdb, &a).unwrap();
    // --spp 2 sets the spp the shadow cache is weighed against.
    scene.film.spp = 2;
    let film = support::render_scene(&scene, 2, 0, Some([0.4, 0.6, 0.4, 0.6]));
    assert_eq!(ss.len(), film.pixels.len());
    for (i, (v, p)) in ss.iter().zip(&film.pixels).enumerate() {
        assert_eq!(*v, p.single_scatter[2], "pixel {i}");
    }
    // Every view frames the grid's world box.
    let g = murk::import::vdb::read_grid(&vdb, None).unwrap();
    assert_eq!(scene.volumes[0].extent, g.world_bounds());
    for view in [View::Front, View::Side, View::Top, View::Persp] {
        let a = DirectArgs {
            view: Some(view),
            ..Default::default()
        };
        let sc = build_scene(&vdb, &a).unwrap();
        assert_eq!(sc.integrator.kind, IntegratorKind::Emission);
        let cam = murk::camera::Camera::new(&sc.camera, sc.film.width, sc.film.height);
        let q = cam
            .world_to_ndc()
            .project_point3(g.world_bounds().center().into());
        assert!(
            (q.x - 0.5).abs() < 1e-4 && (q.y - 0.5).abs() < 1e-4,
            "{view:?}"
        );
    }
}

fn committed_vdb_smoke_scene_renders() {
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/scenes/vdb_smoke.toml");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("v.exr");
    let root = support::FIXTURES;
    let (code, err) = murk(&[
        "render",
        s(&scene),
        "-o",
        s(&out),
        "--spp",
        "1",
        "--asset-root",
        root,
    ]);
    assert_eq!(code, 0, "{err}");
    let img = read_exr(&out).unwrap();
    assert_eq!(img.display, (128, 128));
    let ss = img.channel("single_scatter.G").unwrap();
    let tr = img.channel("transmittance.G").unwrap();
    // The cloud fills the centre: it is lit there and blocks the background.
    let c = 64 * 128 + 64;
    assert!(
        ss[c] > 0.05 && tr[c] < 0.5,
        "centre: ss {} tr {}",
        ss[c],
        tr[c]
    );
    // A corner sees only the background.
    assert_eq!(tr[0], 1.0);
}

fn flag_errors_are_one_line_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let raw = unit_cube(dir.path());
    let out = dir.path().join("o.exr");
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/scenes/vdb_smoke.toml");
    let lone = dir.path().join("lone.raw");
    std::fs::write(&lone, [0u8; 4]).unwrap();
    let vdb = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/vdb/smoke_blob.vdb");
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec![s(&raw), "--g", "1.5"], "g: must be in (-1, 1)"),
        (vec![s(&raw), "--sigma-a", "-1"], "sigma-a"),
        (vec![s(&raw), "--sigma-s", "nan"], "sigma-s"),
        (vec![s(&raw), "--density-scale", "-2"], "density-scale"),
        (vec![s(&raw), "--grid", "density"], "grid"),
        (
            vec![s(&scene), "--sigma-a", "1"],
            "--sigma-a applies to a direct render",
        ),
        (vec![s(&lone)], "lone.raw.json: sidecar"),
        (
            vec![s(&vdb), "--grid", "heat"],
            "smoke_blob.vdb: grid: no grid named 'heat'",
        ),
        (
            vec![s(&raw), "--emission-grid", "heat"],
            "emission-grid: names a grid of a .vdb",
        ),
        (
            vec![s(&vdb), "--emission-grid", "heat"],
            "no grid named 'heat'",
        ),
        (vec![s(&vdb), "--width", "0"], "width: must be in 1..=65536"),
        (
            vec![s(&scene), "--width", "64"],
            "--width applies to a direct render",
        ),
    ];
    for (extra, needle) in cases {
        let mut args = vec!["render"];
        args.extend(extra.iter());
        args.extend(["-o", s(&out), "--spp", "1"]);
        let (code, err) = murk(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
        assert!(err.contains(needle), "{args:?}: {err:?} lacks {needle:?}");
        assert!(!out.exists());
    }
}

fn size_up_axis_and_emission_grid_flags() {
    let vdb = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/vdb/smoke_blob.vdb");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("e.exr");
    let args = [
        "render",
        s(&vdb),
        "-o",
        s(&out),
        "--spp",
        "1",
        "--width",
        "40",
        "--height",
        "24",
        "--up",
        "z",
        "--emission-grid",
        "density",
    ];
    let (code, err) = murk(&args);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.lines().last().unwrap().contains("e.exr: 40x24, 1 spp"),
        "{err}"
    );
    let img = read_exr(&out).unwrap();
    assert_eq!(img.display, (40, 24));
    assert!(img.channel("emission.R").unwrap().iter().sum::<f32>() > 0.0);
    // Z up: the front view looks along +Y with +Z at the image's top.
    let a = DirectArgs {
        up: Some(murk::app::direct::Up::Z),
        emission_grid: Some("density".into()),
        ..Default::default()
    };
    let scene = build_scene(&vdb, &a).unwrap();
    let (right, up, fwd) = scene.camera.basis();
    assert!((fwd - Vec3A::Y).length() < 1e-6 && (up - Vec3A::Z).length() < 1e-6);
    assert!((right - Vec3A::X).length() < 1e-6);
    // The grid drives Le (white), the density σ.
    let v = &scene.volumes[0];
    match &v.emission {
        murk::volume::Emission::Grid { le, .. } => assert_eq!(*le, Vec3A::ONE),
        e => panic!("want a grid emission, got {e:?}"),
    }
}

fn a_pyro_vdb_renders_as_fire_with_one_note() {
    let vdb = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/vdb/explosion.vdb");
    // The fire-field rule: blackbody from `temperature`, × `flame`, with the
    // pyro defaults, and the flags on top.
    let a = DirectArgs::default();
    let scene = build_scene(&vdb, &a).unwrap();
    assert_eq!(scene.notes.len(), 1, "{:?}", scene.notes);
    assert!(
        scene.notes[0].contains("blackbody") && scene.notes[0].contains("flame"),
        "{:?}",
        scene.notes
    );
    match &scene.volumes[0].emission {
        murk::volume::Emission::Blackbody(b) => {
            assert_eq!(
                (b.scale, b.offset, b.cutoff, b.intensity),
                (1.0, 0.0, 500.0, 1.0)
            );
            assert!(b.intensity_grid.is_some() && b.normalize);
        }
        e => panic!("want a blackbody, got {e:?}"),
    }
    let a = DirectArgs {
        temperature_scale: Some(1.5),
        intensity: Some(3.0),
        ..Default::default()
    };
    match &build_scene(&vdb, &a).unwrap().volumes[0].emission {
        murk::volume::Emission::Blackbody(b) => assert_eq!((b.scale, b.intensity), (1.5, 3.0)),
        e => panic!("want a blackbody, got {e:?}"),
    }
    // --no-emission: the density alone, the opacity preview, no note.
    let a = DirectArgs {
        no_emission: true,
        ..Default::default()
    };
    let off = build_scene(&vdb, &a).unwrap();
    assert!(off.notes.is_empty());
    assert!(matches!(
        off.volumes[0].emission,
        murk::volume::Emission::Density { .. }
    ));
    // Through the CLI: the note is one stderr line, and the picture glows.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("fire.exr");
    let (code, err) = murk(&[
        "render",
        s(&vdb),
        "-o",
        s(&out),
        "--spp",
        "1",
        "--width",
        "32",
    ]);
    assert_eq!(code, 0, "{err}");
    let notes: Vec<&str> = err
        .lines()
        .filter(|l| l.starts_with("murk: note:"))
        .collect();
    assert_eq!(notes.len(), 1, "{err}");
    let img = read_exr(&out).unwrap();
    let (r, b) = (
        img.channel("emission.R").unwrap(),
        img.channel("emission.B").unwrap(),
    );
    assert!(
        r.iter().sum::<f32>() > 2.0 * b.iter().sum::<f32>(),
        "fire is warm"
    );
    // Flags that need fire, or contradict --no-emission, name themselves.
    let blob = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/vdb/smoke_blob.vdb");
    for (input, extra, want) in [
        (&blob, vec!["--intensity", "2"], "intensity: "),
        (
            &vdb,
            vec!["--no-emission", "--intensity", "2"],
            "contradicts --no-emission",
        ),
        (
            &vdb,
            vec!["--temperature-scale", "-1"],
            "temperature-scale: must be finite and > 0",
        ),
        (
            &vdb,
            vec!["--emission-grid", "flame", "--temperature-scale", "2"],
            "blackbody",
        ),
    ] {
        let mut args = vec!["render", s(input), "-o", s(&out)];
        args.extend(extra);
        let (code, err) = murk(&args);
        assert!(code == 2 && err.contains(want), "{args:?}: {err}");
    }
}
