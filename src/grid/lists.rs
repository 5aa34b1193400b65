//! Compact (CSR) neighbour lists, rebuilt once per step and read by every pass.

use super::NeighbourGrid;
use crate::simd::LANES;
use glam::Vec3;

/// What a [`NeighbourLists::build`] lists.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum ListKind {
    /// Query points against another set of points (the fluid against the boundary): every
    /// neighbour of each query. No pairs taken once ([`NeighbourLists::later`] is empty).
    #[default]
    Against,
    /// A set against itself, every pair from both ends (`i` is not its own neighbour),
    /// each list ascending: [`NeighbourLists::later`] is the end of the list. For passes
    /// that read whole neighbourhoods (tests, the benches that measure them).
    Full,
    /// A set against itself, each pair once from its lower end: [`NeighbourLists::of`]
    /// and [`NeighbourLists::later`] are the neighbours `j > i`, ascending (a pass that
    /// needs a particle's whole neighbourhood, or its size, adds each pair at both ends).
    /// Half the memory and the writes of [`ListKind::Full`], and over points in cell order
    /// the search tests only the candidates above each query. The fluid's lists: every
    /// pass over them runs over each pair once.
    Half,
}

/// Neighbour lists in compressed-sparse-row form, in cell order: `offsets[i]..offsets[i +
/// 1]` is particle `i`'s range in the flat order of the stored pairs (per-pair arrays use
/// it), and the indices are stored per chunk of `CHUNK` (512) query points, in the buffer
/// that chunk's search filled (no second copy). Buffers are reused between steps.
///
/// Lists of a set against itself ([`ListKind::Full`], [`ListKind::Half`]) are in
/// ascending index order, so the neighbours `j > i` of `i` are the end of its list
/// ([`NeighbourLists::later`]; all of it for [`ListKind::Half`]): each pair once, for the
/// symmetric passes.
#[derive(Debug, Clone, Default)]
pub struct NeighbourLists {
    /// What the last build listed.
    kind: ListKind,
    offsets: Vec<u32>,
    /// [`ListKind::Full`] only: `later_offsets[i]..later_offsets[i + 1]` is particle `i`'s
    /// pairs `j > i` in the flat order of the pairs taken once.
    later_offsets: Vec<u32>,
    /// Counts the builds (and [`NeighbourLists::set_empty`] calls): data kept per pair can
    /// tell whether it belongs to the current lists.
    generation: u64,
    /// The indices of chunk `c` (query points `c * CHUNK ..`), starting at flat position
    /// `offsets[c * CHUNK]`.
    chunks: Vec<Vec<u32>>,
    /// Per chunk, the smallest and largest index among its queries' neighbours and its own
    /// queries (`[lo, hi]`, inclusive): how far a pass over the chunk's pairs reaches
    /// ([`NeighbourLists::scatter_chunk`]). Lists against another set (whose neighbours
    /// index that set) keep the chunk's own queries only.
    reach: Vec<[u32; 2]>,
    /// Per chunk, the smallest squared distance of a pair its search listed
    /// (`f32::INFINITY` for none): where coincident particles are.
    closest: Vec<f32>,
}

/// The iterator of [`NeighbourLists::later_run`].
pub struct LaterRun<'a> {
    lists: &'a NeighbourLists,
    i: usize,
    end: usize,
    /// Half lists: the rest of the current chunk's pairs from `i`'s on.
    rest: &'a [u32],
    /// Half lists: where `rest` ends being the current chunk's.
    chunk_end: usize,
}

impl<'a> LaterRun<'a> {
    /// The same run, each item with what [`LaterAhead`] adds.
    #[inline(always)]
    pub fn ahead(self) -> LaterAhead<'a> {
        LaterAhead(self)
    }

    /// The next `(i, at, later(i), ahead)`: `ahead` starts with `later(i)`; for
    /// [`ListKind::Half`] it runs on over the chunk's next lists and then its
    /// [`LIST_PAD`] padding entries, otherwise it is `later(i)` alone.
    #[inline(always)]
    fn next_ahead(&mut self) -> Option<(usize, usize, &'a [u32], &'a [u32])> {
        let i = self.i;
        if i >= self.end {
            return None;
        }
        self.i += 1;
        let nb = self.lists;
        if nb.kind != ListKind::Half {
            let later = nb.later(i);
            return Some((i, nb.later_range(i).start, later, later));
        }
        let (at, e) = (nb.offsets[i], nb.offsets[i + 1]);
        if i == self.chunk_end {
            let c = i / CHUNK;
            self.chunk_end = (c + 1) * CHUNK;
            self.rest = &nb.chunks[c][(at - nb.offsets[c * CHUNK]) as usize..];
        }
        let ahead = self.rest;
        let (list, tail) = self.rest.split_at((e - at) as usize);
        self.rest = tail;
        Some((i, at as usize, list, ahead))
    }
}

