//! The reference reader: vdb-rs 0.6, kept in the build so the tests can
//! compare murk's streaming decoder with it voxel for voxel. Both sides
//! are reduced to the same `ActiveTree`: the active leaf values and active
//! tiles of one float grid, exactly as stored.
//!
//! vdb-rs trusts every length in the file (a corrupt size allocates
//! gigabytes, an abort), so it only ever sees a file the streaming walk
//! checked; it expects a size before every compressed block, so empty
//! half-float blocks get one (`scan::normalized`); it drops root-level
//! tiles, so those come from the walk; it panics on some input, caught here.

use std::cell::Cell;
use std::collections::BTreeMap;
use std::io::Cursor;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;
use std::sync::Once;

use super::scan::{self, V_NODE_MASK_COMPRESSION};
use super::source::Src;
use super::tree::{self, Sink};
use super::{display_name, find, open_scan};
use crate::error::{Error, Result};
use crate::volume::sparse::LEAF_VOXELS;

/// Active voxels and tiles of one float grid.
#[derive(Debug, Default, PartialEq)]
pub struct ActiveTree {
    /// Leaf origin → (active mask, values with inactive ones set to 0).
    pub leaves: BTreeMap<[i32; 3], ([u64; 8], Vec<f32>)>,
    /// (origin, log2) → value of every active tile.
    pub tiles: BTreeMap<([i32; 3], u32), f32>,
}

impl ActiveTree {
    fn leaf(&mut self, o: [i32; 3], m: [u64; 8], vals: &[f32; LEAF_VOXELS]) {
        let v = (0..LEAF_VOXELS)
            .map(|i| {
                if m[i >> 6] >> (i & 63) & 1 == 1 {
                    vals[i]
                } else {
                    0.0
                }
            })
            .collect();
        if m.iter().any(|w| *w != 0) {
            self.leaves.insert(o, (m, v));
        }
    }
}

impl Sink<f32> for ActiveTree {
    fn tile(&mut self, origin: [i32; 3], log2: u32, value: f32, active: bool) {
        if active {
            self.tiles.insert((origin, log2), value);
        }
    }
    fn leaf(&mut self, origin: [i32; 3], mask: &[u64; 8], values: &[f32; LEAF_VOXELS]) {
        ActiveTree::leaf(self, origin, *mask, values);
    }
}

/// The streaming decoder's `ActiveTree` of grid `name`.
pub fn streamed(path: &Path, bytes: &[u8], name: &str) -> Result<ActiveTree> {
    let (mut src, s) = open_scan(path, Src::mem(bytes))?;
    let g = find(path, &s, Some(name), "density", |_| true)?;
    let mut t = ActiveTree::default();
    tree::walk::<f32>(&mut src, s.version, g, Some(&mut t))
        .map_err(|m| Error::invalid(path, format!("grid '{}'", display_name(&g.name)), m))?;
    Ok(t)
}

thread_local!(static QUIET: Cell<bool> = const { Cell::new(false) });

/// Run `f`, turning a panic inside vdb-rs into `Err(message)`; the default
/// panic message is silenced for this thread only.
fn guarded<T>(f: impl FnOnce() -> T) -> std::result::Result<T, String> {
    static HOOK: Once = Once::new();
    HOOK.call_once(|| {
        let prev = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !QUIET.with(Cell::get) {
                prev(info)
            }
        }));
    });
    QUIET.with(|q| q.set(true));
    let r = catch_unwind(AssertUnwindSafe(f));
    QUIET.with(|q| q.set(false));
    r.map_err(|p| {
        p.downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| p.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown panic".into())
    })
}

/// vdb-rs's `ActiveTree` of float grid `name`, after the streaming walk
/// checked every grid of the file.
pub fn vdb_rs(path: &Path, bytes: &[u8], name: &str) -> Result<ActiveTree> {
    let (mut src, s) = open_scan(path, Src::mem(bytes))?;
    let g = find(path, &s, Some(name), "density", |_| true)?;
    let field = format!("grid '{}'", display_name(&g.name));
    let mut inserts = Vec::new();
    let mut root_tiles = ActiveTree::default();
    for h in s.grids.iter().filter(|h| h.kind.is_some()) {
        let w = if h.name == g.name {
            tree::walk::<f32>(&mut src, s.version, h, Some(&mut root_tiles))
        } else {
            tree::walk::<f32>(&mut src, s.version, h, None)
        };
        inserts.extend(w.map_err(|m| Error::invalid(path, &field, m))?.empty_half);
    }
    inserts.sort_unstable();
    let fixed = scan::normalized(bytes, &s, &inserts);
    let ver = s.version;
    let r = guarded(|| {
        let mut rd = vdb_rs::VdbReader::new(Cursor::new(&fixed[..])).map_err(|e| e.to_string())?;
        let grid = rd.read_grid::<f32>(&g.name).map_err(|e| e.to_string())?;
        Ok::<_, String>(from_vdb_rs(&grid, ver))
    });
    let mut t = match r {
        Ok(Ok(t)) => t,
        Ok(Err(m)) => return Err(Error::invalid(path, field, format!("vdb-rs: {m}"))),
        Err(m) => return Err(Error::invalid(path, field, format!("vdb-rs panicked: {m}"))),
    };
    // vdb-rs drops root tiles: take those the walk saw.
    t.tiles
        .extend(root_tiles.tiles.into_iter().filter(|((_, l), _)| *l == 12));
    Ok(t)
}

fn from_vdb_rs(grid: &vdb_rs::Grid<f32>, version: u32) -> ActiveTree {
    use vdb_rs::Node;
    let mut t = ActiveTree::default();
    // Tile value of slot `idx`: before v222 only non-child slots are stored.
    let tile = |child: &[u64], data: &[f32], idx: usize| -> f32 {
        if version >= V_NODE_MASK_COMPRESSION {
            data[idx]
        } else {
            let before = (0..idx)
                .filter(|i| child[i / 64] >> (i % 64) & 1 == 0)
                .count();
            data[before]
        }
    };
    let xyz = |c: vdb_rs::GlobalCoord| [c.0.x, c.0.y, c.0.z];
    for n5 in &grid.tree.root_nodes {
        let c5 = n5.child_mask.as_raw_slice();
        for idx in n5
            .value_mask
            .iter_ones()
            .filter(|i| c5[i / 64] >> (i % 64) & 1 == 0)
        {
            let o = xyz(n5.offset_to_global_coord(vdb_rs::Index(idx as u32)));
            t.tiles.insert((o, 7), tile(c5, &n5.data, idx));
        }
        for n4 in n5.nodes.values() {
            let c4 = n4.child_mask.as_raw_slice();
            for idx in n4
                .value_mask
                .iter_ones()
                .filter(|i| c4[i / 64] >> (i % 64) & 1 == 0)
            {
                let o = xyz(n4.offset_to_global_coord(vdb_rs::Index(idx as u32)));
                t.tiles.insert((o, 3), tile(c4, &n4.data, idx));
            }
            for n3 in n4.nodes.values() {
                let m: [u64; 8] = n3.value_mask.as_raw_slice().try_into().unwrap_or([0; 8]);
                if let Ok(vals) = <&[f32; LEAF_VOXELS]>::try_from(n3.buffer.as_slice()) {
                    t.leaf([n3.origin.x, n3.origin.y, n3.origin.z], m, vals);
                }
            }
        }
    }
    t
}
