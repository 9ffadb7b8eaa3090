//! The area-shift scenario (issue 9, section 3): a worker's usual area changes halfway through
//! the run, and each forgetting policy's map moves to the new area at its own pace.
//!
//! A parked robot (south of a small grove, looking south over an open headland) watches one
//! worker walk back and forth along a 4 m line in the *old* area for the first half of the run,
//! walk over to the *new* area 12 m east, and work there for the second half. The two areas are
//! mirror images about the laser's axis, so a worker is seen about as often in either. Every
//! scan's out-of-structure hits (classified against the grove as in the paper's pipeline, with
//! the true pose: localisation is not the subject here) are offered as one sampling period to
//! one bounded store per policy and store seed. Every `sample_every_s` the *share* of each
//! map's mass in the new area, `P(new) / (P(old) + P(new))` with `P` the KDE's probability of
//! the area's rectangle ([`Kde::probability_in`]), is recorded, averaged over the store seeds.
//! The share tends to 1 under every forgetting policy; the report gives the time after the
//! change at which it first reaches 1/2 (half of the final share), measured and predicted:
//!
//! Time 0 of the curves is the worker's arrival in the new area (it left the old one 5 s
//! earlier).
//!
//! - [`Policy::EqualProbability`]: with a steady offered rate from the start, the stored mass
//!   of an arrival at `a` is `~ a^((1 - alpha) / alpha)` (the survival formula documented at
//!   the policy), so the share reaches 1/2 at about `s = T0 (2^alpha - 1)` for `T0` seconds in
//!   the old area ([`equal_probability_t50`]): a time proportional to the run's age (`T0`
//!   itself for `alpha = 1`), not a fixed time scale.
//! - [`Policy::HalfLife`]: by the threshold approximation documented at the policy
//!   ([`half_life_share`], with the offered rates measured in the run); when `C` is small
//!   against a half-life's offer the share is `1 - 2^(-s / h)` and reaches 1/2 at the stated
//!   half-life `h`.

use grovemap::{
    Bandwidth, ClassifiedScan, Kde, ObjectClassifier, ObservationStore, Point2, Policy, Real, Rect,
};

use crate::error::{Result, SimError, positive};
use crate::grove::GroveConfig;
use crate::scenario::{CasualConfig, PathConfig, Scenario, WorkersConfig};
use crate::sim::{SimFrame, Simulation};
use crate::weeds::WeedConfig;

/// Walking speed of the worker, metres per second.
const WALK_MPS: Real = 1.0;
/// Length of the line the worker walks back and forth in each area, metres.
const LINE_M: Real = 4.0;
/// Centre of the old area (world frame, metres).
const OLD_CENTRE: [Real; 2] = [-3.0, -12.0];
/// Centre of the new area.
const NEW_CENTRE: [Real; 2] = [9.0, -12.0];
/// Half-widths of the rectangles whose map mass is measured, metres.
const AREA_HALF_M: [Real; 2] = [3.5, 2.0];

/// Settings of an area-shift run.
#[derive(Debug, Clone, PartialEq)]
pub struct ShiftConfig {
    /// Master seed of the simulated world.
    pub seed: u64,
    /// How long the worker works in the old area, seconds (rounded to an odd number of 4 s
    /// walks); it then walks over (5 s between the areas) and works in the new area as long.
    pub change_s: Real,
    /// The quota `C` of every store.
    pub quota: usize,
    /// The policies compared.
    pub policies: Vec<Policy>,
    /// Independent stores (seeds `0..store_seeds`) per policy, averaged.
    pub store_seeds: u32,
    /// Time between two measurements of the share, seconds.
    pub sample_every_s: Real,
    /// Kernel bandwidth of the maps (both axes), metres.
    pub bandwidth_m: Real,
    /// Classification threshold delta beyond the bark, metres.
    pub delta_m: Real,
}

