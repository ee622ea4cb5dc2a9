//! A moving light's bounds over the shutter, for the light BVH.

use std::f32::consts::PI;

use glam::Vec3A;

use super::{Cone, LightBounds};
use crate::light::MovingLight;

impl Cone {
    /// The cone opened `by` radians wider.
    fn widened(self, by: f32) -> Cone {
        if !(by > 0.0) {
            return self;
        }
        let t = self.cos.clamp(-1.0, 1.0).acos() + by;
        if t >= PI {
            return Cone::SPHERE;
        }
        Cone {
            w: self.w,
            cos: t.cos(),
        }
    }
}

/// The bounds of a moving light over its shutter: its bounds at
/// `MovingLight::sweep_times` joined (power: the largest), the box widened
/// by the farthest a corner of its box at the frame moves between two of
/// those times, the cone by the most its axis turns between them, so the
/// pose between samples stays inside (as a moving mesh's swept box,
/// `accel::moving`).
pub(super) fn bounds(m: &MovingLight) -> Option<LightBounds> {
    let b0 = LightBounds::of(&m.frame)?;
    let corners = crate::math::Bounds3::new(b0.lo, b0.hi).corners();
    let mut out: Option<LightBounds> = None;
    let mut prev: Option<(glam::Affine3A, Cone)> = None;
    let (mut pad, mut turn) = (0.0f32, 0.0f32);
    for t in m.sweep_times() {
        let b = LightBounds::of(&m.at(t))?;
        let w = m.carry(t);
        if let Some((pw, pc)) = prev {
            for c in &corners {
                pad = pad.max((w.transform_point3a(*c) - pw.transform_point3a(*c)).length());
            }
            turn = turn.max(pc.w.dot(b.cone.w).clamp(-1.0, 1.0).acos());
        }
        prev = Some((w, b.cone));
        out = Some(match out {
            None => b,
            Some(o) => LightBounds {
                lo: o.lo.min(b.lo),
                hi: o.hi.max(b.hi),
                cone: Cone::union(o.cone, b.cone),
                cos_e: o.cos_e.min(b.cos_e),
                phi: o.phi.max(b.phi),
                two_sided: o.two_sided || b.two_sided,
            },
        });
    }
    let mut o = out?;
    o.lo -= Vec3A::splat(pad);
    o.hi += Vec3A::splat(pad);
    o.cone = o.cone.widened(turn);
    Some(o)
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use glam::{Affine3A, Quat, Vec3};

    use super::*;
    use crate::light::Light;
    use crate::scene::{AreaSettings, LightSettings};

    #[test]
    fn a_turning_rect_stays_inside_its_bounds_and_lights_every_point_it_reaches() {
        // A 2 × 1 rect facing −y, carried 6 units along x while it turns
        // 120° about z and 90° about x over the shutter.
        let mut a = AreaSettings::with_radiance(1.0);
        a.size = Some([2.0, 1.0]);
        a.transform.rotate = Some([90.0, 0.0, 0.0]);
        let s = LightSettings::Rect(a.clone());
        let local = a.transform.to_affine("t").unwrap();
        let keys = vec![
            (0.0, Affine3A::IDENTITY),
            (
                1.0,
                Affine3A::from_rotation_translation(
                    Quat::from_rotation_z(2.1) * Quat::from_rotation_x(1.57),
                    Vec3::new(6.0, 0.0, 0.0),
                ),
            ),
        ];
        let pose = crate::light::motion::AreaPose {
            kind: crate::light::shape_kind(&s).unwrap(),
            local,
            normalize: false,
        };
        let m = MovingLight::new(Light::new(&s), &keys, Some(pose), (0.0, 1.0)).unwrap();
        let b = bounds(&m).unwrap();
        for i in 0..=500 {
            let t = i as f32 / 500.0;
            let Light::Area(at) = m.at(t) else {
                panic!("an area light")
            };
            let crate::light::area::Shape::Rect { p0, ex, ey, n } = at.shape else {
                panic!("a rect")
            };
            for c in [p0, p0 + ex, p0 + ey, p0 + ex + ey] {
                let inside = c.cmpge(b.lo - 1e-4).all() && c.cmple(b.hi + 1e-4).all();
                assert!(inside, "t = {t}: {c} outside {:?}..{:?}", b.lo, b.hi);
            }
            // A point in front of the rect at t gets light: the bounds'
            // importance there is not 0.
            let front = p0 + 0.5 * (ex + ey) + n * 3.0;
            assert!(b.importance(front, Vec3A::ZERO) > 0.0, "t = {t}");
        }
        // The tree takes it as it takes a still light.
        let tree = crate::light::LightBvh::new(&[Light::Moving(Arc::new(m))]);
        assert_eq!(tree.leaves(), 1);
    }
}
