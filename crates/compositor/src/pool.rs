//! Buffers kept from frame to frame on each thread: the large colour arrays of sparse images
//! and message buffers, so that a frame reuses memory whose pages are already mapped instead
//! of faulting in fresh pages (which costs about as much as copying them).
//!
//! Each thread keeps at most [`KEEP`] buffers of each kind, of at least [`MIN_BYTES`] bytes;
//! [`take_colors`] and [`take_bytes`] hand out the smallest kept buffer that is large enough.

use std::cell::RefCell;

/// Buffers kept per kind and thread.
pub(crate) const KEEP: usize = 4;
/// Smaller buffers are left to the allocator.
pub(crate) const MIN_BYTES: usize = 1 << 20;

thread_local! {
    static COLORS: RefCell<Vec<Vec<[f32; 4]>>> = const { RefCell::new(Vec::new()) };
    static BYTES: RefCell<Vec<Vec<u8>>> = const { RefCell::new(Vec::new()) };
}

fn take<T>(pool: &RefCell<Vec<Vec<T>>>, cap: usize) -> Vec<T> {
    let mut pool = pool.borrow_mut();
    let best = pool
        .iter()
        .enumerate()
        .filter(|(_, v)| v.capacity() >= cap)
        .min_by_key(|(_, v)| v.capacity())
        .map(|(i, _)| i);
    match best {
        Some(i) => pool.swap_remove(i),
        None => Vec::with_capacity(cap),
    }
}

fn give<T>(pool: &RefCell<Vec<Vec<T>>>, mut v: Vec<T>) {
    if v.capacity() * std::mem::size_of::<T>() < MIN_BYTES {
        return;
    }
    v.clear();
    let mut pool = pool.borrow_mut();
    pool.push(v);
    if pool.len() > KEEP {
        // Drop the smallest.
        if let Some(i) = (0..pool.len()).min_by_key(|&i| pool[i].capacity()) {
            pool.swap_remove(i);
        }
    }
}

/// An empty colour array with room for `cap` pixels.
pub(crate) fn take_colors(cap: usize) -> Vec<[f32; 4]> {
    COLORS.with(|p| take(p, cap))
}

/// Keep `v` for a later [`take_colors`] (if it is large enough to be worth it).
pub(crate) fn give_colors(v: Vec<[f32; 4]>) {
    // `try_with`: buffers dropped while the thread's pool is torn down are simply freed.
    let _ = COLORS.try_with(|p| give(p, v));
}

/// An empty byte buffer with room for `cap` bytes.
pub(crate) fn take_bytes(cap: usize) -> Vec<u8> {
    BYTES.with(|p| take(p, cap))
}

/// Keep `v` for a later [`take_bytes`].
pub(crate) fn give_bytes(v: Vec<u8>) {
    let _ = BYTES.try_with(|p| give(p, v));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reuses_the_smallest_buffer_that_fits() {
        let big = MIN_BYTES / 16;
        give_colors(Vec::with_capacity(big));
        give_colors(Vec::with_capacity(4 * big));
        give_colors(Vec::with_capacity(8)); // too small to keep
        let a = take_colors(2 * big);
        assert!(a.capacity() >= 4 * big && a.is_empty());
        let b = take_colors(big);
        assert!(b.capacity() >= big && b.capacity() < 4 * big);
        // Nothing left: a fresh buffer.
        assert_eq!(take_colors(3).capacity(), 3);
        for _ in 0..2 * KEEP {
            give_bytes(vec![1u8; MIN_BYTES]);
        }
        let kept = BYTES.with(|p| p.borrow().len());
        assert_eq!(kept, KEEP);
        assert!(take_bytes(MIN_BYTES).is_empty());
    }
}
