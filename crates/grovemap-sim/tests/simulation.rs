//! The simulator end to end: determinism, independence of random streams, odometry drift,
//! workers' pauses, the casual worker's window, laser ranges and their noise, scenarios.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use grovemap::{NearestTree as _, Point2, Pose2, ScanPoints};
use grovemap_sim::{
    AgentKind, Circle, CircleGrid, Laser, LaserConfig, Odometry, OdometryConfig, RobotConfig,
    Scenario, SeedTree, Simulation, Unicycle, World,
};

fn frames(scenario: &Scenario, n: usize) -> Vec<grovemap_sim::SimFrame> {
    let mut sim = Simulation::new(scenario).unwrap();
    (0..n).map(|_| sim.next_frame()).collect()
}

#[test]
fn same_seed_same_frames_different_seed_different() {
    let s = Scenario::paper_workers();
    let a = frames(&s, 100);
    let b = frames(&s, 100);
    assert_eq!(a, b);
    let other = Scenario {
        seed: s.seed + 1,
        ..s.clone()
    };
    let c = frames(&other, 100);
    assert_ne!(a, c);
    // step() in uneven chunks gives the same frames as next_frame().
    let mut sim = Simulation::new(&s).unwrap();
    let mut d = Vec::new();
    while d.len() < 100 {
        d.extend(sim.step(0.037).unwrap());
    }
    d.truncate(100);
    assert_eq!(a, d);
}

#[test]
fn adding_a_worker_leaves_the_others_and_the_weeds_unchanged() {
    let mut s = Scenario::paper_workers();
    s.weeds.patches = 40;
    s.workers.count = 3;
    let w3 = World::new(&s).unwrap();
    s.workers.count = 4;
    let w4 = World::new(&s).unwrap();
    assert_eq!(w3.weeds(), w4.weeds());
    assert_eq!(w3.grove().trunk_positions(), w4.grove().trunk_positions());
    for t in [0.0, 17.3, 400.0, 2500.0] {
        for i in 0..3 {
            assert_eq!(w3.agents()[i].position_at(t), w4.agents()[i].position_at(t));
        }
    }
}

#[test]
fn odometry_drift_follows_its_model() {
    // Straight runs of d = 100 m at 0.5 m/s, 40 seeds, the default model: distance read
    // (1 + b) long with noise of variance a_t per metre; heading drifting by beta per metre
    // plus a random walk of variance s2 per metre. With theta(s) = beta s + W(s):
    // - lateral error y = int sin(theta) ds ~ int theta ds: mean beta d^2 / 2, variance
    //   s2 d^3 / 3 (the walk's integral);
    // - along-track error x - d = b d - (1 + b) int E[theta^2] / 2 ds + noise: mean
    //   b d - (1 + b) (beta^2 d^3 / 3 + s2 d^2 / 2) / 2, variance about a_t d.
    // Each mean is checked against Student's t with n - 1 degrees of freedom at a two-sided
    // 6e-5 (the sample standard error, not the model's: 4.50 of them at n = 40), and the
    // sample spread against the model's within a factor derived from the chi-square.
    let c = OdometryConfig::default();
    let seeds = SeedTree::new(5);
    let runs = 40;
    let (mut xs, mut ys, mut d) = (Vec::new(), Vec::new(), 0.0);
    for k in 0..runs {
        let mut robot = Unicycle::new(RobotConfig::default(), Pose2::identity()).unwrap();
        let mut odom =
            Odometry::new(c.clone(), Pose2::identity(), seeds.rng("odometry", k)).unwrap();
        while robot.state().pose.x_m < 100.0 {
            let (ds, dth) = robot.step(0.5, 0.0, 0.01);
            odom.integrate(ds, dth);
        }
        let (o, t) = (odom.pose(), robot.state().pose);
        assert!(t.y_m.abs() < 1e-9 && t.theta_rad.abs() < 1e-9, "{t:?}");
        d = t.x_m;
        xs.push(o.x_m - t.x_m);
        ys.push(o.y_m);
    }
    let stats = |v: &[f64]| {
        let m = v.iter().sum::<f64>() / v.len() as f64;
        let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64;
        (m, var.sqrt())
    };
    let (beta, s2, b, at) = (
        c.heading_bias_rad_per_m,
        c.alpha_rot_per_m,
        c.scale_bias,
        c.alpha_trans_m,
    );
    let want_y = (beta * d * d / 2.0, (s2 * d.powi(3) / 3.0).sqrt());
    let want_x = (
        b * d - (1.0 + b) * (beta * beta * d.powi(3) / 3.0 + s2 * d * d / 2.0) / 2.0,
        (at * d).sqrt(),
    );
    let n = runs as f64;
    let chi = statrs::distribution::ChiSquared::new(n - 1.0).unwrap();
    use statrs::distribution::ContinuousCDF as _;
    let t_crit = statrs::distribution::StudentsT::new(0.0, 1.0, n - 1.0)
        .unwrap()
        .inverse_cdf(1.0 - 3e-5);
    let (lo, hi) = (
        (chi.inverse_cdf(5e-4) / (n - 1.0)).sqrt(),
        (chi.inverse_cdf(1.0 - 5e-4) / (n - 1.0)).sqrt(),
    );
    for (what, v, (mean, sd)) in [("along-track", &xs, want_x), ("lateral", &ys, want_y)] {
        let (m, s) = stats(v);
        println!(
            "{what} error after {d:.1} m: mean {m:.4} m (model {mean:.4}), sd {s:.4} m (model {sd:.4})"
        );
        assert!(
            (m - mean).abs() < t_crit * s / n.sqrt(),
            "{what}: mean {m} against the model's {mean} (sd {s})"
        );
        assert!(
            (lo..hi).contains(&(s / sd)),
            "{what}: sd {s} against the model's {sd} (ratio outside [{lo:.2}, {hi:.2}])"
        );
    }
    // Perfect odometry stays exact (up to rounding).
    let mut robot = Unicycle::new(RobotConfig::default(), Pose2::identity()).unwrap();
    let mut odom = Odometry::new(
        OdometryConfig::perfect(),
        Pose2::identity(),
        seeds.rng("odometry", 99),
    )
    .unwrap();
    for i in 0..5000 {
        let (ds, dth) = robot.step(0.5, if i % 700 < 300 { 0.3 } else { -0.2 }, 0.01);
        odom.integrate(ds, dth);
    }
    assert!((odom.pose().position() - robot.state().pose.position()).norm() < 1e-9);
}

