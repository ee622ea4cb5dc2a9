//! Fire in DCC units: Blender's (Mantaflow heat 0..1 × 1000 K) and
//! Houdini's (pyro temperature 0..2 × 5000 K) caches glow by default, each
//! preset gives its hand-computed kelvin, auto reads the writer from the
//! file, a wrong preset is refused, and a cold grid says what would glow.
//! The caches are fixtures/vdb/dcc_*.vdb (tools/fixtures/make_dcc_fire.py).

use std::path::{Path, PathBuf};

use crate::support::{self, refused, render_scene, run_murk, s, scene, trial, Test};
use murk::output::exr_read::read_exr;
use murk::volume::blackbody::rec709;
use murk::volume::Emission;
use murk::Rgb;

pub(crate) fn tests() -> Vec<Test> {
    #[allow(unused_mut)]
    let mut v = vec![
        trial!(mantaflow_and_pyro_caches_glow_warm_by_default),
        trial!(auto_reads_the_writer_from_each_generated_cache),
        trial!(each_preset_gives_its_hand_computed_kelvin_on_a_constant_grid),
        trial!(each_preset_maps_a_constant_temperature_to_its_kelvin),
        trial!(an_unknown_preset_is_refused_listing_the_presets),
        trial!(a_cold_grid_says_which_preset_or_scale_would_make_it_glow),
    ];
    #[cfg(feature = "usd")]
    v.extend([
        trial!(a_stage_takes_its_fire_units_from_the_file_the_attribute_or_the_flag),
        trial!(the_scene_key_survives_a_usd_round_trip),
    ]);
    v
}

fn fixture(name: &str) -> PathBuf {
    Path::new(support::FIXTURES).join("vdb").join(name)
}

/// Direct render of `vdb` with `args`: (emission summed over the image,
/// the centre pixel's emission, stderr).
fn direct(vdb: &Path, args: &[&str]) -> ([f64; 3], [f32; 3], String) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.exr");
    let mut a = vec![
        "render",
        s(vdb),
        "-o",
        s(&out),
        "--width",
        "24",
        "--spp",
        "4",
    ];
    a.extend_from_slice(args);
    let (code, _, err) = run_murk(&a);
    assert_eq!(code, 0, "{a:?}: {err}");
    let img = read_exr(&out).unwrap();
    let (w, h) = (img.width(), img.height());
    let ch = |c: &str| img.channel(&format!("emission.{c}")).unwrap().to_vec();
    let (r, g, b) = (ch("R"), ch("G"), ch("B"));
    let sum = |v: &[f32]| v.iter().map(|x| *x as f64).sum::<f64>();
    let mid = (h / 2) * w + w / 2;
    ([sum(&r), sum(&g), sum(&b)], [r[mid], g[mid], b[mid]], err)
}

/// A scene of one grid volume of fixtures/vdb/`file` emitting `emission`.
fn vdb_scene(file: &str, emission: &str) -> String {
    format!(
        r#"
[camera]
from = [0, 0, 5]
to = [0, 0, 0]
[film]
width = 8
height = 8
[[volume]]
kind = "grid"
density = {{ vdb = "{}" }}
emission = {emission}
"#,
        fixture(file).display()
    )
}

fn mantaflow_and_pyro_caches_glow_warm_by_default() {
    for (file, preset, evidence) in [
        (
            "dcc_blender_fire.vdb",
            "blender",
            "Mantaflow's metadata file_base_resolution",
        ),
        (
            "dcc_houdini_fire.vdb",
            "houdini",
            "creator \"Houdini/SOP_OpenVDB_Write\"",
        ),
    ] {
        let (sum, _, err) = direct(&fixture(file), &[]);
        assert!(
            sum[0] > sum[1] && sum[1] > sum[2] && sum[0] > 1.0,
            "{file}: not warm: {sum:?}"
        );
        assert!(!err.contains("murk: warning"), "{file}: {err}");
        // One note says what was chosen and why.
        let note = err
            .lines()
            .find(|l| l.contains("fire units"))
            .unwrap_or_else(|| panic!("{file}: no fire-units note in {err}"));
        assert!(
            note.starts_with("murk: note: ")
                && note.contains(&format!("fire units {preset}"))
                && note.contains(evidence),
            "{file}: {note}"
        );
    }
}

