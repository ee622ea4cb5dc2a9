//! Camera samples marched as packets (`single::packet`) where the
//! scene allows it: the single-scattering integrator's grey march over a
//! sparse or dense grid (grey or coloured, under any delta lights), with no
//! extra outputs. Each sample gets the
//! sampler, ray and result `sample_pixel` gives it, bit for bit (tests), so
//! images do not depend on which path rendered them: clipped as it clips,
//! up to its surface hit, which is shaded lane by lane as `li` shades it.

use crate::accel::Hit;
use crate::film::extras::NoExtras;
use crate::film::{AovSample, PixelAccumulator};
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

    /// Tile `[x0, x1, y0, y1]`'s pixels, row-major, each one's `spp`
    /// samples accumulated in sample order and given to `done`, with the
    /// step and shadow-ray counts in `stats`. Where one pixel's samples
    /// fill too few lanes, a packet holds neighbouring pixels' samples
    /// (`block`: 2×2 pixels at 2 spp), each sample with the sampler, ray
    /// and result it has alone, so the image does not change.
    #[allow(clippy::too_many_arguments)]
    pub fn sample_tile(
        &self,
        prep: &Prepared,
        seed: u64,
        spp: u32,
        [x0, x1, y0, y1]: [u32; 4],
        stats: &mut RenderStats,
        mut done: impl FnMut(PixelAccumulator),
    ) {
        let (bw, bh) = block(spp);
        let w = (x1 - x0) as usize;
        let mut scratch = packet::Scratch::default();
        // A band of `bh` rows, its pixels' accumulators row by row.
        let mut band = vec![PixelAccumulator::default(); w * bh as usize];
        let mut y = y0;
        while y < y1 {
            let rows = bh.min(y1 - y);
            band.fill(PixelAccumulator::default());
            let mut x = x0;
            while x < x1 {
                let cols = bw.min(x1 - x);
                if (bw, bh) == (1, 1) {
                    let acc = &mut band[(x - x0) as usize];
                    self.sample_pixel(prep, x, y, seed, spp, acc, stats, &mut scratch);
                } else {
                    // The block's samples (at most `LANES`), pixel by pixel
                    // (row-major), each pixel's in sample order.
                    let mut items = [(0u32, 0u32, 0u32); packet::LANES];
                    let mut n = 0;
                    for py in y..y + rows {
                        for px in x..x + cols {
                            for i in 0..spp {
                                items[n] = (px, py, i);
                                n += 1;
                            }
                        }
                    }
                    let band = &mut band;
                    let add = |(px, py, _), s: &AovSample| {
                        band[(py - y) as usize * w + (px - x0) as usize].add(s);
                    };
                    self.march_samples(prep, seed, &items[..n], stats, &mut scratch, add);
                }
                x += cols;
            }
            for acc in &band[..rows as usize * w] {
                stats.samples += spp as u64;
                done(*acc);
            }
            y += rows;
        }
    }

    /// Pixel (`x`, `y`)'s `spp` samples into `acc` and the step and
    /// shadow-ray counts of `stats`, `LANES` at a time, in sample order.
    #[allow(clippy::too_many_arguments)]
    fn sample_pixel(
        &self,
        prep: &Prepared,
        x: u32,
        y: u32,
        seed: u64,
        spp: u32,
        acc: &mut PixelAccumulator,
        stats: &mut RenderStats,
        scratch: &mut packet::Scratch,
    ) {
        const L: usize = packet::LANES;
        let mut i = 0;
        while i < spp {
            let m = (spp - i).min(L as u32) as usize;
            let items: [(u32, u32, u32); L] = std::array::from_fn(|j| (x, y, i + j as u32));
            self.march_samples(prep, seed, &items[..m], stats, scratch, |_, s| acc.add(s));
            i += m as u32;
        }
    }

    /// The samples `items` (pixel x, y and sample index; at most `LANES`)
    /// marched as one packet, each one's film sample given to `add` in
    /// their order, and their counts added to `stats`.
    fn march_samples(
        &self,
        prep: &Prepared,
        seed: u64,
        items: &[(u32, u32, u32)],
        stats: &mut RenderStats,
        scratch: &mut packet::Scratch,
        mut add: impl FnMut((u32, u32, u32), &AovSample),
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
        let m = items.len();
        assert!(m <= L);
        let mut samplers: [Sampler; L] = std::array::from_fn(|j| {
            let (x, y, i) = items[j.min(m - 1)];
            Sampler::with_kind(prep.sampler, seed, x, y, i)
        });
        // `sample_view`'s jitter, ray and clipping, then `li`'s surface
        // hit, which ends the march.
        let (mut rays, mut tmax, mut near) = (
            [Ray::new(glam::Vec3A::ZERO, glam::Vec3A::X); L],
            [0.0; L],
            [0.0; L],
        );
        let mut hits: [Option<Hit>; L] = [None; L];
        for j in 0..m {
            let (x, y, _) = items[j];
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
            scratch,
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
            add(items[j], &px);
            stats.steps += v.steps as u64;
            stats.shadow_rays += v.shadow_rays as u64;
        }
    }
}

/// The block of pixels (columns, rows) whose samples share a packet at
/// `spp`: as many as the lanes hold, 2 rows high (a 2×2 block's rays
/// diverge less than 4 pixels of a row); one pixel from `LANES / 2 + 1`
/// spp up (more than one packet per pixel from `LANES + 1`).
pub fn block(spp: u32) -> (u32, u32) {
    let per = packet::LANES as u32 / spp.max(1);
    match per {
        0 | 1 => (1, 1),
        p => (p / 2, 2),
    }
}
