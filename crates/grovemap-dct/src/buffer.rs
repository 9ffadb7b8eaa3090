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
//!
//! A fresh mapping still costs the kernel a fault and a zeroing per huge page, and its
//! unmapping a TLB flush: about 1 ms of a 13 ms kde2d at 1024^2 on the bench host (7% of its
//! samples were in the kernel's page-fault path). So a dropped buffer of at least
//! [`SPARE_MIN_BYTES`] is kept as a *spare* (process-wide, at most [`SPARE_MAX_BYTES`] in all,
//! the oldest given back first to make room) and the next buffer of the same length takes it
//! and zeroes it in user space, which is a plain `memset` of memory already mapped. That holds
//! for the smaller heap buffers too (kde2d's series in time takes three of about 0.4 MiB at
//! 1024^2): the allocator gives freed memory at the top of its heap back to the system, and
//! faulting it in again 4 KiB at a time cost about 300 page faults per estimate. A program that
//! wants the memory back calls [`release_spares`]; buffers larger than the limit (2048^2 grids
//! and up) are freed on drop as before.

use std::ops::{Deref, DerefMut};
use std::sync::Mutex;

/// Buffers at least this large are mapped for huge pages (NumPy's threshold).
pub const HUGE_MIN_BYTES: usize = 4 << 20;

/// Dropped buffers at least this large are kept as spares (smaller ones the allocator keeps
/// cheaply itself).
pub const SPARE_MIN_BYTES: usize = 64 << 10;

/// The most memory that dropped buffers kept for reuse may hold (two 1024^2 grids, or one
/// 2048^2 grid).
pub const SPARE_MAX_BYTES: usize = 32 << 20;

/// Dropped buffers kept for reuse (see the module docs), oldest first, at most
/// [`SPARE_MAX_BYTES`] in all.
static SPARES: Mutex<Vec<Inner>> = Mutex::new(Vec::new());

/// Frees every spare kept for reuse, and the transform plans kept for reuse (a few, of about
/// 0.3 MiB each at 1024^2: [`crate::Dct2d`]), giving their memory back to the system; returns
/// the bytes released. Later buffers and plans are made afresh (and kept again when dropped).
///
/// ```
/// drop(grovemap_dct::GridBuffer::zeroed(1 << 20));
/// assert!(grovemap_dct::spare_bytes() <= grovemap_dct::SPARE_MAX_BYTES);
/// grovemap_dct::release_spares();
/// ```
pub fn release_spares() -> usize {
    let taken = std::mem::take(&mut *lock_spares());
    taken.iter().map(Inner::bytes).sum::<usize>() + crate::release_plans()
}

/// Bytes held by spares now (at most [`SPARE_MAX_BYTES`]).
pub fn spare_bytes() -> usize {
    lock_spares().iter().map(Inner::bytes).sum()
}

/// The spares, also after a panic elsewhere while they were locked (a `Vec` push or removal
/// cannot leave them inconsistent).
fn lock_spares() -> std::sync::MutexGuard<'static, Vec<Inner>> {
    SPARES
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// A kept spare for a buffer of `len` values (its contents stale), if one of exactly that
/// length is kept; the most recently kept first.
fn take_spare(len: usize) -> Option<Inner> {
    let bytes = len.checked_mul(size_of::<f64>())?;
    if !(SPARE_MIN_BYTES..=SPARE_MAX_BYTES).contains(&bytes) {
        return None;
    }
    let mut spares = lock_spares();
    let at = spares.iter().rposition(|s| s.len() == len)?;
    Some(spares.remove(at))
}

/// The bytes of a buffer of `len` values if it is large enough to be mapped.
#[cfg(target_os = "linux")]
fn mapped_bytes(len: usize) -> Option<usize> {
    len.checked_mul(size_of::<f64>())
        .filter(|&bytes| bytes >= HUGE_MIN_BYTES)
}

/// Keeps `spare` if it is at least [`SPARE_MIN_BYTES`] and at most [`SPARE_MAX_BYTES`],
/// giving back the oldest spares until all fit under the limit; otherwise frees it (outside
/// the lock, as are the spares given back).
fn keep_spare(spare: Inner) {
    let bytes = spare.bytes();
    if !(SPARE_MIN_BYTES..=SPARE_MAX_BYTES).contains(&bytes) {
        return;
    }
    let mut spares = lock_spares();
    let mut held: usize = spares.iter().map(Inner::bytes).sum();
    let mut oldest = 0;
    while held + bytes > SPARE_MAX_BYTES {
        held -= spares[oldest].bytes();
        oldest += 1;
    }
    let given_back: Vec<Inner> = spares.drain(..oldest).collect();
    spares.push(spare);
    drop(spares);
    drop(given_back);
}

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

