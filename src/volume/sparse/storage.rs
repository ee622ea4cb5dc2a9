//! The brick storage shared by the scalar and the vec3 sparse grids: 8³
//! leaves in one vector, a hash from brick coordinate to leaf (or 8³ tile),
//! and the 128³ / 4096³ tiles of VDB's internal and root nodes (Museth 2013,
//! "VDB", §3: the same three tile levels).

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hash, Hasher};

use super::{leaf_offset, LEAF_VOXELS};

/// A value a sparse grid can hold; `Default` is the background (0).
pub trait Voxel: Copy + Default + PartialEq + Send + Sync + std::fmt::Debug + 'static {
    /// The background, `Default`, where a `Slab` can point at it.
    fn background() -> &'static Self;
}
impl Voxel for f32 {
    fn background() -> &'static f32 {
        &0.0
    }
}
impl Voxel for [f32; 3] {
    fn background() -> &'static [f32; 3] {
        &[0.0; 3]
    }
}

/// Brick coordinate key; hashed with a multiply-xor (SipHash is too slow for
/// one lookup per sample and DoS resistance is irrelevant here).
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub(crate) struct Key(pub i32, pub i32, pub i32);

impl Key {
    /// Key of the `1 << log2` block holding `p`.
    #[inline]
    pub fn of(p: [i32; 3], log2: u32) -> Key {
        Key(p[0] >> log2, p[1] >> log2, p[2] >> log2)
    }
}

impl Hash for Key {
    #[inline]
    fn hash<H: Hasher>(&self, h: &mut H) {
        h.write_u64(((self.0 as u32 as u64) << 32) | self.1 as u32 as u64);
        h.write_u32(self.2 as u32);
    }
}

#[derive(Default, Clone, Copy)]
pub(crate) struct FxHasher(u64);

impl Hasher for FxHasher {
    #[inline]
    fn write(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.write_u64(*b as u64);
        }
    }
    #[inline]
    fn write_u64(&mut self, v: u64) {
        // FxHash step (rustc's hasher): rotate, xor, multiply.
        self.0 = (self.0.rotate_left(5) ^ v).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
    #[inline]
    fn write_u32(&mut self, v: u32) {
        self.write_u64(v as u64);
    }
    #[inline]
    fn finish(&self) -> u64 {
        self.0
    }
}

pub(crate) type FxMap<V> = HashMap<Key, V, BuildHasherDefault<FxHasher>>;

/// High bit of a brick slot: the slot indexes `tile8` instead of `leaves`.
pub(super) const TILE_BIT: u32 = 1 << 31;

/// One 8³ leaf: values in VDB order and the active mask (bit = offset).
#[derive(Clone, Debug)]
pub struct Leaf<V = f32> {
    pub origin: [i32; 3],
    pub mask: [u64; 8],
    pub values: [V; LEAF_VOXELS],
}

impl<V> Leaf<V> {
    #[inline]
    pub fn is_active(&self, off: usize) -> bool {
        self.mask[off >> 6] >> (off & 63) & 1 == 1
    }
    pub fn active_count(&self) -> u64 {
        self.mask.iter().map(|m| m.count_ones() as u64).sum()
    }
    /// Index coordinate of offset `o` (VDB order, z fastest).
    #[inline]
    pub fn coord(&self, o: usize) -> [i32; 3] {
        [
            self.origin[0] + (o >> 6) as i32,
            self.origin[1] + (o >> 3 & 7) as i32,
            self.origin[2] + (o & 7) as i32,
        ]
    }
}

/// A constant active region of side `1 << log2` (3: 8³, 7: 128³, 12: 4096³,
/// VDB's internal-node and root tiles), origin aligned to its side.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tile<V = f32> {
    pub origin: [i32; 3],
    pub log2: u32,
    pub value: V,
}

impl<V> Tile<V> {
    pub fn voxels(&self) -> u64 {
        1u64 << (3 * self.log2)
    }
}

/// What one brick (8³ block) of index space holds.
#[derive(Clone, Copy)]
pub enum BrickRef<'a, V> {
    Leaf(&'a [V; LEAF_VOXELS]),
    Const(V),
}

impl<V: Copy> BrickRef<'_, V> {
    /// The value at leaf offset `o` (`leaf_offset`).
    #[inline(always)]
    pub fn at(&self, o: usize) -> V {
        match *self {
            BrickRef::Leaf(v) => v[o],
            BrickRef::Const(c) => c,
        }
    }
}

