//! A uniform hash grid of buckets that both stores and indexes the observations.

use std::hash::Hasher;

use rand::{Rng, RngExt as _};

use super::fenwick::Fenwick;
use super::mintree::MinTree;
use super::table::CellTable;

/// Quanta per cell side: a position is stored as a `u16` offset inside its cell.
pub(crate) const QUANTA_PER_CELL: f64 = 65536.0;

/// One stored observation as its bucket holds it: 10 bytes.
///
/// The bucket knows its cell; the record keeps the position inside it as two `u16` offsets in
/// quanta of `cell / 65536` (30.5 um in the default 2 m cells), the time as `f32` seconds from
/// the store's time origin and the tag. The precision of a position is the quantum, the same
/// everywhere (it does not degrade with the distance to the origin, as `f32` metres did): a
/// position is decoded at the centre of its quantum, so within half a quantum of the input
/// (see [`encode`] and [`decode`], the only place either is computed).
///
/// `packed(2)` (the fields stay 2-byte aligned; `t` is read by value, never by reference).
#[repr(C, packed(2))]
#[derive(Clone, Copy, PartialEq)]
pub(crate) struct Record {
    /// Offset in x inside the cell, quanta.
    pub(crate) dx: u16,
    /// Offset in y inside the cell, quanta.
    pub(crate) dy: u16,
    /// Seconds from the store's time origin.
    pub(crate) t: f32,
    /// The observation's tag.
    pub(crate) tag: u16,
}

const _: () = assert!(size_of::<Record>() == 10);

impl std::fmt::Debug for Record {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (dx, dy, t, tag) = (self.dx, self.dy, self.t, self.tag);
        f.debug_struct("Record")
            .field("dx", &dx)
            .field("dy", &dy)
            .field("t", &t)
            .field("tag", &tag)
            .finish()
    }
}

/// A stored observation with its whole position: what goes into and comes out of the grid.
///
/// `x`, `y` are the integer quanta `floor(local / quantum)` from the store's origin
/// (`quantum = cell / 65536`); the cell is `x >> 16` and the record's offset `x & 0xffff`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Entry {
    /// Quanta from the origin along x.
    pub(crate) x: i64,
    /// Quanta from the origin along y.
    pub(crate) y: i64,
    /// Seconds from the store's time origin.
    pub(crate) t: f32,
    /// The observation's tag.
    pub(crate) tag: u16,
}

/// The quantum index `floor(v / quantum)` of a local coordinate `v` (metres; finite and within
/// the store's offset limit, so the result fits with room to spare). Exact and reproducible:
/// one IEEE division and a floor.
#[inline]
pub(crate) fn encode(v: f64, quantum: f64) -> i64 {
    // floor() is a library call on baseline x86-64: truncate, then step down for negative
    // non-integers.
    let x = v / quantum;
    let t = x as i64;
    t - i64::from((t as f64) > x)
}

/// The local coordinate of quantum index `q`: the centre of the quantum, `(q + 1/2) quantum`,
/// as [`decode_in_cell`] computes it for every reader.
#[inline]
pub(crate) fn decode(q: i64, quantum: f64) -> f64 {
    decode_in_cell(cell_base(q >> 16), (q & 0xffff) as u16, quantum)
}

/// `i 65536 + 1/2` for cell index `i` along an axis: exact in `f64`, as is any `u16` offset
/// added to it.
#[inline]
fn cell_base(i: i64) -> f64 {
    (i << 16) as f64 + 0.5
}

/// The one decoding arithmetic: the coordinate of offset `off` in the cell whose
/// [`cell_base`] is `base`, `(base + off) quantum`: `(q + 1/2) quantum` for `q = i 65536 + off`
/// with one rounding (the sum is exact), so [`encode`] of it gives `q` back (its error is far
/// below the half quantum of margin), also after a round trip through world coordinates.
/// Readers of a cell's records compute `base` once per cell, leaving an add and a multiply per
/// coordinate in the query loops.
#[inline]
pub(crate) fn decode_in_cell(base: f64, off: u16, quantum: f64) -> f64 {
    (base + f64::from(off)) * quantum
}

