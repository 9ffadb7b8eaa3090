//! A grove given as an arbitrary list of tree positions, indexed by a uniform grid of cells.

use super::{MAX_COORDINATE_M, NearestTree, TreeDistance, TreeId};
use crate::error::{Error, Result, finite};
use crate::math::{Point2, Real};

/// The most trees a [`TreeList`] holds (cell indices stay within `u32`).
pub const MAX_LIST_TREES: usize = 1 << 30;

/// One tree in the cell table.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Entry {
    x: Real,
    y: Real,
    id: u32,
}

/// A grove given as a list of trunk centres (world frame, metres), for plantations that are
/// not a regular grid or whose trees were surveyed one by one.
///
/// The trees are bucketed once into a uniform grid of square cells over their bounding box.
/// The cell side is `max(sqrt(w h / n), w / n, h / n)` for a `w x h` box and `n` trees, so there
/// are at most `3 n + 1` cells (memory `O(n)` whatever the spread) and about one tree per cell
/// for trees spread like an orchard. The cells are stored densely in a table (compressed rows
/// over the box) rather than a hash map: the cell count is already bounded by the choice of
/// side, and a table needs no hashing on the query path.
///
/// A query visits rings of cells around the cell of the point (or, for a point outside the
/// box, of its projection onto the box) and stops when a lower bound of the distance to every
/// unvisited cell reaches the best tree found: exact, and expected `O(1)` for orchard-like
/// spreads. For a point far outside the box the bound includes the distance to the box, so the
/// search still ends after a few rings. There is no per-query scan of all trees.
///
/// ```
/// use grovemap::{NearestTree, Point2, TreeId, TreeList};
/// let trees = vec![Point2::new(0.0, 0.0), Point2::new(4.1, 0.2), Point2::new(0.3, 6.0)];
/// let grove = TreeList::new(trees, 0.15)?;
/// let near = grove.nearest_tree(Point2::new(3.0, 0.0)).unwrap();
/// assert_eq!(near.id, TreeId(1));
/// assert!(grove.nearest_tree_within(Point2::new(2.0, 3.0), 1.0).is_none());
/// # Ok::<(), grovemap::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct TreeList {
    positions: Vec<Point2>,
    trunk_radius_m: Real,
    x0: Real,
    y0: Real,
    cell_m: Real,
    inv_cell: Real,
    width: usize,
    height: usize,
    /// `cell_start[c]..cell_start[c + 1]` are the entries of cell `c = cy * width + cx`.
    cell_start: Vec<u32>,
    entries: Vec<Entry>,
}

