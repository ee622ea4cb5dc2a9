//! One grid buffer's header: `GridData` (672 bytes: magic, checksum,
//! version, flags, name, the affine `Map`, world box, voxel size, class,
//! type, blind data; murk takes the name from the file's metadata) and `TreeData` (64 bytes: the byte offsets of the
//! first leaf, lower, upper and root node, node and tile counts, the
//! active voxel count), as NanoVDB.h lays them out.

use glam::{DAffine3, DMat3, DVec3};

use super::bytes::{c_string, Bytes, R};
use super::layout::{GridType, Layout};
use super::version::{Version, MAGIC_GRID, MAGIC_NUMB};

/// `sizeof(GridData) + sizeof(TreeData)`.
pub const HEADER_BYTES: u64 = 672 + 64;
/// Where `TreeData` starts (the tree's offsets are relative to it).
pub const TREE: u64 = 672;
/// `GridFlags::IsBreadthFirst`: nodes laid out level by level.
pub const BREADTH_FIRST: u32 = 1 << 5;

#[derive(Clone, Debug)]
pub struct Header {
    pub checksum: u64,
    pub version: Version,
    pub flags: u32,
    /// `Map::mMatD` and `mVecD`: index → world, in double precision.
    pub index_to_world: DAffine3,
    pub class: u32,
    /// The stored number and what it means (None: not a NanoVDB type).
    pub type_id: u32,
    pub grid_type: Option<GridType>,
    /// `TreeData`: offsets from `TREE` to the first leaf, lower, upper node
    /// and the root (0: none of that level).
    pub node_offset: [i64; 4],
    pub node_count: [u32; 3],
    pub voxel_count: u64,
}

impl Header {
    /// The node layout of a type murk walks, else an error naming it.
    pub fn layout(&self) -> R<Layout> {
        self.grid_type.and_then(GridType::layout).ok_or_else(|| {
            format!(
                "type: {} ({}) cannot be read by murk",
                self.type_name(),
                self.type_id
            )
        })
    }

    pub fn type_name(&self) -> String {
        match self.grid_type {
            Some(t) => t.name().to_string(),
            None => format!("unknown type {}", self.type_id),
        }
    }

    /// Where the root node is, inside the buffer.
    pub fn root(&self, b: &Bytes) -> R<u64> {
        b.offset(TREE, self.node_offset[3], "tree: root offset")
    }
}

/// Parse and check the header of the grid buffer `b` (as long as
/// `mGridSize`, checked).
pub fn parse(b: &Bytes) -> R<Header> {
    b.slice(0, HEADER_BYTES, "grid header")?;
    let magic = b.u64(0, "grid magic")?;
    if magic != MAGIC_NUMB && magic != MAGIC_GRID {
        return Err(format!(
            "grid magic: {magic:#018x} is not \"NanoVDB0\" or \"NanoVDB1\""
        ));
    }
    let version = Version(b.u32(16, "grid version")?);
    version.check("grid version")?;
    let flags = b.u32(20, "grid flags")?;
    let grid_size = b.u64(32, "grid size")?;
    if grid_size != b.len() {
        return Err(format!(
            "grid size: the header says {grid_size} bytes, the file holds {} for it",
            b.len()
        ));
    }
    c_string(b.slice(40, 256, "grid name")?, "grid name")?;
    let f = |i: u64| b.f64(i, "grid map");
    // Map::set stores mat[j][i] at 3i + j: row-major index → world.
    let m = (0..9).map(|i| f(384 + 8 * i)).collect::<R<Vec<f64>>>()?;
    let t = [f(528)?, f(536)?, f(544)?];
    let rows = DMat3::from_cols_array(&[m[0], m[3], m[6], m[1], m[4], m[7], m[2], m[5], m[8]]);
    let index_to_world = DAffine3 {
        matrix3: rows,
        translation: DVec3::from(t),
    };
    let class = b.u32(632, "grid class")?;
    let type_id = b.u32(636, "grid type")?;
    let tw = "tree header";
    let node_offset = [0, 1, 2, 3].map(|i| b.i64(TREE + 8 * i, tw).unwrap_or(0));
    let node_count = [0, 1, 2].map(|i| b.u32(TREE + 32 + 4 * i, tw).unwrap_or(0));
    let voxel_count = b.u64(TREE + 56, tw)?;
    Ok(Header {
        checksum: b.u64(8, "checksum")?,
        version,
        flags,
        index_to_world,
        class,
        type_id,
        grid_type: GridType::from_u32(type_id),
        node_offset,
        node_count,
        voxel_count,
    })
}
