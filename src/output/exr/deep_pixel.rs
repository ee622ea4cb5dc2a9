//! One deep pixel: OpenEXR's rules for splitting, merging and tidying
//! samples, and `DeepPixel`, the per-pixel accumulator the renderer feeds
//! ray by ray.
//!
//! Semantics from "Interpreting OpenEXR Deep Pixels" (openexr
//! `website/InterpretingDeepPixels.rst`): a sample covers `[Z, ZBack)` (a
//! point when `ZBack <= Z`) with premultiplied colour `c` and alpha `α`;
//! inside a volume sample opacity grows as `1 − (1 − α)^x` over the depth
//! fraction `x` ("One Sample"); "Splitting a Volume Sample", "Merging
//! Overlapping Samples" and "Making an Image Tidy" give the operations below.
//!
//! **Across rays.** Those rules combine samples that share the whole pixel
//! (two media interleaved along one ray). A pixel's camera rays each cover a
//! part of it instead, so `DeepPixel` keeps each ray's *visible*
//! contribution: per depth interval the colour and coverage it adds to the
//! flat pixel, `w·T·c` and `w·T·α` (`T` the ray's transmittance in front,
//! `w` its filter weight). Those add across rays; where intervals of two rays
//! partly overlap they are split at each other's ends with the rule above
//! (using the interval's own alpha, coverage ÷ remaining transmittance). At
//! the end each interval becomes one OpenEXR sample, `α = coverage / T`,
//! `c = colour / T`, with `T` the pixel's remaining transmittance. Merging
//! neighbours down to `max_samples` sums them, so flattening the written
//! pixel gives the weighted mean of the rays' flattened colours and alphas,
//! the flat beauty and alpha, up to rounding.

use crate::Rgb;

/// One deep sample: premultiplied colour and alpha over `[z, z_back)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DeepSample {
    pub z: f32,
    pub z_back: f32,
    pub color: Rgb,
    pub alpha: f32,
}

impl DeepSample {
    /// A surface hit at `z`.
    pub fn point(z: f32, color: Rgb, alpha: f32) -> Self {
        DeepSample {
            z,
            z_back: z,
            color,
            alpha,
        }
    }

    /// A medium segment `[z, z_back)`.
    pub fn volume(z: f32, z_back: f32, color: Rgb, alpha: f32) -> Self {
        DeepSample {
            z,
            z_back: z_back.max(z),
            color,
            alpha,
        }
    }

    pub fn is_point(&self) -> bool {
        self.z_back <= self.z
    }
}

fn by_depth(a: &DeepSample, b: &DeepSample) -> std::cmp::Ordering {
    a.z.total_cmp(&b.z).then(a.z_back.total_cmp(&b.z_back))
}

/// The share of a volume sample's alpha (and colour) in front of depth
/// fraction `x`: `α(x)/α` with `α(x) = 1 − (1 − α)^x` ("One Sample"), in
/// the `expm1`/`log1p` form so thin samples keep their precision; `x` for
/// a transparent sample (the formula's limit), 1 for an opaque one.
fn front_share(alpha: f64, x: f64) -> f64 {
    if alpha <= 0.0 {
        x
    } else if alpha >= 1.0 {
        1.0
    } else {
        -(x * (-alpha).ln_1p()).exp_m1() / alpha
    }
}

fn depth_fraction(z: f32, z_back: f32, at: f32) -> f64 {
    ((at as f64 - z as f64) / (z_back as f64 - z as f64)).clamp(0.0, 1.0)
}

/// "Splitting a Volume Sample" at `at` (`z < at < z_back`): the front keeps
/// `α(at)`, the back `α` over the rest, and front over back is the original.
pub fn split(s: &DeepSample, at: f32) -> (DeepSample, DeepSample) {
    let x = depth_fraction(s.z, s.z_back, at);
    let a = (s.alpha as f64).clamp(0.0, 1.0);
    let (sf, sb) = (front_share(a, x), front_share(a, 1.0 - x));
    let front = DeepSample {
        z: s.z,
        z_back: at,
        color: s.color * sf as f32,
        alpha: (a * sf) as f32,
    };
    let back = DeepSample {
        z: at,
        z_back: s.z_back,
        color: s.color * sb as f32,
        alpha: (a * sb) as f32,
    };
    (front, back)
}

