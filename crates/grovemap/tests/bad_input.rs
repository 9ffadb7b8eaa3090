//! Bad input gets a typed error naming the value, and never loses what is already stored.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a panic is a test failure report

use grovemap::{
    Accuracy, Bandwidth, Error, Kde, Observation, ObservationStore, Point2, Policy, store,
};

#[test]
fn invalid_observations_are_reported_and_the_rest_stored() {
    let mut s = ObservationStore::builder()
        .quota(10)
        .seed(1)
        .build()
        .unwrap();
    s.insert(Observation::new(1.0, 1.0, 0.0)).unwrap();
    let batch = [
        Observation::new(2.0, 2.0, 1.0),
        Observation::new(f64::NAN, 2.0, 1.0),
        Observation::new(3.0, f64::INFINITY, 1.0),
        Observation::new(3.0, 3.0, f64::NEG_INFINITY),
        Observation::new(2.0e6, 3.0, 1.0),
        Observation::new(4.0, 4.0, 1.0),
    ];
    let r = s.insert_batch(&batch);
    assert_eq!((r.offered, r.invalid, r.stored), (6, 4, 2));
    assert_eq!(s.len(), 3);
    assert_eq!(s.rejected_invalid(), 4);
    assert_eq!(s.offered(), 3);
    let idx: Vec<usize> = r.errors.iter().map(|e| e.index).collect();
    assert_eq!(idx, vec![1, 2, 3, 4]);
    assert!(matches!(
        r.errors[0].error,
        Error::NonFinite { what: "observation x", value } if value.is_nan()
    ));
    // 2e6 m is within the world's bounds but 2e6 - 1 m from the store's origin: the message
    // says which (the value shown is the offset, not the coordinate given).
    assert!(matches!(
        r.errors[3].error,
        Error::OutOfRange { what, value, .. }
            if what.starts_with("observation x from the store's origin") && value == 2.0e6 - 1.0
    ));
    let msg = r.errors[1].error.to_string();
    assert!(
        msg.contains("observation y") && msg.contains("inf"),
        "{msg}"
    );
    // A single bad insert is an error and changes nothing stored.
    let before: Vec<_> = s.iter().collect();
    assert!(s.insert(Observation::new(f64::NAN, 0.0, 0.0)).is_err());
    assert_eq!(s.iter().collect::<Vec<_>>(), before);
}

#[test]
fn the_first_invalid_observation_does_not_fix_the_frame() {
    let mut s = ObservationStore::builder().build().unwrap();
    let r = s.insert_batch(&[
        Observation::new(f64::NAN, 0.0, 0.0),
        Observation::new(500.3, -20.7, 10.5),
    ]);
    assert_eq!(r.invalid, 1);
    assert_eq!(s.origin(), Some(Point2::new(500.0, -21.0)));
}

#[test]
fn construction_rejects_invalid_parameters() {
    let b = ObservationStore::builder;
    assert!(matches!(
        b().quota(0).build(),
        Err(Error::InvalidParameter { name: "quota", .. })
    ));
    for alpha in [0.0, -1.0, f64::NAN, f64::INFINITY, 10.5, 1e300] {
        assert!(
            matches!(
                b().alpha(alpha).build(),
                Err(Error::InvalidParameter { name: "alpha", .. })
            ),
            "alpha {alpha}"
        );
    }
    assert!(b().alpha(2.5).build().is_ok(), "alpha > 1 is allowed");
    assert!(
        b().alpha(Policy::MAX_ALPHA).build().is_ok(),
        "the largest alpha is allowed"
    );
    for cell in [0.0, -2.0, f64::NAN, 1e-4] {
        assert!(b().cell_size(cell).build().is_err(), "cell {cell}");
    }
    assert!(b().origin(Point2::new(f64::NAN, 0.0)).build().is_err());
    for h in [0.0, -0.1, f64::NAN, f64::INFINITY] {
        assert!(Bandwidth::new(h, 0.3).is_err());
        assert!(Bandwidth::new(0.3, h).is_err());
    }
    assert!(Accuracy::relative_to_peak(f64::NAN).is_err());
}

#[test]
fn queries_reject_non_finite_points() {
    let mut s = ObservationStore::builder().build().unwrap();
    s.insert(Observation::new(0.0, 0.0, 0.0)).unwrap();
    let kde = Kde::new(&s, Bandwidth::isotropic(0.3).unwrap());
    assert!(matches!(
        kde.density(Point2::new(f64::NAN, 0.0)),
        Err(Error::NonFinite {
            what: "query x",
            ..
        })
    ));
    assert!(
        kde.density_many(&[Point2::new(0.0, 0.0), Point2::new(0.0, f64::INFINITY)])
            .is_err()
    );
}

