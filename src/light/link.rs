//! Light linking (docs/user/scene-file.md#light-linking): per light, the
//! objects it lights (`link`) and the objects that shadow it
//! (`shadow_link`), resolved once from names into bitsets over the scene's
//! objects — volumes first (their `Medium` index), then surfaces (their
//! `Accel` id: meshes, then level sets) — so the hot loop tests one bit.
//! Membership follows UsdCollectionAPI's rule for `expandPrims`
//! collections (the longest naming include or exclude decides, else
//! `includeRoot`), which a plain list of names reduces to "these" or "all
//! but these".

use glam::Vec3A;

use crate::accel::Accel;
use crate::math::Ray;
use crate::scene::{LinkSettings, Scene};
use crate::volume::{Instant, Medium, Step};
use crate::Rgb;

/// A set of objects: every one, or a bitset over object indices.
#[derive(Clone, Debug, Default)]
pub struct ObjectSet {
    all: bool,
    bits: Vec<u64>,
}

impl ObjectSet {
    pub fn everything() -> ObjectSet {
        ObjectSet {
            all: true,
            bits: Vec::new(),
        }
    }

    /// The objects of `names` that `link` takes.
    pub fn resolve(link: &LinkSettings, names: &[String]) -> ObjectSet {
        if link.is_everything() {
            return ObjectSet::everything();
        }
        let mut bits = vec![0u64; names.len().div_ceil(64)];
        for (i, n) in names.iter().enumerate() {
            if takes(link, n) {
                bits[i >> 6] |= 1 << (i & 63);
            }
        }
        let all = (0..names.len()).all(|i| bits[i >> 6] >> (i & 63) & 1 != 0);
        ObjectSet { all, bits }
    }

    /// Whether object `i` is in the set.
    #[inline(always)]
    pub fn has(&self, i: usize) -> bool {
        self.all
            || self
                .bits
                .get(i >> 6)
                .is_some_and(|w| w >> (i & 63) & 1 != 0)
    }

    /// Whether every object in `range` is in the set.
    fn covers(&self, range: std::ops::Range<usize>) -> bool {
        self.all || range.into_iter().all(|i| self.has(i))
    }
}

/// Whether pattern `p` names object `n` or an ancestor of it (`/a` names
/// `/a/b`, not `/ab`).
fn names(p: &str, n: &str) -> bool {
    let p = p.trim_end_matches('/');
    n == p || (n.starts_with(p) && n.as_bytes().get(p.len()) == Some(&b'/')) || p.is_empty()
}

/// UsdCollectionAPI membership of object `n` in `link` (expandPrims): the
/// longest include or exclude naming it decides, an exclude winning a tie;
/// none: `include_root`.
pub fn takes(link: &LinkSettings, n: &str) -> bool {
    let longest = |v: &[String]| {
        v.iter()
            .filter(|p| names(p, n))
            .map(|p| p.trim_end_matches('/').len() as i64)
            .max()
            .unwrap_or(-1)
    };
    let (inc, exc) = (longest(&link.includes), longest(&link.excludes));
    if inc < 0 && exc < 0 {
        return link.include_root;
    }
    inc > exc
}

/// The scene's object names in link order: volumes, meshes, level sets.
pub fn object_names(scene: &Scene) -> Vec<String> {
    (0..scene.volumes.len())
        .map(|i| scene.volume_name(i))
        .chain(scene.meshes.iter().map(|m| m.name.clone()))
        .chain(scene.levelsets.iter().map(|l| l.name.clone()))
        .collect()
}

/// The includes and excludes of `link` that name no object of `names`
/// (with `true` for an exclude).
pub fn unmatched<'a>(link: &'a LinkSettings, objects: &[String]) -> Vec<(&'a str, bool)> {
    let inc = link.includes.iter().map(|p| (p, false));
    inc.chain(link.excludes.iter().map(|p| (p, true)))
        .filter(|(p, _)| !objects.iter().any(|n| names(p, n)))
        .map(|(p, e)| (p.as_str(), e))
        .collect()
}

