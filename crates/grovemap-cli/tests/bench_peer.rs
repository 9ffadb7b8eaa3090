//! `grovemap bench-peer` on tiny inputs: the JSON it prints and the `.npy` results it writes,
//! checked against a brute-force evaluation (the harness in `tools/bench/` relies on both).

#![allow(clippy::unwrap_used, clippy::expect_used)] // a panic is a test failure report

mod common;

use common::grovemap;
use std::path::{Path, PathBuf};

use grovemap_io::{read_npy_f64, write_npy_f64};

fn scratch(name: &str) -> PathBuf {
    common::scratch_dir("bench", name)
}

/// The number after `"key": ` in a flat JSON object.
fn number(json: &str, key: &str) -> f64 {
    let pat = format!("\"{key}\": ");
    let at = json
        .find(&pat)
        .unwrap_or_else(|| panic!("{key} missing in {json}"))
        + pat.len();
    let rest = &json[at..];
    let end = rest.find([',', '}']).unwrap();
    rest[..end].trim().parse().unwrap()
}

/// A deterministic scatter of `n` points (a quasi-random sequence) over `w x h` metres.
fn scatter(n: usize, w: f64, h: f64) -> Vec<[f64; 2]> {
    (0..n)
        .map(|i| {
            let u = (i as f64 * 0.618_033_988_749_895).fract();
            let v = (i as f64 * 0.754_877_666_246_692_7).fract();
            [u * w, v * h]
        })
        .collect()
}

fn save(path: &Path, rows: &[[f64; 2]]) {
    let flat: Vec<f64> = rows.iter().flatten().copied().collect();
    write_npy_f64(path, &[rows.len(), 2], &flat).unwrap();
}

fn run_ok(args: &[&str]) -> String {
    let o = grovemap(args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8(o.stdout).unwrap()
}

#[test]
fn points_prints_json_and_writes_exact_densities() {
    let d = scratch("points");
    let stored = scatter(200, 6.0, 5.0);
    let queries = scatter(7, 6.0, 5.0)
        .into_iter()
        .map(|[x, y]| [x + 0.05, y - 0.03])
        .collect::<Vec<_>>();
    save(&d.join("s.npy"), &stored);
    save(&d.join("q.npy"), &queries);
    let out = d.join("dens.npy");
    let json = run_ok(&[
        "bench-peer",
        "points",
        "--stored",
        d.join("s.npy").to_str().unwrap(),
        "--queries",
        d.join("q.npy").to_str().unwrap(),
        "--bandwidth",
        "0.4,0.25",
        "--runs",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        json.trim_start().starts_with("{\"mode\": \"points\""),
        "{json}"
    );
    assert_eq!(number(&json, "stored"), 200.0);
    assert_eq!(number(&json, "queries"), 7.0);
    // A timing: present and a finite number (its value is the machine's, not tested).
    assert!(number(&json, "query_one_core_median_s").is_finite());
    assert!(number(&json, "store_memory_bytes") >= 200.0 * 10.0);
    // The densities against the full sum (no window) over the input positions, in f64: the
    // truncation bound is 1e-9 of the kernel peak, and each stored position is within half a
    // quantum `d = cell / 131072` of its input per axis, which moves a kernel term by at most
    // `d / h e^(-1/2)` of the peak per axis (the steepest slope of exp(-u^2 / 2) is e^(-1/2)).
    let a = read_npy_f64(&out).unwrap();
    assert_eq!(a.shape, vec![7]);
    let (hx, hy) = (0.4, 0.25);
    let peak = 1.0 / (std::f64::consts::TAU * hx * hy);
    let d = number(&json, "cell_m") / 131_072.0;
    let moved = (-0.5f64).exp() * (d / hx + d / hy);
    for (q, f) in queries.iter().zip(&a.data) {
        let exact: f64 = stored
            .iter()
            .map(|p| {
                let (u, v) = ((q[0] - p[0]) / hx, (q[1] - p[1]) / hy);
                (-0.5 * (u * u + v * v)).exp()
            })
            .sum::<f64>()
            * peak
            / stored.len() as f64;
        assert!(
            (f - exact).abs() <= 1e-12 * exact + (1e-9 + moved) * peak,
            "{f} vs {exact}"
        );
    }
    assert!((number(&json, "density_sum") - a.data.iter().sum::<f64>()).abs() < 1e-9);
}

#[test]
fn kde2d_grid_and_store_modes() {
    let d = scratch("kde2d");
    let pts = scatter(500, 8.0, 6.0);
    save(&d.join("p.npy"), &pts);
    let out = d.join("k.npy");
    let json = run_ok(&[
        "bench-peer",
        "kde2d",
        "--points",
        d.join("p.npy").to_str().unwrap(),
        "--n",
        "64",
        "--runs",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(json.contains("\"mode\": \"kde2d\""), "{json}");
    assert!(json.contains("\"bandwidth_m\": ["), "{json}");
    let k = read_npy_f64(&out).unwrap();
    assert_eq!(k.shape, vec![64, 64]);
    // Botev's limits are the range plus a quarter on each side: 12 m x 9 m, about; the
    // density integrates to one over them.
    let cell = (8.0 * 1.5 / 64.0) * (6.0 * 1.5 / 64.0);
    let mass: f64 = k.data.iter().sum::<f64>() * cell;
    assert!((mass - 1.0).abs() < 0.03, "mass {mass}");

    let g = d.join("g.npy");
    let json = run_ok(&[
        "bench-peer",
        "grid",
        "--points",
        d.join("p.npy").to_str().unwrap(),
        "--bandwidth",
        "0.5,0.5",
        "--origin",
        "-2,-2",
        "--resolution",
        "0.2",
        "--cells",
        "64",
        "--runs",
        "1",
        "--out",
        g.to_str().unwrap(),
    ]);
    assert!(json.contains("\"mode\": \"grid\""), "{json}");
    let mass: f64 = read_npy_f64(&g).unwrap().data.iter().sum::<f64>() * 0.04;
    assert!((mass - 1.0).abs() < 0.01, "mass {mass}");

    // Ten scans of 100 hits each, through a store of 150.
    let rows: Vec<f64> = pts
        .iter()
        .chain(&pts)
        .enumerate()
        .flat_map(|(i, p)| [p[0], p[1], (i / 100) as f64 * 0.1])
        .collect();
    write_npy_f64(&d.join("o.npy"), &[1000, 3], &rows).unwrap();
    let json = run_ok(&[
        "bench-peer",
        "store",
        "--points",
        d.join("o.npy").to_str().unwrap(),
        "--quota",
        "150",
        "--queries",
        d.join("p.npy").to_str().unwrap(),
        "--grid-origin",
        "-2,-2",
        "--grid-resolution",
        "0.25",
        "--grid-cells",
        "64",
        "--runs",
        "1",
    ]);
    assert_eq!(number(&json, "offered"), 1000.0);
    assert_eq!(number(&json, "periods"), 10.0);
    assert_eq!(number(&json, "stored"), 150.0);
    assert_eq!(number(&json, "queries"), 500.0);
}

#[test]
fn a_wrong_array_is_a_named_error() {
    let d = scratch("bad");
    // Three columns are fine for points (x, y, ignored); one column is not.
    write_npy_f64(&d.join("one.npy"), &[4], &[1.0, 2.0, 3.0, 4.0]).unwrap();
    let o = grovemap(&[
        "bench-peer",
        "kde2d",
        "--points",
        d.join("one.npy").to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("one.npy") && err.contains("shape (n, 2+)"),
        "{err}"
    );
}
