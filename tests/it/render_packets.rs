//! A pixel's samples marched as packets (`render::packets`, the grey march
//! eight rays wide) give every pixel the bits the scalar path gives it.

use crate::support::*;
use murk::film::extras::NoExtras;
use murk::film::PixelAccumulator;
use murk::import::scene_file::parse_scene;
use murk::render::{packets, sample_pixel, Prepared};
use murk::sampler::Sampler;

use crate::support::{trial, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(packets_give_the_scalar_paths_bits),
        trial!(packets_over_a_dense_grid_give_the_scalar_paths_bits),
        trial!(packets_with_surfaces_and_clipping_give_the_scalar_paths_bits),
        trial!(packets_under_two_lights_and_in_colour_give_the_scalar_paths_bits),
        trial!(packets_across_neighbouring_pixels_give_the_scalar_paths_bits),
    ]
}

/// The fixture scene `name`, its light moved to `light` (a point light's
/// position line) when given.
fn fixture(name: &str, light: Option<&str>) -> murk::scene::Scene {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/scenes");
    let mut text = std::fs::read_to_string(dir.join(name)).unwrap();
    if let Some(l) = light {
        let at = text.find("\nposition = ").expect("a point light") + 1;
        let end = at + text[at..].find('\n').unwrap();
        text.replace_range(at..end, &format!("position = {l}"));
    }
    parse_scene(&text, &dir.join(name), &dir).unwrap()
}

/// Whether `prep`'s shadow cache holds a world lattice, which packets
/// march eight lanes wide (a deep shadow map's lights take the scalar
/// march lane by lane).
fn lattice(prep: &Prepared) -> bool {
    prep.shadow_cache()
        .and_then(|c| c.first_lattice(0))
        .is_some()
}

/// A light at the cloud's top corner, too near for a deep shadow map: the
/// world lattice is kept at 64 spp.
const VDB_NEAR: &str = "[0.6, 1.7, -0.9]";

/// The committed VDB cloud at 11 spp (a full packet and a part one), over
/// a crop through its edge and core: film pixels against the scalar
/// path's samples, accumulated in the same order; under its own light (a
/// deep shadow map) and a near one (the lattice).
fn packets_give_the_scalar_paths_bits() {
    for light in [None, Some(VDB_NEAR)] {
        let mut scene = fixture("vdb_smoke.toml", light);
        // The budget of a 64-spp render: the shadow cache pays (at the
        // film's 8 spp exact shadows are cheaper) and packets apply.
        scene.film.spp = 64;
        let prep = Prepared::new(&scene).unwrap();
        assert_eq!(lattice(&prep), light.is_some(), "the cache under {light:?}");
        assert!(packets::applies(&prep, false), "the cloud takes packets");
        assert!(
            !packets::applies(&prep, true),
            "extra outputs keep the scalar path"
        );
        let [pixels, lit, _] = same_bits(&scene, &prep, [0.3, 0.7, 0.25, 0.75]);
        // The crop crossed the cloud: most compared pixels saw it.
        assert!(pixels > 100 && lit * 2 > pixels, "{lit} of {pixels}");
    }
}

/// The golden raw smoke (a dense grid) takes packets, to the scalar
/// path's bits, under its own light (a deep shadow map) and a near one
/// (the lattice).
fn packets_over_a_dense_grid_give_the_scalar_paths_bits() {
    for light in [None, Some("[0.5, 0.5, -0.5]")] {
        let mut scene = fixture("golden_smoke.toml", light);
        scene.film.spp = 256;
        let prep = Prepared::new(&scene).unwrap();
        assert!(
            matches!(scene.volumes[0].density, murk::volume::Density::Dense(_)),
            "a raw grid is dense"
        );
        assert_eq!(lattice(&prep), light.is_some(), "the cache under {light:?}");
        assert!(
            packets::applies(&prep, false),
            "the raw smoke takes packets"
        );
        let [pixels, lit, _] = same_bits(&scene, &prep, [0.2, 0.8, 0.2, 0.8]);
        assert!(pixels > 50 && lit * 2 > pixels, "{lit} of {pixels}");
    }
}

