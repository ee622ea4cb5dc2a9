//! Octree of irradiance samples and hierarchical Mo (Jensen & Buhler 2002;
//! docs/references.md#the-lecture, "SubsurfaceOctreeNode::Mo";
//! docs/dev/conventions.md#hierarchical-evaluation). Nodes live in one arena `Vec`; children of a node are
//! contiguous, so a node is found by index and a query allocates nothing.
//! The samples near the query enter as a ratio and regression estimator (`normalise`).

use glam::Vec3A;

use super::normalise::{NearField, Sums, Term, NEAR_SPACINGS};
use crate::bssrdf::DiffusionReflectance;
use crate::math::{luminance, Bounds3};
use crate::Rgb;

/// An irradiance sample of the pre-pass (pbrt-v2's IrradiancePoint).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IrradiancePoint {
    pub p: Vec3A,
    pub n: Vec3A,
    /// Irradiance E at `p`.
    pub e: Rgb,
    /// Surface area the sample stands for.
    pub area: f32,
}

/// Points per leaf before it splits (pbrt-v2's 8).
const LEAF_SIZE: usize = 8;
/// Coincident points cannot be split; below this depth a leaf keeps them all.
const MAX_DEPTH: usize = 32;
/// Traversal stack: at most 8 pending siblings per level.
const STACK: usize = 8 * (MAX_DEPTH + 1);

#[derive(Clone, Copy, Debug)]
struct Node {
    /// The octree cell (not the points' tight box), as pbrt-v2's nodeBound.
    bounds: Bounds3,
    /// Irradiance-weighted mean position.
    p: Vec3A,
    /// Area-weighted mean irradiance, so e·area is the node's total E·A.
    e: Rgb,
    area: f32,
    /// Σ of the members' `Weight::flux`: what the cluster stands in for.
    flux: Rgb,
    /// Σ of the members' `Weight::weight` (their flux with E = 1).
    weight: Rgb,
    /// Area-weighted mean normal (shorter than 1 where members disagree).
    n: Vec3A,
    /// Leaf: points[start..start+count]; inner: nodes[start..start+count].
    start: u32,
    count: u32,
    leaf: bool,
}

/// The clustered irradiance samples of one pre-pass.
#[derive(Clone, Debug)]
pub struct IrradianceOctree {
    nodes: Vec<Node>,
    /// Points reordered so that each leaf's points are contiguous.
    points: Vec<IrradiancePoint>,
    /// Per point (same order): how it enters Mo (`soften`).
    weights: Vec<Weight>,
    /// The window of the near-field estimator; None: the plain sum.
    near: Option<NearField>,
}

/// A sample's term Rd(√(r² + s2))·flux in Mo; `weight` is the flux with
/// E = 1, the near-field estimator's kernel weight (`normalise`).
#[derive(Clone, Copy, Debug)]
struct Weight {
    s2: f32,
    flux: Rgb,
    weight: Rgb,
}

impl IrradianceOctree {
    /// Builds the tree top-down over the points' bounding box.
    pub fn build(points: Vec<IrradiancePoint>) -> Self {
        let bounds = points
            .iter()
            .fold(Bounds3::EMPTY, |b, ip| b.union_point(ip.p));
        let mut tree = IrradianceOctree {
            nodes: Vec::new(),
            points: Vec::with_capacity(points.len()),
            weights: Vec::new(),
            near: None,
        };
        if points.is_empty() {
            return tree;
        }
        tree.nodes.push(Node {
            bounds,
            p: Vec3A::ZERO,
            e: Rgb::ZERO,
            area: 0.0,
            flux: Rgb::ZERO,
            weight: Rgb::ZERO,
            n: Vec3A::ZERO,
            start: 0,
            count: 0,
            leaf: true,
        });
        tree.split(0, points, 0);
        tree.weights = tree
            .points
            .iter()
            .map(|ip| Weight {
                s2: 0.0,
                flux: ip.e * ip.area,
                weight: Rgb::splat(ip.area),
            })
            .collect();
        tree.sum_flux();
        tree
    }

    /// Each sample stands for its area, not for a point: Rd is evaluated
    /// at the distance softened by the radius of a disk of that area,
    /// √(r² + A/π), and the sample's flux is scaled so that it still exits
    /// its whole E·A·Rd_total over the surface (the softened kernel
    /// integrates to `rd_beyond(A/π)`). Where the samples are dense against
    /// the mean free path this changes nothing; where they are sparse it
    /// removes the spike of Rd near each sample (of width zr), which made
    /// Mo a pattern of bright dots on large surfaces (measured by
    /// `cargo bench --bench prepass_noise`), as Plummer softening does for
    /// the point masses of an N-body sum. The near samples then enter as a
    /// near-field estimator (`normalise`), which removes the rest of that grain.
    pub fn soften(&mut self, rd: &DiffusionReflectance) {
        self.soften_windowed(rd, NEAR_SPACINGS);
    }

