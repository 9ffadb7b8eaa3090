//! Weeds: static circular patches placed at random around the trees, denser where a smooth
//! intensity field is higher (paper Section 6.1: "weeds are randomly placed around the trees";
//! Fig. 6's red zones "can reveal a problem in the irrigation system").

use grovemap::{Point2, Real, Rect};
use rand::RngExt as _;
use serde::{Deserialize, Serialize};

use crate::error::{Result, SimError, non_negative, positive};
use crate::grove::SimGrove;
use crate::raycast::Circle;

/// The weed part of a scenario.
///
/// Patch centres are drawn by rejection: pick a tree uniformly, a direction uniformly and a
/// distance from its trunk centre uniformly in `[distance_min_m, distance_max_m]`; accept with
/// probability `intensity(p) / intensity_max`, where the intensity is
/// `background + sum_j exp(-|p - c_j|^2 / (2 hotspot_sd_m^2))` over `hotspots` centres drawn
/// uniformly over the grove area. Radii are uniform in `[radius_min_m, radius_max_m]`.
///
/// Keep `distance_min_m - radius_max_m` above the trunk radius plus the classifier's `delta`
/// if the weeds must be seen as out-of-structure objects (the defaults leave 0.6 m).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WeedConfig {
    /// Number of patches (0 for none).
    pub patches: u32,
    /// Smallest patch radius, metres.
    pub radius_min_m: Real,
    /// Largest patch radius, metres.
    pub radius_max_m: Real,
    /// Smallest distance of a patch centre from its tree's trunk centre, metres.
    pub distance_min_m: Real,
    /// Largest distance of a patch centre from its tree's trunk centre, metres.
    pub distance_max_m: Real,
    /// Number of Gaussian hotspots of the intensity field.
    pub hotspots: u32,
    /// Standard deviation of each hotspot, metres.
    pub hotspot_sd_m: Real,
    /// The intensity floor, relative to a hotspot's peak of 1 (0 = weeds only near hotspots).
    pub background: Real,
}

impl Default for WeedConfig {
    fn default() -> Self {
        Self {
            patches: 150,
            radius_min_m: 0.1,
            radius_max_m: 0.3,
            distance_min_m: 1.05,
            distance_max_m: 2.4,
            hotspots: 3,
            hotspot_sd_m: 7.0,
            background: 0.15,
        }
    }
}

impl WeedConfig {
    /// Places the weeds around `grove`'s true trees with the generator seeded by `seed`.
    ///
    /// Errors: [`SimError::InvalidParameter`] for inconsistent radii or distances, a negative
    /// background or a background of 0 without hotspots; [`SimError::PlacementFailed`] after
    /// `1000 x patches` rejected candidates.
    pub fn build(&self, grove: &SimGrove, seed: u64) -> Result<WeedField> {
        use rand::SeedableRng as _;
        positive("weeds.radius_min_m", self.radius_min_m)?;
        positive("weeds.radius_max_m", self.radius_max_m)?;
        if self.radius_max_m < self.radius_min_m {
            return Err(SimError::InvalidParameter {
                name: "weeds.radius_max_m",
                value: self.radius_max_m,
                expected: "at least weeds.radius_min_m",
            });
        }
        non_negative("weeds.distance_min_m", self.distance_min_m)?;
        if !(self.distance_max_m >= self.distance_min_m && self.distance_max_m.is_finite()) {
            return Err(SimError::InvalidParameter {
                name: "weeds.distance_max_m",
                value: self.distance_max_m,
                expected: "a finite number at least weeds.distance_min_m",
            });
        }
        positive("weeds.hotspot_sd_m", self.hotspot_sd_m)?;
        non_negative("weeds.background", self.background)?;
        if self.hotspots == 0 && self.background <= 0.0 {
            return Err(SimError::InvalidParameter {
                name: "weeds.background",
                value: self.background,
                expected: "a positive background when there are no hotspots",
            });
        }
        let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(seed);
        let area = grove.area();
        let hotspots: Vec<Point2> = (0..self.hotspots)
            .map(|_| {
                Point2::new(
                    rng.random_range(area.min().x..=area.max().x),
                    rng.random_range(area.min().y..=area.max().y),
                )
            })
            .collect();
        let mut field = WeedField {
            patches: Vec::with_capacity(self.patches as usize),
            hotspots,
            hotspot_sd_m: self.hotspot_sd_m,
            background: self.background,
            total_area_m2: 0.0,
        };
        let trunks = grove.trunk_positions();
        let wanted = self.patches as usize;
        if wanted == 0 {
            return Ok(field);
        }
        if trunks.is_empty() {
            return Err(SimError::PlacementFailed {
                what: "weed patches (the grove has no tree)",
                placed: 0,
                wanted,
                attempts: 0,
            });
        }
        let max_intensity = self.background + f64::from(self.hotspots);
        let max_attempts = 1000 * wanted;
        let mut attempts = 0;
        while field.patches.len() < wanted {
            if attempts >= max_attempts {
                return Err(SimError::PlacementFailed {
                    what: "weed patches",
                    placed: field.patches.len(),
                    wanted,
                    attempts,
                });
            }
            attempts += 1;
            let tree = trunks[rng.random_range(0..trunks.len())];
            let a = rng.random_range(0.0..std::f64::consts::TAU);
            let d = rng.random_range(self.distance_min_m..=self.distance_max_m);
            let p = Point2::new(tree.x + d * a.cos(), tree.y + d * a.sin());
            let u: f64 = rng.random_range(0.0..max_intensity);
            if u >= field.intensity_at(p) {
                continue;
            }
            let r = rng.random_range(self.radius_min_m..=self.radius_max_m);
            field.total_area_m2 += std::f64::consts::PI * r * r;
            field.patches.push(Circle::new(p, r));
        }
        Ok(field)
    }
}

