//! Heat-map figures: orientation (north up), overlays, zoom, the PNG file, and bad options.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use grovemap::kde::{DensityGrid, GridSpec};
use grovemap::{Point2, Rect};
use grovemap_io::{
    Colormap, ContourLevels, PlotOptions, RgbImage, render_heatmap, render_heatmap_rgb,
};

/// A 40 x 20 grid (0.5 m cells from (10, -5)) that is 1 on the given cells, 0 elsewhere.
fn grid_with(hot: impl Fn(usize, usize) -> bool) -> DensityGrid {
    let (w, h) = (40, 20);
    DensityGrid::from_values(
        GridSpec::new(Point2::new(10.0, -5.0), 0.5, w, h).unwrap(),
        (0..w * h)
            .map(|k| if hot(k % w, k / w) { 1.0 } else { 0.0 })
            .collect(),
    )
    .unwrap()
}

fn pixel(img: &RgbImage, x: u32, y: u32) -> [u8; 3] {
    let k = 3 * (y as usize * img.width as usize + x as usize);
    [img.pixels[k], img.pixels[k + 1], img.pixels[k + 2]]
}

/// The mean position of the pixels of exactly `colour`, and how many there are.
fn centroid(img: &RgbImage, colour: [u8; 3]) -> (f64, f64, usize) {
    let (mut sx, mut sy, mut n) = (0.0, 0.0, 0);
    for y in 0..img.height {
        for x in 0..img.width {
            if pixel(img, x, y) == colour {
                sx += f64::from(x);
                sy += f64::from(y);
                n += 1;
            }
        }
    }
    (sx / n.max(1) as f64, sy / n.max(1) as f64, n)
}

fn white_red() -> PlotOptions {
    PlotOptions {
        colormap: Colormap::WhiteRed,
        width_px: 800,
        ..PlotOptions::default()
    }
}

#[test]
fn north_is_up_and_east_is_right() {
    let top = Colormap::WhiteRed.rgb(1.0);
    // The top-left quarter of the grid (high j = north, low i = west) is hot.
    let img = render_heatmap_rgb(&grid_with(|i, j| i < 10 && j >= 15), &white_red()).unwrap();
    let (cx, cy, n) = centroid(&img, top);
    // 10 x 5 cells; the map is about 560 px wide for 20 m, so a cell is ~14 px: ~50 * 196 px,
    // plus the colour bar's top rows.
    assert!(n > 5000, "{n} hot pixels");
    let (cx_nw, cy_nw) = (cx, cy);
    // Now the bottom-right quarter.
    let img = render_heatmap_rgb(&grid_with(|i, j| i >= 30 && j < 5), &white_red()).unwrap();
    let (cx_se, cy_se, _) = centroid(&img, top);
    assert!(cx_se > cx_nw + 100.0, "east is right: {cx_nw} -> {cx_se}");
    assert!(cy_se > cy_nw + 50.0, "north is up: {cy_nw} -> {cy_se}");
}

#[test]
fn the_figure_keeps_metres_square_and_the_requested_width() {
    let img = render_heatmap_rgb(&grid_with(|_, _| false), &white_red()).unwrap();
    assert_eq!(img.width, 800);
    assert_eq!(img.pixels.len(), 3 * 800 * img.height as usize);
    // A 20 m x 10 m grid: the figure is wider than high.
    assert!(img.height < img.width, "{} x {}", img.width, img.height);
    // Same input, same pixels.
    let again = render_heatmap_rgb(&grid_with(|_, _| false), &white_red()).unwrap();
    assert_eq!(img, again);
}

#[test]
fn overlays_contours_and_zoom_are_drawn() {
    let grid = grid_with(|i, j| (15..25).contains(&i) && (5..15).contains(&j));
    let options = PlotOptions {
        title: "Overlays".to_owned(),
        trees: vec![Point2::new(14.0, 0.0), Point2::new(22.0, 0.0)],
        trajectory: vec![Point2::new(11.0, -4.0), Point2::new(29.0, 4.0)],
        contours: Some(ContourLevels::FractionsOfMax(vec![0.5])),
        ..white_red()
    };
    let img = render_heatmap_rgb(&grid, &options).unwrap();
    let (_, _, green) = centroid(&img, [30, 150, 50]);
    let (_, _, blue) = centroid(&img, [31, 90, 200]);
    let (_, _, dark) = centroid(&img, [40, 40, 40]);
    assert!(
        green > 40,
        "tree discs (two and the legend sample): {green}"
    );
    assert!(blue > 200, "trajectory: {blue}");
    assert!(dark > 200, "contour lines: {dark}");

    // A zoom window half outside the grid shows light grey there.
    let zoom = Rect::new(Point2::new(25.0, 0.0), Point2::new(35.0, 10.0)).unwrap();
    let img = render_heatmap_rgb(
        &grid,
        &PlotOptions {
            zoom: Some(zoom),
            smooth: true,
            ..white_red()
        },
    )
    .unwrap();
    let (_, _, grey) = centroid(&img, [225, 225, 225]);
    assert!(grey > 10_000, "outside the grid: {grey}");
}

