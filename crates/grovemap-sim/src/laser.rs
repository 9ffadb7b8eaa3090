//! The 2-D laser: a SICK-LMS-like scanner, ray cast against the world's circles.

use grovemap::{Point2, Pose2, Real, ScanGeometry, Vector2};
use rand::rngs::Xoshiro256PlusPlus;
use rand_distr::{Distribution as _, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::error::{Result, SimError, non_negative, positive};
use crate::raycast::{Circle, CircleGrid, ray_circle};

/// The laser part of a scenario.
///
/// Defaults: 180 degrees in 1 degree steps (181 beams), ranges `[0.05, 30)` m, 1 cm Gaussian
/// range noise, 10 Hz, mounted 0.16 m ahead of the robot centre (ARIA's P3-AT laser mount).
/// Beams use the paper's convention: bearing 0 is the sensor's right, `pi/2` ahead, `pi` left,
/// so the scan matches [`ScanGeometry::paper_uniform`] with first bearing 0 (see
/// [`Laser::geometry`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LaserConfig {
    /// Field of view, degrees (centred ahead).
    pub fov_deg: Real,
    /// Angle between beams, degrees (`fov_deg` must be a whole multiple).
    pub resolution_deg: Real,
    /// Smallest valid range, metres.
    pub range_min_m: Real,
    /// Largest range; beams that hit nothing report exactly this (dropped by the core's
    /// gating as "at or above max"), metres.
    pub range_max_m: Real,
    /// Standard deviation of the Gaussian range noise, metres.
    pub range_noise_sd_m: Real,
    /// Scans per second.
    pub rate_hz: Real,
    /// Mounting position ahead of the robot centre, metres.
    pub mount_x_m: Real,
    /// Mounting position to the left of the robot centre, metres.
    pub mount_y_m: Real,
}

impl Default for LaserConfig {
    fn default() -> Self {
        Self {
            fov_deg: 180.0,
            resolution_deg: 1.0,
            range_min_m: 0.05,
            range_max_m: 30.0,
            range_noise_sd_m: 0.01,
            rate_hz: 10.0,
            mount_x_m: 0.16,
            mount_y_m: 0.0,
        }
    }
}

/// A laser scanner built from a [`LaserConfig`]: beam directions and noise.
#[derive(Debug, Clone)]
pub struct Laser {
    config: LaserConfig,
    /// `(cos, sin)` of each beam's angle from the robot's forward axis.
    dirs_robot: Vec<(Real, Real)>,
    geometry: ScanGeometry,
}

