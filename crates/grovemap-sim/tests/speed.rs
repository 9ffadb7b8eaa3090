//! Simulation speed: ten minutes of robot time in the default weeds scenario, wall time
//! printed (run with `--nocapture`; nothing is asserted about time).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use grovemap_sim::{Scenario, Simulation};

#[test]
fn ten_minutes_of_the_weeds_scenario() {
    let scenario = Scenario {
        duration_s: Some(600.0),
        ..Scenario::paper_weeds()
    };
    let start = std::time::Instant::now();
    let mut sim = Simulation::new(&scenario).unwrap();
    let build = start.elapsed();
    let mut frames = 0usize;
    let mut returns = 0usize;
    while !sim.finished() {
        for f in sim.step(0.1).unwrap() {
            frames += 1;
            returns += f.ranges_m.iter().filter(|&&r| r < 30.0).count();
        }
    }
    let wall = start.elapsed();
    println!(
        "weeds scenario: {:.0} s simulated ({frames} scans of {} beams, {returns} returns) in {:.3} s wall \
         (world built in {:.1} ms): {:.0}x real time",
        sim.time_s(),
        sim.laser().beam_count(),
        wall.as_secs_f64(),
        build.as_secs_f64() * 1e3,
        sim.time_s() / wall.as_secs_f64()
    );
    assert_eq!(frames, 6000);
}
