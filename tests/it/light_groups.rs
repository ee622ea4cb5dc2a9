//! Light groups (docs/user/outputs.md#light-groups): `<aov>.<group>` layers of every lit AOV add up
//! to the AOV per pixel, bit for bit; moving one light changes only its own
//! layers; `[[light]] name/group` and the reserved names.

use std::path::Path;

use murk::output::exr_read::{read_exr, ExrImage};

use crate::support::{self, trial, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(single_groups_sum_to_each_lit_aov),
        trial!(volpath_groups_sum_to_each_lit_aov),
        trial!(emission_integrator_groups_only_the_surface),
        trial!(moving_a_light_changes_only_its_layers),
        trial!(lights_sharing_a_group_share_a_layer),
        trial!(light_names_default_and_bad_groups_are_refused),
        trial!(usd_lights_keep_their_prim_names),
    ]
}

/// A fog box with a diffuse sphere lit by a key spot and a fill point
/// light (`fill_at`), rendered with `integrator` through the CLI.
fn render(dir: &Path, name: &str, integrator: &str, fill_at: [f32; 3], extra: &str) -> ExrImage {
    let sphere = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/meshes/sphere.obj");
    let toml = format!(
        r#"
[camera]
from = [0.0, 1.0, -6.0]
to = [0.0, 0.0, 0.0]
fov = 45

[film]
width = 24
height = 20
spp = 2
light_groups = true

[integrator]
kind = "{integrator}"
step = 0.15
max_depth = 3

[[volume]]
kind = "homogeneous"
name = "fog"
min = [-3, -2, -3]
max = [3, 3, 3]
sigma_a = [0.02, 0.03, 0.04]
sigma_s = [0.12, 0.1, 0.08]

[[mesh]]
file = "{sphere}"
transform = {{ scale = [0.8, 0.8, 0.8] }}
material = {{ kind = "diffuse", color = [0.7, 0.5, 0.3] }}

[[light]]
kind = "spot"
name = "key"
from = [0.0, 2.8, 0.0]
to = [0.0, -2.0, 0.0]
intensity = [30.0, 30.0, 30.0]

[[light]]
kind = "point"
name = "fill"
position = {fill_at:?}
intensity = [6.0, 5.0, 4.0]
{extra}
"#,
        sphere = sphere.display()
    );
    let toml = match extra.starts_with("#nogroups") {
        true => toml.replace("light_groups = true", "light_groups = false"),
        false => toml,
    };
    let toml = match extra.starts_with("#all") {
        true => toml.replace("max_depth = 3", "max_depth = 3\nlight_strategy = \"all\""),
        false => toml,
    };
    let scene = dir.join(format!("{name}.toml"));
    std::fs::write(&scene, toml).unwrap();
    let out = dir.join(format!("{name}.exr"));
    let (code, _, err) = support::run_murk(&[
        "render",
        scene.to_str().unwrap(),
        "--asset-root",
        support::FIXTURES,
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    read_exr(&out).unwrap()
}

fn ch<'a>(img: &'a ExrImage, name: &str) -> &'a [f32] {
    img.channel(name)
        .unwrap_or_else(|| panic!("no channel {name} in {:?}", img.layers()))
}

/// Every lit layer of `img` equals the sum of its `groups`, per pixel.
fn assert_groups_sum(img: &ExrImage, aovs: &[&str], groups: &[&str]) {
    for aov in aovs {
        for c in ["R", "G", "B"] {
            let total = ch(img, &format!("{aov}.{c}"));
            let layers: Vec<&[f32]> = groups
                .iter()
                .map(|g| ch(img, &format!("{aov}.{g}.{c}")))
                .collect();
            let mut lit = 0;
            for (i, t) in total.iter().enumerate() {
                let sum = layers.iter().fold(0.0f32, |s, l| s + l[i]);
                let ulps = (sum.to_bits() as i64 - t.to_bits() as i64).abs();
                assert!(
                    ulps <= 1,
                    "{aov}.{c} pixel {i}: groups sum to {sum}, layer {t}"
                );
                lit += (*t > 0.0) as usize;
            }
            assert!(lit > 0, "{aov}.{c} is black: the test proves nothing");
        }
    }
}

