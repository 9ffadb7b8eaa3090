//! The EKF-SLAM filter: robot pose and tree positions in one Gaussian.

use nalgebra::{DMatrix, DVector, Matrix2, Matrix2x3, Matrix3, Vector2 as NVector2};

use super::detect::TreeDetection;
use super::measure::{self, RangeBearing};
use super::motion::MotionModel;
use crate::error::{Error, Result, finite};
use crate::grove::{NearestTree, RegularGrove, TreeId};
use crate::math::{Point2, Pose2, Real, Vector2, wrap_angle};

/// The chi-square quantile of 2 degrees of freedom at probability 0.99 (`-2 ln 0.01`): the
/// default association gate.
pub const CHI2_2DOF_99: Real = 9.210_340_371_976_184;

/// The index of a landmark in the filter's state (its order of insertion; never reused).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct LandmarkId(pub u32);

/// Where a landmark came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LandmarkOrigin {
    /// A tree of the prior (regular) map, with its id there.
    Prior(TreeId),
    /// Mapped from detections, first put in the state at this scan (0-based count of
    /// [`EkfSlam::update`] calls).
    Mapped {
        /// The scan at which the landmark was confirmed.
        scan: u64,
    },
}

/// A landmark's current estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LandmarkEstimate {
    /// Its id.
    pub id: LandmarkId,
    /// Where it came from.
    pub origin: LandmarkOrigin,
    /// Estimated trunk centre, world frame, metres.
    pub position: Point2,
    /// Marginal covariance of the position, m^2.
    pub cov: Matrix2<Real>,
    /// How many detections were associated with it (the confirming sightings included).
    pub hits: u32,
}

/// The filter's settings (see [`EkfSlam`] for what each does).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlamConfig {
    /// The sensor's position in the robot frame, metres (the origin of the range-bearing
    /// measurements; `(L + a, b)` for the Victoria Park ute).
    pub sensor_m: Vector2,
    /// Association gate on the squared Mahalanobis distance of the innovation (2 degrees of
    /// freedom); default [`CHI2_2DOF_99`].
    pub gate_chi2: Real,
    /// An unmatched detection starts a new landmark only if its squared Mahalanobis distance to
    /// every landmark exceeds this (`>= gate_chi2`); detections between the two gates are
    /// ambiguous and dropped. Default 25.
    pub new_landmark_chi2: Real,
    /// Whether unmatched detections may become landmarks (the map is not known in advance).
    /// Default `true`.
    pub map_new_landmarks: bool,
    /// A new landmark stays tentative (outside the state) until seen this many times, each
    /// sighting within `gate_chi2` of the previous ones. Default 3.
    pub confirm_hits: u32,
    /// A tentative landmark not seen for this many scans is forgotten. Default 10.
    pub candidate_timeout_scans: u32,
    /// Detections farther than this are ignored, metres. Default 40.
    pub max_range_m: Real,
    /// At most this many detections update the state per scan (the nearest ones): with
    /// `max_landmarks` it bounds the cost of a scan. Default 32.
    pub max_updates_per_scan: usize,
    /// No landmark is added beyond this many. Default 2000.
    pub max_landmarks: usize,
}

impl Default for SlamConfig {
    fn default() -> Self {
        Self {
            sensor_m: Vector2::zeros(),
            gate_chi2: CHI2_2DOF_99,
            new_landmark_chi2: 25.0,
            map_new_landmarks: true,
            confirm_hits: 3,
            candidate_timeout_scans: 10,
            max_range_m: 40.0,
            max_updates_per_scan: 32,
            max_landmarks: 2000,
        }
    }
}

impl SlamConfig {
    fn validate(&self) -> Result<()> {
        finite("sensor x", self.sensor_m.x)?;
        finite("sensor y", self.sensor_m.y)?;
        let pos = |name: &'static str, v: Real| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(Error::InvalidParameter {
                    name,
                    value: v,
                    expected: "a positive finite number",
                })
            }
        };
        pos("gate_chi2", self.gate_chi2)?;
        pos("max_range_m", self.max_range_m)?;
        if !(self.new_landmark_chi2 >= self.gate_chi2 && self.new_landmark_chi2.is_finite()) {
            return Err(Error::InvalidParameter {
                name: "new_landmark_chi2",
                value: self.new_landmark_chi2,
                expected: "a finite number >= gate_chi2",
            });
        }
        Ok(())
    }
}

