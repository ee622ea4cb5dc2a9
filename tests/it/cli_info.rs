//! `murk info` on every shared .vdb/.gltf/.glb/.obj: the JSON parses and its
//! figures are those SOURCES.md lists; text mode says the same; raw files
//! and bad input.

use std::path::Path;
use std::process::Command;

use serde_json::{json, Value};

use crate::support::{self, trial, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(every_shared_vdb_matches_sources_md, Shared),
        trial!(vdb_text_says_the_same, Shared),
        trial!(vdb_stats_level_sets_vec3_and_warnings, Shared),
        trial!(every_shared_mesh_file, Shared),
        trial!(raw_file_with_sidecar),
        trial!(bad_input),
        trial!(a_closed_stdout_is_not_a_panic),
        trial!(asset_root_widens_what_a_scene_file_may_read),
    ]
}

fn info(path: &Path, json: bool) -> (i32, String, String) {
    info_args(path, json, false)
}

fn info_args(path: &Path, json: bool, stats: bool) -> (i32, String, String) {
    let mut c = Command::new(support::murk_bin());
    c.arg("info").arg(path);
    if json {
        c.arg("--json");
    }
    if stats {
        c.arg("--stats");
    }
    let o = c.output().unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).to_string(),
        String::from_utf8_lossy(&o.stderr).to_string(),
    )
}

fn info_json(path: &Path) -> Value {
    info_json_with(path, false)
}

fn info_json_with(path: &Path, stats: bool) -> Value {
    let (code, out, err) = info_args(path, true, stats);
    assert_eq!(code, 0, "{}: {err}", path.display());
    serde_json::from_str(&out).unwrap_or_else(|e| panic!("{}: {e}\n{out}", path.display()))
}

/// (file, [(grid, value type, class, active, index bbox)]) from SOURCES.md:
/// OpenVDB's own active counts and boxes, level sets included.
#[allow(clippy::type_complexity)]
fn vdb_expectations() -> Vec<(
    &'static str,
    Vec<(
        &'static str,
        &'static str,
        &'static str,
        Option<u64>,
        Option<[[i32; 3]; 2]>,
    )>,
)> {
    vec![
        (
            "houdini_v222_half_ls_sphere.vdb",
            vec![(
                "ls_sphere",
                "half",
                "level set",
                Some(270638),
                Some([[-62; 3], [62; 3]]),
            )],
        ),
        (
            "houdini_v222_half_fog_smoke.vdb",
            vec![(
                "density",
                "half",
                "fog volume",
                Some(1049275),
                Some([[1, 2, 1], [111, 223, 112]]),
            )],
        ),
        (
            "houdini175_v224_blosc_sphere-div1.vdb",
            vec![(
                "density",
                "float",
                "fog volume",
                Some(19),
                Some([[-1; 3], [1; 3]]),
            )],
        ),
        (
            "ovdb70_v224_double_smoke.vdb",
            vec![(
                "density",
                "double",
                "fog volume",
                Some(524288),
                Some([[0, 0, 0], [127, 63, 63]]),
            )],
        ),
        (
            "houdini185_v224_vec3s_vel.vdb",
            vec![(
                "vel",
                "vec3s",
                "unknown",
                Some(1000000),
                Some([[0; 3], [99; 3]]),
            )],
        ),
        (
            "ovdb72_v224_unnamed_ls_sphere.vdb",
            vec![(
                "",
                "float",
                "level set",
                Some(40404),
                Some([[-27, 17, -22], [20, 64, 25]]),
            )],
        ),
        (
            "usd_densityAndHeat.vdb",
            vec![
                (
                    "density",
                    "float",
                    "unknown",
                    Some(6124),
                    Some([[1, 1, 31], [23, 23, 72]]),
                ),
                (
                    "heat",
                    "float",
                    "unknown",
                    Some(5224),
                    Some([[2, 2, 31], [23, 22, 62]]),
                ),
            ],
        ),
        (
            "blender_smoke_4grids_empty.vdb",
            vec![
                ("density", "float", "unknown", Some(0), None),
                ("shadow", "float", "unknown", Some(0), None),
                ("velocity", "vec3s", "staggered", Some(0), None),
                ("obstacles", "int32", "unknown", Some(0), None),
            ],
        ),
        (
            "usd_smoke_000002.vdb",
            vec![(
                "density",
                "float",
                "fog volume",
                Some(71983),
                Some([[1, 1, 11], [51, 49, 90]]),
            )],
        ),
    ]
}

