//! A read-only, query-ordered copy of a store's positions for many point queries: what
//! [`Kde::density_many`] answers long batches with.
//!
//! # Design
//!
//! The positions are copied once into a dense grid over their bounding box: rows of height
//! `r hy` (the window's half-height) and columns of width `r hx / 8`, sorted by row, then by
//! column, into two contiguous `f64` arrays (structure of arrays) with a prefix-sum index of
//! where each cell starts. A query at `q` visits each row its window ellipse meets; in row `j`
//! the ellipse's chord is `|x - qx| <= hx sqrt(r^2 - gy^2)` (`gy`: the Mahalanobis distance from
//! `qy` to the row's band), so the records to sum are the cells of the columns under the chord:
//! one contiguous run per row, found with two index reads (no hash look-up, no search).
//!
//! Each run goes to a [`RunSum`]. Where the CPU has AVX2 and FMA (x86-64-v3, detected once by
//! `pulp`) the sum takes four records per step, computes every record's `z`, evaluates
//! `exp(-z)` for all of them with a table-free polynomial and masks out, branch free, those
//! outside the ellipse; elsewhere the scalar path compacts the `z` inside the ellipse and then
//! evaluates them ([`super::Kde::density`]'s own loop). `z` is rounded identically on both paths
//! and in [`Kde::density`], so all three sum exactly the same records.
//!
//! # Measured (C = 10^4, h = 0.3 m, accuracy 1e-9, uniform queries over 60 m x 50 m)
//!
//! callgrind (`query_profile` example, 20,000 queries): 1562 instructions per query through the
//! snapshot (3186 before this layout and the vector kernel), 3150 through [`Kde::density`]
//! (3616 before its exponential pass went to AVX2); building the snapshot 1.13 M instructions.
//! Wall clock on the shared 2-core VM (`query` bench, 10 x 10^5 queries, 2026-12-15 21:47 UTC,
//! load average 2.2): 4.96 M queries/s median, 4.98 M fastest, through the snapshot (5.02 M
//! median in a run at load 3.4), against 2.92 M through [`Kde::density`]; building it 83 us.
//! What was tried and measured on the way: with the vector kernel over square cells of
//! `r h / 2` (the earlier layout), 1967 instructions per query; columns 4x narrower than the
//! rows, 1815; no scalar tail copy per run (the padded last load), 1533. Then wall clock (best
//! of 50 passes of the `query_profile` example, M queries/s), rows of `r hy / 2`: 4.39 with
//! columns 4x narrower, 4.41 with 8x; rows of `0.35 r hy` 3.9, `0.75 r hy` 4.8, `r hy` 4.93,
//! `1.5 r hy` 4.8, `2 r hy` 4.6 (instructions per query hardly change: fewer, taller rows,
//! fewer mispredicted loop exits); the polynomial by Estrin's scheme 5.15 against Horner's
//! 4.95 (shorter dependency chains); a last masked vector on every row instead of only on rows
//! whose length is not a multiple of four 5.12 (lost, not kept). A batch answered in the order of the
//! window-sized blocks its queries lie in (a counting sort): 2-4 % faster at C = 10^4, 11 % at
//! 10^6 (kept, for batches at least as long as there are blocks). Each point's cell computed
//! once at build time, through i64 casts: the build from 1.45 M to 1.13 M instructions. Not
//! tried: sorting each row by x and cutting the chord by binary search (the narrow columns
//! already cut within `r hx / 8`); the separable kernel `ex(dx) ey(dy)` per row band (the
//! records of a band have their own `y`, so `ey` is one more exponential per record, not one
//! per band); f32 lanes (a relative error near `1e-7` per term, above the documented `1e-9`
//! of the kernel peak where the density is high).

use super::density::{Kde, check_query};
use super::simd::{self, Query, RUN_PAD, RunSum};
use crate::error::Result;
use crate::math::Point2;

/// Row height as a fraction of the window half-height `r hy` (measured: see the module docs).
const ROW_FRACTION: f64 = 1.0;
/// Columns per window half-width `r hx`: narrow columns cut each row's run close to the
/// ellipse's chord at no cost per query (one run per row whatever the column width), for
/// `4 W H` more bytes.
const COLUMNS_PER_HALF_WIDTH: f64 = 8.0;

