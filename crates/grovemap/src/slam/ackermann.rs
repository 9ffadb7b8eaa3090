//! The Ackermann (car-like) model of the Victoria Park ute: rear-wheel encoder speed and front
//! steering angle.

use nalgebra::{Matrix2, Matrix3, Matrix3x2};

use super::motion::{MotionModel, MotionPrediction};
use crate::error::{Error, Result};
use crate::math::{Pose2, Real};

/// One dead-reckoning reading of a car-like vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AckermannControl {
    /// Speed measured by the wheel encoder (not yet at the rear-axle centre), metres per second.
    pub speed_mps: Real,
    /// Front wheel steering angle, radians; positive turns left (counter-clockwise).
    pub steering_rad: Real,
}

/// Where the encoder and the laser sit on a car-like vehicle (ACFR's car drawing; Guivant and
/// Nebot 2001).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AckermannGeometry {
    /// `L`: wheel base, rear to front axle, metres.
    pub wheelbase_m: Real,
    /// `H`: lateral offset of the encoder wheel (rear left) from the rear-axle centre, metres.
    pub encoder_offset_m: Real,
    /// `a`: how far the laser sits ahead of the front axle, metres.
    pub laser_ahead_m: Real,
    /// `b`: how far the laser sits left of the centre line, metres.
    pub laser_left_m: Real,
}

impl AckermannGeometry {
    /// The Victoria Park ute (`acfr_info.txt`): `L = 2.83`, `H = 0.76`, `a = 0.95`, `b = 0.50` m.
    pub const VICTORIA_PARK: Self = Self {
        wheelbase_m: 2.83,
        encoder_offset_m: 0.76,
        laser_ahead_m: 0.95,
        laser_left_m: 0.50,
    };

    /// The laser's pose in the vehicle frame (origin at the rear-axle centre, x forward, y
    /// left): `(L + a, b)`, facing forward.
    pub fn laser_mount(&self) -> Pose2 {
        Pose2::new(
            self.wheelbase_m + self.laser_ahead_m,
            self.laser_left_m,
            0.0,
        )
    }
}

/// The ACFR kinematic model of a car-like vehicle (Guivant and Nebot, IEEE T-RA 17(3), 2001),
/// integrated with one Euler step per control, for the pose `(x, y, phi)` of the rear-axle
/// centre:
///
/// ```text
/// v_c    = v_e / (1 - tan(alpha) H / L)          encoder speed -> rear-axle centre speed
/// x'     = x   + dt v_c cos(phi)
/// y'     = y   + dt v_c sin(phi)
/// phi'   = phi + dt v_c tan(alpha) / L
/// ```
///
/// Noise: the encoder speed and the steering angle carry independent errors with standard
/// deviations `sd(v_e) = k_v |v_e| + c_v` and `sd(alpha)`, each independent from one
/// `noise_period_s` to the next (the logger's sampling period, 25 ms at Victoria Park). A step
/// of `dt` then gets `M = diag(sd(v_e)^2, sd(alpha)^2) * noise_period_s / dt`, so the pose
/// variance added over a stretch of time does not depend on how it is cut into steps (the
/// `1/dt` makes `Q = V M V^T` grow like `dt`, not `dt^2`). `Q = V M V^T`, `V = df/d(v_e, alpha)`.
///
/// ```
/// use grovemap::Pose2;
/// use grovemap::slam::{AckermannControl, AckermannGeometry, AckermannModel, MotionModel};
/// let model = AckermannModel::new(AckermannGeometry::VICTORIA_PARK, 0.05, 0.05, 0.02, 0.025)?;
/// let u = AckermannControl { speed_mps: 2.0, steering_rad: 0.0 };
/// let step = model.predict(Pose2::identity(), &u, 0.025);
/// assert!((step.pose.x_m - 0.05).abs() < 1e-12); // straight: v_c = v_e
/// # Ok::<(), grovemap::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AckermannModel {
    geometry: AckermannGeometry,
    k_v: Real,
    c_v_mps: Real,
    steering_sd_rad: Real,
    noise_period_s: Real,
}

impl AckermannModel {
    /// A model of a vehicle with `geometry` and the noise described above: `k_v` (relative speed
    /// error), `c_v_mps` (absolute speed error, m/s), `steering_sd_rad` and `noise_period_s`.
    ///
    /// Errors: [`Error::InvalidParameter`] for a non-positive wheel base or noise period, a
    /// non-finite geometry value, or a negative or non-finite noise coefficient.
    pub fn new(
        geometry: AckermannGeometry,
        k_v: Real,
        c_v_mps: Real,
        steering_sd_rad: Real,
        noise_period_s: Real,
    ) -> Result<Self> {
        if !(geometry.wheelbase_m.is_finite() && geometry.wheelbase_m > 0.0) {
            return Err(Error::InvalidParameter {
                name: "wheelbase_m",
                value: geometry.wheelbase_m,
                expected: "a positive finite length",
            });
        }
        for (name, v) in [
            ("encoder_offset_m", geometry.encoder_offset_m),
            ("laser_ahead_m", geometry.laser_ahead_m),
            ("laser_left_m", geometry.laser_left_m),
        ] {
            if !v.is_finite() {
                return Err(Error::InvalidParameter {
                    name,
                    value: v,
                    expected: "a finite length",
                });
            }
        }
        for (name, v) in [
            ("k_v", k_v),
            ("c_v_mps", c_v_mps),
            ("steering_sd_rad", steering_sd_rad),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::InvalidParameter {
                    name,
                    value: v,
                    expected: "a finite number >= 0",
                });
            }
        }
        if !(noise_period_s.is_finite() && noise_period_s > 0.0) {
            return Err(Error::InvalidParameter {
                name: "noise_period_s",
                value: noise_period_s,
                expected: "a positive finite time",
            });
        }
        Ok(Self {
            geometry,
            k_v,
            c_v_mps,
            steering_sd_rad,
            noise_period_s,
        })
    }

    /// The vehicle geometry.
    pub fn geometry(&self) -> &AckermannGeometry {
        &self.geometry
    }

    /// The rear-axle centre speed `v_c = v_e / (1 - tan(alpha) H / L)`, metres per second.
    pub fn centre_speed_mps(&self, control: &AckermannControl) -> Real {
        let g = &self.geometry;
        control.speed_mps / (1.0 - control.steering_rad.tan() * g.encoder_offset_m / g.wheelbase_m)
    }
}

