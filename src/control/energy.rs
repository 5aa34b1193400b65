//! Control energy (§1.4.1, eq. 5-15): the accelerations control particles apply to the
//! fluid. Pure functions over slices; the systems in `crate::systems` call only the terms a
//! scene enables.
//!
//! Conventions (the paper leaves them open):
//! - One control radius `H` for every term (the paper writes `h` in eq. 5, 6, 13 and `H`
//!   in eq. 7, 9). Kernel sums use the normalised kernel `W~(r) = W(r, H) / W(0, H)`, 1 at
//!   the control particle and 0 at `H`, so the weights `w_a` (m/s^2) and `w_v`, `eta`
//!   (1/s) are plain accelerations and rates, independent of `H`.
//! - Every term is an acceleration added to the fluid particle.

use crate::control::spec::Spring;
use crate::grid::NeighbourGrid;
use crate::kernel::{Lanes, SphKernel};
use crate::simd::{Cluster, LANES, SoaPoints, lane_weights};
use glam::Vec3;

/// One control particle set as the terms read it: a grid with cells of `H / SET_REACH`
/// and copies of the positions, velocities and attraction scalings in the grid's cell
/// order, so the search reads them straight through, plus the set's bounds (a fluid
/// particle more than `2 H` outside them skips the set).
#[derive(Debug, Clone, Default)]
pub struct ControlSet {
    grid: NeighbourGrid,
    position: Vec<Vec3>,
    velocity: Vec<Vec3>,
    scale: Vec<f32>,
    lo: Vec3,
    hi: Vec3,
    /// The centroids of the set's points in cells of `FAR_CELLS` control radii, for the
    /// spring's pull of splashed fluid ([`ControlSet::prepare_far`]; empty until then).
    far: SoaPoints,
    /// Scratch of [`ControlSet::prepare_far`]: each point with its cell.
    far_keyed: Vec<([i32; 3], Vec3)>,
}

/// The cells of [`ControlSet::prepare_far`], in control radii `H`.
pub const FAR_CELLS: f32 = 2.0;

impl ControlSet {
    /// An empty set over `grid` (its cells should be `H / SET_REACH`).
    pub fn new(grid: NeighbourGrid) -> Self {
        Self {
            grid,
            lo: Vec3::INFINITY,
            hi: Vec3::NEG_INFINITY,
            ..Default::default()
        }
    }

    /// Bins the control particles and copies positions and velocities into cell order;
    /// every scaling is reset to 1 (see [`ControlSet::set_scale`]). No allocation once the
    /// buffers have grown to the set's size.
    pub fn set_points(&mut self, position: &[Vec3], velocity: &[Vec3]) {
        assert_eq!(position.len(), velocity.len());
        self.grid.build(position);
        let order = self.grid.sorted_indices();
        self.position.clear();
        self.position
            .extend(order.iter().map(|&i| position[i as usize]));
        self.velocity.clear();
        self.velocity
            .extend(order.iter().map(|&i| velocity[i as usize]));
        self.scale.clear();
        self.scale.resize(position.len(), 1.0);
        self.far.resize(0);
        (self.lo, self.hi) = position
            .iter()
            .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(a, b), p| {
                (a.min(*p), b.max(*p))
            });
    }

    /// Sets the attraction scaling of every control particle (`scale[i]` for particle `i`
    /// of the slices given to [`ControlSet::set_points`]).
    pub fn set_scale(&mut self, scale: &[f32]) {
        assert_eq!(scale.len(), self.scale.len());
        for (s, &i) in self.scale.iter_mut().zip(self.grid.sorted_indices()) {
            *s = scale[i as usize];
        }
    }

    /// Number of control particles.
    pub fn len(&self) -> usize {
        self.position.len()
    }

    /// No control particle.
    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }

    /// Bins the set's points in cells of `FAR_CELLS * h` and keeps each cell's centroid
    /// (in the order of the cells, each summed in the set's slot order): the targets of the
    /// spring's pull on splashed fluid, which is farther than `2 H` from every control
    /// particle, so a centroid within `sqrt(3) FAR_CELLS H` of the nearest particle gives
    /// its direction to within a few degrees at a few `H` (an exact search from there cost
    /// the Fig. 7 step 3x: thousands of splashed particles at the morph's start, each with
    /// ball searches of tens of `H`).
    pub fn prepare_far(&mut self, h: f32) {
        let cell = FAR_CELLS * h;
        let keyed = &mut self.far_keyed;
        keyed.clear();
        keyed.extend(
            self.position
                .iter()
                .map(|p| ((*p / cell).floor().as_ivec3().to_array(), *p)),
        );
        keyed.sort_by_key(|(k, _)| *k);
        let cells = keyed.chunk_by(|a, b| a.0 == b.0).count();
        let far = &mut self.far;
        far.resize(cells);
        for (c, group) in keyed.chunk_by(|a, b| a.0 == b.0).enumerate() {
            let sum = group.iter().fold(Vec3::ZERO, |s, (_, p)| s + *p);
            let m = sum / group.len() as f32;
            (far.x[c], far.y[c], far.z[c]) = (m.x, m.y, m.z);
        }
    }

    /// Whether [`ControlSet::prepare_far`] has run since the points were last set.
    pub fn far_prepared(&self) -> bool {
        !self.far.is_empty() || self.position.is_empty()
    }

    /// The nearest of the [`ControlSet::prepare_far`] centroids to `p` (ties to the
    /// first): (distance squared, point); `(0, p)` (no pull) if they were not prepared.
    fn nearest_far(&self, p: Vec3) -> (f32, Vec3) {
        match nearest_point(&self.far, p) {
            Some((d2, c)) => (d2, self.far.at(c)),
            None => (0.0, p),
        }
    }

    /// Whether `p` lies within `margin` of the set's bounding box.
    #[inline]
    fn near(&self, p: Vec3, margin: f32) -> bool {
        p.cmpge(self.lo - margin).all() && p.cmple(self.hi + margin).all()
    }
}

crate::wide_fn! {
    /// The point of `pts` nearest to `p` (distance squared, index; ties to the lower
    /// index), `None` for no points: `LANES` points at a time, each lane keeping its own
    /// nearest, the lanes compared at the end (a scan: the spring's far pull asks a few
    /// hundred centroids, and the scalar fold cost the Fig. 7 step about 4 ms).
    fn nearest_point(pts: &SoaPoints, p: Vec3) -> Option<(f32, usize)> {
        let n = pts.len();
        let mut best = [f32::INFINITY; LANES];
        let mut slot = [u32::MAX; LANES];
        let mut k = 0;
        while k < n {
            // The padding lies at `FAR`: its distance overflows to infinity and never wins.
            let (d2, _) = pts.block(k, n, p, 0.0);
            lower_nearest(&mut best, &mut slot, &d2, &std::array::from_fn(|l| (k + l) as u32));
            k += LANES;
        }
        let mut near = (f32::INFINITY, u32::MAX);
        for l in 0..LANES {
            if best[l] < near.0 || (best[l] == near.0 && slot[l] < near.1) {
                near = (best[l], slot[l]);
            }
        }
        (near.1 != u32::MAX).then_some((near.0, near.1 as usize))
    }
}

/// The control sets' own grids have cells of `H / SET_REACH`; a tile of fluid particles
/// (a bounding box at most `H` wide) searches the rows of the cells within `H` of its box.
/// Control sets are sparse (about one particle per cell of `H / 2`), so with cells of
/// `H / 2` the rows of a search held about two candidates each and the walk cost more than
/// the candidates; cells of `H` give 9-16 rows of a few blocks of `LANES`. The spring's
/// nearest control particle is found exactly up to `2 H`: when none lies within `H` (the
/// distance the tile's candidates guarantee) for some lane, the tile searches the set's
/// points within `2 H` of its box for every lane at once. (Cells of `H / 2` with a search cut to `H` once doubled
/// the leaked particles of the Fig. 7 quick scene, 50 to 95.)
pub const SET_REACH: u32 = 1;

/// Eq. 9: fluid density at every control particle, `rho_i = sum_j m W(x_ij, H)`, each
/// point searching `fluid_grid` (any grid built over the fluid positions) on its own: for
/// points that are not a control set the terms tile. The simulation takes the same sums
/// from the terms' tiles instead ([`ControlTiles::density`], checked against this).
pub fn control_density<K: SphKernel>(
    kernel: &K,
    control: &[Vec3],
    fluid_grid: &NeighbourGrid,
    mass: f32,
    out: &mut [f32],
) {
    let h = kernel.support();
    let (lo, hi) = fluid_grid.points().bounds();
    crate::parallel::for_each_mut(out, |i, rho| {
        let p = control[i];
        // No fluid within H of a control particle that far from the fluid's bounds: its
        // sum is zero (the distances to the points inside the box are at least these,
        // rounding included), so the search is skipped (the target set before the fluid
        // arrives, source particles that glided ahead of it).
        let out = (lo - p).max(p - hi).max(Vec3::ZERO);
        *rho = if out.length_squared() >= h * h {
            0.0
        } else {
            mass * density_at(kernel, p, fluid_grid)
        };
    });
}

crate::wide_fn! {
    /// `sum_j W(|p - x_j|, H)` over the points of `grid` within `H`: the rows of cells
    /// the ball of `H` touches ([`NeighbourGrid::ball_rows`]), candidates `LANES` at a
    /// time, every lane weighed (0 outside `H`) and summed in its own lane, the lanes added
    /// in order at the end (no branch per candidate).
    fn density_at<K: SphKernel>(kernel: &K, p: Vec3, grid: &NeighbourGrid) -> f32 {
        let h = kernel.support();
        let pts = grid.points();
        let mut s = [0.0f32; LANES];
        for row in grid.ball_rows(p, h) {
            let mut k = row.start;
            while k < row.end {
                let (d2, mask) = pts.block(k, row.end, p, h * h);
                let m = lane_weights(mask);
                let r: [f32; LANES] = std::array::from_fn(|l| d2[l].sqrt());
                let w = kernel.w_lanes(&r);
                for l in 0..LANES {
                    s[l] += w[l] * m[l];
                }
                k += LANES;
            }
        }
        s.iter().sum()
    }
}

