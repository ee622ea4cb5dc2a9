//! Bounded fuzzing of every reader's library entry point (docs/user/cli.md#inputs-outputs-and-limits): a fixed
//! seed, a fixed number of mutated inputs per target (`MURK_FUZZ_CASES`
//! scales it for a longer campaign). The invariant: an error or a success,
//! never a panic, and no non-finite pixel in a successful render.
//!
//! A campaign that refused every input would test only the first check of
//! its reader, so each also asserts its counts: the unmutated seed is
//! accepted, at least half of the mutated inputs are refused (the mutations
//! bite), and at least the fraction `min_accepted` of them are accepted
//! (read, and for scenes rendered): half of what the campaign measured at
//! 1500 cases, listed at each call, so that a reader grown a little
//! stricter passes and one that refuses all but the odd input fails.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};

use glam::Affine3A;
use murk::render::{render, Prepared, RenderSettings};

use crate::support::{trial, Test, FIXTURES};

pub(crate) fn tests() -> Vec<Test> {
    #[allow(unused_mut)]
    let mut v = vec![
        trial!(fuzz_vdb),
        trial!(fuzz_raw_and_sidecar),
        trial!(fuzz_gltf_and_glb),
        trial!(fuzz_obj_and_mtl),
        trial!(fuzz_scene_toml),
        trial!(fuzz_exr_for_merge_diff_preview),
        trial!(fuzz_prepass_cache),
    ];
    #[cfg(feature = "usd")]
    v.push(trial!(fuzz_usd_stage));
    v
}

/// Cases per target in CI (a few seconds in all, release, 2 cores).
const CI_CASES: u64 = 1500;