#[test]
fn the_png_file_has_the_rendered_size() {
    let dir = std::env::temp_dir().join(format!("grovemap-plot-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("map.png");
    let options = PlotOptions {
        title: "A title".to_owned(),
        ..white_red()
    };
    let grid = grid_with(|i, j| i == j);
    render_heatmap(&path, &grid, &options).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    assert_eq!(&bytes[12..16], b"IHDR");
    let w = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
    let h = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
    let img = render_heatmap_rgb(&grid, &options).unwrap();
    assert_eq!((w, h), (img.width, img.height));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_options_are_errors() {
    let grid = grid_with(|_, _| false);
    let narrow = PlotOptions {
        width_px: 100,
        ..white_red()
    };
    assert!(render_heatmap_rgb(&grid, &narrow).is_err());
    let flat = Rect::new(Point2::new(0.0, 0.0), Point2::new(5.0, 0.0)).unwrap();
    let zoom = PlotOptions {
        zoom: Some(flat),
        ..white_red()
    };
    assert!(render_heatmap_rgb(&grid, &zoom).is_err());
    let vmax = PlotOptions {
        vmax: Some(-1.0),
        ..white_red()
    };
    assert!(render_heatmap_rgb(&grid, &vmax).is_err());
    // A grid with missing values cannot be built at all.
    assert!(DensityGrid::from_values(*grid.spec(), grid.values()[..7].to_vec()).is_err());
    // A very tall, thin window is limited in height but still renders.
    let tall = Rect::new(Point2::new(10.0, -5.0), Point2::new(10.5, 5.0)).unwrap();
    let img = render_heatmap_rgb(
        &grid,
        &PlotOptions {
            zoom: Some(tall),
            ..white_red()
        },
    )
    .unwrap();
    assert!(img.height < 2 * img.width);
}

/// Issue 17: the scale bar used to sit on a white box inside the map's lower-left corner,
/// hiding trees and data there. It now sits below the axes: a map that is hot everywhere
/// shows the hot colour right into its lower-left corner.
#[test]
fn issue_17_the_scale_bar_hides_no_data() {
    let top = Colormap::WhiteRed.rgb(1.0);
    let img = render_heatmap_rgb(&grid_with(|_, _| true), &white_red()).unwrap();
    // The map's rows and columns: the hot pixels of the column a quarter of the way across
    // (left of the colour bar), and of the row half-way down.
    let col = img.width / 4;
    let rows: Vec<u32> = (0..img.height)
        .filter(|&y| pixel(&img, col, y) == top)
        .collect();
    let (y_top, y_bottom) = (rows[0], *rows.last().unwrap());
    assert_eq!(
        rows.len() as u32,
        y_bottom - y_top + 1,
        "the column is hot throughout"
    );
    let row = (y_top + y_bottom) / 2;
    let x_left = (0..img.width)
        .find(|&x| pixel(&img, x, row) == top)
        .unwrap();
    // The lower-left 150 x 60 pixels of the map (inside its 1.5 px frame) are all hot.
    for y in y_bottom - 60..=y_bottom {
        for x in x_left..x_left + 150 {
            assert_eq!(
                pixel(&img, x, y),
                top,
                "pixel ({x}, {y}) of the map is covered"
            );
        }
    }
    // And the scale bar is drawn: black pixels below the map, under its left end.
    let below = (y_bottom + 1..img.height)
        .flat_map(|y| (x_left..x_left + 150).map(move |x| (x, y)))
        .filter(|&(x, y)| pixel(&img, x, y) == [0, 0, 0])
        .count();
    assert!(below > 100, "{below} black pixels below the map");
}

#[test]
fn a_true_trajectory_is_a_black_line_with_its_legend_entry() {
    let grid = grid_with(|_, _| false);
    let base = white_red();
    let without = render_heatmap_rgb(&grid, &base).unwrap();
    // A horizontal line across the map at y = 0 (the grid spans y -5 .. 5).
    let truth = vec![Point2::new(11.0, 0.0), Point2::new(29.0, 0.0)];
    let with = render_heatmap_rgb(
        &grid,
        &PlotOptions {
            truth: truth.clone(),
            ..base.clone()
        },
    )
    .unwrap();
    let black = |img: &RgbImage| centroid(img, [0, 0, 0]);
    let (_, _, n0) = black(&without);
    let (_, _, n1) = black(&with);
    // The line: about 18 m at ~28 px/m, 1-2 px thick, plus the legend's sample and label (a
    // legend row below the map: the figure grows); the axes and text are black in both.
    assert!(n1 > n0 + 300, "{n0} black pixels without, {n1} with");
    assert!(with.height > without.height, "a legend row for the line");
    // The legend names it, by default and with a label.
    let labelled = render_heatmap_rgb(
        &grid,
        &PlotOptions {
            truth,
            truth_label: "ground truth (motion capture)".into(),
            ..base
        },
    )
    .unwrap();
    assert_ne!(labelled.pixels, with.pixels, "the label is drawn");
}
