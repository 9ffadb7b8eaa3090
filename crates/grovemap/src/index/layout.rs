//! The store's grid: one of two layouts of the same cells, chosen by the store's quota.
//!
//! - [`BucketGrid`]: a bucket per cell, found through a hash table; updates `O(log B)`. For
//!   unbounded stores, quotas above [`PACKED_MAX`], and every half-life store (its keys).
//! - [`PackedGrid`]: every record in one vector sorted by cell, and a directory of about 7
//!   bytes a cell; updates move up to `10 C` bytes. For quotas up to [`PACKED_MAX`], where the
//!   bucket layout's ~55 bytes a cell were half the store.
//!
//! Both keep their layout a function of the record order (see each type's canonical layout),
//! and both draw a uniformly random record with the same single draw `random_range(0..len)`;
//! they order records differently, so the same seed evicts different observations in each.

use rand::Rng;

use super::grid::{BucketGrid, CellKey, CellView, Entry};
use super::packed::{PACKED_MAX, PackedGrid};

/// The grid a store keeps its records in (see the module documentation).
#[derive(Debug, Clone)]
pub(crate) struct CellGrid {
    /// The cell side, its inverse and the layout's position quantum: read by every decoded
    /// position, so kept here, outside the match on the layout.
    cell_m: f64,
    inv_cell: f64,
    quantum: f64,
    layout: Layout,
}

#[derive(Debug, Clone)]
enum Layout {
    /// A bucket per cell.
    Buckets(BucketGrid),
    /// One sorted vector.
    Packed(PackedGrid),
}

/// Calls the same method on whichever layout the grid has.
macro_rules! either {
    ($self:expr, $g:ident => $e:expr) => {
        match $self {
            Layout::Buckets($g) => $e,
            Layout::Packed($g) => $e,
        }
    };
}

impl CellGrid {
    /// The grid for a store of at most `quota` records (`None`: unbounded) with cells of side
    /// `cell_m`, keyed for a half-life store: packed for unkeyed quotas up to [`PACKED_MAX`],
    /// buckets otherwise.
    pub(crate) fn for_store(cell_m: f64, quota: Option<usize>, keyed: bool) -> Self {
        let layout = match quota {
            _ if keyed => Layout::Buckets(BucketGrid::new_keyed(cell_m)),
            Some(c) if c <= PACKED_MAX => Layout::Packed(PackedGrid::new(cell_m, c)),
            _ => Layout::Buckets(BucketGrid::new(cell_m)),
        };
        let quantum = either!(&layout, g => g.quantum());
        Self {
            cell_m,
            inv_cell: 1.0 / cell_m,
            quantum,
            layout,
        }
    }

    /// Whether records carry keys (a half-life store's bucket grid).
    pub(crate) fn is_keyed(&self) -> bool {
        matches!(&self.layout, Layout::Buckets(g) if g.is_keyed())
    }

    /// Whether this is the packed layout.
    pub(crate) fn is_packed(&self) -> bool {
        matches!(self.layout, Layout::Packed(_))
    }

    /// Cell side, metres.
    pub(crate) fn cell_m(&self) -> f64 {
        self.cell_m
    }

    /// The position quantum `cell / 65536`, metres.
    pub(crate) fn quantum(&self) -> f64 {
        self.quantum
    }

    /// Number of records.
    pub(crate) fn len(&self) -> usize {
        either!(&self.layout, g => g.len())
    }

    /// Number of live (non-empty) cells.
    pub(crate) fn live_cells(&self) -> usize {
        either!(&self.layout, g => g.live_cells())
    }

    /// The cell index of a local coordinate.
    #[inline]
    pub(crate) fn cell_index(&self, v: f64) -> i32 {
        super::grid::cell_index(v, self.inv_cell)
    }

    /// The local position of an entry, metres (through [`super::decode`]).
    #[inline]
    pub(crate) fn position(&self, e: &Entry) -> (f64, f64) {
        (
            super::decode(e.x, self.quantum),
            super::decode(e.y, self.quantum),
        )
    }

