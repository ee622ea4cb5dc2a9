//! Level-set VDBs from files: OpenVDB's spheres (../shared) and cube
//! (fixtures/vdb, tools/fixtures/make_levelsets.py) render as their shapes'
//! silhouettes; `--as-fog` is the fog render of before, bit for bit; a level
//! set without a zero crossing renders empty with one warning; the scene
//! file's keys; level sets shadow volumes; Cryptomatte and light groups.

use std::path::{Path, PathBuf};

use glam::{Affine3A, Vec3A};
use murk::output::exr_read::read_exr;
use murk::scene::LevelSetSurface;
use murk::volume::LevelSetGrid;

use crate::support::{self, s, trial, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(spheres_render_as_discs, Shared),
        trial!(the_cube_renders_as_its_front_face),
        trial!(as_fog_is_the_fog_render_of_before),
        trial!(no_zero_crossing_renders_empty_with_one_warning),
        trial!(scene_file_keys_and_errors),
        trial!(level_sets_shadow_volumes),
        trial!(cryptomatte_and_light_groups_name_the_level_set),
        #[cfg(feature = "usd")]
        trial!(usd_volumes_keep_level_sets_as_fog),
    ]
}

fn fixture(name: &str) -> PathBuf {
    Path::new(support::FIXTURES).join("vdb").join(name)
}

const W: u32 = 64;
const FOV: f32 = 30.0;

/// A scene looking at `centre` from `dist` along +Z with a 64² film and a
/// key light, plus `extra` tables.
fn looking_at(centre: [f32; 3], dist: f32, extra: &str) -> String {
    looking_with(
        centre,
        dist,
        &format!("width = {W}\nheight = {W}\nspp = 16"),
        extra,
    )
}

/// `looking_at` with the `[film]` keys `film`.
fn looking_with(centre: [f32; 3], dist: f32, film: &str, extra: &str) -> String {
    let [x, y, z] = centre;
    format!(
        r#"
[camera]
from = [{x}, {y}, {}]
to = [{x}, {y}, {z}]
fov = {FOV}
[film]
{film}
[[light]]
kind = "point"
position = [{}, {}, {}]
intensity = [50, 50, 50]
{extra}
"#,
        z + dist,
        x - dist,
        y + dist,
        z + dist
    )
}

/// Pixels of a disc of `r_px` around the image centre: its area, and how
/// many pixels disagree with it by more than half coverage, one pixel away
/// from its edge.
fn disc_stats(film: &murk::film::Film, r_px: f32) -> (f32, usize) {
    let c = W as f32 / 2.0;
    let mut area = 0.0;
    let mut wrong = 0;
    for y in 0..W {
        for x in 0..W {
            let a = film.get(x, y).alpha;
            area += a;
            let d = ((x as f32 + 0.5 - c).powi(2) + (y as f32 + 0.5 - c).powi(2)).sqrt();
            if (d < r_px - 1.0 && a < 0.5) || (d > r_px + 1.0 && a > 0.5) {
                wrong += 1;
            }
        }
    }
    (area, wrong)
}

/// The radius in pixels of a sphere of radius `r` seen from `dist` on the
/// axis through its centre: its silhouette cone's half-angle asin(r/dist).
fn sphere_px(r: f32, dist: f32) -> f32 {
    (r / dist).asin().tan() / (0.5 * FOV.to_radians()).tan() * (W as f32 / 2.0)
}

fn check_sphere(vdb: &Path, centre: [f32; 3], r: f32, tol: f32) {
    let dist = 4.0 * r;
    let toml = looking_at(
        centre,
        dist,
        &format!(
            "[[volume]]\nkind = \"grid\"\ndensity = {{ vdb = \"{}\" }}",
            s(vdb)
        ),
    );
    let scene = support::scene(&toml);
    assert_eq!((scene.volumes.len(), scene.levelsets.len()), (0, 1));
    let film = support::render_scene(&scene, 16, 1, None);
    let r_px = sphere_px(r, dist);
    let want = std::f32::consts::PI * r_px * r_px;
    let (area, wrong) = disc_stats(&film, r_px);
    eprintln!(
        "{}: silhouette {area:.1} px², π r² = {want:.1} px²",
        vdb.display()
    );
    assert!(
        (area / want - 1.0).abs() < tol,
        "area {area} against {want}"
    );
    assert_eq!(wrong, 0, "pixels off the disc");
}

