//! Null-scattering tracking along one ray (pbrt-v4 §14.2, `SampleT_maj`;
//! Novák et al. 2014 and 2018; docs/dev/conventions.md#null-collision-tracking).
//!
//! The medium's extinction is bounded by a majorant σ̄ ≥ σt that is the sum
//! of one term per region along the ray:
//! - grids: σt × the coarse max-density cell of `volume/majorant.rs`, walked
//!   with its DDA (null collisions where σt < σ̄);
//! - homogeneous and exponential regions: σ̄ = σt exactly, so their
//!   free-flight distances are sampled in closed form (no null collisions)
//!   and their transmittance is e^(−τ) in closed form;
//! - a constant "floor" rate where a region emits but its σt·density does
//!   not bound where (a separate emission grid, or σt = 0): collisions there
//!   are null and only collect emission.
//!
//! Distances are sampled per majorant piece by inverting the hero channel's
//! optical depth; RGB majorants are carried per channel for spectral MIS
//! (pbrt-v4's hero wavelength, here a hero colour channel).

use glam::Vec3A;

use crate::math::Ray;

use super::entries::{Entry, Kind, Spill};
use super::optical_depth::{exp_integral, next_up, solve_depth, transmittances};
pub use super::phase_mix::{PhaseMix, MAX_REGIONS};

use crate::volume::majorant::MajorantGrid;
use crate::volume::{DenseGrid, Instant, Medium, PreparedRegion};
use crate::Rgb;

mod phase;
mod setup;
mod single_grid;

/// Regions a tracker holds in its own arrays; a ray meeting more keeps
/// them all in a buffer lent by its thread (`entries.rs`). Small, as most
/// rays meet one or two regions and the arrays are filled per tracker.
const INLINE: usize = 4;

/// How a region takes part in tracking, fixed when the scene is prepared.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RegionTrack {
    /// σt in closed form (homogeneous, exponential): exact sampling and
    /// closed-form transmittance.
    pub exact: bool,
    /// Walk the majorant grid (grids with active voxels).
    pub grid: bool,
    /// Constant null-collision rate over the extent, so that emission is
    /// sampled where σt·density does not reach (0: none).
    pub floor: f32,
    /// The region emits (its `lve` is not identically zero).
    pub emits: bool,
}

impl RegionTrack {
    /// Nothing to track: no extinction and no emission to collect.
    pub fn is_inert(&self) -> bool {
        !self.exact && !self.grid && self.floor == 0.0
    }
}

/// One tentative collision: the coefficients there and the majorant
/// transmittance since the previous collision (or the start).
#[derive(Clone, Copy, Debug)]
pub struct Collision {
    pub t: f32,
    pub p: Vec3A,
    pub sigma_a: Rgb,
    pub sigma_s: Rgb,
    /// σ̄ of every region (tracked and exact) at the point.
    pub sigma_maj: Rgb,
    /// σ̄ of the tracked regions alone (the ratio tracker's majorant).
    pub sigma_maj_tracked: Rgb,
    /// σn = σ̄ − σt ≥ 0 (only tracked regions have null collisions).
    pub sigma_n: Rgb,
    /// T̄ of every region and of the tracked ones since the last step, up
    /// to a factor common to both and to their channels (one-grid trackers
    /// give them over the hero channel's T̄): weights take only their
    /// ratios to a hero channel's.
    pub t_maj: Rgb,
    pub t_maj_tracked: Rgb,
}

/// The outcome of one tracking step.
#[derive(Clone, Copy, Debug)]
pub enum Step {
    Collision(Collision),
    /// No collision before the end of the ray: majorant transmittances of
    /// the final stretch (up to a common factor, as `Collision`'s).
    End {
        t_maj: Rgb,
        t_maj_tracked: Rgb,
    },
}

