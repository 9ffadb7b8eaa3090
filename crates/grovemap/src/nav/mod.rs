//! The controllers of the paper's Fig. 4 (Section 5): path following, obstacle detection,
//! the cautious behaviour of Algorithm 2 and the fusion of eq. (3).
//!
//! - [`PathFollower`] (`path_following.rs`): a kinematic unicycle controller after Andaluz et
//!   al. (2011) on a polyline [`Path`], with a monotone progress index (Algorithm 2 step 5).
//! - [`Repulsion`] (`obstacle.rs`): impedance-based repulsion from laser hits after Secchi and
//!   Mut (2003), split into lateral and longitudinal components by the robot-obstacle angle
//!   (Fig. 5; step 6), with the safety stop and, beyond the paper, the limits that allow for a
//!   robot that cannot stop at once ([`ImpedanceConfig::limit_speed`],
//!   [`ImpedanceConfig::limit_turn`]) and its body's shape ([`Footprint`], `footprint.rs`).
//! - [`collision_probability`] (`collision.rs`): the probability mass of objects in a rectangle
//!   ahead of the robot (steps 2 to 4), random, lattice or exact.
//! - [`FusionConfig::fuse`] (`fusion.rs`): eq. (3) (step 7 and the impedance corrections).
//! - [`CautiousController`] (here): all of it, one call per control period, given the pose
//!   and the measured velocity ([`Twist`]); it remembers the near hits of the last scans.
//!
//! Limitations, as in any potential-field scheme: an obstacle exactly ahead on the path pushes
//! with no lateral component (`sin beta = 0`), so the robot brakes and stops at the safety
//! distance rather than going round it (a planner must replan); and eq. (3)'s braking term
//! can stall the robot before an obstacle whose repulsion balances the follower's pull
//! (`k_iw` large enough against `l / a` avoids it beside the path; see [`FusionConfig`]).
//!
//! ```
//! use grovemap::{Bandwidth, Kde, Observation, ObservationStore, Point2, Pose2};
//! use grovemap::nav::{CautiousController, LaserHits, NavConfig, Path, Twist};
//! use rand::SeedableRng as _;
//! let mut store = ObservationStore::builder().quota(1000).seed(1).build()?;
//! for i in 0..100 {
//!     store.insert(Observation::new(5.0 + 0.01 * i as f64, 0.0, 0.0))?; // a busy spot on the path
//! }
//! let kde = Kde::new(&store, Bandwidth::isotropic(0.3)?);
//! let path = Path::open(vec![Point2::new(0.0, 0.0), Point2::new(20.0, 0.0)])?;
//! let mut ctl = CautiousController::new(NavConfig::default())?;
//! let mut rng = grovemap::Xoshiro256PlusPlus::seed_from_u64(3);
//! let v = Twist::new(0.7, 0.0); // the measured velocity
//! let far = ctl.step(&Pose2::new(0.0, 0.0, 0.0), v, &path, LaserHits::None, &kde, &mut rng)?;
//! let near = ctl.step(&Pose2::new(3.5, 0.0, 0.0), v, &path, LaserHits::None, &kde, &mut rng)?;
//! assert!(near.p > far.p && near.v_mps < far.v_mps); // slower where objects are likely
//! # Ok::<(), grovemap::Error>(())
//! ```

mod collision;
mod footprint;
mod fusion;
mod obstacle;
mod path_following;

pub use collision::{
    CollisionArea, CollisionEstimator, MAX_COLLISION_QUERIES, collision_probability,
};
pub use footprint::Footprint;
pub use fusion::FusionConfig;
pub use obstacle::{ForceAggregation, ImpedanceConfig, Repulsion};
pub use path_following::{Path, PathCommand, PathFollower, PathFollowingConfig, PathProgress};

use rand::Rng;

use crate::error::Result;
use crate::kde::Kde;
use crate::map::ObjectMap;
use crate::math::{Point2, Pose2};

/// Every gain and distance of the navigation stack, with documented defaults (a P3-AT-sized
/// robot at 0.7 m/s, the paper's h = 0.3 m maps).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NavConfig {
    /// The path follower (Andaluz et al. 2011).
    pub path: PathFollowingConfig,
    /// The impedance obstacle avoidance (Fig. 5).
    pub impedance: ImpedanceConfig,
    /// The rectangle of Algorithm 2 step 2.
    pub area: CollisionArea,
    /// How `p` is estimated (default: a 5 x 5 lattice).
    pub estimator: CollisionEstimator,
    /// The gains of eq. (3).
    pub fusion: FusionConfig,
}

