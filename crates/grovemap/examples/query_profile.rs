//! Profiling driver for point queries (run under valgrind): C = 10^4, h = 0.3 m; with
//! `SNAPSHOT` set, through a `KdeSnapshot`; with `TIME` set, prints the best wall-clock time per
//! query over 50 passes instead; with `SNAPSHOT` and `MANY`, the best of 5 batches through
//! `KdeSnapshot::density_many`. `STORED` sets the quota (default 10^4).
#![allow(clippy::unwrap_used)]
#[path = "../benches/common.rs"]
mod common;
use grovemap::{Bandwidth, Kde, ObservationStore, Point2};
use rand::{RngExt as _, SeedableRng as _};
fn main() {
    // STORED: the quota (default 10^4; the stream is twice as long, at least 2 x 10^5).
    let stored: usize = std::env::var("STORED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(10_000);
    let obs = common::mixture_stream((2 * stored).max(200_000), 1);
    let cell: f64 = std::env::var("CELL")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(2.0);
    let mut s = ObservationStore::builder()
        .quota(stored)
        .cell_size(cell)
        .seed(3)
        .build()
        .unwrap();
    for b in obs.chunks(1000) {
        s.insert_batch(b);
    }
    let kde = Kde::new(&s, Bandwidth::isotropic(0.3).unwrap());
    let mut rng = common::Rng::seed_from_u64(11);
    let q: Vec<Point2> = (0..20_000)
        .map(|_| Point2::new(rng.random_range(0.0..60.0), rng.random_range(0.0..50.0)))
        .collect();
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(20_000);
    let snap = std::env::var("SNAPSHOT")
        .is_ok()
        .then(|| grovemap::kde::KdeSnapshot::new(kde));
    if let (Some(s), true) = (&snap, std::env::var("MANY").is_ok()) {
        // Best of 5 batches through KdeSnapshot::density_many (one thread).
        let mut best = f64::INFINITY;
        let mut acc = 0.0;
        for _ in 0..5 {
            let t = std::time::Instant::now();
            acc += s.density_many(&q).unwrap().iter().sum::<f64>();
            best = best.min(t.elapsed().as_secs_f64() * 1e9 / q.len() as f64);
        }
        println!(
            "{best:.1} ns/query in a batch, {:.3} M queries/s ({acc})",
            1e3 / best
        );
        return;
    }
    if std::env::var("TIME").is_ok() {
        // Best of 50 passes over the queries, ns per query (wall clock; for quick comparisons).
        let mut best = f64::INFINITY;
        let mut acc = 0.0;
        for _ in 0..50 {
            let t = std::time::Instant::now();
            for &p in &q {
                acc += match &snap {
                    Some(s) => s.density(p).unwrap(),
                    None => kde.density(p).unwrap(),
                };
            }
            best = best.min(t.elapsed().as_secs_f64() * 1e9 / q.len() as f64);
        }
        println!("{best:.1} ns/query, {:.3} M queries/s ({acc})", 1e3 / best);
        return;
    }
    let mut acc = 0.0;
    for _ in 0..(n / q.len()) {
        for &p in &q {
            acc += match &snap {
                Some(s) => s.density(p).unwrap(),
                None => kde.density(p).unwrap(),
            };
        }
    }
    println!("{acc}");
}
