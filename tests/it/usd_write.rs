//! Writing USD: every `.usda` murk writes from a scene file opens in
//! Pixar's usd-core with the same values, every asset path resolved and no
//! UsdValidation error; a scene file and its `.usda` render bit for bit
//! alike; a usd-core stage and its equivalent scene file render alike
//! within noise. VDB files and sequences converted to USD are
//! `usd_write_vdb.rs`.

use std::path::{Path, PathBuf};

use crate::support::usd::{check, close, convert, errors};
use crate::support::{self, need, repo, run_murk as murk, s, trial, Peer, Test};
use serde_json::json;

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(scene_files_round_trip_bit_for_bit, Shared, Usd),
        trial!(usd_core_reads_back_the_written_scene, Shared, Usd),
        trial!(
            a_usd_core_stage_and_its_scene_file_render_alike,
            Shared,
            Usd
        ),
    ]
}

/// Every channel of two EXRs, bit for bit; and their headers but the hash.
fn assert_same_pixels(a: &Path, b: &Path) {
    support::assert_same_channels(a, b);
    let (x, y) = (
        murk::output::exr_read::read_exr(a).unwrap(),
        murk::output::exr_read::read_exr(b).unwrap(),
    );
    for (k, v) in &x.attributes {
        if k != "murk:sceneHash" {
            assert_eq!(Some(v), y.attributes.get(k), "header {k}");
        }
    }
}

/// A scene with what the fixtures lack: a raw grid, a VDB with an emission
/// grid, an exponential layer, distant lights both ways, a right-handed camera.
fn extra_scene(d: &Path) -> PathBuf {
    let shared = support::shared_dir();
    std::fs::copy(
        shared.join("fixtures/vdb/usd_densityAndHeat.vdb"),
        d.join("dh.vdb"),
    )
    .unwrap();
    let raw = repo().join("fixtures/grids/golden_smoke_32.raw");
    std::fs::copy(&raw, d.join("g.raw")).unwrap();
    std::fs::copy(raw.with_extension("raw.json"), d.join("g.raw.json")).unwrap();
    let p = d.join("extra.toml");
    std::fs::write(
        &p,
        r#"
[camera]
from = [30, 20, -40]
to = [0, 10, 10]
up = [0, 1, 0.2]
fov = 35
handedness = "right"
[film]
width = 40
height = 30
spp = 2
seed = 7
[integrator]
kind = "single"
step = 0.5
shadow_step = 1.5
shadow_cache = false
[background]
radiance = [0.01, 0.02, 0.03]
[[volume]]
kind = "grid"
name = "smoke"
density = { vdb = "dh.vdb", grid = "density" }
emission_grid = "heat"
sigma_a = [0.5, 0.4, 0.3]
sigma_s = [1, 1.5, 2]
le = [3, 1, 0.2]
density_scale = 2.5
phase = { kind = "schlick", g = -0.2 }
transform = { translate = [0, 2, 0], rotate = [10, 20, 30], scale = [1, 1.5, 1] }
[[volume]]
kind = "grid"
density = { raw = "g.raw", dims = [32, 32, 32], min = [-10, 0, -10], max = [10, 20, 10] }
sigma_s = [0.3, 0.3, 0.3]
phase = { kind = "mie_hazy" }
[[volume]]
kind = "exponential"
min = [-30, -1, -30]
max = [30, 5, 30]
a = 0.5
b = 0.8
up = [0, 1, 0.1]
sigma_a = [0.01, 0.01, 0.01]
sigma_s = [0.05, 0.05, 0.05]
[[light]]
kind = "distant"
name = "key light"
direction = [0.3, -1, 0.2]
L = [2, 2, 2]
scale = 1.5
[[light]]
kind = "distant"
name = "bounce"
group = "fill"
from = [0, 0, 0]
to = [-1, -1, 1]
L = [0.5, 0.2, 0.1]
[[light]]
kind = "spot"
group = "fill"
from = [10, 30, -5]
to = [0, 5, 5]
intensity = [900, 800, 700]
coneangle = 25
conedelta = 7
scale = 0.75
"#,
    )
    .unwrap();
    p
}

