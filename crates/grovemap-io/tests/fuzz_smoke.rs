//! A stable-toolchain stand-in for the cargo-fuzz targets of `fuzz/`: each target's entry point
//! is fed seeded random and mutated inputs (bit flips, byte overwrites, truncations,
//! insertions, splices of the seeds) and must return, never panic. Not coverage-guided: the
//! real fuzzing is `cargo +nightly fuzz run TARGET` (see `fuzz/README.md`).
//!
//! `GROVEMAP_FUZZ_SMOKE_ITERS` sets the inputs per target (default 3000; a quarter of that for
//! damaged `.db3` files, each a file write and a fresh SQLite connection).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;

use grovemap::{BandwidthChoice, BandwidthRule, ObjectMap, Observation, ObservationStore};
use grovemap_io::rosbag::{decode_laser_scan, decode_odometry, decode_tf_message};
use grovemap_io::{LogFormat, LogOptions, LogReader, decode_map, encode_map, parse_points_csv};

/// SplitMix64: a tiny portable generator, so a failing input can be regenerated from its seed.
struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

fn iterations() -> usize {
    std::env::var("GROVEMAP_FUZZ_SMOKE_ITERS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(3000)
}

/// One mutated input: a seed with a few random edits, or random bytes.
fn mutate(rng: &mut SplitMix, seeds: &[Vec<u8>]) -> Vec<u8> {
    if rng.below(8) == 0 {
        let n = rng.below(512);
        return (0..n).map(|_| rng.next() as u8).collect();
    }
    let mut b = seeds[rng.below(seeds.len())].clone();
    for _ in 0..1 + rng.below(4) {
        match rng.below(6) {
            0 if !b.is_empty() => {
                let i = rng.below(b.len());
                b[i] ^= 1 << rng.below(8);
            }
            1 if !b.is_empty() => {
                let i = rng.below(b.len());
                b[i] = [0, 0xff, 0x7f, 0x80, b'\n', b' ', b'-', b'9'][rng.below(8)];
            }
            2 => b.truncate(rng.below(b.len() + 1)),
            3 => {
                let i = rng.below(b.len() + 1);
                let n = rng.below(16);
                let extra: Vec<u8> = (0..n).map(|_| rng.next() as u8).collect();
                b.splice(i..i, extra);
            }
            4 if !b.is_empty() => {
                // Overwrite 4 bytes with a boundary u32 (lengths and counts).
                let i = rng.below(b.len());
                let v = [0u32, 1, 3, 0x7fff_ffff, u32::MAX][rng.below(5)].to_le_bytes();
                for (k, x) in v.iter().enumerate() {
                    if let Some(y) = b.get_mut(i + k) {
                        *y = *x;
                    }
                }
            }
            _ => {
                let other = &seeds[rng.below(seeds.len())];
                let i = rng.below(b.len() + 1);
                let j = rng.below(other.len() + 1);
                b.truncate(i);
                b.extend_from_slice(&other[j..]);
            }
        }
    }
    b
}

fn run(name: &str, seeds: &[Vec<u8>], mut target: impl FnMut(&[u8])) {
    let mut rng = SplitMix(0x6772_6f76_656d_6170 ^ name.len() as u64);
    for seed in seeds {
        target(seed);
    }
    for _ in 0..iterations() {
        target(&mutate(&mut rng, seeds));
    }
}

fn bag_seeds() -> Vec<Vec<u8>> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/bags");
    ["scans.mcap", "tf_only.mcap", "wrong_type.mcap"]
        .iter()
        .map(|n| std::fs::read(dir.join(n)).unwrap())
        .collect()
}

/// The CDR payloads of the fixture bags' messages.
fn cdr_seeds() -> Vec<Vec<u8>> {
    bag_seeds()
        .iter()
        .flat_map(|b| {
            mcap::MessageStream::new(b)
                .unwrap()
                .filter_map(Result::ok)
                .map(|m| m.data.into_owned())
                .collect::<Vec<_>>()
        })
        .collect()
}

#[test]
fn cdr_decoders_never_panic() {
    // The seeds themselves decode, so the mutations start from inputs that reach the decoders'
    // depths (a decoder that rejected everything at the first byte would pass the loop).
    let seeds = cdr_seeds();
    assert!(seeds.iter().any(|d| decode_laser_scan(d).is_ok()));
    assert!(seeds.iter().any(|d| decode_odometry(d).is_ok()));
    assert!(seeds.iter().any(|d| decode_tf_message(d).is_ok()));
    run("cdr_laser_scan", &seeds, |data| {
        if let Ok(scan) = decode_laser_scan(data) {
            assert!(scan.ranges_m.len() * 4 <= data.len());
        }
        let _ = decode_odometry(data);
        let _ = decode_tf_message(data);
    });
}

