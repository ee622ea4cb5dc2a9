//! Tracking along a ray that meets one grid region, the common case (a
//! cloud): `Tracker::next` with the majorant cells walked in a loop of
//! locals, the same pieces, depths and collisions as the general walk
//! over entries (docs/dev/conventions.md#null-collision-tracking).
//!
//! Where the majorant grid keeps a lower bound per cell (`cell_min`, still
//! dense grids), σ̄ = σc + σr splits into a control σc = σt·min, known in
//! closed form over the cell, and a residual σr = σ̄ − σc: ratio trackers
//! sample tentative collisions of σr alone and weigh the stretch between
//! them by e^(−∫σc) (residual ratio tracking, Novák et al. 2014, §4,
//! docs/references.md#papers); delta trackers still sample σ̄ and report
//! σr as their tracked part, the density a ratio tracker would give their
//! null collisions (for MIS).

use super::super::entries::Kind;
use super::super::optical_depth::{next_up, solve_depth, transmittances};
use super::{Step, Tracker};
use crate::volume::majorant::MajorantGrid;
use crate::Rgb;

/// The control's optical depth (hero channel) after which a residual ratio
/// tracker pauses for its caller's roulette: without it, a shadow ray whose
/// residual collides rarely walks on through dense cells long after the
/// control has made it negligible.
const PAUSE: f32 = 0.5;

impl Tracker<'_> {
    /// `next` for a tracker whose one entry is a grid walked over `m`:
    /// the same pieces, depths and collisions, its cells walked in a loop
    /// of locals; with `CONTROL` (`m.has_min()`) residual ratio tracking
    /// as the module comment says, else the tracked rates are all the
    /// rates (τ_tracked = τ).
    #[inline(always)]
    pub(super) fn next_grid<const CONTROL: bool>(&mut self, m: &MajorantGrid, u: f32) -> Step {
        let h = self.hero;
        let ratio = CONTROL && self.ratio;
        let mut remaining = -((1.0 - u).max(f32::MIN_POSITIVE).ln()) as f64;
        // Optical depth of the sampled rate, and of the control.
        let mut tau = Rgb::ZERO;
        let mut tau_c = Rgb::ZERO;
        // `last.2` holds the piece's control rate here.
        let (tmax, last) = (self.tmax, self.last);
        let e = &mut self.entries[0];
        let (t0, t1, sigma_t, floor) = (e.t0, e.t1, e.sigma_t, Rgb::splat(e.floor));
        let Kind::Grid { dda } = &mut e.kind else {
            unreachable!("`grid` is set for a grid entry only")
        };
        let mut t = self.t;
        let (te, end, c, ctl) = loop {
            if t >= tmax {
                self.t = t;
                let (t_maj, t_maj_tracked, t_control) = outcome::<CONTROL>(ratio, h, tau, tau_c);
                return Step::End {
                    t_maj,
                    t_maj_tracked,
                    t_control,
                };
            }
            // `piece`, for this one entry: the sampled rate and the control.
            let (end, c, ctl) = if t < last.0 {
                (last.0, last.1, last.2)
            } else if t < t0 {
                (tmax.min(t0).max(t), Rgb::ZERO, Rgb::ZERO)
            } else if t >= t1 {
                (tmax.max(t), Rgb::ZERO, Rgb::ZERO)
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
                let i = dda.index(m);
                let full = sigma_t * m.cell_max(i) + floor;
                let ctl = if CONTROL {
                    sigma_t * m.cell_min(i)
                } else {
                    Rgb::ZERO
                };
                let c = if ratio { full - ctl } else { full };
                (tmax.min(t1).min(exit).max(t), c, ctl)
            };
            if c == Rgb::ZERO {
                let next = if end.is_finite() && end > t {
                    end
                } else if end.is_finite() {
                    next_up(t)
                } else {
                    tmax
                };
                if CONTROL && end.is_finite() {
                    tau_c += ctl * (next - t);
                }
                t = next;
                if ratio && tau_c[h] > PAUSE {
                    return self.pause(t, tau, tau_c);
                }
                continue;
            }
            let len = (end - t) as f64;
            let tau_h = c[h] as f64 * len;
            if tau_h <= remaining {
                remaining -= tau_h;
                tau += c * len as f32;
                if CONTROL {
                    tau_c += ctl * len as f32;
                }
                t = if !end.is_finite() {
                    tmax
                } else if end > t {
                    end
                } else {
                    next_up(t)
                };
                if ratio && tau_c[h] > PAUSE {
                    return self.pause(t, tau, tau_c);
                }
                continue;
            }
            let x = solve_depth(c[h] as f64, &[], h, remaining, len);
            let te = (t as f64 + x) as f32;
            let te = if te > t { te } else { next_up(t) }.min(end);
            let x = (te - t) as f64 as f32;
            tau += c * x;
            if CONTROL {
                tau_c += ctl * x;
            }
            break (te, end, c, ctl);
        };
        self.t = te;
        self.last = if te < end {
            (end, c, ctl)
        } else {
            (f32::NEG_INFINITY, Rgb::ZERO, Rgb::ZERO)
        };
        self.steps += 1;
        let (t_maj, t_maj_tracked, t_control) = outcome::<CONTROL>(ratio, h, tau, tau_c);
        // The tracked majorant: the residual, which is what a ratio
        // tracker samples (σ̄ − σc for a delta tracker's null collisions).
        let maj_tr = if CONTROL && !ratio { c - ctl } else { c };
        // `collide` takes σn = σ̄ tracked + σc − σt: σ̄ − σt for a delta
        // tracker, λ − (σt − σc) for a ratio tracker sampling rate λ.
        let rates = (c, maj_tr, if ratio { ctl } else { c - maj_tr });
        Step::Collision(self.collide(te, rates, (t_maj, t_maj_tracked, t_control)))
    }
}

