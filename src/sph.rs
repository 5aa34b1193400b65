//! The neighbourhood view every SPH pass reads: positions, neighbour lists and the
//! boundary particles, with the kernel fixed at compile time.

use crate::grid::{ListKind, NeighbourLists};
use crate::kernel::SphKernel;
use glam::Vec3;

/// Read-only inputs shared by the SPH passes of one step.
#[derive(Clone, Copy)]
pub struct SphContext<'a, K: SphKernel> {
    /// The kernel.
    pub kernel: K,
    /// Fluid positions (m).
    pub position: &'a [Vec3],
    /// Fluid-fluid neighbour lists (self excluded; [`ListKind::Half`] in a simulation).
    pub fluid_nb: &'a NeighbourLists,
    /// Fluid-boundary neighbour lists.
    pub boundary_nb: &'a NeighbourLists,
    /// Boundary positions (m).
    pub boundary_position: &'a [Vec3],
    /// Boundary volumes `V_b` (m^3).
    pub boundary_volume: &'a [f32],
    /// Fluid particle mass (kg).
    pub mass: f32,
    /// Rest density (kg/m^3).
    pub rest_density: f32,
}

impl<K: SphKernel> SphContext<'_, K> {
    /// Rest volume of a fluid particle, `m / rho_0` (m^3).
    #[inline]
    pub fn rest_volume(&self) -> f32 {
        self.mass / self.rest_density
    }

    /// Calls `f(j, x_ij, r_ij)` for each fluid neighbour `j` of `i`, over lists that hold
    /// every neighbour ([`ListKind::Full`]: the references the pair-once passes are tested
    /// against). Panics on [`ListKind::Half`] lists (the fluid's own), which hold only the
    /// neighbours `j > i`: the passes over them take each pair once.
    #[inline]
    pub fn for_fluid(&self, i: usize, mut f: impl FnMut(usize, Vec3, f32)) {
        assert!(
            self.fluid_nb.kind() != ListKind::Half,
            "for_fluid needs lists of every neighbour (ListKind::Full)"
        );
        let xi = self.position[i];
        for &j in self.fluid_nb.of(i) {
            let j = j as usize;
            let x = xi - self.position[j];
            f(j, x, x.length());
        }
    }

    /// Calls `f(b, x_ib, r_ib, V_b)` for each boundary neighbour `b` of `i`.
    #[inline]
    pub fn for_boundary(&self, i: usize, mut f: impl FnMut(usize, Vec3, f32, f32)) {
        let xi = self.position[i];
        for &b in self.boundary_nb.of(i) {
            let b = b as usize;
            let x = xi - self.boundary_position[b];
            f(b, x, x.length(), self.boundary_volume[b]);
        }
    }
}
