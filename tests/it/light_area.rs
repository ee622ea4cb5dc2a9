//! Area lights (docs/user/scene-file.md#area-lights): closed forms of the
//! light a thin box scatters (docs/dev/conventions.md#area-lights), Mitsuba 3
//! `volpath` under rect, disk, sphere and cylinder emitters, bad input.
//!
//! Closed form: an optically thin, isotropic, albedo-1 box at distance d
//! from a light of radiance L that subtends Ω scatters (1 − T)·L·Ω/(4π)
//! towards the camera (T: the camera ray's transmittance, read from the
//! film). The box is 0.1 wide at d = 2 (Ω varies by < 10⁻³ over it) and
//! τ = 10⁻³ thick (its self-shadowing costs < 10⁻³).

use std::f64::consts::PI;
use std::process::Command;

use murk::output::exr_read::read_exr;

use crate::support::*;
use crate::support::{trial, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(thin_box_under_rect_disk_sphere_matches_solid_angle),
        trial!(volpath_single_bounce_matches_single_scatter),
        trial!(volpath_under_area_lights_agrees_with_mitsuba3, Mitsuba),
        trial!(bad_area_lights_name_light_and_field),
        #[cfg(feature = "usd")]
        trial!(usdlux_area_lights_keep_their_inputs_and_transform),
    ]
}

const D: f64 = 2.0;
const L: f64 = 5.0;

/// The thin box at the origin seen edge-on from −X through a narrow lens,
/// lit by `light` (a `[[light]]` table's keys), with `integrator` keys.
fn thin_box(light: &str, integrator: &str) -> String {
    thin_box_scattering(0.01, light, integrator)
}

/// `thin_box` with scattering coefficient `sigma_s` (light_shaping's too).
pub(crate) fn thin_box_scattering(sigma_s: f32, light: &str, integrator: &str) -> String {
    format!(
        r#"
[camera]
from = [-30, 0, 0]
to = [0, 0, 0]
fov = 0.05
[film]
width = 2
height = 2
[integrator]
{integrator}
[[volume]]
kind = "homogeneous"
min = [-0.05, -0.05, -0.05]
max = [0.05, 0.05, 0.05]
sigma_s = [{sigma_s}, {sigma_s}, {sigma_s}]
[[light]]
{light}
"#
    )
}

/// Mean over the film of (measured, (1 − T)·L·Ω/(4π)).
fn measured_and_expected(toml: &str, omega: f64, spp: u32) -> (f64, f64) {
    let film = render_scene(&scene(toml), spp, 3, None);
    let (mut got, mut want) = (0.0, 0.0);
    for p in &film.pixels {
        got += p.beauty.x as f64;
        want += (1.0 - p.transmittance.x as f64) * L * omega / (4.0 * PI);
    }
    let n = film.pixels.len() as f64;
    (got / n, want / n)
}

fn rect_light() -> (String, f64) {
    let (a, b) = (1.5f64, 1.0f64);
    let omega = 4.0 * (a * b / ((a * a + D * D) * (b * b + D * D)).sqrt()).asin();
    (
        format!(
            "kind = \"rect\"\nsize = [{}, {}]\nintensity = {L}\ntransform = {{ translate = [0, 0, {D}] }}",
            2.0 * a,
            2.0 * b
        ),
        omega,
    )
}

fn disk_light() -> (String, f64) {
    let r = 1.0f64;
    let omega = 2.0 * PI * (1.0 - D / (D * D + r * r).sqrt());
    (
        format!("kind = \"disk\"\nradius = {r}\nintensity = {L}\ntransform = {{ translate = [0, 0, {D}] }}"),
        omega,
    )
}

fn sphere_light() -> (String, f64) {
    let r = 0.8f64;
    let omega = 2.0 * PI * (1.0 - (1.0 - r * r / (D * D)).sqrt());
    (
        format!("kind = \"sphere\"\nradius = {r}\nintensity = {L}\ntransform = {{ translate = [0, 0, {D}] }}"),
        omega,
    )
}

