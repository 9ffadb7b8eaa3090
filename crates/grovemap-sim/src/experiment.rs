//! The paper's Section 6 experiments on a simulated grove: a scenario run through the Fig. 4
//! loop (scan conversion and object classification, landmark EKF-SLAM, the bounded store's
//! subsampling, a probability query per scan), and the figures that compare the maps with
//! each other and with the ground truth.
//!
//! Pure and deterministic like the rest of the crate: the per-stage run times come from a
//! clock the caller passes in ([`MappingRun::with_clock`]); without one they are zero.
//!
//! ```
//! use grovemap_sim::experiment::{MappingConfig, MappingRun};
//! use grovemap_sim::Scenario;
//! let mut scenario = Scenario::paper_weeds();
//! scenario.duration_s = Some(3.0);
//! let mut run = MappingRun::new(&scenario, &MappingConfig::weeds())?;
//! while run.step()? {}
//! assert_eq!(run.frames(), 30);
//! assert!(run.bounded().len() <= 1000);
//! # Ok::<(), grovemap_sim::SimError>(())
//! ```

use grovemap::effort::{LookConfig, LookSampler, Looks};
use grovemap::kde::{DensityGrid, GridKde, GridSpec, kde2d_store};
use grovemap::slam::{
    EkfSlam, SlamConfig, TreeDetection, TreeDetector, UnicycleControl, UnicycleModel,
};
use grovemap::{
    Bandwidth, ClassifiedScan, Kde, ObjectClassifier, Observation, ObservationStore, Point2, Pose2,
    Quota, Real, Rect,
};
use nalgebra::Matrix3;

use crate::agents::AgentKind;
use crate::error::{Result, positive};
use crate::scenario::{PathConfig, Scenario};
use crate::sim::{SimFrame, Simulation};

/// The stages of Fig. 12 whose run time is measured.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// Ranges to world points and the tree / out-of-structure split (twice per scan: with the
    /// predicted pose for the trunk detector, with the corrected pose for the store).
    Classification,
    /// EKF prediction from odometry, trunk detection and the update.
    Slam,
    /// Offering the scan's out-of-structure points to the store(s) (Algorithm 1).
    Subsampling,
    /// The object probability in a square ahead of the robot from the bounded store (what the
    /// cautious behaviour of Section 5 asks every cycle).
    Probability,
    /// The rest of Algorithm 2 once the probability is known: path following, the impedance
    /// obstacle avoidance and eq. (3) (the closed-loop trial only; zero in the open-loop
    /// mapping runs, which drive no controller).
    Control,
    /// Recording the observation effort ("looks") along the free part of every beam, when the
    /// run records looks ([`MappingConfig::looks_quota`]); beyond the paper's Fig. 12, and
    /// zero without looks.
    Looks,
}

/// The number of timed stages ([`Stage::ALL`]).
pub const STAGES: usize = 6;

impl Stage {
    /// All stages: Fig. 12's order, then look recording.
    pub const ALL: [Stage; STAGES] = [
        Stage::Classification,
        Stage::Slam,
        Stage::Subsampling,
        Stage::Probability,
        Stage::Control,
        Stage::Looks,
    ];

    /// A short name for reports.
    pub fn name(self) -> &'static str {
        match self {
            Stage::Classification => "scan conversion + classification",
            Stage::Slam => "SLAM",
            Stage::Subsampling => "subsampling",
            Stage::Probability => "probability computation",
            Stage::Control => "controller",
            Stage::Looks => "look recording",
        }
    }

    fn index(self) -> usize {
        self as usize
    }
}

/// Run time per stage over a stretch of simulated time (Fig. 12).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TimingBin {
    /// Simulated time at the end of the stretch, seconds.
    pub t_s: Real,
    /// Scans in the stretch.
    pub frames: u64,
    /// Mean time per scan of each stage ([`Stage::ALL`] order), milliseconds.
    pub mean_ms: [Real; STAGES],
    /// Observations in the bounded store at the end of the stretch.
    pub stored: usize,
}

