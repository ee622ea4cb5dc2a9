//! A small single-part OpenEXR scanline writer: header, offset table and
//! ZIP/ZIPS scan-line blocks, byte-identical for identical input at any
//! thread count. The deep writer (`deep.rs`) shares its compressor and
//! file assembly.
//!
//! Why murk writes EXR itself: the exr crate writes custom attributes in
//! `HashMap` order (so identical renders differed in bytes) and writes no
//! deep data. Sections cited are those of the OpenEXR file-layout document
//! (openexr `website/OpenEXRFileLayout.rst`); the ZIP compressor follows the
//! reference library's `Zip::compress` (`ImfZip.cpp`), which the document
//! defers to ("Compressed data": "see the source code for the OpenEXR
//! library").

use std::path::Path;

use half::f16;
use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::output::exr::header::{encode_header, Attribute, PixelType};

/// The compression methods murk writes ("Predefined Attribute Types",
/// `compression`), all lossless and all allowed for deep data too
/// ("Deep data compression").
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Compression {
    None,
    /// zlib, one scan line per block.
    Zips,
    /// zlib, 16 scan lines per block.
    Zip,
}

impl Compression {
    pub fn code(self) -> u8 {
        match self {
            Compression::None => 0,
            Compression::Zips => 2,
            Compression::Zip => 3,
        }
    }

    pub fn from_code(c: u8) -> Option<Self> {
        match c {
            0 => Some(Compression::None),
            2 => Some(Compression::Zips),
            3 => Some(Compression::Zip),
            _ => None,
        }
    }

    /// Scan lines per block ("Regular Scan Line Blocks").
    pub fn lines(self) -> usize {
        match self {
            Compression::None | Compression::Zips => 1,
            Compression::Zip => 16,
        }
    }
}

/// zlib level: OpenEXR's default ZIP level (4) trades little size for speed.
const ZLIB_LEVEL: u8 = 4;

/// The bytes stored for one block of `raw` data: compressed, or `raw` itself
/// when compression does not make it smaller ("Compressed data": "whichever
/// is smaller"; readers tell them apart by the size).
pub fn pack(c: Compression, raw: &[u8]) -> Vec<u8> {
    if c == Compression::None || raw.is_empty() {
        return raw.to_vec();
    }
    let z = zip(raw);
    if z.len() < raw.len() {
        z
    } else {
        raw.to_vec()
    }
}

/// OpenEXR's ZIP compressor: split the bytes into even and odd positions
/// (first half, second half), replace each byte after the first by its
/// difference to the previous one plus 128 (mod 256), then zlib. Float bytes
/// of neighbouring pixels differ little, so the deltas compress well.
fn zip(raw: &[u8]) -> Vec<u8> {
    let mut t = vec![0u8; raw.len()];
    let (even, odd) = t.split_at_mut(raw.len().div_ceil(2));
    for (e, &b) in even.iter_mut().zip(raw.iter().step_by(2)) {
        *e = b;
    }
    for (o, &b) in odd.iter_mut().zip(raw.iter().skip(1).step_by(2)) {
        *o = b;
    }
    let mut prev = t[0];
    for b in &mut t[1..] {
        let cur = *b;
        *b = cur.wrapping_sub(prev).wrapping_add(128);
        prev = cur;
    }
    // miniz_oxide itself, not flate2: a dependency that turns on flate2's
    // zlib-rs backend (openusd's zip, feature `usd`) would change the bytes.
    miniz_oxide::deflate::compress_to_vec_zlib(&t, ZLIB_LEVEL)
}

/// One channel's samples, row-major over the data window.
#[derive(Clone, Debug, PartialEq)]
pub enum Samples {
    U32(Vec<u32>),
    F16(Vec<f16>),
    F32(Vec<f32>),
}

impl Samples {
    pub fn pixel_type(&self) -> PixelType {
        match self {
            Samples::U32(_) => PixelType::Uint,
            Samples::F16(_) => PixelType::Half,
            Samples::F32(_) => PixelType::Float,
        }
    }

