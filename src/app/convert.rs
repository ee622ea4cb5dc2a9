//! `murk convert IN OUT`: VDB → raw (+ sidecar) and raw → VDB; to .usda in
//! `convert_usda.rs`.
//!
//! Extent convention. A dense raw grid of n voxels over [min, max] puts
//! voxel i's centre at min + (i + 0.5)·(max − min)/n
//! (docs/dev/conventions.md#density-grid-lookup); a VDB puts index voxel j's centre at s·j + t
//! (ScaleTranslateMap). The two coincide when
//!   s = (max − min)/n,   t = min + s/2 − s·lo,
//! with lo the index of raw voxel 0. So VDB → raw writes the active index
//! box lo..=hi densely with min = t + s·(lo − ½), max = t + s·(hi + ½), and
//! raw → VDB puts raw voxel (i, j, k) at index (i, j, k) with t = min + s/2.

use std::path::{Path, PathBuf};

use clap::{Args, ValueEnum};
use glam::{Affine3A, Quat, Vec3};

use crate::error::{Error, Result};
use crate::fs::{FileKind, UsdFormat};
use crate::import::raw;
use crate::output::vdb::{write_vdb, Compression};
use crate::volume::sparse::SparseGridBuilder;
use crate::volume::SparseGrid;

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum CompressionArg {
    None,
    Zip,
}

// These comments are the --help text, where `[x]` is the default, not a link.
#[allow(rustdoc::broken_intra_doc_links)]
#[derive(Args, Debug, Default)]
pub struct ConvertArgs {
    /// Input: a .vdb, or a .raw with its .raw.json sidecar.
    pub input: PathBuf,
    /// Output: a .raw (sidecar written beside it) or a .vdb.
    pub output: PathBuf,
    /// VDB → raw: the grid to read [density, or the only grid].
    /// raw → VDB: the name of the written grid [density].
    #[arg(long)]
    pub grid: Option<String>,
    /// raw → VDB: compression of the active values [zip].
    #[arg(long, value_enum)]
    pub compression: Option<CompressionArg>,
    /// raw → VDB: voxels at or below this value stay inactive [0: only exact zeros].
    #[arg(long, allow_hyphen_values = true)]
    pub threshold: Option<f32>,
    /// VDB sequence → .usda: frames FIRST-LAST of the input's #### pattern.
    #[arg(long)]
    pub frames: Option<String>,
    /// .toml → .usda: also read assets from under DIR (default: only the
    /// input's folder; repeatable).
    #[arg(long, value_name = "DIR")]
    pub asset_root: Vec<PathBuf>,
    /// → .usda: the stage's upAxis, the data's up axis as it is (nothing is
    /// rotated) [y].
    #[arg(long, value_enum)]
    pub up: Option<UpAxisArg>,
    /// → .usda: the stage's metersPerUnit, the data's unit as it is
    /// (nothing is scaled) [1].
    #[arg(long, value_name = "M", allow_hyphen_values = true)]
    pub meters_per_unit: Option<f64>,
}

/// `--up`.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum UpAxisArg {
    Y,
    Z,
}

impl ConvertArgs {
    /// The stage units `--up`/`--meters-per-unit` ask for, checked.
    pub fn stage_units(&self) -> Result<crate::output::usda::StageUnits> {
        let mut u = crate::output::usda::StageUnits::default();
        if let Some(UpAxisArg::Z) = self.up {
            u.up_axis = "Z".into();
        }
        if let Some(m) = self.meters_per_unit {
            if !(m.is_finite() && m > 0.0) {
                return Err(Error::setting(
                    "meters-per-unit",
                    format!("must be a finite number > 0, got {m}"),
                ));
            }
            u.meters_per_unit = m;
        }
        Ok(u)
    }
}

/// A dense grid with its world extent, x fastest.
#[derive(Clone, Debug, PartialEq)]
pub struct DenseExtent {
    pub dims: [usize; 3],
    pub data: Vec<f32>,
    pub min: [f32; 3],
    pub max: [f32; 3],
}

/// The per-axis scale and translation of an axis-aligned index → world map,
/// or None for rotations, shears and negative or zero scales.
fn scale_translate(m: &Affine3A) -> Option<([f64; 3], [f64; 3])> {
    let c = m.matrix3.to_cols_array();
    let off = [c[1], c[2], c[3], c[5], c[6], c[7]];
    let s = [c[0], c[4], c[8]];
    if off.iter().any(|v| *v != 0.0) || s.iter().any(|v| !(*v > 0.0)) {
        return None;
    }
    Some((s.map(f64::from), m.translation.to_array().map(f64::from)))
}

