//! Divergence-free SPH (Bender & Koschier 2015, 2017), in the formulation of SPlisHSPlasH:
//! velocities are corrected directly, stiffness values `kappa` are solved by Jacobi-style
//! iterations (every particle reads only last-iteration values, so the result does not
//! depend on the thread count).
//!
//! Sign conventions (derived in the module's tests): with `V = m / rho_0` and
//! `kappa_i = p_i rho_0 / rho_i^2`, a pressure step is
//! `dv_i = -dt sum_j V (kappa_i + kappa_j) grad W_ij - dt kappa_i sum_b V_b grad W_ib`
//! (Akinci boundary coupling). Mirroring the pressure onto the boundary (factor 2 on the
//! boundary term) was tried and pumps energy into a resting tank; it is not used.

use crate::kernel::{Lanes, SphKernel};
use crate::simd::LANES;
use crate::sph::SphContext;
use glam::Vec3;
use serde::{Deserialize, Serialize};

/// What the DFSPH solver keeps per fluid neighbour pair for one step, so that its
/// iterations read the kernel gradient instead of re-evaluating it (positions do not move
/// during the solves). Measured by `cargo bench --bench dam_break -- memory` (150k
/// particles, 2 threads; README, "Memory").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum PairCache {
    /// `V grad W_ij` (12 bytes a pair, each pair once): fastest.
    #[default]
    Vector,
    /// The gradient's radial factor `s_ij`, `V grad W_ij = s_ij (x_i - x_j)` (4 bytes a
    /// pair, each pair once): about 125 bytes per particle less than `Vector`, the step
    /// about 5 % slower (`cargo bench --bench dam_break -- memory`).
    Radial,
    /// Nothing: the solver re-evaluates every gradient in every iteration, about 1.9x
    /// slower than `Vector` for 190 bytes per particle less.
    Off,
}

impl PairCache {
    /// Whether the density sweep also keeps each pair's `W_ij` for a scene's XSPH
    /// ([`DfsphState::pair_kernel`]): with `Vector`, the speed setting, only; `Radial` and
    /// `Off` are there to save memory.
    pub fn keeps_kernel_values(self) -> bool {
        self == PairCache::Vector
    }
}

/// Per-particle scratch of the DFSPH solver (allocated only for DFSPH scenes).
#[derive(Debug, Clone, Default, bevy::prelude::Resource)]
pub struct DfsphState {
    /// The DFSPH factor `alpha_i = 1 / (|sum V grad W|^2 + sum |V grad W|^2)` (m^2).
    pub factor: Vec<f32>,
    /// The density rates of the last sweep over the velocities (1/s, before a solve makes
    /// its predicted density ratio or its rate of them: [`pressure_solve`],
    /// [`divergence_solve`]); each stiffness update clears them once it has read them.
    pub density_adv: Vec<f32>,
    /// Stiffness of the current iteration.
    pub kappa: Vec<f32>,
    /// Stiffness summed over the pressure iterations of the step: `p = kappa rho^2 / rho_0`.
    /// Kept between steps (and reordered with the particles) to warm-start the next solve.
    pub kappa_sum: Vec<f32>,
    /// Stiffness summed over the divergence iterations, kept for the warm start.
    pub kappa_v_sum: Vec<f32>,
    /// `sum_b V_b grad W_ib` per particle for the step (the boundary is static, so its
    /// whole contribution to a solve is this one vector).
    pub boundary_gradient: Vec<Vec3>,
    /// Whether any particle's [`DfsphState::boundary_gradient`] is nonzero (set with it):
    /// where none is, no particle is at a wall and the pressure solve skips its bound on
    /// the worst compression at the walls (a pass over the particles a solve) at no change.
    pub at_walls: bool,
    /// The implicit walls' `psi` at each particle for the step (empty without them): the
    /// solves predict the walls' density after the step from the walls themselves,
    /// `psi(x_i + dt v_i) - psi(x_i)`, rather than from the gradient at `x_i`.
    pub wall_psi: Vec<f32>,
    /// `V grad W_ij` per fluid pair taken once (`j > i`; `grad W_ji = -grad W_ij`),
    /// aligned with [`crate::grid::NeighbourLists::later_range`] ([`PairCache::Vector`];
    /// empty otherwise).
    pub pair_gradient: Vec<Vec3>,
    /// `s_ij` per fluid pair taken once with `V grad W_ij = s_ij (x_i - x_j)` (the
    /// gradient of a radial kernel is its offset scaled), aligned like `pair_gradient`
    /// ([`PairCache::Radial`]; empty otherwise).
    pub pair_radial: Vec<f32>,
    /// `W_ij` per fluid pair taken once, aligned like `pair_gradient`, for the XSPH
    /// viscosity of the same step (filled only where the scene has XSPH and the
    /// [`PairCache::Vector`] cache, the speed setting: [`density_and_pair_gradients`]'s
    /// `keep_kernel`; empty otherwise).
    pub pair_kernel: Vec<f32>,
    /// The [`crate::grid::NeighbourLists::generation`] and the cache that `factor`,
    /// `boundary_gradient` and the pair cache were filled for (`None`: not filled).
    pub filled_for: Option<(u64, PairCache)>,
    /// Per-particle sums of the pass that fills them.
    pub factor_sums: Vec<FactorSums>,
    /// Whether the divergence solve of the step constrains each particle (enough
    /// neighbours, the boundary's included): decided once at the solve's start, since the
    /// count of the implicit walls is a sample of their volume, which every iteration's
    /// rates and error would otherwise take again.
    pub constrained: Vec<bool>,
}

impl DfsphState {
    /// Sizes the buffers for `n` particles (no allocation once grown).
    pub fn resize(&mut self, n: usize) {
        self.factor.resize(n, 0.0);
        self.density_adv.resize(n, 0.0);
        self.kappa.resize(n, 0.0);
        self.kappa_sum.resize(n, 0.0);
        self.kappa_v_sum.resize(n, 0.0);
        self.boundary_gradient.resize(n, Vec3::ZERO);
        self.constrained.resize(n, false);
    }

    /// Bytes held by the buffers (capacity).
    pub fn heap_bytes(&self) -> usize {
        (self.factor.capacity()
            + self.density_adv.capacity()
            + self.kappa.capacity()
            + self.kappa_sum.capacity()
            + self.kappa_v_sum.capacity()
            + self.wall_psi.capacity()
            + self.pair_radial.capacity()
            + self.pair_kernel.capacity())
            * 4
            + (self.boundary_gradient.capacity() + self.pair_gradient.capacity()) * 12
            + self.factor_sums.capacity() * std::mem::size_of::<FactorSums>()
            + self.constrained.capacity()
    }

    /// The kernel values [`DfsphState::pair_kernel`] where they were filled for `lists`
    /// (the current lists of the fluid), else `None`.
    pub fn pair_kernel_for(&self, lists: &crate::grid::NeighbourLists) -> Option<&[f32]> {
        let filled = self.filled_for.map(|(g, _)| g) == Some(lists.generation());
        (filled && !self.pair_kernel.is_empty() && self.pair_kernel.len() == lists.later_pairs())
            .then_some(&self.pair_kernel[..])
    }
}

