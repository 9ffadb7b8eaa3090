//! A Fenwick (binary indexed) tree over bucket sizes, for drawing a stored observation
//! uniformly at random in `O(log B)` without a per-observation slot table.

/// Prefix sums over a growable array of `u32` counts.
///
/// Invariant: `tree[i - 1]` holds the sum of counts `(i - lowbit(i), i]` (1-based `i`).
#[derive(Debug, Clone, Default)]
pub(crate) struct Fenwick {
    tree: Vec<u32>,
}

impl Fenwick {
    /// Heap bytes held.
    pub(crate) fn memory_bytes(&self) -> usize {
        self.tree.capacity() * size_of::<u32>()
    }

    /// Appends a counter holding `value`. `O(log n)`.
    pub(crate) fn push(&mut self, value: u32) {
        let i = self.tree.len() + 1; // 1-based index of the new counter
        let low = i & i.wrapping_neg();
        // tree[i] = value + sum of counts (i - low, i - 1] = value + prefix(i-1) - prefix(i-low)
        let s = self.prefix(i - 1) - self.prefix(i - low);
        super::grid::grow(&mut self.tree);
        self.tree.push(value + s);
    }

    /// Drops the last counter. `O(1)`: no other entry covers it.
    pub(crate) fn pop(&mut self) {
        self.tree.pop();
        super::grid::trim(&mut self.tree);
    }

    /// The tree's array (for comparing layouts in tests).
    #[cfg(test)]
    pub(crate) fn raw(&self) -> &[u32] {
        &self.tree
    }

    /// Sum of the first `n` counters. `O(log n)`.
    pub(crate) fn prefix(&self, mut n: usize) -> u32 {
        let mut s = 0u32;
        while n > 0 {
            s += self.tree[n - 1];
            n &= n - 1;
        }
        s
    }

    /// Adds `delta` (which may be negative, wrapping) to counter `idx` (0-based). `O(log n)`.
    pub(crate) fn add(&mut self, idx: usize, delta: i32) {
        let mut i = idx + 1;
        while i <= self.tree.len() {
            self.tree[i - 1] = self.tree[i - 1].wrapping_add_signed(delta);
            i += i & i.wrapping_neg();
        }
    }

    /// The counter `idx` and offset `rank - prefix(idx)` holding the element of global `rank`
    /// (0-based), i.e. the smallest `idx` with `prefix(idx + 1) > rank`. `O(log n)`.
    ///
    /// The caller guarantees `rank < prefix(len)`.
    pub(crate) fn find(&self, mut rank: u32) -> (usize, u32) {
        let n = self.tree.len();
        let mut pos = 0usize;
        let mut step = if n == 0 {
            0
        } else {
            1usize << (usize::BITS - 1 - n.leading_zeros())
        };
        while step > 0 {
            let next = pos + step;
            if next <= n && self.tree[next - 1] <= rank {
                rank -= self.tree[next - 1];
                pos = next;
            }
            step >>= 1;
        }
        (pos, rank)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prefix_and_find_match_a_plain_array() {
        let counts: Vec<u32> = (0..37).map(|i| (i * 7 % 5) as u32).collect();
        let mut f = Fenwick::default();
        for &c in &counts {
            f.push(c);
        }
        f.add(3, 2);
        f.add(11, -1);
        let mut plain = counts.clone();
        plain[3] += 2;
        plain[11] -= 1;
        for n in 0..=plain.len() {
            assert_eq!(f.prefix(n), plain[..n].iter().sum::<u32>());
        }
        let total: u32 = plain.iter().sum();
        let mut expected = Vec::new();
        for (i, &c) in plain.iter().enumerate() {
            for off in 0..c {
                expected.push((i, off));
            }
        }
        for r in 0..total {
            assert_eq!(f.find(r), expected[r as usize]);
        }
    }

    #[test]
    fn pop_leaves_the_tree_of_the_shorter_array() {
        let counts: Vec<u32> = (0..29).map(|i| (i * 5 % 7) as u32).collect();
        let mut f = Fenwick::default();
        for &c in &counts {
            f.push(c);
        }
        for n in (0..counts.len()).rev() {
            f.pop();
            let mut fresh = Fenwick::default();
            for &c in &counts[..n] {
                fresh.push(c);
            }
            assert_eq!(f.raw(), fresh.raw());
        }
    }
}
