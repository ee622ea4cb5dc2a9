//! A stage on the command line: `--width/--height` over RenderSettings'
//! resolution, `startFrame`/`endFrame` as the time-code fallbacks,
//! `convert --up --meters-per-unit`, and a text layer and its binary copy
//! rendering to the same bytes.

use std::process::Command;

use crate::support::usd::info;
use crate::support::{need, run_murk as murk, s, trial, Peer, Test};
use crate::usd_stage::make;

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(width_and_height_override_a_stages_resolution, Usd),
        trial!(start_frame_and_end_frame_are_time_code_fallbacks),
        trial!(convert_labels_the_up_axis_and_unit),
        trial!(text_and_binary_layers_render_the_same_bytes, Usd),
    ]
}

fn size(exr: &std::path::Path) -> (usize, usize) {
    let img = murk::output::exr_read::read_exr(exr).unwrap();
    (img.width(), img.height())
}

fn width_and_height_override_a_stages_resolution() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let stage = make(d, "shared", &["smoke_blob.vdb"]);
    let o = d.join("o.exr");
    let render = |extra: &[&str]| {
        let mut args = vec!["render", s(&stage), "-o", s(&o), "--spp", "1"];
        args.extend(extra);
        let (code, _, err) = murk(&args);
        assert_eq!(code, 0, "{err}");
        size(&o)
    };
    // RenderSettings says 32 × 24; one side keeps its aspect.
    assert_eq!(render(&[]), (32, 24));
    assert_eq!(render(&["--width", "16"]), (16, 12));
    assert_eq!(render(&["--height", "12"]), (16, 12));
    assert_eq!(render(&["--width", "20", "--height", "20"]), (20, 20));
    // A square image of the 4:3 film back is conformed by the stage's
    // policy (expandAperture, the fallback): the horizontal field stays, so
    // the middle row of the square image sees what the 4:3 one does.
    let i = info(&stage, None);
    assert_eq!(
        i["render_settings"]["aspect_ratio_conform_policy"],
        "expandAperture"
    );
    let o43 = d.join("o43.exr");
    let (code, _, err) = murk(&[
        "render",
        s(&stage),
        "-o",
        s(&o43),
        "--spp",
        "1",
        "--width",
        "20",
        "--height",
        "15",
    ]);
    assert_eq!(code, 0, "{err}");
    render(&["--width", "20", "--height", "20"]);
    let (sq, wide) = (
        murk::output::exr_read::read_exr(&o).unwrap(),
        murk::output::exr_read::read_exr(&o43).unwrap(),
    );
    // The columns the smoke covers: the same in both (the horizontal field
    // stays; fitting the other way would widen it by 4:3), give or take the
    // edge column that the pixel jitter decides.
    let cover = |img: &murk::output::exr_read::ExrImage, by_row: bool| -> usize {
        let c = img.channel("transmittance.G").unwrap();
        let (w, h) = (img.width(), img.height());
        let hit = |x: usize, y: usize| c[y * w + x] < 0.99;
        match by_row {
            false => (0..w).filter(|&x| (0..h).any(|y| hit(x, y))).count(),
            true => (0..h).filter(|&y| (0..w).any(|x| hit(x, y))).count(),
        }
    };
    let (a, b) = (cover(&sq, false), cover(&wide, false));
    assert!(a.abs_diff(b) <= 1, "columns {a} vs {b}");
    assert!(cover(&sq, false) > 4, "the smoke is in view");
    // Grid flags still do not apply to a stage.
    let (code, _, err) = murk(&["render", s(&stage), "-o", s(&o), "--sigma-s", "1"]);
    assert!(code == 2 && err.contains("--sigma-s"), "{err}");
}

fn start_frame_and_end_frame_are_time_code_fallbacks() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let repo = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    std::fs::copy(repo.join("fixtures/vdb/smoke_blob.vdb"), d.join("b.vdb")).unwrap();
    let stage = |meta: &str| {
        let p = d.join("t.usda");
        std::fs::write(
            &p,
            format!(
                "#usda 1.0\n(\n{meta}\n)\ndef Volume \"V\" {{\n    custom rel field:density = </V/d>\n    def OpenVDBAsset \"d\" {{ asset filePath = @./b.vdb@ }}\n}}\n"
            ),
        )
        .unwrap();
        info(&p, None)
    };
    let i = stage("    startFrame = 5\n    endFrame = 7");
    assert_eq!(
        (i["start_time_code"].as_f64(), i["end_time_code"].as_f64()),
        (Some(5.0), Some(7.0))
    );
    assert_eq!(
        i["time"].as_f64(),
        Some(5.0),
        "--frame defaults to the start"
    );
    // startTimeCode wins over startFrame.
    let i =
        stage("    startFrame = 5\n    endFrame = 7\n    startTimeCode = 2\n    endTimeCode = 3");
    assert_eq!(
        (i["start_time_code"].as_f64(), i["end_time_code"].as_f64()),
        (Some(2.0), Some(3.0))
    );
    assert_eq!(i["time"].as_f64(), Some(2.0));
}

fn convert_labels_the_up_axis_and_unit() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let repo = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let vdb = d.join("b.vdb");
    std::fs::copy(repo.join("fixtures/vdb/smoke_blob.vdb"), &vdb).unwrap();
    let out = d.join("b.usda");
    let (code, _, err) = murk(&[
        "convert",
        s(&vdb),
        s(&out),
        "--up",
        "z",
        "--meters-per-unit",
        "0.01",
    ]);
    assert_eq!(code, 0, "{err}");
    let i = info(&out, None);
    assert_eq!(i["up_axis"], "Z");
    assert_eq!(i["meters_per_unit"].as_f64(), Some(0.01));
    // Nothing moved: the same world matrix as the default conversion.
    let plain = d.join("p.usda");
    let (code, _, err) = murk(&["convert", s(&vdb), s(&plain)]);
    assert_eq!(code, 0, "{err}");
    let p = info(&plain, None);
    assert_eq!(p["up_axis"], "Y");
    assert_eq!(i["volumes"][0]["world"], p["volumes"][0]["world"]);
    // Only for .usda, and a positive unit.
    let (code, _, err) = murk(&["convert", s(&vdb), s(&d.join("b.raw")), "--up", "z"]);
    assert!(code == 2 && err.contains("up"), "{err}");
    let (code, _, err) = murk(&[
        "convert",
        s(&vdb),
        s(&d.join("c.usda")),
        "--meters-per-unit",
        "0",
    ]);
    assert!(code == 2 && err.contains("meters-per-unit"), "{err}");
}

fn text_and_binary_layers_render_the_same_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let text = make(d, "materials", &["smoke_blob.vdb"]);
    let binary = d.join("materials.usdc");
    let o = Command::new(need(Peer::Usd))
        .arg("-c")
        .arg("import sys\nfrom pxr import Sdf\nSdf.Layer.FindOrOpen(sys.argv[1]).Export(sys.argv[2])")
        .arg(&text)
        .arg(&binary)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let render = |p: &std::path::Path, name: &str| {
        let o = d.join(format!("{name}.exr"));
        let (code, _, err) = murk(&["render", s(p), "-o", s(&o), "--spp", "1"]);
        assert_eq!(code, 0, "{err}");
        o
    };
    crate::support::assert_same_channels(&render(&text, "a"), &render(&binary, "c"));
}
