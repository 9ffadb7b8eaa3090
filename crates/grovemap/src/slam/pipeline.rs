//! The Fig. 4 loop on a stream of scans with odometry poses: predict, classify, detect trunks,
//! update, classify again with the corrected pose; with a prior grove or without one.

use nalgebra::{Matrix2, Matrix3};

use super::detect::{TreeDetection, TreeDetector};
use super::ekf::{EkfSlam, LandmarkEstimate, LandmarkOrigin, SlamConfig, UpdateReport};
use super::odometry::{OdometryModel, OdometryTwist};
use super::segment::{RawDetections, ScanSegmenter, SegmentCounts};
use crate::error::{Result, positive};
use crate::grove::{
    FittedGrid, GridFitConfig, Grove, NearestTree as _, NoGrid, TreeDistance, TreeId, TreeList,
    fit_grid,
};
use crate::math::{Point2, Pose2, Real};
use crate::scan::{ClassifiedScan, ObjectClassifier, ScanGeometry};
use crate::store::Observation;

/// Whether [`GroveSlam::without_prior`] fits the orchard's regular grid to the mapped trees
/// and from then on takes only what stands near a grid place for a tree (see there).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum GridFit {
    /// No grid: every trunk-shaped object is a tree (a park).
    #[default]
    Off,
    /// Fit heading, spacings and origin ([`fit_grid`]).
    Auto,
    /// Fit heading and origin with these spacings.
    Spacing {
        /// Between rows, metres.
        row_m: Real,
        /// Between trees along a row, metres.
        tree_m: Real,
    },
}

/// Confirmed landmarks needed before [`GroveSlam::without_prior`] first tries to fit the grid
/// (a 3 x 4 block of trees: enough pairs along both axes for the spacings' medians).
pub const GRID_FIT_MIN_LANDMARKS: usize = 12;

/// Settings of a [`GroveSlam`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroveSlamConfig {
    /// The filter's settings; `sensor_m` is the scanner's position in the frame whose
    /// odometry poses are given (zero when the poses are the sensor's own, as in the logs
    /// `grovemap-io` reads).
    pub slam: SlamConfig,
    /// The odometry noise.
    pub model: OdometryModel,
    /// Standard deviation of each prior tree's position per axis, metres (for a regular
    /// grove at least half its correction bound, see [`EkfSlam::with_regular_grove`]).
    pub prior_sd_m: Real,
    /// The classification distance delta beyond the bark, metres (Section 4).
    pub delta_m: Real,
    /// The trunk detector (its radius, measurement noise and, with a prior grove, grouping).
    pub detector: TreeDetector,
    /// The raw-scan trunk tests used without a prior grove ([`GroveSlam::without_prior`]).
    pub segmenter: ScanSegmenter,
    /// Shortest prediction step, seconds: two scans with the same stamp still move the robot
    /// by their odometry increment, spread over this time.
    pub min_dt_s: Real,
    /// Without a prior grove: whether to fit the orchard's grid to the mapped trees
    /// ([`GroveSlam::without_prior`]); ignored with a grove.
    pub grid: GridFit,
}

impl GroveSlamConfig {
    /// Defaults for a ground robot in a grove with trunks of `trunk_radius_m`: odometry noise
    /// of 5 % of the distance and of the rotation plus 0.01 rad per metre, prior trees
    /// uncertain by 0.15 m, delta 0.3 m, a detector with 3 cm range and 1 degree bearing
    /// errors, the filter's defaults ([`SlamConfig::default`]) with detections up to 20 m.
    ///
    /// Errors: [`crate::Error::InvalidParameter`] for a trunk radius that is not positive.
    pub fn ground_robot(trunk_radius_m: Real) -> Result<Self> {
        Ok(Self {
            slam: SlamConfig {
                max_range_m: 20.0,
                ..SlamConfig::default()
            },
            model: OdometryModel::new(0.05, 0.002, 0.05, 0.01, 0.002)?,
            prior_sd_m: 0.15,
            delta_m: 0.3,
            detector: TreeDetector::new(trunk_radius_m, 0.03, 1f64.to_radians())?,
            segmenter: ScanSegmenter::default(),
            min_dt_s: 1e-3,
            grid: GridFit::Off,
        })
    }
}

/// Running totals of a [`GroveSlam`] run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SlamTotals {
    /// Scans processed.
    pub scans: u64,
    /// Trunks the detector found.
    pub detections: u64,
    /// Detections associated with a landmark and used in an update.
    pub matched: u64,
    /// Detections inside the new-landmark gate of a landmark but outside its association
    /// gate, or whose landmark another detection took: dropped ([`UpdateReport::ambiguous`]).
    pub ambiguous: u64,
    /// Detections outside every landmark's gate that could not become landmarks.
    pub unmatched: u64,
    /// Detections outside every landmark's gate that went to tentative landmarks.
    pub tentative: u64,
    /// Landmarks added to the state (confirmed tentative ones).
    pub new_landmarks: u64,
    /// Detections ignored (beyond the range limit or the per-scan limit, or invalid).
    pub ignored: u64,
    /// Without a prior grove: the raw-scan segments and why they were or were not trunks
    /// (all zero with a grove).
    pub segments: SegmentCounts,
    /// Without a prior grove, with [`GridFit`]: grid fits tried, and how many held.
    pub grid_fits: (u64, u64),
}

