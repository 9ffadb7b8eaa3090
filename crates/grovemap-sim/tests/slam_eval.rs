//! SLAM on a short simulated run against ground truth: it beats dead reckoning and the nominal
//! map by margins that follow from the simulator's noise.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a panic is a test failure report

use grovemap_sim::slam_eval::{
    Classification, MAPPED_TREE_RADIUS_M, PriorMap, SlamEvalConfig, SlamEvaluation,
};
use grovemap_sim::{GroveConfig, Scenario};

#[test]
fn slam_beats_dead_reckoning_and_the_nominal_map() {
    // One lap of the eight on a 5 x 8 grove (about 200 m, 400 s): trees off their nominal
    // places by N(0, 0.15^2) per axis, the default drifting odometry.
    let mut scenario = Scenario::paper_weeds();
    scenario.grove = GroveConfig {
        rows: 5,
        trees_per_row: 8,
        ..GroveConfig::default()
    };
    scenario.weeds.patches = 50;
    let sd = scenario.grove.position_noise_sd_m;
    let mut eval = SlamEvaluation::new(&scenario, &SlamEvalConfig::default()).unwrap();
    while eval.step().unwrap() {}
    let r = eval.report();
    eprintln!("{r:#?}");

    // Localising on a single nominal tree leaves the tree's own error, sqrt(2) sd = 0.21 m
    // RMS; SLAM sees several trees per scan and corrects them, so it must do better.
    let single_tree_m = std::f64::consts::SQRT_2 * sd;
    assert!(r.slam.rms_m < single_tree_m, "{:?}", r.slam);
    // The odometry's 2 % rotation-scale bias alone turns the heading by 0.13 rad over the
    // eight's two full turns, about 1 m of position error at the 8-10 m lever arms of the
    // grove: dead reckoning is off by several times the single-tree bound.
    assert!(
        r.dead_reckoning.rms_m > 3.0 * single_tree_m,
        "{:?}",
        r.dead_reckoning
    );
    assert!(r.dead_reckoning.rms_m > 5.0 * r.slam.rms_m);

    // Every tree is seen many times: its estimate's error is about the pose error (below the
    // single-tree bound) plus range noise averaged over >= 10 detections (0.03 / sqrt(10) m);
    // the nominal map's error is the planted noise, sqrt(2) sd RMS.
    let t = r.trees_observed;
    assert_eq!(t.trees, 40);
    assert!(
        (t.nominal_rms_m - single_tree_m).abs() < 0.3 * single_tree_m,
        "{t:?}"
    );
    assert!(t.slam_rms_m < 0.5 * t.nominal_rms_m, "{t:?}");

    // With delta = 0.5 m a bark hit is misclassified only if pose and tree errors add up to
    // more than delta: with dead reckoning (metres of drift) that is common, with SLAM (a few
    // centimetres) it must be rare.
    let dr = r.classification[Classification::DeadReckoning as usize];
    let slam = r.classification[Classification::Slam as usize];
    assert!(dr.trees_as_objects_share() > 0.1, "{dr:?}");
    assert!(slam.trees_as_objects_share() < 0.01, "{slam:?}");
    assert!(slam.objects_as_trees_share() <= dr.objects_as_trees_share());
    assert_eq!(r.totals.scans, r.frames);
    assert!(r.totals.matched > r.frames, "{:?}", r.totals);
}

#[test]
fn without_a_prior_map_the_trees_are_mapped_and_slam_beats_dead_reckoning() {
    // The same 5 x 8 grove and lap, no weed patches (they are trunk-sized circles, which a
    // detector without a map takes for trunks), no prior map.
    let mut scenario = Scenario::paper_weeds();
    scenario.grove = GroveConfig {
        rows: 5,
        trees_per_row: 8,
        ..GroveConfig::default()
    };
    scenario.weeds.patches = 0;
    let config = SlamEvalConfig {
        prior: PriorMap::None,
        ..SlamEvalConfig::default()
    };
    let mut eval = SlamEvaluation::new(&scenario, &config).unwrap();
    assert!(!eval.slam().has_prior());
    while eval.step().unwrap() {}
    let r = eval.report();
    eprintln!("{:?} {:?} {:?}", r.slam, r.dead_reckoning, r.mapped);
    // Dead reckoning: over a metre from the odometry's biases (see the test above). SLAM's
    // map is built as it goes: its error must stay below the 0.5 m association radius, or
    // trees would be mapped twice (counted as duplicates or false landmarks below).
    assert!(r.dead_reckoning.rms_m > 1.0, "{:?}", r.dead_reckoning);
    assert!(r.slam.rms_m < 0.5, "{:?}", r.slam);
    assert!(4.0 * r.slam.rms_m < r.dead_reckoning.rms_m);
    let m = r.mapped;
    assert_eq!(m.true_trees, 40);
    assert!(m.trees_mapped >= 36, "{m:?}");
    assert!(m.false_landmarks + m.duplicates <= 2, "{m:?}");
    assert!(m.rms_m < MAPPED_TREE_RADIUS_M, "{m:?}");
    assert_eq!(
        m.landmarks,
        m.trees_mapped + m.false_landmarks + m.duplicates
    );
    // The prior-tree figures are empty: there are no prior trees.
    assert_eq!(r.trees_all.trees, 0);
    assert!(r.totals.segments.trunks > 0 && r.totals.new_landmarks == m.landmarks as u64);
}
