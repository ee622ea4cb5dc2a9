//! Moving meshes (docs/user/motion-blur.md#moving-cameras-volumes-and-meshes):
//! an opaque quad moved by its keys against the shutter-coverage closed
//! form, its shadow at the sample's time, closed shutters bit for bit, its
//! motion vectors against the analytic projection, a USD Mesh moved by
//! time-sampled xformOps against its scene-file twin, bad keys named in
//! one line, and `murk info` listing what moves in a scene file.

use std::path::Path;

use murk::film::{aov_values, Aov, Film};
use murk::import::scene_file::parse_scene;
use murk::scene::Scene;

use crate::support::{self, trial, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(a_sliding_quad_hides_each_column_for_its_shutter_fraction),
        trial!(a_sliding_quad_shadows_the_floor_at_the_sample_time),
        trial!(closed_shutters_render_moving_meshes_bit_identically),
        trial!(motion_vectors_of_a_moving_quad_match_the_projection),
        trial!(bad_mesh_keys_name_the_field),
        trial!(info_lists_what_moves_in_a_scene_file),
        #[cfg(feature = "usd")]
        trial!(usd_time_sampled_meshes_move_as_their_scene_file_twin, Usd),
    ]
}

/// Film size of `sliding_quad`: one world unit a pixel.
const W: u32 = 32;
const H: u32 = 4;

/// motion_volumes' sliding-box view (an orthographic camera over a 32 × 4
/// film of one world unit per pixel, image right +x, looking along +z, the
/// shutter over the frame's first frame, the emission integrator) with a
/// white background and `quad.obj` (an 8-wide black quad at z = 0.5, its
/// keys appended by each test) for the box.
pub(crate) fn sliding_quad() -> String {
    view()
        + "[background]\nradiance = [1, 1, 1]\n\n[[mesh]]\nfile = \"quad.obj\"\n\
           material = { kind = \"diffuse\", color = [0, 0, 0] }\n"
}

/// motion_volumes' `SLIDING_BOX` up to its volume: camera, film, integrator.
fn view() -> String {
    let b = crate::motion_volumes::SLIDING_BOX;
    b[..b.find("[[volume]]").expect("the box's volume")].to_string()
}

