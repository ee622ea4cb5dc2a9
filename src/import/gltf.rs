//! glTF 2.0 importer (.gltf/.glb): meshes, the first perspective camera and
//! KHR_lights_punctual lights of the default scene, all in world space.
//!
//! Light units. glTF gives photometric quantities, pbrt-v2 radiometric ones;
//! we convert once here with the luminous efficacy 683 lm/W (the SI
//! definition of the candela at 555 nm, as Blender's and Filament's exporters
//! use):
//! - point and spot `intensity` is in candela (lm/sr):
//!   pbrt `I` [W/sr] = color · intensity / 683;
//! - directional `intensity` is illuminance in lux (lm/m²):
//!   pbrt distant `L` [W/m², irradiance on a surface facing it] = color · intensity / 683;
//! - spot `innerConeAngle`/`outerConeAngle` are half-angles in radians:
//!   pbrt `coneangle` = degrees(outer), `conedelta` = degrees(outer − inner);
//! - lights sit at their node's world origin and shine down the node's −Z;
//!   `range` is dropped (pbrt lights have none) and node scale does not
//!   change intensity.

use std::path::Path;

use glam::{Affine3A, Mat4, Vec3A};
use gltf::khr_lights_punctual::Kind;
use serde::Serialize;
use serde_json::Value;

use crate::error::{Error, Result};
use crate::import::obj::{read_tobj, to_world_mesh, DEFAULT_GREY};
use crate::scene::{CameraSettings, LightSettings, Material, SubsurfaceSettings, TriangleMesh};

/// lm/W: converts glTF photometric light units to watts.
pub const LUMENS_PER_WATT: f32 = 683.0;

/// What a glTF file's default scene holds, in world space.
#[derive(Clone, Debug)]
pub struct GltfScene {
    pub meshes: Vec<TriangleMesh>,
    /// The first perspective camera met walking the default scene.
    pub camera: Option<GltfCamera>,
    pub lights: Vec<LightSettings>,
    /// Every material of the document, by index.
    pub materials: Vec<MaterialInfo>,
}

/// A glTF perspective camera placed in world space (it looks down its −Z,
/// +Y up, +X to the image's right: a right-handed frame).
#[derive(Clone, Debug, Serialize)]
pub struct GltfCamera {
    pub name: String,
    pub position: [f32; 3],
    /// Unit viewing direction (the node's −Z).
    pub forward: [f32; 3],
    /// Unit up (the node's +Y, made perpendicular to `forward`).
    pub up: [f32; 3],
    /// Full vertical field of view in degrees.
    pub yfov_degrees: f32,
    pub aspect_ratio: Option<f32>,
    pub extras: Option<Value>,
}

impl GltfCamera {
    /// pbrt-style camera for an image of `aspect` = width/height. glTF fixes
    /// the vertical angle, `CameraSettings::fov` spans the shorter axis, so a
    /// portrait image needs the horizontal angle 2·atan(tan(yfov/2)·aspect).
    pub fn to_camera_settings(&self, aspect: f32) -> CameraSettings {
        let fov = if aspect >= 1.0 {
            self.yfov_degrees
        } else {
            let half = (self.yfov_degrees.to_radians() * 0.5).tan() * aspect;
            2.0 * half.atan().to_degrees()
        };
        let p = Vec3A::from(self.position);
        CameraSettings {
            from: self.position,
            to: (p + Vec3A::from(self.forward)).into(),
            up: self.up,
            fov,
            right_handed: true,
            clip: None,
        }
    }
}

/// One material of the file, for the scene and for `murk info`.
#[derive(Clone, Debug, Serialize)]
pub struct MaterialInfo {
    pub name: String,
    /// "diffuse" or "subsurface".
    pub kind: String,
    /// Base colour (glTF) or Kd (OBJ), linear RGB.
    pub color: [f32; 3],
    pub extras_keys: Vec<String>,
    #[serde(skip)]
    pub material: Material,
    #[serde(skip)]
    pub extras: Option<Value>,
}

/// Loads a .gltf or .glb. Node transforms (matrix or TRS) compose down the
/// hierarchy and `to_world` goes on top; normals follow the inverse-transpose
/// and are computed (area-weighted) when a primitive has none. Only
/// `Triangles` primitives are read; images are never decoded.
pub fn load_gltf(path: &Path, to_world: &Affine3A) -> Result<GltfScene> {
    Ok(read_scene(path, to_world)?.0)
}

