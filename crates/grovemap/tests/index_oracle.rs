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
    // A fixed seed: every run checks the same cases (proptest draws new ones by default).
    #![proptest_config(ProptestConfig {
        rng_seed: proptest::test_runner::RngSeed::Fixed(2020),
        ..ProptestConfig::with_cases(256)
    })]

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

/// Batch `b` of a stream spread evenly over 60 m x 50 m: 100 observations, 1 ms apart.
fn spread_batch(b: usize) -> Vec<Observation> {
    (0..100)
        .map(|i| {
            let k = (b * 100 + i) as f64;
            Observation::new(
                (k * 0.618_034).fract() * 60.0,
                (k * 0.414_214).fract() * 50.0,
                k * 1e-3,
            )
        })
        .collect()
}

/// Bytes per stored observation, index included, after a stream of `4 c` observations spread
/// over 60 m x 50 m (default 2 m cells, so `B` = 750 live cells) into a store of quota `c`.
fn bytes_per_observation_after_churn(c: usize) -> f64 {
    let mut s = ObservationStore::builder()
        .quota(c)
        .seed(2)
        .build()
        .unwrap();
    for b in 0..(4 * c / 100) {
        s.insert_batch(&spread_batch(b));
    }
    assert_eq!(s.len(), c);
    let per = s.memory_bytes() as f64 / s.len() as f64;
    eprintln!("memory per stored observation at C = {c}: {per:.2} B");
    per
}

/// Memory per stored observation at C = 10^4 (issue 8's memory goal), in the packed layout of
/// quotas up to 16,384 (`index/packed.rs`): `B / N` = 0.075.
///
/// The bound, from the structures: the record vector never grows past the quota, so a full
/// store's records take exactly 10 B each; per live cell an `i32` row and a `u16` end, per
/// column of cells an `i32` and a `u16` (30 columns here), each vector with at most a third of
/// its length spare (grown by an eighth, trimmed below three quarters): at most
/// `6 * 4/3 * (750 + 30)` = 6.2 KB, 0.63 B per observation; the batch scratch kept between
/// batches, at most 64 observations and 64 candidates (3 KB, 0.31 B). So at most 10.94 B.
#[test]
fn a_stored_observation_costs_at_most_eleven_bytes_at_c_10_4() {
    let per = bytes_per_observation_after_churn(10_000);
    assert!(
        (10.0..10.94).contains(&per),
        "{per} B per stored observation"
    );
}

/// The same above 16,384, in the bucket layout: C = 20,000, `B / N` = 0.0375.
///
/// The bound (`index/grid.rs`): a 10-byte record per observation, each bucket's spare capacity
/// at most a third of its length or one record, so records take at most `10 (4/3 + B / N)` =
/// 13.7 B; per cell a 32-byte bucket entry and a 4-byte Fenwick counter in vectors with the
/// same spare rule (`36 * 4/3` = 48 B), and the cell table's 4-byte slots, a power of two at
/// most twice the cells (the cells only grow here): 16 B per cell. 64 B per cell, 2.4 B per
/// observation; the scratch 0.15 B. So at most 16.3 B.
#[test]
fn a_stored_observation_costs_at_most_sixteen_bytes_at_c_2_10_4() {
    let per = bytes_per_observation_after_churn(20_000);
    assert!(
        (10.0..16.3).contains(&per),
        "{per} B per stored observation"
    );
}

/// A single large batch (here with an invalid observation, which goes through the scratch
/// buffer) leaves no batch-sized buffer behind: the store's memory is its records and index.
#[test]
fn a_large_batch_leaves_no_scratch_behind() {
    let mut s = ObservationStore::builder()
        .quota(1000)
        .seed(4)
        .build()
        .unwrap();
    let mut batch: Vec<_> = (0..100_000)
        .map(|i| Observation::new((i % 300) as f64 * 0.1, (i % 7) as f64, 0.0))
        .collect();
    batch[5] = Observation::new(f64::NAN, 0.0, 0.0);
    let r = s.insert_batch(&batch);
    assert_eq!((r.invalid, s.len()), (1, 1000));
    // 100,000 observations of 32 bytes passed through; 3.2 MB must not stay. 1000 records
    // in about 60 cells of 2 m: 10 KB, about 4 KB of index, a kept 2 KiB scratch buffer.
    assert!(s.memory_bytes() < 20_000, "{} bytes", s.memory_bytes());
}

/// Merging a large store into a small one keeps the small one within its quota throughout: a
/// store of quota 100 (the packed index, sized for its quota, with `u16` offsets) takes a
/// uniform share of an unbounded store of 70,000 observations, more than those offsets count.
#[test]
fn a_large_store_merges_into_a_small_one_within_its_quota() {
    let mut big = ObservationStore::builder().seed(1).build().unwrap();
    for b in 0..700 {
        big.insert_batch(&spread_batch(b));
    }
    let mut small = ObservationStore::builder()
        .quota(100)
        .seed(2)
        .build()
        .unwrap();
    small.insert_batch(&[
        Observation::new(1.0, 2.0, 0.0),
        Observation::new(3.0, 4.0, 0.0),
    ]);
    let report = small.merge_from(&big).unwrap();
    assert_eq!(small.len(), 100);
    assert_eq!(report.taken_other, 70_000);
    assert_eq!(report.evicted, 70_002 - 100);
    assert!(
        (small.p() - 100.0 / 70_002.0).abs() < 1e-15,
        "p {}",
        small.p()
    );
    assert!(
        small.memory_bytes() < 100 * 10 + 4096,
        "{} bytes",
        small.memory_bytes()
    );
    assert_eq!(small.iter().count(), 100);
    // Every stored observation is one of the union's (on the big store's lattice or ours).
    for o in small.iter() {
        assert!(o.position.x.abs() < 61.0 && o.position.y.abs() < 51.0);
    }
    // And it goes on working.
    small.insert_batch(&[Observation::new(5.0, 5.0, 2.0)]);
    assert_eq!(small.len(), 100);
}

/// The layout follows the quota and the policy, and the cells counted are the live ones.
#[test]
fn the_index_layout_follows_the_quota() {
    use grovemap::IndexLayout;
    let layout = |b: grovemap::StoreBuilder| {
        let mut s = b.seed(1).build().unwrap();
        s.insert_batch(&[
            Observation::new(0.5, 0.5, 0.0),
            Observation::new(0.7, 0.2, 0.0),
            Observation::new(10.5, 0.5, 0.0),
        ]);
        s.index_layout()
    };
    let b = ObservationStore::builder;
    assert_eq!(layout(b().quota(16_384)), (IndexLayout::Packed, 2));
    assert_eq!(layout(b().quota(16_385)), (IndexLayout::Buckets, 2));
    assert_eq!(layout(b().unbounded()), (IndexLayout::Buckets, 2));
    assert_eq!(
        layout(b().quota(100).half_life(60.0)),
        (IndexLayout::Buckets, 2)
    );
}
