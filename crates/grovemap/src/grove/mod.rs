//! The grove: where the trees are, and the distance from any point to the nearest one
//! (paper, Section 4: "each point is considered a tree observation if its distance to the
//! regular grid is less than `delta`").
//!
//! Two implementations of [`NearestTree`]:
//!
//! - [`RegularGrove`]: the paper's regular plantation (Fig. 2: rows 6 m apart, trees 4 m apart
//!   along a row), with a heading, missing trees and bounded per-tree position corrections
//!   (the "regular geometry plus a Gaussian noise" of Section 6). A query transforms the point
//!   into the grid frame and examines only the lattice neighbourhood that can hold the nearest
//!   tree: `O(1)` when few trees are missing.
//! - [`TreeList`]: any list of tree positions, indexed by a uniform grid of cells, queried by
//!   expanding rings of cells: expected `O(1)` for trees spread like an orchard.
//!
//! [`fit_grid`] estimates a regular grid ([`FittedGrid`]: heading, spacings, origin) from mapped
//! tree positions with clutter among them, for SLAM without a prior map.
//!
//! Distances are to trunk **centres**. Every tree of a grove has the same trunk radius, so the
//! nearest centre is also the nearest trunk surface; [`NearestTree::trunk_radius_m`] lets a
//! caller turn one into the other.

mod fit;
mod list;
mod regular;

pub use fit::{FittedGrid, GridFitConfig, GridPlace, NoGrid, fit_grid};

pub use list::{MAX_LIST_TREES, TreeList};
pub use regular::{
    GroveLayout, MAX_TREE_PLACES, PAPER_ROW_SPACING_M, PAPER_TREE_SPACING_M, RegularGrove,
};

use crate::math::{Point2, Real};

/// The identity of a tree in a grove.
///
/// In a [`RegularGrove`] it is `row * trees_per_row + tree` (row-major, see
/// [`RegularGrove::id`]); in a [`TreeList`] it is the tree's index in the list it was built
/// from. Ids are stable: missing trees keep theirs unused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct TreeId(pub u32);

/// The answer of a nearest-tree query: which tree, and how far its trunk centre is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TreeDistance {
    /// The nearest tree.
    pub id: TreeId,
    /// Euclidean distance from the query point to the tree's trunk centre, metres.
    pub distance_m: Real,
}

/// Nearest-tree queries over a grove: the capability the paper's object classification needs.
///
/// # Contract
///
/// - [`NearestTree::nearest_tree`] returns a tree whose centre is at the smallest Euclidean
///   distance from `p` among the grove's present trees, or `None` if the grove has no tree or
///   `p` is not finite.
/// - [`NearestTree::nearest_tree_within`] returns such a nearest tree if its distance is
///   strictly below `max_distance_m`, else `None` (also for a radius that is not positive); it
///   may be much faster, because it looks only inside the radius.
/// - If several trees are equally near, either may be returned (the two methods may choose
///   differently), but the same call on the same grove always gives the same answer.
pub trait NearestTree {
    /// The present tree nearest to `p`, with the distance to its trunk centre.
    fn nearest_tree(&self, p: Point2) -> Option<TreeDistance>;

    /// The present tree nearest to `p` if its centre is closer than `max_distance_m`.
    fn nearest_tree_within(&self, p: Point2, max_distance_m: Real) -> Option<TreeDistance>;

    /// The trunk radius of every tree, metres (0 for point trees).
    fn trunk_radius_m(&self) -> Real;

    /// The number of present trees.
    fn tree_count(&self) -> usize;

    /// The world position of a present tree's trunk centre, or `None` if `id` names no present
    /// tree.
    fn tree_position(&self, id: TreeId) -> Option<Point2>;
}

/// The largest coordinate magnitude accepted for grove positions, metres (more than any
/// projected coordinate system needs; keeps cell arithmetic exact).
pub const MAX_COORDINATE_M: Real = 1.0e8;

/// A grove of either kind: the regular plantation of the paper, or a free list of trees (a
/// park, an orchard surveyed tree by tree). What a map file stores and a log is classified
/// against.
#[derive(Debug, Clone, PartialEq)]
pub enum Grove {
    /// A regular grid of tree places (with missing trees and per-tree corrections).
    Regular(RegularGrove),
    /// An arbitrary list of tree positions.
    List(TreeList),
}

impl Grove {
    /// The positions of every present tree, in id order (world frame, metres).
    ///
    /// ```
    /// use grovemap::{Grove, GroveLayout, RegularGrove};
    /// let g = Grove::Regular(RegularGrove::new(GroveLayout::paper(2, 3))?);
    /// assert_eq!(g.positions().len(), 6);
    /// # Ok::<(), grovemap::Error>(())
    /// ```
    pub fn positions(&self) -> Vec<Point2> {
        match self {
            Grove::Regular(g) => (0..g.place_count() as u32)
                .filter_map(|i| g.tree_position(TreeId(i)))
                .collect(),
            Grove::List(l) => l.positions().to_vec(),
        }
    }
}

impl NearestTree for Grove {
    fn nearest_tree(&self, p: Point2) -> Option<TreeDistance> {
        match self {
            Grove::Regular(g) => g.nearest_tree(p),
            Grove::List(l) => l.nearest_tree(p),
        }
    }

    fn nearest_tree_within(&self, p: Point2, max_distance_m: Real) -> Option<TreeDistance> {
        match self {
            Grove::Regular(g) => g.nearest_tree_within(p, max_distance_m),
            Grove::List(l) => l.nearest_tree_within(p, max_distance_m),
        }
    }

    fn trunk_radius_m(&self) -> Real {
        match self {
            Grove::Regular(g) => g.trunk_radius_m(),
            Grove::List(l) => l.trunk_radius_m(),
        }
    }

    fn tree_count(&self) -> usize {
        match self {
            Grove::Regular(g) => g.tree_count(),
            Grove::List(l) => l.tree_count(),
        }
    }

    fn tree_position(&self, id: TreeId) -> Option<Point2> {
        match self {
            Grove::Regular(g) => g.tree_position(id),
            Grove::List(l) => l.tree_position(id),
        }
    }
}