/// Per-particle sums over the fluid pairs of the pass that fills the pair gradients (each
/// pair once, added to both ends).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FactorSums {
    /// `sum_j W_ij` (including `W(0)`), the fluid part of the density over the mass; after
    /// the pass the density itself (boundary included).
    pub kernel: f32,
    /// `sum_j V grad W_ij`.
    pub gradient: Vec3,
    /// `sum_j |V grad W_ij|^2`.
    pub gradient_sq: f32,
    /// The number of fluid neighbours (on both sides: the lists hold each pair once).
    pub neighbours: u32,
}

/// Jacobi relaxation of the stiffness increments.
pub const RELAXATION: f32 = 0.5;

/// The pressure solve also runs until no particle at a wall (within the support of a wall:
/// a nonzero walls' gradient) has a predicted compression over this many times the
/// tolerance on the average (0.5 % at the default 0.05 %). The average alone let a few
/// particles pressed hard into a wall close in: a handful move the average of thousands
/// little. Particles away from the walls are not bounded (they cross nothing, and the
/// bound on them cost the Table 1 morphs 1.3-1.8 more iterations a step). Bundled dam break (DFSPH, 1 s, implicit walls predicted at the
/// moved position): position guard corrections 64 with the average alone, 0 with this
/// bound; without the moved-position prediction 105 and 35 (README, "SPH validation").
pub const WORST_COMPRESSION: f32 = 10.0;

/// The longest move, over the support, for which the pressure solve takes the implicit
/// walls' density at the moved position (a CFL step of 0.4 d is 0.2 h at h = 2 d);
/// longer ones use the tangent.
pub const MOVED_WALL_REACH: f32 = 0.25;

/// How the stiffness updates of both solves follow each other (scene
/// `performance.solver_iteration`). Every variant stops at the same tolerances, so the
/// solves end as close to rest density as before; they differ in how many iterations
/// that takes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum SolverIteration {
    /// Relaxed Jacobi: each update is the last one plus [`RELAXATION`] times the
    /// diagonal estimate (Bender & Koschier's DFSPH update).
    Jacobi,
    /// The Jacobi update accelerated by Chebyshev semi-iteration (Wang 2015, "A Chebyshev
    /// Semi-Iterative Approach for Accelerating Projective and Position-based Dynamics"):
    /// `kappa_{k+1} = omega_{k+1} (jacobi(kappa_k) - kappa_{k-1}) + kappa_{k-1}`, clamped at
    /// zero, with `omega = 1` for the first update (the first two in the pressure solve),
    /// then `2 / (2 - rho^2)`, then `omega_{k+1} = 4 / (4 - rho^2 omega_k)`. The recurrence
    /// restarts whenever an iteration raises the solve's error. It needs no memory:
    /// `kappa_{k-1}` is the total less the last increment.
    Chebyshev {
        /// The estimate `rho` of the Jacobi iteration's spectral radius, in (0, 1). 0.85
        /// took the fewest iterations over the bundled scenes (README, "DFSPH
        /// iterations"); a deep resting tank converges faster with 0.95.
        spectral_radius: f32,
    },
}

impl Default for SolverIteration {
    fn default() -> Self {
        SolverIteration::Chebyshev {
            spectral_radius: 0.85,
        }
    }
}

/// Plain updates of the pressure solve before its Chebyshev recurrence begins (Wang also
/// delays it), at the start and after each restart: so a solve of two iterations (a loose
/// tolerance's usual count, `quality: Preview`) is plain Jacobi. Accelerating its second
/// update left a resting tank's pressure per depth at 0.60 `rho_0 g` against Jacobi's 0.99
/// (`cargo bench --bench tradeoff -- quality`); the longer solves gain as much with it.
/// The divergence solve begins at once: delayed there too, particles of the DFSPH
/// hydrostatic test's tank crossed its walls (32 position corrections, against none).
const PRESSURE_PLAIN_FIRST: u32 = 1;

/// The weights `omega` of a solve's updates ([`SolverIteration`]).
#[derive(Debug, Clone, Copy)]
struct Weights {
    /// `rho^2` (0: plain Jacobi, every weight 1).
    rho2: f32,
    /// Plain updates (weight 1) at each (re)start before the recurrence begins.
    plain_first: u32,
    /// Updates since the last (re)start.
    k: u32,
    omega: f32,
}

impl Weights {
    /// The weights of `iteration`, the recurrence beginning after `plain_first` plain
    /// updates.
    fn new(iteration: SolverIteration, plain_first: u32) -> Self {
        let rho = match iteration {
            SolverIteration::Jacobi => 0.0,
            SolverIteration::Chebyshev { spectral_radius } => spectral_radius,
        };
        Self {
            rho2: rho * rho,
            plain_first,
            k: 0,
            omega: 1.0,
        }
    }

    /// The weight of the next update.
    fn next(&mut self) -> f32 {
        self.omega = match self.k.checked_sub(self.plain_first) {
            None | Some(0) => 1.0,
            Some(1) => 2.0 / (2.0 - self.rho2),
            Some(_) => 4.0 / (4.0 - self.rho2 * self.omega),
        };
        self.k += 1;
        self.omega
    }

    /// The next update is a plain one again.
    fn restart(&mut self) {
        self.k = 0;
    }
}

/// One stiffness update of a solve, weighted `omega` ([`SolverIteration`]): per particle,
/// the relaxed Jacobi total `max(total + step, 0)` from the rate the last sweep left in
/// `density_adv`, which `step(start, rates)` turns into the steps in place for a run of
/// particles from `start` (the steps include [`RELAXATION`]; a run at a time, so the
/// solve's arrays are looked up once a run, not once a particle), accelerated unless
/// `omega` is 1; `density_adv` is then cleared, for the next sweep. `kappa` becomes the
/// increment (read by the next [`apply_kappa`]; on entry it is the last one, so
/// `total - kappa` is the total before the last update).
fn update_stiffness(
    kappa: &mut [f32],
    total: &mut [f32],
    density_adv: &mut [f32],
    omega: f32,
    step: impl Fn(usize, &mut [f32]) + Sync + Send,
) {
    let run = crate::parallel::ELEMENTS_PER_TASK;
    crate::parallel::for_each_part_mut3(kappa, total, density_adv, run, |start, k, ks, adv| {
        step(start, adv);
        for ((k, ks), adv) in k.iter_mut().zip(ks).zip(adv) {
            let jacobi = (*ks + *adv).max(0.0);
            let new = if omega == 1.0 {
                jacobi
            } else {
                let before = *ks - *k;
                (omega * (jacobi - before) + before).max(0.0)
            };
            *k = new - *ks;
            *ks = new;
            *adv = 0.0;
        }
    });
}

/// When a solve stops, and how it iterates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolveSettings {
    /// The average error to reach (%: density error, or density change per step).
    pub tolerance_percent: f32,
    /// Iterations run even where the error is already below the tolerance.
    pub min_iterations: u32,
    /// The iteration cap.
    pub max_iterations: u32,
    /// How the stiffness updates follow each other.
    pub iteration: SolverIteration,
}

