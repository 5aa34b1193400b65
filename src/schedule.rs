//! The step schedule and its ordered stage sets.

use bevy::ecs::schedule::{ScheduleLabel, SystemSet};

/// The private schedule that advances the fluid by one step. The plugin runs it
/// `substeps` times per tick of the host schedule; the CLI and tests may run it directly
/// with `world.run_schedule(FluidStep)`.
#[derive(ScheduleLabel, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct FluidStep;

/// The stages of one step, chained in this order inside [`FluidStep`]. Order your own
/// systems against them:
///
/// ```
/// use bevy::prelude::*;
/// use bevy_fluid_morph::prelude::*;
///
/// // A wind that every step adds to the accelerations, after the control energy and
/// // before the integration uses them.
/// fn wind(mut fluid: ResMut<FluidParticles>) {
///     fluid.acceleration.iter_mut().for_each(|a| a.x += 0.5);
/// }
///
/// let mut app = App::new();
/// app.add_plugins(FluidMorphPlugin::new());
/// app.add_systems(
///     FluidStep,
///     wind.after(FluidSystems::TransferBlend).before(FluidSystems::Integrate),
/// );
/// assert_eq!(FluidSystems::ALL.len(), 6);
/// ```
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FluidSystems {
    /// Bin particles into the uniform grid, reorder them by cell, build neighbour lists.
    NeighbourGrid,
    /// Density (and the DFSPH factor) at the current positions; reset accelerations to gravity.
    Density,
    /// Control accelerations from source and target control particles (morph scenes only).
    ControlEnergy,
    /// Blend the source and target control energies (morph scenes only).
    TransferBlend,
    /// Viscosity, time step, pressure solve and time integration.
    Integrate,
    /// Move the source control particles towards their targets (morph scenes only).
    MorphMover,
}

impl FluidSystems {
    /// All stages in execution order.
    pub const ALL: [FluidSystems; 6] = [
        FluidSystems::NeighbourGrid,
        FluidSystems::Density,
        FluidSystems::ControlEnergy,
        FluidSystems::TransferBlend,
        FluidSystems::Integrate,
        FluidSystems::MorphMover,
    ];
}
