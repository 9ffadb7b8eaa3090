//! Nav2 costmap-filter speed masks (PGM + map_server YAML) from collision probabilities.

use std::io::Write as _;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use grovemap::kde::DensityGrid;

use crate::heatmap::GridView;

/// The Speed Filter's value for a cell with collision probability `p`: the paper's reduction
/// factor `1 / (1 + k sqrt(p))` (Section 5, Algorithm 2 step 7) as a percentage of the maximum
/// speed, `clamp(round(100 / (1 + k sqrt(p))), 1, 100)`, or `0` ("no limit" for Nav2) when
/// `p < p_min`. A NaN `p` gives `0`; `p` above 1 is treated as 1.
///
/// ```
/// use grovemap_io::speed_limit_percent;
/// assert_eq!(speed_limit_percent(0.25, 2.0, 1e-3), 50); // 100 / (1 + 2 * 0.5)
/// assert_eq!(speed_limit_percent(1e-4, 2.0, 1e-3), 0); // below the threshold: no limit
/// assert_eq!(speed_limit_percent(1.0, 1e6, 0.0), 1); // never 0 where a limit applies
/// ```
pub fn speed_limit_percent(p: f64, k: f64, p_min: f64) -> u8 {
    if p.is_nan() || p < p_min {
        return 0;
    }
    let p = p.clamp(0.0, 1.0);
    let v = (100.0 / (1.0 + k * p.sqrt())).round();
    // Clamped to 1..=100 first, so the cast is exact.
    v.clamp(1.0, 100.0) as u8
}

/// Collision probabilities from a density grid: for each cell, the probability mass of the
/// density inside a robot-sized square of side `robot_side_m` centred on the cell centre,
/// `p = clamp(integral of density over the square, 0, 1)`, the grid read as constant over each
/// cell. The square's edges need not fall on cell edges: a cell it covers in part counts with
/// the part covered (a 0.6 m robot on 0.1 m cells is five whole cells and two half cells
/// across), so `p` follows `robot_side_m` continuously and never jumps by a row of cells when
/// the side is a rounding error away from a whole number of cells. Cells outside the grid
/// count as zero density: for a mask of part of a map, evaluate the density on the part
/// padded by half the side and keep the inner cells (as `grovemap export --nav2-mask` does).
///
/// This is the rectangle probability of Algorithm 2 (steps 2 to 4) made orientation-free: the
/// robot integrates the density over the area ahead of it, a static mask can only use a square
/// around each cell. The density is the paper's normalised estimate (it integrates to 1 over
/// the whole map), so `p` is the share of the map's objects expected in the square: on a map
/// of area `A` it is about `side^2 / A` where objects are spread evenly, and only a few times
/// that where they gather, which is why a fixed `p_min` or `k` does not suit maps of every
/// size. A robot inside one cell gets `p = density * side^2`.
/// The result has the input's geometry; its values are probabilities in `[0, 1]` (NaN
/// densities count as 0). Cost: O(width * height) with a summed-area table, which is
/// bilinear within each cell for a piecewise-constant density, so its interpolation at the
/// square's corners is exact.
///
/// Errors: an inconsistent grid; `robot_side_m` not positive or not finite (a robot of no
/// size has no collision probability).
pub fn collision_probability_grid(density: &DensityGrid, robot_side_m: f64) -> Result<DensityGrid> {
    let spec = *density.spec();
    let density = GridView::of(density);
    density.check("collision probability grid")?;
    if !(robot_side_m.is_finite() && robot_side_m > 0.0) {
        return Err(Error::Invalid {
            what: "collision probability grid",
            message: format!("robot side {robot_side_m} m is not a positive number"),
        });
    }
    let (w, h) = (density.width, density.height);
    let res = density.resolution_m;
    let cell_area = res * res;
    // sat[j * (w + 1) + i] = mass over cells [0, i) x [0, j).
    let mut sat = vec![0.0f64; (w + 1) * (h + 1)];
    for j in 0..h {
        let mut row = 0.0;
        for i in 0..w {
            let v = density.values[j * w + i];
            row += if v.is_nan() { 0.0 } else { v * cell_area };
            sat[(j + 1) * (w + 1) + i + 1] = sat[j * (w + 1) + i + 1] + row;
        }
    }
    // The mass over [0, x) x [0, y), x and y in cells (clamped to the grid): bilinear between
    // the table's corners, exact for a density constant over each cell.
    let mass_below = |x: f64, y: f64| {
        let (x, y) = (x.clamp(0.0, w as f64), y.clamp(0.0, h as f64));
        let (i, j) = ((x as usize).min(w - 1), (y as usize).min(h - 1));
        let (fx, fy) = (x - i as f64, y - j as f64);
        let at = |i: usize, j: usize| sat[j * (w + 1) + i];
        let bottom = at(i, j) + fx * (at(i + 1, j) - at(i, j));
        let top = at(i, j + 1) + fx * (at(i + 1, j + 1) - at(i, j + 1));
        bottom + fy * (top - bottom)
    };
    // Half the side in cells; cell i's centre is at i + 0.5.
    let half = robot_side_m / res / 2.0;
    let mut values = Vec::with_capacity(w * h);
    for j in 0..h {
        let (y0, y1) = (j as f64 + 0.5 - half, j as f64 + 0.5 + half);
        for i in 0..w {
            let (x0, x1) = (i as f64 + 0.5 - half, i as f64 + 0.5 + half);
            let s =
                mass_below(x1, y1) - mass_below(x0, y1) - mass_below(x1, y0) + mass_below(x0, y0);
            values.push(s.clamp(0.0, 1.0));
        }
    }
    DensityGrid::from_values(spec, values).map_err(|e| Error::Invalid {
        what: "collision probability grid",
        message: e.to_string(),
    })
}

