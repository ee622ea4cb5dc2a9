//! Emissive meshes as lights (docs/user/lights.md#emissive-meshes): a quad
//! of radiance L against the rect light of the same radiance and place and
//! against the closed form (1 − T)·L·Ω/(4π) of the thin box
//! (tests/it/light_area.rs), in single scattering and volpath; the camera
//! sees the front face only; glTF emissiveFactor × emissive strength; USD
//! emissiveColor; bad input; Mitsuba 3 under the same emitting quad.

use std::f64::consts::PI;
use std::path::Path;

use serde_json::json;

use crate::light_area::{mitsuba_image, mitsuba_medium, thin_box_scattering};
use crate::support::gltf::{Gltf, TRIANGLES};
use crate::support::*;
use crate::support::{trial, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(emissive_quad_matches_the_rect_light_in_single_scattering),
        trial!(emissive_quad_matches_the_rect_light_in_volpath),
        trial!(camera_sees_the_front_face_only),
        trial!(linked_emission_lights_only_its_link),
        trial!(gltf_emissive_strength_lights_a_thin_box),
        trial!(bad_emission_names_mesh_and_field),
        trial!(volpath_under_an_emissive_quad_agrees_with_mitsuba3, Mitsuba),
        #[cfg(feature = "usd")]
        trial!(usd_emissive_color_is_a_light),
    ]
}

const L: f64 = 5.0;
/// The quad: half sides a × b at z = D over the box, facing −Z.
const A: f64 = 1.5;
const B: f64 = 1.0;
const D: f64 = 2.0;

/// Counter-clockwise seen from below (normal −Z), split into two triangles.
const QUAD: [[f32; 3]; 4] = [
    [-1.5, -1.0, 2.0],
    [-1.5, 1.0, 2.0],
    [1.5, 1.0, 2.0],
    [1.5, -1.0, 2.0],
];

fn write_quad_obj(dir: &Path) {
    let mut s = String::from("o lamp\n");
    for v in QUAD {
        s += &format!("v {} {} {}\n", v[0], v[1], v[2]);
    }
    s += "f 1 2 3\nf 1 3 4\n";
    std::fs::write(dir.join("quad.obj"), s).unwrap();
}

fn rect() -> String {
    format!(
        "kind = \"rect\"\nsize = [{}, {}]\nintensity = {L}\ntransform = {{ translate = [0, 0, {D}] }}",
        2.0 * A,
        2.0 * B
    )
}

/// The emissive quad as a `[[mesh]]` (black, so it only emits), after a
/// `[[light]]` table that `toml` ends with.
fn with_quad(toml: &str) -> String {
    // The thin box's scene ends in an open [[light]]: give it no power.
    format!(
        "{toml}kind = \"point\"\nposition = [0, 0, 50]\nintensity = [0, 0, 0]\n\
         [[mesh]]\nfile = \"quad.obj\"\nmaterial = {{ kind = \"diffuse\", color = [0, 0, 0] }}\n\
         emission = {{ intensity = {L} }}\n"
    )
}

fn parse_in(dir: &Path, toml: &str) -> murk::scene::Scene {
    murk::import::scene_file::parse_scene(toml, &dir.join("s.toml"), dir).expect("scene parses")
}

fn mean_beauty(f: &murk::film::Film) -> f64 {
    f.pixels.iter().map(|p| p.beauty.x as f64).sum::<f64>() / f.pixels.len() as f64
}

