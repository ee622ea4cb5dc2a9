//! OpenVDB writer: one float fog-volume grid, file format 224,
//! Tree_float_5_4_3 (root → internal 32³ → internal 16³ → 8³ leaves).
//!
//! Layout follows OpenVDB's io/Archive.cc (header, descriptor, metadata,
//! transform), tree/RootNode.h and InternalNode.h (writeTopology) and
//! LeafNode.h (writeBuffers), with io/Compression.h's writeCompressedValues.
//! Every node is written with metadata byte 0 (NO_MASK_OR_INACTIVE_VALS) and
//! ACTIVE_MASK compression: only active values are stored, inactive ones
//! read back as the background, 0.

use std::collections::BTreeMap;
use std::path::Path;

use crate::error::{Error, Result};
use crate::volume::sparse::{Leaf, LEAF_VOXELS};
use crate::volume::SparseGrid;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Compression {
    /// Active values stored raw.
    None,
    /// Active values zlib-compressed (OpenVDB COMPRESS_ZIP).
    Zip,
}

const FILE_VERSION: u32 = 224;
const MAGIC: i64 = 0x5644_4220;
const ACTIVE_MASK: u32 = 2;
const ZIP: u32 = 1;

/// Internal node 4 (16³ children of 8³): tiles and leaves by slot.
#[derive(Default)]
struct N4<'a> {
    tiles: BTreeMap<usize, f32>,
    leaves: BTreeMap<usize, (&'a Leaf, [u64; 8])>,
}

/// Internal node 5 (32³ children of 128³).
#[derive(Default)]
struct N5<'a> {
    tiles: BTreeMap<usize, f32>,
    children: BTreeMap<usize, N4<'a>>,
}

fn slot(p: [i32; 3], child_log2: u32, log2: u32) -> usize {
    let m = (1 << (child_log2 + log2)) - 1;
    let f = |c: i32| ((c & m) >> child_log2) as usize;
    (f(p[0]) << (2 * log2)) | (f(p[1]) << log2) | f(p[2])
}

struct Out {
    b: Vec<u8>,
    zip: bool,
}

impl Out {
    fn bytes(&mut self, v: &[u8]) {
        self.b.extend_from_slice(v);
    }
    fn u32(&mut self, v: u32) {
        self.bytes(&v.to_le_bytes());
    }
    fn i64(&mut self, v: i64) {
        self.bytes(&v.to_le_bytes());
    }
    fn string(&mut self, s: &str) {
        self.u32(s.len() as u32);
        self.bytes(s.as_bytes());
    }
    fn vec3i(&mut self, v: [i32; 3]) {
        v.iter().for_each(|c| self.u32(*c as u32));
    }
    fn vec3d(&mut self, v: [f64; 3]) {
        v.iter().for_each(|c| self.bytes(&c.to_le_bytes()));
    }
    fn mask(&mut self, words: &[u64]) {
        words.iter().for_each(|w| self.bytes(&w.to_le_bytes()));
    }
    fn meta(&mut self, name: &str, ty: &str, data: &[u8]) {
        self.string(name);
        self.string(ty);
        self.u32(data.len() as u32);
        self.bytes(data);
    }
    /// writeCompressedValues with metadata 0: the active values only;
    /// zlib via zipToStream (negative size = stored raw when not smaller).
    fn values(&mut self, active: &[f32]) {
        self.b.push(0);
        let raw: Vec<u8> = active.iter().flat_map(|v| v.to_le_bytes()).collect();
        if self.zip {
            // miniz_oxide itself, not flate2: a dependency that turns on
            // flate2's zlib-rs backend (openusd's zip) would change the bytes.
            let zipped = miniz_oxide::deflate::compress_to_vec_zlib(&raw, 6);
            if !raw.is_empty() && zipped.len() < raw.len() {
                self.i64(zipped.len() as i64);
                self.bytes(&zipped);
                return;
            }
            self.i64(-(raw.len() as i64));
        }
        self.bytes(&raw);
    }
}

