//! The light BVH: which light a point samples when a scene has many
//! (Conty Estevez & Kulla 2018, "Importance Sampling of Many Lights with
//! Adaptive Tree Splitting"; pbrt-v4 §12.6.3, `BVHLightSampler`;
//! docs/dev/conventions.md#light-bvh). Every bounded light (point, spot,
//! area, emissive mesh) is a leaf holding its bounds: a box, its power φ and
//! a cone of emitting directions (axis, spread θo, and θe, how far past the
//! spread it still emits). A point descends from the root choosing each
//! child by a conservative bound on the light it can receive from it,
//! φ·cos θ′/d² (× cos θ′ᵢ at a surface), so the product of those choices is
//! the light's probability, and that probability at any point is one walk
//! down the light's recorded path. Infinite lights (distant, soft sun,
//! environment) keep a uniform share each beside the tree, as pbrt-v4 does.
//! No allocation per pick: a descent is a loop over the node array.

use std::f32::consts::PI;

use glam::Vec3A;

use super::area::Shape;
use super::Light;
use crate::math::luminance;

/// A cone of directions: unit axis `w`, cosine of its half-angle.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Cone {
    w: Vec3A,
    cos: f32,
}

impl Cone {
    const SPHERE: Cone = Cone {
        w: Vec3A::Z,
        cos: -1.0,
    };

    /// The smallest cone holding both (pbrt-v4 §3.8.4, `Union` of
    /// `DirectionCone`s): the merged spread is half the angle the two
    /// span, about the axis rotated from `a` towards `b`.
    fn union(a: Cone, b: Cone) -> Cone {
        let (ta, tb) = (a.cos.clamp(-1.0, 1.0).acos(), b.cos.clamp(-1.0, 1.0).acos());
        let td = a.w.dot(b.w).clamp(-1.0, 1.0).acos();
        if (td + tb).min(PI) <= ta {
            return a;
        }
        if (td + ta).min(PI) <= tb {
            return b;
        }
        let to = 0.5 * (ta + td + tb);
        if to >= PI {
            return Cone::SPHERE;
        }
        let axis = a.w.cross(b.w);
        if axis.length_squared() == 0.0 {
            return Cone::SPHERE;
        }
        let q = glam::Quat::from_axis_angle(axis.normalize().into(), to - ta);
        Cone {
            w: Vec3A::from(q * glam::Vec3::from(a.w)).normalize(),
            cos: to.cos(),
        }
    }
}

/// What the tree knows of a light or a subtree of them.
#[derive(Clone, Copy, Debug)]
pub struct LightBounds {
    lo: Vec3A,
    hi: Vec3A,
    /// Emitting directions: axis and cos θo.
    cone: Cone,
    /// cos θe: emission reaches θo + θe from the axis (π/2: a surface).
    cos_e: f32,
    /// Power (luminance-weighted flux).
    phi: f32,
    /// Either side of the axis emits (two-sided rect and disk).
    two_sided: bool,
}

/// sin of an angle from its cosine.
#[inline]
fn sin_of(cos: f32) -> f32 {
    (1.0 - cos * cos).max(0.0).sqrt()
}

/// cos(max(0, a − b)) from the sines and cosines of a and b.
#[inline]
fn cos_sub_clamped(sin_a: f32, cos_a: f32, sin_b: f32, cos_b: f32) -> f32 {
    if cos_a > cos_b {
        1.0
    } else {
        cos_a * cos_b + sin_a * sin_b
    }
}

/// sin(max(0, a − b)) likewise.
#[inline]
fn sin_sub_clamped(sin_a: f32, cos_a: f32, sin_b: f32, cos_b: f32) -> f32 {
    if cos_a > cos_b {
        0.0
    } else {
        sin_a * cos_b - cos_a * sin_b
    }
}

impl LightBounds {
    fn new(lo: Vec3A, hi: Vec3A, cone: Cone, cos_e: f32, phi: f32, two_sided: bool) -> Self {
        LightBounds {
            lo,
            hi,
            cone,
            cos_e,
            phi,
            two_sided,
        }
    }

