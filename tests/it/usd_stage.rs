//! USD stages as Storm and Karma show them: stages usd-core writes
//! (tools/peers/usd_stages.py) render as the scene file that says the same
//! thing in murk's words — shared field prims placed by each Volume,
//! visibility, purpose, active and instanceable prims, volume materials
//! and their bindings, PointInstancers.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::support::usd::info;
use crate::support::{need, run_murk as murk, s, trial, Peer, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(volumes_sharing_a_field_prim_sit_where_each_volume_is, Usd),
        trial!(instanceable_volumes_render_as_their_instances, Usd),
        trial!(volume_materials_map_onto_murks_coefficients, Usd),
        trial!(bindings_murk_cannot_follow_warn_and_keep_the_default, Usd),
        trial!(
            karma_materials_and_field_reads_map_onto_murks_coefficients,
            Usd
        ),
        trial!(point_instancers_place_their_prototypes, Usd),
        trial!(nested_point_instancers_place_each_inner_instance, Usd),
    ]
}

/// `usd_stages.py KIND OUT VDB...` in `d`, the VDBs copied there from the
/// repository's fixtures.
pub(crate) fn make(d: &Path, kind: &str, vdbs: &[&str]) -> PathBuf {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    for v in vdbs {
        std::fs::copy(repo.join("fixtures/vdb").join(v), d.join(v)).unwrap();
    }
    let out = d.join(format!("{kind}.usda"));
    let o = Command::new(need(Peer::Usd))
        .arg(repo.join("tools/peers/usd_stages.py"))
        .arg(kind)
        .arg(&out)
        .args(vdbs.iter().map(|v| format!("./{v}")))
        .current_dir(d)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "usd_stages.py {kind}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    out
}

/// The scene file of `usd_stages.py`'s base stage: its camera (fov across
/// the 27-unit vertical aperture of a 25-unit lens), its normalized sun
/// (E = 2, straight down), 32 × 24 at 4 spp, then `volumes`.
pub(crate) fn base_scene(volumes: &str) -> String {
    let fov = 2.0 * (13.5f64 / 25.0).atan().to_degrees();
    format!(
        r#"
[camera]
from = [0, 0, 8]
to = [0, 0, 7]
fov = {fov}
handedness = "right"
[film]
width = 32
height = 24
spp = 4
[integrator]
kind = "single"
step = 0.05
[[light]]
kind = "distant"
direction = [0, -1, 0]
L = [2, 2, 2]
{volumes}"#
    )
}

/// A `[[volume]]` of `vdb`'s density grid, translated, as murk's default
/// USD volume (white, albedo 1, isotropic).
pub(crate) fn vdb_volume(vdb: &str, at: [f32; 3], extra: &str) -> String {
    format!(
        r#"
[[volume]]
kind = "grid"
density = {{ vdb = "{vdb}", grid = "density" }}
transform = {{ matrix = [1, 0, 0, {}, 0, 1, 0, {}, 0, 0, 1, {}, 0, 0, 0, 1] }}
sigma_a = [0, 0, 0]
sigma_s = [1, 1, 1]
{extra}
"#,
        at[0], at[1], at[2]
    )
}

/// Render `input` to `d/name.exr`.
pub(crate) fn render(d: &Path, input: &Path, name: &str) -> PathBuf {
    let o = d.join(format!("{name}.exr"));
    let (code, _, err) = murk(&["render", s(input), "-o", s(&o)]);
    assert_eq!(code, 0, "{}: {err}", input.display());
    o
}

/// Two renders agree within the noise of the same seed on nearly the same
/// rays (the stage's camera comes from its lens, the scene file's from fov),
/// and the first is lit.
pub(crate) fn assert_alike(a: &Path, b: &Path) {
    let (code, out, _) = murk(&[
        "diff",
        s(a),
        s(b),
        "--fail",
        "0.02",
        "--fail-percent",
        "1",
        "--json",
    ]);
    assert_eq!(code, 0, "{} vs {}: {out}", a.display(), b.display());
    let img = murk::output::exr_read::read_exr(a).unwrap();
    let lit = img.channel("single_scatter.G").unwrap();
    assert!(lit.iter().any(|v| *v > 0.01), "{}: lit", a.display());
}

