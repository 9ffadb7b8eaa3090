//! One 1081-beam scan converted to world points and classified against the paper's
//! 6 m x 4 m grove (Section 4, Fig. 2): the per-scan cost of the "object classification"
//! block of Fig. 4.

use std::f64::consts::PI;

use grovemap::{
    ClassifiedScan, GroveLayout, NearestTree, ObjectClassifier, Point2, Pose2, RegularGrove,
    ScanGeometry, ScanPoints, TreeList,
};

fn main() {
    divan::main();
}

const BEAMS: usize = 1081;
const RANGE_MAX_M: f64 = 30.0;
const TRUNK_RADIUS_M: f64 = 0.15;

/// A 20 x 50 paper grove, a Hokuyo-like scanner (270 degrees, 0.25 degree steps, 30 m) in the
/// alley between rows 4 and 5, and the scan it sees: trunks, two workers, max-range returns
/// (353 trunk returns, 29 worker returns, 699 beams with nothing within 30 m).
struct Fixture {
    grove: RegularGrove,
    list: TreeList,
    geometry: ScanGeometry,
    classifier: ObjectClassifier,
    pose: Pose2,
    ranges_m: Vec<f32>,
}

fn fixture() -> grovemap::Result<Fixture> {
    let grove = RegularGrove::new(GroveLayout {
        trunk_radius_m: TRUNK_RADIUS_M,
        heading_rad: 0.2,
        origin: Point2::new(100.0, -40.0),
        ..GroveLayout::paper(20, 50)
    })?;
    let trees: Vec<Point2> = (0..grove.place_count() as u32)
        .filter_map(|i| grove.tree_position(grovemap::TreeId(i)))
        .collect();
    let list = TreeList::new(trees.clone(), TRUNK_RADIUS_M)?;
    let mount = Pose2::new(0.3, 0.0, 0.0);
    let geometry = ScanGeometry::ros_uniform(
        -0.75 * PI,
        1.5 * PI / (BEAMS - 1) as f64,
        BEAMS,
        0.05,
        RANGE_MAX_M,
        mount,
    )?;
    // In the alley between rows 4 and 5 (27 m across), 90 m along the rows, slightly turned.
    let along = Point2::new(90.0, 27.0);
    let pose_world = grove.layout().origin
        + grovemap::Vector2::new(
            0.2f64.cos() * along.x - 0.2f64.sin() * along.y,
            0.2f64.sin() * along.x + 0.2f64.cos() * along.y,
        );
    let pose = Pose2::new(pose_world.x, pose_world.y, 0.2 + 0.05);
    let sensor = pose.compose(&mount);
    // Two workers (0.25 m radius) in the alley ahead.
    let mut circles: Vec<(Point2, f64)> = trees.iter().map(|&t| (t, TRUNK_RADIUS_M)).collect();
    circles.push((sensor.transform_point(Point2::new(6.0, 0.8)), 0.25));
    circles.push((sensor.transform_point(Point2::new(12.0, -1.5)), 0.25));
    let ranges_m = (0..BEAMS)
        .map(|i| {
            let a = sensor.theta_rad - 0.75 * PI + i as f64 * 1.5 * PI / (BEAMS - 1) as f64;
            let r = ray_cast(sensor.position(), a, &circles);
            if r < RANGE_MAX_M {
                r as f32
            } else {
                f32::INFINITY
            }
        })
        .collect();
    Ok(Fixture {
        grove,
        list,
        geometry,
        classifier: ObjectClassifier::new(0.3)?,
        pose,
        ranges_m,
    })
}

/// The first hit of a ray with a set of circles (brute force: setup only).
fn ray_cast(o: Point2, a: f64, circles: &[(Point2, f64)]) -> f64 {
    let d = grovemap::Vector2::new(a.cos(), a.sin());
    let mut best = f64::INFINITY;
    for &(c, r) in circles {
        let oc = o - c;
        let b = oc.dot(&d);
        let disc = b * b - (oc.norm_squared() - r * r);
        if disc >= 0.0 {
            let t = -b - disc.sqrt();
            if t > 0.0 && t < best {
                best = t;
            }
        }
    }
    best
}

