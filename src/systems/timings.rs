//! Wall time per stage of the fluid step ([`FluidSystems`]), for profiling a scene of one's
//! own: where its step's time goes, so the settings it can trade (`quality:`, the pair
//! cache, the control spacing, ...) are chosen against its real costs. Off unless asked
//! for ([`enable_stage_timings`], [`crate::FluidMorphPlugin::with_stage_timings`],
//! `fluid-morph run --timings`): without it the step has no stamps and no resource, so a
//! scene pays nothing for it.
//!
//! A stamp system runs before the first stage, between each two stages and after the last;
//! the step's executor is single-threaded and its stages are a chain (the parallelism is
//! inside the systems), so the time between two stamps is the stage's, including a stage's
//! run conditions and its systems' parallel passes.

use crate::schedule::{FluidStep, FluidSystems};
use bevy::prelude::*;
use std::time::Instant;

/// Number of stages ([`FluidSystems::ALL`]).
const STAGES: usize = FluidSystems::ALL.len();
const _: () = assert!(
    STAGES == 6,
    "enable_stage_timings adds one stamp per stage boundary"
);

/// Wall time spent in each stage of [`FluidStep`] since timing began (or since
/// [`StageTimings::reset`]); present only where [`enable_stage_timings`] added the stamps.
#[derive(Resource, Debug, Clone, Default, PartialEq)]
pub struct StageTimings {
    /// Seconds in each stage, in the order of [`FluidSystems::ALL`], summed over the steps
    /// timed.
    pub seconds: [f64; STAGES],
    /// Steps timed (each completed step counts once).
    pub steps: u64,
    /// The last stamp of the step in progress.
    last: Option<Instant>,
}

impl StageTimings {
    /// Milliseconds a step in each stage, in the order of [`FluidSystems::ALL`] (zeros
    /// before the first step).
    pub fn ms_per_step(&self) -> [f64; STAGES] {
        let steps = self.steps.max(1) as f64;
        self.seconds.map(|s| 1e3 * s / steps)
    }

    /// Each stage's share of the time of all stages, in percent (zeros before the first
    /// step): they add up to 100.
    pub fn shares_percent(&self) -> [f64; STAGES] {
        let total: f64 = self.seconds.iter().sum();
        if total > 0.0 {
            self.seconds.map(|s| 100.0 * s / total)
        } else {
            [0.0; STAGES]
        }
    }

    /// Starts counting again from zero (e.g. after a warm-up).
    pub fn reset(&mut self) {
        *self = Self::default();
    }

    /// Each stage in schedule order with its ms a step and its share in percent
    /// ([`StageTimings::ms_per_step`], [`StageTimings::shares_percent`]).
    pub fn stages(&self) -> impl Iterator<Item = (FluidSystems, f64, f64)> {
        let (ms, share) = (self.ms_per_step(), self.shares_percent());
        (0..STAGES).map(move |k| (FluidSystems::ALL[k], ms[k], share[k]))
    }

    /// One line for a run's summary: each stage's name, ms a step and share.
    pub fn summary(&self) -> String {
        self.stages()
            .map(|(s, ms, share)| format!("{s:?} {ms:.2} ms ({share:.0} %)"))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// Marks a [`FluidStep`] schedule whose stamps were added (so a second
/// [`enable_stage_timings`] adds none).
#[derive(Resource)]
struct StampsAdded;

/// Stamp `K`: before stage `K` of [`FluidSystems::ALL`] and after stage `K - 1`; the last
/// one (`K` = the number of stages) ends the step. Nothing where the host removed the
/// [`StageTimings`] resource (timing stops until [`enable_stage_timings`] inserts it again).
fn stamp<const K: usize>(t: Option<ResMut<StageTimings>>) {
    let Some(mut t) = t else {
        return;
    };
    let now = Instant::now();
    if K > 0
        && let Some(last) = t.last
    {
        t.seconds[K - 1] += (now - last).as_secs_f64();
    }
    if K == STAGES {
        if t.last.is_some() {
            t.steps += 1;
        }
        t.last = None;
    } else {
        t.last = Some(now);
    }
}

/// Times every stage of `world`'s [`FluidStep`] schedule from its next step on: adds the
/// stamp systems and a [`StageTimings`] resource (once: a second call only keeps them).
///
/// # Panics
/// If `world` has no [`FluidStep`] schedule (add [`crate::FluidMorphPlugin`] first).
pub fn enable_stage_timings(world: &mut World) {
    if world.contains_resource::<StampsAdded>() {
        world.init_resource::<StageTimings>();
        return;
    }
    let sets = FluidSystems::ALL;
    let mut schedules = world.resource_mut::<Schedules>();
    let step = schedules
        .get_mut(FluidStep)
        .expect("enable_stage_timings needs the FluidStep schedule (FluidMorphPlugin)");
    step.add_systems(stamp::<0>.before(sets[0]));
    step.add_systems(stamp::<1>.after(sets[0]).before(sets[1]));
    step.add_systems(stamp::<2>.after(sets[1]).before(sets[2]));
    step.add_systems(stamp::<3>.after(sets[2]).before(sets[3]));
    step.add_systems(stamp::<4>.after(sets[3]).before(sets[4]));
    step.add_systems(stamp::<5>.after(sets[4]).before(sets[5]));
    step.add_systems(stamp::<STAGES>.after(sets[5]));
    world.init_resource::<StageTimings>();
    world.insert_resource(StampsAdded);
}