impl<'a> Iterator for LaterRun<'a> {
    type Item = (usize, usize, &'a [u32]);

    #[inline(always)]
    fn next(&mut self) -> Option<Self::Item> {
        self.next_ahead().map(|(i, at, later, _)| (i, at, later))
    }
}

/// [`LaterRun`] with each particle's `ahead` slice: `(i, at, later(i), ahead)`, where
/// `ahead` starts with `later(i)` and, for [`ListKind::Half`] lists, holds at least
/// [`LIST_PAD`] more indices of the same set (the chunk's next lists, then its padding),
/// so a pass that takes a list in blocks of `LANES` can load each block's indices whole
/// (its lanes past the list's end hold valid indices whose results it drops) instead of
/// a branch a lane. For other kinds `ahead` is `later(i)` alone.
pub struct LaterAhead<'a>(LaterRun<'a>);

impl<'a> Iterator for LaterAhead<'a> {
    type Item = (usize, usize, &'a [u32], &'a [u32]);

    #[inline(always)]
    fn next(&mut self) -> Option<Self::Item> {
        self.0.next_ahead()
    }
}

/// Query points per chunk of the search (a power of two).
pub const CHUNK: usize = 512;

/// Indices stored after the last list of each chunk of a set against itself (its last
/// query's index), so that a block of `LANES` read from any list's start stays inside
/// the chunk's storage ([`LaterAhead`]).
pub const LIST_PAD: usize = LANES;

/// Queries sharing a cell from which they search one cluster of candidates instead of the
/// cells (fewer: the cells directly).
const MIN_RUN: usize = 2;

impl NeighbourLists {
    /// The stored neighbours of particle `i`: all of them, or those `j > i` for
    /// [`ListKind::Half`].
    #[inline(always)]
    pub fn of(&self, i: usize) -> &[u32] {
        let c = i / CHUNK;
        let base = self.offsets[c * CHUNK];
        &self.chunks[c][(self.offsets[i] - base) as usize..(self.offsets[i + 1] - base) as usize]
    }

    /// Positions of [`NeighbourLists::of`]`(i)` in the flat order of the stored pairs (for
    /// arrays kept per pair, aligned with these lists).
    #[inline(always)]
    pub fn range(&self, i: usize) -> std::ops::Range<usize> {
        self.offsets[i] as usize..self.offsets[i + 1] as usize
    }

    /// Number of stored neighbours of particle `i` (for [`ListKind::Half`], those above
    /// `i` only).
    #[inline(always)]
    pub fn count(&self, i: usize) -> usize {
        (self.offsets[i + 1] - self.offsets[i]) as usize
    }

    /// What the lists hold.
    pub fn kind(&self) -> ListKind {
        self.kind
    }

    /// The neighbours `j > i` of particle `i` (the end of its ascending list), for lists of
    /// a set against itself: every pair once, from its lower end. Empty for lists against
    /// another set.
    #[inline(always)]
    pub fn later(&self, i: usize) -> &[u32] {
        match self.kind {
            ListKind::Half => self.of(i),
            ListKind::Full => {
                let all = self.of(i);
                let n = (self.later_offsets[i + 1] - self.later_offsets[i]) as usize;
                &all[all.len() - n..]
            }
            ListKind::Against => &[],
        }
    }

