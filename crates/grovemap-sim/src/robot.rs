//! The robot: a unicycle with the Pioneer P3-AT's limits and first-order velocity dynamics,
//! and wheel odometry with drift.

use grovemap::{Pose2, Real, wrap_angle};
use nalgebra::Matrix3;
use rand::rngs::Xoshiro256PlusPlus;
use rand_distr::{Distribution as _, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::error::{Result, non_negative, positive};

/// Speed limits and dynamics of the robot.
///
/// Defaults are the Pioneer 3-AT's: 0.7 m/s forward and backward and 140 deg/s rotation (the
/// P3-AT specification sheet; ARIA's `p3at` parameters list higher firmware ceilings of
/// 1.2 m/s and 300 deg/s, which the sheet's figures stay under), 0.3 m/s^2 and 100 deg/s^2
/// (accelerations: not on the sheet; ARIA's fallback rotational acceleration is 100 deg/s^2,
/// the translational one is a conservative choice for a loaded robot on grass), and a velocity
/// time constant of 0.25 s.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotConfig {
    /// Largest linear speed, metres per second (both directions).
    pub max_speed_mps: Real,
    /// Largest linear acceleration, metres per second squared.
    pub max_accel_mps2: Real,
    /// Largest rotation rate, degrees per second.
    pub max_yaw_rate_deg_s: Real,
    /// Largest rotational acceleration, degrees per second squared.
    pub max_yaw_accel_deg_s2: Real,
    /// Time constant of the first-order response to commanded velocities, seconds (0 for an
    /// immediate response, still bounded by the accelerations).
    pub time_constant_s: Real,
    /// The starting pose `[x_m, y_m, theta_rad]`; `None` to start at the reference path's
    /// first point facing along it.
    pub start_pose: Option<[Real; 3]>,
}

impl Default for RobotConfig {
    fn default() -> Self {
        Self {
            max_speed_mps: 0.7,
            max_accel_mps2: 0.3,
            max_yaw_rate_deg_s: 140.0,
            max_yaw_accel_deg_s2: 100.0,
            time_constant_s: 0.25,
            start_pose: None,
        }
    }
}

impl RobotConfig {
    pub(crate) fn validate(&self) -> Result<()> {
        positive("robot.max_speed_mps", self.max_speed_mps)?;
        positive("robot.max_accel_mps2", self.max_accel_mps2)?;
        positive("robot.max_yaw_rate_deg_s", self.max_yaw_rate_deg_s)?;
        positive("robot.max_yaw_accel_deg_s2", self.max_yaw_accel_deg_s2)?;
        non_negative("robot.time_constant_s", self.time_constant_s)?;
        Ok(())
    }
}

/// The robot's true state: pose and current velocities.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RobotState {
    /// True pose in the world frame.
    pub pose: Pose2,
    /// Linear velocity, metres per second (forward positive).
    pub v_mps: Real,
    /// Angular velocity, radians per second (counter-clockwise positive).
    pub w_rad_s: Real,
}

/// A unicycle with velocity limits and first-order dynamics.
#[derive(Debug, Clone, PartialEq)]
pub struct Unicycle {
    config: RobotConfig,
    state: RobotState,
}

impl Unicycle {
    /// A robot at rest at `pose`.
    ///
    /// Errors: [`crate::SimError::InvalidParameter`] for a limit that is not positive.
    pub fn new(config: RobotConfig, pose: Pose2) -> Result<Self> {
        config.validate()?;
        Ok(Self {
            config,
            state: RobotState {
                pose,
                v_mps: 0.0,
                w_rad_s: 0.0,
            },
        })
    }

    /// The true state.
    pub fn state(&self) -> RobotState {
        self.state
    }

    /// The limits.
    pub fn config(&self) -> &RobotConfig {
        &self.config
    }

