//! UsdGeomMesh → world-space triangle meshes, and the bound material.
//!
//! Faces are fan-triangulated in `faceVertexIndices` order; `orientation =
//! "leftHanded"` (clockwise front faces) reverses them so murk's
//! counter-clockwise rule holds. `primvars:normals` (else `normals`) are
//! used with their interpolation: vertex/varying per point, faceVarying and
//! uniform split the points per face corner. Without normals murk computes
//! area-weighted ones. Subdivision schemes are not applied (the control cage
//! renders). The material is the bound one (`binding.rs`: full purpose,
//! then all-purpose, then preview; collection bindings); its UsdPreviewSurface `diffuseColor`
//! (fallback 0.18) makes a diffuse surface, its `emissiveColor` the radiance
//! of the front faces (an emissive mesh is a light, `light::mesh`), `murk:subsurface:*` on the
//! Material a translucent one (an unauthored `scale` is the stage unit in
//! mm, 1000·metersPerUnit).

use glam::{Affine3A, DMat4, Mat4, Vec3A};
use openusd::sdf::Value;
use serde::Serialize;

use super::read::Reader;
use crate::error::Result;
use crate::import::obj::{to_world_mesh, vertex_normals};
use crate::scene::{Material, SubsurfaceSettings, TriangleMesh};

/// One Mesh prim, as `murk info` reports it (the triangles are for render).
#[derive(Clone, Debug, Serialize)]
pub struct MeshPrim {
    pub path: String,
    pub world: [f64; 16],
    pub points: usize,
    pub faces: usize,
    pub triangles: usize,
    pub orientation: String,
    pub subdivision_scheme: String,
    /// "vertex", "faceVarying", ... (authored normals) or "computed".
    pub normals: String,
    pub material: Option<String>,
    /// "diffuse" or "subsurface".
    pub material_kind: String,
    pub diffuse_color: Option<[f32; 3]>,
    #[serde(skip)]
    pub mesh: TriangleMesh,
    /// The world matrix `mesh` is placed by.
    #[serde(skip)]
    pub(super) world_m: DMat4,
    /// A PointInstancer's instance: it moves by its instancer's arrays.
    #[serde(skip)]
    pub(super) instance_of: Option<super::instancer::InstanceOf>,
}

pub fn read(r: &mut Reader, prim: &str) -> Result<MeshPrim> {
    let world = r.world(prim)?;
    read_at(r, prim, world)
}