    /// The pairs taken once of the particles `run`, in order: `(i, at, later(i))` with `at`
    /// the start of [`NeighbourLists::later_range`]`(i)`, the lists' kind decided once for
    /// the run and, for [`ListKind::Half`], each list cut from its chunk in turn.
    ///
    /// # Panics
    /// If `run` reaches past the lists.
    #[inline(always)]
    pub fn later_run(&self, run: std::ops::Range<usize>) -> LaterRun<'_> {
        let _ = &self.offsets[run.start..=run.end];
        LaterRun {
            lists: self,
            i: run.start,
            end: run.end,
            rest: &[],
            chunk_end: run.start,
        }
    }

    /// Positions of [`NeighbourLists::later`]`(i)` in the flat order of the pairs taken once
    /// (for arrays kept per pair, one entry a pair).
    #[inline(always)]
    pub fn later_range(&self, i: usize) -> std::ops::Range<usize> {
        match self.kind {
            ListKind::Half => self.range(i),
            ListKind::Full => self.later_offsets[i] as usize..self.later_offsets[i + 1] as usize,
            ListKind::Against => 0..0,
        }
    }

    /// Number of pairs taken once (half of [`NeighbourLists::pairs`] for lists of a set
    /// against itself, 0 otherwise).
    pub fn later_pairs(&self) -> usize {
        match self.kind {
            ListKind::Half => self.stored(),
            ListKind::Full => self.later_offsets.last().map_or(0, |&t| t as usize),
            ListKind::Against => 0,
        }
    }

    /// Lists for `n` query points with no neighbours at all (e.g. no boundary).
    pub fn set_empty(&mut self, n: usize) {
        self.generation += 1;
        self.kind = ListKind::Against;
        self.offsets.clear();
        self.offsets.resize(n + 1, 0);
        self.later_offsets.clear();
        let nchunks = n.div_ceil(CHUNK);
        if self.chunks.len() < nchunks {
            self.chunks.resize_with(nchunks, Vec::new);
        }
        self.chunks.iter_mut().for_each(Vec::clear);
        self.reach.clear();
        self.reach.extend((0..nchunks).map(|c| own_reach(c, n)));
        self.closest.clear();
        self.closest.resize(nchunks, f32::INFINITY);
    }

    /// Number of chunks of `CHUNK` query points.
    #[inline]
    pub fn chunk_count(&self) -> usize {
        self.len().div_ceil(CHUNK)
    }

    /// The query points of chunk `c`.
    #[inline]
    pub fn chunk_range(&self, c: usize) -> std::ops::Range<usize> {
        chunk_span(c, self.len())
    }

    /// The smallest and largest index among chunk `c`'s queries and their neighbours
    /// (inclusive), for lists of a set against itself; for lists against another set, the
    /// chunk's own queries.
    #[inline]
    pub fn reach(&self, c: usize) -> [u32; 2] {
        self.reach[c]
    }

    /// A chunk size for [`crate::parallel::scatter_pairs`] over these lists (a set listed
    /// against itself): at least the span from any 512-query chunk's first query to the
    /// last index its queries' neighbours reach, so the pairs of a query never reach past
    /// the next scatter chunk, and otherwise as small as leaves each colour of the scatter
    /// a multiple of 4 chunks of equal size (so 2 or 4 threads share a colour evenly; 11
    /// chunks a colour left one of two threads idle for a twelfth of it). Fixed by the
    /// lists alone, so the sums do not depend on the thread count.
    pub fn scatter_chunk(&self) -> usize {
        let span = (0..self.chunk_count())
            .map(|c| self.reach[c][1] as usize + 1 - self.chunk_range(c).start)
            .max()
            .unwrap_or(1)
            .max(1);
        let n = self.len().max(1);
        // Pairs of chunks (one chunk of each colour) that fit, rounded down to a multiple
        // of 4.
        let fit = n / (2 * span);
        let pairs = if fit >= 4 { fit - fit % 4 } else { fit.max(1) };
        n.div_ceil(2 * pairs).max(span)
    }

    /// Which build the lists are: changes with every [`NeighbourLists::build`] and
    /// [`NeighbourLists::set_empty`], so per-pair data tagged with it is known to be
    /// aligned with these lists.
    pub fn generation(&self) -> u64 {
        self.generation
    }

    /// Number of query points the lists are for.
    pub fn len(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// No query points.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Number of neighbour pairs counted from both ends for lists of a set against itself
    /// (twice the stored pairs of [`ListKind::Half`]), the stored pairs otherwise.
    pub fn pairs(&self) -> usize {
        match self.kind {
            ListKind::Half => 2 * self.stored(),
            _ => self.stored(),
        }
    }

    /// Number of stored entries (the length of the flat order of [`NeighbourLists::range`]).
    pub fn stored(&self) -> usize {
        self.offsets.last().map_or(0, |&t| t as usize)
    }

    /// Bytes held by the buffers (capacity).
    pub fn heap_bytes(&self) -> usize {
        (self.offsets.capacity() + self.later_offsets.capacity()) * 4
            + self.reach.capacity() * 8
            + self.closest.capacity() * 4
            + self.scratch_bytes()
    }

    /// For each query point `queries[i]`, lists the points `grid` was last built over
    /// ([`NeighbourGrid::build`]; the search reads the grid's own cell-ordered copy of
    /// them, so rebuild the grid after moving them) within `radius`, as `kind` says: for
    /// [`ListKind::Full`] and [`ListKind::Half`] queries and points are the same set and `i`
    /// is not its own neighbour.
    ///
    /// One search pass: chunks of queries fill their own lists in parallel (and their
    /// counts), then a prefix sum gives the flat offsets. The chunk buffers are
    /// kept, so a step allocates nothing once warm. Lists of a set against itself ascend:
    /// they come out so when the points are in cell order (the grid's slots are the
    /// indices, the rows and their slots ascend), and are sorted otherwise.
    ///
    /// Returns the smallest squared distance of a listed pair (`f32::INFINITY` when there is
    /// none), which is how the step notices coincident particles at no extra pass; it does
    /// not depend on the thread count.
    pub fn build(
        &mut self,
        grid: &NeighbourGrid,
        queries: &[Vec3],
        radius: f32,
        kind: ListKind,
    ) -> f32 {
        self.generation += 1;
        self.kind = kind;
        let n = queries.len();
        assert!(n < 1 << 31, "neighbour lists index below 2^31");
        let nchunks = n.div_ceil(CHUNK);
        self.offsets.resize(n + 1, 0);
        self.offsets[0] = 0;
        if self.chunks.len() < nchunks {
            self.chunks.resize_with(nchunks, Vec::new);
        }
        self.reach.resize(nchunks, [0, 0]);
        if kind != ListKind::Full {
            self.later_offsets.clear();
        }
        self.closest.resize(nchunks, f32::INFINITY);
        let chunks = &mut self.chunks[..nchunks];
        let counts = &mut self.offsets[1..];
        let reach = &mut self.reach[..];
        let closest = &mut self.closest[..];
        let search = |c: usize, buf: &mut Vec<u32>, cnt: &mut [u32], r: &mut [u32; 2]| {
            search_one(grid, queries, radius, kind, c, buf, cnt, r)
        };
        #[cfg(feature = "parallel")]
        {
            use rayon::prelude::*;
            chunks
                .par_iter_mut()
                .zip(counts.par_chunks_mut(CHUNK))
                .zip(reach.par_iter_mut())
                .zip(closest.par_iter_mut())
                .enumerate()
                .for_each(|(c, (((buf, cnt), r), d))| *d = search(c, buf, cnt, r));
        }
        #[cfg(not(feature = "parallel"))]
        chunks
            .iter_mut()
            .zip(counts.chunks_mut(CHUNK))
            .zip(reach.iter_mut())
            .zip(closest.iter_mut())
            .enumerate()
            .for_each(|(c, (((buf, cnt), r), d))| *d = search(c, buf, cnt, r));
        self.finish()
    }

    /// The smallest squared distance of a pair that chunk `c`'s queries listed
    /// (`f32::INFINITY` for none).
    pub fn chunk_closest(&self, c: usize) -> f32 {
        self.closest[c]
    }

    /// Searches again the chunks `c` of a set listed against itself where `again[c]`,
    /// after some of `queries` moved within their cells of `grid`
    /// ([`NeighbourGrid::move_point`]); the other chunks keep their lists. Where `again`
    /// holds every chunk whose queries lie within `radius` of a moved point's old or new
    /// position, and the moved points' own chunks, the lists, their reach and the closest
    /// pair are what [`NeighbourLists::build`] would give, to the bit (each chunk's search
    /// is a function of the grid and its own queries). Returns the smallest squared
    /// distance of a listed pair, as `build`. For the rare step that moves a few
    /// coincident particles: a pass over the counts instead of a whole search.
    ///
    /// # Panics
    /// If the lists are not of a set against itself, or `queries` or `again` do not match
    /// them.
    pub fn search_again(
        &mut self,
        grid: &NeighbourGrid,
        queries: &[Vec3],
        radius: f32,
        again: &[bool],
    ) -> f32 {
        let kind = self.kind;
        assert!(
            kind != ListKind::Against,
            "lists of a set against itself only"
        );
        let n = queries.len();
        assert_eq!(n, self.len(), "the queries of the lists");
        assert_eq!(again.len(), self.chunk_count(), "a flag per chunk");
        self.generation += 1;
        // The prefix sums back to the counts (the chunks not searched keep theirs).
        for i in (1..=n).rev() {
            self.offsets[i] -= self.offsets[i - 1];
        }
        for c in (0..again.len()).filter(|&c| again[c]) {
            let span = chunk_span(c, n);
            let counts = &mut self.offsets[span.start + 1..span.end + 1];
            self.closest[c] = search_one(
                grid,
                queries,
                radius,
                kind,
                c,
                &mut self.chunks[c],
                counts,
                &mut self.reach[c],
            );
        }
        self.finish()
    }

    /// The grid and these lists (of a set against itself, built over `grid` with
    /// `radius`) after the points `moved` (indices, repeats allowed) were moved to their
    /// places in `queries`: where every one stays in its cell of the grid, the grid takes
    /// the new coordinates ([`NeighbourGrid::move_point`]) and only the chunks with a
    /// point in the cells around a moved point's cell, and the moved points' own chunks,
    /// are searched again ([`NeighbourLists::search_again`]), which gives the
    /// lists a whole build would; returns the smallest squared distance of a listed pair.
    /// `None` where a point left its cell: then the grid is partly moved and must be
    /// built again, and the lists with it. Allocates a flag per chunk (a rare step's).
    ///
    /// # Panics
    /// If the grid's cells are smaller than `radius` (a cell and its neighbours must hold
    /// every point within `radius`).
    pub fn relist_moved(
        &mut self,
        grid: &mut NeighbourGrid,
        queries: &[Vec3],
        radius: f32,
        moved: &[u32],
    ) -> Option<f32> {
        assert!(grid.cell_size() >= radius, "cells smaller than the radius");
        let mut again = vec![false; self.chunk_count()];
        let mark = |again: &mut [bool], grid: &NeighbourGrid, p: Vec3| {
            grid.for_each_candidate(p, |k| again[k as usize / CHUNK] = true);
        };
        for &m in moved {
            let m = m as usize;
            if !grid.move_point(m, queries[m]) {
                return None;
            }
            // The old place is in the same cell: the same cells around it.
            mark(&mut again, grid, queries[m]);
            again[m / CHUNK] = true;
        }
        Some(self.search_again(grid, queries, radius, &again))
    }

    /// After the chunks' searches (their counts in `offsets[1..]`): the flat offsets, and
    /// for [`ListKind::Full`] the pairs `j > i`; returns the smallest squared distance of a
    /// listed pair.
    fn finish(&mut self) -> f32 {
        let n = self.len();
        crate::parallel::prefix_sum(&mut self.offsets[..=n]);
        match self.kind {
            ListKind::Full => {
                // The pairs `j > i` of each ascending list: its end.
                let mut later = std::mem::take(&mut self.later_offsets);
                later.resize(n + 1, 0);
                later[0] = 0;
                let lists = &*self;
                crate::parallel::for_each_mut(&mut later[1..], |i, l| {
                    let list = lists.of(i);
                    *l = (list.len() - list.partition_point(|&j| (j as usize) < i)) as u32;
                });
                crate::parallel::prefix_sum(&mut later[..=n]);
                self.later_offsets = later;
            }
            ListKind::Half | ListKind::Against => {}
        }
        let nchunks = n.div_ceil(CHUNK);
        self.closest[..nchunks]
            .iter()
            .fold(f32::INFINITY, |a, &b| a.min(b))
    }

    /// Bytes held by the chunk buffers (capacity).
    pub fn scratch_bytes(&self) -> usize {
        self.chunks.iter().map(|c| c.capacity() * 4).sum()
    }
}