/// Settings of a [`MappingRun`].
#[derive(Debug, Clone, PartialEq)]
pub struct MappingConfig {
    /// The classification distance delta of Section 4, metres.
    pub delta_m: Real,
    /// The bounded store's quota C.
    pub quota: usize,
    /// Whether a second, unbounded store is fed the same observations (Fig. 6 (a)).
    pub with_unbounded: bool,
    /// The stores' seed.
    pub store_seed: u64,
    /// Bandwidth of the per-scan probability query, metres.
    pub query_bandwidth_m: Real,
    /// Side of the square ahead of the robot whose object probability is computed per scan.
    pub query_square_m: Real,
    /// Laps after which the bounded store is kept as a [`Snapshot`] (the end of the run is
    /// always one).
    pub snapshot_laps: Vec<u32>,
    /// Length of a [`TimingBin`], simulated seconds.
    pub timing_bin_s: Real,
    /// Interval between samples of the agents' true positions, seconds.
    pub presence_interval_s: Real,
    /// Quota of a store of looks (observation effort along the free part of every beam,
    /// `grovemap::effort`) fed beside the bounded store; `None` records no looks.
    pub looks_quota: Option<Quota>,
    /// Expected looks per metre of free beam.
    pub looks_per_m: Real,
}

impl MappingConfig {
    /// Section 6.1: delta = 0.5 m, C = 1000, with the unbounded store alongside.
    pub fn weeds() -> Self {
        Self {
            delta_m: 0.5,
            quota: 1000,
            with_unbounded: true,
            store_seed: 1,
            query_bandwidth_m: 0.5,
            query_square_m: 2.0,
            snapshot_laps: Vec::new(),
            timing_bin_s: 10.0,
            presence_interval_s: 0.5,
            looks_quota: Some(Quota::Bounded(100_000)),
            looks_per_m: 1.0,
        }
    }

    /// Section 6.2: delta = 0.3 m, C = 10,000, a snapshot after the first lap.
    pub fn workers() -> Self {
        Self {
            delta_m: 0.3,
            quota: 10_000,
            with_unbounded: false,
            snapshot_laps: vec![1],
            timing_bin_s: 30.0,
            ..Self::weeds()
        }
    }
}

/// The bounded store and what the robot knew at one moment of the run.
#[derive(Debug, Clone)]
pub struct Snapshot {
    /// Completed laps of the reference path.
    pub laps: u32,
    /// Simulated time, seconds.
    pub t_s: Real,
    /// The bounded store.
    pub store: ObservationStore,
    /// The SLAM tree estimates.
    pub slam_trees: Vec<Point2>,
    /// The SLAM trajectory so far (one point per scan).
    pub slam_path: Vec<Point2>,
    /// The odometry trajectory so far.
    pub odom_path: Vec<Point2>,
    /// Samples of the agents' true positions so far.
    pub presence: Vec<(AgentKind, Point2)>,
    /// The store of looks, when the run records them.
    pub looks: Option<Looks>,
}

/// A scenario run through the Fig. 4 loop into one or two stores.
pub struct MappingRun {
    sim: Simulation,
    config: MappingConfig,
    lap_length_m: Real,
    slam: EkfSlam<UnicycleModel>,
    /// The trees hits are classified against: the nominal grove moved to the filter's
    /// estimates after each update that matched a trunk.
    trees: grovemap::RegularGrove,
    classifier: ObjectClassifier,
    detector: TreeDetector,
    scan: ClassifiedScan,
    detections: Vec<TreeDetection>,
    bounded: ObservationStore,
    unbounded: Option<ObservationStore>,
    looks: Option<Looks>,
    query_bw: Bandwidth,
    slam_path: Vec<Point2>,
    odom_path: Vec<Point2>,
    true_path: Vec<Point2>,
    presence: Vec<(AgentKind, Point2)>,
    next_presence_s: Real,
    snapshots: Vec<Snapshot>,
    clock: Box<dyn FnMut() -> Real>,
    totals_s: [Real; STAGES],
    bins: Vec<TimingBin>,
    bin: ([Real; STAGES], u64),
    bin_end_s: Real,
    frames: u64,
    probability_sum: Real,
    last_frame: Option<SimFrame>,
}

