//! Rendering: `prepare` builds what rendering needs from the IR once
//! (`Prepared`: the camera, the `World`, the integrator's state, the film's
//! extra-output setup), `settings` holds the per-render flags, and `tiles`
//! splits the data window into tiles, runs them on rayon and calls the
//! integrator per pixel sample (`integrator::li`).
//!
//! - `prepare`: `Prepared`.
//! - `settings`: `RenderSettings`, `crop_window`.
//! - `tiles`: `render`, `render_with`, `sample_pixel`, `RenderStats`.
//! - `packets`: a pixel's samples as packets where the kernel allows it.
//! - `work`: the work estimate before anything is built.

pub mod packets;
pub mod prepare;
pub mod settings;
pub mod tiles;
pub mod work;

pub use crate::integrator::li;
pub use prepare::Prepared;
pub use settings::{crop_window, RenderSettings};
pub use tiles::{render, render_cancellable, render_with, sample_pixel, RenderStats};
