//! Motion blur: the shutter's time dimension and the camera's own motion
//! against closed forms (docs/dev/conventions.md#shutter). A closed
//! shutter, or an open one over a still scene, leaves every sample as it
//! was; an orthographic camera sliding one box width over the shutter sees
//! each column's transmittance 1 − f·(1 − e^(−τ)), f the fraction of the
//! shutter the box covers that column.

use murk::scene::TransformKey;

use crate::support::{self, trial, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(a_closed_shutter_or_a_still_scene_renders_bit_identically),
        trial!(a_sliding_camera_blurs_a_box_by_its_shutter_coverage),
        trial!(no_motion_closes_the_shutter),
        trial!(bad_shutters_and_keyframes_name_the_field),
        #[cfg(feature = "usd")]
        trial!(usd_shutter_and_time_sampled_camera_become_keyframes),
        #[cfg(feature = "usd")]
        trial!(shutter_and_camera_keys_survive_a_usda_round_trip),
    ]
}

fn slide(dx: f32) -> Vec<TransformKey> {
    vec![
        TransformKey {
            t: 0.0,
            ..TransformKey::default()
        },
        TransformKey {
            t: 1.0,
            translate: Some([dx, 0.0, 0.0]),
            ..TransformKey::default()
        },
    ]
}

fn same_pixels(a: &murk::film::Film, b: &murk::film::Film) -> bool {
    a.pixels
        .iter()
        .zip(&b.pixels)
        .all(|(p, q)| p.beauty == q.beauty && p.transmittance == q.transmittance && p.z == q.z)
}

fn a_closed_shutter_or_a_still_scene_renders_bit_identically() {
    let base = support::scene(support::SMALL_SCENE);
    let a = support::render_scene(&base, 4, 9, None);
    // Closed at another instant, at another frame rate: nothing moves.
    let mut closed = base.clone();
    closed.camera.shutter = [0.25, 0.25];
    closed.camera.fps = 30.0;
    // A moving camera behind a closed shutter: the time path is not taken.
    let mut still = base.clone();
    still.camera.transform = slide(0.3);
    // An open shutter over a still scene: a time is drawn, nothing uses it.
    let mut open = base.clone();
    open.camera.shutter = [-0.25, 0.25];
    for s in [&closed, &still, &open] {
        s.camera.validate().unwrap();
        let b = support::render_scene(s, 4, 9, None);
        assert!(
            same_pixels(&a, &b),
            "camera {:?} changed the image",
            s.camera
        );
    }
    // The same moving camera with the shutter open does change it.
    let mut moving = still.clone();
    moving.camera.shutter = [0.0, 1.0];
    let c = support::render_scene(&moving, 4, 9, None);
    assert!(!same_pixels(&a, &c), "the open shutter blurred nothing");
}

/// Coverage: a column at world x (at the frame) sees the box [−h, h] while
/// x + d·u ∈ [−h, h], u ∈ [0, 1] the shutter fraction.
pub(crate) fn coverage(x: f64, h: f64, d: f64) -> f64 {
    let u0 = ((-h - x) / d).clamp(0.0, 1.0);
    let u1 = ((h - x) / d).clamp(0.0, 1.0);
    u1 - u0
}

/// The sliding-camera scene: 32 × 4 pixels of one world unit, the box
/// 8 wide and τ = 1 deep at the centre, the camera sliding 8 units along
/// +x over the shutter.
const SLIDING: &str = r#"
[camera]
from = [0, 0, -5]
to = [0, 0, 0]
handedness = "left"
projection = "orthographic"
xmag = 16
ymag = 2
shutter = [0, 1]
transform = [{ t = 0 }, { t = 1, translate = [8, 0, 0] }]

[film]
width = 32
height = 4

[integrator]
kind = "emission"

[[volume]]
kind = "homogeneous"
min = [-4, -10, 0]
max = [4, 10, 1]
sigma_a = [1, 1, 1]
sigma_s = [0, 0, 0]
le = [0, 0, 0]
"#;
const W: u32 = 32;
const H: u32 = 4;

