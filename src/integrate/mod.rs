//! Stage 5, integrate: viscosity, the CFL-adaptive time step, symplectic Euler, and the
//! container/obstacle guard.

use crate::boundary::Solid;
use crate::kernel::SphKernel;
use crate::sph::SphContext;
use glam::Vec3;

/// Bounds and factor of the adaptive step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CflSettings {
    /// CFL factor `lambda`.
    pub cfl: f32,
    /// Smallest step (s).
    pub dt_min: f32,
    /// Largest step (s).
    pub dt_max: f32,
    /// Particle spacing `d` (m).
    pub spacing: f32,
    /// Support radius `h` (m).
    pub support: f32,
    /// Speed of sound for weakly compressible solvers (m/s), 0 for incompressible ones.
    pub sound_speed: f32,
    /// The kinematic viscosity of the explicit laminar viscosity (m^2/s; the wall friction
    /// is implicit), 0 for none: the step stays under `0.125 h^2 / nu` (the
    /// diffusion limit of Morris et al. 1997).
    pub viscosity: f32,
}

/// The chosen step and whether the CFL condition wanted less than `dt_min`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepSize {
    /// The step to take (s).
    pub dt: f32,
    /// The CFL condition asked for a step below `dt_min`.
    pub violated: bool,
}

/// CFL step: `lambda d / (c + v_max)` with `v_max = max |v_i + dt_prev a_i|`, for
/// weakly compressible solvers also `0.25 sqrt(h / a_max)`, and `0.125 h^2 / nu` with
/// explicit viscous terms; bounded to `[dt_min, dt_max]`.
pub fn cfl_time_step(
    s: &CflSettings,
    velocity: &[Vec3],
    acceleration: &[Vec3],
    dt_prev: f32,
) -> StepSize {
    let mut v2 = 0.0f32;
    let mut a2 = 0.0f32;
    for (v, a) in velocity.iter().zip(acceleration) {
        v2 = v2.max((*v + *a * dt_prev).length_squared());
        a2 = a2.max(a.length_squared());
    }
    let mut dt = s.dt_max;
    let speed = v2.sqrt() + s.sound_speed;
    if speed > 0.0 {
        dt = dt.min(s.cfl * s.spacing / speed);
    }
    if s.sound_speed > 0.0 && a2 > 0.0 {
        dt = dt.min(0.25 * (s.support / a2.sqrt()).sqrt());
    }
    if s.viscosity > 0.0 {
        dt = dt.min(0.125 * s.support * s.support / s.viscosity);
    }
    if dt.is_nan() || dt < s.dt_min {
        StepSize {
            dt: s.dt_min,
            violated: true,
        }
    } else {
        StepSize {
            dt,
            violated: false,
        }
    }
}

/// XSPH: `a_i += (c / dt) sum_j (m / rho_j) (v_j - v_i) W_ij`, each pair once (its kernel
/// value added to both ends, [`crate::parallel::scatter_pairs`]): the fluid lists are
/// symmetric (the same distance test both ways). `kernel`: the pairs' `W_ij` aligned with
/// [`crate::grid::NeighbourLists::later_range`] where a sweep over the same positions kept
/// them (DFSPH's density sweep: the same values, so the same bits), else `None` and they
/// are evaluated here.
pub fn add_xsph<K: SphKernel>(
    ctx: &SphContext<K>,
    kernel: Option<&[f32]>,
    velocity: &[Vec3],
    density: &[f32],
    strength: f32,
    dt: f32,
    acceleration: &mut [Vec3],
) {
    let k = ctx.kernel;
    match kernel {
        Some(w) => {
            assert_eq!(
                w.len(),
                ctx.fluid_nb.later_pairs(),
                "kernel values per pair"
            );
            xsph_with(
                ctx,
                velocity,
                density,
                strength,
                dt,
                acceleration,
                |n, _, _| w[n],
            );
        }
        None => xsph_with(
            ctx,
            velocity,
            density,
            strength,
            dt,
            acceleration,
            |_, i, j| k.w((ctx.position[i] - ctx.position[j]).length()),
        ),
    }
}

