//! The march step: a length in world units, or a fraction of the voxels
//! the ray crosses (Cycles' step rate, Arnold's voxel-derived step), so a
//! scene in centimetres marches as many steps as the same scene in metres
//! (docs/dev/conventions.md#scale-aware-steps).

use glam::{Affine3A, Mat3A};

use super::{Density, PreparedRegion, Region};

/// The camera march's default step, in voxels of the finest volume on the
/// ray (`step_rate` multiplies it): half a voxel, where the trapezoid march
/// over trilinear data is already within noise of a ten-times finer step.
pub const CAMERA_VOXELS: f32 = 0.5;

/// Shadow rays march 4× the camera step, as pbrt-v2 does.
pub const SHADOW_FACTOR: f32 = 4.0;

/// A closed-form region (homogeneous, exponential) has no voxels; its τ is
/// exact and the step only places in-scattering samples. It counts as a
/// grid of this many cells across its shortest side, or of cells one mean
/// free path long where those are shorter.
pub const CLOSED_FORM_CELLS: f32 = 32.0;

/// How long a march step is along a ray.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Step {
    /// A fixed length in world units (`[integrator] step` given).
    World(f32),
    /// This many voxels of each volume: per volume in a shadow ray's τ,
    /// the finest volume on the ray for the camera march.
    Voxels(f32),
}

impl From<f32> for Step {
    fn from(len: f32) -> Step {
        Step::World(len)
    }
}

impl Step {
    /// The step inside `r`, in world units.
    #[inline]
    pub fn in_region(self, r: &PreparedRegion) -> f32 {
        self.for_voxel(r.voxel)
    }

    /// The step in a volume whose voxel is `voxel` world units.
    #[inline]
    pub fn for_voxel(self, voxel: f32) -> f32 {
        match self {
            Step::World(len) => len,
            Step::Voxels(k) => k * voxel,
        }
    }

    /// The step inside an IR region (estimates before prepare).
    pub fn in_ir_region(self, r: &Region) -> f32 {
        match self {
            Step::World(len) => len,
            Step::Voxels(k) => k * finest_voxel(r),
        }
    }

    /// This step scaled by `f`.
    pub fn scaled(self, f: f32) -> Step {
        match self {
            Step::World(len) => Step::World(len * f),
            Step::Voxels(k) => Step::Voxels(k * f),
        }
    }
}

/// The shortest world-space edge of one lookup-space unit of `to_lookup`
/// (world → voxel or index coordinates): the world size of a voxel along
/// its finest axis.
fn voxel_edge(to_lookup_inv: Mat3A) -> f32 {
    [
        to_lookup_inv.x_axis,
        to_lookup_inv.y_axis,
        to_lookup_inv.z_axis,
    ]
    .map(|c| c.length())
    .into_iter()
    .fold(f32::INFINITY, f32::min)
}

/// The world size of the finest voxel of a density, given the region's
/// volume → world map (∞ for densities without voxels).
fn density_voxel(d: &Density, r: &Region) -> f32 {
    match d {
        Density::Dense(_) | Density::Sparse(_) => {
            let to_volume_from_lookup: Affine3A = d.lookup_space(&r.extent).inverse();
            voxel_edge(r.to_world.matrix3 * to_volume_from_lookup.matrix3)
        }
        Density::Constant | Density::Exponential(_) => f32::INFINITY,
    }
}

/// The world length a step of one "voxel" of `r` stands for: its finest
/// voxel over the density and the emission's grids; for a region with no
/// grid at all, its shortest side / `CLOSED_FORM_CELLS` or its mean free
/// path at the densest point, whichever is shorter.
pub fn finest_voxel(r: &Region) -> f32 {
    let fields = r.emission.fields();
    let grids = fields
        .iter()
        .flatten()
        .map(|f| density_voxel(f, r))
        .fold(density_voxel(&r.density, r), f32::min);
    if grids.is_finite() && grids > 0.0 {
        return grids;
    }
    let b = r.world_bounds();
    let side = (b.max - b.min).min_element() / CLOSED_FORM_CELLS;
    let dmax = match &r.density {
        Density::Exponential(e) => (0..8)
            .map(|i| {
                let (lo, hi) = (r.extent.min, r.extent.max);
                let pick = |bit: u32, a: f32, b: f32| if i & bit == 0 { a } else { b };
                let c = glam::Vec3A::new(
                    pick(1, lo.x, hi.x),
                    pick(2, lo.y, hi.y),
                    pick(4, lo.z, hi.z),
                );
                // Monotone along `up`: the densest point is a corner.
                e.density(&r.extent, c)
            })
            .fold(0.0, f32::max),
        _ => 1.0,
    };
    let st = r.sigma_t().max_element() * dmax;
    let mfp = if st > 0.0 { 1.0 / st } else { f32::INFINITY };
    let v = side.min(mfp);
    // A degenerate box (zero width) still marches: fall back to its longest side.
    if v.is_finite() && v > 0.0 {
        v
    } else {
        ((b.max - b.min).max_element() / CLOSED_FORM_CELLS).max(f32::MIN_POSITIVE)
    }
}
