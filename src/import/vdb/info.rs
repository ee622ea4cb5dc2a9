//! `murk info` for OpenVDB files: each grid's metadata, node counts and,
//! with `--stats`, its values streamed through the tallying sinks (never
//! built); the NanoVDB reader shares the counting and warnings.

use std::path::Path;

use glam::Affine3A;
use serde::Serialize;

use super::source::Src;
use super::{
    background, check_transform, display_name, open_file, scan, tree, value_type, voxel_size,
    Counts, Fog, GridScan, Interior, Sink, Surface, Tally, Tee,
};
use crate::error::{Error, Result};

/// What `murk info` prints for one grid.
#[derive(Clone, Debug, Serialize)]
pub struct GridInfo {
    pub name: String,
    /// Tree type as stored, e.g. "Tree_float_5_4_3".
    pub grid_type: String,
    /// "float", "half", "double", "vec3s", ...: the voxel value type.
    pub value_type: String,
    /// "fog volume", "level set", "staggered", ... or "unknown".
    pub class: String,
    /// The transform's map type, e.g. "ScaleTranslateMap".
    pub map: String,
    /// Index → world scale per axis, rounded to f32 (None: not a linear map).
    pub voxel_size: Option<[f32; 3]>,
    /// Inclusive index box of the active voxels (OpenVDB's
    /// evalActiveVoxelBoundingBox).
    pub index_bbox: Option<([i32; 3], [i32; 3])>,
    /// The index box ± 1 voxel, in world space (trilinear support).
    pub world_bbox: Option<([f32; 3], [f32; 3])>,
    /// OpenVDB's activeVoxelCount (for level sets: the narrow band).
    pub active_voxels: u64,
    /// Level sets: voxels of murk's fog (φ < 0), with `--stats`.
    pub inside_voxels: Option<u64>,
    /// Node counts (None for trees murk cannot walk).
    pub nodes: Option<Counts>,
    /// Scalars, with `--stats`: over the active voxels (level sets: φ).
    pub value_min: Option<f32>,
    pub value_max: Option<f32>,
    pub value_mean: Option<f64>,
    /// Vec3 grids, with `--stats`: |v| over the active voxels.
    pub magnitude_min: Option<f32>,
    pub magnitude_max: Option<f32>,
    pub magnitude_mean: Option<f64>,
    /// Bytes murk's grid holds for this one (None if murk does not read it).
    pub memory_bytes: Option<usize>,
    /// False: an upper bound from the node counts (every leaf a leaf).
    pub memory_exact: bool,
    pub warnings: Vec<String>,
    pub notes: Vec<String>,
}

impl GridInfo {
    /// A grid's report before its nodes are read.
    pub(crate) fn new(
        name: &str,
        grid_type: &str,
        value_type: String,
        class: &str,
        map: &str,
        voxel_size: Option<[f32; 3]>,
    ) -> GridInfo {
        GridInfo {
            name: name.to_string(),
            grid_type: grid_type.to_string(),
            value_type,
            class: class.to_string(),
            map: map.to_string(),
            voxel_size,
            index_bbox: None,
            world_bbox: None,
            active_voxels: 0,
            inside_voxels: None,
            nodes: None,
            value_min: None,
            value_max: None,
            value_mean: None,
            magnitude_min: None,
            magnitude_max: None,
            magnitude_mean: None,
            memory_bytes: None,
            memory_exact: false,
            warnings: Vec::new(),
            notes: Vec::new(),
        }
    }
}

/// Every grid in the file: metadata and node counts, values untouched.
pub fn list_grids(path: impl AsRef<Path>) -> Result<Vec<GridInfo>> {
    list_grids_with(path, false)
}

/// `list_grids`; with `stats`, every readable grid's values are decoded
/// (streamed, never built) for value ranges, level-set interiors and
/// exact memory.
pub fn list_grids_with(path: impl AsRef<Path>, stats: bool) -> Result<Vec<GridInfo>> {
    let path = path.as_ref();
    let (mut src, s) = open_file(path)?;
    let mut out = Vec::new();
    for g in &s.grids {
        out.push(grid_info(path, &mut src, s.version, g, stats)?);
    }
    Ok(out)
}

