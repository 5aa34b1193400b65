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
    // A `Vec<()>` holds no memory: the per-particle side is empty.
    let mut none = vec![(); lists.len()];
    for_each_segment_with(data, lists, &mut none, |i, seg, _| f(i, seg));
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

/// Read access to the elements of a [`pipelined`] pass's `data` that `first` has written
/// and no thread writes any more: the neighbours of the chunk `second` is running on.
pub struct Written<'a, T> {
    base: *const T,
    lo: usize,
    hi: usize,
    _data: std::marker::PhantomData<&'a [T]>,
}

impl<T: Copy> Written<'_, T> {
    /// Element `j`, which must be one of the chunk's queries or their neighbours.
    ///
    /// # Panics
    /// If `j` is outside the chunk's reach ([`crate::grid::NeighbourLists::reach`]).
    #[inline(always)]
    pub fn get(&self, j: usize) -> T {
        assert!(
            (self.lo..=self.hi).contains(&j),
            "read outside the chunk's reach"
        );
        // SAFETY: `pipelined` builds a `Written` for a chunk only once `first` has run on
        // every index of `lo..=hi` (inside `data`), and `first` runs once per index, so
        // no thread writes these elements while the view lives.
        unsafe { *self.base.add(j) }
    }
}

/// Two passes over the fluid's lists as one sweep: `first(i, &mut data[i])` for every
/// particle, and `second(i, &written, &mut out[i])`, which may read `data` (after `first`)
/// at `i` and at `i`'s neighbours (`written.get(j)`). Equivalent to running `first` on
/// every particle and then `second` on every particle, bit for bit (each call sees the
/// same inputs), but `second` runs on a chunk as soon as `first` has covered its reach
/// ([`crate::grid::NeighbourLists::reach`]), while the chunk's pairs are still in cache:
/// each thread sweeps a part of the chunks, running `second` a few chunks behind
/// `first`; the chunks whose reach crosses a part's end run after all parts.
///
/// `lists` must list a set against itself (the fluid's own lists), so that the reach of
/// its chunks are indices of `data`.
pub fn pipelined<T: Copy + Send + Sync, U: Send>(
    lists: &crate::grid::NeighbourLists,
    data: &mut [T],
    out: &mut [U],
    first: impl Fn(usize, &mut T) + Sync + Send,
    second: impl Fn(usize, &Written<T>, &mut U) + Sync + Send,
) {
    let n = lists.len();
    assert_eq!(data.len(), n, "per-particle array does not match the lists");
    assert_eq!(out.len(), n, "per-particle array does not match the lists");
    let chunks = lists.chunk_count();
    for c in 0..chunks {
        assert!(
            lists.reach(c)[1] < n as u32,
            "lists do not list a set against itself"
        );
    }
    let data_ptr = SharedMut(data.as_mut_ptr());
    let out_ptr = SharedMut(out.as_mut_ptr());
    let (data_ptr, out_ptr) = (&data_ptr, &out_ptr);
    let run_first = |c: usize| {
        for i in lists.chunk_range(c) {
            // SAFETY: `i < n`; each chunk's `first` runs once (its part owns it), so the
            // element is borrowed once, and no `Written` covers it until the chunk is done.
            first(i, unsafe { &mut *data_ptr.0.add(i) });
        }
    };
    let run_second = |c: usize| {
        let [lo, hi] = lists.reach(c);
        let written = Written {
            base: data_ptr.0 as *const T,
            lo: lo as usize,
            hi: hi as usize,
            _data: std::marker::PhantomData,
        };
        for i in lists.chunk_range(c) {
            // SAFETY: `i < n`, and each chunk's `second` runs once (in phase 1 or phase 2,
            // by the same predicate), so `out[i]` is borrowed once.
            second(i, &written, unsafe { &mut *out_ptr.0.add(i) });
        }
    };
    let parts = {
        #[cfg(feature = "parallel")]
        {
            rayon::current_num_threads().clamp(1, chunks.max(1))
        }
        #[cfg(not(feature = "parallel"))]
        {
            1
        }
    };
    let part = |p: usize| (p * chunks / parts, (p + 1) * chunks / parts);
    // Chunk `c` of part `[cs, ce)` runs `second` in phase 1 when its whole reach is
    // inside the part's particles.
    let inside = |c: usize, cs: usize, ce: usize| {
        let [lo, hi] = lists.reach(c);
        let (s, e) = (lists.chunk_range(cs).start, lists.chunk_range(ce - 1).end);
        lo as usize >= s && (hi as usize) < e
    };
    let sweep = |p: usize| {
        let (cs, ce) = part(p);
        let mut next = cs;
        for c in cs..ce {
            run_first(c);
            let done = lists.chunk_range(c).end;
            while next < ce {
                if !inside(next, cs, ce) {
                    next += 1;
                } else if (lists.reach(next)[1] as usize) < done {
                    run_second(next);
                    next += 1;
                } else {
                    break;
                }
            }
        }
    };
    let rest = |p: usize| {
        let (cs, ce) = part(p);
        for c in cs..ce {
            if !inside(c, cs, ce) {
                run_second(c);
            }
        }
    };
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        (0..parts).into_par_iter().for_each(sweep);
        (0..parts).into_par_iter().for_each(rest);
    }
    #[cfg(not(feature = "parallel"))]
    {
        (0..parts).for_each(sweep);
        (0..parts).for_each(rest);
    }
}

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
        match j.checked_sub(self.start).and_then(|k| self.data.get_mut(k)) {
            Some(x) => x,
            None => panic!("scatter outside the chunk and the next: {j}"),
        }
    }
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
    assert!(chunk > 0);
    let n = out.len();
    let run = |base: usize, data: &mut [T]| {
        let mut w = Window { start: base, data };
        for i in base..(base + chunk).min(n) {
            f(i, &mut w);
        }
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

/// [`scatter_pairs`] over the pairs of `lists` (a set listed against itself) taken once,
/// with a per-pair array beside it: `f(i, window, &mut pairs[lists.later_range(i)])`, where
/// `pairs` holds one element per pair taken once ([`crate::grid::NeighbourLists::later`]),
/// and the chunk size is the lists' own ([`crate::grid::NeighbourLists::scatter_chunk`]).
pub fn scatter_later_pairs<T: Send, U: Send>(
    out: &mut [T],
    pairs: &mut [U],
    lists: &crate::grid::NeighbourLists,
    f: impl Fn(usize, &mut Window<T>, &mut [U]) + Sync + Send,
) {
    assert_eq!(out.len(), lists.len(), "per-particle array does not match");
    assert_eq!(
        pairs.len(),
        lists.later_pairs(),
        "per-pair array does not match the lists"
    );
    let base = SharedMut(pairs.as_mut_ptr());
    let base = &base;
    scatter_pairs(out, lists.scatter_chunk(), |i, w| {
        let r = lists.later_range(i);
        // SAFETY: the ranges `later_range(i)` of different `i` are disjoint and lie inside
        // `pairs` (its length is `later_pairs()`, checked above, the end of the last
        // range), and `scatter_pairs` calls this once per `i`, so each segment is
        // borrowed once.
        let seg = unsafe { std::slice::from_raw_parts_mut(base.0.add(r.start), r.len()) };
        f(i, w, seg);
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::{NeighbourGrid, NeighbourLists};
    use glam::Vec3;

    /// Points in a box from a fixed xorshift, and their lists: in random order (the
    /// neighbours spread over the whole index range, so most chunks wait for all parts)
    /// or `ordered` by cell as the fluid is (short reaches: most chunks run `second` in
    /// their own part's sweep).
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
        lists.build(&grid, &points, r, true);
        (points, lists)
    }

    /// `pipelined` on `parts` threads against the two passes one after the other.
    fn compare(threads: usize, n: usize, ordered: bool) {
        let (points, lists) = cloud(n, 0.08, ordered);
        let first = |i: usize, x: &mut f32| *x = 2.0 * *x + points[i].x;
        let second = |i: usize, get: &dyn Fn(usize) -> f32| {
            lists
                .of(i)
                .iter()
                .fold(get(i), |s, &j| s * 0.5 + get(j as usize))
        };
        let start: Vec<f32> = points.iter().map(|p| p.y).collect();
        let mut a = start.clone();
        let mut out_a = vec![0.0; n];
        for (i, x) in a.iter_mut().enumerate() {
            first(i, x);
        }
        for (i, o) in out_a.iter_mut().enumerate() {
            *o = second(i, &|j| a[j]);
        }
        let mut b = start;
        let mut out_b = vec![0.0f32; n];
        let run = || {
            pipelined(&lists, &mut b, &mut out_b, first, |i, w, o| {
                *o = second(i, &|j| w.get(j))
            })
        };
        #[cfg(feature = "parallel")]
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(run);
        #[cfg(not(feature = "parallel"))]
        {
            let _ = threads;
            run();
        }
        assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()));
        assert!(
            out_a
                .iter()
                .zip(&out_b)
                .all(|(x, y)| x.to_bits() == y.to_bits())
        );
    }

    #[test]
    fn pipelined_passes_equal_the_passes_one_after_the_other() {
        // One chunk, several, and more parts than a cell-ordered fluid's reach allows.
        for n in [100, 5000, 20000] {
            for threads in [1, 2, 3, 5] {
                compare(threads, n, false);
                compare(threads, n, true);
            }
        }
    }

    /// `f` on `threads` threads of their own.
    fn on_threads<R: Send>(threads: usize, f: impl FnOnce() -> R + Send) -> R {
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
            assert_eq!(chunk % 512, 0);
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

    #[test]
    #[should_panic(expected = "outside the chunk's reach")]
    fn reading_beyond_the_reach_panics() {
        let (points, lists) = cloud(2000, 0.02, true);
        let mut data = vec![0.0f32; points.len()];
        let mut out = vec![0.0f32; points.len()];
        // Chunk 0's reach does not span all points with so small a radius.
        assert!((lists.reach(0)[1] as usize) < points.len() - 1);
        pipelined(
            &lists,
            &mut data,
            &mut out,
            |_, _| {},
            |_, w, o| *o = w.get(points.len() - 1),
        );
    }
}
