//! ROS 2 bags to a bounded store, in scans per second (issue 7 §4: at least 50,000 scans of
//! 1081 beams per second on one core, from an MCAP file on disk, without SLAM).
//!
//! The setup writes, once, a bag of [`SCANS`] `sensor_msgs/msg/LaserScan` messages of 1081
//! beams (270 degrees at 0.25 degrees, a Hokuyo UTM-30LX at 40 Hz) with `/tf` poses
//! `odom -> base_link` at 50 Hz and a `/tf_static` mount, driving down a row of the paper's
//! grove (rows 6 m apart, trees 4 m apart), to the temporary directory: as MCAP with the
//! `mcap` crate's writer (zstd chunks, its default) and as a rosbag2 sqlite3 `.db3` with
//! `rusqlite` (the fixtures of the tests come from an independent writer; a benchmark input
//! need not). Ranges: the trunks of the grove ray-cast exactly; a beam that misses them is a
//! no-return (30 m, the maximum range), except one in 5 that hits something out of
//! structure (a weed, 3 to 8 m away); one beam in 97 is NaN.
//!
//! Benches, each over the whole bag (the counter is scans):
//!
//! - `read_*`: [`LogReader::open`] and every record (reading, decoding, pose interpolation).
//! - `write_bagwriter`: the scans written back with odometry and ground truth by
//!   [`grovemap_io::rosbag::BagWriter`] into memory (zstd chunks).
//! - `pipeline_*`: reading, classification against the grove
//!   ([`ObjectClassifier::classify_into`], delta = 0.5 m) and the store update (one
//!   `insert_batch` of the out-of-structure hits per scan, quota 10,000): `grovemap map` but
//!   the progress bar and the file write.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use grovemap::{
    ClassifiedScan, GroveLayout, ObjectClassifier, ObservationStore, Pose2, RegularGrove,
    ScanGeometry,
};
use grovemap_io::rosbag::{LaserScanMsg, StampedPose, encode_laser_scan, encode_tf_message};
use grovemap_io::{LogOptions, LogReader, LogRecord};

fn main() {
    divan::main();
}

/// Scans in the benchmark bag (100 s at 40 Hz).
const SCANS: usize = 4000;
/// Beams per scan.
const BEAMS: usize = 1081;
const SCAN_HZ: f64 = 40.0;
const TF_HZ: f64 = 50.0;
const ANGLE_MIN_RAD: f32 = -2.356_194_5;
const ANGLE_INCREMENT_RAD: f32 = 0.004_363_323;
const RANGE_MAX_M: f32 = 30.0;
const SPEED_MPS: f64 = 0.5;

fn grove() -> RegularGrove {
    match RegularGrove::new(GroveLayout {
        trunk_radius_m: 0.15,
        ..GroveLayout::paper(4, 40)
    }) {
        Ok(g) => g,
        Err(e) => panic!("grove: {e}"),
    }
}

/// The robot pose at `t` seconds: down the middle between rows 1 and 2, along +x.
fn robot(t: f64) -> Pose2 {
    Pose2::new(2.0 + SPEED_MPS * t, 9.0, 0.0)
}

/// The range of beam `i` from the laser pose `p`: the nearest trunk along the beam, else a
/// weed for one beam in 5, else no return.
fn range(p: Pose2, i: usize, trees: &[(f64, f64)]) -> f32 {
    if i.is_multiple_of(97) {
        return f32::NAN;
    }
    let a = p.theta_rad + f64::from(ANGLE_MIN_RAD) + i as f64 * f64::from(ANGLE_INCREMENT_RAD);
    let (dx, dy) = (a.cos(), a.sin());
    let miss = if i.is_multiple_of(5) {
        3.0 + (i % 11) as f64 * 0.5
    } else {
        f64::from(RANGE_MAX_M)
    };
    let mut best = miss;
    for &(x, y) in trees {
        let (ox, oy) = (x - p.x_m, y - p.y_m);
        let along = ox * dx + oy * dy;
        if along <= 0.0 || along > best {
            continue;
        }
        let off2 = (ox * ox + oy * oy) - along * along;
        let r2 = 0.15 * 0.15;
        if off2 < r2 {
            best = best.min(along - (r2 - off2).sqrt());
        }
    }
    best as f32
}

/// A scan stamped `stamp_s`, `t_s` seconds after the start.
fn scan_message(stamp_s: f64, t_s: f64, trees: &[(f64, f64)]) -> Vec<u8> {
    let laser = robot(t_s).compose(&Pose2::new(0.3, 0.0, 0.0));
    let scan = LaserScanMsg {
        stamp_s,
        frame_id: "laser".into(),
        angle_min_rad: ANGLE_MIN_RAD,
        angle_max_rad: ANGLE_MIN_RAD + (BEAMS - 1) as f32 * ANGLE_INCREMENT_RAD,
        angle_increment_rad: ANGLE_INCREMENT_RAD,
        range_min_m: 0.05,
        range_max_m: RANGE_MAX_M,
        ranges_m: (0..BEAMS).map(|i| range(laser, i, trees)).collect(),
    };
    encode_laser_scan(&scan, 1.0 / SCAN_HZ as f32)
}