fn every_shared_vdb_matches_sources_md() {
    let shared = support::shared_dir();
    let dir = shared.join("fixtures/vdb");
    let mut seen = 0;
    for (file, grids) in vdb_expectations() {
        let f = dir.join(file);
        let j = info_json(&f);
        assert_eq!(j["format"], "vdb");
        let got = j["grids"].as_array().unwrap();
        assert_eq!(got.len(), grids.len(), "{file}");
        for (name, vt, class, active, bbox) in grids {
            let g = got
                .iter()
                .find(|g| g["name"] == name)
                .unwrap_or_else(|| panic!("{file}: no grid {name:?}"));
            let what = format!("{file} {name:?}");
            assert_eq!(g["value_type"], vt, "{what}");
            assert_eq!(g["class"], class, "{what}");
            assert_eq!(g["active_voxels"].as_u64(), active, "{what}");
            assert_eq!(
                g["index_bbox"],
                bbox.map_or(Value::Null, |b| json!(b)),
                "{what}"
            );
            let read = matches!(vt, "float" | "half" | "vec3s");
            if read {
                // Real voxel sizes for every grid murk reads, vec3 included.
                assert!(g["voxel_size"][0].as_f64().unwrap() > 0.0, "{what}");
            }
            if read && class != "level set" {
                assert!(g["memory_bytes"].as_u64().unwrap() > 0, "{what}");
                assert_eq!(g["memory_exact"], false, "{what}");
            } else {
                // A level set's fog needs --stats; other types murk lists only.
                assert!(g["memory_bytes"].is_null(), "{what}");
            }
            if !read {
                let notes = g["notes"].to_string();
                assert!(notes.contains("listed only"), "{what}: {notes}");
            }
            // Values are decoded only with --stats.
            assert!(
                g["value_min"].is_null() && g["magnitude_min"].is_null(),
                "{what}"
            );
        }
        let notes = j["reader_notes"].to_string();
        assert!(notes.contains("streaming") && notes.contains("background"));
        seen += 1;
    }
    // Value ranges where SOURCES.md gives them (fog volumes read exactly).
    let j = info_json_with(&dir.join("houdini_v222_half_fog_smoke.vdb"), true);
    let g = &j["grids"][0];
    assert!((g["value_min"].as_f64().unwrap() - 1.00136e-05).abs() < 1e-9);
    assert!((g["value_max"].as_f64().unwrap() - 5.71484).abs() < 1e-4);
    let m = g["value_mean"].as_f64().unwrap();
    assert!(m > 1.00136e-05 && m < 5.71484);
    // Voxel sizes from the transforms.
    assert!((g["voxel_size"][0].as_f64().unwrap() - 0.476).abs() < 1e-3);
    let j = info_json_with(&dir.join("usd_densityAndHeat.vdb"), true);
    let vs = &j["grids"][0]["voxel_size"];
    assert!((vs[0].as_f64().unwrap() - 0.703).abs() < 1e-3);
    assert!((vs[2].as_f64().unwrap() - 0.716).abs() < 1e-3);
    let heat = &j["grids"][1];
    assert!((heat["value_max"].as_f64().unwrap() - 0.759538).abs() < 1e-5);
    // Every .vdb in the folder was checked.
    let n = std::fs::read_dir(&dir)
        .unwrap()
        .filter(|e| e.as_ref().unwrap().path().extension() == Some("vdb".as_ref()))
        .count();
    assert_eq!(n, seen);
}

fn vdb_text_says_the_same() {
    let shared = support::shared_dir();
    let f = shared.join("fixtures/vdb/usd_densityAndHeat.vdb");
    let (code, out, err) = info(&f, false);
    assert_eq!(code, 0, "{err}");
    for needle in [
        "grid \"density\"",
        "grid \"heat\"",
        "6124 voxels",
        "5224 voxels",
        "[1, 1, 31] .. [23, 23, 72]",
        "streaming VDB decoder",
        "background 0",
        "murk memory  at most",
        "6124 voxels (OpenVDB's count)",
        "(murk info --stats decodes the values)",
        // f32 precision, not 0.7033765912055969.
        "voxel size   [0.7033766, 0.7033766, 0.7164551] (ScaleTranslateMap)",
    ] {
        assert!(out.contains(needle), "{needle:?} missing from\n{out}");
    }
}

