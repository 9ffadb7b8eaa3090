//! # grovemap-dct
//!
//! Non-generic 2-D discrete cosine transforms over [`rustfft`], for grovemap's Botev `kde2d`,
//! and the plug-in chain's inner kernels ([`weighted_square_dots`] for its sweeps and
//! [`four_rows_by_panel`] for its series in time, dispatched at run time to the CPU's vector
//! instructions).
//!
//! The crate exists for build time (the FFT planner is instantiated for `f64` once, here, behind
//! plain functions, so the core crate rebuilds fast) and for speed: a DCT of length `n` is one
//! complex FFT of length `n` (Makhoul's reordering, *A fast cosine transform in one and two
//! dimensions*, IEEE TASSP 28(1), 1980), and two real rows (or columns) share one complex FFT
//! (one in the real part, one in the imaginary part, separated by the conjugate symmetry of
//! a real signal's spectrum). rustfft picks its AVX/FMA kernels at run time where the CPU has
//! them, so the last bits of a transform may differ between CPUs (not between runs). The
//! passes' own loops (packing, twiddles, the column pass's gathers and scatters) are compiled
//! once per instruction set and picked at run time too ([`pulp::Arch`]); they use no fused
//! multiply-add, so their results are the same on every path (AVX2 made them 5% of a 1024^2
//! kde2d faster than the baseline SSE2 build).
//! The column pass reads and writes whole cache lines of the row-major array (blocks of column
//! pairs), so no transpose is needed: [`Dct2d`] transforms in place in the row-major layout.
//! With the `parallel` feature, arrays of at least 2^16 values are shared among rayon's threads
//! in runs of whole blocks (rows for the row pass; for the column pass each row is split into
//! one segment per thread), with identical results for any thread count.
//!
//! Both transforms are **unnormalised** (pinned by the tests against a direct `O(n^2)` sum).
//! On a row-major `rows x cols` array `x[m * cols + q]`:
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

mod buffer;
mod dots;
mod panel;

pub use buffer::{
    GridBuffer, HUGE_MIN_BYTES, SPARE_MAX_BYTES, SPARE_MIN_BYTES, release_spares, spare_bytes,
};
pub use dots::{MAX_DOTS, weighted_square_dots};
pub use panel::{PANEL_WIDTH, four_rows_by_panel};

use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};
use std::sync::Arc;

type C64 = Complex<f64>;

/// Runs `op` compiled for the best instruction set the CPU has ([`pulp::Arch`], detected once),
/// as this crate's own loops are: for the core crate's hot loops that vectorise by themselves
/// once compiled for AVX2 (plain scalar code in `with_simd`, marked `#[inline(always)]`).
pub fn dispatch<Op: pulp::WithSimd>(op: Op) -> Op::Output {
    dots::arch().dispatch(op)
}

/// What [`Dct2d::dct2_filled`] calls to fill a block of rows: `fill(first_row, rows)`.
pub type RowFill<'a> = dyn Fn(usize, &mut [f64]) + Sync + 'a;

/// Row or column pairs transformed per block: 16 pairs of 1024 values are 256 KiB of
/// spectra (in L2), and 32 columns are 256 bytes of each row.
const PAIR_BLOCK: usize = 16;

/// Padding between the spectra of the column pass, in complex values: with a power-of-two
/// stride the 16 spectra read at one frequency would all map to the same L1 cache set.
const PAD: usize = 8;

/// The transforms along one axis of length `len`: forward and inverse FFT plans and the
/// twiddles `(cos, sin)(pi k / 2 len)`, kept as two arrays (the row loops vectorise over `k`
/// without the shuffles that would split pairs).
struct Axis {
    len: usize,
    fwd: Arc<dyn Fft<f64>>,
    inv: Arc<dyn Fft<f64>>,
    cos: Vec<f64>,
    sin: Vec<f64>,
}

impl Axis {
    fn new(planner: &mut FftPlanner<f64>, len: usize) -> Self {
        let angle = |k: usize| std::f64::consts::PI * k as f64 / (2 * len) as f64;
        Self {
            len,
            fwd: planner.plan_fft_forward(len),
            inv: planner.plan_fft_inverse(len),
            cos: (0..len).map(|k| angle(k).cos()).collect(),
            sin: (0..len).map(|k| angle(k).sin()).collect(),
        }
    }

    /// The twiddle `(cos, sin)(pi k / 2 len)`.
    #[inline(always)]
    fn tw(&self, k: usize) -> (f64, f64) {
        (self.cos[k], self.sin[k])
    }

    fn scratch_len(&self) -> usize {
        self.fwd
            .get_inplace_scratch_len()
            .max(self.inv.get_inplace_scratch_len())
    }

    /// Makhoul's position of input sample `m` in the reordered sequence:
    /// `v_j = x_(2j)`, `v_(len - 1 - j) = x_(2j + 1)`.
    #[inline(always)]
    fn slot(&self, m: usize) -> usize {
        if m.is_multiple_of(2) {
            m / 2
        } else {
            self.len - 1 - m / 2
        }
    }

    /// Packs two real sequences for a DCT-II: `z = v_a + i v_b` in Makhoul's order.
    ///
    /// The four loops here are written as zips of slices (the second half walked backwards)
    /// rather than indexed, so that no bounds check is left in them and the compiler can
    /// vectorise: indexed, they were a fifth of the row pass.
    #[inline(always)]
    fn dct2_pack(&self, z: &mut [C64], a: &[f64], b: &[f64]) {
        let n = self.len;
        let (lo, hi) = z[..n].split_at_mut(n / 2);
        if n.is_multiple_of(4) {
            // Four samples at a time: two neighbouring slots at each end.
            for (((zl, zh), pa), pb) in lo
                .chunks_exact_mut(2)
                .zip(hi.rchunks_exact_mut(2))
                .zip(a[..n].chunks_exact(4))
                .zip(b[..n].chunks_exact(4))
            {
                zl[0] = C64::new(pa[0], pb[0]);
                zl[1] = C64::new(pa[2], pb[2]);
                zh[1] = C64::new(pa[1], pb[1]);
                zh[0] = C64::new(pa[3], pb[3]);
            }
            return;
        }
        for (((zl, zh), pa), pb) in lo
            .iter_mut()
            .zip(hi.iter_mut().rev())
            .zip(a[..n].chunks_exact(2))
            .zip(b[..n].chunks_exact(2))
        {
            *zl = C64::new(pa[0], pb[0]);
            *zh = C64::new(pa[1], pb[1]);
        }
        if n % 2 == 1 {
            z[n / 2] = C64::new(a[n - 1], b[n - 1]);
        }
    }

