//! USD stages (.usda, .usdc, .usdz) → scene IR, read with the pure-Rust
//! `openusd` 0.6 crate (feature `usd`). docs/user/usd.md maps every schema
//! and attribute; in short:
//! - UsdVolVolume → one region (`volume.rs`), UsdGeomMesh → triangles with a
//!   UsdPreviewSurface or `murk:subsurface:*` material (`mesh.rs`),
//!   UsdGeomCamera → the camera (`camera.rs`), SphereLight / DistantLight →
//!   point, spot and distant lights (`light.rs`), RenderSettings →
//!   resolution, camera and `murk:*` film and integrator settings;
//! - other prims murk cannot render are skipped with one warning line each;
//! - murk renders in stage space (so the EXR's worldToCamera matches the
//!   stage); `upAxis` orients the camera that frames a stage without one,
//!   `metersPerUnit` sets the default subsurface `scale` (mm⁻¹ → stage units).
//!
//! openusd 0.6's gaps, handled here: a text layer with asset-valued time
//! samples does not parse (a clear error suggests .usdc); resolved paths of
//! time-sampled assets come back empty (resolved against the authoring
//! layer in `read.rs`); only local-to-parent matrices exist (world
//! transforms are composed in `read.rs`); a panic inside it is caught.

mod camera;
mod dome;
mod info;
mod light;
mod mesh;
mod names;
mod read;
mod region;
mod rooted;
mod volume;

use std::cell::Cell;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;

use glam::Vec3A;
use openusd::usd;
use serde::Serialize;

pub use camera::{camera_settings, CameraPrim, UsdLens};
pub use light::{distant_factor, light_frame, LightPrim};
pub use mesh::MeshPrim;
pub use volume::{FieldPrim, VolumePrim};

use crate::error::{Error, Result};
use crate::math::Bounds3;
use crate::sampler::SamplerKind;
use crate::scene::*;
pub use info::info_text;
use read::Reader;

/// openusd 0.6's limits, as `murk info` notes those a stage met
/// (`read::ReaderLimits`, in this order).
pub const USD_READER_NOTES: [&str; 2] = [
    "openusd 0.6 leaves time-sampled asset paths unresolved; murk resolves them against the layer that authored them",
    "openusd 0.6 gives local-to-parent transforms only; murk composes world transforms itself",
];

/// `--frame` and `--camera`.
#[derive(Clone, Debug, Default)]
pub struct UsdOptions {
    /// Time code to read (default: the stage's startTimeCode).
    pub frame: Option<f64>,
    /// Camera prim path (default: RenderSettings' camera, else the first).
    pub camera: Option<String>,
    /// Where asset-valued attributes (filePath, textures, murk:density:raw)
    /// may resolve (None: anywhere; the CLI passes its asset root).
    pub assets: Option<crate::import::assets::AssetRoot>,
    /// Every blackbody Volume's fire preset (`--fire`), over its
    /// `murk:emission:fire`.
    pub fire: Option<String>,
}

/// A RenderSettings prim's resolution, camera and murk:* settings.
#[derive(Clone, Debug, Default, Serialize)]
pub struct RenderSettingsPrim {
    pub path: String,
    pub resolution: Option<[u32; 2]>,
    pub camera: Option<String>,
    pub aspect_ratio_conform_policy: String,
    pub spp: Option<u32>,
    pub seed: Option<u64>,
    pub integrator: Option<String>,
    pub step: Option<f32>,
    pub shadow_step: Option<f32>,
    pub max_error: Option<f32>,
    pub min_sample_distance: Option<f32>,
    pub background: Option<[f32; 3]>,
    pub max_depth: Option<u32>,
    pub subsurface: Option<String>,
    pub sampler: Option<String>,
    pub shadow_cache: Option<bool>,
}

/// Everything murk reads from a stage, as `murk info` prints it.
#[derive(Clone, Debug, Serialize)]
pub struct StageInfo {
    pub file: String,
    /// Always "usd".
    pub format: String,
    pub layers: Vec<String>,
    pub up_axis: String,
    pub meters_per_unit: f64,
    pub start_time_code: f64,
    pub end_time_code: f64,
    /// The time code read.
    pub time: f64,
    pub default_prim: Option<String>,
    pub volumes: Vec<VolumePrim>,
    pub meshes: Vec<MeshPrim>,
    pub cameras: Vec<CameraPrim>,
    pub lights: Vec<LightPrim>,
    pub render_settings: Option<RenderSettingsPrim>,
    pub warnings: Vec<String>,
    pub reader_notes: Vec<String>,
}

