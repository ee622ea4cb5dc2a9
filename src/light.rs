//! Lights (pbrt-v2 lights/point.cpp, spot.cpp, distant.cpp, and an
//! environment light, `environment`, and area lights, `area`): a closed enum
//! matched in the hot loop. Point, spot and distant are delta lights
//! (sampling has pdf 1); the environment and area lights are sampled with a
//! density (`sample`, `pdf_li`, `AreaLight::pdf`).

pub mod area;
pub mod bvh;
pub mod distant;
pub mod environment;
pub mod link;
pub mod mesh;
pub mod motion;
pub mod pick;
pub mod shaping;
mod validate;

use std::sync::Arc;

use glam::Vec3A;

pub use area::AreaLight;
pub use bvh::LightBvh;
pub use distant::Sun;
pub use environment::Environment;
pub use mesh::MeshLight;
pub use motion::MovingLight;
pub use pick::LightPick;
pub use validate::{shape_kind, validate};

use crate::scene::{AreaSettings, LightSettings};
use crate::Rgb;

#[derive(Clone, Debug)]
pub enum Light {
    /// Radiant intensity `i` (W/sr) from `position`.
    Point { position: Vec3A, i: Rgb },
    /// A point light limited to a cone around `axis`.
    Spot {
        position: Vec3A,
        axis: Vec3A,
        i: Rgb,
        cos_total: f32,
        cos_falloff_start: f32,
    },
    /// Parallel light travelling along `direction` with radiance·solid angle `l`.
    Distant { direction: Vec3A, l: Rgb },
    /// A distant light with an angular size: a cone of radiance.
    Sun(Sun),
    /// Radiance from every direction at infinity. The pbrt-v2 integrators
    /// (`sample_li`) see it only as the camera's background.
    Environment(Arc<Environment>),
    /// A rect, disk, sphere or cylinder of constant (rect: textured) radiance.
    Area(AreaLight),
    /// An emissive mesh (`World::emitter` maps its surface to it).
    Mesh(Arc<MeshLight>),
    /// A light that moves over the shutter: sampled as `at` poses it at
    /// the sample's time; its methods here answer for its pose at the frame.
    Moving(Arc<MovingLight>),
}

/// A light sample for any light: direction towards it, radiance arriving
/// (delta lights: radiance × solid angle), distance (∞ at infinity), the
/// solid-angle density (1 for delta lights) and whether it is a delta light.
#[derive(Clone, Copy, Debug)]
pub struct LiSample {
    pub wi: Vec3A,
    pub li: Rgb,
    pub dist: f32,
    pub pdf: f32,
    pub delta: bool,
}

impl LiSample {
    /// Nothing arrives: a sample whose point faces away or is degenerate.
    pub const NONE: LiSample = LiSample {
        wi: Vec3A::Y,
        li: Rgb::ZERO,
        dist: 0.0,
        pdf: 0.0,
        delta: false,
    };
}

/// Incident light at a point: unit direction towards the light, the radiance
/// arriving (before shadowing) and the distance to the light (∞ for distant).
#[derive(Clone, Copy, Debug)]
pub struct LightSample {
    pub wi: Vec3A,
    pub li: Rgb,
    pub dist: f32,
}

/// UsdLux's radiance L = intensity · 2^exposure · colour (× blackbody
/// colour of luminance 1), ÷ `area` with `normalize`.
pub fn area_radiance(a: &AreaSettings, area: f32) -> Rgb {
    let mut l = Vec3A::from(a.color) * (a.intensity * a.exposure.exp2());
    if let Some(t) = a.temperature {
        let c = crate::volume::blackbody::rec709(t as f64, true);
        l *= Vec3A::new(c[0] as f32, c[1] as f32, c[2] as f32);
    }
    if a.normalize {
        l /= area;
    }
    l
}

