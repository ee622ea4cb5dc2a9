//! A read stage → the scene IR: film size, camera, lights, regions,
//! meshes and the integrator, with murk's defaults where the stage is silent.

use glam::Vec3A;

use super::read::Reader;
use super::{camera, camera_settings, dome, region, CameraPrim, RenderSettingsPrim, StageInfo};
use super::{UsdOptions, VolumePrim};
use crate::error::{Error, Result};
use crate::math::Bounds3;
use crate::sampler::SamplerKind;
use crate::scene::*;

pub(super) fn to_scene(r: &mut Reader, info: &StageInfo, opts: &UsdOptions) -> Result<Scene> {
    let root = r.root.clone();
    let root = root.as_path();
    let rs = info.render_settings.clone().unwrap_or_default();
    let cam = pick_camera(r, info, opts, &rs)?;
    let (w0, h0) = match (rs.resolution, cam) {
        (Some([w, h]), _) => (w, h),
        // The camera's film back at 512 pixels along its longer side.
        (None, Some(c)) => {
            let (h, v) = (c.lens.horizontal_aperture, c.lens.vertical_aperture);
            let k = 512.0 / h.max(v);
            (
                ((h * k).round() as u32).max(1),
                ((v * k).round() as u32).max(1),
            )
        }
        (None, None) => (512, 512),
    };
    // --width/--height over it; one side alone keeps the aspect.
    let (width, height) = match (opts.width, opts.height) {
        (Some(w), Some(h)) => (w, h),
        (Some(w), None) => (
            w,
            ((w as f64 * h0 as f64 / w0 as f64).round() as u32).max(1),
        ),
        (None, Some(h)) => (
            ((h as f64 * w0 as f64 / h0 as f64).round() as u32).max(1),
            h,
        ),
        (None, None) => (w0, h0),
    };
    let mut hash = fnv1a(FNV_OFFSET, b"murk usd stage");
    hash = fnv1a(hash, format!("{:?} {:?}", r.time, opts.camera).as_bytes());
    for id in &info.layers {
        hash = fnv1a(hash, &r.layer_bytes(id)?);
    }
    // Volumes, meshes and lights move by their transforms' time samples
    // over the camera's shutter, as the camera does (docs/user/motion-blur.md).
    let shutter = opts
        .shutter
        .unwrap_or(cam.map_or([0.0; 2], |c| c.lens.shutter));
    let mut lights: Vec<LightSettings> = Vec::new();
    let mut light_motion = Vec::new();
    let mut light_names = Vec::new();
    let mut link_warnings = Vec::new();
    for l in &info.lights {
        // A UsdLux light keeps its prim name (light groups), or the name
        // and group murk convert wrote as murk:light:name / murk:light:group.
        let prim = l.path.rsplit('/').next().filter(|n| !n.is_empty());
        let name = r.token(&l.path, "murk:light:name")?;
        let w = &mut link_warnings;
        light_names.push(crate::scene::LightName {
            name: name.or(prim.map(str::to_string)),
            group: r.token(&l.path, "murk:light:group")?,
            link: super::light::collection(r, &l.path, "lightLink", w)?,
            shadow_link: super::light::collection(r, &l.path, "shadowLink", w)?,
        });
        let mut l = l.clone();
        dome::load_map(&mut l, &mut hash)?;
        super::light::area::load_texture(&mut l, &mut hash)?;
        crate::light::validate(&l.light, &l.path).map_err(|e| r.err(&l.path, e.to_string()))?;
        let keys = light_keys(r, &l.path, &l.light, shutter)?;
        if !keys.is_empty() {
            light_motion.push(LightMotion {
                light: lights.len(),
                keys,
            });
        }
        lights.push(l.light);
    }
    // The opacity preview (Le = σt = σa + σs, so that L = 1 − T in a
    // homogeneous medium) when nothing lights or emits; grid emission glows
    // at Le = 1 unless murk:le says otherwise, and a blackbody takes its
    // colour from the temperature (Le 0).
    let emits = |v: &VolumePrim| v.murk.le.is_some() || v.murk.emission.is_some();
    let lit_by_mesh = info.meshes.iter().any(|m| m.mesh.emits());
    let preview = lights.is_empty() && !lit_by_mesh && !info.volumes.iter().any(emits);
    let mut volumes = Vec::new();
    let mut notices = crate::scene::Notices {
        warnings: info.warnings.clone(),
        notes: Vec::new(),
    };
    let mut cache = region::GridCache::new(hash);
    let mut moves = super::instancer::MotionCache::default();
    for v in &info.volumes {
        let keys = v.motion(r, shutter, &mut moves)?;
        let le = v
            .murk
            .le
            .unwrap_or(match v.murk.emission.as_ref().map(|e| e.kind) {
                Some(EmissionKind::Grid) => [1.0; 3],
                Some(EmissionKind::Blackbody) => [0.0; 3],
                None if preview => {
                    let (a, s) = (v.murk.sigma_a, v.murk.sigma_s);
                    [a[0] + s[0], a[1] + s[1], a[2] + s[2]]
                }
                None => [0.0; 3],
            });
        let fire = opts.fire.as_deref();
        volumes.push(region::region(
            r,
            v,
            &keys,
            le,
            &mut cache,
            fire,
            &mut notices,
        )?);
    }
    let hash = cache.hash;
    let (meshes, mesh_motion) = moving_meshes(r, info, shutter, &mut moves)?;
    let mesh_motion = crate::scene::mesh::movable(
        &meshes,
        mesh_motion,
        &root.display().to_string(),
        &mut notices.warnings,
    );
    let mut bounds: Option<Bounds3> = volumes
        .iter()
        .map(|v| v.world_bounds())
        .reduce(|a, b| a.union(&b));
    for p in meshes.iter().flat_map(|m| m.positions.iter()) {
        let p = Vec3A::from(*p);
        bounds = Some(bounds.map_or(Bounds3::new(p, p), |b| b.union_point(p)));
    }
    let camera = match cam {
        Some(c) => {
            let s = camera_settings(
                &c.world_m,
                &c.lens,
                width,
                height,
                &rs.aspect_ratio_conform_policy,
            )
            .map_err(|m| r.err(&c.path, m))?;
            let s = match &c.hint {
                Some(h) => camera::with_hint(s, h, width as f32 / height as f32),
                None => s,
            };
            // Over another shutter, the camera's keys are read over it.
            let mut c = c.clone();
            if let Some(sh) = opts.shutter.filter(|s| *s != c.lens.shutter) {
                c.motion = r.motion_samples(&c.path, sh, c.world_m)?;
            }
            camera::with_shutter(r, s, &c)?
        }
        None => {
            let b = bounds.ok_or_else(|| {
                Error::invalid(root, "stage", "nothing to render: no Volume or Mesh prim")
            })?;
            frame_stage(&b, &info.up_axis)
        }
    };
    let scattering = volumes.iter().any(|v| v.sigma_s.max_element() > 0.0);
    let kind = match rs.integrator.as_deref() {
        None if scattering => IntegratorKind::Single,
        None | Some("emission") => IntegratorKind::Emission,
        Some("single") => IntegratorKind::Single,
        Some("volpath") => IntegratorKind::Volpath,
        Some(k) => {
            return Err(r.err(
                &format!("{}.murk:integrator", rs.path),
                format!("{k:?}: want \"emission\", \"single\" or \"volpath\""),
            ))
        }
    };
    // murk's own tokens name their scene-file values (serde's names).
    let subsurface: SubsurfaceMode = token(
        r,
        &rs.path,
        "subsurface",
        &rs.subsurface,
        "\"dipole\" or \"mcrt\"",
    )?;
    let light_strategy: LightStrategy = token(
        r,
        &rs.path,
        "light_strategy",
        &rs.light_strategy,
        "\"one\" or \"all\"",
    )?;
    let sampler: SamplerKind = token(
        r,
        &rs.path,
        "sampler",
        &rs.sampler,
        "\"stratified\" or \"independent\"",
    )?;
    let defaults = IntegratorSettings::default();
    let integrator = IntegratorSettings {
        kind,
        // Without murk:step, the scene file's voxel-derived steps (volume::step).
        step: rs.step,
        shadow_step: rs.shadow_step,
        step_rate: rs.step_rate.unwrap_or(defaults.step_rate),
        max_error: rs.max_error.unwrap_or(defaults.max_error),
        min_sample_distance: rs.min_sample_distance,
        max_depth: rs.max_depth.unwrap_or(defaults.max_depth),
        subsurface,
        light_strategy,
        shadow_cache: rs.shadow_cache.unwrap_or(defaults.shadow_cache),
    };
    let mut scene = Scene {
        camera,
        film: FilmSettings {
            spp: rs.spp.unwrap_or(16),
            seed: rs.seed.unwrap_or(0),
            sampler,
            ..FilmSettings::new(width, height)
        },
        integrator,
        background: BackgroundSettings {
            radiance: rs.background.unwrap_or([0.0; 3]),
        },
        volumes,
        lights,
        light_names,
        light_motion,
        meshes,
        mesh_motion,
        levelsets: Vec::new(),
        hash,
        warnings: notices.warnings,
        notes: notices.notes,
    };
    // Emissive meshes (UsdPreviewSurface emissiveColor) are lights too.
    scene.add_mesh_lights();
    // A collection path that names no volume or mesh: one line per path.
    let unmatched = crate::light::link::warnings(&scene, |i, shadow, exclude| {
        let c = if shadow { "shadowLink" } else { "lightLink" };
        let k = if exclude { "excludes" } else { "includes" };
        let light = info.lights.get(i).map_or("", |l| l.path.as_str());
        let layer = r.layer_of(light);
        format!("{}: {light}.collection:{c}:{k}", layer.display())
    });
    scene.warnings.extend(link_warnings);
    scene.warnings.extend(unmatched);
    scene.validate().map_err(|e| e.in_file(root))?;
    Ok(scene)
}

