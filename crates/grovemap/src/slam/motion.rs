//! The motion-model capability of the SLAM filter: how a control moves the robot, and how
//! uncertain that is.

use nalgebra::Matrix3;

use crate::error::{Error, Result};
use crate::math::{Pose2, Real};

/// The prediction of one motion step: the new pose, the Jacobian of the motion with respect to
/// the old pose, and the process noise in pose space.
///
/// With `x' = f(x, u)`, the EKF prediction (Thrun, Burgard and Fox, *Probabilistic Robotics*,
/// Table 10.1) is `P_rr' = F P_rr F^T + Q` and `P_rl' = F P_rl`, where `F = df/dx` and
/// `Q = V M V^T` for the control noise covariance `M` and `V = df/du`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionPrediction {
    /// The predicted pose `f(x, u)` (heading not wrapped).
    pub pose: Pose2,
    /// `F = df/dx`, 3 x 3, in the order `(x, y, theta)`.
    pub jacobian_pose: Matrix3<f64>,
    /// `Q`, the process noise covariance added to the pose block, 3 x 3, symmetric and positive
    /// semi-definite.
    pub noise_cov: Matrix3<f64>,
}

/// A motion model for the SLAM prediction step: one trait per capability, one file per model.
///
/// # Contract
///
/// - [`MotionModel::predict`] is deterministic and pure.
/// - `dt_s` is the time the control is held for, seconds, `>= 0`; a zero `dt_s` returns the
///   pose unchanged, `F = I` and `Q = 0`.
/// - The returned [`MotionPrediction::noise_cov`] is symmetric positive semi-definite.
///
/// Implementations: [`crate::slam::UnicycleModel`] (differential-drive odometry increments)
/// and [`crate::slam::AckermannModel`] (a car-like vehicle with an encoder on a rear wheel and
/// a steering encoder, the Victoria Park ute).
pub trait MotionModel {
    /// The control input read from the vehicle (velocities, increments, steering).
    type Control: Copy;

    /// The pose after holding `control` for `dt_s` seconds from `pose`, with the Jacobian and
    /// the process noise of that step.
    fn predict(&self, pose: Pose2, control: &Self::Control, dt_s: f64) -> MotionPrediction;
}

/// The increment noise shared by the unicycle and odometry models: a translation `d` and a
/// rotation `dphi` over `dt` have standard deviations `k_t |d| + c_t sqrt(dt)` and
/// `k_r |dphi| + k_rt |d| + c_r sqrt(dt)` (the `sqrt(dt)` floors keep a standing robot's
/// covariance growing like a random walk).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct IncrementNoise {
    k_t: Real,
    c_t: Real,
    k_r: Real,
    k_rt: Real,
    c_r: Real,
}

impl IncrementNoise {
    /// The coefficients `[k_t, c_t, k_r, k_rt, c_r]`, each named by its model's `names` in
    /// errors.
    ///
    /// Errors: [`Error::InvalidParameter`] for a negative or non-finite coefficient.
    pub(crate) fn new(names: [&'static str; 5], values: [Real; 5]) -> Result<Self> {
        for (name, v) in names.into_iter().zip(values) {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::InvalidParameter {
                    name,
                    value: v,
                    expected: "a finite number >= 0",
                });
            }
        }
        let [k_t, c_t, k_r, k_rt, c_r] = values;
        Ok(Self {
            k_t,
            c_t,
            k_r,
            k_rt,
            c_r,
        })
    }

    /// The standard deviations `(sd(d), sd(dphi))` of a step's increments.
    pub(crate) fn sd(&self, d_m: Real, dphi_rad: Real, dt_s: Real) -> (Real, Real) {
        let root = dt_s.max(0.0).sqrt();
        (
            self.k_t * d_m.abs() + self.c_t * root,
            self.k_r * dphi_rad.abs() + self.k_rt * d_m.abs() + self.c_r * root,
        )
    }
}
