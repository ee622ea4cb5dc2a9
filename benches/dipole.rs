//! `cargo bench --bench dipole`: dipole pre-pass time and points/s, and Mo
//! queries/s of the octree (max_error 0.05) against brute force, for a
//! translucent unit sphere (Skimmilk at scale 10) under a point light with
//! about 10⁴ and 10⁵ irradiance samples.

use std::path::Path;
use std::time::Instant;

use glam::Vec3A;
use murk::import::scene_file::parse_scene;
use murk::render::Prepared;
use murk::sampler::Sampler;

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let gltf = root.join("fixtures/gltf/translucent_sphere.gltf");
    let threads = rayon::current_num_threads();
    // Points ≈ 0.6·4π/d²: d = 0.0275 gives ~10⁴, 0.0087 ~10⁵.
    for d in [0.0275f32, 0.0087] {
        let text = format!(
            r#"
[camera]
from = [0, 0, -4]
to = [0, 0, 0]
[film]
width = 8
height = 8
[integrator]
kind = "emission"
max_error = 0.05
min_sample_distance = {d}
[[light]]
kind = "point"
position = [3, 3, 1]
intensity = [12, 12, 12]
[[mesh]]
file = {gltf:?}
"#
        );
        let scene = parse_scene(&text, Path::new("bench.toml"), root).unwrap();
        let t = Instant::now();
        let prep = Prepared::new(&scene).unwrap();
        let total = t.elapsed().as_secs_f64();
        let dip = prep.dipole.as_ref().unwrap();
        let s = dip.stats;
        let n = dip.num_points();
        println!(
            "prepass d={d}: {n} points in {total:.3} s on {threads} threads ({:.0} points/s; poisson {:.3} s, irradiance {:.3} s, octree {:.3} s)",
            n as f64 / total,
            s.poisson_seconds,
            s.irradiance_seconds,
            s.octree_seconds
        );
        let g = &dip.groups[0];
        let mut sm = Sampler::for_domain(1, 2, 3);
        let queries: Vec<Vec3A> = (0..20_000)
            .map(|_| {
                let z = 1.0 - 2.0 * sm.next_1d();
                let phi = std::f32::consts::TAU * sm.next_1d();
                let r = (1.0 - z * z).sqrt();
                Vec3A::new(r * phi.cos(), r * phi.sin(), z)
            })
            .collect();
        let t = Instant::now();
        let mut acc = Vec3A::ZERO;
        for q in &queries {
            acc += g.octree.mo(*q, *q, &g.rd, 0.05);
        }
        let h = queries.len() as f64 / t.elapsed().as_secs_f64();
        let nb = 200;
        let t = Instant::now();
        let mut accb = Vec3A::ZERO;
        for q in &queries[..nb] {
            accb += g.octree.mo_brute_force(*q, *q, &g.rd);
        }
        let b = nb as f64 / t.elapsed().as_secs_f64();
        println!(
            "Mo at {n} points, one thread: octree {h:.0} queries/s, brute force {b:.0} queries/s ({:.0}x) [checksum {:.3} {:.3}]",
            h / b,
            acc.x,
            accb.x
        );
    }
}