/// Eq. 8: the paper's fill-density scaling `beta_i = 1 + rho_0 / (rho_i + mu)`: poorly
/// filled control particles pull harder.
pub fn fill_density_scaling(rho: &[f32], rest_density: f32, mu: f32, out: &mut [f32]) {
    for (b, r) in out.iter_mut().zip(rho) {
        *b = 1.0 + rest_density / (r + mu);
    }
}

/// Eq. 5's `a_i` after Thürey et al. 2009: `1 - min(1, rho_i / rho_0)`, zero where the
/// control particle is already surrounded by enough fluid.
pub fn thuerey_scaling(rho: &[f32], rest_density: f32, out: &mut [f32]) {
    for (a, r) in out.iter_mut().zip(rho) {
        *a = 1.0 - (r / rest_density).min(1.0);
    }
}

/// The control terms a scene enables, for one control set.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Terms {
    /// `w_a` of eq. 7 / 5 (m/s^2); 0 with `w_v = 0` switches the coarse energy off.
    pub w_a: f32,
    /// `w_v` of eq. 6 (1/s).
    pub w_v: f32,
    /// `zeta` of eq. 10.
    pub zeta: f32,
    /// Eq. 11-12 spring (`psi`, `gamma`, `delta`; its reach is the system's business),
    /// if on.
    pub spring: Option<Spring>,
    /// Eq. 13-14 `eta` (1/s), if on.
    pub eta: Option<f32>,
    /// The gravity hold, if on.
    pub hold: Option<Hold>,
}

/// The gravity hold of one control set: the term is `min(1, 2 sum W~ / S) a_hold`, in
/// full up to the set's surface (where half the neighbourhood is filled), fading to
/// nothing at `H` outside it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hold {
    /// `a_hold` (m/s^2, `-k g`): carried in full by the fluid the set covers.
    pub acceleration: Vec3,
    /// `S`: the normalised kernel sum of a particle inside a filled set
    /// ([`filled_kernel_sum`]).
    pub filled_sum: f32,
}

/// The sum of the normalised kernel `W~ = W / W(0)` over the control particles around a
/// point deep inside a filled lattice of spacing `spacing`, on average over where the point
/// lies: `integral W~ dV / spacing^3` (the integral by the midpoint rule over 1,024 shells).
pub fn filled_kernel_sum<K: SphKernel>(kernel: &K, spacing: f32) -> f32 {
    const SHELLS: usize = 1024;
    let h = kernel.support();
    let dr = h / SHELLS as f32;
    let w0 = kernel.w(0.0);
    let volume: f32 = (0..SHELLS)
        .map(|k| {
            let r = (k as f32 + 0.5) * dr;
            4.0 * std::f32::consts::PI * r * r * dr * kernel.w(r) / w0
        })
        .sum();
    volume / spacing.powi(3)
}

/// Fluid particles per part of the tiled passes ([`ControlTiles::build`], [`add_control`]):
/// one thread forms a part's tiles, searches and sums them in order, and the parts are
/// fixed by the data, so no result depends on the thread count.
const PART: usize = 512;

/// The fluid's tiles near one control set and each tile's candidates (the set's slots
/// within `H` of the tile's bounding box, in slot order), built once a step by
/// [`ControlTiles::build`] for both eq. 9 ([`ControlTiles::density`]) and the terms
/// ([`add_control`]): one search of the set per tile serves both. The fluid comes in cell
/// order, so consecutive particles lie close together: those within the terms' reach of
/// the set's bounds go in tiles of up to `LANES`, one lane each, a tile closing early
/// where its bounding box would grow past `H` on an axis.
#[derive(Debug, Clone, Default)]
pub struct ControlTiles {
    parts: Vec<PartTiles>,
    /// What the tiles were built for.
    built: Built,
    /// Eq. 9's sums per slot of the set ([`ControlTiles::density`]'s scratch).
    by_slot: Vec<f32>,
}

/// What a [`ControlTiles`] was built for, checked by its readers.
#[derive(Debug, Clone, Copy, Default)]
struct Built {
    /// Fluid particles.
    fluid: usize,
    /// The set's points.
    points: usize,
    /// The distance from the set's bounds within which fluid is tiled ([`tile_reach`]).
    reach: f32,
    /// Whether eq. 9's sums were taken.
    density: bool,
}

/// How far from a set's bounds fluid is tiled: `2 H` where the terms have a spring (its
/// search within `2 H`), else `H`.
fn tile_reach(h: f32, spring: bool) -> f32 {
    if spring { 2.0 * h } else { h }
}

/// The tiles of one part of the fluid.
#[derive(Debug, Clone, Default)]
struct PartTiles {
    /// Per tile: its fluid particles, the lanes past its count repeating the last.
    lanes: Vec<[u32; LANES]>,
    count: Vec<u8>,
    /// Per tile: the end of its candidates in `slots`.
    ends: Vec<u32>,
    slots: Vec<u32>,
    /// Eq. 9's sums of the part's fluid, `sum_j W(|x_c - x_j|, H)`, for the set's slots
    /// `density_lo..density_lo + density.len()` (only where asked for).
    density_lo: usize,
    density: Vec<f32>,
}

impl PartTiles {
    fn clear(&mut self) {
        self.lanes.clear();
        self.count.clear();
        self.ends.clear();
        self.slots.clear();
        self.density.clear();
        self.density_lo = 0;
    }

    /// Grows the eq. 9 sums to cover the slots `a..b`.
    fn cover(&mut self, a: usize, b: usize) {
        if self.density.is_empty() {
            self.density_lo = a;
            self.density.resize(b - a, 0.0);
            return;
        }
        if a < self.density_lo {
            let grow = self.density_lo - a;
            self.density.splice(0..0, std::iter::repeat_n(0.0, grow));
            self.density_lo = a;
        }
        if b > self.density_lo + self.density.len() {
            self.density.resize(b - self.density_lo, 0.0);
        }
    }
}

impl ControlTiles {
    /// Tiles `fluid_position` against `set` for terms that reach `2 H` (`spring`) or `H`
    /// from the set's bounds, and with `density` also takes eq. 9's sums at the set's
    /// points from the same candidates (read them with [`ControlTiles::density`]): eight
    /// candidates at a time against each of the tile's lanes, 4 bytes kept per candidate.
    /// No allocation once the buffers have grown.
    pub fn build<K: SphKernel>(
        &mut self,
        kernel: &K,
        set: &ControlSet,
        fluid_position: &[Vec3],
        spring: bool,
        density: bool,
    ) {
        let reach = tile_reach(kernel.support(), spring);
        let n = fluid_position.len();
        self.parts.resize_with(n.div_ceil(PART), Default::default);
        self.built = Built {
            fluid: n,
            points: set.len(),
            reach,
            density,
        };
        crate::parallel::for_each_task_mut(&mut self.parts, |c, part| {
            let range = c * PART..((c + 1) * PART).min(n);
            build_part(kernel, set, fluid_position, range, reach, density, part);
        });
    }

    /// Eq. 9 from the tiles: `rho_c = mass sum_j W(|x_c - x_j|, H)` over the fluid
    /// particles within `H` of each point of `set` (the slices given to
    /// [`ControlSet::set_points`]), summed in the fluid's order of parts. Needs tiles built
    /// with `density` for this set.
    ///
    /// # Panics
    /// If the tiles were built without eq. 9's sums or for a set of another size.
    pub fn density(&mut self, set: &ControlSet, mass: f32, out: &mut [f32]) {
        assert!(self.built.density, "tiles built without eq. 9's sums");
        assert_eq!(self.built.points, set.len(), "tiles built for another set");
        assert_eq!(out.len(), set.len(), "one density per control particle");
        let parts = &self.parts;
        self.by_slot.clear();
        self.by_slot.resize(set.len(), 0.0);
        crate::parallel::for_each_part_mut(&mut self.by_slot, 1024, |start, chunk| {
            let end = start + chunk.len();
            for part in parts {
                let lo = part.density_lo;
                let (a, b) = (lo.max(start), (lo + part.density.len()).min(end));
                for s in a..b {
                    chunk[s - start] += part.density[s - lo];
                }
            }
        });
        for (&sum, &i) in self.by_slot.iter().zip(set.grid.sorted_indices()) {
            out[i as usize] = mass * sum;
        }
    }
}

crate::wide_fn! {
    /// [`ControlTiles::build`] for the fluid particles `range` into `part`.
    fn build_part<K: SphKernel> [; const WIDE: bool] (
        kernel: &K,
        set: &ControlSet,
        fluid_position: &[Vec3],
        range: std::ops::Range<usize>,
        reach: f32,
        density: bool,
        part: &mut PartTiles,
    ) -> () {
        part.clear();
        if set.is_empty() {
            return;
        }
        let h = kernel.support();
        let h2 = h * h;
        let mut cluster = Cluster::default();
        let mut k = range.start;
        while k < range.end {
            let mut lanes = [0u32; LANES];
            let mut n = 0;
            let (mut lo, mut hi) = (Vec3::INFINITY, Vec3::NEG_INFINITY);
            while k < range.end && n < LANES {
                let p = fluid_position[k];
                // Farther than the reach from the set's bounds: only a splashed particle's
                // spring acts, without a tile.
                if set.near(p, reach) {
                    let (l, u) = (lo.min(p), hi.max(p));
                    if n > 0 && (u - l).max_element() > h {
                        break;
                    }
                    (lo, hi) = (l, u);
                    lanes[n] = k as u32;
                    n += 1;
                }
                k += 1;
            }
            if n == 0 {
                continue;
            }
            for l in n..LANES {
                lanes[l] = lanes[n - 1];
            }
            part.lanes.push(lanes);
            part.count.push(n as u8);
            // The rows of the set's cells within H of the box (it spans at most H, so with
            // H on either side at most `3 SET_REACH + 1` cells an axis, one more with
            // rounding), in slot order.
            const ROWS: usize = (3 * SET_REACH as usize + 2) * (3 * SET_REACH as usize + 2);
            let block = set.grid.box_block(lo - Vec3::splat(h), hi + Vec3::splat(h));
            let rows = set.grid.block_rows::<ROWS>(&block);
            let rows = rows.as_slice();
            if density && let (Some(first), Some(last)) = (rows.first(), rows.last()) {
                part.cover(first.start, last.end);
            }
            let p: [Vec3; LANES] = std::array::from_fn(|l| fluid_position[lanes[l] as usize]);
            let mut cursor = (0, 0);
            loop {
                let done =
                    cluster.fill_from::<WIDE>(set.grid.points(), None, rows, &mut cursor, lo, hi, h2);
                part.slots.extend_from_slice(cluster.ids());
                if density {
                    // Eight candidates at a time against each lane in turn: a candidate's
                    // sum over the tile's particles in lane order.
                    let (cx, cy, cz) = cluster.padded_coords();
                    let ids = cluster.ids();
                    let mut c = 0;
                    while c < ids.len() {
                        let x: &[f32; LANES] = cx[c..c + LANES].try_into().expect("padded");
                        let y: &[f32; LANES] = cy[c..c + LANES].try_into().expect("padded");
                        let z: &[f32; LANES] = cz[c..c + LANES].try_into().expect("padded");
                        #[cfg(target_arch = "x86_64")]
                        let s = if WIDE {
                            // SAFETY: `WIDE` is true only in the copy compiled with AVX2,
                            // which runs after `wide_available` found AVX2 on this CPU.
                            unsafe { block_density_avx2(kernel, (x, y, z), &p, n, h2) }
                        } else {
                            block_density(kernel, (x, y, z), &p, n, h2)
                        };
                        #[cfg(not(target_arch = "x86_64"))]
                        let s = block_density(kernel, (x, y, z), &p, n, h2);
                        for (m, &i) in ids[c..].iter().take(LANES).enumerate() {
                            part.density[i as usize - part.density_lo] += s[m];
                        }
                        c += LANES;
                    }
                }
                if done {
                    break;
                }
            }
            part.ends.push(part.slots.len() as u32);
        }
    }
}