/// Houdini's sphere (radius 3, voxel 0.05, half floats), OpenVDB 7.2's
/// unnamed one (voxel 0.01) and the fixture's (radius 0.5 at (1, 1.2,
/// 0.8), 10 voxels: its trilinear crossing lies h/(4R) = 0.025 voxel
/// inside, 0.5% of the area).
fn spheres_render_as_discs() {
    check_sphere(&fixture("ls_sphere.vdb"), [1.0, 1.2, 0.8], 0.5, 0.01);
    let shared = support::shared_dir();
    let d = shared.join("fixtures/vdb");
    check_sphere(
        &d.join("houdini_v222_half_ls_sphere.vdb"),
        [0.0; 3],
        3.0,
        0.01,
    );
    // Centre and radius by a least-squares fit of |x − c| − r = φ to its
    // band's voxels (pyopenvdb): 19.96 voxels, rms residual 0.01 voxel.
    check_sphere(
        &d.join("ovdb72_v224_unnamed_ls_sphere.vdb"),
        [-0.038, 0.4, 0.0059],
        0.19963,
        0.01,
    );
}

/// OpenVDB's cube [0.2, 1.2]³ seen face on: the front face's square.
fn the_cube_renders_as_its_front_face() {
    let dist = 3.0;
    let toml = looking_at(
        [0.7, 0.7, 1.2],
        dist,
        &format!(
            "[[mesh]]\nfile = \"{}\"\nname = \"box\"",
            s(&fixture("ls_cube.vdb"))
        ),
    );
    let scene = support::scene(&toml);
    assert_eq!(scene.levelsets[0].name, "box");
    let film = support::render_scene(&scene, 16, 1, None);
    let half = 0.5 / dist / (0.5 * FOV.to_radians()).tan() * (W as f32 / 2.0);
    let want = (2.0 * half).powi(2);
    let area: f32 = film.pixels.iter().map(|p| p.alpha).sum();
    // The trilinear field rounds the cube's edges by a fraction of a voxel
    // (0.1): at most half a pixel along the perimeter.
    let perimeter = 8.0 * half;
    eprintln!("cube: {area:.1} px², square {want:.1} px²");
    assert!(
        area <= want + 2.0 && area >= want - 0.5 * perimeter,
        "{area} against {want}"
    );
    // Z: the front face's plane, 3 units ahead (planar depth).
    let z = film.get(W / 2, W / 2).z;
    assert!((z - dist).abs() < 1e-3 * 0.1, "{z}");
}

/// `--as-fog` keeps the level set's fog conversion: its render equals, bit
/// for bit, the render of the same interior written as a fog volume.
fn as_fog_is_the_fog_render_of_before() {
    let dir = tempfile::tempdir().unwrap();
    let flags = ["--width", "40", "--height", "32", "--spp", "2"];
    let render = |input: &Path, out: &str, extra: &[&str]| {
        let o = dir.path().join(out);
        let mut a = vec!["render", s(input), "-o", s(&o)];
        a.extend(flags);
        a.extend(extra);
        let (code, _, err) = support::run_murk(&a);
        assert_eq!(code, 0, "{err}");
        read_exr(&o).unwrap()
    };
    let fog = render(&fixture("ls_sphere.vdb"), "a.exr", &["--as-fog"]);
    let twin = render(&fixture("ls_sphere_fog.vdb"), "b.exr", &[]);
    assert_eq!(fog.channels.len(), twin.channels.len());
    for ((na, a), (nb, b)) in fog.channels.iter().zip(&twin.channels) {
        assert_eq!(na, nb);
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(a), bits(b), "channel {na}");
    }
    // The fog is not empty, and the surface render differs from it.
    assert!(fog.channel("A").unwrap().iter().any(|a| *a > 0.1));
    let surf = render(&fixture("ls_sphere.vdb"), "c.exr", &[]);
    assert!(surf.channel("Z").is_some() && fog.channel("Z").is_none());
    // Fog flags on the surface are errors that point at --as-fog.
    let o = dir.path().join("d.exr");
    let (code, _, err) = support::run_murk(&[
        "render",
        s(&fixture("ls_sphere.vdb")),
        "-o",
        s(&o),
        "--sigma-s",
        "1",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("--sigma-s") && err.contains("--as-fog"),
        "{err}"
    );
    assert!(!o.exists());
    // The scene-file key is the flag.
    let toml = format!(
        "{}\n[[volume]]\nkind = \"grid\"\nsigma_a = [1, 1, 1]\nas_fog = true\ndensity = {{ vdb = \"{}\" }}",
        looking_at([1.0, 1.2, 0.8], 2.0, ""),
        s(&fixture("ls_sphere.vdb"))
    );
    let scene = support::scene(&toml);
    assert_eq!((scene.volumes.len(), scene.levelsets.len()), (1, 0));
}

