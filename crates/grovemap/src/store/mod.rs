//! The bounded observation store: the paper's recursive subsampling (Section 3, Algorithm 1),
//! its forgetting factor, an unbounded mode, and merging of stores.
//!
//! # Algorithm 1, in batch form
//!
//! The store keeps `N` observations and an acceptance probability `p` (1 at first). For each
//! sampling period with `n_t` new valid observations:
//!
//! 1. until the quota `C` is first exceeded, every observation is accepted;
//! 2. otherwise the acceptance-rejection test keeps each new observation with probability `p`:
//!    the store draws the number accepted, `A ~ Binomial(n_t, p)`, instead of one uniform
//!    number per observation (the paper's "matrix form");
//! 3. if `N + A > C`, a subsample without replacement of size `C` is kept: the `k = N + A - C`
//!    removed observations are a uniformly random `k`-subset of the `N + A`. The store draws
//!    how many of them are new, `k_new ~ Hypergeometric(N + A, A, k)`, evicts `k - k_new`
//!    uniformly random stored observations (each `O(log B)` through the index) and inserts only
//!    `A - k_new` uniformly chosen new ones, so a period costs `O(n_t)` for validation plus
//!    `O((A + k) log B)`: proportional to what changes, never to `C`;
//! 4. then `p <- p * (C / (N + A))^alpha` and `N = C`.
//!
//! The survival probability of an observation as a function of its arrival is given at
//! [`Policy::EqualProbability`]. [`Policy::HalfLife`] replaces steps 2-4 by random keys that
//! grow with the time stamp (the `C` largest are kept; its survival probability, cost and
//! exact merge are documented there). Only when `p < 1` is the test applied to a period that does
//! not overflow: in the paper's flow that never happens (after the first overflow `N = C`),
//! but after [`ObservationStore::merge_from`] it keeps the equal-probability property.
//!
//! # Precision and memory
//!
//! Positions are stored as integer quanta of `cell / 65536` from the store's origin (a `u16`
//! offset per axis inside the index cell; 30.5 um in the default 2 m cells), the same
//! precision everywhere within [`MAX_OFFSET_M`] of the origin (farther positions are
//! rejected): a position is read back at the centre of its quantum, so within half a quantum
//! of what was inserted, and inserting a read-back observation again gives the same quanta.
//! Time stamps are `f32` seconds from the time origin (1 ms or better for 4.6 hours, 0.06 s
//! over 11 days; farther than [`MAX_TIME_OFFSET_S`] they are rejected). A stored observation takes 10 bytes plus its share of the index (see
//! [`ObservationStore::memory_bytes`]).
//!
//! # Saving and restoring
//!
//! [`ObservationStore::snapshot`] copies the whole state into a plain-data [`StoreSnapshot`]
//! (the content of a map file) and [`ObservationStore::from_snapshot`] rebuilds the store from
//! it, so that a run saved, restored and continued is bit-identical to an uninterrupted one.

mod config;
mod merge;
mod snapshot;

pub use config::{DEFAULT_CELL_M, Policy, Quota, StoreBuilder};
pub use merge::MergeReport;
pub use snapshot::StoreSnapshot;

use rand::SeedableRng as _;
use rand_distr::{Binomial, Distribution as _, Hypergeometric};

use crate::error::{Error, Result};
use crate::index::{CellGrid, CellView, Entry, decode, draw_rank, encode};
use crate::math::{Point2, Rect};
use crate::rng::Xoshiro256PlusPlus;

/// Positions farther than this from the store's origin, metres, are rejected: it bounds the
/// index's cell coordinates (and the quanta of a position; their precision, `cell / 65536`,
/// does not depend on the distance).
pub const MAX_OFFSET_M: f64 = 1.0e5;

/// Time stamps farther than this from the store's time origin, seconds (about 32 years), are
/// rejected: they are kept as `f32` offsets, which would hold 1e300 s as infinity (and keep
/// 64 s of precision at this limit already).
pub const MAX_TIME_OFFSET_S: f64 = 1.0e9;

/// The largest world coordinate of an observation or a store origin, metres: the bound the
/// core puts on grove positions ([`crate::grove::MAX_COORDINATE_M`], 1e8 m, more than any
/// projected coordinate system needs). Checked before the first observation fixes the frame,
/// so an absurd first position cannot become the origin.
pub const MAX_WORLD_M: f64 = crate::grove::MAX_COORDINATE_M;

