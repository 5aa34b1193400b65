//! Stage 1, the neighbour grid: a uniform grid of cell size = support radius, built by a
//! counting sort, compact neighbour lists, and the periodic reordering of particles by cell.
//!
//! Cells are addressed by clamped integer coordinates, so particles outside the grid's
//! domain land in the border cells and are still found (clamping is 1-Lipschitz on cell
//! indices, so two particles closer than one cell stay in adjacent cells). Such particles
//! cost extra distance tests but are never missed.

mod coincident;
mod lists;
mod reorder;

pub use coincident::{COINCIDENT_FRACTION, SEPARATION_FRACTION, direction_of, separate_coincident};
pub use lists::{LIST_PAD, LaterAhead, LaterRun, ListKind, NeighbourLists};
pub use reorder::{Permutation, permute};

pub use crate::simd::SoaPoints;

use glam::Vec3;

/// A uniform grid over an axis-aligned domain, with particle indices sorted by cell.
#[derive(Debug, Clone, Default)]
pub struct NeighbourGrid {
    /// The corner of the domain: cells lie on the lattice of `origin` and `cell_size`.
    origin: Vec3,
    cell_size: f32,
    inv_cell: f32,
    /// Cells per axis of the part of the lattice the grid holds.
    dims: [u32; 3],
    /// Cells per axis of the whole domain.
    full: [u32; 3],
    /// The lattice cell of the grid's first cell ([`NeighbourGrid::build_fitted`]; zero
    /// for a grid over the whole domain).
    offset: [u32; 3],
    /// `cell_start[c]..cell_start[c + 1]` is the range of `entries` in cell `c`.
    cell_start: Vec<u32>,
    /// Particle indices sorted by cell (stable: ties keep index order).
    entries: Vec<u32>,
    cell_of: Vec<u32>,
    /// The built points' coordinates in slot order (`sorted[k]` is the point
    /// `entries[k]`), for the wide candidate filter.
    sorted: SoaPoints,
    /// `entries[k] == k` for every slot: the points were already in cell order when the
    /// grid was built, or were put in it since ([`NeighbourGrid::mark_reordered`]).
    identity: bool,
}

impl NeighbourGrid {
    /// Number of cells a grid over `[min, max]` with `cell_size` would have, computed
    /// without allocating (for budget checks). Saturates instead of overflowing.
    pub fn cell_count(min: Vec3, max: Vec3, cell_size: f32) -> u64 {
        let ext = (max - min) / cell_size;
        let d = |e: f32| (e.max(0.0).ceil() as u64).max(1);
        d(ext.x).saturating_mul(d(ext.y)).saturating_mul(d(ext.z))
    }

    /// Cells per axis of the lattice over `[min, max]` (at least one).
    fn lattice_dims(min: Vec3, max: Vec3, cell_size: f32) -> [u32; 3] {
        let ext = (max - min) / cell_size;
        let d = |e: f32| (e.max(0.0).ceil() as u32).max(1);
        [d(ext.x), d(ext.y), d(ext.z)]
    }

    /// A grid covering `[min, max]` with cubic cells of `cell_size`.
    pub fn new(min: Vec3, max: Vec3, cell_size: f32) -> Self {
        assert!(cell_size > 0.0 && cell_size.is_finite());
        let dims = Self::lattice_dims(min, max, cell_size);
        let cells = dims[0] as usize * dims[1] as usize * dims[2] as usize;
        Self {
            origin: min,
            cell_size,
            inv_cell: 1.0 / cell_size,
            dims,
            full: dims,
            offset: [0; 3],
            cell_start: vec![0; cells + 1],
            entries: Vec::new(),
            cell_of: Vec::new(),
            sorted: SoaPoints::default(),
            identity: true,
        }
    }

    /// A grid over `[min, max]` like [`NeighbourGrid::new`], for
    /// [`NeighbourGrid::build_fitted`] only: it holds no cell table until built, and then
    /// one for the cells its points span.
    pub fn fitted(min: Vec3, max: Vec3, cell_size: f32) -> Self {
        let mut g = Self::new(min, min, cell_size);
        g.full = Self::lattice_dims(min, max, cell_size);
        g.cell_start = Vec::new();
        g
    }

