//! Algorithm 2's collision probability (paper, Section 5, steps 2 to 4): the estimated
//! probability mass of out-of-structure objects in a rectangle ahead of the robot.
//!
//! The rectangle ([`CollisionArea`]) spans `x in [offset, offset + length]`,
//! `y in [-width/2, width/2]` in the robot frame, so it turns with the heading. Its probability
//!
//! ```text
//! p = integral over the rectangle of f(x) dx,   f the KDE of eq. (2)
//! ```
//!
//! is a true probability in `[0, 1]`. The paper "averages the transit probabilities" of random
//! points; averaging densities (1/m^2) gives a density, so here the mean is multiplied by the
//! area (Monte Carlo integration), which gives the mass, and clamped to `[0, 1]`.
//!
//! `p` is a share of the whole map's mass: see [`collision_probability`].
//!
//! Three estimators ([`CollisionEstimator`]):
//! - [`CollisionEstimator::Random`]: the paper's, `n` uniform points; unbiased (before the
//!   clamp), standard deviation `A sd(f) / sqrt(n)`.
//! - [`CollisionEstimator::Lattice`]: the midpoint rule on a fixed `nx x ny` lattice of cell
//!   centres; deterministic, error at most `A (dx^2 + dy^2) max|f''| / 24` for cell sides
//!   `dx, dy`, which is `O(1/n)` against the random estimate's `O(1/sqrt(n))`.
//! - [`CollisionEstimator::Exact`]: the integral in closed form. For an isotropic bandwidth
//!   the kernel factorises along the rectangle's own axes at any heading
//!   ([`Kde::probability_in_rotated`]); when the rectangle is axis-aligned this is
//!   [`Kde::probability_in`]. For an anisotropic bandwidth and a heading that is not a multiple
//!   of `pi/2` there is no closed form: a 32 x 32 lattice is used instead (documented, not exact).

use rand::{Rng, RngExt as _};

use crate::error::{Error, Result, finite, positive};
use crate::kde::Kde;
use crate::math::{Point2, Pose2, Rect};

/// The rectangle ahead of the robot of Algorithm 2 step 2, robot frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CollisionArea {
    /// Length along the heading, metres (> 0). Default 2.0.
    pub length_m: f64,
    /// Width across the heading, metres (> 0). Default 1.0 (the P3-AT is 0.5 m wide).
    pub width_m: f64,
    /// Distance from the robot's origin to the rectangle's near edge, metres (>= 0). Default 0.3.
    pub offset_m: f64,
}

impl Default for CollisionArea {
    fn default() -> Self {
        Self {
            length_m: 2.0,
            width_m: 1.0,
            offset_m: 0.3,
        }
    }
}

impl CollisionArea {
    /// Checks every field's range.
    ///
    /// Errors: [`Error::InvalidParameter`] naming the first bad field.
    pub fn validate(&self) -> Result<()> {
        positive("length_m", self.length_m)?;
        positive("width_m", self.width_m)?;
        super::path_following::non_negative("offset_m", self.offset_m)?;
        Ok(())
    }

    /// Area, square metres.
    pub fn area_m2(&self) -> f64 {
        self.length_m * self.width_m
    }

    /// The world point of the robot-frame rectangle coordinates `(u, w)`, `u in [0, 1]` along
    /// the length from the near edge, `w in [0, 1]` across from the right edge.
    pub fn point_at(&self, pose: &Pose2, u: f64, w: f64) -> Point2 {
        pose.transform_point(Point2::new(
            self.offset_m + u * self.length_m,
            (w - 0.5) * self.width_m,
        ))
    }

    /// The rectangle's centre, world frame.
    pub fn center(&self, pose: &Pose2) -> Point2 {
        self.point_at(pose, 0.5, 0.5)
    }

    /// The rectangle as an axis-aligned [`Rect`] when the heading is a multiple of `pi/2`
    /// (within `1e-12` rad), else `None`.
    pub fn axis_aligned(&self, pose: &Pose2) -> Option<Rect> {
        let q = pose.theta_rad / std::f64::consts::FRAC_PI_2;
        if (q - q.round()).abs() > 1e-12 {
            return None;
        }
        Rect::new(self.point_at(pose, 0.0, 0.0), self.point_at(pose, 1.0, 1.0))
    }
}

/// How the collision probability is estimated (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CollisionEstimator {
    /// The paper's: `samples` uniform random points, mean density times area.
    Random {
        /// Number of points (> 0).
        samples: usize,
    },
    /// The midpoint rule on an `nx x ny` lattice of cell centres, mean density times area.
    Lattice {
        /// Points along the length (> 0).
        nx: usize,
        /// Points across the width (> 0).
        ny: usize,
    },
    /// The closed-form integral (a 32 x 32 lattice for a rotated rectangle under an
    /// anisotropic bandwidth).
    Exact,
}

impl Default for CollisionEstimator {
    /// A 5 x 5 lattice: 25 density queries per step.
    fn default() -> Self {
        Self::Lattice { nx: 5, ny: 5 }
    }
}

/// The most density queries one estimate may take ([`CollisionEstimator::Random`]'s
/// `samples`, [`CollisionEstimator::Lattice`]'s `nx * ny`): 65,536, some 5 ms a step at
/// C = 10^4 on one core, against 25 by default. A count beyond it is a mistake (a control
/// step that no longer returns), not a finer estimate.
pub const MAX_COLLISION_QUERIES: usize = 1 << 16;

