//! The unicycle (differential-drive) odometry model.

use nalgebra::{Matrix2, Matrix3, Matrix3x2};

use super::motion::{IncrementNoise, MotionModel, MotionPrediction};
use crate::error::Result;
use crate::math::{Pose2, Real};

/// One odometry reading of a differential-drive robot as velocities: forward speed and yaw
/// rate, held for the step's `dt_s`.
///
/// Odometry that reports increments instead converts with
/// [`UnicycleControl::from_increment`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct UnicycleControl {
    /// Forward speed, metres per second.
    pub speed_mps: Real,
    /// Yaw rate, radians per second, counter-clockwise positive.
    pub yaw_rate_radps: Real,
}

impl UnicycleControl {
    /// The control that covers `distance_m` and turns `rotation_rad` in `dt_s` seconds
    /// (`dt_s > 0`; a non-positive `dt_s` gives the zero control).
    pub fn from_increment(distance_m: Real, rotation_rad: Real, dt_s: Real) -> Self {
        if dt_s > 0.0 {
            Self {
                speed_mps: distance_m / dt_s,
                yaw_rate_radps: rotation_rad / dt_s,
            }
        } else {
            Self::default()
        }
    }
}

/// The unicycle odometry model with increment-proportional noise (Thrun, Burgard and Fox,
/// *Probabilistic Robotics*, Section 5.4, in its mid-point form).
///
/// Over a step of `dt` the robot travels `ds = v dt` and turns `dphi = w dt`:
///
/// ```text
/// x'     = x + ds cos(theta + dphi / 2)
/// y'     = y + ds sin(theta + dphi / 2)
/// theta' = theta + dphi
/// ```
///
/// and the increments are noisy with standard deviations
/// `sd(ds) = k_ds |ds| + c_ds sqrt(dt)` and `sd(dphi) = k_dphi |dphi| + k_dphi_ds |ds| + c_dphi sqrt(dt)`
/// (the `sqrt(dt)` floors make a stationary robot's covariance grow like a random walk, so a
/// filter never becomes over-confident while standing still). `Q = V diag(sd(ds)^2, sd(dphi)^2) V^T`.
///
/// ```
/// use grovemap::Pose2;
/// use grovemap::slam::{MotionModel, UnicycleControl, UnicycleModel};
/// let model = UnicycleModel::new(0.05, 0.01, 0.02, 0.01, 0.001)?;
/// let step = model.predict(Pose2::identity(), &UnicycleControl { speed_mps: 1.0, yaw_rate_radps: 0.0 }, 0.5);
/// assert!((step.pose.x_m - 0.5).abs() < 1e-12);
/// assert!(step.noise_cov[(0, 0)] > 0.0);
/// # Ok::<(), grovemap::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UnicycleModel {
    noise: IncrementNoise,
}

impl UnicycleModel {
    /// A model with the noise coefficients above: `k_ds` (metres per metre), `c_ds` (metres per
    /// square-root second), `k_dphi` (radians per radian), `k_dphi_ds` (radians per metre) and
    /// `c_dphi` (radians per square-root second).
    ///
    /// Errors: [`crate::Error::InvalidParameter`] for a negative or non-finite coefficient.
    pub fn new(
        k_ds: Real,
        c_ds: Real,
        k_dphi: Real,
        k_dphi_ds: Real,
        c_dphi: Real,
    ) -> Result<Self> {
        let noise = IncrementNoise::new(
            ["k_ds", "c_ds", "k_dphi", "k_dphi_ds", "c_dphi"],
            [k_ds, c_ds, k_dphi, k_dphi_ds, c_dphi],
        )?;
        Ok(Self { noise })
    }

    /// The standard deviations `(sd(ds), sd(dphi))` of a step's increments.
    pub fn increment_sd(&self, ds_m: Real, dphi_rad: Real, dt_s: Real) -> (Real, Real) {
        self.noise.sd(ds_m, dphi_rad, dt_s)
    }
}

impl MotionModel for UnicycleModel {
    type Control = UnicycleControl;

    fn predict(&self, pose: Pose2, control: &UnicycleControl, dt_s: f64) -> MotionPrediction {
        if dt_s <= 0.0 || dt_s.is_nan() {
            return MotionPrediction {
                pose,
                jacobian_pose: Matrix3::identity(),
                noise_cov: Matrix3::zeros(),
            };
        }
        let ds = control.speed_mps * dt_s;
        let dphi = control.yaw_rate_radps * dt_s;
        let (s, c) = (pose.theta_rad + 0.5 * dphi).sin_cos();
        let new_pose = Pose2::new(pose.x_m + ds * c, pose.y_m + ds * s, pose.theta_rad + dphi);
        let f = Matrix3::new(1.0, 0.0, -ds * s, 0.0, 1.0, ds * c, 0.0, 0.0, 1.0);
        // V = d(x', y', theta') / d(ds, dphi).
        let v = Matrix3x2::new(c, -0.5 * ds * s, s, 0.5 * ds * c, 0.0, 1.0);
        let (sd_s, sd_phi) = self.increment_sd(ds, dphi, dt_s);
        let m = Matrix2::new(sd_s * sd_s, 0.0, 0.0, sd_phi * sd_phi);
        MotionPrediction {
            pose: new_pose,
            jacobian_pose: f,
            noise_cov: v * m * v.transpose(),
        }
    }
}
