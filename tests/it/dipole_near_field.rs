//! Closed forms of the dipole's near-field estimator
//! (src/integrator/dipole/normalise.rs; docs/dev/conventions.md#hierarchical-evaluation):
//! uniform irradiance on a large plane gives E × Rd_total (Jensen et al.
//! 2001, eq. 5) at sparse and dense spacings; at the straight edge of a
//! uniformly lit half-plane, half of it (a radially symmetric kernel about a
//! line through its centre), and inside the edge the half-plane's integral;
//! a plane wave of irradiance gives the dipole's Hankel transform; uniform
//! irradiance on a sphere smaller than the window gives the kernel's
//! integral out to the sphere's diameter (Archimedes' hat-box theorem).

use glam::Vec3A;
use murk::bssrdf::DiffusionReflectance;
use murk::integrator::dipole::{poisson_points, IrradianceOctree, IrradiancePoint, PoissonParams};
use murk::math::simpson_weight;
use murk::sampler::Sampler;
use murk::scene::{Material, TriangleMesh};
use murk::Rgb;

use crate::support::{trial, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(uniform_plane_gives_e_times_total_reflectance),
        trial!(half_plane_edge_gives_half_and_the_half_plane_integral),
        trial!(plane_wave_irradiance_gives_the_dipoles_hankel_transform),
        trial!(small_sphere_gives_the_kernel_within_its_diameter),
    ]
}

/// σ's = 20, σa = 0.05–0.2 per unit: mean free path 0.05, diffusion
/// lengths 1/σtr = 0.58, 0.41, 0.29.
fn medium() -> DiffusionReflectance {
    DiffusionReflectance::new(Rgb::new(0.05, 0.1, 0.2), Rgb::splat(20.0), 1.3)
}

const E: Rgb = Rgb::new(1.0, 2.0, 0.5);

/// The square [-h, h]² in z = 0, normal +z: an open mesh, its border the
/// straight edge.
fn square(h: f32) -> TriangleMesh {
    TriangleMesh {
        name: "square".into(),
        positions: vec![[-h, -h, 0.0], [h, -h, 0.0], [h, h, 0.0], [-h, h, 0.0]],
        normals: vec![[0.0, 0.0, 1.0]; 4],
        indices: vec![[0, 1, 2], [0, 2, 3]],
        material: Material::Diffuse { color: [1.0; 3] },
        material_name: String::new(),
        material_extras: None,
        node_extras: None,
        emission: [0.0; 3],
    }
}

/// The square's points at spacing `d` lit by `e(p)`, as the renderer's
/// octree (softened, near-field estimator on).
fn lit(h: f32, d: f32, seed: u64, e: impl Fn(Vec3A) -> Rgb) -> IrradianceOctree {
    let params = PoissonParams {
        min_dist: d,
        max_rejections: 1000,
        area_samples_per_point: 64,
        ..PoissonParams::default()
    };
    let pts: Vec<IrradiancePoint> = poisson_points(&[&square(h)], &params, seed)
        .unwrap()
        .into_iter()
        .map(|s| IrradiancePoint {
            p: s.p,
            n: s.n,
            e: e(s.p),
            area: s.area,
        })
        .collect();
    let mut tree = IrradianceOctree::build(pts);
    tree.soften(&medium());
    tree
}

fn rel(a: Rgb, b: Rgb) -> f32 {
    ((a - b).abs() / b).max_element()
}

/// RMS and largest relative deviation of Mo from `expect(q)` over `queries`.
fn spread(tree: &IrradianceOctree, queries: &[Vec3A], expect: impl Fn(Vec3A) -> Rgb) -> (f32, f32) {
    let rd = medium();
    let (mut sq, mut max) = (0.0f32, 0.0f32);
    for &q in queries {
        let e = rel(tree.mo(q, Vec3A::Z, &rd, 0.05), expect(q));
        sq += e * e;
        max = max.max(e);
    }
    ((sq / queries.len() as f32).sqrt(), max)
}

