//! Reading USD prims: unsupported prims warn once each (bad stages are
//! `robustness_usd.rs`); dome lights, clipping
//! ranges, `fieldIndex`, the subsurface scale's stage unit and fire fields
//! map as the scene file's equivalents. Composition is `usd_read.rs`.

use std::path::Path;

use crate::support::usd::{blob_dir, by_path, info, write, VOLUME};
use crate::support::{need, run_murk as murk, s, trial, Peer, Test};
use serde_json::Value;

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(unsupported_prims_warn_once_each_and_render_the_rest),
        trial!(dome_lights_become_environment_lights),
        trial!(an_authored_clipping_range_clips_camera_rays),
        trial!(field_index_picks_among_grids_of_one_name, PyOpenVdb),
        trial!(subsurface_scale_defaults_to_the_stage_unit_in_mm),
        trial!(fire_fields_render_as_the_scene_files_emission),
    ]
}

fn unsupported_prims_warn_once_each_and_render_the_rest() {
    let dir = blob_dir();
    let d = dir.path();
    let text = format!(
        "#usda 1.0\n(\n    upAxis = \"Z\"\n)\ndef Xform \"W\" {{\n  def Cube \"C\" {{}}\n  def PortalLight \"R\" {{}}\n  def PluginLight \"D\" {{}}\n  def Sphere \"Guide\" {{ uniform token purpose = \"guide\" }}\n}}\n{}",
        VOLUME.replace("FIELD", "")
    );
    let p = write(d, "warn.usda", &text);
    let render = |stage: &Path, o: &Path| {
        let (code, _, err) = murk(&[
            "render",
            s(stage),
            "-o",
            s(o),
            "--spp",
            "1",
            "--crop",
            "0.45,0.55,0.45,0.55",
        ]);
        assert_eq!(code, 0, "{err}");
        err
    };
    let o = d.join("w.exr");
    let err = render(&p, &o);
    let warnings: Vec<&str> = err
        .lines()
        .filter(|l| l.starts_with("murk: warning:"))
        .collect();
    assert_eq!(warnings.len(), 3, "{err}");
    // (RectLight and CylinderLight are area lights now: other lights stand in.)
    for prim in ["/W/C: Cube", "/W/R: PortalLight", "/W/D: PluginLight"] {
        assert!(
            warnings
                .iter()
                .any(|w| w.contains(prim) && w.contains("warn.usda")),
            "{prim}: {err}"
        );
    }
    // The volume alone, unlit and not emitting: the direct render's opacity
    // preview (Le = σa), framed as usdview's front view of a Z-up stage.
    // The prims it skips change nothing: the stage of the volume alone
    // renders the same pixels, bit for bit.
    let img = murk::output::exr_read::read_exr(&o).unwrap();
    let r = img.channel("R").unwrap();
    assert!(r.iter().any(|v| *v > 0.01), "the preview shows the smoke");
    let alone = write(
        d,
        "alone.usda",
        &format!(
            "#usda 1.0\n(\n    upAxis = \"Z\"\n)\n{}",
            VOLUME.replace("FIELD", "")
        ),
    );
    let o2 = d.join("alone.exr");
    render(&alone, &o2);
    crate::support::assert_same_channels(&o, &o2);
}

