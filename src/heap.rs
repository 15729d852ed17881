//! The heap in use, counted by the allocator: the live bytes, their high-water mark since the
//! process began, and the high-water mark of a window (the span of one system's call, or of
//! one output), which [`crate::resources::Timings`] reads to say which system holds the peak.
//!
//! The `nebula` command installs [`Counting`] as its global allocator; a program that does not
//! reads zeros everywhere. The counts are of the bytes asked for
//! (`Layout::size`), not of the allocator's rounding or of its free pages, so they sit below
//! the resident memory; [`crate::footprint`] puts the two side by side.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering::Relaxed};

/// Live bytes and their high-water marks.
pub struct Counters {
    live: AtomicUsize,
    peak: AtomicUsize,
    window: AtomicUsize,
}

impl Counters {
    pub const fn new() -> Self {
        Counters {
            live: AtomicUsize::new(0),
            peak: AtomicUsize::new(0),
            window: AtomicUsize::new(0),
        }
    }

    fn grow(&self, bytes: usize) {
        let live = self.live.fetch_add(bytes, Relaxed) + bytes;
        // The marks are raised only when passed: one load on most allocations.
        if live > self.window.load(Relaxed) {
            self.window.fetch_max(live, Relaxed);
            self.peak.fetch_max(live, Relaxed);
        }
    }

    fn shrink(&self, bytes: usize) {
        self.live.fetch_sub(bytes, Relaxed);
    }

    pub fn live(&self) -> usize {
        self.live.load(Relaxed)
    }

    /// The most bytes live at once since the process began.
    pub fn peak(&self) -> usize {
        self.peak.load(Relaxed)
    }

    /// The most bytes live at once since the last call, and start a new window at the live
    /// bytes of now.
    pub fn take_window(&self) -> usize {
        self.window.swap(self.live(), Relaxed)
    }
}

impl Default for Counters {
    fn default() -> Self {
        Self::new()
    }
}

static COUNTERS: Counters = Counters::new();

/// The system allocator, counting into the process's [`Counters`].
pub struct Counting;

// SAFETY: every call is passed to `System` unchanged; the counters only watch.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            COUNTERS.grow(layout.size());
        }
        p
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc_zeroed(layout) };
        if !p.is_null() {
            COUNTERS.grow(layout.size());
        }
        p
    }

    unsafe fn dealloc(&self, p: *mut u8, layout: Layout) {
        unsafe { System.dealloc(p, layout) };
        COUNTERS.shrink(layout.size());
    }

    unsafe fn realloc(&self, p: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let q = unsafe { System.realloc(p, layout, new_size) };
        if !q.is_null() {
            if new_size >= layout.size() {
                COUNTERS.grow(new_size - layout.size());
            } else {
                COUNTERS.shrink(layout.size() - new_size);
            }
        }
        q
    }
}

/// The process's counters.
pub fn counters() -> &'static Counters {
    &COUNTERS
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn live_bytes_and_both_marks_follow_growth_and_release() {
        let c = Counters::new();
        c.grow(100);
        c.grow(50);
        c.shrink(120);
        assert_eq!((c.live(), c.peak()), (30, 150));
        // The window that ends now saw 150; the next one starts at the live 30.
        assert_eq!(c.take_window(), 150);
        c.grow(20);
        c.shrink(20);
        assert_eq!(c.take_window(), 50);
        assert_eq!(c.take_window(), 30);
        c.grow(200);
        assert_eq!((c.live(), c.peak(), c.take_window()), (230, 230, 230));
    }

    #[test]
    fn the_allocator_passes_memory_through_and_counts_it() {
        let a = Counting;
        let layout = Layout::from_size_align(4096, 64).unwrap();
        // SAFETY: the block is written within its layout and freed with it.
        unsafe {
            let p = a.alloc_zeroed(layout);
            assert!(!p.is_null() && p.align_offset(64) == 0);
            assert_eq!(*p.add(4095), 0);
            let q = a.realloc(p, layout, 8192);
            *q.add(8191) = 7;
            a.dealloc(q, Layout::from_size_align(8192, 64).unwrap());
        }
        assert!(counters().peak() >= 8192);
    }
}
