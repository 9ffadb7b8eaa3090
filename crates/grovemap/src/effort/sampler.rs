//! Looks along the free part of laser beams: systematic sampling with a random start.

use rand::{RngExt as _, SeedableRng as _};

use crate::error::{Error, Result, finite, positive};
use crate::math::{Point2, Pose2, Real};
use crate::rng::Xoshiro256PlusPlus;
use crate::scan::ScanGeometry;
use crate::store::{Observation, Tag};

/// How looks are drawn along beams, and how much effort each stands for.
///
/// A beam's free part of length `L` gets looks at `start + (u + k) s`, `k = 0, 1, ...` while
/// inside it, with `s = 1 / looks_per_m` and one `u ~ U[0, 1)` per beam: the expected number is
/// exactly `L / s`, and every point of the beam is equally likely to carry a look (the
/// intensity is `1 / s` everywhere), so each look stands for `s` metres of beam and
/// `s x scan_period_s` metre-seconds of effort ([`crate::effort`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LookConfig {
    looks_per_m: f64,
    scan_period_s: f64,
    nan_is_no_return: bool,
}

impl LookConfig {
    /// `looks_per_m` expected looks per metre of free beam, each scan standing for
    /// `scan_period_s` seconds; NaN ranges are not looks (see
    /// [`LookConfig::with_nan_as_no_return`]).
    ///
    /// Errors: [`Error::InvalidParameter`] for a value that is not positive and finite, or more
    /// than 1000 looks per metre (1 mm apart: far below any laser's resolution).
    pub fn new(looks_per_m: f64, scan_period_s: f64) -> Result<Self> {
        positive("looks_per_m", looks_per_m)?;
        if looks_per_m > 1000.0 {
            return Err(Error::InvalidParameter {
                name: "looks_per_m",
                value: looks_per_m,
                expected: "at most 1000 looks per metre",
            });
        }
        positive("scan_period_s", scan_period_s)?;
        Ok(Self {
            looks_per_m,
            scan_period_s,
            nan_is_no_return: false,
        })
    }

    /// The same configuration, with NaN ranges taken as "no return" (free to the maximum
    /// range) when `yes`. By default they are not looks: ROS REP 117 makes NaN an erroneous
    /// reading, and a look claims that the space was seen free.
    pub fn with_nan_as_no_return(mut self, yes: bool) -> Self {
        self.nan_is_no_return = yes;
        self
    }

    /// Expected looks per metre of free beam.
    pub fn looks_per_m(&self) -> f64 {
        self.looks_per_m
    }

    /// The spacing `s = 1 / looks_per_m` of the looks along a beam, metres: the beam length
    /// one look stands for.
    pub fn spacing_m(&self) -> f64 {
        1.0 / self.looks_per_m
    }

    /// Seconds one scan stands for.
    pub fn scan_period_s(&self) -> f64 {
        self.scan_period_s
    }

    /// Whether NaN ranges count as free to the maximum range.
    pub fn nan_is_no_return(&self) -> bool {
        self.nan_is_no_return
    }

    /// The effort one offered look stands for, metre-seconds: `spacing_m * scan_period_s`.
    pub fn effort_per_look_m_s(&self) -> f64 {
        self.spacing_m() * self.scan_period_s
    }
}

/// The most looks one scan may make (about 64 MiB of observations before the store thins
/// them): a 1081-beam scanner at 1 look per metre reaches it only past 1900 m of range.
/// [`LookSampler::sample_scan_into`] refuses a scan that would make more.
pub const MAX_LOOKS_PER_SCAN: usize = 1 << 21;

/// Draws looks along beams with its own seeded generator (xoshiro256++; its state can be saved
/// and restored, so that a saved map continues exactly).
///
/// ```
/// use grovemap::effort::{LookConfig, LookSampler};
/// use grovemap::{Point2, Pose2, ScanGeometry};
/// let mut sampler = LookSampler::new(LookConfig::new(2.0, 0.1)?, 7);
/// let mut out = Vec::new();
/// // A 10 m free segment gets exactly 20 looks (spacing 0.5 m, random start).
/// sampler.sample_segment_into(Point2::new(0.0, 0.0), (1.0, 0.0), 0.0, 10.0, 0.0, &mut out);
/// assert_eq!(out.len(), 20);
/// assert!(out.iter().all(|o| o.position.x >= 0.0 && o.position.x < 10.0));
/// # Ok::<(), grovemap::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct LookSampler {
    config: LookConfig,
    rng: Xoshiro256PlusPlus,
}

impl LookSampler {
    /// A sampler with `config`, its generator seeded with `seed` (SplitMix64 expansion).
    pub fn new(config: LookConfig, seed: u64) -> Self {
        Self {
            config,
            rng: Xoshiro256PlusPlus::seed_from_u64(seed),
        }
    }

