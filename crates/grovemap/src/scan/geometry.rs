//! Beam directions, range limits and mounting of a laser scanner: ranges to world points.

use super::gate::{DropCounts, DropReason, gate};
use super::{BeamPoint, ScanPoints};
use crate::error::{Error, Result, finite};
use crate::math::{Point2, Pose2, Real};

/// How the bearings of a scanner are measured, in the sensor frame.
///
/// Both are counter-clockwise; they differ by a quarter turn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BearingConvention {
    /// The paper's (Section 4, Fig. 3): bearing 0 is the sensor's right, `pi/2` straight ahead,
    /// `pi` its left; a return at range `d` and bearing `b` from pose `(x, y, theta)` is
    /// `(x, y) + d (cos(b + theta - pi/2), sin(b + theta - pi/2))`.
    Paper,
    /// ROS `sensor_msgs/LaserScan` (REP 103): angle 0 is straight ahead (the sensor's +x),
    /// counter-clockwise positive; beam `i` is at `angle_min + i * angle_increment`.
    Ros,
}

impl BearingConvention {
    /// The angle from the sensor's forward axis (counter-clockwise) of a bearing given in this
    /// convention, radians.
    pub fn to_forward_angle_rad(self, bearing_rad: Real) -> Real {
        match self {
            BearingConvention::Paper => bearing_rad - std::f64::consts::FRAC_PI_2,
            BearingConvention::Ros => bearing_rad,
        }
    }
}

/// The fixed geometry of a laser scanner: the direction of every beam, the valid range
/// interval `[range_min_m, range_max_m)` and where the sensor sits on the robot.
///
/// Built once per sensor (or per change of `LaserScan` metadata); `O(beams)` trigonometry at
/// construction, none per scan. A return at range `d` of beam `i` from robot pose `x_t` is the
/// world point `x_t ∘ (m + d u_i)`, where `m` is the mounting position and `u_i` the unit vector
/// of beam `i` in the robot frame (mounting yaw included): the paper's `Omega_t` (Section 4)
/// when the mounting is the identity and the convention is [`BearingConvention::Paper`].
///
/// ```
/// use grovemap::{Point2, Pose2, ScanGeometry, ScanPoints};
/// // A ROS scanner mounted 0.3 m ahead of the robot centre, beams at -90, 0 and +90 degrees.
/// let mount = Pose2::new(0.3, 0.0, 0.0);
/// let step = std::f64::consts::FRAC_PI_2;
/// let geometry = ScanGeometry::ros_uniform(-step, step, 3, 0.1, 30.0, mount)?;
/// let mut points = ScanPoints::default();
/// let robot = Pose2::new(1.0, 1.0, 0.0);
/// geometry.project_into(&[2.0f32, f32::INFINITY, 0.0], robot, &mut points)?;
/// assert_eq!(points.points().len(), 1); // beam 0: 2 m to the right of the sensor
/// assert!((points.points()[0].p_world - Point2::new(1.3, -1.0)).norm() < 1e-12);
/// assert_eq!((points.dropped().infinite, points.dropped().zero), (1, 1));
/// # Ok::<(), grovemap::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct ScanGeometry {
    /// Unit vector of each beam in the robot frame.
    dirs_robot: Vec<[Real; 2]>,
    mount: Pose2,
    range_min_m: Real,
    range_max_m: Real,
}

impl ScanGeometry {
    /// A scanner with a beam at each of `bearings_rad` (in `convention`, sensor frame).
    ///
    /// Errors: [`Error::InvalidParameter`] for no bearings or a bearing beyond a turn
    /// ([`MAX_BEAM_ANGLE_RAD`]); [`Error::NonFinite`] for a non-finite bearing or mounting; as
    /// [`ScanGeometry::ros_uniform`] for the range limits.
    pub fn from_bearings(
        convention: BearingConvention,
        bearings_rad: &[Real],
        range_min_m: Real,
        range_max_m: Real,
        mount: Pose2,
    ) -> Result<Self> {
        check_count(bearings_rad.len())?;
        for &b in bearings_rad {
            finite("scan bearing", b)?;
            if b.abs() > MAX_BEAM_ANGLE_RAD {
                return Err(Error::InvalidParameter {
                    name: "scan bearing",
                    value: b,
                    expected: "an angle within one turn (|a| <= 2 pi)",
                });
            }
        }
        Self::build(
            bearings_rad
                .iter()
                .map(|&b| convention.to_forward_angle_rad(b)),
            bearings_rad.len(),
            range_min_m,
            range_max_m,
            mount,
        )
    }

