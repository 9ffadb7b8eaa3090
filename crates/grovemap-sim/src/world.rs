//! The simulated world: grove, weeds, static obstacles and moving agents, built from a
//! scenario with one random stream per part.

use grovemap::{Point2, Real};
use rand::RngExt as _;

use crate::agents::{Agent, AgentKind, PathNoise, Route, Schedule, Stop};
use crate::error::{Result, SimError, positive};
use crate::grove::SimGrove;
use crate::raycast::{Circle, CircleGrid};
use crate::scenario::{CasualConfig, Scenario, WalkerConfig, WorkersConfig};
use crate::seed::SeedTree;
use crate::weeds::WeedField;

/// Stream names of the [`SeedTree`]: one per random part of a run.
pub mod streams {
    /// Tree position noise.
    pub const GROVE: &str = "grove";
    /// Weed placement.
    pub const WEEDS: &str = "weeds";
    /// Worker `i`'s path noise and phase (index `i`).
    pub const WORKER: &str = "worker";
    /// The casual worker's path noise.
    pub const CASUAL: &str = "casual";
    /// Walker `i`'s path noise (index `i`).
    pub const WALKER: &str = "walker";
    /// Odometry noise.
    pub const ODOMETRY: &str = "odometry";
    /// Laser range noise.
    pub const LASER: &str = "laser";
}

/// The world of a scenario: everything the laser can see, and the ground truth.
#[derive(Debug, Clone)]
pub struct World {
    grove: SimGrove,
    weeds: WeedField,
    obstacles: Vec<Circle>,
    agents: Vec<Agent>,
    static_grid: CircleGrid,
}

impl World {
    /// Builds the world of `scenario`, each part from its own sub-seed of `scenario.seed`.
    ///
    /// Errors: the parts' validation errors ([`SimError::InvalidParameter`] naming the field,
    /// [`SimError::PlacementFailed`], [`SimError::DegeneratePath`]).
    pub fn new(scenario: &Scenario) -> Result<Self> {
        let seeds = SeedTree::new(scenario.seed);
        let grove = scenario.grove.build(seeds.seed(streams::GROVE, 0))?;
        let weeds = scenario
            .weeds
            .build(&grove, seeds.seed(streams::WEEDS, 0))?;
        let mut obstacles = Vec::with_capacity(scenario.obstacles.len());
        for o in &scenario.obstacles {
            crate::error::finite("obstacles.x_m", o.x_m)?;
            crate::error::finite("obstacles.y_m", o.y_m)?;
            positive("obstacles.radius_m", o.radius_m)?;
            obstacles.push(Circle::new(Point2::new(o.x_m, o.y_m), o.radius_m));
        }
        let mut agents = workers(&scenario.workers, &grove, &seeds)?;
        if let Some(c) = &scenario.casual {
            agents.push(casual(c, &grove, &seeds)?);
        }
        for (i, w) in scenario.walkers.iter().enumerate() {
            agents.push(walker(w, seeds.seed(streams::WALKER, i as u64))?);
        }
        let circles: Vec<Circle> = grove
            .trunk_circles()
            .chain(weeds.patches().iter().copied())
            .chain(obstacles.iter().copied())
            .collect();
        let static_grid = CircleGrid::new(circles, scenario.raycast_cell_m)?;
        Ok(Self {
            grove,
            weeds,
            obstacles,
            agents,
            static_grid,
        })
    }

    /// The grove (nominal grid and true trees).
    pub fn grove(&self) -> &SimGrove {
        &self.grove
    }

    /// The weeds and their true density.
    pub fn weeds(&self) -> &WeedField {
        &self.weeds
    }

    /// The static obstacles.
    pub fn obstacles(&self) -> &[Circle] {
        &self.obstacles
    }

    /// The moving agents: workers in order, then the casual worker, then the walkers.
    pub fn agents(&self) -> &[Agent] {
        &self.agents
    }

    /// The grid over every static circle (trunks, weeds, obstacles) the laser casts against.
    pub fn static_grid(&self) -> &CircleGrid {
        &self.static_grid
    }

    /// Ground-truth presence: `(agent index, kind, centre)` of every agent in the world at
    /// time `t_s`, in agent order. Pure: any time, any order.
    pub fn agent_positions_at(&self, t_s: Real) -> Vec<(usize, AgentKind, Point2)> {
        self.agents
            .iter()
            .enumerate()
            .filter_map(|(i, a)| a.position_at(t_s).map(|p| (i, a.kind(), p)))
            .collect()
    }

    /// The agents present at `t_s` as circles, written into `out` (cleared first).
    pub fn agent_circles_into(&self, t_s: Real, out: &mut Vec<Circle>) {
        out.clear();
        out.extend(
            self.agents
                .iter()
                .filter_map(|a| a.position_at(t_s).map(|p| Circle::new(p, a.radius_m()))),
        );
    }
}

fn check_walk(name: &'static str, speed: Real, radius: Real, sd: Real) -> Result<()> {
    positive(name, speed)?;
    positive("agent radius_m", radius)?;
    crate::error::non_negative("agent path_noise_sd_m", sd)?;
    Ok(())
}

