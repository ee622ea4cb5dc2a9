//! `murk merge TILES... -o FULL.exr`: assemble farm tiles (EXRs sharing a
//! display window, with disjoint data windows) into one EXR.
//!
//! Pixels are box-filtered per pixel (see `film`), so copying each tile's
//! samples unchanged, and its header attributes byte for byte (less
//! `murk:tile`), gives exactly the file a single render would write: the
//! same bytes, since both go through `exr_scanline`.

use std::path::{Path, PathBuf};

use exr::prelude::*;

use crate::error::{Error, Result};
use crate::output::exr::flat::{
    FlatImage, ATTR_EXPOSURE, ATTR_SAMPLER, ATTR_SCENE_HASH, ATTR_SEED, ATTR_SPP, ATTR_TILE,
};
use crate::output::exr::header::{read_header, RawHeader};
use crate::output::exr::scanline::{
    Channel, Compression as Packing, Samples, ScanlineImage, STRUCTURAL,
};

/// A tile's data window as `[x0, y0, x1, y1)` in file coordinates.
type Window = [i64; 4];

struct Tile {
    path: PathBuf,
    image: FlatImage,
    /// The header as stored, so attributes are copied byte for byte.
    header: RawHeader,
    window: Window,
}

fn read_tile(path: &Path) -> Result<Tile> {
    let image: FlatImage = crate::output::exr::read::read_flat(path)?;
    if image.layer_data.len() != 1 {
        return Err(Error::invalid(
            path,
            "parts",
            format!(
                "{} parts; tiles are single-part files",
                image.layer_data.len()
            ),
        ));
    }
    let l = &image.layer_data[0];
    let p = l.attributes.layer_position;
    let window = [
        p.x() as i64,
        p.y() as i64,
        p.x() as i64 + l.size.x() as i64,
        p.y() as i64 + l.size.y() as i64,
    ];
    let header = read_header(path)?;
    Ok(Tile {
        path: path.to_path_buf(),
        image,
        header,
        window,
    })
}

/// Refuse a tile that differs from the first in anything but its window,
/// with a sentence saying what each file holds.
fn check_same(first: &Tile, t: &Tile) -> Result<()> {
    let mismatch = |field: &str, here: String, there: String| {
        Err(Error::invalid(
            &t.path,
            field,
            format!(
                "is {here} here but {there} in {}; tiles of one render share it",
                first.path.display()
            ),
        ))
    };
    let (a, b) = (&first.image, &t.image);
    let bounds = |w: &IntegerBounds| {
        let m = w.max();
        format!(
            "({}, {})..({}, {})",
            w.position.x(),
            w.position.y(),
            m.x(),
            m.y()
        )
    };
    if a.attributes.display_window != b.attributes.display_window {
        return mismatch(
            "display window",
            bounds(&b.attributes.display_window),
            bounds(&a.attributes.display_window),
        );
    }
    let (la, lb) = (&a.layer_data[0], &b.layer_data[0]);
    let chans = |l: &Layer<AnyChannels<FlatSamples>>| -> String {
        l.channel_data
            .list
            .iter()
            .map(|c| format!("{} ({})", c.name, kind(&c.sample_data)))
            .collect::<Vec<_>>()
            .join(", ")
    };
    if chans(la) != chans(lb) {
        return mismatch("channels", chans(lb), chans(la));
    }
    if la.encoding != lb.encoding {
        let enc = |l: &Layer<AnyChannels<FlatSamples>>| format!("{}", l.encoding.compression);
        return mismatch("compression", enc(lb), enc(la));
    }
    // The camera (a --handedness override changes it, not the scene hash).
    if la.attributes.world_to_camera != lb.attributes.world_to_camera {
        let m = |l: &Layer<AnyChannels<FlatSamples>>| match l.attributes.world_to_camera {
            Some(m) => format!(
                "[{}]",
                m.iter()
                    .map(|v| v.to_string())
                    .collect::<Vec<_>>()
                    .join(" ")
            ),
            None => "missing".into(),
        };
        return mismatch("worldToCamera", m(lb), m(la));
    }
    for key in [
        ATTR_SCENE_HASH,
        ATTR_SPP,
        ATTR_SEED,
        ATTR_EXPOSURE,
        ATTR_SAMPLER,
    ] {
        let (va, vb) = (
            la.attributes.other.get(key.as_bytes()),
            lb.attributes.other.get(key.as_bytes()),
        );
        if va != vb {
            let show = |v: Option<&AttributeValue>| {
                v.map_or("missing".to_string(), |v| {
                    format!("{:?}", crate::output::exr::read::attribute_string(v))
                })
            };
            return mismatch(key, show(vb), show(va));
        }
    }
    Ok(())
}