/// The cell index `floor(v / cell)` of a local coordinate `v`, given `inv_cell = 1 / cell`.
#[inline]
pub(super) fn cell_index(v: f64, inv_cell: f64) -> i32 {
    // floor() is a library call on baseline x86-64 (no SSE4.1): truncate, then step down
    // for negative non-integers. `as` saturates, and so does the step down, so far-away
    // queries stay well defined (a cell no record is in).
    let x = v * inv_cell;
    let t = x as i32;
    t.saturating_sub(i32::from(f64::from(t) > x))
}

/// A uniformly random rank in `0..len` (`len >= 1`): the one draw by which both layouts, and
/// the store's paired replacement, pick the record to evict.
#[inline]
pub(crate) fn draw_rank(rng: &mut impl Rng, len: usize) -> usize {
    rng.random_range(0..len as u32) as usize
}

/// Integer cell coordinates `(floor(x / cell), floor(y / cell))`.
pub(crate) type CellKey = (i32, i32);

/// Hasher for cell keys: the two `i32` are packed into one `u64` and finished with
/// MurmurHash3's 64-bit finaliser, so neighbouring cells spread over the whole table (the cell
/// table takes its slot from the low bits). Deterministic; the table's order never reaches an
/// output (iteration goes over the bucket vector).
#[derive(Default, Clone, Copy)]
pub(crate) struct CellHasher(u64);

impl Hasher for CellHasher {
    fn finish(&self) -> u64 {
        let mut h = self.0;
        h ^= h >> 33;
        h = h.wrapping_mul(0xff51_afd7_ed55_8ccd);
        h ^= h >> 33;
        h = h.wrapping_mul(0xc4ce_b9fe_1a85_ec53);
        h ^ (h >> 33)
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0 << 8) ^ u64::from(b);
        }
    }
    fn write_i32(&mut self, v: i32) {
        self.0 = (self.0 << 32) ^ u64::from(v as u32);
    }
}

/// One cell's observations.
#[derive(Debug, Clone)]
struct Bucket {
    key: CellKey,
    recs: Vec<Record>,
}

/// The forgetting keys of one bucket's records (keyed grids only, in [`BucketGrid`]'s `keys`,
/// parallel to its buckets, so an unkeyed grid's buckets stay small).
#[derive(Debug, Clone, Default)]
struct Keys {
    /// Parallel to the bucket's `recs`.
    keys: Vec<f64>,
    /// Index in `keys` of the smallest key, the first on ties.
    min_at: u32,
    /// The smallest key of each run of [`KEY_CHUNK`] keys: after a removal only two runs
    /// change, so the bucket's new minimum costs `O(KEY_CHUNK + s / KEY_CHUNK)` instead of a
    /// rescan of all `s` keys.
    chunk_mins: Vec<f64>,
}

/// Keeps a vector's spare capacity within a third of its length: a bucket (or the bucket
/// table) that has shrunk does not hold on to the memory of its busiest moment.
pub(super) fn trim<T>(v: &mut Vec<T>) {
    if v.len() < v.capacity() * 3 / 4 {
        v.shrink_to(v.len() + v.len() / 8 + 1);
    }
}

/// Room for one more element, growing a full vector by an eighth (at least one) rather than
/// doubling it: little slack (bounded memory is the point); each element is copied `O(8)`
/// times, still amortised `O(1)`. Returns the elements reserved (0 if there was room).
pub(super) fn grow<T>(v: &mut Vec<T>) -> usize {
    if v.len() < v.capacity() {
        return 0;
    }
    let extra = (v.len() / 8).max(1);
    v.reserve_exact(extra);
    extra
}

/// Keys per run of [`Keys::chunk_mins`].
const KEY_CHUNK: usize = 32;

