//! A murk scene file as a USD stage (`murk convert scene.toml scene.usda`):
//! the camera, lights, meshes (as Mesh geometry) and volumes as UsdGeom,
//! UsdLux and UsdVol prims, grid files by relative path, film and integrator
//! settings on a RenderSettings prim. murk reads it back to the same IR:
//! values that USD's schemas cannot carry exactly (a LookAt, a spot's
//! direction and falloff) ride along as `murk:*` attributes, which the
//! reader uses only while they agree with the prim's USD values.

use std::path::Path;

use glam::{Affine3A, Vec3A};

use super::light::{light, members, LightItem};
use super::volume::{token_of, volume, Files};
pub use super::volume::{GridField, ListGrids};
use super::{extent, f, f3, quote, Header, Usda, FRAME};
use crate::error::Result;
use crate::scene::file::SceneFile;
use crate::scene::{
    CameraSettings, FilmSettings, LightStrategy, Material, Projection, Scene, TriangleMesh,
};

/// The focal length murk writes; the film back sets the field of view.
const FOCAL: f32 = 50.0;

/// The stage of `scene`, loaded from `file` (its tables) in `scene_dir`,
/// with asset paths relative to `out_dir`, the output's folder; `grids`
/// lists the VDBs its volumes name.
pub fn scene_layer(
    scene: &Scene,
    file: &SceneFile,
    scene_dir: &Path,
    out_dir: &Path,
    grids: ListGrids,
    units: &super::StageUnits,
) -> Result<String> {
    let fps = scene.camera.fps as f64;
    let mut u = Usda::new(&Header {
        default_prim: "World".into(),
        start: FRAME,
        end: FRAME,
        up_axis: units.up_axis.clone(),
        meters_per_unit: units.meters_per_unit,
        render_settings: Some("/Render/Settings".into()),
        time_codes_per_second: (fps != 24.0).then_some(fps),
        doc: "written by murk convert from a murk scene file".into(),
    });
    u.open("Xform", "World", &[]);
    camera(&mut u, &scene.camera, &scene.film);
    let volume_names = prim_names((0..file.volume.len()).map(|i| scene.volume_name(i)));
    if !scene.lights.is_empty() {
        u.open("Scope", "Lights", &[]);
        let names = prim_names((0..scene.lights.len()).map(|i| scene.light_name(i).0));
        // Links name the objects by their prim paths below.
        let paths: Vec<String> = volume_names
            .iter()
            .map(|n| format!("/World/Volumes/{n}"))
            .chain((0..scene.meshes.len()).map(|i| format!("/World/Meshes/mesh{i}")))
            .collect();
        let objects = crate::light::link::object_names(scene);
        for (i, (l, name)) in scene.lights.iter().zip(&names).enumerate() {
            // An emissive mesh is written as its material's emissiveColor.
            if matches!(l, crate::scene::LightSettings::Mesh { .. }) {
                continue;
            }
            let (given, group) = scene.light_name(i);
            // The group rides along when it is not the name (the default).
            let group = (group != given).then_some(group);
            let n = scene.light_names.get(i);
            let m = |link: Option<&crate::scene::LinkSettings>| {
                link.and_then(|l| members(l, &objects, &paths))
            };
            let li = LightItem {
                name,
                given: &given,
                group: group.as_deref(),
                links: [
                    ("lightLink", m(n.map(|n| &n.link))),
                    ("shadowLink", m(n.map(|n| &n.shadow_link))),
                ],
                motion: scene
                    .light_motion
                    .iter()
                    .find(|k| k.light == i)
                    .map(|k| (k.keys.as_slice(), scene.camera.shutter)),
            };
            light(&mut u, &li, l, scene_dir, out_dir)?;
        }
        u.close();
    }
    if !file.volume.is_empty() {
        u.open("Scope", "Volumes", &[]);
        let names = &volume_names[..];
        let files = Files {
            dir: scene_dir,
            out: out_dir,
            list: grids,
        };
        let shutter = scene.camera.shutter;
        for ((v, r), name) in file.volume.iter().zip(&scene.volumes).zip(names) {
            volume(&mut u, name, v, r, shutter, &files)?;
        }
        u.close();
    }
    if !scene.meshes.is_empty() {
        u.open("Scope", "Meshes", &[]);
        for (i, m) in scene.meshes.iter().enumerate() {
            let keys = scene.mesh_motion.iter().find(|k| k.mesh == i);
            mesh(
                &mut u,
                &format!("mesh{i}"),
                m,
                &format!("/World/Looks/material{i}"),
                keys.map(|k| (k.keys.as_slice(), scene.camera.shutter)),
            );
        }
        u.close();
        u.open("Scope", "Looks", &[]);
        for (i, m) in scene.meshes.iter().enumerate() {
            material(&mut u, &format!("material{i}"), &m.material, m.emission);
        }
        u.close();
    }
    u.close();
    render_settings(&mut u, scene);
    Ok(u.finish())
}