    /// A sampler continuing from a saved generator state ([`LookSampler::rng_state`]).
    ///
    /// Errors: the all-zero state, which xoshiro cannot leave.
    pub fn from_state(config: LookConfig, state: [u64; 4]) -> Result<Self> {
        Ok(Self {
            config,
            rng: Xoshiro256PlusPlus::from_state(state)?,
        })
    }

    /// The configuration.
    pub fn config(&self) -> LookConfig {
        self.config
    }

    /// The generator's state, for saving.
    pub fn rng_state(&self) -> [u64; 4] {
        self.rng.state()
    }

    /// Appends the looks of the free segment `[start_m, end_m)` of a beam from `origin` along
    /// the unit vector `dir` (world frame) to `out`, stamped `time_s` with tag 0. Returns how
    /// many were appended: `floor((L - u s) / s) + 1` for `u s < L`, else 0, expectation
    /// `L / s`. A segment with `end_m <= start_m` or non-finite ends gets none.
    pub fn sample_segment_into(
        &mut self,
        origin: Point2,
        dir: (Real, Real),
        start_m: Real,
        end_m: Real,
        time_s: f64,
        out: &mut Vec<Observation>,
    ) -> usize {
        if !(start_m.is_finite() && end_m.is_finite() && end_m > start_m) {
            return 0;
        }
        let s = self.config.spacing_m();
        let u: f64 = self.rng.random();
        let mut d = start_m + u * s;
        let mut k = 0;
        while d < end_m {
            out.push(Observation {
                position: Point2::new(origin.x + d * dir.0, origin.y + d * dir.1),
                time_s,
                tag: Tag(0),
            });
            k += 1;
            d = start_m + (u + k as f64) * s;
        }
        k
    }

