//! Random numbers keyed by (seed, pixel, sample index, dimension).
//!
//! Nothing depends on tiles, threads or crop order: a pixel's samples are the
//! same whatever order pixels are rendered in, so `--threads`, `--crop` and
//! farm tiles never change a pixel's value.
//!
//! # Stratified (the default): shuffled, Owen-scrambled Sobol, padded
//!
//! Burley 2020, "Practical Hash-based Owen Scrambling" (JCGT 9(4)), the
//! sampler Cycles calls Sobol-Burley. Each dimension is the base-2 van der
//! Corput sequence (Sobol's first dimension) at a *shuffled* sample index,
//! then Owen-scrambled; the pixel position is a 2D pair, Sobol's first two
//! dimensions (a (0,2)-sequence) at one shared shuffled index. Shuffle and
//! scramble seeds are hashes of (seed, pixel, dimension).
//!
//! Why this one rather than CMJ, ZSobol or pbrt-v4's padded permutation:
//! - *Progressive*: the shuffle is itself a nested uniform scramble of the
//!   index, which maps every aligned block of 2^m indices onto an aligned
//!   block, so every power-of-two prefix of a pixel's samples is stratified
//!   (each dimension into 2^m strata, the pixel position into every
//!   elementary interval). Values do not depend on the sample count: 16 spp
//!   are the first 16 of 64, and a non-power-of-two count is still spread.
//! - *Open-ended dimensions*: only Sobol's first two dimensions are used, so
//!   there is no direction-number table and any `u64` dimension is valid;
//!   a per-dimension shuffle decorrelates dimensions ("padding"), unlike
//!   plain Owen scrambling of one sequence, whose dimensions would be
//!   functions of each other.
//! - *Keyed*: each value is a pure function of (seed, pixel, index, dim):
//!   a hash, two Laine–Karras permutations and three bit reversals, no
//!   state, no allocation; ray marchers read step `i`'s numbers by key, so
//!   skipped steps shift nothing.
//!
//! # Independent
//!
//! `[film] sampler = "independent"`: every value an independent hash
//! (splitmix64), as murk 0.1; for tests that need independent samples.
//! `for_domain` streams (pre-passes, tests) are always independent.
//!
//! # Dimension layout (see `dim`)
//!
//! Every dimension is its own stratified 1D sequence; `get_2d` reads a pair
//! stratified jointly. Dimensions are `u64` and hashed, never indexed into a
//! table, so counts are open-ended: a volumetric path tracer gives bounce
//! `b ≥ 1` the block `dim::block(b)` (2^48 dimensions) and lays out its own
//! numbers inside it as the camera ray does in block 0.

use serde::{Deserialize, Serialize};

/// The sampler dimensions murk uses (block 0: the camera ray).
pub mod dim {
    /// 0–1: the pixel position, a jointly stratified 2D pair.
    pub const PIXEL: u64 = 0;
    /// 2: the march's offset of its first sample.
    pub const MARCH_OFFSET: u64 = 2;
    /// 4: the camera sample's time in the shutter interval (motion blur).
    pub const TIME: u64 = 4;
    /// 6–7: the point on the lens, a jointly stratified pair. Its own
    /// dimensions: the pair at the cursor after the pixel's (2–3) would
    /// repeat MARCH_OFFSET's number as its first coordinate.
    pub const LENS: u64 = 6;
    /// 3 and 5 are free (3 was murk 0.1's last-segment τ offset).
    /// 8 + 4i + k: march step i's numbers, k one of the `STEP_*` below.
    pub const STEP0: u64 = 8;
    pub const PER_STEP: u64 = 4;
    /// 0 is free (murk 0.1's segment τ offset: the trapezoid needs none).
    /// Russian roulette.
    pub const STEP_ROULETTE: u64 = 1;
    /// Which light to sample.
    pub const STEP_LIGHT: u64 = 2;
    /// The shadow ray's march offset.
    pub const STEP_SHADOW: u64 = 3;
    /// 2^40 + j: the shadow ray from a surface hit towards light j.
    pub const SURFACE: u64 = 1 << 40;
    /// 2^41 + 2j, + 1: the point on area light j a surface hit samples.
    pub const SURFACE_AREA: u64 = 1 << 41;
    /// 2^42 + 2i, + 1: the point on an area light march step i samples
    /// (a jointly stratified pair; the step's own four slots are taken).
    pub const STEP_AREA: u64 = 1 << 42;

