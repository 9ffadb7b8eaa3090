//! The error type of the core library.

/// Everything that can go wrong in the core library.
///
/// Each variant says what was wrong and with which value, so that a caller can print it once
/// and a user can fix the input.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A coordinate, time stamp or query value was NaN or infinite.
    #[error("{what} is {}, expected a finite number", num(*.value))]
    NonFinite {
        /// Which quantity (for example `"observation x"`).
        what: &'static str,
        /// The offending value.
        value: f64,
    },
    /// One scan's free beams would make more looks than [`crate::effort::MAX_LOOKS_PER_SCAN`]
    /// (a maximum range far beyond any laser's, or a very dense `looks_per_m`): refused before
    /// any is drawn, so one scan cannot take unbounded memory.
    #[error(
        "one scan's free beams add up to {} m, which at {looks_per_m} looks per metre would be {} looks, more than the {limit} one scan may make: lower the looks per metre or the maximum range, or record no looks",
        num(*.free_m),
        num(*.free_m * *.looks_per_m)
    )]
    TooManyLooks {
        /// Total free beam length of the scan, metres.
        free_m: f64,
        /// The configured looks per metre.
        looks_per_m: f64,
        /// [`crate::effort::MAX_LOOKS_PER_SCAN`].
        limit: usize,
    },
    /// A layer of effort, presence or confidence was asked of a map that records no looks.
    #[error(
        "the map records no observation effort (no store of looks): only the hits layer is available"
    )]
    NoLooks,
    /// A value was finite but outside the range the library can represent faithfully.
    #[error("{what} is {}, outside the supported range [-{}, {}]", num(*.value), num(*.limit), num(*.limit))]
    OutOfRange {
        /// Which quantity.
        what: &'static str,
        /// The offending value.
        value: f64,
        /// The largest supported magnitude.
        limit: f64,
    },
    /// A construction parameter was invalid.
    #[error("parameter `{name}` is {}, expected {expected}", num(*.value))]
    InvalidParameter {
        /// The parameter's name, as in the builder method.
        name: &'static str,
        /// The offending value.
        value: f64,
        /// What a valid value looks like.
        expected: &'static str,
    },
    /// An operation needs more stored observations than there are.
    #[error("{what} needs at least {needed} stored observations, the store has {got}")]
    TooFewObservations {
        /// The operation.
        what: &'static str,
        /// How many it needs.
        needed: usize,
        /// How many there are.
        got: usize,
    },
    /// The stored observations have zero spread along an axis, so no bandwidth can be derived
    /// from them.
    #[error("the stored observations have zero spread along {axis}; give a bandwidth explicitly")]
    ZeroSpread {
        /// `"x"` or `"y"`.
        axis: &'static str,
    },
    /// Botev's diffusion bandwidth selector (`kde2d`) found no root of its fixed-point
    /// equation, or met a non-finite value on the way.
    #[error("kde2d bandwidth selection failed: {reason} (at t = {t})")]
    BandwidthNotFound {
        /// What went wrong.
        reason: &'static str,
        /// The diffusion time (unit-square time) where it went wrong.
        t: f64,
    },
    /// Two stores cannot be merged.
    #[error("cannot merge these stores: {reason}")]
    IncompatibleStores {
        /// Why not.
        reason: &'static str,
    },
    /// Two stores with different forgetting policies cannot be merged exactly.
    #[error(
        "cannot merge a store under {other} into one under {this}: the policies must be the same (a half-life store merges only with one of the same half-life)"
    )]
    PolicyMismatch {
        /// The policy of the store merged into.
        this: crate::Policy,
        /// The policy of the store merged from.
        other: crate::Policy,
    },
    /// Two inputs that must have the same length do not.
    #[error("{what} has {got} entries, expected {expected}")]
    LengthMismatch {
        /// Which input (for example `"scan ranges"`).
        what: &'static str,
        /// The length it must have.
        expected: usize,
        /// The length it has.
        got: usize,
    },
    /// An input that must not be empty is.
    #[error("{what} is empty")]
    Empty {
        /// Which input (for example `"scan ranges"`).
        what: &'static str,
    },
    /// An index does not name an element of a collection.
    #[error("{what} {index} is out of range, there are {len}")]
    IndexOutOfRange {
        /// Which kind of index (for example `"grove row"`).
        what: &'static str,
        /// The offending index.
        index: usize,
        /// How many elements there are.
        len: usize,
    },
    /// A [`crate::store::StoreSnapshot`] cannot be restored: a value is out of range or two
    /// values contradict each other.
    #[error("invalid store snapshot: {what}{}: {problem}", at_index(*.index))]
    InvalidSnapshot {
        /// Which field (for example `"record x"` or `"p"`).
        what: &'static str,
        /// For a per-record field, the record's position in the snapshot.
        index: Option<usize>,
        /// What is wrong with it.
        problem: String,
    },
    /// The SLAM filter's state became non-finite or a variance negative: the filter has
    /// diverged and should be restarted.
    #[error("the SLAM filter diverged at scan {scan}: {what}")]
    FilterDiverged {
        /// What was found (for example `"non-finite state mean"`).
        what: &'static str,
        /// The 0-based count of updates when it was found.
        scan: u64,
    },
    /// A prior map with more trees than the SLAM filter may hold as landmarks
    /// ([`crate::slam::SlamConfig::max_landmarks`]): EKF-SLAM keeps a dense covariance over
    /// every landmark, so memory grows with the square of their number and each scan's work
    /// with it.
    #[error(
        "the prior map has {trees} trees, more than the SLAM filter's {limit} landmarks \
         (max_landmarks): its dense covariance would take {} MiB and every scan work of that \
         order; give a grove of the part the robot drives, or map without SLAM",
        ((2 * *.trees + 3).pow(2) * 8) >> 20
    )]
    TooManyLandmarks {
        /// Trees in the prior map.
        trees: usize,
        /// The filter's limit.
        limit: usize,
    },
}

/// A value as people read it: plain from 1e-4 to 1e15 (`0.3`, `1000`), in exponent form
/// beyond (`1e-19`, `1e300`), rather than hundreds of digits.
fn num(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 || !v.is_finite() || (1e-4..1e15).contains(&a) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

fn at_index(index: Option<usize>) -> String {
    index.map_or_else(String::new, |i| format!(" of record {i}"))
}

/// Shorthand for results of the core library.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Returns `Ok(v)` if `v` is finite, else [`Error::NonFinite`] naming `what`.
pub(crate) fn finite(what: &'static str, v: f64) -> Result<f64> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(Error::NonFinite { what, value: v })
    }
}

/// `Ok(())` if every coordinate of `points` is finite, else the error [`finite`] gives for the
/// first one that is not (`"point x"` or `"point y"`). One branch-free pass that the compiler
/// vectorises; the offender is looked up only on failure (value by value with an early return,
/// the check cost kde2d a pass of 10^5 branches twice).
pub(crate) fn finite_points(points: &[crate::Point2]) -> Result<()> {
    let ok = points.chunks(64).all(|c| {
        c.iter()
            .fold(true, |ok, p| ok & p.x.is_finite() & p.y.is_finite())
    });
    if !ok {
        for p in points {
            finite("point x", p.x)?;
            finite("point y", p.y)?;
        }
    }
    Ok(())
}

/// Returns `Ok(v)` if `v` is a positive finite number, else [`Error::InvalidParameter`].
pub(crate) fn positive(name: &'static str, v: f64) -> Result<f64> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(Error::InvalidParameter {
            name,
            value: v,
            expected: "a positive finite number",
        })
    }
}