impl NavConfig {
    /// Checks every part.
    ///
    /// Errors: [`crate::Error::InvalidParameter`] naming the first bad field.
    pub fn validate(&self) -> Result<()> {
        self.path.validate()?;
        self.impedance.validate()?;
        self.area.validate()?;
        self.estimator.validate()?;
        self.fusion.validate()
    }
}

/// The robot's measured velocity (wheel odometry): what the safety stop and the turn limit
/// need to allow for the robot's braking ([`ImpedanceConfig::stop_distance_m`],
/// [`ImpedanceConfig::limit_turn`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Twist {
    /// Linear speed, m/s (forward positive).
    pub v_mps: f64,
    /// Angular speed, rad/s (counter-clockwise positive).
    pub w_radps: f64,
}

impl Twist {
    /// At rest: the paper's fixed safety distance and turn clearance.
    pub const ZERO: Self = Self {
        v_mps: 0.0,
        w_radps: 0.0,
    };

    /// A velocity of `v_mps` and `w_radps`.
    pub fn new(v_mps: f64, w_radps: f64) -> Self {
        Self { v_mps, w_radps }
    }
}

/// One scan's obstacle hits for [`CautiousController::step`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum LaserHits<'a> {
    /// No hits this period.
    #[default]
    None,
    /// Hits in the world frame, metres.
    World(&'a [Point2]),
    /// Hits in the robot frame (`x` forward, `y` left), metres.
    Robot(&'a [Point2]),
}

/// The command of one control period, `u_c = [v_c, w_c]` of eq. (3), and what produced it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    /// Commanded linear speed `v_c`, m/s (>= 0).
    pub v_mps: f64,
    /// Commanded angular speed `w_c`, rad/s, counter-clockwise positive.
    pub w_radps: f64,
    /// The collision probability `p` in `[0, 1]`.
    pub p: f64,
    /// Lateral repulsion `F_lat`, positive to the left.
    pub f_lateral: f64,
    /// Longitudinal repulsion `F_long`, positive ahead.
    pub f_longitudinal: f64,
    /// Whether the safety stop forced `v_c = 0`: a hit in the corridor ahead within the stop
    /// distance at the measured speed, or within `safety_m`.
    pub stopped: bool,
    /// Whether the command stands still although the path asks to move and the safety stop
    /// is off: the obstacle terms cancel the path follower's (a potential-field equilibrium,
    /// such as an obstacle straight ahead on the path but beyond the stop distance). The
    /// controller keeps nothing that would get it out: a robot whose command stays `stalled`
    /// needs a replan or a nudge. `|v_c|` below [`STALL_SPEED_MPS`] and `|w_c|` below
    /// [`STALL_TURN_RADPS`].
    pub stalled: bool,
    /// The path follower's own output before fusion.
    pub path: PathCommand,
}

/// A command slower than this, m/s, stands still for [`Command::stalled`] (1 mm/s: a
/// potential-field equilibrium is approached, not reached, so the command creeps towards 0).
pub const STALL_SPEED_MPS: f64 = 1e-3;
/// A turn rate slower than this, rad/s, stands still for [`Command::stalled`].
pub const STALL_TURN_RADPS: f64 = 1e-3;

/// The cautious behaviour of Algorithm 2 with the controllers of Fig. 4: path following,
/// obstacle repulsion, collision probability and eq. (3), one [`CautiousController::step`] per
/// control period. Keeps only the path progress between steps.
///
/// The collision probability is the share of the map's whole mass in the rectangle ahead
/// ([`collision_probability`]): observations added far away lower it, so tune
/// [`FusionConfig::k_p`] for the extent of the map the controller is given.
#[derive(Debug, Clone)]
pub struct CautiousController {
    config: NavConfig,
    follower: PathFollower,
    /// The last `memory_scans` scans' hits near the body, world frame, oldest first.
    memory: std::collections::VecDeque<Vec<Point2>>,
}

