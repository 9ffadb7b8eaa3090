//! The plug-in chain's double sums as a Chebyshev series in the diffusion time, so that every
//! `psi` at a time in an interval `[lo, hi]` costs `O(R^2)` once one projection of the spectrum
//! (`O(n^2 R)`, a matrix product) is made, instead of a sweep over the `n x n` coefficients.
//!
//! Every sum of the chain is, for a time `s` and powers `i, j <= 5`,
//!
//! ```text
//! S_ij(s) = sum_l sum_k l^(2i) W_s(l) k^(2j) W_s(k) A_lk^2,      W_s(m) = c_m exp(-pi^2 m^2 s)
//! ```
//!
//! (`c_m` the reference's constant factors), and `m^(2p) W_s(m) = (-pi^2)^(-p) d^p/ds^p W_s(m)`,
//! so `(-pi^2)^(i+j) S_ij(s)` is the mixed derivative `d^i/ds1^i d^j/ds2^j F(s, s)` of
//! `F(s1, s2) = sum_l sum_k W_s1(l) W_s2(k) A_lk^2`. On `[lo, hi]`, with `s = mid + half sigma`,
//! each weight is a Chebyshev series in `sigma` whose coefficients are modified Bessel functions
//! (`exp(-b sigma) = I_0(b) + 2 sum_q (-1)^q I_q(b) T_q(sigma)`, `b = pi^2 m^2 half`):
//!
//! ```text
//! W_s(m) = sum_q g_q(m) T_q(sigma),   g_q(m) = c_m exp(-pi^2 m^2 lo) (2 - [q = 0]) (-1)^q ive_q(b)
//! ```
//!
//! (`ive_q(b) = exp(-b) I_q(b)`), hence `F(s1, s2) = sum_p sum_q T_p(sigma1) T_q(sigma2) P_pq`
//! with `P = G^T (A^2) G` and `d^i/ds1^i d^j/ds2^j F = half^-(i+j) sum_pq T_p^(i) T_q^(j) P_pq`.
//!
//! **Accuracy.** Each frequency keeps as many terms as its highest `b` needs for the truncated
//! series of every derivative up to order 5 to be within [`SERIES_EPS`] of that derivative's
//! largest value on the interval (the tail bound `sum_(q >= R) |g_q| T_q^(d)(1)`, with
//! `T_q^(d)(1) = prod_(k < d) (q^2 - k^2) / (2k + 1)` the largest value of `T_q^(d)` on
//! `[-1, 1]`). The error of a sum is then at most a few `SERIES_EPS` times the same sum at
//! `lo` (all its terms are non-negative and largest there): on the bench spectrum at 1024^2,
//! `[t / 1.6, 1.6 t]`, every `psi` agrees with the direct sum to `3e-14` relative (tested at
//! 256^2 in this module).

use std::f64::consts::PI;

use grovemap_dct::{GridBuffer, PANEL_WIDTH, four_rows_by_panel};

use super::kernel::exp_neg;

/// Each truncated series is within this fraction of the largest value on the interval of
/// every derivative it stands for (orders 0 to [`MAX_ORDER`]).
pub(super) const SERIES_EPS: f64 = 1e-15;
/// The highest derivative in one time the chain takes (order 5).
const MAX_ORDER: usize = 5;
/// The most terms a series may have: beyond that the direct sweeps are cheaper.
const MAX_TERMS: usize = 128;
/// The largest `b = pi^2 m^2 half` a series is made for (about 110 terms at the tolerance):
/// the Bessel sequence is computed to `MAX_TERMS + 64` terms, which are decaying there.
const MAX_B: f64 = 150.0;
/// Frequencies per chunk: each chunk keeps the terms its highest frequency needs.
const CHUNK: usize = 128;
/// Rows of the spectrum squared at a time for the projection: 16 rows of 1024 are 128 KiB,
/// which stay in the second-level cache while every chunk's panels pass over them (64 rows
/// measured about 0.3 ms slower at 1024^2).
const ROW_BLOCK: usize = 16;

/// The chunks of a series on `[lo, hi]` over the first `len` frequencies, and what the
/// projection costs: decided before the projection is made.
#[derive(Debug, Clone)]
pub(super) struct ExpansionPlan {
    lo: f64,
    hi: f64,
    len: usize,
    /// Terms kept by each chunk of [`CHUNK`] frequencies (non-decreasing).
    chunk_terms: Vec<usize>,
}

