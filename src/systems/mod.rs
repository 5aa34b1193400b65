//! The thin systems of each stage: they fetch resources and call the pure functions of
//! the stage modules. The fluid stages' systems (over `grid`, `density`, `pressure` and
//! `integrate`) are here, the control stages' in [`control`], the morph mover's in
//! [`morph`].

pub mod control;
pub mod morph;
#[cfg(feature = "surface_mesh")]
pub mod surface;
pub mod timings;

use crate::density::{compute_density, density_error_percent};
use crate::grid::{
    COINCIDENT_FRACTION, ListKind, SEPARATION_FRACTION, permute, separate_coincident,
};
use crate::integrate::{
    CflSettings, add_laminar, add_wall_friction, add_xsph, advance_position, advance_velocity,
    cfl_time_step,
};
use crate::particles::{BoundaryParticles, FluidParticles};
use crate::pressure::{dfsph, wcsph};
use crate::resources::{
    FluidNeighbours, FluidParams, FluidSettings, SimulationClock, StepStats, WcsphParams,
};
use crate::scene::{SolverSpec, ViscositySpec};
use crate::with_kernel;
use bevy::prelude::*;

macro_rules! ctx {
    ($k:expr, $params:expr, $pos:expr, $nb:expr, $b:expr) => {
        crate::resources::sph_context($k, &$params, $pos, &$nb, &$b)
    };
}

/// NeighbourGrid: counting sort, periodic reorder of every per-particle array, lists, and
/// the separation of coincident particles (see [`separate_coincident`]).
pub fn update_neighbours(
    params: Res<FluidParams>,
    clock: Res<SimulationClock>,
    mut fluid: ResMut<FluidParticles>,
    mut nb: ResMut<FluidNeighbours>,
    boundary: Res<BoundaryParticles>,
    dfsph_state: Option<ResMut<dfsph::DfsphState>>,
    mut stats: ResMut<StepStats>,
) {
    let nb = &mut *nb;
    let fluid = &mut *fluid;
    let h = params.support_radius;
    nb.grid.build_fitted(&fluid.position);
    let every = params.performance.reorder_interval as u64;
    if every > 0 && clock.steps.is_multiple_of(every) {
        // density, pressure and acceleration are recomputed every step before use, so
        // they serve as the permutation's scratch (no buffers of their own).
        let FluidParticles {
            position,
            velocity,
            acceleration,
            density,
            id,
            ..
        } = fluid;
        let p = nb.grid.sorted_indices();
        permute(position, p, acceleration);
        permute(velocity, p, acceleration);
        permute(id, p, &mut nb.scratch_u32);
        if let Some(mut st) = dfsph_state {
            // The warm-start stiffness is carried between steps.
            st.resize(p.len());
            permute(&mut st.kappa_sum, p, density);
            permute(&mut st.kappa_v_sum, p, density);
        }
        nb.grid.mark_reordered();
    }
    let closest2 = nb.fluid.build(&nb.grid, &fluid.position, h, ListKind::Half);
    let min_distance = COINCIDENT_FRACTION * params.spacing;
    if closest2 < min_distance * min_distance {
        // Rare (API writes; sparse particles a morph pulls together): separate, list again.
        let push = SEPARATION_FRACTION * params.spacing;
        let mut which = std::mem::take(&mut nb.scratch_u32);
        let moved = separate_coincident(
            &mut fluid.position,
            &fluid.id,
            &nb.fluid,
            min_distance,
            push,
            params.container,
            &mut which,
        );
        tracing::debug!(
            "fluid step {}: {moved} particles closer than {min_distance} m to another moved \
             {push} m off",
            clock.steps
        );
        stats.coincident_separated += moved as u64;
        // Where every moved particle stayed in its cell (a push of a quarter of the
        // spacing usually keeps it there), a few chunks of the lists are searched again;
        // else the grid and all of them.
        if nb
            .fluid
            .relist_moved(&mut nb.grid, &fluid.position, h, &which)
            .is_none()
        {
            nb.grid.build_fitted(&fluid.position);
            nb.fluid.build(&nb.grid, &fluid.position, h, ListKind::Half);
        }
        nb.scratch_u32 = which;
    }
    if boundary.position.is_empty() {
        nb.boundary.set_empty(fluid.len());
    } else {
        nb.boundary
            .build(&boundary.grid, &fluid.position, h, ListKind::Against);
    }
}