    /// A grid with `cell_size` cells over the bounds of `points` (padded by one cell), built
    /// over them: ready for [`NeighbourGrid::for_each_within`] on `points`.
    pub fn over(points: &[Vec3], cell_size: f32) -> Self {
        let (lo, hi) = points
            .iter()
            .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(a, b), p| {
                (a.min(*p), b.max(*p))
            });
        let (lo, hi) = if points.is_empty() {
            (Vec3::ZERO, Vec3::ZERO)
        } else {
            (lo, hi)
        };
        let pad = Vec3::splat(cell_size);
        let mut g = Self::new(lo - pad, hi + pad, cell_size);
        g.build(points);
        g
    }

    /// Cells per axis.
    pub fn dims(&self) -> [u32; 3] {
        self.dims
    }

    /// Edge length of a cell.
    pub fn cell_size(&self) -> f32 {
        self.cell_size
    }

    /// Clamped integer cell coordinates of `p`.
    #[inline(always)]
    pub fn cell_coords(&self, p: Vec3) -> [u32; 3] {
        let c = self.lattice_coords(p);
        let f = |a: usize| c[a].saturating_sub(self.offset[a]).min(self.dims[a] - 1);
        [f(0), f(1), f(2)]
    }

    /// The domain's cell of `p`, clamped into the domain.
    #[inline(always)]
    fn lattice_coords(&self, p: Vec3) -> [u32; 3] {
        let c = (p - self.origin) * self.inv_cell;
        let f = |v: f32, n: u32| {
            // Clamped to 0 first, truncation is the floor (and needs no `floorf` call on
            // the x86-64 baseline); `max` maps NaN to 0. Values are clamped into the grid.
            (v.max(0.0) as u32).min(n - 1)
        };
        [
            f(c.x, self.full[0]),
            f(c.y, self.full[1]),
            f(c.z, self.full[2]),
        ]
    }

    /// Like [`NeighbourGrid::build`], over only the cells of the domain between the
    /// lowest and the highest cell `positions` occupy: every point keeps its cell of the
    /// domain's lattice (so the neighbour sets and the cell order are those of the whole
    /// grid), but the passes over the cells cost what the points span, not the domain
    /// (a fluid that fills a fifth of its container pays for a fifth of the cells).
    /// Queries must then lie in that span or next to it (points outside are clamped into
    /// its border cells, which count as reaching to infinity). Allocates only when the
    /// span holds more cells than any span before.
    pub fn build_fitted(&mut self, positions: &[Vec3]) {
        if self.full.contains(&0) {
            return self.build(positions);
        }
        // The cells of the lowest and the highest coordinates: the lattice coordinates
        // are monotone in each coordinate (a subtraction, a positive factor, a
        // saturating conversion and a clamp), so these are the lowest and highest cells
        // of all points, to the bit, from a pass of compares instead of a conversion per
        // point (9 ns a point at 150k on a Zen 1). NaN has no place in the order and
        // lies in lattice cell 0 ([`NeighbourGrid::lattice_coords`]): an axis with a NaN
        // starts at 0.
        let (mut lo_p, mut hi_p) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
        let mut nan = [false; 3];
        for p in positions {
            for (a, v) in p.to_array().into_iter().enumerate() {
                lo_p[a] = lo_p[a].min(v);
                hi_p[a] = hi_p[a].max(v);
                nan[a] |= v.is_nan();
            }
        }
        let mut lo = self.lattice_coords(Vec3::from_array(lo_p));
        let hi = self.lattice_coords(Vec3::from_array(hi_p));
        for a in 0..3 {
            if nan[a] || positions.is_empty() {
                lo[a] = 0;
            }
        }
        for a in 0..3 {
            self.offset[a] = lo[a];
            self.dims[a] = hi[a].max(lo[a]) - lo[a] + 1;
        }
        let cells = self.dims.iter().map(|&d| d as usize).product::<usize>();
        self.cell_start.resize(cells + 1, 0);
        self.build(positions);
    }

    #[inline(always)]
    fn linear(&self, c: [u32; 3]) -> usize {
        (c[0] as usize)
            + self.dims[0] as usize * (c[1] as usize + self.dims[1] as usize * c[2] as usize)
    }

    /// Bins `positions` by a stable counting sort. No allocation once the buffers have
    /// grown to the particle count.
    pub fn build(&mut self, positions: &[Vec3]) {
        let n = positions.len();
        self.cell_of.resize(n, 0);
        {
            let mut cell_of = std::mem::take(&mut self.cell_of);
            let this = &*self;
            crate::parallel::for_each_mut(&mut cell_of, |i, c| {
                *c = this.linear(this.cell_coords(positions[i])) as u32;
            });
            self.cell_of = cell_of;
        }
        let cs = &mut self.cell_start;
        cs.fill(0);
        // Counted and scattered a run of consecutive points in one cell at a time: the
        // points come in cell order (reordered every few steps), and a count per point
        // was a chain of dependent increments of the same entry.
        let cell_of = &self.cell_of[..];
        let run_end = |k: usize| {
            let c = cell_of[k];
            k + 1 + cell_of[k + 1..].iter().take_while(|&&d| d == c).count()
        };
        let mut k = 0;
        while k < n {
            let e = run_end(k);
            cs[cell_of[k] as usize + 1] += (e - k) as u32;
            k = e;
        }
        crate::parallel::prefix_sum(cs);
        self.entries.resize(n, 0);
        // Scatter in index order (stable), using cell_start[c] as the cursor of cell c.
        let mut identity = true;
        let mut k = 0;
        while k < n {
            let e = run_end(k);
            let c = cell_of[k] as usize;
            let slot = cs[c] as usize;
            for (entry, i) in self.entries[slot..slot + (e - k)].iter_mut().zip(k..e) {
                *entry = i as u32;
            }
            identity &= slot == k;
            cs[c] += (e - k) as u32;
            k = e;
        }
        self.identity = identity;
        // Now cs[c] == original cell_start[c + 1]; shift back.
        let last = cs.len() - 1;
        cs.copy_within(..last, 1);
        cs[0] = 0;
        self.sorted.resize(n);
        let SoaPoints { x, y, z } = &mut self.sorted;
        let entries = &self.entries;
        crate::parallel::for_each_mut(&mut x[..n], |k, v| *v = positions[entries[k] as usize].x);
        crate::parallel::for_each_mut(&mut y[..n], |k, v| *v = positions[entries[k] as usize].y);
        crate::parallel::for_each_mut(&mut z[..n], |k, v| *v = positions[entries[k] as usize].z);
    }

    /// Bytes held by the cell table and the per-particle arrays (capacity).
    pub fn heap_bytes(&self) -> usize {
        (self.cell_start.capacity() + self.entries.capacity() + self.cell_of.capacity()) * 4
            + self.sorted.heap_bytes()
    }

    /// Particle indices in cell order: `sorted_indices()[k]` is the particle in slot `k`.
    pub fn sorted_indices(&self) -> &[u32] {
        &self.entries
    }

    /// Declares that the particle arrays were permuted into cell order (slot `k` now holds
    /// particle `k`), so entries become the identity without rebuilding.
    pub fn mark_reordered(&mut self) {
        crate::parallel::for_each_mut(&mut self.entries, |k, e| *e = k as u32);
        self.identity = true;
    }

    /// The slot of point `index` of the last build (`None` past its points).
    fn slot_of(&self, index: usize) -> Option<usize> {
        let c = *self.cell_of.get(index)? as usize;
        if self.identity {
            return Some(index);
        }
        let cell = self.cell_start[c] as usize..self.cell_start[c + 1] as usize;
        let k = self.entries[cell.clone()]
            .iter()
            .position(|&e| e as usize == index)?;
        Some(cell.start + k)
    }

    /// Where the grid has point `index` of the last build (moved by
    /// [`NeighbourGrid::move_point`] since, if it was).
    ///
    /// # Panics
    /// If `index` is not a point of the last build.
    pub fn point(&self, index: usize) -> Vec3 {
        let k = self.slot_of(index).expect("a point of the last build");
        self.sorted.at(k)
    }

    /// Moves point `index` of the last build to `p` where `p` lies in the same cell of
    /// the domain's lattice as the point did: the grid is then what building it again
    /// over the moved points would give (the same cells, order and span; the point's
    /// coordinates updated), and `true` is returned. Elsewhere nothing changes and `false`
    /// says the grid must be built again.
    pub fn move_point(&mut self, index: usize, p: Vec3) -> bool {
        let Some(slot) = self.slot_of(index) else {
            return false;
        };
        let old = self.sorted.at(slot);
        if !p.is_finite() || self.lattice_coords(p) != self.lattice_coords(old) {
            return false;
        }
        let SoaPoints { x, y, z } = &mut self.sorted;
        (x[slot], y[slot], z[slot]) = (p.x, p.y, p.z);
        true
    }

    /// Whether slot `k` holds point `k` for every `k` (points in cell order).
    #[inline]
    pub fn is_identity(&self) -> bool {
        self.identity
    }

    /// Calls `f(j)` for every particle index `j` in the 27 cells around `p` (a superset
    /// of the particles within one cell size of `p`).
    #[inline]
    pub fn for_each_candidate(&self, p: Vec3, mut f: impl FnMut(u32)) {
        let c = self.cell_coords(p);
        let x0 = c[0].saturating_sub(1);
        let x1 = (c[0] + 1).min(self.dims[0] - 1);
        let y0 = c[1].saturating_sub(1);
        let y1 = (c[1] + 1).min(self.dims[1] - 1);
        let z0 = c[2].saturating_sub(1);
        let z1 = (c[2] + 1).min(self.dims[2] - 1);
        for z in z0..=z1 {
            for y in y0..=y1 {
                // Cells x0..=x1 of one row are contiguous in the sorted entries.
                let a = self.cell_start[self.linear([x0, y, z])] as usize;
                let b = self.cell_start[self.linear([x1, y, z]) + 1] as usize;
                for &j in &self.entries[a..b] {
                    f(j);
                }
            }
        }
    }

    /// Calls `f(j)` for every particle in the `(2 reach + 1)^3` cells around `p` (a
    /// superset of the particles within `reach` cell sizes of `p`).
    #[inline]
    pub fn for_each_candidate_reach(&self, p: Vec3, reach: u32, mut f: impl FnMut(u32)) {
        self.for_each_slot_row(p, reach, |slots| {
            for &j in &self.entries[slots] {
                f(j);
            }
        });
    }

    /// Calls `f(slots)` for each row of the `(2 reach + 1)^3` cells around `p`: `slots` is
    /// a range of [`NeighbourGrid::sorted_indices`] (the cells of one row are contiguous
    /// there), so arrays kept in cell order can be read straight through.
    #[inline]
    pub fn for_each_slot_row(
        &self,
        p: Vec3,
        reach: u32,
        mut f: impl FnMut(std::ops::Range<usize>),
    ) {
        let block = self.block(p, reach);
        for z in block.z0..=block.z1 {
            for y in block.y0..=block.y1 {
                let r = self.row(&block, y, z);
                if !r.is_empty() {
                    f(r);
                }
            }
        }
    }

    /// The part of each row of cells that the ball of `radius` around `p` touches, as
    /// ranges of [`NeighbourGrid::sorted_indices`]: rows whose cells all lie farther than
    /// `radius` are skipped and each row is cut to the cells the ball spans, so the
    /// candidates hug the ball instead of the cube of cells around it. The border cells
    /// hold the clamped points outside the domain, so they count as reaching to infinity.
    /// Any radius works; the work grows with `(radius / cell size)^3`. (An iterator, not a
    /// callback, so the caller's loop keeps its sums in registers.)
    #[inline]
    pub fn ball_rows(&self, p: Vec3, radius: f32) -> BallRows<'_> {
        let lo = self.cell_coords(p - Vec3::splat(radius));
        let hi = self.cell_coords(p + Vec3::splat(radius));
        let inv2 = self.inv_cell * self.inv_cell;
        BallRows {
            grid: self,
            local: (p - self.origin) * self.inv_cell,
            r2: radius * radius * inv2,
            y_lo: lo[1],
            y_hi: hi[1],
            z_hi: hi[2],
            y: lo[1],
            z: lo[2],
            left_z: f32::NAN,
        }
    }

    /// Like [`NeighbourGrid::for_each_within`] for a radius of up to `reach` cell sizes:
    /// visits the `(2 reach + 1)^3` cells around `p`. A grid with cells of `radius / k` and
    /// `reach = k` tests fewer candidates than one with cells of `radius` (27 cells of
    /// `radius^3` against `(2k + 1)^3` cells of `(radius / k)^3`).
    #[inline]
    pub fn for_each_within_reach(
        &self,
        positions: &[Vec3],
        p: Vec3,
        radius: f32,
        reach: u32,
        mut f: impl FnMut(u32, Vec3, f32),
    ) {
        debug_assert!(radius <= self.cell_size * reach as f32 * 1.0001);
        let r2 = radius * radius;
        self.for_each_candidate_reach(p, reach, |j| {
            let x = p - positions[j as usize];
            let d2 = x.length_squared();
            if d2 < r2 {
                f(j, x, d2);
            }
        });
    }

    /// Calls `f(j, x_p - x_j, |x_p - x_j|^2)` for every particle `j` with
    /// `|p - positions[j]| < radius` (radius at most the cell size).
    #[inline]
    pub fn for_each_within(
        &self,
        positions: &[Vec3],
        p: Vec3,
        radius: f32,
        mut f: impl FnMut(u32, Vec3, f32),
    ) {
        debug_assert!(radius <= self.cell_size * 1.0001);
        let r2 = radius * radius;
        self.for_each_candidate(p, |j| {
            let x = p - positions[j as usize];
            let d2 = x.length_squared();
            if d2 < r2 {
                f(j, x, d2);
            }
        });
    }
}

