//! Sequential colour maps for heat maps: viridis (perceptually uniform) and white-to-red.

/// Viridis control points (matplotlib's `viridis` at 17 evenly spaced positions).
const VIRIDIS: [[f64; 3]; 17] = [
    [0.267004, 0.004874, 0.329415],
    [0.282327, 0.094955, 0.417331],
    [0.278826, 0.175490, 0.483397],
    [0.258965, 0.251537, 0.524736],
    [0.229739, 0.322361, 0.545706],
    [0.199430, 0.387607, 0.554642],
    [0.172719, 0.448791, 0.557885],
    [0.149039, 0.508051, 0.557250],
    [0.127568, 0.566949, 0.550556],
    [0.120638, 0.625828, 0.533488],
    [0.157851, 0.683765, 0.501686],
    [0.246070, 0.738910, 0.452024],
    [0.369214, 0.788888, 0.382914],
    [0.515992, 0.831158, 0.294279],
    [0.678489, 0.863742, 0.189503],
    [0.845561, 0.887322, 0.099702],
    [0.993248, 0.906157, 0.143936],
];

/// White, then ColorBrewer's sequential `YlOrRd` scheme (Cynthia Brewer, Apache-2.0 colour
/// specifications): the white-to-red shading of the paper's Figs. 6, 8 and 10, with lightness
/// falling monotonically from white (unlikely) to dark red (most likely).
const WHITE_RED: [[f64; 3]; 10] = [
    [1.000000, 1.000000, 1.000000],
    [1.000000, 1.000000, 0.800000],
    [1.000000, 0.929412, 0.627451],
    [0.996078, 0.850980, 0.462745],
    [0.996078, 0.698039, 0.298039],
    [0.992157, 0.552941, 0.235294],
    [0.988235, 0.305882, 0.164706],
    [0.890196, 0.101961, 0.109804],
    [0.741176, 0.000000, 0.149020],
    [0.501961, 0.000000, 0.149020],
];

/// A sequential colour map from `[0, 1]` to 8-bit RGB.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum Colormap {
    /// Matplotlib's perceptually uniform `viridis` (dark blue to yellow), see [`viridis`].
    #[default]
    Viridis,
    /// White to dark red through yellow and orange (white, then ColorBrewer `YlOrRd`), like the
    /// paper's figures: zero density is white, so the map prints well on paper.
    WhiteRed,
}

impl Colormap {
    /// The colour of `v` in `[0, 1]` (clamped; NaN maps to 0), by linear interpolation between
    /// the map's control points.
    ///
    /// ```
    /// use grovemap_io::Colormap;
    /// assert_eq!(Colormap::WhiteRed.rgb(0.0), [255, 255, 255]);
    /// assert_eq!(Colormap::WhiteRed.rgb(1.0), [128, 0, 38]);
    /// assert_eq!(Colormap::Viridis.rgb(0.5), grovemap_io::viridis(0.5));
    /// ```
    pub fn rgb(self, v: f64) -> [u8; 3] {
        match self {
            Colormap::Viridis => interpolate(&VIRIDIS, v),
            Colormap::WhiteRed => interpolate(&WHITE_RED, v),
        }
    }
}

/// The viridis colour of `v` in `[0, 1]` (clamped; NaN maps to 0) as 8-bit RGB, by linear
/// interpolation between control points.
///
/// ```
/// assert_eq!(grovemap_io::viridis(0.0), [68, 1, 84]);
/// assert_eq!(grovemap_io::viridis(1.0), [253, 231, 37]);
/// ```
pub fn viridis(v: f64) -> [u8; 3] {
    interpolate(&VIRIDIS, v)
}

/// Piecewise-linear interpolation of `v` in `[0, 1]` between evenly spaced control points.
fn interpolate(points: &[[f64; 3]], v: f64) -> [u8; 3] {
    let v = if v.is_nan() { 0.0 } else { v.clamp(0.0, 1.0) };
    let pos = v * (points.len() - 1) as f64;
    let i = (pos.floor() as usize).min(points.len() - 2);
    let f = pos - i as f64;
    let (a, b) = (points[i], points[i + 1]);
    let c = |k: usize| ((a[k] + f * (b[k] - a[k])) * 255.0).round() as u8;
    [c(0), c(1), c(2)]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Relative luminance (Rec. 709 weights on the 8-bit values): a rough lightness proxy.
    fn luma(c: [u8; 3]) -> f64 {
        0.2126 * f64::from(c[0]) + 0.7152 * f64::from(c[1]) + 0.0722 * f64::from(c[2])
    }

    #[test]
    fn both_maps_are_monotone_in_lightness() {
        for (map, rising) in [(Colormap::Viridis, true), (Colormap::WhiteRed, false)] {
            let l: Vec<f64> = (0..=100).map(|k| luma(map.rgb(k as f64 / 100.0))).collect();
            for w in l.windows(2) {
                if rising {
                    assert!(w[1] >= w[0] - 1.0, "{map:?}: {w:?}");
                } else {
                    assert!(w[1] <= w[0] + 1.0, "{map:?}: {w:?}");
                }
            }
        }
    }

    #[test]
    fn out_of_range_and_nan_are_clamped() {
        for map in [Colormap::Viridis, Colormap::WhiteRed] {
            assert_eq!(map.rgb(-3.0), map.rgb(0.0));
            assert_eq!(map.rgb(f64::NAN), map.rgb(0.0));
            assert_eq!(map.rgb(7.0), map.rgb(1.0));
        }
    }
}