/// One brick as an accessor reads it: a leaf's values (`mask` 511) or a
/// constant's one value (`mask` 0), so the voxel at offset `o` is
/// `v[o & mask]` either way.
#[derive(Clone, Copy)]
pub(super) struct Slab<'a, V> {
    pub v: &'a [V],
    pub mask: usize,
}

impl<V: Voxel> Slab<'static, V> {
    /// The background brick (no leaf, no tile).
    #[inline(always)]
    pub fn background() -> Self {
        Slab {
            v: std::slice::from_ref(V::background()),
            mask: 0,
        }
    }
}

#[derive(Debug)]
pub(super) struct Storage<V> {
    pub leaves: Vec<Leaf<V>>,
    /// Values of the 8³ tiles (slot | TILE_BIT) and their origins.
    pub tile8: Vec<(V, [i32; 3])>,
    pub bricks: FxMap<u32>,
    /// 128³ and 4096³ tiles, keyed by `origin >> log2`.
    pub tile128: FxMap<V>,
    pub tile4096: FxMap<V>,
    pub bbox: Option<([i32; 3], [i32; 3])>,
    /// `bricks` again as a flat table over the bricks' box (`bbox >> 3`,
    /// x fastest; `NO_BRICK` where none), when that box is small enough
    /// (`index_len`): an array read instead of a hash probe per lookup.
    pub index: Vec<u32>,
    pub index_lo: [i32; 3],
    pub index_dims: [u32; 3],
}

/// A slot of `Storage::index` holding no brick.
pub(super) const NO_BRICK: u32 = u32::MAX;

/// The bricks' box of a grid with active box `bbox` (inclusive, brick
/// coordinates) and the length of its flat index: 0 (hash only) when the
/// box holds over four slots per brick, where the table would outgrow the
/// hash map's ~17 bytes per brick.
pub(super) fn index_box(
    bbox: Option<([i32; 3], [i32; 3])>,
    bricks: usize,
) -> ([i32; 3], [u32; 3], usize) {
    let Some((lo, hi)) = bbox else {
        return ([0; 3], [0; 3], 0);
    };
    let (lo, hi) = (lo.map(|c| c >> 3), hi.map(|c| c >> 3));
    let dims = [0, 1, 2].map(|i| (hi[i] as i64 - lo[i] as i64 + 1) as u64);
    let n = dims.iter().product::<u64>();
    if bricks == 0 || n > 4 * bricks as u64 + 64 || n > u32::MAX as u64 {
        return ([0; 3], [0; 3], 0);
    }
    (lo, dims.map(|d| d as u32), n as usize)
}

/// Heap bytes of a storage with these container capacities (what
/// `memory_bytes` reports; `memory_estimate` predicts it from counts).
fn bytes_for<V>(
    leaves: usize,
    tile8: usize,
    bricks: usize,
    big_tiles: usize,
    index: usize,
) -> usize {
    // A hashbrown slot is the (key, value) pair plus one control byte.
    let entry = |sz: usize| sz + 1;
    // The grid's own handle (transforms + Arc), the same for both grid types.
    std::mem::size_of::<super::SparseGrid>()
        + std::mem::size_of::<Storage<V>>()
        + leaves * std::mem::size_of::<Leaf<V>>()
        + tile8 * std::mem::size_of::<(V, [i32; 3])>()
        + bricks * entry(std::mem::size_of::<(Key, u32)>())
        + big_tiles * entry(std::mem::size_of::<(Key, V)>())
        + index * std::mem::size_of::<u32>()
}

/// The bytes a grid of `leaves` leaves and `tile8`, `tile128`, `tile4096`
/// tiles and active box `bbox` will hold once built (the builder shrinks
/// every container to fit), so `murk info` can say it without building the
/// grid.
pub fn memory_estimate<V>(
    leaves: usize,
    tile8: usize,
    tile128: usize,
    tile4096: usize,
    bbox: Option<([i32; 3], [i32; 3])>,
) -> usize {
    let cap = |n: usize| FxMap::<u32>::with_capacity_and_hasher(n, Default::default()).capacity();
    bytes_for::<V>(
        leaves,
        tile8,
        cap(leaves + tile8),
        cap(tile128) + cap(tile4096),
        index_box(bbox, leaves + tile8).2,
    )
}

