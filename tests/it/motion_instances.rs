//! PointInstancer motion (docs/user/motion-blur.md#moving-cameras-volumes-and-meshes): instances moved
//! by `velocities`, `angularVelocities` or time-sampled `positions` get
//! transform keys over the shutter and render as their scene-file twins
//! with those keys; bad velocities are named in one line; `murk info`
//! lists what moves in a stage; and `murk convert` writes a moving mesh.

use std::path::Path;

use crate::motion_meshes::{parse_in, sliding_quad, write_quad, SLIDE};
use crate::support::{self, trial, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(instanced_volumes_move_by_their_velocities, Usd),
        trial!(instanced_meshes_move_by_time_sampled_positions, Usd),
        trial!(
            angular_velocities_turn_instances_after_their_orientation,
            Usd
        ),
        trial!(non_finite_velocities_name_the_instancer, Usd),
        trial!(info_lists_what_moves_in_a_stage, Usd),
        trial!(convert_writes_a_moving_mesh_as_time_samples),
    ]
}

/// A usd-core stage (frame 1, 24 time codes a second, an orthographic
/// camera whose shutter is [0, 1]) with a PointInstancer /Inst of one
/// prototype `proto` (Python defining prim `p` under /Inst/Protos),
/// `arrays` setting its per-instance attributes on `pi`; returns its path.
fn instancer_stage(dir: &Path, name: &str, proto: &str, arrays: &str) -> std::path::PathBuf {
    let p = dir.join(format!("{name}.usda"));
    let script = format!(
        "import sys, math\nfrom pxr import Gf, Sdf, Usd, UsdGeom, UsdVol, Vt\n\
         st = Usd.Stage.CreateNew(sys.argv[1])\n\
         st.SetStartTimeCode(1)\nst.SetEndTimeCode(2)\nst.SetTimeCodesPerSecond(24)\n\
         pi = UsdGeom.PointInstancer.Define(st, '/Inst')\n\
         UsdGeom.Scope.Define(st, '/Inst/Protos')\n\
         {proto}\n\
         pi.CreatePrototypesRel().SetTargets([p.GetPath()])\n\
         pi.CreateProtoIndicesAttr([0])\n\
         {arrays}\n\
         c = UsdGeom.Camera.Define(st, '/Cam')\n\
         c.CreateProjectionAttr('orthographic')\n\
         c.CreateShutterOpenAttr(0)\nc.CreateShutterCloseAttr(1)\n\
         st.GetRootLayer().Save()\n"
    );
    crate::motion_meshes::write_stage(&p, &script);
    p
}

/// motion_volumes' sliding box as a Volume prototype.
const BOX_PROTO: &str = "v = UsdVol.Volume.Define(st, '/Inst/Protos/Box')\n\
     p = v.GetPrim()\n\
     a = lambda n, ty, x: p.CreateAttribute(n, ty).Set(x)\n\
     a('murk:kind', Sdf.ValueTypeNames.Token, 'homogeneous')\n\
     a('murk:min', Sdf.ValueTypeNames.Float3, (-4, -10, 0))\n\
     a('murk:max', Sdf.ValueTypeNames.Float3, (4, 10, 1))\n\
     a('murk:sigma_a', Sdf.ValueTypeNames.Float3, (1, 1, 1))\n\
     a('murk:sigma_s', Sdf.ValueTypeNames.Float3, (0, 0, 0))\n\
     a('murk:le', Sdf.ValueTypeNames.Float3, (0, 0, 0))";

/// motion_meshes' quad as a Mesh prototype.
const QUAD_PROTO: &str = "m = UsdGeom.Mesh.Define(st, '/Inst/Protos/Quad')\n\
     m.CreatePointsAttr([(-4, -10, 0.5), (4, -10, 0.5), (4, 10, 0.5), (-4, 10, 0.5)])\n\
     m.CreateFaceVertexCountsAttr([3, 3])\n\
     m.CreateFaceVertexIndicesAttr([0, 2, 1, 0, 3, 2])\n\
     m.CreateSubdivisionSchemeAttr('none')\n\
     m.CreateDisplayColorAttr([(0, 0, 0)])\n\
     p = m.GetPrim()";

