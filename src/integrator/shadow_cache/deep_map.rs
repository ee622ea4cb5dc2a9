//! A light-aligned deep shadow map (Lokovic & Veach 2000; the
//! transmittance volumes of Wrenninge 2012, ch. 10; docs/references.md):
//! per delta light, lines through the light over the occupied majorant
//! cells of every grid volume (parallel lines along a distant light, lines
//! radial from a point or spot light), each marched once from the light
//! side with τ stored at regular depths. Each sample extends the τ of the
//! one before it on its own line, so nothing is interpolated between
//! samples while building (no numerical diffusion, unlike propagation
//! through a world lattice); a lookup projects the point into the light's
//! frame and reads τ bilinearly across lines × linearly in depth.
//!
//! - *Lines.* Texels of a 2D grid in the light's frame: (p·u, p·v) for a
//!   distant light, the gnomonic projection (d·u / d·w, d·v / d·w) of
//!   d = p − light for a point light, w towards the cells' centre. A
//!   line holds samples only over the depths where it may cross an
//!   occupied cell (every cell's projected box, one texel wider), so memory
//!   follows the medium, not its box.
//! - *Spacing* (`map_search`). Lines `SPACINGS` voxels of the finest grid apart (at the
//!   farthest cell for a point light: nearer, closer), depth samples as far
//!   apart; the coarsest that meets the probe's `TOLERANCE` is kept.
//! - *What is stored* is the exact shadow ray's expectation, as the lattice
//!   stores it: τ by Simpson between samples, less the Jensen gap of the
//!   exact march's first sample (`propagate` module doc).
//! - *Built* in `map_march`, lazily: a line is cut into chunks of `CHUNK`
//!   depth samples, each marched on the first lookup that needs it (and
//!   the chunks before it on its line), so a render pays only for the
//!   lines and depths its shading points reach (a crop, a farm tile, the
//!   far side of a medium camera rays never see). *Deterministic*: a
//!   chunk's values depend only on its line and the chunks before it, not
//!   on which thread or pixel asked first (`OnceLock` per chunk).

use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};
use std::sync::{Arc, OnceLock};

use glam::Vec3A;

use crate::light::Light;
use crate::volume::Medium;
use crate::Rgb;

/// Floats stored per sample and channel: τ and σt (τ's derivative along
/// the line) in a chunk's march, its second differences across lines in
/// the chunk's differences.
pub(super) const VALUES: usize = 4;
/// Depth samples per chunk of a line.
pub(super) const CHUNK: usize = 16;
/// Depth samples' spacing at most, in voxels of the finest grid (at 2 the
/// Hermite interpolation's error is about the 0.15 % target on the
/// production asset).
pub(super) const DEPTH_VOXELS: f32 = 1.0;
/// Texels a map may have (its line index: 12 bytes each).
const MAX_TEXELS: usize = 1 << 22;
/// Texel updates a layout may make (each occupied cell's projected box).
const MAX_RASTER: u64 = 1 << 26;
/// Regions at most a map is tried over (every sample reads each).
pub const MAX_REGIONS: usize = 8;
/// Bytes a chunk costs besides its samples: its cell and the march's end
/// state.
const CHUNK_BYTES: usize = std::mem::size_of::<Chunk>() + 24;
/// A point light's lines must stay within this cosine of the map's axis.
const MIN_COS: f32 = 0.5;
/// The build's time per density lookup over an exact shadow ray's (the
/// map's lookups go through `Medium::sigma_t`; measured on the production
/// asset, benches/README.md#the-light-aligned-deep-shadow-map).
pub(super) const OVERHEAD: f64 = 1.5;

/// How a world point maps to (a, b, depth) in the light's frame.
#[derive(Clone, Copy, Debug)]
pub(super) enum Frame {
    /// Lines along `w`, a distant light's direction of travel.
    Parallel { u: Vec3A, v: Vec3A, w: Vec3A },
    /// Lines radial from `o` (the light), gnomonic around `w`.
    Radial {
        o: Vec3A,
        u: Vec3A,
        v: Vec3A,
        w: Vec3A,
    },
}

/// Two unit vectors completing unit `w` to an orthonormal frame.
fn basis(w: Vec3A) -> (Vec3A, Vec3A) {
    let a = if w.x.abs() < 0.9 { Vec3A::X } else { Vec3A::Y };
    let u = w.cross(a).normalize();
    (u, w.cross(u))
}