/// The eight corner values of a trilinear lookup from voxel (x, y, z)
/// (corner n at +(n & 1, n >> 1 & 1, n >> 2)), or the one value of the
/// constant brick that holds them all.
pub enum Gather<V> {
    Const(V),
    Mixed([V; 8]),
}

impl<V: Voxel> Storage<V> {
    /// `Gather` from voxel (x, y, z): one brick lookup when the corners
    /// share a brick (two in three lookups, inlined), else `corners_across`.
    #[inline(always)]
    pub fn corners(&self, x: i32, y: i32, z: i32) -> Gather<V> {
        if (x & 7) != 7 && (y & 7) != 7 && (z & 7) != 7 {
            return match self.brick(x >> 3, y >> 3, z >> 3) {
                BrickRef::Const(c) => Gather::Const(c),
                BrickRef::Leaf(v) => {
                    let o = leaf_offset(x, y, z);
                    // One bounds check for the eight loads, not eight.
                    let v = &v[o..o + 74];
                    Gather::Mixed([v[0], v[64], v[8], v[72], v[1], v[65], v[9], v[73]])
                }
            };
        }
        self.corners_across(x, y, z)
    }

    /// `corners` where they span 2, 4 or 8 bricks (corner n is +(n & 1,
    /// n >> 1 & 1, n >> 2) from (x, y, z)); out of line, so the common
    /// case stays small.
    #[inline(never)]
    fn corners_across(&self, x: i32, y: i32, z: i32) -> Gather<V> {
        let cross = ((x & 7) == 7) as usize
            | (((y & 7) == 7) as usize) << 1
            | (((z & 7) == 7) as usize) << 2;
        Gather::Mixed(across(x, y, z, cross, |b| self.slab(b[0], b[1], b[2])))
    }
}

/// The corners of cell (x, y, z) where they cross the brick faces `cross`
/// (bit 0: +x, 1: +y, 2: +z; corner n lies in the brick `n & cross` up
/// from the cell's), each brick from `slab`: the tree's (`corners_across`)
/// or an accessor's held bricks (`Accessor`).
#[inline(always)]
pub(super) fn across<'a, V: Voxel>(
    x: i32,
    y: i32,
    z: i32,
    cross: usize,
    mut slab: impl FnMut([i32; 3]) -> Slab<'a, V>,
) -> [V; 8] {
    let b = [x >> 3, y >> 3, z >> 3];
    match cross {
        // Across one face (nine in ten of these).
        1 => face::<V, 0>(slab(b), slab([b[0] + 1, b[1], b[2]]), x, y, z),
        2 => face::<V, 1>(slab(b), slab([b[0], b[1] + 1, b[2]]), x, y, z),
        4 => face::<V, 2>(slab(b), slab([b[0], b[1], b[2] + 1]), x, y, z),
        _ => {
            // One brick per corner, shared where corners differ only
            // along axes that stay in the brick.
            let mut bricks = [Slab::background(); 8];
            for n in (0..8).filter(|&n| n & cross == n) {
                let d = |a: usize| (n >> a & 1) as i32;
                bricks[n] = slab([b[0] + d(0), b[1] + d(1), b[2] + d(2)]);
            }
            std::array::from_fn(|n| {
                let s = bricks[n & cross];
                let (dx, dy, dz) = ((n & 1) as i32, (n >> 1 & 1) as i32, (n >> 2) as i32);
                s.v[leaf_offset(x + dx, y + dy, z + dz) & s.mask]
            })
        }
    }
}

/// The corners of cell (x, y, z) across the brick face up along axis `A`:
/// those with bit `1 << A` clear in `lo`, the cell's brick, the others in
/// `hi`, the next one, at the offset 8 strides back along `A`.
#[inline(always)]
fn face<V: Voxel, const A: usize>(
    lo: Slab<'_, V>,
    hi: Slab<'_, V>,
    x: i32,
    y: i32,
    z: i32,
) -> [V; 8] {
    let o = leaf_offset(x, y, z);
    let back = 8 * [64, 8, 1][A];
    std::array::from_fn(|n| {
        let off = o + (n & 1) * 64 + (n >> 1 & 1) * 8 + (n >> 2);
        if n >> A & 1 == 0 {
            lo.v[off & lo.mask]
        } else {
            hi.v[(off - back) & hi.mask]
        }
    })
}