/// The lit AOVs with groups equal those of a render without (the same
/// contributions summed in another order): no light is lost to the groups.
fn assert_same_as_without_groups(img: &ExrImage, plain: &ExrImage, aovs: &[&str]) {
    for aov in aovs {
        for c in ["R", "G", "B"] {
            let name = format!("{aov}.{c}");
            for (a, b) in ch(img, &name).iter().zip(ch(plain, &name)) {
                assert!(
                    (a - b).abs() <= 1e-5 * b.abs().max(1.0),
                    "{name}: {a} vs {b}"
                );
            }
        }
    }
}

fn single_groups_sum_to_each_lit_aov() {
    let dir = tempfile::tempdir().unwrap();
    let img = render(dir.path(), "s", "single", [2.0, 1.0, -2.0], "");
    assert_groups_sum(&img, &["single_scatter", "surface"], &["key", "fill"]);
    let plain = render_without_groups(dir.path(), "single", "");
    assert_same_as_without_groups(&img, &plain, &["single_scatter", "surface"]);
    // The single integrator has no multiple_scatter, so no groups of it.
    assert!(img.channel("multiple_scatter.key.R").is_none());
}

fn volpath_groups_sum_to_each_lit_aov() {
    let dir = tempfile::tempdir().unwrap();
    // An emissive volume: its light scattered on the way goes to `other`.
    let glow = "[[volume]]\nkind = \"homogeneous\"\nname = \"glow\"\nmin = [-1, 1, -1]\n\
                max = [1, 2, 1]\nsigma_s = [0.5, 0.5, 0.5]\nle = [2.0, 1.0, 0.5]\n";
    let img = render(dir.path(), "v", "volpath", [2.0, 1.0, -2.0], glow);
    let aovs = ["single_scatter", "multiple_scatter", "surface"];
    assert_groups_sum(&img, &aovs, &["key", "fill", "other"]);
    let plain = render_without_groups(dir.path(), "volpath", glow);
    assert_same_as_without_groups(&img, &plain, &aovs);
}

/// `render` with `light_groups = false` (and no group layers).
fn render_without_groups(dir: &Path, integrator: &str, extra: &str) -> ExrImage {
    let img = render(
        dir,
        "plain",
        integrator,
        [2.0, 1.0, -2.0],
        &format!("#nogroups\n{extra}"),
    );
    assert!(img.channel("surface.key.R").is_none());
    img
}

fn emission_integrator_groups_only_the_surface() {
    let dir = tempfile::tempdir().unwrap();
    let img = render(dir.path(), "e", "emission", [2.0, 1.0, -2.0], "");
    assert_groups_sum(&img, &["surface"], &["key", "fill"]);
    assert!(img.channel("single_scatter.key.R").is_none());
}

/// Moving the fill light changes the fill layers and leaves every key
/// layer bit for bit (each sample's light choice does not depend on where
/// the lights are: volpath with every light sampled, since its one-light
/// pick at medium vertices weighs the lights by what they bring there,
/// `integrator/volpath/light_pick.rs`).
fn moving_a_light_changes_only_its_layers() {
    let dir = tempfile::tempdir().unwrap();
    for (integrator, extra) in [("single", ""), ("volpath", "#all")] {
        let a = render(dir.path(), "a", integrator, [2.0, 1.0, -2.0], extra);
        let b = render(dir.path(), "b", integrator, [-2.5, 0.5, -1.0], extra);
        for aov in ["single_scatter", "surface"] {
            for c in ["R", "G", "B"] {
                let key = format!("{aov}.key.{c}");
                let fill = format!("{aov}.fill.{c}");
                assert_eq!(ch(&a, &key), ch(&b, &key), "{integrator}: {key} changed");
                assert_ne!(ch(&a, &fill), ch(&b, &fill), "{integrator}: {fill} did not");
            }
        }
    }
}

