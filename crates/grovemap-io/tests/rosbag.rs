//! ROS 2 bags written by an independent writer (`rosbags`, see `tools/fixtures/make_bags.py`),
//! in MCAP and in the sqlite3 storage (`.db3`): scans, poses from odometry and TF, truncated
//! files, a channel whose bytes are of another type; the same bag in both storages gives the
//! same records.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};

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
    // Which topics the scans and poses came from, named (the map is in the poses' frame).
    assert_eq!(report.scan_topic.as_deref(), Some("/scan"));
    let poses = report.pose_source.as_deref().unwrap();
    assert!(
        poses.starts_with("/odom (nav_msgs/msg/Odometry, odom -> "),
        "{poses}"
    );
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
    let poses = report.pose_source.as_deref().unwrap();
    assert!(poses.ends_with(" odom -> base_link"), "{poses}");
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
    // ... and said so: the scans' frame has no transform up to base_link.
    assert_eq!(
        report.unmounted_frames,
        std::collections::BTreeMap::from([("laser".to_owned(), 3)])
    );
    // With /tf_static base_link -> laser, nothing is unmounted.
    let (_, report) = read("scans.mcap", LogOptions::default());
    assert!(report.unmounted_frames.is_empty(), "{report:?}");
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

/// `scans.mcap` rewritten without chunks, with the channel id of its `k`-th `/scan` message
/// (0-based) replaced by `orphan`, an id the bag never defines (what a recorder that lost
/// a channel record leaves); unchanged when there is no `k`-th scan.
fn with_orphan_scan(k: usize, orphan: u16) -> Vec<u8> {
    let bytes = std::fs::read(bag("scans.mcap")).unwrap();
    let mut w = mcap::WriteOptions::new()
        .use_chunks(false)
        .create(std::io::Cursor::new(Vec::new()))
        .unwrap();
    let mut ids = std::collections::BTreeMap::new();
    for m in mcap::io::MessageReader::new(&bytes[..]) {
        let m = m.unwrap();
        let id = *ids.entry(m.channel.id).or_insert_with(|| {
            let schema = m
                .channel
                .schema
                .as_ref()
                .map_or(0, |s| w.add_schema(&s.name, &s.encoding, &s.data).unwrap());
            w.add_channel(
                schema,
                &m.channel.topic,
                &m.channel.message_encoding,
                &m.channel.metadata,
            )
            .unwrap()
        });
        let header = mcap::records::MessageHeader {
            channel_id: id,
            sequence: m.sequence,
            log_time: m.log_time,
            publish_time: m.publish_time,
        };
        w.write_to_known_channel(&header, &m.data).unwrap();
    }
    w.finish().unwrap();
    let mut file = w.into_inner().into_inner();
    // Walk the records of the data section to the k-th message on /scan's channel.
    let mut at = grovemap_io::rosbag::MCAP_MAGIC.len();
    let mut seen = 0;
    let mut scan_channel = None;
    loop {
        let opcode = file[at];
        if opcode == 0x0F {
            // The data end: no k-th scan.
            return file;
        }
        let len = u64::from_le_bytes(file[at + 1..at + 9].try_into().unwrap()) as usize;
        let content = at + 9;
        if opcode == 0x04 {
            let id = u16::from_le_bytes([file[content], file[content + 1]]);
            let topic_len =
                u32::from_le_bytes(file[content + 4..content + 8].try_into().unwrap()) as usize;
            if &file[content + 8..content + 8 + topic_len] == b"/scan" {
                scan_channel = Some(id);
            }
        }
        if opcode == 0x05 {
            let id = u16::from_le_bytes([file[content], file[content + 1]]);
            if Some(id) == scan_channel {
                if seen == k {
                    file[content..content + 2].copy_from_slice(&orphan.to_le_bytes());
                    return file;
                }
                seen += 1;
            }
        }
        at = content + len;
    }
}

#[test]
fn a_message_on_an_undefined_channel_is_one_problem_and_the_bag_is_read_past_it() {
    let read_bytes = |bytes: &[u8]| {
        let mut r = LogReader::new(
            bytes,
            "orphan.mcap".as_ref(),
            LogFormat::Mcap,
            LogOptions::default(),
        )
        .unwrap();
        let records = r.by_ref().collect::<Result<Vec<_>, _>>().unwrap();
        (records, r.report().clone())
    };
    let (whole, whole_report) = read_bytes(&with_orphan_scan(usize::MAX, 0));
    let (records, report) = read_bytes(&with_orphan_scan(1, 999));
    let (whole, got) = (scans(&whole), scans(&records));
    // scans.mcap: 5 scans decode (its 6th is cut short). Losing the 2nd leaves the other 4,
    // the 3rd to 5th after the orphan included.
    assert_eq!((whole.len(), got.len()), (5, 4));
    assert_eq!(got[0].stamp_s, whole[0].stamp_s);
    for (a, b) in got[1..].iter().zip(&whole[2..]) {
        assert_eq!((a.stamp_s, &a.ranges_m[0]), (b.stamp_s, &b.ranges_m[0]));
    }
    assert_eq!(report.malformed, whole_report.malformed + 1);
    let p = report
        .problems
        .iter()
        .find(|p| p.message.contains("channel id 999"))
        .expect("the orphan is a problem");
    assert_eq!(p.kind, ProblemKind::Malformed);
    assert!(
        p.message
            .contains("a message on channel id 999, which the bag never defined: skipped"),
        "{p}"
    );
    assert!(p.to_string().contains("orphan.mcap:"), "{p}");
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
    // A relative name is resolved in the root namespace, as ROS does: `scan` is `/scan`.
    for topic in ["/scan", "scan"] {
        let (records, _) = read(
            "scans.mcap",
            LogOptions {
                topic: Some(topic.to_owned()),
                ..LogOptions::default()
            },
        );
        assert_eq!(scans(&records).len(), 5, "{topic}");
    }
    let msg = open("scans.mcap", "/can");
    assert!(msg.contains("/can"), "{msg}");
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
    // Bytes that are not a bag at all, and a bag damaged before its first scan: errors.
    for bytes in [&b"previous contents"[..], &bytes[..bytes.len() / 3]] {
        let r = LogReader::new(
            bytes,
            "x.mcap".as_ref(),
            LogFormat::Mcap,
            LogOptions::default(),
        )
        .unwrap();
        let e = r.into_iter().find_map(Result::err).expect("an error");
        let msg = e.to_string();
        assert!(matches!(e, Error::BagStorage { .. }), "{e:?}");
        assert!(
            msg.starts_with("x.mcap: the bag ends early or is damaged after message")
                && msg.contains("no sensor_msgs/msg/LaserScan topic before that"),
            "{msg}"
        );
    }
}