/// Scenes for conv's cameras and fire's emission models: orthographic
/// (both half-extents, stretched; ymag alone), exposure, clipping, both
/// handednesses; blackbody from a grid (with and without an intensity
/// grid, the density as one) and at a constant temperature with every key,
/// grid emission of a temperature grid (which the fire rule alone would
/// make a blackbody).
fn camera_and_fire_scenes(d: &Path) -> Vec<PathBuf> {
    std::fs::copy(repo().join("fixtures/vdb/explosion.vdb"), d.join("x.vdb")).unwrap();
    let cameras = [
        (
            "ortho_stretched",
            r#"handedness = "left"
projection = "orthographic"
xmag = 1.2
ymag = 0.5
exposure = -1.5
clip = [1.5, 4.0]"#,
        ),
        (
            "ortho_ymag",
            r#"projection = "orthographic"
ymag = 0.9
clip = [3.0, 3.4]"#,
        ),
        ("persp_clip", "fov = 30\nexposure = 2.25\nclip = [2.5, 3.5]"),
    ];
    let volumes = r#"
[[volume]]
kind = "grid"
density = { vdb = "x.vdb", grid = "density" }
sigma_a = [1, 1, 1]
sigma_s = [1, 1, 1]
emission = { kind = "blackbody", grid = "temperature" }
[[volume]]
kind = "homogeneous"
min = [-0.3, -0.3, -0.3]
max = [0.3, 0.3, 0.3]
transform = { translate = [0.5, 0.2, 0] }
sigma_a = [0.5, 0.5, 0.5]
emission = { kind = "blackbody", temperature = 1800, scale = 0.5, offset = 100, cutoff = 600, intensity = 0.000001, normalize = false }
[[volume]]
kind = "grid"
density = { vdb = "x.vdb", grid = "density" }
density_scale = 0.5
sigma_a = [0.2, 0.2, 0.2]
le = [2, 1, 0.5]
emission = { kind = "grid", grid = "temperature" }
transform = { translate = [-0.4, 0, 0.2] }
[[volume]]
kind = "grid"
density = { vdb = "x.vdb", grid = "density" }
emission = { kind = "blackbody", grid = "temperature", intensity_grid = "density", intensity = 2 }
transform = { translate = [0, -0.5, 0] }
[[light]]
kind = "point"
position = [1, 2, -2]
intensity = [5, 5, 5]
"#;
    cameras
        .iter()
        .map(|(name, cam)| {
            let p = d.join(format!("{name}.toml"));
            let text = format!(
                "[camera]\nfrom = [0.3, 0.4, -3]\nto = [0, 0, 0]\n{cam}\n[film]\nwidth = 40\nheight = 30\nspp = 1\nseed = 3\n[integrator]\nkind = \"single\"\nstep = 0.05\nshadow_cache = false\n{volumes}"
            );
            std::fs::write(&p, text).unwrap();
            p
        })
        .collect()
}

