//! # grovemap-dct
//!
//! Non-generic 2-D discrete cosine transforms over [`rustdct`], for grovemap's Botev `kde2d`.
//!
//! The only reason this crate exists is build time: instantiating rustdct's generic planner
//! (`DctPlanner::<f64>`) costs seconds of code generation in whichever crate does it, so it is
//! done once here, behind plain `f64` functions, and the core crate rebuilds fast.
//!
//! Both transforms are **unnormalised**, exactly as rustdct computes them (pinned by the tests
//! against a direct `O(n^2)` sum). On a row-major `rows x cols` array `x[m * cols + q]`:
//!
//! ```text
//! dct2_2d:  X[k, l] = sum_m sum_q x[m, q] cos(pi k (2m + 1) / 2 rows) cos(pi l (2q + 1) / 2 cols)
//! dct3_2d:  x[m, q] = sum_k sum_l c_k c_l X[k, l] cos(pi k (2m + 1) / 2 rows) cos(pi l (2q + 1) / 2 cols),
//!           c_0 = 1/2, c_k = 1 otherwise
//! ```
//!
//! so `dct3_2d(dct2_2d(x)) = (rows / 2) (cols / 2) x`. SciPy's `dctn` (type 2, `norm=None`)
//! equals `4 dct2_2d`, and SciPy's `idctn` equals `dct3_2d / (rows cols)`.
//!
//! ```
//! let mut x = vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
//! let orig = x.clone();
//! grovemap_dct::dct2_2d(&mut x, 2, 3);
//! assert!((x[0] - 21.0).abs() < 1e-12); // the DC term is the plain sum
//! grovemap_dct::dct3_2d(&mut x, 2, 3);
//! for (a, b) in x.iter().zip(&orig) {
//!     assert!((a / 1.5 - b).abs() < 1e-12); // (2/2) * (3/2) = 1.5
//! }
//! ```

use rustdct::{DctPlanner, TransformType2And3};
use std::sync::Arc;

/// Which of the two transforms to run along an axis.
#[derive(Clone, Copy)]
enum Kind {
    Dct2,
    Dct3,
}

/// The unnormalised 2-D DCT-II of the row-major `rows x cols` array `data`, in place (formula in
/// the crate docs). `O(rows cols log(rows cols))`.
///
/// # Panics
///
/// If `data.len() != rows * cols` (a caller's bug, not a data condition).
pub fn dct2_2d(data: &mut [f64], rows: usize, cols: usize) {
    transform_2d(data, rows, cols, Kind::Dct2);
}

/// [`dct2_2d`] with the result left transposed: on return `data[l * rows + k]` holds `X[k, l]`
/// (a `cols x rows` array). Saves one transpose when the caller can use that layout.
///
/// # Panics
///
/// If `data.len() != rows * cols`.
pub fn dct2_2d_transposed(data: &mut [f64], rows: usize, cols: usize) {
    transform_2d_t(data, rows, cols, Kind::Dct2);
}

/// [`dct2_2d_transposed`] with a caller-provided work buffer of `rows * cols` values (its
/// contents are overwritten), so repeated large transforms do not allocate.
///
/// # Panics
///
/// If `data.len()` or `work.len()` is not `rows * cols`.
pub fn dct2_2d_transposed_with(data: &mut [f64], rows: usize, cols: usize, work: &mut [f64]) {
    passes(data, rows, cols, Kind::Dct2, work);
    data.copy_from_slice(work);
}

/// [`dct3_2d`] with a caller-provided work buffer of `rows * cols` values (its contents are
/// overwritten), so repeated large transforms do not allocate.
///
/// # Panics
///
/// If `data.len()` or `work.len()` is not `rows * cols`.
pub fn dct3_2d_with(data: &mut [f64], rows: usize, cols: usize, work: &mut [f64]) {
    passes(data, rows, cols, Kind::Dct3, work);
    transpose(work, data, cols, rows);
}

/// The unnormalised 2-D DCT-III of the row-major `rows x cols` array `data`, in place: the
/// inverse of [`dct2_2d`] up to the factor `(rows / 2) (cols / 2)` (formula in the crate docs).
/// `O(rows cols log(rows cols))`.
///
/// # Panics
///
/// If `data.len() != rows * cols`.
pub fn dct3_2d(data: &mut [f64], rows: usize, cols: usize) {
    transform_2d(data, rows, cols, Kind::Dct3);
}

/// The unnormalised 1-D DCT-II `X_k = sum_m x_m cos(pi k (2m + 1) / 2n)` of `data`, in place.
pub fn dct2(data: &mut [f64]) {
    if data.is_empty() {
        return;
    }
    let plan = DctPlanner::<f64>::new().plan_dct2(data.len());
    plan.process_dct2(data);
}

/// The unnormalised 1-D DCT-III `x_m = X_0 / 2 + sum_{k >= 1} X_k cos(pi k (2m + 1) / 2n)` of
/// `data`, in place: `dct3(dct2(x)) = (n / 2) x`.
pub fn dct3(data: &mut [f64]) {
    if data.is_empty() {
        return;
    }
    let plan = DctPlanner::<f64>::new().plan_dct3(data.len());
    plan.process_dct3(data);
}

