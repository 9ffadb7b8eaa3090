//! Construction of a store: quota, subsampling policy, seed, frame and cell size.

use crate::error::{Error, Result, positive};
use crate::math::Point2;

use super::ObservationStore;

/// How many observations the store may hold.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quota {
    /// At most `C` observations (the paper's storage quota, Algorithm 1).
    Bounded(usize),
    /// No bound: every valid observation is kept (to compare bounded and unbounded maps).
    Unbounded,
}

impl Quota {
    /// The bound `C`, or `None` when unbounded.
    pub fn limit(self) -> Option<usize> {
        match self {
            Quota::Bounded(c) => Some(c),
            Quota::Unbounded => None,
        }
    }
}

/// How the store decides which observations stay once the quota is exceeded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Policy {
    /// The paper's Algorithm 1 with the forgetting update `p <- p (C/N)^alpha` (Section 3).
    ///
    /// Let `rho_s = C / N_s` be the thinning ratio of sampling period `s` (`N_s` the count after
    /// the acceptance-rejection step; `rho_s = 1` in a period that does not overflow). An
    /// observation that arrives in period `a` is accepted with the current
    /// `p_a = prod_{s<a} rho_s^alpha` and then survives each subsampling with `rho_s`, so its
    /// probability of being stored after period `T` is
    ///
    /// ```text
    /// P(stored | arrival a) = prod_{s<a} rho_s^alpha * prod_{a<=s<=T} rho_s
    /// ```
    ///
    /// - `alpha = 1`: the product is `p_T` for every `a`, the equal-probability scheme: old and
    ///   new observations are equally likely to be stored (up to `O(1/C)` terms from the random
    ///   batch sizes; exactly so as `C` grows).
    /// - `alpha < 1`: `P` grows with `a` by the factor `prod_{a<=s<=T} rho_s^(alpha - 1)`: a
    ///   forgetting factor that favours recent observations. At a steady offered rate
    ///   `p_t ~ C / (alpha n t)` and `P(stored | a) ~ p_T (a / T)^((1 - alpha) / alpha)`.
    /// - `alpha > 1`: the reverse: `p` falls faster than stored observations are thinned, so the
    ///   store holds on to early observations and admits fewer new ones.
    ///
    /// `alpha` is at most [`Policy::MAX_ALPHA`]: the builder refuses more. Past it the store
    /// already keeps little but its first `C` observations, and a large batch would make one
    /// factor `(C/N)^alpha` underflow, leaving `p = 0` and weights `1/p` undefined.
    EqualProbability {
        /// The forgetting exponent, `0 < alpha <= MAX_ALPHA`.
        alpha: f64,
    },
    /// The naive recursive subsampling the paper warns against (Section 3): accept every new
    /// observation, then delete random stored ones down to `C`. Old observations are thinned
    /// once per overflow, so the store quickly forgets them. Kept for comparison only;
    /// [`ObservationStore::p`] stays 1 under it.
    NaiveRecursive,
    /// Time-based forgetting with a half-life: each observation gets a random key
    /// `k = lambda t - ln(-ln u)`, `lambda = ln 2 / half_life_s`, `t` its time stamp and `u`
    /// uniform on `(0, 1)` from the store's generator, and the store keeps the `C` largest keys
    /// of everything offered (Gumbel-top-k; Efraimidis and Spirakis 2006 in log form). The keys
    /// never overflow (`exp(lambda t)` is never formed: after a year at a one-minute half-life
    /// `lambda t` is about 5 x 10^5).
    ///
    /// # Survival probability
    ///
    /// `-ln(-ln u)` is a standard Gumbel variable, so `k_i = ln w_i + G_i` with weights
    /// `w_i = exp(lambda t_i) = 2^(t_i / half_life_s)`: the store is a weighted sample
    /// without replacement (successive sampling) of size `C` from the `N` offered, weights
    /// `w_i`. Exactly (for `N > C`):
    ///
    /// - The most recent observation is not always kept, and the sampling is not Poisson:
    ///   with `tau_i` the `C`-th largest key among the *other* observations (independent of
    ///   `k_i`), observation `i` is stored iff `k_i > tau_i`, so
    ///
    ///   ```text
    ///   P(stored | t_i) = E[ 1 - exp(-exp(lambda t_i - tau_i)) ]
    ///   ```
    ///
    ///   (a Gumbel tail evaluated at the random threshold; computable exactly for small `N`,
    ///   see `tests/halflife_statistics.rs`). The inclusion probability is *not* proportional
    ///   to `w_i`.
    /// - Order and ratio: `P(stored)` increases strictly with `t_i`; the first draw is exact
    ///   proportional sampling, `P(k_i is the largest) = w_i / sum_j w_j`, and given the
    ///   common threshold the cumulative hazards are in the weights' ratio:
    ///   `-ln(1 - P(stored | tau)) = exp(lambda t_i - tau)`, so two observations `d` seconds
    ///   apart differ by the factor `2^(d / half_life_s)` in that hazard.
    /// - The top `C` of any union of sets is the top `C` of the union of their top `C`s, so
    ///   merging is exact ([`ObservationStore::merge_from`]), and the order of arrival and the
    ///   batch sizes do not matter: the stored set is a function of the offered observations
    ///   and their keys alone.
    ///
    /// Threshold (Poisson) approximation: when `C` is much smaller than the offered count
    /// `N`, `tau_i` concentrates near the `tau` solving `sum_j (1 - exp(-exp(lambda t_j - tau)))
    /// = C` (its spread is of order `1 / sqrt(C)`), so
    /// `P(stored | t) ~ 1 - exp(-exp(lambda t - tau))`: the Gumbel CDF in the observation's age.
    /// Observations far older than the threshold age (`t << tau / lambda`) survive with
    /// probability `~ exp(lambda t - tau)`, which halves with every half-life of age. At a
    /// steady offered rate `r` (per second) the threshold sits where `Ein(z) = lambda C / r`,
    /// `z = exp(lambda T - tau)` at time `T`, `Ein(z) = int_0^z (1 - e^-y) / y dy`; when
    /// `lambda C / r` is small (the store holds much less than a half-life's offer) the stored
    /// mass from before a change at time `T0` is `exp(-lambda (T - T0))`: half of it is
    /// replaced after one half-life, up to a relative `z / (8 ln 2)`.
    ///
    /// # Compared with Aggarwal's biased reservoir
    ///
    /// Aggarwal's biased reservoir sampling (VLDB 2006, exponential bias) decays per
    /// *arrival*: with bias rate `lambda_a` per point and a full reservoir of `n <= 1 / lambda_a`
    /// points, each arrival is inserted with probability `p_in = n lambda_a` and then replaces
    /// a uniformly random resident, so the `r`-th point is present after the `t`-th arrival
    /// with probability exactly `p_in (1 - lambda_a)^(t - r)`: exponential at every age (the
    /// newest point is kept only with `p_in`), no key per point, but a decay counted in points,
    /// not seconds (a time half-life needs a steady rate), a capacity bounded by the bias
    /// rate, and no exact merge of two reservoirs. The key form here is exponential in *time*,
    /// chooses `C` and the half-life independently, is exactly mergeable and independent of
    /// batching, costs one `f64` key per stored observation (8 bytes; see
    /// [`ObservationStore::memory_bytes`]), and its inclusion probability is exponential in
    /// age only in the tail (the most recent observations saturate at 1).
    ///
    /// # Cost
    ///
    /// A period draws one key per valid observation (`O(n_t)`), keeps those above the current
    /// threshold (the smallest stored key), sorts them, and evicts the smallest stored keys
    /// through the index's min tree: `O(n_t + m log m + k (s + log B))` for `m` candidates and
    /// `k` evictions (`s` observations per index cell). [`ObservationStore::p`] stays 1; the
    /// analogue is [`ObservationStore::key_threshold`].
    HalfLife {
        /// The half-life, seconds (> 0, finite): the age at which an old observation's weight
        /// has halved.
        half_life_s: f64,
    },
}

