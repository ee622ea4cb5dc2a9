//! OpenVDB importer: float (and half-float) grids into `SparseGrid`, read by
//! vdb-rs 0.6 behind a bounds-checked pre-scan (`scan`) and `catch_unwind`.
//!
//! Level sets become fog: density 1 where φ < 0, 0 elsewhere. vdb-rs
//! returns the interior's inactive −background values as 0, so the interior
//! is rebuilt by a scanline fill: along each z column, the voxels between two
//! consecutive active voxels that are both negative are inside.

mod scan;

use std::cell::Cell;
use std::io::Cursor;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;
use std::sync::Once;

use glam::{Affine3A, Quat, Vec3};
use serde::Serialize;

use crate::error::{Error, Result};
use crate::volume::sparse::SparseGridBuilder;
use crate::volume::SparseGrid;

pub use scan::{FileScan, GridScan};

/// What `murk info` prints for one grid.
#[derive(Clone, Debug, Serialize)]
pub struct GridInfo {
    pub name: String,
    /// Tree type as stored, e.g. "Tree_float_5_4_3".
    pub grid_type: String,
    /// "float", "half", "double", "vec3s", ...: the voxel value type.
    pub value_type: String,
    /// "fog volume", "level set" or "unknown".
    pub class: String,
    pub voxel_size: [f64; 3],
    pub index_bbox: Option<([i32; 3], [i32; 3])>,
    pub world_bbox: Option<([f32; 3], [f32; 3])>,
    pub active_voxels: u64,
    pub value_min: Option<f32>,
    pub value_max: Option<f32>,
    pub value_mean: Option<f64>,
    /// Bytes murk's `SparseGrid` holds for this grid (None if unreadable).
    pub memory_bytes: Option<usize>,
    pub notes: Vec<String>,
}

thread_local!(static QUIET: Cell<bool> = const { Cell::new(false) });

/// Run `f`, turning a panic inside vdb-rs into `Err(message)`; the default
/// panic message is silenced for this thread only (other threads' panics
/// still print).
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

/// The user-facing name: OpenVDB stores duplicates and "" with a
/// "\x1e<n>" suffix (GridDescriptor::addSuffix), "" as "\x1e0".
fn display_name(stored: &str) -> &str {
    match stored.find('\x1e') {
        Some(i) if stored[i + 1..].bytes().all(|b| b.is_ascii_digit()) => &stored[..i],
        _ => stored,
    }
}

fn value_type(g: &GridScan) -> String {
    if g.is_float() {
        return if g.half() { "half" } else { "float" }.into();
    }
    let t = g.grid_type.trim_start_matches("Tree_");
    t.split('_').next().unwrap_or(t).to_string()
}

/// Read the file and walk it; every later step trusts the sizes.
fn open(path: &Path) -> Result<(Vec<u8>, FileScan)> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let s = scan::scan(&bytes).map_err(|m| Error::invalid(path, "vdb", m))?;
    Ok((bytes, s))
}

/// Every grid in the file with its figures (float grids are read fully).
pub fn list_grids(path: impl AsRef<Path>) -> Result<Vec<GridInfo>> {
    let path = path.as_ref();
    let (bytes, s) = open(path)?;
    let mut out = Vec::new();
    for g in &s.grids {
        let mut info = GridInfo {
            name: display_name(&g.name).to_string(),
            grid_type: g.grid_type.clone(),
            value_type: value_type(g),
            class: g.class().to_string(),
            voxel_size: [0.0; 3],
            index_bbox: None,
            world_bbox: None,
            active_voxels: 0,
            value_min: None,
            value_max: None,
            value_mean: None,
            memory_bytes: None,
            notes: Vec::new(),
        };
        if !g.is_float() {
            // OpenVDB's own per-grid metadata, written by Grid::addStatsMetadata.
            if let Some(scan::Meta::I64(n)) = g.meta.get("file_voxel_count") {
                info.active_voxels = *n as u64;
            }
            if let (Some(scan::Meta::Vec3i(a)), Some(scan::Meta::Vec3i(b))) =
                (g.meta.get("file_bbox_min"), g.meta.get("file_bbox_max"))
            {
                info.index_bbox = (info.active_voxels > 0).then_some((*a, *b));
            }
            info.notes.push(format!(
                "{} grids are not readable by murk (vdb-rs returns no voxels); figures from file metadata",
                info.value_type
            ));
            out.push(info);
            continue;
        }
        let (grid, size) = read_scanned(path, &bytes, &s, g)?;
        info.voxel_size = size;
        info.index_bbox = grid.index_bbox();
        let wb = grid.world_bounds();
        info.world_bbox = (!wb.is_empty()).then(|| (wb.min.to_array(), wb.max.to_array()));
        info.active_voxels = grid.active_count();
        if let Some((lo, hi, mean)) = grid.value_stats() {
            (info.value_min, info.value_max, info.value_mean) = (Some(lo), Some(hi), Some(mean));
        }
        info.memory_bytes = Some(grid.memory_bytes());
        info.notes.push(format!(
            "background {} (murk uses 0 away from active voxels)",
            f32::from_bits(g.background)
        ));
        if g.class() == "level set" {
            info.notes.push(
                "level set: read as fog, density 1 where phi < 0 (figures are of that fog)".into(),
            );
        }
        if !g.root_tiles.is_empty() {
            info.notes.push(format!(
                "{} root-level tiles (vdb-rs drops them; murk adds the active ones)",
                g.root_tiles.len()
            ));
        }
        out.push(info);
    }
    Ok(out)
}

