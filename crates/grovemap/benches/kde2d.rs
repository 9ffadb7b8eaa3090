//! Benchmarks of Botev's kde2d (binning, DCT, bandwidth selection and density) on 10^5 points
//! at 256^2, 512^2 and 1024^2, and of the fixed-bandwidth grid estimate on the same points.
//!
//! Run with `cargo bench -p grovemap --bench kde2d`. The points match
//! `tools/reference/bench_kde2d.py` in distribution (not bit for bit): a mixture of 60 blobs
//! over 60 m x 50 m.
//!
//! Measured on the 2-core development VM (x86-64 baseline build; the DCT and the chain kernel
//! pick AVX2/FMA at run time), one thread each (`RAYON_NUM_THREADS=1`, `OPENBLAS_NUM_THREADS=1`),
//! best / median of 10 (Rust) and of 7 (`kde-diffusion` 1.0.5 via
//! `tools/reference/bench_kde2d.py 7`), back to back, 2026-12-15 22:07 UTC, load average 2.0:
//!
//! | n | grovemap | kde-diffusion | ratio, best / median |
//! | ---: | ---: | ---: | ---: |
//! | 256 | 2.35 / 2.45 ms | 18.9 / 20.1 ms | 8.0x / 8.2x |
//! | 512 | 6.40 / 6.57 ms | 50.7 / 55.2 ms | 7.9x / 8.4x |
//! | 1024 | 22.0 / 22.2 ms | 202.5 / 210.6 ms | 9.2x / 9.5x |
//!
//! (a second round: 8.9x / 8.8x at 1024^2). The first version of this estimator took about
//! 60 ms at 1024^2 on the same machine. Where the 22 ms go at 1024^2 (instrumented run): 1.6 ms
//! binning (with the huge-page buffer's first touch), 3.8 ms forward DCT, 11.2 ms root search
//! (6 of its 8 evaluations sweep the whole grid, 4 sweeps each; the sweep kernel runs within
//! about 1.3x of the FMA throughput floor), 5.6 ms filter and inverse DCT. The 10x goal at
//! 1024^2 is not met on one core.
//!
//! 2026-12-22, the same code, on a day when the machine ran slower and its speed changed from
//! minute to minute (256^2 between 2.4 and 5.8 ms): 1024^2 23.4 / 28.7 ms best / median
//! against `kde-diffusion`'s 156.1 / 167.4 ms, 6.7x / 5.8x (03:20 UTC); 143.2 / 151.2 ms
//! against 23.4 / 33.5 at 02:35 UTC. grovemap's 1024^2 estimate suffers more than the
//! reference from a busy neighbour: it streams the 8 MiB spectrum 24 times (six full Brent
//! evaluations of four sweeps each, at 0.25 to 0.41 ms a sweep when the machine is quiet), and
//! its column DCT passes wait on the cache (perf: 29 % of the time in our DCT passes, 14-17 %
//! in rustfft's kernels, 32 % in the chain's sums). Tried and dropped this session, each
//! measured no faster: AVX2 versions of the DCT's pack and twiddle loops (2.5 % fewer
//! instructions, same time), 64-column blocks in the column pass, touching rows ahead of the
//! column pass, a histogram counted band by band after a counting sort (binning 1.9 -> 2.2 ms),
//! the chain's exponentials compiled for AVX2. At `t* = 2.9e-6` no frequency can be cut (the
//! order-5 weight at k = 1023 is 2.5e-7 of its peak), and every sweep is needed to reproduce
//! the reference's Brent iterates (`xtol = 2e-12` is 7e-7 of `t*`).
//!
//! Later on 2026-12-22, with the chain's series in time (`kde/psi_expansion.rs`: 24 of the 32
//! sweeps answered by one projection of the spectrum), 1024^2: 16.7 / 17.0 ms against
//! 153.3 / 154.7 ms, 9.2x / 9.1x. After the VM was restarted on an AMD EPYC host (09:14 UTC,
//! load average 1.3), both sides slower: 256^2 6.46 / 7.13 ms against 48.3 / 58.7 ms
//! (7.5x / 8.2x), 512^2 12.1 / 13.1 against 91.6 / 97.7 ms (7.5x), 1024^2 37.4 / 37.9 against
//! 404.7 / 417.9 ms (10.8x / 11.0x). Where the time goes there (perf, one core): the four DCT
//! passes and rustfft about 63 %, the series' projection and the sweeps' kernels about 15 %,
//! binning and the rest about 12 %.
//!
//! 2026-12-24, on another host (kernel 7.3): the profiling driver at 1024^2 is bimodal within
//! one process (24 ms at best, 36 ms median over 300 runs; 20 ms on its first runs), and the
//! peer harness gave 6.1-7.0x at 1024^2 (35.8 against 217.5 ms). perf there: `rows_part` 15 %
//! (its hottest instructions are the first touches of the array: the zero-pair test of the
//! forward pass and the filter of the inverse), the column pass with its gather and scatter
//! 22 %, rustfft 21 %, the chain's kernels and projection 14 %, binning 10 %. A vertical
//! radix-2 Stockham FFT over blocks of eight column pairs (no gather into contiguous spectra)
//! took 2.1 ms for 64 blocks of 1024 rows where rustfft took 1.35 ms for the same 512
//! transforms, so it was dropped.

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
