//! The obstacle detection block of the paper's Fig. 4: impedance-based repulsion from laser hits
//! (Fig. 5, after Secchi and Mut 2003), Algorithm 2 step 6.
//!
//! Each hit at distance `d` from the robot and bearing `beta` from its heading (robot frame,
//! `beta = atan2(y, x)`, counter-clockwise positive, so `beta > 0` is on the left) inside the
//! front field of view `|beta| <= fov_half` and with `d < d_max` pushes with magnitude
//!
//! ```text
//! |F| = k_f min(1, (d_max - d) / (d_max - d_min))
//! ```
//!
//! (zero at `d_max`, growing linearly as the hit approaches, saturated at `k_f` from `d_min`
//! inwards) along the direction from the hit to the robot, `-(cos beta, sin beta)`. Its two
//! components in the robot frame are the longitudinal `F_long = -|F| cos beta` (along the
//! heading; negative brakes) and the lateral `F_lat = -|F| sin beta` (to the left positive; an
//! obstacle on the left gives `F_lat < 0`, a push to the right).
//!
//! The hits combine by [`ForceAggregation`]: the most critical hit (the default: independent
//! of the laser's angular resolution, a wall counts once) or the vector sum.
//! A hit in the corridor ahead (`|y| <= stop_half_width`) less than the stop distance ahead
//! (`0 < x < safety_m + v^2 / (2 brake)` at the robot's speed `v`) sets [`Repulsion::stop`]:
//! an imminent collision, the linear speed is zero (Section 7). The paper's safety distance is
//! `safety_m` alone; a robot that cannot stop at once (a P3-AT brakes at about 0.3 m/s^2)
//! would then end up `v^2 / (2 brake)` closer than it, so the distance grows with the speed
//! ([`ImpedanceConfig::stop_distance_m`]). A hit beside the robot, which it is passing, does
//! not stop it.
//!
//! **Turning near a hit.** The paper's safety stop zeroes only the linear speed, and the
//! lateral force keeps turning the robot. Turning in place swings the body's corners (see
//! [`super::Footprint`]): a right turn away from an obstacle ahead-left moves the front-left
//! corner into it. So a hit, at any bearing, less than `turn_clearance_m` from the
//! [`ImpedanceConfig::footprint`] blocks the direction of rotation that would bring the body
//! closer to it ([`Repulsion::left_turn_blocked`], [`Repulsion::right_turn_blocked`]), and
//! the fusion drops a rotation in a blocked direction.

use crate::error::{Error, Result, positive};
use crate::math::{Point2, Pose2};

use super::footprint::Footprint;

/// How the repulsions of several hits combine.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ForceAggregation {
    /// The force of the hit with the largest magnitude (ties: the first in the input).
    #[default]
    MostCritical,
    /// The vector sum over all hits (grows with the beam density).
    Sum,
}

/// The distances and gain of the impedance law (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImpedanceConfig {
    /// Distance below which the repulsion is saturated, metres (> 0). Default 0.5.
    pub d_min_m: f64,
    /// Distance from which hits repel, metres (> `d_min_m`). Default 2.0.
    pub d_max_m: f64,
    /// Largest repulsion magnitude `k_f` (dimensionless force units). Default 1.0.
    pub k_force: f64,
    /// Safety distance: a hit less than this far ahead of the robot at rest (`0 < x <
    /// safety_m`; moving, [`ImpedanceConfig::stop_distance_m`]) inside its corridor (`|y| <=
    /// stop_half_width_m`) stops it, metres from the wheel axis (>= 0). Default 0.4.
    pub safety_m: f64,
    /// The deceleration the robot brakes with, m/s^2 (> 0; infinite for the paper's fixed
    /// safety distance): the stop distance at speed `v` is `safety_m + v^2 / (2 brake_mps2)`.
    /// Default 0.3 (a P3-AT on grass, as in `grovemap_sim`'s robot).
    pub brake_mps2: f64,
    /// Half-width of the corridor ahead checked against the safety distance, metres (>= 0).
    /// Default 0.35 (a P3-AT's half-width, 0.25 m, plus a margin).
    pub stop_half_width_m: f64,
    /// Half-angle of the field of view considered, radians in `(0, pi]`. Default pi/2 (the
    /// front half-plane: obstacles behind neither brake nor steer).
    pub fov_half_rad: f64,
    /// How hits combine. Default [`ForceAggregation::MostCritical`].
    pub aggregation: ForceAggregation,
    /// The robot's footprint, for the turn clearance. Default: a Pioneer 3-AT's
    /// ([`Footprint::default`]).
    pub footprint: Footprint,
    /// A hit nearer than this to the footprint, at any bearing, blocks the rotation that
    /// would bring the body closer to it, metres (>= 0; 0 turns the check off). Default 0.10:
    /// the margin beside the body that `stop_half_width_m` keeps for the default footprint
    /// (0.35 - 0.25 m).
    pub turn_clearance_m: f64,
}

