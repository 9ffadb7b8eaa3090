//! Publication-quality heat maps: axes in metres, colour bar, scale bar, overlays, contours.

use std::path::Path;
use std::sync::OnceLock;

use grovemap::{Point2, Rect};
use plotters::coord::Shift;
use plotters::coord::ranged1d::{BoldPoints, Ranged as _};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{FontStyle, register_font};

use crate::colormap::Colormap;
use crate::contour::contour_segments_view;
use crate::error::{Error, Result};
use grovemap::kde::DensityGrid;

use crate::heatmap::GridView;

/// DejaVu Sans (Bitstream Vera licence, `assets/DejaVuSans-LICENSE.txt`), carried in the
/// binary so plots look the same everywhere and nothing is read or fetched at run time.
static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// The most tick labels on an axis.
const MAX_TICKS: usize = 12;

/// Legend geometry at scale 1: sample length, space between entries, font size.
const LEGEND_SAMPLE: f64 = 26.0;
const LEGEND_GAP: f64 = 28.0;
const LEGEND_FONT: f64 = 18.0;

/// The font family every text in a plot uses.
pub(crate) const FAMILY: &str = "sans-serif";

/// Registers [`FONT`] with plotters once per process.
pub(crate) fn ensure_font() -> Result<()> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    if *REGISTERED.get_or_init(|| register_font(FAMILY, FontStyle::Normal, FONT).is_ok()) {
        Ok(())
    } else {
        Err(Error::Invalid {
            what: "plot",
            message: "the embedded font could not be parsed".to_owned(),
        })
    }
}

/// Which density values get contour lines.
#[derive(Debug, Clone, PartialEq)]
pub enum ContourLevels {
    /// Densities in the grid's units (1/m^2 for a density grid).
    Absolute(Vec<f64>),
    /// Fractions of the colour scale's top (`vmax`, by default the grid's maximum), e.g.
    /// `[0.25, 0.5, 0.75]`.
    FractionsOfMax(Vec<f64>),
}

/// What [`render_heatmap`] draws and how.
///
/// `Default` gives an untitled viridis map of the whole grid, 1200 pixels wide, labelled
/// "density (1/m²)", without overlays or contours.
#[derive(Debug, Clone, PartialEq)]
pub struct PlotOptions {
    /// The title above the map (empty: none).
    pub title: String,
    /// The colour map; [`Colormap::WhiteRed`] looks like the paper's figures.
    pub colormap: Colormap,
    /// The colour bar's label, with its units.
    pub value_label: String,
    /// The value at the top of the colour scale (values above it get the top colour, and the
    /// colour bar's label then names the top and the peak); `None` uses the largest value in
    /// the window shown. The bottom is always 0.
    pub vmax: Option<f64>,
    /// The part of the world to show (a zoom window), metres; `None` shows the whole grid.
    /// Parts of the window outside the grid are drawn light grey.
    pub zoom: Option<Rect>,
    /// Tree positions, metres, drawn as green discs (the paper's Fig. 10 colours).
    pub trees: Vec<Point2>,
    /// A robot trajectory, metres, drawn as a blue polyline.
    pub trajectory: Vec<Point2>,
    /// A second set of tree positions (the true trees next to SLAM's estimates in
    /// [`PlotOptions::trees`]), drawn as black rings.
    pub true_trees: Vec<Point2>,
    /// A second trajectory (odometry next to SLAM's in [`PlotOptions::trajectory`]), drawn as
    /// a thinner grey polyline under the first.
    pub odometry: Vec<Point2>,
    /// Legend labels of `trees`, `trajectory`, `true_trees` and `odometry`; empty strings
    /// take the defaults ("trees", "robot trajectory", "true trees", "odometry").
    pub labels: [String; 4],
    /// A third trajectory, the true one next to [`PlotOptions::trajectory`]'s estimate, drawn
    /// as a thin black polyline between the odometry and the trajectory.
    pub truth: Vec<Point2>,
    /// Its legend label; empty takes the default ("true trajectory").
    pub truth_label: String,
    /// Contour lines of the grid (marching squares, [`contour_segments`](crate::contour_segments)).
    pub contours: Option<ContourLevels>,
    /// Shade each pixel by bilinear interpolation between cell centres instead of with the
    /// value of the cell it falls in: smoother zooms, at the cost of hiding the grid's cells.
    pub smooth: bool,
    /// The colour of cells inside the grid whose value is NaN: unknown places (the presence
    /// layer of `grovemap::effort`), distinct from the lighter grey outside the grid.
    pub unknown_rgb: [u8; 3],
    /// Image width in pixels (at least 400). The height follows from the window's aspect
    /// ratio, so that a metre has the same length along both axes; text and lines scale with the
    /// width (but not below their size at 800 px).
    pub width_px: u32,
}