fn vdb_stats_level_sets_vec3_and_warnings() {
    let shared = support::shared_dir();
    let d = shared.join("fixtures/vdb");
    // Level set: OpenVDB's narrow band next to murk's interior, labelled.
    let f = d.join("houdini_v222_half_ls_sphere.vdb");
    let (code, out, err) = info_args(&f, false, true);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("active       270638 voxels (OpenVDB's count)"),
        "{out}"
    );
    let j = info_json_with(&f, true);
    let g = &j["grids"][0];
    let inside = g["inside_voxels"].as_u64().unwrap();
    // The r = 60-voxel ball (radius 3, voxel 0.05).
    let ball = 4.0 / 3.0 * std::f64::consts::PI * 60f64.powi(3);
    assert!((inside as f64 / ball - 1.0).abs() < 0.01, "{inside}");
    assert!(out.contains(&format!(
        "inside       {inside} voxels (murk's fog: phi < 0)"
    )));
    assert!((g["value_min"].as_f64().unwrap() + 0.149536).abs() < 1e-5);
    assert_eq!(g["memory_exact"], true);
    let (_, out, _) = info(&f, false);
    assert!(out.contains("inside       - (murk info --stats"), "{out}");
    // Vec3: real voxel size, box, count and |v| (15 everywhere).
    let f = d.join("houdini185_v224_vec3s_vel.vdb");
    let (_, out, _) = info_args(&f, false, true);
    for needle in [
        "voxel size   [0.04, 0.04, 0.04]",
        "index bbox   [0, 0, 0] .. [99, 99, 99]",
        "active       1000000 voxels",
        "|v|          min 15  max 15",
        "469 leaves",
        "1728 active tiles",
    ] {
        assert!(out.contains(needle), "{needle:?} missing from\n{out}");
    }
    // All-zero and empty grids are warned about.
    let (_, out, _) = info_args(
        &d.join("houdini175_v224_blosc_sphere-div1.vdb"),
        false,
        true,
    );
    assert!(
        out.contains("warning      all 19 active values are 0"),
        "{out}"
    );
    let (_, out, _) = info(&d.join("blender_smoke_4grids_empty.vdb"), false);
    assert_eq!(
        out.matches("warning      no active voxels").count(),
        4,
        "{out}"
    );
    // Double and int grids get their figures from the masks, values with --stats.
    let j = info_json_with(&d.join("ovdb70_v224_double_smoke.vdb"), true);
    let g = &j["grids"][0];
    assert_eq!(g["nodes"]["leaves"], 1024);
    assert_eq!(
        (g["value_min"].as_f64(), g["value_max"].as_f64()),
        (Some(0.0), Some(1.0))
    );
}

/// (file, meshes, triangles, materials, cameras, lights, extras owner → keys)
#[allow(clippy::type_complexity)]
fn mesh_expectations() -> Vec<(
    &'static str,
    usize,
    usize,
    usize,
    usize,
    usize,
    Vec<(&'static str, &'static str)>,
)> {
    vec![
        ("gltf/Box/Box.gltf", 1, 12, 1, 0, 0, vec![]),
        ("gltf/Box/Box.glb", 1, 12, 1, 0, 0, vec![]),
        ("gltf/Cube/Cube.gltf", 1, 12, 1, 0, 0, vec![]),
        ("gltf/box01/box01.glb", 1, 12, 1, 0, 0, vec![]),
        (
            "gltf/extras_issue261/issue-261.gltf",
            1,
            12,
            1,
            1,
            1,
            vec![("material", "mdl_shader"), ("camera", "resolution")],
        ),
        ("obj/cube.obj", 6, 12, 5, 0, 0, vec![]),
        ("obj/cornell_box.obj", 8, 36, 5, 0, 0, vec![]),
        ("obj/catmark_torus_creases0.obj", 1, 64, 0, 0, 0, vec![]),
        (
            "obj/issue-295-trianguation-failure.obj",
            1,
            28,
            0,
            0,
            0,
            vec![],
        ),
    ]
}

