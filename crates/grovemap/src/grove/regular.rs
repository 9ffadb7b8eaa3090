//! The regular plantation: rows of equally spaced trees, with missing trees and bounded
//! per-tree corrections.

use super::{MAX_COORDINATE_M, NearestTree, TreeDistance, TreeId};
use crate::error::{Error, Result, finite, positive};
use crate::math::{Point2, Real, Vector2};

/// Distance between rows in the paper's olive grove (Fig. 2), metres.
pub const PAPER_ROW_SPACING_M: Real = 6.0;

/// Distance between trees along a row in the paper's olive grove (Fig. 2), metres.
pub const PAPER_TREE_SPACING_M: Real = 4.0;

/// The plain-data description of a regular grove, validated by [`RegularGrove::new`].
///
/// Tree `k` of row `r` (both from 0) stands nominally at
/// `origin + k * tree_spacing_m * u + r * row_spacing_m * v`, where `u = (cos h, sin h)` is the
/// row direction for the heading `h = heading_rad` and `v = (-sin h, cos h)` points to the next
/// row (90 degrees counter-clockwise from `u`). So `origin` is tree 0 of row 0 and the grid frame
/// has its x axis along the rows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroveLayout {
    /// Number of rows (at least 1).
    pub rows: u32,
    /// Number of tree places in every row (at least 1).
    pub trees_per_row: u32,
    /// Distance between neighbouring rows, metres (positive).
    pub row_spacing_m: Real,
    /// Distance between neighbouring trees of a row, metres (positive).
    pub tree_spacing_m: Real,
    /// World position of tree 0 of row 0, metres.
    pub origin: Point2,
    /// Direction of the rows, radians counter-clockwise from the world x axis.
    pub heading_rad: Real,
    /// Trunk radius, metres (zero or positive).
    pub trunk_radius_m: Real,
}

impl GroveLayout {
    /// The paper's grove geometry (Fig. 2: 6 m between rows, 4 m between trees) with `rows`
    /// rows of `trees_per_row` trees, tree 0 of row 0 at the world origin, rows along +x and
    /// point trunks (set [`GroveLayout::trunk_radius_m`] for real ones).
    ///
    /// ```
    /// use grovemap::GroveLayout;
    /// let layout = GroveLayout { trunk_radius_m: 0.15, ..GroveLayout::paper(10, 25) };
    /// assert_eq!((layout.row_spacing_m, layout.tree_spacing_m), (6.0, 4.0));
    /// ```
    pub fn paper(rows: u32, trees_per_row: u32) -> Self {
        Self {
            rows,
            trees_per_row,
            row_spacing_m: PAPER_ROW_SPACING_M,
            tree_spacing_m: PAPER_TREE_SPACING_M,
            origin: Point2::origin(),
            heading_rad: 0.0,
            trunk_radius_m: 0.0,
        }
    }
}

/// Which tree places of a row hold a tree.
#[derive(Debug, Clone, PartialEq)]
enum RowTrees {
    /// Every place.
    Full,
    /// Only these places, sorted ascending (possibly none).
    Partial(Vec<u32>),
}

