//! One compressed block of node values, as OpenVDB io/Compression.h
//! `readCompressedValues` reads it: a per-node metadata byte (file format
//! 222+), up to two inactive values and a selection mask, then the values
//! (only the active ones under mask compression) through `readData` /
//! `HalfReader`: zlib (`unzipFromStream`) or blosc (`bloscFromStream`,
//! io/Compression.cc) behind a signed 64-bit size, or raw.

use half::f16;

use super::scan::{Scalar, ACTIVE_MASK, BLOSC, V_NODE_MASK_COMPRESSION, ZIP};
use super::source::{Src, R};

/// A voxel value decoded from the file's storage type.
pub trait Value: Copy + Default + PartialEq + std::fmt::Debug + Send + Sync {
    /// Scalars per value (1 or 3).
    const COMPS: u64;
    /// Decode `out.len()` values from `b`, stored little endian as `s`.
    fn fill(s: Scalar, b: &[u8], out: &mut [Self]);
    fn neg(self) -> Self;
    /// The figure `murk info` reports: the value, or a vector's length.
    fn stat(self) -> f32;
}

/// One stored scalar → f32 (doubles and integers rounded).
fn reader(s: Scalar) -> fn(&[u8]) -> f32 {
    match s {
        Scalar::F16 => |c| f16::from_le_bytes([c[0], c[1]]).to_f32(),
        Scalar::F32 => |c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]),
        Scalar::F64 => |c| f64::from_le_bytes(c[..8].try_into().unwrap()) as f32,
        Scalar::I32 => |c| i32::from_le_bytes([c[0], c[1], c[2], c[3]]) as f32,
        Scalar::I64 => |c| i64::from_le_bytes(c[..8].try_into().unwrap()) as f32,
    }
}

impl Value for f32 {
    const COMPS: u64 = 1;
    fn fill(s: Scalar, b: &[u8], out: &mut [f32]) {
        let n = s.bytes() as usize;
        if s == Scalar::F32 {
            for (o, c) in out.iter_mut().zip(b.chunks_exact(4)) {
                *o = f32::from_le_bytes([c[0], c[1], c[2], c[3]]);
            }
            return;
        }
        let r = reader(s);
        for (o, c) in out.iter_mut().zip(b.chunks_exact(n)) {
            *o = r(c);
        }
    }
    fn neg(self) -> f32 {
        -self
    }
    fn stat(self) -> f32 {
        self
    }
}

impl Value for [f32; 3] {
    const COMPS: u64 = 3;
    fn fill(s: Scalar, b: &[u8], out: &mut [[f32; 3]]) {
        let n = s.bytes() as usize;
        let r = reader(s);
        for (o, c) in out.iter_mut().zip(b.chunks_exact(3 * n)) {
            *o = [r(c), r(&c[n..]), r(&c[2 * n..])];
        }
    }
    fn neg(self) -> [f32; 3] {
        self.map(|c| -c)
    }
    fn stat(self) -> f32 {
        glam::Vec3::from(self).length()
    }
}

/// How a grid's blocks are stored.
#[derive(Clone, Copy, Debug)]
pub struct Layout {
    pub version: u32,
    pub compression: u32,
    /// Voxel values (half floats when saved so).
    pub stored: Scalar,
    /// Inactive values, background and tiles: always full precision.
    pub full: Scalar,
    pub comps: u64,
}

/// Buffers reused from block to block (no allocation per node).
#[derive(Default)]
pub struct Scratch<V> {
    bytes: Vec<u8>,
    vals: Vec<V>,
    sel: Vec<u64>,
}

#[inline]
fn bit(m: &[u64], i: usize) -> bool {
    m[i >> 6] >> (i & 63) & 1 == 1
}

pub fn ones(m: &[u64]) -> u64 {
    m.iter().map(|w| w.count_ones() as u64).sum()
}