    /// The two DCT-II outputs from the packed spectrum `z` (FFT applied).
    #[inline(always)]
    fn dct2_unpack(&self, z: &[C64], a: &mut [f64], b: &mut [f64]) {
        let n = self.len;
        (a[0], b[0]) = (z[0].re, z[0].im);
        let up = &z[1..n];
        for (((((xa, xb), &c), &s), &zk), &zr) in a[1..n]
            .iter_mut()
            .zip(&mut b[1..n])
            .zip(&self.cos[1..n])
            .zip(&self.sin[1..n])
            .zip(up)
            .zip(up.iter().rev())
        {
            (*xa, *xb) = dct2_out(c, s, zk, zr);
        }
    }

    /// Packs two coefficient sequences for a DCT-III (see [`dct3_in`]).
    #[inline(always)]
    fn dct3_pack(&self, z: &mut [C64], a: &[f64], b: &[f64]) {
        let n = self.len;
        z[0] = dct3_in(1.0, 0.0, (a[0], 0.0), (b[0], 0.0));
        let (a1, b1) = (&a[1..n], &b[1..n]);
        for ((((((zk, &c), &s), &ak), &ar), &bk), &br) in z[1..n]
            .iter_mut()
            .zip(&self.cos[1..n])
            .zip(&self.sin[1..n])
            .zip(a1)
            .zip(a1.iter().rev())
            .zip(b1)
            .zip(b1.iter().rev())
        {
            *zk = dct3_in(c, s, (ak, ar), (bk, br));
        }
    }

    /// The two DCT-III outputs from the packed sequence `z` (inverse FFT applied): Makhoul's
    /// order undone.
    #[inline(always)]
    fn dct3_unpack(&self, z: &[C64], a: &mut [f64], b: &mut [f64]) {
        let n = self.len;
        let (lo, hi) = z[..n].split_at(n / 2);
        for (((zl, zh), pa), pb) in lo
            .iter()
            .zip(hi.iter().rev())
            .zip(a[..n].chunks_exact_mut(2))
            .zip(b[..n].chunks_exact_mut(2))
        {
            (pa[0], pb[0]) = (zl.re, zl.im);
            (pa[1], pb[1]) = (zh.re, zh.im);
        }
        if n % 2 == 1 {
            (a[n - 1], b[n - 1]) = (z[n / 2].re, z[n / 2].im);
        }
    }
}

/// DCT-II outputs `(X_a[k], X_b[k])` of a packed pair from `Z_k` and `Z_(n - k)`, with
/// `(c, s) = (cos, sin)(pi k / 2n)`: `X[k] = Re(e^(-i pi k / 2n) V_k)`, where
/// `V_a = (Z_k + conj Z_(n-k)) / 2` and `V_b = (Z_k - conj Z_(n-k)) / 2i`.
#[inline(always)]
fn dct2_out(c: f64, s: f64, a: C64, b: C64) -> (f64, f64) {
    (
        0.5 * (c * (a.re + b.re) + s * (a.im - b.im)),
        0.5 * (c * (a.im + b.im) + s * (b.re - a.re)),
    )
}

/// The packed DCT-III input at frequency `k` of two coefficient sequences, given
/// `(X_k, X_(n - k))` of each (`X_n = 0`) and `(c, s) = (cos, sin)(pi k / 2n)`:
/// `V_k = e^(i pi k / 2n) (X_k - i X_(n - k))` for each, packed as `(V_a + i V_b) / 2`.
#[inline(always)]
fn dct3_in(c: f64, s: f64, a: (f64, f64), b: (f64, f64)) -> C64 {
    // (c + i s)(x - i y) = (c x + s y) + i (s x - c y)
    let va = C64::new(c * a.0 + s * a.1, s * a.0 - c * a.1);
    let vb = C64::new(c * b.0 + s * b.1, s * b.0 - c * b.1);
    C64::new(0.5 * (va.re - vb.im), 0.5 * (va.im + vb.re))
}

/// A planned unnormalised 2-D DCT-II / DCT-III of a row-major `rows x cols` array, in place,
/// with its buffers: plan once, transform many times without allocating (formulas in the
/// crate docs).
///
/// `O(rows cols log(rows cols))`: `rows / 2 + cols / 2` complex FFTs per transform. The plan
/// owns `16 max(rows, cols)` complex values of workspace.
///
/// ```
/// let mut plan = grovemap_dct::Dct2d::new(4, 8);
/// let mut x: Vec<f64> = (0..32).map(|i| (i * i % 7) as f64).collect();
/// let orig = x.clone();
/// plan.dct2(&mut x);
/// plan.dct3(&mut x);
/// for (a, b) in x.iter().zip(&orig) {
///     assert!((a / 8.0 - b).abs() < 1e-12); // (4/2) * (8/2) = 8
/// }
/// ```
pub struct Dct2d {
    rows: usize,
    cols: usize,
    /// Along a row (length `cols`).
    along_row: Arc<Axis>,
    /// Along a column (length `rows`; the same plans as `along_row` for a square array).
    along_col: Arc<Axis>,
    /// One set of buffers per thread that transforms a part of the array.
    work: Vec<Work>,
}

/// The buffers of one thread's share of a pass.
struct Work {
    /// The spectra of one block of pairs.
    buf: Vec<C64>,
    scratch: Vec<C64>,
    /// A zero row and a discarded row, the partners of an odd last row.
    zeros: Vec<f64>,
    spare: Vec<f64>,
}

impl Work {
    fn new(rows: usize, cols: usize, scratch_len: usize) -> Self {
        Self {
            buf: vec![C64::new(0.0, 0.0); PAIR_BLOCK * (rows.max(cols) + PAD)],
            scratch: vec![C64::new(0.0, 0.0); scratch_len],
            zeros: vec![0.0; cols],
            spare: vec![0.0; cols],
        }
    }
}

