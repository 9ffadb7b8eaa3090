//! The navigation controllers of Fig. 4 in closed loop with a simulated unicycle (Euler steps):
//! the path follower converges to a line, a circle and through an eight's crossing; the
//! impedance law turns away from obstacles and stops inside the safety distance (also a robot
//! that brakes at a finite deceleration); near a hit, a turn that would swing the body into it
//! is dropped; eq. (3)'s speed reduction saturates at `v / (1 + k_p)`.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a panic is a test failure report

use grovemap::nav::{
    CautiousController, Footprint, FusionConfig, ImpedanceConfig, LaserHits, NavConfig, Path,
    PathFollower, PathFollowingConfig, Repulsion, Twist,
};
use grovemap::{
    Bandwidth, BandwidthChoice, Kde, ObjectMap, Observation, ObservationStore, Point2, Pose2,
};
use rand::SeedableRng as _;

const DT_S: f64 = 0.02;

/// One Euler step of the unicycle `x' = v cos theta, y' = v sin theta, theta' = w`.
fn euler(pose: &Pose2, v_mps: f64, w_radps: f64) -> Pose2 {
    let (s, c) = pose.theta_rad.sin_cos();
    Pose2::new(
        pose.x_m + v_mps * c * DT_S,
        pose.y_m + v_mps * s * DT_S,
        pose.theta_rad + w_radps * DT_S,
    )
}

fn rng() -> grovemap::Xoshiro256PlusPlus {
    grovemap::Xoshiro256PlusPlus::seed_from_u64(5)
}

/// Runs the follower alone for `t_s` seconds and returns the poses and the point-of-interest
/// errors.
fn follow(path: &Path, start: Pose2, t_s: f64) -> (Vec<Pose2>, Vec<f64>, PathFollower) {
    let mut f = PathFollower::new(PathFollowingConfig::default()).unwrap();
    let mut pose = start;
    let (mut poses, mut errs) = (vec![], vec![]);
    for _ in 0..(t_s / DT_S) as usize {
        let u = f.step(&pose, path).unwrap();
        errs.push(u.error_m);
        pose = euler(&pose, u.v_mps, u.w_radps);
        poses.push(pose);
    }
    (poses, errs, f)
}

#[test]
fn follower_converges_to_a_straight_line_from_an_offset_start() {
    let line = Path::open(vec![Point2::new(0.0, 0.0), Point2::new(500.0, 0.0)]).unwrap();
    // 2 m to the left of the line, heading 0.6 rad away from it.
    let (poses, errs, _) = follow(&line, Pose2::new(0.0, 2.0, 0.6), 40.0);
    assert!(errs[0] > 2.0);
    let tail = &errs[errs.len() - 250..]; // the last 5 s
    assert!(tail.iter().all(|&e| e < 1e-3), "error {:?}", tail.last());
    let last = poses.last().unwrap();
    assert!(
        last.y_m.abs() < 1e-2 && last.theta_rad.abs() < 1e-2,
        "{last:?}"
    );
    // It made progress at nearly the path speed.
    assert!(last.x_m > 20.0, "{last:?}");
}

#[test]
fn follower_converges_to_a_circle_from_an_offset_start() {
    let r_m = 5.0;
    let circle = Path::closed(
        (0..360)
            .map(|i| {
                let a = f64::from(i).to_radians();
                Point2::new(r_m * a.cos(), r_m * a.sin())
            })
            .collect(),
    )
    .unwrap();
    let a_m = PathFollowingConfig::default().a_m;
    // 2 m outside the circle, facing inwards-ish.
    let (poses, errs, f) = follow(&circle, Pose2::new(7.0, 0.0, 2.0), 120.0);
    assert!(errs[0] > 1.5);
    // The point of interest stays within the chord error (r (1 - cos 0.5 deg) = 2e-4 m) plus
    // the tracking lag over the last 20 s.
    for (pose, e) in poses.iter().zip(&errs).rev().take(1000) {
        let h = pose.transform_point(Point2::new(a_m, 0.0));
        assert!((h.coords.norm() - r_m).abs() < 5e-3, "{e} at {pose:?}");
    }
    // Two laps at 0.7 m/s on a 31.4 m circle in 120 s.
    assert!(f.progress().unwrap().laps >= 2, "{:?}", f.progress());
}

/// The eight of the paper's simulations: a lemniscate whose two lobes cross at the origin.
fn eight(scale_m: f64) -> Path {
    Path::closed(
        (0..400)
            .map(|i| {
                let t = std::f64::consts::TAU * f64::from(i) / 400.0;
                Point2::new(scale_m * t.sin(), scale_m * t.sin() * t.cos())
            })
            .collect(),
    )
    .unwrap()
}