impl Default for PlotOptions {
    fn default() -> Self {
        Self {
            title: String::new(),
            colormap: Colormap::Viridis,
            value_label: "density (1/m²)".to_owned(),
            vmax: None,
            zoom: None,
            trees: Vec::new(),
            trajectory: Vec::new(),
            true_trees: Vec::new(),
            odometry: Vec::new(),
            labels: Default::default(),
            truth: Vec::new(),
            truth_label: String::new(),
            contours: None,
            smooth: false,
            unknown_rgb: [150, 150, 150],
            width_px: 1200,
        }
    }
}

/// An 8-bit RGB image, rows top to bottom.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RgbImage {
    /// Pixels per row.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// `3 * width * height` bytes, R, G, B per pixel, row-major from the top row.
    pub pixels: Vec<u8>,
}

/// Renders several heat maps ([`render_heatmap_rgb`], each with its own options) next to each
/// other, left to right, top-aligned on a white background, and writes them as one PNG file,
/// atomically: maps of different layers side by side.
///
/// Errors: no panels; as [`render_heatmap_rgb`] for each; a failed write.
pub fn render_side_by_side(path: &Path, panels: &[(&DensityGrid, &PlotOptions)]) -> Result<()> {
    if panels.is_empty() {
        return Err(Error::Invalid {
            what: "side-by-side figure",
            message: "no panels".to_owned(),
        });
    }
    let images = panels
        .iter()
        .map(|(g, o)| render_heatmap_rgb(g, o))
        .collect::<Result<Vec<_>>>()?;
    let width: u32 = images.iter().map(|i| i.width).sum();
    let height = images.iter().map(|i| i.height).max().unwrap_or(0);
    let mut pixels = vec![255u8; 3 * width as usize * height as usize];
    let mut x0 = 0usize;
    for im in &images {
        for row in 0..im.height as usize {
            let src = &im.pixels[3 * row * im.width as usize..3 * (row + 1) * im.width as usize];
            let at = 3 * (row * width as usize + x0);
            pixels[at..at + src.len()].copy_from_slice(src);
        }
        x0 += im.width as usize;
    }
    crate::heatmap::write_png_rgb(path, width, height, &pixels)
}

/// Renders a heat map of `grid` as a figure and writes it as a PNG file, atomically.
///
/// The figure has the title on top; the map north up (world +y up, the grid's row 0 at the
/// bottom) with x and y axes in metres and tick labels; a colour bar on the right labelled
/// [`PlotOptions::value_label`]; a scale bar in metres below the map's lower-left corner (outside it, hiding no data); optional
/// contour lines, trees and a trajectory, with a legend below the map. Each map pixel shows
/// the cell it falls in, or with [`PlotOptions::smooth`] the bilinear blend of the nearest
/// cell centres. See [`render_heatmap_rgb`] for the errors.
///
/// ```no_run
/// use grovemap::Point2;
/// use grovemap::kde::{DensityGrid, GridSpec};
/// use grovemap_io::{Colormap, ContourLevels, PlotOptions, render_heatmap};
/// let grid = DensityGrid::from_values(GridSpec::new(Point2::new(0.0, 0.0), 0.5, 4, 2).unwrap(), vec![0.0, 0.1, 0.2, 0.1, 0.1, 0.3, 0.4, 0.2]).unwrap();
/// let options = PlotOptions {
///     title: "Weed density".to_owned(),
///     colormap: Colormap::WhiteRed,
///     trees: vec![Point2::new(1.0, 0.5)],
///     contours: Some(ContourLevels::FractionsOfMax(vec![0.5])),
///     ..PlotOptions::default()
/// };
/// render_heatmap("weeds.png".as_ref(), &grid, &options)?;
/// # Ok::<(), grovemap_io::Error>(())
/// ```
pub fn render_heatmap(path: &Path, grid: &DensityGrid, options: &PlotOptions) -> Result<()> {
    let image = render_heatmap_rgb(grid, options)?;
    crate::heatmap::write_png_rgb(path, image.width, image.height, &image.pixels)
}