fn auto_reads_the_writer_from_each_generated_cache() {
    // The same caches through a scene file: the emission's scale is the
    // preset's kelvin per unit.
    for (file, kelvin, weight) in [
        ("dcc_blender_fire.vdb", 1000.0, "flame"),
        ("dcc_houdini_fire.vdb", 5000.0, "heat"),
    ] {
        let text = vdb_scene(
            file,
            &format!(
                "{{ kind = \"blackbody\", grid = \"temperature\", intensity_grid = \"{weight}\" }}"
            ),
        );
        let sc = scene(&text);
        let Emission::Blackbody(b) = &sc.volumes[0].emission else {
            panic!("{file}: not a blackbody")
        };
        assert_eq!((b.scale, b.offset), (kelvin, 0.0), "{file}");
        assert_eq!(sc.notes.len(), 1, "{:?}", sc.notes);
        assert!(
            sc.notes[0].contains("volume[0].emission: fire units"),
            "{:?}",
            sc.notes
        );
    }
    // Kelvin grids stay kelvin: the explosion's 2600 K.
    let boom = scene(&vdb_scene(
        "explosion.vdb",
        "{ kind = \"blackbody\", grid = \"temperature\" }",
    ));
    let Emission::Blackbody(b) = &boom.volumes[0].emission else {
        panic!()
    };
    assert_eq!(b.scale, 1.0);
    assert!(boom.notes.is_empty() && boom.warnings.is_empty());
}

/// The blackbody colour of `t` kelvin with luminance 1 (the renderer's B̂).
fn chroma(t: f64) -> [f32; 3] {
    rec709(t, true).map(|v| v as f32)
}

fn luminance(c: [f32; 3]) -> f32 {
    murk::math::luminance(Rgb::from(c))
}

fn each_preset_gives_its_hand_computed_kelvin_on_a_constant_grid() {
    // Constant-temperature cubes (the temperature grid 2 voxels wider than
    // the density, so T is constant wherever anything emits): the emitted
    // colour over its luminance is B̂ at the preset's T, computed by hand.
    let hou = fixture("dcc_houdini_box.vdb"); // t = 0.5, creator Houdini
    let ble = fixture("dcc_blender_box.vdb"); // t = 2.2, Mantaflow metadata
    let cases: [(&Path, &[&str], f64); 5] = [
        (&hou, &[], 5000.0 * 0.5),                    // auto → houdini: 2500 K
        (&ble, &[], 1000.0 * 2.2),                    // auto → blender: 2200 K
        (&ble, &["--fire", "houdini"], 5000.0 * 2.2), // 11000 K
        (&hou, &["--fire", "blender"], 1000.0 * 0.5), // 500 K: the cutoff itself
        (
            &hou,
            &["--fire", "kelvin", "--temperature-scale", "3000"],
            3000.0 * 0.5,
        ), // 1500 K
    ];
    for (vdb, args, kelvin) in cases {
        let (_, c, err) = direct(vdb, args);
        let want = chroma(kelvin);
        let y = luminance(c);
        assert!(y > 0.0, "{args:?}: dark centre: {err}");
        for k in 0..3 {
            assert!(
                (c[k] / y - want[k]).abs() < 2e-3,
                "{} {args:?}: {:?} vs B̂({kelvin} K) = {want:?}",
                vdb.display(),
                c.map(|v| v / y)
            );
        }
    }
    // Neighbouring temperatures differ by more than the tolerance: the
    // check tells 2500 K from 2450 K.
    let (a, b) = (chroma(2500.0), chroma(2450.0));
    assert!((0..3).any(|k| (a[k] - b[k]).abs() > 1e-2), "{a:?} {b:?}");
}

fn box_scene(emission: &str) -> String {
    format!(
        r#"
[camera]
from = [0.3, 0.4, -5]
to = [0, 0, 0]
[film]
width = 16
height = 12
spp = 4
[integrator]
kind = "emission"
step = 0.05
[[volume]]
kind = "homogeneous"
min = [-1, -1, -1]
max = [1, 1, 1]
sigma_a = [0.4, 0.6, 0.8]
emission = {emission}
"#
    )
}

