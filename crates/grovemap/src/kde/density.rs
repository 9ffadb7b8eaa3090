//! Point queries of the bivariate Gaussian KDE (paper, Section 2, eq. 2) and area
//! probabilities, evaluated over the index window that matters.

use std::f64::consts::TAU;

use super::grid::{DensityGrid, GridSpec};
use super::kernel::{Accuracy, Bandwidth, exp_neg, normal_interval};
use super::snapshot::KdeSnapshot;
use crate::error::{Result, finite};
use crate::index::CellView;
use crate::math::{Point2, Rect};
use crate::store::ObservationStore;

/// Batches at least this long are split over threads (with the `parallel` feature).
#[cfg(feature = "parallel")]
pub(super) const PARALLEL_MIN: usize = 4096;

/// Batches at least this long go through a [`KdeSnapshot`] built for the call (see
/// [`Kde::density_many`] for the measured break-even).
pub const SNAPSHOT_MIN_QUERIES: usize = 640;

/// Cells [`Kde::density_grid`] answers at once (a block of rows): a few MiB of buffers, below
/// the size at which the allocator maps fresh pages for every block.
const GRID_BLOCK_CELLS: usize = 1 << 18;

/// Calls `f` with the cell centres of `spec` a block of whole rows at a time (about
/// [`GRID_BLOCK_CELLS`] cells; a grid of fewer cells is one block), row-major from the origin,
/// each block checked to be finite. One buffer serves every block.
pub(crate) fn for_each_row_block(
    spec: &GridSpec,
    mut f: impl FnMut(&[Point2]) -> Result<()>,
) -> Result<()> {
    let (w, h) = (spec.width(), spec.height());
    let rows = (GRID_BLOCK_CELLS / w.max(1)).max(1);
    let mut centres: Vec<Point2> = Vec::with_capacity(rows.min(h) * w);
    for j0 in (0..h).step_by(rows) {
        centres.clear();
        centres.extend(
            (j0..(j0 + rows).min(h)).flat_map(|j| (0..w).map(move |i| spec.cell_center(i, j))),
        );
        centres.iter().try_for_each(|&p| check_query(p))?;
        f(&centres)?;
    }
    Ok(())
}

/// A Gaussian KDE over a store's observations with a fixed bandwidth: the paper's eq. (2),
///
/// ```text
/// f(x) = 1 / (N |H|) sum_i K(H^-1 (x - X_i)),  K(u) = exp(-u'u / 2) / (2 pi),  H = diag(hx, hy)
/// ```
///
/// in 1/m^2, evaluated only over the observations in the index cells that meet the window
/// ellipse of Mahalanobis radius [`Accuracy::radius`] around the query, so the truncation
/// error is at most `eps * phi_H(0)` (see [`Accuracy`]). An empty store has density 0.
///
/// ```
/// use grovemap::{Bandwidth, Kde, Observation, ObservationStore, Point2};
/// let mut store = ObservationStore::builder().build()?;
/// store.insert(Observation::new(10.0, 5.0, 0.0))?;
/// let kde = Kde::new(&store, Bandwidth::isotropic(0.5)?);
/// let peak = kde.density(Point2::new(10.0, 5.0))?;
/// assert!((peak - 1.0 / (std::f64::consts::TAU * 0.25)).abs() < 1e-6);
/// # Ok::<(), grovemap::Error>(())
/// ```
#[derive(Debug, Clone, Copy)]
pub struct Kde<'a> {
    store: &'a ObservationStore,
    bw: Bandwidth,
    accuracy: Accuracy,
    r: f64,
}

impl<'a> Kde<'a> {
    /// The KDE of `store` with bandwidth `bw` at the default accuracy (`1e-9` of the peak).
    pub fn new(store: &'a ObservationStore, bw: Bandwidth) -> Self {
        Self::with_accuracy(store, bw, Accuracy::default())
    }

    /// The KDE of `store` with bandwidth `bw` and truncation accuracy `accuracy`.
    pub fn with_accuracy(store: &'a ObservationStore, bw: Bandwidth, accuracy: Accuracy) -> Self {
        Self {
            store,
            bw,
            accuracy,
            r: accuracy.radius(),
        }
    }

