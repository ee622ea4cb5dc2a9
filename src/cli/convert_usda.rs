//! `murk convert` to `.usda`: a VDB (or a `####` sequence with `--frames`)
//! becomes a UsdVolVolume layer, a scene file a whole stage. Grid paths are
//! written relative to the output's folder.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::output::usda::{self, GridField, VdbFrame};

fn out_dir(output: &Path) -> Result<PathBuf> {
    let dir = match output.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::canonicalize(&dir).map_err(|e| Error::io(output, e))
}

/// The fields and box of one VDB file.
fn vdb_frame(path: &Path, time: f64, dir: &Path) -> Result<(Vec<GridField>, VdbFrame)> {
    let grids = crate::import::vdb::list_grids(path)?;
    if grids.is_empty() {
        return Err(Error::invalid(path, "grids", "the file has no grids"));
    }
    let mut b = crate::math::Bounds3::EMPTY;
    let mut fields = Vec::new();
    for g in &grids {
        if let Some((lo, hi)) = g.world_bbox {
            b = b.union(&crate::math::Bounds3::new(lo.into(), hi.into()));
        }
        fields.push(GridField {
            name: g.name.clone(),
            data_type: usda::field_data_type(&g.value_type),
            class: usda::field_class(&g.class).to_string(),
        });
    }
    let abs = std::fs::canonicalize(path).map_err(|e| Error::io(path, e))?;
    Ok((
        fields,
        VdbFrame {
            time,
            file: usda::relative(&abs, dir),
            extent: b,
        },
    ))
}

/// `murk convert smoke.vdb smoke.usda` and `'smoke.####.vdb' --frames A-B`.
pub fn vdb_to_usda(
    input: &Path,
    output: &Path,
    frames: Option<&str>,
    units: &usda::StageUnits,
) -> Result<String> {
    let dir = out_dir(output)?;
    let stem = output
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("volume");
    let (fields, list) = match frames {
        None => {
            if crate::sequence::has_pattern(&input.to_string_lossy()) {
                return Err(Error::setting(
                    "frames",
                    format!(
                        "{}: a #### pattern needs --frames FIRST-LAST",
                        input.display()
                    ),
                ));
            }
            let (f, fr) = vdb_frame(input, 1.0, &dir)?;
            (f, vec![fr])
        }
        Some(s) => {
            let range = crate::sequence::FrameRange::parse(s, "frames")?;
            let paths: Vec<(i64, PathBuf)> = range
                .frames()
                .map(|n| {
                    crate::sequence::frame_path(input, n, "frames")
                        .map(|p| (n, p))
                        .map_err(|_| {
                            Error::setting(
                                "frames",
                                format!(
                                    "{}: --frames needs a #### pattern in the input name",
                                    input.display()
                                ),
                            )
                        })
                })
                .collect::<Result<_>>()?;
            let missing: Vec<String> = paths
                .iter()
                .filter(|(_, p)| !p.is_file())
                .map(|(n, p)| format!("{n} ({})", p.display()))
                .collect();
            if !missing.is_empty() {
                return Err(Error::invalid(
                    input,
                    "frames",
                    format!(
                        "{} of {} frames missing: {}",
                        missing.len(),
                        paths.len(),
                        missing.join(", ")
                    ),
                ));
            }
            let mut fields: Option<(i64, Vec<GridField>)> = None;
            let mut list = Vec::new();
            for (n, p) in &paths {
                let (f, fr) = vdb_frame(p, *n as f64, &dir)?;
                match &fields {
                    None => fields = Some((*n, f)),
                    Some((first, g)) if *g != f => {
                        let names = |v: &[GridField]| {
                            v.iter()
                                .map(|g| g.name.clone())
                                .collect::<Vec<_>>()
                                .join(", ")
                        };
                        return Err(Error::invalid(
                            p,
                            "grids",
                            format!(
                                "frame {n} has grids [{}], frame {first} has [{}]",
                                names(&f),
                                names(g)
                            ),
                        ));
                    }
                    _ => {}
                }
                list.push(fr);
            }
            (fields.expect("at least one frame").1, list)
        }
    };
    let text = usda::volume_layer(stem, &fields, &list, frames.is_some(), units);
    crate::fs::write_atomic(output, text.as_bytes())?;
    Ok(format!(
        "wrote {} (Volume {:?}, {} field(s), {} frame(s))",
        output.display(),
        usda::identifier(stem),
        fields.len(),
        list.len()
    ))
}

/// `murk convert scene.toml scene.usda`.
pub fn scene_to_usda(
    input: &Path,
    output: &Path,
    root: &crate::import::assets::AssetRoot,
    units: &usda::StageUnits,
) -> Result<String> {
    let dir = out_dir(output)?;
    let text = crate::fs::read_text(input)?;
    let file = crate::import::scene_file::parse_tables(&text, input)?;
    let scene = crate::import::scene_file::load_scene_in(input, root)?;
    // UsdVol has no implicit surface, and a Volume's level set reads back as fog.
    if let Some(l) = scene.levelsets.first() {
        return Err(Error::setting(
            l.source.clone(),
            "renders as a level-set surface, which a USD stage cannot carry (as_fog = true \
             converts it as fog; a mesh of it, e.g. Houdini's Convert VDB, converts as a Mesh)",
        ));
    }
    let base = input
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let base = std::fs::canonicalize(base).map_err(|e| Error::io(input, e))?;
    let list = |p: &Path| -> Result<Vec<usda::scene::GridField>> {
        Ok(crate::import::vdb::list_grids(p)?
            .into_iter()
            .map(|g| usda::scene::GridField {
                name: g.name,
                value_type: g.value_type,
                class: g.class,
            })
            .collect())
    };
    let layer = usda::scene::scene_layer(&scene, &file, &base, &dir, &list, units)
        .map_err(|e| e.in_file(input))?;
    crate::fs::write_atomic(output, layer.as_bytes())?;
    Ok(format!(
        "wrote {} ({} volume(s), {} mesh(es), {} light(s), camera /World/Camera)",
        output.display(),
        scene.volumes.len(),
        scene.meshes.len(),
        scene.lights.len()
    ))
}
