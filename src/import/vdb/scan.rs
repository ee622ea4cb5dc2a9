//! Bounds-checked walk over an OpenVDB file, done before vdb-rs reads it.
//!
//! vdb-rs trusts every length in the file: a corrupt size allocates
//! gigabytes (an abort, not a catchable panic) or indexes out of range. This
//! walk follows exactly the layout vdb-rs reads (OpenVDB io/Compression.cc,
//! tree/RootNode.h, InternalNode.h, LeafNode.h) and checks each length
//! against the bytes left, so that vdb-rs only ever sees consistent sizes.
//! It also records what vdb-rs drops: the background and the root tiles.

use std::collections::HashMap;

pub const MAGIC: i64 = 0x5644_4220; // " BDV" little-endian
const V_GRID_INSTANCING: u32 = 216;
const V_BOOST_UUID: u32 = 218;
const V_SELECTIVE_COMPRESSION: u32 = 220;
pub const V_NODE_MASK_COMPRESSION: u32 = 222;

const ZIP: u32 = 1;
const ACTIVE_MASK: u32 = 2;
const BLOSC: u32 = 4;

/// Metadata values murk looks at; everything else is skipped.
#[derive(Clone, Debug, PartialEq)]
pub enum Meta {
    Str(String),
    Bool(bool),
    I64(i64),
    Vec3i([i32; 3]),
    Other,
}

#[derive(Clone, Debug)]
pub struct GridScan {
    pub name: String,
    pub grid_type: String,
    pub compression: u32,
    pub meta: HashMap<String, Meta>,
    pub map: String,
    /// Background as stored (f32 bits for float grids).
    pub background: u32,
    /// Root tiles: origin, value bits, active.
    pub root_tiles: Vec<([i32; 3], u32, bool)>,
    pub leaves: u64,
    /// Where this grid's (grid, block, end) offsets are stored.
    pub offsets_at: usize,
}

impl GridScan {
    pub fn half(&self) -> bool {
        self.meta.get("is_saved_as_half_float") == Some(&Meta::Bool(true))
    }
    pub fn class(&self) -> &str {
        match self.meta.get("class") {
            Some(Meta::Str(s)) => s,
            _ => "unknown",
        }
    }
    /// Float grids, the only kind murk reads (half storage included).
    pub fn is_float(&self) -> bool {
        self.grid_type.starts_with("Tree_float_5_4_3")
    }
}

#[derive(Debug)]
pub struct FileScan {
    pub version: u32,
    pub grids: Vec<GridScan>,
    /// Positions where vdb-rs expects an 8-byte size that OpenVDB omits:
    /// half-float blocks with no values (io::HalfWriter writes nothing for
    /// count 0; vdb-rs always reads a size). See `normalized`.
    pub inserts: Vec<usize>,
}

struct Cur<'a> {
    b: &'a [u8],
    pos: usize,
    inserts: Vec<usize>,
}

type R<T> = std::result::Result<T, String>;

