//! What a pixel's samples give besides the `AovSample`: light-group
//! radiance, Cryptomatte coverage and deep samples
//! (docs/user/outputs.md#compositing-layers). Integrators feed them through
//! `Extras`, a type parameter: `NoExtras` (zero-sized) compiles every call
//! away in plain renders. One `PixelExtras` per render tile, sized when the
//! tile starts and reused for every pixel and sample: nothing here
//! allocates per ray.
//!
//! - **Light groups**: each lit contribution (`LIT_AOVS`) goes to the group
//!   of the light it was drawn for; contributions no single light accounts
//!   for (the dipole's Mo, which its pre-pass gathers from every light;
//!   emissive volumes seen through scattering) go to the group `other`.
//!   The pixel's lit AOV is then written as the sum of its groups, so the
//!   layers add up to it exactly.
//! - **Cryptomatte** (Psyop's specification v1.2, "Ranking Pixel Filter",
//!   box filter): a sample's coverage of a volume is its opacity share
//!   1 − T of the camera ray (split between several volumes by their share
//!   of the optical depth), a surface hit gets the transmittance left.
//! - **Deep**: one sample per non-empty march step (`[t0, t1)`, its own
//!   alpha and premultiplied colour) plus the surface hit, fed to
//!   `DeepPixel` (OpenEXR's tidy-and-merge rules).

use super::{LIT_MULTIPLE, LIT_SINGLE, LIT_SUBSURFACE, LIT_SURFACE, MAX_LIGHT_GROUPS};
use crate::camera::Camera;
use crate::math::{luminance, Ray};
use crate::output::cryptomatte::CryptoPixel;
use crate::output::deep_pixel::{DeepPixel, DeepSample};
use crate::volume::{Medium, PreparedRegion, Step};
use crate::Rgb;

/// Name of the group of light no single light accounts for.
pub const OTHER_GROUP: &str = "other";

/// One sample's radiance per light group and lit AOV.
pub type GroupRadiance = [[Rgb; 4]; MAX_LIGHT_GROUPS];

/// What integrators feed a camera sample's extra outputs: every method a
/// no-op by default, so `NoExtras` costs nothing and `ON` lets a kernel
/// pick its plain path at compile time.
pub trait Extras {
    /// Whether any extra output is fed (a constant: plain renders compile
    /// the calls away).
    const ON: bool;

    /// Start a camera sample along `ray`, whose origin lies `near` in front
    /// of the camera along its view axis (a near clipping plane, else 0).
    #[inline]
    fn begin_sample(&mut self, _camera: &Camera, _ray: &Ray, _near: f32) {}

    /// Add `v` to group `g`'s lit AOV `lit`.
    #[inline]
    fn add_group(&mut self, _g: u8, _lit: usize, _v: Rgb) {}

    /// Add `v` to the group of light `light`'s lit AOV `lit`.
    #[inline]
    fn add_light(&mut self, _light: usize, _lit: usize, _v: Rgb) {}

    /// Add `v` to the `other` group's lit AOV `lit` (light no one light
    /// accounts for).
    #[inline]
    fn add_other(&mut self, _lit: usize, _v: Rgb) {}

    /// Add a sample's radiance by group (volpath's paths gather them).
    #[inline]
    fn add_groups(&mut self, _r: &GroupRadiance) {}

    /// A march step (`PixelExtras::deep_step`).
    #[inline]
    fn deep_step(&mut self, _t0: f32, _t1: f32, _step_tr: Rgb, _dl: Rgb) {}

    /// An opaque surface at `t` (`PixelExtras::deep_surface`).
    #[inline]
    fn deep_surface(&mut self, _t: f32, _l: Rgb) {}

    /// Cryptomatte coverage of the camera sample (`PixelExtras::crypto_sample`).
    #[inline]
    fn crypto_sample(
        &mut self,
        _medium: &Medium,
        _step: Step,
        _ray: &Ray,
        _tmax: f32,
        _tr: Rgb,
        _mesh: Option<u32>,
    ) {
    }

    /// Close the camera sample.
    #[inline]
    fn end_sample(&mut self) {}
}

/// No extra outputs: a plain render.
pub struct NoExtras;

impl Extras for NoExtras {
    const ON: bool = false;
}