impl Keys {
    /// The smallest key of run `c`.
    fn chunk_min(&self, c: usize) -> f64 {
        let end = ((c + 1) * KEY_CHUNK).min(self.keys.len());
        self.keys[c * KEY_CHUNK..end]
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min)
    }

    /// Sets [`Keys::min_at`] to the first smallest key from the run minima, and returns it.
    fn refresh_min(&mut self) -> f64 {
        let mut c = 0;
        for (i, &m) in self.chunk_mins.iter().enumerate() {
            if m < self.chunk_mins[c] {
                c = i;
            }
        }
        let m = self.chunk_mins[c];
        let start = c * KEY_CHUNK;
        let off = self.keys[start..]
            .iter()
            .position(|&k| k == m)
            .map_or(start, |i| start + i);
        self.min_at = off as u32;
        m
    }

    /// Appends `key`; returns whether it is the new smallest (the first on ties stays).
    fn push(&mut self, key: f64) -> bool {
        self.keys.push(key);
        let i = self.keys.len() - 1;
        if i.is_multiple_of(KEY_CHUNK) {
            self.chunk_mins.push(key);
        } else if let Some(last) = self.chunk_mins.last_mut() {
            *last = last.min(key);
        }
        if i == 0 || key < self.keys[self.min_at as usize] {
            self.min_at = i as u32;
            return true;
        }
        false
    }

    /// Removes key `off` as `Vec::swap_remove` does (the last key moves into `off`) from a
    /// bucket that keeps at least one record; returns the new smallest key.
    fn swap_remove(&mut self, off: usize) -> f64 {
        self.keys.swap_remove(off);
        trim(&mut self.keys);
        // The last key moved into `off`: its run and the (shortened) last run change.
        let runs = self.keys.len().div_ceil(KEY_CHUNK);
        self.chunk_mins.truncate(runs);
        if off < self.keys.len() {
            self.chunk_mins[off / KEY_CHUNK] = self.chunk_min(off / KEY_CHUNK);
        }
        self.chunk_mins[runs - 1] = self.chunk_min(runs - 1);
        // The first smallest key (the layout stays a function of the record order).
        self.refresh_min()
    }

    /// Heap bytes of the two vectors.
    fn heap_bytes(&self) -> usize {
        (self.keys.capacity() + self.chunk_mins.capacity()) * size_of::<f64>()
    }
}

/// A read-only view of one cell's observations.
#[derive(Debug, Clone, Copy)]
pub(crate) struct CellView<'a> {
    /// The records, in no particular order.
    pub(crate) recs: &'a [Record],
    /// The cell.
    key: CellKey,
    /// [`cell_base`] of the cell's x and y indices.
    base: (f64, f64),
    quantum: f64,
}

impl<'a> CellView<'a> {
    /// The view of `recs`, the records of cell `key` in a grid of position quantum `quantum`.
    #[inline]
    pub(super) fn new(key: CellKey, recs: &'a [Record], quantum: f64) -> Self {
        Self {
            recs,
            key,
            base: (cell_base(i64::from(key.0)), cell_base(i64::from(key.1))),
            quantum,
        }
    }

    /// The whole record: its offsets added to the cell's corner.
    #[inline]
    pub(crate) fn entry(&self, r: &Record) -> Entry {
        join(self.key, r)
    }

    /// A record's local position, metres (through [`decode`]).
    #[inline]
    pub(crate) fn position(&self, r: &Record) -> (f64, f64) {
        (
            decode_in_cell(self.base.0, r.dx, self.quantum),
            decode_in_cell(self.base.1, r.dy, self.quantum),
        )
    }

    /// The local positions of the cell's records, metres, in record order.
    #[inline]
    pub(crate) fn positions(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.recs.iter().map(|r| self.position(r))
    }
}

/// The entry of record `r` in cell `key`: the inverse of [`split`].
#[inline]
pub(super) fn join(key: CellKey, r: &Record) -> Entry {
    Entry {
        x: (i64::from(key.0) << 16) + i64::from(r.dx),
        y: (i64::from(key.1) << 16) + i64::from(r.dy),
        t: r.t,
        tag: r.tag,
    }
}

/// The cell of an entry and its record (the offsets inside the cell).
#[inline]
pub(super) fn split(e: &Entry) -> (CellKey, Record) {
    // The store keeps |local| <= 2 MAX_OFFSET_M and cells of 1 mm or more, so the cell
    // indices fit an i32 with room to spare.
    let key = ((e.x >> 16) as i32, (e.y >> 16) as i32);
    let rec = Record {
        dx: (e.x & 0xffff) as u16,
        dy: (e.y & 0xffff) as u16,
        t: e.t,
        tag: e.tag,
    };
    (key, rec)
}