/// The placed weeds and the field they were drawn from: the ground truth for weed maps.
#[derive(Debug, Clone, PartialEq)]
pub struct WeedField {
    patches: Vec<Circle>,
    hotspots: Vec<Point2>,
    hotspot_sd_m: Real,
    background: Real,
    total_area_m2: Real,
}

impl WeedField {
    /// The weed patches, in placement order.
    pub fn patches(&self) -> &[Circle] {
        &self.patches
    }

    /// The hotspot centres of the intensity field.
    pub fn hotspots(&self) -> &[Point2] {
        &self.hotspots
    }

    /// The (unnormalised) intensity that guided the placement at `p`: `background + sum_j
    /// exp(-|p - c_j|^2 / (2 sd^2))`. Patches are only placed around trees, so this is the
    /// relative density along the tree rows, not a density over the plane.
    pub fn intensity_at(&self, p: Point2) -> Real {
        let k = -0.5 / (self.hotspot_sd_m * self.hotspot_sd_m);
        self.background
            + self
                .hotspots
                .iter()
                .map(|c| ((p - c).norm_squared() * k).exp())
                .sum::<Real>()
    }

    /// The true weed density at `p`, per square metre, normalised to integrate to 1 over the
    /// plane: the sum over the patches covering `p` of `1 / A`, where `A` is the total patch
    /// area (overlapping patches count twice, so the integral stays exactly 1). 0 when there
    /// are no weeds. `O(patches)`.
    pub fn true_density_at(&self, p: Point2) -> Real {
        if self.total_area_m2 <= 0.0 {
            return 0.0;
        }
        let covering = self
            .patches
            .iter()
            .filter(|c| (p - c.center).norm_squared() <= c.radius_m * c.radius_m)
            .count();
        covering as Real / self.total_area_m2
    }

    /// [`WeedField::true_density_at`] averaged over each cell of an `nx x ny` grid on
    /// `rect` (`ss x ss` sample points per cell, `ss >= 1`), row-major from the bottom-left
    /// cell (`values[iy * nx + ix]`), per square metre: compare it with an estimated map on
    /// the same grid. `O(nx ny ss^2 patches)`.
    pub fn true_density_grid(&self, rect: Rect, nx: usize, ny: usize, ss: usize) -> Vec<Real> {
        let ss = ss.max(1);
        let (w, h) = (rect.width() / nx as Real, rect.height() / ny as Real);
        let mut out = Vec::with_capacity(nx * ny);
        for iy in 0..ny {
            for ix in 0..nx {
                let mut acc = 0.0;
                for sy in 0..ss {
                    for sx in 0..ss {
                        let p = Point2::new(
                            rect.min().x + w * (ix as Real + (sx as Real + 0.5) / ss as Real),
                            rect.min().y + h * (iy as Real + (sy as Real + 0.5) / ss as Real),
                        );
                        acc += self.true_density_at(p);
                    }
                }
                out.push(acc / (ss * ss) as Real);
            }
        }
        out
    }

    /// The total area of the patches, square metres (overlaps counted twice).
    pub fn total_area_m2(&self) -> Real {
        self.total_area_m2
    }
}
