//! `grovemap slam`: landmark EKF-SLAM on a recorded dataset, against dead reckoning alone,
//! scored against GPS.
//!
//! Victoria Park: the Ackermann model of the dataset README (encoder speed and steering;
//! `L = 2.83`, `H = 0.76`, laser at `(L + a, b) = (3.78, 0.50)` m), the tree detections of every
//! scan (bearing `- pi/2` into the vehicle frame), the README's start pose aligned with the
//! first GPS fix (`(-67.6493, -41.7142)` m, 35.5 degrees), no prior map (landmarks are mapped
//! as they are confirmed). Both trajectories are compared at the valid GPS fixes
//! ([`grovemap_io::victoria::valid_gps_fixes`]) in the GPS frame as started, and again after
//! the best rigid alignment (which forgives the start heading and the unknown antenna offset).
//!
//! Measured with the defaults (release build, one core, December 2026): over the whole
//! 1548.6 s log and 4448 valid GPS fixes, dead reckoning has an RMS error of 146.4 m (92.7 m
//! after the best rigid alignment) and SLAM 6.1 m (4.7 m aligned), with 386 landmarks, in
//! about 5 to 7 s (200 to 300 times faster than real time).
//!
//! Published results to compare with, honestly: Guivant and Nebot (IEEE T-RA 17(3), 2001) ran
//! their compressed EKF over this run with the same detector and showed the estimated track
//! against the (intermittent) GPS in figures, with dead reckoning drifting by tens to hundreds
//! of metres; as far as we know they give plots and covariance bounds, not one RMS figure, and
//! we found no RMS against GPS in the public material we could search, so we cannot put a
//! published number next to ours. What can be said: the GPS itself jumps by several metres
//! (ACFR: "it is possible to see jumps"), its antenna's place on the car is not documented
//! (we compare it with the rear-axle centre) and the start heading of 35.5 degrees comes
//! from public implementations, so an RMS of a few metres is about the floor this comparison
//! can show, and the aligned figure is the fairer one for the map's shape.

use std::time::Instant;

use anyhow::{Context as _, Result, bail};
use grovemap::Point2;
use grovemap::slam::{
    AckermannGeometry, AckermannModel, EkfSlam, SlamConfig, Trajectory, TrajectoryPoint, fit_rigid,
    replay, rms_distance,
};
use grovemap_io::victoria::{START_POSE, read_victoria_park, valid_gps_fixes};
use grovemap_io::{TrackLayer, write_atomic, write_tracks_png};
use nalgebra::Matrix3;

use crate::cli::{Dataset, SlamArgs};
use crate::console::{outln, warnln};

mod log;

pub(crate) use log::{Figure, figure, print_totals};

/// The scores of one trajectory against GPS.
struct Score {
    rms_m: f64,
    rms_aligned_m: f64,
    max_m: f64,
    fixes: usize,
}

fn score(traj: &Trajectory, gps: &[(f64, Point2)]) -> Result<Score> {
    let pairs = traj.pair_with(gps);
    let rms_m = rms_distance(&pairs).context("no GPS fix inside the trajectory's time span")?;
    let max_m = pairs
        .iter()
        .map(|(_, a, b)| (a - b).norm())
        .fold(0.0, f64::max);
    let fit = fit_rigid(&pairs).context("rigid alignment")?;
    let aligned: Vec<_> = pairs
        .iter()
        .map(|&(t, a, b)| (t, fit.transform_point(a), b))
        .collect();
    Ok(Score {
        rms_m,
        rms_aligned_m: rms_distance(&aligned).unwrap_or(f64::NAN),
        max_m,
        fixes: pairs.len(),
    })
}

/// `--px-per-m` of `tracks.png` when not given.
const DEFAULT_PX_PER_M: f64 = 3.0;
/// The largest side of `tracks.png` ([`write_tracks_png`]'s limit), pixels.
const TRACKS_MAX_SIDE_PX: f64 = grovemap_io::TRACKS_MAX_MAP_PX as f64;
/// The margin [`write_tracks_png`] adds around the points on every side, metres.
const TRACKS_MARGIN_M: f64 = 10.0;

/// Width and height of a tracks picture of `points` with its margins, metres.
fn tracks_extent_m(points: &[Point2]) -> (f64, f64) {
    let finite = points.iter().filter(|p| p.x.is_finite() && p.y.is_finite());
    let (mut w, mut h) = (0.0f64, 0.0f64);
    if let (Some(x0), Some(x1), Some(y0), Some(y1)) = (
        finite.clone().map(|p| p.x).reduce(f64::min),
        finite.clone().map(|p| p.x).reduce(f64::max),
        finite.clone().map(|p| p.y).reduce(f64::min),
        finite.map(|p| p.y).reduce(f64::max),
    ) {
        (w, h) = (x1 - x0, y1 - y0);
    }
    (w + 2.0 * TRACKS_MARGIN_M, h + 2.0 * TRACKS_MARGIN_M)
}

