//! `murk diff A.exr B.exr`: per-layer, per-channel image comparison for the
//! golden-image workflow, with OpenImageIO idiff's thresholds and verdicts.
//!
//! A pixel "fails" when any compared channel differs by more than `fail`
//! (and by more than `fail_relative` times the mean of the two magnitudes);
//! the comparison fails when more than `fail_percent` % of the pixels (and
//! more than `allow_failures` pixels) fail, or any difference exceeds
//! `hard_fail`. Warnings work the same way. Defaults are idiff's; the exit
//! status is not: `murk diff` exits 0 on pass or warning, 1 on failure and
//! 2 on error (see `Verdict::exit_code`), idiff 0/1/2 for pass/warn/fail.

use std::fmt;
use std::path::Path;

use serde::Serialize;

use crate::error::{Error, Result};
use crate::output::exr::read::{layer_of, ExrImage};
use crate::output::exr::scanline::{Channel, Compression, Samples, ScanlineImage};

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DiffSettings {
    /// Absolute difference above which a pixel warns (idiff `-warn`, 1e-6).
    pub warn: f32,
    /// Absolute difference above which a pixel fails (idiff `-fail`, 1e-6).
    pub fail: f32,
    /// Also require `|a−b| > warn_relative · (|a|+|b|)/2` (idiff `-warnrelative`, 0).
    pub warn_relative: f32,
    /// Also require `|a−b| > fail_relative · (|a|+|b|)/2` (idiff `-failrelative`, 0).
    pub fail_relative: f32,
    /// Percentage of warning pixels tolerated (idiff `-warnpercent`, 0).
    pub warn_percent: f32,
    /// Percentage of failing pixels tolerated (idiff `-failpercent`, 0).
    pub fail_percent: f32,
    /// Number of failing pixels tolerated whatever their error (`-allowfailures`, 0).
    pub allow_failures: u64,
    /// Warn if any difference exceeds this (idiff `-hardwarn`, inf).
    pub hard_warn: f32,
    /// Fail if any difference exceeds this (idiff `-hardfail`, inf).
    pub hard_fail: f32,
    /// Compare one layer only (`""` or `"beauty"` is the beauty).
    pub layer: Option<String>,
}

impl Default for DiffSettings {
    fn default() -> Self {
        DiffSettings {
            warn: 1e-6,
            fail: 1e-6,
            warn_relative: 0.0,
            fail_relative: 0.0,
            warn_percent: 0.0,
            fail_percent: 0.0,
            allow_failures: 0,
            hard_warn: f32::INFINITY,
            hard_fail: f32::INFINITY,
            layer: None,
        }
    }
}

impl DiffSettings {
    pub fn validate(&self) -> Result<()> {
        let nonneg = [
            ("warn", self.warn),
            ("fail", self.fail),
            ("warn_relative", self.warn_relative),
            ("fail_relative", self.fail_relative),
            ("hard_warn", self.hard_warn),
            ("hard_fail", self.hard_fail),
        ];
        for (field, v) in nonneg {
            if v.is_nan() || v < 0.0 {
                return Err(Error::setting(field, format!("must be >= 0, got {v}")));
            }
        }
        for (field, v) in [
            ("warn_percent", self.warn_percent),
            ("fail_percent", self.fail_percent),
        ] {
            if !(0.0..=100.0).contains(&v) {
                return Err(Error::setting(
                    field,
                    format!("must be in [0, 100], got {v}"),
                ));
            }
        }
        Ok(())
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize)]
pub enum Verdict {
    Pass,
    Warn,
    Fail,
}

impl Verdict {
    /// idiff's exit status: 0 pass, 1 warning, 2 failure.
    pub fn idiff_code(self) -> i32 {
        self as i32
    }

    /// `murk diff`'s exit status (murk's, docs/user/diff-and-preview.md, not idiff's): 0 pass or
    /// warning, 1 failure; 2 is kept for errors (size or layer mismatch).
    pub fn exit_code(self) -> i32 {
        match self {
            Verdict::Pass | Verdict::Warn => 0,
            Verdict::Fail => 1,
        }
    }
}

