//! Seed derivation: one master seed, one independent sub-seed per random stream.

use rand::SeedableRng as _;
use rand::rngs::Xoshiro256PlusPlus;

/// Derives independent sub-seeds from one master seed, one per named stream and index.
///
/// `seed(stream, index)` hashes the stream name (FNV-1a) and mixes it with the master seed and
/// the index through SplitMix64 finalisers, so each stream (`"weeds"`, `"odometry"`,
/// `("worker", 3)`, ...) draws from its own generator: adding a worker (a new index) or a new
/// stream leaves every other stream's numbers unchanged.
///
/// ```
/// use grovemap_sim::SeedTree;
/// let seeds = SeedTree::new(42);
/// assert_eq!(seeds.seed("worker", 3), SeedTree::new(42).seed("worker", 3));
/// assert_ne!(seeds.seed("worker", 3), seeds.seed("worker", 4));
/// assert_ne!(seeds.seed("weeds", 0), seeds.seed("odometry", 0));
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SeedTree {
    master: u64,
}

impl SeedTree {
    /// A seed tree rooted at `master`.
    pub const fn new(master: u64) -> Self {
        Self { master }
    }

    /// The master seed.
    pub const fn master(&self) -> u64 {
        self.master
    }

    /// The sub-seed of stream `stream`, element `index`.
    pub fn seed(&self, stream: &str, index: u64) -> u64 {
        mix(mix(self.master, fnv1a(stream)), index)
    }

    /// A fresh portable generator (Xoshiro256++) on the sub-seed of `stream`, `index`.
    pub fn rng(&self, stream: &str, index: u64) -> Xoshiro256PlusPlus {
        Xoshiro256PlusPlus::seed_from_u64(self.seed(stream, index))
    }
}

/// The SplitMix64 finaliser: a bijective avalanche of 64 bits.
#[inline]
pub(crate) fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Mixes two words into one well-spread word (order matters).
#[inline]
pub(crate) fn mix(a: u64, b: u64) -> u64 {
    splitmix64(splitmix64(a) ^ b.wrapping_mul(0xD6E8_FEB8_6659_FD93))
}

/// A uniform number in `[0, 1)` from a hash word (53 high bits).
#[inline]
pub(crate) fn unit_f64(h: u64) -> f64 {
    (h >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// A standard normal number from a hash word, by the Box-Muller transform of two derived
/// uniforms: stateless noise that depends only on the word.
#[inline]
pub(crate) fn normal_from_hash(h: u64) -> f64 {
    let u1 = 1.0 - unit_f64(splitmix64(h)); // (0, 1]
    let u2 = unit_f64(splitmix64(h ^ 0x5851_F42D_4C95_7F2D));
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

fn fnv1a(s: &str) -> u64 {
    let mut h: u64 = 0xCBF2_9CE4_8422_2325;
    for b in s.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01B3);
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hashed_normals_have_unit_moments() {
        let n = 200_000u64;
        let (mut s1, mut s2) = (0.0, 0.0);
        for i in 0..n {
            let z = normal_from_hash(mix(7, i));
            s1 += z;
            s2 += z * z;
        }
        let mean = s1 / n as f64;
        let var = s2 / n as f64 - mean * mean;
        // 5 sigma of the sampling error.
        assert!(mean.abs() < 5.0 / (n as f64).sqrt(), "mean {mean}");
        assert!(
            (var - 1.0).abs() < 5.0 * (2.0 / n as f64).sqrt(),
            "var {var}"
        );
    }
}
