//! [`FluidMorphPlugin`]: wires the stage sets, the step systems, the scene asset and its
//! loader into a Bevy app.

use crate::messages::*;
use crate::pressure::dfsph::DfsphState;
use crate::resources::{FluidParams, SimulationClock, SimulationResources, WcsphParams};
use crate::scene::{FluidSceneLoader, SimulationLimits, ValidatedScene};
use crate::schedule::{FluidStep, FluidSystems};
use crate::systems::*;
use bevy::app::FixedUpdate;
use bevy::ecs::error::{BevyError, ErrorContext};
use bevy::ecs::message::MessageCursor;
use bevy::ecs::schedule::{
    InternedScheduleLabel, ScheduleLabel, SingleThreadedExecutor, SystemExecutor, SystemSchedule,
};
use bevy::prelude::*;

/// Adds SPH fluid simulation to an app.
///
/// Each tick of the host schedule (default [`FixedUpdate`]) runs the [`FluidStep`]
/// schedule `substeps` times; every step picks its own CFL-adaptive `dt`, so simulated time
/// is in [`SimulationClock`], not in the host's clock.
///
/// ```
/// use bevy::prelude::*;
/// use bevy_fluid_morph::prelude::*;
///
/// let mut app = App::new();
/// app.add_plugins((MinimalPlugins, FluidMorphPlugin::new().in_schedule(Update).with_substeps(2)));
/// // Build a simulation directly (a game would usually load a `*.fluid.ron` asset and
/// // insert `ActiveFluidScene(handle)` instead).
/// let scene = FluidScene::from_ron_str(
///     "(fluid: (spacing: 0.05, blocks: [(min: (0, 0, 0), max: (0.2, 0.2, 0.2))]),
///       container: (min: (0, 0, 0), max: (0.4, 0.4, 0.4)))",
///     "inline.fluid.ron",
///     &SimulationLimits::default(),
/// )
/// .unwrap();
/// SimulationResources::from_scene(&scene, &SimulationLimits::default())
///     .unwrap()
///     .insert_into(app.world_mut());
/// app.update();
/// assert_eq!(app.world().resource::<SimulationClock>().steps, 2);
/// assert_eq!(app.world().resource::<FluidParticles>().len(), 64);
/// ```
#[derive(Debug, Clone)]
pub struct FluidMorphPlugin {
    schedule: InternedScheduleLabel,
    substeps: u32,
    limits: SimulationLimits,
    stage_timings: bool,
}

impl Default for FluidMorphPlugin {
    fn default() -> Self {
        Self::new()
    }
}

/// How many fluid steps one host tick runs.
#[derive(Resource, Debug, Clone, Copy, PartialEq, Eq)]
pub struct FluidStepConfig {
    /// Steps per tick.
    pub substeps: u32,
}

/// The scene asset a running app simulates. Insert or change it to (re)build the
/// simulation once the asset has loaded; editing the file on disk rebuilds it too when
/// asset hot reloading is enabled.
#[derive(Resource, Debug, Clone, PartialEq)]
pub struct ActiveFluidScene(pub Handle<ValidatedScene>);

impl FluidMorphPlugin {
    /// Runs in [`FixedUpdate`], one step per tick, default [`SimulationLimits`].
    pub fn new() -> Self {
        Self {
            schedule: FixedUpdate.intern(),
            substeps: 1,
            limits: SimulationLimits::default(),
            stage_timings: false,
        }
    }

    /// Runs the fluid steps in `schedule` instead of [`FixedUpdate`].
    pub fn in_schedule(mut self, schedule: impl ScheduleLabel) -> Self {
        self.schedule = schedule.intern();
        self
    }

    /// Runs `substeps` fluid steps per tick (at least 1).
    pub fn with_substeps(mut self, substeps: u32) -> Self {
        self.substeps = substeps.max(1);
        self
    }

    /// Times each stage of every step into a [`crate::StageTimings`] resource
    /// ([`crate::enable_stage_timings`]); off by default, so a step has no stamps.
    pub fn with_stage_timings(mut self) -> Self {
        self.stage_timings = true;
        self
    }

    /// Budgets every scene must fit in.
    pub fn with_limits(mut self, limits: SimulationLimits) -> Self {
        self.limits = limits;
        self
    }
}

