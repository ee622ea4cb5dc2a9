//! Walking one grid's tree straight from the file: the topology (root
//! tiles and children, internal-node masks and tile values, leaf masks),
//! then the leaf buffers, one node at a time, handed to a `Sink`. Nothing
//! holds the tree: the walk keeps the leaf masks (76 bytes a leaf) until
//! their buffers arrive, and one node's values at a time.
//!
//! Layout (OpenVDB tree/Tree.h `readTopology`/`readBuffers`, tree/RootNode.h
//! `readTopology`, tree/InternalNode.h `readTopology`, tree/LeafNode.h
//! `readTopology`/`readBuffers`). The 5-4-3 configuration: a root of
//! 4096³ children (log2 5 + 4 + 3 = 12), internal nodes of 32³ and 16³
//! slots, 8³ leaves. A slot's offset is (x·N + y)·N + z, N the slots per
//! axis (InternalNode::coordToOffset).

use rayon::prelude::*;
use serde::Serialize;

use super::block::{self, ones, Layout, Scratch, Value};
use super::scan::{GridScan, V_NODE_MASK_COMPRESSION};
use super::source::{Src, R};
use crate::volume::sparse::{mask_bbox, LEAF_VOXELS};

/// What the walk hands out, in the file's order.
pub trait Sink<V> {
    /// A non-child slot of side `1 << log2` (3, 7: internal-node tiles;
    /// 12: root tiles), active or not, with its value.
    fn tile(&mut self, origin: [i32; 3], log2: u32, value: V, active: bool);
    /// A leaf: its active mask and all 512 values (inactive ones as the
    /// file rebuilds them: ±background or the stored inactive values).
    fn leaf(&mut self, origin: [i32; 3], mask: &[u64; 8], values: &[V; LEAF_VOXELS]);
    /// The number of leaves, once the topology is read, before any leaf.
    fn leaves_ahead(&mut self, _n: u64) {}
}

/// Node counts and OpenVDB's own figures (activeVoxelCount,
/// evalActiveVoxelBoundingBox), from the masks alone.
#[derive(Clone, Debug, Default, Serialize, PartialEq)]
pub struct Counts {
    pub root_tiles: u64,
    /// Internal nodes of 32³ slots (root children) and of 16³ slots.
    pub internal_32: u64,
    pub internal_16: u64,
    pub leaves: u64,
    /// Active tiles at any level, and per level (8³, 128³, 4096³).
    pub active_tiles: u64,
    pub active_tiles_by_level: [u64; 3],
    pub active_voxels: u64,
    #[serde(skip)]
    pub bbox: Option<([i32; 3], [i32; 3])>,
}

impl Counts {
    pub(crate) fn grow(&mut self, lo: [i32; 3], hi: [i32; 3]) {
        let b = self.bbox.get_or_insert((lo, hi));
        for i in 0..3 {
            b.0[i] = b.0[i].min(lo[i]);
            b.1[i] = b.1[i].max(hi[i]);
        }
    }
    pub(crate) fn active_tile(&mut self, o: [i32; 3], log2: u32) {
        self.active_tiles += 1;
        self.active_tiles_by_level[match log2 {
            3 => 0,
            7 => 1,
            _ => 2,
        }] += 1;
        self.active_voxels += 1u64 << (3 * log2);
        self.grow(o, o.map(|c| c + (1 << log2) - 1));
    }
}

pub struct Walked {
    pub counts: Counts,
    /// Empty half-float blocks (see `block::read`), for the vdb-rs reference.
    pub empty_half: Vec<u64>,
}

struct Walker<'c, 'a, 'k, V> {
    c: &'c mut Src<'a>,
    l: Layout,
    bg: V,
    sink: Option<&'k mut dyn Sink<V>>,
    counts: Counts,
    empty_half: Vec<u64>,
    /// Leaf origins and masks, in topology order.
    leaves: Vec<([i32; 3], [u64; 8])>,
    scratch: Scratch<V>,
    vals: Vec<V>,
}

fn iter_ones(m: &[u64]) -> impl Iterator<Item = usize> + '_ {
    m.iter().enumerate().flat_map(|(i, &w)| {
        let mut b = w;
        std::iter::from_fn(move || {
            (b != 0).then(|| {
                let k = b.trailing_zeros() as usize;
                b &= b - 1;
                i * 64 + k
            })
        })
    })
}

/// Leaves decoded together: their blocks are found in file order, then
/// decompressed in parallel (2 MB of f32 values, 6 MB of vec3).
const LEAF_BATCH: usize = 1024;

