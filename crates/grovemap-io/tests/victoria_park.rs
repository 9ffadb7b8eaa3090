//! The first 150 s of ACFR's Victoria Park run: SLAM must track GPS better than dead reckoning.
//!
//! Reads the shared dataset directly (`victoria-park` of the shared data sets, see
//! `common::shared_data`); skips with a message when it is absent. The window covers the GPS gap
//! from 82 s to 120 s, during which dead reckoning drifts away by tens of metres.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a panic is a test failure report

mod common;

use common::shared_data;
use grovemap::Point2;
use grovemap::slam::{
    AckermannGeometry, AckermannModel, EkfSlam, SlamConfig, replay, rms_distance,
};
use grovemap_io::victoria::{START_POSE, read_victoria_park, valid_gps_fixes};
use nalgebra::Matrix3;

#[test]
fn slam_beats_dead_reckoning_on_the_first_150_seconds() {
    let Some(dir) = shared_data("victoria-park/tree_detections.dat") else {
        return;
    };
    let dir = dir.parent().unwrap();
    let data = read_victoria_park(dir).unwrap();
    assert_eq!(data.dead_reckoning.len(), 61945);
    assert_eq!(data.scans.len(), 7230); // distinct scan times with a tree (README)
    assert_eq!(
        data.scans.iter().map(|s| s.trees.len()).sum::<usize>(),
        52974
    );
    assert_eq!(data.gps.len(), 4466);
    let horizon_s = 150.0;
    let controls: Vec<_> = data
        .controls()
        .into_iter()
        .filter(|c| c.0 <= horizon_s)
        .collect();
    let scans: Vec<_> = data
        .detections(0.5, 1.5f64.to_radians())
        .into_iter()
        .filter(|s| s.0 <= horizon_s)
        .collect();
    let geometry = AckermannGeometry::VICTORIA_PARK;
    let model = AckermannModel::new(geometry, 0.05, 0.3, 3f64.to_radians(), 0.025).unwrap();
    let config = SlamConfig {
        sensor_m: geometry.laser_mount().position().coords,
        ..SlamConfig::default()
    };
    let mut dr = EkfSlam::new(model, config, START_POSE, Matrix3::zeros()).unwrap();
    let dr_traj = replay(&mut dr, &controls, &[], |_, _| {}).unwrap();
    let mut slam = EkfSlam::new(model, config, START_POSE, Matrix3::zeros()).unwrap();
    let slam_traj = replay(&mut slam, &controls, &scans, |_, _| {}).unwrap();
    let gps: Vec<(f64, Point2)> = valid_gps_fixes(&data.gps, 8.0)
        .iter()
        .map(|f| (f.t_s, Point2::new(f.east_m, f.north_m)))
        .collect();
    let dr_rms = rms_distance(&dr_traj.pair_with(&gps)).unwrap();
    let slam_rms = rms_distance(&slam_traj.pair_with(&gps)).unwrap();
    eprintln!(
        "first {horizon_s} s: dead reckoning RMS {dr_rms:.2} m, SLAM RMS {slam_rms:.2} m, {} landmarks",
        slam.landmark_count()
    );
    assert!(
        slam_rms < dr_rms,
        "SLAM {slam_rms} m vs dead reckoning {dr_rms} m"
    );
    assert!(slam_rms < 8.0, "SLAM RMS {slam_rms} m");
    assert!(slam.landmark_count() > 20);
}