/// The stage's meshes, and the keys of those that move over `shutter`
/// (time codes from the frame): a Mesh's own or an ancestor's time-sampled
/// xformOps, read as a Volume's are (`Reader::motion_samples`), or an
/// instance's instancer's arrays (`instancer::motion`), the mesh
/// read again at the keys' pose at the frame, as a `[[mesh]]` with those
/// keys is placed.
/// A light prim's keys over `shutter`: its world matrices at the shutter's
/// ends and at the time samples of its own or an ancestor's xformOps
/// inside it (empty when they do not move it). A dome does not move (it
/// turns by its own rotation at the frame).
fn light_keys(
    r: &mut Reader,
    prim: &str,
    light: &LightSettings,
    shutter: [f32; 2],
) -> Result<Vec<(f32, glam::Affine3A)>> {
    if matches!(light, LightSettings::Environment { .. }) {
        return Ok(Vec::new());
    }
    let world = r.world(prim)?;
    let samples = r.motion_samples(prim, shutter, world)?;
    if samples.is_empty() {
        return Ok(Vec::new());
    }
    let field = format!("{prim}.xformOp");
    let (_, keys) = region::placement(&world, &samples)
        .resolve(&field)
        .map_err(|e| r.err(prim, e.to_string()))?;
    Ok(keys)
}