    /// The store the KDE sums over.
    pub fn store(&self) -> &'a ObservationStore {
        self.store
    }

    /// The bandwidth.
    pub fn bandwidth(&self) -> Bandwidth {
        self.bw
    }

    /// The truncation accuracy.
    pub fn accuracy(&self) -> Accuracy {
        self.accuracy
    }

    /// Half-widths `(r hx, r hy)` of the window around a query, metres: the natural cell size
    /// of the store's index for this KDE.
    pub fn window_half_widths(&self) -> (f64, f64) {
        (self.r * self.bw.hx(), self.r * self.bw.hy())
    }

    /// The density at `p`, 1/m^2 (eq. 2, windowed). `O(k)` for the `k` observations in the
    /// window's cells.
    ///
    /// Errors: a coordinate of `p` is NaN or infinite.
    pub fn density(&self, p: Point2) -> Result<f64> {
        check_query(p)?;
        Ok(self.density_unchecked(p))
    }

    /// The density at each point of `points`, in order; split over threads for long batches
    /// when the `parallel` feature is on (the default).
    ///
    /// Batches of at least [`SNAPSHOT_MIN_QUERIES`] points are answered by a [`KdeSnapshot`]
    /// built for the call (its vector path where the CPU has AVX2 and FMA): the values then
    /// agree with [`Kde::density`] to rounding (relative `1e-13`; the same records, summed in
    /// another order), not bit for bit, and obey the same truncation bound.
    /// Shorter batches are a loop of [`Kde::density`], bit for bit. The threshold is the
    /// measured break-even on one core at C = 10^4, h = 0.3 m (the `query` bench,
    /// `batch_direct` against `batch_snapshot`: 512 queries 142 / 167 us, 1024 queries 327 /
    /// 259 us; building the snapshot, 83 us, costs what about 650 queries save).
    ///
    /// Errors: a coordinate is NaN or infinite (nothing is computed then).
    pub fn density_many(&self, points: &[Point2]) -> Result<Vec<f64>> {
        points.iter().try_for_each(|&p| check_query(p))?;
        if points.len() >= SNAPSHOT_MIN_QUERIES && !self.store.is_empty() {
            return Ok(KdeSnapshot::new(*self).densities_par(points));
        }
        #[cfg(feature = "parallel")]
        if points.len() >= PARALLEL_MIN {
            use rayon::prelude::*;
            return Ok(points
                .par_iter()
                .with_min_len(256)
                .map(|&p| self.density_unchecked(p))
                .collect());
        }
        Ok(points.iter().map(|&p| self.density_unchecked(p)).collect())
    }

    /// The density at every cell centre of `spec` ([`Kde::density_many`] over the centres, so
    /// through a snapshot and in parallel for all but tiny grids): exact up to the truncation
    /// bound, unlike the faster binned [`super::GridKde`]. `O(W H k)`.
    ///
    /// One snapshot answers the grid a block of rows at a time (about 2^18 cells),
    /// so the memory beyond the result is bounded (the centres and the snapshot's ordering of
    /// one block, about 5 MiB), and the same blocks' buffers are reused rather than mapped
    /// afresh: on a 2779 x 2725 grid, the whole grid at once took 56 bytes a cell and spent a
    /// third of its time in page faults. The values are those of one call over all the
    /// centres, bit for bit.
    pub fn density_grid(&self, spec: &GridSpec) -> Result<DensityGrid> {
        // A tiny grid (one block) is one `density_many` call, as a batch of its centres.
        let snapshot = (spec.len() >= SNAPSHOT_MIN_QUERIES && !self.store.is_empty())
            .then(|| KdeSnapshot::new(*self));
        let mut values = Vec::with_capacity(spec.len());
        for_each_row_block(spec, |centres| {
            match &snapshot {
                Some(s) => values.extend(s.densities_par(centres)),
                None => values.extend(self.density_many(centres)?),
            }
            Ok(())
        })?;
        DensityGrid::from_values(*spec, values)
    }

    fn density_unchecked(&self, p: Point2) -> f64 {
        let n = self.store.len();
        if n == 0 {
            return 0.0;
        }
        let (qx, qy) = self.store.local(p);
        let (ihx, ihy) = (1.0 / self.bw.hx(), 1.0 / self.bw.hy());
        let (kx, ky) = (0.5 * ihx * ihx, 0.5 * ihy * ihy);
        let (rx, ry) = self.window_half_widths();
        let r2 = self.r * self.r;
        let grid = self.store.grid();
        let cell = grid.cell_m();
        ZBUF.with_borrow_mut(|buf| {
            let mut zs = ZBuffer::new(0.5 * r2, buf);
            // Skips a cell when its Mahalanobis distance from the query exceeds the window radius.
            let mut visit = |(i, j): (i32, i32), view: CellView<'_>| {
                let lo_x = f64::from(i) * cell;
                let gx = ((lo_x - qx).max(qx - lo_x - cell)).max(0.0) * ihx;
                let lo_y = f64::from(j) * cell;
                let gy = ((lo_y - qy).max(qy - lo_y - cell)).max(0.0) * ihy;
                if gx * gx + gy * gy <= r2 {
                    zs.add_cell(view, qx, qy, (kx, ky));
                }
            };
            let (i0, i1) = (grid.cell_index(qx - rx), grid.cell_index(qx + rx));
            let (j0, j1) = (grid.cell_index(qy - ry), grid.cell_index(qy + ry));
            grid.for_each_in((i0, i1), (j0, j1), &mut visit);
            zs.finish() * self.bw.peak_density() / n as f64
        })
    }

    /// The density at `p` summed over every stored observation, with `f64::exp`: the
    /// brute-force oracle for [`Kde::density`]. `O(N)`.
    pub fn density_exact(&self, p: Point2) -> f64 {
        let n = self.store.len();
        if n == 0 {
            return 0.0;
        }
        let (ihx, ihy) = (1.0 / self.bw.hx(), 1.0 / self.bw.hy());
        let sum: f64 = self
            .store
            .iter()
            .map(|o| {
                let dx = (o.position.x - p.x) * ihx;
                let dy = (o.position.y - p.y) * ihy;
                (-0.5 * (dx * dx + dy * dy)).exp()
            })
            .sum();
        sum / (n as f64 * TAU * self.bw.hx() * self.bw.hy())
    }

    /// The share of the map's probability mass inside `rect`: the exact integral of the KDE
    /// over it, the probability that an observation drawn from the map's density falls in
    /// `rect` (the paper's "probability of finding an object", Algorithm 2). It is a share of
    /// all the observations, not the chance that some object is there: with two weeds seen
    /// equally often, a box around one of them holds 0.5, and observations added elsewhere
    /// lower it. Compare it between places and times of one map, or see
    /// [`crate::effort`] for presence corrected by how often a place was looked at.
    ///
    /// ```text
    /// P(rect) = 1/N sum_i [Phi((x1 - X_i)/hx) - Phi((x0 - X_i)/hx)] [Phi((y1 - Y_i)/hy) - Phi((y0 - Y_i)/hy)]
    /// ```
    ///
    /// in [0, 1], summed over the observations in the cells that meet `rect` grown by
    /// `(r hx, r hy)`. Each observation left out contributes at most `Phi(-r) <= eps / 2`, so
    /// the truncation error is at most `eps / 2`. An empty store gives 0.
    pub fn probability_in(&self, rect: &Rect) -> f64 {
        let n = self.store.len();
        if n == 0 {
            return 0.0;
        }
        let (hx, hy) = (self.bw.hx(), self.bw.hy());
        let (x0, y0) = self.store.local(rect.min());
        let (x1, y1) = self.store.local(rect.max());
        let (rx, ry) = self.window_half_widths();
        let mut sum = 0.0;
        self.store
            .for_each_cell_overlapping(x0 - rx, x1 + rx, y0 - ry, y1 + ry, |cell| {
                for (x, y) in cell.positions() {
                    let px = normal_interval((x0 - x) / hx, (x1 - x) / hx);
                    if px > 0.0 {
                        sum += px * normal_interval((y0 - y) / hy, (y1 - y) / hy);
                    }
                }
            });
        (sum / n as f64).clamp(0.0, 1.0)
    }

    /// The probability that an object is inside a *rotated* rectangle, the exact integral of
    /// the KDE over it when the bandwidth is isotropic (`hx == hy`):
    ///
    /// ```text
    /// a_i = u . (X_i - c),  b_i = v . (X_i - c),  u = (cos theta, sin theta),  v = (-sin theta, cos theta)
    /// P = 1/N sum_i [Phi((l - a_i)/h) - Phi((-l - a_i)/h)] [Phi((w - b_i)/h) - Phi((-w - b_i)/h)]
    /// ```
    ///
    /// for the rectangle centred at `center` with half-length `half_length_m` along `u` and
    /// half-width `half_width_m` along `v`. An isotropic Gaussian kernel is invariant under
    /// rotation, so it factorises along the rectangle's own axes. Summed over the cells that
    /// meet the rectangle's bounding box grown by `(r hx, r hy)`: truncation error at most
    /// `eps / 2`, as [`Kde::probability_in`].
    ///
    /// Returns `None` when the bandwidth is anisotropic (the kernel does not factorise along
    /// rotated axes; integrate numerically instead, e.g. with a lattice) or an input is not
    /// finite or a half-extent is negative. An empty store gives `Some(0.0)`.
    ///
    /// ```
    /// use grovemap::{Bandwidth, Kde, Observation, ObservationStore, Point2};
    /// let mut store = ObservationStore::builder().build()?;
    /// store.insert(Observation::new(3.0, 3.0, 0.0))?;
    /// let kde = Kde::new(&store, Bandwidth::isotropic(0.2)?);
    /// // A 4 m x 2 m box at 45 degrees over the observation holds nearly all its mass.
    /// let p = kde.probability_in_rotated(Point2::new(3.0, 3.0), 2.0, 1.0, 0.785).unwrap();
    /// assert!(p > 0.99 && p <= 1.0);
    /// # Ok::<(), grovemap::Error>(())
    /// ```
    pub fn probability_in_rotated(
        &self,
        center: Point2,
        half_length_m: f64,
        half_width_m: f64,
        theta_rad: f64,
    ) -> Option<f64> {
        let h = self.bw.hx();
        if self.bw.hy() != h {
            return None;
        }
        if !(center.x.is_finite()
            && center.y.is_finite()
            && theta_rad.is_finite()
            && half_length_m.is_finite()
            && half_width_m.is_finite()
            && half_length_m >= 0.0
            && half_width_m >= 0.0)
        {
            return None;
        }
        let n = self.store.len();
        if n == 0 {
            return Some(0.0);
        }
        let (s, c) = theta_rad.sin_cos();
        let (cx, cy) = self.store.local(center);
        // Half-extents of the bounding box of the rotated rectangle.
        let bx = c.abs() * half_length_m + s.abs() * half_width_m;
        let by = s.abs() * half_length_m + c.abs() * half_width_m;
        let (rx, ry) = self.window_half_widths();
        let ih = 1.0 / h;
        let (l, w) = (half_length_m * ih, half_width_m * ih);
        let mut sum = 0.0;
        self.store.for_each_cell_overlapping(
            cx - bx - rx,
            cx + bx + rx,
            cy - by - ry,
            cy + by + ry,
            |cell| {
                for (x, y) in cell.positions() {
                    let (dx, dy) = (x - cx, y - cy);
                    let a = (c * dx + s * dy) * ih;
                    let b = (-s * dx + c * dy) * ih;
                    let pa = normal_interval(-l - a, l - a);
                    if pa > 0.0 {
                        sum += pa * normal_interval(-w - b, w - b);
                    }
                }
            },
        );
        Some((sum / n as f64).clamp(0.0, 1.0))
    }

    /// [`Kde::probability_in`] summed over every stored observation: its oracle. `O(N)`.
    pub fn probability_exact(&self, rect: &Rect) -> f64 {
        let n = self.store.len();
        if n == 0 {
            return 0.0;
        }
        let (hx, hy) = (self.bw.hx(), self.bw.hy());
        let (a, b) = (rect.min(), rect.max());
        let sum: f64 = self
            .store
            .iter()
            .map(|o| {
                let (x, y) = (o.position.x, o.position.y);
                normal_interval((a.x - x) / hx, (b.x - x) / hx)
                    * normal_interval((a.y - y) / hy, (b.y - y) / hy)
            })
            .sum();
        sum / n as f64
    }
}

