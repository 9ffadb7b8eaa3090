//! Merging two stores (two robots, or two days) into one that keeps equal probability.

use super::{ObservationStore, Policy, Quota, binomial};
use crate::error::{Error, Result};
use crate::math::Point2;

/// What [`ObservationStore::merge_from`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MergeReport {
    /// Observations of `self` removed by thinning to the common `p`.
    pub thinned_self: usize,
    /// Observations of the other store taken after its thinning.
    pub taken_other: usize,
    /// Observations removed afterwards to fit the quota.
    pub evicted: usize,
    /// The merged store's `p`.
    pub p: f64,
}

impl ObservationStore {
    /// Merges `other` into `self` so that every observation offered to either store has the
    /// same probability of being in the result.
    ///
    /// The rule: each store holds each of its offered observations with probability `p_a` and
    /// `p_b`. With `p = min(p_a, p_b)`, the store with the larger `p` is thinned first, keeping
    /// each of its observations with probability `p / p_max` (a `Binomial` count, then a
    /// uniformly random subset), so every observation of both is present with probability `p`.
    /// The union is then subsampled to `self`'s quota `C` like an overflowing period:
    /// `p <- p (C / N)^alpha` with `self`'s `alpha`. Offered and rejected counts add up.
    /// `other`'s observations are re-expressed in `self`'s local frame.
    ///
    /// Cost: `O(N_other + (removed + taken) log B)`.
    ///
    /// # Under [`Policy::HalfLife`]
    ///
    /// Both stores must have the same half-life. Every stored observation keeps its key
    /// (re-expressed in `self`'s time frame: `k + lambda (t0_other - t0_self)`), and `self`
    /// keeps the `C` largest keys of the union. Because the top `C` of a union is the top `C`
    /// of the union of the parts' top `C`s, the result is exactly the store that one store
    /// would hold had it been offered both streams with the same keys, as long as `other`'s
    /// quota is at least `self`'s (or unbounded); with a smaller quota on `other` it is the
    /// top `C` of what `other` kept. No random numbers are drawn. Cost
    /// `O(N_other log N_other + k (s + log B))`.
    ///
    /// Errors, with `self` unchanged: either store uses [`Policy::NaiveRecursive`] (its
    /// observations have no common inclusion probability); one store uses
    /// [`Policy::HalfLife`] and the other does not, or their half-lives differ
    /// ([`Error::PolicyMismatch`]); an observation of `other` lies farther than
    /// [`super::MAX_OFFSET_M`] from `self`'s origin.
    ///
    /// ```
    /// use grovemap::{Observation, ObservationStore};
    /// let mut day1 = ObservationStore::builder().quota(50).seed(1).build()?;
    /// let mut day2 = ObservationStore::builder().quota(50).seed(2).build()?;
    /// for t in 0..100 {
    ///     day1.insert(Observation::new(t as f64 * 0.1, 0.0, t as f64))?;
    ///     day2.insert(Observation::new(0.0, t as f64 * 0.1, t as f64))?;
    /// }
    /// day1.merge_from(&day2)?;
    /// assert_eq!(day1.len(), 50);
    /// assert_eq!(day1.offered(), 200);
    /// # Ok::<(), grovemap::Error>(())
    /// ```
    pub fn merge_from(&mut self, other: &ObservationStore) -> Result<MergeReport> {
        let alpha = match (self.policy, other.policy) {
            (Policy::EqualProbability { alpha }, Policy::EqualProbability { .. }) => Some(alpha),
            (Policy::HalfLife { half_life_s: a }, Policy::HalfLife { half_life_s: b })
                if a == b =>
            {
                None
            }
            (Policy::NaiveRecursive, _) | (_, Policy::NaiveRecursive) => {
                return Err(Error::IncompatibleStores {
                    reason: "the naive recursive policy has no common inclusion probability",
                });
            }
            (this, other) => return Err(Error::PolicyMismatch { this, other }),
        };
        if self.origin.is_none() {
            self.origin = other.origin;
            self.time_origin_s = other.time_origin_s;
        }
        if self.time_origin_s.is_none() {
            self.time_origin_s = other.time_origin_s;
        }
        // Check that all of `other` fits our frame before touching anything (the RNG included).
        for o in other.iter() {
            let (x, y) = self.local(o.position);
            for (what, v) in [("merged observation x", x), ("merged observation y", y)] {
                if v.abs() > super::MAX_OFFSET_M {
                    return Err(Error::OutOfRange {
                        what,
                        value: v,
                        limit: super::MAX_OFFSET_M,
                    });
                }
            }
            let dt = o.time_s - self.time_origin_s.unwrap_or(0.0);
            if dt.abs() > super::MAX_TIME_OFFSET_S {
                return Err(Error::OutOfRange {
                    what: "merged observation time from the store's time origin",
                    value: dt,
                    limit: super::MAX_TIME_OFFSET_S,
                });
            }
        }
        let Some(alpha) = alpha else {
            return Ok(self.merge_keyed(other));
        };
        let p = self.p.min(other.p);
        let keep_other = if other.p > p {
            binomial(&mut self.rng, other.len(), p / other.p)
        } else {
            other.len()
        };
        let ranks = rand::seq::index::sample(&mut self.rng, other.len(), keep_other);
        let taken: Vec<_> = ranks
            .into_iter()
            .map(|rank| other.to_world(&other.grid.get(rank)))
            .collect();
        // Thin self to the common p.
        let mut thinned_self = 0;
        if self.p > p {
            let n_self = self.len();
            let keep = binomial(&mut self.rng, n_self, p / self.p);
            thinned_self = self.len() - keep;
            for _ in 0..thinned_self {
                let r = self.grid.remove_random(&mut self.rng);
                self.moments.add(self.grid.position(&r), -1.0);
            }
        }
        self.p = p;
        self.offered += other.offered;
        self.invalid += other.invalid;
        self.periods += other.periods;
        let mut evicted = 0;
        let total = self.len() + taken.len();
        match self.quota {
            Quota::Bounded(c) if total > c => {
                // A uniform C-subset of the union, without ever holding more than C (the
                // packed index of small quotas is sized for C): how many of the dropped are
                // `other`'s, then that many of its taken ones and the rest of ours.
                evicted = total - c;
                let dropped_taken =
                    super::hypergeometric(&mut self.rng, total, taken.len(), evicted);
                for _ in 0..evicted - dropped_taken {
                    let r = self.grid.remove_random(&mut self.rng);
                    self.moments.add(self.grid.position(&r), -1.0);
                }
                self.insert_some(&taken, taken.len() - dropped_taken);
                self.p *= (c as f64 / total as f64).powf(alpha);
            }
            _ => self.insert_all(&taken),
        }
        Ok(MergeReport {
            thinned_self,
            taken_other: taken.len(),
            evicted,
            p: self.p,
        })
    }