/// Outcome of one solve.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SolveReport {
    /// Iterations run.
    pub iterations: u32,
    /// Final average error (%: density error, or density change per step).
    pub error_percent: f32,
}

/// The DFSPH factor `alpha_i = 1 / (|sum_j V grad W_ij + sum_b V_b grad W_ib|^2 + sum_j |V grad W_ij|^2)`,
/// and the step's gradient data: `sum_b V_b grad W_ib` per particle, and per pair taken
/// once `V grad W_ij` or its radial factor as `cache` says (positions do not move during
/// the solves). Where [`density_and_pair_gradients`] already filled them for the current
/// lists and this cache, nothing is done.
pub fn compute_factor<K: SphKernel>(ctx: &SphContext<K>, state: &mut DfsphState, cache: PairCache) {
    if state.filled_for != Some((ctx.fluid_nb.generation(), cache)) {
        fill(ctx, state, cache, false, None);
    }
}

/// The density (the same sums in the same order as [`crate::density::compute_density`],
/// so the same bits) and everything [`compute_factor`] computes, in one sweep over the
/// pairs, each pair once: both read the same neighbours and distances. [`compute_factor`]
/// then finds them filled for the current lists and does nothing. With `keep_kernel`,
/// where the cache [`PairCache::keeps_kernel_values`], the sweep also keeps each pair's
/// `W_ij` in [`DfsphState::pair_kernel`], for the step's XSPH viscosity.
pub fn density_and_pair_gradients<K: SphKernel>(
    ctx: &SphContext<K>,
    state: &mut DfsphState,
    cache: PairCache,
    keep_kernel: bool,
    density: &mut [f32],
) {
    fill(ctx, state, cache, keep_kernel, Some(density));
}

/// `1 / sum_sq`, or 0 for a lone particle (no neighbours to push against).
#[inline]
fn factor_of<K: SphKernel>(ctx: &SphContext<K>, sum_sq: f32) -> f32 {
    let h = ctx.kernel.support();
    if sum_sq > 1e-6 / (h * h) {
        1.0 / sum_sq
    } else {
        0.0
    }
}

/// [`density_and_pair_gradients`], the density only where asked for.
fn fill<K: SphKernel>(
    ctx: &SphContext<K>,
    state: &mut DfsphState,
    cache: PairCache,
    keep_kernel: bool,
    density: Option<&mut [f32]>,
) {
    let k = ctx.kernel;
    let nb = ctx.fluid_nb;
    state.resize(nb.len());
    let DfsphState {
        factor,
        boundary_gradient,
        pair_gradient,
        pair_radial,
        pair_kernel,
        filled_for,
        factor_sums,
        wall_psi,
        at_walls,
        ..
    } = state;
    let pairs = nb.later_pairs();
    if keep_kernel && cache.keeps_kernel_values() {
        crate::parallel::resize_with_headroom(pair_kernel, pairs, 0.0);
    } else {
        pair_kernel.clear();
    }
    factor_sums.resize(nb.len(), FactorSums::default());
    let start = FactorSums {
        kernel: k.w_zero(),
        ..FactorSums::default()
    };
    crate::parallel::for_each_mut(factor_sums, |_, s| *s = start);
    // What each cache stores of a pair, and the gradient the solves will rebuild from it.
    match cache {
        PairCache::Vector => {
            pair_radial.clear();
            crate::parallel::resize_with_headroom(pair_gradient, pairs, Vec3::ZERO);
            sum_pairs(ctx, factor_sums, pair_gradient, pair_kernel);
        }
        PairCache::Radial => {
            pair_gradient.clear();
            crate::parallel::resize_with_headroom(pair_radial, pairs, 0.0);
            sum_pairs(ctx, factor_sums, pair_radial, pair_kernel);
        }
        PairCache::Off => {
            pair_gradient.clear();
            pair_radial.clear();
            // Nothing kept: a per-pair array of `()` holds no memory.
            let mut none = vec![(); pairs];
            sum_pairs(ctx, factor_sums, &mut none, &mut []);
        }
    }
    // The boundary's kernel values and gradients in one loop; `kernel` becomes the density.
    // With the implicit walls the boundary's kernel sum is their psi (a scene has one kind
    // of wall: no boundary particles beside them), kept for the pressure solve.
    debug_assert!(ctx.walls.is_empty() || ctx.boundary_position.is_empty());
    // Set where a particle has a nonzero boundary gradient (an OR: the same whatever the
    // order).
    let any_wall = std::sync::atomic::AtomicBool::new(false);
    let mark = |g: Vec3| {
        if g != Vec3::ZERO {
            any_wall.store(true, std::sync::atomic::Ordering::Relaxed);
        }
    };
    if ctx.walls.is_empty() {
        wall_psi.clear();
        crate::parallel::for_each_mut2(boundary_gradient, factor_sums, |i, gb, s| {
            let (b, g) = ctx.boundary_sums(i);
            *gb = g;
            mark(g);
            s.kernel = ctx.mass * s.kernel + ctx.rest_density * b;
        });
    } else {
        crate::parallel::resize_with_headroom(wall_psi, nb.len(), 0.0);
        crate::parallel::for_each_mut3(boundary_gradient, factor_sums, wall_psi, |i, gb, s, w| {
            let (b, g) = ctx.boundary_sums(i);
            *gb = g;
            mark(g);
            *w = b;
            s.kernel = ctx.mass * s.kernel + ctx.rest_density * b;
        });
    }
    *at_walls = any_wall.into_inner();
    let (sums, gbs): (&[FactorSums], &[Vec3]) = (factor_sums, boundary_gradient);
    let factor_at = |i: usize| {
        let s = sums[i];
        factor_of(ctx, s.gradient_sq + (s.gradient + gbs[i]).length_squared())
    };
    match density {
        Some(density) => crate::parallel::for_each_mut2(density, factor, |i, rho, a| {
            *rho = sums[i].kernel;
            *a = factor_at(i);
        }),
        None => crate::parallel::for_each_mut(factor, |i, a| *a = factor_at(i)),
    }
    *filled_for = Some((nb.generation(), cache));
}

/// The fluid part of [`fill`]: each pair once, its kernel value and gradient added to the
/// sums of both ends (`grad W_ji = -grad W_ij`), what `U` keeps of the gradient written
/// to the pair's slot, and the kernel value to its slot of `kernel` unless that is empty.
fn sum_pairs<K: SphKernel, U: PairStore>(
    ctx: &SphContext<K>,
    sums: &mut [FactorSums],
    stored: &mut [U],
    kernel: &mut [f32],
) {
    if kernel.is_empty() {
        sum_pairs_keeping::<K, U, false>(ctx, sums, stored, kernel);
    } else {
        sum_pairs_keeping::<K, U, true>(ctx, sums, stored, kernel);
    }
}

