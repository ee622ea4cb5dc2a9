//! Writers: EXR images (flat, deep, Cryptomatte layers), OpenVDB grids and
//! USD text layers.

pub mod exr;
// Old paths of the EXR modules (render/, tests).
pub use exr::{
    cryptomatte, deep, deep_pixel, header as exr_header, read as exr_read, scanline as exr_scanline,
};
pub mod raw;
pub mod usda;
pub mod vdb;

pub use crate::fs::{temp_file_beside, write_atomic, write_atomic_with};
