//! Point densities and Scott's rule against the committed vectors of SciPy 1.17.1's
//! `gaussian_kde` (a direct sum; its kernel covariance set to the bandwidth matrix), and
//! Silverman's robust rule against NumPy's standard deviation and percentiles, written by
//! `tools/reference/kde_point_vectors.py`.
//!
//! Tolerances from the arithmetic: a density is a sum of `N <= 2000` kernels, each exact to a
//! few ulps, so both sums agree to about `N * 2^-52 < 5e-13` of the sum; the windowed
//! [`Kde::density`] may also drop kernels below `eps` of the peak (`|f_r - f| <= eps
//! phi_H(0)`, see [`Accuracy`]). Densities below `1e-6` of the peak (the convention of the
//! peer benchmarks) are only checked to be below it on both sides. Scott's bandwidths are one square root of a variance apart:
//! `1e-12` relative; Silverman's too, or one linear interpolation between the same two order
//! statistics (a few ulps).

#![allow(clippy::unwrap_used, clippy::expect_used)] // a panic is a test failure report

use std::path::{Path, PathBuf};

use grovemap::{Accuracy, Bandwidth, BandwidthRule, Kde, Observation, ObservationStore, Point2};

struct Case {
    name: String,
    bandwidth: (f64, f64),
    scott: (f64, f64),
    silverman: (f64, f64),
    points: Vec<Point2>,
    queries: Vec<(Point2, f64)>,
    /// `(x0, y0, x1, y1, probability)`.
    rects: Vec<[f64; 5]>,
    /// `(cx, cy, half_length, half_width, theta, probability)`, isotropic cases only.
    rotated: Vec<[f64; 6]>,
}

fn parse(file: &Path) -> Case {
    let text = std::fs::read_to_string(file).unwrap();
    let mut lines = text
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty());
    let nums = |l: &str| -> Vec<f64> {
        l.split_whitespace()
            .map(|t| {
                t.parse()
                    .unwrap_or_else(|e| panic!("{}: {t:?}: {e}", file.display()))
            })
            .collect()
    };
    let mut case = Case {
        name: String::new(),
        bandwidth: (0.0, 0.0),
        scott: (0.0, 0.0),
        silverman: (f64::NAN, f64::NAN),
        points: Vec::new(),
        queries: Vec::new(),
        rects: Vec::new(),
        rotated: Vec::new(),
    };
    while let Some(line) = lines.next() {
        let (key, rest) = line.split_once(' ').unwrap_or((line, ""));
        match key {
            "name" => case.name = rest.to_owned(),
            "bandwidth" | "scott" | "silverman" => {
                let v = nums(rest);
                let pair = (v[0], v[1]);
                match key {
                    "scott" => case.scott = pair,
                    "silverman" => case.silverman = pair,
                    _ => case.bandwidth = pair,
                }
            }
            "points" | "queries" => {
                let n: usize = rest.trim().parse().unwrap();
                for _ in 0..n {
                    let v = nums(lines.next().unwrap());
                    let p = Point2::new(v[0], v[1]);
                    if key == "points" {
                        case.points.push(p);
                    } else {
                        case.queries.push((p, v[2]));
                    }
                }
            }
            "rects" | "rotated" => {
                let n: usize = rest.trim().parse().unwrap();
                for _ in 0..n {
                    let v = nums(lines.next().unwrap());
                    if key == "rects" {
                        case.rects.push(v.try_into().unwrap());
                    } else {
                        case.rotated.push(v.try_into().unwrap());
                    }
                }
            }
            other => panic!("{}: unknown line {other:?}", file.display()),
        }
    }
    case
}

fn cases() -> Vec<Case> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/kde_points");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "txt"))
        .collect();
    files.sort();
    assert_eq!(files.len(), 5, "{}", dir.display());
    files.iter().map(|f| parse(f)).collect()
}

/// The store the references saw: cell 2 m at the origin, so each point, on the centre of a
/// quantum, reads back exactly.
fn store(points: &[Point2]) -> ObservationStore {
    let mut s = ObservationStore::builder()
        .cell_size(2.0)
        .origin(Point2::origin())
        .build()
        .unwrap();
    let obs: Vec<Observation> = points
        .iter()
        .map(|p| Observation::new(p.x, p.y, 0.0))
        .collect();
    assert_eq!(s.insert_batch(&obs).stored, obs.len());
    let back: Vec<Point2> = s.iter().map(|o| o.position).collect();
    let mut want = points.to_vec();
    let key = |p: &Point2| (p.x.to_bits(), p.y.to_bits());
    want.sort_by_key(key);
    let mut got = back;
    got.sort_by_key(key);
    assert_eq!(got, want, "positions read back exactly");
    s
}