/// A regular grove (paper, Section 4 and Fig. 2) with missing trees and per-tree corrections,
/// answering nearest-tree queries in `O(1)` when few trees are missing.
///
/// The actual position of a tree is its nominal lattice position (see [`GroveLayout`]) plus its
/// correction (world frame, metres; zero unless set). Let `e` be the largest correction length
/// ([`RegularGrove::correction_bound_m`]). A query transforms the point into the grid frame,
/// starts at the nearest row and walks rows outwards in both directions, and in each row walks
/// the present trees outwards from the point's position along the row; a direction stops as
/// soon as the nominal distance minus `e` (a lower bound of the actual distance of every tree
/// further on) is no better than the best tree found. The answer is therefore exact for any
/// corrections and any pattern of missing trees, and costs a handful of trees when `e` is small
/// against the spacings: about 6 trees for the paper's grid. Missing trees cost nothing extra
/// within a row (each row keeps its present trees sorted and is entered by binary search); only
/// long runs of entirely empty rows are walked one by one.
///
/// [`NearestTree::nearest_tree_within`] with a radius small against the spacings (the
/// classification threshold `r + delta`) takes a faster path: it computes the window of
/// lattice places whose nominal position is within `radius + e` on both grid axes (usually 0 to
/// 2 places) and checks each against a bitmap of missing trees; it falls back to the walk when
/// that window would hold more than 24 places.
///
/// ```
/// use grovemap::{GroveLayout, NearestTree, Point2, RegularGrove, Vector2};
/// let grove = RegularGrove::new(GroveLayout { trunk_radius_m: 0.2, ..GroveLayout::paper(3, 5) })?
///     .with_missing(&[(1, 2)])?;
/// let mut corrections = vec![Vector2::zeros(); grove.place_count()];
/// corrections[grove.id(0, 1)?.0 as usize] = Vector2::new(0.1, -0.05); // surveyed offset
/// let grove = grove.with_corrections(&corrections)?;
///
/// let near = grove.nearest_tree(Point2::new(4.0, 0.5)).unwrap();
/// assert_eq!(grove.row_tree(near.id), Some((0, 1)));
/// assert!((near.distance_m - Point2::new(4.0, 0.5).coords.metric_distance(&Vector2::new(4.1, -0.05))).abs() < 1e-12);
/// // Tree 2 of row 1, at (8, 6), is missing: the nearest of its neighbours answers.
/// let near = grove.nearest_tree(Point2::new(8.0, 6.0)).unwrap();
/// assert!((near.distance_m - 4.0).abs() < 1e-12);
/// # Ok::<(), grovemap::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct RegularGrove {
    layout: GroveLayout,
    /// `(cos h, sin h)` of the heading.
    cos_h: Real,
    sin_h: Real,
    rows: Vec<RowTrees>,
    /// Corrections in the grid frame, by id; empty when all are zero.
    corrections_g: Vec<[Real; 2]>,
    /// An upper bound of every correction's length, metres.
    correction_bound_m: Real,
    present: usize,
    /// One bit per place, set when the tree is missing; empty when none is.
    missing_bits: Vec<u64>,
    /// `1 / row_spacing_m` and `1 / tree_spacing_m`.
    inv_row_spacing: Real,
    inv_tree_spacing: Real,
}

/// The most tree places (`rows * trees_per_row`) a [`RegularGrove`] may have: 2^24, about
/// 16.8 million trees (40,000 ha at the paper's 6 m x 4 m).
pub const MAX_TREE_PLACES: u64 = 1 << 24;

impl RegularGrove {
    /// A grove with every tree present and no corrections.
    ///
    /// At most [`MAX_TREE_PLACES`] places: per-tree corrections and missing trees are kept per
    /// place, so the bound keeps a grove read from a (possibly damaged) file to a few hundred
    /// megabytes.
    ///
    /// Errors: [`Error::InvalidParameter`] if a count is zero, the grove has more than
    /// [`MAX_TREE_PLACES`] places, a spacing is not positive and finite or the trunk radius is negative or not
    /// finite; [`Error::NonFinite`] or [`Error::OutOfRange`] (beyond [`MAX_COORDINATE_M`]) for
    /// the origin and heading.
    pub fn new(layout: GroveLayout) -> Result<Self> {
        let places = u64::from(layout.rows) * u64::from(layout.trees_per_row);
        if layout.rows == 0 || layout.trees_per_row == 0 || places > MAX_TREE_PLACES {
            return Err(Error::InvalidParameter {
                name: "rows * trees_per_row",
                value: places as f64,
                expected: "between 1 and 2^24 tree places",
            });
        }
        positive("row_spacing_m", layout.row_spacing_m)?;
        positive("tree_spacing_m", layout.tree_spacing_m)?;
        if !(layout.trunk_radius_m >= 0.0 && layout.trunk_radius_m.is_finite()) {
            return Err(Error::InvalidParameter {
                name: "trunk_radius_m",
                value: layout.trunk_radius_m,
                expected: "a finite number >= 0",
            });
        }
        for (what, v) in [
            ("grove origin x", layout.origin.x),
            ("grove origin y", layout.origin.y),
        ] {
            finite(what, v)?;
            if v.abs() > MAX_COORDINATE_M {
                return Err(Error::OutOfRange {
                    what,
                    value: v,
                    limit: MAX_COORDINATE_M,
                });
            }
        }
        finite("grove heading", layout.heading_rad)?;
        let (sin_h, cos_h) = layout.heading_rad.sin_cos();
        Ok(Self {
            layout,
            cos_h,
            sin_h,
            rows: vec![RowTrees::Full; layout.rows as usize],
            corrections_g: Vec::new(),
            correction_bound_m: 0.0,
            present: places as usize,
            missing_bits: Vec::new(),
            inv_row_spacing: 1.0 / layout.row_spacing_m,
            inv_tree_spacing: 1.0 / layout.tree_spacing_m,
        })
    }

