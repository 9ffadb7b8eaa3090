//! A CARMEN log to a bounded store, in scans per second: parsing (`LogReader`), conversion to
//! world points (`ScanGeometry::project_into`) and the store update (one `insert_batch` per
//! scan, quota 10 000), the whole of `grovemap map` but the progress bar and the file write.
//!
//! The log is `intel-corrected.log` from the shared data sets (906 usable scans of 180 beams,
//! 1.7 MB, read into memory once) or, where it is absent, a synthetic log of the same shape.

use std::path::PathBuf;

use grovemap::{Observation, ObservationStore, ScanGeometry, ScanPoints};
use grovemap_io::{LogFormat, LogOptions, LogReader, LogRecord};

fn main() {
    divan::main();
}

/// The Intel log's bytes, or a synthetic log of 900 scans with 180 beams and 16 ODOM lines
/// between scans.
fn log_bytes() -> Vec<u8> {
    let root = std::env::var_os("GROVEMAP_SHARED_DATA").map_or_else(
        || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"),
        PathBuf::from,
    );
    let p = root.join("carmen-radish-corrected/intel-corrected.log");
    if let Ok(b) = std::fs::read(&p) {
        return b;
    }
    eprintln!("{} is absent: benching a synthetic log", p.display());
    let mut s = String::new();
    for k in 0..900 {
        let t = 30.0 + k as f64 * 0.5;
        let (x, y, th) = (k as f64 * 0.05, (k as f64 * 0.01).sin(), k as f64 * 0.01);
        for _ in 0..16 {
            s += &format!("ODOM {x} {y} {th} 0 0 0 {t} pippo {t}\n");
        }
        s += "FLASER 180";
        for i in 0..180 {
            s += &format!(" {:.2}", 1.0 + (i % 37) as f64 * 0.1);
        }
        s += &format!(" {x} {y} {th} {x} {y} {th} {t} pippo {t}\nNEFF 100\n");
    }
    s.into_bytes()
}

fn reader(bytes: &[u8]) -> LogReader<&[u8]> {
    match LogReader::new(
        bytes,
        "intel.log".as_ref(),
        LogFormat::Carmen,
        LogOptions::default(),
    ) {
        Ok(r) => r,
        Err(e) => panic!("reader: {e}"),
    }
}

fn scan_count(bytes: &[u8]) -> usize {
    reader(bytes)
        .filter(|x| matches!(x, Ok(LogRecord::Scan(_))))
        .count()
}

/// Parsing only: every line of the log into records.
#[divan::bench]
fn parse(bencher: divan::Bencher<'_, '_>) {
    let bytes = log_bytes();
    bencher
        .counter(divan::counter::ItemsCount::new(scan_count(&bytes)))
        .bench_local(|| scan_count(divan::black_box(&bytes)));
}

/// Parsing, conversion to world points and the store update: the `grovemap map` pipeline.
#[divan::bench]
fn parse_project_store(bencher: divan::Bencher<'_, '_>) {
    let bytes = log_bytes();
    bencher
        .counter(divan::counter::ItemsCount::new(scan_count(&bytes)))
        .bench_local(|| {
            let mut store = match ObservationStore::builder().quota(10_000).seed(1).build() {
                Ok(s) => s,
                Err(e) => panic!("store: {e}"),
            };
            let mut geometry: Option<ScanGeometry> = None;
            let mut points = ScanPoints::default();
            let mut batch: Vec<Observation> = Vec::with_capacity(180);
            for rec in reader(divan::black_box(&bytes)) {
                let Ok(LogRecord::Scan(scan)) = rec else {
                    continue;
                };
                let g = match &geometry {
                    Some(g) if g.beam_count() == scan.ranges_m.len() => g,
                    _ => match scan.geometry() {
                        Ok(g) => geometry.insert(g),
                        Err(e) => panic!("geometry: {e}"),
                    },
                };
                let Some(pose) = scan.pose else { continue };
                if g.project_into(&scan.ranges_m, pose, &mut points).is_err() {
                    continue;
                }
                batch.clear();
                batch.extend(
                    points
                        .points()
                        .iter()
                        .map(|b| Observation::new(b.p_world.x, b.p_world.y, scan.stamp_s)),
                );
                store.insert_batch(&batch);
            }
            divan::black_box(store.len())
        });
}
