//! The area-shift scenario, shortened: the half-life policy moves the map to the new area in
//! about its stated half-life (tolerance from the threshold theory and the store-to-store
//! spread), while equal probability (`alpha = 1`) is much slower.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a panic is a test failure report

use grovemap::Policy;
use grovemap_sim::shift::{HalfLifeModel, ShiftConfig, ShiftRun, half_life_share};

#[test]
fn half_life_moves_the_map_in_about_its_half_life_and_alpha_1_does_not() {
    const H: f64 = 20.0;
    const SEEDS: u32 = 8;
    let config = ShiftConfig {
        change_s: 120.0,
        quota: 400,
        policies: vec![
            Policy::EqualProbability { alpha: 1.0 },
            Policy::HalfLife { half_life_s: H },
        ],
        store_seeds: SEEDS,
        sample_every_s: 1.0,
        ..ShiftConfig::standard()
    };
    let mut run = ShiftRun::new(&config).unwrap();
    while run.step().unwrap() {}
    let r = run.finish();
    eprintln!(
        "offered {}, rates old {:.1}/s new {:.1}/s",
        r.offered, r.rate_old_per_s, r.rate_new_per_s
    );
    // The worker is seen in both areas at comparable rates (mirror-image set-up).
    assert!(r.rate_old_per_s > 5.0 && r.rate_new_per_s > 5.0);
    assert!((r.rate_old_per_s / r.rate_new_per_s - 1.0).abs() < 0.3);
    let (eq, hl) = (&r.curves[0], &r.curves[1]);
    let measured = hl.measured_t50_s.expect("the half-life map reached 1/2");
    let theory = hl.theory_t50_s.expect("a prediction");
    // The spread of the mean share at the crossing, over SEEDS stores (at least the
    // binomial sqrt(f (1 - f) / C) per store), turned into time by the predicted slope.
    let k = hl
        .t_after_s
        .iter()
        .position(|&t| t >= measured)
        .unwrap_or(0);
    let sd = hl.share_sd[k].max((0.25 / config.quota as f64).sqrt());
    let model = HalfLifeModel {
        lambda: std::f64::consts::LN_2 / H,
        quota: config.quota as f64,
        rate_old: r.rate_old_per_s,
        rate_new: r.rate_new_per_s,
        old_s: r.times.leave_s,
        gap_s: r.times.arrive_s - r.times.leave_s,
    };
    let f = |s: f64| half_life_share(&model, s);
    let slope = (f(theory + 1.0) - f(theory - 1.0)) / 2.0;
    let se_t = sd / (SEEDS as f64).sqrt() / slope;
    let tolerance = 4.0 * se_t + 0.5 * config.sample_every_s;
    eprintln!(
        "half-life {H} s: measured t50 {measured:.2} s, theory {theory:.2} s, se {se_t:.2} s, tolerance {tolerance:.2} s; alpha = 1: measured {:?}, theory {:?}",
        eq.measured_t50_s, eq.theory_t50_s
    );
    // The statistical test: the stores follow the threshold model within 4 standard errors
    // (two-sided 6e-5) plus half a sampling step.
    assert!(
        (measured - theory).abs() < tolerance,
        "measured {measured} vs theory {theory} (tolerance {tolerance})"
    );
    // What a user reads from it, checked on its own (not implied by the above): the model
    // itself puts t50 near the stated half-life. Not exactly at it: the walk between the
    // areas is in neither, which alone (without the quota's saturation of the newest
    // observations' inclusion) gives t50 = ln(1 + 2^(-gap / H)) H / ln 2, 17.6 s for the 5 s
    // walk; saturation moves it back towards H (the model: 19.3 s). The model must stay
    // within that walk-only shift of H.
    let walk_only = (1.0 + (-model.gap_s / H).exp2()).ln() * H / std::f64::consts::LN_2;
    assert!(
        (theory - H).abs() <= H - walk_only,
        "the model's t50 {theory} is further from the half-life {H} than the walk alone moves it ({walk_only})"
    );
    // Equal probability needs about the whole second half (T0 (2^1 - 1), about 120 s).
    assert!(
        eq.measured_t50_s.is_none_or(|t| t > 3.0 * H),
        "{:?}",
        eq.measured_t50_s
    );
    let at = |c: &grovemap_sim::shift::PolicyCurve, s: f64| {
        c.share[c.t_after_s.iter().position(|&t| t >= s).unwrap()]
    };
    assert!(at(hl, 2.0 * H) > 0.6 && at(eq, 2.0 * H) < 0.4);
    assert!(hl.final_share > 0.95);
}
