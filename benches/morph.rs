//! Morph benchmarks.
//!
//! `cargo bench --bench morph -- table1`: the paper's Table 1 scenes (Fig. 6, 7, 8 at the
//! paper's particle counts): ms per step, steps/s, simulated seconds per wall second (what
//! a larger time step buys, which a per-step figure hides) and the time split over the stages, with
//! all cores; 5 warm-up steps after 0.1 s of morph, then 10 timed steps, and the mean
//! solver iterations of the timed steps below the table. Scene names
//! after `table1` (e.g. `fig7_transfer`) run only those; `preview`, `balanced` or
//! `accurate` after it runs the scenes at that `quality:` (default: the scenes' own);
//! `runs=N` runs the table N times over (the scenes in turn each time) and then prints each
//! scene's ms a step in the order run with the best and the median, for a VM whose speed
//! swings from minute to minute.
//!
//! `cargo bench --bench morph -- systems fig7_transfer`: the step's systems one by one,
//! timed inside real steps (ms per step), on the named scenes.
//!
//! `cargo bench --bench morph -- iterations`: the DFSPH solves' iterations per step with
//! plain Jacobi updates and with Chebyshev acceleration at several spectral radii
//! (`performance.solver_iteration`), over 1 s of the bundled dam break, resting tank and
//! the quick Fig. 6 / 7 / 8 scenes, with the mean density error and the wall time per
//! step on all cores.
//!
//! `cargo bench --bench morph -- ablation`: the method one term at a time
//! (`validation::ablation::Variant`) on the quick Fig. 7 and Fig. 8 scenes, without and
//! with gravity (`ablation fig8 withgravity` runs one of the four): the morph measures at the
//! end of 2.5 s, the worst leak and the mean detail over 24 frames a second, the peak
//! speed, when the target was reached, the guard's corrections and the wall time; and
//! `out/ablation/detail_vs_chamfer.png`, detail against shape error, one named point per
//! variant.
//!
//! `cargo bench --bench morph -- gravity`: the Table 1 scenes at the paper's sizes
//! (`gravity fig8` runs one), the default preset without and with gravity: the same
//! measures as `ablation` after 2.5 s.
//!
//! `cargo bench --bench morph -- correspondence`: the paper's eq. 4 clusters (two sort
//! orders) against the transport assignment on the Fig. 6 quick scene: mean and largest
//! travel of the source control particles, and the fill ratio and Chamfer distance after
//! 2.5 s.

#[path = "common/cpu.rs"]
mod cpu;
#[path = "common/step.rs"]
mod step;

use bevy::prelude::*;
use bevy_fluid_morph::StageTimings;
use bevy_fluid_morph::morph::correspond::{CorrespondenceSpec, SortOrder};
use bevy_fluid_morph::prelude::*;
use std::time::Instant;

fn scene(name: &str) -> FluidScene {
    let path = format!(
        "{}/scenes/paper/{name}.fluid.ron",
        env!("CARGO_MANIFEST_DIR")
    );
    FluidScene::load(&path, &SimulationLimits::default())
        .unwrap()
        .into_scene()
}

fn app(s: &FluidScene) -> App {
    let sim = SimulationResources::from_scene(s, &SimulationLimits::default()).unwrap();
    bevy_fluid_morph::headless_app(sim)
}

