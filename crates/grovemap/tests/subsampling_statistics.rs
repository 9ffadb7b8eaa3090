//! Statistical tests of Algorithm 1 (paper, Section 3): equal inclusion probability for
//! `alpha = 1`, the failure of naive recursive subsampling, forgetting for `alpha < 1`, and
//! merging, with `alpha = 1` (d) and under forgetting (h).
//!
//! Every test uses fixed seeds, so it passes or fails deterministically. The significance
//! level `LEVEL` is the probability that a test of a correct implementation would fail for a
//! seed drawn at random.
//!
//! Set-up: `RUNS` independent stores, each offered `PERIODS` periods of `N_T` observations;
//! the observations of period `a` are tagged with their arrival bin `a * BINS / PERIODS`.
//! Under the null hypothesis "inclusion does not depend on arrival", the stored observations
//! of all runs fall into the `BINS` equal-sized bins with equal probability. The Pearson
//! statistic is compared with the chi-square quantile with `BINS - 1` degrees of freedom.
//! Within one run the stored set is a sample without replacement (fixed total `C`), whose bin
//! counts vary less than multinomial ones, so the multinomial chi-square is conservative
//! (it can only under-reject) — which is why test (b) shows that the same test does reject
//! the biased scheme.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a panic is a test failure report

use grovemap::{Observation, ObservationStore, Policy, Tag};
use statrs::distribution::{ChiSquared, ContinuousCDF};

const RUNS: u64 = 400;
const PERIODS: usize = 200;
const N_T: usize = 20;
const C: usize = 200;
const BINS: usize = 10;
const LEVEL: f64 = 1e-3;

/// Streams `PERIODS` tagged periods into `store`; returns `p` after each period.
fn stream(store: &mut ObservationStore, run: u64) -> Vec<f64> {
    stream_of(store, run, N_T)
}

/// [`stream`] with `n_t` observations a period.
fn stream_of(store: &mut ObservationStore, run: u64, n_t: usize) -> Vec<f64> {
    let mut ps = Vec::with_capacity(PERIODS);
    for a in 0..PERIODS {
        let tag = Tag((a * BINS / PERIODS) as u16);
        let batch: Vec<Observation> = (0..n_t)
            .map(|i| {
                // Positions are irrelevant to the subsampler; spread them to exercise the index.
                let k = (run as usize * 7919 + a * n_t + i) as f64;
                Observation::new(
                    (k * 0.618).fract() * 60.0,
                    (k * 0.414).fract() * 50.0,
                    a as f64,
                )
                .with_tag(tag)
            })
            .collect();
        let report = store.insert_batch(&batch);
        assert_eq!(report.invalid, 0);
        ps.push(store.p());
    }
    ps
}

fn bin_counts(store: &ObservationStore, counts: &mut [f64]) {
    for o in store.iter() {
        counts[usize::from(o.tag.0)] += 1.0;
    }
}

fn chi_square(observed: &[f64], expected: &[f64]) -> f64 {
    observed
        .iter()
        .zip(expected)
        .map(|(o, e)| (o - e) * (o - e) / e)
        .sum()
}

fn critical(dof: usize) -> f64 {
    ChiSquared::new(dof as f64)
        .map(|d| d.inverse_cdf(1.0 - LEVEL))
        .unwrap_or(f64::NAN)
}

fn store(policy: Policy, seed: u64) -> ObservationStore {
    ObservationStore::builder()
        .quota(C)
        .policy(policy)
        .seed(seed)
        .build()
        .unwrap()
}