impl<V: Value> Walker<'_, '_, '_, V> {
    /// LeafNode::readBuffers of `batch`, in file order. The blocks are
    /// first found and size-checked one after the other (headers only),
    /// then decoded in parallel from the batch's bytes, and handed to the
    /// sink in file order: the same nodes, the same errors first, whatever
    /// the thread count.
    fn leaf_batch(&mut self, batch: &[&([i32; 3], [u64; 8])], version: u32) -> R<()> {
        let w = "leaf buffer";
        let start = self.c.pos();
        let mut spans = Vec::with_capacity(batch.len());
        for (_, m) in batch {
            // A copy of the value mask, which a seekable reader skips
            // (keeping the topology's), then before format 222 the origin
            // and a buffer count.
            self.c.skip(64, w)?;
            if version < V_NODE_MASK_COMPRESSION {
                self.c.skip(12, w)?;
                if self.c.u8(w)? != 1 {
                    return Err(format!("{w}: multi-buffer leaves are not supported"));
                }
            }
            let a = self.c.pos();
            block::read::<V>(
                self.c,
                &self.l,
                LEAF_VOXELS,
                m,
                self.bg,
                None,
                &mut self.empty_half,
                w,
            )?;
            spans.push((a - start) as usize..(self.c.pos() - start) as usize);
        }
        if self.sink.is_none() {
            return Ok(());
        }
        let end = self.c.pos();
        self.c.seek(start, w)?;
        let (l, bg) = (self.l, self.bg);
        let bytes = self.c.take(end - start, w)?;
        let decoded: Vec<R<[V; LEAF_VOXELS]>> = spans
            .par_iter()
            .zip(batch.par_iter())
            .map_init(Scratch::default, |s, (span, (_, m))| {
                let mut src = Src::mem(&bytes[span.clone()]);
                let mut vals = [V::default(); LEAF_VOXELS];
                // Empty half blocks were counted by the checking pass.
                let mut empty = Vec::new();
                let out = Some((&mut vals[..], s));
                block::read(&mut src, &l, LEAF_VOXELS, m, bg, out, &mut empty, w)?;
                Ok(vals)
            })
            .collect();
        let sink = self.sink.as_deref_mut().expect("checked above");
        for ((o, m), vals) in batch.iter().zip(decoded) {
            sink.leaf(*o, m, &vals?);
        }
        Ok(())
    }

    /// InternalNode::readTopology of a node with `1 << 3·log2` slots.
    fn internal(&mut self, origin: [i32; 3], log2: u32) -> R<()> {
        let w = if log2 == 5 {
            "internal node (32³)"
        } else {
            "internal node (16³)"
        };
        let n = 1usize << (3 * log2);
        let slot_log2 = if log2 == 5 { 7 } else { 3 };
        let (mut child, mut vmask) = (Vec::new(), Vec::new());
        self.c.mask_into(&mut child, n, w)?;
        self.c.mask_into(&mut vmask, n, w)?;
        let at = |slot: usize| -> [i32; 3] {
            let s = [
                slot >> (2 * log2),
                (slot >> log2) & ((1 << log2) - 1),
                slot & ((1 << log2) - 1),
            ];
            [0, 1, 2].map(|i| origin[i] + ((s[i] as i32) << slot_log2))
        };
        let is_child = |i: usize| child[i >> 6] >> (i & 63) & 1 == 1;
        // Before file format 222 only the non-child slots' values are stored.
        let old = self.l.version < V_NODE_MASK_COMPRESSION;
        let num = if old { n - ones(&child) as usize } else { n };
        let decode = self.sink.is_some();
        let mut vals = std::mem::take(&mut self.vals);
        vals.resize(num, V::default());
        block::read(
            self.c,
            &self.l,
            num,
            &vmask,
            self.bg,
            decode.then_some((&mut vals[..], &mut self.scratch)),
            &mut self.empty_half,
            w,
        )?;
        if let Some(sink) = self.sink.as_deref_mut() {
            for (k, slot) in (0..n).filter(|i| !is_child(*i)).enumerate() {
                let v = vals[if old { k } else { slot }];
                sink.tile(
                    at(slot),
                    slot_log2,
                    v,
                    vmask[slot >> 6] >> (slot & 63) & 1 == 1,
                );
            }
        }
        self.vals = vals;
        for slot in iter_ones(&vmask).filter(|i| !is_child(*i)) {
            self.counts.active_tile(at(slot), slot_log2);
        }
        for slot in iter_ones(&child) {
            let o = at(slot);
            if log2 == 5 {
                self.counts.internal_16 += 1;
                self.internal(o, 4)?;
            } else {
                // LeafNode::readTopology: the value mask only.
                let m = self.c.leaf_mask("leaf topology")?;
                self.counts.leaves += 1;
                self.counts.active_voxels += ones(&m);
                if let Some((a, b)) = mask_bbox(&m) {
                    self.counts.grow(
                        [0, 1, 2].map(|i| o[i] + a[i]),
                        [0, 1, 2].map(|i| o[i] + b[i]),
                    );
                }
                self.leaves.push((o, m));
            }
        }
        Ok(())
    }
}

