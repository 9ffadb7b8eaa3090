//! Presence probability from hits and looks (issue 9): unbiased on a synthetic field with a
//! known hazard, unknown where nothing looked, and the layers on a grid.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use grovemap::effort::{Layer, LookConfig, LookSampler, Looks, PresenceMap, PresenceParams};
use grovemap::kde::GridSpec;
use grovemap::{Accuracy, Bandwidth, Observation, ObservationStore, Point2, Policy};
use rand::{RngExt as _, SeedableRng as _};
use statrs::distribution::{ChiSquared, ContinuousCDF as _, StudentsT};

/// The two-sided 1e-3 bound on `|mean - truth| / sem` for `reps` replicates: the statistic is
/// Student's t with `reps - 1` degrees of freedom (3.66 for 30 replicates, 4.44 for 12).
fn t_bound(reps: u64) -> f64 {
    StudentsT::new(0.0, 1.0, (reps - 1) as f64)
        .map(|t| t.inverse_cdf(1.0 - 5e-4))
        .unwrap_or(f64::NAN)
}

/// Hazard of the synthetic field: a beam ends on an object with probability `LAMBDA` per metre.
const LAMBDA: f64 = 0.2;
/// Beams start at x = 0 with y uniform in [0, WIDTH_M), heading +x; maximum range 60 m.
const WIDTH_M: f64 = 20.0;
const RANGE_M: f64 = 60.0;
/// The look length and the bandwidth of the estimate.
const ELL_M: f64 = 1.0;
const H_M: f64 = 1.0;

/// One replicate: `beams` beams in periods of 100, hits and looks through bounded stores.
/// Returns the estimate at (10, 10) and the map's stores.
fn replicate(seed: u64, beams: usize) -> (ObservationStore, Looks) {
    replicate_with(seed, beams, beams / 4, Policy::default())
}

/// The seed of generator `role` (1 to 4) of the replicate seeded `seed`: SplitMix64's output
/// mix of `8 seed + role`, so no two replicates (consecutive seeds) share a stream, as
/// `seed ^ role` would (replicate 1000's hits store and replicate 1001's beams).
fn role_seed(seed: u64, role: u64) -> u64 {
    let mut z = seed.wrapping_mul(8).wrapping_add(role);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// [`replicate`] with the hits' quota and both stores' policy given.
fn replicate_with(
    seed: u64,
    beams: usize,
    hits_quota: usize,
    policy: Policy,
) -> (ObservationStore, Looks) {
    let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut hits = ObservationStore::builder()
        .quota(hits_quota)
        .policy(policy)
        .seed(role_seed(seed, 1))
        .build()
        .unwrap();
    let looks_store = ObservationStore::builder()
        .quota(beams * 5 / 2)
        .policy(policy)
        .seed(role_seed(seed, 2))
        .build()
        .unwrap();
    let config = LookConfig::new(2.0, 0.1).unwrap();
    let mut looks = Looks::new(looks_store, LookSampler::new(config, role_seed(seed, 3)));
    let mut sampler = LookSampler::new(config, role_seed(seed, 4));
    let (mut hit_batch, mut look_batch) = (Vec::new(), Vec::new());
    for period in 0..beams / 100 {
        let t = period as f64 * 0.1;
        hit_batch.clear();
        look_batch.clear();
        for _ in 0..100 {
            let y = rng.random_range(0.0..WIDTH_M);
            // Free path ~ Exp(LAMBDA): a homogeneous field of objects.
            let u: f64 = rng.random();
            let d = -(1.0 - u).ln() / LAMBDA;
            let end = d.min(RANGE_M);
            if d < RANGE_M {
                hit_batch.push(Observation::new(d, y, t));
            }
            sampler.sample_segment_into(
                Point2::new(0.0, y),
                (1.0, 0.0),
                0.0,
                end,
                t,
                &mut look_batch,
            );
        }
        hits.insert_batch(&hit_batch);
        looks.insert_batch(&look_batch);
    }
    (hits, looks)
}

/// The mean and the sample variance (`n - 1` in the denominator) of `v`.
fn mean_and_variance(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    (
        mean,
        v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0),
    )
}