    /// `soften` with the near-field estimator's window `spacings` sample
    /// spacings wide (0: none). For the bench's comparison of windows.
    pub fn soften_windowed(&mut self, rd: &DiffusionReflectance, spacings: f32) {
        let total = rd.total_reflectance();
        let norm = |s2: f32| {
            let beyond = rd.rd_beyond(s2);
            Vec3A::select(beyond.cmpgt(Vec3A::ZERO), total / beyond, Vec3A::ONE)
        };
        for (w, ip) in self.weights.iter_mut().zip(&self.points) {
            let area = ip.area.max(0.0);
            let s2 = area * std::f32::consts::FRAC_1_PI;
            let norm = norm(s2);
            *w = Weight {
                s2,
                flux: ip.e * area * norm,
                weight: area * norm,
            };
        }
        let n = self.points.len().max(1) as f64;
        let mean_area = (self
            .points
            .iter()
            .map(|ip| ip.area.max(0.0) as f64)
            .sum::<f64>()
            / n) as f32;
        self.near = NearField::new(
            rd,
            mean_area,
            norm(mean_area * std::f32::consts::FRAC_1_PI),
            spacings,
        );
        self.sum_flux();
    }

    /// Drops the near-field estimator: Mo is the plain (softened) sum again, as
    /// Jensen & Buhler 2002 sum it. For comparisons and the bench.
    pub fn plain_sum(&mut self) {
        self.near = None;
    }

    /// Node fluxes, weights and normals from the points: children always
    /// follow their parent in the arena, so one backward pass sees them first.
    fn sum_flux(&mut self) {
        for i in (0..self.nodes.len()).rev() {
            let n = self.nodes[i];
            let range = n.start as usize..(n.start + n.count) as usize;
            let (flux, weight, na) = if n.leaf {
                let w = &self.weights[range.clone()];
                let p = &self.points[range];
                (
                    w.iter().map(|w| w.flux).sum(),
                    w.iter().map(|w| w.weight).sum(),
                    p.iter().map(|ip| ip.n * ip.area).sum::<Vec3A>(),
                )
            } else {
                let c = &self.nodes[range];
                (
                    c.iter().map(|c| c.flux).sum(),
                    c.iter().map(|c| c.weight).sum(),
                    c.iter().map(|c| c.n * c.area).sum::<Vec3A>(),
                )
            };
            let node = &mut self.nodes[i];
            node.flux = flux;
            node.weight = weight;
            node.n = if n.area > 0.0 {
                na / n.area
            } else {
                Vec3A::ZERO
            };
        }
    }

    /// Fills node `ni` with `pts`: a leaf when few enough, else eight octants
    /// around the cell centre (empty ones dropped); then its cluster values.
    fn split(&mut self, ni: usize, pts: Vec<IrradiancePoint>, depth: usize) {
        let b = self.nodes[ni].bounds;
        if pts.len() <= LEAF_SIZE || depth >= MAX_DEPTH {
            let start = self.points.len() as u32;
            let count = pts.len() as u32;
            self.points.extend_from_slice(&pts);
            let node = &mut self.nodes[ni];
            node.start = start;
            node.count = count;
            node.leaf = true;
            let (p, e, area) = cluster(pts.iter().map(|ip| (ip.p, ip.e, ip.area)));
            (node.p, node.e, node.area) = (p, e, area);
            return;
        }
        let mid = b.center();
        let mut octants: [Vec<IrradiancePoint>; 8] = Default::default();
        for ip in pts {
            let o = (ip.p.x > mid.x) as usize
                | (((ip.p.y > mid.y) as usize) << 1)
                | (((ip.p.z > mid.z) as usize) << 2);
            octants[o].push(ip);
        }
        let first = self.nodes.len();
        let mut kids = Vec::new();
        for (o, v) in octants.into_iter().enumerate() {
            if v.is_empty() {
                continue;
            }
            let pick = |bit: usize, lo: f32, m: f32, hi: f32| {
                if o & bit == 0 {
                    (lo, m)
                } else {
                    (m, hi)
                }
            };
            let (x0, x1) = pick(1, b.min.x, mid.x, b.max.x);
            let (y0, y1) = pick(2, b.min.y, mid.y, b.max.y);
            let (z0, z1) = pick(4, b.min.z, mid.z, b.max.z);
            self.nodes.push(Node {
                bounds: Bounds3::new(Vec3A::new(x0, y0, z0), Vec3A::new(x1, y1, z1)),
                p: Vec3A::ZERO,
                e: Rgb::ZERO,
                area: 0.0,
                flux: Rgb::ZERO,
                weight: Rgb::ZERO,
                n: Vec3A::ZERO,
                start: 0,
                count: 0,
                leaf: true,
            });
            kids.push(v);
        }
        let count = kids.len();
        for (k, v) in kids.into_iter().enumerate() {
            self.split(first + k, v, depth + 1);
        }
        let children = &self.nodes[first..first + count];
        let (p, e, area) = cluster(children.iter().map(|c| (c.p, c.e, c.area)));
        let node = &mut self.nodes[ni];
        node.start = first as u32;
        node.count = count as u32;
        node.leaf = false;
        (node.p, node.e, node.area) = (p, e, area);
    }

