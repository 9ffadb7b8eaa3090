//! Trunk detection on a raw scan, with no prior map: consecutive beams grouped into segments,
//! and the segments that have the shape of a trunk of the configured radius measured by the
//! [`TreeDetector`]'s fixed-radius circle fit.

use super::detect::{MAX_FIT_POINTS, TreeDetection, TreeDetector};
use crate::error::{Error, Result};
use crate::math::{Point2, Real, wrap_angle};
use crate::scan::{ScanGeometry, gate};

/// The standard normal quantile at 0.99: the level of the residual test of [`ScanSegmenter`].
const Z_99: Real = 2.326_347_874_040_841;

/// The chi-square quantile of `k` degrees of freedom at the standard normal quantile `z`, by
/// the Wilson-Hilferty approximation `k (1 - 2/(9k) + z sqrt(2/(9k)))^3` (Wilson and Hilferty
/// 1931; within 1 % of the exact quantile at 0.99 for every `k >= 1`: 6.58 against 6.63 for
/// `k = 1`, 23.2 against 23.2 for `k = 10`).
fn chi2_quantile(k: Real, z: Real) -> Real {
    let a = 2.0 / (9.0 * k);
    k * (1.0 - a + z * a.sqrt()).powi(3)
}

/// The beams of one accepted trunk segment: `first..=last` (beam indices of the scan).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BeamSpan {
    /// The first beam of the segment.
    pub first: u32,
    /// The last beam of the segment (inclusive).
    pub last: u32,
}

impl BeamSpan {
    /// Whether `beam` is in the span.
    pub fn contains(&self, beam: u32) -> bool {
        self.first <= beam && beam <= self.last
    }
}

/// What [`ScanSegmenter`] did with the segments of one scan (or of many, added up with
/// [`SegmentCounts::add`]). Every segment is counted once, under the first test it failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SegmentCounts {
    /// Segments found (runs of consecutive valid beams without a range jump).
    pub segments: u64,
    /// Touching the first or last beam of the scan (possibly cut by the field of view).
    pub fov_edge: u64,
    /// Next to a nearer return at either end: partly hidden, its true extent unknown.
    pub occluded: u64,
    /// Fewer than the minimum number of beams.
    pub too_few_beams: u64,
    /// Wider (in angle) than a trunk of the largest accepted radius at that range: walls,
    /// hedges, vehicles.
    pub too_wide: u64,
    /// Narrower than a trunk of the smallest accepted radius: poles, legs, twigs.
    pub too_narrow: u64,
    /// The fixed-radius circle fit leaves residuals beyond the range noise: flat or irregular.
    pub bad_fit: u64,
    /// Accepted as trunks (one [`TreeDetection`] each).
    pub trunks: u64,
    /// Of the shape of a trunk but far from every place of the grid fitted to the mapped
    /// trees ([`crate::slam::GridFit`]): out-of-structure objects (weeds of trunk size),
    /// removed from the detections (not counted in `trunks`).
    pub off_grid: u64,
}

impl SegmentCounts {
    /// Adds another tally to this one.
    pub fn add(&mut self, o: &SegmentCounts) {
        self.segments += o.segments;
        self.fov_edge += o.fov_edge;
        self.occluded += o.occluded;
        self.too_few_beams += o.too_few_beams;
        self.too_wide += o.too_wide;
        self.too_narrow += o.too_narrow;
        self.bad_fit += o.bad_fit;
        self.trunks += o.trunks;
        self.off_grid += o.off_grid;
    }
}

/// The trunks of one raw scan: a reusable output buffer for [`ScanSegmenter::detect_into`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RawDetections {
    detections: Vec<TreeDetection>,
    spans: Vec<BeamSpan>,
    counts: SegmentCounts,
    valid: Vec<(u32, Real)>,
}

impl RawDetections {
    /// The trunks found, in beam order.
    pub fn detections(&self) -> &[TreeDetection] {
        &self.detections
    }

    /// The beams of each of [`RawDetections::detections`], in the same order (ascending,
    /// disjoint).
    pub fn spans(&self) -> &[BeamSpan] {
        &self.spans
    }

