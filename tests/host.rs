//! The plugin inside a host app: whatever a scene file, a runtime request or a step does,
//! the host keeps running, hears about it as a message, and the simulation keeps its last
//! good state (or stays stopped).

mod common;
use bevy::prelude::*;
use bevy_fluid_morph::messages::{MorphRejected, MorphTo};
use bevy_fluid_morph::morph::shape::{ShapeKind, ShapeSpec};
use bevy_fluid_morph::prelude::*;
use common::*;
use std::path::PathBuf;
use std::time::Duration;

const GOOD: &str = "(
    fluid: (spacing: 0.05, blocks: [(min: (0, 0, 0), max: (0.2, 0.2, 0.2))]),
    container: (min: (0, 0, 0), max: (0.4, 0.4, 0.4)),
)";

/// Everything of type `M` the app sent, collected by a reader in `Last`.
#[derive(Resource)]
struct Heard<M: Message>(Vec<M>);

fn listen<M: Message + Clone>(app: &mut App) {
    app.insert_resource(Heard::<M>(Vec::new()));
    app.add_systems(Last, |mut r: MessageReader<M>, mut h: ResMut<Heard<M>>| {
        h.0.extend(r.read().cloned());
    });
}

fn heard<M: Message + Clone>(app: &App) -> Vec<M> {
    app.world().resource::<Heard<M>>().0.clone()
}

/// When set, the test system in the step does its mischief at this step.
#[derive(Resource, Default)]
struct Mischief(Option<u64>);

fn panic_at(clock: Res<SimulationClock>, m: Res<Mischief>) {
    if m.0 == Some(clock.steps) {
        panic!("mischief at step {}", clock.steps);
    }
}

fn poison_at(clock: Res<SimulationClock>, m: Res<Mischief>, mut f: ResMut<FluidParticles>) {
    if m.0 == Some(clock.steps) {
        f.velocity[7] = Vec3::new(f32::NAN, 0.0, 0.0);
    }
}

fn app_with_mischief(
    system: impl IntoScheduleConfigs<bevy::ecs::system::ScheduleSystem, ()>,
) -> App {
    let mut app = app_with(&scene(GOOD));
    app.insert_resource(Mischief(Some(3)));
    app.world_mut().schedule_scope(FluidStep, |_, s| {
        s.add_systems(system);
    });
    listen::<FluidSimulationHalted>(&mut app);
    app
}

#[test]
fn a_panic_inside_a_step_halts_the_simulation_not_the_host() {
    let mut app = app_with_mischief(panic_at.in_set(FluidSystems::Density));
    for _ in 0..8 {
        app.update(); // must not unwind into the host
    }
    let clock = app.world().resource::<SimulationClock>().clone();
    assert_eq!(clock.steps, 3, "stopped at the panicking step");
    let reason = clock.halted.expect("halted");
    assert!(reason.contains("mischief at step 3"), "{reason}");
    let h = heard::<FluidSimulationHalted>(&app);
    assert_eq!(h.len(), 1, "one message for one halt");
    assert_eq!(h[0].step, 3);
    assert!(h[0].reason.contains("panicked"), "{}", h[0].reason);
    // Halted means stopped: more ticks change nothing.
    let before = app.world().resource::<FluidParticles>().position.clone();
    for _ in 0..3 {
        app.update();
    }
    assert_eq!(app.world().resource::<FluidParticles>().position, before);
    assert_eq!(app.world().resource::<SimulationClock>().steps, 3);

    // The step schedule survived the unwind: a new scene runs every stage again.
    app.world_mut().resource_mut::<Mischief>().0 = None;
    SimulationResources::from_scene(&scene(GOOD), &SimulationLimits::default())
        .unwrap()
        .insert_into(app.world_mut());
    let n = app.world().resource::<FluidParticles>().len();
    for _ in 0..20 {
        app.update();
    }
    let w = app.world();
    assert!(w.resource::<SimulationClock>().halted.is_none());
    assert_eq!(w.resource::<SimulationClock>().steps, 20);
    assert_invariants(w, n);
    // Densities were computed (the Density stage ran) and gravity moved the block down.
    let f = w.resource::<FluidParticles>();
    assert!(f.density.iter().all(|&d| d > 500.0));
    assert!(f.velocity.iter().any(|v| v.y < -0.05));
}

#[test]
fn a_non_finite_velocity_halts_with_the_last_good_positions() {
    let mut app = app_with_mischief(poison_at.in_set(FluidSystems::ControlEnergy));
    let mut good = Vec::new();
    for _ in 0..8 {
        app.update();
        let w = app.world();
        if w.resource::<SimulationClock>().halted.is_none() {
            good = w.resource::<FluidParticles>().position.clone();
        }
    }
    let w = app.world();
    let clock = w.resource::<SimulationClock>();
    let reason = clock.halted.clone().expect("halted");
    assert!(reason.contains("non-finite velocity"), "{reason}");
    assert!(reason.contains("fluid step 3"), "{reason}");
    assert_eq!(clock.steps, 3);
    let f = w.resource::<FluidParticles>();
    assert!(f.position.iter().all(|p| p.is_finite()));
    assert_eq!(
        f.position, good,
        "positions are those of the last good step"
    );
    assert_eq!(heard::<FluidSimulationHalted>(&app).len(), 1);
}