fn emissive_quad_matches_the_rect_light_in_single_scattering() {
    let dir = tempfile::tempdir().unwrap();
    write_quad_obj(dir.path());
    let single = "kind = \"single\"\nstep = 0.01";
    let omega = 4.0 * (A * B / ((A * A + D * D) * (B * B + D * D)).sqrt()).asin();
    let closed = |f: &murk::film::Film| {
        f.pixels
            .iter()
            .map(|p| (1.0 - p.transmittance.x as f64) * L * omega / (4.0 * PI))
            .sum::<f64>()
            / f.pixels.len() as f64
    };
    let mesh = render_scene(
        &parse_in(
            dir.path(),
            &with_quad(&thin_box_scattering(0.01, "", single)),
        ),
        256,
        3,
        None,
    );
    let light = render_scene(
        &scene(&thin_box_scattering(0.01, &rect(), single)),
        4,
        3,
        None,
    );
    let (m, r, c) = (mean_beauty(&mesh), mean_beauty(&light), closed(&mesh));
    eprintln!(
        "Ω {omega:.5} sr: mesh {m:.6e}, rect light {r:.6e}, closed form {c:.6e} ({:+.3} %)",
        (m / c - 1.0) * 100.0
    );
    assert!((m / c - 1.0).abs() < 0.01, "mesh {m} vs closed form {c}");
    assert!((m / r - 1.0).abs() < 0.01, "mesh {m} vs rect {r}");
}

/// Multiple scattering in a thicker box: NEE towards the mesh, MIS-weighted
/// against paths that hit it, against the rect light (no double counting:
/// the means agree).
fn emissive_quad_matches_the_rect_light_in_volpath() {
    let dir = tempfile::tempdir().unwrap();
    write_quad_obj(dir.path());
    let thick = |light: &str| {
        thin_box_scattering(10.0, light, "kind = \"volpath\"\nmax_depth = 8")
            .replace("width = 2\nheight = 2", "width = 1\nheight = 1")
    };
    let spp = 20_000;
    let mesh = render_scene(&parse_in(dir.path(), &with_quad(&thick(""))), spp, 3, None);
    let light = render_scene(&scene(&thick(&rect())), spp, 3, None);
    let (m, r) = (mean_beauty(&mesh), mean_beauty(&light));
    eprintln!(
        "volpath: mesh {m:.6e}, rect light {r:.6e}, ratio {:.4}",
        m / r
    );
    assert!((m / r - 1.0).abs() < 0.02, "mesh {m} vs rect {r}");
}

fn camera_sees_the_front_face_only() {
    let dir = tempfile::tempdir().unwrap();
    write_quad_obj(dir.path());
    for integ in ["single", "volpath"] {
        for (from, want) in [(-5.0, L), (9.0, 0.0)] {
            let toml = format!(
                "[camera]\nfrom = [0, 0, {from}]\nto = [0, 0, 2]\nup = [0, 1, 0]\nfov = 10\n\
                 [film]\nwidth = 2\nheight = 2\n[integrator]\nkind = \"{integ}\"\n[[light]]\n"
            );
            let f = render_scene(&parse_in(dir.path(), &with_quad(&toml)), 4, 1, None);
            for p in &f.pixels {
                assert!(
                    (p.beauty.x as f64 - want).abs() < 1e-5 && p.emission.x == p.beauty.x,
                    "{integ} from z = {from}: beauty {:?} emission {:?}",
                    p.beauty,
                    p.emission
                );
            }
        }
    }
}

/// `link_exclude` on the emission leaves the box unlit, exactly, in both
/// integrators (no shadow ray either); linking it back lights it.
fn linked_emission_lights_only_its_link() {
    let dir = tempfile::tempdir().unwrap();
    write_quad_obj(dir.path());
    for integ in ["kind = \"single\"", "kind = \"volpath\""] {
        let base = with_quad(&thin_box_scattering(4.0, "", integ));
        let render = |emission: &str| {
            let toml = base.replace(&format!("emission = {{ intensity = {L} }}"), emission);
            render_scene(&parse_in(dir.path(), &toml), 16, 3, None)
        };
        let off = render(&format!(
            "emission = {{ intensity = {L}, link_exclude = [\"volume0\"] }}"
        ));
        assert!(
            off.pixels.iter().all(|p| p.beauty == murk::Rgb::ZERO),
            "{integ}: lit"
        );
        let on = render(&format!(
            "emission = {{ intensity = {L}, link = [\"volume0\"] }}"
        ));
        assert!(mean_beauty(&on) > 0.0, "{integ}: unlit");
    }
}

