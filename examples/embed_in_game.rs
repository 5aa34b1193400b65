//! Fluid morph inside a game (feature `viewer`):
//! `cargo run --release --features viewer --example embed_in_game`.
//!
//! The game has its own entity (a floating "beacon" cube), adds
//! [`FluidMorphPlugin`] and [`FluidSurfacePlugin`], and draws the fluid's surface mesh
//! ([`FluidSurface::mesh`], rebuilt in the background every 3 frames) with its own
//! translucent water material; [`FluidViewerPlugin`] gives the camera, the light and the
//! container, and leaves the surface to the game (the game added the plugin first).
//! It loads a scene asset and morphs from gameplay: Space sends [`MorphTo`] with a new
//! target shape, alternating between a torus and a sphere; W switches the surface off and
//! on (the viewer's particles show meanwhile). Every frame it reads the fluid positions
//! from [`FluidParticles`] and moves the beacon above the fluid's centre, as a game would
//! to attach effects or colliders. `MorphStarted` / `MorphFinished` are logged.

use bevy::prelude::*;
use bevy_fluid_morph::messages::{MorphFinished, MorphStarted, MorphTo};
use bevy_fluid_morph::morph::shape::{ShapeKind, ShapeSpec};
use bevy_fluid_morph::prelude::*;
use bevy_fluid_morph::viewer::{FluidViewerPlugin, ViewerSettings};
use bevy_fluid_morph::{FluidSurface, FluidSurfacePlugin};

/// The game's own entity.
#[derive(Component)]
struct Beacon;

/// The game's water: the surface mesh with the game's material.
#[derive(Component)]
struct Water;

fn main() -> AppExit {
    App::new()
        .add_plugins(
            DefaultPlugins
                .set(AssetPlugin {
                    // Scene paths are relative to the crate root, where `scenes/` lives (a
                    // game keeps its scenes under its own `assets/`).
                    file_path: env!("CARGO_MANIFEST_DIR").into(),
                    ..default()
                })
                .set(bevy::log::LogPlugin {
                    // splashsurf_lib logs every rebuild at `info`.
                    filter: "wgpu=error,naga=warn,splashsurf_lib=warn".into(),
                    ..default()
                }),
        )
        .add_plugins((
            FluidMorphPlugin::new().in_schedule(Update).with_substeps(2),
            // Added before the viewer: the game owns the surface.
            FluidSurfacePlugin {
                every_frames: 3,
                ..default()
            },
            FluidViewerPlugin,
        ))
        // The viewer's particles stay hidden while the game draws the water.
        .insert_resource(ViewerSettings {
            show_fluid: false,
            ..default()
        })
        .add_systems(Startup, start)
        .add_systems(
            Update,
            (morph_on_space, toggle_water, follow_fluid, log_morphs),
        )
        .run()
}

fn start(
    mut commands: Commands,
    assets: Res<AssetServer>,
    mut meshes: ResMut<Assets<Mesh>>,
    mut materials: ResMut<Assets<StandardMaterial>>,
    surface: Res<FluidSurface>,
) {
    commands.insert_resource(ActiveFluidScene(
        assets.load("scenes/morph_quick.fluid.ron"),
    ));
    // The fluid as the game wants it drawn: its own translucent, glossy water.
    commands.spawn((
        Water,
        Mesh3d(surface.mesh.clone()),
        MeshMaterial3d(materials.add(StandardMaterial {
            base_color: Color::srgba(0.1, 0.45, 0.7, 0.8),
            alpha_mode: AlphaMode::Blend,
            perceptual_roughness: 0.05,
            reflectance: 0.6,
            ..default()
        })),
        Transform::IDENTITY,
    ));
    commands.spawn((
        Beacon,
        Mesh3d(meshes.add(Cuboid::new(0.03, 0.03, 0.03))),
        MeshMaterial3d(materials.add(Color::srgb(1.0, 0.85, 0.2))),
        Transform::default(),
    ));
}

/// Space: morph to the next shape, a torus or a sphere, to the right of the container's
/// centre.
fn morph_on_space(
    keys: Res<ButtonInput<KeyCode>>,
    params: Option<Res<FluidParams>>,
    mut morph: MessageWriter<MorphTo>,
    mut count: Local<u32>,
) {
    let Some(p) = params else { return };
    if !keys.just_pressed(KeyCode::Space) {
        return;
    }
    *count += 1;
    let centre = 0.5 * (p.container.0 + p.container.1);
    let kind = if *count % 2 == 1 {
        ShapeKind::Sphere { radius: 0.08 }
    } else {
        ShapeKind::Torus {
            major_radius: 0.09,
            minor_radius: 0.04,
        }
    };
    morph.write(MorphTo {
        shape: ShapeSpec {
            kind,
            translation: centre + Vec3::new(if *count % 2 == 1 { -0.12 } else { 0.12 }, 0.0, 0.0),
            rotation_degrees: Vec3::new(90.0, 0.0, 0.0),
            scale: 1.0,
        },
        mesh: None,
    });
}

/// W: the surface off (the viewer's particles instead) and on again.
fn toggle_water(
    keys: Res<ButtonInput<KeyCode>>,
    mut surface: ResMut<FluidSurface>,
    mut view: ResMut<ViewerSettings>,
    mut water: Query<&mut Visibility, With<Water>>,
) {
    if !keys.just_pressed(KeyCode::KeyW) {
        return;
    }
    surface.enabled = !surface.enabled;
    view.show_fluid = !surface.enabled;
    for mut v in &mut water {
        *v = if surface.enabled {
            Visibility::Inherited
        } else {
            Visibility::Hidden
        };
    }
}

/// Reads the particles: the beacon floats above the fluid's centre.
fn follow_fluid(
    fluid: Option<Res<FluidParticles>>,
    mut beacon: Query<&mut Transform, With<Beacon>>,
) {
    let Some(f) = fluid.filter(|f| !f.is_empty()) else {
        return;
    };
    let sum: Vec3 = f.position.iter().copied().sum();
    let top = f.position.iter().map(|p| p.y).fold(f32::MIN, f32::max);
    let c = sum / f.len() as f32;
    for mut t in &mut beacon {
        t.translation = Vec3::new(c.x, top + 0.05, c.z);
        t.rotate_y(0.02);
    }
}

fn log_morphs(
    mut started: MessageReader<MorphStarted>,
    mut finished: MessageReader<MorphFinished>,
) {
    for s in started.read() {
        info!(
            "morph to target {} started ({:?} control particles)",
            s.target, s.counts
        );
    }
    for f in finished.read() {
        info!("morph to target {} finished", f.target);
    }
}
