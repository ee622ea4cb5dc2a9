//! `murk preview OUT.exr -o sheet.png`: a contact sheet of every layer of an
//! EXR, each panel tonemapped and labelled with a tiny bitmap font.

use std::io::{BufWriter, Write};
use std::path::Path;

use crate::error::{Error, Result};
use crate::output::exr::read::{read_exr, ExrImage};

/// Pixels between panels and around the sheet.
pub const GAP: u32 = 4;
/// Sheet background and label strip colours (8-bit grey).
const BACKGROUND: u8 = 40;
const LABEL_BG: u8 = 12;
const LABEL_FG: u8 = 235;

/// Glyph scale for a panel `w` pixels wide: bigger text on bigger panels.
pub fn font_scale(w: u32) -> u32 {
    if w >= 160 {
        2
    } else {
        1
    }
}

/// Height of the label strip above a panel `w` pixels wide.
pub fn label_height(w: u32) -> u32 {
    7 * font_scale(w) + 4
}

/// Columns and rows of a sheet of `n` panels: as square as possible.
pub fn grid(n: u32) -> (u32, u32) {
    let cols = (1..=n.max(1)).find(|c| c * c >= n).unwrap_or(1);
    (cols, n.max(1).div_ceil(cols))
}

/// Layers in murk's AOV order, then any others by name.
fn ordered_layers(img: &ExrImage) -> Vec<String> {
    const ORDER: [&str; 9] = [
        "",
        "transmittance",
        "emission",
        "single_scatter",
        "multiple_scatter",
        "surface",
        "Mo",
        "subsurface",
        "Z",
    ];
    let mut layers = img.layers();
    layers.sort_by_key(|l| {
        (
            ORDER.iter().position(|o| o == l).unwrap_or(ORDER.len()),
            l.clone(),
        )
    });
    layers
}

/// sRGB OETF (IEC 61966-2-1) of a linear value, clamped, to 8 bits.
fn srgb8(v: f32) -> u8 {
    let v = if v.is_nan() { 0.0 } else { v.clamp(0.0, 1.0) };
    let e = if v <= 0.003_130_8 {
        12.92 * v
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    };
    (e * 255.0 + 0.5) as u8
}

/// One panel's RGB8 pixels over the data window.
fn tonemap_layer(img: &ExrImage, layer: &str, exposure: f32) -> Vec<[u8; 3]> {
    let names = img.layer_channels(layer);
    let comp = |c: &str| {
        names
            .iter()
            .find(|n| n.rsplit('.').next() == Some(c))
            .and_then(|n| img.channel(n))
    };
    let n = img.width() * img.height();
    let is_depth = names.len() == 1 && matches!(names[0].rsplit('.').next(), Some("Z" | "depth"));
    if is_depth {
        // Depth is not radiance: normalise its finite range, +inf (no hit) is far.
        let z = img.channel(names[0]).unwrap();
        let finite = z.iter().copied().filter(|v| v.is_finite());
        let lo = finite.clone().fold(f32::INFINITY, f32::min);
        let hi = finite.fold(f32::NEG_INFINITY, f32::max);
        let span = if hi > lo { hi - lo } else { 1.0 };
        return z
            .iter()
            .map(|&v| {
                let t = if v == f32::INFINITY {
                    1.0
                } else if v.is_finite() {
                    (v - lo) / span
                } else {
                    0.0
                };
                let g = (t.clamp(0.0, 1.0) * 255.0 + 0.5) as u8;
                [g, g, g]
            })
            .collect();
    }
    let planes: [Option<&[f32]>; 3] = match (comp("R"), comp("G"), comp("B")) {
        (Some(r), Some(g), Some(b)) => [Some(r), Some(g), Some(b)],
        _ if names.len() == 1 => [img.channel(names[0]); 3],
        _ => [0, 1, 2].map(|i| names.get(i).and_then(|n| img.channel(n))),
    };
    let gain = exposure.exp2();
    (0..n)
        .map(|i| planes.map(|p| p.map_or(0, |p| srgb8(p[i] * gain))))
        .collect()
}

