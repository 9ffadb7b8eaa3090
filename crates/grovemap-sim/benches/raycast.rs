//! Ray casting benches: one full scan (181 and 361 beams) in the default weeds world, through
//! the grid and by brute force.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use grovemap::Pose2;
use grovemap_sim::{Circle, Laser, LaserConfig, Scenario, World, cast_brute_force};

fn main() {
    divan::main();
}

/// The default world and a pose in the middle corridor facing along it.
fn setup(resolution_deg: f64) -> (World, Laser, Pose2) {
    let world = World::new(&Scenario::paper_weeds()).expect("default scenario builds");
    let laser = Laser::new(LaserConfig {
        resolution_deg,
        ..LaserConfig::default()
    })
    .expect("laser");
    (world, laser, Pose2::new(10.0, 27.0, 0.3))
}

#[divan::bench(args = [1.0, 0.5])]
fn grid_scan(bencher: divan::Bencher<'_, '_>, resolution_deg: f64) {
    let (world, laser, pose) = setup(resolution_deg);
    let mut out = Vec::new();
    bencher.bench_local(|| {
        laser.cast_true_into(divan::black_box(pose), world.static_grid(), &[], &mut out);
        divan::black_box(&out);
    });
}

#[divan::bench(args = [1.0, 0.5])]
fn brute_force_scan(bencher: divan::Bencher<'_, '_>, resolution_deg: f64) {
    let (world, laser, pose) = setup(resolution_deg);
    let circles: Vec<Circle> = world.static_grid().circles().to_vec();
    let sensor = laser.sensor_pose(pose);
    let n = laser.beam_count();
    bencher.bench_local(|| {
        let mut hits = 0usize;
        for i in 0..n {
            let p = laser.beam_point(pose, i, 1.0).expect("beam");
            let d = p - sensor.position();
            if cast_brute_force(&circles, sensor.position(), d, 30.0).is_some() {
                hits += 1;
            }
        }
        divan::black_box(hits);
    });
}