fn moving_meshes(
    r: &mut Reader,
    info: &StageInfo,
    shutter: [f32; 2],
    cache: &mut super::instancer::MotionCache,
) -> Result<(Vec<TriangleMesh>, Vec<MeshMotion>)> {
    let mut meshes = Vec::with_capacity(info.meshes.len());
    let mut motion = Vec::new();
    for m in &info.meshes {
        let samples = match &m.instance_of {
            Some(of) => super::instancer::motion(r, of, shutter, m.world_m, cache)?,
            None => r.motion_samples(&m.path, shutter, m.world_m)?,
        };
        if samples.is_empty() {
            meshes.push(m.mesh.clone());
            continue;
        }
        let field = format!("{}.xformOp", m.path);
        let (frame, keys) = region::placement(&m.world_m, &samples)
            .resolve(&field)
            .map_err(|e| r.err(&m.path, e.to_string()))?;
        // An instance's triangles are its prototype prim's.
        let prim = m.instance_of.as_ref().map_or(&m.path, |o| &o.prim);
        let frame = glam::Mat4::from(frame).as_dmat4();
        let mut mesh = super::mesh::read_at(r, prim, frame)?.mesh;
        mesh.name = m.mesh.name.clone();
        motion.push(MeshMotion {
            mesh: meshes.len(),
            keys,
        });
        meshes.push(mesh);
    }
    Ok((meshes, motion))
}

fn pick_camera<'a>(
    r: &Reader,
    info: &'a StageInfo,
    opts: &UsdOptions,
    rs: &RenderSettingsPrim,
) -> Result<Option<&'a CameraPrim>> {
    let find = |p: &str| info.cameras.iter().find(|c| c.path == p);
    if let Some(p) = &opts.camera {
        let names: Vec<&str> = info.cameras.iter().map(|c| c.path.as_str()).collect();
        return find(p).map(Some).ok_or_else(|| {
            Error::invalid(
                &r.root,
                "--camera",
                format!(
                    "no Camera prim at {p} (the stage's cameras: {})",
                    names.join(", ")
                ),
            )
        });
    }
    if let Some(p) = &rs.camera {
        return find(p).map(Some).ok_or_else(|| {
            r.err(
                &format!("{}.camera", rs.path),
                format!("{p} is not a Camera"),
            )
        });
    }
    Ok(info.cameras.first())
}

/// The camera of a stage without one: usdview's front view (looking down
/// −Z with +Y up; along +Y with +Z up on a Z-up stage), holding the bounding
/// sphere as the direct render's framing does.
fn frame_stage(b: &Bounds3, up_axis: &str) -> CameraSettings {
    let (dir, up) = if up_axis == "Z" {
        (Vec3A::Y, Vec3A::Z)
    } else {
        (Vec3A::NEG_Z, Vec3A::Y)
    };
    crate::camera::framing::frame_sphere(b, dir, up, crate::camera::framing::FRAMING_FOV)
}

/// RenderSettings prim `prim`'s token `murk:{name}` as its scene-file enum (`T`'s serde
/// names), its default when unauthored; any other value names the
/// attribute and the values it takes (`want`).
fn token<T: serde::de::DeserializeOwned + Default>(
    r: &Reader,
    prim: &str,
    name: &str,
    value: &Option<String>,
    want: &str,
) -> Result<T> {
    let Some(k) = value else {
        return Ok(T::default());
    };
    serde_json::from_value(serde_json::Value::String(k.clone())).map_err(|_| {
        r.err(
            &format!("{prim}.murk:{name}"),
            format!("{k:?}: want {want}"),
        )
    })
}
