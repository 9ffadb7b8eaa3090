//! Save, restore, continue: bit-identical to an uninterrupted run, for every policy.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a panic is a test failure report

use grovemap::{
    Error, Observation, ObservationStore, Point2, Policy, Quota, StoreBuilder, StoreSnapshot, Tag,
};
use rand::{RngExt as _, SeedableRng as _};

/// Batch `k` of a seeded stream: clustered hits that move across a 60 m field over time (so
/// index cells empty and new ones appear), a few invalid observations, varying sizes.
fn batch(k: usize) -> Vec<Observation> {
    let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(1000 + k as u64);
    let n = rng.random_range(1..80);
    let cx = (k as f64 * 0.2) % 60.0;
    (0..n)
        .map(|i| {
            if i == 7 && k.is_multiple_of(5) {
                return Observation::new(f64::NAN, 0.0, 0.0);
            }
            let o = Observation::new(
                cx + rng.random_range(-3.0..3.0),
                rng.random_range(-10.0..10.0),
                k as f64 * 0.1,
            );
            o.with_tag(Tag(rng.random_range(0..4)))
        })
        .collect()
}

fn build(b: StoreBuilder) -> ObservationStore {
    b.cell_size(0.7).seed(99).build().unwrap()
}

fn check(b: StoreBuilder) {
    let mut a = build(b.clone());
    for k in 0..300 {
        a.insert_batch(&batch(k));
    }
    let mut half = build(b);
    for k in 0..150 {
        half.insert_batch(&batch(k));
    }
    let snap = half.snapshot();
    let mut r = ObservationStore::from_snapshot(&snap).unwrap();
    assert_eq!(r.snapshot(), snap);
    for k in 150..300 {
        r.insert_batch(&batch(k));
    }
    let (oa, or): (Vec<_>, Vec<_>) = (a.iter().collect(), r.iter().collect());
    assert_eq!(oa, or);
    assert_eq!(a.p().to_bits(), r.p().to_bits());
    assert_eq!(
        (a.offered(), a.rejected_invalid(), a.periods(), a.len()),
        (r.offered(), r.rejected_invalid(), r.periods(), r.len())
    );
    let bits = |s: &ObservationStore| {
        s.spread()
            .map(|(m, (sx, sy))| [m.x, m.y, sx, sy].map(f64::to_bits))
    };
    assert_eq!(bits(&a), bits(&r));
    assert_eq!(a.snapshot(), r.snapshot());
}

#[test]
fn bounded_alpha_1_continues_exactly() {
    check(ObservationStore::builder().quota(500));
}

#[test]
fn bounded_alpha_0_7_continues_exactly() {
    check(ObservationStore::builder().quota(500).alpha(0.7));
}

#[test]
fn naive_continues_exactly() {
    check(
        ObservationStore::builder()
            .quota(500)
            .policy(Policy::NaiveRecursive),
    );
}

#[test]
fn half_life_continues_exactly() {
    // A half-life of 2 s over a 30 s stream: the store churns (keys are evicted throughout).
    check(ObservationStore::builder().quota(500).half_life(2.0));
    check(ObservationStore::builder().unbounded().half_life(60.0));
}

#[test]
fn a_merged_half_life_store_continues_exactly() {
    let mut a = build(ObservationStore::builder().quota(400).half_life(5.0));
    let mut other = ObservationStore::builder()
        .quota(300)
        .half_life(5.0)
        .seed(5)
        .build()
        .unwrap();
    for k in 0..60 {
        other.insert_batch(&batch(k + 500));
    }
    for k in 0..100 {
        a.insert_batch(&batch(k));
    }
    a.merge_from(&other).unwrap();
    let mut r = ObservationStore::from_snapshot(&a.snapshot()).unwrap();
    for k in 100..200 {
        a.insert_batch(&batch(k));
        r.insert_batch(&batch(k));
    }
    assert_eq!(a.snapshot(), r.snapshot());
}

