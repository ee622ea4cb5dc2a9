//! UsdLux light links (docs/user/usd.md#light-linking): murk's reading of
//! `collection:lightLink` / `collection:shadowLink` agrees with usd-core's
//! `ComputeMembershipQuery`, and a scene file's links converted to a stage
//! render bit for bit as the scene file does.

use std::path::Path;
use std::process::Command;

use crate::light_linking::two_volumes;
use crate::support::{self, need, s, trial, Peer, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(usd_collections_follow_usd_core, Usd),
        trial!(converted_links_render_as_the_scene_file),
    ]
}

const MESHES: [&str; 4] = ["/World/fx/a", "/World/fx/b/m", "/World/fx/b/c", "/World/d"];

/// A stage of four quads in a hierarchy and three lights whose
/// collections use includeRoot (authored and fallback), includes and
/// excludes at different depths.
fn stage() -> String {
    let quad = |name: &str, z: f32, body: &str| {
        format!(
            "def Mesh \"{name}\" {{\n    point3f[] points = [(-1, -1, {z}), (1, -1, {z}), (1, 1, {z}), (-1, 1, {z})]\n    \
             int[] faceVertexCounts = [4]\n    int[] faceVertexIndices = [0, 1, 2, 3]\n{body}}}\n"
        )
    };
    let b = format!(
        "def Xform \"b\" {{\n{}{}}}\n",
        quad("m", 0.2, ""),
        quad("c", 0.3, "")
    );
    format!(
        r#"#usda 1.0
(
    upAxis = "Y"
    metersPerUnit = 1
)
def Xform "World" {{
    def Xform "fx" {{
{a}{b}    }}
{d}    def SphereLight "L0" {{
        float inputs:intensity = 5
        uniform bool collection:lightLink:includeRoot = 0
        rel collection:lightLink:includes = [</World/fx>]
        rel collection:lightLink:excludes = [</World/fx/b>]
        rel collection:shadowLink:excludes = [</World/d>]
        double3 xformOp:translate = (0, 0, 3)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }}
    def SphereLight "L1" {{
        float inputs:intensity = 5
        rel collection:lightLink:includes = [</World/fx/b/c>]
        rel collection:lightLink:excludes = [</World/fx>]
        uniform bool collection:shadowLink:includeRoot = 0
        rel collection:shadowLink:includes = [</World/fx/b>, </World/nothing>]
        double3 xformOp:translate = (0, 1, 3)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }}
    def SphereLight "L2" {{
        float inputs:intensity = 5
        double3 xformOp:translate = (1, 0, 3)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }}
}}
"#,
        a = quad("a", 0.0, ""),
        d = quad("d", -0.2, ""),
    )
}

fn usd_collections_follow_usd_core() {
    let py = need(Peer::Usd);
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("links.usda");
    std::fs::write(&p, stage()).unwrap();
    // usd-core's answer: per light, link and shadow link, per mesh.
    let script = format!(
        "import sys\nfrom pxr import Usd, UsdLux\nst = Usd.Stage.Open(sys.argv[1])\n\
         for l in ['/World/L0', '/World/L1', '/World/L2']:\n\
         \x20   api = UsdLux.LightAPI(st.GetPrimAtPath(l))\n\
         \x20   for c in [api.GetLightLinkCollectionAPI(), api.GetShadowLinkCollectionAPI()]:\n\
         \x20       q = c.ComputeMembershipQuery()\n\
         \x20       print(''.join('1' if q.IsPathIncluded(m) else '0' for m in {MESHES:?}))\n"
    );
    let o = Command::new(&py)
        .arg("-c")
        .arg(&script)
        .arg(&p)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let pxr: Vec<String> = String::from_utf8(o.stdout)
        .unwrap()
        .lines()
        .map(str::to_string)
        .collect();
    let scene = murk::import::usd::load_stage(&p, &Default::default()).unwrap();
    // Surface id of each of MESHES.
    let ids: Vec<u32> = MESHES
        .iter()
        .map(|n| {
            let i = scene.meshes.iter().position(|m| m.name == *n);
            i.unwrap_or_else(|| panic!("{n} not read")) as u32
        })
        .collect();
    let links = murk::light::link::LightLinks::new(&scene);
    let mut murk = Vec::new();
    for j in 0..3 {
        let bits = |f: &dyn Fn(u32) -> bool| {
            ids.iter()
                .map(|m| if f(*m) { '1' } else { '0' })
                .collect::<String>()
        };
        murk.push(bits(&|m| links.lights_surface(j, m)));
        murk.push(bits(&|m| links.surface_shadows(j, m)));
    }
    assert_eq!(murk, pxr, "murk vs usd-core (per light: link, shadow link)");
    // Not trivially all-in: the links differ from the fallback.
    assert!(pxr.iter().any(|l| l.contains('0')) && pxr.iter().any(|l| l.contains('1')));
    // The include naming no prim is one warning line naming the light and field.
    let w: Vec<&String> = scene
        .warnings
        .iter()
        .filter(|w| w.contains("nothing"))
        .collect();
    assert_eq!(w.len(), 1, "{:?}", scene.warnings);
    assert!(
        w[0].contains("/World/L1.collection:shadowLink:includes"),
        "{w:?}"
    );
}

fn render(input: &Path, out: &Path) {
    let (code, _, err) = support::run_murk(&["render", s(input), "-o", s(out), "--light-groups"]);
    assert_eq!(code, 0, "{err}");
}

fn converted_links_render_as_the_scene_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for integrator in ["single", "volpath"] {
        let toml = two_volumes(
            integrator,
            "link = [\"smoke\"]\nshadow_link_exclude = [\"fog\"]",
            "link_exclude = [\"smoke\"]",
        );
        let scene = d.join(format!("{integrator}.toml"));
        std::fs::write(&scene, toml).unwrap();
        let usda = d.join(format!("{integrator}.usda"));
        let (code, _, err) = support::run_murk(&["convert", s(&scene), s(&usda)]);
        assert_eq!(code, 0, "{err}");
        let text = std::fs::read_to_string(&usda).unwrap();
        assert!(
            text.contains("rel collection:lightLink:includes = [</World/Volumes/smoke>]"),
            "{text}"
        );
        let (a, b) = (d.join("a.exr"), d.join("b.exr"));
        render(&scene, &a);
        render(&usda, &b);
        support::assert_same_channels(&a, &b);
    }
}
