//! Direct render: `murk render smoke.vdb` (or `grid.raw` with its sidecar,
//! or a glTF, `direct_mesh.rs`) without a scene file. For a grid: one grid
//! volume, σ from flags, a camera that frames the grid's world box in a
//! right-handed world (`camera/framing.rs`) and a key light; single scattering when
//! σs > 0, else the emission integrator with Le = σa (then beauty = 1 − Tr
//! for a pure absorber: an opacity preview on black).

use std::path::Path;

use clap::Args;
use glam::Vec3A;

use crate::camera::framing::{frame_camera, key_light};
pub use crate::camera::framing::{Up, View};
use crate::error::{Error, Result};
use crate::fs::FileKind;
use crate::import::raw;
use crate::math::Bounds3;
use crate::phase::PhaseFunction;
use crate::scene::settings::non_negative3;
use crate::scene::{BackgroundSettings, FilmSettings, IntegratorKind, IntegratorSettings, Scene};
use crate::volume::{Density, Region};
use crate::Rgb;

/// Default image size of a direct render (a scene file sets its own).
pub const DIRECT_WIDTH: u32 = 512;
pub const DIRECT_HEIGHT: u32 = 512;
/// Full field of view of the framing camera, degrees.
pub const DIRECT_FOV: f32 = crate::camera::framing::FRAMING_FOV;

/// The flags of a direct render; every one is an error with a .toml scene.
// These comments are the --help text, where `[x]` is the default, not a link.
#[allow(rustdoc::broken_intra_doc_links)]
#[derive(Args, Debug, Clone, Default)]
pub struct DirectArgs {
    /// Direct render: camera placement around the bounds (a glTF's own camera otherwise).
    #[arg(long, value_enum)]
    pub view: Option<View>,
    /// Direct render: the data's up axis for --view [y].
    #[arg(long, value_enum)]
    pub up: Option<Up>,
    /// Direct render: image width in pixels [512; a missing side follows a glTF camera's aspect, else square].
    #[arg(long)]
    pub width: Option<u32>,
    /// Direct render: image height in pixels [512].
    #[arg(long)]
    pub height: Option<u32>,
    /// Direct render: volume integrator, emission, single or volpath [a grid: single when σs > 0; a glTF: single].
    #[arg(long, value_parser = parse_integrator)]
    pub integrator: Option<IntegratorKind>,
    /// Direct render: absorption coefficient per world unit at density 1, `A` or `R,G,B` [1].
    #[arg(long, value_parser = parse_rgb, allow_hyphen_values = true)]
    pub sigma_a: Option<[f32; 3]>,
    /// Direct render: scattering coefficient, `S` or `R,G,B` [0]; > 0 selects single scattering.
    #[arg(long, value_parser = parse_rgb, allow_hyphen_values = true)]
    pub sigma_s: Option<[f32; 3]>,
    /// Direct render: multiplies every density value [1].
    #[arg(long, allow_hyphen_values = true)]
    pub density_scale: Option<f32>,
    /// Direct render: Henyey–Greenstein asymmetry g in (−1, 1) [0, isotropic].
    #[arg(long, allow_hyphen_values = true)]
    pub g: Option<f32>,
    /// Direct render: VDB grid name [density, or the only grid].
    #[arg(long)]
    pub grid: Option<String>,
    /// Direct render: a second VDB grid (heat, temperature) whose value is the emitted radiance per unit length, white.
    #[arg(long)]
    pub emission_grid: Option<String>,
    /// Direct render: blackbody temperature scale, T_K = S · temperature [1].
    #[arg(long, allow_hyphen_values = true)]
    pub temperature_scale: Option<f32>,
    /// Direct render: fire brightness, the blackbody's intensity (or the emission grid's Le) [1].
    #[arg(long, allow_hyphen_values = true)]
    pub intensity: Option<f32>,
    /// Direct render: no emission from fire grids (temperature, flame, heat): the file renders as density alone.
    #[arg(long)]
    pub no_emission: bool,
    /// Direct render: the temperature grid's units, blender (1000 K per unit), houdini (5000 K per unit) or kelvin [auto: from the file's metadata and range].
    #[arg(long, value_name = "PRESET")]
    pub fire: Option<String>,
    /// Direct render: a level-set grid renders its interior as fog (density 1 where phi < 0), not as a surface.
    #[arg(long)]
    pub as_fog: bool,
}