impl Frame {
    #[inline(always)]
    pub(super) fn coords(&self, p: Vec3A) -> Option<(f32, f32, f32)> {
        match *self {
            Frame::Parallel { u, v, w } => Some((p.dot(u), p.dot(v), p.dot(w))),
            Frame::Radial { o, u, v, w } => {
                let d = p - o;
                let z = d.dot(w);
                if !(z > 0.0) {
                    return None;
                }
                let inv = 1.0 / z;
                Some((d.dot(u) * inv, d.dot(v) * inv, d.length()))
            }
        }
    }

    /// Line (a, b) as (o, d): its point at depth t is o + t·d, d its unit
    /// direction away from the light.
    #[inline]
    pub(super) fn line(&self, a: f32, b: f32) -> (Vec3A, Vec3A) {
        match *self {
            Frame::Parallel { u, v, w } => (a * u + b * v, w),
            Frame::Radial { o, u, v, w } => (o, (a * u + b * v + w).normalize()),
        }
    }
}

/// A texel's line: samples at depths (m0 + k)·dt, k < len, from sample
/// `at`, in chunks from `c0`.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Line {
    pub(super) m0: i32,
    pub(super) len: u32,
    pub(super) at: u32,
    pub(super) c0: u32,
}

impl Line {
    /// Chunks of `CHUNK` samples (the last one shorter) its samples fill.
    pub(super) fn chunks(&self) -> usize {
        (self.len as usize).div_ceil(CHUNK)
    }

    /// Chunk `q`'s samples: `k0..=k1`.
    pub(super) fn span(&self, q: usize) -> (usize, usize) {
        (q * CHUNK, (q * CHUNK + CHUNK).min(self.len as usize) - 1)
    }
}

/// A texel: its line, and a bit per chunk (the first 64) whose second
/// differences are written (the lookup's test, in the line's cache line).
#[derive(Debug, Default)]
pub(super) struct Texel {
    pub(super) l: Line,
    pub(super) ready: AtomicU64,
}

/// A chunk's state. Its march writes τ less the Jensen gap and σt per
/// sample and channel into the map's values, then its second differences
/// across lines are written once the neighbour lines' marches reach its
/// depths (atomics, so that neighbours read the first two while the last
/// two are written); `OnceLock`s publish each.
#[derive(Debug, Default)]
pub(super) struct Chunk {
    pub(super) marched: OnceLock<()>,
    pub(super) diffs: OnceLock<()>,
}

/// A stored value.
#[inline(always)]
pub(super) fn val(v: &[AtomicU32], i: usize) -> f32 {
    f32::from_bits(v[i].load(Ordering::Relaxed))
}

/// `n` zeros (the pages no chunk fills are never touched).
fn zeros(n: usize) -> Box<[AtomicU32]> {
    let z = vec![0u32; n].into_boxed_slice();
    // SAFETY: AtomicU32 has the size, alignment and bit validity of u32.
    unsafe { std::mem::transmute::<Box<[u32]>, Box<[AtomicU32]>>(z) }
}

/// What a lazy map marches: the medium (its grids shared, not copied),
/// the light and the shadow step.
#[derive(Debug)]
pub(super) struct Source {
    pub(super) medium: Arc<Medium>,
    pub(super) light: Light,
    pub(super) step: crate::volume::Step,
}

/// One light's map.
#[derive(Debug)]
pub struct DeepMap {
    pub(super) frame: Frame,
    pub(super) a0: f32,
    pub(super) b0: f32,
    /// Line spacing in map units, and its inverse.
    pub(super) h: f32,
    pub(super) inv_h: f32,
    pub(super) nx: i32,
    pub(super) ny: i32,
    pub(super) dt: f32,
    pub(super) inv_dt: f32,
    pub(super) lines: Vec<Texel>,
    /// Per sample and channel `VALUES` floats (`Chunk`), per chunk its
    /// state and the march's state after its last sample (raw τ, then σt,
    /// per channel), filled on first use.
    pub(super) values: Box<[AtomicU32]>,
    pub(super) chunks: Vec<Chunk>,
    pub(super) ends: Box<[AtomicU32]>,
    pub(super) ch: usize,
    /// Samples over every line.
    pub(super) total: usize,
    /// Grids only: a line's τ is 0 before its samples and its last after
    /// them (no occupied cell there), so lookups there clamp.
    pub(super) clamp: bool,
    /// Until every chunk is filled, what they are marched from.
    pub(super) src: Option<Source>,
    /// Line spacing in voxels, and lines that hold samples.
    pub spacing: f32,
    pub used_lines: usize,
}