    /// The same grove with the trees at these `(row, tree)` places removed (repeats are
    /// harmless). `O(m * trees_per_row)` for `m` places.
    ///
    /// Errors: [`Error::IndexOutOfRange`] for a row or tree index outside the grove.
    pub fn with_missing(mut self, places: &[(u32, u32)]) -> Result<Self> {
        let k_max = self.layout.trees_per_row;
        for &(r, k) in places {
            if r >= self.layout.rows {
                return Err(Error::IndexOutOfRange {
                    what: "grove row",
                    index: r as usize,
                    len: self.layout.rows as usize,
                });
            }
            if k >= k_max {
                return Err(Error::IndexOutOfRange {
                    what: "tree of a grove row",
                    index: k as usize,
                    len: k_max as usize,
                });
            }
            let row = &mut self.rows[r as usize];
            if let RowTrees::Full = row {
                *row = RowTrees::Partial((0..k_max).collect());
            }
            if let RowTrees::Partial(ks) = row
                && let Ok(i) = ks.binary_search(&k)
            {
                ks.remove(i);
                self.present -= 1;
                if self.missing_bits.is_empty() {
                    self.missing_bits = vec![0; self.place_count().div_ceil(64)];
                }
                let id = (r * k_max + k) as usize;
                self.missing_bits[id / 64] |= 1 << (id % 64);
            }
        }
        Ok(self)
    }

    /// The same grove with a correction (world frame, metres) for every tree place, indexed by
    /// [`TreeId`] (so `corrections.len()` must be [`RegularGrove::place_count`]); corrections of
    /// missing places are kept but unused. Replaces earlier corrections.
    ///
    /// Errors: [`Error::LengthMismatch`]; [`Error::NonFinite`] for a non-finite component;
    /// [`Error::OutOfRange`] for a correction longer than [`MAX_COORDINATE_M`].
    pub fn with_corrections(mut self, corrections_m: &[Vector2]) -> Result<Self> {
        if corrections_m.len() != self.place_count() {
            return Err(Error::LengthMismatch {
                what: "tree corrections",
                expected: self.place_count(),
                got: corrections_m.len(),
            });
        }
        let mut g = Vec::with_capacity(corrections_m.len());
        let mut bound: Real = 0.0;
        for c in corrections_m {
            let cg = self.check_correction(*c)?;
            bound = bound.max(c.norm());
            g.push(cg);
        }
        self.corrections_g = g;
        self.correction_bound_m = bound;
        Ok(self)
    }

    /// Sets the correction of one tree place (world frame, metres), for example after a SLAM
    /// update. `O(1)`, except that the first correction of a grove without any allocates the
    /// table (`O(rows * trees_per_row)`). The correction bound only grows here; use
    /// [`RegularGrove::with_corrections`] to tighten it.
    ///
    /// Errors: [`Error::IndexOutOfRange`] for an id outside the grove; as
    /// [`RegularGrove::with_corrections`] for the value.
    pub fn set_correction(&mut self, id: TreeId, correction_m: Vector2) -> Result<()> {
        let i = id.0 as usize;
        if i >= self.place_count() {
            return Err(Error::IndexOutOfRange {
                what: "tree id",
                index: i,
                len: self.place_count(),
            });
        }
        let cg = self.check_correction(correction_m)?;
        if self.corrections_g.is_empty() {
            self.corrections_g = vec![[0.0; 2]; self.place_count()];
        }
        self.corrections_g[i] = cg;
        self.correction_bound_m = self.correction_bound_m.max(correction_m.norm());
        Ok(())
    }

    fn check_correction(&self, c: Vector2) -> Result<[Real; 2]> {
        finite("tree correction x", c.x)?;
        finite("tree correction y", c.y)?;
        let n = c.norm();
        if n > MAX_COORDINATE_M {
            return Err(Error::OutOfRange {
                what: "tree correction length",
                value: n,
                limit: MAX_COORDINATE_M,
            });
        }
        Ok(self.world_to_grid_vector(c.x, c.y))
    }

    /// The layout the grove was built from.
    pub fn layout(&self) -> &GroveLayout {
        &self.layout
    }

    /// The number of tree places, `rows * trees_per_row` (present or missing).
    pub fn place_count(&self) -> usize {
        self.layout.rows as usize * self.layout.trees_per_row as usize
    }

