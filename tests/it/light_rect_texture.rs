//! A rect light's texture (docs/user/lights.md#textured-rect-lights): a
//! constant texture k is the untextured rect × k; a two-colour texture
//! lights a thin box under each half by the solid angle of each half
//! (docs/dev/conventions.md#area-lights), image column 0 at local +X; a
//! usd-core RectLight with `inputs:texture:file` emits as the scene file;
//! `murk convert` writes the texture to `.usda` and the stage emits as
//! the scene file, `murk info` of the stage names it; a missing or unreadable texture
//! is one line naming light and field.

use std::f64::consts::PI;
use std::path::Path;
use std::process::Command;

use glam::Vec3A;
use murk::light::Light;
#[cfg(feature = "usd")]
use murk::scene::LightSettings;

use crate::light_area::thin_box_scattering;
use crate::support::*;
use crate::support::{trial, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(constant_texture_is_the_plain_rect_times_k),
        trial!(two_colour_texture_lights_each_half_by_its_solid_angle),
        trial!(volpath_under_a_textured_rect_matches_single_scatter),
        trial!(bad_textures_name_light_and_field),
        #[cfg(feature = "usd")]
        trial!(usd_core_textured_rect_emits_as_the_scene_file, Usd),
        #[cfg(feature = "usd")]
        trial!(convert_keeps_the_texture_and_info_names_it),
    ]
}

/// Radiance, height of the rect above the boxes, its size.
const L: f64 = 5.0;
const D: f64 = 1.0;
const W: f64 = 2.0;
const H: f64 = 1.0;

/// A rect of W × H at z = D shining down −Z, with `extra` keys.
fn rect(extra: &str) -> String {
    format!(
        "kind = \"rect\"\nsize = [{W}, {H}]\nintensity = {L}\n{extra}\ntransform = {{ translate = [0, 0, {D}] }}"
    )
}

/// An optically thin box (τ = 10⁻³, 0.1 wide) centred at (x, 0, 0), seen
/// from −Y through a narrow lens, lit by `light`.
fn thin_box_at(x: f64, light: &str, integrator: &str) -> String {
    box_at(x, 0.01, light, integrator)
}

/// `thin_box_at` with scattering coefficient `sigma_s`.
fn box_at(x: f64, sigma_s: f64, light: &str, integrator: &str) -> String {
    // light_area's box, moved to x and looked at from −Y.
    let toml = thin_box_scattering(sigma_s as f32, light, integrator);
    let (a, b) = (x - 0.05, x + 0.05);
    toml.replace(
        "from = [-30, 0, 0]\nto = [0, 0, 0]",
        &format!("from = [{x}, -30, 0]\nto = [{x}, 0, 0]\nup = [0, 0, 1]"),
    )
    .replace(
        "min = [-0.05, -0.05, -0.05]\nmax = [0.05, 0.05, 0.05]",
        &format!("min = [{a}, -0.05, -0.05]\nmax = [{b}, 0.05, 0.05]"),
    )
}

fn write_texture(path: &Path, w: usize, h: usize, f: impl Fn(usize, usize) -> [f32; 3] + Sync) {
    exr::prelude::write_rgb_file(path, w, h, |x, y| {
        let c = f(x, y);
        (c[0], c[1], c[2])
    })
    .unwrap();
}

fn toml_path(p: &Path) -> String {
    p.display().to_string().replace('\\', "/")
}

