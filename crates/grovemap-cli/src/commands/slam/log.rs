//! `grovemap slam --input LOG [--grove GROVE]`: landmark EKF-SLAM on any robot log
//! `grovemap map` reads ([`grovemap::slam::GroveSlam`]: odometry increments between scans,
//! gated association), from the grove (trunks detected among the hits near its trees) or,
//! without one, mapping the trunks found on the raw scans
//! ([`grovemap::slam::GroveSlam::without_prior`]); writes the corrected trajectory next to
//! the log's own (dead reckoning), the estimated trees, a figure and a summary. With
//! `--add-odometry-noise` the log's poses become the reference and SLAM runs on a seeded
//! noisy copy of them ([`grovemap::slam::NoisyOdometry`]); both tracks are scored.

use std::io::Write as _;
use std::path::Path;
use std::time::Instant;

use anyhow::{Context as _, Result, bail};
use grovemap::kde::{DensityGrid, GridSpec};
use grovemap::slam::{
    GridFit, GroveSlam, GroveSlamConfig, LandmarkOrigin, NoisyOdometry, OdometryModel, SlamTotals,
    TreeDetector,
};
use grovemap::{
    Bandwidth, FittedGrid, Kde, NearestTree as _, ObservationStore, Point2, Pose2, ScanGeometry,
};
use grovemap_io::{
    Colormap, LogOptions, LogReader, LogRecord, PlotOptions, ScanRecord, ensure_not_an_input,
    read_grove, render_heatmap, write_atomic,
};

use crate::cli::SlamArgs;
use crate::console::{outln, warnln};

/// The out-of-structure points kept for the figure's density (a bounded store, Algorithm 1).
const FIGURE_QUOTA: usize = 20_000;

/// The filter settings the arguments ask for, for trees of `trunk_radius_m`.
fn config(a: &SlamArgs, trunk_radius_m: f64) -> Result<GroveSlamConfig> {
    anyhow::ensure!(
        a.gate > 0.0 && a.gate < 1.0,
        "--gate {} must be a probability in (0, 1)",
        a.gate
    );
    anyhow::ensure!(
        trunk_radius_m > 0.0 && trunk_radius_m.is_finite(),
        "the trunk radius is {trunk_radius_m} m: the trunk detector needs a positive one (--trunk-radius; a TOML grove gives its own)"
    );
    let mut c = GroveSlamConfig::ground_robot(trunk_radius_m)?;
    let k = a.odometry_sd_rel;
    c.model = OdometryModel::new(k, 0.002, k, 0.01, 0.002).context("--odometry-sd-rel")?;
    c.slam.gate_chi2 = -2.0 * (1.0 - a.gate).ln();
    c.slam.new_landmark_chi2 = a.new_landmark_chi2;
    c.slam.confirm_hits = a.confirm_hits;
    c.slam.max_range_m = a.max_range.unwrap_or(20.0);
    c.slam.map_new_landmarks = !a.no_new_landmarks;
    c.prior_sd_m = a.prior_sd;
    c.delta_m = a.delta;
    c.detector = TreeDetector::new(
        trunk_radius_m,
        a.detector_range_sd,
        a.detector_bearing_sd_deg.to_radians(),
    )
    .context("--detector-range-sd / --detector-bearing-sd-deg")?;
    anyhow::ensure!(
        a.min_beams >= 2,
        "--min-beams {} must be at least 2",
        a.min_beams
    );
    c.segmenter = c.segmenter.with_min_beams(a.min_beams);
    c.grid = crate::parse::grid_fit(&a.grid)?;
    anyhow::ensure!(
        a.grove.is_none() || c.grid == GridFit::Off,
        "--grid {} is for runs without --grove (a prior grove is the grid)",
        a.grid
    );
    Ok(c)
}

/// One row of the trajectory: time, corrected pose, odometry pose, and the log's own pose
/// when noise was added to it.
struct Row {
    t_s: f64,
    slam: Pose2,
    odom: Pose2,
    reference: Option<Pose2>,
    /// The `--truth` position matched to the scan's stamp.
    truth: Option<Point2>,
}