    /// The first dimension of block `b` (b = 0 is the camera ray above;
    /// b ≥ 1 a path tracer's bounce b). Blocks hold 2^48 dimensions each.
    pub const fn block(b: u64) -> u64 {
        b << 48
    }

    /// Dimension `k` of march step `i` within block `block`.
    #[inline]
    pub const fn step(block: u64, i: u32, k: u64) -> u64 {
        block + STEP0 + i as u64 * PER_STEP + k
    }
}

/// `[film] sampler`.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum SamplerKind {
    /// Shuffled, Owen-scrambled Sobol (the module doc).
    #[default]
    Stratified,
    /// Independent uniform numbers per (seed, pixel, sample, dimension).
    Independent,
}

impl SamplerKind {
    /// The scene file's spelling, as written to `murk:sampler`.
    pub fn name(self) -> &'static str {
        match self {
            SamplerKind::Stratified => "stratified",
            SamplerKind::Independent => "independent",
        }
    }
}

/// splitmix64's finaliser: a bijective 64-bit mix with good avalanche.
#[inline]
pub fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A Laine–Karras style permutation: bit k of the result depends only on
/// bits ≤ k of `x` (additions and multiplications carry upwards), so on
/// bit-reversed input it is an Owen scramble. Constants of Vegdahl 2021,
/// "Building a Better LK Hash", improving Burley 2020's.
#[inline(always)]
fn lk_permute(mut x: u32, seed: u32) -> u32 {
    x ^= x.wrapping_mul(0x3d20_adea);
    x = x.wrapping_add(seed);
    x = x.wrapping_mul((seed >> 16) | 1);
    x ^= x.wrapping_mul(0x0552_6c56);
    x ^= x.wrapping_mul(0x53a2_2864);
    x
}

/// Burley 2020's nested uniform scramble of a 32-bit fraction (the
/// definition `Sampler::get` and `get_2d` fold their reversals into).
#[cfg(test)]
fn owen(x: u32, seed: u32) -> u32 {
    lk_permute(x.reverse_bits(), seed).reverse_bits()
}

/// Sobol's second dimension (the Pascal matrix mod 2; with van der Corput,
/// a (0,2)-sequence in base 2): direction numbers v₀ = 2³¹,
/// vₖ = vₖ₋₁ ⊕ (vₖ₋₁ >> 1); the point is the XOR of vₖ over the index's set
/// bits (the definition; `sobol1_reversed` is the fast form).
#[cfg(test)]
fn sobol1(mut i: u32) -> u32 {
    let (mut v, mut x) = (1u32 << 31, 0u32);
    while i != 0 {
        if i & 1 != 0 {
            x ^= v;
        }
        i >>= 1;
        v ^= v >> 1;
    }
    x
}

/// `sobol1(i).reverse_bits()` in five shifts: vₖ has bit 31 − j set iff
/// C(k, j) is odd, i.e. iff j's bits are a subset of k's (Lucas), so bit j
/// of the reversed point is the XOR of the index bits k ⊇ j — a superset
/// sum over the five bits of k, one butterfly per bit.
#[inline(always)]
fn sobol1_reversed(mut i: u32) -> u32 {
    i ^= (i >> 1) & 0x5555_5555;
    i ^= (i >> 2) & 0x3333_3333;
    i ^= (i >> 4) & 0x0f0f_0f0f;
    i ^= (i >> 8) & 0x00ff_00ff;
    i ^ (i >> 16)
}

/// 24 high bits give every f32 in [0, 1) on a 2^-24 lattice, never 1.0.
#[inline(always)]
fn unit(bits: u32) -> f32 {
    (bits >> 8) as f32 * (1.0 / (1u32 << 24) as f32)
}