impl CollisionEstimator {
    /// Checks the counts.
    ///
    /// Errors: [`Error::InvalidParameter`] for a zero count, or more density queries per
    /// estimate than [`MAX_COLLISION_QUERIES`].
    pub fn validate(&self) -> Result<()> {
        let bad = |name, value: usize, expected| Error::InvalidParameter {
            name,
            value: value as f64,
            expected,
        };
        let positive = "a positive count";
        let bounded = "at most MAX_COLLISION_QUERIES (65,536) density queries per estimate";
        match *self {
            Self::Random { samples: 0 } => Err(bad("samples", 0, positive)),
            Self::Lattice { nx: 0, .. } => Err(bad("nx", 0, positive)),
            Self::Lattice { ny: 0, .. } => Err(bad("ny", 0, positive)),
            Self::Random { samples } if samples > MAX_COLLISION_QUERIES => {
                Err(bad("samples", samples, bounded))
            }
            Self::Lattice { nx, ny } if nx.saturating_mul(ny) > MAX_COLLISION_QUERIES => {
                Err(bad("nx * ny", nx.saturating_mul(ny), bounded))
            }
            _ => Ok(()),
        }
    }
}

/// The collision probability `p` in `[0, 1]` of `area` ahead of `pose` under `kde`, by
/// `estimator` (Algorithm 2 steps 2 to 4). `rng` is drawn from only by
/// [`CollisionEstimator::Random`]. `O(samples x window)`.
///
/// `p` is the share of the map's whole mass in the rectangle: the KDE of eq. (2) integrates to
/// 1 over all stored observations, so the same objects ahead give a `p` ten times smaller when
/// the map also holds nine times as many observations elsewhere. This is the paper's
/// definition, and why the speed constant of eq. (3) ([`crate::nav::FusionConfig::k_p`], the
/// paper's `k_c`) is tuned for the map's extent (the README's `export` section gives figures
/// on real logs).
///
/// Errors: a non-finite pose; an invalid area or estimator.
///
/// ```
/// use grovemap::{Bandwidth, Kde, Observation, ObservationStore, Pose2};
/// use grovemap::nav::{CollisionArea, CollisionEstimator, collision_probability};
/// use rand::SeedableRng as _;
/// let mut store = ObservationStore::builder().build()?;
/// for i in 0..50 {
///     store.insert(Observation::new(1.3 + 0.002 * i as f64, 0.0, 0.0))?;
/// }
/// let kde = Kde::new(&store, Bandwidth::isotropic(0.3)?);
/// let mut rng = grovemap::Xoshiro256PlusPlus::seed_from_u64(1);
/// let area = CollisionArea::default();
/// let exact = collision_probability(&kde, &Pose2::identity(), &area, CollisionEstimator::Exact, &mut rng)?;
/// let lattice = collision_probability(&kde, &Pose2::identity(), &area, CollisionEstimator::default(), &mut rng)?;
/// assert!(exact > 0.85 && (lattice - exact).abs() < 0.1);
/// # Ok::<(), grovemap::Error>(())
/// ```
pub fn collision_probability(
    kde: &Kde<'_>,
    pose: &Pose2,
    area: &CollisionArea,
    estimator: CollisionEstimator,
    rng: &mut impl Rng,
) -> Result<f64> {
    finite("pose x", pose.x_m)?;
    finite("pose y", pose.y_m)?;
    finite("pose theta", pose.theta_rad)?;
    area.validate()?;
    estimator.validate()?;
    match estimator {
        CollisionEstimator::Random { samples } => random_estimate(kde, pose, area, samples, rng),
        CollisionEstimator::Lattice { nx, ny } => lattice_estimate(kde, pose, area, nx, ny),
        CollisionEstimator::Exact => exact(kde, pose, area),
    }
}

/// The paper's estimate: the mean density at `samples` uniform points times the area, clamped.
fn random_estimate(
    kde: &Kde<'_>,
    pose: &Pose2,
    area: &CollisionArea,
    samples: usize,
    rng: &mut impl Rng,
) -> Result<f64> {
    let mut sum = 0.0;
    for _ in 0..samples {
        let (u, w) = (rng.random::<f64>(), rng.random::<f64>());
        sum += kde.density(area.point_at(pose, u, w))?;
    }
    Ok((sum / samples as f64 * area.area_m2()).clamp(0.0, 1.0))
}

/// The midpoint rule: the mean density at the `nx x ny` cell centres times the area, clamped.
fn lattice_estimate(
    kde: &Kde<'_>,
    pose: &Pose2,
    area: &CollisionArea,
    nx: usize,
    ny: usize,
) -> Result<f64> {
    let mut sum = 0.0;
    for i in 0..nx {
        let u = (i as f64 + 0.5) / nx as f64;
        for j in 0..ny {
            let w = (j as f64 + 0.5) / ny as f64;
            sum += kde.density(area.point_at(pose, u, w))?;
        }
    }
    Ok((sum / (nx * ny) as f64 * area.area_m2()).clamp(0.0, 1.0))
}

fn exact(kde: &Kde<'_>, pose: &Pose2, area: &CollisionArea) -> Result<f64> {
    if let Some(rect) = area.axis_aligned(pose) {
        return Ok(kde.probability_in(&rect));
    }
    if let Some(p) = kde.probability_in_rotated(
        area.center(pose),
        0.5 * area.length_m,
        0.5 * area.width_m,
        pose.theta_rad,
    ) {
        return Ok(p);
    }
    lattice_estimate(kde, pose, area, 32, 32)
}