#[test]
fn a_equal_probability_is_independent_of_arrival_and_matches_p() {
    let mut counts = vec![0.0; BINS];
    let mut inv_p = Vec::new();
    for run in 0..RUNS {
        let mut s = store(Policy::EqualProbability { alpha: 1.0 }, run);
        stream(&mut s, run);
        assert_eq!(s.len(), C);
        bin_counts(&s, &mut counts);
        inv_p.push(1.0 / s.p());
    }
    let total: f64 = counts.iter().sum();
    let expected = vec![total / BINS as f64; BINS];
    let stat = chi_square(&counts, &expected);
    eprintln!(
        "(a) chi-square {stat:.2}, critical {:.2}, counts {counts:?}",
        critical(BINS - 1)
    );
    assert!(
        stat < critical(BINS - 1),
        "chi-square {stat:.2} >= {:.2}; counts {counts:?}",
        critical(BINS - 1)
    );
    // 1/p is a martingale, E[1/p_{s+1} | p_s] = E[(C + A_s) / (C p_s)] = 1/p_s + n_t / C, so
    // E[1/p_T] = offered / C exactly. Check the sample mean of 1/p within 4 standard errors
    // (two-sided 6e-5).
    let offered = (PERIODS * N_T) as f64;
    let m = inv_p.iter().sum::<f64>() / inv_p.len() as f64;
    let var = inv_p.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (inv_p.len() - 1) as f64;
    let se = (var / inv_p.len() as f64).sqrt();
    let target = offered / C as f64;
    eprintln!("(a) mean 1/p {m:.4} (se {se:.4}), offered/C {target}");
    assert!(
        (m - target).abs() < 4.0 * se.max(1e-12),
        "mean 1/p {m} vs offered/C {target} (se {se})"
    );
}

#[test]
fn b_naive_recursive_subsampling_fails_the_same_test() {
    let mut counts = vec![0.0; BINS];
    for run in 0..RUNS {
        let mut s = store(Policy::NaiveRecursive, run);
        stream(&mut s, run);
        bin_counts(&s, &mut counts);
    }
    let total: f64 = counts.iter().sum();
    let expected = vec![total / BINS as f64; BINS];
    let stat = chi_square(&counts, &expected);
    eprintln!("(b) chi-square {stat:.2}, counts {counts:?}");
    assert!(
        stat > critical(BINS - 1),
        "naive scheme passed: chi-square {stat:.2}; counts {counts:?}"
    );
    // And the bias is the one the paper describes: recent observations dominate.
    assert!(counts[BINS - 1] > 10.0 * counts[0], "counts {counts:?}");
}

#[test]
fn c_forgetting_factor_favours_recent_observations_as_documented() {
    let alpha = 0.5;
    let mut counts = vec![0.0; BINS];
    let mut predicted = [0.0; BINS];
    let mut run_totals = Vec::new();
    for run in 0..RUNS {
        let mut s = store(Policy::EqualProbability { alpha }, run);
        let ps = stream(&mut s, run);
        bin_counts(&s, &mut counts);
        // P(stored | a) from the run's own p's ([`survival`]).
        let mut run_total = 0.0;
        for (a, v) in survival(&ps, alpha).iter().enumerate() {
            let e = N_T as f64 * v;
            predicted[a * BINS / PERIODS] += e;
            run_total += e;
        }
        run_totals.push(run_total / C as f64);
    }
    // Monotone rise with arrival time.
    for b in 1..BINS {
        assert!(
            counts[b] > counts[b - 1],
            "not increasing at bin {b}: {counts:?}"
        );
    }
    // The documented survival formula predicts the counts (scaled to the same total).
    let total: f64 = counts.iter().sum();
    let scale = total / predicted.iter().sum::<f64>();
    let expected: Vec<f64> = predicted.iter().map(|e| e * scale).collect();
    let stat = chi_square(&counts, &expected);
    eprintln!("(c) chi-square {stat:.2}, scale {scale:.4}, counts {counts:?}");
    assert!(
        stat < critical(BINS - 1),
        "chi-square {stat:.2}; counts {counts:?}; expected {expected:?}"
    );
    // The formula's total, run by run, against the C each run holds: the mean ratio within 4
    // standard errors (two-sided 6e-5) of 1, give or take the O(1/C) terms the formula
    // ignores (allowed up to 1/C, 0.5 % here).
    let n = run_totals.len() as f64;
    let mean = run_totals.iter().sum::<f64>() / n;
    let se = (run_totals.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0) / n).sqrt();
    eprintln!("(c) predicted total / C: mean {mean:.5}, se {se:.5}, scale {scale:.4}");
    assert!(
        (mean - 1.0).abs() < 4.0 * se + 1.0 / C as f64,
        "predicted total / C {mean} (se {se})"
    );
}