/// [`Kde::density`] for many queries against an unchanging store: the positions copied once
/// into a dense grid of rows and narrow columns, sorted by cell, as contiguous `f64` runs
/// (structure of arrays), summed four records at a time with AVX2 + FMA where the CPU has
/// them (the design and the measured figures are in the module docs of `kde/snapshot.rs`).
///
/// Accuracy: the snapshot sums exactly the records [`Kde::density`] sums (those with
/// `z <= r^2 / 2`, `z` rounded identically), in another order, each term's `exp` to a relative
/// `1e-15` (the vector `exp` where the CPU has AVX2 + FMA, in both; [`super::exp_neg`]'s `4e-15`
/// elsewhere): the two agree to rounding (relative `1e-13`), not bit for bit, and both obey the
/// truncation bound `eps phi_H(0)` of [`Kde`]. Every query's value is the same whichever batch
/// or thread computes it.
///
/// Building costs `O(N + W H)` time and `16 N + 4 W H` bytes (plus 48) for the `W x H` cells
/// over the points' bounding box, coarsened (both sides doubled) until `W H <= 8 N + 8192`, so
/// far-apart clusters cannot blow it up. At C = 10^4, h = 0.3 m the build (83 us) costs what
/// about 650 queries save, hence [`super::SNAPSHOT_MIN_QUERIES`]. The snapshot borrows
/// the store, so it cannot go stale.
///
/// ```
/// use grovemap::kde::KdeSnapshot;
/// use grovemap::{Bandwidth, Kde, Observation, ObservationStore, Point2};
/// let mut store = ObservationStore::builder().build()?;
/// for i in 0..100 {
///     store.insert(Observation::new(i as f64 * 0.1, (i % 7) as f64 * 0.2, 0.0))?;
/// }
/// let kde = Kde::new(&store, Bandwidth::isotropic(0.3)?);
/// let snap = KdeSnapshot::new(kde);
/// let p = Point2::new(4.0, 0.5);
/// let (a, b) = (snap.density(p)?, kde.density(p)?);
/// assert!((a - b).abs() <= 1e-12 * b);
/// # Ok::<(), grovemap::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct KdeSnapshot<'a> {
    kde: Kde<'a>,
    /// Local coordinates of the lower-left corner of cell (0, 0).
    origin: (f64, f64),
    /// Row height, metres.
    row_m: f64,
    width: usize,
    height: usize,
    /// `starts[j * width + i]`: first record of cell `(i, j)`; `width * height + 1` entries.
    starts: Vec<u32>,
    xs: Vec<f64>,
    ys: Vec<f64>,
    /// `1 / column width` and `1 / row height`.
    inv_col: f64,
    inv_row: f64,
    /// Window half-height `r hy`, metres.
    ry: f64,
    /// `r^2` for the window's Mahalanobis radius `r`.
    r2: f64,
    /// Bandwidth along x, metres.
    hx: f64,
    /// `1 / hy`.
    ihy: f64,
    /// `1 / (2 hx^2)` and `1 / (2 hy^2)`.
    kx: f64,
    ky: f64,
    /// `phi_H(0) / N`: the kernel sum times this is the density.
    scale: f64,
}