fn tf_message(t: f64, parent: &str, child: &str, p: Pose2) -> Vec<u8> {
    encode_tf_message(&[StampedPose {
        stamp_s: t,
        parent: parent.into(),
        child: child.into(),
        x_m: p.x_m,
        y_m: p.y_m,
        yaw_rad: p.theta_rad,
        flipped: false,
    }])
}

/// The messages of the bag in time order: (topic index, log time ns, bytes).
fn messages() -> Vec<(usize, u64, Vec<u8>)> {
    let trees: Vec<(f64, f64)> = grovemap::Grove::Regular(grove())
        .positions()
        .into_iter()
        .map(|p| (p.x, p.y))
        .collect();
    let t0 = 1000.0;
    let mut out = vec![(
        2,
        (t0 * 1e9) as u64,
        tf_message(t0, "base_link", "laser", Pose2::new(0.3, 0.0, 0.0)),
    )];
    let duration = SCANS as f64 / SCAN_HZ;
    let tfs = (duration * TF_HZ) as usize + 2;
    let (mut i, mut k) = (0, 0);
    while i < SCANS || k < tfs {
        let ts = t0 + 0.01 + i as f64 / SCAN_HZ;
        let tt = t0 + k as f64 / TF_HZ;
        if k < tfs && (i >= SCANS || tt <= ts) {
            let m = tf_message(tt, "odom", "base_link", robot(tt - t0));
            out.push((1, (tt * 1e9) as u64, m));
            k += 1;
        } else {
            out.push((0, (ts * 1e9) as u64, scan_message(ts, ts - t0, &trees)));
            i += 1;
        }
    }
    out
}

const TOPICS: [(&str, &str); 3] = [
    ("/scan", "sensor_msgs/msg/LaserScan"),
    ("/tf", "tf2_msgs/msg/TFMessage"),
    ("/tf_static", "tf2_msgs/msg/TFMessage"),
];

fn write_mcap(path: &Path, msgs: &[(usize, u64, Vec<u8>)]) {
    let file = std::io::BufWriter::new(match std::fs::File::create(path) {
        Ok(f) => f,
        Err(e) => panic!("{}: {e}", path.display()),
    });
    let run = || -> mcap::McapResult<()> {
        let mut w = mcap::Writer::new(file)?;
        let mut channels = Vec::new();
        for (topic, ty) in TOPICS {
            let schema = w.add_schema(ty, "ros2msg", b"")?;
            channels.push(w.add_channel(schema, topic, "cdr", &Default::default())?);
        }
        for (seq, (topic, t, data)) in msgs.iter().enumerate() {
            w.write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: channels[*topic],
                    sequence: seq as u32,
                    log_time: *t,
                    publish_time: *t,
                },
                data,
            )?;
        }
        w.finish()?;
        Ok(())
    };
    if let Err(e) = run() {
        panic!("writing {}: {e}", path.display());
    }
}

#[cfg(feature = "db3")]
fn write_db3(path: &Path, msgs: &[(usize, u64, Vec<u8>)]) {
    let _ = std::fs::remove_file(path);
    let run = || -> rusqlite::Result<()> {
        let mut c = rusqlite::Connection::open(path)?;
        c.execute_batch("PRAGMA journal_mode = OFF; PRAGMA synchronous = OFF;")?;
        c.execute_batch(grovemap_io::rosbag::DB3_SCHEMA)?;
        c.execute_batch("CREATE INDEX timestamp_idx ON messages (timestamp ASC);")?;
        let tx = c.transaction()?;
        for (i, (topic, ty)) in TOPICS.iter().enumerate() {
            tx.execute(
                "INSERT INTO topics VALUES (?1, ?2, ?3, 'cdr', '')",
                rusqlite::params![i as i64 + 1, topic, ty],
            )?;
        }
        {
            let mut stmt =
                tx.prepare("INSERT INTO messages (topic_id, timestamp, data) VALUES (?1, ?2, ?3)")?;
            for (topic, t, data) in msgs {
                stmt.execute(rusqlite::params![*topic as i64 + 1, *t as i64, data])?;
            }
        }
        tx.commit()
    };
    if let Err(e) = run() {
        panic!("writing {}: {e}", path.display());
    }
}

/// The benchmark bags, written once: (MCAP file, .db3 file).
fn bags() -> &'static (PathBuf, PathBuf) {
    static BAGS: OnceLock<(PathBuf, PathBuf)> = OnceLock::new();
    BAGS.get_or_init(|| {
        let dir = std::env::temp_dir().join("grovemap-bench-bags");
        if let Err(e) = std::fs::create_dir_all(&dir) {
            panic!("{}: {e}", dir.display());
        }
        let msgs = messages();
        let mcap = dir.join("bench.mcap");
        write_mcap(&mcap, &msgs);
        let db3 = dir.join("bench.db3");
        #[cfg(feature = "db3")]
        write_db3(&db3, &msgs);
        (mcap, db3)
    })
}

