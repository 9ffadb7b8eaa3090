//! `grovemap simulate weeds|workers`: the paper's Section 6 simulations, run by
//! `grovemap_sim::experiment`; this module only drives the run, shows progress and writes the
//! report, the maps and the figures.

use std::io::Write as _;
use std::path::Path;
use std::time::Instant;

use anyhow::{Context as _, Result};
use grovemap::kde::{DensityGrid, GridSpec};
use grovemap::{Bandwidth, BandwidthChoice, ObjectMap, ObservationStore, Point2, Rect};
use grovemap_io::{
    Colormap, ContourLevels, LineChart, PlotOptions, Series, render_heatmap, render_line_chart,
    save_map, write_atomic, write_grid_npy, write_npy_f64,
};
use grovemap_sim::experiment::{
    GridComparison, MappingConfig, MappingRun, Stage, casual_contrast, compare_grids,
    histogram_map, kde_map, map_grid, presence_truth, weed_truth,
};
use grovemap_sim::{PathConfig, Scenario};
use indicatif::{ProgressBar, ProgressStyle};

use crate::cli::{SimulateArgs, SimulateRunArgs, SimulateWhich};

/// Margin of the common map grid around the grove's area, metres.
const MARGIN_M: f64 = 4.0;

pub fn run(a: &SimulateArgs) -> Result<()> {
    match &a.which {
        SimulateWhich::Weeds(r) => weeds(r),
        SimulateWhich::Workers(r) => workers(r),
    }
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

/// The scenario with the command line's seed, laps and grove size.
fn scenario(mut s: Scenario, a: &SimulateRunArgs, default_laps: u32) -> Result<(Scenario, u32)> {
    anyhow::ensure!(a.rows >= 2, "--rows must be at least 2");
    anyhow::ensure!(a.trees_per_row >= 2, "--trees-per-row must be at least 2");
    let laps = a.laps.unwrap_or(default_laps);
    anyhow::ensure!(laps >= 1, "--laps must be at least 1");
    s.seed = a.seed;
    s.grove.rows = a.rows;
    s.grove.trees_per_row = a.trees_per_row;
    if let PathConfig::Eight { margin_m, .. } = s.path {
        s.path = PathConfig::Eight { laps, margin_m };
    }
    Ok((s, laps))
}

/// Runs to the end with a progress bar in simulated seconds; returns the wall time.
fn drive(run: &mut MappingRun, scenario: &Scenario) -> Result<f64> {
    let estimate_s = run.simulation().path().length_m() / scenario.follower.speed_mps;
    let bar = ProgressBar::new(estimate_s.ceil() as u64).with_style(
        ProgressStyle::with_template(
            "{spinner} simulating [{bar:30}] {pos}/{len} s simulated ({msg}, {elapsed} elapsed)",
        )
        .context("progress template")?
        .progress_chars("=> "),
    );
    let started = Instant::now();
    let mut k = 0u64;
    while run.step()? {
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
    Ok(started.elapsed().as_secs_f64())
}

fn new_run(scenario: &Scenario, config: &MappingConfig) -> Result<MappingRun> {
    let epoch = Instant::now();
    Ok(MappingRun::new(scenario, config)?.with_clock(move || epoch.elapsed().as_secs_f64()))
}

fn timing_json(run: &MappingRun, wall_s: f64) -> J {
    let totals = run.stage_totals_s();
    let frames = run.frames().max(1) as f64;
    let stages = Stage::ALL
        .iter()
        .map(|s| {
            let i = Stage::ALL.iter().position(|x| x == s).unwrap_or(0);
            J::O(vec![
                ("stage", J::S(s.name().to_owned())),
                ("total_s", J::N(totals[i])),
                ("mean_ms_per_scan", J::N(1e3 * totals[i] / frames)),
            ])
        })
        .collect();
    let bins = run.timing_bins();
    J::O(vec![
        ("wall_s", J::N(wall_s)),
        ("scans", J::I(run.frames())),
        ("simulated_s", J::N(run.time_s())),
        ("stages", J::A(stages)),
        (
            "series",
            J::O(vec![
                ("t_s", J::A(bins.iter().map(|b| J::N(b.t_s)).collect())),
                (
                    "stored",
                    J::A(bins.iter().map(|b| J::I(b.stored as u64)).collect()),
                ),
                (
                    "classification_ms",
                    J::A(bins.iter().map(|b| J::N(b.mean_ms[0])).collect()),
                ),
                (
                    "slam_ms",
                    J::A(bins.iter().map(|b| J::N(b.mean_ms[1])).collect()),
                ),
                (
                    "subsampling_ms",
                    J::A(bins.iter().map(|b| J::N(b.mean_ms[2])).collect()),
                ),
                (
                    "probability_ms",
                    J::A(bins.iter().map(|b| J::N(b.mean_ms[3])).collect()),
                ),
            ]),
        ),
    ])
}

fn timing_png(path: &Path, run: &MappingRun, title: &str) -> Result<()> {
    let bins = run.timing_bins();
    let series = Stage::ALL
        .iter()
        .enumerate()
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
    let parts: Vec<String> = Stage::ALL
        .iter()
        .enumerate()
        .map(|(i, s)| format!("{} {:.3} ms", s.name(), 1e3 * totals[i] / frames))
        .collect();
    format!(
        "run: {} scans, {:.0} s simulated in {:.1} s wall; per scan: {}",
        run.frames(),
        run.time_s(),
        wall_s,
        parts.join(", ")
    )
}

fn save(path: &Path, store: &ObservationStore, bw: (f64, f64)) -> Result<()> {
    let bandwidth = Bandwidth::new(bw.0, bw.1)?;
    save_map(
        path,
        &ObjectMap::new(store.clone(), BandwidthChoice::Fixed(bandwidth)),
    )?;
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
    let options = PlotOptions {
        title,
        vmax: display_top(grid),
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
        contours: Some(ContourLevels::FractionsOfMax(vec![0.2, 0.4, 0.6, 0.8])),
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
    let config = MappingConfig {
        quota: a.quota.unwrap_or(1000),
        ..MappingConfig::weeds()
    };
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let mut run = new_run(&scenario, &config)?;
    let wall_s = drive(&mut run, &scenario)?;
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
    let offered = unbounded.len() as u64;
    let kept_pct = 100.0 * bounded.len() as f64 / offered.max(1) as f64;
    let (slam_rms, odom_rms) = run.trajectory_rms_m();

    println!(
        "observations: {offered} offered, {} kept ({kept_pct:.2} %); paper: 20,129 and 1000 (4.96 %)",
        bounded.len()
    );
    println!(
        "bounded vs unbounded map: Hellinger {:.3}, correlation {:.3}",
        b_vs_u.hellinger, b_vs_u.correlation
    );
    for (name, c) in [
        ("unbounded KDE", &u_vs_t),
        ("bounded KDE (C)", &b_vs_t),
        ("histogram (C cells)", &h_vs_t),
    ] {
        println!(
            "vs true weed density: {name:<20} ISE {:.4}, Hellinger {:.3}, correlation {:.3}",
            c.ise, c.hellinger, c.correlation
        );
    }
    println!(
        "histogram: {hist_cells} cells of {:.2} m^2 over {:.0} m^2; bandwidths: unbounded {:.3} x {:.3} m, bounded {:.3} x {:.3} m",
        hist_side * hist_side,
        area.width() * area.height(),
        bw_u.0,
        bw_u.1,
        bw_b.0,
        bw_b.1
    );
    println!("trajectory RMS error: SLAM {slam_rms:.3} m, odometry {odom_rms:.3} m");
    println!("{}", stage_line(&run, wall_s));

    let out = &a.out;
    save(&out.join("weeds_unbounded.grovemap"), unbounded, bw_u)?;
    save(&out.join("weeds_bounded.grovemap"), bounded, bw_b)?;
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
    fig(
        &out.join("fig6a_unbounded.png"),
        &fu,
        format!("(a) Weed density, unbounded: {offered} observations"),
        &trees,
        &true_trees,
        paths,
        None,
    )?;
    fig(
        &out.join("fig6b_bounded.png"),
        &fb,
        format!(
            "(b) Weed density, C = {}: {kept_pct:.2} % kept",
            config.quota
        ),
        &trees,
        &true_trees,
        paths,
        None,
    )?;
    fig(
        &out.join("fig6c_unbounded_zoom.png"),
        &fu,
        "(c) Zoom of (a)".to_owned(),
        &trees,
        &true_trees,
        paths,
        zoom,
    )?;
    fig(
        &out.join("fig6d_bounded_zoom.png"),
        &fb,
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
            ]),
        ),
        ("bounded_vs_unbounded", comparison_json(&b_vs_u)),
        (
            "vs_truth",
            J::O(vec![
                ("unbounded_kde", comparison_json(&u_vs_t)),
                ("bounded_kde", comparison_json(&b_vs_t)),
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
        ("timing", timing_json(&run, wall_s)),
    ]);
    write_json(&out.join("report.json"), &report)?;
    println!(
        "wrote report.json, weeds_{{unbounded,bounded}}.grovemap, observations.npy, truth.npy, fig6{{a,b,c,d}}_*.png, truth.png, histogram.png and fig12_timing.png to {}",
        out.display()
    );
    Ok(())
}

fn workers(a: &SimulateRunArgs) -> Result<()> {
    let (scenario, laps) = scenario(Scenario::paper_workers(), a, 10)?;
    let config = MappingConfig {
        quota: a.quota.unwrap_or(10_000),
        snapshot_laps: if laps > 1 { vec![1] } else { Vec::new() },
        ..MappingConfig::workers()
    };
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let mut run = new_run(&scenario, &config)?;
    let wall_s = drive(&mut run, &scenario)?;
    let sim = run.simulation();
    let spec = map_grid(sim.world().grove().area(), MARGIN_M, a.grid)?;
    let cell_a = spec.resolution_m().powi(2);
    let true_trees = sim.world().grove().trunk_positions().to_vec();
    let mut snaps_json = Vec::new();
    let mut ratios = Vec::new();
    for s in run.snapshots() {
        let (g, bw) =
            kde_map(&s.store, &spec).with_context(|| format!("the map after {} laps", s.laps))?;
        let contrast = casual_contrast(sim, &g, 0.5, 1.0)?;
        let truth = presence_truth(&s.presence, 0.3, &spec)?;
        let vs_truth = compare_grids(g.values(), truth.values(), cell_a)?;
        println!(
            "after {} lap(s) ({:.0} s): {} of {} observations kept; casual path density / regular paths = {:.3}; vs true presence: Hellinger {:.3}, correlation {:.3}",
            s.laps,
            s.t_s,
            s.store.len(),
            s.store.offered(),
            contrast.ratio,
            vs_truth.hellinger,
            vs_truth.correlation
        );
        ratios.push((s.laps, contrast.ratio));
        let tag = format!("lap{}", s.laps);
        save(&a.out.join(format!("workers_{tag}.grovemap")), &s.store, bw)?;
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
    println!("trajectory RMS error: SLAM {slam_rms:.3} m, odometry {odom_rms:.3} m");
    println!("{}", stage_line(&run, wall_s));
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
        ("timing", timing_json(&run, wall_s)),
    ]);
    write_json(&a.out.join("report.json"), &report)?;
    if let (Some(first), Some(last)) = (ratios.first(), ratios.last()) {
        println!(
            "casual path relative density: {:.3} after {} lap(s), {:.3} after {} laps",
            first.1, first.0, last.1, last.0
        );
    }
    println!(
        "wrote report.json, workers_lap*.grovemap, fig8_lap*.png, truth_lap*.png and fig12_timing.png to {}",
        a.out.display()
    );
    Ok(())
}
