//! Direct render of a level-set VDB: `murk render sphere.vdb -o out.exr`
//! renders the grid's zero crossing as an opaque diffuse surface (as
//! OpenVDB's vdb_render does), framed on the surface's box and lit by the
//! framing's key light; `--as-fog` keeps the fog of its interior
//! (`direct.rs`).

use std::path::Path;

use glam::{Affine3A, Vec3A};

use crate::camera::framing::{frame_camera, key_light, Up, View};
use crate::error::Result;
use crate::math::Bounds3;
use crate::scene::{BackgroundSettings, FilmSettings, IntegratorKind, IntegratorSettings, Scene};

/// What a direct render of a level set takes from the flags.
pub struct Options<'a> {
    /// The grid (`--grid`; default "density", else the only grid).
    pub grid: Option<&'a str>,
    pub view: View,
    pub up: Up,
    pub width: u32,
    pub height: u32,
    /// Full field of view of the framing camera, degrees.
    pub fov: f32,
    pub integrator: Option<IntegratorKind>,
    /// The flags as text, for the scene hash.
    pub flags: String,
}

/// The scene of a direct render of a level-set grid of `path`.
pub fn build_scene(path: &Path, o: &Options) -> Result<Scene> {
    let mut hash = crate::scene::fnv1a(crate::scene::FNV_OFFSET, b"murk direct level set render");
    hash = crate::scene::fnv1a(hash, o.flags.as_bytes());
    let mut warnings = Vec::new();
    let surface = crate::import::scene_levelset::load(
        path,
        o.grid,
        &Affine3A::IDENTITY,
        None,
        "",
        &mut hash,
        &mut warnings,
    )?;
    // The surface lies in the interior's box; without a crossing, the
    // band's box (or a unit box) frames the empty frame the same way.
    let boxes = [surface.grid.inside_bounds(), surface.grid.world_bounds()];
    let bounds = boxes
        .into_iter()
        .find(|b| !b.is_empty())
        .unwrap_or(Bounds3::new(Vec3A::splat(-1.0), Vec3A::ONE));
    let camera = frame_camera(&bounds, o.view, o.up, o.fov);
    // Irradiance π at the centre: a white Lambertian facing the light
    // shows radiance 1, as the glTF direct render's key light.
    let lights = vec![key_light(&bounds, &camera, std::f32::consts::PI)];
    let file = path.file_name().unwrap_or_default().to_string_lossy();
    let notes = vec![format!(
        "{file}: grid '{}' is a level set: rendered as an opaque diffuse surface (albedo {}) \
         lit by murk's key light; --as-fog renders its interior as fog",
        surface.grid_name,
        crate::scene::levelset::DEFAULT_ALBEDO[0]
    )];
    let scene = Scene {
        camera,
        film: FilmSettings::new(o.width, o.height),
        integrator: IntegratorSettings {
            kind: o.integrator.unwrap_or(IntegratorKind::Single),
            ..IntegratorSettings::default()
        },
        background: BackgroundSettings::default(),
        volumes: Vec::new(),
        lights,
        light_names: Vec::new(),
        meshes: Vec::new(),
        mesh_motion: Vec::new(),
        light_motion: Vec::new(),
        levelsets: vec![surface],
        hash,
        warnings,
        notes,
    };
    scene.validate().map_err(|e| e.in_file(path))?;
    Ok(scene)
}
