//! Reading USD: stages Pixar's usd-core writes (.usda, .usdc, .usdz, and a
//! shot with a sublayer, a reference, a payload, a variant and a
//! time-sampled VDB sequence) read by murk as usd-core composes them;
//! openusd 0.6's text-layer gap gives its clear error; bad stages are one
//! line naming the layer and the prim, exit 2.

use std::f64::consts::PI;
use std::path::Path;

use crate::support::usd::{close, info, stages};
use crate::support::{need, run_murk as murk, s, trial, Peer, Test};
use serde_json::Value;

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(stages_read_as_usd_core_composes_them, Shared, Usd),
        trial!(lights_convert_to_radiometric_units, Shared, Usd),
        trial!(time_sampled_file_paths_follow_the_frame, Shared, Usd),
        trial!(
            text_layers_with_asset_time_samples_render_as_their_binary_copies,
            Shared,
            Usd
        ),
        trial!(usdz_packages_render_their_packed_vdb, Shared, Usd),
        trial!(bad_stages_are_one_line_errors_naming_layer_and_prim),
        trial!(unsupported_prims_warn_once_each_and_render_the_rest),
        trial!(dome_lights_become_environment_lights),
        trial!(an_authored_clipping_range_clips_camera_rays),
        trial!(field_index_picks_among_grids_of_one_name, PyOpenVdb),
        trial!(subsurface_scale_defaults_to_the_stage_unit_in_mm),
        trial!(fire_fields_render_as_the_scene_files_emission),
    ]
}

/// murk's list entry of `kind` with path `p`.
fn by_path<'a>(murk: &'a Value, kind: &str, p: &str) -> &'a Value {
    murk[kind]
        .as_array()
        .unwrap()
        .iter()
        .find(|x| x["path"] == p)
        .unwrap_or_else(|| panic!("murk reports no {kind} at {p}: {murk:#}"))
}

fn resolved(p: &str) -> String {
    if p.contains('[') {
        p.to_string()
    } else {
        std::fs::canonicalize(p).unwrap().display().to_string()
    }
}

fn compare(name: &str, want: &Value, got: &Value) {
    let ctx = |what: &str| format!("{name}: {what}");
    for k in [
        "up_axis",
        "meters_per_unit",
        "start_time_code",
        "end_time_code",
    ] {
        assert!(
            close(&want[k], &got[k], 1e-12),
            "{}: {} vs {}",
            ctx(k),
            want[k],
            got[k]
        );
    }
    for kind in ["volumes", "meshes", "cameras", "lights"] {
        let (w, g) = (
            want[kind].as_array().unwrap(),
            got[kind].as_array().unwrap(),
        );
        assert_eq!(w.len(), g.len(), "{}", ctx(kind));
        for e in w {
            let p = e["path"].as_str().unwrap();
            let m = by_path(got, kind, p);
            assert!(
                close(&e["world"], &m["world"], 1e-9),
                "{}: world {} vs {}",
                ctx(p),
                e["world"],
                m["world"]
            );
            match kind {
                "volumes" => {
                    for f in e["fields"].as_array().unwrap() {
                        let mf = m["fields"]
                            .as_array()
                            .unwrap()
                            .iter()
                            .find(|x| x["binding"] == f["binding"])
                            .unwrap_or_else(|| panic!("{}: field {}", ctx(p), f["binding"]));
                        assert_eq!(f["path"], mf["path"], "{}", ctx(p));
                        assert_eq!(f["field_name"], mf["field_name"], "{}", ctx(p));
                        assert_eq!(f["file_path"], mf["file"]["authored"], "{}", ctx(p));
                        let r = resolved(mf["file"]["resolved"].as_str().unwrap());
                        assert_eq!(f["resolved"].as_str().unwrap(), r, "{}", ctx(p));
                    }
                }
                "meshes" => {
                    for k in ["points", "triangles", "material"] {
                        assert_eq!(e[k], m[k], "{}: {k}", ctx(p));
                    }
                    let color = if e["diffuse_color"].is_null() {
                        &e["display_color"]
                    } else {
                        &e["diffuse_color"]
                    };
                    assert!(close(color, &m["diffuse_color"], 1e-7), "{}: color", ctx(p));
                }
                "cameras" => {
                    let l = &m["lens"];
                    for k in [
                        "focal_length",
                        "horizontal_aperture",
                        "vertical_aperture",
                        "clipping_range",
                        "projection",
                        "exposure",
                    ] {
                        assert!(
                            close(&e[k], &l[k], 1e-6),
                            "{}: {k} {} vs {}",
                            ctx(p),
                            e[k],
                            l[k]
                        );
                    }
                    // Exposure in stops: usd-core's ComputeLinearExposureScale.
                    let stops = m["exposure_stops"].as_f64().unwrap();
                    let want = e["linear_exposure_scale"].as_f64().unwrap();
                    assert!(
                        (stops.exp2() - want).abs() < 1e-5 * want,
                        "{}: 2^{stops} vs {want}",
                        ctx(p)
                    );
                }
                _ => {
                    for k in [
                        "type",
                        "intensity",
                        "exposure",
                        "color",
                        "normalize",
                        "radius",
                        "angle",
                        "cone_angle",
                        "cone_softness",
                    ] {
                        if !e[k].is_null() {
                            assert!(
                                close(&e[k], &m[k], 1e-7),
                                "{}: {k} {} vs {}",
                                ctx(p),
                                e[k],
                                m[k]
                            );
                        }
                    }
                }
            }
        }
    }
}