/// The environment's frame → world: Euler degrees about X, then Y, then Z
/// (the convention of a volume's `transform.rotate`).
pub fn environment_rotation(rotate: Option<[f32; 3]>) -> glam::Mat3A {
    let r = rotate.unwrap_or([0.0; 3]);
    glam::Mat3A::from_quat(glam::Quat::from_euler(
        glam::EulerRot::ZYX,
        r[2].to_radians(),
        r[1].to_radians(),
        r[0].to_radians(),
    ))
}

fn distant_direction(
    direction: Option<[f32; 3]>,
    from: Option<[f32; 3]>,
    to: Option<[f32; 3]>,
) -> Vec3A {
    match direction {
        Some(d) => Vec3A::from(d),
        // pbrt's distant light: from (0,0,0) to (0,0,1) by default.
        None => Vec3A::from(to.unwrap_or([0.0, 0.0, 1.0])) - Vec3A::from(from.unwrap_or([0.0; 3])),
    }
}

/// pbrt's spot falloff between the cone's full width and the start of its
/// falloff: smoothstep in cosθ (pbrt-v4 SpotLight::I; v2 used delta⁴).
#[inline]
pub fn spot_falloff(cos_theta: f32, cos_total: f32, cos_falloff_start: f32) -> f32 {
    if cos_theta < cos_total {
        return 0.0;
    }
    if cos_theta >= cos_falloff_start {
        return 1.0;
    }
    let t = ((cos_theta - cos_total) / (cos_falloff_start - cos_total)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// The render-time lights of a validated `scene`, in its order; those of
/// `scene.light_motion` move over an open shutter.
pub fn build(scene: &crate::scene::Scene) -> Vec<Light> {
    let mut lights: Vec<Light> = scene
        .lights
        .iter()
        .map(|s| Light::in_scene(s, scene))
        .collect();
    let sh = scene.camera.shutter_interval();
    if !sh.is_open() {
        return lights;
    }
    for m in &scene.light_motion {
        let (Some(s), Some(frame)) = (scene.lights.get(m.light), lights.get(m.light)) else {
            continue;
        };
        let area = match s {
            LightSettings::Rect(a)
            | LightSettings::Disk(a)
            | LightSettings::Sphere(a)
            | LightSettings::Cylinder(a) => Some(motion::AreaPose {
                kind: shape_kind(s).expect("an area light"),
                local: a
                    .transform
                    .to_affine("transform")
                    .unwrap_or(glam::Affine3A::IDENTITY),
                normalize: a.normalize,
            }),
            _ => None,
        };
        if let Some(moving) = MovingLight::new(frame.clone(), &m.keys, area, (sh.open, sh.close)) {
            lights[m.light] = Light::Moving(Arc::new(moving));
        }
    }
    lights
}

impl Light {
    /// The render-time light of validated settings in `scene` (whose
    /// meshes a mesh light reads).
    pub fn in_scene(s: &LightSettings, scene: &crate::scene::Scene) -> Light {
        match *s {
            LightSettings::Mesh { mesh } => match scene.meshes.get(mesh) {
                Some(m) => Light::Mesh(Arc::new(MeshLight::new(m))),
                None => Light::new(s),
            },
            _ => Light::new(s),
        }
    }

    /// The render-time light of validated settings; a mesh light, which
    /// needs its mesh, is dark here (`in_scene`).
    pub fn new(s: &LightSettings) -> Light {
        match *s {
            LightSettings::Mesh { .. } => Light::Point {
                position: Vec3A::ZERO,
                i: Rgb::ZERO,
            },
            LightSettings::Environment {
                radiance,
                rotate,
                scale,
                ref image,
                ..
            } => Light::Environment(Arc::new(Environment::new(
                Vec3A::from(radiance.unwrap_or([0.0; 3])),
                image.as_deref(),
                scale,
                environment_rotation(rotate),
            ))),
            LightSettings::Point {
                position,
                intensity,
                scale,
            } => Light::Point {
                position: Vec3A::from(position),
                i: Vec3A::from(intensity) * scale,
            },
            LightSettings::Spot {
                from,
                to,
                intensity,
                coneangle,
                conedelta,
                scale,
            } => Light::Spot {
                position: Vec3A::from(from),
                axis: (Vec3A::from(to) - Vec3A::from(from)).normalize(),
                i: Vec3A::from(intensity) * scale,
                cos_total: coneangle.to_radians().cos(),
                cos_falloff_start: (coneangle - conedelta).to_radians().cos(),
            },
            LightSettings::Distant {
                direction,
                from,
                to,
                l,
                scale,
                angle,
            } => {
                let direction = distant_direction(direction, from, to).normalize();
                let l = Vec3A::from(l) * scale;
                if angle > 0.0 {
                    Light::Sun(Sun::new(direction, l, angle))
                } else {
                    Light::Distant { direction, l }
                }
            }
            LightSettings::Rect(ref a)
            | LightSettings::Disk(ref a)
            | LightSettings::Sphere(ref a)
            | LightSettings::Cylinder(ref a) => {
                let m = a
                    .transform
                    .to_affine("transform")
                    .unwrap_or(glam::Affine3A::IDENTITY);
                let kind = shape_kind(s).expect("an area light");
                let shape = area::Shape::new(kind, &m).unwrap_or(area::Shape::Sphere {
                    c: Vec3A::ZERO,
                    r: 0.0,
                });
                let area = shape.area();
                Light::Area(AreaLight {
                    shape,
                    l: area_radiance(a, area),
                    two_sided: a.two_sided,
                    area,
                    shaping: shaping::Shaping::new(a, m.transform_vector3a(Vec3A::NEG_Z)),
                    texture: match shape {
                        area::Shape::Rect { .. } => a
                            .texture_image
                            .as_deref()
                            .map(|img| Arc::new(area::RectTexture::new(img))),
                        _ => None,
                    },
                })
            }
        }
    }

    /// The light as it is at `time` (frames from the frame): itself,
    /// unless it moves.
    #[inline]
    pub fn at(&self, time: f32) -> std::borrow::Cow<'_, Light> {
        match self {
            Light::Moving(m) => std::borrow::Cow::Owned(m.at(time)),
            _ => std::borrow::Cow::Borrowed(self),
        }
    }

    /// The light in its pose at the frame.
    #[inline]
    pub fn frame(&self) -> &Light {
        match self {
            Light::Moving(m) => &m.frame,
            _ => self,
        }
    }

    /// Whether it moves over the shutter.
    pub fn moves(&self) -> bool {
        matches!(self, Light::Moving(_))
    }

    /// Light arriving at `p` (pbrt's Sample_L for delta lights).
    #[inline]
    pub fn sample_li(&self, p: Vec3A) -> LightSample {
        match *self {
            Light::Moving(ref m) => m.frame.sample_li(p),
            Light::Point { position, i } => {
                let d = position - p;
                let d2 = d.length_squared();
                let dist = d2.sqrt();
                LightSample {
                    wi: d / dist,
                    li: i / d2,
                    dist,
                }
            }
            Light::Spot {
                position,
                axis,
                i,
                cos_total,
                cos_falloff_start,
            } => {
                let d = position - p;
                let d2 = d.length_squared();
                let dist = d2.sqrt();
                let wi = d / dist;
                let f = spot_falloff((-wi).dot(axis), cos_total, cos_falloff_start);
                LightSample {
                    wi,
                    li: i * (f / d2),
                    dist,
                }
            }
            Light::Distant { direction, l } => LightSample {
                wi: -direction,
                li: l,
                dist: f32::INFINITY,
            },
            // No delta direction to offer: nothing arrives this way.
            Light::Environment(_) | Light::Area(_) | Light::Sun(_) | Light::Mesh(_) => {
                LightSample {
                    wi: Vec3A::Y,
                    li: Rgb::ZERO,
                    dist: f32::INFINITY,
                }
            }
        }
    }

    pub fn is_delta(&self) -> bool {
        !matches!(
            self.frame(),
            Light::Environment(_) | Light::Area(_) | Light::Sun(_) | Light::Mesh(_)
        )
    }

    /// Lights the pbrt-v2 integrators (single scattering, surfaces) sample
    /// by a density, one point or direction per estimate: area and mesh
    /// lights and the soft sun (the environment only lights volpath and the pre-pass).
    #[inline]
    pub fn is_sampled(&self) -> bool {
        matches!(
            self.frame(),
            Light::Area(_) | Light::Sun(_) | Light::Mesh(_)
        )
    }

    /// Light arriving at `p` from a direction sampled with `u` (pbrt-v4
    /// Light::SampleLi): delta lights ignore `u`.
    #[inline]
    pub fn sample(&self, p: Vec3A, u: (f32, f32)) -> LiSample {
        match self {
            Light::Environment(e) => {
                let es = e.sample(u);
                LiSample {
                    wi: es.wi,
                    li: es.le,
                    dist: f32::INFINITY,
                    pdf: es.pdf,
                    delta: false,
                }
            }
            Light::Area(a) => a.sample(p, u),
            Light::Sun(sun) => sun.sample(u),
            Light::Mesh(m) => m.sample(p, u),
            Light::Moving(m) => m.frame.sample(p, u),
            _ => {
                let ls = self.sample_li(p);
                LiSample {
                    wi: ls.wi,
                    li: ls.li,
                    dist: ls.dist,
                    pdf: 1.0,
                    delta: true,
                }
            }
        }
    }

    /// Solid-angle density of `sample` choosing `wi` (0 for delta lights,
    /// which no other sampling can hit).
    #[inline]
    pub fn pdf_li(&self, wi: Vec3A) -> f32 {
        match self {
            Light::Environment(e) => e.pdf(wi),
            Light::Sun(sun) => sun.pdf(wi),
            Light::Moving(m) => m.frame.pdf_li(wi),
            _ => 0.0,
        }
    }

    /// Radiance reaching a ray that travels in direction `d` to infinity.
    #[inline]
    pub fn le(&self, d: Vec3A) -> Rgb {
        match self {
            Light::Environment(e) => e.le(d),
            Light::Sun(sun) => sun.le(d),
            Light::Moving(m) => m.frame.le(d),
            _ => Rgb::ZERO,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn point_light_falls_off_with_square_distance() {
        let l = Light::new(&LightSettings::Point {
            position: [0.0, 2.0, 0.0],
            intensity: [8.0; 3],
            scale: 0.5,
        });
        let s = l.sample_li(Vec3A::ZERO);
        assert_eq!(s.wi, Vec3A::Y);
        assert_eq!(s.dist, 2.0);
        assert!((s.li.x - 1.0).abs() < 1e-6);
    }

    #[test]
    fn spot_falloff_is_smoothstep_between_edges() {
        let (ct, cs) = (30f32.to_radians().cos(), 25f32.to_radians().cos());
        assert_eq!(spot_falloff(1.0, ct, cs), 1.0);
        assert_eq!(spot_falloff(31f32.to_radians().cos(), ct, cs), 0.0);
        let mid = spot_falloff(((ct.acos() + cs.acos()) * 0.5).cos(), ct, cs);
        assert!(mid > 0.3 && mid < 0.7, "{mid}");
    }

    #[test]
    fn bad_lights_name_their_field() {
        let bad = LightSettings::Spot {
            from: [0.0; 3],
            to: [0.0, 0.0, 1.0],
            intensity: [1.0; 3],
            coneangle: 10.0,
            conedelta: 20.0,
            scale: 1.0,
        };
        let e = validate(&bad, "light[2]").unwrap_err().to_string();
        assert!(e.contains("light[2].conedelta"), "{e}");
    }
}
