//! Validity gating of laser returns.

use crate::math::Real;

/// The number type of a range reading: `f32` (as ROS `LaserScan` and most logs hold them) or
/// `f64`. A reading is compared with the sensor's range bounds in its own precision, so a
/// reading that is the maximum range as written (a log's `80.99`, read as `f32`) is at the
/// maximum and dropped, not 2e-6 m below it and kept as a hit.
///
/// ```
/// use grovemap::scan::Reading;
/// assert_eq!(<f32 as Reading>::bound(80.99), f64::from(80.99f32));
/// assert_eq!(<f64 as Reading>::bound(80.99), 80.99);
/// ```
pub trait Reading: Copy + Into<Real> + sealed::Sealed {
    /// `bound` (metres) rounded to this type's precision, as a [`Real`].
    fn bound(bound: Real) -> Real;
}

impl Reading for f32 {
    #[inline]
    fn bound(bound: Real) -> Real {
        // Rounds to nearest; beyond f32's range it becomes infinite, above every reading.
        Real::from(bound as f32)
    }
}

impl Reading for f64 {
    #[inline]
    fn bound(bound: Real) -> Real {
        bound
    }
}

mod sealed {
    pub trait Sealed {}
    impl Sealed for f32 {}
    impl Sealed for f64 {}
}

/// Why a laser return was dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DropReason {
    /// The range is NaN (many drivers' "no return").
    NaN,
    /// The range is `+inf` (ROS REP 117's "no object within range").
    Infinite,
    /// The range is exactly zero (a common "invalid" code).
    Zero,
    /// The range is below the sensor's minimum range: negative ranges, and `-inf` (ROS REP
    /// 117's "an object too close to measure").
    BelowMin,
    /// The range is at or above the sensor's maximum range (a max-range reading is not a hit).
    AtOrAboveMax,
}

impl DropReason {
    /// Every reason, in the order of the checks.
    pub const ALL: [DropReason; 5] = [
        DropReason::NaN,
        DropReason::Infinite,
        DropReason::Zero,
        DropReason::BelowMin,
        DropReason::AtOrAboveMax,
    ];
}

/// How many returns of a scan were dropped, per [`DropReason`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DropCounts {
    /// Ranges that were NaN.
    pub nan: usize,
    /// Ranges that were `+inf` (no object within range).
    pub infinite: usize,
    /// Ranges that were exactly zero.
    pub zero: usize,
    /// Ranges below the minimum range, including negative ones and `-inf` (too close).
    pub below_min: usize,
    /// Ranges at or above the maximum range.
    pub at_or_above_max: usize,
}

impl DropCounts {
    /// The count for one reason.
    pub fn get(&self, reason: DropReason) -> usize {
        match reason {
            DropReason::NaN => self.nan,
            DropReason::Infinite => self.infinite,
            DropReason::Zero => self.zero,
            DropReason::BelowMin => self.below_min,
            DropReason::AtOrAboveMax => self.at_or_above_max,
        }
    }

    /// All dropped returns.
    pub fn total(&self) -> usize {
        self.nan + self.infinite + self.zero + self.below_min + self.at_or_above_max
    }

    /// Counts one more drop for `reason`.
    pub fn add(&mut self, reason: DropReason) {
        match reason {
            DropReason::NaN => self.nan += 1,
            DropReason::Infinite => self.infinite += 1,
            DropReason::Zero => self.zero += 1,
            DropReason::BelowMin => self.below_min += 1,
            DropReason::AtOrAboveMax => self.at_or_above_max += 1,
        }
    }
}

/// Checks one range against `[range_min_m, range_max_m)`: the range itself if valid, else why
/// not (checked in the order of [`DropReason::ALL`]).
#[inline]
pub(crate) fn gate(
    range_m: Real,
    range_min_m: Real,
    range_max_m: Real,
) -> Result<Real, DropReason> {
    // The common case first; NaN fails every comparison.
    if range_m >= range_min_m && range_m < range_max_m && range_m != 0.0 {
        return Ok(range_m);
    }
    Err(if range_m.is_nan() {
        DropReason::NaN
    } else if range_m == Real::INFINITY {
        DropReason::Infinite
    } else if range_m == 0.0 {
        DropReason::Zero
    } else if range_m < range_min_m {
        DropReason::BelowMin
    } else {
        DropReason::AtOrAboveMax
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_reason_is_detected_in_order() {
        let (lo, hi) = (0.1, 30.0);
        assert_eq!(gate(5.0, lo, hi), Ok(5.0));
        assert_eq!(gate(0.1, lo, hi), Ok(0.1));
        assert_eq!(gate(Real::NAN, lo, hi), Err(DropReason::NaN));
        assert_eq!(gate(Real::INFINITY, lo, hi), Err(DropReason::Infinite));
        // REP 117: -inf is an object too close to measure, not "nothing within range".
        assert_eq!(gate(Real::NEG_INFINITY, lo, hi), Err(DropReason::BelowMin));
        assert_eq!(gate(0.0, lo, hi), Err(DropReason::Zero));
        assert_eq!(gate(-0.0, lo, hi), Err(DropReason::Zero));
        assert_eq!(gate(0.05, lo, hi), Err(DropReason::BelowMin));
        assert_eq!(gate(-1.0, lo, hi), Err(DropReason::BelowMin));
        assert_eq!(gate(30.0, lo, hi), Err(DropReason::AtOrAboveMax));
        assert_eq!(gate(31.0, lo, hi), Err(DropReason::AtOrAboveMax));
        // With no minimum range, zero is still dropped as zero.
        assert_eq!(gate(0.0, 0.0, hi), Err(DropReason::Zero));
    }

    #[test]
    fn counts_add_up() {
        let mut c = DropCounts::default();
        for (i, r) in DropReason::ALL.into_iter().enumerate() {
            for _ in 0..=i {
                c.add(r);
            }
        }
        for (i, r) in DropReason::ALL.into_iter().enumerate() {
            assert_eq!(c.get(r), i + 1);
        }
        assert_eq!(c.total(), 15);
    }
}
