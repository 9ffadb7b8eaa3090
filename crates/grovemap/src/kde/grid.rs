//! Regular map grids and the fast fixed-bandwidth density estimate on them: linear binning
//! followed by a separable, truncated Gaussian convolution.

use std::f64::consts::TAU;

use super::kernel::{Accuracy, Bandwidth};
use crate::error::{Error, Result, finite, finite_points, positive};
use crate::math::{Point2, Rect};
use crate::store::ObservationStore;

/// The most cells a grid (or the padded work grid of [`GridKde`]) may have: 2^28, 2 GiB of
/// `f64`.
pub const MAX_GRID_CELLS: usize = 1 << 28;

/// A regular grid of square cells in the world frame, the way map users think of it (a ROS
/// `OccupancyGrid`): the origin `(x_min, y_min)` is the outer corner of cell `(0, 0)`, each cell
/// is `resolution_m` metres wide, there are `width` cells along x and `height` along y.
///
/// Cell `(i, j)` covers `[x_min + i r, x_min + (i + 1) r) x [y_min + j r, y_min + (j + 1) r)`
/// and its value belongs to its centre `(x_min + (i + 1/2) r, y_min + (j + 1/2) r)`. Grid
/// values are stored row-major from the origin, index `j * width + i`.
///
/// ```
/// use grovemap::kde::GridSpec;
/// use grovemap::Point2;
/// let g = GridSpec::new(Point2::new(-1.0, 2.0), 0.5, 4, 3)?;
/// assert_eq!(g.cell_center(0, 0), Point2::new(-0.75, 2.25));
/// assert_eq!(g.extent().max(), Point2::new(1.0, 3.5));
/// assert_eq!(g.cell_of(Point2::new(0.9, 2.1)), Some((3, 0)));
/// # Ok::<(), grovemap::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridSpec {
    origin: Point2,
    extent: Rect,
    resolution_m: f64,
    width: usize,
    height: usize,
}

impl GridSpec {
    /// The grid with outer corner `origin`, square cells of `resolution_m` metres, `width`
    /// cells along x and `height` along y.
    ///
    /// Errors: a non-finite origin, a resolution that is not positive and finite, a zero
    /// dimension or more than [`MAX_GRID_CELLS`] cells, an origin so far from zero that the
    /// cells' edges cannot be told apart in `f64` (the cell width there off by 1e-6 of it).
    pub fn new(origin: Point2, resolution_m: f64, width: usize, height: usize) -> Result<Self> {
        finite("grid origin x", origin.x)?;
        finite("grid origin y", origin.y)?;
        positive("resolution_m", resolution_m)?;
        check_size("grid width", width)?;
        check_size("grid height", height)?;
        if width.saturating_mul(height) > MAX_GRID_CELLS {
            return Err(Error::InvalidParameter {
                name: "grid cells (width * height)",
                value: width as f64 * height as f64,
                expected: "at most 2^28 cells",
            });
        }
        let far = Point2::new(
            origin.x + width as f64 * resolution_m,
            origin.y + height as f64 * resolution_m,
        );
        let extent = Rect::new(origin, far).ok_or(Error::NonFinite {
            what: "grid extent",
            value: far.x.max(far.y),
        })?;
        // Far from zero the cells must still be told apart: at |x| = 1e300 adding a cell
        // changes nothing, and the grid would be a window of zero width.
        for (name, o, span, n) in [
            ("grid origin x", origin.x, far.x - origin.x, width),
            ("grid origin y", origin.y, far.y - origin.y, height),
        ] {
            if ((span / n as f64) / resolution_m - 1.0).abs() > 1e-6 {
                return Err(Error::InvalidParameter {
                    name,
                    value: o,
                    expected: "a coordinate at which the grid's cells stay distinct (|x| far below resolution_m / 1e-16)",
                });
            }
        }
        Ok(Self {
            origin,
            extent,
            resolution_m,
            width,
            height,
        })
    }

