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
    /// Implicit walls ([`crate::boundary::DensityMap`]; empty where the walls are
    /// boundary particles).
    pub walls: &'a crate::boundary::DensityMap,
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

    /// The boundary's share of particle `i`'s sums: `sum_b V_b W_ib` and
    /// `sum_b V_b grad W_ib` over its boundary particles, plus the implicit walls' `psi`
    /// and `grad psi` at its position (Koschier & Bender 2017).
    #[inline]
    pub fn boundary_sums(&self, i: usize) -> (f32, Vec3) {
        let k = self.kernel;
        let (mut w, mut g) = (0.0, Vec3::ZERO);
        self.for_boundary(i, |_, x, r, v| {
            w += v * k.w(r);
            g += v * k.grad_w(x, r);
        });
        if !self.walls.is_empty() {
            let s = self.walls.sample(self.position[i]);
            w += s.psi;
            g += s.gradient;
        }
        (w, g)
    }

    /// The density half of [`SphContext::boundary_sums`]: `sum_b V_b W_ib` plus the implicit
    /// walls' `psi` (the density passes need no gradient).
    #[inline]
    pub fn boundary_kernel_sum(&self, i: usize) -> f32 {
        let k = self.kernel;
        let mut w = 0.0;
        self.for_boundary(i, |_, _, r, v| w += v * k.w(r));
        if !self.walls.is_empty() {
            w += self.walls.sample(self.position[i]).psi;
        }
        w
    }

    /// How many neighbours the boundary stands for at particle `i`: its boundary particles,
    /// or the fluid particles the implicit walls' volume within the support would hold.
    #[inline]
    pub fn boundary_count(&self, i: usize) -> usize {
        let mut n = self.boundary_nb.count(i);
        if !self.walls.is_empty() {
            n += (self.walls.volume_near(self.position[i]) / self.rest_volume()) as usize;
        }
        n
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

/// Fixtures of the pair-once tests.
#[cfg(test)]
pub(crate) mod fixtures {
    use crate::grid::{ListKind, NeighbourGrid, NeighbourLists};
    use glam::Vec3;

    /// A jittered lattice and its lists: `n^3` points at spacing `d`, each moved by up to
    /// `jitter d / 2` along the diagonal (a fixed pattern), put in the cell order of a grid
    /// of cells `h`, with the lists of radius `h` of the simulation (each pair once,
    /// [`ListKind::Half`]), every pair from both ends ([`ListKind::Full`], for the
    /// references), and empty boundary lists.
    pub(crate) struct Lattice {
        /// The points, in cell order.
        pub(crate) position: Vec<Vec3>,
        /// [`ListKind::Half`] lists.
        pub(crate) half: NeighbourLists,
        /// [`ListKind::Full`] lists.
        pub(crate) full: NeighbourLists,
        /// No boundary neighbours.
        pub(crate) none: NeighbourLists,
    }

    impl Lattice {
        /// The context over the points with the half lists (`full`: the full lists), no
        /// boundary, particle mass `mass` and rest density 1000.
        pub(crate) fn context<K: crate::kernel::SphKernel>(
            &self,
            kernel: K,
            mass: f32,
            full: bool,
        ) -> super::SphContext<'_, K> {
            super::SphContext {
                kernel,
                position: &self.position,
                fluid_nb: if full { &self.full } else { &self.half },
                boundary_nb: &self.none,
                boundary_position: &[],
                boundary_volume: &[],
                walls: crate::boundary::DensityMap::empty(),
                mass,
                rest_density: 1000.0,
            }
        }
    }

    /// See [`Lattice`].
    pub(crate) fn jittered_lattice(n: usize, d: f32, jitter: f32, h: f32) -> Lattice {
        let mut pos = Vec::new();
        for z in 0..n {
            for y in 0..n {
                for x in 0..n {
                    let j = ((x * 7 + y * 13 + z * 29) % 11) as f32 / 11.0 - 0.5;
                    pos.push(Vec3::new(x as f32, y as f32, z as f32) * d + jitter * d * j);
                }
            }
        }
        let mut grid = NeighbourGrid::over(&pos, h);
        let position: Vec<Vec3> = grid
            .sorted_indices()
            .iter()
            .map(|&i| pos[i as usize])
            .collect();
        grid.build(&position);
        let (mut half, mut full, mut none) = (
            NeighbourLists::default(),
            NeighbourLists::default(),
            NeighbourLists::default(),
        );
        half.build(&grid, &position, h, ListKind::Half);
        full.build(&grid, &position, h, ListKind::Full);
        none.set_empty(position.len());
        Lattice {
            position,
            half,
            full,
            none,
        }
    }
}