/// Parses the document and its buffers with panics caught (a dependency's
/// panic is caught at the importer boundary, ARCHITECTURE.md).
fn open(path: &Path) -> Result<(gltf::Document, Vec<gltf::buffer::Data>)> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let base = path.parent().unwrap_or(Path::new("."));
    let r = std::panic::catch_unwind(|| {
        let g = gltf::Gltf::from_slice(&bytes)?;
        let buffers = gltf::import_buffers(&g.document, Some(base), g.blob)?;
        Ok::<_, gltf::Error>((g.document, buffers))
    });
    match r {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err(Error::invalid(path, gltf_field(&e), e.to_string())),
        Err(_) => Err(Error::invalid(
            path,
            "gltf",
            "the glTF parser panicked (corrupt file)",
        )),
    }
}

fn gltf_field(e: &gltf::Error) -> String {
    match e {
        gltf::Error::Validation(v) => v
            .first()
            .map(|(p, _)| p.as_str().to_string())
            .unwrap_or_else(|| "gltf".into()),
        gltf::Error::BufferLength { buffer, .. } => format!("buffers[{buffer}]"),
        gltf::Error::Binary(_) => "glb".into(),
        gltf::Error::Deserialize(_) => "json".into(),
        _ => "buffers".into(),
    }
}

fn extras_value(path: &Path, field: &str, x: &gltf::json::Extras) -> Result<Option<Value>> {
    x.as_ref()
        .map(|raw| serde_json::from_str(raw.get()))
        .transpose()
        .map_err(|e| Error::invalid(path, format!("{field}.extras"), e.to_string()))
}

fn keys(v: &Option<Value>) -> Vec<String> {
    match v {
        Some(Value::Object(m)) => m.keys().cloned().collect(),
        _ => Vec::new(),
    }
}

/// `extras.murk.subsurface` (or a flat `"murk.subsurface"` key) → settings.
fn subsurface(
    path: &Path,
    field: &str,
    extras: &Option<Value>,
) -> Result<Option<SubsurfaceSettings>> {
    let Some(Value::Object(x)) = extras else {
        return Ok(None);
    };
    let v = x
        .get("murk")
        .and_then(|m| m.get("subsurface"))
        .or_else(|| x.get("murk.subsurface"));
    v.map(|v| {
        SubsurfaceSettings::deserialize(v).map_err(|e| {
            Error::invalid(
                path,
                format!("{field}.extras.murk.subsurface"),
                e.to_string(),
            )
        })
    })
    .transpose()
}

use serde::Deserialize as _;

fn material_info(path: &Path, m: &gltf::Material) -> Result<MaterialInfo> {
    let field = match (m.index(), m.name()) {
        (Some(i), Some(n)) => format!("materials[{i}] {n:?}"),
        (Some(i), None) => format!("materials[{i}]"),
        (None, _) => "default material".into(),
    };
    let extras = extras_value(path, &field, m.extras())?;
    let c = m.pbr_metallic_roughness().base_color_factor();
    let color = [c[0], c[1], c[2]];
    let material = match subsurface(path, &field, &extras)? {
        Some(s) => Material::Subsurface(s),
        None => Material::Diffuse { color },
    };
    Ok(MaterialInfo {
        name: m.name().unwrap_or("").to_string(),
        kind: kind_name(&material).into(),
        color,
        extras_keys: keys(&extras),
        material,
        extras,
    })
}

fn kind_name(m: &Material) -> &'static str {
    match m {
        Material::Diffuse { .. } => "diffuse",
        Material::Subsurface(_) => "subsurface",
    }
}

