//! `murk info FILE [--json]`: what is in a .vdb, .nvdb, .raw (+ sidecar), .gltf,
//! .glb, .obj, a scene file or a USD stage, as text or as JSON for scripts
//! (the same figures); for a scene file and a stage, what moves over the
//! shutter.

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::error::{Error, Result};
use crate::import::gltf::{mesh_info, CameraProjection, MeshFileInfo};
use crate::import::raw::{self, AxisOrder, ByteOrder, RawDtype};
use crate::import::vdb::{list_grids_with, GridInfo};
use crate::scene::LightSettings;

/// Said of every VDB: how murk reads it.
pub const VDB_READER_NOTES: [&str; 2] = [
    "read by murk's streaming VDB decoder, node by node (root tiles and the background included)",
    "inactive voxels read as 0 in fog volumes; murk's density away from active voxels is 0, whatever the file's background",
];

/// Said of every NanoVDB file.
pub const NVDB_READER_NOTES: [&str; 2] = [
    "read by murk's NanoVDB reader in place from the mapped file, node by node, into murk's own bricks",
    "inactive voxels read as 0 in fog volumes; murk's density away from active voxels is 0, whatever the file's background",
];

#[derive(Clone, Debug, Serialize)]
pub struct VdbFileInfo {
    pub file: String,
    /// "vdb" (OpenVDB) or "nvdb" (NanoVDB).
    pub format: String,
    pub grids: Vec<GridInfo>,
    pub reader_notes: Vec<String>,
}

#[derive(Clone, Debug, Serialize)]
pub struct RawFileInfo {
    pub file: String,
    /// Always "raw".
    pub format: String,
    pub sidecar: String,
    pub dims: [usize; 3],
    pub dtype: RawDtype,
    pub byte_order: ByteOrder,
    pub axis_order: AxisOrder,
    /// World extent (the unit cube when the sidecar has none).
    pub min: [f32; 3],
    pub max: [f32; 3],
    pub voxel_size: [f32; 3],
    pub voxels: u64,
    pub nonzero_voxels: u64,
    pub value_min: f32,
    pub value_max: f32,
    pub value_mean: f64,
    /// Bytes murk's dense f32 grid holds.
    pub memory_bytes: usize,
}

#[derive(Clone, Debug, Serialize)]
pub struct MeshReport {
    pub file: String,
    #[serde(flatten)]
    pub info: MeshFileInfo,
}

/// `murk info scene.toml`.
#[derive(Clone, Debug, Serialize)]
pub struct SceneReport {
    pub file: String,
    /// Always "scene".
    pub format: String,
    pub volumes: usize,
    pub meshes: usize,
    pub lights: usize,
    pub motion: crate::scene::MotionReport,
}

/// Everything `murk info` reports about one file.
#[derive(Clone, Debug, Serialize)]
#[serde(untagged)]
pub enum FileInfo {
    Vdb(VdbFileInfo),
    Raw(RawFileInfo),
    Mesh(MeshReport),
    Scene(SceneReport),
    #[cfg(feature = "usd")]
    Usd(Box<crate::import::usd::StageInfo>),
}

/// Read `path` (kind picked by extension) into its report.
pub fn file_info(path: &Path) -> Result<FileInfo> {
    file_info_with(path, false, &[])
}

