//! Data-parallel helpers over whole arrays.
//!
//! With the `parallel` feature the loops run on rayon's pool; without it they run
//! sequentially. Each element is computed independently of the others and reductions are
//! done sequentially over per-particle arrays, so results are bit-identical whatever the
//! thread count.

/// Worker threads the passes run on (1 without the `parallel` feature).
pub fn threads() -> usize {
    #[cfg(feature = "parallel")]
    {
        rayon::current_num_threads()
    }
    #[cfg(not(feature = "parallel"))]
    {
        1
    }
}

/// Elements one task of [`for_each_mut`], [`for_each_mut2`] and [`for_each_mut3`] takes,
/// in one plain loop: `f` is inlined into it and its captures are loaded once, where a
/// parallel iterator over single elements called it element by element (the solves'
/// stiffness update reloaded every captured slice for every particle). Also the part
/// size for passes written over slices ([`for_each_part_mut3`]).
pub const ELEMENTS_PER_TASK: usize = 1024;

/// Runs `f(i, &mut out[i])` for every element.
#[inline]
pub fn for_each_mut<T: Send>(out: &mut [T], f: impl Fn(usize, &mut T) + Sync + Send) {
    for_each_part_mut(out, ELEMENTS_PER_TASK, |start, part| {
        for (k, x) in part.iter_mut().enumerate() {
            f(start + k, x);
        }
    });
}

/// Runs `f(i, &mut out[i])` for every element, each element a task of its own: for a few
/// large jobs (a frame's surface mesh), which [`for_each_mut`]'s minimum chunk would run
/// on one thread.
pub fn for_each_task_mut<T: Send>(out: &mut [T], f: impl Fn(usize, &mut T) + Sync + Send) {
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        out.par_iter_mut()
            .with_max_len(1)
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
    for_each_part_mut2(a, b, ELEMENTS_PER_TASK, |start, pa, pb| {
        for (k, (x, y)) in pa.iter_mut().zip(pb).enumerate() {
            f(start + k, x, y);
        }
    });
}

/// [`for_each_mut2`] over three arrays of one length.
pub fn for_each_mut3<A: Send, B: Send, C: Send>(
    a: &mut [A],
    b: &mut [B],
    c: &mut [C],
    f: impl Fn(usize, &mut A, &mut B, &mut C) + Sync + Send,
) {
    for_each_part_mut3(a, b, c, ELEMENTS_PER_TASK, |start, pa, pb, pc| {
        for (k, ((x, y), z)) in pa.iter_mut().zip(pb).zip(pc).enumerate() {
            f(start + k, x, y, z);
        }
    });
}

/// `sum_{i < n} f(i)` in f64, in parallel: halves summed apart down to runs of
/// [`SUM_RUN`], each summed as four interleaved partial sums (`i mod 4`; one chain of
/// dependent adds a term was the bound of the solver's residual), so the association is a
/// tree fixed by `n` alone and the result the same bits on any number of threads.
/// Allocates nothing.
pub fn sum(n: usize, f: impl Fn(usize) -> f64 + Sync + Send) -> f64 {
    fold_tree(0, n, &f, 0.0, &|a, b| a + b)
}

/// The longest run of terms [`sum`], [`max`] and [`sum_runs`] fold in one piece.
pub const SUM_RUN: usize = 4096;

/// [`sum`] of f32 terms (each widened to f64) that `terms(run, out)` writes for the
/// indices of `run` into `out` (`out[k]` for index `run.start + k`), a run of at most
/// [`SUM_RUN`] at a time: the same tree and partial sums as [`sum`], so the same bits as
/// `sum(n, |i| term(i) as f64)`, but with a run's terms computed in one loop of the
/// caller's over slices, which the compiler can vectorise (no call and no bounds check
/// per term). The buffer is on the stack: nothing is allocated.
pub fn sum_runs(n: usize, terms: impl Fn(std::ops::Range<usize>, &mut [f32]) + Sync + Send) -> f64 {
    let leaf = |lo: usize, hi: usize| {
        let mut buf = [0.0f32; SUM_RUN];
        let out = &mut buf[..hi - lo];
        terms(lo..hi, out);
        let mut acc = [0.0f64; 4];
        let mut quads = out.chunks_exact(4);
        for q in &mut quads {
            for (a, &t) in acc.iter_mut().zip(q) {
                *a += t as f64;
            }
        }
        for (a, &t) in acc.iter_mut().zip(quads.remainder()) {
            *a += t as f64;
        }
        (acc[0] + acc[1]) + (acc[2] + acc[3])
    };
    tree(0, n, &leaf, &|a, b| a + b)
}