/// "Merging Overlapping Samples": two samples with the same front and back.
/// Alpha combines as `1 − (1−α₁)(1−α₂)`; colour weighs each sample by its
/// optical depth `u = −ln(1−α)`, so merging is associative.
pub fn merge_coincident(p: &DeepSample, q: &DeepSample) -> DeepSample {
    let (a1, a2) = (
        (p.alpha as f64).clamp(0.0, 1.0),
        (q.alpha as f64).clamp(0.0, 1.0),
    );
    let alpha = a1 + a2 - a1 * a2;
    let color = match (a1 >= 1.0, a2 >= 1.0) {
        (true, true) => (p.color + q.color) * 0.5,
        (true, false) => p.color,
        (false, true) => q.color,
        (false, false) => {
            // v = u/α (→ 1 as α → 0), w = α_new/(u₁+u₂) (1 when both are 0).
            let u = |a: f64| -(-a).ln_1p();
            let v = |a: f64| if a > 0.0 { u(a) / a } else { 1.0 };
            let us = u(a1) + u(a2);
            let w = if us > 0.0 { alpha / us } else { 1.0 };
            (p.color * (v(a1) * w) as f32) + (q.color * (v(a2) * w) as f32)
        }
    };
    DeepSample {
        z: p.z,
        z_back: p.z_back,
        color,
        alpha: alpha as f32,
    }
}

/// Sorted and non-overlapping ("Sorted, Non-Overlapping and Tidy Images").
/// For a sorted list neighbours suffice: a volume must end by the next
/// front; two points must not share a depth.
pub fn is_tidy(s: &[DeepSample]) -> bool {
    s.windows(2).all(|w| {
        by_depth(&w[0], &w[1]).is_le()
            && if w[0].is_point() {
                w[1].z > w[0].z || !w[1].is_point()
            } else {
                w[0].z_back <= w[1].z
            }
    })
}

/// "Making an Image Tidy": sort, split volume samples at every other
/// sample's front and back inside them, merge coincident samples.
/// `scratch` holds the pieces (reused, so no allocation once warm).
pub fn tidy(samples: &mut Vec<DeepSample>, scratch: &mut Vec<DeepSample>, cuts: &mut Vec<f32>) {
    for s in samples.iter_mut() {
        s.z_back = s.z_back.max(s.z);
    }
    samples.sort_by(by_depth);
    if is_tidy(samples) {
        return;
    }
    cuts.clear();
    for s in samples.iter() {
        cuts.push(s.z);
        cuts.push(s.z_back);
    }
    cuts.sort_by(f32::total_cmp);
    cuts.dedup();
    scratch.clear();
    for s in samples.iter() {
        let mut rest = *s;
        if !rest.is_point() {
            let first = cuts.partition_point(|&c| c <= rest.z);
            for &c in &cuts[first..] {
                if c >= rest.z_back {
                    break;
                }
                let (f, b) = split(&rest, c);
                scratch.push(f);
                rest = b;
            }
        }
        scratch.push(rest);
    }
    scratch.sort_by(by_depth);
    samples.clear();
    for p in scratch.iter() {
        match samples.last_mut() {
            Some(l) if l.z == p.z && l.z_back == p.z_back => *l = merge_coincident(l, p),
            _ => samples.push(*p),
        }
    }
}

/// Composite tidy samples front to back ("Flattening an Image"): premultiplied
/// `over`, `c += (1 − A)·cᵢ`, `A += (1 − A)·αᵢ`.
pub fn flatten(samples: &[DeepSample]) -> (Rgb, f32) {
    let (mut c, mut a) = (Rgb::ZERO, 0.0f32);
    for s in samples {
        c += s.color * (1.0 - a);
        a += (1.0 - a) * s.alpha;
    }
    (c, a)
}

/// A depth interval's visible contribution, in weight units (module doc).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Visible {
    z: f32,
    z_back: f32,
    color: Rgb,
    cover: f32,
}

impl Visible {
    fn is_point(&self) -> bool {
        self.z_back <= self.z
    }

