//! Fluid morph inside a game (feature `viewer`):
//! `cargo run --release --features viewer --example embed_in_game`.
//!
//! The game has its own entity (a floating "beacon" cube), adds [`FluidMorphPlugin`] and
//! the [`FluidViewerPlugin`] to draw the fluid, loads a scene asset, and morphs from
//! gameplay: Space sends [`MorphTo`] with a new target shape, alternating between a torus
//! and a sphere. Every frame it reads the fluid positions from [`FluidParticles`] and
//! moves the beacon above the fluid's centre, as a game would to attach effects or
//! colliders. `MorphStarted` / `MorphFinished` are logged.

use bevy::prelude::*;
use bevy_fluid_morph::messages::{MorphFinished, MorphStarted, MorphTo};
use bevy_fluid_morph::morph::shape::{ShapeKind, ShapeSpec};
use bevy_fluid_morph::prelude::*;
use bevy_fluid_morph::viewer::FluidViewerPlugin;

/// The game's own entity.
#[derive(Component)]
struct Beacon;

fn main() -> AppExit {
    App::new()
        .add_plugins(DefaultPlugins.set(AssetPlugin {
            // Scene paths are relative to the crate root, where `scenes/` lives (a game
            // keeps its scenes under its own `assets/`).
            file_path: env!("CARGO_MANIFEST_DIR").into(),
            ..default()
        }))
        .add_plugins((
            FluidMorphPlugin::new().in_schedule(Update).with_substeps(2),
            FluidViewerPlugin,
        ))
        .add_systems(Startup, start)
        .add_systems(Update, (morph_on_space, follow_fluid, log_morphs))
        .run()
}

fn start(
    mut commands: Commands,
    assets: Res<AssetServer>,
    mut meshes: ResMut<Assets<Mesh>>,
    mut materials: ResMut<Assets<StandardMaterial>>,
) {
    commands.insert_resource(ActiveFluidScene(
        assets.load("scenes/morph_quick.fluid.ron"),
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
