//! What a volpath camera sample carries along its paths: the context
//! (scene, sampler, hero channel, counters), a path's throughput and MIS
//! densities, and the radiance it gathers per AOV and light group.

use super::{dims, VolpathState};
use crate::film::extras::{ExtrasSetup, GroupRadiance};
use crate::film::{LIT_MULTIPLE, LIT_SINGLE, LIT_SUBSURFACE, LIT_SURFACE, MAX_LIGHT_GROUPS};
use crate::integrator::dipole::DipoleState;
use crate::math::Ray;
use crate::sampler::Sampler;
use crate::scene::IntegratorSettings;
use crate::world::World;
use crate::Rgb;
use glam::Vec3A;

/// Per camera sample: the scene, the sampler, the hero channel and counters.
pub struct Ctx<'a> {
    pub world: &'a World,
    pub it: &'a IntegratorSettings,
    /// The light groups (`film::extras`).
    pub film: &'a ExtrasSetup,
    pub dipole: Option<&'a DipoleState>,
    pub vs: &'a VolpathState,
    pub s: &'a Sampler,
    pub hero: usize,
    /// The camera sample's time: every path and shadow ray of the sample
    /// meets moving volumes then.
    pub at: crate::volume::Instant,
    /// Tentative collisions of every tracker (paths and shadow rays).
    pub steps: u32,
    pub shadow_rays: u32,
}

/// Where a path's contributions go.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Slot {
    /// By depth: 0 emission, 1 single_scatter, ≥ 2 multiple_scatter.
    ByDepth,
    Surface,
    Subsurface,
}

/// Radiance gathered by a camera sample's paths, per AOV, and per light
/// group of the lit AOVs (`film::extras`).
#[derive(Clone, Copy, Debug, Default)]
pub struct Radiance {
    pub by_depth: [Rgb; 3],
    pub surface: Rgb,
    pub subsurface: Rgb,
    pub groups: GroupRadiance,
}

impl Radiance {
    /// Add `v` to its AOV and to light group `group` (the group of the
    /// light drawn; `ExtrasSetup::other` for light of no one light).
    #[inline]
    pub fn add(&mut self, slot: Slot, depth: u32, v: Rgb, group: u8) {
        // A NaN or ∞ from a degenerate sample would poison the pixel.
        if !v.is_finite() {
            return;
        }
        let lit = match slot {
            Slot::ByDepth => {
                self.by_depth[(depth as usize).min(2)] += v;
                match depth {
                    0 => return,
                    1 => LIT_SINGLE,
                    _ => LIT_MULTIPLE,
                }
            }
            Slot::Surface => {
                self.surface += v;
                LIT_SURFACE
            }
            Slot::Subsurface => {
                self.subsurface += v;
                LIT_SUBSURFACE
            }
        };
        self.groups[group as usize % MAX_LIGHT_GROUPS][lit] += v;
    }
}

#[derive(Clone, Copy, Debug)]
pub struct PathState {
    pub beta: Rgb,
    pub r_u: Rgb,
    pub r_l: Rgb,
    /// Real scattering events so far (medium and surface).
    pub depth: u32,
    /// Segment index: keys this segment's sampler dimensions.
    pub seg: u32,
    /// Which path of the camera sample (`dims::PATH_*`).
    pub path: u64,
    /// The last vertex could not sample lights for what comes next (a
    /// specular boundary, or a vertex inside a translucent mesh): an
    /// environment hit then takes the whole weight.
    pub specular: bool,
    /// Radiance scaling by refraction, undone for Russian roulette.
    pub eta_scale: f32,
    /// The translucent mesh whose interior the path is in (MCRT).
    pub inside: Option<u32>,
    pub slot: Slot,
    /// The next dielectric event picks `Surface` (reflection) or
    /// `Subsurface` (refraction) for everything after it.
    pub first_surface: bool,
    /// Where the path last scattered: area lights it reaches weigh their
    /// light-sampling density from there (MIS).
    pub vertex: Vec3A,
    /// Its normal (zero in a medium), which the light BVH's pmf reads.
    pub vertex_n: Vec3A,
    /// The sum of its light weights (`nee::light_weights`; None: it drew
    /// by `LightPick`), which `nee::light_pmf` divides by.
    pub light_norm: Option<f32>,
}

impl PathState {
    pub fn new(path: u64, slot: Slot) -> PathState {
        PathState {
            beta: Rgb::ONE,
            r_u: Rgb::ONE,
            r_l: Rgb::ONE,
            depth: 0,
            seg: 0,
            path,
            specular: false,
            eta_scale: 1.0,
            inside: None,
            slot,
            first_surface: false,
            vertex: Vec3A::ZERO,
            vertex_n: Vec3A::ZERO,
            light_norm: None,
        }
    }

    #[inline]
    pub fn alive(&self) -> bool {
        self.beta != Rgb::ZERO && self.r_u != Rgb::ZERO && self.beta.is_finite()
    }

    #[inline]
    pub fn u(&self, s: &Sampler, slot: u64) -> f32 {
        s.get(dims::slot(self.path, self.seg, slot))
    }

    /// Slots `slot` and `slot + 1` as a jointly stratified pair (a direction
    /// or a point on a light).
    #[inline]
    pub fn u2(&self, s: &Sampler, slot: u64) -> (f32, f32) {
        s.get_2d(dims::slot(self.path, self.seg, slot))
    }
}

/// How a ray segment through a medium ended.
pub enum Segment {
    /// A real scattering event: continue along this ray.
    Scattered(Ray),
    /// Absorbed or stopped (depth, zero weight).
    Terminated,
    /// Reached `tmax` with no real collision.
    Passed,
}