    /// Calls `f` with every live cell of x index in `i0..=i1` and y index in `j0..=j1`.
    #[inline]
    pub(crate) fn for_each_in(
        &self,
        i: (i32, i32),
        j: (i32, i32),
        f: impl FnMut(CellKey, CellView<'_>),
    ) {
        either!(&self.layout, g => g.for_each_in(i, j, f));
    }

    /// Calls `f` with the records of every live cell, in layout order.
    pub(crate) fn for_each_cell(&self, f: impl FnMut(CellKey, CellView<'_>)) {
        either!(&self.layout, g => g.for_each_cell(f));
    }

    /// Every record, in layout order (deterministic for a given history).
    pub(crate) fn iter(&self) -> impl Iterator<Item = Entry> + '_ {
        let (b, p) = match &self.layout {
            Layout::Buckets(g) => (Some(g.iter()), None),
            Layout::Packed(g) => (None, Some(g.iter())),
        };
        b.into_iter().flatten().chain(p.into_iter().flatten())
    }

    /// The record of rank `rank < len` (layout order).
    pub(crate) fn get(&self, rank: usize) -> Entry {
        either!(&self.layout, g => g.get(rank))
    }

    /// Inserts a record (unkeyed grids).
    pub(crate) fn insert(&mut self, e: Entry) {
        either!(&mut self.layout, g => g.insert(e));
    }

    /// Inserts a record with its forgetting key (keyed grids).
    pub(crate) fn insert_keyed(&mut self, e: Entry, key: f64) {
        match &mut self.layout {
            Layout::Buckets(g) => g.insert_keyed(e, key),
            Layout::Packed(_) => unreachable!("a packed grid is never keyed"),
        }
    }

    /// The smallest key of a keyed grid, or `None` when empty or unkeyed.
    pub(crate) fn min_key(&self) -> Option<f64> {
        match &self.layout {
            Layout::Buckets(g) => g.min_key(),
            Layout::Packed(_) => None,
        }
    }

    /// Removes and returns the record with the smallest key, with its key (keyed grids, not
    /// empty).
    pub(crate) fn remove_min(&mut self) -> (Entry, f64) {
        match &mut self.layout {
            Layout::Buckets(g) => g.remove_min(),
            Layout::Packed(_) => unreachable!("a packed grid is never keyed"),
        }
    }

    /// The keys of a keyed grid, in [`CellGrid::iter`] order (nothing for an unkeyed grid).
    pub(crate) fn keys(&self) -> impl Iterator<Item = f64> + '_ {
        match &self.layout {
            Layout::Buckets(g) => Some(g.keys()),
            Layout::Packed(_) => None,
        }
        .into_iter()
        .flatten()
    }

    /// Inserts the records of `es` as [`CellGrid::insert`] one by one would (unkeyed grids;
    /// the packed layout does it in one pass).
    pub(crate) fn insert_many(&mut self, es: &[Entry]) {
        match &mut self.layout {
            Layout::Buckets(g) => es.iter().for_each(|&e| g.insert(e)),
            Layout::Packed(g) => g.insert_many(es),
        }
    }

    /// Removes `k <= len` records drawn uniformly without replacement, calling `f` with each:
    /// [`CellGrid::remove_random`] `k` times for buckets, one pass for the packed layout.
    pub(crate) fn remove_random_many(
        &mut self,
        rng: &mut impl Rng,
        k: usize,
        mut f: impl FnMut(&Entry),
    ) {
        match &mut self.layout {
            Layout::Buckets(g) => (0..k).for_each(|_| f(&g.remove_random(rng))),
            Layout::Packed(g) => g.remove_random_many(rng, k, f),
        }
    }

    /// Replaces the record of rank `rank < len` by `e` (unkeyed grids), returning the old one:
    /// the same as removing it, then inserting `e`; the packed layout moves only the records
    /// between the two places.
    pub(crate) fn replace(&mut self, rank: usize, e: Entry) -> Entry {
        match &mut self.layout {
            Layout::Buckets(g) => {
                let old = g.remove_rank(rank);
                g.insert(e);
                old
            }
            Layout::Packed(g) => g.replace(rank, e),
        }
    }

    /// Removes and returns a record drawn uniformly among all records (not empty).
    pub(crate) fn remove_random(&mut self, rng: &mut impl Rng) -> Entry {
        either!(&mut self.layout, g => g.remove_random(rng))
    }

    /// Heap bytes held by the grid.
    pub(crate) fn memory_bytes(&self) -> usize {
        either!(&self.layout, g => g.memory_bytes())
    }

    /// The whole layout, for comparing two grids in tests.
    #[cfg(test)]
    pub(crate) fn layout(&self) -> impl PartialEq + std::fmt::Debug {
        match &self.layout {
            Layout::Buckets(g) => (Some(g.layout()), None),
            Layout::Packed(g) => (None, Some(g.layout())),
        }
    }
}
