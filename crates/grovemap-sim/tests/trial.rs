//! The Section 7 closed-loop trial as `grovemap simulate trial` runs it (500 s): no collision,
//! the clearance margins the design keeps, slower in the high-traffic zones than elsewhere,
//! and still moving at the stool once the map knows it; plus the recorded-pedestrian fitting
//! and the body clearance geometry.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a panic is a test failure report

use grovemap::nav::Footprint;
use grovemap::{Point2, Pose2};
use grovemap_sim::Circle;
use grovemap_sim::trial::{RecordedTrack, TrialConfig, TrialRun, Zone};

/// The smaller of the two margins the safety stop keeps (see the first test): beside the body,
/// `stop_half_width - width / 2`, and before its front face, `safety_m - length / 2`.
fn design_margin_m(config: &TrialConfig) -> f64 {
    let imp = config.nav.impedance;
    let body = config.body();
    (imp.stop_half_width_m - 0.5 * body.width_m).min(imp.safety_m - 0.5 * body.length_m)
}

#[test]
fn the_trial_is_safe_and_cautious_where_the_traffic_is() {
    // The whole default run: a shortened one missed the pass at about 178 s in which, before
    // the stop distance grew with the speed and near turns were capped, the robot coasted
    // and turned to 5 mm from the person.
    let config = TrialConfig::paper();
    let mut run = TrialRun::new(&config, None).unwrap();
    while run.step().unwrap() {}
    let s = run.summary();
    eprintln!("{s:#?}");
    assert!(s.laps >= 2, "only {} laps", s.laps);

    // The requirement: the body never overlaps a cone, the stool or the person (true
    // geometry, every physics step).
    assert_eq!(s.collisions, 0);
    // The safety stop guards the corridor |y| <= stop_half_width ahead of the robot up to
    // safety_m (plus the braking distance at its speed) from its origin: an object the robot
    // heads for is stopped for at least safety_m - length/2 = 0.145 m before the front face,
    // and one outside that corridor is at least stop_half_width - width/2 = 0.10 m beside the
    // body. The smaller margin is what the robot's own motion keeps from every object.
    let margin = design_margin_m(&config);
    assert!(
        s.min_clearance_approaching_m > margin,
        "the robot drove or turned to {} m <= {margin} m",
        s.min_clearance_approaching_m
    );
    // The person may walk past a stopped robot down to their min_gap_m; a robot below the
    // stop speed still creeps, by at most stop speed x time constant (first-order decay).
    let creep = config.stop_speed_mps * config.scenario.robot.time_constant_s;
    assert!(
        s.min_clearance_m > config.crossing.min_gap_m - creep,
        "min clearance {} m",
        s.min_clearance_m
    );

    let later = |z: Zone| s.zones_later[Zone::ALL.iter().position(|&x| x == z).unwrap()];
    let (stool, crossing, elsewhere) = (
        later(Zone::Stool),
        later(Zone::Crossing),
        later(Zone::Elsewhere),
    );
    assert!(stool.samples > 0 && crossing.samples > 0 && elsewhere.samples > 0);
    // Nothing out of structure is seen away from the stool and the person, so p is near 0
    // there and eq. (3) leaves the follower's speed alone; in the zones the learned map gives
    // p > 0 and 1 / (1 + k_p sqrt(p)) < 1. The mechanism, then its effect:
    assert!(stool.mean_p > elsewhere.mean_p && crossing.mean_p > elsewhere.mean_p);
    assert!(
        stool.mean_speed_mps < elsewhere.mean_speed_mps,
        "stool {} m/s, elsewhere {} m/s",
        stool.mean_speed_mps,
        elsewhere.mean_speed_mps
    );
    assert!(
        crossing.mean_speed_mps < elsewhere.mean_speed_mps,
        "crossing {} m/s, elsewhere {} m/s",
        crossing.mean_speed_mps,
        elsewhere.mean_speed_mps
    );
    // The reduction saturates at 1 / (1 + k_p) and k_iv k_f < v_path / (1 + k_p) (the trial's
    // gains): at the stool the robot slows but never stops once the map has learned it.
    assert!(!s.stool_min_speed_by_lap.is_empty());
    for &(lap, v) in &s.stool_min_speed_by_lap {
        assert!(v > config.stop_speed_mps, "lap {lap}: {v} m/s at the stool");
    }
    assert_eq!(stool.stopped_fraction, 0.0);
    // The safety stop may brake for a few periods there (its distance grows with the speed:
    // 0.55 m at 0.3 m/s), which slows the robot by 0.03 m/s each; it never stops it (above).
    // A judgement, not a derivation: braking on a few percent of the stool's samples at
    // most (0.8 % before the trunk-centre fix of 2026-12-25, 1.9 % after: the corrected pose
    // puts the stool's hits, and so the map's p, slightly differently).
    assert!(stool.safety_stop_fraction < 0.05, "{stool:?}");
}

