//! Prepare-time probes of an approximation against the exact estimate it
//! stands for (the shadow cache's lattices, velocity blur's flow at nodes):
//! deterministic probe points and the one error measure they share.

use crate::sampler::mix64;

/// A deterministic number in [0, 1) from a key.
pub(crate) fn hash01(key: u64) -> f32 {
    (mix64(key) >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
}

/// One probe's terms of the measure: (w, w·(approx − exact)², w·exact),
/// w its weight (the shadow cache's: the point's σs luminance).
pub(crate) fn probe_row(w: f64, approx: f64, exact: f64) -> (f64, f64, f64) {
    (w, w * (approx - exact).powi(2), w * exact)
}

/// The measure over probe rows (`probe_row`): the weighted RMS error over
/// the weighted mean exact value (0 without any).
pub(crate) fn probe_error(rows: &[(f64, f64, f64)]) -> f32 {
    let (w, e2, tr) = rows
        .iter()
        .fold((0.0, 0.0, 0.0), |a, r| (a.0 + r.0, a.1 + r.1, a.2 + r.2));
    if w == 0.0 || tr == 0.0 {
        return 0.0;
    }
    ((e2 / w).sqrt() / (tr / w)) as f32
}
