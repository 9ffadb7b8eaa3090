//! Statistical and exact tests of the half-life policy (`Policy::HalfLife`, Gumbel-top-k
//! keys): survival probability against arrival time, batching, and merging.
//!
//! Every test uses fixed seeds, so it passes or fails deterministically; `LEVEL` is the
//! probability that a test of a correct implementation would fail for seeds drawn at random.
//!
//! - (e) Small `N`, exact: the inclusion probability of each of 12 observations is computed
//!   exactly by enumerating the ordered successive-sampling (Plackett-Luce) draws with weights
//!   `2^(t / h)`, which is what Gumbel-top-k sampling is (Efraimidis-Spirakis / Gumbel-max),
//!   independently of the store's code. Pearson's statistic over the 12 single-observation bins
//!   is compared with the chi-square quantile with 11 degrees of freedom. Each run stores
//!   exactly `C` of them without replacement, so a bin's count has variance `pi (1 - pi)`
//!   per run, below the multinomial `pi (1 - pi / C)`: the statistic's mean is `N - C = 8`
//!   under the null, so the test is conservative. The same test rejects the "inclusion
//!   proportional to weight" model, showing it has power and that inclusion is not
//!   proportional.
//! - (f) Large `N`: a stream of 4000 observations in 200 batches, against a brute-force
//!   oracle (keys from an unrelated generator, a full sort, the top `C`), compared bin by bin
//!   over 10 arrival bins with the two-sample Pearson statistic (equal totals). The per-run
//!   bin counts have a fixed total, and the test checks from the runs themselves that their
//!   dispersion does not exceed the multinomial one (which would make the test liberal).
//!   The threshold approximation is printed beside them.
//! - (g) Merge: two stores merged against one store fed both streams, same style as the core
//!   tests' (d), plus the exact identity (top `C` of the union of keys) and batch invariance.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a panic is a test failure report

use grovemap::{Error, Observation, ObservationStore, Policy, Tag};
use rand::{RngExt as _, SeedableRng as _};
use statrs::distribution::{ChiSquared, ContinuousCDF};

const LEVEL: f64 = 1e-3;

fn critical(dof: usize) -> f64 {
    ChiSquared::new(dof as f64)
        .map(|d| d.inverse_cdf(1.0 - LEVEL))
        .unwrap_or(f64::NAN)
}

fn pearson(observed: &[f64], expected: &[f64]) -> f64 {
    observed
        .iter()
        .zip(expected)
        .map(|(o, e)| (o - e) * (o - e) / e)
        .sum()
}

/// Two-sample Pearson statistic for equal totals: `sum (a - b)^2 / (a + b)`.
fn two_sample(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .filter(|(x, y)| **x + **y > 0.0)
        .map(|(x, y)| (x - y) * (x - y) / (x + y))
        .sum()
}

fn half_life_store(c: usize, h: f64, seed: u64) -> ObservationStore {
    ObservationStore::builder()
        .quota(c)
        .half_life(h)
        .seed(seed)
        .build()
        .unwrap()
}

/// Exact inclusion probabilities of successive sampling of `c` items without replacement with
/// probabilities proportional to `w` among those left, by enumerating every ordered draw.
fn successive_sampling_inclusion(w: &[f64], c: usize) -> Vec<f64> {
    fn go(w: &[f64], c: usize, chosen: &mut Vec<usize>, prob: f64, left: f64, pi: &mut [f64]) {
        if chosen.len() == c {
            for &j in chosen.iter() {
                pi[j] += prob;
            }
            return;
        }
        for j in 0..w.len() {
            if chosen.contains(&j) {
                continue;
            }
            chosen.push(j);
            go(w, c, chosen, prob * w[j] / left, left - w[j], pi);
            chosen.pop();
        }
    }
    let mut pi = vec![0.0; w.len()];
    go(w, c, &mut Vec::new(), 1.0, w.iter().sum(), &mut pi);
    pi
}