/// Read one float grid. `name` defaults to "density"; without it, a file
/// with exactly one grid yields that grid, else the error lists the names.
pub fn read_grid(path: impl AsRef<Path>, name: Option<&str>) -> Result<SparseGrid> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    read_grid_from(path, &bytes, name)
}

/// `read_grid` of a file already in memory (`path` names it in errors), so
/// a caller that also hashes the file, or reads a second grid, reads it once.
pub fn read_grid_from(path: &Path, bytes: &[u8], name: Option<&str>) -> Result<SparseGrid> {
    let s = scan::scan(bytes).map_err(|m| Error::invalid(path, "vdb", m))?;
    let want = name.unwrap_or("density");
    let found = s
        .grids
        .iter()
        .find(|g| g.name == want)
        .or_else(|| s.grids.iter().find(|g| display_name(&g.name) == want))
        .or_else(|| (name.is_none() && s.grids.len() == 1).then(|| &s.grids[0]));
    let Some(g) = found else {
        let names: Vec<String> = s
            .grids
            .iter()
            .map(|g| format!("'{}'", display_name(&g.name)))
            .collect();
        return Err(Error::invalid(
            path,
            "grid",
            format!("no grid named '{want}'; the file has {}", names.join(", ")),
        ));
    };
    let shown = display_name(&g.name);
    if !g.is_float() {
        return Err(Error::invalid(
            path,
            format!("grid '{shown}'"),
            format!(
                "type {} ({}) is not supported: murk reads float and half-float grids only",
                g.grid_type,
                value_type(g)
            ),
        ));
    }
    let (grid, _) = read_scanned(path, bytes, &s, g)?;
    if grid.active_count() == 0 {
        return Err(Error::invalid(
            path,
            format!("grid '{shown}'"),
            format!("grid '{shown}' in {} has no active voxels", path.display()),
        ));
    }
    // Densities scale σ and Le: a NaN or negative one would poison the image.
    if let Some((ijk, v)) = grid.first_invalid() {
        return Err(Error::invalid(
            path,
            format!("grid '{shown}'"),
            format!("voxel {ijk:?} holds {v}; densities must be finite and >= 0"),
        ));
    }
    Ok(grid)
}

/// vdb-rs read of a grid the scan accepted, then conversion.
fn read_scanned(
    path: &Path,
    bytes: &[u8],
    s: &FileScan,
    g: &GridScan,
) -> Result<(SparseGrid, [f64; 3])> {
    let shown = display_name(&g.name);
    let field = format!("grid '{shown}'");
    let fixed;
    let bytes = if s.inserts.is_empty() {
        bytes
    } else {
        fixed = scan::normalized(bytes, s);
        &fixed[..]
    };
    let r = guarded(|| {
        let mut rd = vdb_rs::VdbReader::new(Cursor::new(bytes)).map_err(|e| e.to_string())?;
        let grid = rd.read_grid::<f32>(&g.name).map_err(|e| e.to_string())?;
        Ok::<_, String>(convert(&grid, s.version, g))
    });
    match r {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(m)) => Err(Error::invalid(path, field, format!("vdb-rs: {m}"))),
        Err(m) => Err(Error::invalid(path, field, format!("vdb-rs panicked: {m}"))),
    }
}

