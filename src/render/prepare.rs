//! `Prepared`: what rendering needs, built from the IR once — the camera,
//! the `World` integrators read, their state (`IntegratorState`, with the
//! kernel chosen here), the dipole's irradiance samples (built from the
//! world) and the film's extra-output setup.

use crate::camera::Camera;
use crate::error::Result;
use crate::film::extras::ExtrasSetup;
use crate::film::Aov;
use crate::integrator::dipole::DipoleState;
use crate::integrator::shadow_cache::ShadowCache;
use crate::integrator::{IntegratorState, View};
use crate::math::Ray;
use crate::sampler::SamplerKind;
use crate::scene::{IntegratorKind, IntegratorSettings, Scene};
use crate::world::World;

/// Immutable render-time scene, shared by reference across threads.
pub struct Prepared {
    pub camera: Camera,
    /// The medium, lights, surfaces, materials and background.
    pub world: World,
    pub integrator: IntegratorSettings,
    /// What the integrator prepared for itself.
    pub state: IntegratorState,
    pub width: u32,
    pub height: u32,
    /// `[film] sampler`: stratified or independent pixel samples.
    pub sampler: SamplerKind,
    pub hash: u64,
    /// Irradiance samples of the translucent meshes (None when there are none).
    pub dipole: Option<DipoleState>,
    /// The camera's near and far clipping distances along its view axis.
    pub clip: Option<[f32; 2]>,
    /// Light groups and Cryptomatte names (`film::extras`).
    pub extras: ExtrasSetup,
    /// The camera, a volume or a mesh moves over an open shutter: each camera
    /// sample draws a time (`sampler::dim::TIME`).
    pub moves: bool,
    /// Write the `motion` AOV (`[film] motion_vectors`).
    pub motion_vectors: bool,
}

impl Prepared {
    /// A camera ray between the clipping planes: the ray from the near
    /// plane, its length to the far one and the near plane's depth (no
    /// planes: the ray, ∞ and 0). The planes are planar distances along
    /// the view axis (for an orthographic camera, whose rays run along it,
    /// c = 1).
    #[inline]
    pub fn clipped(&self, ray: Ray) -> (Ray, f32, f32) {
        match self.clip {
            None => (ray, f32::INFINITY, 0.0),
            Some([near, far]) => {
                let c = ray.d.dot(self.camera.forward());
                let (t0, t1) = (near / c, far / c);
                (Ray::new(ray.at(t0), ray.d), t1 - t0, near)
            }
        }
    }

    pub fn new(scene: &Scene) -> Result<Prepared> {
        Prepared::with_prepass(scene, scene.film.seed, None)
    }

    /// As `new`, with the dipole pre-pass made with `seed`, or read from the
    /// `prepass` file of `murk prepass` (refused if made for another scene).
    /// The shadow cache is weighed against the whole film at `film.spp`.
    pub fn with_prepass(
        scene: &Scene,
        seed: u64,
        prepass: Option<&std::path::Path>,
    ) -> Result<Prepared> {
        Prepared::at_spp(scene, seed, prepass, scene.film.spp, &|_, _| {})
    }

    /// As `with_prepass` for the render `rs`: its seed, and its spp for the
    /// shadow cache's budget (over the whole frame whatever the crop);
    /// `progress(done, total)` counts the shadow cache's lattice points.
    pub fn for_render(
        scene: &Scene,
        rs: &crate::render::RenderSettings,
        prepass: Option<&std::path::Path>,
        progress: &(dyn Fn(u64, u64) + Sync),
    ) -> Result<Prepared> {
        Prepared::at_spp(scene, rs.seed, prepass, rs.spp, progress)
    }

    fn at_spp(
        scene: &Scene,
        seed: u64,
        prepass: Option<&std::path::Path>,
        spp: u32,
        progress: &(dyn Fn(u64, u64) + Sync),
    ) -> Result<Prepared> {
        scene.validate()?;
        let world = World::new(scene);
        let extras = ExtrasSetup::new(scene)?;
        let state = IntegratorState::prepare(scene, &world, spp, progress)?;
        // MCRT subsurface needs no irradiance pre-pass.
        let dipole = if scene.uses_dipole() {
            DipoleState::prepare(scene, &world, seed, prepass)?
        } else {
            None
        };
        let camera = Camera::new(&scene.camera, scene.film.width, scene.film.height);
        Ok(Prepared {
            moves: world.moves(&camera),
            camera,
            world,
            integrator: scene.integrator.clone(),
            state,
            width: scene.film.width,
            height: scene.film.height,
            sampler: scene.film.sampler,
            hash: scene.hash,
            dipole,
            clip: scene.camera.clip,
            extras,
            motion_vectors: scene.film.motion_vectors,
        })
    }

    /// What the integrators read of this render.
    #[inline]
    pub fn view(&self) -> View<'_> {
        View {
            world: &self.world,
            settings: &self.integrator,
            state: &self.state,
            camera: &self.camera,
            dipole: self.dipole.as_ref(),
            film: &self.extras,
            time: crate::volume::Instant::FRAME,
        }
    }

    /// Single scattering's shadow cache (None when off, nothing to cache,
    /// or another integrator).
    pub fn shadow_cache(&self) -> Option<&ShadowCache> {
        self.state.shadow_cache()
    }

    /// The AOVs this scene's render produces.
    pub fn aovs(&self) -> Vec<Aov> {
        let mut v = vec![Aov::Beauty, Aov::Transmittance, Aov::Emission];
        match self.integrator.kind {
            IntegratorKind::Single => v.push(Aov::SingleScatter),
            IntegratorKind::Volpath => v.extend([Aov::SingleScatter, Aov::MultipleScatter]),
            IntegratorKind::Emission => {}
        }
        if !self.world.accel.is_empty() {
            v.push(Aov::Surface);
            v.push(Aov::Z);
        }
        let interiors = match &self.state {
            IntegratorState::Volpath(s) => s.has_interiors(),
            _ => false,
        };
        if self.dipole.is_some() {
            v.push(Aov::Mo);
            v.push(Aov::Subsurface);
        } else if interiors {
            v.push(Aov::Subsurface);
        }
        if self.motion_vectors {
            v.push(Aov::Motion);
        }
        v
    }
}
