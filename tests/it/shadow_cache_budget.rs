//! The shadow cache's budget (`shadow_cache::budget`): built only where its
//! marches cost fewer than the shadow rays it replaces, within the memory
//! cap, and dropped when its probed error misses the target; every other
//! outcome renders exactly as the cache off, and `--stats` says which.

use crate::render_shadow_cache::{blob_raw, blob_text_at};
use crate::support::*;
use murk::import::scene_file::parse_scene;
use murk::integrator::shadow_cache::budget::describe;
use murk::integrator::shadow_cache::{Budget, Outcome, RegionOutcome, ShadowCache, Stop};
use murk::render::Prepared;
use murk::scene::Scene;

use crate::support::{trial, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(a_cache_that_does_not_pay_is_not_built),
        trial!(a_cache_that_pays_is_built),
        trial!(a_cache_over_the_memory_cap_falls_back_and_says_so),
        trial!(a_cache_that_misses_its_target_is_dropped),
        trial!(a_cache_build_reports_its_progress),
    ]
}

/// The outcomes of the only volume, per light.
fn outcomes(prep: &Prepared) -> Vec<Outcome> {
    match &prep.state.cache_outcomes().regions[..] {
        [RegionOutcome { region: 0, lights }] => lights.clone(),
        o => panic!("one volume's outcomes: {o:?}"),
    }
}

/// Renders of `on` and `off` at `spp` are bit-identical.
fn same_render(on: &Scene, off: &Scene, spp: u32) {
    let (a, b) = (
        render_scene(on, spp, 7, None),
        render_scene(off, spp, 7, None),
    );
    for (p, q) in a.pixels.iter().zip(&b.pixels) {
        assert_eq!(p.beauty.to_array(), q.beauty.to_array());
        assert_eq!(p.single_scatter.to_array(), q.single_scatter.to_array());
    }
}

fn blob(dir: &std::path::Path, cache: bool, spp: u32) -> Scene {
    parse_scene(&blob_text_at(cache, spp), &dir.join("s.toml"), dir).unwrap()
}

/// 32×32 pixels at 1 spp trace about 1.4e4 shadow rays, fewer than the
/// coarsest lattice's marches: no cache, exact shadows, the very image of
/// the cache off.
fn a_cache_that_does_not_pay_is_not_built() {
    let dir = tempfile::tempdir().unwrap();
    blob_raw(dir.path());
    let scene = blob(dir.path(), true, 1);
    let prep = Prepared::new(&scene).unwrap();
    assert!(prep.shadow_cache().is_none());
    for o in outcomes(&prep) {
        let Outcome::NotWorthIt { cost, replaced } = o else {
            panic!("{o:?}")
        };
        assert!(cost > replaced && replaced > 0.0, "{o:?}");
    }
    same_render(&scene, &blob(dir.path(), false, 1), 1);
}

/// At 64 spp the render traces 60× more: both delta lights cached (in
/// their deep shadow maps, which are tried first), each within the target,
/// and the estimate of the shadow rays it replaces within a factor of two
/// of the render's count (about 8.7e5).
fn a_cache_that_pays_is_built() {
    let dir = tempfile::tempdir().unwrap();
    blob_raw(dir.path());
    let scene = blob(dir.path(), true, 64);
    let prep = Prepared::new(&scene).unwrap();
    let cache = prep.shadow_cache().expect("built");
    assert_eq!(cache.maps.iter().flatten().count(), 2);
    for o in outcomes(&prep) {
        let Outcome::Mapped { err, .. } = o else {
            panic!("{o:?}")
        };
        assert!(err <= murk::integrator::shadow_cache::TOLERANCE, "{err}");
    }
    let step = scene.integrator.march_step();
    let budget = Budget::of_render(&scene, &prep.world, step, 64);
    let rays = budget.points.len() as f64 * budget.rays_per_point;
    assert!((4.3e5..1.8e6).contains(&rays), "{rays}");
}