fn ready() -> Fixture {
    match fixture() {
        Ok(f) => f,
        Err(e) => panic!("bench fixture: {e}"),
    }
}

fn classify_with<G: NearestTree>(bencher: divan::Bencher<'_, '_>, f: &Fixture, grove: &G) {
    let mut out = ClassifiedScan::with_capacity(BEAMS);
    bencher
        .counter(divan::counter::ItemsCount::new(BEAMS))
        .bench_local(|| {
            let r = f.classifier.classify_into(
                &f.geometry,
                divan::black_box(&f.ranges_m),
                1.0,
                divan::black_box(f.pose),
                grove,
                &mut out,
            );
            divan::black_box((r, out.trees().len(), out.objects().len()))
        });
}

/// Convert and classify one scan against the regular grove (the hot path).
#[divan::bench]
fn classify_regular_grove(bencher: divan::Bencher<'_, '_>) {
    let f = ready();
    classify_with(bencher, &f, &f.grove);
}

/// Worst case: every beam valid (the beams that saw nothing within 30 m return 29.9 m, points
/// among the far trees), so every beam needs a nearest-tree query.
#[divan::bench]
fn classify_regular_grove_all_valid(bencher: divan::Bencher<'_, '_>) {
    let mut f = ready();
    for r in &mut f.ranges_m {
        if !r.is_finite() {
            *r = 29.9;
        }
    }
    classify_with(bencher, &f, &f.grove);
}

/// The same against the same trees given as a list (hash-grid index).
#[divan::bench]
fn classify_tree_list(bencher: divan::Bencher<'_, '_>) {
    let f = ready();
    classify_with(bencher, &f, &f.list);
}

/// Conversion to world points only.
#[divan::bench]
fn project_only(bencher: divan::Bencher<'_, '_>) {
    let f = ready();
    let mut out = ScanPoints::with_capacity(BEAMS);
    bencher
        .counter(divan::counter::ItemsCount::new(BEAMS))
        .bench_local(|| {
            let r = f.geometry.project_into(
                divan::black_box(&f.ranges_m),
                divan::black_box(f.pose),
                &mut out,
            );
            divan::black_box((r, out.points().len()))
        });
}

/// Sanity numbers of the fixture, so the bench measures a realistic mix.
#[divan::bench]
fn fixture_mix() -> (usize, usize, usize) {
    let f = ready();
    let mut out = ClassifiedScan::default();
    let r = f
        .classifier
        .classify_into(&f.geometry, &f.ranges_m, 1.0, f.pose, &f.grove, &mut out);
    assert!(r.is_ok());
    (
        out.trees().len(),
        out.objects().len(),
        out.dropped().total(),
    )
}

/// Trunk detection on the raw scan, with no grove (`ScanSegmenter`, trunks of 0.15 m): the
/// front end of SLAM without a prior map.
#[divan::bench]
fn segment_raw_scan(bencher: divan::Bencher<'_, '_>) {
    let f = ready();
    let detector = match grovemap::slam::TreeDetector::new(TRUNK_RADIUS_M, 0.03, 0.01) {
        Ok(d) => d,
        Err(e) => panic!("detector: {e}"),
    };
    let segmenter = grovemap::slam::ScanSegmenter::default();
    let mut out = grovemap::slam::RawDetections::default();
    bencher
        .counter(divan::counter::ItemsCount::new(BEAMS))
        .bench_local(|| {
            let r = segmenter.detect_into(
                &detector,
                &f.geometry,
                divan::black_box(&f.ranges_m),
                &mut out,
            );
            divan::black_box((r, out.detections().len()))
        });
}

