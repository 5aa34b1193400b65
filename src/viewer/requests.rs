//! What a viewer's controls ask of the running simulation, and the one system that does
//! it: the panel ([`super::panel`]) only lays out widgets and sends a [`ViewerRequest`];
//! [`apply_viewer_requests`] changes the settings, rebuilds, loads or saves. A host app
//! with its own UI can send the same requests.

use crate::control::spec::ControlParams;
use crate::control::state::MorphState;
use crate::resources::{FluidSettings, SimulationClock, SimulationResources, SimulationScene};
use crate::scene::{FluidScene, SimulationLimits, ValidatedScene};
use bevy::prelude::*;

/// A request of the viewer's controls.
#[derive(Message, Debug, Clone, PartialEq)]
pub enum ViewerRequest {
    /// Pause a running simulation, or run a paused one.
    TogglePause,
    /// Run one fluid step (also while paused).
    Step,
    /// Rebuild the simulation from its scene with the live settings (what cannot change
    /// while it runs, e.g. the spacing or the solver's kind, takes effect so).
    Reset,
    /// Load a scene file: under the asset root it becomes the watched
    /// [`crate::ActiveFluidScene`] (saving it on disk rebuilds), elsewhere it is built once.
    Load(String),
    /// Save the running scene with the live settings as RON.
    Save(String),
    /// New live fluid settings (act on the next step).
    Fluid(FluidSettings),
    /// New live control parameters (act on the next step; the correspondence is kept).
    Control(Box<ControlParams>),
}

/// The file path of the panel's Load / Save, and what the last request did.
#[derive(Resource, Debug, Default, Clone)]
pub struct PanelState {
    /// Scene file path for Load / Save.
    pub path: String,
    /// Outcome of the last Load / Save / Reset.
    pub status: String,
    /// The asset root: a scene loaded from under it becomes the watched
    /// [`crate::ActiveFluidScene`] (hot reload follows it); one from elsewhere is built
    /// directly and not watched.
    pub asset_root: Option<std::path::PathBuf>,
}

/// Adds [`ViewerRequest`], [`PanelState`] and [`apply_viewer_requests`] (in `Update`).
pub struct ViewerRequestsPlugin;

impl Plugin for ViewerRequestsPlugin {
    fn build(&self, app: &mut App) {
        app.add_message::<ViewerRequest>()
            .init_resource::<PanelState>()
            .add_systems(Update, apply_viewer_requests);
    }
}

/// The running scene with its live settings written back (what Reset builds and Save
/// writes), if a simulation runs.
pub fn edited_scene(world: &World) -> Option<FluidScene> {
    let mut scene = world.get_resource::<SimulationScene>()?.0.clone();
    if let Some(s) = world.get_resource::<FluidSettings>() {
        s.write_into(&mut scene);
    }
    if let (Some(spec), Some(st)) = (&scene.control, world.get_resource::<MorphState>()) {
        scene.control = Some(spec.with_params(&st.params));
    }
    Some(scene)
}

/// Carries out the requests of this frame, in order; the outcome of a Load, Save or
/// Reset is in [`PanelState::status`].
pub fn apply_viewer_requests(world: &mut World) {
    let requests: Vec<ViewerRequest> = world
        .resource_mut::<Messages<ViewerRequest>>()
        .drain()
        .collect();
    for r in requests {
        let status = apply(world, r);
        if let Some(s) = status {
            world.resource_mut::<PanelState>().status = s;
        }
    }
}

fn apply(world: &mut World, request: ViewerRequest) -> Option<String> {
    match request {
        ViewerRequest::TogglePause => {
            if let Some(mut c) = world.get_resource_mut::<SimulationClock>() {
                c.paused = !c.paused;
            }
            None
        }
        ViewerRequest::Step => {
            if world.contains_resource::<SimulationClock>() {
                world.run_schedule(crate::FluidStep);
            }
            None
        }
        ViewerRequest::Fluid(s) => {
            if world.contains_resource::<FluidSettings>() {
                world.insert_resource(s);
            }
            None
        }
        ViewerRequest::Control(p) => {
            if let Some(mut st) = world.get_resource_mut::<MorphState>() {
                // The correspondence is computed at a morph's start: it stays.
                let matching = st.params.matching;
                st.params = *p;
                st.params.matching = matching;
            }
            None
        }
        ViewerRequest::Reset => {
            let scene = edited_scene(world)?;
            let name = scene.name.clone();
            Some(
                ValidatedScene::new(scene, &limits(world))
                    .map_err(|e| e.to_string())
                    .and_then(|v| build(world, &v))
                    .map_or_else(|e| e, |()| format!("reset: {name}")),
            )
        }
        ViewerRequest::Save(path) => {
            let scene = edited_scene(world)?;
            let text = scene.to_ron_string();
            Some(
                match crate::io::write_atomic(std::path::Path::new(&path), |w| {
                    std::io::Write::write_all(w, text.as_bytes())
                }) {
                    Ok(()) => format!("saved {path}"),
                    Err(e) => format!("{path}: {e}"),
                },
            )
        }
        ViewerRequest::Load(path) => {
            // Checked first, so a bad file gives its error here.
            let scene = match FluidScene::load(&path, &limits(world)) {
                Ok(s) => s,
                Err(e) => return Some(e.to_string()),
            };
            let root = world.resource::<PanelState>().asset_root.clone();
            let inside = root.and_then(|root| {
                let abs = std::fs::canonicalize(&path).ok()?;
                let rel = abs.strip_prefix(root).ok()?;
                Some(rel.to_string_lossy().replace('\\', "/"))
            });
            match inside {
                Some(rel) => {
                    let handle = world.resource::<AssetServer>().load(rel);
                    world.insert_resource(crate::ActiveFluidScene(handle));
                    Some(format!("loaded {path} (watched)"))
                }
                None => {
                    world.remove_resource::<crate::ActiveFluidScene>();
                    Some(match build(world, &scene) {
                        Ok(()) => format!("loaded {path} (outside the asset root: not watched)"),
                        Err(e) => e,
                    })
                }
            }
        }
    }
}

/// The budget of the running app (the default without one).
fn limits(world: &World) -> SimulationLimits {
    world
        .get_resource::<SimulationLimits>()
        .copied()
        .unwrap_or_default()
}

/// Builds `scene` and puts it in `world` in place of the running simulation.
fn build(world: &mut World, scene: &ValidatedScene) -> Result<(), String> {
    let res = SimulationResources::build(scene).map_err(|e| e.to_string())?;
    res.insert_into(world);
    Ok(())
}