    /// The largest correction length, metres (an upper bound after
    /// [`RegularGrove::set_correction`]).
    pub fn correction_bound_m(&self) -> Real {
        self.correction_bound_m
    }

    /// The id of tree `tree` of row `row`: `row * trees_per_row + tree`.
    ///
    /// Errors: [`Error::IndexOutOfRange`].
    pub fn id(&self, row: u32, tree: u32) -> Result<TreeId> {
        if row >= self.layout.rows {
            return Err(Error::IndexOutOfRange {
                what: "grove row",
                index: row as usize,
                len: self.layout.rows as usize,
            });
        }
        if tree >= self.layout.trees_per_row {
            return Err(Error::IndexOutOfRange {
                what: "tree of a grove row",
                index: tree as usize,
                len: self.layout.trees_per_row as usize,
            });
        }
        Ok(TreeId(row * self.layout.trees_per_row + tree))
    }

    /// The `(row, tree)` place of an id, or `None` if the id is outside the grove.
    pub fn row_tree(&self, id: TreeId) -> Option<(u32, u32)> {
        let k = self.layout.trees_per_row;
        if (id.0 as usize) < self.place_count() {
            Some((id.0 / k, id.0 % k))
        } else {
            None
        }
    }

    /// Whether a tree stands at this place (`false` for ids outside the grove).
    pub fn is_present(&self, id: TreeId) -> bool {
        let i = id.0 as usize;
        i < self.place_count() && !self.is_missing_place(i)
    }

    #[inline]
    fn is_missing_place(&self, i: usize) -> bool {
        self.missing_bits
            .get(i / 64)
            .is_some_and(|w| w & (1 << (i % 64)) != 0)
    }

    /// The nominal (uncorrected) world position of a tree place, present or not, or `None` if
    /// the id is outside the grove.
    pub fn nominal_position(&self, id: TreeId) -> Option<Point2> {
        let (r, k) = self.row_tree(id)?;
        let gx = f64::from(k) * self.layout.tree_spacing_m;
        let gy = f64::from(r) * self.layout.row_spacing_m;
        Some(self.grid_to_world(gx, gy))
    }

    /// The position of a point in the grid frame: metres along the rows from tree 0 of row 0
    /// (x) and across them towards row 1 (y).
    pub fn to_grid_frame(&self, p: Point2) -> Point2 {
        let [x, y] =
            self.world_to_grid_vector(p.x - self.layout.origin.x, p.y - self.layout.origin.y);
        Point2::new(x, y)
    }

    fn world_to_grid_vector(&self, dx: Real, dy: Real) -> [Real; 2] {
        [
            self.cos_h * dx + self.sin_h * dy,
            -self.sin_h * dx + self.cos_h * dy,
        ]
    }

    fn grid_to_world(&self, gx: Real, gy: Real) -> Point2 {
        Point2::new(
            self.layout.origin.x + self.cos_h * gx - self.sin_h * gy,
            self.layout.origin.y + self.sin_h * gx + self.cos_h * gy,
        )
    }

    /// A bounded query by exhaustive look at the lattice window that can hold a tree closer
    /// than `max_m`: trees outside it are nominally farther than `max_m + e` along an axis.
    /// `None` inside means "no tree"; the outer `None` means the window is too large to be the
    /// fast path.
    #[inline]
    fn search_window(&self, g: Point2, max_m: Real) -> Option<Option<TreeDistance>> {
        const MAX_WINDOW_PLACES: u64 = 24;
        let reach = (max_m + self.correction_bound_m) * (1.0 + 1e-12) + 1e-12;
        let last_row = f64::from(self.layout.rows - 1);
        let last_tree = f64::from(self.layout.trees_per_row - 1);
        let Some((r_lo, r_hi)) =
            index_window(g.y - reach, g.y + reach, self.inv_row_spacing, last_row)
        else {
            return Some(None);
        };
        let Some((k_lo, k_hi)) =
            index_window(g.x - reach, g.x + reach, self.inv_tree_spacing, last_tree)
        else {
            return Some(None);
        };
        if u64::from(r_hi - r_lo + 1) * u64::from(k_hi - k_lo + 1) > MAX_WINDOW_PLACES {
            return None;
        }
        let k_n = self.layout.trees_per_row;
        let mut best2 = max_m * max_m;
        let mut best = None;
        for r in r_lo..=r_hi {
            let dy = g.y - f64::from(r) * self.layout.row_spacing_m;
            for k in k_lo..=k_hi {
                let id = r * k_n + k;
                let dx = g.x - f64::from(k) * self.layout.tree_spacing_m;
                let d2 = match self.corrections_g.get(id as usize) {
                    None => dx * dx + dy * dy,
                    Some([cx, cy]) => {
                        let (ax, ay) = (dx - cx, dy - cy);
                        ax * ax + ay * ay
                    }
                };
                if d2 < best2 && !self.is_missing_place(id as usize) {
                    best2 = d2;
                    best = Some(TreeId(id));
                }
            }
        }
        Some(best.map(|id| TreeDistance {
            id,
            distance_m: best2.sqrt(),
        }))
    }

