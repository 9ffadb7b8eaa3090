//! Hit density, effort density, presence probability and confidence from the two stores.

use std::f64::consts::SQRT_2;

use super::{LookConfig, Looks};
use crate::error::{Error, Result, positive};
use crate::kde::{Accuracy, Bandwidth, DensityGrid, GridSpec, Kde, KdeSnapshot};
use crate::math::Point2;
use crate::store::{ObservationStore, Policy};

/// One of the maps a [`PresenceMap`] gives (issue 9; formulas at [`crate::effort`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Layer {
    /// The paper's map: the KDE of the stored hits, eq. (2), 1/m^2 (integrates to 1). Never
    /// unknown. The default.
    #[default]
    Hits,
    /// The observation effort density `e(x)`, metre-seconds of free beam per m^2.
    Effort,
    /// The presence probability `q(x) = h l / (h l + b)` in [0, 1]: the chance that a look at
    /// this place finds an object. Unknown where the confidence is below the threshold.
    Presence,
    /// The kernel-weighted count of stored hits and looks around the place.
    Confidence,
}

impl Layer {
    /// Every layer, in declaration order.
    pub const ALL: [Layer; 4] = [
        Layer::Hits,
        Layer::Effort,
        Layer::Presence,
        Layer::Confidence,
    ];

    /// The layer's name as the command line spells it: `hits`, `effort`, `presence`,
    /// `confidence`.
    pub fn name(self) -> &'static str {
        match self {
            Layer::Hits => "hits",
            Layer::Effort => "effort",
            Layer::Presence => "presence",
            Layer::Confidence => "confidence",
        }
    }

    /// The unit of the layer's values.
    pub fn unit(self) -> &'static str {
        match self {
            Layer::Hits => "1/m^2",
            Layer::Effort => "m s/m^2",
            Layer::Presence => "probability",
            Layer::Confidence => "stored samples",
        }
    }

    /// Whether the layer needs a store of looks.
    pub fn needs_looks(self) -> bool {
        self != Layer::Hits
    }
}

impl std::str::FromStr for Layer {
    type Err = Error;

    /// Parses [`Layer::name`] (ASCII case-insensitive).
    fn from_str(s: &str) -> Result<Self> {
        Layer::ALL
            .into_iter()
            .find(|l| l.name().eq_ignore_ascii_case(s.trim()))
            .ok_or(Error::InvalidParameter {
                name: "layer",
                value: f64::NAN,
                expected: "hits, effort, presence or confidence",
            })
    }
}

/// The two parameters of the presence estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PresenceParams {
    look_length_m: f64,
    min_looks: f64,
}

impl Default for PresenceParams {
    /// `look_length_m = 0.3` (about the depth of a person along a beam), `min_looks = 5`.
    fn default() -> Self {
        Self {
            look_length_m: 0.3,
            min_looks: 5.0,
        }
    }
}

impl PresenceParams {
    /// `look_length_m`: the beam stretch `l` a look at a place covers (the depth of the objects
    /// along a beam; the mean chord of a disc of radius `r` is `pi r / 2`); `min_looks`: the
    /// confidence below which a place is unknown.
    ///
    /// Errors: [`Error::InvalidParameter`] for a look length that is not positive and finite,
    /// or a threshold that is negative or not finite.
    pub fn new(look_length_m: f64, min_looks: f64) -> Result<Self> {
        positive("look_length_m", look_length_m)?;
        if !(min_looks.is_finite() && min_looks >= 0.0) {
            return Err(Error::InvalidParameter {
                name: "min_looks",
                value: min_looks,
                expected: "a finite number >= 0",
            });
        }
        Ok(Self {
            look_length_m,
            min_looks,
        })
    }

    /// The look length `l`, metres.
    pub fn look_length_m(&self) -> f64 {
        self.look_length_m
    }

    /// The confidence below which a place is unknown.
    pub fn min_looks(&self) -> f64 {
        self.min_looks
    }
}

/// Everything a [`PresenceMap`] knows about one place (formulas at [`crate::effort`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PresenceEstimate {
    /// The paper's hit density, eq. (2), 1/m^2 (0 for an empty store).
    pub hit_density_per_m2: f64,
    /// Offered hits per m^2, `h = phi0 S_h / p_h`.
    pub hits_per_m2: f64,
    /// Offered looks per m^2, `m = phi0 S_l / p_l`.
    pub looks_per_m2: f64,
    /// Free beam length per m^2, `b = s m`, m/m^2.
    pub beam_m_per_m2: f64,
    /// Observation effort per m^2, `e = s T m`, metre-seconds per m^2.
    pub effort_m_s_per_m2: f64,
    /// The presence probability `h l / (h l + b)`, whatever the confidence; NaN where there is
    /// neither a hit nor a look.
    pub presence_raw: f64,
    /// The delta-method standard error of `presence_raw` (NaN with it).
    pub presence_se: f64,
    /// Kernel-weighted count of stored hits and looks, `S_h + S_l`.
    pub confidence: f64,
    /// Kish's effective sample size of the weighted ratio.
    pub n_eff: f64,
    /// Whether `confidence >= min_looks`.
    pub known: bool,
}