#[test]
fn robot_respects_its_limits() {
    let cfg = RobotConfig::default();
    let mut robot = Unicycle::new(cfg.clone(), Pose2::identity()).unwrap();
    let mut prev_v = 0.0;
    for i in 0..1000 {
        let cmd = if i < 500 { (5.0, 10.0) } else { (-5.0, -10.0) };
        robot.step(cmd.0, cmd.1, 0.01);
        let s = robot.state();
        assert!(s.v_mps.abs() <= cfg.max_speed_mps + 1e-12);
        assert!(s.w_rad_s.abs() <= cfg.max_yaw_rate_deg_s.to_radians() + 1e-12);
        assert!((s.v_mps - prev_v).abs() <= cfg.max_accel_mps2 * 0.01 + 1e-12);
        prev_v = s.v_mps;
    }
}

#[test]
fn workers_pause_about_50_s_at_each_tree() {
    let s = Scenario::paper_workers();
    let world = World::new(&s).unwrap();
    let trees = s.grove.trees_per_row as usize;
    for agent in world
        .agents()
        .iter()
        .filter(|a| a.kind() == AgentKind::Worker)
    {
        let period = agent.route().period_s();
        // Sample one period at 0.1 s and measure the paused runs.
        let dt = 0.1;
        let n = (period / dt).ceil() as usize;
        let mut runs = Vec::new();
        let mut run = 0usize;
        let mut run_start = None;
        for i in 0..2 * n {
            let t = 1000.0 + i as f64 * dt;
            if agent.is_paused_at(t) {
                run += 1;
                let p = agent.position_at(t).unwrap();
                let p0 = *run_start.get_or_insert(p);
                assert_eq!(p, p0, "a pausing worker stands still");
            } else if run > 0 {
                runs.push((run as f64 * dt, run_start.unwrap()));
                run = 0;
                run_start = None;
            }
        }
        // Drop the first run (it may have started before the window).
        let full: Vec<_> = runs.iter().skip(1).collect();
        assert!(full.len() >= 2 * trees, "{} pauses", full.len());
        for (len, p) in &full {
            // Pauses at the start/end of the loop merge with nothing: all are 50 s.
            assert!((len - 50.0).abs() <= 0.2 + 1e-9, "pause of {len} s");
            // Next to a tree: within the lane offset plus a few noise sd.
            let near = world.grove().truth().nearest_tree(*p).unwrap();
            assert!(
                near.distance_m < 1.2 + 1.5,
                "pause {:.2} m from a tree",
                near.distance_m
            );
        }
        // Walking speed between pauses: the route length over the walking time.
        let walking_s = period - 2.0 * trees as f64 * 50.0;
        let speed = agent.route().length_m() / walking_s;
        assert!((speed - 1.2).abs() < 1e-9);
    }
}