impl MotionModel for AckermannModel {
    type Control = AckermannControl;

    fn predict(&self, pose: Pose2, control: &AckermannControl, dt_s: f64) -> MotionPrediction {
        if dt_s <= 0.0 || dt_s.is_nan() {
            return MotionPrediction {
                pose,
                jacobian_pose: Matrix3::identity(),
                noise_cov: Matrix3::zeros(),
            };
        }
        let g = &self.geometry;
        let (l, h) = (g.wheelbase_m, g.encoder_offset_m);
        let alpha = control.steering_rad;
        let ve = control.speed_mps;
        let tan_a = alpha.tan();
        let sec2 = 1.0 + tan_a * tan_a;
        let denom = 1.0 - tan_a * h / l;
        let k = 1.0 / denom;
        let vc = ve * k;
        let dvc_dalpha = ve * (h / l) * sec2 / (denom * denom);
        let (s, c) = pose.theta_rad.sin_cos();
        let new_pose = Pose2::new(
            pose.x_m + dt_s * vc * c,
            pose.y_m + dt_s * vc * s,
            pose.theta_rad + dt_s * vc * tan_a / l,
        );
        let f = Matrix3::new(
            1.0,
            0.0,
            -dt_s * vc * s,
            0.0,
            1.0,
            dt_s * vc * c,
            0.0,
            0.0,
            1.0,
        );
        let v = Matrix3x2::new(
            dt_s * k * c,
            dt_s * dvc_dalpha * c,
            dt_s * k * s,
            dt_s * dvc_dalpha * s,
            dt_s * k * tan_a / l,
            dt_s / l * (dvc_dalpha * tan_a + vc * sec2),
        );
        let sd_v = self.k_v * ve.abs() + self.c_v_mps;
        let scale = self.noise_period_s / dt_s;
        let m = Matrix2::new(
            sd_v * sd_v * scale,
            0.0,
            0.0,
            self.steering_sd_rad * self.steering_sd_rad * scale,
        );
        MotionPrediction {
            pose: new_pose,
            jacobian_pose: f,
            noise_cov: v * m * v.transpose(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn numeric_jacobian(
        model: &AckermannModel,
        pose: Pose2,
        u: &AckermannControl,
        dt: f64,
    ) -> Matrix3<f64> {
        let mut j = Matrix3::zeros();
        let eps = 1e-6;
        for col in 0..3 {
            let mut p = [pose.x_m, pose.y_m, pose.theta_rad];
            let mut m = p;
            p[col] += eps;
            m[col] -= eps;
            let fp = model.predict(Pose2::new(p[0], p[1], p[2]), u, dt).pose;
            let fm = model.predict(Pose2::new(m[0], m[1], m[2]), u, dt).pose;
            j[(0, col)] = (fp.x_m - fm.x_m) / (2.0 * eps);
            j[(1, col)] = (fp.y_m - fm.y_m) / (2.0 * eps);
            j[(2, col)] = (fp.theta_rad - fm.theta_rad) / (2.0 * eps);
        }
        j
    }

    #[test]
    fn jacobian_matches_finite_differences_and_noise_scales_with_dt() {
        let model =
            AckermannModel::new(AckermannGeometry::VICTORIA_PARK, 0.05, 0.05, 0.02, 0.025).unwrap();
        let pose = Pose2::new(1.0, -2.0, 0.7);
        let u = AckermannControl {
            speed_mps: 3.0,
            steering_rad: 0.2,
        };
        let step = model.predict(pose, &u, 0.025);
        let num = numeric_jacobian(&model, pose, &u, 0.025);
        assert!((step.jacobian_pose - num).norm() < 1e-8);
        // Turning left with a positive steering angle.
        assert!(step.pose.theta_rad > pose.theta_rad);
        // Q grows like dt: two half steps add about what one full step adds.
        let q1 = model.predict(pose, &u, 0.05).noise_cov;
        let q2 = model.predict(pose, &u, 0.025).noise_cov;
        assert!(((q1[(0, 0)] / q2[(0, 0)]) - 2.0).abs() < 1e-9);
        // A zero step changes nothing.
        let z = model.predict(pose, &u, 0.0);
        assert_eq!(z.pose, pose);
        assert_eq!(z.noise_cov, Matrix3::zeros());
        assert!(
            AckermannModel::new(
                AckermannGeometry {
                    wheelbase_m: 0.0,
                    ..AckermannGeometry::VICTORIA_PARK
                },
                0.0,
                0.0,
                0.0,
                0.025
            )
            .is_err()
        );
    }
}