/// The block of cells `reach` cells around a point: see [`NeighbourGrid::block`].
#[derive(Debug, Clone, Copy)]
pub struct CellBlock {
    x0: u32,
    x1: u32,
    /// First row (y).
    pub y0: u32,
    /// Last row (y).
    pub y1: u32,
    /// First slab (z).
    pub z0: u32,
    /// Last slab (z).
    pub z1: u32,
}

impl NeighbourGrid {
    /// The `(2 reach + 1)^3` cells around `p`, to walk row by row with
    /// [`NeighbourGrid::row`] (for `y in b.y0..=b.y1`, `z in b.z0..=b.z1`) in loops the
    /// caller writes out (so they stay inside a `wide_fn!` body).
    #[inline(always)]
    pub fn block(&self, p: Vec3, reach: u32) -> CellBlock {
        self.block_of_cell(self.cell_coords(p), reach)
    }

    /// The cells that overlap the box `[lo, hi]` (clamped into the grid), to walk row by
    /// row as [`NeighbourGrid::block`].
    #[inline(always)]
    pub fn box_block(&self, lo: Vec3, hi: Vec3) -> CellBlock {
        let (a, b) = (self.cell_coords(lo), self.cell_coords(hi));
        CellBlock {
            x0: a[0],
            x1: b[0],
            y0: a[1],
            y1: b[1],
            z0: a[2],
            z1: b[2],
        }
    }