    /// The bounds of `light`; None for an infinite light (distant, sun,
    /// environment), which stays outside the tree.
    pub fn of(light: &Light) -> Option<LightBounds> {
        let surface = 0.0; // cos(π/2)
        Some(match light {
            Light::Point { position, i } => LightBounds::new(
                *position,
                *position,
                Cone::SPHERE,
                surface,
                4.0 * PI * luminance(*i),
                false,
            ),
            // Full power in every direction of the cone, as pbrt-v4 bounds
            // spots; the falloff band is θe.
            Light::Spot {
                position,
                axis,
                i,
                cos_total,
                cos_falloff_start,
            } => {
                let band =
                    cos_total.clamp(-1.0, 1.0).acos() - cos_falloff_start.clamp(-1.0, 1.0).acos();
                LightBounds::new(
                    *position,
                    *position,
                    Cone {
                        w: *axis,
                        cos: *cos_falloff_start,
                    },
                    band.max(0.0).cos(),
                    4.0 * PI * luminance(*i),
                    false,
                )
            }
            Light::Distant { .. } | Light::Sun(_) | Light::Environment(_) => return None,
            Light::Area(a) => {
                let (lo, hi, cone) = match a.shape {
                    Shape::Rect { p0, ex, ey, n } => {
                        let c = [p0, p0 + ex, p0 + ey, p0 + ex + ey];
                        let lo = c.iter().fold(c[0], |m, v| m.min(*v));
                        let hi = c.iter().fold(c[0], |m, v| m.max(*v));
                        (lo, hi, Cone { w: n, cos: 1.0 })
                    }
                    Shape::Disk { c, ex, ey, n } => {
                        let e = (ex * ex + ey * ey).sqrt();
                        (c - e, c + e, Cone { w: n, cos: 1.0 })
                    }
                    Shape::Sphere { c, r } => (c - r, c + r, Cone::SPHERE),
                    Shape::Cylinder { c, a, h, r, .. } => {
                        let e = (a * h).abs() + r * (Vec3A::ONE - a * a).max(Vec3A::ZERO).sqrt();
                        (c - e, c + e, Cone::SPHERE)
                    }
                };
                // Shaping only narrows what the surface emits: the
                // hemisphere still bounds it.
                LightBounds::new(lo, hi, cone, surface, a.power(), a.two_sided)
            }
            Light::Mesh(m) => {
                let (lo, hi, cone) = m.bounds();
                LightBounds::new(lo, hi, cone_of(cone), surface, m.power(), false)
            }
            Light::Moving(m) => return swept::bounds(m),
        })
    }

    fn union(a: &LightBounds, b: &LightBounds) -> LightBounds {
        if a.phi == 0.0 {
            return *b;
        }
        if b.phi == 0.0 {
            return *a;
        }
        LightBounds {
            lo: a.lo.min(b.lo),
            hi: a.hi.max(b.hi),
            cone: Cone::union(a.cone, b.cone),
            cos_e: a.cos_e.min(b.cos_e),
            phi: a.phi + b.phi,
            two_sided: a.two_sided || b.two_sided,
        }
    }

    /// Its power φ (the tree leaves out lights without).
    pub fn power(&self) -> f32 {
        self.phi
    }

    fn centroid(&self) -> Vec3A {
        0.5 * (self.lo + self.hi)
    }