    /// The search behind both queries: the best tree with squared grid-frame distance below
    /// `best2` (which may be infinite).
    fn search(&self, p: Point2, mut best2: Real) -> Option<TreeDistance> {
        if !(p.x.is_finite() && p.y.is_finite()) || self.present == 0 {
            return None;
        }
        let g = self.to_grid_frame(p);
        let s_r = self.layout.row_spacing_m;
        let s_t = self.layout.tree_spacing_m;
        let n_rows = i64::from(self.layout.rows);
        // A little slack keeps the pruning safe against rounding when corrections exist;
        // without corrections the bound and the distance are the same expression.
        let e = if self.correction_bound_m > 0.0 {
            self.correction_bound_m * (1.0 + 1e-12) + 1e-9
        } else {
            0.0
        };
        let x_last = f64::from(self.layout.trees_per_row - 1) * s_t;
        let dx_ext = (-g.x).max(g.x - x_last).max(0.0);
        let mut state = Search {
            best2,
            bound2: prune_bound(best2, e),
            e,
            best: None,
        };
        let r0 = ((g.y / s_r).round() as i64).clamp(0, n_rows - 1);
        // Rows at and above r0, then below: the across-row distance grows in each direction,
        // so each walk stops at the first row that cannot hold a better tree.
        let row_may_help = |r: i64, st: &Search| {
            let dy = g.y - r as f64 * s_r;
            (dy * dy + dx_ext * dx_ext < st.bound2).then_some(dy)
        };
        for r in r0..n_rows {
            let Some(dy) = row_may_help(r, &state) else {
                break;
            };
            self.search_row(r as u32, g, dy, &mut state);
        }
        for r in (0..r0).rev() {
            let Some(dy) = row_may_help(r, &state) else {
                break;
            };
            self.search_row(r as u32, g, dy, &mut state);
        }
        best2 = state.best2;
        state.best.map(|id| TreeDistance {
            id,
            distance_m: best2.sqrt(),
        })
    }

    fn search_row(&self, r: u32, g: Point2, dy: Real, st: &mut Search) {
        let s_t = self.layout.tree_spacing_m;
        let k_n = self.layout.trees_per_row;
        let base = r * k_n;
        match &self.rows[r as usize] {
            RowTrees::Full => {
                // Places with k * s_t <= g.x are to the left; clamping first keeps the cast exact.
                let split = ((g.x / s_t).floor().clamp(-1.0, f64::from(k_n) - 1.0) + 1.0) as u32;
                for k in (0..split).rev() {
                    if !self.visit(base, k, g, dy, st) {
                        break;
                    }
                }
                for k in split..k_n {
                    if !self.visit(base, k, g, dy, st) {
                        break;
                    }
                }
            }
            RowTrees::Partial(ks) => {
                let split = ks.partition_point(|&k| f64::from(k) * s_t <= g.x);
                for &k in ks[..split].iter().rev() {
                    if !self.visit(base, k, g, dy, st) {
                        break;
                    }
                }
                for &k in &ks[split..] {
                    if !self.visit(base, k, g, dy, st) {
                        break;
                    }
                }
            }
        }
    }

    /// Examines tree `k` of the row starting at id `base`; returns `false` when it and every
    /// tree further along the same direction are too far to matter.
    #[inline]
    fn visit(&self, base: u32, k: u32, g: Point2, dy: Real, st: &mut Search) -> bool {
        let dx = g.x - f64::from(k) * self.layout.tree_spacing_m;
        let nominal2 = dx * dx + dy * dy;
        if nominal2 >= st.bound2 {
            return false;
        }
        let id = base + k;
        let d2 = match self.corrections_g.get(id as usize) {
            None => nominal2,
            Some([cx, cy]) => {
                let (ax, ay) = (dx - cx, dy - cy);
                ax * ax + ay * ay
            }
        };
        if d2 < st.best2 {
            st.best2 = d2;
            st.bound2 = prune_bound(d2, st.e);
            st.best = Some(TreeId(id));
        }
        true
    }
}