fn stages_read_as_usd_core_composes_them() {
    let dir = stages();
    let expected: Value =
        serde_json::from_slice(&std::fs::read(dir.join("expected.json")).unwrap()).unwrap();
    for (name, frame) in [
        ("basic.usda", None),
        ("basic.usdc", None),
        ("basic.usdz", None),
        ("shot.usdc", Some(1002.0)),
    ] {
        let got = info(&dir.join(name), frame);
        compare(name, &expected[name], &got);
    }
    // The shot's composition: the sublayer's light, the referenced mesh with
    // its variant's colour, the payload's volume.
    let shot = info(&dir.join("shot.usdc"), Some(1002.0));
    assert_eq!(
        shot["layers"].as_array().unwrap().len(),
        4,
        "{:#}",
        shot["layers"]
    );
    let tri = by_path(&shot, "meshes", "/World/Asset/Tri");
    assert!(close(
        &tri["diffuse_color"],
        &serde_json::json!([0.1, 0.1, 0.9]),
        1e-7
    ));
}

fn lights_convert_to_radiometric_units() {
    let dir = stages();
    let got = info(&dir.join("basic.usda"), None);
    let light = |p: &str| by_path(&got, "lights", p)["light"].clone();
    // SphereLight: a sphere area light of UsdLux's inputs (radiance
    // intensity·2^exposure·color), placed by its transform.
    let key = light("/World/Key");
    assert_eq!(key["kind"], "sphere", "{key}");
    assert!(
        close(&key["radius"], &serde_json::json!(0.25), 1e-7),
        "{key}"
    );
    assert!(close(&key["intensity"], &serde_json::json!(30.0), 1e-7));
    assert!(close(&key["exposure"], &serde_json::json!(1.0), 1e-7));
    assert!(close(
        &key["color"],
        &serde_json::json!([1.0, 0.9, 0.8]),
        1e-6
    ));
    let m = key["transform"]["matrix"].as_array().unwrap();
    let t: Vec<f64> = [3, 7, 11].iter().map(|&i| m[i].as_f64().unwrap()).collect();
    assert_eq!(t, [3.0, -4.0, 6.0], "{key}");
    // DistantLight: E = L·π sin²(angle/2), angle 0.53°.
    let sun = light("/World/Sun");
    let e = 2.0 * PI * (0.53f64.to_radians() / 2.0).sin().powi(2);
    assert!(
        close(&sun["L"], &serde_json::json!([e, e, e]), 1e-9),
        "{sun}"
    );
    // A ShapingAPI cone on a sphere of radius 0.1: a shaped sphere area
    // light, cone 30°, softness 0.2 (a treatAsPoint one would be a spot).
    let spot = light("/World/Spot");
    assert_eq!(spot["kind"], "sphere", "{spot}");
    assert!(close(&spot["cone_angle"], &serde_json::json!(30.0), 1e-6));
    assert!(close(&spot["cone_softness"], &serde_json::json!(0.2), 1e-6));
    assert!(
        close(&spot["radius"], &serde_json::json!(0.1), 1e-6),
        "{spot}"
    );
}