fn parse_integrator(s: &str) -> std::result::Result<IntegratorKind, String> {
    match s {
        "emission" => Ok(IntegratorKind::Emission),
        "single" => Ok(IntegratorKind::Single),
        "volpath" => Ok(IntegratorKind::Volpath),
        _ => Err(format!("{s:?} is not emission, single or volpath")),
    }
}

fn parse_rgb(s: &str) -> std::result::Result<[f32; 3], String> {
    let v: Vec<f32> = s
        .split(',')
        .map(|x| x.trim().parse::<f32>().map_err(|e| format!("{x:?}: {e}")))
        .collect::<std::result::Result<_, _>>()?;
    match v[..] {
        [a] => Ok([a; 3]),
        [r, g, b] => Ok([r, g, b]),
        _ => Err(format!("needs 1 or 3 numbers, got {}", v.len())),
    }
}

impl DirectArgs {
    /// The flags given, by name (for the error when a scene file is used).
    pub fn given(&self) -> Vec<&'static str> {
        let mut v = vec![];
        let flags = [
            (self.view.is_some(), "--view"),
            (self.up.is_some(), "--up"),
            (self.width.is_some(), "--width"),
            (self.height.is_some(), "--height"),
            (self.integrator.is_some(), "--integrator"),
        ];
        for (on, name) in flags {
            if on {
                v.push(name);
            }
        }
        v.extend(self.grid_flags());
        v
    }

    /// The given flags that only a grid (.vdb/.raw) direct render takes.
    pub fn grid_flags(&self) -> Vec<&'static str> {
        let mut v = Vec::new();
        let flags = [
            (self.sigma_a.is_some(), "--sigma-a"),
            (self.sigma_s.is_some(), "--sigma-s"),
            (self.density_scale.is_some(), "--density-scale"),
            (self.g.is_some(), "--g"),
            (self.grid.is_some(), "--grid"),
            (self.emission_grid.is_some(), "--emission-grid"),
            (self.temperature_scale.is_some(), "--temperature-scale"),
            (self.intensity.is_some(), "--intensity"),
            (self.no_emission, "--no-emission"),
            (self.fire.is_some(), "--fire"),
            (self.as_fog, "--as-fog"),
        ];
        for (on, name) in flags {
            if on {
                v.push(name);
            }
        }
        v
    }

    /// The image size: --width/--height; a missing side follows `aspect`
    /// (width/height) when there is one, else equals the other (square);
    /// 512 wide by default.
    pub fn size(&self, aspect: Option<f32>) -> Result<(u32, u32)> {
        let side = |v: f32| (v.round() as u32).max(1);
        let a = aspect.unwrap_or(DIRECT_WIDTH as f32 / DIRECT_HEIGHT as f32);
        let (w, h) = match (self.width, self.height) {
            (Some(w), Some(h)) => (w, h),
            (Some(w), None) => (w, side(w as f32 / a)),
            (None, Some(h)) => (side(h as f32 * a), h),
            (None, None) => (DIRECT_WIDTH, side(DIRECT_WIDTH as f32 / a)),
        };
        for (flag, v) in [("width", w), ("height", h)] {
            if v == 0 || v > 1 << 16 {
                return Err(Error::setting(
                    flag,
                    format!("must be in 1..=65536, got {v}"),
                ));
            }
        }
        Ok((w, h))
    }
}