/// The largest time stamp magnitude of an observation or a store's time origin, seconds
/// (about 31,700 years; Unix time in seconds is below 2e9, in nanoseconds about 1.7e18).
pub const MAX_TIME_S: f64 = 1.0e12;

/// Entries a batch scratch buffer keeps between batches: a larger buffer is released after its
/// batch, so one large batch does not stay in the store's memory (2 KiB of observations).
const SCRATCH_KEEP: usize = 64;

/// Clears a scratch buffer for the next batch, releasing it beyond [`SCRATCH_KEEP`] entries.
pub(crate) fn recycle<T>(v: Vec<T>) -> Vec<T> {
    recycle_keeping(v, SCRATCH_KEEP)
}

/// Clears a scratch buffer for the next batch, releasing it beyond `keep` entries.
pub(crate) fn recycle_keeping<T>(mut v: Vec<T>, keep: usize) -> Vec<T> {
    v.clear();
    v.shrink_to(keep);
    v
}

/// The two layouts of the store's index (see [`ObservationStore::index_layout`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IndexLayout {
    /// Quotas up to 16,384 (not half-life): every record in one vector sorted by cell, a
    /// directory of about 7 bytes a live cell.
    Packed,
    /// Larger quotas, unbounded and half-life stores: a bucket per cell through a hash table,
    /// about 55 bytes a live cell.
    Buckets,
}

impl std::fmt::Display for IndexLayout {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            IndexLayout::Packed => "packed (one sorted vector)",
            IndexLayout::Buckets => "a bucket per cell",
        })
    }
}

/// How many invalid observations of one batch are reported individually.
pub const MAX_REPORTED_ERRORS: usize = 16;

/// A small label carried by each observation: an object class or a source id.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub struct Tag(pub u16);

/// One out-of-structure observation: where (world frame, metres), when (seconds) and a tag.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    /// Position in the world frame, metres.
    pub position: Point2,
    /// Time stamp, seconds (any epoch, the same for all observations of a store).
    pub time_s: f64,
    /// Object class or source id.
    pub tag: Tag,
}

impl Observation {
    /// An observation at `(x_m, y_m)` at time `time_s` with tag 0.
    pub fn new(x_m: f64, y_m: f64, time_s: f64) -> Self {
        Self {
            position: Point2::new(x_m, y_m),
            time_s,
            tag: Tag(0),
        }
    }

    /// The same observation with another tag.
    pub fn with_tag(mut self, tag: Tag) -> Self {
        self.tag = tag;
        self
    }
}

/// One rejected observation of a batch: its index in the batch and what was wrong.
#[derive(Debug, Clone, PartialEq)]
pub struct InvalidObservation {
    /// Index in the batch passed to [`ObservationStore::insert_batch`].
    pub index: usize,
    /// What was wrong with it.
    pub error: Error,
}

/// What one call of [`ObservationStore::insert_batch`] did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BatchReport {
    /// Observations in the batch.
    pub offered: usize,
    /// Of those, rejected as invalid (never stored).
    pub invalid: usize,
    /// Of the valid ones, now in the store.
    pub stored: usize,
    /// Observations stored before this batch and evicted by its subsampling.
    pub evicted: usize,
    /// The first [`MAX_REPORTED_ERRORS`] invalid observations.
    pub errors: Vec<InvalidObservation>,
}

/// The bounded store of out-of-structure observations (paper, Section 3).
///
/// Each stored observation is a 10-byte record: its position in quanta of `cell / 65536`
/// (see [`StoreBuilder::cell_size`]; read back at the quantum's centre, within half a quantum
/// of the input, and stored again with the same quanta if re-inserted), its time as `f32`
/// seconds from the time origin, and its tag.
///
/// ```
/// use grovemap::{Observation, ObservationStore};
/// let mut store = ObservationStore::builder().quota(100).seed(1).build()?;
/// for period in 0..50 {
///     let batch: Vec<_> = (0..10)
///         .map(|i| Observation::new(i as f64, period as f64 * 0.1, period as f64))
///         .collect();
///     store.insert_batch(&batch);
/// }
/// assert_eq!(store.len(), 100);
/// assert_eq!(store.offered(), 500);
/// assert!((store.p() - 0.2).abs() < 0.1); // about C / offered
/// # Ok::<(), grovemap::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct ObservationStore {
    quota: Quota,
    policy: Policy,
    origin: Option<Point2>,
    time_origin_s: Option<f64>,
    grid: CellGrid,
    p: f64,
    offered: u64,
    invalid: u64,
    periods: u64,
    seed: u64,
    rng: Xoshiro256PlusPlus,
    moments: Moments,
    scratch: Vec<Observation>,
    /// Candidates `(key, index in the batch)` of a half-life period.
    candidates: Vec<(f64, u32)>,
}