/// What one [`EkfSlam::update`] did with a scan's detections.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct UpdateReport {
    /// The corrected pose after the update: the pose to place this scan's out-of-structure
    /// points with.
    pub pose: Pose2,
    /// Detections associated with a landmark and used to update the state.
    pub matched: usize,
    /// Detections that matched no landmark but fell inside the stricter new-landmark gate of
    /// one (ambiguous), or matched one another detection took: dropped.
    pub ambiguous: usize,
    /// Detections that matched no landmark and were not used (no new landmarks wanted, or the
    /// landmark limit reached).
    pub unmatched: usize,
    /// Detections that went to tentative landmarks (new or seen again).
    pub tentative: usize,
    /// Landmarks added to the state by this scan.
    pub new_landmarks: usize,
    /// Detections beyond `max_range_m`, beyond `max_updates_per_scan`, or with a non-finite
    /// value or covariance: ignored.
    pub ignored: usize,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Meta {
    origin: LandmarkOrigin,
    hits: u32,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Candidate {
    position: Point2,
    cov: Matrix2<Real>,
    hits: u32,
    last_scan: u64,
}

/// Landmark EKF-SLAM (Smith, Self and Cheeseman 1990; Dissanayake et al. 2001; Guivant and
/// Nebot 2001) started from the regular map: the SLAM block of the paper's Fig. 4, which uses
/// the tree observations `z_t^a` to "correct small differences between `m` and the actual
/// regular structure, and then to improve the estimation of the robot trajectory" (Section 4),
/// "initialized with the regular map and the exact initial pose of the robot".
///
/// **State.** `[x, y, theta, m_1x, m_1y, ..., m_nx, m_ny]` with a dense joint covariance `P`
/// (`N = 3 + 2n`). Prior trees (from [`EkfSlam::with_regular_grove`] or
/// [`EkfSlam::with_prior_trees`]) enter with an isotropic variance and no correlation.
///
/// **Predict** ([`EkfSlam::predict`]): any [`MotionModel`]; only the pose rows and columns of `P`
/// change, `O(N)`.
///
/// **Associate** (individual compatibility, nearest neighbour): each detection's innovation
/// against every landmark, `d^2 = nu^T S^-1 nu`; pairs with `d^2 < gate_chi2` are taken in
/// increasing `d^2`, each landmark and detection at most once per scan. Detections that match
/// nothing are never forced onto a landmark.
///
/// **Update:** the matched detections one after another (sequential EKF updates, each
/// re-linearised at the current mean): `K = P H^T S^-1`, `x += K nu`, `P -= K S K^T`.
/// `H` has five non-zero columns, so `P H^T` costs `O(N)` and the rank-2 downdate `O(N^2)`.
///
/// **New landmarks** (when `map_new_landmarks`): an unmatched detection farther than
/// `new_landmark_chi2` from every landmark becomes *tentative* (kept outside the state with the
/// covariance of its inverse-model position); it enters the state, by the standard augmentation
/// with the cross-covariances of the pose, only when seen `confirm_hits` times, each within
/// `gate_chi2` of the tentative position, without a gap of `candidate_timeout_scans` scans.
/// Passers-by, cars and single false detections therefore never reach the state.
///
/// **Cost per scan.** Bounded by `max_updates_per_scan * O(N^2)` plus `O(detections * n)` for
/// association. At Victoria Park (7.3 detections per scan, a few hundred landmarks) with
/// `n = 300`, `N = 603`: one downdate is `2 N^2 = 7.3e5` multiply-adds (well under a
/// millisecond), a scan about `5e6`, against a scan period of 213 ms. Exploiting sparsity
/// (the compressed EKF of Guivant and Nebot, or an information filter) pays only for thousands
/// of landmarks, so it is not done.
///
/// ```
/// use grovemap::{GroveLayout, Pose2, RegularGrove};
/// use grovemap::slam::{EkfSlam, RangeBearing, SlamConfig, TreeDetection, UnicycleControl, UnicycleModel};
/// use nalgebra::Matrix3;
/// let grove = RegularGrove::new(GroveLayout { trunk_radius_m: 0.15, ..GroveLayout::paper(2, 5) })?;
/// let model = UnicycleModel::new(0.05, 0.01, 0.05, 0.01, 0.001)?;
/// let config = SlamConfig { map_new_landmarks: false, ..SlamConfig::default() };
/// let mut slam = EkfSlam::new(model, config, Pose2::new(0.0, 3.0, 0.0), Matrix3::zeros())?
///     .with_regular_grove(&grove, 0.05)?;
/// slam.predict(&UnicycleControl { speed_mps: 1.0, yaw_rate_radps: 0.0 }, 2.0)?;
/// // From (2, 3) facing +x: tree 1 of row 0 at (4, 0), 45 degrees to the right.
/// let z = RangeBearing { range_m: 13f64.sqrt(), bearing_rad: (-3.0f64).atan2(2.0) };
/// let report = slam.update(&[TreeDetection::new(z, 0.05, 0.01, 0.3)])?;
/// assert_eq!(report.matched, 1);
/// assert!((report.pose.x_m - 2.0).abs() < 0.05);
/// # Ok::<(), grovemap::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct EkfSlam<M: MotionModel> {
    model: M,
    config: SlamConfig,
    /// The mean, length `dim`.
    mean: Vec<Real>,
    /// The covariance, column-major `cap x cap`; the top-left `dim x dim` block is used.
    cov: Vec<Real>,
    cap: usize,
    landmarks: Vec<Meta>,
    candidates: Vec<Candidate>,
    scans: u64,
    /// Scratch: `P H^T` (two columns) and the gain.
    a0: Vec<Real>,
    a1: Vec<Real>,
    k0: Vec<Real>,
    k1: Vec<Real>,
}