/// Density: `rho_i`, and the start-of-step acceleration (gravity); in DFSPH scenes also
/// the factors and the pair cache, from the same sweep over the pairs.
pub fn compute_densities(
    params: Res<FluidParams>,
    settings: Res<FluidSettings>,
    mut fluid: ResMut<FluidParticles>,
    nb: Res<FluidNeighbours>,
    boundary: Res<BoundaryParticles>,
    dfsph_state: Option<ResMut<dfsph::DfsphState>>,
) {
    let FluidParticles {
        position,
        density,
        acceleration,
        ..
    } = &mut *fluid;
    let cache = params.performance.pair_cache;
    // The step's XSPH reads the kernel values of this sweep instead of evaluating them again.
    let keep_kernel = matches!(settings.viscosity, ViscositySpec::Xsph { .. });
    with_kernel!(params.kernel, params.support_radius, |k| {
        let ctx = ctx!(k, params, position, nb, boundary);
        match dfsph_state {
            // DFSPH's factors and pair gradients come from the same sweep (see
            // `dfsph::density_and_pair_gradients`).
            Some(mut st) => {
                dfsph::density_and_pair_gradients(&ctx, &mut st, cache, keep_kernel, density)
            }
            None => compute_density(&ctx, density),
        }
    });
    let g = settings.gravity;
    acceleration.iter_mut().for_each(|a| *a = g);
}

/// Density: the DFSPH factor `alpha_i` (DFSPH scenes only; found already computed with
/// the densities unless something moved the particles or rebuilt the lists in between).
pub fn compute_dfsph_factors(
    params: Res<FluidParams>,
    fluid: Res<FluidParticles>,
    nb: Res<FluidNeighbours>,
    boundary: Res<BoundaryParticles>,
    mut state: ResMut<dfsph::DfsphState>,
) {
    state.resize(fluid.len());
    with_kernel!(params.kernel, params.support_radius, |k| {
        let ctx = ctx!(k, params, &fluid.position, nb, boundary);
        dfsph::compute_factor(&ctx, &mut state, params.performance.pair_cache);
    });
}

/// Integrate: the CFL-adaptive step, shortened to land on `stop_at`.
pub fn choose_time_step(
    params: Res<FluidParams>,
    settings: Res<FluidSettings>,
    fluid: Res<FluidParticles>,
    mut clock: ResMut<SimulationClock>,
    mut stats: ResMut<StepStats>,
    morph: Option<Res<crate::control::state::MorphState>>,
    mut warn: MessageWriter<crate::messages::FluidStepWarning>,
) {
    let t = &*settings;
    let s = CflSettings {
        cfl: t.cfl,
        dt_min: t.dt_min,
        dt_max: t.dt_max,
        spacing: params.spacing,
        support: params.support_radius,
        sound_speed: params.sound_speed,
        viscosity: match t.viscosity {
            ViscositySpec::Laminar {
                kinematic_viscosity,
            } => kinematic_viscosity,
            _ => 0.0,
        },
    };
    let mut step = cfl_time_step(&s, &fluid.velocity, &fluid.acceleration, clock.dt);
    if let Some(m) = morph {
        // The control terms' own stability limit (stiff velocity terms, springs).
        let limit = m.params.time_step_limit();
        if step.dt > limit {
            step.violated |= limit < t.dt_min;
            step.dt = limit.max(t.dt_min);
        }
    }
    let mut dt = step.dt;
    if step.violated {
        if stats.cfl_violations == 0 {
            let reason = format!(
                "fluid step {} at t = {:.6} s: the stability limit wants a step below \
                 time.dt_min = {} s; steps are taken at dt_min and counted in \
                 StepStats::cfl_violations (lower dt_min, or for a fixed step lower dt_max, \
                 if the run becomes unstable)",
                clock.steps, clock.time, t.dt_min
            );
            tracing::warn!("{reason}");
            warn.write(crate::messages::FluidStepWarning {
                step: clock.steps,
                time: clock.time,
                reason,
            });
        }
        stats.cfl_violations += 1;
    }
    if let Some(stop) = clock.stop_at {
        let left = (stop - clock.time) as f32;
        if left > 0.0 && left < dt {
            dt = left;
        } else if left > dt && left < 1.5 * dt {
            // Two even steps rather than one full and one sliver.
            dt = 0.5 * left;
        }
    }
    clock.dt = dt;
    stats.dt = dt;
}