impl MappingRun {
    /// Builds the simulation of `scenario` and the robot's side: the EKF started from the
    /// nominal grove and the exact initial pose, the trunk detector, the classifier and the
    /// store(s).
    ///
    /// Errors: an invalid scenario or setting.
    pub fn new(scenario: &Scenario, config: &MappingConfig) -> Result<Self> {
        positive("delta_m", config.delta_m)?;
        positive("timing_bin_s", config.timing_bin_s)?;
        positive("presence_interval_s", config.presence_interval_s)?;
        positive("query_square_m", config.query_square_m)?;
        let sim = Simulation::new(scenario)?;
        let laps = match scenario.path {
            PathConfig::Eight { laps, .. } | PathConfig::CorridorLoop { laps, .. } => laps.max(1),
            PathConfig::Polyline { .. } => 1,
        };
        let lap_length_m = sim.path().length_m() / Real::from(laps);
        let geometry = sim.laser().geometry().clone();
        let nominal = sim.world().grove().nominal().clone();
        let trunk_r = sim.world().grove().trunk_radius_m();
        let model = UnicycleModel::new(0.03, 0.002, 0.05, 0.01, 0.001)?;
        let slam_config = SlamConfig {
            sensor_m: geometry.mount().position().coords,
            map_new_landmarks: false,
            max_range_m: 15.0,
            ..SlamConfig::default()
        };
        let slam = EkfSlam::new(model, slam_config, sim.true_pose(), Matrix3::zeros())?
            .with_regular_grove(&nominal, scenario.grove.position_noise_sd_m.max(0.1))?;
        let detector = TreeDetector::new(trunk_r, 0.03, 0.01)?;
        let bounded = ObservationStore::builder()
            .quota(config.quota)
            .seed(config.store_seed)
            .build()?;
        let unbounded = if config.with_unbounded {
            Some(
                ObservationStore::builder()
                    .unbounded()
                    .seed(config.store_seed)
                    .build()?,
            )
        } else {
            None
        };
        let looks = match config.looks_quota {
            Some(q) => Some(Looks::new(
                ObservationStore::builder()
                    .with_quota(q)
                    .seed(config.store_seed.wrapping_add(1))
                    .build()?,
                LookSampler::new(
                    LookConfig::new(config.looks_per_m, sim.laser().period_s())?,
                    config.store_seed.wrapping_add(2),
                ),
            )),
            None => None,
        };
        let start = sim.true_pose().position();
        Ok(Self {
            looks,
            config: config.clone(),
            lap_length_m,
            slam,
            trees: nominal,
            classifier: ObjectClassifier::new(config.delta_m)?,
            detector,
            scan: ClassifiedScan::default(),
            detections: Vec::new(),
            bounded,
            unbounded,
            query_bw: Bandwidth::isotropic(config.query_bandwidth_m)?,
            slam_path: vec![start],
            odom_path: vec![start],
            true_path: vec![start],
            presence: Vec::new(),
            next_presence_s: 0.0,
            snapshots: Vec::new(),
            clock: Box::new(|| 0.0),
            totals_s: [0.0; STAGES],
            bins: Vec::new(),
            bin: ([0.0; STAGES], 0),
            bin_end_s: config.timing_bin_s,
            frames: 0,
            probability_sum: 0.0,
            last_frame: None,
            sim,
        })
    }

    /// The same run timed with `clock`, a monotonic clock in seconds (the caller's: the
    /// library reads none).
    pub fn with_clock(mut self, clock: impl FnMut() -> Real + 'static) -> Self {
        self.set_clock(clock);
        self
    }

    /// Times the run with `clock` from now on (see [`MappingRun::with_clock`]).
    pub(crate) fn set_clock(&mut self, clock: impl FnMut() -> Real + 'static) {
        self.clock = Box::new(clock);
    }

    /// The caller's clock now, seconds (0 without one).
    pub(crate) fn now(&mut self) -> Real {
        (self.clock)()
    }

    /// Adds `seconds` of run time to `stage` for the scan being processed (between
    /// [`MappingRun::map_frame`] and [`MappingRun::end_frame`]).
    pub(crate) fn add_stage_time(&mut self, stage: Stage, seconds: Real) {
        self.totals_s[stage.index()] += seconds;
        self.bin.0[stage.index()] += seconds;
    }