/// `file_info`; `stats` decodes VDB values too; a scene file's or stage's
/// assets may also come from under `roots` (`--asset-root`).
pub fn file_info_with(path: &Path, stats: bool, roots: &[PathBuf]) -> Result<FileInfo> {
    use crate::fs::FileKind;
    let file = path.display().to_string();
    match FileKind::of(path) {
        FileKind::Vdb => Ok(FileInfo::Vdb(VdbFileInfo {
            file,
            format: "vdb".into(),
            grids: list_grids_with(path, stats)?,
            reader_notes: VDB_READER_NOTES.iter().map(|s| s.to_string()).collect(),
        })),
        FileKind::NanoVdb => Ok(FileInfo::Vdb(VdbFileInfo {
            file,
            format: "nvdb".into(),
            grids: crate::import::nanovdb::list_grids_with(path, stats)?,
            reader_notes: NVDB_READER_NOTES.iter().map(|s| s.to_string()).collect(),
        })),
        FileKind::Raw => raw_info(path).map(FileInfo::Raw),
        FileKind::Toml => scene_info(path, roots).map(FileInfo::Scene),
        FileKind::Gltf | FileKind::Glb | FileKind::Obj => Ok(FileInfo::Mesh(MeshReport {
            file,
            info: mesh_info(path)?,
        })),
        #[cfg(feature = "usd")]
        FileKind::Usd(_) => usd_info(path, &Default::default(), roots),
        #[cfg(not(feature = "usd"))]
        FileKind::Usd(_) => Err(super::usd::not_built(path)),
        k => Err(Error::invalid(
            path,
            "extension",
            format!("{:?}: info reads .vdb, .nvdb, .raw, .gltf, .glb, .obj, scene files (.toml) and USD stages (.usd, .usda, .usdc, .usdz)", k.extension()),
        )),
    }
}

fn raw_info(path: &Path) -> Result<RawFileInfo> {
    let side = raw::sidecar_path(path);
    let spec = raw::read_sidecar(path)?.ok_or_else(|| {
        Error::invalid(
            &side,
            "sidecar",
            "missing: a .raw needs NAME.raw.json with at least dims",
        )
    })?;
    let g = raw::load_raw(path, &spec, "sidecar")?;
    let d = &g.grid.data;
    let dims = [g.grid.nx, g.grid.ny, g.grid.nz];
    let (mut lo, mut hi, mut sum) = (f32::INFINITY, f32::NEG_INFINITY, 0f64);
    for v in d.iter() {
        lo = lo.min(*v);
        hi = hi.max(*v);
        sum += *v as f64;
    }
    Ok(RawFileInfo {
        file: path.display().to_string(),
        format: "raw".into(),
        sidecar: side.display().to_string(),
        dims,
        dtype: spec.dtype.unwrap_or_default(),
        byte_order: spec.byte_order.unwrap_or_default(),
        axis_order: spec.axis_order.unwrap_or_default(),
        min: g.min,
        max: g.max,
        voxel_size: [0, 1, 2].map(|i| (g.max[i] - g.min[i]) / dims[i] as f32),
        voxels: d.len() as u64,
        nonzero_voxels: d.iter().filter(|v| **v != 0.0).count() as u64,
        value_min: lo,
        value_max: hi,
        value_mean: sum / d.len() as f64,
        memory_bytes: std::mem::size_of_val(&d[..]),
    })
}

/// A stage's report at the `--frame` of `usd`.
#[cfg(feature = "usd")]
fn usd_info(path: &Path, usd: &super::usd::UsdArgs, roots: &[PathBuf]) -> Result<FileInfo> {
    // The stage's layers and assets inside its own folder and `roots`, as render reads them.
    let mut opts = usd.options();
    opts.assets = Some(super::asset_root(path, roots)?);
    let mut i = crate::import::usd::stage_info(path, &opts)?;
    // What moves needs the scene (the keys, the grids' bounds): read only
    // where a shutter opens.
    let open = |s: [f32; 2]| s[1] > s[0];
    let opens = opts
        .shutter
        .map_or_else(|| i.cameras.iter().any(|c| open(c.lens.shutter)), open);
    if opens {
        match crate::import::usd::load_stage(path, &opts) {
            Ok(scene) => i.motion = Some(crate::scene::motion::report(&scene)),
            Err(e) => i.warnings.push(format!(
                "motion is not listed: the stage does not render: {e}"
            )),
        }
    }
    Ok(FileInfo::Usd(Box::new(i)))
}

/// A scene file's report: what it holds and what moves over its shutter.
fn scene_info(path: &Path, roots: &[PathBuf]) -> Result<SceneReport> {
    let root = super::asset_root(path, roots)?;
    let s = crate::import::scene_file::load_scene_in(path, &root)?;
    Ok(SceneReport {
        file: path.display().to_string(),
        format: "scene".into(),
        volumes: s.volumes.len(),
        meshes: s.meshes.len(),
        lights: s.lights.len(),
        motion: crate::scene::motion::report(&s),
    })
}