/// [`sum_pairs`], the kernel values kept where `KEEP` (a loop of each kind).
fn sum_pairs_keeping<K: SphKernel, U: PairStore, const KEEP: bool>(
    ctx: &SphContext<K>,
    sums: &mut [FactorSums],
    stored: &mut [U],
    kernel: &mut [f32],
) {
    let (k, v, position) = (ctx.kernel, ctx.rest_volume(), ctx.position);
    let nb = ctx.fluid_nb;
    crate::parallel::scatter_later_pair_runs(sums, stored, kernel, nb, |run, sums, at, out, ws| {
        sum_later_run::<K, U, KEEP>(k, v, position, nb, run, sums, at, out, ws);
    });
}

/// What the density sweep keeps of a pair's gradient `V grad W_ij` (one type per
/// [`PairCache`]), and how it makes it from the kernel's lanes.
trait PairStore: Send + Copy {
    /// `V grad W_ij` of `LANES` offsets `(x, y, z)` with lengths `r`, and what is kept of
    /// each: the stored value is made by [`PairStore::keep`] from the gradient and its
    /// radial factor `s` (where the cache stores it).
    fn lanes<K: SphKernel>(k: K, v: f32, x: &Lanes, y: &Lanes, z: &Lanes, r: &Lanes) -> [Lanes; 5];
    /// The stored value of a pair from its gradient and radial factor.
    fn keep(g: Vec3, s: f32) -> Self;
}

impl PairStore for Vec3 {
    #[inline(always)]
    fn lanes<K: SphKernel>(k: K, v: f32, x: &Lanes, y: &Lanes, z: &Lanes, r: &Lanes) -> [Lanes; 5] {
        let [w, gx, gy, gz] = k.w_grad_lanes(x, y, z, r);
        let scale = |g: Lanes| g.map(|g| v * g);
        [w, scale(gx), scale(gy), scale(gz), [0.0; LANES]]
    }
    #[inline(always)]
    fn keep(g: Vec3, _: f32) -> Self {
        g
    }
}

impl PairStore for f32 {
    /// `s = V grad W(X, r).x`, the gradient `s x`.
    #[inline(always)]
    fn lanes<K: SphKernel>(k: K, v: f32, x: &Lanes, y: &Lanes, z: &Lanes, r: &Lanes) -> [Lanes; 5] {
        let [w, unit, _, _] = k.w_grad_lanes(&[1.0; LANES], &[0.0; LANES], &[0.0; LANES], r);
        let s = unit.map(|u| v * u);
        let mut g = [[0.0; LANES]; 3];
        for l in 0..LANES {
            (g[0][l], g[1][l], g[2][l]) = (s[l] * x[l], s[l] * y[l], s[l] * z[l]);
        }
        [w, g[0], g[1], g[2], s]
    }
    #[inline(always)]
    fn keep(_: Vec3, s: f32) -> Self {
        s
    }
}

impl PairStore for () {
    #[inline(always)]
    fn lanes<K: SphKernel>(k: K, v: f32, x: &Lanes, y: &Lanes, z: &Lanes, r: &Lanes) -> [Lanes; 5] {
        <Vec3 as PairStore>::lanes(k, v, x, y, z, r)
    }
    #[inline(always)]
    fn keep(_: Vec3, _: f32) -> Self {}
}

crate::wide_fn! {
    /// [`sum_later`] of the particles of `run`, in order, their pairs' slots from
    /// `seg_start` on in `out` and `ws` (one call a chunk, compiled wide, as the solver
    /// sweeps are).
    #[allow(clippy::too_many_arguments)] // one chunk's sweep
    fn sum_later_run<K: SphKernel, U: PairStore> [const KEEP: bool] (
        k: K,
        v: f32,
        position: &[Vec3],
        nb: &crate::grid::NeighbourLists,
        run: std::ops::Range<usize>,
        sums: &mut crate::parallel::Window<FactorSums>,
        seg_start: usize,
        out: &mut [U],
        ws: &mut [f32],
    ) -> () {
        for (i, at, later, ahead) in nb.later_run(run).ahead() {
            let r = at - seg_start..at - seg_start + later.len();
            let ws = if KEEP { &mut ws[r.clone()] } else { &mut [] };
            sum_later::<K, U, KEEP>(k, v, position, i, later, ahead, sums, &mut out[r], ws);
        }
    }
}

/// The pairs of `i` taken once (`later`, their slots `out` and `ws`): each one's kernel
/// value and `V grad W_ij` added to the sums of both ends, what `U` keeps of the
/// gradient written to its slot of `out`, and the kernel value to its slot of `ws`
/// where `KEEP`. The kernel is evaluated `LANES` pairs at a time, each block's
/// positions loaded for all its lanes from `ahead` (the list and what follows it,
/// [`crate::grid::LaterAhead`]) where it reaches: a load and a branch a lane made the
/// sweep's loop about 11 % slower (one-thread samples at Fig. 7). The sums take the pairs
/// one by one in list order (the same bits as one pair at a time).
#[allow(clippy::too_many_arguments)] // one particle's sweep, inlined into its chunk's
#[inline(always)]
fn sum_later<K: SphKernel, U: PairStore, const KEEP: bool>(
    k: K,
    v: f32,
    position: &[Vec3],
    i: usize,
    later: &[u32],
    ahead: &[u32],
    sums: &mut crate::parallel::Window<FactorSums>,
    out: &mut [U],
    ws: &mut [f32],
) {
    let xi = position[i];
    let mut own = FactorSums::default();
    for (b, js) in later.chunks(LANES).enumerate() {
        let (mut x, mut y, mut z) = ([0.0; LANES], [0.0; LANES], [0.0; LANES]);
        // The block's indices whole where `ahead` holds them (lanes past the list's end
        // then hold other valid indices, their results dropped), else with `i` there.
        let start = b * LANES;
        let idx: [u32; LANES] = match ahead.get(start..start + LANES) {
            Some(whole) => whole.try_into().unwrap(),
            None => std::array::from_fn(|l| if l < js.len() { js[l] } else { i as u32 }),
        };
        for l in 0..LANES {
            let d = xi - position[idx[l] as usize];
            (x[l], y[l], z[l]) = (d.x, d.y, d.z);
        }
        // `Vec3::length`'s sum, `(x x + y y) + z z`, written out in lanes: the same
        // bits, one vector square root for the block.
        let r: [f32; LANES] =
            std::array::from_fn(|l| (x[l] * x[l] + y[l] * y[l] + z[l] * z[l]).sqrt());
        let [w, gx, gy, gz, s] = U::lanes(k, v, &x, &y, &z, &r);
        let base = b * LANES;
        for (l, &j) in js.iter().enumerate() {
            let g = Vec3::new(gx[l], gy[l], gz[l]);
            if KEEP {
                ws[base + l] = w[l];
            }
            out[base + l] = U::keep(g, s[l]);
            let sq = g.length_squared();
            own.kernel += w[l];
            own.gradient += g;
            own.gradient_sq += sq;
            let other = sums.get_mut(j as usize);
            other.kernel += w[l];
            other.gradient -= g;
            other.gradient_sq += sq;
            other.neighbours += 1;
        }
    }
    let mine = sums.get_mut(i);
    mine.kernel += own.kernel;
    mine.gradient += own.gradient;
    mine.gradient_sq += own.gradient_sq;
    mine.neighbours += later.len() as u32;
}

