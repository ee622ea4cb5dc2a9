//! The environment light: radiance from infinitely far away, constant or a
//! lat-long map, importance-sampled by luminance × sin θ (pbrt-v4
//! ImageInfiniteLight with an equirectangular map, §12.5; the sin θ term is
//! the Jacobian of the (u, v) → direction mapping, pbrt-v3 §14.2.4).
//!
//! Layout (Mitsuba 3's `envmap`): in the light's own frame +Y is up, row 0
//! of the image looks up, θ = π·v from +Y and φ = 2π·u with
//! d = (sin φ sin θ, cos θ, −cos φ sin θ): the centre column (u = ½) looks
//! towards +Z and u = ¼ towards +X. `rotate` turns this frame into the world.
//! Texels are looked up by nearest pixel, so the sampling density is
//! exactly proportional to luminance inside each pixel.

use std::f32::consts::PI;

use glam::{Mat3A, Vec3A};

use crate::math::luminance;
use crate::scene::EnvImage;
use crate::Rgb;

/// A piecewise-constant 2D distribution over the map's pixels (pbrt-v3
/// Distribution2D: a marginal over rows, a conditional per row).
#[derive(Clone, Debug)]
pub struct EnvMap {
    width: usize,
    height: usize,
    /// Radiance per texel (already scaled).
    texels: Vec<Rgb>,
    /// Row CDF, `height + 1` entries from 0 to 1.
    row_cdf: Vec<f32>,
    /// Per-row CDFs over columns, `width + 1` entries each.
    col_cdf: Vec<f32>,
    /// pdf over [0, 1]² of texel `j·w + i`: f·w·h/Σf.
    pdf_uv: Vec<f32>,
}

#[derive(Clone, Debug)]
pub struct Environment {
    /// Constant radiance (when there is no map).
    radiance: Rgb,
    map: Option<EnvMap>,
    to_world: Mat3A,
    to_local: Mat3A,
}

/// A sampled direction towards the environment.
#[derive(Clone, Copy, Debug)]
pub struct EnvSample {
    pub wi: Vec3A,
    pub le: Rgb,
    /// Solid-angle density (0: nothing to sample).
    pub pdf: f32,
}

/// Local direction of lat-long coordinates (u, v) ∈ [0, 1]².
#[inline]
fn direction(u: f32, v: f32) -> Vec3A {
    let (sp, cp) = (2.0 * PI * u).sin_cos();
    let (st, ct) = (PI * v).sin_cos();
    Vec3A::new(sp * st, ct, -cp * st)
}

/// Lat-long coordinates of a unit local direction.
#[inline]
fn lat_long(d: Vec3A) -> (f32, f32) {
    let mut u = d.x.atan2(-d.z) * (0.5 / PI);
    if u < 0.0 {
        u += 1.0;
    }
    (u, d.y.clamp(-1.0, 1.0).acos() / PI)
}

/// The index `k` with `cdf[k] <= x < cdf[k + 1]` (skipping empty bins), and
/// the offset of `x` inside that bin in [0, 1).
#[inline]
fn sample_cdf(cdf: &[f32], x: f32) -> (usize, f32) {
    let n = cdf.len() - 1;
    // First index whose upper edge lies above x.
    let k = cdf[1..].partition_point(|&c| c <= x).min(n - 1);
    let (a, b) = (cdf[k], cdf[k + 1]);
    let d = if b > a {
        ((x - a) / (b - a)).clamp(0.0, 0.999_999)
    } else {
        0.5
    };
    (k, d)
}

/// Normalised running sums of `f` (`f.len() + 1` entries); uniform when all zero.
fn cdf_of(f: &[f64]) -> (Vec<f32>, f64) {
    let total: f64 = f.iter().sum();
    let mut out = Vec::with_capacity(f.len() + 1);
    let mut acc = 0.0;
    out.push(0.0);
    for (i, v) in f.iter().enumerate() {
        acc += v;
        out.push(if total > 0.0 {
            (acc / total) as f32
        } else {
            (i + 1) as f32 / f.len() as f32
        });
    }
    *out.last_mut().expect("one entry at least") = 1.0;
    (out, total)
}