/// Dense copy of `g`'s active index box with the extent of the module
/// convention; `path` names the file in errors. A grid with no active
/// voxels (empty space) becomes one voxel of 0 at index 0: the smallest raw
/// file there is, whose extent is that voxel's box in the grid's space.
pub fn sparse_to_dense(g: &SparseGrid, path: &Path) -> Result<DenseExtent> {
    let (s, t) = scale_translate(&g.index_to_world).ok_or_else(|| {
        Error::invalid(
            path,
            "transform",
            "only a positive per-axis scale plus translation maps onto a raw extent",
        )
    })?;
    let (dims, lo, data) = match g.index_bbox() {
        None => ([1; 3], [0; 3], vec![0.0]),
        Some(_) => g.to_dense_active_bbox().map_err(|e| e.in_file(path))?,
    };
    let min = [0, 1, 2].map(|i| (t[i] + s[i] * (lo[i] as f64 - 0.5)) as f32);
    let max =
        [0, 1, 2].map(|i| (t[i] + s[i] * ((lo[i] as f64 + dims[i] as f64 - 1.0) + 0.5)) as f32);
    Ok(DenseExtent {
        dims,
        data,
        min,
        max,
    })
}

/// A sparse grid of the dense values above `threshold` (raw voxel (i, j, k)
/// at index (i, j, k)), with the module convention's transform.
pub fn dense_to_sparse(d: &DenseExtent, threshold: f32) -> SparseGrid {
    let s = [0, 1, 2].map(|i| (d.max[i] as f64 - d.min[i] as f64) / d.dims[i] as f64);
    let t = [0, 1, 2].map(|i| d.min[i] as f64 + 0.5 * s[i]);
    let v = |a: [f64; 3]| Vec3::new(a[0] as f32, a[1] as f32, a[2] as f32);
    let xf = Affine3A::from_scale_rotation_translation(v(s), Quat::IDENTITY, v(t));
    let mut b = SparseGridBuilder::new();
    let [nx, ny, _] = d.dims;
    for (i, val) in d.data.iter().enumerate() {
        if *val > threshold {
            let p = [i % nx, i / nx % ny, i / (nx * ny)];
            b.set(p.map(|c| c as i32), *val);
        }
    }
    b.build(xf)
}

/// Do the conversion; returns the summary line and the warnings (an empty
/// grid is converted as empty space, and said).
pub fn convert(a: &ConvertArgs) -> Result<(String, Vec<String>)> {
    let mut warnings = Vec::new();
    let msg = convert_into(a, &mut warnings)?;
    Ok((msg, warnings))
}

