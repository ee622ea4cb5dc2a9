//! Voxel-derived step defaults (`volume::step`) everywhere a step may be
//! left out: a scene file, the `.usda` `murk convert` writes of it (no
//! `murk:step` then) and a direct render of a grid all march half a voxel.

use crate::support::*;

use crate::support::{trial, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(a_stage_without_a_step_marches_the_scene_files_steps),
        trial!(direct_renders_march_voxel_derived_steps),
    ]
}

/// `murk render INPUT --stats`'s line on the march steps.
fn step_line(input: &std::path::Path, dir: &std::path::Path, extra: &[&str]) -> String {
    let out = dir.join("o.exr");
    let mut args = vec![
        "render",
        input.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--spp",
        "1",
        "--stats",
    ];
    args.extend(extra);
    let (code, _, err) = run_murk(&args);
    assert_eq!(code, 0, "{err}");
    std::fs::remove_file(&out).unwrap();
    err.lines()
        .find(|l| l.starts_with("murk: stats: march step "))
        .expect(&err)
        .to_string()
}

/// A scene file without `step` converts to a stage without `murk:step`,
/// and both march half a voxel on camera rays and two on shadow rays; a
/// given step still rides into the stage.
fn a_stage_without_a_step_marches_the_scene_files_steps() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let vdb = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/vdb/smoke_blob.vdb");
    std::fs::copy(vdb, d.join("b.vdb")).unwrap();
    let scene = |step: &str| {
        format!(
            r#"
[camera]
from = [0, 0, -5]
to = [0, 0, 0]
[film]
width = 8
height = 8
[integrator]
kind = "single"
{step}
[[light]]
kind = "distant"
direction = [0, -1, 0]
L = [1, 1, 1]
[[volume]]
kind = "grid"
density = {{ vdb = "b.vdb" }}
sigma_a = [0.5, 0.5, 0.5]
sigma_s = [1, 1, 1]
"#
        )
    };
    for (name, step) in [("none", ""), ("given", "step = 0.05")] {
        let toml = d.join(format!("{name}.toml"));
        std::fs::write(&toml, scene(step)).unwrap();
        let usda = d.join(format!("{name}.usda"));
        let (code, _, err) = run_murk(&["convert", s(&toml), s(&usda)]);
        assert_eq!(code, 0, "{err}");
        let text = std::fs::read_to_string(&usda).unwrap();
        assert_eq!(text.contains("murk:step ="), !step.is_empty(), "{text}");
        let (a, b) = (step_line(&toml, d, &[]), step_line(&usda, d, &[]));
        assert_eq!(a, b, "{name}");
        if step.is_empty() {
            assert!(
                a.starts_with("murk: stats: march step 0.5 voxels (")
                    && a.contains("shadow step 2 voxels ("),
                "{a}"
            );
        } else {
            assert!(
                a.starts_with("murk: stats: march step 0.05 world units"),
                "{a}"
            );
        }
    }
}

/// A direct render of a `.vdb` marches voxel-derived steps, and
/// `--step-rate` multiplies them.
fn direct_renders_march_voxel_derived_steps() {
    let dir = tempfile::tempdir().unwrap();
    let vdb = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/vdb/smoke_blob.vdb");
    let line = step_line(&vdb, dir.path(), &[]);
    assert!(
        line.starts_with("murk: stats: march step 0.5 voxels ("),
        "{line}"
    );
    let line = step_line(&vdb, dir.path(), &["--step-rate", "2"]);
    assert!(
        line.starts_with("murk: stats: march step 1 voxels ("),
        "{line}"
    );
}
