//! Light linking (docs/user/scene-file.md#light-linking): a light linked to
//! one of two volumes leaves the other's lit layers at exactly zero; a
//! shadow-link exclude casts the same image as removing the occluder; a
//! link naming no object is a warning. Per-group beauty layers
//! (docs/user/outputs.md#light-groups) plus emission sum to the beauty.

use std::path::Path;

use murk::output::exr_read::{read_exr, ExrImage};

use crate::support::{self, trial, Test};

pub(crate) fn tests() -> Vec<Test> {
    vec![
        trial!(linked_lights_leave_the_other_volume_dark),
        trial!(shadow_link_exclude_casts_no_shadow),
        trial!(a_link_naming_nothing_is_a_warning),
        trial!(group_beauty_and_emission_sum_to_the_beauty),
    ]
}

/// Render scene `toml` in `dir` through the CLI; stderr too.
pub(crate) fn render(dir: &Path, name: &str, toml: &str) -> (ExrImage, String) {
    let scene = dir.join(format!("{name}.toml"));
    std::fs::write(&scene, toml).unwrap();
    let out = dir.join(format!("{name}.exr"));
    let (code, _, err) = support::run_murk(&[
        "render",
        scene.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    (read_exr(&out).unwrap(), err)
}

pub(crate) fn ch<'a>(img: &'a ExrImage, name: &str) -> &'a [f32] {
    img.channel(name)
        .unwrap_or_else(|| panic!("no channel {name} in {:?}", img.layers()))
}

/// Two scattering boxes side by side, `smoke` left and `fog` right (no
/// camera ray meets both), lit by `key` and `fill` (their `links`).
pub(crate) fn two_volumes(integrator: &str, key_link: &str, fill_link: &str) -> String {
    format!(
        r#"
[camera]
from = [0.0, 0.5, -7.0]
to = [0.0, 0.0, 0.0]
fov = 40
[film]
width = 32
height = 16
spp = 2
light_groups = true
[integrator]
kind = "{integrator}"
step = 0.1
max_depth = 4
[[volume]]
kind = "homogeneous"
name = "smoke"
min = [-2.6, -1, -1]
max = [-0.6, 1, 1]
sigma_a = [0.1, 0.1, 0.1]
sigma_s = [0.6, 0.5, 0.4]
[[volume]]
kind = "homogeneous"
name = "fog"
min = [0.6, -1, -1]
max = [2.6, 1, 1]
sigma_a = [0.1, 0.1, 0.1]
sigma_s = [0.4, 0.5, 0.6]
[[light]]
kind = "point"
name = "key"
position = [0.0, 3.0, -1.0]
intensity = [20, 20, 20]
{key_link}
[[light]]
kind = "sphere"
name = "fill"
radius = 0.4
intensity = 8
transform = {{ translate = [0.0, -2.5, -2.0] }}
{fill_link}
"#
    )
}

fn linked_lights_leave_the_other_volume_dark() {
    let dir = tempfile::tempdir().unwrap();
    for integrator in ["single", "volpath"] {
        let toml = two_volumes(
            integrator,
            "link = [\"smoke\"]",
            "link_exclude = [\"smoke\"]",
        );
        let (img, _) = render(dir.path(), integrator, &toml);
        let (toml_plain, name) = (two_volumes(integrator, "", ""), format!("{integrator}0"));
        let (plain, _) = render(dir.path(), &name, &toml_plain);
        for c in ["R", "G", "B"] {
            let key = ch(&img, &format!("single_scatter.key.{c}"));
            let fill = ch(&img, &format!("single_scatter.fill.{c}"));
            let (mut k, mut f, mut both) = (0, 0, 0);
            for (a, b) in key.iter().zip(fill) {
                // Each pixel sees one box: one light lights it, the other is 0.
                assert!(*a == 0.0 || *b == 0.0, "{integrator}: key {a} and fill {b}");
                k += (*a > 0.0) as u32;
                f += (*b > 0.0) as u32;
            }
            // Unlinked, both light both boxes (the test can fail).
            let pk = ch(&plain, &format!("single_scatter.key.{c}"));
            let pf = ch(&plain, &format!("single_scatter.fill.{c}"));
            for (a, b) in pk.iter().zip(pf) {
                both += (*a > 0.0 && *b > 0.0) as u32;
            }
            assert!(
                k > 10 && f > 10 && both > 10,
                "{integrator}: {k} {f} {both}"
            );
        }
        // Linked lights trace fewer shadow rays, never more: the light
        // picked for an unlinked box is skipped before its shadow ray.
        if integrator == "single" {
            let lit = |img: &ExrImage| ch(img, "single_scatter.G").iter().sum::<f32>();
            assert!(lit(&img) < lit(&plain), "linking removes light");
        }
    }
}