    /// The smallest grid of `resolution_m` cells, anchored at `bbox.min - margin_m`, that
    /// covers the bounding box of `points` grown by `margin_m` on every side.
    ///
    /// Errors: no points, a non-finite coordinate, a negative or non-finite margin, or a grid
    /// that would be too large (see [`GridSpec::new`]).
    pub fn fit(points: &[Point2], resolution_m: f64, margin_m: f64) -> Result<Self> {
        let bbox = bounding_box(points)?;
        Self::covering(&bbox, resolution_m, margin_m)
    }

    /// [`GridSpec::fit`] over the positions in `store`.
    pub fn fit_store(store: &ObservationStore, resolution_m: f64, margin_m: f64) -> Result<Self> {
        Self::fit(&positions(store), resolution_m, margin_m)
    }

    /// The smallest grid of `resolution_m` cells anchored at `rect.min - margin_m` that covers
    /// `rect` grown by `margin_m` on every side.
    pub fn covering(rect: &Rect, resolution_m: f64, margin_m: f64) -> Result<Self> {
        positive("resolution_m", resolution_m)?;
        if !(margin_m.is_finite() && margin_m >= 0.0) {
            return Err(Error::InvalidParameter {
                name: "margin_m",
                value: margin_m,
                expected: "a non-negative finite number",
            });
        }
        let r = rect.expanded(margin_m, margin_m).ok_or(Error::NonFinite {
            what: "grid extent (the rectangle grown by margin_m)",
            value: margin_m,
        })?;
        let cells = |span: f64| ((span / resolution_m).ceil()).max(1.0);
        let (w, h) = (cells(r.width()), cells(r.height()));
        if w * h > MAX_GRID_CELLS as f64 || (w * h).is_nan() {
            return Err(Error::InvalidParameter {
                name: "grid cells (width * height)",
                value: w * h,
                expected: "at most 2^28 cells",
            });
        }
        Self::new(r.min(), resolution_m, w as usize, h as usize)
    }

    /// The outer corner `(x_min, y_min)` of cell `(0, 0)`, metres.
    pub fn origin(&self) -> Point2 {
        self.origin
    }

    /// The cell size, metres per cell.
    pub fn resolution_m(&self) -> f64 {
        self.resolution_m
    }

    /// Cells along x.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Cells along y.
    pub fn height(&self) -> usize {
        self.height
    }

    /// `width * height`.
    pub fn len(&self) -> usize {
        self.width * self.height
    }

    /// Always false: a grid has at least one cell.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The rectangle the grid covers, `[x_min, x_min + width r] x [y_min, y_min + height r]`.
    pub fn extent(&self) -> Rect {
        self.extent
    }

    /// The centre of cell `(i, j)`: `(x_min + (i + 1/2) r, y_min + (j + 1/2) r)`. Not checked
    /// against the grid's size: an index beyond it gives a point beyond the grid, on the same
    /// lattice.
    pub fn cell_center(&self, i: usize, j: usize) -> Point2 {
        Point2::new(
            self.origin.x + (i as f64 + 0.5) * self.resolution_m,
            self.origin.y + (j as f64 + 0.5) * self.resolution_m,
        )
    }

    /// The cell containing `p` (half-open cells), or `None` outside the grid.
    pub fn cell_of(&self, p: Point2) -> Option<(usize, usize)> {
        let u = (p.x - self.origin.x) / self.resolution_m;
        let v = (p.y - self.origin.y) / self.resolution_m;
        if u >= 0.0 && v >= 0.0 && u < self.width as f64 && v < self.height as f64 {
            Some((u as usize, v as usize))
        } else {
            None
        }
    }
}

fn check_size(name: &'static str, v: usize) -> Result<()> {
    if v == 0 || v > MAX_GRID_CELLS {
        Err(Error::InvalidParameter {
            name,
            value: v as f64,
            expected: "between 1 and 2^28 cells",
        })
    } else {
        Ok(())
    }
}

