//! `grovemap simulate slam`: SLAM against the simulator's ground truth, run by
//! `grovemap_sim::slam_eval`; this module drives the run and writes the report, the CSVs and
//! the figures.

use std::io::Write as _;
use std::time::Instant;

use anyhow::{Context as _, Result};
use grovemap::{ObservationStore, Point2};
use grovemap_io::{TrackLayer, write_atomic, write_tracks_png};
use grovemap_sim::slam_eval::{
    Ate, ClassCounts, Classification, SlamEvalConfig, SlamEvalReport, SlamEvaluation, TreeErrors,
};
use grovemap_sim::{PathConfig, Scenario};

use super::{J, write_json};
use crate::cli::SimulateSlamArgs;
use crate::commands::slam::{Figure, figure};

fn ate_json(a: &Ate) -> J {
    J::O(vec![
        ("rms_m", J::N(a.rms_m)),
        ("max_m", J::N(a.max_m)),
        ("final_m", J::N(a.final_m)),
    ])
}

fn trees_json(t: &TreeErrors) -> J {
    J::O(vec![
        ("trees", J::I(t.trees as u64)),
        ("nominal_rms_m", J::N(t.nominal_rms_m)),
        ("nominal_max_m", J::N(t.nominal_max_m)),
        ("slam_rms_m", J::N(t.slam_rms_m)),
        ("slam_max_m", J::N(t.slam_max_m)),
    ])
}

fn counts_json(c: &ClassCounts) -> J {
    J::O(vec![
        ("true_objects", J::I(c.true_objects)),
        ("objects_as_trees", J::I(c.objects_as_trees)),
        ("objects_as_trees_share", J::N(c.objects_as_trees_share())),
        ("true_trees", J::I(c.true_trees)),
        ("trees_as_objects", J::I(c.trees_as_objects)),
        ("trees_as_objects_share", J::N(c.trees_as_objects_share())),
    ])
}

fn report_json(a: &SimulateSlamArgs, r: &SlamEvalReport, wall_s: f64) -> J {
    let t = &r.totals;
    J::O(vec![
        (
            "parameters",
            J::O(vec![
                ("seed", J::I(a.seed)),
                ("laps", J::I(u64::from(a.laps))),
                ("rows", J::I(u64::from(a.rows))),
                ("trees_per_row", J::I(u64::from(a.trees_per_row))),
                ("delta_m", J::N(a.delta)),
                ("scenario", J::S("paper_weeds".to_owned())),
            ]),
        ),
        ("frames", J::I(r.frames)),
        ("simulated_s", J::N(r.t_s)),
        ("distance_m", J::N(r.distance_m)),
        (
            "ate",
            J::O(vec![
                ("dead_reckoning", ate_json(&r.dead_reckoning)),
                ("slam", ate_json(&r.slam)),
            ]),
        ),
        (
            "heading_rms_rad",
            J::O(vec![
                ("dead_reckoning", J::N(r.heading_rms_rad.0)),
                ("slam", J::N(r.heading_rms_rad.1)),
            ]),
        ),
        (
            "tree_error",
            J::O(vec![
                ("all_trees", trees_json(&r.trees_all)),
                ("observed_trees", trees_json(&r.trees_observed)),
                ("observed_min_hits", J::I(u64::from(r.min_hits))),
            ]),
        ),
        (
            "misclassification",
            J::O(
                Classification::ALL
                    .iter()
                    .map(|&c| (c.name(), counts_json(&r.classification[c as usize])))
                    .collect(),
            ),
        ),
        (
            "slam_totals",
            J::O(vec![
                ("scans", J::I(t.scans)),
                ("detections", J::I(t.detections)),
                ("associations", J::I(t.matched)),
                ("rejected_by_gate", J::I(t.rejected_by_gate())),
                ("ambiguous", J::I(t.ambiguous)),
                ("unmatched", J::I(t.unmatched)),
                ("new_landmarks", J::I(t.new_landmarks)),
                ("ignored", J::I(t.ignored)),
            ]),
        ),
        ("wall_s", J::N(wall_s)),
    ])
}