/// Renders the figure of [`render_heatmap`] into memory.
///
/// Errors: an inconsistent grid, a `width_px` below 400 or above 20000, a zoom window of zero
/// area or a window whose height would exceed 20000 pixels, a `vmax` that is not positive and
/// finite, or a drawing failure.
pub fn render_heatmap_rgb(grid: &DensityGrid, options: &PlotOptions) -> Result<RgbImage> {
    let grid = &GridView::of(grid);
    const WHAT: &str = "plot";
    grid.check(WHAT)?;
    ensure_font()?;
    let invalid = |message: String| Error::Invalid {
        what: WHAT,
        message,
    };
    if !(400..=20_000).contains(&options.width_px) {
        return Err(invalid(format!(
            "width {} px is outside 400..=20000",
            options.width_px
        )));
    }
    let view = match options.zoom {
        Some(r) => r,
        None => grid
            .extent()
            .ok_or_else(|| invalid("the grid's extent is not finite".to_owned()))?,
    };
    if !(view.width() > 0.0 && view.height() > 0.0) {
        return Err(invalid(format!(
            "the window is {} m x {} m",
            view.width(),
            view.height()
        )));
    }
    let peak = max_in_view(grid, &view);
    let vmax = match options.vmax {
        Some(v) if v.is_finite() && v > 0.0 => v,
        Some(v) => return Err(invalid(format!("vmax = {v} is not a positive number"))),
        None => {
            if peak > 0.0 {
                peak
            } else {
                1.0
            }
        }
    };
    // A given top below the data's peak saturates the colours: the bar's label says so.
    let clipped_peak = options.vmax.is_some().then_some(peak).filter(|&p| p > vmax);

    let legend = legend_entries(options, &view);
    let mut layout = Layout::new(
        options.width_px,
        &view,
        !options.title.is_empty(),
        vmax,
        &legend,
    )?;
    layout.clipped_peak = clipped_peak;
    let (w, h) = (layout.width, layout.height);
    let mut pixels = vec![255u8; 3 * w as usize * h as usize];
    {
        let root = BitMapBackend::with_buffer(&mut pixels, (w, h)).into_drawing_area();
        draw_figure(&root, grid, options, &view, vmax, &layout).map_err(|e| Error::Draw {
            message: e.to_string(),
        })?;
        root.present().map_err(|e| Error::Draw {
            message: e.to_string(),
        })?;
    }
    Ok(RgbImage {
        width: w,
        height: h,
        pixels,
    })
}

/// Pixel geometry of a figure: all sizes scale with `s = max(width / 1000, 0.8)`.
#[derive(Debug, Clone, Copy)]
struct Layout {
    width: u32,
    height: u32,
    /// Text and line scale factor.
    s: f64,
    /// The map's plotting area: left, top, width, height (pixels).
    plot: (u32, u32, u32, u32),
    /// Space for the tick labels and axis title left of and below the map.
    y_label_px: u32,
    x_label_px: u32,
    /// The colour bar: left, width (pixels); its top and height are the map's.
    bar: (u32, u32),
    /// Space right of the bar for its tick labels and label.
    bar_label_px: u32,
    /// The height of one legend row below the map.
    legend_row_px: u32,
    /// The strip below the axis labels that holds the scale bar (outside the map, so it
    /// hides no data).
    scale_px: u32,
    /// The data's peak in the window when it is above a given colour scale top (`vmax`):
    /// the colours saturate, and the bar's label says where.
    clipped_peak: Option<f64>,
}

impl Layout {
    /// Sizes the figure for `width` pixels: the label areas fit the widest tick label at the
    /// ends of each axis (formatted as they will be drawn) plus the axis title.
    fn new(
        width: u32,
        view: &Rect,
        titled: bool,
        vmax: f64,
        legend: &[(Sample, String)],
    ) -> Result<Self> {
        // Below 800 px, text and lines keep the size they have at 800 px, so they stay legible.
        let s = (f64::from(width) / 1000.0).max(0.8);
        let px = |v: f64| (v * s).round() as u32;
        let text_w = |size: f64, text: &str| -> u32 {
            (FAMILY, size * s)
                .into_font()
                .box_size(text)
                .map_or(px(10.0 * text.len() as f64), |(w, _)| w)
        };
        let widest = |lo: f64, hi: f64, size: f64| -> u32 {
            let f = tick_formatter(lo, hi, MAX_TICKS);
            [lo, hi, (lo + hi) / 2.0]
                .iter()
                .map(|v| text_w(size, &f(v)))
                .max()
                .unwrap_or(0)
        };
        // tick mark + gap + labels + gap + rotated axis title (its line height) + margin.
        let y_label_px = px(6.0 + 8.0) + widest(view.min().y, view.max().y, 19.0) + px(8.0 + 24.0);
        let x_label_px = px(6.0 + 8.0 + 20.0 + 6.0 + 24.0);
        let bar_label_px = px(5.0 + 8.0) + widest(0.0, vmax, 17.0) + px(8.0 + 22.0);
        let top = if titled { px(70.0) } else { px(25.0) };
        let (gap, bar_w, right_margin) = (px(30.0), px(28.0), px(15.0));
        let left = px(15.0) + y_label_px;
        let fixed = left + gap + bar_w + bar_label_px + right_margin;
        let max_plot_w = width.saturating_sub(fixed).max(100);
        let aspect = view.height() / view.width();
        // Keep one metre the same length on both axes; a very tall window gets a narrower map.
        let max_plot_h = f64::from(max_plot_w) * 1.5;
        let (plot_w, plot_h) = if f64::from(max_plot_w) * aspect <= max_plot_h {
            (
                max_plot_w,
                (f64::from(max_plot_w) * aspect).round().max(40.0) as u32,
            )
        } else {
            (
                (max_plot_h / aspect).round().max(40.0) as u32,
                max_plot_h as u32,
            )
        };
        let mut layout = Self {
            width,
            height: 0,
            s,
            plot: (0, top, plot_w, plot_h),
            y_label_px,
            x_label_px,
            bar: (0, bar_w),
            bar_label_px,
            legend_row_px: px(30.0),
            scale_px: px(34.0),
            clipped_peak: None,
        };
        let legend_px = match layout.legend_rows(legend).len() {
            0 => 0,
            n => n as u32 * layout.legend_row_px + px(4.0),
        };
        let height = top + plot_h + x_label_px + layout.scale_px + legend_px + px(10.0);
        if height > 20_000 {
            return Err(Error::Invalid {
                what: "plot",
                message: format!("the figure would be {height} px high"),
            });
        }
        // Centre the composition if the map had to be narrower than the space for it.
        let left = left + (max_plot_w - plot_w) / 2;
        layout.height = height;
        layout.plot.0 = left;
        layout.bar.0 = left + plot_w + gap;
        Ok(layout)
    }