impl SlamTotals {
    /// Detections the association gate turned away: `ambiguous + unmatched + tentative`.
    pub fn rejected_by_gate(&self) -> u64 {
        self.ambiguous + self.unmatched + self.tentative
    }

    fn add(&mut self, r: &UpdateReport, detections: usize) {
        self.scans += 1;
        self.detections += detections as u64;
        self.matched += r.matched as u64;
        self.ambiguous += r.ambiguous as u64;
        self.unmatched += r.unmatched as u64;
        self.tentative += r.tentative as u64;
        self.new_landmarks += r.new_landmarks as u64;
        self.ignored += r.ignored as u64;
    }
}

/// What [`GroveSlam::process`] did with one scan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanOutcome {
    /// The corrected pose: the one the scan's out-of-structure points are placed with.
    pub pose: Pose2,
    /// The odometry pose given with the scan (dead reckoning, in the grove's frame because
    /// the filter starts at the first odometry pose).
    pub odometry_pose: Pose2,
    /// Trunks detected in the scan.
    pub detections: usize,
    /// The filter's report of the update.
    pub report: UpdateReport,
}

/// The SLAM and object-classification blocks of the paper's Fig. 4 for a stream of scans
/// that come with odometry poses (a robot log, a simulation): landmark EKF-SLAM started from
/// the grove ([`EkfSlam`] with an [`OdometryModel`]), trunks found by a [`TreeDetector`] among
/// the hits classified with the predicted pose, and the scan classified again with the
/// corrected pose and the corrected trees, so that "the store never sees raw-odometry points".
/// Without a prior map ([`GroveSlam::without_prior`]) the trunks come from the raw scan and
/// become landmarks; see there for the classification.
///
/// The filter starts at the first scan's odometry pose with zero covariance (the paper's
/// "exact initial pose"), unless [`GroveSlam::start`] gave another: the grove must be in the
/// frame the odometry starts in. Between scans it predicts with the odometry increment
/// `o_{k-1}^-1 o_k` ([`OdometryTwist::from_increment`]).
///
/// The corrected trees: after each update every prior tree takes its landmark's estimate
/// (for a regular grove as its correction, `O(1)` per tree; a tree list is rebuilt, `O(n)`);
/// landmarks mapped from detections are not added to the grove the scan is classified
/// against (they are in [`GroveSlam::landmarks`]).
///
/// Cost per scan: two classifications (`O(beams)`), the detector (`O(tree hits)`), the
/// filter's update (see [`EkfSlam`]) and the grove refresh (`O(n)`).
///
/// ```
/// use grovemap::{Grove, GroveLayout, Pose2, RegularGrove, ScanGeometry};
/// use grovemap::slam::{GroveSlam, GroveSlamConfig};
/// let grove = Grove::Regular(RegularGrove::new(GroveLayout { trunk_radius_m: 0.15, ..GroveLayout::paper(2, 5) })?);
/// let mut slam = GroveSlam::new(grove, GroveSlamConfig::ground_robot(0.15)?)?;
/// // One beam straight ahead of a robot at (4, 3) facing +y: the tree at (4, 6) is 3 m away,
/// // its bark at 2.85 m.
/// let geometry = ScanGeometry::ros_uniform(0.0, 0.01, 1, 0.1, 30.0, Pose2::identity())?;
/// let out = slam.process(&geometry, &[2.85f32], 0.0, Pose2::new(4.0, 3.0, std::f64::consts::FRAC_PI_2))?;
/// assert_eq!(out.detections, 1);
/// assert_eq!(out.report.matched, 1);
/// assert!(slam.objects().is_empty()); // the hit is on a tree
/// # Ok::<(), grovemap::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct GroveSlam {
    config: GroveSlamConfig,
    classifier: ObjectClassifier,
    structure: Structure,
    slam: EkfSlam<OdometryModel>,
    started: bool,
    last: Option<(Real, Pose2)>,
    predicted: ClassifiedScan,
    corrected: ClassifiedScan,
    detections: Vec<TreeDetection>,
    totals: SlamTotals,
}

/// The tree id of a tree hit that belongs to a trunk detected in the scan but to no mapped
/// landmark (yet): [`GroveSlam::without_prior`]'s classification.
pub const UNMAPPED_TREE: TreeId = TreeId(u32::MAX);

/// Where a [`GroveSlam`]'s trees come from: the two modes.
#[derive(Debug, Clone)]
enum Structure {
    /// A prior grove (the paper's case): hits within delta of its trees, at their current
    /// estimates, are tree hits, and trunks are detected among them.
    Prior {
        nominal: Grove,
        estimated: Grove,
        /// The estimated positions of a tree list, by tree id (rebuilt into `estimated`).
        positions: Vec<Point2>,
    },
    /// No prior map: trunks detected on the raw scan, landmarks mapped from them; the
    /// confirmed landmarks taken for trees indexed for the classification (`tree_ids` maps
    /// the list's index to the landmark id).
    Mapped {
        trees: TreeList,
        positions: Vec<Point2>,
        tree_ids: Vec<TreeId>,
        raw: RawDetections,
        /// Scratch: the scan's detected trunk centres in the world.
        centres: Vec<Point2>,
        grid: GridState,
    },
}