/// How far from a scan's stamp a `--truth` row may be, seconds.
const TRUTH_MATCH_S: f64 = 1e-3;

/// The `--truth` file: its (time, position) rows sorted by time.
fn read_truth(path: &Path) -> Result<Vec<(f64, Point2)>> {
    let context = || format!("--truth {}", path.display());
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("reading {}", path.display()))
        .with_context(context)?;
    let mut rows: Vec<(f64, Point2)> = grovemap_io::parse_points_csv(&text, path)
        .with_context(context)?
        .into_iter()
        .map(|o| (o.time_s, o.position))
        .collect();
    anyhow::ensure!(!rows.is_empty(), "--truth {}: no rows", path.display());
    let header = text
        .lines()
        .next()
        .unwrap_or("")
        .trim_start_matches('\u{feff}');
    anyhow::ensure!(
        header
            .split(',')
            .any(|f| ["t", "t_s", "time"].contains(&f.trim().to_ascii_lowercase().as_str())),
        "--truth {}: expected a header line naming t (or t_s, time), x and y; the first line is {header:?}",
        path.display()
    );
    rows.sort_by(|a, b| a.0.total_cmp(&b.0));
    Ok(rows)
}

/// The truth position within [`TRUTH_MATCH_S`] of `t_s`, the nearest.
fn truth_at(truth: &[(f64, Point2)], t_s: f64) -> Option<Point2> {
    let i = truth.partition_point(|r| r.0 < t_s);
    [i.checked_sub(1), Some(i)]
        .into_iter()
        .flatten()
        .filter_map(|k| truth.get(k))
        .filter(|r| (r.0 - t_s).abs() <= TRUTH_MATCH_S)
        .min_by(|a, b| (a.0 - t_s).abs().total_cmp(&(b.0 - t_s).abs()))
        .map(|r| r.1)
}

/// The files `slam --input` writes into `--out`.
const OUTPUTS: [&str; 4] = ["trajectory.csv", "trees.csv", "summary.json", "slam.png"];

/// Default trunk radius of a --grove CSV, metres.
const CSV_TRUNK_RADIUS_M: f64 = 0.15;
/// Default trunk radius to detect without a grove, metres (an orchard trunk).
const NO_PRIOR_TRUNK_RADIUS_M: f64 = 0.1;