fn emissive_gltf(dir: &Path, strength: f64) -> std::path::PathBuf {
    let mut g = Gltf::default();
    let mesh = g.mesh(&QUAD, Some(&[0, 1, 2, 0, 2, 3]), TRIANGLES, Some(0));
    g.write(
        dir,
        "lamp.gltf",
        json!({
            "extensionsUsed": ["KHR_materials_emissive_strength"],
            "materials": [{
                "name": "lamp",
                "pbrMetallicRoughness": {"baseColorFactor": [0, 0, 0, 1]},
                "emissiveFactor": [1.0, 0.5, 0.25],
                "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": strength}}
            }],
            "nodes": [{"mesh": mesh, "name": "lamp"}],
            "scenes": [{"nodes": [0]}],
            "scene": 0
        }),
    )
}

fn gltf_emissive_strength_lights_a_thin_box() {
    let dir = tempfile::tempdir().unwrap();
    emissive_gltf(dir.path(), 4.0);
    let toml = format!(
        "{}kind = \"point\"\nposition = [0, 0, 50]\nintensity = [0, 0, 0]\n[[mesh]]\nfile = \"lamp.gltf\"\n",
        thin_box_scattering(0.01, "", "kind = \"single\"\nstep = 0.01")
    );
    let sc = parse_in(dir.path(), &toml);
    assert_eq!(sc.meshes[0].emission, [4.0, 2.0, 1.0]);
    assert!(matches!(
        sc.lights[1],
        murk::scene::LightSettings::Mesh { mesh: 0 }
    ));
    assert_eq!(
        sc.light_name(1).0,
        sc.meshes[0].name,
        "named after its mesh"
    );
    let f = render_scene(&sc, 256, 3, None);
    let omega = 4.0 * (A * B / ((A * A + D * D) * (B * B + D * D)).sqrt()).asin();
    for (c, l) in [4.0f64, 2.0, 1.0].into_iter().enumerate() {
        let (mut got, mut want) = (0.0, 0.0);
        for p in &f.pixels {
            got += p.beauty.to_array()[c] as f64;
            want += (1.0 - p.transmittance.to_array()[c] as f64) * l * omega / (4.0 * PI);
        }
        eprintln!("channel {c}: murk {got:.6e}, closed form {want:.6e}");
        assert!(
            (got / want - 1.0).abs() < 0.01,
            "channel {c}: {got} vs {want}"
        );
    }
}

fn bad_emission_names_mesh_and_field() {
    let dir = tempfile::tempdir().unwrap();
    write_quad_obj(dir.path());
    let base = with_quad(&thin_box_scattering(0.01, "", "kind = \"single\""));
    for (bad, needle) in [
        (
            "emission = { intensity = nan }",
            "mesh[0].emission.intensity",
        ),
        (
            "emission = { intensity = -1 }",
            "mesh[0].emission.intensity",
        ),
        (
            "emission = { color = [1, inf, 0] }",
            "mesh[0].emission.color",
        ),
        ("emission = { exposure = 100 }", "mesh[0].emission.exposure"),
        ("emission = { colour = [1, 1, 1] }", "colour"),
    ] {
        let toml = base.replace(&format!("emission = {{ intensity = {L} }}"), bad);
        let e =
            murk::import::scene_file::parse_scene(&toml, &dir.path().join("s.toml"), dir.path())
                .expect_err(bad)
                .to_string();
        assert!(e.contains(needle) && !e.contains('\n'), "{bad}: {e}");
    }
    emissive_gltf(dir.path(), -2.0);
    let toml = format!(
        "{}kind = \"point\"\nposition = [0, 0, 50]\nintensity = [0, 0, 0]\n[[mesh]]\nfile = \"lamp.gltf\"\n",
        thin_box_scattering(0.01, "", "kind = \"single\"")
    );
    let e = murk::import::scene_file::parse_scene(&toml, &dir.path().join("s.toml"), dir.path())
        .expect_err("negative strength")
        .to_string();
    assert!(
        e.contains("lamp.gltf")
            && e.contains("KHR_materials_emissive_strength.emissiveStrength")
            && !e.contains('\n'),
        "{e}"
    );
}