/// volpath under environment lights: a rotated, scaled lat-long map (the
/// DomeLight's texture) and a constant one, with max_depth and MCRT keys.
fn environment_scenes(d: &Path) -> Vec<PathBuf> {
    use exr::prelude::write_rgb_file;
    let map = d.join("sky.exr");
    write_rgb_file(&map, 16, 8, |x, y| {
        (
            1.0 + x as f32 * 0.25,
            0.5 + y as f32 * 0.3,
            2.0 - y as f32 * 0.2,
        )
    })
    .unwrap();
    let lights = [
        (
            "env_map",
            "map = \"sky.exr\"\nrotate = [20, -35, 10]\nscale = 0.7",
        ),
        ("env_const", "radiance = [0.3, 0.5, 0.9]"),
    ];
    // The constant one with the other sampler, which must round-trip too.
    let sampler = |name: &str| {
        if name == "env_const" {
            "sampler = \"independent\"\n"
        } else {
            ""
        }
    };
    lights
        .iter()
        .map(|(name, l)| {
            let p = d.join(format!("{name}.toml"));
            let text = format!(
                "[camera]\nfrom = [0.3, 0.4, -3]\nto = [0, 0, 0]\n[film]\nwidth = 24\nheight = 16\nspp = 1\nseed = 5\n{}[integrator]\nkind = \"volpath\"\nmax_depth = 7\nsubsurface = \"mcrt\"\nstep = 0.05\nshadow_cache = false\n[[volume]]\nkind = \"homogeneous\"\nmin = [-0.5, -0.5, -0.5]\nmax = [0.5, 0.5, 0.5]\nsigma_a = [0.2, 0.3, 0.4]\nsigma_s = [2, 1.5, 1]\n[[light]]\nkind = \"environment\"\n{l}\n",
                sampler(name)
            );
            std::fs::write(&p, text).unwrap();
            p
        })
        .collect()
}

