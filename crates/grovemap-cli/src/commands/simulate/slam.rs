//! `grovemap simulate slam`: SLAM against the simulator's ground truth, run by
//! `grovemap_sim::slam_eval`, from the nominal grove or with no prior map (`--prior none`);
//! this module drives the run and writes the report, the CSVs, the figures and, with `--log`,
//! the run as a scans CSV log (and its true sensor poses) for `grovemap slam --input`.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Result;
use grovemap::{ObservationStore, Point2};
use grovemap_io::{
    TrackLayer, write_atomic, write_scan_csv_header, write_scan_csv_line, write_tracks_png,
};
use grovemap_sim::slam_eval::{
    Ate, ClassCounts, Classification, MAPPED_TREE_RADIUS_M, MappedTrees, PriorMap, SlamEvalConfig,
    SlamEvalReport, SlamEvaluation, TreeErrors,
};
use grovemap_sim::{PathConfig, Scenario};

use super::{J, or_na, write_json};
use crate::cli::{SimPrior, SimulateSlamArgs};
use crate::commands::slam::{Figure, figure};
use crate::console::outln;

/// `v`, or NaN (`null` in the report) when it is a figure over an empty set.
fn over(n: usize, v: f64) -> f64 {
    if n == 0 { f64::NAN } else { v }
}

fn ate_json(a: &Ate) -> J {
    J::O(vec![
        ("rms_m", J::N(a.rms_m)),
        ("max_m", J::N(a.max_m)),
        ("final_m", J::N(a.final_m)),
    ])
}

/// Tree position errors; `null` errors over no trees (an RMS of 0 m would read as perfect).
fn trees_json(t: &TreeErrors) -> J {
    J::O(vec![
        ("trees", J::I(t.trees as u64)),
        ("nominal_rms_m", J::N(over(t.trees, t.nominal_rms_m))),
        ("nominal_max_m", J::N(over(t.trees, t.nominal_max_m))),
        ("slam_rms_m", J::N(over(t.trees, t.slam_rms_m))),
        ("slam_max_m", J::N(over(t.trees, t.slam_max_m))),
    ])
}

fn mapped_json(m: &MappedTrees) -> J {
    J::O(vec![
        ("association_radius_m", J::N(MAPPED_TREE_RADIUS_M)),
        ("true_trees", J::I(m.true_trees as u64)),
        ("landmarks", J::I(m.landmarks as u64)),
        ("off_grid_landmarks", J::I(m.off_grid_landmarks as u64)),
        ("trees_mapped", J::I(m.trees_mapped as u64)),
        ("false_landmarks", J::I(m.false_landmarks as u64)),
        ("duplicates", J::I(m.duplicates as u64)),
        ("rms_m", J::N(over(m.trees_mapped, m.rms_m))),
        ("max_m", J::N(over(m.trees_mapped, m.max_m))),
    ])
}

fn prior_name(p: SimPrior) -> &'static str {
    match p {
        SimPrior::Grove => "grove",
        SimPrior::None => "none",
    }
}

fn counts_json(c: &ClassCounts) -> J {
    J::O(vec![
        ("true_objects", J::I(c.true_objects)),
        ("objects_as_trees", J::I(c.objects_as_trees)),
        (
            "objects_as_trees_share",
            J::N(over(c.true_objects as usize, c.objects_as_trees_share())),
        ),
        ("true_trees", J::I(c.true_trees)),
        ("trees_as_objects", J::I(c.trees_as_objects)),
        (
            "trees_as_objects_share",
            J::N(over(c.true_trees as usize, c.trees_as_objects_share())),
        ),
    ])
}

fn report_json(a: &SimulateSlamArgs, r: &SlamEvalReport) -> J {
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
                ("prior", J::S(prior_name(a.prior).to_owned())),
                ("grid", J::S(a.grid.clone())),
                ("scenario", J::S("paper_weeds".to_owned())),
                (
                    "weed_patches",
                    a.weed_patches
                        .map_or(J::S("default".to_owned()), |n| J::I(u64::from(n))),
                ),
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
                ("mapped_trees", mapped_json(&r.mapped)),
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
                ("segments", J::I(t.segments.segments)),
                ("segment_trunks", J::I(t.segments.trunks)),
            ]),
        ),
        ("grid", grid_json(r.grid.as_ref(), r.totals.grid_fits)),
    ])
}

