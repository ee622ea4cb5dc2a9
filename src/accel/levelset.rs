//! Ray–level-set intersection: the first zero crossing of the trilinear
//! φ along a ray, as OpenVDB's LevelSetRayIntersector finds it for
//! vdb_render, by sphere tracing (Hart 1996, "Sphere tracing") and a
//! bracketed secant refinement.
//!
//! March (index space, where the ray keeps its parameter t): each step
//! advances by |φ|·s/|d| (φ a signed distance, s the transform's
//! distance scale: no surface lies closer than |φ|), at least
//! `MIN_STEP_VOXELS`, at most the background (φ saturates there). Where
//! φ is saturated the step may instead jump to the exit of a 32³ or an
//! 8³ cell over which φ keeps its sign (`LiveCells` outside, the bricks'
//! constants inside): the sparse structure skips empty space and the
//! interior, not tiny steps. A sign change between two samples
//! brackets a root; Illinois regula falsi (Dowell & Jarratt 1971) on the
//! trilinear field narrows it to `REFINE_VOXELS`.

use glam::Vec3A;

use super::Hit;
use crate::math::{Bounds3, Ray};
use crate::volume::sparse::{FxMap, Key};
use crate::volume::LevelSetGrid;

/// Smallest march step, in voxels: a ray grazing the surface makes no
/// progress by |φ| alone; a crossing shorter than this can be missed.
pub const MIN_STEP_VOXELS: f32 = 0.1;
/// φ within this fraction of the background counts as saturated (beyond
/// the band), where the march tries the sparse structure's skip.
const SATURATED: f32 = 0.999;
/// The refinement stops once the bracket is narrower than this (voxels).
pub const REFINE_VOXELS: f32 = 1e-5;
const MAX_REFINE: u32 = 64;
/// How far a hit's `p` sits off the crossing, towards the ray's side, in
/// voxels: the trilinear surface departs from the smooth surface its
/// normals describe by up to (h²/8)·tr|∇²φ| = h/(4R) on a sphere of R
/// voxels, so a shadow ray leaving a grazing point on the crossing itself
/// re-enters that voxel-scale bump and shadows a staircase along the
/// terminator; 0.05 voxel clears it down to R = 5 voxels (the level-set
/// form of Hanika 2021, "Hacking the shadow terminator").
pub const LIFT_VOXELS: f32 = 0.05;

/// One level set in the accel, with its surface id.
#[derive(Clone, Debug)]
pub struct LevelSetPrim {
    grid: LevelSetGrid,
    /// `Hit::mesh` of its hits: its index in `World::materials`.
    id: u32,
    /// Index-space box outside which φ is +background (None: empty, or
    /// no zero crossing: nothing to hit).
    bounds: Option<Bounds3>,
    coarse: LiveCells,
    fine: LiveCells,
}

/// log2 of the cells' sides in voxels: bricks, and 4³ bricks.
const FINE_LOG2: u32 = 3;
const COARSE_LOG2: u32 = 5;

/// The cells of side 2^log2 voxels whose trilinear support (bricks
/// kC..=kC + k on each axis, k = 2^(log2 − 3): a lookup's corner +1
/// reaches into the next brick) holds a leaf or a tile below zero. In
/// every other cell all bricks are absent or positive tiles, so φ > 0
/// throughout and a ray from outside may cross the cell in one step.
/// Entries follow the nodes (at most 8 a leaf), never the box.
#[derive(Clone, Debug, Default)]
struct LiveCells {
    log2: u32,
    cells: FxMap<()>,
}

impl LiveCells {
    fn new(g: &LevelSetGrid, log2: u32) -> LiveCells {
        let s = log2 - 3;
        let mut cells = FxMap::default();
        // The cells whose support holds bricks lo..=hi: C from
        // ⌈(lo − k)/k⌉ = ⌊(lo − 1)/k⌋ to ⌊hi/k⌋.
        let mut mark = |lo: [i32; 3], hi: [i32; 3]| {
            let (c0, c1) = (lo.map(|b| (b - 1) >> s), hi.map(|b| b >> s));
            for x in c0[0]..=c1[0] {
                for y in c0[1]..=c1[1] {
                    for z in c0[2]..=c1[2] {
                        cells.insert(Key(x, y, z), ());
                    }
                }
            }
        };
        let psi = g.psi();
        for l in psi.leaves() {
            let b = l.origin.map(|c| c >> 3);
            mark(b, b);
        }
        for t in psi.tiles() {
            if t.value + g.background() < 0.0 {
                let side = (1i32 << t.log2) - 1;
                mark(t.origin.map(|c| c >> 3), t.origin.map(|c| (c + side) >> 3));
            }
        }
        LiveCells { log2, cells }
    }

