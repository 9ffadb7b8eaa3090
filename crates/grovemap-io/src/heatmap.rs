//! A bare PNG heat map of a density grid.

use std::path::Path;

use grovemap::kde::DensityGrid;

use crate::colormap::viridis;
use crate::error::{Error, Result};

/// Writes the grid as an RGB PNG heat map (viridis, linear from 0 to the grid's maximum, north
/// up), atomically.
pub fn write_heatmap_png(path: &Path, grid: &DensityGrid) -> Result<()> {
    let (w, h) = (grid.spec().width(), grid.spec().height());
    let values = grid.values();
    let max = grid.max();
    let scale = if max > 0.0 { 1.0 / max } else { 0.0 };
    let mut pixels = Vec::with_capacity(w * h * 3);
    for j in (0..h).rev() {
        for i in 0..w {
            pixels.extend_from_slice(&viridis(values[j * w + i] * scale));
        }
    }
    let png_err = |e: png::EncodingError| std::io::Error::other(e.to_string());
    let (wu, hu) = (
        u32::try_from(w).map_err(|_| too_big(w))?,
        u32::try_from(h).map_err(|_| too_big(h))?,
    );
    crate::write_atomic(path, |out| {
        let mut enc = png::Encoder::new(out, wu, hu);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut writer = enc.write_header().map_err(png_err)?;
        writer.write_image_data(&pixels).map_err(png_err)?;
        writer.finish().map_err(png_err)
    })
}

fn too_big(n: usize) -> Error {
    Error::Invalid {
        what: "heat map",
        message: format!("{n} pixels is too large for PNG"),
    }
}