/// The positions of every observation in `store`, in its deterministic order.
pub(crate) fn positions(store: &ObservationStore) -> Vec<Point2> {
    store.iter().map(|o| o.position).collect()
}

/// The bounding box of `points`. Errors: no points, or a non-finite coordinate.
///
/// ```
/// use grovemap::Point2;
/// let b = grovemap::kde::bounding_box(&[Point2::new(1.0, 5.0), Point2::new(-2.0, 3.0)])?;
/// assert_eq!((b.min(), b.max()), (Point2::new(-2.0, 3.0), Point2::new(1.0, 5.0)));
/// # Ok::<(), grovemap::Error>(())
/// ```
pub fn bounding_box(points: &[Point2]) -> Result<Rect> {
    if points.is_empty() {
        return Err(Error::TooFewObservations {
            what: "a bounding box",
            needed: 1,
            got: 0,
        });
    }
    finite_points(points)?;
    let (mut lo, mut hi) = (points[0], points[0]);
    for p in points {
        lo = Point2::new(lo.x.min(p.x), lo.y.min(p.y));
        hi = Point2::new(hi.x.max(p.x), hi.y.max(p.y));
    }
    Rect::new(lo, hi).ok_or(Error::NonFinite {
        what: "bounding box",
        value: f64::NAN,
    })
}

/// Density values on a [`GridSpec`], 1/m^2, at the cell centres, row-major from the origin
/// (index `j * width + i`).
#[derive(Debug, Clone, PartialEq)]
pub struct DensityGrid {
    spec: GridSpec,
    values: Vec<f64>,
}

impl DensityGrid {
    /// Values computed elsewhere on `spec`, row-major from the origin (`j * width + i`).
    ///
    /// Errors: `values.len()` is not `spec.len()`.
    pub fn from_values(spec: GridSpec, values: Vec<f64>) -> Result<Self> {
        if values.len() != spec.len() {
            return Err(Error::InvalidParameter {
                name: "grid values",
                value: values.len() as f64,
                expected: "one value per grid cell",
            });
        }
        Ok(Self { spec, values })
    }

    /// The grid the values belong to.
    pub fn spec(&self) -> &GridSpec {
        &self.spec
    }

    /// All values, row-major from the origin (`j * width + i`).
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// The value of cell `(i, j)`, or `None` outside the grid.
    pub fn get(&self, i: usize, j: usize) -> Option<f64> {
        (i < self.spec.width && j < self.spec.height).then(|| self.values[j * self.spec.width + i])
    }

    /// The largest value.
    pub fn max(&self) -> f64 {
        self.values
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// The values, consuming the grid.
    pub fn into_values(self) -> Vec<f64> {
        self.values
    }
}

/// The fast fixed-bandwidth KDE of eq. (2) on a whole grid: linear binning of the points onto a
/// work grid of spacing `delta = r / s` (`r` the grid resolution, `s` the oversampling factor,
/// padded by the kernel window), then a separable convolution with the Gaussian kernel sampled
/// on that grid and truncated at [`Accuracy::radius`] bandwidths per axis; every `s`-th work
/// node is a cell centre.
///
/// Cost `O(N + W' H' (w_x + w_y))` for the padded work grid `W' x H'` and kernel lengths
/// `w = 2 ceil(radius h / delta) + 1`, against `O(N W H)` for the direct sum.
///
/// **Error bound** (see [`GridKde::error_bound`]): linear binning replaces each kernel by its
/// bilinear interpolant between work nodes, which for the product kernel errs by at most
/// `phi_H(0) (delta^2 / 8) (1/hx^2 + 1/hy^2)` (since `sup |phi''| = phi(0)`), and the window
/// leaves out kernel values below `eps phi_H(0)`, so at every cell centre
///
/// ```text
/// |f_grid - f| <= phi_H(0) [ (delta^2 / 8) (1/hx^2 + 1/hy^2) + eps ],   phi_H(0) = 1 / (2 pi hx hy)
/// ```
///
/// The bound is relative to the kernel peak, not to `f`: with `delta = h / 4` it is 1.6 % of
/// the peak; oversampling by `s` divides the binning term by `s^2`.
///
/// ```
/// use grovemap::kde::{GridKde, GridSpec};
/// use grovemap::{Bandwidth, Point2};
/// let pts: Vec<Point2> = (0..500).map(|i| Point2::new((i % 25) as f64 * 0.2, (i / 25) as f64 * 0.1)).collect();
/// let spec = GridSpec::fit(&pts, 0.1, 1.0)?;
/// let est = GridKde::new(Bandwidth::isotropic(0.4)?).oversample(2)?;
/// let grid = est.evaluate(&pts, &spec)?;
/// assert_eq!(grid.values().len(), spec.len());
/// assert!(est.error_bound(&spec) < 0.1 * grid.max()); // about 4 % here
/// # Ok::<(), grovemap::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridKde {
    bw: Bandwidth,
    accuracy: Accuracy,
    oversample: usize,
}

