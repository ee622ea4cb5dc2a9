//! Bad input (docs/user/cli.md#inputs-outputs-and-limits): what the audit found past tests/robustness.rs: outputs over
//! any file a command read (assets too, not only the top-level input), USD
//! composition arcs outside the asset root or onto special files, `convert
//! .toml → .usda` reading its input and assets like `render` does, and a
//! huge extent named as the volume's, not as `integrator.step`'s fault.

use std::path::Path;

use crate::support::{refused, run_murk, s};

use crate::support::{trial, Test};

pub(crate) fn tests() -> Vec<Test> {
    #[allow(unused_mut)]
    let mut v = vec![
        trial!(outputs_never_replace_an_asset),
        trial!(usd_composition_arcs_stay_inside_the_root),
        trial!(convert_to_usda_checks_its_inputs),
        trial!(huge_extent_is_not_blamed_on_the_step),
        trial!(direct_gltf_names_the_source_of_huge_values),
    ];
    #[cfg(feature = "usd")]
    v.extend([
        trial!(usd_prim_names_that_are_not_identifiers_are_refused),
        trial!(usd_xform_op_names_that_are_not_identifiers_are_refused),
    ]);
    v
}

const BOX: &str = "v -1 -1 -1\nv 1 -1 -1\nv 1 1 -1\nv -1 1 -1\nv -1 -1 1\nv 1 -1 1\nv 1 1 1\n\
                   v -1 1 1\nf 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 4 8 7\n\
                   f 4 7 3\nf 1 5 8\nf 1 8 4\nf 2 3 7\nf 2 7 6\n";

const SSS: &str = "[camera]\nfrom = [0, 0, -5]\nto = [0, 0, 0]\n[film]\nwidth = 4\nheight = 4\n\
                   spp = 1\n[[light]]\nkind = \"point\"\nposition = [0, 3, -3]\n\
                   intensity = [10, 10, 10]\n[[mesh]]\nfile = \"box.obj\"\nmaterial = { kind = \
                   \"subsurface\", preset = \"Skin1\", scale = 0.5 }\n";

/// No temp file (`.murk-*.tmp`) left in `dir` by a refused write.
fn no_temp_files(dir: &Path) {
    for e in std::fs::read_dir(dir).unwrap() {
        let n = e.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!n.starts_with(".murk-"), "{n} left in {}", dir.display());
    }
}

/// An output is refused over any file the command read: the mesh a scene
/// names, by its own name or a hard link, for render, --deep and prepass.
fn outputs_never_replace_an_asset() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let obj = d.join("box.obj");
    std::fs::write(&obj, BOX).unwrap();
    let sp = d.join("s.toml");
    std::fs::write(&sp, SSS).unwrap();
    let link = d.join("box_link.exr");
    std::fs::hard_link(&obj, &link).unwrap();
    let out = d.join("o.exr");
    let irr = d.join("box_link.irr");
    std::fs::hard_link(&obj, &irr).unwrap();
    for args in [
        vec!["prepass", s(&sp), "-o", s(&obj)],
        vec!["prepass", s(&sp), "-o", s(&irr)],
        vec!["render", s(&sp), "-o", s(&link)],
        vec!["render", s(&sp), "-o", s(&out), "--deep", s(&link)],
    ] {
        refused(&args, &["output", "is the input", "box"], Some(&obj));
    }
    assert_eq!(std::fs::read_to_string(&obj).unwrap(), BOX);
    assert!(!out.exists());
    no_temp_files(d);
    // A pre-pass file given to --prepass is an input of that render too.
    let pp = d.join("p.irr");
    let (code, _, err) = run_murk(&["prepass", s(&sp), "-o", s(&pp)]);
    assert_eq!(code, 0, "{err}");
    let before = std::fs::read(&pp).unwrap();
    let pp_exr = d.join("p_link.exr");
    std::fs::hard_link(&pp, &pp_exr).unwrap();
    refused(
        &["render", s(&sp), "-o", s(&pp_exr), "--prepass", s(&pp)],
        &["is the input"],
        None,
    );
    assert_eq!(std::fs::read(&pp).unwrap(), before);
}

const TRI_USDA: &str = "#usda 1.0\n(\n    defaultPrim = \"World\"\n)\ndef Xform \"World\"\n{\n    \
    def Mesh \"tri\"\n    {\n        point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]\n        \
    int[] faceVertexCounts = [3]\n        int[] faceVertexIndices = [0, 1, 2]\n    }\n}\n";

