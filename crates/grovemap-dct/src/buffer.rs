//! A zeroed `f64` buffer for whole grids, backed where the system allows by transparent huge
//! pages.
//!
//! kde2d's `n x n` grid (8 MiB at 1024^2) is written once in full by the transform. From a plain
//! allocation every 4 KiB page of it is a separate page fault on first touch (2048 of them at
//! 1024^2, several milliseconds: a quarter of the whole estimate), and the allocator may give
//! the memory back and fault it in again on the next call. NumPy avoids this by asking the
//! kernel for huge pages on large arrays (`madvise(MADV_HUGEPAGE)`); [`GridBuffer`] does the
//! same: on Linux a buffer of at least [`HUGE_MIN_BYTES`] is an anonymous mapping advised
//! `MADV_HUGEPAGE` (2 MiB pages where the kernel's transparent huge pages are enabled for
//! advised regions, the common `madvise` setting), elsewhere, for smaller buffers or if the
//! mapping fails, a `Vec`. Either way it is zeroed and behaves as a `[f64]`.

use std::ops::{Deref, DerefMut};

/// Buffers at least this large are mapped for huge pages (NumPy's threshold).
pub const HUGE_MIN_BYTES: usize = 4 << 20;

/// A zeroed, fixed-length `f64` buffer (see the module docs).
///
/// ```
/// let mut b = grovemap_dct::GridBuffer::zeroed(1 << 20);
/// assert_eq!(b.len(), 1 << 20);
/// assert!(b.iter().all(|&v| v == 0.0));
/// b[12] = 3.5;
/// assert_eq!(b.to_vec()[12], 3.5);
/// ```
pub struct GridBuffer(Inner);

enum Inner {
    Heap(Vec<f64>),
    #[cfg(target_os = "linux")]
    Mapped(memmap2::MmapMut, usize),
}

impl GridBuffer {
    /// `len` zeros.
    pub fn zeroed(len: usize) -> Self {
        #[cfg(target_os = "linux")]
        if let Some(bytes) = len.checked_mul(size_of::<f64>())
            && bytes >= HUGE_MIN_BYTES
            && let Ok(map) = memmap2::MmapMut::map_anon(bytes)
        {
            // Advice is a hint: without transparent huge pages the mapping is still valid.
            let _ = map.advise(memmap2::Advice::HugePage);
            return Self(Inner::Mapped(map, len));
        }
        Self(Inner::Heap(vec![0.0; len]))
    }

    /// Whether the buffer is an advised mapping (for tests and diagnostics).
    pub fn is_mapped(&self) -> bool {
        match self.0 {
            Inner::Heap(_) => false,
            #[cfg(target_os = "linux")]
            Inner::Mapped(..) => true,
        }
    }
}

impl Deref for GridBuffer {
    type Target = [f64];

    #[inline]
    fn deref(&self) -> &[f64] {
        match &self.0 {
            Inner::Heap(v) => v,
            // A mapping is page-aligned, so the cast cannot fail on alignment.
            #[cfg(target_os = "linux")]
            Inner::Mapped(m, len) => &bytemuck::cast_slice::<u8, f64>(m)[..*len],
        }
    }
}

impl DerefMut for GridBuffer {
    #[inline]
    fn deref_mut(&mut self) -> &mut [f64] {
        match &mut self.0 {
            Inner::Heap(v) => v,
            #[cfg(target_os = "linux")]
            Inner::Mapped(m, len) => &mut bytemuck::cast_slice_mut::<u8, f64>(m)[..*len],
        }
    }
}

impl std::fmt::Debug for GridBuffer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GridBuffer")
            .field("len", &self.len())
            .field("mapped", &self.is_mapped())
            .finish()
    }
}

impl Clone for GridBuffer {
    fn clone(&self) -> Self {
        let mut b = Self::zeroed(self.len());
        b.copy_from_slice(self);
        b
    }
}

impl PartialEq for GridBuffer {
    fn eq(&self, other: &Self) -> bool {
        **self == **other
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_and_large_buffers_are_zeroed_and_writable() {
        for len in [0, 1, 1000, HUGE_MIN_BYTES / 8, HUGE_MIN_BYTES / 8 + 3] {
            let mut b = GridBuffer::zeroed(len);
            assert_eq!(b.len(), len);
            assert!(b.iter().all(|&v| v == 0.0));
            for (i, v) in b.iter_mut().enumerate() {
                *v = i as f64;
            }
            let c = b.clone();
            assert_eq!(c, b);
            assert_eq!(c.last().copied(), len.checked_sub(1).map(|l| l as f64));
            #[cfg(target_os = "linux")]
            assert_eq!(b.is_mapped(), len * 8 >= HUGE_MIN_BYTES);
        }
    }
}