impl<'a> Cur<'a> {
    fn take(&mut self, n: u64, what: &str) -> R<&'a [u8]> {
        let left = (self.b.len() - self.pos) as u64;
        if n > left {
            return Err(format!(
                "{what} needs {n} bytes at offset {}, only {left} left (truncated file?)",
                self.pos
            ));
        }
        let s = &self.b[self.pos..self.pos + n as usize];
        self.pos += n as usize;
        Ok(s)
    }
    fn u8(&mut self, w: &str) -> R<u8> {
        Ok(self.take(1, w)?[0])
    }
    fn u32(&mut self, w: &str) -> R<u32> {
        Ok(u32::from_le_bytes(self.take(4, w)?.try_into().unwrap()))
    }
    fn i32(&mut self, w: &str) -> R<i32> {
        Ok(self.u32(w)? as i32)
    }
    fn u64(&mut self, w: &str) -> R<u64> {
        Ok(u64::from_le_bytes(self.take(8, w)?.try_into().unwrap()))
    }
    fn vec3i(&mut self, w: &str) -> R<[i32; 3]> {
        Ok([self.i32(w)?, self.i32(w)?, self.i32(w)?])
    }
    fn string(&mut self, w: &str) -> R<String> {
        let n = self.u32(w)?;
        Ok(String::from_utf8_lossy(self.take(n as u64, w)?).into_owned())
    }
    fn seek(&mut self, pos: u64, w: &str) -> R<()> {
        if pos > self.b.len() as u64 {
            return Err(format!(
                "{w} offset {pos} is past the end ({} bytes)",
                self.b.len()
            ));
        }
        self.pos = pos as usize;
        Ok(())
    }
    fn mask(&mut self, bits: usize, w: &str) -> R<Vec<u64>> {
        let raw = self.take(bits as u64 / 8, w)?;
        Ok(raw
            .chunks_exact(8)
            .map(|c| u64::from_le_bytes(c.try_into().unwrap()))
            .collect())
    }
}

fn ones(m: &[u64]) -> u64 {
    m.iter().map(|w| w.count_ones() as u64).sum()
}

fn metadata(c: &mut Cur, what: &str) -> R<HashMap<String, Meta>> {
    let n = c.u32(what)?;
    let mut out = HashMap::new();
    for _ in 0..n {
        let name = c.string(what)?;
        let ty = c.string(what)?;
        let len = c.u32(what)? as u64;
        // Same per-type reads as vdb-rs (it ignores `len` for fixed types).
        let v = match ty.as_str() {
            "string" => Meta::Str(String::from_utf8_lossy(c.take(len, what)?).into_owned()),
            "bool" => Meta::Bool(c.u8(what)? != 0),
            "int32" | "float" => {
                c.take(4, what)?;
                Meta::Other
            }
            "int64" => Meta::I64(c.u64(what)? as i64),
            "vec3i" => Meta::Vec3i(c.vec3i(what)?),
            _ => {
                c.take(len, what)?;
                Meta::Other
            }
        };
        out.insert(name, v);
    }
    Ok(out)
}

/// One `readCompressedValues` block as vdb-rs reads it.
fn values(c: &mut Cur, ver: u32, comp: u32, elem: u64, num: u64, vmask: &[u64], w: &str) -> R<()> {
    let mut meta = 6; // NO_MASK_AND_ALL_VALS
    if ver >= V_NODE_MASK_COMPRESSION {
        meta = c.u8(w)?;
        if meta > 6 {
            return Err(format!("{w}: invalid node metadata {meta}"));
        }
    }
    // Inactive values are stored as full floats even with half storage.
    match meta {
        2 | 4 => drop(c.take(4, w)?),
        5 => drop(c.take(8, w)?),
        _ => {}
    }
    if matches!(meta, 3..=5) {
        c.take(num / 8, w)?;
    }
    let count = if comp & ACTIVE_MASK != 0 && meta != 6 && ver >= V_NODE_MASK_COMPRESSION {
        ones(vmask)
    } else {
        num
    };
    let want = count * elem;
    if comp & (BLOSC | ZIP) != 0 && elem == 2 && count == 0 {
        c.inserts.push(c.pos);
    } else if comp & (BLOSC | ZIP) != 0 {
        let n = c.u64(w)? as i64;
        if n <= 0 {
            if n.unsigned_abs() != want {
                return Err(format!("{w}: {} raw bytes where {want} are expected", -n));
            }
            c.take(want, w)?;
        } else {
            let data = c.take(n as u64, w)?;
            if comp & BLOSC != 0 && count > 0 {
                if data.len() < 16 {
                    return Err(format!("{w}: blosc block of {} bytes", data.len()));
                }
                let nbytes = u32::from_le_bytes(data[4..8].try_into().unwrap()) as u64;
                let cbytes = u32::from_le_bytes(data[12..16].try_into().unwrap()) as u64;
                if nbytes != want || cbytes != n as u64 {
                    return Err(format!(
                        "{w}: blosc header says {nbytes} bytes from {cbytes}, expected {want} from {n}"
                    ));
                }
            }
        }
    } else {
        c.take(want, w)?;
    }
    Ok(())
}