/// glTF 2.0 §3.5.3: nodes form strict trees (no node has two parents, and
/// scene roots have none). A file that shares children would make the walk
/// visit a node once per path, exponentially many times, so it is refused.
fn check_tree(path: &Path, doc: &gltf::Document, scene: &gltf::Scene) -> Result<()> {
    let mut parent = vec![false; doc.nodes().len()];
    let mut claim = |i: usize, field: String| {
        if std::mem::replace(&mut parent[i], true) {
            Err(Error::invalid(
                path,
                field,
                format!("node {i} has more than one parent (glTF nodes form trees)"),
            ))
        } else {
            Ok(())
        }
    };
    for n in doc.nodes() {
        for c in n.children() {
            claim(c.index(), format!("nodes[{}].children", n.index()))?;
        }
    }
    let mut roots = vec![false; doc.nodes().len()];
    for n in scene.nodes() {
        if parent[n.index()] || std::mem::replace(&mut roots[n.index()], true) {
            return Err(Error::invalid(
                path,
                format!("scenes[{}].nodes", scene.index()),
                format!("node {} is listed twice or also has a parent", n.index()),
            ));
        }
    }
    Ok(())
}

/// Everything of the default scene, plus every camera met (for `murk info`)
/// and the extras of each object that has some.
fn read_scene(
    path: &Path,
    to_world: &Affine3A,
) -> Result<(GltfScene, Vec<GltfCamera>, Vec<ExtrasInfo>)> {
    let (doc, buffers) = open(path)?;
    let materials = doc
        .materials()
        .map(|m| material_info(path, &m))
        .collect::<Result<Vec<_>>>()?;
    // glTF's default material: baseColorFactor 1, no extras (spec §3.9.1).
    let color = [1.0; 3];
    let default_material = MaterialInfo {
        name: String::new(),
        kind: "diffuse".into(),
        color,
        extras_keys: Vec::new(),
        material: Material::Diffuse { color },
        extras: None,
    };
    let mut w = Walk {
        path,
        buffers: &buffers,
        materials: &materials,
        default_material: &default_material,
        meshes: Vec::new(),
        cameras: Vec::new(),
        lights: Vec::new(),
        extras: Vec::new(),
    };
    for m in &materials {
        w.note_extras(format!("material {:?}", m.name), &m.extras);
    }
    let Some(scene) = doc.default_scene().or_else(|| doc.scenes().next()) else {
        return Err(Error::invalid(path, "scenes", "the file has no scene"));
    };
    let ex = extras_value(path, "scene", scene.extras())?;
    w.note_extras("scene".into(), &ex);
    check_tree(path, &doc, &scene)?;
    // Explicit stack with a depth bound: a corrupt file may hold a node cycle.
    let limit = doc.nodes().len() + 1;
    let mut stack: Vec<(gltf::Node, Affine3A, usize)> =
        scene.nodes().map(|n| (n, *to_world, 0)).collect();
    stack.reverse();
    while let Some((node, parent, depth)) = stack.pop() {
        if depth > limit {
            return Err(Error::invalid(
                path,
                format!("nodes[{}].children", node.index()),
                "node hierarchy has a cycle",
            ));
        }
        let local = Affine3A::from_mat4(Mat4::from_cols_array_2d(&node.transform().matrix()));
        let world = parent * local;
        w.node(&node, &world)?;
        let mut kids: Vec<_> = node.children().map(|c| (c, world, depth + 1)).collect();
        kids.reverse();
        stack.extend(kids);
    }
    let (meshes, cameras, lights, extras) = (w.meshes, w.cameras, w.lights, w.extras);
    let scene = GltfScene {
        meshes,
        camera: cameras.first().cloned(),
        lights,
        materials,
    };
    Ok((scene, cameras, extras))
}

struct Walk<'a> {
    path: &'a Path,
    buffers: &'a [gltf::buffer::Data],
    materials: &'a [MaterialInfo],
    default_material: &'a MaterialInfo,
    meshes: Vec<TriangleMesh>,
    cameras: Vec<GltfCamera>,
    lights: Vec<LightSettings>,
    extras: Vec<ExtrasInfo>,
}

