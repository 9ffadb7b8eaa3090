//! Four rows against a panel of up to twelve columns: the micro-kernel of the matrix products
//! that project kde2d's squared spectrum onto a Chebyshev series in time (`grovemap`'s
//! `kde::psi_expansion`), dispatched at run time like [`crate::weighted_square_dots`].
//!
//! A general matrix product (`matrixmultiply`, through `nalgebra`) measured 12 G multiply-adds
//! per second on these shapes (1024 x 1024 times 1024 x 50, in chunks of 128), this kernel 16
//! (the 2-core development VM, AVX2 + FMA): its twelve accumulators (four rows by three
//! vectors of four) stay in registers, and the panel is read in the order it is stored.

use pulp::{Simd, WithSimd};

use crate::dots::arch;

/// Columns of a panel row: three vectors of four.
pub const PANEL_WIDTH: usize = 12;

/// `out[i][c] = sum_k rows[i][k] panel[k PANEL_WIDTH + c]` for the four rows `i` and the first
/// `4 vectors` columns `c` (`vectors` in `1..=3`; the other columns of `out` are zero). The
/// rows are of equal length `len` and `panel` holds at least `len` rows of [`PANEL_WIDTH`]
/// values. `O(len vectors)`. Each sum is accumulated in `k` order with fused multiply-adds
/// where the CPU has them.
///
/// ```
/// use grovemap_dct::{PANEL_WIDTH, four_rows_by_panel};
/// let rows = [[1.0, 2.0], [0.0, 1.0], [3.0, 0.0], [1.0, 1.0]];
/// let mut panel = vec![0.0; 2 * PANEL_WIDTH];
/// panel[0] = 10.0; // k = 0, column 0
/// panel[PANEL_WIDTH] = 100.0; // k = 1, column 0
/// panel[PANEL_WIDTH + 5] = 1.0; // k = 1, column 5
/// let out = four_rows_by_panel([&rows[0], &rows[1], &rows[2], &rows[3]], &panel, 2);
/// assert_eq!(out[0][0], 210.0);
/// assert_eq!(out[2][0], 30.0);
/// assert_eq!(out[1][5], 1.0);
/// assert_eq!(out[3][5], 1.0);
/// ```
///
/// # Panics
///
/// If the rows differ in length, the panel is too short or `vectors` is not in `1..=3`.
pub fn four_rows_by_panel(
    rows: [&[f64]; 4],
    panel: &[f64],
    vectors: usize,
) -> [[f64; PANEL_WIDTH]; 4] {
    let len = rows[0].len();
    assert!(
        rows.iter().all(|r| r.len() == len),
        "grovemap_dct: panel rows of unequal length"
    );
    assert!(
        panel.len() >= len * PANEL_WIDTH,
        "grovemap_dct: panel shorter than the rows"
    );
    let panel = &panel[..len * PANEL_WIDTH];
    match vectors {
        1 => arch().dispatch(Panel::<1> { rows, panel }),
        2 => arch().dispatch(Panel::<2> { rows, panel }),
        3 => arch().dispatch(Panel::<3> { rows, panel }),
        _ => panic!("grovemap_dct: {vectors} vectors of a panel, expected 1 to 3"),
    }
}

struct Panel<'a, const V: usize> {
    rows: [&'a [f64]; 4],
    panel: &'a [f64],
}

impl<const V: usize> WithSimd for Panel<'_, V> {
    type Output = [[f64; PANEL_WIDTH]; 4];

    #[inline(always)]
    fn with_simd<S: Simd>(self, simd: S) -> [[f64; PANEL_WIDTH]; 4] {
        let lanes = size_of::<S::f64s>() / size_of::<f64>();
        let mut out = [[0.0; PANEL_WIDTH]; 4];
        if lanes != 4 {
            // Not a four-lane instruction set: the plain sums, in the same order.
            for (o, row) in out.iter_mut().zip(self.rows) {
                for (x, p) in row.iter().zip(self.panel.chunks_exact(PANEL_WIDTH)) {
                    for (oc, pc) in o[..4 * V].iter_mut().zip(p) {
                        *oc = x.mul_add(*pc, *oc);
                    }
                }
            }
            return out;
        }
        let (pv, _) = S::as_simd_f64s(self.panel);
        let len = self.rows[0].len();
        let pv = &pv[..3 * len];
        let [r0, r1, r2, r3] = self.rows;
        let (r1, r2, r3) = (&r1[..len], &r2[..len], &r3[..len]);
        let zero = simd.splat_f64s(0.0);
        let mut acc = [[zero; V]; 4];
        for k in 0..len {
            let g: [S::f64s; V] = std::array::from_fn(|v| pv[3 * k + v]);
            for (a, x) in acc.iter_mut().zip([r0[k], r1[k], r2[k], r3[k]]) {
                let xv = simd.splat_f64s(x);
                for v in 0..V {
                    a[v] = simd.mul_add_e_f64s(xv, g[v], a[v]);
                }
            }
        }
        for (o, a) in out.iter_mut().zip(acc) {
            for (v, vec) in a.into_iter().enumerate() {
                let vals: [f64; 4] = bytemuck::cast(vec);
                o[4 * v..4 * v + 4].copy_from_slice(&vals);
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_plain_sums_for_every_width() {
        for len in [0, 1, 5, 64, 129] {
            let rows: Vec<Vec<f64>> = (0..4)
                .map(|i| {
                    (0..len)
                        .map(|k| ((k * 7 + i * 3) % 11) as f64 - 4.5)
                        .collect()
                })
                .collect();
            let panel: Vec<f64> = (0..len * PANEL_WIDTH)
                .map(|j| ((j * 13) % 17) as f64 * 0.25 - 1.0)
                .collect();
            for vectors in 1..=3 {
                let out =
                    four_rows_by_panel([&rows[0], &rows[1], &rows[2], &rows[3]], &panel, vectors);
                for i in 0..4 {
                    for c in 0..PANEL_WIDTH {
                        let want: f64 = if c < 4 * vectors {
                            (0..len)
                                .map(|k| rows[i][k] * panel[k * PANEL_WIDTH + c])
                                .sum()
                        } else {
                            0.0
                        };
                        // Small integers and quarters: every partial sum is exact.
                        assert_eq!(out[i][c], want, "len {len} vectors {vectors} ({i}, {c})");
                    }
                }
            }
        }
    }
}
