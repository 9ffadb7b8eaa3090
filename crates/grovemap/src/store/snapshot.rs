//! A plain-data copy of a store's whole state, and the store rebuilt from it.

use super::{MAX_OFFSET_M, Moments, ObservationStore, Policy, Quota, StoreBuilder};
use crate::error::{Error, Result};
use crate::index::{Entry, decode, encode};
use crate::math::Point2;
use crate::rng::Xoshiro256PlusPlus;

/// Everything an [`ObservationStore`] is, as plain numbers and columns: what a map file holds.
///
/// [`ObservationStore::from_snapshot`] of [`ObservationStore::snapshot`] gives a store that is
/// indistinguishable from the original: the same stored observations in the same order, the
/// same `p`, counters and random generator state, and the same index layout (it is a function
/// of the record order; see the index's canonical layout), so inserting the same batches into
/// both gives bit-identical stores. Only [`ObservationStore::memory_bytes`] may differ a little
/// (spare vector capacity depends on the history).
///
/// The records are columns in the store's deterministic order ([`ObservationStore::iter`]),
/// in the store's local frame: the positions exactly as stored, `x_q[i]`, `y_q[i]` integer
/// quanta of [`StoreSnapshot::quantum_m`] (`cell_m / 65536`) from [`StoreSnapshot::origin`]
/// (the position is the quantum's centre, `(x_q + 1/2) quantum`; see
/// [`StoreSnapshot::position_m`]), `t_s[i]` seconds from [`StoreSnapshot::time_origin_s`];
/// under [`Policy::HalfLife`] also the forgetting key `key[i]` of each record.
///
/// ```
/// use grovemap::{Observation, ObservationStore};
/// let mut a = ObservationStore::builder().quota(20).seed(3).build()?;
/// for i in 0..100 {
///     a.insert(Observation::new(i as f64 * 0.1, 1.0, i as f64))?;
/// }
/// let mut b = ObservationStore::from_snapshot(&a.snapshot())?;
/// for i in 100..200 {
///     a.insert(Observation::new(i as f64 * 0.1, 1.0, i as f64))?;
///     b.insert(Observation::new(i as f64 * 0.1, 1.0, i as f64))?;
/// }
/// assert_eq!(a.snapshot(), b.snapshot());
/// # Ok::<(), grovemap::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct StoreSnapshot {
    /// The quota `C`.
    pub quota: Quota,
    /// The subsampling policy (with `alpha`).
    pub policy: Policy,
    /// Cell side of the spatial index, metres.
    pub cell_m: f64,
    /// Origin of the local frame (world frame, metres), once known.
    pub origin: Option<Point2>,
    /// Time origin, seconds, once known.
    pub time_origin_s: Option<f64>,
    /// The acceptance probability `p`.
    pub p: f64,
    /// Valid observations ever offered ([`ObservationStore::offered`]).
    pub offered: u64,
    /// Observations ever rejected as invalid ([`ObservationStore::rejected_invalid`]).
    pub rejected_invalid: u64,
    /// Sampling periods processed ([`ObservationStore::periods`]).
    pub periods: u64,
    /// The seed the store was built with.
    pub seed: u64,
    /// The random generator's state ([`Xoshiro256PlusPlus::state`]).
    pub rng_state: [u64; 4],
    /// The running sums `[sum x, sum y, sum x^2, sum y^2]` of the local coordinates behind
    /// [`ObservationStore::spread`]. Saved rather than recomputed because a recomputed sum
    /// differs from the running one in its last bits, which would change a Scott bandwidth.
    /// Checked on restore against the records' own sums, within the rounding that the
    /// running sums can have gathered (see [`ObservationStore::from_snapshot`]).
    pub moment_sums: [f64; 4],
    /// Local x of each record, quanta of [`StoreSnapshot::quantum_m`] from the origin.
    pub x_q: Vec<i64>,
    /// Local y of each record, quanta of [`StoreSnapshot::quantum_m`] from the origin.
    pub y_q: Vec<i64>,
    /// Time of each record, seconds from the time origin.
    pub t_s: Vec<f32>,
    /// Tag of each record.
    pub tag: Vec<u16>,
    /// Forgetting key of each record under [`Policy::HalfLife`] (`lambda t + G` in the local
    /// time frame; see [`ObservationStore::iter_keyed`]); empty under the other policies.
    pub key: Vec<f64>,
}

impl StoreSnapshot {
    /// Number of records.
    pub fn len(&self) -> usize {
        self.x_q.len()
    }

    /// Whether there are no records.
    pub fn is_empty(&self) -> bool {
        self.x_q.is_empty()
    }

    /// The position quantum, metres: `cell_m / 65536`.
    pub fn quantum_m(&self) -> f64 {
        self.cell_m / crate::index::QUANTA_PER_CELL
    }

    /// The local position of record `i`, metres from the origin: the centre of its quantum,
    /// `((x_q + 1/2) quantum, (y_q + 1/2) quantum)`, as the store reads it.
    ///
    /// Panics if `i >= len()` (a logic error of the caller).
    pub fn position_m(&self, i: usize) -> (f64, f64) {
        let q = self.quantum_m();
        (decode(self.x_q[i], q), decode(self.y_q[i], q))
    }

