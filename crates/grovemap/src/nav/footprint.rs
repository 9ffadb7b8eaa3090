//! The robot's footprint, for the clearance the obstacle block keeps while the robot turns.
//!
//! A unicycle turning in place swings its corners: turning away from an obstacle that is ahead
//! and to the left (a right turn) moves the front-left corner forward, into it. The heading
//! moves away while the body moves closer. [`Footprint::distance_rate`] gives that motion, so
//! the controller can refuse the rotation that would bring the body closer to a hit it is
//! already near ([`super::ImpedanceConfig::turn_clearance_m`]).

use crate::error::{Result, positive};
use crate::math::{Point2, Pose2};

/// A rectangle centred on the unicycle's origin (the wheel axis), `length_m` along the heading
/// and `width_m` across it.
///
/// Default 0.51 m x 0.50 m: the Pioneer 3-AT's length and width (specification sheet: 508 mm x
/// 497 mm).
///
/// ```
/// use grovemap::Point2;
/// use grovemap::nav::Footprint;
/// let body = Footprint::default();
/// // 0.1 m ahead of the front face.
/// assert!((body.distance_to(Point2::new(0.355, 0.0)) - 0.1).abs() < 1e-12);
/// // Ahead and to the left: a left (counter-clockwise) turn moves the left half of the front
/// // face back, away from it; a right turn would move the front-left corner into it.
/// assert!(body.distance_rate(Point2::new(0.355, 0.2)) > 0.0);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Footprint {
    /// Length along the heading, metres (> 0).
    pub length_m: f64,
    /// Width across the heading, metres (> 0).
    pub width_m: f64,
}

impl Default for Footprint {
    fn default() -> Self {
        Self {
            length_m: 0.51,
            width_m: 0.50,
        }
    }
}

impl Footprint {
    /// Checks that both sides are positive and finite.
    ///
    /// Errors: [`crate::Error::InvalidParameter`] naming the bad side.
    pub fn validate(&self) -> Result<()> {
        positive("footprint.length_m", self.length_m)?;
        positive("footprint.width_m", self.width_m)?;
        Ok(())
    }

    /// The excess of a robot-frame point over the half-sides, `(e_x, e_y)` with
    /// `e_x = max(0, |x| - length / 2)` and `e_y = max(0, |y| - width / 2)`.
    fn excess(&self, q: Point2) -> (f64, f64) {
        (
            (q.x.abs() - 0.5 * self.length_m).max(0.0),
            (q.y.abs() - 0.5 * self.width_m).max(0.0),
        )
    }

    /// The distance from the rectangle to `q` (robot frame: `x` forward, `y` left), metres:
    /// `hypot(e_x, e_y)`, 0 inside. `O(1)`.
    pub fn distance_to(&self, q: Point2) -> f64 {
        let (ex, ey) = self.excess(q);
        ex.hypot(ey)
    }

    /// The clearance between the body at `pose` and a disc of `radius_m` about `center`
    /// (world frame): the distance from the rectangle to the centre minus the radius, metres.
    /// Negative when they overlap (a centre inside the rectangle gives `-radius_m`). `O(1)`.
    pub fn clearance_to_disc(&self, pose: &Pose2, center: Point2, radius_m: f64) -> f64 {
        self.distance_to(pose.inverse_transform_point(center)) - radius_m
    }

    /// How fast [`Footprint::distance_to`] a fixed point changes as the robot turns
    /// counter-clockwise about its origin, metres per radian (negative: the body comes
    /// closer; a clockwise turn gives the opposite sign).
    ///
    /// Turning the robot by `dθ` turns a fixed point by `-dθ` in the robot frame,
    /// `dq/dθ = (q_y, -q_x)`; the distance's gradient there is `(sgn(q_x) e_x, sgn(q_y) e_y) /
    /// d`, so the rate is `(sgn(q_x) e_x q_y - sgn(q_y) e_y q_x) / d`. 0 inside the body or on
    /// its outline. `O(1)`.
    pub fn distance_rate(&self, q: Point2) -> f64 {
        self.distance_and_rate(q).1
    }

    /// [`Footprint::distance_to`] and [`Footprint::distance_rate`] together (one square root;
    /// the obstacle block calls it for every hit).
    pub fn distance_and_rate(&self, q: Point2) -> (f64, f64) {
        let (ex, ey) = self.excess(q);
        let d = (ex * ex + ey * ey).sqrt();
        if d <= 0.0 {
            return (0.0, 0.0);
        }
        (d, (ex.copysign(q.x) * q.y - ey.copysign(q.y) * q.x) / d)
    }

    /// Whether `q` (robot frame) is nearer than `reach_m` to the rectangle, without a square
    /// root (the obstacle block's first test for every hit).
    pub fn is_within(&self, q: Point2, reach_m: f64) -> bool {
        let (ex, ey) = self.excess(q);
        ex < reach_m && ey < reach_m && ex * ex + ey * ey < reach_m * reach_m
    }

    /// Half the diagonal, metres: the farthest a point of the body is from the wheel axis.
    pub fn half_diagonal_m(&self) -> f64 {
        0.5 * self.length_m.hypot(self.width_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rate_is_the_derivative_of_the_distance_under_rotation() {
        let body = Footprint::default();
        let h = 1e-6;
        for &(x, y) in &[
            (0.4, 0.1),
            (0.4, -0.3),
            (-0.5, 0.2),
            (0.1, 0.45),
            (-0.1, -0.4),
            (0.7, 0.7),
            (-0.3, -0.6),
        ] {
            let q = Point2::new(x, y);
            // The robot turned by +h sees the point turned by -h.
            let turned = |a: f64| {
                let (s, c) = (-a).sin_cos();
                Point2::new(c * q.x - s * q.y, s * q.x + c * q.y)
            };
            let numeric = (body.distance_to(turned(h)) - body.distance_to(turned(-h))) / (2.0 * h);
            let rate = body.distance_rate(q);
            assert!((rate - numeric).abs() < 1e-6, "{q:?}: {rate} vs {numeric}");
        }
        assert_eq!(body.distance_rate(Point2::new(0.1, 0.1)), 0.0);
    }

    #[test]
    fn a_disc_clearance_is_the_distance_minus_the_radius() {
        let body = Footprint::default();
        let pose = Pose2::new(1.0, 2.0, std::f64::consts::FRAC_PI_2);
        // 0.5 m ahead of a robot facing +y: 0.245 m from the front face.
        let c = body.clearance_to_disc(&pose, Point2::new(1.0, 2.5), 0.1);
        assert!((c - 0.145).abs() < 1e-12);
        assert_eq!(
            body.clearance_to_disc(&pose, Point2::new(1.0, 2.0), 0.2),
            -0.2
        );
        assert!(
            Footprint {
                length_m: 0.0,
                width_m: 1.0
            }
            .validate()
            .is_err()
        );
    }
}
