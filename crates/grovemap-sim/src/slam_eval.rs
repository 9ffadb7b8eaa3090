//! The SLAM block of Fig. 4 on the simulated grove, scored against the ground truth the
//! simulator knows: the absolute trajectory error of dead reckoning and of SLAM, the tree
//! position error of the nominal map and of SLAM's estimate, and how often laser hits are
//! classified as the wrong kind (an out-of-structure hit taken for a tree, or a tree hit stored
//! as an object) with and without SLAM.
//!
//! The robot side is [`grovemap::slam::GroveSlam`], started from the nominal grove and the
//! exact initial pose (Section 4), or with no prior map ([`PriorMap::None`]: trunks found on
//! the raw scans and mapped as new landmarks, scored by associating them with the true trees,
//! [`MappedTrees`]); the world has the true trees (nominal + Gaussian noise),
//! the scenario's weeds and agents, and drifting odometry. Every valid return is labelled by
//! ray casting the noiseless beam twice from the true pose, against the whole world and
//! against the trunks alone: it is a tree hit when both give the same range.
//!
//! ```
//! use grovemap_sim::slam_eval::{SlamEvalConfig, SlamEvaluation};
//! use grovemap_sim::Scenario;
//! let mut scenario = Scenario::paper_weeds();
//! scenario.duration_s = Some(5.0);
//! let mut eval = SlamEvaluation::new(&scenario, &SlamEvalConfig::default())?;
//! while eval.step()? {}
//! let r = eval.report();
//! assert_eq!(r.frames, 50);
//! assert!(r.slam.rms_m.is_finite() && r.dead_reckoning.rms_m.is_finite());
//! # Ok::<(), grovemap_sim::SimError>(())
//! ```

use grovemap::slam::{
    GridFit, GroveSlam, GroveSlamConfig, LandmarkEstimate, LandmarkOrigin, OdometryModel,
    SlamTotals, TreeDetector,
};
use grovemap::{
    ClassifiedScan, FittedGrid, Grove, NearestTree as _, ObjectClassifier, Point2, Pose2, Real,
    TreeId,
};

use crate::error::{Result, positive};
use crate::raycast::{Circle, CircleGrid};
use crate::scenario::Scenario;
use crate::sim::{SimFrame, Simulation};

/// A mapped landmark within this distance of a true trunk centre can be that tree's (the
/// grove's trees are at least 4 m apart and off their nominal places by 0.15 m per axis; a
/// landmark's error is the pose error plus the detection's, centimetres).
pub const MAPPED_TREE_RADIUS_M: Real = 0.5;

/// What the robot side starts from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PriorMap {
    /// The nominal (regular) grove: the paper's case.
    #[default]
    Grove,
    /// No map: [`GroveSlam::without_prior`].
    None,
}

/// Settings of a [`SlamEvaluation`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlamEvalConfig {
    /// The classification distance delta beyond the bark, metres (Section 4).
    pub delta_m: Real,
    /// The robot side's SLAM; `None` derives it from the scenario ([`SlamEvaluation::new`]).
    pub slam: Option<GroveSlamConfig>,
    /// The prior map, or none.
    pub prior: PriorMap,
    /// With [`PriorMap::None`] and `slam` derived from the scenario: whether to fit the
    /// orchard's grid to the mapped trees ([`GroveSlam::without_prior`]).
    pub grid: GridFit,
}

impl Default for SlamEvalConfig {
    /// Delta 0.5 m (Section 6.1), SLAM derived from the scenario.
    fn default() -> Self {
        Self {
            delta_m: 0.5,
            slam: None,
            prior: PriorMap::Grove,
            grid: GridFit::Off,
        }
    }
}

/// How a scan is classified, for the misclassification counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Classification {
    /// Without SLAM: the odometry pose against the nominal grove.
    DeadReckoning,
    /// The SLAM pose against the nominal grove (the pose corrected, the trees not).
    SlamPoseNominalTrees,
    /// With SLAM: the corrected pose against the corrected trees (what the store is fed).
    Slam,
    /// The true pose against the true trees: the floor that delta and range noise leave.
    Truth,
}

impl Classification {
    /// All of them, in report order.
    pub const ALL: [Classification; 4] = [
        Classification::DeadReckoning,
        Classification::SlamPoseNominalTrees,
        Classification::Slam,
        Classification::Truth,
    ];