/// Per-pixel accumulators of the extra outputs (see the module comment).
pub struct PixelExtras<'a> {
    setup: &'a ExtrasSetup,
    /// This sample's radiance by group (zeroed per sample).
    pub groups: GroupRadiance,
    groups_on: bool,
    n_groups: usize,
    /// Sum over the pixel's samples of `groups`.
    group_sum: GroupRadiance,
    /// Cryptomatte accumulators (objects, materials) of the pixel.
    crypto: Option<[CryptoPixel; 2]>,
    deep: Option<DeepPixel>,
    /// Deep: the camera ray's transmittance so far and planar depth per t.
    t_vis: Rgb,
    zscale: f32,
    znear: f32,
}

impl<'a> PixelExtras<'a> {
    pub fn new(setup: &'a ExtrasSetup, deep_samples: Option<usize>) -> Self {
        PixelExtras {
            setup,
            groups: [[Rgb::ZERO; 4]; MAX_LIGHT_GROUPS],
            groups_on: !setup.groups.is_empty(),
            n_groups: setup.groups.len(),
            group_sum: [[Rgb::ZERO; 4]; MAX_LIGHT_GROUPS],
            crypto: setup.cryptomatte.then(Default::default),
            deep: deep_samples.map(DeepPixel::new),
            t_vis: Rgb::ONE,
            zscale: 1.0,
            znear: 0.0,
        }
    }

    /// Cryptomatte: `coverage` of object `obj` and material `mat` (IDs).
    #[inline]
    pub fn add_crypto(&mut self, ids: (f32, f32), coverage: f32) {
        if let Some([o, m]) = &mut self.crypto {
            o.add(ids.0, coverage);
            m.add(ids.1, coverage);
        }
    }

    /// Close the pixel of `spp` samples: push its group means (× the
    /// exposure `k`) to `groups`, its Cryptomatte ranks to `crypto` and its
    /// deep samples to `deep`, and reset for the next pixel. The lit AOVs
    /// of `px` become the sum of their groups.
    pub fn finish_pixel(
        &mut self,
        px: &mut super::AovSample,
        spp: u32,
        k: f32,
        out: &mut ExtrasTile,
    ) {
        if self.groups_on {
            let inv = 1.0 / spp.max(1) as f32;
            let mut total = [Rgb::ZERO; 4];
            for s in &mut self.group_sum[..self.n_groups] {
                for l in 0..4 {
                    let mut v = s[l] * inv;
                    if k != 1.0 {
                        v *= k;
                    }
                    total[l] += v;
                    out.groups.push(v);
                }
                *s = [Rgb::ZERO; 4];
            }
            px.single_scatter = total[LIT_SINGLE];
            px.multiple_scatter = total[LIT_MULTIPLE];
            px.surface = total[LIT_SURFACE];
            px.subsurface = total[LIT_SUBSURFACE];
        }
        if let Some(c) = &mut self.crypto {
            let w = spp.max(1) as f32;
            out.crypto.push([c[0].ranks(w), c[1].ranks(w)]);
            c[0].clear();
            c[1].clear();
        }
        if let Some(d) = &mut self.deep {
            out.deep_scratch.clear();
            d.finish(&mut out.deep_scratch);
            if let Some(img) = &mut out.deep {
                img.push_pixel(&out.deep_scratch);
            }
        }
    }
}