/// The VDB cloud over a ground quad with a ball in its
/// base: camera rays end at the surfaces, shadow rays stop at them, and
/// the surfaces are shaded through the cloud; then the same with clipping
/// planes through the cloud; under the near light (the lattice) and the
/// scene's own (a deep shadow map). Packets apply and give the scalar
/// path's bits.
fn packets_with_surfaces_and_clipping_give_the_scalar_paths_bits() {
    let dir = tempfile::tempdir().unwrap();
    let ground = "v -4 0.3 -4\nv 4 0.3 -4\nv 4 0.3 4\nv -4 0.3 4\nf 1 3 2\nf 1 4 3\n";
    std::fs::write(dir.path().join("ground.obj"), ground).unwrap();
    sphere_obj(&dir.path().join("ball.obj"), [0.35, 0.45, -0.3], 0.45);
    let fixture =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/scenes/vdb_smoke.toml");
    let cloud = std::fs::read_to_string(&fixture).unwrap();
    let vdb = fixture.parent().unwrap().join("../vdb/smoke_blob.vdb");
    let cloud = cloud.replace("../vdb/smoke_blob.vdb", vdb.to_str().unwrap());
    let meshes = r#"
[[mesh]]
file = "ground.obj"
material = { kind = "diffuse", color = [0.6, 0.55, 0.5] }
[[mesh]]
file = "ball.obj"
material = { kind = "diffuse", color = [0.3, 0.5, 0.8] }
"#;
    let near = cloud.replacen(
        "position = [-2.0, 4.0, -3.0]",
        &format!("position = {VDB_NEAR}"),
        1,
    );
    assert_ne!(near, cloud);
    let cases = [
        (&near, None),
        (&near, Some("clip = [4.7, 5.4]\n")),
        (&cloud, None),
    ];
    for (cloud, clip) in cases {
        let mut text = cloud.clone() + meshes;
        if let Some(c) = clip {
            text = text.replacen("[camera]\n", &format!("[camera]\n{c}"), 1);
        }
        let mut scene = parse_scene(&text, &dir.path().join("s.toml"), dir.path()).unwrap();
        assert_eq!(scene.meshes.len(), 2);
        assert_eq!(scene.camera.clip.is_some(), clip.is_some());
        scene.film.spp = 64;
        let prep = Prepared::new(&scene).unwrap();
        assert!(packets::applies(&prep, false), "surfaces take packets");
        assert_eq!(lattice(&prep), std::ptr::eq(cloud, &near));
        // The cloud's lower half, over the ball and the ground.
        let [pixels, lit, surfaced] = same_bits(&scene, &prep, [0.25, 0.75, 0.35, 0.8]);
        assert!(pixels > 150 && lit * 3 > pixels, "{lit} of {pixels} lit");
        // Clipped, the far plane cuts off the ground beyond the cloud.
        let want = if clip.is_some() { 10 } else { pixels / 4 };
        assert!(surfaced > want, "{surfaced} of {pixels} show a surface");
    }
}

/// `scene`'s film at 11 spp (a full packet and a part one) over `crop`,
/// against the scalar path's samples accumulated in the same order, every
/// third pixel. Returns how many it compared, how many of them the volume
/// lit and how many show a surface.
fn same_bits(scene: &murk::scene::Scene, prep: &Prepared, crop: [f32; 4]) -> [u32; 3] {
    same_bits_at(scene, prep, crop, 11, 3)
}

/// `same_bits` at `spp`, every `every`th pixel.
fn same_bits_at(
    scene: &murk::scene::Scene,
    prep: &Prepared,
    crop: [f32; 4],
    spp: u32,
    every: usize,
) -> [u32; 3] {
    let seed = 5;
    let film = render_scene(scene, spp, seed, Some(crop));
    let mut pixels = 0;
    let (mut lit, mut surfaced) = (0, 0);
    for y in (film.y0..film.y1).step_by(every) {
        for x in (film.x0..film.x1).step_by(every) {
            let mut acc = PixelAccumulator::default();
            for i in 0..spp {
                let mut s = Sampler::with_kind(prep.sampler, seed, x, y, i);
                acc.add(&sample_pixel(prep, x, y, &mut s, &mut NoExtras).0);
            }
            let (want, got) = (acc.mean(), film.get(x, y));
            for (name, a, b) in [
                ("beauty", got.beauty, want.beauty),
                ("transmittance", got.transmittance, want.transmittance),
                ("single_scatter", got.single_scatter, want.single_scatter),
                ("surface", got.surface, want.surface),
            ] {
                assert_eq!(a.to_array(), b.to_array(), "{name} at ({x}, {y})");
            }
            assert_eq!(
                got.alpha.to_bits(),
                want.alpha.to_bits(),
                "alpha at ({x}, {y})"
            );
            assert_eq!(got.z.to_bits(), want.z.to_bits(), "z at ({x}, {y})");
            pixels += 1;
            lit += (want.single_scatter.y > 0.0) as u32;
            surfaced += (want.surface != murk::Rgb::ZERO) as u32;
        }
    }
    [pixels, lit, surfaced]
}

