//! Empty grids are empty space: a grid with no active voxels (a sim's first
//! frame: Pixar's UsdVol test sequence starts with one), or whose values are
//! all 0, renders as nothing with one warning naming the grid — in a scene
//! file, a direct render, a USD stage and `murk convert`.

// Without the `usd` feature the stage tests, and what only they use, drop out.
#![cfg_attr(not(feature = "usd"), allow(unused_imports))]

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::support::{self, need, run_murk, s, shared_dir, trial, Peer, Test};
use murk::output::exr_read::{read_exr, ExrImage};

pub(crate) fn tests() -> Vec<Test> {
    #[allow(unused_mut)]
    let mut v = vec![
        trial!(a_scene_file_with_empty_grids_renders_empty_space, Shared),
        trial!(
            a_direct_render_of_an_empty_grid_is_an_empty_image_of_the_asked_size,
            Shared
        ),
        trial!(an_all_zero_grid_is_empty_space_too, Shared),
        trial!(
            convert_writes_empty_space_as_the_smallest_valid_file,
            Shared,
            PyOpenVdb
        ),
        trial!(a_raw_grid_of_zeros_is_empty_space_in_a_scene_file_and_a_direct_render),
    ];
    #[cfg(feature = "usd")]
    v.extend([
        trial!(
            a_usd_sequence_starting_on_an_empty_frame_renders_every_frame,
            Shared,
            Usd
        ),
        trial!(
            a_sequence_converted_to_usda_keeps_its_empty_frame_empty,
            Usd
        ),
    ]);
    v
}

/// Pixar's smoke_000001.vdb: 4 grids (density, shadow, velocity, obstacles), none with a voxel.
const EMPTY: &str = "blender_smoke_4grids_empty.vdb";
/// 19 active voxels, every one 0.0.
const ZEROS: &str = "houdini175_v224_blosc_sphere-div1.vdb";

fn shared_vdb(name: &str) -> PathBuf {
    shared_dir().join("fixtures/vdb").join(name)
}

/// The stderr lines starting `murk: warning:`.
fn warnings(err: &str) -> Vec<&str> {
    err.lines()
        .filter(|l| l.starts_with("murk: warning:"))
        .collect()
}

/// Every radiance layer 0 and transmittance 1: nothing was there.
fn assert_empty_space(img: &ExrImage, what: &str) {
    for (name, px) in &img.channels {
        let want = if name.starts_with("transmittance") {
            1.0
        } else if name == "A" || name.starts_with("CryptoObject") || name.starts_with("Z") {
            continue;
        } else {
            0.0
        };
        assert!(
            px.iter().all(|v| *v == want),
            "{what}: {name} is not {want} everywhere"
        );
    }
}

fn scene_text(vdb: &str, extra: &str, integrator: &str) -> String {
    format!(
        r#"
[camera]
from = [0, 0, 6]
to = [0, 0, 0]
handedness = "right"
[film]
width = 12
height = 10
spp = 2
[integrator]
kind = "{integrator}"
[[light]]
kind = "point"
position = [2, 3, 4]
intensity = [20, 20, 20]
[[volume]]
kind = "grid"
name = "first_frame"
density = {{ vdb = "{vdb}" }}
sigma_a = [0.5, 0.5, 0.5]
sigma_s = [2, 2, 2]
{extra}
"#
    )
}

fn a_scene_file_with_empty_grids_renders_empty_space() {
    let src = shared_vdb(EMPTY);
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::copy(&src, d.join("frame1.vdb")).unwrap();
    // Its density, the grid emission's `shadow` grid and a colour grid are
    // all empty: each is named once, and every integrator (the shadow
    // cache's, the packets', volpath's trackers) accepts a region with no
    // bricks.
    let extra = "le = [1, 1, 1]\nemission_grid = \"shadow\"\nalbedo_grid = \"velocity\"";
    for kind in ["emission", "single", "volpath"] {
        let toml = d.join(format!("{kind}.toml"));
        std::fs::write(&toml, scene_text("frame1.vdb", extra, kind)).unwrap();
        let out = d.join(format!("{kind}.exr"));
        let (code, _, err) = run_murk(&["render", s(&toml), "-o", s(&out), "--cryptomatte"]);
        assert_eq!(code, 0, "{kind}: {err}");
        let w = warnings(&err);
        let file = d.join("frame1.vdb");
        for want in [
            format!(
                "{}: grid 'density': no active voxels; rendering empty space",
                file.display()
            ),
            format!(
                "{}: grid 'shadow': no active voxels; it emits nothing",
                file.display()
            ),
            format!(
                "{}: grid 'velocity': no active voxels; its colour is 0 everywhere",
                file.display()
            ),
        ] {
            assert_eq!(
                w.iter().filter(|l| l.ends_with(&want)).count(),
                1,
                "{kind}: one warning {want:?} in {err}"
            );
        }
        assert_eq!(w.len(), 3, "{kind}: {err}");
        let img = read_exr(&out).unwrap();
        assert_eq!((img.width(), img.height()), (12, 10));
        assert_empty_space(&img, kind);
        // The volume is still there: its name is in the Cryptomatte manifest.
        assert!(
            img.attributes
                .iter()
                .any(|(k, v)| k.ends_with("/manifest") && v.contains("first_frame")),
            "{kind}: {:?}",
            img.attributes
        );
    }
    // The library's view: one region, an empty density, a real extent.
    let sc = murk::import::scene_file::load_scene(&d.join("single.toml")).unwrap();
    assert_eq!(sc.volumes.len(), 1);
    let r = &sc.volumes[0];
    assert!(!r.extent.is_empty() && r.extent.diagonal().is_finite());
    assert_eq!(sc.warnings.len(), 3, "{:?}", sc.warnings);
}

