//! Filling a lattice by propagation along a light's rays, the way deep
//! shadow maps and production transmittance volumes are built (Lokovic &
//! Veach 2000; Wrenninge 2012, ch. 10; docs/references.md): per light the
//! points are swept in slabs of their distance towards the light (planes
//! across a distant light's direction, shells around a point or spot
//! light), and a point's τ is the τ of its upstream sample q = p + ℓ·ω
//! (ω towards the light), read by trilinear interpolation from points of
//! earlier slabs, plus the integral over the segment [p, q]. A point costs
//! a few density lookups, not a march: the build is O(points).
//!
//! - *What is propagated* is the integral τ = ∫σt ds, which the exact
//!   shadow ray's Riemann sum with a uniform random offset u estimates
//!   without bias. That sum's spread at its start, h·σt(p)·(½ − u), makes
//!   E[e^(−τ̂)] = e^(−τ)·sinh(x)/x with x = ½h·σt(p) (Euler–Maclaurin with
//!   a random offset): `jensen` adds it per point afterwards, so the cache
//!   keeps tracking the exact estimator's expectation, Jensen gap included.
//! - *The segment* is integrated by composite Simpson over panels no
//!   longer than the exact path's shadow step (its samples' spacing).
//! - *Where no upstream value exists* (the lattice's light-facing border,
//!   q past a stored brick, the light within one hop) the point's τ
//!   marches on exactly from q (`OFFSETS` stratified offsets, the mean of τ̂).
//! - *Deterministic at any thread count*: a point reads only points of
//!   earlier slabs, and a point's slab follows from its position alone.

use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};

use glam::{Affine3A, Vec3A};
use rayon::prelude::*;

use super::lattice::Lattice;
use super::OFFSETS;
use crate::light::Light;
use crate::math::Ray;
use crate::volume::{Medium, Step};
use crate::Rgb;

/// The hop ℓ to the upstream sample, in sub-cell diagonals D. The corners
/// of q's sub-cell lie within D of q and a slab is D / 2 thick, so with
/// ℓ > 1.5 D they all lie in earlier slabs than p.
const HOP_DIAGONALS: f32 = 1.5 * 1.001;

/// The build's time per point over its lookups' time: measured on the
/// production asset of benches/README.md#the-cache-built-by-propagation (k = 12: 1.2 µs
/// per point, 5 lookups, against 1.9 µs per exact shadow ray of 22.7).
const OVERHEAD: f64 = 2.7;

/// The build's progress: lattice points done, and a callback told of them.
pub struct BuildProgress<'a> {
    pub done: AtomicU64,
    pub total: AtomicU64,
    pub report: &'a (dyn Fn(u64, u64) + Sync),
}

impl<'a> BuildProgress<'a> {
    pub fn new(report: &'a (dyn Fn(u64, u64) + Sync)) -> Self {
        BuildProgress {
            done: AtomicU64::new(0),
            total: AtomicU64::new(0),
            report,
        }
    }

    pub(super) fn add(&self, n: u64) {
        let d = self.done.fetch_add(n, Ordering::Relaxed) + n;
        (self.report)(d, self.total.load(Ordering::Relaxed).max(d));
    }
}

/// The hop, the slab width and the Simpson panels per hop of a lattice of
/// region `region` at `k` points per cell edge.
struct Hops {
    hop: f32,
    slab_w: f32,
    panels: usize,
}

impl Hops {
    fn new(medium: &Medium, region: usize, to_cell: &Affine3A, k: i32, step: Step) -> Hops {
        // The longest world diagonal of a sub-cell.
        let m = to_cell.inverse().matrix3;
        let diag = [1.0f32, -1.0]
            .iter()
            .flat_map(|&y| [1.0f32, -1.0].map(|z| m.x_axis + y * m.y_axis + z * m.z_axis))
            .map(|d| d.length())
            .fold(0.0, f32::max)
            / k as f32;
        let hop = HOP_DIAGONALS * diag;
        // Panels no longer than the shadow step in the lattice's region.
        let h = step.in_region(&medium.regions[region]);
        Hops {
            hop,
            slab_w: 0.5 * diag,
            panels: (hop / h).ceil().max(1.0) as usize,
        }
    }
}

/// The work per point of `tau_points` at `k`, in density lookups, of a
/// lattice with world → cell map `to_cell`: the budget's build cost.
pub(super) fn lookups_per_point(
    medium: &Medium,
    region: usize,
    to_cell: &Affine3A,
    k: i32,
    step: Step,
) -> f64 {
    let h = Hops::new(medium, region, to_cell, k, step);
    // Simpson's 2·panels + 1 samples, the start's σt and the interpolation,
    // times what the rest costs besides (the border's exact marches, the
    // index arithmetic, the sort, the second differences).
    (2 * h.panels + 3) as f64 * medium.regions.len() as f64 * OVERHEAD
}

