//! Several weighted sums of squares of one row, the inner kernel of kde2d's plug-in chain: each
//! row of the spectrum is loaded once for up to [`MAX_DOTS`] weight vectors, and squared as it
//! is loaded (no second `n x n` array of squares is ever written).
//!
//! The kernel is compiled for several instruction sets and picked at run time by
//! [`pulp::Arch`] (AVX2 + FMA where the CPU has them, SSE2 otherwise): the safe runtime
//! dispatch the workspace's `forbid(unsafe_code)` allows. The lane count and fused
//! multiply-adds depend on the path, so the last bits of a sum may differ between CPUs (not
//! between runs on one machine); every sum is of `len` products accumulated in a fixed order
//! per path.

use pulp::{Arch, Simd, WithSimd};
use std::sync::OnceLock;

/// The most weight vectors [`weighted_square_dots`] takes at once.
pub const MAX_DOTS: usize = 6;

/// `out[r][m] = sum_k rows[r][k]^2 ws[m][k]` for both rows `r` and every `m < ws.len()` (the
/// two rows of equal length, each `ws[m]` at least as long), loading each weight once for both
/// rows and each row value once for all the weights. `O(len ws.len())`.
///
/// Two rows at a time because the sum is bound by loads: per 2 values, `2 + M` loads instead of
/// `2 (1 + M)`. Each square is rounded once and then fused into its multiply-add, so the sums
/// equal those over a stored array of the rounded squares; each row is summed in the same
/// order whichever row it is paired with (pass a row of zeros as the partner of a lone row).
///
/// ```
/// let (r0, r1) = ([1.0, 2.0, 3.0, 4.0, 5.0], [1.0; 5]);
/// let (a, b) = ([1.0; 5], [0.0, 1.0, 0.0, 1.0, 0.0]);
/// let mut out = [[0.0; grovemap_dct::MAX_DOTS]; 2];
/// grovemap_dct::weighted_square_dots([&r0, &r1], &[&a, &b], &mut out);
/// assert_eq!(out[0][..2], [55.0, 20.0]);
/// assert_eq!(out[1][..2], [5.0, 2.0]);
/// ```
///
/// # Panics
///
/// If `ws.len() > MAX_DOTS`, the rows differ in length or a weight vector is shorter.
pub fn weighted_square_dots(rows: [&[f64]; 2], ws: &[&[f64]], out: &mut [[f64; MAX_DOTS]; 2]) {
    assert!(
        ws.len() <= MAX_DOTS,
        "grovemap_dct: at most {MAX_DOTS} weight vectors"
    );
    let len = rows[0].len();
    assert_eq!(len, rows[1].len(), "grovemap_dct: rows of unequal length");
    assert!(
        ws.iter().all(|w| w.len() >= len),
        "grovemap_dct: a weight vector is shorter than the row"
    );
    fn run<const M: usize>(rows: [&[f64]; 2], ws: &[&[f64]], out: &mut [[f64; MAX_DOTS]; 2]) {
        let ws: [&[f64]; M] = std::array::from_fn(|m| &ws[m][..rows[0].len()]);
        let sums = arch().dispatch(Dots { rows, ws });
        for (o, s) in out.iter_mut().zip(sums) {
            o[..M].copy_from_slice(&s);
        }
    }
    match ws.len() {
        0 => {}
        1 => run::<1>(rows, ws, out),
        2 => run::<2>(rows, ws, out),
        3 => run::<3>(rows, ws, out),
        4 => run::<4>(rows, ws, out),
        5 => run::<5>(rows, ws, out),
        _ => run::<6>(rows, ws, out),
    }
}

/// The CPU's instruction sets, detected once.
pub(crate) fn arch() -> Arch {
    static ARCH: OnceLock<Arch> = OnceLock::new();
    *ARCH.get_or_init(Arch::new)
}

struct Dots<'a, const M: usize> {
    rows: [&'a [f64]; 2],
    ws: [&'a [f64]; M],
}

impl<const M: usize> WithSimd for Dots<'_, M> {
    type Output = [[f64; M]; 2];

    #[inline(always)]
    fn with_simd<S: Simd>(self, simd: S) -> [[f64; M]; 2] {
        let (r0, t0) = S::as_simd_f64s(self.rows[0]);
        let (r1, t1) = S::as_simd_f64s(self.rows[1]);
        let wh: [(&[S::f64s], &[f64]); M] = std::array::from_fn(|m| S::as_simd_f64s(self.ws[m]));
        let zero = simd.splat_f64s(0.0);
        let mut acc0 = [zero; M];
        let mut acc1 = [zero; M];
        // Equal lengths, checked once, so the loop's indexing needs no bounds checks.
        let len = r0.len();
        let r1 = &r1[..len];
        let wv: [&[S::f64s]; M] = std::array::from_fn(|m| &wh[m].0[..len]);
        for v in 0..len {
            let (x0, x1) = (r0[v], r1[v]);
            let (x0, x1) = (simd.mul_f64s(x0, x0), simd.mul_f64s(x1, x1));
            for m in 0..M {
                let w = wv[m][v];
                acc0[m] = simd.mul_add_e_f64s(x0, w, acc0[m]);
                acc1[m] = simd.mul_add_e_f64s(x1, w, acc1[m]);
            }
        }
        let finish = |acc: [S::f64s; M], tail: &[f64]| -> [f64; M] {
            std::array::from_fn(|m| {
                let t: f64 = tail.iter().zip(wh[m].1).map(|(x, w)| (x * x) * w).sum();
                simd.reduce_sum_f64s(acc[m]) + t
            })
        };
        [finish(acc0, t0), finish(acc1, t1)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_a_plain_sum_for_every_count_and_length() {
        for len in [0, 1, 3, 7, 8, 9, 31, 64, 1000] {
            let row: Vec<f64> = (0..len).map(|i| ((i * 37) % 11) as f64 - 3.5).collect();
            let ws: Vec<Vec<f64>> = (0..MAX_DOTS)
                .map(|m| (0..len + 2).map(|i| 1.0 / (1 + i + m) as f64).collect())
                .collect();
            let other: Vec<f64> = row.iter().map(|x| 0.5 - x).collect();
            for count in 0..=MAX_DOTS {
                let refs: Vec<&[f64]> = ws[..count].iter().map(|w| &w[..]).collect();
                let mut out = [[f64::NAN; MAX_DOTS]; 2];
                weighted_square_dots([&row, &other], &refs, &mut out);
                let mut alone = [[f64::NAN; MAX_DOTS]; 2];
                let zeros = vec![0.0; len];
                weighted_square_dots([&other, &zeros], &refs, &mut alone);
                for m in 0..count {
                    for (r, x) in [&row, &other].into_iter().enumerate() {
                        let plain: f64 = x.iter().zip(&ws[m]).map(|(x, w)| (x * x) * w).sum();
                        let scale: f64 = x.iter().zip(&ws[m]).map(|(x, w)| (x * x * w).abs()).sum();
                        assert!(
                            (out[r][m] - plain).abs() <= 1e-14 * scale.max(1e-300),
                            "len {len} count {count} row {r} m {m}: {} vs {plain}",
                            out[r][m]
                        );
                    }
                    // A row's sum does not depend on its partner or its place in the pair.
                    assert_eq!(alone[0][m].to_bits(), out[1][m].to_bits());
                    assert_eq!(alone[1][m], 0.0);
                }
            }
        }
    }
}
