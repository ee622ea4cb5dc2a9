//! Coarse max-density grid for empty-space skipping.
//!
//! Each cell stores the largest voxel value that any trilinear lookup inside
//! the cell (padded by a voxel, so rounding at cell faces cannot matter) can
//! touch. Marching jumps over cells whose maximum is 0 while keeping pbrt's
//! sample lattice `t0 + (offset + i)·step`, so the sum — and the image — is
//! bit-identical to the plain march; only the zero terms are not computed.

use std::sync::Arc;

use glam::{Affine3A, Vec3, Vec3A};

use crate::math::{Bounds3, Ray};
use crate::volume::{DenseGrid, Density, PreparedRegion, Region, SparseGrid};

/// Voxels per cell edge at the finest; coarsened for huge index boxes.
const CELL: i32 = 8;
/// Cap on the number of cells (memory stays a small fraction of the grid).
const MAX_CELLS: usize = 1 << 21;

/// An inclusive voxel range (lo, hi).
type Span = ([i32; 3], [i32; 3]);

fn to_f(v: [i32; 3]) -> Vec3A {
    Vec3A::new(v[0] as f32, v[1] as f32, v[2] as f32)
}

fn to_i(v: Vec3A) -> [i32; 3] {
    [v.x as i32, v.y as i32, v.z as i32]
}

/// The majorant grids prepared so far, by the sparse voxels and dilation
/// they were built from: a majorant depends on nothing else (it lives in
/// index space), so instances of one grid share one.
#[derive(Default)]
pub struct Majorants {
    built: Vec<(SparseGrid, [u32; 3], Arc<MajorantGrid>)>,
}

