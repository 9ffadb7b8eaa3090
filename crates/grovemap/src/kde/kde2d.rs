//! Botev's diffusion KDE in 2-D (`kde2d`): bandwidth selection by the improved Sheather-Jones
//! plug-in chain of Botev, Grotowski and Kroese (*Kernel density estimation via diffusion*,
//! Annals of Statistics 38(5), 2010) and the density on a `n x n` grid, as the reference
//! implementation `kde-diffusion` 1.0.5 (a port of Botev's Matlab `kde2d.m`) computes them.
//!
//! The steps, with the facts of the reference (`shared/notes/kde2d-reference.md`, section 1):
//!
//! 1. **Binning** exactly as `numpy.histogram2d(x, y, bins=n, range=limits)`: edges
//!    `e_k = min + k (max - min) / n` (the last edge is `max` itself), half-open bins except
//!    the last one, which is closed; points outside the limits are dropped but still count in
//!    `N`. `p = H / N`.
//! 2. **DCT**: `a = dctn(p)` (SciPy, type II, `norm=None`, so 4 times the unnormalised
//!    transform of [`grovemap_dct::dct2_2d`]), then row 0 and column 0 halved.
//! 3. **psi**: `psi_ij(t) = (-1)^(i+j) pi^(2(i+j)) sum_k sum_l w_k k^(2j) a_kl^2 w_l l^(2i)`,
//!    `w_k = c_k exp(-pi^2 k^2 t)`, `c_0 = 1`, `c_k = 1/2`; `k` is the x frequency.
//! 4. **Plug-in chain**: for `i + j <= 4`, `psi_ij` is taken at its own time
//!    `t_ij = [C Pi_i Pi_j / (pi N |psi_(i+1)j(t) + psi_i(j+1)(t)|)]^(1/(2+i+j))`,
//!    `C = (1 + 2^-(i+j+1)) / 3`, `Pi_i = 1 3 ... (2i - 1)`; order 5 is taken at `t`.
//! 5. `xi(t) = (2 pi N (psi_02 + psi_20 + 2 psi_11))^(-1/3)`, and the root of
//!    **`F(t) = t - (t - xi(t)) / xi(t)`** (the equation the reference actually solves, not
//!    the paper's `t - xi(t)`) by Brent's method on `[0, 0.1]`, `xtol = 2e-12`,
//!    `rtol = 4 eps` (SciPy's `brentq`, ported step by step).
//! 6. **Bandwidths**: with `D = 4 pi N (psi_11 + sqrt(psi_02 psi_20))` at `t*`,
//!    `t_x = (psi_20^(3/4) / (psi_02^(3/4) D))^(1/3)`, `t_y = (psi_02^(3/4) / (psi_20^(3/4) D))^(1/3)`,
//!    `h_x = sqrt(t_x) (x_max - x_min)`, `h_y = sqrt(t_y) (y_max - y_min)`.
//! 7. **Density**: `a_kl exp(-pi^2 (k^2 t_x + l^2 t_y) / 2)`, row and column 0 doubled back, the
//!    inverse DCT, times `n^2 / (dx dy)`: diffusion with reflecting walls at the limits,
//!    at the cell centres. Negative values (ringing) are kept, as in the reference.
//!
//! The chain evaluates each of its 18 distinct `psi` once per `t` (the reference evaluates 45),
//! in four sweeps over the `n x n` coefficients (one per order, every pair of rows read once
//! for all the `psi` of that order and squared as it is read, pairs split over threads with the
//! `parallel` feature but summed in a fixed order, so results do not depend on the thread
//! count), and each sum runs only over the frequencies whose weight `w_k k^(2j)` is above
//! `1e-24` of the largest one (every term is non-negative, so the dropped tail is below
//! `1e-24 n` of the sum's largest term). The reference's scaling of the coefficients (step 2)
//! is separable, so it rides on the weights and on the density's filter instead of a pass
//! over the array, and Brent's first value `F(0)` is the constant 1 ([`F_AT_ZERO`]), not a
//! sweep. On the committed `kde-diffusion` vectors bandwidths and densities agree to a few ulps.
//!
//! **Series in time.** Near the root, Brent's iterates and their chain times stay within a
//! small interval, and there a sweep is replaced by a Chebyshev series in the diffusion time
//! (`super::psi_expansion`): one projection of the squared spectrum onto the series
//! (`O(n^2 R)`, `R` about 16 to 50 terms per frequency at 1024^2) after which every `psi` at a
//! time in the interval costs `O(R^2)`. A series is built (i) by an order-5 sweep no series
//! covers whose projection costs at most two direct evaluations, over `[t / 1.6, 1.6 t]` (at
//! most two such: the second where Brent's iterates leave the first interval), and (ii) by the
//! first lower-order sweep not covered whose times are all within a factor 1.6 of the same
//! `psi`'s times at the previous `t` (the chain has settled), over both sets of times widened
//! by 1.6 (at most one). A sweep no series covers is made directly. The series keeps
//! every weight and its derivatives to `1e-15` of their largest value on the interval, so a
//! sum differs from the sweep's by a few `1e-15` of the same sum at the interval's start
//! (tested: `t*`, bandwidths and densities equal to `1e-12`; on the bench data and the
//! reference vectors they agree to a few ulps). On 10^5 points at 1024^2 the series answers 24
//! of the 32 sweeps (the eight left are the root's first two iterates, far from `t*`).
//!
//! The counts of step 1 are never a pass of their own over the grid: the points' cells are
//! grouped by row (a counting sort), and the DCT's row pass counts each band of rows into the
//! buffer just before transforming it, while it is in cache
//! ([`grovemap_dct::Dct2d::dct2_filled`]).
//!
//! Memory: one `n x n` buffer ([`GridBuffer`]: counts, then coefficients, then density), on
//! transparent huge pages where the system offers them; while binning, 6 bytes per point for
//! the cells grouped by row; while a series is built about `3 n R` values more. A dropped
//! result's buffer, and the series' three buffers, are kept as spares for the next estimate
//! of the same size (process-wide at most 32 MiB, two 1024^2 grids, the oldest given back
//! first; larger grids are given back at once), which saves the kernel's page faults and
//! zeroing of fresh memory; [`release_grid_spares`] gives the spares back.
//!
//! Cost: `O(N + n^2 log n + (I + R) n^2)` for `I` root iterations swept directly: of the 8
//! after `F(0)` on 10^5 points at 1024^2, two, each on a part of the grid; one series
//! answers the other six.

use std::f64::consts::PI;

use grovemap_dct::GridBuffer;

use super::grid::positions;
use super::kernel::Bandwidth;
use super::psi_expansion::{ExpansionPlan, PsiExpansion};
use crate::error::{Error, Result, finite_points};
use crate::math::{Point2, Rect};
use crate::store::ObservationStore;

/// The fewest points [`kde2d`] accepts. The reference's root bracket fails for most sets of
/// 12 or fewer points and holds for all tested sets of 20 (notes, edge-case table).
pub const KDE2D_MIN_POINTS: usize = 20;

/// The smallest grid side [`kde2d`] accepts.
pub const KDE2D_MIN_N: usize = 8;

/// The largest grid side [`kde2d`] accepts (`n^2 = 2^26` values, 512 MiB of `f64`).
pub const KDE2D_MAX_N: usize = 8192;

/// Brent's method: absolute tolerance (SciPy's default `xtol`).
const XTOL: f64 = 2e-12;
/// Brent's method: relative tolerance (SciPy's default `rtol = 4 eps`).
const RTOL: f64 = 4.0 * f64::EPSILON;
/// Brent's method: iteration cap (SciPy's default `maxiter`).
const MAX_ITER: usize = 100;
/// The root bracket `[0, T_MAX]` of the reference.
const T_MAX: f64 = 0.1;
/// Frequencies whose weight is below this fraction of the largest weight are skipped.
const WEIGHT_CUTOFF: f64 = 1e-24;

/// Botev's default limits `[min - R/4, max + R/4]` per axis, `R = max - min` the data range
/// (the `kde-diffusion` default; some copies of the Matlab use `R/2`).
///
/// Errors: no points, a non-finite coordinate, or zero range along an axis
/// ([`Error::ZeroSpread`]).
///
/// ```
/// use grovemap::kde::botev_limits;
/// use grovemap::Point2;
/// let r = botev_limits(&[Point2::new(0.0, 1.0), Point2::new(4.0, 3.0)])?;
/// assert_eq!((r.min().x, r.max().x, r.min().y, r.max().y), (-1.0, 5.0, 0.5, 3.5));
/// # Ok::<(), grovemap::Error>(())
/// ```
pub fn botev_limits(points: &[Point2]) -> Result<Rect> {
    let b = super::grid::bounding_box(points)?;
    if b.width() <= 0.0 {
        return Err(Error::ZeroSpread { axis: "x" });
    }
    if b.height() <= 0.0 {
        return Err(Error::ZeroSpread { axis: "y" });
    }
    b.expanded(b.width() / 4.0, b.height() / 4.0)
        .ok_or(Error::NonFinite {
            what: "kde2d limits (the points' bounding box grown by a quarter)",
            value: b.width().max(b.height()) * 1.5,
        })
}

/// The result of [`kde2d`]: the selected bandwidth and the density on the `n x n` grid over
/// the limits.
///
/// Cell `(ix, iy)` covers `[x_min + ix dx, x_min + (ix + 1) dx) x [y_min + iy dy, ...)` with
/// `dx = (x_max - x_min) / n`, `dy = (y_max - y_min) / n` (not square in general), and its
/// value is the density at the cell centre, 1/m^2. Values are stored row-major from the
/// origin, index `iy * n + ix` (the transpose of the reference's `density[ix, iy]` layout).
#[derive(Debug, Clone, PartialEq)]
pub struct Kde2dResult {
    n: usize,
    limits: Rect,
    bandwidth: Bandwidth,
    t_star: f64,
    t_x: f64,
    t_y: f64,
    binned: usize,
    total: usize,
    density: GridBuffer,
    computed_n: usize,
}

impl Kde2dResult {
    /// Cells per axis.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Cells per axis of the grid the estimate was computed on: [`Kde2dResult::n`] for
    /// [`kde2d`]; a multiple of it after [`Kde2dResult::coarsened`] or
    /// [`kde2d_cell_means`], whose values are then means over each cell of the computed
    /// grid's values, not densities at the cell centres.
    pub fn computed_n(&self) -> usize {
        self.computed_n
    }

    /// The limits the points were binned in.
    pub fn limits(&self) -> Rect {
        self.limits
    }

    /// The selected bandwidth `(h_x, h_y) = (sqrt(t_x) dx, sqrt(t_y) dy)`, metres, where `dx`,
    /// `dy` are the spans of the limits.
    pub fn bandwidth(&self) -> Bandwidth {
        self.bandwidth
    }

