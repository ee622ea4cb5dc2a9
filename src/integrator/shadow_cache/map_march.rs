//! Building a deep shadow map (`deep_map`): each line marched once from
//! the light side (Simpson between depth samples, clipped at region faces),
//! its empty ends trimmed, then τ's second differences across lines taken
//! at each depth for the lookup's curvature term.

use rayon::prelude::*;

use super::deep_map::{DeepMap, Line, MAX_REGIONS, VALUES};
use super::propagate::{jensen, segment, start_spread, BuildProgress};
use crate::light::Light;
use crate::math::Ray;
use crate::volume::majorant::Dda;
use crate::volume::{Medium, Step};
use crate::Rgb;

/// Where a line's σt is exactly 0, from each grid region's majorant cells
/// along it (`MajorantGrid`'s DDA, queried at increasing depths).
struct Empty<'a> {
    medium: &'a Medium,
    /// Per region: the line in its cell space and its extent's span on it.
    rays: [Option<(Ray, f32, f32)>; MAX_REGIONS],
    dda: [Option<Dda>; MAX_REGIONS],
    /// Per region, the last answer: non-empty from `next` (up to `until`
    /// when that is where the query started).
    next: [f32; MAX_REGIONS],
    until: [f32; MAX_REGIONS],
}

impl<'a> Empty<'a> {
    fn along(medium: &'a Medium, ray: &Ray, len: f32) -> Empty<'a> {
        let mut rays = [None; MAX_REGIONS];
        for (r, out) in medium.regions.iter().zip(&mut rays) {
            *out = r
                .intersect(ray, 0.0, len)
                .map(|(a, b)| (ray.transformed(&r.to_cell), a, b));
        }
        Empty {
            medium,
            rays,
            dda: std::array::from_fn(|_| None),
            next: [f32::NEG_INFINITY; MAX_REGIONS],
            until: [f32::NEG_INFINITY; MAX_REGIONS],
        }
    }

    /// Whether σt is 0 all over [s0, s1] (s0 never below an earlier query's).
    fn on(&mut self, s0: f32, s1: f32) -> bool {
        for (i, r) in self.medium.regions.iter().enumerate() {
            let Some((cr, a, b)) = self.rays[i] else {
                continue;
            };
            if s1 < a || s0 > b {
                continue;
            }
            let t = s0.max(a);
            if t < self.until[i] {
                return false;
            }
            if !(self.next[i] > t && s1 < self.next[i]) {
                let (ne, until) = r.next_nonempty_kept(&cr, &mut self.dda[i], t, b);
                (self.next[i], self.until[i]) = (ne, until);
                if ne <= s1 {
                    return false;
                }
            }
        }
        true
    }
}

impl DeepMap {
    /// Marches every line towards `light` (σt of the whole medium,
    /// Simpson between samples), storing τ less the exact march's Jensen
    /// gap at `step`.
    pub(super) fn fill(
        &mut self,
        medium: &Medium,
        light: &Light,
        step: Step,
        progress: &BuildProgress,
    ) {
        let ch = self.ch;
        let mut plain = vec![0.0f32; self.samples() * ch * 2];
        // Before its first sample a line crosses no occupied cell; only a
        // region without a majorant (a closed form) may lie there.
        let all_grids = medium.regions.iter().all(|r| r.majorant.is_some());
        let one = (medium.regions.len() == 1).then(|| step.in_region(&medium.regions[0]));
        let mut slices: Vec<(usize, &mut [f32])> = Vec::with_capacity(self.used_lines);
        let mut rest: &mut [f32] = &mut plain;
        for (i, l) in self.lines.iter().enumerate() {
            if l.len == 0 {
                continue;
            }
            let (a, b) = std::mem::take(&mut rest).split_at_mut(l.len as usize * ch * 2);
            slices.push((i, a));
            rest = b;
        }
        let (frame, nx, a0, b0, h, dt) = (self.frame, self.nx, self.a0, self.b0, self.h, self.dt);
        let lines = &self.lines;
        slices.par_chunks_mut(64).for_each(|chunk| {
            let mut done = 0u64;
            for (i, out) in chunk.iter_mut() {
                let l = lines[*i];
                let (a, b) = (
                    a0 + (*i as i32 % nx) as f32 * h,
                    b0 + (*i as i32 / nx) as f32 * h,
                );
                let (o, d) = frame.line(a, b);
                let at = |k: f32| o + (l.m0 as f32 + k) * dt * d;
                let mut tau = if all_grids {
                    Rgb::ZERO
                } else {
                    super::propagate::marched(medium, light, at(0.0), step)
                };
                // Where the line crosses a region's face (a hard box's τ
                // has a kink there), from its first sample.
                let ray = Ray::new(at(0.0), d);
                let len = l.len as f32 * dt;
                let mut faces = [f32::INFINITY; 2 * MAX_REGIONS];
                let mut nf = 0;
                for r in &medium.regions {
                    if let Some((s0, s1)) = r.intersect(&ray, 0.0, len) {
                        for s in [s0, s1] {
                            if s > 0.0 && s < len && nf < faces.len() {
                                faces[nf] = s;
                                nf += 1;
                            }
                        }
                    }
                }
                let faces = &faces[..nf];
                let e = 1e-3 * dt;
                let mut zero = all_grids.then(|| Empty::along(medium, &ray, len));
                let mut empty = |s0: f32, s1: f32| zero.as_mut().is_some_and(|z| z.on(s0, s1));
                let mut f = if empty(-e, e) {
                    Rgb::ZERO
                } else {
                    medium.sigma_t(at(0.0))
                };
                for k in 0..l.len as usize {
                    if k > 0 {
                        let (s0, s1) = ((k - 1) as f32 * dt, k as f32 * dt);
                        // Empty majorant cells hold σt = 0: nothing to look up.
                        if empty(s0 - e, s1 + e) {
                            f = Rgb::ZERO;
                            for c in 0..ch {
                                out[(k * ch + c) * 2] = tau[c].max(0.0);
                                out[(k * ch + c) * 2 + 1] = 0.0;
                            }
                            continue;
                        }
                        let f1 = medium.sigma_t(at(k as f32));
                        // A face on a sample counts for both its intervals
                        // (the sample's σt is one side's).
                        if faces.iter().any(|&s| s > s0 - e && s < s1 + e) {
                            // Simpson clipped to each region (`segment`).
                            let seg = Ray::new(at(k as f32 - 1.0), ray.d);
                            tau += segment(medium, &seg, dt, step);
                        } else {
                            let g = medium.sigma_t(at(k as f32 - 0.5));
                            tau += (f + g * 4.0 + f1) * (dt / 6.0);
                        }
                        f = f1;
                    }
                    let spread = match one {
                        Some(hs) => f * hs,
                        None => start_spread(medium, at(k as f32), step),
                    };
                    for c in 0..ch {
                        out[(k * ch + c) * 2] = (tau[c] - jensen(0.5 * spread[c])).max(0.0);
                        out[(k * ch + c) * 2 + 1] = f[c];
                    }
                }
                done += l.len as u64;
            }
            progress.add(done);
        });
        if all_grids {
            plain = self.trim(plain);
        }
        self.clamp = all_grids;
        self.with_differences(&plain, all_grids);
    }

