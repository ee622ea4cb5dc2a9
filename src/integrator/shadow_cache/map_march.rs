//! Filling a deep shadow map (`deep_map`), one chunk of a line at a time:
//! its march from the light side (Simpson between depth samples, clipped
//! at region faces), continuing the chunk before it, then τ's second
//! differences across lines at each of its depths for the lookup's
//! curvature term (from the neighbour lines' marches there).

use std::sync::atomic::Ordering;

use super::deep_map::{val, DeepMap, Line, Source, CHUNK, MAX_REGIONS, VALUES};
use super::propagate::{jensen, segment, start_spread};
use crate::math::Ray;
use crate::volume::majorant::Dda;
use crate::volume::sparse::{in_guard, Accessor};
use crate::volume::{Density, Medium, PreparedRegion};
use crate::Rgb;

/// σt along one line: a lone sparse region's through an `Accessor` (a
/// line's lookups stay in a few bricks a while; inside a box within ±1e9,
/// as every grid's is, without the lookup's guard), any other medium's by
/// `Medium::sigma_t`. The same values either way.
struct SigmaT<'a> {
    medium: &'a Medium,
    lone: Option<(&'a PreparedRegion, Accessor<'a>)>,
}

impl<'a> SigmaT<'a> {
    fn of(medium: &'a Medium) -> SigmaT<'a> {
        let lone = match medium.regions.as_slice() {
            [r] => match &r.region.density {
                Density::Sparse(g) if within(&r.lookup_extent) => Some((r, g.accessor())),
                _ => None,
            },
            _ => None,
        };
        SigmaT { medium, lone }
    }

    /// σt at the world point `p`.
    #[inline(always)]
    fn at(&mut self, p: glam::Vec3A) -> Rgb {
        match &mut self.lone {
            // `PreparedRegion::sigma_t_at` of a sparse density.
            Some((r, acc)) => {
                let q = r.to_lookup.transform_point3a(p);
                let d = if r.lookup_extent.inside(q) {
                    acc.sample_within(q)
                } else {
                    0.0
                };
                r.sigma_t * d
            }
            None => self.medium.sigma_t(p),
        }
    }
}

/// Whether every point of `b` passes `SparseGrid::sample_index`'s guard.
fn within(b: &crate::math::Bounds3) -> bool {
    in_guard(b.min) && in_guard(b.max)
}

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
    /// Marches from `src` from now on, lazily (`deep_map` module doc): the
    /// source's medium shares the world's voxels, so keeping it is cheap.
    pub(super) fn attach(&mut self, src: Source) {
        self.clamp = src.medium.regions.iter().all(|r| r.majorant.is_some());
        self.src = Some(src);
    }

    /// Every chunk filled now, in parallel.
    #[cfg(test)]
    pub(super) fn fill_whole(&self) {
        use rayon::prelude::*;
        let used: Vec<usize> = (0..self.lines.len())
            .filter(|&n| self.lines[n].l.len > 0)
            .collect();
        used.par_chunks(64).for_each(|ns| {
            for &n in ns {
                let l = self.lines[n].l;
                for q in 0..l.chunks() {
                    self.ready(n, l, q);
                }
            }
        });
    }

    fn source(&self) -> &Source {
        self.src
            .as_ref()
            .expect("a map keeps its source until filled")
    }

    /// Marches chunk `q` of texel `n`'s line `l` on first use.
    #[inline]
    pub(super) fn chunk(&self, n: usize, l: Line, q: usize) {
        self.chunks[l.c0 as usize + q].marched.get_or_init(|| {
            let from = (q > 0).then(|| {
                self.chunk(n, l, q - 1);
                self.end(l.c0 as usize + q - 1)
            });
            self.march(n, l, q, from)
        });
    }

    /// `chunk` with its second differences written (on first use).
    #[inline]
    pub(super) fn ready(&self, n: usize, l: Line, q: usize) {
        (self.chunks[l.c0 as usize + q].diffs).get_or_init(|| {
            self.differences(n, l, q);
            if q < 64 {
                // After the values: a lookup that sees the bit sees them.
                self.lines[n].ready.fetch_or(1 << q, Ordering::Release);
            }
        });
    }

