//! Triangle meshes and their materials in the IR.

use serde::{Deserialize, Serialize};

/// Surface material of a mesh.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum Material {
    /// Lambertian reflector of the given albedo.
    Diffuse { color: [f32; 3] },
    /// Dipole-diffusion translucent material (docs/user/subsurface.md).
    Subsurface(SubsurfaceSettings),
}

/// `material = { kind = "subsurface", ... }` or glTF
/// `extras.murk.subsurface`: either a Jensen et al. 2001 preset or explicit
/// coefficients in mm⁻¹, converted to scene units by `scale`.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SubsurfaceSettings {
    pub preset: Option<String>,
    pub sigma_a: Option<[f32; 3]>,
    pub sigma_prime_s: Option<[f32; 3]>,
    pub eta: Option<f32>,
    pub scale: Option<f32>,
}

/// An indexed triangle mesh in world space (transforms already applied).
#[derive(Clone, Debug)]
pub struct TriangleMesh {
    /// Object/mesh name from the file (or `file#index` when unnamed).
    pub name: String,
    pub positions: Vec<[f32; 3]>,
    /// Per-vertex unit normals, the same length as `positions`.
    pub normals: Vec<[f32; 3]>,
    pub indices: Vec<[u32; 3]>,
    pub material: Material,
    /// Name of the material in the file ("" when none).
    pub material_name: String,
    /// The glTF material's `extras`, untouched (None for OBJ).
    pub material_extras: Option<serde_json::Value>,
    /// The glTF node's `extras`, untouched.
    pub node_extras: Option<serde_json::Value>,
    /// Radiance leaving the front faces (counter-clockwise winding), as
    /// glTF's and UsdPreviewSurface's emission; zero: the mesh emits
    /// nothing. An emitting mesh is also a light (`LightSettings::Mesh`).
    pub emission: [f32; 3],
}

impl TriangleMesh {
    /// Whether the mesh emits light.
    pub fn emits(&self) -> bool {
        self.emission.iter().any(|c| *c > 0.0)
    }

    /// Total surface area.
    pub fn area(&self) -> f64 {
        self.indices
            .iter()
            .map(|t| {
                let p = |i: u32| glam::DVec3::from(self.positions[i as usize].map(|v| v as f64));
                let (a, b, c) = (p(t[0]), p(t[1]), p(t[2]));
                0.5 * (b - a).cross(c - a).length()
            })
            .sum()
    }
}

/// A mesh moving over the shutter: its (time in frames, object → world)
/// keys, times increasing, as a `[[volume]]`'s (`scene::motion`). The
/// mesh's `positions` are its pose at the frame, the keys interpolated at
/// t = 0 (`AnimatedTransform::at(0)`), where lights, the dipole and a
/// closed shutter see it.
#[derive(Clone, Debug, PartialEq)]
pub struct MeshMotion {
    /// Index into `Scene::meshes`.
    pub mesh: usize,
    pub keys: Vec<(f32, glam::Affine3A)>,
}

/// Why a moving mesh is held at its pose at the frame: an emitting mesh is
/// a light, sampled at the frame; a translucent one is shaded from the
/// dipole's points (or its face planes) at the frame. None: it may move.
pub fn why_still(mesh: &TriangleMesh) -> Option<&'static str> {
    if mesh.emits() {
        return Some("it emits (mesh lights are sampled in their pose at the frame)");
    }
    match mesh.material {
        Material::Subsurface(_) => {
            Some("it is translucent (subsurface is shaded in its pose at the frame)")
        }
        Material::Diffuse { .. } => None,
    }
}

/// `motion` without the meshes that cannot move (`why_still`), each named
/// in one warning line (`where_` prefixes it: the scene file or the stage).
pub fn movable(
    meshes: &[TriangleMesh],
    motion: Vec<MeshMotion>,
    where_: &str,
    warnings: &mut Vec<String>,
) -> Vec<MeshMotion> {
    motion
        .into_iter()
        .filter(|m| match meshes.get(m.mesh).and_then(why_still) {
            Some(why) => {
                warnings.push(format!(
                    "{where_}: mesh {:?}: its transform keys are not used, {why}; it renders \
                     still at its pose at the frame",
                    meshes[m.mesh].name
                ));
                false
            }
            None => true,
        })
        .collect()
}
