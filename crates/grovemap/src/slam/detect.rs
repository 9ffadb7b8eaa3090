//! Tree detection: from a classified scan's tree hits to trunk-centre measurements.

use nalgebra::{Matrix2, Vector2 as NVector2};

use super::measure::RangeBearing;
use crate::error::{Result, positive};
use crate::grove::TreeId;
use crate::math::{Point2, Real, Vector2};
use crate::scan::{ScanGeometry, TreeObservation};

/// One trunk found in a scan: the measurement of its centre, with covariance, for the SLAM
/// update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TreeDetection {
    /// Range and bearing of the trunk centre from the sensor (see [`RangeBearing`]).
    pub z: RangeBearing,
    /// Covariance of `(range_m, bearing_rad)`, m^2, m rad, rad^2.
    pub cov: Matrix2<Real>,
    /// The trunk diameter, metres (the detector's fixed radius doubled, or what a dataset
    /// reports).
    pub diameter_m: Real,
    /// How many beams hit the trunk (0 when the detection did not come from beams).
    pub beams: u32,
    /// The tree the classifier attributed the hits to, if they came from a classified scan.
    /// A hint only: the SLAM filter makes its own data association.
    pub tree_hint: Option<TreeId>,
}

impl TreeDetection {
    /// A detection from a measurement and independent range and bearing standard deviations
    /// (`cov = diag(range_sd^2, bearing_sd^2)`), as a dataset that ships detections gives them.
    pub fn new(z: RangeBearing, range_sd_m: Real, bearing_sd_rad: Real, diameter_m: Real) -> Self {
        Self {
            z,
            cov: Matrix2::new(
                range_sd_m * range_sd_m,
                0.0,
                0.0,
                bearing_sd_rad * bearing_sd_rad,
            ),
            diameter_m,
            beams: 0,
            tree_hint: None,
        }
    }
}

/// Groups a classified scan's tree hits into trunks and measures each trunk's centre
/// (the front end of the SLAM block of the paper's Fig. 4, fed by `z_t^a` of Section 4).
///
/// **Grouping.** The hits are taken in beam order; a hit joins the current group when its beam
/// index is at most `max_beam_gap` after the previous hit's, its range differs from the
/// previous hit's by at most `max_range_jump_m`, and the classifier attributed it to the same
/// tree. Groups with fewer than `min_beams` hits are dropped.
///
/// **Centre.** The returns of a trunk of radius `R` lie on the visible arc of a circle. The
/// centre `c` minimises `sum_i (|p_i - c| - R)^2` over the hit points `p_i` (sensor-centred,
/// robot axes): Gauss-Newton from the cluster centroid pushed back by `R` along its beam, at
/// most 10 iterations of a 2 x 2 solve, `O(beams)` each. If the fit fails (singular, moves
/// more than `2R` from the start, or puts the centre in front of the nearest hit) the start
/// itself is used: for one or two beams it is the estimate.
///
/// **Covariance.** `diag(range_sd^2, bearing_sd^2)`, the per-detection standard deviations
/// given at construction (a fixed-radius fit has a range error near the range noise and a
/// bearing error near a fraction of the beam spacing; the defaults leave room for bark that is
/// not a circle).
///
/// ```
/// use grovemap::{Point2, Pose2, ScanGeometry, TreeId, TreeObservation};
/// use grovemap::slam::TreeDetector;
/// // Three beams at 89.5, 90 and 90.5 degrees (paper convention) hitting a trunk 10 m ahead.
/// let geometry = ScanGeometry::paper_uniform(0.0, 0.5f64.to_radians(), 361, 0.1, 80.0, Pose2::identity())?;
/// let hit = |beam: u32, range_m: f64| TreeObservation {
///     tree: TreeId(0), beam, range_m, p_world: Point2::origin(), distance_m: 0.0,
/// };
/// let hits = [hit(179, 9.85), hit(180, 9.8), hit(181, 9.85)];
/// let detector = TreeDetector::new(0.2, 0.1, 0.01)?;
/// let mut found = Vec::new();
/// detector.detect_into(&geometry, &hits, &mut found);
/// assert_eq!(found.len(), 1);
/// assert!((found[0].z.range_m - 10.0).abs() < 0.05 && found[0].z.bearing_rad.abs() < 1e-9);
/// # Ok::<(), grovemap::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TreeDetector {
    trunk_radius_m: Real,
    range_sd_m: Real,
    bearing_sd_rad: Real,
    max_beam_gap: u32,
    max_range_jump_m: Real,
    min_beams: u32,
}