impl PresenceEstimate {
    /// The presence probability, or `None` where the place is unknown.
    pub fn presence(&self) -> Option<f64> {
        self.known.then_some(self.presence_raw)
    }

    /// The value of `layer`, or `None` where it is unknown (only [`Layer::Presence`] can be).
    pub fn layer(&self, layer: Layer) -> Option<f64> {
        match layer {
            Layer::Hits => Some(self.hit_density_per_m2),
            Layer::Effort => Some(self.effort_m_s_per_m2),
            Layer::Presence => self.presence(),
            Layer::Confidence => Some(self.confidence),
        }
    }
}

/// A layer on a grid: the values (0 where unknown) and which cells are known.
#[derive(Debug, Clone, PartialEq)]
pub struct LayerGrid {
    /// The layer's values at the cell centres, row-major from the origin; 0 where unknown.
    pub values: DensityGrid,
    /// Whether each cell is known (same order); all true except for [`Layer::Presence`].
    pub known: Vec<bool>,
    /// The layer.
    pub layer: Layer,
}

impl LayerGrid {
    /// How many cells are unknown.
    pub fn unknown_cells(&self) -> usize {
        self.known.iter().filter(|k| !**k).count()
    }
}

/// Hits and looks read together with one kernel (issue 9; formulas at [`crate::effort`]).
///
/// A point query costs four windowed KDE sums (hits and looks, at `H` and `H / sqrt 2`):
/// `O(k)` in the samples of the windows.
#[derive(Debug, Clone, Copy)]
pub struct PresenceMap<'a> {
    hits: Kde<'a>,
    hits_sq: Kde<'a>,
    looks: Kde<'a>,
    looks_sq: Kde<'a>,
    p_h: f64,
    p_l: f64,
    n_h: f64,
    n_l: f64,
    config: LookConfig,
    params: PresenceParams,
}

impl<'a> PresenceMap<'a> {
    /// The maps of `hits` (the paper's store) and `looks`, both read with `bw` and `accuracy`.
    pub fn new(
        hits: &'a ObservationStore,
        looks: &'a Looks,
        bw: Bandwidth,
        accuracy: Accuracy,
        params: PresenceParams,
    ) -> Self {
        Self::from_stores(hits, looks.store(), looks.config(), bw, accuracy, params)
    }

    /// As [`PresenceMap::new`], from a bare store of looks sampled with `config`.
    pub fn from_stores(
        hits: &'a ObservationStore,
        looks: &'a ObservationStore,
        config: LookConfig,
        bw: Bandwidth,
        accuracy: Accuracy,
        params: PresenceParams,
    ) -> Self {
        // sum k^2 = sum exp(-u'u) is a sum of kernels of bandwidth H / sqrt 2.
        let sq = bw.scaled(1.0 / SQRT_2);
        // Under the half-life policy both stores are weighted to the same reference time, the
        // newest stored (the Horvitz-Thompson weights, see the module docs); the other policies
        // ignore it, so the O(N) scan is skipped for them.
        let keyed = |s: &ObservationStore| matches!(s.policy(), Policy::HalfLife { .. });
        let t_ref = if keyed(hits) || keyed(looks) {
            match (hits.newest_time(), looks.newest_time()) {
                (Some(a), Some(b)) => a.max(b),
                (a, b) => a.or(b).unwrap_or(0.0),
            }
        } else {
            0.0
        };
        Self {
            hits: Kde::with_accuracy(hits, bw, accuracy),
            hits_sq: Kde::with_accuracy(hits, sq, accuracy),
            looks: Kde::with_accuracy(looks, bw, accuracy),
            looks_sq: Kde::with_accuracy(looks, sq, accuracy),
            p_h: hits.inclusion_probability(t_ref),
            p_l: looks.inclusion_probability(t_ref),
            n_h: hits.len() as f64,
            n_l: looks.len() as f64,
            config,
            params,
        }
    }

    /// The bandwidth.
    pub fn bandwidth(&self) -> Bandwidth {
        self.hits.bandwidth()
    }

    /// The presence parameters.
    pub fn params(&self) -> PresenceParams {
        self.params
    }

    /// Everything known at `p`.
    ///
    /// Errors: a coordinate of `p` is NaN or infinite.
    pub fn at(&self, p: Point2) -> Result<PresenceEstimate> {
        let f = [
            self.hits.density(p)?,
            self.hits_sq.density(p)?,
            self.looks.density(p)?,
            self.looks_sq.density(p)?,
        ];
        Ok(self.combine(f))
    }

    /// The value of `layer` at `p`, `None` where unknown.
    ///
    /// Errors: a coordinate of `p` is NaN or infinite.
    pub fn value(&self, layer: Layer, p: Point2) -> Result<Option<f64>> {
        Ok(self.at(p)?.layer(layer))
    }

