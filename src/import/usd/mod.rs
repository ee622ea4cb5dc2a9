//! USD stages (.usda, .usdc, .usdz) → scene IR, read with the pure-Rust
//! `openusd` 0.6 crate (feature `usd`). docs/user/usd.md maps every schema
//! and attribute; in short:
//! - UsdVolVolume → one region (`volume.rs` reads it, `region.rs` builds
//!   it), shaded by its bound volume material (`binding.rs`,
//!   `volume_shader.rs`), UsdGeomMesh → triangles with a UsdPreviewSurface
//!   or `murk:subsurface:*` material (`mesh.rs`), UsdGeomPointInstancer →
//!   instances of its prototypes (`instancer.rs`), UsdGeomCamera → the
//!   camera (`camera.rs`), SphereLight / DistantLight → point, spot and
//!   distant lights (`light.rs`), RenderSettings → resolution, camera and
//!   `murk:*` film and integrator settings (`render_settings.rs`);
//! - visibility, purpose, active and instanceable prims as Hydra shows them
//!   (`imageable.rs`); the scene IR is assembled in `scene.rs`;
//! - other prims murk cannot render are skipped with one warning line each;
//! - murk renders in stage space (so the EXR's worldToCamera matches the
//!   stage); `upAxis` orients the camera that frames a stage without one,
//!   `metersPerUnit` sets the default subsurface `scale` (mm⁻¹ → stage units).
//!
//! openusd 0.6's gaps, handled here: resolved paths of
//! time-sampled assets come back empty (resolved against the authoring
//! layer in `read.rs`); only local-to-parent matrices exist (world
//! transforms are composed in `read.rs`); a panic inside it is caught.

mod binding;
mod camera;
mod dome;
mod imageable;
mod info;
mod instancer;
mod light;
mod mesh;
mod names;
mod read;
mod region;
mod render_settings;
mod rooted;
mod scene;
mod shader_input;
mod volume;
mod volume_shader;

use std::cell::Cell;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;

use openusd::usd;
use serde::Serialize;

pub use camera::{camera_settings, CameraPrim, UsdLens};
pub use light::{distant_factor, light_frame, LightPrim};
pub use mesh::MeshPrim;
pub use render_settings::RenderSettingsPrim;
pub use volume::{FieldPrim, VolumePrim};
pub use volume_shader::VolumeLook;

use crate::error::{Error, Result};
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
    /// `--width`, `--height`: the film size over RenderSettings' resolution
    /// (one side alone keeps its aspect); the camera's aperture is fitted
    /// to it by the aspect ratio conform policy as to any size.
    pub width: Option<u32>,
    pub height: Option<u32>,
    /// The shutter (time codes from the frame) that moving prims' time
    /// samples are read over, the CLI's `--shutter` or `--no-motion`'s
    /// closed one (None: the camera's `shutter:open`/`shutter:close`).
    pub shutter: Option<[f32; 2]>,
}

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
    /// What moves over the render's shutter (`murk info` fills it when
    /// the shutter is open: it reads the scene).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub motion: Option<crate::scene::MotionReport>,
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