fn dome_lights_become_environment_lights() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    exr::prelude::write_rgb_file(d.join("sky.exr"), 8, 4, |x, _| (x as f32, 1.0, 2.0)).unwrap();
    let text = "#usda 1.0\n(\n    upAxis = \"Z\"\n)\ndef Xform \"W\" {\n  def DomeLight \"Sky\" {\n    asset inputs:texture:file = @sky.exr@\n    float inputs:intensity = 2\n    float inputs:exposure = 1\n    color3f inputs:color = (1, 0.5, 0.25)\n    float xformOp:rotateY = 90\n    uniform token[] xformOpOrder = [\"xformOp:rotateY\"]\n  }\n  def DomeLight_1 \"Flat\" {\n    color3f inputs:color = (0.2, 0.3, 0.4)\n    uniform token poleAxis = \"scene\"\n  }\n  def Volume \"V\" {\n    custom token murk:kind = \"homogeneous\"\n    custom float3 murk:min = (-1, -1, -1)\n    custom float3 murk:max = (1, 1, 1)\n    custom color3f murk:sigma_a = (0, 0, 0)\n    custom color3f murk:sigma_s = (1, 1, 1)\n  }\n}\ndef RenderSettings \"RS\" {\n  custom token murk:integrator = \"volpath\"\n  uniform int2 resolution = (16, 8)\n}\n";
    let p = write(d, "dome.usda", text);
    let (code, out, err) = murk(&["info", s(&p), "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    let sky = &by_path(&v, "lights", "/W/Sky")["light"];
    assert_eq!(sky["kind"], "environment", "{sky}");
    // L = intensity · 2^exposure; the tint goes on the texels.
    assert_eq!(sky["scale"], 4.0);
    assert!(sky["map"].as_str().unwrap().ends_with("sky.exr"), "{sky}");
    let r: Vec<f64> = serde_json::from_value(sky["rotate"].clone()).unwrap();
    assert!(
        (r[0]).abs() < 1e-4 && (r[1] - 90.0).abs() < 1e-4 && r[2].abs() < 1e-4,
        "{r:?}"
    );
    // Z-up stage, poleAxis "scene": the pole turns onto +Z (+90° about X).
    let flat = &by_path(&v, "lights", "/W/Flat")["light"];
    let r: Vec<f64> = serde_json::from_value(flat["rotate"].clone()).unwrap();
    assert!(
        (r[0] - 90.0).abs() < 1e-4 && r[1].abs() < 1e-4 && r[2].abs() < 1e-4,
        "{r:?}"
    );
    let rad: Vec<f64> = serde_json::from_value(flat["radiance"].clone()).unwrap();
    assert!((rad[2] - 0.4).abs() < 1e-6, "{rad:?}");
    // It renders under volpath (the map is read, tinted and sampled).
    let o = d.join("dome.exr");
    let (code, _, err) = murk(&["render", s(&p), "-o", s(&o), "--spp", "16"]);
    assert_eq!(code, 0, "{err}");
    // A furnace in G and B: the map's G and B are constant (1 and 2), so
    // tinted and scaled the sky is 4·(0.5, 0.25)·(1, 2) = 2 in both, and
    // with the flat dome the whole environment is G = 2.3, B = 2.4 in
    // every direction. A ray that misses the box sees exactly that; one
    // through it (σs = 1, σa = 0, not the default 1: albedo 1, and the box too small for
    // max_depth to matter) returns it in expectation.
    let img = murk::output::exr_read::read_exr(&o).unwrap();
    let alpha = img.channel("A").unwrap();
    for (ch, want) in [("G", 2.3f32), ("B", 2.4)] {
        let v = img.channel(ch).unwrap();
        let (mut sum, mut n) = (0.0f64, 0);
        for (x, a) in v.iter().zip(alpha) {
            if *a == 0.0 {
                assert!((x - want).abs() < 1e-5, "{ch}: background {x}, want {want}");
            } else {
                sum += *x as f64;
                n += 1;
            }
        }
        let mean = sum / n as f64;
        eprintln!("dome {ch}: {n} pixels through the box, mean {mean:.5} (want {want})");
        assert!(n >= 16, "{n} pixels see the box");
        assert!(
            (mean / want as f64 - 1.0).abs() < 0.05,
            "{ch}: mean {mean}, want {want}"
        );
    }
    // Other parameterisations are refused, naming the attribute.
    let bad = write(
        d,
        "bad.usda",
        &text.replace(
            "float inputs:intensity = 2",
            "token inputs:texture:format = \"mirroredBall\"",
        ),
    );
    let (code, _, err) = murk(&["render", s(&bad), "-o", s(&o)]);
    assert!(
        code == 2 && err.contains("inputs:texture:format") && err.contains("bad.usda"),
        "{err}"
    );
}

fn an_authored_clipping_range_clips_camera_rays() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // An emitting, absorbing unit-σ box seen head on from z = 5, an unlit
    // quad behind it at z = −3: the centre pixel shows Le·(1 − e^(−σt·L))/σt
    // over the length L between the clipping planes, and Z is the quad's
    // planar depth 8 in every pixel that sees it (inf when it is clipped).
    let stage = |clip: &str, projection: &str| {
        format!(
            r#"#usda 1.0
def Camera "Cam" {{
    {clip}
    {projection}
    double3 xformOp:translate = (0, 0, 5)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}}
def Volume "Box" {{
    custom token murk:kind = "homogeneous"
    custom float3 murk:min = (-1, -1, -1)
    custom float3 murk:max = (1, 1, 1)
    custom color3f murk:le = (1, 1, 1)
}}
def Mesh "Back" {{
    point3f[] points = [(-3, -3, -3), (3, -3, -3), (3, 3, -3), (-3, 3, -3)]
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
}}
def Scope "Render" {{
    def RenderSettings "Settings" {{
        uniform int2 resolution = (9, 9)
        custom int murk:spp = 8
        custom float murk:step = 0.01
        custom token murk:integrator = "emission"
    }}
}}
"#
        )
    };
    for projection in ["", "token projection = \"orthographic\""] {
        for (clip, length, quad) in [
            ("", 2.0f32, true),
            ("float2 clippingRange = (5, 100)", 1.0, true),
            ("float2 clippingRange = (0.1, 4.5)", 0.5, false),
            ("float2 clippingRange = (4.5, 5.25)", 0.75, false),
            ("float2 clippingRange = (5.5, 8.5)", 0.5, true),
        ] {
            let p = write(d, "clip.usda", &stage(clip, projection));
            let o = d.join("clip.exr");
            let (code, _, err) = murk(&["render", s(&p), "-o", s(&o)]);
            assert_eq!(code, 0, "{err}");
            let img = murk::output::exr_read::read_exr(&o).unwrap();
            let got = img.channel("R").unwrap()[4 * 9 + 4];
            let want = 1.0 - (-length).exp();
            let at = format!("{projection:?} {clip:?}");
            assert!((got - want).abs() < 0.01 * want, "{at}: {got} vs {want}");
            for (i, z) in img.channel("Z").unwrap().iter().enumerate() {
                if quad {
                    assert!((z - 8.0).abs() < 1e-4, "{at}: pixel {i}: Z {z}");
                } else {
                    assert_eq!(*z, f32::INFINITY, "{at}: pixel {i}");
                }
            }
        }
    }
}

