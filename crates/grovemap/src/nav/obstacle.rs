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
//! (`0 < x < safety_m + v reaction + v^2 / (2 brake)` at the robot's speed `v`) sets
//! [`Repulsion::stop`]: an imminent collision, the linear speed is zero (Section 7). The
//! paper's safety distance is `safety_m` alone; a robot that cannot stop at once (a P3-AT
//! answers in about 0.25 s and brakes at about 0.3 m/s^2) would then end up its stopping
//! distance closer than it, so the distance grows with the speed
//! ([`ImpedanceConfig::stop_distance_m`]). A hit beside the robot, which it is passing, does
//! not stop it.
//!
//! **Turning near a hit.** The paper's safety stop zeroes only the linear speed, and the
//! lateral force keeps turning the robot. Turning in place swings the body's corners (see
//! [`super::Footprint`]): a right turn away from an obstacle ahead-left moves the front-left
//! corner into it. So for each direction of rotation [`Repulsion`] keeps the **turn room**:
//! how far the robot may still turn that way before its body comes within `turn_clearance_m`
//! of a hit (at any bearing): `min (d - turn_clearance) / min(|q|, r)` over the hits `q` that
//! way brings closer (`dd/dθ` of that sign, [`super::Footprint::distance_rate`]), with `r`
//! the footprint's half-diagonal. Relative to the body a point `|q|` from the wheel axis moves
//! `|q|` per radian, no point of the body moves more than `r` per radian, and the distance
//! changes no faster than either, so within the room the clearance holds, not only to first
//! order ([`Repulsion::left_turn_room_rad`]). The other way the distance first grows, but a
//! large enough turn brings the point round to the body again (a hit 5 cm ahead of the
//! front face's left half is as near its right half after 0.91 rad of left turn): that way
//! the room is the angle until the body comes back within the clearance (or, for a hit
//! already inside it, nearer than it is now), found by conservative advancement along the
//! same bound. Hits farther than [`ImpedanceConfig::turn_reach_m`] (0.66 m), and room beyond
//! a quarter turn, are more than any turn needs. A robot turning at `w` turns `w reaction +
//! w^2 / (2 yaw_brake)` more before it stops, so [`ImpedanceConfig::limit_turn`] caps the
//! commanded rate each way at the `w` whose stopping angle is the room, and at 0 if the
//! measured rate already exceeds that cap (the robot then brakes).
//!
//! **Stopping distances.** Likewise the safety stop looks `safety_m + v reaction + v^2 /
//! (2 brake)` ahead at the measured speed `v` ([`ImpedanceConfig::stop_distance_m`]), and
//! [`ImpedanceConfig::limit_speed`] caps the command at the speed that can still stop
//! `safety_m` short of the nearest hit ahead: the robot slows as it closes in rather than
//! driving into the stop distance, and can still creep towards an obstacle it has stopped
//! for.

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
    /// The deceleration the robot brakes with, m/s^2 (> 0; infinite, with `reaction_s` 0, for
    /// the paper's fixed safety distance): the stop distance at speed `v` is `safety_m + v
    /// reaction_s + v^2 / (2 brake_mps2)`. Default 0.3 (a P3-AT on grass, as in
    /// `grovemap_sim`'s robot).
    pub brake_mps2: f64,
    /// Half-width of the corridor ahead checked against the safety distance, metres (at least
    /// half of `footprint.width_m`: set it again when widening the footprint). Default 0.35 (a
    /// P3-AT's half-width, 0.25 m, plus a margin).
    pub stop_half_width_m: f64,
    /// Half-angle of the field of view considered, radians in `(0, pi]`. Default pi/2 (the
    /// front half-plane: obstacles behind neither brake nor steer).
    pub fov_half_rad: f64,
    /// How hits combine. Default [`ForceAggregation::MostCritical`].
    pub aggregation: ForceAggregation,
    /// The robot's footprint, for the turn clearance. Default: a Pioneer 3-AT's
    /// ([`Footprint::default`]).
    pub footprint: Footprint,
    /// The clearance that turning keeps from every hit, at any bearing (see the turn room in
    /// the module docs), metres (>= 0). Default 0.10: the margin beside the body that
    /// `stop_half_width_m` keeps for the default footprint (0.35 - 0.25 m).
    pub turn_clearance_m: f64,
    /// How long the robot keeps going before it brakes, seconds (>= 0): its velocity time
    /// constant plus one control period. The stopping distance at `v` is `v reaction +
    /// v^2 / (2 brake)`, and the same for a turn. Default 0.35 (`grovemap_sim`'s P3-AT
    /// answers a command with a time constant of 0.25 s; the laser and control run at 10 Hz).
    pub reaction_s: f64,
    /// The angular deceleration the robot brakes a turn with, rad/s^2 (> 0; infinite: at
    /// once, no cap on turns with room left). Default 1.745 (100 deg/s^2, a P3-AT's, as in
    /// `grovemap_sim`'s robot).
    pub yaw_brake_radps2: f64,
    /// How many earlier scans' hits near the body [`super::CautiousController`] keeps for the
    /// turn room (a front laser loses an object beside the robot as it turns), scans (0: the
    /// current scan only). Default 10: a second at 10 Hz.
    pub memory_scans: usize,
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
            reaction_s: 0.35,
            yaw_brake_radps2: 100f64.to_radians(),
            memory_scans: 10,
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
        for (name, value) in [
            ("brake_mps2", self.brake_mps2),
            ("yaw_brake_radps2", self.yaw_brake_radps2),
        ] {
            if value.is_nan() || value <= 0.0 {
                return Err(Error::InvalidParameter {
                    name,
                    value,
                    expected: "a positive deceleration (infinite: the robot stops at once)",
                });
            }
        }
        super::path_following::non_negative("stop_half_width_m", self.stop_half_width_m)?;
        self.footprint.validate()?;
        if self.stop_half_width_m < 0.5 * self.footprint.width_m {
            return Err(Error::InvalidParameter {
                name: "stop_half_width_m",
                value: self.stop_half_width_m,
                expected: "at least half the footprint's width (a narrower corridor lets the body's sides hit what it does not stop for)",
            });
        }
        super::path_following::non_negative("turn_clearance_m", self.turn_clearance_m)?;
        super::path_following::non_negative("reaction_s", self.reaction_s)?;
        if !(self.fov_half_rad > 0.0 && self.fov_half_rad <= std::f64::consts::PI) {
            return Err(Error::InvalidParameter {
                name: "fov_half_rad",
                value: self.fov_half_rad,
                expected: "an angle in (0, pi]",
            });
        }
        Ok(())
    }

    /// How far ahead a hit in the corridor stops the robot at `speed_mps`: `safety_m` plus
    /// its stopping distance, `|v| reaction_s + v^2 / (2 brake_mps2)`, metres (`safety_m` at
    /// rest; infinite for a speed that is not a number, the cautious reading).
    ///
    /// ```
    /// use grovemap::nav::ImpedanceConfig;
    /// let cfg = ImpedanceConfig::default();
    /// assert_eq!(cfg.stop_distance_m(0.0), cfg.safety_m);
    /// // At 0.3 m/s a P3-AT goes on 0.105 m before it brakes and 0.15 m while it does.
    /// assert!((cfg.stop_distance_m(0.3) - (cfg.safety_m + 0.255)).abs() < 1e-12);
    /// ```
    pub fn stop_distance_m(&self, speed_mps: f64) -> f64 {
        if speed_mps.is_nan() {
            return f64::INFINITY;
        }
        self.safety_m + stopping(speed_mps.abs(), self.reaction_s, self.brake_mps2)
    }

    /// How near the footprint a hit must be to narrow the turn room: `turn_clearance_m` plus
    /// the half-diagonal times a quarter turn, metres (0.66 m for the defaults). A hit farther
    /// away leaves more than a quarter turn of room, more than a turn at 1.5 rad/s needs to
    /// stop (1.17 rad at the default reaction and braking).
    pub fn turn_reach_m(&self) -> f64 {
        self.turn_clearance_m + self.footprint.half_diagonal_m() * TURN_HORIZON_RAD
    }

    /// The linear command `v_cmd_mps` capped at the speed from which the robot can still stop
    /// `safety_m` short of the nearest hit in the corridor ahead (the `v` whose stopping
    /// distance `v reaction + v^2 / (2 brake)` is `ahead_m - safety_m`; 0 closer than
    /// `safety_m`), and 0 under a safety stop ([`Repulsion::stop`]:
    /// the measured speed already exceeds that cap). So the robot neither drives into the
    /// stop distance at a speed it cannot stop from nor stays stopped for good before an
    /// obstacle it can creep towards. m/s.
    ///
    /// ```
    /// use grovemap::Point2;
    /// use grovemap::nav::{ImpedanceConfig, Repulsion};
    /// let cfg = ImpedanceConfig::default();
    /// // 0.655 m ahead, at rest: 0.255 m to the safety distance, from which 0.3 m/s stops.
    /// let f = Repulsion::from_robot_points(&[Point2::new(0.655, 0.0)], &cfg);
    /// assert!((cfg.limit_speed(0.7, &f) - 0.3).abs() < 1e-12);
    /// assert_eq!(cfg.limit_speed(0.2, &f), 0.2);
    /// ```
    pub fn limit_speed(&self, v_cmd_mps: f64, f: &Repulsion) -> f64 {
        if f.stop {
            return 0.0;
        }
        let room = (f.ahead_m - self.safety_m).max(0.0);
        v_cmd_mps.min(stoppable(room, self.reaction_s, self.brake_mps2))
    }

    /// The angular command `w_cmd_radps` capped by the turn room (see the module docs): a
    /// turn towards a side with room `R` radians is limited to the rate whose stopping angle
    /// `w reaction + w^2 / (2 yaw_brake)` is `R`, and to 0 when the measured rate
    /// `w_meas_radps` that way already exceeds it. Rad/s.
    ///
    /// ```
    /// use grovemap::Point2;
    /// use grovemap::nav::{ImpedanceConfig, Repulsion};
    /// let cfg = ImpedanceConfig::default();
    /// // 5 cm ahead of the front face, right of centre: a left turn swings the front-right
    /// // corner into it, and there is no room left that way.
    /// let f = Repulsion::from_robot_points(&[Point2::new(0.305, -0.15)], &cfg);
    /// assert_eq!(f.left_turn_room_rad, 0.0);
    /// assert_eq!(cfg.limit_turn(1.0, 0.0, &f), 0.0);
    /// assert_eq!(cfg.limit_turn(-1.0, 0.0, &f), -1.0);
    /// ```
    pub fn limit_turn(&self, w_cmd_radps: f64, w_meas_radps: f64, f: &Repulsion) -> f64 {
        let cap = |room: f64, w_meas_that_way: f64| {
            let c = stoppable(room, self.reaction_s, self.yaw_brake_radps2);
            if w_meas_that_way > c { 0.0 } else { c }
        };
        if w_cmd_radps > 0.0 {
            w_cmd_radps.min(cap(f.left_turn_room_rad, w_meas_radps))
        } else if w_cmd_radps < 0.0 {
            w_cmd_radps.max(-cap(f.right_turn_room_rad, -w_meas_radps))
        } else {
            w_cmd_radps
        }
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
    /// How far ahead the nearest hit in the corridor ahead is (`x` of the hits with `x > 0`
    /// and `|y| <= stop_half_width_m`), metres (infinite if none): the stop is `ahead_m <
    /// stop_distance_m(v)`, and [`ImpedanceConfig::limit_speed`] caps the command by it.
    pub ahead_m: f64,
    /// How far the robot may turn left (counter-clockwise) and keep `turn_clearance_m` from
    /// every hit, radians (a lower bound, see the module docs): over the hits a left turn
    /// brings closer the smallest `(d - turn_clearance) / min(|q|, half-diagonal)`, 0 if one
    /// is already within the clearance; over those it first takes the body away from, the
    /// turn until they come round to it again. Infinite if that is more than a quarter turn
    /// for every hit (none within [`ImpedanceConfig::turn_reach_m`]).
    pub left_turn_room_rad: f64,
    /// The same for a right (clockwise) turn.
    pub right_turn_room_rad: f64,
}