/// Running sums of the local coordinates, for `O(1)` spread (Scott's rule).
#[derive(Debug, Clone, Copy, Default)]
struct Moments {
    sx: f64,
    sy: f64,
    sxx: f64,
    syy: f64,
}

impl Moments {
    /// Adds (`sign` 1) or removes (`sign` -1) a local position.
    fn add(&mut self, (x, y): (f64, f64), sign: f64) {
        self.sx += sign * x;
        self.sy += sign * y;
        self.sxx += sign * x * x;
        self.syy += sign * y * y;
    }
}

impl ObservationStore {
    /// A builder with the defaults: unbounded, equal probability with `alpha = 1`, seed 0.
    pub fn builder() -> StoreBuilder {
        StoreBuilder::default()
    }

    fn from_builder(b: StoreBuilder) -> Self {
        Self {
            quota: b.quota,
            policy: b.policy,
            origin: b.origin,
            time_origin_s: b.time_origin_s,
            grid: CellGrid::for_store(
                b.cell_m,
                b.quota.limit(),
                matches!(b.policy, Policy::HalfLife { .. }),
            ),
            p: 1.0,
            offered: 0,
            invalid: 0,
            periods: 0,
            seed: b.seed,
            rng: Xoshiro256PlusPlus::seed_from_u64(b.seed),
            moments: Moments::default(),
            scratch: Vec::new(),
            candidates: Vec::new(),
        }
    }

    /// Probability that an offered observation is in the store (paper's `p`; 1 until the
    /// quota is first exceeded; always 1 for [`Policy::NaiveRecursive`] and unbounded stores).
    pub fn p(&self) -> f64 {
        self.p
    }

    /// Number of stored observations (the paper's `N`).
    pub fn len(&self) -> usize {
        self.grid.len()
    }

    /// Whether no observation is stored.
    pub fn is_empty(&self) -> bool {
        self.grid.len() == 0
    }

    /// The quota `C`, or `None` when unbounded.
    pub fn quota(&self) -> Option<usize> {
        self.quota.limit()
    }

    /// The subsampling policy.
    pub fn policy(&self) -> Policy {
        self.policy
    }

    /// The seed the store was built with.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// Valid observations ever offered (including those of merged stores).
    pub fn offered(&self) -> u64 {
        self.offered
    }

    /// Observations ever rejected as invalid.
    pub fn rejected_invalid(&self) -> u64 {
        self.invalid
    }

    /// Sampling periods (non-empty batches) processed.
    pub fn periods(&self) -> u64 {
        self.periods
    }

    /// Cell side of the spatial index, metres.
    pub fn cell_size(&self) -> f64 {
        self.grid.cell_m()
    }

    /// The origin of the local frame, once known (set by the builder or the first observation).
    pub fn origin(&self) -> Option<Point2> {
        self.origin
    }

    /// How the index holds the records (chosen by the quota, see [`StoreBuilder::quota`]) and
    /// how many of its cells hold any: what [`ObservationStore::memory_bytes`] is made of
    /// besides the 10-byte records.
    pub fn index_layout(&self) -> (IndexLayout, usize) {
        let layout = if self.grid.is_packed() {
            IndexLayout::Packed
        } else {
            IndexLayout::Buckets
        };
        (layout, self.grid.live_cells())
    }

    /// Heap bytes held by the stored observations and their index: the records (10 bytes each)
    /// with their spare capacity (none beyond the quota in the packed layout) and its
    /// directory (about 7 bytes a live cell), or the buckets' spare capacity, the bucket table,
    /// the cell table and the Fenwick tree; under [`Policy::HalfLife`] also the keys (8 bytes per observation, one run minimum per 32
    /// keys, a 56-byte record per live cell) and the index's min tree over cells (16 bytes or
    /// less per live cell); and the batch scratch buffers (kept between batches up to 64
    /// entries: 2 KiB of observations, 1 KiB of half-life candidates).
    /// `O(B)` for `B` live cells.
    pub fn memory_bytes(&self) -> usize {
        self.grid.memory_bytes()
            + self.scratch.capacity() * std::mem::size_of::<Observation>()
            + self.candidates.capacity() * std::mem::size_of::<(f64, u32)>()
    }