fn cases() -> u64 {
    std::env::var("MURK_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(CI_CASES)
}

/// xorshift64*: the campaign's only random source, seeded per target.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

const INTERESTING: [&[u8]; 16] = [
    b"0",
    b"-1",
    b"1e38",
    b"-1e38",
    b"1e-38",
    b"nan",
    b"inf",
    b"4294967296",
    b"65536",
    b"1e20",
    b"1e30",
    b"2147483647",
    b"-0",
    b"100000000",
    b"[1, 2, 3, 4]",
    b"../../",
];

/// Numbers a value mutation writes in place of a number: still syntax in
/// every text format, so the input reaches validation and the renderer.
const NUMBERS: [&[u8]; 12] = [
    b"0", b"-1", b"1e38", b"-0", b"0.5", b"2", b"1e-6", b"65536", b"1e9", b"3", b"-2.5", b"7",
];

/// The number token around byte `at` of `b`, if there is one.
fn number_at(b: &[u8], at: usize) -> Option<std::ops::Range<usize>> {
    let part = |c: u8| c.is_ascii_digit() || c == b'.' || c == b'-' || c == b'e' || c == b'+';
    if !b[at].is_ascii_digit() {
        return None;
    }
    let lo = (0..at)
        .rev()
        .take_while(|&i| part(b[i]))
        .last()
        .unwrap_or(at);
    let hi = (at..b.len()).take_while(|&i| part(b[i])).last().unwrap() + 1;
    Some(lo..hi)
}

/// One mutation of `seed`: byte flips, interesting bytes or tokens, cuts,
/// duplicated or dropped spans (text and binary alike), and a number
/// replaced by another (which keeps a text file's syntax).
fn mutate(rng: &mut Rng, seed: &[u8], from: usize) -> Vec<u8> {
    let mut b = seed.to_vec();
    for _ in 0..1 + rng.below(4) {
        if b.len() <= from {
            b.extend_from_slice(b"x");
        }
        let at = from + rng.below(b.len() - from);
        match rng.below(10) {
            8 | 9 => {
                // The next digit from `at` on, wrapping.
                let n = b.len() - from;
                let digit = (0..n)
                    .map(|k| from + (at - from + k) % n)
                    .find(|&i| b[i].is_ascii_digit());
                if let Some(r) = digit.and_then(|i| number_at(&b, i)) {
                    b.splice(r, NUMBERS[rng.below(NUMBERS.len())].iter().copied());
                }
            }
            0 => b[at] ^= 1 << rng.below(8),
            1 => b[at] = [0u8, 0xff, 0x7f, 0x80, b'\n', b'"', b'9'][rng.below(7)],
            2 => {
                let end = (at + 1 + rng.below(8)).min(b.len());
                b.splice(
                    at..end,
                    INTERESTING[rng.below(INTERESTING.len())].iter().copied(),
                );
            }
            3 => b.truncate(at.max(1)),
            4 => {
                let end = (at + 1 + rng.below(64)).min(b.len());
                let span = b[at..end].to_vec();
                b.splice(at..at, span);
            }
            5 => {
                let end = (at + 1 + rng.below(64)).min(b.len());
                b.drain(at..end);
            }
            6 => {
                // A little-endian u32 field set to a large or negative size.
                let v = [u32::MAX, 1 << 31, 1 << 24, 65536][rng.below(4)].to_le_bytes();
                for (i, x) in v.iter().enumerate() {
                    if at + i < b.len() {
                        b[at + i] = *x;
                    }
                }
            }
            _ => b[at] = rng.next() as u8,
        }
    }
    b
}

/// Run `f` on `n` mutations of `seed`; a panic fails the test naming the
/// case, and so do the counts (the module's doc) falling short.
fn campaign(
    name: &str,
    seed_bytes: &[u8],
    from: usize,
    n: u64,
    min_accepted: f64,
    mut f: impl FnMut(&[u8]) -> Result<(), String>,
) {
    if let Err(e) = f(seed_bytes) {
        panic!("{name}: the unmutated seed is refused: {e}");
    }
    let mut rng =
        Rng(0x9e37_79b9_7f4a_7c15 ^ murk::scene::fnv1a(murk::scene::FNV_OFFSET, name.as_bytes()));
    let (mut ok, mut refused) = (0u64, 0u64);
    // A stack overflow or an abort kills the process before the panic
    // report: with MURK_FUZZ_LAST=DIR each case is saved first, to replay.
    let last = std::env::var_os("MURK_FUZZ_LAST")
        .map(|d| PathBuf::from(d).join(format!("{}.last", name.replace(' ', "_"))));
    for i in 0..n {
        let input = mutate(&mut rng, seed_bytes, from);
        if let Some(p) = &last {
            std::fs::write(p, &input).unwrap();
        }
        match catch_unwind(AssertUnwindSafe(|| f(&input))) {
            Ok(Ok(())) => ok += 1,
            Ok(Err(_)) => refused += 1,
            Err(_) => panic!(
                "{name}: case {i} panicked; input: {:?}",
                String::from_utf8_lossy(&input)
            ),
        }
        if (i + 1) % 10_000 == 0 {
            eprintln!(
                "fuzz {name}: {} cases, {ok} accepted, {refused} refused, 0 panics",
                i + 1
            );
        }
    }
    eprintln!("fuzz {name}: {n} cases, {ok} accepted, {refused} refused, 0 panics");
    assert!(
        ok as f64 >= min_accepted * n as f64,
        "{name}: {ok} of {n} mutated inputs accepted, expected at least {:.1} %",
        min_accepted * 100.0
    );
    assert!(
        2 * refused >= n,
        "{name}: only {refused} of {n} mutated inputs refused: the mutations do not bite"
    );
}

/// Render 4×4 pixels of a loaded scene at 1 spp (the harness's bound on
/// work: mutated step and depth values are refused or rendered small) and
/// require every pixel finite.
fn render_small(scene: &murk::scene::Scene, prepass: Option<&Path>) -> Result<(), String> {
    let it = &scene.integrator;
    let finest = scene
        .volumes
        .iter()
        .map(|v| it.march_step().in_ir_region(v));
    if finest.fold(f32::INFINITY, f32::min) < 1e-3 || it.max_depth > 256 {
        return Err("outside the harness's work bound".into());
    }
    let prep = Prepared::with_prepass(scene, 0, prepass).map_err(|e| e.to_string())?;
    let rs = RenderSettings {
        spp: 1,
        seed: 0,
        crop: None,
        window: Some([0, prep.width.min(4), 0, prep.height.min(4)]),
    };
    let (film, _) = render(&prep, &rs, &|_, _| {}).map_err(|e| e.to_string())?;
    assert_eq!(
        film.first_non_finite(),
        None,
        "a render succeeded with a non-finite pixel"
    );
    Ok(())
}

fn fuzz_vdb() {
    let seed = std::fs::read(Path::new(FIXTURES).join("vdb/smoke_blob.vdb")).unwrap();
    let p = Path::new("fuzz.vdb");
    // Measured: 42 of 1500 accepted.
    campaign("vdb", &seed, 0, cases(), 0.014, |b| {
        let g = murk::import::vdb::read_grid_from(p, b, None).map_err(|e| e.to_string())?;
        if let Some((lo, hi, _)) = g.value_stats() {
            assert!(
                lo.is_finite() && hi.is_finite(),
                "non-finite voxel accepted"
            );
        }
        Ok(())
    });
}

fn fuzz_raw_and_sidecar() {
    let dir = tempfile::tempdir().unwrap();
    let raw = dir.path().join("g.raw");
    let side = murk::import::raw::sidecar_path(&raw);
    let values: Vec<u8> = (0..4 * 4 * 4)
        .flat_map(|i| (i as f32 / 64.0).to_le_bytes())
        .collect();
    let json = br#"{"dims": [4, 4, 4], "dtype": "f32", "byte_order": "little", "min": [0, 0, 0], "max": [1, 1, 1]}"#;
    let mut seed = json.to_vec();
    seed.push(0);
    seed.extend(&values);
    // Measured: 172 of 1500 accepted.
    campaign("raw+sidecar", &seed, 0, cases(), 0.05, |b| {
        let cut = b.iter().position(|&c| c == 0).unwrap_or(b.len());
        std::fs::write(&side, &b[..cut]).unwrap();
        std::fs::write(&raw, b.get(cut + 1..).unwrap_or(&[])).unwrap();
        let spec = murk::import::raw::read_sidecar(&raw)
            .map_err(|e| e.to_string())?
            .unwrap_or_default();
        let g = murk::import::raw::load_raw(&raw, &spec, "density").map_err(|e| e.to_string())?;
        assert!(
            g.grid.data.iter().all(|v| v.is_finite()),
            "non-finite density accepted"
        );
        Ok(())
    });
}

const TRIANGLE_GLTF: &str = r#"{"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0,1]}],
"nodes":[{"mesh":0,"translation":[0,0,0]},{"camera":0,"translation":[0,0,3]}],
"cameras":[{"type":"perspective","perspective":{"yfov":0.8,"znear":0.1}}],
"meshes":[{"primitives":[{"attributes":{"POSITION":0},"indices":1,"mode":4}]}],
"buffers":[{"byteLength":42,"uri":"data:application/octet-stream;base64,AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAAAAABAAIA"}],
"bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":36},{"buffer":0,"byteOffset":36,"byteLength":6}],
"accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]},
{"bufferView":1,"componentType":5123,"count":3,"type":"SCALAR"}]}"#;