thread_local!(static QUIET: Cell<bool> = const { Cell::new(false) });

/// Run `f`, turning a panic inside openusd into an error on `path` (the
/// default panic message is silenced on this thread only).
fn guard<T>(path: &Path, f: impl FnOnce() -> T) -> Result<T> {
    static HOOK: std::sync::Once = std::sync::Once::new();
    HOOK.call_once(|| {
        let prev = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |i| {
            if !QUIET.with(Cell::get) {
                prev(i)
            }
        }));
    });
    QUIET.with(|q| q.set(true));
    let r = catch_unwind(AssertUnwindSafe(f));
    QUIET.with(|q| q.set(false));
    r.map_err(|p| {
        let m = p
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| p.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown panic".into());
        Error::invalid(
            path,
            "usd",
            format!("the USD reader (openusd 0.6) failed: {m}"),
        )
    })
}

/// The clear error for openusd 0.6's text-layer gap, or the parse error.
fn open_error(layer: &Path, message: &str) -> Error {
    if message.contains("nest deeper than") {
        // openusd's bound on its recursion (murk's patch, MURK-PATCHES.md).
        return Error::invalid(
            layer,
            "nesting",
            format!(
                "prims, dictionaries, arrays or tuples nest deeper than {} levels, \
                 murk's limit for USD layers (limits::MAX_USD_DEPTH)",
                crate::limits::MAX_USD_DEPTH
            ),
        );
    }
    Error::invalid(layer, "usd", message.to_string())
}

/// Open `path` and read every prim murk maps, at the options' time.
pub fn read_stage(path: &Path, opts: &UsdOptions) -> Result<(Reader, StageInfo)> {
    crate::fs::regular_file(path)?;
    let abs = std::path::absolute(path).map_err(|e| Error::io(path, e))?;
    let s = abs.to_string_lossy().into_owned();
    let assets = opts
        .assets
        .clone()
        .unwrap_or_else(crate::import::assets::AssetRoot::any);
    let resolver = rooted::RootedResolver::new(assets.clone());
    let stage = guard(path, || usd::Stage::builder().resolver(resolver).open(&s))?
        .map_err(|e| open_error(path, &format!("{e:#}")))?;
    guard(path, || names::check_prim_names(&stage))??;
    let time = opts.frame.unwrap_or_else(|| stage.start_time_code());
    if !time.is_finite() {
        return Err(Error::setting(
            "frame",
            format!("must be finite, got {time}"),
        ));
    }
    let mut r = Reader::new(stage, abs.clone(), time);
    r.assets = assets;
    let info = guard(path, || collect(&mut r, path))??;
    Ok((r, info))
}

