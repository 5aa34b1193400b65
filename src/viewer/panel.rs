//! The bevy_egui side panel: run controls, the scene file (load / save), view options, the
//! scene's parameters grouped like the scene file with the paper's symbols, edited live,
//! and plots of the last steps.

use super::requests::{PanelState, ViewerRequest};
use super::{ColourBy, PointerOverPanel, ViewerSettings};
use crate::control::spec::{ControlParams, ControlSpec, Preset, SpringReach};
use crate::control::state::MorphState;
use crate::control::transfer::TransferSpec;
use crate::messages::MorphTo;
use crate::morph::mover::MoverSpec;
use crate::resources::{FluidSettings, SimulationClock, SimulationScene, StepStats};
use crate::scene::{Quality, SolverSpec, ViscositySpec};
use bevy::ecs::system::SystemParam;
use bevy::prelude::*;
use bevy_egui::{EguiContexts, EguiPrimaryContextPass, egui};
use std::collections::VecDeque;

/// Adds the panel (added by [`super::FluidViewerPlugin`] when `EguiPlugin` is present).
pub struct PanelPlugin;

impl Plugin for PanelPlugin {
    fn build(&self, app: &mut App) {
        // The panel gets a camera of its own, drawn over the whole window, so the 3D
        // camera's viewport can leave the panel's strip out.
        if let Some(mut g) = app
            .world_mut()
            .get_resource_mut::<bevy_egui::EguiGlobalSettings>()
        {
            g.auto_create_primary_context = false;
        }
        app.add_systems(Startup, spawn_ui_camera)
            .add_systems(Update, record_history)
            .add_systems(EguiPrimaryContextPass, panel);
    }
}

fn spawn_ui_camera(mut commands: Commands) {
    use bevy::camera::{CameraOutputMode, visibility::RenderLayers};
    use bevy::render::render_resource::BlendState;
    commands.spawn((
        bevy_egui::PrimaryEguiContext,
        Camera2d,
        RenderLayers::none(),
        Camera {
            order: 1,
            output_mode: CameraOutputMode::Write {
                blend_state: Some(BlendState::ALPHA_BLENDING),
                clear_color: ClearColorConfig::None,
            },
            clear_color: ClearColorConfig::Custom(Color::NONE),
            ..default()
        },
    ));
}

/// Samples shown in the plots (one per rendered frame).
const HISTORY: usize = 300;

/// The last 300 samples (one per rendered frame) of what the panel plots.
#[derive(Resource, Debug, Default, Clone)]
pub struct ViewerHistory {
    /// Fluid steps per wall-clock second.
    pub steps_per_second: VecDeque<f32>,
    /// Average density error (%).
    pub density_error: VecDeque<f32>,
    /// Fill ratio of the current target (sampled at most 4 times a second).
    pub fill_ratio: VecDeque<f32>,
    /// Leaked particles.
    pub leaked: VecDeque<f32>,
    last: Option<(u64, f64)>,
    /// Wall time of the last morph measurement (it costs a pass over the fluid).
    last_measured: f64,
}

fn push(q: &mut VecDeque<f32>, v: f32) {
    if q.len() == HISTORY {
        q.pop_front();
    }
    q.push_back(v);
}

fn record_history(world: &mut World) {
    let Some(clock) = world.get_resource::<SimulationClock>() else {
        return;
    };
    let steps = clock.steps;
    let now = world
        .get_resource::<Time<Real>>()
        .map_or(0.0, |t| t.elapsed_secs_f64());
    let err = world
        .get_resource::<StepStats>()
        .map_or(0.0, |s| s.density_error_avg);
    // Fill ratio, leaks and Chamfer cost a pass over fluid and targets: at most 4 per s.
    let due = now - world.resource::<ViewerHistory>().last_measured >= 0.25;
    let morph = if due && world.contains_resource::<MorphState>() && steps > 0 {
        crate::run::measure(world)
    } else {
        None
    };
    let mut h = world.resource_mut::<ViewerHistory>();
    if let Some((s0, t0)) = h.last
        && now > t0
    {
        let rate = steps.saturating_sub(s0) as f64 / (now - t0);
        push(&mut h.steps_per_second, rate as f32);
    }
    h.last = Some((steps, now));
    push(&mut h.density_error, err);
    if let Some(m) = morph {
        h.last_measured = now;
        push(&mut h.fill_ratio, m.fill_ratio);
        push(&mut h.leaked, m.leaked as f32);
    }
}

