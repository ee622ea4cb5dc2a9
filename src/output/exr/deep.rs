//! Deep scanline OpenEXR output: per pixel a tidy list of samples with `Z`,
//! `ZBack` (f32) and premultiplied `R, G, B, A` (f32, or f16 with `half`),
//! for merging volumes with other renders in comp without holdouts.
//!
//! The exr crate writes no deep data (its issue #93), so murk writes the
//! layout itself, from the OpenEXR file-layout document (openexr
//! `website/OpenEXRFileLayout.rst`), sharing the flat writer's header and
//! ZIP code:
//! - version field with the non-image bit 11 ("Version Field"); header with
//!   `type = deepscanline`, `version = 1` and `chunkCount` ("Multi-Part and
//!   Deep Data Header Attributes"). The samples are tidy (`deep_pixel`), but
//!   murk does not say so with `deepImageState = TIDY`: OpenEXR's own Python
//!   bindings (3.5) refuse to open a file with that attribute type, and
//!   readers tidy a file without it anyway;
//! - chunks per "Deep scan line layout": y, packed size of the sample count
//!   table, packed and unpacked size of the sample data (`unsigned long`s),
//!   then both blocks. The count table holds, per scan line, the running
//!   total of samples from the line's left edge (it restarts each line, as
//!   the reference `DeepScanLineOutputFile` writes it); the sample data
//!   holds each channel's samples for the whole line, channels in name order
//!   ("Unpacked deep data chunks"). Both blocks use the same compressor,
//!   stored raw when that does not shrink them.
//!
//! Compression is ZIPS (or none): one scan line per block. The document also
//! lists 16-line ZIP for deep data, but the reference library, which the
//! document says takes precedence, refuses it ("Invalid compression for deep
//! data" in OpenEXRCore's `validate_deep_data`: none, RLE and ZIPS only), so
//! murk refuses to write it.
//!
//! `murk render --deep` feeds one `DeepPixel` per pixel from the march
//! (`film::extras`) and writes the assembled `DeepImage` here.

use std::path::Path;

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::fs::write_atomic;
use crate::output::exr::deep_pixel::{flatten, DeepSample};
use crate::output::exr::flat::{meta_attributes, ExrMetadata};
use crate::output::exr::header::{encode_header, Attribute, PixelType, FLAG_NON_IMAGE};
use crate::output::exr::scanline::{assemble, base_attributes, pack, Compression};

/// A deep image over a data window of a full frame (the `Film` convention:
/// `window = [x0, x1, y0, y1)` in pixels), filled pixel by pixel in
/// row-major order.
#[derive(Clone, Debug, PartialEq)]
pub struct DeepImage {
    pub full_width: u32,
    pub full_height: u32,
    pub window: [u32; 4],
    /// `offsets[i]..offsets[i + 1]` are pixel i's samples.
    offsets: Vec<usize>,
    samples: Vec<DeepSample>,
}

impl DeepImage {
    pub fn new(full_width: u32, full_height: u32, window: [u32; 4]) -> Self {
        DeepImage {
            full_width,
            full_height,
            window,
            offsets: vec![0],
            samples: Vec::new(),
        }
    }

    pub fn width(&self) -> usize {
        self.window[1].saturating_sub(self.window[0]) as usize
    }

    pub fn height(&self) -> usize {
        self.window[3].saturating_sub(self.window[2]) as usize
    }

    /// Pixels given so far.
    pub fn pixels(&self) -> usize {
        self.offsets.len() - 1
    }

    /// The next pixel's samples (row-major over the window); they should be
    /// tidy, as `DeepPixel::finish` gives them.
    pub fn push_pixel(&mut self, samples: &[DeepSample]) {
        self.samples.extend_from_slice(samples);
        self.offsets.push(self.samples.len());
    }

    /// Samples of pixel `(x, y)` in frame coordinates (inside the window).
    pub fn pixel(&self, x: u32, y: u32) -> &[DeepSample] {
        let i = (y - self.window[2]) as usize * self.width() + (x - self.window[0]) as usize;
        &self.samples[self.offsets[i]..self.offsets[i + 1]]
    }

    /// Samples of row `y` (index from the window's top), all pixels in order.
    fn row(&self, y: usize) -> (&[usize], &[DeepSample]) {
        let w = self.width();
        let offs = &self.offsets[y * w..=(y + 1) * w];
        (offs, &self.samples[offs[0]..offs[w]])
    }

    /// Join render tiles (disjoint windows of one frame) covering `window`.
    pub fn assemble(
        full_width: u32,
        full_height: u32,
        window: [u32; 4],
        tiles: &[DeepImage],
    ) -> Result<DeepImage> {
        let mut out = DeepImage::new(full_width, full_height, window);
        for t in tiles {
            if t.pixels() != t.width() * t.height() {
                return Err(Error::setting("deep tile", "tile is not complete"));
            }
        }
        for y in window[2]..window[3] {
            let mut x = window[0];
            while x < window[1] {
                let t = tiles
                    .iter()
                    .find(|t| {
                        (t.window[0]..t.window[1]).contains(&x)
                            && (t.window[2]..t.window[3]).contains(&y)
                    })
                    .ok_or_else(|| {
                        Error::setting("deep tiles", format!("no tile covers pixel ({x}, {y})"))
                    })?;
                let end = t.window[1].min(window[1]);
                for xx in x..end {
                    out.push_pixel(t.pixel(xx, y));
                }
                x = end;
            }
        }
        Ok(out)
    }

