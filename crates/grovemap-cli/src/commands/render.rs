//! `grovemap render`: a map file as a heat-map figure.

use anyhow::{Result, bail};
use grovemap_io::{
    Colormap, ContourLevels, PlotOptions, load_map, read_points_csv, render_heatmap,
};

use grovemap::effort::Layer;

use super::grid;
use crate::cli::RenderArgs;
use crate::parse;

pub fn run(a: &RenderArgs) -> Result<()> {
    let map = load_map(&a.map)?;
    let (density, bw, source, unknown, layer) = grid::layer(&map, &a.grid)?;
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
        vmax: (layer == Layer::Presence).then_some(1.0),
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
    if let Some(t) = &a.trees {
        options.trees = read_points_csv(t)?
            .into_iter()
            .map(|o| o.position)
            .collect();
    }
    if let Some(t) = &a.trajectory {
        options.trajectory = read_points_csv(t)?
            .into_iter()
            .map(|o| o.position)
            .collect();
    }
    if let Some(z) = &a.zoom {
        options.zoom = Some(parse::rect(z)?);
    }
    render_heatmap(&a.out, &density, &options)?;
    let spec = density.spec();
    println!(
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
    Ok(())
}