/// The report of `murk info FILE [--stats] [--frame F] [--asset-root DIR]`,
/// for `--json`, the text form and the Python API's `murk.info`.
pub fn collect(
    file: &Path,
    stats: bool,
    usd: &super::usd::UsdArgs,
    roots: &[PathBuf],
) -> Result<FileInfo> {
    if crate::fs::FileKind::of(file).is_usd() {
        #[cfg(feature = "usd")]
        let i = usd_info(file, usd, roots)?;
        #[cfg(not(feature = "usd"))]
        let i = file_info_with(file, stats, roots)?;
        Ok(i)
    } else {
        usd.only_for_usd(file)?;
        file_info_with(file, stats, roots)
    }
}

/// `murk info --json`'s text.
pub fn json(info: &FileInfo) -> String {
    serde_json::to_string_pretty(info).expect("info serialises") + "\n"
}

fn bytes(n: usize) -> String {
    match n {
        n if n >= 1 << 20 => format!("{:.1} MiB", n as f64 / (1 << 20) as f64),
        n if n >= 1 << 10 => format!("{:.1} KiB", n as f64 / 1024.0),
        n => format!("{n} B"),
    }
}

fn opt<T: std::fmt::Display>(v: Option<T>) -> String {
    v.map_or("-".into(), |v| v.to_string())
}

/// One VDB grid of the text report; the file's strings (types, map,
/// notes quoting them) are escaped as error lines are: one line per field.
fn vdb_grid_text(s: &mut String, g: &GridInfo) {
    use std::fmt::Write;
    let esc = crate::error::one_line;
    let _ = writeln!(s, "grid {:?}", g.name);
    // What the class means for the render, as the scene file's default.
    let class = match g.class.as_str() {
        "level set" => "level set (renders as a surface)",
        c => c,
    };
    let _ = writeln!(
        s,
        "  type         {} ({}), {class}",
        esc(&g.value_type),
        esc(&g.grid_type)
    );
    match g.voxel_size {
        Some(v) => writeln!(s, "  voxel size   {v:?} ({})", esc(&g.map)),
        None => writeln!(s, "  voxel size   - ({})", esc(&g.map)),
    }
    .ok();
    match g.index_bbox {
        Some((a, b)) => writeln!(s, "  index bbox   {a:?} .. {b:?} (inclusive)"),
        None => writeln!(s, "  index bbox   - (empty)"),
    }
    .ok();
    if let Some((a, b)) = g.world_bbox {
        let _ = writeln!(
            s,
            "  world bbox   {a:?} .. {b:?} (index box ±1 voxel: trilinear support)"
        );
    }
    let _ = writeln!(
        s,
        "  active       {} voxels (OpenVDB's count)",
        g.active_voxels
    );
    let stats_hint = "- (murk info --stats decodes the values)";
    if g.class == "level set" {
        let inside = g.inside_voxels.map_or(stats_hint.into(), |n| {
            format!("{n} voxels (murk's fog: phi < 0)")
        });
        let _ = writeln!(s, "  inside       {inside}");
    }
    if let Some(n) = &g.nodes {
        let _ = writeln!(
            s,
            "  nodes        {} leaves, {} + {} internal, {} root tiles, {} active tiles",
            n.leaves, n.internal_32, n.internal_16, n.root_tiles, n.active_tiles
        );
    }
    let vec3 = g.value_type.starts_with("vec3");
    match (vec3, g.value_min, g.magnitude_min) {
        (false, Some(_), _) => writeln!(
            s,
            "  values       min {}  max {}  mean {}",
            opt(g.value_min),
            opt(g.value_max),
            opt(g.value_mean)
        ),
        (true, _, Some(_)) => writeln!(
            s,
            "  |v|          min {}  max {}  mean {}",
            opt(g.magnitude_min),
            opt(g.magnitude_max),
            opt(g.magnitude_mean)
        ),
        _ if g.nodes.is_some() && g.active_voxels > 0 => {
            writeln!(
                s,
                "  {:<13}{stats_hint}",
                if vec3 { "|v|" } else { "values" }
            )
        }
        _ => Ok(()),
    }
    .ok();
    let read = matches!(
        g.value_type.as_str(),
        "float" | "half" | "vec3s" | "vec3d" | "vec3h" | "vec3f" | "fp4" | "fp8" | "fp16" | "fpN"
    );
    let mem = match (g.memory_bytes, g.memory_exact) {
        (None, _) if read => stats_hint.into(),
        (None, _) => "- (not read by murk)".into(),
        (Some(n), true) => bytes(n),
        (Some(n), false) => format!("at most {} (--stats: exact)", bytes(n)),
    };
    let _ = writeln!(s, "  murk memory  {mem}");
    for w in &g.warnings {
        let _ = writeln!(s, "  warning      {}", esc(w));
    }
    for n in &g.notes {
        let _ = writeln!(s, "  note         {}", esc(n));
    }
}

