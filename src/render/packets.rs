//! A pixel's camera samples marched as packets (`single::packet`) where the
//! scene allows it: the single-scattering integrator's grey march over a
//! sparse grid with no surfaces, clipping planes or extra outputs. Each
//! sample gets the sampler, ray and result `sample_pixel` gives it, bit for
//! bit (tests), so images do not depend on which path rendered them.

use crate::film::PixelAccumulator;
use crate::integrator::li::miss_sample;
use crate::integrator::single::{grey, packet};
use crate::integrator::{Kernel, VolumeResult};
use crate::math::Ray;
use crate::sampler::Sampler;
use crate::volume::sparse::SparseGrid;

use super::{Prepared, RenderStats};

/// What the packets march: the grey scene and its grid, found once per
/// render.
pub struct Plan<'a> {
    grey: grey::GreyScene<'a>,
    grid: &'a SparseGrid,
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
        // The packet kernel draws pinhole rays from a still camera only.
        if extras
            || prep.state.kernel() != Kernel::Packet
            || prep.camera.has_lens()
            || prep.camera.moves()
        {
            return None;
        }
        let w = &prep.world;
        let grey = grey::GreyScene::new(&w.medium, &w.lights, prep.shadow_cache())?;
        let grid = packet::sparse_grid(&grey)?;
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
                &self.grey,
                self.grid,
                &rays[..m],
                &tmax[..m],
                step,
                shadow_step,
                &samplers[..m],
                &mut out[..m],
            );
            for (ray, v) in rays.iter().zip(&out).take(m) {
                acc.add(&miss_sample(&view, ray, v));
                stats.steps += v.steps as u64;
                stats.shadow_rays += v.shadow_rays as u64;
            }
            i += m as u32;
        }
    }
}