impl TreeList {
    /// Indexes the trees; a tree's [`TreeId`] is its index in `positions`. An empty list is a
    /// grove without trees. `O(n)`.
    ///
    /// Errors: [`Error::NonFinite`] or [`Error::OutOfRange`] (beyond [`MAX_COORDINATE_M`]) for
    /// a position; [`Error::InvalidParameter`] for a negative or non-finite trunk radius or more
    /// than [`MAX_LIST_TREES`] trees.
    pub fn new(positions: Vec<Point2>, trunk_radius_m: Real) -> Result<Self> {
        if !(trunk_radius_m >= 0.0 && trunk_radius_m.is_finite()) {
            return Err(Error::InvalidParameter {
                name: "trunk_radius_m",
                value: trunk_radius_m,
                expected: "a finite number >= 0",
            });
        }
        let n = positions.len();
        if n > MAX_LIST_TREES {
            return Err(Error::InvalidParameter {
                name: "tree count",
                value: n as f64,
                expected: "at most 2^30 trees",
            });
        }
        let (mut lo_x, mut lo_y) = (Real::INFINITY, Real::INFINITY);
        let (mut hi_x, mut hi_y) = (Real::NEG_INFINITY, Real::NEG_INFINITY);
        for p in &positions {
            for (what, v) in [("tree x", p.x), ("tree y", p.y)] {
                finite(what, v)?;
                if v.abs() > MAX_COORDINATE_M {
                    return Err(Error::OutOfRange {
                        what,
                        value: v,
                        limit: MAX_COORDINATE_M,
                    });
                }
            }
            lo_x = lo_x.min(p.x);
            lo_y = lo_y.min(p.y);
            hi_x = hi_x.max(p.x);
            hi_y = hi_y.max(p.y);
        }
        if n == 0 {
            (lo_x, lo_y, hi_x, hi_y) = (0.0, 0.0, 0.0, 0.0);
        }
        let (w, h) = (hi_x - lo_x, hi_y - lo_y);
        let nf = n.max(1) as Real;
        let mut cell_m = (w * h / nf).sqrt().max(w / nf).max(h / nf);
        if !(cell_m.is_normal()) {
            cell_m = 1.0;
        }
        let inv_cell = 1.0 / cell_m;
        let width = (w * inv_cell).floor() as usize + 1;
        let height = (h * inv_cell).floor() as usize + 1;
        let mut list = Self {
            positions,
            trunk_radius_m,
            x0: lo_x,
            y0: lo_y,
            cell_m,
            inv_cell,
            width,
            height,
            cell_start: Vec::new(),
            entries: Vec::new(),
        };
        // Counting sort by cell; ids ascend within a cell.
        let cells: Vec<usize> = list.positions.iter().map(|p| list.cell_of(*p)).collect();
        let mut start = vec![0u32; width * height + 1];
        for &c in &cells {
            start[c + 1] += 1;
        }
        for c in 0..width * height {
            start[c + 1] += start[c];
        }
        let mut fill = start.clone();
        let mut entries = vec![
            Entry {
                x: 0.0,
                y: 0.0,
                id: 0
            };
            n
        ];
        for (id, (&c, p)) in cells.iter().zip(&list.positions).enumerate() {
            let slot = &mut fill[c];
            entries[*slot as usize] = Entry {
                x: p.x,
                y: p.y,
                id: id as u32,
            };
            *slot += 1;
        }
        list.cell_start = start;
        list.entries = entries;
        Ok(list)
    }

    /// The trunk centres, by id.
    pub fn positions(&self) -> &[Point2] {
        &self.positions
    }

    /// The side of the index cells, metres.
    pub fn cell_size_m(&self) -> Real {
        self.cell_m
    }

    /// The `(x, y)` cell indices of a point inside (or on) the bounding box.
    fn cell_xy(&self, p: Point2) -> (usize, usize) {
        // Truncation of a non-negative value is its floor (and needs no libm call).
        let cx = ((p.x - self.x0) * self.inv_cell).max(0.0) as usize;
        let cy = ((p.y - self.y0) * self.inv_cell).max(0.0) as usize;
        (cx.min(self.width - 1), cy.min(self.height - 1))
    }

    fn cell_of(&self, p: Point2) -> usize {
        let (cx, cy) = self.cell_xy(p);
        cy * self.width + cx
    }

    fn scan_cell(&self, cx: usize, cy: usize, p: Point2, best2: &mut Real, best: &mut Option<u32>) {
        let c = cy * self.width + cx;
        let (a, b) = (self.cell_start[c] as usize, self.cell_start[c + 1] as usize);
        for e in &self.entries[a..b] {
            let (dx, dy) = (e.x - p.x, e.y - p.y);
            let d2 = dx * dx + dy * dy;
            if d2 < *best2 {
                *best2 = d2;
                *best = Some(e.id);
            }
        }
    }

