//! The range-bearing measurement model of a tree seen from a laser mounted on the robot.

use nalgebra::{Matrix2, Matrix2x3, Vector2 as NVector2};

use crate::math::{Point2, Pose2, Real, Vector2, wrap_angle};

/// A range-bearing measurement of a trunk centre, taken from the sensor.
///
/// The range is measured from the sensor's position; the bearing is measured in the robot's
/// axes, counter-clockwise from the robot's forward direction (0 ahead, `+pi/2` to the left),
/// i.e. the paper's bearing `z_{t,i,theta}` (0 right, `pi` left, Section 4) minus `pi/2` for a
/// sensor that faces forward. With the sensor at `s` in the robot frame, a tree at `m` seen from
/// pose `(x, y, theta)` gives `range = |m - S|` and `bearing = atan2(m - S) - theta`, where `S`
/// is `s` in the world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RangeBearing {
    /// Distance from the sensor to the trunk centre, metres.
    pub range_m: Real,
    /// Direction of the trunk centre, radians counter-clockwise from the robot's forward axis.
    pub bearing_rad: Real,
}

impl RangeBearing {
    /// The measurement from a point in the sensor-centred robot axes.
    pub fn from_point(p: Point2) -> Self {
        Self {
            range_m: p.coords.norm(),
            bearing_rad: p.y.atan2(p.x),
        }
    }

    /// The point this measurement names, in the sensor-centred robot axes.
    pub fn to_point(&self) -> Point2 {
        let (s, c) = self.bearing_rad.sin_cos();
        Point2::new(self.range_m * c, self.range_m * s)
    }
}

/// The predicted measurement of a landmark and its Jacobians, for the EKF update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Predicted {
    /// `h(x, m)`, bearing wrapped to `(-pi, pi]`.
    pub z: NVector2<Real>,
    /// `dh/d(x, y, theta)`.
    pub h_pose: Matrix2x3<Real>,
    /// `dh/dm`.
    pub h_landmark: Matrix2<Real>,
}

/// The sensor's world position for a robot pose, and its derivative with respect to theta.
fn sensor_world(pose: Pose2, sensor_m: Vector2) -> (Point2, Vector2) {
    let (s, c) = pose.theta_rad.sin_cos();
    let p = Point2::new(
        pose.x_m + c * sensor_m.x - s * sensor_m.y,
        pose.y_m + s * sensor_m.x + c * sensor_m.y,
    );
    let d_theta = Vector2::new(
        -s * sensor_m.x - c * sensor_m.y,
        c * sensor_m.x - s * sensor_m.y,
    );
    (p, d_theta)
}

/// `h(x, m)` with its Jacobians, or `None` if the landmark sits on the sensor.
pub(crate) fn predict(pose: Pose2, sensor_m: Vector2, landmark: Point2) -> Option<Predicted> {
    let (s, ds_dtheta) = sensor_world(pose, sensor_m);
    let d = landmark - s;
    let q = d.norm_squared();
    if q.is_nan() || q <= 1e-12 {
        return None;
    }
    let r = q.sqrt();
    let z = NVector2::new(r, wrap_angle(d.y.atan2(d.x) - pose.theta_rad));
    let h_landmark = Matrix2::new(d.x / r, d.y / r, -d.y / q, d.x / q);
    let dr_dtheta = -(d.x * ds_dtheta.x + d.y * ds_dtheta.y) / r;
    let db_dtheta = (d.y * ds_dtheta.x - d.x * ds_dtheta.y) / q - 1.0;
    let h_pose = Matrix2x3::new(-d.x / r, -d.y / r, dr_dtheta, d.y / q, -d.x / q, db_dtheta);
    Some(Predicted {
        z,
        h_pose,
        h_landmark,
    })
}

/// The inverse model: the landmark a measurement names, and `dm/d(x, y, theta)`,
/// `dm/d(range, bearing)`.
pub(crate) fn invert(
    pose: Pose2,
    sensor_m: Vector2,
    z: &RangeBearing,
) -> (Point2, Matrix2x3<Real>, Matrix2<Real>) {
    let (s, ds_dtheta) = sensor_world(pose, sensor_m);
    let (sn, cs) = (pose.theta_rad + z.bearing_rad).sin_cos();
    let m = Point2::new(s.x + z.range_m * cs, s.y + z.range_m * sn);
    let g_pose = Matrix2x3::new(
        1.0,
        0.0,
        ds_dtheta.x - z.range_m * sn,
        0.0,
        1.0,
        ds_dtheta.y + z.range_m * cs,
    );
    let g_z = Matrix2::new(cs, -z.range_m * sn, sn, z.range_m * cs);
    (m, g_pose, g_z)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobians_match_finite_differences_and_invert_is_the_inverse() {
        let sensor = Vector2::new(3.78, 0.5);
        let pose = Pose2::new(2.0, 1.0, 0.4);
        let m = Point2::new(14.0, 9.0);
        let p = predict(pose, sensor, m).unwrap();
        let eps = 1e-6;
        for k in 0..3 {
            let mut a = [pose.x_m, pose.y_m, pose.theta_rad];
            let mut b = a;
            a[k] += eps;
            b[k] -= eps;
            let za = predict(Pose2::new(a[0], a[1], a[2]), sensor, m).unwrap().z;
            let zb = predict(Pose2::new(b[0], b[1], b[2]), sensor, m).unwrap().z;
            let num = (za - zb) / (2.0 * eps);
            assert!((num - p.h_pose.column(k)).norm() < 1e-7, "pose column {k}");
        }
        for k in 0..2 {
            let mut a = m;
            let mut b = m;
            a[k] += eps;
            b[k] -= eps;
            let num = (predict(pose, sensor, a).unwrap().z - predict(pose, sensor, b).unwrap().z)
                / (2.0 * eps);
            assert!(
                (num - p.h_landmark.column(k)).norm() < 1e-7,
                "landmark column {k}"
            );
        }
        let z = RangeBearing {
            range_m: p.z[0],
            bearing_rad: p.z[1],
        };
        let (back, g_pose, g_z) = invert(pose, sensor, &z);
        assert!((back - m).norm() < 1e-9);
        // dm/dz is the inverse of dh/dm; dm/dx = -(dh/dm)^-1 dh/dx.
        assert!((g_z * p.h_landmark - Matrix2::identity()).norm() < 1e-9);
        assert!((g_pose + g_z * p.h_pose).norm() < 1e-9);
        let q = RangeBearing::from_point(Point2::new(3.0, 4.0));
        assert!((q.range_m - 5.0).abs() < 1e-12);
        assert!((q.to_point() - Point2::new(3.0, 4.0)).norm() < 1e-12);
    }
}