impl ExpansionPlan {
    /// The plan for frequencies `0..len` on `[lo, hi]` (`0 < lo < hi`), or `None` if a
    /// frequency would need more than [`MAX_TERMS`] terms.
    pub(super) fn new(len: usize, lo: f64, hi: f64) -> Option<Self> {
        if !(lo > 0.0 && hi > lo && hi.is_finite()) || len == 0 {
            return None;
        }
        let half = (hi - lo) / 2.0;
        let chunk_terms = (0..len.div_ceil(CHUNK))
            .map(|c| {
                let m = ((c + 1) * CHUNK).min(len) - 1;
                terms_needed(b_of(m, half))
            })
            .collect::<Option<Vec<usize>>>()?;
        Some(Self {
            lo,
            hi,
            len,
            chunk_terms,
        })
    }

    /// Multiply-adds of the projection (its first product dominates: `len` rows times the
    /// terms of every frequency).
    pub(super) fn cost(&self) -> f64 {
        let per_row: usize = self
            .chunk_terms
            .iter()
            .enumerate()
            .map(|(c, &r)| r * (((c + 1) * CHUNK).min(self.len) - c * CHUNK))
            .sum();
        (per_row * self.len) as f64
    }

    /// The expansion of the sums over the squares of the first `len` rows and columns of
    /// `a` (`n x n`, row `l`, column `k`), with the constant factor `c_m` of every weight in
    /// `pref` (at least `len` long).
    pub(super) fn build(&self, a: &[f64], n: usize, pref: &[f64]) -> PsiExpansion {
        let (len, lo) = (self.len, self.lo);
        let half = (self.hi - self.lo) / 2.0;
        let r = self.chunk_terms.last().copied().unwrap_or(1);
        let tiles = r.div_ceil(PANEL_WIDTH);
        let chunks = self.chunk_terms.len();
        let chunk = |c: usize| (c * CHUNK, ((c + 1) * CHUNK).min(len), self.chunk_terms[c]);
        // The series' coefficients twice: as panels `gp[(t len + m) W + c]` for the term
        // `q = t W + c` (W = PANEL_WIDTH), and transposed, `gt[q len + m]`. Terms beyond a
        // chunk's count stay zero.
        // (The three large buffers are the grid buffers that the previous estimate of the same
        // size left as spares: allocated afresh, each is about 100 page faults at 1024^2.)
        let mut gp = GridBuffer::zeroed(tiles * len * PANEL_WIDTH);
        let mut gt = GridBuffer::zeroed(tiles * PANEL_WIDTH * len);
        for c in 0..chunks {
            let (m0, m1, rc) = chunk(c);
            for m8 in (m0..m1).step_by(BESSEL_LANES) {
                let ms: [usize; BESSEL_LANES] = std::array::from_fn(|i| (m8 + i).min(m1 - 1));
                let ive = scaled_bessel_lanes(ms.map(|m| b_of(m, half)), rc);
                let lanes = BESSEL_LANES.min(m1 - m8);
                let scale: [f64; BESSEL_LANES] = std::array::from_fn(|lane| {
                    let mf = ms[lane] as f64;
                    pref[ms[lane]] * exp_neg(PI * PI * mf * mf * lo)
                });
                // Term by term, the lanes' values side by side: `gt`'s rows are `len`
                // apart (a multiple of 4 KiB at large grids, so they share a first-level cache
                // set), and each of its cache lines is written once, whole.
                for (q, iv) in ive.iter().enumerate() {
                    let sign = if q % 2 == 0 { 1.0 } else { -1.0 };
                    let two = if q == 0 { 1.0 } else { 2.0 };
                    let (t, col) = (q / PANEL_WIDTH, q % PANEL_WIDTH);
                    let row = &mut gt[q * len + m8..q * len + m8 + lanes];
                    for (lane, g_out) in row.iter_mut().enumerate() {
                        let g = scale[lane] * two * sign * iv[lane];
                        gp[(t * len + m8 + lane) * PANEL_WIDTH + col] = g;
                        *g_out = g;
                    }
                }
            }
        }
        let zeros = vec![0.0; len];
        // Y = (A^2) G as panels `yp[(t len + l) W + c]`: a block of squared rows at a time;
        // each chunk's panel (CHUNK rows of W values) stays in the first-level cache while
        // the block's rows pass four at a time.
        let mut yp = GridBuffer::zeroed(tiles * len * PANEL_WIDTH);
        let mut sq = GridBuffer::for_overwrite(ROW_BLOCK * len);
        for l0 in (0..len).step_by(ROW_BLOCK) {
            let rows = ROW_BLOCK.min(len - l0);
            for (dst, l) in sq.chunks_exact_mut(len).zip(l0..l0 + rows) {
                for (d, &v) in dst.iter_mut().zip(&a[l * n..l * n + len]) {
                    *d = v * v;
                }
            }
            for c in 0..chunks {
                let (k0, k1, rc) = chunk(c);
                for t in 0..rc.div_ceil(PANEL_WIDTH) {
                    let panel = &gp[(t * len + k0) * PANEL_WIDTH..(t * len + k1) * PANEL_WIDTH];
                    let vectors = (rc - t * PANEL_WIDTH).div_ceil(4).min(3);
                    for i4 in (0..rows).step_by(4) {
                        let four: [&[f64]; 4] = std::array::from_fn(|i| {
                            if i4 + i < rows {
                                &sq[(i4 + i) * len + k0..(i4 + i) * len + k1]
                            } else {
                                &zeros[k0..k1]
                            }
                        });
                        let out = four_rows_by_panel(four, panel, vectors);
                        for (i, o) in out.iter().enumerate().take(rows - i4) {
                            let at = (t * len + l0 + i4 + i) * PANEL_WIDTH;
                            for (y, v) in yp[at..at + PANEL_WIDTH].iter_mut().zip(o) {
                                *y += v;
                            }
                        }
                    }
                }
            }
        }
        // P = G^T Y: four terms `p` at a time against every panel of Y, chunk by chunk of
        // rows (a chunk of rows carries only its own terms).
        let width = tiles * PANEL_WIDTH;
        let mut p = vec![0.0; width * width];
        for c in 0..chunks {
            let (l0, l1, rc) = chunk(c);
            for p4 in (0..rc).step_by(4) {
                let four: [&[f64]; 4] =
                    std::array::from_fn(|i| &gt[(p4 + i) * len + l0..(p4 + i) * len + l1]);
                for t in 0..tiles {
                    let panel = &yp[(t * len + l0) * PANEL_WIDTH..(t * len + l1) * PANEL_WIDTH];
                    let out = four_rows_by_panel(four, panel, 3);
                    for (i, o) in out.iter().enumerate() {
                        let at = (p4 + i) * width + t * PANEL_WIDTH;
                        for (pv, v) in p[at..at + PANEL_WIDTH].iter_mut().zip(o) {
                            *pv += v;
                        }
                    }
                }
            }
        }
        PsiExpansion {
            lo,
            hi: self.hi,
            mid: (self.lo + self.hi) / 2.0,
            half,
            terms: width,
            p,
        }
    }
}