fn internal(c: &mut Cur, g: &GridScan, ver: u32, log2: u32, w: &str) -> R<Vec<u64>> {
    let n = 1usize << (3 * log2);
    let child = c.mask(n, w)?;
    let vmask = c.mask(n, w)?;
    let num = if ver < V_NODE_MASK_COMPRESSION {
        n as u64 - ones(&child)
    } else {
        n as u64
    };
    let elem = if g.half() { 2 } else { 4 };
    values(c, ver, g.compression, elem, num, &vmask, w)?;
    Ok(child)
}

fn iter_ones(m: &[u64]) -> impl Iterator<Item = usize> + '_ {
    m.iter().enumerate().flat_map(|(i, w)| {
        (0..64)
            .filter(move |b| w >> b & 1 == 1)
            .map(move |b| i * 64 + b)
    })
}

fn grid(c: &mut Cur, ver: u32, g: &mut GridScan, block_pos: u64) -> R<()> {
    let w = "transform";
    g.map = c.string(w)?;
    let n_vec = match g.map.as_str() {
        "UniformScaleMap" => 5,
        "UniformScaleTranslateMap" | "ScaleTranslateMap" => 6,
        m => return Err(format!("transform map '{m}' is not supported (vdb-rs reads only UniformScaleMap, UniformScaleTranslateMap, ScaleTranslateMap)")),
    };
    c.take(n_vec * 24, w)?;
    let w = "tree topology";
    let buffers = c.u32(w)?;
    if buffers != 1 {
        return Err(format!("{w}: {buffers} buffers (only 1 is supported)"));
    }
    g.background = c.u32(w)?;
    let tiles = c.u32(w)?;
    let roots = c.u32(w)?;
    c.take(tiles as u64 * 17, w)?;
    c.pos -= tiles as usize * 17;
    for _ in 0..tiles {
        let o = c.vec3i(w)?;
        let v = c.u32(w)?;
        let a = c.u8(w)? != 0;
        g.root_tiles.push((o, v, a));
    }
    // Minimum root child: origin + two 4 KiB masks.
    c.take(roots as u64 * 8204, w)?;
    c.pos -= roots as usize * 8204;
    let mut leaf_masks = Vec::new();
    for _ in 0..roots {
        c.vec3i(w)?;
        let child5 = internal(c, g, ver, 5, "internal node 5")?;
        for _ in iter_ones(&child5) {
            let child4 = internal(c, g, ver, 4, "internal node 4")?;
            for _ in iter_ones(&child4) {
                leaf_masks.push(c.mask(512, "leaf topology")?);
            }
        }
    }
    g.leaves = leaf_masks.len() as u64;
    c.seek(block_pos, "grid blocks")?;
    let elem = if g.half() { 2 } else { 4 };
    for _ in 0..leaf_masks.len() {
        let w = "leaf buffer";
        let vmask = c.mask(512, w)?;
        if ver < V_NODE_MASK_COMPRESSION {
            c.take(12, w)?;
            if c.u8(w)? != 1 {
                return Err(format!("{w}: multi-buffer leaves are not supported"));
            }
        }
        values(c, ver, g.compression, elem, 512, &vmask, w)?;
    }
    Ok(())
}