/// The USD camera: local +X = image right, +Y = up, −Z = forward
/// (`CameraSettings::basis`, so a left-handed camera becomes a mirroring
/// transform). Perspective: a 50 mm lens and a film back whose shorter side
/// spans `fov`. Orthographic: apertures of 20 × the half-extents (tenths of
/// a unit, whole widths); `exposure` in stops; the clip as clippingRange.
/// The exact LookAt and window ride along as `murk:camera:*`.
fn camera(u: &mut Usda, c: &CameraSettings, film: &FilmSettings) {
    let (right, up, forward) = c.basis();
    let m = Affine3A::from_cols(right, up, -forward, Vec3A::from(c.from));
    let (w, h) = (film.width as f32, film.height as f32);
    let (ha, va) = match c.projection {
        Projection::Perspective => {
            let s = 2.0 * FOCAL * (c.fov.to_radians() * 0.5).tan();
            if w >= h {
                (s * w / h, s)
            } else {
                (s, s * h / w)
            }
        }
        Projection::Orthographic => {
            let (x, y) = c.ortho_half_extents(w / h);
            (20.0 * x, 20.0 * y)
        }
    };
    u.open("Camera", "Camera", &[]);
    if let Some([near, far]) = c.clip {
        u.attr(
            "float2 clippingRange",
            &format!("({}, {})", f(near), f(far)),
        );
    }
    u.attr("float exposure", &f(c.exposure));
    // A thin lens of radius R as USD's fStop = focalLength / (20·R)
    // (focalLength in tenths of a unit); a pinhole writes neither.
    if c.aperture_radius > 0.0 {
        u.attr("float fStop", &f(FOCAL / (20.0 * c.aperture_radius)));
    }
    u.attr("float focalLength", &f(FOCAL));
    if c.aperture_radius > 0.0 {
        u.attr("float focusDistance", &f(c.focus()));
    }
    u.attr("float horizontalAperture", &f(ha));
    u.attr("custom float3 murk:camera:from", &f3(c.from));
    u.attr("custom float murk:camera:fov", &f(c.fov));
    u.attr("custom float3 murk:camera:to", &f3(c.to));
    u.attr("custom float3 murk:camera:up", &f3(c.up));
    if let Some(x) = c.xmag {
        u.attr("custom float murk:camera:xmag", &f(x));
    }
    if let Some(y) = c.ymag {
        u.attr("custom float murk:camera:ymag", &f(y));
    }
    if c.projection == Projection::Orthographic {
        u.attr("token projection", "\"orthographic\"");
    }
    // The shutter in time codes from the frame (UsdGeomCamera's units).
    if c.shutter[1] > c.shutter[0] {
        u.attr("double shutter:close", &super::d(c.shutter[1]));
        u.attr("double shutter:open", &super::d(c.shutter[0]));
    }
    u.attr("float verticalAperture", &f(va));
    // Camera motion: camera → world K(t)·LookAt at the frame, the keys
    // and the shutter's ends, which the reader samples back
    // (docs/dev/conventions.md#shutter).
    let keys =
        crate::scene::motion::keyframes("camera.transform", &c.transform).unwrap_or_default();
    let at_frame = match (
        crate::animated_transform::AnimatedTransform::new(&keys),
        keys.first(),
    ) {
        (Some(anim), _) => anim.at(0.0) * m,
        (None, Some((_, k))) => *k * m,
        (None, None) => m,
    };
    super::transform_op(u, FRAME, &at_frame, &keys, c.shutter, Some(&m));
    u.close();
}

/// An orthographic window given by both xmag and ymag is stretched to the
/// image when their ratio is not the image's: USD's
/// `adjustPixelAspectRatio` keeps both apertures as they are.
fn stretches(c: &CameraSettings) -> bool {
    c.projection == Projection::Orthographic && c.xmag.is_some() && c.ymag.is_some()
}