    /// A ROS `sensor_msgs/LaserScan` scanner: `beam_count` beams at
    /// `angle_min_rad + i * angle_increment_rad` (0 ahead, counter-clockwise), valid ranges
    /// `[range_min_m, range_max_m)`, mounted at `mount` in the robot frame (the `base_link` to
    /// laser transform). The increment may be negative (clockwise scanners).
    ///
    /// Errors: [`Error::InvalidParameter`] for an increment that is zero, NaN or infinite, a
    /// first or last angle, increment or field of view beyond one turn
    /// ([`MAX_BEAM_ANGLE_RAD`]), zero beams, a negative or non-finite minimum range, or a
    /// maximum range that is not finite and above the minimum; [`Error::NonFinite`] for a
    /// non-finite first angle or mounting.
    pub fn ros_uniform(
        angle_min_rad: Real,
        angle_increment_rad: Real,
        beam_count: usize,
        range_min_m: Real,
        range_max_m: Real,
        mount: Pose2,
    ) -> Result<Self> {
        Self::uniform(
            BearingConvention::Ros,
            angle_min_rad,
            angle_increment_rad,
            beam_count,
            range_min_m,
            range_max_m,
            mount,
        )
    }

    /// A scanner in the paper's convention (0 right, `pi` left) with `beam_count` beams at
    /// `first_bearing_rad + i * increment_rad`. Errors as [`ScanGeometry::ros_uniform`].
    pub fn paper_uniform(
        first_bearing_rad: Real,
        increment_rad: Real,
        beam_count: usize,
        range_min_m: Real,
        range_max_m: Real,
        mount: Pose2,
    ) -> Result<Self> {
        Self::uniform(
            BearingConvention::Paper,
            first_bearing_rad,
            increment_rad,
            beam_count,
            range_min_m,
            range_max_m,
            mount,
        )
    }

    fn uniform(
        convention: BearingConvention,
        first_rad: Real,
        increment_rad: Real,
        beam_count: usize,
        range_min_m: Real,
        range_max_m: Real,
        mount: Pose2,
    ) -> Result<Self> {
        if !(increment_rad.is_finite() && increment_rad != 0.0) {
            return Err(Error::InvalidParameter {
                name: "angle_increment_rad",
                value: increment_rad,
                expected: "a finite non-zero angle",
            });
        }
        finite("scan first angle", first_rad)?;
        check_count(beam_count)?;
        // Beyond a turn an angle is a unit mistake (degrees, or a corrupt field), and at
        // 1e20 rad the increment is lost to rounding: every beam would point the same way.
        let within = |name, value: Real, expected| {
            if value.abs() <= MAX_BEAM_ANGLE_RAD {
                Ok(())
            } else {
                Err(Error::InvalidParameter {
                    name,
                    value,
                    expected,
                })
            }
        };
        within(
            "scan first angle",
            first_rad,
            "an angle within one turn (|a| <= 2 pi)",
        )?;
        within(
            "angle_increment_rad",
            increment_rad,
            "at most one turn between beams",
        )?;
        let span = increment_rad * (beam_count - 1) as Real;
        within("scan field of view", span, "at most one turn of beams")?;
        within(
            "scan last angle",
            first_rad + span,
            "an angle within one turn (|a| <= 2 pi)",
        )?;
        let a0 = convention.to_forward_angle_rad(first_rad);
        Self::build(
            (0..beam_count).map(|i| a0 + i as Real * increment_rad),
            beam_count,
            range_min_m,
            range_max_m,
            mount,
        )
    }

    fn build(
        forward_angles_rad: impl Iterator<Item = Real>,
        beam_count: usize,
        range_min_m: Real,
        range_max_m: Real,
        mount: Pose2,
    ) -> Result<Self> {
        if !(range_min_m >= 0.0 && range_min_m.is_finite()) {
            return Err(Error::InvalidParameter {
                name: "range_min_m",
                value: range_min_m,
                expected: "a finite number >= 0",
            });
        }
        if !(range_max_m > range_min_m && range_max_m.is_finite()) {
            return Err(Error::InvalidParameter {
                name: "range_max_m",
                value: range_max_m,
                expected: "a finite number above range_min_m",
            });
        }
        finite("sensor mount x", mount.x_m)?;
        finite("sensor mount y", mount.y_m)?;
        finite("sensor mount yaw", mount.theta_rad)?;
        let mut dirs_robot = Vec::with_capacity(beam_count);
        for a in forward_angles_rad {
            let (s, c) = (a + mount.theta_rad).sin_cos();
            dirs_robot.push([c, s]);
        }
        Ok(Self {
            dirs_robot,
            mount,
            range_min_m,
            range_max_m,
        })
    }