/// The random numbers of one pixel sample. `get(dim)` reads a dimension by
/// key; `next_1d`/`next_2d` walk a cursor for code that just needs numbers.
#[derive(Clone, Debug)]
pub struct Sampler {
    key: u64,
    /// The sample index within its pixel, bit-reversed (stratified only):
    /// every value's Owen scramble starts by reversing it.
    index_rev: u32,
    stratified: bool,
    dim: u64,
}

impl Sampler {
    /// The default (stratified) sampler for sample `index` of pixel
    /// (`x`, `y`) in full-frame coordinates.
    pub fn new(seed: u64, x: u32, y: u32, index: u32) -> Self {
        Sampler::with_kind(SamplerKind::Stratified, seed, x, y, index)
    }

    /// Sample `index` of pixel (`x`, `y`) with the sampler `kind`.
    pub fn with_kind(kind: SamplerKind, seed: u64, x: u32, y: u32, index: u32) -> Self {
        let pixel = ((y as u64) << 32) | x as u64;
        match kind {
            // murk 0.1's key: its random numbers, unchanged.
            SamplerKind::Independent => Sampler {
                key: mix64(mix64(mix64(seed ^ 0x6d75_726b) ^ pixel) ^ index as u64),
                index_rev: index.reverse_bits(),
                stratified: false,
                dim: 0,
            },
            // Keyed by the pixel alone: the index picks the point.
            SamplerKind::Stratified => Sampler {
                key: mix64(mix64(seed ^ 0x0073_6f62_6f6c) ^ pixel),
                index_rev: index.reverse_bits(),
                stratified: true,
                dim: 0,
            },
        }
    }

    /// A stream for work that is not a pixel sample (pre-passes, tests),
    /// keyed by the seed and an arbitrary domain/index pair; independent.
    pub fn for_domain(seed: u64, domain: u64, index: u64) -> Self {
        let key = mix64(mix64(mix64(seed ^ 0x7072_6570) ^ domain) ^ index);
        Sampler {
            key,
            index_rev: 0,
            stratified: false,
            dim: 0,
        }
    }

    /// The hash of (key, dim): the independent value, or the seeds of the
    /// stratified one.
    #[inline(always)]
    fn hash(&self, dim: u64) -> u64 {
        mix64(self.key ^ dim.wrapping_mul(0x9e37_79b9_7f4a_7c15))
    }

    /// Dimension `dim` of this sample, uniform in [0, 1), without moving the
    /// cursor: ray marchers key each step's numbers by the step index, so
    /// skipping empty steps leaves every other step's numbers unchanged.
    #[inline]
    pub fn get(&self, dim: u64) -> f32 {
        let h = self.hash(dim);
        if !self.stratified {
            return unit((h >> 32) as u32);
        }
        // Shuffle the index (its own nested scramble), take van der Corput
        // there (a bit reversal) and Owen-scramble it: reverse∘LK∘reverse
        // twice, with the middle reversals cancelling.
        let i = self.shuffled(h as u32);
        unit(lk_permute(i, (h >> 32) as u32).reverse_bits())
    }

    /// The shuffled index, `owen(index, seed)`, from the stored reversal.
    #[inline(always)]
    fn shuffled(&self, seed: u32) -> u32 {
        lk_permute(self.index_rev, seed).reverse_bits()
    }

    /// Dimensions `dim` and `dim + 1` as a pair stratified jointly (a
    /// (0,2)-sequence when stratified), e.g. the pixel position.
    #[inline]
    pub fn get_2d(&self, dim: u64) -> (f32, f32) {
        if !self.stratified {
            return (self.get(dim), self.get(dim + 1));
        }
        let h = self.hash(dim);
        let i = self.shuffled(h as u32);
        let y_seed = mix64(h) as u32;
        // owen(sobol1(i)) reverses sobol1(i) first: `sobol1_reversed`.
        (
            unit(lk_permute(i, (h >> 32) as u32).reverse_bits()),
            unit(lk_permute(sobol1_reversed(i), y_seed).reverse_bits()),
        )
    }

