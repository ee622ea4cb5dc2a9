//! volpath's light strategies (docs/user/sampling.md#light-strategy):
//! sampling every light at each vertex renders what picking one does; under
//! a sun and a sky, picking one by contribution (`light_pick.rs`) is nearly
//! as quiet; a rect area light keeps its MIS weights under both; the
//! setting (and `step_rate`) round-trips through USD and a wrong value
//! names its field.

use murk::film::Film;

use crate::support::*;

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(sampling_every_light_renders_what_picking_one_does),
        trial!(one_light_picked_by_contribution_is_nearly_as_quiet_as_all),
        #[cfg(feature = "usd")]
        trial!(the_light_strategy_round_trips_through_usd),
        trial!(a_wrong_light_strategy_names_its_field),
    ]
}

/// A forward-scattering box under a sun, a sky, a point light and a rect
/// area light (the last two reachable by phase sampling, so MIS matters).
fn toml(strategy: &str) -> String {
    format!(
        r#"[camera]
from = [0.3, 0.4, -6]
to = [0, 0, 0]
fov = 30
[film]
width = 12
height = 12
[integrator]
kind = "volpath"
max_depth = 16
light_strategy = "{strategy}"
[[volume]]
kind = "homogeneous"
min = [-1, -1, -1]
max = [1, 1, 1]
sigma_a = [0.1, 0.15, 0.2]
sigma_s = [2.0, 1.5, 1.0]
phase = {{ kind = "hg", g = 0.6 }}
[[light]]
kind = "distant"
direction = [-0.4, -0.6, 0.7]
L = [3.0, 2.9, 2.7]
[[light]]
kind = "environment"
radiance = [0.12, 0.16, 0.25]
[[light]]
kind = "point"
position = [1.5, 1.5, -1.5]
intensity = [2.0, 1.0, 0.5]
[[light]]
kind = "rect"
size = [1.0, 1.0]
intensity = 4
transform = {{ translate = [0, 0, 2.5] }}
"#
    )
}

fn beauty(f: &Film) -> Vec<f64> {
    f.pixels
        .iter()
        .flat_map(|p| [p.beauty.x as f64, p.beauty.y as f64, p.beauty.z as f64])
        .collect()
}

fn rms(x: &[f64], y: &[f64]) -> f64 {
    (x.iter().zip(y).map(|(p, q)| (p - q).powi(2)).sum::<f64>() / x.len() as f64).sqrt()
}

/// Two seeds of `strategy` at `spp`.
fn pair(strategy: &str, spp: u32, seeds: [u64; 2]) -> [Vec<f64>; 2] {
    let s = scene(&toml(strategy));
    seeds.map(|seed| beauty(&render_scene(&s, spp, seed, None)))
}

fn sampling_every_light_renders_what_picking_one_does() {
    let one = pair("one", 128, [1, 2]);
    let all = pair("all", 128, [3, 4]);
    let noise = ((rms(&one[0], &one[1]).powi(2) + rms(&all[0], &all[1]).powi(2)) / 2.0).sqrt();
    let sum = |v: &[Vec<f64>; 2]| v.iter().flatten().sum::<f64>();
    let ratio = sum(&all) / sum(&one);
    let excess = rms(&one[0], &all[0]) / noise;
    eprintln!("all / one: mean {ratio:.4}, difference {excess:.2}x the noise");
    assert!((ratio - 1.0).abs() < 0.02, "mean ratio {ratio}");
    assert!(excess < 1.25, "difference {excess}x the noise");
}

fn one_light_picked_by_contribution_is_nearly_as_quiet_as_all() {
    // The bench cloud's two lights, the sky dim (4π·L below the sun's
    // irradiance): a uniform pick spent half the vertices on the sky.
    let variance = |strategy: &str| {
        let t = toml(strategy);
        let cut = t.find("[[light]]\nkind = \"point\"").unwrap();
        let s = scene(&t[..cut]);
        let films = [5, 6, 7, 8].map(|seed| beauty(&render_scene(&s, 64, seed, None)));
        let n = films[0].len();
        let mean: Vec<f64> = (0..n)
            .map(|i| films.iter().map(|f| f[i]).sum::<f64>() / 4.0)
            .collect();
        films.iter().map(|f| rms(f, &mean).powi(2)).sum::<f64>() / 4.0
    };
    let (one, all) = (variance("one"), variance("all"));
    eprintln!("variance: one {one:.4e}, all {all:.4e} ({:.2}x)", one / all);
    // The uniform pick gave 1.40x here (1.63x on the bench cloud,
    // docs/perf-log.md); by contribution 1.02x, for half the shadow rays.
    assert!(one < 1.1 * all, "all {all} against one {one}");
}

#[cfg(feature = "usd")]
fn the_light_strategy_round_trips_through_usd() {
    let dir = tempfile::tempdir().unwrap();
    for strategy in ["one", "all"] {
        let src = dir.path().join(format!("{strategy}.toml"));
        // `step_rate` rides along: convert wrote it, USD now reads it.
        let src_text = toml(strategy).replace("max_depth = 16", "max_depth = 16\nstep_rate = 2");
        std::fs::write(&src, &src_text).unwrap();
        let usda = dir.path().join(format!("{strategy}.usda"));
        run_ok(std::process::Command::new(murk_bin()).args(["convert", s(&src), s(&usda)]));
        let text = std::fs::read_to_string(&usda).unwrap();
        let line = format!("custom token murk:light_strategy = \"{strategy}\"");
        // The default is left unwritten, as `step_rate` 1 is.
        assert_eq!(
            text.contains(&line),
            strategy == "all",
            "{strategy}: {text}"
        );
        let opts = murk::import::usd::UsdOptions::default();
        let back = murk::import::usd::load_stage(&usda, &opts).unwrap();
        let want = scene(&src_text).integrator;
        assert_eq!(
            back.integrator.light_strategy, want.light_strategy,
            "{strategy}"
        );
        assert_eq!(back.integrator.step_rate, 2.0, "{strategy}");
    }
}

fn a_wrong_light_strategy_names_its_field() {
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path().join("bad.toml");
    std::fs::write(&src, toml("every")).unwrap();
    let out = dir.path().join("bad.exr");
    refused(
        &["render", s(&src), "-o", s(&out)],
        &["light_strategy", "every"],
        Some(&out),
    );
}
