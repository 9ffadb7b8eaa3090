//! Object classification (paper, Section 4 and Fig. 4): each world point of a scan is a tree
//! observation if it is within `delta` of the grove's trees, else an out-of-structure one.

use super::gate::DropCounts;
use super::geometry::ScanGeometry;
use crate::error::{Result, finite, positive};
use crate::grove::{NearestTree, TreeDistance, TreeId};
use crate::math::{Point2, Pose2, Real};
use crate::store::{Observation, Tag};

/// One return classified as a tree: kept for the SLAM block of Fig. 4 (`z_t^a`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TreeObservation {
    /// The tree the return is attributed to (the nearest one).
    pub tree: TreeId,
    /// Index of the beam in the scan.
    pub beam: u32,
    /// The measured range, metres.
    pub range_m: Real,
    /// The hit point in the world frame, metres.
    pub p_world: Point2,
    /// Distance from the hit point to the tree's trunk centre, metres.
    pub distance_m: Real,
}

/// The result of classifying one scan: a reusable output buffer for
/// [`ObjectClassifier::classify_into`].
///
/// The out-of-structure observations (`z_t^e`) are ready for
/// [`ObservationStore::insert_batch`](crate::ObservationStore::insert_batch); their beam
/// indices are kept alongside, in the same order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ClassifiedScan {
    trees: Vec<TreeObservation>,
    objects: Vec<Observation>,
    object_beams: Vec<u32>,
    dropped: DropCounts,
}

impl ClassifiedScan {
    /// An empty buffer with room for `beams` returns of each kind.
    pub fn with_capacity(beams: usize) -> Self {
        Self {
            trees: Vec::with_capacity(beams),
            objects: Vec::with_capacity(beams),
            object_beams: Vec::with_capacity(beams),
            dropped: DropCounts::default(),
        }
    }

    /// The returns classified as trees, in beam order.
    pub fn trees(&self) -> &[TreeObservation] {
        &self.trees
    }

    /// The out-of-structure observations, in beam order, stamped with the scan's time and the
    /// classifier's tag.
    pub fn objects(&self) -> &[Observation] {
        &self.objects
    }

    /// The beam index of each of [`ClassifiedScan::objects`].
    pub fn object_beams(&self) -> &[u32] {
        &self.object_beams
    }

    /// The dropped (invalid) returns, per reason.
    pub fn dropped(&self) -> &DropCounts {
        &self.dropped
    }

    /// Empties the buffer, keeping its capacity.
    pub fn clear(&mut self) {
        self.trees.clear();
        self.objects.clear();
        self.object_beams.clear();
        self.dropped = DropCounts::default();
    }
}

/// The paper's object classification (Section 4, Fig. 4): a world point `p` is a tree
/// observation if its distance to the grove is less than `delta`, else an out-of-structure
/// observation.
///
/// The distance to a tree is measured from its trunk surface: `p` is attributed to tree `j`
/// when `|p - m_j| - r < delta` for the nearest trunk centre `m_j` and the grove's trunk
/// radius `r` (points inside a trunk count as tree hits). With point trunks (`r = 0`) this is
/// the paper's distance to the regular grid. The paper uses `delta = 0.5 m` (weeds, Section
/// 6.1) and `0.3 m` (workers, Section 6.2).
///
/// ```
/// use grovemap::{NearestTree, ObjectClassifier, Point2, Tag, TreeList};
/// let grove = TreeList::new(vec![Point2::new(0.0, 0.0)], 0.2)?;
/// let classifier = ObjectClassifier::new(0.3)?.with_tag(Tag(7));
/// assert!(classifier.classify_point(&grove, Point2::new(0.45, 0.0)).is_some()); // 0.25 m off the bark
/// assert!(classifier.classify_point(&grove, Point2::new(0.55, 0.0)).is_none());
/// # Ok::<(), grovemap::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObjectClassifier {
    delta_m: Real,
    tag: Tag,
}