impl Default for ImpedanceConfig {
    fn default() -> Self {
        Self {
            d_min_m: 0.5,
            d_max_m: 2.0,
            k_force: 1.0,
            safety_m: 0.4,
            brake_mps2: 0.3,
            stop_half_width_m: 0.35,
            fov_half_rad: std::f64::consts::FRAC_PI_2,
            aggregation: ForceAggregation::MostCritical,
            footprint: Footprint::default(),
            turn_clearance_m: 0.10,
        }
    }
}

impl ImpedanceConfig {
    /// Checks every field's range (see the field docs).
    ///
    /// Errors: [`Error::InvalidParameter`] naming the first bad field.
    pub fn validate(&self) -> Result<()> {
        positive("d_min_m", self.d_min_m)?;
        positive("d_max_m", self.d_max_m)?;
        if self.d_max_m <= self.d_min_m {
            return Err(Error::InvalidParameter {
                name: "d_max_m",
                value: self.d_max_m,
                expected: "greater than d_min_m",
            });
        }
        positive("k_force", self.k_force)?;
        super::path_following::non_negative("safety_m", self.safety_m)?;
        if self.brake_mps2.is_nan() || self.brake_mps2 <= 0.0 {
            return Err(Error::InvalidParameter {
                name: "brake_mps2",
                value: self.brake_mps2,
                expected: "a positive deceleration (infinite for a fixed safety distance)",
            });
        }
        super::path_following::non_negative("stop_half_width_m", self.stop_half_width_m)?;
        self.footprint.validate()?;
        super::path_following::non_negative("turn_clearance_m", self.turn_clearance_m)?;
        if !(self.fov_half_rad > 0.0 && self.fov_half_rad <= std::f64::consts::PI) {
            return Err(Error::InvalidParameter {
                name: "fov_half_rad",
                value: self.fov_half_rad,
                expected: "an angle in (0, pi]",
            });
        }
        Ok(())
    }

    /// How far ahead a hit in the corridor stops the robot at `speed_mps`:
    /// `safety_m + v^2 / (2 brake_mps2)`, metres (`safety_m` at rest or for an infinite
    /// `brake_mps2`).
    ///
    /// ```
    /// use grovemap::nav::ImpedanceConfig;
    /// let cfg = ImpedanceConfig::default();
    /// assert_eq!(cfg.stop_distance_m(0.0), cfg.safety_m);
    /// // At 0.3 m/s a P3-AT needs 0.15 m more to stop.
    /// assert!((cfg.stop_distance_m(0.3) - (cfg.safety_m + 0.15)).abs() < 1e-12);
    /// ```
    pub fn stop_distance_m(&self, speed_mps: f64) -> f64 {
        let v = if speed_mps.is_finite() {
            speed_mps.abs()
        } else {
            0.0
        };
        self.safety_m + v * v / (2.0 * self.brake_mps2)
    }

    /// The repulsion magnitude `k_f min(1, (d_max - d) / (d_max - d_min))` of a hit at `d_m`,
    /// zero from `d_max` outwards.
    pub fn magnitude(&self, d_m: f64) -> f64 {
        if d_m >= self.d_max_m {
            return 0.0;
        }
        self.k_force * ((self.d_max_m - d_m) / (self.d_max_m - self.d_min_m)).min(1.0)
    }
}

/// The repulsion from one scan's hits, robot frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Repulsion {
    /// Lateral component `F_lat` (paper's `F_l`), positive to the robot's left.
    pub f_lateral: f64,
    /// Longitudinal component `F_long` (paper's `F_t`), positive ahead; braking is negative.
    pub f_longitudinal: f64,
    /// Distance to the closest hit in the field of view, metres (infinite if none).
    pub closest_m: f64,
    /// Bearing of that hit, radians (0 if none).
    pub closest_bearing_rad: f64,
    /// Whether a hit is inside the safety distance, in the corridor ahead.
    pub stop: bool,
    /// Whether a left (counter-clockwise) turn would bring the body closer to a hit less
    /// than `turn_clearance_m` from it.
    pub left_turn_blocked: bool,
    /// Whether a right (clockwise) turn would.
    pub right_turn_blocked: bool,
}

