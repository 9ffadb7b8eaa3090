//! Kernel sums over contiguous runs of positions, four lanes at a time with AVX2 + FMA
//! (x86-64-v3, detected once at run time by [`pulp`]; the workspace forbids `unsafe`, and
//! pulp's `V3` token is the safe way in), with the scalar [`ZBuffer`] everywhere else.
//!
//! [`RunSum`] is what [`super::KdeSnapshot`] feeds its runs to: one implementation per
//! instruction set, so the query's row loop is written once and compiled inside each.
//!
//! The vector path evaluates `exp(-z)` for *every* record of a run, masking out (to 0, branch
//! free) those outside the window ellipse (`z > zmax`), instead of compacting the `z` values
//! first as the scalar path does: with four lanes and fused multiply-adds the exponential costs
//! less than the compaction's store-and-count per record. `z` is computed with the same
//! operations in the same order as the scalar path (`(kx dx) dx + (ky dy) dy`, no fused
//! multiply-add), so both paths keep exactly the same set of records; only the exponential's
//! last bits and the order of summation differ.

use super::density::{ZBUF, ZBuffer};

/// Sums `exp(-z_i)`, `z_i = kx (x_i - qx)^2 + ky (y_i - qy)^2`, over the records of the runs
/// given to it that lie inside the window ellipse `z_i <= zmax`, for one query.
pub(super) trait RunSum {
    /// Adds the records `(xs[k], ys[k])`, `a <= k < b`, of one run; `xs` and `ys` are as long
    /// and hold [`RUN_PAD`] entries before any run (`a >= RUN_PAD`), which the vector path
    /// may load and mask out.
    fn add_run(&mut self, xs: &[f64], ys: &[f64], a: usize, b: usize);
    /// The sum so far.
    fn total(&mut self) -> f64;
}

/// Entries before the first run in the arrays given to [`RunSum::add_run`].
pub(super) const RUN_PAD: usize = 3;

/// The parameters of one query's kernel sum.
#[derive(Debug, Clone, Copy)]
pub(super) struct Query {
    /// Query position, local coordinates, metres.
    pub qx: f64,
    /// Query position, local coordinates, metres.
    pub qy: f64,
    /// `1 / (2 hx^2)`, 1/m^2.
    pub kx: f64,
    /// `1 / (2 hy^2)`, 1/m^2.
    pub ky: f64,
    /// `r^2 / 2` for the window's Mahalanobis radius `r`.
    pub zmax: f64,
}

/// The scalar path: the z-compacting [`ZBuffer`] (SSE2 on any x86-64, or whatever the target
/// vectorises to).
pub(super) struct ScalarSum<'b> {
    zs: ZBuffer<'b>,
    q: Query,
}

impl RunSum for ScalarSum<'_> {
    #[inline(always)]
    fn add_run(&mut self, xs: &[f64], ys: &[f64], a: usize, b: usize) {
        let q = self.q;
        self.zs
            .add_run(&xs[a..b], &ys[a..b], q.qx, q.qy, (q.kx, q.ky));
    }

    fn total(&mut self) -> f64 {
        self.zs.total()
    }
}

