//! The scene IR: plain, validated data, no I/O and no rendering state.

pub mod camera;
pub mod emission;
pub mod file;
pub mod fire;
pub mod levelset;
pub mod light;
pub mod mesh;
pub mod motion;
pub mod raw;
pub mod settings;

pub use camera::*;
pub use emission::{EmissionKind, EmissionSettings};
pub use levelset::LevelSetSurface;
pub use light::{
    AreaSettings, EnvImage, LightEntry, LightMotion, LightName, LightSettings, LinkSettings,
};
pub use mesh::{Material, MeshMotion, SubsurfaceSettings, TriangleMesh};
pub use motion::{MotionReport, MovingObject, Placement, TransformKey};
pub use settings::*;

use crate::volume::Region;

/// Everything a render needs, as plain data.
#[derive(Clone, Debug)]
pub struct Scene {
    pub camera: CameraSettings,
    pub film: FilmSettings,
    pub integrator: IntegratorSettings,
    pub background: BackgroundSettings,
    pub volumes: Vec<Region>,
    pub lights: Vec<LightSettings>,
    /// `light_names[i]` names `lights[i]`; shorter than `lights` (or empty)
    /// when an importer knows no names: the rest default (`light_name`).
    pub light_names: Vec<LightName>,
    /// The lights that move over the shutter, by index (empty: all still).
    pub light_motion: Vec<LightMotion>,
    pub meshes: Vec<TriangleMesh>,
    /// The meshes that move over the shutter, by index (empty: all still).
    pub mesh_motion: Vec<MeshMotion>,
    /// Level sets rendered as surfaces (surface ids after the meshes').
    pub levelsets: Vec<LevelSetSurface>,
    /// Hash of the scene's text and of every file it references: tiles and
    /// caches from different scenes never mix.
    pub hash: u64,
    /// What an importer read but renders otherwise than the file says
    /// (`file: field: message`); the CLI prints each as a warning.
    pub warnings: Vec<String>,
    /// What the importer chose on the user's behalf (one line each; `render`
    /// prints them as `murk: note:`).
    pub notes: Vec<String>,
}

/// What an importer tells the user besides the scene: warnings (the file
/// renders otherwise than it says) and notes (what was chosen for them),
/// one `file: field: message` line each, said once.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Notices {
    pub warnings: Vec<String>,
    pub notes: Vec<String>,
}

/// The warning for a grid that is empty space: `FILE: grid 'NAME': WHY;
/// WHAT` (`why` from `SparseGrid::emptiness`, `what` what it renders as).
pub fn empty_grid_line(file: &std::path::Path, grid: &str, why: &str, what: &str) -> String {
    format!("{}: grid '{grid}': {why}; {what}", file.display())
}

impl Notices {
    pub fn warn(&mut self, line: String) {
        if !self.warnings.contains(&line) {
            self.warnings.push(line);
        }
    }

    pub fn note(&mut self, line: String) {
        if !self.notes.contains(&line) {
            self.notes.push(line);
        }
    }
}

impl Scene {
    pub fn validate(&self) -> crate::error::Result<()> {
        self.camera.validate()?;
        self.film.validate()?;
        self.integrator.validate()?;
        self.background.validate()?;
        validate_meshes(&self.meshes)?;
        validate_levelsets(&self.levelsets, self.mcrt())?;
        self.validate_motion()?;
        self.validate_steps()
    }

