//! Map files written by earlier releases load, and today's format is frozen.
//!
//! The files in `tests/data/maps/` were written by the `grovemap` binaries themselves, not by
//! this test's encoder:
//! - `v1_demo.grovemap` (and `v1_demo_stored.csv`, the stored points it printed) and
//!   `v1_looks.grovemap`: format version 1, by commit `f601c08` (the last before version 2),
//!   with `grovemap demo --observations 20000 --quota 300` and
//!   `grovemap map --input scans.csv --quota 50` on thirty 3-beam scans driving along x
//!   (`r = 8 (no return), 1.85, 1.0` at range_max 8). The expected values below are what that
//!   build's `grovemap info` printed for them.
//! - `v2_demo.grovemap` and `v2_half_life_looks.grovemap`: version 2 by this build (the same
//!   demo, and the same map under `--half-life-s 10`), so that a change of the format shows
//!   here as bytes that no longer round-trip.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a panic is a test failure report

use std::path::PathBuf;

use grovemap::Policy;
use grovemap_io::{encode_map, load_map};

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/maps")
        .join(name)
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * b.abs()
}

#[test]
fn a_version_1_demo_map_loads_with_its_points() {
    let map = load_map(&data("v1_demo.grovemap")).unwrap();
    let s = map.store();
    // `info` of the writing build: 300 stored (quota 300), p 1.447366e-2, 20000 offered in
    // 200 periods, origin (29, 44), cells of 2 m, bandwidth 0.3 m, a 540 x 580 grid of 0.1 m.
    assert_eq!((s.len(), s.quota()), (300, Some(300)));
    assert_eq!(s.policy(), Policy::EqualProbability { alpha: 1.0 });
    assert!(close(s.p(), 1.447366e-2, 1e-6), "{}", s.p());
    assert_eq!((s.offered(), s.periods()), (20_000, 200));
    assert_eq!(s.origin(), Some(grovemap::Point2::new(29.0, 44.0)));
    let g = map.grid().expect("the demo's grid");
    assert_eq!((g.width(), g.height(), g.resolution_m()), (540, 580, 0.1));
    let b = map.bandwidth().unwrap();
    assert_eq!((b.hx(), b.hy()), (0.3, 0.3));
    // The points, against the CSV the same run wrote: version 1 held f32 metres from the
    // origin, quantised on reading to cells / 65536 = 3.05e-5 m, so each is within half a
    // quantum plus the f32 rounding of a 50 m offset (4e-6 m) of what the old build stored.
    let csv = std::fs::read_to_string(data("v1_demo_stored.csv")).unwrap();
    let mut want: Vec<(f64, f64, f64, u16)> = csv
        .lines()
        .skip(1)
        .map(|l| {
            let v: Vec<&str> = l.split(',').collect();
            (
                v[0].parse().unwrap(),
                v[1].parse().unwrap(),
                v[2].parse().unwrap(),
                v[3].parse().unwrap(),
            )
        })
        .collect();
    let mut got: Vec<(f64, f64, f64, u16)> = s
        .iter()
        .map(|o| (o.position.x, o.position.y, o.time_s, o.tag.0))
        .collect();
    assert_eq!(got.len(), want.len());
    let key = |p: &(f64, f64, f64, u16)| {
        (
            p.2,
            p.3,
            (p.0 * 1e3).round() as i64,
            (p.1 * 1e3).round() as i64,
        )
    };
    want.sort_by(|a, b| key(a).partial_cmp(&key(b)).unwrap());
    got.sort_by(|a, b| key(a).partial_cmp(&key(b)).unwrap());
    let tol = 0.5 * 2.0 / 65536.0 + 4e-6;
    for (g, w) in got.iter().zip(&want) {
        assert!(
            (g.0 - w.0).abs() <= tol && (g.1 - w.1).abs() <= tol && g.2 == w.2 && g.3 == w.3,
            "{g:?} against {w:?}"
        );
    }
}

#[test]
fn a_version_1_map_with_looks_loads_them() {
    let map = load_map(&data("v1_looks.grovemap")).unwrap();
    let s = map.store();
    // `info`: 50 stored (quota 50), p 8.219271e-1, 60 offered in 30 periods; looks: 325 of
    // 325 offered (quota 100000), 1 per m, 0.1 s per scan; bandwidth 0.2 m.
    assert_eq!((s.len(), s.offered(), s.periods()), (50, 60, 30));
    assert!(close(s.p(), 8.219271e-1, 1e-6), "{}", s.p());
    let looks = map.looks().expect("its looks");
    assert_eq!((looks.store().len(), looks.store().offered()), (325, 325));
    assert_eq!(looks.store().quota(), Some(100_000));
    assert_eq!(
        (looks.config().looks_per_m(), looks.config().scan_period_s()),
        (1.0, 0.1)
    );
    assert_eq!(map.bandwidth().unwrap().hx(), 0.2);
    assert!(map.grove().is_none() && map.grid().is_none());
}

#[test]
fn version_2_files_round_trip_to_the_same_bytes() {
    for name in ["v2_demo.grovemap", "v2_half_life_looks.grovemap"] {
        let bytes = std::fs::read(data(name)).unwrap();
        let map = load_map(&data(name)).unwrap();
        assert_eq!(encode_map(&map), bytes, "{name}: the format changed");
    }
    let map = load_map(&data("v2_half_life_looks.grovemap")).unwrap();
    assert_eq!(map.store().policy(), Policy::HalfLife { half_life_s: 10.0 });
    assert_eq!(map.store().len(), 50);
    assert_eq!(map.looks().unwrap().store().len(), 325);
}