impl TreeDetector {
    /// A detector for trunks of radius `trunk_radius_m` with measurement standard deviations
    /// `range_sd_m` and `bearing_sd_rad`; groups allow a gap of 1 missing beam, a range jump
    /// of `max(0.5, 2 R)` m and need 1 beam (change with the `with_` methods).
    ///
    /// Errors: [`crate::Error::InvalidParameter`] unless all three are positive and finite.
    pub fn new(trunk_radius_m: Real, range_sd_m: Real, bearing_sd_rad: Real) -> Result<Self> {
        let r = positive("trunk_radius_m", trunk_radius_m)?;
        Ok(Self {
            trunk_radius_m: r,
            range_sd_m: positive("range_sd_m", range_sd_m)?,
            bearing_sd_rad: positive("bearing_sd_rad", bearing_sd_rad)?,
            max_beam_gap: 2,
            max_range_jump_m: (2.0 * r).max(0.5),
            min_beams: 1,
        })
    }

    /// The same detector joining hits whose beam indices differ by at most `gap` (1 = only
    /// adjacent beams).
    pub fn with_max_beam_gap(mut self, gap: u32) -> Self {
        self.max_beam_gap = gap.max(1);
        self
    }

    /// The same detector splitting groups where consecutive ranges jump by more than
    /// `jump_m`.
    ///
    /// Errors: [`crate::Error::InvalidParameter`] unless `jump_m` is positive and finite.
    pub fn with_max_range_jump(mut self, jump_m: Real) -> Result<Self> {
        self.max_range_jump_m = positive("max_range_jump_m", jump_m)?;
        Ok(self)
    }

    /// The same detector dropping groups of fewer than `n` hits.
    pub fn with_min_beams(mut self, n: u32) -> Self {
        self.min_beams = n.max(1);
        self
    }

    /// The trunk radius the centre fit assumes, metres.
    pub fn trunk_radius_m(&self) -> Real {
        self.trunk_radius_m
    }

    /// Groups `hits` (in beam order, as [`crate::ClassifiedScan::trees`] gives them, from a
    /// scan taken with `geometry`) into trunks and appends one [`TreeDetection`] per trunk to
    /// `out`. `O(hits)`; allocates only if `out` grows.
    pub fn detect_into(
        &self,
        geometry: &ScanGeometry,
        hits: &[TreeObservation],
        out: &mut Vec<TreeDetection>,
    ) {
        let mut start = 0;
        while start < hits.len() {
            let mut end = start + 1;
            while end < hits.len() {
                let (a, b) = (&hits[end - 1], &hits[end]);
                let joined = b.beam > a.beam
                    && b.beam - a.beam <= self.max_beam_gap
                    && (b.range_m - a.range_m).abs() <= self.max_range_jump_m
                    && b.tree == a.tree;
                if !joined {
                    break;
                }
                end += 1;
            }
            let group = &hits[start..end];
            if group.len() >= self.min_beams as usize
                && let Some(d) = self.measure(geometry, group)
            {
                out.push(d);
            }
            start = end;
        }
    }

    /// The centre of one group of hits, as a detection.
    fn measure(&self, geometry: &ScanGeometry, group: &[TreeObservation]) -> Option<TreeDetection> {
        let mount = geometry.mount().position();
        let mut pts: [Point2; MAX_FIT_POINTS] = [Point2::origin(); MAX_FIT_POINTS];
        let n = group.len().min(pts.len());
        // Keep the middle of very wide groups (a trunk never spans 64 beams in practice).
        let skip = (group.len() - n) / 2;
        for (slot, h) in pts.iter_mut().zip(&group[skip..skip + n]) {
            let p = geometry.beam_point_robot(h.beam as usize, h.range_m)?;
            *slot = Point2::new(p.x - mount.x, p.y - mount.y);
        }
        self.measure_points(&pts[..n], group.len() as u32, group.first().map(|h| h.tree))
            .map(|(d, _)| d)
    }