/// `max_{i < n} f(i)` (`f32::max`: a NaN term is ignored, as in a sequential fold), 0 for
/// no terms, in parallel; `max` is exact, so any association gives the same bits.
pub fn max(n: usize, f: impl Fn(usize) -> f32 + Sync + Send) -> f32 {
    fold_tree(0, n, &f, 0.0, &f32::max)
}

/// The reduction of `f(lo..hi)` by `combine` as a tree of halves down to runs of
/// [`SUM_RUN`], each folded as four partial folds over `i mod 4` in order, then combined
/// (the shape fixed by `lo` and `hi` alone).
fn fold_tree<
    T: Copy + Send + Sync,
    F: Fn(usize) -> T + Sync + Send,
    C: Fn(T, T) -> T + Sync + Send,
>(
    lo: usize,
    hi: usize,
    f: &F,
    zero: T,
    combine: &C,
) -> T {
    let leaf = |lo: usize, hi: usize| {
        let mut acc = [zero; 4];
        let mut i = lo;
        while i + 4 <= hi {
            for (k, a) in acc.iter_mut().enumerate() {
                *a = combine(*a, f(i + k));
            }
            i += 4;
        }
        for (k, a) in acc.iter_mut().enumerate().take(hi - i) {
            *a = combine(*a, f(i + k));
        }
        combine(combine(acc[0], acc[1]), combine(acc[2], acc[3]))
    };
    tree(lo, hi, &leaf, combine)
}

/// `leaf(lo, hi)` of the runs of at most [`SUM_RUN`] that halving `lo..hi` gives,
/// combined by `combine` up the halves (in parallel).
fn tree<
    T: Copy + Send + Sync,
    L: Fn(usize, usize) -> T + Sync + Send,
    C: Fn(T, T) -> T + Sync + Send,
>(
    lo: usize,
    hi: usize,
    leaf: &L,
    combine: &C,
) -> T {
    if hi - lo <= SUM_RUN {
        return leaf(lo, hi);
    }
    let mid = lo + (hi - lo) / 2;
    #[cfg(feature = "parallel")]
    let (a, b) = rayon::join(
        || tree(lo, mid, leaf, combine),
        || tree(mid, hi, leaf, combine),
    );
    #[cfg(not(feature = "parallel"))]
    let (a, b) = (tree(lo, mid, leaf, combine), tree(mid, hi, leaf, combine));
    combine(a, b)
}

/// `data[i] += data[i - 1]` for every `i` in turn (an inclusive prefix sum; exact for
/// the integer counts it serves), in parallel: each part of 64k entries sums its own, then
/// adds the total of the parts before it.
pub fn prefix_sum(data: &mut [u32]) {
    const PART: usize = 1 << 16;
    const MAX_PARTS: usize = 64;
    let parts = data.len().div_ceil(PART);
    if parts <= 1 || parts > MAX_PARTS {
        // Small, or over 4M entries (no grid here has that many cells): in turn.
        for i in 1..data.len() {
            data[i] += data[i - 1];
        }
        return;
    }
    for_each_part_mut(data, PART, |_, part| {
        for i in 1..part.len() {
            part[i] += part[i - 1];
        }
    });
    let mut carries = [0u32; MAX_PARTS];
    for p in 1..parts {
        carries[p] = carries[p - 1] + data[p * PART - 1];
    }
    for_each_part_mut(data, PART, |start, part| {
        let c = carries[start / PART];
        part.iter_mut().for_each(|x| *x += c);
    });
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

/// [`for_each_part_mut`] over two arrays of the same length, cut into the same parts:
/// `f(start, &mut a[r], &mut b[r])` with `r = start..start + part length`.
#[inline]
pub fn for_each_part_mut2<A: Send, B: Send>(
    a: &mut [A],
    b: &mut [B],
    chunk: usize,
    f: impl Fn(usize, &mut [A], &mut [B]) + Sync + Send,
) {
    assert_eq!(a.len(), b.len(), "arrays of different lengths");
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        a.par_chunks_mut(chunk)
            .zip(b.par_chunks_mut(chunk))
            .enumerate()
            .for_each(|(c, (pa, pb))| f(c * chunk, pa, pb));
    }
    #[cfg(not(feature = "parallel"))]
    a.chunks_mut(chunk)
        .zip(b.chunks_mut(chunk))
        .enumerate()
        .for_each(|(c, (pa, pb))| f(c * chunk, pa, pb));
}

