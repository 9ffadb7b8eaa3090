//! Moving agents: workers pruning along the rows, a casual worker, a person walking back and
//! forth. Each is a circle whose position is a pure function of time, so the ground-truth
//! presence at any `t` can be asked for at any moment, in any order.

use grovemap::{Point2, Real, Vector2};

use crate::error::{Result, SimError, non_negative, positive};
use crate::seed::{mix, normal_from_hash};

/// A pause of an agent along its route: at arc length `s_m`, for `pause_s` seconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stop {
    /// Where along the route, metres of arc length from its start.
    pub s_m: Real,
    /// How long, seconds.
    pub pause_s: Real,
}

/// Smooth Gaussian noise added to a route's nominal positions, fresh on every lap.
///
/// At knots every `knot_spacing_m` of arc length the offset is a 2-D Gaussian vector with
/// independent components of standard deviation `sd_m`, drawn from a hash of
/// `(seed, lap, knot)`; between knots it is interpolated linearly. It depends on arc length,
/// not time, so it is constant while the agent pauses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathNoise {
    /// Standard deviation per axis, metres (0 for none).
    pub sd_m: Real,
    /// Distance between knots, metres.
    pub knot_spacing_m: Real,
    /// The stream's seed.
    pub seed: u64,
}

impl PathNoise {
    /// No noise.
    pub const NONE: PathNoise = PathNoise {
        sd_m: 0.0,
        knot_spacing_m: 1.0,
        seed: 0,
    };

    fn offset(&self, lap: u64, s_m: Real) -> Vector2 {
        if self.sd_m == 0.0 {
            return Vector2::zeros();
        }
        let f = s_m / self.knot_spacing_m;
        let k = f.floor().max(0.0);
        let w = f - k;
        let knot = |i: u64| {
            let h = mix(mix(self.seed, lap), i);
            Vector2::new(
                normal_from_hash(h),
                normal_from_hash(h ^ 0xA5A5_A5A5_A5A5_A5A5),
            )
        };
        let k = k as u64;
        (knot(k) * (1.0 - w) + knot(k + 1) * w) * self.sd_m
    }
}

/// When an agent follows its route.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Schedule {
    /// Over and over, from `t = -phase_s` (so at `t = 0` it is `phase_s` seconds into its
    /// first lap); present at all times.
    Cyclic {
        /// Seconds into the first lap at `t = 0` (spreads workers along their cycles).
        phase_s: Real,
    },
    /// Once, starting at `start_s`; absent before and after (paper Section 6.2's casual
    /// worker).
    Once {
        /// When the walk starts, seconds.
        start_s: Real,
    },
}

/// A polyline walked at constant speed with pauses at given stops.
///
/// The time of one lap is `length / speed + sum of pauses`. `position_at_lap_time` is
/// `O(log n)` in the number of points and stops.
#[derive(Debug, Clone, PartialEq)]
pub struct Route {
    points: Vec<Point2>,
    /// Cumulative arc length at each point.
    cum_s: Vec<Real>,
    speed_mps: Real,
    /// Phases of a lap: `(t_start, s_start, s_end)`; a pause has `s_start == s_end`.
    phases: Vec<(Real, Real, Real)>,
    period_s: Real,
    stops: Vec<Stop>,
}

impl Route {
    /// A route through `points` (at least two, total length positive), walked at `speed_mps`
    /// with `stops` (any order; arc lengths are clamped to the route).
    ///
    /// Errors: [`SimError::DegeneratePath`]; [`SimError::InvalidParameter`] for a speed that
    /// is not positive, a negative pause or a non-finite point.
    pub fn new(points: Vec<Point2>, speed_mps: Real, mut stops: Vec<Stop>) -> Result<Self> {
        positive("agent speed_mps", speed_mps)?;
        if points.len() < 2 {
            return Err(SimError::DegeneratePath {
                what: "agent route",
                reason: "fewer than two points",
            });
        }
        let mut cum_s = Vec::with_capacity(points.len());
        let mut s = 0.0;
        cum_s.push(0.0);
        for w in points.windows(2) {
            crate::error::finite("agent route point", w[1].x + w[1].y)?;
            s += (w[1] - w[0]).norm();
            cum_s.push(s);
        }
        crate::error::finite("agent route point", points[0].x + points[0].y)?;
        if s <= 0.0 || s.is_nan() {
            return Err(SimError::DegeneratePath {
                what: "agent route",
                reason: "zero length",
            });
        }
        for st in &mut stops {
            non_negative("agent stop pause_s", st.pause_s)?;
            crate::error::finite("agent stop s_m", st.s_m)?;
            st.s_m = st.s_m.clamp(0.0, s);
        }
        stops.sort_by(|a, b| a.s_m.total_cmp(&b.s_m));
        let mut phases = Vec::with_capacity(2 * stops.len() + 1);
        let (mut t, mut at) = (0.0, 0.0);
        for st in &stops {
            if st.s_m > at {
                phases.push((t, at, st.s_m));
                t += (st.s_m - at) / speed_mps;
                at = st.s_m;
            }
            if st.pause_s > 0.0 {
                phases.push((t, at, at));
                t += st.pause_s;
            }
        }
        if s > at {
            phases.push((t, at, s));
            t += (s - at) / speed_mps;
        }
        Ok(Self {
            points,
            cum_s,
            speed_mps,
            phases,
            period_s: t,
            stops,
        })
    }