/// Read one block of `n` values whose active mask is `vmask`. With `out`
/// (`n` long) the values are decoded into it, inactive ones rebuilt from
/// the background `bg` as OpenVDB does; without it the block is only
/// checked and skipped. A half-float block with no values (nothing stored,
/// io::HalfReader returns early) pushes its position to `empty_half`.
#[allow(clippy::too_many_arguments)]
pub fn read<V: Value>(
    c: &mut Src,
    l: &Layout,
    n: usize,
    vmask: &[u64],
    bg: V,
    out: Option<(&mut [V], &mut Scratch<V>)>,
    empty_half: &mut Vec<u64>,
    w: &str,
) -> R<()> {
    let mut meta = 6; // NO_MASK_AND_ALL_VALS
    if l.version >= V_NODE_MASK_COMPRESSION {
        meta = c.u8(w)?;
        if meta > 6 {
            return Err(format!("{w}: invalid node metadata {meta}"));
        }
    }
    let mut out = out;
    // inactiveVal0 is +background for NO_MASK_OR_INACTIVE_VALS, else −background.
    let mut inactive = [if meta == 0 { bg } else { bg.neg() }, bg];
    let full = l.full.bytes() * l.comps;
    let stored_inactive = match meta {
        2 | 4 => 1,
        5 => 2,
        _ => 0,
    };
    for k in 0..stored_inactive {
        let b = c.take(full, w)?;
        if out.is_some() {
            V::fill(l.full, b, &mut inactive[k..k + 1]);
        }
    }
    let has_sel = matches!(meta, 3..=5);
    if has_sel {
        let b = c.take(n as u64 / 8, w)?;
        if let Some((_, s)) = &mut out {
            s.sel.clear();
            s.sel.extend(
                b.chunks_exact(8)
                    .map(|c| u64::from_le_bytes(c.try_into().unwrap())),
            );
        }
    }
    let masked = l.compression & ACTIVE_MASK != 0 && meta != 6;
    let count = if masked { ones(vmask) as usize } else { n };
    let want = count as u64 * l.stored.bytes() * l.comps;
    let compressed = l.compression & (BLOSC | ZIP) != 0;
    if l.stored == Scalar::F16 && count == 0 {
        if compressed {
            empty_half.push(c.pos());
        }
    } else {
        // (bytes in the file, raw?)
        let (len, raw) = if compressed {
            let size = c.u64(w)? as i64;
            if size <= 0 && size.unsigned_abs() != want {
                return Err(format!(
                    "{w}: {} raw bytes where {want} are expected",
                    size.unsigned_abs()
                ));
            }
            if size <= 0 {
                (want, true)
            } else {
                (size as u64, false)
            }
        } else {
            (want, true)
        };
        match &mut out {
            None => c.skip(len, w)?,
            Some((_, s)) => {
                s.bytes.resize(want as usize, 0);
                let data = c.take(len, w)?;
                if raw {
                    s.bytes.copy_from_slice(data);
                } else if l.compression & BLOSC != 0 {
                    unblosc(data, &mut s.bytes, w)?;
                } else {
                    unzip(data, &mut s.bytes, w)?;
                }
            }
        }
    }
    let Some((out, s)) = out else {
        return Ok(());
    };
    s.bytes.resize(want as usize, 0);
    if count == n {
        V::fill(l.stored, &s.bytes, &mut out[..n]);
        return Ok(());
    }
    s.vals.resize(count, V::default());
    V::fill(l.stored, &s.bytes, &mut s.vals);
    let mut k = 0;
    for (i, o) in out[..n].iter_mut().enumerate() {
        if bit(vmask, i) {
            *o = s.vals[k];
            k += 1;
        } else {
            *o = inactive[(has_sel && bit(&s.sel, i)) as usize];
        }
    }
    Ok(())
}

/// io::bloscFromStream: the header must say exactly `out.len()` bytes from
/// exactly `data.len()`, which bounds what the decoder may touch.
pub(crate) fn unblosc(data: &[u8], out: &mut [u8], w: &str) -> R<()> {
    let mut nbytes = 0usize;
    // SAFETY: `data` is valid for `data.len()` bytes; validate only reads
    // the header within them.
    let ok =
        unsafe { blosc_src::blosc_cbuffer_validate(data.as_ptr().cast(), data.len(), &mut nbytes) };
    if ok != 0 || nbytes != out.len() {
        return Err(format!(
            "{w}: blosc block of {} bytes does not hold {} bytes",
            data.len(),
            out.len()
        ));
    }
    // SAFETY: the header's compressed size equals data.len() (checked
    // above) and c-blosc 1.21 bounds its reads by it; `out` has room for
    // the `nbytes` it writes. One internal thread: no global state.
    let got = unsafe {
        blosc_src::blosc_decompress_ctx(data.as_ptr().cast(), out.as_mut_ptr().cast(), out.len(), 1)
    };
    if got < 0 || got as usize != out.len() {
        return Err(format!(
            "{w}: blosc decompressed {got} bytes, expected {}",
            out.len()
        ));
    }
    Ok(())
}

/// io::unzipFromStream: zlib (RFC 1950) into exactly `out.len()` bytes.
pub(crate) fn unzip(data: &[u8], out: &mut [u8], w: &str) -> R<()> {
    let mut z = flate2::Decompress::new(true);
    let r = z.decompress(data, out, flate2::FlushDecompress::Finish);
    if r.is_err() || z.total_out() != out.len() as u64 {
        return Err(format!(
            "{w}: zip block of {} bytes does not hold {} bytes{}",
            data.len(),
            out.len(),
            r.err().map(|e| format!(" ({e})")).unwrap_or_default()
        ));
    }
    Ok(())
}
