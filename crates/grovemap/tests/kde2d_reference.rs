//! Cross-test of `kde2d` against the committed vectors of `kde-diffusion` 1.0.5
//! (`tools/reference/kde2d_vectors.py`): bandwidths within 1e-12 relative, densities within
//! 1e-12 of the reference's maximum (the `TOL` derived below).

// Helpers of a test binary: a panic is a test failure with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};

use grovemap::kde::kde2d;
use grovemap::{Point2, Rect};

struct Case {
    name: String,
    n: usize,
    limits: Rect,
    bandwidth: (f64, f64),
    max: (f64, usize, usize),
    min: f64,
    points: Vec<Point2>,
    cells: Vec<(usize, usize, f64)>,
}

fn num<T: std::str::FromStr>(tok: Option<&str>, file: &Path) -> T
where
    T::Err: std::fmt::Debug,
{
    tok.unwrap_or_else(|| panic!("{}: truncated", file.display()))
        .parse()
        .unwrap_or_else(|e| panic!("{}: bad number: {e:?}", file.display()))
}

fn parse(file: &Path) -> Case {
    let text = std::fs::read_to_string(file).unwrap();
    let mut lines = text
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty());
    let mut case = Case {
        name: String::new(),
        n: 0,
        limits: Rect::new(Point2::origin(), Point2::origin()).unwrap(),
        bandwidth: (0.0, 0.0),
        max: (0.0, 0, 0),
        min: 0.0,
        points: Vec::new(),
        cells: Vec::new(),
    };
    while let Some(line) = lines.next() {
        let mut t = line.split_whitespace();
        match t.next() {
            Some("name") => case.name = t.next().unwrap().to_string(),
            Some("n") => case.n = num(t.next(), file),
            Some("limits") => {
                let v: Vec<f64> = (0..4).map(|_| num(t.next(), file)).collect();
                case.limits = Rect::new(Point2::new(v[0], v[2]), Point2::new(v[1], v[3])).unwrap();
            }
            Some("bandwidth") => case.bandwidth = (num(t.next(), file), num(t.next(), file)),
            Some("density_max") => {
                case.max = (
                    num(t.next(), file),
                    num(t.next(), file),
                    num(t.next(), file),
                )
            }
            Some("density_min") => case.min = num(t.next(), file),
            Some("points") => {
                let m: usize = num(t.next(), file);
                for _ in 0..m {
                    let mut p = lines.next().unwrap().split_whitespace();
                    case.points
                        .push(Point2::new(num(p.next(), file), num(p.next(), file)));
                }
            }
            Some("cells") => {
                let m: usize = num(t.next(), file);
                for _ in 0..m {
                    let mut c = lines.next().unwrap().split_whitespace();
                    case.cells.push((
                        num(c.next(), file),
                        num(c.next(), file),
                        num(c.next(), file),
                    ));
                }
            }
            other => panic!("{}: unexpected line start {other:?}", file.display()),
        }
    }
    case
}

fn cases() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/kde2d");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "txt"))
        .collect();
    files.sort();
    assert!(
        files.len() >= 9,
        "expected the committed vectors in {}",
        dir.display()
    );
    files
}

#[test]
fn kde2d_matches_kde_diffusion() {
    for file in cases() {
        let case = parse(&file);
        let r = kde2d(&case.points, case.n, case.limits).unwrap();
        let (hx, hy) = (r.bandwidth().hx(), r.bandwidth().hy());
        let rel_x = (hx - case.bandwidth.0).abs() / case.bandwidth.0;
        let rel_y = (hy - case.bandwidth.1).abs() / case.bandwidth.1;
        let (max, mi, mj) = case.max;
        let mut worst = 0.0f64;
        for &(i, j, v) in &case.cells {
            worst = worst.max((r.get(i, j).unwrap() - v).abs());
        }
        let peak_err = (r.get(mi, mj).unwrap() - max).abs();
        let max_err = (r.max_density() - max).abs();
        let min_err = (r.density().iter().copied().fold(f64::INFINITY, f64::min) - case.min).abs();
        println!(
            "{:24} n={:4} h rel err ({rel_x:.2e}, {rel_y:.2e})  max |df|/max {:.2e} over {} cells  \
             peak {:.2e}  min {:.2e}",
            case.name,
            case.n,
            worst / max,
            case.cells.len(),
            peak_err / max,
            min_err / max,
        );
        // Rounding only: the bandwidth is the same root from the same Brent iterates as the
        // reference's, and the DCTs sum in another order, whose relative error grows like
        // u log2(N) (N <= 1024^2 cells: 20 u = 4.4e-15). TOL is 200 times that.
        const TOL: f64 = 1e-12;
        assert!(
            rel_x < TOL && rel_y < TOL,
            "{}: bandwidth ({hx}, {hy}) vs {:?}",
            case.name,
            case.bandwidth
        );
        assert!(
            worst < TOL * max,
            "{}: density error {worst:e} (max {max})",
            case.name
        );
        assert!(
            max_err < TOL * max && peak_err < TOL * max,
            "{}: peak",
            case.name
        );
        assert!(min_err < TOL * max, "{}: minimum", case.name);
        assert_eq!(r.points_total(), case.points.len());
    }
}