    /// Split a volume interval at `at`; `t` is the transmittance left in
    /// front of it in its own list, so `cover / t` is its own alpha.
    fn split(&self, at: f32, t: f64) -> (Visible, Visible) {
        let alpha = if t > 0.0 {
            (self.cover as f64 / t).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let share = front_share(alpha, depth_fraction(self.z, self.z_back, at)) as f32;
        let (fc, fa) = (self.color * share, self.cover * share);
        let front = Visible {
            z: self.z,
            z_back: at,
            color: fc,
            cover: fa,
        };
        let back = Visible {
            z: at,
            z_back: self.z_back,
            color: self.color - fc,
            cover: (self.cover - fa).max(0.0),
        };
        (front, back)
    }

    fn add(&self, o: &Visible) -> Visible {
        Visible {
            z: self.z,
            z_back: self.z_back.max(o.z_back),
            color: self.color + o.color,
            cover: self.cover + o.cover,
        }
    }
}

/// Tidy samples of one ray (weight `w`) → visible intervals.
fn to_visible(samples: &[DeepSample], w: f64, out: &mut Vec<Visible>) {
    out.clear();
    let mut t = w;
    for s in samples {
        let a = (s.alpha as f64).clamp(0.0, 1.0);
        out.push(Visible {
            z: s.z,
            z_back: s.z_back,
            color: s.color * t as f32,
            cover: (t * a) as f32,
        });
        t -= t * a;
    }
}

/// Visible intervals of total weight `w` → tidy OpenEXR samples (appended).
/// Intervals behind an opaque one carry nothing and are left out.
fn from_visible(vis: &[Visible], w: f64, out: &mut Vec<DeepSample>) {
    let mut t = w;
    for v in vis {
        if t <= w * 1e-9 {
            break;
        }
        out.push(DeepSample {
            z: v.z,
            z_back: v.z_back,
            color: v.color / t as f32,
            alpha: (v.cover as f64 / t).clamp(0.0, 1.0) as f32,
        });
        t -= v.cover as f64;
    }
}

/// Overlay two sorted, non-overlapping interval lists (total weights `wa`,
/// `wb`) into one: partial overlaps are split, coincident pieces summed.
fn overlay(a: &[Visible], wa: f64, b: &[Visible], wb: f64, out: &mut Vec<Visible>) {
    out.clear();
    let (mut ia, mut ib) = (0, 0);
    let (mut ca, mut cb) = (a.first().copied(), b.first().copied());
    let (mut ta, mut tb) = (wa, wb);
    loop {
        match (ca, cb) {
            (None, None) => break,
            (Some(x), None) => {
                out.push(x);
                ia += 1;
                ca = a.get(ia).copied();
            }
            (None, Some(y)) => {
                out.push(y);
                ib += 1;
                cb = b.get(ib).copied();
            }
            (Some(x), Some(y)) if x.z < y.z || y.z < x.z => {
                // The front one goes out whole, or up to the other's front.
                let (front, other_z, t) = if x.z < y.z {
                    (x, y.z, &mut ta)
                } else {
                    (y, x.z, &mut tb)
                };
                let (emit, rest) = if front.z_back <= other_z {
                    (front, None)
                } else {
                    let (f, r) = front.split(other_z, *t);
                    (f, Some(r))
                };
                out.push(emit);
                *t -= emit.cover as f64;
                if x.z < y.z {
                    ca = rest.or_else(|| {
                        ia += 1;
                        a.get(ia).copied()
                    });
                } else {
                    cb = rest.or_else(|| {
                        ib += 1;
                        b.get(ib).copied()
                    });
                }
            }
            (Some(x), Some(y)) => {
                // Same front: a point sorts before a volume; two points, or
                // the common front part of two volumes, add up.
                let (take_x, take_y, end) = match (x.is_point(), y.is_point()) {
                    (true, true) => (true, true, x.z),
                    (true, false) => (true, false, x.z),
                    (false, true) => (false, true, y.z),
                    (false, false) => (true, true, x.z_back.min(y.z_back)),
                };
                // The piece of `c` up to `end`, and what is left of it.
                let cut = |c: Visible, t: &mut f64| {
                    let (piece, rest) = if c.z_back <= end {
                        (c, None)
                    } else {
                        let (f, r) = c.split(end, *t);
                        (f, Some(r))
                    };
                    *t -= piece.cover as f64;
                    (piece, rest)
                };
                let mut piece: Option<Visible> = None;
                if take_x {
                    let (p, rest) = cut(x, &mut ta);
                    piece = Some(p);
                    ca = rest.or_else(|| {
                        ia += 1;
                        a.get(ia).copied()
                    });
                }
                if take_y {
                    let (q, rest) = cut(y, &mut tb);
                    piece = Some(piece.map_or(q, |p| p.add(&q)));
                    cb = rest.or_else(|| {
                        ib += 1;
                        b.get(ib).copied()
                    });
                }
                out.push(piece.expect("one list has a sample at the front"));
            }
        }
    }
}

/// Merge neighbours until at most `k` intervals remain. Empty intervals go
/// first; the rest are grouped by equal shares of coverage plus brightness
/// (each normalised), so depth detail stays where the pixel gains most.
/// Merged intervals sum, which keeps the flattened pixel exact.
fn reduce(vis: &mut Vec<Visible>, k: usize) {
    if vis.len() <= k {
        return;
    }
    vis.retain(|v| v.cover > 0.0 || v.color != Rgb::ZERO);
    if vis.len() <= k {
        return;
    }
    let lum = |v: &Visible| crate::math::luminance(v.color).abs() as f64;
    let (sc, sl) = vis.iter().fold((0.0f64, 0.0f64), |(c, l), v| {
        (c + v.cover as f64, l + lum(v))
    });
    let m = |v: &Visible| {
        let c = if sc > 0.0 { v.cover as f64 / sc } else { 0.0 };
        let l = if sl > 0.0 { lum(v) / sl } else { 0.0 };
        c + l
    };
    let total: f64 = vis.iter().map(m).sum();
    let mut cum = 0.0;
    let mut out = 0;
    let mut group = usize::MAX;
    for i in 0..vis.len() {
        let mi = m(&vis[i]);
        let g = (((cum + 0.5 * mi) / total * k as f64) as usize).min(k - 1);
        cum += mi;
        if g == group {
            vis[out - 1] = vis[out - 1].add(&vis[i]);
        } else {
            vis[out] = vis[i];
            out += 1;
            group = g;
        }
    }
    vis.truncate(out);
}

/// The per-pixel deep accumulator: feed each camera ray's segments with
/// `push`, close the ray with `end_ray(weight)`, and take the pixel's tidy
/// samples (at most `max_samples`) with `finish`. Buffers are sized once,
/// so a renderer keeps one per worker and reuses it for every pixel with no
/// allocation per sample.
#[derive(Clone, Debug)]
pub struct DeepPixel {
    max_samples: usize,
    ray: Vec<DeepSample>,
    scratch: Vec<DeepSample>,
    cuts: Vec<f32>,
    ray_vis: Vec<Visible>,
    acc: Vec<Visible>,
    next: Vec<Visible>,
    weight: f64,
}

impl DeepPixel {
    /// `max_samples` ≥ 1 (the scene's `deep_samples`, 32 by default).
    pub fn new(max_samples: usize) -> Self {
        let k = max_samples.max(1);
        let (ray_cap, acc_cap) = (Self::ray_cap(k), Self::acc_cap(k));
        DeepPixel {
            max_samples: k,
            ray: Vec::with_capacity(ray_cap + 1),
            scratch: Vec::with_capacity(2 * ray_cap + 2),
            cuts: Vec::with_capacity(2 * ray_cap + 2),
            ray_vis: Vec::with_capacity(ray_cap + 1),
            acc: Vec::with_capacity(2 * (acc_cap + ray_cap) + 2),
            next: Vec::with_capacity(2 * (acc_cap + ray_cap) + 2),
            weight: 0.0,
        }
    }