/// `murk:tile` of a tile: `Some((i, n))`, `None` for files not written by `--tile`.
fn tile_attr(t: &Tile) -> Result<Option<(u32, u32)>> {
    let attrs = &t.image.layer_data[0].attributes.other;
    let Some(v) = attrs.get(&Text::from(ATTR_TILE)) else {
        return Ok(None);
    };
    let bad = || Error::invalid(&t.path, ATTR_TILE, format!("expected text I/N, got {v:?}"));
    let AttributeValue::Text(s) = v else {
        return Err(bad());
    };
    let s = s.to_string();
    let (i, n) = s.split_once('/').ok_or_else(bad)?;
    match (i.parse::<u32>(), n.parse::<u32>()) {
        (Ok(i), Ok(n)) if i < n => Ok(Some((i, n))),
        _ => Err(bad()),
    }
}

/// Farm tiles (`murk:tile = I/N`) must be all N of one split, each once:
/// a missing edge band would otherwise merge into a smaller, valid-looking image.
fn check_tile_indices(tiles: &[Tile]) -> Result<()> {
    let tags: Vec<Option<(u32, u32)>> = tiles.iter().map(tile_attr).collect::<Result<_>>()?;
    let Some(&Some((_, n))) = tags.iter().find(|t| t.is_some()) else {
        return Ok(());
    };
    // N comes from a file: bound it (each band has at least one row) before
    // allocating.
    let rows = tiles[0].image.attributes.display_window.size.height();
    if n as usize > rows {
        return Err(Error::invalid(
            &tiles[0].path,
            ATTR_TILE,
            format!("split into {n} row bands, more than the frame's {rows} rows"),
        ));
    }
    let mut seen: Vec<Option<&Path>> = vec![None; n as usize];
    for (t, tag) in tiles.iter().zip(&tags) {
        match *tag {
            None => {
                return Err(Error::invalid(
                    &t.path,
                    ATTR_TILE,
                    format!("missing, while the other tiles are a {n}-tile split"),
                ))
            }
            Some((_, m)) if m != n => {
                return Err(Error::invalid(
                    &t.path,
                    ATTR_TILE,
                    format!("a {m}-tile split, the others are a {n}-tile split"),
                ))
            }
            Some((i, _)) => {
                if let Some(prev) = seen[i as usize] {
                    return Err(Error::invalid(
                        &t.path,
                        ATTR_TILE,
                        format!("tile {i}/{n} given twice (also {})", prev.display()),
                    ));
                }
                seen[i as usize] = Some(&t.path);
            }
        }
    }
    let missing: Vec<String> = (0..n)
        .filter(|&i| seen[i as usize].is_none())
        .map(|i| format!("{i}/{n}"))
        .collect();
    if !missing.is_empty() {
        let names: Vec<String> = tiles.iter().map(|t| t.path.display().to_string()).collect();
        return Err(Error::invalid(
            &tiles[0].path,
            ATTR_TILE,
            format!(
                "missing tiles {} (given: {})",
                missing.join(", "),
                names.join(", ")
            ),
        ));
    }
    Ok(())
}

fn kind(s: &FlatSamples) -> &'static str {
    match s {
        FlatSamples::F16(_) => "half",
        FlatSamples::F32(_) => "float",
        FlatSamples::U32(_) => "uint",
    }
}

fn area(w: &Window) -> i64 {
    (w[2] - w[0]) * (w[3] - w[1])
}

/// The tiles' windows must be pairwise disjoint and fill their bounding box.
fn check_cover(tiles: &[Tile]) -> Result<Window> {
    for (i, a) in tiles.iter().enumerate() {
        for b in &tiles[i + 1..] {
            let (wa, wb) = (&a.window, &b.window);
            if wa[0].max(wb[0]) < wa[2].min(wb[2]) && wa[1].max(wb[1]) < wa[3].min(wb[3]) {
                return Err(Error::invalid(
                    &b.path,
                    "data window",
                    format!("{wb:?} overlaps {wa:?} of {}", a.path.display()),
                ));
            }
        }
    }
    let mut u = tiles[0].window;
    for t in tiles {
        u = [
            u[0].min(t.window[0]),
            u[1].min(t.window[1]),
            u[2].max(t.window[2]),
            u[3].max(t.window[3]),
        ];
    }
    let covered: i64 = tiles.iter().map(|t| area(&t.window)).sum();
    if covered != area(&u) {
        let names: Vec<String> = tiles.iter().map(|t| t.path.display().to_string()).collect();
        return Err(Error::invalid(
            &tiles[0].path,
            "data window",
            format!(
                "tiles cover {covered} of the {} pixels of their union [x {}..{}, y {}..{}]; \
                 missing coverage among {}",
                area(&u),
                u[0],
                u[2],
                u[1],
                u[3],
                names.join(", ")
            ),
        ));
    }
    Ok(u)
}

