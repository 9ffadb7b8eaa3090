//! The path following controller block of the paper's Fig. 4 (Section 5, Algorithm 2 step 5):
//! a kinematic controller for a unicycle in the style of Andaluz et al. (2011).
//!
//! The controlled output is a point of interest `h` at distance `a` ahead of the wheel axis,
//!
//! ```text
//! h = [x + a cos theta, y + a sin theta]^T,   h_dot = J(theta) u,
//! J(theta) = [cos theta  -a sin theta; sin theta  a cos theta],   u = [v, w]^T,
//! ```
//!
//! and `J` is invertible for `a > 0`. With `P` the closest point of the path to `h`, `t` the
//! unit tangent there and `e = P - h` the position error, the control law is
//!
//! ```text
//! h_ref_dot = v_P t + l tanh(k e / l)          (tanh componentwise)
//! u = J(theta)^-1 h_ref_dot,   v_P = v_path / (1 + k_e |e|)
//! ```
//!
//! so that, away from the limits, `e_dot = -l tanh(k e / l)` along the normal: the error
//! decays exponentially near the path (rate `k`) and at a bounded speed `l` far from it, and the
//! desired speed along the path `v_P` falls while the error is large. `v` is then limited to
//! `[0, v_max]` (the robot drives forward) and `w` to `[-w_max, w_max]`.
//!
//! The path is a polyline ([`Path`]); the closest point is searched only forward from the last
//! one, over a bounded arc length ([`PathFollowingConfig::search_ahead_m`]), so the progress
//! index is monotone and a self-crossing path (the paper's eight) does not jump to the other
//! branch at the crossing. The window also bounds how far the projection can advance in one
//! step, so a robot pushed far off the path (by an obstacle) does not skip a stretch of it.

use crate::error::{Error, Result, finite, positive};
use crate::math::{Point2, Pose2, Vector2};

/// A reference path: a polyline of at least two distinct points, open or closed (a loop).
///
/// Consecutive duplicate points are dropped. `O(n)` memory for `n` vertices.
///
/// ```
/// use grovemap::Point2;
/// use grovemap::nav::Path;
/// let square = Path::closed(vec![
///     Point2::new(0.0, 0.0), Point2::new(10.0, 0.0),
///     Point2::new(10.0, 10.0), Point2::new(0.0, 10.0),
/// ])?;
/// assert_eq!(square.segments(), 4);
/// assert!((square.length_m() - 40.0).abs() < 1e-12);
/// # Ok::<(), grovemap::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Path {
    points: Vec<Point2>,
    /// Arc length at the start of each vertex, metres; one more entry than segments.
    s_m: Vec<f64>,
    closed: bool,
}

impl Path {
    /// An open path through `points` in order.
    ///
    /// Errors: a coordinate is not finite ([`Error::NonFinite`]); fewer than two distinct points
    /// ([`Error::InvalidParameter`], naming how many there are).
    pub fn open(points: Vec<Point2>) -> Result<Self> {
        Self::build(points, false)
    }

    /// A closed path: `points` in order and back to the first (do not repeat it).
    ///
    /// Errors: as [`Path::open`].
    pub fn closed(points: Vec<Point2>) -> Result<Self> {
        Self::build(points, true)
    }

    fn build(points: Vec<Point2>, closed: bool) -> Result<Self> {
        let mut pts: Vec<Point2> = Vec::with_capacity(points.len() + 1);
        for p in points {
            finite("path x", p.x)?;
            finite("path y", p.y)?;
            if pts.last().is_none_or(|q| (p - q).norm() > 0.0) {
                pts.push(p);
            }
        }
        if closed {
            while pts.len() > 1 && pts.last().is_some_and(|q| (q - pts[0]).norm() == 0.0) {
                pts.pop();
            }
            if pts.len() >= 2 {
                pts.push(pts[0]);
            }
        }
        if pts.len() < 2 {
            return Err(Error::InvalidParameter {
                name: "path points",
                value: pts.len() as f64,
                expected: "at least two distinct points",
            });
        }
        let mut s_m = Vec::with_capacity(pts.len());
        let mut s = 0.0;
        s_m.push(0.0);
        for w in pts.windows(2) {
            s += (w[1] - w[0]).norm();
            s_m.push(s);
        }
        Ok(Self {
            points: pts,
            s_m,
            closed,
        })
    }