    /// The width of a legend entry: sample, gap, text.
    fn legend_entry_px(&self, label: &str) -> u32 {
        let text = (FAMILY, LEGEND_FONT * self.s)
            .into_font()
            .box_size(label)
            .map_or(self.px(10.0 * label.len() as f64), |(w, _)| w);
        self.px(LEGEND_SAMPLE + 8.0) + text
    }

    /// The legend's rows: the entries' indices and the row's width, filled greedily up to the
    /// figure's width less margins.
    fn legend_rows(&self, entries: &[(Sample, String)]) -> Vec<(Vec<usize>, u32)> {
        let room = self.width.saturating_sub(self.px(40.0));
        let gap = self.px(LEGEND_GAP);
        let mut rows: Vec<(Vec<usize>, u32)> = Vec::new();
        for (k, (_, label)) in entries.iter().enumerate() {
            let w = self.legend_entry_px(label);
            match rows.last_mut() {
                Some((items, used)) if *used + gap + w <= room => {
                    items.push(k);
                    *used += gap + w;
                }
                _ => rows.push((vec![k], w)),
            }
        }
        rows
    }

    /// A length in pixels scaled with the figure.
    fn px(&self, v: f64) -> u32 {
        (v * self.s).round().max(1.0) as u32
    }

    /// A font size scaled with the figure.
    fn font(&self, size: f64) -> TextStyle<'static> {
        (FAMILY, size * self.s).into_font().color(&BLACK)
    }
}

type DrawResult<T> = std::result::Result<T, Box<dyn std::error::Error>>;

