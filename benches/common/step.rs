//! One fluid step for the benchmarks, which stops the bench when the simulation halts
//! itself: a halted simulation skips its stages and its clock stops, so a loop waiting for
//! a simulated time would spin for ever.

use bevy::prelude::*;

/// Runs one fluid step through the library's run driver (`run::step`).
///
/// # Panics
/// If the simulation has halted (the reason, e.g. a non-finite state, is in the message).
pub fn step(w: &mut World) {
    bevy_fluid_morph::run::step(w).unwrap_or_else(|h| panic!("{h}"));
}
