//! Scenarios: every parameter of a run, from TOML or the built-in paper set-ups.

use grovemap::Real;
use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::grove::GroveConfig;
use crate::laser::LaserConfig;
use crate::path::FollowerConfig;
use crate::robot::{OdometryConfig, RobotConfig};
use crate::weeds::WeedConfig;

/// Everything a run needs; same scenario and seed, same frames, bit for bit.
///
/// Parse one with [`Scenario::from_toml_str`]; every table and field is optional (the
/// defaults are [`Scenario::paper_weeds`]'s), unknown fields are errors:
///
/// ```
/// use grovemap_sim::Scenario;
/// let s = Scenario::from_toml_str(r#"
///     seed = 7
///     duration_s = 60.0
///     [grove]
///     rows = 4
///     trees_per_row = 6
///     [weeds]
///     patches = 20
///     [workers]
///     count = 2
///     [[obstacles]]
///     x_m = 10.0
///     y_m = 3.0
///     [path]
///     kind = "eight"
///     laps = 2
/// "#)?;
/// assert_eq!((s.seed, s.grove.rows, s.workers.count, s.obstacles.len()), (7, 4, 2, 1));
/// let err = Scenario::from_toml_str("[grove]\nrowz = 3").unwrap_err();
/// assert!(err.to_string().contains("rowz"));
/// # Ok::<(), grovemap_sim::SimError>(())
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// A name for reports.
    pub name: String,
    /// The master seed; every random stream derives its own from it (see
    /// [`SeedTree`](crate::SeedTree)).
    pub seed: u64,
    /// How long to run, seconds; `None` to run until the robot finishes its path.
    pub duration_s: Option<Real>,
    /// The grove.
    pub grove: GroveConfig,
    /// The weeds.
    pub weeds: WeedConfig,
    /// The pruning workers.
    pub workers: WorkersConfig,
    /// The casual worker, if any.
    pub casual: Option<CasualConfig>,
    /// People walking back and forth.
    pub walkers: Vec<WalkerConfig>,
    /// Static obstacles (stools).
    pub obstacles: Vec<ObstacleConfig>,
    /// The robot's limits and dynamics.
    pub robot: RobotConfig,
    /// The odometry error model.
    pub odometry: OdometryConfig,
    /// The laser.
    pub laser: LaserConfig,
    /// The reference path.
    pub path: PathConfig,
    /// The path follower.
    pub follower: FollowerConfig,
    /// The physics step, seconds (the laser period must be a whole multiple).
    pub physics_dt_s: Real,
    /// Cell side of the ray-casting grid, metres.
    pub raycast_cell_m: Real,
}

impl Default for Scenario {
    fn default() -> Self {
        Self {
            name: "weeds".to_owned(),
            seed: 2018,
            duration_s: None,
            grove: GroveConfig::default(),
            weeds: WeedConfig::default(),
            workers: WorkersConfig::default(),
            casual: None,
            walkers: Vec::new(),
            obstacles: Vec::new(),
            robot: RobotConfig::default(),
            odometry: OdometryConfig::default(),
            laser: LaserConfig::default(),
            path: PathConfig::default(),
            follower: FollowerConfig::default(),
            physics_dt_s: 0.01,
            raycast_cell_m: 1.0,
        }
    }
}

impl Scenario {
    /// Parses a scenario from TOML; absent fields take [`Scenario::default`]'s values.
    ///
    /// Errors: [`SimError::Toml`](crate::SimError::Toml) for syntax errors, unknown fields
    /// and wrong types (the message names the field and its line). Values are checked when the
    /// simulation is built.
    pub fn from_toml_str(s: &str) -> Result<Self> {
        Ok(toml::from_str(s)?)
    }

    /// The scenario as TOML (for saving a built-in scenario to edit).
    ///
    /// Errors: [`SimError::Toml`](crate::SimError::Toml) if a value cannot be written (a NaN).
    pub fn to_toml_string(&self) -> Result<String> {
        toml::to_string(self).map_err(|e| crate::SimError::Toml {
            message: e.to_string(),
        })
    }