#[test]
fn densities_match_scipy() {
    for case in cases() {
        let s = store(&case.points);
        let (hx, hy) = case.bandwidth;
        let bw = Bandwidth::new(hx, hy).unwrap();
        let eps = 1e-12;
        let kde = Kde::with_accuracy(&s, bw, Accuracy::relative_to_peak(eps).unwrap());
        let phi0 = bw.peak_density();
        let sum_tol = 5e-13;
        let (mut worst, mut checked) = (0.0f64, 0usize);
        for &(q, want) in &case.queries {
            let exact = kde.density_exact(q);
            let windowed = kde.density(q).unwrap();
            if want < 1e-6 * phi0 {
                // The far tail: a relative bound means nothing where single kernels
                // underflow; both below the threshold is agreement.
                assert!(
                    exact < 1e-6 * phi0 * (1.0 + sum_tol),
                    "{} at {q}",
                    case.name
                );
                assert!(windowed <= exact + eps * phi0, "{} at {q}", case.name);
                continue;
            }
            let tol = sum_tol * want;
            assert!(
                (exact - want).abs() <= tol,
                "{} at {q}: exact sum {exact:e} against {want:e}",
                case.name
            );
            assert!(
                (windowed - want).abs() <= tol + eps * phi0,
                "{} at {q}: windowed {windowed:e} against {want:e}",
                case.name
            );
            worst = worst.max((exact - want).abs() / want);
            checked += 1;
        }
        assert!(
            checked >= 50,
            "{}: only {checked} queries checked",
            case.name
        );
        eprintln!(
            "{}: {checked} queries above 1e-6 of the peak, worst relative difference {worst:.2e}",
            case.name
        );
    }
}

#[test]
fn scotts_rule_matches_scipy() {
    for case in cases() {
        let s = store(&case.points);
        let h = BandwidthRule::Scott.select(&s).unwrap();
        for (ours, theirs, axis) in [(h.hx(), case.scott.0, "x"), (h.hy(), case.scott.1, "y")] {
            assert!(
                (ours - theirs).abs() <= 1e-12 * theirs,
                "{} {axis}: Scott {ours} against gaussian_kde's {theirs}",
                case.name
            );
        }
    }
}

#[test]
fn silvermans_robust_rule_matches_numpy() {
    let (mut iqr_branch, mut sd_fallback) = (0, 0);
    for case in cases() {
        assert!(
            case.silverman.0.is_finite(),
            "{}: no silverman line",
            case.name
        );
        let s = store(&case.points);
        let h = BandwidthRule::Silverman.select(&s).unwrap();
        let scott = BandwidthRule::Scott.select(&s).unwrap();
        for (ours, theirs, scott, axis) in [
            (h.hx(), case.silverman.0, scott.hx(), "x"),
            (h.hy(), case.silverman.1, scott.hy(), "y"),
        ] {
            assert!(
                (ours - theirs).abs() <= 1e-12 * theirs,
                "{} {axis}: Silverman {ours} against NumPy's {theirs}",
                case.name
            );
            if theirs < scott * (1.0 - 1e-9) {
                iqr_branch += 1;
            } else {
                sd_fallback += 1;
            }
        }
    }
    // Both branches are exercised by the committed cases.
    assert!(
        iqr_branch > 0 && sd_fallback > 0,
        "{iqr_branch} {sd_fallback}"
    );
}

#[test]
fn rectangle_probabilities_match_scipy() {
    // Each point's mass is a product of two normal intervals, each within a few ulps of
    // SciPy's `ndtr` on the same side of the mean; the window leaves out at most eps / 2.
    let eps = 1e-12;
    let (mut rects, mut rotated, mut worst) = (0, 0, 0.0f64);
    for case in cases() {
        let s = store(&case.points);
        let (hx, hy) = case.bandwidth;
        let kde = Kde::with_accuracy(
            &s,
            Bandwidth::new(hx, hy).unwrap(),
            Accuracy::relative_to_peak(eps).unwrap(),
        );
        let tol = |p: f64| 1e-13 * p.max(1e-3) + eps / 2.0;
        for r in &case.rects {
            let rect =
                grovemap::Rect::new(Point2::new(r[0], r[1]), Point2::new(r[2], r[3])).unwrap();
            let got = kde.probability_in(&rect);
            assert!(
                (got - r[4]).abs() <= tol(r[4]),
                "{}: {r:?}: {got:e} against SciPy's {:e}",
                case.name,
                r[4]
            );
            worst = worst.max((got - r[4]).abs());
            rects += 1;
        }
        assert_eq!(case.rotated.is_empty(), hx != hy, "{}", case.name);
        for r in &case.rotated {
            let got = kde
                .probability_in_rotated(Point2::new(r[0], r[1]), r[2], r[3], r[4])
                .unwrap();
            assert!(
                (got - r[5]).abs() <= tol(r[5]),
                "{}: rotated {r:?}: {got:e} against SciPy's {:e}",
                case.name,
                r[5]
            );
            worst = worst.max((got - r[5]).abs());
            rotated += 1;
        }
    }
    eprintln!("{rects} boxes, {rotated} rotated boxes: worst absolute difference {worst:.2e}");
    assert!(
        rects >= 100 && rotated >= 100,
        "{rects} boxes, {rotated} rotated"
    );
}