fn volumes_sharing_a_field_prim_sit_where_each_volume_is() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let stage = make(d, "shared", &["smoke_blob.vdb"]);
    // Left, Right and the render-purpose Volume under a proxy Xform; the
    // hidden, guide, proxy, inactive and under-hidden ones are not read.
    let i = info(&stage, None);
    let mut paths: Vec<&str> = i["volumes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v["path"].as_str().unwrap())
        .collect();
    paths.sort();
    assert_eq!(
        paths,
        ["/World/Fx/Left", "/World/Fx/Right", "/World/Proxy/Render"],
        "{i:#}"
    );
    // The field prim's own transform is ignored, with one warning.
    let w: Vec<&str> = i["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w.as_str().unwrap())
        .collect();
    assert!(
        w.iter()
            .any(|w| w.contains("/World/Fields/density") && w.contains("ignored")),
        "{w:?}"
    );
    let v = |at| vdb_volume("smoke_blob.vdb", at, "");
    let toml = base_scene(&(v([-1.2, 0.0, 0.0]) + &v([1.2, 0.0, 0.0]) + &v([0.0, -1.2, 0.0])));
    let scene = d.join("shared.toml");
    std::fs::write(&scene, toml).unwrap();
    let (a, b) = (render(d, &scene, "toml"), render(d, &stage, "usd"));
    assert_alike(&a, &b);
    // Text info shows each volume's world matrix.
    let (code, out, err) = murk(&["info", s(&stage)]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains(
            "volume /World/Fx/Left (grid)\n  world [1 0 0 -1.2, 0 1 0 0, 0 0 1 0, 0 0 0 1]"
        ),
        "{out}"
    );
}

fn instanceable_volumes_render_as_their_instances() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let stage = make(d, "instanced", &["smoke_blob.vdb"]);
    let i = info(&stage, None);
    assert_eq!(i["volumes"].as_array().unwrap().len(), 2, "{i:#}");
    let v = |at| vdb_volume("smoke_blob.vdb", at, "");
    let scene = d.join("instanced.toml");
    std::fs::write(
        &scene,
        base_scene(&(v([-1.2, 0.0, 0.0]) + &v([1.2, 0.0, 0.0]))),
    )
    .unwrap();
    let (a, b) = (render(d, &scene, "toml"), render(d, &stage, "usd"));
    assert_alike(&a, &b);
}