#[test]
fn e_small_n_survival_matches_exact_successive_sampling() {
    const N: usize = 12;
    const C: usize = 4;
    const H: f64 = 4.0;
    const RUNS: u64 = 20_000;
    let w: Vec<f64> = (0..N).map(|i| (i as f64 / H).exp2()).collect();
    let pi = successive_sampling_inclusion(&w, C);
    assert!((pi.iter().sum::<f64>() - C as f64).abs() < 1e-12);
    let mut counts = [0.0; N];
    for run in 0..RUNS {
        let mut s = half_life_store(C, H, run);
        let obs: Vec<Observation> = (0..N)
            .map(|i| Observation::new(i as f64, 0.5 * i as f64, i as f64).with_tag(Tag(i as u16)))
            .collect();
        // One observation per period on even runs, three batches of four on odd ones.
        if run % 2 == 0 {
            for o in &obs {
                s.insert(*o).unwrap();
            }
        } else {
            for b in obs.chunks(4) {
                s.insert_batch(b);
            }
        }
        assert_eq!(s.len(), C);
        for o in s.iter() {
            counts[usize::from(o.tag.0)] += 1.0;
        }
    }
    let expected: Vec<f64> = pi.iter().map(|p| p * RUNS as f64).collect();
    let stat = pearson(&counts, &expected);
    eprintln!(
        "(e) chi-square {stat:.2}, critical {:.2}\n    counts {counts:?}\n    exact {expected:?}",
        critical(N - 1)
    );
    assert!(stat < critical(N - 1), "chi-square {stat:.2}");
    // A check of the enumeration, not of the store: the exact survival rises strictly with
    // arrival time (the store's counts are tested against it by the chi-square above).
    for i in 1..N {
        assert!(
            pi[i] > pi[i - 1],
            "the exact enumeration is not monotone: {pi:?}"
        );
    }
    // Not proportional to the weight: the same test rejects pi_i = C w_i / sum w.
    let total_w: f64 = w.iter().sum();
    let proportional: Vec<f64> = w
        .iter()
        .map(|x| C as f64 * x / total_w * RUNS as f64)
        .collect();
    let stat_p = pearson(&counts, &proportional);
    eprintln!("(e) proportional model: chi-square {stat_p:.2}");
    assert!(stat_p > critical(N - 1), "proportional model not rejected");
    // The first draw is exactly proportional: P(the largest key is i) = w_i / sum w.
    let mut first = [0.0; N];
    for run in 0..RUNS {
        let mut s = half_life_store(1, H, 1_000_000 + run);
        for i in 0..N {
            s.insert(Observation::new(0.0, 0.0, i as f64).with_tag(Tag(i as u16)))
                .unwrap();
        }
        first[usize::from(s.iter().next().unwrap().tag.0)] += 1.0;
    }
    let expected_first: Vec<f64> = w.iter().map(|x| x / total_w * RUNS as f64).collect();
    let stat_1 = pearson(&first, &expected_first);
    eprintln!("(e) top-1: chi-square {stat_1:.2}");
    assert!(stat_1 < critical(N - 1), "top-1 chi-square {stat_1:.2}");
}

/// Streams `PERIODS` periods of `N_T` observations at time `a` (period index) tagged with
/// their arrival bin.
const PERIODS: usize = 200;
const N_T: usize = 20;
const BINS: usize = 10;

fn period(a: usize, tag_base: u16) -> Vec<Observation> {
    let tag = Tag(tag_base + (a * BINS / PERIODS) as u16);
    (0..N_T)
        .map(|i| {
            let k = (a * N_T + i) as f64;
            Observation::new(
                (k * 0.618).fract() * 60.0,
                (k * 0.414).fract() * 50.0,
                a as f64,
            )
            .with_tag(tag)
        })
        .collect()
}

