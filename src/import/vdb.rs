//! OpenVDB importer: murk's own streaming reader. A bounds-checked
//! pre-scan (`scan`) finds each grid; the tree walk (`tree`) decodes leaf
//! and tile buffers one node at a time (`block`: zip, blosc, half floats)
//! straight into murk's bricks (`sinks`), so the reader never holds more
//! than the grid murk keeps. Reading from a path streams the file a
//! window at a time; `*_from` variants read a file already in memory.
//! `info` lists grids for `murk info` without building them.
//!
//! Float grids (half storage included) are densities; vec3 grids
//! (velocity, colour) come out as `SparseVec3Grid`. Level sets are read as
//! distances (`read_level_set`, rendered as surfaces) or, as fog
//! (`read_grid`), density 1 where φ < 0, inactive interior tiles included.
//! vdb-rs 0.6 stays in the build as the tests' reference reader (`reference`).

mod block;
mod info;
pub mod reference;
mod scan;
mod sinks;
mod source;
mod tree;

use std::path::Path;

use glam::{Affine3A, DAffine3};

use crate::error::{Error, Result};
use crate::scene::fire::Provenance;
use crate::volume::sparse::{GridBuilder, SparseVec3Grid};
use crate::volume::{LevelSetGrid, SparseGrid};

// The node sinks and codecs the NanoVDB reader shares (import/nanovdb/).
pub use super::grid_read::GridRead;
pub(crate) use block::{unblosc, unzip, Value};
pub(crate) use info::{add_counts, add_stats, finish_info, ValueWalk};
pub use info::{list_grids, list_grids_with, GridInfo};
pub(crate) use scan::Scalar;
pub use scan::{FileScan, GridScan};
pub(crate) use sinks::{Fog, Interior, Surface, Tally, Tee};
use source::Src;
pub use tree::Counts;
pub(crate) use tree::Sink;

/// The user-facing name: OpenVDB stores duplicates and "" with a
/// `"\x1e<n>"` suffix (GridDescriptor::addSuffix), "" as "\x1e0".
pub fn display_name(stored: &str) -> &str {
    match stored.find('\x1e') {
        Some(i) if stored[i + 1..].bytes().all(|b| b.is_ascii_digit()) => &stored[..i],
        _ => stored,
    }
}

fn value_type(g: &GridScan) -> String {
    let t = g.grid_type.trim_start_matches("Tree_");
    let t = t.split('_').next().unwrap_or(t);
    match t {
        "float" if g.half() => "half".into(),
        "vec3s" if g.half() => "vec3h".into(),
        t => t.into(),
    }
}

fn open_scan<'a>(path: &Path, mut src: Src<'a>) -> Result<(Src<'a>, FileScan)> {
    let s = scan::scan(&mut src).map_err(|m| Error::invalid(path, "vdb", m))?;
    Ok((src, s))
}

fn open_file(path: &Path) -> Result<(Src<'static>, FileScan)> {
    let f = crate::fs::open(path)?;
    open_scan(path, Src::file(f).map_err(|e| Error::io(path, e))?)
}

/// Grid `name` (stored or display name); without a name, `default`, else
/// the only grid that `fits`; else an error listing the names.
fn find<'s>(
    path: &Path,
    s: &'s FileScan,
    name: Option<&str>,
    default: &str,
    fits: impl Fn(&GridScan) -> bool,
) -> Result<&'s GridScan> {
    let names: Vec<&str> = s.grids.iter().map(|g| g.name.as_str()).collect();
    let i = pick_grid(path, &names, name, default, |i| fits(&s.grids[i]))?;
    Ok(&s.grids[i])
}

/// The index of grid `name` among the stored `names` (a display name
/// answers too); without a name, `default`, else the only grid that
/// `fits`; else an error listing the names. The NanoVDB reader's too.
pub(crate) fn pick_grid(
    path: &Path,
    names: &[&str],
    name: Option<&str>,
    default: &str,
    fits: impl Fn(usize) -> bool,
) -> Result<usize> {
    let want = name.unwrap_or(default);
    let fitting: Vec<usize> = (0..names.len()).filter(|i| fits(*i)).collect();
    names
        .iter()
        .position(|n| *n == want)
        .or_else(|| names.iter().position(|n| display_name(n) == want))
        .or_else(|| (name.is_none() && fitting.len() == 1).then(|| fitting[0]))
        .ok_or_else(|| {
            let names: Vec<String> = names
                .iter()
                .map(|n| format!("'{}'", display_name(n)))
                .collect();
            Error::invalid(
                path,
                "grid",
                format!("no grid named '{want}'; the file has {}", names.join(", ")),
            )
        })
}