#[test]
fn the_casual_worker_appears_only_in_its_window() {
    let world = World::new(&Scenario::paper_workers()).unwrap();
    let casual: Vec<_> = world
        .agents()
        .iter()
        .filter(|a| a.kind() == AgentKind::CasualWorker)
        .collect();
    assert_eq!(casual.len(), 1);
    let c = casual[0];
    let (t0, t1) = c.presence_window_s().unwrap();
    assert_eq!(t0, 0.0);
    assert!(t1 > 30.0 && t1 < 120.0, "window end {t1}");
    assert!(c.position_at(t0 - 0.1).is_none());
    assert!(c.position_at(0.5 * (t0 + t1)).is_some());
    assert!(c.position_at(t1 + 0.1).is_none());
    assert!(c.position_at(10_000.0).is_none());
    // In the ground truth too, and every other worker is always present.
    let n = world.agents().len();
    assert_eq!(world.agent_positions_at(10.0).len(), n);
    assert_eq!(world.agent_positions_at(t1 + 1.0).len(), n - 1);
    // The robot sees it: some beam of the first 40 s of scans ends on the casual worker.
    let mut sim = Simulation::new(&Scenario::paper_workers()).unwrap();
    let ci = world
        .agents()
        .iter()
        .position(|a| a.kind() == AgentKind::CasualWorker)
        .unwrap();
    let mut seen = 0;
    while sim.time_s() < 40.0 {
        let f = sim.next_frame();
        let p = world.agents()[ci].position_at(f.t_s).unwrap();
        for (i, &r) in f.ranges_m.iter().enumerate() {
            if f64::from(r) < 29.9 {
                let q = sim
                    .laser()
                    .beam_point(f.true_pose, i, f64::from(r))
                    .unwrap();
                if ((q - p).norm() - 0.25).abs() < 0.05 {
                    seen += 1;
                }
            }
        }
    }
    assert!(seen > 20, "casual worker seen by {seen} beams");
}

#[test]
fn ranges_respect_limits_and_noise_statistics() {
    let laser = Laser::new(LaserConfig::default()).unwrap();
    assert_eq!(laser.beam_count(), 181);
    let half = Laser::new(LaserConfig {
        resolution_deg: 0.5,
        ..LaserConfig::default()
    })
    .unwrap();
    assert_eq!(half.beam_count(), 361);
    let world = World::new(&Scenario::paper_weeds()).unwrap();
    let pose = Pose2::new(12.0, 27.0, 0.2);
    let mut truth = Vec::new();
    laser.cast_true_into(pose, world.static_grid(), &[], &mut truth);
    let hits: Vec<usize> = (0..truth.len()).filter(|&i| truth[i] < 30.0).collect();
    assert!(hits.len() > 50, "{} hits", hits.len());
    let mut rng = SeedTree::new(11).rng("laser", 0);
    let mut noisy = Vec::new();
    let sd = laser.config().range_noise_sd_m;
    let (mut n, mut s1, mut s2) = (0.0, 0.0, 0.0);
    for _ in 0..200 {
        laser.add_noise_into(&truth, &mut rng, &mut noisy);
        for (i, &r) in noisy.iter().enumerate() {
            assert!((0.05..=30.0).contains(&f64::from(r)), "range {r}");
            if truth[i] >= 30.0 {
                assert_eq!(r, 30.0);
            } else if truth[i] < 29.9 {
                let e = f64::from(r) - truth[i];
                n += 1.0;
                s1 += e;
                s2 += e * e;
            }
        }
    }
    let mean = s1 / n;
    let var = s2 / n - mean * mean;
    // f32 rounding adds < 2e-6 m; tolerances are 5 standard errors.
    assert!(mean.abs() < 5.0 * sd / n.sqrt() + 2e-6, "mean {mean}");
    let se_var = sd * sd * (2.0 / n).sqrt();
    assert!(
        (var - sd * sd).abs() < 5.0 * se_var + 1e-10,
        "sd {}",
        var.sqrt()
    );
}