    /// The nominal points.
    pub fn points(&self) -> &[Point2] {
        &self.points
    }

    /// The stops, sorted by arc length.
    pub fn stops(&self) -> &[Stop] {
        &self.stops
    }

    /// The route's length, metres.
    pub fn length_m(&self) -> Real {
        self.cum_s.last().copied().unwrap_or(0.0)
    }

    /// The walking speed, metres per second.
    pub fn speed_mps(&self) -> Real {
        self.speed_mps
    }

    /// The duration of one lap, seconds.
    pub fn period_s(&self) -> Real {
        self.period_s
    }

    /// Arc length and whether the agent is paused, `tau` seconds into a lap (clamped to
    /// `[0, period]`).
    pub fn arc_at_lap_time(&self, tau: Real) -> (Real, bool) {
        let tau = tau.clamp(0.0, self.period_s);
        let i = self
            .phases
            .partition_point(|p| p.0 <= tau)
            .saturating_sub(1);
        let Some(&(t0, s0, s1)) = self.phases.get(i) else {
            return (0.0, false);
        };
        if s0 == s1 {
            (s0, true)
        } else {
            ((s0 + (tau - t0) * self.speed_mps).min(s1), false)
        }
    }

    /// The nominal point at arc length `s_m` (clamped to the route).
    pub fn point_at_arc(&self, s_m: Real) -> Point2 {
        let s_m = s_m.clamp(0.0, self.length_m());
        let i = self
            .cum_s
            .partition_point(|&c| c <= s_m)
            .clamp(1, self.points.len() - 1);
        let (a, b) = (self.points[i - 1], self.points[i]);
        let len = self.cum_s[i] - self.cum_s[i - 1];
        if len <= 0.0 {
            return a;
        }
        a + (b - a) * ((s_m - self.cum_s[i - 1]) / len)
    }
}

/// What kind of agent, for reports and ground truth.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum AgentKind {
    /// A worker walking a cyclic path along the rows and pausing at each tree (Section 6.2).
    Worker,
    /// The worker who walks a path once near the start and never again (Section 6.2, Fig. 7).
    CasualWorker,
    /// A person walking back and forth (Section 7's dynamic obstacle).
    Walker,
}

/// A moving agent: a circle following a [`Route`] on a [`Schedule`] with [`PathNoise`].
#[derive(Debug, Clone, PartialEq)]
pub struct Agent {
    kind: AgentKind,
    radius_m: Real,
    route: Route,
    schedule: Schedule,
    noise: PathNoise,
}

impl Agent {
    /// An agent of `kind` and body radius `radius_m`.
    ///
    /// Errors: [`SimError::InvalidParameter`] for a radius that is not positive, a non-finite
    /// schedule time, or noise with a negative sd or a non-positive knot spacing.
    pub fn new(
        kind: AgentKind,
        radius_m: Real,
        route: Route,
        schedule: Schedule,
        noise: PathNoise,
    ) -> Result<Self> {
        positive("agent radius_m", radius_m)?;
        non_negative("agent path_noise_sd_m", noise.sd_m)?;
        positive("agent noise knot spacing", noise.knot_spacing_m)?;
        match schedule {
            Schedule::Cyclic { phase_s } => crate::error::finite("agent phase_s", phase_s)?,
            Schedule::Once { start_s } => crate::error::finite("agent start_s", start_s)?,
        };
        Ok(Self {
            kind,
            radius_m,
            route,
            schedule,
            noise,
        })
    }

    /// The kind of agent.
    pub fn kind(&self) -> AgentKind {
        self.kind
    }

    /// The body radius the laser sees, metres.
    pub fn radius_m(&self) -> Real {
        self.radius_m
    }

    /// The route.
    pub fn route(&self) -> &Route {
        &self.route
    }

    /// The schedule.
    pub fn schedule(&self) -> Schedule {
        self.schedule
    }

    /// The time interval the agent is present in, seconds (`None` for always).
    pub fn presence_window_s(&self) -> Option<(Real, Real)> {
        match self.schedule {
            Schedule::Cyclic { .. } => None,
            Schedule::Once { start_s } => Some((start_s, start_s + self.route.period_s())),
        }
    }

    /// `(lap, seconds into the lap)` at time `t_s`, or `None` when absent.
    fn lap_time(&self, t_s: Real) -> Option<(u64, Real)> {
        let period = self.route.period_s();
        match self.schedule {
            Schedule::Cyclic { phase_s } => {
                let x = t_s + phase_s;
                let lap = (x / period).floor();
                Some((lap.max(0.0) as u64, x - lap * period))
            }
            Schedule::Once { start_s } => {
                let tau = t_s - start_s;
                (0.0..=period).contains(&tau).then_some((0, tau))
            }
        }
    }

    /// Where the agent's centre is at time `t_s` (noise included), or `None` when it is not in
    /// the world (a [`Schedule::Once`] agent outside its window). `O(log n)`.
    pub fn position_at(&self, t_s: Real) -> Option<Point2> {
        let (lap, tau) = self.lap_time(t_s)?;
        let (s, _) = self.route.arc_at_lap_time(tau);
        Some(self.route.point_at_arc(s) + self.noise.offset(lap, s))
    }

    /// Whether the agent is pausing at a stop at time `t_s` (`false` when absent).
    pub fn is_paused_at(&self, t_s: Real) -> bool {
        self.lap_time(t_s)
            .is_some_and(|(_, tau)| self.route.arc_at_lap_time(tau).1)
    }
}
