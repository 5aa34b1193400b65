//! Reordering particle arrays by grid cell, for cache locality.

/// A permutation of particle slots: `new[k] = old[perm[k]]`.
pub type Permutation = [u32];

/// Applies `perm` to `data` using `scratch` as the second buffer (swapped in; no
/// allocation once `scratch` has grown), in parallel.
pub fn permute<T: Copy + Send + Sync>(data: &mut Vec<T>, perm: &Permutation, scratch: &mut Vec<T>) {
    debug_assert_eq!(data.len(), perm.len());
    let Some(&first) = data.first() else {
        scratch.clear();
        return;
    };
    // Every slot is written below; the fill only runs where the buffer grows or shrinks.
    scratch.resize(perm.len(), first);
    let from: &[T] = data;
    crate::parallel::for_each_mut(scratch, |k, v| *v = from[perm[k] as usize]);
    std::mem::swap(data, scratch);
}
