//! Visibility sort: order-preserving u32 keys of f32 distances and an LSD radix sort of
//! (key, index) pairs, three passes of 11 bits, skipping passes whose digit is constant.

/// The u32 whose unsigned order is the total order of `x` (negatives below positives).
#[inline(always)]
pub fn key_of(x: f32) -> u32 {
    let b = x.to_bits();
    if b & 0x8000_0000 != 0 {
        !b
    } else {
        b | 0x8000_0000
    }
}

/// Sorts `items` (key in the high 32 bits, index in the low) by key, stably; `scratch` is
/// reused storage.
pub fn radix_sort(items: &mut Vec<u64>, scratch: &mut Vec<u64>) {
    const BITS: u32 = 11;
    const BUCKETS: usize = 1 << BITS;
    let n = items.len();
    if n < 2 {
        return;
    }
    scratch.clear();
    scratch.resize(n, 0);
    let mut hist = vec![[0usize; BUCKETS]; 3];
    for &x in items.iter() {
        let k = (x >> 32) as u32;
        for (p, h) in hist.iter_mut().enumerate() {
            h[((k >> (BITS * p as u32)) as usize) & (BUCKETS - 1)] += 1;
        }
    }
    for (p, h) in hist.iter_mut().enumerate() {
        if h.contains(&n) {
            continue;
        }
        let mut sum = 0;
        for c in h.iter_mut() {
            let t = *c;
            *c = sum;
            sum += t;
        }
        let shift = 32 + BITS * p as u32;
        for &x in items.iter() {
            let d = ((x >> shift) as usize) & (BUCKETS - 1);
            scratch[h[d]] = x;
            h[d] += 1;
        }
        std::mem::swap(items, scratch);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_keep_float_order() {
        let xs = [-1e30f32, -2.0, -0.5, -0.0, 0.0, 1e-30, 0.5, 2.0, 7e20];
        for w in xs.windows(2) {
            assert!(key_of(w[0]) <= key_of(w[1]), "{w:?}");
        }
    }

    #[test]
    fn radix_sort_sorts_stably() {
        let mut state = 12345u64;
        let mut items: Vec<u64> = (0..5000u64)
            .map(|i| {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let key = (state >> 40) as u32 % 700; // many equal keys
                ((key as u64) << 32) | i
            })
            .collect();
        let mut want = items.clone();
        want.sort_by_key(|x| x >> 32); // stable
        let mut scratch = Vec::new();
        radix_sort(&mut items, &mut scratch);
        assert_eq!(items, want);
    }
}
