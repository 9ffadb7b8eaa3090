//! Fitting the regular grid of a plantation to mapped tree positions: the orchard's regularity
//! (paper, Section 4: rows, trees per row, spacings, origin, heading) estimated from the
//! landmarks of a SLAM run without a prior map, so that only what stands near a grid place is
//! taken for a tree.

use nalgebra::{Matrix3, Vector3};

use crate::math::{Point2, Real, Vector2};

/// The chi-square quantile of 2 degrees of freedom at 0.99: the inlier test's level.
const CHI2_2_99: Real = 9.210_340_371_976_184;

/// Nearest neighbours per point whose directions vote for the heading.
const HEADING_NEIGHBOURS: usize = 4;

/// Heading histogram bins over `[0, pi/2)` (1 degree each).
const HEADING_BINS: usize = 90;

/// Settings of [`fit_grid`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridFitConfig {
    /// The spacings `(row_m, tree_m)` when known (between rows, between trees along a row):
    /// only heading and origin are fitted. `None` estimates them too.
    pub spacing_m: Option<(Real, Real)>,
    /// Standard deviation per axis of a tree's offset from its grid place, metres (the
    /// grove's irregularity: "regular geometry plus a Gaussian noise", Section 6).
    pub tree_sd_m: Real,
    /// Fewest points to try a fit with. Default 8.
    pub min_points: usize,
    /// Fewest inliers for the grid to hold. Default 8.
    pub min_inliers: usize,
    /// Smallest share of inliers among the points for the grid to hold. Default 0.4.
    pub min_inlier_share: Real,
    /// Largest share of the plane within the inlier threshold of some grid place (the chance
    /// that a point placed at random is an inlier) for the grid to hold: a fine grid explains
    /// anything. Default 0.1.
    pub max_chance_share: Real,
}

impl GridFitConfig {
    /// Defaults with trees off their places by `tree_sd_m` per axis and the spacings unknown.
    pub fn new(tree_sd_m: Real) -> Self {
        Self {
            spacing_m: None,
            tree_sd_m,
            min_points: 8,
            min_inliers: 8,
            min_inlier_share: 0.4,
            max_chance_share: 0.1,
        }
    }
}

/// Why [`fit_grid`] found no grid: the points are then not taken for a plantation (a park, or
/// too few trees mapped yet).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NoGrid {
    /// Fewer points than [`GridFitConfig::min_points`].
    TooFewPoints {
        /// Points given (finite ones).
        points: usize,
        /// Points needed.
        needed: usize,
    },
    /// Too few points have a neighbour along an axis to estimate a spacing, or a spacing
    /// given is not positive and finite.
    NoSpacing,
    /// The best grid's places are so dense that chance explains the inliers (see
    /// [`GridFitConfig::max_chance_share`]).
    TooFine {
        /// The share of the plane within the inlier threshold of a place.
        chance_share: Real,
    },
    /// Too few inliers, in number or share.
    TooFewInliers {
        /// Inliers of the best grid.
        inliers: usize,
        /// Points fitted.
        points: usize,
    },
}

impl std::fmt::Display for NoGrid {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            NoGrid::TooFewPoints { points, needed } => {
                write!(f, "{points} points, a grid fit needs at least {needed}")
            }
            NoGrid::NoSpacing => write!(f, "no spacing: too few neighbours along the axes"),
            NoGrid::TooFine { chance_share } => write!(
                f,
                "the grid is so fine that {:.0} % of random points would fit it",
                100.0 * chance_share
            ),
            NoGrid::TooFewInliers { inliers, points } => {
                write!(f, "only {inliers} of {points} points near a grid place")
            }
        }
    }
}

/// A grid place: its indices (`tree` along the rows, `row` across them; place `(0, 0)` is
/// [`FittedGrid::origin`]) and world position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridPlace {
    /// Index along the rows (multiples of the tree spacing from the origin).
    pub tree: i64,
    /// Index across the rows (multiples of the row spacing).
    pub row: i64,
    /// The place in the world frame, metres.
    pub position: Point2,
    /// Distance from the query point to the place, metres.
    pub distance_m: Real,
}

