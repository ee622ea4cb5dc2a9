//! Tracking along a ray that meets one grid region, the common case (a
//! cloud): `Tracker::next` with the majorant cells walked in a loop of
//! locals, the same pieces, depths and collisions as the general walk
//! over entries (docs/dev/conventions.md#null-collision-tracking).

use super::super::entries::Kind;
use super::super::optical_depth::{next_up, solve_depth, transmittances};
use super::{Step, Tracker};
use crate::volume::majorant::MajorantGrid;
use crate::Rgb;

impl Tracker<'_> {
    /// `next` for a tracker whose one entry is a grid walked over `m`:
    /// the same pieces, depths and collisions, its cells walked in a loop
    /// of locals (the tracked rates are all the rates: τ_tracked = τ). T̄
    /// comes over the hero channel's value (`over_hero`).
    #[inline(always)]
    pub(super) fn next_grid(&mut self, m: &MajorantGrid, u: f32) -> Step {
        let h = self.hero;
        let mut remaining = -((1.0 - u).max(f32::MIN_POSITIVE).ln()) as f64;
        let mut tau = Rgb::ZERO;
        let (tmax, last) = (self.tmax, self.last);
        let e = &mut self.entries[0];
        let (t0, t1, sigma_t, floor) = (e.t0, e.t1, e.sigma_t, Rgb::splat(e.floor));
        let Kind::Grid { dda } = &mut e.kind else {
            unreachable!("`grid` is set for a grid entry only")
        };
        let mut t = self.t;
        let (te, end, c) = loop {
            if t >= tmax {
                self.t = t;
                let t_maj = over_hero(tau, h);
                return Step::End {
                    t_maj,
                    t_maj_tracked: t_maj,
                };
            }
            // `piece`, for this one entry.
            let (end, c) = if t < last.0 {
                (last.0, last.1)
            } else if t < t0 {
                (tmax.min(t0).max(t), Rgb::ZERO)
            } else if t >= t1 {
                (tmax.max(t), Rgb::ZERO)
            } else {
                let mut exit = dda.exit();
                while exit <= t {
                    dda.advance(m);
                    let next = dda.exit();
                    if next == exit {
                        break;
                    }
                    exit = next;
                }
                let c = sigma_t * m.cell_max(dda.index()) + floor;
                (tmax.min(t1).min(exit).max(t), c)
            };
            if c == Rgb::ZERO {
                t = if end.is_finite() && end > t {
                    end
                } else if end.is_finite() {
                    next_up(t)
                } else {
                    tmax
                };
                continue;
            }
            let len = (end - t) as f64;
            let tau_h = c[h] as f64 * len;
            if tau_h <= remaining {
                remaining -= tau_h;
                tau += c * len as f32;
                t = if !end.is_finite() {
                    tmax
                } else if end > t {
                    end
                } else {
                    next_up(t)
                };
                continue;
            }
            let x = solve_depth(c[h] as f64, &[], h, remaining, len);
            let te = (t as f64 + x) as f32;
            let te = if te > t { te } else { next_up(t) }.min(end);
            tau += c * (te - t) as f64 as f32;
            break (te, end, c);
        };
        self.t = te;
        self.last = if te < end {
            (end, c, c)
        } else {
            (f32::NEG_INFINITY, Rgb::ZERO, Rgb::ZERO)
        };
        self.steps += 1;
        let t_maj = over_hero(tau, h);
        Step::Collision(self.collide(te, (c, c), (t_maj, t_maj)))
    }
}

/// e^(−(τ − τ_h)) per channel, T̄ over the hero channel's T̄: every weight
/// takes T̄ only over a hero pdf that holds e^(−τ_h), and for grey media
/// this is exactly 1, without an `exp`.
#[inline(always)]
fn over_hero(tau: Rgb, h: usize) -> Rgb {
    let d = tau - Rgb::splat(tau[h]);
    if d == Rgb::ZERO {
        Rgb::ONE
    } else {
        transmittances(d, d).0
    }
}