#[test]
fn follower_goes_straight_through_the_crossing_of_an_eight() {
    let path = eight(10.0);
    let mut f = PathFollower::new(PathFollowingConfig::default()).unwrap();
    // Start on the path near the crossing, heading along it (tangent at t = 0 is (1, 1)/sqrt 2).
    let mut pose = Pose2::new(0.0, 0.0, std::f64::consts::FRAC_PI_4);
    let n = path.segments();
    let mut last = 0usize;
    let mut max_err: f64 = 0.0;
    for k in 0..(150.0 / DT_S) as usize {
        let u = f.step(&pose, &path).unwrap();
        let prog = f.progress().unwrap();
        // Forward by at most 3 segments a step (round the loop too), and never a jump to
        // the other branch (the branches meet at the crossing 100 segments apart).
        let forward = (prog.segment + n - last) % n;
        assert!(forward <= 3, "step {k}: {last} -> {}", prog.segment);
        last = prog.segment;
        if k > 500 {
            max_err = max_err.max(u.error_m);
        }
        pose = euler(&pose, u.v_mps, u.w_radps);
    }
    assert!(f.progress().unwrap().laps >= 1, "{:?}", f.progress());
    assert!(max_err < 0.05, "{max_err}");
}

#[test]
fn follower_stops_at_the_end_of_an_open_path() {
    let line = Path::open(vec![Point2::new(0.0, 0.0), Point2::new(5.0, 0.0)]).unwrap();
    let (poses, _, f) = follow(&line, Pose2::new(0.0, 0.5, 0.0), 30.0);
    let last = poses.last().unwrap();
    let h = f.point_of_interest(last);
    assert!((h - Point2::new(5.0, 0.0)).norm() < 0.01, "{h:?}");
}

#[test]
fn follower_turns_polyline_corners_of_90_degrees_and_more() {
    // A planner's polyline: 20 m along x, then a corner of `turn` degrees, 10 m on. The
    // robot starts on the path; it must reach the far end whatever the corner. (At a
    // corner the closest point of the overshooting point of interest is the vertex on both
    // segments; with the first one's tangent the path speed and the pull back cancelled and
    // the robot stood still for good, 0.44 m past the corner.)
    for turn in [45.0f64, 90.0, 91.0, 120.0, 150.0, 175.0] {
        let a = turn.to_radians();
        let corner = Point2::new(20.0, 0.0);
        let end = corner + 10.0 * grovemap::Vector2::new(a.cos(), a.sin());
        let path = Path::open(vec![Point2::new(0.0, 0.0), corner, end]).unwrap();
        let (poses, errs, f) = follow(&path, Pose2::new(0.0, 0.0, 0.0), 120.0);
        let last = poses.last().unwrap();
        assert!(
            (last.position() - end).norm() < 0.5,
            "corner {turn} deg: ended at {last:?}, progress {:?}",
            f.progress()
        );
        // Close to the path all along: the overshoot at a sharp corner is bounded by the
        // distance the robot needs to turn round.
        let worst = errs.iter().cloned().fold(0.0, f64::max);
        assert!(worst < 1.0, "corner {turn} deg: error up to {worst} m");
    }
}

#[test]
fn laps_are_counted_from_where_the_robot_starts() {
    let square = Path::closed(vec![
        Point2::new(0.0, 0.0),
        Point2::new(10.0, 0.0),
        Point2::new(10.0, 10.0),
        Point2::new(0.0, 10.0),
    ])
    .unwrap();
    // Starting beside the path's first vertex, on the closing segment's side: passing the
    // vertex a moment later is not a lap (it was counted as one).
    let (_, _, f) = follow(&square, Pose2::new(0.0, 0.3, 0.0), 5.0);
    assert_eq!(f.progress().unwrap().laps, 0, "{:?}", f.progress());
    // One lap of 40 m at about 0.7 m/s takes about 60 s (the corners slow it).
    let (_, _, f) = follow(&square, Pose2::new(0.0, 0.3, 0.0), 50.0);
    assert_eq!(f.progress().unwrap().laps, 0, "{:?}", f.progress());
    let (_, _, f) = follow(&square, Pose2::new(0.0, 0.3, 0.0), 75.0);
    assert_eq!(f.progress().unwrap().laps, 1, "{:?}", f.progress());
}