/// Adds the enabled terms of eq. 5-15 of one control set to `out`, in one pass over each
/// fluid particle's control neighbours: the candidates of `tiles`, built by
/// [`ControlTiles::build`] for this set, these fluid positions and the terms' reach
/// (`spring`: whether `terms` has one). The combination of terms is a compile-time choice
/// (eight monomorphised loops), so a term that is off costs nothing in the loop.
///
/// - Coarse (eq. 7 or 5, 6, 10): `zeta (w_a sum_i s_i (p_i - p_j) / |p_i - p_j| W~ +
///   w_v sum_i (v_i - v_j) W~)` over control particles within `H`.
/// - Spring (eq. 11-12, in the behaviour the text describes): with `q_j` the nearest
///   control particle to `p_j` within `2 H` and `d = |p_j - q_j|`,
///   `f(d) = 1 / (1 + exp(gamma - delta d))` and `E_s = psi (2 f(d) - 1) (q_j - p_j) / d`:
///   it pulls towards `q_j` beyond the rest distance `d_0 = gamma / delta` (where `f = 1/2`),
///   up to `psi` far away, and pushes away inside it. (Eq. 12 as printed points away from
///   `q_j` at every distance.) A particle with no control particle within `2 H` feels
///   nothing, unless `members` (per fluid particle; empty: none) marks it as splashed
///   (the morph's own fluid that found no control particle of any set within `2 H` last
///   step): then its nearest control particle is searched at any distance, so water that
///   splashed away is pulled back from wherever it went. `near` (per fluid particle, or
///   empty) is set where this set has a control particle within `2 H` (the spring's
///   search), for the next step's `members`.
/// - Velocity constraint (eq. 13-14): `eta (dv_j - v_j)` with
///   `dv_j = sum_i v_i W / sum_i W` over control particles within `H` (none: no term).
/// - Gravity hold (not in the paper): `min(1, 2 sum_i W~ / S) a_hold`, so the fluid the
///   set covers, up to its surface, carries `a_hold` (the scene's `-k g`) in full and
///   fluid that has left it none. (With `min(1, sum W~ / S)` the shape's top layer sagged:
///   the Fig. 8 quick scene under gravity filled 0.898 of its target against 0.919.)
///
/// # Panics
/// If `tiles` were built for fluid of another length, a set of another size or another
/// reach (a spring where `terms` has none, or the reverse), or the per-particle flags
/// (`members`, `near`) are neither empty nor one per fluid particle.
// A pure slice function: the kernel, the set and its tiles, the fluid's positions and
// velocities, the terms, the output and the spring's two per-particle flag arrays.
#[allow(clippy::too_many_arguments)]
pub fn add_control<K: SphKernel>(
    kernel: &K,
    set: &ControlSet,
    tiles: &ControlTiles,
    fluid_position: &[Vec3],
    fluid_velocity: &[Vec3],
    terms: &Terms,
    out: &mut [Vec3],
    members: &[bool],
    near: &mut [bool],
) {
    if set.is_empty() {
        return;
    }
    let built = tiles.built;
    assert!(
        built.fluid == fluid_position.len()
            && built.points == set.len()
            && built.reach == tile_reach(kernel.support(), terms.spring.is_some()),
        "tiles built for other fluid, another set or another reach"
    );
    assert!(
        members.is_empty() || members.len() == fluid_position.len(),
        "one membership flag per fluid particle"
    );
    debug_assert!(
        (set.grid.cell_size() * SET_REACH as f32 - kernel.support()).abs()
            <= 1e-4 * kernel.support(),
        "control set grids have cells of H / SET_REACH"
    );
    // The hold reads the coarse loop's `sum W~`.
    let coarse = terms.w_a != 0.0 || terms.w_v != 0.0 || terms.hold.is_some();
    let members = if terms.spring.is_some() { members } else { &[] };
    let mut none = Vec::new();
    let near = if near.is_empty() {
        // Not asked for: a scratch the terms write and nobody reads (tests).
        none.resize(out.len(), false);
        &mut none[..]
    } else {
        assert_eq!(near.len(), out.len(), "one flag per fluid particle");
        near
    };
    let args = (
        kernel,
        set,
        tiles,
        fluid_position,
        fluid_velocity,
        terms,
        out,
        members,
        near,
    );
    match (coarse, terms.spring.is_some(), terms.eta.is_some()) {
        (false, false, false) => {}
        (true, false, false) => fused::<K, true, false, false>(args),
        (false, true, false) => fused::<K, false, true, false>(args),
        (false, false, true) => fused::<K, false, false, true>(args),
        (true, true, false) => fused::<K, true, true, false>(args),
        (true, false, true) => fused::<K, true, false, true>(args),
        (false, true, true) => fused::<K, false, true, true>(args),
        (true, true, true) => fused::<K, true, true, true>(args),
    }
}

type Args<'a, K> = (
    &'a K,
    &'a ControlSet,
    &'a ControlTiles,
    &'a [Vec3],
    &'a [Vec3],
    &'a Terms,
    &'a mut [Vec3],
    &'a [bool],
    &'a mut [bool],
);

fn fused<K: SphKernel, const C: bool, const S: bool, const V: bool>(args: Args<K>) {
    let (kernel, set, tiles, fluid_position, fluid_velocity, t, out, members, near) = args;
    let reach = tiles.built.reach;
    crate::parallel::for_each_part_mut2(out, near, PART, |start, part, near_part| {
        let tiled = &tiles.parts[start / PART];
        if S && !members.is_empty() {
            // Farther than 2 H from the set's bounds (not tiled): only a splashed
            // particle's spring acts.
            for (k, a) in part.iter_mut().enumerate() {
                let p = fluid_position[start + k];
                if members[start + k] && !set.near(p, reach) {
                    *a += spring_pull(t, set.nearest_far(p), p);
                }
            }
        }
        let mut cluster = Cluster::default();
        let mut from = 0;
        for ((lanes, &n), &end) in tiled.lanes.iter().zip(&tiled.count).zip(&tiled.ends) {
            let end = end as usize;
            let tile = Tile {
                lanes: &lanes[..n as usize],
                position: fluid_position,
                velocity: fluid_velocity,
                members,
            };
            let slots = &tiled.slots[from..end];
            from = end;
            let acc = tile_at::<K, C, S, V>(kernel, set, slots, &mut cluster, &tile, t);
            for (&j, (a, close)) in tile.lanes.iter().zip(acc.0.into_iter().zip(acc.1)) {
                part[j as usize - start] += a;
                near_part[j as usize - start] |= close;
            }
        }
    });
}

/// Eq. 9's sums of eight candidates (`x`, `y`, `z`) over a tile's fluid particles `p`:
/// per candidate `sum_l W(|x - p_l|)` over the lanes `l < n` within `sqrt(h2)`, in lane
/// order. [`block_density_avx2`] is the same in eight-lane instructions.
#[inline(always)]
fn block_density<K: SphKernel>(
    kernel: &K,
    (x, y, z): (&Lanes, &Lanes, &Lanes),
    p: &[Vec3; LANES],
    n: usize,
    h2: f32,
) -> Lanes {
    let mut s = [0.0f32; LANES];
    for (l, &pl) in p.iter().enumerate() {
        // The lanes past the tile's count (repeats) reach nothing.
        let reach2 = if l < n { h2 } else { 0.0 };
        let [.., d2] = lane_offsets((x, y, z), pl);
        let r: [f32; LANES] = std::array::from_fn(|m| d2[m].sqrt());
        let w = kernel.w_lanes(&r);
        for m in 0..LANES {
            s[m] += if d2[m] < reach2 { w[m] } else { 0.0 };
        }
    }
    s
}

/// [`block_density`] in AVX2 instructions, the same operations in the same order (no
/// FMA, the select as a mask), so the same bits; the eight lanes' square roots are all
/// issued before the first kernel.
///
/// # Safety
/// The CPU must have AVX2 (see [`crate::simd::wide_available`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn block_density_avx2<K: SphKernel>(
    kernel: &K,
    (x, y, z): (&Lanes, &Lanes, &Lanes),
    p: &[Vec3; LANES],
    n: usize,
    h2: f32,
) -> Lanes {
    use std::arch::x86_64::*;
    // `|p_l - x|^2`: the same bits as the plain `|x - p_l|^2` (a negation is exact).
    let d2: [__m256; LANES] = std::array::from_fn(|l| crate::simd::dist2_avx2(p[l], x, y, z));
    let r: [__m256; LANES] = std::array::from_fn(|l| _mm256_sqrt_ps(d2[l]));
    let mut s = _mm256_setzero_ps();
    for l in 0..LANES {
        let reach2 = _mm256_set1_ps(if l < n { h2 } else { 0.0 });
        let mut rl = [0.0f32; LANES];
        // SAFETY: one `[f32; 8]`, unaligned store.
        unsafe { _mm256_storeu_ps(rl.as_mut_ptr(), r[l]) };
        let w = kernel.w_lanes(&rl);
        // SAFETY: one `[f32; 8]`, unaligned load.
        let w = unsafe { _mm256_loadu_ps(w.as_ptr()) };
        s = _mm256_add_ps(
            s,
            _mm256_and_ps(_mm256_cmp_ps::<_CMP_LT_OQ>(d2[l], reach2), w),
        );
    }
    let mut out = [0.0f32; LANES];
    // SAFETY: one `[f32; 8]`, unaligned store.
    unsafe { _mm256_storeu_ps(out.as_mut_ptr(), s) };
    out
}