    /// The cell holding index-space `p` when φ > 0 all over it.
    #[inline]
    fn outside(&self, p: Vec3A) -> Option<Vec3A> {
        let c = (p * (1.0 / (1u32 << self.log2) as f32)).floor();
        let key = Key(c.x as i32, c.y as i32, c.z as i32);
        (!self.cells.contains_key(&key)).then_some(c)
    }
}

/// A ray in the grid's index space, with the march's step scales.
struct IndexRay {
    o: Vec3A,
    d: Vec3A,
    /// t per unit of |φ|: a step of |φ| world units at least.
    t_per_phi: f32,
    /// t per `MIN_STEP_VOXELS`.
    t_min_step: f32,
    /// t per `REFINE_VOXELS`.
    t_tol: f32,
}

impl LevelSetPrim {
    pub fn new(grid: LevelSetGrid, id: u32) -> LevelSetPrim {
        let bounds = grid.index_bounds().filter(|_| grid.has_crossing());
        let live = |log2| match bounds {
            Some(_) => LiveCells::new(&grid, log2),
            None => LiveCells::default(),
        };
        let (coarse, fine) = (live(COARSE_LOG2), live(FINE_LOG2));
        LevelSetPrim {
            grid,
            id,
            bounds,
            coarse,
            fine,
        }
    }

    pub fn world_bounds(&self) -> Bounds3 {
        self.grid.world_bounds()
    }

    #[inline]
    fn index_ray(&self, ray: &Ray) -> IndexRay {
        let w2i = self.grid.world_to_index();
        let d = w2i.transform_vector3a(ray.d);
        let dl = d.length();
        IndexRay {
            o: w2i.transform_point3a(ray.o),
            d,
            t_per_phi: self.grid.dist_scale() / ray.d.length(),
            t_min_step: MIN_STEP_VOXELS / dl,
            t_tol: REFINE_VOXELS / dl,
        }
    }

    #[inline(always)]
    fn phi(&self, r: &IndexRay, t: f32) -> f32 {
        self.grid.phi_index(r.o + r.d * t)
    }

    /// The first `t` in `[tmin, tmax]` where φ changes sign, refined on the
    /// trilinear field when `refine` (shadow rays need only the bracket).
    #[inline]
    fn first_crossing(
        &self,
        ray: &Ray,
        tmin: f32,
        tmax: f32,
        refine: bool,
    ) -> Option<(f32, IndexRay)> {
        let b = self.bounds?;
        let r = self.index_ray(ray);
        if !(r.t_per_phi.is_finite() && r.t_min_step.is_finite() && r.t_min_step > 0.0) {
            return None;
        }
        let (mut t, t1) = b.intersect(&Ray::new(r.o, r.d), tmin, tmax)?;
        let bg = self.grid.background();
        let mut f = self.phi(&r, t);
        if f == 0.0 {
            return Some((t, r));
        }
        let inside = f < 0.0;
        loop {
            let mut dt = (f.abs() * r.t_per_phi).max(r.t_min_step);
            if f.abs() >= SATURATED * bg {
                dt = dt.max(self.skip(&r, t, inside) - t);
            }
            let tn = (t + dt).min(t1);
            if !(tn > t) {
                return None;
            }
            let fn_ = self.phi(&r, tn);
            if fn_ == 0.0 || (fn_ < 0.0) != inside {
                let hit = if refine {
                    self.refine(&r, t, f, tn, fn_)
                } else {
                    tn
                };
                return Some((hit, r));
            }
            if tn >= t1 {
                return None;
            }
            (t, f) = (tn, fn_);
        }
    }

