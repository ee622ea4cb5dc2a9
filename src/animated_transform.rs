//! pbrt's AnimatedTransform: keyframed affine maps interpolated per sample
//! time (Pharr, Jakob and Humphreys, PBR 3rd ed. §2.9.3–2.9.4,
//! docs/references.md). Each key is decomposed once into translation T,
//! rotation R (a unit quaternion) and scale-and-shear S with M = T·R·S,
//! R·S the polar decomposition of M's linear part; a time between two keys
//! lerps T and S and slerps R, so a spinning object keeps its size, which
//! lerping matrices would not (docs/dev/conventions.md#shutter).

use glam::{Affine3A, DMat3, Mat3A, Quat, Vec3A};

/// One key, decomposed (`decompose`).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Key {
    t: f32,
    translation: Vec3A,
    rotation: Quat,
    scale: Mat3A,
}

/// Half the interval (frames) a motion's rate is differenced over: short
/// against a shutter's keys, long enough that f32 positions resolve it.
pub const RATE_STEP: f32 = 1.0 / 32.0;

/// Keyframed object → world maps, interpolated at any time; times before
/// the first key hold it, as do times after the last.
#[derive(Clone, Debug, PartialEq)]
pub struct AnimatedTransform {
    keys: Vec<Key>,
}

/// The polar decomposition of `m`'s linear part, M = R·S with R a rotation
/// and S symmetric: Higham's iteration R ← (R + R⁻ᵀ)/2 from R = M, as
/// pbrt's AnimatedTransform::Decompose (in f64: it converges to 1e-12 in a
/// handful of steps for any non-singular M). A mirror (det < 0) goes into S
/// (R·S = (−R)·(−S)), so R is always a proper rotation.
pub fn decompose(m: &Affine3A) -> (Vec3A, Quat, Mat3A) {
    let linear = m.matrix3.as_dmat3();
    let mut r = linear;
    for _ in 0..100 {
        let next = (r + r.inverse().transpose()) * 0.5;
        let change = (next - r)
            .to_cols_array()
            .iter()
            .map(|x| x.abs())
            .fold(0.0, f64::max);
        r = next;
        if change < 1e-12 {
            break;
        }
    }
    if r.determinant() < 0.0 {
        r = -r;
    }
    let s: DMat3 = r.transpose() * linear;
    let rotation = glam::DQuat::from_mat3(&r).normalize().as_quat();
    (m.translation, rotation, Mat3A::from(s.as_mat3()))
}

impl AnimatedTransform {
    /// The motion through `keys` (time, object → world), sorted by time; None
    /// when there is no motion (fewer than two keys, or all keys equal), so a
    /// static object keeps its one matrix and pays nothing per sample.
    pub fn new(keys: &[(f32, Affine3A)]) -> Option<AnimatedTransform> {
        let (_, first) = keys.first()?;
        if keys.iter().all(|(_, m)| m == first) {
            return None;
        }
        let mut out: Vec<Key> = Vec::with_capacity(keys.len());
        for &(t, m) in keys {
            let (translation, mut rotation, scale) = decompose(&m);
            // The shorter arc: q and −q are the same rotation (pbrt flips
            // the second quaternion of each pair the same way).
            if let Some(prev) = out.last() {
                if prev.rotation.dot(rotation) < 0.0 {
                    rotation = -rotation;
                }
            }
            out.push(Key {
                t,
                translation,
                rotation,
                scale,
            });
        }
        Some(AnimatedTransform { keys: out })
    }

    /// The first and last key times.
    pub fn time_range(&self) -> (f32, f32) {
        (self.keys[0].t, self.keys[self.keys.len() - 1].t)
    }

    /// The times a bound over `[open, close]` is taken at: `samples` + 1
    /// evenly across it and, inside it, the first and last keys and the
    /// frame (t = 0), sorted.
    pub fn sweep_times(&self, open: f32, close: f32, samples: usize) -> Vec<f32> {
        let (k0, k1) = self.time_range();
        let mut times: Vec<f32> = (0..=samples)
            .map(|i| open + (close - open) * i as f32 / samples as f32)
            .chain(
                [k0, k1, 0.0]
                    .into_iter()
                    .filter(|t| *t > open && *t < close),
            )
            .collect();
        times.sort_by(f32::total_cmp);
        times
    }

    /// The times (a, b) around `t` over which a rate at `t` is differenced:
    /// t ± `RATE_STEP`, kept within the keys while `t` is (past them the
    /// map holds, and its rate is 0 either way).
    pub fn rate_window(&self, t: f32) -> (f32, f32) {
        let (k0, k1) = self.time_range();
        let (a, b) = (t - RATE_STEP, t + RATE_STEP);
        if t < k0 || t > k1 {
            return (a, b);
        }
        (a.max(k0), b.min(k1))
    }