/// `group` puts several lights in one layer; the layer list is then the
/// groups, in the order the lights first name them.
fn lights_sharing_a_group_share_a_layer() {
    let dir = tempfile::tempdir().unwrap();
    let extra = r#"
[[light]]
kind = "distant"
name = "sun"
group = "fill"
direction = [0.3, -1.0, 0.2]
L = [0.5, 0.5, 0.5]
"#;
    let img = render(dir.path(), "g", "single", [2.0, 1.0, -2.0], extra);
    assert_groups_sum(&img, &["single_scatter", "surface"], &["key", "fill"]);
    assert!(img.channel("surface.sun.R").is_none());
}

fn light_names_default_and_bad_groups_are_refused() {
    let base = "[camera]\nfrom = [0, 0, -5]\nto = [0, 0, 0]\n[film]\nwidth = 4\nheight = 4\n\
                light_groups = true\n";
    let two = format!(
        "{base}[[light]]\nkind = \"point\"\nposition = [0, 1, 0]\nintensity = [1, 1, 1]\n\
         [[light]]\nkind = \"point\"\nname = \"rim\"\nposition = [0, 2, 0]\nintensity = [1, 1, 1]\n"
    );
    let scene = support::scene(&two);
    assert_eq!(scene.light_name(0), ("light0".into(), "light0".into()));
    assert_eq!(scene.light_name(1), ("rim".into(), "rim".into()));
    let prep = murk::render::Prepared::new(&scene).unwrap();
    assert_eq!(prep.extras.groups, ["light0", "rim"]);
    for (group, why) in [("other", "reserved"), ("a.b", "'.'"), ("", "non-empty")] {
        let toml = format!(
            "{base}[[light]]\nkind = \"point\"\ngroup = {group:?}\nposition = [0, 1, 0]\n\
             intensity = [1, 1, 1]\n"
        );
        let err = murk::render::Prepared::new(&support::scene(&toml))
            .err()
            .expect("refused")
            .to_string();
        assert!(err.contains("light[0].group") && err.contains(why), "{err}");
    }
    // A light's own keys still refuse unknown ones beside name and group.
    let bad = format!(
        "{base}[[light]]\nkind = \"point\"\nname = \"k\"\nposition = [0, 1, 0]\n\
         intensity = [1, 1, 1]\nbogus = 1\n"
    );
    let err = murk::import::scene_file::parse_scene(&bad, Path::new("t.toml"), Path::new("."))
        .unwrap_err()
        .to_string();
    assert!(err.contains("bogus"), "{err}");
}

/// UsdLux lights keep their prim names as light names and groups; a USD
/// mesh is a Cryptomatte object by its prim path.
fn usd_lights_keep_their_prim_names() {
    let dir = tempfile::tempdir().unwrap();
    let stage = r#"#usda 1.0
(
    upAxis = "Y"
    metersPerUnit = 1
)
def Xform "World" {
    def Mesh "Quad" {
        point3f[] points = [(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)]
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
    }
    def SphereLight "Key" {
        float inputs:intensity = 50
        double3 xformOp:translate = (0, 0, 2)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }
    def SphereLight "Rim" {
        float inputs:intensity = 20
        double3 xformOp:translate = (1, 1, -2)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }
}
def Scope "Render" {
    def RenderSettings "Settings" {
        uniform int2 resolution = (8, 8)
        custom int murk:spp = 1
    }
}
"#;
    let p = dir.path().join("s.usda");
    std::fs::write(&p, stage).unwrap();
    let out = dir.path().join("s.exr");
    let (code, _, err) = support::run_murk(&[
        "render",
        p.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--light-groups",
        "--cryptomatte",
    ]);
    assert_eq!(code, 0, "{err}");
    let img = read_exr(&out).unwrap();
    assert_groups_sum(&img, &["surface"], &["Key", "Rim"]);
    let manifest = img
        .attributes
        .iter()
        .find(|(k, v)| k.ends_with("/manifest") && v.contains("/World/Quad"));
    assert!(manifest.is_some(), "{:?}", img.attributes);
}