/// Copies of the fixture scenes (and the assets they name, so that their
/// `../vdb/…` paths resolve) under `d/fx`, each with the shadow cache off
/// but golden_smoke's: at 1 spp the cache's lattice is 90 % of a render,
/// and bit identity follows from the scene's values whichever way its
/// shadow rays are taken. golden_smoke keeps the default, so the cached
/// path round-trips too, and the others check `shadow_cache = false` does.
fn fixture_scenes(d: &Path) -> Vec<PathBuf> {
    let fx = d.join("fx");
    for sub in ["gltf", "grids", "meshes", "vdb", "scenes"] {
        std::fs::create_dir_all(fx.join(sub)).unwrap();
        for e in std::fs::read_dir(repo().join("fixtures").join(sub)).unwrap() {
            let p = e.unwrap().path();
            std::fs::copy(&p, fx.join(sub).join(p.file_name().unwrap())).unwrap();
        }
    }
    let mut scenes: Vec<PathBuf> = std::fs::read_dir(fx.join("scenes"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    scenes.sort();
    assert!(scenes.len() >= 10, "{scenes:?}");
    for p in &scenes {
        if p.file_stem().unwrap() == "golden_smoke" {
            continue;
        }
        let text = std::fs::read_to_string(p).unwrap();
        assert!(text.contains("\n[integrator]\n"), "{}", p.display());
        let text = text.replace("\n[integrator]\n", "\n[integrator]\nshadow_cache = false\n");
        std::fs::write(p, text).unwrap();
    }
    scenes
}

fn scene_files_round_trip_bit_for_bit() {
    let py = need(Peer::Usd);
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut scenes = fixture_scenes(d);
    scenes.push(extra_scene(d));
    scenes.extend(camera_and_fire_scenes(d));
    scenes.extend(environment_scenes(d));
    // The fixture scenes name `../vdb/` and `../meshes/`: widen the root.
    let fixtures = d.join("fx");
    let mut stages = Vec::new();
    for scene in &scenes {
        let name = scene.file_stem().unwrap().to_str().unwrap();
        let usda = d.join(format!("{name}.usda"));
        convert(&[s(scene), s(&usda), "--asset-root", s(&fixtures)]);
        let (a, b) = (
            d.join(format!("{name}.a.exr")),
            d.join(format!("{name}.b.exr")),
        );
        // The .usda in the temp folder names the fixtures' grids and meshes.
        // Light groups: the lights' names and groups survive the round trip.
        for (input, o) in [(scene, &a), (&usda, &b)] {
            let (code, _, err) = murk(&[
                "render",
                s(input),
                "-o",
                s(o),
                "--spp",
                "1",
                "--light-groups",
                "--asset-root",
                s(&fixtures),
            ]);
            assert_eq!(code, 0, "{name}: {err}");
        }
        assert_same_pixels(&a, &b);
        if name == "extra" {
            let text = std::fs::read_to_string(&usda).unwrap();
            assert!(text.contains("def Volume \"smoke\""), "{text}");
            assert!(text.contains("def DistantLight \"key_light\""), "{text}");
            let layers = murk::output::exr_read::read_exr(&b).unwrap();
            for c in ["single_scatter.fill.R", "single_scatter.key light.R"] {
                assert!(
                    layers.channel(c).is_some(),
                    "{c} in {:?}",
                    layers.channels.iter().map(|c| &c.0).collect::<Vec<_>>()
                );
            }
        }
        stages.push(usda);
    }
    // usd-core opens every one: no validation error, every asset resolved.
    for (usda, v) in stages.iter().zip(support::usd::check_all(&py, &stages)) {
        let name = usda.file_stem().unwrap().to_str().unwrap();
        assert!(errors(&v).is_empty(), "{name}: {:?}", errors(&v));
        assert!(
            v["unresolved"].as_array().unwrap().is_empty(),
            "{name}: {}",
            v["unresolved"]
        );
        if name == "ortho_stretched" {
            // usd-core's camera: 20 × the half-extents, the clip, the stops.
            let c = &v["cameras"][0];
            assert_eq!(c["projection"], "orthographic");
            assert!(close(&c["horizontal_aperture"], &json!(24.0), 1e-5), "{c}");
            assert!(close(&c["vertical_aperture"], &json!(10.0), 1e-5), "{c}");
            assert_eq!(c["clipping_range"], json!([1.5, 4.0]));
            assert_eq!(c["exposure"], json!(-1.5));
        }
        let cache = &v["attributes"]["/Render/Settings.murk:shadow_cache"];
        assert_eq!(*cache, json!(name == "golden_smoke"), "{name}");
    }
}

fn usd_core_reads_back_the_written_scene() {
    let py = need(Peer::Usd);
    let dir = tempfile::tempdir().unwrap();
    let scene = extra_scene(dir.path());
    let usda = dir.path().join("out").join("extra.usda");
    std::fs::create_dir(usda.parent().unwrap()).unwrap();
    convert(&[s(&scene), s(&usda)]);
    let v = check(&py, &usda, None);
    let at = |k: &str| v["attributes"][k].clone();
    assert_eq!(
        at("/World/Volumes/smoke.murk:sigma_a"),
        json!([0.5, 0.4000000059604645, 0.30000001192092896])
    );
    assert_eq!(at("/World/Volumes/smoke.murk:density_scale"), json!(2.5));
    assert_eq!(at("/World/Volumes/smoke.murk:phase"), json!("schlick"));
    assert_eq!(
        at("/World/Volumes/volume1.murk:density:raw"),
        json!("../g.raw")
    );
    assert_eq!(at("/World/Volumes/volume2.murk:kind"), json!("exponential"));
    // Light names and groups: prim names (made identifiers), the rest as murk:light:*.
    assert_eq!(
        at("/World/Lights/key_light.murk:light:name"),
        json!("key light")
    );
    assert_eq!(at("/World/Lights/bounce.murk:light:group"), json!("fill"));
    assert_eq!(at("/World/Lights/light2.murk:light:group"), json!("fill"));
    assert_eq!(at("/Render/Settings.resolution"), json!([40, 30]));
    assert_eq!(at("/Render/Settings.murk:shadow_cache"), json!(false));
    assert_eq!(at("/Render/Settings.murk:sampler"), json!("stratified"));
    let fields = v["volumes"][0]["fields"].as_array().unwrap();
    let names: Vec<(&str, &str)> = fields
        .iter()
        .map(|f| {
            (
                f["binding"].as_str().unwrap(),
                f["field_name"].as_str().unwrap(),
            )
        })
        .collect();
    assert_eq!(names, [("density", "density"), ("heat", "heat")]);
    for f in fields {
        assert_eq!(f["file_path"], "../dh.vdb");
        assert!(f["resolved"].as_str().unwrap().ends_with("dh.vdb"));
    }
    // Pixar's composed camera: at `from`, looking down −Z at `to`, +X to the
    // image's right = cross(forward, up) (right-handed).
    let cam = &v["cameras"][0];
    let w: Vec<f64> = cam["world"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let col = |c: usize| glam::DVec3::new(w[c], w[4 + c], w[8 + c]);
    assert!((col(3) - glam::DVec3::new(30.0, 20.0, -40.0)).length() < 1e-5);
    let fwd = (glam::DVec3::new(0.0, 10.0, 10.0) - col(3)).normalize();
    assert!((-col(2) - fwd).length() < 1e-6, "{:?} vs {fwd:?}", -col(2));
    assert!((col(0) - fwd.cross(col(1))).length() < 1e-6);
    let fov = 2.0
        * (cam["vertical_aperture"].as_f64().unwrap()
            / (2.0 * cam["focal_length"].as_f64().unwrap()))
        .atan();
    assert!(
        (fov.to_degrees() - 35.0).abs() < 1e-4,
        "{}",
        fov.to_degrees()
    );
    // Lights shine down their −Z.
    let sun = &v["lights"][0];
    let w: Vec<f64> = sun["world"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let z = -glam::DVec3::new(w[2], w[6], w[10]);
    assert!(
        (z - glam::DVec3::new(0.3, -1.0, 0.2).normalize()).length() < 1e-6,
        "{z:?}"
    );
    assert_eq!(sun["normalize"], true);
}

fn a_usd_core_stage_and_its_scene_file_render_alike() {
    let dir = support::usd::stages();
    let out = tempfile::tempdir().unwrap();
    let d = out.path();
    // The stage's values in scene-file form: the camera's fov from its 24-unit
    // vertical aperture and 50-unit lens; the sphere light's I = L·π r²; the
    // normalized distant light's E = L, travelling down (rotateX −90°).
    let fov = 2.0 * (24.0f64 / 100.0).atan().to_degrees();
    let i = 40.0 * std::f64::consts::PI * 0.25;
    let toml = format!(
        r#"
[camera]
from = [0, 0.5, 6]
to = [0, 0.5, 5]
fov = {fov}
handedness = "right"
[film]
width = 36
height = 24
spp = 16
[integrator]
kind = "single"
step = 0.05
[[volume]]
kind = "homogeneous"
min = [-1.5, -1, -1]
max = [1.5, 1, 1]
transform = {{ translate = [0, 0.5, 0] }}
sigma_a = [0.2, 0.3, 0.4]
sigma_s = [0.8, 0.6, 0.4]
phase = {{ kind = "hg", g = 0.4 }}
[[light]]
kind = "point"
position = [2, 3, 2]
intensity = [{i}, {i}, {i}]
[[light]]
kind = "distant"
direction = [0, -1, 0]
L = [0.5, 0.5, 0.5]
"#
    );
    let scene = d.join("equiv.toml");
    std::fs::write(&scene, toml).unwrap();
    let (a, b) = (d.join("a.exr"), d.join("b.exr"));
    for (input, o) in [
        (scene.as_path(), &a),
        (dir.join("equiv.usdc").as_path(), &b),
    ] {
        let (code, _, err) = murk(&["render", s(input), "-o", s(o)]);
        assert_eq!(code, 0, "{err}");
    }
    // The same seed and nearly the same rays: well within the noise of 16 spp.
    let (code, out, _) = murk(&[
        "diff",
        s(&a),
        s(&b),
        "--fail",
        "0.02",
        "--fail-percent",
        "1",
        "--json",
    ]);
    assert_eq!(code, 0, "{out}");
    let img = murk::output::exr_read::read_exr(&a).unwrap();
    assert!(
        img.channel("single_scatter.G")
            .unwrap()
            .iter()
            .any(|v| *v > 0.01),
        "lit"
    );
}