/// The running state of one query.
struct Search {
    best2: Real,
    /// Nominal squared distances at or beyond this cannot beat `best2`.
    bound2: Real,
    e: Real,
    best: Option<TreeId>,
}

/// The lattice indices `i` in `0..=last` with `lo <= i * spacing <= hi`, given `1 / spacing`:
/// `ceil(lo / spacing)..=floor(hi / spacing)` clamped, or `None` if there are none. Computed by
/// truncating clamped non-negative values, which avoids `floor`/`ceil` calls on targets
/// without a rounding instruction.
#[inline]
fn index_window(lo: Real, hi: Real, inv_spacing: Real, last: Real) -> Option<(u32, u32)> {
    let b = hi * inv_spacing;
    if b.is_nan() || b < 0.0 {
        return None;
    }
    let i_hi = b.min(last) as u32;
    let a = (lo * inv_spacing).clamp(0.0, last);
    let t = a as u32;
    let i_lo = if f64::from(t) < a { t + 1 } else { t };
    (i_lo <= i_hi).then_some((i_lo, i_hi))
}

/// `(sqrt(best2) + e)^2`: trees whose nominal distance is at least `sqrt(best2) + e` are at
/// least `sqrt(best2)` away after a correction of length at most `e`.
#[inline]
fn prune_bound(best2: Real, e: Real) -> Real {
    if e == 0.0 {
        best2
    } else {
        let b = best2.sqrt() + e;
        b * b
    }
}

impl NearestTree for RegularGrove {
    fn nearest_tree(&self, p: Point2) -> Option<TreeDistance> {
        self.search(p, Real::INFINITY)
    }

    #[inline]
    fn nearest_tree_within(&self, p: Point2, max_distance_m: Real) -> Option<TreeDistance> {
        if max_distance_m.is_nan() || max_distance_m <= 0.0 {
            return None;
        }
        if !(p.x.is_finite() && p.y.is_finite()) || self.present == 0 {
            return None;
        }
        // Small radii (the classification threshold): look at the few lattice places in reach.
        if max_distance_m.is_finite()
            && let Some(hit) = self.search_window(self.to_grid_frame(p), max_distance_m)
        {
            return hit;
        }
        self.search(p, max_distance_m * max_distance_m)
    }

    fn trunk_radius_m(&self) -> Real {
        self.layout.trunk_radius_m
    }

    fn tree_count(&self) -> usize {
        self.present
    }

