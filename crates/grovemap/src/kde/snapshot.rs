//! A read-only, query-ordered copy of a store's positions for many point queries.

use super::density::{Kde, ZBUF, ZBuffer};
use crate::error::{Result, finite};
use crate::math::Point2;

/// Cell side as a fraction of the larger window half-width.
const CELL_FRACTION: f64 = 0.5;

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
        let max_cells = 4 * pts.len() + 1024;
        let dims = |cell: f64| {
            (
                ((x1 - x0) / cell) as usize + 1,
                ((y1 - y0) / cell) as usize + 1,
            )
        };
        let (mut width, mut height) = dims(cell);
        while width.saturating_mul(height) > max_cells {
            cell *= 2.0;
            (width, height) = dims(cell);
        }
        let index = |x: f64, y: f64| {
            let i = (((x - x0) / cell) as usize).min(width - 1);
            let j = (((y - y0) / cell) as usize).min(height - 1);
            j * width + i
        };
        // Counting sort by cell, keeping the store's order within a cell.
        let mut starts = vec![0u32; width * height + 1];
        for &(x, y) in &pts {
            starts[index(x, y) + 1] += 1;
        }
        for c in 1..starts.len() {
            starts[c] += starts[c - 1];
        }
        let mut next = starts.clone();
        let (mut xs, mut ys) = (vec![0.0; pts.len()], vec![0.0; pts.len()]);
        for &(x, y) in &pts {
            let c = index(x, y);
            let at = next[c] as usize;
            next[c] += 1;
            (xs[at], ys[at]) = (x, y);
        }
        Self {
            kde,
            origin: (x0, y0),
            cell,
            width,
            height,
            starts,
            xs,
            ys,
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

    /// [`KdeSnapshot::density`] at each point, in order.
    ///
    /// Errors: a coordinate is NaN or infinite (nothing is computed then).
    pub fn density_many(&self, points: &[Point2]) -> Result<Vec<f64>> {
        for p in points {
            finite("query x", p.x)?;
            finite("query y", p.y)?;
        }
        Ok(points.iter().map(|&p| self.density_unchecked(p)).collect())
    }

    fn density_unchecked(&self, p: Point2) -> f64 {
        let kde = &self.kde;
        let n = kde.store().len();
        if n == 0 {
            return 0.0;
        }
        let bw = kde.bandwidth();
        let (qx, qy) = kde.store().local(p);
        let (ihx, ihy) = (1.0 / bw.hx(), 1.0 / bw.hy());
        let (kx, ky) = (0.5 * ihx * ihx, 0.5 * ihy * ihy);
        let ry = kde.window_half_widths().1;
        let r = kde.accuracy().radius();
        let r2 = r * r;
        let (x0, y0) = self.origin;
        let cell = self.cell;
        // Clamped cell range of an interval [lo, hi] along an axis with `len` cells.
        let range = |lo: f64, hi: f64, o: f64, len: usize| -> Option<(usize, usize)> {
            let (a, b) = ((lo - o) / cell, (hi - o) / cell);
            if b < 0.0 || a >= len as f64 {
                return None;
            }
            Some((a.max(0.0) as usize, (b as usize).min(len - 1)))
        };
        let Some((j0, j1)) = range(qy - ry, qy + ry, y0, self.height) else {
            return 0.0;
        };
        ZBUF.with_borrow_mut(|buf| {
            let mut zs = ZBuffer::new(0.5 * r2, buf);
            for j in j0..=j1 {
                let lo = y0 + j as f64 * cell;
                let gy = ((lo - qy).max(qy - lo - cell)).max(0.0) * ihy;
                let left = r2 - gy * gy;
                if left < 0.0 {
                    continue;
                }
                let chord = bw.hx() * left.sqrt();
                if let Some((i0, i1)) = range(qx - chord, qx + chord, x0, self.width) {
                    let row = j * self.width;
                    let (a, b) = (
                        self.starts[row + i0] as usize,
                        self.starts[row + i1 + 1] as usize,
                    );
                    zs.add_run(&self.xs[a..b], &self.ys[a..b], qx, qy, (kx, ky));
                }
            }
            zs.finish() * bw.peak_density() / n as f64
        })
    }
}
