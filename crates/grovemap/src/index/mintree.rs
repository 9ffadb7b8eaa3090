//! A tournament (segment) tree over the buckets' smallest keys, for finding and evicting the
//! observation with the globally smallest forgetting key in `O(log B)` (the half-life policy,
//! [`crate::Policy::HalfLife`]) without a per-observation heap.

/// Minimum of a growable array of `f64` keys, with the index of the first minimum.
///
/// Invariant: leaves live at `tree[cap + i]` (`cap` a power of two, unused leaves `+inf`) and
/// every inner node holds the smaller of its two children, so `tree[1]` is the minimum.
/// The default is empty and allocates nothing (unkeyed grids keep one).
#[derive(Debug, Clone, Default)]
pub(crate) struct MinTree {
    tree: Vec<f64>,
    len: usize,
}

impl MinTree {
    fn cap(&self) -> usize {
        self.tree.len() / 2
    }

    /// Number of leaves.
    pub(crate) fn len(&self) -> usize {
        self.len
    }

    /// Heap bytes held.
    pub(crate) fn memory_bytes(&self) -> usize {
        self.tree.capacity() * std::mem::size_of::<f64>()
    }

    /// Appends a leaf. Amortised `O(log n)` (the array doubles, rebuilt in `O(n)`).
    pub(crate) fn push(&mut self, key: f64) {
        if self.len == self.cap() {
            let cap = (self.cap() * 2).max(1);
            let mut tree = vec![f64::INFINITY; 2 * cap];
            let old = self.cap();
            tree[cap..cap + self.len].copy_from_slice(&self.tree[old..old + self.len]);
            for i in (1..cap).rev() {
                tree[i] = tree[2 * i].min(tree[2 * i + 1]);
            }
            self.tree = tree;
        }
        self.len += 1;
        self.set(self.len - 1, key);
    }

    /// Drops the last leaf. `O(log n)`.
    pub(crate) fn pop(&mut self) {
        debug_assert!(self.len > 0);
        self.set(self.len - 1, f64::INFINITY);
        self.len -= 1;
    }

    /// Sets leaf `i < len` to `key`. `O(log n)`.
    pub(crate) fn set(&mut self, i: usize, key: f64) {
        let mut n = self.cap() + i;
        self.tree[n] = key;
        while n > 1 {
            n /= 2;
            self.tree[n] = self.tree[2 * n].min(self.tree[2 * n + 1]);
        }
    }

    /// The smallest key and its leaf (the first on ties), or `None` without finite leaves.
    /// `O(log n)`.
    pub(crate) fn argmin(&self) -> Option<(usize, f64)> {
        if self.len == 0 {
            return None;
        }
        let m = self.tree[1];
        if m == f64::INFINITY {
            return None;
        }
        let mut n = 1;
        while n < self.cap() {
            // The left child holds the minimum unless only the right one does.
            n = if self.tree[2 * n] == m {
                2 * n
            } else {
                2 * n + 1
            };
        }
        Some((n - self.cap(), m))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn argmin_matches_a_scan_under_churn() {
        let mut t = MinTree::default();
        let mut v: Vec<f64> = Vec::new();
        let mut x = 0.5_f64;
        for step in 0..2000 {
            x = (x * 3.7 + 0.13).fract();
            match step % 5 {
                0..=2 => {
                    t.push(x);
                    v.push(x);
                }
                3 if !v.is_empty() => {
                    let i = (step * 7) % v.len();
                    t.set(i, x);
                    v[i] = x;
                }
                _ if !v.is_empty() => {
                    t.pop();
                    v.pop();
                }
                _ => {}
            }
            let scan = v
                .iter()
                .enumerate()
                .fold(None, |best: Option<(usize, f64)>, (i, &k)| match best {
                    Some((_, b)) if b <= k => best,
                    _ => Some((i, k)),
                });
            assert_eq!(t.argmin(), scan);
            assert_eq!(t.len(), v.len());
        }
    }
}
