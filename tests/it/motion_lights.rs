//! Moving lights (docs/user/lights.md#moving-lights): a point light sliding
//! over a diffuse wall against the closed-form shutter average of its
//! irradiance, a moving sphere light against the mean of still renders
//! along its path, closed shutters bit for bit, bad keys named in one
//! line, `murk info` listing a moving light, and a USD light moved by
//! time-sampled xformOps (its own or its parent's) read back as its
//! scene-file twin after `murk convert`.

use std::f64::consts::PI;
use std::path::Path;

use murk::film::Film;

use crate::motion_meshes::parse_in;
use crate::support::{self, trial, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(a_sliding_point_light_lights_the_wall_by_its_shutter_average),
        trial!(a_moving_sphere_light_matches_the_mean_of_still_renders),
        trial!(closed_shutters_render_moving_lights_bit_identically),
        trial!(bad_light_keys_name_the_field),
        trial!(info_lists_a_moving_light),
        #[cfg(feature = "usd")]
        trial!(usd_time_sampled_lights_move_as_their_scene_file_twin, Usd),
    ]
}

/// motion_volumes' view (an orthographic camera over a 32 × 4 film, one
/// world unit a pixel, image right +x, looking along +z, shutter [0, 1])
/// on a white diffuse wall at z = 1 facing the camera, black background,
/// `kind` the integrator; the light is appended.
fn wall_view(dir: &Path, kind: &str) -> String {
    std::fs::write(
        dir.join("wall.obj"),
        "v -40 -40 1\nv 40 -40 1\nv 40 40 1\nv -40 40 1\nf 1 3 2\nf 1 4 3\n",
    )
    .unwrap();
    let b = crate::motion_volumes::SLIDING_BOX;
    b[..b.find("[[volume]]").expect("the box's volume")]
        .replace("\"emission\"", &format!("{kind:?}"))
        + "[[mesh]]\nfile = \"wall.obj\"\nmaterial = { kind = \"diffuse\", color = [1, 1, 1] }\n\n"
}

/// Height of the light above the wall, its intensity, and its slide.
const H: f64 = 4.0;
const I: f64 = 50.0;
const X0: f64 = -8.0;
const X1: f64 = 8.0;

/// A point light at height `H` in front of the wall sliding from x = X0
/// to X1 over the shutter.
fn sliding_point() -> String {
    format!(
        "[[light]]\nkind = \"point\"\nposition = [0, 0, {}]\nintensity = [{I}, {I}, {I}]\n\
         transform = [{{ t = 0, translate = [{X0}, 0, 0] }}, {{ t = 1, translate = [{X1}, 0, 0] }}]\n",
        1.0 - H
    )
}

/// The wall's radiance at (x, y) averaged over the shutter: ρ/π · I·h/d³
/// with d² = (x − xl)² + y² + h², xl uniform over [X0, X1], in closed form
/// ∫ h (u² + c²)^(−3/2) du = (h/c²)·u/√(u² + c²), c² = y² + h².
fn shutter_average(x: f64, y: f64) -> f64 {
    let c2 = y * y + H * H;
    let f = |xl: f64| {
        let u = xl - x;
        H / c2 * u / (u * u + c2).sqrt()
    };
    I / PI * (f(X1) - f(X0)) / (X1 - X0)
}

/// `shutter_average` over pixel (px, py) of the 32 × 4 film (pixel centre
/// x = px + 0.5 − 16, row 0 at y = 2), by a 16 × 16 midpoint rule.
fn pixel_average(px: u32, py: u32) -> f64 {
    let n = 16;
    let mut s = 0.0;
    for i in 0..n {
        for j in 0..n {
            let x = px as f64 - 16.0 + (i as f64 + 0.5) / n as f64;
            let y = 2.0 - py as f64 - (j as f64 + 0.5) / n as f64;
            s += shutter_average(x, y);
        }
    }
    s / (n * n) as f64
}

fn a_sliding_point_light_lights_the_wall_by_its_shutter_average() {
    let dir = tempfile::tempdir().unwrap();
    for kind in ["single", "volpath"] {
        let scene = parse_in(
            dir.path(),
            &(wall_view(dir.path(), kind) + &sliding_point()),
        );
        assert_eq!(scene.light_motion.len(), 1);
        let spp = 256;
        let film = support::render_scene(&scene, spp, 3, None);
        let (mut worst, mut sum, mut sum2) = (0.0f64, 0.0f64, 0.0f64);
        for py in 0..4 {
            for px in 0..32 {
                let r = film.get(px, py).beauty.x as f64 / pixel_average(px, py) - 1.0;
                worst = worst.max(r.abs());
                sum += r;
                sum2 += r * r;
            }
        }
        let (bias, rms) = (sum / 128.0, (sum2 / 128.0).sqrt());
        // Per pixel the estimate is noisy (each sample one time and one
        // point of the pixel), ~0.6% at 256 samples; unbiased over the
        // film. The still light at the frame (x = −8) would be 13× the
        // average at the left edge and an eighth of it at the right.
        assert!(
            bias.abs() < 0.002 && rms < 0.012 && worst < 0.04,
            "{kind}: relative error bias {bias:.5}, rms {rms:.5}, worst {worst:.5}"
        );
    }
}