    /// The number of beams.
    pub fn beam_count(&self) -> usize {
        self.dirs_robot.len()
    }

    /// The smallest valid range, metres.
    pub fn range_min_m(&self) -> Real {
        self.range_min_m
    }

    /// The valid ranges are below this, metres.
    pub fn range_max_m(&self) -> Real {
        self.range_max_m
    }

    /// The sensor's pose in the robot frame.
    pub fn mount(&self) -> Pose2 {
        self.mount
    }

    /// The direction of beam `i` in the robot frame, radians counter-clockwise from the robot's
    /// forward axis in `(-pi, pi]`, or `None` past the last beam.
    pub fn beam_angle_robot_rad(&self, i: usize) -> Option<Real> {
        self.dirs_robot.get(i).map(|[c, s]| s.atan2(*c))
    }

    /// The point of beam `i` at range `range_m` in the robot frame: `m + d u_i`.
    pub fn beam_point_robot(&self, i: usize, range_m: Real) -> Option<Point2> {
        self.dirs_robot
            .get(i)
            .map(|[c, s]| Point2::new(self.mount.x_m + range_m * c, self.mount.y_m + range_m * s))
    }

    /// Converts a scan to world points: every valid return of `ranges_m` (one per beam, metres,
    /// `f32` or `f64`) seen from robot pose `pose`, in beam order, replacing `out`'s contents.
    /// Invalid returns are counted in [`ScanPoints::dropped`]. `O(beams)`, no trigonometry per
    /// beam, no allocation once `out` has held a scan.
    ///
    /// Errors (nothing is written): [`Error::Empty`] for no ranges; [`Error::LengthMismatch`]
    /// if there are not [`ScanGeometry::beam_count`] ranges; [`Error::NonFinite`] for a
    /// non-finite pose.
    pub fn project_into<R: crate::scan::Reading>(
        &self,
        ranges_m: &[R],
        pose: Pose2,
        out: &mut ScanPoints,
    ) -> Result<()> {
        let frame = self.frame(ranges_m.len(), pose)?;
        out.clear();
        let ScanPoints { points, dropped } = out;
        self.for_each_valid(ranges_m, &frame, dropped, |beam, range_m, p_world| {
            points.push(BeamPoint {
                beam,
                range_m,
                p_world,
            });
        });
        Ok(())
    }

    /// Checks the scan's metadata and pose and precomputes the world frame of the sensor.
    pub(crate) fn frame(&self, n_ranges: usize, pose: Pose2) -> Result<WorldFrame> {
        if n_ranges == 0 {
            return Err(Error::Empty {
                what: "scan ranges",
            });
        }
        if n_ranges != self.beam_count() {
            return Err(Error::LengthMismatch {
                what: "scan ranges",
                expected: self.beam_count(),
                got: n_ranges,
            });
        }
        finite("robot pose x", pose.x_m)?;
        finite("robot pose y", pose.y_m)?;
        finite("robot pose theta", pose.theta_rad)?;
        let (sin, cos) = pose.theta_rad.sin_cos();
        let sensor = pose.transform_point(self.mount.position());
        Ok(WorldFrame { cos, sin, sensor })
    }

    /// Calls `f(beam, range_m, p_world)` for every valid return, counting the others.
    #[inline]
    pub(crate) fn for_each_valid<R: crate::scan::Reading>(
        &self,
        ranges_m: &[R],
        frame: &WorldFrame,
        dropped: &mut DropCounts,
        mut f: impl FnMut(u32, Real, Point2),
    ) {
        let (lo, hi) = (R::bound(self.range_min_m), R::bound(self.range_max_m));
        let WorldFrame { cos, sin, sensor } = *frame;
        for (beam, (&r, &[ux, uy])) in ranges_m.iter().zip(&self.dirs_robot).enumerate() {
            match gate(r.into(), lo, hi) {
                Ok(d) => {
                    let wx = cos * ux - sin * uy;
                    let wy = sin * ux + cos * uy;
                    f(
                        beam as u32,
                        d,
                        Point2::new(sensor.x + d * wx, sensor.y + d * wy),
                    );
                }
                Err(reason) => dropped.add(reason),
            }
        }
    }
}

