//! Observation effort ("looks"), presence probability and confidence: beyond the paper
//! (issue 9, section 1).
//!
//! The paper's map is a density of hits, and a density of hits mixes up "objects are often
//! here" with "the robot looked here often" (its Section 1, item viii: free and unknown areas
//! are told apart only by the absence of points). Along every valid beam the laser also looked
//! at the free space before the hit (or up to the maximum range for a beam without return).
//! This module keeps that observation effort in bounded memory, without a grid:
//!
//! - a [`LookSampler`] draws points ("looks") along the free part of each beam, a fixed
//!   expected number per metre (systematic sampling with a uniformly random start per beam,
//!   so every point of the beam is equally likely to carry a look), each standing for the same
//!   effort `spacing x scan period` in metre-seconds ([`LookConfig`]);
//! - the looks go into a second [`ObservationStore`] with its own quota, kept by the same
//!   equal-probability subsampling as the hits (Algorithm 1): the two together are [`Looks`];
//! - a [`PresenceMap`] reads both stores with the same kernel and gives, per location, the
//!   hit density (the paper's), the effort density, the presence probability and a confidence
//!   ([`Layer`]); a place with too few looks is *unknown*, not free.
//!
//! # The estimates
//!
//! With the Gaussian kernel of eq. (2), `k(u) = exp(-u'u / 2)`, `u = H^-1 (x - X)`,
//! `phi0 = 1 / (2 pi hx hy)`, a store with acceptance probability `p` (every offered item is in
//! it with probability `p`, Algorithm 1 with `alpha = 1`) gives Horvitz-Thompson intensities
//! of everything *offered*, in expectation:
//!
//! ```text
//! hits per m^2       h(x) = phi0 / p_h * sum_{stored hits}  k_i
//! looks per m^2      m(x) = phi0 / p_l * sum_{stored looks} k_j
//! beam length, m/m^2 b(x) = s m(x)             (s = 1 / looks_per_m, the look spacing)
//! effort, m s / m^2  e(x) = s T m(x)           (T = seconds one scan stands for)
//! ```
//!
//! `h / b` is the hazard of a beam at `x`: hits per metre of free beam (1/m).
//!
//! # Presence probability, and why it needs no clamp
//!
//! Let a *look* at a place be a beam crossing a stretch of length `l` there (the
//! `look_length_m` of [`PresenceParams`], the depth of the objects of interest along a beam:
//! the mean chord of a disc of radius `r` is `pi r / 2`). Let an object be at the place with
//! probability `q` when a beam arrives. A beam that arrives then either ends on the object (a
//! hit, probability `q`) or crosses the stretch free (`l` metres of free beam, probability
//! `1 - q`), so per arriving beam `E[hits] = q` and `E[free metres] = (1 - q) l`, and
//!
//! ```text
//! q = h l / (h l + b)        in [0, 1] by construction
//! ```
//!
//! This is the saturating form of the hazard: `h / b = q / ((1 - q) l)`. The linear form
//! `(h / b) l` (hits per unit effort times the look length) agrees for small `q` but exceeds 1
//! where the hazard is high and would need a clamp; the saturating form is exact under the
//! model and never leaves [0, 1], so nothing is clamped. In terms of the stores, every stored
//! hit weighs `a = l / p_h` and every stored look `c = s / p_l`:
//! `q = a S_h / (a S_h + c S_l)` with `S = sum k`. The time factor `T` cancels (hits and looks
//! both count per scan).
//!
//! # Confidence and unknown places
//!
//! The confidence is the kernel-weighted number of *stored* samples (hits and looks; a hit is
//! a look that found something) around `x`, `S_h + S_l`: a sample at the query counts 1, one at
//! one bandwidth `exp(-1/2)`. It measures how much of the estimate is data rather than
//! extrapolation; the presence of a place whose confidence is below
//! [`PresenceParams::min_looks`] is reported as unknown (`None`), never as free. The effective
//! sample size of the weighted ratio (Kish) is `n_eff = (a S_h + c S_l)^2 / (a^2 Q_h + c^2 Q_l)`
//! with `Q = sum k^2`, and the delta-method standard error of `q`, treating the stored samples
//! as Poisson, is
//!
//! ```text
//! se(q) = sqrt(B^2 a^2 Q_h + A^2 c^2 Q_l) / (A + B)^2,   A = a S_h, B = c S_l
//! ```
//!
//! (`sum k^2` is a sum of kernels of bandwidth `H / sqrt 2`, so all four sums come from the
//! windowed [`Kde`](crate::Kde) at no extra cost per point).
//!
//! # Assumptions
//!
//! - Both stores use the equal-probability policy with `alpha = 1` (or are unbounded): then
//!   `1 / p` is the exact inverse inclusion probability. With `alpha < 1` in both stores the
//!   estimate becomes a recency-weighted one; under the naive scheme it is biased.
//! - Under the half-life policy `p` is the inclusion probability of an observation from the
//!   newest stored time `t_ref` ([`ObservationStore::inclusion_probability`]), the same
//!   `t_ref` for both stores: the intensities are then recency-weighted, each offered item
//!   counting `2^-((t_ref - t) / half-life)`. That is exact for a long half-life (next to no
//!   forgetting: the same as `alpha = 1`) and, for any half-life, while the newest
//!   observations are kept with a small probability; when the quota holds most of a
//!   half-life's observations the older ones weigh more than their recency weight.
//! - Both stores are read with the same bandwidth, so hits and looks are averaged over the
//!   same window.
//!
//! ```
//! use grovemap::effort::{LookConfig, LookSampler, Looks, PresenceMap, PresenceParams};
//! use grovemap::{Accuracy, Bandwidth, Observation, ObservationStore, Point2, Pose2, ScanGeometry};
//! // One beam straight ahead, 10 m maximum range, a scan every 0.1 s, 4 looks per metre.
//! let geometry = ScanGeometry::ros_uniform(0.0, 0.1, 1, 0.0, 10.0, Pose2::identity())?;
//! let config = LookConfig::new(4.0, 0.1)?;
//! let mut looks = Looks::new(ObservationStore::builder().quota(100_000).build()?, LookSampler::new(config, 1));
//! let mut hits = ObservationStore::builder().quota(100_000).build()?;
//! for scan in 0..1000 {
//!     let t = 0.1 * scan as f64;
//!     // Every fifth scan something stands 5 m ahead; otherwise the beam has no return.
//!     let range = if scan % 5 == 0 { 5.0 } else { f64::INFINITY };
//!     looks.record_scan(&geometry, &[range], Pose2::identity(), t)?;
//!     if scan % 5 == 0 {
//!         hits.insert_batch(&[Observation::new(5.0, 0.0, t)]);
//!     }
//! }
//! let params = PresenceParams::new(0.3, 5.0)?;
//! let map = PresenceMap::new(&hits, &looks, Bandwidth::isotropic(0.5)?, Accuracy::default(), params);
//! let there = map.at(Point2::new(5.0, 0.0))?;
//! assert!(there.presence().is_some());
//! // Nothing ever looked 30 m to the side: unknown, not free.
//! assert_eq!(map.at(Point2::new(5.0, 30.0))?.presence(), None);
//! # Ok::<(), grovemap::Error>(())
//! ```