impl Extras for PixelExtras<'_> {
    const ON: bool = true;

    /// Start a camera sample along `ray`, whose origin lies `near` in front
    /// of the camera along its view axis (a near clipping plane, else 0).
    #[inline]
    fn begin_sample(&mut self, camera: &Camera, ray: &Ray, near: f32) {
        if self.groups_on {
            for g in &mut self.groups[..self.n_groups] {
                *g = [Rgb::ZERO; 4];
            }
        }
        self.t_vis = Rgb::ONE;
        self.zscale = camera.planar_depth(ray.d, 1.0);
        self.znear = near;
    }

    /// Add `v` to group `g`'s lit AOV `lit` (skips non-finite values, as
    /// the AOVs do).
    #[inline]
    fn add_group(&mut self, g: u8, lit: usize, v: Rgb) {
        if self.groups_on && v.is_finite() {
            self.groups[g as usize][lit] += v;
        }
    }

    #[inline]
    fn add_light(&mut self, light: usize, lit: usize, v: Rgb) {
        PixelExtras::add_group(self, self.setup.group(light), lit, v)
    }

    #[inline]
    fn add_other(&mut self, lit: usize, v: Rgb) {
        PixelExtras::add_group(self, self.setup.other, lit, v)
    }

    #[inline]
    fn add_groups(&mut self, r: &GroupRadiance) {
        for (g, r) in self.groups.iter_mut().zip(r) {
            for l in 0..4 {
                g[l] += r[l];
            }
        }
    }

    /// A march step over `[t0, t1)` of transmittance `step_tr` whose flat
    /// radiance (already × the transmittance in front, × Δ) is `dl`. Its
    /// alpha is the share of the ray's remaining luminance transmittance it
    /// takes, so the alphas compose to the flat alpha 1 − lum(T); its colour
    /// is `dl` over the luminance transmittance in front, so flattening
    /// gives `dl` back.
    #[inline]
    fn deep_step(&mut self, t0: f32, t1: f32, step_tr: Rgb, dl: Rgb) {
        let Some(d) = &mut self.deep else { return };
        let before = luminance(self.t_vis);
        self.t_vis *= step_tr;
        if before <= 0.0 {
            return;
        }
        let alpha = (1.0 - luminance(self.t_vis) / before).clamp(0.0, 1.0);
        if alpha <= 0.0 && dl == Rgb::ZERO {
            return;
        }
        let (z0, z1) = (self.znear + t0 * self.zscale, self.znear + t1 * self.zscale);
        d.push(DeepSample::volume(z0, z1, dl / before, alpha));
    }

    /// An opaque surface at `t` whose flat radiance (after the volume in
    /// front) is `l`; also where Russian roulette ends a march (`l` = 0).
    #[inline]
    fn deep_surface(&mut self, t: f32, l: Rgb) {
        let Some(d) = &mut self.deep else { return };
        let before = luminance(self.t_vis);
        self.t_vis = Rgb::ZERO;
        if before <= 0.0 {
            return;
        }
        d.push(DeepSample::point(
            self.znear + t * self.zscale,
            l / before,
            1.0,
        ));
    }

    /// Cryptomatte coverage of one camera sample: the volumes of `medium`
    /// along `ray` up to `tmax` share 1 − lum(`tr`) by optical depth
    /// (quadrature of `step`), the surface hit (`mesh`) takes lum(`tr`).
    fn crypto_sample(
        &mut self,
        medium: &Medium,
        step: Step,
        ray: &Ray,
        tmax: f32,
        tr: Rgb,
        mesh: Option<u32>,
    ) {
        if self.crypto.is_none() {
            return;
        }
        let t = luminance(tr).clamp(0.0, 1.0);
        let ex = self.setup;
        if t < 1.0 {
            let regions = &medium.regions;
            let crosses = |r: &PreparedRegion| r.intersect(ray, 0.0, tmax).is_some();
            let count = regions.iter().filter(|r| crosses(r)).count();
            let tau = |r: &PreparedRegion| luminance(r.tau(ray, 0.0, tmax, step, 0.5));
            let total: f32 = if count > 1 {
                regions.iter().filter(|r| crosses(r)).map(tau).sum()
            } else {
                0.0
            };
            for (i, r) in regions.iter().enumerate() {
                if !crosses(r) {
                    continue;
                }
                // Several volumes: each takes its share of the optical depth
                // (an even split if the quadrature saw none).
                let share = match count {
                    1 => 1.0,
                    _ if total > 0.0 => tau(r) / total,
                    _ => 1.0 / count as f32,
                };
                self.add_crypto(ex.volume_ids[i], (1.0 - t) * share);
            }
        }
        if let Some(m) = mesh {
            self.add_crypto(ex.mesh_ids[m as usize], t);
        }
    }

    /// Close the camera sample.
    #[inline]
    fn end_sample(&mut self) {
        if self.groups_on {
            for (s, g) in self.group_sum[..self.n_groups]
                .iter_mut()
                .zip(&self.groups[..self.n_groups])
            {
                for l in 0..4 {
                    s[l] += g[l];
                }
            }
        }
        if let Some(d) = &mut self.deep {
            d.end_ray(1.0);
        }
    }
}

/// A tile's extra outputs, row-major over the tile.
#[derive(Default)]
pub struct ExtrasTile {
    /// Per pixel, per group, the four lit AOVs.
    pub groups: Vec<Rgb>,
    pub crypto: Vec<super::CryptoRanks>,
    pub deep: Option<crate::output::deep::DeepImage>,
    pub deep_scratch: Vec<DeepSample>,
}