    /// Where the ray may skip to from `o + t·d` (else `t`): outside, the
    /// exit of its 32³ or 8³ cell when φ > 0 all over it (`LiveCells`);
    /// inside, of its 8³ cell when the cell's support (bricks c..=c+1 on
    /// each axis) is constant below zero.
    #[inline]
    fn skip(&self, r: &IndexRay, t: f32, inside: bool) -> f32 {
        let p = r.o + r.d * t;
        if !crate::volume::sparse::in_guard(p) {
            return t;
        }
        if !inside {
            for cells in [&self.coarse, &self.fine] {
                if let Some(c) = cells.outside(p) {
                    return cell_exit(r, t, c, (1u32 << cells.log2) as f32);
                }
            }
            return t;
        }
        let c = (p * 0.125).floor();
        let [cx, cy, cz] = [c.x as i32, c.y as i32, c.z as i32];
        for n in 0..8i32 {
            let (dx, dy, dz) = (n & 1, n >> 1 & 1, n >> 2);
            match self.grid.brick_const(cx + dx, cy + dy, cz + dz) {
                Some(v) if v < 0.0 => {}
                _ => return t,
            }
        }
        cell_exit(r, t, c, 8.0)
    }

    /// Illinois regula falsi on `[a, b]`, whose ends have φ of opposite
    /// signs (or φ(b) = 0): the bracket only shrinks, and halving the
    /// stale end's φ when one end is kept twice makes it superlinear.
    fn refine(&self, r: &IndexRay, mut a: f32, mut fa: f32, mut b: f32, mut fb: f32) -> f32 {
        if fb == 0.0 {
            return b;
        }
        let mut kept = 0i8;
        for _ in 0..MAX_REFINE {
            if b - a <= r.t_tol {
                break;
            }
            let s = (a * fb - b * fa) / (fb - fa);
            let c = if s > a && s < b { s } else { 0.5 * (a + b) };
            if !(c > a && c < b) {
                break;
            }
            let fc = self.phi(r, c);
            if fc == 0.0 {
                return c;
            }
            if (fc < 0.0) == (fa < 0.0) {
                (a, fa) = (c, fc);
                if kept == 1 {
                    fb *= 0.5;
                }
                kept = 1;
            } else {
                (b, fb) = (c, fc);
                if kept == -1 {
                    fa *= 0.5;
                }
                kept = -1;
            }
        }
        let s = (a * fb - b * fa) / (fb - fa);
        if s >= a && s <= b {
            s
        } else {
            0.5 * (a + b)
        }
    }

    /// The closest hit with `t` in `[tmin, tmax]`: `t` the refined
    /// crossing, `p` that point lifted `LIFT_VOXELS` along the normal to
    /// the ray's side (where shadow and bounce rays start), the normal from
    /// the gradient (`LevelSetGrid::gradient_index`) turned to world space
    /// by the inverse-transpose.
    #[inline]
    pub fn intersect(&self, ray: &Ray, tmin: f32, tmax: f32) -> Option<Hit> {
        let (t, r) = self.first_crossing(ray, tmin, tmax, true)?;
        let pi = r.o + r.d * t;
        let gi = self.grid.gradient_index(pi);
        let n = self
            .grid
            .world_normal(gi)
            .or_else(|| (-ray.d).try_normalize())?;
        // The lift in index space along the gradient, then to world.
        let side = if n.dot(ray.d) > 0.0 { -1.0 } else { 1.0 };
        let lift = gi.try_normalize().unwrap_or(Vec3A::ZERO) * (side * LIFT_VOXELS);
        let p = self.grid.index_to_world().transform_point3a(pi + lift);
        Some(Hit {
            t,
            mesh: self.id,
            prim: 0,
            p,
            ng: n,
            ns: n,
            u: 0.0,
            v: 0.0,
        })
    }

    /// Whether a crossing lies in `[tmin, tmax]` (shadow rays).
    #[inline]
    pub fn occludes(&self, ray: &Ray, tmin: f32, tmax: f32) -> bool {
        self.first_crossing(ray, tmin, tmax, false).is_some()
    }
}

