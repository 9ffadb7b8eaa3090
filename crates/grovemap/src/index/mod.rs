//! The spatial index over the stored observations.
//!
//! # Choice
//!
//! The stored observations live in a uniform grid: square cells whose side is the KDE
//! window half-width (`r * max(hx, hy)`, about 2 m for the paper's bandwidths), each cell a
//! bucket of 10-byte records (the position as two `u16` offsets inside the cell, quanta of
//! `cell / 65536`, then the `f32` time and the `u16` tag), found through a table of bucket ids
//! hashed on the integer cell coordinates (`table.rs`: 4 bytes a slot, the keys read from the
//! buckets).
//! A Fenwick tree over the bucket sizes draws a uniformly random stored observation in
//! `O(log B)`, which is what Algorithm 1's "subsample without replacement" needs, without
//! keeping a slot table of 8 bytes per observation.
//!
//! Why not a tree: the access pattern is a bounded set under constant churn (every accepted
//! observation evicts one) and windows of one fixed radius. A grid answers such a window with
//! at most 3 x 3 cell look-ups and contiguous scans, needs no rebalancing, and has no extent
//! to preset. The `index` bench measures the operation "evict a uniformly random stored
//! observation, insert a new one, visit every observation in a 3.86 m square window" on the
//! same mixture stream for this store and for `rstar` 0.14's R*-tree (insert, `remove`,
//! `locate_in_envelope`), in one run (2026-12-13, this project's 2-core machine, noisy):
//!
//! | stored | grid store | rstar | ratio |
//! | ---: | ---: | ---: | ---: |
//! | 10^4 | 1.24 M op/s | 0.41 M op/s | 3.0x |
//! | 10^5 | 0.20 M op/s | 0.074 M op/s | 2.7x |
//!
//! (The grid's side also converts every visited observation to world coordinates; most of the
//! time at 10^5 is spent visiting the ~400 observations in each window.) On 2026-12-22, after
//! stores of quotas up to 16,384 moved to the packed layout below, the same bench, back to back
//! with the bucket layout: at 10^4 0.35-0.45 M op/s packed, 0.55-0.70 M op/s with buckets,
//! 0.30-0.40 M op/s for `rstar` (every operation here is an eviction and an insertion, the
//! packed layout's worst case); at 10^5 (buckets in both builds) 0.076-0.087 M op/s against
//! `rstar`'s 0.034-0.046 M. The notes in
//! `../shared/notes/crates.md`, section 3, found the same order for a bare count (grid 85-263 ns
//! per operation, `kiddo` 6.3 350-1062 ns, `rstar` 1054-3614 ns).
//!
//! Small stores get another layout of the same cells (`packed.rs`, chosen in `layout.rs`):
//! for an unkeyed quota C of at most 16,384 every record lives in one vector sorted by cell,
//! with a directory of about 7 bytes a live cell (an `i32` y index and a `u16` end a cell, an
//! `i32` x index and a `u16` end a column of cells), found by binary search. At a few records
//! per cell the buckets' ~55 bytes a cell (bucket and vector slack, cell-table slots, Fenwick
//! entry) were half the store; packed, 1000 observations of the weeds run in 166 cells take
//! 11.2 bytes each instead of 20.6. An update moves the records after it (one `memmove` of up
//! to 10 C bytes; an eviction paired with an insertion, the common case once `p` is small,
//! moves only the records between the two places), and a batch (Algorithm 1's removals, then
//! its insertions, of one sampling period) is applied in one pass from 4 records on. Measured back to back against the bucket
//! layout (`ingest` and `query` benches, 2026-12-22, noisy machine), at C = 1000 / 10^4:
//! filling 1.4-2.2x faster / about the same, the steady stream after the quota the same / 2-2.7x slower
//! (still 80-90 M offered observations/s at 10^4: each accepted one moves ~100 KB), the naive
//! policy (every observation stored) 2x / 1.4x faster, point queries the same. The weeds run's
//! 270,488 hits take 2.9 ms into C = 1000 instead of 2.0.
//!
//! Half-life stores (`Policy::HalfLife`) evict the smallest key instead of a random record:
//! their grid keeps each record's `f64` key in a parallel vector of its bucket, each bucket's
//! first smallest key, and a tournament tree over the buckets (`mintree.rs`), so the global
//! minimum is found in `O(log B)` and removed in `O(s + log B)` (the bucket is rescanned).
//! A heap over records would need back pointers updated on every swap-remove and bucket move;
//! the tree over cells costs `O(B)` memory and leaves the canonical layout intact.
//!
//! What it is not for: windows much smaller than a cell (they scan whole cells) or far larger
//! (they visit many cells); rebuild the store with another cell size for those.

mod fenwick;
mod grid;
mod layout;
mod mintree;
mod packed;
mod table;

pub(crate) use grid::{CellView, Entry, QUANTA_PER_CELL, decode, draw_rank, encode};
pub(crate) use layout::CellGrid;