/// Arrays with fewer values are transformed on one thread (with the `parallel` feature).
#[cfg(feature = "parallel")]
const PARALLEL_MIN_LEN: usize = 1 << 16;

impl std::fmt::Debug for Dct2d {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Dct2d")
            .field("rows", &self.rows)
            .field("cols", &self.cols)
            .finish_non_exhaustive()
    }
}

/// Dropped plans kept for the next plan of the same shape (oldest first, at most
/// [`PLANS_KEPT`]): planning the FFTs and allocating the buffers of a 1024^2 transform took
/// about 0.1 ms, about 1% of a kde2d at that size. [`release_spares`] frees them too.
static PLANS: std::sync::Mutex<Vec<Dct2d>> = std::sync::Mutex::new(Vec::new());

/// The most dropped plans kept (a 1024^2 plan's FFT tables and one thread's buffers are about
/// 0.3 MiB).
const PLANS_KEPT: usize = 4;

/// The kept plans, also after a panic elsewhere while they were locked.
fn lock_plans() -> std::sync::MutexGuard<'static, Vec<Dct2d>> {
    PLANS
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// A kept plan of the shape `rows x cols`, the most recently kept first.
fn take_plan(rows: usize, cols: usize) -> Option<Dct2d> {
    let mut plans = lock_plans();
    let at = plans
        .iter()
        .rposition(|p| (p.rows, p.cols) == (rows, cols))?;
    Some(plans.remove(at))
}

/// Frees the kept plans; returns the bytes of their buffers.
pub(crate) fn release_plans() -> usize {
    let taken = std::mem::take(&mut *lock_plans());
    let bytes = taken
        .iter()
        .flat_map(|p| &p.work)
        .map(|w| {
            (w.buf.len() + w.scratch.len()) * size_of::<C64>()
                + (w.zeros.len() + w.spare.len()) * size_of::<f64>()
        })
        .sum();
    discard(taken);
    bytes
}

/// Frees `plans` for good (without their [`Drop`] keeping them again).
fn discard(plans: Vec<Dct2d>) {
    for mut p in plans {
        p.work.clear();
    }
}

impl Drop for Dct2d {
    /// Keeps the plan's tables and buffers for the next plan of its shape (in the process-wide
    /// cache of plans); the oldest kept plan gives way. A plan without buffers (one being
    /// discarded) is not kept.
    fn drop(&mut self) {
        if self.work.is_empty() {
            return;
        }
        let kept = Self {
            rows: self.rows,
            cols: self.cols,
            along_row: Arc::clone(&self.along_row),
            along_col: Arc::clone(&self.along_col),
            work: std::mem::take(&mut self.work),
        };
        let mut plans = lock_plans();
        let oldest = (plans.len() + 1).saturating_sub(PLANS_KEPT);
        let given_back: Vec<Dct2d> = plans.drain(..oldest).collect();
        plans.push(kept);
        drop(plans);
        discard(given_back);
    }
}

impl Dct2d {
    /// Plans the transforms of a `rows x cols` array.
    ///
    /// # Panics
    ///
    /// If `rows` or `cols` is zero.
    pub fn new(rows: usize, cols: usize) -> Self {
        assert!(
            rows > 0 && cols > 0,
            "grovemap_dct: empty {rows} x {cols} array"
        );
        if let Some(plan) = take_plan(rows, cols) {
            return plan;
        }
        let mut planner = FftPlanner::new();
        let along_row = Arc::new(Axis::new(&mut planner, cols));
        let along_col = if rows == cols {
            Arc::clone(&along_row)
        } else {
            Arc::new(Axis::new(&mut planner, rows))
        };
        let scratch_len = along_row.scratch_len().max(along_col.scratch_len());
        Self {
            rows,
            cols,
            along_row,
            along_col,
            work: vec![Work::new(rows, cols, scratch_len)],
        }
    }

    /// How many threads share a pass: rayon's current pool (with the `parallel` feature) for
    /// arrays of at least [`PARALLEL_MIN_LEN`] values, at most one per block of pairs; one
    /// otherwise. The result does not depend on it: every row and column is transformed by the
    /// same code whichever thread takes it.
    fn threads(&self) -> usize {
        #[cfg(feature = "parallel")]
        if self.rows * self.cols >= PARALLEL_MIN_LEN {
            let blocks = self.rows.min(self.cols).div_ceil(2 * PAIR_BLOCK);
            return rayon::current_num_threads().clamp(1, blocks);
        }
        1
    }

    /// At least `t` sets of buffers.
    fn ensure_work(&mut self, t: usize) {
        let scratch_len = self.work[0].scratch.len();
        while self.work.len() < t {
            self.work.push(Work::new(self.rows, self.cols, scratch_len));
        }
    }

    /// The unnormalised 2-D DCT-II of `data`, in place.
    ///
    /// # Panics
    ///
    /// If `data.len() != rows * cols`.
    pub fn dct2(&mut self, data: &mut [f64]) {
        self.check(data);
        self.rows_pass(data, false, None, None);
        self.cols_pass(data, false);
    }

    /// [`Dct2d::dct2`] of the array that `fill` makes, block by block of rows, just before
    /// their transforms: `fill(first_row, rows)` gets whole rows `first_row ..` of the array
    /// (row-major, `rows.len() / cols` of them), zeroed, and writes their values. `data`'s
    /// previous contents are never read (a reused buffer need not be cleared), and a block
    /// that is filled, transformed and written back stays in cache throughout: a histogram
    /// counted row band by row band is never a whole-array pass of its own. `fill` may be
    /// called from several threads at once (with the `parallel` feature), on disjoint rows;
    /// the result does not depend on that.
    ///
    /// ```
    /// let mut plan = grovemap_dct::Dct2d::new(4, 8);
    /// let value = |r: usize, c: usize| ((r * 8 + c) * (r + 3) % 11) as f64;
    /// let mut want: Vec<f64> = (0..32).map(|i| value(i / 8, i % 8)).collect();
    /// plan.dct2(&mut want);
    /// let mut got = vec![f64::NAN; 32]; // stale contents are overwritten, never read
    /// plan.dct2_filled(&mut got, &|first, rows: &mut [f64]| {
    ///     for (i, v) in rows.iter_mut().enumerate() {
    ///         *v = value(first + i / 8, i % 8);
    ///     }
    /// });
    /// assert_eq!(got, want);
    /// ```
    ///
    /// # Panics
    ///
    /// If `data.len() != rows * cols`.
    pub fn dct2_filled(&mut self, data: &mut [f64], fill: &RowFill<'_>) {
        self.check(data);
        self.rows_pass(data, false, None, Some(fill));
        self.cols_pass(data, false);
    }

