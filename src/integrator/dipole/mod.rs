//! Dipole subsurface integrator (docs/references.md#the-lecture, "Subsurface scattering" and
//! "Three main components"; pbrt-v2's DipoleSubsurfaceIntegrator).
//!
//! `poisson` places the irradiance sample points on translucent meshes,
//! `prepass` lights them (direct lighting only, as the lecture in docs/references.md says), `octree`
//! clusters them for Jensen & Buhler 2002's hierarchical Mo (its near
//! samples a ratio and regression estimator, `normalise`) and `cache` stores a pre-pass
//! on disk so farm tiles of one frame share it.
//!
//! One deliberate difference from pbrt-v2: translucent meshes are grouped by
//! their resolved coefficients and each group gets its own points and octree,
//! so light never diffuses from a marble bust into a milk glass beside it and
//! each group's Rd is evaluated only over its own samples.
//!
//! A translucent level set joins a group as a mesh does: its points come
//! from its zero crossing's triangles (`isosurface`).

pub mod cache;
mod hash_grid;
pub mod isosurface;
pub mod normalise;
pub mod octree;
pub mod poisson;
pub mod prepass;

use std::f32::consts::FRAC_1_PI;
use std::path::Path;

use glam::Vec3A;

use crate::accel::Hit;
use crate::bssrdf::{fresnel_dielectric, resolve, DiffusionReflectance, SubsurfaceParams};
use crate::error::Result;
use crate::scene::{Material, Scene, TriangleMesh};
use crate::world::World;
use crate::Rgb;

pub use octree::{IrradianceOctree, IrradiancePoint};
pub use poisson::{poisson_points, PoissonParams, SurfacePoint};
pub use prepass::PrepassStats;

/// The point bound (`poisson::point_bound`) the derived min_sample_distance
/// is held to over all translucent surfaces together: the pre-pass cap
/// itself, whose check it therefore always passes. Dart throwing places
/// about POINTS_PER_AREA_D2·A/d² points, 0.6·π/8 ≈ 0.24 of the bound: about
/// 247 000 points on a surface too large for half a mean free path (the
/// pre-pass noise this leaves: `cargo bench --bench prepass_noise`).
pub const DERIVED_POINT_BOUND: f64 = crate::limits::MAX_PREPASS_POINTS as f64;
/// Dart throwing until 2000 rejections in a row fills a surface of area A
/// with about 0.6·A/d² points (measured: 0.60 on the slab test, 0.61 on the
/// sphere fixture).
pub const POINTS_PER_AREA_D2: f64 = 0.6;

/// The translucent meshes of one medium and their irradiance samples.
#[derive(Clone, Debug)]
pub struct Group {
    /// Name for messages: the first member's material (or mesh) name.
    pub name: String,
    pub params: SubsurfaceParams,
    pub rd: DiffusionReflectance,
    /// Minimum distance between this group's sample points.
    pub min_dist: f32,
    /// Surface ids of the members: indices in `Scene::meshes`, then the
    /// mesh count plus indices in `Scene::levelsets`.
    pub meshes: Vec<u32>,
    pub octree: IrradianceOctree,
}

/// Everything the dipole shading needs at render time.
#[derive(Clone, Debug)]
pub struct DipoleState {
    pub groups: Vec<Group>,
    /// `mesh_group[surface id]` = index into `groups`, `u32::MAX` when opaque.
    mesh_group: Vec<u32>,
    pub max_error: f32,
    /// The seed the points and their irradiance were made with.
    pub seed: u64,
    pub stats: PrepassStats,
}

/// The name a mesh's material goes by in messages.
fn material_name(m: &TriangleMesh) -> &str {
    if m.material_name.is_empty() {
        &m.name
    } else {
        &m.material_name
    }
}

/// The translucent surfaces' material names and materials by surface id:
/// the meshes, then the level sets (`accel::Accel`).
fn surfaces(scene: &Scene) -> impl Iterator<Item = (&str, &Material)> {
    let levelsets = scene.levelsets.iter().map(|l| {
        let name = if l.material_name.is_empty() {
            l.name.as_str()
        } else {
            l.material_name.as_str()
        };
        (name, &l.material)
    });
    scene
        .meshes
        .iter()
        .map(|m| (material_name(m), &m.material))
        .chain(levelsets)
}

/// Surface `id` as triangles: a mesh, or a level set's zero crossing.
pub fn surface_mesh(scene: &Scene, id: u32) -> std::borrow::Cow<'_, TriangleMesh> {
    match scene.meshes.get(id as usize) {
        Some(m) => std::borrow::Cow::Borrowed(m),
        None => std::borrow::Cow::Owned(isosurface::crossing_mesh(
            &scene.levelsets[id as usize - scene.meshes.len()],
        )),
    }
}

/// Groups without samples: translucent surfaces by resolved coefficients (in
/// order of first appearance), with each group's min_sample_distance.
/// Bad subsurface settings are errors naming the material.
pub fn plan_groups(scene: &Scene) -> Result<Vec<Group>> {
    let mut groups: Vec<Group> = Vec::new();
    for (i, (name, material)) in surfaces(scene).enumerate() {
        let Material::Subsurface(s) = material else {
            continue;
        };
        let params = resolve(s, name)?;
        match groups.iter_mut().find(|g| g.params == params) {
            Some(g) => g.meshes.push(i as u32),
            None => groups.push(Group {
                name: name.to_string(),
                params,
                rd: DiffusionReflectance::new(params.sigma_a, params.sigma_prime_s, params.eta),
                min_dist: 0.0,
                meshes: vec![i as u32],
                octree: IrradianceOctree::build(Vec::new()),
            }),
        }
    }
    let total_area: f64 = groups
        .iter()
        .flat_map(|g| &g.meshes)
        .map(|&i| surface_mesh(scene, i).area())
        .sum();
    for g in &mut groups {
        g.min_dist = scene
            .integrator
            .min_sample_distance
            .unwrap_or_else(|| derived_distance(&g.params, total_area));
    }
    Ok(groups)
}