    /// Processes the next scan; `false` once the run is over (nothing was done).
    ///
    /// Errors: a SLAM or classification failure (a non-finite pose, say).
    pub fn step(&mut self) -> Result<bool> {
        if self.sim.finished() {
            self.close_bin();
            self.snapshot();
            return Ok(false);
        }
        let frame = self.sim.next_frame();
        self.process_frame(&frame, true)?;
        Ok(true)
    }

    /// The Fig. 4 mapping loop on one scan: SLAM prediction from the odometry increment, the
    /// classification, trunk detection and update, the re-classification with the corrected
    /// pose and the store update; with `query`, the per-scan probability query. Returns the
    /// SLAM pose. The scan's out-of-structure hits stay in [`MappingRun::objects`].
    pub(crate) fn process_frame(&mut self, frame: &SimFrame, query: bool) -> Result<Pose2> {
        let pose = self.map_frame(frame, query)?;
        self.end_frame(frame, pose);
        Ok(pose)
    }

    /// [`MappingRun::process_frame`]'s mapping work on one scan, timed; the scan is counted,
    /// and the bins closed, by [`MappingRun::end_frame`] (a caller may time more stages of
    /// the same scan in between).
    pub(crate) fn map_frame(&mut self, frame: &SimFrame, query: bool) -> Result<Pose2> {
        let geometry = self.sim.laser().geometry();
        let dt = self.sim.laser().period_s();
        let mut lap = [0.0; STAGES];

        // SLAM prediction from the odometry increment.
        let t0 = (self.clock)();
        let inc = frame.odom_increment;
        let ds = inc
            .x_m
            .hypot(inc.y_m)
            .copysign(if inc.x_m < 0.0 { -1.0 } else { 1.0 });
        let u = UnicycleControl::from_increment(ds, inc.theta_rad, dt);
        self.slam.predict(&u, dt)?;
        let t1 = (self.clock)();
        lap[Stage::Slam.index()] += t1 - t0;
        // 1: classify with the predicted pose against the trees as corrected so far (trunk
        // hits for the detector).
        self.classifier.classify_into(
            geometry,
            &frame.ranges_m,
            frame.t_s,
            self.slam.pose(),
            &self.trees,
            &mut self.scan,
        )?;
        let t2 = (self.clock)();
        lap[Stage::Classification.index()] += t2 - t1;
        // 2-3: detect trunks, update.
        self.detections.clear();
        self.detector
            .detect_into(geometry, self.scan.trees(), &mut self.detections);
        let report = self.slam.update(&self.detections)?;
        if report.matched > 0 {
            self.slam.correct_regular_grove(&mut self.trees)?;
        }
        let t3 = (self.clock)();
        lap[Stage::Slam.index()] += t3 - t2;
        // 4: the out-of-structure points placed with the corrected pose, classified against
        // the corrected trees (Section 4: SLAM corrects the differences between the regular
        // map and the actual trees; against the nominal grid, a trunk displaced by more than
        // delta would be stored as an object).
        self.classifier.classify_into(
            geometry,
            &frame.ranges_m,
            frame.t_s,
            report.pose,
            &self.trees,
            &mut self.scan,
        )?;
        let t4 = (self.clock)();
        lap[Stage::Classification.index()] += t4 - t3;
        self.bounded.insert_batch(self.scan.objects());
        if let Some(u) = &mut self.unbounded {
            u.insert_batch(self.scan.objects());
        }

        let t5 = (self.clock)();
        lap[Stage::Subsampling.index()] += t5 - t4;
        // The probability of an object in the square ahead (Section 5's cautious behaviour).
        let pose = report.pose;
        let half = 0.5 * self.config.query_square_m;
        let ahead = pose.transform_point(Point2::new(half + 0.5, 0.0));
        if query && let Some(rect) = Rect::around(ahead, half, half) {
            self.probability_sum += Kde::new(&self.bounded, self.query_bw).probability_in(&rect);
        }
        // Without the query (the trial, which asks Algorithm 2's own) nothing is timed here.
        let t6 = if query { (self.clock)() } else { t5 };
        lap[Stage::Probability.index()] += t6 - t5;
        // Observation effort (beyond the paper; timed as its own stage).
        if let Some(l) = &mut self.looks {
            l.record_scan(geometry, &frame.ranges_m, pose, frame.t_s)?;
        }
        let t7 = (self.clock)();
        lap[Stage::Looks.index()] += t7 - t6;

        for (k, v) in lap.iter().enumerate() {
            self.totals_s[k] += v;
            self.bin.0[k] += v;
        }
        Ok(pose)
    }

