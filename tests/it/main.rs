//! murk's integration tests: one crate, one binary, one link step.
//!
//! Run them all with `cargo test --release` (or `--test it`); select by name
//! as libtest does: `cargo test --release --test it -- vdb_stream::`, or
//! `-- --exact vdb_stream::vec3_grids_match_openvdb`. The throughput probes
//! are ignored by default: `cargo test --release --test it -- --ignored
//! throughput`. Output is not captured (libtest-mimic cannot), so
//! `--nocapture` changes nothing and `--test-threads=1` keeps it in order.
//!
//! # Layout
//! One module per topic (`vdb_stream.rs`, `usd_read.rs`, …; the prefix names
//! the area, so `-- vdb_` runs the VDB tests) and [`support`], the shared
//! helpers: [`support::peers`] (what a test may need from outside the repo),
//! [`support::harness`] (the list and its runner), and helpers by subject
//! (`vdb`, `usd`, `gltf`, `farm`, `chandrasekhar`).
//!
//! # Adding a test
//! A test is a plain `fn name()` that panics on failure (no `#[test]`),
//! listed in its module's `tests()` with the peers it needs:
//!
//! ```text
//! pub(crate) fn tests() -> Vec<Test> {
//!     vec![
//!         trial!(closed_form_holds),                      // needs nothing
//!         trial!(matches_openvdb, Shared, PyOpenVdb),     // skipped without them
//!         trial!(throughput, Shared).ignored(),           // only with --ignored
//!     ]
//! }
//! ```
//!
//! A function left out of that list is dead code, which the build warns of
//! and CI's clippy (`-D warnings`) refuses. Inside the test, reach a peer
//! through [`support::need`] (`need(Peer::Usd)` gives the Python that has
//! usd-core), `support::shared_dir()` or `support::vdb::fixtures()`: each
//! checks that the test declared the peer. A test with a missing peer is
//! reported `ignored, skipped: needs …` and counted in the closing
//! `skipped: N tests — …` line; under `MURK_REQUIRE_PEERS=1` it fails. Never
//! probe a peer inside a test.
//!
//! `MURK_TEST_TIMES=N` ends the run with its N slowest tests (`.ci/run`
//! sets it): the suite's budget is CI's, so keep a new test small.
//!
//! A new module: `mod topic;` below and `topic::tests` in `main`'s list (a
//! module missing from the list is dead code too).
//!
//! # Porting a test file written for the old layout (`tests/topic.rs`)
//! 1. `git mv tests/topic.rs tests/it/topic.rs`; add `mod topic;` and
//!    `topic::tests` here.
//! 2. Drop `mod common;` (and `mod vdb_common;` …); `common::` becomes
//!    `support::`, `vdb_common::` `support::vdb::`, `usd_common::`
//!    `support::usd::`, `gltf_util::` `support::gltf::`, `farm_util::`
//!    `support::farm::`; add `use crate::support::{self, trial, Test};`.
//! 3. Delete each `#[test]` (and `#[ignore]`, which becomes `.ignored()`) and
//!    list the functions in `pub(crate) fn tests()`.
//! 4. For each skip (`let Some(d) = common::shared_dir() else { return };`,
//!    `peer_python(..)`, `have_pyopenvdb()`), declare the peer in `tests()`
//!    and take it unconditionally: `let d = support::shared_dir();`,
//!    `let py = need(Peer::OpenExr);`.
//! 5. `cargo clippy --all-targets -- -D warnings` (an unlisted function
//!    fails it), then `cargo test --release --test it -- topic::`.