/// A regular grid fitted by [`fit_grid`]: place `(tree, row)` is at
/// `origin + tree * s_t * u + row * s_r * v`, with `u = (cos h, sin h)` along the rows and
/// `v = (-sin h, cos h)` across them (the [`crate::RegularGrove`] convention, with no extent:
/// the lattice is infinite, since the mapped trees need not show the plantation's edges).
#[derive(Debug, Clone, PartialEq)]
pub struct FittedGrid {
    /// The rows' direction, radians in `(-pi/2, pi/2]` (a grid is the same turned by pi).
    pub heading_rad: Real,
    /// Spacing between rows, metres.
    pub row_spacing_m: Real,
    /// Spacing between trees along a row, metres.
    pub tree_spacing_m: Real,
    /// The grid place nearest the world origin (the map frame's: a run's first pose).
    pub origin: Point2,
    /// The tree standard deviation the inlier threshold was derived with, metres.
    pub tree_sd_m: Real,
    /// Per point given: its distance to the nearest grid place, metres.
    pub residuals_m: Vec<Real>,
    /// Per point given: whether it is an inlier ([`FittedGrid::inlier_threshold_m`]).
    pub inlier: Vec<bool>,
    /// RMS residual of the inliers, metres.
    pub inlier_rms_m: Real,
}

impl FittedGrid {
    /// The number of inliers.
    pub fn inliers(&self) -> usize {
        self.inlier.iter().filter(|&&b| b).count()
    }

    /// The number of outliers (points given, minus inliers).
    pub fn outliers(&self) -> usize {
        self.inlier.len() - self.inliers()
    }

    /// The inlier threshold for a point whose own position variance is `var_m2` (per axis:
    /// the largest eigenvalue of its covariance): `sqrt(chi2_2(0.99) (sigma_t^2 + var))`, the
    /// 99 % radius of the point's offset from its place when the tree is off its place by
    /// `N(0, sigma_t^2 I)` and the point off the tree by at most `N(0, var I)`; capped at a
    /// quarter of the smaller spacing so that places' disks never touch.
    pub fn inlier_threshold_m(&self, var_m2: Real) -> Real {
        threshold_m(
            self.tree_sd_m,
            var_m2,
            self.row_spacing_m,
            self.tree_spacing_m,
        )
    }

    /// Grid-frame coordinates of `p` relative to the origin: `(along the rows, across)`.
    pub fn to_grid_frame(&self, p: Point2) -> Vector2 {
        let (s, c) = self.heading_rad.sin_cos();
        let d = p - self.origin;
        Vector2::new(c * d.x + s * d.y, -s * d.x + c * d.y)
    }

    /// The world position of place `(tree, row)`.
    pub fn place(&self, tree: i64, row: i64) -> Point2 {
        let (s, c) = self.heading_rad.sin_cos();
        let a = tree as Real * self.tree_spacing_m;
        let b = row as Real * self.row_spacing_m;
        self.origin + Vector2::new(c * a - s * b, s * a + c * b)
    }

    /// The grid place nearest `p`, `O(1)` (rounding in the grid frame).
    pub fn nearest_place(&self, p: Point2) -> GridPlace {
        let q = self.to_grid_frame(p);
        let tree = (q.x / self.tree_spacing_m).round() as i64;
        let row = (q.y / self.row_spacing_m).round() as i64;
        let position = self.place(tree, row);
        GridPlace {
            tree,
            row,
            position,
            distance_m: (p - position).norm(),
        }
    }

    /// Whether `p`, of position variance `var_m2` per axis, is near enough a grid place to be
    /// a tree ([`FittedGrid::inlier_threshold_m`]).
    pub fn is_inlier(&self, p: Point2, var_m2: Real) -> bool {
        self.nearest_place(p).distance_m < self.inlier_threshold_m(var_m2)
    }
}

fn threshold_m(tree_sd_m: Real, var_m2: Real, s_r: Real, s_t: Real) -> Real {
    let var = tree_sd_m * tree_sd_m + var_m2.max(0.0);
    (CHI2_2_99 * var).sqrt().min(0.25 * s_r.min(s_t))
}