/// The warnings of `scene`'s links that name no object, one line each:
/// `light[i].link: "smoke" names no volume, mesh or level set (light 'key')`
/// (`field(i, shadow, exclude)` spells the field of light `i`'s link or
/// shadow link, its includes or excludes).
pub fn warnings(scene: &Scene, field: impl Fn(usize, bool, bool) -> String) -> Vec<String> {
    let objects = object_names(scene);
    let mut out = Vec::new();
    for (i, n) in scene.light_names.iter().enumerate() {
        for (shadow, link) in [(false, &n.link), (true, &n.shadow_link)] {
            for (p, exclude) in unmatched(link, &objects) {
                out.push(format!(
                    "{}: {p:?} names no volume, mesh or level set (light '{}')",
                    field(i, shadow, exclude),
                    scene.light_name(i).0
                ));
            }
        }
    }
    out
}

/// Per light, what it lights and what shadows it, as bitsets.
#[derive(Clone, Debug, Default)]
pub struct LightLinks {
    /// Number of volumes: surface id `m` is object `volumes + m`.
    volumes: usize,
    lit: Vec<ObjectSet>,
    shadowing: Vec<ObjectSet>,
    /// Per light: it lights every volume / every surface; every volume,
    /// every surface shadows it.
    flags: Vec<[bool; 4]>,
    /// Some light is linked: false keeps every integrator's plain path.
    any: bool,
}

const LIT_VOLUMES: usize = 0;
const LIT_SURFACES: usize = 1;
const SHADOW_VOLUMES: usize = 2;
const SHADOW_SURFACES: usize = 3;

impl LightLinks {
    /// The links of `scene`'s lights over its objects.
    pub fn new(scene: &Scene) -> LightLinks {
        let names = object_names(scene);
        let (nv, no) = (scene.volumes.len(), names.len());
        let mut l = LightLinks {
            volumes: nv,
            ..Default::default()
        };
        for i in 0..scene.lights.len() {
            let (lit, shadowing) = match scene.light_names.get(i) {
                Some(n) => (
                    ObjectSet::resolve(&n.link, &names),
                    ObjectSet::resolve(&n.shadow_link, &names),
                ),
                None => (ObjectSet::everything(), ObjectSet::everything()),
            };
            let f = [
                lit.covers(0..nv),
                lit.covers(nv..no),
                shadowing.covers(0..nv),
                shadowing.covers(nv..no),
            ];
            l.any |= f.iter().any(|b| !b);
            l.flags.push(f);
            l.lit.push(lit);
            l.shadowing.push(shadowing);
        }
        l
    }

    /// Whether some light does not light, or is not shadowed by, every object.
    #[inline(always)]
    pub fn any(&self) -> bool {
        self.any
    }

    /// Whether light `j` lights and is shadowed by every object.
    #[inline]
    pub fn is_plain(&self, j: usize) -> bool {
        !self.any || self.flags.get(j).is_none_or(|f| f.iter().all(|b| *b))
    }

    #[inline]
    fn flag(&self, j: usize, k: usize) -> bool {
        !self.any || self.flags.get(j).is_none_or(|f| f[k])
    }

    /// Light `j` lights every volume.
    #[inline]
    pub fn lights_all_volumes(&self, j: usize) -> bool {
        self.flag(j, LIT_VOLUMES)
    }

    /// Every volume shadows light `j`.
    #[inline]
    pub fn all_volumes_shadow(&self, j: usize) -> bool {
        self.flag(j, SHADOW_VOLUMES)
    }

    /// Light `j` lights volume `r`.
    #[inline]
    pub fn lights_volume(&self, j: usize, r: usize) -> bool {
        self.flag(j, LIT_VOLUMES) || self.lit[j].has(r)
    }

    /// Light `j` lights surface `m` (an `Accel` id).
    #[inline]
    pub fn lights_surface(&self, j: usize, m: u32) -> bool {
        self.flag(j, LIT_SURFACES) || self.lit[j].has(self.volumes + m as usize)
    }

    /// Light `j` lights one of `surfaces` at least.
    pub fn lights_any_surface(&self, j: usize, surfaces: &[u32]) -> bool {
        self.flag(j, LIT_SURFACES) || surfaces.iter().any(|m| self.lights_surface(j, *m))
    }

    /// Surface `m` shadows light `j`.
    #[inline]
    pub fn surface_shadows(&self, j: usize, m: u32) -> bool {
        self.flag(j, SHADOW_SURFACES) || self.shadowing[j].has(self.volumes + m as usize)
    }

    /// Volume `r` shadows light `j`.
    #[inline]
    pub fn volume_shadows(&self, j: usize, r: usize) -> bool {
        self.flag(j, SHADOW_VOLUMES) || self.shadowing[j].has(r)
    }