impl EnvMap {
    pub fn new(img: &EnvImage, scale: f32) -> EnvMap {
        let (w, h) = (img.width as usize, img.height as usize);
        let texels: Vec<Rgb> = img.texels.iter().map(|t| Rgb::from(*t) * scale).collect();
        // f = luminance × sin θ at the row centre.
        let f: Vec<f64> = (0..h)
            .flat_map(|j| {
                let s = (PI * (j as f32 + 0.5) / h as f32).sin() as f64;
                texels[j * w..(j + 1) * w]
                    .iter()
                    .map(move |t| luminance(*t).max(0.0) as f64 * s)
            })
            .collect();
        let mut col_cdf = Vec::with_capacity(h * (w + 1));
        let mut rows = Vec::with_capacity(h);
        for j in 0..h {
            let (c, total) = cdf_of(&f[j * w..(j + 1) * w]);
            col_cdf.extend(c);
            rows.push(total);
        }
        let (row_cdf, total) = cdf_of(&rows);
        let norm = if total > 0.0 {
            (w * h) as f64 / total
        } else {
            0.0
        };
        let pdf_uv = f.iter().map(|v| (v * norm) as f32).collect();
        EnvMap {
            width: w,
            height: h,
            texels,
            row_cdf,
            col_cdf,
            pdf_uv,
        }
    }

    #[inline]
    fn texel_index(&self, u: f32, v: f32) -> usize {
        let i = ((u * self.width as f32) as usize).min(self.width - 1);
        let j = ((v * self.height as f32) as usize).min(self.height - 1);
        j * self.width + i
    }
}

impl Environment {
    /// A constant environment of radiance `radiance`, or `image` × `scale`;
    /// `to_world` rotates the light's frame into the world.
    pub fn new(radiance: Rgb, image: Option<&EnvImage>, scale: f32, to_world: Mat3A) -> Self {
        Environment {
            radiance: radiance * scale,
            map: image.map(|i| EnvMap::new(i, scale)),
            to_world,
            to_local: to_world.transpose(),
        }
    }

    /// Radiance arriving from world direction `d` (unit), i.e. seen along a
    /// ray travelling in direction `d`.
    #[inline]
    pub fn le(&self, d: Vec3A) -> Rgb {
        match &self.map {
            None => self.radiance,
            Some(m) => {
                let (u, v) = lat_long(self.to_local * d);
                m.texels[m.texel_index(u, v)]
            }
        }
    }

    /// Solid-angle density with which `sample` picks direction `d`.
    #[inline]
    pub fn pdf(&self, d: Vec3A) -> f32 {
        match &self.map {
            None => 0.25 / PI,
            Some(m) => {
                let l = self.to_local * d;
                let sin_theta = (1.0 - l.y * l.y).max(0.0).sqrt();
                if sin_theta == 0.0 {
                    return 0.0;
                }
                let (u, v) = lat_long(l);
                m.pdf_uv[m.texel_index(u, v)] / (2.0 * PI * PI * sin_theta)
            }
        }
    }

