//! Asking the processor for memory before it is read.
//!
//! A query reads a few hundred bytes scattered over a graph of hundreds of megabytes:
//! nearly every read misses the caches. Where the addresses of several reads are known
//! before their values are needed, asking for all of them first lets the misses overlap
//! instead of being taken one after another.

/// Asks for the cache line holding `slice[i]` and returns at once; nothing for an `i`
/// out of range.
#[inline(always)]
pub(crate) fn prefetch<T>(slice: &[T], i: usize) {
    if let Some(x) = slice.get(i) {
        prefetch_line(x as *const T);
    }
}

/// Asks for every cache line of `*x` and returns at once.
#[inline(always)]
pub(crate) fn prefetch_all<T>(x: &T) {
    prefetch_head(x, std::mem::size_of::<T>());
}

/// Asks for the cache lines of the first `len` bytes of `*x` (all of it if it is
/// shorter) and returns at once: for a caller that reads only the leading fields.
#[inline(always)]
pub(crate) fn prefetch_head<T>(x: &T, len: usize) {
    const LINE: usize = 64;
    let start = x as *const T as usize;
    let end = start + len.min(std::mem::size_of::<T>());
    let mut at = start & !(LINE - 1);
    while at < end {
        prefetch_line(at as *const u8);
        at += LINE;
    }
}

#[inline(always)]
fn prefetch_line<T>(p: *const T) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        // SAFETY: SSE, which the instruction needs, is part of the x86_64 baseline; a
        // prefetch reads nothing into the program and cannot fault, whatever the address.
        unsafe { _mm_prefetch::<_MM_HINT_T0>(p.cast::<i8>()) };
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}
