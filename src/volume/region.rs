//! A region of the scene IR (pbrt-v2's DensityRegion) and its form
//! prepared for rendering: lookup spaces, majorant grid, colour fields.

use std::sync::Arc;

use glam::{Affine3A, Vec3A};

use super::flow_nodes::{advected_sum, choose_camera_nodes, CameraFlow, ShadowNodes};
pub use super::majorant::Majorants;
use super::motion::{Flow, Instant, PreparedMotion, RegionMotion, Shutter};
use super::{
    blackbody, colour, majorant, ColourField, ColourGrids, Density, Emission, MajorantGrid,
    SparseVec3Grid, Step,
};
use crate::math::{Bounds3, Ray};
use crate::phase::PhaseFunction;
use crate::Rgb;

/// A volume region of the scene IR: density × base coefficients.
#[derive(Clone, Debug)]
pub struct Region {
    pub density: Density,
    /// Emitted radiance per unit length (Lve).
    pub emission: Emission,
    /// Extent in volume space; density is 0 outside it.
    pub extent: Bounds3,
    pub to_world: Affine3A,
    pub sigma_a: Rgb,
    pub sigma_s: Rgb,
    pub phase: PhaseFunction,
    /// Per-channel albedo and emission colour grids (RGB media).
    pub colour: ColourGrids,
    /// Object name (`[[volume]] name`; Cryptomatte, light linking); ""
    /// means `volume<i>` by its index in the scene.
    pub name: String,
    /// Transform keys and a velocity field over the shutter (`to_world`
    /// is the pose at the frame); `Default`: still.
    pub motion: RegionMotion,
}

impl Region {
    /// A homogeneous box emitting `le` per unit length.
    pub fn homogeneous(extent: Bounds3, sigma_a: Rgb, sigma_s: Rgb, le: Rgb) -> Region {
        Region {
            density: Density::Constant,
            emission: Emission::density(le),
            extent,
            to_world: Affine3A::IDENTITY,
            sigma_a,
            sigma_s,
            phase: PhaseFunction::Isotropic,
            colour: ColourGrids::default(),
            name: String::new(),
            motion: RegionMotion::default(),
        }
    }

    pub fn sigma_t(&self) -> Rgb {
        self.sigma_a + self.sigma_s
    }

    pub fn world_bounds(&self) -> Bounds3 {
        self.extent.transformed(&self.to_world)
    }
}

/// World → a field's lookup space, and the region's extent there.
#[derive(Clone, Copy, Debug)]
pub struct FieldSpace {
    pub to_lookup: Affine3A,
    pub extent: Bounds3,
}

/// Per-region data derived once for rendering: inverse transform and the
/// coarse max-density grid used to skip empty space.
#[derive(Clone, Debug)]
pub struct PreparedRegion {
    pub region: Region,
    pub to_volume: Affine3A,
    /// World → the density's lookup space (voxel or index coordinates), so
    /// the march transforms a ray once and then reads voxels directly.
    pub to_lookup: Affine3A,
    /// The extent in lookup space (index space is an axis-aligned scaling
    /// of a VDB's world space, so the box stays a box).
    pub lookup_extent: Bounds3,
    /// The emission's fields (`Emission::fields`): the grid or temperature,
    /// then the intensity grid (unused slots repeat volume space).
    pub emission_space: [FieldSpace; 2],
    /// The emission is zero wherever the density is (majorant skipping
    /// holds for it too).
    pub emission_follows_density: bool,
    /// World → majorant cell coordinates (grids only).
    pub to_cell: Affine3A,
    pub sigma_t: Rgb,
    /// The world length of one of its voxels (`step::finest_voxel`): what
    /// a step in voxels (`Step::Voxels`) is measured in.
    pub voxel: f32,
    /// Shared by the regions whose majorants are the same (`Majorants`).
    pub majorant: Option<Arc<MajorantGrid>>,
    /// The region's motion over the shutter (None: still, the common case,
    /// costing one branch where a query could move).
    pub motion: Option<Box<PreparedMotion>>,
    /// The extent rays are clipped to, in volume space: the extent, grown
    /// by how far a velocity field may carry a lookup.
    pub hit_extent: Bounds3,
    /// Lookup space → world (the frame's pose): a moving region's points
    /// from its lookup rays.
    pub from_lookup: Affine3A,
    /// The albedo colour grid (σs tint, σt unchanged) and the emission
    /// colour grid, ready for world-point lookups.
    pub albedo: Option<ColourField>,
    pub emission_color: Option<ColourField>,
    /// How camera rays cross its velocity field (`flow_nodes`).
    pub camera_flow: CameraFlow,
    /// Its velocity field's flow in lookup space 1 s from the frame
    /// (`flow_at` scales it to a sample's time).
    unit_flow: Option<Flow>,
}