/// The per-lane sums of [`tile_at`]'s loop over its candidates: the attraction sum,
/// `sum W~ v_i`, `sum W~`, and the nearest candidate (distance squared, slot).
#[derive(Debug)]
struct LaneSums {
    fa: [Lanes; 3],
    wv: [Lanes; 3],
    sw: Lanes,
    best: Lanes,
    best_slot: [u32; LANES],
}

impl Default for LaneSums {
    fn default() -> Self {
        LaneSums {
            fa: [[0.0; LANES]; 3],
            wv: [[0.0; LANES]; 3],
            sw: [0.0; LANES],
            best: [f32::INFINITY; LANES],
            best_slot: [u32::MAX; LANES],
        }
    }
}

/// What [`tile_at`]'s candidate loop knows of the tile: its lanes' coordinates, `H^2` and
/// `1 / W(0)`.
struct CandidateLanes<'a> {
    p: (&'a Lanes, &'a Lanes, &'a Lanes),
    h2: f32,
    inv_w0: f32,
}

/// [`tile_at`]'s loop over its candidates `slots` (in slot order) against the lanes of
/// `t`, adding to `sums`: each candidate lowers the nearest where `S`, and where `C` or
/// `V` adds `W~ = W / W(0)` (0 at `H` or beyond) to `sum W~` and `W~ v_i` to `sum W~ v_i`,
/// and where `C` `s_i W~ / r (p_j - p_i)` to the attraction sum (0 at `r = 0`).
/// [`candidate_sums_avx2`] is the same loop in eight-lane instructions.
#[inline(always)]
fn candidate_sums<K: SphKernel, const C: bool, const S: bool, const V: bool>(
    kernel: &K,
    set: &ControlSet,
    slots: &[u32],
    t: &CandidateLanes,
    sums: &mut LaneSums,
) {
    let (vel, scale) = (&set.velocity[..], &set.scale[..]);
    let (h2, inv_w0) = (t.h2, t.inv_w0);
    let LaneSums {
        fa,
        wv,
        sw,
        best,
        best_slot,
    } = sums;
    let pts = set.grid.points();
    for &i in slots {
        let k = i as usize;
        let q = pts.at(k);
        let [dx, dy, dz, d2] = lane_offsets(t.p, q);
        if S {
            lower_nearest(best, best_slot, &d2, &[i; LANES]);
        }
        if C || V {
            let r: [f32; LANES] = std::array::from_fn(|l| d2[l].sqrt());
            let w = kernel.w_lanes(&r);
            let v = vel[i as usize];
            let s = scale[i as usize];
            for l in 0..LANES {
                let wn = if d2[l] < h2 { w[l] * inv_w0 } else { 0.0 };
                if C {
                    // x = p_j - p_i; the attraction points from p_j to p_i.
                    let a = if r[l] > 0.0 { s * wn / r[l] } else { 0.0 };
                    fa[0][l] -= a * dx[l];
                    fa[1][l] -= a * dy[l];
                    fa[2][l] -= a * dz[l];
                }
                wv[0][l] += wn * v.x;
                wv[1][l] += wn * v.y;
                wv[2][l] += wn * v.z;
                sw[l] += wn;
            }
        }
    }
}

/// [`candidate_sums`] in AVX2 instructions: the same IEEE operations in the same order
/// (multiplies and adds apart, no FMA; the selects as masks), so the same bits. The
/// sums stay in registers across the candidates.
///
/// # Safety
/// The CPU must have AVX2 (see [`crate::simd::wide_available`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn candidate_sums_avx2<K: SphKernel, const C: bool, const S: bool, const V: bool>(
    kernel: &K,
    set: &ControlSet,
    slots: &[u32],
    t: &CandidateLanes,
    sums: &mut LaneSums,
) {
    use std::arch::x86_64::*;
    let (vel, scale) = (&set.velocity[..], &set.scale[..]);
    let pts = set.grid.points();
    // SAFETY (every load and store below): each touches exactly one `[_; 8]` through its
    // own pointer, in unaligned form; AVX2 is enabled here.
    let (px, py, pz) = unsafe {
        (
            _mm256_loadu_ps(t.p.0.as_ptr()),
            _mm256_loadu_ps(t.p.1.as_ptr()),
            _mm256_loadu_ps(t.p.2.as_ptr()),
        )
    };
    let (h2, inv_w0, zero) = (
        _mm256_set1_ps(t.h2),
        _mm256_set1_ps(t.inv_w0),
        _mm256_setzero_ps(),
    );
    let s = &mut *sums;
    let (mut fa0, mut fa1, mut fa2, mut wv0, mut wv1, mut wv2, mut sw, mut best, mut best_slot) = unsafe {
        (
            _mm256_loadu_ps(s.fa[0].as_ptr()),
            _mm256_loadu_ps(s.fa[1].as_ptr()),
            _mm256_loadu_ps(s.fa[2].as_ptr()),
            _mm256_loadu_ps(s.wv[0].as_ptr()),
            _mm256_loadu_ps(s.wv[1].as_ptr()),
            _mm256_loadu_ps(s.wv[2].as_ptr()),
            _mm256_loadu_ps(s.sw.as_ptr()),
            _mm256_loadu_ps(s.best.as_ptr()),
            _mm256_castsi256_ps(_mm256_loadu_si256(s.best_slot.as_ptr().cast())),
        )
    };
    // Software-pipelined: candidate `k + 1`'s distances and square root are issued before
    // candidate `k`'s kernel, division and sums, so the root's latency overlaps the
    // previous candidate's work (in one loop the core stalled on it: `tile_at` took about
    // 14 % more samples on a Zen 1). Each candidate's operations are the same and the
    // sums in slot order.
    let offsets = |q: glam::Vec3| {
        let dx = _mm256_sub_ps(px, _mm256_set1_ps(q.x));
        let dy = _mm256_sub_ps(py, _mm256_set1_ps(q.y));
        let dz = _mm256_sub_ps(pz, _mm256_set1_ps(q.z));
        let d2 = _mm256_add_ps(
            _mm256_add_ps(_mm256_mul_ps(dx, dx), _mm256_mul_ps(dy, dy)),
            _mm256_mul_ps(dz, dz),
        );
        (dx, dy, dz, d2)
    };
    let Some(&head) = slots.first() else {
        return;
    };
    let mut d2 = offsets(pts.at(head as usize)).3;
    let mut r = if C || V { _mm256_sqrt_ps(d2) } else { d2 };
    for (k, &i) in slots.iter().enumerate() {
        let (cur_d2, cur_r) = (d2, r);
        if let Some(&n) = slots.get(k + 1) {
            d2 = offsets(pts.at(n as usize)).3;
            if C || V {
                r = _mm256_sqrt_ps(d2);
            }
        }
        let (d2, r) = (cur_d2, cur_r);
        if S {
            let lower = _mm256_cmp_ps::<_CMP_LT_OQ>(d2, best);
            best = _mm256_blendv_ps(best, d2, lower);
            best_slot = _mm256_blendv_ps(
                best_slot,
                _mm256_castsi256_ps(_mm256_set1_epi32(i as i32)),
                lower,
            );
        }
        if C || V {
            let (dx, dy, dz, _) = offsets(pts.at(i as usize));
            let mut rl = [0.0f32; LANES];
            // SAFETY: one `[f32; 8]`, unaligned store.
            unsafe { _mm256_storeu_ps(rl.as_mut_ptr(), r) };
            let w = kernel.w_lanes(&rl);
            // SAFETY: one `[f32; 8]`, unaligned load.
            let w = unsafe { _mm256_loadu_ps(w.as_ptr()) };
            let wn = _mm256_and_ps(
                _mm256_cmp_ps::<_CMP_LT_OQ>(d2, h2),
                _mm256_mul_ps(w, inv_w0),
            );
            if C {
                let sc = _mm256_set1_ps(scale[i as usize]);
                let a = _mm256_and_ps(
                    _mm256_cmp_ps::<_CMP_GT_OQ>(r, zero),
                    _mm256_div_ps(_mm256_mul_ps(sc, wn), r),
                );
                // x = p_j - p_i; the attraction points from p_j to p_i.
                fa0 = _mm256_sub_ps(fa0, _mm256_mul_ps(a, dx));
                fa1 = _mm256_sub_ps(fa1, _mm256_mul_ps(a, dy));
                fa2 = _mm256_sub_ps(fa2, _mm256_mul_ps(a, dz));
            }
            let v = vel[i as usize];
            wv0 = _mm256_add_ps(wv0, _mm256_mul_ps(wn, _mm256_set1_ps(v.x)));
            wv1 = _mm256_add_ps(wv1, _mm256_mul_ps(wn, _mm256_set1_ps(v.y)));
            wv2 = _mm256_add_ps(wv2, _mm256_mul_ps(wn, _mm256_set1_ps(v.z)));
            sw = _mm256_add_ps(sw, wn);
        }
    }
    unsafe {
        _mm256_storeu_ps(s.fa[0].as_mut_ptr(), fa0);
        _mm256_storeu_ps(s.fa[1].as_mut_ptr(), fa1);
        _mm256_storeu_ps(s.fa[2].as_mut_ptr(), fa2);
        _mm256_storeu_ps(s.wv[0].as_mut_ptr(), wv0);
        _mm256_storeu_ps(s.wv[1].as_mut_ptr(), wv1);
        _mm256_storeu_ps(s.wv[2].as_mut_ptr(), wv2);
        _mm256_storeu_ps(s.sw.as_mut_ptr(), sw);
        _mm256_storeu_ps(s.best.as_mut_ptr(), best);
        _mm256_storeu_si256(
            s.best_slot.as_mut_ptr().cast(),
            _mm256_castps_si256(best_slot),
        );
    }
}