impl Walk<'_> {
    fn note_extras(&mut self, owner: String, v: &Option<Value>) {
        if v.is_some() {
            self.extras.push(ExtrasInfo {
                owner,
                keys: keys(v),
            });
        }
    }

    fn node(&mut self, node: &gltf::Node, world: &Affine3A) -> Result<()> {
        let field = format!("nodes[{}]", node.index());
        let node_extras = extras_value(self.path, &field, node.extras())?;
        self.note_extras(
            format!("node {:?}", node.name().unwrap_or(&field)),
            &node_extras,
        );
        let origin: [f32; 3] = world.translation.into();
        let minus_z = world.transform_vector3a(-Vec3A::Z).normalize_or_zero();
        if let Some(cam) = node.camera() {
            let cfield = format!("cameras[{}]", cam.index());
            let extras = extras_value(self.path, &cfield, cam.extras())?;
            self.note_extras(
                format!("camera {:?}", cam.name().unwrap_or(&cfield)),
                &extras,
            );
            if let gltf::camera::Projection::Perspective(p) = cam.projection() {
                let y = world.transform_vector3a(Vec3A::Y);
                let up = (y - minus_z * y.dot(minus_z)).normalize_or_zero();
                if minus_z == Vec3A::ZERO
                    || up == Vec3A::ZERO
                    || !(p.yfov() > 0.0 && p.yfov() < std::f32::consts::PI)
                {
                    return Err(Error::invalid(
                        self.path,
                        cfield,
                        "degenerate camera (transform or yfov)",
                    ));
                }
                self.cameras.push(GltfCamera {
                    name: cam.name().unwrap_or("").into(),
                    position: origin,
                    forward: minus_z.into(),
                    up: up.into(),
                    yfov_degrees: p.yfov().to_degrees(),
                    aspect_ratio: p.aspect_ratio(),
                    extras,
                });
            }
        }
        if let Some(light) = node.light() {
            let lfield = format!("extensions.KHR_lights_punctual.lights[{}]", light.index());
            let c = Vec3A::from(light.color()) * light.intensity() / LUMENS_PER_WATT;
            if !c.is_finite() || c.min_element() < 0.0 || minus_z == Vec3A::ZERO {
                return Err(Error::invalid(
                    self.path,
                    lfield,
                    "negative or non-finite colour/intensity, or degenerate transform",
                ));
            }
            let c: [f32; 3] = c.into();
            self.lights.push(match light.kind() {
                Kind::Point => LightSettings::Point {
                    position: origin,
                    intensity: c,
                    scale: 1.0,
                },
                Kind::Spot {
                    inner_cone_angle,
                    outer_cone_angle,
                } => LightSettings::Spot {
                    from: origin,
                    to: (Vec3A::from(origin) + minus_z).into(),
                    intensity: c,
                    coneangle: outer_cone_angle.to_degrees(),
                    conedelta: (outer_cone_angle - inner_cone_angle).to_degrees(),
                    scale: 1.0,
                },
                Kind::Directional => LightSettings::Distant {
                    direction: Some(minus_z.into()),
                    from: None,
                    to: None,
                    l: c,
                    scale: 1.0,
                },
            });
        }
        if let Some(mesh) = node.mesh() {
            self.mesh(&mesh, world, &node_extras)?;
        }
        Ok(())
    }

    fn mesh(
        &mut self,
        mesh: &gltf::Mesh,
        world: &Affine3A,
        node_extras: &Option<Value>,
    ) -> Result<()> {
        let n_prims = mesh.primitives().len();
        let base = match mesh.name() {
            Some(n) => n.to_string(),
            None => format!("{}#{}", self.path.display(), mesh.index()),
        };
        for prim in mesh.primitives() {
            if prim.mode() != gltf::mesh::Mode::Triangles {
                continue;
            }
            let field = format!("meshes[{}].primitives[{}]", mesh.index(), prim.index());
            let reader = prim.reader(|b| self.buffers.get(b.index()).map(|d| &d.0[..]));
            let positions: Vec<[f32; 3]> = reader
                .read_positions()
                .ok_or_else(|| {
                    Error::invalid(
                        self.path,
                        format!("{field}.attributes.POSITION"),
                        "missing or unreadable",
                    )
                })?
                .collect();
            let n = positions.len();
            if n != prim
                .get(&gltf::Semantic::Positions)
                .map_or(0, |a| a.count())
            {
                return Err(Error::invalid(
                    self.path,
                    format!("{field}.attributes.POSITION"),
                    "accessor runs past its buffer",
                ));
            }
            if positions.iter().flatten().any(|v| !v.is_finite()) {
                return Err(Error::invalid(
                    self.path,
                    format!("{field}.attributes.POSITION"),
                    "not finite",
                ));
            }
            let flat: Vec<u32> = match reader.read_indices() {
                Some(ix) => ix.into_u32().collect(),
                None => (0..n as u32).collect(),
            };
            if prim.indices().is_some_and(|a| a.count() != flat.len()) {
                return Err(Error::invalid(
                    self.path,
                    format!("{field}.indices"),
                    "accessor runs past its buffer",
                ));
            }
            if !flat.len().is_multiple_of(3) {
                return Err(Error::invalid(
                    self.path,
                    format!("{field}.indices"),
                    format!("{} indices is not a multiple of 3", flat.len()),
                ));
            }
            if let Some(bad) = flat.iter().find(|&&k| k as usize >= n) {
                return Err(Error::invalid(
                    self.path,
                    format!("{field}.indices"),
                    format!("index {bad} out of range ({n} vertices)"),
                ));
            }
            let indices = flat.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
            let normals = reader
                .read_normals()
                .map(|it| it.collect::<Vec<_>>())
                .filter(|ns| ns.len() == n && ns.iter().flatten().all(|v| v.is_finite()));
            let mi = match prim.material().index() {
                Some(i) => &self.materials[i],
                None => self.default_material,
            };
            let name = if n_prims > 1 {
                format!("{base}/{}", prim.index())
            } else {
                base.clone()
            };
            let m = TriangleMesh {
                name,
                positions,
                normals: Vec::new(),
                indices,
                material: mi.material.clone(),
                material_name: mi.name.clone(),
                material_extras: mi.extras.clone(),
                node_extras: node_extras.clone(),
            };
            self.meshes.push(to_world_mesh(m, normals, world));
        }
        Ok(())
    }
}

