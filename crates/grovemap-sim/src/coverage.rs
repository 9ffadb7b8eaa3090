//! Uneven coverage (issue 9, section 3, first scenario): one corridor driven ten times as
//! often as another, the same true worker presence in both. The paper's hit density sees the
//! busy corridor as about ten times more dangerous; the presence probability of
//! [`grovemap::effort`] divides by the observation effort and recovers equal presence.
//!
//! # The world
//!
//! Two straight corridors (alleys between two rows of trees, the robot heading `+y` along the
//! middle) `corridor_gap_m` apart, far enough that the laser (`laser.range_max_m`) never sees
//! one from the other. In each, `spots_per_corridor` places where a worker (a disc of radius
//! `worker_radius_m`) stands, alternately left and right of the robot's path at
//! `spot_offset_m`; each worker is there during a fraction `presence` of every `cycle_s`
//! seconds, with a seeded phase per spot: the true presence of every spot is exactly
//! `presence`, in both corridors. The robot drives the busy corridor `passes_busy` times and
//! the quiet one `passes_quiet` times, always in the same direction and at the same speed, so
//! the two corridors differ only in how often they were seen.
//!
//! # What is measured
//!
//! Hits on workers go to the hits store (trees are structure: the ray caster knows which
//! circle a beam met, a perfect classifier); every beam's free part goes to the store of looks.
//! At each spot's centre the run reads the paper's hit density and the presence probability
//! (with the look length `pi r / 2`, the mean chord of a worker's disc) and averages them per
//! corridor ([`CorridorEstimate`]).

use grovemap::effort::{LookConfig, LookSampler, Looks, PresenceMap, PresenceParams};
use grovemap::{Accuracy, Bandwidth, Observation, ObservationStore, Point2, Pose2, Real, Vector2};

use crate::error::{Result, SimError, positive};
use crate::laser::{Laser, LaserConfig};
use crate::raycast::{Circle, CircleGrid, ray_circle};
use crate::seed::SeedTree;

/// The coverage scenario's parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct CoverageConfig {
    /// Master seed (worker phases, laser noise, the stores and the look sampler).
    pub seed: u64,
    /// Length of each corridor, metres.
    pub corridor_length_m: Real,
    /// Distance between the two corridors' centre lines, metres.
    pub corridor_gap_m: Real,
    /// Distance of the tree rows from a corridor's centre line, metres.
    pub row_offset_m: Real,
    /// Distance between trees along a row, metres.
    pub tree_spacing_m: Real,
    /// Trunk radius, metres.
    pub trunk_radius_m: Real,
    /// Passes along the busy corridor.
    pub passes_busy: u32,
    /// Passes along the quiet corridor.
    pub passes_quiet: u32,
    /// Robot speed, m/s.
    pub speed_mps: Real,
    /// Worker places per corridor.
    pub spots_per_corridor: u32,
    /// Lateral distance of a worker place from the robot's path, metres.
    pub spot_offset_m: Real,
    /// Radius of a worker, metres.
    pub worker_radius_m: Real,
    /// True presence: the fraction of the time a worker is at each place, in (0, 1).
    pub presence: Real,
    /// Period of a worker's on/off cycle, seconds.
    pub cycle_s: Real,
    /// The laser.
    pub laser: LaserConfig,
    /// Quota of the hits store.
    pub hits_quota: usize,
    /// Quota of the store of looks.
    pub looks_quota: usize,
    /// Expected looks per metre of free beam.
    pub looks_per_m: Real,
    /// Kernel bandwidth of both maps, metres.
    pub bandwidth_m: Real,
    /// The presence threshold of unknown places (confidence).
    pub min_looks: Real,
}

impl Default for CoverageConfig {
    /// Two 24 m corridors 20 m apart, 4 worker places each at 1.8 m from the path, presence
    /// 0.3 on a 4 s cycle, 10 passes against 1 at 0.5 m/s, a 180-degree 1-degree laser with an
    /// 8 m range at 10 Hz, C = 10,000 hits and 200,000 looks at 1 per metre, h = 0.4 m.
    fn default() -> Self {
        Self {
            seed: 2018,
            corridor_length_m: 24.0,
            corridor_gap_m: 20.0,
            row_offset_m: 3.0,
            tree_spacing_m: 2.0,
            trunk_radius_m: 0.15,
            passes_busy: 10,
            passes_quiet: 1,
            speed_mps: 0.5,
            spots_per_corridor: 4,
            spot_offset_m: 1.8,
            worker_radius_m: 0.25,
            presence: 0.3,
            cycle_s: 4.0,
            laser: LaserConfig {
                range_max_m: 8.0,
                ..LaserConfig::default()
            },
            hits_quota: 10_000,
            looks_quota: 200_000,
            looks_per_m: 1.0,
            bandwidth_m: 0.4,
            min_looks: 5.0,
        }
    }
}