/// Integrate: DFSPH divergence-free solve on the start-of-step velocities.
pub fn dfsph_divergence(
    (params, settings): (Res<FluidParams>, Res<FluidSettings>),
    clock: Res<SimulationClock>,
    mut fluid: ResMut<FluidParticles>,
    nb: Res<FluidNeighbours>,
    boundary: Res<BoundaryParticles>,
    mut state: ResMut<dfsph::DfsphState>,
    mut stats: ResMut<StepStats>,
) {
    let SolverSpec::Dfsph {
        max_divergence_error,
        max_iterations,
        ..
    } = settings.solver
    else {
        return;
    };
    let FluidParticles {
        position, velocity, ..
    } = &mut *fluid;
    let r = with_kernel!(params.kernel, params.support_radius, |k| {
        let ctx = ctx!(k, params, position, nb, boundary);
        dfsph::divergence_solve(
            &ctx,
            velocity,
            &mut state,
            clock.dt,
            dfsph::SolveSettings {
                tolerance_percent: max_divergence_error,
                // As in SPlisHSPlasH: at least one iteration after the warm start.
                min_iterations: 1,
                max_iterations,
                iteration: params.performance.solver_iteration,
            },
            params.min_neighbours_divergence,
        )
    });
    stats.divergence_iterations = r.iterations;
    stats.divergence_error = r.error_percent;
}

/// Integrate: the implicit walls' contact force for DFSPH (WCSPH takes it with its
/// pressure), before the velocities are advanced and the pressure solve.
pub fn dfsph_wall_contact(
    params: Res<FluidParams>,
    clock: Res<SimulationClock>,
    mut fluid: ResMut<FluidParticles>,
    boundary: Res<BoundaryParticles>,
) {
    if boundary.walls.is_empty() {
        return;
    }
    let FluidParticles {
        position,
        velocity,
        acceleration,
        ..
    } = &mut *fluid;
    let (stiffness, gamma) = params.contact_eos;
    crate::integrate::add_wall_contact(
        &boundary.walls,
        position,
        velocity,
        (params.rest_density, stiffness, gamma),
        clock.dt,
        acceleration,
    );
}

/// Integrate: viscosity and wall friction (scenes with either only).
pub fn apply_viscosity(
    params: Res<FluidParams>,
    settings: Res<FluidSettings>,
    clock: Res<SimulationClock>,
    mut fluid: ResMut<FluidParticles>,
    nb: Res<FluidNeighbours>,
    boundary: Res<BoundaryParticles>,
    dfsph_state: Option<Res<dfsph::DfsphState>>,
) {
    let FluidParticles {
        position,
        velocity,
        density,
        acceleration,
        ..
    } = &mut *fluid;
    // The kernel values the density sweep kept for these lists (DFSPH with the vector
    // pair cache: `PairCache::keeps_kernel_values`).
    let kernel = dfsph_state
        .as_deref()
        .and_then(|st| st.pair_kernel_for(&nb.fluid));
    with_kernel!(params.kernel, params.support_radius, |k| {
        let ctx = ctx!(k, params, position, nb, boundary);
        match settings.viscosity {
            ViscositySpec::None => {}
            ViscositySpec::Xsph { strength } => add_xsph(
                &ctx,
                kernel,
                velocity,
                density,
                strength,
                clock.dt,
                acceleration,
            ),
            ViscositySpec::Laminar {
                kinematic_viscosity,
            } => add_laminar(&ctx, velocity, density, kinematic_viscosity, acceleration),
        }
        if settings.wall_friction > 0.0 {
            add_wall_friction(
                &ctx,
                velocity,
                settings.wall_friction,
                clock.dt,
                acceleration,
            );
        }
    });
}

/// Integrate: WCSPH pressure from the equation of state and its acceleration.
pub fn wcsph_pressure(
    params: Res<FluidParams>,
    wc: Res<WcsphParams>,
    mut fluid: ResMut<FluidParticles>,
    nb: Res<FluidNeighbours>,
    boundary: Res<BoundaryParticles>,
) {
    let FluidParticles {
        position,
        density,
        pressure,
        acceleration,
        ..
    } = &mut *fluid;
    wcsph::compute_pressure(
        density,
        params.rest_density,
        wc.stiffness,
        wc.gamma,
        pressure,
    );
    with_kernel!(params.kernel, params.support_radius, |k| {
        let ctx = ctx!(k, params, position, nb, boundary);
        let eos = Some((wc.stiffness, wc.gamma));
        wcsph::add_pressure_acceleration(&ctx, density, pressure, eos, acceleration);
    });
}

/// Integrate: `v += dt a` with the non-pressure (and, for WCSPH, pressure) acceleration.
pub fn advance_velocities(clock: Res<SimulationClock>, mut fluid: ResMut<FluidParticles>) {
    let FluidParticles {
        velocity,
        acceleration,
        ..
    } = &mut *fluid;
    advance_velocity(velocity, acceleration, clock.dt);
}

