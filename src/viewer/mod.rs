//! The interactive viewer (feature `viewer`): particles drawn as instanced low-poly spheres
//! coloured by speed, density or owning control particle, or the fluid's surface as water
//! ([`crate::FluidSurfacePlugin`], rebuilt in the background), the container, the
//! obstacles, the control particles, an orbit camera, and a bevy_egui side panel that
//! edits the running scene live ([`panel`], through [`requests`]). Used by `fluid-morph-viewer` and `examples/embed_in_game.rs`.

pub mod panel;
pub mod requests;

use crate::grid::NeighbourGrid;
use crate::particles::{FluidParticles, SourceControlParticles, TargetControlParticles};
use crate::resources::FluidParams;
use crate::systems::surface::{FluidSurface, FluidSurfacePlugin};
use bevy::input::mouse::{AccumulatedMouseMotion, AccumulatedMouseScroll};
use bevy::prelude::*;

/// Draws the simulation of the app it is added to (with [`crate::FluidMorphPlugin`]).
/// Add `bevy_egui::EguiPlugin` as well for the side panel.
#[derive(Debug, Default, Clone)]
pub struct FluidViewerPlugin;

/// What colours the fluid particles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ColourBy {
    /// Speed, blue (still) to white (the 99th percentile).
    #[default]
    Speed,
    /// Density `rho / rho_0` from 0.9 (blue) to 1.1 (red).
    Density,
    /// The nearest source control particle (a colour per particle, hashed).
    Owner,
}

/// What the viewer shows.
#[derive(Resource, Debug, Clone, PartialEq)]
pub struct ViewerSettings {
    /// Fluid colouring.
    pub colour_by: ColourBy,
    /// Draw the fluid particles.
    pub show_fluid: bool,
    /// Draw the fluid's surface as water (and rebuild it: [`FluidSurface::enabled`]
    /// follows this).
    pub show_surface: bool,
    /// Draw the source control particles (orange).
    pub show_source: bool,
    /// Draw the target control particles (green).
    pub show_target: bool,
    /// Draw the scene's obstacles (grey solids).
    pub show_obstacles: bool,
}

impl Default for ViewerSettings {
    fn default() -> Self {
        Self {
            colour_by: ColourBy::Speed,
            show_fluid: true,
            show_surface: false,
            show_source: false,
            show_target: false,
            show_obstacles: true,
        }
    }
}

/// The viewer's surface: rebuilt every this many frames, in the background.
pub const SURFACE_EVERY_FRAMES: u32 = 3;

/// The viewer's surface cell size over the spacing (the library's default is 0.5): a
/// quarter of the default's triangles, so a rebuild keeps up with the simulation (README,
/// "The viewer").
pub const SURFACE_CUBE_SIZE: f32 = 0.75;

/// Marks the entity that draws the scene's obstacles.
#[derive(Component, Debug)]
pub struct ObstacleSurface;

/// The box around the obstacles' mesh as [`sync_obstacles`] last built it (`None`: no
/// obstacle), for [`frame_camera`], so the mesh is built once per scene.
#[derive(Resource, Debug, Default, Clone, Copy)]
struct ObstacleBounds(Option<(Vec3, Vec3)>);

/// Rebuilds the obstacles' mesh whenever a simulation is (re)built
/// ([`crate::FluidScene::obstacle_surface`]: grey, drawn from both sides), keeps its
/// bounds in [`ObstacleBounds`] and shows it when [`ViewerSettings::show_obstacles`] is
/// set.
fn sync_obstacles(
    mut commands: Commands,
    scene: Option<Res<crate::resources::SimulationScene>>,
    settings: Res<ViewerSettings>,
    mut bounds: ResMut<ObstacleBounds>,
    mut meshes: ResMut<Assets<Mesh>>,
    mut materials: ResMut<Assets<StandardMaterial>>,
    mut drawn: Query<(Entity, &mut Visibility), With<ObstacleSurface>>,
) {
    let want = if settings.show_obstacles {
        Visibility::Inherited
    } else {
        Visibility::Hidden
    };
    if let Some(scene) = scene.filter(|s| s.is_changed()) {
        for (e, _) in &drawn {
            commands.entity(e).despawn();
        }
        let surface = scene.0.obstacle_surface();
        bounds.0 = surface
            .as_ref()
            .and_then(|m| view_box(&m.positions, &[], &[]));
        if let Some(m) = surface {
            commands.spawn((
                ObstacleSurface,
                Mesh3d(meshes.add(crate::systems::surface::to_mesh(&m))),
                MeshMaterial3d(materials.add(obstacle_material())),
                Transform::IDENTITY,
                want,
            ));
        }
        return;
    }
    for (_, mut v) in &mut drawn {
        v.set_if_neq(want);
    }
}

