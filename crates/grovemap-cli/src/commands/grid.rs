//! The density grid shared by `render` and `export`: bandwidth choice, extent, evaluation,
//! and the other layers of a map with looks (`--layer`).

use anyhow::{Context as _, Result, bail};
use grovemap::effort::{Layer, PresenceMap};
use grovemap::kde::{
    CELL_PER_BANDWIDTH, DensityGrid, GridSpec, botev_limits, bounding_box, kde2d_cell_means,
};
use grovemap::{Bandwidth, BandwidthChoice, Kde, ObjectMap, Point2};

use crate::cli::GridArgs;
use crate::parse;

/// The grid `--bandwidth botev` starts kde2d on.
const BOTEV_START_N: usize = 256;
/// The finest grid `--bandwidth botev` refines to (32 MiB of `f64`).
const BOTEV_MAX_N: usize = 2048;

/// The bandwidth `--bandwidth` asks for, and a line saying where it came from.
pub fn bandwidth(map: &ObjectMap, choice: &str) -> Result<(Bandwidth, String)> {
    match choice.to_ascii_lowercase().as_str() {
        "map" => {
            let b = map.bandwidth().context("the map's bandwidth")?;
            Ok((b, "the map file's".to_owned()))
        }
        "botev" => botev(map.store()),
        other => match parse::bandwidth(other)? {
            BandwidthChoice::Fixed(b) => Ok((b, "given".to_owned())),
            BandwidthChoice::Rule(rule) => Ok((
                rule.select(map.store())
                    .with_context(|| format!("the {rule:?} rule"))?,
                format!("{rule:?}'s rule"),
            )),
        },
    }
}

/// Botev's diffusion bandwidth of `store`'s points, selected by kde2d on a grid whose cells
/// are at most half the bandwidth ([`kde2d_cell_means`]: on a coarser grid the binning
/// inflates it), and where it came from (for the reports).
///
/// Errors: too few points or no spread (kde2d's).
pub fn botev(store: &grovemap::ObservationStore) -> Result<(Bandwidth, String)> {
    let pts: Vec<Point2> = store.iter().map(|o| o.position).collect();
    let r = botev_limits(&pts)
        .and_then(|l| kde2d_cell_means(&pts, BOTEV_START_N, l, BOTEV_MAX_N))
        .context("Botev's diffusion bandwidth selector (kde2d)")?;
    let (dx, dy) = r.cell_size();
    let cell = dx.max(dy) * r.n() as f64 / r.computed_n() as f64;
    let fine = cell <= CELL_PER_BANDWIDTH * r.bandwidth().hx().min(r.bandwidth().hy());
    Ok((
        r.bandwidth(),
        format!(
            "Botev's diffusion selector (kde2d at {n}^2, cells of {cell:.3} m{})",
            if fine {
                ""
            } else {
                ", coarser than half the bandwidth: the largest grid allowed"
            },
            n = r.computed_n()
        ),
    ))
}

/// Cell size when neither the arguments nor the map give one, metres, for bandwidths up to
/// four times it; above, a quarter of the smaller bandwidth (finer cells only repeat the
/// kernel's shape, at the cost of their square).
pub const DEFAULT_RESOLUTION_M: f64 = 0.1;

/// The default cell size for bandwidth `bw` (see [`DEFAULT_RESOLUTION_M`]).
fn default_resolution(bw: Bandwidth) -> f64 {
    DEFAULT_RESOLUTION_M.max(bw.hx().min(bw.hy()) / 4.0)
}

/// The most kernel evaluations a grid may take (about a minute on one core of these
/// machines): beyond, the request is refused with the cost and what to change.
const MAX_GRID_WORK: f64 = 2e10;

