//! End to end without a prior map: the simulator writes a run as a scans CSV log, `grovemap
//! slam --input` maps the trees from the raw scans alone, and beats dead reckoning.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a panic is a test failure report

mod common;

use common::grovemap_ok as grovemap;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

fn scratch(name: &str) -> PathBuf {
    common::scratch_dir("noprior", name)
}

/// The rows of a CSV file with a header, as maps from column name to value.
fn csv(path: &Path) -> Vec<HashMap<String, f64>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_owned)
        .collect();
    lines
        .map(|l| {
            header
                .iter()
                .cloned()
                .zip(l.split(',').map(|v| v.parse::<f64>().unwrap_or(f64::NAN)))
                .collect()
        })
        .collect()
}

/// `grovemap simulate slam` on the 5 x 8 grove with `weed_patches`, its scans written to
/// `dir/run.csv` (and the run's outputs to `dir/sim`); the log's path.
fn simulated_log(dir: &Path, weed_patches: u32) -> PathBuf {
    let log = dir.join("run.csv");
    grovemap(&[
        "simulate",
        "slam",
        "--rows",
        "5",
        "--trees-per-row",
        "8",
        "--weed-patches",
        &weed_patches.to_string(),
        "--out",
        dir.join("sim").to_str().unwrap(),
        "--log",
        log.to_str().unwrap(),
    ]);
    log
}

fn rms(d: &[f64]) -> f64 {
    (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt()
}

#[test]
fn slam_on_a_simulated_log_without_a_grove_maps_the_trees_and_beats_dead_reckoning() {
    let dir = scratch("e2e");
    // One lap of the eight on a 5 x 8 grove (40 trees, about 200 m, 400 s at 10 Hz), no weed
    // patches (they are trunk-sized circles: they would be mapped as landmarks too), seed 2018.
    let log = simulated_log(&dir, 0);
    let out = dir.join("slam");
    // The simulated laser has 1 degree beams: trunks of 2 beams are accepted so that a 0.15 m
    // trunk is seen to 17 m.
    let stdout = grovemap(&[
        "slam",
        "--input",
        log.to_str().unwrap(),
        "--trunk-radius",
        "0.15",
        "--min-beams",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(stdout.contains("no prior map:"), "{stdout}");
    for f in ["trajectory.csv", "trees.csv", "summary.json", "slam.png"] {
        assert!(out.join(f).exists(), "{f} missing");
    }

    // ATE against the true sensor poses, matched by stamp.
    // `--log run.csv` writes the true poses to run.truth.csv.
    let truth_file = log.with_file_name("run.truth.csv");
    let truth: HashMap<u64, (f64, f64)> = csv(&truth_file)
        .iter()
        .map(|r| (r["t"].to_bits(), (r["x"], r["y"])))
        .collect();
    let traj = csv(&out.join("trajectory.csv"));
    assert_eq!(traj.len(), truth.len());
    let (mut e_slam, mut e_odom) = (Vec::new(), Vec::new());
    for r in &traj {
        let (x, y) = truth[&r["t"].to_bits()];
        e_slam.push((r["x"] - x).hypot(r["y"] - y));
        e_odom.push((r["odom_x"] - x).hypot(r["odom_y"] - y));
    }
    let (slam, odom) = (rms(&e_slam), rms(&e_odom));
    eprintln!("ATE RMS: SLAM {slam:.3} m, dead reckoning {odom:.3} m");
    // Dead reckoning: the odometry's 2 % rotation-scale bias turns the heading by about
    // 0.02 * 4 pi = 0.25 rad over the eight's two full turns, which at the grove's lever arms
    // of 5 to 10 m is more than a metre of error (and a 1 % distance bias adds up to 2 m over
    // the lap). SLAM re-observes every tree within 17 m; its error is bounded by how far the
    // map drifts between overlapping sightings, which must stay below the 0.5 m association
    // radius or trees would be mapped twice (checked below). So: dead reckoning above 1 m,
    // SLAM below 0.5 m, and at least 4 times better.
    assert!(odom > 1.0, "dead reckoning {odom} m");
    assert!(slam < 0.5, "SLAM {slam} m");
    assert!(
        slam * 4.0 < odom,
        "SLAM {slam} m vs dead reckoning {odom} m"
    );

    // Mapped trees against the true ones: each landmark within 0.5 m of a distinct true
    // trunk (trees are 4 m apart, so no landmark is near two).
    let true_trees: Vec<(f64, f64)> = csv(&dir.join("sim").join("trees.csv"))
        .iter()
        .map(|r| (r["true_x"], r["true_y"]))
        .collect();
    assert_eq!(true_trees.len(), 40);
    let landmarks = csv(&out.join("trees.csv"));
    let mut mapped = vec![false; true_trees.len()];
    let mut false_landmarks = 0;
    for l in &landmarks {
        let nearest = true_trees
            .iter()
            .enumerate()
            .map(|(k, t)| (k, (l["x"] - t.0).hypot(l["y"] - t.1)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        if nearest.1 < 0.5 && !mapped[nearest.0] {
            mapped[nearest.0] = true;
        } else {
            false_landmarks += 1;
        }
    }
    let n_mapped = mapped.iter().filter(|&&m| m).count();
    eprintln!(
        "{} landmarks: {n_mapped} of 40 trees mapped, {false_landmarks} false",
        landmarks.len()
    );
    // Every tree of this grove passes within 17 m of the path: most must be mapped.
    assert!(n_mapped >= 36, "{n_mapped} of 40 trees mapped");
    assert!(false_landmarks <= 2, "{false_landmarks} false landmarks");
}

#[test]
fn with_weeds_the_fitted_grid_keeps_them_out_of_the_mapped_trees() {
    let dir = scratch("grid");
    // The same 5 x 8 grove and lap with 50 weed patches (the default density), whose
    // trunk-sized ones pass the trunk tests.
    let log = simulated_log(&dir, 50);
    let true_trees: Vec<(f64, f64)> = csv(&dir.join("sim").join("trees.csv"))
        .iter()
        .map(|r| (r["true_x"], r["true_y"]))
        .collect();
    // Landmarks taken for trees that are within 0.5 m of no true tree.
    let false_trees = |out: &Path| {
        csv(&out.join("trees.csv"))
            .iter()
            .filter(|l| l["is_tree"] == 1.0)
            .filter(|l| {
                true_trees
                    .iter()
                    .all(|t| (l["x"] - t.0).hypot(l["y"] - t.1) >= 0.5)
            })
            .count()
    };
    let mut false_counts = Vec::new();
    for grid in ["off", "auto"] {
        let out = dir.join(grid);
        let stdout = grovemap(&[
            "slam",
            "--input",
            log.to_str().unwrap(),
            "--trunk-radius",
            "0.15",
            "--min-beams",
            "2",
            "--grid",
            grid,
            "--out",
            out.to_str().unwrap(),
        ]);
        let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
        if grid == "auto" {
            assert!(stdout.contains("fitted grid ("), "{stdout}");
            assert!(summary.contains("\"row_spacing_m\""), "{summary}");
        } else {
            assert!(summary.contains("\"grid\": {\"fits_tried\": 0, \"fits_held\": 0}"));
        }
        false_counts.push(false_trees(&out));
    }
    eprintln!("false trees without / with the grid: {false_counts:?}");
    // Without the grid the trunk-sized weeds are trees; with it (the bound of the test
    // above, and of the simulator's test) at most 2.
    assert!(false_counts[0] >= 10, "{false_counts:?}");
    assert!(false_counts[1] <= 2, "{false_counts:?}");
}
