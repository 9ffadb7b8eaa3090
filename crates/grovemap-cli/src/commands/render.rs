//! `grovemap render`: a map file as a heat-map figure.

use anyhow::{Result, bail};
use grovemap_io::{
    Colormap, ContourLevels, PlotOptions, load_map, read_points_csv, render_heatmap,
};

use super::grid;
use crate::cli::RenderArgs;
use crate::parse;

pub fn run(a: &RenderArgs) -> Result<()> {
    let map = load_map(&a.map)?;
    let (density, bw, source) = grid::density(&map, &a.grid)?;
    let colormap = match a.colormap.to_ascii_lowercase().as_str() {
        "viridis" => Colormap::Viridis,
        "white-red" | "whitered" => Colormap::WhiteRed,
        other => bail!("--colormap {other:?}: expected \"viridis\" or \"white-red\""),
    };
    let mut options = PlotOptions {
        title: a.title.clone(),
        colormap,
        width_px: a.width,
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
        "wrote {} ({} x {} cells of {} m; bandwidth hx = {:.3} m, hy = {:.3} m, {source}; peak {:.4} per m^2)",
        a.out.display(),
        spec.width(),
        spec.height(),
        spec.resolution_m(),
        bw.hx(),
        bw.hy(),
        density.max()
    );
    Ok(())
}