/// The step's gradient data, as [`fill`] left it.
#[derive(Clone, Copy)]
struct Gradients<'a> {
    boundary: &'a [Vec3],
    /// [`DfsphState::wall_psi`] where the solve predicts the walls' density after the
    /// step (the pressure solve), else empty (the divergence solve: a rate at `x_i`).
    wall_psi: &'a [f32],
    cache: PairCache,
    /// `V grad W_ij` per pair taken once ([`PairCache::Vector`]).
    pairs: &'a [Vec3],
    /// `s_ij` per pair taken once ([`PairCache::Radial`]).
    radial: &'a [f32],
}

/// Pairs of one particle a sweep of the solves takes at a time.
const BLOCK: usize = 32;

/// Where a sweep of the solves takes each pair's `V grad W_ij` from (one type per
/// [`PairCache`]).
trait PairGradients: Copy + Sync + Send {
    /// `V grad W_ij` of the pairs of a particle at `xi` whose other ends are `js` (at
    /// most [`BLOCK`], consecutive in its pairs taken once) and whose positions in the flat
    /// order of the pairs taken once are `slots`: the kept ones, or made in `buf`.
    fn block<'b>(
        self,
        xi: Vec3,
        slots: std::ops::Range<usize>,
        js: &[u32],
        buf: &'b mut [Vec3; BLOCK],
    ) -> &'b [Vec3]
    where
        Self: 'b;
}

/// [`PairCache::Vector`]: the kept gradients.
#[derive(Clone, Copy)]
struct VectorGradients<'a> {
    pairs: &'a [Vec3],
}

impl PairGradients for VectorGradients<'_> {
    #[inline(always)]
    fn block<'b>(
        self,
        _: Vec3,
        slots: std::ops::Range<usize>,
        _: &[u32],
        _: &'b mut [Vec3; BLOCK],
    ) -> &'b [Vec3]
    where
        Self: 'b,
    {
        &self.pairs[slots]
    }
}

/// [`PairCache::Radial`]: the kept radial factors times the offsets.
#[derive(Clone, Copy)]
struct RadialGradients<'a> {
    radial: &'a [f32],
    position: &'a [Vec3],
}

impl PairGradients for RadialGradients<'_> {
    #[inline(always)]
    fn block<'b>(
        self,
        xi: Vec3,
        slots: std::ops::Range<usize>,
        js: &[u32],
        buf: &'b mut [Vec3; BLOCK],
    ) -> &'b [Vec3]
    where
        Self: 'b,
    {
        let out = &mut buf[..js.len()];
        for ((o, s), &j) in out.iter_mut().zip(&self.radial[slots]).zip(js) {
            *o = *s * (xi - self.position[j as usize]);
        }
        out
    }
}

/// [`PairCache::Off`]: every gradient evaluated again.
#[derive(Clone, Copy)]
struct EvaluatedGradients<'a, K> {
    kernel: K,
    volume: f32,
    position: &'a [Vec3],
}

impl<K: SphKernel> PairGradients for EvaluatedGradients<'_, K> {
    #[inline(always)]
    fn block<'b>(
        self,
        xi: Vec3,
        _: std::ops::Range<usize>,
        js: &[u32],
        buf: &'b mut [Vec3; BLOCK],
    ) -> &'b [Vec3]
    where
        Self: 'b,
    {
        let out = &mut buf[..js.len()];
        for (o, &j) in out.iter_mut().zip(js) {
            let x = xi - self.position[j as usize];
            *o = self.volume * self.kernel.grad_w(x, x.length());
        }
        out
    }
}

/// Runs `$body` with `$g` bound to the [`PairGradients`] of the cache in use.
macro_rules! with_pair_gradients {
    ($ctx:expr, $grads:expr, $g:ident => $body:expr) => {{
        let (ctx, grads) = ($ctx, $grads);
        match grads.cache {
            PairCache::Vector => {
                let $g = VectorGradients { pairs: grads.pairs };
                $body
            }
            PairCache::Radial => {
                let $g = RadialGradients {
                    radial: grads.radial,
                    position: ctx.position,
                };
                $body
            }
            PairCache::Off => {
                let $g = EvaluatedGradients {
                    kernel: ctx.kernel,
                    volume: ctx.rest_volume(),
                    position: ctx.position,
                };
                $body
            }
        }
    }};
}

/// The pairs taken once of a particle whose pairs begin at `start` in the flat order of
/// the pairs taken once and whose other ends are `later` (an item of
/// [`crate::grid::NeighbourLists::later_run`]), in blocks of at most [`BLOCK`], in list
/// order: each block's positions in that order and its other ends (what
/// [`PairGradients::block`] takes).
#[inline(always)]
fn pair_blocks(
    start: usize,
    later: &[u32],
) -> impl Iterator<Item = (std::ops::Range<usize>, &[u32])> {
    later.chunks(BLOCK).enumerate().map(move |(b, js)| {
        let at = start + b * BLOCK;
        (at..at + js.len(), js)
    })
}

/// Applies `dv_i = -dt sum_j V (kappa_i + kappa_j) grad W_ij - dt kappa_i sum_b V_b grad W_ib`
/// to `velocity`, each pair once (its term added to both ends, `grad W_ji = -grad W_ij`).
fn apply_kappa<K: SphKernel>(
    ctx: &SphContext<K>,
    grads: Gradients,
    kappa: &[f32],
    dt: f32,
    velocity: &mut [Vec3],
) {
    let nb = ctx.fluid_nb;
    with_pair_gradients!(ctx, grads, g => {
        crate::parallel::scatter_pair_runs(velocity, nb.scatter_chunk(), |run, vel| {
            apply_kappa_run(ctx, g, grads.boundary, kappa, dt, run, vel)
        })
    });
}

crate::wide_fn! {
    /// [`apply_kappa`] of the particles of `run`, in order (one call a chunk, compiled
    /// wide: the sweeps took about 9 % fewer samples than with a closure per particle).
    fn apply_kappa_run<K: SphKernel, G: PairGradients> (
        ctx: &SphContext<K>,
        g: G,
        boundary: &[Vec3],
        kappa: &[f32],
        dt: f32,
        run: std::ops::Range<usize>,
        vel: &mut crate::parallel::Window<Vec3>,
    ) -> () {
        let nb = ctx.fluid_nb;
        let mut buf = [Vec3::ZERO; BLOCK];
        for (i, at, later) in nb.later_run(run) {
            let (ki, xi) = (kappa[i], ctx.position[i]);
            // `i`'s own sum in two parts, a block's even and odd pairs, joined at the end:
            // one chain of additions a pair bounded the loop (its samples fell 14 % with
            // two). The order is the data's alone.
            let (mut dv, mut odd) = (-ki * boundary[i], Vec3::ZERO);
            let mut pair = |g: Vec3, j: u32, sum: &mut Vec3| {
                let t = (ki + kappa[j as usize]) * g;
                *sum -= t;
                *vel.get_mut(j as usize) += dt * t;
            };
            for (slots, js) in pair_blocks(at, later) {
                let gs = g.block(xi, slots, js, &mut buf);
                let (mut g2, mut j2) = (gs.chunks_exact(2), js.chunks_exact(2));
                for (g, j) in (&mut g2).zip(&mut j2) {
                    pair(g[0], j[0], &mut dv);
                    pair(g[1], j[1], &mut odd);
                }
                for (&g, &j) in g2.remainder().iter().zip(j2.remainder()) {
                    pair(g, j, &mut dv);
                }
            }
            *vel.get_mut(i) += dt * (dv + odd);
        }
    }
}

