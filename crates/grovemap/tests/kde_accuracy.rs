//! KDE point densities and area probabilities against brute-force evaluation over all stored
//! observations: the truncation bound `|f_r - f| <= eps phi_H(0)` and `|P_r - P| <= eps / 2`.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a panic is a test failure report

mod common;
use common::mixture;
use grovemap::kde::KdeSnapshot;
use grovemap::{
    Accuracy, Bandwidth, BandwidthRule, Kde, Observation, ObservationStore, Point2, Rect,
};
use rand::{RngExt as _, SeedableRng as _};

type Rng = rand::rngs::Xoshiro256PlusPlus;

fn filled(obs: &[Observation], cell_m: f64) -> ObservationStore {
    let mut s = ObservationStore::builder()
        .cell_size(cell_m)
        .build()
        .unwrap();
    for chunk in obs.chunks(1000) {
        assert_eq!(s.insert_batch(chunk).invalid, 0);
    }
    s
}

fn check_density(store: &ObservationStore, bw: Bandwidth, acc: Accuracy, queries: usize) {
    let kde = Kde::with_accuracy(store, bw, acc);
    let mut rng = Rng::seed_from_u64(99);
    // Rounding of N positive terms adds at most ~N * 2^-52 * peak; far below eps here.
    let tol = acc.eps() * bw.peak_density() * (1.0 + 1e-6) + 1e-12 * bw.peak_density();
    let mut worst = 0.0f64;
    let pts: Vec<Point2> = (0..queries)
        .map(|_| Point2::new(rng.random_range(-5.0..65.0), rng.random_range(-5.0..55.0)))
        .collect();
    let fast = kde.density_many(&pts).unwrap();
    let snap = KdeSnapshot::new(kde);
    let snapped = snap.density_many(&pts).unwrap();
    for ((p, f), g) in pts.iter().zip(&fast).zip(&snapped) {
        let exact = kde.density_exact(*p);
        let d = kde.density(*p).unwrap();
        // density_many answers long batches through a snapshot (its values bit for bit),
        // short ones as a loop of density.
        if pts.len() >= grovemap::kde::SNAPSHOT_MIN_QUERIES {
            assert_eq!(*f, *g);
        } else {
            assert_eq!(*f, d);
        }
        assert_eq!(*g, snap.density(*p).unwrap());
        worst = worst.max((d - exact).abs());
        worst = worst.max((f - exact).abs()).max((g - exact).abs());
    }
    assert!(
        worst <= tol,
        "worst error {worst:e} > bound {tol:e} (peak {:e})",
        bw.peak_density()
    );
}

#[test]
fn windowed_density_is_within_the_truncation_bound() {
    let obs = mixture(10_000, 1);
    // Cells matched to the window, much smaller, and much larger than it.
    for cell in [1.93, 0.3, 8.0] {
        let store = filled(&obs, cell);
        check_density(
            &store,
            Bandwidth::new(0.3, 0.25).unwrap(),
            Accuracy::default(),
            1500,
        );
    }
    // A looser accuracy really is looser but still honours its bound.
    let store = filled(&obs, 2.0);
    check_density(
        &store,
        Bandwidth::isotropic(0.4).unwrap(),
        Accuracy::relative_to_peak(1e-4).unwrap(),
        1500,
    );
    // A wide bandwidth spanning many cells.
    check_density(
        &store,
        Bandwidth::new(3.0, 1.0).unwrap(),
        Accuracy::default(),
        500,
    );
}

#[test]
fn the_bound_is_not_vacuous() {
    // With eps = 1e-2 the window is r = 3.03 bandwidths; points just outside it are left out,
    // so the windowed value differs from the exact one, but by no more than the bound.
    let mut s = ObservationStore::builder().cell_size(0.1).build().unwrap();
    let acc = Accuracy::relative_to_peak(1e-2).unwrap();
    let bw = Bandwidth::isotropic(0.1).unwrap();
    let r = acc.radius() * 0.1;
    // Outside the window, in a cell (side 0.1 m) that lies wholly outside it.
    s.insert(Observation::new(r + 0.15, 0.0, 0.0)).unwrap();
    s.insert(Observation::new(10.0, 10.0, 0.0)).unwrap();
    let kde = Kde::with_accuracy(&s, bw, acc);
    let q = Point2::new(0.0, 0.0);
    let (fast, exact) = (kde.density(q).unwrap(), kde.density_exact(q));
    assert_eq!(fast, 0.0);
    assert!(exact > 0.0 && exact <= acc.eps() * bw.peak_density());
}

#[test]
fn area_probability_matches_the_exact_integral() {
    let obs = mixture(10_000, 2);
    let store = filled(&obs, 2.0);
    let kde = Kde::new(&store, Bandwidth::new(0.3, 0.5).unwrap());
    let mut rng = Rng::seed_from_u64(3);
    for _ in 0..300 {
        let a = Point2::new(rng.random_range(-5.0..65.0), rng.random_range(-5.0..55.0));
        let b = a + grovemap::Vector2::new(rng.random_range(0.0..6.0), rng.random_range(0.0..4.0));
        let rect = Rect::new(a, b).unwrap();
        let (fast, exact) = (kde.probability_in(&rect), kde.probability_exact(&rect));
        assert!((fast - exact).abs() <= 0.5e-9 + 1e-13, "{fast} vs {exact}");
        assert!((0.0..=1.0).contains(&fast));
    }
    // The whole plane holds all the mass.
    let everything = Rect::new(Point2::new(-1e3, -1e3), Point2::new(1e3, 1e3)).unwrap();
    assert!((kde.probability_in(&everything) - 1.0).abs() < 1e-12);
}