/// [`for_each_part_mut2`] over three arrays of one length.
pub fn for_each_part_mut3<A: Send, B: Send, C: Send>(
    a: &mut [A],
    b: &mut [B],
    c: &mut [C],
    chunk: usize,
    f: impl Fn(usize, &mut [A], &mut [B], &mut [C]) + Sync + Send,
) {
    assert!(
        a.len() == b.len() && b.len() == c.len(),
        "arrays of different lengths"
    );
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        a.par_chunks_mut(chunk)
            .zip(b.par_chunks_mut(chunk))
            .zip(c.par_chunks_mut(chunk))
            .enumerate()
            .for_each(|(n, ((pa, pb), pc))| f(n * chunk, pa, pb, pc));
    }
    #[cfg(not(feature = "parallel"))]
    a.chunks_mut(chunk)
        .zip(b.chunks_mut(chunk))
        .zip(c.chunks_mut(chunk))
        .enumerate()
        .for_each(|(n, ((pa, pb), pc))| f(n * chunk, pa, pb, pc));
}

struct SharedMut<T>(*mut T);
// SAFETY: only used to hand out disjoint sub-slices to different threads.
unsafe impl<T: Send> Sync for SharedMut<T> {}
unsafe impl<T: Send> Send for SharedMut<T> {}

/// The part of a [`scatter_pairs`] pass's `out` that one call may write: its chunk and the
/// next.
pub struct Window<'a, T> {
    start: usize,
    data: &'a mut [T],
}

impl<T> Window<'_, T> {
    /// Element `j` of `out`.
    ///
    /// # Panics
    /// If `j` lies outside the caller's chunk and the next (the chunk size given to
    /// [`scatter_pairs`] was too small for the pairs).
    #[inline(always)]
    pub fn get_mut(&mut self, j: usize) -> &mut T {
        // One unsigned comparison: an index below the window's start wraps to a large one.
        match self.data.get_mut(j.wrapping_sub(self.start)) {
            Some(x) => x,
            None => outside_the_window(j),
        }
    }
}

/// [`Window::get_mut`]'s panic, out of line and taking `j` by value: formatted in place,
/// the message's reference to `j` made the sweeps store every pair's index on the stack.
#[cold]
#[inline(never)]
fn outside_the_window(j: usize) -> ! {
    panic!("scatter outside the chunk and the next: {j}")
}

/// A symmetric pass over pairs, each pair once: `f(i, window)` for every index `i` of
/// `out`, where `f` adds the terms of `i`'s pairs `(i, j)`, `j > i`, to `out[i]` and to
/// `out[j]` through `window`, which reaches from the start of `i`'s chunk of `chunk`
/// indices to the end of the next chunk (so every `j` must be below `i + chunk`, rounded
/// to the chunks: [`crate::grid::NeighbourLists::scatter_chunk`] gives a size that holds
/// for the fluid's lists). In two colours: the even chunks run in parallel (each writes
/// only into itself and the next), then the odd ones; within a chunk the indices run in
/// order. So every element receives its terms in an order fixed by the data and `chunk`
/// alone, and the result is bit for bit the same on any number of threads.
pub fn scatter_pairs<T: Send>(
    out: &mut [T],
    chunk: usize,
    f: impl Fn(usize, &mut Window<T>) + Sync + Send,
) {
    scatter_pair_runs(out, chunk, |run, w| {
        for i in run {
            f(i, w);
        }
    });
}

