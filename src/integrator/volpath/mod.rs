//! Multiple scattering: a volumetric path tracer (pbrt-v4 §14.3
//! VolPathIntegrator; Novák et al. 2018, "Monte Carlo methods for
//! volumetric light transport simulation";
//! docs/dev/conventions.md#null-collision-tracking).
//!
//! - `tracking`: null-scattering delta tracking (free flights, emission)
//!   and ratio tracking (transmittance) over the medium's majorants, the
//!   grids' walked with `volume/majorant.rs`'s DDA, closed forms for
//!   homogeneous and exponential regions.
//! - `path`: the path loop; `nee`: light sampling with MIS;
//!   `dielectric`: MCRT subsurface behind a smooth dielectric.
//!
//! One camera sample runs up to three estimators, whose sum is the beauty:
//! ratio tracking of the camera ray gives `transmittance` (and the
//! background behind it); a delta-tracked path from the camera gives
//! `emission` (before its first real collision), `single_scatter` (light
//! scattered once in the medium) and `multiple_scatter` (after a second
//! event); a path from the first surface hit, weighted by the camera-ray
//! transmittance, gives `surface` (and `subsurface` through translucent
//! meshes). Chromatic σt is handled with a hero channel picked per camera
//! sample and spectral MIS over the three channels (pbrt-v4's hero
//! wavelength), never a path per channel.

pub mod dielectric;
mod entries;
pub mod light_pick;
pub mod nee;
mod optical_depth;
pub mod path;
pub mod phase_mix;
pub mod state;
#[cfg(test)]
mod tests;
pub mod tracking;

use crate::error::Result;
use crate::film::extras::Extras;
use crate::film::AovSample;
use crate::film::{LIT_SUBSURFACE, LIT_SURFACE};
use crate::integrator::View;
use crate::integrator::VolumeResult;
use crate::math::{luminance, Ray};
use crate::sampler::Sampler;
use crate::scene::{LightStrategy, Material, Scene, SubsurfaceMode};
use crate::volume::{Density, VolumeEmitters};
use crate::Rgb;

pub use dielectric::Interior;
use light_pick::PhasePick;
use state::{Ctx, PathState, Radiance, Segment, Slot};
use tracking::RegionTrack;

/// Channel average (pbrt's SampledSpectrum::Average).
#[inline]
pub fn avg(v: Rgb) -> f32 {
    (v.x + v.y + v.z) * (1.0 / 3.0)
}

/// Sampler dimensions: every random number is keyed by (path, segment,
/// what it decides), so a pixel's value never depends on what other
/// pixels, tiles or threads did. Dimensions 0–1 are the camera jitter.
pub mod dims {
    /// The hero colour channel of the camera sample.
    pub const HERO: u64 = 2;
    /// The path from the camera through the medium, the path from the
    /// first surface hit, and the camera ray's ratio tracking.
    pub const PATH_MEDIUM: u64 = 1;
    pub const PATH_SURFACE: u64 = 2;
    pub const PATH_CAMERA_TR: u64 = 3;
    /// Fixed decisions of one segment's vertex.
    pub const LIGHT: u64 = 0;
    /// The pairs (1, 2) and (3, 4) are read jointly (`Sampler::get_2d`):
    /// the stratified sampler spreads a point on a light and a direction as
    /// 2D (0,2)-sequences.
    pub const LIGHT_U0: u64 = 1;
    pub const DIR_U0: u64 = 3;
    /// Phase-mixture component or Fresnel reflect/refract.
    pub const PICK: u64 = 5;
    pub const ROULETTE: u64 = 6;
    /// The emitting cell that next-event estimation towards volume
    /// emission draws.
    pub const EMITTER: u64 = 7;
    const SLOTS: u64 = 8;
    /// Open-ended streams of a segment: its tracker, its shadow rays.
    pub const STREAM_TRACK: u64 = 0;
    pub const STREAM_SHADOW: u64 = 1;
    /// The point in the emitting cell (0–2) and its shadow ray (above
    /// the translucent meshes' planes).
    pub const STREAM_EMITTER: u64 = 30;
    pub const STREAM_EMITTER_SHADOW: u64 = 31;
    /// Number `k` of the shadow stream of a segment's draw `key` of a light
    /// (`LightStrategy::All`): 2²⁴ numbers each, draw 0 the plain
    /// `STREAM_SHADOW` (its tracker takes fewer steps than that).
    #[inline]
    pub fn shadow(path: u64, seg: u32, key: u64, k: u64) -> u64 {
        stream(path, seg, STREAM_SHADOW, (key << 24) | (k & 0xff_ffff))
    }
    /// The point on light draw `key` ≥ 1 (a pair), atop its shadow stream.
    pub const SHADOW_LIGHT_U0: u64 = 0xff_fffe;
    /// Shadow rays through face plane `i` of a translucent mesh.
    pub const fn stream_plane(i: u64) -> u64 {
        2 + i
    }

