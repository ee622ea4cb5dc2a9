//! A per-light transmittance cache for single scattering: the volume's
//! transmittance from the points of a lattice to each delta light, marched
//! once at prepare time (in parallel) and read back by interpolation, so a
//! march step's shadow ray costs a lookup instead of a march: single
//! scattering in a dense medium goes from O(steps²) to O(steps) per camera
//! ray. It is a deep shadow map (Lokovic & Veach 2000) kept in world space,
//! as production volume renderers' light caches are (Wrenninge 2012,
//! "Production Volume Rendering", ch. 10).
//!
//! - *Lattice.* Each grid region's majorant cells are split into k³
//!   sub-cells; a lattice point belongs to the cell holding its lower
//!   corner, and only cells that touch an occupied cell hold points, so
//!   memory follows the occupied cells, never the box. Points of other
//!   regions, of empty cells (σs = 0 there: never queried) or outside every
//!   lattice fall back to the exact shadow ray.
//! - *What is stored.* τ_eff = −ln(¼ Σⱼ e^(−τ̂(uⱼ))) over four stratified
//!   march offsets uⱼ = (j + ½)/4 at the shadow step: the expectation of the
//!   exact shadow ray's e^(−τ̂) (random offset), so the cache tracks exact
//!   shadows including their Jensen gap, not a different estimator. τ is
//!   interpolated rather than e^(−τ): it is an integral of the density,
//!   smoother than its exponential.
//! - *Interpolation.* Trilinear, plus a curvature term: with Dₐ the lattice
//!   second difference of τ along axis a, τ(p) ≈ trilinear(τ) −
//!   ½ Σₐ wₐ(1 − wₐ)·trilinear(Dₐ), exact for quadratics. Plain trilinear
//!   under-estimates τ wherever the shadow ray crosses a concave core
//!   (Σₐ ∂²τ/∂a² = ∫ Δρ ds < 0), which brightens dense media systematically.
//! - *Resolution rule* (README, "Shadow cache"): per region, the coarsest of
//!   k = 2, 4, 8, 12, 16 points per majorant-cell edge (4, 2, 1, ⅔, ½
//!   voxels at the finest majorant) whose error, probed against exact shadow rays at
//!   random points of the medium, stays under `TOLERANCE`, starting from
//!   the finest lattice within `CHEAP_POINTS` (a small grid's lattice costs
//!   little to build, so it is made fine: the camera march's noise is low).
//!
//! Only the volume part is cached: the caller still tests surfaces between
//! the point and the light exactly.

use glam::{Affine3A, Vec3A, Vec4};
use rayon::prelude::*;

use crate::light::Light;
use crate::math::{exp3, luminance, Ray};
use crate::sampler::mix64;
use crate::volume::{Medium, PreparedRegion};
use crate::Rgb;

/// The probed error a lattice may have: the σs-weighted RMS of
/// (cached − exact) transmittance over the σs-weighted mean transmittance.
/// With `CHEAP_POINTS`, 0.15 % keeps the image bias at most about a third
/// of the 16-spp noise on smoke64 and on the 300³ cloud (README, "Shadow
/// cache").
pub const TOLERANCE: f32 = 0.0015;
/// Lattice points per light the level search starts within: the finest
/// level at most this size is tried first (2¹⁹ points, about 1.5 s of one
/// core to build; smoke64's 64³ grid gets k = 12, the 300³ cloud k = 2).
const CHEAP_POINTS: usize = 1 << 19;
/// Points per majorant-cell edge tried, coarsest first.
const LEVELS: [i32; 5] = [2, 4, 8, 12, 16];
/// March offsets averaged per lattice point.
const OFFSETS: usize = 4;
/// Probe points per region and level, and offsets per probe.
const PROBES: usize = 1024;
const PROBE_OFFSETS: usize = 16;
/// Lattice points per region and light at most (16 bytes per point and
/// channel); a finer level that would exceed it is not tried.
const MAX_POINTS: usize = 1 << 23;
const NONE: u32 = u32::MAX;

