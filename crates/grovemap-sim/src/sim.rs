//! The simulation loop: agents and robot advanced in fixed physics steps, a laser scan at the
//! laser's rate.

use grovemap::{Point2, Pose2, Real, wrap_angle};
use rand::rngs::Xoshiro256PlusPlus;

use crate::error::{Result, SimError, positive};
use crate::laser::Laser;
use crate::path::{PurePursuit, ReferencePath};
use crate::raycast::Circle;
use crate::robot::{Odometry, Unicycle};
use crate::scenario::{PathConfig, Scenario};
use crate::seed::SeedTree;
use crate::world::{World, streams};

/// One laser scan with the robot's true and odometric poses at that instant.
#[derive(Debug, Clone, PartialEq)]
pub struct SimFrame {
    /// Simulation time of the scan, seconds.
    pub t_s: Real,
    /// The robot's true pose (world frame).
    pub true_pose: Pose2,
    /// The integrated wheel odometry (odometry frame, equal to the world frame at `t = 0`).
    pub odom_pose: Pose2,
    /// The odometry motion since the previous frame (or since the start), in the previous
    /// frame's odometry pose: `prev^-1 * odom_pose`, heading difference wrapped.
    pub odom_increment: Pose2,
    /// The covariance of `odom_pose` `(x, y, theta)` as the odometry propagates it (see
    /// [`crate::Odometry::covariance`]; zero for perfect odometry).
    pub odom_covariance: nalgebra::Matrix3<Real>,
    /// The variances of the measured distance and rotation of `odom_increment`, m^2 and
    /// rad^2 (see [`crate::Odometry::take_increment_variance`]).
    pub odom_increment_variance: [Real; 2],
    /// One range per beam in the paper's bearing order (0 = right ... pi = left), metres;
    /// `range_max_m` where nothing was hit. Feed them with
    /// [`Laser::geometry`] to the core's scan pipeline.
    pub ranges_m: Vec<f32>,
}

/// A running simulation of a [`Scenario`].
///
/// ```
/// use grovemap_sim::{Scenario, Simulation};
/// let mut sim = Simulation::new(&Scenario::paper_weeds())?;
/// let frame = sim.next_frame();
/// assert!((frame.t_s - 0.1).abs() < 1e-12);
/// assert_eq!(frame.ranges_m.len(), sim.laser().beam_count());
/// // Ray casts of the same scan feed the core's pipeline through the laser's geometry:
/// let mut points = grovemap::ScanPoints::default();
/// sim.laser().geometry().project_into(&frame.ranges_m, frame.true_pose, &mut points)?;
/// assert!(!points.points().is_empty());
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug, Clone)]
pub struct Simulation {
    world: World,
    laser: Laser,
    path: ReferencePath,
    follower: PurePursuit,
    robot: Unicycle,
    odom: Odometry,
    laser_rng: Xoshiro256PlusPlus,
    dt_s: Real,
    ticks_per_scan: u64,
    tick: u64,
    target_s: Real,
    duration_s: Option<Real>,
    last_odom: Pose2,
    dynamic: Vec<Circle>,
    external: Vec<Circle>,
    true_ranges: Vec<Real>,
}

impl Simulation {
    /// Builds the world, robot and sensors of `scenario`.
    ///
    /// Errors: any invalid parameter of the scenario; [`SimError::InvalidParameter`] if the
    /// laser period is not a whole multiple of the physics step.
    pub fn new(scenario: &Scenario) -> Result<Self> {
        let dt = positive("physics_dt_s", scenario.physics_dt_s)?;
        if let Some(d) = scenario.duration_s {
            crate::error::non_negative("duration_s", d)?;
        }
        let world = World::new(scenario)?;
        let laser = Laser::new(scenario.laser.clone())?;
        let ratio = laser.period_s() / dt;
        if (ratio - ratio.round()).abs() > 1e-6 || ratio.round() < 1.0 {
            return Err(SimError::InvalidParameter {
                name: "physics_dt_s",
                value: dt,
                expected: "a step that divides the laser period (1 / laser.rate_hz)",
            });
        }
        let nominal = world.grove().nominal();
        let path = match &scenario.path {
            PathConfig::Eight { laps, margin_m } => {
                ReferencePath::eight(nominal, *margin_m, *laps)?
            }
            PathConfig::CorridorLoop {
                corridors,
                laps,
                margin_m,
            } => {
                ReferencePath::corridor_loop(nominal, corridors[0], corridors[1], *margin_m, *laps)?
            }
            PathConfig::Polyline { points } => {
                ReferencePath::new(points.iter().map(|&[x, y]| Point2::new(x, y)).collect())?
            }
        };
        let start = match scenario.robot.start_pose {
            Some([x, y, th]) => {
                let p = Pose2::new(x, y, th);
                if !p.is_finite() {
                    return Err(SimError::InvalidParameter {
                        name: "robot.start_pose",
                        value: x + y + th,
                        expected: "finite x, y and heading",
                    });
                }
                p
            }
            None => path.start_pose(),
        };
        let seeds = SeedTree::new(scenario.seed);
        let robot = Unicycle::new(scenario.robot.clone(), start)?;
        let odom = Odometry::new(
            scenario.odometry.clone(),
            start,
            seeds.rng(streams::ODOMETRY, 0),
        )?;
        Ok(Self {
            world,
            true_ranges: Vec::with_capacity(laser.beam_count()),
            laser,
            path,
            follower: PurePursuit::new(scenario.follower.clone())?,
            robot,
            odom,
            laser_rng: seeds.rng(streams::LASER, 0),
            dt_s: dt,
            ticks_per_scan: ratio.round() as u64,
            tick: 0,
            target_s: 0.0,
            duration_s: scenario.duration_s,
            last_odom: start,
            dynamic: Vec::new(),
            external: Vec::new(),
        })
    }