fn volume_materials_map_onto_murks_coefficients() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let stage = make(d, "materials", &["smoke_blob.vdb"]);
    let i = info(&stage, None);
    let warnings = i["warnings"].to_string();
    assert!(
        warnings.contains("MyStudioVolume")
            && warnings.matches("is not one murk maps").count() == 1,
        "one warning names the unknown shader: {warnings}"
    );
    // Each shader's numbers in scene-file form (σ per unit density):
    // Arnold σt 1 (transparent e⁻¹ over depth 1), albedo scatter_color;
    // PxrVolume σt 1 (densityColor white), albedo diffuseColor; MaterialX
    // the VDF's coefficients and the EDF's colour as Le; Storm's primvars
    // albedo and densityScale; the unknown shader murk's default.
    let v = |at, extra: &str| {
        vdb_volume("smoke_blob.vdb", at, "")
            .replace("sigma_a = [0, 0, 0]\nsigma_s = [1, 1, 1]\n", "")
            + extra
    };
    let volumes = [
        v([-3.0, 0.0, 0.0], "sigma_a = [0.2, 0.4, 0.6]\nsigma_s = [0.8, 0.6, 0.4]\ndensity_scale = 2\nphase = { kind = \"hg\", g = 0.3 }\n"),
        v([-1.0, 0.0, 0.0], "sigma_a = [0.5, 0.3, 0.1]\nsigma_s = [0.5, 0.7, 0.9]\ndensity_scale = 1.5\nphase = { kind = \"hg\", g = -0.2 }\n"),
        v([1.0, 0.0, 0.0], "sigma_a = [0.1, 0.2, 0.3]\nsigma_s = [0.9, 0.8, 0.7]\nle = [0.05, 0.02, 0]\nphase = { kind = \"hg\", g = 0.5 }\n"),
        v([3.0, 0.0, 0.0], "sigma_a = [0.7, 0.5, 0.3]\nsigma_s = [0.3, 0.5, 0.7]\ndensity_scale = 0.5\n"),
        v([0.0, -2.0, 0.0], "sigma_a = [0, 0, 0]\nsigma_s = [1, 1, 1]\n"),
    ];
    let toml = base_scene(&volumes.concat()).replace("width = 32", "width = 48");
    let scene = d.join("materials.toml");
    std::fs::write(&scene, toml).unwrap();
    let (a, b) = (render(d, &scene, "toml"), render(d, &stage, "usd"));
    assert_alike(&a, &b);
    // murk:* attributes still win over the material (a stronger layer).
    let over = "#usda 1.0\n(\n    subLayers = [@./materials.usda@]\n)\nover \"World\" { over \"Fx\" { over \"Arnold\" { over \"Vol\" {\n    custom color3f murk:sigma_s = (0, 0, 0)\n    custom float murk:density_scale = 3\n} } } }\n";
    let overridden = d.join("over.usda");
    std::fs::write(&overridden, over).unwrap();
    let i = info(&overridden, None);
    let arnold = &i["volumes"][0];
    assert_eq!(arnold["path"], "/World/Fx/Arnold/Vol");
    assert_eq!(
        arnold["murk"]["sigma_s"],
        serde_json::json!([0.0, 0.0, 0.0])
    );
    assert_eq!(arnold["murk"]["density_scale"], 3.0);
    assert_eq!(arnold["material"]["id"], "arnold:standard_volume");
}

fn karma_materials_and_field_reads_map_onto_murks_coefficients() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let stage = make(d, "karma", &["smoke_blob.vdb", "dcc_houdini_fire.vdb"]);
    let i = info(&stage, None);
    assert_eq!(i["warnings"], serde_json::json!([]), "no warnings");
    // MaterialX coefficients wired to field reads (σs = density, σa =
    // 0.25 × density), a kma_volume whose scattering is a Material input
    // (2) × density, and the Karma Pyro Shader's interface (σt =
    // densityscale with albedo smokecolor).
    let v = |at, extra: &str| {
        vdb_volume("smoke_blob.vdb", at, "")
            .replace("sigma_a = [0, 0, 0]\nsigma_s = [1, 1, 1]\n", "")
            + extra
    };
    let volumes = [
        v([-3.0, 0.0, 0.0], "sigma_a = [0.25, 0.25, 0.25]\nsigma_s = [1, 1, 1]\nphase = { kind = \"hg\", g = 0.3 }\n"),
        v([-1.0, 0.0, 0.0], "sigma_a = [0, 0, 0]\nsigma_s = [2, 2, 2]\nphase = { kind = \"hg\", g = -0.2 }\n"),
        v([1.0, 0.0, 0.0], "sigma_a = [0.1, 0.4, 0.7]\nsigma_s = [0.9, 0.6, 0.3]\ndensity_scale = 1.5\nphase = { kind = \"hg\", g = 0.2 }\n"),
    ];
    let toml = base_scene(&volumes.concat()).replace("width = 32", "width = 48");
    let scene = d.join("karma.toml");
    std::fs::write(&scene, toml).unwrap();
    // The fire volume is out of frame.
    let (a, b) = (render(d, &scene, "toml"), render(d, &stage, "usd"));
    assert_alike(&a, &b);
    // Fire on: blackbody from the temperature grid, Houdini's units, ×
    // fireintscale.
    let fire = &i["volumes"][3];
    assert_eq!(fire["path"], "/World/Fx/Fire");
    let e = &fire["murk"]["emission"];
    assert_eq!(
        (&e["kind"], &e["grid"], &e["fire"], &e["intensity"]),
        (
            &serde_json::json!("blackbody"),
            &serde_json::json!("temperature"),
            &serde_json::json!("houdini"),
            &serde_json::json!(4.0)
        ),
        "{e}"
    );
    // What murk cannot evaluate gets one line each, naming the input: a
    // texture feeding a coefficient, and the pyro's fire ramp.
    let over = "#usda 1.0\n(\n    subLayers = [@./karma.usda@]\n)\n\
        over \"World\" { over \"Looks\" {\n\
        over \"Mtlx\" { def Shader \"tex\" { uniform token info:id = \"ND_image_vector3\"\n\
        vector3f outputs:out }\n\
        over \"vdf\" { vector3f inputs:scattering.connect = </World/Looks/Mtlx/tex.outputs:out> } }\n\
        over \"Fire\" { over \"kma_pyroshader1\" { int inputs:firecolormode = 0 } } } }\n";
    let overridden = d.join("over.usda");
    std::fs::write(&overridden, over).unwrap();
    let i = info(&overridden, None);
    let w: Vec<String> = i["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w.as_str().unwrap().to_string())
        .collect();
    assert_eq!(w.len(), 2, "{w:?}");
    assert!(
        w.iter()
            .any(|l| l.contains("/World/Looks/Mtlx/vdf.inputs:scattering")
                && l.contains("ND_image_vector3")
                && l.contains("does not evaluate")),
        "{w:?}"
    );
    assert!(
        w.iter()
            .any(|l| l.contains("/World/Looks/Fire/kma_pyroshader1") && l.contains("ramp")),
        "{w:?}"
    );
}