/// A PGM value map_server's raw mode turns into -1 ("no information") in the mask. The mask
/// never holds it: Nav2's Speed Filter refuses such a cell (it logs "unknown cell ... invalid
/// for this kind of filter" and keeps the previous limit, every cycle), so unknown places get
/// a limit of their own ([`SpeedMaskParams::unknown_percent`]).
pub const UNKNOWN_MASK_VALUE: u8 = 255;

/// The reduction parameters of a speed mask: `value = clamp(round(100 / (1 + k sqrt(p))), 1,
/// 100)` where `p >= p_min`, else 0 (see [`speed_limit_percent`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedMaskParams {
    /// The paper's design constant `k_c > 0` (dimensionless): larger means slower.
    pub k: f64,
    /// Probabilities below this get no limit (value 0), in `[0, 1]`.
    pub p_min: f64,
    /// The value of an unknown cell (a NaN probability: a place looked at too little, see
    /// `grovemap::effort`): a percentage `1..=100`, or 0 for no limit; `None` for the most
    /// cautious limit of the mask, that of `p = 1`, `speed_limit_percent(1, k, 0)` (unknown is
    /// not free).
    pub unknown_percent: Option<u8>,
}

impl SpeedMaskParams {
    /// The cell value of an unknown place (see [`SpeedMaskParams::unknown_percent`]).
    pub fn unknown_value(&self) -> u8 {
        self.unknown_percent
            .unwrap_or_else(|| speed_limit_percent(1.0, self.k, 0.0))
    }
}

/// The two files [`write_nav2_speed_mask`] wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SpeedMaskFiles {
    /// `dir/name.pgm`.
    pub pgm: PathBuf,
    /// `dir/name.yaml`.
    pub yaml: PathBuf,
}

const MASK_WHAT: &str = "Nav2 speed mask";