    /// Flatten every pixel ("Flattening an Image"): premultiplied RGBA,
    /// row-major over the window.
    pub fn flatten(&self) -> Vec<[f32; 4]> {
        (0..self.pixels())
            .map(|i| {
                let (c, a) = flatten(&self.samples[self.offsets[i]..self.offsets[i + 1]]);
                [c.x, c.y, c.z, a]
            })
            .collect()
    }

    fn check(&self) -> Result<()> {
        let [x0, x1, y0, y1] = self.window;
        if x0 >= x1 || y0 >= y1 || x1 > self.full_width || y1 > self.full_height {
            return Err(Error::setting(
                "data window",
                format!(
                    "[{x0}, {x1}) x [{y0}, {y1}) is empty or exceeds the {}x{} frame",
                    self.full_width, self.full_height
                ),
            ));
        }
        if self.pixels() != self.width() * self.height() {
            return Err(Error::setting(
                "pixels",
                format!(
                    "{} pixels for a {}-pixel window",
                    self.pixels(),
                    self.width() * self.height()
                ),
            ));
        }
        if i32::try_from(self.full_width.max(self.full_height)).is_err()
            || i32::try_from(self.offsets.last().copied().unwrap_or(0)).is_err()
        {
            return Err(Error::setting("data window", "too large for EXR"));
        }
        Ok(())
    }
}

/// A deep channel: name, the sample field it stores, whether it is colour
/// (half with `half`; depth stays f32).
type DeepChannel = (&'static str, fn(&DeepSample) -> f32, bool);

/// Channels in name order.
const CHANNELS: [DeepChannel; 6] = [
    ("A", |s| s.alpha, true),
    ("B", |s| s.color.z, true),
    ("G", |s| s.color.y, true),
    ("R", |s| s.color.x, true),
    ("Z", |s| s.z, false),
    ("ZBack", |s| s.z_back, false),
];

/// Write `image` as a deep scanline file (ZIPS), with `meta`'s header
/// attributes (the flat file's: camera, spp, seed, provenance).
pub fn write_deep(path: &Path, image: &DeepImage, meta: &ExrMetadata, half: bool) -> Result<()> {
    let attrs = meta_attributes(path, meta)?;
    let bytes = encode_deep(image, attrs, half, Compression::Zips).map_err(|e| e.in_file(path))?;
    write_atomic(path, &bytes)
}

/// The bytes of a deep scanline file; errors are settings errors.
pub fn encode_deep(
    image: &DeepImage,
    attributes: Vec<Attribute>,
    half: bool,
    compression: Compression,
) -> Result<Vec<u8>> {
    image.check()?;
    if compression == Compression::Zip {
        return Err(Error::setting(
            "compression",
            "deep files take ZIPS or none (OpenEXR refuses 16-line ZIP for deep data)",
        ));
    }
    let [x0, x1, y0, y1] = image.window.map(|v| v as i32);
    let display = [
        0,
        0,
        image.full_width as i32 - 1,
        image.full_height as i32 - 1,
    ];
    let colour = if half {
        PixelType::Half
    } else {
        PixelType::Float
    };
    let list: Vec<(&str, PixelType, bool)> = CHANNELS
        .iter()
        .map(|&(n, _, c)| (n, if c { colour } else { PixelType::Float }, false))
        .collect();
    let lines = compression.lines();
    let chunks = image.height().div_ceil(lines);
    let mut attrs = base_attributes(display, [x0, y0, x1 - 1, y1 - 1], compression, &attributes)?;
    attrs.extend([
        Attribute::chlist(&list),
        Attribute::string("type", "deepscanline"),
        Attribute::int("version", 1),
        Attribute::int("chunkCount", chunks as i32),
    ]);
    let names: Vec<&str> = list.iter().map(|c| c.0).collect();
    let header = encode_header(attrs, &names, FLAG_NON_IMAGE)?;
    let blocks: Vec<Vec<u8>> = (0..chunks)
        .into_par_iter()
        .map(|b| {
            let rows = b * lines..((b + 1) * lines).min(image.height());
            let mut table = Vec::with_capacity(rows.len() * image.width() * 4);
            let mut data = Vec::new();
            for y in rows {
                let (offs, samples) = image.row(y);
                for o in &offs[1..] {
                    table.extend(((o - offs[0]) as i32).to_le_bytes());
                }
                for &(_, get, is_colour) in &CHANNELS {
                    for s in samples {
                        if is_colour && half {
                            data.extend(crate::output::exr::flat::to_half(get(s)).to_le_bytes());
                        } else {
                            data.extend(get(s).to_le_bytes());
                        }
                    }
                }
            }
            let (t, d) = (pack(compression, &table), pack(compression, &data));
            let mut chunk = Vec::with_capacity(28 + t.len() + d.len());
            chunk.extend((y0 + (b * lines) as i32).to_le_bytes());
            chunk.extend((t.len() as u64).to_le_bytes());
            chunk.extend((d.len() as u64).to_le_bytes());
            chunk.extend((data.len() as u64).to_le_bytes());
            chunk.extend(t);
            chunk.extend(d);
            chunk
        })
        .collect();
    Ok(assemble(header, &blocks))
}