/// The threshold (Poisson) approximation of the expected stored count per bin.
fn threshold_approximation(lambda: f64, c: usize) -> Vec<f64> {
    let incl = |tau: f64, t: f64| 1.0 - (-(lambda * t - tau).exp()).exp();
    let total = |tau: f64| -> f64 { (0..PERIODS).map(|a| N_T as f64 * incl(tau, a as f64)).sum() };
    let (mut lo, mut hi) = (-100.0, 100.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if total(mid) > c as f64 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let mut bins = vec![0.0; BINS];
    for a in 0..PERIODS {
        bins[a * BINS / PERIODS] += N_T as f64 * incl(lo, a as f64);
    }
    bins
}

#[test]
fn f_large_n_survival_matches_a_brute_force_oracle() {
    const C: usize = 100;
    const H: f64 = 50.0;
    const RUNS: u64 = 400;
    let lambda = std::f64::consts::LN_2 / H;
    let (mut store_counts, mut oracle_counts) = (vec![0.0; BINS], vec![0.0; BINS]);
    let mut per_run: Vec<[f64; BINS]> = Vec::new();
    for run in 0..RUNS {
        let mut s = half_life_store(C, H, run);
        for a in 0..PERIODS {
            s.insert_batch(&period(a, 0));
        }
        let mut mine = [0.0; BINS];
        for o in s.iter() {
            mine[usize::from(o.tag.0)] += 1.0;
        }
        per_run.push(mine);
        // The oracle: rand's own generator, keys lambda t + Gumbel, a full sort.
        let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(0xA11CE + run);
        let mut keys: Vec<(f64, usize)> = (0..PERIODS * N_T)
            .map(|i| {
                let u: f64 = rng.random::<f64>().max(f64::MIN_POSITIVE);
                (lambda * (i / N_T) as f64 - (-u.ln()).ln(), i / N_T)
            })
            .collect();
        keys.sort_by(|x, y| y.0.total_cmp(&x.0));
        for &(_, a) in &keys[..C] {
            oracle_counts[a * BINS / PERIODS] += 1.0;
        }
        for (b, m) in mine.iter().enumerate() {
            store_counts[b] += m;
        }
    }
    let stat = two_sample(&store_counts, &oracle_counts);
    let approx: Vec<f64> = threshold_approximation(lambda, C)
        .iter()
        .map(|e| e * RUNS as f64)
        .collect();
    eprintln!(
        "(f) two-sample chi-square {stat:.2}, critical {:.2}\n    store  {store_counts:?}\n    oracle {oracle_counts:?}\n    threshold approximation {approx:.0?}",
        critical(BINS - 1)
    );
    assert!(stat < critical(BINS - 1), "chi-square {stat:.2}");
    // Dispersion of the per-run counts relative to multinomial (must not exceed it much, or
    // the chi-square reference would be liberal): sum_b var_b / (mean_b (1 - mean_b / C)).
    let n = per_run.len() as f64;
    let (mut dispersion, mut kurtosis) = (0.0, 0.0f64);
    for b in 0..BINS {
        let m = per_run.iter().map(|r| r[b]).sum::<f64>() / n;
        let v = per_run.iter().map(|r| (r[b] - m).powi(2)).sum::<f64>() / (n - 1.0);
        dispersion += v / (m * (1.0 - m / C as f64));
        kurtosis = kurtosis.max(1.0 / m);
    }
    dispersion /= BINS as f64;
    // Each bin's variance ratio estimated from n runs has standard deviation
    // sqrt((2 + k) / (n - 1)), k the counts' excess kurtosis: about 1 / m for counts of mean m
    // (Poisson's; the per-run means here run from about 2 to 25, so k is not negligible), the
    // largest of the bins taken. The mean of BINS such ratios has at most that standard
    // deviation, whatever their correlation. One-sided at LEVEL: 1 + z sqrt((2 + k)/(n - 1)).
    let z = statrs::distribution::Normal::standard().inverse_cdf(1.0 - LEVEL);
    let limit = 1.0 + z * ((2.0 + kurtosis) / (n - 1.0)).sqrt();
    eprintln!("(f) dispersion relative to multinomial {dispersion:.3} (limit {limit:.3})");
    assert!(dispersion < limit, "dispersion {dispersion} >= {limit}");
    // That survival decays with age is part of the chi-square against the oracle above: the
    // oracle's counts fall more than tenfold from the newest bin to the oldest.
}

#[test]
fn g_merging_half_life_stores_matches_one_store_fed_everything() {
    // Store A: periods 0..200 tagged 0..10; store B: periods 100..200 at the same times,
    // tagged 10..15. The single store gets both streams, period by period.
    const C: usize = 100;
    const H: f64 = 50.0;
    const RUNS: u64 = 400;
    let (mut merged_counts, mut single_counts) = (vec![0.0; 15], vec![0.0; 15]);
    let b_period = |a: usize| -> Vec<Observation> {
        period(a, 0)
            .into_iter()
            .map(|o| {
                let bin = 10 + ((a - 100) * 5 / 100) as u16;
                Observation::new(o.position.y, o.position.x, o.time_s).with_tag(Tag(bin))
            })
            .collect()
    };
    for run in 0..RUNS {
        let mut a = half_life_store(C, H, 3 * run);
        let mut b = half_life_store(C, H, 3 * run + 1);
        let mut single = half_life_store(C, H, 3 * run + 2);
        for t in 0..PERIODS {
            let pa = period(t, 0);
            a.insert_batch(&pa);
            if t >= 100 {
                let pb = b_period(t);
                b.insert_batch(&pb);
                single.insert_batch(&[pa, pb].concat());
            } else {
                single.insert_batch(&pa);
            }
        }
        let merged = if run % 2 == 0 {
            a.merge_from(&b).unwrap();
            a
        } else {
            b.merge_from(&a).unwrap();
            b
        };
        assert_eq!(merged.len(), C);
        assert_eq!(merged.offered(), single.offered());
        for o in merged.iter() {
            merged_counts[usize::from(o.tag.0)] += 1.0;
        }
        for o in single.iter() {
            single_counts[usize::from(o.tag.0)] += 1.0;
        }
    }
    let stat = two_sample(&merged_counts, &single_counts);
    eprintln!(
        "(g) two-sample chi-square {stat:.2}, critical {:.2}\n    merged {merged_counts:?}\n    single {single_counts:?}",
        critical(14)
    );
    assert!(stat < critical(14), "chi-square {stat:.2}");
}

#[test]
fn a_merge_is_exactly_the_top_c_of_the_union() {
    let lambda = std::f64::consts::LN_2 / 30.0;
    let feed = |s: &mut ObservationStore, shift: usize| {
        for t in 0..150 {
            s.insert_batch(&period(t + shift, if shift > 0 { 20 } else { 0 }));
        }
    };
    let build = |quota: Option<usize>, seed: u64| {
        let b = ObservationStore::builder().half_life(30.0).seed(seed);
        match quota {
            Some(c) => b.quota(c).build().unwrap(),
            None => b.build().unwrap(),
        }
    };
    let (mut a, mut au) = (build(Some(200), 1), build(None, 1));
    let (mut b, mut bu) = (build(Some(250), 2), build(None, 2));
    feed(&mut a, 0);
    feed(&mut au, 0);
    feed(&mut b, 50);
    feed(&mut bu, 50);
    a.merge_from(&b).unwrap();
    // The oracle: every key both unbounded twins drew (the same keys: one per observation in
    // order), in A's time frame, the 200 largest.
    let shift = lambda * (bu.time_origin().unwrap() - au.time_origin().unwrap());
    let mut all: Vec<(f64, u16, f64)> = au
        .iter_keyed()
        .map(|(o, k)| (k, o.tag.0, o.time_s))
        .chain(bu.iter_keyed().map(|(o, k)| (k + shift, o.tag.0, o.time_s)))
        .collect();
    all.sort_by(|x, y| y.0.total_cmp(&x.0));
    all.truncate(200);
    let mut got: Vec<(f64, u16, f64)> = a
        .iter_keyed()
        .map(|(o, k)| (k, o.tag.0, o.time_s))
        .collect();
    got.sort_by(|x, y| y.0.total_cmp(&x.0));
    assert_eq!(got, all);
    assert!(got.iter().any(|g| g.1 >= 20) && got.iter().any(|g| g.1 < 20));
}

#[test]
fn batching_does_not_change_the_stored_set() {
    let obs: Vec<Observation> = (0..3000)
        .map(|i| Observation::new((i % 97) as f64, (i % 13) as f64, i as f64 * 0.01))
        .collect();
    let mut one = half_life_store(300, 2.0, 9);
    let mut batched = half_life_store(300, 2.0, 9);
    for o in &obs {
        one.insert(*o).unwrap();
    }
    for chunk in obs.chunks(37) {
        batched.insert_batch(chunk);
    }
    let sorted = |s: &ObservationStore| {
        let mut v: Vec<(f64, f64)> = s.iter_keyed().map(|(o, k)| (k, o.time_s)).collect();
        v.sort_by(|x, y| x.0.total_cmp(&y.0));
        v
    };
    assert_eq!(sorted(&one), sorted(&batched));
    assert_eq!(one.key_threshold(), batched.key_threshold());
    assert_eq!(one.p(), 1.0);
}

#[test]
fn stores_with_different_policies_do_not_merge() {
    let mut a = half_life_store(10, 60.0, 1);
    let b = half_life_store(10, 300.0, 2);
    let e = a.merge_from(&b).unwrap_err();
    assert!(matches!(e, Error::PolicyMismatch { .. }), "{e:?}");
    assert!(e.to_string().contains("half-life 300 s"), "{e}");
    let c = ObservationStore::builder().quota(10).build().unwrap();
    assert!(matches!(
        a.merge_from(&c),
        Err(Error::PolicyMismatch { .. })
    ));
    let mut c = c;
    assert!(matches!(
        c.merge_from(&a),
        Err(Error::PolicyMismatch { .. })
    ));
    let naive = ObservationStore::builder()
        .quota(10)
        .policy(Policy::NaiveRecursive)
        .build()
        .unwrap();
    assert!(matches!(
        a.merge_from(&naive),
        Err(Error::IncompatibleStores { .. })
    ));
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY, 1e-9] {
        assert!(
            ObservationStore::builder().half_life(bad).build().is_err(),
            "{bad}"
        );
    }
}