/// Child mask, value mask and active values of one internal node.
fn internal_masks(
    n: usize,
    children: impl Iterator<Item = usize>,
    tiles: &BTreeMap<usize, f32>,
) -> (Vec<u64>, Vec<u64>, Vec<f32>) {
    let mut cm = vec![0u64; n / 64];
    let mut vm = vec![0u64; n / 64];
    for i in children {
        cm[i / 64] |= 1 << (i % 64);
    }
    for i in tiles.keys() {
        vm[i / 64] |= 1 << (i % 64);
    }
    (cm, vm, tiles.values().copied().collect())
}

/// Write `grid` as a single-grid OpenVDB file. The transform must be a
/// per-axis scale plus translation (OpenVDB ScaleTranslateMap).
pub fn write_vdb(
    path: impl AsRef<Path>,
    grid_name: &str,
    grid: &SparseGrid,
    compression: Compression,
) -> Result<()> {
    let path = path.as_ref();
    let m = grid.index_to_world;
    let c = m.matrix3.to_cols_array();
    if [c[1], c[2], c[3], c[5], c[6], c[7]]
        .iter()
        .any(|v| *v != 0.0)
        || [c[0], c[4], c[8]].contains(&0.0)
    {
        return Err(Error::invalid(
            path,
            "transform",
            "only axis-aligned scale + translation can be written (ScaleTranslateMap)",
        ));
    }
    let s = [c[0] as f64, c[4] as f64, c[8] as f64];
    let t = m.translation.to_array().map(|v| v as f64);

    // Sort into the tree; BTreeMap keeps OpenVDB's read order (Coord <).
    let mut root: BTreeMap<[i32; 3], N5> = BTreeMap::new();
    let mut root_tiles: BTreeMap<[i32; 3], f32> = BTreeMap::new();
    let key = |p: [i32; 3]| p.map(|c| c & !4095);
    let mut active = 0u64;
    for l in grid.leaves() {
        let mut mask = [0u64; 8];
        for (o, v) in l.values.iter().enumerate() {
            if *v != 0.0 && l.is_active(o) {
                mask[o >> 6] |= 1 << (o & 63);
                active += 1;
            }
        }
        if mask.iter().any(|w| *w != 0) {
            let n5 = root.entry(key(l.origin)).or_default();
            let n4 = n5.children.entry(slot(l.origin, 7, 5)).or_default();
            n4.leaves.insert(slot(l.origin, 3, 4), (l, mask));
        }
    }
    for tile in grid.tiles().into_iter().filter(|t| t.value != 0.0) {
        active += tile.voxels();
        match tile.log2 {
            3 => drop(
                root.entry(key(tile.origin))
                    .or_default()
                    .children
                    .entry(slot(tile.origin, 7, 5))
                    .or_default()
                    .tiles
                    .insert(slot(tile.origin, 3, 4), tile.value),
            ),
            7 => drop(
                root.entry(key(tile.origin))
                    .or_default()
                    .tiles
                    .insert(slot(tile.origin, 7, 5), tile.value),
            ),
            _ => drop(root_tiles.insert(tile.origin, tile.value)),
        }
    }

    let mut o = Out {
        b: Vec::new(),
        zip: compression == Compression::Zip,
    };
    o.i64(MAGIC);
    o.u32(FILE_VERSION);
    o.u32(10); // library version written against: OpenVDB 10.0
    o.u32(0);
    o.b.push(1); // has grid offsets
    o.bytes(uuid(grid, grid_name).as_bytes());
    o.u32(1); // file metadata
    o.meta("creator", "string", b"murk");
    o.u32(1); // grid count
              // OpenVDB suffixes an empty name with "\x1e0" (Archive::write).
    o.string(if grid_name.is_empty() {
        "\x1e0"
    } else {
        grid_name
    });
    o.string("Tree_float_5_4_3");
    o.string(""); // instance parent
    let offsets_at = o.b.len();
    o.bytes(&[0; 24]);
    let grid_pos = o.b.len();
    o.u32(ACTIVE_MASK | if o.zip { ZIP } else { 0 });
    let (lo, hi) = grid.index_bbox().unwrap_or(([0; 3], [-1; 3]));
    let b3 = |v: [i32; 3]| v.iter().flat_map(|c| c.to_le_bytes()).collect::<Vec<u8>>();
    o.u32(7);
    o.meta("class", "string", b"fog volume");
    o.meta("file_bbox_max", "vec3i", &b3(hi));
    o.meta("file_bbox_min", "vec3i", &b3(lo));
    o.meta(
        "file_mem_bytes",
        "int64",
        &(grid.memory_bytes() as i64).to_le_bytes(),
    );
    o.meta("file_voxel_count", "int64", &(active as i64).to_le_bytes());
    o.meta("is_saved_as_half_float", "bool", &[0]);
    o.meta("name", "string", grid_name.as_bytes());
    // ScaleTranslateMap::write: translation, scale, voxel size, 1/s, 1/s², 1/(2s).
    o.string("ScaleTranslateMap");
    o.vec3d(t);
    o.vec3d(s);
    o.vec3d(s.map(f64::abs));
    o.vec3d(s.map(|v| 1.0 / v));
    o.vec3d(s.map(|v| 1.0 / (v * v)));
    o.vec3d(s.map(|v| 0.5 / v));
    // Tree::writeTopology: buffer count, then RootNode::writeTopology.
    o.u32(1);
    o.u32(0f32.to_bits()); // background
    o.u32(root_tiles.len() as u32);
    o.u32(root.len() as u32);
    for (origin, v) in &root_tiles {
        o.vec3i(*origin);
        o.u32(v.to_bits());
        o.b.push(1);
    }
    for (origin, n5) in &root {
        o.vec3i(*origin);
        let (cm, vm, vals) = internal_masks(1 << 15, n5.children.keys().copied(), &n5.tiles);
        o.mask(&cm);
        o.mask(&vm);
        o.values(&vals);
        for n4 in n5.children.values() {
            let (cm, vm, vals) = internal_masks(1 << 12, n4.leaves.keys().copied(), &n4.tiles);
            o.mask(&cm);
            o.mask(&vm);
            o.values(&vals);
            for (_, mask) in n4.leaves.values() {
                o.mask(mask);
            }
        }
    }
    let block_pos = o.b.len();
    // LeafNode::writeBuffers, in the same order: mask, then the values.
    for n5 in root.values() {
        for n4 in n5.children.values() {
            for (leaf, mask) in n4.leaves.values() {
                o.mask(mask);
                let vals: Vec<f32> = (0..LEAF_VOXELS)
                    .filter(|i| mask[i >> 6] >> (i & 63) & 1 == 1)
                    .map(|i| leaf.values[i])
                    .collect();
                o.values(&vals);
            }
        }
    }
    let end_pos = o.b.len();
    for (k, v) in [grid_pos, block_pos, end_pos].iter().enumerate() {
        o.b[offsets_at + 8 * k..offsets_at + 8 * k + 8].copy_from_slice(&(*v as i64).to_le_bytes());
    }

    crate::fs::write_atomic(path, &o.b)
}

/// A UUID-shaped tag from an FNV-1a hash of the content (deterministic
/// output; the tag only has to look like a UUID to OpenVDB).
fn uuid(grid: &SparseGrid, name: &str) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |b: &[u8]| {
        b.iter()
            .for_each(|x| h = (h ^ *x as u64).wrapping_mul(0x100_0000_01b3))
    };
    eat(name.as_bytes());
    for l in grid.leaves() {
        l.origin.iter().for_each(|c| eat(&c.to_le_bytes()));
        l.values.iter().for_each(|v| eat(&v.to_le_bytes()));
    }
    let h2 = h.rotate_left(29).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    let x = format!("{h:016x}{h2:016x}");
    format!(
        "{}-{}-{}-{}-{}",
        &x[0..8],
        &x[8..12],
        &x[12..16],
        &x[16..20],
        &x[20..32]
    )
}
