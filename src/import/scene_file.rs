//! The scene file's loader: TOML, the scene IR's text form, read through
//! its schema (`scene::file`) into the IR; relative paths resolve against
//! the scene file's folder.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::import::assets::AssetRoot;
use crate::import::scene_checks::{check_array_lengths, toml_error};
pub use crate::scene::file::*;
use crate::scene::*;

/// Read and validate a scene file into the IR, its assets wherever it says
/// (the CLI confines them with `load_scene_in`).
pub fn load_scene(path: &Path) -> Result<Scene> {
    load_scene_in(path, &AssetRoot::any())
}

/// `load_scene` with assets allowed only under `root`.
pub fn load_scene_in(path: &Path, root: &AssetRoot) -> Result<Scene> {
    load_scene_at(path, root, None)
}

/// `load_scene_in` at frame `frame`: every asset path's frame pattern
/// (`smoke.####.vdb`, `smoke.$F4.vdb`, `crate::sequence`) names that
/// frame's file.
pub fn load_scene_at(path: &Path, root: &AssetRoot, frame: Option<i64>) -> Result<Scene> {
    let text = crate::fs::read_text(path)?;
    let base = path.parent().unwrap_or(Path::new(""));
    parse_scene_at(&text, path, base, root, frame)
}

/// Parse scene text; `path` names it in errors, `base` resolves relative
/// paths (assets anywhere, as `load_scene`).
pub fn parse_scene(text: &str, path: &Path, base: &Path) -> Result<Scene> {
    parse_scene_in(text, path, base, &AssetRoot::any())
}

/// `parse_scene` with assets allowed only under `root`.
pub fn parse_scene_in(text: &str, path: &Path, base: &Path, root: &AssetRoot) -> Result<Scene> {
    parse_scene_at(text, path, base, root, None)
}

/// `parse_scene_in` at frame `frame` (see `load_scene_at`).
pub fn parse_scene_at(
    text: &str,
    path: &Path,
    base: &Path,
    root: &AssetRoot,
    frame: Option<i64>,
) -> Result<Scene> {
    let mut file = parse_tables(text, path)?;
    at_frame(&mut file, frame, path, base)?;
    let mut hash = crate::scene::fnv1a(crate::scene::FNV_OFFSET, text.as_bytes());
    let mut volumes = Vec::new();
    let mut notices = crate::scene::Notices::default();
    let mut levelsets = Vec::new();
    for (i, v) in file.volume.iter().enumerate() {
        let field = format!("volume[{i}]");
        // A VDB level set is a surface, unless the entry says as_fog.
        let ls = crate::import::scene_volume::level_set_entry(
            v,
            &field,
            path,
            base,
            root,
            &mut hash,
            &mut notices.warnings,
        )?;
        match ls {
            Some(l) => levelsets.push(l),
            None => volumes.push(crate::import::scene_volume::load_volume(
                v,
                &field,
                path,
                base,
                root,
                &mut hash,
                &mut notices,
            )?),
        }
    }
    let mut meshes = Vec::new();
    let mut mesh_motion = Vec::new();
    let mut lights: Vec<LightSettings> = Vec::with_capacity(file.light.len());
    let mut light_motion = Vec::new();
    for (i, l) in file.light.iter().enumerate() {
        let (light, keys) = l
            .resolve(&format!("light[{i}]"))
            .map_err(|e| e.in_file(path))?;
        if !keys.is_empty() {
            light_motion.push(crate::scene::LightMotion { light: i, keys });
        }
        lights.push(light);
    }
    let mut light_names: Vec<LightName> = file
        .light
        .iter()
        .map(|l| LightName {
            name: l.name.clone(),
            group: l.group.clone(),
            link: LinkSettings::from_lists(l.link.as_deref(), &l.link_exclude),
            shadow_link: LinkSettings::from_lists(l.shadow_link.as_deref(), &l.shadow_link_exclude),
        })
        .collect();
    let mut warnings = std::mem::take(&mut notices.warnings);
    let mut file_camera = None;
    // The [[mesh]] entry each mesh came from (its emission's group and links).
    let mut entry_of = Vec::new();
    for (i, m) in file.mesh.iter().enumerate() {
        let field = format!("mesh[{i}]");
        let loaded = crate::import::load_mesh_entry(m, &field, base, root, &mut hash)
            .map_err(|e| e.in_file(path))?;
        entry_of.extend(std::iter::repeat_n(i, loaded.meshes.len()));
        if !loaded.keys.is_empty() {
            let first = meshes.len();
            mesh_motion.extend((first..first + loaded.meshes.len()).map(|mesh| MeshMotion {
                mesh,
                keys: loaded.keys.clone(),
            }));
        }
        meshes.extend(loaded.meshes);
        levelsets.extend(loaded.levelsets);
        light_names.resize(lights.len(), LightName::default());
        light_names.extend(loaded.light_names);
        lights.extend(loaded.lights);
        light_names.resize(lights.len(), LightName::default());
        warnings.extend(loaded.warnings);
        file_camera = file_camera.or(loaded.camera);
    }
    // Emitting meshes are lights, after every other light.
    for (l, mut n) in crate::scene::mesh_lights(&meshes) {
        if let LightSettings::Mesh { mesh } = l {
            if let Some(e) = &file.mesh[entry_of[mesh]].emission {
                n = e.light_name(&meshes[mesh].name);
            }
        }
        lights.push(l);
        light_names.push(n);
    }
    // Without [camera], the first glTF camera of the [[mesh]] entries.
    let camera = match (file.camera, file_camera) {
        (Some(c), _) => c,
        (None, Some(c)) => {
            c.to_camera_settings(file.film.width as f32 / file.film.height.max(1) as f32)
        }
        (None, None) => {
            return Err(Error::invalid(
                path,
                "camera",
                "missing: give [camera], or a [[mesh]] glTF file that has a camera",
            ))
        }
    };
    for (i, l) in lights.iter_mut().enumerate() {
        // With radiance too, validation below reports the clash instead.
        if let LightSettings::Environment {
            map: Some(m),
            radiance: None,
            image,
            ..
        } = l
        {
            let field = format!("light[{i}].map");
            let mp = root.resolve(base, m, path, &field)?;
            let img = crate::import::envmap::load_envmap(&mp, &field, &mut hash)?;
            *image = Some(std::sync::Arc::new(img));
        }
        // A rect's texture, read as an environment's map.
        if let LightSettings::Rect(a) = l {
            if let Some(t) = &a.texture {
                let field = format!("light[{i}].texture");
                let tp = root.resolve(base, t, path, &field)?;
                let img = crate::import::envmap::load_envmap(&tp, &field, &mut hash)?;
                a.texture_image = Some(std::sync::Arc::new(img));
            }
        }
        crate::light::validate(l, &format!("light[{i}]")).map_err(|e| e.in_file(path))?;
    }
    let mut scene = Scene {
        camera,
        film: file.film,
        integrator: file.integrator,
        background: file.background,
        volumes,
        lights,
        light_names,
        light_motion,
        mesh_motion: crate::scene::mesh::movable(
            &meshes,
            mesh_motion,
            &path.display().to_string(),
            &mut warnings,
        ),
        meshes,
        levelsets,
        hash,
        warnings,
        notes: notices.notes,
    };
    // A link naming no object renders as if it were not there: a warning.
    let unmatched = crate::light::link::warnings(&scene, |i, shadow, exclude| {
        let which = if shadow { "shadow_link" } else { "link" };
        let tail = if exclude { "_exclude" } else { "" };
        format!("{}: light[{i}].{which}{tail}", path.display())
    });
    scene.warnings.extend(unmatched);
    scene.validate().map_err(|e| e.in_file(path))?;
    Ok(scene)
}

