//! Compact (CSR) neighbour lists, rebuilt once per step and read by every pass.

use super::NeighbourGrid;
use crate::simd::LANES;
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

/// Lists the neighbours of the queries of chunk `c` into `buf` and their counts into
/// `counts`; returns the smallest squared distance listed.
///
/// Branch-free per block of `LANES` candidates ([`crate::simd::pack_block`]): the kept
/// slots are packed to the front and all `LANES` written, the list advancing by the
/// number kept (the rest is overwritten by the next block). With a disordered fluid the
/// branches of a loop over the kept lanes were mispredicted about once a block, which made
/// the build 2.4 times slower than on a lattice. `buf` only grows; the chunk's pairs are
/// its first `sum(counts)` entries.
fn search_chunk(
    grid: &NeighbourGrid,
    queries: &[Vec3],
    radius: f32,
    exclude_self: bool,
    c: usize,
    buf: &mut Vec<u32>,
    counts: &mut [u32],
) -> f32 {
    #[cfg(target_arch = "x86_64")]
    if crate::simd::wide_available() {
        // SAFETY: `search_chunk_avx2` only enables AVX2, BMI1 and POPCNT, which
        // `wide_available` has checked this CPU supports.
        return unsafe { search_chunk_avx2(grid, queries, radius, exclude_self, c, buf, counts) };
    }
    search_body::<false>(grid, queries, radius, exclude_self, c, buf, counts)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,bmi1,popcnt")]
fn search_chunk_avx2(
    grid: &NeighbourGrid,
    queries: &[Vec3],
    radius: f32,
    exclude_self: bool,
    c: usize,
    buf: &mut Vec<u32>,
    counts: &mut [u32],
) -> f32 {
    search_body::<true>(grid, queries, radius, exclude_self, c, buf, counts)
}

/// [`search_chunk`]'s loop; `WIDE` picks [`crate::simd::pack_block_avx2`] (only from
/// [`search_chunk_avx2`]).
#[inline(always)]
fn search_body<const WIDE: bool>(
    grid: &NeighbourGrid,
    queries: &[Vec3],
    radius: f32,
    exclude_self: bool,
    c: usize,
    buf: &mut Vec<u32>,
    counts: &mut [u32],
) -> f32 {
    let start = c * CHUNK;
    let capacity = buf.capacity();
    let mut closest = [f32::INFINITY; LANES];
    debug_assert!(radius <= grid.cell_size() * 1.0001);
    let r2 = radius * radius;
    let (points, entries) = (grid.points(), grid.sorted_indices());
    let identity = grid.is_identity();
    // Queries come in cell order (the fluid is reordered by cell), so the rows around a
    // cell are looked up once for all its queries.
    let mut cell = [u32::MAX; 3];
    let mut rows = grid.rows_around([0; 3]);
    let mut len = 0usize;
    for (k, count) in counts.iter_mut().enumerate() {
        let i = start + k;
        let before = len;
        let q = queries[i];
        let cq = grid.cell_coords(q);
        if cq != cell {
            cell = cq;
            rows = grid.rows_around(cq);
        }
        for row in rows.iter() {
            let mut k = row.start;
            while k < row.end {
                let live = row.end - k;
                // The query's own lane (LANES or more: none).
                let mut own = LANES;
                if exclude_self {
                    if identity {
                        own = i.wrapping_sub(k);
                    } else {
                        for (l, &e) in entries[k..k + live.min(LANES)].iter().enumerate() {
                            own = if e as usize == i { l } else { own };
                        }
                    }
                }
                if buf.len() < len + LANES {
                    buf.resize(len + LANES + (len + LANES) / 8, 0);
                }
                let out: &mut [u32; LANES] = (&mut buf[len..len + LANES]).try_into().unwrap();
                let kept = if WIDE {
                    #[cfg(target_arch = "x86_64")]
                    // SAFETY: `WIDE` is true only in `search_chunk_avx2`, called after
                    // `wide_available` found AVX2.
                    unsafe {
                        crate::simd::pack_block_avx2(points, k, q, r2, live, own, out, &mut closest)
                    }
                    #[cfg(not(target_arch = "x86_64"))]
                    unreachable!()
                } else {
                    crate::simd::pack_block(points, k, q, r2, live, own, out, &mut closest)
                } as usize;
                if !identity {
                    for o in &mut out[..kept] {
                        *o = entries[*o as usize];
                    }
                }
                len += kept;
                k += LANES;
            }
        }
        *count = (len - before) as u32;
    }
    if buf.capacity() > capacity {
        // Grown (by doubling) this step: keep the 1/8 of headroom the resizes asked for
        // instead, as the per-pair arrays do (`parallel::resize_with_headroom`).
        buf.shrink_to(buf.len());
    }
    closest.into_iter().fold(f32::INFINITY, f32::min)
}
