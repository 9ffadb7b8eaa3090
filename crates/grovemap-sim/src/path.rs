//! The robot's reference path (the paper's eight-shaped loop along the grove trails) and a
//! simple pure-pursuit follower.
//!
//! The Section 6 runs (weeds, workers, slam, coverage) steer with [`PurePursuit`] on the
//! *true* pose: their subject is the map, and a trajectory that does not depend on how well
//! SLAM did keeps runs comparable across settings. The paper drives them with the Andaluz et
//! al. (2011) controller of Section 5; the closed-loop trial of Section 7 does
//! ([`crate::trial`], `grovemap::nav::CautiousController` on the SLAM pose).

use grovemap::{Point2, Pose2, Real, RegularGrove, wrap_angle};
use serde::{Deserialize, Serialize};

use crate::error::{Result, SimError, positive};

/// A reference path: a polyline in the world frame, metres, with cumulative arc lengths.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferencePath {
    points: Vec<Point2>,
    cum_s: Vec<Real>,
}

impl ReferencePath {
    /// A path through `points` (at least two, consecutive duplicates removed).
    ///
    /// Errors: [`SimError::DegeneratePath`] for fewer than two distinct points;
    /// [`SimError::InvalidParameter`] for a non-finite point.
    pub fn new(points: Vec<Point2>) -> Result<Self> {
        let mut pts: Vec<Point2> = Vec::with_capacity(points.len());
        for p in points {
            crate::error::finite("path point x", p.x)?;
            crate::error::finite("path point y", p.y)?;
            if pts.last().is_none_or(|q| (p - q).norm() > 1e-9) {
                pts.push(p);
            }
        }
        if pts.len() < 2 {
            return Err(SimError::DegeneratePath {
                what: "reference path",
                reason: "fewer than two distinct points",
            });
        }
        let mut cum_s = Vec::with_capacity(pts.len());
        let mut s = 0.0;
        cum_s.push(0.0);
        for w in pts.windows(2) {
            s += (w[1] - w[0]).norm();
            cum_s.push(s);
        }
        Ok(Self { points: pts, cum_s })
    }

    /// The eight-shaped loop along the trails of `grove` (paper Section 6), `laps` times.
    ///
    /// With rows along +x, the trails are the inter-row corridors (half-way between rows), the
    /// headlands `margin_m` beyond the first and last trees, and the outer trails half a row
    /// spacing beyond the first and last rows. One lap starts at the west end of the middle
    /// corridor `c = (rows - 1) / 2` (between rows `c` and `c + 1`, the grove's middle for the
    /// default 9 rows) and draws the two loops of an eight in opposite senses: east along the
    /// middle corridor, south along the east headland, west along the south trail, north along
    /// the west headland back to the middle corridor (the lower loop, clockwise); east along the
    /// middle corridor again, north along the east headland, west along the north trail, south
    /// along the west headland (the upper loop, counter-clockwise). A one-row grove has no
    /// corridor: its middle trail is the south trail.
    ///
    /// Errors: [`SimError::InvalidParameter`] for zero laps or a margin that is not positive.
    pub fn eight(grove: &RegularGrove, margin_m: Real, laps: u32) -> Result<Self> {
        positive("path.margin_m", margin_m)?;
        if laps == 0 {
            return Err(SimError::InvalidParameter {
                name: "path.laps",
                value: 0.0,
                expected: "at least 1",
            });
        }
        let l = grove.layout();
        let d = l.row_spacing_m;
        let x_w = -margin_m;
        let x_e = f64::from(l.trees_per_row - 1) * l.tree_spacing_m + margin_m;
        let y_s = -0.5 * d;
        let y_n = (f64::from(l.rows) - 0.5) * d;
        let y_m = (f64::from((l.rows - 1) / 2) + 0.5) * d;
        let y_m = if l.rows == 1 { y_s } else { y_m };
        let to_world = |x: Real, y: Real| {
            let (s, c) = l.heading_rad.sin_cos();
            Point2::new(l.origin.x + c * x - s * y, l.origin.y + s * x + c * y)
        };
        let lap = [
            (x_w, y_m),
            (x_e, y_m),
            (x_e, y_s),
            (x_w, y_s),
            (x_w, y_m),
            (x_e, y_m),
            (x_e, y_n),
            (x_w, y_n),
        ];
        let mut pts = Vec::with_capacity(8 * laps as usize + 1);
        for _ in 0..laps {
            pts.extend(lap.iter().map(|&(x, y)| to_world(x, y)));
        }
        pts.push(to_world(x_w, y_m));
        Self::new(pts)
    }

