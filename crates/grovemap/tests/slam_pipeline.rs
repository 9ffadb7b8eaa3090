//! The paper's Fig. 4 loop on a simulated grove: classify a ray-cast scan with the predicted
//! pose, detect trunks, update the EKF-SLAM started from the regular map, re-classify with the
//! corrected pose and store the out-of-structure points.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a panic is a test failure report

use grovemap::slam::{
    EkfSlam, MotionModel as _, SlamConfig, TreeDetector, UnicycleControl, UnicycleModel,
};
use grovemap::{
    ClassifiedScan, GroveLayout, NearestTree as _, ObjectClassifier, ObservationStore, Point2,
    Pose2, RegularGrove, ScanGeometry, TreeId, Vector2,
};
use nalgebra::Matrix3;
use rand::SeedableRng as _;
use rand_distr::{Distribution as _, Normal};

const TRUNK_RADIUS_M: f64 = 0.15;

/// Ranges of a scan of circles (trunks and a worker) from `pose`; NaN where nothing is hit.
fn ray_cast(geometry: &ScanGeometry, pose: Pose2, circles: &[(Point2, f64)], out: &mut Vec<f64>) {
    out.clear();
    let sensor = pose.compose(&geometry.mount());
    for beam in 0..geometry.beam_count() {
        let a = sensor.theta_rad + geometry.beam_angle_robot_rad(beam).unwrap();
        let u = Vector2::new(a.cos(), a.sin());
        let mut best = f64::NAN;
        for (c, r) in circles {
            let oc = c - sensor.position();
            let b = oc.dot(&u);
            let disc = b * b - (oc.norm_squared() - r * r);
            if disc >= 0.0 {
                let t = b - disc.sqrt();
                if t > 0.0 && (best.is_nan() || t < best) {
                    best = t;
                }
            }
        }
        out.push(if best < geometry.range_max_m() {
            best
        } else {
            f64::NAN
        });
    }
}

