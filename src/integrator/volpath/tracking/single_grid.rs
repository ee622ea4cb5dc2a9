//! Tracking along a ray that meets one grid region, the common case (a
//! cloud): `Tracker::next` with the majorant cells walked in a loop of
//! locals, the same pieces, depths and collisions as the general walk
//! over entries (docs/dev/conventions.md#null-collision-tracking).

use super::super::entries::Kind;
use super::super::optical_depth::{next_up, solve_depth, transmittances};
use super::{Collision, Step, Tracker};
use crate::volume::majorant::MajorantGrid;
use crate::volume::DenseGrid;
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
        Step::Collision(match self.dense {
            Some(g) => self.collide_dense(g, te, c, t_maj),
            None => self.collide(te, (c, c), (t_maj, t_maj)),
        })
    }

    /// `collide` for the one entry of a still dense grid without an albedo
    /// grid (`Tracker::dense`): the same lookup and products, so the same
    /// bits, without the walk over entries and the region's matches.
    #[inline(always)]
    fn collide_dense(&mut self, g: &DenseGrid, t: f32, c: Rgb, t_maj: Rgb) -> Collision {
        let p = self.ray.at(t);
        let e = &self.entries[0];
        let d = if t < e.t0 || t > e.t1 {
            0.0
        } else {
            g.density_voxel(e.lookup.at(t))
        };
        self.density[0] = d;
        let (sigma_a, sigma_s, st) = if d == 0.0 {
            (Rgb::ZERO, Rgb::ZERO, Rgb::ZERO)
        } else {
            let r = self.look.region(e);
            (r.region.sigma_a * d, r.region.sigma_s * d, e.sigma_t * d)
        };
        Collision {
            t,
            p,
            sigma_a,
            sigma_s,
            sigma_maj: c,
            sigma_maj_tracked: c,
            sigma_n: (c - st).max(Rgb::ZERO),
            t_maj,
            t_maj_tracked: t_maj,
        }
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

#[cfg(test)]
mod tests {
    use glam::Vec3A;

    use super::super::{RegionTrack, Step, Tracker};
    use crate::math::{Bounds3, Ray};
    use crate::sampler::Sampler;
    use crate::volume::{DenseGrid, Density, Instant, Medium, Region};
    use crate::Rgb;

    /// A chromatic dense grid with empty voxels, so collisions see zero,
    /// partial and full densities.
    fn grid() -> Medium {
        let n = 10;
        let data = (0..n * n * n)
            .map(|i| {
                if i % 7 == 0 {
                    0.0
                } else {
                    (i % 13) as f32 / 12.0
                }
            })
            .collect();
        let b = Bounds3::new(Vec3A::splat(-1.0), Vec3A::splat(1.0));
        let mut r = Region::homogeneous(
            b,
            Rgb::new(0.2, 0.4, 0.1),
            Rgb::new(3.0, 2.0, 4.0),
            Rgb::ZERO,
        );
        r.density = Density::Dense(DenseGrid::new([n, n, n], data, "test").unwrap());
        Medium::new(vec![r])
    }

    /// `collide_dense` gives the collisions of the general `collide`, bit
    /// for bit, over many flights through the grid from every hero.
    #[test]
    fn dense_collisions_match_the_general_walk() {
        let m = grid();
        let track = [RegionTrack {
            exact: false,
            grid: true,
            floor: 0.0,
            emits: false,
        }];
        let ray = Ray::new(
            Vec3A::new(-0.3, -1.7, 0.2),
            Vec3A::new(0.2, 1.0, -0.1).normalize(),
        );
        let mut s = Sampler::for_domain(3, 1, 2);
        let mut seen = 0;
        for i in 0..300 {
            let h = i % 3;
            let mk = || Tracker::new(&m, &track, (&ray, Instant::FRAME), 0.0, 4.0, h, true);
            let (mut fast, mut slow) = (mk(), mk());
            assert!(fast.dense.is_some());
            slow.dense = None;
            loop {
                let u = s.next_1d();
                match (fast.next(u), slow.next(u)) {
                    (Step::Collision(a), Step::Collision(b)) => {
                        seen += 1;
                        assert_eq!(format!("{a:?}"), format!("{b:?}"));
                    }
                    (Step::End { t_maj: a, .. }, Step::End { t_maj: b, .. }) => {
                        assert_eq!(a, b);
                        break;
                    }
                    (a, b) => panic!("{a:?} vs {b:?}"),
                }
            }
        }
        assert!(seen > 300, "{seen} collisions");
    }
}
