//! `grovemap soak`: resident memory while a long stream goes through a bounded store.

use std::time::Instant;

use anyhow::{Context as _, Result};
use grovemap::{Bandwidth, Kde, Observation, ObservationStore, Point2};
use indicatif::{ProgressBar, ProgressStyle};
use rand::{RngExt as _, SeedableRng as _};

use super::human_bytes;
use crate::cli::SoakArgs;

/// Resident set size of this process, bytes (Linux `/proc/self/statm`).
fn rss_bytes() -> Option<usize> {
    let s = std::fs::read_to_string("/proc/self/statm").ok()?;
    let pages: usize = s.split_whitespace().nth(1)?.parse().ok()?;
    Some(pages * 4096)
}

pub fn run(a: &SoakArgs) -> Result<()> {
    anyhow::ensure!(
        a.per_period > 0 && a.query_every > 0,
        "--per-period and --query-every must be positive"
    );
    let mut store = ObservationStore::builder()
        .quota(a.quota)
        .seed(a.seed)
        .build()
        .context("invalid store settings")?;
    let bw = Bandwidth::isotropic(0.3)?;
    let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(a.seed ^ 0x50a4);
    let bar = ProgressBar::new(a.observations).with_style(
        ProgressStyle::with_template(
            "{spinner} [{bar:30}] {human_pos}/{human_len} ({per_sec}, {eta}) {msg}",
        )
        .context("progress template")?
        .progress_chars("=> "),
    );
    let mut batch = Vec::with_capacity(a.per_period);
    let mut samples: Vec<(u64, usize)> = Vec::new();
    let sample_every = (a.observations / 200).max(a.per_period as u64);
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
    println!(
        "streamed {offered} observations in {secs:.1} s ({:.1} M/s), one query every {}; stored {}, p = {:.3e}, store memory {}",
        offered as f64 / secs / 1e6,
        a.query_every,
        store.len(),
        store.p(),
        human_bytes(store.memory_bytes())
    );
    // After the quota is reached (plus a tenth of the run to settle), RSS should be flat.
    let settled: Vec<(f64, f64)> = samples
        .iter()
        .filter(|(o, _)| *o >= (a.quota as u64 * 2).max(a.observations / 10))
        .map(|&(o, r)| (o as f64, r as f64))
        .collect();
    if settled.len() >= 3 {
        let n = settled.len() as f64;
        let mx = settled.iter().map(|p| p.0).sum::<f64>() / n;
        let my = settled.iter().map(|p| p.1).sum::<f64>() / n;
        let sxy: f64 = settled.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
        let sxx: f64 = settled.iter().map(|p| (p.0 - mx) * (p.0 - mx)).sum();
        let slope = if sxx > 0.0 { sxy / sxx } else { 0.0 };
        let (lo, hi) = settled.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), p| {
            (lo.min(p.1), hi.max(p.1))
        });
        println!(
            "resident memory after the quota: min {}, max {}, slope {:+.3} bytes per million observations ({} samples)",
            human_bytes(lo as usize),
            human_bytes(hi as usize),
            slope * 1e6,
            settled.len()
        );
    } else {
        println!("too few resident-memory samples after the quota to fit a slope");
    }
    println!("(query checksum {checksum:.6e})");
    Ok(())
}
