//! `grovemap simulate weeds|workers|trial`: the paper's Section 6 simulations, run by
//! `grovemap_sim::experiment`, and its Section 7 trial, run by `grovemap_sim::trial`; this
//! module only drives the runs, shows progress and writes the reports, maps and figures.

use std::io::Write as _;
use std::path::Path;
use std::time::Instant;

use anyhow::{Context as _, Result};
use grovemap::kde::{DensityGrid, GridSpec};
use grovemap::{Bandwidth, BandwidthChoice, ObjectMap, ObservationStore, Point2, Rect};
use grovemap_io::{
    Colormap, ContourLevels, LineChart, LogFormat, LogOptions, LogReader, LogRecord, PlotOptions,
    Series, render_heatmap, render_line_chart, save_map, write_atomic, write_grid_npy,
    write_npy_f64,
};
use grovemap_sim::experiment::{
    GridComparison, MappingConfig, MappingRun, Stage, casual_contrast, compare_grids,
    histogram_map, kde_map, map_grid, presence_truth, weed_truth,
};
use grovemap_sim::trial::{
    ContactStats, RecordedTrack, TrialConfig, TrialRun, TrialSummary, Zone, ZoneStats,
};
use grovemap_sim::{PathConfig, Scenario};

use crate::cli::{
    CoverageArgs, SimulateArgs, SimulateRunArgs, SimulateShiftArgs, SimulateTrialArgs,
    SimulateWhich,
};
use crate::console::{outln, warnln};

mod bag;
mod slam;

use bag::BagRecorder;

/// Margin of the common map grid around the grove's area, metres.
const MARGIN_M: f64 = 4.0;

/// The most cells a figure's grid may have (`simulate coverage --resolution`), 4096^2.
const MAX_FIGURE_CELLS: f64 = 16_777_216.0;

pub fn run(a: &SimulateArgs) -> Result<()> {
    match &a.which {
        SimulateWhich::Weeds(r) => weeds(r),
        SimulateWhich::Workers(r) => workers(r),
        SimulateWhich::Trial(t) => trial(t),
        SimulateWhich::Slam(r) => slam::run(r),
        SimulateWhich::Coverage(c) => coverage(c),
        SimulateWhich::Shift(r) => shift(r),
    }
}

/// A short label for file names and legends.
fn policy_label(p: grovemap::Policy) -> String {
    match p {
        grovemap::Policy::EqualProbability { alpha } => format!("alpha {alpha}"),
        grovemap::Policy::HalfLife { half_life_s } => format!("half-life {half_life_s} s"),
        grovemap::Policy::NaiveRecursive => "naive".to_owned(),
    }
}

/// `v` with `decimals` decimals, or `n/a (why)` when it is not finite (no samples, nothing
/// to divide by): the console's counterpart of the report's `null`.
fn or_na(v: f64, decimals: usize, why: &str) -> String {
    if v.is_finite() {
        format!("{v:.decimals$}")
    } else {
        format!("n/a ({why})")
    }
}

/// A comma-separated list of positive finite numbers (an empty string is an empty list).
fn list(s: &str, what: &str) -> Result<Vec<f64>> {
    if s.trim().is_empty() {
        return Ok(Vec::new());
    }
    s.split(',')
        .map(|f| {
            let v = f
                .trim()
                .parse::<f64>()
                .with_context(|| format!("{what} {s:?}: {f:?} is not a number"))?;
            anyhow::ensure!(
                v.is_finite() && v > 0.0,
                "{what} {s:?}: {f:?} is not a positive finite number"
            );
            Ok(v)
        })
        .collect()
}

fn shift(a: &SimulateShiftArgs) -> Result<()> {
    use grovemap::Policy;
    use grovemap_sim::shift::{ShiftConfig, ShiftRun};
    let mut policies: Vec<Policy> = list(&a.alphas, "--alphas")?
        .into_iter()
        .map(|alpha| Policy::EqualProbability { alpha })
        .collect();
    policies.extend(
        list(&a.half_lives_s, "--half-lives-s")?
            .into_iter()
            .map(|half_life_s| Policy::HalfLife { half_life_s }),
    );
    anyhow::ensure!(
        !policies.is_empty(),
        "--alphas and --half-lives-s are both empty"
    );
    let config = ShiftConfig {
        seed: a.seed,
        change_s: a.change_s,
        quota: a.quota,
        policies,
        store_seeds: a.store_seeds,
        ..ShiftConfig::standard()
    };
    let _out_dir = crate::commands::create_out_dir(&a.out)?;
    let mut run = ShiftRun::new(&config).context("invalid shift settings")?;
    let mut bag = a
        .bag
        .as_deref()
        .map(|p| BagRecorder::create(p, run.simulation(), run.config().delta_m, &[]))
        .transpose()?;
    let bar = super::progress_bar(
        run.duration_s().ceil() as u64,
        "{spinner} simulating [{bar:30}] {pos}/{len} s simulated ({elapsed} elapsed)",
    )?;

    let started = Instant::now();
    let mut k = 0u64;
    while run.step()? {
        if let (Some(b), Some(f)) = (bag.as_mut(), run.last_frame()) {
            b.record(f)?;
        }
        k += 1;
        if k.is_multiple_of(50) {
            bar.set_position(run.time_s() as u64);
        }
    }
    bar.finish_and_clear();
    let wall_s = started.elapsed().as_secs_f64();
    if let Some(b) = bag {
        b.finish()?;
    }
    let r = run.finish();
    let mut curves_json = Vec::new();
    let mut series = Vec::new();
    // The maps' default grid: both areas and the robot, 10 cm cells.
    let grid = GridSpec::new(Point2::new(-8.0, -16.0), 0.1, 220, 130)?;
    outln!(
        "the worker leaves the old area at {:.1} s (--change-s {} snapped to whole 4 s walks) and enters the new one at {:.1} s (time 0 below) of {:.1} s; C = {}; {} observations offered ({:.1}/s in the old area before, {:.1}/s in the new after); {wall_s:.1} s wall",
        r.times.leave_s,
        a.change_s,
        r.times.arrive_s,
        r.duration_s,
        r.quota,
        r.offered,
        r.rate_old_per_s,
        r.rate_new_per_s
    );
    outln!("policy                 stated/theory t50   measured t50   share at +60 s  +300 s  end");
    let at = |c: &grovemap_sim::shift::PolicyCurve, s: f64| {
        c.t_after_s
            .iter()
            .position(|&t| t >= s)
            .map_or(f64::NAN, |i| c.share[i])
    };
    let mut short_run = false;
    for (c, store) in r.curves.iter().zip(&r.stores) {
        let label = policy_label(c.policy);
        let fmt = |v: Option<f64>| {
            v.filter(|t| t.is_finite())
                .map_or("not reached".to_owned(), |t| {
                    if t > 0.0 && t < 0.05 {
                        format!("{t:.2e} s")
                    } else {
                        format!("{t:.1} s")
                    }
                })
        };
        // A column the run does not reach reads "n/a", explained once below the table (the
        // reason in every cell would break the columns).
        let mut share = |v: f64| {
            short_run |= !v.is_finite();
            if v.is_finite() {
                format!("{v:.3}")
            } else {
                "n/a".to_owned()
            }
        };
        outln!(
            "{label:<22} {:>17}   {:>12}   {:>13}  {:>6}  {}",
            fmt(c.theory_t50_s),
            fmt(c.measured_t50_s),
            share(at(c, 60.0)),
            share(at(c, 300.0)),
            share(c.final_share)
        );
        let (kind, param) = match c.policy {
            Policy::EqualProbability { alpha } => ("equal_probability", alpha),
            Policy::HalfLife { half_life_s } => ("half_life", half_life_s),
            _ => ("other", f64::NAN),
        };
        let stated = match c.policy {
            Policy::HalfLife { half_life_s } => J::N(half_life_s),
            _ => J::N(f64::NAN),
        };
        let opt = |v: Option<f64>| J::N(v.unwrap_or(f64::NAN));
        curves_json.push(J::O(vec![
            ("policy", J::S(kind.to_owned())),
            ("parameter", J::N(param)),
            ("label", J::S(label.clone())),
            ("stated_half_life_s", stated),
            ("theory_t50_s", opt(c.theory_t50_s)),
            ("measured_t50_s", opt(c.measured_t50_s)),
            ("final_share", J::N(c.final_share)),
            ("share_at_60_s", J::N(at(c, 60.0))),
            ("share_at_300_s", J::N(at(c, 300.0))),
            (
                "t_after_s",
                J::A(c.t_after_s.iter().map(|&v| J::N(v)).collect()),
            ),
            ("share", J::A(c.share.iter().map(|&v| J::N(v)).collect())),
            (
                "share_sd",
                J::A(c.share_sd.iter().map(|&v| J::N(v)).collect()),
            ),
        ]));
        series.push(Series {
            label: label.clone(),
            points: c
                .t_after_s
                .iter()
                .zip(&c.share)
                .filter(|(t, _)| **t >= -0.1 * r.times.arrive_s)
                .map(|(&t, &y)| (t, y))
                .collect(),
        });
        let file = label.replace([' ', '.'], "_").replace("__", "_");
        save(
            &a.out.join(format!("shift_{file}.grovemap")),
            store,
            (0.3, 0.3),
            &grid,
            None,
            None,
        )?;
    }
    if short_run {
        outln!(
            "n/a: no sample that long after the change (the run ends {:.1} s after it; a longer --change-s reaches it)",
            r.duration_s - r.times.arrive_s
        );
    }
    let report = J::O(vec![
        ("scenario", J::S("shift".to_owned())),
        ("seed", J::I(a.seed)),
        ("leave_old_area_s", J::N(r.times.leave_s)),
        ("enter_new_area_s", J::N(r.times.arrive_s)),
        ("duration_s", J::N(r.duration_s)),
        ("quota", J::I(r.quota as u64)),
        ("store_seeds", J::I(u64::from(a.store_seeds))),
        ("offered", J::I(r.offered)),
        ("rate_old_per_s", J::N(r.rate_old_per_s)),
        ("rate_new_per_s", J::N(r.rate_new_per_s)),
        (
            "share_definition",
            J::S("P(new area) / (P(old area) + P(new area)) of the KDE (h = 0.3 m), mean over the store seeds; t_after_s and t50 count from the worker's arrival in the new area; t50 = first time at which the share reaches 1/2".to_owned()),
        ),
        ("policies", J::A(curves_json)),
    ]);
    write_json(&a.out.join("report.json"), &report)?;
    write_timing(&a.out, vec![("wall_s", J::N(wall_s))])?;
    render_line_chart(
        &a.out.join("shift_share.png"),
        &LineChart {
            title: format!(
                "Share of map mass in the new area after the change (C = {})",
                r.quota
            ),
            x_label: "time after the change (s)".to_owned(),
            y_label: "share in the new area".to_owned(),
            series,
            log_y: false,
            size_px: (1100, 650),
        },
    )?;
    outln!(
        "wrote report.json, timing.json, shift_share.png and shift_*.grovemap to {}",
        a.out.display()
    );
    Ok(())
}