/// The chain's sums on one interval of times (see the module docs): `P = G^T (A^2) G`.
#[derive(Debug, Clone)]
pub(super) struct PsiExpansion {
    lo: f64,
    hi: f64,
    mid: f64,
    half: f64,
    terms: usize,
    /// `P[p terms + q]`, `p` the row (y) frequency's term, `q` the column (x) frequency's.
    p: Vec<f64>,
}

impl PsiExpansion {
    /// Whether `s` lies in the interval.
    pub(super) fn covers(&self, s: f64) -> bool {
        s >= self.lo && s <= self.hi
    }

    /// `d^i/ds1^i d^j/ds2^j F(s, s) = (-pi^2)^(i+j) S_ij(s)` for each `(i, j, s)` of `nodes`:
    /// rows (y frequencies `l`) carry `i`, columns (x frequencies `k`) carry `j`. Every `s`
    /// must be covered; nodes at the same time share one table of Chebyshev derivatives.
    pub(super) fn derivatives(&self, nodes: &[(u32, u32, f64)]) -> Vec<f64> {
        let r = self.terms;
        let mut table: Option<(f64, [Vec<f64>; MAX_ORDER + 1])> = None;
        nodes
            .iter()
            .map(|&(i, j, s)| {
                debug_assert!(self.covers(s) && i as usize <= MAX_ORDER && j as usize <= MAX_ORDER);
                if table
                    .as_ref()
                    .is_none_or(|(at, _)| at.to_bits() != s.to_bits())
                {
                    let sigma = ((s - self.mid) / self.half).clamp(-1.0, 1.0);
                    table = Some((s, chebyshev_derivatives(sigma, r)));
                }
                let t = table
                    .as_ref()
                    .map(|(_, t)| t)
                    .unwrap_or_else(|| unreachable!());
                let (ti, tj) = (&t[i as usize], &t[j as usize]);
                let sum: f64 = self
                    .p
                    .chunks_exact(r)
                    .zip(ti)
                    .map(|(row, &a)| a * row.iter().zip(tj).map(|(p, b)| p * b).sum::<f64>())
                    .sum();
                sum / self.half.powi((i + j) as i32)
            })
            .collect()
    }
}