    /// The unnormalised 2-D DCT-III of `data`, in place: `dct3(dct2(x)) = (rows/2)(cols/2) x`.
    ///
    /// # Panics
    ///
    /// If `data.len() != rows * cols`.
    pub fn dct3(&mut self, data: &mut [f64]) {
        self.check(data);
        self.rows_pass(data, true, None, None);
        self.cols_pass(data, true);
    }

    /// [`Dct2d::dct3`] of `data` scaled first by a separable factor: `x[m, q] row_scale[m]
    /// col_scale[q]` (a diagonal filter on the coefficients, such as a Gaussian's transform),
    /// without a separate pass over the array: each block of rows is scaled while it is in
    /// cache for its transform. `data` holds the scaled coefficients' transform afterwards.
    ///
    /// ```
    /// let mut plan = grovemap_dct::Dct2d::new(2, 3);
    /// let x = vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
    /// let (rs, cs) = ([0.5, 2.0], [1.0, 0.25, 3.0]);
    /// let mut scaled: Vec<f64> = (0..6).map(|i| x[i] * rs[i / 3] * cs[i % 3]).collect();
    /// plan.dct3(&mut scaled);
    /// let mut y = x.clone();
    /// plan.dct3_scaled(&mut y, &rs, &cs);
    /// for (a, b) in y.iter().zip(&scaled) {
    ///     assert!((a - b).abs() < 1e-12);
    /// }
    /// ```
    ///
    /// # Panics
    ///
    /// If `data.len() != rows * cols`, `row_scale.len() != rows` or `col_scale.len() != cols`.
    pub fn dct3_scaled(&mut self, data: &mut [f64], row_scale: &[f64], col_scale: &[f64]) {
        self.check(data);
        assert_eq!(row_scale.len(), self.rows, "grovemap_dct: row_scale length");
        assert_eq!(col_scale.len(), self.cols, "grovemap_dct: col_scale length");
        self.rows_pass(data, true, Some((row_scale, col_scale)), None);
        self.cols_pass(data, true);
    }

    fn check(&self, data: &[f64]) {
        assert_eq!(
            data.len(),
            self.rows * self.cols,
            "grovemap_dct: data has {} values, expected rows * cols = {} * {}",
            data.len(),
            self.rows,
            self.cols
        );
    }

    /// The 1-D transform along every row: rows `2i` and `2i + 1` share one complex FFT, in
    /// blocks of [`PAIR_BLOCK`] pairs (the block's spectra stay in cache). A pair of zero rows
    /// transforms to zeros (both transforms are linear), so such pairs are skipped: a
    /// histogram of clustered points has many. With `scale`, the rows are first multiplied by
    /// `row_scale[m] col_scale[q]`; with `fill`, each block is first zeroed and filled by it
    /// ([`Dct2d::dct2_filled`]). The rows are shared among [`Dct2d::threads`] threads in runs
    /// of whole blocks.
    fn rows_pass(
        &mut self,
        data: &mut [f64],
        inverse: bool,
        scale: Option<(&[f64], &[f64])>,
        fill: Option<&RowFill<'_>>,
    ) {
        let t = self.threads();
        self.ensure_work(t);
        let ax = &self.along_row;
        #[cfg(feature = "parallel")]
        if t > 1 {
            use rayon::prelude::*;
            let n = ax.len;
            let block = 2 * PAIR_BLOCK * n;
            let share = data.len().div_ceil(block).div_ceil(t) * block;
            data.par_chunks_mut(share)
                .zip(self.work.par_iter_mut())
                .enumerate()
                .for_each(|(i, (part, w))| {
                    RowsPart {
                        ax,
                        w,
                        part,
                        first: i * share / n,
                        inverse,
                        scale,
                        fill,
                    }
                    .run();
                });
            return;
        }
        RowsPart {
            ax,
            w: &mut self.work[0],
            part: data,
            first: 0,
            inverse,
            scale,
            fill,
        }
        .run();
    }

    /// The 1-D transform along every column: columns `2i` and `2i + 1` share one complex FFT,
    /// in blocks of [`PAIR_BLOCK`] pairs gathered and scattered row by row, so every access
    /// to the array is a contiguous run of `2 PAIR_BLOCK` values of a row (no transpose). The
    /// columns are shared among [`Dct2d::threads`] threads in runs of whole blocks: each row is
    /// split into one segment per thread, so every thread owns its columns of every row.
    /// Frequencies `k` and `n - k` are made in one loop (the DCT-III's inputs at both are made
    /// of rows `k` and `n - k`, the DCT-II's outputs of the spectra's values at both), so each
    /// row and each spectrum value of a block is read once ([`Block`]). Written as zips over
    /// the spectra and the rows' pairs (no indexing, no bounds checks), the column pass's own
    /// work (without its FFTs) went from about 0.9 to 0.73 ms per pass at 1024^2.
    fn cols_pass(&mut self, data: &mut [f64], inverse: bool) {
        let t = self.threads();
        self.ensure_work(t);
        let cols = self.cols;
        let block = 2 * PAIR_BLOCK;
        let share = cols.div_ceil(block).div_ceil(t) * block;
        let parts = cols.div_ceil(share);
        let mut segs: Vec<Vec<&mut [f64]>> =
            (0..parts).map(|_| Vec::with_capacity(self.rows)).collect();
        for row in data.chunks_exact_mut(cols) {
            for (seg, part) in row.chunks_mut(share).zip(segs.iter_mut()) {
                part.push(seg);
            }
        }
        let ax = &self.along_col;
        #[cfg(feature = "parallel")]
        if parts > 1 {
            use rayon::prelude::*;
            segs.par_iter_mut()
                .zip(self.work.par_iter_mut())
                .for_each(|(rows, w)| cols_part(ax, w, rows, inverse));
            return;
        }
        for (rows, w) in segs.iter_mut().zip(self.work.iter_mut()) {
            cols_part(ax, w, rows, inverse);
        }
    }
}