fn load(p: &Path) -> murk::scene::Scene {
    murk::import::usd::load_stage(p, &Default::default()).expect("stage loads")
}

/// The (time, translation) of keys.
fn translations(keys: &[(f32, glam::Affine3A)]) -> Vec<(f32, glam::Vec3A)> {
    keys.iter().map(|(t, m)| (*t, m.translation)).collect()
}

fn same_pixels(a: &murk::film::Film, b: &murk::film::Film) -> bool {
    a.pixels
        .iter()
        .zip(&b.pixels)
        .all(|(p, q)| p.beauty == q.beauty && p.transmittance == q.transmittance)
}

/// −192 units a second at 24 time codes a second is −8 units a frame:
/// the sliding box's keys, and its pixels.
fn instanced_volumes_move_by_their_velocities() {
    let dir = tempfile::tempdir().unwrap();
    let arrays = "pi.CreatePositionsAttr([(0, 0, 0)])\n\
                  pi.CreateVelocitiesAttr([(-192, 0, 0)])";
    let mut usd = load(&instancer_stage(dir.path(), "vel", BOX_PROTO, arrays));
    let twin = support::scene(crate::motion_volumes::SLIDING_BOX);
    assert_eq!(usd.volumes.len(), 1);
    assert_eq!(
        translations(&usd.volumes[0].motion.keys),
        translations(&twin.volumes[0].motion.keys)
    );
    usd.camera = twin.camera.clone();
    usd.film = twin.film.clone();
    usd.integrator = twin.integrator.clone();
    let (spp, seed) = (32, 5);
    let got = support::render_scene(&usd, spp, seed, None);
    assert!(same_pixels(
        &got,
        &support::render_scene(&twin, spp, seed, None)
    ));
    crate::motion_blur::assert_box_coverage(&got, 32, 4, spp);
    // Read over a closed shutter (`--no-motion`), the instance holds still.
    let opts = murk::import::usd::UsdOptions {
        shutter: Some([0.0, 0.0]),
        ..Default::default()
    };
    let still = murk::import::usd::load_stage(&dir.path().join("vel.usda"), &opts).unwrap();
    assert!(still.volumes[0].motion.keys.is_empty());
}

/// `positions` sampled at 1 and 2 (no velocities) slide a Mesh instance
/// as the quad's `[[mesh]]` keys do.
fn instanced_meshes_move_by_time_sampled_positions() {
    let dir = tempfile::tempdir().unwrap();
    let arrays = "a = pi.CreatePositionsAttr()\n\
                  a.Set([(0, 0, 0)], 1)\na.Set([(-8, 0, 0)], 2)";
    let mut usd = load(&instancer_stage(dir.path(), "pos", QUAD_PROTO, arrays));
    write_quad(dir.path(), "quad.obj", 0.5);
    let twin = parse_in(dir.path(), &(sliding_quad() + SLIDE));
    assert_eq!(usd.mesh_motion.len(), 1);
    assert_eq!(
        translations(&usd.mesh_motion[0].keys),
        translations(&twin.mesh_motion[0].keys)
    );
    usd.camera = twin.camera.clone();
    usd.film = twin.film.clone();
    usd.integrator = twin.integrator.clone();
    usd.background = twin.background.clone();
    let spp = 32;
    let got = support::render_scene(&usd, spp, 5, None);
    crate::motion_meshes::assert_column_coverage(&got, spp, |f, x, y| f.get(x, y).beauty.x as f64);
}