    /// Under [`Policy::HalfLife`] with a full store, the smallest stored key: a new observation
    /// at time `t` is stored iff its key `lambda (t - t0) + G` exceeds it, which happens with
    /// probability `1 - exp(-exp(lambda (t - t0) - threshold))` (`t0` the time origin, `G`
    /// standard Gumbel). `None` for other policies or a store below its quota.
    pub fn key_threshold(&self) -> Option<f64> {
        match (self.policy, self.quota) {
            (Policy::HalfLife { .. }, Quota::Bounded(c)) if self.len() >= c => self.grid.min_key(),
            _ => None,
        }
    }

    /// The probability that an observation offered at `time_s` is in the store now, the
    /// inverse of its Horvitz-Thompson weight: [`ObservationStore::p`] under
    /// [`Policy::EqualProbability`] and [`Policy::NaiveRecursive`] (for the naive scheme, of
    /// the newest period only), whatever `time_s`; under [`Policy::HalfLife`] with a full
    /// store `1 - exp(-exp(lambda (t - t0) - threshold))` ([`ObservationStore::key_threshold`]),
    /// and 1 below the quota. `O(1)`.
    ///
    /// Under the half-life policy the stored set is a sample drawn with weights `exp(lambda
    /// t)`; weighting a stored observation from `t` by `2^-((t_ref - t) / half-life) / pi(t)`
    /// gives recency-weighted totals, and while `pi` is small that weight is the same for every
    /// observation, `1 / pi(t_ref)`: so the inclusion probability at the newest time stands for
    /// the whole store, as `p` does under the equal-probability policy (see
    /// [`crate::effort`]).
    ///
    /// ```
    /// use grovemap::{Observation, ObservationStore, Policy};
    /// let mut s = ObservationStore::builder()
    ///     .quota(1000)
    ///     .policy(Policy::HalfLife { half_life_s: 1e9 })
    ///     .seed(4)
    ///     .build()?;
    /// for k in 0..100 {
    ///     let batch: Vec<_> = (0..1000)
    ///         .map(|i| Observation::new(i as f64 * 0.01, 0.0, k as f64))
    ///         .collect();
    ///     s.insert_batch(&batch);
    /// }
    /// // Next to no forgetting: about C / offered, as under the equal-probability policy.
    /// let p = s.inclusion_probability(99.0);
    /// assert!((p * 100_000.0 / 1000.0 - 1.0).abs() < 0.15, "{p}");
    /// # Ok::<(), grovemap::Error>(())
    /// ```
    /// (Under a half-life policy a NaN `time_s` gives NaN.)
    pub fn inclusion_probability(&self, time_s: f64) -> f64 {
        match self.policy {
            Policy::HalfLife { .. } => match self.key_threshold() {
                Some(tau) => {
                    let lambda = self.policy.decay_rate().unwrap_or(0.0);
                    let t0 = self.time_origin_s.unwrap_or(0.0);
                    -(-(lambda * (time_s - t0) - tau).exp()).exp_m1()
                }
                None => 1.0,
            },
            _ => self.p,
        }
    }

    /// The latest time stamp among the stored observations, seconds (`None` when empty).
    /// `O(N)`.
    pub fn newest_time(&self) -> Option<f64> {
        self.iter().map(|o| o.time_s).reduce(f64::max)
    }

