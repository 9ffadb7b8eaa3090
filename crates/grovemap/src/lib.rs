//! # grovemap
//!
//! Bounded-memory probabilistic maps of out-of-structure objects (weeds, workers, machines,
//! fallen branches) in orchards and groves, after *Bounded memory probabilistic mapping of
//! out-of-structure objects in fruit crops environments* (Computers and Electronics in
//! Agriculture, 2018).
//!
//! The core library is pure: no files, clocks or terminals, and every random choice comes from
//! a seeded, portable generator ([`Xoshiro256PlusPlus`], whose state can be saved).
//!
//! - [`ObservationStore`]: the bounded point store kept by the paper's recursive
//!   acceptance-rejection subsampling (Section 3, Algorithm 1), with a forgetting factor,
//!   an unbounded mode and merging; it is also the spatial index (a uniform grid of cells:
//!   one sorted vector up to a quota of 16,384, a bucket per cell beyond).
//! - [`Kde`]: the Gaussian kernel density estimate of eq. (2) at any point, and the
//!   probability of an object inside a rectangle, over the index window that matters.
//! - [`ObjectMap`]: the two together, the façade most callers use.
//! - [`effort`]: beyond the paper, a second bounded store of "looks" (the free part of every
//!   beam) and the [`effort::PresenceMap`] that reads both: effort density, presence
//!   probability and confidence, with unknown places told apart from free ones.
//! - [`nav`]: the controllers of Fig. 4 (path following, impedance obstacle avoidance,
//!   Algorithm 2's collision probability, the fusion of eq. 3) in [`nav::CautiousController`].
//!
//! ```
//! use grovemap::{Bandwidth, BandwidthChoice, ObjectMap, Observation, ObservationStore, Point2};
//! let store = ObservationStore::builder().quota(10_000).seed(42).build()?;
//! let mut map = ObjectMap::new(store, BandwidthChoice::Fixed(Bandwidth::isotropic(0.3)?));
//! // One laser scan's out-of-structure hits at t = 0.1 s: a worker near (12, 3).
//! let hits: Vec<_> = (0..40)
//!     .map(|i| Observation::new(12.0 + 0.01 * i as f64, 3.0, 0.1))
//!     .collect();
//! let report = map.insert_batch(&hits);
//! assert_eq!(report.stored, 40);
//! println!("density at the worker: {:.2} per m^2", map.density_at(Point2::new(12.2, 3.0))?);
//! # Ok::<(), grovemap::Error>(())
//! ```

pub mod effort;
mod error;
pub mod grove;
mod index;
pub mod kde;
mod map;
mod math;
pub mod nav;
mod rng;
pub mod scan;
pub mod slam;
pub mod store;

pub use error::{Error, Result};
pub use grove::{
    FittedGrid, GridFitConfig, GridPlace, Grove, GroveLayout, NearestTree, NoGrid, RegularGrove,
    TreeDistance, TreeId, TreeList, fit_grid,
};
pub use kde::{Accuracy, Bandwidth, BandwidthRule, Kde};
pub use map::{BandwidthChoice, ObjectMap};
pub use math::Pose2;
pub use math::{Point2, Real, Rect, Vector2, wrap_angle};
/// The `rand` grovemap's API is written against (the navigation's `rng: &mut impl
/// rand::Rng`, [`Xoshiro256PlusPlus`]'s `SeedableRng`): use `grovemap::rand::SeedableRng` to
/// seed it, so that a crate on another major version of `rand` can still call grovemap.
///
/// ```
/// use grovemap::rand::SeedableRng as _;
/// let mut rng = grovemap::Xoshiro256PlusPlus::seed_from_u64(7);
/// let _: f64 = grovemap::rand::RngExt::random(&mut rng);
/// ```
pub use rand;
pub use rng::Xoshiro256PlusPlus;
pub use scan::{
    BeamPoint, BearingConvention, ClassifiedScan, DropCounts, DropReason, ObjectClassifier,
    ScanGeometry, ScanPoints, TreeObservation,
};
pub use store::{
    BatchReport, IndexLayout, InvalidObservation, MergeReport, Observation, ObservationStore,
    Policy, Quota, StoreBuilder, StoreSnapshot, Tag,
};

/// The README's examples, compiled and run as doc tests.
#[doc = include_str!("../../../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;
