//! The regular grid fitted to noisy tree positions with missing trees and clutter
//! ([`grovemap::fit_grid`]): heading, spacings and origin within tolerances derived from the
//! noise; random points give no grid.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a panic is a test failure report

use grovemap::{GridFitConfig, NoGrid, Point2, Real, fit_grid};
use rand::{RngExt as _, SeedableRng as _};
use rand_distr::{Distribution as _, Normal};

const ROWS: i64 = 9;
const TREES: i64 = 14;
const ROW_M: Real = 6.0;
const TREE_M: Real = 4.0;
const HEADING: Real = 0.35;
const SD_M: Real = 0.1;

/// The true place `(tree, row)` of the test grid, whose place (0, 0) is at `(3.3, -2.1)`.
fn place(tree: Real, row: Real) -> Point2 {
    let (s, c) = HEADING.sin_cos();
    let (a, b) = (tree * TREE_M, row * ROW_M);
    Point2::new(3.3 + c * a - s * b, -2.1 + s * a + c * b)
}

struct Sample {
    points: Vec<(Point2, Real)>,
    /// Indices of the present trees.
    trees: Vec<(i64, i64)>,
    clutter: usize,
}

/// A 9 x 14 grid with 15 % of the trees missing, Gaussian noise `SD_M` per axis, and clutter
/// making up 30 % of the points, uniform over the grid's extent plus one spacing.
fn sample(seed: u64) -> Sample {
    let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(seed);
    let noise = Normal::new(0.0, SD_M).unwrap();
    let mut points = Vec::new();
    let mut trees = Vec::new();
    for row in 0..ROWS {
        for tree in 0..TREES {
            if rng.random::<Real>() < 0.15 {
                continue;
            }
            let p = place(tree as Real, row as Real);
            points.push((
                Point2::new(p.x + noise.sample(&mut rng), p.y + noise.sample(&mut rng)),
                0.0,
            ));
            trees.push((tree, row));
        }
    }
    let clutter = (0.3 / 0.7 * trees.len() as Real).round() as usize;
    for _ in 0..clutter {
        let a = rng.random_range(-1.0..TREES as Real);
        let b = rng.random_range(-1.0..ROWS as Real);
        points.push((place(a, b), 0.0));
    }
    Sample {
        points,
        trees,
        clutter,
    }
}

/// Standard errors of the least-squares lattice fit with `n` trees at indices `(i, j)` and
/// noise `sigma` per axis, inflated for the clutter points that fall inside the inlier disks
/// (radius `tau`: per-axis variance `tau^2 / 4`, uniform in the disk; at most three times the
/// expected number `clutter * pi tau^2 / (s_r s_t)`): heading (radians), tree and row
/// spacing (metres), and the origin's position error at the place `(i0, j0)` (metres).
fn standard_errors(trees: &[(i64, i64)], clutter: usize, tau: Real, i0: i64, j0: i64) -> [Real; 4] {
    let n = trees.len() as Real;
    let m = 3.0 * clutter as Real * std::f64::consts::PI * tau * tau / (ROW_M * TREE_M);
    let sigma = (SD_M * SD_M + m * tau * tau / 4.0 / n).sqrt();
    let im = trees.iter().map(|t| t.0 as Real).sum::<Real>() / n;
    let jm = trees.iter().map(|t| t.1 as Real).sum::<Real>() / n;
    let sii: Real = trees.iter().map(|t| (t.0 as Real - im).powi(2)).sum();
    let sjj: Real = trees.iter().map(|t| (t.1 as Real - jm).powi(2)).sum();
    let sqq = sii * TREE_M * TREE_M + sjj * ROW_M * ROW_M;
    let se_h = sigma / sqq.sqrt();
    let se_t = sigma / sii.sqrt();
    let se_r = sigma / sjj.sqrt();
    let lever = ((i0 as Real - im) * TREE_M).hypot((j0 as Real - jm) * ROW_M);
    let se_o = sigma / n.sqrt()
        + lever * se_h
        + (i0 as Real - im).abs() * se_t
        + (j0 as Real - jm).abs() * se_r;
    [se_h, se_t, se_r, se_o]
}