/// −ln(sinh x / x): the Jensen gap of a Riemann sum whose first sample
/// carries h·σt·(½ − u) too much (see the module doc).
pub(super) fn jensen(x: f32) -> f32 {
    let x = x as f64;
    let g = if x < 0.5 {
        // Its Maclaurin series (the x²ⁿ term 2²ⁿ·B₂ₙ / (2n·(2n)!), B the
        // Bernoulli numbers) to x¹⁰: below 5e-11 off here, where libm's
        // sinh and ln cost the map's build a tenth of its time.
        let y = x * x;
        y * (1.0 / 6.0
            + y * (-1.0 / 180.0 + y * (1.0 / 2835.0 + y * (-1.0 / 37800.0 + y / 467775.0))))
    } else if x < 20.0 {
        (x.sinh() / x).ln()
    } else {
        x - std::f64::consts::LN_2 - x.ln()
    };
    g as f32
}

/// The mean τ̂ of the exact shadow ray from `p` to `light` over `OFFSETS`
/// stratified offsets: an unbiased estimate of the integral.
pub(super) fn marched(medium: &Medium, light: &Light, p: Vec3A, step: Step) -> Rgb {
    let ls = light.sample_li(p);
    let ray = Ray::new(p, ls.wi);
    let mut tau = Rgb::ZERO;
    for j in 0..OFFSETS {
        let u = (j as f32 + 0.5) / OFFSETS as f32;
        tau += medium.tau(&ray, 0.0, ls.dist, step, u);
    }
    tau / OFFSETS as f32
}

/// Per point of `lat` (brick-major, `ch` channels each), the integral τ
/// towards `light`, propagated. `step` is the shadow step.
pub(super) fn tau_points(
    lat: &Lattice,
    medium: &Medium,
    region: usize,
    light: &Light,
    step: Step,
    ch: usize,
    progress: &BuildProgress,
) -> Vec<f32> {
    let k = lat.k;
    let pts = lat.point_set();
    let n = pts.len();
    let inv_k = 1.0 / k as f32;
    let Hops { hop, slab_w, .. } = Hops::new(medium, region, &lat.to_cell, k, step);
    let key = |p: Vec3A| match *light {
        Light::Distant { direction, .. } => direction.dot(p),
        Light::Point { position, .. } | Light::Spot { position, .. } => (position - p).length(),
        _ => 0.0,
    };
    let keys: Vec<f32> = (0..n).into_par_iter().map(|i| key(pts.world(i))).collect();
    let k0 = keys.iter().copied().fold(f32::INFINITY, f32::min);
    let slab: Vec<u32> = keys
        .par_iter()
        .map(|&v| ((v - k0) / slab_w).max(0.0) as u32)
        .collect();
    drop(keys);
    // Points by slab (a counting sort: stable, so the order is fixed).
    let slabs = slab.iter().copied().max().map_or(0, |s| s as usize + 1);
    let mut start = vec![0usize; slabs + 1];
    for &s in &slab {
        start[s as usize + 1] += 1;
    }
    for s in 0..slabs {
        start[s + 1] += start[s];
    }
    let mut order = vec![0u32; n];
    let mut fill = start.clone();
    for (i, &s) in slab.iter().enumerate() {
        order[fill[s as usize]] = i as u32;
        fill[s as usize] += 1;
    }
    drop(fill);
    let tau: Vec<AtomicU32> = (0..n * ch).map(|_| AtomicU32::new(0)).collect();
    let read = |i: usize| -> Rgb {
        let t = |c: usize| f32::from_bits(tau[i * ch + c].load(Ordering::Relaxed));
        if ch == 1 {
            Rgb::splat(t(0))
        } else {
            Rgb::new(t(0), t(1), t(2))
        }
    };
    // τ at world point q by trilinear interpolation over points of slabs
    // before `before` inside the region's extent (τ has a kink at a hard
    // face, which interpolation across it would round off), or None.
    // With the curvature term of the lookups (the module doc of
    // `shadow_cache`), one-sided towards the light (`wi`, the direction
    // there): plain trilinear rounds τ's curvature off at every hop, and
    // the hops' errors add up along the ray.
    let upstream = |q: Vec3A, wi: Vec3A, before: u32| -> Option<Rgb> {
        let f = lat.to_cell.transform_point3a(q) * k as f32;
        let (fl, g) = crate::math::floor_i(f);
        let ext = &lat.ext;
        if !(ext.inside(fl * inv_k) && ext.inside((fl + Vec3A::ONE) * inv_k)) {
            return None;
        }
        let w = f - fl;
        let mut out = Rgb::ZERO;
        for d in 0..8 {
            let c = [g[0] + (d & 1), g[1] + ((d >> 1) & 1), g[2] + (d >> 2)];
            let i = lat.point(c)?;
            if slab[i] >= before {
                return None;
            }
            let wx = if d & 1 == 1 { w.x } else { 1.0 - w.x };
            let wy = if d & 2 == 2 { w.y } else { 1.0 - w.y };
            let wz = if d & 4 == 4 { w.z } else { 1.0 - w.z };
            out += read(i) * (wx * wy * wz);
        }
        // Second differences at the cell's corner nearest the light.
        let dir = lat.to_cell.matrix3 * wi;
        let s = [dir.x, dir.y, dir.z].map(|v| if v >= 0.0 { 1 } else { -1 });
        let c0 = [0, 1, 2].map(|a| g[a] + (s[a] > 0) as i32);
        let at = |a: usize, n: i32| -> Option<Rgb> {
            let mut c = c0;
            c[a] += n * s[a];
            let i = lat.point(c)?;
            (slab[i] < before).then(|| read(i))
        };
        let t0 = at(0, 0)?;
        let curv = w * (Vec3A::ONE - w);
        for a in 0..3 {
            if let (Some(t1), Some(t2)) = (at(a, 1), at(a, 2)) {
                out -= (t0 - 2.0 * t1 + t2) * (0.5 * curv[a]);
            }
        }
        Some(out.max(Rgb::ZERO))
    };
    for s in 0..slabs {
        let ids = &order[start[s]..start[s + 1]];
        ids.par_iter().for_each(|&i| {
            let i = i as usize;
            let p = pts.world(i);
            let ls = light.sample_li(p);
            let t = if ls.dist <= hop {
                marched(medium, light, p, step)
            } else {
                let q = p + ls.wi * hop;
                let up =
                    upstream(q, ls.wi, s as u32).unwrap_or_else(|| marched(medium, light, q, step));
                up + segment(medium, &Ray::new(p, ls.wi), hop, step)
            };
            for c in 0..ch {
                tau[i * ch + c].store(t[c].to_bits(), Ordering::Relaxed);
            }
        });
        progress.add(ids.len() as u64);
    }
    (0..n * ch)
        .into_par_iter()
        .map(|i| f32::from_bits(tau[i].load(Ordering::Relaxed)))
        .collect()
}