    /// The detection of a trunk whose hits are `pts` (sensor-centred, robot axes), from `beams`
    /// beams, with the fitted centre in the same frame: the one centre estimate both this
    /// detector and [`super::ScanSegmenter`] use. `None` for no points or a degenerate start.
    pub(crate) fn measure_points(
        &self,
        pts: &[Point2],
        beams: u32,
        tree_hint: Option<TreeId>,
    ) -> Option<(TreeDetection, Point2)> {
        let centre = fit_circle_fixed_radius(pts, self.trunk_radius_m)?;
        let z = RangeBearing::from_point(centre);
        // One hit leaves the beam's offset e from the centre line unknown (about uniform on
        // [-R, R], see `fit_circle_fixed_radius`): the centre's range then varies by
        // R sqrt(2/3 - pi^2/16) (0.223 R) and its bearing by R / (sqrt(3) d), added to the
        // stated noise.
        let r = self.trunk_radius_m;
        let (extra_range, extra_bearing) = if pts.len() == 1 {
            (
                r * r * (2.0 / 3.0 - std::f64::consts::PI.powi(2) / 16.0),
                r * r / (3.0 * z.range_m * z.range_m),
            )
        } else {
            (0.0, 0.0)
        };
        Some((
            TreeDetection {
                z,
                cov: Matrix2::new(
                    self.range_sd_m * self.range_sd_m + extra_range,
                    0.0,
                    0.0,
                    self.bearing_sd_rad * self.bearing_sd_rad + extra_bearing,
                ),
                diameter_m: 2.0 * self.trunk_radius_m,
                beams,
                tree_hint,
            },
            centre,
        ))
    }

    /// The range standard deviation of a detection, metres.
    pub fn range_sd_m(&self) -> Real {
        self.range_sd_m
    }

    /// The bearing standard deviation of a detection, radians.
    pub fn bearing_sd_rad(&self) -> Real {
        self.bearing_sd_rad
    }
}

/// The most hits of one trunk the centre fit uses (the middle ones of a wider group).
pub(crate) const MAX_FIT_POINTS: usize = 64;