#[test]
fn the_bag_reader_never_panics() {
    let seeds = bag_seeds();
    let scans = LogReader::new(
        &seeds[0][..],
        "scans.mcap".as_ref(),
        LogFormat::Mcap,
        LogOptions::default(),
    )
    .unwrap()
    .filter(|r| matches!(r, Ok(grovemap_io::LogRecord::Scan(_))))
    .count();
    assert!(scans > 0, "the seed bag gives no scans");
    run("mcap_bag", &seeds, |data| {
        let r = LogReader::new(
            data,
            "fuzz.mcap".as_ref(),
            LogFormat::Mcap,
            LogOptions::default(),
        )
        .unwrap();
        for record in r.take(10_000) {
            if record.is_err() {
                break;
            }
        }
    });
}

#[test]
fn the_carmen_parser_never_panics() {
    let seeds = [
        "PARAM robot_front_laser_max 80.0\nODOM 1 2 0.5 0 0 0 10.0 host 10.0\n\
         FLASER 3 1.0 nan 2.0 1 2 0.5 1 2 0.5 10.1 host 10.1\nNEFF 3\n",
        "ROBOTLASER1 0 -1.57 3.14 1.57 80 0.01 0 3 1 2 3 0 0 0 0 0 0 0 0 0 0 0 0 0 5.0 h 5.0\n",
        "FLASER 2 1.0 2.0 0 0 0 0 0 0 0 h 0\nFLASER 2 1.0 2.0 0 0 0 0 0 0 0 h 0\n",
    ]
    .map(|s| s.as_bytes().to_vec());
    let scans = LogReader::new(
        &seeds[0][..],
        "seed.log".as_ref(),
        LogFormat::Carmen,
        LogOptions::default(),
    )
    .unwrap()
    .filter(|r| matches!(r, Ok(grovemap_io::LogRecord::Scan(_))))
    .count();
    assert_eq!(scans, 1, "the first CARMEN seed's one FLASER");
    run("carmen", &seeds, |data| {
        let r = LogReader::new(
            data,
            "fuzz.log".as_ref(),
            LogFormat::Carmen,
            LogOptions::default(),
        )
        .unwrap();
        for record in r {
            if record.is_err() {
                break;
            }
        }
    });
}

#[test]
fn the_map_decoder_never_panics() {
    let store = ObservationStore::builder()
        .quota(6)
        .alpha(0.8)
        .seed(5)
        .build()
        .unwrap();
    let mut map = ObjectMap::new(store, BandwidthChoice::Rule(BandwidthRule::Scott));
    for k in 0..4 {
        let batch: Vec<_> = (0..3)
            .map(|i| Observation::new(f64::from(i), f64::from(k), 10.0 + f64::from(k)))
            .collect();
        map.insert_batch(&batch);
    }
    let seeds = [encode_map(&map)];
    assert!(decode_map(&seeds[0], "seed.gmap".as_ref()).is_ok());
    run("map_file", &seeds, |data| {
        let _ = decode_map(data, "fuzz.gmap".as_ref());
        // Re-sealed, so that mutations get past the checksum into the decoder proper.
        if data.len() >= 4 {
            let mut sealed = data.to_vec();
            let n = sealed.len() - 4;
            let crc = crc32fast::hash(&sealed[..n]);
            sealed[n..].copy_from_slice(&crc.to_le_bytes());
            let _ = decode_map(&sealed, "fuzz.gmap".as_ref());
        }
    });
}

#[test]
fn the_points_csv_parser_never_panics() {
    let seeds = [
        "x,y,t,tag\n1.0,2.0,0.5,1\n-3,4e2,1,0\n",
        "1,2\n3,4\n# comment\n\n5,6,7\n",
        "x,y\nnan,inf\n1e400,2\n",
    ]
    .map(|s| s.as_bytes().to_vec());
    let first = std::str::from_utf8(&seeds[0]).unwrap();
    assert!(parse_points_csv(first, "seed.csv".as_ref()).is_ok());
    run("points_csv", &seeds, |data| {
        if let Ok(text) = std::str::from_utf8(data) {
            let _ = parse_points_csv(text, "fuzz.csv".as_ref());
        }
    });
}

