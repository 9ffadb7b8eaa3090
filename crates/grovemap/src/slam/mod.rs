//! Landmark EKF-SLAM started from the regular map: the SLAM block of the paper's Fig. 4.
//!
//! Section 4 of the paper splits each scan into tree observations `z_t^a` and out-of-structure
//! observations `z_t^e`; the trees drive "a classic SLAM to correct small differences between
//! `m` and the actual regular structure, and then to improve the estimation of robot
//! trajectory", "initialized with the regular map and the exact initial pose of the robot".
//! The corrected pose then places `z_t^e` in the point cloud of Algorithm 1.
//!
//! - [`TreeDetector`] (`detect.rs`): a classified scan's tree hits grouped into trunks, the
//!   trunk centres by a fixed-radius circle fit, each a [`RangeBearing`] measurement with a
//!   covariance ([`TreeDetection`]).
//! - [`ScanSegmenter`] (`segment.rs`): trunks found on a raw scan with no prior map (segments
//!   of consecutive beams tested for a trunk's shape), measured by the same circle fit.
//! - [`MotionModel`] (`motion.rs`) with [`UnicycleModel`] (`unicycle.rs`: differential-drive
//!   odometry increments) and [`AckermannModel`] (`ackermann.rs`: the Victoria Park ute's
//!   encoder speed and steering).
//! - [`EkfSlam`] (`ekf.rs`): the filter (prior map, chi-square gated nearest-neighbour
//!   association, sequential updates, tentative new landmarks); [`EkfSlam::pose`] and
//!   [`UpdateReport::pose`] give the corrected pose.
//! - [`OdometryModel`] (`odometry.rs`): a log's odometry poses as body-frame increments
//!   (sideways motion kept, for frames off the centre of rotation).
//! - [`GroveSlam`] (`pipeline.rs`): the loop below for a stream of scans with odometry poses
//!   (robot logs, the simulator), started from a [`crate::Grove`] or, with
//!   [`GroveSlam::without_prior`], from nothing (landmarks mapped from the raw-scan trunks),
//!   with running totals.
//! - [`replay`] and [`Trajectory`] (`replay.rs`): a log of controls and scans through the
//!   filter, and trajectory errors against a reference ([`rms_distance`], [`fit_rigid`]).
//!
//! The loop of Fig. 4, one scan at a time:
//!
//! 1. `slam.predict(&control, dt_s)` with the odometry since the last scan;
//! 2. classify the scan with the predicted pose `slam.pose()`
//!    ([`crate::ObjectClassifier::classify_into`]);
//! 3. `detector.detect_into(&geometry, scan.trees(), &mut detections)`;
//! 4. `let report = slam.update(&detections)?`;
//! 5. classify the scan again with `report.pose` (cheap: no allocation) and insert its
//!    `objects()` into the store, so out-of-structure points are placed with the corrected
//!    pose.

mod ackermann;
mod detect;
mod ekf;
mod measure;
mod motion;
mod odometry;
mod pipeline;
mod replay;
mod segment;
mod unicycle;

pub use ackermann::{AckermannControl, AckermannGeometry, AckermannModel};
pub use detect::{TreeDetection, TreeDetector};
pub use ekf::{
    CHI2_2DOF_99, EkfSlam, LandmarkEstimate, LandmarkId, LandmarkOrigin, SlamConfig, UpdateReport,
};
pub use measure::RangeBearing;
pub use motion::{MotionModel, MotionPrediction};
pub use odometry::{NoisyOdometry, OdometryModel, OdometryTwist};
pub use pipeline::{
    GRID_FIT_MIN_LANDMARKS, GridFit, GroveSlam, GroveSlamConfig, ScanOutcome, SlamTotals,
    UNMAPPED_TREE,
};
pub use replay::{Trajectory, TrajectoryPoint, fit_rigid, replay, rms_distance};
pub use segment::{BeamSpan, RawDetections, ScanSegmenter, SegmentCounts};
pub use unicycle::{UnicycleControl, UnicycleModel};