fn thin_box_under_rect_disk_sphere_matches_solid_angle() {
    let single = "kind = \"single\"\nstep = 0.01";
    for (name, (light, omega), spp) in [
        ("rect", rect_light(), 4),
        ("disk", disk_light(), 256),
        ("sphere", sphere_light(), 4),
    ] {
        let (got, want) = measured_and_expected(&thin_box(&light, single), omega, spp);
        let err = got / want - 1.0;
        eprintln!(
            "{name}: Ω {omega:.5} sr, murk {got:.6e}, closed form {want:.6e}, error {:+.3} %",
            err * 100.0
        );
        assert!(err.abs() < 0.01, "{name}: {got} vs {want}");
    }
    // The disk seen from behind (it emits down −Z only): nothing.
    let (light, _) = disk_light();
    let behind = light.replace("translate = [0, 0, 2]", "translate = [0, 0, -2]");
    let film = render_scene(&scene(&thin_box(&behind, single)), 4, 3, None);
    assert!(
        film.pixels.iter().all(|p| p.beauty.x == 0.0),
        "a one-sided disk lit its back"
    );
}

/// volpath with one bounce in a thicker box against single scattering
/// (both exact in expectation; the single-scattering march is noise-free
/// for the rect and sphere).
fn volpath_single_bounce_matches_single_scatter() {
    for (name, (light, _)) in [("rect", rect_light()), ("sphere", sphere_light())] {
        let thick = |integ: &str| {
            thin_box(&light, integ)
                .replace("sigma_s = [0.01, 0.01, 0.01]", "sigma_s = [10, 10, 10]")
                .replace("width = 2\nheight = 2", "width = 1\nheight = 1")
        };
        let s = render_scene(
            &scene(&thick("kind = \"single\"\nstep = 0.002")),
            16,
            3,
            None,
        );
        let v = render_scene(
            &scene(&thick("kind = \"volpath\"\nmax_depth = 1")),
            40_000,
            3,
            None,
        );
        let (a, b) = (s.pixels[0].beauty.x as f64, v.pixels[0].beauty.x as f64);
        eprintln!(
            "{name}: single {a:.6e}, volpath (1 bounce) {b:.6e}, ratio {:.4}",
            b / a
        );
        assert!((b / a - 1.0).abs() < 0.02, "{name}: {b} vs {a}");
    }
}

const MITSUBA: &str = r#"
import sys
import mitsuba as mi
mi.set_variant("scalar_rgb")
spp, out, w, depth, which = int(sys.argv[1]), sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), sys.argv[5]
T = mi.ScalarTransform4f
black = {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0, 0, 0]}}
emit = {"type": "area", "radiance": {"type": "rgb", "value": [3, 3, 3]}}
if which == "rect":
    # Mitsuba's rectangle spans [-1, 1]² facing +Z: turned to face −Y.
    light = {"type": "rectangle", "bsdf": black, "emitter": emit,
             "to_world": T().translate([0, 2.5, 0]).rotate([1, 0, 0], 90).scale([1, 0.75, 1])}
elif which == "disk":
    # Mitsuba's disk: radius 1 in z = 0 facing +Z, turned to face −Y.
    light = {"type": "disk", "bsdf": black, "emitter": emit,
             "to_world": T().translate([0, 2.5, 0]).rotate([1, 0, 0], 90).scale([0.6, 0.6, 1])}
elif which == "cylinder":
    # Mitsuba's cylinder runs from p0 to p1 without caps, emitting from
    # its side: murk's (UsdLux's) lies along X, centred on its translate.
    light = {"type": "cylinder", "p0": [-1, 2.5, 0], "p1": [1, 2.5, 0], "radius": 0.2,
             "bsdf": black, "emitter": emit}
elif which.startswith("obj:"):
    # An emissive mesh (light_emissive.rs), one-sided by its winding.
    light = {"type": "obj", "filename": which[4:], "face_normals": True, "bsdf": black,
             "emitter": emit}
else:
    light = {"type": "sphere", "center": [0, 2.5, 0], "radius": 0.5, "bsdf": black, "emitter": emit}
