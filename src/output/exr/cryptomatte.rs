//! Cryptomatte ID mattes (Psyop's "Cryptomatte Specification" v1.2.0):
//! names hashed to float IDs, a per-pixel ranking accumulator, and the
//! `{layer}00..02` RGBA channels and `cryptomatte/<key>/…` header entries
//! for the flat EXR.
//!
//! - **IDs** ("ID Generation"): MurmurHash3_x86_32, seed 0, of the name's
//!   UTF-8 bytes; the 32 bits become a float bit for bit, except that an
//!   exponent of all zeros or all ones has its lowest bit flipped (exponent
//!   1 or 254), so no ID is a denormal, zero, inf or NaN ("Floating point
//!   conversion").
//! - **Channels** ("Channel contents"): 3 layers, 6 ranks; layer `NN` holds
//!   ID and coverage of ranks 2·NN in `.R, .G` and 2·NN+1 in `.B, .A`, the
//!   highest coverage first ("Ranking Pixel Filter"), f32 always (an ID does
//!   not survive half). The deprecated preview layer is not written.
//! - **Header** ("Metadata"): `cryptomatte/<key>/name`, `hash =
//!   MurmurHash3_32`, `conversion = uint32_to_float32`, and `manifest`, a
//!   JSON object from each name to the 8 hex digits of its float ID's bits
//!   ("Manifest"), keys sorted so the bytes are stable. The specification
//!   only suggests the 7-character key be "a hash of the type name"; murk
//!   uses the first 7 hex digits of the name's MurmurHash3, as Blender and
//!   Arnold do (`CryptoObject` → `3ae39a5`), so keys match theirs.
//!
//! The renderer fills one `CryptoPixel` per pixel and layer
//! (`film::extras`: coverage per sample, a volume's opacity share 1 − T,
//! a surface the transmittance left) and `output::exr::film_image` adds
//! the layers with `CryptoLayer::add_to`.

use std::collections::BTreeMap;

use crate::error::{Error, Result};
use crate::output::exr::header::Attribute;
use crate::output::exr::scanline::{Channel, Samples, ScanlineImage};

/// MurmurHash3_x86_32 (Austin Appleby's public-domain reference): 4-byte
/// little-endian blocks mixed into the state, a 1–3 byte tail, then the
/// length and the final avalanche.
pub fn murmur3_32(data: &[u8], seed: u32) -> u32 {
    const C1: u32 = 0xcc9e_2d51;
    const C2: u32 = 0x1b87_3593;
    let mix = |k: u32| k.wrapping_mul(C1).rotate_left(15).wrapping_mul(C2);
    let mut h = seed;
    let mut blocks = data.chunks_exact(4);
    for b in &mut blocks {
        h ^= mix(u32::from_le_bytes([b[0], b[1], b[2], b[3]]));
        h = h.rotate_left(13).wrapping_mul(5).wrapping_add(0xe654_6b64);
    }
    let tail = blocks.remainder();
    if !tail.is_empty() {
        let k = tail
            .iter()
            .enumerate()
            .fold(0u32, |k, (i, &b)| k | (b as u32) << (8 * i));
        h ^= mix(k);
    }
    h ^= data.len() as u32;
    h ^= h >> 16;
    h = h.wrapping_mul(0x85eb_ca6b);
    h ^= h >> 13;
    h = h.wrapping_mul(0xc2b2_ae35);
    h ^ (h >> 16)
}

/// `uint32_to_float32`: flip the exponent's lowest bit when it is 0 or 255.
pub fn hash_to_float(hash: u32) -> f32 {
    let exp = hash >> 23 & 0xff;
    let bits = if exp == 0 || exp == 0xff {
        hash ^ 1 << 23
    } else {
        hash
    };
    f32::from_bits(bits)
}

/// The float ID of a name.
pub fn name_id(name: &str) -> f32 {
    hash_to_float(murmur3_32(name.as_bytes(), 0))
}

/// The 7-character metadata key of a Cryptomatte layer name.
pub fn layer_key(layer: &str) -> String {
    format!("{:08x}", murmur3_32(layer.as_bytes(), 0))[..7].to_string()
}

/// Ranks written per layer name: 3 RGBA layers of 2 (ID, coverage) pairs,
/// the specification's suggested default.
pub const RANKS: usize = 6;