fn constant_texture_is_the_plain_rect_times_k() {
    let dir = tempfile::tempdir().unwrap();
    let tex = dir.path().join("k.exr");
    // Powers of two: L·k·x = L·x·k in f32, whatever the order.
    let k = [0.5f32, 2.0, 0.25];
    write_texture(&tex, 5, 3, |_, _| k);
    let textured = rect(&format!("texture = \"{}\"", toml_path(&tex)));
    // The light itself, at points above, below and beside the rect.
    let (plain_l, tex_l) = (
        Light::new(&scene(&thin_box_at(0.0, &rect(""), "kind = \"single\"")).lights[0]),
        Light::new(&scene(&thin_box_at(0.0, &textured, "kind = \"single\"")).lights[0]),
    );
    for p in [
        Vec3A::new(0.3, -0.2, 0.0),
        Vec3A::new(2.0, 1.0, -0.5),
        Vec3A::new(-0.9, 0.4, 0.7),
    ] {
        for u in [(0.1, 0.9), (0.5, 0.5), (0.97, 0.03)] {
            let (a, b) = (plain_l.sample(p, u), tex_l.sample(p, u));
            assert!(a.li.x > 0.0);
            assert_eq!((a.wi, a.pdf, a.dist), (b.wi, b.pdf, b.dist));
            assert_eq!(a.li * Vec3A::from(k), b.li, "{p} {u:?}");
        }
    }
    // Rendered by single scattering and by volpath (which also meets the
    // rect along its paths): the plain image × k.
    for integ in [
        "kind = \"single\"\nstep = 0.01",
        "kind = \"volpath\"\nmax_depth = 3",
    ] {
        // A thick box: volpath's free flights scatter in few samples.
        let render = |l: &str| render_scene(&scene(&box_at(0.0, 10.0, l, integ)), 16, 3, None);
        let (plain, tex) = (render(&rect("")), render(&textured));
        let mut lit = 0;
        for (a, b) in plain.pixels.iter().zip(&tex.pixels) {
            let want = a.beauty * Vec3A::from(k);
            let err = (b.beauty - want).abs().max_element();
            assert!(
                err <= 1e-6 * want.max_element().max(1e-30),
                "{integ}: {b:?} vs {a:?}"
            );
            lit += (a.beauty.x > 0.0) as u32;
        }
        assert!(lit > 0, "{integ}: nothing lit");
    }
}

/// Ω of the part x ∈ [x0, x1], y ∈ [−H/2, H/2] of the rect seen from p on
/// the z = 0 plane: ∫ cos θ / r² dA by a 400 × 400 midpoint rule.
fn omega_part(p: [f64; 2], x0: f64, x1: f64) -> f64 {
    let n = 400;
    let (dx, dy) = ((x1 - x0) / n as f64, H / n as f64);
    let mut s = 0.0;
    for i in 0..n {
        for j in 0..n {
            let x = x0 + (i as f64 + 0.5) * dx - p[0];
            let y = -H / 2.0 + (j as f64 + 0.5) * dy - p[1];
            let r2 = x * x + y * y + D * D;
            s += D / (r2 * r2.sqrt());
        }
    }
    s * dx * dy
}

fn two_colour_texture_lights_each_half_by_its_solid_angle() {
    const SPP: u32 = 64;
    let dir = tempfile::tempdir().unwrap();
    let tex = dir.path().join("half.exr");
    write_halves(&tex);
    let light = rect(&format!("texture = \"{}\"", toml_path(&tex)));
    for bx in [0.5, -0.5] {
        let film = render_scene(
            &scene(&thin_box_at(bx, &light, "kind = \"single\"\nstep = 0.01")),
            SPP,
            3,
            None,
        );
        let (red, blue) = (
            omega_part([bx, 0.0], 0.0, W / 2.0),
            omega_part([bx, 0.0], -W / 2.0, 0.0),
        );
        let (mut got, mut want) = ([0.0f64; 3], [0.0f64; 3]);
        for p in &film.pixels {
            let k = (1.0 - p.transmittance.x as f64) * L / (4.0 * PI);
            want[0] += k * red;
            want[2] += k * blue;
            got[0] += p.beauty.x as f64;
            got[1] += p.beauty.y as f64;
            got[2] += p.beauty.z as f64;
        }
        eprintln!(
            "box at x = {bx}, {SPP} spp: murk R {:.5e} B {:.5e}, closed form R {:.5e} B {:.5e}, error R {:+.3} % B {:+.3} %",
            got[0], got[2], want[0], want[2],
            (got[0] / want[0] - 1.0) * 100.0,
            (got[2] / want[2] - 1.0) * 100.0
        );
        assert_eq!(got[1], 0.0, "no green anywhere");
        for c in [0, 2] {
            assert!(
                (got[c] / want[c] - 1.0).abs() < 0.01,
                "box at {bx}, channel {c}: {got:?} vs {want:?}"
            );
        }
        // The box under its half sees mostly that half's colour.
        let (near, far) = if bx > 0.0 { (0, 2) } else { (2, 0) };
        assert!(got[near] > 2.0 * got[far], "{bx}: {got:?}");
    }
}

/// Column 0 (the image's left, at local +X) red, column 1 blue.
fn write_halves(path: &Path) {
    write_texture(path, 2, 1, |x, _| {
        if x == 0 {
            [1.0, 0.0, 0.0]
        } else {
            [0.0, 0.0, 1.0]
        }
    });
}

