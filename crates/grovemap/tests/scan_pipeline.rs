//! A synthetic scan of a small grove goes through the whole pipeline: world points, tree versus
//! out-of-structure classification (paper, Section 4), drop counting, and the store.

// The scene helpers are test code too: a panic there is the failure report.
#![allow(clippy::unwrap_used)]

use std::f64::consts::FRAC_PI_2;

use grovemap::{
    BearingConvention, ClassifiedScan, GroveLayout, NearestTree, ObjectClassifier,
    ObservationStore, Point2, Pose2, RegularGrove, ScanGeometry, Tag, TreeId, TreeList, Vector2,
};

const TRUNK_RADIUS_M: f64 = 0.15;
const HEADING_RAD: f64 = 0.3;

/// 3 rows x 4 trees of the paper's 6 m x 4 m grid, turned by 0.3 rad, tree (1, 2) missing and
/// tree (0, 1) surveyed 0.12 m off its nominal place.
fn grove() -> RegularGrove {
    let layout = GroveLayout {
        origin: Point2::new(10.0, 5.0),
        heading_rad: HEADING_RAD,
        trunk_radius_m: TRUNK_RADIUS_M,
        ..GroveLayout::paper(3, 4)
    };
    let mut g = RegularGrove::new(layout)
        .unwrap()
        .with_missing(&[(1, 2)])
        .unwrap();
    let id = g.id(0, 1).unwrap();
    g.set_correction(id, Vector2::new(0.1, -0.066)).unwrap();
    g
}

/// A point given in the grid frame (along the rows, across them), in the world.
fn grid_point(g: &RegularGrove, along_m: f64, across_m: f64) -> Point2 {
    let (s, c) = HEADING_RAD.sin_cos();
    g.layout().origin + Vector2::new(c * along_m - s * across_m, s * along_m + c * across_m)
}

/// The beam (ROS angle in the sensor frame) and range that hit world point `q` from `sensor`.
fn aim(sensor: Pose2, q: Point2) -> (f64, f64) {
    let local = sensor.inverse_transform_point(q);
    (local.y.atan2(local.x), local.coords.norm())
}

struct Scene {
    grove: RegularGrove,
    pose: Pose2,
    mount: Pose2,
    angles_rad: Vec<f64>,
    ranges_m: Vec<f32>,
    /// (beam, tree) of the trunk hits.
    trunk_beams: Vec<(u32, TreeId)>,
    /// (beam, world point) of the off-grove hits.
    object_beams: Vec<(u32, Point2)>,
}

fn scene() -> Scene {
    let grove = grove();
    // In the alley between rows 0 and 1, 6 m along, facing along the rows plus 0.1 rad.
    let p = grid_point(&grove, 6.0, 3.0);
    let pose = Pose2::new(p.x, p.y, HEADING_RAD + 0.1);
    let mount = Pose2::new(0.25, 0.05, 0.02);
    let sensor = pose.compose(&mount);
    let mut s = Scene {
        grove,
        pose,
        mount,
        angles_rad: Vec::new(),
        ranges_m: Vec::new(),
        trunk_beams: Vec::new(),
        object_beams: Vec::new(),
    };
    // Trunk hits: the bark point facing the sensor.
    for (row, tree) in [(0, 1), (1, 1), (0, 2), (1, 3), (0, 3)] {
        let id = s.grove.id(row, tree).unwrap();
        let c = s.grove.tree_position(id).unwrap();
        let q = c - (c - sensor.position()).normalize() * TRUNK_RADIUS_M;
        let (a, r) = aim(sensor, q);
        s.trunk_beams.push((s.angles_rad.len() as u32, id));
        s.angles_rad.push(a);
        s.ranges_m.push(r as f32);
    }
    // Off-grove objects: a worker in the alley ahead, a weed where the missing tree (1, 2)
    // would stand, and a machine outside the grove behind the robot.
    for q in [
        grid_point(&s.grove, 10.0, 3.2),
        grid_point(&s.grove, 8.0, 6.0),
        grid_point(&s.grove, -3.0, 2.0),
    ] {
        let (a, r) = aim(sensor, q);
        s.object_beams.push((s.angles_rad.len() as u32, q));
        s.angles_rad.push(a);
        s.ranges_m.push(r as f32);
    }
    // Invalid returns, one or two per reason, on beams pointing anywhere.
    for r in [
        f32::NAN,
        f32::NAN,
        f32::INFINITY,
        0.0,
        0.01,
        -1.0,
        30.0,
        31.5,
    ] {
        s.angles_rad.push(-1.0 + 0.1 * s.angles_rad.len() as f64);
        s.ranges_m.push(r);
    }
    s
}