fn a_direct_render_of_an_empty_grid_is_an_empty_image_of_the_asked_size() {
    let src = shared_vdb(EMPTY);
    let dir = tempfile::tempdir().unwrap();
    for (i, extra) in [
        &[][..],
        &["--sigma-s", "1"][..],
        &["--sigma-s", "1", "--integrator", "volpath"][..],
    ]
    .iter()
    .enumerate()
    {
        let out = dir.path().join(format!("e{i}.exr"));
        let mut args = vec![
            "render",
            s(&src),
            "-o",
            s(&out),
            "--width",
            "20",
            "--height",
            "14",
        ];
        args.extend_from_slice(extra);
        let (code, _, err) = run_murk(&args);
        assert_eq!(code, 0, "{err}");
        assert_eq!(
            warnings(&err),
            [format!(
                "murk: warning: {}: grid 'density': no active voxels; rendering empty space",
                src.display()
            )],
            "{err}"
        );
        // The fallback framing is said: nothing in the file has voxels.
        assert!(
            err.contains("framing the grid's index-origin voxel"),
            "{err}"
        );
        let img = read_exr(&out).unwrap();
        assert_eq!((img.width(), img.height()), (20, 14));
        assert_empty_space(&img, &format!("{extra:?}"));
    }
}

fn an_all_zero_grid_is_empty_space_too() {
    let src = shared_vdb(ZEROS);
    let g = murk::import::vdb::read_grid(&src, None).unwrap();
    assert_eq!(g.active_count(), 19);
    assert_eq!(g.emptiness().as_deref(), Some("all 19 active values are 0"));
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("z.exr");
    let (code, _, err) = run_murk(&["render", s(&src), "-o", s(&out), "--width", "16"]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(
        warnings(&err),
        [format!(
            "murk: warning: {}: grid 'density': all 19 active values are 0; rendering empty space",
            src.display()
        )]
    );
    // Its voxels still frame the camera: no fallback.
    assert!(!err.contains("framing"), "{err}");
    let img = read_exr(&out).unwrap();
    assert_eq!((img.width(), img.height()), (16, 16));
    assert_empty_space(&img, "all zero");
}

#[cfg(feature = "usd")]
/// A stage that usd-core writes: a Volume whose density field's filePath is
/// time-sampled over Pixar's frames 1 (empty) and 2, as the UsdVol test
/// sequence's (testUsdImagingGLVdbVolume).
fn usd_sequence(py: &Path, dir: &Path, frame1: &Path, frame2: &Path) -> PathBuf {
    // A .usdc: openusd 0.6 reads time-sampled assets from binary layers only.
    let stage = dir.join("seq.usdc");
    let script = r#"
import sys
from pxr import Usd, UsdVol, UsdRender, Sdf, Gf
path, f1, f2 = sys.argv[1:4]
stage = Usd.Stage.CreateNew(path)
stage.SetStartTimeCode(1)
stage.SetEndTimeCode(2)
vol = UsdVol.Volume.Define(stage, "/Smoke")
asset = UsdVol.OpenVDBAsset.Define(stage, "/Smoke/density")
asset.CreateFieldNameAttr("density")
fp = asset.CreateFilePathAttr()
fp.Set(Sdf.AssetPath(f1), 1)
fp.Set(Sdf.AssetPath(f2), 2)
vol.CreateFieldRelationship("density", asset.GetPath())
prim = vol.GetPrim()
prim.CreateAttribute("murk:sigma_a", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(0.5, 0.5, 0.5))
UsdRender.Settings.Define(stage, "/Render/RS").CreateResolutionAttr(Gf.Vec2i(32, 24))
stage.GetRootLayer().Save()
"#;
    let o = Command::new(py)
        .args(["-c", script])
        .args([s(&stage), s(frame1), s(frame2)])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    stage
}

#[cfg(feature = "usd")]
fn a_usd_sequence_starting_on_an_empty_frame_renders_every_frame() {
    let (f1, f2) = (shared_vdb(EMPTY), shared_vdb("usd_smoke_000002.vdb"));
    let py = need(Peer::Usd);
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::copy(&f1, d.join("smoke_000001.vdb")).unwrap();
    std::fs::copy(&f2, d.join("smoke_000002.vdb")).unwrap();
    let stage = usd_sequence(
        &py,
        d,
        Path::new("./smoke_000001.vdb"),
        Path::new("./smoke_000002.vdb"),
    );
    let mut absorbed = Vec::new();
    for frame in ["1", "2"] {
        let out = d.join(format!("f{frame}.exr"));
        let (code, _, err) = run_murk(&[
            "render",
            s(&stage),
            "-o",
            s(&out),
            "--frame",
            frame,
            "--spp",
            "2",
        ]);
        assert_eq!(code, 0, "frame {frame}: {err}");
        let w = warnings(&err);
        let img = read_exr(&out).unwrap();
        let tr = img.channel("transmittance.R").unwrap();
        absorbed.push(tr.iter().filter(|t| **t < 1.0).count());
        if frame == "1" {
            assert_eq!(w.len(), 1, "{err}");
            assert!(
                w[0].ends_with(
                    "smoke_000001.vdb: grid 'density': no active voxels; rendering empty space"
                ),
                "{err}"
            );
            assert_empty_space(&img, "frame 1");
        } else {
            assert!(w.is_empty(), "{err}");
        }
    }
    assert!(absorbed[1] > 100, "frame 2 has smoke: {absorbed:?}");
}

fn convert_writes_empty_space_as_the_smallest_valid_file() {
    let src = shared_vdb(EMPTY);
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // vdb → raw: one voxel of 0 at index 0, its box in the grid's space.
    let raw = d.join("e.raw");
    let (code, out, err) = run_murk(&["convert", s(&src), s(&raw), "--grid", "shadow"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("1x1x1 f32"), "{out}");
    assert_eq!(
        warnings(&err),
        [format!(
            "murk: warning: {}: grid 'shadow': no active voxels; rendering empty space",
            src.display()
        )]
    );
    assert_eq!(std::fs::read(&raw).unwrap(), 0f32.to_le_bytes());
    let side: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("e.raw.json")).unwrap()).unwrap();
    let g = murk::import::vdb::read_grid(&src, Some("shadow")).unwrap();
    let (s0, t) = (
        g.index_to_world.matrix3.x_axis.x,
        g.index_to_world.translation.x,
    );
    let min = side["min"][0].as_f64().unwrap() as f32;
    assert!((min - (t - 0.5 * s0)).abs() < 1e-6, "{side}");
    // raw → vdb of all zeros: a valid VDB with an empty grid.
    let back = d.join("back.vdb");
    let (code, _, err) = run_murk(&["convert", s(&raw), s(&back)]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("writing an empty grid (empty space)"), "{err}");
    let info = murk::import::vdb::list_grids(&back).unwrap();
    assert_eq!((info.len(), info[0].active_voxels), (1, 0));
    // The real OpenVDB reads it: one grid, no voxels.
    let ok = Command::new("/usr/bin/python3")
        .args([
            "-c",
            "import sys, pyopenvdb as v; g = v.read(sys.argv[1], 'density'); \
             assert g.activeVoxelCount() == 0, g.activeVoxelCount(); print('ok')",
            s(&back),
        ])
        .output();
    let o = ok.unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    if !cfg!(feature = "usd") {
        return;
    }
    // vdb → usda: the Volume of an empty file authors no extent, and
    // renders as empty space.
    let usda = d.join("e.usda");
    std::fs::copy(&src, d.join("f.vdb")).unwrap();
    let (code, _, err) = run_murk(&["convert", s(&d.join("f.vdb")), s(&usda)]);
    assert_eq!(code, 0, "{err}");
    let text = std::fs::read_to_string(&usda).unwrap();
    assert!(
        text.contains("def Volume") && !text.contains("extent"),
        "{text}"
    );
    let exr = d.join("u.exr");
    let (code, _, err) = run_murk(&["render", s(&usda), "-o", s(&exr), "--spp", "1"]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("grid 'density': no active voxels"), "{err}");
}