    /// The root `t*` of `F(t) = t - (t - xi(t)) / xi(t)` (unit-square time).
    pub fn t_star(&self) -> f64 {
        self.t_star
    }

    /// The diffusion times `(t_x, t_y)` of the density (unit-square time).
    pub fn diffusion_times(&self) -> (f64, f64) {
        (self.t_x, self.t_y)
    }

    /// How many points fell inside the limits and were binned.
    pub fn points_binned(&self) -> usize {
        self.binned
    }

    /// How many points were given (the `N` of every formula).
    pub fn points_total(&self) -> usize {
        self.total
    }

    /// The cell size `(dx, dy)`, metres.
    pub fn cell_size(&self) -> (f64, f64) {
        (
            self.limits.width() / self.n as f64,
            self.limits.height() / self.n as f64,
        )
    }

    /// The centre of cell `(ix, iy)`: `(x_min + (ix + 1/2) dx, y_min + (iy + 1/2) dy)`.
    pub fn cell_center(&self, ix: usize, iy: usize) -> Point2 {
        let (dx, dy) = self.cell_size();
        let o = self.limits.min();
        Point2::new(o.x + (ix as f64 + 0.5) * dx, o.y + (iy as f64 + 0.5) * dy)
    }

    /// All densities, 1/m^2, row-major from the origin (`iy * n + ix`). They may be slightly
    /// negative where the cosine series rings; they are not clipped.
    pub fn density(&self) -> &[f64] {
        &self.density
    }

    /// The density of cell `(ix, iy)`, or `None` outside the grid.
    pub fn get(&self, ix: usize, iy: usize) -> Option<f64> {
        (ix < self.n && iy < self.n).then(|| self.density[iy * self.n + ix])
    }

    /// The largest density.
    pub fn max_density(&self) -> f64 {
        self.density
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// The densities as a `Vec`, consuming the result (a copy: the result holds them in a
    /// [`GridBuffer`], which dereferences to `[f64]`; prefer [`Kde2dResult::density`]).
    pub fn into_density(self) -> Vec<f64> {
        self.density.to_vec()
    }

    /// The same estimate on `n x n` cells over the same limits, each value the mean of the
    /// `(self.n / n)^2` values of the cells it covers: with the values at the fine cells'
    /// centres this is the midpoint rule for the mean density over the coarse cell,
    /// `(1 / |A|) int_A f`, so the mass `sum f dx dy` is kept exactly (up to rounding).
    /// Bandwidth, diffusion times and counts are unchanged; [`Kde2dResult::computed_n`] keeps
    /// the resolution of the computation.
    ///
    /// Errors: `n` zero or not a divisor of [`Kde2dResult::n`]
    /// ([`Error::InvalidParameter`]).
    ///
    /// ```
    /// use grovemap::kde::{botev_limits, kde2d};
    /// use grovemap::Point2;
    /// let pts: Vec<Point2> = (0..400)
    ///     .map(|i| Point2::new((i % 20) as f64 + 0.3 * ((i * 7) % 5) as f64, (i / 20) as f64))
    ///     .collect();
    /// let fine = kde2d(&pts, 64, botev_limits(&pts)?)?;
    /// let coarse = fine.coarsened(16)?;
    /// let mass = |r: &grovemap::kde::Kde2dResult| {
    ///     let (dx, dy) = r.cell_size();
    ///     r.density().iter().sum::<f64>() * dx * dy
    /// };
    /// assert!((mass(&coarse) - mass(&fine)).abs() < 1e-12);
    /// assert_eq!((coarse.n(), coarse.computed_n()), (16, 64));
    /// # Ok::<(), grovemap::Error>(())
    /// ```
    pub fn coarsened(&self, n: usize) -> Result<Kde2dResult> {
        if n == 0 || !self.n.is_multiple_of(n) {
            return Err(Error::InvalidParameter {
                name: "coarse cells per side",
                value: n as f64,
                expected: "a divisor of the computed grid's cells per side",
            });
        }
        let f = self.n / n;
        let mut density = GridBuffer::zeroed(n * n);
        for (iy, row) in self.density.chunks_exact(self.n).enumerate() {
            let out = &mut density[(iy / f) * n..(iy / f + 1) * n];
            for (o, block) in out.iter_mut().zip(row.chunks_exact(f)) {
                *o += block.iter().sum::<f64>();
            }
        }
        let inv = 1.0 / (f * f) as f64;
        for v in density.iter_mut() {
            *v *= inv;
        }
        Ok(Kde2dResult {
            n,
            limits: self.limits,
            bandwidth: self.bandwidth,
            t_star: self.t_star,
            t_x: self.t_x,
            t_y: self.t_y,
            binned: self.binned,
            total: self.total,
            density,
            computed_n: self.computed_n,
        })
    }
}

/// [`kde2d_cell_means`] refines the grid until a cell's larger side is at most this fraction
/// of the smaller selected bandwidth.
pub const CELL_PER_BANDWIDTH: f64 = 0.5;

/// Botev's kde2d on `limits`, computed on a grid fine enough for the bandwidth it selects and
/// returned as the mean density over each of `n x n` cells ([`Kde2dResult::coarsened`]).
///
/// On a grid whose cells are not much smaller than the bandwidth, the histogram's binning
/// error dominates both the selected bandwidth (the binned data look smoother than the points,
/// so `h` comes out too large) and the map (every point is moved to its cell's centre). This
/// starts at `n`, and while a cell's larger side exceeds [`CELL_PER_BANDWIDTH`] times the
/// smaller of `(h_x, h_y)` it recomputes on the power of two that would satisfy it for the
/// bandwidth just selected (at least twice as fine, at most `max_n`; the bandwidth shrinks as
/// the grid refines, so this may take a few steps, each at least twice the last one's size).
/// It stops at `max_n` even if the criterion is not met: compare
/// [`Kde2dResult::computed_n`] with `max_n` to know. Memory: `8 computed_n^2` bytes (128 MiB at
/// 4096^2); time: about `4/3` of one [`kde2d`] at the final size.
///
/// Errors: those of [`kde2d`]; `max_n` not a power of two in `[n, KDE2D_MAX_N]`.
///
/// ```
/// use grovemap::kde::{botev_limits, kde2d_cell_means};
/// use grovemap::Point2;
/// let pts: Vec<Point2> = (0..400)
///     .map(|i| Point2::new((i % 20) as f64 + 0.3 * ((i * 7) % 5) as f64, (i / 20) as f64))
///     .collect();
/// let r = kde2d_cell_means(&pts, 16, botev_limits(&pts)?, 1024)?;
/// let (dx, _) = r.cell_size();
/// assert_eq!(r.n(), 16);
/// // Computed on a grid whose cells are at most half the bandwidth.
/// assert!(dx * 16.0 / r.computed_n() as f64 <= 0.5 * r.bandwidth().hx().min(r.bandwidth().hy()));
/// # Ok::<(), grovemap::Error>(())
/// ```
pub fn kde2d_cell_means(
    points: &[Point2],
    n: usize,
    limits: Rect,
    max_n: usize,
) -> Result<Kde2dResult> {
    if !(max_n.is_power_of_two() && max_n >= n && max_n <= KDE2D_MAX_N) {
        return Err(Error::InvalidParameter {
            name: "max_n",
            value: max_n as f64,
            expected: "a power of two at least n and at most 8192",
        });
    }
    let mut m = n;
    let mut r = kde2d(points, m, limits)?;
    loop {
        let (dx, dy) = r.cell_size();
        let h = r.bandwidth().hx().min(r.bandwidth().hy());
        let cell = dx.max(dy);
        if cell <= CELL_PER_BANDWIDTH * h || m >= max_n {
            break;
        }
        let want = (m as f64 * cell / (CELL_PER_BANDWIDTH * h)).ceil();
        let next = if want >= max_n as f64 {
            max_n
        } else {
            (want as usize).next_power_of_two().clamp(2 * m, max_n)
        };
        m = next;
        r = kde2d(points, m, limits)?;
    }
    if m == n { Ok(r) } else { r.coarsened(n) }
}

/// Botev's diffusion KDE of `points` on an `n x n` grid over `limits` (the module docs list
/// every formula): selects the bandwidth and returns the density at the cell centres.
///
/// `O(N + n^2 log n + I n^2)` for `I` root iterations (typically 10-15), with a smaller
/// constant on the last term when `t*` is large, thanks to the frequency cut-off.
///
/// fewer than [`KDE2D_MIN_POINTS`] points in total or inside the limits
/// ([`Error::TooFewObservations`]); limits of zero width or height; zero spread of the binned
/// points along an axis ([`Error::ZeroSpread`]); `F` without a sign change on `[0, 0.1]` or
/// a non-finite value on the way ([`Error::BandwidthNotFound`]).
///
/// ```
/// use grovemap::kde::{botev_limits, kde2d};
/// use grovemap::Point2;
/// // 400 points on a slightly irregular lattice.
/// let pts: Vec<Point2> = (0..400)
///     .map(|i| Point2::new((i % 20) as f64 + 0.3 * ((i * 7) % 5) as f64, (i / 20) as f64))
///     .collect();
/// let r = kde2d(&pts, 64, botev_limits(&pts)?)?;
/// assert!(r.bandwidth().hx() > 0.0 && r.max_density() > 0.0);
/// # Ok::<(), grovemap::Error>(())
/// ```
pub fn kde2d(points: &[Point2], n: usize, limits: Rect) -> Result<Kde2dResult> {
    kde2d_with(points, n, limits, Binning::Histogram)
}

/// How [`kde2d_with`] assigns points to the `n x n` cells before the transform.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Binning {
    /// Plain counts, exactly as `numpy.histogram2d` (the reference's choice; see the module
    /// docs). The default.
    #[default]
    Histogram,
    /// Linear (bilinear) binning: each point's unit mass is split over the four nearest cell
    /// centres in proportion to `(1 - u)(1 - v)`, `u (1 - v)`, ... (Wand & Jones 1995,
    /// section D.2). Mass that would fall on a centre beyond the outer half-cells is kept in
    /// the edge cell (the reflecting wall of the diffusion), so the binned mass equals the
    /// number of points inside the limits. Its binning error is `O(delta^2)` rather than
    /// `O(delta)`, which matters when a cell is not much smaller than the bandwidth. Not in
    /// the reference: results differ from `kde-diffusion`.
    Linear,
}

/// [`kde2d`] with a choice of [`Binning`]; `Binning::Histogram` is exactly [`kde2d`].
pub fn kde2d_with(
    points: &[Point2],
    n: usize,
    limits: Rect,
    binning: Binning,
) -> Result<Kde2dResult> {
    estimate(points, n, limits, binning, true).map(|(r, _)| r)
}