/// The grid: a bucket of records per non-empty square cell, found through the cell table.
///
/// - Insert and remove are `O(log B)` (the Fenwick tree over bucket sizes; `B` live buckets).
/// - A uniformly random record is found in `O(log B)` ([`BucketGrid::remove_random`]).
/// - Memory is proportional to the records: an emptied bucket is released and the last bucket
///   takes its id, so no map extent is preset and nothing is copied when the mapped area grows.
///
/// Invariant (the *canonical layout*): bucket ids are exactly `0..B`, every bucket is non-empty,
/// and [`BucketGrid::iter`] lists the buckets in id order. So the whole layout (bucket order,
/// record order within a bucket, the Fenwick tree) is a function of the record order alone:
/// inserting the records of [`BucketGrid::iter`] one by one into an empty grid with the same
/// cell size rebuilds the same layout, and every later operation behaves the same on both.
/// This is what lets a saved store continue exactly (see [`crate::store::StoreSnapshot`]).
/// Only the spare capacity of the vectors (hence [`BucketGrid::memory_bytes`]) may differ.
///
/// A *keyed* grid ([`BucketGrid::new_keyed`], for [`crate::Policy::HalfLife`]) also holds one
/// `f64` key per record (in a [`Keys`] per bucket, parallel to the records), the smallest key of
/// every run of [`KEY_CHUNK`] keys and of each bucket, and a [`MinTree`] over the buckets'
/// smallest keys: the record with the smallest key is found in `O(log B)` and removed in
/// `O(KEY_CHUNK + s / KEY_CHUNK + log B)` (`s` records in its bucket; only two runs change).
/// At C = 10^6 (about 1300 records per default cell) that made the half-life policy's ingest
/// 8x faster than a rescan of the whole bucket (`ingest` bench: 0.24 -> 1.9 M observations/s). The canonical layout holds for keyed grids too (records inserted
/// with their keys in [`BucketGrid::iter`] order rebuild the same layout).
#[derive(Debug, Clone)]
pub(crate) struct BucketGrid {
    /// `cell_m / 65536`: the position quantum.
    quantum: f64,
    /// Cell key -> bucket id.
    map: CellTable,
    buckets: Vec<Bucket>,
    sizes: Fenwick,
    len: usize,
    keyed: bool,
    /// The buckets' keys, parallel to `buckets` (empty unless keyed).
    keys: Vec<Keys>,
    mins: MinTree,
}

impl BucketGrid {
    /// An empty grid with square cells of side `cell_m` (> 0, checked by the caller).
    pub(crate) fn new(cell_m: f64) -> Self {
        Self {
            quantum: cell_m / QUANTA_PER_CELL,
            map: CellTable::default(),
            buckets: Vec::new(),
            sizes: Fenwick::default(),
            len: 0,
            keyed: false,
            keys: Vec::new(),
            mins: MinTree::default(),
        }
    }

    /// An empty keyed grid: every record carries a forgetting key (see [`BucketGrid`]).
    pub(crate) fn new_keyed(cell_m: f64) -> Self {
        Self {
            keyed: true,
            ..Self::new(cell_m)
        }
    }

    /// Whether records carry keys.
    pub(crate) fn is_keyed(&self) -> bool {
        self.keyed
    }

    /// The position quantum `cell / 65536`, metres.
    pub(crate) fn quantum(&self) -> f64 {
        self.quantum
    }

    /// Number of records.
    pub(crate) fn len(&self) -> usize {
        self.len
    }

