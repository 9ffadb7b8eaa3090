//! The paper's Section 7 trial in closed loop (Figs. 4, 9, 10 and 11): a scaled grove of
//! cones, a stool in the middle of the first corridor, a person walking back and forth across
//! the second, and the robot following its loop with the cautious behaviour of Algorithm 2.
//!
//! Every control period (one laser scan, 10 Hz) runs the Fig. 4 chain: laser -> object
//! classification -> EKF-SLAM -> store update (the [`MappingRun`] pipeline) -> collision
//! probability over the rectangle ahead -> path follower + impedance repulsion -> eq. (3)
//! ([`CautiousController`]) -> the robot's commands, which the simulator applies (with the
//! P3-AT's limits and dynamics) until the next scan. The controller sees only what the robot
//! knows: the SLAM pose, the scan's out-of-structure hits and the bounded map. The ground truth
//! is used only to score the run: the robot's body (a rectangle) against every cone, the stool
//! and the person, at every physics step.
//!
//! Choices, and why:
//! - **The stool is 0.35 m off the corridor's centre line** (still in the robot's way: driving
//!   straight, the body would overlap it by 0.1 m). On the line, or 0.2 m off it, the lateral
//!   repulsion is too weak against the path follower's pull and the robot comes to rest at the
//!   safety distance in front of it (the potential-field limitation documented in
//!   `grovemap::nav`: a local minimum, for a planner to resolve).
//! - **`k_iv = 0.15`** ([`NavConfig::default`]'s since this trial; it was 0.5). Where the map has learned the
//!   stool, `p` saturates and eq. (3) gives `v_c >= v / (1 + k_p) - k_iv |F_long|`; the paper
//!   asks that the robot then slow down but not stop. With `|F_long| <= k_f = 1` that needs
//!   `k_iv < v_path / (1 + k_p) = 0.7 / 3 = 0.233` m/s; with 0.5 the braking cancels the
//!   saturated speed about 1.2 m before the stool and the robot stalls there for good (seen in
//!   the simulator). 0.15 leaves a floor of 0.08 m/s at full braking.
//! - **The repulsion comes from the out-of-structure hits only.** The cones are the known
//!   structure the reference path runs between (1.25 m from the corridors' centre lines);
//!   counting them would make the most critical force flip between the cones on either side.
//!   Cone contacts still count as collisions.
//! - **The person yields**: while the robot moves (drives, or turns: any point of its body
//!   faster than `stop_speed_mps`) they take no step that brings them closer
//!   than `yield_m` to its body, and never one closer than `min_gap_m`; they wait instead (as a
//!   worker does; a scripted walker that ignores the robot would walk into it, and no
//!   controller of the robot could prevent that). So every contact counted is the robot's
//!   doing. Blocked for `turn_back_s` in front of a robot that has stopped for them, they turn
//!   back (a recorded track can head into the robot, and both would otherwise wait for ever).
//!   The waiting time is reported.
//! - **The controller is told the wheel odometry's velocity** (the last scan period's
//!   increment over its duration) for its speed-dependent stop distance and turn limit
//!   ([`grovemap::nav::ImpedanceConfig::stop_distance_m`], `limit_turn`), and scores use its own footprint
//!   ([`TrialConfig::body`]). The clearances report apart what the robot's own motion led to
//!   ([`ContactStats::min_clearance_approaching_m`]) from a person passing a stopped robot.
//! - The person can be a recorded pedestrian ([`RecordedTrack`], real people from the ETH/UCY
//!   or Edinburgh data) mapped onto the crossing by a similarity transform, time scaled by the
//!   same factor so walking speeds stay real, played forward and backward.
//!
//! ```
//! use grovemap_sim::trial::{TrialConfig, TrialRun};
//! let mut config = TrialConfig::paper();
//! config.duration_s = 5.0;
//! let mut run = TrialRun::new(&config, None)?;
//! while run.step()? {}
//! let s = run.summary();
//! assert_eq!(s.collisions, 0);
//! # Ok::<(), grovemap_sim::SimError>(())
//! ```

use std::collections::BTreeMap;

use grovemap::nav::{
    CautiousController, Command, Footprint, LaserHits, NavConfig, Path, Twist,
    collision_probability,
};
use grovemap::{Bandwidth, Kde, Point2, Pose2, Real, Vector2};
use rand::rngs::Xoshiro256PlusPlus;

use crate::agents::{Route, Stop};
use crate::error::{Result, SimError, non_negative, positive};
use crate::experiment::{MappingConfig, MappingRun, Stage};
use crate::path::ReferencePath;
use crate::raycast::Circle;
use crate::scenario::{ObstacleConfig, PathConfig, Scenario};
use crate::seed::SeedTree;

/// Stream name of the collision estimator's generator (used only by the random estimator).
const NAV_STREAM: &str = "navigation";