fn fuzz_gltf_and_glb() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("t.gltf");
    // Measured: 51 of 1500 accepted.
    campaign("gltf", TRIANGLE_GLTF.as_bytes(), 0, cases(), 0.015, |b| {
        std::fs::write(&p, b).unwrap();
        murk::import::gltf::load_gltf(&p, &Affine3A::IDENTITY).map_err(|e| e.to_string())?;
        Ok(())
    });
    // GLB: the same document in the binary container (header, JSON chunk).
    let mut json = TRIANGLE_GLTF.as_bytes().to_vec();
    while !json.len().is_multiple_of(4) {
        json.push(b' ');
    }
    let mut glb = Vec::new();
    glb.extend(b"glTF");
    glb.extend(2u32.to_le_bytes());
    glb.extend((12 + 8 + json.len() as u32).to_le_bytes());
    glb.extend((json.len() as u32).to_le_bytes());
    glb.extend(b"JSON");
    glb.extend(&json);
    let p = dir.path().join("t.glb");
    // Measured: 25 of 1500 accepted.
    campaign("glb", &glb, 0, cases(), 0.008, |b| {
        std::fs::write(&p, b).unwrap();
        murk::import::gltf::load_gltf(&p, &Affine3A::IDENTITY).map_err(|e| e.to_string())?;
        Ok(())
    });
}

