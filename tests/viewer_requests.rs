//! The viewer's requests, headless (no window): the panel only sends them; what they do to
//! the running simulation is tested here.

#![cfg(feature = "viewer")]

use bevy::prelude::*;
use bevy_fluid_morph::control::state::MorphState;
use bevy_fluid_morph::prelude::*;
use bevy_fluid_morph::viewer::requests::{
    PanelState, ViewerRequest, ViewerRequestsPlugin, edited_scene,
};

fn app_with(path: &str) -> App {
    let scene = FluidScene::load(path, &SimulationLimits::default()).unwrap();
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins,
        FluidMorphPlugin::new().in_schedule(Update),
        ViewerRequestsPlugin,
    ));
    // Paused: the requests alone move it.
    SimulationResources::from_scene(&scene, &SimulationLimits::default())
        .unwrap()
        .insert_into(app.world_mut());
    app.world_mut().resource_mut::<SimulationClock>().paused = true;
    app
}

fn send(app: &mut App, r: ViewerRequest) {
    app.world_mut().write_message(r);
    app.update();
}

/// A live edit changes what the step reads, Step runs one step while paused, and Save
/// writes a scene that loads back with the edit (the scene file and the live value agree).
#[test]
fn live_settings_step_and_save() {
    let mut app = app_with("scenes/dam_break.fluid.ron");
    let mut s = app.world().resource::<FluidSettings>().clone();
    s.gravity = Vec3::new(0.0, -3.0, 0.0);
    s.cfl = 0.3;
    send(&mut app, ViewerRequest::Fluid(s.clone()));
    assert_eq!(*app.world().resource::<FluidSettings>(), s);
    assert_eq!(app.world().resource::<SimulationClock>().steps, 0, "paused");
    send(&mut app, ViewerRequest::Step);
    let w = app.world();
    assert_eq!(w.resource::<SimulationClock>().steps, 1);
    // The step started from the edited gravity (accelerations reset to it, then the
    // pressure and viscosity act): the mean acceleration of a resting block is near it.
    let f = w.resource::<FluidParticles>();
    let mean_y = f.acceleration.iter().map(|a| a.y).sum::<f32>() / f.len() as f32;
    assert!((mean_y + 3.0).abs() < 1.5, "mean a_y {mean_y}");

    let dir = std::env::temp_dir().join(format!("fm_viewer_save_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("saved.fluid.ron");
    send(
        &mut app,
        ViewerRequest::Save(path.to_string_lossy().into_owned()),
    );
    let status = &app.world().resource::<PanelState>().status;
    assert!(status.starts_with("saved"), "{status}");
    let back = FluidScene::load(&path, &SimulationLimits::default()).unwrap();
    assert_eq!(back.gravity, Vec3::new(0.0, -3.0, 0.0));
    assert_eq!(back.cfl_in_force(), 0.3);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Control edits act on the morph in force, keep its correspondence, and Reset rebuilds
/// with them (the edited scene resolves to the edited parameters).
#[test]
fn control_edits_and_reset() {
    let mut app = app_with("scenes/morph_quick.fluid.ron");
    let before = app.world().resource::<MorphState>().params.clone();
    let mut p = before.clone();
    p.gravity_hold = Some(0.5);
    p.release_after = Some(2.0);
    p.matching = bevy_fluid_morph::morph::correspond::CorrespondenceSpec::OneToOne;
    send(&mut app, ViewerRequest::Control(Box::new(p.clone())));
    let now = app.world().resource::<MorphState>().params.clone();
    assert_eq!(now.gravity_hold, Some(0.5));
    assert_eq!(now.release_after, Some(2.0));
    assert_eq!(now.matching, before.matching, "the correspondence stays");
    let edited = edited_scene(app.world()).unwrap();
    assert_eq!(
        edited.control.as_ref().unwrap().resolve().gravity_hold,
        Some(0.5)
    );
    send(&mut app, ViewerRequest::Step);
    send(&mut app, ViewerRequest::Step);
    assert_eq!(app.world().resource::<SimulationClock>().steps, 2);
    send(&mut app, ViewerRequest::Reset);
    let w = app.world();
    // A fresh clock, not paused (Reset plays): at most this frame's one step.
    assert!(w.resource::<SimulationClock>().steps <= 1);
    assert_eq!(w.resource::<MorphState>().params.gravity_hold, Some(0.5));
    assert!(
        w.resource::<PanelState>().status.starts_with("reset"),
        "{}",
        w.resource::<PanelState>().status
    );
}

/// A file that does not parse is refused with its error, and the running simulation is
/// kept.
#[test]
fn a_bad_load_keeps_the_simulation() {
    let mut app = app_with("scenes/dam_break.fluid.ron");
    let n = app.world().resource::<FluidParticles>().len();
    send(
        &mut app,
        ViewerRequest::Load("scenes/no_such.fluid.ron".into()),
    );
    let w = app.world();
    let status = &w.resource::<PanelState>().status;
    assert!(status.contains("no_such.fluid.ron"), "{status}");
    assert_eq!(w.resource::<FluidParticles>().len(), n);
}