#[test]
fn half_life_snapshots_are_checked() {
    let mut s = build(ObservationStore::builder().quota(50).half_life(1.0));
    for k in 0..20 {
        s.insert_batch(&batch(k));
    }
    let good = s.snapshot();
    assert_eq!(good.key.len(), good.len());
    let mut b = good.clone();
    b.key.pop();
    assert!(matches!(
        ObservationStore::from_snapshot(&b),
        Err(Error::LengthMismatch {
            what: "snapshot column key",
            ..
        })
    ));
    let mut b = good.clone();
    b.key[2] = f64::NAN;
    refused(&b, "record key");
    let mut b = good.clone();
    b.p = 0.5;
    refused(&b, "p");
    let mut b = good.clone();
    b.policy = Policy::HalfLife { half_life_s: 0.0 };
    refused(&b, "settings");
    // Keys under a policy without keys.
    let mut b = good;
    b.policy = Policy::EqualProbability { alpha: 1.0 };
    assert!(matches!(
        ObservationStore::from_snapshot(&b),
        Err(Error::LengthMismatch {
            what: "snapshot column key",
            ..
        })
    ));
}

#[test]
fn unbounded_continues_exactly() {
    check(ObservationStore::builder().unbounded());
}

#[test]
fn the_stream_does_churn_the_index() {
    // The continuation tests are only meaningful if the store overflowed and cells emptied.
    let mut s = build(ObservationStore::builder().quota(500));
    for k in 0..150 {
        s.insert_batch(&batch(k));
    }
    assert_eq!(s.len(), 500);
    assert!(s.p() < 0.2, "p = {}", s.p());
    assert!(s.rejected_invalid() > 0);
    assert!(s.iter().any(|o| o.position.x > 20.0) && s.iter().any(|o| o.position.x < 10.0));
}

#[test]
fn a_merged_store_continues_exactly() {
    let mut a = build(ObservationStore::builder().quota(400));
    let mut other = ObservationStore::builder()
        .quota(300)
        .seed(5)
        .build()
        .unwrap();
    for k in 0..60 {
        other.insert_batch(&batch(k + 500));
    }
    for k in 0..100 {
        a.insert_batch(&batch(k));
    }
    a.merge_from(&other).unwrap();
    let mut r = ObservationStore::from_snapshot(&a.snapshot()).unwrap();
    for k in 100..200 {
        a.insert_batch(&batch(k));
        r.insert_batch(&batch(k));
    }
    assert_eq!(a.snapshot(), r.snapshot());
}

fn good() -> StoreSnapshot {
    let mut s = build(ObservationStore::builder().quota(50));
    for k in 0..20 {
        s.insert_batch(&batch(k));
    }
    s.snapshot()
}

fn refused(s: &StoreSnapshot, what: &str) {
    match ObservationStore::from_snapshot(s) {
        Err(Error::InvalidSnapshot { what: w, .. }) => assert_eq!(w, what),
        other => panic!("expected an invalid snapshot ({what}), got {other:?}"),
    }
}

