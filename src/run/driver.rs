//! The one run driver: steps a simulation to a time, or through a run's output frames,
//! and stops on a halt. The CLI, the validation harnesses, the tests' helpers and the
//! benches all step through it; [`super::RunFiles`] writes what a run leaves on disk.

use crate::plugin::headless_app;
use crate::resources::{SimulationClock, SimulationResources, StepStats};
use crate::schedule::FluidStep;
use bevy::prelude::{App, World};

/// The simulation stopped itself (see [`SimulationClock::halted`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("the simulation halted: {reason}")]
pub struct Halted {
    /// Steps completed before the halt.
    pub step: u64,
    /// Simulated time of the last good step (s).
    pub time: f64,
    /// What went wrong.
    pub reason: String,
}

/// What happened in a run, reported to the caller of [`Run::frames`] after each step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunEvent {
    /// A step ended inside output frame `frame` (1-based: the step that lands on the
    /// frame's time is the frame's last, `last`).
    Step {
        /// The frame being stepped towards.
        frame: u32,
        /// Whether this step landed on the frame's time.
        last: bool,
    },
    /// Output frame `frame` was reached (after its last step).
    Frame(u32),
}

/// Runs one step of `world`'s simulation and reports a halt.
pub fn step(world: &mut World) -> Result<(), Halted> {
    world.run_schedule(FluidStep);
    let clock = world.resource::<SimulationClock>();
    match &clock.halted {
        Some(reason) => Err(Halted {
            step: clock.steps,
            time: clock.time,
            reason: reason.clone(),
        }),
        None => Ok(()),
    }
}

/// Runs steps until the simulated time reaches `t` (the last step shortened to land on
/// it), calling `each` after every good step; stops at a halt (logged by the simulation)
/// or at the first error of `each`.
pub fn run_until<E: From<Halted>>(
    world: &mut World,
    t: f64,
    mut each: impl FnMut(&World) -> Result<(), E>,
) -> Result<(), E> {
    world.resource_mut::<SimulationClock>().stop_at = Some(t);
    while world.resource::<SimulationClock>().time < t - 1e-9 {
        step(world)?;
        each(world)?;
    }
    Ok(())
}

/// A simulation in a headless app, stepped by this driver, with the running sums a run's
/// summary prints.
pub struct Run {
    app: App,
    fluid: usize,
    boundary: usize,
    control: bool,
    steps: u64,
    frames: u32,
    density_error_sum: f64,
    density_error_max: f32,
}

impl Run {
    /// A headless app ([`headless_app`]) running `sim`.
    pub fn new(sim: SimulationResources) -> Self {
        let fluid = sim.fluid.len();
        let boundary = sim.boundary.position.len();
        let control = sim.control.is_some();
        Self {
            app: headless_app(sim),
            fluid,
            boundary,
            control,
            steps: 0,
            frames: 0,
            density_error_sum: 0.0,
            density_error_max: 0.0,
        }
    }

    /// The simulation's world.
    pub fn world(&self) -> &World {
        self.app.world()
    }

    /// The simulation's world, to change.
    pub fn world_mut(&mut self) -> &mut World {
        self.app.world_mut()
    }

    /// The app.
    pub fn into_app(self) -> App {
        self.app
    }

    /// Fluid particles.
    pub fn fluid_count(&self) -> usize {
        self.fluid
    }

    /// Boundary particles.
    pub fn boundary_count(&self) -> usize {
        self.boundary
    }

    /// Whether the scene has morph control.
    pub fn has_control(&self) -> bool {
        self.control
    }

    /// Steps this driver has run.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Output frames completed by [`Run::frames`].
    pub fn frames_done(&self) -> u32 {
        self.frames
    }

    /// The mean over the steps run of each step's average density error (%), and the
    /// largest density error of any step (%).
    pub fn density_error(&self) -> (f64, f32) {
        let mean = if self.steps > 0 {
            self.density_error_sum / self.steps as f64
        } else {
            0.0
        };
        (mean, self.density_error_max)
    }

    /// Runs until the simulated time reaches `t`, calling `each` after every step (see
    /// [`run_until`]).
    pub fn until<E: From<Halted>>(
        &mut self,
        t: f64,
        mut each: impl FnMut(&World) -> Result<(), E>,
    ) -> Result<(), E> {
        let Self {
            app,
            steps,
            density_error_sum,
            density_error_max,
            ..
        } = self;
        run_until(app.world_mut(), t, |w| {
            *steps += 1;
            let s = w.resource::<StepStats>();
            *density_error_sum += f64::from(s.density_error_avg);
            *density_error_max = density_error_max.max(s.density_error_max);
            each(w)
        })
    }

    /// Runs output frames `1..=frames` at `frame_rate` frames per simulated second: steps
    /// to each frame's time `k / frame_rate`, calling `on` after every step
    /// ([`RunEvent::Step`]) and after each frame ([`RunEvent::Frame`]).
    pub fn frames<E: From<Halted>>(
        &mut self,
        frames: u32,
        frame_rate: f64,
        mut on: impl FnMut(&World, RunEvent) -> Result<(), E>,
    ) -> Result<(), E> {
        for f in 1..=frames {
            let stop = f as f64 / frame_rate;
            self.until(stop, |w| {
                let last = w.resource::<SimulationClock>().time >= stop - 1e-9;
                on(w, RunEvent::Step { frame: f, last })
            })?;
            self.frames = f;
            on(self.app.world(), RunEvent::Frame(f))?;
        }
        Ok(())
    }
}
