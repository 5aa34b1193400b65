//! # bevy_fluid_morph
//!
//! SPH fluid on Bevy that flows from one shape into another (Feng & Liu 2018, "Detail-
//! Preserving Shape Deformation in SPH Fluid Control"). This crate is organised by the
//! stages of one simulation step, each in its own module:
//!
//! | stage ([`FluidSystems`]) | module |
//! |---|---|
//! | `NeighbourGrid` | [`grid`] |
//! | `Density` | [`density`] |
//! | `ControlEnergy`, `TransferBlend` | (morph control: scheduled only in morph scenes) |
//! | `Integrate` | [`pressure`], [`integrate`], [`boundary`] |
//! | `MorphMover` | (morph control: scheduled only in morph scenes) |
//!
//! Particle data lives in struct-of-arrays resources ([`particles`]); scenes are RON files
//! ([`scene`]); [`FluidMorphPlugin`] puts it all in an app.

pub mod boundary;
pub mod check;
pub mod control;
pub mod density;
pub mod grid;
pub mod integrate;
pub mod io;
pub mod kernel;
pub mod messages;
pub mod metrics;
pub mod morph;
pub mod parallel;
pub mod particles;
pub mod plugin;
pub mod pressure;
pub mod preview;
pub mod resources;
pub mod run;
pub mod sampling;
pub mod scene;
pub mod schedule;
pub mod simd;
pub mod sph;
pub mod surface;
pub mod systems;
pub mod validation;
#[cfg(feature = "viewer")]
pub mod viewer;

pub use messages::{
    FluidSceneApplied, FluidSceneFailed, FluidSimulationHalted, FluidStepWarning, MorphFinished,
    MorphRejected, MorphStarted, MorphTo,
};
pub use plugin::{ActiveFluidScene, FluidMorphPlugin, FluidStepConfig, headless_app};
pub use schedule::{FluidStep, FluidSystems};
#[cfg(feature = "surface_mesh")]
pub use systems::surface::{FluidSurface, FluidSurfacePlugin};
pub use systems::timings::{StageTimings, enable_stage_timings};

/// The types most users need.
pub mod prelude {
    pub use crate::messages::{
        FluidSceneApplied, FluidSceneFailed, FluidSimulationHalted, FluidStepWarning,
        MorphFinished, MorphRejected, MorphStarted, MorphTo,
    };
    pub use crate::particles::{
        BoundaryParticles, FluidParticles, SourceControlParticles, TargetControlParticles,
    };
    pub use crate::plugin::{ActiveFluidScene, FluidMorphPlugin};
    pub use crate::resources::{
        FluidParams, FluidSettings, SimulationClock, SimulationResources, SimulationScene,
        StepStats,
    };
    pub use crate::scene::{FluidScene, Quality, SceneError, SimulationLimits, ValidatedScene};
    pub use crate::schedule::{FluidStep, FluidSystems};
}

/// The README's code blocks, compiled as doctests.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;
