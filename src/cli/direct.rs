//! Direct render: `murk render smoke.vdb` (or `grid.raw` with its sidecar)
//! without a scene file. One grid volume, σ from flags, a camera that frames
//! the grid's world box and a key light; single scattering when σs > 0, else
//! the emission integrator with Le = σa (then beauty = 1 − Tr for a pure
//! absorber: an opacity preview on black).

use std::path::Path;

use clap::{Args, ValueEnum};
use glam::Vec3A;

use crate::error::{Error, Result};
use crate::import::raw;
use crate::math::Bounds3;
use crate::phase::PhaseFunction;
use crate::scene::settings::non_negative3;
use crate::scene::{
    BackgroundSettings, CameraSettings, FilmSettings, IntegratorKind, IntegratorSettings,
    LightSettings, Scene,
};
use crate::volume::{Density, Region};

/// Image size of a direct render (a scene file sets its own).
pub const DIRECT_WIDTH: u32 = 512;
pub const DIRECT_HEIGHT: u32 = 512;
/// Full field of view of the framing camera, degrees.
pub const DIRECT_FOV: f32 = 40.0;

/// Where the framing camera looks from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ValueEnum)]
pub enum View {
    /// From −Z towards +Z, +Y up (pbrt's usual front view).
    #[default]
    Front,
    /// From +X towards −X, +Y up.
    Side,
    /// From +Y looking down, +Z at the image top.
    Top,
    /// Three-quarter view from front-right-above.
    Persp,
}

/// The flags of a direct render; every one is an error with a .toml scene.
#[derive(Args, Debug, Clone, Default)]
pub struct DirectArgs {
    /// Direct render: camera placement around the grid's world box.
    #[arg(long, value_enum)]
    pub view: Option<View>,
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
    fn given(&self) -> Vec<&'static str> {
        let mut v = Vec::new();
        let flags = [
            (self.view.is_some(), "--view"),
            (self.sigma_a.is_some(), "--sigma-a"),
            (self.sigma_s.is_some(), "--sigma-s"),
            (self.density_scale.is_some(), "--density-scale"),
            (self.g.is_some(), "--g"),
            (self.grid.is_some(), "--grid"),
        ];
        for (on, name) in flags {
            if on {
                v.push(name);
            }
        }
        v
    }
}

/// What `murk render INPUT` renders: a scene file (.toml), or a direct
/// render of a .vdb or .raw grid built from the flags.
pub fn load_render_input(path: &Path, a: &DirectArgs) -> Result<Scene> {
    match extension(path).as_str() {
        "toml" => {
            if let Some(f) = a.given().first() {
                return Err(Error::setting(
                    f.trim_start_matches('-'),
                    format!(
                        "{f} applies to a direct render of a .vdb/.raw file, not to the scene file {}",
                        path.display()
                    ),
                ));
            }
            crate::import::scene_file::load_scene(path)
        }
        "vdb" | "raw" => build_scene(path, a),
        e => Err(Error::invalid(
            path,
            "extension",
            format!("{e:?}: render takes a .toml scene, a .vdb or a .raw (with .raw.json sidecar)"),
        )),
    }
}

fn extension(path: &Path) -> String {
    path.extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
        .unwrap_or_default()
}

