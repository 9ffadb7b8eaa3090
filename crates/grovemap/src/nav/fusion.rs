//! The fusion block of the paper's Fig. 4: eq. (3), Algorithm 2 steps 6 and 7.
//!
//! ```text
//! v_c = max(0, v / (1 + k_p sqrt(p)) - k_iv |F_long|)     (0 inside the safety distance)
//! w_c = clamp(w + k_iw F_lat, -w_max, w_max)
//! ```
//!
//! The linear speed is the paper's eq. (3) with its longitudinal force `F_t` (here
//! `F_long`). The factor `1 / (1 + k_p sqrt(p))` falls from 1 at `p = 0` to `1 / (1 + k_p)` at
//! `p = 1`: the reduction saturates, so the robot slows in high-traffic zones but never stops
//! for a static obstacle's concentrated mass alone (Section 7, Fig. 11).
//!
//! **The angular equation.** The paper prints `w_c = w - k_iw |F_t|`, which depends neither on
//! the side of the obstacle (a norm) nor on the lateral force, so it would always turn the
//! same way. Fig. 5 decomposes the repulsion by the robot-obstacle angle `beta`; the component
//! that turns the robot away is the lateral one. With `F_lat = -|F| sin beta` (positive to the
//! left, see [`super::obstacle`]), an obstacle on the left (`beta > 0`) gives `F_lat < 0` and so
//! `w_c < w`: a clockwise (right) turn, away from it; `+ k_iw F_lat` is the signed correction
//! used here.

use crate::error::Result;

use super::obstacle::Repulsion;
use super::path_following::non_negative;

/// The gains of eq. (3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FusionConfig {
    /// Speed reduction constant `k_p` (the paper's `k_c` of Algorithm 2 step 7; >= 0, 0 turns
    /// the reduction off).
    /// Default 2.0: the speed falls to a third at `p = 1`. `p` is a share of the whole map's
    /// mass (see [`crate::nav::collision_probability`]), so a map of a larger area needs a larger `k_p` for
    /// the same slowdown.
    pub k_p: f64,
    /// Linear impedance constant `k_iv`, m/s per unit force (>= 0). Default 0.15: below `v_path / (1 + k_p)` (0.233 m/s at the default 0.7 m/s and
    /// `k_p` = 2), so the braking term cannot cancel the speed floor once `p` saturates at a
    /// static obstacle (the trial, `grovemap_sim::trial`).
    pub k_iv_mps: f64,
    /// Angular impedance constant `k_iw`, rad/s per unit force (>= 0). Default 2.0: strong
    /// enough to pull the point of interest off the path against the follower's feedback
    /// (`l / a = 2.5` rad/s at saturation) for an obstacle beside it; with 1.0 the two balance
    /// and the braking term stalls the robot before it (see `tests/nav_controllers.rs`).
    pub k_iw_radps: f64,
    /// Largest angular speed after the correction, rad/s (> 0). Default 1.5. This bounds the
    /// command the controller returns; [`PathFollowingConfig::w_max_radps`](super::PathFollowingConfig::w_max_radps)
    /// bounds only the path follower's own output, before the obstacle correction is added:
    /// to limit the robot's turn rate, set this one (and the follower's no higher).
    pub w_max_radps: f64,
}

impl Default for FusionConfig {
    fn default() -> Self {
        Self {
            k_p: 2.0,
            k_iv_mps: 0.15,
            k_iw_radps: 2.0,
            w_max_radps: 1.5,
        }
    }
}

impl FusionConfig {
    /// Checks every field's range.
    ///
    /// Errors: [`crate::Error::InvalidParameter`] naming the first bad field.
    pub fn validate(&self) -> Result<()> {
        non_negative("k_p", self.k_p)?;
        non_negative("k_iv_mps", self.k_iv_mps)?;
        non_negative("k_iw_radps", self.k_iw_radps)?;
        crate::error::positive("w_max_radps", self.w_max_radps)?;
        Ok(())
    }

    /// The reduction factor `1 / (1 + k_p sqrt(p))` of Algorithm 2 step 7, `p` clamped to
    /// `[0, 1]` (NaN counts as 1, the cautious choice).
    pub fn reduction(&self, p: f64) -> f64 {
        let p = if p.is_nan() { 1.0 } else { p.clamp(0.0, 1.0) };
        1.0 / (1.0 + self.k_p * p.sqrt())
    }

    /// Eq. (3): the commanded `(v_c, w_c)`, m/s and rad/s, from the path follower's `(v, w)`,
    /// the collision probability `p` and the repulsion (see the module docs).
    ///
    /// ```
    /// use grovemap::nav::{FusionConfig, Repulsion};
    /// let cfg = FusionConfig::default();
    /// let (v, w) = cfg.fuse(1.0, 0.0, 1.0, &Repulsion::none());
    /// assert!((v - 1.0 / 3.0).abs() < 1e-12 && w == 0.0);
    /// ```
    pub fn fuse(&self, v_mps: f64, w_radps: f64, p: f64, f: &Repulsion) -> (f64, f64) {
        let v = if f.stop {
            0.0
        } else {
            (v_mps * self.reduction(p) - self.k_iv_mps * f.f_longitudinal.abs()).max(0.0)
        };
        let w =
            (w_radps + self.k_iw_radps * f.f_lateral).clamp(-self.w_max_radps, self.w_max_radps);
        (v, w)
    }
}
