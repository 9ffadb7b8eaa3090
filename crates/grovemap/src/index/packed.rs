//! The packed layout for small stores: every record in one vector sorted by cell, and a
//! directory of the live cells, about 7 bytes a cell.
//!
//! At a few records per cell (the weeds run: 1000 observations in 166 cells of 1.93 m) the
//! bucket layout's per-cell cost (a bucket of 32 bytes with its vector's slack, 8-16 bytes of
//! cell table, 4 of Fenwick tree: about 55 bytes) is half the store. Here a cell costs a `i32`
//! y index and a `u16` end offset, and a column of cells (one x index) a `i32` and a `u16`;
//! the records themselves take exactly their 10 bytes (the vector never grows past the quota).
//! Look-ups are binary searches (a column, then the cell within it), and a query window is one
//! search per column it spans followed by a contiguous scan.
//!
//! The price is the update: inserting or removing a record shifts the records after it (one
//! `memmove` of at most `10 C` bytes, 10 KB at C = 1000) and the end offsets after its cell.
//! That is why only quotas up to [`PACKED_MAX`] get this layout (see `index` in the module
//! documentation and the `ingest` bench).

use rand::Rng;

use super::grid::{CellKey, CellView, Entry, Record, draw_rank, grow, join, split, trim};

/// The largest quota that gets the packed layout: offsets are `u16`, and an update moves up
/// to `10 C` bytes.
pub(crate) const PACKED_MAX: usize = 16_384;

/// Below this many records, a batch update goes one record at a time (each moves the records
/// after it once; the one-pass batch also walks the whole directory).
const BATCH_MIN: usize = 4;

/// Records sorted by cell (x index, then y index), a cell's records in the order they came.
///
/// Invariant (the *canonical layout*): `recs` holds every record sorted by cell and, within a
/// cell, in insertion order; the directory lists exactly the non-empty cells, ascending. So
/// [`PackedGrid::iter`] is sorted by cell, and inserting its records one by one into an empty
/// grid appends each to the last cell, which rebuilds the same layout: a saved store continues
/// exactly (see [`crate::store::StoreSnapshot`]). Only the spare capacity may differ.
#[derive(Debug, Clone)]
pub(crate) struct PackedGrid {
    quantum: f64,
    /// The most records the grid will hold (the store's quota, at most [`PACKED_MAX`]).
    limit: usize,
    recs: Vec<Record>,
    /// The x index of each live column, ascending.
    cols: Vec<i32>,
    /// One past the last cell of each column, in `rows` and `ends`.
    col_end: Vec<u16>,
    /// The y index of each live cell, ascending within its column.
    rows: Vec<i32>,
    /// One past the last record of each cell, in `recs`.
    ends: Vec<u16>,
}

/// Where cell `k` (or column `k`) starts: the previous one's end.
#[inline]
fn start(ends: &[u16], k: usize) -> usize {
    if k == 0 { 0 } else { usize::from(ends[k - 1]) }
}

/// Adds `d` (1 or -1) to every offset of `ends`.
#[inline]
fn shift(ends: &mut [u16], d: i16) {
    for e in ends {
        *e = e.wrapping_add_signed(d);
    }
}

/// Inserts `v` at `at`, growing the vector by an eighth when full.
fn insert_at<T>(v: &mut Vec<T>, at: usize, x: T) {
    grow(v);
    v.insert(at, x);
}

/// Removes the element at `at`, releasing spare capacity beyond a third of the length.
fn remove_at<T>(v: &mut Vec<T>, at: usize) {
    v.remove(at);
    trim(v);
}

impl PackedGrid {
    /// An empty grid with square cells of side `cell_m` (> 0, checked by the caller) that will
    /// hold at most `limit <= PACKED_MAX` records.
    pub(crate) fn new(cell_m: f64, limit: usize) -> Self {
        debug_assert!(limit <= PACKED_MAX);
        Self {
            quantum: cell_m / super::QUANTA_PER_CELL,
            limit,
            recs: Vec::new(),
            cols: Vec::new(),
            col_end: Vec::new(),
            rows: Vec::new(),
            ends: Vec::new(),
        }
    }

