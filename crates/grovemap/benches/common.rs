//! Shared workload: a stream of observations from a mixture of Gaussians over 60 m x 50 m.

use grovemap::Observation;
use rand::{RngExt as _, SeedableRng as _};
use rand_distr::{Distribution as _, Normal};

/// A seeded generator for the benches.
pub type Rng = rand::rngs::Xoshiro256PlusPlus;

/// `n` observations from 40 Gaussian blobs (sd 0.3-3 m) over 60 m x 50 m, with time stamps
/// at 10 Hz periods of 1000 observations.
pub fn mixture_stream(n: usize, seed: u64) -> Vec<Observation> {
    let mut rng = Rng::seed_from_u64(seed);
    let blobs: Vec<(f64, f64, f64)> = (0..40)
        .map(|_| {
            (
                rng.random_range(0.0..60.0),
                rng.random_range(0.0..50.0),
                rng.random_range(0.3..3.0),
            )
        })
        .collect();
    let unit = Normal::new(0.0, 1.0).unwrap_or_else(|_| unreachable!());
    (0..n)
        .map(|i| {
            let (cx, cy, s) = blobs[rng.random_range(0..blobs.len())];
            Observation::new(
                (cx + s * unit.sample(&mut rng)).clamp(0.0, 60.0),
                (cy + s * unit.sample(&mut rng)).clamp(0.0, 50.0),
                (i / 1000) as f64 * 0.1,
            )
        })
        .collect()
}
