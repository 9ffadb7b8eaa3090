//! One control step of the cautious behaviour (Algorithm 2 with the controllers of Fig. 4):
//! collision probability (a 5 x 5 lattice, 25 density queries; also the paper's 25 random
//! points and the closed form), path following on the eight and the repulsion from a 181-beam
//! scan (hits 0.5 to 8 m away; and all near the body, the turn room's worst case), at C = 10^4
//! stored observations from a mixture over 60 m x 50 m with h = 0.3 m, on one core. Goal:
//! under 100 us per step.
//!
//! `cargo bench -p grovemap --bench nav`.

#[path = "common.rs"]
mod common;

use divan::Bencher;
use grovemap::nav::{CautiousController, CollisionEstimator, LaserHits, NavConfig, Path, Twist};
use grovemap::{Bandwidth, Kde, ObservationStore, Point2, Pose2};
use rand::{RngExt as _, SeedableRng as _};

fn main() {
    divan::main();
}

fn store() -> ObservationStore {
    let mut s = ObservationStore::builder()
        .quota(10_000)
        .seed(3)
        .build()
        .unwrap_or_else(|e| panic!("{e}"));
    for b in common::mixture_stream(200_000, 1).chunks(1000) {
        s.insert_batch(b);
    }
    s
}

/// The eight across the 60 m x 50 m field.
fn eight() -> Path {
    Path::closed(
        (0..400)
            .map(|i| {
                let t = std::f64::consts::TAU * f64::from(i) / 400.0;
                Point2::new(30.0 + 25.0 * t.sin(), 25.0 + 40.0 * t.sin() * t.cos())
            })
            .collect(),
    )
    .unwrap_or_else(|e| panic!("{e}"))
}

/// 1000 poses along the eight, each with a 181-beam scan of robot-frame hits at ranges drawn
/// uniformly from `ranges_m`.
fn poses_and_scans(ranges_m: std::ops::Range<f64>) -> Vec<(Pose2, Vec<Point2>)> {
    let mut rng = common::Rng::seed_from_u64(5);
    (0..1000)
        .map(|i| {
            let t = std::f64::consts::TAU * f64::from(i) / 1000.0;
            let (x, y) = (30.0 + 25.0 * t.sin(), 25.0 + 40.0 * t.sin() * t.cos());
            let (dx, dy) = (25.0 * t.cos(), 40.0 * (2.0 * t).cos());
            let pose = Pose2::new(x, y, dy.atan2(dx));
            let scan = (0..181)
                .map(|b| {
                    let bearing = (f64::from(b) - 90.0).to_radians();
                    let r = rng.random_range(ranges_m.clone());
                    Point2::new(r * bearing.cos(), r * bearing.sin())
                })
                .collect();
            (pose, scan)
        })
        .collect()
}

fn bench_step(
    bencher: Bencher<'_, '_>,
    estimator: CollisionEstimator,
    ranges_m: std::ops::Range<f64>,
) {
    let store = store();
    let kde = Kde::new(
        &store,
        Bandwidth::isotropic(0.3).unwrap_or_else(|e| panic!("{e}")),
    );
    let path = eight();
    let cases = poses_and_scans(ranges_m);
    let cfg = NavConfig {
        estimator,
        ..NavConfig::default()
    };
    let mut ctl = CautiousController::new(cfg).unwrap_or_else(|e| panic!("{e}"));
    let mut rng = grovemap::Xoshiro256PlusPlus::seed_from_u64(7);
    let mut k = 0usize;
    bencher.bench_local(|| {
        let (pose, scan) = &cases[k % cases.len()];
        k += 1;
        ctl.step(
            pose,
            Twist::new(0.7, 0.0),
            &path,
            LaserHits::Robot(scan),
            &kde,
            &mut rng,
        )
        .unwrap_or_else(|e| panic!("{e}"))
    });
}

/// The default: a 5 x 5 lattice.
#[divan::bench(sample_count = 200, sample_size = 20)]
fn step_lattice_5x5(bencher: Bencher<'_, '_>) {
    bench_step(
        bencher,
        CollisionEstimator::Lattice { nx: 5, ny: 5 },
        0.5..8.0,
    );
}

/// The paper's: 25 uniform random points.
#[divan::bench(sample_count = 200, sample_size = 20)]
fn step_random_25(bencher: Bencher<'_, '_>) {
    bench_step(
        bencher,
        CollisionEstimator::Random { samples: 25 },
        0.5..8.0,
    );
}

/// The closed form (rotated rectangle, isotropic bandwidth).
#[divan::bench(sample_count = 200, sample_size = 20)]
fn step_exact(bencher: Bencher<'_, '_>) {
    bench_step(bencher, CollisionEstimator::Exact, 0.5..8.0);
}

/// The lattice with every hit near the body (0.3 to 0.9 m from the wheel axis, a robot in a
/// crowd or squeezing past a wall): the worst case of the turn room, which traces each near
/// hit's turn until it comes round to the body again.
#[divan::bench(sample_count = 200, sample_size = 20)]
fn step_lattice_5x5_near_hits(bencher: Bencher<'_, '_>) {
    bench_step(
        bencher,
        CollisionEstimator::Lattice { nx: 5, ny: 5 },
        0.3..0.9,
    );
}