/// The person crossing the second corridor: walks `from -> to -> from`, pausing at each end.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CrossingConfig {
    /// One end of the crossing, metres.
    pub from: Point2,
    /// The other end, metres.
    pub to: Point2,
    /// Walking speed of the scripted walker, m/s.
    pub speed_mps: Real,
    /// Pause at each end, seconds.
    pub pause_s: Real,
    /// Body radius the laser sees and collisions use, metres.
    pub radius_m: Real,
    /// While the robot moves, the person does not step closer than this to its body, metres
    /// (they wait for it to pass).
    pub yield_m: Real,
    /// The person never steps closer than this to the robot's body, moving or not, metres.
    pub min_gap_m: Real,
    /// After this long blocked in front of a stopped robot, the person turns back, seconds.
    pub turn_back_s: Real,
}

/// Everything a trial needs.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialConfig {
    /// The world (grove of cones, the stool), robot, odometry and laser; its walkers are
    /// ignored (the person is [`TrialConfig::crossing`]), its duration replaced by
    /// [`TrialConfig::duration_s`].
    pub scenario: Scenario,
    /// Simulated seconds to run.
    pub duration_s: Real,
    /// The person crossing the second corridor.
    pub crossing: CrossingConfig,
    /// The navigation stack (path follower, impedance, collision rectangle, eq. (3)).
    pub nav: NavConfig,
    /// The mapping pipeline (delta, quota C, the store's seed).
    pub mapping: MappingConfig,
    /// The KDE bandwidth the controller reads the map with, metres.
    pub bandwidth_m: Real,
    /// Radius of the high-traffic zones around the stool and the crossing point, metres.
    pub zone_radius_m: Real,
    /// Below this true speed the robot counts as stopped, m/s.
    pub stop_speed_mps: Real,
}

impl TrialConfig {
    /// The Section 7 set-up at simulation scale: [`Scenario::trial`]'s grove (3 rows of 6
    /// cones, 2.5 m x 2 m) and loop through the two corridors, the stool at the first
    /// corridor's middle 0.35 m off its centre line, a person crossing the second corridor
    /// between the 4th and 5th cones (from row 1 to 1 m beyond row 2, 1 m/s, 2 s pauses),
    /// 500 s; [`NavConfig::default`] (with `k_iv = 0.15`, see the module docs), delta =
    /// 0.3 m, C = 10,000, h = 0.3 m, zones of 2 m (about the reach of the 2.3 m collision
    /// rectangle).
    pub fn paper() -> Self {
        let mut scenario = Scenario::trial();
        scenario.walkers.clear();
        let g = scenario.grove.clone();
        let x_mid = 0.5 * f64::from(g.trees_per_row - 1) * g.tree_spacing_m;
        scenario.obstacles = vec![ObstacleConfig {
            x_m: x_mid,
            y_m: 0.5 * g.row_spacing_m + 0.35,
            radius_m: 0.2,
        }];
        let x_cross = 3.5 * g.tree_spacing_m;
        Self {
            duration_s: 500.0,
            crossing: CrossingConfig {
                from: Point2::new(x_cross, g.row_spacing_m),
                to: Point2::new(x_cross, 2.0 * g.row_spacing_m + 1.0),
                speed_mps: 1.0,
                pause_s: 2.0,
                radius_m: 0.25,
                yield_m: 0.3,
                min_gap_m: 0.05,
                turn_back_s: 3.0,
            },
            nav: NavConfig::default(),
            mapping: MappingConfig {
                delta_m: 0.3,
                quota: 10_000,
                with_unbounded: false,
                snapshot_laps: Vec::new(),
                ..MappingConfig::weeds()
            },
            bandwidth_m: 0.3,
            zone_radius_m: 2.0,
            stop_speed_mps: 0.02,
            scenario,
        }
    }

    /// The robot's footprint for collisions and clearances: the controller's own
    /// (`nav.impedance.footprint`), so what the controller keeps clear is what is scored.
    pub fn body(&self) -> Footprint {
        self.nav.impedance.footprint
    }

    fn validate(&self) -> Result<()> {
        non_negative("duration_s", self.duration_s)?;
        positive("bandwidth_m", self.bandwidth_m)?;
        positive("zone_radius_m", self.zone_radius_m)?;
        non_negative("stop_speed_mps", self.stop_speed_mps)?;
        positive("crossing.speed_mps", self.crossing.speed_mps)?;
        non_negative("crossing.pause_s", self.crossing.pause_s)?;
        positive("crossing.radius_m", self.crossing.radius_m)?;
        non_negative("crossing.yield_m", self.crossing.yield_m)?;
        non_negative("crossing.min_gap_m", self.crossing.min_gap_m)?;
        positive("crossing.turn_back_s", self.crossing.turn_back_s)?;
        if self.scenario.obstacles.is_empty() {
            return Err(SimError::InvalidParameter {
                name: "obstacles",
                value: 0.0,
                expected: "the stool (at least one static obstacle)",
            });
        }
        Ok(())
    }
}