    /// The next dimension, uniform in [0, 1).
    #[inline]
    pub fn next_1d(&mut self) -> f32 {
        let v = self.get(self.dim);
        self.dim += 1;
        v
    }

    /// The next two dimensions, stratified jointly (`get_2d`).
    #[inline]
    pub fn next_2d(&mut self) -> (f32, f32) {
        let v = self.get_2d(self.dim);
        self.dim += 2;
        v
    }

    /// Move the cursor to `dim` (the next `next_1d` returns `get(dim)`).
    pub fn seek(&mut self, dim: u64) {
        self.dim = dim;
    }

    /// The dimension the next call will use (for tests).
    pub fn dimension(&self) -> u64 {
        self.dim
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_key_same_stream_and_range() {
        for kind in [SamplerKind::Stratified, SamplerKind::Independent] {
            let mut a = Sampler::with_kind(kind, 7, 3, 4, 5);
            let mut b = Sampler::with_kind(kind, 7, 3, 4, 5);
            for _ in 0..1000 {
                let x = a.next_1d();
                assert_eq!(x, b.next_1d());
                assert!((0.0..1.0).contains(&x));
            }
            let mut c = Sampler::with_kind(kind, 7, 4, 3, 5);
            assert_ne!(Sampler::with_kind(kind, 7, 3, 4, 5).next_1d(), c.next_1d());
        }
    }

    #[test]
    fn mean_is_one_half() {
        let mut s = Sampler::for_domain(1, 0, 0);
        let n = 100_000;
        let mean: f64 = (0..n).map(|_| s.next_1d() as f64).sum::<f64>() / n as f64;
        assert!((mean - 0.5).abs() < 0.005, "{mean}");
    }

    #[test]
    fn sobol1_reversed_is_sobol1_reversed() {
        let lows = (0..4096u32).chain([u32::MAX, 1 << 31, 0x8000_0001]);
        let randoms = (0..100_000u64).map(|k| mix64(k) as u32);
        for i in lows.chain(randoms) {
            assert_eq!(sobol1_reversed(i), sobol1(i).reverse_bits(), "{i:#x}");
        }
    }

    /// `get` and `get_2d` are the shuffle, van der Corput and Owen scramble
    /// as the module doc composes them, with the reversals folded.
    #[test]
    fn folded_reversals_give_the_same_numbers() {
        for index in (0..300u32).chain([1 << 20, u32::MAX]) {
            let s = Sampler::new(5, 9, 4, index);
            for dim in [0u64, 3, 77, 1 << 62 | 12345] {
                let h = s.hash(dim);
                let i = owen(index, h as u32);
                let x = unit(owen(i.reverse_bits(), (h >> 32) as u32));
                let y = unit(owen(sobol1(i), mix64(h) as u32));
                assert_eq!(s.get(dim), x, "index {index} dim {dim}");
                assert_eq!(s.get_2d(dim), (x, y), "index {index} dim {dim}");
            }
        }
    }

    #[test]
    fn sobol1_is_sobols_second_dimension() {
        // Bratley & Fox's second Sobol dimension, in index (not Gray) order.
        let want = [0.0, 0.5, 0.75, 0.25, 0.625, 0.125, 0.375, 0.875];
        for (i, w) in want.iter().enumerate() {
            assert_eq!(sobol1(i as u32) as f64 / 2f64.powi(32), *w, "{i}");
        }
    }

    /// Every power-of-two prefix of a pixel's samples puts exactly one value
    /// in each of its 2^m strata, in every dimension, at any pixel and seed.
    #[test]
    fn every_power_of_two_prefix_is_stratified_in_1d() {
        for (seed, x, y) in [(0, 0, 0), (3, 17, 9), (99, 1000, 4)] {
            for d in [0u64, 2, 3, 8, 9, 1 << 40, dim::block(3) + 11] {
                for m in 0..=8 {
                    let n = 1u32 << m;
                    let mut hit = vec![false; n as usize];
                    for i in 0..n {
                        let v = Sampler::new(seed, x, y, i).get(d);
                        let k = (v * n as f32) as usize;
                        assert!(!hit[k], "seed {seed} dim {d} n {n}: stratum {k} twice");
                        hit[k] = true;
                    }
                }
            }
        }
    }

    /// The pixel pair is a (0, m, 2)-net for every prefix of 2^m samples:
    /// one point in each elementary interval 2^-a × 2^-(m-a).
    #[test]
    fn pixel_pair_prefixes_are_nets() {
        for (seed, x, y) in [(0, 0, 0), (5, 31, 2)] {
            for m in 0..=8 {
                let n = 1u32 << m;
                let pts: Vec<(f32, f32)> = (0..n)
                    .map(|i| Sampler::new(seed, x, y, i).get_2d(dim::PIXEL))
                    .collect();
                for a in 0..=m {
                    let (nx, ny) = (1u32 << a, 1u32 << (m - a));
                    let mut hit = vec![false; n as usize];
                    for &(u, v) in &pts {
                        let k = (v * ny as f32) as u32 * nx + (u * nx as f32) as u32;
                        assert!(!hit[k as usize], "m {m} a {a}: interval {k} twice");
                        hit[k as usize] = true;
                    }
                }
            }
        }
    }

    /// Two dimensions of one pixel are not functions of each other: over
    /// many pixels, the quadrant counts of (dim d, dim e) at 16 spp spread
    /// like independent pairs (mean 4 of 16 per quadrant) and their
    /// correlation is near zero.
    #[test]
    fn dimensions_are_decorrelated() {
        for (d, e) in [(2u64, 8u64), (8, 9), (9, 13), (0, 2), (1, 10)] {
            let (mut sxy, mut sx, mut sy, mut sxx, mut syy, mut n) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
            let mut diag_only = 0;
            for px in 0..400u32 {
                let mut q = [0u32; 4];
                for i in 0..16 {
                    let s = Sampler::new(1, px, 7, i);
                    let (u, v) = (s.get(d) as f64, s.get(e) as f64);
                    sxy += u * v;
                    sx += u;
                    sy += v;
                    sxx += u * u;
                    syy += v * v;
                    n += 1.0;
                    q[(u >= 0.5) as usize * 2 + (v >= 0.5) as usize] += 1;
                }
                if q[1] == 0 || q[0] == 0 {
                    diag_only += 1;
                }
            }
            let cov = sxy / n - sx / n * sy / n;
            let corr = cov / ((sxx / n - (sx / n).powi(2)) * (syy / n - (sy / n).powi(2))).sqrt();
            assert!(corr.abs() < 0.03, "dims {d},{e}: correlation {corr}");
            // Functionally related dims would occupy two quadrants only.
            assert!(diag_only < 20, "dims {d},{e}: {diag_only} of 400 pixels");
        }
    }

    /// A stratified estimate of a smooth 1D integral has far less variance
    /// than an independent one at the same sample count.
    #[test]
    fn stratification_reduces_variance() {
        let var = |kind| {
            let est: Vec<f64> = (0..500u32)
                .map(|px| {
                    (0..16)
                        .map(|i| {
                            let u = Sampler::with_kind(kind, 2, px, 0, i).get(30) as f64;
                            (u * 3.0).exp()
                        })
                        .sum::<f64>()
                        / 16.0
                })
                .collect();
            let m = est.iter().sum::<f64>() / est.len() as f64;
            let want = ((3.0f64).exp() - 1.0) / 3.0;
            assert!((m - want).abs() < 0.05 * want, "{kind:?}: {m} vs {want}");
            est.iter().map(|e| (e - m).powi(2)).sum::<f64>() / est.len() as f64
        };
        let (s, i) = (var(SamplerKind::Stratified), var(SamplerKind::Independent));
        assert!(s * 20.0 < i, "stratified {s} vs independent {i}");
    }
}
