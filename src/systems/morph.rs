//! The `MorphMover` stage's systems (§1.3.2): requests queued into the morph sequence, the
//! source control particles moved by [`crate::morph::mover`], the next morph begun when one
//! is reached. They run only when the scene has control (see
//! [`super::control::control_enabled`]).

use crate::control::state::MorphState;
use crate::messages::{MorphFinished, MorphRejected, MorphStarted, MorphTo};
use crate::morph::mover::{MoverSpec, constant_speed_step, ease, geometric_step, progress};
use crate::particles::{SourceControlParticles, TargetControlParticles};
use crate::resources::SimulationClock;
use bevy::prelude::*;
use glam::Vec3;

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
            .map_err(|e| format!("MorphTo: {}", e.within("shape")))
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
                ease_in,
            } => {
                geometric_step(
                    &mut cp.position,
                    &mut cp.velocity,
                    &st.matching.target,
                    time_constant,
                    match_distance,
                    ease(st.time + 0.5 * dt, ease_in),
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