    /// Whether any point the grid was built over lies in a cell that overlaps the box
    /// `[lo, hi]` (clamped into the grid, so the border cells' points outside the domain
    /// count as in them): one look at each row of the box's cells, stopping at the first
    /// that holds a point.
    pub fn any_in_box(&self, lo: Vec3, hi: Vec3) -> bool {
        let block = self.box_block(lo, hi);
        (block.z0..=block.z1)
            .any(|z| (block.y0..=block.y1).any(|y| !self.row(&block, y, z).is_empty()))
    }

    /// [`NeighbourGrid::block`] around the cell with coordinates `c`.
    #[inline(always)]
    fn block_of_cell(&self, c: [u32; 3], reach: u32) -> CellBlock {
        let lo = |a: usize| c[a].saturating_sub(reach);
        let hi = |a: usize| (c[a] + reach).min(self.dims[a] - 1);
        CellBlock {
            x0: lo(0),
            x1: hi(0),
            y0: lo(1),
            y1: hi(1),
            z0: lo(2),
            z1: hi(2),
        }
    }

    /// The slots of row `(y, z)` of `block` (a range of [`NeighbourGrid::sorted_indices`]
    /// and of [`NeighbourGrid::points`]).
    #[inline(always)]
    pub fn row(&self, block: &CellBlock, y: u32, z: u32) -> std::ops::Range<usize> {
        let a = self.cell_start[self.linear([block.x0, y, z])] as usize;
        let b = self.cell_start[self.linear([block.x1, y, z]) + 1] as usize;
        a..b
    }

