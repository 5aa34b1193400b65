//! Divergence-free SPH (Bender & Koschier 2015, 2017), in the formulation of SPlisHSPlasH:
//! velocities are corrected directly, stiffness values `kappa` are solved by Jacobi-style
//! iterations (every particle reads only last-iteration values, so the result does not
//! depend on the thread count).
//!
//! Sign conventions (derived in the module's tests): with `V = m / rho_0` and
//! `kappa_i = p_i rho_0 / rho_i^2`, a pressure step is
//! `dv_i = -dt sum_j V (kappa_i + kappa_j) grad W_ij - dt kappa_i sum_b V_b grad W_ib`.

use crate::kernel::SphKernel;
use crate::sph::SphContext;
use glam::Vec3;

/// Per-particle scratch of the DFSPH solver (allocated only for DFSPH scenes).
#[derive(Debug, Clone, Default, bevy::prelude::Resource)]
pub struct DfsphState {
    /// The DFSPH factor `alpha_i = 1 / (|sum V grad W|^2 + sum |V grad W|^2)` (m^2).
    pub factor: Vec<f32>,
    /// Predicted density ratio (pressure solve) or density rate (divergence solve).
    pub density_adv: Vec<f32>,
    /// Stiffness of the current iteration.
    pub kappa: Vec<f32>,
    /// Stiffness summed over the pressure iterations of the step: `p = kappa rho^2 / rho_0`.
    pub kappa_sum: Vec<f32>,
}

impl DfsphState {
    /// Sizes the buffers for `n` particles (no allocation once grown).
    pub fn resize(&mut self, n: usize) {
        self.factor.resize(n, 0.0);
        self.density_adv.resize(n, 0.0);
        self.kappa.resize(n, 0.0);
        self.kappa_sum.resize(n, 0.0);
    }

    /// Bytes held by the buffers (capacity).
    pub fn heap_bytes(&self) -> usize {
        (self.factor.capacity()
            + self.density_adv.capacity()
            + self.kappa.capacity()
            + self.kappa_sum.capacity())
            * 4
    }
}

/// Outcome of one solve.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SolveReport {
    /// Iterations run.
    pub iterations: u32,
    /// Final average error (%: density error, or density change per step).
    pub error_percent: f32,
}

/// The DFSPH factor `alpha_i` of every particle.
pub fn compute_factor<K: SphKernel>(ctx: &SphContext<K>, factor: &mut [f32]) {
    let k = ctx.kernel;
    let v = ctx.rest_volume();
    crate::parallel::for_each_mut(factor, |i, a| {
        let mut sum_sq = 0.0f32;
        let mut grad_i = Vec3::ZERO;
        ctx.for_fluid(i, |_, x, r| {
            let g = v * k.grad_w(x, r);
            sum_sq += g.length_squared();
            grad_i += g;
        });
        ctx.for_boundary(i, |_, x, r, vb| grad_i += vb * k.grad_w(x, r));
        sum_sq += grad_i.length_squared();
        // Lone particles have no neighbours to push against.
        *a = if sum_sq > 1e-6 / (k.support() * k.support()) {
            1.0 / sum_sq
        } else {
            0.0
        };
    });
}

/// `sum_j V (v_i - v_j) . grad W_ij + sum_b V_b v_i . grad W_ib` (1/s): the rate of
/// density change over rest density.
#[inline]
fn density_rate<K: SphKernel>(ctx: &SphContext<K>, velocity: &[Vec3], i: usize) -> f32 {
    let k = ctx.kernel;
    let v = ctx.rest_volume();
    let vi = velocity[i];
    let mut s = 0.0;
    ctx.for_fluid(i, |j, x, r| s += v * (vi - velocity[j]).dot(k.grad_w(x, r)));
    ctx.for_boundary(i, |_, x, r, vb| s += vb * vi.dot(k.grad_w(x, r)));
    s
}