/// 5x7 glyphs, one byte per row, bit 4 = leftmost column.
const UPPER: [[u8; 7]; 26] = [
    [0x0E, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11],
    [0x1E, 0x11, 0x11, 0x1E, 0x11, 0x11, 0x1E],
    [0x0E, 0x11, 0x10, 0x10, 0x10, 0x11, 0x0E],
    [0x1C, 0x12, 0x11, 0x11, 0x11, 0x12, 0x1C],
    [0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x1F],
    [0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x10],
    [0x0E, 0x11, 0x10, 0x17, 0x11, 0x11, 0x0F],
    [0x11, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11],
    [0x0E, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E],
    [0x07, 0x02, 0x02, 0x02, 0x02, 0x12, 0x0C],
    [0x11, 0x12, 0x14, 0x18, 0x14, 0x12, 0x11],
    [0x10, 0x10, 0x10, 0x10, 0x10, 0x10, 0x1F],
    [0x11, 0x1B, 0x15, 0x15, 0x11, 0x11, 0x11],
    [0x11, 0x11, 0x19, 0x15, 0x13, 0x11, 0x11],
    [0x0E, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E],
    [0x1E, 0x11, 0x11, 0x1E, 0x10, 0x10, 0x10],
    [0x0E, 0x11, 0x11, 0x11, 0x15, 0x12, 0x0D],
    [0x1E, 0x11, 0x11, 0x1E, 0x14, 0x12, 0x11],
    [0x0F, 0x10, 0x10, 0x0E, 0x01, 0x01, 0x1E],
    [0x1F, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04],
    [0x11, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E],
    [0x11, 0x11, 0x11, 0x11, 0x11, 0x0A, 0x04],
    [0x11, 0x11, 0x11, 0x15, 0x15, 0x15, 0x0A],
    [0x11, 0x11, 0x0A, 0x04, 0x0A, 0x11, 0x11],
    [0x11, 0x11, 0x11, 0x0A, 0x04, 0x04, 0x04],
    [0x1F, 0x01, 0x02, 0x04, 0x08, 0x10, 0x1F],
];
const LOWER: [[u8; 7]; 26] = [
    [0x00, 0x00, 0x0E, 0x01, 0x0F, 0x11, 0x0F],
    [0x10, 0x10, 0x16, 0x19, 0x11, 0x11, 0x1E],
    [0x00, 0x00, 0x0E, 0x10, 0x10, 0x11, 0x0E],
    [0x01, 0x01, 0x0D, 0x13, 0x11, 0x11, 0x0F],
    [0x00, 0x00, 0x0E, 0x11, 0x1F, 0x10, 0x0E],
    [0x06, 0x09, 0x08, 0x1C, 0x08, 0x08, 0x08],
    [0x00, 0x0F, 0x11, 0x11, 0x0F, 0x01, 0x0E],
    [0x10, 0x10, 0x16, 0x19, 0x11, 0x11, 0x11],
    [0x04, 0x00, 0x0C, 0x04, 0x04, 0x04, 0x0E],
    [0x02, 0x00, 0x06, 0x02, 0x02, 0x12, 0x0C],
    [0x10, 0x10, 0x12, 0x14, 0x18, 0x14, 0x12],
    [0x0C, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E],
    [0x00, 0x00, 0x1A, 0x15, 0x15, 0x11, 0x11],
    [0x00, 0x00, 0x16, 0x19, 0x11, 0x11, 0x11],
    [0x00, 0x00, 0x0E, 0x11, 0x11, 0x11, 0x0E],
    [0x00, 0x00, 0x1E, 0x11, 0x1E, 0x10, 0x10],
    [0x00, 0x00, 0x0D, 0x13, 0x0F, 0x01, 0x01],
    [0x00, 0x00, 0x16, 0x19, 0x10, 0x10, 0x10],
    [0x00, 0x00, 0x0E, 0x10, 0x0E, 0x01, 0x1E],
    [0x08, 0x08, 0x1C, 0x08, 0x08, 0x09, 0x06],
    [0x00, 0x00, 0x11, 0x11, 0x11, 0x13, 0x0D],
    [0x00, 0x00, 0x11, 0x11, 0x11, 0x0A, 0x04],
    [0x00, 0x00, 0x11, 0x11, 0x15, 0x15, 0x0A],
    [0x00, 0x00, 0x11, 0x0A, 0x04, 0x0A, 0x11],
    [0x00, 0x00, 0x11, 0x11, 0x0F, 0x01, 0x0E],
    [0x00, 0x00, 0x1F, 0x02, 0x04, 0x08, 0x1F],
];
const DIGITS: [[u8; 7]; 10] = [
    [0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E],
    [0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E],
    [0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F],
    [0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E],
    [0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02],
    [0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E],
    [0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E],
    [0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08],
    [0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E],
    [0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C],
];

/// The glyph of `c`; characters outside the table draw as a hollow box.
pub fn glyph(c: char) -> [u8; 7] {
    match c {
        'A'..='Z' => UPPER[c as usize - 'A' as usize],
        'a'..='z' => LOWER[c as usize - 'a' as usize],
        '0'..='9' => DIGITS[c as usize - '0' as usize],
        '_' => [0, 0, 0, 0, 0, 0, 0x1F],
        '.' => [0, 0, 0, 0, 0, 0x0C, 0x0C],
        ':' => [0, 0x0C, 0x0C, 0, 0x0C, 0x0C, 0],
        '-' => [0, 0, 0, 0x1F, 0, 0, 0],
        ' ' => [0; 7],
        _ => [0x1F, 0x11, 0x11, 0x11, 0x11, 0x11, 0x1F],
    }
}

/// An RGB8 canvas.
struct Canvas {
    w: u32,
    h: u32,
    px: Vec<u8>,
}

impl Canvas {
    fn fill(&mut self, x0: u32, y0: u32, w: u32, h: u32, v: [u8; 3]) {
        for y in y0..(y0 + h).min(self.h) {
            for x in x0..(x0 + w).min(self.w) {
                let i = 3 * (y * self.w + x) as usize;
                self.px[i..i + 3].copy_from_slice(&v);
            }
        }
    }