#[test]
fn a_robot_facing_backwards_on_the_path_turns_round() {
    let line = Path::open(vec![Point2::new(0.0, 0.0), Point2::new(50.0, 0.0)]).unwrap();
    let mut f = PathFollower::new(PathFollowingConfig::default()).unwrap();
    let u = f
        .step(&Pose2::new(5.0, 0.0, std::f64::consts::PI), &line)
        .unwrap();
    assert_eq!(u.v_mps, 0.0);
    assert_eq!(u.w_radps, PathFollowingConfig::default().w_max_radps);
    let (poses, _, _) = follow(&line, Pose2::new(5.0, 0.0, std::f64::consts::PI), 60.0);
    assert!(poses.last().unwrap().x_m > 30.0, "{:?}", poses.last());
}

#[test]
fn an_obstacle_on_the_left_turns_the_robot_right_and_one_on_the_right_left() {
    let cfg = ImpedanceConfig::default();
    let fusion = FusionConfig::default();
    let left = Repulsion::from_robot_points(&[Point2::new(1.0, 0.5)], &cfg);
    let (v, w) = fusion.fuse(0.7, 0.0, 0.0, &left);
    assert!(left.f_lateral < 0.0 && w < 0.0 && v < 0.7, "{left:?} {w}");
    let right = Repulsion::from_robot_points(&[Point2::new(1.0, -0.5)], &cfg);
    let (_, w) = fusion.fuse(0.7, 0.0, 0.0, &right);
    assert!(right.f_lateral > 0.0 && w > 0.0);
    // The same in the world frame, with the robot facing north: an obstacle to the west is on
    // its left.
    let pose = Pose2::new(10.0, 10.0, std::f64::consts::FRAC_PI_2);
    let world = Repulsion::from_world_points(&pose, &[Point2::new(9.5, 11.0)], &cfg);
    assert!((world.f_lateral - left.f_lateral).abs() < 1e-12);
    // Out of range or behind: no force.
    let none = Repulsion::from_robot_points(&[Point2::new(3.0, 0.0), Point2::new(-0.5, 0.0)], &cfg);
    assert_eq!(
        (none.f_lateral, none.f_longitudinal, none.stop),
        (0.0, 0.0, false)
    );
}

#[test]
fn the_repulsion_grows_as_the_obstacle_approaches_and_saturates_at_d_min() {
    let cfg = ImpedanceConfig::default();
    let mut prev = 0.0;
    for i in 0..=40 {
        let d = cfg.d_max_m - 0.05 * f64::from(i);
        let m = cfg.magnitude(d);
        assert!(m >= prev);
        if d <= cfg.d_min_m {
            assert_eq!(m, cfg.k_force);
        }
        prev = m;
    }
    assert_eq!(cfg.magnitude(cfg.d_max_m), 0.0);
}

#[test]
fn the_robot_stops_inside_the_safety_distance() {
    let cfg = ImpedanceConfig::default();
    let near = Repulsion::from_robot_points(&[Point2::new(0.9 * cfg.safety_m, 0.05)], &cfg);
    assert!(near.stop);
    let (v, _) = FusionConfig::default().fuse(0.7, 0.1, 0.0, &near);
    assert_eq!(v, 0.0);
    let outside = Repulsion::from_robot_points(&[Point2::new(1.1 * cfg.safety_m, 0.0)], &cfg);
    assert!(!outside.stop);
}

fn empty_kde_store() -> ObservationStore {
    ObservationStore::builder()
        .quota(100)
        .seed(1)
        .build()
        .unwrap()
}