/// The occupied majorant cells in a light's frame: per cell, (a, b) and
/// depth ranges.
pub(super) struct Cells {
    frame: Frame,
    boxes: Vec<[f32; 6]>,
    /// The depth of the cells' centre (a point light's spacing is set there).
    mid: f32,
}

/// `light`'s frame over the occupied cells of `medium`'s grids, or `None`
/// (not a delta light, no occupied cell, a point light among or too close
/// to the cells).
pub(super) fn cells(medium: &Medium, light: &Light) -> Option<Cells> {
    let mut corners: Vec<[Vec3A; 8]> = Vec::new();
    for r in &medium.regions {
        let Some(m) = r.majorant.as_ref() else {
            continue;
        };
        let d = m.dims();
        let from = r.to_cell.inverse();
        for i in 0..d.iter().product::<i32>() as usize {
            if m.cell_max(i) == 0.0 {
                continue;
            }
            let c = super::cell_of(i, d);
            corners.push(std::array::from_fn(|n| {
                let q = Vec3A::new(
                    (c[0] + (n as i32 & 1)) as f32,
                    (c[1] + ((n as i32 >> 1) & 1)) as f32,
                    (c[2] + (n as i32 >> 2)) as f32,
                );
                from.transform_point3a(q)
            }));
        }
    }
    if corners.is_empty() {
        return None;
    }
    let frame = match *light {
        Light::Distant { direction, .. } => {
            let w = direction.normalize();
            let (u, v) = basis(w);
            Frame::Parallel { u, v, w }
        }
        Light::Point { position: o, .. } | Light::Spot { position: o, .. } => {
            let (lo, hi) = corners.iter().flatten().fold(
                (Vec3A::splat(f32::INFINITY), Vec3A::splat(f32::NEG_INFINITY)),
                |(a, b), p| (a.min(*p), b.max(*p)),
            );
            let w = (0.5 * (lo + hi) - o).normalize();
            if !w.is_finite() {
                return None;
            }
            // Every corner within the cone the gnomonic map stays sane in.
            let inside = corners
                .iter()
                .flatten()
                .all(|p| (*p - o).dot(w) >= MIN_COS * (*p - o).length());
            if !inside {
                return None;
            }
            let (u, v) = basis(w);
            Frame::Radial { o, u, v, w }
        }
        _ => return None,
    };
    let mut lo_t = f32::INFINITY;
    let mut far = 0.0f32;
    let boxes = corners
        .iter()
        .map(|cs| {
            let mut b = [
                f32::INFINITY,
                f32::NEG_INFINITY,
                f32::INFINITY,
                f32::NEG_INFINITY,
                0.0,
                0.0,
            ];
            let (mut t0, mut t1) = (f32::INFINITY, f32::NEG_INFINITY);
            for p in cs {
                let (a, bb, t) = frame.coords(*p).expect("corners inside the cone");
                b[0] = b[0].min(a);
                b[1] = b[1].max(a);
                b[2] = b[2].min(bb);
                b[3] = b[3].max(bb);
                t0 = t0.min(t);
                t1 = t1.max(t);
            }
            if let Frame::Radial { o, .. } = frame {
                // The nearest point of a cell need not be a corner: its
                // centre's distance less its circumradius.
                let c = cs.iter().fold(Vec3A::ZERO, |s, p| s + *p) / 8.0;
                let r = cs.iter().map(|p| (*p - c).length()).fold(0.0, f32::max);
                t0 = ((c - o).length() - r).max(0.0);
            }
            far = far.max(t1);
            lo_t = lo_t.min(t0);
            b[4] = t0;
            b[5] = t1;
            b
        })
        .collect();
    let mid = 0.5 * (lo_t + far);
    Some(Cells { frame, boxes, mid })
}