fn sparkline(ui: &mut egui::Ui, label: &str, data: &VecDeque<f32>) {
    let last = data.back().copied().unwrap_or(0.0);
    ui.label(format!("{label}: {last:.3}"));
    let (rect, _) =
        ui.allocate_exact_size(egui::vec2(ui.available_width(), 40.0), egui::Sense::hover());
    let painter = ui.painter_at(rect);
    painter.rect_filled(rect, 2.0, egui::Color32::from_gray(30));
    if data.len() < 2 {
        return;
    }
    let (lo, hi) = data
        .iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), v| {
            (a.min(*v), b.max(*v))
        });
    let span = (hi - lo).max(1e-6);
    let pts: Vec<egui::Pos2> = data
        .iter()
        .enumerate()
        .map(|(i, v)| {
            egui::pos2(
                rect.left() + rect.width() * i as f32 / (HISTORY - 1) as f32,
                rect.bottom() - rect.height() * (v - lo) / span,
            )
        })
        .collect();
    painter.add(egui::Shape::line(
        pts,
        egui::Stroke::new(1.5, egui::Color32::LIGHT_BLUE),
    ));
}

fn slider(
    ui: &mut egui::Ui,
    v: &mut f32,
    range: std::ops::RangeInclusive<f32>,
    label: &str,
) -> bool {
    ui.add(egui::Slider::new(v, range).logarithmic(true).text(label))
        .changed()
}

/// The panel's own resources.
#[derive(SystemParam)]
struct PanelUi<'w> {
    view: ResMut<'w, ViewerSettings>,
    over: ResMut<'w, PointerOverPanel>,
    width: ResMut<'w, super::PanelWidth>,
    state: ResMut<'w, PanelState>,
    history: Res<'w, ViewerHistory>,
    surface: ResMut<'w, crate::systems::surface::FluidSurface>,
    owns_surface: Res<'w, super::ViewerOwnsSurface>,
}

/// What the panel shows of the simulation (read only: changes go out as requests).
#[derive(SystemParam)]
struct SimView<'w> {
    clock: Option<Res<'w, SimulationClock>>,
    settings: Option<Res<'w, FluidSettings>>,
    scene: Option<Res<'w, SimulationScene>>,
    morph: Option<Res<'w, MorphState>>,
    /// Where the plugin times the stages (`fluid-morph-viewer --timings`).
    timings: Option<Res<'w, crate::systems::timings::StageTimings>>,
}

fn panel(
    mut contexts: EguiContexts,
    mut ui_res: PanelUi,
    sim: SimView,
    mut requests: MessageWriter<ViewerRequest>,
    mut morph_to: MessageWriter<MorphTo>,
) -> Result {
    let ctx = contexts.ctx_mut()?;
    let mut out = Vec::new();
    let mut root = egui::Ui::new(
        ctx.clone(),
        "fluid_morph_viewport".into(),
        egui::UiBuilder::new()
            .layer_id(egui::LayerId::background())
            .max_rect(ctx.viewport_rect()),
    );
    let PanelUi {
        view,
        over,
        width,
        state,
        history,
        surface,
        owns_surface,
    } = &mut ui_res;
    let shown = egui::Panel::left("fluid_morph")
        .default_size(300.0)
        .show(&mut root, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| {
                ui.heading("bevy_fluid_morph");
                run_controls(ui, &sim, &mut out, &mut morph_to);
                ui.separator();
                ui.collapsing("Scene file", |ui| scene_file(ui, state, &sim, &mut out));
                ui.collapsing("View", |ui| {
                    view_options(ui, view, owns_surface.0.then_some(&mut **surface))
                });
                if let Some(s) = sim.settings.as_deref() {
                    let mut edited = s.clone();
                    ui.collapsing("Solver, viscosity, gravity, time (live)", |ui| {
                        fluid_settings(ui, &mut edited);
                    });
                    if edited != *s {
                        out.push(ViewerRequest::Fluid(edited));
                    }
                }
                if let (Some(scene), Some(st)) = (sim.scene.as_deref(), sim.morph.as_deref())
                    && let Some(spec) = &scene.0.control
                {
                    let mut edited = st.params.clone();
                    ui.collapsing("Control (live; symbols of Feng & Liu 2018)", |ui| {
                        control_settings(ui, spec, &mut edited);
                    });
                    if edited != st.params {
                        out.push(ViewerRequest::Control(Box::new(edited)));
                    }
                }
                ui.separator();
                plots(ui, history);
                if let Some(t) = sim.timings.as_deref() {
                    stage_times(ui, t);
                }
            });
        });
    width.0 = shown.response.rect.width();
    over.0 = ctx.is_pointer_over_egui() || ctx.egui_wants_pointer_input();
    requests.write_batch(out);
    Ok(())
}