/// Distinct IDs one pixel keeps while accumulating (bounded, no heap).
pub const PIXEL_IDS: usize = 16;

/// One pixel's (ID, weight) sums. `add` each sample's IDs with their
/// weights (filter weight × coverage); `ranks` normalises by the pixel's
/// total sample weight and keeps the 6 largest. When more than 16 IDs meet
/// in one pixel, a new ID replaces the smallest kept one only if its weight
/// is larger; the rest is dropped (it could not reach the 6 ranks written
/// unless it came back with more weight than 10 others).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CryptoPixel {
    ids: [u32; PIXEL_IDS],
    weights: [f32; PIXEL_IDS],
    len: usize,
}

impl Default for CryptoPixel {
    fn default() -> Self {
        CryptoPixel {
            ids: [0; PIXEL_IDS],
            weights: [0.0; PIXEL_IDS],
            len: 0,
        }
    }
}

impl CryptoPixel {
    pub fn clear(&mut self) {
        self.len = 0;
    }

    /// Add `weight` to ID `id` (a `name_id`).
    pub fn add(&mut self, id: f32, weight: f32) {
        if weight <= 0.0 || weight.is_nan() {
            return;
        }
        let bits = id.to_bits();
        if let Some(i) = self.ids[..self.len].iter().position(|&b| b == bits) {
            self.weights[i] += weight;
        } else if self.len < PIXEL_IDS {
            self.ids[self.len] = bits;
            self.weights[self.len] = weight;
            self.len += 1;
        } else {
            let (i, &w) = self
                .weights
                .iter()
                .enumerate()
                .min_by(|a, b| a.1.total_cmp(b.1))
                .expect("PIXEL_IDS > 0");
            if weight > w {
                self.ids[i] = bits;
                self.weights[i] = weight;
            }
        }
    }

    /// (ID, coverage) by falling coverage, ties by ID bits (so the order
    /// never depends on the order samples came in); empty ranks are
    /// (0, 0), the specification's "no object".
    pub fn ranks(&self, total_weight: f32) -> [(f32, f32); RANKS] {
        let mut order: [usize; PIXEL_IDS] = std::array::from_fn(|i| i);
        let order = &mut order[..self.len];
        order.sort_by(|&a, &b| {
            self.weights[b]
                .total_cmp(&self.weights[a])
                .then(self.ids[a].cmp(&self.ids[b]))
        });
        let mut out = [(0.0, 0.0); RANKS];
        if total_weight > 0.0 {
            for (o, &i) in out.iter_mut().zip(order.iter()) {
                *o = (f32::from_bits(self.ids[i]), self.weights[i] / total_weight);
            }
        }
        out
    }
}

/// One Cryptomatte layer (`CryptoObject`, `CryptoMaterial`) over a data
/// window: its names for the manifest and each pixel's ranks.
#[derive(Clone, Debug, PartialEq)]
pub struct CryptoLayer {
    pub name: String,
    names: Vec<String>,
    ranks: Vec<[(f32, f32); RANKS]>,
}

impl CryptoLayer {
    /// A layer for `pixels` pixels (row-major over the data window) whose
    /// IDs come from `names` (every name listed in the manifest, used or not).
    pub fn new(name: &str, names: impl IntoIterator<Item = String>, pixels: usize) -> Self {
        CryptoLayer {
            name: name.to_string(),
            names: names.into_iter().collect(),
            ranks: vec![[(0.0, 0.0); RANKS]; pixels],
        }
    }

    /// A layer of ready ranks (one per pixel of the data window).
    pub fn from_ranks(
        name: &str,
        names: impl IntoIterator<Item = String>,
        ranks: Vec<[(f32, f32); RANKS]>,
    ) -> Self {
        CryptoLayer {
            name: name.to_string(),
            names: names.into_iter().collect(),
            ranks,
        }
    }

    /// Set pixel `i` from its accumulator and its total sample weight.
    pub fn set_pixel(&mut self, i: usize, p: &CryptoPixel, total_weight: f32) {
        self.ranks[i] = p.ranks(total_weight);
    }