/// The emitting quad 2.5 above a homogeneous cube, facing it (as
/// light_area's Mitsuba rect), in both renderers' volpath.
fn volpath_under_an_emissive_quad_agrees_with_mitsuba3() {
    let py = need(Peer::Mitsuba);
    let dir = tempfile::tempdir().unwrap();
    // Counter-clockwise seen from below: normal −Y, towards the cube.
    let obj = dir.path().join("lamp.obj");
    std::fs::write(
        &obj,
        "v -1 2.5 -0.75\nv 1 2.5 -0.75\nv 1 2.5 0.75\nv -1 2.5 0.75\nf 1 2 3\nf 1 3 4\n",
    )
    .unwrap();
    let (w, spp) = (4u32, 16384u32);
    let mi = mitsuba_image(&py, dir.path(), &format!("obj:{}", obj.display()), w, spp);
    let toml = format!(
        "{}[[mesh]]\nfile = \"lamp.obj\"\nmaterial = {{ kind = \"diffuse\", color = [0, 0, 0] }}\n\
         emission = {{ intensity = 3 }}\n",
        mitsuba_medium(w)
    );
    let film = render_scene(&parse_in(dir.path(), &toml), spp, 1, None);
    let (ratio, rel_rmse) = beauty_against(&film, &mi);
    eprintln!(
        "emissive quad: murk / mitsuba mean {ratio:.4}, rel-RMSE {:.2} %",
        rel_rmse * 100.0
    );
    assert!((ratio - 1.0).abs() < 0.01, "means differ: {ratio}");
    assert!(rel_rmse < 0.03, "rel-RMSE {rel_rmse}");
}

#[cfg(feature = "usd")]
fn usd_emissive_color_is_a_light() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("lamp.usda");
    let stage = |emissive: &str| {
        format!(
            r#"#usda 1.0
def Xform "World" {{
    def Mesh "Lamp" (prepend apiSchemas = ["MaterialBindingAPI"]) {{
        point3f[] points = [(-1.5, -1, 2), (-1.5, 1, 2), (1.5, 1, 2), (1.5, -1, 2)]
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        rel material:binding = </World/Looks/Glow>
    }}
    def Scope "Looks" {{
        def Material "Glow" {{
            token outputs:surface.connect = </World/Looks/Glow/Surface.outputs:surface>
            def Shader "Surface" {{
                uniform token info:id = "UsdPreviewSurface"
                color3f inputs:diffuseColor = (0, 0, 0)
                {emissive}
                token outputs:surface
            }}
        }}
    }}
}}
"#
        )
    };
    std::fs::write(&p, stage("color3f inputs:emissiveColor = (2, 1, 0.5)")).unwrap();
    let sc = murk::import::usd::load_stage(&p, &murk::import::usd::UsdOptions::default())
        .expect("stage loads");
    assert_eq!(sc.meshes[0].emission, [2.0, 1.0, 0.5]);
    assert!(matches!(
        sc.lights.last(),
        Some(murk::scene::LightSettings::Mesh { mesh: 0 })
    ));
    assert_eq!(sc.light_name(sc.lights.len() - 1).0, "/World/Lamp");
    std::fs::write(&p, stage("color3f inputs:emissiveColor = (2, -1, 0.5)")).unwrap();
    let e = murk::import::usd::load_stage(&p, &murk::import::usd::UsdOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("/World/Looks/Glow/Surface.inputs:emissiveColor") && !e.contains('\n'),
        "{e}"
    );
}
