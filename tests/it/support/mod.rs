//! Helpers shared by the integration tests, the harness and the peers.

pub mod chandrasekhar;
pub mod farm;
pub mod gltf;
pub mod harness;
pub mod peers;
#[cfg(feature = "usd")]
pub mod usd;
pub mod vdb;

pub(crate) use harness::trial;
pub use harness::Test;
pub use peers::{need, Peer};

use std::path::{Path, PathBuf};

use murk::film::Film;
use murk::import::scene_file::parse_scene;
use murk::render::{render, Prepared, RenderSettings};
use murk::scene::Scene;

/// An 8×8, 1-spp scene of one emissive, absorbing box: the base that the
/// error and robustness tests edit one key of.
pub const SMALL_SCENE: &str = r#"
[camera]
from = [0, 0, -5]
to = [0, 0, 0]
[film]
width = 8
height = 8
spp = 1
[[volume]]
kind = "homogeneous"
min = [-1, -1, -1]
max = [1, 1, 1]
sigma_a = [1, 1, 1]
le = [0.5, 0.5, 0.5]
"#;

pub fn scene(toml: &str) -> Scene {
    parse_scene(toml, Path::new("test.toml"), Path::new(".")).expect("scene parses")
}

/// The mean of independent estimates `v` and its standard error (the
/// sample variance with n − 1, over n).
pub fn mean_and_error(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0);
    (m, (var / n).sqrt())
}

pub fn render_scene(scene: &Scene, spp: u32, seed: u64, crop: Option<[f32; 4]>) -> Film {
    let prep = Prepared::new(scene).unwrap();
    let rs = RenderSettings {
        spp,
        seed,
        crop,
        window: None,
    };
    render(&prep, &rs, &|_, _| {}).unwrap().0
}

/// The camera rays of pixel (x, y), replayed from the sampler's first two dimensions.
pub fn pixel_rays(
    cam: &murk::camera::Camera,
    seed: u64,
    x: u32,
    y: u32,
    spp: u32,
) -> Vec<murk::math::Ray> {
    (0..spp)
        .map(|i| {
            let mut s = murk::sampler::Sampler::new(seed, x, y, i);
            let (jx, jy) = s.next_2d();
            cam.ray(x as f32 + jx, y as f32 + jy)
        })
        .collect()
}

/// How `film`'s beauty compares with a peer's RGB image of the same
/// window: (murk's mean / the peer's mean, RMSE / the peer's mean), over
/// R, G and B of every pixel.
pub fn beauty_against(film: &Film, peer: &murk::output::exr_read::ExrImage) -> (f64, f64) {
    let (mut se, mut sum_m, mut sum_k) = (0.0f64, 0.0f64, 0.0f64);
    for c in 0..3 {
        let plane = peer.channel(["R", "G", "B"][c]).expect("the peer's RGB");
        assert_eq!(plane.len(), film.pixels.len(), "the peer's window");
        for (p, &k) in film.pixels.iter().zip(plane) {
            let (a, b) = (p.beauty[c] as f64, k as f64);
            se += (a - b) * (a - b);
            sum_m += a;
            sum_k += b;
        }
    }
    let n = (3 * film.pixels.len()) as f64;
    (sum_m / sum_k, (se / n).sqrt() / (sum_k / n))
}

pub fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}

/// The shared folder (`../shared`); the test must declare [`Peer::Shared`].
pub fn shared_dir() -> PathBuf {
    need(Peer::Shared)
}

/// `../shared/fixtures/SUB`; the test must declare [`Peer::Shared`].
pub fn shared_fixtures(sub: &str) -> PathBuf {
    shared_dir().join("fixtures").join(sub)
}

/// The repo's `fixtures/` folder, as `--asset-root` for scenes that name its
/// sibling folders (`../vdb/…`) or that a test writes elsewhere.
pub const FIXTURES: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/fixtures");

/// A path as the `&str` a command line takes.
pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

pub fn murk_bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_murk"))
}

