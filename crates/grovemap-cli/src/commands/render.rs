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
    let color_top = a.color_max.as_deref().map(ColorTop::parse).transpose()?;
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
    let top = match (&a.color_max, color_top) {
        (Some(arg), Some(t)) => Some(t.resolve(arg, &density, options.zoom.as_ref())?),
        _ => None,
    };
    options.vmax = top.map(|(v, _)| v);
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
    if let Some((v, above)) = top {
        outln!(
            "colour scale 0 to {v:.4} {}: {above} of the cells shown above it, in the top colour",
            layer.unit()
        );
    }
    if !options.trees.is_empty() {
        outln!("drew {} trees from {trees_from}", options.trees.len());
    }
    Ok(())
}

/// What `--color-max` asks for: the top of the colour scale as a value, or as a percentile
/// of the cells shown.
#[derive(Debug, Clone, Copy, PartialEq)]
enum ColorTop {
    Value(f64),
    Percentile(f64),
}

impl ColorTop {
    /// Checked before the map is loaded: a typo costs nothing.
    fn parse(arg: &str) -> Result<Self> {
        match arg.trim().strip_suffix('%') {
            Some(q) => match q.trim().parse::<f64>() {
                Ok(q) if q > 0.0 && q <= 100.0 => Ok(Self::Percentile(q)),
                _ => bail!(
                    "--color-max {arg}: a percentile is a number above 0 and at most 100, then %"
                ),
            },
            None => match arg.trim().parse::<f64>() {
                Ok(v) if v.is_finite() && v > 0.0 => Ok(Self::Value(v)),
                _ => {
                    bail!("--color-max {arg}: expected a positive number or a percentile like 99%")
                }
            },
        }
    }

    /// The top of the scale over the cells shown (inside `zoom`, if any; NaN cells left out),
    /// and how many of them lie above it. A percentile is the nearest rank: the smallest cell
    /// value with at least Q % of the cells at or below it.
    fn resolve(
        self,
        arg: &str,
        grid: &grovemap::kde::DensityGrid,
        zoom: Option<&grovemap::Rect>,
    ) -> Result<(f64, usize)> {
        let spec = grid.spec();
        let mut shown: Vec<f64> = Vec::new();
        for j in 0..spec.height() {
            for i in 0..spec.width() {
                let v = grid.values()[j * spec.width() + i];
                if !v.is_nan() && zoom.is_none_or(|z| z.contains(spec.cell_center(i, j))) {
                    shown.push(v);
                }
            }
        }
        let top = match self {
            Self::Value(v) => v,
            Self::Percentile(q) => {
                if shown.is_empty() {
                    bail!("--color-max {arg}: no known cell is shown to take a percentile of");
                }
                shown.sort_by(f64::total_cmp);
                let rank = ((q / 100.0) * shown.len() as f64).ceil() as usize;
                let v = shown[rank.clamp(1, shown.len()) - 1];
                if v <= 0.0 {
                    bail!(
                        "--color-max {arg}: that percentile of the {} cells shown is 0 (most of the picture is empty): take a higher percentile, or a value",
                        shown.len()
                    );
                }
                v
            }
        };
        Ok((top, shown.iter().filter(|&&v| v > top).count()))
    }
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

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::ColorTop;
    use grovemap::kde::{DensityGrid, GridSpec};
    use grovemap::{Point2, Rect};

    /// 10 x 10 cells of 1 m holding 1, 2, ..., 100 row by row; cell 100 (the last) is NaN.
    fn grid() -> DensityGrid {
        let spec = GridSpec::new(Point2::origin(), 1.0, 10, 10).unwrap();
        let mut v: Vec<f64> = (1..=100).map(f64::from).collect();
        v[99] = f64::NAN;
        DensityGrid::from_values(spec, v).unwrap()
    }

    #[test]
    fn color_tops_parse_and_bad_ones_are_named() {
        assert_eq!(ColorTop::parse("0.5").unwrap(), ColorTop::Value(0.5));
        assert_eq!(
            ColorTop::parse(" 99 % ").unwrap(),
            ColorTop::Percentile(99.0)
        );
        for bad in ["0", "-1", "nan", "inf", "0%", "101%", "x%", "%", ""] {
            let e = ColorTop::parse(bad).unwrap_err().to_string();
            assert!(e.starts_with(&format!("--color-max {bad}:")), "{e}");
        }
    }

    #[test]
    fn percentiles_are_nearest_rank_over_the_known_cells_shown() {
        let g = grid();
        // 99 known cells 1..=99: the 50th percentile is rank ceil(49.5) = 50, value 50.
        let top = |t: ColorTop, z: Option<&Rect>| t.resolve("t", &g, z).unwrap();
        assert_eq!(top(ColorTop::Percentile(50.0), None), (50.0, 49));
        assert_eq!(top(ColorTop::Percentile(100.0), None), (99.0, 0));
        assert_eq!(top(ColorTop::Percentile(1e-9), None), (1.0, 98));
        assert_eq!(top(ColorTop::Value(90.5), None), (90.5, 9));
        // The bottom row only (cells 1..=10, centres at y = 0.5).
        let z = Rect::new(Point2::new(0.0, 0.0), Point2::new(10.0, 1.0)).unwrap();
        assert_eq!(top(ColorTop::Percentile(90.0), Some(&z)), (9.0, 1));
        // All-zero cells have no positive percentile.
        let zeros = DensityGrid::from_values(*g.spec(), vec![0.0; 100]).unwrap();
        let e = ColorTop::Percentile(99.0)
            .resolve("99%", &zeros, None)
            .unwrap_err();
        assert!(e.to_string().contains("is 0"), "{e}");
    }
}