/// What a prepared render knows of the extra outputs: group names and each
/// light's group, Cryptomatte names and IDs.
#[derive(Clone, Debug, Default)]
pub struct ExtrasSetup {
    /// Group names in layer order (empty: light groups off).
    pub groups: Vec<String>,
    /// `light_group[i]`: the group index of light i.
    pub light_group: Vec<u8>,
    /// The `other` group's index (contributions of no single light).
    pub other: u8,
    pub cryptomatte: bool,
    pub object_names: Vec<String>,
    pub material_names: Vec<String>,
    /// (object ID, material ID) of each volume and each mesh.
    pub volume_ids: Vec<(f32, f32)>,
    pub mesh_ids: Vec<(f32, f32)>,
}

impl ExtrasSetup {
    /// Whether a render with `deep_samples` feeds any extra output (else
    /// it renders with `NoExtras`).
    pub fn active(&self, deep_samples: Option<usize>) -> bool {
        !self.groups.is_empty() || self.cryptomatte || deep_samples.is_some()
    }

    /// Group index of light `i`.
    #[inline]
    pub fn group(&self, light: usize) -> u8 {
        self.light_group.get(light).copied().unwrap_or(self.other)
    }
}

impl ExtrasSetup {
    /// The setup of `scene` (light groups and Cryptomatte as its `[film]`
    /// asks, the CLI flags already applied).
    pub fn new(scene: &crate::scene::Scene) -> crate::error::Result<ExtrasSetup> {
        use crate::error::Error;
        use crate::output::cryptomatte::name_id;
        let mut ex = ExtrasSetup::default();
        if scene.film.light_groups {
            for i in 0..scene.lights.len() {
                let (_, group) = scene.light_name(i);
                // The group becomes part of EXR channel names, which diff and merge
                // print: no control characters.
                if group.is_empty()
                    || group.contains('.')
                    || group.chars().any(char::is_control)
                    || group == OTHER_GROUP
                {
                    return Err(Error::setting(
                        format!("light[{i}].group"),
                        format!(
                            "{group:?}: a light group is a non-empty name without '.' or control characters, and \
                             {OTHER_GROUP:?} is reserved"
                        ),
                    ));
                }
                let g = match ex.groups.iter().position(|n| *n == group) {
                    Some(g) => g,
                    None => {
                        ex.groups.push(group);
                        ex.groups.len() - 1
                    }
                };
                ex.light_group.push(g as u8);
            }
            // Light no single light accounts for: the dipole's pre-pass
            // gathers every light; volpath scatters emissive volumes' light.
            let volpath = scene.integrator.kind == crate::scene::IntegratorKind::Volpath;
            let emissive = scene.volumes.iter().any(|v| !v.emission.is_none());
            if scene.uses_dipole() || (volpath && emissive) || ex.groups.is_empty() {
                ex.groups.push(OTHER_GROUP.to_string());
            }
            ex.other = (ex.groups.len() - 1) as u8;
            if ex.groups.len() > MAX_LIGHT_GROUPS {
                return Err(Error::setting(
                    "film.light_groups",
                    format!(
                        "{} light groups, at most {MAX_LIGHT_GROUPS} (give lights a shared `group`)",
                        ex.groups.len()
                    ),
                ));
            }
        }
        if scene.film.cryptomatte {
            ex.cryptomatte = true;
            for i in 0..scene.volumes.len() {
                let n = scene.volume_name(i);
                // A volume is its own material: murk has no volume shaders.
                ex.volume_ids.push((name_id(&n), name_id(&n)));
                ex.object_names.push(n.clone());
                ex.material_names.push(n);
            }
            // Surface ids: the meshes, then the level sets (`Accel`).
            let surfaces = scene
                .meshes
                .iter()
                .map(|m| (&m.name, &m.material_name))
                .chain(scene.levelsets.iter().map(|l| (&l.name, &l.material_name)));
            for (name, material) in surfaces {
                let mat = if material.is_empty() {
                    "default"
                } else {
                    material
                };
                ex.mesh_ids.push((name_id(name), name_id(mat)));
                ex.object_names.push(name.clone());
                ex.material_names.push(mat.to_string());
            }
            for names in [&mut ex.object_names, &mut ex.material_names] {
                names.sort();
                names.dedup();
            }
        }
        Ok(ex)
    }
}