/// Median of `v` (the mean of the two middle values of an even count).
fn median(v: &[f64]) -> f64 {
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

const TABLE1_SCENES: [(&str, f64); 3] = [
    ("fig6_bunny_to_star", 16.235),
    ("fig7_transfer", 20.224),
    ("fig8_constraint", 22.479),
];

/// Table 1 `runs` times over (the three scenes in turn each time, so a loud minute of
/// the VM falls on all of them), then, for more than one run, each scene's ms a step in
/// the order run with the best and the median.
fn table1(only: &[String], quality: Option<Quality>, runs: usize) {
    let stages: Vec<String> = FluidSystems::ALL.iter().map(|s| format!("{s:?}")).collect();
    println!(
        "| scene | fluid | source CPs | target CPs | ms/step | steps/s | sim s / wall s | paper (GTX 745) | {} |",
        stages.join(" | ")
    );
    println!("|---|---|---|---|---|---|---|---|{}", "---|".repeat(6));
    // Each scene run: its name, the paper's rate, its iterations line, its ms a step.
    let mut rows: Vec<(&str, f64, String, Vec<f64>)> = TABLE1_SCENES
        .into_iter()
        .filter(|(name, _)| only.is_empty() || only.iter().any(|o| o == name))
        .map(|(name, paper)| (name, paper, String::new(), Vec::new()))
        .collect();
    for _ in 0..runs {
        for (name, paper, iterations, ms) in &mut rows {
            let (m, line) = table1_row(name, *paper, quality);
            // The iterations are the same bits every run.
            *iterations = line;
            ms.push(m);
        }
    }
    for (_, _, iterations, _) in &rows {
        println!("{iterations}");
    }
    if runs > 1 {
        println!();
        println!(
            "| scene{} | runs (ms a step, in order) | best ms (steps/s) | median ms (steps/s) | paper (GTX 745) |",
            quality.map_or(String::new(), |q| format!(" ({q:?})"))
        );
        println!("|---|---|---|---|---|");
        for (name, paper, _, ms) in rows {
            let best = ms.iter().copied().fold(f64::INFINITY, f64::min);
            let mid = median(&ms);
            let list: Vec<String> = ms.iter().map(|m| format!("{m:.0}")).collect();
            println!(
                "| {name} | {} | {best:.0} ({:.2}) | {mid:.0} ({:.2}) | {paper} frames/s |",
                list.join(", "),
                1e3 / best,
                1e3 / mid
            );
        }
    }
}

/// The 10 timed steps of a bench: the divergence and pressure iterations they took.
fn timed_steps(w: &mut World) -> (u32, u32) {
    let mut iterations = (0u32, 0u32);
    for _ in 0..10 {
        step::step(w);
        let st = w.resource::<StepStats>();
        iterations.0 += st.divergence_iterations;
        iterations.1 += st.pressure_iterations;
    }
    iterations
}

/// One Table 1 row: prints it, returns its ms a step and its iterations line.
fn table1_row(name: &str, paper: f64, quality: Option<Quality>) -> (f64, String) {
    let mut s = scene(name);
    if let Some(q) = quality {
        s.apply_quality(q);
    }
    let mut app = app(&s);
    // The library's stage stamps (what `fluid-morph run --timings` prints).
    bevy_fluid_morph::enable_stage_timings(app.world_mut());
    let w = app.world_mut();
    while w.resource::<SimulationClock>().time < 0.1 {
        step::step(w);
    }
    for _ in 0..5 {
        step::step(w);
    }
    w.resource_mut::<StageTimings>().reset();
    let sim0 = w.resource::<SimulationClock>().time;
    let t0 = Instant::now();
    let iterations = timed_steps(w);
    let ms = t0.elapsed().as_secs_f64() * 100.0;
    // Simulated seconds per wall second over the timed steps: what a larger time step
    // (`quality: Preview`'s CFL) buys, which ms per step does not show.
    let sim_rate = (w.resource::<SimulationClock>().time - sim0) / (10.0 * ms * 1e-3);
    let split: Vec<String> = w
        .resource::<StageTimings>()
        .shares_percent()
        .iter()
        .map(|p| format!("{p:.0} %"))
        .collect();
    println!(
        "| {name}{} | {} | {} | {} | {ms:.0} | {:.2} | {sim_rate:.3} | {paper} frames/s | {} |",
        quality.map_or(String::new(), |q| format!(" ({q:?})")),
        w.resource::<FluidParticles>().len(),
        w.resource::<SourceControlParticles>().0.position.len(),
        w.resource::<TargetControlParticles>().0.position.len(),
        1e3 / ms,
        split.join(" | ")
    );
    let line = format!(
        "{name}: {:.1} divergence and {:.1} pressure iterations per timed step",
        iterations.0 as f64 / 10.0,
        iterations.1 as f64 / 10.0
    );
    (ms, line)
}

/// Time spent between consecutive stamps of [`sys_stamp`], per system of the real step.
#[derive(Resource, Default)]
struct SysStamps {
    last: Option<Instant>,
    total: [f64; SYSTEMS.len()],
}

/// The step's systems in schedule order (the ones the `systems` bench times).
const SYSTEMS: [&str; 12] = [
    "update_neighbours",
    "compute_densities",
    "compute_dfsph_factors",
    "control_energy",
    "transfer_blend",
    "choose_time_step",
    "dfsph_divergence",
    "apply_viscosity",
    "dfsph_wall_contact",
    "advance_velocities",
    "dfsph_pressure",
    "advance_positions",
];

/// Stamp `K` runs after system `K - 1` of [`SYSTEMS`] and before system `K`.
fn sys_stamp<const K: usize>(mut s: ResMut<SysStamps>) {
    let now = Instant::now();
    if K > 0
        && let Some(prev) = s.last
    {
        s.total[K - 1] += (now - prev).as_secs_f64();
    }
    s.last = Some(now);
}

/// Times the heavy systems inside real steps of the named Table 1 scenes: a stamp system
/// between each two systems of the step (the executor is single-threaded and the systems
/// chained, so the time between two stamps is the system's), 10 steps after 0.1 s of
/// morph and 5 warm-up steps, ms per step. Each system sees the state the step gives it
/// (an earlier version ran each system alone 5 times on one state, which understated the
/// solves: the repeated pressure solve started from corrected velocities and stopped at
/// its minimum iterations).
fn systems(only: &[String]) {
    use bevy_fluid_morph::systems as fs;
    use bevy_fluid_morph::systems::control as cs;
    println!("| scene | system | ms per step |");
    println!("|---|---|---|");
    for name in only {
        let s = scene(name);
        let mut app = app(&s);
        {
            let w = app.world_mut();
            w.init_resource::<SysStamps>();
            let mut sched = w.resource_mut::<Schedules>();
            let step = sched.get_mut(FluidStep).unwrap();
            step.add_systems(sys_stamp::<0>.before(fs::update_neighbours));
            // Stamp `K` between two consecutive systems of the step.
            macro_rules! between {
                ($($k:literal: $a:path => $b:path),* $(,)?) => {
                    $(step.add_systems(sys_stamp::<$k>.after($a).before($b));)*
                };
            }
            between!(
                1: fs::update_neighbours => fs::compute_densities,
                2: fs::compute_densities => fs::compute_dfsph_factors,
                3: fs::compute_dfsph_factors => cs::control_energy,
                4: cs::control_energy => cs::transfer_blend,
                5: cs::transfer_blend => fs::choose_time_step,
                6: fs::choose_time_step => fs::dfsph_divergence,
                7: fs::dfsph_divergence => fs::apply_viscosity,
                8: fs::apply_viscosity => fs::dfsph_wall_contact,
                9: fs::dfsph_wall_contact => fs::advance_velocities,
                10: fs::advance_velocities => fs::dfsph_pressure,
                11: fs::dfsph_pressure => fs::advance_positions,
            );
            step.add_systems(sys_stamp::<12>.after(fs::advance_positions));
        }
        let w = app.world_mut();
        while w.resource::<SimulationClock>().time < 0.1 {
            step::step(w);
        }
        for _ in 0..5 {
            step::step(w);
        }
        *w.resource_mut::<SysStamps>() = SysStamps::default();
        let iterations = timed_steps(w);
        // The counters a pass's cost follows: pairs per particle and iterations.
        let nb = w.resource::<bevy_fluid_morph::resources::FluidNeighbours>();
        let n = nb.fluid.len().max(1) as f64;
        println!(
            "| {name} | counters | {:.1} fluid and {:.1} boundary pairs per particle, {:.1} divergence and {:.1} pressure iterations per step |",
            nb.fluid.pairs() as f64 / n,
            nb.boundary.pairs() as f64 / n,
            iterations.0 as f64 / 10.0,
            iterations.1 as f64 / 10.0
        );
        let st = w.resource::<SysStamps>();
        for (label, t) in SYSTEMS.iter().zip(st.total) {
            println!("| {name} | {label} | {:.1} |", t * 100.0);
        }
    }
}

fn correspondence() {
    println!(
        "| correspondence | mean travel (m) | max travel (m) | mean deformation (m) | max deformation (m) | fill ratio after 2.5 s | Chamfer (m) | leaked |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for (label, spec) in [
        (
            "eq. 4 clusters, lexicographic (paper)",
            CorrespondenceSpec::Clusters {
                order: SortOrder::Lexicographic,
            },
        ),
        (
            "eq. 4 clusters, Morton order",
            CorrespondenceSpec::Clusters {
                order: SortOrder::Morton,
            },
        ),
        (
            "transport (nearest with capacities + swaps)",
            CorrespondenceSpec::Transport,
        ),
    ] {
        let mut s = scene("fig6_bunny_to_star_quick");
        s.control.as_mut().unwrap().correspondence = Some(spec);
        let mut app = app(&s);
        let (mean, max, dmean, dmax) = {
            use bevy_fluid_morph::morph::correspond::centroid;
            let w = app.world();
            let st = w.resource::<bevy_fluid_morph::control::state::MorphState>();
            let src = &w.resource::<SourceControlParticles>().0.position;
            let (mean, max) = st.matching.travel(src);
            // Deformation: travel in the frame where both centroids coincide.
            let shift = centroid(&st.matching.target) - centroid(src);
            let d: Vec<f32> = src
                .iter()
                .zip(&st.matching.target)
                .map(|(s, t)| (*t - *s - shift).length())
                .collect();
            let dmean = d.iter().sum::<f32>() / d.len() as f32;
            (mean, max, dmean, d.iter().cloned().fold(0.0, f32::max))
        };
        let w = app.world_mut();
        while w.resource::<SimulationClock>().time < 2.5 {
            step::step(w);
        }
        let m = bevy_fluid_morph::run::measure(w).unwrap();
        println!(
            "| {label} | {mean:.4} | {max:.4} | {dmean:.4} | {dmax:.4} | {:.3} | {:.4} | {} |",
            m.fill_ratio, m.chamfer, m.leaked
        );
    }
}

/// See the module doc (`ablation`).
fn ablation(args: &[String]) {
    use bevy_fluid_morph::validation::ablation::{Variant, run_morph, with_gravity};
    let picked = |options: &[&str]| -> Vec<String> {
        let named: Vec<String> = options
            .iter()
            .filter(|o| args.iter().any(|a| a == *o))
            .map(|o| o.to_string())
            .collect();
        if named.is_empty() {
            options.iter().map(|o| o.to_string()).collect()
        } else {
            named
        }
    };
    let full_size = args.iter().any(|a| a == "gravity");
    #[cfg(feature = "pictures")]
    let mut panels = Vec::new();
    for fig in picked(&["fig7", "fig8"]) {
        let name = match (fig.as_str(), full_size) {
            ("fig7", false) => "fig7_transfer_quick",
            ("fig7", true) => "fig7_transfer",
            (_, false) => "fig8_constraint_quick",
            (_, true) => "fig8_constraint",
        };
        let gravities: Vec<f32> = if full_size {
            vec![0.0, 9.81]
        } else {
            picked(&["nogravity", "withgravity"])
                .iter()
                .map(|g| if g == "withgravity" { 9.81 } else { 0.0 })
                .collect()
        };
        for g in gravities {
            let base = with_gravity(&scene(name), g);
            let variants: &[Variant] = if full_size {
                &[Variant::Full]
            } else {
                &Variant::ALL
            };
            println!("\n{name}, gravity {g} m/s^2, 2.5 s");
            println!(
                "| variant | fill | leaked (end / worst) | Chamfer (mm) | detail (mJ/kg, mean / end) | vorticity (1/s, mean) | peak speed (m/s) | reached at (s) | guard | wall (s) |"
            );
            println!("|---|---|---|---|---|---|---|---|---|---|");
            #[cfg(feature = "pictures")]
            let mut points = Vec::new();
            for &v in variants {
                let s = v.scene(&base).expect("a control scene");
                let r = run_morph(&s, 2.5, 24.0).expect("a control scene");
                #[cfg(feature = "pictures")]
                points.push((
                    v.short().to_string(),
                    f64::from(r.end.chamfer) * 1e3,
                    f64::from(r.detail_mean) * 1e3,
                ));
                println!(
                    "| {} | {:.3} | {} / {} | {:.1} | {:.2} / {:.2} | {:.2} | {:.2} | {} | {} | {:.1} |",
                    v.label(),
                    r.end.fill_ratio,
                    r.end.leaked,
                    r.leaked_worst,
                    r.end.chamfer * 1e3,
                    r.detail_mean * 1e3,
                    r.end.detail_energy * 1e3,
                    r.vorticity_mean,
                    r.peak_speed,
                    r.reached_at.map_or("-".to_string(), |t| format!("{t:.2}")),
                    r.boundary_corrections,
                    r.wall_seconds
                );
            }
            #[cfg(feature = "pictures")]
            panels.push(bevy_fluid_morph::preview::plot::ScatterPanel {
                title: format!("{name}, g = {g}"),
                x_label: "Chamfer at 2.5 s (mm): shape error".into(),
                y_label: "detail (mJ/kg, mean over the run)".into(),
                points,
            });
        }
    }
    #[cfg(feature = "pictures")]
    write_ablation_plot(&panels, full_size);
}

/// Writes the ablation's detail-against-Chamfer plot.
#[cfg(feature = "pictures")]
fn write_ablation_plot(panels: &[bevy_fluid_morph::preview::plot::ScatterPanel], full: bool) {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("out/ablation");
    std::fs::create_dir_all(&dir).unwrap();
    let png = dir.join(if full {
        "gravity_detail_vs_chamfer.png"
    } else {
        "detail_vs_chamfer.png"
    });
    bevy_fluid_morph::preview::plot::write_scatter_png(&png, panels).unwrap();
    println!("\nwrote {}", png.display());
}

/// See the module doc (`iterations`).
fn iterations() {
    use bevy_fluid_morph::pressure::dfsph::SolverIteration;
    let dir = env!("CARGO_MANIFEST_DIR");
    let scenes = [
        "scenes/dam_break.fluid.ron",
        "scenes/hydrostatic.fluid.ron",
        "scenes/paper/fig6_bunny_to_star_quick.fluid.ron",
        "scenes/paper/fig7_transfer_quick.fluid.ron",
        "scenes/paper/fig8_constraint_quick.fluid.ron",
    ];
    let mut settings = vec![SolverIteration::Jacobi];
    settings.extend(
        [0.7, 0.8, 0.85, 0.9, 0.95]
            .map(|spectral_radius| SolverIteration::Chebyshev { spectral_radius }),
    );
    println!(
        "| scene | solver_iteration | steps | pressure iterations (mean / max) | divergence iterations | density error (mean %) | ms per step |"
    );
    println!("|---|---|---|---|---|---|---|");
    for path in scenes {
        let base = FluidScene::load(format!("{dir}/{path}"), &SimulationLimits::default())
            .unwrap_or_else(|e| panic!("{path}: {e}"))
            .into_scene();
        for &setting in &settings {
            let mut s = base.clone();
            s.performance.solver_iteration = setting;
            let mut app = app(&s);
            let w = app.world_mut();
            let (mut steps, mut pressure, mut most, mut divergence, mut error) =
                (0u32, 0u64, 0u32, 0u64, 0.0f64);
            let start = Instant::now();
            while w.resource::<SimulationClock>().time < 1.0 {
                step::step(w);
                let st = w.resource::<StepStats>();
                steps += 1;
                pressure += st.pressure_iterations as u64;
                most = most.max(st.pressure_iterations);
                divergence += st.divergence_iterations as u64;
                error += st.density_error_avg as f64;
            }
            let ms = start.elapsed().as_secs_f64() * 1e3 / steps as f64;
            let n = steps as f64;
            println!(
                "| {} | {setting:?} | {steps} | {:.2} / {most} | {:.2} | {:.4} | {ms:.1} |",
                path.rsplit('/').next().unwrap_or(path),
                pressure as f64 / n,
                divergence as f64 / n,
                error / n
            );
        }
    }
}

fn main() {
    println!("{}", cpu::describe());
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with('-'))
        .collect();
    let all = args.is_empty();
    if all || args.iter().any(|a| a == "table1") {
        let only: Vec<String> = args
            .iter()
            .filter(|a| a.starts_with("fig"))
            .cloned()
            .collect();
        let quality = Quality::ALL.into_iter().find(|q| {
            args.iter()
                .any(|a| a.eq_ignore_ascii_case(&format!("{q:?}")))
        });
        // `runs=N`: the table N times over, with each row's best and median.
        let runs = args
            .iter()
            .find_map(|a| a.strip_prefix("runs="))
            .map_or(1, |n| {
                n.parse::<usize>()
                    .ok()
                    .filter(|&n| n > 0)
                    .expect("`runs=N` takes a whole number of runs, 1 or more")
            });
        table1(&only, quality, runs);
    }
    if args.iter().any(|a| a == "systems") {
        let only: Vec<String> = args
            .iter()
            .filter(|a| a.starts_with("fig"))
            .cloned()
            .collect();
        systems(&only);
    }
    if args.iter().any(|a| a == "iterations") {
        iterations();
    }
    if args.iter().any(|a| a == "ablation" || a == "gravity") {
        ablation(&args);
    }
    if all || args.iter().any(|a| a == "correspondence") {
        correspondence();
    }
}
