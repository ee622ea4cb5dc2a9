//! NanoVDB's grid checksum (`GridData::mChecksum`): two CRC-32s (the
//! common polynomial 0xEDB88320), the low word over the grid's "head" and
//! the high word over its "tail"; a word of all ones was not computed
//! (`nanovdb_convert` writes the head only unless asked `-c full`), all 64
//! bits mean no checksum. What head and tail cover changed twice:
//!
//! - 32.4 and before (OpenVDB 9–10, util/GridChecksum.h): the head runs
//!   from byte 16 (after magic and checksum) to the end of the root's
//!   tiles; the tail is the CRC of the nodes' CRCs (each over
//!   `sizeof(node)`; upper nodes, lower nodes, then leaves, in NodeManager
//!   order) stored as `std::uint_fast32_t`: 8 bytes on 64-bit Linux and
//!   macOS, 4 on Windows. Later readers take them as 4-byte CRCs over
//!   `memUsage()` (FpN leaves with their codes).
//! - 32.6 (OpenVDB 11): the head runs to the first upper node; the tail is
//!   the CRC of the CRCs of 4 KiB blocks from there to the end (the last
//!   block takes the remainder).
//! - 32.7 and later (tools/GridChecksum.h): the head is the grid and tree
//!   headers alone (bytes 16 to 736); the tail is the blocked CRC of the rest.
//!
//! murk accepts a checksum that matches one of these readings, trying the
//! grid's own version's first.

use super::bytes::{Bytes, R};
use super::grid::{Header, BREADTH_FIRST, HEADER_BYTES, TREE};
use super::layout::LeafValues;
use super::version::Version;

/// What the stored checksum let murk verify.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verified {
    /// No checksum stored.
    None,
    /// The head CRC matched; no tail CRC stored.
    Head,
    /// Both CRCs matched.
    Full,
}

impl Verified {
    pub fn note(self) -> &'static str {
        match self {
            Verified::None => "checksum: none stored (nanovdb_convert -c none)",
            Verified::Head => "checksum: head CRC-32 verified (the file stores no node checksum)",
            Verified::Full => "checksum: head and node CRC-32s verified",
        }
    }
}

const EMPTY: u32 = u32::MAX;
const BLOCK: usize = 1 << 12;

/// CRC of the 4 KiB blocks' CRCs (the last block runs to the end).
fn blocked(data: &[u8]) -> u32 {
    if data.is_empty() {
        return EMPTY;
    }
    let n = data.len() / BLOCK;
    let mut crcs = Vec::with_capacity(4 * n);
    for i in 0..n {
        let end = if i + 1 == n {
            data.len()
        } else {
            (i + 1) * BLOCK
        };
        crcs.extend_from_slice(&crc32fast::hash(&data[i * BLOCK..end]).to_le_bytes());
    }
    crc32fast::hash(&crcs)
}

/// CRC of per-node CRCs, each stored in `width` bytes; `sizeof` counts an
/// FpN leaf without its codes (`sizeof(LeafNode<FpN>)`).
fn per_node(b: &Bytes, nodes: &[Vec<(u64, u64)>; 3], width: usize, sizeof: Option<u64>) -> R<u32> {
    let mut crcs = Vec::new();
    for level in [2, 1, 0] {
        for &(at, size) in &nodes[level] {
            let n = match sizeof {
                Some(s) if level == 0 => s,
                _ => size,
            };
            let c = crc32fast::hash(b.slice(at, n, "checksummed node")?) as u64;
            crcs.extend_from_slice(&c.to_le_bytes()[..width]);
        }
    }
    Ok(crc32fast::hash(&crcs))
}

/// Check the grid's stored checksum against its bytes. `nodes` are the
/// walk's nodes (NodeManager order; sorted here by offset where NanoVDB
/// lists them in memory order: fixed-size nodes laid out breadth-first).
pub fn verify(b: &Bytes, h: &Header, nodes: &[Vec<(u64, u64)>; 3]) -> R<Verified> {
    if h.checksum == u64::MAX {
        return Ok(Verified::None);
    }
    let (head, tail) = (h.checksum as u32, (h.checksum >> 32) as u32);
    let l = h.layout()?;
    let root = h.root(b)?;
    let table = b.u32(root + 24, "root: table size")? as u64;
    let root_end = root + l.root_size + table * l.tile_size;
    let upper = match h.node_offset[2] {
        0 => None,
        o => Some(b.offset(TREE, o, "tree: upper offset")?),
    };
    let mid_32_6 = upper.unwrap_or(b.len());
    let old = h.version < Version::of(32, 6, 0);
    let new = h.version >= Version::of(32, 7, 0);
    let mut heads = vec![root_end, mid_32_6, HEADER_BYTES];
    if !old {
        heads.rotate_left(if new { 2 } else { 1 });
    }
    let crc = |end: u64| -> R<u32> {
        Ok(crc32fast::hash(b.slice(
            16,
            end.saturating_sub(16),
            "checksummed head",
        )?))
    };
    let mut ok = false;
    let mut first = None;
    for end in heads {
        let c = crc(end)?;
        first.get_or_insert(c);
        if c == head {
            ok = true;
            break;
        }
    }
    if !ok {
        return Err(format!(
            "checksum: head CRC-32 {head:#010x} stored, {:#010x} computed: the grid's header is corrupt",
            first.unwrap_or(0)
        ));
    }
    if tail == EMPTY {
        return Ok(Verified::Head);
    }
    let linear = h.flags & BREADTH_FIRST != 0 && l.leaf != LeafValues::FpN;
    let mut sorted;
    let nodes = if linear {
        sorted = nodes.clone();
        for level in &mut sorted {
            level.sort_unstable();
        }
        &sorted
    } else {
        nodes
    };
    let fpn_sizeof = (l.leaf == LeafValues::FpN).then_some(l.leaf_size);
    let data = b.0;
    let tails: [&dyn Fn() -> R<u32>; 5] = [
        &|| per_node(b, nodes, 8, fpn_sizeof),
        &|| per_node(b, nodes, 4, fpn_sizeof),
        &|| per_node(b, nodes, 4, None),
        &|| Ok(blocked(&data[mid_32_6.min(b.len()) as usize..])),
        &|| Ok(blocked(&data[HEADER_BYTES as usize..])),
    ];
    let order: [usize; 5] = if old {
        [0, 1, 2, 3, 4]
    } else if new {
        [4, 3, 0, 1, 2]
    } else {
        [3, 4, 0, 1, 2]
    };
    let mut first = None;
    for i in order {
        let c = tails[i]()?;
        first.get_or_insert(c);
        if c == tail {
            return Ok(Verified::Full);
        }
    }
    Err(format!(
        "checksum: node CRC-32 {tail:#010x} stored, {:#010x} computed: the grid's nodes are corrupt",
        first.unwrap_or(0)
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocked_crc_folds_the_remainder_into_the_last_block() {
        let data: Vec<u8> = (0..10000u32).map(|i| (i * 7 % 251) as u8).collect();
        let a = crc32fast::hash(&data[..4096]);
        let b = crc32fast::hash(&data[4096..]);
        let want = crc32fast::hash(&[a.to_le_bytes(), b.to_le_bytes()].concat());
        assert_eq!(blocked(&data), want);
        assert_eq!(blocked(&[]), EMPTY);
        // Under one block: no block at all, the CRC of nothing.
        assert_eq!(blocked(&data[..100]), crc32fast::hash(&[]));
    }
}