scene = mi.load_dict({
    "type": "scene",
    "integrator": {"type": "volpath", "max_depth": depth},
    "sensor": {
        "type": "perspective", "fov": 30, "fov_axis": "smaller",
        "to_world": T().look_at(origin=[0.4, 0.5, -5], target=[0, 0, 0], up=[0, 1, 0]),
        "film": {"type": "hdrfilm", "width": w, "height": w, "rfilter": {"type": "box"},
                 "pixel_format": "rgb"},
        "sampler": {"type": "independent", "sample_count": spp},
    },
    "fog": {
        "type": "cube", "bsdf": {"type": "null"},
        "interior": {"type": "homogeneous", "albedo": {"type": "rgb", "value": [0.8, 0.8, 0.8]},
                     "sigma_t": 2.0, "phase": {"type": "isotropic"}},
    },
    "light": light,
})
mi.Bitmap(mi.render(scene)).write(out)
"#;

pub(crate) const MAX_DEPTH: u32 = 32;

/// Mitsuba 3's `volpath` image of the cube under emitter `which` ("rect",
/// "sphere", or "obj:<path>" for an emissive mesh) at radiance 3, `w` × `w`.
pub(crate) fn mitsuba_image(
    py: &std::path::Path,
    dir: &std::path::Path,
    which: &str,
    w: u32,
    spp: u32,
) -> murk::output::exr_read::ExrImage {
    let script = dir.join("mitsuba_area.py");
    std::fs::write(&script, MITSUBA).unwrap();
    let out = dir.join("mitsuba.exr");
    let st = Command::new(py)
        .arg(&script)
        .args([&spp.to_string(), &out.display().to_string(), &w.to_string()])
        .arg((MAX_DEPTH + 1).to_string())
        .arg(which)
        .status()
        .unwrap();
    assert!(st.success(), "mitsuba failed");
    read_exr(&out).unwrap()
}

/// The cube and camera of the Mitsuba comparisons, `w` × `w`, as a scene
/// file up to its lights and meshes.
pub(crate) fn mitsuba_medium(w: u32) -> String {
    format!(
        r#"
[camera]
from = [0.4, 0.5, -5]
to = [0, 0, 0]
fov = 30
handedness = "right"
[film]
width = {w}
height = {w}
[integrator]
kind = "volpath"
max_depth = {MAX_DEPTH}
[[volume]]
kind = "homogeneous"
min = [-1, -1, -1]
max = [1, 1, 1]
sigma_a = [0.4, 0.4, 0.4]
sigma_s = [1.6, 1.6, 1.6]
"#
    )
}

fn mitsuba_scene(light: &str, w: u32) -> String {
    format!("{}[[light]]\n{light}\nintensity = 3\n", mitsuba_medium(w))
}

/// Rect, disk, sphere and cylinder (the UsdLux cylinder along X against
/// Mitsuba's along p0 → p1; both emit from the side only).
fn volpath_under_area_lights_agrees_with_mitsuba3() {
    let py = need(Peer::Mitsuba);
    let dir = tempfile::tempdir().unwrap();
    let w = 4u32;
    // The cylinder is sampled by area (as Mitsuba samples it), the noisiest:
    // four times the samples hold its mean to ±0.4 % (at 131072 spp it
    // measured 0.9988).
    for (which, light) in [
        (
            "rect",
            "kind = \"rect\"\nsize = [2, 1.5]\ntransform = { translate = [0, 2.5, 0], rotate = [-90, 0, 0] }",
        ),
        (
            "sphere",
            "kind = \"sphere\"\nradius = 0.5\ntransform = { translate = [0, 2.5, 0] }",
        ),
        (
            "disk",
            "kind = \"disk\"\nradius = 0.6\ntransform = { translate = [0, 2.5, 0], rotate = [-90, 0, 0] }",
        ),
        (
            "cylinder",
            "kind = \"cylinder\"\nradius = 0.2\nlength = 2\ntransform = { translate = [0, 2.5, 0] }",
        ),
    ] {
        let spp = if which == "cylinder" { 65536 } else { 16384 };
        let mi = mitsuba_image(&py, dir.path(), which, w, spp);
        let film = render_scene(&scene(&mitsuba_scene(light, w)), spp, 1, None);
        let (ratio, rel_rmse) = beauty_against(&film, &mi);
        eprintln!(
            "{which}: murk / mitsuba mean {ratio:.4}, rel-RMSE {:.2} %",
            rel_rmse * 100.0
        );
        assert!((ratio - 1.0).abs() < 0.01, "{which}: means differ: {ratio}");
        assert!(rel_rmse < 0.03, "{which}: rel-RMSE {rel_rmse}");
    }
}

