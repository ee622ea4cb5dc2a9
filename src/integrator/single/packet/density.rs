//! The packet's density lookups: `Density::at_lookup` in every lane, of a
//! sparse grid read from a window of 2×2×2 bricks copied into one array
//! (`Sparse`), or of a dense grid read by strides (`Dense`).

use wide::bytemuck::cast;
use wide::{f32x8, i32x8};

use super::lanes::{lanes, V3, Z};
use crate::math::Bounds3;
use crate::volume::sparse::{BrickRef, Corners, SparseGrid};
use crate::volume::DenseGrid;

/// A grid's density in the packet's lanes (`Density::at_lookup` of the
/// grid kind), one implementation per kind so the march stays monomorphic.
pub(super) trait Lookups {
    /// The `dense` lanes' density at lookup-space `p` (0 in the others).
    fn at(&mut self, extent: &Bounds3, p: &V3, dense: f32x8) -> f32x8;
}

/// A sparse grid through a `Window` (the caller's, reset per packet).
pub(super) struct Sparse<'a, 'w> {
    pub(super) grid: &'a SparseGrid,
    pub(super) win: &'w mut Window,
}

impl Lookups for Sparse<'_, '_> {
    #[inline(always)]
    fn at(&mut self, extent: &Bounds3, p: &V3, dense: f32x8) -> f32x8 {
        density(extent, self.grid, self.win, p, dense)
    }
}

/// A dense grid (`DenseGrid::density_voxel`): its voxels are one array
/// already, so each lane reads its corners by strides, as the scalar
/// lookup does (no window to fill).
pub(super) struct Dense<'a> {
    g: &'a DenseGrid,
    /// The voxel box's upper face per axis, n − 0.5.
    hi: [f32x8; 3],
    /// n − 1 per axis: lanes below it on every axis are interior.
    last: [i32x8; 3],
}

impl<'a> Dense<'a> {
    pub(super) fn new(g: &'a DenseGrid) -> Dense<'a> {
        let n = [g.nx, g.ny, g.nz];
        // `density_voxel`'s bound, summed as it sums it (Vec3A − 0.5).
        Dense {
            g,
            hi: n.map(|n| f32x8::splat(n as f32 - 0.5)),
            last: n.map(|n| i32x8::splat(n as i32 - 1)),
        }
    }
}

impl Lookups for Dense<'_> {
    /// `density_voxel` in every lane: 0 outside [−0.5, n − 0.5], else
    /// `DenseGrid::lookup`'s corners (by strides inside, clamped at the
    /// border) and lerps.
    #[inline(always)]
    fn at(&mut self, _: &Bounds3, p: &V3, dense: f32x8) -> f32x8 {
        let lo = f32x8::splat(-0.5);
        let within = |v: f32x8, hi: f32x8| !v.simd_lt(lo) & !v.simd_gt(hi);
        let ok =
            dense & within(p.x, self.hi[0]) & within(p.y, self.hi[1]) & within(p.z, self.hi[2]);
        let zero = f32x8::ZERO;
        if ok.none() {
            return zero;
        }
        let (w, i) = cell(p, ok);
        let mut inner = ok;
        for (ia, last) in i.iter().zip(&self.last) {
            let inside = !ia.simd_lt(i32x8::ZERO) & ia.simd_lt(*last);
            inner &= cast::<i32x8, f32x8>(inside);
        }
        let (ix, iy, iz) = (i[0].to_array(), i[1].to_array(), i[2].to_array());
        let g = self.g;
        let (sy, sz) = (g.nx, g.nx * g.ny);
        let mut c = [Z; 8];
        for l in lanes(inner) {
            let b = (iz[l] as usize * g.ny + iy[l] as usize) * g.nx + ix[l] as usize;
            let v = &g.data[b..b + sz + sy + 2];
            for (k, off) in [0, 1, sy, sy + 1, sz, sz + 1, sz + sy, sz + sy + 1]
                .into_iter()
                .enumerate()
            {
                c[k][l] = v[off];
            }
        }
        for l in lanes(ok & !inner) {
            let (x, y, z) = (ix[l], iy[l], iz[l]);
            for (k, cn) in c.iter_mut().enumerate() {
                let (dx, dy, dz) = ((k & 1) as i32, (k >> 1 & 1) as i32, (k >> 2) as i32);
                cn[l] = self.g.d(x + dx, y + dy, z + dz);
            }
        }
        let c = [
            f32x8::from_array(c[0]),
            f32x8::from_array(c[1]),
            f32x8::from_array(c[2]),
            f32x8::from_array(c[3]),
            f32x8::from_array(c[4]),
            f32x8::from_array(c[5]),
            f32x8::from_array(c[6]),
            f32x8::from_array(c[7]),
        ];
        ok.select(trilinear(&c, &w), zero)
    }
}