    /// The segment tally of the last scan.
    pub fn counts(&self) -> &SegmentCounts {
        &self.counts
    }

    /// Keeps only the detections (and their spans) for which `keep` is true, counting the
    /// others as [`SegmentCounts::off_grid`] instead of trunks.
    pub(crate) fn retain_on_grid(&mut self, mut keep: impl FnMut(&TreeDetection) -> bool) {
        let mut k = 0;
        for i in 0..self.detections.len() {
            if keep(&self.detections[i]) {
                self.detections[k] = self.detections[i];
                self.spans[k] = self.spans[i];
                k += 1;
            } else {
                self.counts.trunks -= 1;
                self.counts.off_grid += 1;
            }
        }
        self.detections.truncate(k);
        self.spans.truncate(k);
    }

    /// Empties the buffer, keeping its capacity.
    pub fn clear(&mut self) {
        self.detections.clear();
        self.spans.clear();
        self.counts = SegmentCounts::default();
        self.valid.clear();
    }
}

/// Trunk detection on a raw scan's valid returns, for SLAM without a prior map (the SLAM
/// block of the paper's Fig. 4 when the tree positions are not known in advance).
///
/// Without a grove nothing says which returns are bark, so the scan itself is split and each
/// piece is tested for the shape of a trunk of radius `R` (the [`TreeDetector`]'s).
///
/// **Segments.** Valid returns ([`ScanGeometry`]'s gate) in beam order; a return joins the
/// current segment when its beam is the next one (no invalid beam between) and its range
/// differs from the previous return's by at most `R + 3 sqrt(2) sigma_r` (the visible half of
/// a trunk spans at most `R` in depth; `sigma_r` is the detector's range standard deviation,
/// for two returns, at 3 sd).
///
/// **Tests**, in this order; a segment is counted under the first it fails
/// ([`SegmentCounts`]):
///
/// 1. *Field of view*: a segment touching the scan's first or last beam may be cut.
/// 2. *Occlusion*: the beam just before the first or just after the last has a valid range
///    nearer by more than the jump threshold: something in front hides part of the segment,
///    whose true extent is unknown (a wall seen between two trunks). A farther neighbour or no
///    return is the normal silhouette of a trunk against the background.
/// 3. *Beams*: at least `min_beams` (default 3, so that the residual test has a degree of
///    freedom). A trunk of radius `R` at centre distance `d` spans `2 asin(R / d) / dtheta`
///    beams of spacing `dtheta`: with 3 beams at 1 degree, `R = 0.15 m` is detected to 8.6 m.
/// 4. *Width*: with `d` the fitted centre's distance, the segment's angular extent `alpha`
///    (first to last beam) must satisfy `alpha <= 2 asin(R_max / d)` (no beam outside the
///    silhouette hits the trunk) and `alpha + s_before + s_after >= 2 asin(R_min / d)` (the
///    silhouette ends before the next beams, at spacings `s`), with `R_min = (1 - t) R` and
///    `R_max = (1 + t) R` for the radius tolerance `t` (default 0.3: real trunks vary). In
///    chord terms: the chord `d alpha` lies within the trunk's diameter at that range.
/// 5. *Fit*: the fixed-radius fit's residuals `e_i = |p_i - c| - R` satisfy
///    `sum e_i^2 / sigma_r^2 <= chi2_{n-2}(0.99)` (two fitted coordinates; the quantile by
///    the Wilson-Hilferty approximation): a flat piece of wall or an irregular bush fails.
///
/// **Centre.** [`TreeDetector`]'s estimate (the centroid pushed back by `R`, refined by the
/// fixed-radius Gauss-Newton fit), with its covariance; `tree_hint` is `None`.
///
/// `O(beams)` per scan plus `O(beams of the segment)` per fit iteration; no allocation once
/// the output buffer has held a scan.
///
/// ```
/// use grovemap::{Pose2, ScanGeometry};
/// use grovemap::slam::{RawDetections, ScanSegmenter, TreeDetector};
/// // 0.5 degree beams (ROS convention) and a trunk of radius 0.2 m centred 5 m ahead.
/// let geometry = ScanGeometry::ros_uniform(-0.5, 0.5f64.to_radians(), 115, 0.1, 30.0, Pose2::identity())?;
/// let ranges: Vec<f64> = (0..115)
///     .map(|i| {
///         let a = -0.5 + i as f64 * 0.5f64.to_radians();
///         let (b, c) = (5.0 * a.cos(), 25.0 - 0.04);
///         let disc = b * b - c;
///         if disc >= 0.0 { b - disc.sqrt() } else { f64::NAN }
///     })
///     .collect();
/// let detector = TreeDetector::new(0.2, 0.02, 0.01)?;
/// let mut out = RawDetections::default();
/// ScanSegmenter::default().detect_into(&detector, &geometry, &ranges, &mut out)?;
/// assert_eq!(out.detections().len(), 1);
/// assert!((out.detections()[0].z.range_m - 5.0).abs() < 0.01);
/// # Ok::<(), grovemap::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanSegmenter {
    min_beams: u32,
    radius_tolerance: Real,
}

