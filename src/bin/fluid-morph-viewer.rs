//! `fluid-morph-viewer [SCENE]`: the interactive window (feature `viewer`).
//!
//! ```text
//! fluid-morph-viewer [SCENE] [--substeps N] [--size WxH] [--screenshot OUT.png --frames N]
//! ```
//!
//! The scene is loaded as a Bevy asset with hot reload: saving the file on disk rebuilds
//! the simulation. With `--screenshot`, the viewer runs `--frames` frames after the scene
//! is built, writes a screenshot and exits (for tests and thumbnails).

use bevy::prelude::*;
use bevy::render::view::screenshot::{Screenshot, save_to_disk};
use bevy_fluid_morph::prelude::*;
use bevy_fluid_morph::viewer::FluidViewerPlugin;
use bevy_fluid_morph::{ActiveFluidScene, FluidSceneApplied, FluidSceneFailed};
use std::path::{Path, PathBuf};

const USAGE: &str = "usage: fluid-morph-viewer [SCENE] [--substeps N] [--size WxH] [--screenshot OUT.png --frames N]

  SCENE              a .fluid.ron scene (default: scenes/bunny_morph.fluid.ron)
  --substeps N       fluid steps per rendered frame (default 1)
  --size WxH         window size (default 1280x720)
  --screenshot FILE  after --frames frames (default 30) write FILE and exit

Mouse: left drag turns, right drag pans, the wheel zooms. Editing SCENE on disk reloads it.";

#[derive(Resource, Clone)]
struct Args {
    scene: PathBuf,
    substeps: u32,
    size: (u32, u32),
    screenshot: Option<PathBuf>,
    frames: u32,
}

fn parse() -> Result<Args, String> {
    let mut a = Args {
        scene: PathBuf::from("scenes/bunny_morph.fluid.ron"),
        substeps: 1,
        size: (1280, 720),
        screenshot: None,
        frames: 30,
    };
    let mut it = std::env::args().skip(1);
    let num = |flag: &str, v: Option<String>| -> Result<u32, String> {
        v.ok_or(format!("{flag} needs a value"))?
            .parse()
            .map_err(|_| format!("{flag}: not a whole number"))
    };
    while let Some(x) = it.next() {
        match x.as_str() {
            "-h" | "--help" => return Err(USAGE.into()),
            "--substeps" => a.substeps = num("--substeps", it.next())?.max(1),
            "--frames" => a.frames = num("--frames", it.next())?,
            "--screenshot" => a.screenshot = it.next().map(PathBuf::from),
            "--size" => {
                let v = it.next().ok_or("--size needs WxH")?;
                let (w, h) = v
                    .split_once('x')
                    .ok_or("--size: expected WxH, e.g. 1280x720")?;
                let p = |s: &str| s.parse::<u32>().ok().filter(|v| (64..=8192).contains(v));
                a.size = (
                    p(w).ok_or("--size: width must be 64..=8192")?,
                    p(h).ok_or("--size: height must be 64..=8192")?,
                );
            }
            f if f.starts_with("--") => return Err(format!("unknown option `{f}`\n\n{USAGE}")),
            s => a.scene = PathBuf::from(s),
        }
    }
    if !a.scene.is_file() {
        return Err(format!("{}: no such scene file", a.scene.display()));
    }
    Ok(a)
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
    let args = match parse() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("{e}");
            return AppExit::error();
        }
    };
    let (root, rel) = asset_root(&args.scene);
    let mut app = App::new();
    app.add_plugins(
        DefaultPlugins
            .set(AssetPlugin {
                file_path: root.to_string_lossy().into(),
                watch_for_changes_override: Some(true),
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
        FluidMorphPlugin::new()
            .in_schedule(Update)
            .with_substeps(args.substeps),
        FluidViewerPlugin,
    ))
    .insert_resource(bevy_fluid_morph::viewer::requests::PanelState {
        path: args.scene.display().to_string(),
        status: String::new(),
        asset_root: Some(root.clone()),
    })
    .insert_resource(args.clone())
    .add_systems(
        Startup,
        move |mut commands: Commands, assets: Res<AssetServer>| {
            commands.insert_resource(ActiveFluidScene(assets.load(rel.clone())));
        },
    )
    .add_systems(Update, (report_scene, screenshot_when_done));
    app.run()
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

fn screenshot_when_done(
    mut commands: Commands,
    args: Res<Args>,
    clock: Option<Res<SimulationClock>>,
    mut frames: Local<u32>,
    mut exit: MessageWriter<AppExit>,
) {
    let Some(path) = &args.screenshot else { return };
    if clock.is_none() {
        return;
    }
    *frames += 1;
    if *frames == args.frames.max(1) {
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