fn bad_area_lights_name_light_and_field() {
    for (keys, needle) in [
        ("kind = \"rect\"\nsize = [0, 1]", "light[0].size"),
        ("kind = \"disk\"\nradius = -1", "light[0].radius"),
        ("kind = \"cylinder\"\nlength = 0", "light[0].length"),
        ("kind = \"sphere\"\nintensity = inf", "light[0].intensity"),
        ("kind = \"sphere\"\nintensity = nan", "light[0].intensity"),
        ("kind = \"rect\"\nradius = 1", "light[0].radius"),
        ("kind = \"sphere\"\ntwo_sided = true", "light[0].two_sided"),
    ] {
        let toml = thin_box(keys, "kind = \"single\"");
        let e = murk::import::scene_file::parse_scene(
            &toml,
            std::path::Path::new("bad.toml"),
            std::path::Path::new("."),
        )
        .expect_err(keys)
        .to_string();
        assert!(e.contains(needle) && !e.contains('\n'), "{keys}: {e}");
    }
}

#[cfg(feature = "usd")]
const STAGE: &str = r#"#usda 1.0
(
    upAxis = "Y"
    metersPerUnit = 1
)
def Xform "World" {
    def Mesh "Floor" {
        point3f[] points = [(-1, 0, -1), (1, 0, -1), (1, 0, 1)]
        int[] faceVertexCounts = [3]
        int[] faceVertexIndices = [0, 1, 2]
    }
    def RectLight "Key" {
        float inputs:width = 2
        float inputs:height = 1
        float inputs:intensity = 4
        float inputs:exposure = 1
        bool inputs:normalize = 1
        bool inputs:enableColorTemperature = 1
        float inputs:colorTemperature = 3000
        double3 xformOp:translate = (0, 3, 0)
        float3 xformOp:scale = (2, 2, 2)
        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:scale"]
    }
    def DiskLight "Fill" {
        float inputs:radius = 0.25
    }
    def CylinderLight "Tube" {
        float inputs:radius = 0.1
        float inputs:length = 3
    }
    def SphereLight "Bulb" {
        bool treatAsPoint = 1
        float inputs:intensity = 8
    }
    def SphereLight "Ball" {
        float inputs:radius = 0.3
        %BALL%
    }
}
"#;

#[cfg(feature = "usd")]
fn usdlux_area_lights_keep_their_inputs_and_transform() {
    use murk::light::Light;
    use murk::scene::LightSettings;
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("lights.usda");
    let load = |ball: &str| {
        std::fs::write(&p, STAGE.replace("%BALL%", ball)).unwrap();
        murk::import::usd::load_stage(&p, &murk::import::usd::UsdOptions::default())
    };
    let sc = load("").expect("stage loads");
    let kinds: Vec<&str> = sc
        .lights
        .iter()
        .map(|l| match l {
            LightSettings::Rect(_) => "rect",
            LightSettings::Disk(_) => "disk",
            LightSettings::Cylinder(_) => "cylinder",
            LightSettings::Sphere(_) => "sphere",
            LightSettings::Point { .. } => "point",
            _ => "other",
        })
        .collect();
    assert_eq!(kinds, ["rect", "disk", "cylinder", "point", "sphere"]);
    // The key: 2 × 1 scaled by 2 is 8 m²; normalize divides 4·2¹ by it;
    // 3000 K tints it warm at luminance 1.
    let Light::Area(key) = Light::new(&sc.lights[0]) else {
        panic!("not an area light")
    };
    assert!((key.area - 8.0).abs() < 1e-5, "{}", key.area);
    let lum = murk::math::luminance(key.l);
    assert!((lum - 1.0).abs() < 1e-4, "{lum}");
    assert!(key.l.x > key.l.z, "3000 K is warm: {:?}", key.l);
    // Errors name the prim and the input.
    let e = load("float inputs:intensity = -1").unwrap_err().to_string();
    assert!(e.contains("/World/Ball") && !e.contains('\n'), "{e}");
    std::fs::write(
        &p,
        STAGE
            .replace("float inputs:width = 2", "float inputs:width = 0")
            .replace("%BALL%", ""),
    )
    .unwrap();
    let e = murk::import::usd::load_stage(&p, &murk::import::usd::UsdOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("/World/Key.inputs:width/height"), "{e}");
}