/// A recorded pedestrian trajectory: time-stamped positions of one person.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedTrack {
    /// Seconds from the first sample (strictly increasing, starts at 0).
    times_s: Vec<Real>,
    points: Vec<Point2>,
    /// The person id in the source.
    person_id: u64,
}

impl RecordedTrack {
    /// A track from `(time_s, position)` samples of person `person_id` (sorted by time here;
    /// samples at a time already seen are dropped).
    ///
    /// Errors: [`SimError::InvalidParameter`] for a non-finite sample, fewer than two distinct
    /// times, or the same start and end point.
    pub fn new(person_id: u64, mut samples: Vec<(Real, Point2)>) -> Result<Self> {
        for (t, p) in &samples {
            crate::error::finite("track time", *t)?;
            crate::error::finite("track x", p.x)?;
            crate::error::finite("track y", p.y)?;
        }
        samples.sort_by(|a, b| a.0.total_cmp(&b.0));
        samples.dedup_by(|b, a| b.0 <= a.0);
        let bad = |expected| SimError::InvalidParameter {
            name: "pedestrian track",
            value: person_id as Real,
            expected,
        };
        if samples.len() < 2 {
            return Err(bad("at least two samples at different times"));
        }
        let t0 = samples[0].0;
        let (times_s, points): (Vec<Real>, Vec<Point2>) =
            samples.into_iter().map(|(t, p)| (t - t0, p)).unzip();
        if (points[points.len() - 1] - points[0]).norm() <= 1e-6 {
            return Err(bad("a track whose start and end differ"));
        }
        Ok(Self {
            times_s,
            points,
            person_id,
        })
    }

    /// The track of the person who walks farthest in a straight line (start to end) among
    /// `samples` of `(person_id, time_s, position)`, with at least `min_samples` samples; ties
    /// go to the smaller id. `None` if nobody qualifies. `O(n log n)`.
    pub fn farthest_walker(
        samples: impl IntoIterator<Item = (u64, Real, Point2)>,
        min_samples: usize,
    ) -> Option<Self> {
        let mut people: BTreeMap<u64, Vec<(Real, Point2)>> = BTreeMap::new();
        for (id, t, p) in samples {
            people.entry(id).or_default().push((t, p));
        }
        let mut best: Option<(Real, Self)> = None;
        for (id, s) in people {
            if s.len() < min_samples.max(2) {
                continue;
            }
            let Ok(track) = Self::new(id, s) else {
                continue;
            };
            let d = track.displacement_m();
            if best.as_ref().is_none_or(|(b, _)| d > *b) {
                best = Some((d, track));
            }
        }
        best.map(|(_, t)| t)
    }

    /// The person id in the source.
    pub fn person_id(&self) -> u64 {
        self.person_id
    }

    /// The duration, seconds.
    pub fn duration_s(&self) -> Real {
        self.times_s[self.times_s.len() - 1]
    }

    /// The number of samples.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether the track has no samples (never: a track has at least two).
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The positions, metres.
    pub fn points(&self) -> &[Point2] {
        &self.points
    }

    /// The straight-line distance from the first to the last position, metres.
    pub fn displacement_m(&self) -> Real {
        (self.points[self.points.len() - 1] - self.points[0]).norm()
    }

    /// The mean walking speed: path length over duration, m/s.
    pub fn mean_speed_mps(&self) -> Real {
        let len: Real = self.points.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
        len / self.duration_s()
    }

    /// The track moved onto the segment `from -> to` by the similarity transform (rotation,
    /// uniform scale `s`, translation) that takes its first point to `from` and its last to
    /// `to`, with time scaled by the same `s`, so speeds (and the shape of the walk) are
    /// kept.
    ///
    /// Errors: `from == to`.
    pub fn fitted(&self, from: Point2, to: Point2) -> Result<Self> {
        let (a, b) = (self.points[0], self.points[self.points.len() - 1]);
        let (src, dst) = (b - a, to - from);
        if dst.norm() <= 1e-9 {
            return Err(SimError::DegeneratePath {
                what: "pedestrian crossing",
                reason: "its two ends coincide",
            });
        }
        let s = dst.norm() / src.norm();
        let rot = dst.y.atan2(dst.x) - src.y.atan2(src.x);
        let (sin, cos) = rot.sin_cos();
        let map = |p: Point2| {
            let d = (p - a) * s;
            from + Vector2::new(cos * d.x - sin * d.y, sin * d.x + cos * d.y)
        };
        Ok(Self {
            times_s: self.times_s.iter().map(|t| t * s).collect(),
            points: self.points.iter().map(|&p| map(p)).collect(),
            person_id: self.person_id,
        })
    }

