//! Slice helpers of the engine: splitting arrays into per-block parts for parallel passes,
//! permuting arrays in place when particles are re-sorted, and refilling an array in its own
//! allocation.

/// Sets `v` to `len` copies of `value` in its own allocation where that is large enough, and
/// else in one an eighth larger than needed (the old one freed first, since its contents go):
/// arrays rebuilt again and again then keep one allocation (fewer heap holes), without the
/// doubling slack of `Vec`'s growth.
pub(crate) fn refill<T: Clone>(v: &mut Vec<T>, len: usize, value: T) {
    make_room(v, len);
    v.resize(len, value);
}

/// Empties `v` and makes room for `len` elements as [`refill`] does.
pub(crate) fn make_room<T>(v: &mut Vec<T>, len: usize) {
    if v.capacity() < len {
        *v = Vec::new();
        v.reserve_exact(len + len / 8);
    }
    v.clear();
}

/// Splits `s` into consecutive parts of `lens` (an empty `s` gives empty parts: an array a law
/// does not use).
pub(crate) fn split_blocks<'a, T>(mut s: &'a mut [T], lens: &[usize]) -> Vec<&'a mut [T]> {
    let mut out = Vec::with_capacity(lens.len());
    for &len in lens {
        let take = if s.is_empty() { 0 } else { len };
        let (head, rest) = std::mem::take(&mut s).split_at_mut(take);
        out.push(head);
        s = rest;
    }
    out
}

/// Reorders `v`, seen as blocks of `width` elements, so that new block k is old block `src[k]`,
/// in place (cycle by cycle), without a second copy of `v`.
pub(crate) fn permute_in_place<T: Copy>(v: &mut [T], src: &[u32], width: usize) {
    let mut done = vec![false; src.len()];
    let mut tmp = Vec::with_capacity(width);
    for start in 0..src.len() {
        if done[start] {
            continue;
        }
        tmp.clear();
        tmp.extend_from_slice(&v[start * width..(start + 1) * width]);
        let mut j = start;
        loop {
            done[j] = true;
            let next = src[j] as usize;
            if next == start {
                v[j * width..(j + 1) * width].copy_from_slice(&tmp);
                break;
            }
            v.copy_within(next * width..(next + 1) * width, j * width);
            j = next;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{permute_in_place, refill};

    #[test]
    fn refill_keeps_a_large_enough_allocation_and_grows_by_an_eighth() {
        let mut v = vec![7u32; 100];
        let (ptr, cap) = (v.as_ptr(), v.capacity());
        refill(&mut v, 60, 1);
        assert_eq!((v.as_ptr(), v.capacity()), (ptr, cap), "the same allocation");
        assert_eq!(v, vec![1; 60]);
        refill(&mut v, 800, 2);
        // An eighth above the need (`reserve_exact` may round up, but not double).
        assert!(v.len() == 800 && (900..1000).contains(&v.capacity()), "capacity {}", v.capacity());
        assert!(v.iter().all(|&x| x == 2));
    }

    #[test]
    fn in_place_permutation_matches_a_copying_gather() {
        let src: Vec<u32> = vec![3, 0, 4, 1, 2, 6, 5];
        let old: Vec<u32> = (0..14).collect();
        let mut v = old.clone();
        permute_in_place(&mut v, &src, 2);
        let want: Vec<u32> =
            src.iter().flat_map(|&k| [old[2 * k as usize], old[2 * k as usize + 1]]).collect();
        assert_eq!(v, want);
    }
}