/// How the chain of one estimate evaluated its sums (for tests and the bench's notes).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(crate) struct ChainStats {
    /// Sweeps over the coefficients (one per order and time `t`).
    pub sweeps: usize,
    /// Orders answered by a series in time instead of a sweep.
    pub expanded: usize,
    /// Series built.
    pub expansions: usize,
}

/// [`kde2d_with`], with the series in time allowed or not, and how the chain went.
pub(crate) fn estimate(
    points: &[Point2],
    n: usize,
    limits: Rect,
    binning: Binning,
    series: bool,
) -> Result<(Kde2dResult, ChainStats)> {
    if !(n.is_power_of_two() && (KDE2D_MIN_N..=KDE2D_MAX_N).contains(&n)) {
        return Err(Error::InvalidParameter {
            name: "n",
            value: n as f64,
            expected: "a power of two in [8, 8192]",
        });
    }
    finite_points(points)?;
    let total = points.len();
    if total < KDE2D_MIN_POINTS {
        return Err(Error::TooFewObservations {
            what: "kde2d",
            needed: KDE2D_MIN_POINTS,
            got: total,
        });
    }
    let (span_x, span_y) = (limits.width(), limits.height());
    for (name, span) in [("limits width", span_x), ("limits height", span_y)] {
        if !(span > 0.0 && span.is_finite()) {
            return Err(Error::InvalidParameter {
                name,
                value: span,
                expected: "a positive finite span",
            });
        }
    }

    // 1. Histogram, layout [iy * n + ix] (the transpose of the reference's H[ix, iy]): the
    // binned points' cells grouped by row, counted band by band inside the transform.
    let hist = histogram2d(points, n, &limits);
    let binned = hist.binned;
    if binned < KDE2D_MIN_POINTS {
        return Err(Error::TooFewObservations {
            what: "kde2d (points inside the limits)",
            needed: KDE2D_MIN_POINTS,
            got: binned,
        });
    }
    if hist.x_range.0 == hist.x_range.1 {
        return Err(Error::ZeroSpread { axis: "x" });
    }
    if hist.y_range.0 == hist.y_range.1 {
        return Err(Error::ZeroSpread { axis: "y" });
    }

    // 2. DCT.
    let nf = total as f64;
    let mut plan = grovemap_dct::Dct2d::new(n, n);
    let a = match binning {
        Binning::Histogram => spectrum_of(&mut plan, &hist),
        Binning::Linear => spectrum(&mut plan, linear_bins(points, n, &limits)),
    };
    drop(hist);

    // 3.-5. The root of F(t) = t - (t - xi(t)) / xi(t). Every chain evaluation is kept, so
    // the bandwidths at the root (an iterate of Brent's method) cost no further sweep.
    let mut chain = Chain::new(&a, n, nf);
    if !series {
        (chain.top_series, chain.built_for_lower) = (MAX_TOP_SERIES, true);
    }
    let mut seen: Vec<(f64, [[f64; 6]; 6])> = Vec::new();
    let f = |t: f64| {
        if t == 0.0 {
            return F_AT_ZERO;
        }
        let psi = chain.full(t);
        seen.push((t, psi));
        let xi = xi_of(&psi, nf);
        t - (t - xi) / xi
    };
    let t_star = brentq(f, 0.0, T_MAX).map_err(|e| match e {
        // The reference normalises by all N points but bins only those inside the limits; a
        // minority inside makes the equation rootless, so say so.
        Error::BandwidthNotFound { t, .. } if 2 * binned < total => Error::BandwidthNotFound {
            reason: "no root of the fixed-point equation, most likely because most of the points lie outside the limits (kde2d normalises by all of them); widen the limits or pass only the points inside",
            t,
        },
        other => other,
    })?;

    // 6. Bandwidths from psi_02, psi_20, psi_11 at their own times.
    let psi = seen
        .iter()
        .rev()
        .find(|(t, _)| t.to_bits() == t_star.to_bits())
        .map_or_else(|| chain.full(t_star), |(_, psi)| *psi);
    let stats = ChainStats {
        sweeps: chain.sweeps,
        expanded: chain.expanded,
        expansions: chain.expansions.len(),
    };
    drop(chain);
    let (p02, p20, p11) = (psi[0][2], psi[2][0], psi[1][1]);
    let d = 4.0 * PI * nf * (p11 + (p02 * p20).sqrt());
    let t_y = (p02.powf(0.75) / (d * p20.powf(0.75))).powf(1.0 / 3.0);
    let t_x = (p20.powf(0.75) / (d * p02.powf(0.75))).powf(1.0 / 3.0);
    if !(t_x > 0.0 && t_x.is_finite() && t_y > 0.0 && t_y.is_finite()) {
        return Err(Error::BandwidthNotFound {
            reason: "the diffusion times at the root are not positive and finite",
            t: if t_x.is_finite() { t_y } else { t_x },
        });
    }
    let bandwidth = Bandwidth::new(t_x.sqrt() * span_x, t_y.sqrt() * span_y)?;

    // 7. Density: a_lk exp(-pi^2 (k^2 t_x + l^2 t_y) / 2) with row and column 0 doubled back,
    // that is (4 / N) A_lk times the same (the doubling undoes the halving u_l u_k), then the
    // inverse DCT (SciPy's idctn is dct3_2d / n^2), times n^2 / (dx dy) = 1 / (span_x span_y);
    // the constant factors are folded into the x filter, and the filter is applied inside the
    // transform's first pass. The transform of the spectrum `[l * n + k]` is the density laid
    // out `[iy * n + ix]`.
    let scale = 4.0 / nf / (span_x * span_y);
    let ex: Vec<f64> = (0..n)
        .map(|k| (-PI * PI * (k * k) as f64 * t_x / 2.0).exp() * scale)
        .collect();
    let ey: Vec<f64> = (0..n)
        .map(|l| (-PI * PI * (l * l) as f64 * t_y / 2.0).exp())
        .collect();
    let mut density = a;
    plan.dct3_scaled(&mut density, &ey, &ex);
    // The density cannot overflow where `16 n^2 N scale` is finite: every |A_lk| is at most
    // the binned count, the filter at most `scale`, the inverse transform sums `n^2` such
    // terms (its passes' partial sums stay within 4x of that bound), and an FFT without
    // overflow makes no NaN from finite values. Otherwise (absurdly small limits) one
    // branch-free pass checks it; the offending value is looked up only on failure.
    let cannot_overflow = (16.0 * (n * n) as f64 * nf * scale).is_finite();
    debug_assert!(!cannot_overflow || density.iter().all(|v| v.is_finite()));
    if !cannot_overflow && !density.iter().fold(true, |ok, v| ok & v.is_finite()) {
        let bad = density.iter().copied().find(|v| !v.is_finite());
        return Err(Error::NonFinite {
            what: "kde2d density",
            value: bad.unwrap_or(f64::NAN),
        });
    }
    Ok((
        Kde2dResult {
            n,
            limits,
            bandwidth,
            t_star,
            t_x,
            t_y,
            binned,
            total,
            density,
            computed_n: n,
        },
        stats,
    ))
}

/// Gives back to the system the grid buffers that dropped [`Kde2dResult`]s and the series in
/// time left for reuse (see the module docs; at most 32 MiB), and the few transform plans kept
/// for reuse, returning the bytes released.
/// For a program that made a few large estimates and will make no more; the next estimate
/// allocates its buffers afresh.
///
/// ```
/// # use grovemap::{Point2, kde::{botev_limits, kde2d, release_grid_spares}};
/// let pts: Vec<Point2> = (0..400)
///     .map(|i| Point2::new((i % 20) as f64 + 0.1 * (i / 20) as f64, (i / 20) as f64))
///     .collect();
/// drop(kde2d(&pts, 1024, botev_limits(&pts)?)?);
/// assert!(release_grid_spares() <= 32 << 20);
/// # Ok::<(), grovemap::Error>(())
/// ```
pub fn release_grid_spares() -> usize {
    grovemap_dct::release_spares()
}

/// [`kde2d`] over the positions in `store`, with `limits` or, if `None`, Botev's default
/// limits ([`botev_limits`]).
pub fn kde2d_store(
    store: &ObservationStore,
    n: usize,
    limits: Option<Rect>,
) -> Result<Kde2dResult> {
    let pts = positions(store);
    let limits = match limits {
        Some(l) => l,
        None => botev_limits(&pts)?,
    };
    kde2d(&pts, n, limits)
}

/// The histogram of step 1, as the binned points' columns grouped by row (a counting sort):
/// the transform's row pass counts each band of rows just before transforming it
/// ([`spectrum_of`]), so the counts are made in cache and are never a pass over the `n x n`
/// grid of their own, nor is the grid cleared first. Counted straight into the 1024^2 grid
/// (a scattered read and write of 8 MiB per point) after clearing it, 10^5 points took
/// about 1 ms.
struct Histogram {
    n: usize,
    /// Column of every binned point, row by row: row `iy`'s are `cols[start[iy]..start[iy + 1]]`.
    cols: Vec<u16>,
    start: Vec<usize>,
    /// Points counted.
    binned: usize,
    /// Smallest and largest occupied `ix`.
    x_range: (usize, usize),
    /// Smallest and largest occupied `iy`.
    y_range: (usize, usize),
}

impl Histogram {
    /// Adds the counts of rows `first_row ..` to `rows` (whole rows, layout `[iy * n + ix]`).
    fn fill(&self, first_row: usize, rows: &mut [f64]) {
        for (row, iy) in rows.chunks_exact_mut(self.n).zip(first_row..) {
            for &ix in &self.cols[self.start[iy]..self.start[iy + 1]] {
                row[usize::from(ix)] += 1.0;
            }
        }
    }

    /// The counts as a grid, layout `[iy * n + ix]`.
    #[cfg(test)]
    fn dense(&self) -> Vec<f64> {
        let mut g = vec![0.0; self.n * self.n];
        self.fill(0, &mut g);
        g
    }
}

/// Step 2 on the histogram: [`spectrum`] of its counts, each band of rows counted as the
/// transform's row pass reaches it ([`grovemap_dct::Dct2d::dct2_filled`]).
fn spectrum_of(plan: &mut grovemap_dct::Dct2d, hist: &Histogram) -> GridBuffer {
    let mut a = GridBuffer::for_overwrite(hist.n * hist.n);
    plan.dct2_filled(&mut a, &|first_row, rows| hist.fill(first_row, rows));
    a
}

