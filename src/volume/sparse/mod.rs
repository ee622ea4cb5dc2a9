//! Sparse voxel grid in 8³ leaf bricks plus constant tiles, as OpenVDB
//! stores fog volumes (Museth 2013, "VDB: High-resolution sparse volumes").
//!
//! Index-space convention: voxel (i, j, k) has its CENTRE at the integer
//! point (i, j, k), as in OpenVDB; trilinear weights come from `p − floor(p)`.
//! (The dense `DenseGrid` instead puts voxel centres at (i + 0.5)/n of its
//! extent.) Away from any leaf or tile the value is the background, 0.

use std::sync::Arc;

use glam::{Affine3A, Vec3A};

use crate::error::{Error, Result};
use crate::math::Bounds3;

mod accessor;
mod builder;
mod storage;
mod vec3;
pub use accessor::Accessor;
pub use builder::{GridBuilder, SparseGridBuilder};
pub use storage::{mask_bbox, memory_estimate, BrickRef, Leaf, Tile, Voxel};
pub(crate) use storage::{FxMap, Key};
use storage::{Storage, TILE_BIT};
pub use vec3::SparseVec3Grid;

/// The bound on an index-space lookup point's coordinates: beyond ±2^30
/// the i32 corner arithmetic would wrap, and no data lies past this.
pub const GUARD: f32 = 1.0e9;

/// Whether index-space `p` passes the lookups' guard (finite, each
/// coordinate within ±`GUARD`); lookups outside it read 0.
#[inline(always)]
pub fn in_guard(p: Vec3A) -> bool {
    p.is_finite() && p.abs().max_element() < GUARD
}

/// Leaf side (VDB LeafNode log2 = 3) and voxels per leaf.
pub const LEAF_DIM: i32 = 8;
pub const LEAF_VOXELS: usize = 512;

/// Offset of a voxel in its leaf, VDB order (z fastest): `x·64 + y·8 + z`.
#[inline]
pub fn leaf_offset(x: i32, y: i32, z: i32) -> usize {
    (((x & 7) << 6) | ((y & 7) << 3) | (z & 7)) as usize
}

/// The world box of an inclusive index box grown by one voxel (the
/// trilinear support), through `m`.
fn world_box(bbox: Option<([i32; 3], [i32; 3])>, m: &Affine3A) -> Bounds3 {
    match bbox {
        None => Bounds3::EMPTY,
        Some((lo, hi)) => {
            let f = |a: [i32; 3], d: f32| Vec3A::from(a.map(|c| c as f32 + d));
            Bounds3::new(f(lo, -1.0), f(hi, 1.0)).transformed(m)
        }
    }
}

/// Why a grid of `active` voxels, all 0 when `all_zero`, is empty space
/// (a sim's first frame), if it is.
pub fn emptiness(active: u64, all_zero: bool) -> Option<String> {
    if active == 0 {
        Some("no active voxels".into())
    } else if all_zero {
        Some(format!("all {active} active values are 0"))
    } else {
        None
    }
}

/// A trilinear lookup's support (`SparseGrid::corners_index`).
pub enum Corners {
    /// Inside a constant brick (or away from data): the value itself.
    Const(f32),
    /// The eight voxels (corner n at +(n & 1, n >> 1 & 1, n >> 2)) and the
    /// weights.
    Mixed([f32; 8], Vec3A),
}

/// Trilinear interpolation of `Corners::Mixed`: x, then y, then z.
#[inline(always)]
pub fn trilinear(c: &[f32; 8], t: Vec3A) -> f32 {
    let lerp = |t: f32, a: f32, b: f32| a + t * (b - a);
    let y0 = lerp(t.y, lerp(t.x, c[0], c[1]), lerp(t.x, c[2], c[3]));
    let y1 = lerp(t.y, lerp(t.x, c[4], c[5]), lerp(t.x, c[6], c[7]));
    lerp(t.z, y0, y1)
}

#[derive(Clone, Debug)]
pub struct SparseGrid {
    /// Index → world (voxel size per axis and translation).
    pub index_to_world: Affine3A,
    /// World → index, the inverse of `index_to_world` (kept to avoid an
    /// inverse per lookup).
    pub world_to_index: Affine3A,
    /// Shared so that cloning a region does not copy the voxels.
    s: Arc<Storage<f32>>,
}

