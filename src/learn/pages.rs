//! Large zeroed float buffers on 2 MB pages where the OS gives them on request.
//!
//! A bank larger than the last-level cache walks its parameters, Adam moments
//! and target copy from memory on every step, one member's block after the
//! other; on 4 KB pages every block spans some forty pages, each a TLB miss, and
//! under a hypervisor each miss is a two-level page walk. Linux's transparent
//! huge pages in their `madvise` mode (the default of Debian and Ubuntu) give
//! 2 MB pages only to memory that asks for them, so the bank's and the replay
//! buffer's arrays ask: [`Floats`] of 2 MB or more are allocated 2 MB-aligned
//! and marked before anything writes to them. Page sizes change no result, only
//! the time (measured in docs/performance.md).

use std::alloc::{alloc, dealloc, handle_alloc_error, Layout};
use std::ops::{Deref, DerefMut};
use std::ptr::NonNull;

const HUGE: usize = 2 << 20;

/// An owned, fixed-length, zero-initialised `[f32]`, 2 MB-aligned (and marked for
/// huge pages on Linux) when it is at least 2 MB long, cache-line aligned
/// otherwise.
pub(crate) struct Floats {
    ptr: NonNull<f32>,
    len: usize,
}

// SAFETY: `Floats` owns its allocation exclusively, like a `Vec<f32>`.
unsafe impl Send for Floats {}
// SAFETY: shared access only reads through `&[f32]`.
unsafe impl Sync for Floats {}

impl Floats {
    /// `len` zeros.
    pub(crate) fn zeros(len: usize) -> Floats {
        let Some(layout) = Floats::layout(len) else {
            return Floats::default();
        };
        // Marked before the zeros are written, so that the pages are huge from
        // their first fault (`alloc_zeroed` would write them first).
        // SAFETY: the layout has a nonzero size.
        let raw = unsafe { alloc(layout) };
        let Some(ptr) = NonNull::new(raw.cast::<f32>()) else {
            handle_alloc_error(layout)
        };
        if layout.align() == HUGE {
            advise_huge(raw, layout.size());
        }
        // SAFETY: `raw` addresses `layout.size()` writable bytes; all-zero bytes
        // are the float 0.0.
        unsafe { raw.write_bytes(0, layout.size()) };
        Floats { ptr, len }
    }

    /// The layout of `len` floats, `None` for none.
    fn layout(len: usize) -> Option<Layout> {
        if len == 0 {
            return None;
        }
        let size = len.checked_mul(4).expect("Floats: size overflows usize");
        let align = if size >= HUGE { HUGE } else { 64 };
        Some(Layout::from_size_align(size, align).expect("Floats: size overflows isize"))
    }
}

impl Default for Floats {
    fn default() -> Floats {
        Floats {
            ptr: NonNull::dangling(),
            len: 0,
        }
    }
}

impl Drop for Floats {
    fn drop(&mut self) {
        if let Some(layout) = Floats::layout(self.len) {
            // SAFETY: allocated in `zeros` with this very layout.
            unsafe { dealloc(self.ptr.as_ptr().cast(), layout) };
        }
    }
}

impl Deref for Floats {
    type Target = [f32];
    fn deref(&self) -> &[f32] {
        // SAFETY: `ptr` addresses `len` initialised floats (or is dangling with
        // len 0, which a slice allows).
        unsafe { std::slice::from_raw_parts(self.ptr.as_ptr(), self.len) }
    }
}

impl DerefMut for Floats {
    fn deref_mut(&mut self) -> &mut [f32] {
        // SAFETY: as in `deref`, and `&mut self` is exclusive.
        unsafe { std::slice::from_raw_parts_mut(self.ptr.as_ptr(), self.len) }
    }
}

impl Clone for Floats {
    fn clone(&self) -> Floats {
        let mut c = Floats::zeros(self.len);
        c.copy_from_slice(self);
        c
    }
}

impl PartialEq for Floats {
    fn eq(&self, other: &Floats) -> bool {
        **self == **other
    }
}

impl FromIterator<f32> for Floats {
    fn from_iter<I: IntoIterator<Item = f32>>(iter: I) -> Floats {
        let v: Vec<f32> = iter.into_iter().collect();
        let mut f = Floats::zeros(v.len());
        f.copy_from_slice(&v);
        f
    }
}

impl std::fmt::Debug for Floats {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Floats(len {})", self.len)
    }
}

#[cfg(target_os = "linux")]
fn advise_huge(ptr: *mut u8, size: usize) {
    // SAFETY: [ptr, ptr + size) is the allocation just made; MADV_HUGEPAGE only
    // changes how the kernel backs those pages, never their contents. A failure
    // (THP off, an old kernel) leaves ordinary pages: ignored.
    unsafe {
        libc::madvise(ptr.cast(), size & !(HUGE - 1), libc::MADV_HUGEPAGE);
    }
}

#[cfg(not(target_os = "linux"))]
fn advise_huge(_: *mut u8, _: usize) {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn buffers_are_zero_aligned_and_independent() {
        for len in [0, 1, 1000, HUGE / 4, HUGE / 4 * 3 + 5] {
            let mut a = Floats::zeros(len);
            assert_eq!(a.len(), len);
            assert!(a.iter().all(|&v| v == 0.0));
            if len > 0 {
                let align = if len * 4 >= HUGE { HUGE } else { 64 };
                assert_eq!(a.as_ptr() as usize % align, 0, "len {len}");
                a[len - 1] = 3.0;
            }
            let b = a.clone();
            a.iter_mut().for_each(|v| *v = 1.0);
            assert_eq!(b.len(), len);
            if len > 0 {
                assert_eq!(b[len - 1], 3.0);
                assert!(b[..len - 1].iter().all(|&v| v == 0.0));
            }
        }
    }
}