/// Sublayers, references and payloads are assets too: inside the root, and
/// regular files (a FIFO would block the composition forever).
fn usd_composition_arcs_stay_inside_the_root() {
    let dir = tempfile::tempdir().unwrap();
    let job = dir.path().join("job");
    std::fs::create_dir(&job).unwrap();
    let outside = dir.path().join("outside.usda");
    std::fs::write(&outside, TRI_USDA).unwrap();
    let fifo = job.join("pipe.usda");
    let ok = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap();
    assert!(ok.success());
    let abs = s(&outside).to_string();
    let arcs = [
        "( subLayers = [@../outside.usda@] )\n".to_string(),
        format!("( subLayers = [@{abs}@] )\n"),
        "( subLayers = [@pipe.usda@] )\n".to_string(),
        "def \"X\" ( references = @../outside.usda@ ) {}\n".to_string(),
        format!("def \"X\" ( payload = @{abs}@ ) {{}}\n"),
    ];
    let stage = job.join("s.usda");
    let out = job.join("o.exr");
    for arc in &arcs {
        std::fs::write(&stage, format!("#usda 1.0\n{arc}")).unwrap();
        for args in [
            vec!["render", s(&stage), "-o", s(&out), "--spp", "1"],
            vec!["info", s(&stage)],
        ] {
            let (code, _, err) = run_murk(&args);
            assert_eq!(code, 2, "{arc}: {err}");
            assert!(err.starts_with("murk: error: "), "{arc}: {err}");
            assert_eq!(err.trim_end().lines().count(), 1, "{arc}: {err}");
            assert!(
                err.contains("asset root") || err.contains("regular file"),
                "{arc}: {err}"
            );
        }
    }
    assert!(!out.exists());
    // Widened, the same reference composes.
    std::fs::write(&stage, format!("#usda 1.0\n{}", arcs[3])).unwrap();
    let root = s(dir.path()).to_string();
    let (code, _, err) = run_murk(&[
        "render",
        s(&stage),
        "-o",
        s(&out),
        "--spp",
        "1",
        "--asset-root",
        &root,
    ]);
    assert_eq!(code, 0, "{err}");
}

/// `convert scene.toml scene.usda` reads like `render`: no FIFO, assets
/// inside the root unless `--asset-root` widens it.
fn convert_to_usda_checks_its_inputs() {
    let dir = tempfile::tempdir().unwrap();
    let job = dir.path().join("job");
    std::fs::create_dir(&job).unwrap();
    let fifo = job.join("f.toml");
    let ok = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap();
    assert!(ok.success());
    let usda = job.join("o.usda");
    refused(
        &["convert", s(&fifo), s(&usda)],
        &["regular file"],
        Some(&usda),
    );
    std::fs::write(dir.path().join("box.obj"), BOX).unwrap();
    let sp = job.join("s.toml");
    std::fs::write(&sp, SSS.replace("\"box.obj\"", "\"../box.obj\"")).unwrap();
    refused(
        &["convert", s(&sp), s(&usda)],
        &["mesh[0].file", "asset root"],
        Some(&usda),
    );
    assert!(!usda.exists());
    no_temp_files(&job);
    let root = s(dir.path()).to_string();
    let (code, _, err) = run_murk(&["convert", s(&sp), s(&usda), "--asset-root", &root]);
    assert_eq!(code, 0, "{err}");
}

/// A march over a huge extent names the volume when even the default step
/// (half a voxel, here a homogeneous box's cell) would be too fine; a tiny
/// step still names the step, also on a box scaled up uniformly (a scene
/// in kilometres is no typo: its step is).
fn huge_extent_is_not_blamed_on_the_step() {
    let dir = tempfile::tempdir().unwrap();
    let scene = |volume: &str, step: &str| {
        format!(
            "[camera]\nfrom = [0, 0, -5]\nto = [0, 0, 0]\n[film]\nwidth = 4\nheight = 4\n\
             spp = 1\n[integrator]\nkind = \"single\"\nstep = {step}\n[[volume]]\n\
             kind = \"homogeneous\"\nmin = [-1, -1, -1]\nmax = [1, 1, 1]\nsigma_a = [1e-6, 0, 0]\n\
             {volume}\n"
        )
    };
    let sp = dir.path().join("s.toml");
    let out = dir.path().join("o.exr");
    // The field is the one after the file name.
    for (volume, step, field, not) in [
        (
            "transform = { scale = [1e6, 1e6, 1e6] }",
            "0.01",
            "s.toml: integrator.step:",
            "volume[0]",
        ),
        (
            "transform = { scale = [3e5, 1, 1] }",
            "0.05",
            "s.toml: volume[0]:",
            "s.toml: integrator.step",
        ),
        ("", "1e-8", "s.toml: integrator.step:", "volume[0]"),
    ] {
        std::fs::write(&sp, scene(volume, step)).unwrap();
        refused(&["render", s(&sp), "-o", s(&out)], &[field], Some(&out));
        let (_, _, err) = run_murk(&["render", s(&sp), "-o", s(&out)]);
        assert!(!err.contains(not), "{volume}: {err}");
    }
}

