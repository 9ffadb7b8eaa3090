//! A stable-toolchain stand-in for the cargo-fuzz targets of `fuzz/`: each target's entry point
//! is fed seeded random and mutated inputs (bit flips, byte overwrites, truncations,
//! insertions, splices of the seeds) and must return, never panic. Not coverage-guided: the
//! real fuzzing is `cargo +nightly fuzz run TARGET` (see `fuzz/README.md`).
//!
//! `GROVEMAP_FUZZ_SMOKE_ITERS` sets the inputs per target (default 3000).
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

fn run(name: &str, seeds: &[Vec<u8>], target: impl Fn(&[u8])) {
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
    run("cdr_laser_scan", &cdr_seeds(), |data| {
        if let Ok(scan) = decode_laser_scan(data) {
            assert!(scan.ranges_m.len() * 4 <= data.len());
        }
        let _ = decode_odometry(data);
        let _ = decode_tf_message(data);
    });
}

#[test]
fn the_bag_reader_never_panics() {
    run("mcap_bag", &bag_seeds(), |data| {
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
    run("points_csv", &seeds, |data| {
        if let Ok(text) = std::str::from_utf8(data) {
            let _ = parse_points_csv(text, "fuzz.csv".as_ref());
        }
    });
}