fn convert_into(a: &ConvertArgs, warnings: &mut Vec<String>) -> Result<String> {
    let side = crate::import::raw::sidecar_path(&a.input);
    crate::fs::refuse_overwrite(&a.output, &[a.input.as_path(), side.as_path()])?;
    let (i, o) = (FileKind::of(&a.input), FileKind::of(&a.output));
    let usda = FileKind::Usd(UsdFormat::Usda);
    if a.frames.is_some() && (&i, &o) != (&FileKind::Vdb, &usda) {
        return Err(Error::setting(
            "frames",
            "applies to a VDB sequence → .usda",
        ));
    }
    if o == usda {
        for (given, flag) in [
            (a.grid.is_some(), "grid"),
            (a.compression.is_some(), "compression"),
            (a.threshold.is_some(), "threshold"),
        ] {
            if given {
                return Err(Error::setting(
                    flag,
                    "does not apply to a conversion to .usda",
                ));
            }
        }
    }
    if o != usda {
        for (given, flag) in [
            (a.up.is_some(), "up"),
            (a.meters_per_unit.is_some(), "meters-per-unit"),
        ] {
            if given {
                return Err(Error::setting(flag, "applies to a conversion to .usda"));
            }
        }
    }
    let units = a.stage_units()?;
    match (&i, &o) {
        (FileKind::Vdb, FileKind::Usd(UsdFormat::Usda)) => super::convert_usda::vdb_to_usda(&a.input, &a.output, a.frames.as_deref(), &units),
        (FileKind::Toml, FileKind::Usd(UsdFormat::Usda)) => {
            let root = super::asset_root(&a.input, &a.asset_root)?;
            super::convert_usda::scene_to_usda(&a.input, &a.output, &root, &units)
        }
        (FileKind::Vdb, FileKind::Raw) => {
            for (given, flag) in [
                (a.compression.is_some(), "compression"),
                (a.threshold.is_some(), "threshold"),
            ] {
                if given {
                    return Err(Error::setting(
                        flag,
                        "applies to raw → vdb only (a raw file stores every voxel)",
                    ));
                }
            }
            let r = crate::import::vdb::read_density(&a.input, a.grid.as_deref())?;
            warnings.extend(crate::import::vdb::empty_density(&a.input, &r));
            let d = sparse_to_dense(&r.grid, &a.input)?;
            crate::output::raw::write_raw(&a.output, d.dims, &d.data, d.min, d.max)?;
            Ok(format!(
                "wrote {} ({}x{}x{} f32) and {}, extent {:?} .. {:?}",
                a.output.display(),
                d.dims[0],
                d.dims[1],
                d.dims[2],
                raw::sidecar_path(&a.output).display(),
                d.min,
                d.max
            ))
        }
        (FileKind::Raw, FileKind::Vdb) => {
            let threshold = a.threshold.unwrap_or(0.0);
            if !(threshold.is_finite() && threshold >= 0.0) {
                return Err(Error::setting(
                    "threshold",
                    format!("must be finite and >= 0, got {threshold}"),
                ));
            }
            let spec = raw::read_sidecar(&a.input)?.ok_or_else(|| {
                Error::invalid(
                    raw::sidecar_path(&a.input),
                    "sidecar",
                    "missing: a .raw needs NAME.raw.json with at least dims",
                )
            })?;
            let r = raw::load_raw(&a.input, &spec, "sidecar")?;
            let d = DenseExtent {
                dims: [r.grid.nx, r.grid.ny, r.grid.nz],
                data: r.grid.data.to_vec(),
                min: r.min,
                max: r.max,
            };
            let g = dense_to_sparse(&d, threshold);
            if g.active_count() == 0 {
                // Empty space (a sim's first frame) is a valid, empty VDB.
                warnings.push(format!(
                    "{}: threshold: no voxel is above {threshold}; writing an empty grid (empty space)",
                    a.input.display()
                ));
            }
            let c = match a.compression.unwrap_or(CompressionArg::Zip) {
                CompressionArg::None => Compression::None,
                CompressionArg::Zip => Compression::Zip,
            };
            let name = a.grid.as_deref().unwrap_or("density");
            write_vdb(&a.output, name, &g, c)?;
            Ok(format!(
                "wrote {} (grid {name:?}, {} active voxels of {})",
                a.output.display(),
                g.active_count(),
                d.data.len()
            ))
        }
        (i, o) => Err(Error::invalid(
            if matches!(i, FileKind::Vdb | FileKind::Raw | FileKind::Toml) {
                &a.output
            } else {
                &a.input
            },
            "extension",
            format!("cannot convert .{} to .{}: supported are .vdb → .raw, .raw → .vdb, .vdb → .usda and .toml → .usda", i.extension(), o.extension()),
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Raw voxel centres land on the VDB's integer voxel centres.
    #[test]
    fn voxel_centres_coincide() {
        let d = DenseExtent {
            dims: [4, 2, 5],
            data: (0..40).map(|i| i as f32 + 1.0).collect(),
            min: [-2.0, 1.0, 10.0],
            max: [2.0, 1.5, 12.5],
        };
        let g = dense_to_sparse(&d, 0.0);
        let c = g.index_to_world.transform_point3(Vec3::new(3.0, 1.0, 4.0));
        // min + (i + 0.5)·(max − min)/n for i = (3, 1, 4).
        let want = Vec3::new(-2.0 + 3.5, 1.0 + 1.5 * 0.25, 10.0 + 4.5 * 0.5);
        assert!((c - want).abs().max_element() < 1e-6, "{c} vs {want}");
        assert_eq!(g.voxel(3, 1, 4), 40.0);
        let back = sparse_to_dense(&g, Path::new("x.vdb")).unwrap();
        assert_eq!(back, d);
    }

    #[test]
    fn threshold_and_negative_scale() {
        let d = DenseExtent {
            dims: [3, 1, 1],
            data: vec![0.0, 0.25, 0.5],
            min: [0.0; 3],
            max: [3.0, 1.0, 1.0],
        };
        assert_eq!(dense_to_sparse(&d, 0.0).active_count(), 2);
        assert_eq!(dense_to_sparse(&d, 0.25).active_count(), 1);
        // The zero border is trimmed; the extent follows the kept voxels.
        let back = sparse_to_dense(&dense_to_sparse(&d, 0.0), Path::new("x")).unwrap();
        assert_eq!(
            (back.dims, back.min, back.max),
            ([2, 1, 1], [1.0, 0.0, 0.0], [3.0, 1.0, 1.0])
        );
        let mut g = dense_to_sparse(&d, 0.0);
        g.index_to_world.matrix3.x_axis.x = -1.0;
        let e = sparse_to_dense(&g, Path::new("neg.vdb")).unwrap_err();
        assert!(e.to_string().contains("neg.vdb: transform"), "{e}");
    }
}
