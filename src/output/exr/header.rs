//! OpenEXR header bytes: typed attributes, their fixed order, and a reader
//! of a file's raw attributes (for `murk merge`, which keeps a tile's header
//! verbatim, and for tests that check the order).
//!
//! Layout from the OpenEXR file-layout document ("OpenEXR File Layout",
//! openexr `website/OpenEXRFileLayout.rst`): "Components One and Two: Magic
//! Number and Version Field", "Component Three: Header" → "Attribute Layout",
//! and "Predefined Attribute Types" for the value encodings. Everything is
//! little-endian and densely packed ("Basic Data Types").
//!
//! **Order.** The format does not fix an attribute order, and the exr crate
//! writes its custom attributes in `HashMap` order, so two identical renders
//! differed in bytes. murk writes every attribute, required or not, sorted by
//! the bytes of its name (`strcmp` order). That is the order the reference
//! C++ library produces too: `Imf::Header` keeps its attributes in a
//! `std::map<Name, Attribute*>` compared with `strcmp` and `Header::writeTo`
//! walks that map. So a murk header lists like one written by Nuke, Arnold or
//! OpenImageIO (through libOpenEXR), and the rule has no exceptions to get
//! wrong. (A "required first" order would buy nothing: readers parse the
//! whole header before they use any attribute.)

use std::io::Read;
use std::path::Path;

use crate::error::{Error, Result};

/// `20000630`, the first four bytes of every OpenEXR file ("Magic Number").
pub const MAGIC: i32 = 20_000_630;
/// File format version 2 in the low byte of the version field.
pub const VERSION: u32 = 2;
/// Version-field flag: some name is longer than 31 bytes ("Version Field", bit 10).
pub const FLAG_LONG_NAMES: u32 = 0x400;
/// Version-field flag: the part holds deep data (bit 11, the non-image bit).
pub const FLAG_NON_IMAGE: u32 = 0x800;

/// Longest attribute, type or channel name without / with the long-name bit.
const SHORT_NAME: usize = 31;
const LONG_NAME: usize = 255;

/// One header attribute as stored: name, type name and encoded value.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Attribute {
    pub name: String,
    pub kind: String,
    pub value: Vec<u8>,
}

fn le32(vals: impl IntoIterator<Item = [u8; 4]>) -> Vec<u8> {
    vals.into_iter().flatten().collect()
}

impl Attribute {
    pub fn new(name: &str, kind: &str, value: Vec<u8>) -> Self {
        Attribute {
            name: name.to_string(),
            kind: kind.to_string(),
            value,
        }
    }

    /// `int`.
    pub fn int(name: &str, v: i32) -> Self {
        Self::new(name, "int", v.to_le_bytes().to_vec())
    }

    /// `float`.
    pub fn float(name: &str, v: f32) -> Self {
        Self::new(name, "float", v.to_le_bytes().to_vec())
    }

    /// `string`: the bytes of `s` (UTF-8, as the Cryptomatte specification
    /// asks and OpenImageIO and OpenEXR's Python bindings decode). The
    /// attribute size gives the length.
    pub fn string(name: &str, s: &str) -> Self {
        Self::new(name, "string", s.as_bytes().to_vec())
    }

    /// `v2f`.
    pub fn v2f(name: &str, v: [f32; 2]) -> Self {
        Self::new(name, "v2f", le32(v.map(f32::to_le_bytes)))
    }

    /// `box2i`: `xMin, yMin, xMax, yMax`, inclusive.
    pub fn box2i(name: &str, b: [i32; 4]) -> Self {
        Self::new(name, "box2i", le32(b.map(i32::to_le_bytes)))
    }

    /// `m44f`: 16 floats, Imath's row-major layout.
    pub fn m44f(name: &str, m: [f32; 16]) -> Self {
        Self::new(name, "m44f", le32(m.map(f32::to_le_bytes)))
    }

    /// `chromaticities`: eight floats, the CIE xy of the red, green and blue
    /// primaries and of the white point ("Predefined Attribute Types").
    pub fn chromaticities(name: &str, c: [f32; 8]) -> Self {
        Self::new(name, "chromaticities", le32(c.map(f32::to_le_bytes)))
    }

    /// `compression`: one `unsigned char`.
    pub fn compression(code: u8) -> Self {
        Self::new("compression", "compression", vec![code])
    }

    /// `lineOrder`: `INCREASING_Y` = 0.
    pub fn line_order_increasing() -> Self {
        Self::new("lineOrder", "lineOrder", vec![0])
    }

