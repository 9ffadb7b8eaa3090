//! A picture of trajectories and points at a fixed scale (pixels per metre), with axes in
//! metres, a title and a legend: for tracks too long for the heat-map figure's fixed width
//! (Victoria Park's 4 km at 3 px/m).

use std::path::Path;

use grovemap::Point2;
use plotters::prelude::*;

use crate::error::{Error, Result};
use crate::plot::FAMILY;

/// One layer of a track picture: a polyline or a set of dots in one colour.
#[derive(Debug, Clone, Copy)]
pub enum TrackLayer<'a> {
    /// Consecutive points joined by 1-pixel lines.
    Line(&'a [Point2], [u8; 3]),
    /// Each point drawn as a 3 x 3 pixel square.
    Dots(&'a [Point2], [u8; 3]),
}

impl TrackLayer<'_> {
    fn points(&self) -> &[Point2] {
        match self {
            TrackLayer::Line(p, _) | TrackLayer::Dots(p, _) => p,
        }
    }
}

/// Draws the layers, in order, on a white map that covers all their points plus a 10 m
/// margin at `px_per_m` pixels per metre (north up, equal scales), with axes in metres around
/// it, `title` above (none if empty) and a legend of the layers' labels below, and writes it
/// as a PNG, atomically. Non-finite points are skipped. Lines are 1 pixel wide and dots
/// 3 x 3 pixels, so long tracks stay legible at a few pixels per metre.
///
/// Errors: [`Error::Invalid`] if there is no finite point or the map would exceed
/// [`TRACKS_MAX_MAP_PX`] pixels on a side; [`Error::Io`] and [`Error::Png`] from writing.
pub fn write_tracks_png(
    path: &Path,
    title: &str,
    layers: &[(TrackLayer<'_>, &str)],
    px_per_m: f64,
) -> Result<()> {
    crate::plot::ensure_font()?;
    let finite = |p: &&Point2| p.x.is_finite() && p.y.is_finite();
    let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for p in layers
        .iter()
        .flat_map(|(l, _)| l.points().iter())
        .filter(finite)
    {
        x0 = x0.min(p.x);
        y0 = y0.min(p.y);
        x1 = x1.max(p.x);
        y1 = y1.max(p.y);
    }
    let invalid = |message: String| Error::Invalid {
        what: "track picture",
        message,
    };
    if x0 > x1 || !(px_per_m.is_finite() && px_per_m > 0.0) {
        return Err(invalid(format!(
            "no finite point to draw or a bad scale ({px_per_m} px/m)"
        )));
    }
    let margin = 10.0;
    let (x0, y0) = (x0 - margin, y0 - margin);
    let w = ((x1 + margin - x0) * px_per_m).ceil() as usize + 1;
    let h = ((y1 + margin - y0) * px_per_m).ceil() as usize + 1;
    if w > TRACKS_MAX_MAP_PX || h > TRACKS_MAX_MAP_PX {
        return Err(invalid(format!("{w} x {h} pixels is too large")));
    }
    let mut pixels = vec![255u8; w * h * 3];
    let to_px = |p: &Point2| {
        (
            ((p.x - x0) * px_per_m).round() as i64,
            (h as i64 - 1) - ((p.y - y0) * px_per_m).round() as i64,
        )
    };
    let mut put = |x: i64, y: i64, c: [u8; 3]| {
        if x >= 0 && y >= 0 && (x as usize) < w && (y as usize) < h {
            let i = (y as usize * w + x as usize) * 3;
            pixels[i..i + 3].copy_from_slice(&c);
        }
    };
    for (layer, _) in layers {
        match layer {
            TrackLayer::Line(pts, c) => {
                let mut prev: Option<(i64, i64)> = None;
                for p in pts.iter().filter(finite) {
                    let q = to_px(p);
                    if let Some(a) = prev {
                        // Bresenham.
                        let (mut x, mut y) = a;
                        let (dx, dy) = ((q.0 - x).abs(), -(q.1 - y).abs());
                        let (sx, sy) = ((q.0 - x).signum(), (q.1 - y).signum());
                        let mut err = dx + dy;
                        loop {
                            put(x, y, *c);
                            if (x, y) == q {
                                break;
                            }
                            let e2 = 2 * err;
                            if e2 >= dy {
                                err += dy;
                                x += sx;
                            }
                            if e2 <= dx {
                                err += dx;
                                y += sy;
                            }
                        }
                    }
                    prev = Some(q);
                }
            }
            TrackLayer::Dots(pts, c) => {
                for p in pts.iter().filter(finite) {
                    let (x, y) = to_px(p);
                    for (ox, oy) in (-1..=1).flat_map(|a| (-1..=1).map(move |b| (a, b))) {
                        put(x + ox, y + oy, *c);
                    }
                }
            }
        }
    }
    let (x1, y1) = (
        x0 + (w - 1) as f64 / px_per_m,
        y0 + (h - 1) as f64 / px_per_m,
    );
    let (canvas, cw, ch) = frame(&pixels, (w, h), (x0..x1, y0..y1), title, layers)
        .map_err(|e| invalid(format!("drawing: {e}")))?;
    crate::heatmap::write_png_rgb(path, cw, ch, &canvas)
}

/// The largest side of the map of [`write_tracks_png`], pixels: with its axes, title and a
/// legend of up to four rows the picture stays within 8000 pixels a side.
pub const TRACKS_MAX_MAP_PX: usize = 7750;

/// Pixels left of, right of, above (with and without a title) and below the map (the axes).
const LEFT_PX: u32 = 90;
const RIGHT_PX: u32 = 28;
const TOP_PX: (u32, u32) = (16, 48);
const BOTTOM_PX: u32 = 52;
/// Legend rows' height, the sample's length and the gap between entries, pixels.
const LEGEND_ROW_PX: u32 = 28;
const LEGEND_SAMPLE_PX: u32 = 26;
const LEGEND_GAP_PX: u32 = 22;
/// The narrowest picture, so that the axis labels and the legend fit a small map.
const MIN_WIDTH_PX: u32 = 480;
/// Blank pixels left of the axis title.
const PAD_PX: u32 = 12;

/// The map raster `map` (`w x h`, covering `range`) framed by axes in metres, the title and
/// the legend: the canvas and its size.
fn frame(
    map: &[u8],
    (w, h): (usize, usize),
    range: (std::ops::Range<f64>, std::ops::Range<f64>),
    title: &str,
    labels: &[(TrackLayer<'_>, &str)],
) -> std::result::Result<(Vec<u8>, u32, u32), String> {
    let (mw, mh) = (w as u32, h as u32);
    let width_of = |text: &str, size: f64| {
        (FAMILY, size)
            .into_font()
            .box_size(text)
            .map_or(9 * text.len() as u32, |(tw, _)| tw)
    };
    // Each legend label's width, measured once for the layout and the drawing.
    let label_px: Vec<u32> = labels.iter().map(|(_, l)| width_of(l, 16.0)).collect();
    // Wide enough for the title and for the widest legend entry; the map centred in it.
    let widest_entry = label_px
        .iter()
        .map(|t| LEGEND_SAMPLE_PX + 8 + t)
        .max()
        .unwrap_or(0);
    let needed = MIN_WIDTH_PX
        .max(width_of(title, 24.0) + 40)
        .max(widest_entry + 40);
    let extra = needed.saturating_sub(PAD_PX + LEFT_PX + mw + RIGHT_PX);
    let left = PAD_PX + extra / 2;
    let cw = left + LEFT_PX + mw + RIGHT_PX + (extra - extra / 2);
    let top = if title.is_empty() { TOP_PX.0 } else { TOP_PX.1 };
    // Legend entries laid out greedily in rows across the picture.
    let mut rows: Vec<Vec<usize>> = Vec::new();
    let mut used = u32::MAX;
    for (k, text) in label_px.iter().enumerate() {
        let entry = LEGEND_SAMPLE_PX + 8 + text;
        if rows.is_empty() || used + LEGEND_GAP_PX + entry > cw - 24 {
            rows.push(vec![k]);
            used = entry;
        } else {
            used += LEGEND_GAP_PX + entry;
            if let Some(r) = rows.last_mut() {
                r.push(k);
            }
        }
    }
    let legend_h = LEGEND_ROW_PX * rows.len() as u32 + if rows.is_empty() { 0 } else { 8 };
    let ch = top + mh + BOTTOM_PX + legend_h;
    let mut canvas = vec![255u8; 3 * cw as usize * ch as usize];
    let e = |e: DrawingAreaErrorKind<_>| e.to_string();
    {
        let root = BitMapBackend::with_buffer(&mut canvas, (cw, ch)).into_drawing_area();
        if !title.is_empty() {
            let style =
                (FAMILY, 24)
                    .into_font()
                    .color(&BLACK)
                    .pos(plotters::style::text_anchor::Pos::new(
                        plotters::style::text_anchor::HPos::Center,
                        plotters::style::text_anchor::VPos::Center,
                    ));
            root.draw(&Text::new(
                title,
                ((cw / 2) as i32, (top / 2) as i32),
                style,
            ))
            .map_err(e)?;
        }
        // The chart's plotting area is exactly the map's pixels.
        let area = root
            .clone()
            .shrink((left, top), (LEFT_PX + mw + RIGHT_PX, mh + BOTTOM_PX));
        // About one tick label per 90 pixels across and 45 up, printed with the decimals
        // their step needs.
        let (nx, ny) = (
            (mw as usize / 90).clamp(2, 10),
            (mh as usize / 45).clamp(2, 10),
        );
        let (fx, fy) = (
            crate::plot::tick_formatter(range.0.start, range.0.end, nx),
            crate::plot::tick_formatter(range.1.start, range.1.end, ny),
        );
        let mut chart = ChartBuilder::on(&area)
            .x_label_area_size(BOTTOM_PX)
            .y_label_area_size(LEFT_PX)
            .margin_right(RIGHT_PX)
            .build_cartesian_2d(range.0, range.1)
            .map_err(e)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_labels(nx)
            .y_labels(ny)
            .x_label_formatter(&fx)
            .y_label_formatter(&fy)
            .x_desc("x (m)")
            .y_desc("y (m)")
            .label_style((FAMILY, 15))
            .axis_desc_style((FAMILY, 17))
            .draw()
            .map_err(e)?;
        root.present().map_err(e)?;
    }
    // The map raster into its place; then its frame.
    for row in 0..mh as usize {
        let src = &map[row * 3 * w..(row + 1) * 3 * w];
        let at = ((top as usize + row) * cw as usize + (left + LEFT_PX) as usize) * 3;
        canvas[at..at + src.len()].copy_from_slice(src);
    }
    {
        let root = BitMapBackend::with_buffer(&mut canvas, (cw, ch)).into_drawing_area();
        let (l, t) = ((left + LEFT_PX) as i32, top as i32);
        let (r, b) = (l + mw as i32 - 1, t + mh as i32 - 1);
        root.draw(&PathElement::new(
            vec![(l, t), (r, t), (r, b), (l, b), (l, t)],
            BLACK.stroke_width(1),
        ))
        .map_err(e)?;
        for (i, row) in rows.iter().enumerate() {
            let y =
                (top + mh + BOTTOM_PX + 4 + LEGEND_ROW_PX * i as u32 + LEGEND_ROW_PX / 2) as i32;
            let mut x = 16i32;
            for &k in row {
                let (layer, label) = &labels[k];
                match layer {
                    TrackLayer::Line(_, c) => root
                        .draw(&PathElement::new(
                            vec![(x, y), (x + LEGEND_SAMPLE_PX as i32, y)],
                            RGBColor(c[0], c[1], c[2]).stroke_width(2),
                        ))
                        .map_err(e)?,
                    TrackLayer::Dots(_, c) => {
                        let cx = x + LEGEND_SAMPLE_PX as i32 / 2;
                        root.draw(&Rectangle::new(
                            [(cx - 2, y - 2), (cx + 2, y + 2)],
                            RGBColor(c[0], c[1], c[2]).filled(),
                        ))
                        .map_err(e)?;
                    }
                }
                let style = (FAMILY, 16).into_font().color(&BLACK).pos(
                    plotters::style::text_anchor::Pos::new(
                        plotters::style::text_anchor::HPos::Left,
                        plotters::style::text_anchor::VPos::Center,
                    ),
                );
                x += LEGEND_SAMPLE_PX as i32 + 8;
                root.draw(&Text::new(*label, (x, y), style)).map_err(e)?;
                x += (label_px[k] + LEGEND_GAP_PX) as i32;
            }
        }
        root.present().map_err(e)?;
    }
    Ok((canvas, cw, ch))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_map_keeps_its_scale_inside_axes_a_title_and_a_legend() {
        let dir = std::env::temp_dir().join(format!("grovemap-tracks-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("t.png");
        // A 100 m line along y = 0 and a dot at (50, 20), at 4 px/m: the map is the points
        // plus 10 m each side, (120 x 40 m) * 4 + 1 pixels.
        let line = [Point2::new(0.0, 0.0), Point2::new(100.0, 0.0)];
        let dot = [Point2::new(50.0, 20.0), Point2::new(f64::NAN, 0.0)];
        let layers = [
            (TrackLayer::Line(&line, [220, 40, 40]), "a line"),
            (TrackLayer::Dots(&dot, [20, 140, 40]), "a dot"),
        ];
        write_tracks_png(&path, "a title", &layers, 4.0).unwrap();
        let decoder =
            png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&path).unwrap()));
        let mut reader = decoder.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        let (mw, mh) = (120 * 4 + 1, 40 * 4 + 1);
        assert_eq!(info.width, PAD_PX + LEFT_PX + mw + RIGHT_PX);
        assert_eq!(info.height, TOP_PX.1 + mh + BOTTOM_PX + LEGEND_ROW_PX + 8);
        let px = |x: u32, y: u32| {
            let i = (y * info.width + x) as usize * 3;
            [buf[i], buf[i + 1], buf[i + 2]]
        };
        // World (x, y) at map pixel ((x + 10) * 4, (30 - y) * 4), offset by the frame.
        let at = |x: f64, y: f64| {
            (
                PAD_PX + LEFT_PX + ((x + 10.0) * 4.0) as u32,
                TOP_PX.1 + ((30.0 - y) * 4.0) as u32,
            )
        };
        let (lx, ly) = at(30.0, 0.0);
        assert_eq!(px(lx, ly), [220, 40, 40]);
        let (dx, dy) = at(50.0, 20.0);
        assert_eq!(px(dx, dy), [20, 140, 40]);
        assert_eq!(px(at(30.0, 10.0).0, at(30.0, 10.0).1), [255, 255, 255]);
        // Dark pixels (text) in the title band, the tick labels left of the map and the legend.
        let dark_in = |x0: u32, x1: u32, y0: u32, y1: u32| {
            (y0..y1).any(|y| (x0..x1).any(|x| px(x, y).iter().all(|&c| c < 100)))
        };
        assert!(dark_in(0, info.width, 0, TOP_PX.1 - 4));
        assert!(dark_in(0, PAD_PX + LEFT_PX - 8, TOP_PX.1, TOP_PX.1 + mh));
        assert!(dark_in(
            0,
            info.width,
            info.height - LEGEND_ROW_PX,
            info.height
        ));
        std::fs::remove_dir_all(&dir).unwrap();
        // Errors: nothing finite, a picture too large.
        let nan = [Point2::new(f64::NAN, 0.0)];
        assert!(
            write_tracks_png(&path, "", &[(TrackLayer::Line(&nan, [0; 3]), "x")], 1.0).is_err()
        );
        assert!(
            write_tracks_png(&path, "", &[(TrackLayer::Line(&line, [0; 3]), "x")], 100.0).is_err()
        );
    }
}
