//! Raw voxel grids: a headerless binary file plus a sidecar `NAME.raw.json`
//! (or the same keys inline in the scene file).
//!
//! Defaults follow pbrt's density arrays: f32, little endian, x fastest, and
//! the unit cube as extent. Integer types are normalised to [0, 1].

use std::path::Path;

use crate::error::{Error, Result};
/// Old path of the writer (tests/it); the writer is `output::raw`.
pub use crate::output::raw::write_raw;
pub use crate::scene::raw::{sidecar_path, AxisOrder, ByteOrder, RawDtype, RawSpec};
use crate::volume::DenseGrid;

/// The sidecar next to `raw`, if there is one.
pub fn read_sidecar(raw: &Path) -> Result<Option<RawSpec>> {
    let p = sidecar_path(raw);
    if !p.exists() {
        return Ok(None);
    }
    let text = crate::fs::read_text(&p)?;
    serde_json::from_str(&text)
        .map(Some)
        .map_err(|e| Error::invalid(&p, "sidecar", e.to_string()))
}

/// A loaded raw grid: dense values (x fastest) and its extent.
#[derive(Clone, Debug)]
pub struct RawGrid {
    pub grid: DenseGrid,
    pub min: [f32; 3],
    pub max: [f32; 3],
}

impl RawGrid {
    /// The warning for a raw grid of all zeros (empty space), if it is one.
    pub fn empty_warning(&self, path: &Path) -> Option<String> {
        let v = &self.grid.data;
        v.iter().all(|x| *x == 0.0).then(|| {
            format!(
                "{}: all {} values are 0; rendering empty space",
                path.display(),
                v.len()
            )
        })
    }
}

/// Read `path` as described by `spec` (already merged with the sidecar).
/// `field` names the scene-file field for errors (`volume[0].density`).
pub fn load_raw(path: &Path, spec: &RawSpec, field: &str) -> Result<RawGrid> {
    let want = check_size(path, spec, field)?;
    let bytes = crate::fs::read_capped(path, want)?;
    load_raw_from(path, &bytes, spec, field)
}

/// The bytes `spec`'s dims and dtype need, checked against the file's size
/// before it is read (a 1 GiB file for 8³ voxels is refused unread).
pub fn check_size(path: &Path, spec: &RawSpec, field: &str) -> Result<u64> {
    let dims = checked_dims(path, spec, field)?;
    let want = dims.iter().product::<usize>() as u64 * spec.dtype.unwrap_or_default().size() as u64;
    let len = crate::fs::regular_file(path)?;
    if len != want {
        return Err(size_error(
            path,
            field,
            dims,
            spec.dtype.unwrap_or_default(),
            want,
            len,
        ));
    }
    Ok(want)
}

fn size_error(
    path: &Path,
    field: &str,
    dims: [usize; 3],
    dtype: RawDtype,
    want: u64,
    len: u64,
) -> Error {
    Error::invalid(
        path,
        format!("{field}.dims"),
        format!("dims {dims:?} of {dtype:?} need {want} bytes, the file has {len}"),
    )
}

/// `spec.dims`, present, positive and within `limits::MAX_DENSE_VOXELS`.
fn checked_dims(path: &Path, spec: &RawSpec, field: &str) -> Result<[usize; 3]> {
    let dims = spec.dims.ok_or_else(|| {
        Error::invalid(
            path,
            format!("{field}.dims"),
            "missing (give it inline or in the .raw.json sidecar)",
        )
    })?;
    if dims.iter().any(|d| *d <= 0) {
        return Err(Error::invalid(
            path,
            format!("{field}.dims"),
            format!("must be positive, got {dims:?}"),
        ));
    }
    let max = crate::limits::MAX_DENSE_VOXELS as i64;
    if dims.iter().any(|d| *d > 1 << 16)
        || dims
            .iter()
            .try_fold(1i64, |a, &d| a.checked_mul(d))
            .is_none_or(|n| n > max)
    {
        return Err(Error::invalid(
            path,
            format!("{field}.dims"),
            format!("{dims:?} is too large (at most 65536 per axis, 2^30 voxels)"),
        ));
    }
    Ok(dims.map(|d| d as usize))
}

