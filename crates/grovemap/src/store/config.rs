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
    EqualProbability {
        /// The forgetting exponent `alpha > 0`.
        alpha: f64,
    },
    /// The naive recursive subsampling the paper warns against (Section 3): accept every new
    /// observation, then delete random stored ones down to `C`. Old observations are thinned
    /// once per overflow, so the store quickly forgets them. Kept for comparison only;
    /// [`ObservationStore::p`] stays 1 under it.
    NaiveRecursive,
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

    /// Seed of the store's random generator (Xoshiro256++). Same seed and inputs, same store.
    pub fn seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }

    /// Cell side of the spatial index, metres: best set to the KDE window half-width
    /// ([`crate::Kde::window_half_widths`]). Default [`DEFAULT_CELL_M`].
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
    /// Errors: a quota of 0, an `alpha` that is not a positive finite number, a cell size that
    /// is not a positive finite number of at least 1 mm, a non-finite origin.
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
        if let Policy::EqualProbability { alpha } = self.policy {
            positive("alpha", alpha)?;
        }
        positive("cell_size", self.cell_m)?;
        if self.cell_m < 1e-3 {
            return Err(Error::InvalidParameter {
                name: "cell_size",
                value: self.cell_m,
                expected: "at least 0.001 m",
            });
        }
        if let Some(o) = self.origin {
            crate::error::finite("origin x", o.x)?;
            crate::error::finite("origin y", o.y)?;
        }
        if let Some(t) = self.time_origin_s {
            crate::error::finite("time origin", t)?;
        }
        Ok(ObservationStore::from_builder(self))
    }
}