    /// A short name for reports.
    pub fn name(self) -> &'static str {
        match self {
            Classification::DeadReckoning => "dead_reckoning",
            Classification::SlamPoseNominalTrees => "slam_pose_nominal_trees",
            Classification::Slam => "slam",
            Classification::Truth => "truth",
        }
    }
}

/// Hits by true kind and by the kind the classifier gave them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ClassCounts {
    /// Valid returns that truly hit something other than a trunk (weed, worker, obstacle).
    pub true_objects: u64,
    /// Of those, classified as tree hits (lost to the map).
    pub objects_as_trees: u64,
    /// Valid returns that truly hit a trunk.
    pub true_trees: u64,
    /// Of those, classified as out-of-structure (false objects in the map).
    pub trees_as_objects: u64,
}

impl ClassCounts {
    /// The share of true out-of-structure hits classified as trees, in [0, 1].
    pub fn objects_as_trees_share(&self) -> Real {
        self.objects_as_trees as Real / self.true_objects.max(1) as Real
    }

    /// The share of true tree hits classified as out-of-structure, in [0, 1].
    pub fn trees_as_objects_share(&self) -> Real {
        self.trees_as_objects as Real / self.true_trees.max(1) as Real
    }
}

/// An absolute trajectory error: position distances to the true trajectory at each scan (no
/// alignment: both start at the true pose).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Ate {
    /// Root mean square distance, metres.
    pub rms_m: Real,
    /// Largest distance, metres.
    pub max_m: Real,
    /// Distance at the last scan, metres.
    pub final_m: Real,
}

/// Tree position errors against the true trees.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TreeErrors {
    /// Trees compared.
    pub trees: usize,
    /// RMS distance of the nominal (regular) positions to the true ones, metres.
    pub nominal_rms_m: Real,
    /// Largest such distance, metres.
    pub nominal_max_m: Real,
    /// RMS distance of SLAM's estimates to the true positions, metres.
    pub slam_rms_m: Real,
    /// Largest such distance, metres.
    pub slam_max_m: Real,
}

/// Landmarks mapped from detections against the true trees: each mapped landmark is
/// associated with the nearest true tree within [`MAPPED_TREE_RADIUS_M`], one landmark per
/// tree (nearest pairs first).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MappedTrees {
    /// Trees of the true grove.
    pub true_trees: usize,
    /// Landmarks mapped from detections (confirmed, in the filter's state) and taken for
    /// trees ([`GroveSlam::is_tree_landmark`]).
    pub landmarks: usize,
    /// Landmarks mapped from detections but off the fitted grid, so not taken for trees (not
    /// in `landmarks` nor in the figures below).
    pub off_grid_landmarks: usize,
    /// True trees with an associated landmark.
    pub trees_mapped: usize,
    /// Mapped landmarks farther than the radius from every true tree: false landmarks (weed
    /// patches, workers that stood still, ghost trunks).
    pub false_landmarks: usize,
    /// Mapped landmarks near a true tree that another landmark took: duplicates.
    pub duplicates: usize,
    /// RMS distance of the associated landmarks to their true trees, metres.
    pub rms_m: Real,
    /// Largest such distance, metres.
    pub max_m: Real,
}

/// The figures of a [`SlamEvaluation`].
#[derive(Debug, Clone, PartialEq)]
pub struct SlamEvalReport {
    /// Scans processed.
    pub frames: u64,
    /// Simulated time, seconds.
    pub t_s: Real,
    /// Distance the robot travelled, metres.
    pub distance_m: Real,
    /// Dead reckoning (the odometry) against the true trajectory.
    pub dead_reckoning: Ate,
    /// SLAM against the true trajectory.
    pub slam: Ate,
    /// RMS heading error of dead reckoning and of SLAM, radians.
    pub heading_rms_rad: (Real, Real),
    /// Tree errors over every tree of the grove.
    pub trees_all: TreeErrors,
    /// Tree errors over the trees SLAM associated at least `min_hits` detections with.
    pub trees_observed: TreeErrors,
    /// The `min_hits` of `trees_observed`.
    pub min_hits: u32,
    /// The landmarks mapped from detections against the true trees (the no-prior case's tree
    /// figures; with a grove, the few landmarks the filter may add beyond it).
    pub mapped: MappedTrees,
    /// Misclassification counts per [`Classification::ALL`].
    pub classification: [ClassCounts; 4],
    /// Without a prior map, with [`GridFit`]: the grid fitted to the mapped trees.
    pub grid: Option<FittedGrid>,
    /// The SLAM run's totals.
    pub totals: SlamTotals,
}