#[test]
fn closed_loop_the_robot_passes_an_obstacle_beside_the_path_on_the_far_side() {
    // A stool of radius 0.2 m centred 0.35 m left of a straight path, 8 m ahead.
    let centre = Point2::new(8.0, 0.35);
    let rim: Vec<Point2> = (0..36)
        .map(|i| {
            let a = f64::from(i * 10).to_radians();
            centre + 0.2 * nalgebra::Vector2::new(a.cos(), a.sin())
        })
        .collect();
    let path = Path::open(vec![Point2::new(0.0, 0.0), Point2::new(30.0, 0.0)]).unwrap();
    let store = empty_kde_store();
    let kde = Kde::new(&store, Bandwidth::isotropic(0.3).unwrap());
    let mut ctl = CautiousController::new(NavConfig::default()).unwrap();
    let mut rng = rng();
    let mut pose = Pose2::identity();
    let mut min_clearance = f64::INFINITY;
    let mut y_at_obstacle = f64::NAN;
    let mut turned_right = false;
    let (mut v, mut w) = (0.0, 0.0); // an ideal robot: its velocity is its last command
    for _ in 0..(40.0 / DT_S) as usize {
        // The laser sees the rim points within 4 m (no occlusion: the law uses the closest).
        let hits: Vec<Point2> = rim
            .iter()
            .copied()
            .filter(|p| (p - pose.position()).norm() < 4.0)
            .collect();
        let cmd = ctl
            .step(
                &pose,
                Twist::new(v, w),
                &path,
                LaserHits::World(&hits),
                &kde,
                &mut rng,
            )
            .unwrap();
        turned_right |= cmd.w_radps < -0.05 && cmd.f_lateral < 0.0;
        (v, w) = (cmd.v_mps, cmd.w_radps);
        pose = euler(&pose, cmd.v_mps, cmd.w_radps);
        min_clearance = min_clearance.min((pose.position() - centre).norm() - 0.2);
        if (pose.x_m - centre.x).abs() < 0.05 {
            y_at_obstacle = pose.y_m;
        }
    }
    assert!(turned_right);
    assert!(y_at_obstacle < 0.0, "passed at y = {y_at_obstacle}");
    assert!(min_clearance > 0.15, "clearance {min_clearance}");
    assert!(pose.x_m > 20.0, "got stuck at {pose:?}");
}

/// Drives straight at a wall across the path 5 m ahead for 30 s with a robot whose speed
/// follows the command at most `brake_mps2 * dt` per step (infinite: at once), the controller
/// told the measured speed. Returns the closest distance from the wheel axis to the wall.
fn closest_to_a_wall(cfg: NavConfig, brake_mps2: f64) -> f64 {
    let wall: Vec<Point2> = (-20..=20)
        .map(|i| Point2::new(5.0, 0.05 * f64::from(i)))
        .collect();
    let path = Path::open(vec![Point2::new(0.0, 0.0), Point2::new(30.0, 0.0)]).unwrap();
    let store = empty_kde_store();
    let kde = Kde::new(&store, Bandwidth::isotropic(0.3).unwrap());
    let mut ctl = CautiousController::new(cfg).unwrap();
    let mut rng = rng();
    let mut pose = Pose2::identity();
    let mut v = 0.0;
    let mut closest = f64::INFINITY;
    for _ in 0..(30.0 / DT_S) as usize {
        let cmd = ctl
            .step(
                &pose,
                Twist::new(v, 0.0),
                &path,
                LaserHits::World(&wall),
                &kde,
                &mut rng,
            )
            .unwrap();
        if cmd.stopped {
            assert_eq!(cmd.v_mps, 0.0);
        }
        let dv = brake_mps2 * DT_S;
        v += (cmd.v_mps - v).clamp(-dv, dv);
        pose = euler(&pose, v, cmd.w_radps);
        let d = wall
            .iter()
            .map(|p| (p - pose.position()).norm())
            .fold(f64::INFINITY, f64::min);
        closest = closest.min(d);
    }
    closest
}

#[test]
fn a_robot_held_still_by_the_obstacle_terms_says_so() {
    // A post 0.3 m beside the path, 5 m ahead, and braking by the repulsion stronger than the
    // default (k_iv = 1, where 0.15 is the default: with 0.5, the README's stall before the
    // stool). The lateral push and the braking balance the path follower's pull short of the
    // post, outside the safety stop's corridor: the robot creeps to a halt there, and the
    // command says so, as every command standing still short of the path's end must.
    use grovemap::nav::{STALL_SPEED_MPS, STALL_TURN_RADPS};
    let post = [Point2::new(5.0, 0.3)];
    let path = Path::open(vec![Point2::new(0.0, 0.0), Point2::new(30.0, 0.0)]).unwrap();
    let store = empty_kde_store();
    let kde = Kde::new(&store, Bandwidth::isotropic(0.3).unwrap());
    let mut cfg = NavConfig::default();
    cfg.fusion.k_iv_mps = 1.0;
    let mut ctl = CautiousController::new(cfg).unwrap();
    let mut rng = rng();
    let mut pose = Pose2::identity();
    let (mut still, mut flagged) = (0, 0);
    let mut last = None;
    for _ in 0..(60.0 / DT_S) as usize {
        let cmd = ctl
            .step(
                &pose,
                Twist::new(0.0, 0.0),
                &path,
                LaserHits::World(&post),
                &kde,
                &mut rng,
            )
            .unwrap();
        let standing = cmd.v_mps.abs() <= STALL_SPEED_MPS && cmd.w_radps.abs() <= STALL_TURN_RADPS;
        if standing && !cmd.path.at_end {
            still += 1;
            flagged += usize::from(cmd.stopped || cmd.stalled);
        }
        assert!(!(cmd.stalled && cmd.stopped), "{cmd:?}");
        pose = euler(&pose, cmd.v_mps, cmd.w_radps);
        last = Some(cmd);
    }
    let last = last.unwrap();
    assert!(pose.x_m < 5.0, "{pose:?}");
    assert!(last.stalled && !last.stopped, "{last:?}");
    assert!(still > 0);
    assert_eq!(still, flagged);
}

