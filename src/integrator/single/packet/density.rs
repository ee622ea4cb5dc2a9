//! The packet's density lookups: `Density::at_lookup` of a sparse grid
//! in every lane, sharing a brick's lookup among the lanes inside it.

use wide::bytemuck::cast;
use wide::{f32x8, i32x8};

use super::lanes::{lanes, mask, LANES, V3, Z};
use crate::integrator::single::grey::GreyScene;
use crate::volume::sparse::{BrickRef, Corners, SparseGrid, LEAF_VOXELS};

/// The corners of lanes outside every leaf (their values are not used).
static ZERO_LEAF: [f32; LEAF_VOXELS] = [0.0; LEAF_VOXELS];

/// `Density::at_lookup` of a grey scene's sparse grid at `p` in the
/// `dense` lanes (0 in the others). Lanes whose eight corners lie in the
/// first such lane's brick share its lookup and read their corners from
/// it; the others take `SparseGrid::corners_index`. Then `trilinear`'s
/// lerps in every lane.
#[inline(always)]
pub(super) fn density(g: &GreyScene, grid: &SparseGrid, p: &V3, dense: f32x8) -> f32x8 {
    let inside = p.inside(g.extent);
    // `corners_index`'s guard (finite, |p| < 1e9) and floor.
    let big = f32x8::splat(1.0e9);
    let small = |v: f32x8| v.abs().simd_lt(big);
    let ok = dense & inside & small(p.x) & small(p.y) & small(p.z);
    let f = V3 {
        x: p.x.floor(),
        y: p.y.floor(),
        z: p.z.floor(),
    };
    let zero = f32x8::ZERO;
    let w = V3 {
        x: ok.select(p.x - f.x, zero),
        y: ok.select(p.y - f.y, zero),
        z: ok.select(p.z - f.z, zero),
    };
    let (ix, iy, iz) = (
        ok.select(f.x, zero).fast_trunc_int(),
        ok.select(f.y, zero).fast_trunc_int(),
        ok.select(f.z, zero).fast_trunc_int(),
    );
    let seven = i32x8::splat(7);
    let edge =
        (ix & seven).simd_eq(seven) | (iy & seven).simd_eq(seven) | (iz & seven).simd_eq(seven);
    let within: f32x8 = ok & !cast::<i32x8, f32x8>(edge);
    let (bx, by, bz) = (ix >> 3_i32, iy >> 3_i32, iz >> 3_i32);
    // Lanes whose corners lie in one brick: the brick of each (one lookup
    // per distinct brick), then the corners at `leaf_offset` plus
    // `corners_index`'s strides.
    let mut base: [&[f32; LEAF_VOXELS]; LANES] = [&ZERO_LEAF; LANES];
    let (mut konst, mut konst_lanes) = (Z, 0u32);
    let (bxa, bya, bza) = (bx.to_array(), by.to_array(), bz.to_array());
    let mut todo = within.to_bitmask();
    while todo != 0 {
        let l0 = todo.trailing_zeros() as usize;
        let (kx, ky, kz) = (bxa[l0], bya[l0], bza[l0]);
        let same = bx.simd_eq(i32x8::splat(kx))
            & by.simd_eq(i32x8::splat(ky))
            & bz.simd_eq(i32x8::splat(kz));
        let same = cast::<i32x8, f32x8>(same).to_bitmask() & todo;
        let brick = grid.brick(kx, ky, kz);
        // Branch-free over the lanes (their patterns vary step to step).
        match brick {
            BrickRef::Leaf(v) => {
                for (l, b) in base.iter_mut().enumerate() {
                    *b = if same >> l & 1 != 0 { v } else { *b };
                }
            }
            BrickRef::Const(v) => {
                for (l, k) in konst.iter_mut().enumerate() {
                    *k = if same >> l & 1 != 0 { v } else { *k };
                }
                konst_lanes |= same;
            }
        }
        todo &= !same;
    }
    let o = cast::<f32x8, i32x8>(within)
        & ((ix & seven) << 6_i32 | (iy & seven) << 3_i32 | (iz & seven));
    let o = o.to_array().map(|o| o as usize);
    // One bounds check per lane (o + 73 < 512: no axis at 7), then the
    // corners in `corners_index`'s order.
    let rows: [&[f32; 74]; LANES] = std::array::from_fn(|l| {
        base[l][o[l]..o[l] + 74]
            .try_into()
            .expect("a 74-voxel window")
    });
    let mut c = [
        corner(&rows, 0),
        corner(&rows, 64),
        corner(&rows, 8),
        corner(&rows, 72),
        corner(&rows, 1),
        corner(&rows, 65),
        corner(&rows, 9),
        corner(&rows, 73),
    ];
    if konst_lanes != 0 {
        let (k, kv) = (mask(konst_lanes), f32x8::from_array(konst));
        c = c.map(|cn| k.select(kv, cn));
    }
    let rest = ok & !within;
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
    trilinear(&c, &w)
}

/// The voxel at `off` in each lane's window.
#[inline(always)]
fn corner(rows: &[&[f32; 74]; LANES], off: usize) -> f32x8 {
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
