//! Compact (CSR) neighbour lists, rebuilt once per step and read by every pass.

use super::NeighbourGrid;
use glam::Vec3;

/// Neighbour lists in compressed-sparse-row form, in cell order: `offsets[i]..offsets[i +
/// 1]` is particle `i`'s range in the flat pair order (per-pair arrays use it), and the
/// indices are stored per chunk of `CHUNK` (512) query points, in the buffer that chunk's
/// search filled (no second copy). Buffers are reused between steps.
#[derive(Debug, Clone, Default)]
pub struct NeighbourLists {
    offsets: Vec<u32>,
    /// The indices of chunk `c` (query points `c * CHUNK ..`), starting at flat position
    /// `offsets[c * CHUNK]`.
    chunks: Vec<Vec<u32>>,
}

/// Query points per chunk of the search (a power of two).
pub const CHUNK: usize = 512;

impl NeighbourLists {
    /// Neighbours of particle `i`.
    #[inline]
    pub fn of(&self, i: usize) -> &[u32] {
        let c = i / CHUNK;
        let base = self.offsets[c * CHUNK];
        &self.chunks[c][(self.offsets[i] - base) as usize..(self.offsets[i + 1] - base) as usize]
    }

    /// Positions of particle `i`'s neighbours in the flat pair order (for arrays kept per
    /// pair, aligned with these lists).
    #[inline]
    pub fn range(&self, i: usize) -> std::ops::Range<usize> {
        self.offsets[i] as usize..self.offsets[i + 1] as usize
    }

    /// Number of neighbours of particle `i`.
    #[inline]
    pub fn count(&self, i: usize) -> usize {
        (self.offsets[i + 1] - self.offsets[i]) as usize
    }

    /// Lists for `n` query points with no neighbours at all (e.g. no boundary).
    pub fn set_empty(&mut self, n: usize) {
        self.offsets.clear();
        self.offsets.resize(n + 1, 0);
        let nchunks = n.div_ceil(CHUNK);
        if self.chunks.len() < nchunks {
            self.chunks.resize_with(nchunks, Vec::new);
        }
        self.chunks.iter_mut().for_each(Vec::clear);
    }

    /// Number of query points the lists are for.
    pub fn len(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// No query points.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Total number of stored pairs.
    pub fn pairs(&self) -> usize {
        self.offsets.last().map_or(0, |&t| t as usize)
    }

    /// Bytes held by the buffers (capacity).
    pub fn heap_bytes(&self) -> usize {
        self.offsets.capacity() * 4 + self.scratch_bytes()
    }

    /// For each query point `queries[i]`, lists the points `grid` was last built over
    /// ([`NeighbourGrid::build`]; the search reads the grid's own cell-ordered copy of
    /// them, so rebuild the grid after moving them) within `radius`. With `exclude_self`,
    /// queries and points are the same set and `i` is not its own neighbour.
    ///
    /// One search pass: chunks of queries fill their own lists in parallel (and their
    /// counts), then a prefix sum gives the flat offsets. The chunk buffers are kept, so a
    /// step allocates nothing once warm.
    ///
    /// Returns the smallest squared distance of a listed pair (`f32::INFINITY` when there is
    /// none), which is how the step notices coincident particles at no extra pass; it does
    /// not depend on the thread count.
    pub fn build(
        &mut self,
        grid: &NeighbourGrid,
        queries: &[Vec3],
        radius: f32,
        exclude_self: bool,
    ) -> f32 {
        let n = queries.len();
        let nchunks = n.div_ceil(CHUNK);
        self.offsets.resize(n + 1, 0);
        self.offsets[0] = 0;
        if self.chunks.len() < nchunks {
            self.chunks.resize_with(nchunks, Vec::new);
        }
        let search = |c: usize, buf: &mut Vec<u32>, counts: &mut [u32]| {
            search_chunk(grid, queries, radius, exclude_self, c, buf, counts)
        };
        let closest = {
            let chunks = &mut self.chunks[..nchunks];
            let counts = &mut self.offsets[1..];
            #[cfg(feature = "parallel")]
            {
                use rayon::prelude::*;
                chunks
                    .par_iter_mut()
                    .zip(counts.par_chunks_mut(CHUNK))
                    .enumerate()
                    .map(|(c, (buf, cnt))| search(c, buf, cnt))
                    .reduce(|| f32::INFINITY, f32::min)
            }
            #[cfg(not(feature = "parallel"))]
            chunks
                .iter_mut()
                .zip(counts.chunks_mut(CHUNK))
                .enumerate()
                .map(|(c, (buf, cnt))| search(c, buf, cnt))
                .fold(f32::INFINITY, f32::min)
        };
        for i in 1..=n {
            self.offsets[i] += self.offsets[i - 1];
        }
        closest
    }

    /// Bytes held by the chunk buffers (capacity).
    pub fn scratch_bytes(&self) -> usize {
        self.chunks.iter().map(|c| c.capacity() * 4).sum()
    }
}

crate::wide_fn! {
/// Lists the neighbours of the queries of chunk `c` into `buf` and their counts into
/// `counts`; returns the smallest squared distance listed.
fn search_chunk(
    grid: &NeighbourGrid,
    queries: &[Vec3],
    radius: f32,
    exclude_self: bool,
    c: usize,
    buf: &mut Vec<u32>,
    counts: &mut [u32],
) -> f32 {
    buf.clear();
    let capacity = buf.capacity();
    let start = c * CHUNK;
    let mut closest = f32::INFINITY;
    debug_assert!(radius <= grid.cell_size() * 1.0001);
    let r2 = radius * radius;
    let (points, entries) = (grid.points(), grid.sorted_indices());
    // Queries come in cell order (the fluid is reordered by cell), so the rows around a
    // cell are looked up once for all its queries.
    let mut cell = [u32::MAX; 3];
    let mut rows = grid.rows_around([0; 3]);
    for (k, count) in counts.iter_mut().enumerate() {
        let i = start + k;
        let before = buf.len();
        let q = queries[i];
        let c = grid.cell_coords(q);
        if c != cell {
            cell = c;
            rows = grid.rows_around(c);
        }
        for row in rows.iter() {
            points.for_each_within(row, q, r2, |slot, d2| {
                let j = entries[slot];
                if !(exclude_self && j as usize == i) {
                    buf.push(j);
                    closest = closest.min(d2);
                }
            });
        }
        *count = (buf.len() - before) as u32;
    }
    if buf.capacity() > capacity {
        // Grown by doubling this step: keep 1/8 of headroom instead (as the per-pair
        // arrays do, `parallel::resize_with_headroom`), so the slack stays small and
        // a later step reallocates only if its chunk grows by more than that.
        buf.shrink_to(buf.len() + buf.len() / 8);
    }
    closest
}
}
