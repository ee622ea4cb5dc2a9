//! A pixel's camera samples marched as packets (`single::packet`) where the
//! scene allows it: the single-scattering integrator's grey march over a
//! sparse grid with no surfaces, clipping planes or extra outputs. Each
//! sample gets the sampler, ray and result `sample_pixel` gives it, bit for
//! bit (tests), so images do not depend on which path rendered them.

use crate::film::{AovSample, PixelAccumulator};
use crate::integrator::single::{grey, packet};
use crate::integrator::VolumeResult;
use crate::math::Ray;
use crate::sampler::Sampler;
use crate::scene::IntegratorKind;

use super::{miss_sample, Prepared, RenderStats};

/// Whether `prep`'s camera samples can be marched as packets (`extras`:
/// the render feeds light groups, Cryptomatte or deep, which packets skip).
pub fn applies(prep: &Prepared, extras: bool) -> bool {
    if extras
        || prep.integrator.kind != IntegratorKind::Single
        || prep.clip.is_some()
        || !prep.accel.is_empty()
        || prep.medium.is_empty()
    {
        return false;
    }
    let cache = prep.shadow_cache.as_ref();
    grey::GreyScene::new(&prep.medium, &prep.lights, cache)
        .is_some_and(|g| packet::sparse_grid(&g).is_some())
}

/// Pixel (`x`, `y`)'s `spp` samples into `acc` and `stats`, `LANES` at a
/// time, in sample order (`applies` must hold).
pub fn sample_pixel(
    prep: &Prepared,
    x: u32,
    y: u32,
    (seed, spp): (u64, u32),
    acc: &mut PixelAccumulator,
    stats: &mut RenderStats,
) {
    let cache = prep.shadow_cache.as_ref();
    let g = grey::GreyScene::new(&prep.medium, &prep.lights, cache)
        .expect("packets apply to a grey scene (`applies`)");
    let grid = packet::sparse_grid(&g).expect("packets apply to a sparse grid (`applies`)");
    let it = &prep.integrator;
    const L: usize = packet::LANES;
    let mut i = 0;
    while i < spp {
        let m = (spp - i).min(L as u32) as usize;
        let mut samplers: [Sampler; L] =
            std::array::from_fn(|j| Sampler::with_kind(prep.sampler, seed, x, y, i + j as u32));
        // `sample_pixel`'s jitter and ray, then `li`'s march to infinity.
        let rays: [Ray; L] = std::array::from_fn(|j| {
            let (jx, jy) = samplers[j].next_2d();
            prep.camera.ray(x as f32 + jx, y as f32 + jy)
        });
        let tmax = [f32::INFINITY; L];
        let mut out = [VolumeResult::VACUUM; L];
        packet::march(
            &g,
            grid,
            &rays[..m],
            &tmax[..m],
            it.step,
            it.shadow_step(),
            &samplers[..m],
            &mut out[..m],
        );
        for (ray, v) in rays.iter().zip(&out).take(m) {
            let sample: AovSample = miss_sample(prep, ray, v);
            acc.add(&sample);
            stats.steps += v.steps as u64;
            stats.shadow_rays += v.shadow_rays as u64;
        }
        i += m as u32;
    }
    stats.samples += spp as u64;
}