impl GridKde {
    /// The estimate with bandwidth `bw`, the default truncation accuracy (`1e-9` of the peak)
    /// and no oversampling.
    pub fn new(bw: Bandwidth) -> Self {
        Self {
            bw,
            accuracy: Accuracy::default(),
            oversample: 1,
        }
    }

    /// The same estimate with the kernel truncated at `accuracy`.
    pub fn accuracy(mut self, accuracy: Accuracy) -> Self {
        self.accuracy = accuracy;
        self
    }

    /// The same estimate binned onto a work grid `s` times finer than the output grid, which
    /// divides the binning error by `s^2`. Errors: `s` is 0 or above 64.
    pub fn oversample(mut self, s: usize) -> Result<Self> {
        if s == 0 || s > 64 {
            return Err(Error::InvalidParameter {
                name: "oversample",
                value: s as f64,
                expected: "an integer in [1, 64]",
            });
        }
        self.oversample = s;
        Ok(self)
    }

    /// The bandwidth.
    pub fn bandwidth(&self) -> Bandwidth {
        self.bw
    }

    /// The bound on `|f_grid - f|` at any cell centre of `spec`, 1/m^2:
    /// `phi_H(0) [ (delta^2 / 8) (1/hx^2 + 1/hy^2) + eps ]` with `delta = resolution / s`.
    pub fn error_bound(&self, spec: &GridSpec) -> f64 {
        let d = spec.resolution_m / self.oversample as f64;
        let (hx, hy) = (self.bw.hx(), self.bw.hy());
        self.bw.peak_density()
            * (d * d / 8.0 * (1.0 / (hx * hx) + 1.0 / (hy * hy)) + self.accuracy.eps())
    }

