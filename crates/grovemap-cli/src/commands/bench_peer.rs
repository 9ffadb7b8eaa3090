//! `grovemap bench-peer` (hidden): grovemap's side of the side-by-side benchmarks against
//! peer libraries (`tools/bench/run.py`). It reads the harness's `.npy` files, times itself
//! over several runs with a monotonic clock, writes what it computed (densities, grids) as
//! `.npy` for the harness's accuracy check, and prints one JSON object on stdout.
//!
//! Each timed run reports wall-clock and CPU time (every thread of the process); runs shorter
//! than a quarter of a second are repeated and averaged. Memory is reported two ways: the store's own heap bytes
//! ([`grovemap::ObservationStore::memory_bytes`]) and the process's peak resident set
//! (`VmHWM`) above its resident set after the inputs were read.

use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

use anyhow::{Context as _, Result, bail};
use grovemap::kde::{
    GridKde, GridSpec, KdeSnapshot, SNAPSHOT_MIN_QUERIES, botev_limits, kde2d, kde2d_cell_means,
};
use grovemap::{Accuracy, Bandwidth, Kde, Observation, ObservationStore, Point2, Quota, Rect};
use grovemap_io::{read_npy_f64, write_npy_f64};

use crate::cli::{BenchGridArgs, BenchKde2dArgs, BenchPeerArgs, BenchPointsArgs, BenchStoreArgs};
use crate::console::outln;
use crate::parse;

pub fn run(a: &BenchPeerArgs) -> Result<()> {
    let json = match a {
        BenchPeerArgs::Points(a) => points(a)?,
        BenchPeerArgs::Kde2d(a) => kde2d_mode(a)?,
        BenchPeerArgs::Grid(a) => grid(a)?,
        BenchPeerArgs::Store(a) => store(a)?,
    };
    outln!("{json}");
    Ok(())
}

/// A flat JSON object, written by hand (numbers, strings and arrays of numbers).
struct JsonObject(String);

impl JsonObject {
    fn new(mode: &str) -> Self {
        let mut o = Self(String::from("{"));
        o.str("mode", mode);
        o
    }
    fn key(&mut self, k: &str) {
        if self.0.len() > 1 {
            self.0.push_str(", ");
        }
        let _ = write!(self.0, "\"{k}\": ");
    }
    fn num(&mut self, k: &str, v: f64) {
        self.key(k);
        if v.is_finite() {
            let _ = write!(self.0, "{v}");
        } else {
            self.0.push_str("null");
        }
    }
    fn int(&mut self, k: &str, v: u64) {
        self.key(k);
        let _ = write!(self.0, "{v}");
    }
    fn str(&mut self, k: &str, v: &str) {
        self.key(k);
        self.0.push('"');
        for c in v.chars() {
            match c {
                '"' => self.0.push_str("\\\""),
                '\\' => self.0.push_str("\\\\"),
                c if (c as u32) < 0x20 => {
                    let _ = write!(self.0, "\\u{:04x}", c as u32);
                }
                c => self.0.push(c),
            }
        }
        self.0.push('"');
    }
    fn nums(&mut self, k: &str, v: &[f64]) {
        self.key(k);
        self.0.push('[');
        for (i, x) in v.iter().enumerate() {
            if i > 0 {
                self.0.push_str(", ");
            }
            if x.is_finite() {
                let _ = write!(self.0, "{x}");
            } else {
                self.0.push_str("null");
            }
        }
        self.0.push(']');
    }
    /// The runs' wall-clock and CPU times and their medians.
    fn times(&mut self, k: &str, v: &[Timing]) {
        let wall: Vec<f64> = v.iter().map(|t| t.wall_s).collect();
        let cpu: Vec<f64> = v.iter().map(|t| t.cpu_s).collect();
        self.nums(&format!("{k}_s"), &wall);
        self.num(&format!("{k}_median_s"), median(&wall));
        self.nums(&format!("{k}_cpu_s"), &cpu);
        self.num(&format!("{k}_cpu_median_s"), median(&cpu));
    }
    fn finish(mut self) -> String {
        self.0.push('}');
        self.0
    }
}