fn fuzz_obj_and_mtl() {
    let dir = tempfile::tempdir().unwrap();
    let obj = dir.path().join("m.obj");
    let mtl = dir.path().join("m.mtl");
    let seed = b"mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvn 0 0 1\nusemtl red\n\
                 f 1//1 2//1 3//1 4//1\no b\nf -1 -2 -3\n\0newmtl red\nKd 1 0.2 0.1\nNs 10\n";
    // Measured: 505 of 1500 accepted.
    campaign("obj+mtl", seed, 0, cases(), 0.15, |b| {
        let cut = b.iter().position(|&c| c == 0).unwrap_or(b.len());
        std::fs::write(&obj, &b[..cut]).unwrap();
        std::fs::write(&mtl, b.get(cut + 1..).unwrap_or(&[])).unwrap();
        let s =
            murk::import::obj::load_obj(&obj, &Affine3A::IDENTITY).map_err(|e| e.to_string())?;
        for m in &s.meshes {
            assert!(m
                .indices
                .iter()
                .flatten()
                .all(|&k| (k as usize) < m.positions.len()));
        }
        Ok(())
    });
}

const FUZZ_SCENE: &str = r#"[camera]
from = [0, 0.5, -4]
to = [0, 0, 0]
fov = 40
[film]
width = 6
height = 4
spp = 1
[integrator]
kind = "single"
step = 0.1
[[volume]]
kind = "homogeneous"
min = [-1, -1, -1]
max = [1, 1, 1]
sigma_a = [0.5, 0.5, 0.5]
sigma_s = [1, 1, 1]
le = [0.1, 0.1, 0.1]
density_scale = 1
phase = { kind = "hg", g = 0.3 }
[[volume]]
kind = "exponential"
min = [-2, -1, -2]
max = [2, 1, 2]
a = 0.5
b = 2
sigma_s = [0.2, 0.2, 0.2]
[[light]]
kind = "point"
position = [1, 2, -2]
intensity = [5, 5, 5]
[[light]]
kind = "distant"
direction = [0, -1, 0]
L = [1, 1, 1]
[background]
radiance = [0.1, 0.1, 0.2]
"#;

fn fuzz_scene_toml() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("s.toml");
    let mut seed = FUZZ_SCENE.as_bytes().to_vec();
    let mut rng = Rng(7);
    let n = cases();
    // Half the cases on the scene as is, half with another integrator.
    // Measured: 39 of 750 accepted.
    campaign("scene toml", &seed, 0, n / 2, 0.025, |b| {
        let text = String::from_utf8_lossy(b);
        let s = murk::import::scene_file::parse_scene(&text, &p, dir.path())
            .map_err(|e| e.to_string())?;
        render_small(&s, None)
    });
    seed = FUZZ_SCENE
        .replace(
            "kind = \"single\"",
            ["kind = \"volpath\"", "kind = \"emission\""][rng.below(2)],
        )
        .into_bytes();
    // Measured: 39 of 750 accepted.
    campaign("scene toml (volpath)", &seed, 0, n - n / 2, 0.025, |b| {
        let text = String::from_utf8_lossy(b);
        let s = murk::import::scene_file::parse_scene(&text, &p, dir.path())
            .map_err(|e| e.to_string())?;
        render_small(&s, None)
    });
}