// ---- The sqlite3 storage (.db3) ----

/// A temporary directory removed at the end of the test.
struct Scratch(PathBuf);

impl Scratch {
    fn new(name: &str) -> Self {
        let d = std::env::temp_dir().join(format!("grovemap-db3-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        Self(d)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// The records as text (NaN ranges compare equal as text) and the report without the paths.
fn comparable(path: &Path, options: LogOptions) -> (Vec<String>, LogReport) {
    let mut r = LogReader::open(path, None, options).unwrap();
    let records = r
        .by_ref()
        .map(|x| format!("{:?}", x.unwrap()))
        .collect::<Vec<_>>();
    let mut report = r.report().clone();
    for p in &mut report.problems {
        p.path = PathBuf::new();
    }
    (records, report)
}

#[test]
fn db3_is_recognised_as_file_directory_and_metadata() {
    for p in [
        "db3/scans",
        "db3/scans/metadata.yaml",
        "db3/scans/scans.db3",
    ] {
        assert_eq!(sniff_format(&bag(p)).unwrap(), LogFormat::Db3, "{p}");
    }
    let dir = Scratch::new("sniff");
    let renamed = dir.0.join("scans.bin");
    std::fs::copy(bag("db3/scans/scans.db3"), &renamed).unwrap();
    assert_eq!(sniff_format(&renamed).unwrap(), LogFormat::Db3);
    assert_eq!(
        comparable(&renamed, LogOptions::default()).0,
        comparable(&bag("db3/scans/scans.db3"), LogOptions::default()).0
    );
    // A bag directory of the MCAP storage reads its .mcap file.
    let mcap_dir = Scratch::new("mcap-dir");
    std::fs::copy(bag("scans.mcap"), mcap_dir.0.join("run_0.mcap")).unwrap();
    assert_eq!(sniff_format(&mcap_dir.0).unwrap(), LogFormat::Mcap);
    assert_eq!(
        comparable(&mcap_dir.0, LogOptions::default()).0,
        comparable(&bag("scans.mcap"), LogOptions::default()).0
    );
}

#[test]
fn db3_and_mcap_bags_give_identical_records_and_reports() {
    for (db3, mcap) in [
        ("db3/scans", "scans.mcap"),
        ("db3/tf_only", "tf_only.mcap"),
        ("db3/wrong_type", "wrong_type.mcap"),
    ] {
        let want = comparable(&bag(mcap), LogOptions::default());
        assert!(!want.0.is_empty() || want.1.malformed > 0, "{mcap}");
        for input in [
            bag(db3),
            bag(db3).join("metadata.yaml"),
            bag(db3).join(format!("{}.db3", &db3[4..])),
        ] {
            let got = comparable(&input, LogOptions::default());
            assert_eq!(got.0, want.0, "{}", input.display());
            assert_eq!(got.1, want.1, "{}", input.display());
        }
    }
    // The problems name the file as given.
    let (_, report) = read("db3/scans", LogOptions::default());
    assert!(
        report.problems[0].to_string().contains("db3/scans:"),
        "{}",
        report.problems[0]
    );
    // A chosen topic works the same.
    let topic = LogOptions {
        topic: Some("/scan".to_owned()),
        ..LogOptions::default()
    };
    assert_eq!(
        comparable(&bag("db3/scans"), topic.clone()).0,
        comparable(&bag("scans.mcap"), topic).0
    );
}

#[test]
fn a_split_db3_bag_is_read_file_after_file() {
    let dir = Scratch::new("split");
    std::fs::copy(bag("db3/tf_only/tf_only.db3"), dir.0.join("run_0.db3")).unwrap();
    std::fs::copy(bag("db3/scans/scans.db3"), dir.0.join("run_1.db3")).unwrap();
    let (records, report) = {
        let mut r = LogReader::open(&dir.0, None, LogOptions::default()).unwrap();
        let v = r.by_ref().collect::<Result<Vec<_>, _>>().unwrap();
        (v, r.report().clone())
    };
    let scans = scans(&records);
    assert_eq!(scans.len(), 3 + 5);
    assert!(scans.windows(2).all(|w| w[0].stamp_s < w[1].stamp_s));
    assert_eq!(report.lines, 8 + 17);
    assert_eq!(report.malformed, 1);
}

#[test]
fn a_split_mcap_bag_is_read_file_after_file() {
    // As the split .db3 bag above: each file its own MCAP, read in the order of its number,
    // as a directory and through its metadata.yaml.
    let dir = Scratch::new("split-mcap");
    std::fs::copy(bag("tf_only.mcap"), dir.0.join("run_0.mcap")).unwrap();
    std::fs::copy(bag("scans.mcap"), dir.0.join("run_1.mcap")).unwrap();
    let read_all = |p: &Path| {
        let mut r = LogReader::open(p, None, LogOptions::default()).unwrap();
        let v = r.by_ref().collect::<Result<Vec<_>, _>>().unwrap();
        (v, r.report().clone())
    };
    let (records, report) = read_all(&dir.0);
    let got = scans(&records);
    assert_eq!(got.len(), 3 + 5);
    assert!(got.windows(2).all(|w| w[0].stamp_s < w[1].stamp_s));
    // The second file's message indices follow the first's.
    assert!(got.windows(2).all(|w| w[0].line < w[1].line));
    assert_eq!(report.malformed, 1);
    let (alone, _) = read(
        "scans.mcap",
        LogOptions {
            ..LogOptions::default()
        },
    );
    assert_eq!(scans(&alone).len(), 5);
    std::fs::write(
        dir.0.join("metadata.yaml"),
        "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: mcap\n  relative_file_paths:\n    - run_0.mcap\n    - run_1.mcap\n",
    )
    .unwrap();
    let (records, _) = read_all(&dir.0.join("metadata.yaml"));
    assert_eq!(scans(&records).len(), 8);
}

fn open_error(path: &Path, options: LogOptions) -> Error {
    match LogReader::open(path, None, options) {
        Ok(r) => r.into_iter().find_map(Result::err).expect("an error"),
        Err(e) => e,
    }
}

#[test]
fn a_truncated_db3_keeps_what_it_can_and_names_the_file() {
    let (records, report) = read("db3/truncated.db3", LogOptions::default());
    let (full, _) = read("db3/scans", LogOptions::default());
    assert!(
        records.len() < full.len(),
        "{} of {}",
        records.len(),
        full.len()
    );
    assert!(report.malformed >= 1, "{report:?}");
    // SQLite reads the pages that are there: the damage shows as its "database disk image is
    // malformed", or as a row of the zero-filled partial last page (a NULL timestamp).
    let p = report
        .problems
        .iter()
        .find(|p| {
            p.message
                .contains("the bag ends early or is damaged after message")
        })
        .unwrap_or_else(|| panic!("{report:#?}"));
    assert!(p.message.contains("truncated.db3"), "{p}");
    // The readable messages are those of the whole bag (a scan near the cut may lack the pose
    // after it, so poses are left out of the comparison).
    let without_pose = |r: &LogRecord| match r {
        LogRecord::Scan(s) => format!(
            "{:?}",
            ScanRecord {
                pose: None,
                ..s.clone()
            }
        ),
        other => format!("{other:?}"),
    };
    let full: Vec<String> = full.iter().map(without_pose).collect();
    let kept: Vec<String> = records.iter().map(without_pose).collect();
    assert!(!kept.is_empty());
    for k in &kept {
        assert!(full.contains(k), "{k}");
    }
    // Cut so early that no message is readable: an error naming the file.
    let dir = Scratch::new("cut");
    let cut = dir.0.join("cut.db3");
    let bytes = std::fs::read(bag("db3/scans/scans.db3")).unwrap();
    std::fs::write(&cut, &bytes[..bytes.len() * 3 / 4]).unwrap();
    let e = LogReader::open(&cut, None, LogOptions::default()).unwrap_err();
    let msg = e.to_string();
    assert!(matches!(e, Error::BagStorage { .. }), "{e:?}");
    assert!(
        msg.contains("cut.db3") && msg.contains("database disk image is malformed"),
        "{msg}"
    );
}

#[test]
fn a_db3_that_is_not_a_rosbag2_database_is_a_clear_error() {
    let dir = Scratch::new("not-sqlite");
    let text = dir.0.join("notes.db3");
    std::fs::write(&text, "these are notes, not a database\n".repeat(100)).unwrap();
    let e = open_error(&text, LogOptions::default());
    let msg = e.to_string();
    assert!(matches!(e, Error::BagStorage { .. }), "{e:?}");
    assert!(
        msg.contains("notes.db3") && msg.contains("not an SQLite database"),
        "{msg}"
    );

    let e = open_error(&bag("db3/no_messages_table.db3"), LogOptions::default());
    let msg = e.to_string();
    assert!(
        msg.contains("no_messages_table.db3") && msg.contains("no messages table"),
        "{msg}"
    );
}

#[test]
fn messages_on_a_topic_missing_from_the_topics_table_are_counted() {
    let (records, report) = read("db3/missing_topic.db3", LogOptions::default());
    // The 9 odometry messages name a topic id that is not there: the scans have no pose.
    assert_eq!(report.odometry, 0);
    assert_eq!(report.malformed, 9 + 1);
    let missing: Vec<_> = report
        .problems
        .iter()
        .filter(|p| p.message.contains("which is not in the topics table"))
        .collect();
    assert_eq!(missing.len(), 9);
    assert!(
        missing[0].message.contains("missing_topic.db3"),
        "{}",
        missing[0]
    );
    let scans = scans(&records);
    assert_eq!(scans.len(), 5);
    assert!(scans.iter().all(|s| s.pose.is_none()));
}

#[test]
fn a_chosen_topic_must_be_in_the_db3_and_a_laser_scan_in_cdr() {
    let topic = |t: &str| LogOptions {
        topic: Some(t.to_owned()),
        ..LogOptions::default()
    };
    // Checked when the bag is opened, before any message is read.
    let e = LogReader::open(&bag("db3/scans"), None, topic("/nope")).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("/nope") && msg.contains("/scan (sensor_msgs/msg/LaserScan)"),
        "{msg}"
    );
    let msg = open_error(&bag("db3/wrong_type"), topic("/scan_str")).to_string();
    assert!(
        msg.contains("/scan_str") && msg.contains("std_msgs/msg/String"),
        "{msg}"
    );
    // A LaserScan topic in another serialization format.
    let msg = open_error(&bag("db3/protobuf"), LogOptions::default()).to_string();
    assert!(
        msg.contains("no sensor_msgs/msg/LaserScan topic with CDR encoding")
            && msg.contains("serialization format \"protobuf\""),
        "{msg}"
    );
    let msg = open_error(&bag("db3/protobuf"), topic("/scan")).to_string();
    assert!(msg.contains("\"protobuf\" encoding"), "{msg}");
}

#[test]
fn metadata_that_contradicts_the_bag_is_a_clear_error() {
    let original = std::fs::read_to_string(bag("db3/scans/metadata.yaml")).unwrap();
    let cases = [
        (
            "storage_identifier: sqlite3",
            "storage_identifier: rosbag_v1",
            "\"rosbag_v1\"",
        ),
        (
            "compression_mode: ''",
            "compression_mode: file",
            "compressed bag",
        ),
        ("- scans.db3", "- gone.db3", "gone.db3, which is not there"),
    ];
    for (from, to, expect) in cases {
        let dir = Scratch::new("meta");
        std::fs::copy(bag("db3/scans/scans.db3"), dir.0.join("scans.db3")).unwrap();
        assert!(original.contains(from), "{from}");
        std::fs::write(dir.0.join("metadata.yaml"), original.replacen(from, to, 1)).unwrap();
        let e = open_error(&dir.0, LogOptions::default());
        let msg = e.to_string();
        assert!(matches!(e, Error::BagStorage { .. }), "{e:?}");
        assert!(
            msg.contains("metadata.yaml") && msg.contains(expect),
            "{msg}"
        );
    }
    // A serialization format that disagrees with the topics table.
    let dir = Scratch::new("meta-format");
    std::fs::copy(bag("db3/scans/scans.db3"), dir.0.join("scans.db3")).unwrap();
    let yaml = original.replacen(
        "name: /scan\n      offered_qos_profiles: []\n      serialization_format: cdr",
        "name: /scan\n      offered_qos_profiles: []\n      serialization_format: protobuf",
        1,
    );
    assert_ne!(yaml, original);
    std::fs::write(dir.0.join("metadata.yaml"), yaml).unwrap();
    let msg = open_error(&dir.0, LogOptions::default()).to_string();
    assert!(
        msg.contains("scans.db3") && msg.contains("/scan") && msg.contains("\"protobuf\""),
        "{msg}"
    );
}

/// The map file bytes of a bag: every scan projected from its pose, one store period each.
fn map_bytes(path: &Path) -> Vec<u8> {
    use grovemap::{BandwidthChoice, BandwidthRule, ObjectMap, Observation, ObservationStore};
    let store = ObservationStore::builder()
        .quota(7)
        .alpha(0.9)
        .seed(11)
        .build()
        .unwrap();
    let mut map = ObjectMap::new(store, BandwidthChoice::Rule(BandwidthRule::Scott));
    let mut points = grovemap::ScanPoints::default();
    for r in LogReader::open(path, None, LogOptions::default()).unwrap() {
        let LogRecord::Scan(s) = r.unwrap() else {
            continue;
        };
        let Some(pose) = s.pose else { continue };
        s.geometry()
            .unwrap()
            .project_into(&s.ranges_m, pose, &mut points)
            .unwrap();
        let batch: Vec<Observation> = points
            .points()
            .iter()
            .map(|b| Observation::new(b.p_world.x, b.p_world.y, s.stamp_s))
            .collect();
        map.insert_batch(&batch);
    }
    assert!(map.store().offered() > 0);
    grovemap_io::encode_map(&map)
}

#[test]
fn db3_and_mcap_bags_give_identical_maps() {
    for (db3, mcap) in [("db3/scans", "scans.mcap"), ("db3/tf_only", "tf_only.mcap")] {
        assert_eq!(map_bytes(&bag(db3)), map_bytes(&bag(mcap)), "{db3}");
    }
}

/// The raw messages of a fixture bag on `topic`, in file order.
fn raw_messages(name: &str, topic: &str) -> Vec<Vec<u8>> {
    let bytes = std::fs::read(bag(name)).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .filter_map(|m| {
            let m = m.unwrap();
            (m.channel.topic == topic).then(|| m.data.into_owned())
        })
        .collect()
}

#[test]
fn the_encoders_write_the_bytes_rosbags_writes() {
    use grovemap_io::rosbag::{
        LaserScanMsg, StampedPose, decode_laser_scan, encode_laser_scan, encode_odometry,
        encode_tf_message,
    };
    let pose = |t: f64, parent: &str, child: &str, (x, y, yaw): (f64, f64, f64)| StampedPose {
        stamp_s: t,
        parent: parent.into(),
        child: child.into(),
        x_m: x,
        y_m: y,
        yaw_rad: yaw,
        flipped: false,
    };
    // /tf_static: base_link -> laser at 0.2 m, stamped 100 s (make_bags.py's fill_scans).
    let tf = raw_messages("scans.mcap", "/tf_static");
    let ours = encode_tf_message(&[pose(100.0, "base_link", "laser", (0.2, 0.0, 0.0))]);
    assert_eq!(ours, tf[0]);
    // /odom at t0 + 0.1 i: the pose of robot(t - t0), twist (1, 0, 0), (0, 0, 0.1).
    let odom = raw_messages("scans.mcap", "/odom");
    assert_eq!(odom.len(), 9);
    for (i, m) in odom.iter().enumerate() {
        let t = 100.0 + 0.1 * i as f64;
        let ours = encode_odometry(&pose(t, "odom", "base_link", robot(t - 100.0)), 1.0, 0.1);
        assert_eq!(&ours, m, "odometry {i}");
    }
    // /tf of tf_only.mcap: odom -> base_link at t0 + 0.2 i.
    let tf = raw_messages("tf_only.mcap", "/tf");
    for (i, m) in tf.iter().enumerate() {
        let t = 50.0 + 0.2 * i as f64;
        let ours = encode_tf_message(&[pose(t, "odom", "base_link", robot(t - 50.0))]);
        assert_eq!(&ours, m, "tf {i}");
    }
    // /scan: the same bytes up to the intensities (the fixtures have 5, ours none).
    let scans = raw_messages("scans.mcap", "/scan");
    for (k, m) in scans.iter().enumerate().take(4) {
        let decoded: LaserScanMsg = decode_laser_scan(m).unwrap();
        let ours = encode_laser_scan(&decoded, 0.1);
        let n = ours.len() - 4;
        assert_eq!(ours[..n], m[..n], "scan {k}");
        assert_eq!(ours[n..], [0, 0, 0, 0], "scan {k}: no intensities");
    }
}

#[test]
fn a_written_bag_reads_back_scan_for_scan_posed_from_its_odometry() {
    use grovemap::Pose2;
    use grovemap_io::rosbag::{BagTopics, BagWriter, LaserScanMsg};
    let dir = std::env::temp_dir().join(format!("grovemap-bag-write-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("written.mcap");
    let mount = Pose2::new(0.16, 0.05, 0.0);
    let mut w = BagWriter::new(
        std::fs::File::create(&path).unwrap(),
        BagTopics::default(),
        mount,
    )
    .unwrap();
    // Odometry at 50 Hz, scans at 10 Hz between odometry stamps; ground truth at 50 Hz.
    let odom = |t: f64| Pose2::new(0.5 * t, 0.02 * t * t, 0.3 * t);
    let mut expected = Vec::new();
    for i in 0..=100 {
        let t = 0.02 * i as f64;
        w.write_odometry(t, odom(t), 0.5, 0.3).unwrap();
        w.write_ground_truth(t, Pose2::new(0.5 * t + 0.1, 0.0, 0.0))
            .unwrap();
        if i % 5 == 2 && i < 100 {
            let ts = t + 0.01;
            let ranges: Vec<f32> = (0..181)
                .map(|b| {
                    if b % 7 == 0 {
                        f32::INFINITY
                    } else {
                        1.0 + (b + i) as f32 * 0.01
                    }
                })
                .collect();
            let half = std::f32::consts::FRAC_PI_2;
            w.write_scan(
                &LaserScanMsg {
                    stamp_s: ts,
                    frame_id: "laser".into(),
                    angle_min_rad: -half,
                    angle_max_rad: half,
                    angle_increment_rad: 1f32.to_radians(),
                    range_min_m: 0.05,
                    range_max_m: 30.0,
                    ranges_m: ranges.clone(),
                },
                0.1,
            )
            .unwrap();
            expected.push((ts, ranges));
        }
    }
    assert_eq!(w.messages(), 1 + 101 * 2 + 20);
    w.finish().unwrap();

    let mut r = LogReader::open(&path, None, LogOptions::default()).unwrap();
    let records = r.by_ref().collect::<Result<Vec<_>, _>>().unwrap();
    let report = r.report().clone();
    let scans = scans(&records);
    assert_eq!(scans.len(), expected.len());
    assert_eq!(
        (report.scans, report.odometry, report.malformed),
        (20, 101, 0)
    );
    assert!(
        report
            .other
            .iter()
            .any(|(k, n)| k.contains("/ground_truth/pose") && *n == 101),
        "{:?}",
        report.other
    );
    for (s, (ts, ranges)) in scans.iter().zip(&expected) {
        assert!((s.stamp_s - ts).abs() < 1e-9);
        assert_eq!(s.ranges_m, *ranges);
        assert_eq!(s.range_max_m, 30.0);
        // Interpolated halfway between two odometry stamps, then the mount.
        let (a, b) = (odom(ts - 0.01), odom(ts + 0.01));
        let robot = Pose2::new(
            0.5 * (a.x_m + b.x_m),
            0.5 * (a.y_m + b.y_m),
            0.5 * (a.theta_rad + b.theta_rad),
        );
        let want = robot.compose(&mount);
        let got = s.pose.unwrap();
        assert!((got.x_m - want.x_m).abs() < 1e-9, "{got:?} {want:?}");
        assert!((got.y_m - want.y_m).abs() < 1e-9, "{got:?} {want:?}");
        assert!(
            (got.theta_rad - want.theta_rad).abs() < 1e-9,
            "{got:?} {want:?}"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A bag of `(topic, type, log time s, message)` written with the `mcap` crate.
fn write_test_bag(path: &Path, messages: &[(&str, &str, f64, Vec<u8>)]) {
    let mut w = mcap::Writer::new(std::io::BufWriter::new(
        std::fs::File::create(path).unwrap(),
    ))
    .unwrap();
    let mut channels = std::collections::BTreeMap::new();
    for (seq, (topic, ty, t, data)) in messages.iter().enumerate() {
        let id = *channels.entry(*topic).or_insert_with(|| {
            let schema = w.add_schema(ty, "ros2msg", b"").unwrap();
            w.add_channel(schema, topic, "cdr", &Default::default())
                .unwrap()
        });
        let ns = (t * 1e9).round() as u64;
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: id,
                sequence: seq as u32,
                log_time: ns,
                publish_time: ns,
            },
            data,
        )
        .unwrap();
    }
    w.finish().unwrap();
}

/// The planar transform `parent -> child` at `t`, as a TF message holds it.
fn tf(t: f64, parent: &str, child: &str, p: grovemap::Pose2) -> grovemap_io::rosbag::StampedPose {
    grovemap_io::rosbag::StampedPose {
        stamp_s: t,
        parent: parent.into(),
        child: child.into(),
        x_m: p.x_m,
        y_m: p.y_m,
        yaw_rad: p.theta_rad,
        flipped: false,
    }
}

#[test]
fn an_upside_down_scanner_is_mirrored_as_tf2_would_place_its_points() {
    use grovemap::Pose2;
    use grovemap_io::rosbag::{
        LaserScanMsg, encode_laser_scan, encode_odometry, encode_tf_message,
    };
    // base_link -> laser: 0.2 m ahead, yawed 0.5 rad and rolled by pi (mounted upside down,
    // common on field robots). tf2 maps a beam at laser angle a, range r to
    // (0.2 + r cos(0.5 - a), r sin(0.5 - a)) in base_link: R_z(0.5) R_x(pi) (r cos a, r sin a, 0).
    let flipped = |flip: bool| grovemap_io::rosbag::StampedPose {
        flipped: flip,
        ..tf(0.0, "base_link", "laser", Pose2::new(0.2, 0.0, 0.5))
    };
    let (a0, da, ranges) = (
        -1.0f32,
        0.25f32,
        vec![1.0f32, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0],
    );
    let dir = Scratch::new("upside-down");
    for flip in [false, true] {
        let mut msgs = vec![(
            "/tf_static",
            "tf2_msgs/msg/TFMessage",
            0.0,
            encode_tf_message(&[flipped(flip)]),
        )];
        for i in 0..=4 {
            let t = 0.1 * f64::from(i);
            let pose = tf(t, "odom", "base_link", Pose2::new(0.0, 0.0, 0.0));
            msgs.push((
                "/odom",
                "nav_msgs/msg/Odometry",
                t,
                encode_odometry(&pose, 0.0, 0.0),
            ));
            if i == 2 {
                let scan = LaserScanMsg {
                    stamp_s: t,
                    frame_id: "laser".into(),
                    angle_min_rad: a0,
                    angle_max_rad: a0 + da * (ranges.len() - 1) as f32,
                    angle_increment_rad: da,
                    range_min_m: 0.05,
                    range_max_m: 30.0,
                    ranges_m: ranges.clone(),
                };
                msgs.push((
                    "/scan",
                    "sensor_msgs/msg/LaserScan",
                    t,
                    encode_laser_scan(&scan, 0.1),
                ));
            }
        }
        let path = dir.0.join(format!("flip-{flip}.mcap"));
        write_test_bag(&path, &msgs);
        let mut r = LogReader::open(&path, None, LogOptions::default()).unwrap();
        let records = r.by_ref().collect::<Result<Vec<_>, _>>().unwrap();
        let s = scans(&records)[0].clone();
        let geometry = s.geometry().unwrap();
        let mut pts = grovemap::ScanPoints::default();
        geometry
            .project_into(&s.ranges_m, s.pose.unwrap(), &mut pts)
            .unwrap();
        for (i, pt) in pts.points().iter().enumerate() {
            let (a, d) = (f64::from(a0 + da * i as f32), f64::from(ranges[i]));
            let yaw = if flip { 0.5 - a } else { 0.5 + a };
            let want = grovemap::Point2::new(0.2 + d * yaw.cos(), d * yaw.sin());
            assert!(
                (pt.p_world - want).norm() < 1e-5,
                "flipped {flip}, beam {i}: {:?} against tf2's {want:?}",
                pt.p_world
            );
        }
    }
}

#[test]
fn a_turtlebot_tree_mounts_the_scanner_through_base_footprint() {
    use grovemap::Pose2;
    use grovemap_io::rosbag::{
        LaserScanMsg, encode_laser_scan, encode_odometry, encode_tf_message,
    };
    // REP 120 / TurtleBot: odom -> base_footprint (moving), base_footprint -> base_link and
    // base_link -> base_scan (static, the scanner turned a quarter left).
    let up = Pose2::new(0.1, 0.0, 0.0);
    let scanner = Pose2::new(-0.064, 0.02, std::f64::consts::FRAC_PI_2);
    let robot = |t: f64| Pose2::new(0.5 * t, 0.1 * t, 0.2 * t);
    let statics = |ns: &str| {
        encode_tf_message(&[
            tf(
                0.0,
                &format!("{ns}base_footprint"),
                &format!("{ns}base_link"),
                up,
            ),
            tf(
                0.0,
                &format!("{ns}base_link"),
                &format!("{ns}base_scan"),
                scanner,
            ),
        ])
    };
    let scan = |t: f64, ns: &str| {
        encode_laser_scan(
            &LaserScanMsg {
                stamp_s: t,
                frame_id: format!("{ns}base_scan"),
                angle_min_rad: -1.0,
                angle_max_rad: 1.0,
                angle_increment_rad: 0.5,
                range_min_m: 0.05,
                range_max_m: 30.0,
                ranges_m: vec![1.0; 5],
            },
            0.2,
        )
    };
    let dir = std::env::temp_dir().join(format!("grovemap-bag-tree-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (via_odometry, ns) in [(false, ""), (true, ""), (false, "robot1/")] {
        let mut msgs = vec![("/tf_static", "tf2_msgs/msg/TFMessage", 0.0, statics(ns))];
        for i in 0..=20 {
            let t = 0.1 * i as f64;
            let (odom, base) = (format!("{ns}odom"), format!("{ns}base_footprint"));
            let pose = tf(t, &odom, &base, robot(t));
            msgs.push(if via_odometry {
                (
                    "/odom",
                    "nav_msgs/msg/Odometry",
                    t,
                    encode_odometry(&pose, 0.5, 0.2),
                )
            } else {
                (
                    "/tf",
                    "tf2_msgs/msg/TFMessage",
                    t,
                    encode_tf_message(&[pose]),
                )
            });
            if i % 2 == 1 && i < 20 {
                msgs.push((
                    "/scan",
                    "sensor_msgs/msg/LaserScan",
                    t + 0.05,
                    scan(t + 0.05, ns),
                ));
            }
        }
        let path = dir.join(format!("tree-{via_odometry}-{}.mcap", ns.len()));
        write_test_bag(&path, &msgs);
        let mut r = LogReader::open(&path, None, LogOptions::default()).unwrap();
        let records = r.by_ref().collect::<Result<Vec<_>, _>>().unwrap();
        let scans = scans(&records);
        assert_eq!(scans.len(), 10, "via odometry: {via_odometry}");
        for s in scans {
            // Interpolated halfway between two poses (exact: the motion is linear in time).
            let want = robot(s.stamp_s).compose(&up).compose(&scanner);
            let got = s.pose.unwrap();
            assert!(
                (got.x_m - want.x_m).abs() < 1e-9
                    && (got.y_m - want.y_m).abs() < 1e-9
                    && (got.theta_rad - want.theta_rad).abs() < 1e-9,
                "via odometry {via_odometry}: {got:?} against {want:?}"
            );
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn other_odometry_frame_names_are_taken_when_named() {
    use grovemap::Pose2;
    use grovemap_io::rosbag::{LaserScanMsg, encode_laser_scan, encode_tf_message};
    let robot = |t: f64| Pose2::new(0.5 * t, 0.0, 0.1 * t);
    let mut msgs = Vec::new();
    for i in 0..=10 {
        let t = 0.1 * i as f64;
        let p = robot(t);
        let pose = tf(t, "odom_combined", "base_link", p);
        msgs.push((
            "/tf",
            "tf2_msgs/msg/TFMessage",
            t,
            encode_tf_message(&[pose]),
        ));
        if i % 2 == 1 {
            let scan = LaserScanMsg {
                stamp_s: t + 0.05,
                frame_id: "base_link".into(),
                angle_min_rad: -1.0,
                angle_max_rad: 1.0,
                angle_increment_rad: 1.0,
                range_min_m: 0.05,
                range_max_m: 30.0,
                ranges_m: vec![2.0; 3],
            };
            let m = encode_laser_scan(&scan, 0.2);
            msgs.push(("/scan", "sensor_msgs/msg/LaserScan", t + 0.05, m));
        }
    }
    let dir = std::env::temp_dir().join(format!("grovemap-bag-odomframe-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("combined.mcap");
    write_test_bag(&path, &msgs);
    let read = |options: LogOptions| {
        let mut r = LogReader::open(&path, None, options).unwrap();
        r.by_ref().collect::<Result<Vec<_>, _>>().unwrap()
    };
    // By default `odom_combined` is not an odometry frame: no scan has a pose, and the report
    // lists the transform to name.
    let records = read(LogOptions::default());
    assert!(scans(&records).iter().all(|s| s.pose.is_none()));
    let mut r = LogReader::open(&path, None, LogOptions::default()).unwrap();
    for rec in r.by_ref() {
        rec.unwrap();
    }
    assert_eq!(
        r.report().transforms,
        std::collections::BTreeMap::from([("base_link".to_owned(), "odom_combined".to_owned())])
    );
    // Named, it is.
    let records = read(LogOptions {
        tf_odometry: Some(("odom_combined".into(), "base_link".into())),
        ..LogOptions::default()
    });
    let scans = scans(&records);
    assert_eq!(scans.len(), 5);
    for s in scans {
        let (got, want) = (s.pose.unwrap(), robot(s.stamp_s));
        assert!((got.x_m - want.x_m).abs() < 1e-9, "{got:?} {want:?}");
        assert!(
            (got.theta_rad - want.theta_rad).abs() < 1e-9,
            "{got:?} {want:?}"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A bag of scans at 10 Hz posed from odometry at 20 Hz (1 m/s along x), logged at their
/// stamps, except that the header stamps of the scans at `glitched` read `jump_s` later.
fn glitch_bag(path: &Path, scans: usize, glitched: &[usize], jump_s: f64) {
    use grovemap_io::rosbag::{LaserScanMsg, StampedPose, encode_laser_scan, encode_odometry};
    let mut msgs = Vec::new();
    for i in 0..=2 * scans + 1 {
        let t = 0.05 * i as f64;
        let pose = StampedPose {
            stamp_s: t,
            parent: "odom".into(),
            child: "base_link".into(),
            x_m: t,
            y_m: 0.0,
            yaw_rad: 0.0,
            flipped: false,
        };
        msgs.push((
            "/odom",
            "nav_msgs/msg/Odometry",
            t,
            encode_odometry(&pose, 1.0, 0.0),
        ));
        if i % 2 == 1 && i / 2 < scans {
            let k = i / 2;
            let stamp = if glitched.contains(&k) { t + jump_s } else { t };
            let scan = LaserScanMsg {
                stamp_s: stamp,
                frame_id: "base_link".into(),
                angle_min_rad: -1.0,
                angle_max_rad: 1.0,
                angle_increment_rad: 0.5,
                range_min_m: 0.05,
                range_max_m: 30.0,
                ranges_m: vec![2.0; 5],
            };
            msgs.push((
                "/scan",
                "sensor_msgs/msg/LaserScan",
                t,
                encode_laser_scan(&scan, 0.1),
            ));
        }
    }
    write_test_bag(path, &msgs);
}

#[test]
fn a_scan_stamped_ahead_of_its_neighbours_is_a_clock_glitch_not_the_end_of_the_bag() {
    let dir = std::env::temp_dir().join(format!("grovemap-bag-glitch-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("glitch.mcap");
    // 400 scans; the 100th header stamp is 1000 s ahead (a driver's clock glitch). Without
    // the glitch rule, every later scan would be "earlier than the previous scan".
    glitch_bag(&path, 400, &[100], 1000.0);
    let mut r = LogReader::open(&path, None, LogOptions::default()).unwrap();
    let records = r.by_ref().collect::<Result<Vec<_>, _>>().unwrap();
    let report = r.report().clone();
    let got = scans(&records);
    // The glitched scan is returned without a pose (none is known at its stamp) and
    // restamped between its neighbours; the one after it disowns it and is skipped; the one
    // after that confirms the glitch, and the clock goes on: 399 of the 400 scans.
    assert_eq!(got.len(), 399, "{report:?}");
    assert_eq!(report.time_backwards, 1, "{:?}", report.problems);
    assert_eq!(report.clock_glitches.len(), 1);
    let g = report.clock_glitches[0];
    assert!((g.stamp_s - (0.05 * 201.0 + 1000.0)).abs() < 1e-6, "{g:?}");
    assert!((g.resumed_s - 0.05 * 205.0).abs() < 1e-6, "{g:?}");
    assert!((g.before_s.unwrap() - 0.05 * 199.0).abs() < 1e-6, "{g:?}");
    let glitched: Vec<_> = got.iter().filter(|s| s.pose.is_none()).collect();
    assert_eq!(glitched.len(), 1);
    assert_eq!(glitched[0].line, g.line);
    assert_eq!(glitched[0].stamp_s, g.estimated_stamp(g.line));
    assert!(
        g.before_s.unwrap() < glitched[0].stamp_s && glitched[0].stamp_s < g.resumed_s,
        "{g:?}"
    );
    // Every scan is in time order, the restamped one included, and every other one posed
    // at its stamp (x = t, exactly).
    assert!(got.windows(2).all(|w| w[0].stamp_s < w[1].stamp_s));
    for s in got.iter().filter(|s| s.pose.is_some()) {
        let p = s.pose.unwrap();
        assert!((p.x_m - s.stamp_s).abs() < 1e-9, "{s:?}");
    }

    // Two scans in a row ahead: one glitch of two scans, both returned without a pose.
    let path = dir.join("burst.mcap");
    glitch_bag(&path, 400, &[100, 101], 1000.0);
    let mut r = LogReader::open(&path, None, LogOptions::default()).unwrap();
    let records = r.by_ref().collect::<Result<Vec<_>, _>>().unwrap();
    let got = scans(&records);
    assert_eq!(got.len(), 399, "{:?}", r.report());
    assert_eq!(r.report().clock_glitches.len(), 1);
    assert_eq!(r.report().clock_glitches[0].scans, 2);
    assert_eq!(got.iter().filter(|s| s.pose.is_none()).count(), 2);
    assert!(got.iter().all(|s| s.stamp_s < 500.0));
    assert!(got.windows(2).all(|w| w[0].stamp_s < w[1].stamp_s));

    // A jump the clock keeps (the scans after it go on from it) is not a glitch: the scans
    // before the jump and after it are all read.
    let path = dir.join("jump.mcap");
    glitch_bag(&path, 40, &(20..40).collect::<Vec<_>>(), 1000.0);
    let mut r = LogReader::open(&path, None, LogOptions::default()).unwrap();
    let records = r.by_ref().collect::<Result<Vec<_>, _>>().unwrap();
    assert_eq!(scans(&records).len(), 40);
    assert_eq!(r.report().time_backwards, 0);
    assert!(r.report().clock_glitches.is_empty());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bag_scans_get_the_text_logs_beam_checks_and_a_nan_transform_is_a_problem() {
    use grovemap::Pose2;
    use grovemap_io::rosbag::{LaserScanMsg, encode_laser_scan, encode_tf_message};
    let scan = |t: f64, angle_min_rad: f32, angle_increment_rad: f32| {
        encode_laser_scan(
            &LaserScanMsg {
                stamp_s: t,
                frame_id: "laser".into(),
                angle_min_rad,
                angle_max_rad: angle_min_rad + 4.0 * angle_increment_rad,
                angle_increment_rad,
                range_min_m: 0.05,
                range_max_m: 30.0,
                ranges_m: vec![1.0; 5],
            },
            0.1,
        )
    };
    // A NaN mount on /tf_static (one of two transforms), then scans: in radians, in degrees by
    // mistake (-90 + 1 per beam: beyond a turn), and with angle_min 1e30.
    let mut msgs = vec![(
        "/tf_static",
        "tf2_msgs/msg/TFMessage",
        0.0,
        encode_tf_message(&[
            tf(0.0, "base_link", "laser", Pose2::new(f64::NAN, 0.0, 0.0)),
            tf(0.0, "base_link", "imu", Pose2::new(0.1, 0.0, 0.0)),
        ]),
    )];
    for i in 0..=10 {
        let t = 0.1 * i as f64;
        msgs.push((
            "/tf",
            "tf2_msgs/msg/TFMessage",
            t,
            encode_tf_message(&[tf(t, "odom", "base_link", Pose2::new(t, 0.0, 0.0))]),
        ));
        if i < 10 {
            let (a0, inc) = match i % 3 {
                0 => (-0.5, 0.25),
                1 => (-90.0, 1.0),
                _ => (1e30, 0.25),
            };
            msgs.push((
                "/scan",
                "sensor_msgs/msg/LaserScan",
                t + 0.05,
                scan(t + 0.05, a0, inc),
            ));
        }
    }
    let dir = std::env::temp_dir().join(format!("grovemap-bag-checks-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("checks.mcap");
    write_test_bag(&path, &msgs);
    let mut r = LogReader::open(&path, None, LogOptions::default()).unwrap();
    let records = r.by_ref().collect::<Result<Vec<_>, _>>().unwrap();
    // Scans 0, 3, 6, 9 are in radians; the six others are refused as malformed.
    let kept: Vec<f64> = scans(&records).iter().map(|s| s.stamp_s).collect();
    assert_eq!(kept.len(), 4, "{kept:?}");
    let report = r.report();
    assert_eq!(
        (report.malformed, report.non_finite),
        (6, 1),
        "{:?}",
        report.problems
    );
    let messages: Vec<&str> = report.problems.iter().map(|p| p.message.as_str()).collect();
    assert!(
        messages
            .iter()
            .any(|m| m.contains("base_link -> laser is not finite")),
        "{messages:?}"
    );
    assert!(
        messages.iter().any(|m| m.contains("within one turn")),
        "{messages:?}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_db3_row_with_a_bad_timestamp_is_skipped_and_the_rest_is_read() {
    let dir = Scratch::new("bad-row");
    let path = dir.0.join("bad-row.db3");
    std::fs::copy(bag("db3/scans/scans.db3"), &path).unwrap();
    let (full, _) = comparable(&path, LogOptions::default());
    {
        let conn = rusqlite::Connection::open(&path).unwrap();
        let changed = conn
            .execute(
                "UPDATE messages SET timestamp = 'abc' WHERE id = (SELECT MIN(id) + 3 FROM messages)",
                [],
            )
            .unwrap();
        assert_eq!(changed, 1);
    }
    let mut r = LogReader::open(&path, None, LogOptions::default()).unwrap();
    let records: Vec<LogRecord> = r.by_ref().map(Result::unwrap).collect();
    // Every message but the bad one (a pose near it may change a scan's interpolation, so only
    // the count is compared).
    assert_eq!(records.len(), full.len() - 1, "{:?}", r.report().problems);
    let p = &r.report().problems;
    assert!(
        p.iter().any(|p| p
            .message
            .contains("1 messages whose id or timestamp is not an integer")),
        "{p:?}"
    );
}

#[test]
fn a_mount_recorded_after_the_first_scans_still_mounts_them() {
    use grovemap::Pose2;
    use grovemap_io::rosbag::{
        LaserScanMsg, MAX_MOUNT_WAIT_S, encode_laser_scan, encode_odometry, encode_tf_message,
    };
    let mount = Pose2::new(0.3, -0.1, 0.4);
    let robot = |t: f64| Pose2::new(0.5 * t, 0.0, 0.05 * t);
    let dir = Scratch::new("late-mount");
    // Scans every 0.1 s from 0.05 s to 19.95 s; /tf_static base_link -> laser logged at
    // `mount_at` s: 1.5 s in (a robot_state_publisher started late), or 15 s in (past the wait).
    for mount_at in [1.5, 15.0] {
        let mut msgs = Vec::new();
        for i in 0..200 {
            let t = 0.1 * f64::from(i);
            if (t - mount_at).abs() < 1e-9 {
                msgs.push((
                    "/tf_static",
                    "tf2_msgs/msg/TFMessage",
                    t,
                    encode_tf_message(&[tf(t, "base_link", "laser", mount)]),
                ));
            }
            let pose = tf(t, "odom", "base_link", robot(t));
            msgs.push((
                "/odom",
                "nav_msgs/msg/Odometry",
                t,
                encode_odometry(&pose, 0.5, 0.05),
            ));
            let scan = LaserScanMsg {
                stamp_s: t + 0.05,
                frame_id: "laser".into(),
                angle_min_rad: -1.0,
                angle_max_rad: 1.0,
                angle_increment_rad: 0.5,
                range_min_m: 0.05,
                range_max_m: 30.0,
                ranges_m: vec![1.0; 5],
            };
            msgs.push((
                "/scan",
                "sensor_msgs/msg/LaserScan",
                t + 0.05,
                encode_laser_scan(&scan, 0.1),
            ));
        }
        // A last pose after the last scan, which brackets it.
        msgs.push((
            "/odom",
            "nav_msgs/msg/Odometry",
            20.0,
            encode_odometry(&tf(20.0, "odom", "base_link", robot(20.0)), 0.5, 0.05),
        ));
        let path = dir.0.join(format!("late-{mount_at}.mcap"));
        write_test_bag(&path, &msgs);
        let mut r = LogReader::open(&path, None, LogOptions::default()).unwrap();
        let records = r.by_ref().collect::<Result<Vec<_>, _>>().unwrap();
        let scans = scans(&records);
        assert_eq!(scans.len(), 200);
        let mut unmounted = 0;
        for s in &scans {
            let got = s.pose.unwrap();
            let robot = robot(s.stamp_s);
            let mounted = robot.compose(&mount);
            let close = |w: Pose2| {
                (got.x_m - w.x_m).abs() < 1e-9
                    && (got.y_m - w.y_m).abs() < 1e-9
                    && (got.theta_rad - w.theta_rad).abs() < 1e-9
            };
            if close(robot) {
                unmounted += 1;
                // Only scans before a mount that came too late go unmounted.
                assert!(
                    mount_at > MAX_MOUNT_WAIT_S && s.stamp_s < mount_at,
                    "mount at {mount_at}: {s:?}"
                );
            } else {
                assert!(
                    close(mounted),
                    "mount at {mount_at}: {got:?} against {mounted:?}"
                );
            }
        }
        let report = r.report();
        if mount_at < MAX_MOUNT_WAIT_S {
            // The mount came within the wait: every scan before it is mounted too.
            assert_eq!(unmounted, 0);
            assert!(report.unmounted_frames.is_empty(), "{report:?}");
        } else {
            // Past the wait, the scans before the mount are placed unmounted and said so, and
            // the mount still applies to the scans after it.
            // 150 scans before 15 s, less the last: it waits for the pose at 15 s, which is
            // read after the mount.
            assert_eq!(unmounted, 149);
            assert_eq!(
                report.unmounted_frames,
                std::collections::BTreeMap::from([("laser".to_owned(), unmounted)])
            );
        }
    }
}

#[test]
fn metadata_that_is_not_yaml_gives_the_parse_error() {
    let dir = std::env::temp_dir().join(format!("grovemap-bag-badyaml-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("metadata.yaml"),
        "rosbag2_bagfile_information:\n  version: 5\n  garbage: [\n",
    )
    .unwrap();
    for path in [dir.clone(), dir.join("metadata.yaml")] {
        let e = sniff_format(&path).unwrap_err().to_string();
        assert!(e.contains("metadata.yaml"), "{e}");
        assert!(e.contains("not valid YAML"), "{e}");
        assert!(e.contains("line 3, column 12"), "{e}");
        assert!(!e.contains("no storage_identifier"), "{e}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
