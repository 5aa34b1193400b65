//! One fluid step for the benchmarks, which stops the bench when the simulation halts
//! itself: a halted simulation skips its stages and its clock stops, so a loop waiting for
//! a simulated time would spin for ever.

use bevy::prelude::*;
use bevy_fluid_morph::prelude::*;

/// Runs one [`FluidStep`].
///
/// # Panics
/// If the simulation has halted (the reason, e.g. a non-finite state, is in the message).
pub fn step(w: &mut World) {
    w.run_schedule(FluidStep);
    if let Some(why) = &w.resource::<SimulationClock>().halted {
        panic!("the simulation halted: {why}");
    }
}