/// Every grid's display name and whether it holds vec3 values, from the
/// header alone (no tree is read).
pub fn grid_kinds(path: &Path) -> Result<Vec<(String, bool)>> {
    let (_, s) = open_file(path)?;
    Ok(s.grids
        .iter()
        .map(|g| (display_name(&g.name).to_string(), g.is_vec3()))
        .collect())
}

/// Index → world of a grid whose map murk reads.
fn affine(path: &Path, g: &GridScan) -> Result<Affine3A> {
    let m: &DAffine3 = g.transform.as_ref().map_err(|e| {
        Error::invalid(path, format!("grid '{}'", display_name(&g.name)), e.clone())
    })?;
    check_affine(path, display_name(&g.name), m.as_affine3a(), &g.map)
}

/// `a` (index → world of grid `shown`, a `map`), refused when singular or
/// not finite: a corrupt map (NaN, zero scale) would poison every lookup.
pub(crate) fn check_affine(path: &Path, shown: &str, a: Affine3A, map: &str) -> Result<Affine3A> {
    let det = a.matrix3.determinant();
    if !(a.is_finite() && det.is_finite() && det.abs() > 0.0) {
        return Err(Error::invalid(
            path,
            format!("grid '{shown}'"),
            format!("transform {map} is singular or not finite"),
        ));
    }
    Ok(a)
}

/// The transform check `affine` makes when rendering, for `info`: a map
/// that is not finite, singular, or no OpenVDB map type at all is a corrupt
/// header and refused; a map OpenVDB knows and murk does not read (a
/// frustum: its Err keeps the topology's position) is listed with a note.
fn check_transform(path: &Path, g: &GridScan) -> Result<()> {
    match (&g.transform, g.topology_at) {
        (Err(_), Some(_)) => Ok(()),
        _ => affine(path, g).map(|_| ()),
    }
}

fn voxel_size(g: &GridScan) -> Option<[f32; 3]> {
    Some(axis_lengths(g.transform.as_ref().ok()?))
}

/// Index → world scale per axis, rounded to f32 (`GridInfo::voxel_size`).
pub(crate) fn axis_lengths(m: &DAffine3) -> [f32; 3] {
    let m = m.matrix3;
    [m.x_axis, m.y_axis, m.z_axis].map(|c| c.length() as f32)
}

/// A float grid's background value, stored in full precision after the
/// topology's buffer count.
fn background(src: &mut Src, g: &GridScan) -> Option<f32> {
    if !g.is_float() {
        return None;
    }
    src.seek(g.topology_at? + 4, "background").ok()?;
    let b = src.take(4, "background").ok()?;
    Some(f32::from_le_bytes(b.try_into().ok()?))
}

/// The class (`GridInfo::class`) of the grid `read_grid(path, name)` reads.
pub fn grid_class(path: impl AsRef<Path>, name: Option<&str>) -> Result<String> {
    let path = path.as_ref();
    let (_, s) = open_file(path)?;
    Ok(find(path, &s, name, "density", |_| true)?
        .class()
        .to_string())
}

/// `grid_class` of a file already in memory.
pub fn grid_class_from(path: &Path, bytes: &[u8], name: Option<&str>) -> Result<String> {
    let (_, s) = open_scan(path, Src::mem(bytes))?;
    Ok(find(path, &s, name, "density", |_| true)?
        .class()
        .to_string())
}

