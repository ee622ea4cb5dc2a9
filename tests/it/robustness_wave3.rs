//! Bad input the third robustness round found still accepted: glTF indices
//! and byte ranges checked before the gltf crate reads them, corrupt VDB
//! headers refused by `info` as by `render`, `convert` of a huge active box
//! naming its memory, the work limit (the fuzz campaign's USD cycles and
//! deep stages are in `robustness_usd.rs`), the direct render's optical-depth cap, `diff`'s
//! escaped channel names and `--half`'s clamp. Each refusal is checked as
//! its whole line: exit 2, the file and the field, no panic, nothing written.

use std::path::{Path, PathBuf};

use serde_json::{json, Value};

use crate::support::{
    self, check_refusal, murk_bin, refused_line, run_murk, s, trial, Test, SMALL_SCENE,
};

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(gltf_accessors_out_of_bounds_are_named_first),
        trial!(gltf_indices_that_wrap_and_empty_views_are_refused),
        trial!(vdb_info_refuses_a_corrupt_transform_as_render_does),
        trial!(convert_names_the_memory_a_huge_active_box_needs),
        trial!(work_past_the_limit_is_refused_unless_asked),
        trial!(work_estimate_of_an_emission_march),
        trial!(work_of_many_small_volumes_counts_one_shadow_cache),
        trial!(direct_render_applies_the_optical_depth_cap),
        trial!(diff_escapes_channel_names),
        trial!(half_output_clamps_to_the_largest_half),
    ]
}

/// A direct render of `input` at 8×8 into `out`, then `extra` flags.
fn direct_render(input: &Path, out: &Path, extra: &[&str]) -> Vec<String> {
    let mut a = vec![
        "render",
        s(input),
        "-o",
        s(out),
        "--width",
        "8",
        "--height",
        "8",
    ];
    a.extend(extra);
    a.into_iter().map(String::from).collect()
}

/// A direct render of `input` refused with exactly `line`, writing nothing.
fn direct_refused(input: &Path, out: &Path, extra: &[&str], line: &str) {
    let args = direct_render(input, out, extra);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    refused_line(&args, line, &[out]);
}

/// One triangle (positions then u16 indices in a data URI) with `edit`
/// applied to its JSON, written as `t.gltf`.
fn gltf(dir: &Path, edit: impl FnOnce(&mut Value)) -> PathBuf {
    let mut v = json!({
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "buffers": [{"byteLength": 42, "uri": "data:application/octet-stream;base64,\
            AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAAAAABAAIA"}],
        "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 36},
                        {"buffer": 0, "byteOffset": 36, "byteLength": 6}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
             "min": [0, 0, 0], "max": [1, 1, 0]},
            {"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"}]
    });
    edit(&mut v);
    let p = dir.join("t.gltf");
    std::fs::write(&p, v.to_string()).unwrap();
    p
}

/// `info` and a direct `render` of the glTF both give `line` after the path.
fn gltf_refused(dir: &Path, g: &Path, field_and_message: &str) {
    let line = format!("{}: {field_and_message}", g.display());
    refused_line(&["info", s(g)], &line, &[]);
    direct_refused(g, &dir.join("o.exr"), &[], &line);
}

/// An accessor past its buffer view, a stride shorter than its element, a
/// view past its buffer and an attribute naming no accessor (the crate's
/// validator indexed it unchecked and panicked) are named before the crate
/// reads them; the untouched file loads.
fn gltf_accessors_out_of_bounds_are_named_first() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let g = gltf(d, |_| {});
    let (code, _, err) = run_murk(&["info", s(&g)]);
    assert_eq!(code, 0, "{err}");
    let g = gltf(d, |v| v["accessors"][0]["count"] = json!(24));
    gltf_refused(
        d,
        &g,
        "accessors[0].count: 24 elements of 12 bytes at offset 0 overrun bufferViews[0] (byteLength 36)",
    );
    let g = gltf(d, |v| v["accessors"][0]["byteOffset"] = json!(28));
    gltf_refused(
        d,
        &g,
        "accessors[0].count: 3 elements of 12 bytes at offset 28 overrun bufferViews[0] (byteLength 36)",
    );
    let g = gltf(d, |v| v["bufferViews"][0]["byteStride"] = json!(4));
    gltf_refused(
        d,
        &g,
        "bufferViews[0].byteStride: 4 bytes is shorter than the 12-byte elements of accessors[0]",
    );
    let g = gltf(d, |v| v["bufferViews"][1]["byteLength"] = json!(600));
    gltf_refused(
        d,
        &g,
        "bufferViews[1].byteLength: 600 bytes at offset 36 overrun buffers[0] (byteLength 42)",
    );
    let g = gltf(d, |v| {
        v["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = json!(5)
    });
    gltf_refused(
        d,
        &g,
        "meshes[0].primitives[0].attributes.POSITION: 5 is not an index of accessors (the file has 2)",
    );
}