#[test]
fn d_merging_keeps_equal_probability() {
    // Store A is offered the full stream (bins 0..10), store B a half-length stream whose
    // observations are tagged 10..15: both streams have 400 observations per bin.
    let mut counts = vec![0.0; BINS + BINS / 2];
    for run in 0..RUNS {
        let mut a = store(Policy::EqualProbability { alpha: 1.0 }, 2 * run);
        stream(&mut a, run);
        let mut b = store(Policy::EqualProbability { alpha: 1.0 }, 2 * run + 1);
        stream_b(&mut b);
        // Merge in both directions on alternate runs: the rule must not care which is `self`.
        let merged = if run % 2 == 0 {
            a.merge_from(&b).unwrap();
            a
        } else {
            b.merge_from(&a).unwrap();
            b
        };
        assert_eq!(merged.len(), C);
        assert_eq!(merged.offered(), (PERIODS * N_T + PERIODS / 2 * N_T) as u64);
        for o in merged.iter() {
            counts[usize::from(o.tag.0)] += 1.0;
        }
    }
    let total: f64 = counts.iter().sum();
    let expected = vec![total / counts.len() as f64; counts.len()];
    let stat = chi_square(&counts, &expected);
    eprintln!("(d) chi-square {stat:.2}, counts {counts:?}");
    assert!(
        stat < critical(counts.len() - 1),
        "chi-square {stat:.2} >= {:.2}; counts {counts:?}",
        critical(counts.len() - 1)
    );
}

/// The merge tests' second stream: half as many periods of `N_T`, tagged `BINS..BINS + 5`;
/// returns `p` after each period.
fn stream_b(b: &mut ObservationStore) -> Vec<f64> {
    (0..PERIODS / 2)
        .map(|period| {
            let tag = Tag((BINS + period * BINS / PERIODS) as u16);
            let batch: Vec<Observation> = (0..N_T)
                .map(|i| Observation::new(i as f64, period as f64 * 0.1, 1e3).with_tag(tag))
                .collect();
            b.insert_batch(&batch);
            b.p()
        })
        .collect()
}

/// `P(stored | arrival period a)` for each period of a store whose `p` after each period was
/// `ps`, under `alpha` (test (c)'s formula): `rho_s` from `p_{s+1} = p_s rho_s^alpha`, and
/// `prod_{s<a} rho_s^alpha prod_{s>=a} rho_s`.
fn survival(ps: &[f64], alpha: f64) -> Vec<f64> {
    let mut prev = 1.0;
    let rho: Vec<f64> = ps
        .iter()
        .map(|&p| {
            let r = (p / prev).powf(1.0 / alpha);
            prev = p;
            r
        })
        .collect();
    let mut suffix = vec![1.0; rho.len() + 1];
    for s in (0..rho.len()).rev() {
        suffix[s] = suffix[s + 1] * rho[s];
    }
    let mut p_arrival = 1.0;
    (0..rho.len())
        .map(|a| {
            let v = p_arrival * suffix[a];
            p_arrival *= rho[a].powf(alpha);
            v
        })
        .collect()
}