/// Wall-clock and CPU time of one timed run, seconds.
#[derive(Debug, Clone, Copy)]
struct Timing {
    wall_s: f64,
    cpu_s: f64,
}

/// Runs `f` and returns its result with its wall-clock time and the CPU time of every thread
/// of the process meanwhile (on a shared machine the CPU time is the steadier figure).
fn timed<T>(f: impl FnOnce() -> T) -> (T, Timing) {
    let c0 = cpu_time_s();
    let t0 = Instant::now();
    let v = f();
    let wall_s = t0.elapsed().as_secs_f64();
    let cpu_s = cpu_time_s() - c0;
    (v, Timing { wall_s, cpu_s })
}

/// Shortest timed stretch of [`timed_min`]: the kernel updates the per-thread CPU time read
/// by [`cpu_time_s`] at scheduler ticks (a few milliseconds), so shorter runs are repeated.
const MIN_TIMED_S: f64 = 0.25;

/// [`timed`] over as many repetitions of `f` as fill [`MIN_TIMED_S`] of wall-clock time;
/// returns the last result and the time per repetition.
fn timed_min<T: Send>(f: impl FnMut() -> T + Send) -> (T, Timing) {
    // On one core, as the peers (whose BLAS the harness pins to one thread): a one-thread pool
    // for whatever rayon would split, so the CPU time holds no idle workers' spinning. One pool
    // for the whole process: a pool's thread that ended between two readings would take its
    // CPU time out of the sum over live threads.
    static ONE_CORE: std::sync::OnceLock<Option<rayon::ThreadPool>> = std::sync::OnceLock::new();
    let pool = ONE_CORE.get_or_init(|| rayon::ThreadPoolBuilder::new().num_threads(1).build().ok());
    match pool {
        Some(pool) => pool.install(|| timed_min_here(f)),
        None => timed_min_here(f),
    }
}

/// [`timed_min`] on the calling thread's current pool.
fn timed_min_here<T>(mut f: impl FnMut() -> T) -> (T, Timing) {
    let c0 = cpu_time_s();
    let t0 = Instant::now();
    let mut reps = 1u32;
    let mut v = f();
    while t0.elapsed().as_secs_f64() < MIN_TIMED_S {
        v = f();
        reps += 1;
    }
    let wall_s = t0.elapsed().as_secs_f64() / f64::from(reps);
    let cpu_s = (cpu_time_s() - c0) / f64::from(reps);
    (v, Timing { wall_s, cpu_s })
}

/// CPU time of all the process's live threads, seconds: the sum of the first field (time on a
/// CPU, nanoseconds) of `/proc/self/task/*/schedstat` (Linux); NaN where it cannot be read.
/// The thread pool's threads live as long as the process, so differences are complete.
fn cpu_time_s() -> f64 {
    let Ok(dir) = std::fs::read_dir("/proc/self/task") else {
        return f64::NAN;
    };
    let mut ns = 0u64;
    for e in dir.flatten() {
        let Ok(s) = std::fs::read_to_string(e.path().join("schedstat")) else {
            return f64::NAN;
        };
        match s
            .split_whitespace()
            .next()
            .and_then(|f| f.parse::<u64>().ok())
        {
            Some(v) => ns += v,
            None => return f64::NAN,
        }
    }
    ns as f64 * 1e-9
}

/// The median (mean of the middle two for an even count); NaN for none.
fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    match s.len() {
        0 => f64::NAN,
        n if !n.is_multiple_of(2) => s[n / 2],
        n => 0.5 * (s[n / 2 - 1] + s[n / 2]),
    }
}

/// `VmRSS` and `VmHWM` (peak) of this process, bytes (Linux `/proc/self/status`); zeros
/// elsewhere.
fn rss() -> (u64, u64) {
    let Ok(s) = std::fs::read_to_string("/proc/self/status") else {
        return (0, 0);
    };
    let field = |name: &str| {
        s.lines()
            .find_map(|l| l.strip_prefix(name))
            .and_then(|r| r.split_whitespace().next()?.parse::<u64>().ok())
            .map_or(0, |kib| kib * 1024)
    };
    (field("VmRSS:"), field("VmHWM:"))
}

