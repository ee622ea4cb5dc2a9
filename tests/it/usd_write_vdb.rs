//! Writing USD from VDB: `murk convert x.vdb x.usda` gives a Volume prim
//! with its OpenVDBAsset fields that Pixar's usd-core reads with the grid's
//! names, extent and no UsdValidation error, and a numbered VDB sequence
//! becomes time-sampled `filePath`s over the frames asked for.

use std::path::Path;

use crate::support::usd::{check, close, convert, errors};
use crate::support::{self, need, repo, run_murk as murk, s, trial, Peer, Test};
use serde_json::{json, Value};

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(vdb_converts_to_a_volume_usd_core_reads, Usd),
        trial!(vdb_sequences_convert_to_time_samples, Usd),
    ]
}

fn vdb_converts_to_a_volume_usd_core_reads() {
    let py = need(Peer::Usd);
    let dir = tempfile::tempdir().unwrap();
    let sub = dir.path().join("cache");
    std::fs::create_dir(&sub).unwrap();
    let vdb = sub.join("smoke_blob.vdb");
    std::fs::copy(repo().join("fixtures/vdb/smoke_blob.vdb"), &vdb).unwrap();
    let out = dir.path().join("smoke.usda");
    convert(&[s(&vdb), s(&out)]);
    let text = std::fs::read(&out).unwrap();
    convert(&[s(&vdb), s(&out)]);
    assert_eq!(
        text,
        std::fs::read(&out).unwrap(),
        "the same input gives the same bytes"
    );
    let v = check(&py, &out, None);
    assert!(errors(&v).is_empty(), "{:?}", errors(&v));
    assert!(
        v["unresolved"].as_array().unwrap().is_empty(),
        "{}",
        v["unresolved"]
    );
    assert_eq!(v["default_prim"], "/smoke");
    assert_eq!(v["up_axis"], "Y");
    assert_eq!(v["meters_per_unit"], 1.0);
    let f = &v["volumes"][0]["fields"][0];
    assert_eq!(
        (&f["binding"], &f["field_name"]),
        (&json!("density"), &json!("density"))
    );
    assert_eq!(f["file_path"], "./cache/smoke_blob.vdb");
    assert_eq!(
        f["resolved"].as_str().unwrap(),
        std::fs::canonicalize(&vdb).unwrap().to_str().unwrap()
    );
    // The extent is the grid's world box, as murk info reports it.
    let (_, info, _) = murk(&["info", s(&vdb), "--json"]);
    let info: Value = serde_json::from_str(&info).unwrap();
    let bbox = &info["grids"][0]["world_bbox"];
    assert!(
        close(&v["attributes"]["/smoke.extent"], bbox, 1e-6),
        "{} vs {bbox}",
        v["attributes"]["/smoke.extent"]
    );
    // murk reads it back, framed as the VDB's direct render is: the same
    // extinction (transmittance bit for bit), but as a Volume without murk:*
    // attributes it is murk's default USD volume (white, albedo 1), not the
    // direct render's absorbing one.
    let render = |input: &Path, o: &Path| {
        let (code, _, err) = murk(&[
            "render",
            s(input),
            "-o",
            s(o),
            "--spp",
            "1",
            "--crop",
            "0.4,0.6,0.4,0.6",
        ]);
        assert_eq!(code, 0, "{err}");
    };
    let (a, b) = (dir.path().join("usda.exr"), dir.path().join("vdb.exr"));
    render(&out, &a);
    render(&vdb, &b);
    let (ia, ib) = (
        murk::output::exr_read::read_exr(&a).unwrap(),
        murk::output::exr_read::read_exr(&b).unwrap(),
    );
    let tr = ia.channel("transmittance.G").unwrap();
    assert!(
        tr == ib.channel("transmittance.G").unwrap(),
        "same extinction"
    );
    assert!(tr.iter().any(|t| *t < 0.5), "the smoke is in view");
    let r = ia.channel("R").unwrap();
    assert!(r.iter().any(|v| *v > 0.1), "the opacity preview shows it");
}

fn vdb_sequences_convert_to_time_samples() {
    let py = need(Peer::Usd);
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // Frame 2 is another grid (a different box), so the extent samples differ.
    let raw = repo().join("fixtures/grids/golden_smoke_32.raw");
    std::fs::copy(&raw, d.join("g.raw")).unwrap();
    std::fs::copy(raw.with_extension("raw.json"), d.join("g.raw.json")).unwrap();
    for n in [1, 3] {
        std::fs::copy(
            repo().join("fixtures/vdb/smoke_blob.vdb"),
            d.join(format!("s.000{n}.vdb")),
        )
        .unwrap();
    }
    convert(&[s(&d.join("g.raw")), s(&d.join("s.0002.vdb"))]);
    let out = d.join("seq.usda");
    let pattern = d.join("s.####.vdb");
    // Missing frames are an error naming them; nothing is written.
    let (code, _, err) = murk(&["convert", s(&pattern), s(&out), "--frames", "1-5"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("4 (") && err.contains("5 (") && err.contains("s.0004.vdb"),
        "{err}"
    );
    assert!(!out.exists());
    convert(&[s(&pattern), s(&out), "--frames", "1-3"]);
    let v = check(&py, &out, Some(2.0));
    assert!(errors(&v).is_empty(), "{:?}", errors(&v));
    assert!(
        v["unresolved"].as_array().unwrap().is_empty(),
        "{}",
        v["unresolved"]
    );
    assert_eq!(v["time_codes"], json!([1.0, 3.0]));
    let times: Vec<f64> = v["assets"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a["time"].as_f64().unwrap())
        .collect();
    assert_eq!(times, [1.0, 2.0, 3.0]);
    for a in v["assets"].as_array().unwrap() {
        let n = a["time"].as_f64().unwrap() as i32;
        assert_eq!(a["path"], format!("./s.000{n}.vdb"));
        assert!(a["resolved"]
            .as_str()
            .unwrap()
            .ends_with(&format!("s.000{n}.vdb")));
    }
    assert!(v["volumes"][0]["fields"][0]["resolved"]
        .as_str()
        .unwrap()
        .ends_with("s.0002.vdb"));
    let ext = &v["attributes"]["/seq.extent"];
    assert_ne!(ext["1.0"], ext["2.0"], "a time-sampled extent");
    assert_eq!(ext["1.0"], ext["3.0"]);
    // murk reads the text layer as written (its patched openusd).
    let (code, _, err) = murk(&["info", s(&out)]);
    assert_eq!(code, 0, "{err}");
    // As .usdc (usd-core's export) murk reads it, frame by frame.
    let usdc = d.join("seq.usdc");
    let st = std::process::Command::new(&py)
        .args(["-c", "import sys; from pxr import Sdf; Sdf.Layer.FindOrOpen(sys.argv[1]).Export(sys.argv[2])"])
        .arg(&out)
        .arg(&usdc)
        .status()
        .unwrap();
    assert!(st.success());
    for n in [1.0, 2.0, 3.0] {
        let i = support::usd::info(&usdc, Some(n));
        let r = i["volumes"][0]["fields"][0]["file"]["resolved"]
            .as_str()
            .unwrap()
            .to_string();
        assert!(r.ends_with(&format!("s.000{n}.vdb")), "{r}");
    }
}