/// The fitted grid of a run without a prior map, and which landmarks are trees.
#[derive(Debug, Clone, Default)]
struct GridState {
    /// The last fit that held.
    fitted: Option<FittedGrid>,
    /// Why the last fit failed, if it did.
    last_failure: Option<NoGrid>,
    /// Per landmark id: whether it is taken for a tree (all, until a grid holds; then those
    /// near a grid place at their estimate after the last update that changed them).
    is_tree: Vec<bool>,
    /// Confirmed landmarks at the last fit tried.
    landmarks_at_fit: usize,
}

impl Structure {
    fn prior(grove: Grove) -> Self {
        Structure::Prior {
            positions: grove.positions(),
            estimated: grove.clone(),
            nominal: grove,
        }
    }

    fn mapped(trunk_radius_m: Real) -> Result<Self> {
        Ok(Structure::Mapped {
            trees: TreeList::new(Vec::new(), trunk_radius_m)?,
            positions: Vec::new(),
            tree_ids: Vec::new(),
            raw: RawDetections::default(),
            centres: Vec::new(),
            grid: GridState::default(),
        })
    }
}

impl GroveSlam {
    /// A run against `grove` (the prior map: the regular plantation or a list of trees).
    ///
    /// Errors: [`crate::Error::InvalidParameter`] for a delta, prior standard deviation or
    /// step that is not positive, or invalid filter settings.
    pub fn new(grove: Grove, config: GroveSlamConfig) -> Result<Self> {
        Self::with_structure(Structure::prior(grove), config)
    }

    /// A run with no prior map (issue 4: parks and orchards whose map nobody gave us): trunks
    /// of `config.detector`'s radius are found on each raw scan by `config.segmenter`
    /// ([`ScanSegmenter`]), and the filter maps them as new landmarks (tentative, then
    /// confirmed after `config.slam.confirm_hits` gated sightings; `map_new_landmarks` is
    /// forced on). The map's frame is the first pose's.
    ///
    /// **Classification** with the corrected pose: a valid return is a tree hit if it is within
    /// `delta` of the bark of a confirmed landmark (tree id = its [`super::LandmarkId`], found
    /// in a [`TreeList`] index of the landmarks, `O(1)` expected per point, rebuilt in `O(n)`
    /// after an update that changed them) or if its beam belongs to a trunk detected in this
    /// scan ([`UNMAPPED_TREE`] when no landmark is near; distance to the detected centre). So
    /// the hits of *tentative* trunks are tree hits too and never reach the store: a new
    /// tree's first sightings do not leave false objects around it, at the price that an
    /// object of trunk shape (a post, a person standing still with legs together) is withheld
    /// from the store while it passes the trunk tests. Everything else is an out-of-structure
    /// observation placed with the corrected pose. [`GroveSlam::predicted_scan`] stays empty:
    /// the detector reads the raw scan, not a classification.
    ///
    /// **The orchard's grid** (`config.grid` not [`GridFit::Off`]): a weed patch or post of
    /// trunk size passes the trunk tests, so without more the map fills with false trees and
    /// their hits are withheld from the store. In an orchard the trees stand on a regular grid
    /// (Section 4), and it can be estimated from the mapped trees ([`fit_grid`], with the
    /// trees' irregularity `config.prior_sd_m` per axis and each landmark's own variance, the
    /// largest eigenvalue of its marginal covariance, in the inlier threshold):
    ///
    /// - *When*: first once [`GRID_FIT_MIN_LANDMARKS`] landmarks are confirmed, then again
    ///   whenever their number has grown by a quarter since the last fit tried (at least 4):
    ///   `O(log n)` fits in a run, each `O(n^2)` in the `n` landmarks (at most
    ///   `config.slam.max_landmarks`), so a scan's cost stays bounded and the whole run's grid
    ///   work is `O(n^2)`. Until a fit holds the run behaves as with [`GridFit::Off`].
    /// - *Once a grid holds*: (a) the landmarks off the grid (beyond their inlier threshold,
    ///   [`crate::FittedGrid::inlier_threshold_m`], at their current estimate: tested again
    ///   whenever the tree list is rebuilt, `O(1)` each) are not trees: they leave the tree
    ///   list the scans are classified against ([`GroveSlam::is_tree_landmark`]); (b) a
    ///   trunk-shaped detection is kept only if it is within the association gate of a tree
    ///   landmark (a mapped tree is re-observed wherever the pose has drifted to) or its
    ///   centre, placed with the predicted pose, is within the inlier threshold of a grid
    ///   place (variance: the pose's and the measurement's, propagated through the inverse
    ///   measurement model; the tree landmark tried is the one nearest the centre, within
    ///   half a spacing, found in the tree list: `O(1)` per detection); the others are
    ///   counted as
    ///   [`SegmentCounts::off_grid`] and neither update the filter nor start landmarks, so the
    ///   off-grid landmarks are no longer updated either; (c) so only the hits near a tree
    ///   landmark on the grid, or on a trunk detected near a grid place, are tree hits: a
    ///   trunk-shaped object off the grid goes to the store.
    ///
    /// Errors: as [`GroveSlam::new`].
    pub fn without_prior(mut config: GroveSlamConfig) -> Result<Self> {
        config.slam.map_new_landmarks = true;
        let structure = Structure::mapped(config.detector.trunk_radius_m())?;
        Self::with_structure(structure, config)
    }