#[test]
fn keys_cost_eight_bytes_per_stored_observation_plus_a_record_per_cell() {
    let obs: Vec<Observation> = (0..40_000)
        .map(|i| {
            let k = i as f64;
            Observation::new(
                (k * 0.618).fract() * 60.0,
                (k * 0.414).fract() * 50.0,
                k * 1e-3,
            )
        })
        .collect();
    let mut eq = ObservationStore::builder().quota(10_000).build().unwrap();
    let mut hl = half_life_store(10_000, 5.0, 0);
    for b in obs.chunks(100) {
        eq.insert_batch(b);
        hl.insert_batch(b);
    }
    let per = |s: &ObservationStore| s.memory_bytes() as f64 / s.len() as f64;
    let extra = per(&hl) - per(&eq);
    eprintln!(
        "memory per stored observation: alpha = 1 {:.2} B, half-life {:.2} B (+{extra:.2})",
        per(&eq),
        per(&hl)
    );
    // Per observation: 8 bytes of key with the bucket's spare capacity (at most a third more:
    // 10.7 B) and one run minimum per 32 keys in a doubling vector (0.5 B at most); per cell,
    // the key record (56 B) in a doubling vector (112 B at most) and the min tree (16 B or
    // less). The 10^4 observations spread over the 60 m x 50 m square in default 2 m cells,
    // 750 cells, 13.3 observations each: 128 / 13.3 = 9.6 B. So 8 < extra < 20.8.
    assert!((8.0..20.8).contains(&extra), "extra {extra}");
}

