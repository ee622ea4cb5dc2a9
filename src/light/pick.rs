//! Which light a vertex samples: by power among the area and emissive-mesh
//! lights (pbrt-v4's `PowerLightSampler`), uniformly otherwise. A delta or environment
//! light's power needs a scene radius that says little about the light it
//! brings to a volume, so each of those keeps the uniform share 1/n it has
//! always had, and the area lights split their joint share (k/n for k of
//! them) in proportion to their power. A scene without area lights picks
//! exactly as before. From `TREE_MIN_LIGHTS` bounded lights on, the light
//! BVH picks instead (`bvh.rs`), by what each light can bring to the
//! shading point.

use glam::Vec3A;

use super::bvh::{LightBounds, LightBvh};
use super::Light;

/// The number of bounded lights (point, spot, area, emissive mesh, with
/// power) from which the light BVH picks (benches/README.md#many-lights).
pub const TREE_MIN_LIGHTS: usize = 8;

#[derive(Clone, Debug, Default)]
pub struct LightPick {
    /// Cumulative probabilities (last 1); empty when uniform.
    cdf: Vec<f32>,
    pmf: Vec<f32>,
    /// The light BVH, which then picks alone.
    tree: Option<LightBvh>,
}

impl LightPick {
    /// The light BVH from `TREE_MIN_LIGHTS` bounded lights, else `power`.
    pub fn new(lights: &[Light]) -> LightPick {
        let bounded = lights
            .iter()
            .filter_map(LightBounds::of)
            .filter(|b| b.power() > 0.0)
            .count();
        if bounded >= TREE_MIN_LIGHTS {
            LightPick::tree(lights)
        } else {
            LightPick::power(lights)
        }
    }

    /// The light BVH over `lights`, whatever their number.
    pub fn tree(lights: &[Light]) -> LightPick {
        LightPick {
            tree: Some(LightBvh::new(lights)),
            ..LightPick::default()
        }
    }

    /// Whether the light BVH picks.
    pub fn is_tree(&self) -> bool {
        self.tree.is_some()
    }

    /// Area lights by power, the others uniformly (the picker below
    /// `TREE_MIN_LIGHTS`).
    pub fn power(lights: &[Light]) -> LightPick {
        let n = lights.len();
        let power: Vec<f32> = lights
            .iter()
            .map(|l| match l.frame() {
                Light::Area(a) => a.power(),
                Light::Mesh(m) => m.power(),
                _ => 0.0,
            })
            .collect();
        let shaped = |l: &Light| matches!(l.frame(), Light::Area(_) | Light::Mesh(_));
        let areas = lights.iter().filter(|l| shaped(l)).count();
        let total: f64 = power.iter().map(|p| *p as f64).sum();
        if areas < 2 || !(total > 0.0) || !total.is_finite() {
            return LightPick::default();
        }
        let share = areas as f64 / n as f64;
        let pmf: Vec<f32> = lights
            .iter()
            .zip(&power)
            .map(|(l, p)| {
                if shaped(l) {
                    (share * *p as f64 / total) as f32
                } else {
                    (1.0 / n as f64) as f32
                }
            })
            .collect();
        let mut acc = 0.0f64;
        let mut cdf: Vec<f32> = pmf
            .iter()
            .map(|p| {
                acc += *p as f64;
                acc as f32
            })
            .collect();
        if let Some(last) = cdf.last_mut() {
            *last = 1.0;
        }
        LightPick {
            cdf,
            pmf,
            tree: None,
        }
    }

    /// Whether every light has probability 1/n.
    #[inline]
    pub fn is_uniform(&self) -> bool {
        self.cdf.is_empty() && self.tree.is_none()
    }

    /// The light `u` picks among `n` for the point `p` of normal `nrm`
    /// (zero in a medium; only the BVH reads the two) and its
    /// probability; None when no light can reach `p` (BVH only).
    #[inline]
    pub fn sample(&self, u: f32, n: usize, p: Vec3A, nrm: Vec3A) -> Option<(usize, f32)> {
        if let Some(t) = &self.tree {
            return t.sample(u, p, nrm);
        }
        if self.cdf.is_empty() {
            let j = ((u * n as f32) as usize).min(n - 1);
            return Some((j, 1.0 / n as f32));
        }
        let j = self.cdf.partition_point(|c| *c <= u).min(n - 1);
        Some((j, self.pmf[j]))
    }

    /// The probability with which `sample` picks light `j` of `n` at `p`,
    /// `nrm`.
    #[inline]
    pub fn pmf(&self, j: usize, n: usize, p: Vec3A, nrm: Vec3A) -> f32 {
        if let Some(t) = &self.tree {
            t.pmf(j, p, nrm)
        } else if self.cdf.is_empty() {
            1.0 / n as f32
        } else {
            self.pmf[j]
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{AreaSettings, LightSettings};

    #[test]
    fn area_lights_share_by_power_and_others_keep_one_nth() {
        let rect = |i: f32| LightSettings::Rect(AreaSettings::with_radiance(i));
        let lights: Vec<Light> = [
            rect(1.0),
            rect(3.0),
            LightSettings::Point {
                position: [0.0; 3],
                intensity: [1.0; 3],
                scale: 1.0,
            },
        ]
        .iter()
        .map(Light::new)
        .collect();
        let p = LightPick::new(&lights);
        let o = Vec3A::ZERO;
        let want = [2.0 / 3.0 * 0.25, 2.0 / 3.0 * 0.75, 1.0 / 3.0];
        for (j, w) in want.iter().enumerate() {
            assert!((p.pmf(j, 3, o, o) - w).abs() < 1e-6, "{j}");
        }
        // Sampling follows the pmf.
        let mut counts = [0u32; 3];
        let m = 30000;
        for i in 0..m {
            let (j, pj) = p.sample((i as f32 + 0.5) / m as f32, 3, o, o).unwrap();
            assert_eq!(pj, p.pmf(j, 3, o, o));
            counts[j] += 1;
        }
        for j in 0..3 {
            assert!((counts[j] as f32 / m as f32 - want[j]).abs() < 1e-3);
        }
        // Without two area lights: uniform, as before.
        let q = LightPick::new(&lights[1..]);
        assert_eq!(q.sample(0.7, 2, o, o), Some((1, 0.5)));
    }
}