/// One share of [`Dct2d::rows_pass`]: the whole rows of `part`, starting at row `first` of the
/// array. [`RowsPart::run`] compiles it for the CPU's vector instructions (its loops are plain
/// scalar code that the compiler vectorises for the instructions each copy is compiled for).
struct RowsPart<'a, 'f> {
    ax: &'a Axis,
    w: &'a mut Work,
    part: &'a mut [f64],
    first: usize,
    inverse: bool,
    scale: Option<(&'a [f64], &'a [f64])>,
    fill: Option<&'a RowFill<'f>>,
}

impl RowsPart<'_, '_> {
    fn run(self) {
        dots::arch().dispatch(self);
    }
}

impl pulp::WithSimd for RowsPart<'_, '_> {
    type Output = ();
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) {
        rows_part_in(self);
    }
}

/// The body of [`RowsPart`], inlined into each instruction set's copy.
#[inline(always)]
fn rows_part_in(task: RowsPart<'_, '_>) {
    let RowsPart {
        ax,
        w,
        part,
        first,
        inverse,
        scale,
        fill,
    } = task;
    let n = ax.len;
    let plan = if inverse { &ax.inv } else { &ax.fwd };
    let mut live = [0usize; PAIR_BLOCK];
    for (b, block) in part.chunks_mut(2 * PAIR_BLOCK * n).enumerate() {
        let r0 = first + 2 * PAIR_BLOCK * b;
        if let Some(fill) = fill {
            block.fill(0.0);
            fill(r0, block);
        }
        if let Some((rs, cs)) = scale {
            for (row, &r) in block.chunks_exact_mut(n).zip(&rs[r0..]) {
                for (v, &c) in row.iter_mut().zip(cs) {
                    *v *= r * c;
                }
            }
        }
        let mut count = 0;
        for (p, two) in block.chunks(2 * n).enumerate() {
            if any_nonzero(two) {
                live[count] = p;
                count += 1;
            }
        }
        if count == 0 {
            continue;
        }
        let buf = &mut w.buf[..count * n];
        for (z, &p) in buf.chunks_exact_mut(n).zip(&live[..count]) {
            let two = &block[2 * n * p..(2 * n * (p + 1)).min(block.len())];
            let (ra, rb) = two.split_at(n);
            let rb = if rb.is_empty() { &w.zeros[..] } else { rb };
            if inverse {
                ax.dct3_pack(z, ra, rb);
            } else {
                ax.dct2_pack(z, ra, rb);
            }
        }
        plan.process_with_scratch(buf, &mut w.scratch);
        for (z, &p) in buf.chunks_exact(n).zip(&live[..count]) {
            let end = (2 * n * (p + 1)).min(block.len());
            let two = &mut block[2 * n * p..end];
            let (ra, rb) = two.split_at_mut(n);
            let rb = if rb.is_empty() { &mut w.spare[..] } else { rb };
            if inverse {
                ax.dct3_unpack(z, ra, rb);
            } else {
                ax.dct2_unpack(z, ra, rb);
            }
        }
    }
}

/// Whether some value of `v` is not zero (either sign; a NaN counts, as with `v != 0.0`): an
/// OR of the bits without the sign over blocks of 64, which the compiler vectorises, stopping
/// at the first block that has one. Value by value with a branch each, the row pass's check
/// for all-zero pairs (sparse histograms) was 3% of a 1024^2 kde2d.
#[inline(always)]
fn any_nonzero(v: &[f64]) -> bool {
    v.chunks(64)
        .any(|c| c.iter().fold(0u64, |acc, &x| acc | (x.to_bits() << 1)) != 0)
}

/// [`Dct2d::cols_pass`] over the columns of `rows`, one segment of every row of the array (all
/// of the same width).
fn cols_part(ax: &Axis, wk: &mut Work, rows: &mut [&mut [f64]], inverse: bool) {
    struct Op<'a, 'r, 'd> {
        ax: &'a Axis,
        wk: &'a mut Work,
        rows: &'r mut [&'d mut [f64]],
        inverse: bool,
    }
    impl pulp::WithSimd for Op<'_, '_, '_> {
        type Output = ();
        #[inline(always)]
        fn with_simd<S: pulp::Simd>(self, _: S) {
            cols_part_in(self.ax, self.wk, self.rows, self.inverse);
        }
    }
    dots::arch().dispatch(Op {
        ax,
        wk,
        rows,
        inverse,
    });
}

/// The body of [`cols_part`] (see [`rows_part_in`]).
#[inline(always)]
fn cols_part_in(ax: &Axis, wk: &mut Work, rows: &mut [&mut [f64]], inverse: bool) {
    let n = ax.len;
    let Some(width) = rows.first().map(|r| r.len()) else {
        return;
    };
    let plan = if inverse { &ax.inv } else { &ax.fwd };
    for c0 in (0..width).step_by(2 * PAIR_BLOCK) {
        let w = (2 * PAIR_BLOCK).min(width - c0);
        let stride = n + PAD;
        let buf = &mut wk.buf[..w.div_ceil(2) * stride];
        let block = Block {
            seg: c0..c0 + w,
            stride,
        };
        if inverse {
            block.gather_dct3(ax, buf, rows);
        } else {
            block.gather_dct2(ax, buf, rows);
        }
        for z in buf.chunks_mut(stride) {
            plan.process_with_scratch(&mut z[..n], &mut wk.scratch);
        }
        if inverse {
            block.scatter_dct3(ax, buf, rows);
        } else {
            block.scatter_dct2(ax, buf, rows);
        }
    }
}