fn each_preset_maps_a_constant_temperature_to_its_kelvin() {
    // temperature = t in a preset's units renders bit for bit as the
    // hand-computed kelvin does (whose image tests/render_blackbody.rs
    // holds to the closed form per pixel).
    for (preset, t, kelvin) in [
        ("blender", 1.5, 1500.0),
        ("houdini", 0.5, 2500.0),
        ("kelvin", 1800.0, 1800.0),
    ] {
        let with = |keys: String| {
            let sc = scene(&box_scene(&format!(
                "{{ kind = \"blackbody\", intensity = 2, {keys} }}"
            )));
            render_scene(&sc, 4, 3, None)
        };
        let a = with(format!("temperature = {t}, fire = \"{preset}\""));
        let b = with(format!("temperature = {kelvin}"));
        let e = |f: &murk::film::Film| {
            (0..12)
                .flat_map(|y| (0..16).map(move |x| (x, y)))
                .map(|(x, y)| f.get(x, y).emission)
                .collect::<Vec<_>>()
        };
        assert_eq!(e(&a), e(&b), "{preset}: {t} is not {kelvin} K");
        assert!(e(&a).iter().any(|c| c.x > 0.0), "{preset}: it glows");
    }
}

fn an_unknown_preset_is_refused_listing_the_presets() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = d.join("x.exr");
    let vdb = fixture("dcc_houdini_fire.vdb");
    let list = "want auto, blender, houdini or kelvin";
    refused(
        &["render", s(&vdb), "-o", s(&out), "--fire", "embergen"],
        &[
            "dcc_houdini_fire.vdb",
            "fire",
            "\"embergen\" is not a fire preset",
            list,
        ],
        Some(&out),
    );
    // The scene key, named with the file.
    let toml = d.join("bad.toml");
    std::fs::write(
        &toml,
        box_scene("{ kind = \"blackbody\", temperature = 2, fire = \"Houdini\" }"),
    )
    .unwrap();
    refused(
        &["render", s(&toml), "-o", s(&out)],
        &[
            "bad.toml",
            "volume[0].emission.fire",
            "\"Houdini\" is not a fire preset",
            list,
        ],
        Some(&out),
    );
    // A DCC preset sets the scale: giving one too is refused.
    std::fs::write(
        &toml,
        box_scene("{ kind = \"blackbody\", temperature = 2, scale = 3, fire = \"houdini\" }"),
    )
    .unwrap();
    refused(
        &["render", s(&toml), "-o", s(&out)],
        &[
            "bad.toml",
            "volume[0].emission.fire",
            "houdini sets the temperature's scale",
        ],
        Some(&out),
    );
    if !cfg!(feature = "usd") {
        return;
    }
    // A USD Volume's murk:emission:fire.
    std::fs::copy(&vdb, d.join("fire.vdb")).unwrap();
    let usda = d.join("bad.usda");
    std::fs::write(&usda, stage("custom token murk:emission:fire = \"pyro\"")).unwrap();
    refused(
        &["render", s(&usda), "-o", s(&out)],
        &[
            "bad.usda",
            "/Fire.murk:emission:fire",
            "\"pyro\" is not a fire preset",
            list,
        ],
        Some(&out),
    );
    // --fire on a stage is checked even before a Volume asks for it.
    let good = d.join("good.usda");
    std::fs::write(&good, stage("")).unwrap();
    refused(
        &["render", s(&good), "-o", s(&out), "--fire", "x"],
        &["good.usda", "fire", list],
        Some(&out),
    );
}

/// A stage with one Volume binding fire.vdb's density, temperature and heat.
fn stage(attrs: &str) -> String {
    format!(
        r#"#usda 1.0
(
    startTimeCode = 1
    endTimeCode = 1
)
def Camera "cam" {{
    float focalLength = 50
    double3 xformOp:translate = (0, 0, 5)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}}
def RenderSettings "RS" {{
    uniform int2 resolution = (24, 24)
}}
def Volume "Fire" {{
    custom rel field:density = </Fire/density>
    custom rel field:temperature = </Fire/temperature>
    custom rel field:heat = </Fire/heat>
    {attrs}
    def OpenVDBAsset "density" {{ asset filePath = @./fire.vdb@ token fieldName = "density" }}
    def OpenVDBAsset "temperature" {{ asset filePath = @./fire.vdb@ token fieldName = "temperature" }}
    def OpenVDBAsset "heat" {{ asset filePath = @./fire.vdb@ token fieldName = "heat" }}
}}
"#
    )
}