    /// The position `tau_s` seconds into the track (linear between samples, clamped).
    pub fn position_at(&self, tau_s: Real) -> Point2 {
        let tau = tau_s.clamp(0.0, self.duration_s());
        let i = self
            .times_s
            .partition_point(|&t| t <= tau)
            .clamp(1, self.times_s.len() - 1);
        let (t0, t1) = (self.times_s[i - 1], self.times_s[i]);
        let w = if t1 > t0 { (tau - t0) / (t1 - t0) } else { 0.0 };
        self.points[i - 1] + (self.points[i] - self.points[i - 1]) * w
    }
}

/// How the person moves along their own clock.
#[derive(Debug, Clone)]
enum Motion {
    Scripted(Route),
    /// Forward, pause, backward, pause.
    Recorded {
        track: RecordedTrack,
        pause_s: Real,
    },
}

/// The person: a motion on a private clock that stops while they yield to the robot, and runs
/// backwards after they turn back.
#[derive(Debug, Clone)]
struct Pedestrian {
    motion: Motion,
    clock_s: Real,
    /// +1 forward along the motion, -1 after turning back.
    direction: Real,
    radius_m: Real,
    yield_m: Real,
    min_gap_m: Real,
    turn_back_s: Real,
    blocked_s: Real,
    waited_s: Real,
}

impl Pedestrian {
    fn period_s(&self) -> Real {
        match &self.motion {
            Motion::Scripted(r) => r.period_s(),
            Motion::Recorded { track, pause_s } => 2.0 * (track.duration_s() + pause_s),
        }
    }

    fn position_at_clock(&self, clock_s: Real) -> Point2 {
        let tau = clock_s.rem_euclid(self.period_s());
        match &self.motion {
            Motion::Scripted(r) => r.point_at_arc(r.arc_at_lap_time(tau).0),
            Motion::Recorded { track, pause_s } => {
                let d = track.duration_s();
                if tau <= d {
                    track.position_at(tau)
                } else if tau <= d + pause_s {
                    track.position_at(d)
                } else {
                    track.position_at(2.0 * d + pause_s - tau)
                }
            }
        }
    }

    fn position(&self) -> Point2 {
        self.position_at_clock(self.clock_s)
    }

    fn circle(&self) -> Circle {
        Circle::new(self.position(), self.radius_m)
    }

    /// Advances the clock by `dt_s` unless the step is blocked: it would bring the person
    /// closer than `min_gap_m` to the robot's body, or, while the robot moves, closer than
    /// `yield_m` (and closer than they are). Then they wait; blocked for `turn_back_s` in front
    /// of a stopped robot, they turn back (the clock runs the other way), so the two never
    /// wait for each other for ever.
    fn advance(&mut self, dt_s: Real, body: &Footprint, robot: &Pose2, robot_moving: bool) {
        let now = body.clearance_to_disc(robot, self.position(), self.radius_m);
        let step = self.clock_s + self.direction * dt_s;
        let next = body.clearance_to_disc(robot, self.position_at_clock(step), self.radius_m);
        let closer = next < now - 1e-12;
        let blocked = closer && (next < self.min_gap_m || (robot_moving && next < self.yield_m));
        if blocked {
            self.waited_s += dt_s;
            self.blocked_s += dt_s;
            if !robot_moving && self.blocked_s >= self.turn_back_s {
                self.direction = -self.direction;
                self.blocked_s = 0.0;
            }
        } else {
            self.clock_s = step;
            self.blocked_s = 0.0;
        }
    }
}

/// Where the robot is, for the zone statistics.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Zone {
    /// Within the zone radius of the stool.
    Stool,
    /// Within the zone radius of the point where the person crosses the robot's path.
    Crossing,
    /// Anywhere else.
    Elsewhere,
}

impl Zone {
    /// All zones, in report order.
    pub const ALL: [Zone; 3] = [Zone::Stool, Zone::Crossing, Zone::Elsewhere];

    /// A short name for reports.
    pub fn name(self) -> &'static str {
        match self {
            Zone::Stool => "stool",
            Zone::Crossing => "crossing",
            Zone::Elsewhere => "elsewhere",
        }
    }
}