/// What wraps at 2³²: an object index (the gltf crate reads it as u32, so
/// 2³² named accessor 0), an accessor count (32-bit vertex indices), and
/// byte offsets (summed in checked 64-bit arithmetic, each inside what holds
/// it); and a used buffer view of byteLength 0.
fn gltf_indices_that_wrap_and_empty_views_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let g = gltf(d, |v| {
        v["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = json!(4294967296u64)
    });
    gltf_refused(
        d,
        &g,
        "meshes[0].primitives[0].attributes.POSITION: 4294967296 is not an index of accessors \
         (the file has 2); the gltf crate would read it as 0 (it wraps at 2³²)",
    );
    let g = gltf(d, |v| {
        v["meshes"][0]["primitives"][0]["indices"] = json!(4294967297u64)
    });
    gltf_refused(
        d,
        &g,
        "meshes[0].primitives[0].indices: 4294967297 is not an index of accessors (the file has 2); \
         the gltf crate would read it as 1 (it wraps at 2³²)",
    );
    let g = gltf(d, |v| v["nodes"][0]["mesh"] = json!(4294967296u64));
    gltf_refused(
        d,
        &g,
        "nodes[0].mesh: 4294967296 is not an index of meshes (the file has 1); \
         the gltf crate would read it as 0 (it wraps at 2³²)",
    );
    // A sparse accessor needs no buffer for its base: only its count bounds it.
    let g = gltf(d, |v| {
        v["accessors"][0] = json!({"componentType": 5126, "count": 4294967299u64, "type": "VEC3",
            "min": [0, 0, 0], "max": [1, 1, 0],
            "sparse": {"count": 1, "indices": {"bufferView": 1, "componentType": 5123},
                       "values": {"bufferView": 0}}});
    });
    gltf_refused(
        d,
        &g,
        "accessors[0].count: 4294967299 elements: 32-bit vertex indices address at most 2³² − 1",
    );
    let g = gltf(d, |v| {
        v["accessors"][1]["byteOffset"] = json!(18446744073709551612u64)
    });
    gltf_refused(
        d,
        &g,
        "accessors[1].count: 3 elements of 2 bytes at offset 18446744073709551612 overrun \
         bufferViews[1] (byteLength 6)",
    );
    let g = gltf(d, |v| {
        v["bufferViews"][1]["byteOffset"] = json!(4294967296u64 + 36)
    });
    gltf_refused(
        d,
        &g,
        "bufferViews[1].byteLength: 6 bytes at offset 4294967332 overrun buffers[0] (byteLength 42)",
    );
    let g = gltf(d, |v| v["bufferViews"][1]["byteLength"] = json!(0));
    gltf_refused(
        d,
        &g,
        "accessors[1].bufferView: bufferViews[1] has byteLength 0, but accessors[1] reads from it \
         (a buffer view holds at least 1 byte)",
    );
}

/// A small float VDB written by murk's writer (ScaleTranslateMap).
fn small_vdb(p: &Path) {
    let mut b = murk::volume::sparse::SparseGridBuilder::new();
    for i in 0..4 {
        b.set([i, 1, 2], 0.5);
    }
    let xf = glam::Affine3A::from_scale(glam::Vec3::splat(0.1));
    let g = b.build(xf);
    murk::output::vdb::write_vdb(p, "density", &g, murk::output::vdb::Compression::None).unwrap();
}

