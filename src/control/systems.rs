//! The control stages' systems: `ControlEnergy` (eq. 5-15 per control set),
//! `TransferBlend` (eq. 16) and `MorphMover` (§1.3.2). They exist in the schedule for every
//! app but run only when the scene has control ([`MorphState`] present).

use crate::control::energy::{
    Terms, add_control, control_density, fill_density_scaling, filled_kernel_sum, thuerey_scaling,
};
use crate::control::spec::{AttractionScaling, SpringReach};
use crate::control::state::MorphState;
use crate::morph::mover::{MoverSpec, constant_speed_step, geometric_step, progress};
use crate::morph::shape::ShapeSpec;
use crate::particles::{FluidParticles, SourceControlParticles, TargetControlParticles};
use crate::setup::{FluidNeighbours, FluidParams, SimulationClock};
use crate::with_kernel;
use bevy::prelude::*;
use glam::Vec3;

/// A morph of the sequence started (the scene's first target at setup, then each next).
#[derive(Message, Debug, Clone, PartialEq)]
pub struct MorphStarted {
    /// Index of the target in the sequence.
    pub target: usize,
    /// Source and target control particle counts.
    pub counts: (usize, usize),
}

/// The source control particles reached target `target` (progress above the scene's
/// `finish_progress`).
#[derive(Message, Debug, Clone, PartialEq)]
pub struct MorphFinished {
    /// Index of the target in the sequence.
    pub target: usize,
}

/// Ask a running simulation to morph to a new shape once the current morph has finished
/// (games send this). Analytic shapes, or meshes passed along with the request.
///
/// ```
/// use bevy::prelude::*;
/// use bevy_fluid_morph::control::systems::MorphTo;
/// use bevy_fluid_morph::morph::shape::{ShapeKind, ShapeSpec};
///
/// // E.g. on a key press: become a ball at (0.4, 0.2, 0.2).
/// fn to_ball(mut morph: MessageWriter<MorphTo>) {
///     morph.write(MorphTo {
///         shape: ShapeSpec {
///             kind: ShapeKind::Sphere { radius: 0.08 },
///             translation: Vec3::new(0.4, 0.2, 0.2),
///             rotation_degrees: Vec3::ZERO,
///             scale: 1.0,
///         },
///         mesh: None,
///     });
/// }
/// let mut app = App::new();
/// app.add_plugins(bevy_fluid_morph::FluidMorphPlugin::new())
///     .add_systems(Update, to_ball);
/// app.update();
/// assert_eq!(app.world().resource::<Messages<MorphTo>>().len(), 1);
/// ```
#[derive(Message, Debug, Clone)]
pub struct MorphTo {
    /// The new target.
    pub shape: ShapeSpec,
    /// Its mesh, for `ShapeKind::Mesh` (the path in the spec is then only a name).
    pub mesh: Option<std::sync::Arc<crate::io::mesh::TriMesh>>,
}

/// A [`MorphTo`] request was refused (its shape is invalid, holds no control particle or
/// is over the particle budget); the current morph goes on. Also logged as an error.
#[derive(Message, Debug, Clone, PartialEq)]
pub struct MorphRejected {
    /// Why, naming the field of the shape.
    pub reason: String,
}

/// Run condition: the scene has control.
pub fn control_enabled(state: Option<Res<MorphState>>) -> bool {
    state.is_some()
}

/// ControlEnergy: densities at the control particles, their attraction scaling, and the
/// control energy of each set that acts this step.
pub fn control_energy(
    params: Res<FluidParams>,
    fluid: Res<FluidParticles>,
    nb: Res<FluidNeighbours>,
    source: Res<SourceControlParticles>,
    target: Res<TargetControlParticles>,
    mut state: ResMut<MorphState>,
) {
    let st = &mut *state;
    let p = st.params.clone();
    let (omega, theta) = blend_weights(st);
    st.weights = (omega, theta);
    let n = fluid.len();
    st.energy_source.clear();
    st.energy_source.resize(n, Vec3::ZERO);
    st.energy_target.clear();
    st.energy_target.resize(n, Vec3::ZERO);
    // Eq. 9 searches the fluid's neighbour grid, built this step over these positions.
    debug_assert_eq!(nb.grid.points().len(), n);
    st.source_set
        .set_points(&source.0.position, &source.0.velocity);
    let far_reach = p.spring.is_some_and(|s| s.reach == SpringReach::MorphFluid);
    if far_reach {
        st.mark_members(&source.0.position, &fluid.position, &fluid.id);
    } else {
        st.member_mask.clear();
        // The terms write the flags whether or not they are read: kept at the fluid's
        // size, so no scratch is allocated in the step.
        st.near_now.resize(n, false);
    }
    with_kernel!(params.kernel, p.radius, |k| {
        let sets: [(bool, bool); 2] = [(omega > 0.0, true), (theta > 0.0, false)];
        for (active, is_source) in sets {
            if !active {
                continue;
            }
            let MorphState {
                source_set,
                target_set,
                source_density,
                target_density,
                source_scale,
                target_scale,
                energy_source,
                energy_target,
                member_mask,
                near_now,
                ..
            } = st;
            let (pos, set, density, scale, out) = if is_source {
                (
                    &source.0.position,
                    source_set,
                    source_density,
                    source_scale,
                    energy_source,
                )
            } else {
                (
                    &target.0.position,
                    target_set,
                    target_density,
                    target_scale,
                    energy_target,
                )
            };
            density.resize(pos.len(), 0.0);
            scale.resize(pos.len(), 1.0);
            match p.attraction.map(|a| a.scaling) {
                Some(
                    scaling @ (AttractionScaling::FillDensity { .. } | AttractionScaling::Thuerey),
                ) => {
                    control_density(&k, pos, &nb.grid, params.particle_mass, density);
                    match scaling {
                        AttractionScaling::FillDensity { mu } => {
                            fill_density_scaling(density, params.rest_density, mu, scale)
                        }
                        _ => thuerey_scaling(density, params.rest_density, scale),
                    }
                }
                _ => scale.iter_mut().for_each(|s| *s = 1.0),
            }
            set.set_scale(scale);
            if far_reach && !set.far_prepared() {
                set.prepare_far(p.radius);
            }
            let terms = Terms {
                w_a: p.attraction.map_or(0.0, |a| a.weight),
                w_v: p.velocity_correction.unwrap_or(0.0),
                zeta: p.coarse_scale,
                spring: p.spring.map(|s| (s.strength, s.gamma, s.delta)),
                eta: p.velocity_constraint,
                hold: p.gravity_hold.map(|fraction| {
                    let spacing = if is_source {
                        p.source_spacing
                    } else {
                        p.spacing
                    };
                    (-fraction * params.gravity, filled_kernel_sum(&k, spacing))
                }),
            };
            add_control(
                &k,
                set,
                &fluid.position,
                &fluid.velocity,
                &terms,
                out,
                member_mask,
                near_now,
            );
        }
    });
    if far_reach {
        st.keep_near(&fluid.id);
    }
}