/// Step 2: the unnormalised DCT-II `A` of the counts `[iy * n + ix]`, in place; with that
/// layout `A[l * n + k]` is the x frequency `k`, y frequency `l`. The reference's coefficients
/// are `a = dctn(H / N)` with row and column 0 halved, that is `a_lk = (4 / N) u_l u_k A_lk`
/// with `u_0 = 1/2`, `u_m = 1`: a separable factor, which the chain folds into its weights
/// ([`Chain::new`]) and the density into its filter, so no pass over the array applies it.
fn spectrum(plan: &mut grovemap_dct::Dct2d, counts: GridBuffer) -> GridBuffer {
    let mut a = counts;
    plan.dct2(&mut a);
    a
}

/// `u_m^2` of [`spectrum`]: the square of the reference's halving of row and column 0.
fn half_zero_sq(m: usize) -> f64 {
    if m == 0 { 0.25 } else { 1.0 }
}

/// Counts per bin exactly as `numpy.histogram2d(x, y, bins=n, range=limits)`, grouped by row
/// ([`Histogram`]).
fn histogram2d(points: &[Point2], n: usize, limits: &Rect) -> Histogram {
    debug_assert!(n <= usize::from(u16::MAX) + 1, "columns fit in u16");
    let ex = Edges::new(limits.min().x, limits.max().x, n);
    let ey = Edges::new(limits.min().y, limits.max().y, n);
    // First every point's cell from the uniform spacing, where the guess is provably its numpy
    // bin (a loop without table look-ups or branches, compiled for the CPU's vector
    // instructions: [`GuessCells`]); then the cells are kept in place and counted per row,
    // the rare point not guessed (in the last bin, on an edge up to rounding, outside) taking
    // the exact search; then the counting sort by row.
    let (shift, mask) = (n.trailing_zeros(), n - 1);
    let mut cells = vec![0u32; points.len()];
    grovemap_dct::dispatch(GuessCells {
        ex: &ex,
        ey: &ey,
        shift,
        points,
        cells: &mut cells,
    });
    let mut start = vec![0usize; n + 1];
    let mut kept = 0;
    for i in 0..cells.len() {
        let mut c = cells[i];
        if c == UNGUESSED {
            let p = points[i];
            let (Some(ix), Some(iy)) = (ex.bin_of(p.x), ey.bin_of(p.y)) else {
                continue;
            };
            c = ((iy << shift) | ix) as u32;
        }
        cells[kept] = c;
        kept += 1;
        start[(c >> shift) as usize + 1] += 1;
    }
    cells.truncate(kept);
    let binned = kept;
    let (x_range, y_range) = grovemap_dct::dispatch(CellRanges {
        cells: &cells,
        shift,
    });
    for iy in 0..n {
        start[iy + 1] += start[iy];
    }
    let mut next = start.clone();
    let mut cols = vec![0u16; binned];
    for &c in &cells {
        let iy = (c >> shift) as usize;
        cols[next[iy]] = (c as usize & mask) as u16;
        next[iy] += 1;
    }
    Histogram {
        n,
        cols,
        start,
        binned,
        x_range,
        y_range,
    }
}

/// [`histogram2d`]'s mark of a point whose cell the uniform spacing did not prove.
const UNGUESSED: u32 = u32::MAX;

/// Every point's cell `iy << shift | ix` from [`Guess::guess`] where both axes' guesses are
/// proved, else [`UNGUESSED`] (no cell is: `n <= 2^13`).
struct GuessCells<'a> {
    ex: &'a Edges,
    ey: &'a Edges,
    shift: u32,
    points: &'a [Point2],
    cells: &'a mut [u32],
}

impl pulp::WithSimd for GuessCells<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) {
        // The axes' constants as locals, so that nothing is reloaded per point.
        let (ex, ey, shift) = (self.ex.uniform, self.ey.uniform, self.shift);
        for (p, c) in self.points.iter().zip(self.cells.iter_mut()) {
            let (ix, okx) = ex.guess(p.x);
            let (iy, oky) = ey.guess(p.y);
            *c = if okx & oky {
                (iy << shift) | ix
            } else {
                UNGUESSED
            };
        }
    }
}

/// The smallest and largest `ix` and `iy` of the cells (`(n, 0)` each if there are none).
struct CellRanges<'a> {
    cells: &'a [u32],
    shift: u32,
}

impl pulp::WithSimd for CellRanges<'_> {
    type Output = ((usize, usize), (usize, usize));

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) -> Self::Output {
        let shift = self.shift;
        let mask = (1u32 << shift) - 1;
        let (mut x0, mut x1, mut y0, mut y1) = (u32::MAX, 0, u32::MAX, 0);
        for &c in self.cells {
            let (x, y) = (c & mask, c >> shift);
            (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
        }
        let n = 1usize << shift;
        let range = |lo: u32, hi: u32| {
            if lo > hi {
                (n, 0)
            } else {
                (lo as usize, hi as usize)
            }
        };
        (range(x0, x1), range(y0, y1))
    }
}

/// Linear binning of the points inside `limits` onto the cell centres, layout
/// `[iy * n + ix]` (see [`Binning::Linear`]).
fn linear_bins(points: &[Point2], n: usize, limits: &Rect) -> GridBuffer {
    let (lo, dx, dy) = (
        limits.min(),
        limits.width() / n as f64,
        limits.height() / n as f64,
    );
    let mut bins = GridBuffer::zeroed(n * n);
    let last = (n - 1) as f64;
    // Continuous index relative to the centres, clamped to [0, n - 1]: a clamped point puts
    // all of its mass along that axis on the edge centre.
    let split = |t: f64| -> (usize, usize, f64) {
        let t = t.clamp(0.0, last);
        let i0 = (t.floor() as usize).min(n - 2);
        (i0, i0 + 1, t - i0 as f64)
    };
    for p in points {
        if !limits.contains(*p) {
            continue;
        }
        let (i0, i1, fu) = split((p.x - lo.x) / dx - 0.5);
        let (j0, j1, fv) = split((p.y - lo.y) / dy - 0.5);
        bins[j0 * n + i0] += (1.0 - fu) * (1.0 - fv);
        bins[j0 * n + i1] += fu * (1.0 - fv);
        bins[j1 * n + i0] += (1.0 - fu) * fv;
        bins[j1 * n + i1] += fu * fv;
    }
    bins
}

/// `numpy.linspace(lo, hi, n + 1)`: `lo + k step` with `step = (hi - lo) / n`, last edge `hi`.
fn linspace(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    let step = (hi - lo) / n as f64;
    let mut e: Vec<f64> = (0..=n).map(|k| k as f64 * step + lo).collect();
    e[n] = hi;
    e
}

/// The `n + 1` bin edges of one axis ([`linspace`]) and their uniform spacing, for
/// [`Edges::bin_of`] and [`Guess::guess`].
struct Edges {
    e: Vec<f64>,
    uniform: Guess,
}

/// `2^52`: added to an integer-valued `0 <= k < 2^52`, the sum's low mantissa bits are `k`.
const TWO_52: f64 = 4_503_599_627_370_496.0;

impl Edges {
    fn new(lo: f64, hi: f64, n: usize) -> Self {
        Self {
            e: linspace(lo, hi, n),
            uniform: Guess {
                per_unit: n as f64 / (hi - lo),
                lo,
                step: (hi - lo) / n as f64,
                top: n.saturating_sub(2) as f64,
            },
        }
    }

    /// The bin of `x`: `searchsorted(edges, x, 'right') - 1`, with `x` equal to the last edge
    /// moved into the last bin and anything outside dropped (numpy's `histogramdd`). The
    /// uniform spacing gives a guess (a multiplication, not a search); the exact comparisons
    /// with the edges then decide, so the guess's rounding never moves a point.
    fn bin_of(&self, x: f64) -> Option<usize> {
        let edges = &self.e;
        let n = edges.len() - 1;
        let (lo, hi) = (edges[0], edges[n]);
        if !(x >= lo && x <= hi) {
            return None;
        }
        if x == hi {
            return Some(n - 1);
        }
        let mut k = ((x - lo) * self.uniform.per_unit) as usize;
        k = k.min(n - 1);
        while k > 0 && edges[k] > x {
            k -= 1;
        }
        while k + 1 < n && edges[k + 1] <= x {
            k += 1;
        }
        Some(k)
    }
}

/// An axis's uniform spacing, by value (what [`GuessCells`] keeps in registers).
#[derive(Clone, Copy)]
struct Guess {
    /// `n / (hi - lo)`.
    per_unit: f64,
    /// `lo` and [`linspace`]'s step: edge `k < n` is `k step + lo`, computed as it does.
    lo: f64,
    step: f64,
    /// The largest bin [`Guess::guess`] gives, `n - 2`.
    top: f64,
}

impl Guess {
    /// The bin the uniform spacing gives `x`, clamped to `0..=n - 2` (`n >= 2`), and whether
    /// it is provably [`Edges::bin_of`]'s answer: edges `k` and `k + 1` recomputed exactly as
    /// [`linspace`] makes them (so bit for bit the table's) bracket `x` as `e_k <= x < e_(k+1)`.
    /// Without a table look-up or a data-dependent branch, so a loop over points vectorises;
    /// a `false` (the last bin, whose upper edge is `hi` itself, a rounding at an edge, a point
    /// outside, NaN) is left to [`Edges::bin_of`].
    #[inline(always)]
    fn guess(self, x: f64) -> (u32, bool) {
        // Clamped to `[0, top]`, `top < 2^13` (`max` first, so NaN becomes 0 and fails the
        // test below): the floor's bits above `2^52` are the integer itself (no saturating
        // float-to-integer conversion, which does not vectorise).
        let k = ((x - self.lo) * self.per_unit)
            .max(0.0)
            .min(self.top)
            .floor();
        let below = k * self.step + self.lo;
        let above = (k + 1.0) * self.step + self.lo;
        ((k + TWO_52).to_bits() as u32, below <= x && x < above)
    }
}

/// Rows at least this long are summed on all cores (with the `parallel` feature).
#[cfg(feature = "parallel")]
const PARALLEL_MIN_N: usize = 256;

/// `F(0)`, which the reference's Brent evaluates first: with `t = 0`, `F = 0 - (0 - xi) / xi`
/// is `-(-xi / xi) = 1` exactly in floating point for every finite non-zero `xi(0)`, and
/// `xi(0)` is finite and positive whenever the points spread along both axes (checked before
/// the root search): every `psi` of order 2 is then a positive sum (`(-1)^2 pi^4` times
/// non-negative terms, some of them positive). So the chain is not run at `t = 0` (a full
/// sweep of all four orders, since no weight is cut off at `t = 0`), and Brent's method sees
/// the same value the reference computes.
const F_AT_ZERO: f64 = 1.0;