#[test]
fn density_integrates_to_one_over_a_fine_grid() {
    // Riemann sum of the windowed density over a box holding the points with 5 h margin.
    let mut s = ObservationStore::builder().build().unwrap();
    let mut rng = Rng::seed_from_u64(4);
    for i in 0..200 {
        s.insert(Observation::new(
            rng.random_range(0.0..4.0),
            rng.random_range(0.0..3.0),
            i as f64,
        ))
        .unwrap();
    }
    let kde = Kde::new(&s, Bandwidth::new(0.3, 0.2).unwrap());
    let d = 0.02;
    let mut total = 0.0;
    let mut pts = Vec::new();
    for i in 0..((4.0 + 3.0) / d) as usize {
        for j in 0..((3.0 + 2.0) / d) as usize {
            pts.push(Point2::new(
                -1.5 + (i as f64 + 0.5) * d,
                -1.0 + (j as f64 + 0.5) * d,
            ));
        }
    }
    for f in kde.density_many(&pts).unwrap() {
        total += f * d * d;
    }
    // The bound: the midpoint rule is exponentially accurate for a Gaussian at d / h <= 0.1
    // (Poisson summation: relative error ~ 2 exp(-2 pi^2 (h / d)^2)); the mass beyond the 5 h
    // margins is at most Phi(-5) = 2.9e-7 per axis, 5.7e-7 in all; the kernel's truncation at
    // 1e-9 of its peak drops 1e-9 of each kernel's mass. So 1e-6 holds and any real
    // normalisation error fails it.
    eprintln!("integral {total} (1 - integral = {:.3e})", 1.0 - total);
    assert!((total - 1.0).abs() < 1e-6, "integral {total}");
}

#[test]
fn bandwidth_rules_follow_their_formulas() {
    let obs = mixture(5_000, 5);
    let store = filled(&obs, 2.0);
    let n = store.len() as f64;
    let xs: Vec<f64> = store.iter().map(|o| o.position.x).collect();
    let mean = xs.iter().sum::<f64>() / n;
    let sd = (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    let scott = BandwidthRule::Scott.select(&store).unwrap();
    assert!((scott.hx() - sd * n.powf(-1.0 / 6.0)).abs() < 1e-9 * scott.hx());
    // Silverman's rule is checked against NumPy in `kde_point_reference.rs`.
    // Too few points, or none spread, is an error rather than a NaN bandwidth.
    let mut one = ObservationStore::builder().build().unwrap();
    one.insert(Observation::new(1.0, 1.0, 0.0)).unwrap();
    assert!(BandwidthRule::Scott.select(&one).is_err());
    one.insert(Observation::new(1.0, 2.0, 0.0)).unwrap();
    assert!(matches!(
        BandwidthRule::Scott.select(&one),
        Err(grovemap::Error::ZeroSpread { axis: "x" })
    ));
}

#[test]
fn the_snapshot_handles_far_apart_clusters_empty_stores_and_bad_queries() {
    // Two clusters 20 km apart: the dense snapshot grid coarsens instead of growing to 10^9 cells.
    let mut obs = mixture(500, 5);
    obs.extend(
        mixture(500, 6)
            .into_iter()
            .map(|o| Observation::new(o.position.x + 20_000.0, o.position.y - 15_000.0, o.time_s)),
    );
    let store = filled(&obs, 2.0);
    let bw = Bandwidth::isotropic(0.4).unwrap();
    let kde = Kde::new(&store, bw);
    let snap = KdeSnapshot::new(kde);
    let tol = kde.accuracy().eps() * bw.peak_density() * (1.0 + 1e-6) + 1e-12 * bw.peak_density();
    let mut rng = Rng::seed_from_u64(7);
    for k in 0..400 {
        let (ox, oy) = if k % 2 == 0 {
            (0.0, 0.0)
        } else {
            (20_000.0, -15_000.0)
        };
        let p = Point2::new(
            ox + rng.random_range(-5.0..65.0),
            oy + rng.random_range(-5.0..55.0),
        );
        let got = snap.density(p).unwrap();
        assert!((got - kde.density_exact(p)).abs() <= tol, "{p:?}: {got}");
    }
    assert_eq!(snap.density(Point2::new(1e7, -1e7)).unwrap(), 0.0);
    assert!(snap.density(Point2::new(f64::NAN, 0.0)).is_err());
    let empty = ObservationStore::builder().build().unwrap();
    let snap = KdeSnapshot::new(Kde::new(&empty, bw));
    assert_eq!(snap.density(Point2::new(1.0, 2.0)).unwrap(), 0.0);
}
