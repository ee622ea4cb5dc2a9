//! The .nvdb container (NanoVDB's `io::Segment`, nanovdb/util/IO.h and
//! nanovdb/io/IO.h): one or more segments, each a 16-byte header (magic,
//! version, grid count, codec) and per grid a 176-byte `FileMetaData` and
//! its name, followed by the grids' buffers — stored exactly as they lie
//! in memory (codec NONE), as one zlib stream (ZIP) or as blosc chunks of
//! at most 1 GiB (BLOSC). Since 32.6 a file may also be a raw grid buffer
//! with no header (`GridHandle::write`). Uncompressed buffers are
//! borrowed from the mapped file; compressed ones are decoded into memory.

use std::borrow::Cow;
use std::ops::Range;

use super::bytes::{c_string, Bytes, R};
use super::version::{Version, MAGIC_FILE, MAGIC_GRID, MAGIC_NUMB, MAJOR};
use crate::limits::MAX_NANOVDB_BYTES;

/// io::Internal::MAX_SIZE: blosc compresses at most 1 GiB per chunk.
const BLOSC_CHUNK: u64 = 1 << 30;
/// A segment's names are at most this long (NanoVDB writes them whole).
const MAX_NAME: u64 = 1 << 16;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Codec {
    None,
    Zip,
    Blosc,
}

impl Codec {
    pub fn name(self) -> &'static str {
        match self {
            Codec::None => "NONE",
            Codec::Zip => "ZIP",
            Codec::Blosc => "BLOSC",
        }
    }
}

/// One grid of the file, before its buffer is decoded.
#[derive(Clone, Debug)]
pub struct Entry {
    /// The segment's name for it (complete, however long), or the grid's.
    pub name: String,
    pub codec: Codec,
    /// `FileMetaData::gridSize`: bytes of the decoded buffer.
    pub grid_size: u64,
    /// Where its stored bytes are in the file.
    pub stored: Range<u64>,
    /// The segment header's version (None: a raw grid buffer).
    pub version: Option<Version>,
    /// `GridType` as the metadata (or the raw grid) says.
    pub type_id: u32,
}

impl Entry {
    /// The grid buffer: borrowed when stored plain, else decompressed
    /// (into at most `MAX_NANOVDB_BYTES`, checked before allocating).
    pub fn buffer<'a>(&self, file: &'a [u8]) -> R<Cow<'a, [u8]>> {
        let what = format!("grid '{}' ({} data)", self.name, self.codec.name());
        let b = Bytes(file);
        let stored = b.slice(
            self.stored.start,
            self.stored.end - self.stored.start,
            &what,
        )?;
        if self.codec == Codec::None {
            return Ok(Cow::Borrowed(stored));
        }
        if self.grid_size > MAX_NANOVDB_BYTES {
            return Err(format!(
                "{what}: decodes to {} bytes, over murk's limit of {MAX_NANOVDB_BYTES}",
                self.grid_size
            ));
        }
        let mut out = vec![0u8; self.grid_size as usize];
        let s = Bytes(stored);
        // ZIP: one (size, zlib stream); BLOSC: one per chunk of ≤ 1 GiB.
        let (mut at, mut done) = (0u64, 0usize);
        loop {
            let size = s.u64(at, &format!("{what}: compressed size"))?;
            let data = s.slice(at + 8, size, &what)?;
            at += 8 + size;
            if self.codec == Codec::Zip {
                crate::import::vdb::unzip(data, &mut out, &what)?;
                break;
            }
            let chunk = (out.len() - done).min(BLOSC_CHUNK as usize);
            crate::import::vdb::unblosc(data, &mut out[done..done + chunk], &what)?;
            done += chunk;
            if done == out.len() {
                break;
            }
        }
        Ok(Cow::Owned(out))
    }
}

/// Every grid of a file (or raw buffer) in `data`, in file order.
pub fn entries(data: &[u8]) -> R<Vec<Entry>> {
    let b = Bytes(data);
    let mut out = Vec::new();
    let mut pos = 0u64;
    while pos < b.len() {
        if b.len() - pos < 16 {
            return Err(format!(
                "header: {} stray bytes at offset {pos} (a segment header is 16)",
                b.len() - pos
            ));
        }
        let magic = b.u64(pos, "magic")?;
        let version = Version(b.u32(pos + 8, "header version")?);
        let raw = magic == MAGIC_GRID
            || (magic == MAGIC_NUMB
                && version.major() != MAJOR
                && b.u32(pos + 16, "grid version").map(|v| Version(v).major()) == Ok(MAJOR));
        if raw {
            pos = raw_grid(&b, pos, &mut out)?;
        } else if magic == MAGIC_NUMB || magic == MAGIC_FILE {
            pos = segment(&b, pos, version, &mut out)?;
        } else {
            return Err(foreign(&b, pos, magic));
        }
    }
    if out.is_empty() {
        return Err("header: the file holds no segment".into());
    }
    Ok(out)
}