    /// Mo(p) = Σ Rd(|p − pi|)·Ei·Ai with clusters standing in for their
    /// points when ΔΩ = area/|p − p̄|² < `max_error` and p is outside the
    /// cell (Jensen & Buhler 2002; pbrt-v2 SubsurfaceOctreeNode::Mo), its
    /// near part the near-field estimate (`normalise`); `n` is the surface normal at p.
    pub fn mo(&self, p: Vec3A, n: Vec3A, rd: &DiffusionReflectance, max_error: f32) -> Rgb {
        if self.nodes.is_empty() {
            return Rgb::ZERO;
        }
        let near = self.near.as_ref();
        let mut sums = Sums::new(n);
        let mut stack = [0u32; STACK];
        let mut top = 1;
        while top > 0 {
            top -= 1;
            let node = &self.nodes[stack[top] as usize];
            let d2 = node.p.distance_squared(p);
            if node.area < max_error * d2 && !node.bounds.inside(p) {
                sums.add(
                    near,
                    Term {
                        d: node.p - p,
                        k: rd.rd(d2),
                        flux: node.flux,
                        weight: node.weight,
                        e: node.e,
                        area: node.area,
                        cos: node.n.dot(n),
                    },
                );
                continue;
            }
            let range = node.start as usize..(node.start + node.count) as usize;
            if node.leaf {
                for (ip, w) in self.points[range.clone()].iter().zip(&self.weights[range]) {
                    sums.add(near, self.term(ip, w, p, n, rd));
                }
            } else {
                for c in range {
                    stack[top] = c as u32;
                    top += 1;
                }
            }
        }
        sums.finish(near)
    }

    /// Sample `ip`'s term in a query at `p` with normal `n`.
    #[inline]
    fn term(
        &self,
        ip: &IrradiancePoint,
        w: &Weight,
        p: Vec3A,
        n: Vec3A,
        rd: &DiffusionReflectance,
    ) -> Term {
        let d = ip.p - p;
        Term {
            d,
            k: rd.rd(d.length_squared() + w.s2),
            flux: w.flux,
            weight: w.weight,
            e: ip.e,
            area: ip.area,
            cos: ip.n.dot(n),
        }
    }

    /// Mo summed over every point (the reference for `mo`).
    pub fn mo_brute_force(&self, p: Vec3A, n: Vec3A, rd: &DiffusionReflectance) -> Rgb {
        let near = self.near.as_ref();
        let mut sums = Sums::new(n);
        for (ip, w) in self.points.iter().zip(&self.weights) {
            sums.add(near, self.term(ip, w, p, n, rd));
        }
        sums.finish(near)
    }

    /// The near-field window's radius R (None: the plain sum).
    pub fn near_radius(&self) -> Option<f32> {
        self.near.as_ref().map(NearField::radius)
    }

    /// The samples, in leaf order.
    pub fn points(&self) -> &[IrradiancePoint] {
        &self.points
    }

    /// Bounds of the samples (the root cell); empty for an empty tree.
    pub fn bounds(&self) -> Bounds3 {
        self.nodes.first().map_or(Bounds3::EMPTY, |n| n.bounds)
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }
}

/// Cluster values of (position, irradiance, area) members: total area,
/// area-weighted mean E, and mean position weighted by luminance(E)·area
/// (the power each member brings), falling back to area, then to the
/// plain mean when every member is dark and arealess.
fn cluster(items: impl Iterator<Item = (Vec3A, Rgb, f32)> + Clone) -> (Vec3A, Rgb, f32) {
    let (mut area, mut ea, mut pw, mut w, mut pa, mut pn, mut n) = (
        0.0f64,
        Vec3A::ZERO,
        Vec3A::ZERO,
        0.0f64,
        Vec3A::ZERO,
        Vec3A::ZERO,
        0usize,
    );
    for (p, e, a) in items {
        area += a as f64;
        ea += e * a;
        let wi = (luminance(e).max(0.0) * a) as f64;
        pw += p * wi as f32;
        w += wi;
        pa += p * a;
        pn += p;
        n += 1;
    }
    let e = if area > 0.0 {
        ea / area as f32
    } else {
        Rgb::ZERO
    };
    let p = if w > 0.0 {
        pw / w as f32
    } else if area > 0.0 {
        pa / area as f32
    } else {
        pn / n.max(1) as f32
    };
    (p, e, area as f32)
}

#[cfg(test)]
#[path = "octree_tests.rs"]
mod tests;