/// volpath with one bounce in a thick box under the red half against
/// single scattering: both exact in expectation. (MIS gives volpath's paths
/// that meet the rect little weight here: a mirrored texel lookup on those
/// hits moved B by 0.5 % only, so this checks the light samples' texels.)
fn volpath_under_a_textured_rect_matches_single_scatter() {
    let dir = tempfile::tempdir().unwrap();
    let tex = dir.path().join("half.exr");
    write_halves(&tex);
    let light = rect(&format!("texture = \"{}\"", toml_path(&tex)));
    let thick = |integ: &str| {
        box_at(0.5, 10.0, &light, integ).replace("width = 2\nheight = 2", "width = 1\nheight = 1")
    };
    let s = render_scene(
        &scene(&thick("kind = \"single\"\nstep = 0.002")),
        64,
        3,
        None,
    );
    let v = render_scene(
        &scene(&thick("kind = \"volpath\"\nmax_depth = 1")),
        40_000,
        3,
        None,
    );
    let (a, b) = (s.pixels[0].beauty, v.pixels[0].beauty);
    eprintln!("single {a}, volpath (1 bounce) {b}");
    for c in [0, 2] {
        assert!((b[c] / a[c] - 1.0).abs() < 0.02, "channel {c}: {b} vs {a}");
    }
    assert!(a.x > 2.0 * a.z, "{a}");
}

fn bad_textures_name_light_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let junk = dir.path().join("junk.exr");
    std::fs::write(&junk, b"not an exr").unwrap();
    let good = dir.path().join("ok.exr");
    write_texture(&good, 2, 2, |_, _| [1.0; 3]);
    let disk = format!(
        "kind = \"disk\"\nradius = 0.5\ntexture = \"{}\"",
        toml_path(&good)
    );
    for (light, needle) in [
        (rect("texture = \"no/such/tex.exr\""), "light[0].texture"),
        (
            rect(&format!("texture = \"{}\"", toml_path(&junk))),
            "light[0].texture",
        ),
        (disk, "light[0].texture"),
    ] {
        let toml = thin_box_at(0.0, &light, "kind = \"single\"");
        let e = murk::import::scene_file::parse_scene(&toml, Path::new("bad.toml"), Path::new("."))
            .expect_err(&light)
            .to_string();
        assert!(e.contains(needle) && !e.contains('\n'), "{light}: {e}");
    }
    // On the command line: exit 2, one line, no image.
    let sc = dir.path().join("bad.toml");
    let light = rect("texture = \"missing.exr\"");
    std::fs::write(&sc, thin_box_at(0.0, &light, "kind = \"single\"")).unwrap();
    let out = dir.path().join("o.exr");
    let o = Command::new(murk_bin())
        .arg("render")
        .arg(&sc)
        .arg("-o")
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("light[0].texture") && err.trim().lines().count() == 1,
        "{err}"
    );
    assert!(!out.exists());
}

#[cfg(feature = "usd")]
fn usd_core_textured_rect_emits_as_the_scene_file() {
    let py = need(Peer::Usd);
    let dir = tempfile::tempdir().unwrap();
    let tex = dir.path().join("grad.exr");
    write_texture(&tex, 4, 3, |x, y| {
        [0.2 + x as f32, 1.0 + y as f32, 0.5 * (x + y) as f32]
    });
    let script = |missing: bool| {
        format!(
            "import sys\nfrom pxr import Usd, UsdLux, UsdGeom, Gf, Sdf\n\
             st = Usd.Stage.CreateNew(sys.argv[1])\n\
             l = UsdLux.RectLight.Define(st, '/World/Key')\n\
             l.CreateWidthAttr({W})\nl.CreateHeightAttr({H})\nl.CreateIntensityAttr({L})\n\
             l.CreateTextureFileAttr(Sdf.AssetPath('{}'))\n\
             l.AddTranslateOp().Set(Gf.Vec3d(0, 0, {D}))\n\
             m = UsdGeom.Mesh.Define(st, '/World/Floor')\n\
             m.CreatePointsAttr([(-1, 0, -1), (1, 0, -1), (1, 0, 1)])\n\
             m.CreateFaceVertexCountsAttr([3])\nm.CreateFaceVertexIndicesAttr([0, 1, 2])\n\
             st.GetRootLayer().Save()\n",
            if missing { "nope.exr" } else { "grad.exr" }
        )
    };
    let write = |missing: bool| {
        let stage = dir
            .path()
            .join(if missing { "bad.usda" } else { "rect.usda" });
        let o = Command::new(&py)
            .arg("-c")
            .arg(script(missing))
            .arg(&stage)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        stage
    };
    let stage = write(false);
    let sc = murk::import::usd::load_stage(&stage, &Default::default()).expect("stage loads");
    let Some(l) = sc
        .lights
        .iter()
        .find(|l| matches!(l, LightSettings::Rect(_)))
    else {
        panic!("a RectLight is a rect: {:?}", sc.lights)
    };
    let from_usd = Light::new(l);
    let file = scene(&thin_box_at(
        0.0,
        &rect(&format!("texture = \"{}\"", toml_path(&tex))),
        "kind = \"single\"",
    ));
    let from_file = Light::new(&file.lights[0]);
    let mut seen = Vec::new();
    for p in [Vec3A::new(0.3, -0.2, 0.0), Vec3A::new(-1.5, 0.6, 0.2)] {
        for i in 0..16 {
            let u = ((i as f32 + 0.5) / 16.0, (i * 7 % 16) as f32 / 16.0 + 0.03);
            let (a, b) = (from_usd.sample(p, u), from_file.sample(p, u));
            assert!(
                (a.li - b.li).abs().max_element() <= 1e-6 * b.li.max_element(),
                "{p} {u:?}: {a:?} vs {b:?}"
            );
            assert_eq!(a.pdf, b.pdf);
            seen.push(b.li.x);
        }
    }
    seen.sort_by(f32::total_cmp);
    seen.dedup();
    assert!(seen.len() >= 3, "the samples see several texels: {seen:?}");
    // A texture that resolves to no file: one line naming prim and input.
    let stage = write(true);
    let e = murk::import::usd::load_stage(&stage, &Default::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("/World/Key") && e.contains("inputs:texture:file") && !e.contains('\n'),
        "{e}"
    );
}

