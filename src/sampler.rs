//! Counter-based random numbers keyed by (seed, pixel, sample, dimension).
//!
//! Nothing depends on tiles or threads: a pixel's samples are the same
//! whatever order pixels are rendered in, so `--threads` and `--crop` never
//! change a pixel's value.

/// splitmix64's finaliser: a bijective 64-bit mix with good avalanche.
#[inline]
pub fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The random stream of one pixel sample. Each call to `next_1d` takes the
/// next dimension; the value depends only on the key and the dimension.
#[derive(Clone, Debug)]
pub struct Sampler {
    key: u64,
    dim: u64,
}

impl Sampler {
    /// Stream for sample `index` of pixel (`x`, `y`) (full-frame coordinates).
    pub fn new(seed: u64, x: u32, y: u32, index: u32) -> Self {
        let pixel = ((y as u64) << 32) | x as u64;
        let key = mix64(mix64(mix64(seed ^ 0x6d75_726b) ^ pixel) ^ index as u64);
        Sampler { key, dim: 0 }
    }

    /// A stream for work that is not a pixel sample (pre-passes, tests),
    /// keyed by the seed and an arbitrary domain/index pair.
    pub fn for_domain(seed: u64, domain: u64, index: u64) -> Self {
        let key = mix64(mix64(mix64(seed ^ 0x7072_6570) ^ domain) ^ index);
        Sampler { key, dim: 0 }
    }

    /// The next dimension, uniform in [0, 1).
    #[inline]
    pub fn next_1d(&mut self) -> f32 {
        let v = self.get(self.dim);
        self.dim += 1;
        v
    }

    /// Dimension `dim` of this stream, uniform in [0, 1), without moving the
    /// cursor: ray marchers key each step's numbers by the step index, so
    /// skipping empty steps leaves every other step's numbers unchanged.
    #[inline]
    pub fn get(&self, dim: u64) -> f32 {
        let h = mix64(self.key ^ dim.wrapping_mul(0x9e37_79b9_7f4a_7c15));
        // 24 high bits give every f32 in [0, 1) on a 2^-24 lattice, never 1.0.
        (h >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
    }

    /// Move the cursor to `dim` (the next `next_1d` returns `get(dim)`).
    pub fn seek(&mut self, dim: u64) {
        self.dim = dim;
    }

    #[inline]
    pub fn next_2d(&mut self) -> (f32, f32) {
        let a = self.next_1d();
        (a, self.next_1d())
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
        let mut a = Sampler::new(7, 3, 4, 5);
        let mut b = Sampler::new(7, 3, 4, 5);
        for _ in 0..1000 {
            let x = a.next_1d();
            assert_eq!(x, b.next_1d());
            assert!((0.0..1.0).contains(&x));
        }
        let mut c = Sampler::new(7, 4, 3, 5);
        assert_ne!(Sampler::new(7, 3, 4, 5).next_1d(), c.next_1d());
    }

    #[test]
    fn mean_is_one_half() {
        let mut s = Sampler::new(1, 0, 0, 0);
        let n = 100_000;
        let mean: f64 = (0..n).map(|_| s.next_1d() as f64).sum::<f64>() / n as f64;
        assert!((mean - 0.5).abs() < 0.005, "{mean}");
    }
}