impl CautiousController {
    /// A controller with `config`.
    ///
    /// Errors: an invalid configuration ([`NavConfig::validate`]).
    pub fn new(config: NavConfig) -> Result<Self> {
        config.validate()?;
        Ok(Self {
            config,
            follower: PathFollower::new(config.path)?,
            memory: std::collections::VecDeque::new(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &NavConfig {
        &self.config
    }

    /// The path follower (its progress along the path).
    pub fn follower(&self) -> &PathFollower {
        &self.follower
    }

    /// Forgets the path progress (for a new path) and the remembered hits.
    pub fn reset(&mut self) {
        self.follower.reset();
        self.memory.clear();
    }

    /// [`CautiousController::step`] on an [`ObjectMap`]'s current KDE (its bandwidth choice and
    /// accuracy).
    ///
    /// Errors: as [`CautiousController::step`], and a bandwidth rule that cannot be applied to
    /// the stored observations ([`ObjectMap::kde`]).
    pub fn step_map(
        &mut self,
        pose: &Pose2,
        twist: Twist,
        path: &Path,
        hits: LaserHits<'_>,
        map: &ObjectMap,
        rng: &mut impl Rng,
    ) -> Result<Command> {
        self.step(pose, twist, path, hits, &map.kde()?, rng)
    }

    /// Keeps this scan's hits that are near enough to the body to narrow a turn (within
    /// [`CautiousController::memory_reach_m`]), world frame, for the next `memory_scans`
    /// scans.
    fn remember(&mut self, pose: &Pose2, hits: LaserHits<'_>) {
        let k = self.config.impedance.memory_scans;
        if k == 0 {
            return;
        }
        let reach = self.memory_reach_m();
        let body = self.config.impedance.footprint;
        let near = |q: Point2| q.x.is_finite() && q.y.is_finite() && body.is_within(q, reach);
        let mut kept = if self.memory.len() >= k {
            self.memory.pop_front().unwrap_or_default()
        } else {
            Vec::new()
        };
        kept.clear();
        match hits {
            LaserHits::None => {}
            LaserHits::World(pts) => kept.extend(
                pts.iter()
                    .copied()
                    .filter(|&p| near(pose.inverse_transform_point(p))),
            ),
            LaserHits::Robot(pts) => kept.extend(
                pts.iter()
                    .copied()
                    .filter(|&q| near(q))
                    .map(|q| pose.transform_point(q)),
            ),
        }
        self.memory.push_back(kept);
    }

    /// How near the footprint a hit must be to narrow any turn the controller can command:
    /// `turn_clearance_m` plus the half-diagonal times the stopping angle from the largest
    /// turn rate (`w_max`), metres. A hit farther away leaves more room than that turn needs.
    pub fn memory_reach_m(&self) -> f64 {
        let imp = &self.config.impedance;
        let w = self.config.fusion.w_max_radps;
        imp.turn_clearance_m
            + imp.footprint.half_diagonal_m()
                * obstacle::stopping(w, imp.reaction_s, imp.yaw_brake_radps2)
    }

    /// One pass of Algorithm 2's loop: `p` over the rectangle ahead of `pose` (steps 2 to 4;
    /// for an [`ObjectMap`] see [`CautiousController::step_map`]), `u` from the path follower (step 5), the
    /// repulsion from `hits` (step 6) and eq. (3) (step 7). `rng` is used only by
    /// [`CollisionEstimator::Random`].
    ///
    /// `twist` is the robot's measured velocity (wheel odometry): the safety stop looks
    /// [`ImpedanceConfig::stop_distance_m`] ahead at its linear speed, and the command is
    /// capped at the speed it can still stop from ([`ImpedanceConfig::limit_speed`]), so the robot still
    /// stops `safety_m` from an obstacle although it cannot brake at once, and the turn towards
    /// a near hit is capped for its angular speed ([`ImpedanceConfig::limit_turn`]).
    /// [`Twist::ZERO`] gives the paper's fixed safety distance.
    ///
    /// Cost: the estimator's density queries plus `O(hits + segments searched)`.
    ///
    /// Errors: a non-finite pose or twist, or a density query at a non-finite point.
    pub fn step(
        &mut self,
        pose: &Pose2,
        twist: Twist,
        path: &Path,
        hits: LaserHits<'_>,
        kde: &Kde<'_>,
        rng: &mut impl Rng,
    ) -> Result<Command> {
        check_twist(twist)?;
        let cfg = self.config;
        let p = collision_probability(kde, pose, &cfg.area, cfg.estimator, rng)?;
        self.command(pose, twist, path, hits, p)
    }

    /// Steps 5 to 7 of Algorithm 2 with the collision probability `p` already computed (steps
    /// 2 to 4, [`collision_probability`] over [`NavConfig::area`]): what
    /// [`CautiousController::step`] does after its density queries, for a caller that times
    /// or computes them apart (the simulated trial's Fig. 12).
    ///
    /// ```
    /// use grovemap::nav::{CautiousController, LaserHits, NavConfig, Path, Twist};
    /// use grovemap::{Point2, Pose2};
    /// let path = Path::open(vec![Point2::new(0.0, 0.0), Point2::new(10.0, 0.0)])?;
    /// let mut c = CautiousController::new(NavConfig::default())?;
    /// let pose = Pose2::new(0.0, 0.0, 0.0);
    /// let free = c.step_with_probability(&pose, Twist::ZERO, &path, LaserHits::None, 0.0)?;
    /// c.reset();
    /// let busy = c.step_with_probability(&pose, Twist::ZERO, &path, LaserHits::None, 0.5)?;
    /// assert!(busy.v_mps < free.v_mps); // eq. (3): slower where an object is likely
    /// # Ok::<(), grovemap::Error>(())
    /// ```
    ///
    /// Errors: a non-finite pose or twist, or a `p` outside `[0, 1]`.
    pub fn step_with_probability(
        &mut self,
        pose: &Pose2,
        twist: Twist,
        path: &Path,
        hits: LaserHits<'_>,
        p: f64,
    ) -> Result<Command> {
        check_twist(twist)?;
        if !(0.0..=1.0).contains(&p) {
            return Err(crate::Error::InvalidParameter {
                name: "collision probability",
                value: p,
                expected: "a probability in [0, 1]",
            });
        }
        self.command(pose, twist, path, hits, p)
    }

    /// Steps 5 to 7 with a checked twist and `p`.
    fn command(
        &mut self,
        pose: &Pose2,
        twist: Twist,
        path: &Path,
        hits: LaserHits<'_>,
        p: f64,
    ) -> Result<Command> {
        let cfg = self.config;
        let u = self.follower.step(pose, path)?;
        let mut f = match hits {
            LaserHits::None => Repulsion::none(),
            LaserHits::World(pts) => {
                Repulsion::from_world_points_at(pose, pts, &cfg.impedance, twist.v_mps)
            }
            LaserHits::Robot(pts) => {
                Repulsion::from_robot_points_at(pts, &cfg.impedance, twist.v_mps)
            }
        };
        f.narrow_turn_room_by(
            self.memory
                .iter()
                .flatten()
                .map(|&p| pose.inverse_transform_point(p)),
            &cfg.impedance,
        );
        self.remember(pose, hits);
        let (v, w) = cfg.fusion.fuse(u.v_mps, u.w_radps, p, &f);
        let v = cfg.impedance.limit_speed(v, &f);
        let stopped = f.stop || f.ahead_m <= cfg.impedance.safety_m;
        let w = cfg.impedance.limit_turn(w, twist.w_radps, &f);
        let stalled = !stopped
            && !u.at_end
            && (u.v_mps > STALL_SPEED_MPS || u.w_radps.abs() > STALL_TURN_RADPS)
            && v.abs() <= STALL_SPEED_MPS
            && w.abs() <= STALL_TURN_RADPS;
        Ok(Command {
            v_mps: v,
            w_radps: w,
            p,
            f_lateral: f.f_lateral,
            f_longitudinal: f.f_longitudinal,
            stopped,
            stalled,
            path: u,
        })
    }
}

/// The measured velocity must be finite.
fn check_twist(twist: Twist) -> Result<()> {
    for (what, value) in [
        ("measured linear speed", twist.v_mps),
        ("measured angular speed", twist.w_radps),
    ] {
        if !value.is_finite() {
            return Err(crate::Error::NonFinite { what, value });
        }
    }
    Ok(())
}