/// The checks [`write_nav2_speed_mask`] makes of its settings, for a caller that wants to
/// refuse bad settings before any work: `name` a plain file name, `k` non-negative and finite,
/// `p_min` in `[0, 1]`.
///
/// ```
/// use grovemap_io::{SpeedMaskParams, check_speed_mask_settings};
/// assert!(check_speed_mask_settings("speed_mask", SpeedMaskParams { k: 4.0, p_min: 0.01, unknown_percent: None }).is_ok());
/// assert!(check_speed_mask_settings("a/b", SpeedMaskParams { k: 4.0, p_min: 0.01, unknown_percent: None }).is_err());
/// assert!(check_speed_mask_settings("m", SpeedMaskParams { k: -1.0, p_min: 0.01, unknown_percent: None }).is_err());
/// ```
pub fn check_speed_mask_settings(name: &str, params: SpeedMaskParams) -> Result<()> {
    let invalid = |message: String| Error::Invalid {
        what: MASK_WHAT,
        message,
    };
    if name.is_empty() || name.contains(['/', '\\']) || name == "." || name == ".." {
        return Err(invalid(format!("{name:?} is not a plain file name")));
    }
    if !(params.k.is_finite() && params.k >= 0.0) {
        return Err(invalid(format!(
            "k = {} is not a non-negative number",
            params.k
        )));
    }
    if !(0.0..=1.0).contains(&params.p_min) {
        return Err(invalid(format!(
            "p_min = {} is outside [0, 1]",
            params.p_min
        )));
    }
    if let Some(v) = params.unknown_percent
        && v > 100
    {
        return Err(invalid(format!(
            "unknown_percent = {v} is not a percentage (0 for no limit, 1 to 100)"
        )));
    }
    Ok(())
}

/// Writes a Nav2 Speed Filter mask, atomically: `dir/name.pgm` and `dir/name.yaml`.
///
/// `probability` holds per-cell collision probabilities in `[0, 1]` (for example from
/// [`collision_probability_grid`]); each pixel is [`speed_limit_percent`]`(p, k, p_min)`, a
/// percentage of the robot's maximum speed in `1..=100`, or 0 for no limit.
///
/// - `name.pgm`: binary PGM (`P5`, maxval 255), one byte per cell, rows **top to bottom**, so
///   image row 0 is the grid's top row `height - 1` (the y-flip map_server undoes).
/// - `name.yaml`: the map_server keys `image` (the PGM's file name, relative to the YAML),
///   `mode: raw`, `resolution` (m per cell), `origin: [x, y, 0.0]` (the grid's lower-left
///   corner, metres, yaw 0), `negate: 0`, `occupied_thresh: 0.65`, `free_thresh: 0.25`
///   (required by the loader, unused in raw mode).
///
/// A NaN probability (a place with too few looks: unknown, not free, see
/// `grovemap::effort`) is written [`SpeedMaskParams::unknown_value`]: by default the mask's
/// most cautious limit.
///
/// How Nav2 reads it: map_server in `raw` mode copies each pixel value unchanged into the
/// `nav_msgs/OccupancyGrid` mask; every value is one the Speed Filter takes (0 to 100: no
/// -1 cell, which it refuses, keeping the previous limit). Outside the mask the filter keeps
/// the previous limit too: give the mask an extent that covers where the robot drives.
/// Publish the mask with a Costmap Filter Info Server with `type: 1` (speed limit in percent
/// of the maximum speed), `base: 0.0` and `multiplier: 1.0`; the Speed Filter then sets
/// `speed_limit = base + multiplier * value`, i.e. exactly the cell value in percent, and
/// treats 0 as "no speed limit".
///
/// Both files are written in full beside their targets before either replaces its old file
/// (see [`crate::AtomicFile`]): a failed write leaves the old pair. Two files cannot be
/// swapped in one step, so a crash between the two renames (while the YAML is synced, after
/// both are written) can leave the new image beside the old YAML.
///
/// Errors: an inconsistent grid, `name` empty or containing a path separator, `k` not a
/// non-negative finite number, `p_min` outside `[0, 1]`, a failed write, an output that is not
/// a regular file.
pub fn write_nav2_speed_mask(
    dir: &Path,
    name: &str,
    probability: &DensityGrid,
    params: SpeedMaskParams,
) -> Result<SpeedMaskFiles> {
    let probability = GridView::of(probability);
    probability.check(MASK_WHAT)?;
    check_speed_mask_settings(name, params)?;
    let (w, h) = (probability.width, probability.height);
    let mut pixels = Vec::with_capacity(w * h);
    for j in (0..h).rev() {
        for &p in &probability.values[j * w..(j + 1) * w] {
            pixels.push(if p.is_nan() {
                params.unknown_value()
            } else {
                speed_limit_percent(p, params.k, params.p_min)
            });
        }
    }
    let files = SpeedMaskFiles {
        pgm: dir.join(format!("{name}.pgm")),
        yaml: dir.join(format!("{name}.yaml")),
    };
    // Both files are written and synced beside their targets before either replaces its old
    // file, so a failed write leaves the old pair as it was; the two renames then follow each
    // other at once.
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| Error::Io {
            action: "writing",
            source,
            path,
        }
    };
    let mut pgm = crate::AtomicFile::create(&files.pgm)?;
    write!(pgm, "P5\n{w} {h}\n255\n")
        .and_then(|()| pgm.write_all(&pixels))
        .map_err(io(&files.pgm))?;
    let o = probability.origin;
    let mut yaml = crate::AtomicFile::create(&files.yaml)?;
    let text = format!(
        "image: {name}.pgm\nmode: raw\nresolution: {}\norigin: [{}, {}, 0.0]\nnegate: 0\n\
         occupied_thresh: 0.65\nfree_thresh: 0.25\n",
        yaml_float(probability.resolution_m),
        yaml_float(o.x),
        yaml_float(o.y)
    );
    yaml.write_all(text.as_bytes()).map_err(io(&files.yaml))?;
    pgm.commit()?;
    yaml.commit()?;
    Ok(files)
}