impl DeepMap {
    /// The map's lines at `h` world units apart (no samples yet), or `None`
    /// past `MAX_TEXELS` or, filled whole, `max_bytes`.
    pub(super) fn layout(
        cells: &Cells,
        h: f32,
        dt: f32,
        ch: usize,
        max_bytes: usize,
    ) -> Option<DeepMap> {
        let hm = match cells.frame {
            Frame::Parallel { .. } => h,
            Frame::Radial { .. } => h / cells.mid,
        };
        let (mut lo, mut hi) = ([f32::INFINITY; 2], [f32::NEG_INFINITY; 2]);
        for b in &cells.boxes {
            lo = [lo[0].min(b[0]), lo[1].min(b[2])];
            hi = [hi[0].max(b[1]), hi[1].max(b[3])];
        }
        let (a0, b0) = (lo[0] - hm, lo[1] - hm);
        let nx = ((hi[0] - a0) / hm).ceil() as i64 + 2;
        let ny = ((hi[1] - b0) / hm).ceil() as i64 + 2;
        if nx.checked_mul(ny).is_none_or(|n| n > MAX_TEXELS as i64) || !(hm > 0.0) {
            return None;
        }
        let (nx, ny) = (nx as i32, ny as i32);
        let inv_h = 1.0 / hm;
        let boxes_of = |b: &[f32; 6]| {
            let i0 = ((b[0] - a0) * inv_h).floor() as i32;
            let i1 = (((b[1] - a0) * inv_h).floor() as i32 + 1).min(nx - 1);
            let j0 = ((b[2] - b0) * inv_h).floor() as i32;
            let j1 = (((b[3] - b0) * inv_h).floor() as i32 + 1).min(ny - 1);
            (i0.max(0), i1, j0.max(0), j1)
        };
        // A layout whose cells cover too many texels is not made (its cost
        // is bounded before any is spent).
        let work: u64 = cells
            .boxes
            .iter()
            .map(|b| {
                let (i0, i1, j0, j1) = boxes_of(b);
                ((i1 - i0 + 1).max(0) as u64) * ((j1 - j0 + 1).max(0) as u64)
            })
            .sum();
        if work > MAX_RASTER {
            return None;
        }
        // Per texel, the depths its line may meet an occupied cell at.
        let mut range = vec![(f32::INFINITY, f32::NEG_INFINITY); (nx * ny) as usize];
        for b in &cells.boxes {
            let (i0, i1, j0, j1) = boxes_of(b);
            for j in j0..=j1 {
                for i in i0..=i1 {
                    let r = &mut range[(j * nx + i) as usize];
                    *r = (r.0.min(b[4]), r.1.max(b[5]));
                }
            }
        }
        let mut lines: Vec<Texel> = (0..range.len()).map(|_| Texel::default()).collect();
        let (mut c0, mut at, mut bytes) = (0usize, 0usize, 0usize);
        let mut used = 0;
        for (line, &(t0, t1)) in lines.iter_mut().zip(&range) {
            if t0 > t1 {
                continue;
            }
            let mut m0 = (t0 / dt).floor() as i32 - 1;
            if let Frame::Radial { .. } = cells.frame {
                // Not behind the light.
                m0 = m0.max(0);
            }
            let m1 = (t1 / dt).ceil() as i32 + 1;
            let len = (m1 - m0 + 1) as usize;
            let line = &mut line.l;
            *line = Line {
                m0,
                len: len as u32,
                at: at as u32,
                c0: c0 as u32,
            };
            let n = line.chunks();
            c0 += n;
            at += len;
            bytes += len * ch * VALUES * 4 + n * CHUNK_BYTES;
            used += 1;
            if bytes > max_bytes || at.max(c0) > u32::MAX as usize {
                return None;
            }
        }
        Some(DeepMap {
            frame: cells.frame,
            a0,
            b0,
            h: hm,
            inv_h,
            nx,
            ny,
            dt,
            inv_dt: 1.0 / dt,
            lines,
            values: zeros(at * ch * VALUES),
            chunks: (0..c0).map(|_| Chunk::default()).collect(),
            ends: zeros(c0 * 2 * ch),
            ch,
            total: at,
            clamp: false,
            src: None,
            spacing: 0.0,
            used_lines: used,
        })
    }

    /// Samples over every line.
    pub fn samples(&self) -> usize {
        self.total
    }

    /// Bytes held the whole map filled (what the memory cap weighs).
    pub fn bound_bytes(&self) -> usize {
        self.values.len() * 4 + self.ends.len() * 4 + self.tables()
    }

    /// Bytes held now (the chunks filled so far; pages no chunk touched
    /// are never mapped).
    pub fn memory_bytes(&self) -> usize {
        self.filled().1 * self.ch * VALUES * 4 + self.ends.len() * 4 + self.tables()
    }

    /// The line index and the chunks' cells.
    fn tables(&self) -> usize {
        self.lines.len() * std::mem::size_of::<Texel>()
            + self.chunks.len() * std::mem::size_of::<Chunk>()
    }

