//! The façade most callers use: a bounded store with the KDE that reads it.

use crate::effort::{Looks, PresenceMap, PresenceParams};
use crate::error::{Error, Result};
use crate::grove::Grove;
use crate::kde::{Accuracy, Bandwidth, BandwidthRule, GridSpec, Kde};
use crate::math::{Point2, Rect};
use crate::scan::ObjectClassifier;
use crate::store::{BatchReport, Observation, ObservationStore};

/// Where an [`ObjectMap`] takes its bandwidth from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BandwidthChoice {
    /// A fixed bandwidth (the paper's "precalculated optimal values").
    Fixed(Bandwidth),
    /// A rule of thumb applied to the observations stored at query time.
    Rule(BandwidthRule),
}

/// A probabilistic map of out-of-structure objects: the bounded store of Section 3 read by the
/// KDE of Section 2.
///
/// ```
/// use grovemap::{Bandwidth, BandwidthChoice, ObjectMap, Observation, ObservationStore, Point2, Rect};
/// let store = ObservationStore::builder().quota(1000).seed(7).build()?;
/// let mut map = ObjectMap::new(store, BandwidthChoice::Fixed(Bandwidth::isotropic(0.3)?));
/// let batch: Vec<_> = (0..200).map(|i| Observation::new(5.0 + 0.01 * i as f64, 2.0, 0.0)).collect();
/// map.insert_batch(&batch);
/// let near = map.density_at(Point2::new(6.0, 2.0))?;
/// let far = map.density_at(Point2::new(30.0, 20.0))?;
/// assert!(near > 0.1 && far < 1e-12);
/// let area = Rect::new(Point2::new(4.0, 0.0), Point2::new(8.0, 4.0)).unwrap();
/// assert!(map.probability_in(&area)? > 0.99);
/// # Ok::<(), grovemap::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct ObjectMap {
    store: ObservationStore,
    bandwidth: BandwidthChoice,
    accuracy: Accuracy,
    grove: Option<Grove>,
    classifier: Option<ObjectClassifier>,
    grid: Option<GridSpec>,
    looks: Option<Looks>,
}

impl ObjectMap {
    /// A map over `store` with the given bandwidth choice and the default accuracy.
    pub fn new(store: ObservationStore, bandwidth: BandwidthChoice) -> Self {
        Self {
            store,
            bandwidth,
            accuracy: Accuracy::default(),
            grove: None,
            classifier: None,
            grid: None,
            looks: None,
        }
    }

    /// The same map with a default grid for whole-map reconstructions (pictures, exports):
    /// the area and cell size its user chose, kept with the map so that every later picture
    /// of it covers the same cells.
    pub fn with_grid(mut self, grid: GridSpec) -> Self {
        self.grid = Some(grid);
        self
    }

    /// Sets or clears the default grid (see [`ObjectMap::with_grid`]).
    pub fn set_grid(&mut self, grid: Option<GridSpec>) {
        self.grid = grid;
    }

    /// The default grid for whole-map reconstructions, if one was chosen.
    pub fn grid(&self) -> Option<&GridSpec> {
        self.grid.as_ref()
    }

    /// The same map with another bandwidth choice.
    pub fn with_bandwidth(mut self, bandwidth: BandwidthChoice) -> Self {
        self.bandwidth = bandwidth;
        self
    }

    /// The same map with the grove its observations were classified against (kept with the
    /// map, for pictures and for classifying later logs).
    pub fn with_grove(mut self, grove: Grove) -> Self {
        self.grove = Some(grove);
        self
    }

    /// Sets or clears the grove.
    pub fn set_grove(&mut self, grove: Option<Grove>) {
        self.grove = grove;
    }

    /// The grove, when the map has one.
    pub fn grove(&self) -> Option<&Grove> {
        self.grove.as_ref()
    }