fn time_sampled_file_paths_follow_the_frame() {
    let dir = stages();
    let file = |frame: Option<f64>| {
        let i = info(&dir.join("shot.usdc"), frame);
        let f = &i["volumes"][0]["fields"][0]["file"];
        assert_eq!(f["time_sampled"], true);
        // Resolved against fx/fx.usdc, the layer that authored the samples.
        assert!(f["layer"].as_str().unwrap().ends_with("fx/fx.usdc"), "{f}");
        f["resolved"].as_str().unwrap().to_string()
    };
    assert!(
        file(None).ends_with("fx/cache/smoke.1001.vdb"),
        "start time code"
    );
    assert!(file(Some(1001.0)).ends_with("fx/cache/smoke.1001.vdb"));
    assert!(file(Some(1002.0)).ends_with("fx/cache/smoke.1002.vdb"));
    // Both frames render (small crops), to different images.
    let out = tempfile::tempdir().unwrap();
    let mut exrs = Vec::new();
    for f in ["1001", "1002"] {
        let o = out.path().join(format!("{f}.exr"));
        let (code, _, err) = murk(&[
            "render",
            s(&dir.join("shot.usdc")),
            "-o",
            s(&o),
            "--frame",
            f,
            "--spp",
            "1",
            "--crop",
            "0.4,0.6,0.4,0.6",
        ]);
        assert_eq!(code, 0, "{err}");
        exrs.push(o);
    }
    let (code, _, _) = murk(&["diff", s(&exrs[0]), s(&exrs[1]), "--layer", "transmittance"]);
    assert_eq!(code, 1, "frames 1001 and 1002 read different VDBs");
}

/// A payload written as text, its filePath time-sampled (openusd 0.6 did not
/// parse that; vendor/openusd/MURK-PATCHES.md), renders as its binary copy
/// pixel for pixel at each frame, each frame its own VDB.
fn text_layers_with_asset_time_samples_render_as_their_binary_copies() {
    let dir = stages();
    let out = tempfile::tempdir().unwrap();
    for frame in ["1001", "1002"] {
        let render = |stage: &str| {
            let o = out
                .path()
                .join(format!("{}_{frame}.exr", stage.replace('/', "_")));
            let (code, _, err) = murk(&[
                "render",
                s(&dir.join(stage)),
                "-o",
                s(&o),
                "--frame",
                frame,
                "--spp",
                "1",
                "--crop",
                "0.4,0.6,0.4,0.6",
            ]);
            assert_eq!(code, 0, "{stage} frame {frame}: {err}");
            murk::output::exr_read::read_exr(&o).unwrap()
        };
        let (text, binary) = (render("fx/fx.usda"), render("fx/fx.usdc"));
        assert!(text.channels == binary.channels, "frame {frame}");
        let tr = text.channel("transmittance.R").unwrap();
        assert!(
            tr.iter().any(|t| *t < 0.99),
            "frame {frame}: the smoke absorbs"
        );
        let i = info(&dir.join("shot_text.usda"), Some(frame.parse().unwrap()));
        let f = &i["volumes"][0]["fields"][0]["file"]["resolved"];
        assert!(
            f.as_str().unwrap().ends_with(&format!("smoke.{frame}.vdb")),
            "{f}"
        );
    }
}

/// A .usdz holds basic.usda with its VDB packed: it renders as the .usda
/// beside its loose file does, bit for bit.
fn usdz_packages_render_their_packed_vdb() {
    let dir = stages();
    let out = tempfile::tempdir().unwrap();
    let render = |stage: &str| {
        let o = out.path().join(format!("{stage}.exr"));
        let (code, _, err) = murk(&[
            "render",
            s(&dir.join(stage)),
            "-o",
            s(&o),
            "--spp",
            "1",
            "--crop",
            "0.45,0.55,0.45,0.55",
        ]);
        assert_eq!(code, 0, "{stage}: {err}");
        o
    };
    let (z, a) = (render("basic.usdz"), render("basic.usda"));
    crate::support::assert_same_channels(&z, &a);
    let img = murk::output::exr_read::read_exr(&z).unwrap();
    let tr = img.channel("transmittance.R").unwrap();
    assert!(tr.iter().any(|t| *t < 0.99), "the packed smoke absorbs");
}