/// The plug-in chain of step 4 over the unnormalised DCT coefficients `A` of [`spectrum`]
/// (squared as they are read), stored transposed: `A[l * n + k]` for x frequency `k` and y
/// frequency `l`. The reference's `a_lk^2 = (4 / N)^2 u_l^2 u_k^2 A_lk^2` scaling is carried by
/// the weights (`u^2`) and one factor per sum.
struct Chain<'a> {
    a: &'a [f64],
    n: usize,
    nf: f64,
    /// `pow[p][m] = (m^2)^p u_m^2` for `p <= 5`, computed once (`u_m` of [`spectrum`]).
    pow: Vec<Vec<f64>>,
    /// `(4 / N)^2`, the rest of the reference's scaling of the squared coefficients.
    norm: f64,
    /// The sums as series in time over intervals ([`PsiExpansion`]), as they are built.
    expansions: Vec<PsiExpansion>,
    /// Series built by order-5 sweeps (at most [`MAX_TOP_SERIES`]).
    top_series: usize,
    /// Whether a lower order's sweep has built its series (at most one does).
    built_for_lower: bool,
    /// The time at which each `psi_ij` was last taken (`NAN` before), index `[i][j]`.
    last_time: [[f64; 6]; 6],
    /// Sweeps made ([`ChainStats::sweeps`]).
    sweeps: usize,
    /// Orders answered by the expansion ([`ChainStats::expanded`]).
    expanded: usize,
}

/// A series covers its sweep's times widened by this factor each way: on the bench data at
/// 1024^2, `[t / 1.6, 1.6 t]` around the first whole-grid evaluation's `t` holds the root's
/// later iterates (`t* / t` about 0.75) and all their chain times (up to 1.5 `t`). It is
/// also the factor within which a lower order's times count as settled.
const EXPANSION_SPAN: f64 = 1.6;
/// Order-5 sweeps that may build a series: the first one that can afford it, and one more if
/// Brent's method later asks for a time outside every series. Where the root is well inside
/// the first interval (the bench data at 1024^2) the second is never built; where the first
/// interval is far above the root (few points in tight blobs: the test
/// `a_root_outside_the_first_series_gets_a_second`), it replaces whole-grid sweeps (13 to 9
/// there). Over 108 seeded mixtures at 256^2 to 1024^2 the chain's multiply-adds fell 7%
/// (by up to 45% on a set, up by at most 12% on one where the second series was used little).
const MAX_TOP_SERIES: usize = 2;
/// An expansion is built when its projection costs at most this many direct evaluations at
/// the time that asks for it (Brent's method takes four to six more near its root).
const EXPANSION_WORTH: f64 = 2.0;
/// Multiply-adds per coefficient of one direct evaluation on a whole block: the four sweeps'
/// 6 + 5 + 4 + 3 weights and a square each.
const DIRECT_OPS: f64 = 22.0;

/// `w_m = c_m exp(-pi^2 m^2 s)`, `c_0 = 1`, `c_m = 1/2`: the factor of every weight at time `s`.
fn base_weights(n: usize, s: f64) -> Vec<f64> {
    let mut w: Vec<f64> = (0..n).map(|m| PI * PI * (m * m) as f64 * s).collect();
    super::simd::exp_neg_in_place(&mut w);
    for v in w.iter_mut().skip(1) {
        *v *= 0.5;
    }
    w
}

/// `w_m m^(2p)` from the base weights `w` and the powers `pow = m^(2p)`, and how many leading
/// entries are above the cut-off (the rest are skipped).
fn weights(base: &[f64], pow: &[f64]) -> (Vec<f64>, usize) {
    let w: Vec<f64> = base.iter().zip(pow).map(|(b, p)| b * p).collect();
    let max = w.iter().copied().fold(0.0, f64::max);
    let len = w
        .iter()
        .rposition(|&v| v > WEIGHT_CUTOFF * max)
        .map_or(0, |p| p + 1);
    (w, len)
}

impl<'a> Chain<'a> {
    fn new(a: &'a [f64], n: usize, nf: f64) -> Self {
        let pow = (0..=5)
            .map(|p| {
                (0..n)
                    .map(|m| ((m * m) as f64).powi(p) * half_zero_sq(m))
                    .collect()
            })
            .collect();
        let norm = (4.0 / nf) * (4.0 / nf);
        Self {
            a,
            n,
            nf,
            pow,
            norm,
            expansions: Vec::new(),
            top_series: 0,
            built_for_lower: false,
            last_time: [[f64::NAN; 6]; 6],
            sweeps: 0,
            expanded: 0,
        }
    }

    /// How many leading frequencies any sum at time `s` keeps (the largest cut-off over the
    /// powers).
    fn extent(&self, s: f64) -> usize {
        let base = base_weights(self.n, s);
        self.pow
            .iter()
            .map(|p| weights(&base, p).1)
            .max()
            .unwrap_or(0)
    }

    /// Builds a series for a sweep at `times` over `[lo, hi]` if it costs at most
    /// [`EXPANSION_WORTH`] direct evaluations at the smallest of `times`; whether it did.
    fn try_expansion(&mut self, times: &[f64], lo: f64, hi: f64) -> bool {
        let Some(plan) = ExpansionPlan::new(self.extent(lo), lo, hi) else {
            return false;
        };
        let first = times.iter().copied().fold(f64::INFINITY, f64::min);
        let at = self.extent(first) as f64;
        if plan.cost() > EXPANSION_WORTH * DIRECT_OPS * at * at {
            return false;
        }
        let pref: Vec<f64> = (0..self.n)
            .map(|m| if m == 0 { 1.0 } else { 0.5 } * half_zero_sq(m))
            .collect();
        self.expansions.push(plan.build(self.a, self.n, &pref));
        true
    }

    /// Whether some series covers every node's time.
    fn covered(&self, nodes: &[(u32, u32, f64)]) -> Option<&PsiExpansion> {
        self.expansions
            .iter()
            .find(|e| nodes.iter().all(|&(_, _, s)| e.covers(s)))
    }

    /// Builds a series for a sweep that none covers, by the two rules of the module docs: an
    /// order-5 sweep that can afford one builds it around its time `t` (at most
    /// [`MAX_TOP_SERIES`] do); the first lower-order sweep whose times are all within
    /// [`EXPANSION_SPAN`] of the same `psi`'s times in the previous evaluation (the chain has
    /// settled) builds one around both.
    fn prepare_expansion(&mut self, nodes: &[(u32, u32, f64)], top: bool) {
        if nodes.is_empty() || self.covered(nodes).is_some() {
            return;
        }
        let times: Vec<f64> = nodes.iter().map(|&(_, _, s)| s).collect();
        if top {
            if self.top_series < MAX_TOP_SERIES {
                let t = times[0];
                if self.try_expansion(&times, t / EXPANSION_SPAN, t * EXPANSION_SPAN) {
                    self.top_series += 1;
                }
            }
            return;
        }
        if self.built_for_lower {
            return;
        }
        let last = self.last_time;
        let before: Vec<f64> = nodes
            .iter()
            .map(|&(i, j, _)| last[i as usize][j as usize])
            .collect();
        let settled = times
            .iter()
            .zip(&before)
            .all(|(&s, &b)| b.is_finite() && s.max(b) <= EXPANSION_SPAN * s.min(b));
        if !settled {
            return;
        }
        let (lo, hi) = times
            .iter()
            .chain(&before)
            .fold((f64::INFINITY, 0.0f64), |(lo, hi), &s| {
                (lo.min(s), hi.max(s))
            });
        self.built_for_lower = self.try_expansion(&times, lo / EXPANSION_SPAN, hi * EXPANSION_SPAN);
    }

    /// `psi_ij(s)` for each node from a series that covers every node's time, if any.
    fn expanded(&self, nodes: &[(u32, u32, f64)]) -> Option<Vec<f64>> {
        let e = self.covered(nodes)?;
        // psi = (-1)^(i+j) pi^(2(i+j)) norm S_ij and the derivative is (-pi^2)^(i+j) S_ij.
        Some(
            e.derivatives(nodes)
                .into_iter()
                .map(|d| self.norm * d)
                .collect(),
        )
    }

    /// `f(l, [row l, row l + 1])` for `l = 0, 2, 4, ...` below `rows` (the first `rows` rows of
    /// `a`, each truncated to `cols`; a lone last row is paired with zeros), collected in order
    /// (on all cores for large grids; the values do not depend on the split, which is by pairs).
    fn per_pair<T: Send>(
        &self,
        rows: usize,
        cols: usize,
        f: impl Fn(usize, [&[f64]; 2]) -> T + Sync,
    ) -> Vec<T> {
        let n = self.n;
        let zeros = vec![0.0; cols];
        let row = |l: usize| -> &[f64] {
            if l < rows {
                &self.a[l * n..l * n + cols]
            } else {
                &zeros
            }
        };
        let pair = |p: usize| f(2 * p, [row(2 * p), row(2 * p + 1)]);
        let pairs = rows.div_ceil(2);
        #[cfg(feature = "parallel")]
        if n >= PARALLEL_MIN_N && rayon::current_num_threads() > 1 {
            use rayon::prelude::*;
            return (0..pairs)
                .into_par_iter()
                .with_min_len(16)
                .map(pair)
                .collect();
        }
        (0..pairs).map(pair).collect()
    }

    /// `psi_ij(s)` by the double sum of step 3 (no chain), over the frequencies whose
    /// weights are above the cut-off.
    #[cfg(test)]
    fn raw(&self, i: u32, j: u32, s: f64) -> f64 {
        self.swept(&[(i, j, s)])[0]
    }

    /// `psi_ij(s)` for each `(i, j, s)` of `nodes` in one sweep over `a`: each row is read
    /// once for all of them (the sweep is bound by the arithmetic, not by memory). Every
    /// node sums its rows in row order, so the result does not depend on `nodes` or threads.
    fn raw_many(&mut self, nodes: &[(u32, u32, f64)], top: bool) -> Vec<f64> {
        assert!(nodes.len() <= MAX_BATCH, "at most six psi per sweep");
        self.prepare_expansion(nodes, top);
        for &(i, j, s) in nodes {
            self.last_time[i as usize][j as usize] = s;
        }
        if let Some(v) = self.expanded(nodes) {
            self.expanded += 1;
            return v;
        }
        self.sweeps += 1;
        self.swept(nodes)
    }

