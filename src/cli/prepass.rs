//! `murk prepass SCENE -o points.bin`: the dipole pre-pass of a scene (its
//! irradiance samples), written once for every `murk render --prepass` tile
//! of the frame.

use std::path::PathBuf;

use clap::Args;

use super::render::check_output_dir;
use crate::app::frame::pool;
use crate::error::{Error, Result};
use crate::render::Prepared;

#[derive(Args, Debug)]
pub struct PrepassArgs {
    /// Scene file (.toml).
    pub scene: PathBuf,
    /// Output pre-pass file.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Random seed (overrides film.seed); renders must use the same one.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Worker threads (default: all cores); the result does not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Also read assets from under DIR (default: only the scene's folder).
    #[arg(long, value_name = "DIR")]
    pub asset_root: Vec<PathBuf>,
}

pub fn run(a: PrepassArgs) -> Result<i32> {
    let root = super::asset_root(&a.scene, &a.asset_root)?;
    let scene = crate::import::scene_file::load_scene_in(&a.scene, &root)?;
    check_output_dir(&a.output)?;
    crate::fs::refuse_overwrite(&a.output, &[a.scene.as_path()])?;
    let seed = a.seed.unwrap_or(scene.film.seed);
    let pool = pool(a.threads)?;
    let prep = pool.install(|| Prepared::with_prepass(&scene, seed, None))?;
    let Some(d) = &prep.dipole else {
        let translucent =
            |m: &crate::scene::Material| matches!(m, crate::scene::Material::Subsurface(_));
        let why = if scene.meshes.iter().any(|m| translucent(&m.material))
            || scene.levelsets.iter().any(|l| translucent(&l.material))
        {
            (
                "integrator.subsurface",
                "is \"mcrt\", which needs no pre-pass",
            )
        } else {
            (
                "mesh",
                "no mesh has a subsurface material: there is nothing to pre-compute",
            )
        };
        return Err(Error::invalid(&a.scene, why.0, why.1));
    };
    d.write(&a.output, prep.hash)?;
    let s = &d.stats;
    let secs = s.poisson_seconds + s.irradiance_seconds + s.octree_seconds;
    super::log::info(&format!(
        "prepass: {} points in {} media, {:.3} s ({:.0} points/s), wrote {}",
        d.num_points(),
        d.groups.len(),
        secs,
        d.num_points() as f64 / secs.max(1e-9),
        a.output.display()
    ));
    Ok(0)
}
