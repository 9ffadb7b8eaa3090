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

/// `out[m] = sum_k row[k]^2 ws[m][k]` for every `m < ws.len()` (each `ws[m]` at least as long
/// as `row`), loading `row` once for all of them. `O(len ws.len())`. Each square is rounded
/// once and then fused into its multiply-add, so the sums equal those over a stored array of
/// the rounded squares.
///
/// ```
/// let row = [1.0, 2.0, 3.0, 4.0, 5.0];
/// let (a, b) = ([1.0; 5], [0.0, 1.0, 0.0, 1.0, 0.0]);
/// let mut out = [0.0; 2];
/// grovemap_dct::weighted_square_dots(&row, &[&a, &b], &mut out);
/// assert_eq!(out, [55.0, 20.0]);
/// ```
///
/// # Panics
///
/// If `ws.len() > MAX_DOTS`, `out.len() < ws.len()` or a weight vector is shorter than `row`.
pub fn weighted_square_dots(row: &[f64], ws: &[&[f64]], out: &mut [f64]) {
    assert!(
        ws.len() <= MAX_DOTS,
        "grovemap_dct: at most {MAX_DOTS} weight vectors"
    );
    assert!(
        out.len() >= ws.len(),
        "grovemap_dct: output shorter than the weights"
    );
    let len = row.len();
    assert!(
        ws.iter().all(|w| w.len() >= len),
        "grovemap_dct: a weight vector is shorter than the row"
    );
    fn run<const M: usize>(row: &[f64], ws: &[&[f64]], out: &mut [f64]) {
        let ws: [&[f64]; M] = std::array::from_fn(|m| &ws[m][..row.len()]);
        let sums = arch().dispatch(Dots { row, ws });
        out[..M].copy_from_slice(&sums);
    }
    match ws.len() {
        0 => {}
        1 => run::<1>(row, ws, out),
        2 => run::<2>(row, ws, out),
        3 => run::<3>(row, ws, out),
        4 => run::<4>(row, ws, out),
        5 => run::<5>(row, ws, out),
        _ => run::<6>(row, ws, out),
    }
}

/// The CPU's instruction sets, detected once.
fn arch() -> Arch {
    static ARCH: OnceLock<Arch> = OnceLock::new();
    *ARCH.get_or_init(Arch::new)
}

struct Dots<'a, const M: usize> {
    row: &'a [f64],
    ws: [&'a [f64]; M],
}

impl<const M: usize> WithSimd for Dots<'_, M> {
    type Output = [f64; M];

    #[inline(always)]
    fn with_simd<S: Simd>(self, simd: S) -> [f64; M] {
        let (rh, rt) = S::as_simd_f64s(self.row);
        let wh: [(&[S::f64s], &[f64]); M] = std::array::from_fn(|m| S::as_simd_f64s(self.ws[m]));
        let zero = simd.splat_f64s(0.0);
        // Two accumulators per weight vector hide the latency of the multiply-add.
        let mut acc0 = [zero; M];
        let mut acc1 = [zero; M];
        let pairs = rh.len() / 2;
        for p in 0..pairs {
            let (x0, x1) = (rh[2 * p], rh[2 * p + 1]);
            let (x0, x1) = (simd.mul_f64s(x0, x0), simd.mul_f64s(x1, x1));
            for m in 0..M {
                let w = &wh[m].0[2 * p..2 * p + 2];
                acc0[m] = simd.mul_add_e_f64s(x0, w[0], acc0[m]);
                acc1[m] = simd.mul_add_e_f64s(x1, w[1], acc1[m]);
            }
        }
        if rh.len() % 2 == 1 {
            let x = rh[rh.len() - 1];
            let x = simd.mul_f64s(x, x);
            for m in 0..M {
                acc0[m] = simd.mul_add_e_f64s(x, wh[m].0[rh.len() - 1], acc0[m]);
            }
        }
        std::array::from_fn(|m| {
            let tail: f64 = rt.iter().zip(wh[m].1).map(|(x, w)| (x * x) * w).sum();
            simd.reduce_sum_f64s(simd.add_f64s(acc0[m], acc1[m])) + tail
        })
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
            for count in 0..=MAX_DOTS {
                let refs: Vec<&[f64]> = ws[..count].iter().map(|w| &w[..]).collect();
                let mut out = [f64::NAN; MAX_DOTS];
                weighted_square_dots(&row, &refs, &mut out);
                for m in 0..count {
                    let plain: f64 = row.iter().zip(&ws[m]).map(|(x, w)| (x * x) * w).sum();
                    let scale: f64 = row.iter().zip(&ws[m]).map(|(x, w)| (x * x * w).abs()).sum();
                    assert!(
                        (out[m] - plain).abs() <= 1e-14 * scale.max(1e-300),
                        "len {len} count {count} m {m}: {} vs {plain}",
                        out[m]
                    );
                }
            }
        }
    }
}