    /// The same map with the classifier its observations were sorted with (its `delta`: a
    /// hit within the trunk radius plus `delta` of a tree of [`ObjectMap::grove`] was
    /// structure and not stored; and the tag it gave the rest). Kept with the map so that
    /// later logs appended to it are classified the same way.
    ///
    /// ```
    /// use grovemap::{BandwidthChoice, BandwidthRule, ObjectClassifier, ObjectMap, ObservationStore};
    /// let store = ObservationStore::builder().quota(10).seed(1).build()?;
    /// let map = ObjectMap::new(store, BandwidthChoice::Rule(BandwidthRule::Scott))
    ///     .with_classifier(ObjectClassifier::new(0.3)?);
    /// assert_eq!(map.classifier().map(|c| c.delta_m()), Some(0.3));
    /// # Ok::<(), grovemap::Error>(())
    /// ```
    pub fn with_classifier(mut self, classifier: ObjectClassifier) -> Self {
        self.classifier = Some(classifier);
        self
    }

    /// Sets or clears the classifier (see [`ObjectMap::with_classifier`]).
    pub fn set_classifier(&mut self, classifier: Option<ObjectClassifier>) {
        self.classifier = classifier;
    }

    /// The classifier the observations were sorted with, when it is known.
    pub fn classifier(&self) -> Option<ObjectClassifier> {
        self.classifier
    }

    /// The same map with a store of observation effort ([`crate::effort`]): the looks along
    /// the free part of the beams, kept beside the hits.
    pub fn with_looks(mut self, looks: Looks) -> Self {
        self.looks = Some(looks);
        self
    }

    /// Sets or clears the store of looks.
    pub fn set_looks(&mut self, looks: Option<Looks>) {
        self.looks = looks;
    }

    /// The store of looks, when the map records effort.
    pub fn looks(&self) -> Option<&Looks> {
        self.looks.as_ref()
    }

    /// The store of looks, mutably (to record a scan's looks).
    pub fn looks_mut(&mut self) -> Option<&mut Looks> {
        self.looks.as_mut()
    }

    /// The hits and the looks read together with the map's bandwidth and accuracy: effort,
    /// presence probability and confidence ([`PresenceMap`]).
    ///
    /// Errors: [`Error::NoLooks`] when the map records no effort; as [`ObjectMap::bandwidth`].
    pub fn presence(&self, params: PresenceParams) -> Result<PresenceMap<'_>> {
        let looks = self.looks.as_ref().ok_or(Error::NoLooks)?;
        Ok(PresenceMap::new(
            &self.store,
            looks,
            self.bandwidth()?,
            self.accuracy,
            params,
        ))
    }

    /// The same map with another truncation accuracy.
    pub fn with_accuracy(mut self, accuracy: Accuracy) -> Self {
        self.accuracy = accuracy;
        self
    }

    /// Where the bandwidth comes from (as given to [`ObjectMap::new`]).
    pub fn bandwidth_choice(&self) -> BandwidthChoice {
        self.bandwidth
    }

    /// The truncation accuracy of the map's queries.
    pub fn accuracy(&self) -> Accuracy {
        self.accuracy
    }

    /// The store.
    pub fn store(&self) -> &ObservationStore {
        &self.store
    }

    /// The store, mutably (to merge another store into it, say).
    pub fn store_mut(&mut self) -> &mut ObservationStore {
        &mut self.store
    }

    /// Offers one sampling period's observations to the store (Algorithm 1).
    pub fn insert_batch(&mut self, batch: &[Observation]) -> BatchReport {
        self.store.insert_batch(batch)
    }

    /// The bandwidth queries use now.
    ///
    /// Errors: a rule cannot be applied to the stored observations (too few, zero spread).
    pub fn bandwidth(&self) -> Result<Bandwidth> {
        match self.bandwidth {
            BandwidthChoice::Fixed(b) => Ok(b),
            BandwidthChoice::Rule(rule) => rule.select(&self.store),
        }
    }

    /// The KDE over the current observations.
    pub fn kde(&self) -> Result<Kde<'_>> {
        Ok(Kde::with_accuracy(
            &self.store,
            self.bandwidth()?,
            self.accuracy,
        ))
    }

    /// The density of out-of-structure objects at `p`, 1/m^2 ([`Kde::density`]).
    pub fn density_at(&self, p: Point2) -> Result<f64> {
        self.kde()?.density(p)
    }

    /// The share of the map's probability mass inside `rect` ([`Kde::probability_in`]: a
    /// share of all the observations, not the chance that some object is there).
    pub fn probability_in(&self, rect: &Rect) -> Result<f64> {
        Ok(self.kde()?.probability_in(rect))
    }
}