/// 240° a second about +z is 10° a frame, applied after the instance's
/// orientation (a quarter turn about +x): UsdGeom's order.
fn angular_velocities_turn_instances_after_their_orientation() {
    let dir = tempfile::tempdir().unwrap();
    let arrays = "pi.CreatePositionsAttr([(1, 2, 3)])\n\
                  h = math.sqrt(0.5)\n\
                  pi.CreateOrientationsAttr(Vt.QuathArray([Gf.Quath(h, h, 0, 0)]))\n\
                  pi.CreateAngularVelocitiesAttr([(0, 0, 240)])";
    let usd = load(&instancer_stage(dir.path(), "spin", BOX_PROTO, arrays));
    let keys = &usd.volumes[0].motion.keys;
    assert_eq!(keys.iter().map(|k| k.0).collect::<Vec<_>>(), vec![0.0, 1.0]);
    let q0 = glam::Quat::from_rotation_x(std::f32::consts::FRAC_PI_2);
    let want = |deg: f32| {
        glam::Affine3A::from_rotation_translation(
            glam::Quat::from_rotation_z(deg.to_radians()) * q0,
            glam::Vec3::new(1.0, 2.0, 3.0),
        )
    };
    // Quath holds ~3 digits.
    assert!(keys[0].1.abs_diff_eq(want(0.0), 2e-3), "{:?}", keys[0].1);
    assert!(keys[1].1.abs_diff_eq(want(10.0), 2e-3), "{:?}", keys[1].1);
    assert!(!keys[1].1.abs_diff_eq(want(-10.0), 2e-2));
}

fn non_finite_velocities_name_the_instancer() {
    let dir = tempfile::tempdir().unwrap();
    let arrays = "pi.CreatePositionsAttr([(0, 0, 0)])\n\
                  pi.CreateVelocitiesAttr([(float('nan'), 0, 0)])";
    let p = instancer_stage(dir.path(), "nan", BOX_PROTO, arrays);
    let e = murk::import::usd::load_stage(&p, &Default::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("/Inst.velocities") && e.contains("not finite") && !e.contains('\n'),
        "{e}"
    );
    // A render of it exits 2 with the one line.
    let (code, _, err) = support::run_murk(&[
        "render",
        support::s(&p),
        "-o",
        support::s(&dir.path().join("o.exr")),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("/Inst.velocities"), "{err}");
}

fn info_lists_what_moves_in_a_stage() {
    let dir = tempfile::tempdir().unwrap();
    let arrays = "pi.CreatePositionsAttr([(0, 0, 0)])\n\
                  pi.CreateVelocitiesAttr([(-192, 0, 0)])";
    let p = instancer_stage(dir.path(), "vel", BOX_PROTO, arrays);
    let (code, out, err) = support::run_murk(&["info", support::s(&p)]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("moving volume \"/Inst/instance_0/Box\": 2 keys over t = 0..1, up to 8 units"),
        "{out}"
    );
}

/// `murk convert` writes a moving mesh as object-space points under its
/// keys as time samples; the stage reads back the same keys and points.
fn convert_writes_a_moving_mesh_as_time_samples() {
    let dir = tempfile::tempdir().unwrap();
    write_quad(dir.path(), "quad.obj", 0.5);
    let turn = "transform = [{ t = 0, translate = [1, 0, 0] }, { t = 1, translate = [-7, 0, 0], rotate = [0, 0, 30] }]\n";
    let toml = dir.path().join("s.toml");
    std::fs::write(&toml, sliding_quad() + turn).unwrap();
    let out = dir.path().join("s.usda");
    let (code, _, err) = support::run_murk(&["convert", support::s(&toml), support::s(&out)]);
    assert_eq!(code, 0, "{err}");
    let twin = parse_in(dir.path(), &(sliding_quad() + turn));
    let back = murk::import::usd::load_stage(&out, &Default::default()).expect("stage loads");
    assert_eq!(back.mesh_motion.len(), 1);
    let (a, b) = (&back.mesh_motion[0].keys, &twin.mesh_motion[0].keys);
    assert_eq!(a.len(), b.len(), "{a:?}");
    for ((ta, ma), (tb, mb)) in a.iter().zip(b) {
        assert_eq!(ta, tb);
        assert!(ma.abs_diff_eq(*mb, 1e-5), "{ma:?} vs {mb:?}");
    }
    for (p, q) in back.meshes[0]
        .positions
        .iter()
        .zip(&twin.meshes[0].positions)
    {
        let d = glam::Vec3::from(*p) - glam::Vec3::from(*q);
        assert!(d.length() < 1e-4, "{p:?} vs {q:?}");
    }
}