fn no_motion_closes_the_shutter() {
    let dir = tempfile::tempdir().unwrap();
    let render = |name: &str, text: &str, extra: &[&str]| {
        let scene = dir.path().join(format!("{name}.toml"));
        std::fs::write(&scene, text).unwrap();
        let out = dir.path().join(format!("{name}.exr"));
        let mut args = vec!["render", support::s(&scene), "-o", support::s(&out)];
        args.extend_from_slice(&["--spp", "4"]);
        args.extend_from_slice(extra);
        let (code, _, err) = support::run_murk(&args);
        assert_eq!(code, 0, "{name}: {err}");
        out
    };
    let off = render("off", SLIDING, &["--no-motion"]);
    let still = render("still", &SLIDING.replace("shutter = [0, 1]\n", ""), &[]);
    support::assert_same_channels(&off, &still);
    let blurred = render("blurred", SLIDING, &[]);
    let r = |p: &std::path::Path| {
        let img = murk::output::exr_read::read_exr(p).unwrap();
        img.channel("A").unwrap().to_vec()
    };
    assert_ne!(r(&off), r(&blurred), "--no-motion changed nothing");
}

fn a_sliding_camera_blurs_a_box_by_its_shutter_coverage() {
    // 1 world unit per pixel; the box (8 wide, τ = 1 deep) sits over
    // columns 12–19 at the frame; the camera slides 8 units along +x (the
    // image's right: handedness "left") over the shutter. Pixel edges fall
    // on the coverage's kinks, so a pixel's mean coverage is its centre's.
    let (w, h, spp) = (W, H, 64u32);
    let scene = support::scene(SLIDING);
    let film = support::render_scene(&scene, spp, 3, None);
    assert_box_coverage(&film, w, h, spp);
}

fn bad_shutters_and_keyframes_name_the_field() {
    for (keys, field) in [
        ("shutter = [0.5, 0.25]", "camera.shutter"),
        ("shutter = [0, nan]", "camera.shutter"),
        ("fps = 0", "camera.fps"),
        (
            "transform = [{ t = 1 }, { t = 0, translate = [1, 0, 0] }]",
            "camera.transform[1].t",
        ),
        (
            "transform = [{ t = 0, scale = [0, 1, 1] }, { t = 1 }]",
            "camera.transform[0].scale",
        ),
    ] {
        let text = support::SMALL_SCENE.replace("[camera]", &format!("[camera]\n{keys}"));
        let e = murk::import::scene_file::parse_scene(
            &text,
            std::path::Path::new("shutter.toml"),
            std::path::Path::new("."),
        )
        .err()
        .unwrap_or_else(|| panic!("{keys} accepted"))
        .to_string();
        assert!(e.contains(field) && !e.contains('\n'), "{keys}: {e}");
    }
}