impl Default for ScanSegmenter {
    /// At least 3 beams, trunk radii within 30 % of the detector's.
    fn default() -> Self {
        Self {
            min_beams: 3,
            radius_tolerance: 0.3,
        }
    }
}

impl ScanSegmenter {
    /// The same tests with at least `n` beams per trunk (at least 2: one beam has no width).
    pub fn with_min_beams(mut self, n: u32) -> Self {
        self.min_beams = n.max(2);
        self
    }

    /// The same tests accepting trunk radii within `(1 - t) R ..= (1 + t) R`.
    ///
    /// Errors: [`Error::InvalidParameter`] unless `0 <= t < 1`.
    pub fn with_radius_tolerance(mut self, t: Real) -> Result<Self> {
        if !(0.0..1.0).contains(&t) {
            return Err(Error::InvalidParameter {
                name: "radius_tolerance",
                value: t,
                expected: "a number in [0, 1)",
            });
        }
        self.radius_tolerance = t;
        Ok(self)
    }

    /// The minimum number of beams of a trunk.
    pub fn min_beams(&self) -> u32 {
        self.min_beams
    }

    /// The relative radius tolerance.
    pub fn radius_tolerance(&self) -> Real {
        self.radius_tolerance
    }

    /// Finds the trunks of radius `detector.trunk_radius_m()` in a raw scan (`ranges_m`, one per
    /// beam of `geometry`) and replaces `out`'s contents (see [`ScanSegmenter`]).
    ///
    /// Errors: [`Error::Empty`] or [`Error::LengthMismatch`] for ranges that do not match the
    /// geometry (nothing is written).
    pub fn detect_into<R: crate::scan::Reading>(
        &self,
        detector: &TreeDetector,
        geometry: &ScanGeometry,
        ranges_m: &[R],
        out: &mut RawDetections,
    ) -> Result<()> {
        let n_beams = geometry.beam_count();
        if ranges_m.is_empty() {
            return Err(Error::Empty {
                what: "scan ranges",
            });
        }
        if ranges_m.len() != n_beams {
            return Err(Error::LengthMismatch {
                what: "scan ranges",
                expected: n_beams,
                got: ranges_m.len(),
            });
        }
        out.clear();
        let (lo, hi) = (
            R::bound(geometry.range_min_m()),
            R::bound(geometry.range_max_m()),
        );
        let valid_at = |i: usize| gate(ranges_m[i].into(), lo, hi).ok();
        out.valid.extend(
            ranges_m
                .iter()
                .enumerate()
                .filter_map(|(i, &r)| gate(r.into(), lo, hi).ok().map(|d| (i as u32, d))),
        );
        let r_trunk = detector.trunk_radius_m();
        let jump_m = r_trunk + 3.0 * std::f64::consts::SQRT_2 * detector.range_sd_m();
        let RawDetections {
            detections,
            spans,
            counts,
            valid,
        } = out;
        let mut start = 0;
        while start < valid.len() {
            let mut end = start + 1;
            while end < valid.len() {
                let (a, b) = (valid[end - 1], valid[end]);
                if b.0 != a.0 + 1 || (b.1 - a.1).abs() > jump_m {
                    break;
                }
                end += 1;
            }
            let seg = &valid[start..end];
            start = end;
            counts.segments += 1;
            let (first, last) = (seg[0], seg[seg.len() - 1]);
            if first.0 == 0 || last.0 as usize + 1 >= n_beams {
                counts.fov_edge += 1;
                continue;
            }
            let nearer = |beam: usize, r: Real| valid_at(beam).is_some_and(|d| d < r - jump_m);
            if nearer(first.0 as usize - 1, first.1) || nearer(last.0 as usize + 1, last.1) {
                counts.occluded += 1;
                continue;
            }
            if (seg.len() as u32) < self.min_beams {
                counts.too_few_beams += 1;
                continue;
            }
            match self.test_shape(detector, geometry, seg) {
                Ok(d) => {
                    counts.trunks += 1;
                    detections.push(d);
                    spans.push(BeamSpan {
                        first: first.0,
                        last: last.0,
                    });
                }
                Err(Reject::TooWide) => counts.too_wide += 1,
                Err(Reject::TooNarrow) => counts.too_narrow += 1,
                Err(Reject::BadFit) => counts.bad_fit += 1,
            }
        }
        Ok(())
    }

