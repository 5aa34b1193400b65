//! The messages the simulation sends and receives: a host app reads what happened (a scene
//! applied or refused, a halt, a step warning, a morph started or finished) and writes
//! requests ([`MorphTo`]).

use crate::scene::ValidatedScene;
use bevy::prelude::*;

/// Sent when a simulation was built from [`crate::ActiveFluidScene`].
#[derive(Message, Debug, Clone, PartialEq)]
pub struct FluidSceneApplied {
    /// The scene asset.
    pub scene: AssetId<ValidatedScene>,
    /// Fluid particles in the new simulation.
    pub particles: usize,
}

/// Sent when [`crate::ActiveFluidScene`] could not be turned into a simulation; the previous
/// simulation, if any, keeps running.
#[derive(Message, Debug, Clone, PartialEq)]
pub struct FluidSceneFailed {
    /// The scene asset.
    pub scene: AssetId<ValidatedScene>,
    /// Why, naming the file and field.
    pub error: String,
}

/// Sent when the simulation stopped itself (see [`crate::resources::SimulationClock::halted`]): a step
/// produced a non-finite value, or a system of the step panicked. The host app keeps
/// running; the fluid stays as it was after the last good step until a scene is applied.
#[derive(Message, Debug, Clone, PartialEq)]
pub struct FluidSimulationHalted {
    /// Steps completed before the halt.
    pub step: u64,
    /// Simulated time of the last good step (s).
    pub time: f64,
    /// What went wrong, with the step and the particle where known.
    pub reason: String,
}

/// Sent once per simulation when a step is taken over its stability limit (the CFL
/// condition or the control terms' own limit wanted less than `time.dt_min`, e.g. a fixed
/// step that is too long). The run goes on; `StepStats::cfl_violations` counts the steps.
#[derive(Message, Debug, Clone, PartialEq)]
pub struct FluidStepWarning {
    /// Steps completed before the first violating step.
    pub step: u64,
    /// Simulated time then (s).
    pub time: f64,
    /// What happened and what to change.
    pub reason: String,
}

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
/// use bevy_fluid_morph::messages::MorphTo;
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
    pub shape: crate::morph::shape::ShapeSpec,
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