/// Error statistics of one channel. Infinite values (a finite value against
/// an infinite or NaN one) serialize as JSON `null`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ChannelDiff {
    pub channel: String,
    pub mean_abs: f64,
    /// Mean of `|a−b| / ((|a|+|b|)/2)`, 0 where both are 0.
    pub mean_rel: f64,
    pub rmse: f64,
    /// `20·log10(1/rmse)`, peak 1 as in idiff; infinite when identical.
    pub psnr: f64,
    pub max_error: f64,
    /// Full-frame pixel (x, y) of `max_error`.
    pub max_at: (i32, i32),
    /// Fractions of pixels over the warn / fail thresholds in this channel.
    pub warn_fraction: f64,
    pub fail_fraction: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LayerDiff {
    /// Layer name, `""` for the beauty.
    pub layer: String,
    pub channels: Vec<ChannelDiff>,
    /// Pixels where any channel of the layer warns / fails.
    pub warn_pixels: u64,
    pub fail_pixels: u64,
    /// Pixels where a channel is NaN in either image: any fails the layer,
    /// whatever the tolerances (an unmatched infinity fails its pixel).
    pub non_finite_pixels: u64,
    pub verdict: Verdict,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DiffReport {
    pub file_a: String,
    pub file_b: String,
    pub pixels: u64,
    pub layers: Vec<LayerDiff>,
    /// Pixels where any compared channel warns / fails (idiff's counts).
    pub warn_pixels: u64,
    pub fail_pixels: u64,
    pub max_error: f64,
    pub verdict: Verdict,
}

/// Difference of two samples: identical values (equal infinities too)
/// differ by 0; a NaN (even against a NaN) or an infinity against anything
/// else by inf, which fails the pixel (a NaN the whole comparison).
#[inline]
fn sample_diff(a: f32, b: f32) -> f32 {
    if a == b {
        0.0
    } else if !a.is_finite() || !b.is_finite() {
        f32::INFINITY
    } else {
        (a - b).abs()
    }
}

/// idiff's test: over the absolute threshold and over the relative one.
#[inline]
fn exceeds(d: f32, a: f32, b: f32, abs: f32, rel: f32) -> bool {
    // An infinite difference exceeds any relative bound (rel·inf is NaN or inf).
    d > abs && (d.is_infinite() || d > rel * 0.5 * (a.abs() + b.abs()))
}

fn verdict(n: u64, n_pix: u64, percent: f32, allowed: u64, max: f64, hard: f32) -> bool {
    (n as f64 > percent as f64 / 100.0 * n_pix as f64 && n > allowed) || max > hard as f64
}

/// The layers to compare: all, or the one `s.layer` names.
fn selected_layers(a: &ExrImage, b: &ExrImage, s: &DiffSettings) -> Result<Vec<String>> {
    let (la, lb) = (a.layers(), b.layers());
    match &s.layer {
        Some(l) => {
            let l = if l == "beauty" { "" } else { l.as_str() };
            for img in [a, b] {
                if !img.layers().iter().any(|x| x == l) {
                    return Err(Error::invalid(
                        &img.path,
                        format!("layer {}", shown(l)),
                        format!("not in the file (layers: {})", list(&img.layers())),
                    ));
                }
            }
            Ok(vec![l.to_string()])
        }
        None if la != lb => Err(Error::invalid(
            &a.path,
            "layers",
            format!("{} vs {} in {}", list(&la), list(&lb), b.path.display()),
        )),
        None => Ok(la),
    }
}

fn shown(layer: &str) -> &str {
    if layer.is_empty() {
        "beauty"
    } else {
        layer
    }
}

fn list(layers: &[String]) -> String {
    layers
        .iter()
        .map(|l| shown(l))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Same display and data windows and, per layer, the same channel names.
fn check_compatible(a: &ExrImage, b: &ExrImage, layers: &[String]) -> Result<()> {
    let other = b.path.display();
    if a.display != b.display {
        return Err(Error::invalid(
            &a.path,
            "display window",
            format!("{:?} vs {:?} in {other}", a.display, b.display),
        ));
    }
    if a.data_window != b.data_window {
        return Err(Error::invalid(
            &a.path,
            "data window",
            format!("{:?} vs {:?} in {other}", a.data_window, b.data_window),
        ));
    }
    for l in layers {
        let (ca, cb) = (a.layer_channels(l), b.layer_channels(l));
        if ca != cb {
            return Err(Error::invalid(
                &a.path,
                format!("layer {}", shown(l)),
                format!("channels {ca:?} vs {cb:?} in {other}"),
            ));
        }
    }
    Ok(())
}

/// Compare `a` with `b`; errors when their windows or channel sets differ.
pub fn diff(a: &ExrImage, b: &ExrImage, s: &DiffSettings) -> Result<DiffReport> {
    s.validate()?;
    let layers = selected_layers(a, b, s)?;
    check_compatible(a, b, &layers)?;
    let (w, n) = (a.width(), a.width() * a.height());
    let mut any_warn = vec![false; n];
    let mut any_fail = vec![false; n];
    let mut any_non_finite = 0u64;
    let mut out_layers = Vec::new();
    for l in &layers {
        let mut l_warn = vec![false; n];
        let mut l_fail = vec![false; n];
        let mut l_bad = vec![false; n];
        let mut channels = Vec::new();
        for name in a.layer_channels(l) {
            let (pa, pb) = (a.channel(name).unwrap(), b.channel(name).unwrap());
            let (mut sum, mut sum_rel, mut sum_sq) = (0.0f64, 0.0f64, 0.0f64);
            let (mut max, mut max_i, mut nw, mut nf) = (0.0f64, 0usize, 0u64, 0u64);
            for i in 0..n {
                let (x, y) = (pa[i], pb[i]);
                let d = sample_diff(x, y);
                // NaN fails outright; an unmatched infinity (Z's "no
                // surface" against a hit at a silhouette) fails the pixel.
                if x.is_nan() || y.is_nan() {
                    l_bad[i] = true;
                }
                let dd = d as f64;
                sum += dd;
                sum_sq += dd * dd;
                let m = 0.5 * (x.abs() as f64 + y.abs() as f64);
                sum_rel += if d == 0.0 { 0.0 } else { dd / m };
                if dd > max {
                    (max, max_i) = (dd, i);
                }
                if exceeds(d, x, y, s.warn, s.warn_relative) {
                    nw += 1;
                    l_warn[i] = true;
                }
                if exceeds(d, x, y, s.fail, s.fail_relative) {
                    nf += 1;
                    l_fail[i] = true;
                }
            }
            let nn = n.max(1) as f64;
            let rmse = (sum_sq / nn).sqrt();
            channels.push(ChannelDiff {
                channel: name.to_string(),
                mean_abs: sum / nn,
                mean_rel: sum_rel / nn,
                rmse,
                psnr: 20.0 * (1.0 / rmse).log10(),
                max_error: max,
                max_at: (
                    a.data_window[0] + (max_i % w.max(1)) as i32,
                    a.data_window[2] + (max_i / w.max(1)) as i32,
                ),
                warn_fraction: nw as f64 / nn,
                fail_fraction: nf as f64 / nn,
            });
        }
        let count = |v: &[bool]| v.iter().filter(|&&x| x).count() as u64;
        let (warn_pixels, fail_pixels) = (count(&l_warn), count(&l_fail));
        let non_finite_pixels = count(&l_bad);
        any_non_finite += non_finite_pixels;
        let max = channels.iter().map(|c| c.max_error).fold(0.0, f64::max);
        let v = if non_finite_pixels > 0 {
            Verdict::Fail
        } else {
            judge(s, n as u64, warn_pixels, fail_pixels, max)
        };
        for i in 0..n {
            any_warn[i] |= l_warn[i];
            any_fail[i] |= l_fail[i];
        }
        out_layers.push(LayerDiff {
            layer: l.clone(),
            channels,
            warn_pixels,
            fail_pixels,
            non_finite_pixels,
            verdict: v,
        });
    }
    let count = |v: &[bool]| v.iter().filter(|&&x| x).count() as u64;
    let (warn_pixels, fail_pixels) = (count(&any_warn), count(&any_fail));
    let max_error = out_layers
        .iter()
        .flat_map(|l| l.channels.iter().map(|c| c.max_error))
        .fold(0.0, f64::max);
    Ok(DiffReport {
        file_a: a.path.display().to_string(),
        file_b: b.path.display().to_string(),
        pixels: n as u64,
        verdict: if any_non_finite > 0 {
            Verdict::Fail
        } else {
            judge(s, n as u64, warn_pixels, fail_pixels, max_error)
        },
        layers: out_layers,
        warn_pixels,
        fail_pixels,
        max_error,
    })
}

fn judge(s: &DiffSettings, n: u64, warn: u64, fail: u64, max: f64) -> Verdict {
    if verdict(fail, n, s.fail_percent, s.allow_failures, max, s.hard_fail) {
        Verdict::Fail
    } else if verdict(warn, n, s.warn_percent, 0, max, s.hard_warn) {
        Verdict::Warn
    } else {
        Verdict::Pass
    }
}

impl fmt::Display for DiffReport {
    /// The report's lines; names from the files (channels, layers) are
    /// escaped as error lines are, so no file can add or forge a line.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let esc = crate::error::one_line;
        writeln!(
            f,
            "Comparing \"{}\" and \"{}\"",
            esc(&self.file_a),
            esc(&self.file_b)
        )?;
        writeln!(
            f,
            "{:<24} {:>11} {:>11} {:>11} {:>8} {:>11} {:>13} {:>7} {:>7}",
            "channel", "mean abs", "mean rel", "RMSE", "PSNR", "max", "at (x, y)", "%warn", "%fail"
        )?;
        for l in &self.layers {
            for c in &l.channels {
                writeln!(
                    f,
                    "{:<24} {:>11.4e} {:>11.4e} {:>11.4e} {:>8.2} {:>11.4e} {:>13} {:>7.3} {:>7.3}",
                    esc(&c.channel),
                    c.mean_abs,
                    c.mean_rel,
                    c.rmse,
                    c.psnr,
                    c.max_error,
                    format!("({}, {})", c.max_at.0, c.max_at.1),
                    100.0 * c.warn_fraction,
                    100.0 * c.fail_fraction,
                )?;
            }
            writeln!(
                f,
                "  layer {}: {} warn, {} fail pixels: {:?}",
                esc(shown(&l.layer)),
                l.warn_pixels,
                l.fail_pixels,
                l.verdict
            )?;
            if l.non_finite_pixels > 0 {
                writeln!(
                    f,
                    "  layer {}: {} pixels hold NaN",
                    esc(shown(&l.layer)),
                    l.non_finite_pixels
                )?;
            }
        }
        let pct = |k: u64| 100.0 * k as f64 / self.pixels.max(1) as f64;
        writeln!(
            f,
            "{} pixels ({:.3}%) warn, {} pixels ({:.3}%) fail, max error {:.6e}",
            self.warn_pixels,
            pct(self.warn_pixels),
            self.fail_pixels,
            pct(self.fail_pixels),
            self.max_error
        )?;
        write!(
            f,
            "{}",
            match self.verdict {
                Verdict::Pass => "PASS",
                Verdict::Warn => "WARNING",
                Verdict::Fail => "FAILURE",
            }
        )
    }
}

/// Write `|a − b|` per channel (f32, equal values → 0, see `sample_diff`)
/// as an EXR with `a`'s windows; `a` and `b` must have the same layers.
pub fn write_diff_image(path: &Path, a: &ExrImage, b: &ExrImage) -> Result<()> {
    let layers = selected_layers(a, b, &DiffSettings::default())?;
    check_compatible(a, b, &layers)?;
    let channels: Vec<Channel> = a
        .channels
        .iter()
        .filter(|(n, _)| layers.iter().any(|l| l == layer_of(n)))
        .map(|(n, pa)| {
            let pb = b.channel(n).unwrap();
            let d = pa
                .iter()
                .zip(pb)
                .map(|(&x, &y)| sample_diff(x, y))
                .collect();
            Channel::new(n.as_str(), Samples::F32(d))
        })
        .collect();
    let [x0, x1, y0, y1] = a.data_window;
    ScanlineImage {
        display: [0, 0, a.display.0 as i32 - 1, a.display.1 as i32 - 1],
        data: [x0, y0, x1 - 1, y1 - 1],
        compression: Compression::Zip,
        channels,
        attributes: Vec::new(),
    }
    .write(path)
}