/// The scene file's asset paths (grids, meshes, environment maps), each
/// with the key that names it.
fn asset_paths(file: &mut SceneFile) -> Vec<(String, &mut PathBuf)> {
    let mut v = Vec::new();
    for (i, vol) in file.volume.iter_mut().enumerate() {
        if let Some(d) = &mut vol.density {
            for (k, p) in [("raw", &mut d.raw), ("vdb", &mut d.vdb)] {
                if let Some(p) = p {
                    v.push((format!("volume[{i}].density.{k}"), p));
                }
            }
        }
    }
    for (i, m) in file.mesh.iter_mut().enumerate() {
        v.push((format!("mesh[{i}].file"), &mut m.file));
    }
    for (i, l) in file.light.iter_mut().enumerate() {
        if let LightSettings::Environment { map: Some(m), .. } = &mut l.light {
            v.push((format!("light[{i}].map"), m));
        }
    }
    v
}

/// Put frame `frame` into every asset path's frame pattern. Without a
/// frame, a pattern that names no file on its own is an error saying how
/// to pick one.
fn at_frame(file: &mut SceneFile, frame: Option<i64>, path: &Path, base: &Path) -> Result<()> {
    for (key, p) in asset_paths(file) {
        let text = p.to_string_lossy().into_owned();
        match frame {
            Some(f) => {
                if let Some(s) =
                    crate::sequence::substitute(&text, f, &key).map_err(|e| e.in_file(path))?
                {
                    *p = PathBuf::from(s);
                }
            }
            None if crate::sequence::has_pattern(&text) && !base.join(&*p).exists() => {
                return Err(Error::invalid(
                    path,
                    key,
                    format!(
                        "{text:?} is a frame pattern: render one frame with --frame F, or a range with --frames FIRST-LAST"
                    ),
                ));
            }
            None => {}
        }
    }
    Ok(())
}

/// True when some asset path of the scene file holds a frame pattern.
pub fn has_frame_patterns(text: &str, path: &Path) -> Result<bool> {
    let mut file = parse_tables(text, path)?;
    Ok(asset_paths(&mut file)
        .iter()
        .any(|(_, p)| crate::sequence::has_pattern(&p.to_string_lossy())))
}

/// The scene file's tables (`path` names it in errors), nothing read yet;
/// arrays longer than their keys take are refused (`check_array_lengths`).
pub fn parse_tables(text: &str, path: &Path) -> Result<SceneFile> {
    // A syntax error has no key to name; a value serde refuses has.
    let value: toml::Table = toml::from_str(text).map_err(|e| toml_error(e, text, path, false))?;
    check_array_lengths(&toml::Value::Table(value), "", path)?;
    toml::from_str(text).map_err(|e| toml_error(e, text, path, true))
}
