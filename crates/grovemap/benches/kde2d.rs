//! Benchmarks of Botev's kde2d (binning, DCT, bandwidth selection and density) on 10^5 points
//! at 256^2, 512^2 and 1024^2, and of the fixed-bandwidth grid estimate on the same points.
//!
//! Run with `cargo bench -p grovemap --bench kde2d`. The points match
//! `tools/reference/bench_kde2d.py` in distribution (not bit for bit): a mixture of 60 blobs
//! over 60 m x 50 m.
//!
//! Measured once on the 2-core development VM (December 2026, x86-64 baseline SSE2 build),
//! median of 10: 256^2 8 ms, 512^2 18-26 ms, 1024^2 60-63 ms; `kde-diffusion` 1.0.5 on the
//! same machine: 21, 51-58 and 180-186 ms (216 ms with `OPENBLAS_NUM_THREADS=1`), so about
//! 3x at 1024^2, not the 10x once hoped for: the reference is already two DCTs and BLAS
//! matrix-vector products, and the flop count of the exact plug-in chain is the same here.

use std::sync::LazyLock;

use grovemap::kde::{GridKde, GridSpec, botev_limits, kde2d};
use grovemap::{Bandwidth, Point2};
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt as _, SeedableRng as _};
use rand_distr::{Distribution as _, Normal};

fn main() {
    divan::main();
}

/// 10^5 points from 60 Gaussian blobs (sd 0.3-1.0 m) over 60 m x 50 m.
static POINTS: LazyLock<Vec<Point2>> = LazyLock::new(|| {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(2026);
    let blobs: Vec<(f64, f64, f64)> = (0..60)
        .map(|_| {
            (
                rng.random_range(0.0..60.0),
                rng.random_range(0.0..50.0),
                rng.random_range(0.3..1.0),
            )
        })
        .collect();
    (0..100_000)
        .map(|_| {
            let (cx, cy, sd) = blobs[rng.random_range(0..blobs.len())];
            let nrm = Normal::new(0.0, sd).unwrap_or_else(|_| unreachable!());
            Point2::new(cx + nrm.sample(&mut rng), cy + nrm.sample(&mut rng))
        })
        .collect()
});

#[divan::bench(args = [256, 512, 1024], sample_count = 10, sample_size = 1)]
fn kde2d_select_and_density(bencher: divan::Bencher<'_, '_>, n: usize) {
    let pts = &*POINTS;
    let limits = botev_limits(pts).unwrap_or_else(|e| panic!("{e}"));
    bencher.bench(|| kde2d(divan::black_box(pts), n, limits).map(|r| r.bandwidth()));
}

#[divan::bench(args = [0.2, 0.1], sample_count = 10, sample_size = 1)]
fn grid_kde_h03(bencher: divan::Bencher<'_, '_>, resolution_m: f64) {
    let pts = &*POINTS;
    let spec = GridSpec::fit(pts, resolution_m, 1.0).unwrap_or_else(|e| panic!("{e}"));
    let est = GridKde::new(Bandwidth::isotropic(0.3).unwrap_or_else(|e| panic!("{e}")));
    bencher.bench(|| est.evaluate(divan::black_box(pts), &spec).map(|g| g.max()));
}