/// Runs `f` with a [`ScalarSum`] for `q` (on the thread's compaction buffer).
pub(super) fn with_scalar<T>(q: Query, f: impl FnOnce(&mut ScalarSum<'_>) -> T) -> T {
    ZBUF.with_borrow_mut(|buf| {
        let mut s = ScalarSum {
            zs: ZBuffer::new(q.zmax, buf),
            q,
        };
        f(&mut s)
    })
}

#[cfg(target_arch = "x86_64")]
pub(super) use x86::{V3Sum, sum_exp_neg, v3};

/// `exp(-z)` in place for every `z >= 0` of `zs` (clamped to 708, as
/// [`super::kernel::exp_neg`]): four lanes at a time by the table-free vector exponential where
/// the CPU has AVX2 + FMA (relative error below `1e-15`), [`super::kernel::exp_neg`] elsewhere
/// (below `4e-15`). kde2d's chain takes its weights `exp(-pi^2 m^2 s)` from it: scalar, they
/// were 3% of a 1024^2 estimate.
pub(super) fn exp_neg_in_place(zs: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    if let Some(simd) = v3() {
        x86::exp_neg_in_place(simd, zs);
        return;
    }
    for z in zs {
        *z = super::kernel::exp_neg(*z);
    }
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::{Query, RunSum};
    use pulp::x86::V3;
    use pulp::{Simd as _, f64x4, m64x4, u64x4};
    use std::sync::OnceLock;

    /// The AVX2 + FMA token when the CPU has x86-64-v3, detected once.
    pub(in crate::kde) fn v3() -> Option<V3> {
        static V3_TOKEN: OnceLock<Option<V3>> = OnceLock::new();
        *V3_TOKEN.get_or_init(V3::try_new)
    }

    // The scalar exponential's constants: log2(e), fdlibm's split of ln 2, the rounding shift.
    use super::super::kernel::{LN2_HI, LN2_LO, LOG2E, ROUND_MAGIC};
    /// `[0, 1, 2, 3]`: each lane's index.
    const LANE_INDEX: [f64; 4] = [0.0, 1.0, 2.0, 3.0];
    /// Taylor coefficients `1/k!`, `k = 12, 11, ..., 0`.
    const TAYLOR: [f64; 13] = [
        1.0 / 479_001_600.0,
        1.0 / 39_916_800.0,
        1.0 / 3_628_800.0,
        1.0 / 362_880.0,
        1.0 / 40_320.0,
        1.0 / 5_040.0,
        1.0 / 720.0,
        1.0 / 120.0,
        1.0 / 24.0,
        1.0 / 6.0,
        0.5,
        1.0,
        1.0,
    ];

    /// `exp(x)` in each lane, `x <= 0` (clamped to -708, where the value is `3e-308`), to a
    /// relative error below `1e-15` (the unit test sweeps `[-708, 0]` against `f64::exp`).
    ///
    /// No table (AVX2 has no cheap gather): `x = k ln 2 + r`, `|r| <= ln(2)/2`, with `k`
    /// rounded by the `1.5 * 2^52` trick, `r` from fdlibm's two-part `ln 2` by fused
    /// multiply-adds, `e^r` from its degree-12 Taylor polynomial (remainder
    /// `(ln 2 / 2)^13 / 13! < 1.8e-16`) by Estrin's scheme in fused multiply-adds, and `2^k`
    /// assembled from its bits (`k >= -1022` after the clamp).
    #[inline(always)]
    pub(super) fn exp_x4(simd: V3, x: f64x4) -> f64x4 {
        let x = simd.max_f64s(x, simd.splat_f64s(-708.0));
        let t = simd.mul_add_f64s(x, simd.splat_f64s(LOG2E), simd.splat_f64s(ROUND_MAGIC));
        let k = simd.sub_f64s(t, simd.splat_f64s(ROUND_MAGIC));
        let r = simd.negate_mul_add_f64s(k, simd.splat_f64s(LN2_HI), x);
        let r = simd.negate_mul_add_f64s(k, simd.splat_f64s(LN2_LO), r);
        // Estrin's scheme: depth 4 instead of Horner's 12, for three more multiplications
        // (measured 4-6 % faster).
        let c = |k: usize| simd.splat_f64s(TAYLOR[12 - k]);
        let fma = |a, b, c| simd.mul_add_f64s(a, b, c);
        let r2 = simd.mul_f64s(r, r);
        let r4 = simd.mul_f64s(r2, r2);
        let r8 = simd.mul_f64s(r4, r4);
        let q0 = fma(c(1), r, c(0));
        let q1 = fma(c(3), r, c(2));
        let q2 = fma(c(5), r, c(4));
        let q3 = fma(c(7), r, c(6));
        let q4 = fma(c(9), r, c(8));
        let q5 = fma(c(11), r, c(10));
        let s0 = fma(q1, r2, q0);
        let s1 = fma(q3, r2, q2);
        let s2 = fma(q5, r2, q4);
        let u0 = fma(s1, r4, s0);
        let u1 = fma(c(12), r4, s2);
        let p = fma(u1, r8, u0);
        // The low bits of t's representation hold k (two's complement, above the 2^51 bit);
        // (k + 1023) << 52 is 2^k. Only the low 12 bits survive the shift.
        let bits: u64x4 = pulp::cast(t);
        let e = simd.shl_const_u64x4::<52>(simd.add_u64s(bits, simd.splat_u64s(1023)));
        simd.mul_f64s(p, pulp::cast(e))
    }

    /// `acc[l] + sum_k exp(-z[4 k + l])` for `z.len()` a multiple of 4, with [`exp_x4`]:
    /// the vector form of [`super::ZBuffer`]'s exponential pass.
    pub(in crate::kde) fn sum_exp_neg(simd: V3, z: &[f64], acc: [f64; 4]) -> [f64; 4] {
        struct Op<'z> {
            simd: V3,
            z: &'z [f64],
            acc: [f64; 4],
        }
        impl pulp::WithSimd for Op<'_> {
            type Output = [f64; 4];
            #[inline(always)]
            fn with_simd<S: pulp::Simd>(self, _: S) -> [f64; 4] {
                let s = self.simd;
                let zero = s.splat_f64s(0.0);
                let mut acc: f64x4 = pulp::cast(self.acc);
                for &z in V3::as_simd_f64s(self.z).0 {
                    acc = s.add_f64s(acc, exp_x4(s, s.sub_f64s(zero, z)));
                }
                pulp::cast(acc)
            }
        }
        pulp::Simd::vectorize(simd, Op { simd, z, acc })
    }

    /// [`super::exp_neg_in_place`] with [`exp_x4`]; a tail of fewer than four values is padded.
    pub(super) fn exp_neg_in_place(simd: V3, zs: &mut [f64]) {
        struct Op<'z> {
            simd: V3,
            zs: &'z mut [f64],
        }
        impl pulp::WithSimd for Op<'_> {
            type Output = ();
            #[inline(always)]
            fn with_simd<S: pulp::Simd>(self, _: S) {
                let s = self.simd;
                let zero = s.splat_f64s(0.0);
                let (head, tail) = V3::as_mut_simd_f64s(self.zs);
                for z in head {
                    *z = exp_x4(s, s.sub_f64s(zero, *z));
                }
                if !tail.is_empty() {
                    let mut pad = [0.0; 4];
                    pad[..tail.len()].copy_from_slice(tail);
                    let e: [f64; 4] = pulp::cast(exp_x4(s, s.sub_f64s(zero, pulp::cast(pad))));
                    tail.copy_from_slice(&e[..tail.len()]);
                }
            }
        }
        pulp::Simd::vectorize(simd, Op { simd, zs });
    }

    /// The AVX2 + FMA path: four records per step, every record's exponential, masked.
    pub(in crate::kde) struct V3Sum {
        simd: V3,
        qx: f64x4,
        qy: f64x4,
        /// `-kx`, `-ky`: the sum is of `exp(-z)`, computed as `exp` of `-z` rounded exactly as
        /// `z` (negation is exact).
        nkx: f64x4,
        nky: f64x4,
        /// `-zmax`.
        nzmax: f64x4,
        acc: f64x4,
    }

    impl V3Sum {
        #[inline(always)]
        pub(in crate::kde) fn new(simd: V3, q: Query) -> Self {
            Self {
                simd,
                qx: simd.splat_f64s(q.qx),
                qy: simd.splat_f64s(q.qy),
                nkx: simd.splat_f64s(-q.kx),
                nky: simd.splat_f64s(-q.ky),
                nzmax: simd.splat_f64s(-q.zmax),
                acc: simd.splat_f64s(0.0),
            }
        }

        /// `-z` of four records and whether each is inside the window.
        #[inline(always)]
        fn neg_z(&self, x: f64x4, y: f64x4) -> (f64x4, m64x4) {
            let s = self.simd;
            let dx = s.sub_f64s(x, self.qx);
            let dy = s.sub_f64s(y, self.qy);
            // -((kx dx) dx + (ky dy) dy), rounded as the scalar path rounds z.
            let nz = s.add_f64s(
                s.mul_f64s(s.mul_f64s(self.nkx, dx), dx),
                s.mul_f64s(s.mul_f64s(self.nky, dy), dy),
            );
            (nz, s.greater_than_or_equal_f64s(nz, self.nzmax))
        }

        #[inline(always)]
        fn add_masked(&mut self, nz: f64x4, keep: m64x4) {
            let s = self.simd;
            let e = exp_x4(s, nz);
            self.acc = s.add_f64s(self.acc, s.select_f64s(keep, e, s.splat_f64s(0.0)));
        }
    }

    impl RunSum for V3Sum {
        #[inline(always)]
        fn add_run(&mut self, xs: &[f64], ys: &[f64], a: usize, b: usize) {
            let (xh, _) = V3::as_simd_f64s(&xs[a..b]);
            let (yh, _) = V3::as_simd_f64s(&ys[a..b]);
            for (&x, &y) in xh.iter().zip(yh) {
                let (nz, inside) = self.neg_z(x, y);
                self.add_masked(nz, inside);
            }
            let rem = (b - a) % 4;
            if rem > 0 {
                // The four entries ending at b (RUN_PAD entries precede every run), keeping
                // only the last `rem` lanes: no scalar tail, no copy.
                let s = self.simd;
                let x = V3::as_simd_f64s(&xs[b - 4..b]).0[0];
                let y = V3::as_simd_f64s(&ys[b - 4..b]).0[0];
                let (nz, inside) = self.neg_z(x, y);
                let fresh = s.greater_than_or_equal_f64s(
                    pulp::cast(LANE_INDEX),
                    s.splat_f64s((4 - rem) as f64),
                );
                self.add_masked(nz, s.and_m64s(inside, fresh));
            }
        }

        #[inline(always)]
        fn total(&mut self) -> f64 {
            self.simd.reduce_sum_f64s(self.acc)
        }
    }

    #[cfg(test)]
    mod tests {
        use super::*;

        #[test]
        fn exp_x4_matches_std() {
            let Some(simd) = v3() else {
                eprintln!("no AVX2 + FMA on this CPU: vector exp not tested");
                return;
            };
            let mut worst = 0.0f64;
            let mut z = 0.0;
            while z < 708.0 {
                let zs: [f64; 4] = [z, z + 0.000_31, z + 0.5, z * 0.25];
                let got: [f64; 4] = pulp::cast(exp_x4(simd, pulp::cast(zs.map(|z| -z))));
                for (g, z) in got.iter().zip(zs) {
                    let want = (-z.min(708.0)).exp();
                    worst = worst.max((g - want).abs() / want);
                }
                z += 0.001_37;
            }
            assert!(worst < 1e-15, "worst relative error {worst:e}");
            let got: [f64; 4] = pulp::cast(exp_x4(simd, pulp::cast([0.0, -1e6, -745.0, -708.0])));
            assert_eq!(got[0], 1.0);
            assert!(got[1] > 0.0 && got[1] < 1e-300 && got[2] == got[1]);
        }

        #[test]
        fn exp_neg_in_place_matches_std_with_any_tail() {
            for len in [0, 1, 3, 4, 5, 1023] {
                let zs: Vec<f64> = (0..len).map(|m| (m * m) as f64 * 7.3e-4).collect();
                let mut got = zs.clone();
                super::super::exp_neg_in_place(&mut got);
                for (g, z) in got.iter().zip(&zs) {
                    let want = (-z.min(708.0)).exp();
                    assert!(
                        (g - want).abs() <= 4e-15 * want,
                        "len {len}, z {z}: {g} vs {want}"
                    );
                }
            }
        }
    }
}