impl Laser {
    /// Builds the scanner.
    ///
    /// Errors: [`SimError::InvalidParameter`] for a field of view outside `(0, 360]`, a
    /// resolution that does not divide it, range limits that are not `0 <= min < max`, a
    /// negative noise or a rate that is not positive.
    pub fn new(config: LaserConfig) -> Result<Self> {
        positive("laser.fov_deg", config.fov_deg)?;
        if config.fov_deg > 360.0 {
            return Err(SimError::InvalidParameter {
                name: "laser.fov_deg",
                value: config.fov_deg,
                expected: "at most 360",
            });
        }
        positive("laser.resolution_deg", config.resolution_deg)?;
        let steps = config.fov_deg / config.resolution_deg;
        if (steps - steps.round()).abs() > 1e-9 || steps.round() > 1e5 {
            return Err(SimError::InvalidParameter {
                name: "laser.resolution_deg",
                value: config.resolution_deg,
                expected: "a divisor of laser.fov_deg giving at most 100000 steps",
            });
        }
        non_negative("laser.range_min_m", config.range_min_m)?;
        if !(config.range_max_m > config.range_min_m && config.range_max_m.is_finite()) {
            return Err(SimError::InvalidParameter {
                name: "laser.range_max_m",
                value: config.range_max_m,
                expected: "a finite number above laser.range_min_m",
            });
        }
        non_negative("laser.range_noise_sd_m", config.range_noise_sd_m)?;
        positive("laser.rate_hz", config.rate_hz)?;
        crate::error::finite("laser.mount_x_m", config.mount_x_m)?;
        crate::error::finite("laser.mount_y_m", config.mount_y_m)?;
        let n = steps.round() as usize + 1;
        let inc = config.resolution_deg.to_radians();
        // Paper bearing b: forward angle b - pi/2.
        let first = 0.5 * (180.0 - config.fov_deg).to_radians();
        let dirs_robot = (0..n)
            .map(|i| {
                let a = first + i as Real * inc - std::f64::consts::FRAC_PI_2;
                (a.cos(), a.sin())
            })
            .collect();
        let geometry = ScanGeometry::paper_uniform(
            first,
            inc,
            n,
            config.range_min_m,
            config.range_max_m,
            Pose2::new(config.mount_x_m, config.mount_y_m, 0.0),
        )?;
        Ok(Self {
            config,
            dirs_robot,
            geometry,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &LaserConfig {
        &self.config
    }

    /// The number of beams, `fov / resolution + 1`.
    pub fn beam_count(&self) -> usize {
        self.dirs_robot.len()
    }

    /// The scan geometry for the core's pipeline: paper convention, first bearing
    /// `(180 - fov) / 2` degrees (0 for 180 degrees), this laser's increment, limits and mount.
    pub fn geometry(&self) -> &ScanGeometry {
        &self.geometry
    }

    /// The seconds between scans.
    pub fn period_s(&self) -> Real {
        1.0 / self.config.rate_hz
    }

    /// The world pose of the sensor when the robot is at `robot`.
    pub fn sensor_pose(&self, robot: Pose2) -> Pose2 {
        robot.compose(&Pose2::new(
            self.config.mount_x_m,
            self.config.mount_y_m,
            0.0,
        ))
    }

    /// Casts one noiseless scan from robot pose `robot` against the static `grid` and the
    /// `dynamic` circles, writing the true range of each beam (or `range_max_m` for no hit
    /// within range) into `out` (cleared first). `dynamic` circles farther than the range
    /// (plus radius) are culled once per scan, so each beam tests only the nearby ones.
    pub fn cast_true_into(
        &self,
        robot: Pose2,
        grid: &CircleGrid,
        dynamic: &[Circle],
        out: &mut Vec<Real>,
    ) {
        let sensor = self.sensor_pose(robot);
        let o = sensor.position();
        let max = self.config.range_max_m;
        let near: Vec<Circle> = dynamic
            .iter()
            .filter(|c| (c.center - o).norm() <= max + c.radius_m)
            .copied()
            .collect();
        let (s, c) = sensor.theta_rad.sin_cos();
        out.clear();
        out.extend(self.dirs_robot.iter().map(|&(dx, dy)| {
            let d = Vector2::new(c * dx - s * dy, s * dx + c * dy);
            let mut best = grid.cast(o, d, max).unwrap_or(Real::INFINITY);
            for circle in &near {
                if let Some(t) = ray_circle(o, d, circle)
                    && t < best
                {
                    best = t;
                }
            }
            best.min(max)
        }));
    }

    /// Adds the Gaussian range noise to true ranges: hits (true range below `range_max_m`)
    /// get `N(0, sd)` added and are clamped to `[range_min_m, range_max_m]`; misses stay at
    /// `range_max_m`. Writes `f32` ranges into `out` (cleared first).
    pub fn add_noise_into(
        &self,
        true_ranges: &[Real],
        rng: &mut Xoshiro256PlusPlus,
        out: &mut Vec<f32>,
    ) {
        let c = &self.config;
        out.clear();
        out.extend(true_ranges.iter().map(|&r| {
            if r >= c.range_max_m {
                c.range_max_m as f32
            } else {
                let z: f64 = StandardNormal.sample(rng);
                (r + c.range_noise_sd_m * z).clamp(c.range_min_m, c.range_max_m) as f32
            }
        }));
    }

    /// The world point of beam `i` at `range_m` from robot pose `robot` (for checks and
    /// plots), or `None` past the last beam.
    pub fn beam_point(&self, robot: Pose2, i: usize, range_m: Real) -> Option<Point2> {
        let &(dx, dy) = self.dirs_robot.get(i)?;
        let sensor = self.sensor_pose(robot);
        Some(sensor.transform_point(Point2::new(dx * range_m, dy * range_m)))
    }
}