fn check(s: &Scene, out: &ClassifiedScan, stamp_s: f64) {
    let trees: Vec<(u32, TreeId)> = out.trees().iter().map(|t| (t.beam, t.tree)).collect();
    assert_eq!(trees, s.trunk_beams);
    for t in out.trees() {
        // The bark is one trunk radius from the centre (up to the f32 ranges).
        assert!((t.distance_m - TRUNK_RADIUS_M).abs() < 1e-5, "{t:?}");
    }
    assert_eq!(out.objects().len(), s.object_beams.len());
    for ((o, &beam), &(want_beam, q)) in out
        .objects()
        .iter()
        .zip(out.object_beams())
        .zip(&s.object_beams)
    {
        assert_eq!(beam, want_beam);
        assert!((o.position - q).norm() < 1e-5, "{o:?} vs {q}");
        assert_eq!((o.time_s, o.tag), (stamp_s, Tag(2)));
    }
    let d = out.dropped();
    assert_eq!(
        (d.nan, d.infinite, d.zero, d.below_min, d.at_or_above_max),
        (2, 1, 1, 2, 2)
    );
    assert_eq!(
        d.total() + out.trees().len() + out.objects().len(),
        s.ranges_m.len()
    );
}

#[test]
fn trunks_objects_and_invalid_returns_are_told_apart() {
    let s = scene();
    let geometry =
        ScanGeometry::from_bearings(BearingConvention::Ros, &s.angles_rad, 0.05, 30.0, s.mount)
            .unwrap();
    let classifier = ObjectClassifier::new(0.3).unwrap().with_tag(Tag(2));
    let mut out = ClassifiedScan::default();
    classifier
        .classify_into(&geometry, &s.ranges_m, 42.0, s.pose, &s.grove, &mut out)
        .unwrap();
    check(&s, &out, 42.0);

    // The out-of-structure observations go straight into the store.
    let mut store = ObservationStore::builder()
        .quota(100)
        .seed(3)
        .build()
        .unwrap();
    let report = store.insert_batch(out.objects());
    assert_eq!((report.stored, report.invalid), (3, 0));

    // The same scan in the paper's bearing convention (0 = right, pi = left) is the same.
    let paper: Vec<f64> = s.angles_rad.iter().map(|a| a + FRAC_PI_2).collect();
    let geometry =
        ScanGeometry::from_bearings(BearingConvention::Paper, &paper, 0.05, 30.0, s.mount).unwrap();
    let mut again = ClassifiedScan::default();
    classifier
        .classify_into(&geometry, &s.ranges_m, 42.0, s.pose, &s.grove, &mut again)
        .unwrap();
    check(&s, &again, 42.0);

    // And the same grove given as a list of trees classifies the same way.
    let ids: Vec<TreeId> = (0..s.grove.place_count() as u32)
        .map(TreeId)
        .filter(|&id| s.grove.is_present(id))
        .collect();
    let list = TreeList::new(
        ids.iter()
            .map(|&id| s.grove.tree_position(id).unwrap())
            .collect(),
        TRUNK_RADIUS_M,
    )
    .unwrap();
    let mut from_list = ClassifiedScan::default();
    classifier
        .classify_into(&geometry, &s.ranges_m, 42.0, s.pose, &list, &mut from_list)
        .unwrap();
    let mapped: Vec<(u32, TreeId)> = from_list
        .trees()
        .iter()
        .map(|t| (t.beam, ids[t.tree.0 as usize]))
        .collect();
    assert_eq!(mapped, s.trunk_beams);
    assert_eq!(from_list.objects(), out.objects());
}

#[test]
fn wrong_scan_metadata_is_a_typed_error() {
    let s = scene();
    let geometry =
        ScanGeometry::from_bearings(BearingConvention::Ros, &s.angles_rad, 0.05, 30.0, s.mount)
            .unwrap();
    let classifier = ObjectClassifier::new(0.3).unwrap();
    let mut out = ClassifiedScan::default();
    let short = &s.ranges_m[..s.ranges_m.len() - 1];
    assert!(matches!(
        classifier.classify_into(&geometry, short, 0.0, s.pose, &s.grove, &mut out),
        Err(grovemap::Error::LengthMismatch {
            what: "scan ranges",
            ..
        })
    ));
    assert!(matches!(
        classifier.classify_into::<f32, _>(&geometry, &[], 0.0, s.pose, &s.grove, &mut out),
        Err(grovemap::Error::Empty { .. })
    ));
    assert!(matches!(
        ScanGeometry::ros_uniform(-1.0, f64::NAN, 10, 0.05, 30.0, s.mount),
        Err(grovemap::Error::InvalidParameter {
            name: "angle_increment_rad",
            ..
        })
    ));
    assert!(matches!(
        ScanGeometry::ros_uniform(-1.0, 0.0, 10, 0.05, 30.0, s.mount),
        Err(grovemap::Error::InvalidParameter {
            name: "angle_increment_rad",
            ..
        })
    ));
    // The nearest-tree answer for the empty place is a neighbour 4 m away, as expected.
    let missing = grid_point(&s.grove, 8.0, 6.0);
    let near = s.grove.nearest_tree(missing).unwrap();
    assert!((near.distance_m - 4.0).abs() < 1e-9);
}