impl PreparedRegion {
    /// `region` still, in its pose at the frame.
    pub fn new(region: Region) -> Self {
        PreparedRegion::over(region, None)
    }

    /// `region` moving over `shutter` (None, or a closed one: still). A
    /// velocity field moves grids only (closed forms keep their shape).
    pub fn over(region: Region, shutter: Option<Shutter>) -> Self {
        PreparedRegion::sharing(region, shutter, &mut Majorants::default())
    }

    /// `over`, taking its majorant grid from `majorants` where a region
    /// prepared before built the same one (instances of one grid).
    pub fn sharing(region: Region, shutter: Option<Shutter>, majorants: &mut Majorants) -> Self {
        let is_grid = matches!(region.density, Density::Dense(_) | Density::Sparse(_));
        let motion = shutter.and_then(|s| {
            let mut m = region.motion.clone();
            if !is_grid {
                m.velocity = None;
            }
            PreparedMotion::new(&m, region.to_world, s).map(Box::new)
        });
        let to_volume = region.to_world.inverse();
        let to_lookup = region.density.lookup_space(&region.extent) * to_volume;
        let in_space = |d: &Density| region.extent.transformed(&d.lookup_space(&region.extent));
        let lookup_extent = in_space(&region.density);
        let emission_space = region.emission.fields().map(|f| FieldSpace {
            to_lookup: f.map_or(to_volume, |e| e.lookup_space(&region.extent) * to_volume),
            extent: f.map_or(region.extent, in_space),
        });
        if let Emission::Blackbody(_) = region.emission {
            // Build the colour table here, not inside the first ray.
            std::sync::LazyLock::force(&blackbody::TABLE);
        }
        let mut hit_extent = region.extent;
        // A lookup carried up to `reach` away (per axis): rays meet the
        // region that much earlier, and each majorant cell bounds every
        // voxel a lookup from it can be carried to (`MajorantGrid::moving`).
        let reach = |to: &Affine3A| {
            motion
                .as_ref()
                .map_or(Vec3A::ZERO, |m| m.reach_in(&to.matrix3))
        };
        let r = reach(&to_volume);
        if r.max_element() > 0.0 {
            // Only where the flow is non-zero can a lookup outside the
            // extent be carried into it.
            let e = region.extent;
            let w = motion.as_ref().and_then(|m| m.flow_support());
            let (mut lo, mut hi) = (e.min - r, e.max + r);
            if let Some(w) = w {
                (lo, hi) = (lo.max(w.min).min(e.min), hi.min(w.max).max(e.max));
            }
            hit_extent = Bounds3::new(lo, hi);
        }
        let from_lookup = to_lookup.inverse();
        // A velocity field: each cell dilated by the flow near it only.
        let majorant = {
            let per_cell = motion
                .as_deref()
                .and_then(|m| m.reach_over(&from_lookup, &to_lookup.matrix3));
            match per_cell {
                Some(cell_reach) => {
                    let to = region.density.lookup_space(&region.extent);
                    let limit = hit_extent.transformed(&to);
                    MajorantGrid::moving(&region.density, &limit, cell_reach).map(Arc::new)
                }
                None => majorants.of(&region.density, reach(&to_lookup)),
            }
        };
        let to_cell = majorant
            .as_ref()
            .map_or(Affine3A::IDENTITY, |m| *m.to_cell() * to_lookup);
        let colour =
            |g: &Option<SparseVec3Grid>| g.as_ref().map(|g| ColourField::new(g, to_volume));
        let unit_flow = motion.as_deref().and_then(|m| {
            let one = Instant {
                frames: 0.0,
                seconds: 1.0,
            };
            m.flow_in(&from_lookup, &to_lookup.matrix3, one)
        });
        let mut r = PreparedRegion {
            camera_flow: CameraFlow::None,
            unit_flow,
            albedo: colour(&region.colour.albedo),
            emission_color: colour(&region.colour.emission),
            sigma_t: region.sigma_t(),
            voxel: super::step::finest_voxel(&region),
            to_volume,
            to_lookup,
            lookup_extent,
            emission_space,
            emission_follows_density: region.emission.follows_density(),
            to_cell,
            majorant,
            motion,
            hit_extent,
            from_lookup,
            region,
        };
        if let Some(s) = shutter.filter(|_| r.advects()) {
            r.camera_flow = choose_camera_nodes(&r, s);
        }
        r
    }