/// Play / Pause, Step, Reset, Morph to next, and the clock and morph progress.
fn run_controls(
    ui: &mut egui::Ui,
    sim: &SimView,
    out: &mut Vec<ViewerRequest>,
    morph_to: &mut MessageWriter<MorphTo>,
) {
    ui.horizontal(|ui| {
        if let Some(c) = sim.clock.as_deref() {
            if ui.button(if c.paused { "Play" } else { "Pause" }).clicked() {
                out.push(ViewerRequest::TogglePause);
            }
            if ui.button("Step").clicked() {
                out.push(ViewerRequest::Step);
            }
        }
        if sim.scene.is_some() && ui.button("Reset").clicked() {
            out.push(ViewerRequest::Reset);
        }
        if let (Some(scene), Some(st)) = (sim.scene.as_deref(), sim.morph.as_deref())
            && let Some(c) = &scene.0.control
            && ui.button("Morph to next").clicked()
        {
            // The next target of the scene's list, wrapping around.
            let next = (st.current + 1) % c.targets.len();
            let shape = c.targets[next].clone();
            let mesh = scene.0.meshes.of(&shape).cloned().map(std::sync::Arc::new);
            morph_to.write(MorphTo { shape, mesh });
        }
    });
    if let Some(c) = sim.clock.as_deref() {
        ui.label(format!(
            "t = {:.3} s, {} steps, dt = {:.2e} s",
            c.time, c.steps, c.dt
        ));
    }
    if let Some(st) = sim.morph.as_deref() {
        ui.label(format!(
            "morph to target {}: progress {:.3}, omega {:.2} / theta {:.2}",
            st.current, st.progress, st.weights.0, st.weights.1
        ));
    }
}

/// The scene path with Load and Save, and the last outcome.
fn scene_file(
    ui: &mut egui::Ui,
    state: &mut PanelState,
    sim: &SimView,
    out: &mut Vec<ViewerRequest>,
) {
    ui.text_edit_singleline(&mut state.path);
    ui.horizontal(|ui| {
        if ui.button("Load").clicked() {
            out.push(ViewerRequest::Load(state.path.clone()));
        }
        if sim.scene.is_some() && ui.button("Save").clicked() {
            out.push(ViewerRequest::Save(state.path.clone()));
        }
    });
    if !state.status.is_empty() {
        ui.label(&state.status);
    }
}

/// Colouring and what is drawn; the water surface's cadence, cell size and cost.
fn view_options(
    ui: &mut egui::Ui,
    view: &mut ViewerSettings,
    surface: Option<&mut crate::systems::surface::FluidSurface>,
) {
    egui::ComboBox::from_label("colour by")
        .selected_text(format!("{:?}", view.colour_by))
        .show_ui(ui, |ui| {
            for c in [ColourBy::Speed, ColourBy::Density, ColourBy::Owner] {
                ui.selectable_value(&mut view.colour_by, c, format!("{c:?}"));
            }
        });
    ui.checkbox(&mut view.show_fluid, "fluid particles");
    let Some(surface) = surface else {
        ui.label("water surface: drawn by the app (FluidSurfacePlugin)");
        return view_particles(ui, view);
    };
    ui.checkbox(&mut view.show_surface, "water surface")
        .on_hover_text("splashsurf_lib, rebuilt in the background every N frames");
    if view.show_surface {
        let mut every = surface.every_frames;
        ui.add(egui::Slider::new(&mut every, 1..=30).text("rebuild every N frames"));
        if every != surface.every_frames {
            surface.every_frames = every;
        }
        let mut cube = surface.settings.cube_size;
        ui.add(
            egui::Slider::new(&mut cube, 0.4..=2.0)
                .text("cell size (spacings)")
                .step_by(0.05),
        );
        if cube != surface.settings.cube_size {
            surface.settings.cube_size = cube;
        }
        match &surface.error {
            Some(e) => ui.label(format!("surface stopped: {e}")),
            None => ui.label(format!(
                "{} triangles, last rebuild {:.0} ms",
                surface.triangles, surface.last_ms
            )),
        };
    }
    view_particles(ui, view);
}