/// The same light samples (radiance and density) from `a` and `b`.
#[cfg(feature = "usd")]
fn assert_same_samples(a: &Light, b: &Light) {
    for p in [Vec3A::new(0.3, -0.2, 0.0), Vec3A::new(-1.5, 0.6, 0.2)] {
        for i in 0..16 {
            let u = ((i as f32 + 0.5) / 16.0, (i * 7 % 16) as f32 / 16.0 + 0.03);
            let (x, y) = (a.sample(p, u), b.sample(p, u));
            assert!(
                (x.li - y.li).abs().max_element() <= 1e-5 * y.li.max_element(),
                "{p} {u:?}: {x:?} vs {y:?}"
            );
            assert!((x.pdf - y.pdf).abs() <= 1e-5 * y.pdf, "{x:?} vs {y:?}");
        }
    }
}

#[cfg(feature = "usd")]
fn convert_keeps_the_texture_and_info_names_it() {
    let dir = tempfile::tempdir().unwrap();
    let tex = dir.path().join("tex").join("grad.exr");
    std::fs::create_dir(tex.parent().unwrap()).unwrap();
    write_texture(&tex, 4, 3, |x, y| {
        [0.2 + x as f32, 1.0 + y as f32, 0.5 * (x + y) as f32]
    });
    let toml = thin_box_at(
        0.0,
        &rect("texture = \"tex/grad.exr\""),
        "kind = \"single\"",
    );
    let file = dir.path().join("scene.toml");
    std::fs::write(&file, &toml).unwrap();
    // Beside the scene file: `murk info` reads assets under the stage's folder.
    let stage = dir.path().join("scene.usda");
    let (code, _, err) = run_murk(&["convert", s(&file), s(&stage)]);
    assert_eq!(code, 0, "{err}");
    let text = std::fs::read_to_string(&stage).unwrap();
    let line = text
        .lines()
        .find(|l| l.contains("inputs:texture:file"))
        .unwrap_or_else(|| panic!("no texture in {text}"));
    assert!(line.contains("tex/grad.exr"), "{line}");
    // `murk info` of the stage lists the light with its texture.
    let (code, out, err) = run_murk(&["info", s(&stage)]);
    assert_eq!(code, 0, "{err}");
    let info = out.lines().find(|l| l.contains("RectLight")).unwrap_or("");
    assert!(
        info.contains("texture") && info.contains("grad.exr"),
        "{out}"
    );
    let back = murk::import::usd::load_stage(&stage, &Default::default()).expect("stage loads");
    let Some(l) = back
        .lights
        .iter()
        .find(|l| matches!(l, LightSettings::Rect(_)))
    else {
        panic!("the rect reads back: {:?}", back.lights)
    };
    let parsed = murk::import::scene_file::parse_scene(&toml, &file, dir.path()).unwrap();
    assert_same_samples(&Light::new(l), &Light::new(&parsed.lights[0]));
}