/// Lowers each lane's nearest candidate (distance squared, slot) to `d2[l]` at
/// `slot[l]` where that is nearer (strictly: ties keep the earlier slot). Selects on bits,
/// which vectorise.
#[inline(always)]
fn lower_nearest(
    best: &mut [f32; LANES],
    best_slot: &mut [u32; LANES],
    d2: &[f32; LANES],
    slot: &[u32; LANES],
) {
    for l in 0..LANES {
        let lower = ((d2[l] < best[l]) as u32).wrapping_neg();
        best[l] = if d2[l] < best[l] { d2[l] } else { best[l] };
        best_slot[l] = (slot[l] & lower) | (best_slot[l] & !lower);
    }
}

/// The offsets `p_l - q` of the lanes' points (`x`, `y`, `z` per lane) from `q`, and their
/// squared lengths `(dx dx + dy dy) + dz dz`.
#[inline(always)]
fn lane_offsets(
    (px, py, pz): (&[f32; LANES], &[f32; LANES], &[f32; LANES]),
    q: Vec3,
) -> [[f32; LANES]; 4] {
    let dx: [f32; LANES] = std::array::from_fn(|l| px[l] - q.x);
    let dy: [f32; LANES] = std::array::from_fn(|l| py[l] - q.y);
    let dz: [f32; LANES] = std::array::from_fn(|l| pz[l] - q.z);
    let d2 = std::array::from_fn(|l| dx[l] * dx[l] + dy[l] * dy[l] + dz[l] * dz[l]);
    [dx, dy, dz, d2]
}

/// Up to `LANES` fluid particles (indices into `position` and `velocity`) whose control
/// terms are computed together, one per lane.
struct Tile<'a> {
    lanes: &'a [u32],
    position: &'a [Vec3],
    velocity: &'a [Vec3],
    /// Which fluid particles the spring reaches at any distance (empty: none).
    members: &'a [bool],
}

/// The spring of eq. 11-12 at `p` towards `q` at distance squared `d2` (`(d2, q)`; none at
/// `d2 = 0`), with the terms' spring.
#[inline(always)]
fn spring_pull(t: &Terms, (d2, q): (f32, Vec3), p: Vec3) -> Vec3 {
    let Some(Spring {
        strength: psi,
        gamma,
        delta,
        ..
    }) = t.spring
    else {
        return Vec3::ZERO;
    };
    if d2 > 0.0 {
        let d = d2.sqrt();
        let f = 1.0 / (1.0 + (gamma - delta * d).exp());
        (psi * (2.0 * f - 1.0) / d) * (q - p)
    } else {
        Vec3::ZERO
    }
}