fn random_queries(n: usize, half: f32, seed: u64) -> Vec<Vec3A> {
    let mut s = Sampler::for_domain(seed, 7, 0);
    (0..n)
        .map(|_| Vec3A::new(s.next_1d() - 0.5, s.next_1d() - 0.5, 0.0) * 2.0 * half)
        .collect()
}

/// Sparse (d = 10 mean free paths, about a diffusion length: the grain the
/// plain sum shows on square metres of wax) and dense (one mean free path)
/// samples under uniform E, queries more than 8 diffusion lengths inside the
/// border. The estimator is exact for uniform E on a plane up to its far
/// field, the softened plain sum beyond the window's flat top (a few % of
/// Rd_total at d = 0.5, its quadrature noise a few % of that) and the
/// coverage (which must read the interior as covered): measured rms
/// 0.001 %, max 0.003 % sparse → 0.2 %, 0.5 %; rms 0.07 %, max 0.26 %
/// dense (its far field, the plain sum at d = 1 mfp, keeps some grain)
/// → 1 %, 2 %.
fn uniform_plane_gives_e_times_total_reflectance() {
    let expect = E * medium().total_reflectance();
    for (h, d, inner, tol_rms, tol_max) in [
        (15.0, 0.5, 10.0, 0.002, 0.005),
        (6.0, 0.05, 1.2, 0.01, 0.02),
    ] {
        let tree = lit(h, d, 3, |_| E);
        let (rms, max) = spread(&tree, &random_queries(100, inner, 1), |_| expect);
        println!("uniform plane, d {d}: rms {rms:.5}, max {max:.5}");
        assert!(
            rms < tol_rms && max < tol_max,
            "d {d}: rms {rms}, max {max}"
        );
    }
}

/// ∫ Rd dA over the half-plane whose edge is `delta` from the query (on
/// the query's side), by Simpson: Rd_total/2 + ∫₀^δ g(t) dt, g the kernel's
/// line integral at distance t.
fn half_plane_integral(rd: &DiffusionReflectance, delta: f64) -> Rgb {
    let line = |t: f64| -> [f64; 3] {
        let (n, y1) = (4000, 12.0);
        let h = y1 / n as f64;
        let mut s = [0f64; 3];
        for i in 0..=n {
            let y = i as f64 * h;
            let w = simpson_weight(i, n);
            let k = rd.rd((t * t + y * y) as f32);
            for c in 0..3 {
                s[c] += 2.0 * w * k[c] as f64 * h / 3.0;
            }
        }
        s
    };
    let n = 200;
    let h = delta / n as f64;
    let mut s = [0f64; 3];
    for i in 0..=n {
        let w = simpson_weight(i, n);
        let g = line(i as f64 * h);
        for c in 0..3 {
            s[c] += w * g[c] * h / 3.0;
        }
    }
    let half = rd.total_reflectance() * 0.5;
    half + Vec3A::new(s[0] as f32, s[1] as f32, s[2] as f32)
}

/// The straight edge x = h of a uniformly lit square: on the edge, Mo is
/// half of E × Rd_total; at a distance δ inside, the half-plane integral
/// (the plain sum's far field and a covered share of T, src/integrator/dipole/normalise.rs).
/// The window's covered fraction is known to ~1 % (Poisson-disk areas),
/// which places the edge to ~1 % of R and, through the kernel's share
/// c_K (softened by 0.2 R), errs on the edge by measured max 13 % (rms
/// 8 %) at 10 mean free paths' spacing, where the dipole's line integral
/// rises within a few zr ≪ d, and 5 % at one mean free path → 16 % and
/// 7 % (the estimator without the coverage: 2×). Inside the edge the
/// softened c_K errs by measured max 6 % and 10 % → 12 %; where the window
/// does not reach the edge, measured 0.2 % → 1 %.
fn half_plane_edge_gives_half_and_the_half_plane_integral() {
    let rd = medium();
    for (h, d, tol_edge) in [(15.0, 0.5, 0.16), (6.0, 0.05, 0.07)] {
        let tree = lit(h, d, 5, |_| E);
        let radius = tree.near_radius().unwrap();
        let mut worst = [0f32; 3];
        for (band, delta) in [0.0, 0.25, 0.5, 0.75, 1.25].into_iter().enumerate() {
            let delta = delta * radius;
            let expect = E * half_plane_integral(&rd, delta as f64);
            let queries: Vec<Vec3A> = (0..40)
                .map(|i| Vec3A::new(h - delta, (i as f32 / 39.0 - 0.5) * h, 0.0))
                .collect();
            let (rms, max) = spread(&tree, &queries, |_| expect);
            println!("edge, d {d}, δ {delta:.3} (R {radius:.3}): rms {rms:.4}, max {max:.4}");
            let slot = match band {
                0 => 0,
                4 => 2,
                _ => 1,
            };
            worst[slot] = worst[slot].max(max);
        }
        let [edge, ramp, inner] = worst;
        assert!(edge < tol_edge, "d {d}: on the edge {edge}");
        assert!(ramp < 0.12, "d {d}: inside the edge {ramp}");
        assert!(inner < 0.01, "d {d}: beyond the window {inner}");
    }
}