/// Fits a regular grid to `points` (position, variance per axis): the trees of an orchard
/// mapped without a prior map, with clutter (weeds, posts) among them.
///
/// 1. **Heading** modulo `pi/2`: every point's 4 nearest neighbours give directions `phi`
///    modulo `pi/2`; the peak of their histogram (1 degree bins, smoothed over 5), refined by
///    the circular mean of `4 phi` within 4 degrees of it. Clutter spreads its votes evenly.
/// 2. **Spacings** (unless given): in that frame, each point's nearest neighbour along each
///    axis (within 10 degrees of it, farther than twice the inlier threshold); the median of
///    those distances per axis. The axis of the smaller spacing is the rows' direction
///    (trees stand closer along a row than rows do); with given spacings both assignments are
///    tried and the one with more inliers is kept.
/// 3. **Origin**: the circular mean of the grid-frame coordinates modulo the spacings.
/// 4. **Refinement**, three times: points within the inlier threshold
///    ([`FittedGrid::inlier_threshold_m`]) of their nearest place get that place's indices;
///    without given spacings the affine lattice `p = o + i a + j b` is fitted to them by least
///    squares (the spacings are `|a|`, `|b|`); then heading and origin by the orthogonal
///    Procrustes fit of the places to the points (closed form).
/// 5. **Holds** if the inliers are at least [`GridFitConfig::min_inliers`] and
///    [`GridFitConfig::min_inlier_share`] of the points and the places' disks cover at most
///    [`GridFitConfig::max_chance_share`] of the plane.
///
/// `O(n^2)` for `n` points (the neighbour search is brute force: a fit is rare, see
/// [`crate::slam::GroveSlam::without_prior`]). Non-finite points are outliers.
///
/// ```
/// use grovemap::{fit_grid, GridFitConfig, Point2};
/// // A 4 x 6 grid, rows 6 m apart, trees 4 m apart, turned by 0.2 rad.
/// let (s, c) = 0.2f64.sin_cos();
/// let mut points = Vec::new();
/// for row in 0..4 {
///     for tree in 0..6 {
///         let (a, b) = (tree as f64 * 4.0, row as f64 * 6.0);
///         points.push((Point2::new(1.0 + c * a - s * b, 2.0 + s * a + c * b), 0.0));
///     }
/// }
/// let g = fit_grid(&points, &GridFitConfig::new(0.1)).unwrap();
/// assert!((g.heading_rad - 0.2).abs() < 1e-6);
/// assert!((g.tree_spacing_m - 4.0).abs() < 1e-6 && (g.row_spacing_m - 6.0).abs() < 1e-6);
/// assert_eq!(g.inliers(), 24);
/// ```
pub fn fit_grid(points: &[(Point2, Real)], config: &GridFitConfig) -> Result<FittedGrid, NoGrid> {
    let finite: Vec<(Point2, Real)> = points
        .iter()
        .copied()
        .filter(|(p, v)| p.x.is_finite() && p.y.is_finite() && v.is_finite())
        .collect();
    if finite.len() < config.min_points.max(3) {
        return Err(NoGrid::TooFewPoints {
            points: finite.len(),
            needed: config.min_points.max(3),
        });
    }
    if let Some((r, t)) = config.spacing_m
        && !(r.is_finite() && t.is_finite() && r > 0.0 && t > 0.0)
    {
        return Err(NoGrid::NoSpacing);
    }
    let pos: Vec<Point2> = finite.iter().map(|x| x.0).collect();
    let h0 = heading_mod_quarter(&pos);
    // The typical inlier threshold (no point variance): the spacing search's resolution.
    let tau0 = (CHI2_2_99 * config.tree_sd_m * config.tree_sd_m).sqrt();
    let candidates: Vec<(Real, Real, Real)> = match config.spacing_m {
        Some((r, t)) => vec![(h0, r, t), (h0 + std::f64::consts::FRAC_PI_2, r, t)],
        None => {
            let (su, sv) = axis_spacings(&pos, h0, 2.0 * tau0).ok_or(NoGrid::NoSpacing)?;
            if su <= sv {
                vec![(h0, sv, su)]
            } else {
                vec![(h0 + std::f64::consts::FRAC_PI_2, su, sv)]
            }
        }
    };
    let mut best: Option<FittedGrid> = None;
    for (h, s_r, s_t) in candidates {
        let g = refine(&finite, config, h, s_r, s_t);
        if best.as_ref().is_none_or(|b| g.inliers() > b.inliers()) {
            best = Some(g);
        }
    }
    let Some(mut g) = best else {
        return Err(NoGrid::NoSpacing);
    };
    // Put non-finite points back as outliers, in the caller's order.
    if finite.len() != points.len() {
        let mut k = 0;
        let (mut res, mut inl) = (Vec::new(), Vec::new());
        for (p, v) in points {
            if p.x.is_finite() && p.y.is_finite() && v.is_finite() {
                res.push(g.residuals_m[k]);
                inl.push(g.inlier[k]);
                k += 1;
            } else {
                res.push(Real::INFINITY);
                inl.push(false);
            }
        }
        g.residuals_m = res;
        g.inlier = inl;
    }
    let tau = g.inlier_threshold_m(0.0);
    let chance_share = std::f64::consts::PI * tau * tau / (g.row_spacing_m * g.tree_spacing_m);
    if chance_share > config.max_chance_share {
        return Err(NoGrid::TooFine { chance_share });
    }
    let inliers = g.inliers();
    if inliers < config.min_inliers
        || (inliers as Real) < config.min_inlier_share * points.len() as Real
    {
        return Err(NoGrid::TooFewInliers {
            inliers,
            points: points.len(),
        });
    }
    Ok(g)
}

