//! Point sets shared by the KDE integration tests.

use grovemap::Observation;
use rand::{RngExt as _, SeedableRng as _};
use rand_distr::{Distribution as _, Normal};

/// `n` points from a mixture of 30 Gaussian blobs over 60 m x 50 m (sd 0.2 to 2 m), time
/// stamps `0, 1, 2, ...`; seeded.
pub fn mixture(n: usize, seed: u64) -> Vec<Observation> {
    let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(seed);
    let centres: Vec<(f64, f64, f64)> = (0..30)
        .map(|_| {
            (
                rng.random_range(0.0..60.0),
                rng.random_range(0.0..50.0),
                rng.random_range(0.2..2.0),
            )
        })
        .collect();
    let unit = Normal::new(0.0, 1.0).unwrap_or_else(|_| unreachable!());
    (0..n)
        .map(|i| {
            let (cx, cy, s) = centres[rng.random_range(0..centres.len())];
            Observation::new(
                cx + s * unit.sample(&mut rng),
                cy + s * unit.sample(&mut rng),
                i as f64,
            )
        })
        .collect()
}