/// Adds to `out[i]` the rate of density change over rest density
/// `rate_i = sum_j V (v_i - v_j) . grad W_ij + sum_b V_b v_i . grad W_ib` (1/s) of
/// `velocity`, each pair once (its term is the same from both ends; the boundary's when
/// `i`'s own turn comes). Where the solve predicts the implicit walls at the moved position
/// ([`Gradients::wall_psi`] not empty) their term is `(psi(x_i + dt v_i) - psi(x_i)) / dt`
/// instead, for moves up to [`MOVED_WALL_REACH`] of the support. `out` must be zero: the warm start clears it, and each
/// stiffness update clears what it has read, so no pass of its own prepares it or
/// finalizes it (the solves read what they need where they use it).
fn rates<K: SphKernel>(
    ctx: &SphContext<K>,
    grads: Gradients,
    dt: f32,
    velocity: &[Vec3],
    out: &mut [f32],
) {
    let nb = ctx.fluid_nb;
    with_pair_gradients!(ctx, grads, g => {
        crate::parallel::scatter_pair_runs(out, nb.scatter_chunk(), |run, rate| {
            rates_run(ctx, g, grads, dt, velocity, run, rate)
        })
    });
}

crate::wide_fn! {
    /// [`rates`] of the particles of `run`, in order (one call a chunk, as
    /// [`apply_kappa_run`]).
    fn rates_run<K: SphKernel, G: PairGradients> (
        ctx: &SphContext<K>,
        g: G,
        grads: Gradients,
        dt: f32,
        velocity: &[Vec3],
        run: std::ops::Range<usize>,
        rate: &mut crate::parallel::Window<f32>,
    ) -> () {
        let nb = ctx.fluid_nb;
        let inv_dt = 1.0 / dt;
        // Moves longer than this keep the tangent: a step past the CFL limit (the extremes
        // suite's fixed steps) can reach where `psi` no longer answers to the velocity, and
        // the solve's stiffness would grow without bound (measured: 30-340 m/s).
        let reach2 = (MOVED_WALL_REACH * ctx.kernel.support()).powi(2);
        let mut buf = [Vec3::ZERO; BLOCK];
        for (i, at, later) in nb.later_run(run) {
            let (vi, xi) = (velocity[i], ctx.position[i]);
            let gb = grads.boundary[i];
            let step = dt * vi;
            let tangent = grads.wall_psi.is_empty() || gb == Vec3::ZERO;
            let mut s = if tangent || step.length_squared() > reach2 {
                vi.dot(gb)
            } else {
                (ctx.walls.psi(xi + step) - grads.wall_psi[i]) * inv_dt
            };
            for (slots, js) in pair_blocks(at, later) {
                for (g, &j) in g.block(xi, slots, js, &mut buf).iter().zip(js) {
                    let j = j as usize;
                    let d = (vi - velocity[j]).dot(*g);
                    s += d;
                    *rate.get_mut(j) += d;
                }
            }
            *rate.get_mut(i) += s;
        }
    }
}

/// [`apply_kappa`], then [`rates`] of the new velocities.
fn apply_kappa_then_rate<K: SphKernel>(
    ctx: &SphContext<K>,
    grads: Gradients,
    kappa: &[f32],
    dt: f32,
    velocity: &mut [Vec3],
    out: &mut [f32],
) {
    apply_kappa(ctx, grads, kappa, dt, velocity);
    rates(ctx, grads, dt, velocity, out);
}

/// A solve's warm start: [`apply_kappa_then_rate`] with last step's total stiffness
/// `kappa_sum`, or, where that is zero everywhere, only the density rate of the current
/// velocities (into `out`, cleared first).
fn warm_start_then_rate<K: SphKernel>(
    ctx: &SphContext<K>,
    grads: Gradients,
    kappa_sum: &[f32],
    dt: f32,
    velocity: &mut [Vec3],
    out: &mut [f32],
) {
    crate::parallel::for_each_mut(out, |_, o| *o = 0.0);
    if kappa_sum.iter().any(|&k| k != 0.0) {
        apply_kappa_then_rate(ctx, grads, kappa_sum, dt, velocity, out);
    } else {
        rates(ctx, grads, dt, velocity, out);
    }
}

/// Constant-density solve: corrects `velocity` so the density predicted after a step of
/// `dt` is at most `rho_0` within `settings.tolerance_percent` on average, and at no wall
/// more than [`WORST_COMPRESSION`] times that over it. The implicit walls' share of the
/// prediction is taken at the moved position, `psi(x_i + dt v_i)`, not extrapolated along
/// the gradient: `psi` steepens towards a wall, and the tangent let a fast particle that the
/// wall had not compressed yet cross it within one step (a particle thrown at 3 m/s against
/// a ceiling crossed; with the moved position it stops 0.02 d short).
///
/// The stiffness is solved as a total per particle, clamped at zero (no tensile pressure),
/// and updated by signed Jacobi increments (accelerated as `settings.iteration` says), as
/// IISPH does with its pressure: an iteration
/// may lower a particle's stiffness where an earlier one (or the warm start) pushed too
/// hard. Warm start: last step's total stiffness is applied first. The final total is in
/// `state.kappa_sum` (`p = kappa rho^2 / rho_0`).
pub fn pressure_solve<K: SphKernel>(
    ctx: &SphContext<K>,
    density: &[f32],
    velocity: &mut [Vec3],
    state: &mut DfsphState,
    dt: f32,
    settings: SolveSettings,
) -> SolveReport {
    let inv_dt2 = 1.0 / (dt * dt);
    let rho0 = ctx.rest_density;
    let DfsphState {
        factor,
        density_adv,
        kappa,
        kappa_sum,
        boundary_gradient,
        wall_psi,
        pair_gradient,
        pair_radial,
        filled_for,
        at_walls,
        ..
    } = state;
    let grads = Gradients {
        boundary: boundary_gradient,
        wall_psi,
        cache: filled_for.map_or(PairCache::Off, |(_, c)| c),
        pairs: pair_gradient,
        radial: pair_radial,
    };
    // The predicted density ratio of a particle of density `rho` at the density rate
    // `rate`, and of particle `i`.
    let ratio = |rho: f32, rate: f32| rho / rho0 + dt * rate;
    let predicted = |i: usize, rate: f32| ratio(density[i], rate);
    let error = |adv: &[f32], ks: &[f32]| {
        let values = |run: std::ops::Range<usize>, out: &mut [f32]| {
            let (rho, adv) = (&density[run.clone()], &adv[run]);
            for ((o, &r), &a) in out.iter_mut().zip(rho).zip(adv) {
                *o = ratio(r, a);
            }
        };
        complementarity_residual(adv.len(), values, ks, 1.0)
    };
    let arrays = SolveArrays {
        increment: kappa,
        total: kappa_sum,
        rate: density_adv,
        velocity,
    };
    iterate(
        ctx,
        grads,
        arrays,
        dt,
        settings,
        PRESSURE_PLAIN_FIRST,
        |start, adv: &mut [f32]| {
            let run = start..start + adv.len();
            for ((a, &rho), &f) in adv.iter_mut().zip(&density[run.clone()]).zip(&factor[run]) {
                *a = RELAXATION * (ratio(rho, *a) - 1.0) * f * inv_dt2;
            }
        },
        error,
        // Particles at a wall only (a nonzero walls' gradient): those are the ones that
        // could cross it; the bound elsewhere cost 1.3-1.8 more iterations a step in
        // the Table 1 morphs, which touch no wall. With no particle at a wall the bound
        // is 0 and met: not taken (its pass cost as much as three residuals).
        at_walls.then_some(|adv: &[f32]| {
            crate::parallel::max(adv.len(), |i| {
                if grads.boundary[i] == Vec3::ZERO {
                    0.0
                } else {
                    predicted(i, adv[i]) - 1.0
                }
            })
        }),
    )
}