fn field_index_picks_among_grids_of_one_name() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // OpenVDB writes two grids both named "density" (stored "density\x1e0",
    // "density\x1e1"): a small cube and a larger one.
    let st = std::process::Command::new(need(Peer::PyOpenVdb))
        .arg("-c")
        .arg(
            "import sys, pyopenvdb as vdb\n\
             gs = []\n\
             for n in (3, 9):\n\
             \x20   g = vdb.FloatGrid(); g.name = 'density'; g.fill((0, 0, 0), (n, n, n), 1.0, True); gs.append(g)\n\
             vdb.write(sys.argv[1], grids=gs)\n",
        )
        .arg(d.join("dup.vdb"))
        .status()
        .unwrap();
    assert!(st.success());
    let mut transmittance = Vec::new();
    for index in ["0", "1", "2"] {
        let field = format!("token fieldName = \"density\"\n int fieldIndex = {index}");
        let text = format!(
            "#usda 1.0\n{}",
            VOLUME.replace("smoke_blob", "dup").replace("FIELD", &field)
        );
        let p = write(d, "dup.usda", &text);
        let o = d.join(format!("dup{index}.exr"));
        let (code, _, err) = murk(&[
            "render",
            s(&p),
            "-o",
            s(&o),
            "--spp",
            "1",
            "--crop",
            "0.3,0.7,0.3,0.7",
        ]);
        if index == "2" {
            assert_eq!(code, 2, "{err}");
            assert!(
                err.contains("fieldIndex 2") && err.contains("/V/density.filePath"),
                "{err}"
            );
            continue;
        }
        assert_eq!(code, 0, "{err}");
        let img = murk::output::exr_read::read_exr(&o).unwrap();
        transmittance.push(img.channel("transmittance.R").unwrap().to_vec());
    }
    // Two different grids (the framing camera holds each one's box).
    let covered = |t: &[f32]| t.iter().filter(|v| **v < 0.99).count();
    assert!(covered(&transmittance[0]) > 0 && covered(&transmittance[1]) > 0);
    assert_ne!(transmittance[0], transmittance[1]);
}