fn no_zero_crossing_renders_empty_with_one_warning() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("empty.exr");
    let f = fixture("ls_no_crossing.vdb");
    let (code, _, err) = support::run_murk(&[
        "render",
        s(&f),
        "-o",
        s(&out),
        "--width",
        "16",
        "--height",
        "16",
    ]);
    assert_eq!(code, 0, "{err}");
    let lines: Vec<&str> = err.lines().filter(|l| l.contains("warning")).collect();
    assert_eq!(lines.len(), 1, "{err}");
    assert!(
        lines[0].contains("grid 'ls_shell'") && lines[0].contains("no zero crossing"),
        "{err}"
    );
    let img = read_exr(&out).unwrap();
    for c in ["R", "G", "B", "A"] {
        assert!(img.channel(c).unwrap().iter().all(|v| *v == 0.0), "{c}");
    }
    assert!(img.channel("Z").unwrap().iter().all(|z| z.is_infinite()));
    // A scene file says it once too.
    let toml = looking_at(
        [0.4, 0.4, 0.4],
        3.0,
        &format!(
            "[[volume]]\nkind = \"grid\"\ndensity = {{ vdb = \"{}\" }}",
            s(&f)
        ),
    );
    let scene = support::scene(&toml);
    assert_eq!(scene.warnings.len(), 1, "{:?}", scene.warnings);
}

fn scene_file_keys_and_errors() {
    let sphere = fixture("ls_sphere.vdb");
    let entry = |body: &str| looking_at([1.0, 1.2, 0.8], 2.0, body);
    // [[mesh]] file = x.vdb: name, material and transform as any mesh.
    let scene = support::scene(&entry(&format!(
        "[[mesh]]\nfile = \"{}\"\nname = \"ball\"\nmaterial = {{ kind = \"diffuse\", color = [0.2, 0.4, 0.6] }}\ntransform = {{ translate = [0, 0, 0.5] }}",
        s(&sphere)
    )));
    let l = &scene.levelsets[0];
    assert_eq!(
        (l.name.as_str(), l.grid_name.as_str()),
        ("ball", "ls_sphere")
    );
    assert_eq!(
        l.material,
        murk::scene::Material::Diffuse {
            color: [0.2, 0.4, 0.6]
        }
    );
    // Moved by the transform: the surface through (1, 1.2, 1.8), the
    // interior's −background at the new centre.
    assert!(l.grid.phi_world(Vec3A::new(1.0, 1.2, 1.8)).abs() < 0.01);
    assert_eq!(
        l.grid.phi_world(Vec3A::new(1.0, 1.2, 1.3)),
        -l.grid.background()
    );
    // [[volume]]: the grid's name, the default albedo, and one warning
    // naming the fog keys that do not apply.
    let scene = support::scene(&entry(&format!(
        "[[volume]]\nkind = \"grid\"\nsigma_s = [2, 2, 2]\ndensity = {{ vdb = \"{}\" }}",
        s(&sphere)
    )));
    assert_eq!(scene.levelsets[0].name, "ls_sphere");
    assert_eq!(
        scene.levelsets[0].material,
        murk::scene::Material::Diffuse {
            color: murk::scene::levelset::DEFAULT_ALBEDO
        }
    );
    assert_eq!(scene.warnings.len(), 1);
    assert!(scene.warnings[0].contains("sigma_s") && scene.warnings[0].contains("as_fog"));
    let err = |body: String| {
        murk::import::scene_file::parse_scene(&entry(&body), Path::new("t.toml"), Path::new("."))
            .unwrap_err()
            .to_string()
    };
    let e = err(format!(
        "[[mesh]]\nfile = \"{}\"",
        s(&fixture("smoke_blob.vdb"))
    ));
    assert!(
        e.contains("mesh[0].file") && e.contains("not a level set"),
        "{e}"
    );
    let e = err(format!(
        "[[volume]]\nkind = \"grid\"\nmaterial = {{ kind = \"diffuse\" }}\ndensity = {{ vdb = \"{}\" }}",
        s(&fixture("smoke_blob.vdb"))
    ));
    assert!(e.contains("volume[0].material"), "{e}");
    let e = err(
        "[[volume]]\nkind = \"homogeneous\"\nmin = [0, 0, 0]\nmax = [1, 1, 1]\nas_fog = true"
            .into(),
    );
    assert!(e.contains("volume[0].as_fog"), "{e}");
    // Subsurface: the dipole's (tests/levelset_subsurface.rs), not MCRT's.
    let translucent = format!(
        "[[mesh]]\nfile = \"{}\"\nmaterial = {{ kind = \"subsurface\", preset = \"marble\" }}",
        s(&sphere)
    );
    assert!(support::scene(&entry(&translucent)).uses_dipole());
    let e = err(format!(
        "[integrator]\nkind = \"volpath\"\nsubsurface = \"mcrt\"\n{translucent}"
    ));
    assert!(e.contains("mcrt") && e.contains("ls_sphere"), "{e}");
    let e = err(format!(
        "[[mesh]]\nfile = \"{}\"\ntransform = {{ scale = [1e12, 1e12, 1e12] }}",
        s(&sphere)
    ));
    assert!(e.contains("ls_sphere") && e.contains("beyond"), "{e}");
    // murk info names what the class means.
    let (code, out, _) = support::run_murk(&["info", s(&sphere)]);
    assert_eq!(code, 0);
    assert!(out.contains("level set (renders as a surface)"), "{out}");
}