/// Whether two films have the same beauty, transmittance and alpha bit for bit.
fn same_pixels(a: &Film, b: &Film) -> bool {
    a.pixels.iter().zip(&b.pixels).all(|(p, q)| {
        p.beauty == q.beauty && p.transmittance == q.transmittance && p.alpha == q.alpha
    })
}

/// A sphere light of radius 1 at height 3 sliding along x over [−6, 6]
/// (`keys`), or still at x (`at`).
fn sphere_light(place: &str) -> String {
    format!("[[light]]\nkind = \"sphere\"\nradius = 1\nintensity = 4\ntransform = {place}\n")
}

fn a_moving_sphere_light_matches_the_mean_of_still_renders() {
    let dir = tempfile::tempdir().unwrap();
    let view = wall_view(dir.path(), "single");
    let keys = "[{ t = 0, translate = [-6, 0, -2] }, { t = 1, translate = [6, 0, -2] }]";
    let moving = parse_in(dir.path(), &(view.clone() + &sphere_light(keys)));
    assert_eq!(moving.light_motion.len(), 1);
    let spp = 256;
    let blurred = support::render_scene(&moving, spp, 5, None);
    // The still light at the midpoints of 32 equal parts of its path,
    // each rendered at spp/32 × 8 samples.
    let k = 32;
    let mut mean = vec![0.0f64; 32 * 4];
    for i in 0..k {
        let x = -6.0 + 12.0 * (i as f64 + 0.5) / k as f64;
        let place = format!("{{ translate = [{x}, 0, -2] }}");
        let still = parse_in(dir.path(), &(view.clone() + &sphere_light(&place)));
        assert!(still.light_motion.is_empty());
        let f = support::render_scene(&still, 64, 11 + i as u64, None);
        for (m, p) in mean.iter_mut().zip(&f.pixels) {
            *m += p.beauty.x as f64 / k as f64;
        }
    }
    let (mut worst, mut sum, mut sum2) = (0.0f64, 0.0f64, 0.0f64);
    for (j, m) in mean.iter().enumerate() {
        let r = blurred.pixels[j].beauty.x as f64 / m - 1.0;
        worst = worst.max(r.abs());
        sum += r;
        sum2 += r * r;
    }
    let n = mean.len() as f64;
    let (bias, rms) = (sum / n, (sum2 / n).sqrt());
    // Both sides are noisy (area sampling, one time a sample), unbiased
    // over the film.
    assert!(
        bias.abs() < 0.004 && rms < 0.02 && worst < 0.06,
        "relative difference bias {bias:.5}, rms {rms:.5}, worst {worst:.5}"
    );
    // And the blur is not the still light at the frame.
    let frame = parse_in(
        dir.path(),
        &(view + &sphere_light("{ translate = [-6, 0, -2] }")),
    );
    let f = support::render_scene(&frame, 16, 5, None);
    let right = |f: &Film| f.get(28, 1).beauty.x as f64;
    assert!(
        right(&blurred) > 3.0 * right(&f),
        "{} vs {}",
        right(&blurred),
        right(&f)
    );
}