mod presence;
mod sampler;

pub use presence::{Layer, LayerGrid, PresenceEstimate, PresenceMap, PresenceParams};
pub use sampler::{LookConfig, LookSampler, MAX_LOOKS_PER_SCAN};

use crate::error::Result;
use crate::math::Pose2;
use crate::scan::ScanGeometry;
use crate::store::{BatchReport, Observation, ObservationStore};

/// Looks the scan buffer of [`Looks::record_scan`] keeps between scans (2 MiB of observations):
/// a laser scan of 360 beams at 1 look per m of free beam up to 80 m makes up to about 29,000.
/// Above it the buffer is released after its scan, so one huge scan (up to
/// [`MAX_LOOKS_PER_SCAN`]) does not stay in memory. Measured on the Freiburg campus log (2008
/// scans, 12,000 looks each on average): releasing the buffer after every scan cost 190,000
/// page faults, 40 % of `grovemap map`'s CPU time.
pub const LOOKS_SCRATCH_KEEP: usize = 1 << 16;

/// The observation effort of a map: a bounded store of looks and the sampler that feeds it.
///
/// The store is an ordinary [`ObservationStore`] (its own quota, seed and policy; each stored
/// look stands for [`LookConfig::effort_per_look_m_s`] of effort divided by the store's `p`).
#[derive(Debug, Clone)]
pub struct Looks {
    store: ObservationStore,
    sampler: LookSampler,
    scratch: Vec<Observation>,
}

impl Looks {
    /// Looks kept in `store`, drawn by `sampler`.
    pub fn new(store: ObservationStore, sampler: LookSampler) -> Self {
        Self {
            store,
            sampler,
            scratch: Vec::new(),
        }
    }

    /// The store of looks.
    pub fn store(&self) -> &ObservationStore {
        &self.store
    }

    /// The store of looks, mutably.
    pub fn store_mut(&mut self) -> &mut ObservationStore {
        &mut self.store
    }

    /// The sampler (its configuration and generator state).
    pub fn sampler(&self) -> &LookSampler {
        &self.sampler
    }

    /// The sampling configuration.
    pub fn config(&self) -> LookConfig {
        self.sampler.config()
    }

    /// Samples the looks of one scan ([`LookSampler::sample_scan_into`]) and offers them to
    /// the store as one sampling period (Algorithm 1). `O(beams + looks)`; the buffer is reused
    /// (and released after a scan of more than [`LOOKS_SCRATCH_KEEP`] looks: a scan's looks are
    /// thousands, so releasing it after every scan, as the store releases its own batch
    /// buffers beyond 64 entries, had every scan fault its pages in afresh).
    ///
    /// Errors: as [`LookSampler::sample_scan_into`] (nothing is offered then).
    pub fn record_scan<R: crate::scan::Reading>(
        &mut self,
        geometry: &ScanGeometry,
        ranges_m: &[R],
        pose: Pose2,
        time_s: f64,
    ) -> Result<BatchReport> {
        let mut buf = std::mem::take(&mut self.scratch);
        let r = self
            .sampler
            .sample_scan_into(geometry, ranges_m, pose, time_s, &mut buf);
        let out = r.map(|_| self.store.insert_batch(&buf));
        self.scratch = crate::store::recycle_keeping(buf, LOOKS_SCRATCH_KEEP);
        out
    }

    /// Offers looks sampled elsewhere as one sampling period.
    pub fn insert_batch(&mut self, looks: &[Observation]) -> BatchReport {
        self.store.insert_batch(looks)
    }

    /// Heap bytes of the store of looks and the reusable buffer.
    pub fn memory_bytes(&self) -> usize {
        self.store.memory_bytes() + self.scratch.capacity() * std::mem::size_of::<Observation>()
    }
}