/// Voxels per window edge (two bricks), and the strides of y and x.
const EDGE: i32 = 16;
const Y_STRIDE: usize = EDGE as usize;
const X_STRIDE: usize = (EDGE * EDGE) as usize;
const WINDOW_VOXELS: usize = EDGE as usize * X_STRIDE;
/// Window offsets of a voxel's eight corners, in `corners_index`'s order
/// (corner n is +(n & 1, n >> 1 & 1, n >> 2)).
const CORNERS: [usize; 8] = {
    let (x, y) = (X_STRIDE, Y_STRIDE);
    [0, x, y, x + y, 1, x + 1, y + 1, x + y + 1]
};
/// The window's reach from a lane's index: the far corner and one.
const REACH: usize = CORNERS[7] + 1;

/// 2×2×2 bricks of the grid around the packet, copied into one array (x
/// slowest, as in a leaf), so that every lane reads its eight corners at
/// fixed offsets from one index whichever bricks they fall in. A pixel's
/// rays are within a voxel of each other: they straddle a brick face
/// together, a third of the time, and without the window each such lane
/// looks its bricks up alone. A brick is copied in when a lane first needs
/// it; when the window moves, the bricks it keeps move within it (L1)
/// rather than being read from the grid again.
pub(super) struct Window {
    /// Voxel index of the window's low corner (a multiple of 8 per axis),
    /// `None` before the first lookup.
    lo: Option<[i32; 3]>,
    /// Bit n: slot n (brick +(n & 1, n >> 1 & 1, n >> 2)) holds its brick.
    filled: u8,
    /// Whether the rays go up each axis: a window is placed with the
    /// packet at its entry side, so it moves as seldom as it can.
    up: [bool; 3],
    v: [f32; WINDOW_VOXELS],
}

/// Offset in the window of slot `n`'s first voxel.
const fn slot_base(n: usize) -> usize {
    (n & 1) * 8 * X_STRIDE + (n >> 1 & 1) * 8 * Y_STRIDE + (n >> 2) * 8
}

/// The window offset of row `r` (x = r / 8, y = r % 8) in a slot.
const fn row(r: usize) -> usize {
    (r / 8) * X_STRIDE + (r % 8) * Y_STRIDE
}

impl Window {
    /// An empty window for rays with lookup-space direction `d`.
    pub(super) fn new(d: glam::Vec3A) -> Window {
        Window {
            lo: None,
            filled: 0,
            up: [d.x >= 0.0, d.y >= 0.0, d.z >= 0.0],
            v: [0.0; WINDOW_VOXELS],
        }
    }

    /// The window emptied for rays with direction `d`, its voxels left as
    /// they are: only filled slots are read (a lane outside them reads a
    /// value `density` selects away), so no 16 KB clear per packet.
    pub(super) fn reset(&mut self, d: glam::Vec3A) {
        self.lo = None;
        self.filled = 0;
        self.up = [d.x >= 0.0, d.y >= 0.0, d.z >= 0.0];
    }