/// [`scatter_pairs`] a chunk at a time: `f(run, window)` for each chunk's `run` of
/// indices, which `f` takes in order (for a pass whose loop over a chunk is one function,
/// e.g. a [`crate::wide_fn!`]).
pub fn scatter_pair_runs<T: Send>(
    out: &mut [T],
    chunk: usize,
    f: impl Fn(std::ops::Range<usize>, &mut Window<T>) + Sync + Send,
) {
    assert!(chunk > 0);
    let n = out.len();
    let run = |base: usize, data: &mut [T]| {
        let mut w = Window { start: base, data };
        f(base..(base + chunk).min(n), &mut w);
    };
    for colour in 0..2 {
        let skip = (colour * chunk).min(n);
        let rest = &mut out[skip..];
        #[cfg(feature = "parallel")]
        {
            use rayon::prelude::*;
            rest.par_chunks_mut(2 * chunk)
                .enumerate()
                .for_each(|(e, data)| run(skip + e * 2 * chunk, data));
        }
        #[cfg(not(feature = "parallel"))]
        rest.chunks_mut(2 * chunk)
            .enumerate()
            .for_each(|(e, data)| run(skip + e * 2 * chunk, data));
    }
}

/// Pair lists taken once, as [`scatter_later_pair_runs`] walks them: each index `i` owns the
/// contiguous range `later_range(i)` of a per-pair array of `later_pairs()` elements (the
/// ranges in order, disjoint, the last ending at `later_pairs()`), and every pair of `i`
/// has its other index below `i + scatter_chunk()`, rounded to the chunks.
/// [`crate::grid::NeighbourLists`] is one.
pub trait LaterPairs: Sync {
    /// The number of indices.
    fn len(&self) -> usize;
    /// Whether there are no indices.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// The number of pairs taken once (the length of a per-pair array).
    fn later_pairs(&self) -> usize;
    /// The range of `i`'s pairs in a per-pair array.
    fn later_range(&self, i: usize) -> std::ops::Range<usize>;
    /// A chunk size for [`scatter_pairs`] that holds for every pair.
    fn scatter_chunk(&self) -> usize;
}

/// [`scatter_pair_runs`] over the pairs of `lists` (a set listed against itself) taken
/// once, with two per-pair arrays beside it: `f(run, window, r.start, &mut pairs[r], &mut
/// extra[r])` for each chunk's `run` of indices, which `f` takes in order, with `r` the
/// union of `lists.later_range(i)` over the run (the ranges of consecutive indices are
/// consecutive) and `r.start` where the segments begin in the flat order of the pairs
/// taken once. `pairs` holds one element per pair taken once
/// ([`crate::grid::NeighbourLists::later`]) and `extra` as many, or none (then its
/// segments are empty); the chunk size is the lists' own
/// ([`crate::grid::NeighbourLists::scatter_chunk`]).
pub fn scatter_later_pair_runs<T: Send, U: Send, V: Send>(
    out: &mut [T],
    pairs: &mut [U],
    extra: &mut [V],
    lists: &impl LaterPairs,
    f: impl Fn(std::ops::Range<usize>, &mut Window<T>, usize, &mut [U], &mut [V]) + Sync + Send,
) {
    assert_eq!(out.len(), lists.len(), "per-particle array does not match");
    assert_eq!(
        pairs.len(),
        lists.later_pairs(),
        "per-pair array does not match the lists"
    );
    let with_extra = !extra.is_empty();
    assert!(
        !with_extra || extra.len() == pairs.len(),
        "second per-pair array does not match the lists"
    );
    let base = SharedMut(pairs.as_mut_ptr());
    let base_extra = SharedMut(extra.as_mut_ptr());
    let (base, base_extra) = (&base, &base_extra);
    scatter_pair_runs(out, lists.scatter_chunk(), |run, w| {
        if run.is_empty() {
            return;
        }
        let (first, last) = (lists.later_range(run.start), lists.later_range(run.end - 1));
        let r = first.start..last.end;
        assert!(
            r.start <= r.end && r.end <= lists.later_pairs(),
            "ranges out of order"
        );
        // SAFETY: the ranges `later_range(i)` of different `i` are disjoint, in order and
        // inside `pairs` (its length is `later_pairs()`, checked above), so the union over
        // one chunk's run (checked to lie inside) is disjoint from every other chunk's, and
        // inside `extra` where it is not empty (the same length, checked);
        // `scatter_pair_runs` calls this once per chunk, so each segment is borrowed once.
        let seg = unsafe { std::slice::from_raw_parts_mut(base.0.add(r.start), r.len()) };
        let seg_extra = if with_extra {
            // SAFETY: as for `seg`.
            unsafe { std::slice::from_raw_parts_mut(base_extra.0.add(r.start), r.len()) }
        } else {
            &mut []
        };
        f(run, w, r.start, seg, seg_extra);
    });
}