#[test]
fn the_margin_holds_on_other_seeds() {
    // The same claim as above on other worlds (grove irregularity, laser noise, odometry
    // drift): the 5 mm pass came from a 15 µm change in the stored positions, so the margin
    // must not hang on one particular path.
    for seed in 1..=4 {
        let mut config = TrialConfig::paper();
        config.scenario.seed = seed;
        let mut run = TrialRun::new(&config, None).unwrap();
        while run.step().unwrap() {}
        let s = run.summary();
        let margin = design_margin_m(&config);
        assert_eq!(s.collisions, 0, "seed {seed}");
        assert!(
            s.min_clearance_approaching_m > margin,
            "seed {seed}: the robot drove or turned to {} m",
            s.min_clearance_approaching_m
        );
        for &(lap, v) in &s.stool_min_speed_by_lap {
            assert!(v > config.stop_speed_mps, "seed {seed}, lap {lap}: {v} m/s");
        }
    }
}

#[test]
fn the_same_seed_gives_the_same_trial() {
    let mut config = TrialConfig::paper();
    config.duration_s = 10.0;
    let run = |c: &TrialConfig| {
        let mut r = TrialRun::new(c, None).unwrap();
        while r.step().unwrap() {}
        r.samples().to_vec()
    };
    assert_eq!(run(&config), run(&config));
}

#[test]
fn body_clearance_is_the_distance_from_the_rectangle() {
    let body = Footprint {
        length_m: 0.5,
        width_m: 0.4,
    };
    let pose = Pose2::new(1.0, 2.0, std::f64::consts::FRAC_PI_2); // facing +y
    // 1 m ahead of the centre: 0.75 m from the front face, minus the radius.
    let ahead = Circle::new(Point2::new(1.0, 3.0), 0.1);
    assert!((body.clearance_to_disc(&pose, ahead.center, ahead.radius_m) - 0.65).abs() < 1e-12);
    // Beside (to the robot's right, +x in the world): 0.5 - 0.2 - 0.1.
    let side = Circle::new(Point2::new(1.5, 2.0), 0.1);
    assert!((body.clearance_to_disc(&pose, side.center, side.radius_m) - 0.2).abs() < 1e-12);
    // Off a corner: the Euclidean distance to it.
    let corner = Circle::new(Point2::new(1.0 + 0.2 + 0.3, 2.0 + 0.25 + 0.4), 0.0);
    assert!((body.clearance_to_disc(&pose, corner.center, corner.radius_m) - 0.5).abs() < 1e-12);
    // Overlapping: negative.
    let inside = Circle::new(Point2::new(1.1, 2.1), 0.05);
    assert!(body.clearance_to_disc(&pose, inside.center, inside.radius_m) < 0.0);
}

#[test]
fn a_recorded_track_is_fitted_onto_the_crossing_keeping_its_speed() {
    // A person walking 10 m east in 8 s with a 0.5 m sideways wiggle.
    let samples: Vec<(f64, Point2)> = (0..=20)
        .map(|k| {
            let t = 0.4 * k as f64;
            let x = 1.25 * t;
            (
                t,
                Point2::new(
                    3.0 + x,
                    -1.0 + 0.5 * (x / 10.0 * std::f64::consts::PI).sin(),
                ),
            )
        })
        .collect();
    let track = RecordedTrack::new(7, samples).unwrap();
    let (from, to) = (Point2::new(7.0, 2.5), Point2::new(7.0, 6.0));
    let fitted = track.fitted(from, to).unwrap();
    assert!((fitted.points()[0] - from).norm() < 1e-12);
    assert!((fitted.points()[fitted.len() - 1] - to).norm() < 1e-12);
    // Similarity with time scaled by the same factor: the same walking speed.
    assert!((fitted.mean_speed_mps() - track.mean_speed_mps()).abs() < 1e-9);
    assert!((fitted.duration_s() - 8.0 * 3.5 / 10.0).abs() < 1e-12);
    // Interpolation between samples.
    let mid = fitted.position_at(0.5 * fitted.duration_s());
    assert!((mid.y - 4.25).abs() < 1e-9, "{mid:?}");
}