    /// The lanes among `ok` whose corners (`i` to `i + 1`) it holds, the
    /// slots they read and their offsets in `v` (0 in the other lanes).
    #[inline(always)]
    fn holds(&self, i: &[i32x8; 3], ok: f32x8) -> (f32x8, u8, i32x8) {
        let Some(lo) = self.lo else {
            return (f32x8::ZERO, 0, i32x8::ZERO);
        };
        let mut h = ok;
        let mut r = [i32x8::ZERO; 3];
        for (a, ia) in i.iter().enumerate() {
            r[a] = *ia - i32x8::splat(lo[a]);
            let inside = !r[a].simd_lt(i32x8::ZERO) & r[a].simd_lt(i32x8::splat(EDGE - 1));
            h &= cast::<i32x8, f32x8>(inside);
        }
        // Per axis, the low slots serve lanes below 8, the high ones lanes
        // at 7 or more (their upper corner).
        const AXIS: [[u8; 2]; 3] = [[0x55, 0xaa], [0x33, 0xcc], [0x0f, 0xf0]];
        let mut slots = 0xff;
        for (a, ax) in AXIS.iter().enumerate() {
            let low = cast::<i32x8, f32x8>(r[a].simd_lt(i32x8::splat(8))) & h;
            let high = cast::<i32x8, f32x8>(r[a].simd_gt(i32x8::splat(6))) & h;
            slots &= if low.any() { ax[0] } else { 0 } | if high.any() { ax[1] } else { 0 };
        }
        let (xs, ys) = (i32x8::splat(X_STRIDE as i32), i32x8::splat(Y_STRIDE as i32));
        let o = cast::<f32x8, i32x8>(h) & (r[0] * xs + r[1] * ys + r[2]);
        (h, slots, o)
    }

    /// Move the window to hold the `ok` lanes' corners, as many as fit
    /// (lanes spread wider than a brick stay out: the window moves only
    /// when its place changes, not at every step they stay out).
    #[inline(never)]
    fn place(&mut self, i: &[i32x8; 3], ok: f32x8) {
        let mut lo = [0; 3];
        for (a, ia) in i.iter().enumerate() {
            let v = ia.to_array();
            let mut ls = lanes(ok).map(|l| v[l]);
            let first = ls.next().expect("a lane to hold");
            let (min, max) = ls.fold((first, first), |(lo, hi), x| (lo.min(x), hi.max(x)));
            // Two's complement: `& !7` floors to a multiple of 8.
            lo[a] = if self.up[a] {
                min & !7
            } else {
                ((max + 1) & !7) - 8
            };
        }
        let Some(old) = self.lo.replace(lo) else {
            return;
        };
        if old == lo {
            return;
        }
        // A kept brick moves by −shift; whatever its new slot held leaves
        // the window (each axis's shift is one brick or more), so the
        // moves can go in any order.
        let shift = [0, 1, 2].map(|a| (lo[a] - old[a]) >> 3);
        let mut filled = 0;
        for n in 0..8 {
            let d = [n & 1, n >> 1 & 1, n >> 2].map(|d| d as i32);
            let to = [0, 1, 2].map(|a| d[a] - shift[a]);
            if self.filled >> n & 1 == 0 || to.iter().any(|&t| !(0..2).contains(&t)) {
                continue;
            }
            let m = (to[0] | to[1] << 1 | to[2] << 2) as usize;
            let (src, dst) = (slot_base(n), slot_base(m));
            for r in 0..64 {
                self.v
                    .copy_within(src + row(r)..src + row(r) + 8, dst + row(r));
            }
            filled |= 1 << m;
        }
        self.filled = filled;
    }

    /// Copy in the bricks of `slots` (a mask).
    #[inline(never)]
    fn fill(&mut self, grid: &SparseGrid, slots: u8) {
        let lo = self.lo.expect("a placed window");
        for n in 0..8 {
            if slots >> n & 1 == 0 {
                continue;
            }
            let b = [0, 1, 2].map(|a| (lo[a] >> 3) + (n >> a & 1) as i32);
            let base = slot_base(n);
            match grid.brick(b[0], b[1], b[2]) {
                BrickRef::Leaf(v) => {
                    for (r, src) in v.chunks_exact(8).enumerate() {
                        self.v[base + row(r)..base + row(r) + 8].copy_from_slice(src);
                    }
                }
                BrickRef::Const(c) => {
                    for r in 0..64 {
                        self.v[base + row(r)..base + row(r) + 8].fill(c);
                    }
                }
            }
        }
        self.filled |= slots;
    }
}