fn bindings_murk_cannot_follow_warn_and_keep_the_default() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let stage = make(d, "bad_materials", &["smoke_blob.vdb"]);
    let o = d.join("bad.exr");
    let (code, _, err) = murk(&["render", s(&stage), "-o", s(&o), "--spp", "1"]);
    assert_eq!(code, 0, "{err}");
    let lines: Vec<&str> = err.lines().filter(|l| l.contains("warning")).collect();
    assert_eq!(lines.len(), 2, "{err}");
    assert!(
        lines
            .iter()
            .any(|l| l.contains("/World/Missing") && l.contains("/World/Looks/Gone")),
        "{err}"
    );
    assert!(
        lines
            .iter()
            .any(|l| l.contains("/World/Looks/Loop") && l.contains("loop")),
        "{err}"
    );
    let i = info(&stage, None);
    for v in i["volumes"].as_array().unwrap() {
        assert_eq!(
            v["murk"]["sigma_s"],
            serde_json::json!([1.0, 1.0, 1.0]),
            "{v}"
        );
    }
}

fn point_instancers_place_their_prototypes() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let stage = make(d, "instancer", &["smoke_blob.vdb"]);
    // Frame 2: instance 0 moved (time-sampled positions), instance 1 turned
    // 90° about +Z, instance 2 at half scale, instance 3 the mesh,
    // instance 4 hidden (invisibleIds); the prototypes themselves not
    // rendered. World = instancer (y −0.5) × T × R × S × prototype (x −0.5).
    let i = info(&stage, Some(2.0));
    let vols = i["volumes"].as_array().unwrap();
    assert_eq!(vols.len(), 3, "{i:#}");
    let meshes = i["meshes"].as_array().unwrap();
    assert_eq!(meshes.len(), 1, "{i:#}");
    assert_eq!(meshes[0]["path"], "/World/Scatter/instance_3/Tri");
    let v = |at: [f32; 3], m: &str| {
        vdb_volume("smoke_blob.vdb", at, "").replace(
            &format!(
                "matrix = [1, 0, 0, {}, 0, 1, 0, {}, 0, 0, 1, {}, 0, 0, 0, 1]",
                at[0], at[1], at[2]
            ),
            &format!("matrix = {m}"),
        )
    };
    let volumes = [
        v(
            [0.0; 3],
            "[1, 0, 0, -3, 0, 1, 0, -0.5, 0, 0, 1, 0, 0, 0, 0, 1]",
        ),
        v(
            [0.0; 3],
            "[0, -1, 0, 0, 1, 0, 0, -1, 0, 0, 1, 0, 0, 0, 0, 1]",
        ),
        v(
            [0.0; 3],
            "[0.5, 0, 0, 1.75, 0, 0.5, 0, -0.5, 0, 0, 0.5, 0, 0, 0, 0, 1]",
        ),
    ];
    let scene = d.join("instancer.toml");
    std::fs::write(&scene, base_scene(&volumes.concat())).unwrap();
    let a = render(d, &scene, "toml");
    let o = d.join("usd.exr");
    let (code, _, err) = murk(&["render", s(&stage), "-o", s(&o), "--frame", "2"]);
    assert_eq!(code, 0, "{err}");
    // The volumes' layers as the scene file's; the triangle instance is in
    // the stage only (its surface layer), beside them, in the sun's plane.
    for layer in ["single_scatter", "transmittance"] {
        let (code, out, err) = murk(&[
            "diff",
            s(&a),
            s(&o),
            "--layer",
            layer,
            "--fail",
            "0.02",
            "--fail-percent",
            "1",
            "--json",
        ]);
        assert_eq!(code, 0, "{layer}: {out}{err}");
    }
    let img = murk::output::exr_read::read_exr(&o).unwrap();
    // Its depth: 8, the camera's distance to the plane z = 0.
    let z = img.channel("Z").unwrap();
    assert!(
        z.iter().any(|v| (*v - 8.0).abs() < 1e-3),
        "the mesh instance renders"
    );
    // An index past the prototypes is refused, naming the attribute.
    let bad = make(d, "bad_instancer", &["smoke_blob.vdb"]);
    let (code, _, err) = murk(&["render", s(&bad), "-o", s(&d.join("x.exr"))]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("/World/Scatter.protoIndices") && err.contains("outside the 2 prototypes"),
        "{err}"
    );
}

