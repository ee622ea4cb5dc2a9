use super::*;
use crate::scene::LightSettings;

fn point(p: [f32; 3], i: f32) -> Light {
    Light::new(&LightSettings::Point {
        position: p,
        intensity: [i; 3],
        scale: 1.0,
    })
}

#[test]
fn two_points_split_by_power_over_squared_distance() {
    // Closed form: each point light is a leaf of zero extent, so its
    // importance is φ/d² and the root splits in that proportion.
    let lights = [point([0.0, 0.0, 0.0], 1.0), point([3.0, 0.0, 0.0], 4.0)];
    let t = LightBvh::new(&lights);
    let p = Vec3A::new(1.0, 1.0, 0.0);
    let (a, b) = (1.0 / 2.0, 4.0 / 5.0);
    let want = [a / (a + b), b / (a + b)];
    for (j, w) in want.iter().enumerate() {
        let got = t.pmf(j, p, Vec3A::ZERO);
        assert!((got - w).abs() < 1e-6, "{j}: {got} vs {w}");
    }
    // A distant light takes half; the tree the other half.
    let mut with_sun = lights.to_vec();
    with_sun.push(Light::new(&LightSettings::Distant {
        direction: Some([0.0, -1.0, 0.0]),
        from: None,
        to: None,
        l: [1.0; 3],
        scale: 1.0,
        angle: 0.0,
    }));
    let t = LightBvh::new(&with_sun);
    assert_eq!(t.pmf(2, p, Vec3A::ZERO), 0.5);
    assert!((t.pmf(0, p, Vec3A::ZERO) - 0.5 * want[0]).abs() < 1e-6);
    assert_eq!(t.sample(0.25, p, Vec3A::ZERO), Some((2, 0.5)));
}

#[test]
fn samples_follow_the_pmf_exactly() {
    let mut lights = Vec::new();
    for k in 0..23 {
        let x = k as f32;
        lights.push(point(
            [x.sin() * 4.0, (0.7 * x).cos() * 3.0, 0.3 * x],
            1.0 + x,
        ));
    }
    let t = LightBvh::new(&lights);
    assert_eq!(t.leaves(), 23);
    let p = Vec3A::new(0.5, -0.2, 1.0);
    let n = Vec3A::new(0.0, 0.6, 0.8);
    let m = 200_000;
    let mut counts = vec![0u32; lights.len()];
    for i in 0..m {
        let (j, pmf) = t.sample((i as f32 + 0.5) / m as f32, p, n).unwrap();
        // Bit for bit what `pmf` says, for MIS.
        assert_eq!(pmf, t.pmf(j, p, n), "{j}");
        counts[j] += 1;
    }
    let sum: f32 = (0..lights.len()).map(|j| t.pmf(j, p, n)).sum();
    assert!((sum - 1.0).abs() < 1e-5, "{sum}");
    for (j, c) in counts.iter().enumerate() {
        let want = t.pmf(j, p, n);
        assert!((*c as f32 / m as f32 - want).abs() < 2e-3, "{j}");
    }
}

#[test]
fn cone_union_holds_both() {
    let a = Cone {
        w: Vec3A::Z,
        cos: 0.9,
    };
    let b = Cone {
        w: Vec3A::new(1.0, 0.0, 0.2).normalize(),
        cos: 0.95,
    };
    let u = Cone::union(a, b);
    let angle = |c: Cone| c.cos.acos();
    for c in [a, b] {
        // The axis of c plus its spread lies inside u.
        let off = u.w.dot(c.w).clamp(-1.0, 1.0).acos();
        assert!(off + angle(c) <= angle(u) + 1e-5, "{c:?} in {u:?}");
    }
    assert_eq!(Cone::union(a, Cone::SPHERE).cos, -1.0);
}

#[test]
fn a_one_sided_rect_seen_from_behind_has_no_importance() {
    let rect = Light::new(&LightSettings::Rect(
        crate::scene::AreaSettings::with_radiance(1.0),
    ));
    let b = LightBounds::of(&rect).unwrap();
    // The rect at the origin emits along −Z.
    assert!(b.importance(Vec3A::new(0.0, 0.0, -2.0), Vec3A::ZERO) > 0.0);
    assert_eq!(b.importance(Vec3A::new(0.0, 0.0, 2.0), Vec3A::ZERO), 0.0);
}