    /// The half-life merge (policies and frame already checked).
    fn merge_keyed(&mut self, other: &ObservationStore) -> MergeReport {
        let lambda = self.policy.decay_rate().unwrap_or(0.0);
        let shift =
            lambda * (other.time_origin_s.unwrap_or(0.0) - self.time_origin_s.unwrap_or(0.0));
        let mut theirs: Vec<(f64, usize)> = other
            .grid
            .keys()
            .enumerate()
            .map(|(i, k)| (k + shift, i))
            .collect();
        let c = self.quota.limit().unwrap_or(usize::MAX);
        // Only the top C of `other` can enter; offer them largest first.
        if theirs.len() > c {
            theirs.select_nth_unstable_by(c - 1, |a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
            theirs.truncate(c);
        }
        theirs.sort_unstable_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        let (mut taken, mut evicted) = (0, 0);
        for &(k, i) in &theirs {
            let o = other.to_world(&other.grid.get(i));
            let r = self.to_record(&o);
            if !self.offer_keyed(r, k, c, &mut evicted) {
                break;
            }
            taken += 1;
        }
        self.offered += other.offered;
        self.invalid += other.invalid;
        self.periods += other.periods;
        MergeReport {
            thinned_self: 0,
            taken_other: taken,
            evicted,
            p: self.p,
        }
    }

    /// Whether a world point would be accepted in this store's frame.
    pub fn fits_frame(&self, p: Point2) -> bool {
        let (x, y) = self.local(p);
        x.abs() <= super::MAX_OFFSET_M && y.abs() <= super::MAX_OFFSET_M
    }
}
