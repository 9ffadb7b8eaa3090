//! Bandwidth rules of thumb for when no bandwidth is given.
//!
//! Botev's diffusion selector (kde2d) belongs to the whole-map reconstruction.

use super::kernel::Bandwidth;
use crate::error::{Error, Result};
use crate::store::ObservationStore;

/// A rule of thumb that derives a diagonal bandwidth from the stored observations.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BandwidthRule {
    /// Scott's rule in 2-D: `h_j = sd_j n^(-1/6)` per axis (SciPy's `gaussian_kde` default
    /// with a diagonal covariance). `O(1)` from the store's running moments.
    Scott,
    /// Silverman's robust rule per axis: `h_j = min(sd_j, IQR_j / 1.349) n^(-1/6)`. (In 2-D
    /// SciPy's `silverman` factor equals Scott's; the robust spread is what makes Silverman's
    /// rule differ, and it resists the outliers that field data have.) `O(N)`.
    Silverman,
}

impl BandwidthRule {
    /// The bandwidth this rule selects for the store's current observations.
    ///
    /// Errors: fewer than two observations, or zero spread along an axis.
    ///
    /// ```
    /// use grovemap::{BandwidthRule, Observation, ObservationStore};
    /// let mut store = ObservationStore::builder().build()?;
    /// for i in 0..64 {
    ///     store.insert(Observation::new((i % 8) as f64, (i / 8) as f64, 0.0))?;
    /// }
    /// let h = BandwidthRule::Scott.select(&store)?;
    /// assert!((h.hx() - 2.309_4 * 64f64.powf(-1.0 / 6.0)).abs() < 1e-3);
    /// # Ok::<(), grovemap::Error>(())
    /// ```
    pub fn select(self, store: &ObservationStore) -> Result<Bandwidth> {
        let n = store.len();
        let Some((_, (sx, sy))) = store.spread() else {
            return Err(Error::TooFewObservations {
                what: "a bandwidth rule",
                needed: 2,
                got: n,
            });
        };
        let factor = (n as f64).powf(-1.0 / 6.0);
        let (sx, sy) = match self {
            BandwidthRule::Scott => (sx, sy),
            BandwidthRule::Silverman => {
                let (mut xs, mut ys): (Vec<f64>, Vec<f64>) =
                    store.iter().map(|o| (o.position.x, o.position.y)).unzip();
                (robust(sx, &mut xs), robust(sy, &mut ys))
            }
        };
        if sx.is_nan() || sx <= 0.0 {
            return Err(Error::ZeroSpread { axis: "x" });
        }
        if sy.is_nan() || sy <= 0.0 {
            return Err(Error::ZeroSpread { axis: "y" });
        }
        Bandwidth::new(sx * factor, sy * factor)
    }
}

/// `min(sd, IQR / 1.349)`, falling back to `sd` when the IQR is zero.
fn robust(sd: f64, v: &mut [f64]) -> f64 {
    let iqr = quantile(v, 0.75) - quantile(v, 0.25);
    if iqr > 0.0 { sd.min(iqr / 1.349) } else { sd }
}

/// Linear-interpolation quantile (NumPy's default) by selection, `O(n)`.
fn quantile(v: &mut [f64], q: f64) -> f64 {
    let pos = q * (v.len() - 1) as f64;
    let lo = pos.floor() as usize;
    let frac = pos - lo as f64;
    let (_, &mut a, rest) = v.select_nth_unstable_by(lo, f64::total_cmp);
    if frac == 0.0 || rest.is_empty() {
        return a;
    }
    let b = rest.iter().copied().fold(f64::INFINITY, f64::min);
    a + frac * (b - a)
}
