//! ROS 2 MCAP bags written by an independent writer (`rosbags`, see
//! `tools/fixtures/make_bags.py`): scans, poses from odometry and TF, a truncated file, a
//! channel whose bytes are of another type.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;

use grovemap_io::{
    BeamLayout, Error, LogFormat, LogOptions, LogReader, LogRecord, LogReport, ProblemKind,
    ScanRecord, sniff_format,
};

fn bag(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/bags")
        .join(name)
}

fn read(name: &str, options: LogOptions) -> (Vec<LogRecord>, LogReport) {
    let mut r = LogReader::open(&bag(name), None, options).unwrap();
    let records = r.by_ref().collect::<Result<Vec<_>, _>>().unwrap();
    (records, r.report().clone())
}

fn scans(records: &[LogRecord]) -> Vec<&ScanRecord> {
    records
        .iter()
        .filter_map(|r| match r {
            LogRecord::Scan(s) => Some(s),
            _ => None,
        })
        .collect()
}

/// The robot pose of the fixtures at `t` seconds after the start: 1 m/s along x, 0.1 rad/s.
fn robot(t: f64) -> (f64, f64, f64) {
    (t, 0.0, 0.1 * t)
}

#[test]
fn mcap_is_recognised_by_magic_and_name() {
    assert_eq!(sniff_format(&bag("scans.mcap")).unwrap(), LogFormat::Mcap);
    let dir = std::env::temp_dir().join(format!("grovemap-bag-sniff-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let renamed = dir.join("scans.bin");
    std::fs::copy(bag("scans.mcap"), &renamed).unwrap();
    assert_eq!(sniff_format(&renamed).unwrap(), LogFormat::Mcap);
    let db3 = dir.join("old.db3");
    std::fs::write(&db3, b"SQLite format 3\0").unwrap();
    let msg = sniff_format(&db3).unwrap_err().to_string();
    assert!(msg.contains("sqlite3") && msg.contains("old.db3"), "{msg}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn scans_are_decoded_in_both_byte_orders_and_posed_from_odometry() {
    let (records, report) = read("scans.mcap", LogOptions::default());
    let scans = scans(&records);
    // 6 scans, the last one cut short: 5 decoded (index 4 is big-endian).
    assert_eq!(scans.len(), 5);
    assert_eq!(report.scans, 5);
    assert_eq!(report.odometry, 9);
    assert_eq!(report.malformed, 1);
    let p = &report.problems[0];
    assert_eq!(p.kind, ProblemKind::Malformed);
    assert!(
        p.message.contains("topic /scan, message 6: truncated"),
        "{}",
        p.message
    );
    assert!(p.to_string().contains("scans.mcap:"), "{p}");
    assert_eq!(report.other["/chatter (std_msgs/msg/String)"], 1);
    // NaN and +inf in each scan: counted, passed on.
    assert_eq!(report.non_finite_ranges, 10);
    for (k, s) in scans.iter().enumerate() {
        let t = 0.05 + 0.12 * k as f64;
        assert!((s.stamp_s - (100.0 + t)).abs() < 1e-6, "{}", s.stamp_s);
        assert_eq!(s.ranges_m.len(), 5);
        assert_eq!(s.ranges_m[0], 1.0 + k as f32);
        assert!(s.ranges_m[1].is_nan() && s.ranges_m[3] == f32::INFINITY);
        assert_eq!(
            s.layout,
            BeamLayout::Uniform {
                angle_min_rad: -0.5,
                angle_increment_rad: 0.25
            }
        );
        assert_eq!((s.range_min_m as f32, s.range_max_m as f32), (0.05, 30.0));
        // Interpolated robot pose composed with the 0.2 m mount of /tf_static. The fixture's
        // odometry lies on a curve and interpolation is linear: close, not exact.
        let (x, y, yaw) = robot(t);
        let pose = s.pose.expect("a pose");
        assert!((pose.theta_rad - yaw).abs() < 1e-9, "{k}: {pose:?}");
        assert!(
            (pose.x_m - (x + 0.2 * yaw.cos())).abs() < 1e-9,
            "{k}: {pose:?}"
        );
        assert!(
            (pose.y_m - (y + 0.2 * yaw.sin())).abs() < 1e-9,
            "{k}: {pose:?}"
        );
    }
    assert!(report.lines > 15);
}

#[test]
fn poses_come_from_tf_without_odometry() {
    let (records, report) = read("tf_only.mcap", LogOptions::default());
    let scans = scans(&records);
    assert_eq!((scans.len(), report.odometry, report.skipped()), (3, 5, 0));
    for s in scans {
        let t = s.stamp_s - 50.0;
        let (x, _, yaw) = robot(t);
        let pose = s.pose.unwrap();
        // No mount: the laser is at base_link.
        assert!(
            (pose.x_m - x).abs() < 1e-9 && (pose.theta_rad - yaw).abs() < 1e-9,
            "{pose:?}"
        );
    }
}

#[test]
fn a_truncated_bag_keeps_what_it_can_and_counts_the_damage() {
    let (records, report) = read("truncated.mcap", LogOptions::default());
    assert!(scans(&records).len() <= 5);
    assert!(report.malformed >= 1, "{report:?}");
    assert!(
        report
            .problems
            .iter()
            .any(|p| p.message.contains("ends early")),
        "{:?}",
        report.problems
    );
    let strict = LogReader::open(
        &bag("truncated.mcap"),
        None,
        LogOptions {
            strict: true,
            ..LogOptions::default()
        },
    )
    .unwrap();
    assert!(
        strict
            .into_iter()
            .any(|r| matches!(r, Err(Error::Log { .. })))
    );
}

#[test]
fn bytes_of_another_type_are_counted_problems_naming_topic_and_index() {
    let (records, report) = read("wrong_type.mcap", LogOptions::default());
    assert!(scans(&records).is_empty());
    assert_eq!(report.malformed, 3);
    for (i, p) in report.problems.iter().enumerate() {
        assert!(
            p.message
                .contains(&format!("topic /scan, message {}:", i + 1)),
            "{}",
            p.message
        );
    }
    assert_eq!(report.other["/scan_str (std_msgs/msg/String)"], 3);
}

#[test]
fn a_chosen_topic_must_be_a_laser_scan_in_the_bag() {
    let open = |name: &str, topic: &str| {
        let r = LogReader::open(
            &bag(name),
            None,
            LogOptions {
                topic: Some(topic.to_owned()),
                ..LogOptions::default()
            },
        )
        .unwrap();
        r.into_iter()
            .find_map(Result::err)
            .expect("an error")
            .to_string()
    };
    let msg = open("wrong_type.mcap", "/scan_str");
    assert!(
        msg.contains("/scan_str") && msg.contains("std_msgs/msg/String"),
        "{msg}"
    );
    let msg = open("scans.mcap", "/nope");
    assert!(
        msg.contains("/nope") && msg.contains("/scan (sensor_msgs/msg/LaserScan)"),
        "{msg}"
    );
    let (records, _) = read(
        "scans.mcap",
        LogOptions {
            topic: Some("/scan".to_owned()),
            ..LogOptions::default()
        },
    );
    assert_eq!(scans(&records).len(), 5);
}

#[test]
fn a_bag_without_scans_is_an_error() {
    let mut w = mcap::Writer::new(std::io::Cursor::new(Vec::new())).unwrap();
    let schema = w
        .add_schema("std_msgs/msg/String", "ros2msg", b"string data")
        .unwrap();
    let ch = w
        .add_channel(schema, "/chatter", "cdr", &Default::default())
        .unwrap();
    w.write_to_known_channel(
        &mcap::records::MessageHeader {
            channel_id: ch,
            sequence: 0,
            log_time: 1,
            publish_time: 1,
        },
        &[0, 1, 0, 0, 1, 0, 0, 0, 0],
    )
    .unwrap();
    w.finish().unwrap();
    let bytes = w.into_inner().into_inner();
    let r = LogReader::new(
        &bytes[..],
        "x.mcap".as_ref(),
        LogFormat::Mcap,
        LogOptions::default(),
    )
    .unwrap();
    let msg = r.into_iter().find_map(Result::err).unwrap().to_string();
    assert!(
        msg.contains("no sensor_msgs/msg/LaserScan topic") && msg.contains("/chatter"),
        "{msg}"
    );
}