/// A buffer's memory: on the heap, or an anonymous mapping holding `len` values. Dropped, it
/// is kept as a spare as it is.
enum Inner {
    Heap(Vec<f64>),
    #[cfg(target_os = "linux")]
    Mapped(memmap2::MmapMut, usize),
}

impl Inner {
    /// The values it holds.
    fn len(&self) -> usize {
        match self {
            Self::Heap(v) => v.len(),
            #[cfg(target_os = "linux")]
            Self::Mapped(_, len) => *len,
        }
    }

    /// Their bytes.
    fn bytes(&self) -> usize {
        self.len() * size_of::<f64>()
    }
}

impl GridBuffer {
    /// `len` zeros.
    pub fn zeroed(len: usize) -> Self {
        if let Some(mut spare) = take_spare(len) {
            match &mut spare {
                Inner::Heap(v) => v.fill(0.0),
                #[cfg(target_os = "linux")]
                Inner::Mapped(m, _) => m.fill(0),
            }
            return Self(spare);
        }
        #[cfg(target_os = "linux")]
        if let Some(bytes) = mapped_bytes(len)
            && let Ok(map) = memmap2::MmapMut::map_anon(bytes)
        {
            // Advice is a hint: without transparent huge pages the mapping is still valid.
            let _ = map.advise(memmap2::Advice::HugePage);
            return Self(Inner::Mapped(map, len));
        }
        Self(Inner::Heap(vec![0.0; len]))
    }

    /// `len` values, unspecified: a spare's stale contents (see the module docs), or zeros.
    /// For a buffer whose every value is written before it is read
    /// ([`crate::Dct2d::dct2_filled`]), which saves clearing a reused one.
    ///
    /// ```
    /// let b = grovemap_dct::GridBuffer::for_overwrite(1 << 20);
    /// assert_eq!(b.len(), 1 << 20);
    /// ```
    pub fn for_overwrite(len: usize) -> Self {
        take_spare(len).map_or_else(|| Self::zeroed(len), Self)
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

impl Drop for GridBuffer {
    fn drop(&mut self) {
        keep_spare(std::mem::replace(&mut self.0, Inner::Heap(Vec::new())));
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

    #[test]
    fn a_reused_mapping_is_zeroed_and_the_spares_stay_bounded() {
        let len = HUGE_MIN_BYTES / 8;
        for round in 0..6 {
            let mut b = GridBuffer::zeroed(len);
            assert!(b.iter().all(|&v| v == 0.0), "round {round}: not zeroed");
            b.fill(f64::NAN);
            let c = GridBuffer::zeroed(len);
            assert!(
                c.iter().all(|&v| v == 0.0),
                "round {round}: second not zeroed"
            );
            drop((b, c));
            assert!(spare_bytes() <= SPARE_MAX_BYTES);
        }
        // Larger than the limit: never kept, still zeroed and usable.
        let big = GridBuffer::zeroed(SPARE_MAX_BYTES / 8 + 1);
        assert!(big.iter().all(|&v| v == 0.0));
        drop(big);
        assert!(spare_bytes() <= SPARE_MAX_BYTES);
        release_spares();
        let fresh = GridBuffer::zeroed(len);
        assert!(fresh.iter().all(|&v| v == 0.0));
    }

    #[test]
    fn heap_spares_are_reused_zeroed_and_the_oldest_give_way() {
        // A heap buffer above the spare threshold: dirtied, dropped, taken again zeroed.
        let len = SPARE_MIN_BYTES / 8 + 5;
        for round in 0..4 {
            let mut b = GridBuffer::zeroed(len);
            assert!(b.iter().all(|&v| v == 0.0), "round {round}: not zeroed");
            assert!(!b.is_mapped());
            b.fill(f64::NAN);
            drop(b);
            let o = GridBuffer::for_overwrite(len);
            assert_eq!(o.len(), len);
        }
        // Below the threshold nothing is kept (other tests may hold spares meanwhile, so only
        // bounds are checked): many distinct sizes never exceed the limit, the newest kept.
        drop(GridBuffer::zeroed(SPARE_MIN_BYTES / 8 - 1));
        for k in 0..40 {
            drop(GridBuffer::zeroed(SPARE_MAX_BYTES / 8 / 16 + k));
            assert!(spare_bytes() <= SPARE_MAX_BYTES);
        }
        let newest = GridBuffer::zeroed(SPARE_MAX_BYTES / 8 / 16 + 39);
        assert!(newest.iter().all(|&v| v == 0.0));
    }
}