/// Resident memory figures: the baseline after reading inputs and the peak since.
fn memory_json(o: &mut JsonObject, baseline: u64) {
    let (now, peak) = rss();
    o.int("rss_baseline_bytes", baseline);
    o.int("rss_end_bytes", now);
    o.int("rss_peak_bytes", peak);
    o.int(
        "rss_peak_above_baseline_bytes",
        peak.saturating_sub(baseline),
    );
}

/// Reads an `(n, k)` array with `k >= 2` columns (x, y[, t]) and returns its rows.
fn read_rows(path: &Path, min_cols: usize) -> Result<Vec<Vec<f64>>> {
    let a = read_npy_f64(path)?;
    let cols = match a.shape.as_slice() {
        [_, k] if *k >= min_cols => *k,
        s => bail!(
            "{}: expected an array of shape (n, {min_cols}+), found {s:?}",
            path.display()
        ),
    };
    Ok(a.data.chunks_exact(cols).map(<[f64]>::to_vec).collect())
}

fn read_points(path: &Path) -> Result<Vec<Point2>> {
    Ok(read_rows(path, 2)?
        .into_iter()
        .map(|r| Point2::new(r[0], r[1]))
        .collect())
}

fn check_runs(runs: usize) -> Result<()> {
    anyhow::ensure!(runs >= 1, "--runs must be at least 1");
    Ok(())
}

fn fixed_bandwidth(s: &str) -> Result<Bandwidth> {
    let v = parse::numbers(s, 2, "--bandwidth")?;
    Bandwidth::new(v[0], v[1]).with_context(|| format!("--bandwidth {s:?}"))
}

/// Point densities: an unbounded store of every point of `--stored`, then the density at every
/// point of `--queries`, on one core (a `KdeSnapshot` built for the batch, its build timed,
/// answering on this thread) and on all cores (`Kde::density_many`, which builds the same
/// snapshot and splits the queries over threads; checked equal bit for bit).
fn points(a: &BenchPointsArgs) -> Result<String> {
    check_runs(a.runs)?;
    let stored: Vec<Observation> = read_points(&a.stored)?
        .into_iter()
        .map(|p| Observation::new(p.x, p.y, 0.0))
        .collect();
    let queries = read_points(&a.queries)?;
    anyhow::ensure!(!stored.is_empty(), "{}: no points", a.stored.display());
    let bw = fixed_bandwidth(&a.bandwidth)?;
    let accuracy = Accuracy::relative_to_peak(a.accuracy).context("--accuracy")?;
    let (baseline, _) = rss();
    // The cell size `grovemap query --points` picks for a fixed bandwidth: one window radius.
    let cell_m = accuracy.radius() * bw.hx().max(bw.hy());
    let mut build = Vec::new();
    let mut one = Vec::new();
    let mut all = Vec::new();
    let mut densities: Vec<f64> = Vec::new();
    let mut memory = 0;
    for _ in 0..a.runs {
        let mut store = ObservationStore::builder()
            .with_quota(Quota::Unbounded)
            .cell_size(cell_m)
            .seed(1)
            .build()?;
        let (report, t) = timed(|| store.insert_batch(&stored));
        build.push(t);
        anyhow::ensure!(
            report.stored == stored.len(),
            "{}: {} of {} points were invalid",
            a.stored.display(),
            stored.len() - report.stored,
            stored.len()
        );
        memory = store.memory_bytes();
        let kde = Kde::with_accuracy(&store, bw, accuracy);
        // One core: the snapshot `Kde::density_many` builds, its build included, answering
        // every query on this thread.
        let (v, t) = timed(|| KdeSnapshot::new(kde).density_many(&queries));
        densities = v?;
        one.push(t);
        if !a.one_core_only {
            let (v, t) = timed(|| kde.density_many(&queries));
            all.push(t);
            // Long batches go through the same snapshot (bit for bit); shorter ones are a
            // loop of `Kde::density`, which sums the same records in another order: to
            // rounding, or one record at the window's edge (at most eps phi_H(0) / N).
            let edge = 2.0 * accuracy.eps() * bw.peak_density() / stored.len() as f64;
            let v = v?;
            anyhow::ensure!(
                if queries.len() >= SNAPSHOT_MIN_QUERIES {
                    v == densities
                } else {
                    v.iter()
                        .zip(&densities)
                        .all(|(a, b)| (a - b).abs() <= 1e-12 * b.abs() + edge)
                },
                "density_many on all cores differs from one core"
            );
        }
    }
    if let Some(out) = &a.out {
        write_npy_f64(out, &[densities.len()], &densities)?;
    }
    let mut o = JsonObject::new("points");
    o.int("stored", stored.len() as u64);
    o.int("queries", queries.len() as u64);
    o.nums("bandwidth_m", &[bw.hx(), bw.hy()]);
    o.num("accuracy", accuracy.eps());
    o.num("window_radius_bandwidths", accuracy.radius());
    o.num("cell_m", cell_m);
    o.times("build", &build);
    o.times("query_one_core", &one);
    o.times("query_all_cores", &all);
    o.int(
        "threads",
        std::thread::available_parallelism().map_or(1, |n| n.get() as u64),
    );
    o.int("store_memory_bytes", memory as u64);
    o.num("density_sum", densities.iter().sum());
    memory_json(&mut o, baseline);
    Ok(o.finish())
}

