//! A bare PNG of trajectories and points (no axes, no text): a stop-gap until the plotting
//! module lands.

use std::path::Path;

use grovemap::Point2;

use crate::error::{Error, Result};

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

/// Draws the layers, in order, on a white RGB canvas that covers all their points plus a 10 m
/// margin at `px_per_m` pixels per metre (north up, equal scales), and writes it as a PNG,
/// atomically. Non-finite points are skipped.
///
/// Errors: [`Error::Invalid`] if there is no finite point or the picture would exceed
/// 8000 pixels on a side; [`Error::Io`] and [`Error::Png`] from writing.
pub fn write_tracks_png(path: &Path, layers: &[TrackLayer<'_>], px_per_m: f64) -> Result<()> {
    let finite = |p: &&Point2| p.x.is_finite() && p.y.is_finite();
    let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for p in layers.iter().flat_map(|l| l.points().iter()).filter(finite) {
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
    if w > 8000 || h > 8000 {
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
    for layer in layers {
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
    let png_err = |e: png::EncodingError| std::io::Error::other(e.to_string());
    crate::write_atomic(path, |out| {
        let mut enc = png::Encoder::new(out, w as u32, h as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut writer = enc.write_header().map_err(png_err)?;
        writer.write_image_data(&pixels).map_err(png_err)?;
        writer.finish().map_err(png_err)
    })
}
