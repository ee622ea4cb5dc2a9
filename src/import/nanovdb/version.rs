//! What marks NanoVDB bytes, file or grid buffer: the magic numbers and
//! the packed `Version` (NanoVDB.h), read by `file.rs` and `grid.rs` alike.

use super::bytes::R;

/// "NanoVDB0": files and grids before 32.6, files after it may use it too.
pub const MAGIC_NUMB: u64 = 0x3042_4456_6f6e_614e;
/// "NanoVDB1": grid buffers since 32.6.
pub const MAGIC_GRID: u64 = 0x3142_4456_6f6e_614e;
/// "NanoVDB2": files since 32.6.
pub const MAGIC_FILE: u64 = 0x3242_4456_6f6e_614e;
/// The ABI (and file format) murk reads: NanoVDB 32.x, OpenVDB 9 to 13.
pub const MAJOR: u32 = 32;
/// NanoVDB's `Version`: major (11 bits), minor (11) and patch (10).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct Version(pub u32);

impl Version {
    pub fn major(self) -> u32 {
        self.0 >> 21
    }
    pub fn minor(self) -> u32 {
        (self.0 >> 10) & 0x7ff
    }
    pub fn patch(self) -> u32 {
        self.0 & 0x3ff
    }
    pub fn of(major: u32, minor: u32, patch: u32) -> Version {
        Version(major << 21 | minor << 10 | patch)
    }
    /// Refused unless major 32 (the layout murk reads), with the advice
    /// NanoVDB's own reader gives.
    pub fn check(self, what: &str) -> R<()> {
        if self.major() == MAJOR {
            return Ok(());
        }
        Err(format!(
            "{what}: NanoVDB {self}; murk reads major version {MAJOR} (NanoVDB 32.x, OpenVDB 9 to 13): \
             convert the source again with a current nanovdb_convert"
        ))
    }
}

impl std::fmt::Display for Version {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(f, "{}.{}.{}", self.major(), self.minor(), self.patch())
    }
}
