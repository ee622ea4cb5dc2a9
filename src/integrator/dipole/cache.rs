//! The pre-pass file of `murk prepass` / `murk render --prepass` (pbrt-v2's
//! dipole `pointsfile` is the precedent): the irradiance samples of one
//! scene and seed, so the farm tiles of a frame share one pre-pass.
//!
//! Layout, little endian:
//! ```text
//! magic  b"MURKIRR\n"           8 bytes
//! version u32 = 1
//! scene_hash u64, seed u64, groups u32
//! per group: sigma_a[3] f32, sigma_prime_s[3] f32, eta f32, min_dist f32, count u64
//! per group, per point: p[3], n[3], E[3], area  (10 × f32)
//! ```
//! The group records let a reader refuse a file whose media or sample
//! spacing differ from the scene's, even if the hash were to collide.

use std::path::Path;

use glam::Vec3A;

use super::octree::IrradiancePoint;
use super::Group;
use crate::error::{Error, Result};
use crate::fs::write_atomic;

pub const MAGIC: &[u8; 8] = b"MURKIRR\n";
pub const VERSION: u32 = 1;
const HEADER: usize = 8 + 4 + 8 + 8 + 4;
const GROUP: usize = 8 * 4 + 8;
const POINT: usize = 10 * 4;

/// Write every group's samples atomically (temp file + rename).
pub fn write(path: &Path, scene_hash: u64, seed: u64, groups: &[Group]) -> Result<()> {
    let n: usize = groups.iter().map(|g| g.octree.len()).sum();
    let mut b = Vec::with_capacity(HEADER + groups.len() * GROUP + n * POINT);
    b.extend_from_slice(MAGIC);
    b.extend_from_slice(&VERSION.to_le_bytes());
    b.extend_from_slice(&scene_hash.to_le_bytes());
    b.extend_from_slice(&seed.to_le_bytes());
    b.extend_from_slice(&(groups.len() as u32).to_le_bytes());
    let f32s =
        |b: &mut Vec<u8>, v: &[f32]| v.iter().for_each(|x| b.extend_from_slice(&x.to_le_bytes()));
    for g in groups {
        f32s(&mut b, &g.params.sigma_a.to_array());
        f32s(&mut b, &g.params.sigma_prime_s.to_array());
        f32s(&mut b, &[g.params.eta, g.min_dist]);
        b.extend_from_slice(&(g.octree.len() as u64).to_le_bytes());
    }
    for g in groups {
        for ip in g.octree.points() {
            f32s(&mut b, &ip.p.to_array());
            f32s(&mut b, &ip.n.to_array());
            f32s(&mut b, &ip.e.to_array());
            f32s(&mut b, &[ip.area]);
        }
    }
    write_atomic(path, &b)
}

/// Little-endian reader over a byte slice; every short read names the field.
struct Reader<'a> {
    b: &'a [u8],
    at: usize,
    path: &'a Path,
}

impl Reader<'_> {
    fn take(&mut self, n: usize, field: &str) -> Result<&[u8]> {
        if self.b.len() - self.at < n {
            return Err(Error::invalid(
                self.path,
                field,
                format!("file is truncated ({} bytes)", self.b.len()),
            ));
        }
        self.at += n;
        Ok(&self.b[self.at - n..self.at])
    }
    fn u32(&mut self, f: &str) -> Result<u32> {
        Ok(u32::from_le_bytes(
            self.take(4, f)?.try_into().expect("4 bytes"),
        ))
    }
    fn u64(&mut self, f: &str) -> Result<u64> {
        Ok(u64::from_le_bytes(
            self.take(8, f)?.try_into().expect("8 bytes"),
        ))
    }
    fn f32(&mut self, f: &str) -> Result<f32> {
        Ok(f32::from_le_bytes(
            self.take(4, f)?.try_into().expect("4 bytes"),
        ))
    }
    fn vec3(&mut self, f: &str) -> Result<Vec3A> {
        Ok(Vec3A::new(self.f32(f)?, self.f32(f)?, self.f32(f)?))
    }
}