/// One control period of the trial (Fig. 11's time series).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrialSample {
    /// Simulated time of the scan, seconds.
    pub t_s: Real,
    /// The path follower's reference speed `v`, m/s.
    pub v_ref_mps: Real,
    /// The commanded speed `v_c` of eq. (3), m/s.
    pub v_cmd_mps: Real,
    /// The robot's true speed, m/s.
    pub v_true_mps: Real,
    /// The commanded angular speed, rad/s.
    pub w_cmd_radps: Real,
    /// The collision probability `p`.
    pub p: Real,
    /// Whether the safety stop was on.
    pub safety_stop: bool,
    /// Whether the command stood still though the path asked to move, the safety stop off
    /// ([`grovemap::nav::Command::stalled`]: a potential-field equilibrium).
    pub stalled: bool,
    /// The true pose.
    pub true_pose: Pose2,
    /// The SLAM pose the controller used.
    pub slam_pose: Pose2,
    /// Completed laps of the loop (the path follower's).
    pub lap: u64,
    /// The zone of the true position.
    pub zone: Zone,
}

/// Contacts and clearances of one kind of object, from the true geometry at every physics
/// step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactStats {
    /// Contacts: steps at which the body starts overlapping an object of this kind.
    pub collisions: u64,
    /// Simulated time spent overlapping, seconds.
    pub overlap_s: Real,
    /// The smallest clearance seen, metres (negative: the deepest overlap).
    pub min_clearance_m: Real,
    /// The smallest clearance the robot's own motion led to, metres: over the physics steps
    /// in which the robot's motion (the person held where they are) brought its body closer
    /// to the nearest object of this kind at the stop speed or faster (a stopped robot's
    /// residual creep does not count), the clearance after the step. What the controller
    /// keeps; a person may still walk past a stopped robot closer, down to their `min_gap_m`.
    pub min_clearance_approaching_m: Real,
}

impl Default for ContactStats {
    fn default() -> Self {
        Self {
            collisions: 0,
            overlap_s: 0.0,
            min_clearance_m: Real::INFINITY,
            min_clearance_approaching_m: Real::INFINITY,
        }
    }
}

impl ContactStats {
    /// Records a physics step of `dt_s`: the clearance `(before, after)` the robot's motion
    /// (the objects where they are now); an approach is a fall of at least `approach_m`.
    fn record(
        &mut self,
        (before, clearance_m): (Real, Real),
        approach_m: Real,
        was_overlapping: bool,
        dt_s: Real,
    ) -> bool {
        self.min_clearance_m = self.min_clearance_m.min(clearance_m);
        if before - clearance_m >= approach_m {
            self.min_clearance_approaching_m = self.min_clearance_approaching_m.min(clearance_m);
        }
        let overlapping = clearance_m < 0.0;
        if overlapping {
            self.overlap_s += dt_s;
            if !was_overlapping {
                self.collisions += 1;
            }
        }
        overlapping
    }
}

/// Speed and probability statistics over the samples of one zone.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ZoneStats {
    /// Control periods in the zone.
    pub samples: u64,
    /// Mean true speed, m/s (NaN without samples).
    pub mean_speed_mps: Real,
    /// Smallest true speed, m/s (NaN without samples).
    pub min_speed_mps: Real,
    /// Mean collision probability `p`.
    pub mean_p: Real,
    /// Fraction of the zone's periods with the robot stopped (true speed below the stop speed).
    pub stopped_fraction: Real,
    /// Fraction of the zone's periods with the safety stop on.
    pub safety_stop_fraction: Real,
    /// Fraction of the zone's periods with the command stalled ([`TrialSample::stalled`]).
    pub stalled_fraction: Real,
}

/// The trial's figures.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialSummary {
    /// Simulated seconds.
    pub duration_s: Real,
    /// Completed laps.
    pub laps: u64,
    /// Distance driven (true), metres.
    pub distance_m: Real,
    /// Contacts with any object (cones, stool, person).
    pub collisions: u64,
    /// The smallest clearance between the body and any object, metres.
    pub min_clearance_m: Real,
    /// The smallest clearance the robot's own motion led to
    /// ([`ContactStats::min_clearance_approaching_m`]).
    pub min_clearance_approaching_m: Real,
    /// Per kind: cones, the stool, the person.
    pub cones: ContactStats,
    /// The stool.
    pub stool: ContactStats,
    /// The person.
    pub person: ContactStats,
    /// Zone statistics over the whole run ([`Zone::ALL`] order).
    pub zones_all: [ZoneStats; 3],
    /// Zone statistics from the second lap on (the map has seen the stool and the person for
    /// a lap).
    pub zones_later: [ZoneStats; 3],
    /// The smallest true speed in the stool's zone on each lap from the second on:
    /// `(lap index, m/s)`.
    pub stool_min_speed_by_lap: Vec<(u64, Real)>,
    /// Fraction of all control periods with the robot stopped.
    pub stopped_fraction: Real,
    /// Fraction of all control periods with the safety stop on.
    pub safety_stop_fraction: Real,
    /// Fraction of all control periods with the command stalled ([`TrialSample::stalled`]).
    pub stalled_fraction: Real,
    /// Seconds the person spent waiting for the robot.
    pub person_waited_s: Real,
    /// Observations offered to the store and kept in it.
    pub offered: u64,
    /// Observations in the store at the end.
    pub stored: usize,
}