/// Runs the usd-core `script` with the stage's path `p` as its argument.
#[cfg(feature = "usd")]
pub(crate) fn write_stage(p: &Path, script: &str) {
    let o = std::process::Command::new(support::need(support::Peer::Usd))
        .arg("-c")
        .arg(script)
        .arg(p)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// Sliding 8 units along −x over the shutter.
pub(crate) const SLIDE: &str = "transform = [{ t = 0 }, { t = 1, translate = [-8, 0, 0] }]\n";

/// A quad over x ∈ [−4, 4], y ∈ [−10, 10] at z = `z`, facing −z.
pub(crate) fn write_quad(dir: &Path, name: &str, z: f32) {
    let obj =
        format!("o quad\nv -4 -10 {z}\nv 4 -10 {z}\nv 4 10 {z}\nv -4 10 {z}\nf 1 3 2\nf 1 4 3\n");
    std::fs::write(dir.join(name), obj).unwrap();
}

pub(crate) fn parse_in(dir: &Path, toml: &str) -> Scene {
    parse_scene(toml, &dir.join("s.toml"), dir).expect("scene parses")
}

/// The fraction of column `x`'s samples (of `spp` per pixel) that see the
/// background, against 1 − f with f the fraction of the shutter the quad
/// covers the column's centre, within 4σ of a Bernoulli(f) mean; at least
/// 12 columns partly covered.
pub(crate) fn assert_column_coverage(
    film: &Film,
    spp: u32,
    value: impl Fn(&Film, u32, u32) -> f64,
) {
    let n = (spp * H) as f64;
    let mut partial = 0;
    for x in 0..W {
        let xc = x as f64 + 0.5 - (W / 2) as f64;
        let f = crate::motion_blur::coverage(xc, 4.0, 8.0);
        let got = (0..H).map(|y| value(film, x, y)).sum::<f64>() / H as f64;
        let sigma = (f * (1.0 - f) / n).sqrt();
        assert!(
            (got - (1.0 - f)).abs() <= 4.0 * sigma + 1e-5,
            "column {x}: {got:.5}, closed form {:.5} (f = {f:.4}, σ = {sigma:.5})",
            1.0 - f
        );
        partial += (f > 0.05 && f < 0.95) as u32;
    }
    assert!(partial >= 12, "only {partial} columns are partly covered");
}

fn a_sliding_quad_hides_each_column_for_its_shutter_fraction() {
    let dir = tempfile::tempdir().unwrap();
    write_quad(dir.path(), "quad.obj", 0.5);
    let spp = 64;
    for kind in ["emission", "volpath"] {
        let text = sliding_quad().replace("\"emission\"", &format!("{kind:?}")) + SLIDE;
        let scene = parse_in(dir.path(), &text);
        assert_eq!(scene.mesh_motion.len(), 1, "{kind}");
        let film = support::render_scene(&scene, spp, 3, None);
        // Each sample sees the black quad (0) or the background (1).
        assert_column_coverage(&film, spp, |f, x, y| f.get(x, y).beauty.x as f64);
    }
}

/// A white wall at z = 1 facing the camera, lit by a distant light from
/// above (+y) and the camera's side, and a black roof at y = 20 (out of
/// view) over x ∈ [−4, 4] sliding as the quad does: each column of the
/// wall is in the roof's shadow for the fraction of the shutter the roof
/// covers it (the light has no x component), so shadow rays must meet the
/// roof at the sample's time.
fn a_sliding_quad_shadows_the_floor_at_the_sample_time() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("roof.obj"),
        "v -4 20 -30\nv 4 20 -30\nv 4 20 10\nv -4 20 10\nf 1 2 3\nf 1 3 4\n",
    )
    .unwrap();
    std::fs::write(
        dir.path().join("wall.obj"),
        "v -40 -40 1\nv 40 -40 1\nv 40 40 1\nv -40 40 1\nf 1 3 2\nf 1 4 3\n",
    )
    .unwrap();
    let text = view().replace("kind = \"emission\"", "kind = \"single\"")
        + "[[light]]\nkind = \"distant\"\ndirection = [0, -1, 0.5]\nL = [1, 1, 1]\n\n\
           [[mesh]]\nfile = \"wall.obj\"\nmaterial = { kind = \"diffuse\", color = [1, 1, 1] }\n\n\
           [[mesh]]\nfile = \"roof.obj\"\nmaterial = { kind = \"diffuse\", color = [0, 0, 0] }\n"
        + SLIDE;
    let scene = parse_in(dir.path(), &text);
    let spp = 64;
    let film = support::render_scene(&scene, spp, 4, None);
    // Lit, the wall's Lambertian radiance is L·cos θ/π, cos θ between the
    // light's direction and the wall's normal (−z).
    let cos = glam::Vec3::new(0.0, -1.0, 0.5).normalize().z as f64;
    let lit = cos / std::f64::consts::PI;
    assert_column_coverage(&film, spp, |f, x, y| f.get(x, y).beauty.x as f64 / lit);
}

fn same_pixels(a: &Film, b: &Film) -> bool {
    a.pixels.iter().zip(&b.pixels).all(|(p, q)| {
        p.beauty == q.beauty && p.transmittance == q.transmittance && p.alpha == q.alpha
    })
}

fn closed_shutters_render_moving_meshes_bit_identically() {
    let dir = tempfile::tempdir().unwrap();
    write_quad(dir.path(), "quad.obj", 0.5);
    // Lit and grey, over a volume behind it: shading and shadows count.
    let lit = sliding_quad()
        .replace("color = [0, 0, 0]", "color = [0.5, 0.5, 0.5]")
        .replace(
            "[[mesh]]",
            "[[volume]]\nkind = \"homogeneous\"\nmin = [-20, -20, 1]\nmax = [20, 20, 2]\n\
             sigma_a = [0.2, 0.2, 0.2]\nsigma_s = [0.5, 0.5, 0.5]\nle = [0.1, 0.1, 0.1]\n\n\
             [[light]]\nkind = \"point\"\nposition = [2, 3, -4]\nintensity = [30, 30, 30]\n\n[[mesh]]",
        );
    for kind in ["emission", "single", "volpath"] {
        let base = lit.replace("\"emission\"", &format!("{kind:?}"));
        let closed = |s: &str| base.replace("shutter = [0, 1]", &format!("shutter = {s}"));
        let still = parse_in(dir.path(), &closed("[0, 0]"));
        let a = support::render_scene(&still, 2, 7, None);
        for shutter in ["[0, 0]", "[0.5, 0.5]"] {
            let moving = parse_in(dir.path(), &(closed(shutter) + SLIDE));
            assert_eq!(moving.mesh_motion.len(), 1);
            let b = support::render_scene(&moving, 2, 7, None);
            assert!(
                same_pixels(&a, &b),
                "{kind}: shutter {shutter} moved the mesh"
            );
        }
        // Open, over keys that do not move: the still image.
        let held = "transform = [{ t = 0 }, { t = 1 }]\n";
        let open = parse_in(dir.path(), &(base.clone() + held));
        let still_open = parse_in(dir.path(), &base);
        assert!(same_pixels(
            &support::render_scene(&open, 2, 7, None),
            &support::render_scene(&still_open, 2, 7, None)
        ));
    }
}