fn draw_figure(
    root: &DrawingArea<BitMapBackend<'_>, Shift>,
    grid: &GridView<'_>,
    options: &PlotOptions,
    view: &Rect,
    vmax: f64,
    l: &Layout,
) -> DrawResult<()> {
    root.fill(&WHITE)?;
    let (left, top, pw, ph) = l.plot;
    if !options.title.is_empty() {
        let style = l.font(30.0).pos(Pos::new(HPos::Center, VPos::Center));
        let cx = (left + pw / 2) as i32;
        let cy = (top / 2) as i32;
        root.draw(&Text::new(options.title.clone(), (cx, cy), style))?;
    }

    // The map: label areas, then exactly pw x ph pixels of plotting area.
    let area = root.clone().shrink(
        (left - l.y_label_px, top),
        (l.y_label_px + pw, ph + l.x_label_px),
    );
    let (x0, x1, y0, y1) = (view.min().x, view.max().x, view.min().y, view.max().y);
    let mut chart = ChartBuilder::on(&area)
        .margin(0)
        .x_label_area_size(l.x_label_px)
        .y_label_area_size(l.y_label_px)
        .build_cartesian_2d(x0..x1, y0..y1)?;

    // Heat pixels: each pixel shows the cell under its centre, or the bilinear blend.
    let (xr, yr) = chart.plotting_area().get_pixel_range();
    let outside = RGBColor(225, 225, 225);
    let sx = (x1 - x0) / f64::from((xr.end - xr.start).max(1));
    let sy = (y1 - y0) / f64::from((yr.end - yr.start).max(1));
    for py in yr.clone() {
        let y = y1 - (f64::from(py - yr.start) + 0.5) * sy;
        for px in xr.clone() {
            let x = x0 + (f64::from(px - xr.start) + 0.5) * sx;
            let value = if options.smooth {
                bilinear_at(grid, x, y)
            } else {
                cell_at(grid, x, y)
            };
            let colour = match value {
                Some(v) if v.is_finite() => {
                    let [r, g, b] = options.colormap.rgb(v / vmax);
                    RGBColor(r, g, b)
                }
                Some(_) => {
                    let [r, g, b] = options.unknown_rgb;
                    RGBColor(r, g, b)
                }
                None => outside,
            };
            root.draw_pixel((px, py), &colour)?;
        }
    }

    let n_x = ((f64::from(pw) / (110.0 * l.s)).round() as usize).clamp(3, MAX_TICKS);
    let n_y = ((f64::from(ph) / (80.0 * l.s)).round() as usize).clamp(3, MAX_TICKS);
    let x_fmt = tick_formatter(x0, x1, n_x);
    let y_fmt = tick_formatter(y0, y1, n_y);
    chart
        .configure_mesh()
        .disable_mesh()
        .x_labels(n_x)
        .y_labels(n_y)
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&y_fmt)
        .label_style(l.font(19.0))
        .axis_desc_style(l.font(21.0))
        .x_desc("x (m)")
        .y_desc("y (m)")
        .set_all_tick_mark_size(l.px(6.0))
        .axis_style(BLACK.stroke_width(l.px(1.5)))
        .draw()?;

    // Overlays, clipped to the window.
    let colours = OverlayColours::for_map(options.colormap);
    if let Some(levels) = &options.contours {
        let style = colours.contour.stroke_width(l.px(1.6));
        for level in contour_values(levels, vmax) {
            let segs: Vec<(Point2, Point2)> = contour_segments_view(grid, level)
                .into_iter()
                .filter_map(|[a, b]| clip_segment(a, b, view))
                .collect();
            chart.draw_series(
                segs.iter()
                    .map(|(a, b)| PathElement::new(vec![(a.x, a.y), (b.x, b.y)], style)),
            )?;
        }
    }
    // The polylines, bottom to top: odometry, the true trajectory, the trajectory.
    for (points, style) in [
        (&options.odometry, colours.odometry.stroke_width(l.px(1.6))),
        (&options.truth, colours.truth.stroke_width(l.px(1.2))),
        (&options.trajectory, colours.path.stroke_width(l.px(2.2))),
    ] {
        if points.len() < 2 {
            continue;
        }
        let segs: Vec<(Point2, Point2)> = points
            .windows(2)
            .filter_map(|w| clip_segment(w[0], w[1], view))
            .collect();
        chart.draw_series(
            segs.iter()
                .map(|(a, b)| PathElement::new(vec![(a.x, a.y), (b.x, b.y)], style)),
        )?;
    }
    let r = l.px(5.5) as i32;
    let tree_outline = colours.tree_outline.stroke_width(l.px(1.2));
    for p in options.trees.iter().filter(|p| view.contains(**p)) {
        chart.draw_series([
            Circle::new((p.x, p.y), r, colours.tree.filled()),
            Circle::new((p.x, p.y), r, tree_outline),
        ])?;
    }
    let ring = BLACK.stroke_width(l.px(1.4));
    for p in options.true_trees.iter().filter(|p| view.contains(**p)) {
        chart.draw_series([Circle::new((p.x, p.y), r + 2, ring)])?;
    }

    draw_scale_bar(root, l, view)?;
    // A frame around the map.
    let frame = [
        (xr.start, yr.start),
        (xr.end - 1, yr.start),
        (xr.end - 1, yr.end - 1),
        (xr.start, yr.end - 1),
        (xr.start, yr.start),
    ];
    root.draw(&PathElement::new(
        frame.to_vec(),
        BLACK.stroke_width(l.px(1.5)),
    ))?;
    draw_colour_bar(root, l, options, vmax)?;
    draw_legend(root, l, &legend_entries(options, view), &colours)?;
    Ok(())
}

/// Overlay colours that stand out on each colour map: the paper's dark contour lines, blue
/// path and green trees on white-to-red; white lines and an orange-red path on viridis
/// (which has no red).
#[derive(Debug, Clone, Copy)]
struct OverlayColours {
    contour: RGBColor,
    path: RGBColor,
    tree: RGBColor,
    tree_outline: RGBColor,
    odometry: RGBColor,
    truth: RGBColor,
}

impl OverlayColours {
    fn for_map(map: Colormap) -> Self {
        let (contour, path) = match map {
            Colormap::WhiteRed => (RGBColor(40, 40, 40), RGBColor(31, 90, 200)),
            _ => (RGBColor(255, 255, 255), RGBColor(240, 80, 50)),
        };
        Self {
            contour,
            path,
            tree: RGBColor(30, 150, 50),
            tree_outline: RGBColor(10, 60, 20),
            odometry: RGBColor(120, 120, 120),
            truth: RGBColor(0, 0, 0),
        }
    }
}

/// The finite contour levels in value units.
fn contour_values(levels: &ContourLevels, vmax: f64) -> Vec<f64> {
    let v: Vec<f64> = match levels {
        ContourLevels::Absolute(v) => v.clone(),
        ContourLevels::FractionsOfMax(f) => f.iter().map(|f| f * vmax).collect(),
    };
    v.into_iter().filter(|v| v.is_finite()).collect()
}

/// What a legend entry's sample looks like.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Sample {
    Contour,
    Path,
    Tree,
    TrueTree,
    Odometry,
    Truth,
}