#[test]
fn closed_loop_the_robot_stops_before_an_obstacle_on_the_path() {
    // A robot that stops at once: short of the safety distance by one Euler step at most.
    let cfg = NavConfig::default();
    let closest = closest_to_a_wall(cfg, f64::INFINITY);
    assert!(
        closest > cfg.impedance.safety_m - 0.7 * DT_S,
        "closest {closest}"
    );
}

#[test]
fn a_robot_that_brakes_slowly_still_stops_at_the_safety_distance() {
    // Braking at 0.3 m/s^2 from the follower's 0.7 m/s takes v^2 / (2 a) = 0.82 m. The stop
    // distance safety + v reaction + v^2 / (2 a) keeps the safety distance, short of it by
    // what one control step at full speed covers (the stop is seen one step late) at most.
    let cfg = NavConfig::default();
    let brake = cfg.impedance.brake_mps2;
    let v_max = cfg.path.v_max_mps;
    let closest = closest_to_a_wall(cfg, brake);
    assert!(
        closest > cfg.impedance.safety_m - v_max * DT_S,
        "closest {closest}"
    );
    // The paper's fixed safety distance (an infinite braking deceleration assumed) with the
    // same robot would stop v^2 / (2 a) - safety = 0.42 m past the wall's line: it drives
    // through the wall, within half the 5 cm spacing of its points.
    let mut fixed = cfg;
    fixed.impedance.brake_mps2 = f64::INFINITY;
    fixed.impedance.reaction_s = 0.0;
    let closest = closest_to_a_wall(fixed, brake);
    assert!(closest < 0.025 + 1e-9, "closest {closest}");
}

#[test]
fn the_stop_distance_grows_with_the_speed() {
    let cfg = ImpedanceConfig::default();
    // 0.5 m ahead: beyond the safety distance at rest. The stop distance 0.4 + 0.35 v +
    // v^2 / 0.6 reaches 0.5 m at v = 0.16 m/s.
    let hit = [Point2::new(0.5, 0.0)];
    assert!(!Repulsion::from_robot_points(&hit, &cfg).stop);
    let at = |v: f64| Repulsion::from_robot_points_at(&hit, &cfg, v).stop;
    assert!(!at(0.15));
    assert!(at(0.17));
    assert!(at(-0.17));
    // The cap on the command is the speed whose stop distance is the hit's distance.
    let f = Repulsion::from_robot_points(&hit, &cfg);
    let cap = cfg.limit_speed(0.7, &f);
    assert!((cfg.stop_distance_m(cap) - 0.5).abs() < 1e-12, "cap {cap}");
    // A speed that is not a number is read the cautious way.
    assert!(cfg.stop_distance_m(f64::NAN).is_infinite());
}

/// The angle a turn (counter-clockwise for `sign` +1) takes to bring the body within
/// `threshold_m` of the robot-frame point `q`, by sampling every 0.1 mrad (infinite if not
/// within a half turn).
fn turn_until_within(body: &Footprint, q: Point2, sign: f64, threshold_m: f64) -> f64 {
    (1..=31_416)
        .map(|k| k as f64 * 1e-4)
        .find(|&a| {
            let (s, c) = (-sign * a).sin_cos();
            body.distance_to(Point2::new(c * q.x - s * q.y, s * q.x + c * q.y)) < threshold_m
        })
        .unwrap_or(f64::INFINITY)
}

