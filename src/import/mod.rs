//! Importers: each turns one file kind into IR values and nothing else.

pub mod gltf;
pub mod obj;
pub mod raw;
pub mod scene_file;
pub mod vdb;