/// The `motion` AOV of pixel (x, y) and its weight.
fn motion(f: &Film, x: u32, y: u32) -> ([f32; 2], f32) {
    let p = f.get(x, y);
    let [u, v, ..] = aov_values(p, Aov::Motion);
    ([u, v], p.motion[2])
}

fn motion_vectors_of_a_moving_quad_match_the_projection() {
    let dir = tempfile::tempdir().unwrap();
    write_quad(dir.path(), "quad.obj", 0.5);
    let vectors = sliding_quad().replace("height = 4\n", "height = 4\nmotion_vectors = true\n");
    // Orthographic, one unit a pixel: −8 units a frame is 8 pixels left;
    // up 3 units is 3 pixels up.
    for (keys, want) in [
        (SLIDE, [-8.0f32, 0.0]),
        (
            "transform = [{ t = 0 }, { t = 1, translate = [0, 3, 0] }]\n",
            [0.0, 3.0],
        ),
    ] {
        let f = support::render_scene(&parse_in(dir.path(), &(vectors.clone() + keys)), 4, 1, None);
        let mut covered = 0;
        for y in 0..H {
            for x in 0..W {
                let (m, w) = motion(&f, x, y);
                if w > 0.0 {
                    covered += 1;
                    assert!(
                        (m[0] - want[0]).abs() < 1e-3 && (m[1] - want[1]).abs() < 1e-3,
                        "({x}, {y}): {m:?}, want {want:?}"
                    );
                }
            }
        }
        assert!(covered >= 32, "only {covered} pixels covered");
    }
    // Perspective: 1.5 units a frame across at depth 10 is
    // 1.5·16/(10·tan 20°) pixels a frame (the half-width's 16 pixels span
    // z·tan 20° units); a turn about the view axis moves each pixel by
    // ω × r, projected.
    write_quad(dir.path(), "far.obj", 10.0);
    let persp = vectors
        .replace(
            "projection = \"orthographic\"\nxmag = 16\nymag = 2\n",
            "fov = 40\n",
        )
        .replace("from = [0, 0, -5]", "from = [0, 0, 0]")
        .replace("to = [0, 0, 0]", "to = [0, 0, 1]")
        .replace("quad.obj", "far.obj")
        .replace("width = 32\nheight = 4", "width = 32\nheight = 32")
        .replace("shutter = [0, 1]", "shutter = [-0.5, 0.5]");
    let keys = "transform = [{ t = -0.5, translate = [-0.75, 0, 0] }, { t = 0.5, translate = [0.75, 0, 0] }]\n";
    let f = support::render_scene(&parse_in(dir.path(), &(persp.clone() + keys)), 4, 2, None);
    let want = 1.5 * 16.0 / (10.0 * 20f32.to_radians().tan());
    let mut covered = 0;
    for y in 0..32 {
        for x in 0..32 {
            let (m, w) = motion(&f, x, y);
            if w > 0.99 {
                covered += 1;
                assert!(
                    (m[0] - want).abs() < 1e-3 * want && m[1].abs() < 1e-3 * want,
                    "({x}, {y}): {m:?}, want [{want}, 0]"
                );
            }
        }
    }
    assert!(covered >= 64, "only {covered} pixels covered");
    // A quarter turn a frame about the view axis (z, through the quad's
    // centre, counter-clockwise seen from the camera, which looks along
    // +z with +x right and +y up): the pixel (px, py) from the centre moves
    // by ω × r = (π/2)·(−py, px) pixels a frame, whatever the depth.
    let turn =
        "transform = [{ t = -0.5, rotate = [0, 0, -45] }, { t = 0.5, rotate = [0, 0, 45] }]\n";
    let f = support::render_scene(&parse_in(dir.path(), &(persp + turn)), 1, 2, None);
    let w = std::f32::consts::FRAC_PI_2;
    let mut checked = 0;
    for y in 8..24 {
        for x in 8..24 {
            let (m, weight) = motion(&f, x, y);
            if weight < 0.99 {
                continue;
            }
            // Pixel centres, +y up; the sample's jitter moves its point by
            // up to half a pixel: within w·0.71 pixels.
            let (px, py) = (x as f32 + 0.5 - 16.0, 16.0 - (y as f32 + 0.5));
            let handed = [-w * py, w * px];
            let tol = w * 0.71 + 1e-3;
            let off = ((m[0] - handed[0]).abs()).max((m[1] - handed[1]).abs());
            assert!(off <= tol, "({x}, {y}): {m:?}, want ~{handed:?}");
            checked += 1;
        }
    }
    assert!(checked >= 64, "only {checked} pixels checked");
}

