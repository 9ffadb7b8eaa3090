//! SLAM on a short simulated run against ground truth: it beats dead reckoning and the nominal
//! map by margins that follow from the simulator's noise.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a panic is a test failure report

use grovemap::slam::GridFit;
use grovemap_sim::slam_eval::{
    Classification, MAPPED_TREE_RADIUS_M, PriorMap, SlamEvalConfig, SlamEvaluation,
};
use grovemap_sim::{GroveConfig, Scenario};

/// The paper's weeds scenario on a 5 x 8 grove with `weed_patches` patches.
fn small_grove(weed_patches: u32) -> Scenario {
    let mut scenario = Scenario::paper_weeds();
    scenario.grove = GroveConfig {
        rows: 5,
        trees_per_row: 8,
        ..GroveConfig::default()
    };
    scenario.weeds.patches = weed_patches;
    scenario
}

#[test]
fn slam_beats_dead_reckoning_and_the_nominal_map() {
    // One lap of the eight on a 5 x 8 grove (about 200 m, 400 s): trees off their nominal
    // places by N(0, 0.15^2) per axis, the default drifting odometry.
    let scenario = small_grove(50);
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
    // the nominal map's error is the planted noise, sqrt(2) sd RMS. Over the 40 trees' 80
    // coordinates its square is sd^2 chi^2(80) / 40, so the RMS over its expectation is
    // sqrt(chi^2(80) / 80), of standard deviation 1 / sqrt(160) = 0.079: 0.3 is 3.8 of them
    // (two-sided 1.5e-4). The SLAM bounds below are not statistical: they are regression
    // bounds on one seeded run, each with a wide margin on it.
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
    let scenario = small_grove(0);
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

#[test]
fn without_a_prior_map_the_fitted_grid_keeps_weeds_out_of_the_trees() {
    // The same 5 x 8 grove and lap with 50 weed patches (the default density: 150 for 126
    // trees), no prior map, once without and once with the grid fit.
    let scenario = small_grove(50);
    let run = |grid: GridFit| {
        let config = SlamEvalConfig {
            prior: PriorMap::None,
            grid,
            ..SlamEvalConfig::default()
        };
        let mut eval = SlamEvaluation::new(&scenario, &config).unwrap();
        while eval.step().unwrap() {}
        eval.report()
    };
    let off = run(GridFit::Off);
    let on = run(GridFit::Auto);
    let k = Classification::Slam as usize;
    let (c_off, c_on) = (off.classification[k], on.classification[k]);
    eprintln!("off: {:?} {:?} {c_off:?}", off.slam, off.mapped);
    eprintln!("on: {:?} {:?} {c_on:?} {:?}", on.slam, on.mapped, on.grid);

    // Without the grid the trunk-sized weeds are mapped as trees (the failure this fixes).
    assert!(off.mapped.false_landmarks >= 10, "{:?}", off.mapped);
    assert!(off.grid.is_none() && off.totals.grid_fits == (0, 0));

    // With it: the grid holds, and its spacings and heading match the nominal grove within
    // 4 standard errors of the lattice fit (inliers off their places by sigma = 0.2 m: the
    // trees' 0.15 m per axis and the landmarks' own error; se of a spacing sigma /
    // sqrt(sum (i - mean i)^2) for the 5 x 8 places, about 0.015 m along the rows and 0.02 m
    // across; of the heading sigma / sqrt(sum |q - mean q|^2), 0.0025 rad) plus the map's
    // scale error, at most the odometry's 1 % distance bias that SLAM did not correct.
    let g = on.grid.clone().expect("a grid");
    let sigma = 0.2;
    // Sum of squared index deviations over the 40 places: each of the 8 tree indices in 5
    // rows (5 * 42 = 210), each of the 5 row indices in 8 places (8 * 10 = 80).
    let tol = |s: f64, ss: f64| 4.0 * sigma / ss.sqrt() + 0.01 * s;
    assert!((g.tree_spacing_m - 4.0).abs() < tol(4.0, 210.0), "{g:?}");
    assert!((g.row_spacing_m - 6.0).abs() < tol(6.0, 80.0), "{g:?}");
    let sqq: f64 = 16.0 * 210.0 + 36.0 * 80.0;
    assert!(g.heading_rad.abs() < 4.0 * sigma / sqq.sqrt(), "{g:?}");
    assert!(on.totals.grid_fits.1 >= 1);

    // No landmark taken for a tree is a weed: a weed patch's centre is at least 1.05 m from
    // its tree and the tree within about 0.5 m (3 sd) of its place, so the patch is farther
    // than the inlier threshold (at most about 0.6 m here) from every place. The weeds mapped
    // before the first fit held are flagged off the grid. The trees are mapped as well as
    // without weeds (the bounds of the test above).
    let m = on.mapped;
    assert!(m.false_landmarks + m.duplicates <= 2, "{m:?}");
    assert!(m.trees_mapped >= 36, "{m:?}");
    assert!(m.off_grid_landmarks >= 1, "{m:?}");
    assert!(on.totals.segments.off_grid > 0);

    // The weed hits withheld as tree hits: without the grid every trunk-sized weed's (the
    // most of them); with it only those of trunk-shaped weeds seen before the first fit held
    // or of weeds within delta of a tree's bark. A large factor: at least 10.
    assert!(
        10.0 * c_on.objects_as_trees_share() < c_off.objects_as_trees_share(),
        "{c_on:?} vs {c_off:?}"
    );
    // And the trajectory as good as without weeds (the bounds of the test above).
    assert!(on.slam.rms_m < 0.5, "{:?}", on.slam);
    assert!(4.0 * on.slam.rms_m < on.dead_reckoning.rms_m);
}