/// Divergence-free solve: corrects `velocity` so the average density change over one step
/// of `dt` is below `settings.tolerance_percent`. Particles with fewer than `min_neighbours`
/// neighbours (the free surface) are not constrained, as in SPlisHSPlasH. Same clamped
/// total stiffness, signed increments and warm start as [`pressure_solve`], kept in
/// `state.kappa_v_sum`.
pub fn divergence_solve<K: SphKernel>(
    ctx: &SphContext<K>,
    velocity: &mut [Vec3],
    state: &mut DfsphState,
    dt: f32,
    settings: SolveSettings,
    min_neighbours: usize,
) -> SolveReport {
    let inv_dt = 1.0 / dt;
    let DfsphState {
        factor,
        density_adv,
        kappa,
        kappa_v_sum,
        boundary_gradient,
        pair_gradient,
        pair_radial,
        filled_for,
        factor_sums,
        constrained,
        ..
    } = state;
    let grads = Gradients {
        boundary: boundary_gradient,
        wall_psi: &[],
        cache: filled_for.map_or(PairCache::Off, |(_, c)| c),
        pairs: pair_gradient,
        radial: pair_radial,
    };
    // The fluid neighbours on both sides, counted by the pass that filled the factors.
    let sums: &[FactorSums] = factor_sums;
    // A particle the solve leaves alone carries no stiffness (it may have dropped under
    // `min_neighbours` since last step, e.g. bouncing off the floor): its old stiffness
    // would push it and its neighbours with nothing to correct the push.
    // Two particles dropped on the floor gained 14 % of their energy in 1 s before this
    // (measured, `tests/extremes.rs`); the iterations of the dam break did not change.
    crate::parallel::for_each_mut2(kappa_v_sum, constrained, |i, k, c| {
        *c = sums[i].neighbours as usize + ctx.boundary_count(i) >= min_neighbours;
        if !*c {
            *k = 0.0;
        }
    });
    let constrained: &[bool] = constrained;
    // The density rate `raw` of a particle where the solve constrains it (`c`), 0
    // elsewhere.
    let kept = |c: bool, raw: f32| if c { raw } else { 0.0 };
    let error = |adv: &[f32], ks: &[f32]| {
        let values = |run: std::ops::Range<usize>, out: &mut [f32]| {
            let (c, adv) = (&constrained[run.clone()], &adv[run]);
            for ((o, &c), &a) in out.iter_mut().zip(c).zip(adv) {
                *o = kept(c, a);
            }
        };
        complementarity_residual(adv.len(), values, ks, 0.0) * dt
    };
    let arrays = SolveArrays {
        increment: kappa,
        total: kappa_v_sum,
        rate: density_adv,
        velocity,
    };
    iterate(
        ctx,
        grads,
        arrays,
        dt,
        settings,
        0,
        |start, adv: &mut [f32]| {
            let run = start..start + adv.len();
            for ((a, &c), &f) in adv
                .iter_mut()
                .zip(&constrained[run.clone()])
                .zip(&factor[run])
            {
                *a = RELAXATION * kept(c, *a) * f * inv_dt;
            }
        },
        error,
        None::<fn(&[f32]) -> f32>,
    )
}

/// The arrays a solve works on: the last stiffness increment, the total stiffness, the
/// density rates of the last sweep, and the velocities it corrects.
struct SolveArrays<'a> {
    increment: &'a mut [f32],
    total: &'a mut [f32],
    rate: &'a mut [f32],
    velocity: &'a mut [Vec3],
}

/// A solve from its warm start on: the warm start with `a.total`, then stiffness updates
/// ([`update_stiffness`] with `step`, weighted as `settings.iteration` says, the
/// recurrence beginning after `plain_first` plain updates) each followed by
/// [`apply_kappa_then_rate`], until `error(rates, totals)` is within the tolerance (and
/// `worst(rates)`, where given, within [`WORST_COMPRESSION`] times it) and at least
/// `settings.min_iterations` ran, or `settings.max_iterations` did.
#[allow(clippy::too_many_arguments)] // a private loop shared by the two solves
fn iterate<K: SphKernel>(
    ctx: &SphContext<K>,
    grads: Gradients,
    a: SolveArrays,
    dt: f32,
    settings: SolveSettings,
    plain_first: u32,
    step: impl Fn(usize, &mut [f32]) + Sync + Send,
    error: impl Fn(&[f32], &[f32]) -> f32,
    worst: Option<impl Fn(&[f32]) -> f32>,
) -> SolveReport {
    let SolveArrays {
        increment,
        total,
        rate,
        velocity,
    } = a;
    warm_start_then_rate(ctx, grads, total, dt, velocity, rate);
    let tol = settings.tolerance_percent * 0.01;
    let mut err = error(rate, total);
    let mut weights = Weights::new(settings.iteration, plain_first);
    let mut it = 0;
    // The largest compression left, where the solve bounds it.
    let worst_ok = |rate: &[f32]| {
        worst
            .as_ref()
            .is_none_or(|w| w(rate) <= WORST_COMPRESSION * tol)
    };
    while (err > tol || it < settings.min_iterations || !worst_ok(rate))
        && it < settings.max_iterations
    {
        update_stiffness(increment, total, rate, weights.next(), &step);
        apply_kappa_then_rate(ctx, grads, increment, dt, velocity, rate);
        let before = err;
        err = error(rate, total);
        if err > before {
            weights.restart();
        }
        it += 1;
    }
    SolveReport {
        iterations: it,
        error_percent: err * 100.0,
    }
}