/// Refuses a grid whose exact windowed KDE would take more than [`MAX_GRID_WORK`] kernel
/// evaluations: each cell sums the stored points within its window, about `N` times the
/// window's share of the points' extent (all of them when the window covers it).
fn check_work(spec: &GridSpec, store: &grovemap::ObservationStore, kde: &Kde<'_>) -> Result<()> {
    let (rx, ry) = kde.window_half_widths();
    let n = store.len() as f64;
    let pts: Vec<Point2> = store.iter().map(|o| o.position).collect();
    // A window of 2r over points spread over w: about (2r) / (w + 2r) of them, at most all.
    let part = |r: f64, w: f64| {
        if w > 0.0 {
            (2.0 * r / (w + 2.0 * r)).min(1.0)
        } else {
            1.0
        }
    };
    let share = bounding_box(&pts).map_or(1.0, |b| part(rx, b.width()) * part(ry, b.height()));
    let cells = spec.width() as f64 * spec.height() as f64;
    let work = cells * n * share;
    if work > MAX_GRID_WORK {
        bail!(
            "the grid of {} x {} cells of {} m would take about {work:.1e} kernel evaluations ({} stored points, windows of {:.1} m x {:.1} m): give a coarser --resolution or a smaller --extent",
            spec.width(),
            spec.height(),
            spec.resolution_m(),
            store.len(),
            2.0 * rx,
            2.0 * ry
        );
    }
    Ok(())
}

/// Peak memory of evaluating a grid and writing it, bytes per cell, rounded up from the most
/// measured (maximum RSS of the process over the grid's cells, the Freiburg campus map):
/// 33 for the hits layer's Nav2 mask with `--csv` and `--npy` (2779 x 2725 cells: the values,
/// the padded density and its probabilities), 20 for the presence layer's mask (3504 x 3391),
/// 11 for `render` and `export --npy` alone. The density is evaluated a block of rows at a
/// time; before that the hits layer took 56 bytes a cell.
const PEAK_BYTES_PER_CELL: f64 = 40.0;

/// Refuses a grid that would need more memory than the machine has available now
/// (`MemAvailable` of `/proc/meminfo`; no check where it cannot be read): a clear error
/// before the work instead of an abort in the middle of it.
fn check_memory(spec: &GridSpec) -> Result<()> {
    let available = std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|m| mem_available_bytes(&m));
    check_memory_against(spec, available)
}

/// `MemAvailable` of a `/proc/meminfo` text, bytes.
fn mem_available_bytes(meminfo: &str) -> Option<f64> {
    let line = meminfo.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024.0)
}

fn check_memory_against(spec: &GridSpec, available_bytes: Option<f64>) -> Result<()> {
    let Some(available) = available_bytes else {
        return Ok(());
    };
    let need = spec.width() as f64 * spec.height() as f64 * PEAK_BYTES_PER_CELL;
    if need > available {
        let gib = |b: f64| b / f64::from(1u32 << 30);
        bail!(
            "the grid of {} x {} cells of {} m would need about {:.1} GiB of memory, more than the {:.1} GiB available: give a coarser --resolution or a smaller --extent",
            spec.width(),
            spec.height(),
            spec.resolution_m(),
            gib(need),
            gib(available)
        );
    }
    Ok(())
}

/// The cells `args` ask for over `map`: an explicit `--extent` first, then the map's own grid
/// (at `--resolution` if given), then the points of `fit` with a margin of five bandwidths.
fn grid_spec(
    map: &ObjectMap,
    fit: &grovemap::ObservationStore,
    args: &GridArgs,
    bw: Bandwidth,
) -> Result<GridSpec> {
    let resolution = args.resolution.unwrap_or_else(|| default_resolution(bw));
    match (&args.extent, map.grid(), args.resolution) {
        (Some(e), _, _) => GridSpec::covering(&parse::rect(e)?, resolution, 0.0),
        (None, Some(own), None) => Ok(*own),
        (None, Some(own), Some(_)) => GridSpec::covering(&own.extent(), resolution, 0.0),
        (None, None, _) => GridSpec::fit_store(fit, resolution, 5.0 * bw.hx().max(bw.hy())),
    }
    .with_context(|| format!("a grid of {resolution} m cells"))
}