/// Botev's kde2d with bandwidth selection on `--n`^2 cells over Botev's default limits.
fn kde2d_mode(a: &BenchKde2dArgs) -> Result<String> {
    check_runs(a.runs)?;
    let pts = read_points(&a.points)?;
    let (baseline, _) = rss();
    let mut times = Vec::new();
    let mut last = None;
    for _ in 0..a.runs {
        let (r, t) = timed_min(|| botev_limits(&pts).and_then(|l| kde2d(&pts, a.n, l)));
        times.push(t);
        last = Some(r?);
    }
    let r = last.context("no run")?;
    if let Some(out) = &a.out {
        write_npy_f64(out, &[a.n, a.n], r.density())?;
    }
    let l = r.limits();
    let mut o = JsonObject::new("kde2d");
    o.int("points", pts.len() as u64);
    o.int("n", a.n as u64);
    o.times("kde2d", &times);
    o.nums("bandwidth_m", &[r.bandwidth().hx(), r.bandwidth().hy()]);
    o.nums("limits", &[l.min().x, l.max().x, l.min().y, l.max().y]);
    o.num("t_star", r.t_star());
    o.str("layout", "density[iy, ix] at cell centres, row 0 at y_min");
    memory_json(&mut o, baseline);
    Ok(o.finish())
}

/// The fixed-bandwidth grid estimate ([`GridKde`]) on a `--cells`^2 grid.
fn grid(a: &BenchGridArgs) -> Result<String> {
    check_runs(a.runs)?;
    let pts = read_points(&a.points)?;
    let bw = fixed_bandwidth(&a.bandwidth)?;
    let origin = parse::numbers(&a.origin, 2, "--origin")?;
    let spec = GridSpec::new(
        Point2::new(origin[0], origin[1]),
        a.resolution,
        a.cells,
        a.cells,
    )?;
    let est = GridKde::new(bw).oversample(a.oversample)?;
    let (baseline, _) = rss();
    let mut times = Vec::new();
    let mut last = None;
    for _ in 0..a.runs {
        let (g, t) = timed_min(|| est.evaluate(&pts, &spec));
        times.push(t);
        last = Some(g?);
    }
    let g = last.context("no run")?;
    if let Some(out) = &a.out {
        write_npy_f64(out, &[a.cells, a.cells], g.values())?;
    }
    let mut o = JsonObject::new("grid");
    o.int("points", pts.len() as u64);
    o.int("cells", a.cells as u64);
    o.num("resolution_m", a.resolution);
    o.nums("origin", &[origin[0], origin[1]]);
    o.nums("bandwidth_m", &[bw.hx(), bw.hy()]);
    o.int("oversample", a.oversample as u64);
    o.num("error_bound", est.error_bound(&spec));
    o.times("grid", &times);
    o.str("layout", "density[j, i] at cell centres, row 0 at y_min");
    memory_json(&mut o, baseline);
    Ok(o.finish())
}