    /// Whether a surface between `ray`'s origin and `tmax` shadows light
    /// `j`: surfaces outside its shadow link are passed through; moving
    /// meshes are met in their pose at `time` (frames from the frame).
    #[inline]
    pub fn occluded(&self, accel: &Accel, j: usize, ray: &Ray, tmax: f32, time: f32) -> bool {
        if self.flag(j, SHADOW_SURFACES) {
            return accel.occluded_at(ray, tmax, time);
        }
        let mut o = ray.o;
        let mut left = tmax;
        // Each pass starts past the last hit (the accel skips hits within
        // its epsilon of the origin), so this ends after the hits along the ray.
        for _ in 0..1024 {
            let Some(h) = accel.intersect_at(&Ray::new(o, ray.d), left, time) else {
                return false;
            };
            if self.surface_shadows(j, h.mesh) {
                return true;
            }
            o = h.p;
            left -= h.t;
            if !(left > 0.0) {
                return false;
            }
        }
        false
    }

    /// Optical depth towards light `j` along `ray` at time `at` over
    /// `[t0, t1]` through the volumes that shadow it (`Medium::tau_at`
    /// otherwise); moving volumes are met in their pose at `at`.
    #[inline]
    pub fn tau(
        &self,
        medium: &Medium,
        j: usize,
        (ray, at): (&Ray, Instant),
        span: (f32, f32),
        step: Step,
        u: f32,
    ) -> Rgb {
        if self.all_volumes_shadow(j) {
            return medium.tau_at(ray, at, span, step, u);
        }
        let mut s = Rgb::ZERO;
        for (i, r) in medium.regions.iter().enumerate() {
            if self.shadowing[j].has(i) {
                s += r.tau_at(ray, at, span, step, u);
            }
        }
        s
    }

    /// Σ σs·p(cosθ) at `p` over the volumes light `j` lights (pbrt's
    /// AggregateVolume's σs·p restricted to them); `Medium::phase` × σs
    /// when it lights them all.
    #[inline(never)]
    pub fn scattering(&self, medium: &Medium, j: usize, p: Vec3A, cos_theta: f32) -> Rgb {
        let mut s = Rgb::ZERO;
        for (i, r) in medium.regions.iter().enumerate() {
            if self.lights_volume(j, i) {
                let ss = r.sigma_s_at(p);
                if ss != Rgb::ZERO {
                    s += ss * r.region.phase.eval(cos_theta);
                }
            }
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn link(root: bool, inc: &[&str], exc: &[&str]) -> LinkSettings {
        let v = |x: &[&str]| x.iter().map(|s| s.to_string()).collect();
        LinkSettings {
            include_root: root,
            includes: v(inc),
            excludes: v(exc),
        }
    }

    /// UsdCollectionAPI's rule, as usd-core's ComputeMembershipQuery
    /// answers it (tests/it/light_linking.rs checks murk against pxr).
    #[test]
    fn longest_naming_path_decides() {
        let l = link(false, &["/W/fx"], &["/W/fx/smoke"]);
        assert!(takes(&l, "/W/fx/fire"));
        assert!(!takes(&l, "/W/fx/smoke"));
        assert!(!takes(&l, "/W/fx/smoke/puff"));
        assert!(!takes(&l, "/W/fxa"));
        assert!(!takes(&l, "/W/other"));
        let l = link(true, &["/W/a/b"], &["/W/a"]);
        assert!(takes(&l, "/W/a/b"));
        assert!(!takes(&l, "/W/a/c"));
        assert!(takes(&l, "/W/c"));
        // Scene-file names: exact matches.
        let l = LinkSettings::from_lists(None, &["fog".into()]);
        assert!(!takes(&l, "fog") && takes(&l, "smoke"));
    }

    #[test]
    fn sets_resolve_to_bits() {
        let names: Vec<String> = (0..70).map(|i| format!("o{i}")).collect();
        let s = ObjectSet::resolve(&link(false, &["o3", "o66"], &[]), &names);
        assert!(s.has(3) && s.has(66) && !s.has(4) && !s.has(65));
        assert!(!s.covers(0..70) && s.covers(3..4));
        assert!(ObjectSet::resolve(&link(true, &[], &[]), &names).covers(0..70));
        let unknown = link(false, &["nope", "o1"], &["o1/x"]);
        assert_eq!(
            unmatched(&unknown, &names),
            [("nope", false), ("o1/x", true)]
        );
    }
}
