//! Profiling driver for Botev's kde2d (run under perf or valgrind): 10^5 points from the
//! bench's mixture, `kde2d` at `n` (first argument, default 1024) `reps` times (second, 3),
//! printing wall and on-CPU time (run with `RAYON_NUM_THREADS=1`).
#![allow(clippy::unwrap_used)]
use grovemap::Point2;
use grovemap::kde::{botev_limits, kde2d};
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt as _, SeedableRng as _};
use rand_distr::{Distribution as _, Normal};

fn main() {
    let mut args = std::env::args()
        .skip(1)
        .map(|a| a.parse::<usize>().unwrap());
    let n = args.next().unwrap_or(1024);
    let reps = args.next().unwrap_or(3);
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
    let pts: Vec<Point2> = (0..100_000)
        .map(|_| {
            let (cx, cy, sd) = blobs[rng.random_range(0..blobs.len())];
            let nrm = Normal::new(0.0, sd).unwrap();
            Point2::new(cx + nrm.sample(&mut rng), cy + nrm.sample(&mut rng))
        })
        .collect();
    let limits = botev_limits(&pts).unwrap();
    for _ in 0..reps {
        let (t0, c0) = (std::time::Instant::now(), cpu_ns());
        let r = kde2d(&pts, n, limits).unwrap();
        println!(
            "n = {n}: {:.2} ms wall, {:.2} ms on cpu, h = ({:.6}, {:.6}), t* = {:e}",
            t0.elapsed().as_secs_f64() * 1e3,
            (cpu_ns() - c0) as f64 * 1e-6,
            r.bandwidth().hx(),
            r.bandwidth().hy(),
            r.t_star()
        );
    }
}

/// This thread's time on a CPU, ns (Linux `/proc/thread-self/schedstat`; 0 elsewhere): on a
/// loaded machine it excludes the time spent waiting for a core.
fn cpu_ns() -> u64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse().ok())
        .unwrap_or(0)
}