/// Walk grid `g` of a file of format `version`. With a sink, every node is
/// decoded into it (`V` must have the grid's component count); without,
/// the walk only checks every size and counts.
pub fn walk<V: Value>(
    c: &mut Src,
    version: u32,
    g: &GridScan,
    sink: Option<&mut dyn Sink<V>>,
) -> R<Walked> {
    let kind = g
        .kind
        .ok_or_else(|| format!("tree type {} cannot be walked", g.grid_type))?;
    if sink.is_some() && kind.comps != V::COMPS {
        return Err(format!(
            "{} is not a {}-component grid",
            g.grid_type,
            V::COMPS
        ));
    }
    let at = g.topology_at.ok_or_else(|| match &g.transform {
        Err(e) => e.clone(),
        Ok(_) => "no topology".to_string(),
    })?;
    c.seek(at, "tree topology")?;
    let l = Layout {
        version,
        compression: g.compression,
        stored: kind.stored(g.half()),
        full: kind.scalar,
        comps: kind.comps,
    };
    let w = "tree topology";
    let buffers = c.u32(w)?;
    if buffers != 1 {
        return Err(format!("{w}: {buffers} buffers (only 1 is supported)"));
    }
    let full = kind.full_bytes();
    let mut bg = [V::default()];
    V::fill(kind.scalar, c.take(full, w)?, &mut bg);
    let tiles = c.u32(w)? as u64;
    let children = c.u32(w)? as u64;
    c.need(tiles * (12 + full + 1), w)?;
    // A root child is at least its origin and two 4 KiB masks.
    c.need(children * (12 + 8192), w)?;
    let mut wk = Walker {
        c,
        l,
        bg: bg[0],
        sink,
        counts: Counts::default(),
        empty_half: Vec::new(),
        leaves: Vec::new(),
        scratch: Scratch::default(),
        vals: Vec::new(),
    };
    for _ in 0..tiles {
        let o = wk.c.vec3i(w)?.map(|c| c & !4095);
        let mut v = [V::default()];
        V::fill(kind.scalar, wk.c.take(full, w)?, &mut v);
        let active = wk.c.u8(w)? != 0;
        wk.counts.root_tiles += 1;
        if active {
            wk.counts.active_tile(o, 12);
        }
        if let Some(s) = wk.sink.as_deref_mut() {
            s.tile(o, 12, v[0], active);
        }
    }
    // RootNode keeps its children in a map ordered by origin (Coord's <)
    // and reads their buffers in that order, whatever the file's order.
    let mut roots: Vec<([i32; 3], std::ops::Range<usize>)> = Vec::new();
    for _ in 0..children {
        let o = wk.c.vec3i(w)?;
        if o.iter().any(|c| c & 4095 != 0) {
            return Err(format!(
                "{w}: root child origin {o:?} is not a multiple of 4096"
            ));
        }
        let first = wk.leaves.len();
        wk.counts.internal_32 += 1;
        wk.internal(o, 5)?;
        roots.push((o, first..wk.leaves.len()));
    }
    roots.sort_by_key(|r| r.0);
    if let Some(d) = roots.windows(2).find(|p| p[0].0 == p[1].0) {
        return Err(format!("{w}: two root children at {:?}", d[0].0));
    }
    if let Some(s) = wk.sink.as_deref_mut() {
        s.leaves_ahead(wk.leaves.len() as u64);
    }
    wk.c.seek(g.blocks_at, "grid blocks")?;
    let leaves = std::mem::take(&mut wk.leaves);
    let order: Vec<&([i32; 3], [u64; 8])> = roots
        .into_iter()
        .flat_map(|(_, r)| leaves[r].iter())
        .collect();
    for batch in order.chunks(LEAF_BATCH) {
        wk.leaf_batch(batch, version)?;
    }
    if wk.c.pos() > g.end_at {
        return Err(format!(
            "grid data runs to offset {}, past the grid's end {}",
            wk.c.pos(),
            g.end_at
        ));
    }
    Ok(Walked {
        counts: wk.counts,
        empty_half: wk.empty_half,
    })
}