impl ObjectClassifier {
    /// A classifier with threshold `delta_m` and tag 0 for the out-of-structure observations.
    ///
    /// Errors: [`crate::Error::InvalidParameter`] unless `delta_m` is positive and finite.
    pub fn new(delta_m: Real) -> Result<Self> {
        Ok(Self {
            delta_m: positive("delta_m", delta_m)?,
            tag: Tag::default(),
        })
    }

    /// The same classifier, tagging out-of-structure observations with `tag`.
    pub fn with_tag(mut self, tag: Tag) -> Self {
        self.tag = tag;
        self
    }

    /// The threshold `delta`, metres.
    pub fn delta_m(&self) -> Real {
        self.delta_m
    }

    /// The tag given to out-of-structure observations.
    pub fn tag(&self) -> Tag {
        self.tag
    }

    /// The tree a world point is attributed to, or `None` if it is out of structure.
    /// One [`NearestTree::nearest_tree_within`] query.
    pub fn classify_point<G: NearestTree + ?Sized>(
        &self,
        grove: &G,
        p_world: Point2,
    ) -> Option<TreeDistance> {
        grove.nearest_tree_within(p_world, grove.trunk_radius_m() + self.delta_m)
    }

    /// Converts a scan to world points and classifies each (the "object classification" block
    /// of Fig. 4), replacing `out`'s contents.
    ///
    /// `ranges_m` has one range per beam of `geometry` (metres, `f32` or `f64`), measured at
    /// time `stamp_s` from robot pose `pose`. Invalid returns are counted per reason in
    /// [`ClassifiedScan::dropped`]; the others become [`TreeObservation`]s or out-of-structure
    /// [`Observation`]s with `time_s = stamp_s`. `O(beams)` with one bounded nearest-tree query
    /// per valid return; no trigonometry per beam and no allocation once `out` has held a scan.
    ///
    /// Errors (nothing is written): as [`ScanGeometry::project_into`], and
    /// [`crate::Error::NonFinite`] for a non-finite stamp.
    pub fn classify_into<R, G>(
        &self,
        geometry: &ScanGeometry,
        ranges_m: &[R],
        stamp_s: Real,
        pose: Pose2,
        grove: &G,
        out: &mut ClassifiedScan,
    ) -> Result<()>
    where
        R: crate::scan::Reading,
        G: NearestTree + ?Sized,
    {
        let radius_m = grove.trunk_radius_m() + self.delta_m;
        self.classify_with(geometry, ranges_m, stamp_s, pose, out, |_, p_world| {
            grove.nearest_tree_within(p_world, radius_m)
        })
    }