/// `tau` (per point of `lat`, `ch` channels) with the exact estimator's
/// Jensen gap at each point taken off (module doc).
pub(super) fn with_jensen(
    lat: &Lattice,
    medium: &Medium,
    step: Step,
    ch: usize,
    mut tau: Vec<f32>,
) -> Vec<f32> {
    let pts = lat.point_set();
    tau.par_chunks_mut(ch).enumerate().for_each(|(i, t)| {
        let x = 0.5 * start_spread(medium, pts.world(i), step);
        for (c, t) in t.iter_mut().enumerate() {
            *t = (*t - jensen(x[c])).max(0.0);
        }
    });
    tau
}

/// ∫σt over `[0, len]` of `ray`: per region, composite Simpson over the
/// part inside its extent (the exact march's range: no panel straddles a
/// region's face) with panels no longer than its shadow step.
pub(super) fn segment(medium: &Medium, ray: &Ray, len: f32, step: Step) -> Rgb {
    let mut tau = Rgb::ZERO;
    for r in &medium.regions {
        let Some((a, b)) = r.intersect(ray, 0.0, len) else {
            continue;
        };
        let panels = ((b - a) / step.in_region(r)).ceil().max(1.0);
        let dl = (b - a) / panels;
        let at = |t: f32| r.sigma_t_at(ray.at(t));
        let mut sum = at(a) + at(b);
        for j in 0..panels as usize {
            let t = a + j as f32 * dl;
            sum += at(t + 0.5 * dl) * 4.0;
            if j > 0 {
                sum += at(t) * 2.0;
            }
        }
        tau += sum * (dl / 6.0);
    }
    tau
}

/// Σ over the regions holding `p` of h·σt(p), h their shadow step: the
/// spread of the exact march's first sample per unit of (½ − u).
pub(super) fn start_spread(medium: &Medium, p: Vec3A, step: Step) -> Rgb {
    let mut s = Rgb::ZERO;
    for r in &medium.regions {
        if r.region.extent.inside(r.to_volume.transform_point3a(p)) {
            s += r.sigma_t_at(p) * step.in_region(r);
        }
    }
    s
}
