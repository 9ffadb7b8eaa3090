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
    // The bounded store should be a uniform 1000-point subsample of the unbounded one (alpha
    // = 1), so its map's correlation with the unbounded map should look like that of such
    // subsamples. The null distribution from the data itself: R seeded uniform 1000-subsets
    // of the same hits, each mapped the same way. The bounded map must not fall below the
    // one-sided prediction bound mean - t_(R-1) sd sqrt(1 + 1/R) at 1e-3 (a store that kept
    // a biased subset, say the oldest or the newest hits, correlates worse).
    use rand::{RngExt as _, SeedableRng as _};
    const R: usize = 19;
    let all: Vec<grovemap::Observation> = unbounded.iter().collect();
    let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(2018);
    let mut null = Vec::with_capacity(R);
    for _ in 0..R {
        let mut idx: Vec<usize> = (0..all.len()).collect();
        for i in 0..1000 {
            let j = rng.random_range(i..idx.len());
            idx.swap(i, j);
        }
        let mut s = grovemap::ObservationStore::builder()
            .unbounded()
            .build()
            .unwrap();
        for &i in &idx[..1000] {
            s.insert(all[i]).unwrap();
        }
        let (fs, _) = kde_map(&s, &spec).unwrap();
        null.push(
            compare_grids(fu.values(), fs.values(), a)
                .unwrap()
                .correlation,
        );
    }
    let m = null.iter().sum::<f64>() / R as f64;
    let sd = (null.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (R - 1) as f64).sqrt();
    let t = statrs::distribution::StudentsT::new(0.0, 1.0, (R - 1) as f64)
        .map(|d| statrs::distribution::ContinuousCDF::inverse_cdf(&d, 1.0 - 1e-3))
        .unwrap();
    let bound = m - t * sd * (1.0 + 1.0 / R as f64).sqrt();
    eprintln!(
        "bounded map correlation {:.4}; uniform 1000-subsets: mean {m:.4}, sd {sd:.4}, bound {bound:.4}",
        c.correlation
    );
    assert!(
        c.correlation > bound,
        "bounded map correlation {} below the uniform subsets' bound {bound} (mean {m}, sd {sd})",
        c.correlation
    );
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

#[test]
fn trunk_hits_are_classified_against_the_corrected_trees_not_stored() {
    // The workers' grove (trees off the grid by 0.15 m per axis, delta 0.3 m) with nobody in
    // it and no weeds: every hit is a trunk's, so whatever the store keeps near a true trunk
    // is a trunk hit taken for an object. Against the nominal grid, a trunk displaced by
    // more than delta leaks its bark into the store (issue: ~28% of the workers' map).
    let mut scenario = Scenario::paper_workers();
    scenario.grove = GroveConfig {
        rows: 5,
        trees_per_row: 8,
        ..scenario.grove
    };
    scenario.workers.count = 0;
    scenario.casual = None;
    scenario.weeds.patches = 0;
    scenario.path = PathConfig::Eight {
        laps: 1,
        margin_m: 4.0,
    };
    let config = MappingConfig {
        with_unbounded: true,
        ..MappingConfig::workers()
    };
    let mut run = MappingRun::new(&scenario, &config).unwrap();
    let mut returns = 0usize;
    while run.step().unwrap() {
        let frame = run.last_frame().unwrap();
        let max = scenario.laser.range_max_m;
        returns += frame
            .ranges_m
            .iter()
            .filter(|d| d.is_finite() && f64::from(**d) < max)
            .count();
    }
    let grove = run.simulation().world().grove();
    let (trunks, r) = (grove.trunk_positions().to_vec(), grove.trunk_radius_m());
    let stored: Vec<_> = run.unbounded().unwrap().iter().collect();
    let near = stored
        .iter()
        .filter(|o| trunks.iter().any(|t| (o.position - t).norm() < r + 0.1))
        .count();
    let share = near as f64 / returns as f64;
    eprintln!(
        "{returns} returns, {} stored, {near} on a trunk ({share:.2e})",
        stored.len()
    );
    // Nothing but trunks to see: all that is stored is a leak.
    assert_eq!(near, stored.len());
    // Against the nominal grid this run stores 4.1% of its returns: a tree's share of bark
    // beyond r + delta of its grid place, over the Rayleigh(0.15 m) displacements (exp(-2),
    // 13.5% of the trees, are off by more than delta). Against the corrected trees only the
    // bark seen before a displaced tree's first correction leaks: 0.05% here. The bound sits
    // an order of magnitude from each.
    assert!(
        share < 4e-3,
        "{near} of {returns} returns stored ({share:.2e})"
    );
}