impl Policy {
    /// The largest forgetting exponent [`Policy::EqualProbability`] takes.
    ///
    /// One update multiplies `p` by `(C/N)^alpha >= N^-alpha`; with `N < 2^64` and
    /// `alpha <= 10` that is at least `2^-640 ~ 1e-193`, so `p` cannot underflow in one step,
    /// and once `p n << 1` periods stop overflowing and `p` stops falling.
    pub const MAX_ALPHA: f64 = 10.0;

    /// The decay rate `lambda = ln 2 / half_life_s` of [`Policy::HalfLife`], 1/s; `None` for
    /// the other policies.
    pub fn decay_rate(self) -> Option<f64> {
        match self {
            Policy::HalfLife { half_life_s } => Some(std::f64::consts::LN_2 / half_life_s),
            _ => None,
        }
    }
}

impl std::fmt::Display for Policy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            // Algorithm 1 keeps every observation equally likely only at alpha = 1.
            Policy::EqualProbability { alpha } if *alpha == 1.0 => {
                write!(f, "equal probability, alpha = 1")
            }
            Policy::EqualProbability { alpha } if *alpha < 1.0 => write!(
                f,
                "forgetting, alpha = {alpha} (newer observations more likely kept)"
            ),
            Policy::EqualProbability { alpha } => {
                write!(f, "alpha = {alpha} (older observations more likely kept)")
            }
            Policy::NaiveRecursive => write!(f, "naive recursive (for comparison only)"),
            Policy::HalfLife { half_life_s } => write!(f, "half-life {half_life_s} s"),
        }
    }
}