/// One block of the column pass: the columns `seg` of every row, whose pairs `(2i, 2i + 1)`
/// (relative to the block) share the spectrum `buf[i stride ..][..n]`, an odd last column
/// with a zero partner. Every loop below walks the spectra together with the pairs of a row
/// (zips, without bounds checks), and each reads or writes the rows it needs for a set of
/// frequencies once: rows `k` and `n - k` where both make (or come from) the values at `k`
/// and `n - k`, and four rows at a time for the plain reorderings, which put rows
/// `4j, 4j + 2` and `4j + 3, 4j + 1` in neighbouring slots.
struct Block {
    seg: std::ops::Range<usize>,
    stride: usize,
}

impl Block {
    /// The number of whole column pairs, and whether there is an odd last column.
    #[inline(always)]
    fn pairs(&self) -> (usize, bool) {
        let w = self.seg.len();
        (w / 2, w % 2 == 1)
    }

    /// The DCT-II input of the block: Makhoul's reordering of every column pair, `z_i[slot(m)]
    /// = (x_m[2i], x_m[2i + 1])`.
    #[inline(always)]
    fn gather_dct2(&self, ax: &Axis, buf: &mut [C64], rows: &[&mut [f64]]) {
        let (n, stride, seg) = (ax.len, self.stride, self.seg.clone());
        let (whole, odd) = self.pairs();
        let mut m = 0;
        // Rows 4j, 4j + 1, 4j + 2, 4j + 3 go to slots e, o, e + 1, o - 1.
        while n.is_multiple_of(4) && m < n {
            let (e, o) = (m / 2, n - 1 - m / 2);
            for ahead in rows.iter().skip(m + AHEAD).take(4) {
                prefetch(&ahead[seg.clone()]);
            }
            let r: [&[f64]; 4] = std::array::from_fn(|j| &rows[m + j][seg.clone()]);
            for ((((z, p0), p1), p2), p3) in buf
                .chunks_exact_mut(stride)
                .zip(r[0].chunks_exact(2))
                .zip(r[1].chunks_exact(2))
                .zip(r[2].chunks_exact(2))
                .zip(r[3].chunks_exact(2))
            {
                let lo = &mut z[e..e + 2];
                lo[0] = C64::new(p0[0], p0[1]);
                lo[1] = C64::new(p2[0], p2[1]);
                let hi = &mut z[o - 1..o + 1];
                hi[0] = C64::new(p3[0], p3[1]);
                hi[1] = C64::new(p1[0], p1[1]);
            }
            m += 4;
        }
        for (m, row) in rows.iter().enumerate().skip(m) {
            let slot = ax.slot(m);
            for (z, p) in buf
                .chunks_exact_mut(stride)
                .zip(row[seg.clone()].chunks_exact(2))
            {
                z[slot] = C64::new(p[0], p[1]);
            }
        }
        if odd {
            let z = &mut buf[whole * stride..][..n];
            for (m, row) in rows.iter().enumerate() {
                z[ax.slot(m)] = C64::new(row[seg.end - 1], 0.0);
            }
        }
    }

    /// The DCT-III outputs of the block from its transformed spectra: Makhoul's order undone,
    /// `(x_m[2i], x_m[2i + 1]) = z_i[slot(m)]` (the mirror of [`Block::gather_dct2`]).
    #[inline(always)]
    fn scatter_dct3(&self, ax: &Axis, buf: &[C64], rows: &mut [&mut [f64]]) {
        let (n, stride, seg) = (ax.len, self.stride, self.seg.clone());
        let (whole, odd) = self.pairs();
        let mut m = 0;
        while n.is_multiple_of(4) && m < n {
            let (e, o) = (m / 2, n - 1 - m / 2);
            let [r0, r1, r2, r3] = &mut rows[m..m + 4] else {
                unreachable!("four rows")
            };
            for ((((z, p0), p1), p2), p3) in buf
                .chunks_exact(stride)
                .zip(r0[seg.clone()].chunks_exact_mut(2))
                .zip(r1[seg.clone()].chunks_exact_mut(2))
                .zip(r2[seg.clone()].chunks_exact_mut(2))
                .zip(r3[seg.clone()].chunks_exact_mut(2))
            {
                let (lo, hi) = (&z[e..e + 2], &z[o - 1..o + 1]);
                (p0[0], p0[1]) = (lo[0].re, lo[0].im);
                (p2[0], p2[1]) = (lo[1].re, lo[1].im);
                (p3[0], p3[1]) = (hi[0].re, hi[0].im);
                (p1[0], p1[1]) = (hi[1].re, hi[1].im);
            }
            m += 4;
        }
        for (m, row) in rows.iter_mut().enumerate().skip(m) {
            let slot = ax.slot(m);
            for (z, p) in buf
                .chunks_exact(stride)
                .zip(row[seg.clone()].chunks_exact_mut(2))
            {
                (p[0], p[1]) = (z[slot].re, z[slot].im);
            }
        }
        if odd {
            let z = &buf[whole * stride..][..n];
            for (m, row) in rows.iter_mut().enumerate() {
                row[seg.end - 1] = z[ax.slot(m)].re;
            }
        }
    }