/// The scene of a direct render of a .vdb or .raw file (a level-set
/// grid: `direct_levelset.rs`, unless --as-fog).
pub fn build_scene(path: &Path, a: &DirectArgs) -> Result<Scene> {
    let vdb = FileKind::of(path) == FileKind::Vdb;
    if vdb && !a.as_fog && crate::import::scene_levelset::is_level_set(path, a.grid.as_deref())? {
        let fog = a.grid_flags().into_iter().find(|f| *f != "--grid");
        if let Some(f) = fog {
            return Err(Error::setting(
                f.trim_start_matches('-'),
                format!(
                    "{f} applies to fog: the grid of {} is a level set, rendered as a surface \
                     (add --as-fog to render its interior as fog)",
                    path.display()
                ),
            ));
        }
        let (width, height) = a.size(None)?;
        let o = super::direct_levelset::Options {
            grid: a.grid.as_deref(),
            view: a.view.unwrap_or_default(),
            up: a.up.unwrap_or_default(),
            width,
            height,
            fov: DIRECT_FOV,
            integrator: a.integrator,
            flags: format!("{a:?}"),
        };
        return super::direct_levelset::build_scene(path, &o);
    }
    if !vdb && a.as_fog {
        return Err(Error::setting(
            "as-fog",
            format!("applies to a level-set .vdb, not to {}", path.display()),
        ));
    }
    let sigma_a = a.sigma_a.unwrap_or([1.0; 3]);
    let sigma_s = a.sigma_s.unwrap_or([0.0; 3]);
    non_negative3("sigma-a", sigma_a)?;
    non_negative3("sigma-s", sigma_s)?;
    let k = a.density_scale.unwrap_or(1.0);
    crate::scene::settings::scale_factor("density-scale", k)?;
    let phase = match a.g {
        None => PhaseFunction::Isotropic,
        Some(g) => {
            let p = PhaseFunction::HenyeyGreenstein { g };
            p.validate()
                .map_err(|_| Error::setting("g", format!("must be in (-1, 1), got {g}")))?;
            p
        }
    };
    let mut notices = crate::scene::Notices::default();
    let mut hash = crate::scene::fnv1a(crate::scene::FNV_OFFSET, b"murk direct render");
    hash = crate::scene::fnv1a(hash, format!("{a:?}").as_bytes());
    let (density, emission, extent) = match FileKind::of(path) {
        FileKind::Vdb | FileKind::NanoVdb => {
            // Streamed: a dense cloud's file is never held whole.
            let (density, mut b, empty) =
                crate::import::load_vdb_density_file(path, a.grid.as_deref(), &mut hash)?;
            let grids = crate::import::list_grids(path, false)?;
            if let Some(w) = empty {
                notices.warn(w);
            }
            if matches!(&density, Density::Sparse(g) if g.index_bbox().is_none()) {
                b = empty_framing(path, a, &grids, b, &mut notices);
            }
            let (emission, glow, note) = fire_emission(path, a, k, &grids, &mut notices)?;
            if let Some(g) = glow {
                b = b.union(&g);
            }
            notices.notes.splice(0..0, note);
            (density, emission, b)
        }
        FileKind::Raw => {
            for (flag, on) in [
                ("grid", a.grid.is_some()),
                ("emission-grid", a.emission_grid.is_some()),
                ("temperature-scale", a.temperature_scale.is_some()),
                ("intensity", a.intensity.is_some()),
                ("fire", a.fire.is_some()),
            ] {
                if on {
                    return Err(Error::setting(
                        flag,
                        "names a grid of a .vdb, not of a .raw",
                    ));
                }
            }
            let spec = raw::read_sidecar(path)?.ok_or_else(|| {
                Error::invalid(
                    raw::sidecar_path(path),
                    "sidecar",
                    "missing: a direct render of a .raw needs NAME.raw.json with dims",
                )
            })?;
            let want = raw::check_size(path, &spec, "sidecar")?;
            let bytes = crate::fs::read_capped(path, want)?;
            hash = crate::scene::fnv1a(hash, &bytes);
            let g = raw::load_raw_from(path, &bytes, &spec, "sidecar")?;
            if let Some(w) = g.empty_warning(path) {
                notices.warn(w);
            }
            let b = Bounds3::new(Vec3A::from(g.min), Vec3A::from(g.max));
            (Density::Dense(g.grid), None, b)
        }
        k => {
            return Err(Error::invalid(
                path,
                "extension",
                format!("{:?} is not .vdb, .nvdb or .raw", k.extension()),
            ))
        }
    };
    let (width, height) = a.size(None)?;
    let film = FilmSettings::new(width, height);
    let camera = frame_camera(
        &extent,
        a.view.unwrap_or_default(),
        a.up.unwrap_or_default(),
        DIRECT_FOV,
    );
    let scattering = sigma_s.iter().any(|s| *s > 0.0);
    let integrator = IntegratorSettings {
        kind: a.integrator.unwrap_or(if scattering {
            IntegratorKind::Single
        } else {
            IntegratorKind::Emission
        }),
        // No step: voxel-derived steps (volume::step), as a scene file and a
        // USD stage without one take them, so all three render alike.
        ..IntegratorSettings::default()
    };
    // Irradiance 4π at the centre: an optically thin, white, isotropic
    // medium then shows radiance ≈ its scattering optical depth.
    let lights = vec![key_light(&extent, &camera, 4.0 * std::f32::consts::PI)];
    // Fire (a blackbody, or an emission grid's white Le) replaces the
    // opacity preview's Le = σa·density.
    let emission = match (emission, scattering) {
        (Some(e), _) => e,
        (None, true) => crate::volume::Emission::None,
        (None, false) => crate::volume::Emission::density(Vec3A::from(sigma_a) * k),
    };
    let region = Region {
        density,
        emission,
        extent,
        to_world: glam::Affine3A::IDENTITY,
        // σ(p) = scale·density(p)·σ_base, as a scene file's density_scale.
        sigma_a: Vec3A::from(sigma_a) * k,
        sigma_s: Vec3A::from(sigma_s) * k,
        phase,
        colour: crate::volume::ColourGrids::default(),
        name: path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default(),
        // A vel/velocity/v grid beside the density blurs it over an open
        // shutter (`--shutter`); nothing moves behind a closed one.
        motion: crate::volume::RegionMotion {
            keys: Vec::new(),
            velocity: crate::import::velocity::load(path, None, 1.0, "velocity")?,
        },
    };
    // A scene file's range checks (σt and le at the densest voxel, the
    // optical depth across the box), blaming the flags that set them.
    let coefficient = if k != 1.0 {
        "density-scale"
    } else if sigma_s.iter().fold(0f32, |m, v| m.max(*v))
        >= sigma_a.iter().fold(0f32, |m, v| m.max(*v))
    {
        "sigma-s"
    } else {
        "sigma-a"
    };
    let le = match &region.emission {
        crate::volume::Emission::Density { le } => le.max_element(),
        _ => 0.0,
    };
    let keys = crate::import::scene_checks::RangeKeys {
        extent: "grid".into(),
        transform: "grid".into(),
        coefficient: coefficient.into(),
        le: "sigma-a".into(),
    };
    crate::import::scene_checks::check_region_limits(&region, le, &keys)
        .map_err(|e| e.in_file(path))?;
    let scene = Scene {
        camera,
        film,
        integrator,
        background: BackgroundSettings::default(),
        volumes: vec![region],
        lights,
        light_names: Vec::new(),
        meshes: Vec::new(),
        mesh_motion: Vec::new(),
        light_motion: Vec::new(),
        levelsets: Vec::new(),
        hash,
        warnings: notices.warnings,
        notes: notices.notes,
    };
    scene.validate().map_err(|e| e.in_file(path))?;
    Ok(scene)
}