    /// `chlist` ("Predefined Attribute Types"): per channel its name, a
    /// null, `int` pixel type, `unsigned char` pLinear, three reserved zero
    /// bytes, `int` x and y sampling (1: murk never subsamples); then a null.
    /// `channels` must already be sorted by name.
    pub fn chlist(channels: &[(&str, PixelType, bool)]) -> Self {
        let mut v = Vec::new();
        for &(name, ty, linear) in channels {
            v.extend_from_slice(name.as_bytes());
            v.push(0);
            v.extend_from_slice(&(ty as i32).to_le_bytes());
            v.extend_from_slice(&[linear as u8, 0, 0, 0]);
            v.extend_from_slice(&1i32.to_le_bytes());
            v.extend_from_slice(&1i32.to_le_bytes());
        }
        v.push(0);
        Self::new("channels", "chlist", v)
    }
}

/// A channel's sample type, with its `chlist` code.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PixelType {
    Uint = 0,
    Half = 1,
    Float = 2,
}

impl PixelType {
    pub fn bytes(self) -> usize {
        match self {
            PixelType::Half => 2,
            PixelType::Uint | PixelType::Float => 4,
        }
    }
}

/// Check one name's length (returns whether it needs the long-name bit).
fn check_name(what: &str, name: &str) -> Result<bool> {
    if name.is_empty() || name.len() > LONG_NAME || name.as_bytes().contains(&0) {
        return Err(Error::setting(
            what,
            format!("names must be 1 to {LONG_NAME} bytes without NUL: {name:?}"),
        ));
    }
    Ok(name.len() > SHORT_NAME)
}

/// Magic number, version field and one single-part header, attributes in
/// `strcmp` order (see the module comment), ended by a null byte.
/// `flags` are the version-field flags the part itself needs (deep data);
/// the long-name bit is added when any attribute, type or channel name
/// (`channel_names`) is longer than 31 bytes. Errors are settings errors
/// naming the attribute; callers attach the output path.
pub fn encode_header(
    mut attrs: Vec<Attribute>,
    channel_names: &[&str],
    flags: u32,
) -> Result<Vec<u8>> {
    attrs.sort_by(|a, b| a.name.as_bytes().cmp(b.name.as_bytes()));
    let mut long = false;
    for pair in attrs.windows(2) {
        if pair[0].name == pair[1].name {
            return Err(Error::setting(
                &pair[1].name,
                "attribute given twice in one header",
            ));
        }
    }
    for a in &attrs {
        long |= check_name(&a.name, &a.name)?;
        long |= check_name(&a.name, &a.kind)?;
        if i32::try_from(a.value.len()).is_err() {
            return Err(Error::setting(&a.name, "value too large for an attribute"));
        }
    }
    for c in channel_names {
        long |= check_name("channels", c)?;
    }
    let flags = flags | if long { FLAG_LONG_NAMES } else { 0 };
    let mut out = Vec::new();
    out.extend_from_slice(&MAGIC.to_le_bytes());
    out.extend_from_slice(&(VERSION | flags).to_le_bytes());
    for a in &attrs {
        out.extend_from_slice(a.name.as_bytes());
        out.push(0);
        out.extend_from_slice(a.kind.as_bytes());
        out.push(0);
        out.extend_from_slice(&(a.value.len() as i32).to_le_bytes());
        out.extend_from_slice(&a.value);
    }
    out.push(0);
    Ok(out)
}

/// A file's version field and its (first) header's attributes, in file order.
#[derive(Clone, Debug, PartialEq)]
pub struct RawHeader {
    pub version: u32,
    pub attributes: Vec<Attribute>,
}

impl RawHeader {
    pub fn get(&self, name: &str) -> Option<&Attribute> {
        self.attributes.iter().find(|a| a.name == name)
    }
}

/// Read the magic number, version field and the first header of `path`.
/// Reads only as far as the header ends; a truncated or foreign file is an
/// error naming the file.
pub fn read_header(path: &Path) -> Result<RawHeader> {
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut r = HeaderReader {
        r: std::io::BufReader::new(file),
        path,
        max_name: SHORT_NAME,
    };
    if i32::from_le_bytes(r.bytes()?) != MAGIC {
        return Err(r.bad("not an OpenEXR file (wrong magic number)"));
    }
    let version = u32::from_le_bytes(r.bytes()?);
    if version & FLAG_LONG_NAMES != 0 {
        r.max_name = LONG_NAME;
    }
    let mut attributes = Vec::new();
    loop {
        let name = r.name()?;
        if name.is_empty() {
            break;
        }
        let kind = r.name()?;
        let size = i32::from_le_bytes(r.bytes()?);
        let size = usize::try_from(size)
            .map_err(|_| Error::invalid(path, &name, "negative attribute size"))?;
        let mut value = Vec::new();
        let got = (&mut r.r)
            .take(size as u64)
            .read_to_end(&mut value)
            .map_err(|e| Error::io(path, e))?;
        if got != size {
            return Err(r.bad("file ends inside the header"));
        }
        attributes.push(Attribute { name, kind, value });
    }
    Ok(RawHeader {
        version,
        attributes,
    })
}