/// A ray prepared against the medium's regions for tracking over `[tmin, tmax]`.
pub struct Tracker<'a> {
    look: Look<'a>,
    ray: Ray,
    n: usize,
    /// The entries while they fit (`spill` empty).
    entries: [Entry; INLINE],
    /// Densities of the entries at the last collision.
    density: [f32; INLINE],
    /// Scratch for `piece`'s exponential terms (kept to avoid a fill per step).
    exps: [(Rgb, f64); INLINE],
    /// Every entry, density and term when the ray meets more than
    /// `INLINE` regions (a buffer lent by the thread's pool).
    spill: Spill,
    t: f32,
    tmax: f32,
    hero: usize,
    /// Tentative collisions so far.
    pub steps: u32,
    /// The constant majorant piece of the last collision, `(end, σ̄,
    /// σ̄ tracked)` (end −∞: none): the next flight from a collision inside
    /// it starts from it instead of walking the entries again.
    last: (f32, Rgb, Rgb),
    /// The majorant grid of the one entry when the ray meets a single
    /// grid region (the common case): `next` walks its cells directly.
    grid: Option<&'a MajorantGrid>,
    /// That one grid's voxels when it is dense, still and has no albedo
    /// grid: `next` looks its collisions up directly (`collide_dense`).
    dense: Option<&'a DenseGrid>,
}

/// How entries look up their regions: the medium, and the camera sample's
/// time; `moving`: some entry's region moves (its lookup ray is in its
/// frame pose, its points come from it).
#[derive(Clone, Copy)]
struct Look<'a> {
    medium: &'a Medium,
    at: Instant,
    moving: bool,
}

impl Look<'_> {
    #[inline(always)]
    fn region(&self, e: &Entry) -> &PreparedRegion {
        &self.medium.regions[e.region as usize]
    }

    /// Where entry `e`'s region looks up the world point `p`, `t` along
    /// the ray: `p` when it is still, else its frame pose's point, carried
    /// back along its flow.
    #[inline(always)]
    fn point(&self, e: &Entry, t: f32, p: Vec3A) -> Vec3A {
        let r = self.region(e);
        match &r.motion {
            Some(m) if self.moving => {
                m.advect(r.from_lookup.transform_point3a(e.lookup.at(t)), self.at)
            }
            _ => p,
        }
    }
}

impl<'a> Tracker<'a> {
    /// The entries (inline or spilled).
    #[inline(always)]
    fn entries(&self) -> &[Entry] {
        if self.spill.is_empty() {
            &self.entries[..self.n]
        } else {
            &self.spill.entries
        }
    }

    /// The entries, their densities at the last collision and the
    /// exponential terms' scratch.
    #[inline(always)]
    #[allow(clippy::type_complexity)]
    fn parts(&mut self) -> (&mut [Entry], &mut [f32], &mut [(Rgb, f64)]) {
        if self.spill.is_empty() {
            (
                &mut self.entries[..self.n],
                &mut self.density[..self.n],
                &mut self.exps,
            )
        } else {
            let s = &mut self.spill;
            (&mut s.entries, &mut s.density, &mut s.exps)
        }
    }

    /// Whether any region lies along the ray.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Closed-form τ of the exact regions over the whole range.
    pub fn exact_tau(&self) -> Rgb {
        let mut tau = Rgb::ZERO;
        for e in self.entries() {
            match e.kind {
                Kind::Constant => tau += e.sigma_t * (e.t1 - e.t0),
                Kind::Exponential { a, b, up, min } => {
                    let (h0, q) = (
                        ((e.lookup.at(e.t0) - min).dot(up)) as f64,
                        (b * e.lookup.d.dot(up)) as f64,
                    );
                    let mass =
                        a as f64 * (-(b as f64) * h0).exp() * exp_integral(q, (e.t1 - e.t0) as f64);
                    tau += e.sigma_t * mass as f32;
                }
                _ => {}
            }
        }
        tau
    }

