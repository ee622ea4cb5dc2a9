//! Shadow rays through a velocity field with its flow piecewise linear
//! along the ray (docs/dev/conventions.md#velocity): the shift s(x) =
//! W·v(x)·Δt of a lookup at x − s(x) is looked up at nodes along the ray
//! (`PreparedRegion::tau_nodes`, `volume/flow_nodes.rs`) and interpolated
//! between them, so a shadow ray pays a velocity lookup per node instead
//! of one per sample. It is exact for a uniform or affine velocity field
//! (a drift, a rigid turn) and otherwise biased by how much the flow bends
//! between nodes, so a probe against exact advected shadow rays, at random
//! points and times of the shutter, picks the coarsest spacing of
//! `NODE_VOXELS` within the shadow cache's `TOLERANCE` (the same
//! σs-weighted measure); where none is, shadow rays stay exact (`--stats`
//! says which). A shadow ray's node 0, at its origin, takes the shift the
//! camera march took there (`ShadowNodes`): the probe takes it the same
//! way, along a camera-like line through each probe point in a random
//! direction (`flow_nodes::camera_shift`).

use glam::Vec3A;
use rayon::prelude::*;

use crate::integrator::shadow_cache::{hash01, probe_error, probe_row, TOLERANCE};
use crate::light::Light;
use crate::math::{exp3, luminance, Ray};
use crate::volume::flow_nodes::{camera_shift, spacing_words, NodeChoice, ShadowNodes};
use crate::volume::{Instant, Medium, Shutter, Step};

/// Probe points (with σs > 0) and the candidates drawn to find them.
const PROBES: usize = 1024;
const CANDIDATES: usize = 16 * PROBES;
/// Stratified march offsets per probe, shared by both estimates.
const OFFSETS: usize = 4;

/// How single scattering's shadow rays cross velocity fields.
pub type FlowShadows = NodeChoice;

/// The coarsest nodes that keep `medium`'s velocity fields within
/// `TOLERANCE` towards `lights` over `shutter` (shadow step `step`).
pub fn choose_shadow_nodes(
    medium: &Medium,
    lights: &[Light],
    step: Step,
    shutter: Shutter,
) -> FlowShadows {
    if !medium.advects || lights.is_empty() || !shutter.is_open() {
        return FlowShadows::None;
    }
    NodeChoice::coarsest(TOLERANCE, |voxels| {
        probe(medium, lights, step, shutter, voxels)
    })
}

/// `--stats`' words for the shadow rays' choice (empty for `None`).
pub fn describe_shadows(f: &FlowShadows) -> String {
    let pct = |e: f32| e * 100.0;
    match *f {
        FlowShadows::None => String::new(),
        FlowShadows::Linear { err, voxels } => format!(
            "velocity shadows through the flow {} (probed error {:.3} % <= {:.3} %)",
            spacing_words(voxels),
            pct(err),
            pct(TOLERANCE)
        ),
        FlowShadows::Exact { err } => format!(
            "velocity shadows exact (the flow at nodes: probed error {:.3} % > {:.3} %)",
            pct(err),
            pct(TOLERANCE)
        ),
    }
}

/// The σs-weighted RMS of (piecewise − exact) transmittance, nodes
/// `voxels` apart, over the σs-weighted mean exact transmittance, at up to
/// `PROBES` points drawn in the medium's bounds where σs > 0 at a random
/// time of the shutter, each towards one light (the probe's index picks
/// it), both estimates over the same `OFFSETS` stratified offsets.
fn probe(medium: &Medium, lights: &[Light], step: Step, shutter: Shutter, voxels: f32) -> f32 {
    let Some(b) = medium.bounds else {
        return 0.0;
    };
    // The points first (a density lookup each), then their shadow rays.
    let point = |i: u64| {
        let key = 0x5f1e_u64 << 44 | i << 3;
        let u = Vec3A::new(hash01(key), hash01(key | 1), hash01(key | 2));
        let p = b.min + (b.max - b.min) * u;
        let frames = shutter.open + (shutter.close - shutter.open) * hash01(key | 3);
        let at = Instant::new(frames, shutter.fps);
        let w: f32 = medium
            .regions
            .iter()
            .map(|r| luminance(r.sigma_s_at(r.seen(p, at))))
            .sum();
        (w > 0.0).then_some((i, key, p, at, w))
    };
    let points: Vec<_> = (0..CANDIDATES as u64)
        .filter_map(point)
        .take(PROBES)
        .collect();
    let rows: Vec<(f64, f64, f64)> = points
        .into_par_iter()
        .filter_map(|(i, key, p, at, w)| {
            let light = &lights[i as usize % lights.len()];
            let (wi, dist) = if light.is_delta() {
                let ls = light.sample_li(p);
                (ls.wi, ls.dist)
            } else {
                let ls = light.sample(p, (hash01(key | 4), hash01(key | 5)));
                (ls.wi, ls.dist)
            };
            if !(dist > 0.0) || wi == Vec3A::ZERO {
                return None;
            }
            let ray = Ray::new(p, wi);
            let nodes = ShadowNodes {
                voxels,
                origin: camera_origin(medium, p, at, key),
            };
            let (mut exact, mut linear) = (0.0f64, 0.0f64);
            for j in 0..OFFSETS {
                let o = (j as f32 + 0.5) / OFFSETS as f32;
                let tr = |nodes| {
                    let tau = medium.tau_nodes(&ray, at, (0.0, dist), step, o, nodes);
                    luminance(exp3(-tau)) as f64
                };
                exact += tr(None);
                linear += tr(Some(nodes));
            }
            let (exact, linear) = (exact / OFFSETS as f64, linear / OFFSETS as f64);
            Some(probe_row(w as f64, linear, exact))
        })
        .collect();
    probe_error(&rows)
}

/// The camera march's shift at the world point `p` at `at` as the render
/// hands it to the shadow ray from there (`MediumRay::flow_shift`: the
/// first region a camera ray crosses, here the first advecting region
/// holding `p`), along a line through `p` in a direction from `key`.
fn camera_origin(medium: &Medium, p: Vec3A, at: Instant, key: u64) -> Option<(usize, Vec3A)> {
    let (z, phi) = (
        1.0 - 2.0 * hash01(key | 6),
        std::f32::consts::TAU * hash01(key | 7),
    );
    let s = (1.0 - z * z).max(0.0).sqrt();
    let d = Vec3A::new(s * phi.cos(), s * phi.sin(), z);
    medium.regions.iter().enumerate().find_map(|(i, r)| {
        let q = r.frame_ray(&Ray::new(p, d), at).o;
        let inside = r.advects() && r.hit_extent.inside(r.to_volume.transform_point3a(q));
        inside
            .then(|| Some((i, camera_shift(r, p, d, at)?)))
            .flatten()
    })
}