#[test]
fn far_away_finite_queries_are_zero_in_every_index_layout() {
    // Beyond i32 cells on either side (2^31 cells of 1 mm is 2.1e6 m): the cell index
    // saturates rather than overflowing (a panic in a debug build).
    for (name, builder) in [
        ("packed", ObservationStore::builder().quota(1000)),
        ("buckets", ObservationStore::builder().quota(100_000)),
        ("unbounded", ObservationStore::builder().unbounded()),
    ] {
        let mut s = builder.cell_size(0.001).build().unwrap();
        s.insert(Observation::new(0.0, 0.0, 0.0)).unwrap();
        let kde = Kde::new(&s, Bandwidth::isotropic(0.0003).unwrap());
        for far in [-5e9, -3e6, 3e6, 5e9, -1e300, 1e300] {
            for q in [
                Point2::new(far, 0.0),
                Point2::new(0.0, far),
                Point2::new(far, far),
            ] {
                assert_eq!(kde.density(q).unwrap(), 0.0, "{name}: {q:?}");
            }
        }
        assert!(kde.density(Point2::new(0.0, 0.0)).unwrap() > 0.0, "{name}");
    }
}

#[test]
fn merging_a_naive_store_is_refused_and_changes_nothing() {
    let mut a = ObservationStore::builder().quota(5).build().unwrap();
    let mut b = ObservationStore::builder()
        .quota(5)
        .policy(Policy::NaiveRecursive)
        .build()
        .unwrap();
    for i in 0..10 {
        a.insert(Observation::new(i as f64, 0.0, 0.0)).unwrap();
        b.insert(Observation::new(0.0, i as f64, 0.0)).unwrap();
    }
    let before: Vec<_> = a.iter().collect();
    assert!(matches!(
        a.merge_from(&b),
        Err(Error::IncompatibleStores { .. })
    ));
    assert_eq!(a.iter().collect::<Vec<_>>(), before);
    // And a store far outside this one's frame is refused before anything changes.
    let mut far = ObservationStore::builder().build().unwrap();
    far.insert(Observation::new(store::MAX_OFFSET_M * 3.0, 0.0, 0.0))
        .unwrap();
    let p = a.p();
    assert!(matches!(a.merge_from(&far), Err(Error::OutOfRange { .. })));
    assert_eq!(a.iter().collect::<Vec<_>>(), before);
    assert_eq!(a.p(), p);
}

#[test]
fn same_seed_same_store() {
    let run = |seed| {
        let mut s = ObservationStore::builder()
            .quota(50)
            .seed(seed)
            .build()
            .unwrap();
        for k in 0..100 {
            let batch: Vec<_> = (0..13)
                .map(|i| Observation::new(i as f64 * 0.3, k as f64 * 0.2, k as f64))
                .collect();
            s.insert_batch(&batch);
        }
        (s.iter().collect::<Vec<_>>(), s.p())
    };
    assert_eq!(run(7), run(7));
    assert_ne!(run(7), run(8));
}

#[test]
fn bandwidths_outside_a_micrometre_to_a_thousand_kilometres_are_refused() {
    // 1e-19 m used to make the snapshot's grid wrap (a panic) and 1e-155 m a NaN density.
    for h in [1e-19, 1e-155, 1e-300, 0.99e-6, 1.01e6, 1e300] {
        let e = Bandwidth::new(h, 0.2).unwrap_err();
        assert!(
            matches!(
                e,
                Error::InvalidParameter {
                    name: "bandwidth hx",
                    ..
                }
            ),
            "{h}: {e}"
        );
        assert!(e.to_string().contains("1e-6 m to 1e6 m"), "{e}");
    }
    // At the limits every query is finite, and the snapshot (the grid over a 2 km x 2 km
    // extent at a micrometre's window) builds.
    let mut s = ObservationStore::builder().build().unwrap();
    for (x, y) in [(0.0, 0.0), (1000.0, 1000.0), (-1000.0, -1000.0), (0.5, 0.0)] {
        s.insert(Observation::new(x, y, 0.0)).unwrap();
    }
    for h in [Bandwidth::MIN_M, Bandwidth::MAX_M] {
        let kde = Kde::new(&s, Bandwidth::isotropic(h).unwrap());
        let snap = grovemap::kde::KdeSnapshot::new(kde);
        for p in [
            Point2::new(0.0, 0.0),
            Point2::new(0.5, 1e-7),
            Point2::new(3.0, 4.0),
        ] {
            let (a, b) = (kde.density(p).unwrap(), snap.density(p).unwrap());
            assert!(
                a.is_finite() && b.is_finite() && a >= 0.0,
                "{h} at {p:?}: {a} {b}"
            );
        }
    }
}

