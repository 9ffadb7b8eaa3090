//! The uneven-coverage scenario (issue 9), shortened: the presence probability recovers equal
//! presence in a corridor driven ten times as often, the paper's hit density does not.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use grovemap_sim::coverage::{CoverageConfig, run_coverage};

/// A shorter run: 12 m corridors with 4 worker places each (the default set-up otherwise:
/// 10 passes against 1, presence 0.3 in both).
fn short() -> CoverageConfig {
    CoverageConfig {
        corridor_length_m: 12.0,
        ..CoverageConfig::default()
    }
}

/// Thresholds from the set-up. Both corridors are seen from the same path at the same speed,
/// so the busy one offers `passes_busy / passes_quiet = 10` times the hits: the hit density's
/// ratio is about 10, the presence's about 1. Each estimate is put on the side of the
/// geometric midpoint `sqrt(10)` between the two hypotheses it belongs to, and the presence
/// ratio must also be within 4 standard errors of 1 on the log scale, the standard error from
/// the two corridors' delta-method errors plus the temporal sampling of the quiet corridor's
/// single pass (each place is seen for about `2 * range / speed` = 32 s, 8 cycles of 4 s:
/// the share of a cycle's on-time caught at each end, 1 / 8 relative, over 4 places, so about
/// 0.5 / 8 / sqrt(4) ~ 0.03 relative).
#[test]
fn presence_recovers_equal_presence_where_hits_do_not() {
    let c = short();
    let run = run_coverage(&c, |_| {}).unwrap();
    let [busy, quiet] = &run.corridors;
    let (hit_ratio, presence_ratio) = run.ratios();
    eprintln!(
        "busy {busy:?}\nquiet {quiet:?}\nhit ratio {hit_ratio:.3}, presence ratio {presence_ratio:.3}"
    );
    let coverage_ratio = f64::from(c.passes_busy) / f64::from(c.passes_quiet);
    let midpoint = coverage_ratio.sqrt();
    assert!(hit_ratio > midpoint, "hit ratio {hit_ratio}");
    assert!(
        presence_ratio < midpoint && presence_ratio > 1.0 / midpoint,
        "presence ratio {presence_ratio}"
    );
    let rel = |e: &grovemap_sim::coverage::CorridorEstimate| e.presence_se / e.presence;
    let temporal = 0.5 / 8.0 / 2.0;
    let se_log = (rel(busy).powi(2) + rel(quiet).powi(2) + temporal * temporal).sqrt();
    assert!(
        presence_ratio.ln().abs() < 4.0 * se_log,
        "presence ratio {presence_ratio}, se of its log {se_log}"
    );
    // The busy corridor really was seen more: ten times the effort at its places.
    let effort_ratio = busy.effort_m_s_per_m2 / quiet.effort_m_s_per_m2;
    assert!(
        (effort_ratio / coverage_ratio - 1.0).abs() < 0.2,
        "effort ratio {effort_ratio}"
    );
    // Both stores were bounded and subsampled.
    assert!(run.hits.p() < 1.0 && run.looks.store().p() < 1.0);
}

/// The corridors' places are known (enough looks); a place no corridor's laser reaches is
/// unknown.
#[test]
fn places_out_of_sight_are_unknown() {
    let run = run_coverage(&short(), |_| {}).unwrap();
    let map = run.presence_map().unwrap();
    for &(_, p) in &run.spots {
        assert!(map.at(p).unwrap().presence().is_some(), "{p:?}");
    }
    let gap = run.config.corridor_gap_m;
    let far = grovemap::Point2::new(gap * 0.5, -20.0);
    assert_eq!(map.at(far).unwrap().presence(), None);
}