/// The human-readable report.
pub fn text(info: &FileInfo) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    match info {
        FileInfo::Vdb(v) => {
            let kind = if v.format == "nvdb" {
                "NanoVDB"
            } else {
                "OpenVDB"
            };
            let _ = writeln!(s, "{}: {kind}, {} grid(s)", v.file, v.grids.len());
            for g in &v.grids {
                vdb_grid_text(&mut s, g);
            }
            for n in &v.reader_notes {
                let _ = writeln!(s, "note: {n}");
            }
        }
        FileInfo::Raw(r) => {
            let _ = writeln!(s, "{}: raw grid, sidecar {}", r.file, r.sidecar);
            let _ = writeln!(
                s,
                "  dims         {} x {} x {} ({:?}, {:?} endian, {:?} order)",
                r.dims[0], r.dims[1], r.dims[2], r.dtype, r.byte_order, r.axis_order
            );
            let _ = writeln!(s, "  extent       {:?} .. {:?}", r.min, r.max);
            let _ = writeln!(s, "  voxel size   {:?}", r.voxel_size);
            let _ = writeln!(
                s,
                "  voxels       {} ({} non-zero)",
                r.voxels, r.nonzero_voxels
            );
            let _ = writeln!(
                s,
                "  values       min {}  max {}  mean {}",
                r.value_min, r.value_max, r.value_mean
            );
            let _ = writeln!(s, "  murk memory  {}", bytes(r.memory_bytes));
        }
        #[cfg(feature = "usd")]
        FileInfo::Usd(u) => s.push_str(&crate::import::usd::info_text(u)),
        FileInfo::Scene(r) => {
            let _ = writeln!(
                s,
                "{}: murk scene file, {} volume(s), {} mesh(es), {} light(s)",
                r.file, r.volumes, r.meshes, r.lights
            );
            s.push_str(&r.motion.text());
        }
        FileInfo::Mesh(m) => {
            let i = &m.info;
            let tris: usize = i.meshes.iter().map(|x| x.triangles).sum();
            let _ = writeln!(
                s,
                "{}: {}, {} mesh(es), {} triangles, {} material(s), {} camera(s), {} light(s)",
                m.file,
                i.format,
                i.meshes.len(),
                tris,
                i.materials.len(),
                i.cameras.len(),
                i.lights.len()
            );
            for x in &i.meshes {
                let _ = writeln!(
                    s,
                    "mesh {:?}: {} triangles, {} vertices, material {:?}",
                    x.name, x.triangles, x.vertices, x.material
                );
            }
            for x in &i.materials {
                match &x.subsurface {
                    Some(ss) => {
                        let _ = write!(s, "material {:?}: subsurface", x.name);
                        if let Some(p) = &ss.preset {
                            let _ = write!(s, " preset {p}");
                        }
                        if let (Some(a), Some(p)) = (ss.sigma_a, ss.sigma_prime_s) {
                            let _ = write!(s, " sigma_a {a:?} sigma_prime_s {p:?}");
                        }
                        if let Some(e) = ss.eta {
                            let _ = write!(s, " eta {e}");
                        }
                        if let Some(k) = ss.scale {
                            let _ = write!(s, " scale {k}");
                        }
                        let src = x.source.as_deref().unwrap_or("");
                        let _ = writeln!(s, " (from {src}), base color {:?}", x.color);
                    }
                    None => {
                        let _ =
                            writeln!(s, "material {:?}: {} color {:?}", x.name, x.kind, x.color);
                    }
                }
            }
            for c in &i.cameras {
                let proj = match c.projection {
                    CameraProjection::Perspective {
                        yfov_degrees,
                        aspect_ratio,
                    } => match aspect_ratio {
                        Some(a) => format!("perspective, yfov {yfov_degrees} deg, aspect {a}"),
                        None => format!("perspective, yfov {yfov_degrees} deg"),
                    },
                    CameraProjection::Orthographic { xmag, ymag } => {
                        format!("orthographic, xmag {xmag} ymag {ymag}")
                    }
                };
                let _ = writeln!(
                    s,
                    "camera {:?}: {proj}, at {:?} looking {:?} up {:?}",
                    c.name, c.position, c.forward, c.up
                );
            }
            for l in &i.lights {
                let _ = writeln!(s, "light {}", light_line(l));
            }
            for e in &i.extras {
                let _ = writeln!(s, "extras of {}: {}", e.owner, e.keys.join(", "));
            }
            for w in &i.warnings {
                let _ = writeln!(s, "warning: {w}");
            }
        }
    }
    s
}

