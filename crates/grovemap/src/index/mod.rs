//! The spatial index over the stored observations.
//!
//! # Choice
//!
//! The stored observations live in a uniform hash grid: square cells whose side is the KDE
//! window half-width (`r * max(hx, hy)`, about 2 m for the paper's bandwidths), each cell a
//! bucket of 16-byte records, found through a hash map keyed on the integer cell coordinates.
//! A Fenwick tree over the bucket sizes draws a uniformly random stored observation in
//! `O(log B)`, which is what Algorithm 1's "subsample without replacement" needs, without
//! keeping a slot table of 8 bytes per observation.
//!
//! Why not a tree: the access pattern is a bounded set under constant churn (every accepted
//! observation evicts one) and windows of one fixed radius. A grid answers such a window with
//! at most 3 x 3 cell look-ups and contiguous scans, needs no rebalancing, and has no extent
//! to preset. Measured for this workload (remove + insert + window count, 10^4 to 2 x 10^5
//! points, recorded in `../shared/notes/crates.md`, section 3): the grid took 85-263 ns per
//! operation against 350-1062 ns for `kiddo` 6.3 and 1054-3614 ns for `rstar` 0.14. The
//! `query` and `ingest` benches of this crate measure the grid as used here.
//!
//! What it is not for: windows much smaller than a cell (they scan whole cells) or far larger
//! (they visit many cells); rebuild the store with another cell size for those.

mod fenwick;
mod grid;

pub(crate) use grid::{CellGrid, CellView, Record};