/// Accumulates `sum_i exp(-z_i)`, `z_i = kx (x_i - qx)^2 + ky (y_i - qy)^2`,
/// `kx = 1 / (2 hx^2)`, `ky = 1 / (2 hy^2)`, over the records inside the window ellipse
/// (`z <= zmax`; each record outside contributes at most `exp(-zmax)`, which the accuracy bound
/// already allows for).
///
/// Two passes: a branch-free pass over each cell computes every `z` and compacts those inside
/// the window into one buffer shared by all the cells of a query; when the buffer is nearly
/// full, and at the end, a straight loop evaluates `exp(-z)` with four accumulators, which
/// vectorises. About half of the visited records fall outside the ellipse, so this halves the
/// exponentials; sharing the buffer keeps the vector loop long and its tail short. Where the CPU
/// has AVX2 and FMA the exponential pass is the vector [`super::simd`] one (four lanes, relative
/// error below `1e-15`; 3616 -> 3150 instructions per query by callgrind, 355 -> 328 ns best of
/// 50 passes, at C = 10^4, h = 0.3 m); elsewhere [`exp_neg`]. The per-cell hash look-ups and
/// the compaction stay: [`KdeSnapshot`] is the layout for many queries.
pub(super) struct ZBuffer<'b> {
    zmax: f64,
    len: usize,
    acc: [f64; 4],
    buf: &'b mut [f64; ZBUF_LEN],
}