    /// The majorant piece starting at `t`: where it ends, its constant
    /// rates (all sampled regions, and the tracked ones alone), and the
    /// exponential terms `(σt·a·e^(−b·h(t)), q)` whose rate is A·e^(−q·s).
    #[inline]
    fn piece(&mut self, t: f32) -> (f32, Rgb, Rgb, usize) {
        let mut end = self.tmax;
        let mut c = Rgb::ZERO;
        let mut c_tr = Rgb::ZERO;
        let mut ne = 0;
        let look = self.look;
        let (entries, _, exps) = self.parts();
        for e in entries.iter_mut() {
            if !e.sampled {
                continue;
            }
            if t < e.t0 {
                end = end.min(e.t0);
                continue;
            }
            if t >= e.t1 {
                continue;
            }
            end = end.min(e.t1);
            let floor = Rgb::splat(e.floor);
            match &mut e.kind {
                Kind::Constant => c += e.sigma_t,
                Kind::Exponential { a, b, up, min } => {
                    let h = (e.lookup.at(t) - *min).dot(*up);
                    let a_t = *a * (-*b * h).exp();
                    exps[ne] = (e.sigma_t * a_t, (*b * e.lookup.d.dot(*up)) as f64);
                    ne += 1;
                }
                Kind::Grid { dda } => {
                    let m = look.medium.regions[e.region as usize]
                        .majorant
                        .as_ref()
                        .expect("grid entries have a majorant");
                    while dda.exit() <= t {
                        let before = dda.exit();
                        dda.advance(m);
                        if dda.exit() == before {
                            break;
                        }
                    }
                    end = end.min(dda.exit());
                    let r = e.sigma_t * m.cell_max(dda.index()) + floor;
                    c += r;
                    c_tr += r;
                }
                Kind::Floor => {
                    c += floor;
                    c_tr += floor;
                }
            }
        }
        (end.max(t), c, c_tr, ne)
    }

    /// Walk to the next tentative collision (the optical depth to it in
    /// the hero channel is −ln(1 − u)), or to the end of the ray.
    pub fn next(&mut self, u: f32) -> Step {
        if let Some(m) = self.grid {
            return self.next_grid(m, u);
        }
        let h = self.hero;
        // u < 1 on the sampler's 2^-24 lattice, so 1 − u ≥ 2^-24: finite.
        let mut remaining = -((1.0 - u).max(f32::MIN_POSITIVE).ln()) as f64;
        let mut tau = Rgb::ZERO;
        let mut tau_tr = Rgb::ZERO;
        loop {
            let t = self.t;
            if t >= self.tmax {
                let (t_maj, t_maj_tracked) = transmittances(tau, tau_tr);
                return Step::End {
                    t_maj,
                    t_maj_tracked,
                };
            }
            // `piece` would return the same constant piece for any t before
            // its end: it has no exponential terms (their rate moves).
            let (end, c, c_tr, ne) = if t < self.last.0 {
                (self.last.0, self.last.1, self.last.2, 0)
            } else {
                self.piece(t)
            };
            let exps = &self.exps()[..ne];
            if ne == 0 && c == Rgb::ZERO {
                // Nothing to collide with up to `end` (∞: past every region).
                self.t = if end.is_finite() && end > t {
                    end
                } else if end.is_finite() {
                    next_up(t)
                } else {
                    self.tmax
                };
                continue;
            }
            let len = (end - t) as f64;
            // Hero optical depth of the whole piece.
            let mut tau_h = c[h] as f64 * len;
            for (a, q) in exps {
                tau_h += a[h] as f64 * exp_integral(*q, len);
            }
            if tau_h <= remaining {
                remaining -= tau_h;
                tau += c * len as f32;
                tau_tr += c_tr * len as f32;
                for (a, q) in exps {
                    tau += *a * exp_integral(*q, len) as f32;
                }
                if !end.is_finite() {
                    self.t = self.tmax;
                    continue;
                }
                // Step past the boundary (a DDA cell exit or an extent).
                self.t = if end > t { end } else { next_up(t) };
                continue;
            }
            let x = solve_depth(c[h] as f64, exps, h, remaining, len);
            let te = (t as f64 + x) as f32;
            let te = if te > t { te } else { next_up(t) }.min(end);
            let x = (te - t) as f64;
            tau += c * x as f32;
            tau_tr += c_tr * x as f32;
            let mut maj = c;
            for (a, q) in exps {
                tau += *a * exp_integral(*q, x) as f32;
                maj += *a * (-q * x).exp() as f32;
            }
            self.t = te;
            self.last = if ne == 0 && te < end {
                (end, c, c_tr)
            } else {
                (f32::NEG_INFINITY, Rgb::ZERO, Rgb::ZERO)
            };
            self.steps += 1;
            let depths = transmittances(tau, tau_tr);
            return Step::Collision(self.collide(te, (maj, c_tr), depths));
        }
    }