/// A scenario run through [`GroveSlam`] with ground truth.
pub struct SlamEvaluation {
    sim: Simulation,
    slam: GroveSlam,
    nominal: Grove,
    truth: Grove,
    trunks: CircleGrid,
    classifier: ObjectClassifier,
    scan: ClassifiedScan,
    dynamic: Vec<Circle>,
    full: Vec<Real>,
    trunk_only: Vec<Real>,
    is_tree: Vec<Option<bool>>,
    counts: [ClassCounts; 4],
    true_path: Vec<Pose2>,
    odom_path: Vec<Pose2>,
    slam_path: Vec<Pose2>,
    distance_m: Real,
    last_frame: Option<SimFrame>,
}

impl SlamEvaluation {
    /// Builds the simulation of `scenario` and the robot side: [`GroveSlam`] on the nominal
    /// grove, started at the true initial pose. Without `config.slam` the filter gets the
    /// odometry noise of [`grovemap_sim::experiment`](crate::experiment)'s runs (3 % of the
    /// distance, 5 % of the rotation plus 0.01 rad/m), prior trees uncertain by the grove's
    /// noise (at least 0.1 m), a detector with 3 cm range and 0.01 rad bearing errors,
    /// detections up to 15 m, no new landmarks (the regular-grove case). With
    /// [`PriorMap::None`] the same settings go to [`GroveSlam::without_prior`], which maps
    /// new landmarks (the default raw-scan tests, [`grovemap::slam::ScanSegmenter`], but
    /// trunks of 2 beams accepted).
    ///
    /// Errors: an invalid scenario or setting.
    pub fn new(scenario: &Scenario, config: &SlamEvalConfig) -> Result<Self> {
        positive("delta_m", config.delta_m)?;
        let sim = Simulation::new(scenario)?;
        let grove = sim.world().grove();
        let nominal = Grove::Regular(grove.nominal().clone());
        let truth = Grove::Regular(grove.truth().clone());
        let trunk_r = grove.trunk_radius_m();
        let slam_config = match config.slam {
            Some(c) => c,
            None => {
                let mut c = GroveSlamConfig::ground_robot(trunk_r)?;
                c.model = OdometryModel::new(0.03, 0.002, 0.05, 0.01, 0.001)?;
                c.slam.sensor_m = sim.laser().geometry().mount().position().coords;
                c.slam.map_new_landmarks = false;
                c.slam.max_range_m = 15.0;
                c.prior_sd_m = scenario.grove.position_noise_sd_m.max(0.1);
                c.delta_m = config.delta_m;
                c.detector = TreeDetector::new(trunk_r, 0.03, 0.01)?;
                c
            }
        };
        let mut slam = match config.prior {
            PriorMap::Grove => GroveSlam::new(nominal.clone(), slam_config)?,
            PriorMap::None => {
                let mut c = slam_config;
                if config.slam.is_none() {
                    // The simulated laser's 1 degree beams put 3 beams on a 0.15 m trunk only
                    // within 8.6 m; with 2 (no residual test, width and occlusion only) trunks
                    // are detected to 17 m, and the map holds together (3 beams: SLAM drifts
                    // worse than dead reckoning between the sparse sightings).
                    c.segmenter = c.segmenter.with_min_beams(2);
                    c.grid = config.grid;
                }
                GroveSlam::without_prior(c)?
            }
        };
        let start = sim.true_pose();
        slam.start(start, sim.odom_pose(), sim.time_s())?;
        let trunks = CircleGrid::new(grove.trunk_circles().collect(), 1.0)?;
        Ok(Self {
            classifier: ObjectClassifier::new(config.delta_m)?,
            slam,
            nominal,
            truth,
            trunks,
            scan: ClassifiedScan::default(),
            dynamic: Vec::new(),
            full: Vec::new(),
            trunk_only: Vec::new(),
            is_tree: Vec::new(),
            counts: [ClassCounts::default(); 4],
            true_path: vec![start],
            odom_path: vec![sim.odom_pose()],
            slam_path: vec![start],
            distance_m: 0.0,
            last_frame: None,
            sim,
        })
    }