    /// The DCT-III input of the block at frequencies `k` and `n - k`, both made of rows `k`
    /// and `n - k` ([`dct3_in`]; `X_n = 0` for `k = 0`), for `k = 0 ..= n / 2`.
    #[inline(always)]
    fn gather_dct3(&self, ax: &Axis, buf: &mut [C64], rows: &[&mut [f64]]) {
        let (n, stride, seg) = (ax.len, self.stride, self.seg.clone());
        let (whole, odd) = self.pairs();
        let (c, s) = ax.tw(0);
        for (z, p) in buf
            .chunks_exact_mut(stride)
            .zip(rows[0][seg.clone()].chunks_exact(2))
        {
            z[0] = dct3_in(c, s, (p[0], 0.0), (p[1], 0.0));
        }
        if odd {
            buf[whole * stride] = dct3_in(c, s, (rows[0][seg.end - 1], 0.0), (0.0, 0.0));
        }
        for k in 1..=n / 2 {
            let kb = n - k;
            if k + 2 * AHEAD <= kb {
                prefetch(&rows[k + AHEAD][seg.clone()]);
                prefetch(&rows[kb - AHEAD][seg.clone()]);
            }
            let ((c, s), (cb, sb)) = (ax.tw(k), ax.tw(kb));
            let (a, b) = (&rows[k][seg.clone()], &rows[kb][seg.clone()]);
            let spectra = buf.chunks_exact_mut(stride);
            if kb == k {
                for ((z, pa), pb) in spectra.zip(a.chunks_exact(2)).zip(b.chunks_exact(2)) {
                    z[k] = dct3_in(c, s, (pa[0], pb[0]), (pa[1], pb[1]));
                }
            } else {
                for ((z, pa), pb) in spectra.zip(a.chunks_exact(2)).zip(b.chunks_exact(2)) {
                    z[k] = dct3_in(c, s, (pa[0], pb[0]), (pa[1], pb[1]));
                    z[kb] = dct3_in(cb, sb, (pb[0], pa[0]), (pb[1], pa[1]));
                }
            }
            if odd {
                let (x, y) = (a[2 * whole], b[2 * whole]);
                let z = &mut buf[whole * stride..][..n];
                z[k] = dct3_in(c, s, (x, y), (0.0, 0.0));
                if kb != k {
                    z[kb] = dct3_in(cb, sb, (y, x), (0.0, 0.0));
                }
            }
        }
    }

    /// The DCT-II outputs of the block from its transformed spectra: rows `k` and `n - k`
    /// both from the spectra's values at `k` and `n - k` ([`dct2_out`]), for `k = 0 ..= n / 2`.
    #[inline(always)]
    fn scatter_dct2(&self, ax: &Axis, buf: &[C64], rows: &mut [&mut [f64]]) {
        let (n, stride, seg) = (ax.len, self.stride, self.seg.clone());
        let (whole, odd) = self.pairs();
        for k in 0..=n / 2 {
            let kb = (n - k) % n;
            let ((c, s), (cb, sb)) = (ax.tw(k), ax.tw(kb));
            if kb == k {
                let row = &mut rows[k][seg.clone()];
                for (z, p) in buf.chunks_exact(stride).zip(row.chunks_exact_mut(2)) {
                    (p[0], p[1]) = dct2_out(c, s, z[k], z[k]);
                }
                if odd {
                    let z = &buf[whole * stride..][..n];
                    row[2 * whole] = dct2_out(c, s, z[k], z[k]).0;
                }
                continue;
            }
            let (lo, hi) = rows.split_at_mut(kb);
            let (a, b) = (&mut lo[k][seg.clone()], &mut hi[0][seg.clone()]);
            for ((z, pa), pb) in buf
                .chunks_exact(stride)
                .zip(a.chunks_exact_mut(2))
                .zip(b.chunks_exact_mut(2))
            {
                let (zk, zb) = (z[k], z[kb]);
                (pa[0], pa[1]) = dct2_out(c, s, zk, zb);
                (pb[0], pb[1]) = dct2_out(cb, sb, zb, zk);
            }
            if odd {
                let z = &buf[whole * stride..][..n];
                a[2 * whole] = dct2_out(c, s, z[k], z[kb]).0;
                b[2 * whole] = dct2_out(cb, sb, z[kb], z[k]).0;
            }
        }
    }
}

/// Rows of a column block fetched ahead of their use by [`prefetch`].
const AHEAD: usize = 8;