fn bad_mesh_keys_name_the_field() {
    let dir = tempfile::tempdir().unwrap();
    write_quad(dir.path(), "quad.obj", 0.5);
    let err = |keys: &str| {
        parse_scene(
            &(sliding_quad() + keys),
            &dir.path().join("s.toml"),
            dir.path(),
        )
        .unwrap_err()
        .to_string()
    };
    let e = err("transform = [{ t = 0 }, { t = 1 }, { t = 0.5, translate = [1, 0, 0] }]\n");
    assert!(
        e.contains("mesh[0].transform[2].t") && e.contains("out of order"),
        "{e}"
    );
    assert!(!e.contains('\n'), "{e}");
    let e = err("transform = [{ t = 0 }, { t = nan }]\n");
    assert!(e.contains("mesh[0].transform[1].t"), "{e}");
    let e = err("transform = [{ t = 0 }, { t = 1, translate = [inf, 0, 0] }]\n");
    assert!(e.contains("mesh[0].transform[1]"), "{e}");
    // An emitting mesh lights the scene from its pose at the frame, so it
    // does not move: one warning names it.
    let glow = sliding_quad().replace(
        "material = { kind = \"diffuse\", color = [0, 0, 0] }",
        "material = { kind = \"diffuse\", color = [0, 0, 0] }\nemission = { intensity = 2 }",
    ) + SLIDE;
    let s = parse_in(dir.path(), &glow);
    assert!(s.mesh_motion.is_empty());
    assert!(
        s.warnings
            .iter()
            .any(|w| w.contains("quad") && w.contains("emits") && w.contains("still")),
        "{:?}",
        s.warnings
    );
}