mod bvh_accel;
mod camera_conventions;
mod camera_dof;
mod cli_convert;
mod cli_direct;
mod cli_errors;
mod cli_info;
mod cli_quiet;
mod cryptomatte_exr;
mod cryptomatte_render;
mod deep_exr;
mod deep_render;
mod diff_cli;
mod diff_golden;
mod dipole_materials;
mod dipole_near_field;
mod dipole_prepass;
mod dipole_slab;
mod exr_bytes;
mod exr_header_attrs;
mod exr_merge;
mod exr_peers;
mod exr_preview;
mod farm_jobs;
mod farm_tiles;
mod fuzz;
mod gltf_materials;
mod gltf_translucent_defaults;
mod golden_fire;
mod golden_mitsuba;
mod golden_quadrature;
mod golden_scenes;
mod levelset_files;
mod levelset_subsurface;
mod levelset_surface;
mod light_area;
mod light_bvh;
mod light_emissive;
mod light_groups;
mod light_linking;
#[cfg(feature = "usd")]
mod light_linking_usd;
mod light_rect_texture;
mod light_shaping;
mod light_sun;
mod mesh_gltf;
mod mesh_obj;
mod motion_blur;
#[cfg(feature = "usd")]
mod motion_instances;
mod motion_lights;
mod motion_meshes;
mod motion_vectors;
mod motion_volumes;
mod nanovdb;
mod nanovdb_bad_input;
mod pipeline_empty;
mod pipeline_fire;
mod render_blackbody;
mod render_cancel;
mod render_colour;
mod render_emission;
mod render_frames;
mod render_packets;
mod render_shadow_cache;
mod render_single;
mod render_step_scale;
mod robustness;
mod robustness_audit;
#[cfg(feature = "usd")]
mod robustness_usd;
mod robustness_wave3;
mod shadow_cache_budget;
mod step_defaults;
mod support;
#[cfg(feature = "usd")]
mod usd_frames;
#[cfg(feature = "usd")]
mod usd_prims;
#[cfg(feature = "usd")]
mod usd_read;
#[cfg(feature = "usd")]
mod usd_stage;
#[cfg(feature = "usd")]
mod usd_stage_cli;
#[cfg(feature = "usd")]
mod usd_write;
#[cfg(feature = "usd")]
mod usd_write_motion;
#[cfg(feature = "usd")]
mod usd_write_vdb;
mod vdb_fuzz;
mod vdb_import;
mod vdb_openvdb;
mod vdb_sparse;
mod vdb_stream;
mod vdb_write;
mod velocity_shadows;
mod volpath_emitters;
mod volpath_env;
mod volpath_furnace;
mod volpath_light_pick;
mod volpath_light_strategy;
mod volpath_many;
mod volpath_mitsuba;
mod volpath_semi_infinite;
mod volpath_single;
mod volpath_subsurface;
mod volpath_transmittance;

fn main() {
    support::harness::main(&[
        bvh_accel::tests,
        camera_conventions::tests,
        camera_dof::tests,
        motion_blur::tests,
        motion_lights::tests,
        #[cfg(feature = "usd")]
        motion_instances::tests,
        motion_meshes::tests,
        motion_vectors::tests,
        velocity_shadows::tests,
        motion_volumes::tests,
        cli_convert::tests,
        cli_direct::tests,
        cli_errors::tests,
        cli_info::tests,
        cli_quiet::tests,
        cryptomatte_exr::tests,
        cryptomatte_render::tests,
        deep_exr::tests,
        deep_render::tests,
        diff_cli::tests,
        diff_golden::tests,
        dipole_materials::tests,
        dipole_near_field::tests,
        dipole_prepass::tests,
        dipole_slab::tests,
        exr_bytes::tests,
        exr_header_attrs::tests,
        exr_merge::tests,
        exr_peers::tests,
        exr_preview::tests,
        farm_jobs::tests,
        farm_tiles::tests,
        fuzz::tests,
        gltf_materials::tests,
        gltf_translucent_defaults::tests,
        golden_fire::tests,
        golden_mitsuba::tests,
        golden_quadrature::tests,
        golden_scenes::tests,
        levelset_files::tests,
        levelset_subsurface::tests,
        levelset_surface::tests,
        light_area::tests,
        light_bvh::tests,
        light_emissive::tests,
        light_rect_texture::tests,
        light_shaping::tests,
        light_sun::tests,
        light_groups::tests,
        light_linking::tests,
        #[cfg(feature = "usd")]
        light_linking_usd::tests,
        mesh_gltf::tests,
        mesh_obj::tests,
        nanovdb::tests,
        nanovdb_bad_input::tests,
        pipeline_empty::tests,
        pipeline_fire::tests,
        render_blackbody::tests,
        render_cancel::tests,
        render_colour::tests,
        render_emission::tests,
        render_frames::tests,
        render_packets::tests,
        render_shadow_cache::tests,
        shadow_cache_budget::tests,
        step_defaults::tests,
        render_single::tests,
        render_step_scale::tests,
        robustness::tests,
        robustness_audit::tests,
        #[cfg(feature = "usd")]
        robustness_usd::tests,
        robustness_wave3::tests,
        #[cfg(feature = "usd")]
        usd_frames::tests,
        #[cfg(feature = "usd")]
        usd_prims::tests,
        #[cfg(feature = "usd")]
        usd_read::tests,
        #[cfg(feature = "usd")]
        usd_stage::tests,
        #[cfg(feature = "usd")]
        usd_stage_cli::tests,
        #[cfg(feature = "usd")]
        usd_write::tests,
        #[cfg(feature = "usd")]
        usd_write_vdb::tests,
        #[cfg(feature = "usd")]
        usd_write_motion::tests,
        vdb_fuzz::tests,
        vdb_import::tests,
        vdb_openvdb::tests,
        vdb_sparse::tests,
        vdb_stream::tests,
        vdb_write::tests,
        volpath_emitters::tests,
        volpath_env::tests,
        volpath_furnace::tests,
        volpath_light_pick::tests,
        volpath_light_strategy::tests,
        volpath_many::tests,
        volpath_mitsuba::tests,
        volpath_semi_infinite::tests,
        volpath_single::tests,
        volpath_subsurface::tests,
        volpath_transmittance::tests,
    ]);
}