impl ShiftConfig {
    /// The report's set-up: change at 1800 s (one hour in all), `C = 1000`, the policies
    /// `alpha = 1`, `alpha = 0.9`, `alpha = 0.5`, half-lives of 60 s and 300 s, 4 store seeds
    /// each, a share every 5 s, `h = 0.3 m`, `delta = 0.3 m`.
    pub fn standard() -> Self {
        Self {
            seed: 2018,
            change_s: 1800.0,
            quota: 1000,
            policies: vec![
                Policy::EqualProbability { alpha: 1.0 },
                Policy::EqualProbability { alpha: 0.9 },
                Policy::EqualProbability { alpha: 0.5 },
                Policy::HalfLife { half_life_s: 60.0 },
                Policy::HalfLife { half_life_s: 300.0 },
            ],
            store_seeds: 4,
            sample_every_s: 5.0,
            bandwidth_m: 0.3,
            delta_m: 0.3,
        }
    }
}

/// The rectangles of the old and the new area (7 m x 4 m around each walking line).
pub fn shift_areas() -> Result<(Rect, Rect)> {
    let area = |c: [Real; 2]| {
        Rect::around(Point2::new(c[0], c[1]), AREA_HALF_M[0], AREA_HALF_M[1]).ok_or(
            SimError::InvalidParameter {
                name: "shift area",
                value: c[0],
                expected: "finite centre and half-widths",
            },
        )
    };
    Ok((area(OLD_CENTRE)?, area(NEW_CENTRE)?))
}

/// The scenario: a 2 x 4 grove, the robot parked at `(3, -4)` south of it facing south, no weeds, no
/// pruning workers, and one worker (the casual agent with a long route) who walks back and
/// forth in the old area until `change_s`, then in the new area until the end. Returns the
/// scenario and its [`ShiftTimes`].
pub fn shift_scenario(seed: u64, change_s: Real) -> Result<(Scenario, ShiftTimes)> {
    positive("change_s", change_s)?;
    let walk_s = LINE_M / WALK_MPS;
    // An odd number of walks ends at the old line's east end, nearest the new area.
    let walks_old = ((change_s / walk_s).floor() as usize).max(1) | 1;
    let change = walks_old as Real * walk_s;
    let x_last = OLD_CENTRE[0] + 0.5 * LINE_M;
    let times = ShiftTimes {
        leave_s: change + (OLD_CENTRE[0] + AREA_HALF_M[0] - x_last) / WALK_MPS,
        arrive_s: change + (NEW_CENTRE[0] - AREA_HALF_M[0] - x_last) / WALK_MPS,
    };
    let end = times.arrive_s + change;
    let mut points = Vec::new();
    let (ox, oy) = (OLD_CENTRE[0], OLD_CENTRE[1]);
    for k in 0..=walks_old {
        let x = if k % 2 == 0 {
            ox - 0.5 * LINE_M
        } else {
            ox + 0.5 * LINE_M
        };
        points.push([x, oy]);
    }
    let (nx, ny) = (NEW_CENTRE[0], NEW_CENTRE[1]);
    // The walk over takes (distance) / speed; then enough walks to outlast the run.
    let walks_new = ((change / walk_s).ceil() as usize) + 4;
    for k in 0..=walks_new {
        let x = if k % 2 == 0 {
            nx - 0.5 * LINE_M
        } else {
            nx + 0.5 * LINE_M
        };
        points.push([x, ny]);
    }
    let grove = GroveConfig {
        rows: 2,
        trees_per_row: 4,
        row_spacing_m: 2.5,
        tree_spacing_m: 2.0,
        trunk_radius_m: 0.15,
        position_noise_sd_m: 0.03,
    };
    let mut s = Scenario {
        name: "shift".to_owned(),
        seed,
        duration_s: Some(end),
        grove,
        weeds: WeedConfig {
            patches: 0,
            ..WeedConfig::default()
        },
        workers: WorkersConfig {
            count: 0,
            ..WorkersConfig::default()
        },
        casual: Some(CasualConfig {
            start_s: 0.0,
            speed_mps: WALK_MPS,
            radius_m: 0.25,
            path_noise_sd_m: 0.2,
            points: Some(points),
        }),
        path: PathConfig::Polyline {
            points: vec![[3.0, -4.0], [3.0, -5.0]],
        },
        ..Scenario::default()
    };
    s.robot.start_pose = Some([3.0, -4.0, -std::f64::consts::FRAC_PI_2]);
    // Parked: with these limits the robot moves less than 4 mm and turns less than 0.004
    // degrees in an hour (the follower would otherwise overshoot the short path and turn).
    s.robot.max_speed_mps = 1e-6;
    s.robot.max_yaw_rate_deg_s = 1e-6;
    Ok((s, times))
}