    /// The world (ground truth).
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The laser (beam geometry for the core's pipeline).
    pub fn laser(&self) -> &Laser {
        &self.laser
    }

    /// The robot's reference path.
    pub fn path(&self) -> &ReferencePath {
        &self.path
    }

    /// The simulation time, seconds (a whole number of physics steps).
    pub fn time_s(&self) -> Real {
        self.tick as Real * self.dt_s
    }

    /// The robot's true pose.
    pub fn true_pose(&self) -> Pose2 {
        self.robot.state().pose
    }

    /// How far along its reference path the robot has progressed, metres (the path
    /// follower's arc length; divide by the length of one lap to count laps).
    pub fn path_progress_m(&self) -> Real {
        self.follower.progress_s()
    }

    /// The integrated odometry pose.
    pub fn odom_pose(&self) -> Pose2 {
        self.odom.pose()
    }

    /// The robot's true state (pose and velocities).
    pub fn robot_state(&self) -> crate::robot::RobotState {
        self.robot.state()
    }

    /// Whether the run is over: the scenario's duration has passed, or (without a duration)
    /// the robot has reached the end of its path.
    pub fn finished(&self) -> bool {
        match self.duration_s {
            Some(d) => self.time_s() >= d - 1e-9,
            None => self.follower.finished(&self.path, self.true_pose()),
        }
    }

    /// Advances the simulation by `dt_s` seconds (any positive amount: the physics runs in
    /// fixed steps up to the new time) and returns the scans taken on the way, usually zero or
    /// one.
    ///
    /// Errors: [`SimError::InvalidParameter`] for a `dt_s` that is negative or not finite.
    pub fn step(&mut self, dt_s: Real) -> Result<Vec<SimFrame>> {
        crate::error::non_negative("step dt_s", dt_s)?;
        self.target_s += dt_s;
        let mut frames = Vec::new();
        while (self.tick + 1) as Real * self.dt_s <= self.target_s + 1e-9 {
            if let Some(f) = self.tick_once() {
                frames.push(f);
            }
        }
        Ok(frames)
    }

    /// Advances to the next scan and returns it.
    pub fn next_frame(&mut self) -> SimFrame {
        loop {
            if let Some(f) = self.tick_once() {
                self.target_s = self.time_s();
                return f;
            }
        }
    }

    /// Circles the laser sees besides the world's (cleared and replaced by `circles`): agents
    /// driven from outside the world, such as the closed-loop trial's pedestrian who waits for
    /// the robot ([`crate::trial`]). They stay until replaced.
    pub fn set_external_circles(&mut self, circles: &[Circle]) {
        self.external.clear();
        self.external.extend_from_slice(circles);
    }

    /// The physics step, seconds.
    pub fn physics_dt_s(&self) -> Real {
        self.dt_s
    }

    /// Advances one physics step with the robot driven by the commanded `(v_mps, w_rad_s)`
    /// instead of the built-in pure-pursuit follower (closed-loop control from outside, Fig. 4),
    /// and returns the scan if one was taken at the new time. The robot's limits and dynamics
    /// still apply ([`Unicycle::step`]). The follower's progress is not updated.
    ///
    /// Errors: [`crate::SimError::InvalidParameter`] for a command that is NaN or infinite
    /// (a controller's fault, which would otherwise make the true pose NaN for good); nothing
    /// is advanced.
    pub fn tick_commanded(&mut self, v_mps: Real, w_rad_s: Real) -> Result<Option<SimFrame>> {
        for (name, value) in [
            ("commanded speed v_mps", v_mps),
            ("commanded turn rate w_rad_s", w_rad_s),
        ] {
            if !value.is_finite() {
                return Err(crate::SimError::InvalidParameter {
                    name,
                    value,
                    expected: "a finite command",
                });
            }
        }
        let f = self.tick_with(v_mps, w_rad_s);
        self.target_s = self.time_s();
        Ok(f)
    }

    fn tick_once(&mut self) -> Option<SimFrame> {
        let (v, w) = self.follower.command(&self.path, self.robot.state().pose);
        self.tick_with(v, w)
    }

    fn tick_with(&mut self, v: Real, w: Real) -> Option<SimFrame> {
        let (ds, dth) = self.robot.step(v, w, self.dt_s);
        self.odom.integrate(ds, dth);
        self.tick += 1;
        self.tick
            .is_multiple_of(self.ticks_per_scan)
            .then(|| self.scan())
    }

    fn scan(&mut self) -> SimFrame {
        let t = self.time_s();
        self.world.agent_circles_into(t, &mut self.dynamic);
        self.dynamic.extend_from_slice(&self.external);
        let pose = self.robot.state().pose;
        self.laser.cast_true_into(
            pose,
            self.world.static_grid(),
            &self.dynamic,
            &mut self.true_ranges,
        );
        let mut ranges = Vec::with_capacity(self.true_ranges.len());
        self.laser
            .add_noise_into(&self.true_ranges, &mut self.laser_rng, &mut ranges);
        let odom = self.odom.pose();
        let prev = self.last_odom;
        let p = prev.inverse_transform_point(odom.position());
        self.last_odom = odom;
        SimFrame {
            t_s: t,
            true_pose: pose,
            odom_pose: odom,
            odom_increment: Pose2::new(p.x, p.y, wrap_angle(odom.theta_rad - prev.theta_rad)),
            odom_covariance: self.odom.covariance(),
            odom_increment_variance: self.odom.take_increment_variance(),
            ranges_m: ranges,
        }
    }
}