/// [`NeighbourLists::build`]'s search of chunk `c`: its lists into `buf`, their counts,
/// its reach; returns the smallest squared distance of a pair it listed.
#[allow(clippy::too_many_arguments)] // one chunk of the build, shared with `search_again`
fn search_one(
    grid: &NeighbourGrid,
    queries: &[Vec3],
    radius: f32,
    kind: ListKind,
    c: usize,
    buf: &mut Vec<u32>,
    counts: &mut [u32],
    reach: &mut [u32; 2],
) -> f32 {
    let n = queries.len();
    if kind == ListKind::Against && !chunk_near(grid, queries, c, n, radius) {
        // No point near the chunk's queries (the fluid away from every wall): no
        // search, a scene pays for the boundary only where the fluid is near it.
        counts.fill(0);
        *reach = own_reach(c, n);
        return f32::INFINITY;
    }
    let closest = search_chunk(grid, queries, radius, kind, c, buf, counts);
    if kind == ListKind::Against {
        // The neighbours index another set: no reach over them (as `set_empty`).
        *reach = own_reach(c, n);
    } else {
        // Each list ascends, so its ends are its smallest and largest index: the
        // chunk's reach from two entries a query instead of a pass over its pairs
        // (that pass was 3 % of a Fig. 7 step's samples).
        let sorted = grid.is_identity();
        let [mut lo, mut hi] = own_reach(c, n);
        let mut at = 0usize;
        for &count in counts.iter() {
            let list = &mut buf[at..at + count as usize];
            if !sorted {
                list.sort_unstable();
            }
            debug_assert!(list.is_sorted());
            if let (Some(&first), Some(&last)) = (list.first(), list.last()) {
                (lo, hi) = (lo.min(first), hi.max(last));
            }
            at += count as usize;
        }
        *reach = [lo, hi];
    }
    closest
}