fn closed_shutters_render_moving_lights_bit_identically() {
    let dir = tempfile::tempdir().unwrap();
    // A scattering slab in front of the wall: volumes and surfaces alike.
    let slab = "[[volume]]\nkind = \"homogeneous\"\nmin = [-20, -20, -0.5]\nmax = [20, 20, 0.5]\n\
                sigma_a = [0.1, 0.1, 0.1]\nsigma_s = [0.4, 0.4, 0.4]\n\n";
    for kind in ["single", "volpath"] {
        let base = wall_view(dir.path(), kind) + slab;
        let closed = |s: &str| base.replace("shutter = [0, 1]", &format!("shutter = {s}"));
        // The still light where the keys put it at the frame.
        let still = parse_in(
            dir.path(),
            &(closed("[0, 0]")
                + &format!("[[light]]\nkind = \"point\"\nposition = [{X0}, 0, {}]\nintensity = [{I}, {I}, {I}]\n", 1.0 - H)
                + &sphere_light("{ translate = [2, 0, -2] }")),
        );
        let a = support::render_scene(&still, 2, 7, None);
        let sphere_keys =
            "[{ t = -1, translate = [0, 0, -2] }, { t = 0, translate = [2, 0, -2] }, \
                           { t = 1, translate = [4, 3, -2], rotate = [0, 40, 0] }]";
        for shutter in ["[0, 0]", "[0.5, 0.5]"] {
            let text = closed(shutter) + &sliding_point() + &sphere_light(sphere_keys);
            let moving = parse_in(dir.path(), &text);
            assert_eq!(moving.light_motion.len(), 2);
            let b = support::render_scene(&moving, 2, 7, None);
            assert!(
                same_pixels(&a, &b),
                "{kind}: shutter {shutter} moved a light"
            );
        }
        // Open, over keys that do not move: the still image too.
        let held = closed("[0, 1]")
            + &sliding_point().replace(
                &format!("translate = [{X1}, 0, 0]"),
                &format!("translate = [{X0}, 0, 0]"),
            )
            + &sphere_light(
                "[{ t = 0, translate = [2, 0, -2] }, { t = 1, translate = [2, 0, -2] }]",
            );
        let b = support::render_scene(&parse_in(dir.path(), &held), 2, 7, None);
        assert!(
            same_pixels(&a, &b),
            "{kind}: keys that hold still moved a light"
        );
    }
}

fn bad_light_keys_name_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let view = wall_view(dir.path(), "single");
    let cases = [
        (
            "[[light]]\nkind = \"point\"\nposition = [0, 0, 0]\nintensity = [1, 1, 1]\n\
             transform = [{ t = 0 }, { t = 1, translate = [1, 0, 0] }, { t = 0.5 }]\n",
            "light[0].transform[2].t",
        ),
        (
            "[[light]]\nkind = \"rect\"\ntransform = [{ t = 0 }, { t = nan }]\n",
            "light[0].transform[1].t",
        ),
        (
            "[[light]]\nkind = \"spot\"\nfrom = [0, 0, 0]\nto = [0, 0, 1]\nintensity = [1, 1, 1]\n\
             transform = [{ t = 0 }, { t = 1, translate = [inf, 0, 0] }]\n",
            "light[0].transform[1].translate",
        ),
        (
            "[[light]]\nkind = \"environment\"\nradiance = [1, 1, 1]\n\
             transform = [{ t = 0 }, { t = 1, rotate = [0, 90, 0] }]\n",
            "light[0].transform",
        ),
    ];
    for (light, field) in cases {
        let p = dir.path().join("bad.toml");
        std::fs::write(&p, view.clone() + light).unwrap();
        let out = dir.path().join("bad.exr");
        support::refused(
            &["render", support::s(&p), "-o", support::s(&out)],
            &[field],
            Some(&out),
        );
    }
}

fn info_lists_a_moving_light() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("lights.toml");
    let text = wall_view(dir.path(), "single")
        + &sliding_point().replace("[[light]]", "[[light]]\nname = \"key\"");
    std::fs::write(&p, text).unwrap();
    let (code, out, err) = support::run_murk(&["info", support::s(&p)]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("moving light \"key\": 2 keys over t = 0..1, up to 16 units"),
        "{out}"
    );
    let (code, json, _) = support::run_murk(&["info", "--json", support::s(&p)]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    let moving = &v["motion"]["moving"];
    assert_eq!(moving[0]["kind"], "light", "{json}");
    assert!((moving[0]["max_displacement"].as_f64().unwrap() - 16.0).abs() < 1e-4);
}

/// Each moving light's position at its keys' times, as the render carries
/// it: M(t)·M(0)⁻¹ applied to its position at the frame (a point light's
/// position, an area light's centre).
#[cfg(feature = "usd")]
fn key_positions(s: &murk::scene::Scene) -> Vec<Vec<(f32, glam::Vec3A)>> {
    use murk::scene::LightSettings as L;
    s.light_motion
        .iter()
        .map(|m| {
            let at0 = murk::animated_transform::AnimatedTransform::new(&m.keys)
                .expect("moving keys")
                .at(0.0);
            let p = match &s.lights[m.light] {
                L::Point { position, .. } => glam::Vec3A::from(*position),
                L::Rect(a) => a.transform.to_affine("transform").unwrap().translation,
                other => panic!("{other:?}"),
            };
            m.keys
                .iter()
                .map(|(t, k)| (*t, (*k * at0.inverse()).transform_point3a(p)))
                .collect()
        })
        .collect()
}

/// Whether two lists of keyed positions agree to within 1e-4.
#[cfg(feature = "usd")]
fn same_keys(a: &[Vec<(f32, glam::Vec3A)>], b: &[Vec<(f32, glam::Vec3A)>]) -> bool {
    a.len() == b.len()
        && a.iter().zip(b).all(|(a, b)| {
            a.len() == b.len()
                && a.iter()
                    .zip(b)
                    .all(|(x, y)| x.0 == y.0 && (x.1 - y.1).length() < 1e-4)
        })
}

