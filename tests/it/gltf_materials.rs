//! glTF as authored (docs/user/gltf.md#materials-and-extensions): the KHR material extensions murk maps, the
//! warnings and errors for what it cannot render, required and unread
//! extensions, strips and fans, bad accessors and nodes, orthographic
//! cameras, the direct render's flags and `murk info`'s lines.

use std::path::Path;

use crate::support::gltf::{sphere_scene, Gltf, TRIANGLES, TRIANGLE_FAN, TRIANGLE_STRIP};
use glam::Affine3A;
use murk::bssrdf::inversion::total_reflectance;
use murk::import::gltf::load_gltf;
use murk::output::exr_read::read_exr;
use murk::scene::{Material, Projection};
use serde_json::{json, Value};

use crate::support::run_murk as murk;

use crate::support::{self, s, trial, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(diffuse_transmission_in_a_volume_renders_subsurface),
        trial!(volume_scatter_splits_the_extinction_and_extras_win),
        trial!(what_murk_cannot_render_is_opaque_with_a_warning),
        trial!(bad_material_values_are_errors_naming_the_field),
        trial!(unread_extensions_warn_on_render_and_info_and_unhonoured_required_ones_fail),
        trial!(strips_and_fans_are_triangulated),
        trial!(bad_accessors_and_singular_nodes_are_errors_not_panics),
        trial!(orthographic_gltf_camera_and_direct_render_size),
        trial!(direct_gltf_flags_and_info_lights),
    ]
}

fn translucent(extra_ext: Value) -> Value {
    let mut ext = json!({
        "KHR_materials_diffuse_transmission": {"diffuseTransmissionFactor": 1.0},
        "KHR_materials_volume": {"thicknessFactor": 1.0, "attenuationDistance": 0.2,
                                 "attenuationColor": [0.5, 0.4, 0.3]}
    });
    if let Value::Object(x) = extra_ext {
        for (k, v) in x {
            ext[k] = v;
        }
    }
    json!({"name": "wax", "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.6, 0.4, 1.0]},
           "extensions": ext})
}

const USED: [&str; 2] = ["KHR_materials_diffuse_transmission", "KHR_materials_volume"];