fn view_particles(ui: &mut egui::Ui, view: &mut ViewerSettings) {
    ui.checkbox(&mut view.show_source, "source control particles");
    ui.checkbox(&mut view.show_target, "target control particles");
    ui.checkbox(&mut view.show_obstacles, "obstacles");
}

/// The solver's tolerances (or the quality presets), viscosity, wall friction, gravity and
/// time step.
fn fluid_settings(ui: &mut egui::Ui, s: &mut FluidSettings) {
    let mut quality = None;
    match &mut s.solver {
        SolverSpec::Dfsph {
            max_density_error,
            max_divergence_error,
            max_iterations,
            ..
        } => {
            ui.horizontal(|ui| {
                ui.label("DFSPH, quality:").on_hover_text(
                    "the measured settings of the trade-off study: solver tolerances and CFL factor",
                );
                for q in Quality::ALL {
                    if ui.button(format!("{q:?}")).clicked() {
                        quality = Some(q);
                    }
                }
            });
            slider(ui, max_density_error, 0.001..=5.0, "max density error (%)");
            slider(
                ui,
                max_divergence_error,
                0.001..=50.0,
                "max divergence error (%/s)",
            );
            ui.add(egui::Slider::new(max_iterations, 1..=1000).text("max iterations"));
        }
        SolverSpec::Wcsph { .. } => {
            ui.label("WCSPH (stiffness: Reset to apply)");
        }
    }
    if let Some(q) = quality {
        s.solver = q.solver();
        s.cfl = q.cfl();
    }
    match &mut s.viscosity {
        ViscositySpec::Xsph { strength } => {
            ui.add(egui::Slider::new(strength, 0.0..=1.0).text("XSPH strength"));
        }
        ViscositySpec::Laminar {
            kinematic_viscosity,
        } => {
            slider(
                ui,
                kinematic_viscosity,
                1e-7..=1.0,
                "nu kinematic viscosity (m^2/s)",
            );
        }
        ViscositySpec::None => {
            ui.label("no viscosity");
        }
    }
    ui.add(
        egui::Slider::new(&mut s.wall_friction, 0.0..=1e-2)
            .logarithmic(true)
            .smallest_positive(1e-7)
            .text("wall friction (m^2/s)"),
    )
    .on_hover_text("kinematic viscosity against the walls; 0 = free slip");
    ui.add(egui::Slider::new(&mut s.gravity.y, -20.0..=20.0).text("gravity y (m/s^2)"));
    ui.add(egui::Slider::new(&mut s.cfl, 0.05..=1.0).text("CFL factor"));
    slider(ui, &mut s.dt_min, 1e-7..=1e-2, "dt_min (s)");
    slider(ui, &mut s.dt_max, 1e-5..=0.1, "dt_max (s)");
}

