//! Validation against experiments: the cases, their data, and how a simulation is measured
//! against them. Reachable from the command line as `fluid-morph validate`. Also the
//! ablations of the paper's method ([`ablation`]).

pub mod ablation;
pub mod hydrostatic;
pub mod martin_moyce;

use crate::plugin::headless_app;
use crate::resources::SimulationResources;
use crate::run::Halted;
use crate::scene::{
    ContainerSpec, FluidBlock, FluidScene, FluidSpec, SimulationLimits, SolverSpec, ViscositySpec,
};
use bevy::prelude::{App, World};
use glam::Vec3;

/// A validation scene: one block of fluid from the origin to `block` in a container from
/// the origin to `container`, at spacing `spacing`, with `solver`, XSPH of strength `xsph`
/// and CFL 0.4 up to `dt_max` (s). Validated where it is built ([`app_for`]), as any scene
/// made in code.
fn corner_block(
    name: &str,
    spacing: f32,
    block: Vec3,
    container: Vec3,
    solver: &SolverSpec,
    xsph: f32,
    dt_max: f32,
) -> FluidScene {
    let mut fluid = FluidSpec::new(spacing);
    fluid.blocks.push(FluidBlock {
        min: Vec3::ZERO,
        max: block,
        velocity: Vec3::ZERO,
    });
    let container = ContainerSpec {
        min: Vec3::ZERO,
        max: container,
    };
    let mut scene = FluidScene::new(fluid, container);
    scene.name = name.into();
    scene.solver = Some(solver.clone());
    scene.viscosity = ViscositySpec::Xsph { strength: xsph };
    scene.time.cfl = Some(0.4);
    scene.time.dt_max = dt_max;
    scene
}

/// A headless app running `scene`, and its fluid particle count. The validation scenes
/// are built by this crate, so they fit the default limits.
fn app_for(scene: &FluidScene) -> (App, usize) {
    let sim = SimulationResources::from_scene(scene, &SimulationLimits::default())
        .expect("the validation scene fits the default limits");
    let n = sim.fluid.len();
    (headless_app(sim), n)
}

/// Runs fluid steps until the simulated time reaches `t` (the last step shortened to land
/// on it), calling `each` after every step. Stops early if the simulation halts (the
/// reason is logged; the measurement then covers the good steps only).
fn run_until(app: &mut App, t: f64, mut each: impl FnMut(&World)) {
    let _halted = crate::run::run_until(app.world_mut(), t, |w| -> Result<(), Halted> {
        each(w);
        Ok(())
    });
}