fn diffuse_transmission_in_a_volume_renders_subsurface() {
    let dir = tempfile::tempdir().unwrap();
    let g = sphere_scene(
        dir.path(),
        "wax.gltf",
        [0.0; 3],
        0.5,
        Some(translucent(json!({}))),
        json!({"extensionsUsed": USED}),
    );
    let sc = load_gltf(&g, &Affine3A::IDENTITY).unwrap();
    assert!(sc.warnings.is_empty(), "{:?}", sc.warnings);
    let Material::Subsurface(ss) = &sc.meshes[0].material else {
        panic!("{:?}", sc.meshes[0].material)
    };
    // σa from the attenuation, σ's such that the dipole reflects the base colour.
    let (a, p) = (ss.sigma_a.unwrap(), ss.sigma_prime_s.unwrap());
    for (c, (col, base)) in [(0.5f32, 0.8f32), (0.4, 0.6), (0.3, 0.4)]
        .iter()
        .enumerate()
    {
        assert!((a[c] + col.ln() / 0.2).abs() < 1e-5, "{a:?}");
        let rd = total_reflectance((p[c] / (a[c] + p[c])) as f64, 1.5) as f32;
        assert!((rd - base).abs() < 1e-3, "channel {c}: Rd {rd}");
    }
    assert_eq!(ss.eta, Some(1.5));
    // Through the CLI: Mo and subsurface layers, lit. A long mean free path
    // keeps the pre-pass to a few irradiance samples.
    let mut m = translucent(json!({"KHR_materials_volume":
        {"thicknessFactor": 1.0, "attenuationDistance": 2.0, "attenuationColor": [0.5, 0.5, 0.5]}}));
    m["pbrMetallicRoughness"]["baseColorFactor"] = json!([0.3, 0.2, 0.1, 1.0]);
    let g = sphere_scene(
        dir.path(),
        "wax2.gltf",
        [0.0; 3],
        0.5,
        Some(m),
        json!({"extensionsUsed": USED}),
    );
    let out = dir.path().join("wax.exr");
    let (code, _, err) = murk(&[
        "render",
        s(&g),
        "-o",
        s(&out),
        "--width",
        "16",
        "--height",
        "16",
        "--spp",
        "1",
    ]);
    assert_eq!(code, 0, "{err}");
    let img = read_exr(&out).unwrap();
    // At 1 spp a pixel sees the sphere wholly or not at all: where it does
    // (alpha 1) the dipole gives Mo and subsurface light, every pixel (the
    // light sits by the camera, so all it sees is lit), and elsewhere
    // exactly nothing. The sphere covers its projected disk, π·(8·tan
    // asin(r/3) / tan(yfov/2))² = 24.6 pixels; the 18 its rim crosses each
    // fall either way (σ of the count ≤ √(18/4) ≈ 2.1), so ±10 is 4.7σ.
    let alpha = img.channel("A").unwrap();
    let covered = alpha.iter().filter(|a| **a == 1.0).count();
    assert!(alpha.iter().all(|a| *a == 0.0 || *a == 1.0), "{alpha:?}");
    assert!(
        (15..=35).contains(&covered),
        "{covered} pixels see the sphere"
    );
    for ch in ["Mo.G", "subsurface.G"] {
        let v = img
            .channel(ch)
            .unwrap_or_else(|| panic!("{ch} missing: {:?}", img.layers()));
        for (i, (x, a)) in v.iter().zip(alpha).enumerate() {
            assert!(
                (*a == 1.0) == (*x > 0.0),
                "{ch} at pixel {i}: {x}, alpha {a}"
            );
        }
    }
    // `murk info` says where the coefficients came from.
    let (code, out, _) = murk(&["info", s(&g)]);
    assert_eq!(code, 0);
    assert!(
        out.contains("material \"wax\": subsurface sigma_a")
            && out.contains("(from KHR_materials_diffuse_transmission + KHR_materials_volume)"),
        "{out}"
    );
}

fn volume_scatter_splits_the_extinction_and_extras_win() {
    let dir = tempfile::tempdir().unwrap();
    let m = translucent(json!({"KHR_materials_volume_scatter":
        {"multiscatterColorFactor": [0.9, 0.5, 0.2], "scatterAnisotropy": 0.5},
        "KHR_materials_ior": {"ior": 1.3}}));
    let g = sphere_scene(
        dir.path(),
        "a.gltf",
        [0.0; 3],
        0.5,
        Some(m.clone()),
        json!({}),
    );
    let sc = load_gltf(&g, &Affine3A::IDENTITY).unwrap();
    let Material::Subsurface(ss) = &sc.meshes[0].material else {
        panic!()
    };
    let (a, p) = (ss.sigma_a.unwrap(), ss.sigma_prime_s.unwrap());
    for (c, (col, ms)) in [(0.5f32, 0.9f32), (0.4, 0.5), (0.3, 0.2)]
        .iter()
        .enumerate()
    {
        // σt = σa + σs with σ's = (1 − g)·σs.
        let sigma_t = -col.ln() / 0.2;
        assert!((a[c] + p[c] / 0.5 - sigma_t).abs() < 1e-4);
        let rd = total_reflectance((p[c] / (a[c] + p[c])) as f64, 1.3) as f32;
        assert!((rd - ms).abs() < 1e-3, "channel {c}: Rd {rd}");
    }
    // extras.murk.subsurface wins over the extensions.
    let mut m = m;
    m["extras"] = json!({"murk": {"subsurface": {"preset": "Marble"}}});
    let g = sphere_scene(dir.path(), "b.gltf", [0.0; 3], 0.5, Some(m), json!({}));
    let sc = load_gltf(&g, &Affine3A::IDENTITY).unwrap();
    let Material::Subsurface(ss) = &sc.meshes[0].material else {
        panic!()
    };
    assert_eq!(ss.preset.as_deref(), Some("Marble"));
}