/// The pruning workers: worker `i` on its corridor, with a random phase along its cycle.
fn workers(cfg: &WorkersConfig, grove: &SimGrove, seeds: &SeedTree) -> Result<Vec<Agent>> {
    if cfg.count == 0 {
        return Ok(Vec::new());
    }
    check_walk(
        "workers.speed_mps",
        cfg.speed_mps,
        cfg.radius_m,
        cfg.path_noise_sd_m,
    )?;
    crate::error::non_negative("workers.pause_s", cfg.pause_s)?;
    positive("workers.noise_knot_spacing_m", cfg.noise_knot_spacing_m)?;
    let l = grove.nominal().layout();
    if l.rows < 2 {
        return Err(SimError::InvalidParameter {
            name: "grove.rows",
            value: f64::from(l.rows),
            expected: "at least 2 rows when there are workers",
        });
    }
    let (d, s) = (l.row_spacing_m, l.tree_spacing_m);
    if !(cfg.lane_offset_m > 0.0 && cfg.lane_offset_m < 0.5 * d) {
        return Err(SimError::InvalidParameter {
            name: "workers.lane_offset_m",
            value: cfg.lane_offset_m,
            expected: "between 0 and half the row spacing",
        });
    }
    let n = l.trees_per_row;
    let x_end = f64::from(n - 1) * s;
    let mut out = Vec::with_capacity(cfg.count as usize);
    for i in 0..cfg.count {
        let a = match &cfg.corridors {
            Some(c) if !c.is_empty() => c[i as usize % c.len()],
            _ => i % (l.rows - 1),
        };
        if a + 1 >= l.rows {
            return Err(SimError::InvalidParameter {
                name: "workers.corridors",
                value: f64::from(a),
                expected: "corridors below rows - 1",
            });
        }
        let y_a = f64::from(a) * d + cfg.lane_offset_m;
        let y_b = f64::from(a + 1) * d - cfg.lane_offset_m;
        let points = vec![
            Point2::new(0.0, y_a),
            Point2::new(x_end, y_a),
            Point2::new(x_end, y_b),
            Point2::new(0.0, y_b),
            Point2::new(0.0, y_a),
        ];
        let cross = y_b - y_a;
        let mut stops = Vec::with_capacity(2 * n as usize);
        for k in 0..n {
            stops.push(Stop {
                s_m: f64::from(k) * s,
                pause_s: cfg.pause_s,
            });
        }
        for k in (0..n).rev() {
            stops.push(Stop {
                s_m: x_end + cross + (x_end - f64::from(k) * s),
                pause_s: cfg.pause_s,
            });
        }
        let route = Route::new(points, cfg.speed_mps, stops)?;
        let mut rng = seeds.rng(streams::WORKER, u64::from(i));
        let phase_s = rng.random_range(0.0..route.period_s());
        let noise = PathNoise {
            sd_m: cfg.path_noise_sd_m,
            knot_spacing_m: cfg.noise_knot_spacing_m,
            seed: rng.random(),
        };
        out.push(Agent::new(
            AgentKind::Worker,
            cfg.radius_m,
            route,
            Schedule::Cyclic { phase_s },
            noise,
        )?);
    }
    Ok(out)
}

fn casual(cfg: &CasualConfig, grove: &SimGrove, seeds: &SeedTree) -> Result<Agent> {
    check_walk(
        "casual.speed_mps",
        cfg.speed_mps,
        cfg.radius_m,
        cfg.path_noise_sd_m,
    )?;
    crate::error::finite("casual.start_s", cfg.start_s)?;
    let points = match &cfg.points {
        Some(p) => p.iter().map(|&[x, y]| Point2::new(x, y)).collect(),
        None => {
            let l = grove.nominal().layout();
            let x = (0.5 * f64::from(l.trees_per_row) - 0.5) * l.tree_spacing_m;
            let y1 = (f64::from(l.rows) - 0.5) * l.row_spacing_m;
            vec![Point2::new(x, -0.5 * l.row_spacing_m), Point2::new(x, y1)]
        }
    };
    let route = Route::new(points, cfg.speed_mps, Vec::new())?;
    let mut rng = seeds.rng(streams::CASUAL, 0);
    Agent::new(
        AgentKind::CasualWorker,
        cfg.radius_m,
        route,
        Schedule::Once {
            start_s: cfg.start_s,
        },
        PathNoise {
            sd_m: cfg.path_noise_sd_m,
            knot_spacing_m: 2.0,
            seed: rng.random(),
        },
    )
}

fn walker(cfg: &WalkerConfig, seed: u64) -> Result<Agent> {
    check_walk(
        "walkers.speed_mps",
        cfg.speed_mps,
        cfg.radius_m,
        cfg.path_noise_sd_m,
    )?;
    crate::error::non_negative("walkers.pause_s", cfg.pause_s)?;
    crate::error::finite("walkers.phase_s", cfg.phase_s)?;
    let (a, b) = (
        Point2::new(cfg.from[0], cfg.from[1]),
        Point2::new(cfg.to[0], cfg.to[1]),
    );
    let len = (b - a).norm();
    let route = Route::new(
        vec![a, b, a],
        cfg.speed_mps,
        vec![
            Stop {
                s_m: len,
                pause_s: cfg.pause_s,
            },
            Stop {
                s_m: 2.0 * len,
                pause_s: cfg.pause_s,
            },
        ],
    )?;
    Agent::new(
        AgentKind::Walker,
        cfg.radius_m,
        route,
        Schedule::Cyclic {
            phase_s: cfg.phase_s,
        },
        PathNoise {
            sd_m: cfg.path_noise_sd_m,
            knot_spacing_m: 1.0,
            seed,
        },
    )
}