/// `info` of a VDB whose transform bytes are corrupt refuses it with the
/// check `render` makes, in the same words: a map name that is no OpenVDB
/// map (here with a newline in it), a non-finite translation, a zero scale.
fn vdb_info_refuses_a_corrupt_transform_as_render_does() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("c.vdb");
    small_vdb(&p);
    let good = std::fs::read(&p).unwrap();
    let (code, _, err) = run_murk(&["info", s(&p)]);
    assert_eq!(code, 0, "{err}");
    let at = good
        .windows(17)
        .position(|w| w == b"ScaleTranslateMap")
        .unwrap();
    let values = at + 17;
    type Corrupt = Box<dyn Fn(&mut Vec<u8>)>;
    let cases: [(Corrupt, &str); 3] = [
        (
            Box::new(move |b| {
                b[at + 2] = b'\n';
                b[at + 5] = b'(';
            }),
            "grid 'density': transform map 'Sc; le(ranslateMap' is unknown",
        ),
        (
            Box::new(move |b| b[values..values + 8].copy_from_slice(&f64::NAN.to_le_bytes())),
            "grid 'density': transform ScaleTranslateMap is singular or not finite",
        ),
        (
            Box::new(move |b| b[values + 24..values + 48].fill(0)),
            "grid 'density': transform ScaleTranslateMap is singular or not finite",
        ),
    ];
    let out = dir.path().join("o.exr");
    for (corrupt, message) in cases {
        let mut b = good.clone();
        corrupt(&mut b);
        std::fs::write(&p, &b).unwrap();
        let line = format!("{}: {message}", p.display());
        refused_line(&["info", s(&p)], &line, &[]);
        refused_line(&["info", s(&p), "--json"], &line, &[]);
        direct_refused(&p, &out, &[], &line);
    }
}

/// A VDB of two active 128³ tiles `far` voxels apart along the diagonal.
fn far_tiles_vdb(p: &Path, far: i32) {
    let mut b = murk::volume::sparse::SparseGridBuilder::new();
    b.add_tile([0, 0, 0], 7, 1.0).unwrap();
    b.add_tile([far, far, far], 7, 1.0).unwrap();
    let g = b.build(glam::Affine3A::from_scale(glam::Vec3::splat(0.01)));
    murk::output::vdb::write_vdb(p, "density", &g, murk::output::vdb::Compression::Zip).unwrap();
}

/// `convert` to raw of a VDB whose active tiles span a 1024³ box asks for
/// the 4.3 GB it needs and, under a 4 GiB address-space limit, refuses with
/// that figure instead of aborting (SIGABRT, exit 134 before); a box past
/// the 2³⁰-voxel cap is refused with its size before anything is asked for.
fn convert_names_the_memory_a_huge_active_box_needs() {
    let dir = tempfile::tempdir().unwrap();
    let v = dir.path().join("tiles.vdb");
    let raw = dir.path().join("t.raw");
    let side = dir.path().join("t.raw.json");
    far_tiles_vdb(&v, 896);
    let o = std::process::Command::new("sh")
        .args(["-c", "ulimit -v 4194304; exec \"$0\" \"$@\""])
        .arg(murk_bin())
        .args(["convert", s(&v), s(&raw)])
        .output()
        .unwrap();
    let (code, out, err) = (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).to_string(),
        String::from_utf8_lossy(&o.stderr).to_string(),
    );
    let line = format!(
        "{}: grid: active box [1024, 1024, 1024] needs 4.3 GB as a dense grid \
         (1073741824 voxels of f32), more memory than murk could allocate",
        v.display()
    );
    check_refusal(&["convert"], code, &out, &err, &line, &[&raw, &side]);
    far_tiles_vdb(&v, 1280);
    let line = format!(
        "{}: grid: active box [1408, 1408, 1408] is too large to densify (2791309312 voxels, \
         11.2 GB of f32; murk densifies at most 2^30 voxels)",
        v.display()
    );
    refused_line(&["convert", s(&v), s(&raw)], &line, &[&raw, &side]);
}

const SCATTERING: &str = "[camera]\nfrom = [0, 0, -5]\nto = [0, 0, 0]\n[film]\nwidth = 8\n\
    height = 8\nspp = 1\n[integrator]\nkind = \"single\"\nstep = STEP\n[[light]]\n\
    kind = \"point\"\nposition = [0, 3, -3]\nintensity = [10, 10, 10]\n[[volume]]\n\
    kind = \"homogeneous\"\nmin = [-1, -1, -1]\nmax = [1, 1, 1]\nsigma_a = [1, 1, 1]\n\
    sigma_s = [1, 1, 1]\n";