/// The mesh of `prim` placed by `world` (a PointInstancer's instance).
pub fn read_at(r: &mut Reader, prim: &str, world: DMat4) -> Result<MeshPrim> {
    let at = |n: &str| format!("{prim}.{n}");
    let points = r
        .vec3s(prim, "points")?
        .ok_or_else(|| r.err(prim, "a Mesh needs points"))?;
    let counts = r
        .ints(prim, "faceVertexCounts")?
        .ok_or_else(|| r.err(prim, "a Mesh needs faceVertexCounts"))?;
    let indices = r
        .ints(prim, "faceVertexIndices")?
        .ok_or_else(|| r.err(prim, "a Mesh needs faceVertexIndices"))?;
    if let Some(i) = indices
        .iter()
        .position(|&i| i < 0 || i as usize >= points.len())
    {
        return Err(r.err(
            &at("faceVertexIndices"),
            format!(
                "index {} at {i} is outside the {} points",
                indices[i],
                points.len()
            ),
        ));
    }
    let total: i64 = counts.iter().sum();
    if counts.iter().any(|&c| c < 0) || total != indices.len() as i64 {
        return Err(r.err(
            &at("faceVertexCounts"),
            format!(
                "sums to {total} but faceVertexIndices has {} entries",
                indices.len()
            ),
        ));
    }
    let holes: Vec<i64> = r.ints(prim, "holeIndices")?.unwrap_or_default();
    let orientation = r
        .token(prim, "orientation")?
        .unwrap_or_else(|| "rightHanded".into());
    let left = orientation == "leftHanded";
    let scheme = r
        .token(prim, "subdivisionScheme")?
        .unwrap_or_else(|| "catmullClark".into());

    // Normals and how they map onto face corners.
    let (normals, interp) = normals(r, prim)?;
    let per_corner = matches!(interp.as_str(), "faceVarying" | "uniform");
    let normal_of = |face: usize, corner: usize, point: usize| -> Option<[f32; 3]> {
        let n = normals.as_ref()?;
        let k = match interp.as_str() {
            "faceVarying" => corner,
            "uniform" => face,
            "constant" => 0,
            _ => point,
        };
        n.get(k).copied()
    };
    if let Some(n) = &normals {
        let want = match interp.as_str() {
            "faceVarying" => indices.len(),
            "uniform" => counts.len(),
            "constant" => 1,
            _ => points.len(),
        };
        if n.len() != want {
            return Err(r.err(
                &at("normals"),
                format!("{interp} normals need {want} values, got {}", n.len()),
            ));
        }
    }

    let mut positions = if per_corner {
        Vec::new()
    } else {
        points.clone()
    };
    let mut ns: Vec<[f32; 3]> = Vec::new();
    if normals.is_some() && !per_corner {
        ns = (0..points.len())
            .map(|p| normal_of(0, 0, p).unwrap_or([0.0, 0.0, 1.0]))
            .collect();
    }
    let mut tris = Vec::new();
    let mut corner = 0usize;
    for (face, &c) in counts.iter().enumerate() {
        let c = c as usize;
        let verts = &indices[corner..corner + c];
        let skip = c < 3 || holes.contains(&(face as i64));
        if !skip {
            let base = positions.len();
            if per_corner {
                for (k, &v) in verts.iter().enumerate() {
                    positions.push(points[v as usize]);
                    ns.push(normal_of(face, corner + k, v as usize).unwrap_or([0.0, 0.0, 1.0]));
                }
            }
            let id = |k: usize| -> u32 {
                if per_corner {
                    (base + k) as u32
                } else {
                    verts[k] as u32
                }
            };
            for k in 1..c - 1 {
                tris.push(if left {
                    [id(0), id(k + 1), id(k)]
                } else {
                    [id(0), id(k), id(k + 1)]
                });
            }
        }
        corner += c;
    }
    let (material, material_name, diffuse, emission) = material(r, prim)?;
    let mut mesh = TriangleMesh {
        name: prim.to_string(),
        positions,
        normals: Vec::new(),
        indices: tris,
        material,
        material_name: material_name.clone().unwrap_or_default(),
        material_extras: None,
        node_extras: None,
        emission,
    };
    let has_normals = normals.is_some();
    mesh = place(mesh, has_normals.then_some(ns), &world);
    Ok(MeshPrim {
        path: prim.to_string(),
        world: super::camera::row_major(&world),
        points: points.len(),
        faces: counts.len(),
        triangles: mesh.indices.len(),
        orientation,
        subdivision_scheme: scheme,
        normals: if has_normals {
            interp
        } else {
            "computed".into()
        },
        material: material_name,
        material_kind: match mesh.material {
            Material::Diffuse { .. } => "diffuse".into(),
            Material::Subsurface(_) => "subsurface".into(),
        },
        diffuse_color: diffuse,
        mesh,
        world_m: world,
        instance_of: None,
    })
}

/// `primvars:normals` (with its `:indices`) or `normals`, and the interpolation.
fn normals(r: &Reader, prim: &str) -> Result<(Option<Vec<[f32; 3]>>, String)> {
    for name in ["primvars:normals", "normals"] {
        let Some(mut n) = r.vec3s(prim, name)? else {
            continue;
        };
        if name == "primvars:normals" {
            if let Some(idx) = r.ints(prim, "primvars:normals:indices")? {
                let bad = idx.iter().find(|&&i| i < 0 || i as usize >= n.len());
                if let Some(i) = bad {
                    return Err(r.err(
                        &format!("{prim}.{name}:indices"),
                        format!("index {i} out of range"),
                    ));
                }
                n = idx.iter().map(|&i| n[i as usize]).collect();
            }
        }
        let interp = match r.metadata(prim, name, "interpolation")? {
            Some(Value::Token(t)) => t.as_str().to_string(),
            Some(Value::String(s)) => s,
            _ => "vertex".into(),
        };
        return Ok((Some(n), interp));
    }
    Ok((None, String::new()))
}

/// Object → world. An identity transform keeps the authored values bit for
/// bit (so a stage murk wrote reads back the same IR); otherwise positions
/// go through the matrix and normals through its inverse-transpose.
fn place(mut mesh: TriangleMesh, normals: Option<Vec<[f32; 3]>>, world: &DMat4) -> TriangleMesh {
    if *world == DMat4::IDENTITY {
        mesh.normals = match normals {
            Some(ns) => ns
                .into_iter()
                .map(|n| {
                    let v = Vec3A::from(n);
                    if (v.length_squared() - 1.0).abs() < 1e-6 {
                        n
                    } else {
                        v.try_normalize().unwrap_or(Vec3A::Z).into()
                    }
                })
                .collect(),
            None => vertex_normals(&mesh.positions, &mesh.indices),
        };
        return mesh;
    }
    let m = Affine3A::from_mat4(Mat4::from_cols_array(
        &world.to_cols_array().map(|x| x as f32),
    ));
    to_world_mesh(mesh, normals, &m)
}