/// `Density::at_lookup` of a sparse grid within `extent` at `p` in the
/// `dense` lanes (0 in the others): the lanes' corners from `win`, moved
/// when a lane leaves it; lanes it cannot hold with the others take
/// `SparseGrid::corners_index`. Then `trilinear`'s lerps in every lane.
#[inline(always)]
pub(super) fn density(
    extent: &Bounds3,
    grid: &SparseGrid,
    win: &mut Window,
    p: &V3,
    dense: f32x8,
) -> f32x8 {
    let inside = p.inside(extent);
    // `corners_index`'s guard (finite, |p| < 1e9) and floor.
    let big = f32x8::splat(crate::volume::sparse::GUARD);
    let small = |v: f32x8| v.abs().simd_lt(big);
    let ok = dense & inside & small(p.x) & small(p.y) & small(p.z);
    let zero = f32x8::ZERO;
    let (w, i) = cell(p, ok);
    let (mut held, mut slots, mut o) = win.holds(&i, ok);
    if (ok & !held).any() {
        win.place(&i, ok);
        (held, slots, o) = win.holds(&i, ok);
    }
    if slots & !win.filled != 0 {
        win.fill(grid, slots & !win.filled);
    }
    // One bounds check per lane, then the corners (loops, not
    // `array::map`, which stays out of line in the march).
    let o = o.to_array();
    let mut rows: [&[f32; REACH]; 8] = [&[0.0; REACH]; 8];
    for (row, &o) in rows.iter_mut().zip(&o) {
        let o = o as usize;
        *row = win.v[o..o + REACH].try_into().expect("a window row");
    }
    let mut c = [f32x8::ZERO; 8];
    for (cn, &off) in c.iter_mut().zip(&CORNERS) {
        *cn = corner(&rows, off);
    }
    let rest = ok & !held;
    if rest.any() {
        let mut cs = [Z; 8];
        for l in lanes(rest) {
            match grid.corners_index(p.lane(l)) {
                Corners::Const(v) => cs.iter_mut().for_each(|cn| cn[l] = v),
                Corners::Mixed(v, _) => cs.iter_mut().zip(v).for_each(|(cn, x)| cn[l] = x),
            }
        }
        for (cn, s) in c.iter_mut().zip(cs) {
            *cn = rest.select(f32x8::from_array(s), *cn);
        }
    }
    // Lanes outside the grid read 0, as `corners_index` gives them.
    ok.select(trilinear(&c, &w), zero)
}

/// The voxel cell of `p` in the `ok` lanes: the weights within it and its
/// lower corner's indices (zero in the other lanes, which index nothing).
#[inline(always)]
fn cell(p: &V3, ok: f32x8) -> (V3, [i32x8; 3]) {
    let zero = f32x8::ZERO;
    let f = V3 {
        x: p.x.floor(),
        y: p.y.floor(),
        z: p.z.floor(),
    };
    let w = V3 {
        x: ok.select(p.x - f.x, zero),
        y: ok.select(p.y - f.y, zero),
        z: ok.select(p.z - f.z, zero),
    };
    // No `array::map` here: LLVM left its closures out of line.
    let i = [
        ok.select(f.x, zero).fast_trunc_int(),
        ok.select(f.y, zero).fast_trunc_int(),
        ok.select(f.z, zero).fast_trunc_int(),
    ];
    (w, i)
}

