//! A read-only, query-ordered copy of a store's positions for many point queries.

use super::density::Kde;
use super::simd::{self, Query, RUN_PAD, RunSum};
use crate::error::{Result, finite};
use crate::math::Point2;

/// Row height as a fraction of the larger window half-width.
const CELL_FRACTION: f64 = 0.5;
/// Columns per row height: narrow columns cut each row's run close to the ellipse's chord
/// at no cost per query (one run per row whatever the column width), for `4 W H` more bytes.
const COLUMNS_PER_ROW: usize = 4;

/// [`Kde::density`] for many queries against an unchanging store: the positions copied once
/// into a dense grid of rows, sorted by row and then by column, as contiguous `f64` runs
/// (structure of arrays).
///
/// A query visits, for each row of cells the window ellipse meets, only the columns within
/// the ellipse's chord at that row, and reads them as one contiguous run: no hash look-ups and
/// about half the records the store's own index visits. Records are summed in a different
/// order than [`Kde::density`] sums them, so the two agree to rounding (relative `1e-13`),
/// not bit for bit; both obey the same truncation bound ([`Kde`]).
///
/// Building costs `O(N + W H)` time and `16 N + 4 W H` bytes for `W x H` cells of side
/// `max(r hx, r hy) / 2` over the points' bounding box (coarser if that grid would have more
/// than `4 N + 1024` cells, so far-apart clusters cannot blow it up): worth it from a few
/// hundred queries per store state. The snapshot borrows the store, so it cannot go stale.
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
    cell: f64,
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
            pts.extend(cell.recs.iter().map(|r| (f64::from(r.x), f64::from(r.y))));
        });
        let (rx, ry) = kde.window_half_widths();
        let mut cell = CELL_FRACTION * rx.max(ry);
        let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
        for &(x, y) in &pts {
            (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
        }
        if pts.is_empty() {
            (x0, y0, x1, y1) = (0.0, 0.0, 0.0, 0.0);
        }
        let max_cells = COLUMNS_PER_ROW * (4 * pts.len() + 1024);
        let dims = |cell: f64| {
            (
                ((x1 - x0) * COLUMNS_PER_ROW as f64 / cell) as usize + 1,
                ((y1 - y0) / cell) as usize + 1,
            )
        };
        let (mut width, mut height) = dims(cell);
        while width.saturating_mul(height) > max_cells {
            cell *= 2.0;
            (width, height) = dims(cell);
        }
        let inv_col = COLUMNS_PER_ROW as f64 / cell;
        let inv_row = 1.0 / cell;
        let index = |x: f64, y: f64| {
            let i = (((x - x0) * inv_col) as usize).min(width - 1);
            let j = (((y - y0) * inv_row) as usize).min(height - 1);
            j * width + i
        };
        // Counting sort by cell, keeping the store's order within a cell.
        let mut starts = vec![0u32; width * height + 1];
        starts[0] = RUN_PAD as u32;
        for &(x, y) in &pts {
            starts[index(x, y) + 1] += 1;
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
        for &(x, y) in &pts {
            let c = index(x, y);
            let at = next[c] as usize;
            next[c] += 1;
            (xs[at], ys[at]) = (x, y);
        }
        let bw = kde.bandwidth();
        let r = kde.accuracy().radius();
        let (ihx, ihy) = (1.0 / bw.hx(), 1.0 / bw.hy());
        Self {
            kde,
            origin: (x0, y0),
            cell,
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
        finite("query x", p.x)?;
        finite("query y", p.y)?;
        Ok(self.density_unchecked(p))
    }

    /// [`KdeSnapshot::density`] at each point, in order, on the calling thread.
    ///
    /// Errors: a coordinate is NaN or infinite (nothing is computed then).
    pub fn density_many(&self, points: &[Point2]) -> Result<Vec<f64>> {
        for p in points {
            finite("query x", p.x)?;
            finite("query y", p.y)?;
        }
        let mut out = vec![0.0; points.len()];
        self.densities_into(points, &mut out);
        Ok(out)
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
        let cell = self.cell;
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