/// `b = pi^2 m^2 half` of frequency `m`.
fn b_of(m: usize, half: f64) -> f64 {
    let mf = m as f64;
    PI * PI * mf * mf * half
}

/// `T_q^(d)(1) = prod_(k < d) (q^2 - k^2) / (2k + 1)`: the largest value of the `d`-th
/// derivative of the Chebyshev polynomial `T_q` on `[-1, 1]` (zero for `d > q`).
fn chebyshev_derivative_at_one(q: usize, d: usize) -> f64 {
    (0..d)
        .map(|k| ((q * q) as f64 - (k * k) as f64) / (2 * k + 1) as f64)
        .product::<f64>()
        .max(0.0)
}

/// The fewest terms for which the series of `exp(-b sigma)` and of its derivatives up to
/// order [`MAX_ORDER`] are within [`SERIES_EPS`] of the largest value each takes on
/// `[-1, 1]` (`b^d exp(b)`); `None` above [`MAX_TERMS`] or [`MAX_B`].
fn terms_needed(b: f64) -> Option<usize> {
    if b == 0.0 {
        return Some(1);
    }
    if !(b > 0.0 && b <= MAX_B) {
        return None;
    }
    let top = MAX_TERMS + 64;
    let ive = scaled_bessel_i(b, top);
    let bound: [f64; MAX_ORDER + 1] = std::array::from_fn(|d| SERIES_EPS * b.powi(d as i32));
    // The tails grow as terms are added from the top; stop before one exceeds its bound.
    let mut tail = [0.0; MAX_ORDER + 1];
    let mut r = top;
    while r > 1 {
        let q = r - 1;
        let next: [f64; MAX_ORDER + 1] =
            std::array::from_fn(|d| tail[d] + 2.0 * ive[q] * chebyshev_derivative_at_one(q, d));
        if next.iter().zip(&bound).any(|(t, b)| t > b) {
            break;
        }
        tail = next;
        r -= 1;
    }
    (r <= MAX_TERMS).then_some(r)
}

/// Frequencies whose Bessel sequences [`scaled_bessel_lanes`] computes together: eight
/// independent backward recurrences are two vectors of divisions per step, which overlap
/// (each step of one recurrence waits for the last one's division).
const BESSEL_LANES: usize = 8;

/// [`scaled_bessel_i`] of `L` arguments at once (independent recurrences, so the divisions
/// overlap): `out[q][lane]`.
fn scaled_bessel_lanes<const L: usize>(b: [f64; L], count: usize) -> Vec<[f64; L]> {
    if b.contains(&0.0) {
        let each = b.map(|x| scaled_bessel_i(x, count));
        return (0..count)
            .map(|q| std::array::from_fn(|i| each[i][q]))
            .collect();
    }
    let top = b.iter().copied().fold(0.0, f64::max);
    let start = count + 32 + top.ceil() as usize;
    let mut ratio = vec![[0.0; L]; start + 1];
    let mut r = [0.0; L];
    for q in (1..=start).rev() {
        let two_q = 2.0 * q as f64;
        r = std::array::from_fn(|i| b[i] / (two_q + b[i] * r[i]));
        ratio[q] = r;
    }
    let mut prod = [1.0; L];
    let mut sum = [1.0; L];
    let mut out = Vec::with_capacity(count);
    out.push([1.0; L]);
    for (q, rq) in ratio.iter().enumerate().skip(1) {
        prod = std::array::from_fn(|i| prod[i] * rq[i]);
        sum = std::array::from_fn(|i| sum[i] + 2.0 * prod[i]);
        if q < count {
            out.push(prod);
        }
    }
    out.truncate(count);
    for v in &mut out {
        *v = std::array::from_fn(|i| v[i] / sum[i]);
    }
    out
}

