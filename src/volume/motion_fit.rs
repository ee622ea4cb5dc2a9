//! A velocity grid's affine fit per 8³ brick (docs/dev/conventions.md#velocity):
//! the least-squares plane v(x) ≈ c + J·(x − x̄) of each leaf's voxels,
//! kept only where it stays within `FIT_VOXELS` of every voxel a trilinear
//! lookup from the brick blends, once carried over the shutter. A trilinear
//! lookup of an affine function is that function, so at any point whose
//! blended voxels it was checked at, the fit differs from the lookup by at
//! most the largest voxel error: a bound, not an estimate. A node of the
//! flow along a ray (`flow_nodes`) reads it for the price of a plane (a
//! dense index and one 80-byte record) instead of a sparse trilinear
//! lookup; a uniform or affine field (a drift, a rigid turn) fits every
//! full brick to rounding, a fluid's turbulent bricks fall back to exact
//! lookups.

use glam::{Mat3A, Vec3A};

use super::SparseVec3Grid;

/// The largest shift error a fit may add over the shutter, in voxels of
/// the velocity grid per axis: the nodes' interior hair (1/256 voxel).
pub const FIT_VOXELS: f32 = 1.0 / 256.0;
/// The dense brick index's largest size (4 bytes a brick of the leaves'
/// box); a grid spread wider keeps exact lookups.
const MAX_INDEX_BRICKS: u64 = 1 << 22;
/// A brick without a fit (exact lookups there).
const NO_FIT: u32 = u32::MAX;
/// Σ (x − 3.5)² over the 8³ voxels of a brick, per axis: 64 · 42.
const SXX: f32 = 2688.0;

/// One brick's plane: the value at its centre `x̄` (index space) and the
/// Jacobian (column k: dv/dx_k).
#[derive(Clone, Copy, Debug)]
struct Fit {
    centre: Vec3A,
    c: Vec3A,
    j: Mat3A,
}

/// The fits of a velocity grid's leaves, by brick (`BrickFits::of`).
#[derive(Clone, Debug)]
pub struct BrickFits {
    /// The leaves' box in bricks: its first brick and its size.
    lo: [i32; 3],
    dims: [u32; 3],
    /// The grid's last index: a fit holds where floor(p) is below it.
    hi: [i32; 3],
    /// Per brick of the box, its slot in `fits` or `NO_FIT`.
    index: Vec<u32>,
    fits: Vec<Fit>,
}

impl BrickFits {
    /// The fits of `grid`'s leaves within `FIT_VOXELS` once a grid vector
    /// is carried by `k` (grid vector → index-space displacement over the
    /// shutter's longest reach); lookups blend voxels up to the grid's
    /// index box, not past it (the nodes stay inside its active centres).
    /// None without leaves or where the leaves' box is too wide to index.
    pub fn of(grid: &SparseVec3Grid, k: &Mat3A) -> Option<BrickFits> {
        let leaves = grid.leaves();
        let (_, hi) = grid.index_bbox()?;
        let mut lo = [i32::MAX; 3];
        let mut top = [i32::MIN; 3];
        for l in leaves {
            for a in 0..3 {
                lo[a] = lo[a].min(l.origin[a] >> 3);
                top[a] = top[a].max(l.origin[a] >> 3);
            }
        }
        if leaves.is_empty() {
            return None;
        }
        let dims = [0, 1, 2].map(|a| (top[a] as i64 - lo[a] as i64 + 1) as u64);
        if dims.iter().product::<u64>() > MAX_INDEX_BRICKS {
            return None;
        }
        let dims = dims.map(|d| d as u32);
        let mut f = BrickFits {
            lo,
            dims,
            hi,
            index: vec![NO_FIT; dims.iter().map(|&d| d as usize).product()],
            fits: Vec::new(),
        };
        // First each brick's leaf (the rims read their neighbours), then
        // its fit.
        for (n, l) in leaves.iter().enumerate() {
            if let Some(i) = f.index_of(l.origin.map(|o| o >> 3)) {
                f.index[i] = n as u32;
            }
        }
        let leaf_of = |b: [i32; 3]| {
            let slot = f.index_of(b).map(|i| f.index[i]);
            slot.filter(|&s| s != NO_FIT)
                .map(|n| &leaves[n as usize].values[..])
        };
        let exact = |g: [i32; 3]| grid.voxel(g[0], g[1], g[2]);
        let fits: Vec<Option<Fit>> = leaves
            .iter()
            .map(|l| fit_leaf(&l.values, l.origin, hi, k, (&leaf_of, &exact)))
            .collect();
        for (l, fit) in leaves.iter().zip(fits) {
            let Some(i) = f.index_of(l.origin.map(|o| o >> 3)) else {
                continue;
            };
            f.index[i] = match fit {
                Some(fit) => {
                    f.fits.push(fit);
                    (f.fits.len() - 1) as u32
                }
                None => NO_FIT,
            };
        }
        Some(f)
    }