/// When the worker leaves the old area's rectangle and enters the new one (the walk over
/// takes `arrive_s - leave_s = 5 s` in neither), seconds. The run lasts `arrive_s` plus the
/// time spent in the old area, so both halves are about equally long.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShiftTimes {
    /// The worker leaves the old area.
    pub leave_s: Real,
    /// The worker enters the new area: the change, time 0 of the curves.
    pub arrive_s: Real,
}

/// One policy's curve: the share of map mass in the new area after the change.
#[derive(Debug, Clone, PartialEq)]
pub struct PolicyCurve {
    /// The policy.
    pub policy: Policy,
    /// Sample times relative to the change, seconds (negative before it).
    pub t_after_s: Vec<Real>,
    /// The share `P(new) / (P(old) + P(new))`, mean over the store seeds.
    pub share: Vec<Real>,
    /// The standard deviation of the share across the store seeds.
    pub share_sd: Vec<Real>,
    /// When the mean share first reached 1/2 after the change (linear interpolation between
    /// samples), seconds after the change; `None` if it did not within the run.
    pub measured_t50_s: Option<Real>,
    /// The prediction of the module documentation, seconds after the change (`None` for
    /// the naive policy, or a half-life prediction beyond the run).
    pub theory_t50_s: Option<Real>,
    /// The share at the end of the run.
    pub final_share: Real,
}

/// What an area-shift run measured.
#[derive(Debug, Clone)]
pub struct ShiftReport {
    /// When the worker left the old area and entered the new one (time 0 of the curves).
    pub times: ShiftTimes,
    /// The run's length, seconds.
    pub duration_s: Real,
    /// The quota.
    pub quota: usize,
    /// Observations offered in all.
    pub offered: u64,
    /// Observations offered per second inside the old area before the worker left it.
    pub rate_old_per_s: Real,
    /// Observations offered per second inside the new area after the worker entered it.
    pub rate_new_per_s: Real,
    /// One curve per policy, in the configuration's order.
    pub curves: Vec<PolicyCurve>,
    /// The first store (seed 0) of each policy at the end, in the same order.
    pub stores: Vec<ObservationStore>,
}

/// A running area-shift experiment.
#[derive(Debug)]
pub struct ShiftRun {
    config: ShiftConfig,
    times: ShiftTimes,
    duration_s: Real,
    sim: Simulation,
    classifier: ObjectClassifier,
    scan: ClassifiedScan,
    bandwidth: Bandwidth,
    areas: (Rect, Rect),
    stores: Vec<Vec<ObservationStore>>,
    samples_t: Vec<Real>,
    /// Per policy, per sample: the share of each store seed.
    samples: Vec<Vec<Vec<Real>>>,
    next_sample_s: Real,
    offered: u64,
    old_before: u64,
    new_after: u64,
    last_frame: Option<SimFrame>,
}

