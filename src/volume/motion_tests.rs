//! Velocity blur's bounds: the per-cell majorant stays conservative under
//! a flow that varies over the grid, and rays clipped to the extent grown
//! only where the flow is miss no density.

use glam::{Affine3A, Vec3, Vec3A};

use super::*;
use crate::math::{Bounds3, Ray};
use crate::volume::{Density, MajorantGrid, Medium, Region, SparseGrid};
use crate::Rgb;

/// A xorshift stream in [0, 1).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f32 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 40) as f32 / (1u64 << 24) as f32
    }

    fn in_box(&mut self, b: &Bounds3) -> Vec3A {
        let u = Vec3A::new(self.next(), self.next(), self.next());
        b.min + (b.max - b.min) * u
    }
}

/// A lumpy 40³ cloud (voxel 0.1) with the velocity `v(p)` (p in [0, 1)³
/// over its box) on a grid of voxel 0.05 over the box grown by `margin`
/// voxels of it (0 where `v` is).
fn cloud_medium(margin: i32, v: fn(Vec3A) -> [f32; 3]) -> Medium {
    let density = SparseGrid::from_voxels(
        (0..40i32).flat_map(|x| {
            (0..40i32).flat_map(move |y| {
                (0..40i32).filter_map(move |z| {
                    let c = Vec3A::new(x as f32, y as f32, z as f32) - Vec3A::splat(20.0);
                    let lump = ((x * 7 + y * 3 + z * 5) % 11) as f32 / 11.0;
                    let d = (1.0 - c.length() / 18.0).max(0.0) * (0.5 + lump);
                    (d > 0.0).then_some(([x, y, z], d))
                })
            })
        }),
        Affine3A::from_scale(Vec3::splat(0.1)),
    );
    let n = 80 + 2 * margin;
    let to_vel = Affine3A::from_scale(Vec3::splat(0.05))
        * Affine3A::from_translation(Vec3::splat(1.0 - margin as f32));
    let vel = SparseVec3Grid::from_voxels(
        (0..n).flat_map(|x| {
            (0..n).flat_map(move |y| {
                (0..n).filter_map(move |z| {
                    let p = (Vec3A::new(x as f32, y as f32, z as f32) - margin as f32) / 80.0;
                    let w = v(p);
                    (w != [0.0; 3]).then_some(([x, y, z], w))
                })
            })
        }),
        to_vel,
    );
    let mut r = Region::homogeneous(density.default_extent(), Rgb::ONE, Rgb::ONE, Rgb::ZERO);
    r.density = Density::Sparse(density);
    r.to_world = Affine3A::from_rotation_translation(
        glam::Quat::from_rotation_y(0.7),
        Vec3::new(0.3, -0.2, 0.1),
    );
    r.motion.velocity = Some(Velocity::new(vel, 1.0, "vel".into()));
    let shutter = Shutter {
        open: -0.5,
        close: 0.5,
        fps: 24.0,
    };
    Medium::over(vec![r], Some(shutter))
}

/// Still over most of the cloud and fast, swirling, near one corner: up
/// to 6 density voxels over the shutter there.
fn swirl(p: Vec3A) -> [f32; 3] {
    let w = ((p.x - 0.6) * (p.y - 0.6)).max(0.0) / 0.16;
    [28.0 * (p.z - 0.5), -20.0 * (p.x - 0.7), 24.0 * p.y].map(|c| c * w)
}

fn swirl_medium() -> Medium {
    cloud_medium(0, swirl)
}