    /// Ends the scan [`MappingRun::map_frame`] processed (at SLAM pose `pose`): counts it,
    /// keeps its paths and the agents' presence, closes a timing bin and takes a snapshot when
    /// due.
    pub(crate) fn end_frame(&mut self, frame: &SimFrame, pose: Pose2) {
        self.bin.1 += 1;
        self.frames += 1;
        match &mut self.last_frame {
            // Reusing the ranges' buffer; the exhaustive pattern keeps every field copied.
            Some(last) => {
                let SimFrame {
                    t_s,
                    true_pose,
                    odom_pose,
                    odom_increment,
                    odom_covariance,
                    odom_increment_variance,
                    ranges_m,
                } = frame;
                (last.t_s, last.true_pose, last.odom_pose) = (*t_s, *true_pose, *odom_pose);
                last.odom_increment = *odom_increment;
                last.odom_covariance = *odom_covariance;
                last.odom_increment_variance = *odom_increment_variance;
                last.ranges_m.clone_from(ranges_m);
            }
            None => self.last_frame = Some(frame.clone()),
        }
        self.slam_path.push(pose.position());
        self.odom_path.push(frame.odom_pose.position());
        self.true_path.push(frame.true_pose.position());
        while frame.t_s + 1e-9 >= self.next_presence_s {
            let t = self.next_presence_s;
            self.presence.extend(
                self.sim
                    .world()
                    .agents()
                    .iter()
                    .filter_map(|a| a.position_at(t).map(|p| (a.kind(), p))),
            );
            self.next_presence_s += self.config.presence_interval_s;
        }
        if frame.t_s + 1e-9 >= self.bin_end_s {
            self.close_bin();
        }
        let laps = self.laps();
        if self.config.snapshot_laps.contains(&laps)
            && !self.snapshots.iter().any(|s| s.laps == laps)
        {
            self.snapshot();
        }
    }

    /// The simulation, to drive it from outside (the closed-loop trial).
    pub(crate) fn simulation_mut(&mut self) -> &mut Simulation {
        &mut self.sim
    }

    /// The out-of-structure hits of the last scan processed, placed with the SLAM pose.
    pub fn objects(&self) -> &[Observation] {
        self.scan.objects()
    }

    pub(crate) fn close_bin(&mut self) {
        let (sums, n) = self.bin;
        if n == 0 {
            return;
        }
        self.bins.push(TimingBin {
            t_s: self.sim.time_s(),
            frames: n,
            mean_ms: sums.map(|s| 1e3 * s / n as Real),
            stored: self.bounded.len(),
        });
        self.bin = ([0.0; STAGES], 0);
        self.bin_end_s = self.sim.time_s() + self.config.timing_bin_s;
    }

    fn snapshot(&mut self) {
        let t_s = self.sim.time_s();
        if self.snapshots.iter().any(|s| (s.t_s - t_s).abs() < 1e-9) {
            return;
        }
        self.snapshots.push(Snapshot {
            laps: self.laps(),
            t_s,
            store: self.bounded.clone(),
            slam_trees: self.slam_trees(),
            slam_path: self.slam_path.clone(),
            odom_path: self.odom_path.clone(),
            presence: self.presence.clone(),
            looks: self.looks.clone(),
        });
    }

    /// Completed laps of the reference path (from the follower's progress).
    pub fn laps(&self) -> u32 {
        ((self.sim.path_progress_m() + 1e-6) / self.lap_length_m).floor() as u32
    }

    /// The simulation.
    pub fn simulation(&self) -> &Simulation {
        &self.sim
    }