    /// The coordinates of the points the grid was last built over, in slot order
    /// (`points().x[k]` belongs to point `sorted_indices()[k]`).
    pub fn points(&self) -> &SoaPoints {
        &self.sorted
    }

    /// The (up to) nine rows of the 27 cells around cell `c` (from
    /// [`NeighbourGrid::cell_coords`]), as slot ranges, empty rows left out: the candidates
    /// of every point in cell `c` within one cell size. Points in the same cell share them,
    /// so a search over cell-ordered queries computes them once per cell.
    #[inline(always)]
    pub fn rows_around(&self, c: [u32; 3]) -> CellRows<9> {
        self.block_rows(&self.block_of_cell(c, 1))
    }

    /// The non-empty rows of `block`, as slot ranges in z then y order.
    ///
    /// # Panics
    /// If more than `N` rows are not empty.
    #[inline(always)]
    pub fn block_rows<const N: usize>(&self, block: &CellBlock) -> CellRows<N> {
        let mut rows = CellRows {
            rows: std::array::from_fn(|_| 0..0),
            len: 0,
        };
        for z in block.z0..=block.z1 {
            for y in block.y0..=block.y1 {
                let r = self.row(block, y, z);
                if !r.is_empty() {
                    rows.rows[rows.len] = r;
                    rows.len += 1;
                }
            }
        }
        rows
    }
}