#[test]
fn corrected_poses_beat_dead_reckoning_and_place_the_worker() {
    let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(11);
    let unit = Normal::new(0.0, 1.0).unwrap();
    // The regular map the robot knows, and the real grove: every tree up to 0.2 m off.
    let nominal = RegularGrove::new(GroveLayout {
        trunk_radius_m: TRUNK_RADIUS_M,
        ..GroveLayout::paper(4, 14)
    })
    .unwrap();
    let corrections: Vec<Vector2> = (0..nominal.place_count())
        .map(|_| Vector2::new(0.07 * unit.sample(&mut rng), 0.07 * unit.sample(&mut rng)))
        .map(|v| {
            if v.norm() > 0.2 {
                v * (0.2 / v.norm())
            } else {
                v
            }
        })
        .collect();
    let real = nominal.clone().with_corrections(&corrections).unwrap();
    let worker = Point2::new(24.0, 10.5);
    let mut circles: Vec<(Point2, f64)> = (0..real.place_count() as u32)
        .map(|i| (real.tree_position(TreeId(i)).unwrap(), TRUNK_RADIUS_M))
        .collect();
    circles.push((worker, 0.25));

    let geometry = ScanGeometry::paper_uniform(
        0.0,
        1f64.to_radians(),
        181,
        0.2,
        15.0,
        Pose2::new(0.4, 0.0, 0.0),
    )
    .unwrap();
    let model = UnicycleModel::new(0.03, 0.002, 0.05, 0.01, 0.001).unwrap();
    let config = SlamConfig {
        sensor_m: geometry.mount().position().coords,
        map_new_landmarks: false,
        max_range_m: 15.0,
        ..SlamConfig::default()
    };
    let start = Pose2::new(-3.0, 9.0, 0.0);
    // "Initialised with the regular map and the exact initial pose": prior sd from the grove's
    // correction bound (zero here, so the 0.1 m floor).
    let mut slam = EkfSlam::new(model, config, start, Matrix3::zeros())
        .unwrap()
        .with_regular_grove(&nominal, 0.1)
        .unwrap();
    let mut dead_reckoning = start;
    let detector = TreeDetector::new(TRUNK_RADIUS_M, 0.03, 0.01).unwrap();
    let classifier = ObjectClassifier::new(0.5).unwrap();
    let mut store = ObservationStore::builder()
        .quota(5000)
        .seed(1)
        .build()
        .unwrap();

    let mut truth = start;
    let (dt, mut ranges, mut scan, mut detections) =
        (0.1, Vec::new(), ClassifiedScan::default(), Vec::new());
    let mut worker_hits = Vec::new();
    for step in 0..500 {
        let u = UnicycleControl {
            speed_mps: 1.0,
            yaw_rate_radps: 0.0,
        };
        let (sd_s, sd_phi) = model.increment_sd(u.speed_mps * dt, 0.0, dt);
        let moved = UnicycleControl::from_increment(
            u.speed_mps * dt + sd_s * unit.sample(&mut rng),
            sd_phi * unit.sample(&mut rng),
            dt,
        );
        truth = model.predict(truth, &moved, dt).pose;
        dead_reckoning = model.predict(dead_reckoning, &u, dt).pose;
        slam.predict(&u, dt).unwrap();
        if step % 2 == 1 {
            ray_cast(&geometry, truth, &circles, &mut ranges);
            for r in ranges.iter_mut().filter(|r| r.is_finite()) {
                *r += 0.01 * unit.sample(&mut rng);
            }
            let t = step as f64 * dt;
            // 1-3: classify with the predicted pose, detect the trunks, update.
            classifier
                .classify_into(&geometry, &ranges, t, slam.pose(), &nominal, &mut scan)
                .unwrap();
            detections.clear();
            detector.detect_into(&geometry, scan.trees(), &mut detections);
            let report = slam.update(&detections).unwrap();
            // 4: the out-of-structure points, placed with the corrected pose.
            classifier
                .classify_into(&geometry, &ranges, t, report.pose, &nominal, &mut scan)
                .unwrap();
            store.insert_batch(scan.objects());
            worker_hits.extend(
                scan.objects()
                    .iter()
                    .filter(|o| (o.position - worker).norm() < 1.0)
                    .map(|o| o.position),
            );
        }
    }
    let slam_err = (slam.pose().position() - truth.position()).norm();
    let dr_err = (dead_reckoning.position() - truth.position()).norm();
    // The final position error against the filter's own covariance: e^T P^-1 e of a
    // consistent filter is chi-square with 2 degrees of freedom (13.8 at 1e-3). With trunk
    // detections from ray-cast arcs this failed until 2026-12-25 (54.7, error 0.09 m): one-
    // and two-hit trunks were read a radius long (hits plus R) and one-hit ones claimed the
    // stated noise. Now 5.5 (error 0.03 m). The pipeline's purpose is asserted too: SLAM
    // better than dead reckoning.
    let e = slam.pose().position() - truth.position();
    let p = slam.pose_covariance();
    let pxy = nalgebra::Matrix2::new(p[(0, 0)], p[(0, 1)], p[(1, 0)], p[(1, 1)]);
    let nees = (e.transpose() * pxy.try_inverse().unwrap() * e)[(0, 0)];
    let limit = statrs::distribution::ChiSquared::new(2.0)
        .map(|c| statrs::distribution::ContinuousCDF::inverse_cdf(&c, 1.0 - 1e-3))
        .unwrap();
    eprintln!(
        "after 50 m: SLAM error {slam_err:.3} m (NEES {nees:.2}, limit {limit:.1}), dead reckoning {dr_err:.3} m"
    );
    assert!(nees < limit, "SLAM error {e:?}: NEES {nees} >= {limit}");
    assert!(
        slam_err < dr_err,
        "SLAM {slam_err} m vs dead reckoning {dr_err} m"
    );
    // The worker's returns lie on the near side of a 0.25 m circle around it.
    assert!(worker_hits.len() > 20);
    let mean = worker_hits
        .iter()
        .fold(Vector2::zeros(), |a, p| a + p.coords)
        / worker_hits.len() as f64;
    assert!(
        (Point2::from(mean) - worker).norm() < 0.4,
        "worker at {mean:?}"
    );
    assert!(store.len() >= worker_hits.len());
}