/// With a cap below what the coarsest lattice needs, no lattice is built
/// and each light says why; with the cap right at the finest level that
/// pays, the search stops there.
fn a_cache_over_the_memory_cap_falls_back_and_says_so() {
    let dir = tempfile::tempdir().unwrap();
    blob_raw(dir.path());
    let scene = blob(dir.path(), true, 64);
    let prep = Prepared::new(&scene).unwrap();
    let it = &scene.integrator;
    let mut budget = Budget::of_render(&scene, &prep.world, it.march_step(), 64);
    budget.cap_bytes = 1000;
    let (w, step) = (&prep.world, it.shadow_march_step());
    let (cache, out) = ShadowCache::build_within(&w.medium, &w.lights, step, &budget, &|_, _| {});
    assert!(cache.is_none());
    let lights = &out.regions[0].lights;
    assert_eq!(lights.len(), 2);
    for o in lights {
        assert!(
            matches!(o, Outcome::OverCap { bytes, cap: 1000 } if *bytes > 1000),
            "{o:?}"
        );
    }
    // Each light's map first (none fits either), then the lattice's line.
    let lines = describe(&out);
    assert_eq!(lines.len(), 4, "{lines:?}");
    for (l, line) in lines[..2].iter().enumerate() {
        let head = format!(
            "shadow cache light[{l}]: deep shadow map: not built (the coarsest map would \
             pass the memory cap); fell back to the world lattice"
        );
        assert_eq!(line, &head);
    }
    for (l, line) in lines[2..].iter().enumerate() {
        let head = format!("shadow cache volume[0] light[{l}]: exact shadows: over");
        assert!(line.starts_with(&head), "{line}");
    }
    // Room for the uncapped cache (its maps' lines before their empty
    // ends are trimmed, too): the same choices as without a cap.
    let full = prep.shadow_cache().expect("built without a cap");
    budget.cap_bytes = 4 * full.memory_bytes();
    let (capped, out) = ShadowCache::build_within(&w.medium, &w.lights, step, &budget, &|_, _| {});
    assert_eq!(capped.expect("fits").memory_bytes(), full.memory_bytes());
    assert_eq!(&out, prep.state.cache_outcomes());
}

/// A constant fog in a hard-faced box: τ has a kink at the faces that no
/// level resolves to the 0.15 % target, so the lattice is dropped, the
/// render is the cache-off render, and the outcome says so.
fn a_cache_that_misses_its_target_is_dropped() {
    let dir = tempfile::tempdir().unwrap();
    let ones: Vec<u8> = (0..512).flat_map(|_| 1.0f32.to_le_bytes()).collect();
    std::fs::write(dir.path().join("fog.raw"), ones).unwrap();
    let text = |cache: bool| {
        format!(
            r#"
[camera]
from = [0, 0, -5]
to = [0, 0, 0]
fov = 40
[film]
width = 40
height = 40
spp = 64
[integrator]
kind = "single"
step = 0.05
shadow_cache = {cache}
[[light]]
kind = "point"
position = [0, 3, 0]
intensity = [40, 40, 40]
[[volume]]
kind = "grid"
min = [-1.5, -1.5, -0.5]
max = [1.5, 1.5, 0.5]
sigma_a = [0.05, 0.05, 0.05]
sigma_s = [0.3, 0.3, 0.3]
density = {{ raw = "fog.raw", dims = [8, 8, 8] }}
"#
        )
    };
    let scene = |c| parse_scene(&text(c), &dir.path().join("s.toml"), dir.path()).unwrap();
    let prep = Prepared::new(&scene(true)).unwrap();
    assert!(prep.shadow_cache().is_none());
    let [o] = outcomes(&prep)[..] else {
        panic!("one light")
    };
    let Outcome::MissedTarget { err, stop, .. } = o else {
        panic!("{o:?}")
    };
    assert!(err > murk::integrator::shadow_cache::TOLERANCE, "{err}");
    assert_ne!(stop, Stop::Cap, "{o:?}");
    // The light's map missed too, and says it fell back to the lattice.
    let lines = describe(prep.state.cache_outcomes());
    assert_eq!(lines.len(), 2, "{lines:?}");
    assert!(
        lines[0].starts_with("shadow cache light[0]: deep shadow map: ")
            && lines[0].ends_with("fell back to the world lattice"),
        "{}",
        lines[0]
    );
    assert!(
        lines[1].contains("light[0]: exact shadows: missed its target"),
        "{}",
        lines[1]
    );
    same_render(&scene(true), &scene(false), 2);
}

/// The build counts its lattice points through the progress callback:
/// never past the total, ending at it, one point per point and light of
/// every level built.
fn a_cache_build_reports_its_progress() {
    let dir = tempfile::tempdir().unwrap();
    blob_raw(dir.path());
    let scene = blob(dir.path(), true, 64);
    let prep = Prepared::new(&scene).unwrap();
    let it = &scene.integrator;
    let budget = Budget::of_render(&scene, &prep.world, it.march_step(), 64);
    let (w, step) = (&prep.world, it.shadow_march_step());
    let seen = std::sync::Mutex::new(Vec::new());
    let (cache, _) = ShadowCache::build_within(&w.medium, &w.lights, step, &budget, &|d, t| {
        seen.lock().unwrap().push((d, t))
    });
    let cache = cache.expect("built");
    let seen = seen.into_inner().unwrap();
    assert!(!seen.is_empty());
    assert!(seen.iter().all(|&(d, t)| d <= t), "{seen:?}");
    let &(done, total) = seen.iter().max().unwrap();
    assert_eq!(done, total);
    // Two delta lights; at least the kept level's points were built.
    assert!(
        done as usize >= 2 * cache.points,
        "{done} vs {}",
        cache.points
    );
}
