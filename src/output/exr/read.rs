//! Read any flat OpenEXR (half/float/uint, single or multi-part) into plain
//! f32 planes, for `murk diff`, `murk preview` and tests.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use exr::prelude::*;

use crate::error::{Error, Result};
use crate::output::exr::flat::FlatImage;

/// An EXR as f32 planes over its data window.
#[derive(Clone, Debug, PartialEq)]
pub struct ExrImage {
    /// The file it came from (errors about it name this).
    pub path: PathBuf,
    /// Display window size (full frame).
    pub display: (u32, u32),
    /// Data window `[x0, x1, y0, y1]` (exclusive ends) relative to the
    /// display window's top-left corner; may reach outside it (overscan).
    pub data_window: [i32; 4],
    /// Channels sorted by name, each row-major over the data window.
    pub channels: Vec<(String, Vec<f32>)>,
    /// Header attributes, stringified (see `attribute_string`). In a
    /// multi-part file per-part attributes are prefixed `part.`.
    pub attributes: BTreeMap<String, String>,
}

impl ExrImage {
    pub fn width(&self) -> usize {
        (self.data_window[1] - self.data_window[0]) as usize
    }

    pub fn height(&self) -> usize {
        (self.data_window[3] - self.data_window[2]) as usize
    }

    pub fn channel(&self, name: &str) -> Option<&[f32]> {
        self.channels
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_slice())
    }

    /// Distinct layer names, sorted (`""` is the beauty; see `layer_of`).
    pub fn layers(&self) -> Vec<String> {
        let mut out: Vec<String> = self
            .channels
            .iter()
            .map(|(n, _)| layer_of(n).to_string())
            .collect();
        out.sort();
        out.dedup();
        out
    }

    /// Channel names of one layer, in name order.
    pub fn layer_channels(&self, layer: &str) -> Vec<&str> {
        self.channels
            .iter()
            .map(|(n, _)| n.as_str())
            .filter(|n| layer_of(n) == layer)
            .collect()
    }
}

/// Layer of a channel: the part before the last `.`. Root `R,G,B,A` form the
/// beauty layer `""`; any other root channel (murk's `Z`) is its own layer.
pub fn layer_of(channel: &str) -> &str {
    match channel.rfind('.') {
        Some(i) => &channel[..i],
        None if matches!(channel, "R" | "G" | "B" | "A") => "",
        None => channel,
    }
}

/// Map an exr crate error to the crate error, naming the file.
pub(crate) fn exr_error(path: &Path, e: exr::error::Error) -> Error {
    match e {
        exr::error::Error::Io(io) => Error::io(path, io),
        other => Error::invalid(path, "exr", other.to_string()),
    }
}

/// Every part, channel and attribute of `path`, samples in their stored type
/// (merge copies them bit for bit; `read_exr` converts to f32).
pub fn read_flat(path: &Path) -> Result<FlatImage> {
    check_header(path)?;
    read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .all_layers()
        .all_attributes()
        .from_file(path)
        .map_err(|e| exr_error(path, e))
}