/// The obstacles: a matt warm grey, both sides lit (a mesh file may wind its faces either
/// way).
pub fn obstacle_material() -> StandardMaterial {
    StandardMaterial {
        base_color: Color::srgb(0.59, 0.55, 0.5),
        perceptual_roughness: 0.85,
        cull_mode: None,
        double_sided: true,
        ..default()
    }
}

/// Marks the entity that draws [`FluidSurface::mesh`].
#[derive(Component, Debug, Clone, Copy)]
struct WaterSurface;

/// Whether the viewer added [`FluidSurfacePlugin`] itself and so draws and toggles the
/// surface. An app that adds the plugin first owns it: the viewer leaves its mesh,
/// material and `enabled` alone.
#[derive(Resource, Debug, Clone, Copy, PartialEq, Eq)]
pub struct ViewerOwnsSurface(pub bool);

/// Colour bins: a particle's colour is one of these materials.
const BINS: usize = 16;

#[derive(Resource)]
struct Palette {
    sphere: Handle<Mesh>,
    fluid: Vec<Handle<StandardMaterial>>,
    owner: Vec<Handle<StandardMaterial>>,
    source: Handle<StandardMaterial>,
    target: Handle<StandardMaterial>,
}

/// Which particle an instance draws.
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq)]
enum Dot {
    Fluid(usize),
    Source(usize),
    Target(usize),
}

/// An orbit camera: left drag turns, right drag pans, the wheel zooms.
#[derive(Component, Debug, Clone, Copy, PartialEq)]
pub struct OrbitCamera {
    /// Point orbited (m).
    pub focus: Vec3,
    /// Angle around the vertical (radians).
    pub yaw: f32,
    /// Angle above the horizon (radians).
    pub pitch: f32,
    /// Distance from the focus (m).
    pub distance: f32,
}

impl OrbitCamera {
    /// A camera that frames the box `[min, max]`.
    pub fn framing(min: Vec3, max: Vec3) -> Self {
        Self {
            focus: 0.5 * (min + max),
            yaw: 0.35,
            pitch: 0.42,
            distance: 1.6 * (max - min).length(),
        }
    }

    fn transform(&self) -> Transform {
        let dir = Vec3::new(
            self.pitch.cos() * self.yaw.sin(),
            self.pitch.sin(),
            self.pitch.cos() * self.yaw.cos(),
        );
        Transform::from_translation(self.focus + self.distance * dir)
            .looking_at(self.focus, Vec3::Y)
    }
}

/// Set when the pointer is over the side panel, so the camera ignores it.
#[derive(Resource, Debug, Default, Clone, Copy)]
pub struct PointerOverPanel(pub bool);

/// Width of the side panel in logical pixels (0 without one): the 3D view is drawn to
/// the right of it.
#[derive(Resource, Debug, Default, Clone, Copy)]
pub struct PanelWidth(pub f32);

impl Plugin for FluidViewerPlugin {
    fn build(&self, app: &mut App) {
        let owns = !app.is_plugin_added::<FluidSurfacePlugin>();
        app.insert_resource(ViewerOwnsSurface(owns));
        if owns {
            let mut surface = FluidSurfacePlugin {
                every_frames: SURFACE_EVERY_FRAMES,
                ..default()
            };
            surface.settings.cube_size = SURFACE_CUBE_SIZE;
            app.add_plugins(surface);
        }
        app.init_resource::<ViewerSettings>()
            .init_resource::<PointerOverPanel>()
            .init_resource::<PanelWidth>()
            .init_resource::<ObstacleBounds>()
            .init_resource::<panel::ViewerHistory>()
            .add_plugins(requests::ViewerRequestsPlugin)
            .add_systems(Startup, setup)
            .add_systems(
                Update,
                (
                    // Before the camera: it frames the obstacles' bounds.
                    sync_obstacles,
                    frame_camera,
                    orbit_camera,
                    fit_viewport,
                    sync_dots,
                    sync_surface,
                    draw_container,
                )
                    .chain(),
            );
        if app.is_plugin_added::<bevy_egui::EguiPlugin>() {
            app.add_plugins(panel::PanelPlugin);
        }
    }
}