/// `exp(-b) I_q(b)` for `q < count` (`b >= 0`, modified Bessel functions of the first kind):
/// the ratios `I_q / I_(q-1) = b / (2q + b I_(q+1) / I_q)` by backward recurrence from well
/// beyond `count` (the minimal solution, stable), normalised by
/// `exp(-b) (I_0 + 2 sum_(q >= 1) I_q) = 1`.
fn scaled_bessel_i(b: f64, count: usize) -> Vec<f64> {
    if b == 0.0 {
        let mut v = vec![0.0; count];
        if let Some(first) = v.first_mut() {
            *first = 1.0;
        }
        return v;
    }
    let start = count + 32 + b.ceil() as usize;
    let mut ratio = vec![0.0; start + 1];
    let mut r = 0.0;
    for q in (1..=start).rev() {
        r = b / (2.0 * q as f64 + b * r);
        ratio[q] = r;
    }
    let mut prod = 1.0;
    let mut sum = 1.0;
    let mut out = Vec::with_capacity(count);
    out.push(1.0);
    for (q, &rq) in ratio.iter().enumerate().skip(1) {
        prod *= rq;
        sum += 2.0 * prod;
        if q < count {
            out.push(prod);
        }
    }
    out.truncate(count);
    for v in &mut out {
        *v /= sum;
    }
    out
}

