//! A density grid as files other tools read: long-form CSV and NumPy `.npy`.

use std::io::Write as _;
use std::path::Path;

use crate::error::Result;
use grovemap::kde::DensityGrid;

use crate::heatmap::GridView;

/// Writes the grid as CSV, atomically: a header line `x_m,y_m,density`, then one line per cell
/// with the cell centre's world coordinates (metres) and its value (density, 1/m^2, or whatever
/// the grid holds), bottom row first and x increasing within a row (the order of
/// [`DensityGrid::values`]). Numbers are printed in Rust's shortest round-trip form, so reading
/// them back gives the same `f64` bits.
///
/// This long form loads directly as a table (`pandas.read_csv`, R's `read.csv`) without knowing
/// the grid's geometry; `width * height + 1` lines.
///
/// Errors: a grid whose `values` do not hold `width * height` entries; a failed write.
pub fn write_grid_csv(path: &Path, grid: &DensityGrid) -> Result<()> {
    write_grid_csv_column(path, grid, "density")
}

/// [`write_grid_csv`] with `column` as the third column's name (e.g. `presence` for a grid
/// that is not a density): the header is `x_m,y_m,COLUMN`. NaN values (unknown cells of a
/// presence grid) are written `NaN`, which `pandas.read_csv` and R's `read.csv` read as NaN.
///
/// Errors: `column` empty or holding a comma, quote or line break; a grid whose `values` do
/// not hold `width * height` entries; a failed write.
pub fn write_grid_csv_column(path: &Path, grid: &DensityGrid, column: &str) -> Result<()> {
    if column.is_empty() || column.contains([',', '"', '\n', '\r']) {
        return Err(crate::Error::Invalid {
            what: "grid CSV",
            message: format!("{column:?} is not a plain column name"),
        });
    }
    let grid = GridView::of(grid);
    grid.check("grid CSV")?;
    crate::write_atomic(path, |w| {
        writeln!(w, "x_m,y_m,{column}")?;
        for j in 0..grid.height {
            for i in 0..grid.width {
                let c = grid.cell_centre(i, j);
                writeln!(w, "{},{},{}", c.x, c.y, grid.values[j * grid.width + i])?;
            }
        }
        Ok(())
    })
}

/// Writes the grid's values as a NumPy `.npy` file (format version 1.0), atomically: dtype
/// `'<f8'` (little-endian `f64`), C order, shape `(height, width)`, so `a[j, i]` is cell
/// `(i, j)` and **row 0 is the bottom row** (south). Display it north up with
/// `matplotlib.pyplot.imshow(a, origin="lower")` or flip it with `numpy.flipud(a)`.
/// The geometry (origin, resolution) is not stored; keep it beside the file.
///
/// Layout (NumPy's `format.rst`): the magic `\x93NUMPY`, the version bytes `1, 0`, a
/// little-endian `u16` header length, the header
/// `{'descr': '<f8', 'fortran_order': False, 'shape': (H, W), }` padded with spaces and ended
/// by `\n` so that the data start at a multiple of 64 bytes, then the `8 * H * W` data bytes.
///
/// Errors: a grid whose `values` do not hold `width * height` entries; a failed write.
pub fn write_grid_npy(path: &Path, grid: &DensityGrid) -> Result<()> {
    let grid = GridView::of(grid);
    grid.check("grid .npy")?;
    let header = npy_header(grid.height, grid.width);
    crate::write_atomic(path, |w| {
        w.write_all(&header)?;
        for v in grid.values {
            w.write_all(&v.to_le_bytes())?;
        }
        Ok(())
    })
}

/// The `.npy` version 1.0 preamble (magic, version, header length, padded header dict) for a
/// C-order little-endian `f64` array of shape `(rows, cols)`; its length is a multiple of 64.
fn npy_header(rows: usize, cols: usize) -> Vec<u8> {
    const ALIGN: usize = 64;
    const PREFIX: usize = 10; // magic (6) + version (2) + header length (2)
    let dict = format!("{{'descr': '<f8', 'fortran_order': False, 'shape': ({rows}, {cols}), }}");
    // Pad with spaces so that PREFIX + dict + padding + '\n' is a multiple of ALIGN.
    let unpadded = PREFIX + dict.len() + 1;
    let padding = (ALIGN - unpadded % ALIGN) % ALIGN;
    let header_len = dict.len() + padding + 1;
    let mut out = Vec::with_capacity(PREFIX + header_len);
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    // A shape of two usize values keeps the dict far below 65535 bytes.
    out.extend_from_slice(&(header_len as u16).to_le_bytes());
    out.extend_from_slice(dict.as_bytes());
    out.resize(out.len() + padding, b' ');
    out.push(b'\n');
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn npy_header_is_byte_exact() {
        let h = npy_header(3, 4);
        let dict = b"{'descr': '<f8', 'fortran_order': False, 'shape': (3, 4), }";
        // 10 + 59 + 1 = 70 bytes, padded to the next multiple of 64.
        assert_eq!(dict.len(), 59);
        assert_eq!(h.len(), 128);
        assert_eq!(&h[..6], b"\x93NUMPY");
        assert_eq!(&h[6..8], &[1, 0]);
        assert_eq!(&h[8..10], &118u16.to_le_bytes());
        assert_eq!(&h[10..10 + dict.len()], dict);
        assert!(h[10 + dict.len()..127].iter().all(|&b| b == b' '));
        assert_eq!(h[127], b'\n');
        // A longer shape needs a second 64-byte block.
        let h = npy_header(123_456_789, 987_654_321);
        assert_eq!(h.len() % 64, 0);
        assert_eq!(u16::from_le_bytes([h[8], h[9]]) as usize, h.len() - 10);
        assert_eq!(h.last(), Some(&b'\n'));
    }
}