    fn with_structure(structure: Structure, config: GroveSlamConfig) -> Result<Self> {
        positive("prior_sd_m", config.prior_sd_m)?;
        positive("min_dt_s", config.min_dt_s)?;
        let slam = Self::filter_at(&config, &structure, Pose2::identity())?;
        Ok(Self {
            slam,
            started: false,
            classifier: ObjectClassifier::new(config.delta_m)?,
            config,
            structure,
            last: None,
            predicted: ClassifiedScan::default(),
            corrected: ClassifiedScan::default(),
            detections: Vec::new(),
            totals: SlamTotals::default(),
        })
    }

    /// Whether the run has a prior grove ([`GroveSlam::new`]) or maps its trees
    /// ([`GroveSlam::without_prior`]).
    pub fn has_prior(&self) -> bool {
        matches!(self.structure, Structure::Prior { .. })
    }

    /// Starts the filter at `pose` (world frame) when the odometry reads `odometry_pose` at
    /// `stamp_s`: for a robot whose odometry frame is not the grove's. Replaces any earlier
    /// start (the filter restarts from the prior map, or with no landmarks).
    ///
    /// Errors: a non-finite pose.
    pub fn start(&mut self, pose: Pose2, odometry_pose: Pose2, stamp_s: Real) -> Result<()> {
        self.structure = match &self.structure {
            Structure::Prior { nominal, .. } => Structure::prior(nominal.clone()),
            Structure::Mapped { .. } => Structure::mapped(self.config.detector.trunk_radius_m())?,
        };
        self.slam = Self::filter_at(&self.config, &self.structure, pose)?;
        self.started = true;
        self.last = Some((stamp_s, odometry_pose));
        Ok(())
    }

    /// The filter at `pose`, exactly known, with the grove's trees as prior landmarks (none
    /// without a grove).
    fn filter_at(
        config: &GroveSlamConfig,
        structure: &Structure,
        pose: Pose2,
    ) -> Result<EkfSlam<OdometryModel>> {
        let slam = EkfSlam::new(config.model, config.slam, pose, Matrix3::zeros())?;
        let sd = config.prior_sd_m;
        match structure {
            Structure::Prior {
                nominal: Grove::Regular(g),
                ..
            } => slam.with_regular_grove(g, sd),
            Structure::Prior {
                nominal: Grove::List(l),
                ..
            } => slam.with_prior_trees(
                l.positions()
                    .iter()
                    .enumerate()
                    .map(|(i, &p)| (TreeId(i as u32), p)),
                sd,
            ),
            Structure::Mapped { .. } => Ok(slam),
        }
    }

