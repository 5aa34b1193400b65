//! Shared helpers: a headless app with the real schedule, and the invariants every run
//! must keep.
#![allow(dead_code)]

use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy_fluid_morph::prelude::*;
use bevy_fluid_morph::run::Halted;
use std::time::Duration;

/// MinimalPlugins + AssetPlugin rooted at `dir` + `plugin`, nothing else.
pub fn asset_app(dir: &std::path::Path, plugin: FluidMorphPlugin) -> App {
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins,
        bevy::asset::AssetPlugin {
            file_path: dir.display().to_string(),
            ..default()
        },
        plugin,
    ));
    app
}

/// MinimalPlugins + AssetPlugin (rooted at the crate) + FluidMorphPlugin, stepping
/// `substeps` fluid steps per fixed tick, one fixed tick per update.
pub fn create_app(substeps: u32) -> App {
    let mut app = asset_app(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")),
        FluidMorphPlugin::new().with_substeps(substeps),
    );
    app.insert_resource(TimeUpdateStrategy::FixedTimesteps(1));
    app.world_mut()
        .resource_mut::<Time<Virtual>>()
        .set_max_delta(Duration::from_secs(10));
    app
}

/// Parses a scene given inline.
pub fn scene(text: &str) -> FluidScene {
    FluidScene::from_ron_str(text, "test.fluid.ron", &SimulationLimits::default())
        .unwrap()
        .into_scene()
}

/// Builds the simulation of `scene` in a fresh app.
pub fn app_with(scene: &FluidScene) -> App {
    let mut app = create_app(1);
    SimulationResources::from_scene(scene, &SimulationLimits::default())
        .unwrap()
        .insert_into(app.world_mut());
    app
}

/// Runs fluid steps until the simulated time reaches `t`, calling `each` after every step.
/// Panics if the simulation halts (the library's run driver, `run::run_until`).
pub fn run_until(app: &mut App, t: f64, mut each: impl FnMut(&World)) {
    bevy_fluid_morph::run::run_until(app.world_mut(), t, |w| -> Result<(), Halted> {
        each(w);
        Ok(())
    })
    .unwrap_or_else(|h| panic!("{h}"));
}

/// Particle count conserved, every value finite, every particle inside the container.
pub fn assert_invariants(world: &World, expected: usize) {
    let f = world.resource::<FluidParticles>();
    let p = world.resource::<FluidParams>();
    assert_eq!(f.len(), expected, "particle count changed");
    assert_eq!(f.velocity.len(), expected);
    let (min, max) = p.container;
    for k in 0..f.len() {
        assert!(
            f.position[k].is_finite() && f.velocity[k].is_finite(),
            "non-finite particle {k}"
        );
        assert!(f.density[k].is_finite() && f.pressure[k].is_finite());
        assert!(
            f.position[k].cmpge(min).all() && f.position[k].cmple(max).all(),
            "particle {k} outside the container at {}",
            f.position[k]
        );
    }
    let mut ids = f.id.clone();
    ids.sort_unstable();
    assert!(
        ids.iter().enumerate().all(|(i, &id)| id as usize == i),
        "ids are not a permutation"
    );
}

/// Loads `path` through the AssetServer as the active scene and updates the app until the
/// simulation is built (panics if the load fails or takes more than 2 s of polling).
pub fn load_active_scene(app: &mut App, path: &str) -> Handle<ValidatedScene> {
    use bevy::asset::{AssetServer, LoadState};
    let handle: Handle<ValidatedScene> =
        app.world().resource::<AssetServer>().load(path.to_string());
    app.insert_resource(ActiveFluidScene(handle.clone()));
    for _ in 0..1000 {
        app.update();
        if app.world().contains_resource::<FluidParams>() {
            return handle;
        }
        if let LoadState::Failed(e) = app.world().resource::<AssetServer>().load_state(&handle) {
            panic!("{path}: load failed: {e}");
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    panic!("{path}: the simulation was not built");
}

/// Runs `f` on a rayon pool of `threads` worker threads (the thread-count tests).
#[cfg(feature = "parallel")]
pub fn on_threads<R: Send>(threads: usize, f: impl FnOnce() -> R + Send) -> R {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}
