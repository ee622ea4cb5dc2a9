//! A pixel's camera samples marched as packets (`single::packet`) where the
//! scene allows it: the single-scattering integrator's grey march over a
//! sparse or dense grid (grey or coloured, under any delta lights), with no
//! extra outputs. Each sample gets the
//! sampler, ray and result `sample_pixel` gives it, bit for bit (tests), so
//! images do not depend on which path rendered them: clipped as it clips,
//! up to its surface hit, which is shaded lane by lane as `li` shades it.

use crate::accel::Hit;
use crate::film::extras::NoExtras;
use crate::film::PixelAccumulator;
use crate::integrator::li::finish;
use crate::integrator::single::{grey, packet};
use crate::integrator::{Kernel, VolumeResult};
use crate::math::Ray;
use crate::sampler::Sampler;

use super::{Prepared, RenderStats};

/// What the packets march: the grey scene and its grid, found once per
/// render.
pub struct Plan<'a> {
    grey: grey::GreyScene<'a>,
    grid: packet::Grid<'a>,
}

/// Whether `prep`'s camera samples can be marched as packets (`extras`:
/// the render feeds light groups, Cryptomatte or deep, which packets skip).
pub fn applies(prep: &Prepared, extras: bool) -> bool {
    Plan::new(prep, extras).is_some()
}

impl<'a> Plan<'a> {
    /// The plan for `prep`, or `None` where packets do not apply (the
    /// kernel chosen when preparing is not `Packet`, or `extras`).
    pub fn new(prep: &'a Prepared, extras: bool) -> Option<Plan<'a>> {
        // The packet kernel draws pinhole rays at the frame only (no lens,
        // and nothing moving: no sample time to draw).
        if extras || prep.state.kernel() != Kernel::Packet || prep.camera.has_lens() || prep.moves {
            return None;
        }
        let w = &prep.world;
        let grey = grey::GreyScene::new(&w.medium, &w.lights, prep.shadow_cache())?;
        let grid = packet::grid(&grey)?;
        Some(Plan { grey, grid })
    }

    /// Pixel (`x`, `y`)'s `spp` samples into `acc` and the step and
    /// shadow-ray counts of `stats`, `LANES` at a time, in sample order.
    #[allow(clippy::too_many_arguments)]
    pub fn sample_pixel(
        &self,
        prep: &Prepared,
        x: u32,
        y: u32,
        seed: u64,
        spp: u32,
        acc: &mut PixelAccumulator,
        stats: &mut RenderStats,
    ) {
        let it = &prep.integrator;
        let (step, shadow_step) = self.grey.steps(it.march_step(), it.shadow_march_step());
        let view = prep.view();
        let w = &prep.world;
        let frames = view.time.frames;
        let occluded = |r: &Ray, t: f32| w.accel.occluded_at(r, t, frames);
        let surfaces = packet::Surfaces {
            occluded: &occluded,
            any: !w.accel.is_empty(),
        };
        const L: usize = packet::LANES;
        let mut i = 0;
        while i < spp {
            let m = (spp - i).min(L as u32) as usize;
            let mut samplers: [Sampler; L] =
                std::array::from_fn(|j| Sampler::with_kind(prep.sampler, seed, x, y, i + j as u32));
            // `sample_view`'s jitter, ray and clipping, then `li`'s surface
            // hit, which ends the march.
            let (mut rays, mut tmax, mut near) = (
                [Ray::new(glam::Vec3A::ZERO, glam::Vec3A::X); L],
                [0.0; L],
                [0.0; L],
            );
            let mut hits: [Option<Hit>; L] = [None; L];
            for j in 0..m {
                let (jx, jy) = samplers[j].next_2d();
                let ray = prep.camera.ray(x as f32 + jx, y as f32 + jy);
                (rays[j], tmax[j], near[j]) = prep.clipped(ray);
                if surfaces.any {
                    hits[j] = w.accel.intersect_at(&rays[j], tmax[j], frames);
                }
            }
            let t_end: [f32; L] = std::array::from_fn(|j| hits[j].map_or(tmax[j], |h| h.t));
            let mut out = [VolumeResult::VACUUM; L];
            packet::march(
                &self.grey,
                self.grid,
                surfaces,
                &rays[..m],
                &t_end[..m],
                (step, shadow_step),
                &samplers[..m],
                &mut out[..m],
            );
            for j in 0..m {
                let (mut px, v) = finish(
                    &view,
                    &rays[j],
                    t_end[j],
                    hits[j],
                    out[j],
                    &mut samplers[j],
                    &mut NoExtras,
                );
                px.z += near[j];
                acc.add(&px);
                stats.steps += v.steps as u64;
                stats.shadow_rays += v.shadow_rays as u64;
            }
            i += m as u32;
        }
    }
}