impl Repulsion {
    /// Narrows the turn room by one hit `p` (robot frame), `d = |p|` from the wheel axis. A
    /// left turn brings the body closer where the rate is negative.
    fn narrow_turn_room(&mut self, p: Point2, d: f64, k: &TurnRoomCheck) {
        if !k.footprint.is_within(p, k.reach_m) {
            return;
        }
        let (body_d, rate) = k.footprint.distance_and_rate(p);
        if rate == 0.0 {
            return;
        }
        // Turning, the distance to the body changes no faster than the point moves relative
        // to it (|p| per radian) nor than the body's farthest point moves (its half-diagonal
        // per radian): so this much turn keeps the clearance.
        let speed = d.min(k.half_diagonal_m);
        let room = ((body_d - k.clearance_m) / speed).max(0.0);
        let Self {
            left_turn_room_rad: left,
            right_turn_room_rad: right,
            ..
        } = self;
        // A left turn brings the body closer where the rate is negative.
        let (closing, opening, opening_sign) = if rate < 0.0 {
            (left, right, -1.0)
        } else {
            (right, left, 1.0)
        };
        *closing = closing.min(room);
        // The other way the distance first grows, but a large enough turn brings the point
        // round to the body again.
        if let Some(back) = k.return_angle(p, body_d, speed, opening_sign, *opening) {
            *opening = opening.min(back);
        }
    }