impl<V: Voxel> Storage<V> {
    pub fn push_tile8(&mut self, origin: [i32; 3], v: V) {
        self.bricks
            .insert(Key::of(origin, 3), self.tile8.len() as u32 | TILE_BIT);
        self.tile8.push((v, origin));
    }

    pub fn compute_bbox(&self) -> Option<([i32; 3], [i32; 3])> {
        let mut lo = [i32::MAX; 3];
        let mut hi = [i32::MIN; 3];
        let mut grow = |a: [i32; 3], b: [i32; 3]| {
            for i in 0..3 {
                lo[i] = lo[i].min(a[i]);
                hi[i] = hi[i].max(b[i]);
            }
        };
        for l in &self.leaves {
            if let Some((a, b)) = mask_bbox(&l.mask) {
                grow(
                    [0, 1, 2].map(|i| l.origin[i] + a[i]),
                    [0, 1, 2].map(|i| l.origin[i] + b[i]),
                );
            }
        }
        for t in self.tiles() {
            let s = (1i32 << t.log2) - 1;
            grow(t.origin, t.origin.map(|c| c + s));
        }
        (lo[0] <= hi[0]).then_some((lo, hi))
    }

    /// Every constant tile, 8³ ones included.
    pub fn tiles(&self) -> Vec<Tile<V>> {
        let mut t: Vec<Tile<V>> = self
            .tile8
            .iter()
            .map(|(v, o)| Tile {
                origin: *o,
                log2: 3,
                value: *v,
            })
            .collect();
        for (log2, map) in [(7, &self.tile128), (12, &self.tile4096)] {
            for (k, v) in map.iter() {
                t.push(Tile {
                    origin: [k.0 << log2, k.1 << log2, k.2 << log2],
                    log2,
                    value: *v,
                });
            }
        }
        t
    }

    /// Active voxels (tiles count all the voxels they cover).
    pub fn active_count(&self) -> u64 {
        self.leaves.iter().map(Leaf::active_count).sum::<u64>()
            + self.tile8.len() as u64 * 512
            + self.tile128.len() as u64 * (1 << 21)
            + self.tile4096.len() as u64 * (1 << 36)
    }

    pub fn memory_bytes(&self) -> usize {
        bytes_for::<V>(
            self.leaves.capacity(),
            self.tile8.capacity(),
            self.bricks.capacity(),
            self.tile128.capacity() + self.tile4096.capacity(),
            self.index.capacity(),
        )
    }

    /// Fill `index` from `bricks` (after `bbox` is known).
    pub fn build_index(&mut self) {
        let (lo, dims, n) = index_box(self.bbox, self.bricks.len());
        self.index = vec![NO_BRICK; n];
        self.index.shrink_to_fit();
        (self.index_lo, self.index_dims) = (lo, dims);
        if n == 0 {
            return;
        }
        for (k, &slot) in self.bricks.iter() {
            let i = self
                .index_of(k.0, k.1, k.2)
                .expect("every brick is inside bbox >> 3");
            self.index[i] = slot;
        }
    }

    /// Position of brick `(bx, by, bz)` in `index`, if inside its box.
    #[inline(always)]
    fn index_of(&self, bx: i32, by: i32, bz: i32) -> Option<usize> {
        let [x0, y0, z0] = self.index_lo;
        let [dx, dy, dz] = self.index_dims;
        // Wrapping: a coordinate below the box becomes a huge u32.
        let (x, y, z) = (
            bx.wrapping_sub(x0) as u32,
            by.wrapping_sub(y0) as u32,
            bz.wrapping_sub(z0) as u32,
        );
        (x < dx && y < dy && z < dz)
            .then(|| ((z as usize * dy as usize + y as usize) * dx as usize) + x as usize)
    }

    /// The `bricks` slot of brick `(bx, by, bz)`, if any (inlined: one of
    /// these per trilinear lookup; the hash probe stays out of line).
    #[inline(always)]
    pub fn slot(&self, bx: i32, by: i32, bz: i32) -> Option<u32> {
        if self.index.is_empty() {
            self.hashed_slot(bx, by, bz)
        } else {
            // Every brick lies in the index's box: outside it, only tiles.
            self.index_of(bx, by, bz)
                .map(|i| self.index[i])
                .filter(|&s| s != NO_BRICK)
        }
    }