    /// The first simulation of the paper (Section 6.1, Fig. 6): weeds around the trees of a
    /// noisy 9 x 14 grove (about 3000 m^2), no workers, one eight-shaped lap.
    pub fn paper_weeds() -> Self {
        Self::default()
    }

    /// The second simulation (Section 6.2, Figs. 7-8): eight workers pruning along the
    /// corridors (50 s per tree, 1.2 m/s, noisy paths), one casual worker who crosses the
    /// grove once at the start in front of the robot, no weeds, ten eight-shaped laps.
    pub fn paper_workers() -> Self {
        Self {
            name: "workers".to_owned(),
            weeds: WeedConfig {
                patches: 0,
                ..WeedConfig::default()
            },
            workers: WorkersConfig {
                count: 8,
                ..WorkersConfig::default()
            },
            casual: Some(CasualConfig::default()),
            path: PathConfig::Eight {
                laps: 10,
                margin_m: 4.0,
            },
            ..Self::default()
        }
    }

    /// The field trial's world as the paper describes it (Section 7, Figs. 9-10): a scaled
    /// grove of traffic cones (3 rows of 6, 2.5 m x 2 m), a loop along the two corridors'
    /// centre lines, a stool in the middle of the first corridor and a person walking back and
    /// forth along the second; 500 s.
    ///
    /// The closed-loop trial `grovemap simulate trial` runs ([`crate::trial::TrialConfig::paper`])
    /// starts from this world but changes two things, explained there: the stool stands
    /// 0.35 m off the centre line (on it, it is a potential-field local minimum in front of
    /// which the robot comes to rest), and the walker is replaced by a person *crossing* the
    /// second corridor, who yields to the robot. A scenario file built from this one is
    /// therefore not the trial the command runs.
    pub fn trial() -> Self {
        let grove = GroveConfig {
            rows: 3,
            trees_per_row: 6,
            row_spacing_m: 2.5,
            tree_spacing_m: 2.0,
            trunk_radius_m: 0.15,
            position_noise_sd_m: 0.03,
        };
        let x_mid = 0.5 * f64::from(grove.trees_per_row - 1) * grove.tree_spacing_m;
        let x_end = f64::from(grove.trees_per_row - 1) * grove.tree_spacing_m;
        Self {
            name: "trial".to_owned(),
            duration_s: Some(500.0),
            weeds: WeedConfig {
                patches: 0,
                ..WeedConfig::default()
            },
            obstacles: vec![ObstacleConfig {
                x_m: x_mid,
                y_m: 0.5 * grove.row_spacing_m,
                radius_m: 0.2,
            }],
            walkers: vec![WalkerConfig {
                from: [0.5, 1.5 * grove.row_spacing_m],
                to: [x_end - 0.5, 1.5 * grove.row_spacing_m],
                ..WalkerConfig::default()
            }],
            path: PathConfig::CorridorLoop {
                corridors: [0, 1],
                laps: 20,
                margin_m: 1.5,
            },
            follower: FollowerConfig {
                speed_mps: 0.4,
                lookahead_m: 1.0,
                ..FollowerConfig::default()
            },
            grove,
            ..Self::default()
        }
    }
}

/// The pruning workers (paper Section 6.2): each walks a cycle round one inter-row corridor,
/// east along the north side of row `a` and back west along the south side of row `a + 1`,
/// pausing `pause_s` at every tree.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WorkersConfig {
    /// Number of workers (0 for none).
    pub count: u32,
    /// The corridor of each worker (corridor `a` lies between rows `a` and `a + 1`); `None`
    /// assigns worker `i` to corridor `i mod (rows - 1)`.
    pub corridors: Option<Vec<u32>>,
    /// Walking speed, metres per second.
    pub speed_mps: Real,
    /// Pause at each tree, seconds.
    pub pause_s: Real,
    /// Distance of the walking lane from the trunks' line, metres.
    pub lane_offset_m: Real,
    /// Standard deviation of the path noise per axis, metres.
    pub path_noise_sd_m: Real,
    /// Distance between noise knots along the path, metres.
    pub noise_knot_spacing_m: Real,
    /// Body radius the laser sees, metres.
    pub radius_m: Real,
}

