//! `grovemap export`: a map file's density grid as a Nav2 mask, CSV or `.npy`, and its stored
//! points as CSV.

use std::path::{Path, PathBuf};

use anyhow::{Context as _, Result, bail};
use grovemap::kde::{DensityGrid, GridSpec};
use grovemap::{Bandwidth, ObjectMap, Point2};
use grovemap_io::{
    SpeedMaskParams, check_speed_mask_settings, collision_probability_grid, ensure_not_an_input,
    speed_limit_percent, write_grid_csv_column, write_grid_npy, write_nav2_speed_mask,
    write_observations_csv,
};

use grovemap::effort::Layer;

use super::{grid, show};
use crate::cli::ExportArgs;
use crate::console::outln;

/// The CSV column of a layer: its name with its unit.
fn csv_column(layer: Layer) -> &'static str {
    match layer {
        Layer::Hits => "density_per_m2",
        Layer::Effort => "effort_m_s_per_m2",
        Layer::Presence => "presence",
        Layer::Confidence => "confidence",
    }
}

/// Every file `a` asks to write.
fn outputs(a: &ExportArgs) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = a
        .csv
        .iter()
        .chain(&a.npy)
        .chain(&a.points)
        .cloned()
        .collect();
    if let Some(dir) = &a.nav2_mask {
        out.push(dir.join(format!("{}.pgm", a.mask_name)));
        out.push(dir.join(format!("{}.yaml", a.mask_name)));
    }
    out
}

pub fn run(a: &ExportArgs) -> Result<()> {
    // Whether a density grid is asked for (--points alone needs none).
    let wants_grid = a.nav2_mask.is_some() || a.csv.is_some() || a.npy.is_some();
    if !wants_grid && a.points.is_none() {
        bail!(
            "nothing to export: give --nav2-mask DIR, --csv FILE, --npy FILE and/or --points FILE"
        );
    }
    let outs = outputs(a);
    for out in &outs {
        ensure_not_an_input(out, &[&a.map])?;
    }
    // No two outputs one file (the later would overwrite the earlier).
    for (i, x) in outs.iter().enumerate() {
        for y in &outs[i + 1..] {
            let same = std::path::absolute(x).ok() == std::path::absolute(y).ok()
                || ensure_not_an_input(x, &[y]).is_err();
            if same {
                bail!(
                    "two outputs are the same file {} (--csv, --npy, --points and the --nav2-mask files must differ)",
                    x.display()
                );
            }
        }
    }
    // A file in the --nav2-mask directory is fine: that directory is made.
    for (flag, path) in [
        ("--csv", &a.csv),
        ("--npy", &a.npy),
        ("--points", &a.points),
    ] {
        if let Some(path) = path
            && path.parent() != a.nav2_mask.as_deref()
        {
            super::check_output_file(flag, path)?;
        }
    }
    // Every setting checked before any work or any file.
    if let Some(dir) = &a.nav2_mask
        && dir.exists()
        && !dir.is_dir()
    {
        bail!(
            "--nav2-mask {}: is a file, not a directory (the mask's PGM and YAML files go into a directory)",
            dir.display()
        );
    }
    if a.nav2_mask.is_some() {
        let (layer, _) = crate::parse::layer(&a.grid.layer)?;
        if !matches!(layer, Layer::Hits | Layer::Presence) {
            bail!(
                "--nav2-mask takes --layer hits or presence, not {} (export it with --csv or --npy)",
                layer.name()
            );
        }
        let params = SpeedMaskParams {
            k: a.k,
            p_min: a.p_min,
            unknown_percent: a.unknown_percent,
        };
        check_speed_mask_settings(&a.mask_name, params)
            .map_err(|e| anyhow::anyhow!("{e} (--mask-name, --k, --p-min)"))?;
    }
    let map = super::load_map(&a.map)?;
    if let Some(path) = &a.points {
        let store = map.store();
        write_observations_csv(path, store.iter())?;
        outln!(
            "wrote {}: {} stored observations (x,y,t,tag)",
            path.display(),
            store.len()
        );
        if !wants_grid {
            return Ok(());
        }
    }
    let (layer, _) = crate::parse::layer(&a.grid.layer)?;
    // A hits-layer mask alone needs only its own, padded, density (see
    // `collision_probability`): the grid's is evaluated for the grid files.
    let (density, spec, bw, source, unknown) =
        if layer == Layer::Hits && a.csv.is_none() && a.npy.is_none() {
            let (spec, bw, source) =
                grid::hits_grid(&map, &a.grid).with_context(|| a.map.display().to_string())?;
            (None, spec, bw, source, 0)
        } else {
            let (d, bw, source, unknown, _) =
                grid::layer(&map, &a.grid).with_context(|| a.map.display().to_string())?;
            let spec = *d.spec();
            (Some(d), spec, bw, source, unknown)
        };
    outln!(
        "grid ({} layer, {unknown} cells unknown): {} x {} cells of {} m from ({:.3}, {:.3}); bandwidth hx = {:.3} m, hy = {:.3} m ({source})",
        layer.name(),
        spec.width(),
        spec.height(),
        spec.resolution_m(),
        spec.origin().x,
        spec.origin().y,
        bw.hx(),
        bw.hy()
    );
    if let (Some(path), Some(density)) = (&a.csv, &density) {
        write_grid_csv_column(path, density, csv_column(layer))?;
        outln!("wrote {}{}", path.display(), unknown_note(unknown));
    }
    if let (Some(path), Some(density)) = (&a.npy, &density) {
        write_grid_npy(path, density)?;
        outln!("wrote {}{}", path.display(), unknown_note(unknown));
    }
    if let Some(dir) = &a.nav2_mask {
        nav2(a, dir, &map, &spec, density.as_ref(), bw, layer)?;
    }
    Ok(())
}