    /// A voxel grid (dense or sparse): its camera-ray τ is the march's
    /// trapezoid; homogeneous and exponential regions keep their closed form.
    #[inline]
    pub fn is_grid(&self) -> bool {
        matches!(self.region.density, Density::Dense(_) | Density::Sparse(_))
    }

    /// The parametric range of a world ray inside the region's extent.
    #[inline]
    pub fn intersect(&self, ray: &Ray, tmin: f32, tmax: f32) -> Option<(f32, f32)> {
        let r = ray.transformed(&self.to_volume);
        self.hit_extent.intersect(&r, tmin, tmax)
    }

    /// `ray` at `at` as this region's frame pose sees it (itself when still).
    #[inline(always)]
    pub fn frame_ray(&self, ray: &Ray, at: Instant) -> Ray {
        match &self.motion {
            None => *ray,
            Some(m) => m.frame_ray(ray, at),
        }
    }

    /// The world point `p` at `at` where the frame pose looks it up:
    /// carried into the frame's pose, then back along the flow.
    #[inline(always)]
    pub fn seen(&self, p: Vec3A, at: Instant) -> Vec3A {
        match &self.motion {
            None => p,
            Some(m) => m.seen(p, at),
        }
    }

    /// The density at lookup-space point `x` (a method, not a closure:
    /// LLVM called such a closure out of line, once per march step).
    #[inline(always)]
    pub fn density_at(&self, x: Vec3A) -> f32 {
        self.region.density.at_lookup(&self.lookup_extent, x)
    }

    /// Its velocity field's flow in lookup space at `at` (None without
    /// one): `PreparedMotion::flow_in` there, made once per region.
    #[inline(always)]
    pub fn flow_at(&self, at: Instant) -> Option<Flow> {
        self.unit_flow.map(|f| f.after(at.seconds))
    }

    /// Whether lookups move per point (a velocity field over an open shutter).
    #[inline]
    pub fn advects(&self) -> bool {
        self.motion.as_ref().is_some_and(|m| m.advects())
    }

    /// `tau` of the world ray `ray` at time `at`.
    pub fn tau_at(
        &self,
        ray: &Ray,
        at: Instant,
        span: (f32, f32),
        step: impl Into<Step>,
        offset: f32,
    ) -> Rgb {
        self.tau_nodes(ray, at, span, step, offset, None)
    }

    /// `tau_at`; with `nodes`, a velocity field's shift is looked up at
    /// nodes along the ray and taken as linear between them
    /// (`integrator/single/flow.rs`; node 0's shift given, where it is).
    pub fn tau_nodes(
        &self,
        ray: &Ray,
        at: Instant,
        (tmin, tmax): (f32, f32),
        step: impl Into<Step>,
        offset: f32,
        nodes: Option<ShadowNodes>,
    ) -> Rgb {
        let Some(m) = &self.motion else {
            return self.tau(ray, tmin, tmax, step, offset);
        };
        let fr = m.frame_ray(ray, at);
        let Some(flow) = self.flow_at(at) else {
            return self.tau(&fr, tmin, tmax, step, offset);
        };
        let Some((t0, t1)) = self.intersect(&fr, tmin, tmax) else {
            return Rgb::ZERO;
        };
        // Grids only advect: each sample where the flow came from (in
        // lookup space), empty cells (of the dilated majorant) skipped.
        let step = step.into().in_region(self);
        let lr = fr.transformed(&self.to_lookup);
        self.sigma_t * advected_sum(self, m, &flow, &lr, (t0, t1), (step, offset), nodes)
    }

    /// The first `t' ≥ t` where this region may have non-zero density along
    /// the world ray, within `[t, tmax]`; ∞ when it has none there.
    #[inline]
    pub fn next_nonempty(&self, ray: &Ray, t: f32, tmax: f32) -> f32 {
        let Some((a, b)) = self.intersect(ray, t, tmax) else {
            return f32::INFINITY;
        };
        self.next_nonempty_in(&ray.transformed(&self.to_cell), a, b)
    }

