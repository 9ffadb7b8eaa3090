//! The writers' view of a density grid, and its bare PNG heat map.

use std::path::Path;

use grovemap::kde::DensityGrid;
use grovemap::{Point2, Rect};

use crate::colormap::viridis;
use crate::error::{Error, Result};

/// A borrowed, flattened view of a [`DensityGrid`] for the writers: cell `(i, j)` is centred at
/// `origin + ((i + 0.5) res, (j + 0.5) res)`; `values[j * width + i]`, row 0 at the bottom.
#[derive(Debug, Clone, Copy)]
pub(crate) struct GridView<'a> {
    /// The grid's lower-left corner, world frame, metres.
    pub(crate) origin: Point2,
    /// Cell side, metres.
    pub(crate) resolution_m: f64,
    /// Cells along x.
    pub(crate) width: usize,
    /// Cells along y.
    pub(crate) height: usize,
    /// Densities, 1/m^2, row-major from the bottom row.
    pub(crate) values: &'a [f64],
}

impl<'a> GridView<'a> {
    /// The view of `grid`.
    pub(crate) fn of(grid: &'a DensityGrid) -> Self {
        let spec = grid.spec();
        Self {
            origin: spec.origin(),
            resolution_m: spec.resolution_m(),
            width: spec.width(),
            height: spec.height(),
            values: grid.values(),
        }
    }

    /// The largest value (0 for an empty grid or one without positive values; NaN is skipped).
    pub(crate) fn max(&self) -> f64 {
        self.values.iter().copied().fold(0.0, f64::max)
    }

    /// The world position of the centre of cell `(i, j)`:
    /// `origin + ((i + 0.5) res, (j + 0.5) res)`, metres.
    pub(crate) fn cell_centre(&self, i: usize, j: usize) -> Point2 {
        Point2::new(
            self.origin.x + (i as f64 + 0.5) * self.resolution_m,
            self.origin.y + (j as f64 + 0.5) * self.resolution_m,
        )
    }

    /// The rectangle the grid covers, `origin` to `origin + (width, height) res`, metres
    /// (`None` if a corner is not finite).
    pub(crate) fn extent(&self) -> Option<Rect> {
        Rect::new(
            self.origin,
            Point2::new(
                self.origin.x + self.width as f64 * self.resolution_m,
                self.origin.y + self.height as f64 * self.resolution_m,
            ),
        )
    }

    /// Checks the invariants writers rely on: at least one cell, `values.len() == width *
    /// height`, a positive finite resolution and a finite origin. `what` names the output in
    /// the error.
    pub(crate) fn check(&self, what: &'static str) -> Result<()> {
        let (w, h) = (self.width, self.height);
        let message = if w == 0 || h == 0 {
            format!("the grid has {w} x {h} cells")
        } else if w.checked_mul(h) != Some(self.values.len()) {
            format!("{} values for {w} x {h} cells", self.values.len())
        } else if !(self.resolution_m.is_finite() && self.resolution_m > 0.0) {
            format!(
                "resolution {} m is not a positive number",
                self.resolution_m
            )
        } else if !(self.origin.x.is_finite() && self.origin.y.is_finite()) {
            format!(
                "origin ({}, {}) is not finite",
                self.origin.x, self.origin.y
            )
        } else {
            return Ok(());
        };
        Err(Error::Invalid { what, message })
    }
}

/// Writes the grid as an RGB PNG heat map (viridis, linear from 0 to the grid's maximum, north
/// up), atomically: one pixel per cell, nothing else. For a figure with axes see
/// [`render_heatmap`](crate::render_heatmap).
pub fn write_heatmap_png(path: &Path, grid: &DensityGrid) -> Result<()> {
    let grid = GridView::of(grid);
    grid.check("heat map")?;
    let (w, h) = (grid.width, grid.height);
    let max = grid.max();
    let scale = if max > 0.0 { 1.0 / max } else { 0.0 };
    let mut pixels = Vec::with_capacity(w * h * 3);
    for j in (0..h).rev() {
        for i in 0..w {
            pixels.extend_from_slice(&viridis(grid.values[j * w + i] * scale));
        }
    }
    let (wu, hu) = (
        u32::try_from(w).map_err(|_| too_big(w))?,
        u32::try_from(h).map_err(|_| too_big(h))?,
    );
    write_png_rgb(path, wu, hu, &pixels)
}

/// Writes `3 * width * height` bytes of 8-bit RGB (rows top to bottom) as a PNG, atomically.
pub(crate) fn write_png_rgb(path: &Path, width: u32, height: u32, pixels: &[u8]) -> Result<()> {
    let png_err = |e: png::EncodingError| std::io::Error::other(e.to_string());
    crate::write_atomic(path, |out| {
        let mut enc = png::Encoder::new(out, width, height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut writer = enc.write_header().map_err(png_err)?;
        writer.write_image_data(pixels).map_err(png_err)?;
        writer.finish().map_err(png_err)
    })
}

fn too_big(n: usize) -> Error {
    Error::Invalid {
        what: "heat map",
        message: format!("{n} pixels is too large for PNG"),
    }
}
