//! Point queries: densities per second at C = 10^4 stored observations, h = 0.3 m, uniformly
//! random query points over the mapped 60 m x 50 m, at the default accuracy (truncation error
//! below 1e-9 of the kernel peak). Also the area probability, the parallel batch, the fast
//! `exp(-z)` against `f64::exp`, and the same queries through a `KdeSnapshot` (and its build).
//!
//! One run on the shared 2-core VM (2026-12-15 21:47 UTC, load average 2.2; 10 samples of 10^5
//! queries): `density_snapshot_one_core` 20.15 ms median at C = 10^4 (4.96 M queries/s; fastest
//! 4.98 M; 5.02 M median in a run at load 3.4), 1.05 s at C = 10^6 (95 K/s); `density_one_core`
//! 34.19 ms (2.92 M/s), 1.57 s at C = 10^6 (64 K/s); `density_many_all_cores` (snapshot build,
//! block sort and both cores) 11.78 ms (8.5 M/s). Building the snapshot at C = 10^4: 83.3 us
//! median. `batch_direct` against `batch_snapshot` (median of 30 samples, us): 512 queries
//! 142.1 / 167.0, 1024 327.4 / 258.5, 2048 670.1 / 452.6: break-even near 650 queries, hence
//! `SNAPSHOT_MIN_QUERIES` = 640. callgrind (`query_profile` example): 1562 instructions per
//! query through the snapshot (3186 before the AVX2 kernel and the row and column layout),
//! 3150 through `Kde::density` (3616 before its vector `exp` pass).
//!
//! `cargo bench -p grovemap --bench query`.

#[path = "common.rs"]
mod common;

use divan::Bencher;
use divan::counter::ItemsCount;
use grovemap::{Bandwidth, Kde, ObservationStore, Point2, Rect};
use rand::{RngExt as _, SeedableRng as _};

const QUERIES: usize = 100_000;

fn main() {
    divan::main();
}

fn store(c: usize) -> &'static ObservationStore {
    use std::sync::OnceLock;
    static S: OnceLock<Vec<(usize, ObservationStore)>> = OnceLock::new();
    let all = S.get_or_init(|| {
        let obs = common::mixture_stream(2_000_000, 1);
        [1_000, 10_000, 1_000_000]
            .into_iter()
            .map(|c| {
                let mut s = ObservationStore::builder()
                    .quota(c)
                    .seed(3)
                    .build()
                    .unwrap_or_else(|e| panic!("{e}"));
                for b in obs.chunks(1000) {
                    s.insert_batch(b);
                }
                (c, s)
            })
            .collect()
    });
    all.iter()
        .find(|(k, _)| *k == c)
        .map(|(_, s)| s)
        .unwrap_or_else(|| unreachable!())
}

fn queries() -> Vec<Point2> {
    let mut rng = common::Rng::seed_from_u64(11);
    (0..QUERIES)
        .map(|_| Point2::new(rng.random_range(0.0..60.0), rng.random_range(0.0..50.0)))
        .collect()
}

fn bw() -> Bandwidth {
    Bandwidth::isotropic(0.3).unwrap_or_else(|e| panic!("{e}"))
}

#[divan::bench(args = [1_000, 10_000, 1_000_000], sample_count = 10, sample_size = 1)]
fn density_one_core(bencher: Bencher<'_, '_>, c: usize) {
    let kde = Kde::new(store(c), bw());
    let q = queries();
    bencher.counter(ItemsCount::new(q.len())).bench_local(|| {
        let mut acc = 0.0;
        for &p in &q {
            acc += kde.density(p).unwrap_or(0.0);
        }
        acc
    });
}

#[divan::bench(args = [10_000, 1_000_000], sample_count = 10, sample_size = 1)]
fn density_snapshot_one_core(bencher: Bencher<'_, '_>, c: usize) {
    let snap = grovemap::kde::KdeSnapshot::new(Kde::new(store(c), bw()));
    let q = queries();
    bencher.counter(ItemsCount::new(q.len())).bench_local(|| {
        let mut acc = 0.0;
        for &p in &q {
            acc += snap.density(p).unwrap_or(0.0);
        }
        acc
    });
}