    /// Coefficients at the collision at `t`, whose majorants are `(σ̄,
    /// σ̄ tracked)` and transmittances since the last step `(T̄, T̄ tracked)`.
    #[inline]
    fn collide(
        &mut self,
        t: f32,
        (maj, maj_tr): (Rgb, Rgb),
        (t_maj, t_maj_tracked): (Rgb, Rgb),
    ) -> Collision {
        let p = self.ray.at(t);
        let mut sigma_a = Rgb::ZERO;
        let mut sigma_s = Rgb::ZERO;
        let mut st_tracked = Rgb::ZERO;
        let look = self.look;
        let (entries, density, _) = self.parts();
        for (e, dk) in entries.iter().zip(density.iter_mut()) {
            let r = look.region(e);
            let d = if t < e.t0 || t > e.t1 {
                0.0
            } else {
                match e.kind {
                    Kind::Constant => 1.0,
                    _ if look.moving && r.advects() => r.density(look.point(e, t, p)),
                    _ => r.region.density.at_lookup(&r.lookup_extent, e.lookup.at(t)),
                }
            };
            *dk = d;
            if d == 0.0 {
                continue;
            }
            // Through the region, so an albedo grid tints σs (σt stays).
            let q = look.point(e, t, p);
            let (a, sc) = r.coefficients_given(q, d);
            sigma_a += a;
            sigma_s += sc;
            if e.sampled && !matches!(e.kind, Kind::Constant | Kind::Exponential { .. }) {
                st_tracked += e.sigma_t * d;
            }
        }
        Collision {
            t,
            p,
            sigma_a,
            sigma_s,
            sigma_maj: maj,
            sigma_maj_tracked: maj_tr,
            sigma_n: (maj_tr - st_tracked).max(Rgb::ZERO),
            t_maj,
            t_maj_tracked,
        }
    }

    /// The exponential terms `piece` wrote.
    #[inline(always)]
    fn exps(&self) -> &[(Rgb, f64)] {
        if self.spill.is_empty() {
            &self.exps
        } else {
            &self.spill.exps
        }
    }

    /// The entries' densities at the last collision.
    #[inline(always)]
    fn densities(&self) -> &[f32] {
        if self.spill.is_empty() {
            &self.density[..self.n]
        } else {
            &self.spill.density
        }
    }

    /// σ̄ at `t` of a tracker made with every region sampled, as its
    /// collision there would see it (the unidirectional density of a point
    /// that next-event estimation drew instead).
    pub fn majorant_at(&mut self, t: f32) -> Rgb {
        let (_, c, _, ne) = self.piece(t);
        self.exps()[..ne].iter().fold(c, |m, (a, _)| m + *a)
    }

    /// Emitted radiance per unit length at the last collision point `p`.
    pub fn lve(&self, p: Vec3A) -> Rgb {
        let mut l = Rgb::ZERO;
        for e in self.entries() {
            if e.emits {
                l += self.look.region(e).lve(self.look.point(e, self.t, p));
            }
        }
        l
    }

    /// Whether any region along the ray emits.
    pub fn emits(&self) -> bool {
        self.entries().iter().any(|e| e.emits)
    }
}
