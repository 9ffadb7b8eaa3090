//! The grid ray caster against a brute-force oracle, on random circles and rays. The oracle
//! is the test's own (every circle, by projecting its centre on the ray), sharing no code with
//! the caster's `ray_circle`; the library's `cast_brute_force` is checked against it too.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use grovemap::{Point2, Vector2};
use grovemap_sim::{Circle, CircleGrid, Scenario, World};
use proptest::prelude::*;

/// The nearest entry into any circle along the unit ray `o + t d`, `0 <= t <= max`: the
/// centre's projection `t_c = (c - o) . d` and its distance `h` from the ray give the entry at
/// `t_c - sqrt(r^2 - h^2)`. A ray starting inside a circle does not see it; one pointing away
/// from a circle's centre misses it.
fn cast_brute_force(cs: &[Circle], o: Point2, d: Vector2, max: f64) -> Option<f64> {
    cs.iter()
        .filter_map(|c| {
            let v = c.center - o;
            let r2 = c.radius_m * c.radius_m;
            let tc = v.dot(&d);
            let h2 = v.norm_squared() - tc * tc;
            (v.norm_squared() >= r2 && tc >= 0.0 && h2 <= r2).then(|| tc - (r2 - h2).sqrt())
        })
        .fold(None, |best: Option<f64>, t| {
            Some(best.map_or(t, |b| b.min(t)))
        })
        .filter(|&t| t <= max)
}

fn circles() -> impl Strategy<Value = Vec<Circle>> {
    prop::collection::vec(
        (-20.0..40.0f64, -20.0..40.0f64, 0.01..2.5f64)
            .prop_map(|(x, y, r)| Circle::new(Point2::new(x, y), r)),
        0..120,
    )
}

proptest! {
    // A fixed seed: every run checks the same cases (proptest draws new ones by default).
    #![proptest_config(ProptestConfig {
        rng_seed: proptest::test_runner::RngSeed::Fixed(2021),
        ..ProptestConfig::with_cases(300)
    })]

    #[test]
    fn grid_matches_brute_force(
        cs in circles(),
        cell in 0.2..5.0f64,
        ox in -40.0..60.0f64,
        oy in -40.0..60.0f64,
        angles in prop::collection::vec(0.0..std::f64::consts::TAU, 1..40),
        max in 0.5..60.0f64,
    ) {
        let grid = CircleGrid::new(cs.clone(), cell).unwrap();
        let o = Point2::new(ox, oy);
        for a in angles {
            let d = Vector2::new(a.cos(), a.sin());
            let got = grid.cast(o, d, max);
            let want = cast_brute_force(&cs, o, d, max);
            let library = grovemap_sim::cast_brute_force(&cs, o, d, max);
            prop_assert_eq!(library.is_some(), want.is_some(), "library {:?} vs {:?}", library, want);
            if let (Some(l), Some(w)) = (library, want) {
                prop_assert!((l - w).abs() < 1e-9, "library {l} vs {w}");
            }
            match (got, want) {
                (Some(g), Some(w)) => prop_assert!((g - w).abs() < 1e-9, "{g} vs {w}"),
                (None, None) => {}
                // A tie at exactly the maximum range may fall either way.
                (g, w) => prop_assert!(
                    g.or(w).is_some_and(|t| (t - max).abs() < 1e-9),
                    "{g:?} vs {w:?}"
                ),
            }
        }
    }

    #[test]
    fn axis_aligned_rays_match(cs in circles(), cell in 0.2..5.0f64, ox in -30.0..50.0f64, oy in -30.0..50.0f64) {
        let grid = CircleGrid::new(cs.clone(), cell).unwrap();
        let o = Point2::new(ox, oy);
        for d in [Vector2::x(), -Vector2::x(), Vector2::y(), -Vector2::y()] {
            let got = grid.cast(o, d, 100.0);
            let want = cast_brute_force(&cs, o, d, 100.0);
            prop_assert_eq!(got.is_some(), want.is_some());
            if let (Some(g), Some(w)) = (got, want) {
                prop_assert!((g - w).abs() < 1e-9);
            }
        }
    }
}

#[test]
fn default_world_scans_match_brute_force() {
    let world = World::new(&Scenario::paper_weeds()).unwrap();
    let grid = world.static_grid();
    let cs = grid.circles();
    // Rays on which both casters hit a trunk: the comparison of distances must not be vacuous.
    let mut hits = 0;
    for k in 0..50 {
        let o = Point2::new(-4.0 + 1.3 * f64::from(k), 3.0 + 6.0 * f64::from(k % 8));
        for i in 0..361 {
            let a = f64::from(i).to_radians();
            let d = Vector2::new(a.cos(), a.sin());
            let got = grid.cast(o, d, 30.0);
            let want = cast_brute_force(cs, o, d, 30.0);
            assert_eq!(got.is_some(), want.is_some(), "origin {o:?} angle {a}");
            if let (Some(g), Some(w)) = (got, want) {
                assert!((g - w).abs() < 1e-9, "origin {o:?} angle {a}: {g} vs {w}");
                hits += 1;
            }
        }
    }
    // From origins in and around the paper's grove (0.15 m trunks), 30 m of ray meets a trunk
    // in 43 % of these directions; a tenth of the rays is a floor well below that and far
    // above zero.
    assert!(hits > 50 * 361 / 10, "only {hits} of {} rays hit", 50 * 361);
}