impl Majorants {
    /// The majorant grid of `density` dilated by `dilation` lookup-space
    /// units per axis (`MajorantGrid::dilate`; 0: none); `None` for closed forms.
    pub fn of(&mut self, density: &Density, dilation: Vec3A) -> Option<Arc<MajorantGrid>> {
        let build = || {
            MajorantGrid::of(density).map(|mut m| {
                if dilation.max_element() > 0.0 {
                    m.dilate(dilation);
                }
                Arc::new(m)
            })
        };
        let Density::Sparse(g) = density else {
            return build();
        };
        let key = dilation.to_array().map(f32::to_bits);
        let known = self
            .built
            .iter()
            .find(|(h, d, _)| *d == key && h.shares_voxels(g));
        if let Some((_, _, m)) = known {
            return Some(m.clone());
        }
        let m = build()?;
        self.built.push((g.clone(), key, m.clone()));
        Some(m)
    }
}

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
        Self::of(&region.density)
    }

    /// The majorant grid of any grid field (an emission or intensity grid
    /// too); `None` for closed forms.
    pub fn of(density: &Density) -> Option<MajorantGrid> {
        match density {
            Density::Dense(g) => Some(Self::dense(g)),
            _ => Self::over(density, |_, _, pad| pad),
        }
    }

    /// The majorant grid of a grid `density` whose lookups move (velocity
    /// blur): `reach(b)` bounds, per lookup axis, how far a lookup at a
    /// point of the lookup-space box `b` is carried, and each cell takes
    /// the largest voxel any lookup from it can touch, so a cell widens by
    /// the flow near it only, and by voxels, not whole cells. `limit` is
    /// the lookup box rays are clipped to (border cells reach out to it,
    /// as the DDA clamps points beyond them into them).
    pub fn moving(
        density: &Density,
        limit: &Bounds3,
        reach: impl Fn(&Bounds3) -> Vec3A,
    ) -> Option<MajorantGrid> {
        Self::over(density, |c, dims, (lo, hi)| {
            // The cell's lookup box: its voxels, out to `limit` at borders.
            let mut b = Bounds3::new(to_f(lo) + Vec3A::ONE, to_f(hi) - Vec3A::ONE);
            for a in 0..3 {
                if c[a] == 0 {
                    b.min[a] = b.min[a].min(limit.min[a]);
                }
                if c[a] == dims[a] - 1 {
                    b.max[a] = b.max[a].max(limit.max[a]);
                }
            }
            let d = reach(&b);
            let lim = Vec3A::splat(1.0e9);
            // Lookups within `d` of the box, each blending floor(p) and
            // floor(p) + 1, padded by a voxel as still cells are.
            let lo = (b.min - d).clamp(-lim, lim).floor() - Vec3A::ONE;
            let hi = (b.max + d).clamp(-lim, lim).floor() + Vec3A::ONE;
            (to_i(lo), to_i(hi))
        })
    }

    /// The grid of `density`'s cells, cell `c` (of `dims`) holding
    /// `max_in` over the voxel range `range(c, dims, padded)` makes of its
    /// padded voxel range.
    fn over(
        density: &Density,
        range: impl Fn([i32; 3], [i32; 3], Span) -> Span,
    ) -> Option<MajorantGrid> {
        match density {
            Density::Dense(g) => {
                let n = [g.nx as i32, g.ny as i32, g.nz as i32];
                Some(Self::from_fn([0; 3], n, range, |lo, hi| g.max_in(lo, hi)))
            }
            Density::Sparse(g) => {
                // No active voxels (an empty frame): one empty cell, whose
                // border reaches everywhere, so every ray skips the region.
                let (lo, hi) = g.index_bbox().unwrap_or(([0; 3], [0; 3]));
                let n = [hi[0] - lo[0] + 1, hi[1] - lo[1] + 1, hi[2] - lo[2] + 1];
                Some(Self::from_fn(lo, n, range, |a, b| g.max_in(a, b)))
            }
            Density::Constant | Density::Exponential(_) => None,
        }
    }

    /// Cells over voxels `origin .. origin + n`, each holding `max_in`
    /// over `range` of its padded voxel range.
    fn from_fn(
        origin: [i32; 3],
        n: [i32; 3],
        range: impl Fn([i32; 3], [i32; 3], Span) -> Span,
        max_in: impl Fn([i32; 3], [i32; 3]) -> f32,
    ) -> Self {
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
                    let (lo, hi) = range(c, dims, (lo, hi));
                    max.push(max_in(lo, hi));
                }
            }
        }
        MajorantGrid {
            to_cell: Self::cell_map(origin, cell),
            dims,
            max,
        }
    }

    /// Lookup space → cell coordinates of cells of `cell` voxels from `origin`.
    fn cell_map(origin: [i32; 3], cell: i32) -> Affine3A {
        let o = Vec3::new(origin[0] as f32, origin[1] as f32, origin[2] as f32);
        Affine3A::from_scale(Vec3::splat(1.0 / cell as f32)) * Affine3A::from_translation(-o)
    }

    /// `of` for a still dense grid: the same padded voxel ranges and the
    /// same maxima, bit for bit (a max does not depend on the order), in
    /// three separable passes (a row's cells along x, then y, then z), so
    /// each voxel is read about once instead of (10/8)³ times in
    /// `DenseGrid::max_in`'s boxes.
    pub fn dense(g: &DenseGrid) -> MajorantGrid {
        let n = [g.nx, g.ny, g.nz];
        let mut cell = CELL as usize;
        let count = |c: usize| -> [usize; 3] { n.map(|v| v.div_ceil(c)) };
        while count(cell).iter().product::<usize>() > MAX_CELLS {
            cell *= 2;
        }
        let d = count(cell);
        // Cell c's padded voxel range along an axis of n voxels, clamped.
        let span = |c: usize, n: usize| {
            (
                (c * cell).saturating_sub(1),
                ((c + 1) * cell + 1).min(n - 1),
            )
        };
        let fold = |k: std::ops::RangeInclusive<usize>, at: &dyn Fn(usize) -> f32| {
            k.fold(0.0f32, |m, i| m.max(at(i)))
        };
        // Along x: the max per (z, y, cell x).
        let mut ax = Vec::with_capacity(n[2] * n[1] * d[0]);
        for row in g.data.chunks_exact(n[0]) {
            for cx in 0..d[0] {
                let (lo, hi) = span(cx, n[0]);
                ax.push(row[lo..=hi].iter().fold(0.0f32, |m, &v| m.max(v)));
            }
        }
        // Along y, then z.
        let mut ay = Vec::with_capacity(n[2] * d[1] * d[0]);
        for z in 0..n[2] {
            for cy in 0..d[1] {
                let (lo, hi) = span(cy, n[1]);
                for cx in 0..d[0] {
                    ay.push(fold(lo..=hi, &|y| ax[(z * n[1] + y) * d[0] + cx]));
                }
            }
        }
        let mut max = Vec::with_capacity(d.iter().product());
        for cz in 0..d[2] {
            let (lo, hi) = span(cz, n[2]);
            for cy in 0..d[1] {
                for cx in 0..d[0] {
                    max.push(fold(lo..=hi, &|z| ay[(z * d[1] + cy) * d[0] + cx]));
                }
            }
        }
        MajorantGrid {
            to_cell: Self::cell_map([0; 3], cell as i32),
            dims: d.map(|v| v as i32),
            max,
        }
    }

    /// Fraction of cells that are empty (for `murk info` and benchmarks).
    pub fn empty_fraction(&self) -> f32 {
        self.max.iter().filter(|v| **v == 0.0).count() as f32 / self.max.len().max(1) as f32
    }

    /// Cells along each axis (x fastest in a cell index).
    pub fn dims(&self) -> [i32; 3] {
        self.dims
    }

    /// The largest density in cell `index` (a `Dda::index`).
    #[inline]
    pub fn cell_max(&self, index: usize) -> f32 {
        self.max[index]
    }

    /// Lookup space → continuous cell coordinates.
    pub fn to_cell(&self) -> &Affine3A {
        &self.to_cell
    }

    /// The first `t' ≥ t` before `tend` where the cell-space ray `cr` enters a
    /// non-empty cell (∞ when none): density is exactly 0 on `[t, t')`.
    pub fn next_nonempty(&self, cr: &Ray, t: f32, tend: f32) -> f32 {
        self.scan(&mut Dda::new(self, cr, t), t, tend)
    }

    /// `next_nonempty` continuing a DDA left by an earlier call on the same
    /// ray at a smaller `t` (or just made at `t`): a march's repeated queries
    /// walk each cell once instead of restarting from the ray's start cell.
    /// The padded majorant makes the ulp-level differences of accumulated
    /// cell exits harmless: density is exactly 0 a voxel beyond any cell.
    #[inline]
    pub fn next_nonempty_from(&self, dda: &mut Dda, t: f32, tend: f32) -> f32 {
        while dda.exit() <= t {
            if !dda.advance(self) {
                break;
            }
        }
        self.scan(dda, t, tend)
    }

    /// From the DDA's cell on: `t` if it is non-empty, else where the first
    /// non-empty cell before `tend` starts (∞ when none).
    #[inline]
    fn scan(&self, dda: &mut Dda, t: f32, tend: f32) -> f32 {
        let mut t_cur = t;
        loop {
            if self.max[dda.index()] != 0.0 {
                return t_cur;
            }
            let exit = dda.exit();
            if exit >= tend {
                return f32::INFINITY;
            }
            t_cur = t_cur.max(exit);
            if !dda.advance(self) {
                return f32::INFINITY;
            }
        }
    }

    /// The plain march's sum (see `march_plain`) with empty cells skipped:
    /// the same terms in the same order, so the same bits.
    pub fn march(
        &self,
        region: &PreparedRegion,
        r: &Ray,
        t0: f32,
        t1: f32,
        step: f32,
        offset: f32,
    ) -> f32 {
        let (density, extent) = (&region.region.density, &region.lookup_extent);
        self.march_by(r, t0, t1, step, offset, |t| {
            density.at_lookup(extent, r.at(t))
        })
    }

    /// `march` with the density at `t` given by `density` (an advected
    /// lookup), cells walked along the lookup-space ray `r`.
    #[inline]
    pub fn march_by(
        &self,
        r: &Ray,
        t0: f32,
        t1: f32,
        step: f32,
        offset: f32,
        mut density: impl DensityAlong,
    ) -> f32 {
        let cr = r.transformed(&self.to_cell);
        let inv_step = 1.0 / step;
        let mut i = 0u32;
        let mut sum = 0.0;
        let mut t = t0 + offset * step;
        let mut dda = Dda::new(self, &cr, t);
        while t < t1 {
            // Cells the lattice jumps over hold no sample.
            while dda.exit() <= t {
                dda.advance(self);
            }
            let t_exit = dda.exit();
            if self.max[dda.index()] == 0.0 {
                // First lattice sample at or past the exit; always advance.
                let next = ((t_exit - t0) * inv_step - offset).ceil();
                i = if next.is_finite() && next > (i + 1) as f32 {
                    next as u32
                } else {
                    i + 1
                };
            } else {
                loop {
                    sum += density.at(t);
                    i += 1;
                    t = t0 + (offset + i as f32) * step;
                    if t >= t1 || t >= t_exit {
                        break;
                    }
                }
            }
            t = t0 + (offset + i as f32) * step;
        }
        sum * step
    }

    /// Every cell takes the largest value of the cells within `dist`
    /// (lookup-space units per axis) of it, so the grid bounds lookups
    /// moved up to `dist` from their point (velocity blur). Separable: a
    /// box of cells along x, then y, then z.
    pub fn dilate(&mut self, dist: Vec3A) {
        let m = &self.to_cell.matrix3;
        // Cells per lookup unit along each axis (the map is a scaling).
        let per = Vec3A::new(m.x_axis.x, m.y_axis.y, m.z_axis.z);
        // The padding of one voxel already covers sub-voxel moves.
        let r = (dist * per)
            .ceil()
            .min(Vec3A::splat(i32::MAX as f32 / 4.0))
            .to_array()
            .map(|r| r as i32);
        if r.iter().all(|&r| r <= 0) {
            return;
        }
        let d = self.dims;
        let stride = [1usize, d[0] as usize, (d[0] * d[1]) as usize];
        for a in (0..3).filter(|&a| r[a] > 0) {
            let src = self.max.clone();
            for (i, v) in self.max.iter_mut().enumerate() {
                let c = (i / stride[a]) as i32 % d[a];
                let lo = (c - r[a]).max(0);
                let hi = (c + r[a]).min(d[a] - 1);
                let base = i - c as usize * stride[a];
                let mut m = 0.0f32;
                for k in lo..=hi {
                    m = m.max(src[base + k as usize * stride[a]]);
                }
                *v = m;
            }
        }
    }
}

