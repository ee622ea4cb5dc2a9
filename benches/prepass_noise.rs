//! `cargo bench --bench prepass_noise [-- AREA...]`: how grainy the dipole's
//! subsurface layer is against the number of irradiance points.
//!
//! The scene is `murk render sphere.gltf` as a user runs it (the direct
//! render's framing camera, key light, single integrator, 512², 16 spp) of
//! fixtures/gltf/translucent_sphere.gltf scaled to AREA m² with a glTF wax
//! (KHR_materials_diffuse_transmission + KHR_materials_volume,
//! attenuationDistance 0.2 m), whose mean free path is far below the
//! derived distance on square metres of surface. For each point count the
//! pre-pass noise is the per-pixel standard deviation of the `subsurface`
//! layer across pre-pass seeds (camera seed fixed), the camera noise that
//! across camera seeds (pre-pass seed fixed), both as an RMS over the
//! sphere's pixels relative to their mean; the central 128² crop is
//! rendered (a crop's pixels are the full frame's). The same samples summed
//! plainly (softened, without the near-field estimator,
//! `IrradianceOctree::plain_sum`) and as points (Jensen & Buhler 2002
//! unsoftened, `IrradianceOctree::soften`) are measured beside them.
//!
//! Then the bias: on a sphere of REF_AREA m², small enough for samples at
//! half the mean free path (the dense reference, whose blue kernel reaches
//! around the sphere), the layer's mean at sparser spacings, with and
//! without the near-field estimator, against the dense mean. `MURK_PREPASS_BOUNDS`
//! picks the point bounds (`fractions`), `MURK_PREPASS_BIAS=0` skips the bias (`only`: the bias alone),
//! `MURK_PREPASS_QUICK=1` measures the default and the plain sum only.
//!
//! `MURK_PREPASS_POINTS=1` measures instead, in about a minute per area,
//! the default estimator's Mo at fixed surface points (lit pre-pass points
//! of another seed) across pre-pass seeds, split by how bright the point is
//! against the mean: where the grain is, without the camera's footprint;
//! at each of `MURK_PREPASS_BOUNDS`' point bounds (1, the default's, unless set).

use std::path::Path;

use murk::app::direct::DirectArgs;
use murk::import::assets::AssetRoot;
use murk::integrator::dipole::normalise::NEAR_SPACINGS;
use murk::integrator::dipole::{poisson::distance_for_bound, IrradianceOctree, POINTS_PER_AREA_D2};
use murk::render::{render, Prepared, RenderSettings};
use serde_json::json;

const SEEDS: u64 = 4;
const CROP: [f32; 4] = [0.375, 0.625, 0.375, 0.625];
/// Sphere area of the dense reference: the derived distance is half the
/// mean free path there (about 62 000 points).
const REF_AREA: f64 = 0.004;

/// The fixture as a glTF wax sphere of `area` m², written into `dir`.
fn wax_sphere(dir: &Path, area: f64) -> std::path::PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("fixtures/gltf/translucent_sphere.gltf")).unwrap();
    let mut doc: serde_json::Value = serde_json::from_str(&text).unwrap();
    // The fixture is a unit sphere: 4π m² before scaling.
    let s = (area / (4.0 * std::f64::consts::PI)).sqrt();
    doc["nodes"][0]["scale"] = json!([s, s, s]);
    doc["extensionsUsed"] = json!(["KHR_materials_diffuse_transmission", "KHR_materials_volume"]);
    doc["materials"][0] = json!({
        "name": "wax",
        "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.6, 0.4, 1.0]},
        "extensions": {
            "KHR_materials_diffuse_transmission": {"diffuseTransmissionFactor": 1.0},
            "KHR_materials_volume": {"thicknessFactor": 1.0, "attenuationDistance": 0.2,
                                     "attenuationColor": [0.5, 0.4, 0.3]}
        }
    });
    let p = dir.join(format!("wax_{area}.gltf"));
    std::fs::write(&p, serde_json::to_vec(&doc).unwrap()).unwrap();
    p
}

