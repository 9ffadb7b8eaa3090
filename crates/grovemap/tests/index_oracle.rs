//! The spatial index against a brute-force oracle, while the subsampler churns the store.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a panic is a test failure report

use grovemap::{Observation, ObservationStore, Point2, Rect};
use proptest::prelude::*;

fn churned_store(points: &[(f64, f64)], quota: usize, cell_m: f64, seed: u64) -> ObservationStore {
    let mut s = ObservationStore::builder()
        .quota(quota)
        .cell_size(cell_m)
        .seed(seed)
        .build()
        .unwrap();
    for (k, chunk) in points.chunks(7).enumerate() {
        let batch: Vec<_> = chunk
            .iter()
            .map(|&(x, y)| Observation::new(x, y, k as f64))
            .collect();
        s.insert_batch(&batch);
    }
    s
}

fn sorted(mut v: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    v.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    v
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn window_queries_match_brute_force(
        points in prop::collection::vec((-80.0f64..80.0, -40.0f64..60.0), 1..600),
        quota in 1usize..300,
        cell_m in 0.05f64..10.0,
        seed in any::<u64>(),
        queries in prop::collection::vec((-90.0f64..90.0, -50.0f64..70.0, 0.0f64..25.0, 0.0f64..25.0), 1..8),
    ) {
        let s = churned_store(&points, quota, cell_m, seed);
        prop_assert_eq!(s.len(), points.len().min(quota));
        let all: Vec<Observation> = s.iter().collect();
        prop_assert_eq!(all.len(), s.len());
        for &(cx, cy, w, h) in &queries {
            let rect = Rect::around(Point2::new(cx, cy), w, h).unwrap();
            let mut got = Vec::new();
            s.for_each_in_rect(&rect, |o| got.push((o.position.x, o.position.y)));
            let want: Vec<_> = all
                .iter()
                .filter(|o| rect.contains(o.position))
                .map(|o| (o.position.x, o.position.y))
                .collect();
            prop_assert_eq!(sorted(got), sorted(want));

            let c = Point2::new(cx, cy);
            let got: Vec<_> = s.within_radius(c, w).iter().map(|o| (o.position.x, o.position.y)).collect();
            let want: Vec<_> = all
                .iter()
                .filter(|o| (o.position - c).norm() <= w)
                .map(|o| (o.position.x, o.position.y))
                .collect();
            prop_assert_eq!(sorted(got), sorted(want));
        }
    }
}

#[test]
fn stored_positions_keep_sub_millimetre_precision_kilometres_from_the_origin() {
    let mut s = ObservationStore::builder()
        .origin(Point2::new(0.0, 0.0))
        .build()
        .unwrap();
    let p = Point2::new(3_999.123_456, -2_500.987_654);
    s.insert(Observation::new(p.x, p.y, 0.0)).unwrap();
    let q = s.iter().next().unwrap().position;
    assert!((q - p).norm() < 5e-4, "{q} vs {p}");
}

#[test]
fn memory_follows_the_stored_points_not_the_area_covered() {
    // A robot that drives 10 km in a straight line with a quota of 1000: the index must not
    // keep cells for the places it has left behind.
    let mut s = ObservationStore::builder()
        .quota(1000)
        .seed(5)
        .build()
        .unwrap();
    let mut peak = 0;
    for k in 0..10_000 {
        let x = k as f64; // 1 m per period, 10 observations per period
        let batch: Vec<_> = (0..10)
            .map(|i| Observation::new(x + 0.1 * i as f64, 0.0, k as f64))
            .collect();
        s.insert_batch(&batch);
        if k > 2000 {
            peak = peak.max(s.memory_bytes());
        }
    }
    assert_eq!(s.len(), 1000);
    let per_obs = peak as f64 / 1000.0;
    assert!(
        per_obs < 200.0,
        "{per_obs} bytes per observation at the peak"
    );
}