/// The legend's entries, in drawing order: one per overlay that is switched on (trees only when
/// one lies in the window `view`).
fn legend_entries(options: &PlotOptions, view: &Rect) -> Vec<(Sample, String)> {
    let mut out = Vec::new();
    match &options.contours {
        Some(ContourLevels::Absolute(v)) if !v.is_empty() => {
            out.push((Sample::Contour, format!("contours at {}", format_levels(v))));
        }
        Some(ContourLevels::FractionsOfMax(f)) if !f.is_empty() => {
            let percent: Vec<String> = f.iter().map(|f| format_number(100.0 * f)).collect();
            // Of the grid's maximum, unless a colour scale top was given.
            let of = if options.vmax.is_some() {
                "of the colour scale's top"
            } else {
                "of max"
            };
            out.push((
                Sample::Contour,
                format!("contours at {} % {of}", percent.join(", ")),
            ));
        }
        _ => {}
    }
    let label = |k: usize, default: &str| {
        if options.labels[k].is_empty() {
            default.to_owned()
        } else {
            options.labels[k].clone()
        }
    };
    if options.trajectory.len() >= 2 {
        out.push((Sample::Path, label(1, "robot trajectory")));
    }
    if options.odometry.len() >= 2 {
        out.push((Sample::Odometry, label(3, "odometry")));
    }
    if options.truth.len() >= 2 {
        let l = if options.truth_label.is_empty() {
            "true trajectory".to_owned()
        } else {
            options.truth_label.clone()
        };
        out.push((Sample::Truth, l));
    }
    // Trees only when one is drawn in the window.
    if options.trees.iter().any(|p| view.contains(*p)) {
        out.push((Sample::Tree, label(0, "trees")));
    }
    if options.true_trees.iter().any(|p| view.contains(*p)) {
        out.push((Sample::TrueTree, label(2, "true trees")));
    }
    out
}

/// The legend below the map: entries flowed into centred rows that fit the figure's width.
fn draw_legend(
    root: &DrawingArea<BitMapBackend<'_>, Shift>,
    l: &Layout,
    entries: &[(Sample, String)],
    colours: &OverlayColours,
) -> DrawResult<()> {
    let (_, top, _, ph) = l.plot;
    let y0 = (top + ph + l.x_label_px + l.scale_px) as i32;
    let row_h = l.legend_row_px as i32;
    let sample_w = l.px(LEGEND_SAMPLE) as i32;
    let gap = l.px(LEGEND_GAP) as i32;
    let style = l.font(LEGEND_FONT).pos(Pos::new(HPos::Left, VPos::Center));
    for (row, items) in l.legend_rows(entries).iter().enumerate() {
        let yc = y0 + row as i32 * row_h + row_h / 2;
        let mut x = (l.width as i32 - items.1 as i32) / 2;
        for &k in &items.0 {
            let (sample, label) = &entries[k];
            match sample {
                Sample::Contour => {
                    // A grey outline so that white contour lines show on the white page.
                    let outline = RGBColor(110, 110, 110).stroke_width(l.px(3.6));
                    root.draw(&PathElement::new(
                        vec![(x, yc), (x + sample_w, yc)],
                        outline,
                    ))?;
                    let inner = colours.contour.stroke_width(l.px(1.6));
                    root.draw(&PathElement::new(vec![(x, yc), (x + sample_w, yc)], inner))?;
                }
                Sample::Path => {
                    let st = colours.path.stroke_width(l.px(2.2));
                    root.draw(&PathElement::new(vec![(x, yc), (x + sample_w, yc)], st))?;
                }
                Sample::Odometry => {
                    let st = colours.odometry.stroke_width(l.px(1.6));
                    root.draw(&PathElement::new(vec![(x, yc), (x + sample_w, yc)], st))?;
                }
                Sample::Truth => {
                    let st = colours.truth.stroke_width(l.px(1.2));
                    root.draw(&PathElement::new(vec![(x, yc), (x + sample_w, yc)], st))?;
                }
                Sample::TrueTree => {
                    let c = (x + sample_w / 2, yc);
                    let r = l.px(5.5) as i32 + 2;
                    root.draw(&Circle::new(c, r, BLACK.stroke_width(l.px(1.4))))?;
                }
                Sample::Tree => {
                    let c = (x + sample_w / 2, yc);
                    let r = l.px(5.5) as i32;
                    root.draw(&Circle::new(c, r, colours.tree.filled()))?;
                    let st = colours.tree_outline.stroke_width(l.px(1.2));
                    root.draw(&Circle::new(c, r, st))?;
                }
            }
            let text_x = x + sample_w + l.px(8.0) as i32;
            root.draw(&Text::new(label.clone(), (text_x, yc), style.clone()))?;
            x += l.legend_entry_px(label) as i32 + gap;
        }
    }
    Ok(())
}

/// The scale bar: a round length of about a fifth of the window, below the map's lower-left
/// corner (under the x axis's labels), with its length written beside it. It sits outside
/// the plotting area so that it hides no data, trees or paths.
fn draw_scale_bar(
    root: &DrawingArea<BitMapBackend<'_>, Shift>,
    l: &Layout,
    view: &Rect,
) -> DrawResult<()> {
    let (left, top, pw, ph) = l.plot;
    let m_per_px = view.width() / f64::from(pw);
    let length_m = nice_floor(view.width() / 5.0);
    let bar_px = (length_m / m_per_px).round() as i32;
    let thick = l.px(6.0) as i32;
    let x = left as i32;
    // Vertically centred in the strip below the axis labels.
    let y = (top + ph + l.x_label_px + l.scale_px / 2) as i32 + thick / 2;
    let label = format!("{} m", format_number(length_m));
    let style = l.font(18.0).pos(Pos::new(HPos::Left, VPos::Center));
    root.draw(&Rectangle::new(
        [(x, y - thick), (x + bar_px, y)],
        BLACK.filled(),
    ))?;
    root.draw(&Text::new(
        label,
        (x + bar_px + l.px(8.0) as i32, y - thick / 2),
        style,
    ))?;
    Ok(())
}