/// One light in words, in murk's (radiometric) units.
fn light_line(l: &LightSettings) -> String {
    let times = |scale: f32| {
        if scale == 1.0 {
            String::new()
        } else {
            format!(" × {scale}")
        }
    };
    match l {
        LightSettings::Mesh { mesh } => format!("emissive mesh {mesh}"),
        LightSettings::Point {
            position,
            intensity,
            scale,
        } => format!(
            "point at {position:?}: intensity {intensity:?}{} W/sr",
            times(*scale)
        ),
        LightSettings::Spot {
            from,
            to,
            intensity,
            coneangle,
            conedelta,
            scale,
        } => format!(
            "spot at {from:?} towards {to:?}: intensity {intensity:?}{} W/sr, cone {coneangle} deg, falloff {conedelta} deg",
            times(*scale)
        ),
        LightSettings::Distant {
            direction,
            from,
            to,
            l,
            scale,
            angle,
        } => {
            let dir = match (direction, from, to) {
                (Some(d), _, _) => format!("travelling {d:?}"),
                (None, f, t) => format!(
                    "from {:?} to {:?}",
                    f.unwrap_or([0.0; 3]),
                    t.unwrap_or([0.0, 0.0, 1.0])
                ),
            };
            let size = if *angle > 0.0 {
                format!(", {angle} deg wide")
            } else {
                String::new()
            };
            format!(
                "distant {dir}: irradiance {l:?}{} W/m²{size}",
                times(*scale)
            )
        }
        LightSettings::Environment {
            radiance,
            map,
            rotate,
            scale,
            ..
        } => {
            let what = match (radiance, map) {
                (Some(r), _) => format!("radiance {r:?}"),
                (None, Some(m)) => format!("map {}", m.display()),
                (None, None) => "no radiance".to_string(),
            };
            let rot = rotate.map_or(String::new(), |r| format!(", rotated {r:?} deg"));
            format!("environment: {what}{}{rot} W/(m² sr)", times(*scale))
        }
        LightSettings::Rect(a)
        | LightSettings::Disk(a)
        | LightSettings::Sphere(a)
        | LightSettings::Cylinder(a) => {
            let light = crate::light::Light::new(l);
            let (kind, radiance) = match &light {
                crate::light::Light::Area(al) => (
                    format!("{:?}", crate::light::shape_kind(l).expect("area")),
                    al.l,
                ),
                _ => (String::new(), crate::Rgb::ZERO),
            };
            let t = a.transform.translate.unwrap_or([0.0; 3]);
            format!(
                "area {kind} at {t:?}: radiance {:?} W/(m² sr){}",
                radiance.to_array(),
                if a.two_sided { ", two-sided" } else { "" }
            )
        }
    }
}