/// Default min_sample_distance: half the smallest mean free path 1/σ't over
/// the channels (Jensen & Buhler 2002 space samples by the mean free path; Rd
/// peaks within zr = 1/σ't of the entry point, and a full mean free path
/// measured 4% low on the slab test), raised where needed so that all
/// translucent surfaces together stay within DERIVED_POINT_BOUND by the same
/// `poisson::point_bound` the pre-pass checks. pbrt-v2 instead defaults to a
/// fixed 0.25 scene units.
pub fn derived_distance(p: &SubsurfaceParams, total_area: f64) -> f32 {
    let half_mfp = 0.5 / (p.sigma_a + p.sigma_prime_s).max_element();
    half_mfp.max(poisson::distance_for_bound(total_area, DERIVED_POINT_BOUND))
}

impl DipoleState {
    /// The pre-pass of `scene`, whose `world` is built: loaded from `cache`
    /// (checked against the scene, seed and settings) or computed. None
    /// without translucent meshes.
    pub fn prepare(
        scene: &Scene,
        world: &World,
        seed: u64,
        cache: Option<&Path>,
    ) -> Result<Option<DipoleState>> {
        let mut groups = plan_groups(scene)?;
        let (stats, points) = match cache {
            Some(path) => {
                let points = cache::read(path, scene.hash, seed, &groups)?;
                (PrepassStats::default(), points)
            }
            None if groups.is_empty() => return Ok(None),
            None => prepass::run(scene, world, &groups, seed)?,
        };
        if groups.is_empty() {
            return Ok(None);
        }
        let t = std::time::Instant::now();
        // Independent trees built side by side, kept in group order.
        let trees: Vec<IrradianceOctree> = {
            use rayon::prelude::*;
            points
                .into_par_iter()
                .map(IrradianceOctree::build)
                .collect()
        };
        for (g, tree) in groups.iter_mut().zip(trees) {
            g.octree = tree;
            g.octree.soften(&g.rd);
        }
        let mut mesh_group = vec![u32::MAX; scene.meshes.len() + scene.levelsets.len()];
        for (gi, g) in groups.iter().enumerate() {
            for &m in &g.meshes {
                mesh_group[m as usize] = gi as u32;
            }
        }
        let stats = PrepassStats {
            octree_seconds: t.elapsed().as_secs_f64(),
            ..stats
        };
        Ok(Some(DipoleState {
            groups,
            mesh_group,
            max_error: scene.integrator.max_error,
            seed,
            stats,
        }))
    }

    /// The group shading mesh `mesh`, if it is translucent.
    #[inline]
    pub fn group_of(&self, mesh: u32) -> Option<&Group> {
        self.groups
            .get(*self.mesh_group.get(mesh as usize)? as usize)
    }

    /// Every irradiance sample, in group then leaf order.
    pub fn num_points(&self) -> usize {
        self.groups.iter().map(|g| g.octree.len()).sum()
    }

    /// Write the samples to `path` (see `cache`) for `murk render --prepass`.
    pub fn write(&self, path: &Path, scene_hash: u64) -> Result<()> {
        cache::write(path, scene_hash, self.seed, &self.groups)
    }

    /// Mo at `hit` and the outgoing radiance towards the camera,
    /// Lo = (1/π)·Ft(η, ωo)·Fdt·Mo (docs/references.md#the-lecture, "Li"; docs/dev/conventions.md#dipole-diffusion-bssrdf). Opaque
    /// meshes give zeros. `wo_dir` is the camera ray's direction.
    #[inline]
    pub fn shade(&self, hit: &Hit, wo_dir: Vec3A) -> (Rgb, Rgb) {
        let Some(g) = self.group_of(hit.mesh) else {
            return (Rgb::ZERO, Rgb::ZERO);
        };
        let mo = g.octree.mo(hit.p, hit.ns, &g.rd, self.max_error);
        // pbrt-v2: Ft = 1 − FresnelDielectric(1, η).Evaluate(|ωo·n|).
        let cos_o = hit.ns.dot(wo_dir).abs();
        let ft = 1.0 - fresnel_dielectric(cos_o, 1.0, g.params.eta);
        (mo, mo * (FRAC_1_PI * ft * g.rd.fdt()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The derived distance passes the pre-pass cap, by the same bound,
    /// over areas from a grain of sand to a stadium and any mean free path.
    #[test]
    fn derived_distance_passes_the_cap_for_any_area() {
        let cap = crate::limits::MAX_PREPASS_POINTS as f64;
        for sigma in [1e-3f32, 1.0, 50.0, 700.0, 1e5] {
            let p = SubsurfaceParams {
                sigma_a: Vec3A::splat(sigma * 0.01),
                sigma_prime_s: Vec3A::splat(sigma),
                eta: 1.3,
            };
            for k in -12..=16 {
                let area = 10f64.powi(k) * 0.37;
                let d = derived_distance(&p, area);
                let bound = poisson::point_bound(area, d);
                assert!(bound <= cap, "area {area}, σ {sigma}: d {d}, bound {bound}");
                // Tight where the floor applies: within 0.1 % of the cap.
                let half_mfp = 0.5 / (1.01 * sigma);
                if d > half_mfp {
                    assert!(bound > 0.999 * cap, "area {area}: bound {bound}");
                }
            }
        }
    }
}