    /// Advances by `dt_s` toward the commanded `(v_cmd_mps, w_cmd_rad_s)` (clamped to the
    /// limits): each velocity moves by `dt (cmd - current) / tau`, bounded by the acceleration
    /// limit, then the pose moves along the arc of the mean velocities. Returns the true
    /// increments `(ds_m, dtheta_rad)` the wheels turned through. The commands must be finite
    /// (a NaN passes the clamp and makes the pose NaN; [`crate::Simulation::tick_commanded`]
    /// refuses one).
    pub fn step(&mut self, v_cmd_mps: Real, w_cmd_rad_s: Real, dt_s: Real) -> (Real, Real) {
        let c = &self.config;
        let w_max = c.max_yaw_rate_deg_s.to_radians();
        let v_cmd = v_cmd_mps.clamp(-c.max_speed_mps, c.max_speed_mps);
        let w_cmd = w_cmd_rad_s.clamp(-w_max, w_max);
        let gain = if c.time_constant_s > 0.0 {
            (dt_s / c.time_constant_s).min(1.0)
        } else {
            1.0
        };
        let dv = ((v_cmd - self.state.v_mps) * gain)
            .clamp(-c.max_accel_mps2 * dt_s, c.max_accel_mps2 * dt_s);
        let a_w = c.max_yaw_accel_deg_s2.to_radians() * dt_s;
        let dw = ((w_cmd - self.state.w_rad_s) * gain).clamp(-a_w, a_w);
        let v0 = self.state.v_mps;
        let w0 = self.state.w_rad_s;
        self.state.v_mps = v0 + dv;
        self.state.w_rad_s = w0 + dw;
        let ds = 0.5 * (v0 + self.state.v_mps) * dt_s;
        let dth = 0.5 * (w0 + self.state.w_rad_s) * dt_s;
        self.state.pose = advance(self.state.pose, ds, dth);
        (ds, dth)
    }
}

/// Moves a pose by `ds` along its heading while turning by `dth` (midpoint rule), heading
/// wrapped to `(-pi, pi]`.
pub(crate) fn advance(p: Pose2, ds: Real, dth: Real) -> Pose2 {
    let mid = p.theta_rad + 0.5 * dth;
    Pose2::new(
        p.x_m + ds * mid.cos(),
        p.y_m + ds * mid.sin(),
        wrap_angle(p.theta_rad + dth),
    )
}

/// Wheel-odometry error model.
///
/// Each physics step's true increments `(ds, dtheta)` are measured as
/// `ds' = ds (1 + scale_bias) + N(0, alpha_trans |ds|)` and
/// `dtheta' = dtheta (1 + rot_scale_bias) + heading_bias_rad_per_m |ds| + N(0, alpha_rot |dtheta| + alpha_rot_per_m |ds|)`
/// (the arguments of `N` are variances):
/// the noise grows with the increments, and because the variances are proportional to them the
/// accumulated drift does not depend on the integration step. The biases are the systematic
/// part (wheel radius and track errors of a skid-steer base). Defaults: distance variance
/// 1e-4 m^2/m (1 cm sd after 1 m), heading variance 1e-4 rad^2/rad and 2e-6 rad^2/m, 1% scale
/// and 2% rotation-scale bias, 0.0002 rad/m heading drift: about 1.5 m of position error after
/// 100 m straight, the order of a P3-AT on grass.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OdometryConfig {
    /// Variance of the distance error per metre travelled, m^2/m.
    pub alpha_trans_m: Real,
    /// Variance of the heading error per radian turned, rad^2/rad.
    pub alpha_rot: Real,
    /// Variance of the heading error per metre travelled, rad^2/m.
    pub alpha_rot_per_m: Real,
    /// Relative error of the measured distance (0.01 = reads 1% long).
    pub scale_bias: Real,
    /// Relative error of the measured rotation.
    pub rot_scale_bias: Real,
    /// Systematic heading drift per metre travelled, radians per metre.
    pub heading_bias_rad_per_m: Real,
}

impl Default for OdometryConfig {
    fn default() -> Self {
        Self {
            alpha_trans_m: 1e-4,
            alpha_rot: 1e-4,
            alpha_rot_per_m: 2e-6,
            scale_bias: 0.01,
            rot_scale_bias: 0.02,
            heading_bias_rad_per_m: 0.0002,
        }
    }
}

impl OdometryConfig {
    /// No noise and no bias: odometry equals the truth.
    pub fn perfect() -> Self {
        Self {
            alpha_trans_m: 0.0,
            alpha_rot: 0.0,
            alpha_rot_per_m: 0.0,
            scale_bias: 0.0,
            rot_scale_bias: 0.0,
            heading_bias_rad_per_m: 0.0,
        }
    }

    pub(crate) fn validate(&self) -> Result<()> {
        non_negative("odometry.alpha_trans_m", self.alpha_trans_m)?;
        non_negative("odometry.alpha_rot", self.alpha_rot)?;
        non_negative("odometry.alpha_rot_per_m", self.alpha_rot_per_m)?;
        crate::error::finite("odometry.scale_bias", self.scale_bias)?;
        crate::error::finite("odometry.rot_scale_bias", self.rot_scale_bias)?;
        crate::error::finite(
            "odometry.heading_bias_rad_per_m",
            self.heading_bias_rad_per_m,
        )?;
        Ok(())
    }
}