/// One scan through SLAM without a prior map (`GroveSlam::without_prior`: predict, raw-scan
/// trunks, update, re-index the mapped trees, classify with the corrected pose), in the
/// steady state: the same scan again, its trunks already mapped (200 scans first).
#[divan::bench]
fn slam_no_prior_scan(bencher: divan::Bencher<'_, '_>) {
    let f = ready();
    let config = match grovemap::slam::GroveSlamConfig::ground_robot(TRUNK_RADIUS_M) {
        Ok(c) => c,
        Err(e) => panic!("config: {e}"),
    };
    let mut slam = match grovemap::slam::GroveSlam::without_prior(config) {
        Ok(s) => s,
        Err(e) => panic!("slam: {e}"),
    };
    let mut t = 0.0;
    for _ in 0..200 {
        t += 0.1;
        if let Err(e) = slam.process(&f.geometry, &f.ranges_m, t, f.pose) {
            panic!("warm-up: {e}");
        }
    }
    bencher
        .counter(divan::counter::ItemsCount::new(BEAMS))
        .bench_local(|| {
            t += 0.1;
            let r = slam.process(&f.geometry, divan::black_box(&f.ranges_m), t, f.pose);
            divan::black_box(r.map(|o| o.detections))
        });
}

/// The fixture's trunks and landmarks for the no-prior benches.
#[divan::bench]
fn no_prior_mix() -> (usize, usize) {
    let f = ready();
    let Ok(config) = grovemap::slam::GroveSlamConfig::ground_robot(TRUNK_RADIUS_M) else {
        panic!("config")
    };
    let Ok(mut slam) = grovemap::slam::GroveSlam::without_prior(config) else {
        panic!("slam")
    };
    let mut detections = 0;
    for k in 0..10 {
        if let Ok(o) = slam.process(&f.geometry, &f.ranges_m, k as f64 * 0.1, f.pose) {
            detections = o.detections;
        }
    }
    (detections, slam.landmarks().len())
}

/// [`slam_no_prior_scan`] with the orchard's grid fitted to the mapped trunks
/// (`GridFit::Auto`): the detections tested against the grid before the update, the
/// landmarks against it when the tree list is rebuilt. Its peer is `slam_no_prior_scan`.
#[divan::bench]
fn slam_no_prior_grid_scan(bencher: divan::Bencher<'_, '_>) {
    let f = ready();
    let mut config = match grovemap::slam::GroveSlamConfig::ground_robot(TRUNK_RADIUS_M) {
        Ok(c) => c,
        Err(e) => panic!("config: {e}"),
    };
    config.grid = grovemap::slam::GridFit::Auto;
    let mut slam = match grovemap::slam::GroveSlam::without_prior(config) {
        Ok(s) => s,
        Err(e) => panic!("slam: {e}"),
    };
    let mut t = 0.0;
    for _ in 0..200 {
        t += 0.1;
        if let Err(e) = slam.process(&f.geometry, &f.ranges_m, t, f.pose) {
            panic!("warm-up: {e}");
        }
    }
    assert!(slam.fitted_grid().is_some(), "the grid must hold");
    bencher
        .counter(divan::counter::ItemsCount::new(BEAMS))
        .bench_local(|| {
            t += 0.1;
            let r = slam.process(&f.geometry, divan::black_box(&f.ranges_m), t, f.pose);
            divan::black_box(r.map(|o| o.detections))
        });
}

/// `fit_grid` on `n` trees of the fixture's grove (the first `n` places, rows of 50) with 30 %
/// clutter points between them: the cost of one refit (`O(n^2)`).
#[divan::bench(args = [126, 500, 1000])]
fn fit_grid(bencher: divan::Bencher<'_, '_>, n: usize) {
    let f = ready();
    use rand::{RngExt as _, SeedableRng as _};
    let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(3);
    let mut points: Vec<(Point2, f64)> = (0..n as u32)
        .filter_map(|i| f.grove.tree_position(grovemap::TreeId(i)))
        .map(|p| (p, 0.0))
        .collect();
    let clutter = points.len() * 3 / 7;
    for k in 0..clutter {
        let base = points[k % points.len()].0;
        let (u, v) = (rng.random::<f64>() * 4.0, rng.random::<f64>() * 6.0);
        points.push((Point2::new(base.x + u, base.y + v), 0.0));
    }
    let config = grovemap::GridFitConfig::new(0.15);
    bencher
        .bench_local(|| divan::black_box(grovemap::fit_grid(divan::black_box(&points), &config)));
}