    /// [`Chain::raw_many`] by a sweep over the coefficients.
    fn swept(&self, nodes: &[(u32, u32, f64)]) -> Vec<f64> {
        struct Node {
            wy: Vec<f64>, // x frequency k carries k^(2j)
            kx: usize,
            wx: Vec<f64>, // y frequency l carries l^(2i)
            ly: usize,
        }
        // The exponentials once per distinct time (order 5 shares one, and each node's two
        // axes share theirs).
        let mut bases: Vec<(f64, Vec<f64>)> = Vec::with_capacity(nodes.len());
        let ws: Vec<Node> = nodes
            .iter()
            .map(|&(i, j, s)| {
                let at = match bases.iter().position(|(t, _)| t.to_bits() == s.to_bits()) {
                    Some(at) => at,
                    None => {
                        bases.push((s, base_weights(self.n, s)));
                        bases.len() - 1
                    }
                };
                let base = &bases[at].1;
                let (wy, kx) = weights(base, &self.pow[j as usize]);
                let (wx, ly) = weights(base, &self.pow[i as usize]);
                Node { wy, kx, wx, ly }
            })
            .collect();
        // Every node sums over the batch's largest cut-off block: the extra terms are below
        // the cut-off, and one shared length lets one load of `a` serve every node.
        let rows = ws.iter().map(|w| w.ly).max().unwrap_or(0);
        let cols = ws.iter().map(|w| w.kx).max().unwrap_or(0);
        let wys: Vec<&[f64]> = ws.iter().map(|w| &w.wy[..cols]).collect();
        let per = self.per_pair(rows, cols, |l, pair| {
            let mut out = [[0.0f64; MAX_BATCH]; 2];
            grovemap_dct::weighted_square_dots(pair, &wys, &mut out);
            let mut sum = [0.0f64; MAX_BATCH];
            for (m, w) in ws.iter().enumerate() {
                let second = if l + 1 < rows {
                    out[1][m] * w.wx[l + 1]
                } else {
                    0.0
                };
                sum[m] = out[0][m] * w.wx[l] + second;
            }
            sum
        });
        nodes
            .iter()
            .enumerate()
            .map(|(m, &(i, j, _))| {
                sign_pi(i + j) * self.norm * per.iter().map(|r| r[m]).sum::<f64>()
            })
            .collect()
    }

    /// The chain values `psi_ij` at outer time `t` for every `2 <= i + j <= 5` (index
    /// `[i][j]`): order 5 at `t`, lower orders at their own times `t_ij`. One sweep over
    /// `a` per order.
    fn full(&mut self, t: f64) -> [[f64; 6]; 6] {
        let mut psi = [[0.0; 6]; 6];
        let top: Vec<(u32, u32, f64)> = (0..=5).map(|i| (i, 5 - i, t)).collect();
        for (&(i, j, _), v) in top.iter().zip(self.raw_many(&top, true)) {
            psi[i as usize][j as usize] = v;
        }
        for order in (2..=4u32).rev() {
            let nodes: Vec<(u32, u32, f64)> = (0..=order)
                .map(|i| {
                    let j = order - i;
                    let (iu, ju) = (i as usize, j as usize);
                    let sigma = (psi[iu + 1][ju] + psi[iu][ju + 1]).abs();
                    let c = (1.0 + 0.5f64.powi((order + 1) as i32)) / 3.0;
                    let t_ij = (c * double_factorial(i) * double_factorial(j)
                        / (PI * self.nf * sigma))
                        .powf(1.0 / (2 + order) as f64);
                    (i, j, t_ij)
                })
                .collect();
            for (&(i, j, _), v) in nodes.iter().zip(self.raw_many(&nodes, false)) {
                psi[i as usize][j as usize] = v;
            }
        }
        psi
    }
}

/// `xi(t) = (2 pi N (psi_02 + psi_20 + 2 psi_11))^(-1/3)` from the chain values at `t`.
fn xi_of(psi: &[[f64; 6]; 6], nf: f64) -> f64 {
    let sum = psi[0][2] + psi[2][0] + 2.0 * psi[1][1];
    (2.0 * PI * nf * sum).powf(-1.0 / 3.0)
}

/// The most `psi` one sweep evaluates (the six of order 5).
const MAX_BATCH: usize = grovemap_dct::MAX_DOTS;

/// `(-1)^m pi^(2m)`.
fn sign_pi(m: u32) -> f64 {
    let sign = if m.is_multiple_of(2) { 1.0 } else { -1.0 };
    sign * PI.powi(2 * m as i32)
}

/// `Pi_i = 1 3 5 ... (2i - 1)`, `Pi_0 = 1`.
fn double_factorial(i: u32) -> f64 {
    (1..=i).map(|m| (2 * m - 1) as f64).product()
}

