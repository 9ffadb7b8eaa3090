//! Laser geometry: ranges and bearings to world points, validity gating, and the paper's
//! object classification (Section 4 and the "object classification" block of Fig. 4).
//!
//! A [`ScanGeometry`] is built once per sensor (beam directions, range limits, mounting) and
//! holds the beams' unit vectors in the robot frame, so converting a scan costs one `sin_cos`
//! for the robot heading and a few multiplications per beam, whatever the beam count. The hot
//! paths fill caller-owned buffers ([`ScanPoints`], [`ClassifiedScan`]) and do not allocate
//! once those have grown to a scan's size.
//!
//! Invalid returns are dropped and counted per [`DropReason`], never stored; scan metadata that
//! cannot be right is an [`Error`](crate::Error).
//!
//! ```
//! use grovemap::{
//!     ClassifiedScan, GroveLayout, ObjectClassifier, ObservationStore, Pose2, RegularGrove,
//!     ScanGeometry,
//! };
//! let grove = RegularGrove::new(GroveLayout { trunk_radius_m: 0.15, ..GroveLayout::paper(4, 10) })?;
//! // A 3-beam scanner in the paper's convention (0 = right, pi/2 = ahead, pi = left).
//! let geometry = ScanGeometry::paper_uniform(0.0, std::f64::consts::FRAC_PI_2, 3, 0.05, 30.0, Pose2::identity())?;
//! let classifier = ObjectClassifier::new(0.3)?;
//! let mut out = ClassifiedScan::default();
//! // Robot in the alley between rows 0 and 1, at x = 4 m, facing along the rows (+x).
//! let pose = Pose2::new(4.0, 3.0, 0.0);
//! // Right: the trunk of tree 1 of row 0 (surface 2.85 m away); ahead: something at 1 m;
//! // left: nothing within range (a NaN return).
//! classifier.classify_into(&geometry, &[2.85f32, 1.0, f32::NAN], 12.5, pose, &grove, &mut out)?;
//! assert_eq!(out.trees().len(), 1);
//! assert_eq!(out.objects().len(), 1);
//! assert_eq!(out.dropped().nan, 1);
//! let mut store = ObservationStore::builder().quota(1000).build()?;
//! store.insert_batch(out.objects());
//! # Ok::<(), grovemap::Error>(())
//! ```

mod classify;
mod gate;
mod geometry;

pub use classify::{ClassifiedScan, ObjectClassifier, TreeObservation};
pub(crate) use gate::gate;
pub use gate::{DropCounts, DropReason, Reading};
pub use geometry::{BearingConvention, MAX_BEAM_ANGLE_RAD, ScanGeometry};

use crate::math::{Point2, Real};

/// One valid return of a scan, in the world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeamPoint {
    /// Index of the beam in the scan (0-based, the order of the ranges).
    pub beam: u32,
    /// The measured range, metres.
    pub range_m: Real,
    /// The hit point in the world frame, metres.
    pub p_world: Point2,
}

/// The world points of one scan and the count of dropped returns: a reusable output buffer
/// for [`ScanGeometry::project_into`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ScanPoints {
    points: Vec<BeamPoint>,
    dropped: DropCounts,
}

impl ScanPoints {
    /// An empty buffer with room for `beams` points.
    pub fn with_capacity(beams: usize) -> Self {
        Self {
            points: Vec::with_capacity(beams),
            dropped: DropCounts::default(),
        }
    }

    /// The valid returns, in beam order.
    pub fn points(&self) -> &[BeamPoint] {
        &self.points
    }

    /// The dropped returns, per reason.
    pub fn dropped(&self) -> &DropCounts {
        &self.dropped
    }

    /// Empties the buffer, keeping its capacity.
    pub fn clear(&mut self) {
        self.points.clear();
        self.dropped = DropCounts::default();
    }
}