/// The fitted grid for `report.json` / `summary.json` (`null` when none held).
fn grid_json(g: Option<&grovemap::FittedGrid>, fits: (u64, u64)) -> J {
    let Some(g) = g else {
        return J::O(vec![
            ("fits_tried", J::I(fits.0)),
            ("fits_held", J::I(fits.1)),
        ]);
    };
    J::O(vec![
        ("fits_tried", J::I(fits.0)),
        ("fits_held", J::I(fits.1)),
        ("heading_rad", J::N(g.heading_rad)),
        ("row_spacing_m", J::N(g.row_spacing_m)),
        ("tree_spacing_m", J::N(g.tree_spacing_m)),
        ("origin_x", J::N(g.origin.x)),
        ("origin_y", J::N(g.origin.y)),
        ("inliers", J::I(g.inliers() as u64)),
        ("outliers", J::I(g.outliers() as u64)),
        ("inlier_rms_m", J::N(g.inlier_rms_m)),
        ("inlier_threshold_m", J::N(g.inlier_threshold_m(0.0))),
    ])
}

/// The file beside the `--log` file with the true sensor poses: `run.csv` gives
/// `run.truth.csv` (a name without an extension gets `.truth.csv` appended).
pub(crate) fn truth_path(log: &Path) -> PathBuf {
    let stem = log
        .file_stem()
        .map_or_else(|| "log".into(), std::ffi::OsStr::to_os_string);
    let mut name = stem;
    name.push(".truth.csv");
    log.with_file_name(name)
}