/// The scene of a direct render of a .vdb or .raw file.
pub fn build_scene(path: &Path, a: &DirectArgs) -> Result<Scene> {
    let sigma_a = a.sigma_a.unwrap_or([1.0; 3]);
    let sigma_s = a.sigma_s.unwrap_or([0.0; 3]);
    non_negative3("sigma-a", sigma_a)?;
    non_negative3("sigma-s", sigma_s)?;
    let k = a.density_scale.unwrap_or(1.0);
    if !(k.is_finite() && k >= 0.0) {
        return Err(Error::setting(
            "density-scale",
            format!("must be finite and >= 0, got {k}"),
        ));
    }
    let phase = match a.g {
        None => PhaseFunction::Isotropic,
        Some(g) => {
            let p = PhaseFunction::HenyeyGreenstein { g };
            p.validate()
                .map_err(|_| Error::setting("g", format!("must be in (-1, 1), got {g}")))?;
            p
        }
    };
    // Read once: the grid is parsed from these bytes and they go into the hash.
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let (density, extent, voxel) = match extension(path).as_str() {
        "vdb" => {
            let g = crate::import::vdb::read_grid_from(path, &bytes, a.grid.as_deref())?;
            let d = g.index_to_world.matrix3;
            let voxel = [d.x_axis.length(), d.y_axis.length(), d.z_axis.length()];
            let b = g.world_bounds();
            (Density::Sparse(g), b, voxel)
        }
        "raw" => {
            if a.grid.is_some() {
                return Err(Error::setting(
                    "grid",
                    "names a grid of a .vdb, not of a .raw",
                ));
            }
            let spec = raw::read_sidecar(path)?.ok_or_else(|| {
                Error::invalid(
                    raw::sidecar_path(path),
                    "sidecar",
                    "missing: a direct render of a .raw needs NAME.raw.json with dims",
                )
            })?;
            let g = raw::load_raw_from(path, &bytes, &spec, "sidecar")?;
            let n = [g.grid.nx, g.grid.ny, g.grid.nz];
            let voxel = [0, 1, 2].map(|i| (g.max[i] - g.min[i]) / n[i] as f32);
            let b = Bounds3::new(Vec3A::from(g.min), Vec3A::from(g.max));
            (Density::Dense(g.grid), b, voxel)
        }
        e => {
            return Err(Error::invalid(
                path,
                "extension",
                format!("{e:?} is not .vdb or .raw"),
            ))
        }
    };
    let film = FilmSettings {
        width: DIRECT_WIDTH,
        height: DIRECT_HEIGHT,
        spp: 16,
        seed: 0,
        sampler: Default::default(),
    };
    let camera = frame_camera(&extent, a.view.unwrap_or_default(), DIRECT_FOV);
    let scattering = sigma_s.iter().any(|s| *s > 0.0);
    let integrator = IntegratorSettings {
        kind: if scattering {
            IntegratorKind::Single
        } else {
            IntegratorKind::Emission
        },
        // One voxel: the trilinear density changes little within a step.
        step: voxel.iter().copied().fold(f32::INFINITY, f32::min),
        ..IntegratorSettings::default()
    };
    let lights = vec![key_light(&extent, &camera)];
    let le = if scattering { [0.0; 3] } else { sigma_a };
    let region = Region {
        density,
        emission: None,
        extent,
        to_world: glam::Affine3A::IDENTITY,
        // σ(p) = scale·density(p)·σ_base, as a scene file's density_scale.
        sigma_a: Vec3A::from(sigma_a) * k,
        sigma_s: Vec3A::from(sigma_s) * k,
        le: Vec3A::from(le) * k,
        phase,
    };
    let mut hash = crate::scene::fnv1a(crate::scene::FNV_OFFSET, b"murk direct render");
    hash = crate::scene::fnv1a(hash, format!("{a:?}").as_bytes());
    hash = crate::scene::fnv1a(hash, &bytes);
    let scene = Scene {
        camera,
        film,
        integrator,
        background: BackgroundSettings::default(),
        volumes: vec![region],
        lights,
        meshes: Vec::new(),
        hash,
    };
    scene.validate().map_err(|e| e.in_file(path))?;
    Ok(scene)
}

/// Unit viewing direction and up of a view.
fn view_axes(view: View) -> (Vec3A, Vec3A) {
    match view {
        View::Front => (Vec3A::Z, Vec3A::Y),
        View::Side => (Vec3A::NEG_X, Vec3A::Y),
        View::Top => (Vec3A::NEG_Y, Vec3A::Z),
        View::Persp => (Vec3A::new(-0.8, -0.6, 1.5).normalize(), Vec3A::Y),
    }
}