#[test]
fn noiseless_ranges_project_onto_circles_through_the_core_geometry() {
    // The laser's bearings follow the paper convention of ScanGeometry::paper_uniform.
    let c = Circle::new(Point2::new(5.0, 1.0), 0.3);
    let grid = CircleGrid::new(vec![c], 1.0).unwrap();
    let laser = Laser::new(LaserConfig {
        range_noise_sd_m: 0.0,
        ..LaserConfig::default()
    })
    .unwrap();
    let pose = Pose2::new(0.5, 2.0, -0.4);
    let mut truth = Vec::new();
    laser.cast_true_into(pose, &grid, &[], &mut truth);
    let ranges: Vec<f64> = truth.clone();
    let mut pts = ScanPoints::default();
    laser
        .geometry()
        .project_into(&ranges, pose, &mut pts)
        .unwrap();
    assert!(!pts.points().is_empty());
    for bp in pts.points() {
        assert!(((bp.p_world - c.center).norm() - c.radius_m).abs() < 1e-9);
    }
    // Beam 0 is the right: a circle to the robot's right is hit by low-index beams only.
    let right = Circle::new(pose.transform_point(Point2::new(0.16, -4.0)), 0.5);
    let grid = CircleGrid::new(vec![right], 1.0).unwrap();
    laser.cast_true_into(pose, &grid, &[], &mut truth);
    let hit: Vec<usize> = (0..truth.len()).filter(|&i| truth[i] < 30.0).collect();
    assert!(!hit.is_empty() && hit.iter().all(|&i| i < 20), "{hit:?}");
}

#[test]
fn the_robot_follows_the_eight_without_touching_a_tree() {
    let s = Scenario::paper_weeds();
    let mut sim = Simulation::new(&s).unwrap();
    let trunk = s.grove.trunk_radius_m;
    let mut max_off_path: f64 = 0.0;
    let path_pts: Vec<Point2> = (0..4000)
        .map(|i| {
            sim.path()
                .point_at(sim.path().length_m() * f64::from(i) / 4000.0)
        })
        .collect();
    while !sim.finished() && sim.time_s() < 2000.0 {
        let f = sim.next_frame();
        let p = f.true_pose.position();
        let near = sim.world().grove().truth().nearest_tree(p).unwrap();
        assert!(near.distance_m > trunk + 0.5, "robot at {p:?} near a tree");
        let d = path_pts
            .iter()
            .map(|q| (q - p).norm())
            .fold(f64::INFINITY, f64::min);
        max_off_path = max_off_path.max(d);
    }
    println!(
        "eight lap: {:.0} m in {:.0} s, max distance from the path {max_off_path:.2} m",
        sim.path().length_m(),
        sim.time_s()
    );
    assert!(sim.finished(), "lap not finished by {} s", sim.time_s());
    assert!(max_off_path < 1.5, "{max_off_path}");
}

#[test]
fn scenarios_parse_round_trip_and_reject_unknown_fields() {
    for s in [
        Scenario::paper_weeds(),
        Scenario::paper_workers(),
        Scenario::trial(),
    ] {
        let text = s.to_toml_string().unwrap();
        assert_eq!(Scenario::from_toml_str(&text).unwrap(), s, "{text}");
        Simulation::new(&s).unwrap();
    }
    let e = Scenario::from_toml_str("[laser]\nrange_max = 30.0").unwrap_err();
    assert!(e.to_string().contains("range_max"), "{e}");
    let e = Scenario::from_toml_str("seed = \"x\"").unwrap_err();
    assert!(e.to_string().contains("seed"), "{e}");
    let e = Scenario::from_toml_str("[path]\nkind = \"circle\"").unwrap_err();
    assert!(e.to_string().contains("circle"), "{e}");
    // Values are checked when the simulation is built, naming the field.
    let bad = Scenario::from_toml_str("[laser]\nresolution_deg = 0.7").unwrap();
    let e = Simulation::new(&bad).unwrap_err();
    assert!(e.to_string().contains("laser.resolution_deg"), "{e}");
}

#[test]
fn weed_truth_is_normalised() {
    let world = World::new(&Scenario::paper_weeds()).unwrap();
    let weeds = world.weeds();
    assert_eq!(weeds.patches().len(), 150);
    let area = world.grove().area().expanded(3.0, 3.0).unwrap();
    let (nx, ny) = (160, 160);
    let grid = weeds.true_density_grid(area, nx, ny, 3);
    let cell = area.area() / (nx * ny) as f64;
    let total: f64 = grid.iter().sum::<f64>() * cell;
    assert!((total - 1.0).abs() < 0.03, "integral {total}");
    // Patches avoid the trunks (so the classifier sees them as out-of-structure objects).
    for p in weeds.patches() {
        let near = world.grove().truth().nearest_tree(p.center).unwrap();
        assert!(near.distance_m - p.radius_m > 0.15 + 0.5);
    }
}

