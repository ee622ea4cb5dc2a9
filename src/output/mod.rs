//! Writers: EXR images and OpenVDB grids.

pub mod exr;
pub mod exr_read;
pub mod vdb;
