//! Algorithm 2's collision probability against its oracles and with statistics: the rotated
//! closed form against brute-force integration, the random and lattice estimates against the
//! exact integral with tolerances derived from the sample count, and the lattice's lower noise
//! at equal sample counts (an F test at significance 1e-3).

#![allow(clippy::unwrap_used, clippy::expect_used)] // a panic is a test failure report

use grovemap::nav::{CollisionArea, CollisionEstimator, collision_probability};
use grovemap::{Bandwidth, Kde, Observation, ObservationStore, Pose2};
use rand::{RngExt as _, SeedableRng as _};
use rand_distr::{Distribution as _, Normal};
use statrs::distribution::{ContinuousCDF as _, FisherSnedecor};

type Rng = rand::rngs::Xoshiro256PlusPlus;

const H_M: f64 = 0.3;

/// 3000 observations from 6 blobs (sd 0.2-1 m) over 10 m x 10 m.
fn store() -> ObservationStore {
    let mut rng = Rng::seed_from_u64(17);
    let blobs: Vec<(f64, f64, f64)> = (0..6)
        .map(|_| {
            (
                rng.random_range(2.0..8.0),
                rng.random_range(2.0..8.0),
                rng.random_range(0.2..1.0),
            )
        })
        .collect();
    let unit = Normal::new(0.0, 1.0).unwrap();
    let obs: Vec<Observation> = (0..3000)
        .map(|_| {
            let (cx, cy, s) = blobs[rng.random_range(0..blobs.len())];
            Observation::new(
                cx + s * unit.sample(&mut rng),
                cy + s * unit.sample(&mut rng),
                0.0,
            )
        })
        .collect();
    let mut store = ObservationStore::builder().seed(1).build().unwrap();
    store.insert_batch(&obs);
    store
}

fn bw() -> Bandwidth {
    Bandwidth::isotropic(H_M).unwrap()
}

/// The midpoint rule on an `n x n` lattice with the brute-force density: the oracle.
fn brute(kde: &Kde<'_>, pose: &Pose2, area: &CollisionArea, n: usize) -> f64 {
    let mut sum = 0.0;
    for i in 0..n {
        for j in 0..n {
            let u = (i as f64 + 0.5) / n as f64;
            let w = (j as f64 + 0.5) / n as f64;
            sum += kde.density_exact(area.point_at(pose, u, w));
        }
    }
    sum / (n * n) as f64 * area.area_m2()
}

#[test]
fn the_rotated_closed_form_matches_brute_force_integration() {
    let store = store();
    let kde = Kde::new(&store, bw());
    let area = CollisionArea::default();
    let mut rng = Rng::seed_from_u64(2);
    let n = 150;
    let (dx, dy) = (area.length_m / n as f64, area.width_m / n as f64);
    // The midpoint rule's error bound (see the next test): 3.6e-4 here.
    let tol = area.area_m2() * (dx * dx + dy * dy) / (24.0 * std::f64::consts::TAU * H_M.powi(4));
    for k in 0..10 {
        let pose = Pose2::new(
            rng.random_range(2.0..8.0),
            rng.random_range(2.0..8.0),
            rng.random_range(-4.0..4.0),
        );
        let exact =
            collision_probability(&kde, &pose, &area, CollisionEstimator::Exact, &mut rng).unwrap();
        let oracle = brute(&kde, &pose, &area, n);
        assert!(
            (exact - oracle).abs() < tol,
            "pose {k}: {exact} vs {oracle}"
        );
        assert!((0.0..=1.0).contains(&exact));
    }
    // At heading 0 the closed form is the axis-aligned integral.
    let pose = Pose2::new(4.0, 5.0, 0.0);
    let rect = area.axis_aligned(&pose).unwrap();
    let rotated = kde
        .probability_in_rotated(area.center(&pose), 1.0, 0.5, 1e-300)
        .unwrap();
    assert!((rotated - kde.probability_exact(&rect)).abs() < 1e-9);
}