/// Mean residual of the complementarity conditions of a clamped solve: a particle is
/// solved when it is not compressed and carries no stiffness (`x <= rest`, `kappa = 0`),
/// or when it carries stiffness and sits exactly at rest (`kappa > 0`, `x = rest`). So
/// compression always counts, and expansion counts where lowering the stiffness would fix
/// it (over-pushed particles, e.g. after the warm start). `values(run, out)` writes the
/// values of the indices of each run of the `n` into `out`.
fn complementarity_residual(
    n: usize,
    values: impl Fn(std::ops::Range<usize>, &mut [f32]) + Sync + Send,
    kappa: &[f32],
    rest: f32,
) -> f32 {
    if n == 0 {
        return 0.0;
    }
    // A run's values, then its terms, each in one loop over slices (a select, not a
    // branch per particle: the branch was mispredicted and the terms' calls not
    // vectorised; the same sums as a term at a time).
    let sum = crate::parallel::sum_runs(n, |run, out| {
        values(run.clone(), out);
        for (o, &k) in out.iter_mut().zip(&kappa[run]) {
            let r = *o - rest;
            *o = if r > 0.0 || k > 0.0 { r.abs() } else { 0.0 };
        }
    });
    (sum / n as f64) as f32
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::CubicSpline;

    /// Plain Jacobi weighs every update 1; Chebyshev starts at 1, then follows
    /// `omega_2 = 2 / (2 - rho^2)`, `omega_{k+1} = 4 / (4 - rho^2 omega_k)` down towards its
    /// fixed point `2 / (1 + sqrt(1 - rho^2))`, and starts again at 1 after a restart; with
    /// the pressure solve's delay the same weights come one update later.
    #[test]
    fn chebyshev_weights_follow_the_recurrence() {
        let mut jacobi = Weights::new(SolverIteration::Jacobi, 1);
        assert!((0..20).all(|_| jacobi.next() == 1.0));
        let rho = 0.85f32;
        let mut w = Weights::new(
            SolverIteration::Chebyshev {
                spectral_radius: rho,
            },
            0,
        );
        assert_eq!(w.next(), 1.0);
        let second = w.next();
        assert!((second - 2.0 / (2.0 - rho * rho)).abs() < 1e-6);
        let mut last = second;
        for _ in 0..40 {
            let o = w.next();
            assert!(o <= last && o > 1.0, "{o} after {last}");
            last = o;
        }
        let fixed = 2.0 / (1.0 + (1.0 - rho * rho).sqrt());
        assert!((last - fixed).abs() < 1e-5, "{last} against {fixed}");
        w.restart();
        assert_eq!(w.next(), 1.0);
        assert!(w.next() > 1.0);
        // The pressure solve's delayed start: one plain update more, then the same weights.
        let mut delayed = Weights::new(
            SolverIteration::Chebyshev {
                spectral_radius: rho,
            },
            PRESSURE_PLAIN_FIRST,
        );
        assert_eq!((delayed.next(), delayed.next()), (1.0, 1.0));
        assert_eq!(delayed.next(), second);
    }

    /// The state after a pressure solve, checked from scratch: the mean complementarity
    /// residual of the predicted density ratio `rho_i / rho_0 + dt sum_j V (v_i - v_j) .
    /// grad W_ij` (every neighbourhood in full, f64) and the total momentum change.
    fn check_solved(
        full: &SphContext<CubicSpline>,
        density: &[f32],
        before: &[Vec3],
        after: &[Vec3],
        kappa: &[f32],
        dt: f32,
    ) -> (f64, f64) {
        let (k, v) = (full.kernel, full.rest_volume() as f64);
        let mut residual = 0.0;
        for i in 0..after.len() {
            let mut rate = 0.0f64;
            full.for_fluid(i, |j, x, r| {
                rate += v
                    * (after[i] - after[j])
                        .as_dvec3()
                        .dot(k.grad_w(x, r).as_dvec3());
            });
            let r = density[i] as f64 / 1000.0 + dt as f64 * rate - 1.0;
            if r > 0.0 || kappa[i] > 0.0 {
                residual += r.abs();
            }
        }
        let momentum: glam::DVec3 = before
            .iter()
            .zip(after)
            .map(|(a, b)| (*b - *a).as_dvec3())
            .sum();
        (residual / after.len() as f64, momentum.length())
    }

    /// One change only, the iteration: from the same compressed block (a velocity field
    /// converging on its centre, about 1 % compression over the step), plain Jacobi and
    /// Chebyshev both reach the tolerance (checked from scratch, not from the solver's own
    /// report), keep every stiffness non-negative and the momentum, and Chebyshev takes
    /// fewer iterations.
    #[test]
    fn chebyshev_reaches_the_same_tolerance_in_fewer_iterations() {
        let (d, h, dt) = (0.01f32, 0.02f32, 1e-3f32);
        let k = CubicSpline::new(h);
        let lattice = crate::sph::fixtures::jittered_lattice(14, d, 0.2, h);
        let mass = crate::density::lattice_mass(&k, d, 1000.0);
        let ctx = lattice.context(k, mass, false);
        let full = lattice.context(k, mass, true);
        let centre = Vec3::splat(6.5 * d);
        let start: Vec<Vec3> = lattice
            .position
            .iter()
            .map(|p| -3.0 * (*p - centre))
            .collect();
        let tol = 0.01f32;
        let solve = |iteration: SolverIteration| {
            let mut state = DfsphState::default();
            let mut density = vec![0.0; start.len()];
            density_and_pair_gradients(&ctx, &mut state, PairCache::Vector, false, &mut density);
            let mut v = start.clone();
            let settings = SolveSettings {
                tolerance_percent: tol,
                min_iterations: 0,
                max_iterations: 1000,
                iteration,
            };
            let report = pressure_solve(&ctx, &density, &mut v, &mut state, dt, settings);
            let (residual, momentum) =
                check_solved(&full, &density, &start, &v, &state.kappa_sum, dt);
            assert!(
                residual <= 1.02 * (tol as f64) * 0.01,
                "{iteration:?}: residual {residual} after {report:?}"
            );
            assert!(state.kappa_sum.iter().all(|&k| k >= 0.0 && k.is_finite()));
            let scale: f64 = start.iter().map(|a| a.as_dvec3().length()).sum();
            assert!(
                momentum <= 1e-5 * scale,
                "{iteration:?}: momentum {momentum}"
            );
            report.iterations
        };
        let jacobi = solve(SolverIteration::Jacobi);
        let chebyshev = solve(SolverIteration::default());
        // Far too large an estimate still converges, and not much slower than Jacobi: the
        // recurrence restarts whenever an iteration raises the error.
        let reckless = solve(SolverIteration::Chebyshev {
            spectral_radius: 0.999,
        });
        eprintln!("iterations: Jacobi {jacobi}, Chebyshev {chebyshev}, at 0.999 {reckless}");
        assert!(
            jacobi >= 10,
            "the block is too easy to compare on: {jacobi}"
        );
        assert!(
            (chebyshev as f32) < 0.8 * jacobi as f32,
            "Chebyshev {chebyshev} against Jacobi {jacobi}"
        );
        // Without the restarts it took 93 (measured; 19 with them).
        assert!(
            reckless <= 2 * jacobi,
            "at 0.999: {reckless} against Jacobi {jacobi}"
        );
    }
}