/// `f()` run on a worker thread of the current rayon pool (in place where the caller is
/// one already), so that the parallel passes inside it start from a worker, which takes
/// its share of each pass at once, instead of from a thread that hands each pass to the
/// pool and sleeps until it is done (two thread wake-ups a pass, about a hundred passes a
/// step). Measured (`perf stat` of `cargo bench --bench morph -- table1 fig7_transfer`):
/// 26,000 context switches a run against 3,900 from a worker; the steps 0.3-3 % faster
/// on two threads and about 4 % on one (steps of each kind alternated in one run).
/// Without the `parallel` feature, `f()`.
pub fn on_worker<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    #[cfg(feature = "parallel")]
    {
        rayon::scope(|_| f())
    }
    #[cfg(not(feature = "parallel"))]
    f()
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

/// `f` on `threads` threads of their own (for the tests that compare thread counts).
#[cfg(test)]
pub(crate) fn on_threads<R: Send>(threads: usize, f: impl FnOnce() -> R + Send) -> R {
    #[cfg(feature = "parallel")]
    return rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f);
    #[cfg(not(feature = "parallel"))]
    {
        let _ = threads;
        f()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::{NeighbourGrid, NeighbourLists};
    use glam::Vec3;

    /// Points in a box from a fixed xorshift, and their lists: in random order (the
    /// neighbours spread over the whole index range) or `ordered` by cell as the fluid is
    /// (short reaches).
    fn cloud(n: usize, r: f32, ordered: bool) -> (Vec<Vec3>, NeighbourLists) {
        let mut s = 0x9e37_79b9_u32;
        let mut next = || {
            s ^= s << 13;
            s ^= s >> 17;
            s ^= s << 5;
            s as f32 / u32::MAX as f32
        };
        let points: Vec<Vec3> = (0..n)
            .map(|_| Vec3::new(next(), next(), 0.3 * next()))
            .collect();
        let mut points = points;
        if ordered {
            let cell = |p: &Vec3| ((p.z / r) as u32, (p.y / r) as u32, (p.x / r) as u32);
            points.sort_by_key(cell);
        }
        let mut grid = NeighbourGrid::new(Vec3::ZERO, Vec3::ONE, r);
        grid.build(&points);
        let mut lists = NeighbourLists::default();
        lists.build(&grid, &points, r, crate::grid::ListKind::Full);
        (points, lists)
    }

    #[test]
    fn pair_scatter_matches_the_full_lists_and_not_the_thread_count() {
        // A pair term that is the same at both ends (the product of a symmetric and an
        // antisymmetric part, as XSPH's), in f64 against the full lists' sum per particle.
        for (n, ordered) in [(3000, true), (20000, true), (3000, false)] {
            let (points, lists) = cloud(n, 0.08, ordered);
            let term = |i: usize, j: usize| {
                let d = points[i] - points[j];
                (1.0 - d.length() / 0.08) * (points[j].z - points[i].z)
            };
            let want: Vec<f64> = (0..n)
                .map(|i| {
                    lists
                        .of(i)
                        .iter()
                        .map(|&j| term(i, j as usize) as f64)
                        .sum()
                })
                .collect();
            let chunk = lists.scatter_chunk();
            // Every pair stays within its chunk and the next, and the colours hold whole
            // multiples of 4 chunks once there are 8 or more.
            for i in 0..n {
                let end = (i / chunk + 2) * chunk;
                assert!(lists.later(i).iter().all(|&j| (j as usize) < end));
            }
            let chunks = n.div_ceil(chunk);
            assert!(chunks < 8 || chunks % 8 == 0, "{chunks} chunks of {chunk}");
            let run = |threads| {
                let mut out = vec![0.0f32; n];
                on_threads(threads, || {
                    scatter_pairs(&mut out, chunk, |i, w| {
                        let mut s = 0.0;
                        for &j in lists.of(i).iter().filter(|&&j| j as usize > i) {
                            let t = term(i, j as usize);
                            s += t;
                            *w.get_mut(j as usize) -= t;
                        }
                        *w.get_mut(i) += s;
                    })
                });
                out
            };
            let one = run(1);
            for (i, (a, b)) in one.iter().zip(&want).enumerate() {
                assert!(
                    (*a as f64 - b).abs() < 1e-4,
                    "particle {i}: {a} against {b}"
                );
            }
            for threads in [2, 3, 5] {
                let other = run(threads);
                assert!(
                    one.iter()
                        .zip(&other)
                        .all(|(a, b)| a.to_bits() == b.to_bits())
                );
            }
        }
    }

    /// The per-element passes (a task a run of [`ELEMENTS_PER_TASK`]) hand `f` every index
    /// once with its own elements, at lengths around the runs' ends, on 1 to 3 threads.
    #[test]
    fn the_per_element_passes_visit_every_index_once_with_its_elements() {
        let e = ELEMENTS_PER_TASK;
        for n in [0, 1, e - 1, e, e + 1, 3 * e + 7] {
            for threads in [1, 2, 3] {
                on_threads(threads, || {
                    let mut a: Vec<u64> = (0..n as u64).collect();
                    for_each_mut(&mut a, |i, x| *x = *x * 10 + i as u64);
                    assert!(a.iter().enumerate().all(|(i, &x)| x == 11 * i as u64));
                    let mut b: Vec<u64> = (0..n as u64).map(|i| 2 * i).collect();
                    for_each_mut2(&mut a, &mut b, |i, x, y| {
                        assert_eq!((*x, *y), (11 * i as u64, 2 * i as u64));
                        (*x, *y) = (i as u64, *y + 1);
                    });
                    let mut c = vec![0u64; n];
                    for_each_mut3(&mut a, &mut b, &mut c, |i, x, y, z| {
                        assert_eq!((*x, *y, *z), (i as u64, 2 * i as u64 + 1, 0));
                        *z += 1 + i as u64;
                    });
                    assert!(c.iter().enumerate().all(|(i, &z)| z == 1 + i as u64));
                });
            }
        }
    }

    #[test]
    #[should_panic(expected = "scatter outside the chunk and the next")]
    fn a_scatter_chunk_too_small_for_the_pairs_panics() {
        let mut out = vec![0.0f32; 5000];
        // Chunks of 512: index 0 may write up to 1023.
        scatter_pairs(&mut out, 512, |i, w| {
            if i == 0 {
                *w.get_mut(1024) += 1.0;
            }
        });
    }

    #[test]
    #[should_panic(expected = "scatter outside the chunk and the next: 511")]
    fn a_scatter_below_the_chunk_panics() {
        let mut out = vec![0.0f32; 5000];
        // Chunks of 512: index 512 may write 512..1535, not the chunk before.
        scatter_pairs(&mut out, 512, |i, w| {
            if i == 512 {
                *w.get_mut(511) += 1.0;
            }
        });
    }

    #[test]
    fn the_parallel_sum_and_max_do_not_depend_on_the_thread_count() {
        let f = |i: usize| ((i as f64) * 0.37).sin() * 1e3 + 1e-7 * i as f64;
        let n = 100_003;
        let direct: f64 = (0..n).map(f).sum();
        let one = on_threads(1, || sum(n, f));
        for threads in [2, 3, 5] {
            assert_eq!(on_threads(threads, || sum(n, f)).to_bits(), one.to_bits());
        }
        assert!((one - direct).abs() <= 1e-9 * direct.abs().max(1.0));
        assert_eq!(sum(0, f), 0.0);
        // Runs shorter than the four partial sums, and their tails.
        for m in 1..=9 {
            let direct: f64 = (0..m).map(f).sum();
            assert!(
                (sum(m, f) - direct).abs() <= 1e-12 * direct.abs().max(1.0),
                "{m}"
            );
        }
        // The maximum is exact: the sequential fold's value (NaN terms ignored as there).
        let g = |i: usize| {
            if i % 1000 == 7 { f32::NAN } else { f(i) as f32 }
        };
        let want = (0..n).fold(0.0f32, |m, i| m.max(g(i)));
        for threads in [1, 2, 3] {
            assert_eq!(on_threads(threads, || max(n, g)).to_bits(), want.to_bits());
        }
        assert_eq!(max(0, g), 0.0);
    }

    /// The run-wise sum is the term-wise sum to the bit (the same tree and partial sums),
    /// on any thread count, for lengths around the runs' and the partial sums' sizes.
    #[test]
    fn the_run_sum_is_the_term_sum_to_the_bit() {
        let t = |i: usize| (((i as f32) * 0.37).sin() * 1e3 + 1e-3 * i as f32) * 1.000_001;
        let fill = |run: std::ops::Range<usize>, out: &mut [f32]| {
            assert_eq!(run.len(), out.len());
            assert!(run.len() <= SUM_RUN);
            for (o, i) in out.iter_mut().zip(run) {
                *o = t(i);
            }
        };
        for n in [0usize, 1, 3, 4, 5, 9, 4095, 4096, 4097, 8193, 100_003] {
            let want = sum(n, |i| t(i) as f64);
            for threads in [1, 2, 3] {
                let got = on_threads(threads, || sum_runs(n, fill));
                assert_eq!(got.to_bits(), want.to_bits(), "n {n}, {threads} threads");
            }
        }
    }

    /// `on_worker` runs its closure on a worker of the pool in use (so the passes inside
    /// start from a worker), hands back its value, and lets a panic through to the caller.
    #[test]
    #[cfg(feature = "parallel")]
    fn on_worker_runs_on_a_worker_and_passes_panics_on() {
        for threads in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            // Called on a worker (inside `install`), it runs in place.
            let (outer, inner, index) = pool.install(|| {
                let outer = std::thread::current().id();
                let (inner, index) =
                    on_worker(|| (std::thread::current().id(), rayon::current_thread_index()));
                (outer, inner, index)
            });
            assert_eq!(outer, inner);
            assert!(index.is_some_and(|i| i < threads));
        }
        // With the global pool, from a thread of no pool: onto a worker, and a panic
        // inside reaches the caller (the plugin catches it there).
        assert!(rayon::current_thread_index().is_none());
        assert!(on_worker(rayon::current_thread_index).is_some());
        let caught = std::panic::catch_unwind(|| on_worker(|| panic!("inside the step")));
        let payload = caught.unwrap_err();
        assert_eq!(payload.downcast_ref::<&str>(), Some(&"inside the step"));
    }

    #[test]
    fn the_parallel_prefix_sum_is_the_running_sum() {
        for n in [0usize, 1, 5, 65_536, 65_537, 300_001] {
            let data: Vec<u32> = (0..n)
                .map(|i| (i as u32).wrapping_mul(2_654_435_761) % 7)
                .collect();
            let mut want = data.clone();
            for i in 1..n {
                want[i] += want[i - 1];
            }
            for threads in [1, 2, 3] {
                let mut got = data.clone();
                on_threads(threads, || prefix_sum(&mut got));
                assert_eq!(got, want, "n = {n}, {threads} threads");
            }
        }
    }

    #[test]
    fn reach_covers_every_neighbour() {
        let (_, lists) = cloud(3000, 0.08, false);
        for c in 0..lists.chunk_count() {
            let [lo, hi] = lists.reach(c);
            for i in lists.chunk_range(c) {
                assert!(lo as usize <= i && i <= hi as usize);
                assert!(lists.of(i).iter().all(|&j| lo <= j && j <= hi));
            }
        }
    }
}