/// The stage's start and end time codes: `startTimeCode`/`endTimeCode`,
/// else the older `startFrame`/`endFrame` (as UsdStage reads them), else 0.
fn time_codes(stage: &usd::Stage) -> (f64, f64) {
    let meta = |k: &str| {
        stage
            .stage_metadata(k)
            .ok()
            .flatten()
            .as_ref()
            .and_then(read::scalar)
    };
    let start = meta("startTimeCode").or_else(|| meta("startFrame"));
    let end = meta("endTimeCode").or_else(|| meta("endFrame"));
    match (start, end) {
        (Some(s), Some(e)) => (s, e),
        (Some(s), None) => (s, s),
        (None, Some(e)) => (e, e),
        (None, None) => (stage.start_time_code(), stage.end_time_code()),
    }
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
    let (start, _) = time_codes(&stage);
    let time = opts.frame.unwrap_or(start);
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
        start_time_code: time_codes(&r.stage).0,
        end_time_code: time_codes(&r.stage).1,
        time: r.time,
        default_prim: r.stage.default_prim().map(|t| t.as_str().to_string()),
        volumes: Vec::new(),
        meshes: Vec::new(),
        cameras: Vec::new(),
        lights: Vec::new(),
        render_settings: None,
        warnings: Vec::new(),
        reader_notes: Vec::new(),
        motion: None,
    };
    let settings_path = match meta("renderSettingsPrimPath") {
        Some(openusd::sdf::Value::String(s)) => Some(s),
        _ => None,
    };
    let mut shown = imageable::Imageable::default();
    let mut subdivided = Vec::new();
    // Prototypes render only through their instancers.
    let mut prototypes: Vec<String> = Vec::new();
    for p in &prims {
        if r.type_name(p)? == "PointInstancer" {
            prototypes.extend(r.targets(p, "prototypes")?);
        }
    }
    let under = |p: &str, root: &str| {
        p == root || (p.starts_with(root) && p[root.len()..].starts_with('/'))
    };
    let mut instances = 0usize;
    for p in prims.clone() {
        if prototypes.iter().any(|root| under(&p, root)) || !shown.renders(r, &p)? {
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
            "PointInstancer" => {
                let inst = instancer::read(r, &p, instances)?;
                let place = Placement {
                    world: inst.world,
                    name: p.clone(),
                    depth: 0,
                };
                instance(r, &inst, &place, &prims, &mut info, &mut instances)?;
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
                    info.render_settings = Some(render_settings::render_settings(r, &p)?);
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

/// Where an instancer's instances go: its world transform (an outer
/// instance's, for a nested one), the name its instances are given under,
/// and how deep it is nested.
struct Placement {
    world: glam::DMat4,
    name: String,
    depth: usize,
}

/// The Volumes and Meshes of an instancer's prototypes, once per visible
/// instance (each Volume read once, its copies sharing the fields; `prims`
/// is the stage's traversal, parents first), and those of the
/// PointInstancers inside them, once per outer instance; `count` is the
/// stage's instances so far, against `limits::MAX_USD_INSTANCES`.
fn instance(
    r: &mut Reader,
    inst: &instancer::Instancer,
    place: &Placement,
    prims: &[String],
    info: &mut StageInfo,
    count: &mut usize,
) -> Result<()> {
    let under = |p: &str, root: &str| {
        p == root || (p.starts_with(root) && p[root.len()..].starts_with('/'))
    };
    *count += inst.instances.len();
    if place.depth >= instancer::MAX_NESTING {
        return Err(r.err(
            &inst.path,
            format!(
                "PointInstancers nested more than {} deep (instancer::MAX_NESTING); a prototype \
                 that holds its own instancer never ends",
                instancer::MAX_NESTING
            ),
        ));
    }
    // Per prototype: its prims with their transform from the root's parent.
    let mut parts: Vec<Vec<(String, String, glam::DMat4)>> = Vec::new();
    for root in &inst.prototypes {
        let mut shown = imageable::Imageable::default();
        let mut part = Vec::new();
        // Prototypes of instancers inside this prototype: only through them.
        let mut inner: Vec<String> = Vec::new();
        for p in prims.iter().filter(|p| under(p, root)) {
            if inner.iter().any(|q| under(p, q)) || !shown.renders(r, p)? {
                continue;
            }
            let t = r.type_name(p)?;
            if matches!(t.as_str(), "Volume" | "Mesh" | "PointInstancer") {
                if t == "PointInstancer" {
                    inner.extend(r.targets(p, "prototypes")?);
                }
                let m = instancer::in_prototype(r, root, p)?;
                part.push((p.clone(), t, m));
            }
        }
        parts.push(part);
    }
    let mut read: std::collections::HashMap<String, VolumePrim> = Default::default();
    for &(i, k, trs) in &inst.instances {
        let m = place.world * trs;
        for (p, t, local) in &parts[k] {
            let world = m * *local;
            let of = instancer::InstanceOf {
                instancer: inst.path.clone(),
                prim: p.clone(),
                index: i,
                outer: (place.depth > 0).then_some(place.world),
                local: *local,
            };
            let root = &inst.prototypes[k];
            let tail = &p[root.rfind('/').map_or(0, |j| j)..];
            let name = format!("{}/instance_{i}{tail}", place.name);
            match t.as_str() {
                "Mesh" => {
                    let mut mp = mesh::read_at(r, p, world)?;
                    mp.path = name.clone();
                    mp.mesh.name = name;
                    mp.instance_of = Some(of);
                    info.meshes.push(mp);
                }
                "PointInstancer" => {
                    let nested = instancer::read(r, p, *count)?;
                    let at = Placement {
                        world,
                        name,
                        depth: place.depth + 1,
                    };
                    instance(r, &nested, &at, prims, info, count)?;
                }
                _ => {
                    if !read.contains_key(p) {
                        let v = volume::read(r, p)?;
                        read.insert(p.clone(), v);
                    }
                    let mut v = read[p].clone();
                    v.path = name;
                    v.set_world(world, of);
                    info.volumes.push(v);
                }
            }
        }
    }
    Ok(())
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
        let (mut r, info) = read_stage(path, opts)?;
        guard(path, || scene::to_scene(&mut r, &info, opts))?
    })
}