/// Sibling prim names from murk's names: valid identifiers, made unique by
/// an `_<i>` suffix (`light_groups` and Cryptomatte read them back).
fn prim_names(names: impl Iterator<Item = String>) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for (i, n) in names.enumerate() {
        let mut id = crate::output::usda::identifier(&n);
        if out.contains(&id) {
            id = format!("{id}_{i}");
        }
        out.push(id);
    }
    out
}

fn list3(v: &[[f32; 3]]) -> String {
    let items: Vec<String> = v.iter().map(|p| f3(*p)).collect();
    format!("[{}]", items.join(", "))
}

/// World-space triangles as a Mesh (no transform, no subdivision), normals
/// per vertex, bound to `look`.
/// A transform key: (time in frames from the frame, object → world).
type Key = (f32, Affine3A);

/// A Mesh of world-space points; a moving one (`motion`: its keys and
/// the shutter) as its object-space points under time-sampled keys (the
/// keys as the render interpolates them, `transform_op`), which the reader
/// places back at the keys' pose at the frame.
fn mesh(
    u: &mut Usda,
    name: &str,
    m: &TriangleMesh,
    look: &str,
    motion: Option<(&[Key], [f32; 2])>,
) {
    let moving = motion.and_then(|(k, s)| {
        crate::animated_transform::AnimatedTransform::new(k).map(|a| (k, s, a.at(0.0)))
    });
    let object;
    let m = match &moving {
        None => m,
        Some((_, _, frame)) => {
            let back = frame.inverse();
            let n = frame.matrix3.transpose();
            object = TriangleMesh {
                positions: (m.positions.iter())
                    .map(|p| back.transform_point3a(Vec3A::from(*p)).into())
                    .collect(),
                normals: (m.normals.iter())
                    .map(|v| (n * Vec3A::from(*v)).normalize_or_zero().into())
                    .collect(),
                ..m.clone()
            };
            &object
        }
    };
    let b = m
        .positions
        .iter()
        .fold(crate::math::Bounds3::EMPTY, |b, p| {
            b.union_point(Vec3A::from(*p))
        });
    let b = if b.is_empty() {
        crate::math::Bounds3::new(Vec3A::ZERO, Vec3A::ZERO)
    } else {
        b
    };
    u.open("Mesh", name, &["MaterialBindingAPI"]);
    u.attr("float3[] extent", &extent(&b));
    let counts = vec!["3"; m.indices.len()].join(", ");
    u.attr("int[] faceVertexCounts", &format!("[{counts}]"));
    let idx: Vec<String> = m.indices.iter().flatten().map(|i| i.to_string()).collect();
    u.attr("int[] faceVertexIndices", &format!("[{}]", idx.join(", ")));
    u.rel("rel material:binding", look);
    u.attr_meta(
        "normal3f[] normals",
        &list3(&m.normals),
        "interpolation = \"vertex\"",
    );
    u.attr("point3f[] points", &list3(&m.positions));
    u.attr("uniform token subdivisionScheme", "\"none\"");
    if let Some((keys, shutter, frame)) = &moving {
        super::transform_op(u, FRAME, frame, keys, *shutter, None);
    }
    u.close();
}

/// A Material with a UsdPreviewSurface; a subsurface material's settings
/// are `murk:subsurface:*` on the Material (its preview surface is grey).
/// A mesh's Material: UsdPreviewSurface `diffuseColor` and, when it emits,
/// `emissiveColor` (the front faces' radiance), `murk:subsurface:*`.
fn material(u: &mut Usda, name: &str, m: &Material, emission: [f32; 3]) {
    let path = format!("/World/Looks/{name}");
    u.open("Material", name, &[]);
    if let Material::Subsurface(s) = m {
        if let Some(e) = s.eta {
            u.attr("custom float murk:subsurface:eta", &f(e));
        }
        if let Some(p) = &s.preset {
            u.attr("custom string murk:subsurface:preset", &quote(p));
        }
        // Explicit: an unauthored scale follows the stage's metersPerUnit.
        u.attr(
            "custom float murk:subsurface:scale",
            &f(s.scale.unwrap_or(1.0)),
        );
        if let Some(a) = s.sigma_a {
            u.attr("custom color3f murk:subsurface:sigma_a", &f3(a));
        }
        if let Some(a) = s.sigma_prime_s {
            u.attr("custom color3f murk:subsurface:sigma_prime_s", &f3(a));
        }
    }
    u.rel(
        "token outputs:surface.connect",
        &format!("{path}/Surface.outputs:surface"),
    );
    u.open("Shader", "Surface", &[]);
    u.attr("uniform token info:id", "\"UsdPreviewSurface\"");
    let c = match m {
        Material::Diffuse { color } => *color,
        Material::Subsurface(_) => [0.8; 3],
    };
    u.attr("color3f inputs:diffuseColor", &f3(c));
    if emission.iter().any(|e| *e > 0.0) {
        u.attr("color3f inputs:emissiveColor", &f3(emission));
    }
    u.decl("token outputs:surface");
    u.close();
    u.close();
}