/// Integrated wheel odometry: the robot's belief of its pose from measured increments, and
/// the covariance an odometry node would publish with it.
#[derive(Debug, Clone)]
pub struct Odometry {
    config: OdometryConfig,
    pose: Pose2,
    rng: Xoshiro256PlusPlus,
    /// Covariance of `(x, y, theta)`, propagated step by step (see [`Odometry::covariance`]).
    cov: Matrix3<Real>,
    /// Variances of the measured distance and rotation summed since the last
    /// [`Odometry::take_increment_variance`].
    increment_var: [Real; 2],
}

impl Odometry {
    /// Odometry starting at `pose`, drawing its noise from `rng`.
    ///
    /// Errors: [`crate::SimError::InvalidParameter`] for a negative variance or a non-finite
    /// bias.
    pub fn new(config: OdometryConfig, pose: Pose2, rng: Xoshiro256PlusPlus) -> Result<Self> {
        config.validate()?;
        Ok(Self {
            config,
            pose,
            rng,
            cov: Matrix3::zeros(),
            increment_var: [0.0; 2],
        })
    }

    /// The integrated odometry pose.
    pub fn pose(&self) -> Pose2 {
        self.pose
    }

    /// The covariance of [`Odometry::pose`] `(x, y, theta)` from the start (exact there), as
    /// the first-order propagation of each step's noise: with the midpoint step
    /// `x' = x + ds cos m`, `y' = y + ds sin m`, `theta' = theta + dtheta`,
    /// `m = theta + dtheta / 2`, `P' = F P F^T + G Q G^T` where `F` and `G` are the step's
    /// Jacobians in the state and in `(ds, dtheta)` and `Q = diag(alpha_trans |ds|,
    /// alpha_rot |dtheta| + alpha_rot_per_m |ds|)`, the variances the step's noise was drawn
    /// with (at the true increments), the Jacobians at the measured ones. The biases are not
    /// in it: like a real base's calibration errors, they are what the covariance does not
    /// know.
    pub fn covariance(&self) -> Matrix3<Real> {
        self.cov
    }

    /// The variances of the measured distance and rotation summed over the steps since the
    /// previous call (then reset): `(var ds, var dtheta)` of the motion over that span, from
    /// which a twist's covariance follows (divided by the span squared).
    pub fn take_increment_variance(&mut self) -> [Real; 2] {
        std::mem::take(&mut self.increment_var)
    }

    /// Measures one step's true increments and integrates them; returns the measured
    /// `(ds_m, dtheta_rad)`.
    pub fn integrate(&mut self, ds_m: Real, dtheta_rad: Real) -> (Real, Real) {
        let c = &self.config;
        // The step's noise variances (at the true increments), drawn with here and
        // propagated below.
        let q = [
            c.alpha_trans_m * ds_m.abs(),
            c.alpha_rot * dtheta_rad.abs() + c.alpha_rot_per_m * ds_m.abs(),
        ];
        let z1: f64 = StandardNormal.sample(&mut self.rng);
        let z2: f64 = StandardNormal.sample(&mut self.rng);
        let ds = ds_m * (1.0 + c.scale_bias) + z1 * q[0].sqrt();
        let dth = dtheta_rad * (1.0 + c.rot_scale_bias)
            + c.heading_bias_rad_per_m * ds_m.abs()
            + z2 * q[1].sqrt();
        let (sin, cos) = (self.pose.theta_rad + 0.5 * dth).sin_cos();
        let f = Matrix3::new(1.0, 0.0, -ds * sin, 0.0, 1.0, ds * cos, 0.0, 0.0, 1.0);
        let g = nalgebra::Matrix3x2::new(cos, -0.5 * ds * sin, sin, 0.5 * ds * cos, 0.0, 1.0);
        let q_m = nalgebra::Matrix2::new(q[0], 0.0, 0.0, q[1]);
        self.cov = f * self.cov * f.transpose() + g * q_m * g.transpose();
        self.increment_var[0] += q[0];
        self.increment_var[1] += q[1];
        self.pose = advance(self.pose, ds, dth);
        (ds, dth)
    }
}