#[cfg(feature = "usd")]
fn a_stage_takes_its_fire_units_from_the_file_the_attribute_or_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::copy(fixture("dcc_houdini_fire.vdb"), d.join("fire.vdb")).unwrap();
    let render = |name: &str, attrs: &str, args: &[&str]| {
        let p = d.join(name);
        std::fs::write(&p, stage(attrs)).unwrap();
        let out = d.join(format!("{name}.exr"));
        let mut a = vec!["render", s(&p), "-o", s(&out), "--spp", "2"];
        a.extend_from_slice(args);
        let (code, _, err) = run_murk(&a);
        assert_eq!(code, 0, "{name}: {err}");
        let img = read_exr(&out).unwrap();
        let r: f32 = img.channel("emission.R").unwrap().iter().sum();
        (r, err)
    };
    // Auto: the creator says Houdini; it glows, with the note.
    let (r, err) = render("auto.usda", "", &[]);
    assert!(r > 0.0 && err.contains("fire units houdini"), "{err}");
    // Authored kelvin: nothing reaches the cutoff, and the warning names
    // the attribute that would make it glow.
    let (r, err) = render(
        "k.usda",
        "custom token murk:emission:fire = \"kelvin\"",
        &[],
    );
    assert_eq!(r, 0.0);
    assert!(
        err.contains("k.usda: /Fire: temperature max 1.8183 never reaches the 500 K cutoff")
            && err.contains(
                "this looks like a Houdini pyro cache: murk:emission:fire = \"houdini\" \
                 (or murk:emission:scale = 275)"
            ),
        "{err}"
    );
    // --fire overrides the attribute.
    let (r, _) = render(
        "f.usda",
        "custom token murk:emission:fire = \"kelvin\"",
        &["--fire", "houdini"],
    );
    assert!(r > 0.0);
}

fn a_cold_grid_says_which_preset_or_scale_would_make_it_glow() {
    let (sum, _, err) = direct(&fixture("dcc_houdini_fire.vdb"), &["--fire", "kelvin"]);
    assert_eq!(sum, [0.0; 3]);
    let w: Vec<&str> = err
        .lines()
        .filter(|l| l.starts_with("murk: warning:"))
        .collect();
    assert_eq!(w.len(), 1, "{err}");
    assert!(
        w[0].ends_with(
            "dcc_houdini_fire.vdb: grid 'temperature': temperature max 1.8183 never reaches the \
             500 K cutoff (kelvin: 1.8183 K), so nothing glows; this looks like a Houdini pyro \
             cache: --fire houdini (or --temperature-scale 275)"
        ),
        "{}",
        w[0]
    );
    let (_, _, err) = direct(&fixture("dcc_blender_fire.vdb"), &["--fire", "kelvin"]);
    assert!(
        err.contains("this looks like a Blender smoke/Mantaflow cache: --fire blender"),
        "{err}"
    );
    // A scene file's hint is its own key.
    let text = vdb_scene(
        "dcc_houdini_fire.vdb",
        "{ kind = \"blackbody\", grid = \"temperature\", fire = \"kelvin\" }",
    );
    let sc = scene(&text);
    assert_eq!(sc.warnings.len(), 1, "{:?}", sc.warnings);
    assert!(
        sc.warnings[0].starts_with("test.toml: volume[0].emission: temperature max 1.8183")
            && sc.warnings[0].ends_with("fire = \"houdini\" (or scale = 275)"),
        "{}",
        sc.warnings[0]
    );
}

#[cfg(feature = "usd")]
fn the_scene_key_survives_a_usd_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::copy(fixture("dcc_houdini_box.vdb"), d.join("b.vdb")).unwrap();
    let toml = d.join("s.toml");
    std::fs::write(
        &toml,
        r#"
[camera]
from = [0, 0, 5]
to = [0, 0, 0]
handedness = "right"
[film]
width = 12
height = 12
spp = 2
[integrator]
kind = "emission"
[[volume]]
kind = "grid"
density = { vdb = "b.vdb" }
sigma_a = [0.5, 0.5, 0.5]
emission = { kind = "blackbody", grid = "temperature", fire = "blender" }
"#,
    )
    .unwrap();
    let usda = d.join("s.usda");
    let (code, _, err) = run_murk(&["convert", s(&toml), s(&usda)]);
    assert_eq!(code, 0, "{err}");
    let text = std::fs::read_to_string(&usda).unwrap();
    assert!(
        text.contains("custom token murk:emission:fire = \"blender\""),
        "{text}"
    );
    let mut bits = Vec::new();
    for input in [&toml, &usda] {
        let out = d.join("o.exr");
        let (code, _, err) = run_murk(&["render", s(input), "-o", s(&out)]);
        assert_eq!(code, 0, "{err}");
        bits.push(read_exr(&out).unwrap().channels);
    }
    assert!(bits[0] == bits[1], "the stage and the scene file differ");
}