/// Per-pixel mean and standard deviation of one channel over renders,
/// reduced to (RMS of the deviations, mean of the means) over `mask`.
fn noise(images: &[Vec<f32>], mask: &[bool]) -> (f64, f64) {
    let n = images.len() as f64;
    let (mut var, mut mean, mut count) = (0.0, 0.0, 0.0);
    for (i, _) in mask.iter().enumerate().filter(|(_, m)| **m) {
        let m = images.iter().map(|im| im[i] as f64).sum::<f64>() / n;
        let v = images
            .iter()
            .map(|im| (im[i] as f64 - m).powi(2))
            .sum::<f64>()
            / (n - 1.0);
        var += v;
        mean += m;
        count += 1.0;
    }
    ((var / count).sqrt(), mean / count)
}

fn main() {
    let areas: Vec<f64> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let areas = if areas.is_empty() {
        vec![4.0, 100.0]
    } else {
        areas
    };
    let dir = tempfile::tempdir().unwrap();
    if std::env::var("MURK_PREPASS_BIAS").as_deref() == Ok("only") {
        dense_reference(dir.path());
        return;
    }
    for area in areas {
        let path = wax_sphere(dir.path(), area);
        let base =
            murk::app::direct_mesh::build_scene(&path, &DirectArgs::default(), &AssetRoot::any())
                .unwrap();
        if std::env::var("MURK_PREPASS_POINTS").as_deref() == Ok("1") {
            point_noise(&base, area);
            continue;
        }
        let derived = {
            let prep = Prepared::with_prepass(&base, 0, None).unwrap();
            let dip = prep.dipole.as_ref().unwrap();
            (dip.groups[0].min_dist, dip.num_points())
        };
        println!(
            "area {area} m²: derived min_sample_distance {:.5} ({} points)",
            derived.0, derived.1
        );
        let spp = base.film.spp;
        // Point bounds from 1/16 of the cap up to the cap (the default's).
        let cap = murk::limits::MAX_PREPASS_POINTS as f64;
        for bound in fractions().into_iter().map(|f| cap / f) {
            let mut scene = base.clone();
            let d = distance_for_bound(area, bound);
            scene.integrator.min_sample_distance = Some(d);
            let rs = |seed| RenderSettings {
                spp,
                seed,
                crop: Some(CROP),
                window: None,
            };
            let subsurface = |f: &murk::film::Film| -> Vec<f32> {
                f.pixels.iter().map(|p| p.subsurface.y).collect()
            };
            let beauty = |f: &murk::film::Film| -> Vec<f32> {
                f.pixels.iter().map(|p| p.beauty.y).collect()
            };
            let mut variants = vec![Vec::new(); VARIANTS.len()];
            let mut point_kernel = Vec::new();
            let mut points = 0;
            let mut mask = Vec::new();
            for s in 0..SEEDS {
                let mut prep = Prepared::with_prepass(&scene, 1000 + s, None).unwrap();
                points = prep.dipole.as_ref().unwrap().num_points();
                let (film, _) = render(&prep, &rs(0), &|_, _| {}).unwrap();
                mask = film.pixels.iter().map(|p| p.z.is_finite()).collect();
                variants[0].push(subsurface(&film));
                for (v, &w) in VARIANTS
                    .iter()
                    .enumerate()
                    .skip(1)
                    .filter(|(v, _)| !quick() || *v == VARIANTS.len() - 1)
                {
                    set_window(&mut prep, w);
                    let (film, _) = render(&prep, &rs(0), &|_, _| {}).unwrap();
                    variants[v].push(subsurface(&film));
                }
                if quick() {
                    continue;
                }
                // The same samples as points (Jensen & Buhler's sum, unsoftened).
                let g = &mut prep.dipole.as_mut().unwrap().groups[0];
                g.octree = IrradianceOctree::build(g.octree.points().to_vec());
                let (film, _) = render(&prep, &rs(0), &|_, _| {}).unwrap();
                point_kernel.push(subsurface(&film));
            }
            let prep = Prepared::with_prepass(&scene, 1000, None).unwrap();
            let (mut cam_s, mut cam_b) = (Vec::new(), Vec::new());
            for s in 0..SEEDS {
                let (film, _) = render(&prep, &rs(s), &|_, _| {}).unwrap();
                for (i, p) in film.pixels.iter().enumerate() {
                    mask[i] &= p.z.is_finite();
                }
                cam_s.push(subsurface(&film));
                cam_b.push(beauty(&film));
            }
            let (k_sd, k_mean) = if quick() {
                (f64::NAN, f64::NAN)
            } else {
                noise(&point_kernel, &mask)
            };
            let (c_sd, c_mean) = noise(&cam_s, &mask);
            let (b_sd, b_mean) = noise(&cam_b, &mask);
            let pre: Vec<String> = VARIANTS
                .iter()
                .zip(&variants)
                .filter(|(_, v)| !v.is_empty())
                .map(|(w, v)| {
                    let (sd, mean) = noise(v, &mask);
                    format!("{:.4} % {} (mean {mean:.4})", 100.0 * sd / mean, label(*w))
                })
                .collect();
            println!(
                "  d {d:.5} ({:.0} points expected, {points} placed): pre-pass noise of the \
                 subsurface layer {}, {:.2} % unsoftened (mean {k_mean:.4}); \
                 camera noise at {spp} spp {:.4} % (subsurface), {:.4} % (beauty)",
                POINTS_PER_AREA_D2 * area / (d as f64).powi(2),
                pre.join(", "),
                100.0 * k_sd / k_mean,
                100.0 * c_sd / c_mean,
                100.0 * b_sd / b_mean,
            );
        }
    }
    if std::env::var("MURK_PREPASS_BIAS").as_deref() != Ok("0") {
        dense_reference(dir.path());
    }
}