/// The sizes a file's headers claim, checked before its pixels are read:
/// windows not inverted (the exr crate swaps an inverted box's corners and
/// reads on), within `limits::MAX_IMAGE_PIXELS`, all channels as f32 within
/// `limits::MAX_IMAGE_BYTES`, and no more decoded bytes than any EXR
/// compression could pack into the file (a one-byte change to a window
/// would otherwise allocate gigabytes).
pub fn check_header(path: &Path) -> Result<()> {
    use crate::limits::{MAX_EXR_RATIO, MAX_IMAGE_BYTES, MAX_IMAGE_PIXELS};
    let len = crate::fs::regular_file(path)?;
    let raw = crate::output::exr::header::read_header(path)?;
    for name in ["displayWindow", "dataWindow"] {
        let Some(a) = raw.get(name) else { continue };
        if a.value.len() != 16 {
            return Err(Error::invalid(path, name, "is not a box2i (16 bytes)"));
        }
        let v: Vec<i64> = a
            .value
            .chunks_exact(4)
            .map(|c| i32::from_le_bytes([c[0], c[1], c[2], c[3]]) as i64)
            .collect();
        let (w, h) = (v[2] - v[0] + 1, v[3] - v[1] + 1);
        if w < 1 || h < 1 {
            return Err(Error::invalid(
                path,
                name,
                format!(
                    "is inverted ({} {} {} {}: the maximum is below the minimum)",
                    v[0], v[1], v[2], v[3]
                ),
            ));
        }
        if (w * h) as u64 > MAX_IMAGE_PIXELS {
            return Err(Error::invalid(
                path,
                name,
                format!("{w}x{h} is more than {MAX_IMAGE_PIXELS} pixels"),
            ));
        }
    }
    let meta = exr::meta::MetaData::read_from_file(path, false).map_err(|e| exr_error(path, e))?;
    let (mut decoded, mut stored) = (0u64, 0u64);
    let mut union: Option<(i64, i64, i64, i64)> = None;
    for (i, h) in meta.headers.iter().enumerate() {
        let px = h.layer_size.x() as u64 * h.layer_size.y() as u64;
        if px > MAX_IMAGE_PIXELS {
            return Err(Error::invalid(
                path,
                format!("part {i} dataWindow"),
                format!(
                    "{}x{} is more than {MAX_IMAGE_PIXELS} pixels",
                    h.layer_size.x(),
                    h.layer_size.y()
                ),
            ));
        }
        let n = h.channels.list.len() as u64;
        decoded += px * n * 4;
        stored += px
            * h.channels
                .list
                .iter()
                .map(|c| c.sample_type.bytes_per_sample() as u64)
                .sum::<u64>();
        let p = h.own_attributes.layer_position;
        let (x0, y0) = (p.x() as i64, p.y() as i64);
        let (x1, y1) = (x0 + h.layer_size.x() as i64, y0 + h.layer_size.y() as i64);
        union = Some(match union {
            None => (x0, y0, x1, y1),
            Some(u) => (u.0.min(x0), u.1.min(y0), u.2.max(x1), u.3.max(y1)),
        });
    }
    // Parts of different windows are placed in their union (`read_exr`).
    if let Some((x0, y0, x1, y1)) = union {
        let channels: u64 = meta
            .headers
            .iter()
            .map(|h| h.channels.list.len() as u64)
            .sum();
        decoded = decoded.max(((x1 - x0) * (y1 - y0)) as u64 * channels * 4);
    }
    if decoded > MAX_IMAGE_BYTES {
        return Err(Error::invalid(
            path,
            "dataWindow",
            format!("the channels take {decoded} bytes decoded, more than {MAX_IMAGE_BYTES}"),
        ));
    }
    if stored > len.saturating_mul(MAX_EXR_RATIO) {
        return Err(Error::invalid(
            path,
            "dataWindow",
            format!("claims {stored} bytes of pixels, more than a {len}-byte file can hold"),
        ));
    }
    Ok(())
}

/// The bit patterns of a channel's samples, whatever their type: what
/// "bit-identical" compares (f16 widened, not converted).
pub fn sample_bits(s: &FlatSamples) -> Vec<u32> {
    match s {
        FlatSamples::F16(v) => v.iter().map(|x| x.to_bits() as u32).collect(),
        FlatSamples::F32(v) => v.iter().map(|x| x.to_bits()).collect(),
        FlatSamples::U32(v) => v.clone(),
    }
}