impl<M: MotionModel> EkfSlam<M> {
    /// A filter with no landmarks, at `pose` with pose covariance `pose_cov` (zero for the
    /// paper's "exact initial pose").
    ///
    /// Errors: [`Error::NonFinite`] for a non-finite pose or covariance entry;
    /// [`Error::InvalidParameter`] for a covariance with a negative diagonal, or an invalid
    /// configuration (gates, range).
    pub fn new(model: M, config: SlamConfig, pose: Pose2, pose_cov: Matrix3<Real>) -> Result<Self> {
        config.validate()?;
        finite("initial pose x", pose.x_m)?;
        finite("initial pose y", pose.y_m)?;
        finite("initial pose theta", pose.theta_rad)?;
        for v in pose_cov.iter() {
            finite("initial pose covariance", *v)?;
        }
        for i in 0..3 {
            if pose_cov[(i, i)] < 0.0 {
                return Err(Error::InvalidParameter {
                    name: "pose_cov diagonal",
                    value: pose_cov[(i, i)],
                    expected: "a variance >= 0",
                });
            }
        }
        let cap = 3 + 2 * 16;
        let mut cov = vec![0.0; cap * cap];
        let sym = (pose_cov + pose_cov.transpose()) * 0.5;
        for j in 0..3 {
            for i in 0..3 {
                cov[j * cap + i] = sym[(i, j)];
            }
        }
        Ok(Self {
            model,
            config,
            mean: vec![pose.x_m, pose.y_m, pose.theta_rad],
            cov,
            cap,
            landmarks: Vec::new(),
            candidates: Vec::new(),
            scans: 0,
            a0: Vec::new(),
            a1: Vec::new(),
            k0: Vec::new(),
            k1: Vec::new(),
        })
    }

    /// The same filter with every present tree of a regular grove as a landmark, at its
    /// (corrected) position, with standard deviation `max(e / 2, min_sd_m)` on each axis, where
    /// `e` is the grove's correction bound ([`RegularGrove::correction_bound_m`]): the paper's
    /// start "with the regular map", uncertain by as much as the surveyed corrections may be
    /// wrong.
    ///
    /// Errors: as [`EkfSlam::with_prior_trees`].
    pub fn with_regular_grove(self, grove: &RegularGrove, min_sd_m: Real) -> Result<Self> {
        let sd = (0.5 * grove.correction_bound_m()).max(min_sd_m);
        let trees: Vec<(TreeId, Point2)> = (0..grove.place_count() as u32)
            .map(TreeId)
            .filter_map(|id| grove.tree_position(id).map(|p| (id, p)))
            .collect();
        self.with_prior_trees(trees, sd)
    }