#[test]
fn a_time_stamp_too_far_from_the_time_origin_is_refused() {
    // Kept as an f32 offset, 1e300 s would be stored as infinity.
    let mut s = ObservationStore::builder().build().unwrap();
    s.insert(Observation::new(0.0, 0.0, 10.0)).unwrap();
    let e = s.insert(Observation::new(1.0, 0.0, 2e9)).unwrap_err();
    assert!(
        matches!(e, Error::OutOfRange { limit, .. } if limit == store::MAX_TIME_OFFSET_S),
        "{e}"
    );
    // Beyond any time stamp at all, whatever the origin.
    let e = s.insert(Observation::new(1.0, 0.0, 1e300)).unwrap_err();
    assert!(
        matches!(e, Error::OutOfRange { limit, .. } if limit == store::MAX_TIME_S),
        "{e}"
    );
    s.insert(Observation::new(1.0, 0.0, 10.0 + 0.9e9)).unwrap();
    assert_eq!(s.len(), 2);
    assert!(s.iter().all(|o| o.time_s.is_finite()));
}

#[test]
fn an_absurd_first_position_does_not_become_the_frame() {
    // 1e300 m is refused before it can fix the origin; the next valid observation does.
    let mut s = ObservationStore::builder().build().unwrap();
    let e = s.insert(Observation::new(1e300, 0.0, 0.0)).unwrap_err();
    assert!(
        matches!(e, Error::OutOfRange { limit, .. } if limit == store::MAX_WORLD_M),
        "{e}"
    );
    assert_eq!(s.origin(), None);
    s.insert(Observation::new(5.0, 6.0, 1.0)).unwrap();
    assert_eq!(s.origin(), Some(Point2::new(5.0, 6.0)));
    // A builder's origin beyond the world bound is refused too.
    assert!(
        ObservationStore::builder()
            .origin(Point2::new(0.0, 1e300))
            .build()
            .is_err()
    );
}

#[test]
fn observations_are_refused_exactly_beyond_the_frame_bounds() {
    // Once the frame is fixed (by the first observation here: origin (0, 0), time origin 0)
    // observations are tested by a branch-free predicate, apart from the check that fixes
    // the frame and builds the errors: it must draw the line at the documented bounds, on
    // both sides of each. Each candidate comes first after the frame is fixed, so the
    // predicate alone judges it, in a batch and alone.
    let (m, t) = (store::MAX_OFFSET_M, store::MAX_TIME_OFFSET_S);
    let candidates = [
        (Observation::new(m, -m, t), true),
        (Observation::new(-m, m, -t), true),
        (Observation::new(m.next_up(), 0.0, 0.0), false),
        (Observation::new(0.0, (-m).next_down(), 0.0), false),
        (Observation::new(0.0, 0.0, t.next_up()), false),
        (Observation::new(0.0, 0.0, (-t).next_down()), false),
        (Observation::new(f64::NAN, 0.0, 0.0), false),
        (Observation::new(0.0, f64::NEG_INFINITY, 0.0), false),
        (Observation::new(0.0, 0.0, f64::INFINITY), false),
    ];
    let build = || ObservationStore::builder().seed(3).build().unwrap();
    for (c, valid) in candidates {
        let first = Observation::new(0.0, 0.0, 0.0);
        let mut single = build();
        single.insert(first).unwrap();
        assert_eq!(single.insert(c).is_ok(), valid, "{c:?} one by one");
        let mut s = build();
        let r = s.insert_batch(&[first, c, Observation::new(1.0, 1.0, 1.0)]);
        let idx: Vec<usize> = r.errors.iter().map(|e| e.index).collect();
        assert_eq!(
            idx,
            if valid { vec![] } else { vec![1] },
            "{c:?} in a batch"
        );
        assert_eq!(s.len(), if valid { 3 } else { 2 });
    }
}