    pub fn len(&self) -> usize {
        match self {
            Samples::U32(v) => v.len(),
            Samples::F16(v) => v.len(),
            Samples::F32(v) => v.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Append samples `from..to` little-endian.
    fn put(&self, from: usize, to: usize, out: &mut Vec<u8>) {
        match self {
            Samples::U32(v) => v[from..to].iter().for_each(|x| out.extend(x.to_le_bytes())),
            Samples::F16(v) => v[from..to].iter().for_each(|x| out.extend(x.to_le_bytes())),
            Samples::F32(v) => v[from..to].iter().for_each(|x| out.extend(x.to_le_bytes())),
        }
    }
}

/// A named channel. `linear` is the `chlist` pLinear hint (only lossy
/// codecs use it; murk writes false, `murk merge` keeps a tile's).
#[derive(Clone, Debug, PartialEq)]
pub struct Channel {
    pub name: String,
    pub samples: Samples,
    pub linear: bool,
}

impl Channel {
    pub fn new(name: impl Into<String>, samples: Samples) -> Self {
        Channel {
            name: name.into(),
            samples,
            linear: false,
        }
    }
}

/// Attributes the writer derives from the image itself; a caller's
/// `attributes` must not set them (`murk merge` drops them from a tile).
pub const STRUCTURAL: [&str; 9] = [
    "channels",
    "chunkCount",
    "compression",
    "dataWindow",
    "displayWindow",
    "lineOrder",
    "name",
    "type",
    "version",
];

/// A single-part flat scanline image, ready to write.
#[derive(Clone, Debug, PartialEq)]
pub struct ScanlineImage {
    /// Display window `xMin, yMin, xMax, yMax` (inclusive, like `box2i`).
    pub display: [i32; 4],
    /// Data window, same convention; channels cover it row-major.
    pub data: [i32; 4],
    pub compression: Compression,
    pub channels: Vec<Channel>,
    /// Every other attribute. `pixelAspectRatio` (1), `screenWindowCenter`
    /// (0, 0) and `screenWindowWidth` (1), required in every header
    /// ("Header Attributes (All Files)"), get these defaults when absent.
    pub attributes: Vec<Attribute>,
}

/// Width and height of an inclusive window, or None when empty.
pub fn window_size(w: [i32; 4]) -> Option<(usize, usize)> {
    let dx = w[2] as i64 - w[0] as i64 + 1;
    let dy = w[3] as i64 - w[1] as i64 + 1;
    (dx > 0 && dy > 0).then_some((dx as usize, dy as usize))
}

/// The header attributes every part has, plus the caller's: windows,
/// compression, line order and the three screen-window defaults.
pub fn base_attributes(
    display: [i32; 4],
    data: [i32; 4],
    compression: Compression,
    given: &[Attribute],
) -> Result<Vec<Attribute>> {
    if let Some(a) = given.iter().find(|a| STRUCTURAL.contains(&a.name.as_str())) {
        return Err(Error::setting(
            &a.name,
            "set by the writer from the image, not an attribute to pass",
        ));
    }
    let mut out = vec![
        Attribute::box2i("displayWindow", display),
        Attribute::box2i("dataWindow", data),
        Attribute::compression(compression.code()),
        Attribute::line_order_increasing(),
    ];
    let defaults = [
        Attribute::float("pixelAspectRatio", 1.0),
        Attribute::v2f("screenWindowCenter", [0.0, 0.0]),
        Attribute::float("screenWindowWidth", 1.0),
    ];
    for d in defaults {
        if !given.iter().any(|a| a.name == d.name) {
            out.push(d);
        }
    }
    out.extend(given.iter().cloned());
    Ok(out)
}

impl ScanlineImage {
    /// Check the windows and channels; channels come back sorted by name
    /// (the order of `chlist` and of the pixel data, "Regular scan line
    /// image block layout").
    fn sorted_channels(&self) -> Result<(usize, usize, Vec<&Channel>)> {
        let (w, h) = window_size(self.data)
            .ok_or_else(|| Error::setting("dataWindow", "empty data window"))?;
        window_size(self.display)
            .ok_or_else(|| Error::setting("displayWindow", "empty display window"))?;
        let mut chans: Vec<&Channel> = self.channels.iter().collect();
        chans.sort_by(|a, b| a.name.as_bytes().cmp(b.name.as_bytes()));
        if chans.is_empty() {
            return Err(Error::setting("channels", "no channel to write"));
        }
        for pair in chans.windows(2) {
            if pair[0].name == pair[1].name {
                return Err(Error::setting(
                    "channels",
                    format!("channel {} given twice", pair[0].name),
                ));
            }
        }
        for c in &chans {
            if c.samples.len() != w * h {
                return Err(Error::setting(
                    "channels",
                    format!(
                        "channel {}: {} samples for a {w}x{h} data window",
                        c.name,
                        c.samples.len()
                    ),
                ));
            }
        }
        Ok((w, h, chans))
    }

    /// The whole file. Blocks are compressed in parallel and collected in
    /// order, so the bytes do not depend on the thread count.
    pub fn encode(&self) -> Result<Vec<u8>> {
        let (w, h, chans) = self.sorted_channels()?;
        let list: Vec<(&str, PixelType, bool)> = chans
            .iter()
            .map(|c| (c.name.as_str(), c.samples.pixel_type(), c.linear))
            .collect();
        let mut attrs =
            base_attributes(self.display, self.data, self.compression, &self.attributes)?;
        attrs.push(Attribute::chlist(&list));
        let names: Vec<&str> = list.iter().map(|c| c.0).collect();
        let header = encode_header(attrs, &names, 0)?;
        let lines = self.compression.lines();
        let line_bytes: usize = chans.iter().map(|c| c.samples.pixel_type().bytes()).sum();
        let chunks: Vec<Vec<u8>> = (0..h.div_ceil(lines))
            .into_par_iter()
            .map(|b| {
                let (y0, y1) = (b * lines, ((b + 1) * lines).min(h));
                let mut raw = Vec::with_capacity((y1 - y0) * w * line_bytes);
                for y in y0..y1 {
                    for c in &chans {
                        c.samples.put(y * w, (y + 1) * w, &mut raw);
                    }
                }
                let packed = pack(self.compression, &raw);
                let mut chunk = Vec::with_capacity(8 + packed.len());
                chunk.extend((self.data[1] + y0 as i32).to_le_bytes());
                chunk.extend((packed.len() as i32).to_le_bytes());
                chunk.extend(packed);
                chunk
            })
            .collect();
        Ok(assemble(header, &chunks))
    }

    /// Encode and write atomically (temp file beside `path`, then rename).
    pub fn write(&self, path: &Path) -> Result<()> {
        let bytes = self.encode().map_err(|e| e.in_file(path))?;
        crate::fs::write_atomic(path, &bytes)
    }
}

/// Header, offset table ("Component Four: Offset Tables": one `unsigned
/// long` per chunk, its distance from the start of the file) and chunks.
pub fn assemble(header: Vec<u8>, chunks: &[Vec<u8>]) -> Vec<u8> {
    let total: usize = chunks.iter().map(Vec::len).sum();
    let mut out = header;
    out.reserve(8 * chunks.len() + total);
    let mut at = (out.len() + 8 * chunks.len()) as u64;
    for c in chunks {
        out.extend(at.to_le_bytes());
        at += c.len() as u64;
    }
    for c in chunks {
        out.extend_from_slice(c);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ZIP blocks are miniz_oxide's bytes at level 4 whatever backend flate2
    /// was built with (the `usd` feature turns on its zlib-rs): pinned to the
    /// bytes murk wrote through flate2's miniz_oxide backend before that
    /// feature existed. A change here changes every ZIP EXR murk writes.
    #[test]
    fn zip_bytes_do_not_depend_on_flate2s_backend() {
        // Half floats of a smooth ramp with a little hash noise, as film rows.
        let raw: Vec<u8> = (0..4096u32)
            .flat_map(|i| {
                let noise = (i.wrapping_mul(2654435761) >> 24) as f32 / 2560.0;
                f16::from_f32(i as f32 / 512.0 + noise).to_le_bytes()
            })
            .collect();
        let z = pack(Compression::Zip, &raw);
        assert_eq!(
            (z.len(), crate::scene::fnv1a(crate::scene::FNV_OFFSET, &z)),
            (1163, 4310517093382439363)
        );
        // Without `usd` nothing turns zlib-rs on: flate2 over the same
        // predicted bytes must agree (cargo test --no-default-features).
        #[cfg(not(feature = "usd"))]
        {
            use std::io::{Read, Write};
            let mut t = Vec::new();
            flate2::read::ZlibDecoder::new(&z[..])
                .read_to_end(&mut t)
                .unwrap();
            let mut e = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::new(4));
            e.write_all(&t).unwrap();
            assert_eq!(e.finish().unwrap(), z, "flate2's miniz_oxide backend");
        }
    }

    /// Undo `zip`'s predictor and interleave (the reader's side, written
    /// here from the description above) to check the round trip.
    fn unzip(z: &[u8], n: usize) -> Vec<u8> {
        use std::io::Read;
        let mut t = Vec::new();
        flate2::read::ZlibDecoder::new(z)
            .read_to_end(&mut t)
            .unwrap();
        assert_eq!(t.len(), n);
        for i in 1..n {
            t[i] = t[i].wrapping_add(t[i - 1]).wrapping_sub(128);
        }
        let half = n.div_ceil(2);
        (0..n)
            .map(|i| t[if i % 2 == 0 { i / 2 } else { half + i / 2 }])
            .collect()
    }

    #[test]
    fn zip_round_trips_odd_and_even_lengths() {
        for n in [1usize, 2, 7, 1000, 1001] {
            let raw: Vec<u8> = (0..n).map(|i| (i * 37 % 251) as u8).collect();
            assert_eq!(unzip(&zip(&raw), n), raw, "n = {n}");
        }
    }

    #[test]
    fn incompressible_blocks_are_stored_raw() {
        assert_eq!(pack(Compression::Zip, &[7]), [7]);
        let flat = vec![0u8; 4096];
        assert!(pack(Compression::Zips, &flat).len() < 100);
    }

    fn image(c: Compression) -> ScanlineImage {
        let (w, h) = (5usize, 19usize);
        let v: Vec<f32> = (0..w * h).map(|i| i as f32 * 0.5).collect();
        ScanlineImage {
            display: [0, 0, 9, 29],
            data: [2, 3, 6, 21],
            compression: c,
            channels: vec![
                Channel::new("Z", Samples::F32(v.clone())),
                Channel::new(
                    "A",
                    Samples::F16(v.iter().map(|&x| f16::from_f32(x)).collect()),
                ),
                Channel::new("id", Samples::U32((0..(w * h) as u32).collect())),
            ],
            attributes: vec![Attribute::string("note", "é ✓")],
        }
    }

    #[test]
    fn the_exr_crate_reads_every_compression() {
        use exr::prelude::{FlatSamples, Vec2};
        let dir = tempfile::tempdir().unwrap();
        for c in [Compression::None, Compression::Zips, Compression::Zip] {
            let p = dir.path().join(format!("{c:?}.exr"));
            let img = image(c);
            img.write(&p).unwrap();
            let back = crate::output::exr::read::read_flat(&p).unwrap();
            let l = &back.layer_data[0];
            assert_eq!(l.attributes.layer_position, Vec2(2, 3));
            assert_eq!(l.size, Vec2(5, 19));
            let names: Vec<String> = l
                .channel_data
                .list
                .iter()
                .map(|c| c.name.to_string())
                .collect();
            assert_eq!(names, ["A", "Z", "id"]);
            for (ch, want) in l.channel_data.list.iter().zip([1usize, 0, 2]) {
                let ours = &img.channels[want].samples;
                match (&ch.sample_data, ours) {
                    (FlatSamples::F16(a), Samples::F16(b)) => assert_eq!(a, b),
                    (FlatSamples::F32(a), Samples::F32(b)) => assert_eq!(a, b),
                    (FlatSamples::U32(a), Samples::U32(b)) => assert_eq!(a, b),
                    other => panic!("{c:?}: type mismatch {other:?}"),
                }
            }
        }
    }

    #[test]
    fn same_bytes_at_any_thread_count() {
        let img = image(Compression::Zip);
        let pool = |n| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .unwrap()
        };
        let one = pool(1).install(|| img.encode().unwrap());
        let two = pool(2).install(|| img.encode().unwrap());
        assert_eq!(one, two);
    }

    #[test]
    fn bad_images_are_refused() {
        let mut img = image(Compression::Zip);
        img.attributes.push(Attribute::int("chunkCount", 2));
        let e = img.encode().unwrap_err().to_string();
        assert!(e.contains("chunkCount: set by the writer"), "{e}");
        let mut img = image(Compression::Zip);
        img.channels[0].samples = Samples::F32(vec![0.0; 3]);
        let e = img.encode().unwrap_err().to_string();
        assert!(e.contains("channel Z: 3 samples for a 5x19"), "{e}");
        let mut img = image(Compression::Zip);
        img.data = [3, 0, 2, 0];
        assert!(img.encode().is_err());
    }
}