/// The box a direct render frames when its density grid is empty space:
/// the world boxes of the file's other grids (a temperature or velocity
/// grid may still hold voxels), else the density's own stand-in box
/// (`SparseGrid::default_extent`: its index-origin voxel). Says which.
fn empty_framing(
    path: &Path,
    a: &DirectArgs,
    grids: &[crate::import::vdb::GridInfo],
    own: Bounds3,
    notices: &mut crate::scene::Notices,
) -> Bounds3 {
    let density = a.grid.as_deref().unwrap_or("density");
    let others: Vec<_> = grids
        .iter()
        .filter(|g| g.name != density)
        .filter_map(|g| g.world_bbox.map(|b| (&g.name, b)))
        .collect();
    let file = path.file_name().unwrap_or_default().to_string_lossy();
    if others.is_empty() {
        notices.note(format!(
            "{file}: nothing in the file has voxels: framing the grid's index-origin voxel"
        ));
        return own;
    }
    let names: Vec<String> = others.iter().map(|(n, _)| format!("'{n}'")).collect();
    notices.note(format!(
        "{file}: the density is empty: framing the file's other grids ({})",
        names.join(", ")
    ));
    others.iter().fold(Bounds3::EMPTY, |acc, (_, (lo, hi))| {
        acc.union(&Bounds3::new(Vec3A::from(*lo), Vec3A::from(*hi)))
    })
}

