//! Contour lines of a density grid by marching squares.

use grovemap::Point2;

use grovemap::kde::DensityGrid;

use crate::heatmap::GridView;

/// The contour line `density = level` as unordered line segments in world coordinates
/// (metres), by marching squares over the cell centres: each square of four neighbouring
/// centres whose values straddle `level` contributes one segment (two at a saddle, resolved by
/// the mean of the four corners), with end points placed by linear interpolation along the
/// square's edges. A corner counts as inside when its value is `>= level`; squares with a NaN
/// corner are skipped. Lines end half a cell inside the grid's border.
///
/// Cost: O(width * height). An inconsistent grid (see [`DensityGrid`]) gives no segments.
///
/// ```
/// use grovemap::Point2;
/// use grovemap::kde::{DensityGrid, GridSpec};
/// use grovemap_io::contour_segments;
/// // Values rising along x: 0, 1, 2 in both rows; the 1.5 contour is the line x = 2.5 m.
/// let grid = DensityGrid::from_values(GridSpec::new(Point2::new(0.0, 0.0), 1.0, 3, 2).unwrap(), vec![0.0, 1.0, 2.0, 0.0, 1.0, 2.0]).unwrap();
/// let segs = contour_segments(&grid, 1.5);
/// assert_eq!(segs.len(), 1);
/// assert!(segs[0].iter().all(|p| (p.x - 2.0).abs() < 1e-12));
/// ```
pub fn contour_segments(grid: &DensityGrid, level: f64) -> Vec<[Point2; 2]> {
    contour_segments_view(&GridView::of(grid), level)
}

/// [`contour_segments`] on the writers' view.
pub(crate) fn contour_segments_view(grid: &GridView<'_>, level: f64) -> Vec<[Point2; 2]> {
    let (w, h) = (grid.width, grid.height);
    let mut out = Vec::new();
    if w < 2 || h < 2 || grid.values.len() != w * h || level.is_nan() {
        return out;
    }
    let v = |i: usize, j: usize| grid.values[j * w + i];
    for j in 0..h - 1 {
        for i in 0..w - 1 {
            let (bl, br, tr, tl) = (v(i, j), v(i + 1, j), v(i + 1, j + 1), v(i, j + 1));
            if bl.is_nan() || br.is_nan() || tr.is_nan() || tl.is_nan() {
                continue;
            }
            let case = usize::from(bl >= level)
                | (usize::from(br >= level) << 1)
                | (usize::from(tr >= level) << 2)
                | (usize::from(tl >= level) << 3);
            if case == 0 || case == 15 {
                continue;
            }
            let p0 = grid.cell_centre(i, j);
            let res = grid.resolution_m;
            // Where the level crosses between two corner values, as a fraction from the first.
            let t = |a: f64, b: f64| if a == b { 0.5 } else { (level - a) / (b - a) };
            let bottom = || Point2::new(p0.x + t(bl, br) * res, p0.y);
            let right = || Point2::new(p0.x + res, p0.y + t(br, tr) * res);
            let top = || Point2::new(p0.x + t(tl, tr) * res, p0.y + res);
            let left = || Point2::new(p0.x, p0.y + t(bl, tl) * res);
            let centre_in = (bl + br + tr + tl) / 4.0 >= level;
            match case {
                1 | 14 => out.push([left(), bottom()]),
                2 | 13 => out.push([bottom(), right()]),
                3 | 12 => out.push([left(), right()]),
                4 | 11 => out.push([right(), top()]),
                6 | 9 => out.push([bottom(), top()]),
                7 | 8 => out.push([left(), top()]),
                // Saddles: bl and tr inside (5), or br and tl inside (10). When the centre is
                // inside, the inside corners connect and the lines cut off the outside ones.
                5 if centre_in => {
                    out.push([left(), top()]);
                    out.push([bottom(), right()]);
                }
                10 if !centre_in => {
                    out.push([left(), top()]);
                    out.push([bottom(), right()]);
                }
                _ => {
                    out.push([left(), bottom()]);
                    out.push([right(), top()]);
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use grovemap::kde::GridSpec;

    fn radial(n: usize, res: f64) -> DensityGrid {
        let c = n as f64 * res / 2.0;
        let values = (0..n * n)
            .map(|k| {
                let (x, y) = (((k % n) as f64 + 0.5) * res, ((k / n) as f64 + 0.5) * res);
                (-((x - c).powi(2) + (y - c).powi(2)) / 2.0).exp()
            })
            .collect();
        DensityGrid::from_values(
            GridSpec::new(Point2::new(0.0, 0.0), res, n, n).unwrap(),
            values,
        )
        .unwrap()
    }

    #[test]
    fn a_gaussian_bump_gives_a_closed_circle_at_the_right_radius() {
        let g = radial(60, 0.1);
        let c = 3.0;
        for level in [0.2, 0.5, 0.8] {
            let r_true = (-2.0 * f64::ln(level)).sqrt();
            let segs = contour_segments(&g, level);
            assert!(segs.len() > 10);
            for p in segs.iter().flatten() {
                let r = ((p.x - c).powi(2) + (p.y - c).powi(2)).sqrt();
                assert!(
                    (r - r_true).abs() < 0.01,
                    "level {level}: r = {r}, want {r_true}"
                );
            }
            // Closed: every end point is shared by exactly two segments.
            let key = |p: &Point2| ((p.x * 1e9).round() as i64, (p.y * 1e9).round() as i64);
            let mut ends: Vec<_> = segs.iter().flatten().map(key).collect();
            ends.sort_unstable();
            for pair in ends.chunks(2) {
                assert_eq!(pair[0], pair[1]);
            }
            assert!(ends.windows(3).all(|w| !(w[0] == w[1] && w[1] == w[2])));
        }
    }

    #[test]
    fn saddles_and_flat_grids() {
        let spec = *radial(2, 1.0).spec();
        let with = |v: Vec<f64>| DensityGrid::from_values(spec, v).unwrap();
        // bl, br / tl, tr: bl and tr high
        assert_eq!(
            contour_segments(&with(vec![1.0, 0.0, 0.0, 1.0]), 0.5).len(),
            2
        );
        assert!(contour_segments(&with(vec![0.0; 4]), 0.5).is_empty());
        assert!(contour_segments(&with(vec![f64::NAN, 1.0, 1.0, 0.0]), 0.5).is_empty());
    }
}