fn what_murk_cannot_render_is_opaque_with_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let base = json!({"pbrMetallicRoughness": {"baseColorFactor": [0.2, 0.4, 0.6, 1.0]}});
    let cases = [
        (
            json!({"KHR_materials_transmission": {"transmissionFactor": 1.0}}),
            "KHR_materials_transmission is rendered opaque",
        ),
        (
            json!({"KHR_materials_volume": {"thicknessFactor": 1.0, "attenuationDistance": 1.0}}),
            "clear absorbing object) is rendered opaque",
        ),
        (
            json!({"KHR_materials_diffuse_transmission": {"diffuseTransmissionFactor": 0.5}}),
            "is thin-walled",
        ),
        (
            json!({"KHR_materials_diffuse_transmission": {"diffuseTransmissionFactor": 1.0},
                "KHR_materials_volume": {"thicknessFactor": 1.0}}),
            "no mean free path",
        ),
    ];
    for (i, (ext, needle)) in cases.iter().enumerate() {
        let mut m = base.clone();
        m["extensions"] = ext.clone();
        let g = sphere_scene(
            dir.path(),
            &format!("{i}.gltf"),
            [0.0; 3],
            0.5,
            Some(m),
            json!({}),
        );
        let sc = load_gltf(&g, &Affine3A::IDENTITY).unwrap();
        assert_eq!(
            sc.meshes[0].material,
            Material::Diffuse {
                color: [0.2, 0.4, 0.6]
            }
        );
        assert_eq!(sc.warnings.len(), 1, "{:?}", sc.warnings);
        assert!(
            sc.warnings[0].contains(needle) && sc.warnings[0].contains("materials[0]"),
            "{:?}",
            sc.warnings
        );
    }
}

fn bad_material_values_are_errors_naming_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        (
            json!({"pbrMetallicRoughness": {"baseColorFactor": [-0.5, 0.4, 0.6, 1.0]}}),
            "materials[0].pbrMetallicRoughness.baseColorFactor: must be finite and >= 0",
        ),
        (
            translucent(json!({"KHR_materials_ior": {"ior": 1.0}})),
            "KHR_materials_ior.ior: must be > 1",
        ),
        (
            translucent(
                json!({"KHR_materials_volume": {"thicknessFactor": 1.0, "attenuationDistance": -1.0}}),
            ),
            "KHR_materials_volume.attenuationDistance",
        ),
        (
            translucent(json!({"KHR_materials_volume_scatter": {"scatterAnisotropy": 1.0}})),
            "scatterAnisotropy: must be in (-1, 1)",
        ),
    ];
    for (i, (m, needle)) in cases.into_iter().enumerate() {
        let g = sphere_scene(
            dir.path(),
            &format!("{i}.gltf"),
            [0.0; 3],
            0.5,
            Some(m),
            json!({}),
        );
        let e = load_gltf(&g, &Affine3A::IDENTITY).unwrap_err().to_string();
        assert!(
            e.contains(&format!("{i}.gltf")) && e.contains(needle),
            "{e}"
        );
    }
}