fn render_settings(u: &mut Usda, s: &Scene) {
    u.open("Scope", "Render", &[]);
    u.open("RenderSettings", "Settings", &[]);
    if stretches(&s.camera) {
        u.attr(
            "uniform token aspectRatioConformPolicy",
            "\"adjustPixelAspectRatio\"",
        );
    }
    u.rel("rel camera", "/World/Camera");
    let it = &s.integrator;
    let kind = token_of(&it.kind);
    u.attr("custom color3f murk:background", &f3(s.background.radiance));
    u.attr("custom token murk:integrator", &quote(&kind));
    if it.light_strategy != LightStrategy::One {
        let t = token_of(&it.light_strategy);
        u.attr("custom token murk:light_strategy", &quote(&t));
    }
    u.attr("custom float murk:max_error", &f(it.max_error));
    u.attr("custom int murk:max_depth", &it.max_depth.to_string());
    if let Some(m) = it.min_sample_distance {
        u.attr("custom float murk:min_sample_distance", &f(m));
    }
    u.attr("custom token murk:sampler", &quote(s.film.sampler.name()));
    u.attr("custom int64 murk:seed", &s.film.seed.to_string());
    let cache = if it.shadow_cache { "1" } else { "0" };
    u.attr("custom bool murk:shadow_cache", cache);
    if let Some(st) = it.shadow_step {
        u.attr("custom float murk:shadow_step", &f(st));
    }
    u.attr("custom int murk:spp", &s.film.spp.to_string());
    if let Some(st) = it.step {
        u.attr("custom float murk:step", &f(st));
    }
    if it.step_rate != 1.0 {
        u.attr("custom float murk:step_rate", &f(it.step_rate));
    }
    u.attr(
        "custom token murk:subsurface",
        &quote(&token_of(&it.subsurface)),
    );
    u.attr(
        "uniform int2 resolution",
        &format!("({}, {})", s.film.width, s.film.height),
    );
    u.close();
    u.close();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn left_handed_cameras_are_written_mirrored() {
        let film = FilmSettings {
            spp: 1,
            ..FilmSettings::new(4, 2)
        };
        let mut c =
            CameraSettings::look_at([0.0, 1.0, -5.0], [0.5, 0.0, 0.0], [0.0, 1.0, 0.0], 40.0);
        let det = |c: &CameraSettings| {
            let mut u = Usda::new(&Header {
                default_prim: "W".into(),
                start: 1.0,
                end: 1.0,
                up_axis: "Y".into(),
                meters_per_unit: 1.0,
                render_settings: None,
                time_codes_per_second: None,
                doc: String::new(),
            });
            camera(&mut u, c, &film);
            let (r, up, fw) = c.basis();
            (u.finish(), r.cross(up).dot(-fw))
        };
        assert!(det(&c).1 > 0.0);
        c.handedness = crate::scene::Handedness::Left;
        assert!(det(&c).1 < 0.0);
        c.projection = Projection::Orthographic;
        c.ymag = Some(1.5);
        let (text, _) = det(&c);
        // xmag follows the 2:1 image: 3, a 6-unit (60-tenths) aperture.
        assert!(text.contains("float horizontalAperture = 60\n"), "{text}");
        assert!(text.contains("float verticalAperture = 30\n"), "{text}");
        assert!(
            text.contains("token projection = \"orthographic\""),
            "{text}"
        );
        assert!(!text.contains("murk:camera:xmag"), "{text}");
    }
}