/// Read the samples of `path`, refusing a file made for another scene, seed
/// or set of media; one point list per group of `groups`, in order.
pub fn read(
    path: &Path,
    scene_hash: u64,
    seed: u64,
    groups: &[Group],
) -> Result<Vec<Vec<IrradiancePoint>>> {
    let bytes = crate::fs::read_capped(path, crate::limits::MAX_BINARY_BYTES)?;
    let mut r = Reader {
        b: &bytes,
        at: 0,
        path,
    };
    if r.take(8, "magic")? != MAGIC {
        return Err(Error::invalid(path, "magic", "not a murk pre-pass file"));
    }
    let version = r.u32("version")?;
    if version != VERSION {
        return Err(Error::invalid(
            path,
            "version",
            format!("version {version}, this murk reads {VERSION}; rerun murk prepass"),
        ));
    }
    let h = r.u64("scene_hash")?;
    if h != scene_hash {
        return Err(Error::invalid(
            path,
            "scene_hash",
            format!(
                "written for another scene (hash {h:016x}, this scene {scene_hash:016x}); rerun murk prepass on this scene"
            ),
        ));
    }
    let s = r.u64("seed")?;
    if s != seed {
        return Err(Error::invalid(
            path,
            "seed",
            format!(
                "written with seed {s}, this render uses seed {seed}; pass the same --seed to both"
            ),
        ));
    }
    let ng = r.u32("groups")? as usize;
    if ng != groups.len() {
        return Err(Error::invalid(
            path,
            "groups",
            format!("{ng} subsurface media, the scene has {}", groups.len()),
        ));
    }
    let mut counts = Vec::with_capacity(ng);
    for (i, g) in groups.iter().enumerate() {
        let f = format!("groups[{i}]");
        let sa = r.vec3(&f)?;
        let sp = r.vec3(&f)?;
        let eta = r.f32(&f)?;
        let d = r.f32(&f)?;
        if sa != g.params.sigma_a || sp != g.params.sigma_prime_s || eta != g.params.eta {
            return Err(Error::invalid(
                path,
                f,
                format!("medium differs from material \"{}\"'s", g.name),
            ));
        }
        if d != g.min_dist {
            return Err(Error::invalid(
                path,
                format!("{f}.min_dist"),
                format!("{d}, the scene's min_sample_distance is {}", g.min_dist),
            ));
        }
        counts.push(r.u64(&format!("{f}.count"))?);
    }
    let need: u128 = counts.iter().map(|&c| c as u128).sum::<u128>() * POINT as u128;
    if need != (bytes.len() - r.at) as u128 {
        return Err(Error::invalid(
            path,
            "points",
            format!(
                "{} bytes of points, the counts need {need}",
                bytes.len() - r.at
            ),
        ));
    }
    let mut out = Vec::with_capacity(ng);
    for (gi, &c) in counts.iter().enumerate() {
        let mut v = Vec::with_capacity(c as usize);
        for i in 0..c {
            // The length was checked above; the field is named only on error.
            let f = "points";
            let ip = IrradiancePoint {
                p: r.vec3(f)?,
                n: r.vec3(f)?,
                e: r.vec3(f)?,
                area: r.f32(f)?,
            };
            // Finite and below 1e30, so Σ Rd·E·A cannot overflow to ∞.
            let sane = |v: f32| v.is_finite() && v.abs() < 1e30;
            let ok = ip.p.to_array().into_iter().all(sane)
                && ip.n.is_finite()
                && ip.e.to_array().into_iter().all(sane)
                && ip.e.min_element() >= 0.0
                && sane(ip.area)
                && ip.area >= 0.0;
            if !ok {
                return Err(Error::invalid(
                    path,
                    format!("groups[{gi}].points[{i}]"),
                    "non-finite, negative or huge (>= 1e30) value",
                ));
            }
            v.push(ip);
        }
        out.push(v);
    }
    Ok(out)
}
