//! Moving lights: a light under keyframed transforms (pbrt's lights placed
//! by an AnimatedTransform, PBR 3rd ed. §2.9.3–2.9.4, docs/references.md).
//! The light is kept in its pose at the frame; a sample at time t takes it
//! carried by W(t) = M(t)·M(0)⁻¹ (M the keys' object → world map,
//! interpolated as `animated_transform` does), so each light sample sees
//! the light where it is at the camera sample's time
//! (docs/dev/conventions.md#shutter). A still light never becomes one of
//! these: it costs nothing and renders as before.

use glam::{Affine3A, Vec3A};

use super::area::{Shape, ShapeKind};
use super::Light;
use crate::animated_transform::AnimatedTransform;

/// An area light's shape, rebuilt at each time from the keys (exact under
/// any affine map the shape takes, as `Shape::new` places it at the frame).
#[derive(Clone, Copy, Debug)]
pub struct AreaPose {
    pub kind: ShapeKind,
    /// The shape's local → world map at the frame.
    pub local: Affine3A,
    /// UsdLux `normalize`: the radiance is divided by the area, so it
    /// changes as the light scales.
    pub normalize: bool,
}

/// A light that moves over the shutter.
#[derive(Clone, Debug)]
pub struct MovingLight {
    /// The light in its pose at the frame (what the still parts of the
    /// render, the dipole's pre-pass, see).
    pub frame: Light,
    motion: AnimatedTransform,
    /// M(0)⁻¹: world at the frame → the light's object space.
    frame_inv: Affine3A,
    area: Option<AreaPose>,
    /// The shutter (frames from the frame) its bounds cover.
    pub shutter: (f32, f32),
}

/// Samples across the shutter a moving light's bounds are taken at (the
/// keys besides), as a moving mesh's swept box is.
pub const SWEEP_SAMPLES: usize = 64;

impl MovingLight {
    /// `frame` moved by `keys` over `shutter`; None when the keys do not
    /// move it (it stays a still light).
    pub fn new(
        frame: Light,
        keys: &[(f32, Affine3A)],
        area: Option<AreaPose>,
        shutter: (f32, f32),
    ) -> Option<MovingLight> {
        let motion = AnimatedTransform::new(keys)?;
        let frame_inv = motion.at(0.0).inverse();
        frame_inv.is_finite().then_some(MovingLight {
            frame,
            motion,
            frame_inv,
            area,
            shutter,
        })
    }

    /// W(t): world at the frame → world at `time` (frames from the frame).
    #[inline]
    pub fn carry(&self, time: f32) -> Affine3A {
        self.motion.at(time) * self.frame_inv
    }

    /// The times its bounds are taken at: `SWEEP_SAMPLES` + 1 across the
    /// shutter and the keys inside, sorted.
    pub fn sweep_times(&self) -> Vec<f32> {
        let (open, close) = self.shutter;
        self.motion.sweep_times(open, close, SWEEP_SAMPLES)
    }

    /// The light at `time`.
    #[inline(never)]
    pub fn at(&self, time: f32) -> Light {
        let w = self.carry(time);
        let dir = |d: Vec3A| (w.matrix3 * d).normalize_or(d);
        match &self.frame {
            Light::Point { position, i } => Light::Point {
                position: w.transform_point3a(*position),
                i: *i,
            },
            Light::Spot {
                position,
                axis,
                i,
                cos_total,
                cos_falloff_start,
            } => Light::Spot {
                position: w.transform_point3a(*position),
                axis: dir(*axis),
                i: *i,
                cos_total: *cos_total,
                cos_falloff_start: *cos_falloff_start,
            },
            Light::Distant { direction, l } => Light::Distant {
                direction: dir(*direction),
                l: *l,
            },
            Light::Sun(s) => Light::Sun(s.turned(dir(-s.to_sun))),
            Light::Area(a) => {
                let mut out = a.clone();
                if let Some(p) = &self.area {
                    let local = w * p.local;
                    if let Ok(shape) = Shape::new(p.kind, &local) {
                        out.shape = shape;
                        out.area = shape.area();
                        if p.normalize && out.area > 0.0 {
                            out.l = a.l * (a.area / out.area);
                        }
                        if !a.shaping.is_none() {
                            let axis = local.transform_vector3a(Vec3A::NEG_Z);
                            out.shaping.axis = axis.normalize_or(a.shaping.axis);
                        }
                    }
                }
                Light::Area(out)
            }
            // Environments and emitting meshes do not move (refused or held
            // at the frame when the scene is read).
            other => other.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{AreaSettings, LightSettings};
    use glam::Vec3;

    fn slide(x: f32) -> Vec<(f32, Affine3A)> {
        vec![
            (0.0, Affine3A::IDENTITY),
            (1.0, Affine3A::from_translation(Vec3::new(x, 0.0, 0.0))),
        ]
    }

    #[test]
    fn a_point_light_slides_with_its_keys_and_equal_keys_stay_still() {
        let p = Light::new(&LightSettings::Point {
            position: [0.0, 2.0, 0.0],
            intensity: [1.0; 3],
            scale: 1.0,
        });
        let m = MovingLight::new(p.clone(), &slide(4.0), None, (0.0, 1.0)).unwrap();
        let Light::Point { position, .. } = m.at(0.25) else {
            panic!("a point light");
        };
        assert!((position - Vec3A::new(1.0, 2.0, 0.0)).length() < 1e-6);
        let still = vec![(0.0, Affine3A::IDENTITY), (1.0, Affine3A::IDENTITY)];
        assert!(MovingLight::new(p, &still, None, (0.0, 1.0)).is_none());
    }

    #[test]
    fn a_turning_rect_keeps_its_size_and_a_normalised_one_its_power() {
        // A 2 × 1 rect a quarter turn about its centre's Y over the frame.
        let mut a = AreaSettings::with_radiance(3.0);
        a.size = Some([2.0, 1.0]);
        a.normalize = true;
        let s = LightSettings::Rect(a);
        let light = Light::new(&s);
        let keys = vec![
            (0.0, Affine3A::IDENTITY),
            (1.0, Affine3A::from_rotation_y(std::f32::consts::FRAC_PI_2)),
        ];
        let pose = AreaPose {
            kind: super::super::shape_kind(&s).unwrap(),
            local: Affine3A::IDENTITY,
            normalize: true,
        };
        let m = MovingLight::new(light, &keys, Some(pose), (0.0, 1.0)).unwrap();
        let Light::Area(at) = m.at(1.0) else {
            panic!("an area light");
        };
        let Shape::Rect { ex, n, .. } = at.shape else {
            panic!("a rect");
        };
        assert!((ex - Vec3A::new(0.0, 0.0, -2.0)).length() < 1e-5, "{ex}");
        assert!((n - Vec3A::NEG_X).length() < 1e-5, "{n}");
        assert!((at.area - 2.0).abs() < 1e-5);
        assert!((at.l.x - 1.5).abs() < 1e-5);
        // Scaled ×2 on both axes: four times the area, a quarter the radiance.
        let keys = vec![
            (0.0, Affine3A::IDENTITY),
            (1.0, Affine3A::from_scale(Vec3::splat(2.0))),
        ];
        let Light::Area(a0) = &m.frame else { panic!() };
        let m = MovingLight::new(Light::Area(a0.clone()), &keys, Some(pose), (0.0, 1.0)).unwrap();
        let Light::Area(at) = m.at(1.0) else { panic!() };
        assert!((at.area - 8.0).abs() < 1e-4 && (at.power() - a0.power()).abs() < 1e-4);
    }
}