    /// What a map file of this run keeps of its classification: the regular grove the run
    /// starts from (the nominal grid SLAM corrects) and the classifier (`delta`, tag), so
    /// that pictures draw its trees and `grovemap map --append` classifies later logs alike.
    pub fn map_grove(&self) -> (grovemap::Grove, ObjectClassifier) {
        (
            grovemap::Grove::Regular(self.sim.world().grove().nominal().clone()),
            self.classifier,
        )
    }

    /// The simulated time, seconds.
    pub fn time_s(&self) -> Real {
        self.sim.time_s()
    }

    /// Scans processed.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// The settings the run was built with.
    pub fn config(&self) -> &MappingConfig {
        &self.config
    }

    /// The scan processed last (its time, true and odometric poses and ranges), `None` before
    /// the first: what a recorder of the run (a ROS 2 bag, say) writes after each step.
    pub fn last_frame(&self) -> Option<&SimFrame> {
        self.last_frame.as_ref()
    }

    /// The store of looks, when the run records them.
    pub fn looks(&self) -> Option<&Looks> {
        self.looks.as_ref()
    }

    /// The bounded store.
    pub fn bounded(&self) -> &ObservationStore {
        &self.bounded
    }

    /// The unbounded store, if the configuration asked for one.
    pub fn unbounded(&self) -> Option<&ObservationStore> {
        self.unbounded.as_ref()
    }

    /// The SLAM tree estimates now.
    pub fn slam_trees(&self) -> Vec<Point2> {
        self.slam.landmarks().map(|l| l.position).collect()
    }

    /// The SLAM trajectory, one point per scan (the start first).
    pub fn slam_path(&self) -> &[Point2] {
        &self.slam_path
    }

    /// The odometry trajectory.
    pub fn odom_path(&self) -> &[Point2] {
        &self.odom_path
    }

    /// The true trajectory.
    pub fn true_path(&self) -> &[Point2] {
        &self.true_path
    }

    /// The snapshots taken so far (the end of the run is the last once [`MappingRun::step`]
    /// has returned `false`).
    pub fn snapshots(&self) -> &[Snapshot] {
        &self.snapshots
    }

    /// Total run time of each stage ([`Stage::ALL`] order), seconds of the caller's clock.
    pub fn stage_totals_s(&self) -> [Real; STAGES] {
        self.totals_s
    }

    /// Run time per stage over stretches of simulated time.
    pub fn timing_bins(&self) -> &[TimingBin] {
        &self.bins
    }

    /// The mean of the per-scan probability queries (a check that they ran).
    pub fn mean_query_probability(&self) -> Real {
        self.probability_sum / (self.frames.max(1) as Real)
    }

    /// The RMS distance between the SLAM and true trajectories, and between odometry and
    /// truth, metres.
    pub fn trajectory_rms_m(&self) -> (Real, Real) {
        let rms = |a: &[Point2]| {
            let s: Real = a
                .iter()
                .zip(&self.true_path)
                .map(|(p, q)| (p - q).norm_squared())
                .sum();
            (s / a.len().max(1) as Real).sqrt()
        };
        (rms(&self.slam_path), rms(&self.odom_path))
    }
}

/// How alike two densities on the same grid are.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridComparison {
    /// Hellinger distance of the two normalised to unit mass on the grid, in [0, 1]:
    /// `sqrt(1 - sum_i sqrt(p_i q_i))`.
    pub hellinger: Real,
    /// Pearson correlation of the cell values.
    pub correlation: Real,
    /// Integrated squared error `sum_i (f_i - g_i)^2 A` of the densities as given (1/m^2).
    pub ise: Real,
}

