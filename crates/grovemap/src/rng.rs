//! The store's random generator: xoshiro256++ with a state that can be read and restored.
//!
//! `rand::rngs::Xoshiro256PlusPlus` (rand 0.10) keeps its state private (it is reachable only
//! through its optional `serde` feature), and a store saved to a map file must continue with
//! exactly the draws an uninterrupted run would make. So this is the same algorithm, with the
//! same SplitMix64 seed expansion, plus [`Xoshiro256PlusPlus::state`] and
//! [`Xoshiro256PlusPlus::from_state`]. Its output is bit-identical to rand's generator for every
//! seed (pinned by a test), so switching to it changed no result.

use core::convert::Infallible;

use rand::rand_core::utils;
use rand::{SeedableRng, TryRng};

use crate::error::{Error, Result};

/// The xoshiro256++ generator of Blackman and Vigna (period `2^256 - 1`), not cryptographic.
///
/// Implements rand 0.10's [`TryRng`] (hence [`rand::Rng`], and [`rand::RngExt`] for
/// `random_range`) and [`SeedableRng`]; `seed_from_u64` expands the seed with SplitMix64 exactly
/// as `rand::rngs::Xoshiro256PlusPlus::seed_from_u64` does.
///
/// ```
/// use grovemap::Xoshiro256PlusPlus;
/// use rand::{Rng as _, SeedableRng as _};
/// let mut a = Xoshiro256PlusPlus::seed_from_u64(7);
/// a.next_u64();
/// let mut b = Xoshiro256PlusPlus::from_state(a.state())?;
/// assert_eq!(a.next_u64(), b.next_u64());
/// # Ok::<(), grovemap::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Xoshiro256PlusPlus {
    s: [u64; 4],
}

impl Xoshiro256PlusPlus {
    /// The generator's 256-bit state, to save it.
    pub fn state(&self) -> [u64; 4] {
        self.s
    }

    /// A generator continuing from a saved [`Xoshiro256PlusPlus::state`].
    ///
    /// Errors: the all-zero state, which xoshiro never reaches (it would output zeros forever).
    pub fn from_state(s: [u64; 4]) -> Result<Self> {
        if s == [0; 4] {
            return Err(Error::InvalidParameter {
                name: "random generator state",
                value: 0.0,
                expected: "not all zero",
            });
        }
        Ok(Self { s })
    }
}

impl SeedableRng for Xoshiro256PlusPlus {
    type Seed = [u8; 32];

    /// The state read as four little-endian `u64`; the all-zero seed is mapped to
    /// `seed_from_u64(0)`, as rand does.
    fn from_seed(seed: [u8; 32]) -> Self {
        let s = utils::read_words(&seed);
        if s == [0u64; 4] {
            return Self::seed_from_u64(0);
        }
        Self { s }
    }

    /// SplitMix64 expansion of `state` into the four words (never all zero).
    fn seed_from_u64(mut state: u64) -> Self {
        const PHI: u64 = 0x9e37_79b9_7f4a_7c15;
        let mut s = [0u64; 4];
        for w in &mut s {
            state = state.wrapping_add(PHI);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            *w = z ^ (z >> 31);
        }
        Self { s }
    }
}

impl TryRng for Xoshiro256PlusPlus {
    type Error = Infallible;

    /// The upper 32 bits of the next `u64` (the low bits have linear dependencies).
    #[inline]
    fn try_next_u32(&mut self) -> Result<u32, Infallible> {
        self.try_next_u64().map(|v| (v >> 32) as u32)
    }

    #[inline]
    fn try_next_u64(&mut self) -> Result<u64, Infallible> {
        let s = &mut self.s;
        let out = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        Ok(out)
    }

    #[inline]
    fn try_fill_bytes(&mut self, dst: &mut [u8]) -> Result<(), Infallible> {
        utils::fill_bytes_via_next_word(dst, || self.try_next_u64())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng as _, RngExt as _};
    use rand_distr::{Binomial, Distribution as _};

    #[test]
    fn reference_vector_of_the_c_implementation() {
        let mut seed = [0u8; 32];
        for (i, b) in [1u8, 2, 3, 4].iter().enumerate() {
            seed[8 * i] = *b;
        }
        let mut rng = Xoshiro256PlusPlus::from_seed(seed);
        // From https://xoshiro.di.unimi.it/xoshiro256plusplus.c (as in rand's own test).
        let expected: [u64; 4] = [41943041, 58720359, 3588806011781223, 3591011842654386];
        for e in expected {
            assert_eq!(rng.next_u64(), e);
        }
    }

    #[test]
    fn identical_to_rands_generator() {
        for seed in [0u64, 1, 2, 42, 0x5eed, u64::MAX, 0x0123_4567_89ab_cdef] {
            let mut ours = Xoshiro256PlusPlus::seed_from_u64(seed);
            let mut theirs = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(seed);
            for _ in 0..1000 {
                assert_eq!(ours.next_u64(), theirs.next_u64());
                assert_eq!(ours.next_u32(), theirs.next_u32());
                assert_eq!(
                    ours.random_range(0..1_000_003u32),
                    theirs.random_range(0..1_000_003u32)
                );
                assert_eq!(
                    ours.random_range(0.0..1.0f64).to_bits(),
                    theirs.random_range(0.0..1.0f64).to_bits()
                );
            }
            let (mut a, mut b) = ([0u8; 37], [0u8; 37]);
            ours.fill_bytes(&mut a);
            theirs.fill_bytes(&mut b);
            assert_eq!(a, b);
            let d = Binomial::new(1000, 0.3).unwrap();
            for _ in 0..100 {
                assert_eq!(d.sample(&mut ours), d.sample(&mut theirs));
            }
            let ia = rand::seq::index::sample(&mut ours, 500, 37).into_vec();
            let ib = rand::seq::index::sample(&mut theirs, 500, 37).into_vec();
            assert_eq!(ia, ib);
        }
        let mut z = [0u8; 32];
        assert_eq!(
            Xoshiro256PlusPlus::from_seed(z).next_u64(),
            rand::rngs::Xoshiro256PlusPlus::from_seed(z).next_u64()
        );
        z[5] = 9;
        assert_eq!(
            Xoshiro256PlusPlus::from_seed(z).next_u64(),
            rand::rngs::Xoshiro256PlusPlus::from_seed(z).next_u64()
        );
    }

    #[test]
    fn state_round_trips_and_zero_is_refused() {
        let mut a = Xoshiro256PlusPlus::seed_from_u64(3);
        for _ in 0..17 {
            a.next_u64();
        }
        let mut b = Xoshiro256PlusPlus::from_state(a.state()).unwrap();
        for _ in 0..100 {
            assert_eq!(a.next_u64(), b.next_u64());
        }
        assert!(Xoshiro256PlusPlus::from_state([0; 4]).is_err());
    }
}