    /// `slot` for a grid too spread out for the flat index.
    #[inline(never)]
    fn hashed_slot(&self, bx: i32, by: i32, bz: i32) -> Option<u32> {
        self.bricks.get(&Key(bx, by, bz)).copied()
    }

    #[inline(always)]
    pub fn brick(&self, bx: i32, by: i32, bz: i32) -> BrickRef<'_, V> {
        if let Some(slot) = self.slot(bx, by, bz) {
            return if slot & TILE_BIT == 0 {
                BrickRef::Leaf(&self.leaves[slot as usize].values)
            } else {
                BrickRef::Const(self.tile8[(slot & !TILE_BIT) as usize].0)
            };
        }
        // Most grids have no larger tiles: background, without the call.
        if self.tile128.is_empty() && self.tile4096.is_empty() {
            return BrickRef::Const(V::default());
        }
        BrickRef::Const(*self.tile_value(bx, by, bz))
    }

    /// `brick` as a `Slab` (the constant by reference, where it is stored).
    #[inline(always)]
    pub fn slab(&self, bx: i32, by: i32, bz: i32) -> Slab<'_, V> {
        let c = match self.slot(bx, by, bz) {
            Some(slot) if slot & TILE_BIT == 0 => {
                return Slab {
                    v: &self.leaves[slot as usize].values,
                    mask: LEAF_VOXELS - 1,
                }
            }
            Some(slot) => &self.tile8[(slot & !TILE_BIT) as usize].0,
            None if self.tile128.is_empty() && self.tile4096.is_empty() => V::background(),
            None => self.tile_value(bx, by, bz),
        };
        Slab {
            v: std::slice::from_ref(c),
            mask: 0,
        }
    }

    /// The value of a brick no leaf or 8³ tile holds: its 128³ or 4096³
    /// tile's, else the background (out of line: lookups in a dense grid's
    /// interior never get here).
    #[inline(never)]
    fn tile_value(&self, bx: i32, by: i32, bz: i32) -> &V {
        (self.tile128.get(&Key(bx >> 4, by >> 4, bz >> 4)))
            .or_else(|| self.tile4096.get(&Key(bx >> 9, by >> 9, bz >> 9)))
            .unwrap_or(V::background())
    }
}

/// Inclusive box of the set bits of a leaf mask, in leaf coordinates:
/// word w holds x = w, and bit b of a word is y = b / 8, z = b % 8.
pub fn mask_bbox(m: &[u64; 8]) -> Option<([i32; 3], [i32; 3])> {
    let x0 = m.iter().position(|w| *w != 0)? as i32;
    let x1 = m.iter().rposition(|w| *w != 0)? as i32;
    let yz = m.iter().fold(0u64, |a, w| a | w);
    let ys = (0..8).filter(|y| yz >> (8 * y) & 0xff != 0);
    let (y0, y1) = (ys.clone().min()?, ys.max()?);
    let zs = (0..8).fold(0u64, |a, y| a | (yz >> (8 * y)) & 0xff);
    let (z0, z1) = (zs.trailing_zeros() as i32, 63 - zs.leading_zeros() as i32);
    Some(([x0, y0, z0], [x1, y1, z1]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mask_bbox_matches_a_scan_of_the_bits() {
        let mut h = 0x2545_f491_4f6c_dd1du64;
        for _ in 0..200 {
            let mut m = [0u64; 8];
            for _ in 0..(h % 5) {
                h ^= h << 13;
                h ^= h >> 7;
                h ^= h << 17;
                let o = (h % 512) as usize;
                m[o >> 6] |= 1 << (o & 63);
            }
            let mut want: Option<([i32; 3], [i32; 3])> = None;
            for o in (0..512).filter(|o| m[o >> 6] >> (o & 63) & 1 == 1) {
                let p = [(o >> 6) as i32, (o >> 3 & 7) as i32, (o & 7) as i32];
                let (a, b) = want.get_or_insert((p, p));
                for i in 0..3 {
                    a[i] = a[i].min(p[i]);
                    b[i] = b[i].max(p[i]);
                }
            }
            assert_eq!(mask_bbox(&m), want, "{m:?}");
        }
    }
}
