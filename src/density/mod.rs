//! Stage 2, density: `rho_i = m W(0) + sum_j m W_ij + sum_b rho_0 V_b W_ib` (fluid and
//! Akinci boundary neighbours, SPH interpolation eq. 3 with `A = rho`), plus
//! `rho_0 psi(x_i)` of the implicit walls ([`crate::boundary::DensityMap`]).

use crate::kernel::SphKernel;
use crate::sph::SphContext;

/// Density of every fluid particle (kg/m^3) into `out`. Each fluid pair once (the lists
/// are symmetric): its kernel value is added to both ends
/// ([`crate::parallel::scatter_pairs`]), then the boundary terms per particle. The same
/// sums as [`density_of`] in another order (equal to rounding).
pub fn compute_density<K: SphKernel>(ctx: &SphContext<K>, out: &mut [f32]) {
    let k = ctx.kernel;
    let nb = ctx.fluid_nb;
    crate::parallel::for_each_mut(out, |_, s| *s = k.w_zero());
    crate::parallel::scatter_pairs(out, nb.scatter_chunk(), |i, sums| {
        let xi = ctx.position[i];
        let mut s = 0.0;
        for &j in nb.later(i) {
            let j = j as usize;
            let w = k.w((xi - ctx.position[j]).length());
            s += w;
            *sums.get_mut(j) += w;
        }
        *sums.get_mut(i) += s;
    });
    crate::parallel::for_each_mut(out, |i, rho| {
        *rho = ctx.mass * *rho + ctx.rest_density * ctx.boundary_kernel_sum(i);
    });
}

/// Density of particle `i` over its own list: every pair from this end (the reference
/// [`compute_density`] is tested against, and the pass it replaced).
#[inline(always)]
pub fn density_of<K: SphKernel>(ctx: &SphContext<K>, i: usize) -> f32 {
    let k = ctx.kernel;
    let mut s = k.w_zero();
    ctx.for_fluid(i, |_, _, r| s += k.w(r));
    ctx.mass * s + ctx.rest_density * ctx.boundary_kernel_sum(i)
}

/// Density error statistics in percent of the rest density, over compression only
/// (a particle at a free surface is under-dense by construction, which is not an error).
/// Returns `(average, maximum)`; `(0, 0)` for no particles.
pub fn density_error_percent(density: &[f32], rest_density: f32) -> (f32, f32) {
    if density.is_empty() {
        return (0.0, 0.0);
    }
    let excess = |i: usize| (density[i] / rest_density - 1.0).max(0.0);
    let sum = crate::parallel::sum(density.len(), |i| excess(i) as f64);
    let max = crate::parallel::max(density.len(), excess);
    ((sum / density.len() as f64) as f32 * 100.0, max * 100.0)
}

/// The particle mass for which a particle inside a full cubic lattice of spacing `d` has
/// exactly the rest density: `m = rho_0 / sum_lattice W`. Starting fluid on that lattice
/// is then at rest density, with no start-up pressure shock.
pub fn lattice_mass<K: SphKernel>(kernel: &K, spacing: f32, rest_density: f32) -> f32 {
    let h = kernel.support();
    let n = (h / spacing).ceil() as i32;
    let mut s = 0.0f64;
    for i in -n..=n {
        for j in -n..=n {
            for l in -n..=n {
                let r = glam::Vec3::new(i as f32, j as f32, l as f32).length() * spacing;
                s += kernel.w(r) as f64;
            }
        }
    }
    (rest_density as f64 / s) as f32
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::{ListKind, NeighbourGrid, NeighbourLists};
    use crate::kernel::CubicSpline;
    use glam::Vec3;

    #[test]
    fn lattice_interior_has_rest_density() {
        let d = 0.1;
        let k = CubicSpline::new(2.0 * d);
        let m = lattice_mass(&k, d, 1000.0);
        let mut pos = Vec::new();
        for i in 0..9 {
            for j in 0..9 {
                for l in 0..9 {
                    pos.push(Vec3::new(i as f32, j as f32, l as f32) * d);
                }
            }
        }
        let mut grid = NeighbourGrid::new(Vec3::ZERO, Vec3::splat(0.9), 2.0 * d);
        grid.build(&pos);
        // The simulation's lists (each pair once), and every pair from both ends for the
        // reference.
        let (mut nb, mut full) = (NeighbourLists::default(), NeighbourLists::default());
        nb.build(&grid, &pos, 2.0 * d, ListKind::Half);
        full.build(&grid, &pos, 2.0 * d, ListKind::Full);
        let mut bnb = NeighbourLists::default();
        bnb.set_empty(pos.len());
        let ctx = SphContext {
            kernel: k,
            position: &pos,
            fluid_nb: &nb,
            boundary_nb: &bnb,
            boundary_position: &[],
            boundary_volume: &[],
            walls: crate::boundary::DensityMap::empty(),
            mass: m,
            rest_density: 1000.0,
        };
        let full_ctx = SphContext {
            fluid_nb: &full,
            ..ctx
        };
        let mut rho = vec![0.0; pos.len()];
        compute_density(&ctx, &mut rho);
        // The same pairs in the same order from full lists: the same bits.
        let mut from_full = vec![0.0; pos.len()];
        compute_density(&full_ctx, &mut from_full);
        assert!(
            rho.iter()
                .zip(&from_full)
                .all(|(a, b)| a.to_bits() == b.to_bits())
        );
        // Each pair once, against the sum over each particle's own list.
        for (i, r) in rho.iter().enumerate() {
            let own = density_of(&full_ctx, i);
            assert!(
                (r - own).abs() <= 1e-6 * own,
                "particle {i}: {r} against {own}"
            );
        }
        let centre = 4 * 81 + 4 * 9 + 4;
        assert!((rho[centre] - 1000.0).abs() < 1e-2, "rho = {}", rho[centre]);
        // A corner particle sees an eighth of the lattice: clearly under-dense.
        assert!(rho[0] < 0.7 * rho[centre]);
        let (avg, max) = density_error_percent(&rho, 1000.0);
        assert!(avg < 1e-3 && max < 1e-3, "avg {avg} max {max}");
        let (avg, max) = density_error_percent(&[1010.0, 1000.0, 990.0], 1000.0);
        assert!((avg - 1.0 / 3.0).abs() < 1e-4 && (max - 1.0).abs() < 1e-4);
    }
}