impl<'a> KdeSnapshot<'a> {
    /// Copies the positions of `kde`'s store. `O(N + W H)`.
    pub fn new(kde: Kde<'a>) -> Self {
        let grid = kde.store().grid();
        let mut pts: Vec<(f64, f64)> = Vec::with_capacity(grid.len());
        grid.for_each_cell(|_, cell| {
            pts.extend(cell.positions());
        });
        let (rx, ry) = kde.window_half_widths();
        // Row height and column width, metres.
        let (mut row_m, mut col_m) = (ROW_FRACTION * ry, rx / COLUMNS_PER_HALF_WIDTH);
        let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
        for &(x, y) in &pts {
            (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
        }
        if pts.is_empty() {
            (x0, y0, x1, y1) = (0.0, 0.0, 0.0, 0.0);
        }
        let max_cells = 8 * pts.len() + 8192;
        // Capped before the cast, so that `+ 1` cannot wrap a saturated `usize` to 0; the
        // cap only ever applies to a grid far above `max_cells`, which the loop then coarsens.
        let dims = |row_m: f64, col_m: f64| {
            (
                ((x1 - x0) / col_m).min(1e12) as usize + 1,
                ((y1 - y0) / row_m).min(1e12) as usize + 1,
            )
        };
        let (mut width, mut height) = dims(row_m, col_m);
        while width.saturating_mul(height) > max_cells {
            (row_m, col_m) = (2.0 * row_m, 2.0 * col_m);
            (width, height) = dims(row_m, col_m);
        }
        let inv_col = 1.0 / col_m;
        let inv_row = 1.0 / row_m;
        // Each point's cell, computed once; the casts go through i64 (one instruction each,
        // where f64 -> usize takes several), clamped first so they cannot saturate.
        let (last_col, last_row) = ((width - 1) as f64, (height - 1) as f64);
        let cells: Vec<u32> = pts
            .iter()
            .map(|&(x, y)| {
                let i = ((x - x0) * inv_col).min(last_col) as i64 as usize;
                let j = ((y - y0) * inv_row).min(last_row) as i64 as usize;
                (j * width + i) as u32
            })
            .collect();
        // Counting sort by cell, keeping the store's order within a cell.
        let mut starts = vec![0u32; width * height + 1];
        starts[0] = RUN_PAD as u32;
        for &c in &cells {
            starts[c as usize + 1] += 1;
        }
        for c in 1..starts.len() {
            starts[c] += starts[c - 1];
        }
        let mut next = starts.clone();
        // RUN_PAD entries ahead of the first cell, for the vector path's last load of a run.
        let (mut xs, mut ys) = (
            vec![f64::INFINITY; RUN_PAD + pts.len()],
            vec![f64::INFINITY; RUN_PAD + pts.len()],
        );
        for (&(x, y), &c) in pts.iter().zip(&cells) {
            let at = next[c as usize] as usize;
            next[c as usize] += 1;
            (xs[at], ys[at]) = (x, y);
        }
        let bw = kde.bandwidth();
        let r = kde.accuracy().radius();
        let (ihx, ihy) = (1.0 / bw.hx(), 1.0 / bw.hy());
        Self {
            kde,
            origin: (x0, y0),
            row_m,
            width,
            height,
            starts,
            xs,
            ys,
            inv_col,
            inv_row,
            ry,
            r2: r * r,
            hx: bw.hx(),
            ihy,
            kx: 0.5 * ihx * ihx,
            ky: 0.5 * ihy * ihy,
            scale: bw.peak_density() / pts.len().max(1) as f64,
        }
    }

    /// The KDE this snapshot answers for.
    pub fn kde(&self) -> Kde<'a> {
        self.kde
    }

    /// The density at `p`, 1/m^2: [`Kde::density`] to rounding. `O(k)` for the `k` records in
    /// the visited runs.
    ///
    /// Errors: a coordinate of `p` is NaN or infinite.
    pub fn density(&self, p: Point2) -> Result<f64> {
        check_query(p)?;
        Ok(self.density_unchecked(p))
    }

    /// [`KdeSnapshot::density`] at each point, in order, on the calling thread (choosing the
    /// instruction set once for the batch). [`Kde::density_many`] builds a snapshot for long
    /// batches and splits them over threads.
    ///
    /// Errors: a coordinate is NaN or infinite (nothing is computed then).
    pub fn density_many(&self, points: &[Point2]) -> Result<Vec<f64>> {
        points.iter().try_for_each(|&p| check_query(p))?;
        let mut out = vec![0.0; points.len()];
        self.answer(points, &mut out, false);
        Ok(out)
    }

    /// The densities at `points`, already checked to be finite; split over threads for long
    /// batches with the `parallel` feature. Each value is computed as on one thread, so the
    /// split changes no bit.
    pub(crate) fn densities_par(&self, points: &[Point2]) -> Vec<f64> {
        let mut out = vec![0.0; points.len()];
        self.answer(points, &mut out, true);
        out
    }

    /// The densities at `points` (finite) into `out`, answered in the order of the window-sized
    /// blocks of the snapshot the queries lie in when the batch is at least as long as there
    /// are blocks (consecutive queries then read the same rows from cache: 20,000 uniform
    /// queries in one batch, best of 5, measured 2-4 % faster at C = 10^4 and 11 % at 10^6 than
    /// in their given order), on threads when `parallel` and the batch is long. The order
    /// changes no value.
    fn answer(&self, points: &[Point2], out: &mut [f64], parallel: bool) {
        let blocks = self.block_cols() * self.height;
        if points.len() >= blocks.max(2) {
            let order = self.query_order(points);
            let sorted: Vec<Point2> = order.iter().map(|&k| points[k]).collect();
            let mut values = vec![0.0; points.len()];
            self.answer_in_order(&sorted, &mut values, parallel);
            for (&k, v) in order.iter().zip(values) {
                out[k] = v;
            }
        } else {
            self.answer_in_order(points, out, parallel);
        }
    }