    /// The object → world map at time `t`.
    #[inline]
    pub fn at(&self, t: f32) -> Affine3A {
        let k = &self.keys;
        // Keys are few (a shutter's worth): a linear scan beats a search.
        let i = k[1..k.len() - 1]
            .iter()
            .take_while(|key| key.t <= t)
            .count();
        let (a, b) = (&k[i], &k[i + 1]);
        let u = ((t - a.t) / (b.t - a.t)).clamp(0.0, 1.0);
        let translation = a.translation.lerp(b.translation, u);
        let rotation = a.rotation.slerp(b.rotation, u);
        let scale = a.scale * (1.0 - u) + b.scale * u;
        Affine3A {
            matrix3: Mat3A::from_quat(rotation) * scale,
            translation,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    fn close(a: &Affine3A, b: &Affine3A, tol: f32) -> bool {
        a.abs_diff_eq(*b, tol)
    }

    #[test]
    fn decompose_recomposes_and_keeps_rotation_proper() {
        let shear = Affine3A::from_mat3(glam::Mat3::from_cols(
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.4, 1.0, 0.0),
            Vec3::new(0.0, 0.0, 1.0),
        ));
        let mirror = Affine3A::from_scale(Vec3::new(-1.0, 2.0, 1.0));
        for m in [
            Affine3A::from_scale_rotation_translation(
                Vec3::new(2.0, 0.5, 3.0),
                Quat::from_euler(glam::EulerRot::ZYX, 0.3, -1.1, 2.0),
                Vec3::new(1.0, -2.0, 5.0),
            ),
            Affine3A::from_rotation_y(1.0) * shear,
            mirror * Affine3A::from_rotation_z(0.7),
        ] {
            let (t, r, s) = decompose(&m);
            let back = Affine3A {
                matrix3: Mat3A::from_quat(r) * s,
                translation: t,
            };
            assert!(close(&back, &m, 1e-5), "{back:?} vs {m:?}");
            assert!(Mat3A::from_quat(r).determinant() > 0.0);
            // S is symmetric.
            assert!(s.transpose().abs_diff_eq(s, 1e-5), "{s:?}");
        }
    }

    #[test]
    fn keys_are_hit_exactly_and_held_outside_the_range() {
        let a = Affine3A::from_translation(Vec3::new(0.0, 1.0, 0.0));
        let b = Affine3A::from_scale_rotation_translation(
            Vec3::splat(2.0),
            Quat::from_rotation_z(1.0),
            Vec3::new(4.0, 0.0, 0.0),
        );
        let m = AnimatedTransform::new(&[(-0.5, a), (0.5, b)]).unwrap();
        assert_eq!(m.time_range(), (-0.5, 0.5));
        for (t, want) in [(-0.5, a), (-3.0, a), (0.5, b), (9.0, b)] {
            assert!(close(&m.at(t), &want, 1e-5), "t = {t}");
        }
        let mid = m.at(0.0);
        assert!(mid.translation.abs_diff_eq(Vec3A::new(2.0, 0.5, 0.0), 1e-5));
    }

    #[test]
    fn rotation_slerps_at_constant_speed_and_keeps_its_size() {
        // A quarter turn about z: lerping matrices would shrink the
        // midpoint by cos 45°; slerp turns it by exactly 45°.
        let a = Affine3A::IDENTITY;
        let b = Affine3A::from_rotation_z(std::f32::consts::FRAC_PI_2);
        let m = AnimatedTransform::new(&[(0.0, a), (1.0, b)]).unwrap();
        for u in [0.25f32, 0.5, 0.8] {
            let x = m.at(u).transform_vector3a(Vec3A::X);
            let want = Vec3A::new(
                (u * std::f32::consts::FRAC_PI_2).cos(),
                (u * std::f32::consts::FRAC_PI_2).sin(),
                0.0,
            );
            assert!(x.abs_diff_eq(want, 1e-5), "u = {u}: {x}");
        }
    }

    #[test]
    fn three_keys_interpolate_piecewise_and_equal_keys_are_static() {
        let k = |x: f32| Affine3A::from_translation(Vec3::new(x, 0.0, 0.0));
        let m = AnimatedTransform::new(&[(0.0, k(0.0)), (1.0, k(1.0)), (2.0, k(5.0))]).unwrap();
        assert!((m.at(0.5).translation.x - 0.5).abs() < 1e-6);
        assert!((m.at(1.5).translation.x - 3.0).abs() < 1e-6);
        assert_eq!(
            AnimatedTransform::new(&[(0.0, k(2.0)), (1.0, k(2.0))]),
            None
        );
        assert_eq!(AnimatedTransform::new(&[(0.0, k(2.0))]), None);
    }
}