    /// The same filter with these trees as landmarks, each with standard deviation `sd_m` on
    /// each axis and no correlation with anything.
    ///
    /// Errors: [`Error::InvalidParameter`] for a `sd_m` that is not positive and finite;
    /// [`Error::NonFinite`] for a non-finite position; [`Error::TooManyLandmarks`] when the
    /// landmarks would be more than [`SlamConfig::max_landmarks`] (checked before any memory
    /// is taken).
    pub fn with_prior_trees(
        mut self,
        trees: impl IntoIterator<Item = (TreeId, Point2)>,
        sd_m: Real,
    ) -> Result<Self> {
        crate::error::positive("prior tree sd_m", sd_m)?;
        let trees: Vec<(TreeId, Point2)> = trees.into_iter().collect();
        let total = self.landmarks.len() + trees.len();
        if total > self.config.max_landmarks {
            return Err(Error::TooManyLandmarks {
                trees: total,
                limit: self.config.max_landmarks,
            });
        }
        for (id, p) in trees {
            finite("prior tree x", p.x)?;
            finite("prior tree y", p.y)?;
            let n = self.dim();
            self.grow_to(n + 2);
            self.mean.extend([p.x, p.y]);
            for j in n..n + 2 {
                let cap = self.cap;
                self.cov[j * cap..j * cap + n + 2].fill(0.0);
                for c in 0..n {
                    self.cov[c * cap + j] = 0.0;
                }
            }
            self.set(n, n, sd_m * sd_m);
            self.set(n + 1, n + 1, sd_m * sd_m);
            self.landmarks.push(Meta {
                origin: LandmarkOrigin::Prior(id),
                hits: 0,
            });
        }
        Ok(self)
    }

    /// The configuration.
    pub fn config(&self) -> &SlamConfig {
        &self.config
    }

    /// The motion model.
    pub fn model(&self) -> &M {
        &self.model
    }

    /// The current (corrected) pose estimate, heading wrapped to `(-pi, pi]`: where to place
    /// out-of-structure points.
    pub fn pose(&self) -> Pose2 {
        Pose2::new(self.mean[0], self.mean[1], wrap_angle(self.mean[2]))
    }

    /// The marginal covariance of the pose.
    pub fn pose_covariance(&self) -> Matrix3<Real> {
        Matrix3::from_fn(|i, j| self.at(i, j))
    }

    /// The number of landmarks in the state.
    pub fn landmark_count(&self) -> usize {
        self.landmarks.len()
    }

    /// The number of tentative landmarks (outside the state).
    pub fn tentative_count(&self) -> usize {
        self.candidates.len()
    }

    /// The number of [`EkfSlam::update`] calls so far.
    pub fn scans(&self) -> u64 {
        self.scans
    }

    /// The state dimension `N = 3 + 2n`.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// The state mean `[x, y, theta, m_1x, m_1y, ...]`.
    pub fn mean(&self) -> DVector<Real> {
        DVector::from_column_slice(&self.mean)
    }

    /// A copy of the joint covariance, `N x N`. `O(N^2)`.
    pub fn covariance(&self) -> DMatrix<Real> {
        DMatrix::from_fn(self.dim(), self.dim(), |i, j| self.at(i, j))
    }

    /// A landmark's estimate, or `None` for an unknown id.
    pub fn landmark(&self, id: LandmarkId) -> Option<LandmarkEstimate> {
        let k = id.0 as usize;
        let meta = self.landmarks.get(k)?;
        let o = 3 + 2 * k;
        Some(LandmarkEstimate {
            id,
            origin: meta.origin,
            position: Point2::new(self.mean[o], self.mean[o + 1]),
            cov: Matrix2::new(
                self.at(o, o),
                self.at(o, o + 1),
                self.at(o + 1, o),
                self.at(o + 1, o + 1),
            ),
            hits: meta.hits,
        })
    }