/// Compares two density grids of the same cells ([`GridComparison`]); `cell_area_m2` is the
/// area of one cell. `O(n)`.
///
/// Errors: grids of different sizes.
pub fn compare_grids(f: &[Real], g: &[Real], cell_area_m2: Real) -> Result<GridComparison> {
    if f.len() != g.len() || f.is_empty() {
        return Err(crate::SimError::InvalidParameter {
            name: "grid length",
            value: g.len() as Real,
            expected: "two non-empty grids of the same size",
        });
    }
    let n = f.len() as Real;
    let (sf, sg): (Real, Real) = (f.iter().sum(), g.iter().sum());
    let bc: Real = if sf > 0.0 && sg > 0.0 {
        f.iter()
            .zip(g)
            .map(|(a, b)| (a.max(0.0) / sf * b.max(0.0) / sg).sqrt())
            .sum()
    } else {
        0.0
    };
    let (mf, mg) = (sf / n, sg / n);
    let (mut cov, mut vf, mut vg, mut ise) = (0.0, 0.0, 0.0, 0.0);
    for (a, b) in f.iter().zip(g) {
        cov += (a - mf) * (b - mg);
        vf += (a - mf) * (a - mf);
        vg += (b - mg) * (b - mg);
        ise += (a - b) * (a - b);
    }
    let correlation = if vf > 0.0 && vg > 0.0 {
        cov / (vf * vg).sqrt()
    } else {
        0.0
    };
    Ok(GridComparison {
        hellinger: (1.0 - bc).max(0.0).sqrt(),
        correlation,
        ise: ise * cell_area_m2,
    })
}

/// The common square grid of the maps: `n x n` cells over the smallest square centred on
/// the grove's area grown by `margin_m` (square cells, as Botev's `kde2d` wants).
///
/// Errors: `n` not a power of two in `kde2d`'s range is reported by [`kde_map`] later; a
/// degenerate area here.
pub fn map_grid(area: Rect, margin_m: Real, n: usize) -> Result<GridSpec> {
    let side = area.width().max(area.height()) + 2.0 * margin_m;
    let c = Point2::from(0.5 * (area.min().coords + area.max().coords));
    let origin = Point2::new(c.x - 0.5 * side, c.y - 0.5 * side);
    Ok(GridSpec::new(origin, side / n as Real, n, n)?)
}

/// Botev's diffusion KDE (the paper's `kde2d`) of the store's points on `spec` (which must be
/// square with a power-of-two side, see [`map_grid`]), as a density grid; and the bandwidth
/// it selected `(hx, hy)`.
///
/// Errors: too few points, zero spread, a grid `kde2d` does not take.
pub fn kde_map(store: &ObservationStore, spec: &GridSpec) -> Result<(DensityGrid, (Real, Real))> {
    let n = spec.width();
    let ext = spec.extent();
    let r = kde2d_store(store, n, Some(ext))?;
    let mut values = Vec::with_capacity(n * n);
    for iy in 0..n {
        for ix in 0..n {
            values.push(r.get(ix, iy).unwrap_or(0.0).max(0.0));
        }
    }
    let bw = r.bandwidth();
    Ok((DensityGrid::from_values(*spec, values)?, (bw.hx(), bw.hy())))
}

/// An occupancy-grid-style estimate with the same memory as a store of `cells` points: the
/// histogram of `points` over `cells` square cells tiling `area` (side `sqrt(area / cells)`),
/// as a density (count / (N A_cell)), sampled at the centres of `spec`'s cells (0 outside
/// `area`). Returns the grid, the number of histogram cells and their side in metres.
///
/// Errors: zero cells or a degenerate area.
pub fn histogram_map(
    points: &[Point2],
    area: Rect,
    cells: usize,
    spec: &GridSpec,
) -> Result<(DensityGrid, usize, Real)> {
    let side = positive(
        "histogram cell side",
        (area.width() * area.height() / cells.max(1) as Real).sqrt(),
    )?;
    let nx = (area.width() / side).round().max(1.0) as usize;
    let ny = (area.height() / side).round().max(1.0) as usize;
    let (wx, wy) = (area.width() / nx as Real, area.height() / ny as Real);
    let mut counts = vec![0.0; nx * ny];
    let bin = |p: Point2| -> Option<usize> {
        let fx = (p.x - area.min().x) / wx;
        let fy = (p.y - area.min().y) / wy;
        (fx >= 0.0 && fy >= 0.0 && (fx as usize) < nx && (fy as usize) < ny)
            .then(|| fy as usize * nx + fx as usize)
    };
    for &p in points {
        if let Some(k) = bin(p) {
            counts[k] += 1.0;
        }
    }
    let norm = 1.0 / (points.len().max(1) as Real * wx * wy);
    let mut values = Vec::with_capacity(spec.len());
    for j in 0..spec.height() {
        for i in 0..spec.width() {
            values.push(bin(spec.cell_center(i, j)).map_or(0.0, |k| counts[k] * norm));
        }
    }
    Ok((
        DensityGrid::from_values(*spec, values)?,
        nx * ny,
        wx.max(wy),
    ))
}