    /// The quantum holding local coordinate `v` (metres from the origin, finite):
    /// `floor(v / quantum)`, exactly as the store quantises a position it is given, so a reader
    /// of positions in metres (an older map file, say) fills `x_q`, `y_q` as an insertion would.
    pub fn quantum_index(&self, v: f64) -> i64 {
        encode(v, self.quantum_m())
    }
}

fn invalid(what: &'static str, index: Option<usize>, problem: String) -> Error {
    Error::InvalidSnapshot {
        what,
        index,
        problem,
    }
}

impl ObservationStore {
    /// A plain-data copy of the store's whole state. `O(N)`.
    pub fn snapshot(&self) -> StoreSnapshot {
        let n = self.len();
        let (mut x_q, mut y_q) = (Vec::with_capacity(n), Vec::with_capacity(n));
        let (mut t_s, mut tag) = (Vec::with_capacity(n), Vec::with_capacity(n));
        for r in self.grid.iter() {
            x_q.push(r.x);
            y_q.push(r.y);
            t_s.push(r.t);
            tag.push(r.tag);
        }
        let m = &self.moments;
        let key = self.grid.keys().collect();
        StoreSnapshot {
            quota: self.quota,
            policy: self.policy,
            cell_m: self.grid.cell_m(),
            origin: self.origin,
            time_origin_s: self.time_origin_s,
            p: self.p,
            offered: self.offered,
            rejected_invalid: self.invalid,
            periods: self.periods,
            seed: self.seed,
            rng_state: self.rng.state(),
            moment_sums: [m.sx, m.sy, m.sxx, m.syy],
            x_q,
            y_q,
            t_s,
            tag,
            key,
        }
    }

