//! The pose-increment odometry model: what a log's odometry poses give.

use nalgebra::Matrix3;

use super::motion::{IncrementNoise, MotionModel, MotionPrediction};
use crate::error::Result;
use crate::math::{Pose2, Real, wrap_angle};

/// Odometry as a body-frame twist held for the step: forward and leftward speed and yaw rate.
///
/// A log's odometry gives poses `o_k` in its own drifting frame; the motion between two of
/// them is the increment `o_{k-1}^-1 o_k` in the earlier pose's axes, which
/// [`OdometryTwist::from_increment`] turns into the twist that covers it in `dt_s`. Unlike
/// [`crate::slam::UnicycleControl`] it keeps the sideways component, which a frame that is not
/// at the centre of rotation has (the laser pose of a CARMEN log, the sensor pose of a scans
/// CSV).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OdometryTwist {
    /// Speed along the robot's forward axis, metres per second.
    pub forward_mps: Real,
    /// Speed along the robot's left axis, metres per second.
    pub left_mps: Real,
    /// Yaw rate, radians per second, counter-clockwise positive.
    pub yaw_rate_radps: Real,
}

impl OdometryTwist {
    /// The twist that covers the odometry increment from pose `from` to pose `to` in `dt_s`
    /// seconds: `from^-1 to` divided by `dt_s` (heading difference wrapped to `(-pi, pi]`).
    /// A non-positive or non-finite `dt_s` gives the zero twist.
    pub fn from_increment(from: Pose2, to: Pose2, dt_s: Real) -> Self {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return Self::default();
        }
        let d = from.inverse_transform_point(to.position());
        Self {
            forward_mps: d.x / dt_s,
            left_mps: d.y / dt_s,
            yaw_rate_radps: wrap_angle(to.theta_rad - from.theta_rad) / dt_s,
        }
    }
}

/// The odometry motion model of pose increments (Thrun, Burgard and Fox, *Probabilistic
/// Robotics*, Section 5.4, in composition form): over a step of `dt` the robot moves by
/// `(dx, dy) = (v_f dt, v_l dt)` in its own axes and turns `dphi = w dt`,
///
/// ```text
/// x'     = x + dx cos(theta) - dy sin(theta)
/// y'     = y + dx sin(theta) + dy cos(theta)
/// theta' = theta + dphi
/// ```
///
/// which reproduces the log's odometry exactly when there is no noise. The increments are noisy,
/// independently, with standard deviations `sd(dx) = sd(dy) = k_t d + c_t sqrt(dt)` and
/// `sd(dphi) = k_r |dphi| + k_rt d + c_r sqrt(dt)` for `d = |(dx, dy)|`; the `sqrt(dt)` floors
/// keep a standing robot's covariance growing like a random walk. `Q = V M V^T` with `V` the
/// rotation of the increment into the world axes.
///
/// ```
/// use grovemap::Pose2;
/// use grovemap::slam::{MotionModel, OdometryModel, OdometryTwist};
/// let model = OdometryModel::new(0.05, 0.001, 0.05, 0.01, 0.001)?;
/// let (a, b) = (Pose2::new(1.0, 2.0, 0.3), Pose2::new(1.5, 2.4, 0.5));
/// let u = OdometryTwist::from_increment(a, b, 0.1);
/// let step = model.predict(a, &u, 0.1);
/// assert!((step.pose.x_m - 1.5).abs() < 1e-12 && (step.pose.y_m - 2.4).abs() < 1e-12);
/// assert!(step.noise_cov[(2, 2)] > 0.0);
/// # Ok::<(), grovemap::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdometryModel {
    noise: IncrementNoise,
}

impl OdometryModel {
    /// A model with the noise coefficients above: `k_t` (metres per metre), `c_t` (metres per
    /// square-root second), `k_r` (radians per radian), `k_rt` (radians per metre) and `c_r`
    /// (radians per square-root second).
    ///
    /// Errors: [`crate::Error::InvalidParameter`] for a negative or non-finite coefficient.
    pub fn new(k_t: Real, c_t: Real, k_r: Real, k_rt: Real, c_r: Real) -> Result<Self> {
        let noise = IncrementNoise::new(
            ["k_t", "c_t", "k_r", "k_rt", "c_r"],
            [k_t, c_t, k_r, k_rt, c_r],
        )?;
        Ok(Self { noise })
    }

    /// The standard deviations `(sd(dx) = sd(dy), sd(dphi))` of a step's increments.
    pub fn increment_sd(&self, d_m: Real, dphi_rad: Real, dt_s: Real) -> (Real, Real) {
        self.noise.sd(d_m, dphi_rad, dt_s)
    }
}

/// A synthetic dead reckoning from a reference trajectory: each increment between consecutive
/// reference poses (`o_{k-1}^-1 o_k`, body frame) gets independent Gaussian errors with the
/// standard deviations of an [`OdometryModel`] ([`OdometryModel::increment_sd`]: `dx` and `dy`
/// alike, `dphi`), and the noisy increments are chained from the first reference pose, which
/// is kept exactly. For logs whose poses are already corrected (the Radish "-corrected" logs):
/// SLAM runs on the noisy track and is scored against the reference. With the same model in
/// the filter, the filter's odometry noise is exactly the one added. Seeded (the core's
/// [`crate::Xoshiro256PlusPlus`]): same seed, same track.
///
/// ```
/// use grovemap::Pose2;
/// use grovemap::slam::{NoisyOdometry, OdometryModel};
/// let model = OdometryModel::new(0.05, 0.0, 0.05, 0.01, 0.0)?;
/// let mut odo = NoisyOdometry::new(model, 7);
/// assert_eq!(odo.next(0.0, Pose2::new(1.0, 2.0, 0.0)), Pose2::new(1.0, 2.0, 0.0));
/// let p = odo.next(1.0, Pose2::new(2.0, 2.0, 0.0));
/// assert!((p.x_m - 2.0).abs() < 0.25 && p != Pose2::new(2.0, 2.0, 0.0));
/// # Ok::<(), grovemap::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct NoisyOdometry {
    model: OdometryModel,
    rng: crate::Xoshiro256PlusPlus,
    last: Option<(Real, Pose2, Pose2)>,
}