fn open(path: &Path) -> LogReader<std::io::BufReader<std::fs::File>> {
    match LogReader::open(path, None, LogOptions::default()) {
        Ok(r) => r,
        Err(e) => panic!("{}: {e}", path.display()),
    }
}

fn read_all(path: &Path) -> usize {
    let mut scans = 0;
    for r in open(path) {
        match r {
            Ok(LogRecord::Scan(s)) => scans += divan::black_box(s).ranges_m.len() / BEAMS,
            Ok(_) => {}
            Err(e) => panic!("{e}"),
        }
    }
    scans
}

/// Reading, classification and the store update; returns the scans used.
fn pipeline(path: &Path, grove: &RegularGrove) -> usize {
    let classifier = match ObjectClassifier::new(0.5) {
        Ok(c) => c,
        Err(e) => panic!("{e}"),
    };
    let mut store = match ObservationStore::builder().quota(10_000).seed(1).build() {
        Ok(s) => s,
        Err(e) => panic!("store: {e}"),
    };
    let mut geometry: Option<ScanGeometry> = None;
    let mut classified = ClassifiedScan::default();
    let mut used = 0;
    for rec in open(path) {
        let scan = match rec {
            Ok(LogRecord::Scan(s)) => s,
            Ok(_) => continue,
            Err(e) => panic!("{e}"),
        };
        let g = match &geometry {
            Some(g) if g.beam_count() == scan.ranges_m.len() => g,
            _ => match scan.geometry() {
                Ok(g) => geometry.insert(g),
                Err(e) => panic!("geometry: {e}"),
            },
        };
        let Some(pose) = scan.pose else { continue };
        if let Err(e) = classifier.classify_into(
            g,
            &scan.ranges_m,
            scan.stamp_s,
            pose,
            grove,
            &mut classified,
        ) {
            panic!("classify: {e}");
        }
        store.insert_batch(classified.objects());
        used += 1;
    }
    assert!(!store.is_empty());
    used
}

fn check(scans: usize) {
    assert_eq!(scans, SCANS, "every scan read");
}

#[divan::bench]
fn read_mcap(bencher: divan::Bencher<'_, '_>) {
    let (mcap, _) = bags();
    check(read_all(mcap));
    bencher
        .counter(divan::counter::ItemsCount::new(SCANS))
        .bench_local(|| read_all(mcap));
}

#[divan::bench]
fn pipeline_mcap(bencher: divan::Bencher<'_, '_>) {
    let (mcap, _) = bags();
    let g = grove();
    check(pipeline(mcap, &g));
    bencher
        .counter(divan::counter::ItemsCount::new(SCANS))
        .bench_local(|| pipeline(mcap, &g));
}

#[cfg(feature = "db3")]
#[divan::bench]
fn read_db3(bencher: divan::Bencher<'_, '_>) {
    let (_, db3) = bags();
    check(read_all(db3));
    bencher
        .counter(divan::counter::ItemsCount::new(SCANS))
        .bench_local(|| read_all(db3));
}

#[cfg(feature = "db3")]
#[divan::bench]
fn pipeline_db3(bencher: divan::Bencher<'_, '_>) {
    let (_, db3) = bags();
    let g = grove();
    check(pipeline(db3, &g));
    bencher
        .counter(divan::counter::ItemsCount::new(SCANS))
        .bench_local(|| pipeline(db3, &g));
}

/// Writing: the benchmark's scans (decoded once) with odometry and ground truth at each
/// stamp through [`BagWriter`] into memory, zstd chunks included (what `simulate --bag` adds
/// per scan).
#[divan::bench]
fn write_bagwriter(bencher: divan::Bencher<'_, '_>) {
    use grovemap_io::rosbag::{BagTopics, BagWriter, decode_laser_scan};
    let scans: Vec<LaserScanMsg> = messages()
        .into_iter()
        .filter(|(topic, _, _)| *topic == 0)
        .filter_map(|(_, _, data)| decode_laser_scan(&data).ok())
        .collect();
    assert_eq!(scans.len(), SCANS);
    let write = || {
        let cursor = std::io::Cursor::new(Vec::with_capacity(16 << 20));
        let mount = Pose2::new(0.3, 0.0, 0.0);
        let run = || -> grovemap_io::Result<usize> {
            let mut w = BagWriter::new(cursor, BagTopics::default(), mount)?;
            for s in &scans {
                let p = robot(s.stamp_s - 1000.0);
                w.write_odometry(s.stamp_s, p, SPEED_MPS, 0.0)?;
                w.write_ground_truth(s.stamp_s, p)?;
                w.write_scan(s, 1.0 / SCAN_HZ as f32)?;
            }
            Ok(w.finish()?.into_inner().len())
        };
        match run() {
            Ok(n) => n,
            Err(e) => panic!("writing the bag: {e}"),
        }
    };
    bencher
        .counter(divan::counter::ItemsCount::new(SCANS))
        .bench_local(write);
}