    /// `next_nonempty` over `[a, b]`, already clipped to the extent, given
    /// the ray in majorant cell coordinates.
    #[inline]
    pub fn next_nonempty_in(&self, cell_ray: &Ray, a: f32, b: f32) -> f32 {
        // The majorant bounds the density only; a separate emission grid
        // may glow where the density is zero, so nothing is skipped.
        if !self.emission_follows_density {
            return a;
        }
        match &self.majorant {
            Some(m) => {
                let t_ne = m.next_nonempty(cell_ray, a, b);
                if t_ne > b {
                    f32::INFINITY
                } else {
                    t_ne
                }
            }
            None => a,
        }
    }

    /// `next_nonempty_in` for a march's increasing `a`, keeping the DDA in
    /// `dda` (made on the first call) across calls on the same ray. Also
    /// returns, when the answer is `a` itself, up to where it stays so
    /// (the non-empty cell's exit; −∞ otherwise).
    #[inline]
    pub fn next_nonempty_kept(
        &self,
        cell_ray: &Ray,
        dda: &mut Option<majorant::Dda>,
        a: f32,
        b: f32,
    ) -> (f32, f32) {
        if !self.emission_follows_density {
            return (a, b);
        }
        match &self.majorant {
            Some(m) => {
                let d = dda.get_or_insert_with(|| majorant::Dda::new(m, cell_ray, a));
                let t_ne = m.next_nonempty_from(d, a, b);
                if t_ne > b {
                    (f32::INFINITY, f32::NEG_INFINITY)
                } else {
                    // Non-empty at a: every t up to the cell's exit is too.
                    (
                        t_ne,
                        if t_ne == a {
                            d.exit().min(b)
                        } else {
                            f32::NEG_INFINITY
                        },
                    )
                }
            }
            None => (a, b),
        }
    }

    /// Density at a world-space point.
    #[inline]
    pub fn density(&self, p: Vec3A) -> f32 {
        let q = self.to_lookup.transform_point3a(p);
        self.region.density.at_lookup(&self.lookup_extent, q)
    }

    /// Emission field `i` (see `emission_space`) at a world-space point.
    #[inline(always)]
    fn field(&self, i: usize, f: &Density, p: Vec3A) -> f32 {
        let s = &self.emission_space[i];
        f.at_lookup(&s.extent, s.to_lookup.transform_point3a(p))
    }

    /// σt at a world-space point (colour grids never change it).
    #[inline]
    pub fn sigma_t_at(&self, p: Vec3A) -> Rgb {
        self.sigma_t * self.density(p)
    }

    /// σs at a world-space point, the albedo colour applied (`colour.rs`).
    #[inline]
    pub fn sigma_s_at(&self, p: Vec3A) -> Rgb {
        self.sigma_s_given(p, self.density(p))
    }

    /// σs at `p` where the density is already known to be `d` (a tracker's
    /// collision): one colour lookup, none without an albedo grid.
    #[inline]
    pub fn sigma_s_given(&self, p: Vec3A, d: f32) -> Rgb {
        match &self.albedo {
            None => self.region.sigma_s * d,
            Some(_) if d == 0.0 => Rgb::ZERO,
            Some(c) => colour::tinted_sigma_s(self.region.sigma_s, self.sigma_t, c.at(p)) * d,
        }
    }

    /// (σa, σs) at `p` of density `d`; their sum is σt·d, coloured or not.
    #[inline]
    pub fn coefficients_given(&self, p: Vec3A, d: f32) -> (Rgb, Rgb) {
        match &self.albedo {
            None => (self.region.sigma_a * d, self.region.sigma_s * d),
            Some(_) if d == 0.0 => (Rgb::ZERO, Rgb::ZERO),
            Some(c) => {
                let s = colour::tinted_sigma_s(self.region.sigma_s, self.sigma_t, c.at(p));
                ((self.sigma_t - s) * d, s * d)
            }
        }
    }

    /// Single-scattering albedo σs/σt per channel at a world point (0 where
    /// σt is 0): the base ratio, tinted by the albedo grid, ≤ 1.
    #[inline]
    pub fn albedo_at(&self, p: Vec3A) -> Rgb {
        let s = match &self.albedo {
            None => self.region.sigma_s,
            Some(c) => {
                if self.density(p) == 0.0 {
                    return Rgb::ZERO;
                }
                colour::tinted_sigma_s(self.region.sigma_s, self.sigma_t, c.at(p))
            }
        };
        let t = self.sigma_t;
        Rgb::select(t.cmpgt(Rgb::ZERO), s / t, Rgb::ZERO)
    }

