//! A float grid as an importer read it (OpenVDB or NanoVDB): what the
//! frame cache (`grid_cache`) keeps and the scene assembly consumes.

use crate::scene::fire::Provenance;
use crate::volume::SparseGrid;

/// A float grid as read, with its name and what the file says about the
/// tool that wrote it.
#[derive(Clone)]
pub struct GridRead {
    pub grid: SparseGrid,
    /// The display name of the grid read (the only grid, when none was named).
    pub name: String,
    pub provenance: Provenance,
}