    /// Tests 4 and 5 for one segment of at least 2 beams, not at the scan's edge; the
    /// detection if it passes.
    fn test_shape(
        &self,
        detector: &TreeDetector,
        geometry: &ScanGeometry,
        seg: &[(u32, Real)],
    ) -> std::result::Result<TreeDetection, Reject> {
        let mount = geometry.mount().position();
        let mut pts = [Point2::origin(); MAX_FIT_POINTS];
        if seg.len() > pts.len() {
            // No trunk spans 64 beams at a range the tests can accept it at.
            return Err(Reject::TooWide);
        }
        for (slot, &(beam, r)) in pts.iter_mut().zip(seg) {
            let p = geometry
                .beam_point_robot(beam as usize, r)
                .ok_or(Reject::BadFit)?;
            *slot = Point2::new(p.x - mount.x, p.y - mount.y);
        }
        let pts = &pts[..seg.len()];
        let (detection, centre) = detector
            .measure_points(pts, seg.len() as u32, None)
            .ok_or(Reject::BadFit)?;
        let r = detector.trunk_radius_m();
        let d = centre.coords.norm();
        let angle = |beam: u32| geometry.beam_angle_robot_rad(beam as usize);
        let (first, last) = (seg[0].0, seg[seg.len() - 1].0);
        let (Some(a0), Some(a1), Some(before), Some(after)) =
            (angle(first), angle(last), angle(first - 1), angle(last + 1))
        else {
            return Err(Reject::BadFit);
        };
        let alpha = wrap_angle(a1 - a0).abs();
        let s_before = wrap_angle(a0 - before).abs();
        let s_after = wrap_angle(after - a1).abs();
        let silhouette = |radius: Real| 2.0 * (radius / d).min(1.0).asin();
        if alpha > silhouette((1.0 + self.radius_tolerance) * r) {
            return Err(Reject::TooWide);
        }
        if alpha + s_before + s_after < silhouette((1.0 - self.radius_tolerance) * r) {
            return Err(Reject::TooNarrow);
        }
        if pts.len() >= 3 {
            let sd = detector.range_sd_m();
            let ss: Real = pts
                .iter()
                .map(|p| {
                    let e = (p - centre).norm() - r;
                    e * e
                })
                .sum();
            if ss / (sd * sd) > chi2_quantile((pts.len() - 2) as Real, Z_99) {
                return Err(Reject::BadFit);
            }
        }
        Ok(detection)
    }
}

/// Why a segment is not a trunk (tests 4 and 5).
enum Reject {
    TooWide,
    TooNarrow,
    BadFit,
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::math::{Pose2, Vector2};
    use rand::{RngExt as _, SeedableRng as _};
    use rand_distr::{Distribution as _, Normal};