/// Copy the rows of `src` (a `sw`-wide plane at (`ox`, `oy`)) into `dst` (`dw` wide).
fn blit(dst: &mut FlatSamples, dw: usize, src: &FlatSamples, sw: usize, ox: usize, oy: usize) {
    fn rows<T: Copy>(d: &mut [T], dw: usize, s: &[T], sw: usize, ox: usize, oy: usize) {
        for (y, row) in s.chunks_exact(sw).enumerate() {
            let at = (oy + y) * dw + ox;
            d[at..at + sw].copy_from_slice(row);
        }
    }
    match (dst, src) {
        (FlatSamples::F16(d), FlatSamples::F16(s)) => rows(d, dw, s, sw, ox, oy),
        (FlatSamples::F32(d), FlatSamples::F32(s)) => rows(d, dw, s, sw, ox, oy),
        (FlatSamples::U32(d), FlatSamples::U32(s)) => rows(d, dw, s, sw, ox, oy),
        _ => unreachable!("sample types were checked equal"),
    }
}

/// Merge `tiles` into `out`: values copied bit for bit, the first tile's
/// attributes, compression and channel types kept.
pub fn merge(tiles: &[PathBuf], out: &Path) -> Result<()> {
    if tiles.is_empty() {
        return Err(Error::setting("tiles", "no tile to merge"));
    }
    crate::fs::check_extension(out, &["exr"], "merge")?;
    let inputs: Vec<&Path> = tiles.iter().map(|p| p.as_path()).collect();
    crate::fs::refuse_overwrite(out, &inputs)?;
    let tiles: Vec<Tile> = tiles.iter().map(|p| read_tile(p)).collect::<Result<_>>()?;
    for t in &tiles[1..] {
        check_same(&tiles[0], t)?;
    }
    check_tile_indices(&tiles)?;
    let u = check_cover(&tiles)?;
    let (w, h) = ((u[2] - u[0]) as usize, (u[3] - u[1]) as usize);
    let first = &tiles[0].image.layer_data[0];
    let mut channels: Vec<AnyChannel<FlatSamples>> = first
        .channel_data
        .list
        .iter()
        .map(|c| {
            let n = w * h;
            let data = match c.sample_data {
                FlatSamples::F16(_) => FlatSamples::F16(vec![f16::ZERO; n]),
                FlatSamples::F32(_) => FlatSamples::F32(vec![0.0; n]),
                FlatSamples::U32(_) => FlatSamples::U32(vec![0; n]),
            };
            AnyChannel {
                name: c.name.clone(),
                sample_data: data,
                quantize_linearly: c.quantize_linearly,
                sampling: c.sampling,
            }
        })
        .collect();
    for t in &tiles {
        let l = &t.image.layer_data[0];
        let (ox, oy) = ((t.window[0] - u[0]) as usize, (t.window[1] - u[1]) as usize);
        for (dst, src) in channels.iter_mut().zip(&l.channel_data.list) {
            blit(
                &mut dst.sample_data,
                w,
                &src.sample_data,
                l.size.x(),
                ox,
                oy,
            );
        }
    }
    let head = &tiles[0].header;
    let code = head
        .get("compression")
        .and_then(|a| a.value.first().copied())
        .unwrap_or(u8::MAX);
    let compression = Packing::from_code(code).ok_or_else(|| {
        Error::invalid(
            &tiles[0].path,
            "compression",
            format!("code {code}: merge writes only ZIP, ZIPS or uncompressed tiles (murk's)"),
        )
    })?;
    // The merged file is the whole render, not a tile; one tile's render
    // time (`--provenance`) would misstate the whole one's.
    let attributes = head
        .attributes
        .iter()
        .filter(|a| {
            a.name != ATTR_TILE
                && a.name != crate::output::exr::flat::ATTR_RENDER_TIME
                && !STRUCTURAL.contains(&a.name.as_str())
        })
        .cloned()
        .collect();
    let channels = channels
        .into_iter()
        .map(|c| Channel {
            name: c.name.to_string(),
            samples: match c.sample_data {
                FlatSamples::F16(v) => Samples::F16(v),
                FlatSamples::F32(v) => Samples::F32(v),
                FlatSamples::U32(v) => Samples::U32(v),
            },
            linear: c.quantize_linearly,
        })
        .collect();
    let d = tiles[0].image.attributes.display_window;
    let (dx, dy) = (d.position.x(), d.position.y());
    ScanlineImage {
        display: [
            dx,
            dy,
            dx + d.size.width() as i32 - 1,
            dy + d.size.height() as i32 - 1,
        ],
        data: [u[0] as i32, u[1] as i32, u[2] as i32 - 1, u[3] as i32 - 1],
        compression,
        channels,
        attributes,
    }
    .write(out)
}
