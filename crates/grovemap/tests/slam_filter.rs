//! The EKF-SLAM filter against theory: a linear-Gaussian covariance check, chi-square gating,
//! tentative landmarks, and NEES consistency on a simulated orchard over seeded runs.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a panic is a test failure report

use grovemap::slam::{
    EkfSlam, LandmarkId, LandmarkOrigin, MotionModel as _, RangeBearing, SlamConfig, TreeDetection,
    UnicycleControl, UnicycleModel,
};
use grovemap::{
    GroveLayout, NearestTree as _, Point2, Pose2, RegularGrove, TreeId, Vector2, wrap_angle,
};
use nalgebra::{Matrix2, Matrix3, Vector3};
use rand::SeedableRng as _;
use rand_distr::{Distribution as _, Normal};
use statrs::distribution::{ChiSquared, ContinuousCDF as _};

fn model() -> UnicycleModel {
    UnicycleModel::new(0.05, 0.005, 0.05, 0.005, 0.002).unwrap()
}

/// The exact measurement of `m` from `pose` with the sensor at `sensor` in the robot frame.
fn measure(pose: Pose2, sensor: Vector2, m: Point2) -> RangeBearing {
    let s = pose.transform_point(Point2::from(sensor));
    let d = m - s;
    RangeBearing {
        range_m: d.norm(),
        bearing_rad: wrap_angle(d.y.atan2(d.x) - pose.theta_rad),
    }
}

#[test]
fn static_robot_shrinks_the_landmark_covariance_as_the_information_form_says() {
    // Exact pose, one landmark with prior N(truth, I): noise-free measurements keep the mean at
    // the truth, so H is fixed and P_k = (P_0^-1 + k H^T R^-1 H)^-1 exactly.
    let truth = Point2::new(10.0, 0.0);
    let (sd_r, sd_b) = (0.2, 0.02);
    let config = SlamConfig {
        map_new_landmarks: false,
        ..SlamConfig::default()
    };
    let mut slam = EkfSlam::new(model(), config, Pose2::identity(), Matrix3::zeros())
        .unwrap()
        .with_prior_trees([(TreeId(0), truth)], 1.0)
        .unwrap();
    let z = measure(Pose2::identity(), Vector2::zeros(), truth);
    let h = Matrix2::new(1.0, 0.0, 0.0, 1.0 / truth.x); // d(range, bearing)/dm at (10, 0)
    let r_inv = Matrix2::new(1.0 / (sd_r * sd_r), 0.0, 0.0, 1.0 / (sd_b * sd_b));
    let mut prev_trace = f64::INFINITY;
    for k in 1..=25 {
        let report = slam
            .update(&[TreeDetection::new(z, sd_r, sd_b, 0.3)])
            .unwrap();
        assert_eq!(report.matched, 1);
        let expected = (Matrix2::identity() + (k as f64) * h.transpose() * r_inv * h)
            .try_inverse()
            .unwrap();
        let got = slam.landmark(LandmarkId(0)).unwrap().cov;
        assert!(
            (got - expected).norm() < 1e-12 * expected.norm().max(1e-12) + 1e-15,
            "after {k} updates: {got} vs {expected}"
        );
        assert!(got.trace() < prev_trace);
        prev_trace = got.trace();
        assert!((slam.landmark(LandmarkId(0)).unwrap().position - truth).norm() < 1e-12);
        // The exact pose stays exact.
        assert!(slam.pose_covariance().norm() < 1e-15);
    }
    // 1/k: after 25 updates the range-direction variance is sd_r^2 / 25 (the prior adds 1/1).
    let var_x = slam.landmark(LandmarkId(0)).unwrap().cov[(0, 0)];
    assert!((var_x - 1.0 / (1.0 + 25.0 / (sd_r * sd_r))).abs() < 1e-12);
}

