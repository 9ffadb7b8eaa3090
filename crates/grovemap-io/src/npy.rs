//! Plain `f64` arrays as NumPy `.npy` files (format versions 1.0 to 3.0 read, 1.0 written):
//! the exchange format of the benchmark harness (`tools/bench/`), whose point sets, query
//! points and results numpy writes with `numpy.save` and reads with `numpy.load`.

use std::io::Write as _;
use std::path::Path;

use crate::error::{Error, Result};

/// An n-dimensional array of `f64` in C (row-major) order.
#[derive(Debug, Clone, PartialEq)]
pub struct NpyArray {
    /// The shape; the product of its entries is `data.len()`.
    pub shape: Vec<usize>,
    /// The values, last index fastest.
    pub data: Vec<f64>,
}

fn bad(path: &Path, message: impl Into<String>) -> Error {
    Error::Npy {
        message: message.into(),
        path: path.to_path_buf(),
    }
}

/// Reads a `.npy` file holding little-endian `f64` (`'<f8'`) in C order, any shape.
///
/// The layout (NumPy's `format.rst`): the magic `\x93NUMPY`, two version bytes (1, 2 or 3),
/// a little-endian header length (`u16` for version 1, `u32` after), an ASCII dict
/// `{'descr': '<f8', 'fortran_order': False, 'shape': (...), }`, then the data.
///
/// Errors: the file cannot be read; it is not a `.npy` file; another dtype, Fortran order, or
/// a data size that does not match the shape (each named with the file).
pub fn read_npy_f64(path: &Path) -> Result<NpyArray> {
    let bytes = std::fs::read(path).map_err(|source| Error::Io {
        action: "reading",
        source,
        path: path.to_path_buf(),
    })?;
    parse_npy_f64(&bytes, path)
}

/// [`read_npy_f64`] on bytes already in memory; `path` only names them in errors.
pub fn parse_npy_f64(bytes: &[u8], path: &Path) -> Result<NpyArray> {
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err(bad(path, "not a .npy file (no \\x93NUMPY magic)"));
    }
    let (header_len, start): (usize, usize) = match bytes[6] {
        1 => (usize::from(u16::from_le_bytes([bytes[8], bytes[9]])), 10),
        2 | 3 if bytes.len() >= 12 => (
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
            12,
        ),
        v => return Err(bad(path, format!("unsupported .npy version {v}"))),
    };
    let end = start
        .checked_add(header_len)
        .filter(|&e| e <= bytes.len())
        .ok_or_else(|| bad(path, "truncated header"))?;
    let header =
        std::str::from_utf8(&bytes[start..end]).map_err(|_| bad(path, "the header is not text"))?;
    let field = |name: &str| -> Result<&str> {
        let key = format!("'{name}':");
        let at = header
            .find(&key)
            .ok_or_else(|| bad(path, format!("the header has no {name}")))?;
        Ok(header[at + key.len()..].trim_start())
    };
    let descr = field("descr")?;
    if !(descr.starts_with("'<f8'") || descr.starts_with("'float64'")) {
        return Err(bad(
            path,
            format!(
                "dtype {} is not little-endian float64 ('<f8'); save with a.astype('<f8')",
                descr.split(',').next().unwrap_or(descr)
            ),
        ));
    }
    if !field("fortran_order")?.starts_with("False") {
        return Err(bad(
            path,
            "Fortran order is not supported; save np.ascontiguousarray(a)",
        ));
    }
    let shape_text = field("shape")?;
    let close = shape_text
        .find(')')
        .filter(|_| shape_text.starts_with('('))
        .ok_or_else(|| bad(path, "the header's shape is not a tuple"))?;
    let shape = shape_text[1..close]
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| {
            s.parse::<usize>()
                .map_err(|_| bad(path, format!("shape entry {s:?} is not a size")))
        })
        .collect::<Result<Vec<usize>>>()?;
    let count = shape
        .iter()
        .try_fold(1usize, |a, &b| a.checked_mul(b))
        .ok_or_else(|| bad(path, "the shape overflows"))?;
    let data_bytes = &bytes[end..];
    if Some(data_bytes.len()) != count.checked_mul(8) {
        return Err(bad(
            path,
            format!(
                "shape {shape:?} needs {count} values, the file holds {} bytes of data",
                data_bytes.len()
            ),
        ));
    }
    let data = data_bytes
        .chunks_exact(8)
        .map(|c| {
            let mut b = [0u8; 8];
            b.copy_from_slice(c);
            f64::from_le_bytes(b)
        })
        .collect();
    Ok(NpyArray { shape, data })
}

/// Writes `data` with `shape` (C order) as a version 1.0 `.npy` file of `'<f8'`, atomically;
/// the header is padded so the data start at a multiple of 64 bytes.
///
/// Errors: the shape's product is not `data.len()`; a failed write.
pub fn write_npy_f64(path: &Path, shape: &[usize], data: &[f64]) -> Result<()> {
    if shape.iter().product::<usize>() != data.len() {
        return Err(bad(
            path,
            format!("shape {shape:?} does not hold {} values", data.len()),
        ));
    }
    let dims: String = match shape {
        [n] => format!("{n},"),
        _ => shape
            .iter()
            .map(usize::to_string)
            .collect::<Vec<_>>()
            .join(", "),
    };
    let dict = format!("{{'descr': '<f8', 'fortran_order': False, 'shape': ({dims}), }}");
    let unpadded = 10 + dict.len() + 1;
    let padding = (64 - unpadded % 64) % 64;
    let header_len = dict.len() + padding + 1;
    let header_len = u16::try_from(header_len).map_err(|_| bad(path, "shape too long"))?;
    crate::write_atomic(path, |w| {
        w.write_all(b"\x93NUMPY\x01\x00")?;
        w.write_all(&header_len.to_le_bytes())?;
        w.write_all(dict.as_bytes())?;
        w.write_all(&vec![b' '; padding])?;
        w.write_all(b"\n")?;
        for v in data {
            w.write_all(&v.to_le_bytes())?;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn round_trip_and_errors() {
        let dir = std::env::temp_dir().join(format!("grovemap-npy-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("a.npy");
        let data: Vec<f64> = (0..6).map(|i| i as f64 * 0.5 - 1.0).collect();
        write_npy_f64(&p, &[3, 2], &data).unwrap();
        let bytes = std::fs::read(&p).unwrap();
        assert_eq!((bytes.len() - 48) % 64, 0); // the data start at a multiple of 64 bytes
        let a = read_npy_f64(&p).unwrap();
        assert_eq!(a.shape, vec![3, 2]);
        assert_eq!(a.data, data);
        write_npy_f64(&p, &[6], &data).unwrap();
        assert_eq!(read_npy_f64(&p).unwrap().shape, vec![6]);
        assert!(write_npy_f64(&p, &[4], &data).is_err());
        // A float32 header and a truncated body are named errors.
        let mut f4 = bytes.clone();
        let at = f4.windows(3).position(|w| w == b"<f8").unwrap();
        f4[at + 2] = b'4';
        let e = parse_npy_f64(&f4, &p).unwrap_err().to_string();
        assert!(e.contains("a.npy") && e.contains("<f4"), "{e}");
        let e = parse_npy_f64(&bytes[..bytes.len() - 3], &p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("needs 6 values"), "{e}");
        assert!(parse_npy_f64(b"not numpy at all", &p).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