/// Every advected density lookup, at random points of the lookup-space
/// ray box and random times of the shutter, is at most its cell's
/// majorant (the DDA's clamped cell), and outside the box rays are
/// clipped to it reads 0; the per-cell majorant is nowhere wider than a
/// uniform dilation by the largest reach, and narrower somewhere.
#[test]
fn per_cell_majorants_bound_every_advected_lookup() {
    let medium = swirl_medium();
    let r = &medium.regions[0];
    let (m, mj) = (r.motion.as_deref().unwrap(), r.majorant.as_ref().unwrap());
    let to_lookup = r.region.density.lookup_space(&r.region.extent);
    let hit = r.hit_extent.transformed(&to_lookup);
    // Around the hit box by the largest reach on every side.
    let reach = m.reach_in(&r.to_lookup.matrix3);
    assert!(reach.max_element() > 3.0, "the flow moves lookups {reach}");
    let around = Bounds3::new(hit.min - reach - 2.0, hit.max + reach + 2.0);
    let dims = mj.dims();
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let (mut inside, mut positive) = (0, 0);
    for i in 0..60_000 {
        let x = rng.in_box(if i % 2 == 0 { &hit } else { &around });
        let at = Instant::new(rng.next() - 0.5, 24.0);
        let flow = m.flow_in(&r.from_lookup, &r.to_lookup.matrix3, at).unwrap();
        let d = r
            .region
            .density
            .at_lookup(&r.lookup_extent, m.advect_in(&flow, x));
        if !hit.inside(x) {
            assert_eq!(d, 0.0, "density {d} at {x} outside the ray box {hit:?}");
            continue;
        }
        inside += 1;
        positive += (d > 0.0) as u32;
        let c = mj.to_cell().transform_point3a(x).floor();
        let c = [0, 1, 2].map(|a| (c[a] as i32).clamp(0, dims[a] - 1));
        let k = ((c[2] * dims[1] + c[1]) * dims[0] + c[0]) as usize;
        assert!(
            d <= mj.cell_max(k),
            "density {d} at {x} over its majorant {}",
            mj.cell_max(k)
        );
    }
    assert!(inside > 20_000 && positive > 5_000, "{inside} {positive}");
    let mut uniform = MajorantGrid::of(&r.region.density).unwrap();
    uniform.dilate(reach);
    let n = (dims[0] * dims[1] * dims[2]) as usize;
    assert!((0..n).all(|k| mj.cell_max(k) <= uniform.cell_max(k)));
    let narrower = (0..n)
        .filter(|&k| mj.cell_max(k) < uniform.cell_max(k))
        .count();
    assert!(narrower * 4 > n, "{narrower} of {n} cells narrower");
}

/// Camera-ray samples of `medium` along 200 random rays at random times:
/// (got through `MediumRay`, exact advected σt, transmittance so far).
fn camera_samples(medium: &Medium, seed: u64) -> Vec<(f32, f32, f32)> {
    use crate::volume::MediumRay;
    let r = &medium.regions[0];
    let m = r.motion.as_deref().unwrap();
    let c = r.region.world_bounds();
    let mut rng = Rng(seed);
    let mut out = Vec::new();
    for _ in 0..200 {
        let p = rng.in_box(&c);
        let d = Vec3A::new(rng.next() - 0.5, rng.next() - 0.5, rng.next() - 0.5).normalize();
        let ray = Ray::new(p - 8.0 * d, d);
        let at = Instant::new(rng.next() - 0.5, 24.0);
        let mray = MediumRay::at(medium, &ray, at);
        let flow = m.flow_in(&r.from_lookup, &r.to_lookup.matrix3, at).unwrap();
        let lr = ray.transformed(&r.to_lookup);
        let (mut t, mut tau) = (6.0, 0.0f32);
        while t < 10.0 {
            let x = m.advect_in(&flow, lr.at(t));
            let want = r.sigma_t.x * r.region.density.at_lookup(&r.lookup_extent, x);
            let got = mray.sample(t, ray.at(t), false).0.x;
            out.push((got, want, (-tau).exp()));
            tau += want * 0.013;
            t += 0.013;
        }
    }
    out
}

/// The camera probe's measure over `camera_samples`: the
/// transmittance-weighted RMS error over the weighted mean.
fn weighted_error(s: &[(f32, f32, f32)]) -> f32 {
    let rows: Vec<_> = s
        .iter()
        .map(|&(got, want, tr)| crate::volume::probe::probe_row(tr as f64, got as f64, want as f64))
        .collect();
    crate::volume::probe::probe_error(&rows)
}