struct HeaderReader<'a> {
    r: std::io::BufReader<std::fs::File>,
    path: &'a Path,
    max_name: usize,
}

impl HeaderReader<'_> {
    fn bad(&self, what: &str) -> Error {
        Error::invalid(self.path, "header", what)
    }

    fn bytes<const N: usize>(&mut self) -> Result<[u8; N]> {
        let mut b = [0u8; N];
        self.r.read_exact(&mut b).map_err(|e| match e.kind() {
            std::io::ErrorKind::UnexpectedEof => self.bad("file ends inside the header"),
            _ => Error::io(self.path, e),
        })?;
        Ok(b)
    }

    /// A null-terminated name ("Attribute Layout"); empty ends the header.
    fn name(&mut self) -> Result<String> {
        let mut s = Vec::new();
        loop {
            let [b] = self.bytes::<1>()?;
            if b == 0 {
                return Ok(String::from_utf8_lossy(&s).into_owned());
            }
            s.push(b);
            if s.len() > self.max_name {
                return Err(self.bad("name longer than the version field allows"));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn attributes_sort_by_name_bytes() {
        let attrs = vec![
            Attribute::int("murk:spp", 4),
            Attribute::float("pixelAspectRatio", 1.0),
            Attribute::int("Zeta", 1),
            Attribute::compression(3),
            Attribute::string("cryptomatte/3ae39a5/name", "CryptoObject"),
            Attribute::int("chunkCount", 2),
        ];
        let bytes = encode_header(attrs, &["R"], 0).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("h.exr");
        std::fs::write(&p, &bytes).unwrap();
        let h = read_header(&p).unwrap();
        let names: Vec<&str> = h.attributes.iter().map(|a| a.name.as_str()).collect();
        // Capitals before lower case, "chunkCount" < "compression" < "cryptomatte/".
        assert_eq!(
            names,
            [
                "Zeta",
                "chunkCount",
                "compression",
                "cryptomatte/3ae39a5/name",
                "murk:spp",
                "pixelAspectRatio"
            ]
        );
        assert_eq!(h.version, 2);
        assert_eq!(h.get("murk:spp").unwrap().value, 4i32.to_le_bytes());
    }

    #[test]
    fn long_names_set_the_flag_and_bad_names_are_refused() {
        let long = "a".repeat(40);
        let bytes = encode_header(vec![Attribute::int(&long, 1)], &[], 0).unwrap();
        let v = u32::from_le_bytes(bytes[4..8].try_into().unwrap());
        assert_eq!(v, VERSION | FLAG_LONG_NAMES);
        let bytes = encode_header(vec![], &[long.as_str()], FLAG_NON_IMAGE).unwrap();
        let v = u32::from_le_bytes(bytes[4..8].try_into().unwrap());
        assert_eq!(v, VERSION | FLAG_LONG_NAMES | FLAG_NON_IMAGE);
        let e = encode_header(vec![Attribute::int(&"b".repeat(256), 1)], &[], 0).unwrap_err();
        assert!(e.to_string().contains("1 to 255 bytes"), "{e}");
        let twice = vec![Attribute::int("x", 1), Attribute::int("x", 2)];
        let e = encode_header(twice, &[], 0).unwrap_err();
        assert!(e.to_string().contains("x: attribute given twice"), "{e}");
    }

    #[test]
    fn truncated_and_foreign_files_are_errors() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("t.exr");
        let bytes = encode_header(vec![Attribute::string("s", "hello")], &[], 0).unwrap();
        std::fs::write(&p, &bytes[..bytes.len() - 3]).unwrap();
        let e = read_header(&p).unwrap_err().to_string();
        assert!(e.contains("file ends inside the header"), "{e}");
        std::fs::write(&p, b"P6 not an exr").unwrap();
        let e = read_header(&p).unwrap_err().to_string();
        assert!(e.contains("wrong magic number"), "{e}");
    }
}