/// Compacted `z` values of one query; a per-thread buffer, so no query pays for zeroing it.
/// A power of two, so that a masked index needs no bounds check.
const ZBUF_LEN: usize = 512;

thread_local! {
    pub(super) static ZBUF: std::cell::RefCell<[f64; ZBUF_LEN]> = const { std::cell::RefCell::new([0.0; ZBUF_LEN]) };
}

impl<'b> ZBuffer<'b> {
    /// Records compacted per pass.
    const BLOCK: usize = 64;
    /// Buffer capacity (leaves room for the 3 padding values).
    const CAP: usize = ZBUF_LEN - Self::BLOCK;

    pub(super) fn new(zmax: f64, buf: &'b mut [f64; ZBUF_LEN]) -> Self {
        Self {
            zmax,
            len: 0,
            acc: [0.0; 4],
            buf,
        }
    }

    #[inline]
    fn add_cell(&mut self, cell: CellView<'_>, qx: f64, qy: f64, (kx, ky): (f64, f64)) {
        for block in cell.recs.chunks(Self::BLOCK) {
            if self.len > Self::CAP - Self::BLOCK {
                self.flush();
            }
            let zmax = self.zmax;
            let buf = &mut *self.buf;
            let mut k = self.len;
            for rec in block {
                let (x, y) = cell.position(rec);
                let dx = x - qx;
                let dy = y - qy;
                let z = kx * dx * dx + ky * dy * dy;
                // k <= CAP < ZBUF_LEN here, so the mask changes nothing but the bounds check.
                buf[k & (ZBUF_LEN - 1)] = z;
                k += usize::from(z <= zmax);
            }
            self.len = k;
        }
    }