    /// Processes the next scan; `false` once the run is over (nothing was done).
    ///
    /// Errors: a SLAM or classification failure.
    pub fn step(&mut self) -> Result<bool> {
        if self.sim.finished() {
            return Ok(false);
        }
        let frame = self.sim.next_frame();
        let laser = self.sim.laser();
        let geometry = laser.geometry();
        // Ground truth per beam: Some(true) on a trunk, Some(false) on anything else.
        self.sim
            .world()
            .agent_circles_into(frame.t_s, &mut self.dynamic);
        laser.cast_true_into(
            frame.true_pose,
            self.sim.world().static_grid(),
            &self.dynamic,
            &mut self.full,
        );
        laser.cast_true_into(frame.true_pose, &self.trunks, &[], &mut self.trunk_only);
        let max = laser.config().range_max_m;
        self.is_tree.clear();
        self.is_tree.extend(
            self.full
                .iter()
                .zip(&self.trunk_only)
                .map(|(&f, &t)| (f < max).then_some((f - t).abs() <= 1e-9)),
        );

        let out = self
            .slam
            .process(geometry, &frame.ranges_m, frame.t_s, frame.odom_pose)?;
        for c in Classification::ALL {
            let k = c as usize;
            let counts = &mut self.counts[k];
            match c {
                Classification::Slam => {
                    tally(counts, &self.is_tree, self.slam.corrected_scan());
                }
                _ => {
                    let (pose, grove) = match c {
                        Classification::DeadReckoning => (frame.odom_pose, &self.nominal),
                        Classification::SlamPoseNominalTrees => (out.pose, &self.nominal),
                        _ => (frame.true_pose, &self.truth),
                    };
                    self.classifier.classify_into(
                        geometry,
                        &frame.ranges_m,
                        frame.t_s,
                        pose,
                        grove,
                        &mut self.scan,
                    )?;
                    tally(counts, &self.is_tree, &self.scan);
                }
            }
        }
        if let Some(last) = self.true_path.last() {
            self.distance_m += (frame.true_pose.position() - last.position()).norm();
        }
        self.true_path.push(frame.true_pose);
        self.odom_path.push(frame.odom_pose);
        self.slam_path.push(out.pose);
        self.last_frame = Some(frame);
        Ok(true)
    }

    /// The last frame [`SlamEvaluation::step`] processed (to write the run as a log).
    pub fn last_frame(&self) -> Option<&SimFrame> {
        self.last_frame.as_ref()
    }

    /// Every landmark mapped from detections and taken for a tree
    /// ([`GroveSlam::is_tree_landmark`]) with the true tree it is associated with and the
    /// distance (see [`MappedTrees`]), in landmark order.
    pub fn mapped_association(&self) -> Vec<(LandmarkEstimate, Option<(TreeId, Real)>)> {
        let landmarks: Vec<LandmarkEstimate> = self
            .slam
            .landmarks()
            .into_iter()
            .filter(|l| {
                matches!(l.origin, LandmarkOrigin::Mapped { .. })
                    && self.slam.is_tree_landmark(l.id)
            })
            .collect();
        let mut pairs: Vec<(Real, usize, TreeId)> = Vec::new();
        for (k, l) in landmarks.iter().enumerate() {
            // The nearest true tree, if within the radius (trees are 4 m apart: no other is).
            if let Some(t) = self
                .truth
                .nearest_tree_within(l.position, MAPPED_TREE_RADIUS_M)
            {
                pairs.push((t.distance_m, k, t.id));
            }
        }
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let mut taken = std::collections::BTreeSet::new();
        let mut assoc: Vec<Option<(TreeId, Real)>> = vec![None; landmarks.len()];
        for (d, k, id) in pairs {
            if taken.insert(id) {
                assoc[k] = Some((id, d));
            }
        }
        landmarks.into_iter().zip(assoc).collect()
    }

    /// The simulation.
    pub fn simulation(&self) -> &Simulation {
        &self.sim
    }

    /// The SLAM run (filter, landmarks, totals).
    pub fn slam(&self) -> &GroveSlam {
        &self.slam
    }

    /// The true trajectory, one pose per scan (the start first).
    pub fn true_path(&self) -> &[Pose2] {
        &self.true_path
    }

    /// The dead-reckoning (odometry) trajectory.
    pub fn odometry_path(&self) -> &[Pose2] {
        &self.odom_path
    }

    /// The SLAM trajectory.
    pub fn slam_path(&self) -> &[Pose2] {
        &self.slam_path
    }