/// `t[d][q] = T_q^(d)(sigma)` for `d <= 5`, `q < terms`, by the recurrence
/// `T_(q+1)^(d) = 2 sigma T_q^(d) + 2d T_q^(d-1) - T_(q-1)^(d)`.
fn chebyshev_derivatives(sigma: f64, terms: usize) -> [Vec<f64>; MAX_ORDER + 1] {
    let mut t: [Vec<f64>; MAX_ORDER + 1] = std::array::from_fn(|_| vec![0.0; terms]);
    if terms == 0 {
        return t;
    }
    t[0][0] = 1.0;
    if terms > 1 {
        t[0][1] = sigma;
        t[1][1] = 1.0;
    }
    for q in 1..terms.saturating_sub(1) {
        for d in 0..=MAX_ORDER {
            let lower = if d > 0 {
                2.0 * d as f64 * t[d - 1][q]
            } else {
                0.0
            };
            t[d][q + 1] = 2.0 * sigma * t[d][q] + lower - t[d][q - 1];
        }
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scaled_bessel_matches_scipy_ive() {
        // scipy.special.ive, generated by tools/reference/special_vectors.py: every order
        // the series uses (up to MAX_TERMS + 64) at arguments up to MAX_B.
        let table = include_str!("../../tests/data/special/ive.txt");
        let mut by_b: Vec<(f64, Vec<(usize, f64)>)> = Vec::new();
        for line in table.lines().filter(|l| !l.starts_with('#')) {
            let f: Vec<&str> = line.split_whitespace().collect();
            let (q, b, v) = (
                f[0].parse().unwrap(),
                f[1].parse().unwrap(),
                f[2].parse().unwrap(),
            );
            match by_b.last_mut() {
                Some((lb, cases)) if *lb == b => cases.push((q, v)),
                _ => by_b.push((b, vec![(q, v)])),
            }
        }
        assert!(by_b.len() >= 40 && by_b.iter().any(|(b, _)| *b == MAX_B));
        let mut worst = 0.0f64;
        for (b, cases) in &by_b {
            let top = cases.iter().map(|c| c.0).max().unwrap_or(0) + 1;
            let got = scaled_bessel_i(*b, top);
            for &(q, want) in cases {
                let rel = (got[q] / want - 1.0).abs();
                if want > 1e-30 {
                    worst = worst.max(rel);
                }
                // Relative to the value where it is not tiny; far below the series' bound
                // (SERIES_EPS = 1e-15 of the leading weight) absolutely elsewhere.
                assert!(
                    rel < 1e-13 || (got[q] - want).abs() < 1e-30,
                    "ive({q}, {b}) = {got:e}, SciPy {want:e}",
                    got = got[q]
                );
            }
        }
        assert!(worst < 1e-13, "worst relative error above 1e-30: {worst:e}");
        assert_eq!(scaled_bessel_i(0.0, 3), vec![1.0, 0.0, 0.0]);
    }

    #[test]
    fn the_series_reproduces_the_weights_and_their_derivatives() {
        // exp(-b sigma) and its derivatives (-b)^d exp(-b sigma) from the truncated series.
        for b in [0.01, 0.7, 3.0, 18.0, 60.0] {
            let r = terms_needed(b).unwrap_or_else(|| panic!("b {b}"));
            let ive = scaled_bessel_i(b, r);
            for sigma in [-1.0, -0.37, 0.0, 0.5, 1.0] {
                let t = chebyshev_derivatives(sigma, r);
                for (d, td) in t.iter().enumerate() {
                    let series: f64 = (0..r)
                        .map(|q| {
                            let sign = if q % 2 == 0 { 1.0 } else { -1.0 };
                            let two = if q == 0 { 1.0 } else { 2.0 };
                            two * sign * ive[q] * td[q]
                        })
                        .sum();
                    // Scaled by exp(-b): the exact value and the largest on [-1, 1].
                    let exact = (-b).powi(d as i32) * (-b * (1.0 + sigma)).exp();
                    let largest = b.powi(d as i32);
                    assert!(
                        (series - exact).abs() <= 10.0 * SERIES_EPS * largest.max(1.0),
                        "b {b} sigma {sigma} d {d}: {series:e} vs {exact:e}"
                    );
                }
            }
        }
        assert_eq!(terms_needed(0.0), Some(1));
        assert_eq!(terms_needed(1e4), None);
    }

    /// `S_ij(s)` by the direct double sum.
    fn direct(a: &[f64], n: usize, pref: &[f64], i: u32, j: u32, s: f64) -> f64 {
        let w: Vec<f64> = (0..n)
            .map(|m| pref[m] * (-PI * PI * (m * m) as f64 * s).exp())
            .collect();
        (0..n)
            .map(|l| {
                let row: f64 = (0..n)
                    .map(|k| ((k * k) as f64).powi(j as i32) * w[k] * a[l * n + k].powi(2))
                    .sum();
                ((l * l) as f64).powi(i as i32) * w[l] * row
            })
            .sum()
    }

    #[test]
    fn the_expansion_matches_the_direct_sums() {
        // A spectrum shaped like a histogram's: large at low frequencies, a noise floor above.
        let n = 256;
        let a: Vec<f64> = (0..n * n)
            .map(|idx| {
                let (l, k) = ((idx / n) as f64, (idx % n) as f64);
                let smooth = 1e4 * (-(l * l + k * k) / 900.0).exp();
                let noise = ((idx as f64 * 0.618_033_988_75).fract() - 0.5) * 30.0;
                smooth + noise
            })
            .collect();
        let pref: Vec<f64> = (0..n).map(|m| if m == 0 { 0.25 } else { 0.5 }).collect();
        let t = 4e-5;
        let plan = ExpansionPlan::new(n, t / 1.6, t * 1.6).unwrap_or_else(|| panic!("plan"));
        assert!(plan.cost() < (n * n * 40) as f64, "cost {}", plan.cost());
        let e = plan.build(&a, n, &pref);
        let mut worst = 0.0f64;
        for s in [t / 1.6, t / 1.2, t, 1.3 * t, 1.6 * t] {
            assert!(e.covers(s));
            for i in 0..=5u32 {
                for j in 0..=(5 - i) {
                    let want = direct(&a, n, &pref, i, j, s);
                    let got = e.derivatives(&[(i, j, s)])[0] * (-PI * PI).powi(-((i + j) as i32));
                    worst = worst.max((got / want - 1.0).abs());
                }
            }
        }
        assert!(worst < 1e-12, "worst relative difference {worst:e}");
        assert!(!e.covers(t / 1.7) && !e.covers(1.7 * t));
    }
}