fn unread_extensions_warn_on_render_and_info_and_unhonoured_required_ones_fail() {
    let dir = tempfile::tempdir().unwrap();
    let g = sphere_scene(
        dir.path(),
        "u.gltf",
        [0.0; 3],
        0.5,
        None,
        json!({"extensionsUsed": ["KHR_texture_transform"]}),
    );
    let out = dir.path().join("u.exr");
    let (code, _, err) = murk(&[
        "render",
        s(&g),
        "-o",
        s(&out),
        "--width",
        "8",
        "--height",
        "8",
        "--spp",
        "1",
    ]);
    assert_eq!(code, 0, "{err}");
    let warn: Vec<&str> = err
        .lines()
        .filter(|l| l.starts_with("murk: warning: "))
        .collect();
    assert_eq!(warn.len(), 1, "{err}");
    assert!(
        warn[0].contains("u.gltf: extensionsUsed: KHR_texture_transform is not read"),
        "{err}"
    );
    let (code, info, _) = murk(&["info", s(&g)]);
    assert_eq!(code, 0);
    assert!(
        info.contains("warning: ") && info.contains("KHR_texture_transform"),
        "{info}"
    );
    // Required and honoured: loads; required and not: an error naming it.
    let g = sphere_scene(
        dir.path(),
        "r.gltf",
        [0.0; 3],
        0.5,
        Some(translucent(json!({}))),
        json!({"extensionsUsed": USED, "extensionsRequired": ["KHR_materials_volume", "KHR_materials_diffuse_transmission"]}),
    );
    load_gltf(&g, &Affine3A::IDENTITY).unwrap();
    let g = sphere_scene(
        dir.path(),
        "d.gltf",
        [0.0; 3],
        0.5,
        None,
        json!({"extensionsUsed": ["KHR_draco_mesh_compression"], "extensionsRequired": ["KHR_draco_mesh_compression"]}),
    );
    let (code, _, err) = murk(&["render", s(&g), "-o", s(&out), "--spp", "1"]);
    assert_eq!(code, 2);
    assert!(
        err.contains("d.gltf: extensionsRequired[0]: the file requires KHR_draco_mesh_compression"),
        "{err}"
    );
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
}

fn quad_file(dir: &Path, name: &str, mode: u32, idx: &[u32]) -> std::path::PathBuf {
    let mut g = Gltf::default();
    let p = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
    ];
    let m = g.mesh(&p, Some(idx), mode, None);
    g.write(
        dir,
        name,
        json!({"nodes": [{"mesh": m}], "scenes": [{"nodes": [0]}], "scene": 0}),
    )
}

fn strips_and_fans_are_triangulated() {
    let dir = tempfile::tempdir().unwrap();
    for (mode, idx) in [
        (TRIANGLE_STRIP, vec![0, 1, 3, 2]),
        (TRIANGLE_FAN, vec![0, 1, 2, 3]),
        (TRIANGLES, vec![0, 1, 2, 0, 2, 3]),
    ] {
        let f = quad_file(dir.path(), &format!("q{mode}.gltf"), mode, &idx);
        let sc = load_gltf(&f, &Affine3A::IDENTITY).unwrap();
        let m = &sc.meshes[0];
        assert_eq!(m.indices.len(), 2, "mode {mode}");
        assert!((m.area() - 1.0).abs() < 1e-6, "mode {mode}");
        // Counter-clockwise seen from +Z: every computed normal is +Z.
        assert!(
            m.normals.iter().all(|n| n[2] > 0.999),
            "mode {mode}: {:?}",
            m.normals
        );
    }
}

fn bad_accessors_and_singular_nodes_are_errors_not_panics() {
    let dir = tempfile::tempdir().unwrap();
    let f = quad_file(dir.path(), "oob.gltf", TRIANGLES, &[0, 1, 7]);
    let e = load_gltf(&f, &Affine3A::IDENTITY).unwrap_err().to_string();
    assert!(
        e.contains("meshes[0].primitives[0].indices (accessors[1]): index 7 out of range"),
        "{e}"
    );
    // Float indices: the schema allows the type, the gltf crate's reader panics on it.
    let mut g = Gltf::default();
    let p = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0]];
    let m = g.mesh(&p, None, TRIANGLES, None);
    let bytes: Vec<u8> = [0f32, 1.0, 2.0]
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    let fi = g.accessor(&bytes, support::gltf::FLOAT, 3, "SCALAR");
    let mut doc = json!({"nodes": [{"mesh": m}], "scenes": [{"nodes": [0]}], "scene": 0});
    let f = g.write(dir.path(), "fidx.gltf", doc.clone());
    let mut v: Value = serde_json::from_slice(&std::fs::read(&f).unwrap()).unwrap();
    v["meshes"][0]["primitives"][0]["indices"] = json!(fi);
    std::fs::write(&f, v.to_string()).unwrap();
    let e = load_gltf(&f, &Affine3A::IDENTITY).unwrap_err().to_string();
    assert!(
        e.contains(&format!("indices (accessors[{fi}])")) && e.contains("F32"),
        "{e}"
    );
    // A node matrix with a zero determinant.
    doc["nodes"][0]["matrix"] = json!([1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]);
    let f = g.write(dir.path(), "sing.gltf", doc.clone());
    let e = load_gltf(&f, &Affine3A::IDENTITY).unwrap_err().to_string();
    assert!(
        e.contains("sing.gltf: nodes[0].matrix: has a zero determinant"),
        "{e}"
    );
    // A zero TRS scale hides the node: a warning, no mesh.
    doc["nodes"][0] = json!({"mesh": m, "scale": [1.0, 0.0, 1.0]});
    let f = g.write(dir.path(), "hid.gltf", doc);
    let sc = load_gltf(&f, &Affine3A::IDENTITY).unwrap();
    assert!(
        sc.meshes.is_empty() && sc.warnings[0].contains("nodes[0].scale"),
        "{:?}",
        sc.warnings
    );
}

