//! Morph quality measures (the paper's figures are pictures; these are the numbers): fill
//! ratio of the target, leaked particles, Chamfer distance between fluid and target, the
//! small-scale kinetic energy (the "detail", [`detail_energy`]) and mean vorticity.

use crate::grid::NeighbourGrid;
use crate::kernel::SphKernel;
use crate::sph::SphContext;
use glam::Vec3;

/// Fraction of `targets` with fluid density `sum_j m W(x_ij, H)` of at least
/// `threshold * rho_0` around them (`fluid_grid`: cells of `H` over `fluid`).
pub fn fill_ratio<K: SphKernel>(
    kernel: &K,
    targets: &[Vec3],
    fluid: &[Vec3],
    fluid_grid: &NeighbourGrid,
    mass: f32,
    rest_density: f32,
    threshold: f32,
) -> f32 {
    if targets.is_empty() {
        return 0.0;
    }
    let h = kernel.support();
    let filled = targets
        .iter()
        .filter(|t| {
            let mut s = 0.0;
            fluid_grid.for_each_within(fluid, **t, h, |_, _, r2| s += kernel.w(r2.sqrt()));
            mass * s >= threshold * rest_density
        })
        .count();
    filled as f32 / targets.len() as f32
}

/// Fluid particles farther than `distance` from every control particle (`control_grid`:
/// cells of at least `distance` over `control`).
pub fn leaked(
    fluid: &[Vec3],
    control: &[Vec3],
    control_grid: &NeighbourGrid,
    distance: f32,
) -> usize {
    let d2 = distance * distance;
    fluid
        .iter()
        .filter(|p| {
            let mut near = false;
            control_grid.for_each_candidate(**p, |i| {
                near |= p.distance_squared(control[i as usize]) <= d2;
            });
            !near
        })
        .count()
}

/// Symmetric Chamfer distance (m): the mean over both sets of the distance to the nearest
/// point of the other set. Brute force over a grid with cells of `cell`, widening the search
/// ring until a point is found.
pub fn chamfer(a: &[Vec3], b: &[Vec3], cell: f32) -> f32 {
    if a.is_empty() || b.is_empty() {
        return f32::INFINITY;
    }
    let one_way = |from: &[Vec3], to: &[Vec3]| -> f64 {
        let grid = NeighbourGrid::over(to, cell);
        from.iter()
            .map(|p| {
                let mut best = f32::INFINITY;
                grid.for_each_candidate(*p, |j| {
                    best = best.min(p.distance_squared(to[j as usize]))
                });
                if !best.is_finite() {
                    best = to
                        .iter()
                        .map(|q| p.distance_squared(*q))
                        .fold(f32::INFINITY, f32::min);
                }
                best.sqrt() as f64
            })
            .sum::<f64>()
            / from.len() as f64
    };
    (0.5 * (one_way(a, b) + one_way(b, a))) as f32
}

/// The kinetic energy per unit mass of the fluid's motion below the scale `radius` (J/kg,
/// m^2/s^2): `1/N sum_i 1/2 |v_i - v~_i|^2`, with `v~` the fluid's own velocity averaged
/// at the scale `radius`: the cubic-spline average `sum_j W_ij v_j / sum_j W_ij` (support
/// `radius`, `j` over the fluid) taken at the nodes of a lattice of spacing `radius / 2`
/// and interpolated trilinearly to each particle from the 8 nodes of its lattice cell
/// (`grid`: cells of at least `radius` over `position`). A frame metric: the lattice
/// keeps it at about `N (2 d / radius)^3` averages instead of one per particle, which at
/// the paper's sizes (`radius` 12 fluid spacings) would be thousands of neighbours each.
///
/// The measure of the paper's "detail": control (of every method compared here) acts
/// through control particles at a spacing `s` and radius `H = 2 s`, so what the fluid does
/// at scales below `H` is its own motion, which detail-preserving control should leave
/// alone. The coarse average removes the control-driven flow whatever the method (the
/// bulk motion towards the target, a whole-body rotation), which the mean vorticity does
/// not: a fluid turning as a body has vorticity and no detail. A fluid at rest, or moving
/// as a rigid translation, has none.
pub fn detail_energy(
    position: &[Vec3],
    velocity: &[Vec3],
    grid: &NeighbourGrid,
    radius: f32,
) -> f32 {
    let n = position.len();
    if n == 0 {
        return 0.0;
    }
    let k = crate::kernel::CubicSpline::new(radius);
    let step = 0.5 * radius;
    let lo = position.iter().fold(Vec3::INFINITY, |a, p| a.min(*p));
    let hi = position.iter().fold(Vec3::NEG_INFINITY, |a, p| a.max(*p));
    // Nodes `lo + step * c`, `c` in `[0, dims)` on each axis: every particle lies in a
    // cell whose 8 corners are nodes.
    let dims = ((hi - lo) / step).floor().as_uvec3() + 2;
    let node = |c: glam::UVec3| (c.x + dims.x * (c.y + dims.y * c.z)) as usize;
    let cell_of = |p: Vec3| {
        let f = (p - lo) / step;
        let c = f.floor().as_uvec3().min(dims - 2);
        (c, f - c.as_vec3())
    };
    // The nodes some particle's cell touches, averaged once each.
    let mut needed = vec![false; (dims.x * dims.y * dims.z) as usize];
    for p in position {
        let (c, _) = cell_of(*p);
        for corner in 0..8u32 {
            let o = glam::UVec3::new(corner & 1, (corner >> 1) & 1, corner >> 2);
            needed[node(c + o)] = true;
        }
    }
    let nodes: Vec<usize> = (0..needed.len()).filter(|&i| needed[i]).collect();
    let mut averages = vec![Vec3::ZERO; nodes.len()];
    crate::parallel::for_each_mut(&mut averages, |a, out| {
        let i = nodes[a] as u32;
        let c = glam::UVec3::new(i % dims.x, (i / dims.x) % dims.y, i / (dims.x * dims.y));
        let x = lo + step * c.as_vec3();
        let (mut wv, mut ws) = (Vec3::ZERO, 0.0f32);
        grid.for_each_within(position, x, radius, |j, _, r2| {
            let w = k.w(r2.sqrt());
            wv += w * velocity[j as usize];
            ws += w;
        });
        // A node is a corner of a particle's cell, within `sqrt(3) / 2 radius` of it, so
        // `ws > 0`.
        *out = if ws > 0.0 { wv / ws } else { Vec3::ZERO };
    });
    let mut slot = vec![u32::MAX; needed.len()];
    for (a, &i) in nodes.iter().enumerate() {
        slot[i] = a as u32;
    }
    let sum = crate::parallel::sum(n, |i| {
        let (c, f) = cell_of(position[i]);
        let mut coarse = Vec3::ZERO;
        for corner in 0..8u32 {
            let o = glam::UVec3::new(corner & 1, (corner >> 1) & 1, corner >> 2);
            let t = Vec3::select(o.as_vec3().cmpgt(Vec3::ZERO), f, Vec3::ONE - f);
            coarse += t.x * t.y * t.z * averages[slot[node(c + o)] as usize];
        }
        0.5 * f64::from((velocity[i] - coarse).length_squared())
    });
    (sum / n as f64) as f32
}