    fn tree_position(&self, id: TreeId) -> Option<Point2> {
        if !self.is_present(id) {
            return None;
        }
        let p = self.nominal_position(id)?;
        Some(match self.corrections_g.get(id.0 as usize) {
            None => p,
            Some([cx, cy]) => Point2::new(
                p.x + self.cos_h * cx - self.sin_h * cy,
                p.y + self.sin_h * cx + self.cos_h * cy,
            ),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The oracle: every present tree's world position, computed from the layout directly.
    fn brute_positions(
        l: &GroveLayout,
        missing: &[bool],
        corr: &[Vector2],
    ) -> Vec<(TreeId, Point2)> {
        let u = Vector2::new(l.heading_rad.cos(), l.heading_rad.sin());
        let v = Vector2::new(-u.y, u.x);
        let mut out = Vec::new();
        for r in 0..l.rows {
            for k in 0..l.trees_per_row {
                let id = (r * l.trees_per_row + k) as usize;
                if missing.get(id).copied().unwrap_or(false) {
                    continue;
                }
                let c = corr.get(id).copied().unwrap_or_else(Vector2::zeros);
                let p = l.origin
                    + u * (f64::from(k) * l.tree_spacing_m)
                    + v * (f64::from(r) * l.row_spacing_m)
                    + c;
                out.push((TreeId(id as u32), p));
            }
        }
        out
    }

    fn brute_min(trees: &[(TreeId, Point2)], p: Point2) -> Option<Real> {
        trees
            .iter()
            .map(|(_, q)| (q - p).norm())
            .min_by(|a, b| a.total_cmp(b))
    }

    fn check_against_oracle(
        grove: &RegularGrove,
        trees: &[(TreeId, Point2)],
        p: Point2,
        max_m: Real,
    ) {
        let tol = 1e-9 * (1.0 + p.coords.norm());
        let got = grove.nearest_tree(p);
        match brute_min(trees, p) {
            None => assert!(got.is_none()),
            Some(best) => {
                let got = got.unwrap();
                assert!((got.distance_m - best).abs() <= tol, "{got:?} vs {best}");
                let q = trees.iter().find(|(id, _)| *id == got.id).unwrap().1;
                assert!(((q - p).norm() - best).abs() <= tol);
                assert!((grove.tree_position(got.id).unwrap() - q).norm() <= tol);
                if (best - max_m).abs() > tol {
                    let within = grove.nearest_tree_within(p, max_m);
                    assert_eq!(within.is_some(), best < max_m, "{within:?} {best} {max_m}");
                    if let Some(w) = within {
                        assert!((w.distance_m - best).abs() <= tol);
                    }
                }
            }
        }
    }

    fn layout_strategy() -> impl Strategy<Value = GroveLayout> {
        (
            1u32..7,
            1u32..9,
            0.5f64..8.0,
            0.5f64..8.0,
            (-50.0f64..50.0, -50.0f64..50.0),
            -4.0f64..4.0,
        )
            .prop_map(|(rows, trees, s_r, s_t, (ox, oy), h)| GroveLayout {
                rows,
                trees_per_row: trees,
                row_spacing_m: s_r,
                tree_spacing_m: s_t,
                origin: Point2::new(ox, oy),
                heading_rad: h,
                trunk_radius_m: 0.1,
            })
    }

    proptest! {
        // A fixed seed: every run checks the same cases (proptest draws new ones by default).
    #![proptest_config(ProptestConfig {
        rng_seed: proptest::test_runner::RngSeed::Fixed(2018),
        ..ProptestConfig::with_cases(400)
    })]

        #[test]
        fn nearest_matches_brute_force(
            layout in layout_strategy(),
            missing in proptest::collection::vec(proptest::bool::weighted(0.3), 56),
            corr in proptest::collection::vec((-1.0f64..1.0, -1.0f64..1.0), 56),
            corr_scale in prop_oneof![Just(0.0), 0.0f64..0.5, 0.0f64..6.0],
            queries in proptest::collection::vec((-120.0f64..120.0, -120.0f64..120.0, 0.01f64..10.0), 1..24),
        ) {
            let places = (layout.rows * layout.trees_per_row) as usize;
            let missing = &missing[..places];
            let corr: Vec<Vector2> = corr[..places]
                .iter()
                .map(|&(x, y)| Vector2::new(x, y) * corr_scale)
                .collect();
            let gone: Vec<(u32, u32)> = (0..places as u32)
                .filter(|&i| missing[i as usize])
                .map(|i| (i / layout.trees_per_row, i % layout.trees_per_row))
                .collect();
            let grove = RegularGrove::new(layout)
                .unwrap()
                .with_missing(&gone)
                .unwrap()
                .with_corrections(&corr)
                .unwrap();
            let trees = brute_positions(&layout, missing, &corr);
            prop_assert_eq!(grove.tree_count(), trees.len());
            for (x, y, max_m) in queries {
                // Queries spread over and far around the grove, some near trees.
                check_against_oracle(&grove, &trees, layout.origin + Vector2::new(x, y) * 0.3, max_m);
                check_against_oracle(&grove, &trees, layout.origin + Vector2::new(x, y), max_m);
                if let Some((_, q)) = trees.get((x.abs() * 10.0) as usize % trees.len().max(1)) {
                    check_against_oracle(&grove, &trees, q + Vector2::new(y, x) * 0.004, max_m);
                }
            }
        }
    }