    /// Processes one scan: `ranges_m` taken with `geometry` at `stamp_s`, when the odometry
    /// read `odometry_pose`. Afterwards [`GroveSlam::objects`] holds its out-of-structure
    /// points placed with the corrected pose.
    ///
    /// Errors: a scan the geometry does not describe (no ranges, a wrong beam count), a
    /// non-finite stamp or odometry pose, checked before anything changes (the filter and the
    /// last odometry are as they were); [`EkfSlam::predict`] and [`EkfSlam::update`]
    /// ([`crate::Error::FilterDiverged`]).
    pub fn process<R>(
        &mut self,
        geometry: &ScanGeometry,
        ranges_m: &[R],
        stamp_s: Real,
        odometry_pose: Pose2,
    ) -> Result<ScanOutcome>
    where
        R: crate::scan::Reading,
    {
        crate::error::finite("scan stamp", stamp_s)?;
        geometry.frame(ranges_m.len(), odometry_pose)?;
        if !self.started {
            self.start(odometry_pose, odometry_pose, stamp_s)?;
        }
        let slam = &mut self.slam;
        if let Some((t0, o0)) = self.last {
            let dt = (stamp_s - t0).max(self.config.min_dt_s);
            let moved = o0 != odometry_pose;
            if moved || stamp_s > t0 {
                slam.predict(&OdometryTwist::from_increment(o0, odometry_pose, dt), dt)?;
            }
        }
        self.last = Some((stamp_s, odometry_pose));
        let report = match &mut self.structure {
            Structure::Prior {
                estimated,
                positions,
                ..
            } => {
                self.classifier.classify_into(
                    geometry,
                    ranges_m,
                    stamp_s,
                    slam.pose(),
                    &*estimated,
                    &mut self.predicted,
                )?;
                self.detections.clear();
                self.config.detector.detect_into(
                    geometry,
                    self.predicted.trees(),
                    &mut self.detections,
                );
                let report = slam.update(&self.detections)?;
                if report.matched > 0 {
                    refresh_prior_trees(slam, estimated, positions)?;
                }
                self.classifier.classify_into(
                    geometry,
                    ranges_m,
                    stamp_s,
                    report.pose,
                    &*estimated,
                    &mut self.corrected,
                )?;
                report
            }
            Structure::Mapped {
                trees,
                positions,
                tree_ids,
                raw,
                centres,
                grid,
            } => {
                self.predicted.clear();
                self.config.segmenter.detect_into(
                    &self.config.detector,
                    geometry,
                    ranges_m,
                    raw,
                )?;
                if let Some(g) = &grid.fitted {
                    let pose = slam.pose();
                    let prr = slam.pose_covariance();
                    let sensor_m = self.config.slam.sensor_m;
                    let gate = self.config.slam.gate_chi2;
                    // Trees are a spacing apart: the tree landmark nearest a detection within
                    // half the smaller spacing is the only one it can be associated with.
                    let near_m = 0.5 * g.row_spacing_m.min(g.tree_spacing_m);
                    let s = &*slam;
                    raw.retain_on_grid(|d| {
                        let (m, g_pose, g_z) = super::measure::invert(pose, sensor_m, &d.z);
                        // A tree already mapped is re-observed wherever the pose has drifted
                        // to; only the others must be near a grid place.
                        if let Some(hit) = trees.nearest_tree_within(m, near_m)
                            && let Some(&TreeId(id)) = tree_ids.get(hit.id.0 as usize)
                            && s.landmark_mahalanobis_sq(super::LandmarkId(id), d)
                                .is_some_and(|d2| d2 < gate)
                        {
                            return true;
                        }
                        let c = g_pose * prr * g_pose.transpose() + g_z * d.cov * g_z.transpose();
                        g.is_inlier(m, largest_eigenvalue(&c))
                    });
                }
                self.detections.clear();
                self.detections.extend_from_slice(raw.detections());
                self.totals.segments.add(raw.counts());
                let report = slam.update(&self.detections)?;
                if report.new_landmarks > 0 {
                    grid.refit_if_due(slam, &self.config, &mut self.totals);
                }
                if report.matched > 0 || report.new_landmarks > 0 {
                    positions.clear();
                    tree_ids.clear();
                    grid.is_tree.clear();
                    for l in slam.landmarks() {
                        let tree = grid
                            .fitted
                            .as_ref()
                            .is_none_or(|g| g.is_inlier(l.position, largest_eigenvalue(&l.cov)));
                        grid.is_tree.push(tree);
                        if tree {
                            positions.push(l.position);
                            tree_ids.push(TreeId(l.id.0));
                        }
                    }
                    *trees = TreeList::new(positions.clone(), trees.trunk_radius_m())?;
                }
                classify_mapped(
                    &self.classifier,
                    geometry,
                    ranges_m,
                    stamp_s,
                    report.pose,
                    (trees, tree_ids),
                    raw,
                    centres,
                    &mut self.corrected,
                )?;
                report
            }
        };
        self.totals.add(&report, self.detections.len());
        Ok(ScanOutcome {
            pose: report.pose,
            odometry_pose,
            detections: self.detections.len(),
            report,
        })
    }

    /// The current corrected pose, or `None` before the first scan.
    pub fn pose(&self) -> Option<Pose2> {
        self.started.then(|| self.slam.pose())
    }

    /// The filter (before the first scan: at the identity pose with the prior trees).
    pub fn filter(&self) -> &EkfSlam<OdometryModel> {
        &self.slam
    }

    /// Every landmark's estimate (prior trees first, in their id order, then mapped ones).
    pub fn landmarks(&self) -> Vec<LandmarkEstimate> {
        self.slam.landmarks().collect()
    }

    /// The grove given at construction (the prior map), or `None` without one.
    pub fn nominal_grove(&self) -> Option<&Grove> {
        match &self.structure {
            Structure::Prior { nominal, .. } => Some(nominal),
            Structure::Mapped { .. } => None,
        }
    }

    /// The grove with the prior trees at their current estimates, or `None` without a prior.
    pub fn estimated_grove(&self) -> Option<&Grove> {
        match &self.structure {
            Structure::Prior { estimated, .. } => Some(estimated),
            Structure::Mapped { .. } => None,
        }
    }

    /// Without a prior grove: the confirmed landmarks taken for trees
    /// ([`GroveSlam::is_tree_landmark`]) as the tree list the scans are classified against
    /// (the list's ids are indices into it; the classified scans carry landmark ids);
    /// `None` with a grove.
    pub fn mapped_trees(&self) -> Option<&TreeList> {
        match &self.structure {
            Structure::Mapped { trees, .. } => Some(trees),
            Structure::Prior { .. } => None,
        }
    }

    /// Without a prior grove, with [`GridFit`]: the grid fitted to the mapped trees, once a fit
    /// held (the latest such); `None` before, with [`GridFit::Off`] or with a grove.
    pub fn fitted_grid(&self) -> Option<&FittedGrid> {
        match &self.structure {
            Structure::Mapped { grid, .. } => grid.fitted.as_ref(),
            Structure::Prior { .. } => None,
        }
    }

