//! Direct render of a glTF scene: `murk render scene.gltf -o out.exr`, no
//! scene file. The file's meshes, materials and KHR_lights_punctual lights
//! as authored, seen by its first camera (or one framed on its bounds with
//! `--view`, or when it has none); film and integrator from the flags.

use std::path::Path;

use glam::{Affine3A, Vec3A};

use super::direct::{DirectArgs, DIRECT_FOV};
use crate::camera::framing::{frame_camera, key_light};
use crate::error::{Error, Result};
use crate::math::Bounds3;
use crate::scene::{BackgroundSettings, FilmSettings, IntegratorKind, IntegratorSettings, Scene};

/// The scene of a direct render of a .gltf or .glb.
pub fn build_scene(
    path: &Path,
    a: &DirectArgs,
    root: &crate::import::assets::AssetRoot,
) -> Result<Scene> {
    if let Some(f) = a.grid_flags().first() {
        return Err(Error::setting(
            f.trim_start_matches('-'),
            format!(
                "{f} applies to a direct render of a .vdb/.raw grid, not to the glTF file {}",
                path.display()
            ),
        ));
    }
    let mut hash = crate::scene::fnv1a(crate::scene::FNV_OFFSET, b"murk direct gltf render");
    hash = crate::scene::fnv1a(hash, format!("{a:?}").as_bytes());
    crate::fs::hash_file(&mut hash, path)?;
    let g = crate::import::gltf::load_gltf_in(path, &Affine3A::IDENTITY, root)?;
    // Before the bounds frame a camera and place a key light: a vertex at
    // 1e30 is named as such, not as the NaN light derived from it.
    crate::scene::validate_meshes(&g.meshes).map_err(|e| e.in_file(path))?;
    let Some(bounds) = g
        .meshes
        .iter()
        .flat_map(|m| m.positions.iter())
        .map(|p| Bounds3::new(Vec3A::from(*p), Vec3A::from(*p)))
        .reduce(|a, b| a.union(&b))
    else {
        return Err(Error::invalid(
            path,
            "meshes",
            "the default scene has no triangles to render",
        ));
    };
    crate::import::check_subsurface(&g.meshes, path)?;
    let file_camera = g.camera.filter(|_| a.view.is_none());
    let (width, height) = a.size(file_camera.as_ref().and_then(|c| c.aspect()))?;
    let camera = match &file_camera {
        Some(c) => c.to_camera_settings(width as f32 / height as f32),
        None => frame_camera(
            &bounds,
            a.view.unwrap_or_default(),
            a.up.unwrap_or_default(),
            DIRECT_FOV,
        ),
    };
    camera.validate().map_err(|e| e.in_file(path))?;
    let mut warnings = g.warnings;
    let mut lights = g.lights;
    let light_names = g.light_names;
    // Emissive meshes light the scene too: no key light then.
    let keyed = lights.is_empty() && !g.meshes.iter().any(|m| m.emits());
    if keyed {
        // Irradiance π at the centre: a white Lambertian facing the light
        // shows radiance 1.
        lights.push(key_light(&bounds, &camera, std::f32::consts::PI));
        warnings.push(format!(
            "{}: extensions.KHR_lights_punctual: the file has no lights; lit by murk's key light",
            path.display()
        ));
    }
    for (i, l) in lights.iter().enumerate() {
        crate::light::validate(l, &format!("light[{i}]")).map_err(|e| {
            if !keyed {
                return e.in_file(path);
            }
            // The key light is murk's, scaled to the bounds: blame those.
            Error::invalid(
                path,
                "meshes",
                format!(
                    "bounds {:?}..{:?} are too large for murk's key light (its intensity \
                     would pass 1e15); add a KHR_lights_punctual light",
                    bounds.min.to_array(),
                    bounds.max.to_array()
                ),
            )
        })?;
    }
    let mut scene = Scene {
        camera,
        film: FilmSettings::new(width, height),
        integrator: IntegratorSettings {
            kind: a.integrator.unwrap_or(IntegratorKind::Single),
            ..IntegratorSettings::default()
        },
        background: BackgroundSettings::default(),
        volumes: Vec::new(),
        lights,
        light_names,
        meshes: g.meshes,
        mesh_motion: Vec::new(),
        light_motion: Vec::new(),
        levelsets: Vec::new(),
        hash,
        warnings,
        notes: Vec::new(),
    };
    scene.add_mesh_lights();
    scene.validate().map_err(|e| e.in_file(path))?;
    Ok(scene)
}