#[test]
fn inconsistent_snapshots_are_refused_with_the_field_named() {
    let s = good();
    assert!(ObservationStore::from_snapshot(&s).is_ok());
    let mut b = s.clone();
    b.t_s.pop();
    assert!(matches!(
        ObservationStore::from_snapshot(&b),
        Err(Error::LengthMismatch {
            what: "snapshot column t",
            ..
        })
    ));
    let mut b = s.clone();
    b.p = 1.5;
    refused(&b, "p");
    b.p = f64::NAN;
    refused(&b, "p");
    let mut b = s.clone();
    b.quota = Quota::Bounded(10);
    refused(&b, "records");
    b.quota = Quota::Bounded(0);
    refused(&b, "settings");
    let mut b = s.clone();
    b.policy = Policy::EqualProbability { alpha: -1.0 };
    refused(&b, "settings");
    let mut b = s.clone();
    b.policy = Policy::NaiveRecursive;
    refused(&b, "p");
    let mut b = s.clone();
    b.offered = 10;
    refused(&b, "records");
    let mut b = s.clone();
    b.periods = b.offered + 1;
    refused(&b, "periods");
    let mut b = s.clone();
    b.origin = None;
    refused(&b, "origin");
    let mut b = s.clone();
    b.x_q[3] = i64::MAX;
    let e = ObservationStore::from_snapshot(&b).unwrap_err();
    assert!(e.to_string().contains("record x of record 3"), "{e}");
    let mut b = s.clone();
    // 0.7 m cells: 2e5 m is 1.9e10 quanta, beyond the offset limit.
    b.y_q[4] = 19_000_000_000;
    refused(&b, "record y");
    let mut b = s.clone();
    b.y_q[4] = -i64::MAX;
    refused(&b, "record y");
    let mut b = s.clone();
    b.t_s[0] = f32::NAN;
    refused(&b, "record t");
    let mut b = s.clone();
    b.rng_state = [0; 4];
    refused(&b, "random generator state");
    let mut b = s.clone();
    b.moment_sums[2] = f64::INFINITY;
    refused(&b, "moment sums");
    // Sums no run of these records could have gathered (beyond their rounding bound).
    let mut b = s.clone();
    b.moment_sums[0] += 1e10;
    refused(&b, "moment sums");
    let mut b = s.clone();
    b.moment_sums = [0.0; 4];
    if s.moment_sums.iter().any(|v| v.abs() > 1.0) {
        refused(&b, "moment sums");
    }
    let mut b = s;
    b.cell_m = 0.0;
    refused(&b, "settings");
}

/// Stored positions are quanta of `cell / 65536`, read back at the quantum's centre: within
/// half a quantum of the input, and a read-back observation inserted again (into a store with
/// the same frame and cell size) is stored with the same quanta, far from the origin too.
#[test]
fn positions_are_quantised_within_half_a_quantum_and_reinsert_exactly() {
    let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(31);
    for (cell, centre) in [(0.7, 0.0), (2.0, 5.0e4), (0.013, -3.3e3)] {
        let frame = |b: StoreBuilder| {
            b.cell_size(cell)
                .origin(Point2::new(centre, centre))
                .seed(1)
        };
        let mut a = frame(ObservationStore::builder()).build().unwrap();
        let quantum = cell / 65536.0;
        let input: Vec<Observation> = (0..3000)
            .map(|i| {
                let spread = if i % 2 == 0 { 40.0 } else { 9.0e4 };
                Observation::new(
                    centre + rng.random_range(-spread..spread),
                    centre + rng.random_range(-spread..spread),
                    i as f64,
                )
            })
            .collect();
        a.insert_batch(&input);
        let stored: Vec<Observation> = a.iter().collect();
        assert_eq!(stored.len(), input.len());
        // Unbounded, one batch: the store holds every input; match them by time stamp.
        for o in &stored {
            let inp = &input[o.time_s as usize];
            for (got, want) in [
                (o.position.x, inp.position.x),
                (o.position.y, inp.position.y),
            ] {
                // Half a quantum, plus the rounding of world coordinates near 9e4 m.
                assert!(
                    (got - want).abs() <= 0.5 * quantum + 1e-10,
                    "cell {cell}: {got} for {want}, quantum {quantum}"
                );
            }
        }
        let mut b = frame(ObservationStore::builder()).build().unwrap();
        b.insert_batch(&stored);
        let (sa, sb) = (a.snapshot(), b.snapshot());
        assert_eq!(sa.x_q, sb.x_q, "cell {cell}");
        assert_eq!(sa.y_q, sb.y_q, "cell {cell}");
        assert_eq!(b.iter().collect::<Vec<_>>(), stored);
        for (i, o) in stored.iter().enumerate() {
            let (x, y) = sa.position_m(i);
            assert_eq!((x + centre, y + centre), (o.position.x, o.position.y));
        }
    }
}
