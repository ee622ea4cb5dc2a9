//! Building a tracker: the entries of the regions along its ray, each
//! with its lookup ray, closed-form or majorant-DDA kind and extent
//! (docs/dev/conventions.md#null-collision-tracking); `tracking.rs` walks
//! them.

use super::super::entries::{Entry, Kind, Spill};
use super::{Look, RegionTrack, Tracker, INLINE};
use crate::math::Ray;
use crate::volume::majorant::Dda;
use crate::volume::{Density, Instant, Medium, PreparedRegion};
use crate::Rgb;

/// Region `i`'s entry for `ray` over `[tmin, tmax]`, or None where the
/// ray misses it.
#[inline(always)]
fn entry(
    i: usize,
    r: &PreparedRegion,
    track: &RegionTrack,
    (ray, at): (&Ray, Instant),
    (tmin, tmax): (f32, f32),
    exact_sampled: bool,
) -> Option<Entry> {
    let ray = &r.frame_ray(ray, at);
    let (t0, t1) = r.intersect(ray, tmin, tmax)?;
    if t1 <= t0 {
        return None;
    }
    let lookup = ray.transformed(&r.to_lookup);
    let cell = ray.transformed(&r.to_cell);
    let kind = match (&r.region.density, &r.majorant) {
        _ if track.exact => match &r.region.density {
            Density::Exponential(e) => Kind::Exponential {
                a: e.a,
                b: e.b,
                up: e.up,
                min: r.region.extent.min,
            },
            _ => Kind::Constant,
        },
        (_, Some(m)) if track.grid => Kind::Grid {
            dda: Dda::new(m, &cell, t0),
        },
        _ => Kind::Floor,
    };
    Some(Entry {
        region: i as u32,
        sampled: exact_sampled || !track.exact,
        t0,
        t1,
        lookup,
        sigma_t: r.sigma_t,
        floor: track.floor,
        emits: track.emits,
        kind,
    })
}

impl Drop for Tracker<'_> {
    fn drop(&mut self) {
        if self.spill.entries.capacity() > 0 {
            std::mem::take(&mut self.spill).give();
        }
    }
}

impl<'a> Tracker<'a> {
    /// `tracks[i]` says how region `i` is tracked; with `exact_sampled`
    /// false, closed-form regions are left out of the sampled process
    /// (ratio tracking takes their transmittance from `exact_tau`).
    #[inline]
    pub fn new(
        medium: &'a Medium,
        tracks: &[RegionTrack],
        ray: (&Ray, Instant),
        tmin: f32,
        tmax: f32,
        hero: usize,
        exact_sampled: bool,
    ) -> Tracker<'a> {
        Tracker::new_where(
            medium,
            tracks,
            ray,
            (tmin, tmax),
            hero,
            exact_sampled,
            |_| true,
        )
    }

    /// `new` over the regions `keep` takes only (a shadow ray towards a
    /// light that some volumes do not shadow). This moves the tracker (its
    /// kilobytes are a `memcpy`): per-ray callers build it in place with
    /// `start` and `take_regions`.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub fn new_where(
        medium: &'a Medium,
        tracks: &[RegionTrack],
        ray: (&Ray, Instant),
        span: (f32, f32),
        hero: usize,
        exact_sampled: bool,
        keep: impl Fn(usize) -> bool,
    ) -> Tracker<'a> {
        let mut tr = Tracker::start(medium, ray, span, hero);
        tr.take_regions(tracks, exact_sampled, keep);
        tr
    }

    /// A tracker of `ray` over `[tmin, tmax]` meeting no region yet. Only
    /// a struct literal, so the caller's variable is built in place (with
    /// anything that may panic before the return, the tracker, which has
    /// a destructor, would be built aside and copied).
    #[inline(always)]
    pub fn start(
        medium: &'a Medium,
        (ray, at): (&Ray, Instant),
        (tmin, tmax): (f32, f32),
        hero: usize,
    ) -> Tracker<'a> {
        let none = Entry {
            region: 0,
            sampled: false,
            t0: 0.0,
            t1: 0.0,
            lookup: *ray,
            sigma_t: Rgb::ZERO,
            floor: 0.0,
            emits: false,
            kind: Kind::Floor,
        };
        Tracker {
            look: Look {
                medium,
                at,
                moving: medium.moves,
            },
            ray: *ray,
            n: 0,
            entries: [none; INLINE],
            density: [0.0; INLINE],
            exps: [(Rgb::ZERO, 0.0); INLINE],
            spill: Spill::default(),
            t: tmin,
            tmax,
            hero,
            steps: 0,
            last: (f32::NEG_INFINITY, Rgb::ZERO, Rgb::ZERO),
            grid: None,
            dense: None,
        }
    }

    /// Add the regions along the ray that `keep` takes; `tracks[i]` says
    /// how region `i` is tracked; with `exact_sampled` false, closed-form
    /// regions are left out of the sampled process (ratio tracking takes
    /// their transmittance from `exact_tau`).
    #[inline(always)]
    pub fn take_regions(
        &mut self,
        tracks: &[RegionTrack],
        exact_sampled: bool,
        keep: impl Fn(usize) -> bool,
    ) {
        let medium = self.look.medium;
        let (ray, at) = (self.ray, self.look.at);
        let span = (self.t, self.tmax);
        if medium.has_bvh() {
            self.fill_near(tracks, (&ray, at), span, exact_sampled, &keep);
        } else {
            // The loop of a medium of a few regions, kept inline.
            for (i, (r, track)) in medium.regions.iter().zip(tracks).enumerate() {
                if !track.is_inert() && keep(i) {
                    if let Some(e) = entry(i, r, track, (&ray, at), span, exact_sampled) {
                        self.push(e);
                    }
                }
            }
        }
        if !self.spill.is_empty() {
            self.spill.size_scratch();
        }
        let e = &self.entries[0];
        self.grid = match e.kind {
            Kind::Grid { .. } if self.n == 1 && e.sampled => {
                medium.regions[e.region as usize].majorant.as_deref()
            }
            _ => None,
        };
        self.dense = match self.grid.map(|_| &medium.regions[e.region as usize]) {
            Some(r) if !medium.moves && r.albedo.is_none() => match &r.region.density {
                Density::Dense(g) => Some(g),
                _ => None,
            },
            _ => None,
        };
    }

    /// The entries of the regions along the ray, which the medium's region
    /// BVH finds (in the medium's order, as the plain loop).
    #[inline(never)]
    fn fill_near(
        &mut self,
        tracks: &[RegionTrack],
        (ray, at): (&Ray, Instant),
        span: (f32, f32),
        exact_sampled: bool,
        keep: &impl Fn(usize) -> bool,
    ) {
        let medium = self.look.medium;
        medium.each_along(ray, span.0, span.1, |i, r| {
            let track = &tracks[i];
            if !track.is_inert() && keep(i) {
                if let Some(e) = entry(i, r, track, (ray, at), span, exact_sampled) {
                    self.push(e);
                }
            }
            true
        });
    }

    #[inline(always)]
    fn push(&mut self, e: Entry) {
        if self.n < INLINE {
            self.entries[self.n] = e;
        } else {
            self.spill_push(e);
        }
        self.n += 1;
    }

    /// An entry past the inline capacity: every entry moves to the spill.
    #[inline(never)]
    fn spill_push(&mut self, e: Entry) {
        if self.spill.is_empty() {
            self.spill = Spill::take();
            self.spill.entries.extend_from_slice(&self.entries);
        }
        self.spill.entries.push(e);
    }
}
