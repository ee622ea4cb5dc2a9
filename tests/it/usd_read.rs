//! Reading USD: stages Pixar's usd-core writes (.usda, .usdc, .usdz, and a
//! shot with a sublayer, a reference, a payload, a variant and a
//! time-sampled VDB sequence) read by murk as usd-core composes them;
//! openusd 0.6's text-layer gap gives its clear error. What murk makes of
//! single prims is `usd_prims.rs`, of bad stages `robustness_usd.rs`.

use std::f64::consts::PI;

use crate::support::usd::{by_path, close, info, stages};
use crate::support::{run_murk as murk, s, trial, Test};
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
    ]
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
