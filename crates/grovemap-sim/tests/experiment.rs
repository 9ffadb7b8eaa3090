//! The Section 6 experiments on shortened scenarios: the bounded weed map stays close to the
//! unbounded one, and the casual worker's path fades as laps accumulate.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a panic is a test failure report

use grovemap_sim::experiment::{
    MappingConfig, MappingRun, casual_contrast, compare_grids, kde_map, map_grid,
};
use grovemap_sim::{GroveConfig, PathConfig, Scenario};

fn small_grove() -> GroveConfig {
    GroveConfig {
        rows: 5,
        trees_per_row: 8,
        ..GroveConfig::default()
    }
}

#[test]
fn bounded_weed_map_is_close_to_the_unbounded_one() {
    let mut scenario = Scenario::paper_weeds();
    scenario.grove = small_grove();
    scenario.weeds.patches = 50;
    let mut run = MappingRun::new(&scenario, &MappingConfig::weeds()).unwrap();
    while run.step().unwrap() {}
    let unbounded = run.unbounded().unwrap();
    let bounded = run.bounded();
    eprintln!(
        "offered {}, kept {}, {} frames, {} s",
        unbounded.len(),
        bounded.len(),
        run.frames(),
        run.time_s()
    );
    assert_eq!(bounded.len(), 1000);
    assert!(unbounded.len() > 5000);
    let spec = map_grid(run.simulation().world().grove().area(), 4.0, 128).unwrap();
    let (fu, _) = kde_map(unbounded, &spec).unwrap();
    let (fb, _) = kde_map(bounded, &spec).unwrap();
    let a = spec.resolution_m().powi(2);
    let c = compare_grids(fu.values(), fb.values(), a).unwrap();
    eprintln!("{c:?}");
    // The bounded store is a uniform 1000-point subsample of the unbounded one, so the
    // bounded map is the unbounded one plus sampling noise. Binned on the 128^2 grid (0.44 m
    // cells, about the bandwidth), the hits fall in roughly 300 occupied cells: ~3 points per
    // cell, a relative noise of ~1/sqrt(3) on each occupied cell, against a signal whose
    // cell-to-cell spread (empty ground vs patches) is several times its mean. That bounds the
    // correlation to about 1 / sqrt(1 + 1/3 / CV^2) > 0.85 for CV >= 1.5; this seed gives 0.93
    // and the full-size default run 0.82 on a finer grid, so 0.8 leaves room for other seeds.
    assert!(c.correlation > 0.8, "{c:?}");
}

#[test]
fn casual_path_fades_with_laps() {
    let mut scenario = Scenario::paper_workers();
    scenario.grove = small_grove();
    scenario.workers.count = 4;
    scenario.path = PathConfig::Eight {
        laps: 3,
        margin_m: 4.0,
    };
    let config = MappingConfig {
        quota: 3000,
        ..MappingConfig::workers()
    };
    let mut run = MappingRun::new(&scenario, &config).unwrap();
    while run.step().unwrap() {}
    let snaps = run.snapshots();
    assert_eq!(snaps.len(), 2);
    let spec = map_grid(run.simulation().world().grove().area(), 4.0, 128).unwrap();
    let ratios: Vec<f64> = snaps
        .iter()
        .map(|s| {
            let (g, _) = kde_map(&s.store, &spec).unwrap();
            let c = casual_contrast(run.simulation(), &g, 0.5, 1.0).unwrap();
            eprintln!("after {} laps ({} s): {c:?}", s.laps, s.t_s);
            c.ratio
        })
        .collect();
    assert!(ratios[1] < ratios[0], "{ratios:?}");
}

#[test]
fn the_last_frame_is_the_scan_just_processed() {
    let mut scenario = Scenario::paper_weeds();
    scenario.grove = small_grove();
    let mut run = MappingRun::new(&scenario, &MappingConfig::weeds()).unwrap();
    assert!(run.last_frame().is_none());
    // The same scans straight from a second simulation of the same scenario.
    let mut sim = grovemap_sim::Simulation::new(&scenario).unwrap();
    for _ in 0..25 {
        assert!(run.step().unwrap());
        let want = sim.next_frame();
        assert_eq!(run.last_frame(), Some(&want));
        assert_eq!(run.last_frame().unwrap().t_s, run.time_s());
    }
}