fn subsurface_scale_defaults_to_the_stage_unit_in_mm() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let stage = |mpu: &str, scale: &str| {
        format!(
            r#"#usda 1.0
(
    metersPerUnit = {mpu}
)
def Camera "Cam" {{
    double3 xformOp:translate = (0, 0, 3)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}}
def Mesh "Quad" (
    prepend apiSchemas = ["MaterialBindingAPI"]
) {{
    point3f[] points = [(-0.5, -0.5, 0), (0.5, -0.5, 0), (0.5, 0.5, 0), (-0.5, 0.5, 0)]
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    rel material:binding = </Looks/Skin>
}}
def Scope "Looks" {{
    def Material "Skin" {{
        custom string murk:subsurface:preset = "Skin1"
        {scale}
    }}
}}
def SphereLight "Key" {{
    float inputs:intensity = 50
    double3 xformOp:translate = (1, 1, 2)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}}
def Scope "Render" {{
    def RenderSettings "Settings" {{
        uniform int2 resolution = (8, 8)
        custom int murk:spp = 1
        custom float murk:min_sample_distance = 0.05
    }}
}}
"#
        )
    };
    let mut out = Vec::new();
    for (name, mpu, scale) in [
        ("cm", "0.01", ""),
        ("explicit", "1", "custom float murk:subsurface:scale = 10"),
        ("m", "1", ""),
    ] {
        let p = write(d, &format!("{name}.usda"), &stage(mpu, scale));
        let o = d.join(format!("{name}.exr"));
        let (code, _, err) = murk(&["render", s(&p), "-o", s(&o)]);
        assert_eq!(code, 0, "{name}: {err}");
        out.push(
            murk::output::exr_read::read_exr(&o)
                .unwrap()
                .channel("Mo.G")
                .unwrap()
                .to_vec(),
        );
    }
    assert_eq!(
        out[0], out[1],
        "a centimetre stage scales mm⁻¹ coefficients by 10"
    );
    assert_ne!(out[0], out[2], "a metre stage by 1000");
}