/// A floor under a point light, a ball and a fog box between them; the
/// fog lies above everything the camera sees.
fn floor_scene(dir: &Path, integrator: &str, occluders: bool, light_extra: &str) -> String {
    let floor = dir.join("floor.obj");
    std::fs::write(
        &floor,
        "v -3 0 -3\nv 3 0 -3\nv 3 0 3\nv -3 0 3\nf 1 2 3\nf 1 3 4\n",
    )
    .unwrap();
    let ball = dir.join("ball.obj");
    support::sphere_obj(&ball, [0.9, 1.4, 0.3], 0.5);
    let mut s = format!(
        r#"
[camera]
from = [0.0, 2.0, -6.0]
to = [0.0, 0.0, 0.5]
fov = 45
[film]
width = 32
height = 24
spp = 1
[integrator]
kind = "{integrator}"
step = 0.1
max_depth = 1
[[mesh]]
file = "{floor}"
name = "floor"
material = {{ kind = "diffuse", color = [0.8, 0.8, 0.8] }}
[[light]]
kind = "point"
name = "key"
position = [0.0, 6.0, 0.0]
intensity = [40, 40, 40]
{light_extra}
"#,
        floor = floor.display()
    );
    if occluders {
        s += &format!(
            r#"
[[mesh]]
file = "{ball}"
name = "ball"
material = {{ kind = "diffuse", color = [0.5, 0.5, 0.5] }}
[[volume]]
kind = "homogeneous"
name = "cloud"
min = [-1.5, 4.0, -1.5]
max = [0.5, 4.6, 1.0]
sigma_a = [1.5, 1.5, 1.5]
sigma_s = [0.5, 0.5, 0.5]
"#,
            ball = ball.display()
        );
    }
    s
}

fn shadow_link_exclude_casts_no_shadow() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for integrator in ["single", "volpath"] {
        let unshadowed = "shadow_link_exclude = [\"ball\", \"cloud\"]";
        let (a, _) = render(d, "a", &floor_scene(d, integrator, true, unshadowed));
        let (b, _) = render(d, "b", &floor_scene(d, integrator, false, ""));
        let (c, _) = render(d, "c", &floor_scene(d, integrator, true, ""));
        let (za, zb) = (ch(&a, "Z"), ch(&b, "Z"));
        let (mut floor, mut shadowed) = (0, 0);
        for ch_name in ["surface.R", "surface.G", "surface.B"] {
            let (sa, sb, sc) = (ch(&a, ch_name), ch(&b, ch_name), ch(&c, ch_name));
            for i in 0..za.len() {
                // Where the camera sees the floor in both: the same light,
                // bit for bit (the ball and the cloud cast nothing).
                if za[i].is_finite() && za[i] == zb[i] {
                    assert_eq!(sa[i], sb[i], "{integrator} {ch_name} pixel {i}");
                    floor += 1;
                    shadowed += (sc[i] < 0.9 * sb[i]) as u32;
                }
            }
        }
        // Without the exclude the ball and the cloud do shadow the floor.
        assert!(
            floor > 600 && shadowed > 30,
            "{integrator}: {floor} {shadowed}"
        );
    }
}

fn a_link_naming_nothing_is_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let toml = two_volumes("single", "link = [\"smoke\", \"smokey\"]", "");
    let toml = toml.replace("light_groups = true", "light_groups = false");
    let (_, err) = render(dir.path(), "w", &toml);
    let lines: Vec<&str> = err.lines().filter(|l| l.contains("smokey")).collect();
    assert_eq!(lines.len(), 1, "{err}");
    assert!(
        lines[0].contains("light[0].link") && lines[0].contains("'key'"),
        "{err}"
    );
    let toml = two_volumes("single", "", "shadow_link_exclude = [\"nothing\"]");
    let (_, err) = render(dir.path(), "w2", &toml);
    assert!(
        err.lines()
            .any(|l| l.contains("light[1].shadow_link_exclude") && l.contains("'fill'")),
        "{err}"
    );
}

/// `beauty.<group>` layers (R, G, B and the beauty's A) plus `emission`
/// equal the beauty per pixel (black background: nothing else adds).
fn group_beauty_and_emission_sum_to_the_beauty() {
    let dir = tempfile::tempdir().unwrap();
    let glow = "[[volume]]\nkind = \"homogeneous\"\nname = \"glow\"\nmin = [-0.5, 1.2, -0.5]\n\
                max = [0.5, 1.8, 0.5]\nsigma_a = [0.3, 0.3, 0.3]\nsigma_s = [0.5, 0.5, 0.5]\n\
                le = [2.0, 1.0, 0.5]\n";
    for integrator in ["single", "volpath"] {
        let toml = format!("{}{glow}", two_volumes(integrator, "", ""));
        let (img, _) = render(dir.path(), integrator, &toml);
        let groups: Vec<&str> = if integrator == "volpath" {
            vec!["key", "fill", "other"]
        } else {
            vec!["key", "fill"]
        };
        for c in ["R", "G", "B"] {
            let beauty = ch(&img, c);
            let emission = ch(&img, &format!("emission.{c}"));
            let layers: Vec<&[f32]> = groups
                .iter()
                .map(|g| ch(&img, &format!("beauty.{g}.{c}")))
                .collect();
            for (i, b) in beauty.iter().enumerate() {
                let sum = layers.iter().fold(emission[i], |s, l| s + l[i]);
                assert!(
                    (sum - b).abs() <= 16.0 * f32::EPSILON * b.abs(),
                    "{integrator} {c} pixel {i}: {sum} vs beauty {b}"
                );
            }
            assert!(layers.iter().all(|l| l.iter().any(|v| *v > 0.0)));
            assert!(emission.iter().any(|v| *v > 0.0));
        }
        for g in &groups {
            assert_eq!(ch(&img, &format!("beauty.{g}.A")), ch(&img, "A"));
        }
    }
}
