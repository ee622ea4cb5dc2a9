//! UsdLux ShapingAPI on area lights (src/light/shaping.rs): the cone cuts
//! emission to exactly 0 past its angle, leaves it exactly unshaped inside
//! cone·(1 − softness), ramps by 1 − smoothstep in the angle between; the
//! same light from a usd-core stage and from a scene file emits the same.

use std::f32::consts::PI;

use glam::Vec3A;
use murk::light::Light;
#[cfg(feature = "usd")]
use murk::scene::LightSettings;

use crate::light_area::thin_box_scattering;
use crate::support::*;
use crate::support::{trial, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(light_samples_follow_the_cone_and_its_softness),
        trial!(thin_box_outside_the_cone_is_dark_inside_unchanged),
        trial!(bad_shaping_names_light_and_field),
        #[cfg(feature = "usd")]
        trial!(usd_core_spot_emits_as_the_scene_file, Usd),
    ]
}

/// A small sphere light at (0, 0, 2) shining down −Z with `extra` keys.
fn sphere(extra: &str) -> String {
    format!(
        "kind = \"sphere\"\nradius = 0.01\nintensity = 5\n{extra}\ntransform = {{ translate = [0, 0, 2] }}"
    )
}

fn light_of(keys: &str) -> Light {
    let sc = scene(&thin_box_scattering(0.5, keys, "kind = \"single\""));
    Light::new(&sc.lights[0])
}

/// The point at distance 3 from the light, `deg` off its −Z axis.
fn at(deg: f32) -> Vec3A {
    let t = deg.to_radians();
    Vec3A::new(0.0, 0.0, 2.0) + Vec3A::new(t.sin(), 0.0, -t.cos()) * 3.0
}

fn light_samples_follow_the_cone_and_its_softness() {
    let plain = light_of(&sphere(""));
    let shaped = light_of(&sphere("cone_angle = 30\ncone_softness = 0.5"));
    let us: Vec<(f32, f32)> = (0..64)
        .map(|i| ((i as f32 + 0.5) / 64.0, (i * 37 % 64) as f32 / 64.0))
        .collect();
    for (deg, want) in [
        (0.0, Some(1.0)),
        (10.0, Some(1.0)),
        // θs = 15°, θc = 30°: t = (θ − 15)/15, factor 1 − t²(3 − 2t).
        (18.0, None),
        (22.5, None),
        (27.0, None),
        (31.0, Some(0.0)),
        (90.0, Some(0.0)),
        (170.0, Some(0.0)),
    ] {
        let p = at(deg);
        for &u in &us {
            let (a, b) = (plain.sample(p, u), shaped.sample(p, u));
            assert!(a.li.x > 0.0, "{deg}°: the plain light reaches");
            let got = b.li.x / a.li.x;
            match want {
                Some(w) => assert_eq!(got, w, "{deg}°: {b:?} vs {a:?}"),
                None => {
                    // The angle from the sampled point on the light (r = 0.01
                    // at distance 3 moves it by < 0.2°).
                    let th = (p - (Vec3A::new(0.0, 0.0, 2.0))).normalize();
                    let th = th.dot(Vec3A::NEG_Z).acos() * 180.0 / PI;
                    let t = (th - 15.0) / 15.0;
                    let w = 1.0 - t * t * (3.0 - 2.0 * t);
                    assert!((got - w).abs() < 0.03, "{deg}°: {got} vs {w}");
                    assert_eq!(a.pdf, b.pdf);
                }
            }
        }
    }
    // At 22.5° the ramp is at its middle: ½.
    let mid = shaped.sample(at(22.5), (0.5, 0.5)).li.x / plain.sample(at(22.5), (0.5, 0.5)).li.x;
    assert!((mid - 0.5).abs() < 0.02, "{mid}");
}

fn thin_box_outside_the_cone_is_dark_inside_unchanged() {
    for integ in [
        "kind = \"single\"\nstep = 0.01",
        "kind = \"volpath\"\nmax_depth = 2",
    ] {
        // volpath's free flights scatter in few samples: sums, not pixels.
        let render =
            |l: &str| render_scene(&scene(&thin_box_scattering(0.5, l, integ)), 64, 3, None);
        let sum = |v: &[f32]| v.iter().map(|x| *x as f64).sum::<f64>();
        let beauty = |f: &murk::film::Film| f.pixels.iter().map(|p| p.beauty.x).collect::<Vec<_>>();
        // On the axis, well inside θs: the very same image as unshaped.
        let plain = beauty(&render(&sphere("")));
        let inside = beauty(&render(&sphere("cone_angle = 30\ncone_softness = 0.2")));
        assert!(sum(&plain) > 0.0, "{integ}: {plain:?}");
        assert_eq!(plain, inside, "{integ}");
        // The light moved 60° off the box (tilted back about Y so its −Z
        // still points down): the box is outside the cone, exactly dark.
        let off = |cone: &str| {
            format!(
                "kind = \"sphere\"\nradius = 0.01\nintensity = 5\n{cone}\ntransform = {{ translate = [1.7320508, 0, 1] }}"
            )
        };
        let lit = beauty(&render(&off("")));
        assert!(sum(&lit) > 0.0, "{integ}: {lit:?}");
        let dark = beauty(&render(&off("cone_angle = 30\ncone_softness = 0.2")));
        assert!(dark.iter().all(|v| *v == 0.0), "{integ}: {dark:?}");
        // Focus 2 with a black tint at 60°: cos²60° = ¼ of the plain light.
        let f = beauty(&render(&off("focus = 2")));
        let ratio = sum(&f) / sum(&lit);
        assert!((ratio - 0.25).abs() < 0.01, "{integ}: {f:?} vs {lit:?}");
    }
}

