//! `grovemap query`'s numbers against an independent evaluation in the test: the exact
//! Gaussian sum at `--at` and `--queries` points, and the exact rectangle probability (a
//! product of normal CDF differences per point), at two truncation accuracies.
//!
//! The store keeps each position to within half a quantum `q = cell / 65536` per axis; with a
//! fixed bandwidth `query --points` takes the cell `r max(hx, hy)`, `r = sqrt(2 ln(1 / eps))`
//! the window's radius at accuracy `eps`. That moves a kernel term by at most
//! `e^(-1/2) q/2 (1/hx + 1/hy)` of its peak (the steepest slope of `exp(-u^2 / 2)` is
//! `e^(-1/2)`), and a rectangle's mass by at most `phi(0) q/2 (1/hx + 1/hy)`.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a panic is a test failure report

mod common;

use common::{grovemap_ok, scratch_dir};
use statrs::distribution::{ContinuousCDF as _, Normal};

const HX: f64 = 0.3;
const HY: f64 = 0.2;

/// 40 points on a deterministic irregular pattern over about 4 m x 3 m.
fn points() -> Vec<(f64, f64)> {
    (0..40)
        .map(|i| {
            let t = f64::from(i);
            (
                2.0 + 1.8 * (0.7 * t).sin() + 0.05 * t,
                1.5 + 1.2 * (1.3 * t).cos(),
            )
        })
        .collect()
}

/// The untruncated density: `1/n sum 1/(2 pi hx hy) exp(-dx^2/(2 hx^2) - dy^2/(2 hy^2))`.
fn exact_density(pts: &[(f64, f64)], x: f64, y: f64) -> f64 {
    let k = 1.0 / (2.0 * std::f64::consts::PI * HX * HY);
    pts.iter()
        .map(|&(px, py)| {
            let (u, v) = ((x - px) / HX, (y - py) / HY);
            k * (-0.5 * (u * u + v * v)).exp()
        })
        .sum::<f64>()
        / pts.len() as f64
}

/// The exact probability mass in `[x0, x1] x [y0, y1]`.
fn exact_probability(pts: &[(f64, f64)], r: [f64; 4]) -> f64 {
    let n = Normal::standard();
    let phi = |z: f64| n.cdf(z);
    pts.iter()
        .map(|&(px, py)| {
            (phi((r[2] - px) / HX) - phi((r[0] - px) / HX))
                * (phi((r[3] - py) / HY) - phi((r[1] - py) / HY))
        })
        .sum::<f64>()
        / pts.len() as f64
}

/// The rows of the CSV block that starts with `header` in `text`.
fn rows(text: &str, header: &str) -> Vec<Vec<f64>> {
    text.lines()
        .skip_while(|l| *l != header)
        .skip(1)
        .take_while(|l| {
            l.chars()
                .next()
                .is_some_and(|c| c == '-' || c.is_ascii_digit())
        })
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect()
}

#[test]
fn densities_and_probabilities_match_the_exact_sums() {
    let dir = scratch_dir("query-values", "exact");
    let pts = points();
    let csv = dir.join("points.csv");
    let mut text = String::from("x,y\n");
    for (x, y) in &pts {
        text += &format!("{x},{y}\n");
    }
    std::fs::write(&csv, text).unwrap();
    // Queries: a grid over and beyond the points, so that some lie in the tails.
    let mut queries = Vec::new();
    for i in 0..12 {
        for j in 0..9 {
            queries.push((-1.0 + 0.5 * f64::from(i), -1.0 + 0.6 * f64::from(j)));
        }
    }
    let qcsv = dir.join("queries.csv");
    let mut text = String::new();
    for (x, y) in &queries {
        text += &format!("{x},{y}\n");
    }
    std::fs::write(&qcsv, text).unwrap();
    let rects = [
        [0.0, 0.0, 4.0, 3.0],
        [1.0, 1.0, 1.5, 1.2],
        [-5.0, -5.0, 0.5, 9.0],
    ];
    let peak = 1.0 / (2.0 * std::f64::consts::PI * HX * HY);

    for accuracy in [1e-12_f64, 1e-3] {
        let a = accuracy.to_string();
        let radius = (2.0 * (1.0 / accuracy).ln()).sqrt();
        let half_q = 0.5 * radius * HX.max(HY) / 65536.0;
        let per_axis = half_q * (1.0 / HX + 1.0 / HY);
        let moved = (-0.5f64).exp() * per_axis;
        let moved_mass = per_axis / (2.0 * std::f64::consts::PI).sqrt();
        let mut args = vec![
            "query",
            "--points",
            csv.to_str().unwrap(),
            "--quota",
            "inf",
            "--bandwidth",
            "0.3,0.2",
            "--accuracy",
            &a,
            "--at",
            "2,1.5",
            "--queries",
            qcsv.to_str().unwrap(),
        ];
        let rect_args: Vec<String> = rects
            .iter()
            .map(|r| format!("{},{},{},{}", r[0], r[1], r[2], r[3]))
            .collect();
        for r in &rect_args {
            args.extend(["--rect", r.as_str()]);
        }
        let out = grovemap_ok(&args);
        let densities = rows(&out, "x,y,density_per_m2");
        assert_eq!(densities.len(), 1 + queries.len(), "{out}");
        // Every stored point's kernel is cut where it falls below `accuracy` of its peak, so
        // the density is low by at most `accuracy * peak`, plus the quantisation's `moved`;
        // the printout has 10 significant digits (relative 5e-10).
        let bound = |exact: f64| (accuracy + moved) * peak + 1e-9 * exact;
        let mut nonzero_tails = 0;
        for (row, &(qx, qy)) in densities
            .iter()
            .zip(std::iter::once(&(2.0, 1.5)).chain(&queries))
        {
            assert_eq!((row[0], row[1]), (qx, qy), "{out}");
            let exact = exact_density(&pts, qx, qy);
            assert!(
                (row[2] - exact).abs() <= bound(exact),
                "accuracy {accuracy}: density at ({qx}, {qy}) {} against exact {exact}",
                row[2]
            );
            if exact < 1e-3 * peak && row[2] > 0.0 {
                nonzero_tails += 1;
            }
        }
        // The grid reaches the tails: at 1e-12 they are resolved, not cut to zero.
        if accuracy < 1e-9 {
            assert!(nonzero_tails > 5, "{nonzero_tails} tail queries resolved");
        }
        let probabilities = rows(&out, "x0,y0,x1,y1,probability");
        assert_eq!(probabilities.len(), rects.len(), "{out}");
        for (row, r) in probabilities.iter().zip(&rects) {
            let exact = exact_probability(&pts, *r);
            assert!(
                (row[4] - exact).abs() <= moved_mass + 1e-9,
                "rectangle {r:?}: {} against exact {exact}",
                row[4]
            );
        }
    }
}