/// A finite `f64` as a YAML float that round-trips (always with a `.` or an exponent, so YAML
/// parsers do not read it as an integer).
fn yaml_float(x: f64) -> String {
    let s = format!("{x:?}");
    if s.contains(['.', 'e', 'E']) {
        s
    } else {
        format!("{s}.0")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use grovemap::Point2;
    use grovemap::kde::GridSpec;

    fn grid(w: usize, h: usize, values: Vec<f64>) -> DensityGrid {
        DensityGrid::from_values(
            GridSpec::new(Point2::new(-1.5, 2.0), 0.5, w, h).unwrap(),
            values,
        )
        .unwrap()
    }

    #[test]
    fn speed_values_follow_the_formula() {
        for k in [0.5, 1.0, 3.0, 10.0] {
            for p in [1e-3, 0.01, 0.1, 0.5, 1.0] {
                let want = (100.0 / (1.0 + k * f64::sqrt(p))).round().clamp(1.0, 100.0);
                assert_eq!(f64::from(speed_limit_percent(p, k, 1e-4)), want);
            }
        }
        assert_eq!(speed_limit_percent(0.0, 5.0, 0.0), 100);
        assert_eq!(speed_limit_percent(f64::NAN, 5.0, 0.0), 0);
        assert_eq!(speed_limit_percent(4.0, 1.0, 0.0), 50);
    }

    #[test]
    fn box_sum_is_the_mass_in_the_robot_square() {
        // Uniform density 0.2/m^2 on 0.5 m cells: a 1.5 m robot covers 3 x 3 cells.
        let g = grid(5, 4, vec![0.2; 20]);
        let p = collision_probability_grid(&g, 1.5).unwrap();
        let mass = 0.2 * 0.25;
        assert!((p.values()[5 + 1] - 9.0 * mass).abs() < 1e-12); // interior
        assert!((p.values()[0] - 4.0 * mass).abs() < 1e-12); // corner: 2 x 2 inside
        assert!((p.values()[2] - 6.0 * mass).abs() < 1e-12); // bottom edge: 3 x 2
        // A robot inside one cell: p = density * side^2.
        let p = collision_probability_grid(&g, 0.1).unwrap();
        assert!(p.values().iter().all(|&v| (v - 0.2 * 0.01).abs() < 1e-15));
        // Clamped to 1.
        let p = collision_probability_grid(&grid(2, 2, vec![100.0; 4]), 10.0).unwrap();
        assert!(p.values().iter().all(|&v| v == 1.0));
        // A side between whole cells counts the cells it covers in part: 1.0 m on 0.5 m cells
        // is the centre cell and half of each neighbour, 2 x 2 cells' mass in the interior.
        let p = collision_probability_grid(&g, 1.0).unwrap();
        assert!((p.values()[5 + 1] - 4.0 * mass).abs() < 1e-12);
        // Sides a rounding error apart give masses a rounding error apart (0.6 / 0.1 is
        // 5.999...: a whole-cell rule jumps from 5 to 7 cells there), and the mass follows
        // side^2 in the interior.
        let fine = DensityGrid::from_values(
            GridSpec::new(Point2::new(0.0, 0.0), 0.1, 40, 40).unwrap(),
            vec![0.5; 1600],
        )
        .unwrap();
        let at =
            |side: f64| collision_probability_grid(&fine, side).unwrap().values()[20 * 40 + 20];
        for side in [0.3, 0.55, 0.6, 0.61, 0.7, 1.0, 1.1] {
            let want = 0.5 * side * side;
            assert!(
                (at(side) - want).abs() < 1e-12 * want.max(1.0),
                "side {side}: {}",
                at(side)
            );
        }
        assert!((at(0.6) - at(0.6 + 1e-12)).abs() < 1e-9);
        // One loaded cell on a grid wider than tall: each cell's p is the loaded cell's mass
        // times the square's overlap with it along x and along y, computed directly.
        let (w, h, res, side) = (9usize, 5usize, 0.5, 1.3);
        let (li, lj) = (6usize, 1usize);
        let mut v = vec![0.0; w * h];
        v[lj * w + li] = 2.0;
        let one =
            DensityGrid::from_values(GridSpec::new(Point2::new(0.0, 0.0), res, w, h).unwrap(), v)
                .unwrap();
        let p = collision_probability_grid(&one, side).unwrap();
        // Overlap, metres, of [c - side/2, c + side/2] (c a cell centre) with cell k.
        let overlap = |c: usize, k: usize| {
            let (a, b) = (
                (c as f64 + 0.5) * res - side / 2.0,
                (c as f64 + 0.5) * res + side / 2.0,
            );
            let (lo, hi) = (k as f64 * res, (k + 1) as f64 * res);
            (b.min(hi) - a.max(lo)).max(0.0)
        };
        for j in 0..h {
            for i in 0..w {
                let want = 2.0 * overlap(i, li) * overlap(j, lj);
                assert!(
                    (p.values()[j * w + i] - want).abs() < 1e-12,
                    "cell ({i}, {j})"
                );
            }
        }
        assert!(collision_probability_grid(&g, -1.0).is_err());
        // Issue 11: a robot of no size is refused, not an all-zero mask.
        assert!(collision_probability_grid(&g, 0.0).is_err());
    }

    #[test]
    fn bad_arguments_are_rejected() {
        let g = grid(2, 2, vec![0.0; 4]);
        let dir = std::env::temp_dir();
        let ok = SpeedMaskParams {
            k: 1.0,
            p_min: 0.0,
            unknown_percent: None,
        };
        for name in ["", "a/b", ".."] {
            assert!(write_nav2_speed_mask(&dir, name, &g, ok).is_err());
        }
        let bad_k = SpeedMaskParams {
            k: -1.0,
            p_min: 0.0,
            unknown_percent: None,
        };
        assert!(write_nav2_speed_mask(&dir, "m", &g, bad_k).is_err());
        let bad_p = SpeedMaskParams {
            k: 1.0,
            p_min: 2.0,
            unknown_percent: None,
        };
        assert!(write_nav2_speed_mask(&dir, "m", &g, bad_p).is_err());
    }

    #[test]
    fn yaml_floats_keep_a_point() {
        assert_eq!(yaml_float(1.0), "1.0");
        assert_eq!(yaml_float(-1.5), "-1.5");
        assert_eq!(yaml_float(0.1), "0.1");
    }
}