    /// Fixed slot `k` of segment `seg` of `path` (low dimensions first, for
    /// samplers that stratify them).
    #[inline]
    pub fn slot(path: u64, seg: u32, k: u64) -> u64 {
        3 + (seg as u64 * 3 + path - 1) * SLOTS + k
    }

    /// Number `k` (mod 2³²) of stream `stream` (< 32) of segment `seg`
    /// (mod 2²²) of `path`.
    #[inline]
    pub fn stream(path: u64, seg: u32, stream: u64, k: u64) -> u64 {
        (1 << 62)
            | (path << 59)
            | ((seg as u64 & 0x3f_ffff) << 37)
            | ((stream & 31) << 32)
            | (k & 0xffff_ffff)
    }
}

/// What volpath prepares once per scene: how each region is tracked and
/// the interiors of translucent meshes (MCRT).
#[derive(Clone, Debug, Default)]
pub struct VolpathState {
    pub tracks: Vec<RegionTrack>,
    /// `interiors[mesh]` (MCRT subsurface only).
    pub interiors: Vec<Option<Interior>>,
    /// The emitting volumes, for next-event estimation towards them
    /// (empty: paths alone find the emission).
    pub emitters: VolumeEmitters,
    /// Every vertex outside translucent meshes samples every light
    /// (`LightStrategy::All`), else one that `LightPick` draws (or, at
    /// medium vertices, `phase_pick`).
    pub all_lights: bool,
    /// The medium vertices' light pick by contribution, from the world's
    /// lights (`light_pick.rs`; None: `LightPick`'s, or the light BVH's).
    pub phase_pick: Option<PhasePick>,
}

impl VolpathState {
    /// The tracking of `scene`'s `medium` and its translucent meshes'
    /// interiors.
    pub fn prepare(scene: &Scene, world: &crate::world::World) -> Result<VolpathState> {
        let (it, medium) = (&scene.integrator, &world.medium);
        // Emission where σt·density does not bound it is found by null
        // collisions at one per march step (the region's own step).
        let step = it.march_step();
        let tracks = medium
            .regions
            .iter()
            .map(|r| {
                let emits = region_emits(r);
                let st = r.sigma_t.max_element();
                let floor = 1.0 / step.in_region(r);
                match r.region.density {
                    Density::Constant | Density::Exponential(_) => RegionTrack {
                        exact: st > 0.0,
                        grid: false,
                        floor: if emits && st == 0.0 { floor } else { 0.0 },
                        emits,
                    },
                    Density::Dense(_) | Density::Sparse(_) => {
                        // A separate emission grid glows where the density
                        // (and so the majorant) may be zero.
                        let unbounded = emission_outside_density(r);
                        RegionTrack {
                            exact: false,
                            grid: r.majorant.is_some() && st > 0.0,
                            floor: if emits && (unbounded || st == 0.0) {
                                floor
                            } else {
                                0.0
                            },
                            emits,
                        }
                    }
                }
            })
            .collect();
        let mut interiors = vec![None; scene.meshes.len()];
        if it.subsurface == SubsurfaceMode::Mcrt {
            for (i, m) in scene.meshes.iter().enumerate() {
                let Material::Subsurface(s) = &m.material else {
                    continue;
                };
                let name = if m.material_name.is_empty() {
                    &m.name
                } else {
                    &m.material_name
                };
                let p = crate::bssrdf::resolve(s, name)?;
                // Similarity theory: σs = σ's with an isotropic phase.
                interiors[i] = Some(Interior {
                    sigma_a: p.sigma_a,
                    sigma_s: p.sigma_prime_s,
                    sigma_t: p.sigma_a + p.sigma_prime_s,
                    eta: p.eta,
                    planes: dielectric::face_planes(m),
                });
            }
        }
        Ok(VolpathState {
            tracks,
            interiors,
            emitters: VolumeEmitters::new(medium),
            all_lights: it.light_strategy == LightStrategy::All,
            phase_pick: (!world.light_pick.is_tree())
                .then(|| PhasePick::new(&world.lights))
                .flatten(),
        })
    }

    #[inline]
    pub fn interior(&self, mesh: u32) -> Option<&Interior> {
        self.interiors.get(mesh as usize)?.as_ref()
    }

    /// Whether any mesh renders as MCRT subsurface.
    pub fn has_interiors(&self) -> bool {
        self.interiors.iter().any(Option::is_some)
    }
}

// The only two places volpath reads how a region emits (everything else
// goes through `PreparedRegion::lve`).

/// The region's emission is not identically zero.
fn region_emits(r: &crate::volume::PreparedRegion) -> bool {
    !r.region.emission.is_none()
}