    /// Whether the path is a loop.
    pub fn is_closed(&self) -> bool {
        self.closed
    }

    /// The number of segments (for a closed path, including the closing one).
    pub fn segments(&self) -> usize {
        self.points.len() - 1
    }

    /// The total length, metres.
    pub fn length_m(&self) -> f64 {
        self.s_m[self.s_m.len() - 1]
    }

    /// The vertices in order (a closed path repeats the first at the end).
    pub fn points(&self) -> &[Point2] {
        &self.points
    }

    /// The closest point of segment `i` to `q`: `(parameter in [0, 1], point, distance_m)`.
    fn project_on(&self, i: usize, q: Point2) -> (f64, Point2, f64) {
        let (a, b) = (self.points[i], self.points[i + 1]);
        let ab = b - a;
        let t = ((q - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
        let p = a + ab * t;
        (t, p, (q - p).norm())
    }

    fn segment_length_m(&self, i: usize) -> f64 {
        self.s_m[i + 1] - self.s_m[i]
    }

    fn tangent(&self, i: usize) -> Vector2 {
        (self.points[i + 1] - self.points[i]) / self.segment_length_m(i)
    }
}

/// Where the follower is along a path: the segment and the parameter on it of the last
/// closest point. Monotone: it only moves forward (and round, on a closed path).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathProgress {
    /// The segment index.
    pub segment: usize,
    /// The parameter on the segment, in `[0, 1)` (`1` only at the end of an open path: the
    /// end of any other segment is the start of the next).
    pub t: f64,
    /// Completed laps of a closed path: how many times the progress has come round to where
    /// the first step found it (not to the path's first vertex: a robot that starts near the
    /// end of the closing segment has not completed a lap when it passes the first vertex).
    pub laps: u64,
}

/// The gains and limits of the path follower (Andaluz et al. 2011 style; see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathFollowingConfig {
    /// Distance `a` of the point of interest ahead of the wheel axis, metres (> 0). Default 0.2.
    pub a_m: f64,
    /// Feedback gain `k`, 1/s (> 0). Default 1.0.
    pub k_per_s: f64,
    /// Saturation `l` of the error feedback, m/s (> 0). Default 0.5.
    pub l_sat_mps: f64,
    /// Desired speed along the path `v_path`, m/s (>= 0). Default 0.7 (the P3-AT's pace).
    pub speed_mps: f64,
    /// Slow-down `k_e` of the path speed with the error, 1/m (>= 0). Default 1.0.
    pub k_e_per_m: f64,
    /// Largest linear speed, m/s (> 0). Default 1.2.
    pub v_max_mps: f64,
    /// Largest angular speed of the follower's output, rad/s (> 0). Default 1.5. Inside a
    /// [`CautiousController`](super::CautiousController) the obstacle correction is added
    /// after it; the command's bound is [`FusionConfig::w_max_radps`](super::FusionConfig::w_max_radps).
    pub w_max_radps: f64,
    /// Arc length ahead of the last closest point searched for the next one, metres (> 0).
    /// Must exceed the distance the point of interest travels in one step. Default 3.0.
    pub search_ahead_m: f64,
}

impl Default for PathFollowingConfig {
    fn default() -> Self {
        Self {
            a_m: 0.2,
            k_per_s: 1.0,
            l_sat_mps: 0.5,
            speed_mps: 0.7,
            k_e_per_m: 1.0,
            v_max_mps: 1.2,
            w_max_radps: 1.5,
            search_ahead_m: 3.0,
        }
    }
}