    /// The density at every cell centre of `spec`, 1/m^2 (normalised by all of `points`,
    /// including those far outside the grid). An empty slice gives zeros.
    ///
    /// Errors: a non-finite coordinate, or a padded work grid above [`MAX_GRID_CELLS`] (a
    /// bandwidth very large against the resolution).
    pub fn evaluate(&self, points: &[Point2], spec: &GridSpec) -> Result<DensityGrid> {
        finite_points(points)?;
        let s = self.oversample;
        let d = spec.resolution_m / s as f64;
        let r = self.accuracy.radius();
        // Kernel half-lengths in work nodes, which are also the padding of the work grid.
        let (px, py) = ((r * self.bw.hx() / d).ceil(), (r * self.bw.hy() / d).ceil());
        // Work node (a, b) sits at (x0 + a d, y0 + b d), and the centre of output cell (i, j)
        // is node (px + i s, py + j s).
        let work_w = ((spec.width - 1) * s + 1) as f64 + 2.0 * px;
        let work_h = ((spec.height - 1) * s + 1) as f64 + 2.0 * py;
        if work_w * work_h > MAX_GRID_CELLS as f64 || (work_w * work_h).is_nan() {
            return Err(Error::InvalidParameter {
                name: "bandwidth / resolution",
                value: self.bw.hx().max(self.bw.hy()) / spec.resolution_m,
                expected: "a padded work grid of at most 2^28 cells",
            });
        }
        let (px, py) = (px as usize, py as usize);
        let (work_w, work_h) = (work_w as usize, work_h as usize);
        let first = spec.cell_center(0, 0);
        let x0 = first.x - px as f64 * d;
        let y0 = first.y - py as f64 * d;
        let mut bins = vec![0.0f64; work_w * work_h];
        for p in points {
            let u = (p.x - x0) / d;
            let v = (p.y - y0) / d;
            if !(u > -1.0 && v > -1.0 && u < work_w as f64 && v < work_h as f64) {
                // Farther than the window from every cell centre along an axis: each kernel
                // value it would add is below eps phi_H(0).
                continue;
            }
            let (a, b) = (u.floor(), v.floor());
            let (fu, fv) = (u - a, v - b);
            let (a, b) = (a as i64, b as i64);
            for (da, wa) in [(0, 1.0 - fu), (1, fu)] {
                let aa = a + da;
                if aa < 0 || aa >= work_w as i64 {
                    continue;
                }
                for (db, wb) in [(0, 1.0 - fv), (1, fv)] {
                    let bb = b + db;
                    if bb < 0 || bb >= work_h as i64 {
                        continue;
                    }
                    bins[bb as usize * work_w + aa as usize] += wa * wb;
                }
            }
        }
        let kx = kernel(self.bw.hx(), d, px);
        let ky = kernel(self.bw.hy(), d, py);
        let (out_w, out_h) = (spec.width, spec.height);
        // Along x, at the output columns only, for every work row.
        let mut tmp = vec![0.0f64; work_h * out_w];
        for b in 0..work_h {
            let row = &bins[b * work_w..(b + 1) * work_w];
            if row.iter().all(|&v| v == 0.0) {
                continue;
            }
            for i in 0..out_w {
                let a = px + i * s;
                let seg = &row[a - px..=a + px];
                tmp[b * out_w + i] = dot(seg, &kx);
            }
        }
        let norm = 1.0 / points.len().max(1) as f64;
        let mut values = vec![0.0f64; out_w * out_h];
        // Along y, as weighted sums of whole rows (vectorises).
        for j in 0..out_h {
            let out = &mut values[j * out_w..(j + 1) * out_w];
            let top = j * s; // work row py + j s - py
            for (m, &w) in ky.iter().enumerate() {
                let src = &tmp[(top + m) * out_w..(top + m + 1) * out_w];
                for (o, v) in out.iter_mut().zip(src) {
                    *o += w * v;
                }
            }
            out.iter_mut().for_each(|o| *o *= norm);
        }
        Ok(DensityGrid {
            spec: *spec,
            values,
        })
    }

    /// [`GridKde::evaluate`] over the positions in `store`.
    pub fn evaluate_store(&self, store: &ObservationStore, spec: &GridSpec) -> Result<DensityGrid> {
        self.evaluate(&positions(store), spec)
    }
}

/// The 1-D Gaussian kernel `exp(-(m d)^2 / 2 h^2) / (sqrt(2 pi) h)` for `m = -half..=half`.
fn kernel(h: f64, d: f64, half: usize) -> Vec<f64> {
    let c = 1.0 / (TAU.sqrt() * h);
    (0..=2 * half)
        .map(|m| {
            let z = (m as f64 - half as f64) * d / h;
            c * (-0.5 * z * z).exp()
        })
        .collect()
}