/// A distant fill light, appended to a scene file's text.
const FILL: &str = "
[[light]]
kind = \"distant\"
direction = [0.5, -1.0, 0.3]
L = [0.9, 0.8, 0.7]
";

/// The VDB cloud under its own point light and a distant fill (each lane
/// picks its light as the scalar march picks it), grey and with colours
/// (σa and σs per channel: a depth per channel in every lane), and
/// coloured under its own light alone; under deep shadow maps and, with
/// the near light, the lattice looked up lane by lane. Packets apply and
/// give the scalar path's bits.
fn packets_under_two_lights_and_in_colour_give_the_scalar_paths_bits() {
    let fixture =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/scenes/vdb_smoke.toml");
    let cloud = std::fs::read_to_string(&fixture).unwrap();
    let colour = |t: &str| {
        t.replacen("sigma_a = [0.4, 0.4, 0.4]", "sigma_a = [0.9, 0.4, 0.2]", 1)
            .replacen("sigma_s = [4.0, 4.0, 4.0]", "sigma_s = [3.0, 4.0, 5.0]", 1)
    };
    let near = cloud.replacen(
        "position = [-2.0, 4.0, -3.0]",
        &format!("position = {VDB_NEAR}"),
        1,
    );
    assert!(near != cloud && colour(&cloud) != cloud);
    let cases = [
        (cloud.clone() + FILL, 2, false),
        (near.clone() + FILL, 2, false),
        (colour(&cloud) + FILL, 2, true),
        (colour(&near), 1, true),
        (colour(&near) + FILL, 2, true),
    ];
    let mut lattices = 0;
    for (text, n, coloured) in cases {
        let mut scene = parse_scene(&text, &fixture, fixture.parent().unwrap()).unwrap();
        assert_eq!(scene.lights.len(), n);
        let sa = scene.volumes[0].sigma_a;
        assert_eq!(sa.x != sa.y, coloured);
        scene.film.spp = 64;
        let prep = Prepared::new(&scene).unwrap();
        assert!(
            packets::applies(&prep, false),
            "{n} lights, coloured {coloured}"
        );
        lattices += lattice(&prep) as u32;
        let [pixels, lit, _] = same_bits(&scene, &prep, [0.3, 0.7, 0.25, 0.75]);
        assert!(pixels > 100 && lit * 2 > pixels, "{lit} of {pixels}");
    }
    // The near light's lattice was among the caches compared.
    assert!(lattices > 0, "{lattices}");
}

/// At 1 to 4 spp a packet holds neighbouring pixels' samples (2×2 pixels
/// at 2 spp, 1×2 at 3 and 4, 4×2 at 1: `packets::block`), over crops whose
/// odd edges cut blocks short: every pixel gets the scalar path's bits
/// (its own samples, in sample order), under one light (the lattice's
/// slots) and two (each lane's own lookups).
fn packets_across_neighbouring_pixels_give_the_scalar_paths_bits() {
    assert_eq!(packets::block(2), (2, 2));
    assert_eq!(packets::block(3), (1, 2));
    assert_eq!(packets::block(1), (4, 2));
    assert_eq!(packets::block(5), (1, 1));
    let fixture =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/scenes/vdb_smoke.toml");
    let near = std::fs::read_to_string(&fixture).unwrap().replacen(
        "position = [-2.0, 4.0, -3.0]",
        &format!("position = {VDB_NEAR}"),
        1,
    );
    for (text, spps) in [(near.clone(), [2, 3]), (near + FILL, [1, 4])] {
        let mut scene = parse_scene(&text, &fixture, fixture.parent().unwrap()).unwrap();
        scene.film.spp = 64;
        let prep = Prepared::new(&scene).unwrap();
        assert!(packets::applies(&prep, false));
        assert!(lattice(&prep), "the near light's lattice");
        for spp in spps {
            // 128² film: 41 × 43 pixels, blocks cut at the odd edges.
            let crop = [0.3, 0.62, 0.3, 0.635];
            let [pixels, lit, _] = same_bits_at(&scene, &prep, crop, spp, 1);
            assert!(
                pixels > 1500 && lit * 2 > pixels,
                "{lit} of {pixels} at {spp} spp"
            );
        }
    }
}