/// A march's density at the ray's `t`: a closure, or a type whose
/// `#[inline(always)]` method the march inlines (LLVM called a large
/// closure out of line, once per sample).
pub trait DensityAlong {
    fn at(&mut self, t: f32) -> f32;
}

impl<F: FnMut(f32) -> f32> DensityAlong for F {
    #[inline(always)]
    fn at(&mut self, t: f32) -> f32 {
        self(t)
    }
}

/// `march_plain`'s sum with the density at `t` given by `density`.
#[inline]
pub fn march_samples(
    t0: f32,
    t1: f32,
    step: f32,
    offset: f32,
    mut density: impl DensityAlong,
) -> f32 {
    let mut sum = 0.0;
    let mut i = 0u32;
    loop {
        let t = t0 + (offset + i as f32) * step;
        if t >= t1 {
            break;
        }
        sum += density.at(t);
        i += 1;
    }
    sum * step
}

/// A 3D DDA over the majorant cells (Amanatides & Woo 1987). Border cells
/// extend to infinity, as lookups outside the grid clamp into them.
/// Public for the volpath trackers, which walk the same cells. The axis
/// of the next exit and the linear cell index are kept as it moves (both
/// were recomputed at every `exit` and `index`, several times a cell).
#[derive(Clone, Copy, Debug)]
pub struct Dda {
    ci: [i32; 3],
    t_next: [f32; 3],
    delta: [f32; 3],
    stepv: [i32; 3],
    /// The axis whose `t_next` is the smallest (the first on ties).
    axis: u8,
    /// `index`'s value for `ci`, and what a step along each axis adds.
    at: i32,
    stride: [i32; 3],
}