    /// Everything known at each of `points`, in order (in parallel for long batches with the
    /// `parallel` feature).
    ///
    /// Errors: a coordinate is NaN or infinite (nothing is computed then).
    pub fn at_many(&self, points: &[Point2]) -> Result<Vec<PresenceEstimate>> {
        let h = self.hits.density_many(points)?;
        let hs = self.hits_sq.density_many(points)?;
        let l = self.looks.density_many(points)?;
        let ls = self.looks_sq.density_many(points)?;
        Ok((0..points.len())
            .map(|i| self.combine([h[i], hs[i], l[i], ls[i]]))
            .collect())
    }

    /// The four sums at `points` (finite) from `snapshots` of the four KDEs (`None`: a KDE of
    /// an empty store, 0 everywhere), combined.
    fn at_many_from(
        &self,
        snapshots: &[Option<KdeSnapshot<'a>>; 4],
        points: &[Point2],
    ) -> Vec<PresenceEstimate> {
        let sums = snapshots.each_ref().map(|s| match s {
            Some(s) => s.densities_par(points),
            None => vec![0.0; points.len()],
        });
        (0..points.len())
            .map(|i| self.combine([sums[0][i], sums[1][i], sums[2][i], sums[3][i]]))
            .collect()
    }

    /// `layer` at every cell centre of `spec`. `O(W H k)` time; the cell centres and
    /// estimates are worked out a block of rows at a time (about 2^18 cells, 20 MiB of
    /// estimates) from one snapshot of each store, so the memory beyond the result is bounded
    /// whatever the grid's size. The values are those of [`PresenceMap::at_many`] over all the
    /// centres, bit for bit.
    pub fn grid(&self, layer: Layer, spec: &GridSpec) -> Result<LayerGrid> {
        // A tiny grid (one block) is one `at_many` call, as a batch of its centres.
        let snapshots = (spec.len() >= crate::kde::SNAPSHOT_MIN_QUERIES).then(|| {
            [&self.hits, &self.hits_sq, &self.looks, &self.looks_sq]
                .map(|k| (!k.store().is_empty()).then(|| KdeSnapshot::new(*k)))
        });
        let mut known: Vec<bool> = Vec::with_capacity(spec.len());
        let mut values: Vec<f64> = Vec::with_capacity(spec.len());
        crate::kde::for_each_row_block(spec, |centres| {
            let estimates = match &snapshots {
                Some(s) => self.at_many_from(s, centres),
                None => self.at_many(centres)?,
            };
            for e in estimates {
                let v = e.layer(layer);
                known.push(v.is_some());
                values.push(v.unwrap_or(0.0));
            }
            Ok(())
        })?;
        Ok(LayerGrid {
            values: DensityGrid::from_values(*spec, values)?,
            known,
            layer,
        })
    }

    /// Turns the four windowed densities (hits and looks at `H` and `H / sqrt 2`) into sums of
    /// kernels and then into the estimate.
    fn combine(&self, [fh, fhs, fl, fls]: [f64; 4]) -> PresenceEstimate {
        let bw = self.hits.bandwidth();
        let phi0 = bw.peak_density();
        let phi0_sq = self.hits_sq.bandwidth().peak_density();
        // Kde::density = phi0 / N * sum k, so sum k = density * N / phi0.
        let s_h = fh * self.n_h / phi0;
        let q_h = fhs * self.n_h / phi0_sq;
        let s_l = fl * self.n_l / phi0;
        let q_l = fls * self.n_l / phi0_sq;
        let spacing = self.config.spacing_m();
        let ell = self.params.look_length_m;
        let hits_per_m2 = if self.p_h > 0.0 {
            phi0 * s_h / self.p_h
        } else {
            0.0
        };
        let looks_per_m2 = if self.p_l > 0.0 {
            phi0 * s_l / self.p_l
        } else {
            0.0
        };
        let beam = spacing * looks_per_m2;
        // Per stored item: a = l / p_h for a hit, c = s / p_l for a look.
        let a = ell / self.p_h;
        let c = spacing / self.p_l;
        let (big_a, big_b) = (a * s_h, c * s_l);
        let total = big_a + big_b;
        let (presence_raw, presence_se, n_eff) = if total > 0.0 && total.is_finite() {
            let var = (big_b * big_b * a * a * q_h + big_a * big_a * c * c * q_l) / total.powi(4);
            let denom = a * a * q_h + c * c * q_l;
            let n_eff = if denom > 0.0 {
                total * total / denom
            } else {
                0.0
            };
            (big_a / total, var.sqrt(), n_eff)
        } else {
            (f64::NAN, f64::NAN, 0.0)
        };
        let confidence = s_h + s_l;
        PresenceEstimate {
            hit_density_per_m2: fh,
            hits_per_m2,
            looks_per_m2,
            beam_m_per_m2: beam,
            effort_m_s_per_m2: beam * self.config.scan_period_s(),
            presence_raw,
            presence_se,
            confidence,
            n_eff,
            known: confidence >= self.params.min_looks && presence_raw.is_finite(),
        }
    }
}
