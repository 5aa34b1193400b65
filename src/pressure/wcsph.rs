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

/// The implicit walls' contact force at `x` (per unit mass): `-(p(e) / rho_0) grad e`,
/// `e` the walls' excess density over its value at the contact distance `at` (spacings,
/// [`crate::boundary::DensityMap::contact_excess`]) and `p(e)` the Tait pressure of `rho_0
/// (1 + e)` with `(stiffness, gamma)`; with `e` (no force where `e <= 0`).
#[inline]
pub fn wall_contact_force(
    walls: &crate::boundary::DensityMap,
    x: Vec3,
    at: f32,
    rest_density: f32,
    (stiffness, gamma): (f32, f32),
) -> (f32, Vec3) {
    let (e, g) = walls.contact_excess(x, at);
    if e <= 0.0 {
        // Out of contact (most of a scene's fluid): no force, and no `powf` for the Tait
        // pressure of `rho_0` (zero); both callers drop the force there anyway.
        return (e, Vec3::ZERO);
    }
    let p = tait_pressure(rest_density * (1.0 + e), rest_density, stiffness, gamma);
    (e, -(p / rest_density) * g)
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
/// (Akinci et al. 2012 boundary particles with the pressure mirrored, `p_b = p_i`), and
/// `- rho_0 (p_i / rho_i^2) grad psi` of the implicit walls (the force of their own
/// density term, without the mirror: see [`crate::boundary::density_map`]) to
/// `acceleration`. Each fluid pair once ([`crate::parallel::scatter_pairs`]): its term is
/// subtracted at `i` and added at `j` (`grad W_ji = -grad W_ij`).
///
/// With `eos` (the Tait stiffness and exponent), a particle closer to an implicit wall
/// than [`crate::boundary::density_map::WCSPH_CONTACT_DISTANCE`] also gets the walls' contact
/// force `-(p(e) / rho_0) grad e`, `e` the wall's excess density over its value at that
/// distance ([`crate::boundary::DensityMap::contact_excess`]) and `p(e)` the Tait
/// pressure of `rho_0 (1 + e)`: a force of the position alone, the gradient of a potential
/// (so it gives back what it takes), that does not depend on the particle's own density.
/// Density alone cannot hold a lone particle: on the wall's surface it has 0.9 `rho_0`
/// and no pressure, and it crossed the wall (87 times in the bundled dam break).
pub fn add_pressure_acceleration<K: SphKernel>(
    ctx: &SphContext<K>,
    density: &[f32],
    pressure: &[f32],
    eos: Option<(f32, f32)>,
    acceleration: &mut [Vec3],
) {
    let k = ctx.kernel;
    let nb = ctx.fluid_nb;
    let over_rho2 = |i: usize| pressure[i] / (density[i] * density[i]);
    crate::parallel::for_each_mut(acceleration, |i, a| {
        // Boundary particles with the pressure mirrored (factor 2); the implicit walls with
        // the force of their own density term (factor 1: a conservative wall).
        let c = ctx.rest_density * over_rho2(i);
        let mut g = Vec3::ZERO;
        ctx.for_boundary(i, |_, x, r, v| g += v * k.grad_w(x, r));
        let mut acc = (2.0 * c) * g;
        if !ctx.walls.is_empty() {
            let s = ctx.walls.sample(ctx.position[i]);
            acc += c * s.gradient;
            if let Some(eos) = eos
                && s.gradient != Vec3::ZERO
            {
                let (excess, f) = wall_contact_force(
                    ctx.walls,
                    ctx.position[i],
                    crate::boundary::density_map::WCSPH_CONTACT_DISTANCE,
                    ctx.rest_density,
                    eos,
                );
                if excess > 0.0 {
                    acc -= f;
                }
            }
        }
        *a -= acc;
    });
    crate::parallel::scatter_pairs(acceleration, nb.scatter_chunk(), |i, out| {
        let (xi, dpi) = (ctx.position[i], over_rho2(i));
        let mut acc = Vec3::ZERO;
        for &j in nb.later(i) {
            let j = j as usize;
            let x = xi - ctx.position[j];
            let t = (ctx.mass * (dpi + over_rho2(j))) * k.grad_w(x, x.length());
            acc -= t;
            *out.get_mut(j) += t;
        }
        *out.get_mut(i) += acc;
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::CubicSpline;

    /// Over each pair once, the pressure acceleration equals (to f32 rounding of the
    /// terms) the sum over every particle's whole neighbourhood, and the fluid's forces
    /// cancel in pairs (momentum is conserved).
    #[test]
    fn pressure_over_each_pair_once_matches_the_full_sum() {
        let (d, h) = (0.01, 0.02);
        let k = CubicSpline::new(h);
        let lattice = crate::sph::fixtures::jittered_lattice(16, d, 0.3, h);
        let pos = &lattice.position;
        let mass = 1000.0 * d * d * d;
        let ctx = lattice.context(k, mass, false);
        let density: Vec<f32> = pos.iter().map(|p| 990.0 + 200.0 * p.y).collect();
        let mut pressure = vec![0.0; pos.len()];
        compute_pressure(&density, 1000.0, 5e4, 7.0, &mut pressure);
        assert!(pressure.iter().filter(|&&p| p > 0.0).count() > pos.len() / 2);
        let mut acc = vec![Vec3::ZERO; pos.len()];
        add_pressure_acceleration(&ctx, &density, &pressure, None, &mut acc);
        let full_ctx = lattice.context(k, mass, true);
        let dp = |i: usize| (pressure[i] / (density[i] * density[i])) as f64;
        for (i, a) in acc.iter().enumerate() {
            let (mut want, mut size) = (glam::DVec3::ZERO, 0.0f64);
            full_ctx.for_fluid(i, |j, x, r| {
                let t = k.grad_w(x, r).as_dvec3() * (mass as f64 * (dp(i) + dp(j)));
                want -= t;
                size += t.length();
            });
            let err = (a.as_dvec3() - want).length();
            assert!(
                err <= 1e-5 * size.max(1e-12),
                "particle {i}: {a} against {want}"
            );
        }
        let total: glam::DVec3 = acc.iter().map(|a| a.as_dvec3()).sum();
        let scale: f64 = acc.iter().map(|a| a.as_dvec3().length()).sum();
        assert!(total.length() <= 1e-5 * scale, "{total} against {scale}");
    }
}