impl PathFollowingConfig {
    /// Checks every field's range (see the field docs).
    ///
    /// Errors: [`Error::InvalidParameter`] naming the first bad field.
    pub fn validate(&self) -> Result<()> {
        positive("a_m", self.a_m)?;
        positive("k_per_s", self.k_per_s)?;
        positive("l_sat_mps", self.l_sat_mps)?;
        non_negative("speed_mps", self.speed_mps)?;
        non_negative("k_e_per_m", self.k_e_per_m)?;
        positive("v_max_mps", self.v_max_mps)?;
        positive("w_max_radps", self.w_max_radps)?;
        positive("search_ahead_m", self.search_ahead_m)?;
        Ok(())
    }
}

pub(crate) fn non_negative(name: &'static str, v: f64) -> Result<f64> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(Error::InvalidParameter {
            name,
            value: v,
            expected: "a non-negative finite number",
        })
    }
}

/// One output of the path follower: the desired velocities `u = [v, w]` and the tracking state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathCommand {
    /// Desired linear speed `v`, m/s, in `[0, v_max]`.
    pub v_mps: f64,
    /// Desired angular speed `w`, rad/s (counter-clockwise positive), in `[-w_max, w_max]`.
    pub w_radps: f64,
    /// Distance from the point of interest to its closest path point `|e|`, metres.
    pub error_m: f64,
    /// The closest path point, world frame.
    pub closest: Point2,
    /// Whether the end of an open path has been reached (the path speed is zero there).
    pub at_end: bool,
}

/// The path following controller: the law of the module docs with a monotone progress index.
///
/// ```
/// use grovemap::{Point2, Pose2};
/// use grovemap::nav::{Path, PathFollower, PathFollowingConfig};
/// let line = Path::open(vec![Point2::new(0.0, 0.0), Point2::new(100.0, 0.0)])?;
/// let mut follower = PathFollower::new(PathFollowingConfig::default())?;
/// // 1 m to the left of the line, facing along it: drive forward and turn right.
/// let u = follower.step(&Pose2::new(0.0, 1.0, 0.0), &line)?;
/// assert!(u.v_mps > 0.0 && u.w_radps < 0.0);
/// # Ok::<(), grovemap::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct PathFollower {
    config: PathFollowingConfig,
    progress: Option<PathProgress>,
    /// Passes of the path's first vertex since the first step (what the search counts).
    wraps: u64,
    /// Arc length of the first step's projection, metres (where laps are counted from).
    origin_s_m: f64,
}