/// The flow's error at nodes `voxels` apart by the camera probe.
fn probed(medium: &Medium, voxels: f32) -> f32 {
    use crate::volume::flow_nodes::{probe, probe_lines};
    let r = &medium.regions[0];
    let shutter = Shutter {
        open: -0.5,
        close: 0.5,
        fps: 24.0,
    };
    probe(r, &probe_lines(r, shutter), voxels)
}

/// Camera rays' flow at nodes, the spacing the probe chose: an affine
/// flow (a drift over a grid wider than the cloud, a turn over a grid of
/// exactly the cloud's box, whose last voxel falls to zero) takes one
/// span per ray, within rounding of exact advection.
#[test]
fn camera_nodes_span_the_ray_through_an_affine_flow() {
    use crate::volume::flow_nodes::{CameraFlow, WHOLE};
    let drift = cloud_medium(12, |_| [14.0, -6.0, 9.0]);
    let turn = cloud_medium(0, |p| [20.0 * (p.z - 0.5), 3.0, -20.0 * (p.x - 0.5)]);
    for m in [&drift, &turn] {
        let CameraFlow::Linear { err, voxels } = m.regions[0].camera_flow else {
            panic!("{:?}", m.regions[0].camera_flow);
        };
        assert_eq!(voxels, WHOLE);
        assert!(err < 1e-4, "{err}");
        let s = camera_samples(m, 0x2545_f491_4f6c_dd1d);
        assert!(s.iter().filter(|x| x.1 > 0.0).count() > 1000);
        let worst = s.iter().map(|x| (x.0 - x.1).abs()).fold(0.0, f32::max);
        assert!(worst < 1e-3, "nodes off the exact lookups by {worst}");
    }
}

/// A swirl, fast in one corner: nodes 8 voxels apart miss the probe's
/// tolerance, 4 apart keep it, and the render takes those: on other rays
/// than the probe's they stay within twice its tolerance of exact
/// advection, and 8 apart would not have.
#[test]
fn camera_nodes_take_the_coarsest_spacing_the_probe_keeps() {
    use crate::volume::flow_nodes::{CameraFlow, CAMERA_TOLERANCE};
    let swirled = swirl_medium();
    let CameraFlow::Linear { err, voxels } = swirled.regions[0].camera_flow else {
        panic!("{:?}", swirled.regions[0].camera_flow);
    };
    assert_eq!(voxels, 4.0, "{err}");
    assert!(err <= CAMERA_TOLERANCE);
    let coarser = probed(&swirled, 8.0);
    assert!(coarser > CAMERA_TOLERANCE, "{coarser}");
    let got = weighted_error(&camera_samples(&swirled, 0x9e37_79b9_7f4a_7c15));
    assert!(got <= 2.0 * CAMERA_TOLERANCE, "{got} (probe {err})");
    assert!(got > 1e-4, "the swirl bends between nodes: {got}");
}

/// A flow that changes sign every two velocity voxels: every spacing
/// misses, and camera rays look the flow up exactly at every sample, bit
/// for bit what advecting each sample gives.
#[test]
fn camera_rays_stay_exact_where_every_spacing_misses() {
    use crate::volume::flow_nodes::CameraFlow;
    let wavy = cloud_medium(0, |p| {
        [30.0 * (p.y * std::f32::consts::PI * 40.0).sin(), 0.0, 0.0]
    });
    let flow = wavy.regions[0].camera_flow;
    assert!(matches!(flow, CameraFlow::Exact { .. }), "{flow:?}");
    let s = camera_samples(&wavy, 0x2545_f491_4f6c_dd1d);
    assert!(s.iter().filter(|x| x.1 > 0.0).count() > 1000);
    for (got, want, _) in s {
        assert_eq!(got.to_bits(), want.to_bits(), "{got} vs {want}");
    }
}