    /// Ray-casts circles and line segments (walls) from a scanner at the robot origin with
    /// Gaussian range noise; no hit is NaN.
    pub(crate) fn cast(
        geometry: &ScanGeometry,
        circles: &[(Point2, Real)],
        walls: &[(Point2, Point2)],
        noise_sd_m: Real,
        rng: &mut rand::rngs::Xoshiro256PlusPlus,
    ) -> Vec<Real> {
        let mount = geometry.mount().position();
        let noise = Normal::new(0.0, noise_sd_m).unwrap();
        (0..geometry.beam_count())
            .map(|beam| {
                let a = geometry.beam_angle_robot_rad(beam).unwrap();
                let u = Vector2::new(a.cos(), a.sin());
                let mut best = Real::INFINITY;
                for (c, r) in circles {
                    let oc = c - mount;
                    let b = oc.dot(&u);
                    let disc = b * b - (oc.norm_squared() - r * r);
                    if disc >= 0.0 && b - disc.sqrt() > 0.0 {
                        best = best.min(b - disc.sqrt());
                    }
                }
                for (p, q) in walls {
                    // mount + t u = p + s (q - p)
                    let e = q - p;
                    let w = p - mount;
                    let den = u.x * (-e.y) - u.y * (-e.x);
                    if den.abs() > 1e-12 {
                        let t = (w.x * (-e.y) - w.y * (-e.x)) / den;
                        let s = (u.x * w.y - u.y * w.x) / den;
                        if t > 0.0 && (0.0..=1.0).contains(&s) {
                            best = best.min(t);
                        }
                    }
                }
                if best.is_finite() {
                    best + noise.sample(rng)
                } else {
                    Real::NAN
                }
            })
            .collect()
    }

    fn geometry() -> ScanGeometry {
        // A 270-degree 1081-beam scanner (0.25 degree), mounted ahead of the robot centre.
        ScanGeometry::ros_uniform(
            -135f64.to_radians(),
            0.25f64.to_radians(),
            1081,
            0.05,
            30.0,
            Pose2::new(0.2, 0.0, 0.0),
        )
        .unwrap()
    }

    #[test]
    fn a_trunk_at_known_range_is_found_within_the_noise_tolerance() {
        let g = geometry();
        let mount = g.mount().position();
        let (radius, sd) = (0.1, 0.01);
        let detector = TreeDetector::new(radius, 0.03, 0.01).unwrap();
        let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(11);
        let mut out = RawDetections::default();
        let mut worst: Real = 0.0;
        for _ in 0..100 {
            let range = rng.random_range(2.0..8.0);
            let bearing: Real = rng.random_range(-1.5..1.5);
            let c = mount + range * Vector2::new(bearing.cos(), bearing.sin());
            let ranges = cast(&g, &[(c, radius)], &[], sd, &mut rng);
            ScanSegmenter::default()
                .detect_into(&detector, &g, &ranges, &mut out)
                .unwrap();
            assert_eq!(out.detections().len(), 1, "{:?}", out.counts());
            let z = out.detections()[0].z.to_point();
            worst = worst.max((z + mount.coords - c).norm());
        }
        // At 8 m the trunk spans >= 5 beams of 0.25 degree; the fixed-radius fit's centre error
        // is about the mean range error, sd / sqrt(n) <= s = 0.0045 m, plus a lateral error of
        // the same order. The norm of a 2-D error of s per axis exceeds r with probability
        // exp(-r^2 / (2 s^2)) (Rayleigh); for the worst of 100 draws to exceed r with
        // probability 1e-3 at most, r = s sqrt(2 ln(100 / 1e-3)) = 0.0216 m.
        assert!(worst < 0.0216, "worst centre error {worst} m");
    }

    #[test]
    fn a_wall_is_not_a_trunk() {
        let g = geometry();
        let detector = TreeDetector::new(0.1, 0.03, 0.01).unwrap();
        let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(12);
        let mut out = RawDetections::default();
        // A wall 4 m ahead, 6 m long, seen head-on and at grazing angles; a short wall piece
        // (0.3 m, a trunk's width) seen flat on.
        let walls = [
            (Point2::new(4.0, -3.0), Point2::new(4.0, 3.0)),
            (Point2::new(1.0, 2.0), Point2::new(9.0, 3.0)),
            (Point2::new(3.0, -1.5), Point2::new(3.0, -1.2)),
        ];
        for w in walls {
            let ranges = cast(&g, &[], &[w], 0.01, &mut rng);
            ScanSegmenter::default()
                .detect_into(&detector, &g, &ranges, &mut out)
                .unwrap();
            assert!(out.detections().is_empty(), "{w:?}: {:?}", out.counts());
            assert!(out.counts().segments >= 1);
        }
    }