fn check(seed: u64, spacing: Option<(Real, Real)>) {
    let s = sample(seed);
    let mut config = GridFitConfig::new(SD_M);
    config.spacing_m = spacing;
    let g = fit_grid(&s.points, &config).unwrap_or_else(|e| panic!("seed {seed}: {e}"));
    let tau = g.inlier_threshold_m(0.0);
    // The true place nearest the fitted origin, in true indices.
    let (sn, cs) = HEADING.sin_cos();
    let d = g.origin - place(0.0, 0.0);
    let i0 = ((cs * d.x + sn * d.y) / TREE_M).round() as i64;
    let j0 = ((-sn * d.x + cs * d.y) / ROW_M).round() as i64;
    let [se_h, se_t, se_r, se_o] = standard_errors(&s.trees, s.clutter, tau, i0, j0);
    // 4 standard errors: a two-sided normal tail of 6e-5 per quantity.
    let k = 4.0;
    let dh = grovemap::wrap_angle(2.0 * (g.heading_rad - HEADING)) / 2.0;
    assert!(
        dh.abs() < k * se_h,
        "seed {seed}: heading off by {dh} (se {se_h})"
    );
    assert!(
        (g.tree_spacing_m - TREE_M).abs() < k * se_t,
        "seed {seed}: tree spacing {} (se {se_t})",
        g.tree_spacing_m
    );
    assert!(
        (g.row_spacing_m - ROW_M).abs() < k * se_r,
        "seed {seed}: row spacing {} (se {se_r})",
        g.row_spacing_m
    );
    let o_err = (g.origin - place(i0 as Real, j0 as Real)).norm();
    assert!(
        o_err < k * se_o,
        "seed {seed}: origin off by {o_err} (se {se_o})"
    );
    // The origin is the place nearest the world origin.
    assert!(g.origin.coords.norm() <= 0.5 * ROW_M.hypot(TREE_M) + k * se_o);
    // Nearly every tree is an inlier (each misses the 99 % threshold with probability 0.01)
    // and few clutter points are (a share pi tau^2 / (s_r s_t) = 1.2 % of them by chance).
    let n = s.trees.len();
    let tree_inliers = g.inlier[..n].iter().filter(|&&b| b).count();
    let clutter_inliers = g.inlier[n..].iter().filter(|&&b| b).count();
    // Binomial(n, 0.01): 5 standard deviations above the mean.
    let miss_bound = 0.01 * n as Real + 5.0 * (0.0099 * n as Real).sqrt();
    assert!(
        ((n - tree_inliers) as Real) < miss_bound,
        "seed {seed}: {tree_inliers} of {n} trees are inliers"
    );
    let p0 = std::f64::consts::PI * tau * tau / (ROW_M * TREE_M);
    let c = s.clutter as Real;
    let clutter_bound = c * p0 + 5.0 * (c * p0 * (1.0 - p0)).sqrt();
    assert!(
        (clutter_inliers as Real) < clutter_bound,
        "seed {seed}: {clutter_inliers} of {} clutter points are inliers",
        s.clutter
    );
    assert_eq!(g.inliers() + g.outliers(), s.points.len());
    assert!(g.inlier_rms_m < 3.0 * SD_M);
}

#[test]
fn a_rotated_offset_grid_with_missing_trees_and_clutter_is_recovered() {
    for seed in [1, 2, 3, 4, 5] {
        check(seed, None);
    }
}

#[test]
fn with_given_spacings_heading_and_origin_are_recovered() {
    for seed in [11, 12, 13] {
        check(seed, Some((ROW_M, TREE_M)));
    }
}

#[test]
fn random_points_give_no_grid() {
    for seed in [21, 22, 23, 24, 25] {
        let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(seed);
        // As many points as the grid test has, spread over the same area.
        let points: Vec<(Point2, Real)> = (0..150)
            .map(|_| {
                let p = place(
                    rng.random_range(-1.0..TREES as Real),
                    rng.random_range(-1.0..ROWS as Real),
                );
                (p, 0.0)
            })
            .collect();
        let r = fit_grid(&points, &GridFitConfig::new(SD_M));
        assert!(
            matches!(
                r,
                Err(NoGrid::TooFewInliers { .. } | NoGrid::TooFine { .. } | NoGrid::NoSpacing)
            ),
            "seed {seed}: {r:?}"
        );
        let mut c = GridFitConfig::new(SD_M);
        c.spacing_m = Some((ROW_M, TREE_M));
        assert!(fit_grid(&points, &c).is_err(), "seed {seed}, given spacing");
    }
}
