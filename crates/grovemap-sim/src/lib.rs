//! # grovemap-sim
//!
//! A seeded orchard simulator for grovemap, after the simulations and field trial of the
//! paper's Sections 6 and 7: a grove with regular geometry plus Gaussian noise, weeds placed
//! around the trees with denser areas, workers pruning along the rows (50 s per tree) and a
//! casual worker who passes once, stools and a person walking back and forth, and a
//! Pioneer-P3-AT-like unicycle with drifting wheel odometry and a 180-degree 2-D laser that
//! follows the eight-shaped reference path.
//!
//! Every run is reproducible from one master seed ([`SeedTree`]); each random stream (tree
//! noise, weeds, each worker, odometry, laser) has its own sub-seed, so adding a worker leaves
//! the others unchanged. The simulator does no I/O: scenarios come from TOML strings
//! ([`Scenario::from_toml_str`]) or the built-ins ([`Scenario::paper_weeds`],
//! [`Scenario::paper_workers`], [`Scenario::trial`]).
//!
//! ```
//! use grovemap_sim::{Scenario, Simulation};
//! let mut sim = Simulation::new(&Scenario::paper_workers())?;
//! let mut frames = 0;
//! while sim.time_s() < 5.0 {
//!     frames += sim.step(0.05)?.len(); // 20 Hz control loop, 10 Hz scans
//! }
//! assert_eq!(frames, 50);
//! // Ground truth: where every worker is now.
//! let present = sim.world().agent_positions_at(sim.time_s());
//! assert_eq!(present.len(), 9); // eight pruners and the casual worker
//! # Ok::<(), grovemap_sim::SimError>(())
//! ```

mod agents;
pub mod coverage;
mod error;
pub mod experiment;
mod grove;
mod laser;
mod path;
mod raycast;
mod robot;
mod scenario;
mod seed;
pub mod shift;
mod sim;
pub mod slam_eval;
pub mod trial;
mod weeds;
mod world;

pub use agents::{Agent, AgentKind, PathNoise, Route, Schedule, Stop};
pub use error::{Result, SimError};
pub use grove::{GroveConfig, SimGrove};
pub use laser::{Laser, LaserConfig};
pub use path::{FollowerConfig, PurePursuit, ReferencePath};
pub use raycast::{Circle, CircleGrid, cast_brute_force, ray_circle};
pub use robot::{Odometry, OdometryConfig, RobotConfig, RobotState, Unicycle};
pub use scenario::{
    CasualConfig, ObstacleConfig, PathConfig, Scenario, WalkerConfig, WorkersConfig,
};
pub use seed::SeedTree;
pub use sim::{SimFrame, Simulation};
pub use weeds::{WeedConfig, WeedField};
pub use world::{World, streams};