    /// Draw `text` at (`x0`, `y0`), clipped to `max_w` pixels.
    fn text(&mut self, x0: u32, y0: u32, max_w: u32, scale: u32, text: &str) {
        let fg = [LABEL_FG; 3];
        for (k, c) in text.chars().enumerate() {
            let cx = x0 + k as u32 * 6 * scale;
            if cx + 5 * scale > x0 + max_w {
                break;
            }
            for (row, bits) in glyph(c).iter().enumerate() {
                for col in 0..5 {
                    if bits & (0x10 >> col) != 0 {
                        self.fill(cx + col * scale, y0 + row as u32 * scale, scale, scale, fg);
                    }
                }
            }
        }
    }
}

/// Write a contact sheet of every layer of `path_in` to the PNG `path_out`.
/// Colour panels are scaled by `2^exposure` then sRGB-encoded; `Z` is
/// normalised to its finite range. Each panel is the display window, with
/// the data window in place and the rest left as background.
pub fn preview(path_in: &Path, path_out: &Path, exposure: f32) -> Result<()> {
    if !exposure.is_finite() {
        return Err(Error::setting(
            "exposure",
            format!("must be finite, got {exposure}"),
        ));
    }
    crate::fs::check_extension(path_out, &["png"], "preview")?;
    crate::fs::refuse_overwrite(path_out, &[path_in])?;
    let img = read_exr(path_in)?;
    let layers = ordered_layers(&img);
    let (pw, ph) = img.display;
    if pw == 0 || ph == 0 || layers.is_empty() {
        return Err(Error::invalid(
            path_in,
            "display window",
            "nothing to preview",
        ));
    }
    let (cols, rows) = grid(layers.len() as u32);
    let lh = label_height(pw);
    let mut c = Canvas {
        w: cols * pw + (cols + 1) * GAP,
        h: rows * (ph + lh) + (rows + 1) * GAP,
        px: Vec::new(),
    };
    c.px = vec![BACKGROUND; 3 * (c.w * c.h) as usize];
    let [dx0, _, dy0, _] = img.data_window;
    for (k, layer) in layers.iter().enumerate() {
        let (col, row) = (k as u32 % cols, k as u32 / cols);
        let (x0, y0) = (GAP + col * (pw + GAP), GAP + row * (ph + lh + GAP));
        c.fill(x0, y0, pw, lh, [LABEL_BG; 3]);
        let name = if layer.is_empty() {
            "beauty"
        } else {
            layer.as_str()
        };
        c.text(x0 + 2, y0 + 2, pw - 2, font_scale(pw), name);
        let panel = tonemap_layer(&img, layer, exposure);
        for (i, rgb) in panel.iter().enumerate() {
            let x = dx0 + (i % img.width()) as i32;
            let y = dy0 + (i / img.width()) as i32;
            // Overscan outside the display window is not shown.
            if (0..pw as i32).contains(&x) && (0..ph as i32).contains(&y) {
                c.fill(x0 + x as u32, y0 + lh + y as u32, 1, 1, *rgb);
            }
        }
    }
    write_png(path_out, &c)
}

fn write_png(path: &Path, c: &Canvas) -> Result<()> {
    let mut tmp = crate::fs::temp_file_beside(path)?;
    let png_err = |e: png::EncodingError| match e {
        png::EncodingError::IoError(io) => Error::io(path, io),
        other => Error::invalid(path, "png", other.to_string()),
    };
    {
        let mut out = BufWriter::new(tmp.as_file_mut());
        let mut enc = png::Encoder::new(&mut out, c.w, c.h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut w = enc.write_header().map_err(png_err)?;
        w.write_image_data(&c.px).map_err(png_err)?;
        w.finish().map_err(png_err)?;
        out.flush().map_err(|e| Error::io(path, e))?;
    }
    tmp.persist(path).map_err(|e| Error::io(path, e.error))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_is_near_square() {
        assert_eq!(grid(1), (1, 1));
        assert_eq!(grid(2), (2, 1));
        assert_eq!(grid(5), (3, 2));
        assert_eq!(grid(8), (3, 3));
        assert_eq!(grid(9), (3, 3));
    }

    #[test]
    fn srgb_oetf_endpoints_and_knee() {
        assert_eq!(srgb8(0.0), 0);
        assert_eq!(srgb8(1.0), 255);
        assert_eq!(srgb8(7.0), 255);
        assert_eq!(srgb8(f32::NAN), 0);
        // 18 % grey encodes to ~0.4613 (118/255).
        assert_eq!(srgb8(0.18), 118);
    }

    #[test]
    fn every_label_character_has_a_distinct_glyph() {
        let chars: Vec<char> = ('a'..='z')
            .chain('A'..='Z')
            .chain('0'..='9')
            .chain("_.:-".chars())
            .collect();
        let boxed = glyph('#');
        for (i, &a) in chars.iter().enumerate() {
            assert_ne!(glyph(a), boxed, "{a}");
            assert!(glyph(a).iter().all(|r| r & !0x1F == 0), "{a} wider than 5");
            for &b in &chars[i + 1..] {
                assert_ne!(glyph(a), glyph(b), "{a} and {b} look alike");
            }
        }
    }
}