/// `step = 1e-6` passes the per-ray cap (3.5e6 steps across the box) but
/// makes ~1e14 march steps with its exact shadow rays: refused, naming the
/// step and the estimate, unless --no-work-limit (which then reaches the
/// next check, a missing output folder, instead of rendering for hours).
fn work_past_the_limit_is_refused_unless_asked() {
    let dir = tempfile::tempdir().unwrap();
    let sp = dir.path().join("s.toml");
    let out = dir.path().join("o.exr");
    std::fs::write(&sp, SCATTERING.replace("STEP", "1e-6")).unwrap();
    let line = format!(
        "{}: integrator.step: 1e-6 makes about 1.1e14 march steps over 36 camera samples \
         (limit 1e12); raise step, lower spp or the resolution, or pass --no-work-limit",
        sp.display()
    );
    refused_line(&["render", s(&sp), "-o", s(&out)], &line, &[&out]);
    let nowhere = dir.path().join("no/o.exr");
    let (code, _, err) = run_murk(&["render", s(&sp), "-o", s(&nowhere), "--no-work-limit"]);
    assert_eq!(code, 2);
    assert!(err.contains("output folder does not exist"), "{err}");
    // The same scene at a sane step renders.
    std::fs::write(&sp, SCATTERING.replace("STEP", "0.05")).unwrap();
    let (code, _, err) = run_murk(&["render", s(&sp), "-o", s(&out)]);
    assert_eq!(code, 0, "{err}");
}

/// Two hundred small grid volumes under a sun, 8 × 8 at 1 spp: the shadow
/// cache the budget may build is bounded by its one memory cap, not by a
/// largest lattice per volume (which put this render at 3.6e12 steps and
/// refused it).
fn work_of_many_small_volumes_counts_one_shadow_cache() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let repo = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    std::fs::copy(
        repo.join("fixtures/vdb/smoke_blob.vdb"),
        d.join("smoke_blob.vdb"),
    )
    .unwrap();
    let mut toml = String::from(
        "[camera]\nfrom = [0, 0, 60]\nto = [0, 0, 0]\nfov = 40\n[film]\nwidth = 8\nheight = 8\n\
         spp = 1\n[integrator]\nkind = \"single\"\n[[light]]\nkind = \"distant\"\n\
         direction = [0, -1, 0]\nL = [2, 2, 2]\n",
    );
    for i in 0..200 {
        let (x, y) = ((i % 20) as f32 * 2.0 - 19.0, (i / 20) as f32 * 2.0 - 9.0);
        toml += &format!(
            "[[volume]]\nkind = \"grid\"\ndensity = {{ vdb = \"smoke_blob.vdb\", grid = \"density\" }}\n\
             transform = {{ translate = [{x}, {y}, 0] }}\nsigma_a = [0.1, 0.1, 0.1]\nsigma_s = [1, 1, 1]\n"
        );
    }
    let sp = d.join("many.toml");
    std::fs::write(&sp, toml).unwrap();
    let out = d.join("o.exr");
    let (code, _, err) = run_murk(&["render", s(&sp), "-o", s(&out), "--stats"]);
    assert_eq!(code, 0, "{err}");
    let est: f64 = err
        .lines()
        .find_map(|l| l.strip_prefix("murk: stats: work estimate "))
        .and_then(|l| l.split(' ').next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no work estimate in {err}"));
    assert!(est < 1e11, "{est:e}");
}

/// The estimate in closed form: the emission march of the small scene is
/// ⌈2√3 / (1/32)⌉ = 111 steps per camera sample whose pixel the box covers
/// (no step given: half of a closed-form region's cell, its 2-unit side
/// / `CLOSED_FORM_CELLS`, volume::step).
fn work_estimate_of_an_emission_march() {
    let scene = support::scene(SMALL_SCENE);
    let rs = murk::render::RenderSettings {
        spp: 3,
        seed: 0,
        crop: None,
        window: None,
    };
    let w = murk::render::work::estimate(&scene, &rs);
    assert_eq!(w.steps, w.samples * 111.0);
    assert!(w.samples > 0.0 && w.samples <= 3.0 * 64.0, "{w:?}");
    assert_eq!((w.field, w.value), ("integrator.step_rate", 1.0));
}

fn blob() -> PathBuf {
    Path::new(support::FIXTURES).join("vdb/smoke_blob.vdb")
}