    /// The position quantum `cell / 65536`, metres.
    pub(crate) fn quantum(&self) -> f64 {
        self.quantum
    }

    /// Number of records.
    pub(crate) fn len(&self) -> usize {
        self.recs.len()
    }

    /// Number of live (non-empty) cells.
    pub(crate) fn live_cells(&self) -> usize {
        self.rows.len()
    }

    /// The view of cell `k` of column `c`.
    #[inline]
    fn view(&self, c: usize, k: usize) -> CellView<'_> {
        let recs = &self.recs[start(&self.ends, k)..usize::from(self.ends[k])];
        CellView::new((self.cols[c], self.rows[k]), recs, self.quantum)
    }

    /// The cells of column `c`, as a range of `rows`.
    #[inline]
    fn column(&self, c: usize) -> std::ops::Range<usize> {
        start(&self.col_end, c)..usize::from(self.col_end[c])
    }

    /// The records in cell `key`, if it holds any. `O(log B)`.
    #[inline]
    #[cfg(test)]
    pub(crate) fn cell(&self, key: CellKey) -> Option<CellView<'_>> {
        let c = self.cols.binary_search(&key.0).ok()?;
        let cells = self.column(c);
        let k = self.rows[cells.clone()].binary_search(&key.1).ok()? + cells.start;
        Some(self.view(c, k))
    }

    /// Calls `f` with every live cell of x index in `i0..=i1` and y index in `j0..=j1`, in
    /// layout order: a binary search per column, then a contiguous scan.
    #[inline]
    pub(crate) fn for_each_in(
        &self,
        (i0, i1): (i32, i32),
        (j0, j1): (i32, i32),
        mut f: impl FnMut(CellKey, CellView<'_>),
    ) {
        let first = self.cols.partition_point(|&i| i < i0);
        for c in first..self.cols.len() {
            let i = self.cols[c];
            if i > i1 {
                break;
            }
            let cells = self.column(c);
            let from = cells.start + self.rows[cells.clone()].partition_point(|&j| j < j0);
            for k in from..cells.end {
                let j = self.rows[k];
                if j > j1 {
                    break;
                }
                f((i, j), self.view(c, k));
            }
        }
    }

    /// Calls `f` with the records of every live cell, in layout order.
    pub(crate) fn for_each_cell(&self, mut f: impl FnMut(CellKey, CellView<'_>)) {
        for c in 0..self.cols.len() {
            for k in self.column(c) {
                f((self.cols[c], self.rows[k]), self.view(c, k));
            }
        }
    }

    /// Every record, in layout order (sorted by cell).
    pub(crate) fn iter(&self) -> impl Iterator<Item = Entry> + '_ {
        (0..self.cols.len()).flat_map(move |c| {
            self.column(c).flat_map(move |k| {
                let key = (self.cols[c], self.rows[k]);
                self.recs[start(&self.ends, k)..usize::from(self.ends[k])]
                    .iter()
                    .map(move |r| join(key, r))
            })
        })
    }

    /// The cell and column holding record `rank < len`. `O(log B)`.
    #[inline]
    fn locate(&self, rank: usize) -> (usize, usize) {
        let k = self.ends.partition_point(|&e| usize::from(e) <= rank);
        let c = self.col_end.partition_point(|&e| usize::from(e) <= k);
        (c, k)
    }

    /// The record of rank `rank < len` (layout order). `O(log B)`.
    pub(crate) fn get(&self, rank: usize) -> Entry {
        let (c, k) = self.locate(rank);
        join((self.cols[c], self.rows[k]), &self.recs[rank])
    }

    /// Inserts a record at the end of its cell. `O(log B)` to find the cell, then the records
    /// and offsets after it move by one.
    pub(crate) fn insert(&mut self, e: Entry) {
        let ((i, j), rec) = split(&e);
        let c = match self.cols.binary_search(&i) {
            Ok(c) => c,
            Err(c) => {
                let at = start(&self.col_end, c) as u16;
                insert_at(&mut self.cols, c, i);
                insert_at(&mut self.col_end, c, at);
                c
            }
        };
        let cells = self.column(c);
        let k = match self.rows[cells.clone()].binary_search(&j) {
            Ok(k) => cells.start + k,
            Err(k) => {
                let k = cells.start + k;
                let at = start(&self.ends, k) as u16;
                insert_at(&mut self.rows, k, j);
                insert_at(&mut self.ends, k, at);
                shift(&mut self.col_end[c..], 1);
                k
            }
        };
        assert!(
            self.recs.len() < usize::from(u16::MAX),
            "packed grid over 65,535 records"
        );
        if self.recs.len() == self.recs.capacity() {
            // Grow by an eighth, never past the quota.
            let room = self.limit.saturating_sub(self.recs.len());
            self.recs
                .reserve_exact((self.recs.len() / 8).min(room).max(1));
        }
        self.recs.insert(usize::from(self.ends[k]), rec);
        shift(&mut self.ends[k..], 1);
    }

    /// Removes and returns a record drawn uniformly among all records (one draw of
    /// `random_range(0..len)`, the record of that rank). The caller guarantees the grid is
    /// not empty.
    pub(crate) fn remove_random(&mut self, rng: &mut impl Rng) -> Entry {
        self.remove_rank(draw_rank(rng, self.recs.len()))
    }

    /// Replaces the record of rank `rank < len` by `e`, returning the old one: the layout of
    /// [`PackedGrid::remove_rank`] then [`PackedGrid::insert`] (it is canonical), with only the
    /// records between the two places moving, a third of the grid on average instead of all
    /// of it.
    pub(crate) fn replace(&mut self, rank: usize, e: Entry) -> Entry {
        let ((i, j), rec) = split(&e);
        let (c, k) = self.locate(rank);
        let alone = start(&self.ends, k) + 1 == usize::from(self.ends[k]);
        let target = self.cols.binary_search(&i).ok().and_then(|ct| {
            let cells = self.column(ct);
            let kt = self.rows[cells.clone()].binary_search(&j).ok()?;
            Some(cells.start + kt)
        });
        // A cell that appears or empties changes the directory: the general path.
        let Some(kt) = target.filter(|&kt| !alone || kt == k) else {
            let old = self.remove_rank(rank);
            self.insert(e);
            return old;
        };
        let old = join((self.cols[c], self.rows[k]), &self.recs[rank]);
        let t = usize::from(self.ends[kt]);
        if rank < t {
            // The records after `rank`, up to the target cell's end, move down by one.
            self.recs.copy_within(rank + 1..t, rank);
            self.recs[t - 1] = rec;
            shift(&mut self.ends[k..kt], -1);
        } else {
            // The target cell comes first: the records from its end up to `rank` move up.
            self.recs.copy_within(t..rank, t + 1);
            self.recs[t] = rec;
            shift(&mut self.ends[kt..k], 1);
        }
        old
    }

    /// Removes and returns the record of rank `rank < len`.
    pub(crate) fn remove_rank(&mut self, rank: usize) -> Entry {
        let (c, k) = self.locate(rank);
        let e = join((self.cols[c], self.rows[k]), &self.recs[rank]);
        remove_at(&mut self.recs, rank);
        shift(&mut self.ends[k..], -1);
        if start(&self.ends, k) == usize::from(self.ends[k]) {
            remove_at(&mut self.rows, k);
            remove_at(&mut self.ends, k);
            shift(&mut self.col_end[c..], -1);
            if start(&self.col_end, c) == usize::from(self.col_end[c]) {
                remove_at(&mut self.cols, c);
                remove_at(&mut self.col_end, c);
            }
        }
        e
    }

    /// Inserts the records of `es` as [`PackedGrid::insert`] one by one would (each at the end
    /// of its cell, in order); from [`BATCH_MIN`] records on, in one pass: `O(C + m log m)`
    /// for `m` records instead of `O(m C)`.
    pub(crate) fn insert_many(&mut self, es: &[Entry]) {
        if es.len() < BATCH_MIN {
            es.iter().for_each(|&e| self.insert(e));
            return;
        }
        let mut new: Vec<(CellKey, Record)> = es.iter().map(split).collect();
        // Stable: the records of one cell keep their order.
        new.sort_by_key(|n| n.0);
        let old_len = self.recs.len();
        let total = old_len + new.len();
        assert!(
            total < usize::from(u16::MAX),
            "packed grid over 65,535 records"
        );
        if total > self.recs.capacity() {
            let want = total.max((old_len + old_len / 8).min(self.limit));
            self.recs.reserve_exact(want - old_len);
        }
        // The merged directory: each cell with its old records and its new ones.
        struct Merged {
            key: CellKey,
            old: std::ops::Range<usize>,
            new: std::ops::Range<usize>,
        }
        let mut merged: Vec<Merged> = Vec::with_capacity(self.rows.len() + new.len());
        // The cells of new records only, up to (not including) `bound`.
        let new_cells = |merged: &mut Vec<Merged>, n: &mut usize, bound: Option<CellKey>| {
            while *n < new.len() && bound.is_none_or(|b| new[*n].0 < b) {
                let from = *n;
                while *n < new.len() && new[*n].0 == new[from].0 {
                    *n += 1;
                }
                merged.push(Merged {
                    key: new[from].0,
                    old: 0..0,
                    new: from..*n,
                });
            }
        };
        let mut n = 0;
        for c in 0..self.cols.len() {
            for k in self.column(c) {
                let key = (self.cols[c], self.rows[k]);
                new_cells(&mut merged, &mut n, Some(key));
                let from = n;
                while n < new.len() && new[n].0 == key {
                    n += 1;
                }
                merged.push(Merged {
                    key,
                    old: start(&self.ends, k)..usize::from(self.ends[k]),
                    new: from..n,
                });
            }
        }
        new_cells(&mut merged, &mut n, None);
        // Place the records back to front: every old block moves up (by the new records in the
        // cells before it), so nothing is overwritten before it is moved.
        let blank = Record {
            dx: 0,
            dy: 0,
            t: 0.0,
            tag: 0,
        };
        self.recs.resize(total, blank);
        let mut w = total;
        for m in merged.iter().rev() {
            for (j, i) in m.new.clone().rev().enumerate() {
                self.recs[w - 1 - j] = new[i].1;
            }
            w -= m.new.len();
            w -= m.old.len();
            self.recs.copy_within(m.old.clone(), w);
        }
        debug_assert_eq!(w, 0);
        // The new directory.
        let (mut cols, mut col_end) = (Vec::new(), Vec::new());
        let (mut rows, mut ends) = (
            Vec::with_capacity(merged.len()),
            Vec::with_capacity(merged.len()),
        );
        let mut end = 0;
        for m in &merged {
            if cols.last() != Some(&m.key.0) {
                cols.push(m.key.0);
                col_end.push(0);
            }
            end += m.old.len() + m.new.len();
            rows.push(m.key.1);
            ends.push(end as u16);
            if let Some(e) = col_end.last_mut() {
                *e = rows.len() as u16;
            }
        }
        cols.shrink_to_fit();
        col_end.shrink_to_fit();
        (self.cols, self.col_end, self.rows, self.ends) = (cols, col_end, rows, ends);
    }

    /// Removes `k <= len` records drawn uniformly without replacement, calling `f` with each:
    /// below [`BATCH_MIN`] as [`PackedGrid::remove_random`] `k` times, otherwise the records of
    /// one `rand::seq::index::sample(len, k)`, reported in layout order and removed in one pass
    /// (`O(C + k log k)` instead of `O(k C)`).
    pub(crate) fn remove_random_many(
        &mut self,
        rng: &mut impl Rng,
        k: usize,
        mut f: impl FnMut(&Entry),
    ) {
        if k < BATCH_MIN {
            (0..k).for_each(|_| f(&self.remove_random(rng)));
            return;
        }
        let len = self.recs.len();
        let mut idx = rand::seq::index::sample(rng, len, k).into_vec();
        idx.sort_unstable();
        // The removed records, cell by cell, and the cells' new ends.
        let (mut p, mut emptied, mut s) = (0, false, 0);
        for c in 0..self.cols.len() {
            for cell in self.column(c) {
                // `s`: the cell's start before the removal (the previous end is already new).
                let e = usize::from(self.ends[cell]);
                let before = p;
                while p < k && idx[p] < e {
                    f(&join((self.cols[c], self.rows[cell]), &self.recs[idx[p]]));
                    p += 1;
                }
                emptied |= p - before == e - s;
                self.ends[cell] = (e - p) as u16;
                s = e;
            }
        }
        // The records: the runs between removed ones move down, one copy a run.
        let mut w = idx[0];
        for (i, &r) in idx.iter().enumerate() {
            let next = idx.get(i + 1).copied().unwrap_or(len);
            self.recs.copy_within(r + 1..next, w);
            w += next - r - 1;
        }
        self.recs.truncate(w);
        trim(&mut self.recs);
        if emptied {
            self.drop_empty_cells();
        }
    }

    /// Removes the directory entries of cells without records, and of columns without cells.
    fn drop_empty_cells(&mut self) {
        // In place: the write index `wk` never passes the read index `cell`.
        let (mut wk, mut wc, mut cell, mut prev_end) = (0, 0, 0, 0);
        for c in 0..self.cols.len() {
            let (col, col_end) = (self.cols[c], usize::from(self.col_end[c]));
            let first = wk;
            while cell < col_end {
                let end = self.ends[cell];
                if end > prev_end {
                    self.rows[wk] = self.rows[cell];
                    self.ends[wk] = end;
                    wk += 1;
                }
                (cell, prev_end) = (cell + 1, end);
            }
            if wk > first {
                self.cols[wc] = col;
                self.col_end[wc] = wk as u16;
                wc += 1;
            }
        }
        self.rows.truncate(wk);
        self.ends.truncate(wk);
        self.cols.truncate(wc);
        self.col_end.truncate(wc);
        trim(&mut self.rows);
        trim(&mut self.ends);
        trim(&mut self.cols);
        trim(&mut self.col_end);
    }

    /// Heap bytes held: the records and the directory, with their spare capacity.
    pub(crate) fn memory_bytes(&self) -> usize {
        self.recs.capacity() * size_of::<Record>()
            + self.cols.capacity() * size_of::<i32>()
            + self.col_end.capacity() * size_of::<u16>()
            + self.rows.capacity() * size_of::<i32>()
            + self.ends.capacity() * size_of::<u16>()
    }

    /// The whole layout, for comparing two grids in tests: the cells with their records in
    /// layout order.
    #[cfg(test)]
    pub(crate) fn layout(&self) -> Vec<(CellKey, Vec<Record>)> {
        let mut out = Vec::new();
        self.for_each_cell(|key, v| out.push((key, v.recs.to_vec())));
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::index::grid::encode;
    use rand::SeedableRng as _;

    fn entry(x: f64, y: f64, t: f32) -> Entry {
        let q = 1.0 / super::super::QUANTA_PER_CELL;
        Entry {
            x: encode(x, q),
            y: encode(y, q),
            t,
            tag: (t as u32 % 7) as u16,
        }
    }

    /// The oracle: a plain vector in the same order (sorted by cell, stable within a cell).
    fn oracle_insert(v: &mut Vec<Entry>, e: Entry) {
        let key = |e: &Entry| (e.x >> 16, e.y >> 16);
        let at = v.partition_point(|o| key(o) <= key(&e));
        v.insert(at, e);
    }

    #[test]
    fn churn_matches_a_sorted_vector_and_windows_match_a_scan() {
        use rand::RngExt as _;
        let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(5);
        let mut g = PackedGrid::new(1.0, 2000);
        let mut oracle: Vec<Entry> = Vec::new();
        let mut rng_g = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(9);
        let mut rng_o = rng_g.clone();
        for step in 0..20_000 {
            // Clustered and scattered points, both signs, so cells and columns come and go.
            let e = if step % 3 == 0 {
                entry(
                    rng.random_range(-40.0..40.0),
                    rng.random_range(-30.0..30.0),
                    step as f32,
                )
            } else {
                entry(
                    rng.random_range(-2.5..2.5),
                    rng.random_range(-1.5..3.5),
                    step as f32,
                )
            };
            let grow = g.len() < 50 || (g.len() < 2000 && rng.random_bool(0.5));
            if grow {
                g.insert(e);
                oracle_insert(&mut oracle, e);
            } else {
                let got = g.remove_random(&mut rng_g);
                let rank = rng_o.random_range(0..oracle.len() as u32) as usize;
                assert_eq!(got, oracle.remove(rank), "step {step}");
            }
            if step % 997 == 0 {
                assert_eq!(g.iter().collect::<Vec<_>>(), oracle, "step {step}");
                for (r, o) in oracle.iter().enumerate() {
                    assert_eq!(g.get(r), *o);
                }
                let mut cells: Vec<(i64, i64)> =
                    oracle.iter().map(|e| (e.x >> 16, e.y >> 16)).collect();
                cells.dedup();
                assert_eq!(g.live_cells(), cells.len());
                // A window: every cell the scan finds, with its records, and nothing else.
                let (i0, i1, j0, j1) = (-3, 2, -2, 4);
                let mut seen = Vec::new();
                g.for_each_in((i0, i1), (j0, j1), |key, v| {
                    assert_eq!(g.cell(key).map(|c| c.recs.len()), Some(v.recs.len()));
                    seen.extend(v.recs.iter().map(|r| v.entry(r)));
                });
                let expect: Vec<Entry> = oracle
                    .iter()
                    .filter(|e| {
                        let (i, j) = (e.x >> 16, e.y >> 16);
                        (i64::from(i0)..=i64::from(i1)).contains(&i)
                            && (i64::from(j0)..=i64::from(j1)).contains(&j)
                    })
                    .copied()
                    .collect();
                assert_eq!(seen, expect, "step {step}");
            }
        }
        assert_eq!(g.cell((1000, 1000)).map(|c| c.recs.len()), None);
        // Never more room than the limit, at any time.
        assert!(g.recs.capacity() <= 2000);
    }

    #[test]
    fn batches_match_one_by_one_updates() {
        use rand::RngExt as _;
        let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(21);
        let mut g = PackedGrid::new(1.0, 3000);
        let mut oracle: Vec<Entry> = Vec::new();
        for round in 0..300 {
            // A batch of new records: some in live cells, some in new ones, duplicates of
            // cells within the batch, in no order.
            let m = [0, 1, 3, 4, 7, 40, 300][round % 7];
            let batch: Vec<Entry> = (0..m)
                .map(|i| {
                    let spread = if i % 4 == 0 { 30.0 } else { 3.0 };
                    entry(
                        rng.random_range(-spread..spread),
                        rng.random_range(-spread..spread),
                        (round * 1000 + i) as f32,
                    )
                })
                .filter(|_| oracle.len() + m <= 3000)
                .collect();
            let mut one = g.clone();
            batch.iter().for_each(|&e| one.insert(e));
            g.insert_many(&batch);
            assert_eq!(g.layout(), one.layout(), "round {round}");
            batch.iter().for_each(|&e| oracle_insert(&mut oracle, e));
            // Then remove k at random: the records of the drawn ranks, in layout order.
            let k = rng.random_range(0..=(oracle.len() / 3).min(200));
            let mut rng_o = rng.clone();
            let mut removed = Vec::new();
            g.remove_random_many(&mut rng, k, |e| removed.push(*e));
            let expect: Vec<Entry> = if k < BATCH_MIN {
                (0..k)
                    .map(|_| {
                        let r = rng_o.random_range(0..oracle.len() as u32) as usize;
                        oracle.remove(r)
                    })
                    .collect()
            } else {
                let mut idx = rand::seq::index::sample(&mut rng_o, oracle.len(), k).into_vec();
                idx.sort_unstable();
                let gone: Vec<Entry> = idx.iter().map(|&i| oracle[i]).collect();
                for &i in idx.iter().rev() {
                    oracle.remove(i);
                }
                gone
            };
            assert_eq!(removed, expect, "round {round}");
            assert_eq!(g.iter().collect::<Vec<_>>(), oracle, "round {round}");
            let mut cells: Vec<(i64, i64)> =
                oracle.iter().map(|e| (e.x >> 16, e.y >> 16)).collect();
            cells.dedup();
            assert_eq!(g.live_cells(), cells.len());
            assert!(g.recs.capacity() <= 3000);
        }
        // And a batch that empties the grid leaves no cells.
        let n = g.len();
        g.remove_random_many(&mut rng, n, |_| {});
        assert_eq!((g.len(), g.live_cells(), g.cols.len()), (0, 0, 0));
    }

    #[test]
    fn a_replacement_is_a_removal_then_an_insertion() {
        use rand::RngExt as _;
        let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(31);
        let mut g = PackedGrid::new(1.0, 400);
        for step in 0..400 {
            let x = rng.random_range(-6.0..6.0);
            g.insert(entry(x, rng.random_range(-4.0..4.0), step as f32));
        }
        for step in 0..20_000 {
            // Mostly into live cells; some into new ones, far out, so single-record cells
            // appear and empty.
            let spread = if step % 5 == 0 { 30.0 } else { 5.0 };
            let e = entry(
                rng.random_range(-spread..spread),
                rng.random_range(-spread..spread),
                step as f32,
            );
            let rank = rng.random_range(0..g.len());
            let mut h = g.clone();
            let old = h.remove_rank(rank);
            h.insert(e);
            assert_eq!(g.replace(rank, e), old, "step {step}");
            assert_eq!(g.layout(), h.layout(), "step {step}");
            assert_eq!(g.live_cells(), h.live_cells());
        }
    }

    #[test]
    fn the_layout_is_rebuilt_from_the_record_order() {
        use rand::RngExt as _;
        let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(13);
        let mut g = PackedGrid::new(1.0, 1000);
        for step in 0..5000 {
            if g.len() == 1000 {
                g.remove_random(&mut rng);
            }
            let x = rng.random_range(-9.0..9.0);
            g.insert(entry(x, x * 0.3 + rng.random_range(-1.0..1.0), step as f32));
        }
        let mut h = PackedGrid::new(1.0, 1000);
        for e in g.iter() {
            h.insert(e);
        }
        assert_eq!(g.layout(), h.layout());
        let mut rng2 = rng.clone();
        for step in 0..500 {
            let e = entry(f64::from(step) * 0.01, -1.0, step as f32);
            assert_eq!(g.remove_random(&mut rng), h.remove_random(&mut rng2));
            g.insert(e);
            h.insert(e);
        }
        assert_eq!(g.layout(), h.layout());
        // Emptying it releases every cell.
        while g.len() > 0 {
            g.remove_random(&mut rng);
        }
        assert_eq!((g.live_cells(), g.cols.len()), (0, 0));
    }

    #[test]
    fn a_full_small_store_costs_little_more_than_its_records() {
        // 1000 records in about 170 cells, as on the weeds run.
        let mut g = PackedGrid::new(1.0, 1000);
        for i in 0..1000 {
            let k = f64::from(i);
            g.insert(entry((k * 7.31) % 13.0, (k * 3.17) % 13.0, i as f32));
        }
        let cells = g.live_cells();
        assert!(cells > 150, "{cells}");
        assert_eq!(g.recs.capacity(), 1000);
        let per_cell = (g.memory_bytes() - 10_000) as f64 / cells as f64;
        assert!(per_cell < 8.5, "{per_cell} bytes a cell");
    }
}