/// The centre of a circle of known radius `r` through points seen from the origin (see
/// [`TreeDetector`]), or `None` for no points or a degenerate start.
///
/// - One hit: the beam met the trunk at an unknown lateral offset `e` from its centre line,
///   `e` about uniform on `[-R, R]`, so the centre lies `sqrt(R^2 - e^2)` beyond the hit,
///   `pi R / 4` on average: the hit plus `pi R / 4` along the beam (the hit plus `R` read
///   every centre long, by `(1 - pi / 4) R` on average).
/// - Two hits: the centre of the circle of radius `R` through both, on the far side of their
///   chord (exact for exact hits; the hits plus `R` read long again).
/// - Three or more: Gauss-Newton on `sum (|p_i - c| - R)^2` from the two-hit start.
pub(crate) fn fit_circle_fixed_radius(pts: &[Point2], r: Real) -> Option<Point2> {
    if pts.is_empty() {
        return None;
    }
    let n = pts.len() as Real;
    let mean = pts.iter().fold(Vector2::zeros(), |a, p| a + p.coords) / n;
    let dist = mean.norm();
    if dist.is_nan() || dist <= 1e-9 {
        return None;
    }
    let start = Point2::from(mean + mean * (r / dist));
    if pts.len() == 1 {
        return Some(Point2::from(
            mean + mean * (std::f64::consts::FRAC_PI_4 * r / dist),
        ));
    }
    if pts.len() == 2 {
        let (a, b) = (pts[0].coords, pts[1].coords);
        let half = (b - a) / 2.0;
        let h = half.norm();
        if h > 1e-12 && h <= r {
            // The chord's normal pointing away from the sensor.
            let mut nrm = Vector2::new(-half.y, half.x) / h;
            if nrm.dot(&mean) < 0.0 {
                nrm = -nrm;
            }
            return Some(Point2::from(mean + nrm * (r * r - h * h).sqrt()));
        }
        return Some(start);
    }
    let nearest = pts
        .iter()
        .map(|p| p.coords.norm())
        .fold(Real::INFINITY, Real::min);
    let mut c = start;
    for _ in 0..10 {
        let mut jtj = Matrix2::zeros();
        let mut jte = NVector2::zeros();
        for p in pts {
            let d = p - c;
            let len = d.norm();
            if len.is_nan() || len <= 1e-12 {
                continue;
            }
            let e = len - r;
            let j = NVector2::new(-d.x / len, -d.y / len);
            jtj += j * j.transpose();
            jte += j * e;
        }
        let step = jtj.try_inverse()? * jte;
        c -= Vector2::new(step.x, step.y);
        if !(c.x.is_finite() && c.y.is_finite()) {
            return Some(start);
        }
        if step.norm() < 1e-9 {
            break;
        }
    }
    if (c - start).norm() > 2.0 * r || c.coords.norm() < nearest {
        Some(start)
    } else {
        Some(c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Pose2;
    use rand::{RngExt as _, SeedableRng as _};

    /// Where a ray from the origin at `angle` enters the circle `(c, r)`, if it does.
    fn entry(c: Point2, r: f64, angle: f64) -> Option<Point2> {
        let u = Vector2::new(angle.cos(), angle.sin());
        let b = c.coords.dot(&u);
        let disc = b * b - (c.coords.norm_squared() - r * r);
        (disc >= 0.0).then(|| Point2::from(u * (b - disc.sqrt())))
    }

    #[test]
    fn two_hits_give_the_exact_centre_and_one_hit_is_unbiased_on_average() {
        let (c, r) = (Point2::new(8.0, 3.0), 0.15);
        let d = c.coords.norm();
        let centre_angle = c.y.atan2(c.x);
        // Two exact hits anywhere on the near arc: the centre, to rounding.
        for (a, b) in [(-0.5, 0.5), (-0.9, 0.2), (0.1, 0.95)] {
            let p = entry(c, r, centre_angle + a * r / d).unwrap();
            let q = entry(c, r, centre_angle + b * r / d).unwrap();
            let got = fit_circle_fixed_radius(&[p, q], r).unwrap();
            assert!((got - c).norm() < 1e-9, "{a} {b}: {got:?}");
        }
        // One hit at a lateral offset e uniform over the trunk. The ray meets the trunk at
        // range sqrt(d^2 - e^2) - sqrt(R^2 - e^2) and the rule adds pi R / 4, so the range
        // error is err(e) = sqrt(d^2 - e^2) - d - sqrt(R^2 - e^2) + pi R / 4: the trunk term
        // averages 0 exactly (the old rule, hit plus R, averaged +(1 - pi/4) R = +0.032 m
        // here), the curvature term -R^2 / (6 d) = -4.4e-4 m, which is 1.9 standard errors
        // of the mean below: so the mean is tested against the exact expectation, not 0.
        // The expectation, sd and excess kurtosis of err come from the formula by the
        // midpoint rule (independent of the code under test; its error is far below 1e-9).
        let exact_err = |e: f64| {
            (d * d - e * e).sqrt() - d - (r * r - e * e).sqrt() + std::f64::consts::FRAC_PI_4 * r
        };
        let q = 200_000;
        let nodes = || (0..q).map(|i| exact_err((f64::from(i) + 0.5) / f64::from(q) * 2.0 * r - r));
        let mu = nodes().sum::<f64>() / f64::from(q);
        let var = nodes().map(|x| (x - mu).powi(2)).sum::<f64>() / f64::from(q);
        let kurt =
            nodes().map(|x| (x - mu).powi(4)).sum::<f64>() / f64::from(q) / (var * var) - 3.0;
        let mut rng = crate::rng::Xoshiro256PlusPlus::seed_from_u64(3);
        let n = 20_000;
        let mut sum = 0.0;
        let mut sum2 = 0.0;
        for _ in 0..n {
            let e: f64 = rng.random_range(-1.0..1.0) * r;
            let p = entry(c, r, centre_angle + (e / d).asin()).unwrap();
            let got = fit_circle_fixed_radius(&[p], r).unwrap();
            let err = got.coords.norm() - d;
            sum += err;
            sum2 += err * err;
        }
        let nf = f64::from(n);
        let mean = sum / nf;
        let sd = (sum2 / nf - mean * mean).sqrt();
        // The mean within 4 standard errors of the expectation (two-sided 6e-5).
        assert!(
            (mean - mu).abs() < 4.0 * var.sqrt() / nf.sqrt(),
            "mean {mean}, expected {mu}, sd {sd}"
        );
        // The sd (0.2206 R = 0.033 m, the covariance's addition): the sample sd's relative
        // standard error is sqrt((2 + kurtosis) / (4 n)) (delta method); within 3.29 of them
        // (two-sided 1e-3).
        let se_rel = ((2.0 + kurt) / (4.0 * nf)).sqrt();
        assert!(
            (sd / var.sqrt() - 1.0).abs() < 3.29 * se_rel,
            "sd {sd}, expected {} (relative se {se_rel})",
            var.sqrt()
        );
    }

    /// Ray-casts circular trunks with a paper-convention scanner at the origin; returns the
    /// hits as classified tree observations.
    fn scan_circles(
        geometry: &ScanGeometry,
        trunks: &[(Point2, Real)],
        noise_sd_m: Real,
        rng: &mut rand::rngs::Xoshiro256PlusPlus,
    ) -> Vec<TreeObservation> {
        let mount = geometry.mount().position();
        let mut hits = Vec::new();
        for beam in 0..geometry.beam_count() {
            let a = geometry.beam_angle_robot_rad(beam).unwrap();
            let u = Vector2::new(a.cos(), a.sin());
            let mut best: Option<(Real, usize)> = None;
            for (k, (c, r)) in trunks.iter().enumerate() {
                let oc = c - mount;
                let b = oc.dot(&u);
                let disc = b * b - (oc.norm_squared() - r * r);
                if disc >= 0.0 {
                    let t = b - disc.sqrt();
                    if t > 0.0 && best.is_none_or(|(bt, _)| t < bt) {
                        best = Some((t, k));
                    }
                }
            }
            if let Some((t, k)) = best {
                // Uniform noise with the given standard deviation.
                let e = noise_sd_m * 3f64.sqrt() * rng.random_range(-1.0..1.0);
                hits.push(TreeObservation {
                    tree: TreeId(k as u32),
                    beam: beam as u32,
                    range_m: t + e,
                    p_world: Point2::origin(),
                    distance_m: 0.0,
                });
            }
        }
        hits
    }

    #[test]
    fn synthetic_trunks_are_found_with_small_centre_error() {
        let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(7);
        let mount = Pose2::new(0.5, 0.2, 0.0);
        let geometry =
            ScanGeometry::paper_uniform(0.0, 0.5f64.to_radians(), 361, 0.1, 80.0, mount).unwrap();
        let radius = 0.2;
        let detector = TreeDetector::new(radius, 0.05, 0.005)
            .unwrap()
            .with_min_beams(2);
        let mut worst: Real = 0.0;
        let mut found_total = 0;
        for _ in 0..50 {
            // Four trunks at 3 to 12 m, spread in bearing so none hides another.
            let trunks: Vec<(Point2, Real)> = (0..4)
                .map(|k| {
                    let range = rng.random_range(3.0..12.0);
                    let a = -1.2 + 0.8 * k as Real + rng.random_range(-0.2..0.2);
                    (
                        Point2::new(mount.x_m + range * a.cos(), mount.y_m + range * a.sin()),
                        radius,
                    )
                })
                .collect();
            let hits = scan_circles(&geometry, &trunks, 0.01, &mut rng);
            let mut found = Vec::new();
            detector.detect_into(&geometry, &hits, &mut found);
            assert_eq!(found.len(), 4);
            found_total += found.len();
            for d in &found {
                let k = d.tree_hint.unwrap().0 as usize;
                let centre_robot = d.z.to_point() + mount.position().coords;
                worst = worst.max((centre_robot - trunks[k].0).norm());
            }
        }
        assert_eq!(found_total, 200);
        // 1 cm range noise on a 20 cm trunk: the fixed-radius fit is within a few centimetres.
        assert!(worst < 0.06, "worst centre error {worst} m");
    }

    #[test]
    fn range_jumps_and_gaps_split_groups() {
        let geometry = ScanGeometry::paper_uniform(
            0.0,
            0.5f64.to_radians(),
            361,
            0.1,
            80.0,
            Pose2::identity(),
        )
        .unwrap();
        let hit = |beam: u32, range_m: Real| TreeObservation {
            tree: TreeId(0),
            beam,
            range_m,
            p_world: Point2::origin(),
            distance_m: 0.0,
        };
        let detector = TreeDetector::new(0.2, 0.1, 0.01)
            .unwrap()
            .with_max_beam_gap(1);
        let mut out = Vec::new();
        // 10..12 one trunk; 13 jumps 3 m back; 20 after a gap.
        detector.detect_into(
            &geometry,
            &[
                hit(10, 5.0),
                hit(11, 5.0),
                hit(12, 5.1),
                hit(13, 8.1),
                hit(20, 5.0),
            ],
            &mut out,
        );
        assert_eq!(out.len(), 3);
        assert_eq!(
            out.iter().map(|d| d.beams).collect::<Vec<_>>(),
            vec![3, 1, 1]
        );
        assert!(TreeDetector::new(0.0, 0.1, 0.1).is_err());
    }
}
