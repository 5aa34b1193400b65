//! Weakly compressible SPH (Becker & Teschner 2007) with the Tait equation of state.

use crate::kernel::SphKernel;
use crate::sph::SphContext;
use glam::Vec3;

/// Tait equation of state, `p = B ((rho / rho_0)^gamma - 1)` with `B = rho_0 c^2 / gamma`,
/// clamped at zero (no tensile pressure, which would make particles clump).
#[inline]
pub fn tait_pressure(rho: f32, rest_density: f32, stiffness: f32, gamma: f32) -> f32 {
    (stiffness * ((rho / rest_density).powf(gamma) - 1.0)).max(0.0)
}

/// Pressure of every particle from its density.
pub fn compute_pressure(
    density: &[f32],
    rest_density: f32,
    stiffness: f32,
    gamma: f32,
    out: &mut [f32],
) {
    crate::parallel::for_each_mut(out, |i, p| {
        *p = tait_pressure(density[i], rest_density, stiffness, gamma);
    });
}

/// Adds the symmetric pressure acceleration
/// `-sum_j m (p_i / rho_i^2 + p_j / rho_j^2) grad W_ij - sum_b rho_0 V_b 2 (p_i / rho_i^2) grad W_ib`
/// (Akinci et al. 2012 boundary particles with the pressure mirrored, `p_b = p_i`) to
/// `acceleration`.
pub fn add_pressure_acceleration<K: SphKernel>(
    ctx: &SphContext<K>,
    density: &[f32],
    pressure: &[f32],
    acceleration: &mut [Vec3],
) {
    let k = ctx.kernel;
    crate::parallel::for_each_mut(acceleration, |i, a| {
        let dpi = pressure[i] / (density[i] * density[i]);
        let mut acc = Vec3::ZERO;
        ctx.for_fluid(i, |j, x, r| {
            let dpj = pressure[j] / (density[j] * density[j]);
            acc -= (ctx.mass * (dpi + dpj)) * k.grad_w(x, r);
        });
        ctx.for_boundary(i, |_, x, r, v| {
            acc -= (2.0 * ctx.rest_density * v * dpi) * k.grad_w(x, r);
        });
        *a += acc;
    });
}
