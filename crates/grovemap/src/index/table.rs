//! The grid's cell table: cell key -> bucket id, as an open-addressing table of bare `u32`
//! bucket ids (4 bytes a slot; the keys are read from the buckets themselves).
//!
//! A general hash map stores each key beside its value (12 bytes and a control byte a slot in
//! hashbrown): at a few records per cell (1000 observations in 166 cells on the weeds run)
//! that was a sixth of the store's memory. Linear probing, at most half full (a lookup of an
//! empty cell, common at a query window's edge, probes 2.5 slots on average; at three
//! quarters it probed 8.5 and `Kde::density` lost a third at C = 10^4), with backward-shift
//! deletion (no tombstones, so probe lengths do not grow under churn); the table halves when
//! an eighth full. Its slot order depends on the history, but it is never
//! iterated: nothing of it reaches an output.

use std::hash::Hasher as _;

use super::grid::{CellHasher, CellKey};

const EMPTY: u32 = u32::MAX;

/// Bucket ids by cell key; the caller passes `key_of(id)`, the key of bucket `id`.
#[derive(Debug, Clone, Default)]
pub(crate) struct CellTable {
    slots: Vec<u32>,
    len: usize,
}

/// The home slot of `key` in a table of `mask + 1` slots.
#[inline]
fn home(key: CellKey, mask: usize) -> usize {
    let mut h = CellHasher::default();
    h.write_i32(key.0);
    h.write_i32(key.1);
    h.finish() as usize & mask
}

impl CellTable {
    /// Number of entries.
    pub(crate) fn len(&self) -> usize {
        self.len
    }

    /// Heap bytes held.
    pub(crate) fn memory_bytes(&self) -> usize {
        self.slots.capacity() * size_of::<u32>()
    }

    /// The slot holding `key`, if any.
    #[inline]
    fn find(&self, key: CellKey, key_of: impl Fn(u32) -> CellKey) -> Option<usize> {
        if self.slots.is_empty() {
            return None;
        }
        let mask = self.slots.len() - 1;
        let mut i = home(key, mask);
        loop {
            let id = self.slots[i];
            if id == EMPTY {
                return None;
            }
            if key_of(id) == key {
                return Some(i);
            }
            i = (i + 1) & mask;
        }
    }

    /// The bucket id of `key`, if it has one. Expected `O(1)`.
    #[inline]
    pub(crate) fn get(&self, key: CellKey, key_of: impl Fn(u32) -> CellKey) -> Option<u32> {
        self.find(key, key_of).map(|i| self.slots[i])
    }

    /// Points `key` (present) at bucket `id`.
    pub(crate) fn set(&mut self, key: CellKey, id: u32, key_of: impl Fn(u32) -> CellKey) {
        if let Some(i) = self.find(key, key_of) {
            self.slots[i] = id;
        }
    }

    /// Adds `key` (absent; `key_of(id) == key` already) -> `id`. Amortised `O(1)`.
    pub(crate) fn insert(&mut self, key: CellKey, id: u32, key_of: impl Fn(u32) -> CellKey) {
        if 2 * (self.len + 1) > self.slots.len() {
            self.resize((2 * self.slots.len()).max(8), &key_of);
        }
        self.place(key, id);
        self.len += 1;
    }

    /// Puts `id` in the first empty slot from `key`'s home.
    fn place(&mut self, key: CellKey, id: u32) {
        let mask = self.slots.len() - 1;
        let mut i = home(key, mask);
        while self.slots[i] != EMPTY {
            i = (i + 1) & mask;
        }
        self.slots[i] = id;
    }

    /// Rebuilds with `n` slots (a power of two above `len`).
    fn resize(&mut self, n: usize, key_of: &impl Fn(u32) -> CellKey) {
        let old = std::mem::replace(&mut self.slots, vec![EMPTY; n]);
        for id in old.into_iter().filter(|&id| id != EMPTY) {
            self.place(key_of(id), id);
        }
    }

    /// Removes `key` (present). Backward-shift deletion: every later entry of the probe run
    /// that may move closer to its home moves into the hole. Expected `O(1)`.
    pub(crate) fn remove(&mut self, key: CellKey, key_of: impl Fn(u32) -> CellKey) {
        let Some(mut hole) = self.find(key, &key_of) else {
            return;
        };
        let mask = self.slots.len() - 1;
        let mut j = hole;
        loop {
            j = (j + 1) & mask;
            let id = self.slots[j];
            if id == EMPTY {
                break;
            }
            let h = home(key_of(id), mask);
            // The entry at j may move to the hole unless its home lies cyclically in (hole, j].
            let stays = if hole <= j {
                hole < h && h <= j
            } else {
                hole < h || h <= j
            };
            if !stays {
                self.slots[hole] = id;
                hole = j;
            }
        }
        self.slots[hole] = EMPTY;
        self.len -= 1;
        if self.slots.len() > 8 && 8 * self.len < self.slots.len() {
            self.resize(self.slots.len() / 2, &key_of);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt as _, SeedableRng as _};
    use std::collections::HashMap;

    /// Random inserts and removals of clustered keys (long probe runs, wrap-around at the end
    /// of the table, growth and shrinking) against a `HashMap`, with ids kept dense as the grid
    /// keeps them (the last id takes a removed one's place).
    #[test]
    fn matches_a_hash_map_under_churn() {
        let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(41);
        let mut t = CellTable::default();
        let mut keys: Vec<CellKey> = Vec::new(); // id -> key
        let mut oracle: HashMap<CellKey, u32> = HashMap::new();
        for step in 0..20_000 {
            let grow = step % 5000 < 3000;
            if keys.is_empty() || rng.random_bool(if grow { 0.6 } else { 0.35 }) {
                let k = (rng.random_range(-20..20), rng.random_range(-20..20));
                if oracle.contains_key(&k) {
                    continue;
                }
                keys.push(k);
                let id = (keys.len() - 1) as u32;
                t.insert(k, id, |i| keys[i as usize]);
                oracle.insert(k, id);
            } else {
                let id = rng.random_range(0..keys.len());
                let k = keys[id];
                t.remove(k, |i| keys[i as usize]);
                oracle.remove(&k);
                let last = keys.len() - 1;
                if last != id {
                    t.set(keys[last], id as u32, |i| keys[i as usize]);
                    oracle.insert(keys[last], id as u32);
                }
                keys.swap_remove(id);
            }
            assert_eq!(t.len(), oracle.len());
            if step % 97 == 0 {
                for x in -21..21 {
                    for y in -21..21 {
                        assert_eq!(
                            t.get((x, y), |i| keys[i as usize]),
                            oracle.get(&(x, y)).copied(),
                            "step {step} key {x},{y}"
                        );
                    }
                }
                assert!(2 * t.len() <= t.slots.len() || t.slots.is_empty());
            }
        }
    }
}