    /// (τ, σt) of channel `c` at sample `k` of texel `n`'s line `l`.
    #[inline]
    pub(super) fn plain(&self, n: usize, l: Line, k: usize, c: usize) -> (f32, f32) {
        self.chunk(n, l, k / CHUNK);
        let i = ((l.at as usize + k) * self.ch + c) * VALUES;
        (val(&self.values, i), val(&self.values, i + 1))
    }

    /// The march's state after chunk `i`'s last sample.
    fn end(&self, i: usize) -> (Rgb, Rgb) {
        let (v, ch) = (&self.ends, self.ch);
        let e = i * 2 * ch;
        let rgb = |i: usize| match ch {
            1 => Rgb::splat(val(v, i)),
            _ => Rgb::new(val(v, i), val(v, i + 1), val(v, i + 2)),
        };
        (rgb(e), rgb(e + ch))
    }

    /// Chunk `q` of texel `n`'s line `l` (σt of the whole medium, Simpson
    /// between samples), continuing the march's state `from` the chunk
    /// before it: τ less the exact march's Jensen gap at the shadow step.
    fn march(&self, n: usize, l: Line, q: usize, from: Option<(Rgb, Rgb)>) {
        // One instance per channel count: fixed-size stores per sample.
        if self.ch == 1 {
            self.march_in::<1>(n, l, q, from)
        } else {
            self.march_in::<3>(n, l, q, from)
        }
    }

    /// `march` with `CH` (the map's `ch`) channels.
    #[inline(always)]
    fn march_in<const CH: usize>(&self, n: usize, l: Line, q: usize, from: Option<(Rgb, Rgb)>) {
        let Source {
            medium,
            light,
            step,
        } = self.source();
        let (medium, step) = (&**medium, *step);
        let (ch, dt) = (CH, self.dt);
        // Before its first sample a line crosses no occupied cell; only a
        // region without a majorant (a closed form) may lie there.
        let all_grids = self.clamp;
        let one = (medium.regions.len() == 1).then(|| step.in_region(&medium.regions[0]));
        let (a, b) = (
            self.a0 + (n as i32 % self.nx) as f32 * self.h,
            self.b0 + (n as i32 / self.nx) as f32 * self.h,
        );
        let (o, d) = self.frame.line(a, b);
        let at = |k: f32| o + (l.m0 as f32 + k) * dt * d;
        let (k0, k1) = l.span(q);
        // Where the line crosses a region's face (a hard box's τ has a
        // kink there), from its first sample.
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
        let mut sigma_t = SigmaT::of(medium);
        let mut empty = |s0: f32, s1: f32| zero.as_mut().is_some_and(|z| z.on(s0, s1));
        let (mut tau, mut f) = match from {
            Some(state) => state,
            None => (
                if all_grids {
                    Rgb::ZERO
                } else {
                    super::propagate::marched(medium, light, at(0.0), step)
                },
                if empty(-e, e) {
                    Rgb::ZERO
                } else {
                    sigma_t.at(at(0.0))
                },
            ),
        };
        let put = |k: usize, c: usize, x: usize, v: f32| {
            let i = ((l.at as usize + k) * ch + c) * VALUES + x;
            self.values[i].store(v.to_bits(), Ordering::Relaxed);
        };
        for k in k0..=k1 {
            if k > 0 {
                let (s0, s1) = ((k - 1) as f32 * dt, k as f32 * dt);
                // Empty majorant cells hold σt = 0: nothing to look up.
                if empty(s0 - e, s1 + e) {
                    f = Rgb::ZERO;
                    for c in 0..ch {
                        put(k, c, 0, tau[c].max(0.0));
                        put(k, c, 1, 0.0);
                    }
                    continue;
                }
                // A face on a sample counts for both its intervals (the
                // sample's σt is one side's).
                let f1 = if faces.iter().any(|&s| s > s0 - e && s < s1 + e) {
                    // Simpson clipped to each region (`segment`).
                    let seg = Ray::new(at(k as f32 - 1.0), ray.d);
                    tau += segment(medium, &seg, dt, step);
                    sigma_t.at(at(k as f32))
                } else {
                    // The midpoint first: lookups in depth order.
                    let g = sigma_t.at(at(k as f32 - 0.5));
                    let f1 = sigma_t.at(at(k as f32));
                    tau += (f + g * 4.0 + f1) * (dt / 6.0);
                    f1
                };
                f = f1;
            }
            let spread = match one {
                Some(hs) => f * hs,
                None => start_spread(medium, at(k as f32), step),
            };
            for c in 0..ch {
                put(k, c, 0, (tau[c] - jensen(0.5 * spread[c])).max(0.0));
                put(k, c, 1, f[c]);
            }
        }
        let e = (l.c0 as usize + q) * 2 * ch;
        for c in 0..ch {
            self.ends[e + c].store(tau[c].to_bits(), Ordering::Relaxed);
            self.ends[e + ch + c].store(f[c].to_bits(), Ordering::Relaxed);
        }
    }

