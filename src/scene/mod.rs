//! The scene IR: plain, validated data, no I/O and no rendering state.

pub mod light;
pub mod mesh;
pub mod settings;

pub use light::LightSettings;
pub use mesh::{Material, SubsurfaceSettings, TriangleMesh};
pub use settings::*;
