//! `grovemap render`: a map file as a heat-map figure.

use anyhow::{Context as _, Result, bail};
use grovemap_io::{
    Colormap, ContourLevels, PlotOptions, ensure_not_an_input, read_grove, read_points_csv,
    render_heatmap,
};

use grovemap::effort::Layer;

use super::grid;
use crate::cli::RenderArgs;
use crate::console::{outln, warnln};
use crate::parse;

pub fn run(a: &RenderArgs) -> Result<()> {
    let inputs: Vec<&std::path::Path> = std::iter::once(a.map.as_path())
        .chain(a.trees.as_deref())
        .chain(a.trajectory.as_deref())
        .collect();
    ensure_not_an_input(&a.out, &inputs)?;
    super::check_output_file("--out", &a.out)?;
    // The picture is a PNG whatever the name says: a name that says otherwise is a mistake.
    if let Some(ext) = a.out.extension().and_then(|e| e.to_str())
        && !ext.eq_ignore_ascii_case("png")
    {
        anyhow::bail!(
            "--out {}: render writes PNG, not .{ext}: name the file .png (or convert the PNG)",
            a.out.display()
        );
    }
    let map = super::load_map(&a.map)?;
    let trajectory: Vec<grovemap::Point2> = match &a.trajectory {
        Some(t) => read_points_csv(t)?
            .into_iter()
            .map(|o| o.position)
            .collect(),
        None => Vec::new(),
    };
    let (mut density, mut bw, mut source, mut unknown, layer) =
        grid::layer(&map, &a.grid).with_context(|| a.map.display().to_string())?;
    // Without --extent the picture covers the map; a trajectory that leaves it would be cut
    // off, so the grid is widened to hold it too, at the same cell size.
    let shown = density.spec().extent();
    if a.grid.extent.is_none()
        && let Ok(path) = grovemap::kde::bounding_box(&trajectory)
        && !(shown.contains(path.min()) && shown.contains(path.max()))
    {
        // A margin of 2 % of the larger side (at least five cells) keeps the path off the
        // frame.
        let m = (0.02 * path.width().max(path.height())).max(5.0 * density.spec().resolution_m());
        let (lo, hi) = (
            grovemap::Point2::new(
                shown.min().x.min(path.min().x - m),
                shown.min().y.min(path.min().y - m),
            ),
            grovemap::Point2::new(
                shown.max().x.max(path.max().x + m),
                shown.max().y.max(path.max().y + m),
            ),
        );
        let mut wide = a.grid.clone();
        wide.extent = Some(format!("{},{},{},{}", lo.x, lo.y, hi.x, hi.y));
        wide.resolution = Some(density.spec().resolution_m());
        match grid::layer(&map, &wide) {
            Ok((d, b, src, u, _)) => {
                (density, bw, source, unknown) = (d, b, src, u);
                outln!(
                    "the picture covers {:.2},{:.2},{:.2},{:.2} to hold the trajectory (the map alone covers {:.2},{:.2},{:.2},{:.2}; --extent chooses)",
                    lo.x,
                    lo.y,
                    hi.x,
                    hi.y,
                    shown.min().x,
                    shown.min().y,
                    shown.max().x,
                    shown.max().y
                );
            }
            // Too large a grid at this cell size: the map alone, and say what is cut off.
            Err(e) => warnln!(
                "--trajectory {}: the picture cannot widen to hold it ({}: {e:#}); it is cut off at the map's extent (give --extent and --resolution to choose)",
                a.trajectory
                    .as_deref()
                    .map_or_else(String::new, |p| p.display().to_string()),
                wide.extent.as_deref().unwrap_or_default()
            ),
        }
    }
    let colormap = match a.colormap.to_ascii_lowercase().as_str() {
        "viridis" => Colormap::Viridis,
        "white-red" | "whitered" => Colormap::WhiteRed,
        other => bail!("--colormap {other:?}: expected \"viridis\" or \"white-red\""),
    };
    let mut options = PlotOptions {
        title: a.title.clone(),
        colormap,
        width_px: a.width,
        value_label: match layer {
            Layer::Hits => "density (1/m²)".to_owned(),
            Layer::Effort => "effort (m s/m²)".to_owned(),
            Layer::Presence => "presence probability (grey: unknown)".to_owned(),
            Layer::Confidence => "confidence (stored samples)".to_owned(),
        },
        ..PlotOptions::default()
    };
    for o in &a.overlay {
        match o.trim().to_ascii_lowercase().as_str() {
            "contours" => {
                options.contours = Some(ContourLevels::FractionsOfMax(vec![0.25, 0.5, 0.75]));
            }
            "" => {}
            other => bail!("--overlay {other:?}: expected \"contours\""),
        }
    }
    let trees_from = match &a.trees {
        // A grove description (`map --grove`, `slam --grove`) draws its trees; the trunk
        // radius of a CSV does not matter to the picture.
        Some(t)
            if t.extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("toml")) =>
        {
            options.trees = read_grove(t, 0.15)?.positions();
            "--trees"
        }
        Some(t) => {
            options.trees = read_points_csv(t)?
                .into_iter()
                .map(|o| o.position)
                .collect();
            "--trees"
        }
        // As the help says: the map's grove when it has one.
        None => {
            options.trees = map.grove().map(|g| g.positions()).unwrap_or_default();
            "the map's grove"
        }
    };
    options.trajectory = trajectory;
    if let Some(z) = &a.zoom {
        let zoom = parse::rect(z)?;
        let extent = density.spec().extent();
        if zoom.max().x <= extent.min().x
            || zoom.min().x >= extent.max().x
            || zoom.max().y <= extent.min().y
            || zoom.min().y >= extent.max().y
        {
            bail!(
                "--zoom {z} lies outside the picture's grid ({:.2},{:.2},{:.2},{:.2}): nothing of it could be drawn (widen --extent, or zoom inside it)",
                extent.min().x,
                extent.min().y,
                extent.max().x,
                extent.max().y
            );
        }
        let stored = |s: &grovemap::ObservationStore| s.iter().any(|o| zoom.contains(o.position));
        if !stored(map.store()) && !map.looks().is_some_and(|l| stored(l.store())) {
            eprintln!(
                "warning: --zoom {z} holds no stored observation (the map's observations lie in {}): the picture shows no data there",
                describe_extent(&map)
            );
        }
        options.zoom = Some(zoom);
    }
    render_heatmap(&a.out, &density, &options)?;
    let spec = density.spec();
    outln!(
        "wrote {} ({} layer, {} x {} cells of {} m, {unknown} unknown; bandwidth hx = {:.3} m, hy = {:.3} m, {source}; peak {:.4} {})",
        a.out.display(),
        layer.name(),
        spec.width(),
        spec.height(),
        spec.resolution_m(),
        bw.hx(),
        bw.hy(),
        density
            .values()
            .iter()
            .copied()
            .filter(|v| v.is_finite())
            .fold(0.0, f64::max),
        layer.unit()
    );
    if !options.trees.is_empty() {
        outln!("drew {} trees from {trees_from}", options.trees.len());
    }
    Ok(())
}

/// The bounding box of the map's stored observations, as `X0,Y0,X1,Y1`.
fn describe_extent(map: &grovemap::ObjectMap) -> String {
    let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for o in map.store().iter() {
        x0 = x0.min(o.position.x);
        y0 = y0.min(o.position.y);
        x1 = x1.max(o.position.x);
        y1 = y1.max(o.position.y);
    }
    if x0 > x1 {
        "no place".to_owned()
    } else {
        format!("{x0:.2},{y0:.2},{x1:.2},{y1:.2}")
    }
}