impl ShiftRun {
    /// Builds the world and the stores.
    ///
    /// Errors: no policy, no store seed, a bad quota, policy, bandwidth, delta or period.
    pub fn new(config: &ShiftConfig) -> Result<Self> {
        if config.policies.is_empty() || config.store_seeds == 0 {
            return Err(SimError::InvalidParameter {
                name: "policies x store_seeds",
                value: 0.0,
                expected: "at least one policy and one store seed",
            });
        }
        positive("sample_every_s", config.sample_every_s)?;
        let (scenario, times) = shift_scenario(config.seed, config.change_s)?;
        let duration_s = scenario.duration_s.unwrap_or(0.0);
        let mut stores = Vec::new();
        for &policy in &config.policies {
            let mut row = Vec::new();
            for seed in 0..config.store_seeds {
                row.push(
                    ObservationStore::builder()
                        .quota(config.quota)
                        .policy(policy)
                        .seed(u64::from(seed))
                        .cell_size(2.0)
                        .build()?,
                );
            }
            stores.push(row);
        }
        Ok(Self {
            sim: Simulation::new(&scenario)?,
            classifier: ObjectClassifier::new(config.delta_m)?,
            scan: ClassifiedScan::default(),
            bandwidth: Bandwidth::new(config.bandwidth_m, config.bandwidth_m)?,
            areas: shift_areas()?,
            samples: vec![Vec::new(); config.policies.len()],
            stores,
            samples_t: Vec::new(),
            next_sample_s: config.sample_every_s,
            offered: 0,
            old_before: 0,
            new_after: 0,
            last_frame: None,
            times,
            duration_s,
            config: config.clone(),
        })
    }

    /// When the worker leaves the old area and enters the new one.
    pub fn times(&self) -> ShiftTimes {
        self.times
    }

    /// Simulated time, seconds.
    pub fn time_s(&self) -> Real {
        self.sim.time_s()
    }

    /// The run's length, seconds.
    pub fn duration_s(&self) -> Real {
        self.duration_s
    }

    /// The settings the run was built with.
    pub fn config(&self) -> &ShiftConfig {
        &self.config
    }

    /// The simulated world, robot and laser.
    pub fn simulation(&self) -> &Simulation {
        &self.sim
    }

    /// The scan of the last [`ShiftRun::step`] that returned `true` (for recording the run).
    pub fn last_frame(&self) -> Option<&SimFrame> {
        self.last_frame.as_ref()
    }

    /// One scan: classify, offer to every store, measure the shares when due. Returns
    /// `false` once the run is over.
    ///
    /// Errors: from the core's classifier (not expected for the simulator's scans).
    pub fn step(&mut self) -> Result<bool> {
        if self.sim.finished() {
            return Ok(false);
        }
        let frame = self.sim.next_frame();
        let nominal = self.sim.world().grove().nominal();
        self.classifier.classify_into(
            self.sim.laser().geometry(),
            &frame.ranges_m,
            frame.t_s,
            frame.true_pose,
            nominal,
            &mut self.scan,
        )?;
        let objects = self.scan.objects();
        self.offered += objects.len() as u64;
        let (old, new) = self.areas;
        if frame.t_s <= self.times.leave_s {
            self.old_before += objects.iter().filter(|o| old.contains(o.position)).count() as u64;
        } else if frame.t_s >= self.times.arrive_s {
            self.new_after += objects.iter().filter(|o| new.contains(o.position)).count() as u64;
        }
        for row in &mut self.stores {
            for s in row.iter_mut() {
                s.insert_batch(objects);
            }
        }
        if frame.t_s + 1e-9 >= self.next_sample_s {
            self.next_sample_s += self.config.sample_every_s;
            self.samples_t.push(frame.t_s - self.times.arrive_s);
            for (k, row) in self.stores.iter().enumerate() {
                let shares = row
                    .iter()
                    .map(|s| share(s, self.bandwidth, self.areas))
                    .collect();
                self.samples[k].push(shares);
            }
        }
        self.last_frame = Some(frame);
        Ok(true)
    }