fn write(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

const VOLUME: &str = r#"
def Volume "V" {
  custom rel field:density = </V/density>
  def OpenVDBAsset "density" { asset filePath = @./smoke_blob.vdb@ FIELD }
}
"#;

fn bad_stages_are_one_line_errors_naming_layer_and_prim() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    std::fs::copy(
        repo.join("fixtures/vdb/smoke_blob.vdb"),
        d.join("smoke_blob.vdb"),
    )
    .unwrap();
    let cases = [
        (
            "sub.usda",
            "#usda 1.0\n(\n    subLayers = [@missing_sub.usda@]\n)\n".to_string(),
            vec!["sub.usda", "missing_sub.usda"],
        ),
        (
            "ref.usda",
            "#usda 1.0\ndef Xform \"W\" {\n  def \"A\" ( prepend references = @./missing_asset.usda@ ) {}\n}\n".into(),
            vec!["ref.usda", "/W/A", "missing_asset.usda", "not found"],
        ),
        (
            "asset.usda",
            format!("#usda 1.0\n{}", VOLUME.replace("smoke_blob", "missing").replace("FIELD", "")),
            vec!["asset.usda", "/V/density.filePath", "missing.vdb", "not found"],
        ),
        (
            "grid.usda",
            format!("#usda 1.0\n{}", VOLUME.replace("FIELD", "token fieldName = \"nope\"")),
            vec!["grid.usda", "/V/density.filePath", "smoke_blob.vdb", "'nope'"],
        ),
        (
            "f3d.usda",
            format!("#usda 1.0\n{}", VOLUME.replace("OpenVDBAsset", "Field3DAsset").replace("FIELD", "")),
            vec!["f3d.usda", "/V/density", "Field3DAsset"],
        ),
        (
            "empty.usda",
            "#usda 1.0\ndef Volume \"V\" {}\n".into(),
            vec!["empty.usda", "/V", "murk:kind"],
        ),
        (
            "mesh.usda",
            "#usda 1.0\ndef Mesh \"M\" { point3f[] points = [(0,0,0)]\n int[] faceVertexCounts = [3]\n int[] faceVertexIndices = [0, 1, 2] }\n".into(),
            vec!["mesh.usda", "/M.faceVertexIndices", "outside the 1 points"],
        ),
        (
            "type.usda",
            format!("#usda 1.0\n{}", VOLUME.replace("FIELD", "").replace("def Volume \"V\" {", "def Volume \"V\" {\n  custom string murk:sigma_a = \"red\"")),
            vec!["type.usda", "/V.murk:sigma_a", "3-vector"],
        ),
        ("garbage.usdc", "PXR-USDC not really".into(), vec!["garbage.usdc"]),
    ];
    for (name, text, want) in cases {
        let p = write(d, name, &text);
        let o = d.join(format!("{name}.exr"));
        let (code, _, err) = murk(&["render", s(&p), "-o", s(&o), "--spp", "1"]);
        assert_eq!(code, 2, "{name}: {err}");
        assert_eq!(err.lines().count(), 1, "{name}: {err}");
        assert!(err.starts_with("murk: error: "), "{name}: {err}");
        for w in want {
            assert!(err.contains(w), "{name}: {w:?} not in {err}");
        }
        assert!(!o.exists(), "{name}: no output");
    }
    // --camera must name a Camera prim.
    let p = write(
        d,
        "ok.usda",
        &format!("#usda 1.0\n{}", VOLUME.replace("FIELD", "")),
    );
    let (code, _, err) = murk(&[
        "render",
        s(&p),
        "-o",
        s(&d.join("c.exr")),
        "--camera",
        "/Nope",
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("--camera") && err.contains("/Nope"), "{err}");
    // USD flags on other inputs, and direct-render flags on a stage.
    let (code, _, err) = murk(&[
        "render",
        s(&repo.join("fixtures/scenes/emissive_box.toml")),
        "-o",
        "x.exr",
        "--frame",
        "3",
    ]);
    assert!(
        code == 2 && err.contains("--frame applies to USD stages"),
        "{err}"
    );
    let (code, _, err) = murk(&["render", s(&p), "-o", "x.exr", "--sigma-a", "3"]);
    assert!(code == 2 && err.contains("murk:*"), "{err}");
}

fn unsupported_prims_warn_once_each_and_render_the_rest() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    std::fs::copy(
        repo.join("fixtures/vdb/smoke_blob.vdb"),
        d.join("smoke_blob.vdb"),
    )
    .unwrap();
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