    /// A bound on the light reaching `p` (normal `n`; zero in a medium):
    /// φ·cos θ′/d², θ′ the smallest angle between an emitting direction
    /// and the direction to `p` over the box (Conty Estevez & Kulla 2018,
    /// eq. 3; pbrt-v4 `LightBounds::Importance`), times cos θ′ᵢ, the
    /// smallest incidence angle at a surface; 0 where nothing can arrive.
    #[inline]
    pub fn importance(&self, p: Vec3A, n: Vec3A) -> f32 {
        let pc = self.centroid();
        let half_diag = 0.5 * (self.hi - self.lo).length();
        // Inside or near the box the distance says nothing: clamp it.
        let d2 = (p - pc)
            .length_squared()
            .max(half_diag * half_diag)
            .max(1e-20);
        let wi = (p - pc).normalize_or_zero();
        let mut cos_w = self.cone.w.dot(wi);
        if self.two_sided {
            cos_w = cos_w.abs();
        }
        let sin_w = sin_of(cos_w);
        // The cone of directions from p that covers the box's bounding sphere.
        let r2 = half_diag * half_diag;
        let dc2 = (p - pc).length_squared();
        let cos_b = if dc2 < r2 || wi == Vec3A::ZERO {
            -1.0
        } else {
            (1.0 - r2 / dc2).max(0.0).sqrt()
        };
        let sin_b = sin_of(cos_b);
        let (cos_o, sin_o) = (self.cone.cos, sin_of(self.cone.cos));
        // θ′ = max(0, θw − θo − θb).
        let cos_x = cos_sub_clamped(sin_w, cos_w, sin_o, cos_o);
        let sin_x = sin_sub_clamped(sin_w, cos_w, sin_o, cos_o);
        let cos_p = cos_sub_clamped(sin_x, cos_x, sin_b, cos_b);
        // Strictly past θe (a hard-edged spot's θe is 0).
        if cos_p < self.cos_e {
            return 0.0;
        }
        let mut imp = self.phi * cos_p / d2;
        if n != Vec3A::ZERO {
            let cos_i = wi.dot(n).abs();
            imp *= cos_sub_clamped(sin_of(cos_i), cos_i, sin_b, cos_b);
        }
        imp.max(0.0)
    }

    /// Conty Estevez & Kulla's split cost of these bounds in a node of
    /// extent `ext` split along `axis`: φ × the orientation measure M_Ω of
    /// the cone × the box's surface area × how thin the node is that way.
    fn cost(&self, ext: Vec3A, axis: usize) -> f32 {
        let to = self.cone.cos.clamp(-1.0, 1.0).acos();
        let te = self.cos_e.clamp(-1.0, 1.0).acos();
        let tw = (to + te).min(PI);
        let sin_o = sin_of(self.cone.cos);
        let m_omega = 2.0 * PI * (1.0 - self.cone.cos)
            + 0.5
                * PI
                * (2.0 * tw * sin_o - (to - 2.0 * tw).cos() - 2.0 * to * sin_o + self.cone.cos);
        let d = self.hi - self.lo;
        let area = 2.0 * (d.x * d.y + d.y * d.z + d.z * d.x);
        let kr = if ext[axis] > 0.0 {
            ext.max_element() / ext[axis]
        } else {
            0.0
        };
        self.phi * m_omega * kr * area
    }
}

/// The cone of a mesh's face normals (`MeshLight::bounds`).
fn cone_of((w, cos): (Vec3A, f32)) -> Cone {
    Cone { w, cos }
}

/// The union of unit normals' cones, for `MeshLight::bounds`: (axis, cos θo).
pub fn normal_cone(normals: impl Iterator<Item = Vec3A>) -> (Vec3A, f32) {
    let mut c: Option<Cone> = None;
    for n in normals {
        let one = Cone { w: n, cos: 1.0 };
        c = Some(match c {
            None => one,
            Some(c) => Cone::union(c, one),
        });
    }
    let c = c.unwrap_or(Cone::SPHERE);
    (c.w, c.cos)
}

#[derive(Clone, Debug)]
struct Node {
    bounds: LightBounds,
    /// A leaf: the light's index; else the second child (the first is next).
    index: u32,
    leaf: bool,
}

/// Past this depth a node splits at its median, so no path is longer than
/// the 64 bits that record it.
const SAH_DEPTH: u32 = 40;
const BUCKETS: usize = 12;

#[derive(Clone, Debug)]
pub struct LightBvh {
    nodes: Vec<Node>,
    /// The infinite lights' indices.
    infinite: Vec<u32>,
    /// Per light: its path from the root (bit k: the second child at depth
    /// k), or `OUTSIDE` for infinite and dark lights.
    trail: Vec<u64>,
    /// Each infinite light's probability, and the tree's share.
    p_infinite: f32,
    p_tree: f32,
}

const OUTSIDE: u64 = u64::MAX;