/// Walk the whole file; `Err` says what is wrong and where.
pub fn scan(b: &[u8]) -> R<FileScan> {
    let mut c = Cur {
        b,
        pos: 0,
        inserts: Vec::new(),
    };
    let magic = c
        .u64("magic")
        .map_err(|_| "not an OpenVDB file (too short)".to_string())?;
    if magic as i64 != MAGIC {
        return Err("not an OpenVDB file (bad magic number)".into());
    }
    let ver = c.u32("file version")?;
    if !(V_BOOST_UUID..=300).contains(&ver) {
        return Err(format!(
            "file version {ver} is not supported (218..=224 are)"
        ));
    }
    c.take(8, "library version")?;
    if c.u8("header")? != 1 {
        return Err("file has no grid offsets (not supported)".into());
    }
    let mut comp = BLOSC | ACTIVE_MASK;
    if ver < 223 {
        comp = ZIP | ACTIVE_MASK;
    }
    if (V_SELECTIVE_COMPRESSION..V_NODE_MASK_COMPRESSION).contains(&ver) {
        comp = if c.u8("header")? == 1 { ZIP } else { 0 };
    }
    c.take(36, "uuid")?;
    metadata(&mut c, "file metadata")?;
    let count = c.u32("grid count")?;
    if count as u64 > b.len() as u64 / 36 {
        return Err(format!(
            "grid count {count} is impossible for a {} byte file",
            b.len()
        ));
    }
    let mut grids: Vec<GridScan> = Vec::new();
    for _ in 0..count {
        let w = "grid descriptor";
        let name = c.string(w)?;
        let grid_type = c.string(w)?;
        if ver >= V_GRID_INSTANCING && !c.string(w)?.is_empty() {
            return Err(format!(
                "grid '{name}' is an instance of another grid (not supported)"
            ));
        }
        let offsets_at = c.pos;
        let (gpos, bpos, epos) = (c.u64(w)?, c.u64(w)?, c.u64(w)?);
        if grids.iter().any(|g| g.name == name) {
            return Err(format!("two grids are named '{name}'"));
        }
        let mut g = GridScan {
            name,
            grid_type,
            compression: comp,
            meta: HashMap::new(),
            map: String::new(),
            background: 0,
            root_tiles: Vec::new(),
            leaves: 0,
            offsets_at,
        };
        c.seek(gpos, "grid")?;
        if ver >= V_NODE_MASK_COMPRESSION {
            g.compression = c.u32("grid compression")?;
            if g.compression > 7 {
                return Err(format!(
                    "grid '{}': invalid compression {}",
                    g.name, g.compression
                ));
            }
        }
        g.meta = metadata(&mut c, "grid metadata")?;
        // Only float trees are walked: vdb-rs reads nothing else.
        if g.is_float() {
            grid(&mut c, ver, &mut g, bpos).map_err(|e| format!("grid '{}': {e}", g.name))?;
        }
        c.seek(epos, "next grid descriptor")?;
        grids.push(g);
    }
    let mut inserts = c.inserts;
    inserts.sort_unstable();
    Ok(FileScan {
        version: ver,
        grids,
        inserts,
    })
}

/// A copy of the file with an 8-byte zero size at every `inserts` position
/// and the grid offsets moved to match: the layout vdb-rs reads, with the
/// same values.
pub fn normalized(b: &[u8], s: &FileScan) -> Vec<u8> {
    let shift = |v: u64| v + 8 * s.inserts.partition_point(|p| (*p as u64) < v) as u64;
    let mut out = Vec::with_capacity(b.len() + 8 * s.inserts.len());
    let mut last = 0;
    for &p in &s.inserts {
        out.extend_from_slice(&b[last..p]);
        out.extend_from_slice(&[0; 8]);
        last = p;
    }
    out.extend_from_slice(&b[last..]);
    for g in &s.grids {
        let at = shift(g.offsets_at as u64) as usize;
        for k in 0..3 {
            let r = at + 8 * k..at + 8 * k + 8;
            let v = u64::from_le_bytes(out[r.clone()].try_into().unwrap());
            out[r].copy_from_slice(&shift(v).to_le_bytes());
        }
    }
    out
}