/// The voxel at `off` in each lane's row.
#[inline(always)]
fn corner(rows: &[&[f32; REACH]; 8], off: usize) -> f32x8 {
    f32x8::from_array([
        rows[0][off],
        rows[1][off],
        rows[2][off],
        rows[3][off],
        rows[4][off],
        rows[5][off],
        rows[6][off],
        rows[7][off],
    ])
}

/// `sparse::trilinear` in every lane.
#[inline(always)]
fn trilinear(c: &[f32x8; 8], t: &V3) -> f32x8 {
    let lerp = |t: f32x8, a: f32x8, b: f32x8| a + t * (b - a);
    let y0 = lerp(t.y, lerp(t.x, c[0], c[1]), lerp(t.x, c[2], c[3]));
    let y1 = lerp(t.y, lerp(t.x, c[4], c[5]), lerp(t.x, c[6], c[7]));
    lerp(t.z, y0, y1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::volume::sparse::SparseGridBuilder;
    use crate::volume::Density;
    use glam::{Affine3A, Vec3A};

    /// Bundles of eight points stepping along rays in all eight octants,
    /// a voxel apart or spread wider than a brick, over leaves, 8³ and
    /// 128³ tiles and background: every lane `Density::at_lookup`'s bits,
    /// through one window reset per bundle (it starts full of NaN, so a
    /// stale voxel read would show).
    #[test]
    fn window_lookups_give_the_grids_bits() {
        let mut b = SparseGridBuilder::new();
        for x in 0..40 {
            for y in 0..40 {
                for z in 0..40 {
                    let v = ((x * 7 + y * 13 + z * 29) % 17) as f32 * 0.1;
                    if (x + y + z) % 11 != 0 {
                        b.set([x, y, z], v);
                    }
                }
            }
        }
        b.add_tile([40, 0, 0], 3, 2.5).unwrap();
        b.add_tile([0, 48, 0], 3, 0.75).unwrap();
        b.add_tile([128, 0, 0], 7, 1.25).unwrap();
        let grid = b.build(Affine3A::IDENTITY);
        let extent = Bounds3::new(Vec3A::splat(-4.0), Vec3A::new(260.0, 60.0, 60.0));
        let field = Density::Sparse(grid);
        let Density::Sparse(grid) = &field else {
            unreachable!()
        };
        let mut state = 12345u64;
        let mut rnd = move || {
            state = crate::sampler::mix64(state.wrapping_add(0x9e37_79b9_7f4a_7c15));
            (state >> 40) as f32 / (1u64 << 24) as f32
        };
        let mut lanes_seen = 0;
        let mut win = Window::new(Vec3A::X);
        win.v.fill(f32::NAN);
        for octant in 0..8 {
            for spread in [0.3, 1.0, 12.0] {
                let s = |b: usize| if octant >> b & 1 == 0 { 1.0 } else { -1.0 };
                let d = Vec3A::new(s(0) * 0.6, s(1) * 0.5, s(2) * 0.62).normalize();
                let start = Vec3A::new(8.0, 24.0, 24.0) + Vec3A::new(20.0, 20.0, 20.0) * rnd();
                let o: [Vec3A; 8] =
                    std::array::from_fn(|_| start + Vec3A::new(rnd(), rnd(), rnd()) * spread);
                win.reset(d);
                for i in 0..90 {
                    let t = 0.7 * i as f32;
                    let pts = o.map(|o| o + d * t);
                    let dense = super::super::lanes::mask((rnd() * 256.0) as u32 | 1);
                    let got = density(&extent, grid, &mut win, &V3::from_lanes(&pts), dense);
                    for (l, p) in pts.iter().enumerate() {
                        let want = if dense.to_bitmask() >> l & 1 != 0 {
                            field.at_lookup(&extent, *p)
                        } else {
                            0.0
                        };
                        assert_eq!(
                            got.as_array()[l].to_bits(),
                            want.to_bits(),
                            "lane {l} at {p:?}, octant {octant}, spread {spread}"
                        );
                        lanes_seen += 1;
                    }
                }
            }
        }
        assert_eq!(lanes_seen, 8 * 3 * 90 * 8);
    }
}
