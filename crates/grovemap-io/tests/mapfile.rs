//! The map file: round trips, every corruption and truncation detected, newer versions refused,
//! and a crash mid-save leaves a whole file.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a panic is a test failure report

use std::io::BufRead as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use grovemap::{
    Accuracy, Bandwidth, BandwidthChoice, BandwidthRule, ObjectMap, Observation, ObservationStore,
    Policy, StoreSnapshot, Tag,
};
use grovemap_io::{Error, MAP_FORMAT_VERSION, decode_map, encode_map, load_map, save_map};
use rand::{RngExt as _, SeedableRng as _};

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("grovemap-io-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A map whose store has seen `periods` batches of `per_period` observations.
fn map_with(
    store: ObservationStore,
    bw: BandwidthChoice,
    periods: usize,
    per_period: usize,
) -> ObjectMap {
    let mut map = ObjectMap::new(store, bw);
    let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(periods as u64);
    for k in 0..periods {
        let batch: Vec<_> = (0..per_period)
            .map(|_| {
                Observation::new(
                    100.0 + rng.random_range(0.0..50.0),
                    -20.0 + rng.random_range(0.0..30.0),
                    1000.5 + k as f64 * 0.1,
                )
                .with_tag(Tag(rng.random_range(0..3)))
            })
            .collect();
        map.insert_batch(&batch);
    }
    map
}

type Key = (StoreSnapshot, BandwidthChoice, Accuracy);

fn key(m: &ObjectMap) -> Key {
    (m.store().snapshot(), m.bandwidth_choice(), m.accuracy())
}

fn small() -> ObjectMap {
    let store = ObservationStore::builder()
        .quota(5)
        .alpha(0.8)
        .seed(3)
        .build()
        .unwrap();
    map_with(store, BandwidthChoice::Rule(BandwidthRule::Scott), 4, 3)
}

#[test]
fn maps_round_trip_exactly() {
    let dir = scratch("roundtrip");
    let maps = [
        small(),
        map_with(
            ObservationStore::builder()
                .quota(300)
                .seed(9)
                .build()
                .unwrap(),
            BandwidthChoice::Fixed(Bandwidth::new(0.3, 0.2).unwrap()),
            100,
            20,
        )
        .with_accuracy(Accuracy::relative_to_peak(1e-6).unwrap()),
        map_with(
            ObservationStore::builder()
                .quota(100)
                .policy(Policy::NaiveRecursive)
                .build()
                .unwrap(),
            BandwidthChoice::Rule(BandwidthRule::Silverman),
            30,
            10,
        ),
        map_with(
            ObservationStore::builder().unbounded().build().unwrap(),
            BandwidthChoice::Rule(BandwidthRule::Scott),
            0,
            0,
        ),
        map_with(
            ObservationStore::builder().unbounded().build().unwrap(),
            BandwidthChoice::Rule(BandwidthRule::Scott),
            20,
            50,
        ),
    ];
    for (i, m) in maps.iter().enumerate() {
        let path = dir.join(format!("m{i}.grovemap"));
        save_map(&path, m).unwrap();
        let back = load_map(&path).unwrap();
        assert_eq!(key(&back), key(m), "map {i}");
        assert_eq!(encode_map(&back), std::fs::read(&path).unwrap());
    }
    // A loaded map continues exactly as the original would.
    let (mut a, mut b) = (maps[1].clone(), load_map(&dir.join("m1.grovemap")).unwrap());
    let extra: Vec<_> = (0..500)
        .map(|i| Observation::new(110.0 + i as f64 * 0.01, 0.0, 2000.0))
        .collect();
    a.insert_batch(&extra);
    b.insert_batch(&extra);
    assert_eq!(key(&a), key(&b));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_layout_is_as_documented() {
    let m = small();
    let b = encode_map(&m);
    let s = m.store().snapshot();
    let n = s.len();
    assert_eq!(n, 5);
    assert_eq!(b.len(), 208 + 22 * n + 4);
    assert_eq!(&b[..8], b"GROVEMAP");
    assert_eq!(u32::from_le_bytes(b[8..12].try_into().unwrap()), 2);
    assert_eq!(u64::from_le_bytes(b[16..24].try_into().unwrap()), 5);
    assert_eq!(f64::from_le_bytes(b[32..40].try_into().unwrap()), 0.8);
    let origin = s.origin.unwrap();
    assert_eq!(f64::from_le_bytes(b[48..56].try_into().unwrap()), origin.x);
    assert_eq!(f64::from_le_bytes(b[72..80].try_into().unwrap()), s.p);
    assert_eq!(
        u64::from_le_bytes(b[200..208].try_into().unwrap()),
        n as u64
    );
    let y2 = i64::from_le_bytes(b[208 + 8 * n + 16..208 + 8 * n + 24].try_into().unwrap());
    assert_eq!(y2, s.y_q[2]);
    // The documented world position: origin + (quanta + 1/2) cell / 65536.
    let cell = f64::from_le_bytes(b[40..48].try_into().unwrap());
    let oy = f64::from_le_bytes(b[56..64].try_into().unwrap());
    let world_y2 = oy + (y2 as f64 + 0.5) * (cell / 65536.0);
    assert_eq!(world_y2, m.store().iter().nth(2).unwrap().position.y);
    let t1 = f32::from_le_bytes(b[208 + 16 * n + 4..208 + 16 * n + 8].try_into().unwrap());
    assert_eq!(t1, s.t_s[1]);
    let tag4 = u16::from_le_bytes(b[208 + 20 * n + 8..208 + 20 * n + 10].try_into().unwrap());
    assert_eq!(tag4, s.tag[4]);
    let crc = u32::from_le_bytes(b[b.len() - 4..].try_into().unwrap());
    assert_eq!(crc, crc32fast::hash(&b[..b.len() - 4]));
}

#[test]
fn every_single_bit_flip_is_detected() {
    let good = encode_map(&small());
    let p = Path::new("flip.grovemap");
    for pos in 0..good.len() {
        for bit in 0..8 {
            let mut b = good.clone();
            b[pos] ^= 1 << bit;
            match decode_map(&b, p) {
                Err(Error::NotAMapFile { .. }) => assert!(pos < 8),
                Err(Error::MapChecksum { .. } | Error::TruncatedMap { .. }) => {}
                other => panic!("flip at byte {pos} bit {bit}: {:?}", other.map(|m| key(&m))),
            }
        }
    }
}

#[test]
fn every_truncation_is_detected() {
    let good = encode_map(&small());
    let p = Path::new("cut.grovemap");
    for len in 0..good.len() {
        match decode_map(&good[..len], p) {
            Err(Error::TruncatedMap {
                expected, found, ..
            }) => {
                assert_eq!(found, len as u64);
                assert!(expected > found);
                if len >= 212 {
                    assert_eq!(expected, good.len() as u64);
                }
            }
            other => panic!("cut at {len}: {:?}", other.map(|m| key(&m))),
        }
    }
    let e = decode_map(&good[..300.min(good.len() - 1)], p).unwrap_err();
    assert!(
        e.to_string()
            .contains(&format!("expected at least {} bytes", good.len())),
        "{e}"
    );
}

#[test]
fn bytes_appended_to_a_map_are_named_as_such() {
    for map in [small(), crash_maps()[1].clone()] {
        let good = encode_map(&map);
        for extra in [1usize, 7, 64] {
            let mut b = good.clone();
            b.extend(std::iter::repeat_n(0xa5, extra));
            let e = decode_map(&b, Path::new("grown.grovemap")).unwrap_err();
            let text = e.to_string();
            assert!(
                matches!(e, Error::InvalidMap { .. })
                    && text.contains(&format!("{extra} bytes follow the end of the map"))
                    && text.contains(&format!("truncate the file to {} bytes", good.len())),
                "{text}"
            );
        }
    }
}

/// `bytes` with its checksum recomputed after an edit.
fn reseal(mut bytes: Vec<u8>) -> Vec<u8> {
    let n = bytes.len() - 4;
    let crc = crc32fast::hash(&bytes[..n]);
    bytes[n..].copy_from_slice(&crc.to_le_bytes());
    bytes
}

#[test]
fn a_newer_version_is_refused_and_wrong_files_are_named() {
    let mut b = encode_map(&small());
    b[8..12].copy_from_slice(&(MAP_FORMAT_VERSION + 1).to_le_bytes());
    let e = decode_map(&reseal(b), Path::new("new.grovemap")).unwrap_err();
    assert!(matches!(e, Error::NewerMapFormat { version: 3, .. }));
    assert_eq!(
        e.to_string(),
        "new.grovemap: written by a newer grovemap: version 3, this build reads up to 2"
    );
    let e = decode_map(b"\x89PNG\r\n\x1a\n and the rest", Path::new("x.png")).unwrap_err();
    assert!(
        e.to_string().contains("x.png: not a grovemap map file"),
        "{e}"
    );
    let e = decode_map(b"x,y\n1,2\n", Path::new("p.csv")).unwrap_err();
    assert!(matches!(e, Error::NotAMapFile { .. }));
    let e = load_map(Path::new("/nonexistent/dir/m.grovemap")).unwrap_err();
    assert!(matches!(e, Error::Io { .. }), "{e}");
}

#[test]
fn sealed_but_inconsistent_contents_are_refused() {
    let good = encode_map(&small());
    let p = Path::new("bad.grovemap");
    let edit = |at: usize, bytes: &[u8]| {
        let mut b = good.clone();
        b[at..at + bytes.len()].copy_from_slice(bytes);
        decode_map(&reseal(b), p).unwrap_err().to_string()
    };
    assert!(edit(72, &2.0f64.to_le_bytes()).contains("p: 2 is not in (0, 1]"));
    // Values no run writes (found by a probe with a recomputed CRC): p = 0 with records, an
    // origin beyond the world, counts beyond 2^53, observations in no period.
    assert!(edit(72, &0.0f64.to_le_bytes()).contains("p: 0 is not in (0, 1]"));
    assert!(edit(48, &1e300f64.to_le_bytes()).contains("origin x"));
    assert!(edit(80, &u64::MAX.to_le_bytes()).contains("more than the 2^53"));
    assert!(edit(96, &0u64.to_le_bytes()).contains("in no sampling period"));
    assert!(edit(40, &1e300f64.to_le_bytes()).contains("cell_size"));
    assert!(edit(24, &[7]).contains("policy at offset 24 is 7"));
    assert!(edit(25, &[9]).contains("bandwidth kind"));
    assert!(edit(16, &2u64.to_le_bytes()).contains("exceed the limit of 2"));
    assert!(edit(12, &[0xff]).contains("unknown flags"));
    assert!(edit(192, &0.0f64.to_le_bytes()).contains("accuracy"));
    assert!(edit(208, &i64::MIN.to_le_bytes()).contains("record x of record 0"));
    assert!(edit(200, &6u64.to_le_bytes()).contains("6 observations need"));
    assert!(edit(112, &[0u8; 32]).contains("random generator state"));
}

#[test]
fn optional_sections_are_skipped_and_unknown_required_ones_refused() {
    let good = encode_map(&small());
    let with = |tag: &[u8; 4], payload: &[u8]| {
        let mut b = good[..good.len() - 4].to_vec();
        b.extend_from_slice(tag);
        b.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        b.extend_from_slice(payload);
        b.extend_from_slice(&[0; 4]);
        decode_map(&reseal(b), Path::new("s.grovemap"))
    };
    let m = with(b"note", b"hello").unwrap();
    assert_eq!(key(&m), key(&small()));
    let e = with(b"GROV", b"trees").unwrap_err();
    assert!(matches!(e, Error::UnknownMapSection { ref tag, .. } if tag == "GROV"));
    let mut b = good[..good.len() - 4].to_vec();
    b.extend_from_slice(b"note");
    b.extend_from_slice(&100u64.to_le_bytes());
    b.extend_from_slice(&[0; 4]);
    let e = decode_map(&reseal(b), Path::new("s.grovemap")).unwrap_err();
    assert!(e.to_string().contains("claims 100 bytes"), "{e}");
}

/// Set in the child process of the crash test: the map file it saves over and over.
const CHILD_ENV: &str = "GROVEMAP_IO_CRASH_CHILD_FILE";

/// The two large maps the crash test alternates between (about 4 MB each).
fn crash_maps() -> [ObjectMap; 2] {
    let bw = BandwidthChoice::Rule(BandwidthRule::Scott);
    [
        map_with(
            ObservationStore::builder().unbounded().build().unwrap(),
            bw,
            300,
            1000,
        ),
        map_with(
            ObservationStore::builder().unbounded().build().unwrap(),
            bw,
            301,
            1000,
        ),
    ]
}

#[test]
fn a_crash_mid_save_leaves_the_old_or_the_new_file() {
    if let Some(path) = std::env::var_os(CHILD_ENV) {
        // Child: save the two maps in turn until killed (or, if orphaned, for 60 s).
        let path = PathBuf::from(path);
        let maps = crash_maps();
        println!("ready");
        let t0 = Instant::now();
        for i in 0.. {
            save_map(&path, &maps[(i + 1) % 2]).unwrap();
            if t0.elapsed() > Duration::from_secs(60) {
                break;
            }
        }
        return;
    }
    let dir = scratch("crash");
    let path = dir.join("map.grovemap");
    let maps = crash_maps();
    let keys = [key(&maps[0]), key(&maps[1])];
    let started = Instant::now();
    save_map(&path, &maps[0]).unwrap();
    let save_time = started.elapsed();
    let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(17);
    let (mut mid_write, mut seen) = (0, [0usize; 2]);
    let runs = 25;
    for _ in 0..runs {
        let mut child = Command::new(std::env::current_exe().unwrap())
            .args([
                "--exact",
                "a_crash_mid_save_leaves_the_old_or_the_new_file",
                "--nocapture",
                "--test-threads=1",
            ])
            .env(CHILD_ENV, &path)
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let mut out = std::io::BufReader::new(child.stdout.take().unwrap());
        let mut line = String::new();
        while !line.contains("ready") {
            line.clear();
            assert!(out.read_line(&mut line).unwrap() > 0, "child exited early");
        }
        // Kill at a random moment within a few saves.
        let wait = save_time.mul_f64(rng.random_range(0.0..4.0));
        std::thread::sleep(wait);
        child.kill().unwrap();
        child.wait().unwrap();
        let loaded = load_map(&path).unwrap();
        let k = key(&loaded);
        let which = keys.iter().position(|x| *x == k);
        assert!(
            which.is_some(),
            "the file is neither the old nor the new map"
        );
        seen[which.unwrap_or(0)] += 1;
        for e in std::fs::read_dir(&dir).unwrap() {
            let p = e.unwrap().path();
            if p != path {
                mid_write += 1; // a temporary file left by a save the kill interrupted
                std::fs::remove_file(p).unwrap();
            }
        }
    }
    eprintln!(
        "{runs} kills (save takes {save_time:?}): {mid_write} interrupted a save; the file held the first map {} times, the second {} times",
        seen[0], seen[1]
    );
    // Where the kills land is the scheduler's business, so it is reported, not asserted; the
    // deterministic test below aborts inside a save at chosen byte counts.
    let _ = std::fs::remove_dir_all(&dir);
}

const ABORT_ENV: &str = "GROVEMAP_IO_ABORT_CHILD";

#[test]
fn an_abort_at_any_byte_of_a_save_leaves_the_old_file() {
    // Child: write the first N bytes of the new map through `write_atomic` (what `save_map`
    // does), flush them to the file, and abort the process inside the save.
    if let Some(spec) = std::env::var_os(ABORT_ENV) {
        let spec = spec.into_string().unwrap();
        let (n, path) = spec.split_once(':').unwrap();
        let n: usize = n.parse().unwrap();
        let bytes = encode_map(&crash_maps()[1]);
        let _ = grovemap_io::write_atomic(Path::new(path), |w| {
            use std::io::Write as _;
            w.write_all(&bytes[..n])?;
            w.flush()?;
            w.get_ref().sync_all()?;
            std::process::abort()
        });
        unreachable!("the child aborts inside the save");
    }
    let dir = scratch("abort");
    let path = dir.join("map.grovemap");
    let maps = crash_maps();
    save_map(&path, &maps[0]).unwrap();
    let old = std::fs::read(&path).unwrap();
    let len = encode_map(&maps[1]).len();
    // The start, the header's end, seeded points through the body, the last byte, all of it.
    let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(23);
    let mut cuts = vec![0, 1, 16, len - 1, len];
    cuts.extend((0..6).map(|_| rng.random_range(17..len - 1)));
    for n in cuts {
        let status = Command::new(std::env::current_exe().unwrap())
            .args([
                "--exact",
                "an_abort_at_any_byte_of_a_save_leaves_the_old_file",
                "--nocapture",
                "--test-threads=1",
            ])
            .env(ABORT_ENV, format!("{n}:{}", path.display()))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .unwrap();
        assert!(!status.success(), "the child at {n} bytes did not abort");
        assert_eq!(
            std::fs::read(&path).unwrap(),
            old,
            "an abort after {n} of {len} bytes changed the file"
        );
        assert!(load_map(&path).is_ok());
        // The interrupted save's temporary file is all that is left beside it.
        let mut others = 0;
        for e in std::fs::read_dir(&dir).unwrap() {
            let p = e.unwrap().path();
            if p != path {
                others += 1;
                std::fs::remove_file(p).unwrap();
            }
        }
        assert_eq!(others, 1, "after an abort at {n} bytes");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_grove_travels_with_the_map() {
    use grovemap::{
        Grove, GroveLayout, NearestTree as _, Point2, RegularGrove, TreeId, TreeList, Vector2,
    };
    let layout = GroveLayout {
        trunk_radius_m: 0.15,
        heading_rad: 0.3,
        origin: Point2::new(5.0, -2.0),
        ..GroveLayout::paper(4, 6)
    };
    let mut regular = RegularGrove::new(layout)
        .unwrap()
        .with_missing(&[(1, 2), (3, 5)])
        .unwrap();
    regular
        .set_correction(TreeId(7), Vector2::new(0.12, -0.05))
        .unwrap();
    let list = TreeList::new(vec![Point2::new(1.0, 2.0), Point2::new(-3.5, 7.25)], 0.2).unwrap();
    for grove in [Grove::Regular(regular), Grove::List(list)] {
        let map = small().with_grove(grove.clone());
        let back = decode_map(&encode_map(&map), Path::new("g.grovemap")).unwrap();
        assert_eq!(key(&back), key(&map));
        let g = back.grove().expect("the grove is kept");
        assert_eq!(g.positions(), grove.positions());
        assert_eq!(g.trunk_radius_m(), grove.trunk_radius_m());
        assert_eq!(g.tree_count(), grove.tree_count());
        // A damaged grove section is refused, not half-read.
        let mut bytes = encode_map(&map);
        let n = bytes.len();
        bytes.truncate(n - 4 - 3);
        bytes.extend_from_slice(&[0; 4]);
        assert!(decode_map(&reseal(bytes), Path::new("g.grovemap")).is_err());
    }
    // A map without a grove has none after loading.
    assert!(
        decode_map(&encode_map(&small()), Path::new("s"))
            .unwrap()
            .grove()
            .is_none()
    );
}

#[test]
fn the_classifier_travels_with_the_map() {
    use grovemap::{ObjectClassifier, Tag};
    let c = ObjectClassifier::new(0.37).unwrap().with_tag(Tag(9));
    let map = small().with_classifier(c);
    let bytes = encode_map(&map);
    let back = decode_map(&bytes, Path::new("c.grovemap")).unwrap();
    assert_eq!(key(&back), key(&map));
    assert_eq!(back.classifier(), Some(c));
    // Without one (a file of an older grovemap too), none after loading; the section costs
    // 12 + 10 bytes.
    let plain = encode_map(&small());
    assert_eq!(bytes.len() - plain.len(), 22);
    assert!(
        decode_map(&plain, Path::new("s"))
            .unwrap()
            .classifier()
            .is_none()
    );
    // A delta that is no classifier's (NaN, 0) is refused, naming the section.
    for delta in [f64::NAN, 0.0, -1.0] {
        let mut bad = bytes.clone();
        let at = bad.len() - 4 - 10;
        bad[at..at + 8].copy_from_slice(&delta.to_le_bytes());
        let err = decode_map(&reseal(bad), Path::new("c.grovemap")).unwrap_err();
        assert!(err.to_string().contains("classifier section"), "{err}");
    }
}

#[test]
fn the_default_grid_travels_with_the_map() {
    use grovemap::Point2;
    use grovemap::kde::GridSpec;
    let spec = GridSpec::new(Point2::new(-3.25, 1.5), 0.05, 640, 480).unwrap();
    let map = small().with_grid(spec);
    let bytes = encode_map(&map);
    let back = decode_map(&bytes, Path::new("g.grovemap")).unwrap();
    assert_eq!(key(&back), key(&map));
    assert_eq!(back.grid(), Some(&spec));
    // Without one, none after loading; the grid section costs 12 + 32 bytes.
    let plain = encode_map(&small());
    assert_eq!(bytes.len() - plain.len(), 44);
    assert!(decode_map(&plain, Path::new("s")).unwrap().grid().is_none());
    // A grid section that does not describe a grid (zero width) is refused, naming it.
    let mut bad = bytes.clone();
    let w = bad.len() - 4 - 8;
    bad[w..w + 4].copy_from_slice(&0u32.to_le_bytes());
    let err = decode_map(&reseal(bad), Path::new("g.grovemap")).unwrap_err();
    assert!(err.to_string().contains("grid section"), "{err}");
    // A file cut inside its sections is reported as cut, not as damaged.
    for cut in [3, 20, 40] {
        let err = decode_map(&bytes[..bytes.len() - cut], Path::new("g.grovemap")).unwrap_err();
        assert!(
            matches!(err, Error::TruncatedMap { .. }),
            "cut {cut}: {err}"
        );
    }
    // A truncated payload too.
    let mut short = bytes[..bytes.len() - 4].to_vec();
    let n = short.len();
    short.truncate(n - 1);
    let len_at = n - 32 - 8;
    short[len_at..len_at + 8].copy_from_slice(&31u64.to_le_bytes());
    short.extend_from_slice(&[0; 4]);
    assert!(decode_map(&reseal(short), Path::new("g.grovemap")).is_err());
}

/// A map with a store of looks fed by a few scans of a 5-beam scanner.
fn map_with_looks() -> ObjectMap {
    map_with_looks_under(None)
}

/// [`map_with_looks`] with the store of looks under the half-life policy if `half_life_s`.
fn map_with_looks_under(half_life_s: Option<f64>) -> ObjectMap {
    use grovemap::effort::{LookConfig, LookSampler, Looks};
    use grovemap::{Pose2, ScanGeometry};
    let geometry = ScanGeometry::ros_uniform(-1.0, 0.5, 5, 0.1, 12.0, Pose2::identity()).unwrap();
    let config = LookConfig::new(3.0, 0.1)
        .unwrap()
        .with_nan_as_no_return(true);
    let builder = ObservationStore::builder().quota(200).seed(9);
    let builder = match half_life_s {
        Some(h) => builder.half_life(h),
        None => builder,
    };
    let store = builder.build().unwrap();
    let mut looks = Looks::new(store, LookSampler::new(config, 4));
    for k in 0..40 {
        let pose = Pose2::new(100.0 + 0.1 * k as f64, -5.0, 0.02 * k as f64);
        let ranges = [3.0, f32::NAN, 12.0, 7.5, f32::INFINITY];
        looks
            .record_scan(&geometry, &ranges, pose, 1000.0 + 0.1 * k as f64)
            .unwrap();
    }
    // Past its quota (p is that of equal probability; a half-life store keeps p = 1).
    assert!(looks.store().offered() > 200 && looks.store().len() == 200);
    assert!(half_life_s.is_some() || looks.store().p() < 1.0);
    small().with_looks(looks)
}

#[test]
fn the_looks_section_round_trips_and_continues_exactly() {
    // Both kinds of store: equal probability, and half-life (whose keys follow the records).
    for half_life_s in [None, Some(2.0)] {
        looks_round_trip(half_life_s);
    }
}

fn looks_round_trip(half_life_s: Option<f64>) {
    use grovemap::{Pose2, ScanGeometry};
    let map = map_with_looks_under(half_life_s);
    assert_eq!(
        map.looks().unwrap().store().snapshot().key.is_empty(),
        half_life_s.is_none()
    );
    let bytes = encode_map(&map);
    let back = decode_map(&bytes, Path::new("l.grovemap")).unwrap();
    assert_eq!(key(&back), key(&map));
    let (a, b) = (
        map.looks().unwrap(),
        back.looks().expect("the looks are kept"),
    );
    assert_eq!(a.store().snapshot(), b.store().snapshot());
    assert_eq!(a.config(), b.config());
    assert_eq!(a.sampler().rng_state(), b.sampler().rng_state());
    assert_eq!(encode_map(&back), bytes);
    // Saved, restored and continued = uninterrupted.
    let geometry = ScanGeometry::ros_uniform(-1.0, 0.5, 5, 0.1, 12.0, Pose2::identity()).unwrap();
    let (mut a, mut b) = (map.clone(), back);
    for m in [&mut a, &mut b] {
        m.looks_mut()
            .unwrap()
            .record_scan(
                &geometry,
                &[1.0f32, 2.0, 3.0, 4.0, 5.0],
                Pose2::new(101.0, -4.0, 0.3),
                1010.0,
            )
            .unwrap();
    }
    assert_eq!(
        a.looks().unwrap().store().snapshot(),
        b.looks().unwrap().store().snapshot()
    );
    // A damaged looks section is refused, not half-read: cut its store's last byte.
    let mut cut = bytes.clone();
    cut.truncate(cut.len() - 4);
    let mut without = map.clone();
    without.set_looks(None);
    let look_at = encode_map(&without).len() - 4;
    assert_eq!(&cut[look_at..look_at + 4], b"look");
    let len = u64::from_le_bytes(cut[look_at + 4..look_at + 12].try_into().unwrap());
    cut[look_at + 4..look_at + 12].copy_from_slice(&(len - 1).to_le_bytes());
    cut.pop();
    cut.extend_from_slice(&[0u8; 4]);
    let e = decode_map(&reseal(cut), Path::new("l.grovemap")).unwrap_err();
    assert!(e.to_string().contains("looks section"), "{e}");
}

/// A file written before the looks section existed: the same bytes as a map without looks
/// (the writer of such a file is the current one without the section; the layout test above
/// pins it to the documented layout). It loads, with no looks.
#[test]
fn an_old_file_without_looks_still_loads() {
    let with = map_with_looks();
    let bytes = encode_map(&with);
    // Strip the looks section (it is the last one) and reseal: what an older writer wrote.
    let mut without = with.clone();
    without.set_looks(None);
    let look_at = encode_map(&without).len() - 4;
    assert_eq!(&bytes[look_at..look_at + 4], b"look");
    let mut body = bytes[..look_at].to_vec();
    body.extend_from_slice(&[0u8; 4]);
    let old = reseal(body);
    assert_eq!(old, encode_map(&without));
    let back = decode_map(&old, Path::new("old.grovemap")).unwrap();
    assert!(back.looks().is_none());
    assert_eq!(key(&back), key(&with));
}

fn half_life_map() -> ObjectMap {
    let store = ObservationStore::builder()
        .quota(200)
        .half_life(2.5)
        .seed(8)
        .build()
        .unwrap();
    map_with(store, BandwidthChoice::Rule(BandwidthRule::Scott), 80, 20)
}

#[test]
fn half_life_maps_round_trip_and_continue_exactly() {
    let dir = scratch("halflife");
    let path = dir.join("h.grovemap");
    let m = half_life_map();
    assert_eq!(m.store().snapshot().key.len(), 200);
    save_map(&path, &m).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(bytes[24], 2);
    assert_eq!(f64::from_le_bytes(bytes[32..40].try_into().unwrap()), 2.5);
    // Header, columns, the KEYS section (12 + 8n bytes), the checksum.
    assert_eq!(bytes.len(), 208 + 22 * 200 + 12 + 8 * 200 + 4);
    let back = load_map(&path).unwrap();
    assert_eq!(key(&back), key(&m));
    assert_eq!(back.store().policy(), Policy::HalfLife { half_life_s: 2.5 });
    assert_eq!(encode_map(&back), bytes);
    // Loading and continuing gives exactly what an uninterrupted run gives.
    let (mut a, mut b) = (m, back);
    let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(77);
    for k in 0..60 {
        let extra: Vec<_> = (0..25)
            .map(|_| {
                Observation::new(
                    100.0 + rng.random_range(0.0..50.0),
                    rng.random_range(-20.0..10.0),
                    1010.0 + k as f64 * 0.1,
                )
            })
            .collect();
        a.insert_batch(&extra);
        b.insert_batch(&extra);
    }
    assert_eq!(key(&a), key(&b));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn half_life_keys_are_checked_and_future_policies_refused() {
    let good = encode_map(&half_life_map());
    let p = Path::new("h.grovemap");
    // A policy id from the future gets its own error.
    let mut b = good.clone();
    b[24] = 3;
    let e = decode_map(&reseal(b), p).unwrap_err();
    assert!(matches!(e, Error::UnknownMapPolicy { id: 3, .. }), "{e:?}");
    assert!(e.to_string().contains("needs a newer grovemap"), "{e}");
    // The KEYS section missing (policy 2 without keys) or present under policy 0.
    let n = 200;
    let cols_end = 208 + 22 * n;
    let mut no_keys = good[..cols_end].to_vec();
    no_keys.extend_from_slice(&[0; 4]);
    let e = decode_map(&reseal(no_keys.clone()), p).unwrap_err();
    assert!(
        e.to_string().contains("without its section \"KEYS\""),
        "{e}"
    );
    let mut as_alpha = good.clone();
    as_alpha[24] = 0;
    as_alpha[32..40].copy_from_slice(&1.0f64.to_le_bytes());
    let e = decode_map(&reseal(as_alpha), p).unwrap_err();
    assert!(e.to_string().contains("which keeps no keys"), "{e}");
    // A non-finite key.
    let mut bad = good.clone();
    bad[cols_end + 12..cols_end + 20].copy_from_slice(&f64::NAN.to_le_bytes());
    let e = decode_map(&reseal(bad), p).unwrap_err();
    assert!(e.to_string().contains("record key"), "{e}");
    // Truncated keys.
    let mut short = good[..cols_end].to_vec();
    short.extend_from_slice(b"KEYS");
    short.extend_from_slice(&16u64.to_le_bytes());
    short.extend_from_slice(&[0; 16]);
    short.extend_from_slice(&[0; 4]);
    let e = decode_map(&reseal(short), p).unwrap_err();
    assert!(e.to_string().contains("2 keys for 200 observations"), "{e}");
    // A half-life that is not positive.
    let mut zero = good;
    zero[32..40].copy_from_slice(&0.0f64.to_le_bytes());
    let e = decode_map(&reseal(zero), p).unwrap_err();
    assert!(e.to_string().contains("half_life_s"), "{e}");
}

#[test]
fn a_grove_section_with_a_huge_place_count_is_refused_without_allocating() {
    // Found by the map_file fuzz target: a regular grove of 2^32 places with one correction
    // made the decoder size a per-place vector (4.7 GB). The grove's place bound refuses it.
    let known = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fuzz/known/map_file-oom-grove-corrections");
    let bytes = std::fs::read(&known).unwrap();
    for b in [bytes.clone(), reseal(bytes)] {
        assert!(decode_map(&b, Path::new("fuzz.gmap")).is_err());
    }
}

/// A version-1 file (positions as `f32` metres, 14 bytes per observation) still loads: its
/// positions are quantised on reading, within half a quantum of what it held; the rest reads
/// as written, and saving writes version 2.
#[test]
fn a_version_1_file_loads_with_its_positions_quantised() {
    let m = map_with(
        ObservationStore::builder()
            .quota(300)
            .seed(9)
            .build()
            .unwrap(),
        BandwidthChoice::Rule(BandwidthRule::Scott),
        40,
        7,
    );
    let s = m.store().snapshot();
    let n = s.len();
    assert!(n > 100);
    let v2 = encode_map(&m);
    // The version-1 layout: the same header, then f32 x, y, t and u16 tags, then the CRC.
    let mut v1 = v2[..208].to_vec();
    v1[8..12].copy_from_slice(&1u32.to_le_bytes());
    // Positions off the quantum centres, as an f32 writer left them.
    let local: Vec<(f32, f32)> = (0..n)
        .map(|i| s.position_m(i))
        .map(|(x, y)| {
            (
                (x + 0.3 * s.quantum_m()) as f32,
                (y - 0.2 * s.quantum_m()) as f32,
            )
        })
        .collect();
    for v in local.iter().map(|p| p.0).chain(local.iter().map(|p| p.1)) {
        v1.extend_from_slice(&v.to_le_bytes());
    }
    for t in &s.t_s {
        v1.extend_from_slice(&t.to_le_bytes());
    }
    for g in &s.tag {
        v1.extend_from_slice(&g.to_le_bytes());
    }
    v1.extend_from_slice(&[0; 4]);
    let v1 = reseal(v1);
    assert_eq!(v1.len(), 208 + 14 * n + 4);
    let back = decode_map(&v1, Path::new("old.grovemap")).unwrap();
    let b = back.store().snapshot();
    assert_eq!((b.len(), &b.t_s, &b.tag), (n, &s.t_s, &s.tag));
    assert_eq!((b.p, b.offered, b.rng_state), (s.p, s.offered, s.rng_state));
    let half = 0.5 * b.quantum_m();
    for (i, &(x, y)) in local.iter().enumerate() {
        let (bx, by) = b.position_m(i);
        assert!(
            (bx - f64::from(x)).abs() <= half && (by - f64::from(y)).abs() <= half,
            "observation {i}: ({bx}, {by}) read from ({x}, {y})"
        );
    }
    // A non-finite version-1 position is refused, not quantised into a wrong map.
    let mut bad = v1[..v1.len() - 4].to_vec();
    bad[208..212].copy_from_slice(&f32::NAN.to_le_bytes());
    bad.extend_from_slice(&[0; 4]);
    let e = decode_map(&reseal(bad), Path::new("nan.grovemap")).unwrap_err();
    assert!(e.to_string().contains("not finite"), "{e}");
    // Saved again, it is a version-2 file that continues exactly.
    let again = encode_map(&back);
    assert_eq!(u32::from_le_bytes(again[8..12].try_into().unwrap()), 2);
    assert_eq!(
        decode_map(&again, Path::new("new.grovemap"))
            .unwrap()
            .store()
            .snapshot(),
        b
    );
    // A damaged version field is still told apart by the checksum.
    let mut damaged = v2.clone();
    damaged[8] = 1;
    assert!(matches!(
        decode_map(&damaged, Path::new("d.grovemap")).unwrap_err(),
        Error::MapChecksum { .. }
    ));
}

/// Issue 10: a map file holding an infinite time (a sealed file: the checksum matches) is
/// refused on load, naming the record, rather than showing `time: 0 .. inf s`.
#[test]
fn issue_10_an_infinite_time_is_refused() {
    let good = encode_map(&small());
    let n = u64::from_le_bytes(good[200..208].try_into().unwrap()) as usize;
    assert!(n > 0);
    let mut b = good.clone();
    let at = 208 + 16 * n;
    b[at..at + 4].copy_from_slice(&f32::INFINITY.to_le_bytes());
    let e = decode_map(&reseal(b), Path::new("inf.grovemap")).unwrap_err();
    assert!(matches!(e, Error::InvalidMap { .. }), "{e}");
    assert!(
        e.to_string().contains("inf.grovemap") && e.to_string().contains("not finite"),
        "{e}"
    );
    // The I/O error's own text does not repeat the operating system's message (issue 12):
    // that is its source, which anyhow prints once.
    let e = load_map(Path::new("/nonexistent/dir/m.grovemap")).unwrap_err();
    assert_eq!(e.to_string(), "reading /nonexistent/dir/m.grovemap");
    assert!(std::error::Error::source(&e).is_some());
}