impl ScanGeometry {
    /// Calls `f(sensor, (ux, uy), start_m, end_m)` for the free part of every beam: from the
    /// minimum range to the hit for a valid return, to the maximum range for a no-return beam
    /// (at or above the maximum range, `+inf`, and NaN when `nan_is_no_return`); beams that are
    /// zero, below the minimum range or `-inf` have no free part. `(ux, uy)` is the beam's
    /// unit vector in the world frame (see [`crate::effort`]).
    pub(crate) fn for_each_free_part<R: crate::scan::Reading>(
        &self,
        ranges_m: &[R],
        frame: &WorldFrame,
        nan_is_no_return: bool,
        mut f: impl FnMut(Point2, (Real, Real), Real, Real),
    ) {
        let (lo, hi) = (R::bound(self.range_min_m), R::bound(self.range_max_m));
        let WorldFrame { cos, sin, sensor } = *frame;
        for (&r, &[ux, uy]) in ranges_m.iter().zip(&self.dirs_robot) {
            let r: Real = r.into();
            let end = match gate(r, lo, hi) {
                Ok(d) => d,
                Err(DropReason::AtOrAboveMax) => hi,
                Err(DropReason::Infinite) => hi,
                Err(DropReason::NaN) if nan_is_no_return => hi,
                Err(_) => continue,
            };
            if end > lo {
                f(sensor, (cos * ux - sin * uy, sin * ux + cos * uy), lo, end);
            }
        }
    }
}

/// The world pose of the sensor for one scan: the robot's rotation and the sensor's position.
#[derive(Debug, Clone, Copy)]
pub(crate) struct WorldFrame {
    cos: Real,
    sin: Real,
    sensor: Point2,
}

/// The largest beam angle magnitude (a first, last or single bearing, an increment, a field
/// of view) a [`ScanGeometry`] takes, radians: one turn, with 1e-6 rad for rounding (a
/// 360-degree scanner's `angle_max` computed as `2 pi`).
pub const MAX_BEAM_ANGLE_RAD: Real = std::f64::consts::TAU + 1e-6;