    #[test]
    fn paper_grid_without_corrections() {
        let grove = RegularGrove::new(GroveLayout::paper(5, 10)).unwrap();
        let trees = brute_positions(grove.layout(), &[], &[]);
        for i in 0..2000 {
            let x = -20.0 + (i as f64 * 0.618_034).fract() * 80.0;
            let y = -20.0 + (i as f64 * 0.414_214).fract() * 65.0;
            check_against_oracle(&grove, &trees, Point2::new(x, y), 0.5);
        }
        // Exactly on a tree, and the lattice's rounding ties.
        let d = grove.nearest_tree(Point2::new(8.0, 12.0)).unwrap();
        assert_eq!((grove.row_tree(d.id), d.distance_m), (Some((2, 2)), 0.0));
        let d = grove.nearest_tree(Point2::new(2.0, 3.0)).unwrap();
        assert!((d.distance_m - 13f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn whole_rows_missing_and_empty_grove() {
        let layout = GroveLayout::paper(4, 3);
        let gone: Vec<(u32, u32)> = (0..3).flat_map(|k| [(1, k), (2, k)]).collect();
        let grove = RegularGrove::new(layout)
            .unwrap()
            .with_missing(&gone)
            .unwrap();
        assert_eq!(grove.tree_count(), 6);
        // Between the two missing rows: the nearest trees are 9 m away in rows 0 and 3.
        let d = grove.nearest_tree(Point2::new(4.0, 9.0)).unwrap();
        assert!((d.distance_m - 9.0).abs() < 1e-12);
        assert!(
            grove
                .nearest_tree_within(Point2::new(4.0, 9.0), 8.9)
                .is_none()
        );
        let all: Vec<(u32, u32)> = (0..4).flat_map(|r| (0..3).map(move |k| (r, k))).collect();
        let empty = RegularGrove::new(layout)
            .unwrap()
            .with_missing(&all)
            .unwrap();
        assert_eq!(empty.tree_count(), 0);
        assert!(empty.nearest_tree(Point2::new(0.0, 0.0)).is_none());
        assert!(!empty.is_present(TreeId(0)));
        assert!(empty.tree_position(TreeId(0)).is_none());
    }

    #[test]
    fn set_correction_moves_one_tree() {
        let mut grove = RegularGrove::new(GroveLayout {
            heading_rad: 0.3,
            ..GroveLayout::paper(2, 2)
        })
        .unwrap();
        let id = grove.id(1, 1).unwrap();
        let nominal = grove.nominal_position(id).unwrap();
        grove.set_correction(id, Vector2::new(0.2, -0.1)).unwrap();
        let p = grove.tree_position(id).unwrap();
        assert!((p - nominal - Vector2::new(0.2, -0.1)).norm() < 1e-12);
        let d = grove.nearest_tree(p).unwrap();
        assert_eq!(d.id, id);
        assert!(d.distance_m < 1e-12);
        assert!((grove.correction_bound_m() - Vector2::new(0.2, -0.1).norm()).abs() < 1e-15);
        assert!(grove.set_correction(TreeId(4), Vector2::zeros()).is_err());
        assert!(
            grove
                .set_correction(id, Vector2::new(f64::NAN, 0.0))
                .is_err()
        );
    }

    #[test]
    fn invalid_layouts_and_indices_are_errors() {
        let ok = GroveLayout::paper(2, 3);
        for bad in [
            GroveLayout { rows: 0, ..ok },
            GroveLayout {
                trees_per_row: 0,
                ..ok
            },
            GroveLayout {
                row_spacing_m: 0.0,
                ..ok
            },
            GroveLayout {
                tree_spacing_m: f64::NAN,
                ..ok
            },
            GroveLayout {
                trunk_radius_m: -0.1,
                ..ok
            },
            GroveLayout {
                heading_rad: f64::INFINITY,
                ..ok
            },
            GroveLayout {
                origin: Point2::new(2e8, 0.0),
                ..ok
            },
            GroveLayout {
                rows: 1 << 20,
                trees_per_row: 1 << 13,
                ..ok
            },
        ] {
            assert!(RegularGrove::new(bad).is_err(), "{bad:?}");
        }
        let grove = RegularGrove::new(ok).unwrap();
        assert!(matches!(
            grove.clone().with_missing(&[(2, 0)]),
            Err(Error::IndexOutOfRange {
                what: "grove row",
                index: 2,
                len: 2
            })
        ));
        assert!(grove.clone().with_missing(&[(0, 3)]).is_err());
        assert!(matches!(
            grove.clone().with_corrections(&[Vector2::zeros(); 5]),
            Err(Error::LengthMismatch {
                expected: 6,
                got: 5,
                ..
            })
        ));
        assert!(grove.id(0, 3).is_err());
        assert_eq!(grove.id(1, 2).unwrap(), TreeId(5));
        assert_eq!(grove.row_tree(TreeId(5)), Some((1, 2)));
        assert_eq!(grove.row_tree(TreeId(6)), None);
        assert!(grove.nearest_tree(Point2::new(f64::NAN, 0.0)).is_none());
        assert!(
            grove
                .nearest_tree_within(Point2::new(0.0, 0.0), 0.0)
                .is_none()
        );
        // Far away points are still exact and cheap.
        let d = grove.nearest_tree(Point2::new(-1e7, -1e7)).unwrap();
        assert_eq!(d.id, TreeId(0));
    }
}
