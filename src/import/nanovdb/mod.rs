//! NanoVDB importer: `.nvdb` files (NanoVDB, OpenVDB's linear,
//! pointer-free tree, pbrt-v4's volume format), read in place from a
//! read-only memory map. The grid's nodes are walked once, straight from
//! the mapped bytes, into murk's own sparse bricks through the VDB
//! reader's sinks (`import::vdb::Sink`), so the render of a grid is the
//! same whichever file it came from, and memory follows the active voxels
//! (docs/user/convert-and-info.md#nanovdb-files says why murk does not
//! render from the mapped tree itself, with the measurement).
//!
//! - `bytes`: bounds-checked little-endian reads of the mapped bytes;
//! - `file`: the container: segments, metadata, codecs, raw grid buffers;
//! - `grid`: a grid buffer's `GridData` and `TreeData` header;
//! - `layout`: grid types and their node layouts;
//! - `tree`: the walk of root, internal nodes and leaves into a sink;
//! - `leaf`: a leaf's values, plain or quantized (Fp4/8/16/N);
//! - `checksum`: the CRC-32 checksums, as each NanoVDB version writes them;
//! - `info`: `murk info`'s figures for each grid;
//! - `view`: random access into the mapped tree (tests and the bench).

mod bytes;
mod checksum;
mod file;
mod grid;
mod info;
mod layout;
mod leaf;
mod tree;
mod version;
pub mod view;

use std::borrow::Cow;
use std::path::Path;

use crate::error::{Error, Result};
use crate::import::vdb::{self, display_name, Fog, Interior};
use crate::volume::sparse::{GridBuilder, SparseVec3Grid};
use crate::volume::SparseGrid;

pub use info::list_grids_with;

/// A .nvdb file mapped read-only (or bytes already in memory).
pub struct NanoFile {
    map: memmap2::Mmap,
}

impl NanoFile {
    /// Map `path`: a regular file within `limits::MAX_NANOVDB_BYTES`,
    /// refused by its size before it is mapped.
    pub fn open(path: &Path) -> Result<NanoFile> {
        let size = crate::fs::regular_file(path)?;
        if size > crate::limits::MAX_NANOVDB_BYTES {
            return Err(Error::invalid(
                path,
                "size",
                format!(
                    "{size} bytes is over murk's limit of {} for a NanoVDB file (refused before mapping)",
                    crate::limits::MAX_NANOVDB_BYTES
                ),
            ));
        }
        if size < 16 {
            return Err(Error::invalid(
                path,
                "header",
                format!("truncated: {size} bytes, less than a NanoVDB header (16)"),
            ));
        }
        let f = crate::fs::open(path)?;
        // SAFETY: the map is read-only and only ever read through bounds-
        // checked byte slices (`bytes::Bytes`), so no value is assumed
        // valid. As with every mapped reader, a file truncated by another
        // process while murk reads it faults (SIGBUS) instead of erroring.
        let map = unsafe { memmap2::Mmap::map(&f) }.map_err(|e| Error::io(path, e))?;
        Ok(NanoFile { map })
    }

    pub fn bytes(&self) -> &[u8] {
        &self.map
    }
}

/// Every grid's name, in file order.
pub fn grid_names(path: &Path, data: &[u8]) -> Result<Vec<String>> {
    Ok(entries(path, data)?.into_iter().map(|e| e.name).collect())
}

fn entries(path: &Path, data: &[u8]) -> Result<Vec<file::Entry>> {
    file::entries(data).map_err(|m| Error::invalid(path, "nvdb", m))
}

/// A grid picked by name, its buffer decoded and its header checked.
struct Picked<'a> {
    shown: String,
    buf: Cow<'a, [u8]>,
    header: grid::Header,
}

impl Picked<'_> {
    fn field(&self) -> String {
        format!("grid '{}'", self.shown)
    }
    fn err(&self, path: &Path, m: String) -> Error {
        Error::invalid(path, self.field(), m)
    }
}

fn pick<'a>(
    path: &Path,
    data: &'a [u8],
    name: Option<&str>,
    default: &str,
    fits: impl Fn(&file::Entry) -> bool,
) -> Result<Picked<'a>> {
    let es = entries(path, data)?;
    let names: Vec<&str> = es.iter().map(|e| e.name.as_str()).collect();
    let e = &es[vdb::pick_grid(path, &names, name, default, |i| fits(&es[i]))?];
    let shown = display_name(&e.name).to_string();
    let field = format!("grid '{shown}'");
    let buf = e
        .buffer(data)
        .map_err(|m| Error::invalid(path, &field, m))?;
    let header = grid::parse(&bytes::Bytes(&buf)).map_err(|m| Error::invalid(path, &field, m))?;
    Ok(Picked { shown, buf, header })
}

/// Walk the picked grid into `sink`, then check its checksum and its
/// header's voxel count against the nodes.
fn walk_checked<V: vdb::Value>(
    path: &Path,
    p: &Picked,
    sink: &mut dyn vdb::Sink<V>,
) -> Result<checksum::Verified> {
    let b = bytes::Bytes(&p.buf);
    let w = tree::walk(&b, &p.header, Some(sink)).map_err(|m| p.err(path, m))?;
    consistent(&p.header, &w).map_err(|m| p.err(path, m))?;
    checksum::verify(&b, &p.header, &w.nodes).map_err(|m| p.err(path, m))
}