/// Read `path`. Multi-part files are flattened: channels of a named part are
/// called `part.channel`, and parts with different data windows are placed in
/// their union, zero outside each part's own window (as compositors treat it).
pub fn read_exr(path: &Path) -> Result<ExrImage> {
    let image = read_flat(path)?;
    let disp = image.attributes.display_window;
    let (dx, dy) = (disp.position.x(), disp.position.y());
    let mut attributes = BTreeMap::new();
    attributes.insert("displayWindow".into(), bounds_string(disp));
    attributes.insert(
        "pixelAspectRatio".into(),
        image.attributes.pixel_aspect.to_string(),
    );
    for (k, v) in &image.attributes.other {
        attributes.insert(k.to_string(), attribute_string(v));
    }
    let multi = image.layer_data.len() > 1;
    // Union of the parts' data windows, relative to the display origin.
    let mut win = [i32::MAX, i32::MIN, i32::MAX, i32::MIN];
    for l in &image.layer_data {
        let p = l.attributes.layer_position;
        win[0] = win[0].min(p.x() - dx);
        win[1] = win[1].max(p.x() - dx + l.size.x() as i32);
        win[2] = win[2].min(p.y() - dy);
        win[3] = win[3].max(p.y() - dy + l.size.y() as i32);
    }
    let (w, h) = ((win[1] - win[0]) as usize, (win[3] - win[2]) as usize);
    let mut channels: Vec<(String, Vec<f32>)> = Vec::new();
    for (i, l) in image.layer_data.iter().enumerate() {
        let part = l.attributes.layer_name.as_ref().map(|t| t.to_string());
        let prefix = match (&part, multi) {
            (Some(p), true) => format!("{p}."),
            (None, true) => format!("part{i}."),
            _ => String::new(),
        };
        layer_attributes(&l.attributes, l, &prefix, &mut attributes);
        let ox = (l.attributes.layer_position.x() - dx - win[0]) as usize;
        let oy = (l.attributes.layer_position.y() - dy - win[2]) as usize;
        for c in &l.channel_data.list {
            if c.sampling != Vec2(1, 1) {
                return Err(Error::invalid(
                    path,
                    format!("channel {}", c.name),
                    "subsampled channels are not supported",
                ));
            }
            let name = match &part {
                Some(p) if multi => format!("{p}.{}", c.name),
                _ => c.name.to_string(),
            };
            if channels.iter().any(|(n, _)| *n == name) {
                return Err(Error::invalid(path, name, "channel appears in two parts"));
            }
            let src: Vec<f32> = c.sample_data.values_as_f32().collect();
            let plane = if (ox, oy, l.size.x(), l.size.y()) == (0, 0, w, h) {
                src
            } else {
                let mut plane = vec![0.0; w * h];
                for (y, row) in src.chunks_exact(l.size.x().max(1)).enumerate() {
                    let at = (oy + y) * w + ox;
                    plane[at..at + row.len()].copy_from_slice(row);
                }
                plane
            };
            channels.push((name, plane));
        }
    }
    channels.sort_by(|a, b| a.0.cmp(&b.0));
    Ok(ExrImage {
        path: path.to_path_buf(),
        display: (disp.size.x() as u32, disp.size.y() as u32),
        data_window: win,
        channels,
        attributes,
    })
}

/// The standard per-part attributes murk and common renderers write, plus
/// every custom one.
fn layer_attributes(
    a: &LayerAttributes,
    l: &Layer<AnyChannels<FlatSamples>>,
    prefix: &str,
    out: &mut BTreeMap<String, String>,
) {
    let mut put = |k: &str, v: String| {
        out.insert(format!("{prefix}{k}"), v);
    };
    put(
        "dataWindow",
        bounds_string(IntegerBounds::new(a.layer_position, l.size)),
    );
    put("compression", format!("{:?}", l.encoding.compression));
    if let Some(n) = &a.layer_name {
        put("name", n.to_string());
    }
    let texts = [
        ("software", &a.software_name),
        ("owner", &a.owner),
        ("comments", &a.comments),
        ("capDate", &a.capture_date),
        ("view", &a.view_name),
    ];
    for (k, v) in texts {
        if let Some(t) = v {
            put(k, t.to_string());
        }
    }
    let mats = [
        ("worldToCamera", &a.world_to_camera),
        ("worldToNDC", &a.world_to_normalized_device),
    ];
    for (k, v) in mats {
        if let Some(m) = v {
            put(k, attribute_string(&AttributeValue::Matrix4x4(*m)));
        }
    }
    let floats = [
        ("nearClipPlane", a.near_clip_plane),
        ("farClipPlane", a.far_clip_plane),
        ("fieldOfViewHorizontal", a.horizontal_field_of_view),
        ("fieldOfViewVertical", a.vertical_field_of_view),
    ];
    for (k, v) in floats {
        if let Some(f) = v {
            put(k, f.to_string());
        }
    }
    for (k, v) in &a.other {
        put(&k.to_string(), attribute_string(v));
    }
}

/// `x0 y0 x1 y1`, inclusive maxima, as OpenEXR prints a box2i.
fn bounds_string(b: IntegerBounds) -> String {
    let max = b.max();
    format!(
        "{} {} {} {}",
        b.position.x(),
        b.position.y(),
        max.x(),
        max.y()
    )
}

