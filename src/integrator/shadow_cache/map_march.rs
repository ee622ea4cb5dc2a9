//! Building a deep shadow map (`deep_map`): each line marched once from
//! the light side (Simpson between depth samples, clipped at region faces),
//! its empty ends trimmed, then τ's second differences across lines taken
//! at each depth for the lookup's curvature term.

use rayon::prelude::*;

use super::deep_map::{DeepMap, Line, MAX_REGIONS, VALUES};
use super::propagate::{jensen, segment, start_spread, BuildProgress};
use crate::light::Light;
use crate::math::Ray;
use crate::volume::{Medium, Step};
use crate::Rgb;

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
                let at = |k: f32| frame.point(a, b, (l.m0 as f32 + k) * dt);
                let mut tau = if all_grids {
                    Rgb::ZERO
                } else {
                    super::propagate::marched(medium, light, at(0.0), step)
                };
                // Where the line crosses a region's face (a hard box's τ
                // has a kink there), from its first sample.
                let ray = Ray::new(at(0.0), frame.dir(a, b));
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
                let mut f = medium.sigma_t(at(0.0));
                for k in 0..l.len as usize {
                    if k > 0 {
                        let f1 = medium.sigma_t(at(k as f32));
                        let (s0, s1) = ((k - 1) as f32 * dt, k as f32 * dt);
                        // A face on a sample counts for both its intervals
                        // (the sample's σt is one side's).
                        let e = 1e-3 * dt;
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
    /// there), `plain` compacted to match.
    fn trim(&mut self, plain: Vec<f32>) -> Vec<f32> {
        let ch = self.ch;
        let mut out = Vec::with_capacity(plain.len());
        let mut used = 0;
        for l in self.lines.iter_mut() {
            if l.len == 0 {
                continue;
            }
            let s = &plain[l.at as usize * ch * 2..][..l.len as usize * ch * 2];
            let k_of = |k: usize| &s[k * ch * 2..][..ch * 2];
            let zero = |k: usize| k_of(k).iter().all(|v| *v == 0.0);
            let n = l.len as usize;
            // The last leading sample all zero, and the first of the tail.
            let first = (0..n).take_while(|&k| zero(k)).last().unwrap_or(0);
            let flat = |k: usize| {
                (0..ch).all(|c| k_of(k)[c * 2 + 1] == 0.0 && k_of(k)[c * 2] == k_of(n - 1)[c * 2])
            };
            let last = (first..n)
                .rev()
                .take_while(|&k| flat(k))
                .last()
                .unwrap_or(n - 1);
            if first + 1 >= n {
                // τ = 0 all along: the texel clamps to 0 as one without a line.
                *l = Line::default();
                continue;
            }
            let at = out.len() / (ch * 2);
            out.extend_from_slice(&s[first * ch * 2..(last + 1) * ch * 2]);
            *l = Line {
                m0: l.m0 + first as i32,
                len: (last + 1 - first) as u32,
                at: at as u32,
            };
            used += 1;
        }
        self.used_lines = used;
        self.total = out.len() / (ch * 2);
        out
    }

    /// The stored values from (τ, σt) per sample and channel (`plain`):
    /// each τ and its second differences across lines at the same depth,
    /// central where both neighbours hold it, else one-sided, else 0. With
    /// grids only, a line holds τ = 0 before its samples (no occupied cell
    /// there) and its last τ after them, and a texel without a line 0.
    fn with_differences(&mut self, plain: &[f32], all_grids: bool) {
        let (ch, nx, ny) = (self.ch, self.nx, self.ny);
        let lines = &self.lines;
        let get = |i: i32, j: i32, m: i32, c: usize| -> Option<f32> {
            if i < 0 || j < 0 || i >= nx || j >= ny {
                return None;
            }
            let l = lines[(j * nx + i) as usize];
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
        let second = |i: i32, j: i32, m: i32, c: usize, (di, dj): (i32, i32)| -> f32 {
            let at = |s: i32| get(i + s * di, j + s * dj, m, c);
            match (at(-1), at(0), at(1), at(2), at(-2)) {
                (Some(a), Some(b), Some(d), _, _) => a - 2.0 * b + d,
                (None, Some(b), Some(d), Some(e), _) => b - 2.0 * d + e,
                (Some(a), Some(b), None, _, Some(z)) => z - 2.0 * a + b,
                _ => 0.0,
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
            for k in 0..l.len as usize {
                let m = l.m0 + k as i32;
                for c in 0..ch {
                    let o = &mut out[(k * ch + c) * VALUES..][..VALUES];
                    let at = ((l.at as usize + k) * ch + c) * 2;
                    o[0] = plain[at];
                    o[1] = second(i, j, m, c, (1, 0));
                    o[2] = second(i, j, m, c, (0, 1));
                    o[3] = plain[at + 1];
                }
            }
        });
    }
}