fn collect(r: &mut Reader, path: &Path) -> Result<StageInfo> {
    let meta = |k: &str| r.stage.stage_metadata(k).ok().flatten();
    let up_axis = match meta("upAxis") {
        Some(openusd::sdf::Value::Token(t)) => t.as_str().to_string(),
        Some(openusd::sdf::Value::String(t)) => t,
        _ => "Y".into(),
    };
    // UsdGeom's fallback: centimetres.
    let meters_per_unit = meta("metersPerUnit")
        .as_ref()
        .and_then(read::scalar)
        .unwrap_or(0.01);
    r.meters_per_unit = meters_per_unit;
    let mut prims = Vec::new();
    r.stage
        .traverse(usd::PrimPredicate::DEFAULT_PROXIES, |p| {
            prims.push(p.as_str().to_string())
        })
        .map_err(|e| Error::invalid(path, "usd", format!("{e:#}")))?;
    composition_errors(r)?;
    let mut info = StageInfo {
        file: path.display().to_string(),
        format: "usd".into(),
        layers: r.stage.layer_identifiers(),
        up_axis,
        meters_per_unit,
        start_time_code: r.stage.start_time_code(),
        end_time_code: r.stage.end_time_code(),
        time: r.time,
        default_prim: r.stage.default_prim().map(|t| t.as_str().to_string()),
        volumes: Vec::new(),
        meshes: Vec::new(),
        cameras: Vec::new(),
        lights: Vec::new(),
        render_settings: None,
        warnings: Vec::new(),
        reader_notes: Vec::new(),
    };
    let settings_path = match meta("renderSettingsPrimPath") {
        Some(openusd::sdf::Value::String(s)) => Some(s),
        _ => None,
    };
    let mut hidden: Vec<String> = Vec::new();
    let mut subdivided = Vec::new();
    for p in prims {
        if hidden
            .iter()
            .any(|h| p.starts_with(h.as_str()) && p[h.len()..].starts_with('/'))
        {
            continue;
        }
        let vis = r.token(&p, "visibility")?;
        let purpose = r.token(&p, "purpose")?;
        if vis.as_deref() == Some("invisible")
            || matches!(purpose.as_deref(), Some("guide" | "proxy"))
        {
            hidden.push(p);
            continue;
        }
        let t = r.type_name(&p)?;
        let apis = r.api_schemas(&p)?;
        if !t.ends_with("Light")
            && apis
                .iter()
                .any(|a| a.ends_with("LightAPI") && a != "LightListAPI")
        {
            r.warn(&p, "light APIs on geometry (mesh and volume lights) are not supported; it renders unlit");
        }
        match t.as_str() {
            "Volume" => info.volumes.push(volume::read(r, &p)?),
            "Mesh" => {
                let m = mesh::read(r, &p)?;
                if m.subdivision_scheme != "none" {
                    subdivided.push(p.clone());
                }
                info.meshes.push(m);
            }
            "Camera" => info.cameras.push(camera::read(r, &p)?),
            t if light::supported(t) => info.lights.push(light::read(r, &p, t)?),
            t if dome::is_dome(t) => info.lights.push(dome::read(r, &p, t, &info.up_axis)?),
            t if t.ends_with("Light") => r.warn(
                &p,
                format!("{t}: murk has sphere, rect, disk, cylinder, distant and dome lights only; skipped"),
            ),
            "RenderSettings" => {
                let take = settings_path
                    .as_ref()
                    .map_or(info.render_settings.is_none(), |s| *s == p);
                if take {
                    info.render_settings = Some(render_settings(r, &p)?);
                }
            }
            "" | "Xform" | "Scope" | "Material" | "Shader" | "NodeGraph" | "GeomSubset"
            | "OpenVDBAsset" | "RenderProduct" | "RenderVar" | "RenderPass"
            | "RenderSettingsBase" | "LightFilter" => {}
            t => r.warn(
                &p,
                format!("{t} prims are not supported (murk renders Mesh and Volume); skipped"),
            ),
        }
    }
    if let Some(first) = subdivided.first().cloned() {
        let n = subdivided.len();
        r.warn(
            &first,
            format!("{n} mesh(es) ask for subdivision (subdivisionScheme); murk renders the control cage"),
        );
    }
    composition_errors(r)?;
    info.warnings = r.warnings.clone();
    let met = [r.met.sampled_asset, r.met.parent_transform];
    info.reader_notes = USD_READER_NOTES
        .iter()
        .zip(met)
        .filter(|(_, m)| *m)
        .map(|(n, _)| n.to_string())
        .collect();
    Ok(info)
}

/// A layer that did not load, or an arc that did not compose: one line
/// naming the layer that introduced it and the prim.
fn composition_errors(r: &Reader) -> Result<()> {
    use openusd::pcp::Error as E;
    // The first in a fixed order: openusd's comes from a hash map, so a
    // cycle through /a and /b would be reported at either, run to run.
    let Some(e) = r
        .stage
        .composition_errors()
        .into_iter()
        .min_by_key(|e| e.to_string())
    else {
        return Ok(());
    };
    Err(match &e {
        E::UnresolvedLayer {
            asset_path,
            introduced_by,
            site_path,
            arc,
        } => Error::invalid(
            introduced_by,
            site_path.as_str(),
            format!("{arc:?} @{asset_path}@ not found"),
        ),
        E::MalformedLayer {
            asset_path,
            introduced_by,
            site_path,
            reason,
            ..
        } => {
            // The nesting bound, said as murk's limit.
            let why = match reason.contains("nest deeper than") {
                true => open_error(Path::new(asset_path), reason).to_string(),
                false => reason.clone(),
            };
            Error::invalid(
                introduced_by,
                site_path.as_str(),
                format!("@{asset_path}@ could not be read: {why}"),
            )
        }
        other => Error::invalid(&r.root, "composition", other.to_string()),
    })
}