    /// Bricks with a fit, of the leaves'.
    pub fn fitted(&self) -> usize {
        self.fits.len()
    }

    #[inline(always)]
    fn index_of(&self, b: [i32; 3]) -> Option<usize> {
        // Wrapping: a brick below the box becomes a huge u32.
        let r = [0, 1, 2].map(|a| b[a].wrapping_sub(self.lo[a]) as u32);
        let [dx, dy, dz] = self.dims;
        (r[0] < dx && r[1] < dy && r[2] < dz)
            .then(|| (r[2] as usize * dy as usize + r[1] as usize) * dx as usize + r[0] as usize)
    }

    /// The velocity at the index-space point `p` from the fit of the brick
    /// holding floor(p), within `FIT_VOXELS` of the trilinear lookup, else
    /// `exact(p)` (no fit there, a lookup past the grid's last index, or
    /// `p` not finite).
    #[inline(always)]
    pub fn at(&self, p: Vec3A, exact: impl FnOnce(Vec3A) -> Vec3A) -> Vec3A {
        if crate::volume::sparse::in_guard(p) {
            let (_, i) = crate::math::floor_i(p);
            let inside = i[0] < self.hi[0] && i[1] < self.hi[1] && i[2] < self.hi[2];
            if let Some(s) = self.index_of(i.map(|c| c >> 3)).filter(|_| inside) {
                let slot = self.index[s];
                if slot != NO_FIT {
                    let f = &self.fits[slot as usize];
                    return f.c + f.j * (p - f.centre);
                }
            }
        }
        exact(p)
    }
}

