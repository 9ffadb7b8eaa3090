//! The Gaussian kernel: bandwidths, the truncation window and a fast `exp(-z)`.

use crate::error::{Error, Result, positive};

/// The diagonal bandwidth `H = diag(hx, hy)` of the paper's eq. (2), metres.
///
/// Both values lie in [[`Bandwidth::MIN_M`], [`Bandwidth::MAX_M`]] by construction (a
/// micrometre to a thousand kilometres): outside that range a value is a mistake of units,
/// and the kernel's constants `1 / (2 h^2)` and `1 / (2 pi hx hy)` would overflow or
/// underflow towards `1e-154` m and beyond.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bandwidth {
    hx: f64,
    hy: f64,
}

impl Bandwidth {
    /// The smallest bandwidth accepted, metres.
    pub const MIN_M: f64 = 1e-6;
    /// The largest bandwidth accepted, metres.
    pub const MAX_M: f64 = 1e6;

    /// A bandwidth of `hx` metres along x and `hy` along y.
    ///
    /// Errors: a value that is not a number in [`Bandwidth::MIN_M`, `Bandwidth::MAX_M`].
    ///
    /// ```
    /// use grovemap::Bandwidth;
    /// assert!(Bandwidth::new(0.3, 0.2).is_ok());
    /// assert!(Bandwidth::new(0.0, 0.2).is_err());
    /// assert!(Bandwidth::new(f64::NAN, 0.2).is_err());
    /// assert!(Bandwidth::new(1e-19, 0.2).is_err());
    /// ```
    pub fn new(hx: f64, hy: f64) -> Result<Self> {
        Ok(Self {
            hx: in_range("bandwidth hx", hx)?,
            hy: in_range("bandwidth hy", hy)?,
        })
    }

    /// This bandwidth times `factor` on both axes, without the range check: for the
    /// estimators' internal kernels (`H / sqrt 2` for a sum of squared kernels), which may
    /// step just outside the range a user may give. `factor` is positive and finite.
    pub(crate) fn scaled(self, factor: f64) -> Self {
        debug_assert!(factor.is_finite() && factor > 0.0);
        Self {
            hx: self.hx * factor,
            hy: self.hy * factor,
        }
    }

    /// The same bandwidth `h` on both axes.
    pub fn isotropic(h: f64) -> Result<Self> {
        Self::new(h, h)
    }

    /// Bandwidth along x, metres.
    pub fn hx(&self) -> f64 {
        self.hx
    }

    /// Bandwidth along y, metres.
    pub fn hy(&self) -> f64 {
        self.hy
    }

    /// The kernel's peak value `phi_H(0) = 1 / (2 pi hx hy)`, 1/m^2: the largest density any
    /// KDE with this bandwidth can take.
    pub fn peak_density(&self) -> f64 {
        1.0 / (std::f64::consts::TAU * self.hx * self.hy)
    }
}

/// `v` if it is a bandwidth in [`Bandwidth::MIN_M`, `Bandwidth::MAX_M`] metres.
fn in_range(name: &'static str, v: f64) -> Result<f64> {
    let v = positive(name, v)?;
    if (Bandwidth::MIN_M..=Bandwidth::MAX_M).contains(&v) {
        Ok(v)
    } else {
        Err(Error::InvalidParameter {
            name,
            value: v,
            expected: "a bandwidth from 1e-6 m to 1e6 m (check the units: metres)",
        })
    }
}

/// The requested truncation accuracy of a windowed KDE, relative to the kernel's peak value.
///
/// A window of Mahalanobis radius `r` (in bandwidths) leaves out only observations whose
/// kernel value is at most `exp(-r^2/2) phi_H(0)`, so the windowed density `f_r` obeys
///
/// ```text
/// |f_r(x) - f(x)| <= (N_out / N) exp(-r^2 / 2) phi_H(0) <= eps phi_H(0),
/// r = sqrt(2 ln(1 / eps))
/// ```
///
/// (the contract of the improved fast Gauss transform; `../shared/notes/kde2d-reference.md`,
/// section 2). The default `eps = 1e-9` gives `r = 6.4379`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Accuracy {
    eps: f64,
}

impl Default for Accuracy {
    fn default() -> Self {
        Self { eps: 1e-9 }
    }
}

impl Accuracy {
    /// Truncation error at most `eps` times the kernel's peak value, `0 < eps < 1`.
    pub fn relative_to_peak(eps: f64) -> Result<Self> {
        if eps.is_finite() && eps > 0.0 && eps < 1.0 {
            Ok(Self { eps })
        } else {
            Err(Error::InvalidParameter {
                name: "accuracy",
                value: eps,
                expected: "a number in (0, 1)",
            })
        }
    }

    /// The bound `eps`.
    pub fn eps(&self) -> f64 {
        self.eps
    }

    /// The window's Mahalanobis radius `r = sqrt(2 ln(1/eps))`, in bandwidths.
    pub fn radius(&self) -> f64 {
        (2.0 * (1.0 / self.eps).ln()).sqrt()
    }
}

pub(super) const LOG2E: f64 = std::f64::consts::LOG2_E;
// The split of ln 2 as published (fdlibm); the digits beyond f64 precision are kept on purpose.
#[allow(clippy::excessive_precision)]
pub(super) const LN2_HI: f64 = 6.931_471_803_691_238_164_9e-1;
#[allow(clippy::excessive_precision)]
pub(super) const LN2_LO: f64 = 1.908_214_929_270_587_700_02e-10;
/// 1.5 * 2^52: adding it rounds a double of magnitude < 2^51 to an integer in the low bits.
pub(super) const ROUND_MAGIC: f64 = 6_755_399_441_055_744.0;