#[test]
fn the_farthest_walker_is_picked_and_degenerate_tracks_are_skipped() {
    let mut rows = Vec::new();
    for k in 0..10 {
        let t = f64::from(k);
        rows.push((1, t, Point2::new(t, 0.0))); // 9 m
        rows.push((2, t, Point2::new(0.0, 2.0 * t))); // 18 m
        rows.push((3, t, Point2::new(5.0, 5.0))); // standing still
    }
    rows.push((4, 0.0, Point2::new(0.0, 0.0))); // one sample, 100 m away
    rows.push((4, 1.0, Point2::new(100.0, 0.0)));
    let best = RecordedTrack::farthest_walker(rows.iter().copied(), 5).unwrap();
    assert_eq!(best.person_id(), 2);
    assert!((best.displacement_m() - 18.0).abs() < 1e-12);
    assert!(RecordedTrack::farthest_walker(rows.iter().copied().filter(|r| r.0 == 3), 2).is_none());
    assert!(RecordedTrack::new(9, vec![(0.0, Point2::new(0.0, 0.0))]).is_err());
}

#[test]
fn a_trial_with_a_recorded_pedestrian_runs_and_the_person_crosses() {
    let samples: Vec<(f64, Point2)> = (0..=25)
        .map(|k| {
            (
                0.4 * f64::from(k),
                Point2::new(0.5 * f64::from(k), 0.1 * f64::from(k % 3)),
            )
        })
        .collect();
    let track = RecordedTrack::new(1, samples).unwrap();
    let mut config = TrialConfig::paper();
    config.duration_s = 20.0;
    let mut run = TrialRun::new(&config, Some(track)).unwrap();
    while run.step().unwrap() {}
    let (_, crossing) = run.zone_centres();
    let ys: Vec<f64> = run.person_path().iter().map(|p| p.y).collect();
    let (lo, hi) = ys
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &y| {
            (a.min(y), b.max(y))
        });
    // Back and forth across the second corridor's centre line.
    assert!(lo < crossing.y && hi > crossing.y, "{lo}..{hi}");
    assert_eq!(run.summary().collisions, 0);
}

#[test]
fn a_timed_trial_times_every_stage_of_fig_12_once_per_scan() {
    // A clock that moves 1 ms per reading: every timed interval is then exactly 1 ms, so each
    // stage's total counts the intervals it was given. Per scan: SLAM twice (prediction,
    // update), classification twice, subsampling, probability and controller once each, and
    // the looks once.
    use grovemap_sim::experiment::Stage;
    use std::cell::Cell;
    use std::rc::Rc;
    let mut config = TrialConfig::paper();
    config.duration_s = 12.0;
    let ticks = Rc::new(Cell::new(0u64));
    let t = ticks.clone();
    let mut run = TrialRun::new(&config, None).unwrap().with_clock(move || {
        t.set(t.get() + 1);
        t.get() as f64 * 1e-3
    });
    while run.step().unwrap() {}
    let m = run.mapping();
    let scans = m.frames() as f64;
    assert_eq!(m.frames(), 120);
    let per_scan =
        |s: Stage| m.stage_totals_s()[Stage::ALL.iter().position(|&x| x == s).unwrap()] / scans;
    for (stage, intervals) in [
        (Stage::Slam, 2.0),
        (Stage::Classification, 2.0),
        (Stage::Subsampling, 1.0),
        (Stage::Probability, 1.0),
        (Stage::Control, 1.0),
        (Stage::Looks, 1.0),
    ] {
        assert!(
            (per_scan(stage) - intervals * 1e-3).abs() < 1e-9,
            "{stage:?}: {}",
            per_scan(stage)
        );
    }
    // Bins of 10 s, the last one short and closed when the run ends; every scan in one.
    let bins = m.timing_bins();
    assert_eq!(bins.len(), 2);
    assert_eq!(bins.iter().map(|b| b.frames).sum::<u64>(), 120);
    for b in bins {
        let control = b.mean_ms[Stage::ALL
            .iter()
            .position(|&x| x == Stage::Control)
            .unwrap()];
        assert!((control - 1.0).abs() < 1e-9, "{b:?}");
    }
}