#[test]
fn a_turn_that_would_swing_the_body_into_a_near_hit_is_dropped() {
    let cfg = ImpedanceConfig::default();
    let body = Footprint::default();
    let fusion = FusionConfig::default();
    // 5 cm ahead of the front face, on its left half: the lateral force turns the robot right,
    // which moves the front-left corner forward into the hit. No room that way; a left turn
    // moves the face back from it.
    let ahead_left = [Point2::new(0.5 * body.length_m + 0.05, 0.15)];
    let f = Repulsion::from_robot_points(&ahead_left, &cfg);
    assert!(f.stop && f.right_turn_room_rad == 0.0, "{f:?}");
    // The left turn may go on until the hit comes round to the front-right corner, to where
    // the body is nearer it than now (a lower bound, 1 mm short of that).
    let q = ahead_left[0];
    let back = turn_until_within(&body, q, 1.0, body.distance_to(q) - 1e-3);
    assert!((0.9..0.95).contains(&back), "{back}");
    assert!(
        f.left_turn_room_rad <= back && f.left_turn_room_rad > back - 0.01,
        "{} against {back}",
        f.left_turn_room_rad
    );
    let (_, w) = fusion.fuse(0.5, 0.0, 0.0, &f);
    assert!(w < 0.0 && f.f_lateral < 0.0);
    assert_eq!(cfg.limit_turn(w, 0.0, &f), 0.0);
    assert_eq!(cfg.limit_turn(1.0, 0.0, &f), 1.0);
    // Beside the rear on the left: a right turn swings the rear-left corner into it.
    let rear_left = [Point2::new(-0.2, 0.5 * body.width_m + 0.05)];
    let f = Repulsion::from_robot_points(&rear_left, &cfg);
    let q = rear_left[0];
    let back = turn_until_within(&body, q, 1.0, body.distance_to(q) - 1e-3);
    assert!(
        f.right_turn_room_rad == 0.0
            && f.left_turn_room_rad <= back
            && f.left_turn_room_rad > back - 0.01,
        "{f:?} against {back}"
    );
    // With the clearance off, the same hit leaves room: its distance over its radius (0.34 m,
    // less than the half-diagonal).
    let off = ImpedanceConfig {
        turn_clearance_m: 0.0,
        ..cfg
    };
    let f = Repulsion::from_robot_points(&ahead_left, &off);
    let q = ahead_left[0];
    let room = 0.05 / q.x.hypot(q.y);
    assert!((f.right_turn_room_rad - room).abs() < 1e-12, "{f:?}");
}

#[test]
fn a_turn_towards_a_near_hit_is_capped_so_that_braking_stops_it_in_the_room() {
    let cfg = ImpedanceConfig::default();
    let body = Footprint::default();
    // 0.15 m ahead of the front face, right half: a left turn brings the front-right corner
    // closer. The point is |q| = 0.432 m from the wheel axis, more than the body's
    // half-diagonal 0.357 m, so the room is (0.15 - 0.10) / 0.357 = 0.140 rad; the cap is the
    // w whose stopping angle w reaction + w^2 / (2 yaw_brake) is that (0.32 rad/s).
    let q = Point2::new(0.5 * body.length_m + 0.15, -0.15);
    assert!(body.distance_rate(q) < 0.0);
    let f = Repulsion::from_robot_points(&[q], &cfg);
    let room = 0.05 / body.half_diagonal_m();
    assert!((f.left_turn_room_rad - room).abs() < 1e-12, "{f:?}");
    // A right turn moves the face away from it first, then brings it round to the front-left
    // corner.
    let back = turn_until_within(&body, q, -1.0, cfg.turn_clearance_m);
    assert!(
        f.right_turn_room_rad <= back && f.right_turn_room_rad > back - 0.01,
        "{} against {back}",
        f.right_turn_room_rad
    );
    let cap = cfg.limit_turn(1.5, 0.0, &f);
    let stopping = cap * cfg.reaction_s + cap * cap / (2.0 * cfg.yaw_brake_radps2);
    assert!((stopping - room).abs() < 1e-12, "cap {cap}");
    assert_eq!(cfg.limit_turn(0.1, 0.0, &f), 0.1);
    // Already turning left faster than the cap: brake.
    assert_eq!(cfg.limit_turn(0.5, 1.01 * cap, &f), 0.0);
    // Turning right is capped only by the room until the hit comes round again: from rest
    // at the w that stops in that room, more than a turn to the right needs here.
    let right_cap = -cfg.limit_turn(-1.5, 0.0, &f);
    let stopping_right =
        right_cap * cfg.reaction_s + right_cap * right_cap / (2.0 * cfg.yaw_brake_radps2);
    assert!(
        (stopping_right - f.right_turn_room_rad).abs() < 1e-12 && right_cap > 1.0,
        "right cap {right_cap}"
    );
    // Integrated: at the cap for the reaction time, then braking at yaw_brake, the robot
    // turns through the room and stops, and at every angle on the way the body keeps the
    // clearance (the room is a bound).
    let dt = 1e-5;
    let (mut theta, mut w, mut t) = (0.0_f64, cap, 0.0);
    let mut d = f64::INFINITY;
    while w > 0.0 {
        theta += w * dt;
        t += dt;
        if t > cfg.reaction_s {
            w -= cfg.yaw_brake_radps2 * dt;
        }
        let (sn, cs) = (-theta).sin_cos();
        d = d.min(body.distance_to(Point2::new(cs * q.x - sn * q.y, sn * q.x + cs * q.y)));
    }
    assert!((theta - room).abs() < 1e-4, "turned {theta} rad");
    assert!(d >= cfg.turn_clearance_m - 1e-9, "came {d} m from it");
}