/// One corridor's estimates, averaged over its worker places.
#[derive(Debug, Clone, PartialEq)]
pub struct CorridorEstimate {
    /// `"busy"` or `"quiet"`.
    pub name: &'static str,
    /// Passes driven along it.
    pub passes: u32,
    /// The true presence at each place.
    pub truth: Real,
    /// Mean of the paper's hit density (1/m^2) at the places.
    pub hit_density: Real,
    /// Mean presence probability at the places (NaN if any place is unknown).
    pub presence: Real,
    /// Root mean square of the places' delta-method standard errors of the presence.
    pub presence_se: Real,
    /// Mean effort density at the places, metre-seconds per m^2.
    pub effort_m_s_per_m2: Real,
    /// Mean confidence (kernel-weighted stored hits and looks) at the places.
    pub confidence: Real,
    /// Worker hits offered in this corridor.
    pub hits_offered: u64,
}

/// What a coverage run produced: both stores and the per-corridor estimates.
#[derive(Debug, Clone)]
pub struct CoverageRun {
    /// The config it ran with.
    pub config: CoverageConfig,
    /// The hits store (worker hits only).
    pub hits: ObservationStore,
    /// The looks.
    pub looks: Looks,
    /// Busy corridor first, then the quiet one.
    pub corridors: [CorridorEstimate; 2],
    /// Worker places: `(corridor index, centre)`.
    pub spots: Vec<(usize, Point2)>,
    /// Tree positions.
    pub trees: Vec<Point2>,
    /// Scans simulated.
    pub scans: u64,
    /// Simulated time, seconds.
    pub duration_s: Real,
    /// The look length used for the presence, `pi r / 2`, metres.
    pub look_length_m: Real,
}

impl CoverageRun {
    /// The presence map of the run's stores, with its bandwidth and look length.
    ///
    /// Errors: an invalid bandwidth or threshold in the config.
    pub fn presence_map(&self) -> Result<PresenceMap<'_>> {
        Ok(PresenceMap::new(
            &self.hits,
            &self.looks,
            Bandwidth::isotropic(self.config.bandwidth_m)?,
            Accuracy::default(),
            PresenceParams::new(self.look_length_m, self.config.min_looks)?,
        ))
    }

    /// Ratio of the busy corridor's estimate to the quiet one's: hit density and presence
    /// (truth 1 for both).
    pub fn ratios(&self) -> (Real, Real) {
        let [b, q] = &self.corridors;
        (b.hit_density / q.hit_density, b.presence / q.presence)
    }
}

/// The centre line's x of corridor `c` (0 busy, 1 quiet).
fn corridor_x(config: &CoverageConfig, c: usize) -> Real {
    c as Real * config.corridor_gap_m
}

/// Runs the scenario, calling `progress(fraction done)` after every pass.
///
/// Errors: [`SimError::InvalidParameter`] naming a bad field; the core's errors for bad store
/// or look settings.
pub fn run_coverage(config: &CoverageConfig, progress: impl FnMut(Real)) -> Result<CoverageRun> {
    run_coverage_recorded(config, progress, |_| {})
}

