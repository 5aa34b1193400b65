//! `fluid-morph-viewer [SCENE]`: the interactive window (feature `viewer`).
//!
//! ```text
//! fluid-morph-viewer [SCENE] [--substeps N] [--size WxH] [--surface] [--screenshot OUT.png [--frames N]]
//! ```
//!
//! The scene is loaded as a Bevy asset with hot reload: saving the file on disk rebuilds
//! the simulation. With `--screenshot`, the viewer runs `--frames` frames after the scene
//! is built (with `--surface`, after its first surface mesh) and every render pipeline
//! has compiled, writes a screenshot and exits (for tests and thumbnails).

use bevy::prelude::*;
use bevy::render::render_resource::PipelineCache;
use bevy::render::view::screenshot::{Screenshot, save_to_disk};
use bevy::render::{Render, RenderApp, RenderSystems};
use bevy_fluid_morph::prelude::*;
use bevy_fluid_morph::viewer::{FluidViewerPlugin, ViewerSettings};
use bevy_fluid_morph::{ActiveFluidScene, FluidSceneApplied, FluidSceneFailed};
use clap::Parser;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// The interactive window: a scene loaded as a Bevy asset (saving the file reloads it).
#[derive(Parser, Resource, Clone, Debug)]
#[command(
    name = "fluid-morph-viewer",
    version,
    about,
    after_help = "Mouse: left drag turns, right drag pans, the wheel zooms. Editing SCENE on disk reloads it."
)]
struct Args {
    /// A .fluid.ron scene.
    #[arg(default_value = "scenes/bunny_morph.fluid.ron")]
    scene: PathBuf,
    /// Fluid steps per rendered frame.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=64))]
    substeps: u32,
    /// Window size, WxH (64..=8192 each).
    #[arg(long, default_value = "1280x720", value_parser = parse_size)]
    size: (u32, u32),
    /// Show the fluid's surface as water instead of the particles (the View section of
    /// the panel switches between them).
    #[arg(long)]
    surface: bool,
    /// After --frames frames, write this PNG and exit.
    #[arg(long, value_name = "OUT.png")]
    screenshot: Option<PathBuf>,
    /// Frames before the screenshot (with `--surface`, counted from its first mesh; the
    /// count starts again while a render pipeline is still compiling).
    #[arg(long, default_value_t = 30, requires = "screenshot")]
    frames: u32,
    /// Time each stage of the step and show its ms a step in the panel.
    #[arg(long)]
    timings: bool,
}

fn parse_size(v: &str) -> Result<(u32, u32), String> {
    let (w, h) = v.split_once('x').ok_or("expected WxH, e.g. 1280x720")?;
    let p = |s: &str| s.parse::<u32>().ok().filter(|v| (64..=8192).contains(v));
    Ok((
        p(w).ok_or("the width must be a whole number in 64..=8192")?,
        p(h).ok_or("the height must be a whole number in 64..=8192")?,
    ))
}

/// Asset root and the scene's path inside it: the working directory when the scene lies
/// under it (so mesh paths such as `../assets/meshes/bunny.obj` stay inside the root),
/// otherwise the scene's own folder.
fn asset_root(scene: &Path) -> (PathBuf, String) {
    let abs = std::fs::canonicalize(scene).unwrap_or_else(|_| scene.to_path_buf());
    let cwd = std::env::current_dir()
        .and_then(std::fs::canonicalize)
        .unwrap_or_default();
    match abs.strip_prefix(&cwd) {
        Ok(rel) => (cwd.clone(), rel.to_string_lossy().replace('\\', "/")),
        Err(_) => (
            abs.parent().map(Path::to_path_buf).unwrap_or_default(),
            abs.file_name().unwrap_or_default().to_string_lossy().into(),
        ),
    }
}

fn main() -> AppExit {
    let args = Args::parse();
    if !args.scene.is_file() {
        eprintln!("{}: no such scene file", args.scene.display());
        return AppExit::error();
    }
    let (root, rel) = asset_root(&args.scene);
    let mut app = App::new();
    app.add_plugins(
        DefaultPlugins
            .set(AssetPlugin {
                file_path: root.to_string_lossy().into(),
                watch_for_changes_override: Some(true),
                ..default()
            })
            .set(bevy::log::LogPlugin {
                // splashsurf_lib logs every surface rebuild at `info`.
                filter: "wgpu=error,naga=warn,splashsurf_lib=warn".into(),
                ..default()
            })
            .set(WindowPlugin {
                primary_window: Some(Window {
                    title: format!("bevy_fluid_morph: {}", args.scene.display()),
                    resolution: args.size.into(),
                    ..default()
                }),
                ..default()
            }),
    )
    .add_plugins(bevy_egui::EguiPlugin::default())
    .add_plugins((
        {
            let plugin = FluidMorphPlugin::new()
                .in_schedule(Update)
                .with_substeps(args.substeps);
            if args.timings {
                plugin.with_stage_timings()
            } else {
                plugin
            }
        },
        FluidViewerPlugin,
    ))
    .insert_resource(bevy_fluid_morph::viewer::requests::PanelState {
        path: args.scene.display().to_string(),
        status: String::new(),
        asset_root: Some(root.clone()),
    })
    .insert_resource(ViewerSettings {
        show_surface: args.surface,
        show_fluid: !args.surface,
        ..default()
    })
    .insert_resource(args.clone())
    .add_systems(
        Startup,
        move |mut commands: Commands, assets: Res<AssetServer>| {
            commands.insert_resource(ActiveFluidScene(assets.load(rel.clone())));
        },
    )
    .add_systems(Update, (report_scene, screenshot_when_done));
    let compiled = PipelinesCompiled::default();
    app.insert_resource(compiled.clone());
    if let Some(render) = app.get_sub_app_mut(RenderApp) {
        render
            .insert_resource(compiled)
            .add_systems(Render, note_pipelines.in_set(RenderSystems::Cleanup));
    }
    app.run()
}