impl Default for Policy {
    fn default() -> Self {
        Policy::EqualProbability { alpha: 1.0 }
    }
}

/// Builder of an [`ObservationStore`]; every value is validated by [`StoreBuilder::build`].
///
/// ```
/// use grovemap::{ObservationStore, Policy};
/// let store = ObservationStore::builder()
///     .quota(1000)
///     .policy(Policy::EqualProbability { alpha: 0.9 })
///     .seed(42)
///     .build()?;
/// assert_eq!(store.quota(), Some(1000));
/// assert!(ObservationStore::builder().quota(0).build().is_err());
/// # Ok::<(), grovemap::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct StoreBuilder {
    pub(super) quota: Quota,
    pub(super) policy: Policy,
    pub(super) seed: u64,
    pub(super) cell_m: f64,
    pub(super) origin: Option<Point2>,
    pub(super) time_origin_s: Option<f64>,
}

/// Default cell side of the index: the window half-width `6.44 * 0.3 m` of the paper's
/// bandwidth scale at the default accuracy, rounded up.
pub const DEFAULT_CELL_M: f64 = 2.0;

impl Default for StoreBuilder {
    fn default() -> Self {
        Self {
            quota: Quota::Unbounded,
            policy: Policy::default(),
            seed: 0,
            cell_m: DEFAULT_CELL_M,
            origin: None,
            time_origin_s: None,
        }
    }
}

impl StoreBuilder {
    /// Bounds the store at `c` observations (the paper's `C`; 0 is rejected by `build`).
    ///
    /// Up to 16,384 (unless the policy is [`Policy::HalfLife`]) the index keeps the records in
    /// one sorted vector with a small directory, about 10.1-11.2 bytes a stored observation in
    /// all, and never reserves room beyond `c`; larger quotas get a bucket per cell (10.9-11.6
    /// bytes at 10^5-10^6). The choice is invisible except in [`ObservationStore::memory_bytes`]
    /// and speed (see the `index` module's notes).
    pub fn quota(mut self, c: usize) -> Self {
        self.quota = Quota::Bounded(c);
        self
    }

    /// Keeps every observation (no quota). The default.
    pub fn unbounded(mut self) -> Self {
        self.quota = Quota::Unbounded;
        self
    }

    /// Sets the quota from a [`Quota`].
    pub fn with_quota(mut self, q: Quota) -> Self {
        self.quota = q;
        self
    }

    /// The subsampling policy (default: equal probability, `alpha = 1`).
    pub fn policy(mut self, p: Policy) -> Self {
        self.policy = p;
        self
    }

    /// Shorthand for `policy(Policy::EqualProbability { alpha })`.
    pub fn alpha(self, alpha: f64) -> Self {
        self.policy(Policy::EqualProbability { alpha })
    }

    /// Shorthand for `policy(Policy::HalfLife { half_life_s })`.
    pub fn half_life(self, half_life_s: f64) -> Self {
        self.policy(Policy::HalfLife { half_life_s })
    }