#[test]
fn a_hit_that_left_the_laser_s_view_still_caps_the_turn_for_a_while() {
    // A person 5 cm beside the rear-left corner: a right turn swings that corner into them.
    // The front laser saw them once; for the next memory_scans scans it sees nothing.
    let store = empty_kde_store();
    let kde = Kde::new(&store, Bandwidth::isotropic(0.3).unwrap());
    // A path that makes the follower turn right hard: straight down from the robot's right.
    let path = Path::open(vec![Point2::new(0.0, 0.0), Point2::new(0.0, -30.0)]).unwrap();
    let cfg = NavConfig::default();
    let body = cfg.impedance.footprint;
    let beside = [Point2::new(-0.2, 0.5 * body.width_m + 0.05)];
    let mut ctl = CautiousController::new(cfg).unwrap();
    let pose = Pose2::identity();
    let mut step = |hits: LaserHits<'_>| {
        ctl.step(&pose, Twist::ZERO, &path, hits, &kde, &mut rng())
            .unwrap()
            .w_radps
    };
    assert_eq!(step(LaserHits::Robot(&beside)), 0.0);
    for k in 0..cfg.impedance.memory_scans {
        assert_eq!(step(LaserHits::None), 0.0, "scan {k} after");
    }
    // Forgotten: the follower's right turn goes through.
    assert!(step(LaserHits::None) < 0.0);
    // Far hits are not kept (they leave more room than any turn needs).
    let c = CautiousController::new(cfg).unwrap();
    assert!(
        (c.memory_reach_m() - 0.518).abs() < 1e-3,
        "{}",
        c.memory_reach_m()
    );
}

#[test]
fn a_measured_velocity_that_is_not_finite_is_an_error() {
    let store = empty_kde_store();
    let kde = Kde::new(&store, Bandwidth::isotropic(0.3).unwrap());
    let path = Path::open(vec![Point2::new(0.0, 0.0), Point2::new(30.0, 0.0)]).unwrap();
    let mut ctl = CautiousController::new(NavConfig::default()).unwrap();
    for twist in [Twist::new(f64::NAN, 0.0), Twist::new(0.0, f64::INFINITY)] {
        let e = ctl
            .step(
                &Pose2::identity(),
                twist,
                &path,
                LaserHits::None,
                &kde,
                &mut rng(),
            )
            .unwrap_err();
        assert!(e.to_string().contains("measured"), "{e}");
    }
}

#[test]
fn the_speed_reduction_saturates_as_p_grows() {
    let cfg = FusionConfig::default();
    let v = 0.7;
    let none = Repulsion::none();
    let mut prev = f64::INFINITY;
    for i in 0..=100 {
        let p = f64::from(i) / 100.0;
        let (vc, _) = cfg.fuse(v, 0.0, p, &none);
        assert!(vc <= prev && vc >= v / (1.0 + cfg.k_p) - 1e-15);
        prev = vc;
    }
    let (at_one, _) = cfg.fuse(v, 0.0, 1.0, &none);
    assert!((at_one - v / (1.0 + cfg.k_p)).abs() < 1e-15);
    // Beyond 1 (it cannot happen for a probability) nothing changes.
    assert_eq!(cfg.fuse(v, 0.0, 7.0, &none).0, at_one);
    // An unknown probability (NaN) is the cautious choice, p = 1, not 0.
    assert_eq!(cfg.fuse(v, 0.0, f64::NAN, &none).0, at_one);
    // The marginal reduction vanishes: the step from p = 0.9 to 1 costs far less speed than
    // the step from 0 to 0.1.
    let dv = |a: f64, b: f64| cfg.fuse(v, 0.0, a, &none).0 - cfg.fuse(v, 0.0, b, &none).0;
    assert!(dv(0.0, 0.1) > 5.0 * dv(0.9, 1.0));
    // The factor itself is Algorithm 2 step 7's 1 / (1 + k_p sqrt(p)): the checks above hold
    // for a factor linear in p too (the ratio of the two steps is 7 then, 33 with sqrt), so
    // the values are checked against the formula, at p = 1/4 (sqrt 1/2) and 1/16 (sqrt 1/4),
    // to rounding.
    for (p, sqrt_p) in [(0.25, 0.5), (0.0625, 0.25), (0.0, 0.0)] {
        let want = v / (1.0 + cfg.k_p * sqrt_p);
        let (vc, _) = cfg.fuse(v, 0.0, p, &none);
        assert!((vc - want).abs() < 1e-15, "p {p}: {vc} against {want}");
    }
}