fn every_shared_mesh_file() {
    let shared = support::shared_dir();
    let fx = shared.join("fixtures");
    for (file, meshes, tris, mats, cams, lights, extras) in mesh_expectations() {
        let j = info_json(&fx.join(file));
        let m = j["meshes"].as_array().unwrap();
        assert_eq!(m.len(), meshes, "{file}");
        let t: u64 = m.iter().map(|x| x["triangles"].as_u64().unwrap()).sum();
        assert_eq!(t as usize, tris, "{file}");
        assert_eq!(j["materials"].as_array().unwrap().len(), mats, "{file}");
        assert_eq!(j["cameras"].as_array().unwrap().len(), cams, "{file}");
        assert_eq!(j["lights"].as_array().unwrap().len(), lights, "{file}");
        let ex = j["extras"].as_array().unwrap();
        assert_eq!(ex.len(), extras.len(), "{file}");
        for (owner, key) in extras {
            assert!(
                ex.iter()
                    .any(|e| e["owner"].as_str().unwrap().starts_with(owner)
                        && e["keys"].as_array().unwrap().iter().any(|k| k == key)),
                "{file}: no extras key {key} on a {owner}: {ex:?}"
            );
        }
        let (code, out, _) = info(&fx.join(file), false);
        assert_eq!(code, 0);
        assert!(out.contains(&format!("{tris} triangles")), "{out}");
    }
    // Box: 24 positions (SOURCES.md).
    let j = info_json(&fx.join("gltf/Box/Box.gltf"));
    assert_eq!(j["meshes"][0]["vertices"], 24);
    // Every mesh file of the shared folders is covered.
    let mut n = 0;
    for sub in ["gltf", "obj"] {
        for e in walk(&fx.join(sub)) {
            let ext = e.extension().and_then(|x| x.to_str()).unwrap_or("");
            n += matches!(ext, "gltf" | "glb" | "obj") as usize;
        }
    }
    assert_eq!(n, mesh_expectations().len());
}

fn walk(d: &Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(d).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(walk(&p));
        } else {
            out.push(p);
        }
    }
    out
}

fn raw_file_with_sidecar() {
    let f = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/grids/smoke_blob.raw");
    let j = info_json(&f);
    assert_eq!(j["format"], "raw");
    assert_eq!(j["dims"], json!([48, 48, 48]));
    assert_eq!(j["dtype"], "f32");
    assert_eq!(j["min"], json!([-1.0, 0.0, -1.0]));
    assert_eq!(j["max"], json!([1.0, 2.0, 1.0]));
    assert_eq!(j["voxels"], 48 * 48 * 48);
    assert_eq!(j["memory_bytes"], 48 * 48 * 48 * 4);
    // Same non-zero count as the VDB made from it has active voxels.
    let v = info_json_with(&f.with_file_name("../vdb/smoke_blob.vdb"), true);
    assert_eq!(j["nonzero_voxels"], v["grids"][0]["active_voxels"]);
    assert_eq!(j["value_max"], v["grids"][0]["value_max"]);
    let (code, out, _) = info(&f, false);
    assert_eq!(code, 0);
    assert!(
        out.contains("48 x 48 x 48") && out.contains("non-zero"),
        "{out}"
    );
}

fn bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        ("missing.vdb", None, "missing.vdb"),
        ("junk.vdb", Some(&b"not a vdb at all"[..]), "junk.vdb: vdb"),
        ("lone.raw", Some(&[0u8; 8][..]), "lone.raw.json: sidecar"),
        ("notes.txt", Some(&b"hi"[..]), "notes.txt: extension"),
        ("bad.gltf", Some(&b"{"[..]), "bad.gltf"),
    ];
    for (name, bytes, needle) in cases {
        let p = dir.path().join(name);
        if let Some(b) = bytes {
            std::fs::write(&p, b).unwrap();
        }
        let (code, out, err) = info(&p, true);
        assert_eq!(code, 2, "{name}: {err}");
        assert!(out.is_empty(), "{name}: {out}");
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
        assert!(err.contains(needle), "{name}: {err}");
    }
}

/// A reader that closes the pipe first (`murk info … | head`) is no error:
/// exit 0, no panic, in text and JSON.
fn a_closed_stdout_is_not_a_panic() {
    let vdb = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/vdb/explosion.vdb");
    for json in [false, true] {
        let mut c = Command::new(support::murk_bin());
        c.arg("info").arg(&vdb);
        if json {
            c.arg("--json");
        }
        let mut child = c
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        // Closed before murk has read the file, so its write finds no reader.
        drop(child.stdout.take());
        let o = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(0), "json {json}: {err}");
        assert!(!err.contains("panicked"), "json {json}: {err}");
    }
}

/// A scene file whose grid lies outside its folder (fixtures/scenes/ reads
/// ../vdb/): refused without `--asset-root`, naming the file, as render
/// refuses it; listed with it.
fn asset_root_widens_what_a_scene_file_may_read() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures");
    let scene = root.join("scenes/vdb_smoke.toml");
    let (code, _, err) = info(&scene, true);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("smoke_blob.vdb") && err.contains("--asset-root"),
        "{err}"
    );
    let o = Command::new(support::murk_bin())
        .arg("info")
        .arg(&scene)
        .arg("--json")
        .arg("--asset-root")
        .arg(&root)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{err}");
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["volumes"], json!(1), "{v}");
}