/// Whether the render world's pipeline cache had no pipeline waiting (queued, compiling
/// or waiting for its shader) at the end of the last rendered frame, shared between the
/// main and the render world. Bevy compiles pipelines in the background and skips what
/// they draw until they are ready: under Xvfb with Mesa's software Vulkan the last one was
/// ready 5-15 frames after the scene was built (measured, also with both cores busy), and
/// one CI run's screenshot came before the obstacles' pipeline (no bunny in it).
#[derive(Resource, Clone, Default)]
struct PipelinesCompiled(Arc<AtomicBool>);

fn note_pipelines(cache: Res<PipelineCache>, compiled: Res<PipelinesCompiled>) {
    let none_waiting = cache.waiting_pipelines().next().is_none();
    compiled.0.store(none_waiting, Ordering::Relaxed);
}

fn report_scene(
    mut applied: MessageReader<FluidSceneApplied>,
    mut failed: MessageReader<FluidSceneFailed>,
    active: Option<Res<ActiveFluidScene>>,
    assets: Res<AssetServer>,
    args: Res<Args>,
    mut exit: MessageWriter<AppExit>,
) {
    for a in applied.read() {
        info!("scene built: {} fluid particles", a.particles);
    }
    for f in failed.read() {
        error!("{}", f.error);
        if args.screenshot.is_some() {
            exit.write(AppExit::error());
        }
    }
    if let Some(active) = active
        && let Some(bevy::asset::LoadState::Failed(e)) = assets.get_load_state(active.0.id())
    {
        error!("{}: {e}", args.scene.display());
        if args.screenshot.is_some() {
            exit.write(AppExit::error());
        }
    }
}

/// Frames the screenshot waits at most for the first surface mesh (`--surface`).
const SURFACE_WAIT_FRAMES: u32 = 600;

/// Frames the screenshot waits at most for the render pipelines to compile.
const PIPELINE_WAIT_FRAMES: u32 = 600;

/// The screenshot's frame counters.
#[derive(Default)]
struct ScreenshotWait {
    /// Frames counted towards `--frames`.
    frames: u32,
    /// Frames waited for the first surface mesh.
    waited: u32,
    /// Frames waited for the render pipelines to compile.
    compiling: u32,
}

fn screenshot_when_done(
    mut commands: Commands,
    args: Res<Args>,
    clock: Option<Res<SimulationClock>>,
    surface: Option<Res<bevy_fluid_morph::FluidSurface>>,
    compiled: Res<PipelinesCompiled>,
    mut wait: Local<ScreenshotWait>,
    mut exit: MessageWriter<AppExit>,
) {
    let Some(path) = &args.screenshot else { return };
    let ScreenshotWait {
        frames,
        waited,
        compiling,
    } = &mut *wait;
    if clock.is_none() {
        return;
    }
    // With the surface shown, the frames count from its first mesh: the surface rebuilds
    // in the background, and on a loaded machine 20 frames passed before the first one
    // was swapped in (a screenshot with no water).
    let no_mesh_yet = surface.is_some_and(|s| s.enabled && s.rebuilds == 0 && s.error.is_none());
    if args.surface && no_mesh_yet && *waited < SURFACE_WAIT_FRAMES {
        *waited += 1;
        return;
    }
    // Before the screenshot is asked for, a pipeline still compiling starts the count
    // again, so the frames shot all draw every pipeline the scene uses.
    let requested = *frames >= args.frames.max(1);
    if !requested && !compiled.0.load(Ordering::Relaxed) && *compiling < PIPELINE_WAIT_FRAMES {
        *compiling += 1;
        *frames = 0;
        return;
    }
    *frames += 1;
    if *frames == args.frames.max(1) {
        info!(
            "screenshot: {} frames waited for the render pipelines",
            *compiling
        );
        let _ = std::fs::remove_file(path);
        commands
            .spawn(Screenshot::primary_window())
            .observe(save_to_disk(path.clone()));
    }
    // Give the screenshot a few frames to reach the disk, then leave.
    if *frames > args.frames.max(1) && path.exists() {
        exit.write(AppExit::Success);
    }
    if *frames > args.frames.max(1) + 600 {
        error!("{}: the screenshot was not written", path.display());
        exit.write(AppExit::error());
    }
}