#[cfg(feature = "usd")]
fn usd_shutter_and_time_sampled_camera_become_keyframes() {
    let dir = tempfile::tempdir().unwrap();
    let usda = dir.path().join("moving.usda");
    std::fs::write(
        &usda,
        r#"#usda 1.0
(
    startTimeCode = 10
    endTimeCode = 12
    timeCodesPerSecond = 48
)

def Volume "box"
{
    custom token murk:kind = "homogeneous"
    custom float3 murk:max = (1, 1, 1)
    custom float3 murk:min = (-1, -1, -1)
    float3[] extent = [(-1, -1, -1), (1, 1, 1)]
}

def Camera "cam"
{
    double shutter:open = -0.5
    double shutter:close = 0.5
    double3 xformOp:translate.timeSamples = {
        9: (0, 0, 10),
        10: (1, 0, 10),
        12: (5, 0, 10),
    }
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
"#,
    )
    .unwrap();
    let opts = murk::import::usd::UsdOptions {
        width: Some(16),
        height: Some(16),
        ..Default::default()
    };
    let s = murk::import::usd::load_stage(&usda, &opts).unwrap();
    let c = &s.camera;
    assert_eq!(c.shutter, [-0.5, 0.5]);
    assert_eq!(c.fps, 48.0);
    assert!((c.from[0] - 1.0).abs() < 1e-6, "frame pose {:?}", c.from);
    // Keys at the shutter's ends and at the time sample inside it (10,
    // where the speed changes), relative to the frame's pose: x moves by
    // −0.5 at 9.5 and by +1 at 10.5.
    let keys: Vec<(f32, f32)> = c
        .transform
        .iter()
        .map(|k| (k.t, k.matrix.as_ref().unwrap()[3]))
        .collect();
    assert_eq!(
        keys,
        vec![(-0.5, -0.5), (0.0, 0.0), (0.5, 1.0)],
        "{:?}",
        c.transform
    );
    c.validate().unwrap();
}

#[cfg(feature = "usd")]
fn shutter_and_camera_keys_survive_a_usda_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let toml = dir.path().join("sliding.toml");
    let text = SLIDING.replace("shutter = [0, 1]", "shutter = [-0.25, 1]\nfps = 30");
    std::fs::write(&toml, &text).unwrap();
    let usda = dir.path().join("sliding.usda");
    support::run_ok(std::process::Command::new(support::murk_bin()).args([
        "convert",
        support::s(&toml),
        support::s(&usda),
    ]));
    let written = std::fs::read_to_string(&usda).unwrap();
    assert!(
        written.contains("timeCodesPerSecond = 30")
            && written.contains("double shutter:open = -0.25")
            && written.contains("xformOp:transform.timeSamples"),
        "{written}"
    );
    let opts = murk::import::usd::UsdOptions::default();
    let c = murk::import::usd::load_stage(&usda, &opts).unwrap().camera;
    assert_eq!((c.shutter, c.fps), ([-0.25, 1.0], 30.0));
    // Keys at the shutter's ends and the time sample inside it (the
    // frame), relative to the frame's pose: held before t = 0 (the scene
    // file's first key), 8 units along x at t = 1.
    let keys: Vec<(f32, f32)> = c
        .transform
        .iter()
        .map(|k| (k.t, k.matrix.as_ref().unwrap()[3]))
        .collect();
    let times: Vec<f32> = keys.iter().map(|k| k.0).collect();
    assert_eq!(times, vec![-0.25, 0.0, 1.0], "{keys:?}");
    assert!(
        keys[0].1.abs() < 1e-5 && (keys[2].1 - 8.0).abs() < 1e-4,
        "{keys:?}"
    );
}

/// Each column's transmittance of an 8-wide, τ = 1 box that slides 8
/// columns over the shutter of a `w` × `h` film at `spp` (one world unit
/// a pixel, the box centred at the frame) against 1 − f·(1 − e⁻¹), f its
/// `coverage`, within 4σ; and at least 12 columns partly covered.
pub(crate) fn assert_box_coverage(film: &murk::film::Film, w: u32, h: u32, spp: u32) {
    let absorbed = 1.0 - (-1.0f64).exp();
    let n = (spp * h) as f64;
    let mut partial = 0;
    for x in 0..w {
        let xc = x as f64 + 0.5 - (w / 2) as f64;
        // Pixel edges fall on the coverage's kinks: a pixel's mean
        // coverage is its centre's.
        let f = coverage(xc, 4.0, 8.0);
        let want = 1.0 - f * absorbed;
        let got = (0..h)
            .map(|y| film.get(x, y).transmittance.x as f64)
            .sum::<f64>()
            / h as f64;
        // Each sample sees 1 or e^(−τ): a Bernoulli(f) spread; stratified
        // times do better than this independent-sample bound.
        let sigma = absorbed * (f * (1.0 - f) / n).sqrt();
        assert!(
            (got - want).abs() <= 4.0 * sigma + 1e-5,
            "column {x}: T = {got:.5}, closed form {want:.5} (f = {f:.4}, σ = {sigma:.5})"
        );
        partial += (f > 0.05 && f < 0.95) as u32;
    }
    assert!(partial >= 12, "only {partial} columns are partly covered");
}