    /// Seed of the store's random generator (Xoshiro256++). Same seed and inputs, same store.
    pub fn seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }

    /// Cell side of the spatial index, metres: best set to the KDE window half-width
    /// ([`crate::Kde::window_half_widths`]). Default [`DEFAULT_CELL_M`].
    ///
    /// It also sets the precision of stored positions: the quantum `cell_m / 65536` (30.5 um
    /// for the default 2 m, 0.1 mm for 6.5 m cells), the same anywhere within
    /// [`super::MAX_OFFSET_M`] of the origin; a position is read back at the centre of its
    /// quantum, within half a quantum of the input.
    pub fn cell_size(mut self, cell_m: f64) -> Self {
        self.cell_m = cell_m;
        self
    }

    /// The world point that local coordinates are measured from. By default the first valid
    /// observation's position, rounded to whole metres.
    pub fn origin(mut self, origin: Point2) -> Self {
        self.origin = Some(origin);
        self
    }

    /// The time stamps are stored relative to this instant, seconds. By default the first valid
    /// observation's time stamp, rounded down to a whole second.
    pub fn time_origin(mut self, t_s: f64) -> Self {
        self.time_origin_s = Some(t_s);
        self
    }

    /// Validates the settings and builds the store.
    ///
    /// Errors: a quota of 0, an `alpha` that is not a positive number of at most
    /// [`Policy::MAX_ALPHA`], a half-life that
    /// is not a finite number of at least 1 microsecond, a cell size that
    /// is not a positive finite number of at least 1 mm and at most [`super::MAX_WORLD_M`], an origin that is not finite or beyond
    /// [`super::MAX_WORLD_M`] (the time origin: [`super::MAX_TIME_S`]).
    pub fn build(self) -> Result<ObservationStore> {
        if self.quota == Quota::Bounded(0) {
            return Err(Error::InvalidParameter {
                name: "quota",
                value: 0.0,
                expected: "at least 1 observation",
            });
        }
        if self
            .quota
            .limit()
            .is_some_and(|c| c > u32::MAX as usize / 2)
        {
            return Err(Error::InvalidParameter {
                name: "quota",
                value: self.quota.limit().unwrap_or(0) as f64,
                expected: "at most 2^31 - 1 observations",
            });
        }
        match self.policy {
            Policy::EqualProbability { alpha } => {
                positive("alpha", alpha)?;
                if alpha > Policy::MAX_ALPHA {
                    return Err(Error::InvalidParameter {
                        name: "alpha",
                        value: alpha,
                        expected: "at most 10 (beyond it the store keeps only its first observations and p underflows)",
                    });
                }
            }
            Policy::HalfLife { half_life_s } => {
                positive("half_life_s", half_life_s)?;
                if half_life_s < 1e-6 {
                    return Err(Error::InvalidParameter {
                        name: "half_life_s",
                        value: half_life_s,
                        expected: "at least 1e-6 s",
                    });
                }
            }
            Policy::NaiveRecursive => {}
        }
        positive("cell_size", self.cell_m)?;
        if self.cell_m > super::MAX_WORLD_M {
            return Err(Error::InvalidParameter {
                name: "cell_size",
                value: self.cell_m,
                expected: "at most 1e8 m (the world bound, MAX_WORLD_M)",
            });
        }
        if self.cell_m < 1e-3 {
            return Err(Error::InvalidParameter {
                name: "cell_size",
                value: self.cell_m,
                expected: "at least 0.001 m",
            });
        }
        let out_of_range = |what, value: f64, limit: f64| {
            if value.abs() > limit {
                Err(Error::OutOfRange { what, value, limit })
            } else {
                Ok(())
            }
        };
        // A whole metre of room: the origin the first observation sets is its rounded position.
        if let Some(o) = self.origin {
            crate::error::finite("origin x", o.x)?;
            crate::error::finite("origin y", o.y)?;
            out_of_range("origin x", o.x, super::MAX_WORLD_M + 1.0)?;
            out_of_range("origin y", o.y, super::MAX_WORLD_M + 1.0)?;
        }
        if let Some(t) = self.time_origin_s {
            crate::error::finite("time origin", t)?;
            out_of_range("time origin", t, super::MAX_TIME_S + 1.0)?;
        }
        Ok(ObservationStore::from_builder(self))
    }
}