fn grid_info(path: &Path, src: &mut Src, ver: u32, g: &GridScan, stats: bool) -> Result<GridInfo> {
    check_transform(path, g)?;
    let shown = display_name(&g.name);
    let err = |m: String| Error::invalid(path, format!("grid '{shown}'"), m);
    let level_set = g.class() == "level set";
    let mut info = GridInfo::new(
        shown,
        &g.grid_type,
        value_type(g),
        g.class(),
        &g.map,
        voxel_size(g),
    );
    if let Err(e) = &g.transform {
        info.notes.push(e.clone());
    }
    if g.kind.is_none() || g.topology_at.is_none() {
        info.notes.push(format!(
            "{} trees are not read by murk; metadata only",
            info.value_type
        ));
        if let Some(scan::Meta::I64(n)) = g.meta.get("file_voxel_count") {
            info.active_voxels = *n as u64;
        }
        return Ok(info);
    }
    let counts = tree::walk::<f32>(src, ver, g, None).map_err(err)?.counts;
    let xf = g.transform.as_ref().ok().map(|m| m.as_affine3a());
    let readable = g.is_float() || g.is_vec3();
    add_counts(
        &mut info,
        &counts,
        xf,
        (readable && !level_set).then_some(g.is_vec3()),
    );
    // A velocity field's speed is part of its report, stats or not.
    let velocity = g.is_vec3() && crate::import::velocity::NAMES.contains(&shown);
    if stats || velocity {
        let vec3 = g.kind.expect("walkable").comps == 3;
        let level_set = (level_set && g.is_float()).then(|| background(src, g).unwrap_or(0.0));
        let mut w = VdbWalk { src, ver, g };
        let estimate = (info.memory_bytes, info.memory_exact);
        add_stats(&mut info, &mut w, vec3, level_set, readable).map_err(err)?;
        if !stats {
            // Only the speed was asked for: the memory stays the estimate
            // plain `info` gives every grid.
            (info.memory_bytes, info.memory_exact) = estimate;
        }
    }
    info.nodes = Some(counts);
    if let Some(bg) = background_note(src, g) {
        info.notes.push(bg);
    }
    finish_info(&mut info, g.is_float(), g.is_vec3(), "float and half");
    if velocity && !stats {
        // The speed went into the note; the value ranges stay --stats'.
        (info.magnitude_min, info.magnitude_max, info.magnitude_mean) = (None, None, None);
    }
    Ok(info)
}

/// A grid's values walked into a sink, from whichever file holds them
/// (`murk info --stats` of a VDB or a NanoVDB grid).
pub(crate) trait ValueWalk {
    fn scalars(&mut self, sink: &mut dyn Sink<f32>) -> std::result::Result<(), String>;
    fn vectors(&mut self, sink: &mut dyn Sink<[f32; 3]>) -> std::result::Result<(), String>;
}

struct VdbWalk<'s, 'a> {
    src: &'s mut Src<'a>,
    ver: u32,
    g: &'s GridScan,
}

impl ValueWalk for VdbWalk<'_, '_> {
    fn scalars(&mut self, sink: &mut dyn Sink<f32>) -> std::result::Result<(), String> {
        tree::walk::<f32>(self.src, self.ver, self.g, Some(sink)).map(|_| ())
    }
    fn vectors(&mut self, sink: &mut dyn Sink<[f32; 3]>) -> std::result::Result<(), String> {
        tree::walk::<[f32; 3]>(self.src, self.ver, self.g, Some(sink)).map(|_| ())
    }
}

/// What a grid's node counts tell: active voxels, the index box and the
/// world box (index box ± 1 voxel through `xf`), and with `estimate`
/// (Some(vec3)) the bound on murk's memory.
pub(crate) fn add_counts(
    info: &mut GridInfo,
    counts: &Counts,
    xf: Option<Affine3A>,
    estimate: Option<bool>,
) {
    info.active_voxels = counts.active_voxels;
    info.index_bbox = counts.bbox;
    if let (Some((lo, hi)), Some(m)) = (counts.bbox, xf) {
        let b = crate::math::Bounds3::new(
            glam::Vec3A::from(lo.map(|c| c as f32 - 1.0)),
            glam::Vec3A::from(hi.map(|c| c as f32 + 1.0)),
        )
        .transformed(&m);
        info.world_bbox = Some((b.min.to_array(), b.max.to_array()));
    }
    if let Some(vec3) = estimate {
        let t = &counts.active_tiles_by_level;
        let (l, t0, t1, t2) = (
            counts.leaves as usize,
            t[0] as usize,
            t[1] as usize,
            t[2] as usize,
        );
        info.memory_bytes = Some(if vec3 {
            crate::volume::sparse::memory_estimate::<[f32; 3]>(l, t0, t1, t2, counts.bbox)
        } else {
            crate::volume::sparse::memory_estimate::<f32>(l, t0, t1, t2, counts.bbox)
        });
    }
}