/// The control parameters in force, with the paper's symbols; a preset change starts
/// from the preset's defaults for this scene's control.
fn control_settings(ui: &mut egui::Ui, spec: &ControlSpec, p: &mut ControlParams) {
    let mut preset = p.preset;
    egui::ComboBox::from_label("preset")
        .selected_text(format!("{preset:?}"))
        .show_ui(ui, |ui| {
            for x in [
                Preset::FengLiu2018,
                Preset::Thuerey2009,
                Preset::MadillMould2013,
            ] {
                ui.selectable_value(&mut preset, x, format!("{x:?}"));
            }
        });
    if preset != p.preset {
        *p = ControlSpec {
            preset,
            ..spec.clone()
        }
        .resolve();
    }
    if let Some(a) = p.attraction.as_mut() {
        slider(ui, &mut a.weight, 0.01..=1000.0, "w_a attraction (m/s^2)");
    }
    if let Some(wv) = p.velocity_correction.as_mut() {
        slider(ui, wv, 0.01..=100.0, "w_v velocity correction (1/s)");
    }
    slider(ui, &mut p.coarse_scale, 0.01..=10.0, "zeta coarse scale");
    if let Some(s) = p.spring.as_mut() {
        slider(ui, &mut s.strength, 0.01..=1000.0, "psi spring (m/s^2)");
        slider(ui, &mut s.gamma, 0.1..=50.0, "gamma");
        slider(ui, &mut s.delta, 1.0..=1e5, "delta (1/m)");
        egui::ComboBox::from_label("spring reach")
            .selected_text(format!("{:?}", s.reach))
            .show_ui(ui, |ui| {
                for x in [SpringReach::MorphFluid, SpringReach::Local] {
                    ui.selectable_value(&mut s.reach, x, format!("{x:?}"));
                }
            });
    }
    if let Some(eta) = p.velocity_constraint.as_mut() {
        slider(ui, eta, 0.01..=100.0, "eta velocity constraint (1/s)");
    }
    let mut hold = p.gravity_hold.is_some();
    let mut k = p.gravity_hold.unwrap_or(1.0);
    ui.checkbox(&mut hold, "gravity hold (not in the paper)");
    if hold {
        ui.add(egui::Slider::new(&mut k, 0.0..=2.0).text("hold k (share of g)"));
    }
    p.gravity_hold = hold.then_some(k);
    let mut release = p.release_after.is_some();
    let mut after = p.release_after.unwrap_or(1.0);
    ui.checkbox(&mut release, "let go after the last target");
    if release {
        ui.add(egui::Slider::new(&mut after, 0.0..=10.0).text("release after (s)"));
    }
    p.release_after = release.then_some(after);
    match &mut p.mover {
        MoverSpec::Geometric {
            time_constant,
            match_distance,
            ease_in,
        } => {
            slider(
                ui,
                time_constant,
                0.01..=20.0,
                "TS as time constant tau (s)",
            );
            slider(ui, match_distance, 1e-5..=0.1, "eps match distance (m)");
            slider(ui, ease_in, 0.0..=2.0, "ease-in (s, not in the paper)");
        }
        MoverSpec::ConstantSpeed { duration } => {
            slider(ui, duration, 0.01..=60.0, "constant-speed duration (s)");
        }
    }
    egui::ComboBox::from_label("omega / theta transfer")
        .selected_text(format!("{:?}", p.transfer))
        .show_ui(ui, |ui| {
            for t in [
                TransferSpec::Progress,
                TransferSpec::Linear { duration: 2.0 },
                TransferSpec::Smoothstep { duration: 2.0 },
                TransferSpec::Off,
            ] {
                ui.selectable_value(&mut p.transfer, t, format!("{t:?}"));
            }
        });
}

/// Each stage's ms a step and share since the timing began.
fn stage_times(ui: &mut egui::Ui, t: &crate::systems::timings::StageTimings) {
    // Open from the start: the user asked for the timings (`--timings`).
    egui::CollapsingHeader::new(format!("Stage times (a step, over {} steps)", t.steps))
        .id_salt("stage_times")
        .default_open(true)
        .show(ui, |ui| {
            for (stage, ms, share) in t.stages() {
                ui.label(format!("{stage:?}: {ms:.2} ms ({share:.0} %)"));
            }
        });
}

/// Plots of the last frames.
fn plots(ui: &mut egui::Ui, history: &ViewerHistory) {
    sparkline(ui, "steps/s", &history.steps_per_second);
    sparkline(ui, "density error (%)", &history.density_error);
    if !history.fill_ratio.is_empty() {
        sparkline(ui, "fill ratio", &history.fill_ratio);
        sparkline(ui, "leaked particles", &history.leaked);
    }
}