/// The direct grid render applies a scene file's range checks: σs = 1e14
/// under volpath was a render that never ended; now it is refused as the
/// scene file with the same values is, naming the flag.
fn direct_render_applies_the_optical_depth_cap() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.exr");
    let v = blob();
    let depth = "optical depth 2.8945593e14 across the volume is over 1e7 (a ray would take that \
                 many tracking steps; the volume is opaque long before)";
    for (extra, field) in [
        (
            &["--sigma-s", "1e14", "--integrator", "volpath"][..],
            "sigma-s",
        ),
        (&["--sigma-a", "1e14"][..], "sigma-a"),
        (
            &["--sigma-s", "1e7", "--density-scale", "1e7"][..],
            "density-scale",
        ),
    ] {
        direct_refused(
            &v,
            &out,
            extra,
            &format!("{}: {field}: {depth}", v.display()),
        );
    }
    // The scene file with the same volume and σs: the same check, its key.
    let sp = dir.path().join("s.toml");
    std::fs::write(
        &sp,
        format!(
            "[camera]\nfrom = [0, 0, -5]\nto = [0, 0, 0]\n[film]\nwidth = 8\nheight = 8\n\
             [integrator]\nkind = \"volpath\"\n\
             [[volume]]\nkind = \"grid\"\ndensity = {{ vdb = \"{}\" }}\nsigma_a = [0, 0, 0]\n\
             sigma_s = [1e14, 1e14, 1e14]\n",
            s(&v)
        ),
    )
    .unwrap();
    let root = s(Path::new(support::FIXTURES));
    let args = ["render", s(&sp), "-o", s(&out), "--asset-root", root];
    refused_line(
        &args,
        &format!("{}: volume[0].sigma_s: {depth}", sp.display()),
        &[&out],
    );
}

/// `murk diff` escapes the files' channel names as error lines are: a name
/// holding ESC, BEL and a newline can neither drive the terminal nor forge
/// a report line.
fn diff_escapes_channel_names() {
    use murk::output::exr_scanline::{Channel, Compression, Samples, ScanlineImage};
    let dir = tempfile::tempdir().unwrap();
    let forged = "x\u{1b}[2J\u{7}\nPASS";
    let write = |name: &str, v: f32| {
        let p = dir.path().join(name);
        ScanlineImage {
            display: [0, 0, 1, 0],
            data: [0, 0, 1, 0],
            compression: Compression::Zip,
            channels: vec![
                Channel::new("R", Samples::F32(vec![v; 2])),
                Channel::new(forged, Samples::F32(vec![v; 2])),
            ],
            attributes: Vec::new(),
        }
        .write(&p)
        .unwrap();
        p
    };
    let (a, b) = (write("a.exr", 0.5), write("b.exr", 0.6));
    let (code, out, err) = run_murk(&["diff", s(&a), s(&b)]);
    assert_eq!(code, 1, "{err}");
    assert!(!out.chars().any(|c| c.is_control() && c != '\n'), "{out:?}");
    assert!(out.lines().all(|l| !l.starts_with("PASS")), "{out}");
    assert!(out.contains("x\\u{1b}[2J\\u{7}; PASS "), "{out}");
    assert_eq!(out.lines().last(), Some("FAILURE"));
}

/// `render --half` of radiances above 65504 (the largest half) stores
/// 65504 with a warning naming the first such value, never +inf: the file
/// keeps the rule that no AOV holds an infinity. Float output keeps them.
fn half_output_clamps_to_the_largest_half() {
    use murk::output::exr_read::read_exr;
    let dir = tempfile::tempdir().unwrap();
    let sp = dir.path().join("hot.toml");
    std::fs::write(
        &sp,
        SMALL_SCENE.replace("le = [0.5, 0.5, 0.5]", "le = [1e5, 1e5, 1e5]"),
    )
    .unwrap();
    let out = dir.path().join("o.exr");
    let (code, _, err) = run_murk(&["render", s(&sp), "-o", s(&out), "--half"]);
    assert_eq!(code, 0, "{err}");
    // The first value is one 1-spp march of the box at the default step
    // (half its 1/32-side cell, volume::step).
    let warning = format!(
        "murk: warning: {}: --half: 114 value(s) above 65504, the largest half (the first: \
         R = 7.025489e4 at pixel (1, 2)), are stored as 65504, not as infinity; render without \
         --half to keep them",
        out.display()
    );
    assert!(err.lines().any(|l| l == warning), "{err}");
    let img = read_exr(&out).unwrap();
    let r = img.channel("R").unwrap();
    assert!(img
        .channels
        .iter()
        .all(|(_, v)| v.iter().all(|x| x.is_finite())));
    assert_eq!(r.iter().fold(0f32, |m, v| m.max(*v)), 65504.0);
    let (code, _, err) = run_murk(&["render", s(&sp), "-o", s(&out)]);
    assert_eq!(code, 0, "{err}");
    assert!(!err.contains("--half"), "{err}");
    let r = read_exr(&out).unwrap().channel("R").unwrap().to_vec();
    assert!(r.iter().any(|v| *v > 65504.0) && r.iter().all(|v| v.is_finite()));
}