fn info_lists_what_moves_in_a_scene_file() {
    let dir = tempfile::tempdir().unwrap();
    write_quad(dir.path(), "quad.obj", 0.5);
    let text = crate::motion_volumes::SLIDING_BOX.to_string()
        + "\n[[mesh]]\nfile = \"quad.obj\"\n"
        + "transform = [{ t = 0 }, { t = 0.5, translate = [0, 3, 0] }, { t = 1, translate = [0, 3, 4] }]\n";
    let p = dir.path().join("moving.toml");
    std::fs::write(&p, text).unwrap();
    let (code, out, err) = support::run_murk(&["info", support::s(&p)]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("shutter [0, 1] frames at 24 fps: 2 moving"),
        "{out}"
    );
    assert!(
        out.contains("moving volume \"volume0\": 2 keys over t = 0..1, up to 8 units"),
        "{out}"
    );
    assert!(
        out.contains("moving mesh \"quad\": 3 keys over t = 0..1, up to 5 units"),
        "{out}"
    );
    let (code, json, _) = support::run_murk(&["info", "--json", support::s(&p)]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    let moving = &v["motion"]["moving"];
    assert_eq!(moving.as_array().map(Vec::len), Some(2), "{json}");
    assert_eq!(moving[1]["kind"], "mesh");
    assert!((moving[1]["max_displacement"].as_f64().unwrap() - 5.0).abs() < 1e-4);
    // Closed, nothing moves.
    let closed = dir.path().join("closed.toml");
    std::fs::write(
        &closed,
        std::fs::read_to_string(&p)
            .unwrap()
            .replace("shutter = [0, 1]", "shutter = [0, 0]"),
    )
    .unwrap();
    let (_, out, _) = support::run_murk(&["info", support::s(&closed)]);
    assert!(out.contains("shutter closed"), "{out}");
}

/// `sliding_quad`'s quad as a usd-core stage (frame 1, 24 time codes a
/// second): a Mesh whose parent Xform's (or own) `xformOp:translate` is
/// sampled at 1, 1.5 and 2 along −x, seen by an orthographic camera whose
/// shutter is [0, 1].
#[cfg(feature = "usd")]
fn sliding_mesh_stage(dir: &Path, on_parent: bool) -> Scene {
    let p = dir.join(format!("mesh_{on_parent}.usda"));
    let script = format!(
        "import sys\nfrom pxr import Gf, Usd, UsdGeom\n\
         st = Usd.Stage.CreateNew(sys.argv[1])\n\
         st.SetStartTimeCode(1)\nst.SetEndTimeCode(2)\nst.SetTimeCodesPerSecond(24)\n\
         fx = UsdGeom.Xform.Define(st, '/Fx')\n\
         m = UsdGeom.Mesh.Define(st, '/Fx/Quad')\n\
         m.CreatePointsAttr([(-4, -10, 0.5), (4, -10, 0.5), (4, 10, 0.5), (-4, 10, 0.5)])\n\
         m.CreateFaceVertexCountsAttr([3, 3])\n\
         m.CreateFaceVertexIndicesAttr([0, 2, 1, 0, 3, 2])\n\
         m.CreateSubdivisionSchemeAttr('none')\n\
         m.CreateDisplayColorAttr([(0, 0, 0)])\n\
         op = ({}).AddTranslateOp()\n\
         for t, x in ((1, 0), (1.5, -4), (2, -8)):\n    op.Set(Gf.Vec3d(x, 0, 0), t)\n\
         c = UsdGeom.Camera.Define(st, '/Cam')\n\
         c.CreateProjectionAttr('orthographic')\n\
         c.CreateShutterOpenAttr(0)\nc.CreateShutterCloseAttr(1)\n\
         st.GetRootLayer().Save()\n",
        if on_parent { "fx" } else { "m" },
    );
    write_stage(&p, &script);
    murk::import::usd::load_stage(&p, &Default::default()).expect("stage loads")
}

/// A Mesh moved by time-sampled xformOps (its own or its parent's) gets
/// keys at the shutter's ends and the sample inside, as the scene file's
/// `[[mesh]]` with those keys, and renders as it does.
#[cfg(feature = "usd")]
fn usd_time_sampled_meshes_move_as_their_scene_file_twin() {
    let dir = tempfile::tempdir().unwrap();
    write_quad(dir.path(), "quad.obj", 0.5);
    let keyed = "transform = [{ t = 0 }, { t = 0.5, translate = [-4, 0, 0] }, { t = 1, translate = [-8, 0, 0] }]\n";
    let twin = parse_in(dir.path(), &(sliding_quad() + keyed));
    let spp = 32;
    let want = support::render_scene(&twin, spp, 5, None);
    let translations = |s: &Scene| -> Vec<(f32, glam::Vec3A)> {
        s.mesh_motion[0]
            .keys
            .iter()
            .map(|(t, m)| (*t, m.translation))
            .collect()
    };
    for on_parent in [false, true] {
        let mut usd = sliding_mesh_stage(dir.path(), on_parent);
        assert_eq!(usd.mesh_motion.len(), 1, "parent {on_parent}");
        assert_eq!(
            translations(&usd),
            translations(&twin),
            "parent {on_parent}"
        );
        assert_eq!(usd.meshes[0].positions.len(), 4);
        // The twin's camera, film, integrator and background: the mesh
        // alone decides the pixels.
        usd.camera = twin.camera.clone();
        usd.film = twin.film.clone();
        usd.integrator = twin.integrator.clone();
        usd.background = twin.background.clone();
        let got = support::render_scene(&usd, spp, 5, None);
        assert!(
            same_pixels(&got, &want),
            "parent {on_parent}: not the twin's pixels"
        );
        assert_column_coverage(&got, spp, |f, x, y| f.get(x, y).beauty.x as f64);
    }
}