/// The plane of one leaf (`values` in VDB order, x slowest, first voxel
/// `origin`), if it stays within `FIT_VOXELS` (carried by `k`) of every
/// voxel a lookup with floor(p) in the leaf blends: the leaf's own and the
/// next layer along each axis (`voxel(brick)`: a leaf's values, else
/// `exact(g)` per voxel), up to `hi` (the grid's last
/// index). The error is bounded per axis of the shift by Σⱼ|kᵢⱼ|·max|rⱼ|,
/// r the residual in the grid's units.
fn fit_leaf<'a>(
    values: &[[f32; 3]],
    origin: [i32; 3],
    hi: [i32; 3],
    k: &Mat3A,
    (voxel, exact): (
        &impl Fn([i32; 3]) -> Option<&'a [[f32; 3]]>,
        &impl Fn([i32; 3]) -> Vec3A,
    ),
) -> Option<Fit> {
    // One pass for the sums, one for the residual, walking the leaf in
    // its order (x slowest) with the coordinates as running floats.
    let (mut c, mut cols) = (Vec3A::ZERO, [Vec3A::ZERO; 3]);
    let mut o = 0;
    for x in 0..8 {
        let mut sx = Vec3A::ZERO;
        for y in 0..8 {
            let mut sy = Vec3A::ZERO;
            for z in 0..8 {
                let v = Vec3A::from(values[o]);
                sy += v;
                cols[2] += v * (z as f32 - 3.5);
                o += 1;
            }
            sx += sy;
            cols[1] += sy * (y as f32 - 3.5);
        }
        c += sx;
        cols[0] += sx * (x as f32 - 3.5);
    }
    let c = c / 512.0;
    let j = Mat3A::from_cols(cols[0] / SXX, cols[1] / SXX, cols[2] / SXX);
    // The plane in leaf coordinates: base + j·x.
    let base = c - j * Vec3A::splat(3.5);
    let mut r = Vec3A::ZERO;
    let mut o = 0;
    for x in 0..8 {
        let px = base + j.x_axis * x as f32;
        for y in 0..8 {
            let mut p = px + j.y_axis * y as f32;
            for _ in 0..8 {
                r = r.max((p - Vec3A::from(values[o])).abs());
                p += j.z_axis;
                o += 1;
            }
        }
    }
    // The next layer above on each axis, where lookups from the leaf
    // reach: the first layers of the 7 bricks above it, up to `hi`.
    let end = [0, 1, 2].map(|a| (hi[a] - origin[a]).min(8));
    for d in 1..8 {
        let d = [d >> 2 & 1, d >> 1 & 1, d & 1];
        let range = |a: usize| {
            if d[a] == 1 {
                8..=end[a]
            } else {
                0..=end[a].min(7)
            }
        };
        let (rx, ry, rz) = (range(0), range(1), range(2));
        if rx.is_empty() || ry.is_empty() || rz.is_empty() {
            continue;
        }
        let nb = voxel([0, 1, 2].map(|a| (origin[a] >> 3) + d[a]));
        for x in rx {
            for y in ry.clone() {
                for z in rz.clone() {
                    let v = match nb {
                        Some(vs) => {
                            Vec3A::from(vs[((x & 7) << 6 | (y & 7) << 3 | (z & 7)) as usize])
                        }
                        None => exact([origin[0] + x, origin[1] + y, origin[2] + z]),
                    };
                    let at = Vec3A::new(x as f32, y as f32, z as f32);
                    r = r.max((base + j * at - v).abs());
                }
            }
        }
    }
    let abs = Mat3A::from_cols(k.x_axis.abs(), k.y_axis.abs(), k.z_axis.abs());
    let err = abs * r;
    (err.is_finite() && err.max_element() <= FIT_VOXELS).then_some(Fit {
        centre: Vec3A::from(origin.map(|o| o as f32)) + Vec3A::splat(3.5),
        c,
        j,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Affine3A;

    fn grid(n: i32, v: impl Fn(Vec3A) -> Vec3A) -> SparseVec3Grid {
        let vox = (0..n).flat_map(|x| {
            let v = &v;
            (0..n).flat_map(move |y| {
                (0..n).map(move |z| {
                    let p = Vec3A::new(x as f32, y as f32, z as f32);
                    ([x, y, z], v(p).to_array())
                })
            })
        });
        SparseVec3Grid::from_voxels(vox, Affine3A::IDENTITY)
    }

    /// Points inside the box of centres `[0, n − 1]³` and a voxel past it.
    fn points(n: i32) -> impl Iterator<Item = Vec3A> {
        let s = (n + 1) as f32;
        (0..4000).map(move |i| {
            let w = |a: f64| (i as f64 * a).fract() as f32 * s - 1.0;
            Vec3A::new(w(0.618_033_988_7), w(0.754_877_666_2), w(0.569_840_290_9))
        })
    }

    /// A rigid turn plus a drift fits every brick, and the fit matches the
    /// trilinear lookup wherever it blends stored voxels.
    #[test]
    fn an_affine_field_fits_every_brick() {
        let n = 24;
        let turn = |p: Vec3A| Vec3A::new(0.3 * (p.z - 12.0) + 1.5, 0.0, -0.3 * (p.x - 12.0));
        let g = grid(n, turn);
        let k = Mat3A::from_diagonal(glam::Vec3::splat(0.05));
        let f = BrickFits::of(&g, &k).unwrap();
        assert_eq!(f.fitted(), g.leaves().len());
        for p in points(n) {
            let (got, want) = (f.at(p, |q| g.sample_index(q)), g.sample_index(p));
            assert!((k * (got - want)).abs().max_element() <= FIT_VOXELS, "{p}");
            // Inside the centres the fit answers, not the exact lookup.
            let inner = p.cmpge(Vec3A::ZERO).all() && p.cmplt(Vec3A::splat((n - 1) as f32)).all();
            assert_eq!(inner, f.at(p, |_| Vec3A::NAN).is_finite(), "{p}");
        }
    }

    /// A swirl's bricks miss the bound at a long shutter: those keep the
    /// exact lookup; wherever a fit is kept it is within the bound.
    #[test]
    fn a_curved_field_keeps_exact_lookups_where_its_fit_misses() {
        let n = 24;
        let swirl = |p: Vec3A| {
            let q = (p - Vec3A::splat(12.0)) / 12.0;
            Vec3A::new(-q.y * q.y * 4.0, q.x * q.z * 3.0, (q.x * 2.0).sin())
        };
        let g = grid(n, swirl);
        for (scale, all_exact) in [(2.0f32, true), (1.0e-4, false)] {
            let k = Mat3A::from_diagonal(glam::Vec3::splat(scale));
            let f = BrickFits::of(&g, &k).unwrap();
            assert_eq!(f.fitted() == 0, all_exact, "scale {scale}: {}", f.fitted());
            for p in points(n) {
                let (got, want) = (f.at(p, |q| g.sample_index(q)), g.sample_index(p));
                assert!((k * (got - want)).abs().max_element() <= FIT_VOXELS, "{p}");
            }
        }
    }
}