/// What the unknown cells of a grid file hold, if there are any.
fn unknown_note(unknown: usize) -> String {
    if unknown == 0 {
        String::new()
    } else {
        format!(" ({unknown} unknown cells are NaN)")
    }
}

/// Writes the Nav2 speed mask of `density` (a `layer` grid) into `dir`, and warns when the
/// mask limits no cell.
/// `spec` is the grid's cells; `density` the layer's grid over them (not needed, and `None`,
/// for the hits layer, whose mask evaluates its own padded density).
fn nav2(
    a: &ExportArgs,
    dir: &Path,
    map: &ObjectMap,
    spec: &GridSpec,
    density: Option<&DensityGrid>,
    bw: Bandwidth,
    layer: Layer,
) -> Result<()> {
    let params = SpeedMaskParams {
        k: a.k,
        p_min: a.p_min,
        unknown_percent: a.unknown_percent,
    };
    // The hits layer is a density: its collision probability is the mass in a robot-sized
    // square. The presence layer is already the probability that a look finds an object;
    // its unknown cells (NaN) get the --unknown-percent value (Nav2's Speed Filter refuses
    // unknown cells).
    let (p, what) = match layer {
        Layer::Hits => (
            collision_probability(map, spec, bw, a.robot_side)?,
            format!(
                "p = the hits' probability mass in a {} m square",
                show(a.robot_side)
            ),
        ),
        Layer::Presence => (
            density.context("the presence grid")?.clone(),
            format!(
                "p = the presence probability of each cell, unknown cells {} (--unknown-percent; --robot-side does not apply)",
                params.unknown_value()
            ),
        ),
        other => bail!(
            "--nav2-mask takes --layer hits or presence, not {} (export it with --csv or --npy)",
            other.name()
        ),
    };
    std::fs::create_dir_all(dir).map_err(|e| anyhow::anyhow!("creating {}: {e}", dir.display()))?;
    let files = write_nav2_speed_mask(dir, &a.mask_name, &p, params)?;
    outln!(
        "wrote the Nav2 speed mask {} and {} (limits 100 / (1 + {} sqrt(p)) percent, {what}; 0 = no limit below p = {})",
        files.pgm.display(),
        files.yaml.display(),
        show(a.k),
        show(a.p_min)
    );
    let unknown = p.values().iter().filter(|v| v.is_nan()).count();
    if unknown > 0 {
        outln!(
            "unknown places: {unknown} cells, mask value {} (--unknown-percent)",
            params.unknown_value()
        );
    }
    outln!(
        "Nav2: serve it with map_server (its frame is the map's: the robot poses' frame, odom for a bag) and a Costmap Filter Info Server with type: 1 (percent), base: 0.0, multiplier: 1.0; the Speed Filter keeps its previous limit outside the mask"
    );
    // Cells whose value limits the speed: 1..=99 (0 is no limit, 100 full speed).
    let (mut limited, mut max_p) = (0usize, f64::NEG_INFINITY);
    for &v in p.values().iter().filter(|v| !v.is_nan()) {
        max_p = max_p.max(v);
        if (1..=99).contains(&speed_limit_percent(v, a.k, a.p_min)) {
            limited += 1;
        }
    }
    if limited == 0 && max_p.is_finite() {
        // The gain that would bring the most likely cell to half speed: 1 + k sqrt(p) = 2.
        let k_half = if max_p > 0.0 {
            format!(", --k {:.3} slows it to 50 %", 1.0 / max_p.sqrt())
        } else {
            String::new()
        };
        eprintln!(
            "warning: the speed mask limits no cell (every known cell is \"no limit\" or 100 %): the largest p is {max_p:.3e}{}{k_half}",
            if max_p < a.p_min {
                format!(", below --p-min {}: lower --p-min below it", show(a.p_min))
            } else {
                format!(
                    ", which --k {} turns into {} %",
                    show(a.k),
                    speed_limit_percent(max_p, a.k, a.p_min)
                )
            }
        );
    }
    Ok(())
}

/// The collision probability of each cell of `spec`: the hits' probability mass in the
/// `robot_side_m` square centred on it ([`collision_probability_grid`]). The square of a cell
/// at the grid's edge reaches past the grid, so the density is evaluated on the grid padded by
/// half the side (and a cell) all round and the result cut back to `spec`: objects just outside
/// a cropped `--extent` slow the robot at its edge as they would inside it.
fn collision_probability(
    map: &ObjectMap,
    spec: &GridSpec,
    bw: Bandwidth,
    robot_side_m: f64,
) -> Result<DensityGrid> {
    if !(robot_side_m.is_finite() && robot_side_m > 0.0) {
        bail!("--robot-side {robot_side_m}: not a positive number of metres");
    }
    let res = spec.resolution_m();
    let pad = (robot_side_m / res / 2.0).ceil() as usize + 1;
    let padded = GridSpec::new(
        Point2::new(
            spec.origin().x - pad as f64 * res,
            spec.origin().y - pad as f64 * res,
        ),
        res,
        spec.width() + 2 * pad,
        spec.height() + 2 * pad,
    )?;
    let density = grid::density_on(map, bw, &padded)?;
    let p = collision_probability_grid(&density, robot_side_m)?;
    let (w, pw) = (spec.width(), padded.width());
    let mut values = Vec::with_capacity(spec.len());
    for row in p.values().chunks_exact(pw).skip(pad).take(spec.height()) {
        values.extend_from_slice(&row[pad..pad + w]);
    }
    Ok(DensityGrid::from_values(*spec, values)?)
}