/// The fire of a direct VDB render: `--emission-grid` (Le = intensity ×
/// grid, white), else the fire-field rule (`emission_from_fields`: a
/// `temperature` grid → blackbody with the pyro defaults and the `--fire`
/// units, `flame`/`heat` its intensity grid; `flame`/`heat` alone → grid
/// emission) over the file's grids (`grids`) other than the density; none
/// with `--no-emission`. Returns the emission, the bounds of the grid that
/// glows, and the note saying what was picked; warnings and the fire
/// units' note go to `notices`.
fn fire_emission(
    path: &Path,
    a: &DirectArgs,
    k: f32,
    grids: &[crate::import::vdb::GridInfo],
    notices: &mut crate::scene::Notices,
) -> Result<(
    Option<crate::volume::Emission>,
    Option<Bounds3>,
    Option<String>,
)> {
    use crate::scene::emission::{
        emission_from_fields, EmissionContext, EmissionKind, EmissionSettings,
    };
    use crate::scene::fire::{FirePreset, FireSyntax};
    for (flag, v, positive) in [
        ("temperature-scale", a.temperature_scale, true),
        ("intensity", a.intensity, false),
    ] {
        if let Some(x) = v {
            if !(x.is_finite() && (x > 0.0 || (!positive && x == 0.0))) {
                let want = if positive { "> 0" } else { ">= 0" };
                return Err(Error::setting(
                    flag,
                    format!("must be finite and {want}, got {x}"),
                ));
            }
        }
    }
    if let Some(f) = &a.fire {
        let p = FirePreset::parse(f).map_err(|m| Error::setting("fire", m).in_file(path))?;
        crate::scene::fire::check_explicit(p, a.temperature_scale.is_some())
            .map_err(|m| Error::setting("fire", m.replace("them", "--temperature-scale")))?;
    }
    if a.no_emission {
        for (flag, on) in [
            ("emission-grid", a.emission_grid.is_some()),
            ("temperature-scale", a.temperature_scale.is_some()),
            ("intensity", a.intensity.is_some()),
            ("fire", a.fire.is_some()),
        ] {
            if on {
                return Err(Error::setting(flag, "contradicts --no-emission"));
            }
        }
        return Ok((None, None, None));
    }
    let density = a.grid.as_deref().unwrap_or("density");
    let names: Vec<&str> = grids
        .iter()
        .map(|g| g.name.as_str())
        .filter(|n| *n != density)
        .collect();
    let picked = a.emission_grid.is_none();
    let settings = match &a.emission_grid {
        Some(g) => Some(EmissionSettings::grid(g)),
        None => emission_from_fields(&names, None),
    };
    let Some(mut e) = settings else {
        for (flag, on) in [
            ("temperature-scale", a.temperature_scale.is_some()),
            ("intensity", a.intensity.is_some()),
            ("fire", a.fire.is_some()),
        ] {
            if on {
                return Err(Error::setting(
                    flag,
                    format!(
                        "{} has no temperature, flame or heat grid to emit (give --emission-grid NAME)",
                        path.display()
                    ),
                ));
            }
        }
        return Ok((None, None, None));
    };
    let mut le = Rgb::ZERO;
    match e.kind {
        EmissionKind::Blackbody => {
            e.scale = a.temperature_scale;
            e.intensity = a.intensity;
            e.fire = a.fire.clone();
        }
        EmissionKind::Grid => {
            for (flag, on) in [
                ("temperature-scale", a.temperature_scale.is_some()),
                ("fire", a.fire.is_some()),
            ] {
                if on {
                    return Err(Error::setting(
                        flag,
                        "applies to blackbody emission from a temperature grid, not to grid emission",
                    ));
                }
            }
            le = Rgb::splat(a.intensity.unwrap_or(1.0));
        }
    }
    let load = |name: &str, _key: &str| {
        crate::import::read_density(path, Some(name))
            .map(|r| crate::import::vdb::emission_grid(path, r))
    };
    let emission = if le == Rgb::ZERO && e.kind == EmissionKind::Grid {
        // --intensity 0: a dark fire, not an error.
        crate::volume::Emission::None
    } else {
        let mut cx = EmissionContext {
            file: path,
            syntax: FireSyntax::Direct,
            notices,
        };
        e.to_emission("fire", le, k, &mut cx, load)
            .map_err(|err| err.in_file(path))?
    };
    let glow = match emission.glow_grid() {
        Some(Density::Sparse(g)) => Some(g.world_bounds()).filter(|b| !b.is_empty()),
        _ => None,
    };
    let note = picked.then(|| {
        let file = path.file_name().unwrap_or_default().to_string_lossy();
        match (&emission, e.kind) {
            (crate::volume::Emission::Blackbody(b), _) => format!(
                "{file}: blackbody emission from its temperature grid ({}, cutoff {} K, intensity {}{}); --no-emission turns it off",
                match (b.scale, b.offset) {
                    (1.0, 0.0) => "kelvin as stored".to_string(),
                    (s, 0.0) => format!("T = {s} K × temperature"),
                    (s, o) => format!("T = {s} K × temperature + {o} K"),
                },
                b.cutoff,
                e.intensity.unwrap_or(1.0),
                e.intensity_grid
                    .as_ref()
                    .map_or(" × density".to_string(), |g| format!(" × {g}")),
            ),
            (_, EmissionKind::Blackbody) => format!(
                "{file}: its temperature grid emits nothing (intensity 0); --no-emission turns it off"
            ),
            (_, EmissionKind::Grid) => format!(
                "{file}: grid emission from its {} grid (Le {} × grid, white); --no-emission turns it off",
                e.grid.as_deref().unwrap_or_default(),
                le.x
            ),
        }
    });
    Ok((Some(emission), glow, note))
}