pub fn run(a: &SlamArgs) -> Result<()> {
    let Some(input) = &a.input else {
        bail!("--input LOG is missing");
    };
    for name in OUTPUTS {
        let inputs: Vec<&Path> = std::iter::once(input.as_path())
            .chain(a.grove.as_deref())
            .chain(a.truth.as_deref())
            .collect();
        ensure_not_an_input(&a.out.join(name), &inputs)?;
    }
    let truth = a.truth.as_deref().map(read_truth).transpose()?;
    let format = a
        .format
        .as_deref()
        .map(super::super::map::format)
        .transpose()?;
    let (mut slam, prior_trees) = match &a.grove {
        Some(grove_path) => {
            let grove = read_grove(grove_path, a.trunk_radius.unwrap_or(CSV_TRUNK_RADIUS_M))?;
            let prior_trees = grove.positions();
            anyhow::ensure!(
                !prior_trees.is_empty(),
                "{}: the grove has no trees",
                grove_path.display()
            );
            let config = config(a, grove.trunk_radius_m())?;
            let slam = GroveSlam::new(grove, config)
                .map_err(|e| anyhow::anyhow!("--grove {}: {e}", grove_path.display()))?;
            (slam, prior_trees)
        }
        None => {
            let r = a.trunk_radius.unwrap_or(NO_PRIOR_TRUNK_RADIUS_M);
            (GroveSlam::without_prior(config(a, r)?)?, Vec::new())
        }
    };
    let mut noise = match a.add_odometry_noise {
        Some(k) => {
            anyhow::ensure!(
                k >= 0.0 && k.is_finite(),
                "--add-odometry-noise {k} must be a fraction >= 0"
            );
            let model = OdometryModel::new(k, 0.0, k, 0.01, 0.0).context("--add-odometry-noise")?;
            Some(NoisyOdometry::new(model, a.noise_seed))
        }
        None => None,
    };
    let options = LogOptions {
        range_max_m: a.range_max,
        topic: a.topic.clone(),
        tf_odometry: a.tf_odometry.clone(),
        ..LogOptions::default()
    };
    let mut log = LogReader::open(input, format, options)?;
    crate::console::warn_bag_options_ignored(
        log.format(),
        a.topic.is_some(),
        a.tf_odometry.is_some(),
    );
    anyhow::ensure!(
        log.format() != grovemap_io::LogFormat::Pedestrians,
        "{}: a pedestrian trajectory file holds people's positions, not laser scans: SLAM needs \
         scans and odometry (`grovemap map --input {}` makes a map of the people)",
        input.display(),
        input.display()
    );
    let _out_dir = crate::commands::create_out_dir(&a.out)?;
    let total_bytes = std::fs::metadata(input)
        .with_context(|| format!("reading {}", input.display()))?
        .len();
    let bar = super::super::progress_bar(
        total_bytes,
        "{spinner} SLAM [{bar:30}] {binary_bytes}/{binary_total_bytes} ({eta}) {msg}",
    )?;
    let mut store = ObservationStore::builder()
        .quota(FIGURE_QUOTA)
        .seed(0)
        .build()?;
    let mut rows: Vec<Row> = Vec::new();
    let mut geometry: Option<(ScanRecord, ScanGeometry)> = None;
    let mut last_odom: Option<Pose2> = None;
    let (mut without_pose, mut bad_geometry, mut objects) = (0u64, 0u64, 0u64);
    let started = Instant::now();
    let mut records = 0u64;
    let mut first_stamp_s: Option<f64> = None;
    while let Some(record) = log.next() {
        records += 1;
        if records.is_multiple_of(64) {
            bar.set_position(log.bytes_read());
            bar.set_message(format!("{} scans", rows.len()));
        }
        let scan = match record? {
            LogRecord::Scan(s) => s,
            LogRecord::Odometry(o) => {
                last_odom = Some(o.pose);
                continue;
            }
            LogRecord::Person(_) => continue,
        };
        if let Some(d) = a.duration_s {
            let t0 = *first_stamp_s.get_or_insert(scan.stamp_s);
            if scan.stamp_s > t0 + d {
                break;
            }
        }
        let Some(pose) = scan.pose.or(last_odom) else {
            without_pose += 1;
            continue;
        };
        if !geometry
            .as_ref()
            .is_some_and(|(k, _)| k.same_geometry(&scan))
        {
            match scan.geometry() {
                Ok(g) => {
                    let key = ScanRecord {
                        ranges_m: vec![0.0; scan.ranges_m.len()],
                        ..scan.clone()
                    };
                    geometry = Some((key, g));
                }
                Err(e) => {
                    eprintln!(
                        "warning: {}:{}: scan skipped: {e}",
                        input.display(),
                        scan.line
                    );
                    bad_geometry += 1;
                    continue;
                }
            }
        }
        let Some((_, g)) = &geometry else { continue };
        let (pose, reference) = match &mut noise {
            Some(n) => (n.next(scan.stamp_s, pose), Some(pose)),
            None => (pose, None),
        };
        let out = slam
            .process(g, &scan.ranges_m, scan.stamp_s, pose)
            .with_context(|| format!("{}:{}: SLAM", input.display(), scan.line))?;
        objects += slam.objects().len() as u64;
        store.insert_batch(slam.objects());
        rows.push(Row {
            t_s: scan.stamp_s,
            slam: out.pose,
            odom: out.odometry_pose,
            reference,
            truth: truth.as_deref().and_then(|t| truth_at(t, scan.stamp_s)),
        });
    }
    bar.finish_and_clear();
    let elapsed_s = started.elapsed().as_secs_f64();
    crate::console::warn_unmounted(log.report());
    crate::console::warn_clock_glitches(log.report(), input);
    for p in &log.report().problems {
        eprintln!("warning: {p}");
    }
    if rows.is_empty() {
        bail!(
            "{}: no scan with a pose ({} scans read, {} without a pose){}",
            input.display(),
            log.report().scans,
            without_pose,
            super::super::map::no_pose_hint(&log, a.tf_odometry.as_ref())
        );
    }

    let t = *slam.totals();
    let landmarks = slam.landmarks();
    let tree_landmarks: Vec<Point2> = landmarks
        .iter()
        .filter(|l| slam.is_tree_landmark(l.id))
        .map(|l| l.position)
        .collect();
    let span_s = rows.last().map_or(0.0, |r| r.t_s) - rows[0].t_s;
    let corrections: Vec<f64> = rows
        .iter()
        .map(|r| (r.slam.position() - r.odom.position()).norm())
        .collect();
    let max_correction = corrections.iter().copied().fold(0.0, f64::max);
    let final_correction = corrections.last().copied().unwrap_or(0.0);
    let seen = landmarks
        .iter()
        .filter(|l| matches!(l.origin, LandmarkOrigin::Prior(_)) && l.hits > 0)
        .count();
    let moved: Vec<f64> = landmarks
        .iter()
        .filter_map(|l| match l.origin {
            LandmarkOrigin::Prior(id) if l.hits > 0 => prior_trees
                .get(id.0 as usize)
                .map(|p| (l.position - p).norm()),
            _ => None,
        })
        .collect();
    // None (null in summary.json) when no prior tree was seen: there is nothing to measure.
    let moved_rms = (!moved.is_empty())
        .then(|| (moved.iter().map(|d| d * d).sum::<f64>() / moved.len() as f64).sqrt());

    outln!(
        "read {} ({}): {} scans, {} odometry records; {} scans used ({} without a pose, {} with a bad geometry)",
        input.display(),
        log.format().name(),
        log.report().scans,
        log.report().odometry,
        rows.len(),
        without_pose,
        bad_geometry
    );
    print_totals(&t, landmarks.len(), prior_trees.len(), seen);
    if slam.has_prior() {
        outln!(
            "trees: {seen} of {} prior trees seen{}",
            prior_trees.len(),
            moved_rms.map_or_else(String::new, |m| format!(
                ", moved by {m:.3} m RMS from the prior map"
            ))
        );
    } else {
        let s = &t.segments;
        outln!(
            "no prior map: {} raw-scan segments, {} trunks (rejected: {} at the field of view's edge, {} occluded, {} too few beams, {} too wide, {} too narrow, {} bad circle fit); {} landmarks mapped",
            s.segments,
            s.trunks,
            s.fov_edge,
            s.occluded,
            s.too_few_beams,
            s.too_wide,
            s.too_narrow,
            s.bad_fit,
            landmarks.len()
        );
        match slam.fitted_grid() {
            Some(g) => outln!(
                "fitted grid ({} of {} fits held): heading {:.4} rad, spacings {:.3} m between rows x {:.3} m along them, origin ({:.3}, {:.3}), {} inliers, {} outliers at the last fit (inlier RMS {:.3} m); {} landmarks off the grid, {} trunk-shaped detections off the grid (to the store)",
                t.grid_fits.1,
                t.grid_fits.0,
                g.heading_rad,
                g.row_spacing_m,
                g.tree_spacing_m,
                g.origin.x,
                g.origin.y,
                g.inliers(),
                g.outliers(),
                g.inlier_rms_m,
                landmarks.len() - tree_landmarks.len(),
                s.off_grid
            ),
            None if t.grid_fits.0 > 0 => outln!(
                "no grid held ({} fits tried; last: {}): every trunk-shaped object is a tree",
                t.grid_fits.0,
                slam.grid_failure()
                    .map_or_else(|| "-".to_owned(), |e| e.to_string())
            ),
            None => {}
        }
    }
    let ate = |f: fn(&Row) -> Pose2| -> Option<f64> {
        let d: Vec<f64> = rows
            .iter()
            .filter_map(|r| r.reference.map(|q| (f(r).position() - q.position()).norm()))
            .collect();
        (!d.is_empty()).then(|| (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt())
    };
    let ate_odom = ate(|r| r.odom);
    let ate_slam = ate(|r| r.slam);
    let ate_truth = |f: fn(&Row) -> Pose2| -> Option<f64> {
        let d: Vec<f64> = rows
            .iter()
            .filter_map(|r| r.truth.map(|q| (f(r).position() - q).norm()))
            .collect();
        (!d.is_empty()).then(|| (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt())
    };
    let matched = rows.iter().filter(|r| r.truth.is_some()).count();
    let truth_json = match &a.truth {
        None => "null".to_owned(),
        Some(path) => {
            let (o, s) = (ate_truth(|r| r.odom), ate_truth(|r| r.slam));
            let num = |v: Option<f64>| v.map_or("null".to_owned(), |v| v.to_string());
            match (o, s) {
                (Some(o), Some(s)) => outln!(
                    "against --truth {} ({matched} of {} scans matched): ATE RMS dead reckoning {o:.3} m, SLAM {s:.3} m",
                    path.display(),
                    rows.len()
                ),
                _ => warnln!(
                    "--truth {}: no row within {TRUTH_MATCH_S} s of any scan stamp: nothing scored",
                    path.display()
                ),
            }
            if matched > 0 && matched * 2 < rows.len() {
                warnln!(
                    "--truth {}: only {matched} of {} scans have a truth row within {TRUTH_MATCH_S} s",
                    path.display(),
                    rows.len()
                );
            }
            format!(
                "{{ \"file\": \"{}\", \"matched\": {matched}, \"ate_dead_reckoning_rms_m\": {}, \"ate_slam_rms_m\": {} }}",
                json_escape(&path.display().to_string()),
                num(o),
                num(s)
            )
        }
    };
    if let (Some(o), Some(s)) = (ate_odom, ate_slam) {
        outln!(
            "against the log's own poses (noise {} of each increment, seed {}): ATE RMS dead reckoning {o:.3} m, SLAM {s:.3} m",
            a.add_odometry_noise.unwrap_or(0.0),
            a.noise_seed
        );
    }
    outln!(
        "trajectory: SLAM differs from the log's odometry by {final_correction:.3} m at the end (max {max_correction:.3} m)"
    );
    outln!(
        "out-of-structure points placed with the corrected pose: {objects} ({} kept for the figure)",
        store.len()
    );
    outln!(
        "runtime: {:.2} s for {:.1} s of log ({:.0}x real time)",
        elapsed_s,
        span_s,
        span_s / elapsed_s.max(1e-9)
    );

    write_atomic(&a.out.join("trajectory.csv"), |w| {
        let with_ref = noise.is_some();
        write!(w, "t,x,y,theta,odom_x,odom_y,odom_theta")?;
        writeln!(
            w,
            "{}{}",
            if with_ref {
                ",ref_x,ref_y,ref_theta"
            } else {
                ""
            },
            if truth.is_some() {
                ",truth_x,truth_y"
            } else {
                ""
            }
        )?;
        for r in &rows {
            write!(
                w,
                "{},{},{},{},{},{},{}",
                r.t_s,
                r.slam.x_m,
                r.slam.y_m,
                r.slam.theta_rad,
                r.odom.x_m,
                r.odom.y_m,
                r.odom.theta_rad
            )?;
            match r.reference {
                Some(q) => write!(w, ",{},{},{}", q.x_m, q.y_m, q.theta_rad)?,
                None if with_ref => write!(w, ",,,")?,
                None => {}
            }
            match (&truth, r.truth) {
                (None, _) => writeln!(w)?,
                (Some(_), Some(q)) => writeln!(w, ",{},{}", q.x, q.y)?,
                (Some(_), None) => writeln!(w, ",,")?,
            }
        }
        Ok(())
    })?;
    write_atomic(&a.out.join("trees.csv"), |w| {
        writeln!(w, "id,origin,x,y,sd_x,sd_y,hits,prior_x,prior_y,is_tree")?;
        for l in &landmarks {
            let (origin, prior) = match l.origin {
                LandmarkOrigin::Prior(id) => ("prior", prior_trees.get(id.0 as usize)),
                LandmarkOrigin::Mapped { .. } => ("mapped", None),
            };
            let prior = prior.map_or(",".to_owned(), |p| format!("{},{}", p.x, p.y));
            writeln!(
                w,
                "{},{origin},{},{},{},{},{},{prior},{}",
                l.id.0,
                l.position.x,
                l.position.y,
                l.cov[(0, 0)].max(0.0).sqrt(),
                l.cov[(1, 1)].max(0.0).sqrt(),
                l.hits,
                u8::from(slam.is_tree_landmark(l.id))
            )?;
        }
        Ok(())
    })?;
    let summary = format!(
        concat!(
            "{{\n  \"input\": \"{}\",\n  \"format\": \"{}\",\n  \"scans_read\": {},\n  \"scans_used\": {},\n",
            "  \"scans_without_pose\": {},\n  \"detections\": {},\n  \"associations\": {},\n",
            "  \"new_landmarks\": {},\n  \"rejected_by_gate\": {},\n  \"ambiguous\": {},\n",
            "  \"unmatched\": {},\n  \"tentative\": {},\n  \"ignored\": {},\n  \"landmarks\": {},\n",
            "  \"prior_trees\": {},\n  \"prior_trees_seen\": {},\n  \"prior_trees_moved_rms_m\": {},\n",
            "  \"final_correction_m\": {},\n  \"max_correction_m\": {},\n  \"out_of_structure_points\": {},\n",
            "  \"prior\": \"{}\",\n  \"segments\": {},\n  \"segments_trunks\": {},\n",
            "  \"ate_dead_reckoning_rms_m\": {},\n  \"ate_slam_rms_m\": {},\n  \"truth\": {},\n",
            "  \"grid\": {},\n",
            "  \"log_s\": {},\n  \"runtime_s\": {}\n}}\n"
        ),
        json_escape(&input.display().to_string()),
        log.format().name(),
        log.report().scans,
        rows.len(),
        without_pose,
        t.detections,
        t.matched,
        t.new_landmarks,
        t.rejected_by_gate(),
        t.ambiguous,
        t.unmatched,
        t.tentative,
        t.ignored,
        landmarks.len(),
        prior_trees.len(),
        seen,
        moved_rms.map_or("null".to_owned(), |v| v.to_string()),
        final_correction,
        max_correction,
        objects,
        if slam.has_prior() { "grove" } else { "none" },
        t.segments.segments,
        t.segments.trunks,
        ate_odom.map_or("null".to_owned(), |v| v.to_string()),
        ate_slam.map_or("null".to_owned(), |v| v.to_string()),
        truth_json,
        grid_json(
            slam.fitted_grid(),
            t.grid_fits,
            landmarks.len() - tree_landmarks.len()
        ),
        span_s,
        elapsed_s
    );
    write_atomic(&a.out.join("summary.json"), |w| {
        w.write_all(summary.as_bytes())
    })?;
    let slam_path: Vec<Point2> = rows.iter().map(|r| r.slam.position()).collect();
    let truth_path: Vec<Point2> = rows.iter().filter_map(|r| r.truth).collect();
    let odom_path: Vec<Point2> = rows.iter().map(|r| r.odom.position()).collect();
    // Without a prior map but with a fitted grid: the grid's places around the mapped trees
    // drawn where the prior trees would be, and only the landmarks taken for trees.
    let grid_places = slam
        .fitted_grid()
        .map(|g| places_around(g, &tree_landmarks))
        .unwrap_or_default();
    let (est, reference) = if slam.fitted_grid().is_some() {
        (tree_landmarks.clone(), &grid_places)
    } else {
        (landmarks.iter().map(|l| l.position).collect(), &prior_trees)
    };
    if a.px_per_m == Some(0.0) {
        outln!(
            "wrote trajectory.csv, trees.csv and summary.json to {} (no picture: --px-per-m 0)",
            a.out.display()
        );
        return Ok(());
    }
    let png = a.out.join("slam.png");
    figure_scaled(
        &png,
        &Figure {
            objects: &store,
            trees: &est,
            prior_trees: reference,
            slam: &slam_path,
            odometry: &odom_path,
            truth: &truth_path,
            title: format!(
                "SLAM on {}{}",
                file_name(input),
                if slam.has_prior() {
                    ""
                } else {
                    ", no prior map"
                }
            ),
            labels: [
                "trees (SLAM)",
                "trajectory (SLAM)",
                if slam.fitted_grid().is_some() {
                    "grid places (fitted)"
                } else {
                    "trees (prior map)"
                },
                if noise.is_some() {
                    "dead reckoning (log poses + noise)"
                } else {
                    "odometry (log)"
                },
            ],
        },
        a.px_per_m,
    )?;
    outln!(
        "wrote trajectory.csv, trees.csv, summary.json and slam.png to {}",
        a.out.display()
    );
    Ok(())
}

/// The fitted grid for `summary.json`: `{"fits_tried": .., "fits_held": ..}` plus, when a fit
/// held, heading, spacings, origin, the last fit's inliers and outliers and the landmarks off
/// the grid now.
fn grid_json(g: Option<&FittedGrid>, fits: (u64, u64), off_grid_landmarks: usize) -> String {
    let head = format!("{{\"fits_tried\": {}, \"fits_held\": {}", fits.0, fits.1);
    match g {
        None => format!("{head}}}"),
        Some(g) => format!(
            "{head}, \"heading_rad\": {}, \"row_spacing_m\": {}, \"tree_spacing_m\": {}, \"origin\": [{}, {}], \"inliers\": {}, \"outliers\": {}, \"inlier_rms_m\": {}, \"inlier_threshold_m\": {}, \"off_grid_landmarks\": {off_grid_landmarks}}}",
            g.heading_rad,
            g.row_spacing_m,
            g.tree_spacing_m,
            g.origin.x,
            g.origin.y,
            g.inliers(),
            g.outliers(),
            g.inlier_rms_m,
            g.inlier_threshold_m(0.0)
        ),
    }
}

/// The places of `g` within one spacing of the bounding box of `points` (at most 100 000).
fn places_around(g: &FittedGrid, points: &[Point2]) -> Vec<Point2> {
    let (mut lo, mut hi) = ((i64::MAX, i64::MAX), (i64::MIN, i64::MIN));
    for &p in points {
        let q = g.nearest_place(p);
        lo = (lo.0.min(q.tree), lo.1.min(q.row));
        hi = (hi.0.max(q.tree), hi.1.max(q.row));
    }
    if lo.0 > hi.0 || (hi.0 - lo.0 + 3) * (hi.1 - lo.1 + 3) > 100_000 {
        return Vec::new();
    }
    let mut out = Vec::new();
    for row in lo.1 - 1..=hi.1 + 1 {
        for tree in lo.0 - 1..=hi.0 + 1 {
            out.push(g.place(tree, row));
        }
    }
    out
}

fn file_name(p: &Path) -> String {
    p.file_name().map_or_else(
        || p.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    )
}

fn json_escape(s: &str) -> String {
    s.replace('\\', "\\\\").replace('"', "\\\"")
}

/// Prints the filter's totals.
pub(crate) fn print_totals(t: &SlamTotals, landmarks: usize, prior: usize, seen: usize) {
    outln!(
        "SLAM: {} scans, {} trunk detections, {} associated, {} rejected by the gate ({} ambiguous, {} unmatched, {} tentative), {} ignored (range or per-scan limit)",
        t.scans,
        t.detections,
        t.matched,
        t.rejected_by_gate(),
        t.ambiguous,
        t.unmatched,
        t.tentative,
        t.ignored
    );
    outln!(
        "landmarks: {landmarks} ({prior} prior trees, {seen} of them seen; {} new from detections)",
        t.new_landmarks
    );
}

/// What a SLAM figure shows.
pub(crate) struct Figure<'a> {
    /// Out-of-structure points (drawn as a density).
    pub objects: &'a ObservationStore,
    /// SLAM's tree estimates (green discs).
    pub trees: &'a [Point2],
    /// The reference trees (black rings).
    pub prior_trees: &'a [Point2],
    /// SLAM's trajectory (blue).
    pub slam: &'a [Point2],
    /// The comparison trajectory (grey).
    pub odometry: &'a [Point2],
    /// The true trajectory (thin black; empty: none).
    pub truth: &'a [Point2],
    /// The title.
    pub title: String,
    /// Legend labels of trees, trajectory, reference trees, odometry.
    pub labels: [&'a str; 4],
}

/// A heat map of the out-of-structure points (Gaussian KDE, 0.2 m or two cells) under both
/// trajectories and both sets of trees, about 800 cells across.
pub(crate) fn figure(path: &Path, f: &Figure<'_>) -> Result<()> {
    figure_scaled(path, f, None)
}

/// Narrowest and widest `slam.png` `--px-per-m` may ask for (the figure's own limits).
const FIGURE_WIDTH_PX: std::ops::RangeInclusive<u32> = 400..=20_000;

/// [`figure`], `px_per_m` pixels per metre of the drawn data across (with `None`, 1200
/// pixels wide), within [`FIGURE_WIDTH_PX`]: a scale outside them is clamped, with a note.
fn figure_scaled(path: &Path, f: &Figure<'_>, px_per_m: Option<f64>) -> Result<()> {
    let mut all: Vec<Point2> = Vec::new();
    all.extend_from_slice(f.slam);
    all.extend_from_slice(f.odometry);
    all.extend_from_slice(f.truth);
    all.extend_from_slice(f.trees);
    all.extend_from_slice(f.prior_trees);
    let (mut w, mut h) = (0.0f64, 0.0f64);
    if let (Some(x0), Some(x1), Some(y0), Some(y1)) = (
        all.iter().map(|p| p.x).reduce(f64::min),
        all.iter().map(|p| p.x).reduce(f64::max),
        all.iter().map(|p| p.y).reduce(f64::min),
        all.iter().map(|p| p.y).reduce(f64::max),
    ) {
        (w, h) = (x1 - x0, y1 - y0);
    }
    let res = (w.max(h) / 800.0).max(0.05);
    let spec = GridSpec::fit(&all, res, 3.0).context("the figure's grid")?;
    let grid = if f.objects.is_empty() {
        DensityGrid::from_values(spec, vec![0.0; spec.len()])?
    } else {
        let bw = Bandwidth::isotropic((2.0 * res).max(0.2))?;
        Kde::new(f.objects, bw).density_grid(&spec)?
    };
    let mut width_px = PlotOptions::default().width_px;
    if let Some(px) = px_per_m {
        let want = (w.max(0.0) * px).ceil();
        let (lo, hi) = (*FIGURE_WIDTH_PX.start(), *FIGURE_WIDTH_PX.end());
        width_px = want.clamp(f64::from(lo), f64::from(hi)) as u32;
        if want < f64::from(lo) || want > f64::from(hi) {
            eprintln!(
                "note: --px-per-m {px} over the {w:.1} m the picture spans asks for {want} pixels across; drawn {width_px} pixels wide (the figure takes {lo} to {hi})"
            );
        }
    }
    let options = PlotOptions {
        title: f.title.clone(),
        colormap: Colormap::WhiteRed,
        width_px,
        value_label: "out-of-structure density (1/m²)".to_owned(),
        trees: f.trees.to_vec(),
        true_trees: f.prior_trees.to_vec(),
        trajectory: f.slam.to_vec(),
        odometry: f.odometry.to_vec(),
        truth: f.truth.to_vec(),
        labels: f.labels.map(str::to_owned),
        ..PlotOptions::default()
    };
    render_heatmap(path, &grid, &options)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_scan_takes_the_nearest_truth_row_within_a_millisecond() {
        let p = |x: f64| Point2::new(x, 0.0);
        let truth = [
            (0.1, p(1.0)),
            (0.2, p(2.0)),
            (0.3000004, p(3.0)),
            (5.0, p(5.0)),
        ];
        assert_eq!(truth_at(&truth, 0.1), Some(p(1.0)));
        assert_eq!(truth_at(&truth, 0.2005), Some(p(2.0)));
        assert_eq!(truth_at(&truth, 0.3), Some(p(3.0)));
        assert_eq!(truth_at(&truth, 0.25), None);
        assert_eq!(truth_at(&truth, 0.0), None);
        assert_eq!(truth_at(&truth, 9.0), None);
        assert_eq!(truth_at(&[], 1.0), None);
    }
}