/// A JSON value, written by hand (the report is small and flat).
enum J {
    N(f64),
    I(u64),
    S(String),
    A(Vec<J>),
    O(Vec<(&'static str, J)>),
}

impl J {
    fn write(&self, out: &mut String, indent: usize) {
        let pad = |n: usize| "  ".repeat(n);
        match self {
            // Very small or large numbers in exponent form (valid JSON), not 40 digits.
            J::N(v) if v.is_finite() && *v != 0.0 && (v.abs() < 1e-6 || v.abs() >= 1e16) => {
                out.push_str(&format!("{v:e}"));
            }
            J::N(v) if v.is_finite() => out.push_str(&format!("{v}")),
            J::N(_) => out.push_str("null"),
            J::I(v) => out.push_str(&v.to_string()),
            J::S(s) => {
                out.push('"');
                for c in s.chars() {
                    match c {
                        '"' => out.push_str("\\\""),
                        '\\' => out.push_str("\\\\"),
                        c if (c as u32) < 0x20 => out.push_str(&format!("\\u{:04x}", c as u32)),
                        c => out.push(c),
                    }
                }
                out.push('"');
            }
            J::A(v) => {
                let flat = v.iter().all(|x| matches!(x, J::N(_) | J::I(_)));
                out.push('[');
                for (k, x) in v.iter().enumerate() {
                    if k > 0 {
                        out.push_str(if flat { ", " } else { "," });
                    }
                    if !flat {
                        out.push('\n');
                        out.push_str(&pad(indent + 1));
                    }
                    x.write(out, indent + 1);
                }
                if !flat && !v.is_empty() {
                    out.push('\n');
                    out.push_str(&pad(indent));
                }
                out.push(']');
            }
            J::O(v) => {
                out.push('{');
                for (k, (name, x)) in v.iter().enumerate() {
                    out.push_str(if k > 0 { ",\n" } else { "\n" });
                    out.push_str(&pad(indent + 1));
                    out.push_str(&format!("\"{name}\": "));
                    x.write(out, indent + 1);
                }
                out.push('\n');
                out.push_str(&pad(indent));
                out.push('}');
            }
        }
    }
}

fn comparison_json(c: &GridComparison) -> J {
    J::O(vec![
        ("hellinger", J::N(c.hellinger)),
        ("correlation", J::N(c.correlation)),
        ("ise", J::N(c.ise)),
    ])
}

fn write_json(path: &Path, j: &J) -> Result<()> {
    let mut s = String::new();
    j.write(&mut s, 0);
    s.push('\n');
    write_atomic(path, |w| w.write_all(s.as_bytes()))?;
    Ok(())
}

/// Writes `timing.json` in `out`: the run's wall-clock figures, kept out of `report.json` so
/// that the report of a seed is the same bytes on every run and every machine.
fn write_timing(out: &Path, fields: Vec<(&'static str, J)>) -> Result<()> {
    let mut all = vec![(
        "note",
        J::S("wall-clock times of this run on this machine: they vary from run to run; report.json holds what the seed fixes".to_owned()),
    )];
    all.extend(fields);
    write_json(&out.join("timing.json"), &J::O(all))
}

/// The most rows, or trees per row, a simulated grove may have (a mistyped `--rows 1e6` would
/// otherwise build a grove that takes days to simulate; real rows rarely pass a few hundred
/// trees).
pub(crate) const MAX_GROVE_SIDE: u32 = 1000;

/// The most laps a simulation may drive (a lap of the default grove is about 700 s simulated).
pub(crate) const MAX_LAPS: u32 = 1000;

/// Checks `--rows`, `--trees-per-row` (2 to [`MAX_GROVE_SIDE`]) and `--laps` (1 to
/// [`MAX_LAPS`]) before any work.
pub(crate) fn check_grove_and_laps(rows: u32, trees_per_row: u32, laps: u32) -> Result<()> {
    for (flag, v, lo, hi) in [
        ("--rows", rows, 2, MAX_GROVE_SIDE),
        ("--trees-per-row", trees_per_row, 2, MAX_GROVE_SIDE),
        ("--laps", laps, 1, MAX_LAPS),
    ] {
        anyhow::ensure!(
            (lo..=hi).contains(&v),
            "{flag} must be from {lo} to {hi}, got {v}"
        );
    }
    Ok(())
}

/// Checks before a run that an output file given by `flag` can be written where asked: its
/// directory exists and it is not a directory itself.
pub(crate) fn check_output_file(flag: &str, path: &Path) -> Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    anyhow::ensure!(
        dir.is_dir(),
        "{flag} {}: the directory {} does not exist",
        path.display(),
        dir.display()
    );
    anyhow::ensure!(
        !path.is_dir(),
        "{flag} {}: is a directory, not a file name",
        path.display()
    );
    Ok(())
}

/// The scenario with the command line's seed, laps and grove size.
fn scenario(mut s: Scenario, a: &SimulateRunArgs, default_laps: u32) -> Result<(Scenario, u32)> {
    let laps = a.laps.unwrap_or(default_laps);
    check_grove_and_laps(a.rows, a.trees_per_row, laps)?;
    s.seed = a.seed;
    s.grove.rows = a.rows;
    s.grove.trees_per_row = a.trees_per_row;
    if let PathConfig::Eight { margin_m, .. } = s.path {
        s.path = PathConfig::Eight { laps, margin_m };
    }
    Ok((s, laps))
}

/// Runs to the end with a progress bar in simulated seconds; returns the wall time.
/// With `bag`, the run is recorded there (see [`bag`]).
fn drive(run: &mut MappingRun, scenario: &Scenario, bag: Option<&Path>) -> Result<f64> {
    let mut bag = bag
        .map(|p| BagRecorder::create(p, run.simulation(), run.config().delta_m, &[]))
        .transpose()?;
    let estimate_s = run.simulation().path().length_m() / scenario.follower.speed_mps;
    let bar = super::progress_bar(
        estimate_s.ceil() as u64,
        "{spinner} simulating [{bar:30}] {pos}/{len} s simulated ({msg}, {elapsed} elapsed)",
    )?;
    bar.set_message("lap 1, 0 stored");
    let started = Instant::now();
    let mut k = 0u64;
    while run.step()? {
        if let (Some(b), Some(f)) = (bag.as_mut(), run.last_frame()) {
            b.record(f)?;
        }
        k += 1;
        if k.is_multiple_of(50) {
            bar.set_position((run.time_s() as u64).min(bar.length().unwrap_or(u64::MAX)));
            bar.set_message(format!(
                "lap {}, {} stored",
                run.laps() + 1,
                run.bounded().len()
            ));
        }
    }
    bar.finish_and_clear();
    let wall_s = started.elapsed().as_secs_f64();
    if let Some(b) = bag {
        b.finish()?;
    }
    Ok(wall_s)
}

fn new_run(scenario: &Scenario, config: &MappingConfig) -> Result<MappingRun> {
    let epoch = Instant::now();
    Ok(MappingRun::new(scenario, config)?.with_clock(move || epoch.elapsed().as_secs_f64()))
}

/// The stage timings of a mapping run for `timing.json`: the wall time, each stage's total and
/// mean per scan, and the per-bin series of `fig12_timing.png`.
fn timing_fields(run: &MappingRun, wall_s: f64) -> Vec<(&'static str, J)> {
    let totals = run.stage_totals_s();
    let frames = run.frames().max(1) as f64;
    let stages = shown_stages(run)
        .map(|(i, s)| {
            J::O(vec![
                ("stage", J::S(s.name().to_owned())),
                ("total_s", J::N(totals[i])),
                ("mean_ms_per_scan", J::N(1e3 * totals[i] / frames)),
            ])
        })
        .collect();
    let bins = run.timing_bins();
    let mut series = vec![
        ("t_s", J::A(bins.iter().map(|b| J::N(b.t_s)).collect())),
        (
            "stored",
            J::A(bins.iter().map(|b| J::I(b.stored as u64)).collect()),
        ),
    ];
    series.extend(shown_stages(run).map(|(i, s)| {
        let key = match s {
            Stage::Classification => "classification_ms",
            Stage::Slam => "slam_ms",
            Stage::Subsampling => "subsampling_ms",
            Stage::Probability => "probability_ms",
            Stage::Control => "controller_ms",
            Stage::Looks => "look_recording_ms",
        };
        (key, J::A(bins.iter().map(|b| J::N(b.mean_ms[i])).collect()))
    }));
    vec![
        ("wall_s", J::N(wall_s)),
        ("scans", J::I(run.frames())),
        ("simulated_s", J::N(run.time_s())),
        ("stages", J::A(stages)),
        ("series", J::O(series)),
    ]
}

/// The stages a run has: look recording only with looks, the controller only in the
/// closed-loop trial (elsewhere they are zero throughout, and get no line or column).
fn shown_stages(run: &MappingRun) -> impl Iterator<Item = (usize, &'static Stage)> + '_ {
    Stage::ALL.iter().enumerate().filter(|&(i, s)| match s {
        Stage::Looks => run.looks().is_some(),
        Stage::Control => run.stage_totals_s()[i] > 0.0,
        _ => true,
    })
}

fn timing_png(path: &Path, run: &MappingRun, title: &str) -> Result<()> {
    let bins = run.timing_bins();
    let series = shown_stages(run)
        .map(|(i, s)| Series {
            label: s.name().to_owned(),
            points: bins.iter().map(|b| (b.t_s, b.mean_ms[i])).collect(),
        })
        .collect();
    render_line_chart(
        path,
        &LineChart {
            title: title.to_owned(),
            x_label: "simulated time (s)".to_owned(),
            y_label: "run time per scan (ms)".to_owned(),
            series,
            log_y: true,
            size_px: (1100, 650),
        },
    )?;
    Ok(())
}

fn stage_line(run: &MappingRun, wall_s: f64) -> String {
    let totals = run.stage_totals_s();
    let frames = run.frames().max(1) as f64;
    let parts: Vec<String> = shown_stages(run)
        .map(|(i, s)| format!("{} {:.3} ms", s.name(), 1e3 * totals[i] / frames))
        .collect();
    let timed_s: f64 = totals.iter().sum();
    format!(
        "run: {} scans, {:.0} s simulated in {:.1} s wall; per scan: {} (the stages {:.1} s of the wall time; the rest is the simulator: world, ray casting, agents)",
        run.frames(),
        run.time_s(),
        wall_s,
        parts.join(", "),
        timed_s
    )
}

/// The looks settings of `--no-looks`, `--looks-quota`, `--looks-per-m` into a mapping config.
fn with_looks(mut config: MappingConfig, a: &SimulateRunArgs) -> Result<MappingConfig> {
    config.looks_quota = if a.looks.no_looks {
        None
    } else {
        Some(
            match crate::flags::quota_or_inf("--looks-quota", &a.looks.looks_quota)
                .map_err(anyhow::Error::msg)?
            {
                Some(c) => grovemap::Quota::Bounded(c),
                None => grovemap::Quota::Unbounded,
            },
        )
    };
    anyhow::ensure!(
        a.looks.looks_per_m.is_finite() && a.looks.looks_per_m > 0.0,
        "--looks-per-m must be a positive finite number, not {}",
        a.looks.looks_per_m
    );
    config.looks_per_m = a.looks.looks_per_m;
    Ok(config)
}

/// Saves `store` as a map file with the bandwidth and the grid of the run's figures (so that
/// `grovemap render` redraws the same cells) and the run's looks, if any.
/// Saves `store` as a map file with its bandwidth, grid and looks, and the grove and
/// classifier its hits were sorted with (a mapping run's [`MappingRun::map_grove`]).
fn save(
    path: &Path,
    store: &ObservationStore,
    bw: (f64, f64),
    grid: &GridSpec,
    looks: Option<&grovemap::effort::Looks>,
    grove: Option<(grovemap::Grove, grovemap::ObjectClassifier)>,
) -> Result<()> {
    let bandwidth = Bandwidth::new(bw.0, bw.1)?;
    save_map(path, &{
        let mut m =
            ObjectMap::new(store.clone(), BandwidthChoice::Fixed(bandwidth)).with_grid(*grid);
        m.set_looks(looks.cloned());
        if let Some((g, c)) = grove {
            m = m.with_grove(g).with_classifier(c);
        }
        m
    })?;
    Ok(())
}

fn fig(
    path: &Path,
    grid: &DensityGrid,
    title: String,
    trees: &[Point2],
    true_trees: &[Point2],
    paths: (&[Point2], &[Point2]),
    zoom: Option<Rect>,
) -> Result<()> {
    let top = display_top(grid);
    fig_scaled(path, grid, top, title, trees, true_trees, paths, zoom)
}

/// [`fig`] with the top of the colour scale given (`None`: the grid's peak), so that maps
/// meant to be compared side by side share one scale.
#[allow(clippy::too_many_arguments)]
fn fig_scaled(
    path: &Path,
    grid: &DensityGrid,
    vmax: Option<f64>,
    title: String,
    trees: &[Point2],
    true_trees: &[Point2],
    paths: (&[Point2], &[Point2]),
    zoom: Option<Rect>,
) -> Result<()> {
    let options = PlotOptions {
        title,
        vmax,
        colormap: Colormap::WhiteRed,
        trees: trees.to_vec(),
        true_trees: true_trees.to_vec(),
        trajectory: paths.0.to_vec(),
        odometry: paths.1.to_vec(),
        labels: [
            "trees (SLAM)".to_owned(),
            "trajectory (SLAM)".to_owned(),
            "trees (true)".to_owned(),
            "odometry".to_owned(),
        ],
        // Contours only on zooms: at the whole grove's scale the lines of small blobs cover
        // their colours.
        contours: zoom.map(|_| ContourLevels::FractionsOfMax(vec![0.2, 0.4, 0.6, 0.8])),
        zoom,
        smooth: zoom.is_some(),
        ..PlotOptions::default()
    };
    render_heatmap(path, grid, &options)?;
    Ok(())
}

/// The top of the colour scale: the 99.5th percentile of the positive cells, so that a few
/// spikes (a worker standing still in view for 50 s) do not wash out the rest of the map.
fn display_top(grid: &DensityGrid) -> Option<f64> {
    let mut v: Vec<f64> = grid.values().iter().copied().filter(|&x| x > 0.0).collect();
    if v.len() < 10 {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let top = v[((v.len() - 1) as f64 * 0.995) as usize];
    (top > 0.0 && top.is_finite()).then_some(top)
}

/// A zoom window of `w x h` metres around the grid's densest cell, kept inside the grid.
fn zoom_on_peak(grid: &DensityGrid, w: f64, h: f64) -> Option<Rect> {
    let spec = grid.spec();
    let (k, _) = grid
        .values()
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))?;
    let c = spec.cell_center(k % spec.width(), k / spec.width());
    let ext = spec.extent();
    let x = c.x.clamp(ext.min().x + 0.5 * w, ext.max().x - 0.5 * w);
    let y = c.y.clamp(ext.min().y + 0.5 * h, ext.max().y - 0.5 * h);
    Rect::around(Point2::new(x, y), 0.5 * w, 0.5 * h)
}

fn params_json(scenario: &Scenario, config: &MappingConfig, laps: u32, spec: &GridSpec) -> J {
    J::O(vec![
        ("scenario", J::S(scenario.name.clone())),
        ("seed", J::I(scenario.seed)),
        ("laps", J::I(u64::from(laps))),
        ("rows", J::I(u64::from(scenario.grove.rows))),
        (
            "trees_per_row",
            J::I(u64::from(scenario.grove.trees_per_row)),
        ),
        ("delta_m", J::N(config.delta_m)),
        ("quota", J::I(config.quota as u64)),
        ("store_seed", J::I(config.store_seed)),
        ("robot_speed_mps", J::N(scenario.follower.speed_mps)),
        (
            "laser_beams",
            J::I(u64::from(
                (scenario.laser.fov_deg / scenario.laser.resolution_deg).round() as u32 + 1,
            )),
        ),
        ("laser_rate_hz", J::N(scenario.laser.rate_hz)),
        ("query_bandwidth_m", J::N(config.query_bandwidth_m)),
        ("grid_cells_per_side", J::I(spec.width() as u64)),
        ("grid_resolution_m", J::N(spec.resolution_m())),
        (
            "grid_origin_m",
            J::A(vec![J::N(spec.origin().x), J::N(spec.origin().y)]),
        ),
        ("grid_margin_m", J::N(MARGIN_M)),
    ])
}

fn weeds(a: &SimulateRunArgs) -> Result<()> {
    let (scenario, laps) = scenario(Scenario::paper_weeds(), a, 1)?;
    let config = with_looks(
        MappingConfig {
            quota: a.quota.unwrap_or(1000),
            store_seed: a.store_seed,
            ..MappingConfig::weeds()
        },
        a,
    )?;
    let _out_dir = crate::commands::create_out_dir(&a.out)?;
    let mut run = new_run(&scenario, &config)?;
    let wall_s = drive(&mut run, &scenario, a.bag.as_deref())?;
    let sim = run.simulation();
    let area = sim.world().grove().area();
    let spec = map_grid(area, MARGIN_M, a.grid)?;
    let cell_a = spec.resolution_m().powi(2);
    let unbounded = run.unbounded().context("the unbounded store")?;
    let bounded = run.bounded();
    let (fu, bw_u) = kde_map(unbounded, &spec).context("the unbounded map")?;
    let (fb, bw_b) = kde_map(bounded, &spec).context("the bounded map")?;
    let truth = weed_truth(sim, &spec)?;
    let all: Vec<Point2> = unbounded.iter().map(|o| o.position).collect();
    let (hist, hist_cells, hist_side) = histogram_map(&all, area, config.quota, &spec)?;
    let b_vs_u = compare_grids(fb.values(), fu.values(), cell_a)?;
    let u_vs_t = compare_grids(fu.values(), truth.values(), cell_a)?;
    let b_vs_t = compare_grids(fb.values(), truth.values(), cell_a)?;
    let h_vs_t = compare_grids(hist.values(), truth.values(), cell_a)?;
    // The bounded map as `render`/`export --bandwidth botev` draw it: the exact KDE at the
    // bandwidth Botev's selector picks on a grid fine enough for it.
    let (bw_f, _) = super::grid::botev(bounded).context("the bounded map, fine Botev")?;
    let ff = grovemap::kde::Kde::new(bounded, bw_f).density_grid(&spec)?;
    let f_vs_t = compare_grids(ff.values(), truth.values(), cell_a)?;
    let offered = unbounded.len() as u64;
    let kept_pct = 100.0 * bounded.len() as f64 / offered.max(1) as f64;
    let (slam_rms, odom_rms) = run.trajectory_rms_m();

    outln!(
        "observations: {offered} offered, {} kept ({kept_pct:.2} %); paper: 20,129 and 1000 (4.96 %)",
        bounded.len()
    );
    outln!(
        "bounded vs unbounded map: Hellinger {:.3}, correlation {:.3}",
        b_vs_u.hellinger,
        b_vs_u.correlation
    );
    for (name, c) in [
        ("unbounded KDE", &u_vs_t),
        ("bounded KDE (C)", &b_vs_t),
        ("bounded, fine Botev h", &f_vs_t),
        ("histogram (C cells)", &h_vs_t),
    ] {
        outln!(
            "vs true weed density: {name:<22} ISE {:.4}, Hellinger {:.3}, correlation {:.3}",
            c.ise,
            c.hellinger,
            c.correlation
        );
    }
    outln!(
        "histogram: {hist_cells} cells of {:.2} m^2 over {:.0} m^2; bandwidths: unbounded {:.3} x {:.3} m, bounded {:.3} x {:.3} m (kde2d on this grid), bounded fine Botev {:.3} x {:.3} m (exact KDE, as render/export --bandwidth botev)",
        hist_side * hist_side,
        area.width() * area.height(),
        bw_u.0,
        bw_u.1,
        bw_b.0,
        bw_b.1,
        bw_f.hx(),
        bw_f.hy()
    );
    outln!("trajectory RMS error: SLAM {slam_rms:.3} m, odometry {odom_rms:.3} m");
    outln!("{}", stage_line(&run, wall_s));

    let out = &a.out;
    save(
        &out.join("weeds_unbounded.grovemap"),
        unbounded,
        bw_u,
        &spec,
        run.looks(),
        Some(run.map_grove()),
    )?;
    save(
        &out.join("weeds_bounded.grovemap"),
        bounded,
        bw_b,
        &spec,
        run.looks(),
        Some(run.map_grove()),
    )?;
    // For other tools (the peer benchmarks): every offered hit as (x, y, t) rows in time
    // order (one laser scan per time stamp), and the true density on the map grid.
    let mut rows: Vec<[f64; 3]> = unbounded
        .iter()
        .map(|o| [o.position.x, o.position.y, o.time_s])
        .collect();
    rows.sort_by(|a, b| a[2].total_cmp(&b[2]));
    let flat: Vec<f64> = rows.iter().flatten().copied().collect();
    write_npy_f64(&out.join("observations.npy"), &[rows.len(), 3], &flat)?;
    write_grid_npy(&out.join("truth.npy"), &truth)?;
    let trees = run.slam_trees();
    let true_trees = sim.world().grove().trunk_positions().to_vec();
    let paths = (run.slam_path(), run.odom_path());
    let zoom = zoom_on_peak(&fu, 20.0, 14.0);
    // (a) to (d) on one colour scale, the larger of the two maps' tops: side by side, the
    // same colour is the same density.
    let top = match (display_top(&fu), display_top(&fb)) {
        (Some(u), Some(b)) => Some(u.max(b)),
        (u, b) => u.or(b),
    };
    fig_scaled(
        &out.join("fig6a_unbounded.png"),
        &fu,
        top,
        format!("(a) Weed density, unbounded: {offered} observations"),
        &trees,
        &true_trees,
        paths,
        None,
    )?;
    fig_scaled(
        &out.join("fig6b_bounded.png"),
        &fb,
        top,
        format!(
            "(b) Weed density, C = {}: {kept_pct:.2} % kept",
            config.quota
        ),
        &trees,
        &true_trees,
        paths,
        None,
    )?;
    fig_scaled(
        &out.join("fig6c_unbounded_zoom.png"),
        &fu,
        top,
        "(c) Zoom of (a)".to_owned(),
        &trees,
        &true_trees,
        paths,
        zoom,
    )?;
    fig_scaled(
        &out.join("fig6d_bounded_zoom.png"),
        &fb,
        top,
        "(d) Zoom of (b)".to_owned(),
        &trees,
        &true_trees,
        paths,
        zoom,
    )?;
    fig(
        &out.join("truth.png"),
        &truth,
        "True weed density".to_owned(),
        &[],
        &true_trees,
        (&[], &[]),
        None,
    )?;
    fig(
        &out.join("histogram.png"),
        &hist,
        format!(
            "Histogram estimate, {hist_cells} cells of {:.1} m^2",
            hist_side * hist_side
        ),
        &[],
        &true_trees,
        (&[], &[]),
        None,
    )?;
    timing_png(
        &out.join("fig12_timing.png"),
        &run,
        "Run time per stage (weeds)",
    )?;

    let report = J::O(vec![
        ("parameters", params_json(&scenario, &config, laps, &spec)),
        (
            "observations",
            J::O(vec![
                ("offered", J::I(offered)),
                ("kept", J::I(bounded.len() as u64)),
                ("kept_percent", J::N(kept_pct)),
                ("paper_offered", J::I(20_129)),
                ("paper_kept_percent", J::N(4.96)),
            ]),
        ),
        (
            "bandwidth_m",
            J::O(vec![
                ("unbounded", J::A(vec![J::N(bw_u.0), J::N(bw_u.1)])),
                ("bounded", J::A(vec![J::N(bw_b.0), J::N(bw_b.1)])),
                (
                    "bounded_fine_botev",
                    J::A(vec![J::N(bw_f.hx()), J::N(bw_f.hy())]),
                ),
            ]),
        ),
        ("bounded_vs_unbounded", comparison_json(&b_vs_u)),
        (
            "vs_truth",
            J::O(vec![
                ("unbounded_kde", comparison_json(&u_vs_t)),
                ("bounded_kde", comparison_json(&b_vs_t)),
                (
                    "bounded_exact_kde_fine_botev_bandwidth",
                    comparison_json(&f_vs_t),
                ),
                ("histogram", comparison_json(&h_vs_t)),
                ("histogram_cells", J::I(hist_cells as u64)),
                ("histogram_cell_m2", J::N(hist_side * hist_side)),
                ("mapped_area_m2", J::N(area.width() * area.height())),
            ]),
        ),
        (
            "trajectory_rms_m",
            J::O(vec![("slam", J::N(slam_rms)), ("odometry", J::N(odom_rms))]),
        ),
    ]);
    write_json(&out.join("report.json"), &report)?;
    write_timing(out, timing_fields(&run, wall_s))?;
    outln!(
        "wrote report.json, timing.json, weeds_{{unbounded,bounded}}.grovemap, observations.npy, truth.npy, fig6{{a,b,c,d}}_*.png, truth.png, histogram.png and fig12_timing.png to {}",
        out.display()
    );
    Ok(())
}

fn workers(a: &SimulateRunArgs) -> Result<()> {
    let (scenario, laps) = scenario(Scenario::paper_workers(), a, 10)?;
    let config = with_looks(
        MappingConfig {
            quota: a.quota.unwrap_or(10_000),
            store_seed: a.store_seed,
            snapshot_laps: if laps > 1 { vec![1] } else { Vec::new() },
            ..MappingConfig::workers()
        },
        a,
    )?;
    let _out_dir = crate::commands::create_out_dir(&a.out)?;
    let mut run = new_run(&scenario, &config)?;
    let wall_s = drive(&mut run, &scenario, a.bag.as_deref())?;
    let sim = run.simulation();
    let spec = map_grid(sim.world().grove().area(), MARGIN_M, a.grid)?;
    let cell_a = spec.resolution_m().powi(2);
    let true_trees = sim.world().grove().trunk_positions().to_vec();
    let mut snaps_json = Vec::new();
    let mut ratios = Vec::new();
    for s in run.snapshots() {
        let (g, bw) = kde_map(&s.store, &spec).with_context(|| {
            format!(
                "the map after {} lap(s) ({} observations stored)",
                s.laps,
                s.store.len()
            )
        })?;
        let contrast = casual_contrast(sim, &g, 0.5, 1.0)?;
        let truth = presence_truth(&s.presence, 0.3, &spec)?;
        let vs_truth = compare_grids(g.values(), truth.values(), cell_a)?;
        outln!(
            "after {} {} ({:.0} s): {} of {} observations kept; casual path density / regular paths = {}; vs true presence: Hellinger {:.3}, correlation {:.3}",
            s.laps,
            if s.laps == 1 { "lap" } else { "laps" },
            s.t_s,
            s.store.len(),
            s.store.offered(),
            or_na(contrast.ratio, 3, "no regular-path density"),
            vs_truth.hellinger,
            vs_truth.correlation
        );
        ratios.push((s.laps, contrast.ratio));
        let tag = format!("lap{}", s.laps);
        save(
            &a.out.join(format!("workers_{tag}.grovemap")),
            &s.store,
            bw,
            &spec,
            s.looks.as_ref(),
            Some(run.map_grove()),
        )?;
        fig(
            &a.out.join(format!("fig8_{tag}.png")),
            &g,
            format!(
                "Worker presence after {} lap(s): casual/regular = {:.3}",
                s.laps, contrast.ratio
            ),
            &s.slam_trees,
            &true_trees,
            (&s.slam_path, &s.odom_path),
            None,
        )?;
        fig(
            &a.out.join(format!("truth_{tag}.png")),
            &truth,
            format!("True worker presence over the first {:.0} s", s.t_s),
            &[],
            &true_trees,
            (&[], &[]),
            None,
        )?;
        snaps_json.push(J::O(vec![
            ("laps", J::I(u64::from(s.laps))),
            ("t_s", J::N(s.t_s)),
            ("offered", J::I(s.store.offered())),
            ("kept", J::I(s.store.len() as u64)),
            ("bandwidth_m", J::A(vec![J::N(bw.0), J::N(bw.1)])),
            (
                "casual_path",
                J::O(vec![
                    ("casual_mean_density", J::N(contrast.casual_mean)),
                    ("regular_mean_density", J::N(contrast.regular_mean)),
                    ("ratio", J::N(contrast.ratio)),
                    ("casual_samples", J::I(contrast.casual_samples as u64)),
                ]),
            ),
            ("vs_true_presence", comparison_json(&vs_truth)),
            ("map_file", J::S(format!("workers_{tag}.grovemap"))),
        ]));
    }
    let (slam_rms, odom_rms) = run.trajectory_rms_m();
    outln!("trajectory RMS error: SLAM {slam_rms:.3} m, odometry {odom_rms:.3} m");
    outln!("{}", stage_line(&run, wall_s));
    timing_png(
        &a.out.join("fig12_timing.png"),
        &run,
        "Run time per stage (workers)",
    )?;
    let report = J::O(vec![
        ("parameters", params_json(&scenario, &config, laps, &spec)),
        ("snapshots", J::A(snaps_json)),
        (
            "trajectory_rms_m",
            J::O(vec![("slam", J::N(slam_rms)), ("odometry", J::N(odom_rms))]),
        ),
    ]);
    write_json(&a.out.join("report.json"), &report)?;
    write_timing(&a.out, timing_fields(&run, wall_s))?;
    match ratios.as_slice() {
        [] => {}
        [(laps, ratio)] => outln!(
            "casual path relative density: {} after {laps} {}",
            or_na(*ratio, 3, "no regular-path density"),
            if *laps == 1 { "lap" } else { "laps" }
        ),
        [(first_laps, first), .., (last_laps, last)] => outln!(
            "casual path relative density: {} after {first_laps} {}, {} after {last_laps} laps",
            or_na(*first, 3, "no regular-path density"),
            if *first_laps == 1 { "lap" } else { "laps" },
            or_na(*last, 3, "no regular-path density")
        ),
    }
    outln!(
        "wrote report.json, timing.json, workers_lap*.grovemap, fig8_lap*.png, truth_lap*.png and fig12_timing.png to {}",
        a.out.display()
    );
    Ok(())
}

/// The person who walks farthest in a pedestrian file, for the trial's crossing.
fn read_track(path: &Path, frame_rate_hz: Option<f64>) -> Result<RecordedTrack> {
    // Checked here so that the error names the flag and gives the OS's reason once.
    let meta = std::fs::metadata(path)
        .with_context(|| format!("--pedestrians {}: cannot read it", path.display()))?;
    anyhow::ensure!(
        meta.is_file(),
        "--pedestrians {}: not a file",
        path.display()
    );
    // What the file looks like decides first, so that a scan log or the Edinburgh tracks'
    // MATLAB form is named as such rather than read as pedestrian rows that are not there.
    match grovemap_io::sniff_format(path) {
        Ok(LogFormat::Pedestrians) => {}
        Ok(other) => anyhow::bail!(
            "--pedestrians {}: this reads as {}, not a pedestrian trajectory file (ETH/UCY \
             obsmat.txt, or the Edinburgh Forum CSV with a track_id,frame,... header)",
            path.display(),
            other.description()
        ),
        Err(e) => return Err(anyhow::Error::new(e).context("--pedestrians")),
    }
    let options = LogOptions {
        frame_rate_hz,
        ..LogOptions::default()
    };
    let log = LogReader::open(path, Some(LogFormat::Pedestrians), options)?;
    let mut rows = Vec::new();
    for record in log {
        if let LogRecord::Person(p) = record? {
            rows.push((p.person_id, p.observation.time_s, p.observation.position));
        }
    }
    let n = rows.len();
    RecordedTrack::farthest_walker(rows, 10).with_context(|| {
        format!(
            "{}: no person with at least 10 positions who moves (of {n} rows)",
            path.display()
        )
    })
}

fn contact_json(c: &ContactStats) -> J {
    J::O(vec![
        ("collisions", J::I(c.collisions)),
        ("overlap_s", J::N(c.overlap_s)),
        ("min_clearance_m", J::N(c.min_clearance_m)),
        (
            "min_clearance_approaching_m",
            J::N(c.min_clearance_approaching_m),
        ),
    ])
}

fn zones_json(z: &[ZoneStats; 3]) -> J {
    J::O(
        Zone::ALL
            .iter()
            .zip(z)
            .map(|(zone, s)| {
                let frac = |v: f64| if s.samples == 0 { f64::NAN } else { v };
                (
                    zone.name(),
                    J::O(vec![
                        ("samples", J::I(s.samples)),
                        ("mean_speed_mps", J::N(s.mean_speed_mps)),
                        ("min_speed_mps", J::N(s.min_speed_mps)),
                        ("mean_p", J::N(s.mean_p)),
                        // Fractions of no periods are undefined (null), not 0.
                        ("stopped_fraction", J::N(frac(s.stopped_fraction))),
                        ("safety_stop_fraction", J::N(frac(s.safety_stop_fraction))),
                        ("stalled_fraction", J::N(frac(s.stalled_fraction))),
                    ]),
                )
            })
            .collect(),
    )
}

fn zone_line(z: &[ZoneStats; 3]) -> String {
    Zone::ALL
        .iter()
        .zip(z)
        .map(|(zone, s)| {
            if s.samples == 0 {
                format!("{} n/a (no periods there)", zone.name())
            } else {
                format!(
                    "{} {:.3} m/s (p {:.3}, {} periods)",
                    zone.name(),
                    s.mean_speed_mps,
                    s.mean_p,
                    s.samples
                )
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}

fn trial_params_json(c: &TrialConfig, person: J) -> J {
    let g = &c.scenario.grove;
    let n = &c.nav;
    let stool = &c.scenario.obstacles[0];
    J::O(vec![
        ("scenario", J::S("trial".to_owned())),
        ("seed", J::I(c.scenario.seed)),
        ("duration_s", J::N(c.duration_s)),
        ("rows", J::I(u64::from(g.rows))),
        ("trees_per_row", J::I(u64::from(g.trees_per_row))),
        ("row_spacing_m", J::N(g.row_spacing_m)),
        ("tree_spacing_m", J::N(g.tree_spacing_m)),
        ("cone_radius_m", J::N(g.trunk_radius_m)),
        (
            "stool",
            J::A(vec![J::N(stool.x_m), J::N(stool.y_m), J::N(stool.radius_m)]),
        ),
        (
            "crossing",
            J::A(vec![
                J::N(c.crossing.from.x),
                J::N(c.crossing.from.y),
                J::N(c.crossing.to.x),
                J::N(c.crossing.to.y),
            ]),
        ),
        ("person", person),
        ("person_radius_m", J::N(c.crossing.radius_m)),
        ("person_yield_m", J::N(c.crossing.yield_m)),
        ("path_speed_mps", J::N(n.path.speed_mps)),
        ("k_p", J::N(n.fusion.k_p)),
        ("k_iv_mps", J::N(n.fusion.k_iv_mps)),
        ("k_iw_radps", J::N(n.fusion.k_iw_radps)),
        ("d_min_m", J::N(n.impedance.d_min_m)),
        ("d_max_m", J::N(n.impedance.d_max_m)),
        ("safety_m", J::N(n.impedance.safety_m)),
        (
            "collision_area_m",
            J::A(vec![
                J::N(n.area.length_m),
                J::N(n.area.width_m),
                J::N(n.area.offset_m),
            ]),
        ),
        ("estimator", estimator_json(n.estimator)),
        ("delta_m", J::N(c.mapping.delta_m)),
        ("quota", J::I(c.mapping.quota as u64)),
        ("bandwidth_m", J::N(c.bandwidth_m)),
        (
            "body_m",
            J::A(vec![J::N(c.body().length_m), J::N(c.body().width_m)]),
        ),
        ("zone_radius_m", J::N(c.zone_radius_m)),
        ("stop_speed_mps", J::N(c.stop_speed_mps)),
    ])
}

/// The collision-probability estimator as an object: its kind and its counts.
fn estimator_json(e: grovemap::nav::CollisionEstimator) -> J {
    use grovemap::nav::CollisionEstimator as E;
    match e {
        E::Random { samples } => J::O(vec![
            ("kind", J::S("random".to_owned())),
            ("samples", J::I(samples as u64)),
        ]),
        E::Lattice { nx, ny } => J::O(vec![
            ("kind", J::S("lattice".to_owned())),
            ("nx", J::I(nx as u64)),
            ("ny", J::I(ny as u64)),
        ]),
        E::Exact => J::O(vec![("kind", J::S("exact".to_owned()))]),
    }
}

/// A clearance with its unit, or `n/a` when nothing of the kind was met (no physics step:
/// the report has `null`).
fn clearance(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.3} m")
    } else {
        "n/a (none met)".to_owned()
    }
}

/// `series.csv`: one row per control period. Its `lap` column is the 1-based number of the
/// lap being driven (1 on the first lap), as in `report.json`'s `stool_min_speed_by_lap`
/// and the console ("lap 2 on" is `lap >= 2`).
fn trial_series_csv(path: &Path, run: &TrialRun) -> Result<()> {
    let mut s = String::from(
        "t_s,v_ref_mps,v_cmd_mps,v_true_mps,w_cmd_radps,p,safety_stop,x_true_m,y_true_m,theta_true_rad,x_slam_m,y_slam_m,person_x_m,person_y_m,lap,zone\n",
    );
    for (k, x) in run.samples().iter().enumerate() {
        let person = run
            .person_path()
            .get(k)
            .copied()
            .unwrap_or(Point2::new(f64::NAN, f64::NAN));
        s.push_str(&format!(
            "{:.1},{:.4},{:.4},{:.4},{:.4},{:.6},{},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{},{}\n",
            x.t_s,
            x.v_ref_mps,
            x.v_cmd_mps,
            x.v_true_mps,
            x.w_cmd_radps,
            x.p,
            u8::from(x.safety_stop),
            x.true_pose.x_m,
            x.true_pose.y_m,
            x.true_pose.theta_rad,
            x.slam_pose.x_m,
            x.slam_pose.y_m,
            person.x,
            person.y,
            x.lap + 1,
            x.zone.name()
        ));
    }
    write_atomic(path, |w| w.write_all(s.as_bytes()))?;
    Ok(())
}

fn trial_fig11(path: &Path, run: &TrialRun) -> Result<()> {
    let pick = |f: fn(&grovemap_sim::trial::TrialSample) -> f64| {
        run.samples().iter().map(|x| (x.t_s, f(x))).collect()
    };
    render_line_chart(
        path,
        &LineChart {
            title: "Linear speed and collision probability (Fig. 11)".to_owned(),
            x_label: "time (s)".to_owned(),
            y_label: "speed (m/s) and probability p".to_owned(),
            series: vec![
                Series {
                    // The path follower's: it turns on the spot at the path's corners, where
                    // the drops to 0 are geometry, not caution.
                    label: "reference speed v (m/s; 0 when turning on the spot at a corner)"
                        .to_owned(),
                    points: pick(|x| x.v_ref_mps),
                },
                Series {
                    label: "commanded speed v_c (m/s)".to_owned(),
                    points: pick(|x| x.v_cmd_mps),
                },
                Series {
                    label: "actual speed (m/s)".to_owned(),
                    points: pick(|x| x.v_true_mps),
                },
                Series {
                    label: "collision probability p".to_owned(),
                    points: pick(|x| x.p),
                },
                Series {
                    // Algorithm 2's slowdown alone, where the follower asks to move.
                    label: "caution v_c / v (where v > 0.05 m/s)".to_owned(),
                    points: run
                        .samples()
                        .iter()
                        .filter(|x| x.v_ref_mps > 0.05)
                        .map(|x| (x.t_s, x.v_cmd_mps / x.v_ref_mps))
                        .collect(),
                },
            ],
            log_y: false,
            size_px: (1400, 600),
        },
    )?;
    Ok(())
}

/// The grid of the trial's map figure (and the map file's default grid): the grove's area
/// and 2.5 m around it in 5 cm cells.
fn trial_grid(run: &TrialRun) -> Result<GridSpec> {
    let area = run.mapping().simulation().world().grove().area();
    Ok(GridSpec::covering(&area, 0.05, 2.5)?)
}

fn trial_fig10(path: &Path, run: &TrialRun, spec: &GridSpec) -> Result<()> {
    let mapping = run.mapping();
    let world = mapping.simulation().world();
    let kde = grovemap::Kde::new(mapping.bounded(), run.bandwidth());
    let grid = kde.density_grid(spec)?;
    fig(
        path,
        &grid,
        format!(
            "Trial map after {:.0} s (C = {}, h = {} m)",
            run.time_s(),
            run.config().mapping.quota,
            run.config().bandwidth_m
        ),
        &mapping.slam_trees(),
        world.grove().trunk_positions(),
        (mapping.slam_path(), mapping.odom_path()),
        None,
    )
}

/// Mean walking speeds of a recorded pedestrian outside this range draw a warning (a wrong
/// --frame-rate, most likely), m/s.
const PLAUSIBLE_WALK_MPS: (f64, f64) = (0.2, 3.0);

fn trial(a: &SimulateTrialArgs) -> Result<()> {
    // clap has checked the range (`flags::simulated_s`); kept for callers that build the
    // arguments by hand.
    anyhow::ensure!(
        a.duration_s.is_finite()
            && a.duration_s > 0.0
            && a.duration_s <= crate::flags::MAX_SIMULATED_S,
        "--duration-s must be a positive number of seconds up to {}, not {}",
        crate::flags::MAX_SIMULATED_S,
        a.duration_s
    );
    let mut config = TrialConfig::paper();
    config.scenario.seed = a.seed;
    config.duration_s = a.duration_s;
    let recorded = a
        .pedestrians
        .as_deref()
        .map(|p| read_track(p, a.frame_rate))
        .transpose()?;
    let person = match (&recorded, &a.pedestrians) {
        (Some(t), Some(file)) => {
            let v = t.mean_speed_mps();
            if !(PLAUSIBLE_WALK_MPS.0..=PLAUSIBLE_WALK_MPS.1).contains(&v) {
                warnln!(
                    "the recorded person walks at {v:.2} m/s on average{}, not a walking speed ({} to {} m/s): is the frame rate right?",
                    a.frame_rate
                        .map_or(String::new(), |hz| format!(" with --frame-rate {hz} Hz")),
                    PLAUSIBLE_WALK_MPS.0,
                    PLAUSIBLE_WALK_MPS.1
                );
            }
            outln!(
                "person: id {} of {} ({} positions, {:.1} s, {:.1} m start to end, {:.2} m/s), fitted onto the crossing",
                t.person_id(),
                file.display(),
                t.len(),
                t.duration_s(),
                t.displacement_m(),
                t.mean_speed_mps()
            );
            J::O(vec![
                ("kind", J::S("recorded".to_owned())),
                ("file", J::S(file.display().to_string())),
                ("person_id", J::I(t.person_id())),
                ("positions", J::I(t.len() as u64)),
                ("duration_s", J::N(t.duration_s())),
                ("displacement_m", J::N(t.displacement_m())),
                ("mean_speed_mps", J::N(t.mean_speed_mps())),
            ])
        }
        _ => J::O(vec![
            ("kind", J::S("scripted".to_owned())),
            ("speed_mps", J::N(config.crossing.speed_mps)),
            ("pause_s", J::N(config.crossing.pause_s)),
        ]),
    };
    let _out_dir = crate::commands::create_out_dir(&a.out)?;
    let epoch = Instant::now();
    let mut run =
        TrialRun::new(&config, recorded)?.with_clock(move || epoch.elapsed().as_secs_f64());
    let inputs: Vec<&Path> = a.pedestrians.as_deref().into_iter().collect();
    let mut bag = a
        .bag
        .as_deref()
        .map(|p| {
            let delta = config.mapping.delta_m;
            BagRecorder::create(p, run.mapping().simulation(), delta, &inputs)
        })
        .transpose()?;
    let bar = super::progress_bar(
        a.duration_s.ceil() as u64,
        "{spinner} trial [{bar:30}] {pos}/{len} s simulated ({msg}, {elapsed} elapsed)",
    )?;
    bar.set_message("lap 1");
    let started = Instant::now();
    let mut k = 0u64;
    while run.step()? {
        if let (Some(b), Some(f)) = (bag.as_mut(), run.mapping().last_frame()) {
            b.record(f)?;
            if let Some(&p) = run.person_path().last() {
                b.record_person(f.t_s, p)?;
            }
        }
        k += 1;
        if k.is_multiple_of(50) {
            bar.set_position((run.time_s() as u64).min(bar.length().unwrap_or(u64::MAX)));
            if let Some(x) = run.samples().last() {
                bar.set_message(format!(
                    "lap {}, v {:.2} m/s, p {:.2}",
                    x.lap + 1,
                    x.v_true_mps,
                    x.p
                ));
            }
        }
    }
    bar.finish_and_clear();
    let wall_s = started.elapsed().as_secs_f64();
    if let Some(b) = bag {
        b.finish()?;
    }
    let s: TrialSummary = run.summary();

    outln!(
        "trial: {:.1} s simulated{} in {wall_s:.1} s wall; {} laps completed{}, {:.1} m driven",
        s.duration_s,
        if s.duration_s > a.duration_s + 1e-9 {
            format!(
                " (--duration-s {} rounded up to whole 0.1 s control periods)",
                a.duration_s
            )
        } else {
            String::new()
        },
        s.laps,
        if run.samples().last().is_some_and(|x| x.lap == s.laps) {
            format!(" (lap {} under way)", s.laps + 1)
        } else {
            String::new()
        },
        s.distance_m
    );
    outln!(
        "collisions: {} (cones {}, stool {}, person {}); min clearance {} (cones {}, stool {}, person {})",
        s.collisions,
        s.cones.collisions,
        s.stool.collisions,
        s.person.collisions,
        clearance(s.min_clearance_m),
        clearance(s.cones.min_clearance_m),
        clearance(s.stool.min_clearance_m),
        clearance(s.person.min_clearance_m)
    );
    outln!(
        "min clearance the robot drove or turned into: {} (cones {}, stool {}, person {}); a person may pass a stopped robot closer",
        clearance(s.min_clearance_approaching_m),
        clearance(s.cones.min_clearance_approaching_m),
        clearance(s.stool.min_clearance_approaching_m),
        clearance(s.person.min_clearance_approaching_m)
    );
    outln!("mean speed, whole run: {}", zone_line(&s.zones_all));
    outln!("mean speed, lap 2 on:  {}", zone_line(&s.zones_later));
    let by_lap: Vec<String> = s
        .stool_min_speed_by_lap
        .iter()
        .map(|(lap, v)| format!("lap {}: {v:.3}", lap + 1))
        .collect();
    let stool_later = s.zones_later[0];
    outln!(
        "at the stool from lap 2 on: min speed per lap (m/s) {}; stopped {} of the time there",
        if by_lap.is_empty() {
            "none (no later lap reached it)".to_owned()
        } else {
            by_lap.join(", ")
        },
        if stool_later.samples == 0 {
            "n/a (no periods there)".to_owned()
        } else {
            format!("{:.1} %", 100.0 * stool_later.stopped_fraction)
        }
    );
    outln!(
        "stopped (true speed < {} m/s): {:.2} % of the run; safety stop on {:.2} %; command stalled (obstacle terms cancelling the path's) {:.2} %; the person waited {:.1} s for the robot",
        config.stop_speed_mps,
        100.0 * s.stopped_fraction,
        100.0 * s.safety_stop_fraction,
        100.0 * s.stalled_fraction,
        s.person_waited_s
    );
    outln!(
        "store: {} observations offered, {} kept",
        s.offered,
        s.stored
    );

    let out = &a.out;
    trial_series_csv(&out.join("series.csv"), &run)?;
    trial_fig11(&out.join("fig11_speed.png"), &run)?;
    let spec = trial_grid(&run)?;
    trial_fig10(&out.join("fig10_map.png"), &run, &spec)?;
    let bw = config.bandwidth_m;
    save(
        &out.join("trial.grovemap"),
        run.mapping().bounded(),
        (bw, bw),
        &spec,
        run.mapping().looks(),
        Some(run.mapping().map_grove()),
    )?;
    let report = J::O(vec![
        ("parameters", trial_params_json(&config, person)),
        (
            "results",
            J::O(vec![
                ("simulated_s", J::N(s.duration_s)),
                ("control_periods", J::I(run.samples().len() as u64)),
                ("laps", J::I(s.laps)),
                (
                    "lap_numbering",
                    J::S("laps counts completed laps; series.csv's lap column and stool_min_speed_by_lap's lap are the 1-based number of the lap being driven (1 = the first lap)".to_owned()),
                ),
                ("distance_m", J::N(s.distance_m)),
                ("collisions", J::I(s.collisions)),
                ("min_clearance_m", J::N(s.min_clearance_m)),
                (
                    "min_clearance_approaching_m",
                    J::N(s.min_clearance_approaching_m),
                ),
                (
                    "contacts",
                    J::O(vec![
                        ("cones", contact_json(&s.cones)),
                        ("stool", contact_json(&s.stool)),
                        ("person", contact_json(&s.person)),
                    ]),
                ),
                ("zones_whole_run", zones_json(&s.zones_all)),
                ("zones_from_lap_2", zones_json(&s.zones_later)),
                (
                    "stool_min_speed_by_lap",
                    J::A(
                        s.stool_min_speed_by_lap
                            .iter()
                            .map(|&(lap, v)| {
                                J::O(vec![("lap", J::I(lap + 1)), ("min_speed_mps", J::N(v))])
                            })
                            .collect(),
                    ),
                ),
                ("stopped_fraction", J::N(s.stopped_fraction)),
                ("safety_stop_fraction", J::N(s.safety_stop_fraction)),
                ("stalled_fraction", J::N(s.stalled_fraction)),
                ("person_waited_s", J::N(s.person_waited_s)),
                ("offered", J::I(s.offered)),
                ("stored", J::I(s.stored as u64)),
            ]),
        ),
        (
            "files",
            J::A(
                [
                    "timing.json",
                    "series.csv",
                    "fig11_speed.png",
                    "fig10_map.png",
                    "fig12_timing.png",
                    "trial.grovemap",
                ]
                .iter()
                .map(|f| J::S((*f).to_owned()))
                .collect(),
            ),
        ),
    ]);
    write_json(&out.join("report.json"), &report)?;
    write_timing(out, timing_fields(run.mapping(), wall_s))?;
    timing_png(
        &out.join("fig12_timing.png"),
        run.mapping(),
        &format!(
            "Fig. 12: run time per stage (bounded store C = {}, full after {})",
            config.mapping.quota,
            run.mapping()
                .timing_bins()
                .iter()
                .find(|b| b.stored >= config.mapping.quota)
                .map_or("never".to_owned(), |b| format!("{:.0} s", b.t_s))
        ),
    )?;
    outln!("{}", stage_line(run.mapping(), wall_s));
    outln!(
        "wrote report.json, timing.json, series.csv, fig11_speed.png, fig10_map.png, fig12_timing.png and trial.grovemap to {}",
        out.display()
    );
    Ok(())
}

/// `grovemap simulate coverage`: the uneven-coverage scenario of issue 9.
fn coverage(a: &CoverageArgs) -> Result<()> {
    use grovemap::effort::Layer;
    use grovemap_sim::coverage::{
        CorridorEstimate, CoverageConfig, best_fit_scale, run_coverage_recorded,
    };
    let config = CoverageConfig {
        seed: a.seed,
        passes_busy: a.passes_busy,
        passes_quiet: a.passes_quiet,
        corridor_length_m: a.corridor_length,
        presence: a.presence,
        hits_quota: a.quota,
        looks_quota: a.looks_quota,
        looks_per_m: a.looks_per_m,
        ..CoverageConfig::default()
    };
    // The drive, checked before the run: every pass walks a corridor's length.
    let drive_s = (f64::from(config.passes_busy) + f64::from(config.passes_quiet))
        * config.corridor_length_m
        / config.speed_mps;
    anyhow::ensure!(
        drive_s <= crate::flags::MAX_SIMULATED_S,
        "--passes-busy {} and --passes-quiet {} along {} m corridors at {} m/s would drive {:.0} s simulated, more than the {} s (one day) a simulation may run",
        a.passes_busy,
        a.passes_quiet,
        config.corridor_length_m,
        config.speed_mps,
        drive_s,
        crate::flags::MAX_SIMULATED_S
    );
    // The figures' grid, checked before the run: both corridors and the laser's reach.
    let area = Rect::new(
        Point2::new(
            -config.laser.range_max_m - 1.0,
            -config.laser.range_max_m - 3.0,
        ),
        Point2::new(
            config.corridor_gap_m + config.laser.range_max_m + 1.0,
            config.corridor_length_m + config.laser.range_max_m + 3.0,
        ),
    )
    .context("figure extent")?;
    let cells = (area.width() / a.resolution).ceil() * (area.height() / a.resolution).ceil();
    anyhow::ensure!(
        cells <= MAX_FIGURE_CELLS,
        "--resolution {} m: the figures would have {cells:.0} cells over {:.0} m x {:.0} m, more than {MAX_FIGURE_CELLS:.0}; use a coarser resolution",
        a.resolution,
        area.width(),
        area.height()
    );
    let spec = GridSpec::covering(&area, a.resolution, 0.0).context("--resolution")?;
    let _out_dir = crate::commands::create_out_dir(&a.out)?;
    let bar = super::progress_bar(
        1000,
        "{spinner} simulating [{bar:30}] {percent}% ({elapsed} elapsed)",
    )?;
    // The classification threshold printed for mapping the bag again: the workers stand
    // more than a metre from the trees, so 0.3 m separates them.
    const COVERAGE_DELTA_M: f64 = 0.3;
    let mut recorder = a
        .bag
        .as_deref()
        .map(|p| {
            let laser = grovemap_sim::Laser::new(config.laser.clone())?;
            // The corridors' trees are written once the run has placed them.
            let placeholder = grovemap::Grove::List(grovemap::TreeList::new(
                vec![Point2::new(0.0, 0.0)],
                config.trunk_radius_m,
            )?);
            BagRecorder::create_with(p, laser, placeholder, COVERAGE_DELTA_M, &[])
        })
        .transpose()?;
    let mut record_error: Option<anyhow::Error> = None;
    let started = Instant::now();
    let run = run_coverage_recorded(
        &config,
        |f| bar.set_position((f * 1000.0) as u64),
        |frame| {
            if let Some(r) = recorder.as_mut()
                && record_error.is_none()
                && let Err(e) = r.record(frame)
            {
                record_error = Some(e);
            }
        },
    )?;
    bar.finish_and_clear();
    if let Some(e) = record_error {
        return Err(e);
    }
    if let Some(mut r) = recorder {
        r.set_grove(grovemap::Grove::List(grovemap::TreeList::new(
            run.trees.clone(),
            config.trunk_radius_m,
        )?));
        r.finish()?;
    }
    let wall_s = started.elapsed().as_secs_f64();
    let truth = config.presence;
    let [busy, quiet] = &run.corridors;
    // One least-squares scale per map over both corridors (it cannot favour either).
    let s_hits = best_fit_scale(&[(busy.hit_density, truth), (quiet.hit_density, truth)]);
    let s_pres = best_fit_scale(&[(busy.presence, truth), (quiet.presence, truth)]);
    let (hit_ratio, presence_ratio) = run.ratios();
    let corridor_json = |e: &CorridorEstimate| {
        J::O(vec![
            ("corridor", J::S(e.name.to_owned())),
            ("passes", J::I(u64::from(e.passes))),
            ("true_presence", J::N(e.truth)),
            ("worker_hits_offered", J::I(e.hits_offered)),
            ("effort_m_s_per_m2", J::N(e.effort_m_s_per_m2)),
            ("confidence", J::N(e.confidence)),
            ("hit_density_per_m2", J::N(e.hit_density)),
            ("hit_density_scaled", J::N(s_hits * e.hit_density)),
            (
                "hit_density_scaled_relative_error",
                J::N((s_hits * e.hit_density - truth) / truth),
            ),
            ("presence", J::N(e.presence)),
            ("presence_se", J::N(e.presence_se)),
            (
                "presence_relative_error",
                J::N((e.presence - truth) / truth),
            ),
            ("presence_scaled", J::N(s_pres * e.presence)),
            (
                "presence_scaled_relative_error",
                J::N((s_pres * e.presence - truth) / truth),
            ),
        ])
    };
    let bw = grovemap::Bandwidth::isotropic(config.bandwidth_m)?;
    let mut map =
        ObjectMap::new(run.hits.clone(), BandwidthChoice::Fixed(bw)).with_looks(run.looks.clone());
    map.set_grove(None);
    save_map(&a.out.join("coverage.grovemap"), &map)?;

    // Both maps side by side over both corridors.
    let pm = run.presence_map()?;
    let hits = pm.grid(Layer::Hits, &spec)?;
    let pres = pm.grid(Layer::Presence, &spec)?;
    let pres_values: Vec<f64> = pres
        .values
        .values()
        .iter()
        .zip(&pres.known)
        .map(|(&v, &k)| if k { v } else { f64::NAN })
        .collect();
    let pres_grid = DensityGrid::from_values(spec, pres_values)?;
    let spots: Vec<Point2> = run.spots.iter().map(|&(_, p)| p).collect();
    let base = PlotOptions {
        colormap: Colormap::WhiteRed,
        true_trees: run.trees.clone(),
        trees: spots,
        labels: [
            "worker places (true presence equal)".to_owned(),
            String::new(),
            "trees".to_owned(),
            String::new(),
        ],
        width_px: 900,
        ..PlotOptions::default()
    };
    let hits_opts = PlotOptions {
        title: format!("hit density (the paper's): busy / quiet = {hit_ratio:.2}"),
        vmax: display_top(&hits.values),
        ..base.clone()
    };
    let pres_opts = PlotOptions {
        title: format!("presence probability: busy / quiet = {presence_ratio:.2}"),
        value_label: "presence probability (grey: unknown)".to_owned(),
        vmax: display_top(&pres_grid),
        ..base
    };
    grovemap_io::render_side_by_side(
        &a.out.join("coverage.png"),
        &[(&hits.values, &hits_opts), (&pres_grid, &pres_opts)],
    )?;

    let report = J::O(vec![
        ("scenario", J::S("uneven coverage (issue 9): busy corridor (left) driven passes_busy times, quiet (right) passes_quiet times, same true presence".to_owned())),
        ("seed", J::I(a.seed)),
        ("parameters", J::O(vec![
            ("corridor_length_m", J::N(config.corridor_length_m)),
            ("corridor_gap_m", J::N(config.corridor_gap_m)),
            ("spots_per_corridor", J::I(u64::from(config.spots_per_corridor))),
            ("worker_radius_m", J::N(config.worker_radius_m)),
            ("cycle_s", J::N(config.cycle_s)),
            ("speed_mps", J::N(config.speed_mps)),
            ("laser_range_max_m", J::N(config.laser.range_max_m)),
            ("bandwidth_m", J::N(config.bandwidth_m)),
            ("look_length_m", J::N(run.look_length_m)),
            ("looks_per_m", J::N(config.looks_per_m)),
            ("hits_quota", J::I(config.hits_quota as u64)),
            ("looks_quota", J::I(config.looks_quota as u64)),
            ("min_looks", J::N(config.min_looks)),
        ])),
        ("scans", J::I(run.scans)),
        ("simulated_s", J::N(run.duration_s)),
        ("hits", J::O(vec![
            ("offered", J::I(run.hits.offered())),
            ("kept", J::I(run.hits.len() as u64)),
            ("p", J::N(run.hits.p())),
        ])),
        ("looks", J::O(vec![
            ("offered", J::I(run.looks.store().offered())),
            ("kept", J::I(run.looks.store().len() as u64)),
            ("p", J::N(run.looks.store().p())),
            ("memory_bytes", J::I(run.looks.memory_bytes() as u64)),
        ])),
        ("scaling", J::S("hit density and presence are each scaled by the one least-squares factor s = sum(x * truth) / sum(x^2) over both corridors; presence is also reported raw (it is a probability, diluted by the free ground around a worker inside the kernel window)".to_owned())),
        ("hit_density_scale", J::N(s_hits)),
        ("presence_scale", J::N(s_pres)),
        ("corridors", J::A(vec![corridor_json(busy), corridor_json(quiet)])),
        ("ratio_busy_over_quiet", J::O(vec![
            ("truth", J::N(1.0)),
            ("hit_density", J::N(hit_ratio)),
            ("presence", J::N(presence_ratio)),
            ("effort", J::N(busy.effort_m_s_per_m2 / quiet.effort_m_s_per_m2)),
        ])),
    ]);
    write_json(&a.out.join("report.json"), &report)?;
    write_timing(
        &a.out,
        vec![
            ("wall_s", J::N(wall_s)),
            (
                "wall_s_covers",
                J::S(
                    "the simulation (scans, store updates); the maps and figures come after"
                        .to_owned(),
                ),
            ),
        ],
    )?;
    outln!(
        "busy / quiet (truth 1.0): hit density {}, presence {}; effort {}",
        or_na(hit_ratio, 3, "no hit density in the quiet corridor"),
        or_na(presence_ratio, 3, "no presence in the quiet corridor"),
        or_na(
            busy.effort_m_s_per_m2 / quiet.effort_m_s_per_m2,
            2,
            "no looks kept in the quiet corridor"
        )
    );
    let pct = |v: f64| {
        if v.is_finite() {
            format!("{v:+.1} %")
        } else {
            "n/a".to_owned()
        }
    };
    for e in [busy, quiet] {
        outln!(
            "  {:5} ({} pass{}): hit density {}/m^2 (scaled {}, error {}), presence {} +- {} (raw error {}, scaled {}, error {}), confidence {:.0}",
            e.name,
            e.passes,
            if e.passes == 1 { "" } else { "es" },
            or_na(e.hit_density, 4, "none"),
            or_na(s_hits * e.hit_density, 3, "no scale"),
            pct(100.0 * (s_hits * e.hit_density - truth) / truth),
            or_na(e.presence, 4, "unknown"),
            or_na(e.presence_se, 4, "unknown"),
            pct(100.0 * (e.presence - truth) / truth),
            or_na(s_pres * e.presence, 3, "no scale"),
            pct(100.0 * (s_pres * e.presence - truth) / truth),
            e.confidence
        );
    }
    outln!(
        "wrote report.json, timing.json, coverage.png and coverage.grovemap to {} ({} scans simulated in {wall_s:.1} s wall; {:.1} s in all, with the maps and figures)",
        a.out.display(),
        run.scans,
        started.elapsed().as_secs_f64()
    );
    // The map file does not keep the look length; the tools' default (0.3 m) is not this run's.
    outln!(
        "presence uses look length {:.4} m (a worker's mean chord): give `--look-length {:.4}` to render, query or export coverage.grovemap's presence as this report does",
        run.look_length_m,
        run.look_length_m
    );
    Ok(())
}
