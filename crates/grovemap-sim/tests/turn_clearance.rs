//! The obstacle block's turn room in closed loop with the simulated P3-AT: whatever turn is
//! commanded, the body never comes nearer a fixed hit than the clearance (or, for a hit already
//! inside the clearance, than it was).
//!
//! The robot turns in place (`v = 0`) at the largest rate the controller allows, 1.5 rad/s,
//! capped each control period (10 Hz) by [`ImpedanceConfig::limit_turn`] from that period's
//! [`Repulsion`] and the measured rate; the physics (`grovemap_sim`'s unicycle: a 0.25 s time
//! constant, 100 deg/s^2) runs at 1 kHz, and the distance from the body to the hit is checked
//! at every physics step.

#![allow(clippy::unwrap_used)] // a panic is a test failure report

use grovemap::{Point2, Pose2};

use grovemap::nav::{Footprint, ImpedanceConfig, Repulsion};
use grovemap_sim::{RobotConfig, Unicycle};

/// Turns in place for `seconds` commanding `w_cmd` (capped by the turn room) next to the
/// world point `hit`, starting at rest at the origin facing +x. Returns the body's smallest
/// distance to the hit and the angle turned.
fn turn_beside(hit: Point2, w_cmd: f64, seconds: f64) -> (f64, f64) {
    let cfg = ImpedanceConfig::default();
    let body: Footprint = cfg.footprint;
    let mut robot = Unicycle::new(RobotConfig::default(), Pose2::identity()).unwrap();
    let (physics_dt, per_control) = (1e-3, 100);
    let mut closest = f64::INFINITY;
    let mut turned = 0.0;
    let mut w = 0.0;
    for k in 0..(seconds / physics_dt) as usize {
        let s = robot.state();
        if k % per_control == 0 {
            let f = Repulsion::from_world_points(&s.pose, &[hit], &cfg);
            w = cfg.limit_turn(w_cmd, s.w_rad_s, &f);
        }
        let (_, dth) = robot.step(0.0, w, physics_dt);
        turned += dth;
        closest = closest.min(body.distance_to(robot.state().pose.inverse_transform_point(hit)));
    }
    (closest, turned)
}

#[test]
fn turning_away_from_a_hit_inside_the_clearance_stops_before_it_comes_round_again() {
    // 5 cm ahead of the front face, on its left half. A left turn first moves the face away
    // from it, then brings it round to the front-right corner; the old turn room called that
    // direction free, and the robot, at 1.25 rad/s by then, could not stop in time.
    let body = Footprint::default();
    let hit = Point2::new(0.5 * body.length_m + 0.05, 0.15);
    let d0 = body.distance_to(hit);
    let (closest, turned) = turn_beside(hit, 1.5, 5.0);
    assert!(
        closest >= d0 - 2e-3,
        "came {closest} m from it (started {d0} m)"
    );
    // And the turn away was allowed: the robot turned some way before it stopped.
    assert!(turned > 0.2, "turned only {turned} rad");
}

#[test]
fn no_turn_brings_the_body_nearer_a_fixed_hit_than_the_clearance() {
    // Hits all round the body, from 2 cm to 0.5 m off it, both directions at full rate.
    let cfg = ImpedanceConfig::default();
    let body = cfg.footprint;
    let (a, b) = (0.5 * body.length_m, 0.5 * body.width_m);
    let mut worst: (f64, Point2, f64) = (f64::NEG_INFINITY, Point2::new(0.0, 0.0), 0.0);
    for gap in [0.02, 0.06, 0.1, 0.14, 0.2, 0.3, 0.5] {
        for k in 0..24 {
            // Points on the outline offset by the gap: round the rectangle's perimeter.
            let u = k as f64 / 24.0 * 4.0;
            let (x, y) = match u as usize {
                0 => (a + gap, -b + 2.0 * b * u.fract()),
                1 => (a - 2.0 * a * u.fract(), b + gap),
                2 => (-a - gap, b - 2.0 * b * u.fract()),
                _ => (-a + 2.0 * a * u.fract(), -b - gap),
            };
            let hit = Point2::new(x, y);
            let want = body.distance_to(hit).min(cfg.turn_clearance_m);
            for w_cmd in [1.5, -1.5] {
                let (closest, _) = turn_beside(hit, w_cmd, 4.0);
                let shortfall = want - closest;
                if shortfall > worst.0 {
                    worst = (shortfall, hit, w_cmd);
                }
            }
        }
    }
    let (shortfall, hit, w_cmd) = worst;
    assert!(
        shortfall <= 2e-3,
        "turning at {w_cmd} rad/s beside {hit:?} came {shortfall} m inside the clearance"
    );
}
