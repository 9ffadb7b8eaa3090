//! The log readers on the real data sets (CARMEN Radish logs, ETH/UCY and Edinburgh
//! pedestrians): the counts of their READMEs, their quirks reported, nothing lost.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a panic is a test failure report

mod common;

use common::shared_data;
use grovemap::ScanPoints;
use grovemap_io::{LogFormat, LogOptions, LogReader, LogRecord, LogReport, sniff_format};

fn read_all(path: &std::path::Path) -> (Vec<LogRecord>, LogReport) {
    let mut log = LogReader::open(path, None, LogOptions::default()).unwrap();
    let records = log.by_ref().collect::<Result<Vec<_>, _>>().unwrap();
    (records, log.report().clone())
}

#[test]
fn intel_log_counts_and_quirks() {
    let Some(p) = shared_data("carmen-radish-corrected/intel-corrected.log") else {
        return;
    };
    assert_eq!(sniff_format(&p).unwrap(), LogFormat::Carmen);
    let (records, r) = read_all(&p);
    // 910 FLASER lines, 4 of them stamped before their predecessor.
    assert_eq!((r.scans, r.time_backwards, r.odometry), (906, 4, 14541));
    assert_eq!((r.params, r.other["NEFF"], r.malformed), (2, 910, 0));
    assert_eq!(r.problems.len(), 4);
    assert!(r.problems[0].to_string().contains("intel-corrected.log:"));
    let mut points = ScanPoints::default();
    let mut last = f64::NEG_INFINITY;
    let mut hits = 0;
    for rec in &records {
        if let LogRecord::Scan(s) = rec {
            assert_eq!(s.ranges_m.len(), 180);
            assert!(s.stamp_s >= last);
            last = s.stamp_s;
            s.geometry()
                .unwrap()
                .project_into(&s.ranges_m, s.pose.unwrap(), &mut points)
                .unwrap();
            hits += points.points().len();
            for b in points.points() {
                // The README's pose extents plus the longest real returns.
                assert!((-40.0..40.0).contains(&b.p_world.x), "{b:?}");
                assert!((-45.0..25.0).contains(&b.p_world.y), "{b:?}");
            }
        }
    }
    assert!(
        (32.9..33.0).contains(
            &records
                .iter()
                .find_map(|r| match r {
                    LogRecord::Scan(s) => Some(s.stamp_s),
                    _ => None,
                })
                .unwrap()
        )
    );
    assert!(hits > 150_000, "{hits}");
}

#[test]
fn freiburg_logs_have_360_beams_and_the_campus_zero_stamps_are_replaced() {
    let Some(p) = shared_data("carmen-radish-corrected/freiburg-campus-corrected.log") else {
        return;
    };
    let (records, r) = read_all(&p);
    assert_eq!(
        (r.scans, r.substituted_stamps, r.time_backwards),
        (2008, 2008, 0)
    );
    let stamps: Vec<f64> = records
        .iter()
        .filter_map(|r| match r {
            LogRecord::Scan(s) => Some(s.stamp_s),
            _ => None,
        })
        .collect();
    assert_eq!(stamps[0], 0.0);
    assert_eq!(stamps[2007], 2007.0); // log order, nominal period 1 s
    let LogRecord::Scan(s) = records
        .iter()
        .find(|r| matches!(r, LogRecord::Scan(_)))
        .unwrap()
    else {
        unreachable!()
    };
    assert_eq!(s.ranges_m.len(), 360);
    assert_eq!(s.range_max_m, 80.99); // PARAM robot_front_laser_max
}

#[test]
fn pedestrian_files() {
    for (rel, rows, t0) in [
        (
            "pedestrian-trajectories/eth_univ/obsmat.txt",
            8908,
            780.0 / 15.0,
        ),
        (
            "pedestrian-trajectories/eth_hotel/obsmat.txt",
            6544,
            f64::NAN,
        ),
        (
            "pedestrian-trajectories/ucy_zara01/obsmat.txt",
            5024,
            f64::NAN,
        ),
        (
            "pedestrian-trajectories/edinburgh_forum/tracks.01Aug.csv",
            22195,
            4471.0 / 9.0,
        ),
    ] {
        let Some(p) = shared_data(rel) else {
            continue;
        };
        assert_eq!(sniff_format(&p).unwrap(), LogFormat::Pedestrians, "{rel}");
        let (records, r) = read_all(&p);
        assert_eq!((r.people, r.skipped()), (rows, 0), "{rel}");
        let LogRecord::Person(first) = records[0] else {
            panic!("{rel}")
        };
        if t0.is_finite() {
            assert!((first.observation.time_s - t0).abs() < 1e-9, "{rel}");
        }
        assert_eq!(first.observation.tag.0 as u64, first.person_id % 65536);
    }
    if let Some(p) = shared_data("pedestrian-trajectories/edinburgh_forum/tracks.01Aug.txt") {
        let msg = sniff_format(&p).unwrap_err().to_string();
        assert!(msg.contains("tracks.01Aug.csv"), "{msg}");
    }
}