/// A one-triangle glTF (data URI) whose node 0 gets `node` and whose
/// scene adds `extra_node` when given (a camera node).
fn triangle_gltf(dir: &Path, node: &str, camera: Option<&str>) -> std::path::PathBuf {
    let (nodes, cams) = match camera {
        Some(c) => (
            format!(",{{\"camera\":0,{c}}}"),
            r#","cameras":[{"type":"perspective","perspective":{"yfov":0.8,"znear":0.1}}]"#,
        ),
        None => (String::new(), ""),
    };
    let list = if camera.is_some() { "[0,1]" } else { "[0]" };
    let json = format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":{list}}}],
"nodes":[{{"mesh":0{node}}}{nodes}]{cams},
"meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}},"indices":1}}]}}],
"buffers":[{{"byteLength":42,"uri":"data:application/octet-stream;base64,AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAAAAABAAIA"}}],
"bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":36}},{{"buffer":0,"byteOffset":36,"byteLength":6}}],
"accessors":[{{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}},
{{"bufferView":1,"componentType":5123,"count":3,"type":"SCALAR"}}]}}"#
    );
    let p = dir.join("t.gltf");
    std::fs::write(&p, json).unwrap();
    p
}

/// A direct glTF render names what is wrong, not the light or camera murk
/// derives from it: far vertices, a far camera, bounds too big to key-light.
fn direct_gltf_names_the_source_of_huge_values() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.exr");
    for (node, camera, needles) in [
        (r#","scale":[1e30,1e30,1e30]"#, None, &["vertex"][..]),
        (r#","translation":[1e38,0,0]"#, None, &["vertex"][..]),
        (
            r#","scale":[1e11,1e11,1e11]"#,
            None,
            &["meshes", "key light"][..],
        ),
        ("", Some(r#""translation":[0,0,1e20]"#), &["camera"][..]),
    ] {
        let g = triangle_gltf(dir.path(), node, camera);
        let args = [
            "render",
            s(&g),
            "-o",
            s(&out),
            "--width",
            "8",
            "--height",
            "8",
        ];
        refused(&args, needles, Some(&out));
        let (_, _, err) = run_murk(&args);
        assert!(!err.contains("light[0]"), "{node}: {err}");
    }
    let g = triangle_gltf(dir.path(), "", Some(r#""translation":[0.3,0.3,3]"#));
    let (code, _, err) = run_murk(&["render", s(&g), "-o", s(&out), "--width", "8"]);
    assert_eq!(code, 0, "{err}");
}

/// Found by the long fuzz campaign: a prim name that is not an identifier
/// sent openusd 0.6 into unbounded recursion (a stack overflow, abort).
#[cfg(feature = "usd")]
fn usd_prim_names_that_are_not_identifiers_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("s.usda");
    for name in ["ke}", "k e", "1a", "a-b"] {
        let text = TRI_USDA.replace("\"tri\"", &format!("{name:?}"));
        std::fs::write(&p, &text).unwrap();
        let opts = murk::import::usd::UsdOptions::default();
        let e = murk::import::usd::load_stage(&p, &opts)
            .unwrap_err()
            .to_string();
        assert!(e.contains("prim name"), "{name}: {e}");
        refused(&["info", s(&p)], &["/World/", "prim name"], None);
    }
}

/// Found by the long fuzz campaign: an xformOpOrder entry that is not a
/// property name made openusd 0.6 loop forever looking for its parent path.
#[cfg(feature = "usd")]
fn usd_xform_op_names_that_are_not_identifiers_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("s.usda");
    for op in ["xfor}Op:translate", "xformOp:", "a b"] {
        let text = TRI_USDA.replace(
            "int[] faceVertexIndices = [0, 1, 2]",
            &format!(
                "int[] faceVertexIndices = [0, 1, 2]\n        \
                 double3 xformOp:translate = (1, 2, 3)\n        \
                 uniform token[] xformOpOrder = [{op:?}]"
            ),
        );
        std::fs::write(&p, &text).unwrap();
        refused(
            &["info", s(&p)],
            &["/World/tri.xformOpOrder", "transform op"],
            None,
        );
    }
}