/// The query points of chunk `c` of `n`.
fn chunk_span(c: usize, n: usize) -> std::ops::Range<usize> {
    c * CHUNK..((c + 1) * CHUNK).min(n)
}

/// Whether any point of `grid` lies in a cell within `radius` of the bounding box of chunk
/// `c`'s query points (one pass over the queries, then [`NeighbourGrid::any_in_box`]):
/// when none does, no query of the chunk has a neighbour.
fn chunk_near(grid: &NeighbourGrid, queries: &[Vec3], c: usize, n: usize, radius: f32) -> bool {
    let (lo, hi) = queries[chunk_span(c, n)]
        .iter()
        .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), &q| {
            (lo.min(q), hi.max(q))
        });
    grid.any_in_box(lo - Vec3::splat(radius), hi + Vec3::splat(radius))
}

/// Chunk `c`'s own query points of `n` as an inclusive `[lo, hi]`.
fn own_reach(c: usize, n: usize) -> [u32; 2] {
    let r = chunk_span(c, n);
    [r.start as u32, (r.end - 1) as u32]
}

/// The `LANES` entries of `buf` from `len` on, growing it by 1/8 when it is too short.
#[inline(always)]
fn block_out(buf: &mut Vec<u32>, len: usize) -> &mut [u32; LANES] {
    if buf.len() < len + LANES {
        buf.resize(len + LANES + (len + LANES) / 8, 0);
    }
    (&mut buf[len..len + LANES]).try_into().unwrap()
}

