//! Coarse max-density grid for empty-space skipping.
//!
//! Each cell stores the largest voxel value that any trilinear lookup inside
//! the cell (padded by a voxel, so rounding at cell faces cannot matter) can
//! touch. Marching jumps over cells whose maximum is 0 while keeping pbrt's
//! sample lattice `t0 + (offset + i)·step`, so the sum — and the image — is
//! bit-identical to the plain march; only the zero terms are not computed.

use glam::{Affine3A, Vec3};

use crate::math::Ray;
use crate::volume::{march_plain, Density, Region};

/// Voxels per cell edge at the finest; coarsened for huge index boxes.
const CELL: i32 = 8;
/// Cap on the number of cells (memory stays a small fraction of the grid).
const MAX_CELLS: usize = 1 << 21;

#[derive(Clone, Debug)]
pub struct MajorantGrid {
    /// The density's lookup space (voxel/index coordinates) → continuous
    /// cell coordinates.
    to_cell: Affine3A,
    dims: [i32; 3],
    max: Vec<f32>,
}

impl MajorantGrid {
    /// The majorant grid of a grid region; `None` for closed-form regions.
    pub fn build(region: &Region) -> Option<MajorantGrid> {
        match &region.density {
            Density::Dense(g) => {
                let n = [g.nx as i32, g.ny as i32, g.nz as i32];
                Some(Self::from_fn([0; 3], n, |lo, hi| g.max_in(lo, hi)))
            }
            Density::Sparse(g) => {
                let (lo, hi) = g.index_bbox()?;
                let n = [hi[0] - lo[0] + 1, hi[1] - lo[1] + 1, hi[2] - lo[2] + 1];
                Some(Self::from_fn(lo, n, |a, b| g.max_in(a, b)))
            }
            Density::Constant | Density::Exponential(_) => None,
        }
    }

    /// Cells over voxels `origin .. origin + n`, each holding `max_in` over
    /// its padded voxel range.
    fn from_fn(origin: [i32; 3], n: [i32; 3], max_in: impl Fn([i32; 3], [i32; 3]) -> f32) -> Self {
        let mut cell = CELL;
        let count = |c: i32| -> [i32; 3] { n.map(|v| (v + c - 1) / c) };
        while count(cell).iter().map(|&d| d as usize).product::<usize>() > MAX_CELLS {
            cell *= 2;
        }
        let dims = count(cell);
        let mut max = Vec::with_capacity(dims.iter().map(|&d| d as usize).product());
        for cz in 0..dims[2] {
            for cy in 0..dims[1] {
                for cx in 0..dims[0] {
                    let c = [cx, cy, cz];
                    let lo = [0, 1, 2].map(|a| origin[a] + c[a] * cell - 1);
                    let hi = [0, 1, 2].map(|a| origin[a] + (c[a] + 1) * cell + 1);
                    max.push(max_in(lo, hi));
                }
            }
        }
        let o = Vec3::new(origin[0] as f32, origin[1] as f32, origin[2] as f32);
        let to_cell =
            Affine3A::from_scale(Vec3::splat(1.0 / cell as f32)) * Affine3A::from_translation(-o);
        MajorantGrid { to_cell, dims, max }
    }

    /// Fraction of cells that are empty (for `murk info` and benchmarks).
    pub fn empty_fraction(&self) -> f32 {
        self.max.iter().filter(|v| **v == 0.0).count() as f32 / self.max.len().max(1) as f32
    }

    /// Cell index and the ray parameter where the ray leaves that cell.
    /// Border cells extend to infinity: lookups outside clamp into them.
    #[inline]
    #[allow(clippy::needless_range_loop)]
    fn cell_exit(&self, cr: &Ray, t: f32) -> (usize, f32) {
        let c = cr.at(t).floor();
        let ci = [
            (c.x as i32).clamp(0, self.dims[0] - 1),
            (c.y as i32).clamp(0, self.dims[1] - 1),
            (c.z as i32).clamp(0, self.dims[2] - 1),
        ];
        let mut t_exit = f32::INFINITY;
        for a in 0..3 {
            let d = cr.d[a];
            let bound = if d > 0.0 {
                if ci[a] == self.dims[a] - 1 {
                    continue;
                }
                (ci[a] + 1) as f32
            } else if d < 0.0 {
                if ci[a] == 0 {
                    continue;
                }
                ci[a] as f32
            } else {
                continue;
            };
            t_exit = t_exit.min((bound - cr.o[a]) / d);
        }
        let idx = ((ci[2] * self.dims[1] + ci[1]) * self.dims[0] + ci[0]) as usize;
        (idx, t_exit)
    }