    /// The stored observations with their forgetting keys (local time frame: `key = lambda
    /// (t - t0) + G`), in [`ObservationStore::iter`] order; empty unless the policy is
    /// [`Policy::HalfLife`].
    pub fn iter_keyed(&self) -> impl Iterator<Item = (Observation, f64)> + '_ {
        self.grid
            .iter()
            .zip(self.grid.keys())
            .map(|(r, k)| (self.to_world(&r), k))
    }

    /// The time origin of the local frame, once known, seconds.
    pub fn time_origin(&self) -> Option<f64> {
        self.time_origin_s
    }

    /// Every stored observation, in a deterministic order (world frame).
    pub fn iter(&self) -> impl Iterator<Item = Observation> + '_ {
        self.grid.iter().map(|r| self.to_world(&r))
    }

    /// Calls `f` for each stored observation inside `rect` (closed). Visits only the index
    /// cells that overlap `rect`.
    pub fn for_each_in_rect(&self, rect: &Rect, mut f: impl FnMut(Observation)) {
        let Some(o) = self.origin else { return };
        let (x0, y0) = (rect.min().x - o.x, rect.min().y - o.y);
        let (x1, y1) = (rect.max().x - o.x, rect.max().y - o.y);
        self.for_each_cell_overlapping(x0, x1, y0, y1, |cell| {
            for r in cell.recs {
                let (x, y) = cell.position(r);
                if x >= x0 && x <= x1 && y >= y0 && y <= y1 {
                    f(self.to_world(&cell.entry(r)));
                }
            }
        });
    }

    /// The stored observations within `radius_m` of `center` (closed disc), in a deterministic
    /// order.
    pub fn within_radius(&self, center: Point2, radius_m: f64) -> Vec<Observation> {
        let mut out = Vec::new();
        let Some(rect) = Rect::around(center, radius_m, radius_m) else {
            return out;
        };
        let r2 = radius_m * radius_m;
        self.for_each_in_rect(&rect, |o| {
            if (o.position - center).norm_squared() <= r2 {
                out.push(o);
            }
        });
        out
    }

    /// Mean and standard deviation of the stored positions per axis,
    /// `((mean_x, mean_y), (sd_x, sd_y))` in the world frame. `O(1)` from running sums.
    /// `None` when fewer than two observations are stored.
    pub fn spread(&self) -> Option<(Point2, (f64, f64))> {
        let n = self.len();
        let o = self.origin?;
        if n < 2 {
            return None;
        }
        let nf = n as f64;
        let m = &self.moments;
        let (mx, my) = (m.sx / nf, m.sy / nf);
        let vx = ((m.sxx - nf * mx * mx) / (nf - 1.0)).max(0.0);
        let vy = ((m.syy - nf * my * my) / (nf - 1.0)).max(0.0);
        Some((Point2::new(mx + o.x, my + o.y), (vx.sqrt(), vy.sqrt())))
    }

    /// Offers one sampling period's observations (Algorithm 1, steps 4-19, in batch form).
    ///
    /// Invalid observations are rejected, counted and reported; the rest are processed:
    /// NaN or infinite values, coordinates beyond [`MAX_WORLD_M`] or times beyond
    /// [`MAX_TIME_S`] in magnitude (checked before the first valid observation fixes the
    /// store's frame), positions farther than [`MAX_OFFSET_M`] from the store's origin and
    /// times farther than [`MAX_TIME_OFFSET_S`] from its time origin. Nothing already stored
    /// is lost because of an invalid observation.
    pub fn insert_batch(&mut self, batch: &[Observation]) -> BatchReport {
        let mut report = BatchReport {
            offered: batch.len(),
            ..BatchReport::default()
        };
        let first_bad = self.first_invalid(batch);
        match first_bad {
            None => self.admit(batch, &mut report),
            Some(first) => {
                let mut valid = std::mem::take(&mut self.scratch);
                valid.clear();
                valid.extend_from_slice(&batch[..first]);
                for (i, o) in batch.iter().enumerate().skip(first) {
                    match self.check(o) {
                        Ok(()) => valid.push(*o),
                        Err(error) => {
                            report.invalid += 1;
                            if report.errors.len() < MAX_REPORTED_ERRORS {
                                report.errors.push(InvalidObservation { index: i, error });
                            }
                        }
                    }
                }
                self.invalid += report.invalid as u64;
                self.admit(&valid, &mut report);
                self.scratch = recycle(valid);
            }
        }
        report
    }

    /// Offers a single observation as its own sampling period.
    ///
    /// Errors: the observation is invalid (see [`ObservationStore::insert_batch`]); the store is
    /// then unchanged but for its count of rejected observations.
    pub fn insert(&mut self, obs: Observation) -> Result<BatchReport> {
        let mut r = self.insert_batch(std::slice::from_ref(&obs));
        match r.errors.pop() {
            Some(e) => Err(e.error),
            None => Ok(r),
        }
    }

    /// The index of the first observation of `batch` that [`ObservationStore::check`] refuses
    /// (fixing the frame origins on the first valid one, as it does). Once both origins are
    /// known the check changes nothing, so the rest of the batch is tested by
    /// [`ObservationStore::is_valid`], the same conditions without building an error: one
    /// call of `check` per observation, with its error values on the stack, was a third of
    /// `grovemap map`'s CPU time on a log with 12,000 looks a scan.
    fn first_invalid(&mut self, batch: &[Observation]) -> Option<usize> {
        let mut i = 0;
        while i < batch.len() && (self.origin.is_none() || self.time_origin_s.is_none()) {
            if self.check(&batch[i]).is_err() {
                return Some(i);
            }
            i += 1;
        }
        let (Some(origin), Some(t0)) = (self.origin, self.time_origin_s) else {
            return None;
        };
        batch[i..]
            .iter()
            .position(|o| !Self::is_valid(o, origin, t0))
            .map(|k| i + k)
    }

    /// Whether [`ObservationStore::check`] accepts `o` in a store whose origins are `origin`
    /// and `t0`: the same bounds (a NaN or an infinity fails every `<=`, so the finiteness
    /// checks are implied).
    #[inline]
    fn is_valid(o: &Observation, origin: Point2, t0: f64) -> bool {
        let (x, y, t) = (o.position.x, o.position.y, o.time_s);
        (x.abs() <= MAX_WORLD_M)
            & (y.abs() <= MAX_WORLD_M)
            & (t.abs() <= MAX_TIME_S)
            & ((x - origin.x).abs() <= MAX_OFFSET_M)
            & ((y - origin.y).abs() <= MAX_OFFSET_M)
            & ((t - t0).abs() <= MAX_TIME_OFFSET_S)
    }

    /// Checks one observation, fixing the frame origins on the first valid one.
    fn check(&mut self, o: &Observation) -> Result<()> {
        let (x, y, t) = (o.position.x, o.position.y, o.time_s);
        crate::error::finite("observation x", x)?;
        crate::error::finite("observation y", y)?;
        crate::error::finite("observation time", t)?;
        for (what, v, limit) in [
            ("observation x", x, MAX_WORLD_M),
            ("observation y", y, MAX_WORLD_M),
            ("observation time", t, MAX_TIME_S),
        ] {
            if v.abs() > limit {
                return Err(Error::OutOfRange {
                    what,
                    value: v,
                    limit,
                });
            }
        }
        let origin = *self
            .origin
            .get_or_insert_with(|| Point2::new(x.round(), y.round()));
        let t0 = *self.time_origin_s.get_or_insert(t.floor());
        for (what, v) in [
            (
                "observation x from the store's origin (its first observation's, rounded)",
                x - origin.x,
            ),
            (
                "observation y from the store's origin (its first observation's, rounded)",
                y - origin.y,
            ),
        ] {
            if v.abs() > MAX_OFFSET_M {
                return Err(Error::OutOfRange {
                    what,
                    value: v,
                    limit: MAX_OFFSET_M,
                });
            }
        }
        if (t - t0).abs() > MAX_TIME_OFFSET_S {
            return Err(Error::OutOfRange {
                what: "observation time from the store's time origin",
                value: t - t0,
                limit: MAX_TIME_OFFSET_S,
            });
        }
        Ok(())
    }

    fn admit(&mut self, valid: &[Observation], report: &mut BatchReport) {
        let n = valid.len();
        if n == 0 {
            return;
        }
        self.offered += n as u64;
        self.periods += 1;
        let Quota::Bounded(c) = self.quota else {
            self.insert_all(valid);
            report.stored = n;
            return;
        };
        let p_test = match self.policy {
            Policy::EqualProbability { .. } => self.p,
            Policy::NaiveRecursive => 1.0,
            Policy::HalfLife { .. } => {
                self.admit_keyed(valid, c, report);
                return;
            }
        };
        // Step 7-13: acceptance-rejection, as a count.
        let accepted = if p_test >= 1.0 {
            n
        } else {
            binomial(&mut self.rng, n, p_test)
        };
        let total = self.grid.len() + accepted;
        if total <= c {
            self.insert_some(valid, accepted);
            report.stored = accepted;
            return;
        }
        // Step 15: keep a uniformly random C-subset of the N + A; draw how many removed are new.
        let removed = total - c;
        let removed_new = hypergeometric(&mut self.rng, total, accepted, removed);
        let removed_old = removed - removed_new;
        if removed_old == 1 && accepted - removed_new == 1 {
            // One old record out, one new in (the common case once p is small, and every
            // period of one observation): one replacement, with the draws of the general path
            // below in the same order, so the same result.
            let rank = draw_rank(&mut self.rng, self.grid.len());
            let i = pick(&mut self.rng, valid.len(), 1).map_or(0, |ix| ix.index(0));
            let r = self.to_record(&valid[i]);
            let old = self.grid.replace(rank, r);
            self.moments.add(self.grid.position(&old), -1.0);
            self.moments.add(self.grid.position(&r), 1.0);
        } else {
            let (q, moments) = (self.grid.quantum(), &mut self.moments);
            self.grid
                .remove_random_many(&mut self.rng, removed_old, |r| {
                    moments.add((decode(r.x, q), decode(r.y, q)), -1.0);
                });
            self.insert_some(valid, accepted - removed_new);
        }
        report.stored = accepted - removed_new;
        report.evicted = removed_old;
        // Step 16: p <- p (C/N)^alpha.
        if let Policy::EqualProbability { alpha } = self.policy {
            self.p *= (c as f64 / total as f64).powf(alpha);
        }
    }

    /// [`Policy::HalfLife`]'s period: a key per observation; those above the current
    /// threshold compete, largest first, with the smallest stored keys.
    fn admit_keyed(&mut self, valid: &[Observation], c: usize, report: &mut BatchReport) {
        let mut cand = std::mem::take(&mut self.candidates);
        cand.clear();
        let threshold = if self.grid.len() >= c {
            self.grid.min_key()
        } else {
            None
        };
        for (i, o) in valid.iter().enumerate() {
            let k = self.draw_key(o.time_s);
            if threshold.is_none_or(|m| k > m) {
                cand.push((k, i as u32));
            }
        }
        if cand.len() > c {
            cand.select_nth_unstable_by(c - 1, |a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
            cand.truncate(c);
        }
        cand.sort_unstable_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        let (mut stored, mut evicted) = (0, 0);
        for &(k, i) in &cand {
            let r = self.to_record(&valid[i as usize]);
            if !self.offer_keyed(r, k, c, &mut evicted) {
                break;
            }
            stored += 1;
        }
        report.stored = stored;
        report.evicted = evicted;
        self.candidates = recycle(cand);
    }

    /// Offers one record with key `k` to a keyed store of quota `c`: it enters while the store
    /// has room, or replaces the smallest stored key if `k` is larger (counted in `evicted`).
    /// Returns whether it entered; offered in decreasing key order, the first refusal means
    /// every later one would be refused too.
    fn offer_keyed(&mut self, r: Entry, k: f64, c: usize, evicted: &mut usize) -> bool {
        if self.grid.len() >= c {
            match self.grid.min_key() {
                Some(m) if k > m => {
                    let (old, _) = self.grid.remove_min();
                    self.moments.add(self.grid.position(&old), -1.0);
                    *evicted += 1;
                }
                _ => return false,
            }
        }
        self.moments.add(self.grid.position(&r), 1.0);
        self.grid.insert_keyed(r, k);
        true
    }

    /// A fresh key `lambda (t - t0) - ln(-ln u)` for an observation at `time_s`,
    /// `u = (m + 1/2) 2^-53` from the top 53 bits `m` of one generator output (in `(0, 1)`).
    fn draw_key(&mut self, time_s: f64) -> f64 {
        use rand::Rng as _;
        let lambda = self.policy.decay_rate().unwrap_or(0.0);
        let t0 = self.time_origin_s.unwrap_or(0.0);
        let u = ((self.rng.next_u64() >> 11) as f64 + 0.5) * (1.0 / (1u64 << 53) as f64);
        lambda * (time_s - t0) - (-u.ln()).ln()
    }

    fn insert_all(&mut self, obs: &[Observation]) {
        if !self.grid.is_keyed() {
            self.insert_records(obs.iter());
            return;
        }
        for o in obs {
            let r = self.to_record(o);
            self.moments.add(self.grid.position(&r), 1.0);
            let k = self.draw_key(o.time_s);
            self.grid.insert_keyed(r, k);
        }
    }

    /// Inserts a uniformly random `m`-subset of `obs` (unkeyed grids).
    fn insert_some(&mut self, obs: &[Observation], m: usize) {
        match pick(&mut self.rng, obs.len(), m) {
            None => self.insert_all(obs),
            Some(picked) => self.insert_records(picked.iter().map(|i| &obs[i])),
        }
    }

    /// Inserts `obs` in order into an unkeyed grid, in one call (one pass for the packed
    /// layout).
    fn insert_records<'a>(&mut self, obs: impl Iterator<Item = &'a Observation>) {
        let rs: Vec<Entry> = obs.map(|o| self.to_record(o)).collect();
        for r in &rs {
            self.moments.add(self.grid.position(r), 1.0);
        }
        self.grid.insert_many(&rs);
    }

    /// The local record of a checked observation: its position in quanta (the index's
    /// [`encode`]), its time in `f32` seconds from the time origin.
    fn to_record(&self, o: &Observation) -> Entry {
        let origin = self.origin.unwrap_or(Point2::origin());
        let t0 = self.time_origin_s.unwrap_or(0.0);
        let q = self.grid.quantum();
        Entry {
            x: encode(o.position.x - origin.x, q),
            y: encode(o.position.y - origin.y, q),
            t: (o.time_s - t0) as f32,
            tag: o.tag.0,
        }
    }

    /// The world observation of a stored record (its position at the centre of its quantum).
    fn to_world(&self, r: &Entry) -> Observation {
        let origin = self.origin.unwrap_or(Point2::origin());
        let t0 = self.time_origin_s.unwrap_or(0.0);
        let (x, y) = self.grid.position(r);
        Observation {
            position: Point2::new(x + origin.x, y + origin.y),
            time_s: f64::from(r.t) + t0,
            tag: Tag(r.tag),
        }
    }

    /// The index, for the estimators in [`crate::kde`].
    pub(crate) fn grid(&self) -> &CellGrid {
        &self.grid
    }

    /// Calls `f` with the records of every index cell that overlaps the local-frame box
    /// `[x0, x1] x [y0, y1]`.
    pub(crate) fn for_each_cell_overlapping(
        &self,
        x0: f64,
        x1: f64,
        y0: f64,
        y1: f64,
        mut f: impl FnMut(CellView<'_>),
    ) {
        let g = &self.grid;
        let lim = MAX_OFFSET_M * 2.0;
        let (i0, i1) = (g.cell_index(x0.max(-lim)), g.cell_index(x1.min(lim)));
        let (j0, j1) = (g.cell_index(y0.max(-lim)), g.cell_index(y1.min(lim)));
        if i1 < i0 || j1 < j0 {
            return;
        }
        g.for_each_in((i0, i1), (j0, j1), |_, cell| f(cell));
    }

    /// Local coordinates of a world point (the origin is the world origin until one is set).
    pub(crate) fn local(&self, p: Point2) -> (f64, f64) {
        let o = self.origin.unwrap_or(Point2::origin());
        (p.x - o.x, p.y - o.y)
    }
}