crate::wide_fn! {
    /// Lists the neighbours of the queries of chunk `c` into `buf` and their counts into
    /// `counts`; returns the smallest squared distance listed.
    ///
    /// Branch-free per block of `LANES` candidates ([`crate::simd::pack_block`]): the kept
    /// slots are packed to the front and all `LANES` written, the list advancing by the
    /// number kept (the rest is overwritten by the next block). With a disordered fluid the
    /// branches of a loop over the kept lanes were mispredicted about once a block, which
    /// made the build 2.4 times slower than on a lattice. `buf` only grows; the chunk's
    /// pairs are its first `sum(counts)` entries. The wide copy (`WIDE`) packs with AVX2.
    fn search_chunk [; const WIDE: bool] (
        grid: &NeighbourGrid,
        queries: &[Vec3],
        radius: f32,
        kind: ListKind,
        c: usize,
        buf: &mut Vec<u32>,
        counts: &mut [u32],
    ) -> f32 {
        search_body::<WIDE>(grid, queries, radius, kind, c, buf, counts)
    }
}

/// [`search_chunk`]'s loop; `WIDE` picks [`crate::simd::pack_block_avx2`] (only from
/// the wide copy of [`search_chunk`]).
#[inline(always)]
fn search_body<const WIDE: bool>(
    grid: &NeighbourGrid,
    queries: &[Vec3],
    radius: f32,
    kind: ListKind,
    c: usize,
    buf: &mut Vec<u32>,
    counts: &mut [u32],
) -> f32 {
    let start = c * CHUNK;
    let exclude_self = kind != ListKind::Against;
    let half = kind == ListKind::Half;
    let capacity = buf.capacity();
    let mut closest = [f32::INFINITY; LANES];
    debug_assert!(radius <= grid.cell_size() * 1.0001);
    let r2 = radius * radius;
    let (points, entries) = (grid.points(), grid.sorted_indices());
    let identity = grid.is_identity();
    // Queries come in cell order (the fluid is reordered by cell): the queries of one
    // cell form a run, and the run shares the rows around the cell and, with the points
    // in cell order, one cluster of candidates (those within the radius of the run's
    // bounding box), which each query of the run tests instead of the 27 cells.
    let mut cluster = crate::simd::Cluster::default();
    let mut len = 0usize;
    let mut run = 0usize;
    while run < counts.len() {
        let first = queries[start + run];
        let cell = grid.cell_coords(first);
        let (mut lo, mut hi) = (first, first);
        let mut end = run + 1;
        while end < counts.len() && grid.cell_coords(queries[start + end]) == cell {
            let q = queries[start + end];
            (lo, hi) = (lo.min(q), hi.max(q));
            end += 1;
        }
        let rows = grid.rows_around(cell);
        // One query alone tests the cells directly (a cluster would cost a second pass).
        // The cluster holds point indices (slot = index in cell order).
        let ids = (!identity).then_some(entries);
        let clustered =
            end - run >= MIN_RUN && cluster.fill::<WIDE>(points, ids, rows.as_slice(), lo, hi, r2);
        for (kq, count) in counts[run..end].iter_mut().enumerate() {
            let i = start + run + kq;
            let before = len;
            let q = queries[i];
            // The ids a query does not list: none, itself, or (`Half`) every id up to it.
            let skip = match kind {
                ListKind::Against => [u32::MAX; 2],
                ListKind::Full => [i as u32; 2],
                ListKind::Half => [0, i as u32],
            };
            if clustered {
                // `Half` over points in cell order: the cluster's ids ascend, so the
                // candidates up to the query are passed over without a test.
                let mut b = if half && identity {
                    cluster.first_above(i as u32)
                } else {
                    0
                };
                while b < cluster.len() {
                    let out = block_out(buf, len);
                    let kept = if WIDE {
                        #[cfg(target_arch = "x86_64")]
                        // SAFETY: `WIDE` is true only in the wide copy of
                        // `search_chunk`, called after `wide_available` found AVX2.
                        unsafe {
                            cluster.query_block_avx2(b, q, r2, skip, out, &mut closest)
                        }
                        #[cfg(not(target_arch = "x86_64"))]
                        unreachable!()
                    } else {
                        cluster.query_block(b, q, r2, skip, out, &mut closest)
                    } as usize;
                    len += kept;
                    b += LANES;
                }
                *count = (len - before) as u32;
                continue;
            }
            for row in rows.as_slice() {
                // `Half` over points in cell order: the slots are the indices, so the row
                // starts above the query.
                let mut k = if half && identity {
                    row.start.max(i + 1)
                } else {
                    row.start
                };
                while k < row.end {
                    let live = row.end - k;
                    // The query's own lane (LANES or more: none).
                    let mut own = LANES;
                    if exclude_self {
                        if identity {
                            own = i.wrapping_sub(k);
                        } else {
                            // Selects over all lanes (indices clamped), no branch.
                            for l in 0..LANES {
                                let e = entries[(k + l).min(entries.len() - 1)];
                                own = if l < live && e as usize == i { l } else { own };
                            }
                        }
                    }
                    let out = block_out(buf, len);
                    let kept = if WIDE {
                        #[cfg(target_arch = "x86_64")]
                        // SAFETY: `WIDE` is true only in the wide copy of
                        // `search_chunk`, called after `wide_available` found AVX2.
                        unsafe {
                            crate::simd::pack_block_avx2(
                                points,
                                k,
                                q,
                                r2,
                                live,
                                own,
                                out,
                                &mut closest,
                            )
                        }
                        #[cfg(not(target_arch = "x86_64"))]
                        unreachable!()
                    } else {
                        crate::simd::pack_block(points, k, q, r2, live, own, out, &mut closest)
                    } as usize;
                    let mut kept = kept;
                    if !identity {
                        // All lanes: the unused ones hold slot `k`, which exists.
                        for o in out.iter_mut() {
                            *o = entries[*o as usize];
                        }
                        if half {
                            // Only the ids above the query, packed to the front.
                            let mut w = 0;
                            for l in 0..kept {
                                let j = out[l];
                                out[w] = j;
                                w += (j as usize > i) as usize;
                            }
                            kept = w;
                        }
                    }
                    len += kept;
                    k += LANES;
                }
            }
            *count = (len - before) as u32;
        }
        run = end;
    }
    if kind != ListKind::Against {
        // The padding after the chunk's lists: the chunk's last query, at or above every
        // query of the chunk (so inside any scatter window of theirs).
        *block_out(buf, len) = [(start + counts.len() - 1) as u32; LIST_PAD];
    }
    if buf.capacity() > capacity {
        // Grown (by doubling) this step: keep the 1/8 of headroom the resizes asked for
        // instead, as the per-pair arrays do (`parallel::resize_with_headroom`).
        buf.shrink_to(buf.len());
    }
    closest.into_iter().fold(f32::INFINITY, f32::min)
}