/// One region's lattice and its values towards each light.
#[derive(Debug)]
struct Lattice {
    /// World → continuous majorant cell coordinates.
    to_cell: Affine3A,
    /// The region's extent in cell coordinates.
    lo: Vec3A,
    hi: Vec3A,
    /// Majorant cells along each axis.
    dims: [i32; 3],
    /// Points per cell edge.
    k: i32,
    /// Per owner cell (`dims + 1` along each axis: the top face's points
    /// belong to a row of cells past the grid), its brick or `NONE`.
    brick_of: Vec<u32>,
    /// Which majorant cells are occupied (lookups elsewhere fall back).
    occupied: Vec<bool>,
    /// Per brick, the bricks of the owners at +(x, y, z) offsets in {0, 1}
    /// (x fastest): a lookup's corners past its own brick, one cache line.
    neighbours: Vec<[u32; 8]>,
    /// `values[light]`: per brick, k³ points (x fastest) × channels, each
    /// τ and its second differences along x, y, z.
    values: Vec<Vec<Vec4>>,
}

/// τ towards every delta light on lattices over the grid regions.
#[derive(Debug)]
pub struct ShadowCache {
    /// One per medium region (`None`: no grid, no occupied cell).
    lattices: Vec<Option<Lattice>>,
    /// 1 when every region is grey (τ equal in all channels), else 3.
    channels: usize,
    /// Lattice points per light, summed over regions.
    pub points: usize,
    /// The first region with a lattice.
    first: usize,
    /// The chosen points per cell edge and the probed error, per region.
    pub levels: Vec<Option<(i32, f32)>>,
}