pub fn run(a: &SimulateSlamArgs) -> Result<()> {
    anyhow::ensure!(a.rows >= 2, "--rows must be at least 2");
    anyhow::ensure!(a.trees_per_row >= 2, "--trees-per-row must be at least 2");
    anyhow::ensure!(a.laps >= 1, "--laps must be at least 1");
    let mut scenario = Scenario::paper_weeds();
    scenario.seed = a.seed;
    scenario.grove.rows = a.rows;
    scenario.grove.trees_per_row = a.trees_per_row;
    if let PathConfig::Eight { margin_m, .. } = scenario.path {
        scenario.path = PathConfig::Eight {
            laps: a.laps,
            margin_m,
        };
    }
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let config = SlamEvalConfig {
        delta_m: a.delta,
        slam: None,
    };
    let mut eval = SlamEvaluation::new(&scenario, &config)?;
    let estimate_s = eval.simulation().path().length_m() / scenario.follower.speed_mps;
    let bar = super::super::progress_bar(
        estimate_s.ceil() as u64,
        "{spinner} simulating [{bar:30}] {pos}/{len} s simulated ({elapsed} elapsed)",
    )?;
    let mut store = ObservationStore::builder().quota(20_000).seed(1).build()?;
    let started = Instant::now();
    while eval.step()? {
        store.insert_batch(eval.slam().objects());
        bar.set_position(eval.simulation().time_s() as u64);
    }
    bar.finish_and_clear();
    let wall_s = started.elapsed().as_secs_f64();
    let r = eval.report();

    println!(
        "simulated {:.1} s, {} scans, {:.1} m driven (seed {}, {} x {} grove, {} lap(s))",
        r.t_s, r.frames, r.distance_m, a.seed, a.rows, a.trees_per_row, a.laps
    );
    for (name, x) in [("dead reckoning", &r.dead_reckoning), ("SLAM", &r.slam)] {
        println!(
            "ATE {name:>14}: RMS {:.3} m, max {:.3} m, final {:.3} m",
            x.rms_m, x.max_m, x.final_m
        );
    }
    println!(
        "heading RMS: dead reckoning {:.4} rad, SLAM {:.4} rad",
        r.heading_rms_rad.0, r.heading_rms_rad.1
    );
    for (name, t) in [
        ("all trees", &r.trees_all),
        ("observed trees", &r.trees_observed),
    ] {
        println!(
            "tree error, {name} ({}): nominal map RMS {:.3} m (max {:.3}), SLAM RMS {:.3} m (max {:.3})",
            t.trees, t.nominal_rms_m, t.nominal_max_m, t.slam_rms_m, t.slam_max_m
        );
    }
    for c in Classification::ALL {
        let k = &r.classification[c as usize];
        println!(
            "misclassified ({}): out-of-structure as tree {:.4} ({} of {}), tree as out-of-structure {:.4} ({} of {})",
            c.name(),
            k.objects_as_trees_share(),
            k.objects_as_trees,
            k.true_objects,
            k.trees_as_objects_share(),
            k.trees_as_objects,
            k.true_trees
        );
    }
    let landmarks = eval.slam().landmarks();
    crate::commands::slam::print_totals(
        &r.totals,
        landmarks.len(),
        landmarks.len(),
        landmarks.iter().filter(|l| l.hits > 0).count(),
    );
    println!(
        "wall time {:.2} s ({:.0}x real time)",
        wall_s,
        r.t_s / wall_s.max(1e-9)
    );

    write_json(&a.out.join("report.json"), &report_json(a, &r, wall_s))?;
    let period = eval.simulation().laser().period_s();
    write_atomic(&a.out.join("trajectories.csv"), |w| {
        writeln!(
            w,
            "t,true_x,true_y,true_theta,odom_x,odom_y,odom_theta,slam_x,slam_y,slam_theta"
        )?;
        for (k, ((t, o), s)) in eval
            .true_path()
            .iter()
            .zip(eval.odometry_path())
            .zip(eval.slam_path())
            .enumerate()
        {
            writeln!(
                w,
                "{},{},{},{},{},{},{},{},{},{}",
                k as f64 * period,
                t.x_m,
                t.y_m,
                t.theta_rad,
                o.x_m,
                o.y_m,
                o.theta_rad,
                s.x_m,
                s.y_m,
                s.theta_rad
            )?;
        }
        Ok(())
    })?;
    let truth = eval.true_trees();
    let nominal = eval.nominal_trees();
    write_atomic(&a.out.join("trees.csv"), |w| {
        writeln!(w, "id,true_x,true_y,nominal_x,nominal_y,slam_x,slam_y,hits")?;
        for l in &landmarks {
            let grovemap::slam::LandmarkOrigin::Prior(id) = l.origin else {
                continue;
            };
            let (Some(t), Some(n)) = (truth.get(id.0 as usize), nominal.get(id.0 as usize)) else {
                continue;
            };
            writeln!(
                w,
                "{},{},{},{},{},{},{},{}",
                l.id.0, t.x, t.y, n.x, n.y, l.position.x, l.position.y, l.hits
            )?;
        }
        Ok(())
    })?;
    let pts = |p: &[grovemap::Pose2]| -> Vec<Point2> { p.iter().map(|q| q.position()).collect() };
    let (true_path, odom_path, slam_path) = (
        pts(eval.true_path()),
        pts(eval.odometry_path()),
        pts(eval.slam_path()),
    );
    let est: Vec<Point2> = landmarks.iter().map(|l| l.position).collect();
    figure(
        &a.out.join("slam.png"),
        &Figure {
            objects: &store,
            trees: &est,
            prior_trees: &truth,
            slam: &slam_path,
            odometry: &odom_path,
            title: format!(
                "SLAM vs dead reckoning, seed {}: ATE {:.3} m vs {:.3} m RMS",
                a.seed, r.slam.rms_m, r.dead_reckoning.rms_m
            ),
            labels: [
                "trees (SLAM)",
                "trajectory (SLAM)",
                "trees (true)",
                "dead reckoning",
            ],
        },
    )?;
    write_tracks_png(
        &a.out.join("tracks.png"),
        &[
            TrackLayer::Dots(&nominal, [170, 170, 170]),
            TrackLayer::Dots(&truth, [0, 0, 0]),
            TrackLayer::Line(&odom_path, [220, 40, 40]),
            TrackLayer::Line(&true_path, [40, 160, 40]),
            TrackLayer::Line(&slam_path, [30, 90, 220]),
        ],
        10.0,
    )?;
    println!(
        "wrote report.json, trajectories.csv, trees.csv, slam.png and tracks.png (grey nominal trees, black true trees, red dead reckoning, green truth, blue SLAM) to {}",
        a.out.display()
    );
    Ok(())
}