/// Integrate: DFSPH constant-density solve on the predicted velocities.
pub fn dfsph_pressure(
    (params, settings): (Res<FluidParams>, Res<FluidSettings>),
    clock: Res<SimulationClock>,
    mut fluid: ResMut<FluidParticles>,
    nb: Res<FluidNeighbours>,
    boundary: Res<BoundaryParticles>,
    mut state: ResMut<dfsph::DfsphState>,
    mut stats: ResMut<StepStats>,
) {
    let SolverSpec::Dfsph {
        max_density_error,
        min_iterations,
        max_iterations,
        ..
    } = settings.solver
    else {
        return;
    };
    let FluidParticles {
        position,
        velocity,
        density,
        pressure,
        ..
    } = &mut *fluid;
    let r = with_kernel!(params.kernel, params.support_radius, |k| {
        let ctx = ctx!(k, params, position, nb, boundary);
        dfsph::pressure_solve(
            &ctx,
            density,
            velocity,
            &mut state,
            clock.dt,
            dfsph::SolveSettings {
                tolerance_percent: max_density_error,
                min_iterations,
                max_iterations,
                iteration: params.performance.solver_iteration,
            },
        )
    });
    let rho0 = params.rest_density;
    for ((p, ks), rho) in pressure
        .iter_mut()
        .zip(&state.kappa_sum)
        .zip(density.iter())
    {
        *p = ks * rho * rho / rho0;
    }
    stats.pressure_iterations = r.iterations;
    stats.pressure_error = r.error_percent;
}

/// Integrate: `x += dt v`, the position guard, the clock and the step statistics.
pub fn advance_positions(
    params: Res<FluidParams>,
    mut clock: ResMut<SimulationClock>,
    mut fluid: ResMut<FluidParticles>,
    mut stats: ResMut<StepStats>,
    mut halted: MessageWriter<crate::messages::FluidSimulationHalted>,
) {
    let FluidParticles {
        position,
        velocity,
        density,
        ..
    } = &mut *fluid;
    if let Some(reason) = non_finite_state(velocity, clock.dt) {
        let reason = format!(
            "fluid step {} at t = {:.6} s: {reason}; the positions are those of the last good \
             step ({} CFL violations so far)",
            clock.steps, clock.time, stats.cfl_violations
        );
        halted.write(clock.halt(reason));
        return;
    }
    let (min, max) = params.container;
    let corrected = advance_position(position, velocity, clock.dt, min, max, &params.solids);
    stats.boundary_corrections += corrected as u64;
    let (avg, mx) = density_error_percent(density, params.rest_density);
    stats.density_error_avg = avg;
    stats.density_error_max = mx;
    let e = crate::parallel::sum(velocity.len(), |i| velocity[i].length_squared() as f64);
    let vmax = crate::parallel::max(velocity.len(), |i| velocity[i].length_squared());
    stats.kinetic_energy = 0.5 * params.particle_mass as f64 * e;
    stats.max_speed = vmax.sqrt();
    clock.time += clock.dt as f64;
    clock.steps += 1;
}

/// What is wrong with a step about to be integrated, if anything: a non-finite or
/// non-positive `dt`, or the first particle with a non-finite velocity.
pub fn non_finite_state(velocity: &[Vec3], dt: f32) -> Option<String> {
    if !(dt.is_finite() && dt > 0.0) {
        return Some(format!("the time step is {dt} s"));
    }
    if crate::parallel::all(velocity, |v| v.is_finite()) {
        return None;
    }
    let k = velocity.iter().position(|v| !v.is_finite())?;
    Some(format!(
        "particle {k} (in the current order) has the non-finite velocity {}",
        velocity[k]
    ))
}

/// Run condition of every stage: the simulation has not halted itself.
pub fn not_halted(clock: Option<Res<SimulationClock>>) -> bool {
    clock.is_some_and(|c| c.halted.is_none())
}

/// Run condition: the scene uses DFSPH with the divergence solve on.
pub fn divergence_enabled(settings: Option<Res<FluidSettings>>) -> bool {
    settings.is_some_and(|p| {
        matches!(
            p.solver,
            SolverSpec::Dfsph {
                divergence_solve: true,
                ..
            }
        )
    })
}

/// Run condition: the scene's viscosity computes anything.
pub fn viscosity_enabled(settings: Option<Res<FluidSettings>>) -> bool {
    settings.is_some_and(|s| crate::resources::has_viscosity(&s))
}