/// What a mesh's bound material gives: the IR material, the Material
/// prim's path, the diffuse colour and the emitted radiance.
type Bound = (Material, Option<String>, Option<[f32; 3]>, [f32; 3]);

/// The bound material; UsdPreviewSurface's `emissiveColor` (fallback
/// black) is the radiance of the mesh's front faces.
fn material(r: &mut Reader, prim: &str) -> Result<Bound> {
    const DARK: [f32; 3] = [0.0; 3];
    let grey = [0.18f32; 3];
    let Some(mat) = super::binding::bound_material(r, prim)? else {
        // Hydra's fallback surface shows displayColor.
        let dc = r
            .vec3s(prim, "primvars:displayColor")?
            .and_then(|v| v.first().copied());
        let c = dc.unwrap_or(grey);
        return Ok((Material::Diffuse { color: c }, None, Some(c), DARK));
    };
    if r.type_name(&mat)? != "Material" {
        return Err(r.err(
            prim,
            format!("material:binding targets {mat}, which is not a Material"),
        ));
    }
    let key = |k: &str| format!("murk:subsurface:{k}");
    let mut sss = SubsurfaceSettings {
        preset: r.token(&mat, &key("preset"))?,
        sigma_a: r.vec3(&mat, &key("sigma_a"))?,
        sigma_prime_s: r.vec3(&mat, &key("sigma_prime_s"))?,
        eta: r.f32(&mat, &key("eta"))?,
        scale: None,
    };
    if sss != SubsurfaceSettings::default() {
        // Coefficients are per mm: the stage's unit is 1000·metersPerUnit mm.
        sss.scale = Some(
            r.f32(&mat, &key("scale"))?
                .unwrap_or((1000.0 * r.meters_per_unit) as f32),
        );
        crate::bssrdf::material::resolve(&sss, &format!("{mat}.murk:subsurface"))
            .map_err(|e| r.err(&mat, e.to_string()))?;
        return Ok((Material::Subsurface(sss), Some(mat), None, DARK));
    }
    let shader = r
        .connection(&mat, "outputs:surface")?
        .map(|s| s.split('.').next().unwrap_or_default().to_string());
    let Some(shader) = shader else {
        r.warn(&mat, "has no outputs:surface; diffuse 0.18");
        return Ok((
            Material::Diffuse { color: grey },
            Some(mat),
            Some(grey),
            DARK,
        ));
    };
    let id = r.token(&shader, "info:id")?.unwrap_or_default();
    if id != "UsdPreviewSurface" {
        r.warn(
            &shader,
            format!("shader {id:?} is not a UsdPreviewSurface; diffuse 0.18"),
        );
        return Ok((
            Material::Diffuse { color: grey },
            Some(mat),
            Some(grey),
            DARK,
        ));
    }
    if r.connection(&shader, "inputs:diffuseColor")?.is_some() {
        r.warn(
            &shader,
            "a connected (textured) diffuseColor is not read; diffuse 0.18",
        );
        let emission = emissive_color(r, &shader)?;
        return Ok((
            Material::Diffuse { color: grey },
            Some(mat),
            Some(grey),
            emission,
        ));
    }
    let c = r.rgb(&shader, "inputs:diffuseColor")?.unwrap_or(grey);
    if c.iter().any(|x| *x < 0.0) {
        return Err(r.err(
            &format!("{shader}.inputs:diffuseColor"),
            format!("must be >= 0, got {c:?}"),
        ));
    }
    let emission = emissive_color(r, &shader)?;
    Ok((Material::Diffuse { color: c }, Some(mat), Some(c), emission))
}

/// UsdPreviewSurface `inputs:emissiveColor`: finite, >= 0; a connected
/// (textured) one is not read (black, one warning).
fn emissive_color(r: &mut Reader, shader: &str) -> Result<[f32; 3]> {
    let name = "inputs:emissiveColor";
    if r.connection(shader, name)?.is_some() {
        r.warn(
            shader,
            "a connected (textured) emissiveColor is not read; no emission",
        );
        return Ok([0.0; 3]);
    }
    let e = r.rgb(shader, name)?.unwrap_or([0.0; 3]);
    if !e.iter().all(|x| x.is_finite() && *x >= 0.0) {
        return Err(r.err(
            &format!("{shader}.{name}"),
            format!("must be finite and >= 0, got {e:?}"),
        ));
    }
    Ok(e)
}