fn render_settings(r: &Reader, p: &str) -> Result<RenderSettingsPrim> {
    let resolution = match r.value(p, "resolution")? {
        None => None,
        Some(openusd::sdf::Value::Vec2i(v)) if v.x > 0 && v.y > 0 => Some([v.x as u32, v.y as u32]),
        Some(_) => {
            return Err(r.err(
                &format!("{p}.resolution"),
                "must be an int2 of positive sizes",
            ))
        }
    };
    let count = |name: &str| -> Result<Option<u64>> {
        match r.int(p, name)? {
            Some(v) if v < 0 => {
                Err(r.err(&format!("{p}.{name}"), format!("must be >= 0, got {v}")))
            }
            v => Ok(v.map(|v| v as u64)),
        }
    };
    Ok(RenderSettingsPrim {
        path: p.to_string(),
        resolution,
        camera: r.targets(p, "camera")?.into_iter().next(),
        aspect_ratio_conform_policy: r
            .token(p, "aspectRatioConformPolicy")?
            .unwrap_or_else(|| "expandAperture".into()),
        spp: count("murk:spp")?.map(|v| v.min(u32::MAX as u64) as u32),
        seed: count("murk:seed")?,
        integrator: r.token(p, "murk:integrator")?,
        step: r.f32(p, "murk:step")?,
        shadow_step: r.f32(p, "murk:shadow_step")?,
        max_error: r.f32(p, "murk:max_error")?,
        min_sample_distance: r.f32(p, "murk:min_sample_distance")?,
        background: r.rgb(p, "murk:background")?,
        max_depth: count("murk:max_depth")?.map(|v| v.min(u32::MAX as u64) as u32),
        subsurface: r.token(p, "murk:subsurface")?,
        sampler: r.token(p, "murk:sampler")?,
        shadow_cache: r.bool(p, "murk:shadow_cache")?,
    })
}

/// `murk info` of a stage (no grid is read).
pub fn stage_info(path: &Path, opts: &UsdOptions) -> Result<StageInfo> {
    on_usd_stack(path, || read_stage(path, opts).map(|(_, i)| i))
}

/// Run `f` on a thread with `limits::USD_STACK_BYTES` of stack: openusd
/// recurses once per nesting level, so a stage as deep as
/// `limits::MAX_USD_DEPTH` reads the same from any caller (a test thread
/// has 2 MiB). A panic in `f` continues on the caller's thread.
fn on_usd_stack<T: Send>(path: &Path, f: impl FnOnce() -> Result<T> + Send) -> Result<T> {
    std::thread::scope(|s| {
        let h = std::thread::Builder::new()
            .name("murk-usd".into())
            .stack_size(crate::limits::USD_STACK_BYTES)
            .spawn_scoped(s, f)
            .map_err(|e| Error::io(path, e))?;
        h.join().unwrap_or_else(|p| std::panic::resume_unwind(p))
    })
}

/// The scene IR of a stage; `Scene::warnings` holds the reader's warnings
/// (one line each).
pub fn load_stage(path: &Path, opts: &UsdOptions) -> Result<Scene> {
    on_usd_stack(path, || {
        let (r, info) = read_stage(path, opts)?;
        guard(path, || to_scene(&r, &info, opts))?
    })
}

