//! The grid golden `golden_smoke` against Mitsuba 3 (scalar_rgb): the same
//! 32³ density as a Mitsuba .vol file, the same camera, medium and point
//! light, rendered by Mitsuba's `volpath` with max_depth 2 (one scattering
//! event lit by next-event estimation: murk's single scattering, the
//! convention of tests/it/volpath_mitsuba.rs) and no background, against the
//! golden's `single_scatter` layer. The golden is read, not re-rendered (the
//! golden test holds today's render to it). Mitsuba renders 32² pixels, each
//! the footprint of a 2×2 block of the 64² golden (both box-filtered), and
//! the golden's camera is left-handed (pbrt's LookAt), so Mitsuba's
//! right-handed image is mirrored.

use std::process::Command;

use murk::output::exr_read::read_exr;

use crate::support::{mitsuba_vol, need, repo, trial, Peer, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![trial!(golden_smoke_agrees_with_mitsuba3, Mitsuba)]
}

const MITSUBA_SPP: u32 = 512;

const MITSUBA: &str = r#"
import sys
import mitsuba as mi
mi.set_variant("scalar_rgb")
spp, out, w, vol = int(sys.argv[1]), sys.argv[2], int(sys.argv[3]), sys.argv[4]
T = mi.ScalarTransform4f
scene = mi.load_dict({
    "type": "scene",
    "integrator": {"type": "volpath", "max_depth": 2},
    "sensor": {
        "type": "perspective", "fov": 40, "fov_axis": "y",
        "to_world": T().look_at(origin=[0, 0.5, -4], target=[0, 0, 0], up=[0, 1, 0]),
        "film": {"type": "hdrfilm", "width": w, "height": w, "rfilter": {"type": "box"},
                 "pixel_format": "rgb"},
        "sampler": {"type": "independent", "sample_count": spp},
    },
    "smoke": {
        "type": "cube", "bsdf": {"type": "null"},
        "interior": {
            "type": "heterogeneous",
            "albedo": {"type": "rgb", "value": [3 / 3.5] * 3},
            "sigma_t": {"type": "gridvolume", "filename": vol,
                        "to_world": T().translate([-1, -1, -1]).scale(2)},
            "scale": 3.5,
            "phase": {"type": "hg", "g": 0.4},
        },
    },
    "point": {"type": "point", "position": [2, 2, -2],
              "intensity": {"type": "rgb", "value": [40, 37, 34]}},
})
mi.Bitmap(mi.render(scene)).write(out)
"#;

/// The scene file's values, so that a change to it shows here.
const SCENE_KEYS: [&str; 8] = [
    "from = [0.0, 0.5, -4.0]",
    "fov = 40",
    "handedness = \"left\"",
    "density = { raw = \"../grids/golden_smoke_32.raw\" }",
    "sigma_a = [0.5, 0.5, 0.5]",
    "sigma_s = [3.0, 3.0, 3.0]",
    "phase = { kind = \"hg\", g = 0.4 }",
    "intensity = [40.0, 37.0, 34.0]",
];

fn golden_smoke_agrees_with_mitsuba3() {
    let py = need(Peer::Mitsuba);
    let fx = repo().join("fixtures");
    let scene = std::fs::read_to_string(fx.join("scenes/golden_smoke.toml")).unwrap();
    for k in SCENE_KEYS {
        assert!(scene.contains(k), "golden_smoke.toml no longer says {k}");
    }
    let n = 32usize;
    let raw = std::fs::read(fx.join("grids/golden_smoke_32.raw")).unwrap();
    assert_eq!(raw.len(), 4 * n * n * n);
    let density: Vec<f32> = raw
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes(b.try_into().unwrap()))
        .collect();
    let dir = tempfile::tempdir().unwrap();
    let (volp, script, out) = (
        dir.path().join("smoke.vol"),
        dir.path().join("smoke.py"),
        dir.path().join("mitsuba.exr"),
    );
    std::fs::write(&volp, mitsuba_vol(n, &density)).unwrap();
    std::fs::write(&script, MITSUBA).unwrap();
    let w = 32u32;
    let st = Command::new(&py)
        .arg(&script)
        .args([
            MITSUBA_SPP.to_string(),
            out.display().to_string(),
            w.to_string(),
        ])
        .arg(&volp)
        .status()
        .unwrap();
    assert!(st.success(), "mitsuba failed");
    let mi = read_exr(&out).unwrap();
    let golden = read_exr(&fx.join("golden/golden_smoke.exr")).unwrap();
    let gw = 2 * w as usize;
    let (mut se, mut sum_g, mut sum_m) = (0.0f64, 0.0f64, 0.0f64);
    for name in ["R", "G", "B"] {
        let g = golden
            .channel(&format!("single_scatter.{name}"))
            .expect("the golden's single_scatter layer");
        let m = mi.channel(name).expect("mitsuba RGB");
        for y in 0..w as usize {
            for x in 0..w as usize {
                // The golden's 2×2 block, mirrored left to right.
                let gx = gw - 2 - 2 * x;
                let block = [(0, 0), (1, 0), (0, 1), (1, 1)]
                    .iter()
                    .map(|(dx, dy)| g[(2 * y + dy) * gw + gx + dx] as f64)
                    .sum::<f64>()
                    / 4.0;
                let k = m[y * w as usize + x] as f64;
                se += (block - k).powi(2);
                sum_g += block;
                sum_m += k;
            }
        }
    }
    let cnt = (3 * w * w) as f64;
    let ratio = sum_g / sum_m;
    let rel_rmse = (se / cnt).sqrt() / (sum_m / cnt);
    eprintln!(
        "golden_smoke single_scatter / mitsuba mean {ratio:.5}, rel-RMSE {:.3} %",
        rel_rmse * 100.0
    );
    // Measured: mean +0.33 %, rel-RMSE 12.2 %. Mitsuba's own noise at 512
    // spp is 11.6 % per pixel (two seeds: their rel-RMSE / √2), so its mean
    // over 1024 pixels (RGB move together) is known to 0.36 %; the march
    // (step 0.04 against delta tracking) and the golden's own noise leave
    // √(12.2² − 11.6²) ≈ 4 %. The bounds: the mean within 1.5 % (4σ), the
    // rel-RMSE under 14 % (a 5 % brighter golden fails the one, a mirrored
    // one, 59 %, the other).
    assert!((ratio - 1.0).abs() < 0.015, "means differ: {ratio}");
    assert!(rel_rmse < 0.14, "rel-RMSE {rel_rmse}");
}