/// The closed-loop trial: the simulator, the mapping pipeline and the cautious controller.
pub struct TrialRun {
    config: TrialConfig,
    mapping: MappingRun,
    controller: CautiousController,
    path: Path,
    person: Pedestrian,
    bandwidth: Bandwidth,
    rng: Xoshiro256PlusPlus,
    command: (Real, Real),
    hits: Vec<Point2>,
    samples: Vec<TrialSample>,
    cones: ContactStats,
    stool: ContactStats,
    person_contact: ContactStats,
    overlapping: [bool; 3],
    distance_m: Real,
    last_pose: Pose2,
    /// The time of the last scan, for the odometry's speed.
    last_scan_t_s: Real,
    stool_at: Point2,
    crossing_at: Point2,
    trunks: Vec<Circle>,
    obstacles: Vec<Circle>,
    person_path: Vec<Point2>,
}

impl TrialRun {
    /// Builds the trial of `config`; with `recorded`, the person walks that track (fitted onto
    /// the crossing, [`RecordedTrack::fitted`]) instead of the scripted back-and-forth.
    ///
    /// Errors: an invalid configuration, scenario or navigation setting.
    pub fn new(config: &TrialConfig, recorded: Option<RecordedTrack>) -> Result<Self> {
        config.validate()?;
        let mut scenario = config.scenario.clone();
        scenario.walkers.clear();
        scenario.duration_s = Some(config.duration_s);
        let corridors = match scenario.path {
            PathConfig::CorridorLoop {
                corridors,
                margin_m,
                ..
            } => (corridors, margin_m),
            _ => {
                return Err(SimError::InvalidParameter {
                    name: "path.kind",
                    value: 0.0,
                    expected: "a corridor loop (the trial's path)",
                });
            }
        };
        let mut mapping = MappingRun::new(&scenario, &config.mapping)?;
        let sim = mapping.simulation_mut();
        let nominal = sim.world().grove().nominal().clone();
        let lap =
            ReferencePath::corridor_loop(&nominal, corridors.0[0], corridors.0[1], corridors.1, 1)?;
        let path = Path::closed(lap.points().to_vec())?;
        let trunks: Vec<Circle> = sim.world().grove().trunk_circles().collect();
        let obstacles = sim.world().obstacles().to_vec();
        let stool_at = obstacles[0].center;
        let c = &config.crossing;
        // Where the person's line crosses the second corridor's centre line.
        let l = nominal.layout();
        let y_b = (f64::from(corridors.0[1]) + 0.5) * l.row_spacing_m;
        let dir = c.to - c.from;
        let crossing_at = if dir.y.abs() > 1e-9 {
            c.from + dir * ((y_b - c.from.y) / dir.y).clamp(0.0, 1.0)
        } else {
            c.from + dir * 0.5
        };
        let motion = match recorded {
            Some(track) => Motion::Recorded {
                track: track.fitted(c.from, c.to)?,
                pause_s: c.pause_s,
            },
            None => {
                let len = (c.to - c.from).norm();
                Motion::Scripted(Route::new(
                    vec![c.from, c.to, c.from],
                    c.speed_mps,
                    vec![
                        Stop {
                            s_m: len,
                            pause_s: c.pause_s,
                        },
                        Stop {
                            s_m: 2.0 * len,
                            pause_s: c.pause_s,
                        },
                    ],
                )?)
            }
        };
        let person = Pedestrian {
            motion,
            clock_s: 0.0,
            direction: 1.0,
            radius_m: c.radius_m,
            yield_m: c.yield_m,
            min_gap_m: c.min_gap_m,
            turn_back_s: c.turn_back_s,
            blocked_s: 0.0,
            waited_s: 0.0,
        };
        let last_pose = sim.true_pose();
        sim.set_external_circles(&[person.circle()]);
        Ok(Self {
            controller: CautiousController::new(config.nav)?,
            bandwidth: Bandwidth::isotropic(config.bandwidth_m)?,
            rng: SeedTree::new(scenario.seed).rng(NAV_STREAM, 0),
            config: config.clone(),
            mapping,
            path,
            person,
            command: (0.0, 0.0),
            hits: Vec::new(),
            samples: Vec::new(),
            cones: ContactStats::default(),
            stool: ContactStats::default(),
            person_contact: ContactStats::default(),
            overlapping: [false; 3],
            distance_m: 0.0,
            last_pose,
            last_scan_t_s: 0.0,
            stool_at,
            crossing_at,
            trunks,
            obstacles,
            person_path: Vec::new(),
        })
    }