/// Hits density and beam density both fall as `exp(-lambda x)`, so their kernel-smoothed
/// ratio is exactly `lambda` and the presence is `lambda l / (1 + lambda l)` = 1/6 anywhere
/// inside the field. Over R replicates the mean estimate must be within `t_bound(R)` (3.66)
/// standard errors
/// of the mean (from the replicates' own spread) of 1/6; and the reported delta-method
/// standard error must be the right size (the chi-square test of the replicates' variance
/// against its mean, 0.1 % two-sided).
#[test]
fn presence_is_unbiased_for_a_known_hazard() {
    let truth = LAMBDA * ELL_M / (1.0 + LAMBDA * ELL_M);
    let reps = 30;
    let mut est = Vec::new();
    let mut se = Vec::new();
    for r in 0..reps {
        let (hits, looks) = replicate(1000 + r, 40_000);
        // Both stores really subsampled: p well below 1.
        assert!(
            hits.p() < 0.5 && looks.store().p() < 0.5,
            "{} {}",
            hits.p(),
            looks.store().p()
        );
        let map = PresenceMap::new(
            &hits,
            &looks,
            Bandwidth::isotropic(H_M).unwrap(),
            Accuracy::default(),
            PresenceParams::new(ELL_M, 5.0).unwrap(),
        );
        let e = map.at(Point2::new(10.0, 10.0)).unwrap();
        assert!(e.known && e.n_eff > 20.0, "{e:?}");
        est.push(e.presence().unwrap());
        se.push(e.presence_se);
    }
    let n = reps as f64;
    let (mean, var) = mean_and_variance(&est);
    let sem = (var / n).sqrt();
    let sigma2 = se.iter().map(|s| s * s).sum::<f64>() / n;
    let stat = (n - 1.0) * var / sigma2;
    eprintln!(
        "presence: truth {truth:.5}, mean of {reps} {mean:.5}, sem {sem:.5}, sd {:.5}, mean se {:.5}, chi2_29 {stat:.1}",
        var.sqrt(),
        sigma2.sqrt()
    );
    assert!(
        (mean - truth).abs() < t_bound(reps) * sem,
        "mean {mean:.5} vs truth {truth:.5}, sem {sem:.5}"
    );
    // The reported standard error against the replicates' spread: s^2 / sigma^2 is
    // chi-square with R - 1 = 29 degrees of freedom; its 0.05 % and 99.95 % quantiles.
    let chi = ChiSquared::new(n - 1.0).unwrap();
    let (lo, hi) = (chi.inverse_cdf(0.0005), chi.inverse_cdf(0.9995));
    assert!(
        (lo..hi).contains(&stat),
        "chi2 {stat:.1}, sd {:.5}, se {:.5}",
        var.sqrt(),
        sigma2.sqrt()
    );
}

/// Nothing looked at y = 50: the presence there is unknown, not 0; the paper's hits layer
/// says 0 (it cannot tell), the confidence is 0. On a grid, the unknown cells are exactly
/// those whose confidence is below the threshold.
#[test]
fn unlooked_places_are_unknown() {
    let (hits, looks) = replicate(7, 20_000);
    let params = PresenceParams::new(ELL_M, 5.0).unwrap();
    let map = PresenceMap::new(
        &hits,
        &looks,
        Bandwidth::isotropic(H_M).unwrap(),
        Accuracy::default(),
        params,
    );
    let far = map.at(Point2::new(10.0, 50.0)).unwrap();
    assert_eq!(far.presence(), None);
    assert_eq!(far.layer(Layer::Presence), None);
    assert_eq!(far.layer(Layer::Hits), Some(0.0));
    assert!(far.confidence < 1e-6);
    let inside = map.at(Point2::new(10.0, 10.0)).unwrap();
    assert!(inside.presence().is_some());

    let spec = GridSpec::new(Point2::new(0.0, -10.0), 1.0, 30, 40).unwrap();
    let presence = map.grid(Layer::Presence, &spec).unwrap();
    let confidence = map.grid(Layer::Confidence, &spec).unwrap();
    let hits_layer = map.grid(Layer::Hits, &spec).unwrap();
    assert_eq!(hits_layer.unknown_cells(), 0);
    assert_eq!(confidence.unknown_cells(), 0);
    let mut unknown = 0;
    for (k, (&known, &c)) in presence
        .known
        .iter()
        .zip(confidence.values.values())
        .enumerate()
    {
        assert_eq!(known, c >= 5.0, "cell {k}: confidence {c}");
        if !known {
            unknown += 1;
            assert_eq!(presence.values.values()[k], 0.0);
        }
    }
    // Rows well outside the field (y < -3 or y > 23) are unknown; the middle rows known.
    assert!(unknown >= 30 * 12, "{unknown}");
    assert!(presence.known[(10 + 10) * 30 + 10]);
}