impl Dda {
    /// The DDA of the cell-space ray `cr` from `t`.
    #[inline]
    #[allow(clippy::needless_range_loop)]
    pub fn new(g: &MajorantGrid, cr: &Ray, t: f32) -> Dda {
        let c = cr.at(t).floor();
        let mut dda = Dda {
            ci: [c.x as i32, c.y as i32, c.z as i32],
            t_next: [f32::INFINITY; 3],
            delta: [f32::INFINITY; 3],
            stepv: [0; 3],
            axis: 0,
            at: 0,
            stride: [1, g.dims[0], g.dims[0] * g.dims[1]],
        };
        for a in 0..3 {
            let ci = dda.ci[a].clamp(0, g.dims[a] - 1);
            dda.ci[a] = ci;
            let d = cr.d[a];
            if d > 0.0 {
                dda.stepv[a] = 1;
                dda.delta[a] = 1.0 / d;
                if ci < g.dims[a] - 1 {
                    dda.t_next[a] = ((ci + 1) as f32 - cr.o[a]) / d;
                }
            } else if d < 0.0 {
                dda.stepv[a] = -1;
                dda.delta[a] = -1.0 / d;
                if ci > 0 {
                    dda.t_next[a] = (ci as f32 - cr.o[a]) / d;
                }
            }
        }
        dda.at = (dda.ci[2] * g.dims[1] + dda.ci[1]) * g.dims[0] + dda.ci[0];
        dda.axis = dda.first_exit();
        dda
    }

    /// The current cell's index in its grid's cells.
    #[inline]
    pub fn index(&self) -> usize {
        self.at as usize
    }

    #[inline]
    fn first_exit(&self) -> u8 {
        let t = &self.t_next;
        if t[0] <= t[1] && t[0] <= t[2] {
            0
        } else if t[1] <= t[2] {
            1
        } else {
            2
        }
    }

    /// Where the ray leaves the current cell.
    #[inline]
    pub fn exit(&self) -> f32 {
        self.t_next[self.axis as usize]
    }

    /// Step into the next cell along the ray; false (and no move) past the
    /// last one.
    #[inline]
    pub fn advance(&mut self, g: &MajorantGrid) -> bool {
        let a = self.axis as usize;
        if self.t_next[a] == f32::INFINITY {
            return false;
        }
        self.ci[a] += self.stepv[a];
        self.at += self.stepv[a] * self.stride[a];
        let border = if self.stepv[a] > 0 { g.dims[a] - 1 } else { 0 };
        self.t_next[a] = if self.ci[a] == border {
            f32::INFINITY
        } else {
            self.t_next[a] + self.delta[a]
        };
        self.axis = self.first_exit();
        true
    }
}