fn nested_point_instancers_place_each_inner_instance() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // Two rows (one turned 90°) of an inner instancer's two clouds: the
    // four volumes of one flat instancer, placed by hand.
    let nested = make(d, "nested", &["smoke_blob.vdb"]);
    let flat = make(d, "nested_flat", &["smoke_blob.vdb"]);
    let i = info(&nested, None);
    let paths: Vec<&str> = i["volumes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v["path"].as_str().unwrap())
        .collect();
    assert_eq!(
        paths,
        [
            "/World/Rows/instance_0/Row/Pair/instance_0/Cloud",
            "/World/Rows/instance_0/Row/Pair/instance_1/Cloud",
            "/World/Rows/instance_1/Row/Pair/instance_0/Cloud",
            "/World/Rows/instance_1/Row/Pair/instance_1/Cloud",
        ]
    );
    assert_eq!(i["warnings"], serde_json::json!([]));
    assert_alike(&render(d, &nested, "nested"), &render(d, &flat, "flat"));
    // A prototype that holds an instancer of itself is refused, not
    // recursed into for ever.
    let cycle = d.join("cycle.usda");
    std::fs::write(
        &cycle,
        "#usda 1.0\ndef PointInstancer \"A\" {\n    rel prototypes = </A/Protos/P>\n\
         int[] protoIndices = [0]\n    point3f[] positions = [(0, 0, 0)]\n\
         def Scope \"Protos\" { def Xform \"P\" { def PointInstancer \"B\" {\n\
         rel prototypes = </A/Protos/P>\n    int[] protoIndices = [0]\n\
         point3f[] positions = [(0, 0, 0)]\n} } }\n}\n",
    )
    .unwrap();
    let (code, _, err) = murk(&["info", s(&cycle)]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("nested more than 8 deep"), "{err}");
}