/// Beam counts must be non-zero and fit a `u32` beam index.
fn check_count(n: usize) -> Result<()> {
    if n == 0 {
        return Err(Error::InvalidParameter {
            name: "beam count",
            value: 0.0,
            expected: "at least one beam",
        });
    }
    if n > u32::MAX as usize {
        return Err(Error::InvalidParameter {
            name: "beam count",
            value: n as f64,
            expected: "at most 2^32 - 1 beams",
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    proptest! {
        // A fixed seed: every run checks the same cases (proptest draws new ones by default).
        #![proptest_config(ProptestConfig {
            rng_seed: proptest::test_runner::RngSeed::Fixed(2030),
            ..ProptestConfig::default()
        })]
        #[test]
        fn paper_convention_is_the_papers_formula(
            x in -100.0f64..100.0, y in -100.0f64..100.0, theta in -7.0f64..7.0,
            bearings in proptest::collection::vec(0.0f64..PI, 1..40),
            ranges in proptest::collection::vec(0.2f64..29.0, 40),
        ) {
            let g = ScanGeometry::from_bearings(BearingConvention::Paper, &bearings, 0.1, 30.0, Pose2::identity()).unwrap();
            let ranges = &ranges[..bearings.len()];
            let mut out = ScanPoints::default();
            g.project_into(ranges, Pose2::new(x, y, theta), &mut out).unwrap();
            prop_assert_eq!(out.points().len(), bearings.len());
            for (pt, (&b, &d)) in out.points().iter().zip(bearings.iter().zip(ranges)) {
                let a = b + theta - FRAC_PI_2;
                let want = Point2::new(x + d * a.cos(), y + d * a.sin());
                prop_assert!((pt.p_world - want).norm() < 1e-9);
                prop_assert_eq!(pt.range_m, d);
            }
        }

        #[test]
        fn ros_convention_with_mount_is_pose_composition(
            pose in (-50.0f64..50.0, -50.0f64..50.0, -4.0f64..4.0),
            mount in (-1.0f64..1.0, -1.0f64..1.0, -4.0f64..4.0),
            angle_min in -3.0f64..0.0, inc in prop_oneof![0.001f64..0.05, -0.05f64..-0.001],
            ranges in proptest::collection::vec(0.2f32..29.0, 1..60),
        ) {
            // (The last angle stays within a turn: at most 3 + 59 * 0.05 rad from ahead.)
            let mount = Pose2::new(mount.0, mount.1, mount.2);
            let pose = Pose2::new(pose.0, pose.1, pose.2);
            let g = ScanGeometry::ros_uniform(angle_min, inc, ranges.len(), 0.1, 30.0, mount).unwrap();
            let mut out = ScanPoints::default();
            g.project_into(&ranges, pose, &mut out).unwrap();
            let sensor = pose.compose(&mount);
            for (i, pt) in out.points().iter().enumerate() {
                let a = angle_min + i as f64 * inc;
                let d = f64::from(ranges[i]);
                let want = sensor.transform_point(Point2::new(d * a.cos(), d * a.sin()));
                prop_assert!((pt.p_world - want).norm() < 1e-9);
                prop_assert_eq!(pt.beam as usize, i);
                let robot = g.beam_point_robot(i, d).unwrap();
                prop_assert!((pose.transform_point(robot) - want).norm() < 1e-9);
            }
        }
    }

    #[test]
    fn invalid_returns_are_counted_not_stored() {
        let g = ScanGeometry::ros_uniform(-1.0, 0.25, 9, 0.1, 30.0, Pose2::identity()).unwrap();
        let ranges = [
            1.0,
            f64::NAN,
            f64::INFINITY,
            0.0,
            0.05,
            30.0,
            45.0,
            -2.0,
            29.9,
        ];
        let mut out = ScanPoints::with_capacity(9);
        g.project_into(&ranges, Pose2::new(1.0, 2.0, 0.5), &mut out)
            .unwrap();
        let beams: Vec<u32> = out.points().iter().map(|p| p.beam).collect();
        assert_eq!(beams, vec![0, 8]);
        let d = out.dropped();
        assert_eq!(
            (d.nan, d.infinite, d.zero, d.below_min, d.at_or_above_max),
            (1, 1, 1, 2, 2)
        );
        assert_eq!(d.total() + out.points().len(), ranges.len());
        // Reuse: the next scan replaces the contents and does not reallocate.
        let ptr = out.points().as_ptr();
        g.project_into(&[5.0; 9], Pose2::identity(), &mut out)
            .unwrap();
        assert_eq!((out.points().len(), out.dropped().total()), (9, 0));
        assert_eq!(out.points().as_ptr(), ptr);
    }

    #[test]
    fn a_reading_at_the_maximum_as_written_is_no_return_in_its_own_precision() {
        // A log's PARAM says 80.99 m and a beam reads "80.99": as f32 the reading is
        // 80.9899979 m, below the f64 bound 80.99, and was kept as a hit. Compared in the
        // reading's precision it is at the maximum. The minimum likewise: "0.1" as f32 is
        // 0.1000000015 m, at the f32 bound, and stays valid.
        let g = ScanGeometry::ros_uniform(0.0, 0.1, 3, 0.1, 80.99, Pose2::identity()).unwrap();
        let mut out = ScanPoints::with_capacity(3);
        g.project_into(&[80.99f32, 80.98, 0.1], Pose2::identity(), &mut out)
            .unwrap();
        let beams: Vec<u32> = out.points().iter().map(|p| p.beam).collect();
        assert_eq!((beams, out.dropped().at_or_above_max), (vec![1, 2], 1));
        g.project_into(&[80.99f64, 80.98, 0.1], Pose2::identity(), &mut out)
            .unwrap();
        assert_eq!(out.dropped().at_or_above_max, 1);
        // The free part of the max-range beam still ends at the maximum.
        let frame = g.frame(3, Pose2::identity()).unwrap();
        let mut ends = Vec::new();
        g.for_each_free_part(&[80.99f32, 80.98, 0.1], &frame, false, |_, _, _, b| {
            ends.push(b)
        });
        assert_eq!(ends.len(), 2); // the 0.1 m return has no free part beyond the minimum
        assert!((ends[0] - 80.99).abs() < 1e-5 && (ends[1] - 80.98).abs() < 1e-5);
    }

    #[test]
    fn wrong_metadata_is_an_error() {
        let id = Pose2::identity();
        for inc in [0.0, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                ScanGeometry::ros_uniform(0.0, inc, 10, 0.1, 30.0, id),
                Err(Error::InvalidParameter {
                    name: "angle_increment_rad",
                    ..
                })
            ));
        }
        for e in [
            ScanGeometry::ros_uniform(0.0, 0.1, 0, 0.1, 30.0, id),
            ScanGeometry::from_bearings(BearingConvention::Ros, &[], 0.1, 30.0, id),
        ] {
            assert!(matches!(
                e,
                Err(Error::InvalidParameter {
                    name: "beam count",
                    ..
                })
            ));
        }
        // Angles beyond a turn: a first angle of 1e20 rad (the increment lost to rounding,
        // every beam the same way), ten turns of beams, a wrapped-round last beam.
        for (first, inc, n, name) in [
            (1e20, 0.01, 3, "scan first angle"),
            (0.0, 7.0, 2, "angle_increment_rad"),
            (0.0, 1.0, 63, "scan field of view"),
            (-3.0, -0.1, 40, "scan last angle"),
        ] {
            let e = ScanGeometry::ros_uniform(first, inc, n, 0.1, 30.0, id).unwrap_err();
            assert!(
                matches!(e, Error::InvalidParameter { name: got, .. } if got == name),
                "{first} {inc} {n}: {e}"
            );
        }
        assert!(
            ScanGeometry::from_bearings(BearingConvention::Ros, &[0.0, 1e20], 0.1, 30.0, id)
                .is_err()
        );
        // A full turn of beams, its last at angle_min + 2 pi up to rounding, is taken.
        let n = 720;
        let inc = std::f64::consts::TAU / (n - 1) as f64;
        assert!(ScanGeometry::ros_uniform(-std::f64::consts::PI, inc, n, 0.1, 30.0, id).is_ok());
        assert!(
            ScanGeometry::from_bearings(BearingConvention::Ros, &[f64::NAN], 0.1, 30.0, id)
                .is_err()
        );
        assert!(ScanGeometry::ros_uniform(f64::NAN, 0.1, 3, 0.1, 30.0, id).is_err());
        assert!(ScanGeometry::ros_uniform(0.0, 0.1, 3, -0.1, 30.0, id).is_err());
        assert!(ScanGeometry::ros_uniform(0.0, 0.1, 3, 0.1, 0.1, id).is_err());
        assert!(ScanGeometry::ros_uniform(0.0, 0.1, 3, 0.1, f64::INFINITY, id).is_err());
        assert!(
            ScanGeometry::ros_uniform(0.0, 0.1, 3, 0.1, 30.0, Pose2::new(f64::NAN, 0.0, 0.0))
                .is_err()
        );

        let g = ScanGeometry::ros_uniform(0.0, 0.1, 3, 0.1, 30.0, id).unwrap();
        let mut out = ScanPoints::default();
        g.project_into(&[1.0f32; 3], id, &mut out).unwrap();
        assert!(matches!(
            g.project_into(&[1.0f32; 4], id, &mut out),
            Err(Error::LengthMismatch {
                expected: 3,
                got: 4,
                ..
            })
        ));
        assert!(matches!(
            g.project_into::<f32>(&[], id, &mut out),
            Err(Error::Empty {
                what: "scan ranges"
            })
        ));
        assert!(matches!(
            g.project_into(&[1.0f32; 3], Pose2::new(0.0, 0.0, f64::NAN), &mut out),
            Err(Error::NonFinite { .. })
        ));
        // Errors leave the previous contents alone.
        assert_eq!(out.points().len(), 3);
    }

    #[test]
    fn accessors() {
        let mount = Pose2::new(0.2, -0.1, FRAC_PI_2);
        let g = ScanGeometry::paper_uniform(0.0, FRAC_PI_2, 3, 0.05, 20.0, mount).unwrap();
        assert_eq!(g.beam_count(), 3);
        assert_eq!(
            (g.range_min_m(), g.range_max_m(), g.mount()),
            (0.05, 20.0, mount)
        );
        // Paper bearing 0 (right) on a sensor yawed +90 degrees points along the robot's +x.
        assert!(g.beam_angle_robot_rad(0).unwrap().abs() < 1e-12);
        assert!((g.beam_angle_robot_rad(2).unwrap() - PI).abs() < 1e-12);
        assert!(g.beam_angle_robot_rad(3).is_none());
        assert_eq!(BearingConvention::Ros.to_forward_angle_rad(0.3), 0.3);
    }
}