/// E(x, y) = E₀·(1 + ½ sin(kx·x) cos(ky·y)): the sum of two plane waves of
/// wavenumber k = |(kx, ky)|, each taken by the dipole with its Hankel
/// transform ∫ Rd(r) J₀(kr) 2πr dr = α′/2·(e^(−zr·β) + e^(−zv·β)),
/// β = √(σtr² + k²) (Jensen et al. 2001, eq. 4, with the Sommerfeld
/// integral ∫ e^(−σd)/d J₀(kr) r dr = e^(−zβ)/β differentiated in z), so
/// Mo = E₀·(Rd_total + ½ sin(kx·x) cos(ky·y)·R̂d(k)) on an infinite plane.
fn plane_wave(rd: &DiffusionReflectance, k: [f32; 2], q: Vec3A) -> Rgb {
    let kk = k[0] * k[0] + k[1] * k[1];
    let beta = (rd.sigma_tr * rd.sigma_tr + Rgb::splat(kk)).sqrt();
    let exp = |v: Rgb| Rgb::from_array(v.to_array().map(f32::exp));
    let hankel = rd.alpha_prime * 0.5 * (exp(-rd.zr * beta) + exp(-rd.zv * beta));
    E * (rd.total_reflectance() + 0.5 * (k[0] * q.x).sin() * (k[1] * q.y).cos() * hankel)
}

/// Irradiance varying over the plane against its closed form, with the
/// plain sum beside it. At one mean free path's spacing (d = 0.05, the
/// kernel many spacings wide; k = 1.5, wavelength 4 diffusion lengths) the
/// plain sum still has its quadrature grain (measured max 7.8 % → 12 %)
/// and the estimator tends to it without the grain (measured max 1.1 %
/// → 2 %);
/// the limit of truly dense samples, where both agree within 0.5 %, is
/// `ratio_tends_to_the_plain_sum_when_dense` in
/// src/integrator/dipole/octree_tests.rs. At 10 mean free paths (d = 0.5)
/// with a wave long against the window (k = 0.15, wavelength 8 R), the
/// estimator's linear fit over the window holds it (measured max 0.15 %
/// → 0.5 %) where the plain sum is off by up to 47 %.
fn plane_wave_irradiance_gives_the_dipoles_hankel_transform() {
    let rd = medium();
    for (h, d, k, inner, tol, plain_tol) in [
        (3.0, 0.05, [1.3, 0.7], 0.5, 0.02, 0.12),
        (15.0, 0.5, [0.13, 0.07], 8.0, 0.005, 1.0),
    ] {
        let e = |p: Vec3A| E * (1.0 + 0.5 * (k[0] * p.x).sin() * (k[1] * p.y).cos());
        let tree = lit(h, d, 9, e);
        let mut plain = tree.clone();
        plain.plain_sum();
        let queries = random_queries(100, inner, 2);
        let (rms, max) = spread(&tree, &queries, |q| plane_wave(&rd, k, q));
        let (prms, pmax) = spread(&plain, &queries, |q| plane_wave(&rd, k, q));
        println!(
            "plane wave, d {d}: rms {rms:.5}, max {max:.5}; plain rms {prms:.5}, max {pmax:.5}"
        );
        assert!(max < tol, "d {d}: rms {rms}, max {max}");
        assert!(
            pmax < plain_tol && pmax > max,
            "d {d}: plain rms {prms}, max {pmax}"
        );
    }
}