    /// Writes chunk `q`'s second differences across lines at each of its
    /// depths: central where both neighbours hold τ, else one-sided, else
    /// 0. With grids only, a line holds τ = 0 before its samples (no
    /// occupied cell there) and its last τ after them, and a texel without
    /// a line 0.
    fn differences(&self, n: usize, l: Line, q: usize) {
        let (ch, nx, ny) = (self.ch, self.nx, self.ny);
        // A neighbour texel's line (`None` off the grid).
        let line = |i: i32, j: i32| -> Option<Near> {
            let at = (j * nx + i) as usize;
            (i >= 0 && j >= 0 && i < nx && j < ny).then(|| Near {
                map: self,
                at,
                l: self.lines[at].l,
                q: usize::MAX,
            })
        };
        // Its τ at depth m.
        let get = |nl: &mut Option<Near<'_>>, m: i32, c: usize| nl.as_mut()?.depth(m, c);
        // Central where both neighbours hold τ, else one-sided (the far
        // neighbour read only then), else 0; `nb`: lines at −2, −1, 1, 2.
        let second = |nb: &mut [Option<Near<'_>>; 4], b: f32, m: i32, c: usize| -> f32 {
            match (get(&mut nb[1], m, c), get(&mut nb[2], m, c)) {
                (Some(a), Some(d)) => a - 2.0 * b + d,
                (None, Some(d)) => get(&mut nb[3], m, c).map_or(0.0, |e| b - 2.0 * d + e),
                (Some(a), None) => get(&mut nb[0], m, c).map_or(0.0, |z| z - 2.0 * a + b),
                (None, None) => 0.0,
            }
        };
        let (i, j) = (n as i32 % nx, n as i32 / nx);
        let mut along_a = [-2, -1, 1, 2].map(|s| line(i + s, j));
        let mut along_b = [-2, -1, 1, 2].map(|s| line(i, j + s));
        self.chunk(n, l, q);
        let own = &self.values;
        let (k0, k1) = l.span(q);
        // The near neighbours' chunks over these depths, marched now (the
        // far ones are read only past a near one's end).
        let (d0, d1) = (l.m0 + k0 as i32, l.m0 + k1 as i32);
        for near in [1, 2].into_iter().flat_map(|x| [x, x + 4]) {
            let nb = if near < 4 {
                &mut along_a[near]
            } else {
                &mut along_b[near - 4]
            };
            if let Some(nb) = nb {
                nb.prepare(d0, d1);
            }
        }
        // Most chunks: the four near lines hold samples at all these depths
        // (now marched), so each difference is central, read straight.
        let from = |nb: &Option<Near<'_>>| {
            let n = nb.as_ref()?;
            let len = n.l.len as i32;
            (d0 >= n.l.m0 && d1 < n.l.m0 + len).then(|| n.l.at as usize + (d0 - n.l.m0) as usize)
        };
        let near = [&along_a[1], &along_a[2], &along_b[1], &along_b[2]].map(from);
        if let [Some(a1), Some(a2), Some(b1), Some(b2)] = near {
            let s = l.at as usize + k0;
            for c in 0..ch {
                let v = |s: usize, i: usize| val(own, ((s + i) * ch + c) * VALUES);
                for i in 0..=k1 - k0 {
                    let at = ((s + i) * ch + c) * VALUES;
                    let b = val(own, at);
                    let da = v(a1, i) - 2.0 * b + v(a2, i);
                    let db = v(b1, i) - 2.0 * b + v(b2, i);
                    own[at + 2].store(da.to_bits(), Ordering::Relaxed);
                    own[at + 3].store(db.to_bits(), Ordering::Relaxed);
                }
            }
            return;
        }
        for k in k0..=k1 {
            let m = l.m0 + k as i32;
            for c in 0..ch {
                let at = ((l.at as usize + k) * ch + c) * VALUES;
                let b = val(own, at);
                let da = second(&mut along_a, b, m, c);
                let db = second(&mut along_b, b, m, c);
                own[at + 2].store(da.to_bits(), Ordering::Relaxed);
                own[at + 3].store(db.to_bits(), Ordering::Relaxed);
            }
        }
    }
}