#[test]
fn the_gate_rejects_outliers_and_does_not_force_them_onto_a_tree() {
    let tree = Point2::new(10.0, 0.0);
    let (sd_r, sd_b) = (0.1, 0.01);
    let config = SlamConfig {
        confirm_hits: 3,
        ..SlamConfig::default()
    };
    let mut slam = EkfSlam::new(model(), config, Pose2::identity(), Matrix3::zeros())
        .unwrap()
        .with_prior_trees([(TreeId(0), tree)], 0.05)
        .unwrap();
    // The innovation covariance is about diag(0.05^2 + 0.1^2, (0.05/10)^2 + 0.01^2).
    let s_r = (0.05f64.powi(2) + sd_r * sd_r).sqrt();
    let good = RangeBearing {
        range_m: 10.0 + 1.0 * s_r,
        bearing_rad: 0.0,
    };
    let outlier = RangeBearing {
        range_m: 10.0 + 6.0 * s_r, // d^2 = 36, beyond the 99% gate and the new-landmark gate
        bearing_rad: 0.0,
    };
    let ambiguous = RangeBearing {
        range_m: 10.0 + 4.0 * s_r, // d^2 = 16: outside the gate, inside the new-landmark gate
        bearing_rad: 0.0,
    };
    let d = |z| TreeDetection::new(z, sd_r, sd_b, 0.3);
    let (_, d2) = slam.nearest_landmark(&d(outlier)).unwrap();
    assert!((d2 - 36.0).abs() < 1e-6, "{d2}");
    let report = slam.update(&[d(outlier)]).unwrap();
    assert_eq!(
        (report.matched, report.tentative, report.new_landmarks),
        (0, 1, 0)
    );
    assert_eq!(slam.landmark(LandmarkId(0)).unwrap().position, tree); // untouched
    let report = slam.update(&[d(ambiguous)]).unwrap();
    assert_eq!((report.matched, report.ambiguous), (0, 1));
    let report = slam.update(&[d(good)]).unwrap();
    assert_eq!(report.matched, 1);
    // The outlier seen twice more becomes a landmark of its own: never merged into the tree.
    let outlier_now = RangeBearing {
        range_m: 10.0 + 0.6 + 0.01,
        bearing_rad: 0.0,
    };
    slam.update(&[d(outlier_now)]).unwrap();
    let report = slam.update(&[d(outlier_now)]).unwrap();
    assert_eq!(report.new_landmarks, 1);
    assert_eq!(slam.landmark_count(), 2);
    let new = slam.landmark(LandmarkId(1)).unwrap();
    assert!(matches!(new.origin, LandmarkOrigin::Mapped { .. }));
    assert!((new.position.x - 10.61).abs() < 0.05, "{:?}", new.position);
    // Two detections, one landmark: only one may take it.
    let report = slam
        .update(&[d(measure(Pose2::identity(), Vector2::zeros(), tree)); 2])
        .unwrap();
    assert_eq!(report.matched, 1);
}

#[test]
fn a_tentative_landmark_not_seen_again_is_forgotten() {
    let config = SlamConfig {
        confirm_hits: 2,
        candidate_timeout_scans: 3,
        ..SlamConfig::default()
    };
    let mut slam = EkfSlam::new(model(), config, Pose2::identity(), Matrix3::zeros()).unwrap();
    let z = RangeBearing {
        range_m: 5.0,
        bearing_rad: 0.3,
    };
    slam.update(&[TreeDetection::new(z, 0.1, 0.01, 0.3)])
        .unwrap();
    assert_eq!(slam.tentative_count(), 1);
    for _ in 0..4 {
        slam.update(&[]).unwrap();
    }
    assert_eq!(slam.tentative_count(), 0);
    slam.update(&[TreeDetection::new(z, 0.1, 0.01, 0.3)])
        .unwrap();
    assert_eq!(slam.landmark_count(), 0); // a fresh candidate, not a confirmation
}

/// One simulated run: a robot drives the alley between rows 1 and 2 of a regular grove whose
/// trees are off their nominal places by N(0, sd_tree^2); returns the pose NEES at each scan.
fn nees_run(seed: u64) -> Vec<f64> {
    let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(seed);
    let unit = Normal::new(0.0, 1.0).unwrap();
    let sd_tree = 0.1;
    let grove = RegularGrove::new(GroveLayout {
        trunk_radius_m: 0.15,
        ..GroveLayout::paper(4, 12)
    })
    .unwrap();
    let truth_trees: Vec<(TreeId, Point2)> = (0..grove.place_count() as u32)
        .map(|i| {
            let p = grove.tree_position(TreeId(i)).unwrap();
            (
                TreeId(i),
                Point2::new(
                    p.x + sd_tree * unit.sample(&mut rng),
                    p.y + sd_tree * unit.sample(&mut rng),
                ),
            )
        })
        .collect();
    let sensor = Vector2::new(0.3, 0.0);
    let (sd_r, sd_b) = (0.05, 0.01);
    let config = SlamConfig {
        sensor_m: sensor,
        map_new_landmarks: false,
        max_range_m: 12.0,
        ..SlamConfig::default()
    };
    let model = model();
    let start = Pose2::new(-2.0, 9.0, 0.0);
    let mut slam = EkfSlam::new(model, config, start, Matrix3::zeros())
        .unwrap()
        .with_regular_grove(&grove, sd_tree)
        .unwrap();
    let mut truth = start;
    let dt = 0.1;
    let mut nees = Vec::new();
    for step in 0..450 {
        // A gentle weave so the heading is exercised.
        let u = UnicycleControl {
            speed_mps: 1.0,
            yaw_rate_radps: 0.05 * (0.02 * step as f64).sin(),
        };
        let (ds, dphi) = (u.speed_mps * dt, u.yaw_rate_radps * dt);
        let (sd_s, sd_phi) = model.increment_sd(ds, dphi, dt);
        // The truth moves by the noisy increments; the filter is given the commanded ones.
        let true_u = UnicycleControl::from_increment(
            ds + sd_s * unit.sample(&mut rng),
            dphi + sd_phi * unit.sample(&mut rng),
            dt,
        );
        truth = model.predict(truth, &true_u, dt).pose;
        slam.predict(&u, dt).unwrap();
        if step % 5 == 4 {
            let dets: Vec<TreeDetection> = truth_trees
                .iter()
                .filter_map(|&(_, m)| {
                    let z = measure(truth, sensor, m);
                    (z.range_m < 10.0 && z.bearing_rad.abs() < 1.4).then(|| {
                        TreeDetection::new(
                            RangeBearing {
                                range_m: z.range_m + sd_r * unit.sample(&mut rng),
                                bearing_rad: z.bearing_rad + sd_b * unit.sample(&mut rng),
                            },
                            sd_r,
                            sd_b,
                            0.3,
                        )
                    })
                })
                .collect();
            slam.update(&dets).unwrap();
            let est = slam.pose();
            let e = Vector3::new(
                est.x_m - truth.x_m,
                est.y_m - truth.y_m,
                wrap_angle(est.theta_rad - truth.theta_rad),
            );
            let p_inv = slam.pose_covariance().try_inverse().unwrap();
            nees.push((e.transpose() * p_inv * e)[(0, 0)]);
        }
    }
    nees
}

