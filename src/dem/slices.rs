//! Slice helpers of the engine: splitting arrays into per-block parts for parallel passes, and
//! permuting arrays in place when particles are re-sorted.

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
    use super::permute_in_place;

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