#[test]
fn a_static_obstacle_in_the_map_slows_the_robot_but_does_not_stop_it() {
    // A static obstacle: every observation at one spot on the path 1.3 m ahead, so p -> 1.
    let mut store = ObservationStore::builder()
        .quota(2000)
        .seed(2)
        .build()
        .unwrap();
    let obs: Vec<Observation> = (0..2000).map(|_| Observation::new(1.3, 0.0, 0.0)).collect();
    store.insert_batch(&obs);
    let kde = Kde::new(&store, Bandwidth::isotropic(0.1).unwrap());
    let path = Path::open(vec![Point2::new(0.0, 0.0), Point2::new(30.0, 0.0)]).unwrap();
    let cfg = NavConfig::default();
    let mut ctl = CautiousController::new(cfg).unwrap();
    let cmd = ctl
        .step(
            &Pose2::identity(),
            Twist::ZERO,
            &path,
            LaserHits::None,
            &kde,
            &mut rng(),
        )
        .unwrap();
    assert!(cmd.p > 0.95, "{cmd:?}");
    let floor = cmd.path.v_mps / (1.0 + cfg.fusion.k_p);
    assert!(
        cmd.v_mps > 0.0 && (cmd.v_mps - floor) / floor < 0.03,
        "{cmd:?}"
    );
    // The same through the map façade.
    let map = ObjectMap::new(
        store.clone(),
        BandwidthChoice::Fixed(Bandwidth::isotropic(0.1).unwrap()),
    );
    ctl.reset();
    let via_map = ctl
        .step_map(
            &Pose2::identity(),
            Twist::ZERO,
            &path,
            LaserHits::None,
            &map,
            &mut rng(),
        )
        .unwrap();
    assert_eq!(via_map, cmd);
}

#[test]
fn invalid_configurations_are_rejected() {
    let mut cfg = NavConfig::default();
    cfg.impedance.d_max_m = cfg.impedance.d_min_m;
    assert!(CautiousController::new(cfg).is_err());
    let mut cfg = NavConfig::default();
    cfg.path.a_m = 0.0;
    assert!(CautiousController::new(cfg).is_err());
    let e = Path::open(vec![Point2::new(1.0, 1.0), Point2::new(1.0, 1.0)]).unwrap_err();
    assert!(
        e.to_string()
            .contains("is 1, expected at least two distinct points"),
        "{e}"
    );
    // Estimates that would not return within a control step are refused.
    use grovemap::nav::{CollisionEstimator, MAX_COLLISION_QUERIES};
    for (estimator, name) in [
        (
            CollisionEstimator::Lattice {
                nx: usize::MAX,
                ny: 2,
            },
            "nx * ny",
        ),
        (CollisionEstimator::Lattice { nx: 257, ny: 256 }, "nx * ny"),
        (CollisionEstimator::Random { samples: 1 << 40 }, "samples"),
    ] {
        let cfg = NavConfig {
            estimator,
            ..NavConfig::default()
        };
        let e = CautiousController::new(cfg).unwrap_err();
        assert!(e.to_string().contains(name), "{e}");
    }
    let cfg = NavConfig {
        estimator: CollisionEstimator::Lattice {
            nx: 256,
            ny: MAX_COLLISION_QUERIES / 256,
        },
        ..NavConfig::default()
    };
    assert!(CautiousController::new(cfg).is_ok());
    assert!(Path::open(vec![Point2::new(f64::NAN, 1.0), Point2::new(1.0, 1.0)]).is_err());
}

#[test]
fn a_stop_corridor_narrower_than_the_body_is_refused() {
    // Widening the footprint without widening the corridor would let the body's sides run
    // into hits the safety stop never looks at.
    let wide = ImpedanceConfig {
        footprint: Footprint {
            length_m: 0.8,
            width_m: 0.9,
        },
        ..ImpedanceConfig::default()
    };
    let e = wide.validate().unwrap_err();
    assert!(e.to_string().contains("stop_half_width_m"), "{e}");
    let fixed = ImpedanceConfig {
        stop_half_width_m: 0.55,
        ..wide
    };
    assert!(fixed.validate().is_ok());
    assert!(ImpedanceConfig::default().validate().is_ok());
}