impl LightBvh {
    /// The tree over `lights` with positive power.
    pub fn new(lights: &[Light]) -> LightBvh {
        let mut infinite = Vec::new();
        let mut leaves: Vec<(u32, LightBounds)> = Vec::new();
        for (j, l) in lights.iter().enumerate() {
            match LightBounds::of(l) {
                None => infinite.push(j as u32),
                Some(b) if b.phi > 0.0 && b.phi.is_finite() => leaves.push((j as u32, b)),
                Some(_) => {}
            }
        }
        let mut bvh = LightBvh {
            nodes: Vec::with_capacity(2 * leaves.len()),
            trail: vec![OUTSIDE; lights.len()],
            p_infinite: 0.0,
            p_tree: 0.0,
            infinite,
        };
        let parts = bvh.infinite.len() + usize::from(!leaves.is_empty());
        if parts > 0 {
            bvh.p_infinite = 1.0 / parts as f32;
            bvh.p_tree = if leaves.is_empty() {
                0.0
            } else {
                1.0 - bvh.infinite.len() as f32 * bvh.p_infinite
            };
        }
        if !leaves.is_empty() {
            let n = leaves.len();
            bvh.build(&mut leaves, 0, n, 0, 0);
        }
        bvh
    }

    /// The number of lights in the tree.
    pub fn leaves(&self) -> usize {
        self.nodes.len().div_ceil(2)
    }

    /// Build the subtree of `leaves[start..end]` at `depth` reached by
    /// `trail`; its bounds.
    fn build(
        &mut self,
        leaves: &mut [(u32, LightBounds)],
        start: usize,
        end: usize,
        trail: u64,
        depth: u32,
    ) -> LightBounds {
        if end - start == 1 {
            let (j, b) = leaves[start];
            self.nodes.push(Node {
                bounds: b,
                index: j,
                leaf: true,
            });
            self.trail[j as usize] = trail;
            return b;
        }
        let mid = split(&mut leaves[start..end], depth) + start;
        let at = self.nodes.len();
        self.nodes.push(Node {
            bounds: leaves[start].1,
            index: 0,
            leaf: false,
        });
        let a = self.build(leaves, start, mid, trail, depth + 1);
        let second = self.nodes.len() as u32;
        let b = self.build(leaves, mid, end, trail | (1u64 << depth), depth + 1);
        self.nodes[at] = Node {
            bounds: LightBounds::union(&a, &b),
            index: second,
            leaf: false,
        };
        self.nodes[at].bounds
    }

    /// The light `u` picks for point `p` (normal `n`, zero in a medium)
    /// and its probability; None when no light can reach `p`.
    #[inline]
    pub fn sample(&self, u: f32, p: Vec3A, n: Vec3A) -> Option<(usize, f32)> {
        let k = self.infinite.len();
        if u < k as f32 * self.p_infinite {
            let i = ((u / self.p_infinite) as usize).min(k - 1);
            return Some((self.infinite[i] as usize, self.p_infinite));
        }
        if self.nodes.is_empty() {
            return None;
        }
        let mut u = ((u - k as f32 * self.p_infinite) / self.p_tree).min(ONE_MINUS_EPS);
        let mut pmf = self.p_tree;
        let mut i = 0usize;
        loop {
            let node = &self.nodes[i];
            if node.leaf {
                if i == 0 && !(node.bounds.importance(p, n) > 0.0) {
                    return None;
                }
                return Some((node.index as usize, pmf));
            }
            let pa = self.first_share(i, p, n)?;
            if u < pa {
                u = (u / pa).min(ONE_MINUS_EPS);
                pmf *= pa;
                i += 1;
            } else {
                u = ((u - pa) / (1.0 - pa)).min(ONE_MINUS_EPS);
                pmf *= 1.0 - pa;
                i = node.index as usize;
            }
        }
    }

    /// The probability with which `sample` picks light `j` at `p`, `n`.
    #[inline]
    pub fn pmf(&self, j: usize, p: Vec3A, n: Vec3A) -> f32 {
        let trail = self.trail.get(j).copied().unwrap_or(OUTSIDE);
        if trail == OUTSIDE {
            return if self.infinite.contains(&(j as u32)) {
                self.p_infinite
            } else {
                0.0
            };
        }
        let mut pmf = self.p_tree;
        let (mut i, mut bits) = (0usize, trail);
        loop {
            let node = &self.nodes[i];
            if node.leaf {
                if i == 0 && !(node.bounds.importance(p, n) > 0.0) {
                    return 0.0;
                }
                return pmf;
            }
            let Some(pa) = self.first_share(i, p, n) else {
                return 0.0;
            };
            if bits & 1 == 0 {
                pmf *= pa;
                i += 1;
            } else {
                pmf *= 1.0 - pa;
                i = node.index as usize;
            }
            bits >>= 1;
        }
    }