/// SciPy's `brentq` (`scipy/optimize/Zeros/brentq.c`) on `[xa, xb]` with `xtol = 2e-12`,
/// `rtol = 4 eps`, at most 100 iterations, step for step, so that it stops at the same
/// iterate as the reference.
fn brentq(mut f: impl FnMut(f64) -> f64, xa: f64, xb: f64) -> Result<f64> {
    let mut checked = |t: f64| -> Result<f64> {
        let v = f(t);
        if v.is_finite() {
            Ok(v)
        } else {
            Err(Error::BandwidthNotFound {
                reason: "F(t) is not finite",
                t,
            })
        }
    };
    let (mut xpre, mut xcur) = (xa, xb);
    let (mut xblk, mut fblk, mut spre, mut scur) = (0.0, 0.0, 0.0, 0.0);
    let mut fpre = checked(xpre)?;
    let mut fcur = checked(xcur)?;
    if fpre == 0.0 {
        return Ok(xpre);
    }
    if fcur == 0.0 {
        return Ok(xcur);
    }
    if fpre.is_sign_negative() == fcur.is_sign_negative() {
        return Err(Error::BandwidthNotFound {
            reason: "F(t) = t - (t - xi(t)) / xi(t) has no sign change on [0, 0.1]",
            t: xb,
        });
    }
    for _ in 0..MAX_ITER {
        if fpre != 0.0 && fcur != 0.0 && fpre.is_sign_negative() != fcur.is_sign_negative() {
            xblk = xpre;
            fblk = fpre;
            spre = xcur - xpre;
            scur = spre;
        }
        if fblk.abs() < fcur.abs() {
            xpre = xcur;
            xcur = xblk;
            xblk = xpre;
            fpre = fcur;
            fcur = fblk;
            fblk = fpre;
        }
        let delta = (XTOL + RTOL * xcur.abs()) / 2.0;
        let sbis = (xblk - xcur) / 2.0;
        if fcur == 0.0 || sbis.abs() < delta {
            return Ok(xcur);
        }
        if spre.abs() > delta && fcur.abs() < fpre.abs() {
            let stry = if xpre == xblk {
                // interpolate
                -fcur * (xcur - xpre) / (fcur - fpre)
            } else {
                // extrapolate
                let dpre = (fpre - fcur) / (xpre - xcur);
                let dblk = (fblk - fcur) / (xblk - xcur);
                -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre))
            };
            if 2.0 * stry.abs() < spre.abs().min(3.0 * sbis.abs() - delta) {
                spre = scur;
                scur = stry;
            } else {
                spre = sbis;
                scur = sbis;
            }
        } else {
            spre = sbis;
            scur = sbis;
        }
        xpre = xcur;
        fpre = fcur;
        if scur.abs() > delta {
            xcur += scur;
        } else {
            xcur += if sbis > 0.0 { delta } else { -delta };
        }
        fcur = checked(xcur)?;
    }
    Err(Error::BandwidthNotFound {
        reason: "Brent's method did not converge in 100 iterations",
        t: xcur,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bins_follow_numpy_half_open_with_closed_last_bin() {
        let e = Edges::new(0.0, 4.0, 4);
        assert_eq!(e.e, vec![0.0, 1.0, 2.0, 3.0, 4.0]);
        assert_eq!(e.bin_of(0.0), Some(0));
        assert_eq!(e.bin_of(0.999), Some(0));
        assert_eq!(e.bin_of(1.0), Some(1));
        assert_eq!(e.bin_of(3.0), Some(3));
        assert_eq!(e.bin_of(4.0), Some(3));
        assert_eq!(e.bin_of(4.000_001), None);
        assert_eq!(e.bin_of(-1e-300), None);
        // Edges that are not exactly representable: the comparison is against the edges.
        let e = Edges::new(-0.3, 0.7, 10);
        for k in 0..10 {
            assert_eq!(e.bin_of(e.e[k]), Some(k));
            // Just below an edge belongs to the bin before it.
            if k > 0 {
                assert_eq!(e.bin_of(e.e[k].next_down()), Some(k - 1));
            }
        }
    }

    #[test]
    fn the_guessed_bins_are_the_searched_bins() {
        // Edges that are not exactly representable, and points on them, next to them, in the
        // last bin, on the upper limit and outside: the histogram (guess first) must count
        // every point where the exact search puts it.
        let limits = Rect::new(Point2::new(-0.3, 1.1), Point2::new(0.7, 2.9)).unwrap();
        let n = 16;
        let (ex, ey) = (Edges::new(-0.3, 0.7, n), Edges::new(1.1, 2.9, n));
        let mut xs: Vec<f64> = Vec::new();
        let mut ys: Vec<f64> = Vec::new();
        for k in 0..=n {
            for (v, out) in [(ex.e[k], &mut xs), (ey.e[k], &mut ys)] {
                out.extend([v, v.next_down(), v.next_up()]);
            }
        }
        xs.extend([-0.31, 0.71, 0.123_456]);
        ys.extend([1.09, 2.91, 2.0]);
        let points: Vec<Point2> = xs
            .iter()
            .flat_map(|&x| ys.iter().map(move |&y| Point2::new(x, y)))
            .collect();
        let h = histogram2d(&points, n, &limits);
        let mut want = vec![0.0; n * n];
        let mut binned = 0;
        for p in &points {
            if let (Some(ix), Some(iy)) = (ex.bin_of(p.x), ey.bin_of(p.y)) {
                want[iy * n + ix] += 1.0;
                binned += 1;
            }
        }
        assert_eq!(h.dense(), want);
        assert_eq!(h.binned, binned);
        assert_eq!((h.x_range, h.y_range), ((0, n - 1), (0, n - 1)));
        // More points than one block of the binning loop, all guessed.
        let many: Vec<Point2> = (0..5000)
            .map(|i| {
                Point2::new(
                    -0.3 + (i % 97) as f64 / 97.0,
                    1.1 + 1.8 * (i % 89) as f64 / 89.0,
                )
            })
            .collect();
        let h = histogram2d(&many, n, &limits);
        let mut want = vec![0.0; n * n];
        for p in &many {
            if let (Some(ix), Some(iy)) = (ex.bin_of(p.x), ey.bin_of(p.y)) {
                want[iy * n + ix] += 1.0;
            }
        }
        assert_eq!(h.dense(), want);
    }

    #[test]
    fn brentq_finds_roots_to_tolerance() {
        let r = brentq(|t| t * t - 2e-3, 0.0, 0.1).unwrap();
        assert!((r - 2e-3f64.sqrt()).abs() < 4e-12);
        assert!(brentq(|t| t + 1.0, 0.0, 0.1).is_err());
        assert!(brentq(|_| f64::NAN, 0.0, 0.1).is_err());
    }

    #[test]
    fn truncated_psi_matches_the_full_double_sum() {
        let n = 32;
        let a: Vec<f64> = (0..n * n)
            .map(|i| (((i as f64) * 0.754_877_666).fract() - 0.4) / (1 + i / n + i % n) as f64)
            .collect();
        let chain = Chain::new(&a, n, 500.0);
        // The reference's coefficient: (4 / N) u_l u_k A_lk, squared.
        let scaled_sq = |l: usize, k: usize| {
            let u = |m: usize| if m == 0 { 0.5 } else { 1.0 };
            let v = 4.0 / 500.0 * u(l) * u(k) * a[l * n + k];
            v * v
        };
        for &(i, j) in &[(0u32, 2u32), (1, 1), (2, 0), (3, 2), (0, 5), (4, 1), (5, 0)] {
            for &s in &[0.0, 1e-4, 1e-3, 0.05] {
                let mut full = 0.0;
                for k in 0..n {
                    for l in 0..n {
                        let (kf, lf) = ((k * k) as f64, (l * l) as f64);
                        let ck = if k == 0 { 1.0 } else { 0.5 };
                        let cl = if l == 0 { 1.0 } else { 0.5 };
                        full += ck
                            * (-PI * PI * kf * s).exp()
                            * kf.powi(j as i32)
                            * scaled_sq(l, k)
                            * cl
                            * (-PI * PI * lf * s).exp()
                            * lf.powi(i as i32);
                    }
                }
                let sign = if (i + j).is_multiple_of(2) { 1.0 } else { -1.0 };
                full *= sign * PI.powi(2 * (i + j) as i32);
                let got = chain.raw(i, j, s);
                assert!(
                    (got - full).abs() <= 1e-13 * full.abs(),
                    "{i}{j} {s}: {got} {full}"
                );
            }
        }
    }

    fn lattice(m: usize) -> Vec<Point2> {
        (0..m * m)
            .map(|i| {
                let jitter = ((i as f64) * 0.618_033_988_75).fract();
                Point2::new((i % m) as f64 + jitter, (i / m) as f64 + 0.5 * jitter)
            })
            .collect()
    }

    #[test]
    fn degenerate_inputs_are_typed_errors() {
        let lim = Rect::new(Point2::new(-1.0, -1.0), Point2::new(11.0, 11.0)).unwrap();
        let pts = lattice(10);
        assert!(matches!(
            kde2d(&pts, 100, lim),
            Err(Error::InvalidParameter { name: "n", .. })
        ));
        assert!(matches!(
            kde2d(&pts[..5], 64, lim),
            Err(Error::TooFewObservations { got: 5, .. })
        ));
        let same = vec![Point2::new(3.0, 4.0); 100];
        assert!(matches!(
            botev_limits(&same),
            Err(Error::ZeroSpread { axis: "x" })
        ));
        assert!(matches!(
            kde2d(&same, 64, lim),
            Err(Error::ZeroSpread { axis: "x" })
        ));
        let line: Vec<Point2> = (0..100).map(|i| Point2::new(i as f64 * 0.1, 2.0)).collect();
        assert!(matches!(
            kde2d(&line, 64, lim),
            Err(Error::ZeroSpread { axis: "y" })
        ));
        let far = Rect::new(Point2::new(100.0, 100.0), Point2::new(101.0, 101.0)).unwrap();
        assert!(matches!(
            kde2d(&pts, 64, far),
            Err(Error::TooFewObservations { got: 0, .. })
        ));
        let flat = Rect::new(Point2::new(0.0, 0.0), Point2::new(0.0, 1.0)).unwrap();
        assert!(matches!(
            kde2d(&pts, 64, flat),
            Err(Error::InvalidParameter { .. })
        ));
        let mut nan = pts.clone();
        nan[3].x = f64::NAN;
        assert!(matches!(kde2d(&nan, 64, lim), Err(Error::NonFinite { .. })));
    }

    #[test]
    fn limits_too_small_for_the_density_scale_fail_typed_not_nan() {
        // Spans of 1.2e-159: their product is subnormal and the density's scale would
        // overflow; the selected bandwidth is far below a micrometre, which
        // `Bandwidth::new` refuses before that (a typed error either way).
        let k = 1e-160;
        let pts: Vec<Point2> = lattice(10)
            .into_iter()
            .map(|p| Point2::new(p.x * k, p.y * k))
            .collect();
        let lim = Rect::new(Point2::new(-k, -k), Point2::new(11.0 * k, 11.0 * k)).unwrap();
        let r = kde2d(&pts, 64, lim);
        assert!(
            matches!(
                r,
                Err(Error::NonFinite {
                    what: "kde2d density",
                    ..
                }) | Err(Error::InvalidParameter {
                    name: "bandwidth hx",
                    ..
                })
            ),
            "{r:?}"
        );
        // The same lattice at a sane scale passes.
        let lim = Rect::new(Point2::new(-1.0, -1.0), Point2::new(11.0, 11.0)).unwrap();
        let r = kde2d(&lattice(10), 64, lim).unwrap();
        assert!(r.density().iter().all(|v| v.is_finite()));
    }

    #[test]
    fn limits_that_leave_most_points_out_say_so_when_no_root_is_found() {
        // 10 x 10 lattice points inside the limits, 900 far outside them.
        let mut pts = lattice(10);
        pts.extend((0..900).map(|i| Point2::new(1000.0 + i as f64, 1000.0)));
        let lim = Rect::new(Point2::new(-1.0, -1.0), Point2::new(11.0, 11.0)).unwrap();
        match kde2d(&pts, 64, lim) {
            Err(Error::BandwidthNotFound { reason, .. }) => {
                assert!(reason.contains("outside the limits"), "{reason}");
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn small_sets_either_succeed_without_nan_or_fail_typed() {
        for m in 20..40 {
            let pts: Vec<Point2> = (0..m)
                .map(|i| {
                    let u = ((i as f64) * 0.618_033_988_75).fract();
                    let v = ((i as f64) * 0.754_877_666_25).fract();
                    Point2::new(u * 3.0, v * 2.0)
                })
                .collect();
            match kde2d(&pts, 64, botev_limits(&pts).unwrap()) {
                Ok(r) => {
                    assert!(r.density().iter().all(|v| v.is_finite()));
                    assert!(r.bandwidth().hx() > 0.0);
                }
                Err(e) => assert!(matches!(e, Error::BandwidthNotFound { .. }), "{e}"),
            }
        }
    }

    #[test]
    fn linear_binning_keeps_the_mass_and_stays_close_to_the_histogram() {
        let pts = lattice(40);
        let lim = Rect::new(Point2::new(-2.0, -2.0), Point2::new(45.0, 25.0)).unwrap();
        let h = kde2d(&pts, 256, lim).unwrap();
        let l = kde2d_with(&pts, 256, lim, Binning::Linear).unwrap();
        let (dx, dy) = l.cell_size();
        let mass: f64 = l.density().iter().sum::<f64>() * dx * dy;
        let expect = l.points_binned() as f64 / l.points_total() as f64;
        assert!(
            expect < 1.0 && (mass - expect).abs() < 1e-10,
            "{mass} vs {expect}"
        );
        let rel = (l.bandwidth().hx() - h.bandwidth().hx()).abs() / h.bandwidth().hx();
        assert!(
            rel < 0.2,
            "linear {:?} vs histogram {:?}",
            l.bandwidth(),
            h.bandwidth()
        );
        assert_eq!(kde2d_with(&pts, 256, lim, Binning::Histogram).unwrap(), h);
    }

    #[test]
    fn store_conveniences_match_the_point_versions() {
        use crate::kde::{GridKde, GridSpec};
        use crate::store::Observation;
        let mut store = ObservationStore::builder().build().unwrap();
        for p in lattice(25) {
            store.insert(Observation::new(p.x, p.y, 0.0)).unwrap();
        }
        let pts = positions(&store);
        let r = kde2d_store(&store, 64, None).unwrap();
        assert_eq!(r, kde2d(&pts, 64, botev_limits(&pts).unwrap()).unwrap());
        let spec = GridSpec::fit_store(&store, 0.5, 1.0).unwrap();
        let est = GridKde::new(r.bandwidth());
        assert_eq!(
            est.evaluate_store(&store, &spec).unwrap(),
            est.evaluate(&pts, &spec).unwrap()
        );
    }

    #[test]
    fn the_chain_at_zero_gives_exactly_f_at_zero() {
        use rand::{RngExt as _, SeedableRng as _};
        let mut rng = crate::rng::Xoshiro256PlusPlus::seed_from_u64(7);
        let clusters: Vec<Point2> = (0..3000)
            .map(|i| {
                let c = (i % 5) as f64 * 7.0;
                Point2::new(c + rng.random::<f64>(), c * 0.5 + rng.random::<f64>() * 3.0)
            })
            .collect();
        let two_bins = vec![Point2::new(0.0, 0.0), Point2::new(1.0, 1.0)]
            .into_iter()
            .cycle()
            .take(40)
            .collect::<Vec<_>>();
        for (pts, n) in [(lattice(30), 64), (clusters, 256), (two_bins, 16)] {
            let lim = botev_limits(&pts).unwrap();
            let hist = histogram2d(&pts, n, &lim);
            let nf = pts.len() as f64;
            let mut plan = grovemap_dct::Dct2d::new(n, n);
            let a = spectrum_of(&mut plan, &hist);
            let psi = Chain::new(&a, n, nf).full(0.0);
            let xi = xi_of(&psi, nf);
            let t = 0.0;
            assert_eq!(t - (t - xi) / xi, F_AT_ZERO, "xi(0) = {xi}");
        }
    }

    #[cfg(feature = "parallel")]
    #[test]
    fn results_do_not_depend_on_the_thread_count() {
        let pts: Vec<Point2> = lattice(40)
            .into_iter()
            .enumerate()
            .map(|(i, p)| Point2::new(p.x + (i % 7) as f64 * 0.013, p.y * 1.3))
            .collect();
        let lim = botev_limits(&pts).unwrap();
        let run = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| kde2d(&pts, 512, lim).unwrap())
        };
        let (one, two) = (run(1), run(2));
        assert_eq!(one.t_star().to_bits(), two.t_star().to_bits());
        assert_eq!(one.density(), two.density());
    }

    #[test]
    fn density_integrates_to_the_binned_fraction() {
        let pts = lattice(30);
        let lim = Rect::new(Point2::new(-2.0, -2.0), Point2::new(25.0, 20.0)).unwrap();
        let r = kde2d(&pts, 128, lim).unwrap();
        let (dx, dy) = r.cell_size();
        let mass: f64 = r.density().iter().sum::<f64>() * dx * dy;
        let expect = r.points_binned() as f64 / r.points_total() as f64;
        assert!((mass - expect).abs() < 1e-10, "{mass} vs {expect}");
        assert_eq!(r.points_total(), 900);
    }

    /// `count` points from 30 Gaussian blobs (sd 0.3-1.0 m) over 60 m x 50 m, like the bench.
    fn blobs(count: usize, seed: u64) -> Vec<Point2> {
        mixture(count, 30, (0.3, 1.0), seed)
    }

    /// `count` points from `k` Gaussian blobs over 60 m x 50 m, standard deviations drawn
    /// from `sd` (m).
    fn mixture(count: usize, k: usize, sd: (f64, f64), seed: u64) -> Vec<Point2> {
        use rand::{RngExt as _, SeedableRng as _};
        use rand_distr::{Distribution as _, Normal};
        let mut rng = crate::rng::Xoshiro256PlusPlus::seed_from_u64(seed);
        let centres: Vec<(f64, f64, f64)> = (0..k)
            .map(|_| {
                (
                    rng.random_range(0.0..60.0),
                    rng.random_range(0.0..50.0),
                    rng.random_range(sd.0..sd.1),
                )
            })
            .collect();
        (0..count)
            .map(|_| {
                let (cx, cy, sd) = centres[rng.random_range(0..centres.len())];
                let nrm = Normal::new(0.0, sd).unwrap_or_else(|_| unreachable!());
                Point2::new(cx + nrm.sample(&mut rng), cy + nrm.sample(&mut rng))
            })
            .collect()
    }

    #[test]
    fn the_series_in_time_agrees_with_the_sweeps() {
        for (count, n) in [(20_000, 256), (50_000, 512)] {
            let pts = blobs(count, 11);
            let lim = botev_limits(&pts).unwrap();
            let (fast, stats) = estimate(&pts, n, lim, Binning::Histogram, true).unwrap();
            let (slow, plain) = estimate(&pts, n, lim, Binning::Histogram, false).unwrap();
            // The series answered most of the root's evaluations, once built.
            assert_eq!(stats.expansions, 1, "{n}: {stats:?}");
            assert!(stats.expanded >= 12 && stats.sweeps <= 12, "{n}: {stats:?}");
            assert_eq!((plain.expanded, plain.expansions), (0, 0));
            assert!(
                plain.sweeps >= stats.sweeps + stats.expanded - 1,
                "{plain:?}"
            );
            agree_to_1e12(&fast, &slow, n);
        }
    }

    /// `t*`, the bandwidths and the density of a series-answered estimate equal to `1e-12`
    /// (relative; the density relative to its maximum) to those of the sweeps alone.
    fn agree_to_1e12(fast: &Kde2dResult, slow: &Kde2dResult, n: usize) {
        let rel = |a: f64, b: f64| (a / b - 1.0).abs();
        assert!(rel(fast.t_star(), slow.t_star()) < 1e-12, "{n}: t*");
        let (f, s) = (fast.bandwidth(), slow.bandwidth());
        assert!(rel(f.hx(), s.hx()) < 1e-12, "{n}: hx");
        assert!(rel(f.hy(), s.hy()) < 1e-12, "{n}: hy");
        let worst = fast
            .density()
            .iter()
            .zip(slow.density())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-12 * slow.max_density(), "{n}: density {worst:e}");
    }

    /// The points, grid size and limits of a committed kde-diffusion reference case.
    fn reference_case(name: &str) -> (Vec<Point2>, usize, Rect) {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/data/kde2d")
            .join(format!("{name}.txt"));
        let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
        let mut lines = text.lines().filter(|l| !l.starts_with('#'));
        let (mut n, mut limits, mut pts) = (0, None, Vec::new());
        let nums = |l: &str| -> Vec<f64> {
            l.split_whitespace()
                .skip(1)
                .map(|v| v.parse().unwrap_or(f64::NAN))
                .collect()
        };
        while let Some(l) = lines.next() {
            match l.split_whitespace().next() {
                Some("n") => n = nums(l)[0] as usize,
                Some("limits") => {
                    let v = nums(l);
                    limits = Rect::new(Point2::new(v[0], v[2]), Point2::new(v[1], v[3]));
                }
                Some("points") => {
                    for _ in 0..nums(l)[0] as usize {
                        let v: Vec<f64> = lines
                            .next()
                            .unwrap_or_default()
                            .split_whitespace()
                            .map(|x| x.parse().unwrap_or(f64::NAN))
                            .collect();
                        pts.push(Point2::new(v[0], v[1]));
                    }
                }
                _ => {}
            }
        }
        (
            pts,
            n,
            limits.unwrap_or_else(|| panic!("{name}: no limits")),
        )
    }

    #[test]
    fn the_reference_cases_at_512_and_1024_take_the_series() {
        // `tests/kde2d_reference.rs` checks these cases against kde-diffusion; this checks
        // that the series in time answered part of their chains, so that path is the one
        // checked against the independent implementation at the sizes of the speed goal.
        for name in ["multimodal_8000_n512", "multimodal_8000_n1024"] {
            let (pts, n, lim) = reference_case(name);
            assert!(n >= 512 && pts.len() >= 1000, "{name}");
            let (_, stats) = estimate(&pts, n, lim, Binning::Histogram, true).unwrap();
            assert!(
                stats.expansions >= 1 && stats.expanded >= 1,
                "{name}: {stats:?}"
            );
        }
    }

    #[test]
    fn a_root_outside_the_first_series_gets_a_second() {
        // 2000 points in three tight blobs: Brent's iterate that builds the first order-5
        // series lands far above the root (t* = 5.8e-7), so a second order-5 series is built
        // where the iterates go on; with one allowed this set took 13 sweeps.
        let pts = mixture(2000, 3, (0.05, 0.2), 0);
        let lim = botev_limits(&pts).unwrap();
        let (fast, stats) = estimate(&pts, 256, lim, Binning::Histogram, true).unwrap();
        let (slow, _) = estimate(&pts, 256, lim, Binning::Histogram, false).unwrap();
        assert_eq!(stats.expansions, 3, "{stats:?}");
        assert!(stats.sweeps <= 9, "{stats:?}");
        agree_to_1e12(&fast, &slow, 256);
    }

    /// The true mean density of an equal mixture of isotropic Gaussians over each cell of
    /// the `n x n` grid on `lim` (products of normal CDF differences).
    fn mixture_cell_means(blobs: &[(f64, f64)], sd: f64, n: usize, lim: Rect) -> Vec<f64> {
        let phi = |z: f64| 0.5 * libm::erfc(-z / std::f64::consts::SQRT_2);
        let (dx, dy) = (lim.width() / n as f64, lim.height() / n as f64);
        let mut out = vec![0.0; n * n];
        for &(cx, cy) in blobs {
            let px: Vec<f64> = (0..n)
                .map(|i| {
                    let x0 = lim.min().x + i as f64 * dx;
                    phi((x0 + dx - cx) / sd) - phi((x0 - cx) / sd)
                })
                .collect();
            let py: Vec<f64> = (0..n)
                .map(|j| {
                    let y0 = lim.min().y + j as f64 * dy;
                    phi((y0 + dy - cy) / sd) - phi((y0 - cy) / sd)
                })
                .collect();
            for (j, &qy) in py.iter().enumerate() {
                for (i, &qx) in px.iter().enumerate() {
                    out[j * n + i] += qx * qy / (blobs.len() as f64 * dx * dy);
                }
            }
        }
        out
    }

    #[test]
    fn cell_means_of_a_fine_estimate_beat_a_grid_coarser_than_the_bandwidth() {
        use rand::{RngExt as _, SeedableRng as _};
        use rand_distr::{Distribution as _, Normal};
        // Eight tight blobs (sd 0.15 m) on a 32 x 32 grid of 0.5625 m cells: the cells are
        // wider than any sensible bandwidth, so binning at this grid moves every point by up
        // to 0.28 m, nearly twice the blobs' spread.
        let mut rng = crate::rng::Xoshiro256PlusPlus::seed_from_u64(7);
        let sd = 0.15;
        let centres: Vec<(f64, f64)> = (0..8)
            .map(|_| (rng.random_range(1.0..15.0), rng.random_range(1.0..15.0)))
            .collect();
        let nrm = Normal::new(0.0, sd).unwrap_or_else(|_| unreachable!());
        let pts: Vec<Point2> = (0..4000)
            .map(|_| {
                let (cx, cy) = centres[rng.random_range(0..centres.len())];
                Point2::new(cx + nrm.sample(&mut rng), cy + nrm.sample(&mut rng))
            })
            .collect();
        let lim = Rect::new(Point2::new(-1.0, -1.0), Point2::new(17.0, 17.0)).unwrap();
        let n = 32;
        let truth = mixture_cell_means(&centres, sd, n, lim);
        let l1 = |r: &Kde2dResult| {
            let (dx, dy) = r.cell_size();
            r.density()
                .iter()
                .zip(&truth)
                .map(|(a, b)| (a - b).abs())
                .sum::<f64>()
                * dx
                * dy
        };
        let plain = kde2d(&pts, n, lim).unwrap();
        let fine = kde2d_cell_means(&pts, n, lim, 2048).unwrap();
        assert_eq!(fine.n(), n);
        let (dx, dy) = fine.cell_size();
        let fine_cell = dx.max(dy) * n as f64 / fine.computed_n() as f64;
        let h = fine.bandwidth().hx().min(fine.bandwidth().hy());
        assert!(fine_cell <= CELL_PER_BANDWIDTH * h, "{fine_cell} vs {h}");
        assert!(fine.computed_n() < 2048, "{}", fine.computed_n());
        let (e_plain, e_fine) = (l1(&plain), l1(&fine));
        println!(
            "L1 to the true cell means: plain {e_plain:.4} (h {:.3}), cell means {e_fine:.4} (h {h:.3}, computed at {})",
            plain.bandwidth().hx(),
            fine.computed_n()
        );
        assert!(e_fine < 0.5 * e_plain, "{e_fine} vs {e_plain}");
        // Already fine enough: the plain estimate itself.
        let wide = kde2d_cell_means(&pts, 1024, lim, 1024).unwrap();
        assert_eq!(wide, kde2d(&pts, 1024, lim).unwrap());
        // The coarsening keeps the mass and rejects non-divisors.
        let (fx, fy) = (lim.width() / 1024.0, lim.height() / 1024.0);
        let mass = |r: &Kde2dResult| r.density().iter().sum::<f64>();
        assert!((mass(&fine) * dx * dy - mass(&wide) * fx * fy).abs() < 1e-9);
        assert!(wide.coarsened(3).is_err() && wide.coarsened(0).is_err());
        assert!(kde2d_cell_means(&pts, 64, lim, 32).is_err());
        assert!(kde2d_cell_means(&pts, 64, lim, 100).is_err());
    }
}