    /// The report (call after [`ShiftRun::step`] has returned `false`).
    pub fn finish(self) -> ShiftReport {
        let (leave, arrive) = (self.times.leave_s, self.times.arrive_s);
        let rate_old = self.old_before as Real / leave;
        let rate_new = self.new_after as Real / (self.duration_s - arrive);
        let c = self.config.quota;
        let after = self.duration_s - arrive;
        let curves = self
            .config
            .policies
            .iter()
            .zip(&self.samples)
            .map(|(&policy, per_sample)| {
                let (share, share_sd): (Vec<Real>, Vec<Real>) =
                    per_sample.iter().map(|v| mean_sd(v)).unzip();
                let theory_t50_s = match policy {
                    Policy::EqualProbability { alpha } => {
                        Some(equal_probability_t50(alpha, leave, arrive))
                    }
                    Policy::HalfLife { half_life_s } => half_life_t50(
                        &HalfLifeModel {
                            lambda: std::f64::consts::LN_2 / half_life_s,
                            quota: c as Real,
                            rate_old,
                            rate_new,
                            old_s: leave,
                            gap_s: arrive - leave,
                        },
                        after,
                    ),
                    _ => None,
                };
                PolicyCurve {
                    policy,
                    measured_t50_s: first_crossing(&self.samples_t, &share, 0.5),
                    theory_t50_s,
                    final_share: share.last().copied().unwrap_or(Real::NAN),
                    t_after_s: self.samples_t.clone(),
                    share,
                    share_sd,
                }
            })
            .collect();
        ShiftReport {
            times: self.times,
            duration_s: self.duration_s,
            quota: c,
            offered: self.offered,
            rate_old_per_s: rate_old,
            rate_new_per_s: rate_new,
            curves,
            stores: self
                .stores
                .into_iter()
                .filter_map(|row| row.into_iter().next())
                .collect(),
        }
    }
}

/// `P(new) / (P(old) + P(new))` of one store's KDE (0 when both are 0).
fn share(store: &ObservationStore, bw: Bandwidth, areas: (Rect, Rect)) -> Real {
    let kde = Kde::new(store, bw);
    let (old, new) = (kde.probability_in(&areas.0), kde.probability_in(&areas.1));
    if old + new > 0.0 {
        new / (old + new)
    } else {
        0.0
    }
}

fn mean_sd(v: &[Real]) -> (Real, Real) {
    let n = v.len() as Real;
    let m = v.iter().sum::<Real>() / n;
    let var = if v.len() > 1 {
        v.iter().map(|x| (x - m) * (x - m)).sum::<Real>() / (n - 1.0)
    } else {
        0.0
    };
    (m, var.sqrt())
}

/// The first time `t >= 0` at which `y` reaches `level`, interpolated linearly.
pub fn first_crossing(t: &[Real], y: &[Real], level: Real) -> Option<Real> {
    let mut prev: Option<(Real, Real)> = None;
    for (&ti, &yi) in t.iter().zip(y) {
        if ti >= 0.0 && yi >= level {
            return Some(match prev {
                Some((tp, yp)) if yp < level && tp >= 0.0 => {
                    tp + (ti - tp) * (level - yp) / (yi - yp)
                }
                _ => ti,
            });
        }
        prev = Some((ti, yi));
    }
    None
}

/// `Ein(x) = int_0^x (1 - e^-y) / y dy` (the entire exponential integral), `x >= 0`: the
/// power series below 8, `gamma + ln x + E1(x)` with `E1` by its continued fraction above.
pub fn ein(x: Real) -> Real {
    if x <= 0.0 {
        return 0.0;
    }
    if x < 8.0 {
        // sum_{k>=1} (-1)^(k+1) x^k / (k k!)
        let (mut term, mut sum) = (1.0, 0.0);
        for k in 1..200 {
            term *= x / k as Real;
            let add = term / k as Real;
            sum += if k % 2 == 1 { add } else { -add };
            if add < 1e-17 * sum.abs() {
                break;
            }
        }
        return sum;
    }
    // E1(x) = e^-x / (x + 1 / (1 + 1 / (x + 2 / (1 + 2 / (x + ...))))), modified Lentz.
    let tiny = 1e-300;
    let mut b = x + 1.0;
    let mut c = 1.0 / tiny;
    let mut d = 1.0 / b;
    let mut h = d;
    for i in 1..200 {
        let an = -((i * i) as Real);
        b += 2.0;
        d = 1.0 / (an * d + b);
        c = b + an / c;
        let del = c * d;
        h *= del;
        if (del - 1.0).abs() < 1e-16 {
            break;
        }
    }
    let e1 = h * (-x).exp();
    0.577_215_664_901_532_9 + x.ln() + e1
}