/// (h) The Horvitz-Thompson total: `C / inclusion_probability(t_ref)` estimates the
/// recency-weighted count of everything offered, `W = sum 2^-((t_ref - t) / h)`. The stored
/// count is `sum pi_i` and, while `pi` is small, `pi_i = 2^-((t_ref - t_i) / h) pi(t_ref)` to
/// first order; the second-order term `pi (1 - pi / 2)` makes the newest weigh up to
/// `pi(t_ref) / 2` too much, so that bounds the bias. The threshold is the C-th largest key, so
/// the estimate's relative standard deviation is `1 / sqrt(C)` (the order statistic); the
/// tolerance adds four of them. With next to no forgetting (h = 1e9 s) `W` is the offered
/// count, as for the equal-probability policy's `C / p`. The last run stamps in Unix time
/// (from 1.7e9 s): the probability depends on times relative to the store's time origin only.
#[test]
fn h_the_inclusion_probability_gives_the_recency_weighted_total() {
    let c = 2000;
    for (h, seed, t0) in [
        (1e9, 11, 0.0),
        (20.0, 12, 0.0),
        (5.0, 13, 0.0),
        (20.0, 14, 1.7e9),
    ] {
        let mut s = half_life_store(c, h, seed);
        let lambda = std::f64::consts::LN_2 / h;
        let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(seed);
        let mut times = Vec::new();
        // 100 s at 10 Hz, 300 to 700 observations a period.
        for k in 0..1000 {
            let t = t0 + 0.1 * f64::from(k);
            let n = rng.random_range(300..700);
            let batch: Vec<_> = (0..n)
                .map(|i| Observation::new(f64::from(i) * 0.01, 0.0, t))
                .collect();
            times.extend(std::iter::repeat_n(t, batch.len()));
            s.insert_batch(&batch);
        }
        let t_ref = s.newest_time().unwrap();
        assert!((t_ref - t0 - 99.9).abs() < 1e-4, "{t_ref}"); // f32 offsets
        let w: f64 = times.iter().map(|&t| (-lambda * (t_ref - t)).exp()).sum();
        let pi = s.inclusion_probability(t_ref);
        let estimate = c as f64 / pi;
        let tol = pi / 2.0 + 4.0 / (c as f64).sqrt();
        eprintln!(
            "h {h} s: W {w:.0}, C / pi(t_ref) {estimate:.0} (pi {pi:.4}), tolerance {tol:.3}"
        );
        assert!((estimate / w - 1.0).abs() < tol, "h {h}: {estimate} vs {w}");
        assert!(
            pi < 0.2,
            "the test needs a small inclusion probability: {pi}"
        );
    }
    // Below the quota everything is kept.
    let mut s = half_life_store(c, 10.0, 1);
    s.insert_batch(&[Observation::new(0.0, 0.0, 0.0)]);
    assert_eq!(s.inclusion_probability(0.0), 1.0);
}