/// A fresh asset folder for one test.
fn asset_dir(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("host_{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn app_in(dir: &std::path::Path) -> App {
    let mut app = asset_app(dir, FluidMorphPlugin::new());
    app.insert_resource(bevy::time::TimeUpdateStrategy::FixedTimesteps(1));
    app.world_mut()
        .resource_mut::<Time<Virtual>>()
        .set_max_delta(Duration::from_secs(10));
    listen::<FluidSceneFailed>(&mut app);
    listen::<FluidSceneApplied>(&mut app);
    app
}

/// Updates until `done` or 2 s of polling.
fn update_until(app: &mut App, done: impl Fn(&App) -> bool) {
    for _ in 0..1000 {
        app.update();
        if done(app) {
            return;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    panic!("condition not reached");
}

#[test]
fn a_bad_scene_swapped_in_at_runtime_leaves_the_running_simulation_alone() {
    let dir = asset_dir("swap");
    std::fs::write(dir.join("good.fluid.ron"), GOOD).unwrap();
    std::fs::write(
        dir.join("typo.fluid.ron"),
        GOOD.replace("spacing: 0.05", "spacng: 0.05"),
    )
    .unwrap();
    std::fs::write(
        dir.join("no_mesh.fluid.ron"),
        GOOD.replace(
            "blocks: [(min: (0, 0, 0), max: (0.2, 0.2, 0.2))]",
            "shapes: [(shape: (kind: Mesh(path: \"meshes/missing.obj\"), translation: (0.2, 0.2, 0.2)))]",
        ),
    )
    .unwrap();
    let mut app = app_in(&dir);
    let good: Handle<ValidatedScene> = app.world().resource::<AssetServer>().load("good.fluid.ron");
    app.insert_resource(ActiveFluidScene(good));
    update_until(&mut app, |a| !heard::<FluidSceneApplied>(a).is_empty());
    let n = app.world().resource::<FluidParticles>().len();

    for (file, expect) in [
        ("typo.fluid.ron", "spacng"),
        ("no_mesh.fluid.ron", "meshes/missing.obj"),
    ] {
        let steps = app.world().resource::<SimulationClock>().steps;
        let bad: Handle<ValidatedScene> = app.world().resource::<AssetServer>().load(file);
        app.insert_resource(ActiveFluidScene(bad));
        update_until(&mut app, |a| {
            heard::<FluidSceneFailed>(a)
                .iter()
                .any(|f| f.error.contains(file))
        });
        let msg = heard::<FluidSceneFailed>(&app)
            .into_iter()
            .find(|f| f.error.contains(file))
            .unwrap()
            .error;
        assert!(msg.contains(expect), "`{msg}` should name `{expect}`");
        // The old simulation is still there and still stepping.
        for _ in 0..3 {
            app.update();
        }
        let w = app.world();
        assert!(w.resource::<SimulationClock>().steps > steps, "{file}");
        assert_invariants(w, n);
    }
    assert_eq!(heard::<FluidSceneApplied>(&app).len(), 1);
}

#[test]
fn an_invalid_morph_request_is_refused_with_a_message() {
    let s = FluidScene::load("scenes/morph_quick.fluid.ron", &SimulationLimits::default()).unwrap();
    let mut app = app_with(&s);
    listen::<MorphRejected>(&mut app);
    let n = app.world().resource::<FluidParticles>().len();
    let before = app
        .world()
        .resource::<bevy_fluid_morph::control::state::MorphState>()
        .sequence
        .len();
    let shape = |kind| ShapeSpec {
        kind,
        translation: Vec3::splat(0.3),
        rotation_degrees: Vec3::ZERO,
        scale: 1.0,
    };
    let requests = [
        // NaN radius, a ball far smaller than the control spacing, a mesh without its mesh.
        (shape(ShapeKind::Sphere { radius: f32::NAN }), "radius"),
        (
            shape(ShapeKind::Sphere { radius: 1e-6 }),
            "no control particle",
        ),
        (
            shape(ShapeKind::Mesh {
                path: "meshes/bunny.obj".into(),
                size: None,
            }),
            "mesh",
        ),
    ];
    for (spec, _) in &requests {
        app.world_mut().write_message(MorphTo {
            shape: spec.clone(),
            mesh: None,
        });
    }
    for _ in 0..3 {
        app.update();
    }
    let got = heard::<MorphRejected>(&app);
    assert_eq!(got.len(), requests.len(), "{got:?}");
    for (r, (_, expect)) in got.iter().zip(&requests) {
        assert!(
            r.reason.contains(expect),
            "`{}` should say `{expect}`",
            r.reason
        );
    }
    let w = app.world();
    let st = w.resource::<bevy_fluid_morph::control::state::MorphState>();
    assert_eq!(st.sequence.len(), before, "nothing was queued");
    assert!(w.resource::<SimulationClock>().halted.is_none());
    assert_invariants(w, n);
}