#[test]
fn pose_nees_stays_within_chi_square_bounds_over_seeded_runs() {
    // M independent runs; at scan k the pose NEES of a consistent filter is chi-square with 3
    // degrees of freedom, so the run average at k times M is chi-square with 3M (Bar-Shalom, Li
    // and Kirubarajan, Section 5.4). Two tests, each at a family-wise 1e-3:
    // (a) every scan's run average lies in the chi2(3M)/M interval at 1e-3 / scans two-sided
    //     (Bonferroni over the scans; the runs are independent at each scan, the scans not);
    // (b) each run's time-averaged NEES is one independent draw whose mean is 3: Student's t
    //     on the M of them, two-sided at 1e-3. It has the power (a) lacks: a filter that is
    //     30 % overconfident moves the mean to about 3.9, several standard errors away.
    let runs: u64 = std::env::var("GROVEMAP_NEES_RUNS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(40);
    let per_run: Vec<Vec<f64>> = (0..runs).map(|s| nees_run(1000 + s)).collect();
    let scans = per_run[0].len();
    let m = runs as f64;
    let chi = ChiSquared::new(3.0 * m).unwrap();
    let level = 1e-3 / scans as f64;
    let (lo, hi) = (
        chi.inverse_cdf(level / 2.0) / m,
        chi.inverse_cdf(1.0 - level / 2.0) / m,
    );
    let avg: Vec<f64> = (0..scans)
        .map(|k| per_run.iter().map(|r| r[k]).sum::<f64>() / m)
        .collect();
    let outside: Vec<(usize, f64)> = avg
        .iter()
        .copied()
        .enumerate()
        .filter(|&(_, a)| a < lo || a > hi)
        .collect();
    let run_means: Vec<f64> = per_run
        .iter()
        .map(|r| r.iter().sum::<f64>() / r.len() as f64)
        .collect();
    let mean = run_means.iter().sum::<f64>() / m;
    let sd = (run_means.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (m - 1.0)).sqrt();
    let t = (mean - 3.0) / (sd / m.sqrt());
    let t_crit = statrs::distribution::StudentsT::new(0.0, 1.0, m - 1.0)
        .unwrap()
        .inverse_cdf(1.0 - 5e-4);
    eprintln!(
        "{runs} runs x {scans} scans: per-scan interval [{lo:.3}, {hi:.3}], {} outside; \
         time-averaged NEES {mean:.3} (sd over runs {sd:.3}), t {t:.2} (critical {t_crit:.2})",
        outside.len()
    );
    assert!(
        outside.is_empty(),
        "scans outside [{lo:.3}, {hi:.3}]: {outside:?}"
    );
    assert!(
        t.abs() < t_crit,
        "time-averaged NEES {mean:.3} over {runs} runs: t = {t:.2}, beyond {t_crit:.2}"
    );
}

#[test]
fn a_prior_map_beyond_the_landmark_limit_is_refused_before_memory_is_taken() {
    let config = SlamConfig {
        max_landmarks: 10,
        ..SlamConfig::default()
    };
    let trees = |n: u32| (0..n).map(|i| (TreeId(i), Point2::new(f64::from(i), 0.0)));
    let filter = || EkfSlam::new(model(), config, Pose2::identity(), Matrix3::zeros()).unwrap();
    assert_eq!(
        filter()
            .with_prior_trees(trees(10), 0.1)
            .unwrap()
            .landmarks()
            .count(),
        10
    );
    let e = filter().with_prior_trees(trees(11), 0.1).unwrap_err();
    assert_eq!(
        e,
        grovemap::Error::TooManyLandmarks {
            trees: 11,
            limit: 10
        }
    );
    assert!(e.to_string().contains("without SLAM"), "{e}");
    // The default limit refuses a 100 x 100 orchard (a 20003-wide covariance, 3 GiB) at once.
    let e = EkfSlam::new(
        model(),
        SlamConfig::default(),
        Pose2::identity(),
        Matrix3::zeros(),
    )
    .unwrap()
    .with_prior_trees(trees(10_000), 0.1)
    .unwrap_err();
    assert!(e.to_string().contains("3052 MiB"), "{e}");
}