/// The largest scale, px/m, at which a tracks picture of `points` fits
/// [`TRACKS_MAX_SIDE_PX`], rounded down to 0.01 px/m (but not to 0).
fn largest_tracks_scale(points: &[Point2]) -> f64 {
    let (w, h) = tracks_extent_m(points);
    let fit = (TRACKS_MAX_SIDE_PX - 1.0) / w.max(h);
    let rounded = (fit * 100.0).floor() / 100.0;
    if rounded > 0.0 { rounded } else { fit }
}

/// Errors if a tracks picture of `points` at `px_per_m` would exceed
/// [`TRACKS_MAX_SIDE_PX`] on a side, naming the largest scale that fits.
fn check_tracks_picture(points: &[Point2], px_per_m: f64) -> Result<()> {
    let (w, h) = tracks_extent_m(points);
    // write_tracks_png draws ceil(side * scale) + 1 pixels a side.
    if w.max(h) * px_per_m > TRACKS_MAX_SIDE_PX - 1.0 {
        bail!(
            "--px-per-m {px_per_m}: the map of tracks.png would be at least {:.0} x {:.0} pixels ({w:.0} m x {h:.0} m with its margins), over its limit of {TRACKS_MAX_SIDE_PX} per side (8000 with its axes and legend): use --px-per-m {:.2} or less, or 0 for no picture (this counts the GPS fixes and dead reckoning; if SLAM's track or landmarks reach further, the picture is drawn at the smaller scale that fits, with a warning)",
            (w * px_per_m).ceil(),
            (h * px_per_m).ceil(),
            largest_tracks_scale(points)
        );
    }
    Ok(())
}

pub fn run(a: &SlamArgs) -> Result<()> {
    if a.input.is_some() {
        return log::run(a);
    }
    match a.dataset {
        Dataset::VictoriaPark => victoria_park(a),
    }
}

