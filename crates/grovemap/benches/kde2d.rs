//! Benchmarks of Botev's kde2d (binning, DCT, bandwidth selection and density) on 10^5 points
//! at 256^2, 512^2 and 1024^2, and of the fixed-bandwidth grid estimate on the same points.
//!
//! Run with `cargo bench -p grovemap --bench kde2d`. The points match
//! `tools/reference/bench_kde2d.py` in distribution (not bit for bit): a mixture of 60 blobs
//! over 60 m x 50 m.
//!
//! Measured on the 2-core development VM (x86-64 baseline build; the DCT and the chain kernel
//! pick AVX2/FMA at run time), December 2026, while about eight builds shared the machine, so
//! only same-run ratios mean anything. One thread each (`RAYON_NUM_THREADS=1`,
//! `OPENBLAS_NUM_THREADS=1`), best / median of 10 (Rust) and of 5 (`kde-diffusion` 1.0.5 via
//! `tools/reference/bench_kde2d.py`), two rounds back to back:
//!
//! | n | before (rustdct, SSE2 chain) | after (this version) | kde-diffusion | ratio, after (best) |
//! | ---: | ---: | ---: | ---: | ---: |
//! | 256 | 5.6 / 6.0 ms, 17 / 22 ms | 4.4 / 4.8 ms, 11 / 17 ms | 70 / 75 ms, 90 / 115 ms | 16x, 8x |
//! | 512 | 20 / 20 ms, 69 / 79 ms | 13 / 19 ms, 39 / 52 ms | 194 / 205 ms, 182 / 219 ms | 15x, 4.7x |
//! | 1024 | 233 / 386 ms, 169 / 446 ms | 105 / 199 ms, 190 / 218 ms | 851 / 899 ms, 821 / 875 ms | 8.1x, 4.3x |
//!
//! The `kde2d_profile` example's on-CPU time
//! (no rayon, 1024^2) went from 87-122 ms to 44-62 ms in the same runs. At 1024^2 the 10x goal
//! is not reliably met: the plug-in chain's 18 bilinear forms per root iterate over the `n^2`
//! squared coefficients (7 full-size iterates on this data) are still about 35 % of the time,
//! the column pass of the DCT about 15 %.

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
    bencher.bench(|| kde2d(divan::black_box(pts), n, limits));
}

#[divan::bench(args = [0.2, 0.1], sample_count = 10, sample_size = 1)]
fn grid_kde_h03(bencher: divan::Bencher<'_, '_>, resolution_m: f64) {
    let pts = &*POINTS;
    let spec = GridSpec::fit(pts, resolution_m, 1.0).unwrap_or_else(|e| panic!("{e}"));
    let est = GridKde::new(Bandwidth::isotropic(0.3).unwrap_or_else(|e| panic!("{e}")));
    bencher.bench(|| est.evaluate(divan::black_box(pts), &spec).map(|g| g.max()));
}