impl Plugin for FluidMorphPlugin {
    fn build(&self, app: &mut App) {
        app.insert_resource(self.limits)
            .insert_resource(FluidStepConfig {
                substeps: self.substeps,
            })
            .add_message::<FluidSceneApplied>()
            .add_message::<FluidSceneFailed>()
            .add_message::<FluidSimulationHalted>()
            .add_message::<FluidStepWarning>()
            .add_message::<crate::messages::MorphStarted>()
            .add_message::<crate::messages::MorphFinished>()
            .add_message::<crate::messages::MorphTo>()
            .add_message::<crate::messages::MorphRejected>();

        let mut step = Schedule::new(FluidStep);
        // The stages are a chain; parallelism lives inside each system (rayon), and the
        // whole step runs on a rayon worker.
        step.set_executor(StepExecutor::default());
        for pair in FluidSystems::ALL.windows(2) {
            step.configure_sets(pair[1].after(pair[0]));
        }
        for set in FluidSystems::ALL {
            step.configure_sets(set.run_if(not_halted));
        }
        step.add_systems(update_neighbours.in_set(FluidSystems::NeighbourGrid));
        step.add_systems(
            (
                compute_densities,
                compute_dfsph_factors.run_if(resource_exists::<DfsphState>),
            )
                .chain()
                .in_set(FluidSystems::Density),
        );
        step.add_systems(
            (
                choose_time_step,
                dfsph_divergence.run_if(resource_exists::<DfsphState>.and_then(divergence_enabled)),
                apply_viscosity.run_if(viscosity_enabled),
                dfsph_wall_contact.run_if(resource_exists::<DfsphState>),
                wcsph_pressure.run_if(resource_exists::<WcsphParams>),
                advance_velocities,
                dfsph_pressure.run_if(resource_exists::<DfsphState>),
                advance_positions,
            )
                .chain()
                .in_set(FluidSystems::Integrate),
        );
        {
            use crate::systems::{control::*, morph::*};
            step.add_systems(
                control_energy
                    .run_if(control_enabled)
                    .in_set(FluidSystems::ControlEnergy),
            );
            step.add_systems(
                transfer_blend
                    .run_if(control_enabled)
                    .in_set(FluidSystems::TransferBlend),
            );
            step.add_systems(
                (queue_morph_requests, morph_mover)
                    .chain()
                    .run_if(control_enabled)
                    .in_set(FluidSystems::MorphMover),
            );
        }
        app.add_schedule(step);
        if self.stage_timings {
            crate::systems::timings::enable_stage_timings(app.world_mut());
        }
        app.add_systems(self.schedule, run_fluid_steps);

        if app.is_plugin_added::<bevy::asset::AssetPlugin>() {
            app.init_asset::<ValidatedScene>()
                .register_asset_loader(FluidSceneLoader {
                    limits: self.limits,
                })
                .add_systems(PreUpdate, apply_active_scene);
        }
    }
}

/// Runs [`FluidStep`] `substeps` times, if a simulation exists and is neither paused nor
/// halted. A panic inside a step does not reach the host: it is caught here, the
/// simulation halts ([`SimulationClock::halted`], [`FluidSimulationHalted`]) and the
/// step schedule is kept, ready for the next scene.
pub fn run_fluid_steps(world: &mut World) {
    if !world.contains_resource::<FluidParams>() {
        return;
    }
    if world
        .get_resource::<SimulationClock>()
        .is_none_or(|c| c.paused || c.halted.is_some())
    {
        return;
    }
    let n = world.resource::<FluidStepConfig>().substeps;
    let caught = world.try_schedule_scope(FluidStep, |world, schedule| {
        for _ in 0..n {
            let run =
                std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| schedule.run(world)));
            if let Err(payload) = run {
                // The executor keeps which systems already ran when one unwinds: a new one
                // starts the next run from the first stage.
                schedule.set_executor(StepExecutor::default());
                return Some(panic_text(payload.as_ref()));
            }
            if world
                .get_resource::<SimulationClock>()
                .is_none_or(|c| c.halted.is_some())
            {
                break;
            }
        }
        None
    });
    if let Ok(Some(panic)) = caught
        && let Some(mut clock) = world.get_resource_mut::<SimulationClock>()
    {
        let reason = format!(
            "fluid step {} at t = {:.6} s panicked: {panic}",
            clock.steps, clock.time
        );
        let message = clock.halt(reason);
        world.write_message(message);
    }
}