    /// The figures so far; `trees_observed` counts trees with at least 10 associated
    /// detections.
    pub fn report(&self) -> SlamEvalReport {
        let ate = |est: &[Pose2]| {
            let d: Vec<Real> = est
                .iter()
                .zip(&self.true_path)
                .map(|(a, b)| (a.position() - b.position()).norm())
                .collect();
            Ate {
                rms_m: rms(&d),
                max_m: d.iter().copied().fold(0.0, Real::max),
                final_m: d.last().copied().unwrap_or(0.0),
            }
        };
        let heading = |est: &[Pose2]| {
            let d: Vec<Real> = est
                .iter()
                .zip(&self.true_path)
                .map(|(a, b)| grovemap::wrap_angle(a.theta_rad - b.theta_rad))
                .collect();
            rms(&d)
        };
        let min_hits = 10;
        let landmarks = self.slam.landmarks();
        let trees = |min: u32| {
            let mut nominal = Vec::new();
            let mut slam = Vec::new();
            for l in &landmarks {
                let grovemap::slam::LandmarkOrigin::Prior(TreeId(id)) = l.origin else {
                    continue;
                };
                if l.hits < min {
                    continue;
                }
                let (Some(t), Some(n)) = (
                    self.truth.tree_position(TreeId(id)),
                    self.nominal.tree_position(TreeId(id)),
                ) else {
                    continue;
                };
                nominal.push((n - t).norm());
                slam.push((l.position - t).norm());
            }
            TreeErrors {
                trees: nominal.len(),
                nominal_rms_m: rms(&nominal),
                nominal_max_m: nominal.iter().copied().fold(0.0, Real::max),
                slam_rms_m: rms(&slam),
                slam_max_m: slam.iter().copied().fold(0.0, Real::max),
            }
        };
        let assoc = self.mapped_association();
        let errors: Vec<Real> = assoc.iter().filter_map(|(_, a)| a.map(|x| x.1)).collect();
        let near_any = |p: Point2| {
            self.truth
                .nearest_tree_within(p, MAPPED_TREE_RADIUS_M)
                .is_some()
        };
        let off_grid_landmarks = landmarks
            .iter()
            .filter(|l| {
                matches!(l.origin, LandmarkOrigin::Mapped { .. })
                    && !self.slam.is_tree_landmark(l.id)
            })
            .count();
        let mapped = MappedTrees {
            true_trees: self.truth.tree_count(),
            landmarks: assoc.len(),
            off_grid_landmarks,
            trees_mapped: errors.len(),
            false_landmarks: assoc
                .iter()
                .filter(|(l, a)| a.is_none() && !near_any(l.position))
                .count(),
            duplicates: assoc
                .iter()
                .filter(|(l, a)| a.is_none() && near_any(l.position))
                .count(),
            rms_m: rms(&errors),
            max_m: errors.iter().copied().fold(0.0, Real::max),
        };
        SlamEvalReport {
            mapped,
            frames: self.slam.totals().scans,
            t_s: self.sim.time_s(),
            distance_m: self.distance_m,
            dead_reckoning: ate(&self.odom_path),
            slam: ate(&self.slam_path),
            heading_rms_rad: (heading(&self.odom_path), heading(&self.slam_path)),
            trees_all: trees(0),
            trees_observed: trees(min_hits),
            min_hits,
            classification: self.counts,
            grid: self.slam.fitted_grid().cloned(),
            totals: *self.slam.totals(),
        }
    }

    /// The true trunk centres, by tree id.
    pub fn true_trees(&self) -> Vec<Point2> {
        self.truth.positions()
    }

    /// The nominal trunk centres, by tree id.
    pub fn nominal_trees(&self) -> Vec<Point2> {
        self.nominal.positions()
    }
}

fn rms(d: &[Real]) -> Real {
    if d.is_empty() {
        return 0.0;
    }
    (d.iter().map(|v| v * v).sum::<Real>() / d.len() as Real).sqrt()
}

/// Adds a classified scan's hits to `counts` by their true kind.
fn tally(counts: &mut ClassCounts, is_tree: &[Option<bool>], scan: &ClassifiedScan) {
    for t in scan.trees() {
        match is_tree.get(t.beam as usize).copied().flatten() {
            Some(true) => counts.true_trees += 1,
            Some(false) => {
                counts.true_objects += 1;
                counts.objects_as_trees += 1;
            }
            None => {}
        }
    }
    for &b in scan.object_beams() {
        match is_tree.get(b as usize).copied().flatten() {
            Some(true) => {
                counts.true_trees += 1;
                counts.trees_as_objects += 1;
            }
            Some(false) => counts.true_objects += 1,
            None => {}
        }
    }
}