    /// Appends the looks of one scan to `out`: for every beam, its free part (from the minimum
    /// range to the hit, or to the maximum range for a beam without return: at or above the
    /// maximum range or `+inf`, and NaN if [`LookConfig::nan_is_no_return`]); zero, negative
    /// and below-minimum ranges have none. Returns how many were appended.
    /// `O(beams + looks)`.
    ///
    /// Errors (nothing is appended): as [`ScanGeometry::project_into`] (no ranges, a count
    /// that is not the geometry's, a non-finite pose), a non-finite `time_s`, or
    /// [`Error::TooManyLooks`] when the scan's free length would make more than
    /// [`MAX_LOOKS_PER_SCAN`] looks (checked first, from the lengths alone).
    pub fn sample_scan_into<R: crate::scan::Reading>(
        &mut self,
        geometry: &ScanGeometry,
        ranges_m: &[R],
        pose: Pose2,
        time_s: f64,
        out: &mut Vec<Observation>,
    ) -> Result<usize> {
        finite("scan time", time_s)?;
        let frame = geometry.frame(ranges_m.len(), pose)?;
        // A segment of length L gets at most floor(L / s) + 1 looks.
        let (mut free_m, mut segments) = (0.0, 0usize);
        geometry.for_each_free_part(
            ranges_m,
            &frame,
            self.config.nan_is_no_return,
            |_, _, a, b| {
                if a.is_finite() && b.is_finite() && b > a {
                    free_m += b - a;
                    segments += 1;
                }
            },
        );
        let most = free_m * self.config.looks_per_m + segments as f64;
        if most.is_nan() || most > MAX_LOOKS_PER_SCAN as f64 {
            return Err(Error::TooManyLooks {
                free_m,
                looks_per_m: self.config.looks_per_m,
                limit: MAX_LOOKS_PER_SCAN,
            });
        }
        let mut n = 0;
        geometry.for_each_free_part(
            ranges_m,
            &frame,
            self.config.nan_is_no_return,
            |o, dir, a, b| {
                n += self.sample_segment_into(o, dir, a, b, time_s, out);
            },
        );
        Ok(n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_have_the_right_expectation_and_spread() {
        // 10 000 segments of 3.3 m at 1.5 looks/m: each gets 4 or 5 looks (4.95 expected).
        let mut s = LookSampler::new(LookConfig::new(1.5, 0.1).unwrap(), 3);
        let mut out = Vec::new();
        let mut total = 0usize;
        for _ in 0..10_000 {
            let k = s.sample_segment_into(Point2::origin(), (0.0, 1.0), 1.0, 4.3, 0.0, &mut out);
            assert!(k == 4 || k == 5, "{k}");
            total += k;
        }
        // k = 4 + Bernoulli(0.95): sd of the total sqrt(10^4 * 0.95 * 0.05) = 21.8; 4 sd.
        assert!((total as f64 - 49_500.0).abs() < 4.0 * 21.8, "{total}");
        assert!(
            out.iter()
                .all(|o| o.position.y >= 1.0 && o.position.y < 4.3)
        );
    }

    #[test]
    fn looks_are_systematic_with_a_uniform_random_start() {
        // The design that makes every point of a beam equally likely to carry a look: the
        // first look's offset is U[0, s) (one draw per segment, independent across
        // segments), and the others follow at exactly s. Kolmogorov-Smirnov on 4000 first
        // offsets against U[0, s): the two-sided 1e-3 critical value is 1.949 / sqrt(n).
        let (per_m, start, end) = (2.5, 1.0, 7.3);
        let sp = 1.0 / per_m;
        let mut s = LookSampler::new(LookConfig::new(per_m, 0.1).unwrap(), 11);
        let n = 4000;
        let mut firsts = Vec::with_capacity(n);
        let mut out = Vec::new();
        for _ in 0..n {
            out.clear();
            s.sample_segment_into(Point2::origin(), (1.0, 0.0), start, end, 0.0, &mut out);
            let d: Vec<f64> = out.iter().map(|o| o.position.x).collect();
            firsts.push((d[0] - start) / sp);
            for (k, w) in d.windows(2).enumerate() {
                assert!((w[1] - w[0] - sp).abs() < 1e-12, "gap {k}: {}", w[1] - w[0]);
            }
            assert!(*d.last().unwrap() < end && d.last().unwrap() + sp >= end);
        }
        firsts.sort_by(f64::total_cmp);
        let ks = firsts
            .iter()
            .enumerate()
            .map(|(i, &u)| {
                let (lo, hi) = (i as f64 / n as f64, (i + 1) as f64 / n as f64);
                (u - lo).abs().max((hi - u).abs())
            })
            .fold(0.0, f64::max);
        assert!(ks < 1.949 / (n as f64).sqrt(), "KS {ks}");
    }

    #[test]
    fn a_scan_that_would_make_too_many_looks_is_refused_before_any_is_drawn() {
        // 360 beams without return out to 1e6 m: 3.6e8 looks at 1 per metre.
        let g = ScanGeometry::ros_uniform(-3.1, 0.0172, 360, 0.1, 1e6, Pose2::identity()).unwrap();
        let ranges = vec![f64::INFINITY; 360];
        let mut s = LookSampler::new(LookConfig::new(1.0, 0.1).unwrap(), 3);
        let mut out = Vec::new();
        let e = s
            .sample_scan_into(&g, &ranges, Pose2::identity(), 0.0, &mut out)
            .unwrap_err();
        assert!(matches!(e, Error::TooManyLooks { .. }), "{e:?}");
        assert!(out.is_empty() && out.capacity() == 0);
        // The same beams out to 30 m are fine: each free part is 29.9 m (0.1 to 30 m), so it
        // gets 29 + Bernoulli(0.9) looks; the total has mean 360 x 29.9 = 10,764 and sd
        // sqrt(360 x 0.9 x 0.1) = 5.7: within 4 sd (two-sided 6e-5). A free part a metre
        // short or long on every beam (360 looks) fails it.
        let g = ScanGeometry::ros_uniform(-3.1, 0.0172, 360, 0.1, 30.0, Pose2::identity()).unwrap();
        let n = s
            .sample_scan_into(&g, &ranges, Pose2::identity(), 0.0, &mut out)
            .unwrap();
        let sd = (360.0f64 * 0.9 * 0.1).sqrt();
        assert!((n as f64 - 360.0 * 29.9).abs() < 4.0 * sd, "{n}");
    }

    #[test]
    fn scan_free_parts_follow_the_gate() {
        let g = ScanGeometry::ros_uniform(0.0, 0.5, 6, 0.5, 10.0, Pose2::identity()).unwrap();
        let mut s = LookSampler::new(LookConfig::new(10.0, 0.1).unwrap(), 1);
        let mut out = Vec::new();
        // hit at 2.5 m (20 looks), no return (95), +inf (95), NaN (0), zero (0), -inf (0).
        let ranges = [2.5, 10.0, f64::INFINITY, f64::NAN, 0.0, f64::NEG_INFINITY];
        let n = s
            .sample_scan_into(&g, &ranges, Pose2::identity(), 0.0, &mut out)
            .unwrap();
        assert_eq!(n, 20 + 95 + 95);
        let mut s = LookSampler::new(
            LookConfig::new(10.0, 0.1)
                .unwrap()
                .with_nan_as_no_return(true),
            1,
        );
        out.clear();
        let n = s
            .sample_scan_into(&g, &ranges, Pose2::identity(), 0.0, &mut out)
            .unwrap();
        assert_eq!(n, 20 + 3 * 95);
    }
}