/// The fuzz input format of the `db3_bag` target: messages as `kind: u8, len: u16 LE, bytes`,
/// kind's low 3 bits the topic (0 `/scan`, 1 `/odom`, 2 `/tf`, 3 `/tf_static`, else a topic
/// id missing from the topics table), the rest the time step in ms (31: 5 ms back).
#[cfg(feature = "db3")]
fn db3_seeds() -> Vec<Vec<u8>> {
    bag_seeds()
        .iter()
        .map(|b| {
            let mut out = Vec::new();
            let mut last = 0u64;
            for m in mcap::MessageStream::new(b).unwrap().filter_map(Result::ok) {
                let topic: u8 = match m.channel.topic.as_str() {
                    "/scan" => 0,
                    "/odom" => 1,
                    "/tf" => 2,
                    "/tf_static" => 3,
                    _ => 5,
                };
                let step = ((m.log_time.saturating_sub(last)) / 1_000_000).min(30) as u8;
                last = m.log_time;
                out.push(topic | step << 3);
                let n = m.data.len().min(usize::from(u16::MAX));
                out.extend((n as u16).to_le_bytes());
                out.extend_from_slice(&m.data[..n]);
            }
            out
        })
        .collect()
}

#[cfg(feature = "db3")]
#[test]
fn the_db3_reader_never_panics_on_cdr_payloads() {
    let dir = std::env::temp_dir().join(format!("grovemap-fuzz-db3-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("fuzz.db3");
    let conn = rusqlite::Connection::open(&path).unwrap();
    conn.execute_batch("PRAGMA journal_mode = OFF; PRAGMA synchronous = OFF;")
        .unwrap();
    conn.execute_batch(grovemap_io::rosbag::DB3_SCHEMA).unwrap();
    conn.execute_batch(
        "INSERT INTO topics VALUES (1, '/scan', 'sensor_msgs/msg/LaserScan', 'cdr', '');
         INSERT INTO topics VALUES (2, '/odom', 'nav_msgs/msg/Odometry', 'cdr', '');
         INSERT INTO topics VALUES (3, '/tf', 'tf2_msgs/msg/TFMessage', 'cdr', '');
         INSERT INTO topics VALUES (4, '/tf_static', 'tf2_msgs/msg/TFMessage', 'cdr', '');",
    )
    .unwrap();
    let seeds = db3_seeds();
    let mut scans = 0;
    run("db3_bag", &seeds, |data| {
        conn.execute_batch("DELETE FROM messages; BEGIN").unwrap();
        let mut rest = data;
        let mut t_ns: i64 = 1_000_000_000;
        while let [kind, lo, hi, tail @ ..] = rest {
            let n = (usize::from(*lo) | usize::from(*hi) << 8).min(tail.len());
            let (payload, next) = tail.split_at(n);
            let step = i64::from(kind >> 3);
            t_ns += if step == 31 {
                -5_000_000
            } else {
                step * 1_000_000
            };
            conn.execute(
                "INSERT INTO messages (topic_id, timestamp, data) VALUES (?1, ?2, ?3)",
                rusqlite::params![i64::from(kind & 7) + 1, t_ns, payload],
            )
            .unwrap();
            rest = next;
        }
        conn.execute_batch("COMMIT").unwrap();
        let r = LogReader::open(&path, Some(LogFormat::Db3), LogOptions::default()).unwrap();
        for record in r.take(100_000) {
            match record {
                Ok(grovemap_io::LogRecord::Scan(_)) => scans += 1,
                Ok(_) => {}
                Err(_) => break,
            }
        }
    });
    // The seeds themselves decode: the harness reaches the decoders.
    assert!(scans >= 5, "{scans}");
    drop(conn);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[cfg(feature = "db3")]
#[test]
fn a_damaged_db3_file_never_panics() {
    let dir = std::env::temp_dir().join(format!("grovemap-fuzz-db3-file-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("damaged.db3");
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/bags/db3");
    let seeds = ["scans/scans.db3", "tf_only/tf_only.db3"]
        .map(|n| std::fs::read(root.join(n)).unwrap())
        .to_vec();
    // Fewer inputs: each is a file write and a fresh SQLite connection.
    let iters = (iterations() / 4).max(1);
    let mut rng = SplitMix(0x0064_6233_6669_6c65);
    // Records read from the undamaged seeds: a reader that refused every file (or read none of
    // its messages) would pass the loop, so the seeds must open and give records.
    let mut seed_records = 0usize;
    for i in 0..iters + seeds.len() {
        let data = match seeds.get(i) {
            Some(s) => s.clone(),
            None => mutate(&mut rng, &seeds),
        };
        std::fs::write(&path, &data).unwrap();
        let opened = LogReader::open(&path, Some(LogFormat::Db3), LogOptions::default());
        if i < seeds.len() {
            assert!(opened.is_ok(), "seed {i}: {:?}", opened.err());
        }
        if let Ok(r) = opened {
            for record in r.take(100_000) {
                if record.is_err() {
                    break;
                }
                if i < seeds.len() {
                    seed_records += 1;
                }
            }
        }
    }
    assert!(
        seed_records >= seeds.len(),
        "{seed_records} records from the seeds"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