/// The colour bar right of the map: the colour map from 0 (bottom) to `vmax` (top), ticks in
/// value units, and its label rotated along it.
fn draw_colour_bar(
    root: &DrawingArea<BitMapBackend<'_>, Shift>,
    l: &Layout,
    options: &PlotOptions,
    vmax: f64,
) -> DrawResult<()> {
    let (_, top, _, ph) = l.plot;
    let (bx, bw) = l.bar;
    let area = root
        .clone()
        .shrink((bx, top), (bw + l.bar_label_px, ph + l.px(2.0)));
    let mut bar = ChartBuilder::on(&area)
        .margin(0)
        .margin_bottom(l.px(2.0))
        .right_y_label_area_size(l.bar_label_px)
        .build_cartesian_2d(0.0..1.0, 0.0..vmax)?;
    let (xr, yr) = bar.plotting_area().get_pixel_range();
    let rows = (yr.end - yr.start).max(1);
    for py in yr.clone() {
        let v = 1.0 - (f64::from(py - yr.start) + 0.5) / f64::from(rows);
        let [r, g, b] = options.colormap.rgb(v);
        root.draw(&PathElement::new(
            vec![(xr.start, py), (xr.end - 1, py)],
            RGBColor(r, g, b),
        ))?;
    }
    let n = ((f64::from(ph) / (60.0 * l.s)).round() as usize).clamp(4, 8);
    let fmt = tick_formatter(0.0, vmax, n);
    bar.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_labels(n)
        .y_label_formatter(&fmt)
        .label_style(l.font(17.0))
        .axis_desc_style(l.font(19.0))
        .y_desc(match l.clipped_peak {
            Some(peak) => format!(
                "{} (top colour: {} and above; peak {})",
                options.value_label,
                format_levels(&[vmax]),
                format_levels(&[peak])
            ),
            None => options.value_label.clone(),
        })
        .set_all_tick_mark_size(l.px(5.0))
        .axis_style(BLACK.stroke_width(l.px(1.0)))
        .draw()?;
    let frame = [
        (xr.start, yr.start),
        (xr.end - 1, yr.start),
        (xr.end - 1, yr.end - 1),
        (xr.start, yr.end - 1),
        (xr.start, yr.start),
    ];
    root.draw(&PathElement::new(
        frame.to_vec(),
        BLACK.stroke_width(l.px(1.0)),
    ))?;
    Ok(())
}

/// The value of the cell containing world point `(x, y)`, if inside the grid.
fn cell_at(grid: &GridView<'_>, x: f64, y: f64) -> Option<f64> {
    let fi = ((x - grid.origin.x) / grid.resolution_m).floor();
    let fj = ((y - grid.origin.y) / grid.resolution_m).floor();
    if !(fi >= 0.0 && fj >= 0.0 && fi < grid.width as f64 && fj < grid.height as f64) {
        return None;
    }
    let (i, j) = (fi as usize, fj as usize);
    grid.values.get(j * grid.width + i).copied()
}

/// The bilinear interpolation of the four cell centres around world point `(x, y)`, if inside
/// the grid; within half a cell of the border the nearest centres' values are extended.
fn bilinear_at(grid: &GridView<'_>, x: f64, y: f64) -> Option<f64> {
    cell_at(grid, x, y)?;
    let u = ((x - grid.origin.x) / grid.resolution_m - 0.5).clamp(0.0, (grid.width - 1) as f64);
    let v = ((y - grid.origin.y) / grid.resolution_m - 0.5).clamp(0.0, (grid.height - 1) as f64);
    let (i0, j0) = (u.floor() as usize, v.floor() as usize);
    let (i1, j1) = ((i0 + 1).min(grid.width - 1), (j0 + 1).min(grid.height - 1));
    let (fu, fv) = (u - i0 as f64, v - j0 as f64);
    let at = |i: usize, j: usize| grid.values[j * grid.width + i];
    let bottom = at(i0, j0) * (1.0 - fu) + at(i1, j0) * fu;
    let top = at(i0, j1) * (1.0 - fu) + at(i1, j1) * fu;
    Some(bottom * (1.0 - fv) + top * fv)
}

/// The largest finite value among the cells whose centres lie in `view` (0 if none).
fn max_in_view(grid: &GridView<'_>, view: &Rect) -> f64 {
    let mut m = 0.0f64;
    for j in 0..grid.height {
        for i in 0..grid.width {
            let v = grid.values[j * grid.width + i];
            if v.is_finite() && v > m && view.contains(grid.cell_centre(i, j)) {
                m = v;
            }
        }
    }
    m
}