#[divan::bench(args = [10_000], sample_count = 10, sample_size = 1)]
fn snapshot_build(bencher: Bencher<'_, '_>, c: usize) {
    let kde = Kde::new(store(c), bw());
    bencher.bench_local(|| grovemap::kde::KdeSnapshot::new(kde));
}

/// Batch sizes around the snapshot's break-even.
const BATCHES: [usize; 6] = [128, 256, 512, 1024, 2048, 4000];

/// A batch on one core as a loop of `Kde::density`.
#[divan::bench(args = BATCHES, sample_count = 30, sample_size = 20)]
fn batch_direct(bencher: Bencher<'_, '_>, n: usize) {
    let kde = Kde::new(store(10_000), bw());
    let q = &queries()[..n];
    bencher.counter(ItemsCount::new(n)).bench_local(|| {
        q.iter()
            .map(|&p| kde.density(p).unwrap_or(0.0))
            .sum::<f64>()
    });
}

/// The same batch through a snapshot built for it (what `Kde::density_many` does from
/// `SNAPSHOT_MIN_QUERIES` queries), on one core (below the parallel threshold).
#[divan::bench(args = BATCHES, sample_count = 30, sample_size = 20)]
fn batch_snapshot(bencher: Bencher<'_, '_>, n: usize) {
    let kde = Kde::new(store(10_000), bw());
    let q = &queries()[..n];
    bencher.counter(ItemsCount::new(n)).bench_local(|| {
        let snap = grovemap::kde::KdeSnapshot::new(kde);
        snap.density_many(q).map(|v| v.len())
    });
}

#[divan::bench(args = [10_000], sample_count = 10, sample_size = 1)]
fn density_many_all_cores(bencher: Bencher<'_, '_>, c: usize) {
    let kde = Kde::new(store(c), bw());
    let q = queries();
    bencher
        .counter(ItemsCount::new(q.len()))
        .bench_local(|| kde.density_many(&q).map(|v| v.len()));
}

#[divan::bench(args = [1_000, 10_000], sample_count = 10, sample_size = 1)]
fn area_probability_2x1_m(bencher: Bencher<'_, '_>, c: usize) {
    let kde = Kde::new(store(c), bw());
    let rects: Vec<Rect> = queries()
        .into_iter()
        .take(20_000)
        .filter_map(|p| Rect::around(p, 1.0, 0.5))
        .collect();
    bencher
        .counter(ItemsCount::new(rects.len()))
        .bench_local(|| rects.iter().map(|r| kde.probability_in(r)).sum::<f64>());
}

const EXPS: usize = 100_000;

/// Sums `f` over `z` with four accumulators, as the kernel loop does.
fn sum4(z: &[f64], f: impl Fn(f64) -> f64) -> f64 {
    let z = divan::black_box(z);
    let mut acc = [0.0; 4];
    for ch in z.chunks_exact(4) {
        for l in 0..4 {
            acc[l] += f(ch[l]);
        }
    }
    acc.iter().sum()
}

#[divan::bench(sample_count = 20)]
fn exp_neg_fast(bencher: Bencher<'_, '_>) {
    let z: Vec<f64> = (0..EXPS).map(|i| (i % 4000) as f64 * 0.005).collect();
    bencher
        .counter(ItemsCount::new(EXPS))
        .bench_local(|| sum4(&z, grovemap::kde::exp_neg));
}

#[divan::bench(sample_count = 20)]
fn exp_neg_std(bencher: Bencher<'_, '_>) {
    let z: Vec<f64> = (0..EXPS).map(|i| (i % 4000) as f64 * 0.005).collect();
    bencher
        .counter(ItemsCount::new(EXPS))
        .bench_local(|| sum4(&z, |z| (-z).exp()));
}