/// A bounded store fed the rows of `--points` (x, y, t), one sampling period per run of equal
/// time stamps (a laser scan's hits); its memory, the insertion time, point queries at
/// `--queries` with Botev's selected bandwidth, and its kde2d map on the given square grid.
fn store(a: &BenchStoreArgs) -> Result<String> {
    check_runs(a.runs)?;
    let rows = read_rows(&a.points, 3)?;
    let obs: Vec<Observation> = rows
        .iter()
        .map(|r| Observation::new(r[0], r[1], r[2]))
        .collect();
    let mut periods: Vec<&[Observation]> = Vec::new();
    let mut start = 0;
    for k in 1..=obs.len() {
        if k == obs.len() || obs[k].time_s != obs[start].time_s {
            periods.push(&obs[start..k]);
            start = k;
        }
    }
    let queries = match &a.queries {
        Some(q) => read_points(q)?,
        None => Vec::new(),
    };
    let origin = parse::numbers(&a.grid_origin, 2, "--grid-origin")?;
    let side = a.grid_resolution * a.grid_cells as f64;
    let extent = Rect::new(
        Point2::new(origin[0], origin[1]),
        Point2::new(origin[0] + side, origin[1] + side),
    )
    .context("--grid-origin, --grid-resolution, --grid-cells")?;
    let quota = parse::quota("--quota", &a.quota)?;
    let (baseline, _) = rss();
    let mut insert = Vec::new();
    let mut query = Vec::new();
    let mut map = Vec::new();
    let mut last = None;
    for _ in 0..a.runs {
        let builder = ObservationStore::builder().with_quota(quota).seed(a.seed);
        let (store, t) = timed_min(|| -> Result<ObservationStore> {
            let mut store = builder.clone().build()?;
            for p in &periods {
                store.insert_batch(p);
            }
            Ok(store)
        });
        insert.push(t);
        let store = store?;
        let pts: Vec<Point2> = store.iter().map(|o| o.position).collect();
        let max_n = a.max_n.unwrap_or(a.grid_cells).max(a.grid_cells);
        let (r, t) = timed_min(|| kde2d_cell_means(&pts, a.grid_cells, extent, max_n));
        map.push(t);
        let r = r?;
        let kde = Kde::new(&store, r.bandwidth());
        let (sum, t) = timed_min(|| -> Result<f64> {
            let mut sum = 0.0;
            for &q in &queries {
                sum += kde.density(q)?;
            }
            Ok(sum)
        });
        query.push(t);
        let sum = sum?;
        last = Some((store, r, sum));
    }
    let (store, r, sum) = last.context("no run")?;
    if let Some(out) = &a.out {
        write_npy_f64(out, &[a.grid_cells, a.grid_cells], r.density())?;
    }
    let mut o = JsonObject::new("store");
    o.int("offered", obs.len() as u64);
    o.int("periods", periods.len() as u64);
    o.str("quota", &a.quota);
    o.int("stored", store.len() as u64);
    o.num("p", store.p());
    o.int("store_memory_bytes", store.memory_bytes() as u64);
    o.num(
        "bytes_per_stored",
        store.memory_bytes() as f64 / store.len().max(1) as f64,
    );
    o.times("insert", &insert);
    o.times("kde2d_map", &map);
    o.int("queries", queries.len() as u64);
    o.times("query_one_core", &query);
    o.num("query_density_sum", sum);
    o.nums("bandwidth_m", &[r.bandwidth().hx(), r.bandwidth().hy()]);
    o.int("kde2d_computed_n", r.computed_n() as u64);
    o.str(
        "layout",
        if r.computed_n() > r.n() {
            "density[iy, ix], the mean over each cell, row 0 at y_min"
        } else {
            "density[iy, ix] at cell centres, row 0 at y_min"
        },
    );
    memory_json(&mut o, baseline);
    Ok(o.finish())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_and_json() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), 2.5);
        assert!(median(&[]).is_nan());
        let mut o = JsonObject::new("x");
        o.num("a", 1.5);
        o.num("b", f64::NAN);
        o.nums("c", &[1.0, 2.0]);
        o.str("d", "q\"");
        assert_eq!(
            o.finish(),
            r#"{"mode": "x", "a": 1.5, "b": null, "c": [1, 2], "d": "q\""}"#
        );
    }
}