/// Why the bytes at `pos` are not NanoVDB.
fn foreign(b: &Bytes, pos: u64, magic: u64) -> String {
    let what = if pos == 0 { "magic" } else { "segment magic" };
    let shown: String = magic
        .to_le_bytes()
        .iter()
        .map(|c| {
            if c.is_ascii_graphic() {
                *c as char
            } else {
                '.'
            }
        })
        .collect();
    let hint = if [MAGIC_NUMB, MAGIC_GRID, MAGIC_FILE].contains(&magic.swap_bytes()) {
        ": a big-endian NanoVDB file, which murk does not read".to_string()
    } else if b.u32(pos, "magic") == Ok(0x5644_4220) {
        ": an OpenVDB file; name it .vdb".to_string()
    } else {
        String::new()
    };
    format!(
        "{what}: {magic:#018x} (\"{shown}\") at offset {pos} is not NanoVDB's \"NanoVDB0\"/\"NanoVDB2\"{hint}"
    )
}

/// A grid buffer with no file header: as long as its `mGridSize`.
fn raw_grid(b: &Bytes, pos: u64, out: &mut Vec<Entry>) -> R<u64> {
    let version = Version(b.u32(pos + 16, "grid version")?);
    version.check("grid version")?;
    let size = b.u64(pos + 32, "grid size")?;
    b.slice(pos, size, "raw grid buffer")?;
    if size < super::grid::HEADER_BYTES {
        return Err(format!(
            "grid size: {size} bytes is smaller than a grid header"
        ));
    }
    let name = c_string(b.slice(pos + 40, 256, "grid name")?, "grid name")?;
    out.push(Entry {
        name,
        codec: Codec::None,
        grid_size: size,
        stored: pos..pos + size,
        version: None,
        type_id: b.u32(pos + 636, "grid type")?,
    });
    Ok(pos + size)
}

/// One segment at `pos`; returns where the next one starts.
fn segment(b: &Bytes, pos: u64, version: Version, out: &mut Vec<Entry>) -> R<u64> {
    version.check("version")?;
    let count = b.u16(pos + 12, "grid count")?;
    let codec = match b.u16(pos + 14, "codec")? {
        0 => Codec::None,
        1 => Codec::Zip,
        2 => Codec::Blosc,
        c => return Err(format!("codec: {c} is not NONE (0), ZIP (1) or BLOSC (2)")),
    };
    let mut at = pos + 16;
    let mut metas = Vec::with_capacity(count as usize);
    for i in 0..count {
        let w = format!("metadata of grid {i}");
        b.slice(at, 176, &w)?;
        let grid_size = b.u64(at, &w)?;
        let file_size = b.u64(at + 8, &w)?;
        let name_size = b.u32(at + 136, &w)? as u64;
        if name_size == 0 || name_size > MAX_NAME {
            return Err(format!("{w}: name size {name_size} (want 1..={MAX_NAME})"));
        }
        let name = c_string(b.slice(at + 176, name_size, &w)?, &format!("{w}: name"))?;
        metas.push((name, grid_size, file_size, b.u32(at + 32, &w)?));
        at += 176 + name_size;
    }
    for (name, grid_size, file_size, type_id) in metas {
        let what = format!("grid '{name}'");
        if codec == Codec::None && file_size != grid_size {
            return Err(format!(
                "{what}: stored size {file_size} differs from its size {grid_size} (uncompressed)"
            ));
        }
        if file_size > b.len() - at.min(b.len()) {
            return Err(format!(
                "{what}: truncated: {file_size} bytes at offset {at}, {} left in the file",
                b.len() - at.min(b.len())
            ));
        }
        out.push(Entry {
            name,
            codec,
            grid_size,
            stored: at..at + file_size,
            version: Some(version),
            type_id,
        });
        at += file_size;
    }
    Ok(at)
}