fn fuzz_exr_for_merge_diff_preview() {
    let dir = tempfile::tempdir().unwrap();
    let seed = std::fs::read(Path::new(FIXTURES).join("golden/golden_phases.exr")).unwrap();
    let golden =
        murk::output::exr_read::read_exr(&Path::new(FIXTURES).join("golden/golden_phases.exr"))
            .unwrap();
    let p = dir.path().join("in.exr");
    let merged = dir.path().join("merged.exr");
    let png = dir.path().join("sheet.png");
    // Measured: 21 of 1500 accepted.
    campaign("exr", &seed, 0, cases(), 0.007, |b| {
        std::fs::write(&p, b).unwrap();
        let img = murk::output::exr_read::read_exr(&p).map_err(|e| e.to_string());
        if let Ok(img) = &img {
            // diff never panics on what it was given, whatever the values.
            let _ = murk::diff::diff(&golden, img, &murk::diff::DiffSettings::default());
        }
        let m = murk::merge::merge(std::slice::from_ref(&p), &merged);
        let v = murk::preview::preview(&p, &png, 0.0);
        img.and(m.map_err(|e| e.to_string()))
            .and(v.map_err(|e| e.to_string()))
    });
}

fn fuzz_prepass_cache() {
    let dir = tempfile::tempdir().unwrap();
    let obj =
        "v -1 -1 -1\nv 1 -1 -1\nv 1 1 -1\nv -1 1 -1\nv -1 -1 1\nv 1 -1 1\nv 1 1 1\nv -1 1 1\n\
               f 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 4 8 7\nf 4 7 3\n\
               f 1 5 8\nf 1 8 4\nf 2 3 7\nf 2 7 6\n";
    std::fs::write(dir.path().join("box.obj"), obj).unwrap();
    let text =
        "[camera]\nfrom = [0, 0, -5]\nto = [0, 0, 0]\n[film]\nwidth = 4\nheight = 4\nspp = 1\n\
                [[light]]\nkind = \"point\"\nposition = [0, 3, -3]\nintensity = [10, 10, 10]\n\
                [[mesh]]\nfile = \"box.obj\"\n\
                material = { kind = \"subsurface\", preset = \"Skin1\", scale = 0.5 }\n";
    let sp = dir.path().join("s.toml");
    std::fs::write(&sp, text).unwrap();
    let scene = murk::import::scene_file::load_scene(&sp).unwrap();
    let prep = Prepared::with_prepass(&scene, 0, None).unwrap();
    let cache = dir.path().join("p.irr");
    prep.dipole
        .as_ref()
        .unwrap()
        .write(&cache, prep.hash)
        .unwrap();
    let seed = std::fs::read(&cache).unwrap();
    let p = dir.path().join("fuzz.irr");
    // Past the magic, version and scene hash: a mutated hash is just "another scene".
    // Measured: 298 of 1500 accepted.
    campaign("prepass cache", &seed, 20, cases(), 0.1, |b| {
        std::fs::write(&p, b).unwrap();
        render_small(&scene, Some(&p))
    });
}

#[cfg(feature = "usd")]
const USDA: &str = r#"#usda 1.0
(
    upAxis = "Y"
    metersPerUnit = 1
    startTimeCode = 1
)

def Xform "World"
{
    def Mesh "tri"
    {
        point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]
        int[] faceVertexCounts = [3]
        int[] faceVertexIndices = [0, 1, 2]
    }

    def Camera "cam"
    {
        float focalLength = 35
        double3 xformOp:translate = (0.2, 0.3, 5)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }

    def SphereLight "key"
    {
        float inputs:intensity = 10
        double3 xformOp:translate = (1, 2, 3)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }
}
"#;

#[cfg(feature = "usd")]
fn fuzz_usd_stage() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("s.usda");
    // Measured: 101 of 1500 accepted.
    campaign("usda", USDA.as_bytes(), 0, cases(), 0.03, |b| {
        std::fs::write(&p, b).unwrap();
        let s = murk::import::usd::load_stage(&p, &murk::import::usd::UsdOptions::default())
            .map_err(|e| e.to_string())?;
        render_small(&s, None)
    });
}
