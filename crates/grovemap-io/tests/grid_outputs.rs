//! Grid outputs read back byte by byte: the Nav2 speed mask (PGM + YAML), CSV and `.npy`.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::BTreeMap;
use std::path::PathBuf;

use grovemap::Point2;
use grovemap::kde::{DensityGrid, GridSpec};
use grovemap_io::{
    SpeedMaskParams, collision_probability_grid, speed_limit_percent, write_grid_csv,
    write_grid_npy, write_nav2_speed_mask,
};

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("grovemap-io-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A 4 x 3 grid whose values tell the cell apart: `v(i, j) = 0.01 * (1 + i + 4 j)`.
fn labelled_grid() -> DensityGrid {
    let (w, h) = (4, 3);
    DensityGrid::from_values(
        GridSpec::new(Point2::new(-2.0, 10.5), 0.25, w, h).unwrap(),
        (0..w * h).map(|k| 0.01 * (1 + k) as f64).collect(),
    )
    .unwrap()
}

/// Parses a binary PGM: (width, height, maxval, pixel bytes).
fn parse_pgm(bytes: &[u8]) -> (usize, usize, usize, Vec<u8>) {
    assert_eq!(&bytes[..2], b"P5");
    // Three whitespace-separated numbers after the magic, then exactly one whitespace byte.
    let mut fields = Vec::new();
    let mut pos = 2;
    while fields.len() < 3 {
        while bytes[pos].is_ascii_whitespace() {
            pos += 1;
        }
        let start = pos;
        while bytes[pos].is_ascii_digit() {
            pos += 1;
        }
        fields.push(
            std::str::from_utf8(&bytes[start..pos])
                .unwrap()
                .parse()
                .unwrap(),
        );
    }
    assert!(bytes[pos].is_ascii_whitespace());
    (fields[0], fields[1], fields[2], bytes[pos + 1..].to_vec())
}

/// Reads `key: value` lines of a flat YAML file.
fn parse_yaml(text: &str) -> BTreeMap<String, String> {
    text.lines()
        .filter(|l| !l.trim().is_empty() && !l.trim_start().starts_with('#'))
        .map(|l| {
            let (k, v) = l.split_once(':').expect("key: value");
            (k.trim().to_owned(), v.trim().to_owned())
        })
        .collect()
}

#[test]
fn speed_mask_pixels_are_the_flipped_speed_limits() {
    let dir = temp_dir("mask");
    let grid = labelled_grid();
    let params = SpeedMaskParams {
        k: 3.0,
        p_min: 0.025,
        unknown_percent: None,
    };
    let files = write_nav2_speed_mask(&dir, "speed", &grid, params).unwrap();
    assert_eq!(files.pgm, dir.join("speed.pgm"));

    let (w, h, maxval, pixels) = parse_pgm(&std::fs::read(&files.pgm).unwrap());
    assert_eq!((w, h, maxval), (4, 3, 255));
    assert_eq!(pixels.len(), 12);
    for row in 0..h {
        for i in 0..w {
            // Image row 0 is the top of the map: grid row h - 1.
            let j = h - 1 - row;
            let p = grid.values()[j * w + i];
            let want = if p < 0.025 {
                0
            } else {
                (100.0 / (1.0 + 3.0 * p.sqrt())).round() as u8
            };
            assert_eq!(pixels[row * w + i], want, "pixel ({i}, {row})");
            assert_eq!(want, speed_limit_percent(p, 3.0, 0.025));
        }
    }
    // The bottom-left cells (smallest p) are below the threshold and sit in the last image row.
    assert_eq!(&pixels[8..10], &[0, 0]);
    assert_eq!(pixels[10], 66); // p = 0.03: 100 / (1 + 3 * 0.1732) = 65.8
    let yaml = parse_yaml(&std::fs::read_to_string(&files.yaml).unwrap());
    let keys: Vec<&str> = yaml.keys().map(String::as_str).collect();
    assert_eq!(
        keys,
        [
            "free_thresh",
            "image",
            "mode",
            "negate",
            "occupied_thresh",
            "origin",
            "resolution"
        ]
    );
    assert_eq!(yaml["image"], "speed.pgm");
    assert_eq!(yaml["mode"], "raw");
    assert_eq!(yaml["resolution"].parse::<f64>().unwrap(), 0.25);
    assert_eq!(yaml["origin"], "[-2.0, 10.5, 0.0]");
    assert_eq!(yaml["negate"], "0");
    assert_eq!(yaml["occupied_thresh"].parse::<f64>().unwrap(), 0.65);
    assert_eq!(yaml["free_thresh"].parse::<f64>().unwrap(), 0.25);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn speed_mask_from_a_density_peak_is_slowest_at_the_peak() {
    let (w, h) = (21, 11);
    let res = 0.2;
    let origin = Point2::new(0.0, 0.0);
    let centre = Point2::new(2.1, 1.1); // the centre of cell (10, 5)
    let values = (0..h)
        .flat_map(|j| (0..w).map(move |i| (i, j)))
        .map(|(i, j)| {
            let (x, y) = ((i as f64 + 0.5) * res, (j as f64 + 0.5) * res);
            let r2 = (x - centre.x).powi(2) + (y - centre.y).powi(2);
            (-r2 / (2.0 * 0.3f64.powi(2))).exp() / (2.0 * std::f64::consts::PI * 0.09)
        })
        .collect();
    let density =
        DensityGrid::from_values(GridSpec::new(origin, res, w, h).unwrap(), values).unwrap();
    let p = collision_probability_grid(&density, 0.6).unwrap();
    // A 3 x 3 cell (0.6 m) square over the grid's cell-centre values: the midpoint sum
    // (sum over k = -1, 0, 1 of res phi(k res / 0.3) / 0.3)^2 = 0.478715 (the continuum's
    // erf(1 / sqrt 2)^2 is 0.466), exact to rounding.
    let phi = |z: f64| (-z * z / 2.0).exp() / (2.0 * std::f64::consts::PI).sqrt();
    let side: f64 = (-1..=1)
        .map(|k| res * phi(f64::from(k) * res / 0.3) / 0.3)
        .sum();
    let peak = p.values()[5 * w + 10];
    assert!(
        (peak - side * side).abs() < 1e-12,
        "{peak} against {}",
        side * side
    );
    assert!((side * side - 0.478715).abs() < 1e-6);
    let dir = temp_dir("peak");
    let params = SpeedMaskParams {
        k: 2.0,
        p_min: 0.01,
        unknown_percent: None,
    };
    let files = write_nav2_speed_mask(&dir, "m", &p, params).unwrap();
    let (_, _, _, pixels) = parse_pgm(&std::fs::read(&files.pgm).unwrap());
    // Grid row 5 is image row 11 - 1 - 5 = 5; the minimum nonzero value is at the peak.
    let min = pixels.iter().copied().filter(|&v| v > 0).min().unwrap();
    assert_eq!(pixels[5 * w + 10], min);
    assert_eq!(min, speed_limit_percent(peak, 2.0, 0.01));
    assert_eq!(pixels[0], 0, "far corner: no limit");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn csv_lists_cell_centres_bottom_row_first() {
    let dir = temp_dir("csv");
    let grid = labelled_grid();
    let path = dir.join("g.csv");
    write_grid_csv(&path, &grid).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "x_m,y_m,density");
    assert_eq!(lines.len(), 13);
    assert_eq!(lines[1], "-1.875,10.625,0.01");
    assert_eq!(lines[2], "-1.625,10.625,0.02");
    assert_eq!(lines[5], "-1.875,10.875,0.05");
    for (k, line) in lines[1..].iter().enumerate() {
        let f: Vec<f64> = line.split(',').map(|s| s.parse().unwrap()).collect();
        let c = grid.spec().cell_center(k % 4, k / 4);
        assert_eq!((f[0], f[1], f[2]), (c.x, c.y, grid.values()[k]));
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn npy_holds_the_values_in_c_order_row_0_at_the_bottom() {
    let dir = temp_dir("npy");
    let grid = labelled_grid();
    let path = dir.join("g.npy");
    write_grid_npy(&path, &grid).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(&bytes[..8], b"\x93NUMPY\x01\x00");
    let header_len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    let data_start = 10 + header_len;
    assert_eq!(data_start % 64, 0);
    let header = std::str::from_utf8(&bytes[10..data_start]).unwrap();
    assert_eq!(
        header.trim_end(),
        "{'descr': '<f8', 'fortran_order': False, 'shape': (3, 4), }"
    );
    assert!(header.ends_with('\n'));
    let data: Vec<f64> = bytes[data_start..]
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
        .collect();
    assert_eq!(data, grid.values());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn inconsistent_grids_cannot_be_built() {
    // The writers take the core's DensityGrid, whose constructor checks the value count, so a
    // grid with a missing value never reaches them.
    let grid = labelled_grid();
    let mut values = grid.values().to_vec();
    values.pop();
    assert!(DensityGrid::from_values(*grid.spec(), values).is_err());
}