    /// Grids only: each line's samples without its leading run of τ = σt = 0
    /// and its trailing run of σt = 0 at its last τ (what lookups clamp to
    /// there), `plain` compacted to match in place (lines only move down).
    fn trim(&mut self, mut plain: Vec<f32>) -> Vec<f32> {
        let ch = self.ch;
        let mut to = 0usize;
        let mut used = 0;
        for l in self.lines.iter_mut() {
            if l.len == 0 {
                continue;
            }
            let from = l.at as usize * ch * 2;
            let n = l.len as usize;
            let (first, last) = {
                let s = &plain[from..][..n * ch * 2];
                let k_of = |k: usize| &s[k * ch * 2..][..ch * 2];
                let zero = |k: usize| k_of(k).iter().all(|v| *v == 0.0);
                // The last leading sample all zero, and the first of the tail.
                let first = (0..n).take_while(|&k| zero(k)).last().unwrap_or(0);
                let flat = |k: usize| {
                    (0..ch)
                        .all(|c| k_of(k)[c * 2 + 1] == 0.0 && k_of(k)[c * 2] == k_of(n - 1)[c * 2])
                };
                let last = (first..n)
                    .rev()
                    .take_while(|&k| flat(k))
                    .last()
                    .unwrap_or(n - 1);
                (first, last)
            };
            if first + 1 >= n {
                // τ = 0 all along: the texel clamps to 0 as one without a line.
                *l = Line::default();
                continue;
            }
            let at = to / (ch * 2);
            let run = (last + 1 - first) * ch * 2;
            plain.copy_within(from + first * ch * 2..from + first * ch * 2 + run, to);
            to += run;
            *l = Line {
                m0: l.m0 + first as i32,
                len: (last + 1 - first) as u32,
                at: at as u32,
            };
            used += 1;
        }
        plain.truncate(to);
        // Give back the untrimmed tail before the stored values are made.
        plain.shrink_to_fit();
        self.used_lines = used;
        self.total = to / (ch * 2);
        plain
    }