impl Default for WorkersConfig {
    fn default() -> Self {
        Self {
            count: 0,
            corridors: None,
            speed_mps: 1.2,
            pause_s: 50.0,
            lane_offset_m: 1.2,
            path_noise_sd_m: 0.2,
            noise_knot_spacing_m: 2.0,
            radius_m: 0.25,
        }
    }
}

/// The casual worker (Section 6.2): walks a path once, starting at `start_s`, then leaves.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CasualConfig {
    /// When the walk starts, seconds.
    pub start_s: Real,
    /// Walking speed, metres per second.
    pub speed_mps: Real,
    /// Body radius, metres.
    pub radius_m: Real,
    /// Standard deviation of the path noise per axis, metres.
    pub path_noise_sd_m: Real,
    /// The path `[[x, y], ...]`, metres; `None` crosses the grove from the south trail to the
    /// north trail between the two middle trees of the rows, in front of a robot starting on
    /// the default eight.
    pub points: Option<Vec<[Real; 2]>>,
}

impl Default for CasualConfig {
    fn default() -> Self {
        Self {
            start_s: 0.0,
            speed_mps: 1.2,
            radius_m: 0.25,
            path_noise_sd_m: 0.2,
            points: None,
        }
    }
}

/// A person walking back and forth between two points (Section 7's dynamic obstacle).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WalkerConfig {
    /// One end, `[x, y]` metres.
    pub from: [Real; 2],
    /// The other end, `[x, y]` metres.
    pub to: [Real; 2],
    /// Walking speed, metres per second.
    pub speed_mps: Real,
    /// Pause at each end, seconds.
    pub pause_s: Real,
    /// Body radius, metres.
    pub radius_m: Real,
    /// Standard deviation of the path noise per axis, metres.
    pub path_noise_sd_m: Real,
    /// Seconds into the first back-and-forth at `t = 0`.
    pub phase_s: Real,
}

impl Default for WalkerConfig {
    fn default() -> Self {
        Self {
            from: [0.0, 0.0],
            to: [8.0, 0.0],
            speed_mps: 1.0,
            pause_s: 2.0,
            radius_m: 0.25,
            path_noise_sd_m: 0.05,
            phase_s: 0.0,
        }
    }
}

/// A static circular obstacle (a stool).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleConfig {
    /// Centre x, metres.
    pub x_m: Real,
    /// Centre y, metres.
    pub y_m: Real,
    /// Radius, metres.
    #[serde(default = "stool_radius")]
    pub radius_m: Real,
}

fn stool_radius() -> Real {
    0.2
}

/// The robot's reference path.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum PathConfig {
    /// The eight-shaped loop along the grove's trails
    /// ([`ReferencePath::eight`](crate::ReferencePath::eight)).
    Eight {
        /// Number of laps.
        #[serde(default = "one")]
        laps: u32,
        /// Headland distance beyond the first and last trees, metres.
        #[serde(default = "headland")]
        margin_m: Real,
    },
    /// A loop through two corridors
    /// ([`ReferencePath::corridor_loop`](crate::ReferencePath::corridor_loop)).
    CorridorLoop {
        /// The two corridors (`k` lies between rows `k` and `k + 1`).
        corridors: [i32; 2],
        /// Number of laps.
        #[serde(default = "one")]
        laps: u32,
        /// Headland distance beyond the first and last trees, metres.
        #[serde(default = "headland")]
        margin_m: Real,
    },
    /// Any polyline `[[x, y], ...]`, metres, driven once.
    Polyline {
        /// The points.
        points: Vec<[Real; 2]>,
    },
}

fn one() -> u32 {
    1
}

fn headland() -> Real {
    4.0
}

impl Default for PathConfig {
    fn default() -> Self {
        PathConfig::Eight {
            laps: 1,
            margin_m: 4.0,
        }
    }
}