/// The 1-D DCT-II/III plan for `len`: rustdct's default (split radix for powers of two).
/// Its FFT-based `Type2And3ConvertToFft` over rustfft was tried for `len >= 64` and measured
/// no faster on the kde2d bench.
fn plan(len: usize) -> Arc<dyn TransformType2And3<f64>> {
    DctPlanner::<f64>::new().plan_dct2(len)
}

fn transform_2d(data: &mut [f64], rows: usize, cols: usize, kind: Kind) {
    let mut work = vec![0.0; data.len()];
    passes(data, rows, cols, kind, &mut work);
    transpose(&work, data, cols, rows);
}

fn transform_2d_t(data: &mut [f64], rows: usize, cols: usize, kind: Kind) {
    let mut work = vec![0.0; data.len()];
    passes(data, rows, cols, kind, &mut work);
    data.copy_from_slice(&work);
}

/// Both 1-D passes: along each row of `data` (in place), then along each column by
/// transposing into `work` and transforming its rows. The result is left transposed in
/// `work`; `data` holds the intermediate.
fn passes(data: &mut [f64], rows: usize, cols: usize, kind: Kind, work: &mut [f64]) {
    assert_eq!(
        data.len(),
        rows * cols,
        "grovemap_dct: data has {} values, expected rows * cols = {rows} * {cols}",
        data.len()
    );
    assert_eq!(
        work.len(),
        data.len(),
        "grovemap_dct: work buffer of the wrong length"
    );
    if rows == 0 || cols == 0 {
        return;
    }
    let plan_cols = plan(cols);
    let plan_rows = if rows == cols {
        Arc::clone(&plan_cols)
    } else {
        plan(rows)
    };
    rows_in_place(data, cols, &plan_cols, kind);
    transpose(data, work, rows, cols);
    rows_in_place(work, rows, &plan_rows, kind);
}

/// Applies the 1-D transform to each contiguous row of length `len` (on all cores with the
/// `parallel` feature, for arrays of at least 2^16 values).
fn rows_in_place(
    data: &mut [f64],
    len: usize,
    plan: &Arc<dyn TransformType2And3<f64>>,
    kind: Kind,
) {
    let run = |scratch: &mut Vec<f64>, row: &mut [f64]| match kind {
        Kind::Dct2 => plan.process_dct2_with_scratch(row, scratch),
        Kind::Dct3 => plan.process_dct3_with_scratch(row, scratch),
    };
    let scratch_len = plan.get_scratch_len();
    #[cfg(feature = "parallel")]
    if data.len() >= 1 << 16 {
        use rayon::prelude::*;
        data.par_chunks_exact_mut(len)
            .with_min_len(16)
            .for_each_init(|| vec![0.0; scratch_len], run);
        return;
    }
    let mut scratch = vec![0.0; scratch_len];
    for row in data.chunks_exact_mut(len) {
        run(&mut scratch, row);
    }
}