/// The equal-probability policy's predicted time to half after the worker enters the new
/// area at `arrive_s`, having left the old one at `leave_s`: with a steady offered rate from
/// the start, `P(stored | a) ~ a^((1 - alpha) / alpha)` (see [`Policy::EqualProbability`]), so
/// the new area's mass `(arrive + s)^(1/alpha) - arrive^(1/alpha)` equals the old area's
/// `leave^(1/alpha)` at `s = (arrive^(1/alpha) + leave^(1/alpha))^alpha - arrive`
/// (`T0 (2^alpha - 1)` when both are `T0`).
///
/// Computed in log space, `m (1 + r^(1/alpha))^alpha - arrive` with `m` the larger of the
/// two times and `r <= 1` the smaller over the larger, so that a small `alpha` (a power
/// `1/alpha` of 100 or 1000) neither overflows nor loses the answer: for `arrive >= leave` it
/// is `arrive expm1(alpha ln1p(r^(1/alpha)))`, which tends to 0 as `alpha` does.
pub fn equal_probability_t50(alpha: Real, leave_s: Real, arrive_s: Real) -> Real {
    let k = 1.0 / alpha;
    let (big, small) = if arrive_s >= leave_s {
        (arrive_s, leave_s)
    } else {
        (leave_s, arrive_s)
    };
    // r^k in log space: exp(k ln r), r <= 1 (0 when small is 0).
    let rk = (k * (small / big).ln()).exp();
    let log_factor = alpha * rk.ln_1p();
    if arrive_s >= leave_s {
        arrive_s * log_factor.exp_m1()
    } else {
        big * log_factor.exp() - arrive_s
    }
}

/// The half-life policy's steady-rate model of the shift (threshold approximation; see
/// [`Policy::HalfLife`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HalfLifeModel {
    /// `lambda = ln 2 / half_life`, 1/s.
    pub lambda: Real,
    /// The quota `C`.
    pub quota: Real,
    /// Observations per second offered in the old area while the worker was there.
    pub rate_old: Real,
    /// Observations per second offered in the new area since the worker arrived.
    pub rate_new: Real,
    /// How long the worker was in the old area, seconds.
    pub old_s: Real,
    /// The walk over, seconds: observed at `rate_old` but in neither area.
    pub gap_s: Real,
}