#[cfg(feature = "usd")]
fn a_sequence_converted_to_usda_keeps_its_empty_frame_empty() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // Frame 1 is empty space (all zeros), frame 2 the repo's smoke blob:
    // both written by raw → vdb, so both have one grid, `density`.
    let zeros = d.join("zeros.raw");
    std::fs::write(&zeros, vec![0u8; 4 * 64]).unwrap();
    std::fs::write(d.join("zeros.raw.json"), r#"{ "dims": [4, 4, 4] }"#).unwrap();
    let blob = Path::new(support::FIXTURES).join("grids/smoke_blob.raw");
    for (src, n) in [(&zeros, 1), (&blob, 2)] {
        let out = d.join(format!("s.000{n}.vdb"));
        let (code, _, err) = run_murk(&["convert", s(src), s(&out)]);
        assert_eq!(code, 0, "{err}");
    }
    let usda = d.join("s.usda");
    let pattern = d.join("s.####.vdb");
    let (code, _, err) = run_murk(&["convert", s(&pattern), s(&usda), "--frames", "1-2"]);
    assert_eq!(code, 0, "{err}");
    // Frame 1's extent sample is GfRange3f's empty box (min > max); frame
    // 2's the blob's.
    let text = std::fs::read_to_string(&usda).unwrap();
    let hi = "3.4028235e38";
    assert!(
        text.contains(&format!("1: [({hi}, {hi}, {hi}), (-{hi}, -{hi}, -{hi})]")),
        "{text}"
    );
    // usd-core reads the empty sample as empty, and saves the layer as a
    // .usdc.
    let py = need(Peer::Usd);
    let usdc = d.join("s.usdc");
    let o = Command::new(py)
        .args([
            "-c",
            "import sys\nfrom pxr import Usd, UsdGeom\n\
             st = Usd.Stage.Open(sys.argv[1])\n\
             e = UsdGeom.Boundable(st.GetDefaultPrim()).GetExtentAttr()\n\
             a, b = e.Get(1), e.Get(2)\n\
             assert a[0][0] > a[1][0], a\n\
             assert b[0][0] < b[1][0], b\n\
             st.GetRootLayer().Export(sys.argv[2])\n\
             print('ok')",
            s(&usda),
            s(&usdc),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // murk reads the text layer as written (asset time samples included,
    // vendor/openusd/MURK-PATCHES.md) and its binary copy to the same
    // pixels (the headers' scene hashes differ with the bytes): frame 1
    // empty space with the warning, frame 2 the blob.
    for frame in ["1", "2"] {
        let render = |stage: &Path, name: &str| {
            let exr = d.join(format!("{name}_{frame}.exr"));
            let (code, _, err) = run_murk(&[
                "render",
                s(stage),
                "-o",
                s(&exr),
                "--frame",
                frame,
                "--spp",
                "1",
            ]);
            assert_eq!(code, 0, "{name} frame {frame}: {err}");
            let warned = err.contains("s.0001.vdb: grid 'density': no active voxels");
            assert_eq!(warned, frame == "1", "{name} frame {frame}: {err}");
            exr
        };
        let img = read_exr(&render(&usda, "usda")).unwrap();
        let binary = read_exr(&render(&usdc, "usdc")).unwrap();
        assert!(
            img.channels == binary.channels,
            "frame {frame}: usda != usdc"
        );
        if frame == "1" {
            assert_empty_space(&img, "usda frame 1");
        } else {
            let tr = img.channel("transmittance.R").unwrap();
            assert!(tr.iter().any(|t| *t < 0.99), "usda frame 2 has the blob");
        }
    }
}

fn a_raw_grid_of_zeros_is_empty_space_in_a_scene_file_and_a_direct_render() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let raw = d.join("zeros.raw");
    std::fs::write(&raw, vec![0u8; 4 * 8]).unwrap();
    std::fs::write(d.join("zeros.raw.json"), r#"{ "dims": [2, 2, 2] }"#).unwrap();
    let want = format!(
        "{}: all 8 values are 0; rendering empty space",
        raw.display()
    );
    let toml = d.join("z.toml");
    let text = scene_text("x", "", "single").replace(
        "density = { vdb = \"x\" }",
        "density = { raw = \"zeros.raw\" }",
    );
    std::fs::write(&toml, text).unwrap();
    for input in [&toml, &raw] {
        let out = d.join("z.exr");
        let (code, _, err) = run_murk(&["render", s(input), "-o", s(&out), "--spp", "1"]);
        assert_eq!(code, 0, "{err}");
        assert_eq!(warnings(&err), [format!("murk: warning: {want}")], "{err}");
        assert_empty_space(&read_exr(&out).unwrap(), "zeros.raw");
    }
}
