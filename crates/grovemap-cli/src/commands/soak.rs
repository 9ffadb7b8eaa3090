//! `grovemap soak`: resident memory while a long stream goes through a bounded store.

use std::fmt::Write as _;
use std::io::Write as _;
use std::time::Instant;

use anyhow::{Context as _, Result};
use grovemap::{Bandwidth, Kde, Observation, ObservationStore, Point2};
use rand::{RngExt as _, SeedableRng as _};

use super::human_bytes;
use crate::cli::SoakArgs;
use crate::console::outln;

/// Resident set size of this process, bytes (Linux `/proc/self/statm`).
fn rss_bytes() -> Option<usize> {
    let s = std::fs::read_to_string("/proc/self/statm").ok()?;
    let pages: usize = s.split_whitespace().nth(1)?.parse().ok()?;
    Some(pages * 4096)
}

pub fn run(a: &SoakArgs) -> Result<()> {
    // Checked before the run, which may take minutes.
    if let Some(path) = &a.json {
        super::check_output_file("--json", path)?;
    }
    anyhow::ensure!(
        a.per_period > 0 && a.query_every > 0,
        "--per-period and --query-every must be positive"
    );
    anyhow::ensure!(a.observations > 0, "--observations must be at least 1");
    let mut store = ObservationStore::builder()
        .quota(a.quota)
        .seed(a.seed)
        .build()
        .context("invalid store settings")?;
    let bw = Bandwidth::isotropic(0.3)?;
    let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(a.seed ^ 0x50a4);
    let bar = super::progress_bar(
        a.observations,
        "{spinner} [{bar:30}] {human_pos}/{human_len} ({rate}, {eta}) {msg}",
    )?;
    let bar = crate::console::with_rate(bar);
    let mut batch = Vec::with_capacity(a.per_period);
    let mut samples: Vec<(u64, usize)> = Vec::new();
    anyhow::ensure!(a.samples >= 1, "--samples must be positive");
    let sample_every = (a.observations / a.samples).max(a.per_period as u64);
    let mut next_sample = 0u64;
    let mut offered = 0u64;
    let mut next_query = a.query_every;
    let mut checksum = 0.0;
    let started = Instant::now();
    while offered < a.observations {
        let n = (a.observations - offered).min(a.per_period as u64) as usize;
        let t = offered as f64 * 1e-4;
        batch.clear();
        batch.extend((0..n).map(|_| {
            // Hits concentrated along a few rows of a 60 m x 50 m block.
            let row = rng.random_range(0..8) as f64 * 6.0;
            Observation::new(
                row + rng.random_range(-0.5..0.5),
                rng.random_range(0.0..50.0),
                t,
            )
        }));
        store.insert_batch(&batch);
        offered += n as u64;
        while offered >= next_query {
            let kde = Kde::new(&store, bw);
            checksum += kde.density(Point2::new(
                rng.random_range(0.0..60.0),
                rng.random_range(0.0..50.0),
            ))?;
            next_query += a.query_every;
        }
        if offered >= next_sample {
            if let Some(r) = rss_bytes() {
                samples.push((offered, r));
                bar.set_message(format!("RSS {}", human_bytes(r)));
            }
            bar.set_position(offered);
            next_sample += sample_every;
        }
    }
    bar.finish_and_clear();
    let secs = started.elapsed().as_secs_f64();
    outln!(
        "streamed {offered} observations in {secs:.1} s; stored {}, p = {:.3e}, store memory {}",
        store.len(),
        store.p(),
        human_bytes(store.memory_bytes())
    );
    // Once the quota is reached the store holds C observations for good: RSS should be flat.
    // Least squares of RSS against observations offered over the samples taken after it.
    let after: Vec<(f64, f64)> = samples
        .iter()
        .filter(|(o, _)| *o >= a.quota as u64)
        .map(|&(o, r)| (o as f64, r as f64))
        .collect();
    let max_rss = samples.iter().map(|s| s.1).max().unwrap_or(0);
    let fit = (after.len() >= 3).then(|| least_squares_slope(&after));
    let (lo, hi) = after.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), p| {
        (lo.min(p.1), hi.max(p.1))
    });
    let queries = offered / a.query_every;
    outln!(
        "throughput: {:.2} M observations/s with {queries} point queries (one per {}); max RSS {} over the run",
        offered as f64 / secs / 1e6,
        a.query_every,
        human_bytes(max_rss)
    );
    match fit {
        Some(slope) => outln!(
            "resident memory after the quota: min {}, max {}, slope {:+.1} bytes per 10^8 observations ({} samples)",
            human_bytes(lo as usize),
            human_bytes(hi as usize),
            slope * 1e8,
            after.len()
        ),
        None => outln!("too few resident-memory samples after the quota to fit a slope"),
    }
    if let Some(path) = &a.json {
        let mut j = String::from("{\n");
        let _ = writeln!(j, "  \"observations\": {offered},");
        let _ = writeln!(j, "  \"quota\": {},", a.quota);
        let _ = writeln!(j, "  \"query_every\": {},", a.query_every);
        let _ = writeln!(j, "  \"queries\": {queries},");
        let _ = writeln!(j, "  \"per_period\": {},", a.per_period);
        let _ = writeln!(j, "  \"seconds\": {secs},");
        let _ = writeln!(j, "  \"observations_per_s\": {},", offered as f64 / secs);
        let _ = writeln!(j, "  \"stored\": {},", store.len());
        let _ = writeln!(j, "  \"store_memory_bytes\": {},", store.memory_bytes());
        let _ = writeln!(j, "  \"max_rss_bytes\": {max_rss},");
        let _ = writeln!(j, "  \"samples_after_quota\": {},", after.len());
        match fit {
            Some(slope) => {
                let _ = writeln!(j, "  \"rss_after_quota_min_bytes\": {lo},");
                let _ = writeln!(j, "  \"rss_after_quota_max_bytes\": {hi},");
                let _ = writeln!(
                    j,
                    "  \"slope_bytes_per_1e8_observations\": {},",
                    slope * 1e8
                );
            }
            None => j.push_str("  \"slope_bytes_per_1e8_observations\": null,\n"),
        }
        j.push_str("  \"samples\": [");
        for (k, (o, r)) in samples.iter().enumerate() {
            let _ = write!(j, "{}[{o}, {r}]", if k > 0 { ", " } else { "" });
        }
        j.push_str("]\n}\n");
        grovemap_io::write_atomic(path, |w| w.write_all(j.as_bytes()))?;
        outln!("wrote {}", path.display());
    }
    outln!("(query checksum {checksum:.6e})");
    Ok(())
}

/// The least-squares slope of `y` against `x` over `(x, y)` pairs (0 when `x` does not vary).
fn least_squares_slope(p: &[(f64, f64)]) -> f64 {
    let n = p.len() as f64;
    let mx = p.iter().map(|q| q.0).sum::<f64>() / n;
    let my = p.iter().map(|q| q.1).sum::<f64>() / n;
    let sxy: f64 = p.iter().map(|q| (q.0 - mx) * (q.1 - my)).sum();
    let sxx: f64 = p.iter().map(|q| (q.0 - mx) * (q.0 - mx)).sum();
    if sxx > 0.0 { sxy / sxx } else { 0.0 }
}

#[cfg(test)]
mod tests {
    #[test]
    fn slope_of_a_line() {
        let p: Vec<(f64, f64)> = (0..10).map(|i| (i as f64, 3.0 + 2.5 * i as f64)).collect();
        assert!((super::least_squares_slope(&p) - 2.5).abs() < 1e-12);
        assert_eq!(super::least_squares_slope(&[(1.0, 2.0), (1.0, 5.0)]), 0.0);
    }
}