impl SparseGrid {
    fn from_storage(s: Arc<Storage<f32>>, index_to_world: Affine3A) -> SparseGrid {
        SparseGrid {
            index_to_world,
            world_to_index: index_to_world.inverse(),
            s,
        }
    }

    /// Whether `self` and `other` read the same voxels (clones of one
    /// grid): whatever is derived from the voxels alone holds for both.
    pub fn shares_voxels(&self, other: &SparseGrid) -> bool {
        Arc::ptr_eq(&self.s, &other.s)
    }

    /// An empty grid (every lookup is 0).
    pub fn empty(index_to_world: Affine3A) -> SparseGrid {
        SparseGridBuilder::new().build(index_to_world)
    }

    /// A grid whose active voxels are exactly the given ones (zeros included).
    pub fn from_voxels(
        voxels: impl IntoIterator<Item = ([i32; 3], f32)>,
        index_to_world: Affine3A,
    ) -> SparseGrid {
        let mut b = SparseGridBuilder::new();
        for (ijk, v) in voxels {
            b.set(ijk, v);
        }
        b.build(index_to_world)
    }

    /// From a dense x-fastest block whose voxel (0,0,0) sits at index
    /// `origin`; voxels with value 0 stay inactive (background).
    pub fn from_dense(
        dims: [usize; 3],
        data: &[f32],
        origin: [i32; 3],
        index_to_world: Affine3A,
    ) -> Result<SparseGrid> {
        let n = dims[0] * dims[1] * dims[2];
        if data.len() != n {
            return Err(Error::setting(
                "grid",
                format!("dims {dims:?} need {n} values, got {}", data.len()),
            ));
        }
        let mut b = SparseGridBuilder::new();
        for (i, v) in data.iter().enumerate() {
            if *v != 0.0 {
                let x = (i % dims[0]) as i32;
                let y = (i / dims[0] % dims[1]) as i32;
                let z = (i / (dims[0] * dims[1])) as i32;
                b.set([origin[0] + x, origin[1] + y, origin[2] + z], *v);
            }
        }
        Ok(b.build(index_to_world))
    }

    /// Every constant tile, 8³ ones included.
    pub fn tiles(&self) -> Vec<Tile> {
        self.s.tiles()
    }

    /// Leaves (partially active bricks).
    pub fn leaves(&self) -> &[Leaf] {
        &self.s.leaves
    }

    /// The first stored value (leaf voxel, active or not, or tile) that is
    /// not a valid density: NaN, infinite or negative.
    pub fn first_invalid(&self) -> Option<([i32; 3], f32)> {
        let bad = |v: f32| !(v.is_finite() && v >= 0.0);
        for l in &self.s.leaves {
            if let Some(o) = (0..LEAF_VOXELS).find(|o| bad(l.values[*o])) {
                let (x, y, z) = ((o >> 6) as i32, (o >> 3 & 7) as i32, (o & 7) as i32);
                return Some((
                    [l.origin[0] + x, l.origin[1] + y, l.origin[2] + z],
                    l.values[o],
                ));
            }
        }
        self.s
            .tiles()
            .into_iter()
            .find(|t| bad(t.value))
            .map(|t| (t.origin, t.value))
    }