fn orthographic_gltf_camera_and_direct_render_size() {
    let dir = tempfile::tempdir().unwrap();
    let g = sphere_scene(
        dir.path(),
        "o.gltf",
        [0.0; 3],
        0.5,
        None,
        json!({
            "cameras": [{"type": "orthographic", "orthographic": {"xmag": 1.2, "ymag": 0.6, "znear": 0.01, "zfar": 10.0}}]
        }),
    );
    let sc = load_gltf(&g, &Affine3A::IDENTITY).unwrap();
    let cam = sc.camera.unwrap();
    assert_eq!(cam.aspect(), Some(2.0));
    let cs = cam.to_camera_settings(2.0);
    assert_eq!(
        (cs.projection, cs.ymag),
        (Projection::Orthographic, Some(0.6))
    );
    // The direct render takes the file camera's aspect for the missing side.
    let out = dir.path().join("o.exr");
    let (code, _, err) = murk(&[
        "render",
        s(&g),
        "-o",
        s(&out),
        "--width",
        "40",
        "--spp",
        "1",
    ]);
    assert_eq!(code, 0, "{err}");
    let img = read_exr(&out).unwrap();
    assert_eq!(img.display, (40, 20));
    // The sphere (radius 0.5 of a 0.6 half-height) fills the centre, not the corners.
    let a = img.channel("A").unwrap();
    assert_eq!((a[10 * 40 + 20], a[0]), (1.0, 0.0));
    // The orthographic Z is the distance from the image plane: 3 − 0.5 at the centre.
    let z = img.channel("Z").unwrap()[10 * 40 + 20];
    // (Within the facets' sagitta and the pixel's extent.)
    assert!((z - 2.5).abs() < 0.02, "{z}");
}

fn direct_gltf_flags_and_info_lights() {
    let dir = tempfile::tempdir().unwrap();
    let g = sphere_scene(dir.path(), "f.gltf", [0.0; 3], 0.5, None, json!({}));
    let out = dir.path().join("f.exr");
    for (flag, val) in [
        ("--sigma-a", "1"),
        ("--grid", "density"),
        ("--emission-grid", "heat"),
    ] {
        let (code, _, err) = murk(&["render", s(&g), "-o", s(&out), flag, val]);
        assert_eq!(code, 2);
        assert!(
            err.contains(&format!(
                "{flag} applies to a direct render of a .vdb/.raw grid"
            )),
            "{err}"
        );
    }
    assert!(!out.exists());
    let (code, info, _) = murk(&["info", s(&g)]);
    assert_eq!(code, 0);
    assert!(
        info.contains("light point at [0.0, 2.0, 3.0]: intensity [20.0, 20.0, 20.0] W/sr"),
        "{info}"
    );
    assert!(info.contains("camera \"\": perspective, yfov"), "{info}");
}