fn fire_fields_render_as_the_scene_files_emission() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    std::fs::copy(repo.join("fixtures/vdb/explosion.vdb"), d.join("x.vdb")).unwrap();
    // One camera for both (the murk:camera hint keeps the LookAt exact), the
    // explosion's fields bound by name.
    let stage = |fields: &[&str], attrs: &str| {
        let rels: String = fields
            .iter()
            .map(|f| format!("    custom rel field:{f} = </Fire/{f}>\n"))
            .collect();
        let assets: String = fields
            .iter()
            .map(|f| {
                format!(
                    "    def OpenVDBAsset \"{f}\" {{\n        asset filePath = @./x.vdb@\n        token fieldName = \"{f}\"\n    }}\n"
                )
            })
            .collect();
        format!(
            r#"#usda 1.0
def Camera "Cam" {{
    float focalLength = 50
    float horizontalAperture = 36.397023
    float verticalAperture = 36.397023
    custom float3 murk:camera:from = (0, 0, 3.5)
    custom float murk:camera:fov = 40
    custom float3 murk:camera:to = (0, 0, 0)
    custom float3 murk:camera:up = (0, 1, 0)
    double3 xformOp:translate = (0, 0, 3.5)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}}
def Volume "Fire" {{
{rels}    {attrs}
{assets}}}
def Scope "Render" {{
    def RenderSettings "Settings" {{
        uniform int2 resolution = (24, 24)
        custom int murk:spp = 2
        custom int64 murk:seed = 5
        custom token murk:integrator = "emission"
        custom float murk:step = 0.05
    }}
}}
"#
        )
    };
    let scene = |volume: &str| {
        format!(
            r#"
[camera]
from = [0, 0, 3.5]
to = [0, 0, 0]
fov = 40
[film]
width = 24
height = 24
spp = 2
seed = 5
[integrator]
kind = "emission"
step = 0.05
[[volume]]
kind = "grid"
density = {{ vdb = "x.vdb", grid = "density" }}
sigma_a = [1, 1, 1]
{volume}
"#
        )
    };
    let cases = [
        // The fire rule: temperature → blackbody, flame its intensity grid.
        (
            vec!["density", "flame", "temperature", "vel"],
            "custom float murk:emission:intensity = 6",
            r#"emission = { kind = "blackbody", grid = "temperature", intensity_grid = "flame", intensity = 6 }"#,
        ),
        // murk:emission:* over the rule's keys; "" unbinds the flame.
        (
            vec!["density", "flame", "temperature"],
            "custom float murk:emission:cutoff = 900\n    custom float murk:emission:intensity = 0.00001\n    custom token murk:emission:intensity_grid = \"\"\n    custom bool murk:emission:normalize = 0",
            r#"emission = { kind = "blackbody", grid = "temperature", cutoff = 900, intensity = 0.00001, normalize = false }"#,
        ),
        // flame without a temperature: Le × flame, Le 1 by default.
        (
            vec!["density", "flame"],
            "",
            "emission = { kind = \"grid\", grid = \"flame\" }\nle = [1, 1, 1]",
        ),
    ];
    for (i, (fields, attrs, volume)) in cases.iter().enumerate() {
        let usda = write(d, &format!("fire{i}.usda"), &stage(fields, attrs));
        let toml = write(d, &format!("fire{i}.toml"), &scene(volume));
        let mut pixels = Vec::new();
        for input in [&usda, &toml] {
            let o = d.join(format!("fire{i}.exr"));
            let (code, _, err) = murk(&["render", s(input), "-o", s(&o)]);
            assert_eq!(code, 0, "case {i}: {err}");
            let img = murk::output::exr_read::read_exr(&o).unwrap();
            let r = img.channel("emission.R").unwrap().to_vec();
            assert!(r.iter().any(|v| *v > 0.0), "case {i}: it glows");
            pixels.push(img.channels);
        }
        assert!(
            pixels[0] == pixels[1],
            "case {i}: the stage and the scene file differ"
        );
    }
    // murk info names each field's part.
    let i = info(&d.join("fire0.usda"), None);
    let v = &i["volumes"][0];
    let role = |b: &str| {
        v["fields"]
            .as_array()
            .unwrap()
            .iter()
            .find(|f| f["binding"] == b)
            .unwrap()["role"]
            .clone()
    };
    assert_eq!(
        [
            role("density"),
            role("temperature"),
            role("flame"),
            role("vel")
        ],
        // field:vel is motion blur's velocity grid.
        ["density", "temperature", "intensity", "velocity"]
    );
    assert_eq!(v["murk"]["emission"]["kind"], "blackbody");
    // One-line errors that say what to do: le with a blackbody, a key that
    // names a field the Volume does not bind.
    for (attr, at, says) in [
        (
            "custom color3f murk:le = (1, 1, 1)",
            "/Fire.murk:le",
            "murk:emission:kind = \"grid\"",
        ),
        (
            "custom token murk:emission:intensity_grid = \"heat\"",
            "/Fire.murk:emission:intensity_grid",
            "field:heat",
        ),
    ] {
        let p = write(d, "bad.usda", &stage(&["density", "temperature"], attr));
        let (code, _, err) = murk(&["render", s(&p), "-o", s(&d.join("bad.exr"))]);
        assert_eq!(code, 2, "{err}");
        assert!(err.contains(at) && err.contains(says), "{err}");
    }
}