/// The grid `args` describe over `map` (an explicit `--extent` first, then the map's own grid,
/// then the stored points with a margin), filled with the exact windowed KDE.
pub fn density(map: &ObjectMap, args: &GridArgs) -> Result<(DensityGrid, Bandwidth, String)> {
    let (spec, bw, source) = hits_grid(map, args)?;
    let grid = density_on(map, bw, &spec)?;
    Ok((grid, bw, source))
}

/// The cells, bandwidth and its source that [`density`] evaluates, without evaluating them.
pub fn hits_grid(map: &ObjectMap, args: &GridArgs) -> Result<(GridSpec, Bandwidth, String)> {
    if map.store().is_empty() {
        bail!("the map holds no observations: nothing to draw");
    }
    let (bw, source) = bandwidth(map, &args.bandwidth)?;
    let spec = grid_spec(map, map.store(), args, bw)?;
    Ok((spec, bw, source))
}

/// The paper's density of `map`'s stored points at bandwidth `bw` over the cells of `spec`
/// (the exact windowed KDE), once its memory and work are checked.
pub fn density_on(map: &ObjectMap, bw: Bandwidth, spec: &GridSpec) -> Result<DensityGrid> {
    check_memory(spec)?;
    let kde = Kde::with_accuracy(map.store(), bw, map.accuracy());
    check_work(spec, map.store(), &kde)?;
    Ok(kde.density_grid(spec)?)
}

/// The grid `args` describe over `map`, filled with the layer of `args.layer`: the paper's
/// density for `hits` (as [`density`]), else the presence map's layer with NaN where it is
/// unknown. Also returns how many cells are unknown and the layer.
pub fn layer(
    map: &ObjectMap,
    args: &GridArgs,
) -> Result<(DensityGrid, Bandwidth, String, usize, Layer)> {
    let (layer, params) = parse::layer(&args.layer)?;
    if layer == Layer::Hits {
        let (g, bw, source) = density(map, args)?;
        return Ok((g, bw, source, 0, layer));
    }
    let looks = map.looks().with_context(|| {
        format!(
            "--layer {}: the map records no looks (made with --no-looks, or before looks existed); only --layer hits is available",
            layer.name()
        )
    })?;
    if looks.store().is_empty() {
        bail!("the map's store of looks is empty: nothing to draw");
    }
    let (bw, source) = bandwidth(map, &args.bandwidth)?;
    let spec = grid_spec(map, looks.store(), args, bw)?;
    check_memory(&spec)?;
    let pm = PresenceMap::new(map.store(), looks, bw, map.accuracy(), params);
    let g = pm.grid(layer, &spec)?;
    let unknown = g.unknown_cells();
    // NaN where unknown, in place (a second full-size copy costs 8 bytes a cell).
    let mut values = g.values.into_values();
    for (v, &k) in values.iter_mut().zip(&g.known) {
        if !k {
            *v = f64::NAN;
        }
    }
    Ok((
        DensityGrid::from_values(spec, values)?,
        bw,
        source,
        unknown,
        layer,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_grid_beyond_the_available_memory_is_refused_with_its_size() {
        let meminfo = "MemTotal:       24000000 kB\nMemFree:  100 kB\nMemAvailable:    655360 kB\n";
        let available = mem_available_bytes(meminfo);
        assert_eq!(available, Some(640.0 * 1024.0 * 1024.0));
        // 4096^2 cells at 40 bytes: 640 MiB, just at the 640 MiB available; one more row is
        // over.
        let spec = |h| GridSpec::new(Point2::new(0.0, 0.0), 0.1, 4096, h).unwrap();
        assert!(check_memory_against(&spec(4096), available).is_ok());
        let e = check_memory_against(&spec(4097), available)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("4096 x 4097 cells") && e.contains("0.6 GiB available"),
            "{e}"
        );
        // Where the figure cannot be read, no check.
        assert!(check_memory_against(&spec(4097), None).is_ok());
        assert_eq!(mem_available_bytes("MemTotal: 1 kB\n"), None);
    }
}
