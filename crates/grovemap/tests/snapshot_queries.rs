//! The query snapshot (`KdeSnapshot`, and `Kde::density_many`, which builds one for long
//! batches) against `Kde::density` and brute force: the truncation bound, the same records
//! summed (agreement to rounding), window and cell borders, empty and one-point stores,
//! anisotropic bandwidths, and batches split over threads.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a panic is a test failure report

mod common;
use common::mixture;
use grovemap::kde::{KdeSnapshot, SNAPSHOT_MIN_QUERIES};
use grovemap::{Accuracy, Bandwidth, Kde, Observation, ObservationStore, Point2};
use rand::{RngExt as _, SeedableRng as _};

type Rng = rand::rngs::Xoshiro256PlusPlus;

fn store_of(obs: &[Observation]) -> ObservationStore {
    let mut s = ObservationStore::builder().build().unwrap();
    for chunk in obs.chunks(1000) {
        assert_eq!(s.insert_batch(chunk).invalid, 0);
    }
    s
}

/// Query points that probe the snapshot's layout: uniform over (and beyond) the points'
/// bounding box, on and next to the row and column borders as the snapshot places them (rows
/// of height `r hy` and columns of width `r hx / 8` from the lower-left corner of the
/// bounding box), on stored points, and at the window's edge around stored points.
fn probes(store: &ObservationStore, kde: &Kde<'_>, n: usize, seed: u64) -> Vec<Point2> {
    let mut rng = Rng::seed_from_u64(seed);
    let pts: Vec<Point2> = store.iter().map(|o| o.position).collect();
    let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for p in &pts {
        (x0, y0, x1, y1) = (x0.min(p.x), y0.min(p.y), x1.max(p.x), y1.max(p.y));
    }
    let (rx, ry) = kde.window_half_widths();
    let (col, row) = (rx / 8.0, ry);
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        let u = |rng: &mut Rng, a: f64, b: f64| rng.random_range(a - 2.0 * rx..b + 2.0 * rx + 1e-9);
        let q = match out.len() % 6 {
            0 => Point2::new(u(&mut rng, x0, x1), u(&mut rng, y0, y1)),
            1 => {
                // On a column border, at a random height; exactly or a hair to either side.
                let k = rng.random_range(0..((x1 - x0) / col) as usize + 2) as f64;
                let jitter = [0.0, 1e-9, -1e-9][rng.random_range(0..3)];
                Point2::new(x0 + k * col + jitter, u(&mut rng, y0, y1))
            }
            2 => {
                let k = rng.random_range(0..((y1 - y0) / row) as usize + 2) as f64;
                let jitter = [0.0, 1e-9, -1e-9][rng.random_range(0..3)];
                Point2::new(u(&mut rng, x0, x1), y0 + k * row + jitter)
            }
            3 => pts[rng.random_range(0..pts.len())],
            _ => {
                // A stored point just inside or just outside the window (Mahalanobis r).
                let p = pts[rng.random_range(0..pts.len())];
                let a = rng.random_range(0.0..std::f64::consts::TAU);
                let f = [1.0 - 1e-9, 1.0 + 1e-9, 1.0][rng.random_range(0..3)];
                Point2::new(p.x + f * rx * a.cos(), p.y + f * ry * a.sin())
            }
        };
        out.push(q);
    }
    out
}

/// Checks the snapshot, `Kde::density` and brute force at `queries`:
/// - each is within the truncation bound `eps phi_H(0)` of the exact sum (plus rounding);
/// - the snapshot and `Kde::density` sum the same records: they differ by at most rounding
///   (`1e-13` relative) and one record at the window's edge each way, whose kernel value is
///   at most `eps phi_H(0) / N` (a record missed or counted twice anywhere inside would
///   differ by up to `phi_H(0) / N`);
/// - `KdeSnapshot::density_many` equals `KdeSnapshot::density` bit for bit.
fn check(store: &ObservationStore, bw: Bandwidth, acc: Accuracy, queries: &[Point2]) {
    let kde = Kde::with_accuracy(store, bw, acc);
    let snap = KdeSnapshot::new(kde);
    let peak = bw.peak_density();
    let n = store.len().max(1) as f64;
    let bound = acc.eps() * peak * (1.0 + 1e-6) + 1e-12 * peak;
    let many = snap.density_many(queries).unwrap();
    for (q, &m) in queries.iter().zip(&many) {
        let s = snap.density(*q).unwrap();
        let d = kde.density(*q).unwrap();
        let exact = kde.density_exact(*q);
        assert_eq!(
            s.to_bits(),
            m.to_bits(),
            "{q:?}: density_many {m} vs density {s}"
        );
        assert!(
            (s - exact).abs() <= bound,
            "{q:?}: snapshot {s} vs exact {exact}"
        );
        assert!(
            (d - exact).abs() <= bound,
            "{q:?}: density {d} vs exact {exact}"
        );
        let edge = 2.0 * acc.eps() * peak / n;
        assert!(
            (s - d).abs() <= 1e-13 * d + edge,
            "{q:?}: snapshot {s} vs density {d} (differ by {:e})",
            s - d
        );
    }
}

