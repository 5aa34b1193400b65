//! Data-parallel helpers over whole arrays.
//!
//! With the `parallel` feature the loops run on rayon's pool; without it they run
//! sequentially. Each element is computed independently of the others and reductions are
//! done sequentially over per-particle arrays, so results are bit-identical whatever the
//! thread count.

/// Runs `f(i, &mut out[i])` for every element.
#[inline]
pub fn for_each_mut<T: Send>(out: &mut [T], f: impl Fn(usize, &mut T) + Sync + Send) {
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        out.par_iter_mut()
            .with_min_len(256)
            .enumerate()
            .for_each(|(i, x)| f(i, x));
    }
    #[cfg(not(feature = "parallel"))]
    out.iter_mut().enumerate().for_each(|(i, x)| f(i, x));
}

/// Whether `f` holds for every element (a pure predicate: the answer does not depend on
/// the thread count).
#[inline]
pub fn all<T: Sync>(data: &[T], f: impl Fn(&T) -> bool + Sync + Send) -> bool {
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        data.par_iter().with_min_len(4096).all(f)
    }
    #[cfg(not(feature = "parallel"))]
    data.iter().all(f)
}

/// Runs `f(i, &mut a[i], &mut b[i])` for every index; `a` and `b` have equal length.
#[inline]
pub fn for_each_mut2<A: Send, B: Send>(
    a: &mut [A],
    b: &mut [B],
    f: impl Fn(usize, &mut A, &mut B) + Sync + Send,
) {
    assert_eq!(a.len(), b.len());
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        a.par_iter_mut()
            .zip(b.par_iter_mut())
            .with_min_len(256)
            .enumerate()
            .for_each(|(i, (x, y))| f(i, x, y));
    }
    #[cfg(not(feature = "parallel"))]
    a.iter_mut()
        .zip(b.iter_mut())
        .enumerate()
        .for_each(|(i, (x, y))| f(i, x, y));
}

/// Runs `f(chunk_index, range)` for consecutive index ranges of `chunk` elements covering
/// `0..n`.
#[inline]
pub fn for_each_chunk(n: usize, chunk: usize, f: impl Fn(std::ops::Range<usize>) + Sync + Send) {
    let chunks = n.div_ceil(chunk);
    let run = |c: usize| f(c * chunk..((c + 1) * chunk).min(n));
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        (0..chunks).into_par_iter().for_each(run);
    }
    #[cfg(not(feature = "parallel"))]
    (0..chunks).for_each(run);
}

/// Runs `f(start, part)` for consecutive parts of `chunk` elements of `out` (`part` is
/// `out[start..start + part.len()]`), in parallel: for loops that carry state from one
/// element to the next within a part (the parts, and so the results, do not depend on
/// the thread count).
#[inline]
pub fn for_each_part_mut<T: Send>(
    out: &mut [T],
    chunk: usize,
    f: impl Fn(usize, &mut [T]) + Sync + Send,
) {
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        out.par_chunks_mut(chunk)
            .enumerate()
            .for_each(|(c, part)| f(c * chunk, part));
    }
    #[cfg(not(feature = "parallel"))]
    out.chunks_mut(chunk)
        .enumerate()
        .for_each(|(c, part)| f(c * chunk, part));
}

struct SharedMut<T>(*mut T);
// SAFETY: only used to hand out disjoint sub-slices to different threads.
unsafe impl<T: Send> Sync for SharedMut<T> {}
unsafe impl<T: Send> Send for SharedMut<T> {}

/// Runs `f(i, &mut data[lists.range(i)])` for every particle `i` of `lists`: the per-pair
/// array `data` (one element per stored pair) split by particle.
pub fn for_each_segment<T: Send>(
    data: &mut [T],
    lists: &crate::grid::NeighbourLists,
    f: impl Fn(usize, &mut [T]) + Sync + Send,
) {
    assert_eq!(
        data.len(),
        lists.pairs(),
        "per-pair array does not match the lists"
    );
    let base = SharedMut(data.as_mut_ptr());
    let base = &base;
    for_each_chunk(lists.len(), 512, |range| {
        for i in range {
            let r = lists.range(i);
            // SAFETY: the CSR offsets are non-decreasing and end at `pairs()`, so the ranges
            // of different particles are disjoint and inside `data` (length checked above);
            // each `i` is visited by exactly one chunk.
            let seg = unsafe { std::slice::from_raw_parts_mut(base.0.add(r.start), r.len()) };
            f(i, seg);
        }
    });
}

/// [`for_each_segment`] with a per-particle array beside the per-pair one:
/// `f(i, &mut data[lists.range(i)], &mut per_particle[i])`.
pub fn for_each_segment_with<T: Send, P: Send>(
    data: &mut [T],
    lists: &crate::grid::NeighbourLists,
    per_particle: &mut [P],
    f: impl Fn(usize, &mut [T], &mut P) + Sync + Send,
) {
    assert_eq!(
        data.len(),
        lists.pairs(),
        "per-pair array does not match the lists"
    );
    assert_eq!(
        per_particle.len(),
        lists.len(),
        "per-particle array does not match"
    );
    let base = SharedMut(data.as_mut_ptr());
    let base = &base;
    let each = SharedMut(per_particle.as_mut_ptr());
    let each = &each;
    for_each_chunk(lists.len(), 512, |range| {
        for i in range {
            let r = lists.range(i);
            // SAFETY: as in `for_each_segment` for the pair ranges; `i < lists.len()`,
            // the per-particle array's length (checked above), and each `i` is visited by
            // exactly one chunk, so the element `i` is borrowed once.
            let (seg, p) = unsafe {
                (
                    std::slice::from_raw_parts_mut(base.0.add(r.start), r.len()),
                    &mut *each.0.add(i),
                )
            };
            f(i, seg, p);
        }
    });
}

/// `v.resize(n, fill)`, growing the capacity to `n` plus 1/8 instead of doubling it: for
/// per-pair arrays whose length drifts a little from step to step, this bounds the slack
/// at 12.5 % while still reallocating only rarely.
pub fn resize_with_headroom<T: Clone>(v: &mut Vec<T>, n: usize, fill: T) {
    if n > v.capacity() {
        v.reserve_exact(n + n / 8 - v.len());
    }
    v.resize(n, fill);
}