/// `sum a_i b_i` with eight accumulators in four lane pairs, written so the compiler keeps
/// each pair in one SIMD register (contiguous loads, no shuffles).
#[inline]
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    let len = a.len().min(b.len());
    let (a, b) = (&a[..len], &b[..len]);
    let mut acc = [[0.0f64; 2]; 4];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for (q, pair) in acc.iter_mut().enumerate() {
            pair[0] += x[2 * q] * y[2 * q];
            pair[1] += x[2 * q + 1] * y[2 * q + 1];
        }
    }
    let mut lanes = [0.0f64; 2];
    for pair in &acc {
        lanes[0] += pair[0];
        lanes[1] += pair[1];
    }
    let tail: f64 = ra.iter().zip(rb).map(|(x, y)| x * y).sum();
    (lanes[0] + lanes[1]) + tail
}

#[cfg(test)]
mod tests {
    use super::*;

    use rand::rngs::Xoshiro256PlusPlus;
    use rand::{RngExt as _, SeedableRng as _};

    #[test]
    fn a_grid_whose_cells_cannot_be_told_apart_is_refused() {
        for o in [1e300, -1e300, 1e20] {
            let e = GridSpec::new(Point2::new(o, 0.0), 0.25, 200, 200).unwrap_err();
            assert!(
                matches!(
                    e,
                    Error::InvalidParameter {
                        name: "grid origin x",
                        ..
                    }
                ),
                "{e}"
            );
            let e = GridSpec::new(Point2::new(0.0, o), 0.25, 200, 200).unwrap_err();
            assert!(
                matches!(
                    e,
                    Error::InvalidParameter {
                        name: "grid origin y",
                        ..
                    }
                ),
                "{e}"
            );
        }
        // Far but resolvable (UTM northings, a geographic origin in metres) is fine.
        for o in [5.8e6, 1e9, -3e7] {
            assert!(GridSpec::new(Point2::new(o, o), 0.05, 1000, 1000).is_ok());
        }
    }

    #[test]
    fn bounding_box_matches_a_plain_fold_and_names_non_finite_points() {
        for len in 1..=11 {
            let pts: Vec<Point2> = (0..len)
                .map(|i| {
                    let a = (i * 7 % 11) as f64 - 5.0;
                    Point2::new(a * 1.5, -a * a + i as f64)
                })
                .collect();
            let b = bounding_box(&pts).unwrap();
            let fold = |f: fn(f64, f64) -> f64, g: fn(&Point2) -> f64| {
                pts.iter().map(g).reduce(f).unwrap()
            };
            assert_eq!(b.min().x, fold(f64::min, |p| p.x), "len {len}");
            assert_eq!(b.min().y, fold(f64::min, |p| p.y), "len {len}");
            assert_eq!(b.max().x, fold(f64::max, |p| p.x), "len {len}");
            assert_eq!(b.max().y, fold(f64::max, |p| p.y), "len {len}");
        }
        let mut pts = vec![Point2::new(1.0, 2.0); 200];
        pts[150].y = f64::INFINITY;
        pts[170].x = f64::NAN;
        match bounding_box(&pts) {
            Err(Error::NonFinite { what, value }) => {
                assert_eq!(what, "point y");
                assert_eq!(value, f64::INFINITY);
            }
            other => panic!("expected the first non-finite coordinate, got {other:?}"),
        }
    }