/// `2^(j/32)`, `j = 0..32`, correctly rounded.
const EXP2_32: [f64; 32] = [
    1.0,
    1.0218971486541166,
    1.0442737824274138,
    1.0671404006768237,
    1.0905077326652577,
    1.1143867425958924,
    1.1387886347566916,
    1.1637248587775775,
    1.189207115002721,
    1.215247359980469,
    1.241857812073484,
    1.2690509571917332,
    1.2968395546510096,
    1.3252366431597413,
    1.3542555469368927,
    1.383909881963832,
    std::f64::consts::SQRT_2,
    1.4451808069770467,
    1.4768261459394993,
    1.5091644275934228,
    1.5422108254079407,
    1.5759808451078865,
    1.6104903319492543,
    1.645755478153965,
    1.681792830507429,
    1.718619298122478,
    1.7562521603732995,
    1.7947090750031072,
    1.8340080864093424,
    1.8741676341103,
    1.9152065613971474,
    1.9571441241754002,
];

/// `exp(-z)` for `z >= 0`, to a relative error below `4e-15` (`z` is clamped to 708, where the
/// value is `3e-308`).
///
/// Table-driven, as in the usual libm designs: `-z = (32 m + j) ln(2)/32 + r` with
/// `|r| <= ln(2)/64`, so `e^-z = 2^m 2^(j/32) e^r`, with `2^(j/32)` from a 32-entry table and
/// `e^r` from a degree-5 Taylor polynomial (remainder `r^6/6! < 2.3e-15`); `2^m` is assembled
/// from its bits. Branch-free and written so the compiler vectorises it in the kernel loops (no
/// `mul_add`, which is a library call on targets without FMA). It replaces `f64::exp` in the
/// hot path because the `query` bench measures it faster there (`exp_neg_fast` against
/// `exp_neg_std`); each kernel term then carries at most `4e-15` of its value, far below the
/// default truncation bound of `1e-9` of the kernel peak. On CPUs with AVX2 and FMA the kernel
/// sums use a four-lane, table-free variant instead (no gather on AVX2; relative error below
/// `1e-15`).
#[inline(always)]
pub fn exp_neg(z: f64) -> f64 {
    let x = -z.min(708.0);
    let t = x * (32.0 * LOG2E) + ROUND_MAGIC;
    let k = t - ROUND_MAGIC;
    let r = (x - k * (LN2_HI / 32.0)) - k * (LN2_LO / 32.0);
    let ki = (t.to_bits() as i64).wrapping_sub(ROUND_MAGIC.to_bits() as i64);
    let j = (ki & 31) as usize;
    let m = ki >> 5; // floor(k / 32): arithmetic shift
    // Horner with coefficients 1/5!, ..., 1/1!, 1.
    let mut p = 1.0 / 120.0;
    p = p * r + 1.0 / 24.0;
    p = p * r + 1.0 / 6.0;
    p = p * r + 0.5;
    p = p * r + 1.0;
    p = p * r + 1.0;
    let scale = f64::from_bits(((m + 1023) as u64) << 52);
    EXP2_32[j] * p * scale
}

/// `Phi(b) - Phi(a)` for the standard normal distribution function, accurate in both tails.
pub(crate) fn normal_interval(a: f64, b: f64) -> f64 {
    const INV_SQRT2: f64 = std::f64::consts::FRAC_1_SQRT_2;
    if a >= 0.0 {
        0.5 * (libm::erfc(a * INV_SQRT2) - libm::erfc(b * INV_SQRT2))
    } else if b <= 0.0 {
        0.5 * (libm::erfc(-b * INV_SQRT2) - libm::erfc(-a * INV_SQRT2))
    } else {
        0.5 * (libm::erf(b * INV_SQRT2) - libm::erf(a * INV_SQRT2))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_neg_matches_std_to_a_few_ulps() {
        let mut worst = 0.0f64;
        let mut z = 0.0;
        while z < 708.0 {
            let rel = (exp_neg(z) - (-z).exp()).abs() / (-z).exp();
            worst = worst.max(rel);
            z += 0.001_37;
        }
        assert!(worst < 4e-15, "worst relative error {worst:e}");
        assert_eq!(exp_neg(0.0), 1.0);
        assert!(exp_neg(1e6) > 0.0 && exp_neg(1e6) < 1e-300);
    }

    #[test]
    fn normal_interval_is_accurate_in_the_tails() {
        // Phi(-8) - Phi(-9) = 6.22096057427178e-16 - 1.12858840595384e-19
        let v = normal_interval(-9.0, -8.0);
        assert!((v - (6.220_960_574_271_78e-16 - 1.128_588_405_953_84e-19)).abs() < 1e-28);
        assert!((normal_interval(-1.0, 1.0) - 0.682_689_492_137_086).abs() < 1e-15);
        assert!((normal_interval(8.0, 9.0) - v).abs() < 1e-28);
    }

    #[test]
    fn accuracy_radius() {
        let r = Accuracy::default().radius();
        assert!((r - 6.437_898_078_868_042).abs() < 1e-12);
        assert!(Accuracy::relative_to_peak(0.0).is_err());
        assert!(Accuracy::relative_to_peak(1.0).is_err());
    }
}
