//! `li`: a camera ray's radiance and AOVs (pbrt-v4's `RayIntegrator::Li`,
//! whose `VisibleSurface*` is here the `AovSample` and the extra outputs
//! `ex`). The emission and single-scattering integrators march the volume
//! up to the first surface and shade it by direct light or the dipole;
//! volpath traces paths (`volpath::li`).

use super::{emission, single, surface, IntegratorState, View, VolumeResult};
use crate::film::extras::Extras;
use crate::film::{AovSample, LIT_SUBSURFACE, LIT_SURFACE};
use crate::math::Ray;
use crate::sampler::Sampler;
use crate::scene::Material;
use crate::Rgb;

/// Radiance and AOVs along `ray` up to `tmax` (a far clipping plane, else
/// infinity: beyond it the ray has left the scene), with the volume
/// integrator's counters, feeding `ex` (`NoExtras` in plain renders).
/// Beauty = transmitted background + surface + emission + single_scatter.
pub fn li<E: Extras>(
    view: &View,
    ray: &Ray,
    tmax: f32,
    s: &mut Sampler,
    ex: &mut E,
) -> (AovSample, VolumeResult) {
    let scatters = match view.state {
        IntegratorState::Volpath(vs) => return super::volpath::li(view, vs, ray, tmax, s, ex),
        IntegratorState::Single { cache, kernel, .. } => Some((cache.as_ref(), *kernel)),
        IntegratorState::Emission => None,
    };
    let w = view.world;
    let it = view.settings;
    let hit = w.accel.intersect_at(ray, tmax, view.time.frames);
    let tmax = hit.as_ref().map_or(tmax, |h| h.t);
    let v = if w.medium.is_empty() {
        VolumeResult::VACUUM
    } else {
        match scatters {
            None => {
                emission::integrate_at(&w.medium, (ray, view.time), tmax, it.march_step(), s, ex)
            }
            Some((cache, kernel)) => single::integrate(view, cache, kernel, ray, tmax, s, ex),
        }
    };
    finish(view, ray, tmax, hit, v, s, ex)
}

/// `li` past the volume march: the AOVs of `ray`'s volume integral `v` up
/// to `tmax` and its surface `hit`, shaded (packets march the volume of
/// a pixel's samples together, then finish each here).
#[inline]
pub fn finish<E: Extras>(
    view: &View,
    ray: &Ray,
    tmax: f32,
    hit: Option<crate::accel::Hit>,
    mut v: VolumeResult,
    s: &mut Sampler,
    ex: &mut E,
) -> (AovSample, VolumeResult) {
    let (w, it) = (view.world, view.settings);
    // A hit overwrites the beauty and alpha of a ray that meets no surface.
    let mut out = miss_sample(view, ray, &v);
    if let Some(h) = hit {
        let ls = match &w.materials[h.mesh as usize] {
            Material::Diffuse { color } => {
                let tr = v.tr;
                let albedo = Rgb::from(*color);
                let (l, rays) = surface::lambertian(
                    w,
                    (&h, view.time),
                    ray.d,
                    albedo,
                    it.shadow_march_step(),
                    s,
                    |j, lj| {
                        if E::ON {
                            ex.add_light(j, LIT_SURFACE, tr * lj);
                        }
                    },
                );
                v.shadow_rays += rays;
                l
            }
            // The dipole's Lo is the material's whole radiance (pbrt-v2).
            Material::Subsurface(_) => {
                if let Some(d) = view.dipole {
                    let (mo, lo) = d.shade(&h, ray.d);
                    out.mo = mo;
                    out.subsurface = v.tr * lo;
                    // The pre-pass gathered every light: no one group.
                    ex.add_other(LIT_SUBSURFACE, out.subsurface);
                }
                Rgb::ZERO
            }
        };
        out.surface = v.tr * ls;
        // An emissive mesh's front face: its radiance, in the emission AOV.
        let glow = match w.emitter(h.mesh) {
            Some((_, m)) => v.tr * m.emitted(h.prim, -ray.d),
            None => Rgb::ZERO,
        };
        out.emission = v.emission + glow;
        out.z = view.camera.planar_depth(ray.d, h.t);
        out.alpha = 1.0;
        out.beauty = out.surface + out.subsurface + out.emission + v.scatter;
        ex.deep_surface(h.t, out.surface + out.subsurface + glow);
    }
    ex.crypto_sample(
        &w.medium,
        it.shadow_march_step(),
        ray,
        tmax,
        v.tr,
        hit.map(|h| h.mesh),
    );
    (out, v)
}

/// The AOVs of a camera sample whose ray meets no surface, from its
/// volume integral `v`.
#[inline]
pub fn miss_sample(view: &View, ray: &Ray, v: &VolumeResult) -> AovSample {
    let mut out = AovSample::empty();
    out.transmittance = v.tr;
    out.emission = v.emission;
    out.single_scatter = v.scatter;
    out.beauty = v.tr * view.world.background_radiance(ray.d) + v.emission + v.scatter;
    out.alpha = 1.0 - crate::math::luminance(v.tr);
    out
}