    /// [`ZBuffer::add_cell`] over positions in two arrays (structure of arrays).
    #[inline]
    pub(super) fn add_run(
        &mut self,
        xs: &[f64],
        ys: &[f64],
        qx: f64,
        qy: f64,
        (kx, ky): (f64, f64),
    ) {
        for (bx, by) in xs.chunks(Self::BLOCK).zip(ys.chunks(Self::BLOCK)) {
            if self.len > Self::CAP - Self::BLOCK {
                self.flush();
            }
            let zmax = self.zmax;
            let buf = &mut *self.buf;
            let mut k = self.len;
            for (&x, &y) in bx.iter().zip(by) {
                let dx = x - qx;
                let dy = y - qy;
                let z = kx * dx * dx + ky * dy * dy;
                buf[k & (ZBUF_LEN - 1)] = z;
                k += usize::from(z <= zmax);
            }
            self.len = k;
        }
    }

    #[inline(never)]
    fn flush(&mut self) {
        let k = self.len;
        // Pad to a multiple of 4 with z = 745 (exp(-z) clamps to exp(-708) = 3e-308: nothing)
        // so the vector loop needs no scalar tail.
        self.buf[k..k + 3].fill(745.0);
        let z = &self.buf[..k.next_multiple_of(4)];
        #[cfg(target_arch = "x86_64")]
        if let Some(simd) = super::simd::v3() {
            self.acc = super::simd::sum_exp_neg(simd, z, self.acc);
            self.len = 0;
            return;
        }
        let mut acc = self.acc;
        for ch in z.chunks_exact(4) {
            for l in 0..4 {
                acc[l] += exp_neg(ch[l]);
            }
        }
        self.acc = acc;
        self.len = 0;
    }

    pub(super) fn finish(mut self) -> f64 {
        self.total()
    }

    /// The sum of `exp(-z)` over everything added so far.
    pub(super) fn total(&mut self) -> f64 {
        self.flush();
        (self.acc[0] + self.acc[1]) + (self.acc[2] + self.acc[3])
    }
}

/// A query point's coordinates must be finite ([`crate::Error::NonFinite`] naming the axis).
pub(crate) fn check_query(p: Point2) -> Result<()> {
    finite("query x", p.x)?;
    finite("query y", p.y)?;
    Ok(())
}