impl Repulsion {
    /// No obstacle.
    pub fn none() -> Self {
        Self {
            closest_m: f64::INFINITY,
            ..Self::default()
        }
    }

    /// The repulsion from hits given in the robot frame (`x` forward, `y` left), metres, for
    /// a robot at rest (the stop distance is `safety_m`; see
    /// [`Repulsion::from_robot_points_at`]). Non-finite hits are skipped. `O(hits)`.
    ///
    /// ```
    /// use grovemap::Point2;
    /// use grovemap::nav::{ImpedanceConfig, Repulsion};
    /// let cfg = ImpedanceConfig::default();
    /// // An obstacle 1 m ahead and 1 m to the left pushes back and to the right.
    /// let f = Repulsion::from_robot_points(&[Point2::new(1.0, 1.0)], &cfg);
    /// assert!(f.f_longitudinal < 0.0 && f.f_lateral < 0.0 && !f.stop);
    /// ```
    pub fn from_robot_points(hits_robot: &[Point2], cfg: &ImpedanceConfig) -> Self {
        Self::from_robot_points_at(hits_robot, cfg, 0.0)
    }

    /// [`Repulsion::from_robot_points`] for a robot moving at `speed_mps`: the stop distance
    /// is [`ImpedanceConfig::stop_distance_m`] at that speed. `O(hits)`.
    pub fn from_robot_points_at(
        hits_robot: &[Point2],
        cfg: &ImpedanceConfig,
        speed_mps: f64,
    ) -> Self {
        Self::accumulate(
            hits_robot.iter().copied(),
            cfg,
            cfg.stop_distance_m(speed_mps),
        )
    }

    /// The repulsion from hits given in the world frame, seen from `pose`, for a robot at
    /// rest. `O(hits)`.
    pub fn from_world_points(pose: &Pose2, hits_world: &[Point2], cfg: &ImpedanceConfig) -> Self {
        Self::from_world_points_at(pose, hits_world, cfg, 0.0)
    }

    /// [`Repulsion::from_world_points`] for a robot moving at `speed_mps`. `O(hits)`.
    pub fn from_world_points_at(
        pose: &Pose2,
        hits_world: &[Point2],
        cfg: &ImpedanceConfig,
        speed_mps: f64,
    ) -> Self {
        Self::accumulate(
            hits_world.iter().map(|&p| pose.inverse_transform_point(p)),
            cfg,
            cfg.stop_distance_m(speed_mps),
        )
    }

    fn accumulate(hits: impl Iterator<Item = Point2>, cfg: &ImpedanceConfig, stop_m: f64) -> Self {
        let mut out = Self::none();
        let mut best = 0.0;
        for p in hits {
            if !(p.x.is_finite() && p.y.is_finite()) {
                continue;
            }
            if cfg.footprint.distance_to(p) < cfg.turn_clearance_m {
                let rate = cfg.footprint.distance_rate(p);
                out.left_turn_blocked |= rate < 0.0;
                out.right_turn_blocked |= rate > 0.0;
            }
            let d = p.x.hypot(p.y);
            let beta = p.y.atan2(p.x);
            if beta.abs() > cfg.fov_half_rad {
                continue;
            }
            if d < out.closest_m {
                out.closest_m = d;
                out.closest_bearing_rad = beta;
            }
            out.stop |= p.x > 0.0 && p.x < stop_m && p.y.abs() <= cfg.stop_half_width_m;
            let m = cfg.magnitude(d);
            if m <= 0.0 {
                continue;
            }
            let (s, c) = beta.sin_cos();
            match cfg.aggregation {
                ForceAggregation::MostCritical => {
                    if m > best {
                        best = m;
                        out.f_longitudinal = -m * c;
                        out.f_lateral = -m * s;
                    }
                }
                ForceAggregation::Sum => {
                    out.f_longitudinal -= m * c;
                    out.f_lateral -= m * s;
                }
            }
        }
        out
    }
}