/// Mean vorticity magnitude (1/s): `|omega_i|` with
/// `omega_i = sum_j (m / rho_j) (v_j - v_i) x grad W_ij`, averaged over the particles.
/// Each pair once ([`crate::parallel::scatter_pairs`]; `(v_i - v_j) x grad W_ji` is the
/// same cross product), into a vector per particle allocated per call (a frame metric,
/// not a step).
pub fn mean_vorticity<K: SphKernel>(
    ctx: &SphContext<K>,
    velocity: &[Vec3],
    density: &[f32],
) -> f32 {
    let n = velocity.len();
    if n == 0 {
        return 0.0;
    }
    let k = ctx.kernel;
    let nb = ctx.fluid_nb;
    let mut omega = vec![Vec3::ZERO; n];
    crate::parallel::scatter_pairs(&mut omega, nb.scatter_chunk(), |i, out| {
        let (xi, vi) = (ctx.position[i], velocity[i]);
        let vol_i = ctx.mass / density[i];
        let mut w = Vec3::ZERO;
        for &j in nb.later(i) {
            let j = j as usize;
            let x = xi - ctx.position[j];
            let c = (velocity[j] - vi).cross(k.grad_w(x, x.length()));
            w += (ctx.mass / density[j]) * c;
            *out.get_mut(j) += vol_i * c;
        }
        *out.get_mut(i) += w;
    });
    let sum = crate::parallel::sum(n, |i| omega[i].length() as f64);
    (sum / n as f64) as f32
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::CubicSpline;

    #[test]
    fn chamfer_of_shifted_sets_is_the_shift() {
        let a: Vec<Vec3> = (0..10)
            .map(|i| Vec3::new(i as f32 * 0.1, 0.0, 0.0))
            .collect();
        let b: Vec<Vec3> = a.iter().map(|p| *p + Vec3::new(0.0, 0.03, 0.0)).collect();
        assert!((chamfer(&a, &b, 0.1) - 0.03).abs() < 1e-5);
        assert_eq!(chamfer(&a, &a, 0.1), 0.0);
    }

    /// A block of `n^3` points at spacing `d` with velocities `v(index, position)`.
    fn block(n: i32, d: f32, v: impl Fn(i32, Vec3) -> Vec3) -> (Vec<Vec3>, Vec<Vec3>) {
        let mut x = Vec::new();
        let mut u = Vec::new();
        for k in 0..n {
            for j in 0..n {
                for i in 0..n {
                    let p = Vec3::new(i as f32, j as f32, k as f32) * d;
                    x.push(p);
                    u.push(v(i + j + k, p));
                }
            }
        }
        (x, u)
    }

    #[test]
    fn detail_energy_sees_small_scale_motion_only() {
        let (d, h) = (0.01, 0.04);
        let detail =
            |(x, u): (Vec<Vec3>, Vec<Vec3>)| detail_energy(&x, &u, &NeighbourGrid::over(&x, h), h);
        // Moving as one body: no detail, however fast.
        let e = detail(block(10, d, |_, _| Vec3::new(3.0, -2.0, 1.0)));
        assert!(e < 1e-9, "translation: {e}");
        // A linear shear (0.9 m/s across the block, kinetic energy 0.041 J/kg): the
        // symmetric average reproduces a linear field inside, so only the block's faces
        // count, where the average is one-sided (1.3 % of it, measured).
        let shear = block(10, d, |_, p| Vec3::new(10.0 * p.y - 0.45, 0.0, 0.0));
        let kinetic = shear
            .1
            .iter()
            .map(|v| 0.5 * v.length_squared())
            .sum::<f32>()
            / 1000.0;
        let e = detail(shear);
        assert!(e < 0.02 * kinetic, "shear: {e} against {kinetic}");
        // Neighbours moving against each other at +-1 m/s: nearly all of the energy
        // (0.5 J/kg) is detail (0.49994, measured).
        let e = detail(block(10, d, |c, _| {
            Vec3::X * if c % 2 == 0 { 1.0 } else { -1.0 }
        }));
        assert!(e > 0.45 && e <= 0.5 + 1e-6, "checkerboard: {e}");
        // Nothing to measure.
        assert_eq!(detail((Vec::new(), Vec::new())), 0.0);
    }

    #[test]
    fn fill_and_leak_count_what_they_say() {
        let h = 0.1;
        let k = CubicSpline::new(h);
        // A lattice of fluid at spacing 0.05 around target 0; nothing at target 1.
        let mut fluid = Vec::new();
        for i in -3..=3 {
            for j in -3..=3 {
                for l in -3..=3 {
                    fluid.push(Vec3::new(i as f32, j as f32, l as f32) * 0.05);
                }
            }
        }
        let mass = 1000.0 * 0.05f32.powi(3);
        let g = NeighbourGrid::over(&fluid, h);
        let targets = [Vec3::ZERO, Vec3::new(2.0, 0.0, 0.0)];
        let f = fill_ratio(&k, &targets, &fluid, &g, mass, 1000.0, 0.5);
        assert_eq!(f, 0.5);
        let cg = NeighbourGrid::over(&targets, 0.2);
        // Within 0.2 of target 0: |p| <= 0.2.
        let want = fluid.iter().filter(|p| p.length() > 0.2).count();
        assert_eq!(leaked(&fluid, &targets, &cg, 0.2), want);
    }

    /// Over each pair once, the mean vorticity equals (to rounding) the sum over every
    /// particle's whole neighbourhood; a uniform flow has none, and a rigid rotation at
    /// `Omega` has about `2 Omega` inside the fluid, less at its surface.
    #[test]
    fn mean_vorticity_over_each_pair_once_is_the_full_sum() {
        let (d, h) = (0.05, 0.1);
        let k = CubicSpline::new(h);
        let lattice = crate::sph::fixtures::jittered_lattice(12, d, 0.2, h);
        let pos = &lattice.position;
        let mass = 1000.0 * d * d * d;
        let ctx = lattice.context(k, mass, false);
        let omega = 2.0f32;
        let centre = Vec3::splat(5.5 * d);
        let spin: Vec<Vec3> = pos
            .iter()
            .map(|p| Vec3::Z.cross(*p - centre) * omega)
            .collect();
        let density: Vec<f32> = pos.iter().map(|p| 950.0 + 100.0 * p.x).collect();
        let got = mean_vorticity(&ctx, &spin, &density);
        let full_ctx = lattice.context(k, mass, true);
        let want = (0..pos.len())
            .map(|i| {
                let mut w = glam::DVec3::ZERO;
                full_ctx.for_fluid(i, |j, x, r| {
                    let c = (spin[j] - spin[i]).cross(k.grad_w(x, r));
                    w += (c * (mass / density[j])).as_dvec3();
                });
                w.length()
            })
            .sum::<f64>()
            / pos.len() as f64;
        assert!(
            (got as f64 - want).abs() <= 1e-5 * want,
            "{got} against {want}"
        );
        assert!(
            got > 1.0 * omega && got < 2.2 * omega,
            "rigid rotation at {omega}: {got}"
        );
        let uniform = vec![Vec3::new(0.3, -1.0, 2.0); pos.len()];
        assert_eq!(mean_vorticity(&ctx, &uniform, &density), 0.0);
    }
}

/// The morph measures of a running control scene.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MorphMetrics {
    /// Index of the target being morphed to.
    pub target: usize,
    /// Morph progress in `[0, 1]`.
    pub progress: f32,
    /// Fraction of the current target's control particles with fluid density of at least
    /// half the rest density around them.
    pub fill_ratio: f32,
    /// Fluid particles farther than the control radius from every source and target
    /// control particle.
    pub leaked: usize,
    /// Chamfer distance between the fluid and the current target's control particles (m).
    pub chamfer: f32,
    /// Mean vorticity magnitude of the fluid (1/s).
    pub mean_vorticity: f32,
    /// Kinetic energy per unit mass of the fluid's motion below the control radius `H`
    /// (J/kg, [`detail_energy`]): the detail.
    pub detail_energy: f32,
}