/// A level set between a point light and a fog slab shadows the slab's
/// scattering completely, in both integrators; without it the slab glows.
fn level_sets_shadow_volumes() {
    for kind in ["single", "volpath"] {
        let toml = format!(
            r#"
[camera]
from = [0, 0, 6]
to = [0, 0, 0]
fov = 20
[film]
width = 8
height = 8
spp = 4
[integrator]
kind = "{kind}"
[[light]]
kind = "point"
position = [0, 10, 0]
intensity = [100, 100, 100]
[[volume]]
kind = "homogeneous"
min = [-1, -1, -0.2]
max = [1, -0.6, 0.2]
sigma_s = [1, 1, 1]
"#
        );
        let mut scene = support::scene(&toml);
        let lit = support::render_scene(&scene, 4, 2, None);
        // A slab of φ = y − 0.5 (its data ends at y = −0.2: a closed box
        // [−3, 3] × [−0.2, 0.5] × [−3, 3]): every shadow ray from the fog
        // crosses it.
        let m = Affine3A::from_scale(glam::Vec3::splat(0.1));
        let grid = LevelSetGrid::from_fn([-30, -2, -30], [30, 12, 30], 0.3, m, |c| {
            c[1] as f32 * 0.1 - 0.5
        })
        .unwrap();
        scene.levelsets.push(LevelSetSurface::new(
            "lid".into(),
            grid,
            "lid".into(),
            "t".into(),
        ));
        let shadowed = support::render_scene(&scene, 4, 2, None);
        let sum = |f: &murk::film::Film| {
            f.pixels
                .iter()
                .map(|p| p.single_scatter.x + p.multiple_scatter.x)
                .sum::<f32>()
        };
        assert!(sum(&lit) > 0.1, "{kind}: {}", sum(&lit));
        assert_eq!(sum(&shadowed), 0.0, "{kind}");
    }
}

/// The Cryptomatte object of a level set is its name; its light lands in
/// its light's group.
fn cryptomatte_and_light_groups_name_the_level_set() {
    let toml = looking_with(
        [1.0, 1.2, 0.8],
        2.0,
        "width = 16\nheight = 16\nspp = 2\ncryptomatte = true\nlight_groups = true",
        &format!(
            "[[mesh]]\nfile = \"{}\"\nname = \"ball\"",
            s(&fixture("ls_sphere.vdb"))
        ),
    )
    .replace(
        "kind = \"point\"",
        "kind = \"point\"\nname = \"key\"\ngroup = \"keys\"",
    );
    let scene = support::scene(&toml);
    let film = support::render_scene(&scene, 2, 1, None);
    let crypto = film.crypto.as_ref().unwrap();
    assert!(
        crypto.objects.contains(&"ball".to_string()),
        "{:?}",
        crypto.objects
    );
    let g = film.light_groups.iter().position(|n| n == "keys").unwrap();
    let centre = film.index(8, 8);
    let lit = film
        .group_value(centre, g, murk::film::LIT_SURFACE)
        .expect("light groups on");
    assert!(lit.x > 0.0 && (lit - film.pixels[centre].surface).length() < 1e-5);
}

/// A UsdVol Volume whose field is a level set stays fog (as Storm renders
/// a Volume's fields), with one warning naming the field.
#[cfg(feature = "usd")]
fn usd_volumes_keep_level_sets_as_fog() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::copy(fixture("ls_sphere.vdb"), d.join("ls.vdb")).unwrap();
    let stage = d.join("v.usda");
    std::fs::write(
        &stage,
        "#usda 1.0\ndef Volume \"V\" {\n  custom rel field:density = </V/d>\n  \
         def OpenVDBAsset \"d\" { asset filePath = @./ls.vdb@\n token fieldName = \"ls_sphere\" }\n}\n",
    )
    .unwrap();
    let scene =
        murk::import::usd::load_stage(&stage, &murk::import::usd::UsdOptions::default()).unwrap();
    assert_eq!((scene.volumes.len(), scene.levelsets.len()), (1, 0));
    let w: Vec<&String> = scene
        .warnings
        .iter()
        .filter(|w| w.contains("level set"))
        .collect();
    assert_eq!(w.len(), 1, "{:?}", scene.warnings);
    assert!(
        w[0].contains("/V/d.filePath") && w[0].contains("'ls_sphere'"),
        "{}",
        w[0]
    );
}
