//! Reordering particle arrays by grid cell, for cache locality.

/// A permutation of particle slots: `new[k] = old[perm[k]]`.
pub type Permutation = [u32];

/// Applies `perm` to `data` using `scratch` as the second buffer (swapped in; no
/// allocation once `scratch` has grown).
pub fn permute<T: Copy + Send + Sync>(data: &mut Vec<T>, perm: &Permutation, scratch: &mut Vec<T>) {
    debug_assert_eq!(data.len(), perm.len());
    scratch.clear();
    scratch.extend(perm.iter().map(|&i| data[i as usize]));
    std::mem::swap(data, scratch);
}