    /// The view of one bucket.
    #[inline]
    fn view<'a>(&self, b: &'a Bucket) -> CellView<'a> {
        CellView::new(b.key, &b.recs, self.quantum)
    }

    /// The records in cell `(i, j)`, if it holds any.
    #[inline]
    pub(crate) fn cell(&self, key: CellKey) -> Option<CellView<'_>> {
        let buckets = &self.buckets;
        self.map
            .get(key, |id| buckets[id as usize].key)
            .map(|b| self.view(&buckets[b as usize]))
    }

    /// The local position of an entry, metres (through [`decode`]).
    #[inline]
    #[cfg(test)]
    pub(crate) fn position(&self, e: &Entry) -> (f64, f64) {
        (decode(e.x, self.quantum), decode(e.y, self.quantum))
    }

    /// Number of live (non-empty) cells.
    pub(crate) fn live_cells(&self) -> usize {
        self.map.len()
    }

    /// Calls `f` with the records of every live cell, in bucket-id order (deterministic).
    pub(crate) fn for_each_cell(&self, mut f: impl FnMut(CellKey, CellView<'_>)) {
        for b in &self.buckets {
            if !b.recs.is_empty() {
                f(b.key, self.view(b));
            }
        }
    }

    /// Calls `f` with every live cell of x index in `i0..=i1` and y index in `j0..=j1`: a
    /// table look-up per cell of the window (x-major), or, when the window spans more cells
    /// than are live, a pass over the live cells in bucket-id order.
    #[inline]
    pub(crate) fn for_each_in(
        &self,
        (i0, i1): (i32, i32),
        (j0, j1): (i32, i32),
        mut f: impl FnMut(CellKey, CellView<'_>),
    ) {
        let cells = (i64::from(i1) - i64::from(i0) + 1) * (i64::from(j1) - i64::from(j0) + 1);
        if cells > self.live_cells() as i64 {
            self.for_each_cell(|(i, j), v| {
                if (i0..=i1).contains(&i) && (j0..=j1).contains(&j) {
                    f((i, j), v);
                }
            });
        } else {
            for i in i0..=i1 {
                for j in j0..=j1 {
                    if let Some(v) = self.cell((i, j)) {
                        f((i, j), v);
                    }
                }
            }
        }
    }

    /// Every record, in bucket-id order (deterministic for a given history; see the canonical
    /// layout invariant of [`BucketGrid`]).
    pub(crate) fn iter(&self) -> impl Iterator<Item = Entry> + '_ {
        self.buckets.iter().flat_map(|b| {
            let v = self.view(b);
            b.recs.iter().map(move |r| v.entry(r))
        })
    }

    /// The record of global rank `rank < len` (bucket-id order). `O(log B)`.
    pub(crate) fn get(&self, rank: usize) -> Entry {
        let (b, off) = self.sizes.find(rank as u32);
        let b = &self.buckets[b];
        self.view(b).entry(&b.recs[off as usize])
    }

    /// Inserts a record (unkeyed grids).
    pub(crate) fn insert(&mut self, e: Entry) {
        debug_assert!(!self.keyed, "a keyed grid needs a key per record");
        self.insert_with(e, 0.0);
    }

    /// Inserts a record with its forgetting key (keyed grids). `O(log B)`.
    pub(crate) fn insert_keyed(&mut self, e: Entry, key: f64) {
        debug_assert!(self.keyed);
        self.insert_with(e, key);
    }

    fn insert_with(&mut self, e: Entry, key: f64) {
        let (cell, rec) = split(&e);
        let b = match self.map.get(cell, |id| self.buckets[id as usize].key) {
            Some(b) => b as usize,
            None => {
                grow(&mut self.buckets);
                self.buckets.push(Bucket {
                    key: cell,
                    recs: Vec::new(),
                });
                self.sizes.push(0);
                if self.keyed {
                    self.mins.push(f64::INFINITY);
                    grow(&mut self.keys);
                    self.keys.push(Keys::default());
                }
                let b = self.buckets.len() - 1;
                let buckets = &self.buckets;
                self.map
                    .insert(cell, b as u32, |id| buckets[id as usize].key);
                b
            }
        };
        let bucket = &mut self.buckets[b];
        let extra = grow(&mut bucket.recs);
        if extra > 0
            && let Some(k) = self.keys.get_mut(b)
        {
            k.keys.reserve_exact(extra);
        }
        bucket.recs.push(rec);
        if let Some(k) = self.keys.get_mut(b)
            && k.push(key)
        {
            self.mins.set(b, key);
        }
        self.sizes.add(b, 1);
        self.len += 1;
    }

    /// The smallest key of a keyed grid, or `None` when empty (or unkeyed). `O(1)`.
    pub(crate) fn min_key(&self) -> Option<f64> {
        self.mins.argmin().map(|(_, k)| k)
    }

    /// Removes and returns the record with the smallest key, with its key (keyed grids; the
    /// first in bucket order on ties). `O(s + log B)`. The caller guarantees the grid is
    /// keyed and not empty.
    pub(crate) fn remove_min(&mut self) -> (Entry, f64) {
        let (b, key) = self.mins.argmin().unwrap_or((0, f64::NAN));
        let off = self.keys.get(b).map_or(0, |k| k.min_at as usize);
        (self.remove_at(b, off), key)
    }

    /// The keys of a keyed grid, in [`BucketGrid::iter`] order (nothing for an unkeyed grid).
    pub(crate) fn keys(&self) -> impl Iterator<Item = f64> + '_ {
        self.keys.iter().flat_map(|k| k.keys.iter().copied())
    }

    /// Removes and returns a record drawn uniformly among all records. `O(log B)` (plus the
    /// bucket rescan of [`BucketGrid::remove_min`] on a keyed grid).
    ///
    /// The caller guarantees the grid is not empty.
    pub(crate) fn remove_random(&mut self, rng: &mut impl Rng) -> Entry {
        self.remove_rank(draw_rank(rng, self.len))
    }

    /// Removes and returns the record of rank `rank < len` (bucket-id order). `O(log B)`.
    pub(crate) fn remove_rank(&mut self, rank: usize) -> Entry {
        let (b, off) = self.sizes.find(rank as u32);
        self.remove_at(b, off as usize)
    }

    /// Removes record `off` of bucket `b`, keeping the layout canonical.
    fn remove_at(&mut self, b: usize, off: usize) -> Entry {
        let bucket = &mut self.buckets[b];
        let rec = bucket.recs.swap_remove(off);
        let entry = join(bucket.key, &rec);
        let recs = &mut bucket.recs;
        let now_empty = recs.is_empty();
        if now_empty {
            *recs = Vec::new();
        } else {
            trim(recs);
        }
        if let Some(k) = self.keys.get_mut(b) {
            if now_empty {
                *k = Keys::default();
            } else {
                let m = k.swap_remove(off);
                self.mins.set(b, m);
            }
        }
        self.sizes.add(b, -1);
        self.len -= 1;
        debug_assert!(!self.keyed || self.mins.len() == self.buckets.len());
        if now_empty {
            // Keep the layout canonical: the last bucket takes the emptied bucket's id.
            // The table reads keys from the buckets: update it before they move.
            let buckets = &self.buckets;
            let key_of = |id: u32| buckets[id as usize].key;
            self.map.remove(buckets[b].key, key_of);
            let last = buckets.len() - 1;
            if last != b {
                self.map.set(buckets[last].key, b as u32, key_of);
            }
            self.buckets.swap_remove(b);
            trim(&mut self.buckets);
            if self.keyed {
                self.keys.swap_remove(b);
                trim(&mut self.keys);
            }
            if let Some(moved) = self.buckets.get(b) {
                self.sizes.add(b, moved.recs.len() as i32);
                if let Some(k) = self.keys.get(b) {
                    self.mins.set(b, k.keys[k.min_at as usize]);
                }
            }
            self.sizes.pop();
            if self.keyed {
                self.mins.pop();
            }
        }
        entry
    }

    /// Heap bytes held by the grid: records and keys with their spare capacity, the bucket
    /// table, the cell table, the Fenwick tree, and the min tree of a keyed grid.
    pub(crate) fn memory_bytes(&self) -> usize {
        use std::mem::size_of;
        let recs: usize = self
            .buckets
            .iter()
            .map(|b| b.recs.capacity() * size_of::<Record>())
            .sum();
        let keys: usize = self.keys.capacity() * size_of::<Keys>()
            + self.keys.iter().map(Keys::heap_bytes).sum::<usize>();
        let buckets = self.buckets.capacity() * size_of::<Bucket>();
        let map = self.map.memory_bytes();
        let fenwick = self.sizes.memory_bytes();
        recs + keys + buckets + map + fenwick + self.mins.memory_bytes()
    }
}