#[test]
fn h_merging_under_forgetting_follows_both_stores_survival() {
    // As (d), under alpha = 0.5: A gets the full stream (bins 0..10), B a half-length one
    // (tags 10..15), then A.merge_from(&B). The rule: each store is thinned to the common
    // p = min(p_A, p_B) (an observation of A kept with p / p_A), and the union subsampled
    // uniformly to C. So an observation of A that arrived in period a is in the result with
    // probability survival_A(a) p / p_A times a factor common to all, and one of B likewise:
    // per run the predicted counts are those, scaled to the C the result holds. Pearson's
    // statistic of the counts over all runs against the predictions (14 degrees of freedom;
    // conservative, as the runs sample without replacement).
    const ALPHA: f64 = 0.5;
    let n = BINS + BINS / 2;
    let (mut counts, mut expected) = (vec![0.0; n], vec![0.0; n]);
    for run in 0..RUNS {
        let mut a = store(Policy::EqualProbability { alpha: ALPHA }, 2 * run);
        let ps_a = stream(&mut a, run);
        let mut b = store(Policy::EqualProbability { alpha: ALPHA }, 2 * run + 1);
        let ps_b = stream_b(&mut b);
        let p = a.p().min(b.p());
        let mut pred = vec![0.0; n];
        for (k, v) in survival(&ps_a, ALPHA).iter().enumerate() {
            pred[k * BINS / PERIODS] += N_T as f64 * v * p / a.p();
        }
        for (k, v) in survival(&ps_b, ALPHA).iter().enumerate() {
            pred[BINS + k * BINS / PERIODS] += N_T as f64 * v * p / b.p();
        }
        a.merge_from(&b).unwrap();
        assert_eq!(a.len(), C);
        let scale = C as f64 / pred.iter().sum::<f64>();
        for (e, v) in expected.iter_mut().zip(&pred) {
            *e += v * scale;
        }
        bin_counts(&a, &mut counts);
    }
    let stat = chi_square(&counts, &expected);
    eprintln!(
        "(h) chi-square {stat:.2}, critical {:.2}\n    counts   {counts:?}\n    expected {expected:.0?}",
        critical(n - 1)
    );
    assert!(
        stat < critical(n - 1),
        "chi-square {stat:.2}; counts {counts:?}; expected {expected:?}"
    );
    // Power: the same statistic rejects a merge that ignored the thinning (each store's
    // survival alone, scaled to C), so the test sees the p / p_A factors.
    let mut wrong = vec![0.0; n];
    for run in 0..RUNS {
        let mut a = store(Policy::EqualProbability { alpha: ALPHA }, 2 * run);
        let ps_a = stream(&mut a, run);
        let mut pred = vec![0.0; n];
        for (k, v) in survival(&ps_a, ALPHA).iter().enumerate() {
            pred[k * BINS / PERIODS] += N_T as f64 * v;
        }
        let mut b = store(Policy::EqualProbability { alpha: ALPHA }, 2 * run + 1);
        let ps_b = stream_b(&mut b);
        for (k, v) in survival(&ps_b, ALPHA).iter().enumerate() {
            pred[BINS + k * BINS / PERIODS] += N_T as f64 * v;
        }
        let scale = C as f64 / pred.iter().sum::<f64>();
        for (e, v) in wrong.iter_mut().zip(&pred) {
            *e += v * scale;
        }
    }
    let stat_wrong = chi_square(&counts, &wrong);
    eprintln!("(h) against the merge without thinning: chi-square {stat_wrong:.2}");
    assert!(stat_wrong > critical(n - 1), "no power: {stat_wrong:.2}");
}

/// Quotas above 16,384 keep their records in a bucket per cell, smaller ones in one sorted
/// vector (the store's two index layouts, which evict through different code). The tests
/// above run the packed layout (C = 200); this one repeats (a) and (b) at C = 20,000 for the
/// bucket layout: 5 runs of 200 periods of 1000 observations (100,000 stored in all), the same
/// Pearson statistic over the arrival bins.
#[test]
fn e_the_bucket_layout_of_large_quotas_keeps_equal_probability() {
    const BIG_C: usize = 20_000;
    const BIG_N_T: usize = 1000;
    let run_counts = |policy: Policy| {
        let mut counts = vec![0.0; BINS];
        for run in 0..5u64 {
            let mut s = ObservationStore::builder()
                .quota(BIG_C)
                .policy(policy)
                .seed(1000 + run)
                .build()
                .unwrap();
            stream_of(&mut s, run, BIG_N_T);
            assert_eq!(s.len(), BIG_C);
            bin_counts(&s, &mut counts);
        }
        let total: f64 = counts.iter().sum();
        let expected = vec![total / BINS as f64; BINS];
        (chi_square(&counts, &expected), counts)
    };
    let (stat, counts) = run_counts(Policy::EqualProbability { alpha: 1.0 });
    eprintln!("(e) chi-square {stat:.2}, counts {counts:?}");
    assert!(
        stat < critical(BINS - 1),
        "chi-square {stat:.2} >= {:.2}; counts {counts:?}",
        critical(BINS - 1)
    );
    let (stat, counts) = run_counts(Policy::NaiveRecursive);
    eprintln!("(e) naive: chi-square {stat:.2}, counts {counts:?}");
    assert!(stat > critical(BINS - 1), "naive scheme passed: {counts:?}");
}