pub fn run(a: &SimulateSlamArgs) -> Result<()> {
    super::check_grove_and_laps(a.rows, a.trees_per_row, a.laps)?;
    // --out first, so that a --log or --bag inside it is accepted as it is elsewhere.
    let _out_dir = crate::commands::create_out_dir(&a.out)?;
    if let Some(log) = &a.log {
        super::check_output_file("--log", log)?;
    }
    if let (Some(log), Some(bag)) = (&a.log, &a.bag) {
        let abs = |p: &Path| std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
        let bags = [
            abs(bag),
            abs(&super::bag::grove_path(bag)),
            abs(&super::bag::truth_path(bag)),
        ];
        let logs = [abs(log), abs(&truth_path(log))];
        for (i, b) in bags.iter().enumerate() {
            for (j, l) in logs.iter().enumerate() {
                // The bag's truth file may be the log's: the same poses, written twice.
                anyhow::ensure!(
                    b != l || (i, j) == (2, 1),
                    "--log {} and --bag {} would write the same file {}",
                    log.display(),
                    bag.display(),
                    b.display()
                );
            }
        }
    }
    let mut scenario = Scenario::paper_weeds();
    scenario.seed = a.seed;
    scenario.grove.rows = a.rows;
    scenario.grove.trees_per_row = a.trees_per_row;
    if let Some(n) = a.weed_patches {
        scenario.weeds.patches = n;
    }
    if let PathConfig::Eight { margin_m, .. } = scenario.path {
        scenario.path = PathConfig::Eight {
            laps: a.laps,
            margin_m,
        };
    }
    let config = SlamEvalConfig {
        delta_m: a.delta,
        slam: None,
        prior: match a.prior {
            SimPrior::Grove => PriorMap::Grove,
            SimPrior::None => PriorMap::None,
        },
        grid: crate::parse::grid_fit(&a.grid)?,
    };
    anyhow::ensure!(
        a.prior == SimPrior::None || config.grid == grovemap::slam::GridFit::Off,
        "--grid {} needs --prior none (with a prior grove the grid is given)",
        a.grid
    );
    let mut eval = SlamEvaluation::new(&scenario, &config)?;
    let estimate_s = eval.simulation().path().length_m() / scenario.follower.speed_mps;
    let bar = super::super::progress_bar(
        estimate_s.ceil() as u64,
        "{spinner} simulating [{bar:30}] {pos}/{len} s simulated ({elapsed} elapsed)",
    )?;
    let mut store = ObservationStore::builder().quota(20_000).seed(1).build()?;
    let mut bag = a
        .bag
        .as_deref()
        .map(|p| super::BagRecorder::create(p, eval.simulation(), a.delta, &[]))
        .transpose()?;
    // The log: the sensor's dead-reckoning pose and ranges per scan (ROS angles: paper
    // bearing - pi/2), and the true sensor poses beside it.
    let laser = eval.simulation().laser().clone();
    let g = laser.geometry();
    let (angle_min, angle_inc) = (
        g.beam_angle_robot_rad(0).unwrap_or(0.0),
        g.beam_angle_robot_rad(1).unwrap_or(0.0) - g.beam_angle_robot_rad(0).unwrap_or(0.0),
    );
    let mut log_text: Vec<u8> = Vec::new();
    let mut truth_text: Vec<u8> = Vec::new();
    if a.log.is_some() {
        write_scan_csv_header(&mut log_text, laser.beam_count())?;
        truth_text.extend_from_slice(b"t,x,y,theta\n");
    }
    let started = Instant::now();
    while eval.step()? {
        store.insert_batch(eval.slam().objects());
        bar.set_position(eval.simulation().time_s() as u64);
        if let (Some(b), Some(f)) = (bag.as_mut(), eval.last_frame()) {
            b.record(f)?;
        }
        if a.log.is_some()
            && let Some(f) = eval.last_frame()
        {
            write_scan_csv_line(
                &mut log_text,
                f.t_s,
                Some(laser.sensor_pose(f.odom_pose)),
                angle_min,
                angle_inc,
                laser.config().range_max_m,
                &f.ranges_m,
            )?;
            let p = laser.sensor_pose(f.true_pose);
            writeln!(truth_text, "{},{},{},{}", f.t_s, p.x_m, p.y_m, p.theta_rad)?;
        }
    }
    bar.finish_and_clear();
    let wall_s = started.elapsed().as_secs_f64();
    if let Some(b) = bag {
        b.finish()?;
    }
    let r = eval.report();

    outln!(
        "simulated {:.1} s, {} scans, {:.1} m driven (seed {}, {} x {} grove, {} lap(s))",
        r.t_s,
        r.frames,
        r.distance_m,
        a.seed,
        a.rows,
        a.trees_per_row,
        a.laps
    );
    for (name, x) in [("dead reckoning", &r.dead_reckoning), ("SLAM", &r.slam)] {
        outln!(
            "ATE {name:>14}: RMS {:.3} m, max {:.3} m, final {:.3} m",
            x.rms_m,
            x.max_m,
            x.final_m
        );
    }
    outln!(
        "heading RMS: dead reckoning {:.4} rad, SLAM {:.4} rad",
        r.heading_rms_rad.0,
        r.heading_rms_rad.1
    );
    let m = &r.mapped;
    let sg = &r.totals.segments;
    if a.prior == SimPrior::None {
        outln!(
            "raw-scan segments: {}, trunks {} (rejected: {} field-of-view edge, {} occluded, {} too few beams, {} too wide, {} too narrow, {} bad circle fit)",
            sg.segments,
            sg.trunks,
            sg.fov_edge,
            sg.occluded,
            sg.too_few_beams,
            sg.too_wide,
            sg.too_narrow,
            sg.bad_fit
        );
        if let Some(g) = &r.grid {
            let nominal = eval.simulation().world().grove().nominal().layout();
            outln!(
                "fitted grid ({} of {} fits held): heading {:.4} rad (nominal {:.4}), spacings {:.3} m x {:.3} m (nominal {} x {}), origin ({:.2}, {:.2}), {} inliers, {} outliers, inlier RMS {:.3} m; {} trunk-shaped detections off the grid",
                r.totals.grid_fits.1,
                r.totals.grid_fits.0,
                g.heading_rad,
                nominal.heading_rad,
                g.row_spacing_m,
                g.tree_spacing_m,
                nominal.row_spacing_m,
                nominal.tree_spacing_m,
                g.origin.x,
                g.origin.y,
                g.inliers(),
                g.outliers(),
                g.inlier_rms_m,
                sg.off_grid
            );
        } else if r.totals.grid_fits.0 > 0 {
            outln!(
                "no grid held ({} fits tried): every trunk-shaped object is a tree",
                r.totals.grid_fits.0
            );
        }
    }
    if m.landmarks == 0 {
        // No error figures for no landmarks (an RMS of 0 m would read as a perfect map).
        outln!(
            "mapped landmarks (prior {}): none mapped from detections",
            prior_name(a.prior)
        );
    } else {
        outln!(
            "mapped landmarks (prior {}): {} mapped as trees ({} more off the grid), {} of {} true trees mapped (within {} m), {} false, {} duplicates; tree error RMS {:.3} m (max {:.3})",
            prior_name(a.prior),
            m.landmarks,
            m.off_grid_landmarks,
            m.trees_mapped,
            m.true_trees,
            MAPPED_TREE_RADIUS_M,
            m.false_landmarks,
            m.duplicates,
            m.rms_m,
            m.max_m
        );
    }
    for (name, t) in [
        ("all trees", &r.trees_all),
        ("observed trees", &r.trees_observed),
    ] {
        if t.trees == 0 {
            outln!("tree error, {name} (0): n/a (no trees in the map to compare)");
        } else {
            outln!(
                "tree error, {name} ({}): nominal map RMS {:.3} m (max {:.3}), SLAM RMS {:.3} m (max {:.3})",
                t.trees,
                t.nominal_rms_m,
                t.nominal_max_m,
                t.slam_rms_m,
                t.slam_max_m
            );
        }
    }
    for c in Classification::ALL {
        let k = &r.classification[c as usize];
        outln!(
            "misclassified ({}): out-of-structure as tree {} ({} of {}), tree as out-of-structure {} ({} of {})",
            c.name(),
            or_na(
                over(k.true_objects as usize, k.objects_as_trees_share()),
                4,
                "no out-of-structure hits"
            ),
            k.objects_as_trees,
            k.true_objects,
            or_na(
                over(k.true_trees as usize, k.trees_as_objects_share()),
                4,
                "no tree hits"
            ),
            k.trees_as_objects,
            k.true_trees
        );
    }
    let landmarks = eval.slam().landmarks();
    let prior: Vec<_> = landmarks
        .iter()
        .filter(|l| matches!(l.origin, grovemap::slam::LandmarkOrigin::Prior(_)))
        .collect();
    crate::commands::slam::print_totals(
        &r.totals,
        landmarks.len(),
        prior.len(),
        prior.iter().filter(|l| l.hits > 0).count(),
    );
    outln!(
        "wall time {:.2} s ({:.0}x real time)",
        wall_s,
        r.t_s / wall_s.max(1e-9)
    );

    write_json(&a.out.join("report.json"), &report_json(a, &r))?;
    super::write_timing(&a.out, vec![("wall_s", J::N(wall_s))])?;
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
    if let Some(log) = &a.log {
        write_atomic(log, |w| w.write_all(&log_text))?;
        write_atomic(&truth_path(log), |w| w.write_all(&truth_text))?;
    }
    let assoc = eval.mapped_association();
    write_atomic(&a.out.join("mapped_trees.csv"), |w| {
        writeln!(w, "id,x,y,hits,true_id,true_x,true_y,error_m")?;
        for (l, t) in &assoc {
            write!(w, "{},{},{},{}", l.id.0, l.position.x, l.position.y, l.hits)?;
            match t.and_then(|(id, d)| truth.get(id.0 as usize).map(|p| (id, p, d))) {
                Some((id, p, d)) => writeln!(w, ",{},{},{},{d}", id.0, p.x, p.y)?,
                None => writeln!(w, ",,,,")?,
            }
        }
        Ok(())
    })?;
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
    // The landmarks taken for trees (with a fitted grid, not those off it).
    let est: Vec<Point2> = landmarks
        .iter()
        .filter(|l| eval.slam().is_tree_landmark(l.id))
        .map(|l| l.position)
        .collect();
    figure(
        &a.out.join("slam.png"),
        &Figure {
            objects: &store,
            trees: &est,
            prior_trees: &truth,
            slam: &slam_path,
            odometry: &odom_path,
            truth: &true_path,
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
        &format!("simulated grove, seed {}: trajectories and trees", a.seed),
        &[
            (TrackLayer::Dots(&nominal, [170, 170, 170]), "nominal trees"),
            (TrackLayer::Dots(&truth, [0, 0, 0]), "true trees"),
            (
                TrackLayer::Line(&odom_path, [220, 40, 40]),
                "dead reckoning",
            ),
            (
                TrackLayer::Line(&true_path, [40, 160, 40]),
                "true trajectory",
            ),
            (TrackLayer::Line(&slam_path, [30, 90, 220]), "SLAM"),
        ],
        10.0,
    )?;
    outln!(
        "wrote report.json, timing.json, trajectories.csv, trees.csv, mapped_trees.csv, slam.png and tracks.png (grey nominal trees, black true trees, red dead reckoning, green truth, blue SLAM) to {}",
        a.out.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    #[test]
    fn the_truth_file_sits_beside_the_log_without_its_extension() {
        assert_eq!(
            super::truth_path(Path::new("out/run.csv")),
            Path::new("out/run.truth.csv")
        );
        assert_eq!(
            super::truth_path(Path::new("run")),
            Path::new("run.truth.csv")
        );
    }
}