/// The population standard deviation and excess kurtosis of the density over the rectangle
/// (a fine lattice).
fn density_sd(kde: &Kde<'_>, pose: &Pose2, area: &CollisionArea) -> (f64, f64) {
    let n = 100;
    let vals: Vec<f64> = (0..n * n)
        .map(|k| {
            let u = ((k / n) as f64 + 0.5) / n as f64;
            let w = ((k % n) as f64 + 0.5) / n as f64;
            kde.density(area.point_at(pose, u, w)).unwrap()
        })
        .collect();
    let mean = vals.iter().sum::<f64>() / vals.len() as f64;
    let moment = |k: i32| vals.iter().map(|v| (v - mean).powi(k)).sum::<f64>() / vals.len() as f64;
    let var = moment(2);
    (var.sqrt(), moment(4) / (var * var) - 3.0)
}

#[test]
fn random_and_lattice_estimates_agree_with_the_exact_integral_on_an_axis_aligned_rectangle() {
    let store = store();
    let kde = Kde::new(&store, bw());
    let area = CollisionArea::default();
    // The densest blob's neighbourhood, heading 0: the rectangle is axis-aligned.
    let pose = Pose2::new(3.5, 4.0, 0.0);
    let rect = area.axis_aligned(&pose).unwrap();
    let exact = kde.probability_in(&rect);
    assert!(exact > 0.01 && exact < 0.5, "{exact}");
    let mut rng = Rng::seed_from_u64(3);
    assert_eq!(
        collision_probability(&kde, &pose, &area, CollisionEstimator::Exact, &mut rng).unwrap(),
        exact
    );

    // Random: unbiased with sd sigma = A sd(f) / sqrt(n) (before the clamp, which p < 0.5 far
    // from 1 does not reach). Over M runs the mean is within 4 sigma / sqrt(M) (two-sided
    // normal tail 6e-5); and by Chebyshev at most 1/9 of the runs are beyond 3 sigma: allow
    // 1/6 (the binomial tail of 1/9 past 1/6 over 400 runs is below 1e-3).
    let n = 25;
    let m = 400;
    let (sd_f, kurtosis_f) = density_sd(&kde, &pose, &area);
    let sigma = area.area_m2() * sd_f / (n as f64).sqrt();
    let est: Vec<f64> = (0..m)
        .map(|_| {
            collision_probability(
                &kde,
                &pose,
                &area,
                CollisionEstimator::Random { samples: n },
                &mut rng,
            )
            .unwrap()
        })
        .collect();
    let mean = est.iter().sum::<f64>() / m as f64;
    assert!(
        (mean - exact).abs() < 4.0 * sigma / (m as f64).sqrt(),
        "{mean} vs {exact}, sigma {sigma}"
    );
    let beyond = est
        .iter()
        .filter(|e| (*e - exact).abs() > 3.0 * sigma)
        .count();
    assert!(beyond <= m / 6, "{beyond} of {m} beyond 3 sigma");
    // The spread itself (the checks above barely see a wrong variance): the sample variance
    // of M estimates over sigma^2 has standard deviation sqrt((2 + k) / (M - 1)), k the
    // estimate's excess kurtosis, the density's over n (a mean of n independent samples).
    // Two-sided 1e-3: within 3.29 of those.
    let s2 = est.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / (m as f64 - 1.0);
    let spread = ((2.0 + kurtosis_f / n as f64) / (m as f64 - 1.0)).sqrt();
    assert!(
        (s2 / (sigma * sigma) - 1.0).abs() < 3.29 * spread,
        "variance ratio {} (allowed 1 +- {})",
        s2 / (sigma * sigma),
        3.29 * spread
    );

    // Lattice: the midpoint rule's error is at most A (dx^2 + dy^2) max|f_xx, f_yy| / 24, and
    // |d^2 f / dx^2| <= phi_h(0)^2 / h^2 = 1 / (2 pi h^4) for a Gaussian KDE (each kernel's
    // |u^2 - 1| exp(-u^2 / 2) <= 1): a bound that falls as 1 / n.
    for k in [5usize, 10, 20, 40] {
        let lat = collision_probability(
            &kde,
            &pose,
            &area,
            CollisionEstimator::Lattice { nx: k, ny: k },
            &mut rng,
        )
        .unwrap();
        let (dx, dy) = (area.length_m / k as f64, area.width_m / k as f64);
        let tol =
            area.area_m2() * (dx * dx + dy * dy) / (24.0 * std::f64::consts::TAU * H_M.powi(4));
        assert!(
            (lat - exact).abs() <= tol,
            "{k}x{k}: {lat} vs {exact}, tol {tol}"
        );
        // And the bound is not vacuous at 40 x 40.
        if k == 40 {
            assert!(tol < 0.25 * exact, "{tol} vs {exact}");
        }
    }
}