    /// Clusters and a uniform background, some points outside the grid.
    fn points(seed: u64, m: usize) -> Vec<Point2> {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        (0..m)
            .map(|i| {
                if i % 4 == 0 {
                    Point2::new(rng.random_range(-3.0..13.0), rng.random_range(-3.0..9.0))
                } else {
                    let c = [(2.0, 2.0), (7.0, 4.5), (9.5, 1.0)][i % 3];
                    let (u, v): (f64, f64) =
                        (rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
                    Point2::new(c.0 + 0.8 * u * u.abs(), c.1 + 0.5 * v)
                }
            })
            .collect()
    }

    fn exact(points: &[Point2], bw: Bandwidth, p: Point2) -> f64 {
        let (hx, hy) = (bw.hx(), bw.hy());
        let s: f64 = points
            .iter()
            .map(|q| {
                let (dx, dy) = ((q.x - p.x) / hx, (q.y - p.y) / hy);
                (-0.5 * (dx * dx + dy * dy)).exp()
            })
            .sum();
        s / (points.len() as f64 * TAU * hx * hy)
    }

    #[test]
    fn grid_estimate_is_within_its_bound_of_the_direct_sum() {
        let pts = points(1, 3000);
        let spec = GridSpec::new(Point2::new(0.0, 0.0), 0.1, 100, 60).unwrap();
        for &(hx, hy) in &[(0.4, 0.3), (0.25, 0.5), (1.0, 1.0), (0.15, 0.15)] {
            let bw = Bandwidth::new(hx, hy).unwrap();
            for s in [1, 2, 3, 4] {
                let est = GridKde::new(bw).oversample(s).unwrap();
                let g = est.evaluate(&pts, &spec).unwrap();
                let mut worst = 0.0f64;
                let mut fmax = 0.0f64;
                for j in 0..spec.height() {
                    for i in 0..spec.width() {
                        let f = exact(&pts, bw, spec.cell_center(i, j));
                        fmax = fmax.max(f);
                        worst = worst.max((g.get(i, j).unwrap() - f).abs());
                    }
                }
                let bound = est.error_bound(&spec);
                assert!(worst <= bound, "h=({hx},{hy}) s={s}: {worst:e} > {bound:e}");
                println!(
                    "h=({hx}, {hy}) r/h=({:.2}, {:.2}) s={s}: max err {:.2e} = {:.2e} f_max, bound {:.2e} = {:.2e} f_max",
                    spec.resolution_m() / hx,
                    spec.resolution_m() / hy,
                    worst,
                    worst / fmax,
                    bound,
                    bound / fmax
                );
            }
        }
    }

    #[test]
    fn far_points_and_empty_input() {
        let spec = GridSpec::new(Point2::new(0.0, 0.0), 0.5, 8, 8).unwrap();
        let est = GridKde::new(Bandwidth::isotropic(0.5).unwrap());
        let g = est.evaluate(&[], &spec).unwrap();
        assert!(g.values().iter().all(|&v| v == 0.0));
        // One point in, one far away: the far one only halves the density.
        let near = [Point2::new(2.0, 2.0)];
        let both = [Point2::new(2.0, 2.0), Point2::new(1e4, -1e4)];
        let a = est.evaluate(&near, &spec).unwrap();
        let b = est.evaluate(&both, &spec).unwrap();
        for (x, y) in a.values().iter().zip(b.values()) {
            assert!((x / 2.0 - y).abs() < 1e-15);
        }
        assert!(est.evaluate(&[Point2::new(f64::NAN, 0.0)], &spec).is_err());
        assert!(
            GridKde::new(Bandwidth::isotropic(1.0).unwrap())
                .oversample(0)
                .is_err()
        );
    }

    #[test]
    fn grid_spec_fit_covers_points_with_margin() {
        let pts = [Point2::new(1.0, 2.0), Point2::new(3.9, 2.5)];
        let g = GridSpec::fit(&pts, 0.5, 1.0).unwrap();
        assert_eq!(g.origin(), Point2::new(0.0, 1.0));
        assert_eq!((g.width(), g.height()), (10, 5));
        assert!(g.extent().max().x >= 4.9 && g.extent().max().y >= 3.5);
        assert!(GridSpec::fit(&[], 0.5, 1.0).is_err());
        assert!(GridSpec::new(Point2::origin(), 0.0, 1, 1).is_err());
        assert!(GridSpec::new(Point2::origin(), 1.0, 0, 1).is_err());
        assert!(GridSpec::new(Point2::origin(), 1.0, 1 << 15, 1 << 15).is_err());
        assert_eq!(g.cell_of(Point2::new(-0.1, 1.5)), None);
    }
}