impl PathFollower {
    /// A follower with `config`, with no progress yet (the first step searches the whole path).
    ///
    /// Errors: an invalid configuration ([`PathFollowingConfig::validate`]).
    pub fn new(config: PathFollowingConfig) -> Result<Self> {
        config.validate()?;
        Ok(Self {
            config,
            progress: None,
            wraps: 0,
            origin_s_m: 0.0,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &PathFollowingConfig {
        &self.config
    }

    /// The progress along the path, if a step has been taken.
    pub fn progress(&self) -> Option<PathProgress> {
        self.progress
    }

    /// Forgets the progress (for a new path): the next step searches the whole path again.
    pub fn reset(&mut self) {
        self.progress = None;
        self.wraps = 0;
    }

    /// The point of interest `h` of `pose`, world frame.
    pub fn point_of_interest(&self, pose: &Pose2) -> Point2 {
        pose.transform_point(Point2::new(self.config.a_m, 0.0))
    }

    /// One control step: projects the point of interest on `path` (forward of the last
    /// projection, over at most `search_ahead_m` of arc length, or the whole path on the first
    /// step) and returns `u`. `O(segments searched)`.
    ///
    /// Errors: a non-finite pose.
    pub fn step(&mut self, pose: &Pose2, path: &Path) -> Result<PathCommand> {
        finite("pose x", pose.x_m)?;
        finite("pose y", pose.y_m)?;
        finite("pose theta", pose.theta_rad)?;
        let cfg = self.config;
        let h = self.point_of_interest(pose);
        let first = self.progress.is_none();
        let (i, t, wraps) = self.project(h, path);
        let s_m = path.s_m[i] + t * path.segment_length_m(i);
        if first {
            self.origin_s_m = s_m;
        }
        self.wraps = wraps;
        let len = path.length_m();
        let travelled = wraps as f64 * len + s_m - self.origin_s_m;
        let prog = PathProgress {
            segment: i,
            t,
            laps: if path.closed {
                (travelled / len).floor().max(0.0) as u64
            } else {
                0
            },
        };
        self.progress = Some(prog);
        let closest = path.points[i] + (path.points[i + 1] - path.points[i]) * prog.t;
        let e = closest - h;
        let err = e.norm();
        let at_end = !path.closed && i + 1 == path.segments() && prog.t >= 1.0;
        let v_path = if at_end {
            0.0
        } else {
            cfg.speed_mps / (1.0 + cfg.k_e_per_m * err)
        };
        let tan = path.tangent(i);
        let l = cfg.l_sat_mps;
        let gain = cfg.k_per_s / l;
        let hx = v_path * tan.x + l * (gain * e.x).tanh();
        let hy = v_path * tan.y + l * (gain * e.y).tanh();
        let (s, c) = pose.theta_rad.sin_cos();
        // J^-1 = [cos, sin; -sin/a, cos/a]
        let v = c * hx + s * hy;
        let mut w = (-s * hx + c * hy) / cfg.a_m;
        // The reference straight behind (within 1e-9 rad): v < 0 is clamped to 0 and w is 0,
        // an equilibrium in which the robot would stand still (unstable, but exact for a
        // robot placed facing backwards on the path). Turn round, to the left.
        if v < 0.0 && w.abs() * cfg.a_m <= 1e-9 * hx.hypot(hy) {
            w = cfg.w_max_radps;
        }
        Ok(PathCommand {
            v_mps: v.clamp(0.0, cfg.v_max_mps),
            w_radps: w.clamp(-cfg.w_max_radps, cfg.w_max_radps),
            error_m: err,
            closest,
            at_end,
        })
    }

    /// The closest point of `path` to `h`, forward of the last one: `(segment, t, passes of
    /// the first vertex)`. A point at the end of a segment is taken as the start of the next
    /// (at a corner both are the same point, but only the next segment's tangent leads on:
    /// with the last one's, the path speed and the pull back to the corner cancel and a robot
    /// that overshot a corner of 90 degrees or more would stand still).
    fn project(&self, h: Point2, path: &Path) -> (usize, f64, u64) {
        let n = path.segments();
        let (segment, t, wraps) = self.closest_forward(h, path);
        if t >= 1.0 {
            if segment + 1 < n {
                return (segment + 1, 0.0, wraps);
            }
            if path.closed {
                return (0, 0.0, wraps + 1);
            }
        }
        (segment, t, wraps)
    }

    fn closest_forward(&self, h: Point2, path: &Path) -> (usize, f64, u64) {
        let n = path.segments();
        let Some(start) = self.progress.filter(|p| p.segment < n) else {
            // First step: the closest point of the whole path.
            let mut best = (f64::INFINITY, 0, 0.0);
            for i in 0..n {
                let (t, _, d) = path.project_on(i, h);
                if d < best.0 {
                    best = (d, i, t);
                }
            }
            return (best.1, best.2, 0);
        };
        // Forward search from the last projection, over search_ahead_m of arc length.
        let mut best = (f64::INFINITY, start.segment, start.t, self.wraps);
        let mut ahead = -start.t * path.segment_length_m(start.segment);
        let (mut i, mut laps) = (start.segment, self.wraps);
        let mut first = true;
        for _ in 0..=n {
            let (t, _, d) = path.project_on(i, h);
            // On the starting segment, never move back.
            let t = if first { t.max(start.t) } else { t };
            let d = if first {
                (h - (path.points[i] + (path.points[i + 1] - path.points[i]) * t)).norm()
            } else {
                d
            };
            if d < best.0 {
                best = (d, i, t, laps);
            }
            first = false;
            ahead += path.segment_length_m(i);
            if ahead >= self.config.search_ahead_m {
                break;
            }
            if i + 1 < n {
                i += 1;
            } else if path.closed {
                i = 0;
                laps += 1;
            } else {
                break;
            }
        }
        (best.1, best.2, best.3)
    }
}