/// `MURK_PREPASS_QUICK=1`: the default and the plain sum only.
fn quick() -> bool {
    std::env::var("MURK_PREPASS_QUICK").as_deref() == Ok("1")
}

/// The point bounds as fractions 1/F of the cap: `MURK_PREPASS_BOUNDS`
/// (comma-separated F, default 16,4,1; 1 is the derived default's bound;
/// with `MURK_PREPASS_POINTS=1` the default is 1).
fn fractions() -> Vec<f64> {
    std::env::var("MURK_PREPASS_BOUNDS")
        .ok()
        .map(|v| v.split(',').filter_map(|f| f.trim().parse().ok()).collect())
        .filter(|v: &Vec<f64>| !v.is_empty())
        .unwrap_or_else(|| match std::env::var("MURK_PREPASS_POINTS").as_deref() {
            Ok("1") => vec![1.0],
            _ => vec![16.0, 4.0, 1.0],
        })
}

/// The estimators measured: the default, the near-field estimator at other
/// windows (in sample spacings), the plain softened sum (None).
const VARIANTS: [Option<f32>; 4] = [Some(NEAR_SPACINGS), Some(4.0), Some(16.0), None];

fn label(w: Option<f32>) -> String {
    match w {
        Some(k) if k == NEAR_SPACINGS => {
            format!(
                "default (near-field estimator, window the kernel's reach, at least {k} spacings)"
            )
        }
        Some(k) => format!("window the kernel's reach, at least {k} spacings"),
        None => "plain sum".into(),
    }
}

fn set_window(prep: &mut Prepared, window: Option<f32>) {
    let g = &mut prep.dipole.as_mut().unwrap().groups[0];
    match window {
        Some(k) => {
            let rd = g.rd;
            g.octree.soften_windowed(&rd, k);
        }
        None => g.octree.plain_sum(),
    }
}

/// Mean of the subsurface layer over the sphere's pixels at min_sample_distance
/// `d` (None: derived), averaged over pre-pass seeds, per `VARIANTS`; and
/// the point count.
fn layer_mean(scene: &murk::scene::Scene, d: Option<f32>, seeds: u64) -> (Vec<f64>, usize) {
    let mut scene = scene.clone();
    scene.integrator.min_sample_distance = d;
    let rs = RenderSettings {
        spp: scene.film.spp,
        seed: 0,
        crop: Some(CROP),
        window: None,
    };
    let mean = |f: &murk::film::Film| {
        let px: Vec<f64> = f
            .pixels
            .iter()
            .filter(|p| p.z.is_finite())
            .map(|p| p.subsurface.y as f64)
            .collect();
        px.iter().sum::<f64>() / px.len().max(1) as f64
    };
    let (mut sums, mut points) = (vec![0.0; VARIANTS.len()], 0);
    for s in 0..seeds {
        let mut prep = Prepared::with_prepass(&scene, 2000 + s, None).unwrap();
        points = prep.dipole.as_ref().unwrap().num_points();
        for (sum, &w) in sums.iter_mut().zip(&VARIANTS) {
            set_window(&mut prep, w);
            *sum += mean(&render(&prep, &rs, &|_, _| {}).unwrap().0) / seeds as f64;
        }
    }
    (sums, points)
}