/// [`add_xsph`] with `w(n, i, j)` the kernel value of pair `n` (its position in the flat
/// order of the pairs taken once), between `i` and `j`.
fn xsph_with<K: SphKernel>(
    ctx: &SphContext<K>,
    velocity: &[Vec3],
    density: &[f32],
    strength: f32,
    dt: f32,
    acceleration: &mut [Vec3],
    w: impl Fn(usize, usize, usize) -> f32 + Sync + Send,
) {
    let c = strength / dt * ctx.mass;
    let nb = ctx.fluid_nb;
    // Each pair once (the lists are symmetric): its kernel value serves both ends.
    crate::parallel::scatter_pair_runs(acceleration, nb.scatter_chunk(), |run, out| {
        xsph_run(nb, velocity, density, c, &w, run, out)
    });
}

crate::wide_fn! {
    /// [`xsph_with`] of the particles of `run`, in order (one call a chunk, compiled wide
    /// as the solver sweeps are).
    fn xsph_run<W: Fn(usize, usize, usize) -> f32> (
        nb: &crate::grid::NeighbourLists,
        velocity: &[Vec3],
        density: &[f32],
        c: f32,
        w: &W,
        run: std::ops::Range<usize>,
        out: &mut crate::parallel::Window<Vec3>,
    ) -> () {
        for (i, at, later) in nb.later_run(run) {
            let vi = velocity[i];
            // `c / rho_i` once per particle: one division per pair, as with full lists.
            let ci = c / density[i];
            let mut s = Vec3::ZERO;
            for (n, &j) in (at..).zip(later) {
                let j = j as usize;
                let w = w(n, i, j);
                let dv = velocity[j] - vi;
                s += dv * (w / density[j]);
                *out.get_mut(j) -= (ci * w) * dv;
            }
            *out.get_mut(i) += c * s;
        }
    }
}

/// Laminar viscosity (Morris et al. 1997):
/// `a_i += 10 nu sum_j (m / rho_j) (v_ij . x_ij) / (|x_ij|^2 + 0.01 h^2) grad W_ij`, each
/// pair once (see [`add_xsph`]).
pub fn add_laminar<K: SphKernel>(
    ctx: &SphContext<K>,
    velocity: &[Vec3],
    density: &[f32],
    nu: f32,
    acceleration: &mut [Vec3],
) {
    let k = ctx.kernel;
    let h2 = 0.01 * k.support() * k.support();
    let c = 10.0 * nu * ctx.mass;
    let nb = ctx.fluid_nb;
    // Each pair once, as XSPH: `v_ij . x_ij` is the same from both ends and the kernel
    // gradient changes sign.
    crate::parallel::scatter_pairs(acceleration, nb.scatter_chunk(), |i, out| {
        let (xi, vi) = (ctx.position[i], velocity[i]);
        let ci = c / density[i];
        let mut s = Vec3::ZERO;
        for &j in nb.later(i) {
            let j = j as usize;
            let x = xi - ctx.position[j];
            let r = x.length();
            let g = k.grad_w(x, r);
            let q = (vi - velocity[j]).dot(x) / (r * r + h2);
            s += (q / density[j]) * g;
            *out.get_mut(j) -= (ci * q) * g;
        }
        *out.get_mut(i) += c * s;
    });
}