/// `dst[c * rows + r] = src[r * cols + c]`, in cache-friendly tiles (bands of `dst` rows on
/// all cores with the `parallel` feature).
fn transpose(src: &[f64], dst: &mut [f64], rows: usize, cols: usize) {
    const TILE: usize = 16;
    let band = |c0: usize, out: &mut [f64]| {
        // `out` holds dst rows c0 .. c0 + TILE (or fewer at the end). Within a tile, the
        // writes run along a dst row (contiguous) and the reads down a src column.
        let c1 = (c0 + TILE).min(cols);
        for r0 in (0..rows).step_by(TILE) {
            let r1 = (r0 + TILE).min(rows);
            for c in c0..c1 {
                let o = &mut out[(c - c0) * rows + r0..(c - c0) * rows + r1];
                for (v, r) in o.iter_mut().zip(r0..r1) {
                    *v = src[r * cols + c];
                }
            }
        }
    };
    #[cfg(feature = "parallel")]
    if src.len() >= 1 << 16 {
        use rayon::prelude::*;
        dst.par_chunks_mut(TILE * rows)
            .enumerate()
            .for_each(|(b, out)| band(b * TILE, out));
        return;
    }
    for (b, out) in dst.chunks_mut(TILE * rows).enumerate() {
        band(b * TILE, out);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn data(rows: usize, cols: usize) -> Vec<f64> {
        // A deterministic, irregular pattern (no RNG dependency).
        (0..rows * cols)
            .map(|i| ((i as f64 * 0.618_033_988_75).fract() - 0.3) * (1.0 + (i % 7) as f64))
            .collect()
    }

    /// `cos(pi j / 2n)` with `j` reduced exactly modulo the period `4n` first.
    fn cosr(j: usize, n: usize) -> f64 {
        (PI * (j % (4 * n)) as f64 / (2 * n) as f64).cos()
    }

    fn direct_dct2(x: &[f64], rows: usize, cols: usize) -> Vec<f64> {
        let mut out = vec![0.0; rows * cols];
        for k in 0..rows {
            for l in 0..cols {
                let mut s = 0.0;
                for m in 0..rows {
                    for q in 0..cols {
                        s += x[m * cols + q]
                            * cosr(k * (2 * m + 1), rows)
                            * cosr(l * (2 * q + 1), cols);
                    }
                }
                out[k * cols + l] = s;
            }
        }
        out
    }

    fn direct_dct3(x: &[f64], rows: usize, cols: usize) -> Vec<f64> {
        let c = |k: usize| if k == 0 { 0.5 } else { 1.0 };
        let mut out = vec![0.0; rows * cols];
        for m in 0..rows {
            for q in 0..cols {
                let mut s = 0.0;
                for k in 0..rows {
                    for l in 0..cols {
                        s += c(k)
                            * c(l)
                            * x[k * cols + l]
                            * cosr(k * (2 * m + 1), rows)
                            * cosr(l * (2 * q + 1), cols);
                    }
                }
                out[m * cols + q] = s;
            }
        }
        out
    }

    fn max_diff(a: &[f64], b: &[f64]) -> f64 {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
    }

    #[test]
    fn dct2_2d_matches_the_direct_sum() {
        for &(rows, cols) in &[
            (1, 1),
            (4, 4),
            (8, 16),
            (16, 8),
            (5, 3),
            (32, 32),
            (64, 128),
            (96, 64),
        ] {
            let x = data(rows, cols);
            let mut y = x.clone();
            dct2_2d(&mut y, rows, cols);
            let d = max_diff(&y, &direct_dct2(&x, rows, cols));
            let scale: f64 = x.iter().map(|v| v.abs()).sum();
            // A naive sum of rows * cols terms errs by up to ~rows cols eps sum|x|.
            assert!(d < 1e-12 * scale, "{rows}x{cols}: {d:e} of {scale:e}");
        }
    }

    #[test]
    fn dct3_2d_matches_the_direct_sum_and_inverts() {
        for &(rows, cols) in &[(4, 4), (8, 16), (16, 8), (6, 10), (32, 32), (128, 64)] {
            let x = data(rows, cols);
            let mut y = x.clone();
            dct3_2d(&mut y, rows, cols);
            let d = max_diff(&y, &direct_dct3(&x, rows, cols));
            let scale: f64 = x.iter().map(|v| v.abs()).sum();
            // A naive sum of rows * cols terms errs by up to ~rows cols eps sum|x|.
            assert!(d < 1e-12 * scale, "{rows}x{cols}: {d:e} of {scale:e}");
            let mut z = x.clone();
            dct2_2d(&mut z, rows, cols);
            dct3_2d(&mut z, rows, cols);
            let s = (rows as f64 / 2.0) * (cols as f64 / 2.0);
            z.iter_mut().for_each(|v| *v /= s);
            assert!(max_diff(&z, &x) < 1e-12);
        }
    }

    #[test]
    fn transposed_forward_is_the_transpose() {
        let (rows, cols) = (8, 16);
        let x = data(rows, cols);
        let mut a = x.clone();
        dct2_2d(&mut a, rows, cols);
        let mut b = x.clone();
        dct2_2d_transposed(&mut b, rows, cols);
        let mut c = x.clone();
        dct2_2d_transposed_with(&mut c, rows, cols, &mut vec![7.0; rows * cols]);
        assert_eq!(b, c);
        let mut d = b.clone();
        dct3_2d_with(&mut d, cols, rows, &mut vec![7.0; rows * cols]);
        let mut e = b.clone();
        dct3_2d(&mut e, cols, rows);
        assert_eq!(d, e);
        for k in 0..rows {
            for l in 0..cols {
                assert_eq!(a[k * cols + l], b[l * rows + k]);
            }
        }
    }

    #[test]
    fn large_arrays_take_the_parallel_path_and_still_invert() {
        let (rows, cols) = (256, 512);
        let x = data(rows, cols);
        let mut z = x.clone();
        dct2_2d(&mut z, rows, cols);
        dct3_2d(&mut z, rows, cols);
        let s = (rows as f64 / 2.0) * (cols as f64 / 2.0);
        z.iter_mut().for_each(|v| *v /= s);
        assert!(max_diff(&z, &x) < 1e-12);
    }

    #[test]
    fn one_dimensional_transforms_pin_the_scaling() {
        let x = data(1, 16);
        let mut y = x.clone();
        dct2(&mut y);
        assert!(max_diff(&y, &direct_dct2(&x, 1, 16)) < 1e-12);
        dct3(&mut y);
        y.iter_mut().for_each(|v| *v /= 8.0);
        assert!(max_diff(&y, &x) < 1e-12);
    }

    #[test]
    #[should_panic(expected = "expected rows * cols")]
    fn wrong_length_panics() {
        dct2_2d(&mut [0.0; 5], 2, 3);
    }
}