/// Run `cmd`, which must succeed: its stdout.
pub fn run_ok(cmd: &mut std::process::Command) -> String {
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{cmd:?} failed:\n{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The repository's root.
pub fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// Mitsuba 3's binary grid of an n³ density over [−1, 1]³: "VOL", version
/// 3, float32 encoding, dims, one channel, bounding box, values x fastest.
pub fn mitsuba_vol(n: usize, values: &[f32]) -> Vec<u8> {
    assert_eq!(values.len(), n * n * n);
    let mut b = b"VOL".to_vec();
    b.push(3);
    for v in [1i32, n as i32, n as i32, n as i32, 1] {
        b.extend_from_slice(&v.to_le_bytes());
    }
    for v in [-1f32, -1.0, -1.0, 1.0, 1.0, 1.0] {
        b.extend_from_slice(&v.to_le_bytes());
    }
    for v in values {
        b.extend_from_slice(&v.to_le_bytes());
    }
    b
}

/// Two EXRs hold the same channels, bit for bit.
pub fn assert_same_channels(a: &Path, b: &Path) {
    let (x, y) = (
        murk::output::exr_read::read_exr(a).unwrap(),
        murk::output::exr_read::read_exr(b).unwrap(),
    );
    let names = |i: &murk::output::exr_read::ExrImage| {
        i.channels.iter().map(|c| c.0.clone()).collect::<Vec<_>>()
    };
    assert_eq!(names(&x), names(&y), "{} vs {}", a.display(), b.display());
    assert_eq!(x.display, y.display, "{} vs {}", a.display(), b.display());
    for ((n, p), (_, q)) in x.channels.iter().zip(&y.channels) {
        let bits = |v: &[f32]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
        assert!(
            bits(p) == bits(q),
            "{} vs {}: channel {n} differs",
            a.display(),
            b.display()
        );
    }
}

/// Run the murk binary: (exit status, stdout, stderr).
pub fn run_murk(args: &[&str]) -> (i32, String, String) {
    let o = std::process::Command::new(murk_bin())
        .args(args)
        .output()
        .unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).to_string(),
        String::from_utf8_lossy(&o.stderr).to_string(),
    )
}

/// A UV sphere written as OBJ.
pub fn sphere_obj(path: &std::path::Path, c: [f32; 3], r: f32) {
    let (nu, nv) = (24, 12);
    let mut s = String::new();
    for j in 0..=nv {
        let th = std::f32::consts::PI * j as f32 / nv as f32;
        for i in 0..nu {
            let ph = 2.0 * std::f32::consts::PI * i as f32 / nu as f32;
            let p = [
                c[0] + r * th.sin() * ph.cos(),
                c[1] + r * th.cos(),
                c[2] + r * th.sin() * ph.sin(),
            ];
            s += &format!("v {} {} {}\n", p[0], p[1], p[2]);
        }
    }
    for j in 0..nv {
        for i in 0..nu {
            let a = j * nu + i + 1;
            let b = j * nu + (i + 1) % nu + 1;
            s += &format!("f {} {} {}\nf {} {} {}\n", a, a + nu, b, b, a + nu, b + nu);
        }
    }
    std::fs::write(path, s).unwrap();
}

/// Run murk, expect a refusal: exit 2, one line starting `murk: error:`,
/// no panic text, every needle present, and `out` (if any) not written.
pub fn refused(args: &[&str], needles: &[&str], out: Option<&Path>) {
    let before = out.map(|o| std::fs::read(o).ok());
    let (code, _, err) = run_murk(args);
    assert_eq!(code, 2, "{args:?}: {err}");
    // Progress lines come first when the refusal follows the render.
    let err: String = err
        .lines()
        .filter(|l| !l.starts_with("progress: "))
        .map(|l| format!("{l}\n"))
        .collect();
    assert!(err.starts_with("murk: error: "), "{args:?}: {err}");
    assert_eq!(
        err.trim_end().lines().count(),
        1,
        "{args:?}: one line: {err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: expected {n:?} in {err}");
    }
    if let (Some(o), Some(b)) = (out, before) {
        assert_eq!(std::fs::read(o).ok(), b, "{} changed", o.display());
    }
}

/// Run murk and expect exactly `line` as the refusal: exit 2, stderr that
/// one line (progress lines aside), stdout empty, none of `outputs` and no
/// temp file beside them.
pub fn refused_line(args: &[&str], line: &str, outputs: &[&Path]) {
    let (code, out, err) = run_murk(args);
    check_refusal(args, code, &out, &err, line, outputs);
}

pub fn check_refusal(
    args: &[&str],
    code: i32,
    out: &str,
    err: &str,
    line: &str,
    outputs: &[&Path],
) {
    assert_eq!(code, 2, "{args:?}: {err}");
    let err: Vec<&str> = err
        .lines()
        .filter(|l| !l.starts_with("progress: "))
        .collect();
    assert_eq!(err, [format!("murk: error: {line}")], "{args:?}");
    assert!(out.is_empty(), "{args:?}: stdout {out:?}");
    for o in outputs {
        assert!(!o.exists(), "{args:?}: {} written", o.display());
        let dir = o.parent().unwrap();
        for e in std::fs::read_dir(dir).unwrap() {
            let n = e.unwrap().file_name().to_string_lossy().into_owned();
            assert!(!n.starts_with(".murk-"), "{n} left in {}", dir.display());
        }
    }
}
