//! Raw voxel grids written: headerless little-endian f32, x fastest, and
//! the sidecar `NAME.raw.json` that `import::raw` reads back.

use std::path::Path;

use crate::error::Result;
use crate::scene::raw::{sidecar_path, AxisOrder, ByteOrder, RawDtype, RawSpec};

/// Write dense values (x fastest) as f32 little endian plus a sidecar.
pub fn write_raw(
    path: &Path,
    dims: [usize; 3],
    data: &[f32],
    min: [f32; 3],
    max: [f32; 3],
) -> Result<()> {
    // Streamed: a 4 GB grid needs its 4 GB, not twice that.
    crate::fs::write_atomic_with(path, |w| {
        for chunk in data.chunks(1 << 16) {
            let bytes: Vec<u8> = chunk.iter().flat_map(|v| v.to_le_bytes()).collect();
            w.write_all(&bytes)?;
        }
        Ok(())
    })?;
    let spec = RawSpec {
        dims: Some(dims.map(|d| d as i64)),
        dtype: Some(RawDtype::F32),
        byte_order: Some(ByteOrder::Little),
        axis_order: Some(AxisOrder::Xyz),
        min: Some(min),
        max: Some(max),
    };
    let json = serde_json::to_string_pretty(&spec).expect("spec serialises");
    crate::fs::write_atomic(&sidecar_path(path), json.as_bytes())
}