crate::wide_fn! {
    /// The enabled terms (see [`add_control`]) at the fluid particles of `tile`, one per
    /// lane (lanes past the tile's end repeat its last particle; their results are
    /// dropped). The candidates are the set's `slots` (those within `H` of the tile's
    /// bounding box, in slot order, from [`ControlTiles::build`]); each is tested against
    /// all lanes at once and adds its terms where it lies within `H` (a weight of 0
    /// elsewhere), so no lane branches and each lane sums its control particles in slot
    /// order, whatever tile it is in. `cluster` is the scratch of the spring's search
    /// within `2 H`; the wide copy (`WIDE`) packs it with AVX2 permutes (same bits).
    fn tile_at<K: SphKernel> [const C: bool, const S: bool, const V: bool; const WIDE: bool] (
        kernel: &K,
        set: &ControlSet,
        slots: &[u32],
        cluster: &mut Cluster,
        tile: &Tile,
        t: &Terms,
    ) -> ([Vec3; LANES], [bool; LANES]) {
        let h = kernel.support();
        let h2 = h * h;
        let inv_w0 = 1.0 / kernel.w(0.0);
        let p: [Vec3; LANES] =
            std::array::from_fn(|l| tile.position[tile.lanes[l.min(tile.lanes.len() - 1)] as usize]);
        let (lo, hi) = p
            .iter()
            .fold((p[0], p[0]), |(a, b), q| (a.min(*q), b.max(*q)));
        let px: [f32; LANES] = std::array::from_fn(|l| p[l].x);
        let py: [f32; LANES] = std::array::from_fn(|l| p[l].y);
        let pz: [f32; LANES] = std::array::from_fn(|l| p[l].z);
        // Per lane: the attraction sum, `sum W~ v_i`, `sum W~`, and the nearest candidate
        // (distance squared, slot).
        let mut sums = LaneSums::default();
        let lanes = CandidateLanes {
            p: (&px, &py, &pz),
            h2,
            inv_w0,
        };
        #[cfg(target_arch = "x86_64")]
        if WIDE {
            // SAFETY: `WIDE` is true only in the copy compiled with AVX2, which runs after
            // `wide_available` found AVX2 on this CPU.
            unsafe { candidate_sums_avx2::<K, C, S, V>(kernel, set, slots, &lanes, &mut sums) };
        } else {
            candidate_sums::<K, C, S, V>(kernel, set, slots, &lanes, &mut sums);
        }
        #[cfg(not(target_arch = "x86_64"))]
        candidate_sums::<K, C, S, V>(kernel, set, slots, &lanes, &mut sums);
        let LaneSums {
            fa,
            wv,
            sw,
            mut best,
            mut best_slot,
        } = sums;
        if S && best[..tile.lanes.len()].iter().any(|&b| b >= h2) {
            // A lane with no control particle within H (every one within H of it was a
            // candidate): its nearest within 2 H is among the set's points within 2 H of
            // the tile's box, tested against every lane at once, one search for the tile
            // (a ball search per such lane cost the Fig. 7 step about 2 ms).
            const FAR_ROWS: usize =
                (5 * SET_REACH as usize + 2) * (5 * SET_REACH as usize + 2);
            let reach = Vec3::splat(2.0 * h);
            let block = set.grid.box_block(lo - reach, hi + reach);
            let rows = set.grid.block_rows::<FAR_ROWS>(&block);
            let mut wide = [f32::INFINITY; LANES];
            let mut wide_slot = [u32::MAX; LANES];
            let mut cursor = (0, 0);
            loop {
                let done = cluster.fill_from::<WIDE>(
                    set.grid.points(),
                    None,
                    rows.as_slice(),
                    &mut cursor,
                    lo,
                    hi,
                    4.0 * h2,
                );
                for c in 0..cluster.len() {
                    let (q, i) = cluster.candidate(c);
                    let [.., d2] = lane_offsets((&px, &py, &pz), q);
                    lower_nearest(&mut wide, &mut wide_slot, &d2, &[i; LANES]);
                }
                if done {
                    break;
                }
            }
            for l in 0..LANES {
                if best[l] >= h2 {
                    (best[l], best_slot[l]) = (wide[l], wide_slot[l]);
                }
            }
        }
        let pos = &set.position[..];
        let eta = t.eta.unwrap_or(0.0);
        let mut out = [Vec3::ZERO; LANES];
        let mut close = [false; LANES];
        for (l, &j) in tile.lanes.iter().enumerate() {
            let j = j as usize;
            let (pj, vj) = (p[l], tile.velocity[j]);
            let mut acc = Vec3::ZERO;
            let wv = Vec3::new(wv[0][l], wv[1][l], wv[2][l]);
            if C {
                let fa = Vec3::new(fa[0][l], fa[1][l], fa[2][l]);
                acc += t.zeta * (t.w_a * fa + t.w_v * (wv - sw[l] * vj));
            }
            if S {
                let near = (best[l], best_slot[l]);
                close[l] = near.0 < 4.0 * h2;
                let target = if close[l] {
                    (near.0, pos[near.1 as usize])
                } else if tile.members.get(j) == Some(&true) {
                    set.nearest_far(pj)
                } else {
                    (0.0, pj)
                };
                acc += spring_pull(t, target, pj);
            }
            if V && sw[l] > 0.0 {
                acc += eta * (wv / sw[l] - vj);
            }
            if C && let Some(Hold {
                acceleration: a,
                filled_sum: full,
            }) = t.hold
            {
                acc += (2.0 * sw[l] / full).min(1.0) * a;
            }
            out[l] = acc;
        }
        (out, close)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::CubicSpline;

    const fn spring(strength: f32, gamma: f32, delta: f32) -> Spring {
        Spring {
            strength,
            gamma,
            delta,
            reach: crate::control::spec::SpringReach::MorphFluid,
        }
    }

    fn grid(points: &[Vec3], h: f32) -> NeighbourGrid {
        let mut g = NeighbourGrid::new(Vec3::splat(-1.0), Vec3::splat(1.0), h);
        g.build(points);
        g
    }

    fn control_set(position: &[Vec3], velocity: &[Vec3], scale: &[f32], h: f32) -> ControlSet {
        let g = NeighbourGrid::new(Vec3::splat(-1.0), Vec3::splat(1.0), h / SET_REACH as f32);
        let mut s = ControlSet::new(g);
        s.set_points(position, velocity);
        s.set_scale(scale);
        s
    }

    /// A deterministic scrambled cloud in `[c - a, c + a]^3` (no rand dependency).
    fn cloud(n: usize, c: Vec3, a: f32, seed: u32) -> Vec<Vec3> {
        let mut x = seed.wrapping_mul(2_654_435_761).wrapping_add(1);
        let mut next = move || {
            x ^= x << 13;
            x ^= x >> 17;
            x ^= x << 5;
            (x as f32 / u32::MAX as f32) * 2.0 - 1.0
        };
        (0..n)
            .map(|_| c + a * Vec3::new(next(), next(), next()))
            .collect()
    }

    /// Eq. 5-15 summed directly in f64 over every control particle (the nearest for the
    /// spring by a full scan), with the kernel's scalar `w`.
    fn reference(
        k: &CubicSpline,
        cp: &[Vec3],
        cv: &[Vec3],
        sc: &[f32],
        p: Vec3,
        v: Vec3,
        t: &Terms,
    ) -> Vec3 {
        let h = k.support() as f64;
        let w0 = k.w(0.0) as f64;
        let (p, v) = (p.as_dvec3(), v.as_dvec3());
        let (mut fa, mut fv, mut sv, mut sw) =
            (glam::DVec3::ZERO, glam::DVec3::ZERO, glam::DVec3::ZERO, 0.0);
        let mut near = (f64::INFINITY, 0);
        for (i, q) in cp.iter().enumerate() {
            let x = p - q.as_dvec3();
            let r = x.length();
            if r < near.0 {
                near = (r, i);
            }
            if r < h {
                let w = k.w(r as f32) as f64;
                if r > 0.0 {
                    fa -= sc[i] as f64 * w / w0 / r * x;
                }
                fv += w / w0 * (cv[i].as_dvec3() - v);
                sv += w * cv[i].as_dvec3();
                sw += w;
            }
        }
        let mut acc = glam::DVec3::ZERO;
        acc += t.zeta as f64 * (t.w_a as f64 * fa + t.w_v as f64 * fv);
        if let Some(Spring {
            strength: psi,
            gamma,
            delta,
            ..
        }) = t.spring
            && near.0 < 2.0 * h
            && near.0 > 0.0
        {
            let f = 1.0 / (1.0 + (gamma as f64 - delta as f64 * near.0).exp());
            acc += psi as f64 * (2.0 * f - 1.0) / near.0 * (cp[near.1].as_dvec3() - p);
        }
        if let Some(eta) = t.eta
            && sw > 0.0
        {
            acc += eta as f64 * (sv / sw - v);
        }
        acc.as_vec3()
    }

    const ALL: Terms = Terms {
        w_a: 3.0,
        w_v: 2.0,
        zeta: 1.5,
        spring: Some(spring(2.0, 5.0, 100.0)),
        eta: Some(4.0),
        hold: None,
    };

    /// Control positions, velocities and scalings, fluid positions and velocities.
    type Scene = (Vec<Vec3>, Vec<Vec3>, Vec<f32>, Vec<Vec3>, Vec<Vec3>);

    /// Fluid in and around a control set (inside it, between H and 2 H of it, beyond 2 H),
    /// cell-ordered by a fine grid as the simulation keeps it.
    fn scene(n_cp: usize, n_fluid: usize) -> Scene {
        let cp = cloud(n_cp, Vec3::ZERO, 0.2, 1);
        let cv = cloud(n_cp, Vec3::ZERO, 1.0, 2);
        let sc: Vec<f32> = cloud(n_cp, Vec3::splat(2.0), 1.0, 3)
            .iter()
            .map(|s| s.x)
            .collect();
        let fp = cloud(n_fluid, Vec3::ZERO, 0.45, 4);
        let mut g = NeighbourGrid::new(Vec3::splat(-1.0), Vec3::splat(1.0), 0.02);
        g.build(&fp);
        let fp: Vec<Vec3> = g.sorted_indices().iter().map(|&i| fp[i as usize]).collect();
        let fv = cloud(n_fluid, Vec3::ZERO, 1.0, 5);
        (cp, cv, sc, fp, fv)
    }

    /// [`add_control`] with the tiles built for it.
    #[allow(clippy::too_many_arguments)]
    fn terms_at(
        k: &CubicSpline,
        set: &ControlSet,
        fp: &[Vec3],
        fv: &[Vec3],
        t: &Terms,
        out: &mut [Vec3],
        members: &[bool],
        near: &mut [bool],
    ) {
        let mut tiles = ControlTiles::default();
        tiles.build(k, set, fp, t.spring.is_some(), false);
        add_control(k, set, &tiles, fp, fv, t, out, members, near);
    }

    /// Eq. 9 from the terms' tiles is the direct sum at every control particle (the ones
    /// beyond `H` of all fluid exactly 0), and eq. 9 and the terms from the tiles are the
    /// same bits on 1, 2 and 3 threads.
    #[test]
    fn tiled_density_matches_the_direct_sum_on_any_thread_count() {
        for (n_cp, h) in [(300, 0.1), (4000, 0.2)] {
            let k = CubicSpline::new(h);
            let (mut cp, cv, sc, fp, fv) = scene(n_cp, 3000);
            // Two control particles just inside and just outside H of the fluid's
            // outermost particle in x.
            let outer = *fp.iter().max_by(|a, b| a.x.total_cmp(&b.x)).expect("fluid");
            // And some far from all fluid.
            let far = cloud(30, Vec3::new(0.8, 0.0, 0.0), 0.05, 6);
            cp.extend(&far);
            cp.push(outer + Vec3::new(0.99 * h, 0.0, 0.0));
            cp.push(outer + Vec3::new(1.01 * h, 0.0, 0.0));
            let (cv, sc) = (
                [cv.clone(), vec![Vec3::ZERO; far.len() + 2]].concat(),
                [sc.clone(), vec![1.0; far.len() + 2]].concat(),
            );
            let set = &control_set(&cp, &cv, &sc, h);
            let fg = grid(&fp, h);
            let mut direct = vec![0.0; cp.len()];
            control_density(&k, &cp, &fg, 2.0, &mut direct);
            let run = |threads: usize| {
                crate::parallel::on_threads(threads, || {
                    let mut tiles = ControlTiles::default();
                    tiles.build(&k, set, &fp, true, true);
                    let mut rho = vec![0.0; cp.len()];
                    tiles.density(set, 2.0, &mut rho);
                    let mut out = vec![Vec3::ZERO; fp.len()];
                    add_control(&k, set, &tiles, &fp, &fv, &ALL, &mut out, &[], &mut []);
                    (rho, out)
                })
            };
            let (rho, out) = run(1);
            let mut empty = 0;
            for (c, (r, d)) in rho.iter().zip(&direct).enumerate() {
                assert!(
                    (r - d).abs() <= 1e-5 * d.max(1.0),
                    "control particle {c}: {r} against {d}"
                );
                if *d == 0.0 {
                    assert_eq!(*r, 0.0, "control particle {c} beyond H of the fluid");
                    empty += 1;
                }
            }
            let n = cp.len();
            assert!(rho[n - 2] > 0.0 && rho[n - 1] == 0.0);
            assert!(
                empty > 30,
                "{empty} control particles beyond H of the fluid"
            );
            for threads in [2, 3] {
                let (r, o) = run(threads);
                assert!(
                    r.iter().zip(&rho).all(|(a, b)| a.to_bits() == b.to_bits()),
                    "eq. 9 on {threads} threads"
                );
                assert!(
                    o.iter()
                        .zip(&out)
                        .all(|(a, b)| a.to_array().map(f32::to_bits)
                            == b.to_array().map(f32::to_bits)),
                    "terms on {threads} threads"
                );
            }
        }
    }

    /// `H` and the kernel of the tests of the AVX2 loops against the plain ones; `None`
    /// where this CPU has no AVX2 (nothing to compare).
    #[cfg(target_arch = "x86_64")]
    fn wide_test_kernel() -> Option<(f32, CubicSpline)> {
        crate::simd::wide_available().then(|| (0.1, CubicSpline::new(0.1)))
    }

    /// The candidate loop in AVX2 instructions gives the plain loop's sums to the bit, for
    /// each combination of terms: candidates at every distance from the lanes (on a lane,
    /// within `H`, at `H` exactly, beyond), lanes repeated as a partial tile's are.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_wide_candidate_loop_is_the_plain_loop_to_the_bit() {
        let Some((h, k)) = wide_test_kernel() else {
            return;
        };
        let mut cp = cloud(600, Vec3::ZERO, 0.25, 7);
        let lanes = cloud(LANES, Vec3::ZERO, 0.04, 11);
        // A candidate on a lane (r = 0) and one at H from a lane along x.
        cp[3] = lanes[2];
        cp[5] = lanes[4] + Vec3::new(h, 0.0, 0.0);
        let cv = cloud(cp.len(), Vec3::new(0.1, -0.2, 0.3), 1.0, 13);
        let sc: Vec<f32> = (0..cp.len()).map(|i| 1.0 + (i % 7) as f32 * 0.1).collect();
        let set = control_set(&cp, &cv, &sc, h);
        let slots: Vec<u32> = (0..cp.len() as u32).collect();
        for repeat in [LANES, 5] {
            let p: [Vec3; LANES] = std::array::from_fn(|l| lanes[l.min(repeat - 1)]);
            let (px, py, pz) = (p.map(|v| v.x), p.map(|v| v.y), p.map(|v| v.z));
            let t = CandidateLanes {
                p: (&px, &py, &pz),
                h2: h * h,
                inv_w0: 1.0 / k.w(0.0),
            };
            fn both<const C: bool, const S: bool, const V: bool>(
                k: &CubicSpline,
                set: &ControlSet,
                slots: &[u32],
                t: &CandidateLanes,
            ) {
                let (mut plain, mut wide) = (LaneSums::default(), LaneSums::default());
                candidate_sums::<_, C, S, V>(k, set, slots, t, &mut plain);
                // SAFETY: `wide_available` found AVX2 on this CPU.
                unsafe { candidate_sums_avx2::<_, C, S, V>(k, set, slots, t, &mut wide) };
                let bits = |s: &LaneSums| {
                    let f = s.fa.iter().chain(&s.wv).chain([&s.sw, &s.best]);
                    let mut v: Vec<u32> = f.flat_map(|a| a.map(f32::to_bits)).collect();
                    v.extend(s.best_slot);
                    v
                };
                assert_eq!(bits(&plain), bits(&wide), "C {C}, S {S}, V {V}");
                assert!(
                    !C || plain.sw.iter().all(|&w| w > 0.0),
                    "every lane has candidates within H"
                );
            }
            both::<true, true, true>(&k, &set, &slots, &t);
            both::<true, false, false>(&k, &set, &slots, &t);
            both::<false, true, false>(&k, &set, &slots, &t);
            both::<false, false, true>(&k, &set, &slots, &t);
            both::<true, true, false>(&k, &set, &slots, &t);
            both::<false, true, true>(&k, &set, &slots, &t);
        }
    }

    /// Eq. 9's block sums in AVX2 instructions are the plain sums to the bit, for full and
    /// partial tiles, with candidates on a lane, at `H` exactly and beyond.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_wide_block_density_is_the_plain_one_to_the_bit() {
        let Some((h, k)) = wide_test_kernel() else {
            return;
        };
        let p: [Vec3; LANES] = cloud(LANES, Vec3::ZERO, 0.04, 3).try_into().unwrap();
        for seed in 0..20 {
            let mut c = cloud(LANES, Vec3::ZERO, 0.12, 100 + seed);
            c[1] = p[0];
            c[6] = p[3] - Vec3::new(0.0, h, 0.0);
            let x: Lanes = std::array::from_fn(|m| c[m].x);
            let y: Lanes = std::array::from_fn(|m| c[m].y);
            let z: Lanes = std::array::from_fn(|m| c[m].z);
            for n in [LANES, 3] {
                let plain = block_density(&k, (&x, &y, &z), &p, n, h * h);
                // SAFETY: `wide_available` found AVX2 on this CPU.
                let wide = unsafe { block_density_avx2(&k, (&x, &y, &z), &p, n, h * h) };
                assert_eq!(
                    plain.map(f32::to_bits),
                    wide.map(f32::to_bits),
                    "seed {seed}, n {n}"
                );
                assert!(plain[1] > 0.0, "the candidate on a lane has a sum");
            }
        }
    }

    #[test]
    fn tiled_terms_match_a_direct_sum() {
        // 0.1 m radius: about 75 control particles within H of a fluid particle here; the
        // denser case (4,000 in the 0.4 m cube, H = 0.2) needs several cluster pieces
        // per tile (more than 512 candidates).
        for (n_cp, h) in [(300, 0.1), (4000, 0.2)] {
            let k = CubicSpline::new(h);
            let (cp, cv, sc, fp, fv) = scene(n_cp, 2000);
            let set = &control_set(&cp, &cv, &sc, h);
            let mut out = vec![Vec3::ZERO; fp.len()];
            terms_at(&k, set, &fp, &fv, &ALL, &mut out, &[], &mut []);
            let mut springs = 0;
            for j in 0..fp.len() {
                let want = reference(&k, &cp, &cv, &sc, fp[j], fv[j], &ALL);
                let err = (out[j] - want).length();
                assert!(
                    err <= 1e-4 * want.length().max(1.0),
                    "particle {j}: {} against {want}",
                    out[j]
                );
                let nearest = cp
                    .iter()
                    .map(|q| (fp[j] - *q).length())
                    .fold(f32::INFINITY, f32::min);
                springs += (nearest > h && nearest < 2.0 * h) as usize;
            }
            assert!(
                springs > 20,
                "the spring's search within 2 H ran for {springs} particles"
            );
        }
    }

    #[test]
    fn terms_do_not_depend_on_the_tiles() {
        // Each particle alone (a tile of one), the whole array in cell order, and the array
        // reversed (other tiles): the same bits per particle.
        let h = 0.1;
        let k = CubicSpline::new(h);
        let (cp, cv, sc, fp, fv) = scene(300, 1500);
        let set = &control_set(&cp, &cv, &sc, h);
        let mut all = vec![Vec3::ZERO; fp.len()];
        terms_at(&k, set, &fp, &fv, &ALL, &mut all, &[], &mut []);
        let (rp, rv): (Vec<Vec3>, Vec<Vec3>) = (
            fp.iter().rev().copied().collect(),
            fv.iter().rev().copied().collect(),
        );
        let mut rev = vec![Vec3::ZERO; fp.len()];
        terms_at(&k, set, &rp, &rv, &ALL, &mut rev, &[], &mut []);
        for j in 0..fp.len() {
            let mut one = [Vec3::ZERO];
            terms_at(
                &k,
                set,
                &fp[j..=j],
                &fv[j..=j],
                &ALL,
                &mut one,
                &[],
                &mut [],
            );
            assert_eq!(
                one[0].to_array().map(f32::to_bits),
                all[j].to_array().map(f32::to_bits),
                "particle {j}"
            );
            assert_eq!(
                rev[fp.len() - 1 - j].to_array().map(f32::to_bits),
                all[j].to_array().map(f32::to_bits),
                "particle {j} reversed"
            );
        }
        let felt = all.iter().filter(|a| **a != Vec3::ZERO).count();
        assert!(felt > 500, "{felt} particles feel the set");
    }

    #[test]
    fn attraction_and_velocity_terms_match_hand_values() {
        let h = 0.1;
        let k = CubicSpline::new(h);
        // One control particle at the origin, fluid at 0.05 on x (q = 1/2: W~ = 1/4).
        let cp = [Vec3::ZERO];
        let vel = [Vec3::new(0.0, 2.0, 0.0)];
        let scale = [3.0];
        let set = &control_set(&cp, &vel, &scale, h);
        let fp = [Vec3::new(0.05, 0.0, 0.0)];
        let fv = [Vec3::new(1.0, 0.0, 0.0)];
        let mut out = [Vec3::ZERO];
        let coarse = Terms {
            w_a: 10.0,
            w_v: 4.0,
            zeta: 0.5,
            ..Default::default()
        };
        terms_at(&k, set, &fp, &fv, &coarse, &mut out, &[], &mut []);
        // zeta (w_a beta W~ (-x) + w_v W~ (v_i - v_j)) = 0.5 (10 3 0.25 (-1, 0, 0) + 4 0.25 (-1, 2, 0))
        let want = 0.5 * (Vec3::new(-7.5, 0.0, 0.0) + Vec3::new(-1.0, 2.0, 0.0));
        assert!((out[0] - want).length() < 1e-4, "{} against {want}", out[0]);
        // Outside H: nothing.
        let mut far = [Vec3::ZERO];
        terms_at(
            &k,
            set,
            &[Vec3::new(0.2, 0.0, 0.0)],
            &fv,
            &coarse,
            &mut far,
            &[],
            &mut [],
        );
        assert_eq!(far[0], Vec3::ZERO);
    }

    #[test]
    fn scalings_follow_eq_8_and_thuerey() {
        let rho = [0.0, 500.0, 1000.0, 2000.0];
        let mut b = [0.0; 4];
        fill_density_scaling(&rho, 1000.0, 100.0, &mut b);
        assert!((b[0] - 11.0).abs() < 1e-5 && (b[2] - (1.0 + 1000.0 / 1100.0)).abs() < 1e-5);
        assert!(
            b.windows(2).all(|w| w[1] < w[0]),
            "emptier must pull harder"
        );
        thuerey_scaling(&rho, 1000.0, &mut b);
        assert_eq!(b, [1.0, 0.5, 0.0, 0.0]);
    }

    #[test]
    fn spring_pulls_beyond_rest_distance_and_pushes_inside() {
        let h = 0.1;
        let k = CubicSpline::new(h);
        let cp = [Vec3::ZERO];
        let set = &control_set(&cp, &[Vec3::ZERO], &[1.0], h);
        // d0 = gamma / delta = 0.05.
        let (psi, gamma, delta) = (2.0, 5.0, 100.0);
        let mut out = [Vec3::ZERO; 3];
        let fp = [
            Vec3::new(0.08, 0.0, 0.0),
            Vec3::new(0.02, 0.0, 0.0),
            Vec3::new(0.05, 0.0, 0.0),
        ];
        let spring = Terms {
            spring: Some(spring(psi, gamma, delta)),
            ..Default::default()
        };
        terms_at(
            &k,
            set,
            &fp,
            &[Vec3::ZERO; 3],
            &spring,
            &mut out,
            &[],
            &mut [],
        );
        let f = |d: f32| 1.0 / (1.0 + (gamma - delta * d).exp());
        assert!(
            (out[0].x + psi * (2.0 * f(0.08) - 1.0)).abs() < 1e-5,
            "pull {}",
            out[0]
        );
        assert!(
            out[0].x < 0.0,
            "beyond d0 it pulls towards the control particle"
        );
        assert!(out[1].x > 0.0, "inside d0 it pushes away");
        assert!(out[2].length() < 1e-5, "no force at the rest distance");
    }

    #[test]
    fn spring_finds_the_nearest_up_to_two_h_and_nothing_beyond() {
        let h = 0.1;
        let k = CubicSpline::new(h);
        // Control particles at 0 and 0.5 on x: fluid at 0.17 (nearest 0, 1.7 H away, not
        // in the first block search), at 0.33 (nearest 0.5, 1.7 H) and at 0.25 + 0.21 on
        // y (2.3 H from both: no spring).
        let cp = [Vec3::ZERO, Vec3::new(0.5, 0.0, 0.0)];
        let set = &control_set(&cp, &[Vec3::ZERO; 2], &[1.0; 2], h);
        let fp = [
            Vec3::new(0.17, 0.0, 0.0),
            Vec3::new(0.33, 0.0, 0.0),
            Vec3::new(0.25, 0.21, 0.0),
        ];
        let spring = Terms {
            spring: Some(spring(2.0, 5.0, 100.0)),
            ..Default::default()
        };
        let mut out = [Vec3::ZERO; 3];
        terms_at(
            &k,
            set,
            &fp,
            &[Vec3::ZERO; 3],
            &spring,
            &mut out,
            &[],
            &mut [],
        );
        let f = 1.0 / (1.0 + (5.0f32 - 100.0 * 0.17).exp());
        let pull = 2.0 * (2.0 * f - 1.0);
        assert!(
            (out[0] - Vec3::new(-pull, 0.0, 0.0)).length() < 1e-4,
            "{}",
            out[0]
        );
        assert!(
            (out[1] - Vec3::new(pull, 0.0, 0.0)).length() < 1e-4,
            "{}",
            out[1]
        );
        assert_eq!(out[2], Vec3::ZERO);
    }

    /// The lane scan of the far centroids finds what a plain scan finds: the nearest
    /// point, the first of equally near ones, at every count around the lane width (the
    /// padding never wins), and nothing in an empty set.
    #[test]
    fn nearest_point_matches_a_plain_scan() {
        for n in [0usize, 1, 7, 8, 9, 31, 300] {
            let pts = cloud(n, Vec3::ZERO, 1.0, 7 + n as u32);
            let mut soa = SoaPoints::default();
            soa.resize(n);
            for (k, q) in pts.iter().enumerate() {
                (soa.x[k], soa.y[k], soa.z[k]) = (q.x, q.y, q.z);
            }
            for p in cloud(50, Vec3::ZERO, 3.0, 11) {
                let plain =
                    pts.iter()
                        .enumerate()
                        .fold(None, |best: Option<(f32, usize)>, (k, q)| {
                            let d2 = (p - *q).length_squared();
                            match best {
                                Some((b, _)) if b <= d2 => best,
                                _ => Some((d2, k)),
                            }
                        });
                assert_eq!(nearest_point(&soa, p), plain, "{n} points, query {p}");
            }
        }
        // Two points equally near (mirror images): the first wins.
        let mut soa = SoaPoints::default();
        soa.resize(10);
        for k in 0..10 {
            let x = if k % 2 == 0 { 1.0 } else { -1.0 };
            (soa.x[k], soa.y[k], soa.z[k]) = (x * (1.0 + (k / 2) as f32), 0.0, 0.0);
        }
        assert_eq!(nearest_point(&soa, Vec3::ZERO), Some((1.0, 0)));
    }

    /// The morph's splashed fluid is pulled back from any distance, towards its nearest
    /// control particle; other fluid as far away feels nothing.
    #[test]
    fn the_spring_pulls_the_morphs_own_fluid_back_from_any_distance() {
        let h = 0.1;
        let k = CubicSpline::new(h);
        let cp = [Vec3::ZERO, Vec3::new(0.5, 0.0, 0.0)];
        let mut set = control_set(&cp, &[Vec3::ZERO; 2], &[1.0; 2], h);
        // Two control particles in two cells of 2 H: the centroids are the particles.
        set.prepare_far(h);
        let set = &set;
        // 4 H from the origin (4.6 H from the other), then 11 H away outside the set's
        // bounds, then within H (the ordinary spring).
        let fp = [
            Vec3::new(0.2, 0.35, 0.0),
            Vec3::new(-0.8, 0.6, 0.5),
            Vec3::new(0.05, 0.0, 0.0),
        ];
        let spring = Terms {
            spring: Some(spring(2.0, 5.0, 100.0)),
            ..Default::default()
        };
        let pull = |p: Vec3, q: Vec3| {
            let d = p.distance(q);
            let f = 1.0 / (1.0 + (5.0f32 - 100.0 * d).exp());
            2.0 * (2.0 * f - 1.0) / d * (q - p)
        };
        let mut strangers = [Vec3::ZERO; 3];
        terms_at(
            &k,
            set,
            &fp,
            &[Vec3::ZERO; 3],
            &spring,
            &mut strangers,
            &[],
            &mut [],
        );
        let mut members = [Vec3::ZERO; 3];
        let marked = [true; 3];
        let mut near = [false; 3];
        terms_at(
            &k,
            set,
            &fp,
            &[Vec3::ZERO; 3],
            &spring,
            &mut members,
            &marked,
            &mut near,
        );
        // Only the third has a control particle within 2 H (for the next step's marks).
        assert_eq!(near, [false, false, true]);
        assert_eq!(strangers[..2], [Vec3::ZERO; 2]);
        for (i, want) in [pull(fp[0], cp[0]), pull(fp[1], cp[0]), pull(fp[2], cp[0])]
            .into_iter()
            .enumerate()
        {
            assert!(
                (members[i] - want).length() < 1e-4,
                "{i}: {} against {want}",
                members[i]
            );
        }
        // Within 2 H membership changes nothing.
        assert_eq!(members[2], strangers[2]);
    }

    /// The filled sum is the lattice sum on average, and the hold carries its acceleration
    /// in full inside a filled lattice and on its surface, in part just outside it, and
    /// not at all beyond `H`.
    #[test]
    fn gravity_hold_carries_covered_fluid_only() {
        let (s, h) = (0.02f32, 0.04f32);
        let k = CubicSpline::new(h);
        let full = filled_kernel_sum(&k, s);
        // For the cubic spline `integral W~ = pi H^3 / 8`: pi at H = 2 s.
        assert!((full - std::f32::consts::PI).abs() < 1e-3, "{full}");
        // A lattice of 9^3 control particles around the origin.
        let mut cp = Vec::new();
        for i in -4..=4 {
            for j in -4..=4 {
                for l in -4..=4 {
                    cp.push(Vec3::new(i as f32, j as f32, l as f32) * s);
                }
            }
        }
        let lattice_sum = |p: Vec3| {
            cp.iter()
                .map(|q| k.w(p.distance(*q)) / k.w(0.0))
                .sum::<f32>()
        };
        // The lattice sum at a few points inside, against the average.
        let inside = [
            Vec3::ZERO,
            Vec3::splat(0.5 * s),
            Vec3::new(0.3, 0.1, 0.7) * s,
        ];
        for p in inside {
            assert!(
                (lattice_sum(p) / full - 1.0).abs() < 0.1,
                "{p}: {}",
                lattice_sum(p)
            );
        }
        let set = &control_set(&cp, &vec![Vec3::ZERO; cp.len()], &vec![1.0; cp.len()], h);
        let a = Vec3::new(0.0, 9.81, 0.0);
        let terms = Terms {
            hold: Some(Hold {
                acceleration: a,
                filled_sum: full,
            }),
            ..Default::default()
        };
        let edge = 4.0 * s;
        let fluid = [
            Vec3::ZERO,
            Vec3::splat(0.5 * s),
            Vec3::new(edge, 0.0, 0.0),
            Vec3::new(edge + 0.5 * h, 0.0, 0.0),
            Vec3::new(edge + 1.01 * h, 0.0, 0.0),
        ];
        let mut out = [Vec3::ZERO; 5];
        terms_at(
            &k,
            set,
            &fluid,
            &[Vec3::ZERO; 5],
            &terms,
            &mut out,
            &[],
            &mut [],
        );
        for (p, o) in fluid.iter().zip(&out) {
            let want = (2.0 * lattice_sum(*p) / full).min(1.0) * a;
            assert!((*o - want).length() < 1e-4, "{p}: {o} against {want}");
        }
        assert!(out[..3].iter().all(|o| *o == a), "{out:?}");
        assert!(
            out[3].y > 0.1 * a.y && out[3].y < 0.9 * a.y,
            "outside: {}",
            out[3]
        );
        assert_eq!(out[4], Vec3::ZERO);
    }

    #[test]
    fn velocity_constraint_and_control_density() {
        let h = 0.1;
        let k = CubicSpline::new(h);
        let cp = [Vec3::new(-0.02, 0.0, 0.0), Vec3::new(0.02, 0.0, 0.0)];
        let vel = [Vec3::new(1.0, 0.0, 0.0), Vec3::new(3.0, 0.0, 0.0)];
        let set = &control_set(&cp, &vel, &[1.0; 2], h);
        // Fluid midway: equal weights, dv = 2; E = eta (2 - 0.5).
        let mut out = [Vec3::ZERO];
        let vc = Terms {
            eta: Some(4.0),
            ..Default::default()
        };
        terms_at(
            &k,
            set,
            &[Vec3::ZERO],
            &[Vec3::new(0.5, 0.0, 0.0)],
            &vc,
            &mut out,
            &[],
            &mut [],
        );
        assert!((out[0].x - 6.0).abs() < 1e-4, "{}", out[0]);
        // All four at once add up to the four alone (one fused pass).
        let all = Terms {
            w_a: 3.0,
            w_v: 2.0,
            zeta: 1.5,
            spring: Some(spring(2.0, 5.0, 100.0)),
            eta: Some(4.0),
            hold: Some(Hold {
                acceleration: Vec3::new(0.0, 9.81, 0.0),
                filled_sum: 3.0,
            }),
        };
        let p = [Vec3::new(0.01, 0.03, -0.02)];
        let v = [Vec3::new(0.5, -0.2, 0.1)];
        let mut together = [Vec3::ZERO];
        terms_at(&k, set, &p, &v, &all, &mut together, &[], &mut []);
        let mut apart = [Vec3::ZERO];
        for t in [
            Terms {
                w_a: 3.0,
                w_v: 2.0,
                zeta: 1.5,
                ..Default::default()
            },
            Terms {
                spring: all.spring,
                ..Default::default()
            },
            Terms {
                eta: all.eta,
                ..Default::default()
            },
            Terms {
                hold: all.hold,
                ..Default::default()
            },
        ] {
            terms_at(&k, set, &p, &v, &t, &mut apart, &[], &mut []);
        }
        assert!((together[0] - apart[0]).length() < 1e-4 * apart[0].length().max(1.0));
        // Density of two fluid particles at one control particle: m (W(0) + W(0.05)).
        let fluid = [Vec3::ZERO, Vec3::new(0.05, 0.0, 0.0)];
        let fg = grid(&fluid, h);
        let mut rho = [0.0];
        control_density(&k, &[Vec3::ZERO], &fg, 2.0, &mut rho);
        let want = 2.0 * (k.w(0.0) + k.w(0.05));
        assert!((rho[0] - want).abs() / want < 1e-5);
    }

    /// Eq. 9 against a direct sum at control particles inside, at and beyond the fluid's
    /// bounds: just inside `H` of the outermost fluid particle the density is that
    /// particle's weight, not zero (the skip far from the fluid drops nothing), and from
    /// `H` on it is exactly zero.
    #[test]
    fn control_density_across_the_fluids_bounds() {
        let h = 0.1;
        let k = CubicSpline::new(h);
        let fluid = cloud(500, Vec3::ZERO, 0.2, 21);
        let fg = grid(&fluid, h);
        let x_max = fluid.iter().map(|p| p.x).fold(f32::NEG_INFINITY, f32::max);
        let outer = *fluid
            .iter()
            .find(|p| p.x == x_max)
            .expect("a point at the max");
        let mut cp = cloud(200, Vec3::ZERO, 0.45, 22);
        cp.push(outer + Vec3::new(0.99 * h, 0.0, 0.0));
        cp.push(outer + Vec3::new(1.01 * h, 0.0, 0.0));
        let mut rho = vec![0.0; cp.len()];
        control_density(&k, &cp, &fg, 2.0, &mut rho);
        let mut outside = 0;
        for (c, r) in cp.iter().zip(&rho) {
            let want: f64 = fluid
                .iter()
                .map(|q| 2.0 * k.w((*c - *q).length()) as f64)
                .sum();
            assert!(
                (*r as f64 - want).abs() <= 1e-5 * want.max(1.0),
                "{c}: {r} against {want}"
            );
            outside += (want == 0.0) as usize;
            if want == 0.0 {
                assert_eq!(*r, 0.0);
            }
        }
        assert!(
            outside > 20,
            "{outside} control particles beyond H of the fluid"
        );
        let n = cp.len();
        assert!(rho[n - 2] > 0.0 && rho[n - 1] == 0.0);
    }
}