/// `(omega, theta)` of eq. 16 for the current morph state; both zero once the control
/// has let go ([`MorphState::released`]).
fn blend_weights(st: &MorphState) -> (f32, f32) {
    if st.released {
        return (0.0, 0.0);
    }
    st.params.transfer.weights(st.time, st.progress)
}

/// TransferBlend: `a_j += omega E_scp(j) + theta E_tcp(j)` (eq. 16).
pub fn transfer_blend(state: Res<MorphState>, mut fluid: ResMut<FluidParticles>) {
    let (omega, theta) = state.weights;
    let (es, et) = (&state.energy_source, &state.energy_target);
    crate::parallel::for_each_mut(&mut fluid.acceleration, |j, a| {
        *a += omega * es[j] + theta * et[j];
    });
}

/// MorphMover, first: voxelizes each [`MorphTo`] request into the morph sequence, or
/// refuses it with a [`MorphRejected`] message (checked shape, particle budget).
pub fn queue_morph_requests(
    mut state: ResMut<MorphState>,
    mut requests: MessageReader<MorphTo>,
    mut rejected: MessageWriter<MorphRejected>,
    limits: Option<Res<crate::scene::SimulationLimits>>,
) {
    let st = &mut *state;
    let budget = limits.map_or(
        crate::scene::SimulationLimits::default().max_particles,
        |l| l.max_particles,
    );
    for r in requests.read() {
        let points = r
            .shape
            .check()
            .map_err(|(field, why)| format!("MorphTo: field `shape.{field}`: {why}"))
            .and_then(|()| {
                r.shape
                    .prepare_with(r.mesh.as_deref())
                    .ok_or_else(|| "MorphTo: field `mesh`: a mesh shape needs its mesh".to_string())
            })
            .and_then(|s| {
                crate::morph::voxelize::voxelize(&s, st.params.spacing, budget)
                    .map_err(|e| format!("MorphTo: {e}"))
            })
            .and_then(|points| {
                if points.is_empty() {
                    Err(
                        "MorphTo: field `shape`: the shape holds no control particle at the \
                         control spacing"
                            .to_string(),
                    )
                } else {
                    Ok(points)
                }
            });
        match points {
            Ok(points) => st.sequence.push(points),
            Err(reason) => {
                tracing::error!("{reason}");
                rejected.write(MorphRejected { reason });
            }
        }
    }
}

/// MorphMover: moves the source control particles, tracks progress, and moves on to the
/// next target of the sequence when the current one is reached.
pub fn morph_mover(
    clock: Res<SimulationClock>,
    mut state: ResMut<MorphState>,
    mut source: ResMut<SourceControlParticles>,
    mut target: ResMut<TargetControlParticles>,
    mut started: MessageWriter<MorphStarted>,
    mut finished: MessageWriter<MorphFinished>,
) {
    let st = &mut *state;
    let dt = clock.dt;
    {
        let cp = &mut source.0;
        match st.params.mover {
            MoverSpec::Geometric {
                time_constant,
                match_distance,
            } => {
                geometric_step(
                    &mut cp.position,
                    &mut cp.velocity,
                    &st.matching.target,
                    time_constant,
                    match_distance,
                    dt,
                );
            }
            MoverSpec::ConstantSpeed { duration } => {
                constant_speed_step(
                    &mut cp.position,
                    &mut cp.velocity,
                    &st.start,
                    &st.matching.target,
                    duration,
                    st.time + dt,
                    dt,
                );
            }
        }
        st.progress = progress(&cp.position, &st.start, &st.matching.target);
    }
    st.time += dt;
    if !st.finished && st.progress >= st.params.finish_progress {
        st.finished = true;
        st.finished_at = Some(st.time);
        finished.write(MorphFinished { target: st.current });
    }
    if let (Some(after), Some(at)) = (st.params.release_after, st.finished_at)
        && st.current + 1 == st.sequence.len()
        && !st.released
        && st.time - at >= after
    {
        st.released = true;
        tracing::info!("control released the fluid {after} s after the last target");
    }
    if st.finished && st.current + 1 < st.sequence.len() {
        let next = st.current + 1;
        let set = st.begin(next, &source.0.position);
        target.0.velocity = vec![Vec3::ZERO; set.len()];
        target.0.position = set;
        started.write(MorphStarted {
            target: next,
            counts: (source.0.position.len(), target.0.position.len()),
        });
    }
}