/// Wall friction: the laminar term of [`add_laminar`] against the static wall (`v_b = 0`)
/// with kinematic viscosity `nu`, `a_i = 10 nu sum_b V_b (v_i . x_ib) / (|x_ib|^2 +
/// 0.01 h^2) grad W_ib = -C_i v_i`, over the boundary particles and, for the implicit walls,
/// over four points of each wall surface within reach, half a support apart around its
/// nearest point with a quarter of the wall volume within the support each
/// (SPlisHSPlasH's samples of an implicit wall for its boundary viscosity; one point at
/// the nearest point would feel no tangential flow, `v_i . x_ib` vanishing for it).
///
/// The wall does not move, so the term involves `v_i` alone, through the symmetric
/// positive semi-definite `C_i = 10 nu sum_b V_b |W'(r)| / r x_ib x_ib^T / (r^2 + 0.01
/// h^2)`: it is applied implicitly, `a_i += ((I + dt C_i)^-1 v_i - v_i) / dt`, which
/// slows the particle without ever reversing it, at any step size (the explicit term
/// needs `dt < 0.125 h^2 / nu`: the step of the fine scenes would pay for walls their
/// fluid never touches).
pub fn add_wall_friction<K: SphKernel>(
    ctx: &SphContext<K>,
    velocity: &[Vec3],
    nu: f32,
    dt: f32,
    acceleration: &mut [Vec3],
) {
    let k = ctx.kernel;
    let h = k.support();
    let h2 = 0.01 * h * h;
    let c = 10.0 * nu * dt;
    let half = 0.5 * h;
    crate::parallel::for_each_mut(acceleration, |i, a| {
        let (xi, vi) = (ctx.position[i], velocity[i]);
        // `dt C_i` without the factor `10 nu dt`.
        let mut m = glam::Mat3::ZERO;
        let mut add = |x: Vec3, r: f32, v: f32| {
            // grad W = -(|W'| / r) x, so -grad W x^T = (|W'| / r) x x^T.
            let g = k.grad_w(x, r);
            let w = -v / (r * r + h2);
            m += glam::Mat3::from_cols(g * x.x, g * x.y, g * x.z) * w;
        };
        ctx.for_boundary(i, |_, x, r, v| add(x, r, v));
        ctx.walls.for_each_wall_point(xi, |p| {
            let (t1, t2) = p.normal.any_orthonormal_pair();
            let v = 0.25 * p.volume;
            for q in [t1, -t1, t2, -t2] {
                let x = xi - (p.point + half * q);
                add(x, x.length(), v);
            }
        });
        if m != glam::Mat3::ZERO {
            let system = glam::Mat3::IDENTITY + m * c;
            let slowed = system.inverse() * vi;
            *a += (slowed - vi) / dt;
        }
    });
}

/// Newton iterations of [`add_wall_contact`]'s backward Euler step.
const CONTACT_NEWTON: usize = 4;

/// The implicit walls' contact force for a solver with long steps (DFSPH): the force of
/// [`crate::pressure::wcsph::add_pressure_acceleration`]'s contact term, `-(p(e) / rho_0)
/// grad e` within [`crate::boundary::density_map::DFSPH_CONTACT_DISTANCE`] of a wall, `p` the
/// Tait pressure of `(stiffness, gamma)`, taken implicitly along the wall's normal `n`:
/// the normal velocity after the step is the `u` with `u = v_n + dt a_n(x + dt v')`
/// (backward Euler, `v` with the other accelerations already in `acceleration`, `v'` the
/// velocity after the step), solved by a few Newton steps. Stable at any step, and a
/// particle that the step would carry into the contact is turned within the step. Acts
/// where the step would take a particle within the contact distance.
pub fn add_wall_contact(
    walls: &crate::boundary::DensityMap,
    position: &[Vec3],
    velocity: &[Vec3],
    (rest_density, stiffness, gamma): (f32, f32, f32),
    dt: f32,
    acceleration: &mut [Vec3],
) {
    let force = |x: Vec3| {
        crate::pressure::wcsph::wall_contact_force(
            walls,
            x,
            crate::boundary::density_map::DFSPH_CONTACT_DISTANCE,
            rest_density,
            (stiffness, gamma),
        )
    };
    // The force along `n` (away from the wall) at `x`, and its stiffness `-d/dq` there.
    let along = |x: Vec3, n: Vec3| {
        let eps = 1e-3 * walls.support();
        let (f1, f2) = (force(x).1.dot(n), force(x - eps * n).1.dot(n));
        (f1, ((f2 - f1) / eps).max(0.0))
    };
    crate::parallel::for_each_mut(acceleration, |i, a| {
        // Where the step would take the particle without the contact.
        let v = velocity[i] + dt * *a;
        let (x0, x) = (position[i], position[i] + dt * velocity[i] + dt * dt * *a);
        let (e, f) = force(x);
        if e <= 0.0 || f == Vec3::ZERO {
            return;
        }
        let n = f.normalize();
        // Backward Euler along n, solved by Newton's method: the normal velocity u after
        // the step with u = v_n + dt a_n(x0 + dt u).
        let vn = v.dot(n);
        let mut u = vn;
        for _ in 0..CONTACT_NEWTON {
            let (fa, k) = along(x0 + dt * (v + (u - vn) * n), n);
            u -= (u - vn - dt * fa) / (1.0 + dt * dt * k);
        }
        *a += n * ((u - vn) / dt);
    });
}

/// `v += dt a`.
pub fn advance_velocity(velocity: &mut [Vec3], acceleration: &[Vec3], dt: f32) {
    crate::parallel::for_each_mut(velocity, |i, v| *v += dt * acceleration[i]);
}