    /// Every landmark's estimate, in id order.
    pub fn landmarks(&self) -> impl Iterator<Item = LandmarkEstimate> + '_ {
        (0..self.landmarks.len() as u32).filter_map(|k| self.landmark(LandmarkId(k)))
    }

    /// Moves the trees of `grove` (the prior map this filter started from, see
    /// [`EkfSlam::with_regular_grove`]) to their landmarks' current estimates, as corrections
    /// (`O(1)` per tree): the trees hits are classified against once SLAM has corrected them
    /// (Section 4: SLAM corrects "small differences between m and the actual regular
    /// structure"). Mapped landmarks are not added.
    ///
    /// Errors: [`RegularGrove::set_correction`]'s (a correction beyond its bound).
    pub fn correct_regular_grove(&self, grove: &mut RegularGrove) -> Result<()> {
        for l in self.landmarks() {
            if let LandmarkOrigin::Prior(id) = l.origin
                && let Some(nominal) = grove.nominal_position(id)
            {
                grove.set_correction(id, l.position - nominal)?;
            }
        }
        Ok(())
    }

    /// The prediction step: holds `control` for `dt_s` seconds. `O(N)`.
    ///
    /// Errors: [`Error::InvalidParameter`] for a negative or non-finite `dt_s`;
    /// [`Error::NonFinite`] if the model returns a non-finite pose (nothing is changed then).
    pub fn predict(&mut self, control: &M::Control, dt_s: Real) -> Result<()> {
        if !(dt_s.is_finite() && dt_s >= 0.0) {
            return Err(Error::InvalidParameter {
                name: "dt_s",
                value: dt_s,
                expected: "a finite time >= 0",
            });
        }
        if dt_s == 0.0 {
            return Ok(());
        }
        let step = self.model.predict(self.raw_pose(), control, dt_s);
        if !step.pose.is_finite() {
            return Err(Error::NonFinite {
                what: "predicted pose",
                value: step.pose.x_m + step.pose.y_m + step.pose.theta_rad,
            });
        }
        let f = step.jacobian_pose;
        let prr = self.pose_covariance();
        let new_rr = f * prr * f.transpose() + step.noise_cov;
        let new_rr = (new_rr + new_rr.transpose()) * 0.5;
        self.mean[0] = step.pose.x_m;
        self.mean[1] = step.pose.y_m;
        self.mean[2] = step.pose.theta_rad;
        let (n, cap) = (self.dim(), self.cap);
        for j in 3..n {
            let c = &mut self.cov[j * cap..j * cap + 3];
            let v = f * nalgebra::Vector3::new(c[0], c[1], c[2]);
            c.copy_from_slice(v.as_slice());
            for i in 0..3 {
                self.cov[i * cap + j] = v[i];
            }
        }
        for j in 0..3 {
            for i in 0..3 {
                self.cov[j * cap + i] = new_rr[(i, j)];
            }
        }
        Ok(())
    }

    /// The squared Mahalanobis distance of a detection's innovation against one landmark
    /// (what association gates on), or `None` for an unknown id, a landmark on the sensor or a
    /// singular innovation covariance. `O(1)`.
    pub fn landmark_mahalanobis_sq(
        &self,
        id: LandmarkId,
        detection: &TreeDetection,
    ) -> Option<Real> {
        let k = id.0 as usize;
        if k >= self.landmarks.len() {
            return None;
        }
        self.mahalanobis_sq(k, &detection.z, &detection.cov)
    }

    /// The nearest landmark to a detection by squared Mahalanobis distance of the innovation,
    /// gated or not: `(id, d^2)`, or `None` with no landmark. `O(n)`.
    pub fn nearest_landmark(&self, detection: &TreeDetection) -> Option<(LandmarkId, Real)> {
        let r = detection.cov;
        (0..self.landmarks.len())
            .filter_map(|k| self.mahalanobis_sq(k, &detection.z, &r).map(|d2| (k, d2)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(k, d2)| (LandmarkId(k as u32), d2))
    }

    /// The update step with one scan's detections (see [`EkfSlam`]): associate, update,
    /// manage tentative landmarks. Returns what was done and the corrected pose.
    /// `O(min(m, max_updates_per_scan) N^2 + m n)` for `m` detections.
    ///
    /// Detections with a non-finite or non-positive range, a non-finite bearing or a covariance
    /// that is not positive on its diagonal are not errors: they are counted in
    /// [`UpdateReport::ignored`].
    ///
    /// Errors: [`Error::FilterDiverged`] if after the update the mean is not finite or a
    /// variance of the pose is negative (`O(N)` check); the filter should then be restarted.
    pub fn update(&mut self, detections: &[TreeDetection]) -> Result<UpdateReport> {
        let scan = self.scans;
        self.scans += 1;
        let mut report = UpdateReport::default();
        // Usable detections, nearest first, at most max_updates_per_scan.
        let mut usable: Vec<usize> = (0..detections.len())
            .filter(|&i| {
                let d = &detections[i];
                let ok = d.z.range_m.is_finite()
                    && d.z.bearing_rad.is_finite()
                    && d.z.range_m > 0.0
                    && d.z.range_m <= self.config.max_range_m
                    && d.cov.iter().all(|v| v.is_finite())
                    && d.cov[(0, 0)] > 0.0
                    && d.cov[(1, 1)] > 0.0;
                if !ok {
                    report.ignored += 1;
                }
                ok
            })
            .collect();
        usable.sort_by(|&a, &b| detections[a].z.range_m.total_cmp(&detections[b].z.range_m));
        if usable.len() > self.config.max_updates_per_scan {
            report.ignored += usable.len() - self.config.max_updates_per_scan;
            usable.truncate(self.config.max_updates_per_scan);
        }

        // Individual compatibility against the predicted state.
        let mut pairs: Vec<(Real, usize, usize)> = Vec::new();
        let mut min_d2 = vec![Real::INFINITY; detections.len()];
        for &i in &usable {
            let d = &detections[i];
            for k in 0..self.landmarks.len() {
                if let Some(d2) = self.mahalanobis_sq(k, &d.z, &d.cov) {
                    min_d2[i] = min_d2[i].min(d2);
                    if d2 < self.config.gate_chi2 {
                        pairs.push((d2, i, k));
                    }
                }
            }
        }
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
        let mut det_used = vec![false; detections.len()];
        let mut lm_used = vec![false; self.landmarks.len()];
        let mut matches: Vec<(usize, usize)> = Vec::new();
        for &(_, i, k) in &pairs {
            if !det_used[i] && !lm_used[k] {
                det_used[i] = true;
                lm_used[k] = true;
                matches.push((i, k));
            }
        }
        for &(i, k) in &matches {
            if self.update_one(k, &detections[i].z, &detections[i].cov) {
                self.landmarks[k].hits += 1;
                report.matched += 1;
            } else {
                report.ignored += 1;
            }
        }

        // Unmatched detections: tentative landmarks.
        for &i in &usable {
            if det_used[i] {
                continue;
            }
            let d = &detections[i];
            if min_d2[i] <= self.config.new_landmark_chi2 {
                report.ambiguous += 1;
                continue;
            }
            if !self.config.map_new_landmarks || self.landmarks.len() >= self.config.max_landmarks {
                report.unmatched += 1;
                continue;
            }
            report.tentative += 1;
            if self.observe_candidate(&d.z, &d.cov, scan) {
                report.new_landmarks += 1;
            }
        }
        let timeout = u64::from(self.config.candidate_timeout_scans);
        self.candidates
            .retain(|c| scan.saturating_sub(c.last_scan) <= timeout);
        self.mean[2] = wrap_angle(self.mean[2]);
        // Each downdate is symmetric up to rounding; re-symmetrise now and then (O(N^2)).
        if scan % 32 == 31 {
            self.symmetrize();
        }
        if !self.mean.iter().all(|v| v.is_finite()) {
            return Err(Error::FilterDiverged {
                what: "non-finite state mean",
                scan,
            });
        }
        // Rounding may leave an exactly known pose a hair below zero.
        if (0..3).any(|i| {
            let v = self.at(i, i);
            v.is_nan() || v < -1e-9
        }) {
            return Err(Error::FilterDiverged {
                what: "negative or NaN pose variance",
                scan,
            });
        }
        report.pose = self.pose();
        Ok(report)
    }

    /// Registers a sighting of an unmatched detection with the tentative landmarks; returns
    /// whether it confirmed one (which is then added to the state).
    fn observe_candidate(&mut self, z: &RangeBearing, r: &Matrix2<Real>, scan: u64) -> bool {
        let pose = self.raw_pose();
        let (m, g_pose, g_z) = measure::invert(pose, self.config.sensor_m, z);
        let prr = self.pose_covariance();
        let c_new = g_pose * prr * g_pose.transpose() + g_z * r * g_z.transpose();
        let mut best: Option<(usize, Real)> = None;
        for (j, c) in self.candidates.iter().enumerate() {
            let s = c.cov + c_new;
            let Some(si) = s.try_inverse() else { continue };
            let d = NVector2::new(m.x - c.position.x, m.y - c.position.y);
            let d2 = (d.transpose() * si * d)[(0, 0)];
            if d2 < self.config.gate_chi2 && best.is_none_or(|(_, b)| d2 < b) {
                best = Some((j, d2));
            }
        }
        match best {
            Some((j, _)) => {
                let c = &mut self.candidates[j];
                let s = c.cov + c_new;
                if let Some(si) = s.try_inverse() {
                    let gain = c.cov * si;
                    let d = NVector2::new(m.x - c.position.x, m.y - c.position.y);
                    let step = gain * d;
                    c.position = Point2::new(c.position.x + step.x, c.position.y + step.y);
                    c.cov -= gain * c.cov;
                }
                c.hits += 1;
                c.last_scan = scan;
                if c.hits >= self.config.confirm_hits {
                    self.candidates.swap_remove(j);
                    self.augment(
                        z,
                        r,
                        LandmarkOrigin::Mapped { scan },
                        self.config.confirm_hits,
                    );
                    return true;
                }
                false
            }
            None => {
                if self.config.confirm_hits <= 1 {
                    self.augment(z, r, LandmarkOrigin::Mapped { scan }, 1);
                    return true;
                }
                self.candidates.push(Candidate {
                    position: m,
                    cov: c_new,
                    hits: 1,
                    last_scan: scan,
                });
                false
            }
        }
    }

    /// Adds a landmark from a measurement at the current pose: `m = g(x, z)`,
    /// `P_mm = G_x P_rr G_x^T + G_z R G_z^T`, `P_m* = G_x P_r*`. `O(N)` plus a reallocation of
    /// `O(N^2)` when the capacity doubles.
    fn augment(&mut self, z: &RangeBearing, r: &Matrix2<Real>, origin: LandmarkOrigin, hits: u32) {
        let pose = self.raw_pose();
        let (m, g_pose, g_z) = measure::invert(pose, self.config.sensor_m, z);
        let n = self.dim();
        self.grow_to(n + 2);
        let prr = self.pose_covariance();
        let pmm = g_pose * prr * g_pose.transpose() + g_z * r * g_z.transpose();
        let cap = self.cap;
        // Cross-covariances with every existing state entry: G_x P[0..3, c].
        for c in 0..n {
            let col = &self.cov[c * cap..c * cap + 3];
            let v = g_pose * nalgebra::Vector3::new(col[0], col[1], col[2]);
            self.cov[c * cap + n] = v[0];
            self.cov[c * cap + n + 1] = v[1];
            self.cov[n * cap + c] = v[0];
            self.cov[(n + 1) * cap + c] = v[1];
        }
        self.set(n, n, pmm[(0, 0)]);
        self.set(n + 1, n + 1, pmm[(1, 1)]);
        let off = 0.5 * (pmm[(0, 1)] + pmm[(1, 0)]);
        self.set(n, n + 1, off);
        self.set(n + 1, n, off);
        self.mean.extend([m.x, m.y]);
        self.landmarks.push(Meta { origin, hits });
    }

    /// `d^2` of a measurement against landmark `k`, or `None` if the landmark sits on the
    /// sensor or `S` is singular.
    fn mahalanobis_sq(&self, k: usize, z: &RangeBearing, r: &Matrix2<Real>) -> Option<Real> {
        let o = 3 + 2 * k;
        let lm = Point2::new(self.mean[o], self.mean[o + 1]);
        let p = measure::predict(self.raw_pose(), self.config.sensor_m, lm)?;
        let s = self.innovation_cov(o, &p.h_pose, &p.h_landmark) + r;
        let nu = NVector2::new(z.range_m - p.z[0], wrap_angle(z.bearing_rad - p.z[1]));
        let si = s.try_inverse()?;
        let d2 = (nu.transpose() * si * nu)[(0, 0)];
        d2.is_finite().then_some(d2)
    }

    /// `H P H^T` for the landmark at state offset `o`, from the 5 x 5 block that matters.
    fn innovation_cov(&self, o: usize, hp: &Matrix2x3<Real>, hl: &Matrix2<Real>) -> Matrix2<Real> {
        let idx = [0, 1, 2, o, o + 1];
        let h = nalgebra::Matrix2x5::new(
            hp[(0, 0)],
            hp[(0, 1)],
            hp[(0, 2)],
            hl[(0, 0)],
            hl[(0, 1)],
            hp[(1, 0)],
            hp[(1, 1)],
            hp[(1, 2)],
            hl[(1, 0)],
            hl[(1, 1)],
        );
        let block = nalgebra::Matrix5::from_fn(|i, j| self.at(idx[i], idx[j]));
        h * block * h.transpose()
    }

    /// One sequential EKF update with landmark `k`; returns `false` (and changes nothing) if
    /// the innovation covariance is not positive definite.
    fn update_one(&mut self, k: usize, z: &RangeBearing, r: &Matrix2<Real>) -> bool {
        let o = 3 + 2 * k;
        let lm = Point2::new(self.mean[o], self.mean[o + 1]);
        let Some(p) = measure::predict(self.raw_pose(), self.config.sensor_m, lm) else {
            return false;
        };
        let (n, cap) = (self.dim(), self.cap);
        let h = [
            [
                p.h_pose[(0, 0)],
                p.h_pose[(0, 1)],
                p.h_pose[(0, 2)],
                p.h_landmark[(0, 0)],
                p.h_landmark[(0, 1)],
            ],
            [
                p.h_pose[(1, 0)],
                p.h_pose[(1, 1)],
                p.h_pose[(1, 2)],
                p.h_landmark[(1, 0)],
                p.h_landmark[(1, 1)],
            ],
        ];
        let cols = [0, 1, 2, o, o + 1];
        // A = P H^T: column m of A is sum_c H[m][c] P[:, cols[c]] (P is symmetric).
        self.a0.clear();
        self.a0.resize(n, 0.0);
        self.a1.clear();
        self.a1.resize(n, 0.0);
        for (c, &col) in cols.iter().enumerate() {
            let pc = &self.cov[col * cap..col * cap + n];
            let (h0, h1) = (h[0][c], h[1][c]);
            for ((a0, a1), &v) in self.a0.iter_mut().zip(self.a1.iter_mut()).zip(pc) {
                *a0 += h0 * v;
                *a1 += h1 * v;
            }
        }
        // S = H A + R.
        let mut s = *r;
        for (c, &col) in cols.iter().enumerate() {
            s[(0, 0)] += h[0][c] * self.a0[col];
            s[(0, 1)] += h[0][c] * self.a1[col];
            s[(1, 0)] += h[1][c] * self.a0[col];
            s[(1, 1)] += h[1][c] * self.a1[col];
        }
        let s = (s + s.transpose()) * 0.5;
        let det = s[(0, 0)] * s[(1, 1)] - s[(0, 1)] * s[(1, 0)];
        if !(s[(0, 0)] > 0.0 && det > 0.0) {
            return false;
        }
        let Some(si) = s.try_inverse() else {
            return false;
        };
        let nu = NVector2::new(z.range_m - p.z[0], wrap_angle(z.bearing_rad - p.z[1]));
        // K = A S^-1, x += K nu.
        self.k0.clear();
        self.k1.clear();
        for i in 0..n {
            let (a0, a1) = (self.a0[i], self.a1[i]);
            let k0 = a0 * si[(0, 0)] + a1 * si[(1, 0)];
            let k1 = a0 * si[(0, 1)] + a1 * si[(1, 1)];
            self.k0.push(k0);
            self.k1.push(k1);
            self.mean[i] += k0 * nu[0] + k1 * nu[1];
        }
        // P -= K A^T, column by column: P[:, j] -= A[j, 0] K[:, 0] + A[j, 1] K[:, 1].
        for j in 0..n {
            let (aj0, aj1) = (self.a0[j], self.a1[j]);
            let col = &mut self.cov[j * cap..j * cap + n];
            for ((p, &k0), &k1) in col.iter_mut().zip(&self.k0).zip(&self.k1) {
                *p -= aj0 * k0 + aj1 * k1;
            }
        }
        true
    }

    fn raw_pose(&self) -> Pose2 {
        Pose2::new(self.mean[0], self.mean[1], self.mean[2])
    }

    #[inline]
    fn at(&self, i: usize, j: usize) -> Real {
        self.cov[j * self.cap + i]
    }

    #[inline]
    fn set(&mut self, i: usize, j: usize, v: Real) {
        self.cov[j * self.cap + i] = v;
    }

    /// Makes room for a state of dimension `n` (doubling the capacity), keeping the contents.
    fn grow_to(&mut self, n: usize) {
        if n <= self.cap {
            return;
        }
        let new_cap = (2 * self.cap).max(n);
        let dim = self.dim();
        let mut cov = vec![0.0; new_cap * new_cap];
        for j in 0..dim {
            cov[j * new_cap..j * new_cap + dim]
                .copy_from_slice(&self.cov[j * self.cap..j * self.cap + dim]);
        }
        self.cov = cov;
        self.cap = new_cap;
    }

    /// `P <- (P + P^T) / 2` over the used block. `O(N^2)`.
    fn symmetrize(&mut self) {
        let (n, cap) = (self.dim(), self.cap);
        for j in 0..n {
            for i in 0..j {
                let v = 0.5 * (self.cov[j * cap + i] + self.cov[i * cap + j]);
                self.cov[j * cap + i] = v;
                self.cov[i * cap + j] = v;
            }
        }
    }
}