/// Keys of one object's `extras` (for `murk info`).
#[derive(Clone, Debug, Serialize)]
pub struct ExtrasInfo {
    /// e.g. `material "cube_instance_material"`, `camera "default"`.
    pub owner: String,
    pub keys: Vec<String>,
}

/// One mesh for `murk info`.
#[derive(Clone, Debug, Serialize)]
pub struct MeshInfo {
    pub name: String,
    pub triangles: usize,
    pub vertices: usize,
    pub material: String,
}

/// `murk info` for a mesh file (.obj/.gltf/.glb), in file coordinates.
#[derive(Clone, Debug, Serialize)]
pub struct MeshFileInfo {
    /// "obj", "gltf" or "glb".
    pub format: String,
    pub meshes: Vec<MeshInfo>,
    pub materials: Vec<MaterialInfo>,
    pub cameras: Vec<GltfCamera>,
    pub lights: Vec<LightSettings>,
    pub extras: Vec<ExtrasInfo>,
}

/// Summary of a mesh file, dispatched on its extension.
pub fn mesh_info(path: &Path) -> Result<MeshFileInfo> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
        .unwrap_or_default();
    let summary = |m: &TriangleMesh| MeshInfo {
        name: m.name.clone(),
        triangles: m.indices.len(),
        vertices: m.positions.len(),
        material: m.material_name.clone(),
    };
    match ext.as_str() {
        "obj" => {
            let scene = crate::import::obj::load_obj(path, &Affine3A::IDENTITY)?;
            let (_, mats) = read_tobj(path)?;
            let materials = mats
                .unwrap_or_default()
                .into_iter()
                .map(|m| {
                    let color = m.diffuse.unwrap_or(DEFAULT_GREY);
                    MaterialInfo {
                        name: m.name,
                        kind: "diffuse".into(),
                        color,
                        extras_keys: Vec::new(),
                        material: Material::Diffuse { color },
                        extras: None,
                    }
                })
                .collect();
            Ok(MeshFileInfo {
                format: ext,
                meshes: scene.meshes.iter().map(summary).collect(),
                materials,
                cameras: Vec::new(),
                lights: Vec::new(),
                extras: Vec::new(),
            })
        }
        "gltf" | "glb" => {
            let (scene, cameras, extras) = read_scene(path, &Affine3A::IDENTITY)?;
            Ok(MeshFileInfo {
                format: ext,
                meshes: scene.meshes.iter().map(summary).collect(),
                materials: scene.materials,
                cameras,
                lights: scene.lights,
                extras,
            })
        }
        _ => Err(Error::invalid(
            path,
            "extension",
            format!("{ext:?} is not .obj, .gltf or .glb"),
        )),
    }
}