    /// A loop through two corridors of `grove` (Section 7's trial): east along corridor `a`,
    /// round the east headland to corridor `b`, west along it, round the west headland, `laps`
    /// times. Corridor `k` lies between rows `k` and `k + 1`; `-1` and `rows - 1` are the outer
    /// trails.
    ///
    /// Errors: [`SimError::InvalidParameter`] for zero laps, a margin that is not positive or a
    /// corridor outside `-1..rows`, or `a == b`.
    pub fn corridor_loop(
        grove: &RegularGrove,
        a: i32,
        b: i32,
        margin_m: Real,
        laps: u32,
    ) -> Result<Self> {
        positive("path.margin_m", margin_m)?;
        let l = grove.layout();
        let rows = l.rows as i32;
        for k in [a, b] {
            if !(-1..rows).contains(&k) {
                return Err(SimError::InvalidParameter {
                    name: "path.corridors",
                    value: f64::from(k),
                    expected: "corridors between -1 and rows - 1",
                });
            }
        }
        if a == b || laps == 0 {
            return Err(SimError::InvalidParameter {
                name: if laps == 0 {
                    "path.laps"
                } else {
                    "path.corridors"
                },
                value: f64::from(if laps == 0 { 0 } else { a }),
                expected: "two different corridors and at least one lap",
            });
        }
        let y = |k: i32| (f64::from(k) + 0.5) * l.row_spacing_m;
        let x_w = -margin_m;
        let x_e = f64::from(l.trees_per_row - 1) * l.tree_spacing_m + margin_m;
        let to_world = |x: Real, y: Real| {
            let (s, c) = l.heading_rad.sin_cos();
            Point2::new(l.origin.x + c * x - s * y, l.origin.y + s * x + c * y)
        };
        let mut pts = Vec::new();
        for _ in 0..laps {
            pts.push(to_world(x_w, y(a)));
            pts.push(to_world(x_e, y(a)));
            pts.push(to_world(x_e, y(b)));
            pts.push(to_world(x_w, y(b)));
        }
        pts.push(to_world(x_w, y(a)));
        Self::new(pts)
    }

    /// The points.
    pub fn points(&self) -> &[Point2] {
        &self.points
    }

    /// The total length, metres.
    pub fn length_m(&self) -> Real {
        self.cum_s.last().copied().unwrap_or(0.0)
    }

    /// The point at arc length `s_m` (clamped).
    pub fn point_at(&self, s_m: Real) -> Point2 {
        let s_m = s_m.clamp(0.0, self.length_m());
        let i = self
            .cum_s
            .partition_point(|&c| c <= s_m)
            .clamp(1, self.points.len() - 1);
        let (a, b) = (self.points[i - 1], self.points[i]);
        let len = self.cum_s[i] - self.cum_s[i - 1];
        a + (b - a) * ((s_m - self.cum_s[i - 1]) / len)
    }

    /// The starting pose: the first point, facing the second.
    pub fn start_pose(&self) -> Pose2 {
        let (a, b) = (self.points[0], self.points[1]);
        Pose2::new(a.x, a.y, (b.y - a.y).atan2(b.x - a.x))
    }