/// A neighbour line read along depth in `differences`, its last chunk
/// marched kept.
struct Near<'a> {
    map: &'a DeepMap,
    at: usize,
    l: Line,
    q: usize,
}

impl Near<'_> {
    /// Marches its chunks over depths `d0..=d1` (and its last, where they
    /// pass its end with grids only): `tau` there needs no test.
    fn prepare(&mut self, d0: i32, d1: i32) {
        let l = self.l;
        let (k0, k1) = ((d0 - l.m0).max(0), (d1 - l.m0).min(l.len as i32 - 1));
        if k0 <= k1 {
            for q in k0 as usize / CHUNK..=k1 as usize / CHUNK {
                self.map.chunk(self.at, l, q);
            }
        }
        if self.map.clamp && l.len > 0 && d1 - l.m0 >= l.len as i32 {
            self.map.chunk(self.at, l, l.chunks() - 1);
        }
        self.q = usize::MAX - 1;
    }

    /// τ of channel `c` at its sample `k`.
    #[inline(always)]
    fn tau(&mut self, k: usize, c: usize) -> f32 {
        let q = k / CHUNK;
        if q != self.q && self.q != usize::MAX - 1 {
            self.map.chunk(self.at, self.l, q);
            self.q = q;
        }
        let m = self.map;
        val(&m.values, ((self.l.at as usize + k) * m.ch + c) * VALUES)
    }

    /// τ of channel `c` at depth `m`: past its samples 0 before and its
    /// last after with grids only (`None` otherwise).
    #[inline(always)]
    fn depth(&mut self, m: i32, c: usize) -> Option<f32> {
        let k = m - self.l.m0;
        if k >= 0 && k < self.l.len as i32 {
            Some(self.tau(k as usize, c))
        } else if !self.map.clamp {
            None
        } else if self.l.len == 0 || k < 0 {
            Some(0.0)
        } else {
            Some(self.tau(self.l.len as usize - 1, c))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::volume::SparseGrid;
    use glam::{Affine3A, Vec3, Vec3A};

    /// A lone sparse region's σt through the accessor is `Medium::sigma_t`
    /// bit for bit, along lines in and out of the grid at half a voxel.
    #[test]
    fn lone_sparse_sigma_t_is_the_medium_s() {
        let n = 24;
        let mut r = crate::integrator::test_blob(n, 0.8, 0.05, Rgb::ONE, Rgb::new(1.0, 2.0, 3.0));
        let Density::Dense(d) = &r.density else {
            unreachable!("test_blob is dense")
        };
        let xf = Affine3A::from_scale_rotation_translation(
            Vec3::splat(2.0 / n as f32),
            glam::Quat::IDENTITY,
            Vec3::splat(-1.0 + 1.0 / n as f32),
        );
        let g = SparseGrid::from_dense([n; 3], &d.data, [0; 3], xf).unwrap();
        r.density = Density::Sparse(g);
        let medium = Medium::new(vec![r]);
        let mut s = crate::sampler::Sampler::for_domain(5, 1, 2);
        let (mut nonzero, h) = (0, 1.0 / n as f32);
        for _ in 0..200 {
            let mut unit = || Vec3A::new(s.next_1d(), s.next_1d(), s.next_1d()) * 2.0 - Vec3A::ONE;
            let (o, d) = (unit() * 1.2, unit().normalize_or_zero());
            let mut sigma_t = SigmaT::of(&medium);
            assert!(sigma_t.lone.is_some());
            for k in 0..120 {
                let p = o + d * (k as f32 * h);
                let (want, got) = (medium.sigma_t(p), sigma_t.at(p));
                assert_eq!(
                    want.to_array().map(f32::to_bits),
                    got.to_array().map(f32::to_bits),
                    "{p}"
                );
                nonzero += (want.x > 0.0) as usize;
            }
        }
        assert!(nonzero > 1000, "{nonzero}");
    }
}