/// `x += dt v`, then keeps particles inside `[min, max]` and outside the solids. Returns
/// how many particles had to be put back: with working particle boundaries this is zero,
/// and it is reported in the step statistics rather than hidden.
pub fn advance_position(
    position: &mut [Vec3],
    velocity: &mut [Vec3],
    dt: f32,
    min: Vec3,
    max: Vec3,
    solids: &[Solid],
) -> u32 {
    // Put-backs are counted (an integer sum: the same whatever the order).
    let corrected = std::sync::atomic::AtomicU32::new(0);
    crate::parallel::for_each_mut2(position, velocity, |_, x, v| {
        *x += dt * *v;
        let mut count = 0;
        let inside = x.cmpge(min).all() && x.cmple(max).all();
        if !inside || !x.is_finite() {
            for a in 0..3 {
                if x[a] < min[a] {
                    x[a] = min[a];
                    v[a] = v[a].max(0.0);
                } else if x[a] > max[a] {
                    x[a] = max[a];
                    v[a] = v[a].min(0.0);
                }
            }
            count += 1;
        }
        for s in solids {
            if let Some((p, n)) = s.push_out(*x) {
                *x = p;
                let vn = v.dot(n);
                if vn < 0.0 {
                    *v -= vn * n;
                }
                count += 1;
            }
        }
        if count > 0 {
            corrected.fetch_add(count, std::sync::atomic::Ordering::Relaxed);
        }
    });
    corrected.into_inner()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::NeighbourLists;

    fn settings() -> CflSettings {
        CflSettings {
            cfl: 0.4,
            dt_min: 1e-5,
            dt_max: 0.01,
            spacing: 0.01,
            support: 0.02,
            sound_speed: 0.0,
            viscosity: 0.0,
        }
    }

    /// A jittered lattice in cell order, with a shear flow and uneven densities: `f(ctx,
    /// velocity, density, full)`, the context over the simulation's lists (each pair once)
    /// and `full` every pair from both ends (for the references).
    fn shear_flow(
        f: impl FnOnce(&SphContext<crate::kernel::CubicSpline>, &[Vec3], &[f32], &NeighbourLists),
    ) {
        use crate::kernel::{CubicSpline, SphKernel};
        let d = 0.01;
        let h = 2.0 * d;
        let k = CubicSpline::new(h);
        let lattice = crate::sph::fixtures::jittered_lattice(24, d, 0.3, h);
        let pos = &lattice.position;
        let vel: Vec<Vec3> = pos
            .iter()
            .map(|p| Vec3::new(p.y * 10.0, -p.z, p.x * p.x))
            .collect();
        let rho: Vec<f32> = pos.iter().map(|p| 950.0 + 100.0 * p.x / 0.25).collect();
        let ctx = lattice.context(k, 1000.0 * d * d * d, false);
        f(&ctx, &vel, &rho, &lattice.full);
    }

    /// Per particle, `|a_i - c sum_j t_ij|` within f32 rounding of the terms' sizes.
    fn matches_the_full_sum(acc: &[Vec3], c: f64, terms: impl Fn(usize) -> Vec<glam::DVec3>) {
        for (i, a) in acc.iter().enumerate() {
            let t = terms(i);
            let want: glam::DVec3 = t.iter().sum();
            let size: f64 = t.iter().map(|t| t.length()).sum();
            let err = (a.as_dvec3() - c * want).length();
            assert!(
                err <= 1e-5 * c * size,
                "particle {i}: {a} against {}",
                c * want
            );
        }
    }

    #[test]
    fn xsph_over_each_pair_once_matches_the_full_sum_and_cancels_in_pairs() {
        use crate::kernel::SphKernel;
        shear_flow(|ctx, vel, rho, nb| {
            let (k, pos) = (ctx.kernel, ctx.position);
            let (strength, dt) = (0.05, 1e-3);
            let mut acc = vec![Vec3::ZERO; pos.len()];
            add_xsph(ctx, None, vel, rho, strength, dt, &mut acc);
            let c = (strength / dt * ctx.mass) as f64;
            matches_the_full_sum(&acc, c, |i| {
                nb.of(i)
                    .iter()
                    .map(|&j| {
                        let j = j as usize;
                        let w = k.w((pos[i] - pos[j]).length()) as f64;
                        (vel[j] - vel[i]).as_dvec3() * (w / rho[j] as f64)
                    })
                    .collect()
            });
            // Equal densities: the two ends of a pair get opposite terms, the total is zero.
            let even = vec![1000.0f32; pos.len()];
            let mut acc = vec![Vec3::ZERO; pos.len()];
            add_xsph(ctx, None, vel, &even, strength, dt, &mut acc);
            let total: glam::DVec3 = acc.iter().map(|a| a.as_dvec3()).sum();
            let scale: f64 = acc.iter().map(|a| a.as_dvec3().length()).sum();
            assert!(total.length() <= 1e-5 * scale, "{total} against {scale}");
        });
    }

    /// The kernel values DFSPH's density sweep keeps per pair (with the vector cache) give
    /// XSPH bit for bit the accelerations it gets by evaluating them itself; with the
    /// memory settings `Radial` and `Off`, or without `keep_kernel`, nothing is kept.
    #[test]
    fn xsph_from_the_kept_kernel_values_is_the_same_bits() {
        use crate::pressure::dfsph::{DfsphState, PairCache, density_and_pair_gradients};
        shear_flow(|ctx, vel, rho, _| {
            let (strength, dt) = (0.05, 1e-3);
            let mut evaluated = vec![Vec3::ZERO; vel.len()];
            add_xsph(ctx, None, vel, rho, strength, dt, &mut evaluated);
            {
                let cache = PairCache::Vector;
                let mut state = DfsphState::default();
                let mut density = vec![0.0; vel.len()];
                density_and_pair_gradients(ctx, &mut state, cache, true, &mut density);
                let kept = state.pair_kernel_for(ctx.fluid_nb).expect("kept");
                assert_eq!(kept.len(), ctx.fluid_nb.later_pairs());
                let mut cached = vec![Vec3::ZERO; vel.len()];
                add_xsph(ctx, Some(kept), vel, rho, strength, dt, &mut cached);
                for (a, b) in evaluated.iter().zip(&cached) {
                    assert_eq!(
                        a.to_array().map(f32::to_bits),
                        b.to_array().map(f32::to_bits)
                    );
                }
            }
            for (cache, keep) in [
                (PairCache::Off, true),
                (PairCache::Radial, true),
                (PairCache::Vector, false),
            ] {
                let mut state = DfsphState::default();
                let mut density = vec![0.0; vel.len()];
                density_and_pair_gradients(ctx, &mut state, cache, keep, &mut density);
                assert!(
                    state.pair_kernel_for(ctx.fluid_nb).is_none(),
                    "{cache:?} {keep}"
                );
                assert_eq!(state.pair_kernel.capacity(), 0, "{cache:?} {keep}");
            }
        });
    }

    #[test]
    fn laminar_viscosity_over_each_pair_once_matches_the_full_sum() {
        use crate::kernel::SphKernel;
        shear_flow(|ctx, vel, rho, nb| {
            let (k, pos) = (ctx.kernel, ctx.position);
            let nu = 1e-3;
            let mut acc = vec![Vec3::ZERO; pos.len()];
            add_laminar(ctx, vel, rho, nu, &mut acc);
            let h2 = 0.01 * (k.support() * k.support()) as f64;
            matches_the_full_sum(&acc, (10.0 * nu * ctx.mass) as f64, |i| {
                nb.of(i)
                    .iter()
                    .map(|&j| {
                        let j = j as usize;
                        let x = pos[i] - pos[j];
                        let g = k.grad_w(x, x.length()).as_dvec3();
                        let xd = x.as_dvec3();
                        let q = (vel[i] - vel[j]).as_dvec3().dot(xd) / (xd.length_squared() + h2);
                        g * (q / rho[j] as f64)
                    })
                    .collect()
            });
        });
    }

    #[test]
    fn cfl_step_follows_the_fastest_particle() {
        let s = settings();
        let v = [Vec3::ZERO, Vec3::new(2.0, 0.0, 0.0)];
        let a = [Vec3::ZERO; 2];
        let st = cfl_time_step(&s, &v, &a, 0.0);
        assert!((st.dt - 0.4 * 0.01 / 2.0).abs() < 1e-7);
        assert!(!st.violated);
        // At rest the step is the upper bound.
        assert_eq!(
            cfl_time_step(&s, &[Vec3::ZERO], &[Vec3::ZERO], 0.0).dt,
            0.01
        );
        // Too fast: held at dt_min and reported.
        let st = cfl_time_step(&s, &[Vec3::splat(1e4)], &[Vec3::ZERO], 0.0);
        assert!(st.violated && st.dt == 1e-5);
        // NaN velocities never give a NaN step.
        let st = cfl_time_step(&s, &[Vec3::NAN], &[Vec3::ZERO], 0.0);
        assert!(st.dt.is_finite());
    }

    #[test]
    fn sound_speed_limits_weakly_compressible_steps() {
        let s = CflSettings {
            sound_speed: 20.0,
            ..settings()
        };
        let st = cfl_time_step(&s, &[Vec3::ZERO], &[Vec3::new(0.0, -9.81, 0.0)], 0.0);
        assert!((st.dt - 0.4 * 0.01 / 20.0).abs() < 1e-7, "{}", st.dt);
    }

    #[test]
    fn wall_friction_slows_flow_along_a_wall_and_never_reverses_it() {
        use crate::boundary::DensityMap;
        use crate::kernel::{CubicSpline, SphKernel};
        let d = 0.01;
        let k = CubicSpline::new(2.0 * d);
        let walls = DensityMap::new(&k, d, d * d * d, Some((Vec3::ZERO, Vec3::ONE)), &[]);
        // One particle resting half a spacing over the floor, one in the middle.
        let position = [Vec3::new(0.5, 0.5 * d, 0.5), Vec3::splat(0.5)];
        let mut none = NeighbourLists::default();
        none.set_empty(position.len());
        let ctx = SphContext {
            kernel: k,
            position: &position,
            fluid_nb: &none,
            boundary_nb: &none,
            boundary_position: &[],
            boundary_volume: &[],
            walls: &walls,
            mass: 1000.0 * d * d * d,
            rest_density: 1000.0,
        };
        let v = Vec3::new(1.0, 0.0, 0.5);
        let velocity = [v, v];
        let slowed = |nu: f32, dt: f32| {
            let mut a = [Vec3::ZERO; 2];
            add_wall_friction(&ctx, &velocity, nu, dt, &mut a);
            [v + dt * a[0], v + dt * a[1]]
        };
        // No wall within reach, no friction.
        assert_eq!(slowed(1e-3, 1e-3)[1], v);
        // Over the floor: the flow along it slows, in its own direction, more with more
        // friction; at any step, however large, it stops at most (implicit).
        let mut last = v.length();
        for nu in [1e-5, 1e-4, 1e-3] {
            let w = slowed(nu, 1e-3)[0];
            assert!(w.length() < last, "nu {nu}: {w}");
            assert!(w.normalize().dot(v.normalize()) > 0.999, "nu {nu}: {w}");
            last = w.length();
        }
        for dt in [1e-2, 1.0, 100.0] {
            let w = slowed(1.0, dt)[0];
            assert!(
                w.is_finite() && w.dot(v) >= 0.0 && w.length() < 1e-2 * v.length(),
                "{w}"
            );
        }
        // Flow towards the wall is damped too (the normal part of the samples' offsets).
        let down = [Vec3::new(0.0, -1.0, 0.0); 2];
        let mut a = [Vec3::ZERO; 2];
        add_wall_friction(&ctx, &down, 1e-3, 1e-3, &mut a);
        assert!(
            a[0].y > 0.0 && a[0].x.abs() < 1e-6 && a[0].z.abs() < 1e-6,
            "{}",
            a[0]
        );
    }

    #[test]
    fn guard_puts_escaped_particles_back_and_counts_them() {
        let mut x = vec![Vec3::new(0.5, 0.5, 0.5), Vec3::new(0.5, 0.01, 0.5)];
        let mut v = vec![Vec3::ZERO, Vec3::new(0.0, -1.0, 0.0)];
        let n = advance_position(&mut x, &mut v, 0.1, Vec3::ZERO, Vec3::ONE, &[]);
        assert_eq!(n, 1);
        assert_eq!(x[1].y, 0.0);
        assert_eq!(v[1].y, 0.0);
        let solid = Solid::Sphere {
            center: Vec3::splat(0.5),
            radius: 0.1,
        };
        let n = advance_position(&mut x, &mut v, 0.0, Vec3::ZERO, Vec3::ONE, &[solid]);
        assert_eq!(n, 1);
        assert!((x[0] - Vec3::new(0.5, 0.6, 0.5)).length() < 1e-6);
    }
}
