//! A pixel's samples marched as packets (`render::packets`, the grey march
//! eight rays wide) give every pixel the bits the scalar path gives it.

use crate::support::*;
use murk::film::extras::NoExtras;
use murk::film::PixelAccumulator;
use murk::import::scene_file::load_scene;
use murk::render::{packets, sample_pixel, Prepared};
use murk::sampler::Sampler;

use crate::support::{trial, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![trial!(packets_give_the_scalar_paths_bits)]
}

/// The committed VDB cloud at 11 spp (a full packet and a part one), over
/// a crop through its edge and core: film pixels against the scalar
/// path's samples, accumulated in the same order.
fn packets_give_the_scalar_paths_bits() {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/scenes/vdb_smoke.toml");
    let mut scene = load_scene(&path).unwrap();
    // The budget of a 64-spp render: the shadow cache pays (at the film's
    // 8 spp exact shadows are cheaper) and the grey kernel takes packets.
    scene.film.spp = 64;
    let prep = Prepared::new(&scene).unwrap();
    assert!(packets::applies(&prep, false), "the cloud takes packets");
    assert!(
        !packets::applies(&prep, true),
        "extra outputs keep the scalar path"
    );
    let (spp, seed) = (11, 5);
    let film = render_scene(&scene, spp, seed, Some([0.3, 0.7, 0.25, 0.75]));
    let mut pixels = 0;
    let mut lit = 0;
    for y in (film.y0..film.y1).step_by(3) {
        for x in (film.x0..film.x1).step_by(3) {
            let mut acc = PixelAccumulator::default();
            for i in 0..spp {
                let mut s = Sampler::with_kind(prep.sampler, seed, x, y, i);
                acc.add(&sample_pixel(&prep, x, y, &mut s, &mut NoExtras).0);
            }
            let (want, got) = (acc.mean(), film.get(x, y));
            for (name, a, b) in [
                ("beauty", got.beauty, want.beauty),
                ("transmittance", got.transmittance, want.transmittance),
                ("single_scatter", got.single_scatter, want.single_scatter),
            ] {
                assert_eq!(a.to_array(), b.to_array(), "{name} at ({x}, {y})");
            }
            assert_eq!(
                got.alpha.to_bits(),
                want.alpha.to_bits(),
                "alpha at ({x}, {y})"
            );
            pixels += 1;
            lit += (want.single_scatter.y > 0.0) as u32;
        }
    }
    // The crop crossed the cloud: most compared pixels saw it.
    assert!(pixels > 100 && lit * 2 > pixels, "{lit} of {pixels}");
}