    /// Ring search from the cell of `p`'s projection onto the box; the best tree with squared
    /// distance below `best2`.
    fn search(&self, p: Point2, mut best2: Real) -> Option<TreeDistance> {
        if self.entries.is_empty() || !(p.x.is_finite() && p.y.is_finite()) {
            return None;
        }
        // q: the projection of p onto the box of cells. For every point z of the box,
        // |p - z|^2 >= |p - q|^2 + |q - z|^2 (projection onto a convex set), so a lower bound of
        // |q - z| over a ring gives one of |p - z|.
        let x1 = self.x0 + self.width as Real * self.cell_m;
        let y1 = self.y0 + self.height as Real * self.cell_m;
        let q = Point2::new(p.x.clamp(self.x0, x1), p.y.clamp(self.y0, y1));
        let outside2 = (p - q).norm_squared();
        let (cx, cy) = self.cell_xy(q);
        let fx = (q.x - (self.x0 + cx as Real * self.cell_m)).clamp(0.0, self.cell_m);
        let fy = (q.y - (self.y0 + cy as Real * self.cell_m)).clamp(0.0, self.cell_m);
        let (w, h) = (self.width, self.height);
        let mut best = None;
        if outside2 < best2 {
            self.scan_cell(cx, cy, p, &mut best2, &mut best);
        }
        let mut m = 1usize;
        loop {
            let left = cx >= m;
            let right = cx + m < w;
            let down = cy >= m;
            let up = cy + m < h;
            if !(left || right || down || up) {
                break;
            }
            // Lower bound of |q - z| over cells at Chebyshev distance >= m that exist.
            let base = (m - 1) as Real * self.cell_m;
            let mut near = Real::INFINITY;
            if left {
                near = near.min(fx);
            }
            if right {
                near = near.min(self.cell_m - fx);
            }
            if down {
                near = near.min(fy);
            }
            if up {
                near = near.min(self.cell_m - fy);
            }
            let lb = base + near;
            if outside2 + lb * lb >= best2 {
                break;
            }
            let xa = cx.saturating_sub(m);
            let xb = (cx + m).min(w - 1);
            if down {
                for x in xa..=xb {
                    self.scan_cell(x, cy - m, p, &mut best2, &mut best);
                }
            }
            if up {
                for x in xa..=xb {
                    self.scan_cell(x, cy + m, p, &mut best2, &mut best);
                }
            }
            let ya = (cy + 1).saturating_sub(m);
            let yb = (cy + m - 1).min(h - 1);
            if ya <= yb {
                if left {
                    for y in ya..=yb {
                        self.scan_cell(cx - m, y, p, &mut best2, &mut best);
                    }
                }
                if right {
                    for y in ya..=yb {
                        self.scan_cell(cx + m, y, p, &mut best2, &mut best);
                    }
                }
            }
            m += 1;
        }
        best.map(|id| TreeDistance {
            id: TreeId(id),
            distance_m: best2.sqrt(),
        })
    }
}

impl NearestTree for TreeList {
    fn nearest_tree(&self, p: Point2) -> Option<TreeDistance> {
        self.search(p, Real::INFINITY)
    }

    fn nearest_tree_within(&self, p: Point2, max_distance_m: Real) -> Option<TreeDistance> {
        if max_distance_m.is_nan() || max_distance_m <= 0.0 {
            return None;
        }
        self.search(p, max_distance_m * max_distance_m)
    }

    fn trunk_radius_m(&self) -> Real {
        self.trunk_radius_m
    }

    fn tree_count(&self) -> usize {
        self.positions.len()
    }

