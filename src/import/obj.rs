//! Wavefront OBJ importer (tobj): triangulated, single-indexed, in world space.

use std::path::Path;

use glam::{Affine3A, Vec3A};

use crate::error::{Error, Result};
use crate::import::assets::AssetRoot;
use crate::scene::{Material, TriangleMesh};

/// Albedo of a mesh whose material is absent or has no `Kd`.
pub const DEFAULT_GREY: [f32; 3] = [0.8, 0.8, 0.8];

/// What an OBJ file holds, in world space.
#[derive(Clone, Debug)]
pub struct ObjScene {
    pub meshes: Vec<TriangleMesh>,
    /// Names of the materials of the `mtllib` (empty when none or missing).
    pub materials: Vec<String>,
}

/// Loads `path`, applying `to_world` to positions and its inverse-transpose to
/// normals. Faces are fan-triangulated by tobj; normals missing from the file
/// are computed (area-weighted). Each object's `usemtl` maps to
/// `Material::Diffuse { color: Kd }`, or 0.8 grey when there is none.
pub fn load_obj(path: &Path, to_world: &Affine3A) -> Result<ObjScene> {
    load_obj_in(path, to_world, &AssetRoot::any())
}

/// `load_obj` with its `mtllib` files allowed anywhere under `root`.
pub fn load_obj_in(path: &Path, to_world: &Affine3A, root: &AssetRoot) -> Result<ObjScene> {
    let (models, materials) = read_tobj(path, root)?;
    // A missing or broken .mtl is not fatal: OBJ readers fall back to grey.
    let materials = materials.unwrap_or_default();
    let mut meshes = Vec::with_capacity(models.len());
    for (i, model) in models.iter().enumerate() {
        let m = &model.mesh;
        let field = format!("object {:?}", model.name);
        if m.indices.is_empty() {
            continue; // points/lines-only objects have no surface
        }
        let positions: Vec<[f32; 3]> = m
            .positions
            .chunks_exact(3)
            .map(|c| [c[0], c[1], c[2]])
            .collect();
        if positions.iter().flatten().any(|v| !v.is_finite()) {
            return Err(Error::invalid(
                path,
                format!("{field}.v"),
                "position is not finite",
            ));
        }
        let indices: Vec<[u32; 3]> = m
            .indices
            .chunks_exact(3)
            .map(|c| [c[0], c[1], c[2]])
            .collect();
        if let Some(bad) = indices
            .iter()
            .flatten()
            .find(|&&k| k as usize >= positions.len())
        {
            return Err(Error::invalid(
                path,
                format!("{field}.f"),
                format!(
                    "vertex index {bad} out of range ({} vertices)",
                    positions.len()
                ),
            ));
        }
        let file_normals = (m.normals.len() == m.positions.len()
            && m.normals.iter().all(|v| v.is_finite()))
        .then(|| {
            m.normals
                .chunks_exact(3)
                .map(|c| [c[0], c[1], c[2]])
                .collect::<Vec<_>>()
        });
        let (material, material_name) = match m.material_id.and_then(|k| materials.get(k)) {
            Some(mat) => (
                Material::Diffuse {
                    color: mat.diffuse.unwrap_or(DEFAULT_GREY),
                },
                mat.name.clone(),
            ),
            None => (
                Material::Diffuse {
                    color: DEFAULT_GREY,
                },
                String::new(),
            ),
        };
        let name = if model.name.is_empty() {
            format!("{}#{i}", path.display())
        } else {
            model.name.clone()
        };
        meshes.push(to_world_mesh(
            TriangleMesh {
                name,
                positions,
                normals: Vec::new(),
                indices,
                material,
                material_name,
                material_extras: None,
                node_extras: None,
                emission: [0.0; 3],
            },
            file_normals,
            to_world,
        ));
    }
    Ok(ObjScene {
        meshes,
        materials: materials.into_iter().map(|m| m.name).collect(),
    })
}

type TobjResult = (Vec<tobj::Model>, Option<Vec<tobj::Material>>);