/// Step 1 of [`fit_grid`]: the dominant direction modulo `pi/2`, in `[0, pi/2)`.
fn heading_mod_quarter(pos: &[Point2]) -> Real {
    let quarter = std::f64::consts::FRAC_PI_2;
    let mut angles = Vec::new();
    let mut near: Vec<(Real, usize)> = Vec::with_capacity(pos.len());
    for (i, p) in pos.iter().enumerate() {
        near.clear();
        near.extend(
            pos.iter()
                .enumerate()
                .filter(|&(j, q)| j != i && (q - p).norm_squared() > 0.0)
                .map(|(j, q)| ((q - p).norm_squared(), j)),
        );
        let k = HEADING_NEIGHBOURS.min(near.len());
        if k == 0 {
            continue;
        }
        near.select_nth_unstable_by(k - 1, |a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        for &(_, j) in &near[..k] {
            let d = pos[j] - p;
            angles.push(d.y.atan2(d.x).rem_euclid(quarter));
        }
    }
    let bin_w = quarter / HEADING_BINS as Real;
    let mut hist = [0u32; HEADING_BINS];
    for &a in &angles {
        hist[((a / bin_w) as usize).min(HEADING_BINS - 1)] += 1;
    }
    let smooth = |b: usize| -> u32 {
        (0..5)
            .map(|k| hist[(b + HEADING_BINS + k - 2) % HEADING_BINS])
            .sum()
    };
    let peak = (0..HEADING_BINS)
        .max_by(|&a, &b| smooth(a).cmp(&smooth(b)).then(b.cmp(&a)))
        .unwrap_or(0);
    let centre = (peak as Real + 0.5) * bin_w;
    let window = 4f64.to_radians();
    let (mut s, mut c) = (0.0, 0.0);
    for &a in &angles {
        let d = (a - centre + quarter / 2.0).rem_euclid(quarter) - quarter / 2.0;
        if d.abs() <= window {
            s += (4.0 * a).sin();
            c += (4.0 * a).cos();
        }
    }
    if s == 0.0 && c == 0.0 {
        return centre;
    }
    (s.atan2(c) / 4.0).rem_euclid(quarter)
}

/// Step 2 of [`fit_grid`]: the median nearest-neighbour distance along `u = (cos h, sin h)`
/// and along `v`, or `None` if fewer than 3 points have such a neighbour on either axis.
fn axis_spacings(pos: &[Point2], h: Real, min_m: Real) -> Option<(Real, Real)> {
    let (s, c) = h.sin_cos();
    let q: Vec<(Real, Real)> = pos
        .iter()
        .map(|p| (c * p.x + s * p.y, -s * p.x + c * p.y))
        .collect();
    let tan = 10f64.to_radians().tan();
    let (mut du, mut dv) = (Vec::new(), Vec::new());
    for (i, a) in q.iter().enumerate() {
        let (mut bu, mut bv) = (Real::INFINITY, Real::INFINITY);
        for (j, b) in q.iter().enumerate() {
            if i == j {
                continue;
            }
            let (dx, dy) = ((b.0 - a.0).abs(), (b.1 - a.1).abs());
            if dx > min_m && dy <= tan * dx {
                bu = bu.min(dx);
            }
            if dy > min_m && dx <= tan * dy {
                bv = bv.min(dy);
            }
        }
        if bu.is_finite() {
            du.push(bu);
        }
        if bv.is_finite() {
            dv.push(bv);
        }
    }
    Some((median(&mut du)?, median(&mut dv)?))
}

fn median(v: &mut [Real]) -> Option<Real> {
    if v.len() < 3 {
        return None;
    }
    v.sort_by(Real::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

/// Steps 3 and 4 of [`fit_grid`] from a heading and spacings.
fn refine(
    points: &[(Point2, Real)],
    config: &GridFitConfig,
    h: Real,
    s_r: Real,
    s_t: Real,
) -> FittedGrid {
    let mut g = FittedGrid {
        heading_rad: h,
        row_spacing_m: s_r,
        tree_spacing_m: s_t,
        origin: Point2::origin(),
        tree_sd_m: config.tree_sd_m,
        residuals_m: Vec::new(),
        inlier: Vec::new(),
        inlier_rms_m: 0.0,
    };
    // Origin: circular means of the grid-frame coordinates modulo the spacings.
    let tau_pi = 2.0 * std::f64::consts::PI;
    let (mut sa, mut ca, mut sb, mut cb) = (0.0, 0.0, 0.0, 0.0);
    for (p, _) in points {
        let q = g.to_grid_frame(*p);
        let (pa, pb) = (tau_pi * q.x / s_t, tau_pi * q.y / s_r);
        sa += pa.sin();
        ca += pa.cos();
        sb += pb.sin();
        cb += pb.cos();
    }
    let a0 = sa.atan2(ca) / tau_pi * s_t;
    let b0 = sb.atan2(cb) / tau_pi * s_r;
    g.origin = g.place(0, 0) + {
        let (s, c) = h.sin_cos();
        Vector2::new(c * a0 - s * b0, s * a0 + c * b0)
    };
    for _ in 0..3 {
        let assigned: Vec<(Point2, i64, i64)> = points
            .iter()
            .filter_map(|&(p, v)| {
                let place = g.nearest_place(p);
                (place.distance_m < g.inlier_threshold_m(v)).then_some((p, place.tree, place.row))
            })
            .collect();
        if assigned.len() < 4 {
            break;
        }
        if config.spacing_m.is_none()
            && let Some((s_t2, s_r2)) = affine_spacings(&assigned)
        {
            g.tree_spacing_m = s_t2;
            g.row_spacing_m = s_r2;
        }
        procrustes(&mut g, &assigned);
    }
    // The origin: the place nearest the world origin; heading in (-pi/2, pi/2].
    let o = g.nearest_place(Point2::origin());
    g.origin = o.position;
    if g.heading_rad > std::f64::consts::FRAC_PI_2 {
        g.heading_rad -= std::f64::consts::PI;
    } else if g.heading_rad <= -std::f64::consts::FRAC_PI_2 {
        g.heading_rad += std::f64::consts::PI;
    }
    g.residuals_m = points
        .iter()
        .map(|&(p, _)| g.nearest_place(p).distance_m)
        .collect();
    g.inlier = points
        .iter()
        .zip(&g.residuals_m)
        .map(|(&(_, v), &r)| r < g.inlier_threshold_m(v))
        .collect();
    let (mut ss, mut n) = (0.0, 0usize);
    for (r, &i) in g.residuals_m.iter().zip(&g.inlier) {
        if i {
            ss += r * r;
            n += 1;
        }
    }
    g.inlier_rms_m = if n > 0 { (ss / n as Real).sqrt() } else { 0.0 };
    g
}

/// Least squares `p = o + i a + j b` over assigned points: `(|a|, |b|)`, or `None` if the
/// indices do not span two directions.
fn affine_spacings(assigned: &[(Point2, i64, i64)]) -> Option<(Real, Real)> {
    let mut ata = Matrix3::<Real>::zeros();
    let mut atx = Vector3::<Real>::zeros();
    let mut aty = Vector3::<Real>::zeros();
    for &(p, i, j) in assigned {
        let r = Vector3::new(1.0, i as Real, j as Real);
        ata += r * r.transpose();
        atx += r * p.x;
        aty += r * p.y;
    }
    // Singular or nearly (all points in one row): no spacing across it.
    if ata.determinant().abs() < 1e-9 * ata.norm().powi(3) {
        return None;
    }
    let inv = ata.try_inverse()?;
    let (cx, cy) = (inv * atx, inv * aty);
    let a = Vector2::new(cx[1], cy[1]).norm();
    let b = Vector2::new(cx[2], cy[2]).norm();
    (a.is_finite() && b.is_finite() && a > 0.0 && b > 0.0).then_some((a, b))
}

/// Heading and origin by the orthogonal Procrustes fit of the places `q = (i s_t, j s_r)` to
/// the points: `h = atan2(sum q' x p', sum q' . p')` over centred coordinates,
/// `o = mean p - R(h) mean q`.
fn procrustes(g: &mut FittedGrid, assigned: &[(Point2, i64, i64)]) {
    // Indices are relative to the current origin, which moves: express q in the current
    // frame's indices, then the new origin is the image of index (0, 0).
    let n = assigned.len() as Real;
    let q: Vec<Vector2> = assigned
        .iter()
        .map(|&(_, i, j)| Vector2::new(i as Real * g.tree_spacing_m, j as Real * g.row_spacing_m))
        .collect();
    let pm = assigned
        .iter()
        .fold(Vector2::zeros(), |acc, a| acc + a.0.coords)
        / n;
    let qm = q.iter().fold(Vector2::zeros(), |acc, v| acc + v) / n;
    let (mut sx, mut sd) = (0.0, 0.0);
    for (a, qv) in assigned.iter().zip(&q) {
        let pp = a.0.coords - pm;
        let qq = qv - qm;
        sd += qq.dot(&pp);
        sx += qq.x * pp.y - qq.y * pp.x;
    }
    if sx == 0.0 && sd == 0.0 {
        return;
    }
    let h = sx.atan2(sd);
    let (s, c) = h.sin_cos();
    let rq = Vector2::new(c * qm.x - s * qm.y, s * qm.x + c * qm.y);
    g.heading_rad = h;
    g.origin = Point2::from(pm - rq);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn too_few_points_and_bad_spacing_are_reported() {
        let p = [(Point2::new(0.0, 0.0), 0.0); 3];
        assert!(matches!(
            fit_grid(&p, &GridFitConfig::new(0.1)),
            Err(NoGrid::TooFewPoints { points: 3, .. })
        ));
        let p: Vec<_> = (0..10)
            .map(|i| (Point2::new(i as Real * 4.0, 0.0), 0.0))
            .collect();
        let mut c = GridFitConfig::new(0.1);
        c.spacing_m = Some((6.0, -1.0));
        assert_eq!(fit_grid(&p, &c), Err(NoGrid::NoSpacing));
    }

    #[test]
    fn nearest_place_rounds_in_the_grid_frame() {
        let g = FittedGrid {
            heading_rad: std::f64::consts::FRAC_PI_2,
            row_spacing_m: 6.0,
            tree_spacing_m: 4.0,
            origin: Point2::new(1.0, 1.0),
            tree_sd_m: 0.1,
            residuals_m: vec![],
            inlier: vec![],
            inlier_rms_m: 0.0,
        };
        // Along the rows is +y, across is -x.
        let p = g.nearest_place(Point2::new(-5.0 + 0.2, 9.0 + 0.1));
        assert_eq!((p.tree, p.row), (2, 1));
        assert!((p.position - Point2::new(-5.0, 9.0)).norm() < 1e-12);
        assert!(g.is_inlier(Point2::new(-5.1, 9.0), 0.0));
        assert!(!g.is_inlier(Point2::new(-3.0, 9.0), 0.0));
        // sqrt(9.21 * 0.01) = 0.303 m, below the cap of 1 m.
        assert!((g.inlier_threshold_m(0.0) - 0.30349).abs() < 1e-4);
    }
}
