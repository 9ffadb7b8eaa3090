//! Replaying a log: controls and scans merged by time through a filter, and trajectories
//! compared with a reference (GPS).

use super::detect::TreeDetection;
use super::ekf::{EkfSlam, UpdateReport};
use super::motion::MotionModel;
use crate::error::Result;
use crate::math::{Point2, Pose2, Real, wrap_angle};

/// One pose of a trajectory, at a time, seconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrajectoryPoint {
    /// Time, seconds (the log's time base).
    pub t_s: Real,
    /// The pose estimate at that time.
    pub pose: Pose2,
}

/// A trajectory: poses in non-decreasing time.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trajectory {
    points: Vec<TrajectoryPoint>,
}

impl Trajectory {
    /// The trajectory of these points, sorted by time (stable).
    pub fn new(mut points: Vec<TrajectoryPoint>) -> Self {
        points.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
        Self { points }
    }

    /// The points, in time order.
    pub fn points(&self) -> &[TrajectoryPoint] {
        &self.points
    }

    /// The pose at `t_s` by linear interpolation between the neighbouring points (heading
    /// along the shorter arc), or `None` outside the trajectory's time span. `O(log n)`.
    pub fn interpolate(&self, t_s: Real) -> Option<Pose2> {
        let first = self.points.first()?;
        let last = self.points.last()?;
        if !(t_s >= first.t_s && t_s <= last.t_s) {
            return None;
        }
        let i = self.points.partition_point(|p| p.t_s <= t_s);
        if i == 0 {
            return Some(first.pose);
        }
        let a = &self.points[i - 1];
        let Some(b) = self.points.get(i) else {
            return Some(a.pose);
        };
        let span = b.t_s - a.t_s;
        let w = if span > 0.0 {
            (t_s - a.t_s) / span
        } else {
            0.0
        };
        let dth = wrap_angle(b.pose.theta_rad - a.pose.theta_rad);
        Some(Pose2::new(
            a.pose.x_m + w * (b.pose.x_m - a.pose.x_m),
            a.pose.y_m + w * (b.pose.y_m - a.pose.y_m),
            wrap_angle(a.pose.theta_rad + w * dth),
        ))
    }

    /// The position errors against reference positions `(t_s, p)` that fall inside the
    /// trajectory's time span, as `(t_s, estimate, reference)` triples.
    pub fn pair_with(&self, reference: &[(Real, Point2)]) -> Vec<(Real, Point2, Point2)> {
        reference
            .iter()
            .filter_map(|&(t, p)| self.interpolate(t).map(|q| (t, q.position(), p)))
            .collect()
    }
}

/// The root mean square of the distances between paired points, metres (`None` if empty).
pub fn rms_distance(pairs: &[(Real, Point2, Point2)]) -> Option<Real> {
    if pairs.is_empty() {
        return None;
    }
    let ss: Real = pairs.iter().map(|(_, a, b)| (a - b).norm_squared()).sum();
    Some((ss / pairs.len() as Real).sqrt())
}

/// The rigid motion `T` (rotation then translation) minimising `sum |T a_i - b_i|^2` over
/// paired points (the 2-D Kabsch / Umeyama solution without scale), as a pose: `T a =
/// pose.transform_point(a)`. `None` for no pairs.
pub fn fit_rigid(pairs: &[(Real, Point2, Point2)]) -> Option<Pose2> {
    if pairs.is_empty() {
        return None;
    }
    let n = pairs.len() as Real;
    let (mut ca, mut cb) = (Point2::origin().coords, Point2::origin().coords);
    for (_, a, b) in pairs {
        ca += a.coords;
        cb += b.coords;
    }
    ca /= n;
    cb /= n;
    let (mut sxx, mut sxy) = (0.0, 0.0);
    for (_, a, b) in pairs {
        let (u, v) = (a.coords - ca, b.coords - cb);
        sxx += u.x * v.x + u.y * v.y;
        sxy += u.x * v.y - u.y * v.x;
    }
    let theta = sxy.atan2(sxx);
    let (s, c) = theta.sin_cos();
    let t = cb - nalgebra::Vector2::new(c * ca.x - s * ca.y, s * ca.x + c * ca.y);
    Some(Pose2::new(t.x, t.y, theta))
}

/// Replays a log through the filter: `controls` are `(t_s, control)` in time order, each held
/// until the next one's time (zero-order hold); `scans` are `(t_s, detections)` in time order,
/// each applied at its time, after predicting up to it. Scans before the first control or
/// after the last control's time are skipped. `on_scan` sees every update's report.
///
/// Returns the trajectory: the pose after each control interval and after each scan update.
/// Pure and deterministic: `O(controls * N + scans * (detections N^2))`.
///
/// Errors: as [`EkfSlam::predict`] and [`EkfSlam::update`].
pub fn replay<M, F>(
    slam: &mut EkfSlam<M>,
    controls: &[(Real, M::Control)],
    scans: &[(Real, Vec<TreeDetection>)],
    mut on_scan: F,
) -> Result<Trajectory>
where
    M: MotionModel,
    F: FnMut(Real, &UpdateReport),
{
    let mut out = Vec::with_capacity(controls.len() + scans.len());
    let Some(&(t0, _)) = controls.first() else {
        return Ok(Trajectory::default());
    };
    out.push(TrajectoryPoint {
        t_s: t0,
        pose: slam.pose(),
    });
    let mut s = scans.partition_point(|(t, _)| *t < t0);
    for (k, (t_k, u)) in controls.iter().enumerate() {
        let t_end = controls.get(k + 1).map_or(*t_k, |c| c.0);
        let mut t = *t_k;
        while let Some((t_scan, dets)) = scans.get(s) {
            if *t_scan > t_end || (*t_scan == t_end && k + 1 < controls.len()) {
                break;
            }
            slam.predict(u, (t_scan - t).max(0.0))?;
            t = t.max(*t_scan);
            let report = slam.update(dets)?;
            on_scan(*t_scan, &report);
            out.push(TrajectoryPoint {
                t_s: *t_scan,
                pose: report.pose,
            });
            s += 1;
        }
        if t_end > t {
            slam.predict(u, t_end - t)?;
            out.push(TrajectoryPoint {
                t_s: t_end,
                pose: slam.pose(),
            });
        }
    }
    Ok(Trajectory::new(out))
}