    /// Active voxels of the leaves, then every voxel of every tile (a 4096³
    /// tile yields 2^36 items: use `leaves()`/`tiles()` when tiles are big).
    pub fn active_voxels(&self) -> impl Iterator<Item = ([i32; 3], f32)> + '_ {
        let leaf_vox = self.s.leaves.iter().flat_map(|l| {
            (0..LEAF_VOXELS).filter(|o| l.is_active(*o)).map(move |o| {
                let (x, y, z) = ((o >> 6) as i32, (o >> 3 & 7) as i32, (o & 7) as i32);
                (
                    [l.origin[0] + x, l.origin[1] + y, l.origin[2] + z],
                    l.values[o],
                )
            })
        });
        let tile_vox = self.s.tiles().into_iter().flat_map(|t| {
            let s = 1i32 << t.log2;
            (0..s).flat_map(move |x| {
                (0..s).flat_map(move |y| {
                    (0..s).map(move |z| {
                        ([t.origin[0] + x, t.origin[1] + y, t.origin[2] + z], t.value)
                    })
                })
            })
        });
        leaf_vox.chain(tile_vox)
    }

    /// Number of active voxels (tiles count all the voxels they cover).
    pub fn active_count(&self) -> u64 {
        self.s.active_count()
    }

    /// (min, max, mean) over the active voxels, `None` when there are none.
    pub fn value_stats(&self) -> Option<(f32, f32, f64)> {
        let (mut lo, mut hi, mut sum, mut n) = (f32::INFINITY, f32::NEG_INFINITY, 0f64, 0u64);
        for l in &self.s.leaves {
            for o in (0..LEAF_VOXELS).filter(|o| l.is_active(*o)) {
                let v = l.values[o];
                lo = lo.min(v);
                hi = hi.max(v);
                sum += v as f64;
                n += 1;
            }
        }
        for t in self.s.tiles() {
            lo = lo.min(t.value);
            hi = hi.max(t.value);
            sum += t.value as f64 * t.voxels() as f64;
            n += t.voxels();
        }
        (n > 0).then(|| (lo, hi, sum / n as f64))
    }

    /// Heap bytes held by the grid (leaves, tiles and hash tables).
    pub fn memory_bytes(&self) -> usize {
        self.s.memory_bytes()
    }

    /// Inclusive index box of the active voxels, `None` when empty.
    pub fn index_bbox(&self) -> Option<([i32; 3], [i32; 3])> {
        self.s.bbox
    }

    /// World-space box that holds every point with a non-zero lookup: the
    /// active index box grown by one voxel (trilinear support).
    pub fn world_bounds(&self) -> Bounds3 {
        world_box(self.s.bbox, &self.index_to_world)
    }

    /// `world_bounds`, or for a grid with no active voxels the support of
    /// its index-origin voxel: a real box of density 0, so an empty frame
    /// stays a region (Cryptomatte names, USD round trips) that rays skip.
    pub fn default_extent(&self) -> Bounds3 {
        world_box(self.s.bbox.or(Some(([0; 3], [0; 3]))), &self.index_to_world)
    }

    /// `emptiness` of this grid: no active voxels, or all of them 0 (found
    /// at the first non-zero one, not by a pass over the grid).
    pub fn emptiness(&self) -> Option<String> {
        let nonzero = || {
            self.s
                .leaves
                .iter()
                .any(|l| (0..LEAF_VOXELS).any(|o| l.is_active(o) && l.values[o] != 0.0))
                || self.s.tiles().iter().any(|t| t.value != 0.0)
        };
        let active = self.active_count();
        emptiness(active, active > 0 && !nonzero())
    }

    /// What brick `(bx, by, bz)` (index >> 3) holds.
    #[inline(always)]
    pub fn brick(&self, bx: i32, by: i32, bz: i32) -> BrickRef<'_, f32> {
        self.s.brick(bx, by, bz)
    }

    /// Value of voxel `(x, y, z)` (0 where inactive).
    #[inline]
    pub fn voxel(&self, x: i32, y: i32, z: i32) -> f32 {
        self.brick(x >> 3, y >> 3, z >> 3).at(leaf_offset(x, y, z))
    }

    /// Trilinear value at `p` in index space (voxel centres at integers);
    /// 0 away from active data. Always inlined: a march's one lookup per
    /// step, whose call cost a prologue and an epilogue each time.
    #[inline(always)]
    pub fn sample_index(&self, p: Vec3A) -> f32 {
        match self.corners_index(p) {
            Corners::Const(c) => c,
            Corners::Mixed(c, t) => trilinear(&c, t),
        }
    }

    /// The eight voxels around `p` (index space) and its weights, or the
    /// value of a constant brick: `sample_index` before its lerps (a
    /// packet of rays interpolates its lanes' corners together).
    #[inline(always)]
    pub fn corners_index(&self, p: Vec3A) -> Corners {
        if !in_guard(p) {
            return Corners::Const(0.0);
        }
        let (f, [x, y, z]) = crate::math::floor_i(p);
        match self.s.corners(x, y, z) {
            storage::Gather::Const(c) => Corners::Const(c),
            storage::Gather::Mixed(c) => Corners::Mixed(c, p - f),
        }
    }

    /// Trilinear value at a world-space point.
    #[inline]
    pub fn sample_world(&self, p: Vec3A) -> f32 {
        self.sample_index(self.world_to_index.transform_point3a(p))
    }

    /// Largest value over the voxels `lo..=hi` of index space (0 if none).
    pub fn max_in(&self, lo: [i32; 3], hi: [i32; 3]) -> f32 {
        let overlaps = |o: [i32; 3], s: i32| (0..3).all(|i| o[i] <= hi[i] && o[i] + s > lo[i]);
        let mut m = 0f32;
        for t in self
            .s
            .tile128
            .iter()
            .map(|(k, v)| ([k.0 << 7, k.1 << 7, k.2 << 7], 128, *v))
            .chain(
                self.s
                    .tile4096
                    .iter()
                    .map(|(k, v)| ([k.0 << 12, k.1 << 12, k.2 << 12], 4096, *v)),
            )
        {
            if overlaps(t.0, t.1) {
                m = m.max(t.2);
            }
        }
        let blo = lo.map(|c| c >> 3);
        let bhi = hi.map(|c| c >> 3);
        let span = (0..3).map(|i| (bhi[i] as i64 - blo[i] as i64 + 1).max(0) as u64);
        let in_range = span.product::<u64>();
        let mut visit = |slot: u32| {
            if slot & TILE_BIT != 0 {
                m = m.max(self.s.tile8[(slot & !TILE_BIT) as usize].0);
                return;
            }
            let l = &self.s.leaves[slot as usize];
            // Only the leaf's voxels inside lo..=hi, in leaf coordinates.
            let a = [0, 1, 2].map(|i| (lo[i] - l.origin[i]).clamp(0, 8));
            let b = [0, 1, 2].map(|i| (hi[i] - l.origin[i] + 1).clamp(0, 8));
            for x in a[0]..b[0] {
                for y in a[1]..b[1] {
                    let row = ((x << 6) | (y << 3)) as usize;
                    for v in &l.values[row + a[2] as usize..row + b[2].max(a[2]) as usize] {
                        m = m.max(*v);
                    }
                }
            }
        };
        // Walk the bricks of the range or all bricks, whichever is fewer.
        if in_range <= self.s.bricks.len() as u64 {
            for bz in blo[2]..=bhi[2] {
                for by in blo[1]..=bhi[1] {
                    for bx in blo[0]..=bhi[0] {
                        if let Some(s) = self.s.slot(bx, by, bz) {
                            visit(s);
                        }
                    }
                }
            }
        } else {
            for (k, &s) in self.s.bricks.iter() {
                if overlaps([k.0 << 3, k.1 << 3, k.2 << 3], 8) {
                    visit(s);
                }
            }
        }
        m
    }

    /// Dense copy of the active index box, x fastest: (dims, index of
    /// element 0, values). Errors when empty or above 2^30 voxels.
    pub fn to_dense_active_bbox(&self) -> Result<([usize; 3], [i32; 3], Vec<f32>)> {
        let (lo, hi) = self
            .s
            .bbox
            .ok_or_else(|| Error::setting("grid", "has no active voxels"))?;
        let dims = [0, 1, 2].map(|i| (hi[i] as i64 - lo[i] as i64 + 1) as usize);
        let n = dims[0] as u128 * dims[1] as u128 * dims[2] as u128;
        let gb = n as f64 * 4.0 / 1e9;
        if n > crate::limits::MAX_DENSE_VOXELS as u128 {
            return Err(Error::setting(
                "grid",
                format!(
                    "active box {dims:?} is too large to densify ({n} voxels, {gb:.1} GB of f32; \
                     murk densifies at most 2^30 voxels)"
                ),
            ));
        }
        // Asked for, not assumed: a box this large may not fit the memory
        // the process is given (ulimit -v, a farm slot), and an abort is no error.
        let mut out: Vec<f32> = Vec::new();
        out.try_reserve_exact(n as usize).map_err(|_| {
            Error::setting(
                "grid",
                format!(
                    "active box {dims:?} needs {gb:.1} GB as a dense grid ({n} voxels of f32), \
                     more memory than murk could allocate"
                ),
            )
        })?;
        for z in 0..dims[2] {
            for y in 0..dims[1] {
                for x in 0..dims[0] {
                    out.push(self.voxel(lo[0] + x as i32, lo[1] + y as i32, lo[2] + z as i32));
                }
            }
        }
        Ok((dims, lo, out))
    }
}