#[test]
fn a_command_that_is_not_finite_is_refused_and_advances_nothing() {
    let mut sim = Simulation::new(&Scenario::paper_weeds()).unwrap();
    for _ in 0..20 {
        sim.tick_commanded(0.3, 0.1).unwrap();
    }
    let (pose, t) = (sim.true_pose(), sim.time_s());
    for (v, w) in [
        (f64::NAN, 0.0),
        (0.3, f64::INFINITY),
        (f64::NEG_INFINITY, 0.0),
    ] {
        let err = sim.tick_commanded(v, w).unwrap_err();
        assert!(err.to_string().contains("commanded"), "{err}");
        assert_eq!((sim.true_pose(), sim.time_s()), (pose, t));
    }
    sim.tick_commanded(0.3, 0.1).unwrap();
    assert!(sim.true_pose().is_finite() && sim.time_s() > t);
}

/// The odometry's published covariance is the spread of its pose over seeds: R runs of one
/// true motion (20 m straight, a quarter turn of 5 m radius, 10 m straight), each with its
/// own noise. About the runs' mean (the biases move every run alike), the sample variance of
/// each of x, y and theta, times (R - 1) over the propagated variance, is chi-square with
/// R - 1 degrees of freedom to first order (the noise is small: 1 cm per metre); two-sided
/// 1e-3 for each of the three (Bonferroni). And the correlation of x and y with theta, which
/// the propagation alone gives, within 3.3 / sqrt(R) (Fisher) of the sample's.
#[test]
fn the_odometry_covariance_is_the_spread_of_its_pose_over_seeds() {
    use nalgebra::{Matrix3, Vector3};
    use statrs::distribution::{ChiSquared, ContinuousCDF as _};
    let runs = 1000usize;
    let seeds = SeedTree::new(77);
    let dt = 0.01;
    let mut motion: Vec<(f64, f64)> = Vec::new();
    let v = 0.5;
    motion.extend(std::iter::repeat_n((v * dt, 0.0), 4000));
    motion.extend(std::iter::repeat_n(
        (v * dt, v * dt / 5.0),
        (std::f64::consts::FRAC_PI_2 / (v * dt / 5.0)).round() as usize,
    ));
    motion.extend(std::iter::repeat_n((v * dt, 0.0), 2000));
    let (mut poses, mut covs) = (Vec::new(), Vec::new());
    for k in 0..runs {
        let mut odom = Odometry::new(
            OdometryConfig::default(),
            Pose2::identity(),
            seeds.rng("odometry", k as u64),
        )
        .unwrap();
        for &(ds, dth) in &motion {
            odom.integrate(ds, dth);
        }
        let p = odom.pose();
        poses.push(Vector3::new(p.x_m, p.y_m, p.theta_rad));
        covs.push(odom.covariance());
    }
    let n = runs as f64;
    let mean = poses.iter().sum::<Vector3<f64>>() / n;
    let sample = poses
        .iter()
        .map(|p| (p - mean) * (p - mean).transpose())
        .sum::<Matrix3<f64>>()
        / (n - 1.0);
    let model = covs.iter().sum::<Matrix3<f64>>() / n;
    let chi = ChiSquared::new(n - 1.0).unwrap();
    let (lo, hi) = (
        chi.inverse_cdf(1e-3 / 6.0),
        chi.inverse_cdf(1.0 - 1e-3 / 6.0),
    );
    for (i, name) in ["x", "y", "theta"].iter().enumerate() {
        let stat = (n - 1.0) * sample[(i, i)] / model[(i, i)];
        eprintln!(
            "{name}: sample sd {:.4}, propagated {:.4}",
            sample[(i, i)].sqrt(),
            model[(i, i)].sqrt()
        );
        assert!(
            (lo..hi).contains(&stat),
            "{name}: chi-square {stat:.1} outside [{lo:.1}, {hi:.1}]"
        );
    }
    for i in 0..2 {
        let corr = |m: &Matrix3<f64>| m[(i, 2)] / (m[(i, i)] * m[(2, 2)]).sqrt();
        let (s, m) = (corr(&sample), corr(&model));
        eprintln!("corr({i}, theta): sample {s:.3}, propagated {m:.3}");
        assert!(
            (s.atanh() - m.atanh()).abs() < 3.3 / (n - 3.0).sqrt(),
            "corr {i}: {s} vs {m}"
        );
    }
}
