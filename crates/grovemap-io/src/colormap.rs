//! Perceptually uniform colour map for heat maps.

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

/// The viridis colour of `v` in `[0, 1]` (clamped; NaN maps to 0) as 8-bit RGB, by linear
/// interpolation between control points.
///
/// ```
/// assert_eq!(grovemap_io::viridis(0.0), [68, 1, 84]);
/// assert_eq!(grovemap_io::viridis(1.0), [253, 231, 37]);
/// ```
pub fn viridis(v: f64) -> [u8; 3] {
    let v = if v.is_nan() { 0.0 } else { v.clamp(0.0, 1.0) };
    let pos = v * (VIRIDIS.len() - 1) as f64;
    let i = (pos.floor() as usize).min(VIRIDIS.len() - 2);
    let f = pos - i as f64;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    let c = |k: usize| ((a[k] + f * (b[k] - a[k])) * 255.0).round() as u8;
    [c(0), c(1), c(2)]
}