    #[test]
    fn two_trunks_side_by_side_are_separated() {
        let g = geometry();
        let detector = TreeDetector::new(0.1, 0.03, 0.01).unwrap();
        let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(13);
        let mut out = RawDetections::default();
        // Two trunks 5 m ahead with 0.1 m of air between their bark (1.1 degrees: four beams
        // see through); one behind and beside the first, partly hidden (so rejected as
        // occluded), but the near one still found.
        let a = Point2::new(5.0, -0.15);
        let b = Point2::new(5.0, 0.15);
        let ranges = cast(&g, &[(a, 0.1), (b, 0.1)], &[], 0.01, &mut rng);
        ScanSegmenter::default()
            .detect_into(&detector, &g, &ranges, &mut out)
            .unwrap();
        assert_eq!(out.detections().len(), 2, "{:?}", out.counts());
        let mount = g.mount().position().coords;
        let found: Vec<Point2> = out
            .detections()
            .iter()
            .map(|d| d.z.to_point() + mount)
            .collect();
        assert!((found[0] - a).norm() < 0.03 && (found[1] - b).norm() < 0.03);
        assert!(out.spans()[0].last < out.spans()[1].first);

        let hidden = Point2::new(6.0, -0.25);
        let ranges = cast(&g, &[(a, 0.1), (hidden, 0.1)], &[], 0.01, &mut rng);
        ScanSegmenter::default()
            .detect_into(&detector, &g, &ranges, &mut out)
            .unwrap();
        assert_eq!(out.detections().len(), 1, "{:?}", out.counts());
        assert_eq!(out.counts().occluded, 1);
        assert!((out.detections()[0].z.to_point() + mount - a).norm() < 0.03);
    }

    #[test]
    fn poles_and_wide_drums_are_rejected_by_width() {
        let g = geometry();
        let detector = TreeDetector::new(0.1, 0.03, 0.01).unwrap();
        let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(14);
        let mut out = RawDetections::default();
        let pole = (Point2::new(3.0, 1.0), 0.03);
        let drum = (Point2::new(3.0, -1.0), 0.3);
        let ranges = cast(&g, &[pole, drum], &[], 0.01, &mut rng);
        ScanSegmenter::default()
            .detect_into(&detector, &g, &ranges, &mut out)
            .unwrap();
        assert!(out.detections().is_empty(), "{:?}", out.counts());
        assert_eq!(out.counts().too_narrow, 1, "{:?}", out.counts());
        assert!(out.counts().too_wide + out.counts().bad_fit >= 1);
        assert!(
            ScanSegmenter::default()
                .detect_into(&detector, &g, &[1.0f64; 3], &mut out)
                .is_err()
        );
    }

    #[test]
    fn wilson_hilferty_is_close_to_the_exact_quantiles() {
        // scipy.stats.chi2.ppf(0.99, k), generated by tools/reference/special_vectors.py.
        let table = include_str!("../../tests/data/special/chi2_ppf.txt");
        let mut n = 0;
        for line in table.lines().filter(|l| !l.starts_with('#')) {
            let f: Vec<f64> = line
                .split_whitespace()
                .map(|x| x.parse().unwrap())
                .collect();
            let (k, p, exact) = (f[0], f[1], f[2]);
            assert_eq!(p, 0.99);
            let q = chi2_quantile(k, Z_99);
            // Wilson-Hilferty's error is largest at k = 1 (-0.74 %), 0.2 % by k = 5.
            assert!(
                (q - exact).abs() / exact < 0.01,
                "k = {k}: {q} against {exact}"
            );
            n += 1;
        }
        assert_eq!(n, 60);
    }
}