impl Tracker<'_> {
    /// Stop a residual ratio tracker at the piece boundary `t` (`Step::Pause`).
    #[inline(never)]
    fn pause(&mut self, t: f32, tau: Rgb, tau_c: Rgb) -> Step {
        self.t = t;
        self.last = (f32::NEG_INFINITY, Rgb::ZERO, Rgb::ZERO);
        let (_, t_maj_tracked, t_control) = outcome::<true>(true, self.hero, tau, tau_c);
        Step::Pause {
            t_maj_tracked,
            t_control,
        }
    }
}

/// `(T̄, T̄ tracked, T control)` of a stretch whose sampled rate has depth
/// `tau` and whose control has depth `tau_c`: a ratio tracker (`ratio`)
/// samples the residual (tracked = sampled) and weighs by e^(−τc); a delta
/// tracker samples all of σ̄, of which the residual is tracked. T̄ and T̄
/// tracked come over the hero channel's T̄, e^(−τ_h): every weight divides
/// them by a hero pdf that holds it, and for grey media they are then 1
/// without an `exp`.
#[inline(always)]
fn outcome<const CONTROL: bool>(ratio: bool, h: usize, tau: Rgb, tau_c: Rgb) -> (Rgb, Rgb, Rgb) {
    let hero = Rgb::splat(tau[h]);
    let t = over_hero(tau, hero);
    if !CONTROL {
        (t, t, Rgb::ONE)
    } else if ratio {
        (t, t, transmittances(tau_c, tau_c).0)
    } else {
        (t, over_hero((tau - tau_c).max(Rgb::ZERO), hero), Rgb::ONE)
    }
}

/// e^(−(τ − τ_h)) per channel: 1 where τ is grey and τ_h its value.
#[inline(always)]
fn over_hero(tau: Rgb, hero: Rgb) -> Rgb {
    if tau == hero {
        Rgb::ONE
    } else {
        transmittances(tau - hero, tau - hero).0
    }
}