    /// Without a prior grove: why the last grid fit tried did not hold (`None` if it held or
    /// none was tried).
    pub fn grid_failure(&self) -> Option<NoGrid> {
        match &self.structure {
            Structure::Mapped { grid, .. } => grid.last_failure,
            Structure::Prior { .. } => None,
        }
    }

    /// Whether a landmark is taken for a tree: with a grove or without a fitted grid every
    /// landmark is; once a grid holds only those near a grid place
    /// ([`GroveSlam::without_prior`]). `false` for an id the filter does not have.
    pub fn is_tree_landmark(&self, id: super::LandmarkId) -> bool {
        if (id.0 as usize) >= self.slam.landmark_count() {
            return false;
        }
        match &self.structure {
            Structure::Mapped { grid, .. } => {
                grid.is_tree.get(id.0 as usize).copied().unwrap_or(true)
            }
            Structure::Prior { .. } => true,
        }
    }

    /// Without a prior grove: the last scan's raw-scan trunks, their beams and the segment
    /// tally; `None` with a grove.
    pub fn raw_detections(&self) -> Option<&RawDetections> {
        match &self.structure {
            Structure::Mapped { raw, .. } => Some(raw),
            Structure::Prior { .. } => None,
        }
    }

    /// The last scan classified with the predicted pose (what the detector saw; empty without
    /// a prior grove, whose detector reads the raw scan).
    pub fn predicted_scan(&self) -> &ClassifiedScan {
        &self.predicted
    }

    /// The last scan classified with the corrected pose and trees.
    pub fn corrected_scan(&self) -> &ClassifiedScan {
        &self.corrected
    }

    /// The last scan's out-of-structure points, placed with the corrected pose: what goes to
    /// the store.
    pub fn objects(&self) -> &[Observation] {
        self.corrected.objects()
    }

    /// The last scan's trunk detections.
    pub fn detections(&self) -> &[TreeDetection] {
        &self.detections
    }

    /// The totals so far.
    pub fn totals(&self) -> &SlamTotals {
        &self.totals
    }

    /// The classifier (its delta).
    pub fn classifier(&self) -> &ObjectClassifier {
        &self.classifier
    }
}

impl GridState {
    /// After landmarks were confirmed: refits the grid when due (see
    /// [`GroveSlam::without_prior`]); a failed refit keeps the last grid that held.
    fn refit_if_due(
        &mut self,
        slam: &EkfSlam<OdometryModel>,
        config: &GroveSlamConfig,
        totals: &mut SlamTotals,
    ) {
        let spacing_m = match config.grid {
            GridFit::Off => return,
            GridFit::Auto => None,
            GridFit::Spacing { row_m, tree_m } => Some((row_m, tree_m)),
        };
        let n = slam.landmark_count();
        let due = n >= GRID_FIT_MIN_LANDMARKS
            && n >= self.landmarks_at_fit + 4
            && 4 * n >= 5 * self.landmarks_at_fit;
        if !due {
            return;
        }
        self.landmarks_at_fit = n;
        let landmarks: Vec<(Point2, Real)> = slam
            .landmarks()
            .map(|l| (l.position, largest_eigenvalue(&l.cov)))
            .collect();
        let fit_config = GridFitConfig {
            spacing_m,
            ..GridFitConfig::new(config.prior_sd_m)
        };
        totals.grid_fits.0 += 1;
        match fit_grid(&landmarks, &fit_config) {
            Ok(g) => {
                totals.grid_fits.1 += 1;
                self.fitted = Some(g);
                self.last_failure = None;
            }
            Err(e) => self.last_failure = Some(e),
        }
    }
}

/// The largest eigenvalue of a symmetric 2 x 2 covariance: the variance along its major axis.
fn largest_eigenvalue(c: &Matrix2<Real>) -> Real {
    let (a, b, d) = (c[(0, 0)], 0.5 * (c[(0, 1)] + c[(1, 0)]), c[(1, 1)]);
    0.5 * (a + d) + (0.25 * (a - d) * (a - d) + b * b).sqrt()
}

/// Moves the prior trees of the classification grove to their landmarks' estimates: for a
/// regular grove as corrections (`O(1)` per tree), a tree list rebuilt from `positions`
/// (`O(n)`).
fn refresh_prior_trees(
    slam: &EkfSlam<OdometryModel>,
    estimated: &mut Grove,
    positions: &mut [Point2],
) -> Result<()> {
    match estimated {
        Grove::Regular(g) => slam.correct_regular_grove(g)?,
        Grove::List(list) => {
            for l in slam.landmarks() {
                if let LandmarkOrigin::Prior(id) = l.origin
                    && let Some(p) = positions.get_mut(id.0 as usize)
                {
                    *p = l.position;
                }
            }
            *list = TreeList::new(positions.to_vec(), list.trunk_radius_m())?;
        }
    }
    Ok(())
}

