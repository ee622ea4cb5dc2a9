//! volpath's ratio-tracked transmittance over a dense grid's majorant
//! cells (`integrator/volpath/tracking/single_grid.rs`, Novák et al. 2014;
//! docs/dev/conventions.md#null-collision-tracking): the camera
//! transmittance AOV follows Beer's law through a uniform grid and a
//! linear ramp's closed form, within noise; and each majorant cell of a
//! dense grid holds the largest voxel of its padded box
//! (`MajorantGrid::dense`, the separable build).

use glam::Vec3A;

use crate::support::*;
use murk::scene::Scene;
use murk::volume::majorant::MajorantGrid;
use murk::volume::{DenseGrid, Density};

use crate::support::{trial, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(a_uniform_grid_follows_beers_law),
        trial!(a_ramp_follows_its_closed_form),
        trial!(dense_majorant_cells_hold_their_padded_boxes_max),
    ]
}

/// A box [−1, 1]³ of a dense n³ grid whose voxel (i, j, k) holds
/// `f(i, j, k)`, σa 0.4 and σs 1.6 at density 1, seen along +x by a
/// narrow camera (every ray crosses the box's 2 units in x, within 2e-5
/// of that length), with no light: the transmittance AOV is the camera
/// ray's ratio tracking.
fn box_scene(n: usize, f: impl Fn(usize, usize, usize) -> f32) -> murk::scene::Scene {
    let mut s = scene(
        r#"
[camera]
from = [-3, 0, 0]
to = [0, 0, 0]
fov = 0.5
handedness = "right"
[film]
width = 4
height = 4
[integrator]
kind = "volpath"
max_depth = 4
[[volume]]
kind = "homogeneous"
min = [-1, -1, -1]
max = [1, 1, 1]
sigma_a = [0.4, 0.4, 0.4]
sigma_s = [1.6, 1.6, 1.6]
"#,
    );
    s.volumes[0].density = Density::Dense(grid([n; 3], f));
    s
}

/// The grid of `dims` whose voxel (i, j, k) holds `f(i, j, k)` (x fastest).
fn grid(dims: [usize; 3], f: impl Fn(usize, usize, usize) -> f32) -> DenseGrid {
    let mut data = Vec::with_capacity(dims.iter().product());
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                data.push(f(i, j, k));
            }
        }
    }
    DenseGrid::new(dims, data, "test").unwrap()
}

/// The camera transmittance AOV of every pixel (grey: its y channel).
fn transmittances(scene: &Scene, spp: u32, seed: u64) -> Vec<f64> {
    let film = render_scene(scene, spp, seed, None);
    film.pixels
        .iter()
        .map(|p| p.transmittance.y as f64)
        .collect()
}

/// The image's mean transmittance is `want` within noise (4 standard
/// errors across pixels, and the rays' obliquity), and not by luck of a
/// noiseless estimate: the noise is well below the value.
fn check(scene: &Scene, want: f64, what: &str) {
    let (m, e) = mean_and_error(&transmittances(scene, 2048, 7));
    assert!(
        (m - want).abs() < 4.0 * e + 1e-4 * want,
        "{what}: {m} ± {e} vs e^-τ = {want}"
    );
    assert!(e < 0.02 * want, "{what}: noise {e} of {want}");
}

/// Density 0.7 everywhere: homogeneous Beer's law, e^(−σt·0.7·2), through
/// the majorant cells' tentative collisions.
fn a_uniform_grid_follows_beers_law() {
    check(
        &box_scene(16, |_, _, _| 0.7),
        (-2.0f64 * 0.7 * 2.0).exp(),
        "uniform",
    );
}

/// Density a + b·i along x (0.2 to 1.0): trilinear lookups follow the
/// ramp between the voxel centres and clamp to the border voxels in the
/// half voxels outside them, so with v = (x + 1)/2·n − ½ the optical depth
/// across the box is σt·(2/n)·∫ a + b·clamp(v, 0, n − 1) dv over
/// [−½, n − ½] = σt·(2a + b·(n − 1)).
fn a_ramp_follows_its_closed_form() {
    let n = 32;
    let (a, b) = (0.2f64, 0.8 / (n - 1) as f64);
    let scene = box_scene(n, |i, _, _| (a + b * i as f64) as f32);
    check(
        &scene,
        (-2.0 * (2.0 * a + b * (n - 1) as f64)).exp(),
        "ramp",
    );
}

/// A lumpy 37×29×21 grid (cells of 8 voxels, the last ones partial): every
/// cell of `MajorantGrid::of` holds exactly the largest voxel of its box
/// padded by a voxel (clamped to the grid), as `DenseGrid::max_in` gives.
fn dense_majorant_cells_hold_their_padded_boxes_max() {
    let g = grid([37, 29, 21], |i, j, k| {
        let p = Vec3A::new(i as f32, j as f32, k as f32);
        (p.x * 0.37).sin().abs() * (p.y * 0.21 + p.z * 0.13).cos().abs()
    });
    let m = MajorantGrid::of(&Density::Dense(g.clone())).unwrap();
    let d = m.dims();
    assert_eq!(d, [5, 4, 3]);
    let mut i = 0;
    for cz in 0..d[2] {
        for cy in 0..d[1] {
            for cx in 0..d[0] {
                let c = [cx, cy, cz];
                let lo = c.map(|v| v * 8 - 1);
                let hi = c.map(|v| v * 8 + 9);
                let want = g.max_in(lo, hi);
                assert_eq!(m.cell_max(i).to_bits(), want.to_bits(), "cell {c:?}");
                i += 1;
            }
        }
    }
}