    /// The same trial timed with `clock`, a monotonic clock in seconds (see
    /// [`MappingRun::with_clock`]): the mapping stages of every scan, and Algorithm 2's
    /// probability computation and controller (Fig. 12, [`MappingRun::timing_bins`] of
    /// [`TrialRun::mapping`]).
    pub fn with_clock(mut self, clock: impl FnMut() -> Real + 'static) -> Self {
        self.mapping.set_clock(clock);
        self
    }

    /// One control period: physics steps under the last command (the person moving, contacts
    /// scored at every step) up to the next scan, then the Fig. 4 chain on that scan and a new
    /// command. `false` once the duration is over (nothing was done).
    ///
    /// Errors: a SLAM, classification or controller failure (a non-finite pose).
    pub fn step(&mut self) -> Result<bool> {
        if self.mapping.simulation().finished() {
            self.mapping.close_bin();
            return Ok(false);
        }
        let frame = loop {
            let dt = self.mapping.simulation().physics_dt_s();
            let state = self.mapping.simulation().robot_state();
            // Moving, for the person: some point of the body faster than the stop speed (a
            // robot turning in place swings its corners at |w| times the half-diagonal).
            let body = self.config.body();
            let corner_m = body.half_diagonal_m();
            let moving =
                state.v_mps.abs() + state.w_rad_s.abs() * corner_m >= self.config.stop_speed_mps;
            self.person.advance(dt, &body, &state.pose, moving);
            let circle = self.person.circle();
            let sim = self.mapping.simulation_mut();
            sim.set_external_circles(&[circle]);
            let frame = sim.tick_commanded(self.command.0, self.command.1)?;
            let pose = sim.true_pose();
            self.score(&pose, &circle, dt);
            if let Some(f) = frame {
                break f;
            }
        };
        self.person_path.push(self.person.position());
        let slam_pose = self.mapping.map_frame(&frame, false)?;
        self.hits.clear();
        self.hits
            .extend(self.mapping.objects().iter().map(|o| o.position));
        // The velocity the robot knows: the wheel odometry's over the last scan period.
        let period = frame.t_s - self.last_scan_t_s;
        self.last_scan_t_s = frame.t_s;
        let inc = frame.odom_increment;
        let twist = if period > 0.0 {
            Twist::new(inc.x_m.hypot(inc.y_m) / period, inc.theta_rad / period)
        } else {
            Twist::ZERO
        };
        // Algorithm 2, timed in two parts as in Fig. 12: the probability, then the controller.
        let t0 = self.mapping.now();
        let nav = self.controller.config();
        let kde = Kde::new(self.mapping.bounded(), self.bandwidth);
        let p = collision_probability(&kde, &slam_pose, &nav.area, nav.estimator, &mut self.rng)?;
        let t1 = self.mapping.now();
        let cmd: Command = self.controller.step_with_probability(
            &slam_pose,
            twist,
            &self.path,
            LaserHits::World(&self.hits),
            p,
        )?;
        let t2 = self.mapping.now();
        self.mapping.add_stage_time(Stage::Probability, t1 - t0);
        self.mapping.add_stage_time(Stage::Control, t2 - t1);
        self.mapping.end_frame(&frame, slam_pose);
        self.command = (cmd.v_mps, cmd.w_radps);
        let state = self.mapping.simulation().robot_state();
        self.samples.push(TrialSample {
            t_s: frame.t_s,
            v_ref_mps: cmd.path.v_mps,
            v_cmd_mps: cmd.v_mps,
            v_true_mps: state.v_mps,
            w_cmd_radps: cmd.w_radps,
            p: cmd.p,
            safety_stop: cmd.stopped,
            stalled: cmd.stalled,
            true_pose: frame.true_pose,
            slam_pose,
            lap: self.laps(),
            zone: self.zone_of(frame.true_pose.position()),
        });
        Ok(true)
    }

    /// Scores one physics step: the body at `pose` (and, for the approach, at the last pose)
    /// against every cone, the stool and the person where they are now.
    fn score(&mut self, pose: &Pose2, person: &Circle, dt: Real) {
        let body = self.config.body();
        let nearest = |circles: &[Circle], at: &Pose2| {
            circles
                .iter()
                .map(|c| body.clearance_to_disc(at, c.center, c.radius_m))
                .fold(Real::INFINITY, Real::min)
        };
        let both = |circles: &[Circle]| (nearest(circles, &self.last_pose), nearest(circles, pose));
        let (cone, stool, man) = (
            both(&self.trunks),
            both(&self.obstacles),
            both(std::slice::from_ref(person)),
        );
        let creep = self.config.stop_speed_mps * dt;
        self.overlapping[0] = self.cones.record(cone, creep, self.overlapping[0], dt);
        self.overlapping[1] = self.stool.record(stool, creep, self.overlapping[1], dt);
        self.overlapping[2] = self
            .person_contact
            .record(man, creep, self.overlapping[2], dt);
        self.distance_m += (pose.position() - self.last_pose.position()).norm();
        self.last_pose = *pose;
    }

