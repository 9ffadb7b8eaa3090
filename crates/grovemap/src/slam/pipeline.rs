//! The Fig. 4 loop on a stream of scans with odometry poses: predict, classify, detect trunks,
//! update, classify again with the corrected pose.

use nalgebra::Matrix3;

use super::detect::{TreeDetection, TreeDetector};
use super::ekf::{EkfSlam, LandmarkEstimate, LandmarkOrigin, SlamConfig, UpdateReport};
use super::odometry::{OdometryModel, OdometryTwist};
use crate::error::{Result, positive};
use crate::grove::{Grove, NearestTree as _, TreeId, TreeList};
use crate::math::{Pose2, Real, Vector2};
use crate::scan::{ClassifiedScan, ObjectClassifier, ScanGeometry};
use crate::store::Observation;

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
    /// The trunk detector.
    pub detector: TreeDetector,
    /// Shortest prediction step, seconds: two scans with the same stamp still move the robot
    /// by their odometry increment, spread over this time.
    pub min_dt_s: Real,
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
            min_dt_s: 1e-3,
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
    nominal: Grove,
    estimated: Grove,
    slam: EkfSlam<OdometryModel>,
    started: bool,
    last: Option<(Real, Pose2)>,
    predicted: ClassifiedScan,
    corrected: ClassifiedScan,
    detections: Vec<TreeDetection>,
    positions: Vec<crate::math::Point2>,
    totals: SlamTotals,
}

impl GroveSlam {
    /// A run against `grove` (the prior map: the regular plantation or a list of trees).
    ///
    /// Errors: [`crate::Error::InvalidParameter`] for a delta, prior standard deviation or
    /// step that is not positive, or invalid filter settings.
    pub fn new(grove: Grove, config: GroveSlamConfig) -> Result<Self> {
        positive("prior_sd_m", config.prior_sd_m)?;
        positive("min_dt_s", config.min_dt_s)?;
        let slam = Self::filter_at(&config, &grove, Pose2::identity())?;
        let positions = grove.positions();
        Ok(Self {
            slam,
            started: false,
            classifier: ObjectClassifier::new(config.delta_m)?,
            config,
            estimated: grove.clone(),
            nominal: grove,
            last: None,
            predicted: ClassifiedScan::default(),
            corrected: ClassifiedScan::default(),
            detections: Vec::new(),
            positions,
            totals: SlamTotals::default(),
        })
    }

    /// Starts the filter at `pose` (world frame) when the odometry reads `odometry_pose` at
    /// `stamp_s`: for a robot whose odometry frame is not the grove's. Replaces any earlier
    /// start (the filter restarts from the prior map).
    ///
    /// Errors: a non-finite pose.
    pub fn start(&mut self, pose: Pose2, odometry_pose: Pose2, stamp_s: Real) -> Result<()> {
        self.slam = Self::filter_at(&self.config, &self.nominal, pose)?;
        self.started = true;
        self.estimated = self.nominal.clone();
        self.positions = self.nominal.positions();
        self.last = Some((stamp_s, odometry_pose));
        Ok(())
    }

    /// The filter at `pose`, exactly known, with the grove's trees as prior landmarks.
    fn filter_at(
        config: &GroveSlamConfig,
        grove: &Grove,
        pose: Pose2,
    ) -> Result<EkfSlam<OdometryModel>> {
        let slam = EkfSlam::new(config.model, config.slam, pose, Matrix3::zeros())?;
        let sd = config.prior_sd_m;
        match grove {
            Grove::Regular(g) => slam.with_regular_grove(g, sd),
            Grove::List(l) => slam.with_prior_trees(
                l.positions()
                    .iter()
                    .enumerate()
                    .map(|(i, &p)| (TreeId(i as u32), p)),
                sd,
            ),
        }
    }

    /// Processes one scan: `ranges_m` taken with `geometry` at `stamp_s`, when the odometry
    /// read `odometry_pose`. Afterwards [`GroveSlam::objects`] holds its out-of-structure
    /// points placed with the corrected pose.
    ///
    /// Errors: as [`ObjectClassifier::classify_into`] (wrong beam count, non-finite stamp),
    /// [`EkfSlam::predict`] and [`EkfSlam::update`] ([`crate::Error::FilterDiverged`]).
    pub fn process<R>(
        &mut self,
        geometry: &ScanGeometry,
        ranges_m: &[R],
        stamp_s: Real,
        odometry_pose: Pose2,
    ) -> Result<ScanOutcome>
    where
        R: Copy + Into<Real>,
    {
        crate::error::finite("scan stamp", stamp_s)?;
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
        self.classifier.classify_into(
            geometry,
            ranges_m,
            stamp_s,
            slam.pose(),
            &self.estimated,
            &mut self.predicted,
        )?;
        self.detections.clear();
        self.config
            .detector
            .detect_into(geometry, self.predicted.trees(), &mut self.detections);
        let report = slam.update(&self.detections)?;
        if report.matched > 0 {
            self.refresh_trees()?;
        }
        self.classifier.classify_into(
            geometry,
            ranges_m,
            stamp_s,
            report.pose,
            &self.estimated,
            &mut self.corrected,
        )?;
        self.totals.add(&report, self.detections.len());
        Ok(ScanOutcome {
            pose: report.pose,
            odometry_pose,
            detections: self.detections.len(),
            report,
        })
    }

    /// Moves the prior trees of the classification grove to their landmarks' estimates.
    fn refresh_trees(&mut self) -> Result<()> {
        let slam = &self.slam;
        match &mut self.estimated {
            Grove::Regular(g) => {
                for l in slam.landmarks() {
                    if let LandmarkOrigin::Prior(id) = l.origin
                        && let Some(nominal) = g.nominal_position(id)
                    {
                        let c: Vector2 = l.position - nominal;
                        g.set_correction(id, c)?;
                    }
                }
            }
            Grove::List(list) => {
                for l in slam.landmarks() {
                    if let LandmarkOrigin::Prior(id) = l.origin
                        && let Some(p) = self.positions.get_mut(id.0 as usize)
                    {
                        *p = l.position;
                    }
                }
                *list = TreeList::new(self.positions.clone(), list.trunk_radius_m())?;
            }
        }
        Ok(())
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

    /// The grove given at construction (the prior map).
    pub fn nominal_grove(&self) -> &Grove {
        &self.nominal
    }

    /// The grove with the prior trees at their current estimates.
    pub fn estimated_grove(&self) -> &Grove {
        &self.estimated
    }

    /// The last scan classified with the predicted pose (what the detector saw).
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