    /// Columns of the blocks [`KdeSnapshot::query_order`] sorts by: as wide as the window.
    fn block_cols(&self) -> usize {
        self.width.div_ceil(COLUMNS_PER_HALF_WIDTH as usize)
    }

    fn answer_in_order(&self, points: &[Point2], out: &mut [f64], parallel: bool) {
        #[cfg(feature = "parallel")]
        if parallel && points.len() >= super::density::PARALLEL_MIN {
            use rayon::prelude::*;
            const CHUNK: usize = 1024;
            out.par_chunks_mut(CHUNK)
                .zip(points.par_chunks(CHUNK))
                .for_each(|(o, p)| self.densities_into(p, o));
            return;
        }
        let _ = parallel;
        self.densities_into(points, out);
    }

    /// The indices of `points` ordered by the block of the snapshot each lies in (a row by
    /// [`COLUMNS_PER_HALF_WIDTH`] columns; row by row; points outside the grid count in the
    /// nearest border block), by a counting sort: `O(m + W H / 8)`.
    fn query_order(&self, points: &[Point2]) -> Vec<usize> {
        let (x0, y0) = self.origin;
        let block_cols = self.block_cols();
        let (last_col, last_row) = ((self.width - 1) as f64, (self.height - 1) as f64);
        let per_block = COLUMNS_PER_HALF_WIDTH as usize;
        let keys: Vec<u32> = points
            .iter()
            .map(|&p| {
                let (qx, qy) = self.kde.store().local(p);
                let i = ((qx - x0) * self.inv_col).clamp(0.0, last_col) as i64 as usize;
                let j = ((qy - y0) * self.inv_row).clamp(0.0, last_row) as i64 as usize;
                (j * block_cols + i / per_block) as u32
            })
            .collect();
        let mut starts = vec![0usize; block_cols * self.height + 1];
        for &c in &keys {
            starts[c as usize + 1] += 1;
        }
        for c in 1..starts.len() {
            starts[c] += starts[c - 1];
        }
        let mut order = vec![0usize; points.len()];
        for (k, &c) in keys.iter().enumerate() {
            order[starts[c as usize]] = k;
            starts[c as usize] += 1;
        }
        order
    }