    /// A direction from two uniform numbers: uniform over the sphere for a
    /// constant environment, else by luminance × sin θ.
    #[inline]
    pub fn sample(&self, u: (f32, f32)) -> EnvSample {
        match &self.map {
            None => {
                let z = 1.0 - 2.0 * u.0;
                let r = (1.0 - z * z).max(0.0).sqrt();
                let (s, c) = (2.0 * PI * u.1).sin_cos();
                EnvSample {
                    wi: Vec3A::new(r * c, r * s, z),
                    le: self.radiance,
                    pdf: 0.25 / PI,
                }
            }
            Some(m) => {
                let (j, dv) = sample_cdf(&m.row_cdf, u.0);
                let row = &m.col_cdf[j * (m.width + 1)..(j + 1) * (m.width + 1)];
                let (i, du) = sample_cdf(row, u.1);
                let uu = (i as f32 + du) / m.width as f32;
                let vv = (j as f32 + dv) / m.height as f32;
                let wi = (self.to_world * direction(uu, vv)).normalize();
                // Radiance and density of the direction as `le` and `pdf`
                // see it, so light sampling and MIS agree to the last bit.
                EnvSample {
                    wi,
                    le: self.le(wi),
                    pdf: self.pdf(wi),
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampler::Sampler;

    fn map() -> EnvImage {
        // A dim sky with a bright patch and a black row: uneven on purpose.
        let (w, h) = (16u32, 8u32);
        let texels = (0..w * h)
            .map(|k| {
                let (i, j) = (k % w, k / w);
                if j == 5 {
                    [0.0; 3]
                } else if (i, j) == (3, 2) {
                    [40.0, 30.0, 20.0]
                } else {
                    [0.2 + 0.05 * i as f32, 0.3, 0.1 * j as f32]
                }
            })
            .collect();
        EnvImage {
            width: w,
            height: h,
            texels,
        }
    }

    /// ∫ f dω by a fine midpoint rule in (θ, φ) of the world frame.
    fn sphere_integral(f: impl Fn(Vec3A) -> f32) -> f64 {
        let (nt, np) = (400, 800);
        let (dt, dp) = (PI as f64 / nt as f64, 2.0 * PI as f64 / np as f64);
        let mut total = 0.0f64;
        for a in 0..nt {
            let th = (a as f64 + 0.5) * dt;
            for b in 0..np {
                let ph = (b as f64 + 0.5) * dp;
                let d = Vec3A::new(
                    (th.sin() * ph.cos()) as f32,
                    (th.sin() * ph.sin()) as f32,
                    th.cos() as f32,
                );
                total += f(d) as f64 * th.sin() * dt * dp;
            }
        }
        total
    }

    fn rotated() -> Mat3A {
        Mat3A::from_euler(glam::EulerRot::ZYX, 0.3, 1.1, -0.4)
    }

    #[test]
    fn lat_long_round_trips_and_follows_mitsuba() {
        for (u, v) in [(0.1f32, 0.2f32), (0.5, 0.5), (0.9, 0.7), (0.25, 0.5)] {
            let (a, b) = lat_long(direction(u, v));
            assert!((a - u).abs() < 1e-5 && (b - v).abs() < 1e-5, "{u} {v}");
        }
        assert!((direction(0.5, 0.5) - Vec3A::Z).length() < 1e-6);
        assert!((direction(0.25, 0.5) - Vec3A::X).length() < 1e-6);
        assert!((direction(0.0, 0.0) - Vec3A::Y).length() < 1e-6);
    }

    #[test]
    fn pdf_integrates_to_one_and_matches_samples() {
        for img in [None, Some(map())] {
            let env = Environment::new(Rgb::splat(0.7), img.as_ref(), 2.0, rotated());
            let total = sphere_integral(|d| env.pdf(d));
            assert!((total - 1.0).abs() < 0.01, "∫pdf = {total}");
            // Samples report the pdf and radiance of where they point, and the
            // estimator Le/pdf integrates the radiance over the sphere.
            let mut s = Sampler::for_domain(1, 2, 3);
            let n = 200_000;
            let mut est = 0.0f64;
            for _ in 0..n {
                let es = env.sample(s.next_2d());
                if es.pdf == 0.0 {
                    continue;
                }
                let rel = (es.pdf - env.pdf(es.wi)).abs() / es.pdf;
                assert!(rel < 1e-3, "{} vs {}", es.pdf, env.pdf(es.wi));
                assert_eq!(es.le, env.le(es.wi));
                est += luminance(es.le) as f64 / es.pdf as f64;
            }
            est /= n as f64;
            let exact = sphere_integral(|d| luminance(env.le(d)));
            assert!((est - exact).abs() < 0.01 * exact, "{est} vs {exact}");
        }
    }

    #[test]
    fn black_rows_are_never_sampled() {
        let env = Environment::new(Rgb::ZERO, Some(&map()), 1.0, Mat3A::IDENTITY);
        let mut s = Sampler::for_domain(4, 5, 6);
        for _ in 0..20_000 {
            let es = env.sample(s.next_2d());
            assert!(luminance(es.le) > 0.0 && es.pdf > 0.0);
        }
    }
}