    /// Emitted radiance per unit length at a world-space point, tinted by
    /// the emission colour grid where there is one.
    #[inline]
    pub fn lve(&self, p: Vec3A) -> Rgb {
        let l = self.lve_untinted(p);
        match &self.emission_color {
            Some(c) if l != Rgb::ZERO => l * c.at(p),
            _ => l,
        }
    }

    /// `lve` before the emission colour.
    #[inline(always)]
    fn lve_untinted(&self, p: Vec3A) -> Rgb {
        match &self.region.emission {
            Emission::None => Rgb::ZERO,
            Emission::Density { le } => *le * self.density(p),
            Emission::Grid { le, grid } => *le * self.field(0, grid, p),
            Emission::Blackbody(b) => {
                // Weight first: outside the smoke (or flame) the temperature
                // lookup and the table are skipped.
                let w = match &b.intensity_grid {
                    Some(g) => self.field(1, g, p),
                    None => self.density(p),
                };
                if !(w > 0.0) {
                    return Rgb::ZERO;
                }
                let t = b.scale * self.field(0, &b.temperature, p) + b.offset;
                if !(t >= b.cutoff) {
                    return Rgb::ZERO;
                }
                blackbody::TABLE.rgb(t, b.normalize) * (b.intensity * w)
            }
        }
    }

    /// Optical depth τ along `ray` (unit direction) over `[tmin, tmax]`:
    /// closed form for homogeneous and exponential regions, else ray marching
    /// with step `step` (in this region) and first sample at `offset·step`
    /// (docs/dev/conventions.md#transmittance).
    pub fn tau(&self, ray: &Ray, tmin: f32, tmax: f32, step: impl Into<Step>, offset: f32) -> Rgb {
        let Some((t0, t1)) = self.intersect(ray, tmin, tmax) else {
            return Rgb::ZERO;
        };
        if let Density::Constant = self.region.density {
            // No lookup ray needed (shadow rays through fog take this path).
            return self.sigma_t * (t1 - t0);
        }
        self.tau_in(
            &ray.transformed(&self.to_lookup),
            t0,
            t1,
            step.into().in_region(self),
            offset,
            true,
        )
    }

    /// τ over `[t0, t1]`, already clipped to the extent, given the ray in
    /// lookup space. `skip_empty` marches grids through the majorant; the
    /// sum is the same either way, skipping only pays on long segments.
    #[inline]
    pub fn tau_in(
        &self,
        lookup: &Ray,
        t0: f32,
        t1: f32,
        step: f32,
        offset: f32,
        skip_empty: bool,
    ) -> Rgb {
        match &self.region.density {
            // Beer's law: τ = σt · length inside the region.
            Density::Constant => self.sigma_t * (t1 - t0),
            Density::Exponential(e) => {
                // Lookup space is volume space here. The integral is in
                // volume-space length; per unit t the world length is 1 (unit
                // world ray) and the volume length |d_vol|.
                let vol_len = lookup.d.length();
                self.sigma_t * (e.integral(&self.region.extent, lookup, t0, t1) / vol_len)
            }
            Density::Dense(_) | Density::Sparse(_) => {
                let sum = match &self.majorant {
                    Some(m) if skip_empty => m.march(self, lookup, t0, t1, step, offset),
                    _ => march_plain(self, lookup, t0, t1, step, offset),
                };
                self.sigma_t * sum
            }
        }
    }
}

/// ∑ density(t_i)·Δ over `t_i = t0 + (offset + i)·step < t1` (pbrt-v2
/// DensityRegion::tau), on a ray already in the density's lookup space.
pub fn march_plain(
    region: &PreparedRegion,
    r: &Ray,
    t0: f32,
    t1: f32,
    step: f32,
    offset: f32,
) -> f32 {
    let (density, extent) = (&region.region.density, &region.lookup_extent);
    // Each sample from its index, not by accumulation, so the majorant
    // march lands on exactly the same points.
    super::majorant::march_samples(t0, t1, step, offset, |t| density.at_lookup(extent, r.at(t)))
}
