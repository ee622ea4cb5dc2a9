//! OpenEXR written and read: the flat layered image (`flat`: beauty, AOVs,
//! light groups), its header (`header`), scanline blocks and compression
//! (`scanline`), reading a flat image back (`read`), deep images (`deep`,
//! their per-pixel samples `deep_pixel`) and Cryptomatte layers
//! (`cryptomatte`).

pub mod cryptomatte;
pub mod deep;
pub mod deep_pixel;
pub mod flat;
pub mod header;
pub mod read;
pub mod scanline;

pub use flat::*;