    /// The zone of a true position.
    pub fn zone_of(&self, p: Point2) -> Zone {
        let r = self.config.zone_radius_m;
        if (p - self.stool_at).norm() <= r {
            Zone::Stool
        } else if (p - self.crossing_at).norm() <= r {
            Zone::Crossing
        } else {
            Zone::Elsewhere
        }
    }

    /// Completed laps of the loop.
    pub fn laps(&self) -> u64 {
        self.controller.follower().progress().map_or(0, |p| p.laps)
    }

    /// The simulated time, seconds.
    pub fn time_s(&self) -> Real {
        self.mapping.time_s()
    }

    /// The configuration.
    pub fn config(&self) -> &TrialConfig {
        &self.config
    }

    /// The mapping pipeline (store, SLAM trees and trajectories, the simulation).
    pub fn mapping(&self) -> &MappingRun {
        &self.mapping
    }

    /// The reference loop the controller follows.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The KDE bandwidth the controller reads the map with.
    pub fn bandwidth(&self) -> Bandwidth {
        self.bandwidth
    }

    /// The control periods so far.
    pub fn samples(&self) -> &[TrialSample] {
        &self.samples
    }

    /// The person's position at each scan.
    pub fn person_path(&self) -> &[Point2] {
        &self.person_path
    }

    /// The stool's centre and the crossing point (the centres of the high-traffic zones).
    pub fn zone_centres(&self) -> (Point2, Point2) {
        (self.stool_at, self.crossing_at)
    }

    /// The figures of the run so far.
    pub fn summary(&self) -> TrialSummary {
        let zones = |from_lap: u64| {
            Zone::ALL.map(|z| {
                zone_stats(
                    self.samples
                        .iter()
                        .filter(|s| s.lap >= from_lap && s.zone == z),
                    self.config.stop_speed_mps,
                )
            })
        };
        let mut by_lap: BTreeMap<u64, Real> = BTreeMap::new();
        for s in self
            .samples
            .iter()
            .filter(|s| s.zone == Zone::Stool && s.lap >= 1)
        {
            let m = by_lap.entry(s.lap).or_insert(Real::INFINITY);
            *m = m.min(s.v_true_mps);
        }
        let all = zone_stats(self.samples.iter(), self.config.stop_speed_mps);
        let store = self.mapping.bounded();
        TrialSummary {
            duration_s: self.time_s(),
            laps: self.laps(),
            distance_m: self.distance_m,
            collisions: self.cones.collisions
                + self.stool.collisions
                + self.person_contact.collisions,
            min_clearance_m: self
                .cones
                .min_clearance_m
                .min(self.stool.min_clearance_m)
                .min(self.person_contact.min_clearance_m),
            min_clearance_approaching_m: self
                .cones
                .min_clearance_approaching_m
                .min(self.stool.min_clearance_approaching_m)
                .min(self.person_contact.min_clearance_approaching_m),
            cones: self.cones,
            stool: self.stool,
            person: self.person_contact,
            zones_all: zones(0),
            zones_later: zones(1),
            stool_min_speed_by_lap: by_lap.into_iter().collect(),
            stopped_fraction: all.stopped_fraction,
            safety_stop_fraction: all.safety_stop_fraction,
            stalled_fraction: all.stalled_fraction,
            person_waited_s: self.person.waited_s,
            offered: store.offered(),
            stored: store.len(),
        }
    }
}

fn zone_stats<'a>(samples: impl Iterator<Item = &'a TrialSample>, stop_mps: Real) -> ZoneStats {
    let (mut n, mut v, mut p, mut stopped, mut safety, mut stalled) =
        (0u64, 0.0, 0.0, 0u64, 0u64, 0u64);
    let mut vmin = Real::INFINITY;
    for s in samples {
        n += 1;
        v += s.v_true_mps;
        p += s.p;
        vmin = vmin.min(s.v_true_mps);
        stopped += u64::from(s.v_true_mps.abs() < stop_mps);
        safety += u64::from(s.safety_stop);
        stalled += u64::from(s.stalled);
    }
    if n == 0 {
        return ZoneStats {
            mean_speed_mps: Real::NAN,
            min_speed_mps: Real::NAN,
            mean_p: Real::NAN,
            ..ZoneStats::default()
        };
    }
    let k = n as Real;
    ZoneStats {
        samples: n,
        mean_speed_mps: v / k,
        min_speed_mps: vmin,
        mean_p: p / k,
        stopped_fraction: stopped as Real / k,
        safety_stop_fraction: safety as Real / k,
        stalled_fraction: stalled as Real / k,
    }
}