/// Runs tobj on the file's text, read here (a regular file of bounded size)
/// and checked first (`precheck`), with panics caught (ARCHITECTURE: a
/// dependency's panic is caught at the importer boundary) and its error
/// mapped to the OBJ keyword at fault. `mtllib` files resolve inside `root`.
pub(crate) fn read_tobj(path: &Path, root: &AssetRoot) -> Result<TobjResult> {
    let text = crate::fs::read_text(path)?;
    precheck(path, &text)?;
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ..Default::default()
    };
    let dir = path.parent().unwrap_or(Path::new(""));
    let refused = std::cell::RefCell::new(None);
    let load_mtl = |p: &Path| {
        if !dir.join(p).exists() {
            // A missing .mtl falls back to grey, as OBJ readers do.
            return Err(tobj::LoadError::OpenFileFailed);
        }
        let read = root
            .resolve(dir, p, path, "mtllib")
            .and_then(|mp| crate::fs::read_text(&mp));
        match read {
            Ok(t) => tobj::load_mtl_buf(&mut t.as_bytes()),
            Err(e) => {
                // One outside the root or of the wrong kind is refused.
                refused.borrow_mut().get_or_insert(e);
                Err(tobj::LoadError::OpenFileFailed)
            }
        }
    };
    let res =
        crate::error::catch_panic(|| tobj::load_obj_buf(&mut text.as_bytes(), &opts, load_mtl))
            .map_err(|_| Error::invalid(path, "obj", "the OBJ parser panicked (corrupt file)"))?;
    if let Some(e) = refused.into_inner() {
        return Err(e);
    }
    match res {
        Ok((models, mats)) => Ok((models, mats.ok())),
        Err(e) => Err(Error::invalid(path, tobj_field(&e), e.to_string())),
    }
}

/// What tobj would read wrongly, checked on the text first: a face index
/// beyond the vertices given so far (or beyond u32, which would wrap to a
/// valid-looking small index) or zero.
fn precheck(path: &Path, text: &str) -> Result<()> {
    let mut vertices: i64 = 0;
    for (n, line) in text.lines().enumerate() {
        let mut words = line.split_whitespace();
        match words.next() {
            Some("v") => vertices += 1,
            Some("f") => {
                for w in words {
                    let first = w.split('/').next().unwrap_or("");
                    let Ok(k) = first.parse::<i64>() else {
                        continue; // tobj reports the malformed face
                    };
                    if k == 0 || k > vertices || k < -vertices {
                        return Err(Error::invalid(
                            path,
                            "f",
                            format!(
                                "line {}: vertex index {first} out of range ({vertices} vertices so far)",
                                n + 1
                            ),
                        ));
                    }
                }
            }
            _ => {}
        }
    }
    Ok(())
}

/// The OBJ statement a tobj error is about (tobj reports no line numbers).
fn tobj_field(e: &tobj::LoadError) -> &'static str {
    use tobj::LoadError::*;
    match e {
        PositionParseError | ScalingByZeroError | ColorParseError => "v",
        NormalParseError => "vn",
        TexcoordParseError => "vt",
        FaceParseError
        | InvalidPolygon
        | FaceVertexOutOfBounds
        | FaceTexCoordOutOfBounds
        | FaceNormalOutOfBounds
        | FaceColorOutOfBounds => "f",
        MaterialParseError => "mtllib",
        InvalidObjectName => "o",
        _ => "obj",
    }
}

/// Moves an object-space mesh to world space. Positions go through `m`,
/// normals through its inverse-transpose (so they stay perpendicular under
/// non-uniform scale) and are renormalised; absent normals are computed from
/// the world-space positions.
pub(crate) fn to_world_mesh(
    mut mesh: TriangleMesh,
    normals: Option<Vec<[f32; 3]>>,
    m: &Affine3A,
) -> TriangleMesh {
    for p in &mut mesh.positions {
        *p = m.transform_point3a(Vec3A::from(*p)).into();
    }
    // A mirroring map (det < 0) reverses the winding; swap two corners so
    // counter-clockwise stays front-facing and computed normals stay outward
    // (pbrt's SwapsHandedness; glTF 2.0 spec, "Meshes": winding follows the
    // determinant). File normals need only the inverse-transpose.
    if m.matrix3.determinant() < 0.0 {
        for t in &mut mesh.indices {
            t.swap(1, 2);
        }
    }
    let nm = m.matrix3.inverse().transpose();
    mesh.normals = match normals {
        Some(ns) => ns
            .iter()
            .map(|n| unit_or_up(nm * Vec3A::from(*n)))
            .collect(),
        None => vertex_normals(&mesh.positions, &mesh.indices),
    };
    mesh
}