/// The message of a panic payload (`&str` or `String`, as `panic!` makes them).
fn panic_text(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "a panic without a message".to_string()
    }
}

/// Builds the simulation when the active scene asset (re)loads or the handle changes, and
/// forwards a failed load of it as [`FluidSceneFailed`]. Reads the asset messages with its
/// own cursors, so the host's readers still see them.
fn apply_active_scene(
    world: &mut World,
    mut events: Local<MessageCursor<AssetEvent<ValidatedScene>>>,
    mut failed: Local<MessageCursor<bevy::asset::AssetLoadFailedEvent<ValidatedScene>>>,
) {
    let Some(active) = world.get_resource_ref::<ActiveFluidScene>() else {
        return;
    };
    let id = active.0.id();
    let mut rebuild = active.is_changed();
    if let Some(m) = world.get_resource::<Messages<AssetEvent<ValidatedScene>>>() {
        for e in events.read(m) {
            if e.is_loaded_with_dependencies(id) || e.is_modified(id) {
                rebuild = true;
            }
        }
    }
    let failures: Vec<String> = world
        .get_resource::<Messages<bevy::asset::AssetLoadFailedEvent<ValidatedScene>>>()
        .map(|m| {
            failed
                .read(m)
                .filter(|e| e.id == id)
                .map(|e| format!("{}: {}", e.path, e.error))
                .collect()
        })
        .unwrap_or_default();
    for error in failures {
        // The asset server logs it too; the host gets it as a message. A simulation that
        // is running keeps running.
        tracing::error!("fluid scene not loaded: {error}");
        world.write_message(FluidSceneFailed { scene: id, error });
    }
    if !rebuild {
        return;
    }
    let Some(scene) = world.resource::<Assets<ValidatedScene>>().get(id).cloned() else {
        return; // not loaded yet: the load event will trigger the build
    };
    let limits = *world.resource::<SimulationLimits>();
    // Validated when loaded; again only if the budget changed since.
    let built = if *scene.limits() == limits {
        SimulationResources::build(&scene)
    } else {
        SimulationResources::from_scene(&scene, &limits)
    };
    match built {
        Ok(res) => {
            let particles = res.fluid.len();
            res.insert_into(world);
            tracing::info!("fluid scene `{}`: {particles} particles", scene.name);
            world.write_message(FluidSceneApplied {
                scene: id,
                particles,
            });
        }
        Err(e) => {
            let error = format!("scene `{}`: {e}", scene.name);
            tracing::error!("{error}");
            world.write_message(FluidSceneFailed { scene: id, error });
        }
    }
}

/// A headless app that steps `sim` only when told to: [`FluidMorphPlugin`] without time,
/// assets or windows. Run one step with `app.world_mut().run_schedule(FluidStep)`.
pub fn headless_app(sim: SimulationResources) -> App {
    let mut app = App::new();
    app.add_plugins(FluidMorphPlugin::new());
    app.finish();
    app.cleanup();
    sim.insert_into(app.world_mut());
    app
}

/// The [`FluidStep`] schedule's executor: bevy's single-threaded one (the stages are a
/// chain), run on a worker of the rayon pool ([`crate::parallel::on_worker`]), so each of
/// the step's parallel passes starts from a worker instead of being handed to the pool by
/// a thread that then sleeps until it is done. However the schedule is run (the plugin,
/// the run driver, `world.run_schedule(FluidStep)`), the same bits as on the calling
/// thread; a panic in a system reaches the caller as before.
#[derive(Default)]
struct StepExecutor(SingleThreadedExecutor);

impl SystemExecutor for StepExecutor {
    fn init(&mut self, schedule: &SystemSchedule) {
        self.0.init(schedule);
    }

    fn run(
        &mut self,
        schedule: &mut SystemSchedule,
        world: &mut World,
        skip_systems: Option<&bevy::ecs::schedule::FixedBitSet>,
        error_handler: fn(BevyError, ErrorContext),
    ) {
        let inner = &mut self.0;
        crate::parallel::on_worker(|| inner.run(schedule, world, skip_systems, error_handler));
    }

    fn set_apply_final_deferred(&mut self, value: bool) {
        self.0.set_apply_final_deferred(value);
    }
}