impl crate::parallel::LaterPairs for NeighbourLists {
    fn len(&self) -> usize {
        NeighbourLists::len(self)
    }
    fn later_pairs(&self) -> usize {
        NeighbourLists::later_pairs(self)
    }
    #[inline(always)]
    fn later_range(&self, i: usize) -> std::ops::Range<usize> {
        NeighbourLists::later_range(self, i)
    }
    fn scatter_chunk(&self) -> usize {
        NeighbourLists::scatter_chunk(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Self-lists ascend whether or not the points are in cell order, `later(i)` is exactly
    /// the neighbours above `i`, and the pairs taken once are half of all pairs (the lists
    /// are symmetric), aligned with `later_range`.
    /// `n` points in a box of 0.5 m from a fixed LCG (`seed`), a grid of cells `r` over
    /// them, and the same points in the grid's cell order.
    fn cloud(seed: u32, n: usize, r: f32) -> (Vec<Vec3>, Vec<Vec3>, NeighbourGrid) {
        let mut s = seed;
        let mut rnd = move || {
            s = s.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (s >> 8) as f32 / (1u32 << 24) as f32
        };
        let pts: Vec<Vec3> = (0..n)
            .map(|_| Vec3::new(rnd(), rnd(), rnd()) * 0.5)
            .collect();
        let mut grid = NeighbourGrid::new(Vec3::ZERO, Vec3::splat(0.5), r);
        grid.build(&pts);
        let ordered: Vec<Vec3> = grid
            .sorted_indices()
            .iter()
            .map(|&i| pts[i as usize])
            .collect();
        (pts, ordered, grid)
    }

    #[test]
    fn self_lists_ascend_and_later_is_the_upper_half() {
        let r = 0.05;
        let (pts, ordered, mut grid) = cloud(11, 4000, r);
        for points in [&pts, &ordered] {
            grid.build(points);
            let mut lists = NeighbourLists::default();
            lists.build(&grid, points, r, ListKind::Full);
            let mut half = NeighbourLists::default();
            let closest_half = half.build(&grid, points, r, ListKind::Half);
            let mut at = 0;
            for i in 0..points.len() {
                let all = lists.of(i);
                assert!(
                    all.windows(2).all(|w| w[0] < w[1]),
                    "list {i} not ascending"
                );
                let above: Vec<u32> = all.iter().copied().filter(|&j| j as usize > i).collect();
                assert_eq!(lists.later(i), &above[..]);
                assert_eq!(lists.later_range(i), at..at + above.len());
                // Half lists: the same pairs taken once, in the same flat order, and the
                // neighbours counted on both sides.
                assert_eq!(half.of(i), &above[..], "half list {i}");
                assert_eq!(half.later(i), &above[..]);
                assert_eq!(half.later_range(i), at..at + above.len());
                assert_eq!(half.count(i), above.len(), "count {i}");
                assert_eq!(lists.count(i), all.len());
                at += above.len();
            }
            assert!(lists.pairs() > 10 * points.len());
            assert_eq!(2 * lists.later_pairs(), lists.pairs());
            assert_eq!(half.pairs(), lists.pairs());
            assert_eq!(half.later_pairs(), lists.later_pairs());
            assert_eq!(2 * half.stored(), lists.stored());
            // The same chunks for the scatter passes, and the same closest pair.
            assert_eq!(half.scatter_chunk(), lists.scatter_chunk());
            let closest_full = lists.build(&grid, points, r, ListKind::Full);
            assert_eq!(closest_half.to_bits(), closest_full.to_bits());
            let mut against = NeighbourLists::default();
            against.build(&grid, points, r, ListKind::Against);
            assert_eq!(against.later_pairs(), 0);
            assert!((0..points.len()).all(|i| against.later(i).is_empty()));
            // A run's lists are the lists of its particles, for runs that begin and end
            // inside a chunk, span several, or hold nothing.
            let n = points.len();
            for run in [
                0..n,
                0..0,
                7..7,
                1..CHUNK,
                300..CHUNK + 1,
                CHUNK - 1..3 * CHUNK + 5,
                5..n,
            ] {
                for l in [&lists, &half, &against] {
                    let got: Vec<_> = l.later_run(run.clone()).collect();
                    let want: Vec<_> = run
                        .clone()
                        .map(|i| (i, l.later_range(i).start, l.later(i)))
                        .collect();
                    assert_eq!(got, want, "run {run:?}");
                    // `ahead` begins with the list; for half lists it holds a whole block
                    // past the list's end, of indices at or above the particle's, inside
                    // its chunk's reach.
                    for (i, at, later, ahead) in l.later_run(run.clone()).ahead() {
                        assert_eq!(at, l.later_range(i).start);
                        assert_eq!(&ahead[..later.len()], later);
                        if l.kind() != ListKind::Half {
                            assert_eq!(ahead, later);
                            continue;
                        }
                        let past = &ahead[later.len()..later.len() + LIST_PAD];
                        // The reach holds the chunk's own queries, so the padding too.
                        let [_, hi] = l.reach(i / CHUNK);
                        assert!(
                            past.iter().all(|&j| j as usize >= i && j <= hi),
                            "{i}: {past:?}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    #[should_panic(expected = "out of range")]
    fn a_run_past_the_lists_panics() {
        let r = 0.05;
        let (pts, _, grid) = cloud(3, 100, r);
        let mut half = NeighbourLists::default();
        half.build(&grid, &pts, r, ListKind::Half);
        let _ = half.later_run(0..101);
    }

    #[test]
    fn wide_and_plain_searches_give_the_same_lists() {
        let r = 0.04;
        let (pts, ordered, mut grid) = cloud(7, 3000, r);
        for (points, reorder) in [(&pts, false), (&ordered, true)] {
            if reorder {
                grid.build(&ordered);
            }
            for kind in [ListKind::Full, ListKind::Half, ListKind::Against] {
                let mut plain = (Vec::new(), vec![0u32; CHUNK]);
                let c0 =
                    search_body::<false>(&grid, points, r, kind, 1, &mut plain.0, &mut plain.1);
                let mut wide = (Vec::new(), vec![0u32; CHUNK]);
                let c1 = search_chunk(&grid, points, r, kind, 1, &mut wide.0, &mut wide.1);
                let n: usize = plain.1.iter().map(|&c| c as usize).sum();
                assert!(n > CHUNK, "too few pairs to compare ({n})");
                assert_eq!(plain.1, wide.1);
                assert_eq!(plain.0[..n], wide.0[..n]);
                assert_eq!(c0.to_bits(), c1.to_bits());
            }
        }
    }
}