/// Read one level set's distances (the grid `read_grid` would pick) and
/// its display name. An empty grid is empty space, not an error.
pub fn read_level_set(
    path: impl AsRef<Path>,
    name: Option<&str>,
) -> Result<(LevelSetGrid, String)> {
    let path = path.as_ref();
    let (mut src, s) = open_file(path)?;
    let g = find(path, &s, name, "density", |_| true)?;
    let shown = display_name(&g.name).to_string();
    let field = format!("grid '{shown}'");
    if g.class() != "level set" || !g.is_float() {
        return Err(Error::invalid(
            path,
            &field,
            format!(
                "is a {} {} grid, not a float level set",
                g.class(),
                value_type(g)
            ),
        ));
    }
    let xf = affine(path, g)?;
    let bg = background(&mut src, g)
        .ok_or_else(|| Error::invalid(path, &field, "the level set's background is unreadable"))?;
    let mut b = GridBuilder::<f32>::new();
    let mut sink = Surface {
        out: &mut b,
        background: bg,
    };
    tree::walk::<f32>(&mut src, s.version, g, Some(&mut sink))
        .map_err(|m| Error::invalid(path, &field, m))?;
    let grid = LevelSetGrid::from_psi(b.build(xf), bg, &field).map_err(|e| e.in_file(path))?;
    Ok((grid, shown))
}

/// Read one float grid. `name` defaults to "density"; without it, a file
/// with exactly one grid yields that grid, else the error lists the names.
/// The file is streamed, never read whole. A grid with no active voxels is
/// returned empty (empty space, see `empty_space`).
pub fn read_grid(path: impl AsRef<Path>, name: Option<&str>) -> Result<SparseGrid> {
    read_density(path, name).map(|r| r.grid)
}

/// `read_grid` of a file already in memory (`path` names it in errors), so
/// a caller that also hashes the file, or reads a second grid, reads it once.
pub fn read_grid_from(path: &Path, bytes: &[u8], name: Option<&str>) -> Result<SparseGrid> {
    read_density_from(path, bytes, name).map(|r| r.grid)
}

/// `read_grid`, with the grid's name and the file's provenance.
/// Within a frame range, a grid read before comes from the cache
/// (`grid_cache`).
pub fn read_density(path: impl AsRef<Path>, name: Option<&str>) -> Result<GridRead> {
    let path = path.as_ref();
    super::grid_cache::density(path, name, || {
        let (src, s) = open_file(path)?;
        density(path, src, &s, name)
    })
}

/// `read_density` of a file already in memory.
pub fn read_density_from(path: &Path, bytes: &[u8], name: Option<&str>) -> Result<GridRead> {
    let (src, s) = open_scan(path, Src::mem(bytes))?;
    density(path, src, &s, name)
}

/// The file's `creator` and the names of its file and grid metadata
/// (`scene::fire::Provenance::dcc` reads the writer from them).
fn provenance(s: &FileScan) -> Provenance {
    let creator = match s.meta.get("creator") {
        Some(scan::Meta::Str(c)) => Some(c.clone()),
        _ => None,
    };
    let mut keys: Vec<String> = s
        .meta
        .keys()
        .chain(s.grids.iter().flat_map(|g| g.meta.keys()))
        .cloned()
        .collect();
    keys.sort();
    keys.dedup();
    Provenance { creator, keys }
}

/// The warning for a density grid that is empty space
/// (`SparseGrid::emptiness`), if it is.
pub fn empty_density(path: &Path, r: &GridRead) -> Option<String> {
    let why = r.grid.emptiness()?;
    Some(crate::scene::empty_grid_line(
        path,
        &r.name,
        &why,
        "rendering empty space",
    ))
}

/// A grid an emission names (`scene::emission::EmissionGrid`), as read
/// from `path`.
pub fn emission_grid(path: &Path, r: GridRead) -> crate::scene::emission::EmissionGrid {
    crate::scene::emission::EmissionGrid {
        density: crate::volume::Density::Sparse(r.grid),
        file: path.to_path_buf(),
        name: r.name,
        provenance: r.provenance,
    }
}

fn density(path: &Path, mut src: Src, s: &FileScan, name: Option<&str>) -> Result<GridRead> {
    let g = find(path, s, name, "density", |_| true)?;
    let shown = display_name(&g.name);
    let field = format!("grid '{shown}'");
    if !g.is_float() {
        return Err(Error::invalid(
            path,
            &field,
            format!(
                "type {} ({}) is not supported: murk reads float and half-float grids \
                 only{}",
                g.grid_type,
                value_type(g),
                if g.is_vec3() {
                    " (a colour grid goes in albedo_grid or emission_color_grid)"
                } else {
                    ""
                }
            ),
        ));
    }
    let xf = affine(path, g)?;
    let mut b = GridBuilder::<f32>::new();
    let r = if g.class() == "level set" {
        tree::walk::<f32>(&mut src, s.version, g, Some(&mut Interior(&mut b)))
    } else {
        tree::walk::<f32>(&mut src, s.version, g, Some(&mut Fog(&mut b)))
    };
    r.map_err(|m| Error::invalid(path, &field, m))?;
    Ok(GridRead {
        grid: check_density(path, shown, b.build(xf))?,
        name: shown.to_string(),
        provenance: provenance(s),
    })
}