fn setup(
    mut commands: Commands,
    mut meshes: ResMut<Assets<Mesh>>,
    mut materials: ResMut<Assets<StandardMaterial>>,
    surface: Res<FluidSurface>,
    owns: Res<ViewerOwnsSurface>,
) {
    if owns.0 {
        commands.spawn((
            WaterSurface,
            Mesh3d(surface.mesh.clone()),
            MeshMaterial3d(materials.add(water_material())),
            Transform::IDENTITY,
            Visibility::Hidden,
        ));
    }
    let mut mat = |c: Color| {
        materials.add(StandardMaterial {
            base_color: c,
            perceptual_roughness: 0.4,
            ..default()
        })
    };
    let fluid = (0..BINS)
        .map(|k| {
            let t = k as f32 / (BINS - 1) as f32;
            mat(Color::srgb(
                0.12 + 0.86 * t * t,
                0.35 + 0.6 * t,
                0.8 + 0.18 * t,
            ))
        })
        .collect();
    let owner = (0..BINS)
        .map(|k| mat(Color::hsl(360.0 * k as f32 / BINS as f32, 0.65, 0.55)))
        .collect();
    commands.insert_resource(Palette {
        sphere: meshes.add(Sphere::new(0.5).mesh().uv(8, 6)),
        fluid,
        owner,
        source: mat(Color::srgb(0.96, 0.58, 0.16)),
        target: mat(Color::srgb(0.3, 0.85, 0.35)),
    });
    commands.spawn((
        DirectionalLight {
            illuminance: 9000.0,
            ..default()
        },
        Transform::from_xyz(-1.0, 2.0, 1.5).looking_at(Vec3::ZERO, Vec3::Y),
    ));
    commands.insert_resource(GlobalAmbientLight {
        brightness: 400.0,
        ..default()
    });
    let cam = OrbitCamera::framing(Vec3::ZERO, Vec3::ONE);
    commands.spawn((Camera3d::default(), cam.transform(), cam));
}

/// Water: a deep blue, glossy dielectric (Fresnel reflections of the sky light come from
/// Bevy's PBR), opaque.
pub fn water_material() -> StandardMaterial {
    StandardMaterial {
        base_color: Color::srgb(0.06, 0.3, 0.62),
        perceptual_roughness: 0.08,
        reflectance: 0.5,
        metallic: 0.0,
        ..default()
    }
}

/// Shows the surface when [`ViewerSettings::show_surface`] is set, and rebuilds it only then
/// (where the viewer owns it: [`ViewerOwnsSurface`]).
fn sync_surface(
    settings: Res<ViewerSettings>,
    owns: Res<ViewerOwnsSurface>,
    mut surface: ResMut<FluidSurface>,
    mut water: Query<&mut Visibility, With<WaterSurface>>,
) {
    if owns.0 && settings.is_changed() && surface.enabled != settings.show_surface {
        surface.enabled = settings.show_surface && surface.error.is_none();
    }
    let want = if settings.show_surface {
        Visibility::Inherited
    } else {
        Visibility::Hidden
    };
    for mut v in &mut water {
        v.set_if_neq(want);
    }
}

/// Frames the fluid, every target of the morph sequence and the obstacles (the container
/// where there is none of them) whenever a simulation is (re)built, so the shapes fill
/// the view.
fn frame_camera(
    params: Option<Res<FluidParams>>,
    fluid: Option<Res<FluidParticles>>,
    morph: Option<Res<crate::control::state::MorphState>>,
    obstacles: Res<ObstacleBounds>,
    mut cams: Query<&mut OrbitCamera>,
) {
    let Some(p) = params else { return };
    if !p.is_changed() {
        return;
    }
    let corners = obstacles.0.map(|(lo, hi)| [lo, hi]);
    let (lo, hi) = view_box(
        fluid.as_ref().map_or(&[][..], |f| &f.position),
        morph.as_ref().map_or(&[][..], |m| &m.sequence),
        corners.as_ref().map_or(&[][..], |c| &c[..]),
    )
    .unwrap_or(p.container);
    for mut c in &mut cams {
        *c = OrbitCamera::framing(lo, hi);
    }
}