/// The part of segment `a`-`b` inside `r` (Liang-Barsky), if any.
fn clip_segment(a: Point2, b: Point2, r: &Rect) -> Option<(Point2, Point2)> {
    let (dx, dy) = (b.x - a.x, b.y - a.y);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-dx, a.x - r.min().x),
        (dx, r.max().x - a.x),
        (-dy, a.y - r.min().y),
        (dy, r.max().y - a.y),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let t = q / p;
            if p < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
        }
    }
    if t0.is_nan() || t1.is_nan() || t0 > t1 {
        return None;
    }
    let at = |t: f64| Point2::new(a.x + t * dx, a.y + t * dy);
    Some((at(t0), at(t1)))
}

/// The largest of 1, 2 or 5 times a power of ten not above `x` (`x > 0`).
fn nice_floor(x: f64) -> f64 {
    let e = 10f64.powf(x.log10().floor());
    let f = x / e;
    let m = if f >= 5.0 {
        5.0
    } else if f >= 2.0 {
        2.0
    } else {
        1.0
    };
    m * e
}

/// Tick labels for an axis from `lo` to `hi` with at most `n` labels: plotters' own key points
/// for that hint (steps of 1, 2 or 5 times a power of ten), printed with as many decimals as
/// their step needs, and no `-0`.
pub(crate) fn tick_formatter(lo: f64, hi: f64, n: usize) -> impl Fn(&f64) -> String {
    let points = RangedCoordf64::from(lo..hi).key_points(BoldPoints(n));
    let step = match points.as_slice() {
        [a, b, ..] => b - a,
        _ => (hi - lo).abs(),
    };
    let decimals = if step > 0.0 && step.is_finite() {
        (-(step.log10() + 1e-9).floor()).max(0.0) as usize
    } else {
        0
    };
    move |v: &f64| {
        let s = format!("{:.*}", decimals, v);
        if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
            s[1..].to_owned()
        } else {
            s
        }
    }
}

/// A number without trailing zeros (`0.5`, `2`, `10`).
fn format_number(x: f64) -> String {
    let s = format!("{x:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.to_owned()
}

/// Contour levels for the legend, with three significant digits.
fn format_levels(levels: &[f64]) -> String {
    let parts: Vec<String> = levels
        .iter()
        .map(|v| {
            if *v == 0.0 {
                "0".to_owned()
            } else {
                let d = (2.0 - v.abs().log10().floor()).max(0.0) as usize;
                format!("{:.*}", d, v)
            }
        })
        .collect();
    parts.join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_legend_lists_trees_only_when_one_is_in_the_window() {
        let options = PlotOptions {
            trees: vec![Point2::new(10.0, 10.0)],
            true_trees: vec![Point2::new(0.5, 0.5)],
            ..PlotOptions::default()
        };
        let view = Rect::new(Point2::new(0.0, 0.0), Point2::new(1.0, 1.0)).unwrap();
        let kinds: Vec<Sample> = legend_entries(&options, &view)
            .into_iter()
            .map(|e| e.0)
            .collect();
        assert_eq!(kinds, vec![Sample::TrueTree]);
        let all = Rect::new(Point2::new(0.0, 0.0), Point2::new(20.0, 20.0)).unwrap();
        assert_eq!(legend_entries(&options, &all).len(), 2);
    }

    #[test]
    fn nice_numbers_and_labels() {
        assert_eq!(nice_floor(7.3), 5.0);
        assert_eq!(nice_floor(0.31), 0.2);
        assert_eq!(nice_floor(100.0), 100.0);
        let f = tick_formatter(0.0, 40.0, 8); // steps of 5
        assert_eq!(f(&10.0), "10");
        assert_eq!(f(&-0.0001), "0");
        let f = tick_formatter(8.0, 17.0, 8); // steps of 2
        assert_eq!(f(&10.0), "10");
        let f = tick_formatter(0.0, 2.0, 8); // steps of 0.5
        assert_eq!(f(&0.5), "0.5");
        assert_eq!(format_number(0.5), "0.5");
        assert_eq!(format_number(20.0), "20");
        assert_eq!(format_levels(&[0.0123, 1.5]), "0.0123, 1.50");
    }

    #[test]
    fn segments_are_clipped_to_the_window() {
        let r = Rect::new(Point2::new(0.0, 0.0), Point2::new(1.0, 1.0)).unwrap();
        let (a, b) = clip_segment(Point2::new(-1.0, 0.5), Point2::new(2.0, 0.5), &r).unwrap();
        assert_eq!((a.x, b.x), (0.0, 1.0));
        assert!(clip_segment(Point2::new(-1.0, 2.0), Point2::new(2.0, 2.0), &r).is_none());
        assert!(clip_segment(Point2::new(2.0, -1.0), Point2::new(3.0, 5.0), &r).is_none());
    }
}
