//! glTF 2.0 importer (.gltf/.glb): meshes, cameras and KHR_lights_punctual
//! lights of the default scene, all in world space. `camera.rs` holds the
//! cameras and the light units, `materials.rs` the material mapping,
//! `extensions.rs` which extensions murk reads, `bounds.rs` the indices
//! and byte ranges checked first, `primitive.rs` the accessors and
//! triangulation.

mod bounds;
mod camera;
mod extensions;
mod materials;
mod primitive;

use std::path::Path;

use glam::{Affine3A, Mat4, Vec3A};
use serde::Serialize;
use serde_json::Value;

pub use camera::{CameraProjection, GltfCamera, LUMENS_PER_WATT};
pub use extensions::{HONOURED as HONOURED_EXTENSIONS, READ as READ_EXTENSIONS};
pub use materials::{subsurface_from_volume, MaterialInfo};

use crate::error::{Error, Result};
use crate::import::assets::AssetRoot;
use crate::import::obj::{read_tobj, to_world_mesh, DEFAULT_GREY};
use crate::scene::{LightSettings, TriangleMesh};

/// What a glTF file's default scene holds, in world space.
#[derive(Clone, Debug)]
pub struct GltfScene {
    pub meshes: Vec<TriangleMesh>,
    /// The first camera met walking the default scene.
    pub camera: Option<GltfCamera>,
    pub lights: Vec<LightSettings>,
    /// The lights' node names (KHR_lights_punctual: the node places the light).
    pub light_names: Vec<crate::scene::LightName>,
    /// Every material of the document, by index.
    pub materials: Vec<MaterialInfo>,
    /// One line per thing read but not rendered as the file says
    /// (`file: field: message`), for the CLI to print.
    pub warnings: Vec<String>,
}

/// Loads a .gltf or .glb. Node transforms (matrix or TRS) compose down the
/// hierarchy and `to_world` goes on top; normals follow the inverse-transpose
/// and are computed (area-weighted) when a primitive has none. Triangle
/// lists, strips and fans are read; images are never decoded.
pub fn load_gltf(path: &Path, to_world: &Affine3A) -> Result<GltfScene> {
    load_gltf_in(path, to_world, &AssetRoot::any())
}

/// `load_gltf` with its buffer files allowed anywhere under `root`.
pub fn load_gltf_in(path: &Path, to_world: &Affine3A, root: &AssetRoot) -> Result<GltfScene> {
    Ok(read_scene(path, to_world, root)?.0)
}

/// Parses the document, checks its extensions and loads its buffers, with
/// panics caught (a dependency's panic is caught at the importer boundary,
/// ARCHITECTURE.md). Returns the warnings about unread extensions.
fn open(
    path: &Path,
    root: &AssetRoot,
) -> Result<(gltf::Document, Vec<gltf::buffer::Data>, Vec<String>)> {
    let bytes = crate::fs::read_capped(path, crate::limits::MAX_BINARY_BYTES)?;
    let base = path.parent().unwrap_or(Path::new("."));
    let caught = |what: &str| {
        Error::invalid(
            path,
            "gltf",
            format!("the glTF {what} panicked (corrupt file)"),
        )
    };
    let g = crate::error::catch_panic(|| gltf::Gltf::from_slice_without_validation(&bytes))
        .map_err(|_| caught("parser"))?
        .map_err(|e| Error::invalid(path, gltf_field(&e), e.to_string()))?;
    // Indices and byte ranges first: the validator and readers trust them.
    let glb;
    let json: &[u8] = if bytes.starts_with(b"glTF") {
        glb = gltf::Glb::from_slice(&bytes)
            .map_err(|e| Error::invalid(path, "glb", e.to_string()))?;
        &glb.json
    } else {
        &bytes
    };
    let raw: Value =
        serde_json::from_slice(json).map_err(|e| Error::invalid(path, "json", e.to_string()))?;
    bounds::check_indices(path, &raw)?;
    bounds::check_ranges(path, &raw)?;
    drop(raw);
    crate::error::catch_panic(|| extensions::validate(path, &g.document))
        .map_err(|_| caught("validator"))??;
    let warnings = extensions::check(path, &g.document)?;
    let doc = g.document;
    let blob = g.blob;
    check_buffer_uris(path, &doc, base, root)?;
    let buffers = crate::error::catch_panic(|| gltf::import_buffers(&doc, Some(base), blob))
        .map_err(|_| caught("buffer loader"))?
        .map_err(|e| Error::invalid(path, gltf_field(&e), e.to_string()))?;
    Ok((doc, buffers, warnings))
}