    /// [`ObjectClassifier::classify_into`] with the tree test given as `tree_of(beam, p_world)`
    /// (called once per valid return, in beam order): `Some` makes the return a tree hit.
    pub(crate) fn classify_with<R: crate::scan::Reading>(
        &self,
        geometry: &ScanGeometry,
        ranges_m: &[R],
        stamp_s: Real,
        pose: Pose2,
        out: &mut ClassifiedScan,
        mut tree_of: impl FnMut(u32, Point2) -> Option<TreeDistance>,
    ) -> Result<()> {
        finite("scan stamp", stamp_s)?;
        let frame = geometry.frame(ranges_m.len(), pose)?;
        out.clear();
        let tag = self.tag;
        let ClassifiedScan {
            trees,
            objects,
            object_beams,
            dropped,
        } = out;
        geometry.for_each_valid(
            ranges_m,
            &frame,
            dropped,
            |beam, range_m, p_world| match tree_of(beam, p_world) {
                Some(hit) => trees.push(TreeObservation {
                    tree: hit.id,
                    beam,
                    range_m,
                    p_world,
                    distance_m: hit.distance_m,
                }),
                None => {
                    objects.push(Observation {
                        position: p_world,
                        time_s: stamp_s,
                        tag,
                    });
                    object_beams.push(beam);
                }
            },
        );
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::Error;
    use crate::grove::{GroveLayout, RegularGrove, TreeList};

    #[test]
    fn trunk_radius_plus_delta_is_the_threshold() {
        let grove = TreeList::new(vec![Point2::new(0.0, 0.0)], 0.2).unwrap();
        let c = ObjectClassifier::new(0.3).unwrap();
        assert!(c.classify_point(&grove, Point2::new(0.0, 0.0)).is_some());
        assert!(c.classify_point(&grove, Point2::new(0.0, 0.49)).is_some());
        assert!(c.classify_point(&grove, Point2::new(0.0, 0.51)).is_none());
        assert!(ObjectClassifier::new(0.0).is_err());
        assert!(ObjectClassifier::new(f64::NAN).is_err());
        assert_eq!(c.delta_m(), 0.3);
    }

    #[test]
    fn classify_splits_trees_objects_and_drops() {
        let grove = RegularGrove::new(GroveLayout {
            trunk_radius_m: 0.1,
            ..GroveLayout::paper(2, 3)
        })
        .unwrap();
        // Robot between the rows at x = 4 facing +x; ROS beams right (-90 deg), ahead, left.
        let step = std::f64::consts::FRAC_PI_2;
        let g = ScanGeometry::ros_uniform(-step, step, 3, 0.1, 30.0, Pose2::identity()).unwrap();
        let pose = Pose2::new(4.0, 3.0, 0.0);
        let c = ObjectClassifier::new(0.25).unwrap().with_tag(Tag(3));
        let mut out = ClassifiedScan::with_capacity(3);
        c.classify_into(&g, &[2.9, 2.0, 2.9], 7.5, pose, &grove, &mut out)
            .unwrap();
        let trees: Vec<(TreeId, u32)> = out.trees().iter().map(|t| (t.tree, t.beam)).collect();
        assert_eq!(trees, vec![(TreeId(1), 0), (TreeId(4), 2)]);
        assert!((out.trees()[0].distance_m - 0.1).abs() < 1e-12);
        assert_eq!(
            out.objects(),
            &[Observation::new(6.0, 3.0, 7.5).with_tag(Tag(3))]
        );
        assert_eq!(out.object_beams(), &[1]);
        assert_eq!(out.dropped().total(), 0);

        // The threshold of a scan is the trunk radius plus delta from the centre (0.35 m): a
        // hit 0.3 m from the centre of tree (4, 0) (0.2 m off the bark) is a tree, one 0.4 m
        // from tree (4, 6) is an object, as `classify_point` has it.
        c.classify_into(&g, &[2.7, 2.0, 2.6], 7.5, pose, &grove, &mut out)
            .unwrap();
        let trees: Vec<(TreeId, u32)> = out.trees().iter().map(|t| (t.tree, t.beam)).collect();
        assert_eq!(trees, vec![(TreeId(1), 0)]);
        assert!((out.trees()[0].distance_m - 0.3).abs() < 1e-9);
        assert_eq!(out.object_beams(), &[1, 2]);
        assert!((out.objects()[1].position - Point2::new(4.0, 5.6)).norm() < 1e-9);

        // A scan of invalid returns only, through a trait object.
        let dyn_grove: &dyn NearestTree = &grove;
        c.classify_into(&g, &[f32::NAN, 0.0, 99.0], 8.0, pose, dyn_grove, &mut out)
            .unwrap();
        assert!(out.trees().is_empty() && out.objects().is_empty());
        assert_eq!(out.dropped().total(), 3);

        assert!(matches!(
            c.classify_into(&g, &[1.0; 3], f64::NAN, pose, &grove, &mut out),
            Err(Error::NonFinite {
                what: "scan stamp",
                ..
            })
        ));
        assert!(matches!(
            c.classify_into(&g, &[1.0; 2], 0.0, pose, &grove, &mut out),
            Err(Error::LengthMismatch { .. })
        ));
        out.clear();
        assert_eq!(out, ClassifiedScan::default());
    }
}