/// The checks every density grid passes, whatever file it came from. An
/// empty grid is empty space (its caller warns), not an error.
pub(crate) fn check_density(path: &Path, shown: &str, grid: SparseGrid) -> Result<SparseGrid> {
    let field = format!("grid '{shown}'");
    // Densities scale σ and Le: a NaN or negative one would poison the image.
    if let Some((ijk, v)) = grid.first_invalid() {
        return Err(Error::invalid(
            path,
            &field,
            format!("voxel {ijk:?} holds {v}; densities must be finite and >= 0"),
        ));
    }
    Ok(grid)
}

/// Read one vec3 grid (vec3s, vec3d or half; velocity, colour) into index
/// space: `sample_index` returns the stored vector. Without `name`, the
/// file's only vec3 grid. An empty grid is returned empty (a colour grid
/// may legitimately be); NaN components are an error.
pub fn read_vec3_grid(path: impl AsRef<Path>, name: Option<&str>) -> Result<SparseVec3Grid> {
    let path = path.as_ref();
    super::grid_cache::vec3_grid(path, name, || {
        let (src, s) = open_file(path)?;
        vec3(path, src, &s, name)
    })
}

/// A colour grid (`Cd`, `color`, `albedo`) for the scene key `key`: a vec3
/// grid, every component finite and >= 0 (an empty one is colour 0
/// everywhere, which the caller warns about). Errors name the file, the
/// key and the grid.
pub fn read_colour_grid(path: &Path, name: &str, key: &str) -> Result<SparseVec3Grid> {
    check_colour(path, name, key, read_vec3_grid(path, Some(name)))
}

/// A vec3 grid read for the colour key `key` (VDB or NanoVDB), its read
/// errors renamed for the key, refused unless finite and >= 0 (an empty
/// one is colour 0 everywhere, which the caller warns about).
pub(crate) fn check_colour(
    path: &Path,
    name: &str,
    key: &str,
    read: Result<SparseVec3Grid>,
) -> Result<SparseVec3Grid> {
    let field = format!("{key}: grid '{name}'");
    let g = read.map_err(|e| match e {
        Error::Invalid { message, .. } if message.starts_with("no grid named") => {
            Error::invalid(path, key, message)
        }
        Error::Invalid { message, .. } if message.contains("not a vec3") => Error::invalid(
            path,
            &field,
            format!("{message}: a colour grid holds RGB triples"),
        ),
        Error::Invalid { message, .. } => Error::invalid(path, &field, message),
        other => other,
    })?;
    if let Some((ijk, v)) = crate::volume::colour::first_invalid(&g) {
        return Err(Error::invalid(
            path,
            &field,
            format!("voxel {ijk:?} holds {v:?}; colours must be finite and >= 0"),
        ));
    }
    Ok(g)
}

fn vec3(path: &Path, mut src: Src, s: &FileScan, name: Option<&str>) -> Result<SparseVec3Grid> {
    let g = find(path, s, name, "", GridScan::is_vec3)?;
    let field = format!("grid '{}'", display_name(&g.name));
    if !g.is_vec3() {
        return Err(Error::invalid(
            path,
            &field,
            format!(
                "type {} ({}) is not a vec3 grid (vec3s, vec3d)",
                g.grid_type,
                value_type(g)
            ),
        ));
    }
    let xf = affine(path, g)?;
    let mut b = GridBuilder::<[f32; 3]>::new();
    tree::walk::<[f32; 3]>(&mut src, s.version, g, Some(&mut Fog(&mut b)))
        .map_err(|m| Error::invalid(path, &field, m))?;
    let grid = b.build(xf);
    if let Some((ijk, v)) = grid.find_value(|v| !v.iter().all(|c| c.is_finite())) {
        return Err(Error::invalid(
            path,
            &field,
            format!("voxel {ijk:?} holds {v:?}; vec3 values must be finite"),
        ));
    }
    Ok(grid)
}