fn bad_shaping_names_light_and_field() {
    for (keys, needle) in [
        ("cone_angle = -1", "light[0].cone_angle"),
        ("cone_angle = nan", "light[0].cone_angle"),
        (
            "cone_angle = 30\ncone_softness = 1.5",
            "light[0].cone_softness",
        ),
        (
            "cone_angle = 30\ncone_softness = -0.1",
            "light[0].cone_softness",
        ),
        ("focus = -2", "light[0].focus"),
        ("focus = 1\nfocus_tint = [0, -1, 0]", "light[0].focus_tint"),
    ] {
        let toml = thin_box_scattering(0.5, &sphere(keys), "kind = \"single\"");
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
fn usd_core_spot_emits_as_the_scene_file() {
    use std::process::Command;
    let py = need(Peer::Usd);
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("spot.usda");
    // A Solaris-style spot: SphereLight + ShapingAPI, authored by usd-core.
    let script = "import sys\nfrom pxr import Usd, UsdLux, UsdGeom, Gf\n\
        st = Usd.Stage.CreateNew(sys.argv[1])\n\
        l = UsdLux.SphereLight.Define(st, '/World/Spot')\n\
        l.CreateRadiusAttr(0.01)\nl.CreateIntensityAttr(5.0)\n\
        l.AddTranslateOp().Set(Gf.Vec3d(0, 0, 2))\n\
        s = UsdLux.ShapingAPI.Apply(l.GetPrim())\n\
        s.CreateShapingConeAngleAttr(30.0)\ns.CreateShapingConeSoftnessAttr(0.4)\n\
        s.CreateShapingFocusAttr(2.0)\ns.CreateShapingFocusTintAttr(Gf.Vec3f(0.2, 0.1, 0.0))\n\
        d = UsdLux.DiskLight.Define(st, '/World/Bad')\n\
        m = UsdGeom.Mesh.Define(st, '/World/Floor')\n\
        m.CreatePointsAttr([(-1, 0, -1), (1, 0, -1), (1, 0, 1)])\n\
        m.CreateFaceVertexCountsAttr([3])\nm.CreateFaceVertexIndicesAttr([0, 1, 2])\n\
        st.GetRootLayer().Save()\n";
    let o = Command::new(&py)
        .arg("-c")
        .arg(script)
        .arg(&p)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let sc = murk::import::usd::load_stage(&p, &Default::default()).expect("stage loads");
    let spot = sc
        .lights
        .iter()
        .find(|l| matches!(l, LightSettings::Sphere(_)));
    let Some(LightSettings::Sphere(a)) = spot else {
        panic!(
            "a shaped SphereLight is a sphere area light: {:?}",
            sc.lights
        )
    };
    assert_eq!(a.cone_angle, Some(30.0));
    assert!((a.cone_softness - 0.4).abs() < 1e-6 && a.focus == 2.0);
    let from_usd = Light::new(spot.unwrap());
    let from_file = light_of(&sphere(
        "cone_angle = 30\ncone_softness = 0.4\nfocus = 2\nfocus_tint = [0.2, 0.1, 0.0]",
    ));
    let mut lit = 0;
    for deg in [0.0, 8.0, 20.0, 25.0, 29.0, 45.0, 120.0] {
        for u in [(0.1, 0.2), (0.5, 0.5), (0.9, 0.7)] {
            let (a, b) = (from_usd.sample(at(deg), u), from_file.sample(at(deg), u));
            assert!(
                (a.li - b.li).abs().max_element() <= 1e-6 * b.li.max_element(),
                "{deg}°"
            );
            assert_eq!(a.pdf, b.pdf);
            lit += (a.li.x > 0.0) as u32;
        }
    }
    assert!(lit > 0 && lit < 21, "{lit} of 21 lit");
    // Bad softness on the DiskLight: one line naming the prim and input.
    let bad = "import sys\nfrom pxr import Usd, UsdLux\n\
        st = Usd.Stage.Open(sys.argv[1])\n\
        s = UsdLux.ShapingAPI.Apply(st.GetPrimAtPath('/World/Bad'))\n\
        s.CreateShapingConeSoftnessAttr(1.5)\nst.GetRootLayer().Save()\n";
    let o = Command::new(&py)
        .arg("-c")
        .arg(bad)
        .arg(&p)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let e = murk::import::usd::load_stage(&p, &Default::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("/World/Bad") && e.contains("inputs:shaping:cone:softness") && !e.contains('\n'),
        "{e}"
    );
}