    /// Segments one ray keeps before it merges its own (a long march).
    fn ray_cap(k: usize) -> usize {
        (4 * k).max(64)
    }

    /// Intervals the pixel keeps between rays before merging.
    fn acc_cap(k: usize) -> usize {
        4 * k
    }

    /// One segment of the current ray, in OpenEXR terms: its own
    /// premultiplied colour and alpha, as if alone in the pixel. Segments
    /// may come in any order and overlap; `end_ray` tidies them. A segment
    /// with a non-finite depth is skipped (it has no place in the pixel).
    pub fn push(&mut self, s: DeepSample) {
        if !(s.z.is_finite() && s.z_back.is_finite()) {
            return;
        }
        if self.ray.len() == Self::ray_cap(self.max_samples) {
            tidy(&mut self.ray, &mut self.scratch, &mut self.cuts);
            to_visible(&self.ray, 1.0, &mut self.ray_vis);
            reduce(&mut self.ray_vis, Self::ray_cap(self.max_samples) / 2);
            self.ray.clear();
            from_visible(&self.ray_vis, 1.0, &mut self.ray);
        }
        self.ray.push(s);
    }

    /// Close the current ray; `weight` is its filter weight (1 per sample
    /// for murk's box filter). A ray that pushed nothing (a miss) still
    /// counts: it lowers the pixel's coverage.
    pub fn end_ray(&mut self, weight: f32) {
        let w = weight.max(0.0) as f64;
        tidy(&mut self.ray, &mut self.scratch, &mut self.cuts);
        to_visible(&self.ray, w, &mut self.ray_vis);
        self.ray.clear();
        overlay(&self.acc, self.weight, &self.ray_vis, w, &mut self.next);
        std::mem::swap(&mut self.acc, &mut self.next);
        self.weight += w;
        if self.acc.len() > Self::acc_cap(self.max_samples) {
            reduce(&mut self.acc, 2 * self.max_samples);
        }
    }

    /// Append the pixel's tidy samples to `out` and reset for the next pixel.
    pub fn finish(&mut self, out: &mut Vec<DeepSample>) {
        if !self.ray.is_empty() {
            self.end_ray(1.0);
        }
        reduce(&mut self.acc, self.max_samples);
        if self.weight > 0.0 {
            from_visible(&self.acc, self.weight, out);
        }
        self.acc.clear();
        self.weight = 0.0;
    }
}