/// Where the ray leaves the cube of side `side` at `cell`·side (index
/// space), at least `t`.
#[inline]
fn cell_exit(r: &IndexRay, t: f32, cell: Vec3A, side: f32) -> f32 {
    let lo = cell * side;
    let hi = lo + Vec3A::splat(side);
    let exit = Vec3A::select(r.d.cmpgt(Vec3A::ZERO), hi, lo);
    let ta = (exit - r.o) * r.d.recip();
    // A zero component gives ±∞ or NaN: that axis does not bound the exit.
    let ta = Vec3A::select(ta.is_nan_mask(), Vec3A::INFINITY, ta);
    ta.min_element().max(t)
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Affine3A;

    fn sphere(r: f32, bg: f32, m: Affine3A) -> LevelSetGrid {
        let n = (r + bg).ceil() as i32 + 2;
        LevelSetGrid::from_fn([-n; 3], [n; 3], bg, m, |c| {
            Vec3A::from(c.map(|v| v as f32)).length() - r
        })
        .unwrap()
    }

    /// Along a grid line through the centre φ is |x| − r at every voxel,
    /// linear between them: the crossing is r exactly, from outside and
    /// from inside; the normal is the axis.
    #[test]
    fn grid_line_rays_hit_the_radius() {
        let p = LevelSetPrim::new(sphere(20.0, 3.0, Affine3A::IDENTITY), 7);
        let h = p
            .intersect(
                &Ray::new(Vec3A::new(-60.0, 0.0, 0.0), Vec3A::X),
                0.0,
                f32::INFINITY,
            )
            .unwrap();
        assert!((h.t - 40.0).abs() < 1e-3 * 1.0, "{}", h.t);
        assert_eq!(h.mesh, 7);
        assert!((h.ng + Vec3A::X).length() < 1e-3, "{}", h.ng);
        // From the centre outwards: the back face, same radius.
        let h = p
            .intersect(
                &Ray::new(Vec3A::ZERO, Vec3A::new(0.0, 0.0, 2.0)),
                0.0,
                f32::INFINITY,
            )
            .unwrap();
        assert!((h.t * 2.0 - 20.0).abs() < 1e-3, "{}", h.t);
        // tmax before the surface, and a miss.
        let r = Ray::new(Vec3A::new(-60.0, 0.0, 0.0), Vec3A::X);
        assert!(p.intersect(&r, 0.0, 39.0).is_none());
        assert!(p.occludes(&r, 0.0, 41.0) && !p.occludes(&r, 0.0, 39.9));
        let miss = Ray::new(Vec3A::new(-60.0, 25.0, 0.0), Vec3A::X);
        assert!(p.intersect(&miss, 0.0, f32::INFINITY).is_none());
    }

    /// A scene transform scales the surface and the distances with it.
    #[test]
    fn transformed_level_sets_keep_safe_steps() {
        let m = Affine3A::from_scale_rotation_translation(
            glam::Vec3::splat(0.05),
            glam::Quat::from_rotation_y(0.4),
            glam::Vec3::new(1.0, 2.0, 3.0),
        );
        let g = sphere(20.0, 3.0, Affine3A::IDENTITY).transformed(&m);
        assert!((g.dist_scale() - 0.05).abs() < 1e-6);
        let p = LevelSetPrim::new(g, 0);
        let c = Vec3A::new(1.0, 2.0, 3.0);
        let dir = Vec3A::new(0.3, -0.2, 1.0).normalize();
        let h = p
            .intersect(&Ray::new(c - dir * 5.0, dir), 0.0, f32::INFINITY)
            .unwrap();
        // Radius 20 voxels of 0.05, within the trilinear field's error
        // (h/(4R) = 0.0125 voxel); p is lifted LIFT_VOXELS outwards.
        let r = (c - dir * 5.0 + dir * h.t - c).length();
        assert!((r - 1.0).abs() < 0.02 * 0.05, "{r}");
        let lift = (h.p - c).length() - r;
        assert!((lift - LIFT_VOXELS * 0.05).abs() < 1e-4, "{lift}");
    }

    /// No crossing: nothing to hit, whatever the ray.
    #[test]
    fn one_signed_level_sets_are_empty() {
        // One whole leaf inside: every stored value below zero.
        let g = LevelSetGrid::from_fn([0; 3], [7; 3], 3.0, Affine3A::IDENTITY, |_| -1.0).unwrap();
        let p = LevelSetPrim::new(g, 0);
        let r = Ray::new(Vec3A::new(-60.0, 3.0, 3.0), Vec3A::X);
        assert!(p.intersect(&r, 0.0, f32::INFINITY).is_none());
        assert!(!p.occludes(&r, 0.0, f32::INFINITY));
    }
}