#[cfg(test)]
impl BucketGrid {
    /// The whole layout, for comparing two grids in tests: bucket keys and records in id
    /// order, and the Fenwick tree's array.
    pub(crate) fn layout(&self) -> (Vec<(CellKey, Vec<Record>)>, Vec<u32>) {
        let buckets = self
            .buckets
            .iter()
            .map(|b| (b.key, b.recs.clone()))
            .collect();
        (buckets, self.sizes.raw().to_vec())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng as _;

    /// An entry at local `(x, y)` metres in a grid of cell side `cell`.
    fn rec_in(cell: f64, x: f32, y: f32) -> Entry {
        let q = cell / QUANTA_PER_CELL;
        Entry {
            x: encode(f64::from(x), q),
            y: encode(f64::from(y), q),
            t: 0.0,
            tag: 0,
        }
    }

    /// [`rec_in`] for 1 m cells.
    fn rec(x: f32, y: f32) -> Entry {
        rec_in(1.0, x, y)
    }

    #[test]
    fn a_stored_observation_is_ten_bytes() {
        assert_eq!(std::mem::size_of::<Record>(), 10);
        assert_eq!(std::mem::align_of::<Record>(), 2);
    }

    #[test]
    fn quantisation_round_trips_and_stays_within_half_a_quantum() {
        use rand::RngExt as _;
        let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(29);
        for cell in [1e-3, 0.25, 1.0, 2.0, 1.93, 7.0] {
            let q = cell / QUANTA_PER_CELL;
            let mut g = BucketGrid::new(cell);
            for k in 0..2000 {
                // Far from and near the origin, on and next to cell edges, both signs.
                let v: f64 = match k % 4 {
                    0 => rng.random_range(-1.0e5..1.0e5),
                    1 => rng.random_range(-3.0..3.0),
                    2 => f64::from(rng.random_range(-1000..1000)) * cell,
                    _ => f64::from(rng.random_range(-1000..1000)) * cell - q * 0.5,
                };
                let x = encode(v, q);
                let back = decode(x, q);
                assert!(
                    (back - v).abs() <= 0.5 * q * (1.0 + 1e-6) + 1e-10 * v.abs(),
                    "{cell} {v}"
                );
                // Decoding then encoding gives the same quanta, also through world coordinates.
                assert_eq!(encode(back, q), x, "{cell} {v}");
                let origin = 12_345.0;
                assert_eq!(encode((origin + back) - origin, q), x, "{cell} {v}");
                let e = Entry {
                    x,
                    y: -x,
                    t: k as f32,
                    tag: k as u16,
                };
                let (key, r) = split(&e);
                assert_eq!(join(key, &r), e);
                assert_eq!(key.0, (v / cell).floor() as i32, "{cell} {v}");
                if v.abs() < 1e4 {
                    g.insert(e);
                }
            }
            // Every reader sees the decoded positions through the same function.
            for e in g.iter() {
                let c = g.cell(((e.x >> 16) as i32, (e.y >> 16) as i32)).unwrap();
                let i = c.recs.iter().position(|r| c.entry(r) == e).unwrap();
                assert_eq!(c.position(&c.recs[i]), g.position(&e));
            }
        }
    }

    #[test]
    fn churn_keeps_counts_and_releases_empty_cells() {
        let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(3);
        let mut g = BucketGrid::new(1.0);
        for i in 0..1000 {
            g.insert(rec((i % 37) as f32 * 0.7 - 10.0, (i % 11) as f32 * 1.3));
        }
        assert_eq!(g.len(), 1000);
        for _ in 0..1000 {
            g.remove_random(&mut rng);
        }
        assert_eq!(g.len(), 0);
        assert_eq!(g.live_cells(), 0);
        g.insert(rec(5.0, 5.0));
        assert_eq!(g.cell((5, 5)).map(|c| c.recs.len()), Some(1));
        assert_eq!(g.get(0), rec(5.0, 5.0));
    }

    #[test]
    fn keyed_buckets_of_many_runs_find_the_first_smallest_key() {
        use rand::RngExt as _;
        let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(23);
        // Three cells of hundreds of records each (many runs of KEY_CHUNK keys), coarse keys
        // for ties, and removals of both kinds: every remove_min must take the first smallest
        // key in iteration order, and the layout must still rebuild.
        let mut g = BucketGrid::new_keyed(100.0);
        for round in 0..40 {
            for _ in 0..100 {
                let x = [10.0f32, 150.0, 250.0][rng.random_range(0..3usize)];
                let key = f64::from(rng.random_range(0..50u32)) + f64::from(round) * 0.5;
                g.insert_keyed(rec_in(100.0, x, 1.0), key);
            }
            for step in 0..90 {
                if step % 3 == 2 {
                    g.remove_random(&mut rng);
                    continue;
                }
                let keys: Vec<f64> = g.keys().collect();
                let min = keys.iter().copied().fold(f64::INFINITY, f64::min);
                let first = keys.iter().position(|&k| k == min).unwrap();
                let expect = g.iter().nth(first).unwrap();
                assert_eq!(g.remove_min(), (expect, min), "round {round} step {step}");
            }
        }
        assert!(g.len() > 300 && g.live_cells() == 3);
        let mut h = BucketGrid::new_keyed(100.0);
        for (r, k) in g.iter().zip(g.keys()) {
            h.insert_keyed(r, k);
        }
        assert_eq!(g.layout(), h.layout());
        while g.len() > 0 {
            assert_eq!(g.remove_min(), h.remove_min());
        }
    }

    #[test]
    fn keyed_grid_removes_the_smallest_key_and_rebuilds_its_layout() {
        use rand::RngExt as _;
        let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(17);
        let mut g = BucketGrid::new_keyed(1.0);
        let mut oracle: Vec<(f64, (i64, i64))> = Vec::new();
        for round in 0..60 {
            for i in 0..50 {
                let k = (round * 50 + i) as f32;
                let r = rec((k * 0.37) % 23.0 - 11.0, (k * 0.61) % 17.0 - 8.0);
                // Coarse keys make ties common: the first-minimum rule must hold up.
                let key = f64::from(rng.random_range(0..400u32)) + f64::from(round);
                g.insert_keyed(r, key);
                oracle.push((key, (r.x, r.y)));
            }
            for _ in 0..45 {
                let (r, key) = g.remove_min();
                let min = oracle.iter().map(|e| e.0).fold(f64::INFINITY, f64::min);
                assert_eq!(key, min);
                let at = oracle.iter().position(|e| *e == (key, (r.x, r.y))).unwrap();
                oracle.swap_remove(at);
            }
            assert_eq!(g.len(), oracle.len());
            assert_eq!(g.keys().count(), g.len());
        }
        assert!(g.live_cells() > 50);
        let mut h = BucketGrid::new_keyed(1.0);
        for (r, k) in g.iter().zip(g.keys()) {
            h.insert_keyed(r, k);
        }
        assert_eq!(g.layout(), h.layout());
        assert_eq!(g.keys().collect::<Vec<_>>(), h.keys().collect::<Vec<_>>());
        for _ in 0..200 {
            assert_eq!(g.remove_min(), h.remove_min());
        }
        // Keys cost 8 bytes per record on top of the 10.
        assert!(g.memory_bytes() >= 18 * g.len());
    }

    #[test]
    fn the_layout_is_rebuilt_from_the_record_order_after_churn() {
        let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(11);
        let mut g = BucketGrid::new(1.0);
        for round in 0..40 {
            for i in 0..200 {
                let k = (round * 200 + i) as f32;
                g.insert(rec((k * 0.37) % 23.0 - 11.0, (k * 0.61) % 17.0 - 8.0));
            }
            for _ in 0..180 {
                g.remove_random(&mut rng);
            }
        }
        assert!(g.live_cells() > 50);
        let mut h = BucketGrid::new(1.0);
        for r in g.iter() {
            h.insert(r);
        }
        assert_eq!(g.layout(), h.layout());
        assert_eq!(g.live_cells(), h.live_cells());
        // And they keep behaving the same.
        let mut rng2 = rng.clone();
        for i in 0..500 {
            let r = rec((i as f32 * 0.13) % 30.0 - 15.0, 2.0);
            g.insert(r);
            h.insert(r);
            assert_eq!(g.remove_random(&mut rng), h.remove_random(&mut rng2));
        }
        assert_eq!(g.layout(), h.layout());
    }
}