    /// At interior node `i`, the probability of its first child; None
    /// when neither child can light `p`.
    #[inline]
    fn first_share(&self, i: usize, p: Vec3A, n: Vec3A) -> Option<f32> {
        let second = self.nodes[i].index as usize;
        let a = self.nodes[i + 1].bounds.importance(p, n);
        let b = self.nodes[second].bounds.importance(p, n);
        let sum = a + b;
        (sum > 0.0 && sum.is_finite()).then(|| a / sum)
    }
}

const ONE_MINUS_EPS: f32 = 1.0 - f32::EPSILON / 2.0;

/// Reorder `leaves` (two or more) into two non-empty groups by the bucket
/// split of least cost along the axis of widest centroid spread (Conty
/// Estevez & Kulla 2018, §4.4; pbrt-v4's `buildBVH`); the first group's
/// length. Coincident centroids, or past `SAH_DEPTH`, split at the median.
fn split(leaves: &mut [(u32, LightBounds)], depth: u32) -> usize {
    let n = leaves.len();
    let (mut lo, mut hi) = (Vec3A::splat(f32::INFINITY), Vec3A::splat(f32::NEG_INFINITY));
    let (mut blo, mut bhi) = (lo, hi);
    for (_, b) in leaves.iter() {
        let c = b.centroid();
        lo = lo.min(c);
        hi = hi.max(c);
        blo = blo.min(b.lo);
        bhi = bhi.max(b.hi);
    }
    let ext = bhi - blo;
    let bucket = |c: Vec3A, axis: usize| -> usize {
        let span = hi[axis] - lo[axis];
        (((c[axis] - lo[axis]) / span * BUCKETS as f32) as usize).min(BUCKETS - 1)
    };
    let mut best: Option<(f32, usize, usize)> = None;
    if depth < SAH_DEPTH {
        for axis in 0..3 {
            if !(hi[axis] > lo[axis]) {
                continue;
            }
            let mut bins: [Option<LightBounds>; BUCKETS] = [None; BUCKETS];
            for (_, b) in leaves.iter() {
                let k = bucket(b.centroid(), axis);
                bins[k] = Some(bins[k].map_or(*b, |a| LightBounds::union(&a, b)));
            }
            let join = |s: &[Option<LightBounds>]| {
                s.iter()
                    .flatten()
                    .fold(None, |acc: Option<LightBounds>, b| {
                        Some(acc.map_or(*b, |a| LightBounds::union(&a, b)))
                    })
            };
            for cut in 1..BUCKETS {
                let (Some(a), Some(b)) = (join(&bins[..cut]), join(&bins[cut..])) else {
                    continue;
                };
                let cost = a.cost(ext, axis) + b.cost(ext, axis);
                if cost.is_finite() && best.is_none_or(|(c, _, _)| cost < c) {
                    best = Some((cost, axis, cut));
                }
            }
        }
    }
    let mid = match best {
        Some((_, axis, cut)) => partition(leaves, |b| bucket(b.centroid(), axis) < cut),
        None => 0,
    };
    if mid == 0 || mid == n {
        // The median of the widest spread (by light index when coincident).
        let axis = (hi - lo).max_position();
        leaves.sort_by(|a, b| {
            a.1.centroid()[axis]
                .total_cmp(&b.1.centroid()[axis])
                .then(a.0.cmp(&b.0))
        });
        return n / 2;
    }
    mid
}

/// Move the leaves `keep` holds for to the front, in order; their count.
fn partition(leaves: &mut [(u32, LightBounds)], keep: impl Fn(&LightBounds) -> bool) -> usize {
    let mut k = 0;
    for i in 0..leaves.len() {
        if keep(&leaves[i].1) {
            leaves.swap(k, i);
            k += 1;
        }
    }
    k
}

mod swept;

#[cfg(test)]
mod tests;