/// Applies `dv_i = -dt sum_j V (kappa_i + kappa_j) grad W_ij - dt kappa_i sum_b V_b grad W_ib`.
fn apply_kappa<K: SphKernel>(ctx: &SphContext<K>, kappa: &[f32], dt: f32, velocity: &mut [Vec3]) {
    let k = ctx.kernel;
    let v = ctx.rest_volume();
    crate::parallel::for_each_mut(velocity, |i, vel| {
        let ki = kappa[i];
        let mut dv = Vec3::ZERO;
        ctx.for_fluid(i, |j, x, r| {
            let ks = ki + kappa[j];
            if ks != 0.0 {
                dv -= (v * ks) * k.grad_w(x, r);
            }
        });
        if ki != 0.0 {
            ctx.for_boundary(i, |_, x, r, vb| dv -= (vb * ki) * k.grad_w(x, r));
        }
        *vel += dt * dv;
    });
}

fn mean(values: &[f32]) -> f32 {
    if values.is_empty() {
        0.0
    } else {
        (values.iter().map(|&x| x as f64).sum::<f64>() / values.len() as f64) as f32
    }
}

/// Constant-density solve: corrects `velocity` so the density predicted after a step of
/// `dt` is at most `rho_0` within `tolerance_percent` on average. Accumulates the applied
/// stiffness into `state.kappa_sum`.
#[allow(clippy::too_many_arguments)]
pub fn pressure_solve<K: SphKernel>(
    ctx: &SphContext<K>,
    density: &[f32],
    velocity: &mut [Vec3],
    state: &mut DfsphState,
    dt: f32,
    tolerance_percent: f32,
    min_iterations: u32,
    max_iterations: u32,
) -> SolveReport {
    let inv_dt2 = 1.0 / (dt * dt);
    let rho0 = ctx.rest_density;
    let DfsphState {
        factor,
        density_adv,
        kappa,
        kappa_sum,
    } = state;
    kappa_sum.iter_mut().for_each(|k| *k = 0.0);
    let predict = |velocity: &[Vec3], adv: &mut [f32]| {
        crate::parallel::for_each_mut(adv, |i, a| {
            *a = (density[i] / rho0 + dt * density_rate(ctx, velocity, i)).max(1.0);
        });
    };
    predict(velocity, density_adv);
    let tol = tolerance_percent * 0.01;
    let mut err = mean(density_adv) - 1.0;
    let mut it = 0;
    while (err > tol || it < min_iterations) && it < max_iterations {
        crate::parallel::for_each_mut2(kappa, kappa_sum, |i, k, ks| {
            *k = (density_adv[i] - 1.0) * factor[i] * inv_dt2;
            *ks += *k;
        });
        apply_kappa(ctx, kappa, dt, velocity);
        predict(velocity, density_adv);
        err = mean(density_adv) - 1.0;
        it += 1;
    }
    SolveReport {
        iterations: it,
        error_percent: err * 100.0,
    }
}

/// Divergence-free solve: corrects `velocity` so the average density change over one step
/// of `dt` is below `tolerance_percent`. Particles with fewer than `min_neighbours`
/// neighbours (the free surface) are not constrained, as in SPlisHSPlasH.
pub fn divergence_solve<K: SphKernel>(
    ctx: &SphContext<K>,
    velocity: &mut [Vec3],
    state: &mut DfsphState,
    dt: f32,
    tolerance_percent: f32,
    max_iterations: u32,
    min_neighbours: usize,
) -> SolveReport {
    let inv_dt = 1.0 / dt;
    let DfsphState {
        factor,
        density_adv,
        kappa,
        ..
    } = state;
    let rate = |velocity: &[Vec3], adv: &mut [f32]| {
        crate::parallel::for_each_mut(adv, |i, a| {
            let n = ctx.fluid_nb.count(i) + ctx.boundary_nb.count(i);
            *a = if n < min_neighbours {
                0.0
            } else {
                density_rate(ctx, velocity, i).max(0.0)
            };
        });
    };
    rate(velocity, density_adv);
    let tol = tolerance_percent * 0.01;
    let mut err = mean(density_adv) * dt;
    let mut it = 0;
    while (err > tol || it < 1) && it < max_iterations {
        crate::parallel::for_each_mut(kappa, |i, k| {
            *k = density_adv[i] * factor[i] * inv_dt;
        });
        apply_kappa(ctx, kappa, dt, velocity);
        rate(velocity, density_adv);
        err = mean(density_adv) * dt;
        it += 1;
    }
    SolveReport {
        iterations: it,
        error_percent: err * 100.0,
    }
}