/// Which `m <= n` of a period's `n` observations enter: `None` for all of them (no draw),
/// otherwise a uniform `m`-subset (one `rand::seq::index::sample`).
fn pick(rng: &mut Xoshiro256PlusPlus, n: usize, m: usize) -> Option<rand::seq::index::IndexVec> {
    (m < n).then(|| rand::seq::index::sample(rng, n, m))
}

/// `Binomial(n, p)` as a count; `p` in `[0, 1]`.
fn binomial(rng: &mut Xoshiro256PlusPlus, n: usize, p: f64) -> usize {
    match Binomial::new(n as u64, p.clamp(0.0, 1.0)) {
        Ok(d) => d.sample(rng) as usize,
        // Unreachable for p in [0, 1]; fall back to the expectation rather than panic.
        Err(_) => (n as f64 * p).round() as usize,
    }
}

/// Successes among `draws` drawn without replacement from `population` holding `successes`.
fn hypergeometric(
    rng: &mut Xoshiro256PlusPlus,
    population: usize,
    successes: usize,
    draws: usize,
) -> usize {
    if successes == 0 || draws == 0 {
        return 0;
    }
    if draws == population {
        return successes;
    }
    match Hypergeometric::new(population as u64, successes as u64, draws as u64) {
        Ok(d) => d.sample(rng) as usize,
        Err(_) => ((draws * successes) as f64 / population as f64).round() as usize,
    }
}