/// A camera whose view holds the bounding sphere of `b`: distance
/// r / sin(fov/2) puts the sphere tangent to the frustum across the shorter
/// image axis (`fov` spans it, CONVENTIONS.md "Camera").
pub fn frame_camera(b: &Bounds3, view: View, fov: f32) -> CameraSettings {
    let (dir, up) = view_axes(view);
    let c = b.center();
    let r = (0.5 * b.diagonal().length()).max(1e-6);
    let dist = r / (0.5 * fov.to_radians()).sin();
    CameraSettings {
        from: (c - dir * dist).into(),
        to: c.into(),
        up: up.into(),
        fov,
        right_handed: false,
    }
}

/// Key light: a point light above, left of and in front of the camera's
/// target, 4 radii away, with intensity 4π·d² so the irradiance at the
/// grid's centre is 4π (an optically thin, white, isotropic medium then
/// shows radiance ≈ its scattering optical depth).
pub fn key_light(b: &Bounds3, cam: &CameraSettings) -> LightSettings {
    let c = b.center();
    let r = (0.5 * b.diagonal().length()).max(1e-6);
    let dir = (c - Vec3A::from(cam.from)).normalize();
    let up = Vec3A::from(cam.up);
    // pbrt's LookAt: image right = cross(up, dir).
    let right = up.cross(dir).normalize();
    let up = dir.cross(right);
    let offset = (-0.6 * right + 0.8 * up - 0.5 * dir).normalize() * (4.0 * r);
    let d2 = offset.length_squared();
    LightSettings::Point {
        position: (c + offset).into(),
        intensity: [4.0 * std::f32::consts::PI * d2; 3],
        scale: 1.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::Camera;

    /// Every corner of the box projects inside the image for every view.
    #[test]
    fn framing_holds_the_whole_box() {
        let b = Bounds3::new(Vec3A::new(-3.0, 1.0, 10.0), Vec3A::new(5.0, 2.0, 14.0));
        let film = FilmSettings {
            width: 64,
            height: 48,
            spp: 1,
            seed: 0,
            sampler: Default::default(),
        };
        for view in [View::Front, View::Side, View::Top, View::Persp] {
            let s = frame_camera(&b, view, 40.0);
            s.validate().unwrap();
            let cam = Camera::new(&s, film.width, film.height);
            let ndc = cam.world_to_ndc();
            for i in 0..8 {
                let p = glam::Vec3::new(
                    if i & 1 == 0 { b.min.x } else { b.max.x },
                    if i & 2 == 0 { b.min.y } else { b.max.y },
                    if i & 4 == 0 { b.min.z } else { b.max.z },
                );
                let q = ndc.project_point3(p);
                assert!(
                    (0.0..=1.0).contains(&q.x) && (0.0..=1.0).contains(&q.y),
                    "{view:?}: corner {p} at ndc {q}"
                );
            }
            // The centre projects to the image centre.
            let q = ndc.project_point3(b.center().into());
            assert!((q.x - 0.5).abs() < 1e-4 && (q.y - 0.5).abs() < 1e-4, "{q}");
        }
    }

    /// Irradiance at the centre is 4π whatever the box size.
    #[test]
    fn key_light_irradiance() {
        let b = Bounds3::new(Vec3A::splat(-0.01), Vec3A::splat(0.03));
        let cam = frame_camera(&b, View::Front, 40.0);
        let LightSettings::Point {
            position,
            intensity,
            ..
        } = key_light(&b, &cam)
        else {
            panic!("point light")
        };
        let d2 = (Vec3A::from(position) - b.center()).length_squared();
        let e = intensity[0] / d2;
        assert!((e - 4.0 * std::f32::consts::PI).abs() < 1e-3, "{e}");
        // Above the target and on the camera's side.
        assert!(position[1] > b.center().y && position[2] < b.center().z);
    }
}