/// The box around `fluid`, every point of `targets` and the `obstacles`' vertices (finite
/// ones only), or `None` when there is none.
pub fn view_box(fluid: &[Vec3], targets: &[Vec<Vec3>], obstacles: &[Vec3]) -> Option<(Vec3, Vec3)> {
    let (lo, hi) = fluid
        .iter()
        .chain(targets.iter().flatten())
        .chain(obstacles)
        .filter(|x| x.is_finite())
        .fold(
            (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
            |(lo, hi), x| (lo.min(*x), hi.max(*x)),
        );
    (lo.x <= hi.x).then_some((lo, hi))
}

fn orbit_camera(
    buttons: Res<ButtonInput<MouseButton>>,
    motion: Res<AccumulatedMouseMotion>,
    scroll: Res<AccumulatedMouseScroll>,
    over_panel: Res<PointerOverPanel>,
    mut cams: Query<(&mut OrbitCamera, &mut Transform)>,
) {
    for (mut c, mut t) in &mut cams {
        if !over_panel.0 {
            let d = motion.delta;
            if buttons.pressed(MouseButton::Left) {
                c.yaw -= 0.006 * d.x;
                c.pitch = (c.pitch + 0.006 * d.y).clamp(-1.5, 1.5);
            }
            if buttons.pressed(MouseButton::Right) {
                let right = t.right();
                let up = t.up();
                let k = 0.0015 * c.distance;
                c.focus += k * (-d.x * *right + d.y * *up);
            }
            if scroll.delta.y != 0.0 {
                c.distance =
                    (c.distance * (1.0 - 0.1 * scroll.delta.y.clamp(-3.0, 3.0))).clamp(0.01, 1e4);
            }
        }
        *t = c.transform();
    }
}

/// Keeps the camera's viewport to the right of the side panel.
fn fit_viewport(
    width: Res<PanelWidth>,
    windows: Query<&Window, With<bevy::window::PrimaryWindow>>,
    mut cams: Query<&mut Camera, With<OrbitCamera>>,
) {
    let Ok(w) = windows.single() else { return };
    let scale = w.scale_factor();
    let (pw, ph) = (w.physical_width(), w.physical_height());
    let left = ((width.0 * scale) as u32).min(pw.saturating_sub(16));
    let viewport = (left > 0 && ph > 0).then(|| bevy::camera::Viewport {
        physical_position: UVec2::new(left, 0),
        physical_size: UVec2::new(pw - left, ph),
        ..default()
    });
    let key = |v: &Option<bevy::camera::Viewport>| {
        v.as_ref().map(|v| (v.physical_position, v.physical_size))
    };
    for mut c in &mut cams {
        if key(&c.viewport) != key(&viewport) {
            c.viewport = viewport.clone();
        }
    }
}

fn draw_container(params: Option<Res<FluidParams>>, mut gizmos: Gizmos) {
    let Some(p) = params else { return };
    let (lo, hi) = p.container;
    gizmos.cube(
        Transform::from_translation(0.5 * (lo + hi)).with_scale(hi - lo),
        Color::srgb(0.55, 0.58, 0.65),
    );
}

/// Colour bin per fluid particle, for the current colouring.
fn fluid_bins(
    settings: &ViewerSettings,
    fluid: &FluidParticles,
    params: &FluidParams,
    source: Option<&SourceControlParticles>,
    out: &mut Vec<u8>,
) {
    out.clear();
    let n = fluid.len();
    let last = (BINS - 1) as f32;
    match settings.colour_by {
        ColourBy::Speed => {
            let mut s: Vec<f32> = fluid.velocity.iter().map(|v| v.length()).collect();
            let max = if n == 0 {
                1.0
            } else {
                let k = (n - 1) * 99 / 100;
                let mut t = s.clone();
                *t.select_nth_unstable_by(k, f32::total_cmp).1
            }
            .max(0.05);
            out.extend(
                s.drain(..)
                    .map(|v| ((v / max).clamp(0.0, 1.0) * last) as u8),
            );
        }
        ColourBy::Density => out.extend(
            fluid
                .density
                .iter()
                .map(|r| (((r / params.rest_density - 0.9) / 0.2).clamp(0.0, 1.0) * last) as u8),
        ),
        ColourBy::Owner => {
            let Some(src) = source.filter(|s| !s.0.position.is_empty()) else {
                out.resize(n, 0);
                return;
            };
            let cell = params.support_radius.max(1e-4) * 4.0;
            let grid = NeighbourGrid::over(&src.0.position, cell);
            for p in &fluid.position {
                let mut best = (f32::INFINITY, 0u32);
                grid.for_each_candidate(*p, |i| {
                    let d = (src.0.position[i as usize] - *p).length_squared();
                    if d < best.0 {
                        best = (d, i);
                    }
                });
                out.push((best.1.wrapping_mul(2_654_435_761) >> 28) as u8 % BINS as u8);
            }
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn sync_dots(
    mut commands: Commands,
    settings: Res<ViewerSettings>,
    palette: Res<Palette>,
    params: Option<Res<FluidParams>>,
    fluid: Option<Res<FluidParticles>>,
    source: Option<Res<SourceControlParticles>>,
    target: Option<Res<TargetControlParticles>>,
    morph: Option<Res<crate::control::state::MorphState>>,
    mut dots: Query<(
        Entity,
        &Dot,
        &mut Transform,
        &mut MeshMaterial3d<StandardMaterial>,
        &mut Visibility,
    )>,
    mut bins: Local<Vec<u8>>,
) {
    let (Some(params), Some(fluid)) = (params, fluid) else {
        return;
    };
    let spacing = params.spacing;
    let cp = morph.map_or(spacing, |m| m.params.source_spacing);
    fluid_bins(&settings, &fluid, &params, source.as_deref(), &mut bins);
    let empty: Vec<Vec3> = Vec::new();
    let src = source.as_ref().map_or(&empty, |s| &s.0.position);
    let tgt = target.as_ref().map_or(&empty, |t| &t.0.position);
    let (mut have_f, mut have_s, mut have_t) = (0usize, 0usize, 0usize);
    for (e, dot, mut tr, mut mat, mut vis) in &mut dots {
        let (pos, shown, m, size) = match *dot {
            Dot::Fluid(i) => {
                have_f = have_f.max(i + 1);
                let pal = if settings.colour_by == ColourBy::Owner {
                    &palette.owner
                } else {
                    &palette.fluid
                };
                (
                    fluid.position.get(i),
                    settings.show_fluid,
                    bins.get(i).map(|b| pal[*b as usize].clone()),
                    spacing,
                )
            }
            Dot::Source(i) => {
                have_s = have_s.max(i + 1);
                (
                    src.get(i),
                    settings.show_source,
                    Some(palette.source.clone()),
                    0.5 * cp,
                )
            }
            Dot::Target(i) => {
                have_t = have_t.max(i + 1);
                (
                    tgt.get(i),
                    settings.show_target,
                    Some(palette.target.clone()),
                    0.5 * cp,
                )
            }
        };
        match pos {
            None => commands.entity(e).despawn(),
            Some(p) => {
                tr.translation = *p;
                tr.scale = Vec3::splat(size);
                let want = if shown {
                    Visibility::Inherited
                } else {
                    Visibility::Hidden
                };
                vis.set_if_neq(want);
                if let Some(m) = m
                    && mat.0 != m
                {
                    mat.0 = m;
                }
            }
        }
    }
    let spawn =
        |commands: &mut Commands, dot: Dot, p: Vec3, size: f32, m: Handle<StandardMaterial>| {
            commands.spawn((
                dot,
                Mesh3d(palette.sphere.clone()),
                MeshMaterial3d(m),
                Transform::from_translation(p).with_scale(Vec3::splat(size)),
                Visibility::Hidden,
            ));
        };
    for i in have_f..fluid.len() {
        spawn(
            &mut commands,
            Dot::Fluid(i),
            fluid.position[i],
            spacing,
            palette.fluid[0].clone(),
        );
    }
    for (i, p) in src.iter().enumerate().skip(have_s) {
        spawn(
            &mut commands,
            Dot::Source(i),
            *p,
            0.5 * cp,
            palette.source.clone(),
        );
    }
    for (i, p) in tgt.iter().enumerate().skip(have_t) {
        spawn(
            &mut commands,
            Dot::Target(i),
            *p,
            0.5 * cp,
            palette.target.clone(),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_view_box_holds_the_fluid_every_target_and_the_obstacles() {
        let fluid = [Vec3::ZERO, Vec3::new(0.1, 0.2, 0.0), Vec3::NAN];
        let targets = vec![
            vec![Vec3::new(0.5, 0.0, -0.1)],
            vec![Vec3::new(0.0, -0.3, 0.0)],
        ];
        assert_eq!(
            view_box(&fluid, &targets, &[]),
            Some((Vec3::new(0.0, -0.3, -0.1), Vec3::new(0.5, 0.2, 0.0)))
        );
        assert_eq!(
            view_box(&fluid, &targets, &[Vec3::new(0.0, 0.0, 0.7)]),
            Some((Vec3::new(0.0, -0.3, -0.1), Vec3::new(0.5, 0.2, 0.7)))
        );
        assert_eq!(view_box(&[], &[], &[]), None);
        assert_eq!(view_box(&[Vec3::NAN], &[], &[]), None);
    }
}