/// Asks the CPU to start loading the cache lines of `v` into the first-level cache (x86-64;
/// a no-op elsewhere). The column pass's gathers walk down a block's rows, one run of 256
/// bytes per row 8 KiB apart at 1024^2 (two such walks for the DCT-III, from both ends), from
/// an array that has left the second-level cache since the row pass wrote it; asking
/// [`AHEAD`] rows ahead made a 1024^2 kde2d about 4% faster on this shared host (median of
/// 40, eight alternating rounds; most where the host was busy). The scatters write the rows
/// they have just read or will overwrite whole, and fetching ahead there did not help.
#[inline(always)]
fn prefetch(v: &[f64]) {
    #[cfg(target_arch = "x86_64")]
    if let Some(sse) = pulp::core_arch::x86::Sse::try_new() {
        for line in v.chunks(8) {
            sse._mm_prefetch::<{ core::arch::x86_64::_MM_HINT_T0 }>(line.as_ptr().cast());
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = v;
}

/// The unnormalised 2-D DCT-II of the row-major `rows x cols` array `data`, in place (formula in
/// the crate docs). `O(rows cols log(rows cols))`. Plans on every call: use [`Dct2d`] to
/// transform many arrays.
///
/// # Panics
///
/// If `data.len() != rows * cols` (a caller's bug, not a data condition).
pub fn dct2_2d(data: &mut [f64], rows: usize, cols: usize) {
    if data.is_empty() && rows * cols == 0 {
        return;
    }
    Dct2d::new(rows.max(1), cols.max(1)).dct2(data);
}

/// The unnormalised 2-D DCT-III of the row-major `rows x cols` array `data`, in place: the
/// inverse of [`dct2_2d`] up to the factor `(rows / 2) (cols / 2)` (formula in the crate docs).
/// `O(rows cols log(rows cols))`. Plans on every call: use [`Dct2d`] to transform many arrays.
///
/// # Panics
///
/// If `data.len() != rows * cols`.
pub fn dct3_2d(data: &mut [f64], rows: usize, cols: usize) {
    if data.is_empty() && rows * cols == 0 {
        return;
    }
    Dct2d::new(rows.max(1), cols.max(1)).dct3(data);
}

/// The unnormalised 1-D DCT-II `X_k = sum_m x_m cos(pi k (2m + 1) / 2n)` of `data`, in place.
pub fn dct2(data: &mut [f64]) {
    if data.is_empty() {
        return;
    }
    Dct2d::new(1, data.len()).rows_pass(data, false, None, None);
}

/// The unnormalised 1-D DCT-III `x_m = X_0 / 2 + sum_{k >= 1} X_k cos(pi k (2m + 1) / 2n)` of
/// `data`, in place: `dct3(dct2(x)) = (n / 2) x`.
pub fn dct3(data: &mut [f64]) {
    if data.is_empty() {
        return;
    }
    Dct2d::new(1, data.len()).rows_pass(data, true, None, None);
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn a_filled_transform_equals_the_transform_of_the_filled_array() {
        for &(rows, cols) in &[(256, 256), (301, 257), (67, 16), (1, 9)] {
            let value = |r: usize, c: usize| {
                // Sparse, like a histogram: zero row pairs are skipped after the fill.
                if (r / 7) % 3 == 1 || !(r * 31 + c * 17).is_multiple_of(5) {
                    0.0
                } else {
                    ((r * cols + c) % 13) as f64
                }
            };
            let mut plan = Dct2d::new(rows, cols);
            let mut want: Vec<f64> = (0..rows * cols)
                .map(|i| value(i / cols, i % cols))
                .collect();
            plan.dct2(&mut want);
            let mut got = vec![f64::NAN; rows * cols];
            plan.dct2_filled(&mut got, &|first, block: &mut [f64]| {
                assert!(block.iter().all(|&v| v == 0.0), "blocks arrive zeroed");
                assert_eq!(block.len() % cols, 0, "whole rows");
                for (i, v) in block.iter_mut().enumerate() {
                    *v = value(first + i / cols, i % cols);
                }
            });
            assert_eq!(got, want, "{rows} x {cols}");
        }
    }

    #[test]
    fn any_nonzero_is_value_by_value_inequality() {
        for len in [0, 1, 63, 64, 65, 200] {
            let mut v = vec![0.0; len];
            assert!(!any_nonzero(&v));
            if len == 0 {
                continue;
            }
            v[len - 1] = -0.0;
            assert!(!any_nonzero(&v), "-0.0 is zero");
            for x in [f64::MIN_POSITIVE / 4.0, -1.0, f64::NAN, f64::INFINITY] {
                v[len / 2] = x;
                assert_eq!(any_nonzero(&v), v.iter().any(|&y| y != 0.0), "{x} at {len}");
                v[len / 2] = 0.0;
            }
        }
    }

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

    #[cfg(feature = "parallel")]
    #[test]
    fn threads_share_large_transforms_without_changing_a_bit() {
        // Square, rectangular and odd shapes above the parallel threshold; three threads, so
        // the last share of rows and of columns is the short one.
        for &(rows, cols) in &[(256, 256), (301, 257), (128, 1030)] {
            let x = data(rows, cols);
            let run = |threads: usize, inverse: bool| {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap();
                pool.install(|| {
                    let mut plan = Dct2d::new(rows, cols);
                    assert_eq!(plan.threads() > 1, threads > 1);
                    let mut y = x.clone();
                    if inverse {
                        let rs: Vec<f64> = (0..rows).map(|m| 1.0 / (1 + m) as f64).collect();
                        let cs: Vec<f64> = (0..cols).map(|q| 0.5 + q as f64).collect();
                        plan.dct3_scaled(&mut y, &rs, &cs);
                    } else {
                        plan.dct2(&mut y);
                    }
                    y
                })
            };
            for inverse in [false, true] {
                assert_eq!(run(1, inverse), run(3, inverse), "{rows}x{cols} {inverse}");
            }
        }
    }

    #[test]
    fn a_kept_plan_transforms_bit_for_bit_as_a_fresh_one() {
        // Shapes no other test uses, so the plans taken here are the ones dropped here.
        for (rows, cols) in [(40, 40), (24, 56), (3, 130)] {
            let x: Vec<f64> = (0..rows * cols)
                .map(|i| ((i * 37) % 101) as f64 - 50.0)
                .collect();
            let run = |plan: &mut Dct2d| {
                let mut y = x.clone();
                plan.dct2(&mut y);
                plan.dct3_scaled(&mut y, &vec![0.5; rows], &vec![2.0; cols]);
                y.iter().map(|v| v.to_bits()).collect::<Vec<u64>>()
            };
            let fresh = run(&mut Dct2d::new(rows, cols));
            for _ in 0..3 {
                // The previous plan was dropped, so this one is (very likely) the kept one.
                assert_eq!(run(&mut Dct2d::new(rows, cols)), fresh, "{rows} x {cols}");
            }
        }
        // Many shapes: at most PLANS_KEPT are kept, and releasing them frees them.
        for k in 1..=2 * PLANS_KEPT {
            drop(Dct2d::new(k, 2 * k));
        }
        assert!(lock_plans().len() <= PLANS_KEPT);
        release_spares();
    }

    #[test]
    fn zero_row_pairs_are_skipped_without_changing_the_result() {
        // Zero pairs inside a block, a block of only zero pairs, a lone zero partner and an
        // odd last row, in both directions.
        for &(rows, cols) in &[(67, 16), (40, 8), (5, 4)] {
            let mut x = data(rows, cols);
            for (m, row) in x.chunks_exact_mut(cols).enumerate() {
                if m % 7 < 3 || (32..66).contains(&m) || m == rows - 1 {
                    row.fill(0.0);
                }
            }
            let mut y = x.clone();
            dct2_2d(&mut y, rows, cols);
            let scale: f64 = x.iter().map(|v| v.abs()).sum();
            let d = max_diff(&y, &direct_dct2(&x, rows, cols));
            assert!(d < 1e-12 * scale, "dct2 {rows}x{cols}: {d:e} of {scale:e}");
            let mut z = x.clone();
            dct3_2d(&mut z, rows, cols);
            let d = max_diff(&z, &direct_dct3(&x, rows, cols));
            assert!(d < 1e-12 * scale, "dct3 {rows}x{cols}: {d:e} of {scale:e}");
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
    fn a_plan_reused_gives_the_functions_results() {
        for &(rows, cols) in &[(8, 16), (7, 5), (1, 9), (32, 32)] {
            let mut plan = Dct2d::new(rows, cols);
            for seed in 0..2 {
                let x: Vec<f64> = data(rows, cols).iter().map(|v| v + seed as f64).collect();
                let (mut a, mut b) = (x.clone(), x.clone());
                dct2_2d(&mut a, rows, cols);
                plan.dct2(&mut b);
                assert_eq!(a, b);
                dct3_2d(&mut a, rows, cols);
                plan.dct3(&mut b);
                assert_eq!(a, b);
            }
        }
    }

    #[test]
    fn large_rectangular_arrays_invert() {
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