/// A map without looks has only the hits layer.
#[test]
fn a_map_without_looks_refuses_the_other_layers() {
    let store = ObservationStore::builder().quota(10).build().unwrap();
    let map = grovemap::ObjectMap::new(
        store,
        grovemap::BandwidthChoice::Fixed(Bandwidth::isotropic(0.3).unwrap()),
    );
    assert_eq!(
        map.presence(PresenceParams::default()).unwrap_err(),
        grovemap::Error::NoLooks
    );
    assert_eq!("Presence".parse::<Layer>().unwrap(), Layer::Presence);
    assert!("free".parse::<Layer>().is_err());
}

/// Under the half-life policy the stores' own `p` is not the inclusion probability: with next
/// to no forgetting (h = 1e9 s) and the hits subsampled twice as hard as the looks, the
/// presence must still be 1/6 and the offered counts those of the stream (it was 0.09 when
/// the map read `p` = 1 for both). The hit count per m^2 at (10, 10) is known: beams enter at
/// 40,000 / 20 m per metre of y, and end per metre with density `lambda exp(-lambda x)`.
#[test]
fn presence_under_the_half_life_policy_weighs_by_the_inclusion_probability() {
    let truth = LAMBDA * ELL_M / (1.0 + LAMBDA * ELL_M);
    let beams = 40_000;
    let hits_truth = beams as f64 / WIDTH_M * LAMBDA * (-LAMBDA * 10.0).exp();
    let reps = 12;
    let (mut est, mut hit_ratio) = (Vec::new(), Vec::new());
    for r in 0..reps {
        let policy = Policy::HalfLife { half_life_s: 1e9 };
        let (hits, looks) = replicate_with(2000 + r, beams, beams / 8, policy);
        let map = PresenceMap::new(
            &hits,
            &looks,
            Bandwidth::isotropic(H_M).unwrap(),
            Accuracy::default(),
            PresenceParams::new(ELL_M, 5.0).unwrap(),
        );
        let e = map.at(Point2::new(10.0, 10.0)).unwrap();
        est.push(e.presence().unwrap());
        hit_ratio.push(e.hits_per_m2 / hits_truth);
    }
    let stats = |v: &[f64]| {
        let (mean, var) = mean_and_variance(v);
        (mean, (var / v.len() as f64).sqrt())
    };
    let (mean, sem) = stats(&est);
    let (ratio, ratio_sem) = stats(&hit_ratio);
    eprintln!(
        "half-life presence: truth {truth:.4}, mean {mean:.4} (sem {sem:.4}); hits per m^2 / truth {ratio:.4} (sem {ratio_sem:.4})"
    );
    assert!(
        (mean - truth).abs() < t_bound(reps) * sem,
        "presence {mean} vs {truth}"
    );
    // The kernel smooths exp(-lambda x) over 1 m: E = truth exp(lambda^2 h^2 / 2) = 1.02.
    let smoothed = (LAMBDA * LAMBDA * H_M * H_M / 2.0).exp();
    assert!(
        (ratio - smoothed).abs() < t_bound(reps) * ratio_sem,
        "hits per m^2 {ratio} of the truth, expected {smoothed}"
    );
}

/// A grid of several blocks (`PresenceMap::grid` works a block of about 2^18 cells at a time,
/// from one snapshot of each store) is `at_many` over all its centres, bit for bit.
#[test]
fn a_layer_grid_of_several_blocks_is_at_many_over_its_centres() {
    // Small stores and a narrow kernel: 274,500 cells, each a few hundred records.
    let (hits, looks) = replicate(3, 2000);
    let params = PresenceParams::new(ELL_M, 5.0).unwrap();
    let map = PresenceMap::new(
        &hits,
        &looks,
        Bandwidth::isotropic(0.3).unwrap(),
        Accuracy::default(),
        params,
    );
    let spec = GridSpec::new(Point2::new(-5.0, -5.0), 0.05, 610, 450).unwrap();
    let centres: Vec<Point2> = (0..450)
        .flat_map(|j| (0..610).map(move |i| spec.cell_center(i, j)))
        .collect();
    let want = map.at_many(&centres).unwrap();
    assert!(want.iter().any(|e| e.presence().is_some_and(|p| p > 0.0)));
    assert!(want.iter().any(|e| e.presence().is_none()));
    for layer in [Layer::Presence, Layer::Confidence] {
        let g = map.grid(layer, &spec).unwrap();
        for (k, e) in want.iter().enumerate() {
            let v = e.layer(layer);
            assert_eq!(g.known[k], v.is_some(), "{layer:?} cell {k}");
            assert_eq!(
                g.values.values()[k].to_bits(),
                v.unwrap_or(0.0).to_bits(),
                "{layer:?} cell {k}"
            );
        }
    }
}