fn dense_reference(dir: &Path) {
    let path = wax_sphere(dir, REF_AREA);
    let scene =
        murk::app::direct_mesh::build_scene(&path, &DirectArgs::default(), &AssetRoot::any())
            .unwrap();
    let d0 = Prepared::with_prepass(&scene, 0, None)
        .unwrap()
        .dipole
        .unwrap()
        .groups[0]
        .min_dist;
    // The plain sum at the dense spacing is the reference.
    let (means, n0) = layer_mean(&scene, None, 1);
    let dense = means[VARIANTS.len() - 1];
    let rel = |m: &[f64]| -> String {
        VARIANTS
            .iter()
            .zip(m)
            .map(|(w, m)| format!("{:+.2} % {}", 100.0 * (m / dense - 1.0), label(*w)))
            .collect::<Vec<_>>()
            .join(", ")
    };
    println!(
        "bias at {REF_AREA} m²: dense reference d {d0:.5} ({n0} points), plain-sum layer mean \
         {dense:.5}; at that d: {}",
        rel(&means)
    );
    for f in [4.0, 10.0, 20.0] {
        let (m, n) = layer_mean(&scene, Some(d0 * f), SEEDS);
        println!("  d {:.5} ({n} points): mean {}", d0 * f, rel(&m));
    }
}

/// Relative spread of Mo across pre-pass seeds at fixed points, overall and
/// by band of the point's mean Mo against the layer's mean (module docs).
fn point_noise(base: &murk::scene::Scene, area: f64) {
    let cap = murk::limits::MAX_PREPASS_POINTS as f64;
    for f in fractions() {
        let mut scene = base.clone();
        if f != 1.0 {
            scene.integrator.min_sample_distance = Some(distance_for_bound(area, cap / f));
        }
        point_noise_at(&scene, area);
    }
}

fn point_noise_at(scene: &murk::scene::Scene, area: f64) {
    const POINT_SEEDS: u64 = 6;
    let max_error = scene.integrator.max_error;
    let fixed = Prepared::with_prepass(scene, 999, None).unwrap();
    let queries: Vec<_> = fixed.dipole.as_ref().unwrap().groups[0]
        .octree
        .points()
        .iter()
        .filter(|ip| ip.e.max_element() > 0.0)
        .step_by(7)
        .take(3000)
        .map(|ip| (ip.p, ip.n))
        .collect();
    let runs: Vec<Vec<f64>> = (0..POINT_SEEDS)
        .map(|s| {
            let prep = Prepared::with_prepass(scene, 1000 + s, None).unwrap();
            let g = &prep.dipole.as_ref().unwrap().groups[0];
            queries
                .iter()
                .map(|&(p, n)| g.octree.mo(p, n, &g.rd, max_error).y as f64)
                .collect()
        })
        .collect();
    let n = POINT_SEEDS as f64;
    let stats: Vec<(f64, f64)> = (0..queries.len())
        .map(|i| {
            let m = runs.iter().map(|r| r[i]).sum::<f64>() / n;
            let v = runs.iter().map(|r| (r[i] - m).powi(2)).sum::<f64>() / (n - 1.0);
            (m, v)
        })
        .collect();
    let mean = stats.iter().map(|s| s.0).sum::<f64>() / stats.len() as f64;
    let var = stats.iter().map(|s| s.1).sum::<f64>();
    println!(
        "area {area} m² ({} points): Mo at {} lit points, {POINT_SEEDS} pre-pass seeds: spread {:.4} % of the mean",
        fixed.dipole.as_ref().unwrap().num_points(),
        queries.len(),
        100.0 * (var / stats.len() as f64).sqrt() / mean
    );
    for (lo, hi) in [(0.0, 0.2), (0.2, 0.6), (0.6, f64::INFINITY)] {
        let band: Vec<_> = stats
            .iter()
            .filter(|s| s.0 >= lo * mean && s.0 < hi * mean)
            .collect();
        let bv: f64 = band.iter().map(|s| s.1).sum();
        let k = band.len().max(1) as f64;
        println!(
            "  Mo {lo}–{hi} × mean: {} points, {:.1} % of the variance, spread {:.4} % of the mean",
            band.len(),
            100.0 * bv / var,
            100.0 * (bv / k).sqrt() / mean
        );
    }
}
