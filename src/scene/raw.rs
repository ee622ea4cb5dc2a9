//! A raw voxel grid's layout as a sidecar `NAME.raw.json` or a scene file's
//! inline keys give it (read by `import::raw`).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum RawDtype {
    #[default]
    F32,
    F16,
    U8,
    U16,
}

impl RawDtype {
    pub fn size(self) -> usize {
        match self {
            RawDtype::F32 => 4,
            RawDtype::F16 | RawDtype::U16 => 2,
            RawDtype::U8 => 1,
        }
    }
}

#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum ByteOrder {
    #[default]
    Little,
    Big,
}

/// Which axis varies fastest in the file: `xyz` (x fastest, pbrt's order)
/// or `zyx` (z fastest, C order of a numpy `[x][y][z]` array).
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum AxisOrder {
    #[default]
    Xyz,
    Zyx,
}

/// The sidecar's keys; everything but `dims` is optional.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RawSpec {
    pub dims: Option<[i64; 3]>,
    pub dtype: Option<RawDtype>,
    pub byte_order: Option<ByteOrder>,
    pub axis_order: Option<AxisOrder>,
    /// World extent of the grid (the unit cube when absent).
    pub min: Option<[f32; 3]>,
    pub max: Option<[f32; 3]>,
}

impl RawSpec {
    /// `self`'s keys where set, else `base`'s (inline keys override the sidecar).
    pub fn over(&self, base: &RawSpec) -> RawSpec {
        RawSpec {
            dims: self.dims.or(base.dims),
            dtype: self.dtype.or(base.dtype),
            byte_order: self.byte_order.or(base.byte_order),
            axis_order: self.axis_order.or(base.axis_order),
            min: self.min.or(base.min),
            max: self.max.or(base.max),
        }
    }
}

/// The sidecar path of a raw file: `NAME.raw` → `NAME.raw.json`.
pub fn sidecar_path(raw: &Path) -> PathBuf {
    let mut s = raw.as_os_str().to_owned();
    s.push(".json");
    PathBuf::from(s)
}