/// UV sphere of radius `a` about the origin, `rings` rings, radial normals.
fn sphere(a: f32, rings: u32) -> TriangleMesh {
    let seg = 2 * rings;
    let (mut positions, mut normals, mut indices) = (Vec::new(), Vec::new(), Vec::new());
    for j in 0..=rings {
        let th = std::f32::consts::PI * j as f32 / rings as f32;
        for i in 0..=seg {
            let ph = std::f32::consts::TAU * i as f32 / seg as f32;
            let n = [th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()];
            positions.push(n.map(|c| c * a));
            normals.push(n);
        }
    }
    for j in 0..rings {
        for i in 0..seg {
            let v = j * (seg + 1) + i;
            indices.push([v, v + seg + 1, v + 1]);
            indices.push([v + 1, v + seg + 1, v + seg + 2]);
        }
    }
    TriangleMesh {
        name: "sphere".into(),
        positions,
        normals,
        indices,
        material: Material::Diffuse { color: [1.0; 3] },
        material_name: String::new(),
        material_extras: None,
        node_extras: None,
        emission: [0.0; 3],
    }
}

/// Uniform E on a sphere of radius a: the surface within 3D distance r of
/// a point on it has area πr² for r ≤ 2a (Archimedes), so Mo is E times
/// the kernel's integral out to the diameter, E·(Rd_total − ∫ beyond 2a)
/// (`DiffusionReflectance::rd_beyond`). Here the diffusion lengths
/// (0.29–0.58) exceed a = 0.15 and the window (8 to 16 spacings, up to
/// 0.64) is wider than the sphere, so the window holds only the near side
/// around each point, the covered area centred on it: read as an edge (the
/// half-plane alone) it made Mo 87 % too dark at d = 0.04; read as a
/// centred disc, measured max 2.7 % at d = 0.04 (110 points; the plain
/// softened sum: 2–4 %) and 0.8 % at 0.02 → 5 %.
fn small_sphere_gives_the_kernel_within_its_diameter() {
    let rd = medium();
    let a = 0.15f32;
    let expect = E * (rd.total_reflectance() - rd.rd_beyond(4.0 * a * a));
    let mesh = sphere(a, 48);
    for d in [0.04f32, 0.02] {
        let params = PoissonParams {
            min_dist: d,
            max_rejections: 1000,
            area_samples_per_point: 64,
            ..PoissonParams::default()
        };
        let pts: Vec<IrradiancePoint> = poisson_points(&[&mesh], &params, 11)
            .unwrap()
            .into_iter()
            .map(|s| IrradiancePoint {
                p: s.p,
                n: s.n,
                e: E,
                area: s.area,
            })
            .collect();
        let count = pts.len();
        let mut tree = IrradianceOctree::build(pts);
        tree.soften(&rd);
        let radius = tree.near_radius().unwrap();
        let mut s = Sampler::for_domain(5, 3, 0);
        let (mut sq, mut max) = (0.0f32, 0.0f32);
        let n = 200;
        for _ in 0..n {
            let z = 2.0 * s.next_1d() - 1.0;
            let ph = std::f32::consts::TAU * s.next_1d();
            let rho = (1.0 - z * z).max(0.0).sqrt();
            let nrm = Vec3A::new(rho * ph.cos(), rho * ph.sin(), z);
            let e = rel(tree.mo(nrm * a, nrm, &rd, 0.05), expect);
            sq += e * e;
            max = max.max(e);
        }
        let rms = (sq / n as f32).sqrt();
        println!("sphere a {a}, d {d} ({count} points, R {radius:.3}): rms {rms:.4}, max {max:.4}");
        assert!(
            radius > std::f32::consts::SQRT_2 * a,
            "the window must outgrow the sphere"
        );
        assert!(max < 0.05, "d {d}: rms {rms}, max {max}");
    }
}