/// Text as is, numbers in Rust's shortest round-trip form, matrices as their
/// 16 values in file order separated by spaces, anything else as debug text.
pub fn attribute_string(v: &AttributeValue) -> String {
    let join = |vals: &[f32]| {
        vals.iter()
            .map(|f| f.to_string())
            .collect::<Vec<_>>()
            .join(" ")
    };
    match v {
        // murk writes text as UTF-8 (the exr crate reads it as Latin-1).
        AttributeValue::Text(t) => String::from_utf8_lossy(t.bytes()).into_owned(),
        AttributeValue::I32(i) => i.to_string(),
        AttributeValue::F32(f) => f.to_string(),
        AttributeValue::F64(f) => f.to_string(),
        AttributeValue::Matrix4x4(m) => join(m),
        AttributeValue::Matrix3x3(m) => join(m),
        AttributeValue::TextVector(t) => t
            .iter()
            .map(|t| String::from_utf8_lossy(t.bytes()).into_owned())
            .collect::<Vec<_>>()
            .join(", "),
        other => format!("{other:?}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::film::{Aov, Film};
    use crate::output::exr::flat::{write_exr, ExrMetadata};

    #[test]
    fn round_trips_a_cropped_film() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.exr");
        let mut film = Film::new(5, 4, [1, 4, 2, 4], vec![Aov::Beauty, Aov::Emission, Aov::Z]);
        for (i, p) in film.pixels.iter_mut().enumerate() {
            p.beauty = crate::Rgb::splat(i as f32);
            p.emission = crate::Rgb::new(0.5, i as f32, 2.0);
            p.z = i as f32 * 10.0;
        }
        let meta = ExrMetadata {
            spp: 3,
            ..Default::default()
        };
        write_exr(&path, &film, &meta, true).unwrap();
        let img = read_exr(&path).unwrap();
        assert_eq!(img.display, (5, 4));
        assert_eq!(img.data_window, [1, 4, 2, 4]);
        assert_eq!(img.layers(), ["", "Z", "emission"]);
        assert_eq!(img.layer_channels(""), ["A", "B", "G", "R"]);
        assert_eq!(img.channel("R").unwrap(), &[0.0, 1.0, 2.0, 3.0, 4.0, 5.0]);
        assert_eq!(
            img.channel("emission.G").unwrap(),
            &[0.0, 1.0, 2.0, 3.0, 4.0, 5.0]
        );
        assert_eq!(
            img.channel("Z").unwrap(),
            &[0.0, 10.0, 20.0, 30.0, 40.0, 50.0]
        );
        assert_eq!(img.attributes["murk:spp"], "3");
        assert_eq!(img.attributes["dataWindow"], "1 2 3 3");
        assert_eq!(img.attributes["compression"], "ZIP16");
        assert_eq!(img.attributes["worldToCamera"].split(' ').count(), 16);
    }

    #[test]
    fn multipart_files_prefix_part_names_and_union_windows() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.exr");
        let part = |name: &str, pos: (i32, i32), size: (usize, usize), v: f32| {
            let n = size.0 * size.1;
            Layer::new(
                size,
                LayerAttributes::named(name).with_position(Vec2(pos.0, pos.1)),
                Encoding::FAST_LOSSLESS,
                AnyChannels::sort(SmallVec::from_vec(vec![AnyChannel::new(
                    "Y",
                    FlatSamples::U32(vec![v as u32; n]),
                )])),
            )
        };
        let image = Image::from_layers(
            ImageAttributes::new(IntegerBounds::new((0, 0), (4, 4))),
            vec![
                part("a", (0, 0), (2, 1), 7.0),
                part("b", (1, 1), (3, 2), 9.0),
            ],
        );
        image.write().to_file(&path).unwrap();
        let img = read_exr(&path).unwrap();
        assert_eq!(img.data_window, [0, 4, 0, 3]);
        assert_eq!(img.layers(), ["a", "b"]);
        #[rustfmt::skip]
        assert_eq!(img.channel("a.Y").unwrap(), &[7.0, 7.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        #[rustfmt::skip]
        assert_eq!(img.channel("b.Y").unwrap(), &[0.0, 0.0, 0.0, 0.0, 0.0, 9.0, 9.0, 9.0, 0.0, 9.0, 9.0, 9.0]);
        assert_eq!(img.attributes["b.name"], "b");
    }

    #[test]
    fn errors_name_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("nope.exr");
        let err = read_exr(&missing).unwrap_err().to_string();
        assert!(err.contains("nope.exr"), "{err}");
        let junk = dir.path().join("junk.exr");
        std::fs::write(&junk, b"not an exr at all").unwrap();
        let err = read_exr(&junk).unwrap_err().to_string();
        assert!(err.contains("junk.exr"), "{err}");
        let cut = dir.path().join("cut.exr");
        let film = Film::new(8, 40, [0, 8, 0, 40], vec![Aov::Beauty]);
        write_exr(&cut, &film, &ExrMetadata::default(), false).unwrap();
        let bytes = std::fs::read(&cut).unwrap();
        std::fs::write(&cut, &bytes[..bytes.len() - 20]).unwrap();
        let err = read_exr(&cut).unwrap_err().to_string();
        assert!(err.contains("cut.exr"), "{err}");
    }
}