#[cfg(feature = "usd")]
fn usd_time_sampled_lights_move_as_their_scene_file_twin() {
    let dir = tempfile::tempdir().unwrap();
    // A point light moving by its own translate's time samples, a rect
    // light by its parent Xform's: both over frames 1..2 of a stage whose
    // camera's shutter is [0, 1].
    let stage = dir.path().join("lights.usda");
    crate::motion_meshes::write_stage(
        &stage,
        r#"
import sys
from pxr import Usd, UsdGeom, UsdLux, Gf
st = Usd.Stage.CreateNew(sys.argv[1])
st.SetStartTimeCode(1); st.SetEndTimeCode(1)
UsdGeom.SetStageUpAxis(st, UsdGeom.Tokens.y)
w = UsdGeom.Xform.Define(st, "/World")
st.SetDefaultPrim(w.GetPrim())
cam = UsdGeom.Camera.Define(st, "/World/cam")
cam.AddTranslateOp().Set(Gf.Vec3d(0, 0, 10))
cam.GetShutterOpenAttr().Set(0.0); cam.GetShutterCloseAttr().Set(1.0)
p = UsdLux.SphereLight.Define(st, "/World/key")
p.CreateTreatAsPointAttr(True); p.CreateNormalizeAttr(True)
op = p.AddTranslateOp()
op.Set(Gf.Vec3d(-2, 1, 0), 1.0); op.Set(Gf.Vec3d(2, 1, 0), 2.0)
rig = UsdGeom.Xform.Define(st, "/World/rig")
rop = rig.AddTranslateOp()
rop.Set(Gf.Vec3d(0, 3, 0), 1.0); rop.Set(Gf.Vec3d(0, 3, 4), 2.0)
r = UsdLux.RectLight.Define(st, "/World/rig/fill")
r.AddRotateXOp().Set(-90.0)
st.GetRootLayer().Save()
"#,
    );
    let usd = murk::import::usd::load_stage(&stage, &Default::default()).expect("stage reads");
    let v = |x: f32, y: f32, z: f32| glam::Vec3A::new(x, y, z);
    let want = [
        vec![(0.0, v(-2.0, 1.0, 0.0)), (1.0, v(2.0, 1.0, 0.0))],
        vec![(0.0, v(0.0, 3.0, 0.0)), (1.0, v(0.0, 3.0, 4.0))],
    ];
    let got = key_positions(&usd);
    assert!(same_keys(&got, &want), "{got:?}");
    // murk convert of the scene-file twin writes time samples that read
    // back to the same keys, and pxr sees them.
    let twin = dir.path().join("twin.toml");
    let text = wall_view(dir.path(), "single")
        + &sliding_point().replace("[[light]]", "[[light]]\nname = \"key\"");
    std::fs::write(&twin, text).unwrap();
    let out = dir.path().join("twin.usda");
    let (code, _, err) = support::run_murk(&["convert", support::s(&twin), support::s(&out)]);
    assert_eq!(code, 0, "{err}");
    let back =
        murk::import::usd::load_stage(&out, &Default::default()).expect("converted stage reads");
    let scene = murk::import::scene_file::load_scene(&twin).unwrap();
    let (a, b) = (key_positions(&back), key_positions(&scene));
    assert!(same_keys(&a, &b), "{a:?} vs {b:?}");
    let py = std::process::Command::new(support::need(support::Peer::Usd))
        .arg("-c")
        .arg(
            "import sys\nfrom pxr import Usd, UsdGeom\nst = Usd.Stage.Open(sys.argv[1])\n\
             p = [x for x in st.Traverse() if x.GetName() == 'key'][0]\n\
             x = UsdGeom.Xformable(p)\n\
             for t in (1.0, 1.5, 2.0):\n    \
             print(t, list(x.ComputeLocalToWorldTransform(t).ExtractTranslation()))\n",
        )
        .arg(&out)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&py.stdout);
    assert!(
        py.status.success(),
        "{}",
        String::from_utf8_lossy(&py.stderr)
    );
    let xs: Vec<f64> = text
        .lines()
        .map(|l| {
            let v = l.split('[').nth(1).unwrap().trim_end_matches(']');
            v.split(',').next().unwrap().trim().parse().unwrap()
        })
        .collect();
    assert_eq!(xs.len(), 3, "{text}");
    for (x, want) in xs.iter().zip([X0, 0.0, X1]) {
        assert!((x - want).abs() < 1e-4, "pxr: {text}");
    }
}