    /// Lookup space → continuous cell coordinates.
    pub fn to_cell(&self) -> &Affine3A {
        &self.to_cell
    }

    /// The first `t' ≥ t` before `tend` where the cell-space ray `cr` enters a
    /// non-empty cell (∞ when none): density is exactly 0 on `[t, t')`.
    /// A 3D DDA over the cells (Amanatides & Woo 1987).
    #[allow(clippy::needless_range_loop)]
    pub fn next_nonempty(&self, cr: &Ray, t: f32, tend: f32) -> f32 {
        let c = cr.at(t).floor();
        let mut ci = [c.x as i32, c.y as i32, c.z as i32];
        let mut t_next = [f32::INFINITY; 3];
        let mut delta = [f32::INFINITY; 3];
        let mut stepv = [0i32; 3];
        for a in 0..3 {
            ci[a] = ci[a].clamp(0, self.dims[a] - 1);
            let d = cr.d[a];
            if d > 0.0 {
                stepv[a] = 1;
                delta[a] = 1.0 / d;
                if ci[a] < self.dims[a] - 1 {
                    t_next[a] = ((ci[a] + 1) as f32 - cr.o[a]) / d;
                }
            } else if d < 0.0 {
                stepv[a] = -1;
                delta[a] = -1.0 / d;
                if ci[a] > 0 {
                    t_next[a] = (ci[a] as f32 - cr.o[a]) / d;
                }
            }
        }
        let mut t_cur = t;
        loop {
            let idx = ((ci[2] * self.dims[1] + ci[1]) * self.dims[0] + ci[0]) as usize;
            if self.max[idx] != 0.0 {
                return t_cur;
            }
            let a = if t_next[0] <= t_next[1] && t_next[0] <= t_next[2] {
                0
            } else if t_next[1] <= t_next[2] {
                1
            } else {
                2
            };
            if t_next[a] >= tend {
                return f32::INFINITY;
            }
            t_cur = t_cur.max(t_next[a]);
            ci[a] += stepv[a];
            let border = if stepv[a] > 0 { self.dims[a] - 1 } else { 0 };
            t_next[a] = if ci[a] == border {
                f32::INFINITY
            } else {
                t_next[a] + delta[a]
            };
        }
    }

    /// The plain march's sum (see `march_plain`) with empty cells skipped.
    pub fn march(&self, region: &Region, r: &Ray, t0: f32, t1: f32, step: f32, offset: f32) -> f32 {
        if self.dims.iter().any(|d| *d <= 0) {
            return march_plain(region, r, t0, t1, step, offset);
        }
        let cr = r.transformed(&self.to_cell);
        let mut i = 0u32;
        let mut sum = 0.0;
        loop {
            let mut t = t0 + (offset + i as f32) * step;
            if t >= t1 {
                break;
            }
            let (cell, t_exit) = self.cell_exit(&cr, t);
            if self.max[cell] == 0.0 {
                // First lattice sample at or past the exit; always advance.
                let next = ((t_exit - t0) / step - offset).ceil();
                i = if next.is_finite() && next > (i + 1) as f32 {
                    next as u32
                } else {
                    i + 1
                };
                continue;
            }
            // Accumulate the same terms, in the same order, as march_plain.
            loop {
                sum += region.density.at_lookup(&region.extent, r.at(t));
                i += 1;
                t = t0 + (offset + i as f32) * step;
                if t >= t1 || t >= t_exit {
                    break;
                }
            }
        }
        sum * step
    }
}
