//! murk: a converter and renderer for participating media.
//!
//! Data flows one way: `import` turns files into the scene IR (`scene`),
//! `render::prepare` builds what rendering needs, `render` runs an
//! integrator per pixel sample into a `film::Film`, and `output` writes it.

// `!(a > b)` is how validation rejects NaN along with out-of-range values.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod accel;
pub mod animated_transform;
pub mod app;
pub mod bssrdf;
pub mod camera;
pub mod cli;
pub mod error;
pub mod film;
pub mod fs;
pub mod import;
pub mod integrator;
pub mod light;
pub mod limits;
pub mod math;
pub mod output;
pub mod phase;
pub mod render;
pub mod sampler;
pub mod scene;
pub mod sequence;
pub mod tools;
pub mod volume;
pub mod world;

/// RGB colour, linear, as three `f32` lanes (the fourth lane is padding).
pub type Rgb = glam::Vec3A;

// Old paths of the tools (tests, scripts).
pub use tools::{diff, farm, merge, preview};