/// Index → world from vdb-rs's map (OpenVDB ScaleTranslateMap: w = s·i + t).
fn transform(map: &vdb_rs::Map) -> (Affine3A, [f64; 3]) {
    let (s, t) = match map {
        vdb_rs::Map::UniformScaleMap { scale_values, .. } => (scale_values.to_array(), [0.0; 3]),
        vdb_rs::Map::ScaleTranslateMap {
            scale_values,
            translation,
            ..
        } => (scale_values.to_array(), translation.to_array()),
    };
    let v = |a: [f64; 3]| Vec3::new(a[0] as f32, a[1] as f32, a[2] as f32);
    (
        Affine3A::from_scale_rotation_translation(v(s), Quat::IDENTITY, v(t)),
        s,
    )
}

/// Walk vdb-rs's tree directly (its `iter()` yields one float triple per
/// voxel, far slower) into the sparse builder.
fn convert(grid: &vdb_rs::Grid<f32>, version: u32, g: &GridScan) -> (SparseGrid, [f64; 3]) {
    use vdb_rs::Node;
    let (xf, size) = transform(&grid.transform);
    let level_set = g.class() == "level set";
    let mut b = SparseGridBuilder::new();
    let mut signs: Vec<([i32; 3], bool)> = Vec::new();
    // Tile value of slot `idx`: before v222 only non-child slots are stored.
    let tile = |child: &[u64], data: &[f32], idx: usize| -> f32 {
        if version >= scan::V_NODE_MASK_COMPRESSION {
            data[idx]
        } else {
            let zeros_before = (0..idx)
                .filter(|i| child[i / 64] >> (i % 64) & 1 == 0)
                .count();
            data[zeros_before]
        }
    };
    let add_tile = |b: &mut SparseGridBuilder, o: [i32; 3], log2: u32, v: f32| {
        let v = if level_set { (v < 0.0) as u8 as f32 } else { v };
        if !level_set || v > 0.0 {
            b.add_tile(o, log2, v).expect("log2 is 3, 7 or 12");
        }
    };
    for (o, v, active) in &g.root_tiles {
        if *active {
            add_tile(&mut b, *o, 12, f32::from_bits(*v));
        }
    }
    for n5 in &grid.tree.root_nodes {
        let c5 = n5.child_mask.as_raw_slice();
        for idx in n5
            .value_mask
            .iter_ones()
            .filter(|i| c5[i / 64] >> (i % 64) & 1 == 0)
        {
            let o = n5.offset_to_global_coord(vdb_rs::Index(idx as u32)).0;
            add_tile(&mut b, [o.x, o.y, o.z], 7, tile(c5, &n5.data, idx));
        }
        for n4 in n5.nodes.values() {
            let c4 = n4.child_mask.as_raw_slice();
            for idx in n4
                .value_mask
                .iter_ones()
                .filter(|i| c4[i / 64] >> (i % 64) & 1 == 0)
            {
                let o = n4.offset_to_global_coord(vdb_rs::Index(idx as u32)).0;
                add_tile(&mut b, [o.x, o.y, o.z], 3, tile(c4, &n4.data, idx));
            }
            for n3 in n4.nodes.values() {
                let m: [u64; 8] = n3.value_mask.as_raw_slice().try_into().unwrap_or([0; 8]);
                let Ok(vals) = <&[f32; 512]>::try_from(n3.buffer.as_slice()) else {
                    continue;
                };
                let o = [n3.origin.x, n3.origin.y, n3.origin.z];
                if level_set {
                    for off in n3.value_mask.iter_ones() {
                        let p = [
                            o[0] + (off >> 6) as i32,
                            o[1] + (off >> 3 & 7) as i32,
                            o[2] + (off & 7) as i32,
                        ];
                        signs.push((p, vals[off] < 0.0));
                    }
                } else {
                    b.set_leaf(o, m, vals);
                }
            }
        }
    }
    if level_set {
        fill_interior(&mut b, signs);
    }
    (b.build(xf), size)
}

/// Level set → fog: active voxels with φ < 0 and the gaps between two
/// negative active voxels on one z column get density 1.
fn fill_interior(b: &mut SparseGridBuilder, mut signs: Vec<([i32; 3], bool)>) {
    signs.sort_unstable_by_key(|(p, _)| (p[0], p[1], p[2]));
    for (i, (p, neg)) in signs.iter().enumerate() {
        if !neg {
            continue;
        }
        b.set(*p, 1.0);
        if let Some((q, true)) = signs.get(i + 1) {
            if q[0] == p[0] && q[1] == p[1] {
                for z in p[2] + 1..q[2] {
                    b.set([p[0], p[1], z], 1.0);
                }
            }
        }
    }
}