    /// The store a [`StoreSnapshot`] describes, after checking it. `O(N log B)`.
    ///
    /// Errors ([`Error::InvalidSnapshot`] or [`Error::LengthMismatch`]): columns of different
    /// lengths; settings a [`StoreBuilder`] would refuse (quota 0, a bad `alpha` or cell size,
    /// an origin beyond [`super::MAX_WORLD_M`]); `p` outside `(0, 1]` (or not 1 under the naive
    /// or half-life policy); more than 2^53 observations offered, or some offered in no period; more
    /// records than the quota, than were offered, or than the index can count; more periods
    /// than offered observations; records without an origin; a record position (in quanta) that
    /// lies farther than [`MAX_OFFSET_M`] from the origin; a NaN time (an infinite
    /// one is allowed: a time stamp far from the time origin overflows `f32` when stored);
    /// the all-zero generator state; a non-finite moment sum; under [`Policy::HalfLife`], a
    /// key column of another length than the records or a non-finite key (and `p != 1`); under
    /// the other policies, a non-empty key column.
    pub fn from_snapshot(s: &StoreSnapshot) -> Result<Self> {
        let n = s.x_q.len();
        for (what, got) in [
            ("snapshot column y", s.y_q.len()),
            ("snapshot column t", s.t_s.len()),
            ("snapshot column tag", s.tag.len()),
        ] {
            if got != n {
                return Err(Error::LengthMismatch {
                    what,
                    expected: n,
                    got,
                });
            }
        }
        let keyed = matches!(s.policy, Policy::HalfLife { .. });
        let expected_keys = if keyed { n } else { 0 };
        if s.key.len() != expected_keys {
            return Err(Error::LengthMismatch {
                what: "snapshot column key",
                expected: expected_keys,
                got: s.key.len(),
            });
        }
        let builder = StoreBuilder {
            quota: s.quota,
            policy: s.policy,
            seed: s.seed,
            cell_m: s.cell_m,
            origin: s.origin,
            time_origin_s: s.time_origin_s,
        };
        let mut store = builder
            .build()
            .map_err(|e| invalid("settings", None, e.to_string()))?;
        // p > 0: one update multiplies p by at least N^-10 (alpha <= 10), so no run reaches 0.
        if !(s.p.is_finite() && s.p > 0.0 && s.p <= 1.0) {
            return Err(invalid("p", None, format!("{} is not in (0, 1]", s.p)));
        }
        // Counts no run reaches: more than 2^53 observations (not even exact in f64).
        const MAX_COUNT: u64 = 1 << 53;
        if s.offered.saturating_add(s.rejected_invalid) > MAX_COUNT {
            return Err(invalid(
                "offered",
                None,
                format!(
                    "{} offered and {} rejected: more than the 2^53 observations any run offers",
                    s.offered, s.rejected_invalid
                ),
            ));
        }
        if s.offered > 0 && s.periods == 0 {
            return Err(invalid(
                "periods",
                None,
                format!(
                    "{} observations offered in no sampling period (each batch is one)",
                    s.offered
                ),
            ));
        }
        if matches!(s.policy, Policy::NaiveRecursive | Policy::HalfLife { .. }) && s.p != 1.0 {
            return Err(invalid(
                "p",
                None,
                format!("{} under the {} policy, which keeps p = 1", s.p, s.policy),
            ));
        }
        let limit = s.quota.limit().unwrap_or(u32::MAX as usize / 2);
        if n > limit {
            return Err(invalid(
                "records",
                None,
                format!("{n} records exceed the limit of {limit}"),
            ));
        }
        if n as u64 > s.offered {
            return Err(invalid(
                "records",
                None,
                format!("{n} records but only {} offered", s.offered),
            ));
        }
        if s.periods > s.offered {
            return Err(invalid(
                "periods",
                None,
                format!("{} periods but only {} offered", s.periods, s.offered),
            ));
        }
        if n > 0 && (s.origin.is_none() || s.time_origin_s.is_none()) {
            return Err(invalid(
                "origin",
                None,
                format!("{n} records but no origin (space and time) of their frame"),
            ));
        }
        if let Some(k) = s.moment_sums.iter().position(|v| !v.is_finite()) {
            return Err(invalid(
                "moment sums",
                None,
                format!("entry {k} is {}", s.moment_sums[k]),
            ));
        }
        for i in 0..n {
            let (x, y) = s.position_m(i);
            for (what, q, v) in [("record x", s.x_q[i], x), ("record y", s.y_q[i], y)] {
                if v.abs() > MAX_OFFSET_M {
                    return Err(invalid(
                        what,
                        Some(i),
                        format!("{q} quanta ({v} m) is not an offset within {MAX_OFFSET_M} m"),
                    ));
                }
            }
            if s.t_s[i].is_nan() {
                return Err(invalid("record t", Some(i), "NaN".to_owned()));
            }
            if keyed && !s.key[i].is_finite() {
                return Err(invalid(
                    "record key",
                    Some(i),
                    format!("{} is not finite", s.key[i]),
                ));
            }
        }
        store.rng = Xoshiro256PlusPlus::from_state(s.rng_state)
            .map_err(|e| invalid("random generator state", None, e.to_string()))?;
        store.p = s.p;
        store.offered = s.offered;
        store.invalid = s.rejected_invalid;
        store.periods = s.periods;
        for i in 0..n {
            let r = Entry {
                x: s.x_q[i],
                y: s.y_q[i],
                t: s.t_s[i],
                tag: s.tag[i],
            };
            if keyed {
                store.grid.insert_keyed(r, s.key[i]);
            } else {
                store.grid.insert(r);
            }
        }
        // The running sums differ from the records' own by rounding only: each of the at most
        // 2 x offered additions and removals errs by at most eps times a partial sum, and a
        // partial sum is at most (observations offered) x MAX_OFFSET_M (squared for the
        // second moments; no store holds more than it was offered); four times that bound is
        // allowed. Loose for long runs, it still refuses sums no run could have gathered.
        // The sums are of the positions as offered, the records of their quanta: each record
        // adds up to half a quantum q (to a square, |x| q + q^2 / 4).
        let [sx, sy, sxx, syy] = s.moment_sums;
        let held = s.offered.max(n as u64) as f64;
        let ops = 2.0 * held;
        let q = s.quantum_m();
        let (mut ex, mut ey, mut exx, mut eyy) = (0.0, 0.0, 0.0, 0.0);
        let (mut qx, mut qy) = (0.0, 0.0);
        for i in 0..n {
            let (x, y) = s.position_m(i);
            (ex, ey, exx, eyy) = (ex + x, ey + y, exx + x * x, eyy + y * y);
            qx += x.abs() * q + 0.25 * q * q;
            qy += y.abs() * q + 0.25 * q * q;
        }
        let half = 0.5 * q * n as f64;
        for (k, (got, own, m, quanta)) in [
            (sx, ex, MAX_OFFSET_M, half),
            (sy, ey, MAX_OFFSET_M, half),
            (sxx, exx, MAX_OFFSET_M * MAX_OFFSET_M, qx),
            (syy, eyy, MAX_OFFSET_M * MAX_OFFSET_M, qy),
        ]
        .into_iter()
        .enumerate()
        {
            let bound = 4.0 * (f64::EPSILON * (ops + 1.0) * held * m + quanta);
            if (got - own).abs() > bound {
                return Err(invalid(
                    "moment sums",
                    None,
                    format!(
                        "entry {k} is {got}, but the records sum to {own} (rounding allows {bound:e})"
                    ),
                ));
            }
        }
        store.moments = Moments { sx, sy, sxx, syy };
        Ok(store)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::store::Observation;

    #[test]
    fn the_restored_index_has_the_same_layout_after_churn() {
        let mut s = ObservationStore::builder()
            .quota(300)
            .cell_size(0.25)
            .seed(5)
            .build()
            .unwrap();
        for k in 0..200 {
            let batch: Vec<_> = (0..40)
                .map(|i| {
                    let u = (k * 40 + i) as f64;
                    Observation::new((u * 0.731) % 20.0, (u * 0.377) % 9.0, u)
                })
                .collect();
            s.insert_batch(&batch);
        }
        let r = ObservationStore::from_snapshot(&s.snapshot()).unwrap();
        assert_eq!(s.grid.layout(), r.grid.layout());
        assert_eq!(s.grid.live_cells(), r.grid.live_cells());
    }
}