fn victoria_park(a: &SlamArgs) -> Result<()> {
    anyhow::ensure!(
        a.gate > 0.0 && a.gate < 1.0,
        "--gate {} must be a probability in (0, 1)",
        a.gate
    );
    let Some(dir) = &a.data else {
        bail!("--data DIR (the dataset) or --input LOG is needed");
    };
    let max_range = a.max_range.unwrap_or(40.0);
    let _out_dir = crate::commands::create_out_dir(&a.out)?;
    let data = read_victoria_park(dir)?;
    let mut controls = data.controls();
    let mut scans = data.detections(a.range_sd, a.bearing_sd_deg.to_radians());
    if let Some(d) = a.duration_s {
        let t0 = controls.first().map_or(0.0, |c| c.0);
        controls.retain(|c| c.0 <= t0 + d);
        scans.retain(|s| s.0 <= t0 + d);
    }
    if controls.len() < 2 {
        bail!(
            "{}: fewer than 2 dead-reckoning records",
            data.dead_reckoning_file.display()
        );
    }
    let geometry = AckermannGeometry::VICTORIA_PARK;
    let model = AckermannModel::new(
        geometry,
        a.speed_sd_rel,
        a.speed_sd,
        a.steering_sd_deg.to_radians(),
        0.025,
    )?;
    let config = SlamConfig {
        sensor_m: grovemap::Vector2::new(
            a.laser_x.unwrap_or(geometry.laser_mount().x_m),
            a.laser_y.unwrap_or(geometry.laser_mount().y_m),
        ),
        gate_chi2: -2.0 * (1.0 - a.gate).ln(),
        new_landmark_chi2: a.new_landmark_chi2,
        confirm_hits: a.confirm_hits,
        max_range_m: max_range,
        ..SlamConfig::default()
    };
    let span_s = controls.last().map_or(0.0, |c| c.0) - controls[0].0;
    let t_end = controls.last().map_or(0.0, |c| c.0);
    let gps: Vec<(f64, Point2)> = valid_gps_fixes(&data.gps, a.gps_max_speed)
        .iter()
        .filter(|f| f.t_s <= t_end)
        .map(|f| (f.t_s, Point2::new(f.east_m, f.north_m)))
        .collect();
    anyhow::ensure!(
        !gps.is_empty(),
        "{}: no valid GPS fix within the run's {span_s:.0} s ({} fixes in the file; --gps-max-speed {} m/s), so there is nothing to score against",
        dir.join("aa3_gpsx.csv").display(),
        data.gps.len(),
        a.gps_max_speed
    );

    // Dead reckoning alone: the same filter with no scans.
    let started = Instant::now();
    let mut dr = EkfSlam::new(model, config, START_POSE, Matrix3::zeros())?;
    let dr_traj = replay(&mut dr, &controls, &[], |_, _| {})?;
    let dr_s = started.elapsed().as_secs_f64();
    // The picture covers at least the GPS fixes and dead reckoning: refuse a scale it cannot
    // take now, not after the SLAM run.
    let px_per_m = a.px_per_m.unwrap_or(DEFAULT_PX_PER_M);
    if px_per_m > 0.0 {
        let pts: Vec<Point2> = gps
            .iter()
            .map(|g| g.1)
            .chain(dr_traj.points().iter().map(|p| p.pose.position()))
            .collect();
        check_tracks_picture(&pts, px_per_m)?;
    }

    // SLAM.
    let bar = super::progress_bar(
        scans.len() as u64,
        "{spinner} SLAM [{bar:30}] {pos}/{len} scans ({eta})",
    )?;
    let mut slam = EkfSlam::new(model, config, START_POSE, Matrix3::zeros())?;
    let (mut matched, mut detections, mut ambiguous) = (0usize, 0usize, 0usize);
    let mut scans_used = 0usize;
    let started = Instant::now();
    let slam_traj = replay(&mut slam, &controls, &scans, |_, r| {
        scans_used += 1;
        matched += r.matched;
        ambiguous += r.ambiguous;
        detections += r.matched + r.ambiguous + r.unmatched + r.tentative + r.ignored;
        bar.inc(1);
    })?;
    let slam_s = started.elapsed().as_secs_f64();
    bar.finish_and_clear();

    let all_fixes = data.gps.iter().filter(|f| f.t_s <= t_end).count();
    let dr_score = score(&dr_traj, &gps)?;
    let slam_score = score(&slam_traj, &gps)?;
    let landmarks: Vec<_> = slam.landmarks().collect();

    // Scans outside the dead reckoning's span (before its first record) are not used.
    let unused = scans.len() - scans_used;
    outln!(
        "Victoria Park: {:.1} s of log, {} dead-reckoning records, {} scans used, {} detections in them{}",
        span_s,
        controls.len(),
        scans_used,
        detections,
        if unused > 0 {
            format!(" ({unused} scans outside the dead reckoning's time span not used)")
        } else {
            String::new()
        }
    );
    outln!(
        "GPS: {} valid fixes of {} in the span (jumps over {} m/s dropped)",
        gps.len(),
        all_fixes,
        a.gps_max_speed
    );
    for (name, s) in [("dead reckoning", &dr_score), ("SLAM", &slam_score)] {
        outln!(
            "{name:>14}: RMS {:.2} m (max {:.2} m) at {} fixes; after rigid alignment RMS {:.2} m",
            s.rms_m,
            s.max_m,
            s.fixes,
            s.rms_aligned_m
        );
    }
    outln!(
        "SLAM: {} landmarks, {} tentative; {} of {} detections matched, {} ambiguous",
        landmarks.len(),
        slam.tentative_count(),
        matched,
        detections,
        ambiguous
    );
    outln!(
        "runtime: SLAM {:.2} s ({:.0}x real time), dead reckoning {:.3} s",
        slam_s,
        span_s / slam_s.max(1e-9),
        dr_s
    );

    let write_traj = |name: &str, t: &Trajectory| -> Result<()> {
        use std::io::Write as _;
        let path = a.out.join(name);
        write_atomic(&path, |w| {
            writeln!(w, "t,x,y,theta")?;
            for TrajectoryPoint { t_s, pose } in t.points() {
                writeln!(w, "{t_s},{},{},{}", pose.x_m, pose.y_m, pose.theta_rad)?;
            }
            Ok(())
        })?;
        Ok(())
    };
    write_traj("dr_trajectory.csv", &dr_traj)?;
    write_traj("slam_trajectory.csv", &slam_traj)?;
    {
        use std::io::Write as _;
        write_atomic(&a.out.join("landmarks.csv"), |w| {
            writeln!(w, "id,x,y,sd_x,sd_y,hits")?;
            for l in &landmarks {
                writeln!(
                    w,
                    "{},{},{},{},{},{}",
                    l.id.0,
                    l.position.x,
                    l.position.y,
                    l.cov[(0, 0)].max(0.0).sqrt(),
                    l.cov[(1, 1)].max(0.0).sqrt(),
                    l.hits
                )?;
            }
            Ok(())
        })?;
        let json = format!(
            concat!(
                "{{\n  \"dataset\": \"victoria-park\",\n  \"log_s\": {},\n  \"scans\": {},\n",
                "  \"detections\": {},\n  \"matched\": {},\n  \"gps_fixes_valid\": {},\n",
                "  \"gps_fixes_total\": {},\n",
                "  \"dead_reckoning\": {{ \"rms_m\": {}, \"max_m\": {}, \"rms_aligned_m\": {} }},\n",
                "  \"slam\": {{ \"rms_m\": {}, \"max_m\": {}, \"rms_aligned_m\": {}, \"landmarks\": {}, \"runtime_s\": {}, \"real_time_factor\": {} }},\n",
                "  \"settings\": {{ \"range_sd_m\": {}, \"bearing_sd_deg\": {}, \"speed_sd_rel\": {}, \"speed_sd_mps\": {}, \"steering_sd_deg\": {}, \"max_range_m\": {}, \"gate\": {}, \"new_landmark_chi2\": {}, \"confirm_hits\": {} }}\n}}\n"
            ),
            span_s,
            scans_used,
            detections,
            matched,
            gps.len(),
            all_fixes,
            dr_score.rms_m,
            dr_score.max_m,
            dr_score.rms_aligned_m,
            slam_score.rms_m,
            slam_score.max_m,
            slam_score.rms_aligned_m,
            landmarks.len(),
            slam_s,
            span_s / slam_s.max(1e-9),
            a.range_sd,
            a.bearing_sd_deg,
            a.speed_sd_rel,
            a.speed_sd,
            a.steering_sd_deg,
            max_range,
            a.gate,
            a.new_landmark_chi2,
            a.confirm_hits
        );
        write_atomic(&a.out.join("report.json"), |w| w.write_all(json.as_bytes()))?;
    }
    if px_per_m > 0.0 {
        let pos = |t: &Trajectory| -> Vec<Point2> {
            t.points().iter().map(|p| p.pose.position()).collect()
        };
        let (dr_pts, slam_pts) = (pos(&dr_traj), pos(&slam_traj));
        let gps_pts: Vec<Point2> = gps.iter().map(|g| g.1).collect();
        let trees: Vec<Point2> = landmarks.iter().map(|l| l.position).collect();
        // The scale was checked against GPS and dead reckoning before SLAM ran; a SLAM track
        // or landmarks that went far outside them are drawn at the scale that fits instead of
        // losing the picture.
        let all: Vec<Point2> = [&gps_pts, &dr_pts, &slam_pts, &trees]
            .into_iter()
            .flatten()
            .copied()
            .collect();
        let px_per_m = if check_tracks_picture(&all, px_per_m).is_err() {
            let fit = largest_tracks_scale(&all);
            let (w, h) = tracks_extent_m(&all);
            warnln!(
                "SLAM's track or landmarks reach outside the GPS fixes and dead reckoning ({w:.0} m x {h:.0} m in all): tracks.png is drawn at {fit} px/m instead of --px-per-m {px_per_m}"
            );
            fit
        } else {
            px_per_m
        };
        let png = a.out.join("tracks.png");
        write_tracks_png(
            &png,
            "Victoria Park: SLAM and dead reckoning against GPS",
            &[
                (TrackLayer::Dots(&gps_pts, [150, 150, 150]), "GPS fixes"),
                (TrackLayer::Line(&dr_pts, [220, 40, 40]), "dead reckoning"),
                (TrackLayer::Line(&slam_pts, [30, 90, 220]), "SLAM"),
                (
                    TrackLayer::Dots(&trees, [20, 140, 40]),
                    "trees (SLAM landmarks)",
                ),
            ],
            px_per_m,
        )?;
        outln!(
            "wrote {} (grey GPS, red dead reckoning, blue SLAM, green trees)",
            png.display()
        );
    }
    outln!(
        "wrote trajectories, landmarks.csv and report.json to {}",
        a.out.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_largest_scale_fits_the_picture_and_a_larger_one_does_not() {
        // 1000 m x 10 m of points: 1020 m with the margins.
        let pts = [Point2::new(0.0, 0.0), Point2::new(1000.0, 10.0)];
        let fit = largest_tracks_scale(&pts);
        assert_eq!(fit, 7.59);
        assert!(check_tracks_picture(&pts, fit).is_ok());
        assert!(check_tracks_picture(&pts, fit + 0.01).is_err());
        // A point a million metres away: a scale below 0.01 px/m, still positive.
        let far = [Point2::new(0.0, 0.0), Point2::new(1e6, 0.0)];
        let fit = largest_tracks_scale(&far);
        assert!(fit > 0.0 && fit < 0.01, "{fit}");
        assert!(check_tracks_picture(&far, fit).is_ok());
        // Non-finite points are left out, as write_tracks_png does.
        let nan = [Point2::new(0.0, 0.0), Point2::new(f64::NAN, 1e9)];
        assert_eq!(tracks_extent_m(&nan), (20.0, 20.0));
    }
}