/// Slot ranges of the non-empty rows of a block of cells (at most `N`): see
/// [`NeighbourGrid::block_rows`].
#[derive(Debug, Clone)]
pub struct CellRows<const N: usize> {
    rows: [std::ops::Range<usize>; N],
    len: usize,
}

impl<const N: usize> CellRows<N> {
    /// The rows, in z then y order.
    #[inline(always)]
    pub fn as_slice(&self) -> &[std::ops::Range<usize>] {
        &self.rows[..self.len]
    }
}

/// Rows of cells within a ball: see [`NeighbourGrid::ball_rows`].
pub struct BallRows<'a> {
    grid: &'a NeighbourGrid,
    /// The ball's centre in cell units of the domain's lattice.
    local: Vec3,
    /// Squared radius in cell units.
    r2: f32,
    y_lo: u32,
    y_hi: u32,
    z_hi: u32,
    y: u32,
    z: u32,
    /// `r2` less the squared gap to slab `z` (NaN: not computed yet).
    left_z: f32,
}

/// Gap (in cells) from `v` to the slab of cell `k` of `n` along one axis, the border
/// slabs being open-ended.
#[inline]
fn slab_gap(v: f32, k: u32, n: u32) -> f32 {
    let below = if k == 0 { f32::NEG_INFINITY } else { k as f32 };
    let above = if k + 1 == n {
        f32::INFINITY
    } else {
        (k + 1) as f32
    };
    (below - v).max(v - above).max(0.0)
}

impl Iterator for BallRows<'_> {
    type Item = std::ops::Range<usize>;

    // Always inlined: called once per row from the hot loops, it cost more than the
    // loop over the row's points of eq. 9 when it was a call.
    #[inline(always)]
    fn next(&mut self) -> Option<Self::Item> {
        let g = self.grid;
        loop {
            if self.z > self.z_hi {
                return None;
            }
            if self.left_z.is_nan() {
                let gz = slab_gap(self.local.z, self.z + g.offset[2], g.full[2]);
                self.left_z = self.r2 - gz * gz;
            }
            if self.y > self.y_hi || self.left_z <= 0.0 {
                self.z += 1;
                self.y = self.y_lo;
                self.left_z = f32::NAN;
                continue;
            }
            let y = self.y;
            self.y += 1;
            let gy = slab_gap(self.local.y, y + g.offset[1], g.full[1]);
            let left = self.left_z - gy * gy;
            if left <= 0.0 {
                continue;
            }
            let half = left.sqrt();
            // The lattice's cells, then the grid's (the same for a grid over the domain).
            let span = |v: f32| {
                ((v.max(0.0) as u32).min(g.full[0] - 1))
                    .saturating_sub(g.offset[0])
                    .min(g.dims[0] - 1)
            };
            let x0 = span(self.local.x - half);
            let x1 = span(self.local.x + half);
            let a = g.cell_start[g.linear([x0, y, self.z])] as usize;
            let b = g.cell_start[g.linear([x1, y, self.z]) + 1] as usize;
            if a < b {
                return Some(a..b);
            }
        }
    }
}

#[cfg(test)]
mod tests;