/// The tree header's active voxel count must be the nodes' own.
fn consistent(h: &grid::Header, w: &tree::Walked) -> bytes::R<()> {
    if h.voxel_count != w.counts.active_voxels {
        return Err(format!(
            "tree: the header counts {} active voxels, the nodes {}",
            h.voxel_count, w.counts.active_voxels
        ));
    }
    Ok(())
}

/// Index → world of the picked grid, checked.
fn transform(path: &Path, p: &Picked) -> Result<glam::Affine3A> {
    vdb::check_affine(
        path,
        &p.shown,
        p.header.index_to_world.as_affine3a(),
        "NanoVDB map",
    )
}

/// Read one density grid (float, Fp4, Fp8, Fp16 or FpN) of a .nvdb file.
/// `name` defaults to "density"; without it, a file with exactly one grid
/// yields that grid, else the error lists the names.
pub fn read_grid(path: impl AsRef<Path>, name: Option<&str>) -> Result<SparseGrid> {
    let path = path.as_ref();
    let f = NanoFile::open(path)?;
    read_grid_from(path, f.bytes(), name)
}

/// `read_grid` of a file already in memory (`path` names it in errors).
pub fn read_grid_from(path: &Path, data: &[u8], name: Option<&str>) -> Result<SparseGrid> {
    read_density_from(path, data, name).map(|r| r.grid)
}

/// `read_grid`, with the grid's name (`vdb::read_density`).
pub fn read_density(path: impl AsRef<Path>, name: Option<&str>) -> Result<vdb::GridRead> {
    let path = path.as_ref();
    crate::import::grid_cache::density(path, name, || {
        let f = NanoFile::open(path)?;
        read_density_from(path, f.bytes(), name)
    })
}

/// `read_density` of a file already in memory. NanoVDB keeps no writer
/// metadata (no `creator`), so the provenance is empty and fire units come
/// from the value range alone (`scene::fire`).
pub fn read_density_from(path: &Path, data: &[u8], name: Option<&str>) -> Result<vdb::GridRead> {
    let p = pick(path, data, name, "density", |_| true)?;
    let t = p.header.grid_type;
    if !t.is_some_and(layout::GridType::is_float) {
        let colour = if t.is_some_and(layout::GridType::is_vec3) {
            " (a colour grid goes in albedo_grid or emission_color_grid)"
        } else {
            ""
        };
        return Err(p.err(
            path,
            format!(
                "type {} is not supported: murk renders float, Fp4, Fp8, Fp16 and FpN grids{colour}",
                p.header.type_name()
            ),
        ));
    }
    let xf = transform(path, &p)?;
    let mut b = GridBuilder::<f32>::new();
    if layout::class_name(p.header.class) == "level set" {
        walk_checked(path, &p, &mut Interior(&mut b))?;
    } else {
        walk_checked(path, &p, &mut Fog(&mut b))?;
    }
    Ok(vdb::GridRead {
        grid: vdb::check_density(path, &p.shown, b.build(xf))?,
        name: p.shown.clone(),
        provenance: Default::default(),
    })
}

/// Read one vec3 grid (Vec3f, Vec3d) into index space; without `name`,
/// the file's only vec3 grid. Empty grids come back empty; NaNs are errors.
pub fn read_vec3_grid(path: impl AsRef<Path>, name: Option<&str>) -> Result<SparseVec3Grid> {
    let path = path.as_ref();
    let f = NanoFile::open(path)?;
    read_vec3_grid_from(path, f.bytes(), name)
}

/// `read_vec3_grid` of a file already in memory.
pub fn read_vec3_grid_from(path: &Path, data: &[u8], name: Option<&str>) -> Result<SparseVec3Grid> {
    let is_vec3 = |e: &file::Entry| {
        layout::GridType::from_u32(e.type_id).is_some_and(layout::GridType::is_vec3)
    };
    let p = pick(path, data, name, "", is_vec3)?;
    if !p.header.grid_type.is_some_and(layout::GridType::is_vec3) {
        return Err(p.err(
            path,
            format!(
                "type {} is not a vec3 grid (Vec3f, Vec3d)",
                p.header.type_name()
            ),
        ));
    }
    let xf = transform(path, &p)?;
    let mut b = GridBuilder::<[f32; 3]>::new();
    walk_checked(path, &p, &mut Fog(&mut b))?;
    let grid = b.build(xf);
    if let Some((ijk, v)) = grid.find_value(|v| !v.iter().all(|c| c.is_finite())) {
        return Err(p.err(
            path,
            format!("voxel {ijk:?} holds {v:?}; vec3 values must be finite"),
        ));
    }
    Ok(grid)
}

/// A colour grid for the scene key `key`, as `vdb::read_colour_grid`.
pub fn read_colour_grid(path: &Path, name: &str, key: &str) -> Result<SparseVec3Grid> {
    vdb::check_colour(path, name, key, read_vec3_grid(path, Some(name)))
}