impl NoisyOdometry {
    /// Noise of `model`'s law, drawn from a generator seeded with `seed`.
    pub fn new(model: OdometryModel, seed: u64) -> Self {
        use rand::SeedableRng as _;
        Self {
            model,
            rng: crate::Xoshiro256PlusPlus::seed_from_u64(seed),
            last: None,
        }
    }

    /// The noisy pose for reference pose `reference` at `stamp_s` (the first call returns the
    /// reference itself). `dt_s` for the model's time terms is the stamp difference, at least 0.
    pub fn next(&mut self, stamp_s: Real, reference: Pose2) -> Pose2 {
        use rand_distr::{Distribution as _, StandardNormal};
        let Some((t0, r0, noisy0)) = self.last else {
            self.last = Some((stamp_s, reference, reference));
            return reference;
        };
        let inc = increment(r0, reference);
        let d = (inc.x_m * inc.x_m + inc.y_m * inc.y_m).sqrt();
        let dt = (stamp_s - t0).max(0.0);
        let (sd_t, sd_r) = self.model.increment_sd(d, inc.theta_rad, dt);
        let mut n = || -> Real { StandardNormal.sample(&mut self.rng) };
        let noisy_inc = Pose2::new(
            inc.x_m + sd_t * n(),
            inc.y_m + sd_t * n(),
            inc.theta_rad + sd_r * n(),
        );
        let noisy = noisy0.compose(&noisy_inc).wrapped();
        self.last = Some((stamp_s, reference, noisy));
        noisy
    }
}

/// `from^-1 to` in `from`'s frame, heading difference wrapped.
fn increment(from: Pose2, to: Pose2) -> Pose2 {
    let p = from.inverse_transform_point(to.position());
    Pose2::new(
        p.x,
        p.y,
        crate::math::wrap_angle(to.theta_rad - from.theta_rad),
    )
}

impl MotionModel for OdometryModel {
    type Control = OdometryTwist;

    fn predict(&self, pose: Pose2, control: &OdometryTwist, dt_s: f64) -> MotionPrediction {
        if dt_s <= 0.0 || dt_s.is_nan() {
            return MotionPrediction {
                pose,
                jacobian_pose: Matrix3::identity(),
                noise_cov: Matrix3::zeros(),
            };
        }
        let (dx, dy) = (control.forward_mps * dt_s, control.left_mps * dt_s);
        let dphi = control.yaw_rate_radps * dt_s;
        let (s, c) = pose.theta_rad.sin_cos();
        let new_pose = Pose2::new(
            pose.x_m + dx * c - dy * s,
            pose.y_m + dx * s + dy * c,
            pose.theta_rad + dphi,
        );
        let f = Matrix3::new(
            1.0,
            0.0,
            -dx * s - dy * c,
            0.0,
            1.0,
            dx * c - dy * s,
            0.0,
            0.0,
            1.0,
        );
        let (sd_t, sd_r) = self.increment_sd(dx.hypot(dy), dphi, dt_s);
        // V = d(x', y', theta') / d(dx, dy, dphi) is a rotation; with sd(dx) = sd(dy) the
        // translation block of V M V^T is isotropic.
        let noise_cov = Matrix3::new(
            sd_t * sd_t,
            0.0,
            0.0,
            0.0,
            sd_t * sd_t,
            0.0,
            0.0,
            0.0,
            sd_r * sd_r,
        );
        MotionPrediction {
            pose: new_pose,
            jacobian_pose: f,
            noise_cov,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_jacobian_matches_finite_differences() {
        let model = OdometryModel::new(0.05, 0.0, 0.05, 0.01, 0.0).unwrap();
        let u = OdometryTwist {
            forward_mps: 1.2,
            left_mps: -0.3,
            yaw_rate_radps: 0.4,
        };
        let p = Pose2::new(1.0, -2.0, 0.7);
        let step = model.predict(p, &u, 0.5);
        let h = 1e-6;
        let th = |q: Pose2| model.predict(q, &u, 0.5).pose;
        let a = th(Pose2::new(p.x_m, p.y_m, p.theta_rad + h));
        let b = th(Pose2::new(p.x_m, p.y_m, p.theta_rad - h));
        assert!(((a.x_m - b.x_m) / (2.0 * h) - step.jacobian_pose[(0, 2)]).abs() < 1e-6);
        assert!(((a.y_m - b.y_m) / (2.0 * h) - step.jacobian_pose[(1, 2)]).abs() < 1e-6);
    }

    #[test]
    fn a_twist_from_an_increment_reproduces_it() {
        let model = OdometryModel::new(0.0, 0.0, 0.0, 0.0, 0.0).unwrap();
        let a = Pose2::new(3.0, 1.0, 3.0);
        let b = Pose2::new(2.6, 1.1, -3.05);
        let u = OdometryTwist::from_increment(a, b, 0.2);
        let q = model.predict(a, &u, 0.2).pose;
        assert!((q.x_m - b.x_m).abs() < 1e-12 && (q.y_m - b.y_m).abs() < 1e-12);
        assert!(wrap_angle(q.theta_rad - b.theta_rad).abs() < 1e-12);
    }
}