    fn tree_position(&self, id: TreeId) -> Option<Point2> {
        self.positions.get(id.0 as usize).copied()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Vector2;
    use proptest::prelude::*;

    fn brute(trees: &[Point2], p: Point2) -> Option<Real> {
        trees
            .iter()
            .map(|q| (q - p).norm())
            .min_by(|a, b| a.total_cmp(b))
    }

    fn check(list: &TreeList, p: Point2, max_m: Real) {
        let trees = list.positions();
        let tol = 1e-9 * (1.0 + p.coords.norm());
        match brute(trees, p) {
            None => assert!(list.nearest_tree(p).is_none()),
            Some(best) => {
                let got = list.nearest_tree(p).unwrap();
                assert!((got.distance_m - best).abs() <= tol, "{got:?} vs {best}");
                let q = trees[got.id.0 as usize];
                assert!(((q - p).norm() - best).abs() <= tol);
                if (best - max_m).abs() > tol {
                    let w = list.nearest_tree_within(p, max_m);
                    assert_eq!(w.is_some(), best < max_m);
                }
            }
        }
    }

    fn trees_strategy() -> impl Strategy<Value = Vec<Point2>> {
        prop_oneof![
            // Spread out.
            proptest::collection::vec((-60.0f64..60.0, -60.0f64..60.0), 0..80),
            // Two far clusters.
            proptest::collection::vec((-1.0f64..1.0, -1.0f64..1.0, proptest::bool::ANY), 1..60)
                .prop_map(|v| v
                    .into_iter()
                    .map(|(x, y, far)| if far { (x + 500.0, y - 300.0) } else { (x, y) })
                    .collect()),
            // A single diagonal line, and coincident points.
            (1usize..50).prop_map(|n| (0..n).map(|i| (i as f64 * 4.0, i as f64 * 4.0)).collect()),
            (1usize..10).prop_map(|n| vec![(3.0, -2.0); n]),
        ]
        .prop_map(|v| v.into_iter().map(|(x, y)| Point2::new(x, y)).collect())
    }

    proptest! {
        // A fixed seed: every run checks the same cases (proptest draws new ones by default).
    #![proptest_config(ProptestConfig {
        rng_seed: proptest::test_runner::RngSeed::Fixed(2019),
        ..ProptestConfig::with_cases(400)
    })]

        #[test]
        fn nearest_matches_brute_force(
            trees in trees_strategy(),
            queries in proptest::collection::vec((-700.0f64..700.0, -700.0f64..700.0, 0.01f64..20.0), 1..24),
        ) {
            let list = TreeList::new(trees, 0.1).unwrap();
            for (x, y, max_m) in queries {
                check(&list, Point2::new(x, y), max_m);
                check(&list, Point2::new(x, y) * 0.1, max_m);
                if let Some(q) = list.positions().get((x.abs() * 10.0) as usize % list.positions().len().max(1)) {
                    check(&list, q + Vector2::new(y, x) * 0.002, max_m);
                }
            }
        }
    }

    #[test]
    fn cells_are_bounded_and_ids_are_list_indices() {
        let trees: Vec<Point2> = (0..200)
            .map(|i| Point2::new((i % 20) as f64 * 4.0, (i / 20) as f64 * 6.0))
            .collect();
        let list = TreeList::new(trees.clone(), 0.15).unwrap();
        assert!(list.width * list.height <= 3 * trees.len() + 1);
        assert_eq!(list.tree_count(), 200);
        for (i, t) in trees.iter().enumerate() {
            let d = list.nearest_tree(*t).unwrap();
            assert_eq!((d.id, d.distance_m), (TreeId(i as u32), 0.0));
            assert_eq!(list.tree_position(TreeId(i as u32)), Some(*t));
        }
        assert_eq!(list.tree_position(TreeId(200)), None);
        assert_eq!(list.trunk_radius_m(), 0.15);
    }

    #[test]
    fn empty_and_invalid() {
        let empty = TreeList::new(Vec::new(), 0.0).unwrap();
        assert!(empty.nearest_tree(Point2::new(1.0, 2.0)).is_none());
        assert!(TreeList::new(vec![Point2::new(f64::NAN, 0.0)], 0.0).is_err());
        assert!(TreeList::new(vec![Point2::new(0.0, 1e9)], 0.0).is_err());
        assert!(TreeList::new(vec![Point2::new(0.0, 0.0)], -1.0).is_err());
        let one = TreeList::new(vec![Point2::new(5.0, 5.0)], 0.0).unwrap();
        assert!(one.nearest_tree(Point2::new(f64::INFINITY, 0.0)).is_none());
        let d = one.nearest_tree(Point2::new(-1e7, 3e7)).unwrap();
        assert_eq!(d.id, TreeId(0));
    }
}