    /// The stored values from (τ, σt) per sample and channel (`plain`):
    /// each τ and its second differences across lines at the same depth,
    /// central where both neighbours hold it, else one-sided, else 0. With
    /// grids only, a line holds τ = 0 before its samples (no occupied cell
    /// there) and its last τ after them, and a texel without a line 0.
    fn with_differences(&mut self, plain: &[f32], all_grids: bool) {
        let (ch, nx, ny) = (self.ch, self.nx, self.ny);
        let lines = &self.lines;
        // A neighbour texel's line (`None` off the grid) and its τ at depth m.
        let line = |i: i32, j: i32| -> Option<Line> {
            (i >= 0 && j >= 0 && i < nx && j < ny).then(|| lines[(j * nx + i) as usize])
        };
        let get = |l: Option<Line>, m: i32, c: usize| -> Option<f32> {
            let l = l?;
            let k = m - l.m0;
            if k >= 0 && k < l.len as i32 {
                Some(plain[((l.at as usize + k as usize) * ch + c) * 2])
            } else if !all_grids {
                None
            } else if l.len == 0 || k < 0 {
                Some(0.0)
            } else {
                Some(plain[((l.at as usize + l.len as usize - 1) * ch + c) * 2])
            }
        };
        // Central where both neighbours hold τ, else one-sided (the far
        // neighbour read only then), else 0; `nb`: lines at −2, −1, 1, 2.
        let second = |nb: &[Option<Line>; 4], b: f32, m: i32, c: usize| -> f32 {
            match (get(nb[1], m, c), get(nb[2], m, c)) {
                (Some(a), Some(d)) => a - 2.0 * b + d,
                (None, Some(d)) => get(nb[3], m, c).map_or(0.0, |e| b - 2.0 * d + e),
                (Some(a), None) => get(nb[0], m, c).map_or(0.0, |z| z - 2.0 * a + b),
                (None, None) => 0.0,
            }
        };
        self.tau = vec![0.0; self.total * ch * VALUES];
        let lines = &self.lines;
        let mut slices: Vec<(usize, &mut [f32])> = Vec::with_capacity(self.used_lines);
        let mut rest: &mut [f32] = &mut self.tau;
        for (n, l) in lines.iter().enumerate() {
            if l.len == 0 {
                continue;
            }
            let (a, b) = std::mem::take(&mut rest).split_at_mut(l.len as usize * ch * VALUES);
            slices.push((n, a));
            rest = b;
        }
        slices.par_iter_mut().for_each(|(n, out)| {
            let l = lines[*n];
            let (i, j) = (*n as i32 % nx, *n as i32 / nx);
            let along_a = [-2, -1, 1, 2].map(|s| line(i + s, j));
            let along_b = [-2, -1, 1, 2].map(|s| line(i, j + s));
            for k in 0..l.len as usize {
                let m = l.m0 + k as i32;
                for c in 0..ch {
                    let o = &mut out[(k * ch + c) * VALUES..][..VALUES];
                    let at = ((l.at as usize + k) * ch + c) * 2;
                    o[0] = plain[at];
                    o[1] = second(&along_a, plain[at], m, c);
                    o[2] = second(&along_b, plain[at], m, c);
                    o[3] = plain[at + 1];
                }
            }
        });
    }
}
