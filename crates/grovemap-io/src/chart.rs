//! Line charts of time series (per-stage run times, Fig. 12 of the paper).

use std::path::Path;

use plotters::prelude::*;

use crate::error::{Error, Result};

/// One named series of `(x, y)` points of a [`LineChart`].
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// The legend label.
    pub label: String,
    /// The points, in x order.
    pub points: Vec<(f64, f64)>,
}

/// What [`render_line_chart`] draws: series on common axes with a legend.
#[derive(Debug, Clone, PartialEq)]
pub struct LineChart {
    /// The title above the chart.
    pub title: String,
    /// The x axis label, with units.
    pub x_label: String,
    /// The y axis label, with units.
    pub y_label: String,
    /// The series, drawn in order with a fixed palette.
    pub series: Vec<Series>,
    /// Draw the y axis on a log scale (non-positive values are clamped to the smallest
    /// positive one).
    pub log_y: bool,
    /// Image size in pixels.
    pub size_px: (u32, u32),
}

const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 90, 200),
    RGBColor(220, 50, 40),
    RGBColor(30, 150, 50),
    RGBColor(240, 150, 20),
    RGBColor(120, 60, 170),
    RGBColor(90, 90, 90),
];

/// Renders `chart` as a PNG file, atomically.
///
/// Errors: [`Error::Invalid`] for no finite point, a size outside 200..=8000 pixels or a
/// drawing failure; I/O and PNG errors from writing.
pub fn render_line_chart(path: &Path, chart: &LineChart) -> Result<()> {
    crate::plot::ensure_font()?;
    let invalid = |message: String| Error::Invalid {
        what: "line chart",
        message,
    };
    let (w, h) = chart.size_px;
    if !((200..=8000).contains(&w) && (200..=8000).contains(&h)) {
        return Err(invalid(format!("{w} x {h} pixels is outside 200..=8000")));
    }
    let pts = || {
        chart
            .series
            .iter()
            .flat_map(|s| s.points.iter())
            .filter(|(x, y)| x.is_finite() && y.is_finite())
    };
    let (mut x0, mut x1) = (f64::MAX, f64::MIN);
    let (mut y0, mut y1) = (f64::MAX, f64::MIN);
    let mut ypos = f64::MAX;
    for &(x, y) in pts() {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
        if y > 0.0 {
            ypos = ypos.min(y);
        }
    }
    if x0 > x1 {
        return Err(invalid("no finite point to draw".to_owned()));
    }
    if x1 <= x0 {
        x1 = x0 + 1.0;
    }
    // Non-finite points are left out (plotters would draw them at the image's edge).
    let finite = |s: &Series| -> Vec<(f64, f64)> {
        s.points
            .iter()
            .copied()
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .collect()
    };
    // Draws the chart into `pixels`, the series only `with_series`; returns the plotting
    // area's pixel ranges (x, y).
    type PixelRanges = (std::ops::Range<i32>, std::ops::Range<i32>);
    let draw = |pixels: &mut [u8], with_series: bool| -> std::result::Result<PixelRanges, String> {
        let root = BitMapBackend::with_buffer(pixels, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let mut builder = ChartBuilder::on(&root);
        builder
            .caption(&chart.title, (crate::plot::FAMILY, 22))
            .margin(14)
            // Room for the last x tick label, centred on the right edge.
            .margin_right(36)
            .x_label_area_size(44)
            .y_label_area_size(70);
        let line_style = |k: usize| PALETTE[k % PALETTE.len()].stroke_width(2);
        // The legend sits in the upper right, above the data: the y range gets the headroom
        // its rows need (about 22 pixels each, of a plot about 100 pixels shorter than the
        // picture).
        let legend_px = 22.0 * chart.series.len() as f64 + 16.0;
        let room = (legend_px / (f64::from(h) - 100.0).max(1.0)).clamp(0.0, 0.6);
        let x_fmt = crate::plot::tick_formatter(x0, x1, 10);
        if chart.log_y {
            let lo = if ypos < f64::MAX { ypos } else { 1e-6 };
            let data_hi = (y1.max(lo * 10.0)) * 1.5;
            let decades = (data_hi / (lo / 1.5)).log10();
            let hi = data_hi * 10f64.powf(decades * room / (1.0 - room));
            let mut c = builder
                .build_cartesian_2d(x0..x1, (lo / 1.5..hi).log_scale())
                .map_err(|e| e.to_string())?;
            c.configure_mesh()
                .x_label_formatter(&x_fmt)
                .x_desc(chart.x_label.as_str())
                .y_desc(chart.y_label.as_str())
                .label_style((crate::plot::FAMILY, 15))
                .draw()
                .map_err(|e| e.to_string())?;
            let range = c.plotting_area().get_pixel_range();
            if !with_series {
                return Ok(range);
            }
            for (k, s) in chart.series.iter().enumerate() {
                let p: Vec<(f64, f64)> = finite(s).iter().map(|&(x, y)| (x, y.max(lo))).collect();
                c.draw_series(LineSeries::new(p, line_style(k)))
                    .map_err(|e| e.to_string())?
                    .label(s.label.as_str())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 24, y)], line_style(k))
                    });
            }
            c.configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font((crate::plot::FAMILY, 15))
                .draw()
                .map_err(|e| e.to_string())?;
            root.present().map_err(|e| e.to_string())?;
            Ok(range)
        } else {
            let lo = y0.min(0.0);
            let data_hi = if y1 > lo { y1 * 1.1 } else { lo + 1.0 };
            let hi = lo + (data_hi - lo) / (1.0 - room);
            let mut c = builder
                .build_cartesian_2d(x0..x1, lo..hi)
                .map_err(|e| e.to_string())?;
            c.configure_mesh()
                .x_label_formatter(&x_fmt)
                .x_desc(chart.x_label.as_str())
                .y_desc(chart.y_label.as_str())
                .label_style((crate::plot::FAMILY, 15))
                .draw()
                .map_err(|e| e.to_string())?;
            let range = c.plotting_area().get_pixel_range();
            if !with_series {
                return Ok(range);
            }
            for (k, s) in chart.series.iter().enumerate() {
                c.draw_series(LineSeries::new(finite(s), line_style(k)))
                    .map_err(|e| e.to_string())?
                    .label(s.label.as_str())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 24, y)], line_style(k))
                    });
            }
            c.configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font((crate::plot::FAMILY, 15))
                .draw()
                .map_err(|e| e.to_string())?;
            root.present().map_err(|e| e.to_string())?;
            Ok(range)
        }
    };
    // Thick lines are drawn as polygons whose joins can spike far outside the plotting area
    // where a series turns back sharply (a speed that drops to 0 and rises again within a
    // pixel): the series are clipped to the plotting area by restoring every pixel outside
    // it from a drawing of the axes alone.
    let mut pixels = vec![255u8; 3 * w as usize * h as usize];
    let (xr, yr) = draw(&mut pixels, true).map_err(invalid)?;
    let mut frame = vec![255u8; pixels.len()];
    draw(&mut frame, false).map_err(invalid)?;
    for (k, (px, fr)) in pixels
        .chunks_exact_mut(3)
        .zip(frame.chunks_exact(3))
        .enumerate()
    {
        let (x, y) = ((k % w as usize) as i32, (k / w as usize) as i32);
        if !(xr.contains(&x) && yr.contains(&y)) {
            px.copy_from_slice(fr);
        }
    }
    crate::heatmap::write_png_rgb(path, w, h, &pixels)
}