/// A separate grid (emission, temperature or intensity grid) drives the
/// emission instead of the density, so it may glow where the density (and
/// the majorant) is zero.
fn emission_outside_density(r: &crate::volume::PreparedRegion) -> bool {
    !r.emission_follows_density
}

/// Radiance and AOVs of one camera ray up to `t_far` (a far clipping
/// plane, else infinity; see the module comment) through `view`'s world
/// with the prepared `vs`, feeding `ex`'s light groups and Cryptomatte.
pub fn li<E: Extras>(
    view: &View,
    vs: &VolpathState,
    ray: &Ray,
    t_far: f32,
    s: &Sampler,
    ex: &mut E,
) -> (AovSample, VolumeResult) {
    let w = view.world;
    let hero = ((s.get(dims::HERO) * 3.0) as usize).min(2);
    let mut ctx = Ctx {
        world: w,
        it: view.settings,
        film: view.film,
        dipole: view.dipole,
        vs,
        s,
        hero,
        at: view.time,
        steps: 0,
        shadow_rays: 0,
    };
    let hit = w.accel.intersect_at(ray, t_far, view.time.frames);
    let tmax = hit.as_ref().map_or(t_far, |h| h.t);
    let (t_ray, r_l, _) = nee::transmittance(&mut ctx, ray, tmax, nee::Roulette::Low, |k| {
        dims::stream(dims::PATH_CAMERA_TR, 0, dims::STREAM_TRACK, k)
    });
    let t_cam = if t_ray == Rgb::ZERO {
        Rgb::ZERO
    } else {
        t_ray / avg(r_l)
    };
    let mut rad = Radiance::default();
    // The path through the medium: only what scatters (or glows) before
    // the first surface; the surface path below carries the rest.
    if !w.medium.is_empty() {
        let mut st = PathState::new(dims::PATH_MEDIUM, Slot::ByDepth);
        if let Segment::Scattered(next) =
            path::medium_segment(&mut ctx, ray, tmax, &mut st, &mut rad)
        {
            st.seg += 1;
            path::trace(&mut ctx, next, &mut st, None, &mut rad);
        }
    }
    let mut out = AovSample::empty();
    let mut background = Rgb::ZERO;
    match hit {
        Some(h) => {
            // An emissive mesh's front face, seen through the medium.
            if let Some((_, m)) = w.emitter(h.mesh) {
                rad.by_depth[0] += t_cam * m.emitted(h.prim, -ray.d);
            }
            let dipole = matches!(w.materials[h.mesh as usize], Material::Subsurface(_))
                && view.settings.subsurface == SubsurfaceMode::Dipole;
            if dipole {
                if let Some(d) = view.dipole {
                    let (mo, lo) = d.shade(&h, ray.d);
                    out.mo = mo;
                    // The pre-pass gathered every light: no one group.
                    let other = view.film.other as usize;
                    rad.groups[other][LIT_SUBSURFACE] += t_cam * lo;
                    rad.subsurface += t_cam * lo;
                }
            } else if t_cam != Rgb::ZERO {
                // The surface's radiance towards the camera, then × Tr (so
                // that roulette judges the path, not the fog in front).
                let mut st = PathState::new(dims::PATH_SURFACE, Slot::Surface);
                st.first_surface = matches!(w.materials[h.mesh as usize], Material::Subsurface(_));
                let mut lo = Radiance::default();
                path::trace(&mut ctx, *ray, &mut st, Some(h), &mut lo);
                rad.surface += t_cam * lo.surface;
                rad.subsurface += t_cam * lo.subsurface;
                for (g, l) in rad.groups.iter_mut().zip(&lo.groups) {
                    g[LIT_SURFACE] += t_cam * l[LIT_SURFACE];
                    g[LIT_SUBSURFACE] += t_cam * l[LIT_SUBSURFACE];
                }
            }
            out.z = view.camera.planar_depth(ray.d, h.t);
            out.alpha = 1.0;
        }
        None => {
            background = t_cam * w.background_radiance(ray.d);
            out.alpha = 1.0 - luminance(t_cam);
        }
    }
    out.transmittance = t_cam;
    out.emission = rad.by_depth[0];
    out.single_scatter = rad.by_depth[1];
    out.multiple_scatter = rad.by_depth[2];
    out.surface = rad.surface;
    out.subsurface = rad.subsurface;
    out.beauty = out.emission
        + out.single_scatter
        + out.multiple_scatter
        + out.surface
        + out.subsurface
        + background;
    if E::ON {
        ex.add_groups(&rad.groups);
        let step = view.settings.shadow_march_step();
        ex.crypto_sample(&w.medium, step, ray, tmax, t_cam, hit.map(|h| h.mesh));
    }
    let v = VolumeResult {
        emission: out.emission,
        scatter: out.single_scatter + out.multiple_scatter,
        tr: t_cam,
        steps: ctx.steps,
        shadow_rays: ctx.shadow_rays,
    };
    (out, v)
}