    /// Narrows the turn room by remembered hits (robot frame; for instance those of earlier
    /// scans that the turn has taken out of the laser's view). They do not repel or stop.
    /// Non-finite points are skipped. `O(hits)`.
    pub fn narrow_turn_room_by(
        &mut self,
        hits_robot: impl IntoIterator<Item = Point2>,
        cfg: &ImpedanceConfig,
    ) {
        let k = TurnRoomCheck::new(cfg);
        for p in hits_robot {
            if p.x.is_finite() && p.y.is_finite() {
                self.narrow_turn_room(p, (p.x * p.x + p.y * p.y).sqrt(), &k);
            }
        }
    }

    /// No obstacle.
    pub fn none() -> Self {
        Self {
            closest_m: f64::INFINITY,
            ahead_m: f64::INFINITY,
            left_turn_room_rad: f64::INFINITY,
            right_turn_room_rad: f64::INFINITY,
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
        Self::accumulate(hits_robot.iter().copied(), cfg, speed_mps)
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
            speed_mps,
        )
    }

    fn accumulate(
        hits: impl Iterator<Item = Point2>,
        cfg: &ImpedanceConfig,
        speed_mps: f64,
    ) -> Self {
        let stop_m = cfg.stop_distance_m(speed_mps);
        let turn = TurnRoomCheck::new(cfg);
        let mut out = Self::none();
        let mut best = 0.0;
        for p in hits {
            if !(p.x.is_finite() && p.y.is_finite()) {
                continue;
            }
            let d = (p.x * p.x + p.y * p.y).sqrt();
            out.narrow_turn_room(p, d, &turn);
            let beta = p.y.atan2(p.x);
            if beta.abs() > cfg.fov_half_rad {
                continue;
            }
            if d < out.closest_m {
                out.closest_m = d;
                out.closest_bearing_rad = beta;
            }
            if p.x > 0.0 && p.y.abs() <= cfg.stop_half_width_m {
                out.ahead_m = out.ahead_m.min(p.x);
                out.stop |= p.x < stop_m;
            }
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

/// What the turn room of every hit needs from the configuration, worked out once per scan
/// rather than per hit (the reach and the half-diagonal each take a `hypot`).
struct TurnRoomCheck {
    footprint: Footprint,
    reach_m: f64,
    half_diagonal_m: f64,
    clearance_m: f64,
}

impl TurnRoomCheck {
    fn new(cfg: &ImpedanceConfig) -> Self {
        Self {
            footprint: cfg.footprint,
            reach_m: cfg.turn_reach_m(),
            half_diagonal_m: cfg.footprint.half_diagonal_m(),
            clearance_m: cfg.turn_clearance_m,
        }
    }

    /// How far the robot may turn the way that first takes the body away from `p` (robot
    /// frame, `body_d` from the body, `sign` +1 for a left turn) before the point comes round
    /// to within `min(clearance, body_d)` of it again (a hit already inside the clearance may
    /// be turned away from, but not come nearer than it is now), radians: a lower bound, `None`
    /// if that is beyond `limit_rad` or [`TURN_HORIZON_RAD`].
    ///
    /// Conservative advancement: the distance changes no faster than `speed` per radian (see
    /// [`Repulsion::narrow_turn_room`]), so from an angle where the margin over the threshold
    /// is `m` the next `m / speed` radians keep it; each step turns that far and measures
    /// again, and stops where the margin is below [`RETURN_TOLERANCE_M`] (the threshold
    /// itself is still `m / speed` further on). Starting exactly at a hit inside the clearance
    /// the threshold sits [`RETURN_TOLERANCE_M`] below its distance, so there is a margin to
    /// advance by. At most [`RETURN_STEPS`] steps; the angle reached is a bound either way.
    fn return_angle(
        &self,
        p: Point2,
        body_d: f64,
        speed: f64,
        sign: f64,
        limit_rad: f64,
    ) -> Option<f64> {
        let limit = limit_rad.min(TURN_HORIZON_RAD);
        let threshold = self
            .clearance_m
            .min((body_d - RETURN_TOLERANCE_M).max(0.5 * body_d));
        let mut margin = body_d - threshold;
        let mut theta = 0.0;
        for _ in 0..RETURN_STEPS {
            theta += margin / speed;
            if theta >= limit {
                return None;
            }
            // The robot turned by theta (counter-clockwise for sign +1) sees the point turned
            // by -theta.
            let (s, c) = (-sign * theta).sin_cos();
            let q = Point2::new(c * p.x - s * p.y, s * p.x + c * p.y);
            margin = self.footprint.distance_to(q) - threshold;
            if margin < RETURN_TOLERANCE_M {
                return Some(theta);
            }
        }
        Some(theta)
    }
}

/// How far ahead the turn room looks, radians: a quarter turn, more than a turn at 1.5 rad/s
/// needs to stop (1.17 rad at the default reaction and braking). Room beyond it counts as
/// unlimited ([`ImpedanceConfig::turn_reach_m`] is the distance that leaves this much).
const TURN_HORIZON_RAD: f64 = std::f64::consts::FRAC_PI_2;

/// The margin, metres, at which [`TurnRoomCheck::return_angle`] takes a point to have come
/// round to the body.
const RETURN_TOLERANCE_M: f64 = 1e-3;

/// The most steps [`TurnRoomCheck::return_angle`] takes.
const RETURN_STEPS: usize = 48;

/// The stopping distance (or angle) from speed `v >= 0`: `v reaction + v^2 / (2 brake)`.
pub(super) fn stopping(v: f64, reaction_s: f64, brake: f64) -> f64 {
    v * reaction_s + v * v / (2.0 * brake)
}

/// The largest speed whose [`stopping`] distance is at most `room >= 0`: the positive root of
/// `v^2 / (2 brake) + v reaction - room = 0`, `brake (sqrt(reaction^2 + 2 room / brake) -
/// reaction)`, written as `2 room / (reaction + sqrt(reaction^2 + 2 room / brake))` so that an
/// infinite `brake` gives `room / reaction` (and both infinite, an infinite speed).
fn stoppable(room: f64, reaction_s: f64, brake: f64) -> f64 {
    if room.is_nan() || room <= 0.0 {
        return 0.0;
    }
    if room.is_infinite() {
        return f64::INFINITY;
    }
    let root = (reaction_s * reaction_s + 2.0 * room / brake).sqrt();
    let den = reaction_s + root;
    if den > 0.0 {
        2.0 * room / den
    } else {
        f64::INFINITY
    }
}