#[test]
fn snapshot_matches_density_and_brute_force_across_bandwidths_and_borders() {
    let obs = mixture(5000, 11);
    let store = store_of(&obs);
    for (bw, acc) in [
        (Bandwidth::isotropic(0.3).unwrap(), Accuracy::default()),
        (Bandwidth::new(0.3, 0.12).unwrap(), Accuracy::default()),
        (Bandwidth::new(0.1, 0.6).unwrap(), Accuracy::default()),
        (
            Bandwidth::isotropic(0.5).unwrap(),
            Accuracy::relative_to_peak(1e-4).unwrap(),
        ),
        // Wider than most blobs: a window spanning many rows and columns.
        (Bandwidth::new(3.0, 1.5).unwrap(), Accuracy::default()),
    ] {
        let kde = Kde::with_accuracy(&store, bw, acc);
        let q = probes(&store, &kde, 1200, 5);
        check(&store, bw, acc, &q);
    }
}

#[test]
fn empty_single_point_and_degenerate_stores() {
    let bw = Bandwidth::new(0.3, 0.2).unwrap();
    let acc = Accuracy::default();
    // Empty: every density is 0, from the snapshot and from density_many's long batches.
    let empty = ObservationStore::builder().build().unwrap();
    let kde = Kde::new(&empty, bw);
    let snap = KdeSnapshot::new(kde);
    let q: Vec<Point2> = (0..SNAPSHOT_MIN_QUERIES + 5)
        .map(|i| Point2::new(i as f64 * 0.01, -(i as f64) * 0.02))
        .collect();
    assert!(snap.density_many(&q).unwrap().iter().all(|&v| v == 0.0));
    assert!(kde.density_many(&q).unwrap().iter().all(|&v| v == 0.0));
    assert_eq!(snap.density(Point2::new(0.0, 0.0)).unwrap(), 0.0);

    // One point: the snapshot is a 1 x 1 grid; the peak is the kernel's.
    let mut one = ObservationStore::builder().build().unwrap();
    one.insert(Observation::new(12.5, -3.25, 0.0)).unwrap();
    let kde = Kde::new(&one, bw);
    let snap = KdeSnapshot::new(kde);
    // At the stored position (the centre of its quantum, within 15 um of the input).
    let stored = one.iter().next().unwrap().position;
    let half_quantum = 0.5 * one.cell_size() / 65536.0;
    assert!((stored.x - 12.5).abs() <= half_quantum && (stored.y + 3.25).abs() <= half_quantum);
    let at = snap.density(stored).unwrap();
    assert!((at - bw.peak_density()).abs() <= 1e-12 * bw.peak_density());
    let q = probes(&one, &kde, 300, 6);
    check(&one, bw, acc, &q);

    // All points on one vertical line, and many copies of one point.
    let mut line = ObservationStore::builder().build().unwrap();
    for i in 0..400 {
        line.insert(Observation::new(4.0, i as f64 * 0.05, 0.0))
            .unwrap();
        line.insert(Observation::new(-7.0, 2.0, 0.0)).unwrap();
    }
    let kde = Kde::new(&line, bw);
    let q = probes(&line, &kde, 600, 7);
    check(&line, bw, acc, &q);
}

#[test]
fn density_many_goes_through_the_snapshot_for_long_batches_only() {
    let obs = mixture(3000, 12);
    let store = store_of(&obs);
    let bw = Bandwidth::new(0.3, 0.25).unwrap();
    let kde = Kde::new(&store, bw);
    let snap = KdeSnapshot::new(kde);
    let mut rng = Rng::seed_from_u64(13);
    let q: Vec<Point2> = (0..6000)
        .map(|_| Point2::new(rng.random_range(-2.0..62.0), rng.random_range(-2.0..52.0)))
        .collect();
    // Short: a loop of Kde::density, bit for bit.
    let short = &q[..SNAPSHOT_MIN_QUERIES - 1];
    let got = kde.density_many(short).unwrap();
    for (p, v) in short.iter().zip(&got) {
        assert_eq!(v.to_bits(), kde.density(*p).unwrap().to_bits());
    }
    // Long, on one thread and (6000 >= the parallel threshold) split over threads: the
    // snapshot's values, bit for bit.
    for len in [SNAPSHOT_MIN_QUERIES, q.len()] {
        let got = kde.density_many(&q[..len]).unwrap();
        let want = snap.density_many(&q[..len]).unwrap();
        assert_eq!(got, want, "batch of {len}");
    }
    // Bad input is still rejected before anything is computed.
    let mut bad = q.clone();
    bad[4000] = Point2::new(f64::NAN, 1.0);
    assert!(kde.density_many(&bad).is_err());
}

#[test]
fn a_grid_of_several_blocks_is_the_batch_over_all_its_centres_bit_for_bit() {
    // `density_grid` answers a grid a block of rows (about 2^18 cells) at a time from one
    // snapshot; a 700 x 400 grid is two blocks, the second short and not a whole number of
    // rows of the first. The values must be those of one batch over all the centres.
    use grovemap::kde::GridSpec;
    let store = store_of(&mixture(3000, 11));
    let kde = Kde::new(&store, Bandwidth::new(0.9, 0.6).unwrap());
    let spec = GridSpec::new(Point2::new(-2.0, -3.0), 0.1, 700, 400).unwrap();
    let centres: Vec<Point2> = (0..400)
        .flat_map(|j| (0..700).map(move |i| spec.cell_center(i, j)))
        .collect();
    let want = kde.density_many(&centres).unwrap();
    let got = kde.density_grid(&spec).unwrap();
    assert_eq!(got.values().len(), want.len());
    let differ = got
        .values()
        .iter()
        .zip(&want)
        .filter(|(a, b)| a.to_bits() != b.to_bits())
        .count();
    assert_eq!(differ, 0, "{differ} of {} cells differ", want.len());
    assert!(want.iter().any(|&v| v > 0.0));
}