/// `load_raw` of a file already in memory (`path` names it in errors).
pub fn load_raw_from(path: &Path, bytes: &[u8], spec: &RawSpec, field: &str) -> Result<RawGrid> {
    let dims = checked_dims(path, spec, field)?;
    let dtype = spec.dtype.unwrap_or_default();
    let n = dims[0] * dims[1] * dims[2];
    let want = n * dtype.size();
    if bytes.len() != want {
        return Err(size_error(
            path,
            field,
            dims,
            dtype,
            want as u64,
            bytes.len() as u64,
        ));
    }
    let big = spec.byte_order.unwrap_or_default() == ByteOrder::Big;
    let values: Vec<f32> = match dtype {
        RawDtype::F32 => bytes
            .chunks_exact(4)
            .map(|c| {
                let a = [c[0], c[1], c[2], c[3]];
                if big {
                    f32::from_be_bytes(a)
                } else {
                    f32::from_le_bytes(a)
                }
            })
            .collect(),
        RawDtype::F16 | RawDtype::U16 => bytes
            .chunks_exact(2)
            .map(|c| {
                let a = [c[0], c[1]];
                let bits = if big {
                    u16::from_be_bytes(a)
                } else {
                    u16::from_le_bytes(a)
                };
                if dtype == RawDtype::F16 {
                    half::f16::from_bits(bits).to_f32()
                } else {
                    bits as f32 / u16::MAX as f32
                }
            })
            .collect(),
        RawDtype::U8 => bytes.iter().map(|b| *b as f32 / 255.0).collect(),
    };
    let values = match spec.axis_order.unwrap_or_default() {
        AxisOrder::Xyz => values,
        AxisOrder::Zyx => {
            // File index x·ny·nz + y·nz + z → murk's z·nx·ny + y·nx + x.
            let [nx, ny, nz] = dims;
            let mut out = vec![0f32; n];
            for x in 0..nx {
                for y in 0..ny {
                    for z in 0..nz {
                        out[(z * ny + y) * nx + x] = values[(x * ny + y) * nz + z];
                    }
                }
            }
            out
        }
    };
    let grid = DenseGrid::new(dims, values, field).map_err(|e| e.in_file(path))?;
    let min = spec.min.unwrap_or([0.0; 3]);
    let max = spec.max.unwrap_or([1.0; 3]);
    if (0..3).any(|i| !(max[i] > min[i]) || !min[i].is_finite() || !max[i].is_finite()) {
        return Err(Error::invalid(
            path,
            format!("{field}.min"),
            format!("extent must have min < max, got {min:?}..{max:?}"),
        ));
    }
    Ok(RawGrid { grid, min, max })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_all_dtypes_orders_and_checks_size() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("g.raw");
        // 2×1×2 grid, values v(x, z) = x + 2z.
        let xyz = [0.0f32, 1.0, 2.0, 3.0];
        std::fs::write(
            &p,
            xyz.iter().flat_map(|v| v.to_le_bytes()).collect::<Vec<_>>(),
        )
        .unwrap();
        let spec = RawSpec {
            dims: Some([2, 1, 2]),
            ..Default::default()
        };
        let g = load_raw(&p, &spec, "density").unwrap();
        assert_eq!(*g.grid.data, xyz);
        // Same data, z fastest, big-endian u16.
        let zyx = [0u16, 2, 1, 3].map(|v| v * 1000);
        std::fs::write(
            &p,
            zyx.iter().flat_map(|v| v.to_be_bytes()).collect::<Vec<_>>(),
        )
        .unwrap();
        let spec = RawSpec {
            dims: Some([2, 1, 2]),
            dtype: Some(RawDtype::U16),
            byte_order: Some(ByteOrder::Big),
            axis_order: Some(AxisOrder::Zyx),
            ..Default::default()
        };
        let g = load_raw(&p, &spec, "density").unwrap();
        let want: Vec<f32> = xyz.iter().map(|v| v * 1000.0 / 65535.0).collect();
        assert_eq!(*g.grid.data, *want);
        let err = load_raw(
            &p,
            &RawSpec {
                dims: Some([4, 4, 4]),
                ..Default::default()
            },
            "density",
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("256 bytes") && err.contains("has 8"), "{err}");
    }
}