    /// The densities at `points` (finite) into `out` (as long), choosing the instruction set
    /// once for the whole batch.
    pub(super) fn densities_into(&self, points: &[Point2], out: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        if let Some(simd) = simd::v3() {
            struct Batch<'s, 'a, 'o> {
                snap: &'s KdeSnapshot<'a>,
                simd: pulp::x86::V3,
                points: &'s [Point2],
                out: &'o mut [f64],
            }
            impl pulp::WithSimd for Batch<'_, '_, '_> {
                type Output = ();
                #[inline(always)]
                fn with_simd<S: pulp::Simd>(self, _: S) {
                    let simd = self.simd;
                    for (p, o) in self.points.iter().zip(self.out.iter_mut()) {
                        *o = self.snap.query(*p).map_or(0.0, |q| {
                            let mut sum = simd::V3Sum::new(simd, q);
                            self.snap.sum_rows(q, &mut sum);
                            sum.total() * self.snap.scale
                        });
                    }
                }
            }
            return pulp::Simd::vectorize(
                simd,
                Batch {
                    snap: self,
                    simd,
                    points,
                    out,
                },
            );
        }
        for (p, o) in points.iter().zip(out.iter_mut()) {
            *o = self.density_scalar(*p);
        }
    }

    fn density_unchecked(&self, p: Point2) -> f64 {
        let mut out = [0.0];
        self.densities_into(std::slice::from_ref(&p), &mut out);
        out[0]
    }

    /// [`KdeSnapshot::density`] on the scalar path, whatever the CPU has.
    fn density_scalar(&self, p: Point2) -> f64 {
        self.query(p).map_or(0.0, |q| {
            simd::with_scalar(q, |sum| {
                self.sum_rows(q, sum);
                sum.total()
            }) * self.scale
        })
    }

    /// The kernel-sum parameters of a query at `p`; `None` for an empty store.
    #[inline(always)]
    fn query(&self, p: Point2) -> Option<Query> {
        if self.xs.len() == RUN_PAD {
            return None;
        }
        let (qx, qy) = self.kde.store().local(p);
        Some(Query {
            qx,
            qy,
            kx: self.kx,
            ky: self.ky,
            zmax: 0.5 * self.r2,
        })
    }

    /// Feeds `sum` the run of each row of cells the window ellipse around `q` meets: the
    /// columns within the ellipse's chord over that row's band.
    #[inline(always)]
    fn sum_rows<R: RunSum>(&self, q: Query, sum: &mut R) {
        let (qx, qy) = (q.qx, q.qy);
        let (x0, y0) = self.origin;
        let cell = self.row_m;
        // Clamped cell range of an interval [lo, hi] along an axis with `len` cells (as f64).
        // Casts via i64: one instruction each, where usize <-> f64 takes several.
        let range = |lo: f64, hi: f64, o: f64, inv: f64, len: f64| -> Option<(usize, usize)> {
            let (a, b) = ((lo - o) * inv, (hi - o) * inv);
            if b < 0.0 || a >= len {
                return None;
            }
            // Clamped first, so the casts cannot saturate.
            Some((a.max(0.0) as i64 as usize, b.min(len - 1.0) as i64 as usize))
        };
        let (width, height) = (self.width as f64, self.height as f64);
        let Some((j0, j1)) = range(qy - self.ry, qy + self.ry, y0, self.inv_row, height) else {
            return;
        };
        for j in j0..=j1 {
            let lo = y0 + j as i64 as f64 * cell;
            let gy = ((lo - qy).max(qy - lo - cell)).max(0.0) * self.ihy;
            let left = self.r2 - gy * gy;
            if left < 0.0 {
                continue;
            }
            let chord = self.hx * left.sqrt();
            if let Some((i0, i1)) = range(qx - chord, qx + chord, x0, self.inv_col, width) {
                let row = j * self.width;
                let (a, b) = (
                    self.starts[row + i0] as usize,
                    self.starts[row + i1 + 1] as usize,
                );
                if a < b {
                    sum.add_run(&self.xs, &self.ys, a, b);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Bandwidth, Observation, ObservationStore};
    use rand::{RngExt as _, SeedableRng as _};

    /// The compacting path (what CPUs without AVX2 + FMA run; on this machine its exponential
    /// pass may still be the vector one) and the masked vector path (where present) sum the
    /// same records: they agree to rounding, and each is within the truncation bound of the
    /// exact sum. The integration tests only reach the path the test machine's CPU picks.
    #[test]
    fn scalar_and_vector_paths_agree() {
        let mut store = ObservationStore::builder()
            .build()
            .unwrap_or_else(|e| panic!("{e}"));
        let mut rng = crate::rng::Xoshiro256PlusPlus::seed_from_u64(21);
        for i in 0..3000 {
            let (x, y) = (rng.random::<f64>() * 20.0, rng.random::<f64>() * 8.0);
            let (x, y) = if i % 3 == 0 {
                (x * 0.1 + 5.0, y * 0.1 + 4.0)
            } else {
                (x, y)
            };
            store
                .insert(Observation::new(x, y, 0.0))
                .unwrap_or_else(|e| panic!("{e}"));
        }
        for bw in [(0.3, 0.3), (0.25, 0.08), (0.05, 0.4)] {
            let bw = Bandwidth::new(bw.0, bw.1).unwrap_or_else(|e| panic!("{e}"));
            let kde = Kde::new(&store, bw);
            let snap = KdeSnapshot::new(kde);
            let peak = bw.peak_density();
            let pts: Vec<Point2> = (0..2000)
                .map(|_| {
                    Point2::new(
                        rng.random::<f64>() * 24.0 - 2.0,
                        rng.random::<f64>() * 12.0 - 2.0,
                    )
                })
                .collect();
            let mut vector = vec![0.0; pts.len()];
            snap.densities_into(&pts, &mut vector);
            for (p, v) in pts.iter().zip(&vector) {
                let s = snap.density_scalar(*p);
                let exact = kde.density_exact(*p);
                assert!(
                    (s - v).abs() <= 1e-13 * s + 2e-9 * peak / 3000.0,
                    "{p:?}: {s} vs {v}"
                );
                assert!((s - exact).abs() <= 1e-9 * peak * (1.0 + 1e-6) + 1e-12 * peak);
            }
        }
    }
}
