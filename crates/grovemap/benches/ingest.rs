//! Ingest: observations per second through Algorithm 1 plus the index, and the memory each
//! stored observation takes.
//!
//! `cargo bench -p grovemap --bench ingest`. Stream: 10^7 observations from a mixture of
//! Gaussians over 60 m x 50 m in periods of 1000. "steady" cases time only the part of the
//! stream after the quota is reached (most offered observations are rejected then); "fill"
//! cases time filling an empty store up to the quota.

#[path = "common.rs"]
mod common;

use divan::Bencher;
use divan::counter::ItemsCount;
use grovemap::{Observation, ObservationStore, Policy};

const STREAM: usize = 10_000_000;
const PERIOD: usize = 1000;

fn main() {
    memory_report();
    divan::main();
}

fn stream() -> &'static [Observation] {
    use std::sync::OnceLock;
    static S: OnceLock<Vec<Observation>> = OnceLock::new();
    S.get_or_init(|| common::mixture_stream(STREAM, 1))
}

fn store(c: usize, policy: Policy) -> ObservationStore {
    ObservationStore::builder()
        .quota(c)
        .policy(policy)
        .seed(3)
        .build()
        .unwrap_or_else(|e| panic!("{e}"))
}

fn feed(s: &mut ObservationStore, obs: &[Observation]) {
    for batch in obs.chunks(PERIOD) {
        divan::black_box(s.insert_batch(batch));
    }
}

/// Prints bytes per stored observation (records + index) after the whole stream.
fn memory_report() {
    let obs = stream();
    for c in [1_000, 10_000, 100_000, 1_000_000] {
        for policy in [Policy::default(), Policy::HalfLife { half_life_s: 60.0 }] {
            let mut s = store(c, policy);
            feed(&mut s, obs);
            println!(
                "memory: C = {c:>9}, {policy}: {} bytes for {} observations = {:.1} bytes/observation (p = {:.3e})",
                s.memory_bytes(),
                s.len(),
                s.memory_bytes() as f64 / s.len() as f64,
                s.p()
            );
        }
    }
}

/// Steady state: the store has seen the first `warm` observations; time the rest.
fn steady(bencher: Bencher<'_, '_>, c: usize, policy: Policy) {
    steady_for(bencher, c, policy, STREAM);
}

/// [`steady`] on the first `end` observations of the stream.
fn steady_for(bencher: Bencher<'_, '_>, c: usize, policy: Policy, end: usize) {
    let obs = stream();
    let warm = (2 * c).max(1_000_000);
    let mut base = store(c, policy);
    feed(&mut base, &obs[..warm]);
    let rest = &obs[warm..end];
    bencher
        .counter(ItemsCount::new(rest.len()))
        .with_inputs(|| base.clone())
        .bench_local_values(|mut s| {
            feed(&mut s, rest);
            s
        });
}

#[divan::bench(args = [1_000, 10_000, 1_000_000], sample_count = 5, sample_size = 1)]
fn steady_alpha_1(bencher: Bencher<'_, '_>, c: usize) {
    steady(bencher, c, Policy::EqualProbability { alpha: 1.0 });
}

#[divan::bench(args = [1_000, 10_000, 1_000_000], sample_count = 5, sample_size = 1)]
fn steady_alpha_0_9(bencher: Bencher<'_, '_>, c: usize) {
    steady(bencher, c, Policy::EqualProbability { alpha: 0.9 });
}

/// The half-life policy (60 s over the stream's 1000 s): one key per offered observation,
/// evictions of the smallest keys through the index's min tree.
#[divan::bench(args = [1_000, 10_000, 1_000_000], sample_count = 5, sample_size = 1)]
fn steady_half_life_60_s(bencher: Bencher<'_, '_>, c: usize) {
    steady(bencher, c, Policy::HalfLife { half_life_s: 60.0 });
}

/// The worst case for the packed layout (quotas up to 16,384): the naive policy keeps `p = 1`,
/// so every offered observation is stored and evicts one (10^6 observations timed).
#[divan::bench(args = [1_000, 10_000, 16_384, 1_000_000], sample_count = 5, sample_size = 1)]
fn steady_naive(bencher: Bencher<'_, '_>, c: usize) {
    steady_for(bencher, c, Policy::NaiveRecursive, 3_000_000);
}

#[divan::bench(args = [1_000, 10_000, 1_000_000], sample_count = 5, sample_size = 1)]
fn fill_to_quota(bencher: Bencher<'_, '_>, c: usize) {
    let obs = &stream()[..c];
    bencher
        .counter(ItemsCount::new(c))
        .with_inputs(|| store(c, Policy::default()))
        .bench_local_values(|mut s| {
            feed(&mut s, obs);
            s
        });
}