fn to_scene(r: &Reader, info: &StageInfo, opts: &UsdOptions) -> Result<Scene> {
    let root = r.root.as_path();
    let rs = info.render_settings.clone().unwrap_or_default();
    let cam = pick_camera(r, info, opts, &rs)?;
    let (width, height) = match (rs.resolution, cam) {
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
    let mut hash = fnv1a(FNV_OFFSET, b"murk usd stage");
    hash = fnv1a(hash, format!("{:?} {:?}", r.time, opts.camera).as_bytes());
    for id in &info.layers {
        hash = fnv1a(hash, &r.layer_bytes(id)?);
    }
    let mut lights: Vec<LightSettings> = Vec::new();
    let mut light_names = Vec::new();
    for l in &info.lights {
        // A UsdLux light keeps its prim name (light groups), or the name
        // and group murk convert wrote as murk:light:name / murk:light:group.
        let prim = l.path.rsplit('/').next().filter(|n| !n.is_empty());
        let name = r.token(&l.path, "murk:light:name")?;
        light_names.push(crate::scene::LightName {
            name: name.or(prim.map(str::to_string)),
            group: r.token(&l.path, "murk:light:group")?,
        });
        let mut l = l.clone();
        dome::load_map(&mut l, &mut hash)?;
        crate::light::validate(&l.light, &l.path).map_err(|e| r.err(&l.path, e.to_string()))?;
        lights.push(l.light);
    }
    // The direct render's opacity preview (Le = σa) when nothing lights or
    // emits; grid emission glows at Le = 1 unless murk:le says otherwise,
    // and a blackbody takes its colour from the temperature (Le 0).
    let emits = |v: &VolumePrim| v.murk.le.is_some() || v.murk.emission.is_some();
    let preview = lights.is_empty() && !info.volumes.iter().any(emits);
    let mut volumes = Vec::new();
    let mut notices = crate::scene::Notices {
        warnings: info.warnings.clone(),
        notes: Vec::new(),
    };
    for v in &info.volumes {
        let le = v
            .murk
            .le
            .unwrap_or(match v.murk.emission.as_ref().map(|e| e.kind) {
                Some(EmissionKind::Grid) => [1.0; 3],
                Some(EmissionKind::Blackbody) => [0.0; 3],
                None if preview => v.murk.sigma_a,
                None => [0.0; 3],
            });
        let fire = opts.fire.as_deref();
        volumes.push(region::region(r, v, le, &mut hash, fire, &mut notices)?);
    }
    let meshes: Vec<TriangleMesh> = info.meshes.iter().map(|m| m.mesh.clone()).collect();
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
            match &c.hint {
                Some(h) => camera::with_hint(s, h, width as f32 / height as f32),
                None => s,
            }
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
    let subsurface = match rs.subsurface.as_deref() {
        None | Some("dipole") => SubsurfaceMode::Dipole,
        Some("mcrt") => SubsurfaceMode::Mcrt,
        Some(k) => {
            return Err(r.err(
                &format!("{}.murk:subsurface", rs.path),
                format!("{k:?}: want \"dipole\" or \"mcrt\""),
            ))
        }
    };
    let sampler = match rs.sampler.as_deref() {
        None | Some("stratified") => SamplerKind::Stratified,
        Some("independent") => SamplerKind::Independent,
        Some(k) => {
            return Err(r.err(
                &format!("{}.murk:sampler", rs.path),
                format!("{k:?}: want \"stratified\" or \"independent\""),
            ))
        }
    };
    let voxel = volumes
        .iter()
        .filter_map(region::voxel_size)
        .fold(f32::INFINITY, f32::min);
    let defaults = IntegratorSettings::default();
    let integrator = IntegratorSettings {
        kind,
        // The direct render's step: one voxel of the finest grid.
        step: rs.step.unwrap_or(if voxel.is_finite() {
            voxel
        } else {
            defaults.step
        }),
        shadow_step: rs.shadow_step,
        max_error: rs.max_error.unwrap_or(defaults.max_error),
        min_sample_distance: rs.min_sample_distance,
        max_depth: rs.max_depth.unwrap_or(defaults.max_depth),
        subsurface,
        shadow_cache: rs.shadow_cache.unwrap_or(defaults.shadow_cache),
    };
    let scene = Scene {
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
        meshes,
        levelsets: Vec::new(),
        hash,
        warnings: notices.warnings,
        notes: notices.notes,
    };
    scene.validate().map_err(|e| e.in_file(root))?;
    Ok(scene)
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
