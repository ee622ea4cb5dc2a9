//! The image and pipeline tools beside the renderer, one file per command
//! (as pbrt's `cmd/`): `diff` (idiff's comparison), `merge` (farm tiles into
//! one image), `preview` (a labelled PNG contact sheet) and `farm` (tile and
//! frame jobs for OpenJD, Slurm and Kubernetes).

pub mod diff;
pub mod farm;
pub mod merge;
pub mod preview;
