//! The world integrators read: the medium, the lights, the surfaces (one
//! BVH of every mesh triangle and the level sets), their materials and the
//! background, built from the scene IR once per render (pbrt-v4's
//! aggregate and lights, which its `Integrator` base holds). Nothing here
//! knows of the film, the tiles or the integrator that reads it.

use crate::accel::Accel;
use crate::light::link::LightLinks;
use crate::light::{Light, LightPick, MeshLight};
use crate::scene::{Material, Scene};
use crate::volume::Medium;
use crate::Rgb;

/// Immutable render-time world, shared by reference across threads.
pub struct World {
    pub medium: Medium,
    pub lights: Vec<Light>,
    /// Which light a vertex samples (by power among area lights).
    pub light_pick: LightPick,
    /// What each light lights and what shadows it (light linking).
    pub links: LightLinks,
    /// Every mesh triangle in one BVH, and the level sets; `materials[hit.mesh]`
    /// shades a hit (meshes' materials, then level sets').
    pub accel: Accel,
    pub materials: Vec<Material>,
    pub background: Rgb,
    /// Per surface id: the light of an emissive mesh (`NO_LIGHT`: none);
    /// empty when nothing emits.
    surface_light: Vec<u32>,
}

const NO_LIGHT: u32 = u32::MAX;

impl World {
    /// The world of a validated `scene`.
    pub fn new(scene: &Scene) -> World {
        let lights: Vec<Light> = crate::light::build(scene);
        let mut surface_light = Vec::new();
        for (j, s) in scene.lights.iter().enumerate() {
            if let crate::scene::LightSettings::Mesh { mesh } = *s {
                surface_light.resize(scene.meshes.len(), NO_LIGHT);
                if let Some(slot) = surface_light.get_mut(mesh) {
                    *slot = j as u32;
                }
            }
        }
        World {
            surface_light,
            medium: Medium::over(scene.volumes.clone(), Some(scene.camera.shutter_interval())),
            light_pick: LightPick::new(&lights),
            links: LightLinks::new(scene),
            lights,
            accel: Accel::moving(
                &scene.meshes,
                &scene.levelsets,
                &scene.mesh_motion,
                Some(scene.camera.shutter_interval()),
            ),
            materials: scene
                .meshes
                .iter()
                .map(|m| &m.material)
                .chain(scene.levelsets.iter().map(|l| &l.material))
                .cloned()
                .collect(),
            background: Rgb::from(scene.background.radiance),
        }
    }

    /// Whether a camera sample needs a time: the camera, a volume, a mesh
    /// or a light moves over an open shutter.
    pub fn moves(&self, camera: &crate::camera::Camera) -> bool {
        camera.moves() || self.medium.moves || self.accel.moves() || self.lights_move()
    }

    /// Whether a light moves over the shutter (`Light::Moving`).
    pub fn lights_move(&self) -> bool {
        self.lights.iter().any(Light::moves)
    }

    /// The emissive mesh light of surface `surface` (a hit's `mesh`), with
    /// its index.
    #[inline]
    pub fn emitter(&self, surface: u32) -> Option<(usize, &MeshLight)> {
        let j = *self.surface_light.get(surface as usize)?;
        match self.lights.get(j as usize) {
            Some(Light::Mesh(m)) => Some((j as usize, m)),
            _ => None,
        }
    }

    /// What a camera ray leaving the scene in direction `d` sees: the
    /// background plus every environment light (a soft sun's disk is not
    /// seen by the camera, as Cycles' and Arnold's distant lights are not;
    /// scattered paths meet it through `Light::le`).
    #[inline]
    pub fn background_radiance(&self, d: glam::Vec3A) -> Rgb {
        let mut l = self.background;
        for light in &self.lights {
            if let Light::Environment(e) = light {
                l += e.le(d);
            }
        }
        l
    }
}