/// [`run_coverage`], handing every scan to `on_scan` as it is taken (to record the run, as
/// `grovemap simulate coverage --bag` does). The poses are exact: the scenario has no
/// odometry error, so a frame's odometry is its true pose, and its increment is the motion
/// since the previous scan, which between passes includes the jump to the next corridor's
/// start (the robot turns round out of sight, 5 s). The ranges are the noisy ones the run
/// used, in the laser's beam order, `range_max_m` where nothing was hit.
///
/// Errors: as [`run_coverage`].
pub fn run_coverage_recorded(
    config: &CoverageConfig,
    mut progress: impl FnMut(Real),
    mut on_scan: impl FnMut(&crate::SimFrame),
) -> Result<CoverageRun> {
    let c = config;
    for (name, v) in [
        ("corridor_length_m", c.corridor_length_m),
        ("corridor_gap_m", c.corridor_gap_m),
        ("row_offset_m", c.row_offset_m),
        ("tree_spacing_m", c.tree_spacing_m),
        ("trunk_radius_m", c.trunk_radius_m),
        ("speed_mps", c.speed_mps),
        ("spot_offset_m", c.spot_offset_m),
        ("worker_radius_m", c.worker_radius_m),
        ("cycle_s", c.cycle_s),
        ("bandwidth_m", c.bandwidth_m),
    ] {
        positive(name, v)?;
    }
    if !(c.presence > 0.0 && c.presence < 1.0) {
        return Err(SimError::InvalidParameter {
            name: "presence",
            value: c.presence,
            expected: "a fraction in (0, 1)",
        });
    }
    if c.corridor_gap_m
        <= c.laser.range_max_m + c.row_offset_m.max(c.spot_offset_m + c.worker_radius_m)
    {
        return Err(SimError::InvalidParameter {
            name: "corridor_gap_m",
            value: c.corridor_gap_m,
            expected: "more than the laser range plus the corridor's half-width (no corridor may see into the other)",
        });
    }
    if c.passes_busy == 0 || c.passes_quiet == 0 || c.spots_per_corridor == 0 {
        return Err(SimError::InvalidParameter {
            name: "passes_busy / passes_quiet / spots_per_corridor",
            value: 0.0,
            expected: "at least 1 each",
        });
    }
    let seeds = SeedTree::new(c.seed);
    let laser = Laser::new(c.laser.clone())?;
    let geometry = laser.geometry().clone();
    let mut noise_rng = seeds.rng("laser", 0);

    // Trees on both sides of both corridors.
    let mut trees = Vec::new();
    for k in 0..2 {
        let x0 = corridor_x(c, k);
        let n = (c.corridor_length_m / c.tree_spacing_m).floor() as i64;
        for side in [-1.0, 1.0] {
            for i in -2..=n + 2 {
                trees.push(Point2::new(
                    x0 + side * c.row_offset_m,
                    i as Real * c.tree_spacing_m,
                ));
            }
        }
    }
    let grid = CircleGrid::new(
        trees
            .iter()
            .map(|&p| Circle::new(p, c.trunk_radius_m))
            .collect(),
        2.0,
    )?;
    // Worker places, evenly along each corridor, alternately right and left; seeded phases.
    let mut spots = Vec::new();
    let mut phases = Vec::new();
    for k in 0..2 {
        for i in 0..c.spots_per_corridor {
            let y = c.corridor_length_m * (f64::from(i) + 0.5) / f64::from(c.spots_per_corridor);
            let side = if i % 2 == 0 { 1.0 } else { -1.0 };
            spots.push((k, Point2::new(corridor_x(c, k) + side * c.spot_offset_m, y)));
            let u = (seeds.seed("coverage-phase", spots.len() as u64) >> 11) as Real
                / (1u64 << 53) as Real;
            phases.push(u * c.cycle_s);
        }
    }
    let present = |s: usize, t: Real| ((t + phases[s]) % c.cycle_s) < c.presence * c.cycle_s;

    let mut hits = ObservationStore::builder()
        .quota(c.hits_quota)
        .seed(seeds.seed("coverage-hits", 0))
        .build()?;
    let period = laser.period_s();
    let looks_store = ObservationStore::builder()
        .quota(c.looks_quota)
        .seed(seeds.seed("coverage-looks", 0))
        .build()?;
    let sampler = LookSampler::new(
        LookConfig::new(c.looks_per_m, period)?,
        seeds.seed("coverage-sampler", 0),
    );
    let mut looks = Looks::new(looks_store, sampler);

    // The pass order: the quiet passes spread evenly among the busy ones.
    let total = c.passes_busy + c.passes_quiet;
    let order: Vec<usize> = (0..total)
        .map(|i| {
            let q_before = (u64::from(i) * u64::from(c.passes_quiet)) / u64::from(total);
            let q_after = (u64::from(i + 1) * u64::from(c.passes_quiet)) / u64::from(total);
            usize::from(q_after > q_before)
        })
        .collect();
    let mut t = 0.0;
    let mut scans = 0u64;
    let mut hits_offered = [0u64; 2];
    let (mut true_r, mut noisy, mut batch, mut workers) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let start_y = -2.0;
    let end_y = c.corridor_length_m + 2.0;
    let mut last_pose = Pose2::new(
        corridor_x(c, order.first().copied().unwrap_or(0)),
        start_y,
        std::f64::consts::FRAC_PI_2,
    );
    for (pass, &k) in order.iter().enumerate() {
        let x = corridor_x(c, k);
        let mut y = start_y;
        while y <= end_y {
            let robot = Pose2::new(x, y, std::f64::consts::FRAC_PI_2);
            workers.clear();
            workers.extend(
                spots
                    .iter()
                    .enumerate()
                    .filter(|&(s, (kk, _))| *kk == k && present(s, t))
                    .map(|(_, &(_, p))| Circle::new(p, c.worker_radius_m)),
            );
            // True ranges against trees and workers; remember which beams met a worker.
            let sensor = laser.sensor_pose(robot);
            let o = sensor.position();
            true_r.clear();
            batch.clear();
            let mut worker_beams = Vec::new();
            for i in 0..laser.beam_count() {
                let Some(p1) = laser.beam_point(robot, i, 1.0) else {
                    continue;
                };
                let d = Vector2::new(p1.x - o.x, p1.y - o.y);
                let tree = grid
                    .cast(o, d, c.laser.range_max_m)
                    .unwrap_or(Real::INFINITY);
                let person = workers
                    .iter()
                    .filter_map(|w| ray_circle(o, d, w))
                    .fold(Real::INFINITY, Real::min);
                let r = tree.min(person).min(c.laser.range_max_m);
                if person < tree && person < c.laser.range_max_m {
                    worker_beams.push(i);
                }
                true_r.push(r);
            }
            laser.add_noise_into(&true_r, &mut noise_rng, &mut noisy);
            // A return the noise put at or beyond the maximum range (or below the minimum) is
            // no hit, as the scan pipeline treats it in the other scenarios.
            let valid = c.laser.range_min_m..c.laser.range_max_m;
            for &i in &worker_beams {
                let r = f64::from(noisy[i]);
                if valid.contains(&r)
                    && let Some(p) = laser.beam_point(robot, i, r)
                {
                    batch.push(Observation::new(p.x, p.y, t));
                }
            }
            hits_offered[k] += batch.len() as u64;
            hits.insert_batch(&batch);
            looks.record_scan(&geometry, &noisy, robot, t)?;
            let p = last_pose.inverse_transform_point(robot.position());
            // The ranges lent to the frame for the call, not copied.
            let mut frame = crate::SimFrame {
                t_s: t,
                true_pose: robot,
                odom_pose: robot,
                odom_increment: Pose2::new(
                    p.x,
                    p.y,
                    grovemap::wrap_angle(robot.theta_rad - last_pose.theta_rad),
                ),
                // The coverage run's odometry is the truth.
                odom_covariance: nalgebra::Matrix3::zeros(),
                odom_increment_variance: [0.0; 2],
                ranges_m: std::mem::take(&mut noisy),
            };
            on_scan(&frame);
            noisy = std::mem::take(&mut frame.ranges_m);
            last_pose = robot;
            scans += 1;
            t += period;
            y += c.speed_mps * period;
        }
        t += 5.0; // turning round out of sight
        progress((pass + 1) as Real / total as Real);
    }

    let look_length_m = std::f64::consts::PI * c.worker_radius_m / 2.0;
    let mut run = CoverageRun {
        config: c.clone(),
        hits,
        looks,
        corridors: [
            empty("busy", c.passes_busy, c.presence),
            empty("quiet", c.passes_quiet, c.presence),
        ],
        spots,
        trees,
        scans,
        duration_s: t,
        look_length_m,
    };
    let map = run.presence_map()?;
    let mut out = [
        empty("busy", c.passes_busy, c.presence),
        empty("quiet", c.passes_quiet, c.presence),
    ];
    for (k, e) in out.iter_mut().enumerate() {
        let places: Vec<Point2> = run
            .spots
            .iter()
            .filter(|(kk, _)| *kk == k)
            .map(|&(_, p)| p)
            .collect();
        let est = map.at_many(&places)?;
        let n = est.len() as Real;
        e.hit_density = est.iter().map(|x| x.hit_density_per_m2).sum::<Real>() / n;
        e.presence = est
            .iter()
            .map(|x| x.presence().unwrap_or(Real::NAN))
            .sum::<Real>()
            / n;
        e.presence_se = (est.iter().map(|x| x.presence_se.powi(2)).sum::<Real>() / n).sqrt();
        e.effort_m_s_per_m2 = est.iter().map(|x| x.effort_m_s_per_m2).sum::<Real>() / n;
        e.confidence = est.iter().map(|x| x.confidence).sum::<Real>() / n;
        e.hits_offered = hits_offered[k];
    }
    run.corridors = out;
    Ok(run)
}

fn empty(name: &'static str, passes: u32, truth: Real) -> CorridorEstimate {
    CorridorEstimate {
        name,
        passes,
        truth,
        hit_density: Real::NAN,
        presence: Real::NAN,
        presence_se: Real::NAN,
        effort_m_s_per_m2: Real::NAN,
        confidence: Real::NAN,
        hits_offered: 0,
    }
}

/// The least-squares scale `s` that best maps estimates `x_i` onto truths `y_i`,
/// `argmin sum (s x_i - y_i)^2 = sum x y / sum x^2`: the fairest single scale for a map whose
/// units are not the truth's (the paper's density, 1/m^2, against a probability).
pub fn best_fit_scale(pairs: &[(Real, Real)]) -> Real {
    let xy: Real = pairs.iter().map(|(x, y)| x * y).sum();
    let xx: Real = pairs.iter().map(|(x, _)| x * x).sum();
    xy / xx
}