/// A deterministic number in [0, 1) from a key.
fn hash01(key: u64) -> f32 {
    (mix64(key) >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
}

/// e^(−τ̂) towards `light` from `p`, averaged over `n` stratified offsets.
fn mean_tr(medium: &Medium, light: &Light, p: Vec3A, step: f32, n: usize) -> Rgb {
    let ls = light.sample_li(p);
    let ray = Ray::new(p, ls.wi);
    let mut tr = Rgb::ZERO;
    for j in 0..n {
        let u = (j as f32 + 0.5) / n as f32;
        tr += exp3(-medium.tau(&ray, 0.0, ls.dist, step, u));
    }
    tr / n as f32
}

impl Lattice {
    /// The lattice of region `r` at `k` points per cell edge (no values).
    fn new(r: &PreparedRegion, k: i32) -> Option<Lattice> {
        let m = r.majorant.as_ref()?;
        let dims = m.dims();
        let mut occupied = Vec::with_capacity(dims.iter().product::<i32>() as usize);
        // Cell indices run x fastest, as the DDA's.
        for i in 0..dims.iter().product::<i32>() as usize {
            occupied.push(m.cell_max(i) != 0.0);
        }
        if !occupied.iter().any(|o| *o) {
            return None;
        }
        // Owner cell c holds points when it or a neighbour below it is occupied.
        let od = dims.map(|d| d + 1);
        let occ = |c: [i32; 3]| {
            (0..3).all(|a| (0..dims[a]).contains(&c[a]))
                && occupied[((c[2] * dims[1] + c[1]) * dims[0] + c[0]) as usize]
        };
        let mut brick_of = Vec::with_capacity(od.iter().product::<i32>() as usize);
        let mut bricks = 0u32;
        for z in 0..od[2] {
            for y in 0..od[1] {
                for x in 0..od[0] {
                    let used = (0..8).any(|d| occ([x - (d & 1), y - ((d >> 1) & 1), z - (d >> 2)]));
                    brick_of.push(if used { bricks } else { NONE });
                    bricks += used as u32;
                }
            }
        }
        let mut neighbours = Vec::with_capacity(bricks as usize);
        for z in 0..od[2] {
            for y in 0..od[1] {
                for x in 0..od[0] {
                    if brick_of[((z * od[1] + y) * od[0] + x) as usize] == NONE {
                        continue;
                    }
                    neighbours.push(std::array::from_fn(|n| {
                        let c = [
                            x + (n as i32 & 1),
                            y + ((n as i32 >> 1) & 1),
                            z + (n as i32 >> 2),
                        ];
                        if (0..3).all(|a| c[a] < od[a]) {
                            brick_of[((c[2] * od[1] + c[1]) * od[0] + c[0]) as usize]
                        } else {
                            NONE
                        }
                    }));
                }
            }
        }
        let ext = r.lookup_extent.transformed(m.to_cell());
        Some(Lattice {
            to_cell: r.to_cell,
            lo: ext.min,
            hi: ext.max,
            dims,
            k,
            brick_of,
            occupied,
            neighbours,
            values: Vec::new(),
        })
    }

    fn bricks(&self) -> usize {
        self.brick_of.iter().filter(|b| **b != NONE).count()
    }

    fn points(&self) -> usize {
        self.bricks() * (self.k as usize).pow(3)
    }

    /// The index of lattice point `g` in a light's values, if stored.
    #[inline]
    fn point(&self, g: [i32; 3]) -> Option<usize> {
        let k = self.k;
        let od = self.dims.map(|d| d + 1);
        let c = g.map(|v| v.div_euclid(k));
        if (0..3).any(|a| !(0..od[a]).contains(&c[a])) {
            return None;
        }
        let b = self.brick_of[((c[2] * od[1] + c[1]) * od[0] + c[0]) as usize];
        if b == NONE {
            return None;
        }
        let l = g.map(|v| v.rem_euclid(k));
        Some(
            (b as usize * k as usize + l[2] as usize) * (k * k) as usize
                + (l[1] * k + l[0]) as usize,
        )
    }

    /// March every point towards `light`, then take second differences.
    fn fill(&self, medium: &Medium, light: &Light, step: f32, ch: usize) -> Vec<Vec4> {
        let k = self.k;
        let kk = (k * k * k) as usize;
        let od = self.dims.map(|d| d + 1);
        let owners: Vec<[i32; 3]> = (0..od[2])
            .flat_map(|z| (0..od[1]).flat_map(move |y| (0..od[0]).map(move |x| [x, y, z])))
            .filter(|c| self.brick_of[((c[2] * od[1] + c[1]) * od[0] + c[0]) as usize] != NONE)
            .collect();
        let from_cell = self.to_cell.inverse();
        let inv_k = 1.0 / k as f32;
        let mut tau = vec![0.0f32; owners.len() * kk * ch];
        tau.par_chunks_mut(kk * ch)
            .zip(owners.par_iter())
            .for_each(|(vals, c)| {
                for (j, v) in vals.chunks_mut(ch).enumerate() {
                    let l = [j as i32 % k, j as i32 / k % k, j as i32 / (k * k)];
                    let g = [0, 1, 2].map(|a| (c[a] * k + l[a]) as f32 * inv_k);
                    let p = from_cell.transform_point3a(Vec3A::from(g));
                    // Tr underflows to 0 in an opaque core: τ stays finite.
                    let tr = mean_tr(medium, light, p, step, OFFSETS).max(Rgb::splat(1e-30));
                    for (c, t) in v.iter_mut().enumerate() {
                        *t = -tr[c].ln();
                    }
                }
            });
        // Second differences, central where both neighbours are stored,
        // else one-sided, else 0.
        let mut out = vec![Vec4::ZERO; tau.len()];
        let this = self;
        out.par_chunks_mut(kk * ch)
            .zip(owners.par_iter())
            .for_each(|(vals, c)| {
                for j in 0..kk {
                    let l = [j as i32 % k, j as i32 / k % k, j as i32 / (k * k)];
                    let g = [0, 1, 2].map(|a| c[a] * k + l[a]);
                    let at = |d: [i32; 3]| this.point([g[0] + d[0], g[1] + d[1], g[2] + d[2]]);
                    let me = this.point(g).expect("the brick's own point");
                    for ci in 0..ch {
                        let t = |i: usize| tau[i * ch + ci];
                        let o = &mut vals[j * ch + ci];
                        o[0] = t(me);
                        for a in 0..3 {
                            let e = |s: i32| {
                                let mut d = [0; 3];
                                d[a] = s;
                                at(d)
                            };
                            o[1 + a] = match (e(-1), e(1), e(2), e(-2)) {
                                (Some(m), Some(p), _, _) => t(m) - 2.0 * t(me) + t(p),
                                (None, Some(p), Some(pp), _) => t(me) - 2.0 * t(p) + t(pp),
                                (Some(m), None, _, Some(mm)) => t(mm) - 2.0 * t(m) + t(me),
                                _ => 0.0,
                            };
                        }
                    }
                }
            });
        out
    }

    /// Interpolated τ at cell-space point `q` towards light `light`,
    /// reading the corners from `cur` when its last lookup (lattice `id`)
    /// was in the same lattice cell.
    #[inline(always)]
    fn tau(&self, id: usize, light: usize, q: Vec3A, ch: usize, cur: &mut Cursor) -> Option<Rgb> {
        if !(q.cmpge(self.lo).all() && q.cmple(self.hi).all()) {
            return None;
        }
        let (d, k) = (self.dims, self.k);
        // q is inside the lattice's box (checked above): finite, small.
        let (_, c) = crate::math::floor_i(q);
        let (cx, cy, cz) = (
            c[0].clamp(0, d[0] - 1),
            c[1].clamp(0, d[1] - 1),
            c[2].clamp(0, d[2] - 1),
        );
        // Clamped at the lattice's border (lookups there extend it).
        let kf = k as f32;
        let cf = Vec3A::new(cx as f32, cy as f32, cz as f32);
        let f = (q - cf).clamp(Vec3A::ZERO, Vec3A::ONE) * kf;
        // f is in [0, k]: its floor, at most k − 1 (the top face's points).
        let (i, ii) = crate::math::floor_i(f);
        let w = f - i.min(Vec3A::splat(kf - 1.0));
        let [ix, iy, iz] = ii.map(|v| v.min(k - 1));
        let owner = ((cz * (d[1] + 1) + cy) * (d[0] + 1) + cx) as usize;
        let cell = (owner as u64) << 12 | ((iz * k + iy) * k + ix) as u64;
        let tag = (light as u64) << 32 | id as u64;
        if cur.cell != cell || cur.tag != tag {
            if !self.fetch(light, [cx, cy, cz], owner, [ix, iy, iz], ch, cur) {
                return None;
            }
            (cur.cell, cur.tag) = (cell, tag);
        }
        cur.origin = cf;
        cur.sub = Vec3A::new(ix as f32, iy as f32, iz as f32);
        Some(cur.interpolate(w, ch))
    }

    /// `tau` when `cur` holds the corners of `q`'s sub-cell (its last lookup
    /// was made in this lattice towards the same light), else `None`: the
    /// hit path of a camera ray's consecutive steps, without the index
    /// arithmetic. Where it answers it returns what `tau` returns: inside
    /// the sub-cell `tau`'s clamps do nothing and its floors give the same
    /// cell and sub-cell.
    #[inline(always)]
    fn tau_in_cursor(&self, q: Vec3A, ch: usize, cur: &Cursor) -> Option<Rgb> {
        if !(q.cmpge(self.lo).all() && q.cmple(self.hi).all()) {
            return None;
        }
        let f = (q - cur.origin) * self.k as f32;
        if !(f.cmpge(cur.sub).all() && f.cmplt(cur.sub + Vec3A::ONE).all()) {
            return None;
        }
        Some(cur.interpolate(f - cur.sub, ch))
    }

    /// A cursor miss: the corners of sub-cell `l` of cell `c` (owner
    /// `owner`) into `cur`, or false where the cache does not answer (no
    /// values for this light, an empty cell). Out of line: the hit path
    /// above stays small.
    #[inline(never)]
    fn fetch(
        &self,
        light: usize,
        c: [i32; 3],
        owner: usize,
        l: [i32; 3],
        ch: usize,
        cur: &mut Cursor,
    ) -> bool {
        let d = self.dims;
        if self.values[light].is_empty()
            || !self.occupied[((c[2] * d[1] + c[1]) * d[0] + c[0]) as usize]
        {
            return false;
        }
        self.corners(light, owner, l, ch, &mut cur.corners);
        true
    }

    /// The eight corners (x fastest) of sub-cell `l` of `owner`'s brick
    /// towards `light`, per channel, into `out`.
    #[inline]
    fn corners(
        &self,
        light: usize,
        owner: usize,
        l: [i32; 3],
        ch: usize,
        out: &mut [[Vec4; 8]; 3],
    ) {
        let k = self.k;
        let [ix, iy, iz] = l;
        let mut idx = [0usize; 8];
        let b = self.brick_of[owner] as usize;
        let ku = k as usize;
        if k == 2 {
            // Two points per edge (the coarsest level, a dense cloud's): per
            // axis the corner's point is l + n, in the next owner when both
            // are 1, at local index l xor n; with the three bits of l and n
            // packed as (x, y, z) = (1, 2, 4), corner n is owner offset
            // l & n's point l ^ n.
            let l = (ix | iy << 1 | iz << 2) as usize;
            let nb = &self.neighbours[b];
            for (n, slot) in idx.iter_mut().enumerate() {
                debug_assert_ne!(nb[l & n], NONE);
                *slot = nb[l & n] as usize * 8 + (l ^ n);
            }
        } else if ix + 1 < k && iy + 1 < k && iz + 1 < k {
            // All eight corners in this cell's own brick.
            let base = ((b * ku + iz as usize) * ku + iy as usize) * ku + ix as usize;
            for (n, slot) in idx.iter_mut().enumerate() {
                *slot = base + (n & 1) + ((n >> 1) & 1) * ku + (n >> 2) * ku * ku;
            }
        } else {
            // Per axis, the (owner offset, local index) of the two corners:
            // past the last sub-cell the upper one is the next owner's first.
            let axis = |i: i32| {
                if i + 1 < k {
                    [(0, i), (0, i + 1)]
                } else {
                    [(0, i), (1, 0)]
                }
            };
            let (xs, ys, zs) = (axis(ix), axis(iy), axis(iz));
            let nb = &self.neighbours[b];
            for (n, slot) in idx.iter_mut().enumerate() {
                let ((ox, lx), (oy, ly), (oz, lz)) = (xs[n & 1], ys[(n >> 1) & 1], zs[n >> 2]);
                // Every owner around an occupied cell holds a brick.
                let b = nb[(ox + 2 * oy + 4 * oz) as usize];
                debug_assert_ne!(b, NONE);
                *slot = ((b as usize * ku + lz as usize) * ku + ly as usize) * ku + lx as usize;
            }
        }
        let vals = &self.values[light];
        for (c, o) in out.iter_mut().enumerate().take(ch) {
            for (n, v) in o.iter_mut().enumerate() {
                *v = vals[idx[n] * ch + c];
            }
        }
    }
}

/// The corners of a ray's last cache lookup: consecutive march steps
/// mostly fall in one lattice cell (at 2 points per majorant-cell edge a
/// cell spans ~4 voxels, a step ~1), and then only the weights change.
/// One per camera ray; the result is the same with or without it.
#[derive(Clone, Debug)]
pub struct Cursor {
    /// The corners' lattice cell (owner << 12 | sub-cell; `u64::MAX`:
    /// none) and light << 32 | lattice.
    cell: u64,
    tag: u64,
    corners: [[Vec4; 8]; 3],
    /// The cell's lower corner and the sub-cell's index (as floats), in
    /// the lattice's cell space: the hit test of `Lattice::tau_in_cursor`.
    origin: Vec3A,
    sub: Vec3A,
}

impl Cursor {
    /// τ at weights `w` in the sub-cell of the corners held.
    #[inline(always)]
    fn interpolate(&self, w: Vec3A, ch: usize) -> Rgb {
        let mut out = [0.0f32; 3];
        let curv = w * (Vec3A::ONE - w);
        for (c, o) in out.iter_mut().enumerate().take(ch) {
            // τ and its three second differences, interpolated together.
            let v = &self.corners[c];
            let y0 = v[0].lerp(v[1], w.x).lerp(v[2].lerp(v[3], w.x), w.y);
            let y1 = v[4].lerp(v[5], w.x).lerp(v[6].lerp(v[7], w.x), w.y);
            let t = y0.lerp(y1, w.z);
            *o = (t.x - 0.5 * (curv.x * t.y + curv.y * t.z + curv.z * t.w)).max(0.0);
        }
        if ch == 1 {
            Rgb::splat(out[0])
        } else {
            Rgb::from(out)
        }
    }
}

impl Default for Cursor {
    fn default() -> Self {
        Cursor {
            cell: u64::MAX,
            tag: u64::MAX,
            corners: [[Vec4::ZERO; 8]; 3],
            origin: Vec3A::ZERO,
            sub: Vec3A::ZERO,
        }
    }
}

impl ShadowCache {
    /// The cache of `medium` towards `lights`, marched with `step` (the
    /// shadow step); `None` when no region has a lattice.
    pub fn build(medium: &Medium, lights: &[Light], step: f32) -> Option<ShadowCache> {
        if lights.is_empty() {
            return None;
        }
        let grey = medium.regions.iter().all(|r| {
            let s = r.sigma_t;
            s.x == s.y && s.y == s.z
        });
        let ch = if grey { 1 } else { 3 };
        let mut lattices = Vec::new();
        let mut levels = Vec::new();
        for (ri, r) in medium.regions.iter().enumerate() {
            // One lattice serves every level: its bricks follow the occupied
            // cells whatever k is, and k³ points fill each.
            let Some(mut lat) = Lattice::new(r, LEVELS[0]) else {
                levels.push(None);
                lattices.push(None);
                continue;
            };
            let bricks = lat.bricks();
            let points = |k: i32| bricks * (k as usize).pow(3);
            // The finest level within the cheap budget.
            let start = LEVELS
                .iter()
                .rposition(|&k| points(k) <= CHEAP_POINTS)
                .unwrap_or(0);
            let mut err = 0.0;
            for (li, &k) in LEVELS.iter().enumerate().skip(start) {
                if li > start && points(k) > MAX_POINTS {
                    break;
                }
                lat.k = k;
                // Only delta lights are cached (an environment light has no
                // single shadow ray): the others keep no values and fall back.
                lat.values = lights
                    .iter()
                    .map(|l| {
                        if l.is_delta() {
                            lat.fill(medium, l, step, ch)
                        } else {
                            Vec::new()
                        }
                    })
                    .collect();
                err = probe(medium, lights, ri, &lat, step, ch);
                if err <= TOLERANCE {
                    break;
                }
            }
            levels.push(Some((lat.k, err)));
            lattices.push(Some(lat));
        }
        if lattices.iter().all(|l| l.is_none()) {
            return None;
        }
        let points = lattices.iter().flatten().map(|l| l.points()).sum();
        let first = lattices.iter().position(|l| l.is_some())?;
        Some(ShadowCache {
            first,
            lattices,
            channels: ch,
            points,
            levels,
        })
    }

    /// Bytes held by the lattices.
    pub fn memory_bytes(&self) -> usize {
        self.lattices
            .iter()
            .flatten()
            .map(|l| {
                l.values.iter().map(|v| v.len() * 16).sum::<usize>()
                    + l.brick_of.len() * 4
                    + l.neighbours.len() * 32
                    + l.occupied.len()
            })
            .sum()
    }

    /// τ from world point `p` to light `light` through the medium, or `None`
    /// where no lattice covers `p` (march the shadow ray instead).
    #[inline]
    pub fn tau(&self, light: usize, p: Vec3A) -> Option<Rgb> {
        self.tau_at(light, p, &mut Cursor::default())
    }

    /// `tau`, reusing `cur`'s corners when `p` is in the lattice cell of
    /// the last lookup made with it (a camera ray's consecutive steps).
    #[inline(always)]
    pub fn tau_at(&self, light: usize, p: Vec3A, cur: &mut Cursor) -> Option<Rgb> {
        // The cursor's sub-cell of the first lattice, the one `find_map`
        // below would try first (most lookups; the search is out of line).
        if cur.tag == (light as u64) << 32 | self.first as u64 {
            if let Some(lat) = &self.lattices[self.first] {
                let q = lat.to_cell.transform_point3a(p);
                if let Some(tau) = lat.tau_in_cursor(q, self.channels, cur) {
                    return Some(tau);
                }
            }
        }
        self.tau_search(light, p, cur)
    }

    /// `tau_at` through every lattice, refreshing `cur`.
    #[inline(never)]
    fn tau_search(&self, light: usize, p: Vec3A, cur: &mut Cursor) -> Option<Rgb> {
        self.lattices.iter().enumerate().find_map(|(id, lat)| {
            let lat = lat.as_ref()?;
            lat.tau(
                id,
                light,
                lat.to_cell.transform_point3a(p),
                self.channels,
                cur,
            )
        })
    }
}

/// The probed error of region `ri`'s lattice (see `TOLERANCE`): at
/// `PROBES` deterministic points with σs > 0 in its occupied cells, cached
/// against exact transmittance (`PROBE_OFFSETS` stratified offsets).
fn probe(medium: &Medium, lights: &[Light], ri: usize, lat: &Lattice, step: f32, ch: usize) -> f32 {
    let cells: Vec<usize> = (0..lat.occupied.len())
        .filter(|&i| lat.occupied[i])
        .collect();
    let from_cell = lat.to_cell.inverse();
    let d = lat.dims;
    let rows: Vec<(f64, f64, f64)> = (0..PROBES as u64)
        .into_par_iter()
        .filter_map(|i| {
            let key = (ri as u64) << 40 | i << 2;
            let cell = cells[(hash01(key) * cells.len() as f32) as usize % cells.len()];
            let c = [
                cell as i32 % d[0],
                cell as i32 / d[0] % d[1],
                cell as i32 / (d[0] * d[1]),
            ];
            let u = [1, 2, 3].map(|j| hash01(key | j));
            let q = Vec3A::new(c[0] as f32 + u[0], c[1] as f32 + u[1], c[2] as f32 + u[2]);
            let p = from_cell.transform_point3a(q);
            let w = luminance(medium.sigma_s(p)) as f64;
            if w <= 0.0 {
                return None;
            }
            let l = i as usize % lights.len();
            let cached = luminance(exp3(-lat.tau(ri, l, q, ch, &mut Cursor::default())?)) as f64;
            let exact = luminance(mean_tr(medium, &lights[l], p, step, PROBE_OFFSETS)) as f64;
            Some((w, w * (cached - exact).powi(2), w * exact))
        })
        .collect();
    let (w, e2, tr) = rows
        .iter()
        .fold((0.0, 0.0, 0.0), |a, r| (a.0 + r.0, a.1 + r.1, a.2 + r.2));
    if w == 0.0 || tr == 0.0 {
        return 0.0;
    }
    ((e2 / w).sqrt() / (tr / w)) as f32
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Bounds3;
    use crate::sampler::Sampler;
    use crate::volume::{DenseGrid, Density, Region, SparseGrid};

    /// A smooth blob on a dense 32³ grid over [−1, 1]³, lit by a point light.
    fn blob() -> (Medium, Vec<Light>) {
        let n = 32;
        let mut data = Vec::new();
        for z in 0..n {
            for y in 0..n {
                for x in 0..n {
                    let p = [x, y, z].map(|v| (v as f32 + 0.5) / n as f32 * 2.0 - 1.0);
                    let r = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
                    data.push((1.0 - r / 0.8).clamp(0.0, 1.0));
                }
            }
        }
        let ext = Bounds3::new(Vec3A::splat(-1.0), Vec3A::splat(1.0));
        let mut r = Region::homogeneous(ext, Rgb::splat(1.0), Rgb::splat(3.0), Rgb::ZERO);
        r.density = Density::Dense(DenseGrid::new([n, n, n], data, "t").unwrap());
        let light = Light::Point {
            position: Vec3A::new(2.0, 2.5, -1.5),
            i: Rgb::splat(10.0),
        };
        (Medium::new(vec![r]), vec![light])
    }

    /// At random points with density, cached transmittance is the exact
    /// shadow ray's expectation to well within the tolerance.
    #[test]
    fn cached_transmittance_follows_exact_shadow_rays() {
        let (medium, lights) = blob();
        let step = 0.1;
        let cache = ShadowCache::build(&medium, &lights, step).unwrap();
        let (k, probed) = cache.levels[0].unwrap();
        assert!(probed <= TOLERANCE, "k {k}: {probed}");
        let mut s = Sampler::for_domain(1, 2, 3);
        let (mut e2, mut w, mut tr, mut n) = (0.0f64, 0.0f64, 0.0f64, 0);
        while n < 1000 {
            let p = Vec3A::new(s.next_1d(), s.next_1d(), s.next_1d()) * 2.0 - Vec3A::ONE;
            let ss = medium.sigma_s(p).x as f64;
            if ss == 0.0 {
                continue;
            }
            let got = (-cache.tau(0, p).expect("points with density are cached").x as f64).exp();
            let want = mean_tr(&medium, &lights[0], p, step, 64).x as f64;
            e2 += ss * (got - want).powi(2);
            tr += ss * want;
            w += ss;
            n += 1;
        }
        let rel = (e2 / w).sqrt() / (tr / w);
        assert!(rel < 2.0 * TOLERANCE as f64, "{rel}");
    }

    /// Two small blocks far apart: the lattice holds points near the blocks
    /// only, and lookups elsewhere fall back to exact shadow rays.
    #[test]
    fn memory_follows_the_occupied_cells() {
        let mut v = Vec::new();
        for o in [0, 600] {
            for x in 0..4 {
                for y in 0..4 {
                    for z in 0..4 {
                        v.push(([o + x, y, o + z], 1.0f32));
                    }
                }
            }
        }
        let xf = glam::Affine3A::from_scale(glam::Vec3::splat(0.01));
        let g = SparseGrid::from_voxels(v, xf);
        let mut r = Region::homogeneous(g.world_bounds(), Rgb::ONE, Rgb::ONE, Rgb::ZERO);
        r.density = Density::Sparse(g);
        let medium = Medium::new(vec![r]);
        let lights = [Light::Distant {
            direction: -Vec3A::Y,
            l: Rgb::ONE,
        }];
        let cache = ShadowCache::build(&medium, &lights, 0.04).unwrap();
        // Each block's padded voxels touch at most 2³ majorant cells, whose
        // points live in at most 3³ owner cells, k³ each (the box: 76² cells).
        let (k, _) = cache.levels[0].unwrap();
        assert!(
            cache.points <= 2 * 27 * (k as usize).pow(3),
            "{}",
            cache.points
        );
        assert!(cache.tau(0, Vec3A::new(0.015, 0.015, 0.015)).is_some());
        assert!(cache.tau(0, Vec3A::new(3.0, 0.015, 3.0)).is_none());
    }
}