    /// The arc length of the point of segments `from..` (searched forward over at most
    /// `window_m` of arc) nearest to `p`: the progress of a follower.
    fn project_forward(&self, p: Point2, from_s: Real, window_m: Real) -> Real {
        let mut best = (Real::INFINITY, from_s);
        let i0 = self
            .cum_s
            .partition_point(|&c| c <= from_s)
            .clamp(1, self.points.len() - 1);
        for i in i0..self.points.len() {
            if self.cum_s[i - 1] > from_s + window_m {
                break;
            }
            let (a, b) = (self.points[i - 1], self.points[i]);
            let ab = b - a;
            let len2 = ab.norm_squared();
            let u = ((p - a).dot(&ab) / len2).clamp(0.0, 1.0);
            let s = (self.cum_s[i - 1] + u * len2.sqrt()).max(from_s);
            let q = self.point_at(s);
            let d = (p - q).norm_squared();
            if d < best.0 {
                best = (d, s);
            }
        }
        best.1.min(from_s + window_m)
    }
}

/// Parameters of the pure-pursuit follower.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FollowerConfig {
    /// Cruise speed, metres per second (the robot's limit still applies).
    pub speed_mps: Real,
    /// Look-ahead distance along the path, metres.
    pub lookahead_m: Real,
    /// Heading error above which the robot turns in place instead of driving, degrees.
    pub turn_in_place_deg: Real,
}

impl Default for FollowerConfig {
    fn default() -> Self {
        Self {
            speed_mps: 0.5,
            lookahead_m: 1.5,
            turn_in_place_deg: 60.0,
        }
    }
}

/// A pure-pursuit path follower: steers toward the point `lookahead_m` ahead of the robot's
/// progress along the path with curvature `2 sin(alpha) / L`, slows down in proportion to
/// `cos(alpha)`, and stops at the path's end.
#[derive(Debug, Clone, PartialEq)]
pub struct PurePursuit {
    config: FollowerConfig,
    progress_s: Real,
}

impl PurePursuit {
    /// A follower at the start of a path.
    ///
    /// Errors: [`SimError::InvalidParameter`] for a speed or look-ahead that is not positive,
    /// or a turn-in-place angle outside `(0, 180]`.
    pub fn new(config: FollowerConfig) -> Result<Self> {
        positive("follower.speed_mps", config.speed_mps)?;
        positive("follower.lookahead_m", config.lookahead_m)?;
        positive("follower.turn_in_place_deg", config.turn_in_place_deg)?;
        if config.turn_in_place_deg > 180.0 {
            return Err(SimError::InvalidParameter {
                name: "follower.turn_in_place_deg",
                value: config.turn_in_place_deg,
                expected: "at most 180",
            });
        }
        Ok(Self {
            config,
            progress_s: 0.0,
        })
    }

    /// The progress along the path, metres of arc length.
    pub fn progress_s(&self) -> Real {
        self.progress_s
    }

    /// Whether the robot has reached the end of `path` (within 0.3 m).
    pub fn finished(&self, path: &ReferencePath, pose: Pose2) -> bool {
        self.progress_s >= path.length_m() - 1e-6
            && (pose.position() - path.point_at(path.length_m())).norm() < 0.3
    }

    /// The command `(v_mps, w_rad_s)` for a robot at `pose` (the follower's belief; give it
    /// the true pose until SLAM exists) on `path`.
    pub fn command(&mut self, path: &ReferencePath, pose: Pose2) -> (Real, Real) {
        let l = self.config.lookahead_m;
        self.progress_s = path.project_forward(pose.position(), self.progress_s, 2.0 * l);
        if self.finished(path, pose) {
            return (0.0, 0.0);
        }
        let target_s = (self.progress_s + l).min(path.length_m());
        let target = path.point_at(target_s);
        let local = pose.inverse_transform_point(target);
        let dist = local.coords.norm().max(1e-6);
        let alpha = wrap_angle(local.y.atan2(local.x));
        let w_turn = 1.5 * alpha;
        if alpha.abs() > self.config.turn_in_place_deg.to_radians() {
            return (0.0, w_turn);
        }
        let near_end = (path.length_m() - self.progress_s).min(dist);
        let v = (self.config.speed_mps * alpha.cos().max(0.0)).min(0.5 + near_end);
        let kappa = 2.0 * alpha.sin() / dist;
        (v, v * kappa)
    }
}
