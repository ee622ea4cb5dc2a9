//! Writers: EXR images and OpenVDB grids.

pub mod exr;
pub mod vdb;