/// The classification without a prior grove (see [`GroveSlam::without_prior`]): a return is a
/// tree hit if it is within delta of a confirmed landmark's bark, or if its beam is in one of
/// the scan's detected trunk spans (then attributed to [`UNMAPPED_TREE`] at its distance from
/// the detected centre). `O(beams)`: the spans are walked in step with the beams; no
/// allocation once the buffers have held a scan.
#[allow(clippy::too_many_arguments)]
fn classify_mapped<R: crate::scan::Reading>(
    classifier: &ObjectClassifier,
    geometry: &ScanGeometry,
    ranges_m: &[R],
    stamp_s: Real,
    pose: Pose2,
    (trees, tree_ids): (&TreeList, &[TreeId]),
    raw: &RawDetections,
    centres: &mut Vec<Point2>,
    out: &mut ClassifiedScan,
) -> Result<()> {
    let radius_m = trees.trunk_radius_m() + classifier.delta_m();
    let mount = geometry.mount().position();
    let spans = raw.spans();
    centres.clear();
    centres.extend(
        raw.detections()
            .iter()
            .map(|d| pose.transform_point(mount + d.z.to_point().coords)),
    );
    let mut k = 0;
    classifier.classify_with(geometry, ranges_m, stamp_s, pose, out, |beam, p| {
        if let Some(hit) = trees.nearest_tree_within(p, radius_m) {
            return Some(TreeDistance {
                id: tree_ids.get(hit.id.0 as usize).copied().unwrap_or(hit.id),
                distance_m: hit.distance_m,
            });
        }
        while k < spans.len() && spans[k].last < beam {
            k += 1;
        }
        (k < spans.len() && spans[k].contains(beam)).then(|| TreeDistance {
            id: UNMAPPED_TREE,
            distance_m: (p - centres[k]).norm(),
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::slam::segment::tests::cast;
    use rand::SeedableRng as _;

    #[test]
    fn without_a_prior_trunks_are_mapped_and_only_other_hits_are_objects() {
        let geometry = ScanGeometry::ros_uniform(
            -135f64.to_radians(),
            0.25f64.to_radians(),
            1081,
            0.05,
            30.0,
            Pose2::identity(),
        )
        .unwrap();
        let radius = 0.1;
        let mut config = GroveSlamConfig::ground_robot(radius).unwrap();
        config.slam.map_new_landmarks = false; // forced on by without_prior
        let mut slam = GroveSlam::without_prior(config).unwrap();
        assert!(!slam.has_prior() && slam.nominal_grove().is_none());
        let trunks = [
            (Point2::new(4.0, 1.0), radius),
            (Point2::new(3.0, -2.0), radius),
        ];
        // A wall behind, 10 m ahead, 4 m long: out of structure.
        let wall = [(Point2::new(10.0, -2.0), Point2::new(10.0, 2.0))];
        let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(21);
        let pose = Pose2::identity();
        let confirm = config.slam.confirm_hits as usize;
        for scan in 0..confirm + 2 {
            let ranges = cast(&geometry, &trunks, &wall, 0.01, &mut rng);
            let out = slam
                .process(&geometry, &ranges, scan as Real * 0.1, pose)
                .unwrap();
            assert_eq!(out.detections, 2, "scan {scan}: {:?}", slam.totals());
            let c = slam.corrected_scan();
            // Every trunk hit is a tree hit from the first scan on (tentative trunks too);
            // the wall's are objects.
            assert!(c.trees().iter().all(|t| t.p_world.x < 5.0));
            assert!(
                c.objects()
                    .iter()
                    .all(|o| (o.position.x - 10.0).abs() < 0.1)
            );
            assert!(!c.objects().is_empty());
            if scan + 1 < confirm {
                assert!(slam.landmarks().is_empty());
                assert!(c.trees().iter().all(|t| t.tree == UNMAPPED_TREE));
            }
        }
        let lm = slam.landmarks();
        assert_eq!(lm.len(), 2);
        assert_eq!(slam.mapped_trees().unwrap().tree_count(), 2);
        for (l, (c, _)) in lm.iter().zip([trunks[1], trunks[0]]) {
            assert!((l.position - c).norm() < 0.05, "{l:?}");
        }
        assert_eq!(slam.totals().segments.trunks, 2 * (confirm as u64 + 2));

        // A person (radius 0.25 m, too wide for a trunk) just in front of the first trunk
        // hides half of it: the rest is rejected as occluded, yet its hits are tree hits
        // because they are within delta of the mapped landmark; the person's are objects.
        let person = (Point2::new(3.35, 0.58), 0.25);
        let ranges = cast(
            &geometry,
            &[trunks[0], trunks[1], person],
            &wall,
            0.01,
            &mut rng,
        );
        let out = slam.process(&geometry, &ranges, 10.0, pose).unwrap();
        assert_eq!(out.detections, 1, "{:?}", slam.raw_detections());
        let c = slam.corrected_scan();
        let near_first = |p: Point2| (p - trunks[0].0).norm() < radius + 0.05;
        assert!(c.trees().iter().any(|t| near_first(t.p_world)));
        assert!(c.trees().iter().all(|t| t.tree != UNMAPPED_TREE));
        assert!(c.objects().iter().all(|o| !near_first(o.position)));
        assert!(
            c.objects()
                .iter()
                .any(|o| (o.position - person.0).norm() < 0.3)
        );
    }

    #[test]
    fn a_scan_of_the_wrong_shape_changes_nothing() {
        let geometry =
            ScanGeometry::ros_uniform(-1.5, 0.01, 301, 0.05, 30.0, Pose2::identity()).unwrap();
        let config = GroveSlamConfig::ground_robot(0.1).unwrap();
        let mut slam = GroveSlam::without_prior(config).unwrap();
        let ranges = vec![30.0; 301];
        slam.process(&geometry, &ranges, 0.0, Pose2::new(2.0, 3.0, 0.0))
            .unwrap();
        let before = (slam.pose(), *slam.totals());
        let moved = Pose2::new(2.5, 3.0, 0.0);
        for bad in [&ranges[..10], &[][..]] {
            assert!(slam.process(&geometry, bad, 0.1, moved).is_err());
            assert_eq!((slam.pose(), *slam.totals()), before);
        }
        let nan = Pose2::new(f64::NAN, 3.0, 0.0);
        assert!(slam.process(&geometry, &ranges, 0.1, nan).is_err());
        assert_eq!((slam.pose(), *slam.totals()), before);
        // The next good scan predicts from the last good odometry.
        slam.process(&geometry, &ranges, 0.1, moved).unwrap();
        let p = slam.pose().unwrap();
        assert!(
            (p.x_m - 2.5).abs() < 1e-9 && (p.y_m - 3.0).abs() < 1e-9,
            "{p:?}"
        );
    }

    #[test]
    fn with_a_fitted_grid_a_trunk_shaped_post_off_it_goes_to_the_store() {
        let geometry = ScanGeometry::ros_uniform(
            -135f64.to_radians(),
            0.25f64.to_radians(),
            1081,
            0.05,
            30.0,
            Pose2::identity(),
        )
        .unwrap();
        let radius = 0.1;
        // 12 trees on a grid (4 m along x, 6 m along y), none hiding another from the
        // origin, and a post of trunk size 2.5 m from every place.
        let mut circles: Vec<(Point2, Real)> = Vec::new();
        for y in [-9.0, -3.0, 3.0, 9.0] {
            for x in [1.0, 5.0, 9.0] {
                circles.push((Point2::new(x, y), radius));
            }
        }
        let post = Point2::new(3.0, -1.5);
        circles.push((post, radius));
        let run = |grid: GridFit| {
            let mut config = GroveSlamConfig::ground_robot(radius).unwrap();
            config.prior_sd_m = 0.1;
            config.grid = grid;
            let mut slam = GroveSlam::without_prior(config).unwrap();
            let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(5);
            let confirm = config.slam.confirm_hits as usize;
            for scan in 0..confirm + 2 {
                let ranges = cast(&geometry, &circles, &[], 0.01, &mut rng);
                slam.process(&geometry, &ranges, scan as Real * 0.1, Pose2::identity())
                    .unwrap();
            }
            slam
        };
        let near_post = |p: Point2| (p - post).norm() < radius + 0.05;

        // Without the grid the post is a tree: its hits are withheld from the store.
        let off = run(GridFit::Off);
        assert_eq!(off.landmarks().len(), 13);
        assert!(off.fitted_grid().is_none());
        assert!(
            off.corrected_scan()
                .trees()
                .iter()
                .any(|t| near_post(t.p_world))
        );
        assert!(!off.objects().iter().any(|o| near_post(o.position)));

        for grid in [
            GridFit::Auto,
            GridFit::Spacing {
                row_m: 6.0,
                tree_m: 4.0,
            },
        ] {
            let on = run(grid);
            let g = on.fitted_grid().expect("the grid holds");
            // Rows along x (trees 4 m apart in a row, rows 6 m apart): heading 0. The pose is
            // exact and the range noise 1 cm: millimetres to a centimetre of error.
            assert!(g.heading_rad.abs() < 0.01, "{g:?}");
            assert!((g.tree_spacing_m - 4.0).abs() < 0.02, "{g:?}");
            assert!((g.row_spacing_m - 6.0).abs() < 0.02, "{g:?}");
            // The place nearest the world origin: (1, -3) or (1, 3), equally near.
            let o = [Point2::new(1.0, -3.0), Point2::new(1.0, 3.0)];
            assert!(o.iter().any(|&p| (g.origin - p).norm() < 0.05), "{g:?}");
            assert_eq!((g.inliers(), g.outliers()), (12, 1), "{g:?}");
            let lm = on.landmarks();
            assert_eq!(lm.len(), 13);
            let post_lm = lm.iter().find(|l| near_post(l.position)).unwrap();
            assert!(!on.is_tree_landmark(post_lm.id));
            assert_eq!(lm.iter().filter(|l| on.is_tree_landmark(l.id)).count(), 12);
            assert_eq!(on.mapped_trees().unwrap().tree_count(), 12);
            // The post's hits are objects now, the trees' still tree hits.
            assert!(on.objects().iter().any(|o| near_post(o.position)));
            assert!(
                !on.corrected_scan()
                    .trees()
                    .iter()
                    .any(|t| near_post(t.p_world))
            );
            assert!(
                on.corrected_scan()
                    .trees()
                    .iter()
                    .all(|t| t.tree != TreeId(post_lm.id.0))
            );
            assert!(on.totals().segments.off_grid >= 1);
            assert_eq!(on.totals().grid_fits, (1, 1));
        }
    }
}
