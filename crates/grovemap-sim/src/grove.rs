//! The simulated grove: the paper's regular geometry plus Gaussian noise on every tree
//! (Section 6: "a virtual fruit grove with a regular geometry plus a Gaussian noise").

use grovemap::{GroveLayout, NearestTree as _, Point2, Real, Rect, RegularGrove, TreeId, Vector2};
use rand_distr::{Distribution as _, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::error::{Result, SimError, non_negative, positive};
use crate::raycast::Circle;

/// The grove part of a scenario: rows of trees on a regular grid with noisy positions.
///
/// Defaults: 9 rows of 14 trees, 6 m between rows and 4 m along them (the paper's Fig. 2
/// spacings), trunk radius 0.15 m, position noise 0.15 m per axis. The grove then covers
/// 9 x 6 m by 14 x 4 m, about 3000 m^2 as in Section 6.1.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GroveConfig {
    /// Number of rows (at least 1).
    pub rows: u32,
    /// Trees per row (at least 1).
    pub trees_per_row: u32,
    /// Distance between rows, metres.
    pub row_spacing_m: Real,
    /// Distance between trees along a row, metres.
    pub tree_spacing_m: Real,
    /// Trunk radius, metres.
    pub trunk_radius_m: Real,
    /// Standard deviation of each tree's position noise per axis, metres.
    pub position_noise_sd_m: Real,
}

impl Default for GroveConfig {
    fn default() -> Self {
        Self {
            rows: 9,
            trees_per_row: 14,
            row_spacing_m: grovemap::grove::PAPER_ROW_SPACING_M,
            tree_spacing_m: grovemap::grove::PAPER_TREE_SPACING_M,
            trunk_radius_m: 0.15,
            position_noise_sd_m: 0.15,
        }
    }
}

impl GroveConfig {
    /// The nominal layout: tree 0 of row 0 at the origin, rows along +x.
    pub fn layout(&self) -> GroveLayout {
        GroveLayout {
            rows: self.rows,
            trees_per_row: self.trees_per_row,
            row_spacing_m: self.row_spacing_m,
            tree_spacing_m: self.tree_spacing_m,
            origin: Point2::origin(),
            heading_rad: 0.0,
            trunk_radius_m: self.trunk_radius_m,
        }
    }

    /// Builds the grove, drawing each tree's noise from the generator seeded with `seed`
    /// (x then y per tree, in id order).
    ///
    /// Errors: [`SimError::InvalidParameter`] for a zero count, a non-positive spacing, a
    /// negative radius or noise; [`SimError::Core`] if the core rejects the layout.
    pub fn build(&self, seed: u64) -> Result<SimGrove> {
        use rand::SeedableRng as _;
        if self.rows == 0 || self.trees_per_row == 0 {
            return Err(SimError::InvalidParameter {
                name: "grove.rows * grove.trees_per_row",
                value: f64::from(self.rows) * f64::from(self.trees_per_row),
                expected: "at least one row of at least one tree",
            });
        }
        positive("grove.row_spacing_m", self.row_spacing_m)?;
        positive("grove.tree_spacing_m", self.tree_spacing_m)?;
        non_negative("grove.trunk_radius_m", self.trunk_radius_m)?;
        non_negative("grove.position_noise_sd_m", self.position_noise_sd_m)?;
        let nominal = RegularGrove::new(self.layout())?;
        let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(seed);
        let sd = self.position_noise_sd_m;
        let corrections: Vec<Vector2> = (0..nominal.place_count())
            .map(|_| {
                let x: f64 = StandardNormal.sample(&mut rng);
                let y: f64 = StandardNormal.sample(&mut rng);
                Vector2::new(sd * x, sd * y)
            })
            .collect();
        let truth = nominal.clone().with_corrections(&corrections)?;
        let trunks = (0..truth.place_count() as u32)
            .filter_map(|i| truth.tree_position(TreeId(i)))
            .collect();
        let (s, d) = (self.tree_spacing_m, self.row_spacing_m);
        let area = Rect::new(
            Point2::new(-0.5 * s, -0.5 * d),
            Point2::new(
                (f64::from(self.trees_per_row) - 0.5) * s,
                (f64::from(self.rows) - 0.5) * d,
            ),
        )
        .ok_or(SimError::InvalidParameter {
            name: "grove.tree_spacing_m",
            value: s,
            expected: "spacings that give a finite grove area",
        })?;
        Ok(SimGrove {
            nominal,
            truth,
            trunks,
            area,
        })
    }
}

/// A built grove: the nominal grid the mapping side knows, and the true (noisy) trees.
#[derive(Debug, Clone)]
pub struct SimGrove {
    nominal: RegularGrove,
    truth: RegularGrove,
    trunks: Vec<Point2>,
    area: Rect,
}

impl SimGrove {
    /// The nominal grid, without noise: what a robot is told about the plantation.
    pub fn nominal(&self) -> &RegularGrove {
        &self.nominal
    }

    /// The true grove: the nominal grid with each tree's noise as its correction.
    pub fn truth(&self) -> &RegularGrove {
        &self.truth
    }

    /// The true trunk centres, by tree id.
    pub fn trunk_positions(&self) -> &[Point2] {
        &self.trunks
    }

    /// The trunk radius, metres.
    pub fn trunk_radius_m(&self) -> Real {
        self.nominal.layout().trunk_radius_m
    }

    /// The trunks as circles for the laser.
    pub fn trunk_circles(&self) -> impl Iterator<Item = Circle> + '_ {
        let r = self.trunk_radius_m();
        self.trunks.iter().map(move |&c| Circle::new(c, r))
    }

    /// The nominal area of the plantation: each tree's `tree_spacing x row_spacing` cell,
    /// `[-s/2, (n - 1/2) s] x [-d/2, (m - 1/2) d]`.
    pub fn area(&self) -> Rect {
        self.area
    }
}
