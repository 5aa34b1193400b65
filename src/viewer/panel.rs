//! The bevy_egui side panel: run controls, the scene file (load / save), view options, the
//! scene's parameters grouped like the scene file with the paper's symbols, edited live,
//! and plots of the last steps.

use super::{ColourBy, PointerOverPanel, ViewerSettings};
use crate::control::spec::{Preset, SpringReach, Term};
use crate::control::state::MorphState;
use crate::control::transfer::TransferSpec;
use crate::messages::MorphTo;
use crate::morph::mover::MoverSpec;
use crate::scene::{FluidScene, Quality, SimulationLimits, SolverSpec, ViscositySpec};
use crate::setup::{FluidParams, SimulationClock, SimulationResources, StepStats};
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
        app.init_resource::<PanelState>()
            .add_systems(Startup, spawn_ui_camera)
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

/// Text fields of the panel.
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

#[allow(clippy::too_many_arguments)]
fn panel(
    mut contexts: EguiContexts,
    mut commands: Commands,
    mut settings: ResMut<ViewerSettings>,
    mut over: ResMut<PointerOverPanel>,
    mut width: ResMut<super::PanelWidth>,
    mut ui_state: ResMut<PanelState>,
    history: Res<ViewerHistory>,
    params: Option<ResMut<FluidParams>>,
    clock: Option<ResMut<SimulationClock>>,
    state: Option<ResMut<MorphState>>,
    limits: Option<Res<SimulationLimits>>,
    mut morph_to: MessageWriter<MorphTo>,
) -> Result {
    let ctx = contexts.ctx_mut()?;
    let mut reset: Option<FluidScene> = None;
    let mut step_once = false;
    let mut watch: Option<String> = None;
    let mut unwatch = false;
    let mut params = params;
    let mut clock = clock;
    let mut state = state;
    let mut root = egui::Ui::new(
        ctx.clone(),
        "fluid_morph_viewport".into(),
        egui::UiBuilder::new()
            .layer_id(egui::LayerId::background())
            .max_rect(ctx.viewport_rect()),
    );
    let shown = egui::Panel::left("fluid_morph")
        .default_size(300.0)
        .show(&mut root, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| {
                ui.heading("bevy_fluid_morph");
                // Run controls.
                ui.horizontal(|ui| {
                    if let Some(c) = clock.as_deref_mut() {
                        if ui.button(if c.paused { "Play" } else { "Pause" }).clicked() {
                            c.paused = !c.paused;
                        }
                        if ui.button("Step").clicked() {
                            step_once = true;
                        }
                    }
                    if let Some(p) = params.as_deref()
                        && ui.button("Reset").clicked()
                    {
                        reset = Some(p.scene.clone());
                    }
                    if let (Some(p), Some(st)) = (params.as_deref(), state.as_deref())
                        && ui.button("Morph to next").clicked()
                    {
                        // The next target of the scene's list, wrapping around.
                        if let Some(c) = &p.scene.control {
                            let next = (st.current + 1) % c.targets.len();
                            let shape = c.targets[next].clone();
                            let mesh = p.scene.meshes.of(&shape).cloned().map(std::sync::Arc::new);
                            morph_to.write(MorphTo { shape, mesh });
                        }
                    }
                });
                if let Some(c) = clock.as_deref() {
                    ui.label(format!(
                        "t = {:.3} s, {} steps, dt = {:.2e} s",
                        c.time, c.steps, c.dt
                    ));
                }
                if let Some(st) = state.as_deref() {
                    ui.label(format!(
                        "morph to target {}: progress {:.3}, omega {:.2} / theta {:.2}",
                        st.current, st.progress, st.weights.0, st.weights.1
                    ));
                }
                ui.separator();
                ui.collapsing("Scene file", |ui| {
                    ui.text_edit_singleline(&mut ui_state.path);
                    ui.horizontal(|ui| {
                        if ui.button("Load").clicked() {
                            let lim = limits.as_deref().copied().unwrap_or_default();
                            // Checked first, so a bad file gives its error here.
                            match FluidScene::load(&ui_state.path, &lim) {
                                Ok(s) => {
                                    let inside = ui_state.asset_root.as_ref().and_then(|root| {
                                        let abs = std::fs::canonicalize(&ui_state.path).ok()?;
                                        let rel = abs.strip_prefix(root).ok()?;
                                        Some(rel.to_string_lossy().replace('\\', "/"))
                                    });
                                    match inside {
                                        Some(rel) => {
                                            watch = Some(rel);
                                            ui_state.status =
                                                format!("loaded {} (watched)", ui_state.path);
                                        }
                                        None => {
                                            unwatch = true;
                                            reset = Some(s);
                                            ui_state.status = format!(
                                                "loaded {} (outside the asset root: not watched)",
                                                ui_state.path
                                            );
                                        }
                                    }
                                }
                                Err(e) => ui_state.status = e.to_string(),
                            }
                        }
                        if let Some(p) = params.as_deref()
                            && ui.button("Save").clicked()
                        {
                            ui_state.status = match ron::ser::to_string_pretty(
                                &p.scene,
                                ron::ser::PrettyConfig::default(),
                            ) {
                                Ok(text) => match std::fs::write(&ui_state.path, text) {
                                    Ok(()) => format!("saved {}", ui_state.path),
                                    Err(e) => format!("{}: {e}", ui_state.path),
                                },
                                Err(e) => e.to_string(),
                            };
                        }
                    });
                    if !ui_state.status.is_empty() {
                        ui.label(&ui_state.status);
                    }
                });
                ui.collapsing("View", |ui| {
                    egui::ComboBox::from_label("colour by")
                        .selected_text(format!("{:?}", settings.colour_by))
                        .show_ui(ui, |ui| {
                            for c in [ColourBy::Speed, ColourBy::Density, ColourBy::Owner] {
                                ui.selectable_value(&mut settings.colour_by, c, format!("{c:?}"));
                            }
                        });
                    ui.checkbox(&mut settings.show_fluid, "fluid particles");
                    ui.checkbox(&mut settings.show_source, "source control particles");
                    ui.checkbox(&mut settings.show_target, "target control particles");
                });
                if let Some(p) = params.as_deref_mut() {
                    ui.collapsing("Solver, viscosity, gravity, time (live)", |ui| {
                        let mut quality = None;
                        match &mut p.scene.solver {
                            SolverSpec::Dfsph {
                                max_density_error,
                                max_divergence_error,
                                max_iterations,
                                ..
                            } => {
                                ui.horizontal(|ui| {
                                    ui.label("DFSPH, quality:")
                                        .on_hover_text("the measured settings of the trade-off study: solver tolerances and CFL factor");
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
                                ui.add(
                                    egui::Slider::new(max_iterations, 1..=1000)
                                        .text("max iterations"),
                                );
                            }
                            SolverSpec::Wcsph { .. } => {
                                ui.label("WCSPH (stiffness: Reset to apply)");
                            }
                        }
                        if let Some(q) = quality {
                            p.scene.apply_quality(q);
                        }
                        // Viscosity and gravity are read every step too.
                        match &mut p.scene.viscosity {
                            ViscositySpec::Xsph { strength } => {
                                ui.add(
                                    egui::Slider::new(strength, 0.0..=1.0).text("XSPH strength"),
                                );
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
                        let mut g = p.gravity.y;
                        if ui
                            .add(egui::Slider::new(&mut g, -20.0..=20.0).text("gravity y (m/s^2)"))
                            .changed()
                        {
                            p.gravity.y = g;
                            p.scene.gravity.y = g;
                        }
                        let t = &mut p.scene.time;
                        ui.add(egui::Slider::new(&mut t.cfl, 0.05..=1.0).text("CFL factor"));
                        slider(ui, &mut t.dt_min, 1e-7..=1e-2, "dt_min (s)");
                        slider(ui, &mut t.dt_max, 1e-5..=0.1, "dt_max (s)");
                    });
                }
                if let (Some(p), Some(st)) = (params.as_deref_mut(), state.as_deref_mut())
                    && let Some(spec) = p.scene.control.as_mut()
                {
                    ui.collapsing("Control (live; symbols of Feng & Liu 2018)", |ui| {
                        let mut changed = false;
                        let before = spec.preset;
                        egui::ComboBox::from_label("preset")
                            .selected_text(format!("{:?}", spec.preset))
                            .show_ui(ui, |ui| {
                                for p in [
                                    Preset::FengLiu2018,
                                    Preset::Thuerey2009,
                                    Preset::MadillMould2013,
                                ] {
                                    ui.selectable_value(&mut spec.preset, p, format!("{p:?}"));
                                }
                            });
                        if spec.preset != before {
                            changed = true;
                        }
                        let r = spec.resolve();
                        if let Some(mut a) = r.attraction
                            && slider(ui, &mut a.weight, 0.01..=1000.0, "w_a attraction (m/s^2)")
                        {
                            spec.attraction = Some(Term::On(a));
                            changed = true;
                        }
                        if let Some(mut wv) = r.velocity_correction
                            && slider(ui, &mut wv, 0.01..=100.0, "w_v velocity correction (1/s)")
                        {
                            spec.velocity_correction = Some(Term::On(wv));
                            changed = true;
                        }
                        let mut zeta = r.coarse_scale;
                        if slider(ui, &mut zeta, 0.01..=10.0, "zeta coarse scale") {
                            spec.coarse_scale = Some(zeta);
                            changed = true;
                        }
                        if let Some(mut s) = r.spring {
                            let a =
                                slider(ui, &mut s.strength, 0.01..=1000.0, "psi spring (m/s^2)");
                            let b = slider(ui, &mut s.gamma, 0.1..=50.0, "gamma");
                            let c = slider(ui, &mut s.delta, 1.0..=1e5, "delta (1/m)");
                            let mut reach = s.reach;
                            egui::ComboBox::from_label("spring reach")
                                .selected_text(format!("{reach:?}"))
                                .show_ui(ui, |ui| {
                                    for x in [SpringReach::MorphFluid, SpringReach::Local] {
                                        ui.selectable_value(&mut reach, x, format!("{x:?}"));
                                    }
                                });
                            let d = reach != s.reach;
                            s.reach = reach;
                            if a || b || c || d {
                                spec.spring = Some(Term::On(s));
                                changed = true;
                            }
                        }
                        if let Some(mut eta) = r.velocity_constraint
                            && slider(ui, &mut eta, 0.01..=100.0, "eta velocity constraint (1/s)")
                        {
                            spec.velocity_constraint = Some(Term::On(eta));
                            changed = true;
                        }
                        let mut hold = r.gravity_hold.is_some();
                        let mut k = r.gravity_hold.unwrap_or(1.0);
                        let a = ui
                            .checkbox(&mut hold, "gravity hold (not in the paper)")
                            .changed();
                        let b = hold
                            && ui
                                .add(egui::Slider::new(&mut k, 0.0..=2.0).text("hold k (share of g)"))
                                .changed();
                        if a || b {
                            spec.gravity_hold = Some(if hold { Term::On(k) } else { Term::Off });
                            changed = true;
                        }
                        let mut release = r.release_after.is_some();
                        let mut after = r.release_after.unwrap_or(1.0);
                        let a = ui
                            .checkbox(&mut release, "let go after the last target")
                            .changed();
                        let b = release
                            && ui
                                .add(egui::Slider::new(&mut after, 0.0..=10.0).text("release after (s)"))
                                .changed();
                        if a || b {
                            spec.release_after = release.then_some(after);
                            changed = true;
                        }
                        match r.mover {
                            MoverSpec::Geometric {
                                mut time_constant,
                                mut match_distance,
                            } => {
                                let a = slider(
                                    ui,
                                    &mut time_constant,
                                    0.01..=20.0,
                                    "TS as time constant tau (s)",
                                );
                                let b = slider(
                                    ui,
                                    &mut match_distance,
                                    1e-5..=0.1,
                                    "eps match distance (m)",
                                );
                                if a || b {
                                    spec.mover = Some(MoverSpec::Geometric {
                                        time_constant,
                                        match_distance,
                                    });
                                    changed = true;
                                }
                            }
                            MoverSpec::ConstantSpeed { mut duration } => {
                                if slider(
                                    ui,
                                    &mut duration,
                                    0.01..=60.0,
                                    "constant-speed duration (s)",
                                ) {
                                    spec.mover = Some(MoverSpec::ConstantSpeed { duration });
                                    changed = true;
                                }
                            }
                        }
                        let mut tr = r.transfer;
                        egui::ComboBox::from_label("omega / theta transfer")
                            .selected_text(format!("{tr:?}"))
                            .show_ui(ui, |ui| {
                                for t in [
                                    TransferSpec::Progress,
                                    TransferSpec::Linear { duration: 2.0 },
                                    TransferSpec::Smoothstep { duration: 2.0 },
                                    TransferSpec::Off,
                                ] {
                                    ui.selectable_value(&mut tr, t, format!("{t:?}"));
                                }
                            });
                        if tr != r.transfer {
                            spec.transfer = Some(tr);
                            changed = true;
                        }
                        if changed {
                            // Matching is kept: only per-step parameters change.
                            let matching = st.params.matching;
                            st.params = spec.resolve();
                            st.params.matching = matching;
                        }
                    });
                }
                ui.separator();
                sparkline(ui, "steps/s", &history.steps_per_second);
                sparkline(ui, "density error (%)", &history.density_error);
                if !history.fill_ratio.is_empty() {
                    sparkline(ui, "fill ratio", &history.fill_ratio);
                    sparkline(ui, "leaked particles", &history.leaked);
                }
            });
        });
    width.0 = shown.response.rect.width();
    over.0 = ctx.is_pointer_over_egui() || ctx.egui_wants_pointer_input();
    if let Some(rel) = watch {
        commands.queue(move |w: &mut World| {
            let handle = w.resource::<AssetServer>().load(rel);
            w.insert_resource(crate::ActiveFluidScene(handle));
        });
    }
    if unwatch {
        commands.remove_resource::<crate::ActiveFluidScene>();
    }
    if step_once {
        commands.queue(|w: &mut World| w.run_schedule(crate::FluidStep));
    }
    if let Some(scene) = reset {
        let lim = limits.as_deref().copied().unwrap_or_default();
        match SimulationResources::from_scene(&scene, &lim) {
            Ok(res) => {
                commands.queue(move |w: &mut World| res.insert_into(w));
                ui_state.status = format!("reset: {}", scene.name);
            }
            Err(e) => ui_state.status = e.to_string(),
        }
    }
    Ok(())
}