    /// What the lookups so far filled: (lines, samples) marched.
    pub fn filled(&self) -> (usize, usize) {
        let (mut lines, mut samples) = (0, 0);
        for l in self.lines.iter().map(|t| &t.l).filter(|l| l.len > 0) {
            let c0 = l.c0 as usize;
            let n = (0..l.chunks())
                .take_while(|&q| self.chunks[c0 + q].marched.get().is_some())
                .count();
            if n > 0 {
                lines += 1;
                samples += l.span(n - 1).1 + 1;
            }
        }
        (lines, samples)
    }

    /// τ towards the map's light at world point `p`, or `None` where no
    /// line holds it.
    #[inline]
    pub fn tau(&self, p: Vec3A) -> Option<Rgb> {
        // One instance per channel count: fixed-size loops and reads.
        if self.ch == 1 {
            self.tau_in::<1>(p).map(|[t]| Rgb::splat(t))
        } else {
            self.tau_in::<3>(p).map(Rgb::from_array)
        }
    }

    /// `tau` with `CH` (the map's `ch`) channels.
    #[inline(always)]
    fn tau_in<const CH: usize>(&self, p: Vec3A) -> Option<[f32; CH]> {
        let (a, b, t) = self.frame.coords(p)?;
        let fa = (a - self.a0) * self.inv_h;
        let fb = (b - self.b0) * self.inv_h;
        if !(fa >= 0.0 && fb >= 0.0 && fa < (self.nx - 1) as f32 && fb < (self.ny - 1) as f32) {
            return None;
        }
        let (i, j) = (fa as i32, fb as i32);
        let (wa, wb) = (fa - i as f32, fb - j as f32);
        let ft = t * self.inv_dt;
        let mf = ft.floor();
        let wt = ft - mf;
        let m = mf as i32;
        // Bilinear across lines less the curvature term, exact for
        // quadratics (the lattice's, `shadow_cache` module doc).
        let (ca, cb) = (0.5 * wa * (1.0 - wa), 0.5 * wb * (1.0 - wb));
        // Cubic Hermite in depth from τ and its derivative σt at both ends
        // (linear in depth rounds τ off by dt²·σt'/8).
        let (w2, w3) = (wt * wt, wt * wt * wt);
        let h01 = 3.0 * w2 - 2.0 * w3;
        let h10 = (w3 - 2.0 * w2 + wt) * self.dt;
        let h11 = (w3 - w2) * self.dt;
        let mut out = [0.0f32; CH];
        let (row, nx) = ((j * self.nx + i) as usize, self.nx as usize);
        // The four texels around (a, b) with their bilinear weights: two
        // rows' pairs, one bounds check each.
        let (lo, hi) = (
            &self.lines[row..row + 2],
            &self.lines[row + nx..row + nx + 2],
        );
        let (ua, ub) = (1.0 - wa, 1.0 - wb);
        let around = [
            (row, &lo[0], ua * ub),
            (row + 1, &lo[1], wa * ub),
            (row + nx, &hi[0], ua * wb),
            (row + nx + 1, &hi[1], wa * wb),
        ];
        for (at, texel, w) in around {
            let l = texel.l;
            let k = m - l.m0;
            if k < 0 || k + 1 >= l.len as i32 {
                if !self.clamp {
                    return None;
                }
                // Past the line's samples: τ = 0 before, its last after.
                if l.len > 0 && k >= 0 {
                    for (c, o) in out.iter_mut().enumerate() {
                        *o += w * self.plain(at, l, l.len as usize - 1, c).0;
                    }
                }
                continue;
            }
            let k = k as usize;
            let q = k / CHUNK;
            // Both samples' chunks written: one bit test, else `ready`.
            let next = (k + 1) / CHUNK != q;
            let both = (1u64 << q.min(62)) | ((next as u64) << (q + 1).min(63));
            if q >= 63 || texel.ready.load(Ordering::Acquire) & both != both {
                self.ready(at, l, q);
                if next {
                    self.ready(at, l, q + 1);
                }
            }
            let s = (l.at as usize + k) * CH * VALUES;
            let v = &self.values[s..s + 2 * CH * VALUES];
            for (c, o) in out.iter_mut().enumerate() {
                let four = |i: usize| -> [f32; VALUES] {
                    std::array::from_fn(|n| f32::from_bits(v[i + n].load(Ordering::Relaxed)))
                };
                let (v0, v1) = (four(c * VALUES), four((CH + c) * VALUES));
                let dv = |x: usize| v0[x] + wt * (v1[x] - v0[x]);
                let t = v0[0] + h01 * (v1[0] - v0[0]) + h10 * v0[1] + h11 * v1[1];
                *o += w * (t - ca * dv(2) - cb * dv(3));
            }
        }
        Some(out)
    }
}