    /// The manifest: `{"name": "hex of the float ID's bits", ...}`, sorted.
    pub fn manifest(&self) -> String {
        let m: BTreeMap<&str, String> = self
            .names
            .iter()
            .map(|n| (n.as_str(), format!("{:08x}", name_id(n).to_bits())))
            .collect();
        serde_json::to_string(&m).expect("a map of strings serialises")
    }

    /// Add this layer's channels and header entries to a flat image.
    pub fn add_to(&self, img: &mut ScanlineImage) -> Result<()> {
        let pixels = crate::output::exr::scanline::window_size(img.data).map_or(0, |(w, h)| w * h);
        if pixels != self.ranks.len() {
            return Err(Error::setting(
                &self.name,
                format!(
                    "{} pixels for a {pixels}-pixel data window",
                    self.ranks.len()
                ),
            ));
        }
        for level in 0..RANKS / 2 {
            for (c, comp) in ["R", "G", "B", "A"].iter().enumerate() {
                let (rank, coverage) = (2 * level + c / 2, c % 2 == 1);
                let v = self
                    .ranks
                    .iter()
                    .map(|r| if coverage { r[rank].1 } else { r[rank].0 })
                    .collect();
                img.channels.push(Channel::new(
                    format!("{}{level:02}.{comp}", self.name),
                    Samples::F32(v),
                ));
            }
        }
        let key = format!("cryptomatte/{}/", layer_key(&self.name));
        img.attributes.extend([
            Attribute::string(&format!("{key}name"), &self.name),
            Attribute::string(&format!("{key}hash"), "MurmurHash3_32"),
            Attribute::string(&format!("{key}conversion"), "uint32_to_float32"),
            Attribute::string(&format!("{key}manifest"), &self.manifest()),
        ]);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hashes_match_the_specification_examples() {
        // "Example code and conversions".
        assert_eq!(murmur3_32(b"torus", 0), 4053562365);
        assert_eq!(name_id("torus"), -1.549_436_2e30);
        let name = "равнина";
        assert_eq!(
            name.as_bytes(),
            [0xd1, 0x80, 0xd0, 0xb0, 0xd0, 0xb2, 0xd0, 0xbd, 0xd0, 0xb8, 0xd0, 0xbd, 0xd0, 0xb0]
        );
        assert_eq!(murmur3_32(name.as_bytes(), 0), 2518896926);
        assert_eq!(name_id(name), -1.319_263_1e-25);
        // The manifest example's hex IDs ("Metadata").
        assert_eq!(format!("{:08x}", name_id("bunny").to_bits()), "13851a76");
        assert_eq!(format!("{:08x}", name_id("default").to_bits()), "42c9679f");
        assert_eq!(layer_key("CryptoObject"), "3ae39a5");
    }

    #[test]
    fn conversion_never_gives_zero_denormal_inf_or_nan() {
        for h in [
            0,
            1,
            0x007f_ffff,
            0x7f80_0000,
            0x7fff_ffff,
            0x8000_0000,
            u32::MAX,
        ] {
            let f = hash_to_float(h);
            assert!(f.is_normal(), "{h:#x} → {f:e}");
            assert_eq!(
                f.to_bits() ^ h,
                if (h >> 23 & 0xff) % 255 == 0 {
                    1 << 23
                } else {
                    0
                }
            );
        }
        assert_eq!(hash_to_float(0x3f80_0000), 1.0);
    }

    #[test]
    fn pixel_ranks_by_coverage_and_bounds_its_ids() {
        let mut p = CryptoPixel::default();
        let (a, b, c) = (name_id("a"), name_id("b"), name_id("c"));
        for (id, w) in [(a, 1.0), (b, 3.0), (a, 1.5), (c, 0.5)] {
            p.add(id, w);
        }
        let r = p.ranks(8.0);
        assert_eq!(&r[..4], &[(b, 0.375), (a, 0.3125), (c, 0.0625), (0.0, 0.0)]);
        let mut q = CryptoPixel::default();
        for i in 0..40 {
            q.add(name_id(&format!("o{i}")), 1.0 + i as f32);
        }
        let r = q.ranks(1.0);
        let want: Vec<f32> = (34..40).rev().map(|i| 1.0 + i as f32).collect();
        assert_eq!(r.map(|x| x.1).to_vec(), want, "the largest six survive");
        assert_eq!(CryptoPixel::default().ranks(1.0), [(0.0, 0.0); RANKS]);
    }
}
