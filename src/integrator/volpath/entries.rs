//! What a tracker keeps per region along its ray (`Entry`), and room for
//! a ray that meets more regions than the tracker's inline arrays hold (a
//! stage of many instanced volumes): buffers kept per thread and lent to
//! one tracker at a time, so a ray never allocates once a thread's buffers
//! have grown to the most regions a ray has met (trackers nest, a path's
//! and its shadow ray's, so a thread holds a few).

use std::cell::RefCell;

use glam::Vec3A;

use crate::math::Ray;
use crate::volume::majorant::Dda;
use crate::Rgb;

/// How an entry's extinction is bounded along the ray.
#[derive(Clone, Copy, Debug)]
pub(super) enum Kind {
    Constant,
    /// Density a·e^(−b·h) along the ray: `(a, b, up)` in volume space.
    Exponential {
        a: f32,
        b: f32,
        up: Vec3A,
        min: Vec3A,
    },
    Grid {
        dda: Dda,
    },
    /// Only a floor rate (σt = 0 or no grid).
    Floor,
}

/// One region along the tracker's ray, over `[t0, t1]`.
#[derive(Clone, Copy, Debug)]
pub(super) struct Entry {
    pub(super) region: u32,
    /// This region takes part in the sampled process (false for exact
    /// regions when only the tracked part is sampled: ratio tracking).
    pub(super) sampled: bool,
    pub(super) t0: f32,
    pub(super) t1: f32,
    /// The ray in the density's lookup space.
    pub(super) lookup: Ray,
    pub(super) sigma_t: Rgb,
    pub(super) floor: f32,
    pub(super) emits: bool,
    pub(super) kind: Kind,
}

/// A tracker's entries, densities and exponential terms past the inline
/// capacity (empty: the tracker fits inline).
#[derive(Default)]
pub(super) struct Spill {
    pub entries: Vec<Entry>,
    pub density: Vec<f32>,
    pub exps: Vec<(Rgb, f64)>,
}

thread_local! {
    static POOL: RefCell<Vec<Spill>> = const { RefCell::new(Vec::new()) };
}

impl Spill {
    /// A buffer from this thread's pool (cleared), or a new one.
    #[inline(never)]
    pub fn take() -> Spill {
        let mut s = POOL.with(|p| p.borrow_mut().pop()).unwrap_or_default();
        s.entries.clear();
        s
    }

    /// Back to this thread's pool, keeping its capacity.
    #[inline(never)]
    pub fn give(self) {
        POOL.with(|p| p.borrow_mut().push(self));
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Densities and exponential terms for every entry.
    pub fn size_scratch(&mut self) {
        let n = self.entries.len();
        self.density.clear();
        self.density.resize(n, 0.0);
        self.exps.clear();
        self.exps.resize(n, (Rgb::ZERO, 0.0));
    }
}