#[test]
fn the_lattice_estimate_is_less_noisy_than_the_random_one_at_equal_sample_counts() {
    // Over seeds s = 0..M, the rectangle is placed at a random position and heading (so the
    // lattice's error is a random variable too: the seed moves the lattice against the map) and
    // the random estimate draws its points from the same seed. Both errors are measured against
    // the closed form. Claim: var(random error) / var(lattice error) > F_{0.999}(M - 1, M - 1),
    // which under the null hypothesis of equal variances (normal errors) happens with
    // probability 1e-3: the lattice is less noisy at significance 1e-3.
    let store = store();
    let kde = Kde::new(&store, bw());
    let area = CollisionArea::default();
    let m = 300;
    let (mut er, mut el) = (Vec::with_capacity(m), Vec::with_capacity(m));
    for s in 0..m as u64 {
        let mut rng = Rng::seed_from_u64(1000 + s);
        let pose = Pose2::new(
            rng.random_range(2.0..8.0),
            rng.random_range(2.0..8.0),
            rng.random_range(-3.2..3.2),
        );
        let exact =
            collision_probability(&kde, &pose, &area, CollisionEstimator::Exact, &mut rng).unwrap();
        let r = collision_probability(
            &kde,
            &pose,
            &area,
            CollisionEstimator::Random { samples: 25 },
            &mut rng,
        )
        .unwrap();
        let l = collision_probability(
            &kde,
            &pose,
            &area,
            CollisionEstimator::Lattice { nx: 5, ny: 5 },
            &mut rng,
        )
        .unwrap();
        er.push(r - exact);
        el.push(l - exact);
    }
    let var = |e: &[f64]| {
        let mean = e.iter().sum::<f64>() / e.len() as f64;
        e.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (e.len() - 1) as f64
    };
    let (vr, vl) = (var(&er), var(&el));
    let f_crit = FisherSnedecor::new((m - 1) as f64, (m - 1) as f64)
        .unwrap()
        .inverse_cdf(0.999);
    eprintln!(
        "sd random {:.4}, sd lattice {:.4}, ratio of variances {:.1} (critical {f_crit:.2})",
        vr.sqrt(),
        vl.sqrt(),
        vr / vl
    );
    assert!(vr / vl > f_crit, "{vr} vs {vl}");
}

#[test]
fn estimates_are_probabilities_even_on_a_point_mass() {
    // Every observation at one point: mean density times area can exceed 1 before the clamp.
    let mut store = ObservationStore::builder().seed(1).build().unwrap();
    store.insert_batch(&vec![Observation::new(1.3, 0.0, 0.0); 500]);
    let kde = Kde::new(&store, Bandwidth::isotropic(0.05).unwrap());
    let area = CollisionArea::default();
    let mut rng = Rng::seed_from_u64(9);
    for est in [
        CollisionEstimator::Random { samples: 7 },
        CollisionEstimator::Lattice { nx: 5, ny: 5 },
        CollisionEstimator::Exact,
    ] {
        let p = collision_probability(&kde, &Pose2::identity(), &area, est, &mut rng).unwrap();
        assert!((0.0..=1.0).contains(&p), "{est:?}: {p}");
    }
    assert!(
        collision_probability(
            &kde,
            &Pose2::identity(),
            &area,
            CollisionEstimator::Random { samples: 0 },
            &mut rng
        )
        .is_err()
    );
}
