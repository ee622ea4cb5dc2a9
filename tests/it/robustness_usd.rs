//! USD stages the fuzz campaign found breaking the reader: class and
//! specializes cycles (a stack overflow in openusd), nesting past murk's
//! depth limit, and a 2 000-prim-deep stage that took 20 s to read. Each
//! refusal is checked as its whole line (`support::refused_line`).

use std::path::Path;

use serde_json::Value;

use crate::support::usd::{blob_dir, write, VOLUME};
use crate::support::{refused_line, run_murk, s, trial, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(bad_stages_are_one_line_errors_naming_layer_and_prim),
        trial!(usd_class_cycles_are_composition_errors),
        trial!(usd_nesting_past_the_limit_is_refused),
        trial!(usd_stage_2000_prims_deep_reads),
    ]
}

/// `class a` inherits b, b inherits a, and a def inherits a (or the same
/// with specializes): openusd recursed until the stack overflowed; now it is
/// a composition arc cycle, as other arc cycles are.
fn usd_class_cycles_are_composition_errors() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.exr");
    for arc in ["inherits", "specializes"] {
        let p = dir.path().join(format!("{arc}.usda"));
        let text =
            "#usda 1.0\nclass \"a\" (\n    ARC = </b>\n)\n{\n}\nclass \"b\" (\n    ARC = </a>\n)\n\
                    {\n}\ndef \"x\" (\n    ARC = </a>\n)\n{\n}\n"
                .replace("ARC", arc);
        std::fs::write(&p, text).unwrap();
        let line = format!("{}: composition: composition arc cycle at /a", p.display());
        refused_line(&["info", s(&p)], &line, &[]);
        refused_line(&["render", s(&p), "-o", s(&out)], &line, &[&out]);
    }
}

/// `n` prims nested in one another, the innermost holding a triangle.
fn nested_stage(n: usize) -> String {
    let mut t = String::from("#usda 1.0\n");
    for i in 0..n {
        t += &format!("def Xform \"p{i}\"\n{{\n");
    }
    t += "def Mesh \"tri\"\n{\npoint3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]\n\
          int[] faceVertexCounts = [3]\nint[] faceVertexIndices = [0, 1, 2]\n}\n";
    t + &"}\n".repeat(n)
}

/// 10 000 nested prims, or a metadata dictionary 10 000 deep, overflowed
/// openusd's parser stack: refused at murk's depth limit.
fn usd_nesting_past_the_limit_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("deep.usda");
    let out = dir.path().join("o.exr");
    let mut dict = String::from("#usda 1.0\n(\n    customLayerData = {\n");
    for i in 0..10_000 {
        dict += &format!("dictionary d{i} = {{\n");
    }
    dict += &"}\n".repeat(10_000);
    dict += "    }\n)\n";
    for text in [nested_stage(10_000), dict] {
        std::fs::write(&p, text).unwrap();
        let line = format!(
            "{}: nesting: prims, dictionaries, arrays or tuples nest deeper than 4096 levels, \
             murk's limit for USD layers (limits::MAX_USD_DEPTH)",
            p.display()
        );
        refused_line(&["info", s(&p)], &line, &[]);
        refused_line(&["render", s(&p), "-o", s(&out)], &line, &[&out]);
    }
    // In-process too, on a test thread's small stack.
    let opts = murk::import::usd::UsdOptions::default();
    let e = murk::import::usd::load_stage(&p, &opts)
        .unwrap_err()
        .to_string();
    assert!(e.contains("deeper than 4096 levels"), "{e}");
}

/// A 43 KB stage 2 000 prims deep took over 20 s (openusd walked every
/// prim's ancestors, hashing each path); it now reads in about two seconds,
/// from the CLI and in-process on a test thread, its innermost mesh found.
fn usd_stage_2000_prims_deep_reads() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("deep.usda");
    let text = nested_stage(2000);
    assert!((40_000..46_000).contains(&text.len()), "{}", text.len());
    std::fs::write(&p, &text).unwrap();
    let (code, out, err) = run_murk(&["info", s(&p), "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    let path = v["meshes"][0]["path"].as_str().unwrap();
    assert!(
        path.ends_with("/p1998/p1999/tri"),
        "{}",
        &path[path.len() - 40..]
    );
    assert_eq!(path.matches('/').count(), 2001);
    let opts = murk::import::usd::UsdOptions::default();
    let scene = murk::import::usd::load_stage(&p, &opts).unwrap();
    assert_eq!(scene.meshes.len(), 1);
}

/// Each bad stage is one line naming the layer and the prim, exit 2.
fn bad_stages_are_one_line_errors_naming_layer_and_prim() {
    let dir = blob_dir();
    let d = dir.path();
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
        let (code, _, err) = run_murk(&["render", s(&p), "-o", s(&o), "--spp", "1"]);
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
    let (code, _, err) = run_murk(&[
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
    let (code, _, err) = run_murk(&[
        "render",
        s(&Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/scenes/emissive_box.toml")),
        "-o",
        "x.exr",
        "--frame",
        "3",
    ]);
    assert!(
        code == 2 && err.contains("--frame applies to USD stages"),
        "{err}"
    );
    let (code, _, err) = run_murk(&["render", s(&p), "-o", "x.exr", "--sigma-a", "3"]);
    assert!(code == 2 && err.contains("murk:*"), "{err}");
}