/// Area-weighted vertex normals: the sum of the unnormalised face normals
/// (|cross| = 2·area) of the faces around each vertex, renormalised. A vertex
/// with no non-degenerate face gets +Z so every normal stays unit length.
pub fn vertex_normals(positions: &[[f32; 3]], indices: &[[u32; 3]]) -> Vec<[f32; 3]> {
    let mut acc = vec![Vec3A::ZERO; positions.len()];
    for t in indices {
        let p = |k: u32| Vec3A::from(positions[k as usize]);
        let n = (p(t[1]) - p(t[0])).cross(p(t[2]) - p(t[0]));
        for &k in t {
            acc[k as usize] += n;
        }
    }
    acc.into_iter().map(unit_or_up).collect()
}

fn unit_or_up(n: Vec3A) -> [f32; 3] {
    n.try_normalize().unwrap_or(Vec3A::Z).into()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn area_weighted_normals_of_a_bent_quad() {
        // Two triangles sharing edge 0-1: one in z=0 (area 0.5), one in x=0 (area 2).
        let p = [
            [0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 0.0, 4.0],
        ];
        let idx = [[0, 2, 1], [0, 1, 3]];
        let n = vertex_normals(&p, &idx);
        assert_eq!(n[2], [0.0, 0.0, 1.0]);
        assert_eq!(n[3], [1.0, 0.0, 0.0]);
        // Shared vertex: (0,0,1)·|cross| 1 + (1,0,0)·|cross| 4, normalised.
        let e = Vec3A::new(4.0, 0.0, 1.0).normalize();
        assert!((Vec3A::from(n[0]) - e).length() < 1e-6);
    }

    #[test]
    fn normals_use_inverse_transpose() {
        // Plane x + y = 0 with normal (1,1,0)/√2, scaled by 2 in x: the plane
        // becomes x/2 + y = 0, normal ∝ (1, 2, 0).
        let mesh = TriangleMesh {
            name: "t".into(),
            positions: vec![[1.0, -1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 1.0, 0.0]],
            normals: vec![],
            indices: vec![[0, 1, 2]],
            material: Material::Diffuse {
                color: DEFAULT_GREY,
            },
            material_name: String::new(),
            material_extras: None,
            node_extras: None,
            emission: [0.0; 3],
        };
        let n = [
            std::f32::consts::FRAC_1_SQRT_2,
            std::f32::consts::FRAC_1_SQRT_2,
            0.0,
        ];
        let m = Affine3A::from_scale(glam::Vec3::new(2.0, 1.0, 1.0));
        let w = to_world_mesh(mesh, Some(vec![n; 3]), &m);
        let e = Vec3A::new(1.0, 2.0, 0.0).normalize();
        assert!((Vec3A::from(w.normals[0]) - e).length() < 1e-6);
        assert_eq!(w.positions[0], [2.0, -1.0, 0.0]);
    }

    #[test]
    fn mirroring_keeps_computed_normals_outward() {
        let mesh = TriangleMesh {
            name: "t".into(),
            positions: vec![[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [0.0, 1.0, 1.0]],
            normals: vec![],
            indices: vec![[0, 1, 2]],
            material: Material::Diffuse {
                color: DEFAULT_GREY,
            },
            material_name: String::new(),
            material_extras: None,
            node_extras: None,
            emission: [0.0; 3],
        };
        // Mirror in x: the +Z-facing triangle must still face +Z.
        let m = Affine3A::from_scale(glam::Vec3::new(-1.0, 1.0, 1.0));
        let w = to_world_mesh(mesh, None, &m);
        assert_eq!(w.normals[0], [0.0, 0.0, 1.0]);
        assert_eq!(w.indices[0], [0, 2, 1]);
    }
}