/// Every external buffer lies inside the asset root and is a regular file
/// no larger than murk reads whole, checked before the crate opens it.
fn check_buffer_uris(
    path: &Path,
    doc: &gltf::Document,
    base: &Path,
    root: &AssetRoot,
) -> Result<()> {
    for b in doc.buffers() {
        let gltf::buffer::Source::Uri(uri) = b.source() else {
            continue;
        };
        if uri.starts_with("data:") {
            continue;
        }
        let field = format!("buffers[{}].uri", b.index());
        let decoded = percent_decode(uri);
        let p = root.resolve(base, Path::new(&decoded), path, &field)?;
        let len = crate::fs::regular_file(&p)?;
        if len > crate::limits::MAX_BINARY_BYTES {
            return Err(Error::invalid(
                path,
                field,
                format!("{len} bytes is too large"),
            ));
        }
    }
    Ok(())
}

/// RFC 3986 percent-decoding of a relative URI reference (glTF 2.0 §3.1:
/// buffer URIs are URIs, so `%20` is a space).
fn percent_decode(s: &str) -> String {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        let hex = |c: u8| (c as char).to_digit(16);
        if b[i] == b'%' && i + 2 < b.len() {
            if let (Some(h), Some(l)) = (hex(b[i + 1]), hex(b[i + 2])) {
                out.push((h * 16 + l) as u8);
                i += 3;
                continue;
            }
        }
        out.push(b[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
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

pub(super) fn extras_value(
    path: &Path,
    field: &str,
    x: &gltf::json::Extras,
) -> Result<Option<Value>> {
    x.as_ref()
        .map(|raw| serde_json::from_str(raw.get()))
        .transpose()
        .map_err(|e| Error::invalid(path, format!("{field}.extras"), e.to_string()))
}

pub(super) fn keys(v: &Option<Value>) -> Vec<String> {
    match v {
        Some(Value::Object(m)) => m.keys().cloned().collect(),
        _ => Vec::new(),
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
    root: &AssetRoot,
) -> Result<(GltfScene, Vec<GltfCamera>, Vec<ExtrasInfo>)> {
    let (doc, buffers, warnings) = open(path, root)?;
    // Belt and braces: the accessors are checked before the crate reads
    // them, and a panic left in its readers is still an error, not a crash.
    crate::error::catch_panic(|| walk_scene(path, to_world, &doc, &buffers, warnings))
        .unwrap_or_else(|_| {
            Err(Error::invalid(
                path,
                "gltf",
                "the glTF reader panicked (corrupt file)",
            ))
        })
}

/// One node's local transform, or an error naming it: matrices must be
/// finite, affine and invertible. `Ok(None)` for a TRS with a zero scale,
/// which hides its subtree (glTF allows it; it has no surface to render).
fn local_transform(path: &Path, node: &gltf::Node) -> Result<Option<Affine3A>> {
    let field = format!("nodes[{}]", node.index());
    match node.transform() {
        gltf::scene::Transform::Matrix { matrix } => {
            let m = Mat4::from_cols_array_2d(&matrix);
            let bad = |msg: &str| {
                Err(Error::invalid(
                    path,
                    format!("{field}.matrix"),
                    msg.to_string(),
                ))
            };
            if !m.is_finite() {
                return bad("not finite");
            }
            if (m.row(3) - glam::Vec4::W).abs().max_element() > 1e-6 {
                return bad("is not affine (last row must be 0 0 0 1)");
            }
            let a = Affine3A::from_mat4(m);
            if a.matrix3.determinant().abs() < 1e-12 {
                return bad("has a zero determinant (singular)");
            }
            Ok(Some(a))
        }
        t => {
            let (tr, rot, sc) = t.clone().decomposed();
            if !tr.iter().chain(&rot).chain(&sc).all(|v| v.is_finite()) {
                return Err(Error::invalid(
                    path,
                    field,
                    "translation, rotation or scale not finite",
                ));
            }
            if sc.contains(&0.0) {
                return Ok(None);
            }
            Ok(Some(Affine3A::from_mat4(Mat4::from_cols_array_2d(
                &t.matrix(),
            ))))
        }
    }
}

fn walk_scene(
    path: &Path,
    to_world: &Affine3A,
    doc: &gltf::Document,
    buffers: &[gltf::buffer::Data],
    mut warnings: Vec<String>,
) -> Result<(GltfScene, Vec<GltfCamera>, Vec<ExtrasInfo>)> {
    // σ of volumes is per file unit; the [[mesh]] transform's scale converts.
    let unit = to_world.matrix3.determinant().abs().cbrt();
    let materials = doc
        .materials()
        .map(|m| materials::material_info(path, &m, unit, &mut warnings))
        .collect::<Result<Vec<_>>>()?;
    // glTF's default material: baseColorFactor 1, no extras (spec §3.9.1).
    let default_material = MaterialInfo::diffuse(String::new(), [1.0; 3]);
    let mut w = Walk {
        path,
        buffers,
        materials: &materials,
        default_material: &default_material,
        meshes: Vec::new(),
        cameras: Vec::new(),
        lights: Vec::new(),
        light_names: Vec::new(),
        extras: Vec::new(),
        warnings,
    };
    for m in &materials {
        w.note_extras(format!("material {:?}", m.name), &m.extras);
    }
    let Some(scene) = doc.default_scene().or_else(|| doc.scenes().next()) else {
        return Err(Error::invalid(path, "scenes", "the file has no scene"));
    };
    let ex = extras_value(path, "scene", scene.extras())?;
    w.note_extras("scene".into(), &ex);
    check_tree(path, doc, &scene)?;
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
        let Some(local) = local_transform(path, &node)? else {
            w.warnings.push(format!(
                "{}: nodes[{}].scale: a zero scale hides the node and its children; not rendered",
                path.display(),
                node.index()
            ));
            continue;
        };
        let world = parent * local;
        w.node(&node, &world)?;
        let mut kids: Vec<_> = node.children().map(|c| (c, world, depth + 1)).collect();
        kids.reverse();
        stack.extend(kids);
    }
    let Walk {
        meshes,
        cameras,
        lights,
        light_names,
        extras,
        warnings,
        ..
    } = w;
    let scene = GltfScene {
        meshes,
        camera: cameras.first().cloned(),
        lights,
        light_names,
        materials,
        warnings,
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
    light_names: Vec<crate::scene::LightName>,
    extras: Vec<ExtrasInfo>,
    warnings: Vec<String>,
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
            let y = world.transform_vector3a(Vec3A::Y);
            let c = camera::camera(self.path, &cam, origin, y, minus_z, extras)?;
            self.cameras.push(c);
        }
        if let Some(light) = node.light() {
            let l = camera::light(self.path, &light, origin, minus_z)?;
            self.lights.push(l);
            // The node's name, else the light's own (as DCCs show them).
            let name = node
                .name()
                .or(light.name())
                .map(str::to_string)
                .or_else(|| Some(format!("light{}", light.index())));
            self.light_names.push(crate::scene::LightName {
                name,
                ..Default::default()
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
            let field = format!("meshes[{}].primitives[{}]", mesh.index(), prim.index());
            let Some(p) =
                primitive::read(self.path, self.buffers, &prim, &field, &mut self.warnings)?
            else {
                continue;
            };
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
                positions: p.positions,
                normals: Vec::new(),
                indices: p.triangles,
                material: mi.material.clone(),
                material_name: mi.name.clone(),
                material_extras: mi.extras.clone(),
                node_extras: node_extras.clone(),
                emission: mi.emission,
            };
            self.meshes.push(to_world_mesh(m, p.normals, world));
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
    /// Unread extensions and what renders otherwise than the file says.
    pub warnings: Vec<String>,
}

/// Summary of a mesh file, dispatched on its extension.
pub fn mesh_info(path: &Path) -> Result<MeshFileInfo> {
    let kind = crate::fs::FileKind::of(path);
    let ext = kind.extension().to_string();
    let summary = |m: &TriangleMesh| MeshInfo {
        name: m.name.clone(),
        triangles: m.indices.len(),
        vertices: m.positions.len(),
        material: m.material_name.clone(),
    };
    match kind {
        crate::fs::FileKind::Obj => {
            let scene = crate::import::obj::load_obj(path, &Affine3A::IDENTITY)?;
            let (_, mats) = read_tobj(path, &AssetRoot::of_input(path)?)?;
            let materials = mats
                .unwrap_or_default()
                .into_iter()
                .map(|m| MaterialInfo::diffuse(m.name, m.diffuse.unwrap_or(DEFAULT_GREY)))
                .collect();
            Ok(MeshFileInfo {
                format: ext,
                meshes: scene.meshes.iter().map(summary).collect(),
                materials,
                cameras: Vec::new(),
                lights: Vec::new(),
                extras: Vec::new(),
                warnings: Vec::new(),
            })
        }
        crate::fs::FileKind::Gltf | crate::fs::FileKind::Glb => {
            let (scene, cameras, extras) =
                read_scene(path, &Affine3A::IDENTITY, &AssetRoot::of_input(path)?)?;
            Ok(MeshFileInfo {
                format: ext,
                meshes: scene.meshes.iter().map(summary).collect(),
                materials: scene.materials,
                cameras,
                lights: scene.lights,
                extras,
                warnings: scene.warnings,
            })
        }
        _ => Err(Error::invalid(
            path,
            "extension",
            format!("{ext:?} is not .obj, .gltf or .glb"),
        )),
    }
}