/// The weeds' true density averaged over each cell of `spec` (2 x 2 samples per cell).
pub fn weed_truth(sim: &Simulation, spec: &GridSpec) -> Result<DensityGrid> {
    let v = sim
        .world()
        .weeds()
        .true_density_grid(spec.extent(), spec.width(), spec.height(), 2);
    Ok(DensityGrid::from_values(*spec, v)?)
}

/// The true presence density of agents: a Gaussian KDE of bandwidth `h_m` over the sampled
/// positions (the time average of where the agents were), on `spec`.
///
/// Errors: a bandwidth that is not positive.
pub fn presence_truth(
    presence: &[(AgentKind, Point2)],
    h_m: Real,
    spec: &GridSpec,
) -> Result<DensityGrid> {
    let pts: Vec<Point2> = presence.iter().map(|&(_, p)| p).collect();
    Ok(GridKde::new(Bandwidth::isotropic(h_m)?).evaluate(&pts, spec)?)
}

/// The density of `grid` at `p` (the cell it falls in; 0 outside).
pub fn grid_value_at(grid: &DensityGrid, p: Point2) -> Real {
    grid.spec()
        .cell_of(p)
        .and_then(|(i, j)| grid.get(i, j))
        .unwrap_or(0.0)
}

/// Mean map density along the casual worker's route relative to the mean along the regular
/// workers' routes (Section 6.2: the casual path should be forgotten).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CasualContrast {
    /// Mean density over the casual route's samples, 1/m^2.
    pub casual_mean: Real,
    /// Mean density over the regular routes' samples, 1/m^2.
    pub regular_mean: Real,
    /// `casual_mean / regular_mean`.
    pub ratio: Real,
    /// Casual route samples used (those farther than `exclude_m` from every regular route).
    pub casual_samples: usize,
}

/// [`CasualContrast`] of `grid`: both kinds of route sampled every `step_m` along their
/// nominal polylines; casual samples within `exclude_m` of a regular route are left out (the
/// casual path crosses the corridors where the pruners walk).
///
/// Errors: no casual or no regular worker in the world, or no casual sample left.
pub fn casual_contrast(
    sim: &Simulation,
    grid: &DensityGrid,
    step_m: Real,
    exclude_m: Real,
) -> Result<CasualContrast> {
    positive("step_m", step_m)?;
    let sample = |kind: AgentKind| -> Vec<Point2> {
        sim.world()
            .agents()
            .iter()
            .filter(|a| a.kind() == kind)
            .flat_map(|a| {
                let r = a.route();
                let n = (r.length_m() / step_m).ceil() as usize;
                (0..=n).map(move |k| r.point_at_arc(k as Real * step_m))
            })
            .collect()
    };
    let regular = sample(AgentKind::Worker);
    let casual: Vec<Point2> = sample(AgentKind::CasualWorker)
        .into_iter()
        .filter(|c| regular.iter().all(|r| (r - c).norm() > exclude_m))
        .collect();
    if regular.is_empty() || casual.is_empty() {
        return Err(crate::SimError::InvalidParameter {
            name: "agents",
            value: casual.len() as Real,
            expected: "a casual worker away from the regular routes, and regular workers",
        });
    }
    let mean = |pts: &[Point2]| {
        pts.iter().map(|&p| grid_value_at(grid, p)).sum::<Real>() / pts.len() as Real
    };
    let (casual_mean, regular_mean) = (mean(&casual), mean(&regular));
    Ok(CasualContrast {
        casual_mean,
        regular_mean,
        ratio: if regular_mean > 0.0 {
            casual_mean / regular_mean
        } else {
            Real::INFINITY
        },
        casual_samples: casual.len(),
    })
}