    /// Velocity fields whose reach over the shutter would carry a
    /// volume's bounds past `limits::MAX_COORD` are refused, with the figure.
    fn validate_motion(&self) -> crate::error::Result<()> {
        use crate::limits::MAX_COORD;
        for m in &self.mesh_motion {
            let name = self.meshes.get(m.mesh).map(|x| x.name.as_str());
            let Some(name) = name else {
                return Err(crate::error::Error::setting(
                    "mesh_motion",
                    format!(
                        "mesh {} is not one of the {} meshes",
                        m.mesh,
                        self.meshes.len()
                    ),
                ));
            };
            motion::check_keys(&format!("mesh {name:?}.transform"), &m.keys)?;
        }
        for m in &self.light_motion {
            let field = format!("light[{}].transform", m.light);
            match self.lights.get(m.light) {
                None => {
                    return Err(crate::error::Error::setting(
                        "light_motion",
                        format!(
                            "light {} is not one of the {} lights",
                            m.light,
                            self.lights.len()
                        ),
                    ))
                }
                Some(LightSettings::Environment { .. } | LightSettings::Mesh { .. }) => {
                    return Err(crate::error::Error::setting(
                        field,
                        "environment and mesh lights do not move by keys",
                    ))
                }
                Some(_) => motion::check_keys(&field, &m.keys)?,
            }
        }
        let shutter = self.camera.shutter_interval();
        if !shutter.is_open() {
            return Ok(());
        }
        for (i, r) in self.volumes.iter().enumerate() {
            let Some(v) = &r.motion.velocity else {
                continue;
            };
            let reach = v.reach(&r.to_world, shutter);
            let b = r.world_bounds();
            let far = b.min.abs().max(b.max.abs()).max_element() + reach;
            if !(far <= MAX_COORD) {
                return Err(crate::error::Error::setting(
                    format!("volume[{i}].velocity_scale"),
                    format!(
                        "velocity '{}' up to {:e} units/s over the shutter's {} s moves lookups \
                         {reach:e} units, carrying the bounds past ±{MAX_COORD:e}",
                        v.name,
                        v.max_speed(),
                        shutter.reach_seconds()
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Append the lights of the emitting meshes (`mesh_lights`), named
    /// after their meshes.
    pub fn add_mesh_lights(&mut self) {
        self.light_names
            .resize(self.lights.len(), LightName::default());
        for (l, n) in mesh_lights(&self.meshes) {
            self.lights.push(l);
            self.light_names.push(n);
        }
    }

    /// Name and light group of light `i` (defaults `light<i>`, its name).
    pub fn light_name(&self, i: usize) -> (String, String) {
        let n = self.light_names.get(i);
        let name = n
            .and_then(|n| n.name.clone())
            .unwrap_or_else(|| format!("light{i}"));
        let group = n
            .and_then(|n| n.group.clone())
            .unwrap_or_else(|| name.clone());
        (name, group)
    }

    /// The world bounds of all volumes together (None without volumes).
    pub fn volume_bounds(&self) -> Option<crate::math::Bounds3> {
        self.volumes
            .iter()
            .map(|v| v.world_bounds())
            .reduce(|a, b| a.union(&b))
    }

    /// Cryptomatte object name of volume `i` (default `volume<i>`).
    pub fn volume_name(&self, i: usize) -> String {
        match self.volumes.get(i).map(|v| v.name.as_str()) {
            Some(n) if !n.is_empty() => n.to_string(),
            _ => format!("volume{i}"),
        }
    }

    /// Translucent meshes and level sets are shaded with the dipole and its
    /// pre-pass (not volpath's MCRT subsurface).
    pub fn uses_dipole(&self) -> bool {
        let translucent = |m: &Material| matches!(m, Material::Subsurface(_));
        !self.mcrt()
            && (self.meshes.iter().any(|m| translucent(&m.material))
                || self.levelsets.iter().any(|l| translucent(&l.material)))
    }

    /// volpath with `subsurface = "mcrt"`.
    fn mcrt(&self) -> bool {
        self.integrator.kind == IntegratorKind::Volpath
            && self.integrator.subsurface == SubsurfaceMode::Mcrt
    }

    /// A march step so small that one ray through the volumes takes more
    /// than 10⁷ steps is a typo, not a render: refuse it instead of hanging.
    fn validate_steps(&self) -> crate::error::Result<()> {
        let Some(b) = self.volume_bounds() else {
            return Ok(());
        };
        let reach = b.diagonal().length();
        let it = &self.integrator;
        // The finest step a ray may take (voxel-derived steps: the finest
        // volume's).
        let finest = |s: crate::volume::Step| {
            self.volumes
                .iter()
                .map(|v| s.in_ir_region(v))
                .fold(f32::INFINITY, f32::min)
        };
        // When even the voxel-derived default is too fine, the extent is the
        // typo (a transform's scale, a box's max), not the step: name the
        // widest volume.
        let default = finest(crate::volume::Step::Voxels(
            crate::volume::step::CAMERA_VOXELS,
        ));
        let widest = (0..self.volumes.len()).max_by(|&a, &b| {
            let d = |i: usize| self.volumes[i].world_bounds().diagonal().length();
            d(a).total_cmp(&d(b))
        });
        if let Some(i) = widest.filter(|_| reach / default > 1e7) {
            return Err(crate::error::Error::setting(
                format!("volume[{i}]"),
                format!(
                    "extent: the volumes span {reach} world units (min/max and transform); \
                     even the default step, half their finest voxel ({default:e}), takes over \
                     10^7 steps across them"
                ),
            ));
        }
        let field = |given: bool, name: &'static str| {
            if given {
                name
            } else {
                "integrator.step_rate"
            }
        };
        for (name, step) in [
            (
                field(it.step.is_some(), "integrator.step"),
                finest(it.march_step()),
            ),
            (
                field(
                    it.step.is_some() || it.shadow_step.is_some(),
                    if it.shadow_step.is_some() {
                        "integrator.shadow_step"
                    } else {
                        "integrator.step"
                    },
                ),
                finest(it.shadow_march_step()),
            ),
        ] {
            if reach / step > 1e7 {
                return Err(crate::error::Error::setting(
                    name,
                    format!("{step:e} takes over 10^7 steps across the volumes ({reach} wide)"),
                ));
            }
        }
        Ok(())
    }
}

/// The lights of the emitting ones of `meshes` (indices from 0), each
/// named after its mesh: append them to a scene's lights, after
/// `light_names` is as long as its lights.
pub fn mesh_lights(
    meshes: &[TriangleMesh],
) -> impl Iterator<Item = (LightSettings, LightName)> + '_ {
    meshes
        .iter()
        .enumerate()
        .filter(|(_, m)| m.emits())
        .map(|(i, m)| {
            (
                LightSettings::Mesh { mesh: i },
                LightName {
                    name: Some(m.name.clone()),
                    ..LightName::default()
                },
            )
        })
}

/// Vertices finite and within `limits::MAX_COORD` (the BVH builder and
/// every intersection square coordinates), indices in range: checked before
/// anything (framing, a key light) is derived from the meshes' bounds.
pub fn validate_meshes(meshes: &[TriangleMesh]) -> crate::error::Result<()> {
    use crate::limits::MAX_COORD;
    for m in meshes {
        let field = || format!("mesh {:?}", m.name);
        if let Some(p) = m
            .positions
            .iter()
            .find(|p| !p.iter().all(|x| x.is_finite() && x.abs() <= MAX_COORD))
        {
            return Err(crate::error::Error::setting(
                field(),
                format!("vertex {p:?} is not finite or beyond ±{MAX_COORD:e}"),
            ));
        }
        if !m.emission.iter().all(|c| c.is_finite() && *c >= 0.0) {
            return Err(crate::error::Error::setting(
                format!("{}.emission", field()),
                format!("must be finite and >= 0, got {:?}", m.emission),
            ));
        }
        let n = m.positions.len();
        if let Some(k) = m.indices.iter().flatten().find(|&&k| k as usize >= n) {
            return Err(crate::error::Error::setting(
                field(),
                format!("index {k} out of range ({n} vertices)"),
            ));
        }
    }
    Ok(())
}

/// Level sets within `limits::MAX_COORD`, as meshes' vertices; a
/// translucent one is shaded by the dipole, whose pre-pass samples its
/// crossing (volpath's MCRT interiors need a mesh's boundary planes).
pub fn validate_levelsets(levelsets: &[LevelSetSurface], mcrt: bool) -> crate::error::Result<()> {
    use crate::limits::MAX_COORD;
    for l in levelsets {
        let b = l.grid.world_bounds();
        let reach = b.min.abs().max(b.max.abs()).max_element();
        if !b.is_empty() && !(reach <= MAX_COORD) {
            return Err(crate::error::Error::setting(
                l.source.clone(),
                format!(
                    "its world box {:?}..{:?} is not finite or beyond ±{MAX_COORD:e} (transform)",
                    b.min.to_array(),
                    b.max.to_array()
                ),
            ));
        }
        if mcrt && matches!(l.material, Material::Subsurface(_)) {
            return Err(crate::error::Error::setting(
                l.source.clone(),
                "material: a subsurface level set renders with the dipole, not \
                 integrator.subsurface = \"mcrt\" (its random walk needs a mesh's boundary)",
            ));
        }
    }
    Ok(())
}

/// FNV-1a, a stable 64-bit hash for scene identity (not for security).
pub fn fnv1a(hash: u64, bytes: &[u8]) -> u64 {
    let mut h = hash;
    for b in bytes {
        h ^= *b as u64;
        h = h.wrapping_mul(0x100_0000_01b3);
    }
    h
}

pub const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