/// `--stats`: one walk of the values for their range (|v| of vec3 grids),
/// a float level set's interior, and the exact memory of `readable` grids.
pub(crate) fn add_stats(
    info: &mut GridInfo,
    w: &mut dyn ValueWalk,
    vec3: bool,
    level_set: Option<f32>,
    readable: bool,
) -> std::result::Result<(), String> {
    if vec3 {
        let mut t = Tally::new();
        w.vectors(&mut Fog(&mut t))?;
        if let Some((a, b, m)) = t.stats() {
            (info.magnitude_min, info.magnitude_max, info.magnitude_mean) =
                (Some(a), Some(b), Some(m));
        }
        zero_warning(info, &t);
        if readable {
            (info.memory_bytes, info.memory_exact) = (Some(t.memory::<[f32; 3]>()), true);
        }
        return Ok(());
    }
    let (mut raw, mut fog) = (Tally::new(), Tally::new());
    if let Some(background) = level_set {
        let mut surface = Tally::new();
        let mut inside = Interior(&mut fog);
        let mut kept = Surface {
            out: &mut surface,
            background,
        };
        let mut both = Tee(&mut inside, &mut kept);
        let mut vals = Fog(&mut raw);
        w.scalars(&mut Tee(&mut vals, &mut both))?;
        info.inside_voxels = Some(fog.active);
        // What the render builds by default: the surface's distances.
        (info.memory_bytes, info.memory_exact) = (Some(surface.memory::<f32>()), true);
        if fog.active == 0 && raw.active > 0 {
            info.warnings
                .push("no voxel has phi < 0: no zero crossing, the level set renders empty".into());
        }
    } else {
        w.scalars(&mut Fog(&mut raw))?;
        zero_warning(info, &raw);
        if readable {
            (info.memory_bytes, info.memory_exact) = (Some(raw.memory::<f32>()), true);
        }
    }
    if let Some((a, b, m)) = raw.stats() {
        (info.value_min, info.value_max, info.value_mean) = (Some(a), Some(b), Some(m));
    }
    Ok(())
}

/// The warnings and notes that end every grid's report, VDB or NanoVDB:
/// an empty grid, and what murk does with the grid's type and class
/// (`renders`: the scalar types it renders, in words).
pub(crate) fn finish_info(info: &mut GridInfo, float: bool, vec3: bool, renders: &str) {
    if info.active_voxels == 0 {
        info.warnings
            .push("no active voxels: the grid is empty".into());
    }
    if !float && !vec3 {
        info.notes.push(format!(
            "{} grids are listed only: murk renders {renders} grids",
            info.value_type
        ));
    } else if vec3 && crate::import::velocity::NAMES.contains(&info.name.as_str()) {
        let speed = info
            .magnitude_max
            .map_or("unknown".to_string(), |m| format!("{m}"));
        info.notes.push(format!(
            "velocity field, max speed {speed} units/s: with an open shutter every field is \
             looked up at p - v(p)*dt (motion blur; velocity_scale scales it)"
        ));
    } else if vec3 {
        info.notes.push(
            "vec3 grid: renders as a colour (albedo_grid, emission_color_grid) or a velocity \
             (velocity_grid), not as a density"
                .into(),
        );
    }
    if info.class == "level set" {
        info.notes.push(
            "level set: renders as an opaque surface at its zero crossing; --as-fog \
             (as_fog = true) renders its interior as fog, density 1 where phi < 0"
                .into(),
        );
    }
}

fn zero_warning(info: &mut GridInfo, t: &Tally) {
    if t.active > 0 && t.nonzero == 0 {
        info.warnings.push(format!(
            "all {} active values are 0: the grid renders as empty",
            t.active
        ));
    }
}

/// "background B (murk uses 0 away from active voxels)" for float grids
/// (level sets: the band's half-width, +B outside it).
fn background_note(src: &mut Src, g: &GridScan) -> Option<String> {
    let bg = background(src, g)?;
    Some(if g.class() == "level set" {
        format!("background {bg}: the narrow band's half-width (phi is +{bg} beyond it)")
    } else {
        format!("background {bg} (murk uses 0 away from active voxels)")
    })
}