/// The predicted share of the new area `s` seconds after the worker entered it. An
/// observation of age `a` is stored with probability `1 - exp(-z e^(-lambda a))`, so with
/// `E(a, b) = Ein(z e^(-lambda a)) - Ein(z e^(-lambda b))` the expected counts are
/// `new = r_new / lambda E(0, s)`, `walk = r_old / lambda E(s, s + gap)` and
/// `old = r_old / lambda E(s + gap, s + gap + old_s)`; `z` makes them add up to `C`, and the
/// share is `new / (new + old)`.
pub fn half_life_share(m: &HalfLifeModel, s: Real) -> Real {
    let l = m.lambda;
    let e = |z: Real, a: Real, b: Real| ein(z * (-l * a).exp()) - ein(z * (-l * b).exp());
    let counts = |z: Real| {
        let new = m.rate_new / l * e(z, 0.0, s);
        let walk = m.rate_old / l * e(z, s, s + m.gap_s);
        let old = m.rate_old / l * e(z, s + m.gap_s, s + m.gap_s + m.old_s);
        (new, walk, old)
    };
    let offered = m.rate_new * s + m.rate_old * (m.gap_s + m.old_s);
    if offered <= m.quota {
        let old = m.rate_old * m.old_s;
        return m.rate_new * s / (m.rate_new * s + old).max(Real::MIN_POSITIVE);
    }
    let (mut lo, mut hi) = (-60.0_f64, 60.0_f64); // ln z
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        let (n, w, o) = counts(mid.exp());
        if n + w + o > m.quota {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    let (n, _, o) = counts(lo.exp());
    n / (n + o)
}

/// The first `s` in `[0, horizon_s]` at which [`half_life_share`] reaches 1/2 (it increases
/// with `s`), or `None` if it does not.
pub fn half_life_t50(m: &HalfLifeModel, horizon_s: Real) -> Option<Real> {
    if !(m.lambda > 0.0 && m.rate_old > 0.0 && m.rate_new > 0.0) {
        return None;
    }
    let f = |s: Real| half_life_share(m, s) - 0.5;
    if f(horizon_s) < 0.0 {
        return None;
    }
    let (mut lo, mut hi) = (0.0, horizon_s);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if f(mid) < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(0.5 * (lo + hi))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ein_matches_its_two_forms_and_a_quadrature() {
        for &x in &[0.01, 0.5, 2.0, 7.9, 8.1, 20.0] {
            // Simpson on (1 - e^-y) / y.
            let n = 20_000;
            let h = x / n as Real;
            let f = |y: Real| {
                if y == 0.0 {
                    1.0
                } else {
                    (1.0 - (-y).exp()) / y
                }
            };
            let mut s = f(0.0) + f(x);
            for i in 1..n {
                s += f(i as Real * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
            }
            let q = s * h / 3.0;
            assert!((ein(x) - q).abs() < 1e-9, "x {x}: {} vs {q}", ein(x));
        }
    }

    #[test]
    fn the_small_store_limit_is_the_half_life() {
        // C far below a half-life's offer: the share is 1 - 2^(-s/h), t50 = h.
        let m = HalfLifeModel {
            lambda: std::f64::consts::LN_2 / 60.0,
            quota: 10.0,
            rate_old: 1000.0,
            rate_new: 1000.0,
            old_s: 3600.0,
            gap_s: 0.0,
        };
        let t = half_life_t50(&m, 3600.0).unwrap();
        assert!((t - 60.0).abs() < 0.1, "{t}");
        let sh = half_life_share(&m, 120.0);
        assert!((sh - 0.75).abs() < 1e-3, "{sh}");
        // The equal-probability prediction for equal halves.
        assert!(
            (equal_probability_t50(0.5, 100.0, 100.0) - 100.0 * (2f64.sqrt() - 1.0)).abs() < 1e-9
        );
    }

    #[test]
    fn equal_probability_t50_does_not_overflow_for_small_alpha() {
        // The direct formula against the log-space one where it does not overflow.
        let direct = |alpha: Real, l: Real, a: Real| {
            let k = 1.0 / alpha;
            (a.powf(k) + l.powf(k)).powf(alpha) - a
        };
        for &(alpha, l, a) in &[
            (1.0, 1805.5, 1810.5),
            (0.9, 1805.5, 1810.5),
            (0.5, 1805.5, 1810.5),
            (0.1, 1805.5, 1810.5),
            (0.5, 300.0, 100.0),
        ] {
            let (d, t) = (direct(alpha, l, a), equal_probability_t50(alpha, l, a));
            assert!(
                (d - t).abs() < 1e-9 * d.abs().max(1.0),
                "alpha {alpha}: {d} vs {t}"
            );
        }
        // 1810.5^100 overflows the direct formula; the prediction is finite, positive and
        // shrinks with alpha.
        let mut last = Real::INFINITY;
        for alpha in [0.05, 0.01, 0.001] {
            let t = equal_probability_t50(alpha, 1805.5, 1810.5);
            assert!(t.is_finite() && t > 0.0 && t < last, "alpha {alpha}: {t}");
            last = t;
        }
        // alpha = 0.01: s = a ((1 + r^100)^0.01 - 1), r = 1805.5 / 1810.5.
        let r: Real = 1805.5 / 1810.5;
        let want = 1810.5 * ((1.0 + r.powi(100)).powf(0.01) - 1.0);
        let got = equal_probability_t50(0.01, 1805.5, 1810.5);
        assert!((got - want).abs() < 1e-9, "{got} vs {want}");
    }

    #[test]
    fn first_crossing_interpolates() {
        let t = [-5.0, 0.0, 5.0, 10.0];
        let y = [0.0, 0.1, 0.3, 0.7];
        assert_eq!(first_crossing(&t, &y, 0.5), Some(7.5));
        assert_eq!(first_crossing(&t, &y, 0.9), None);
    }
}
