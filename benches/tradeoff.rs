//! The speed/accuracy trade-off study.
//!
//! `cargo bench --bench tradeoff` sweeps the dials a user has, one family at a time around
//! the balanced setting (DFSPH at 0.05 % density error, CFL 0.4, cubic spline, column
//! resolution a/24), and measures each point against references that are not ours:
//!
//! - **dam break**: the Martin & Moyce (1952) surge front (worst relative error over the
//!   tabulated range, raw and with the release delay fitted), and the run's mean density
//!   error;
//! - **hydrostatic tank**: density error after settling, `dp/d depth` against `rho_0 g`, and
//!   the rms deviation of the layer pressures from `rho_0 g depth`;
//! - **morph** (`scenes/morph_quick.fluid.ron`, a ball becoming a torus): fill ratio of the
//!   target, leaked particles and the Chamfer distance to the target shape.
//!
//! Cost of each: milliseconds per step, wall seconds per simulated second, and the peak
//! heap per fluid particle (dam break; counted by a wrapping global allocator). The dials:
//! solver (WCSPH / DFSPH), particle spacing, DFSPH tolerance and iteration cap, CFL factor,
//! fixed time step (a 60 Hz frame cut into `n` substeps), kernel, DFSPH's divergence solve
//! (on, the default, or off: `solver: Dfsph(.., divergence_solve: false)`), and control
//! particle spacing (morph only). Output: `out/tradeoff/tradeoff.csv` and `tradeoff.png`
//! (Pareto plot: cost across, error up, one curve per solver), and a table on stdout. Arguments:
//! `--out DIR`, `--repeat N` (cost as the median of N runs of each case; the accuracy is
//! deterministic), and words that select cases whose label contains them (e.g. `cfl`).

use bevy::prelude::*;
use bevy_fluid_morph::kernel::KernelKind;
use bevy_fluid_morph::prelude::*;
use bevy_fluid_morph::preview::plot::{TradeoffPanel, TradeoffSeries, write_tradeoff_png};
use bevy_fluid_morph::scene::SolverSpec;
use bevy_fluid_morph::validation::{hydrostatic, martin_moyce};
use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

#[path = "common/counting_alloc.rs"]
mod counting_alloc;
#[path = "common/cpu.rs"]
mod cpu;
#[path = "common/step.rs"]
mod step;

#[global_allocator]
static ALLOC: counting_alloc::Counting = counting_alloc::Counting;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Solver {
    Wcsph,
    Dfsph,
}

/// One point of the sweep.
#[derive(Debug, Clone)]
struct Dials {
    label: String,
    solver: Solver,
    /// Column resolution: spacing `a / resolution` (a = 0.1 m); the tank uses
    /// `0.6 m / resolution`, the morph `0.24 m / resolution`.
    resolution: u32,
    /// DFSPH density tolerance (%); the divergence tolerance is twice it.
    tolerance: f32,
    max_iterations: u32,
    cfl: f32,
    /// Substeps of a 60 Hz frame at a fixed time step (`None`: adaptive CFL step).
    substeps: Option<u32>,
    kernel: KernelKind,
    /// DFSPH's divergence solve (the scene's `divergence_solve`).
    divergence_solve: bool,
    /// A `quality` shorthand applied last (sets solver and CFL).
    quality: Option<Quality>,
    /// Control particle spacing as a multiple of the fluid spacing.
    control_factor: f32,
    dam: bool,
    tank: bool,
    morph: bool,
}

impl Dials {
    fn base(label: &str) -> Self {
        Self {
            label: label.into(),
            solver: Solver::Dfsph,
            resolution: 24,
            tolerance: 0.05,
            max_iterations: 100,
            cfl: 0.4,
            substeps: None,
            kernel: KernelKind::CubicSpline,
            divergence_solve: true,
            quality: None,
            control_factor: 2.0,
            dam: true,
            tank: true,
            morph: false,
        }
    }

    fn solver_spec(&self) -> SolverSpec {
        match self.solver {
            Solver::Wcsph => SolverSpec::Wcsph {
                stiffness_exponent: 7.0,
                speed_of_sound: None,
            },
            Solver::Dfsph => SolverSpec::Dfsph {
                max_density_error: self.tolerance,
                max_divergence_error: 2.0 * self.tolerance,
                min_iterations: 2.min(self.max_iterations),
                max_iterations: self.max_iterations,
                divergence_solve: self.divergence_solve,
            },
        }
    }

    fn apply(&self, s: &mut FluidScene) {
        s.solver = Some(self.solver_spec());
        s.time.cfl = Some(self.cfl);
        if let Some(n) = self.substeps {
            let dt = 1.0 / (60.0 * n as f32);
            s.time.dt_min = dt;
            s.time.dt_max = dt;
        }
        s.fluid.kernel = self.kernel;
        let d = s.fluid.spacing;
        if let Some(c) = s.control.as_mut() {
            c.spacing = self.control_factor * d;
        }
        if let Some(q) = self.quality {
            s.apply_quality(q);
        }
        // The divergence solve is a dial of its own, also under a `quality` shorthand (the
        // scene then names the preset's solver with the dial's setting).
        let mut solver = s.solver_in_force();
        if let SolverSpec::Dfsph {
            divergence_solve, ..
        } = &mut solver
            && *divergence_solve != self.divergence_solve
        {
            *divergence_solve = self.divergence_solve;
            s.solver = Some(solver);
        }
    }

    /// The solver and CFL factor in force once the dials are applied to a scene (a
    /// `quality` shorthand's own, unless a dial overrides it), as the scene resolves them.
    fn in_force(&self) -> (SolverSpec, f32) {
        let mut s = martin_moyce::ColumnSetup {
            resolution: self.resolution,
            solver: self.solver_spec(),
            ..Default::default()
        }
        .scene();
        self.apply(&mut s);
        (s.solver_in_force(), s.cfl_in_force())
    }

    /// The name of the solver in force ([`Dials::in_force`]).
    fn solver_name(&self) -> &'static str {
        match self.in_force().0 {
            SolverSpec::Wcsph { .. } => "WCSPH",
            SolverSpec::Dfsph { .. } => "DFSPH",
        }
    }
}

fn cases() -> Vec<Dials> {
    let mut v = Vec::new();
    for q in Quality::ALL {
        let mut d = Dials::base(&format!("quality {q:?}"));
        d.quality = Some(q);
        d.morph = true;
        v.push(d);
    }
    let mut d = Dials::base("quality Preview, no divergence solve");
    d.quality = Some(Quality::Preview);
    d.divergence_solve = false;
    d.morph = true;
    v.push(d);
    for solver in [Solver::Dfsph, Solver::Wcsph] {
        for res in [12, 16, 24, 32] {
            let mut d = Dials::base("");
            d.solver = solver;
            d.resolution = res;
            d.label = format!("{} spacing a/{res}", d.solver_name());
            d.morph = matches!(res, 16 | 24);
            v.push(d);
        }
    }
    for tol in [1.0, 0.3, 0.1, 0.01] {
        let mut d = Dials::base(&format!("DFSPH tolerance {tol} %"));
        d.tolerance = tol;
        d.morph = tol == 1.0;
        v.push(d);
    }
    for cap in [2, 5] {
        let mut d = Dials::base(&format!("DFSPH tolerance 0.01 %, iteration cap {cap}"));
        d.tolerance = 0.01;
        d.max_iterations = cap;
        v.push(d);
    }
    for cfl in [0.2, 0.6, 0.8] {
        let mut d = Dials::base(&format!("DFSPH cfl {cfl}"));
        d.cfl = cfl;
        d.morph = cfl == 0.8;
        v.push(d);
    }
    for cfl in [0.2, 0.6] {
        let mut d = Dials::base(&format!("WCSPH cfl {cfl}"));
        d.solver = Solver::Wcsph;
        d.cfl = cfl;
        v.push(d);
    }
    for n in [4, 8, 16] {
        let mut d = Dials::base(&format!("DFSPH fixed dt 1/60 s / {n} substeps"));
        d.substeps = Some(n);
        v.push(d);
    }
    for solver in [Solver::Dfsph, Solver::Wcsph] {
        let mut d = Dials::base("");
        d.solver = solver;
        d.kernel = KernelKind::WendlandC2;
        d.label = format!("{} Wendland C2 kernel", d.solver_name());
        v.push(d);
    }
    // The divergence solve off, at the balanced CFL and at `quality: Preview`'s 0.8, where a
    // longer step leans on it more.
    for cfl in [0.4, 0.8] {
        let mut d = Dials::base(&format!("DFSPH no divergence solve, cfl {cfl}"));
        d.divergence_solve = false;
        d.cfl = cfl;
        d.morph = true;
        v.push(d);
    }
    for f in [1.5, 3.0] {
        let mut d = Dials::base(&format!("DFSPH control spacing {f} d"));
        d.control_factor = f;
        d.dam = false;
        d.tank = false;
        d.morph = true;
        v.push(d);
    }
    v
}

#[derive(Default, Clone)]
struct Cost {
    particles: usize,
    steps: u64,
    ms_per_step: f64,
    wall_per_sim: f64,
}

#[derive(Default, Clone)]
struct Measured {
    dam: Option<(Cost, f64, f64, f64, f64)>, // cost, front fitted, front raw, density error, B/particle
    tank: Option<(Cost, hydrostatic::Settled)>,
    morph: Option<(Cost, f32, usize, f32)>, // cost, fill, leaked, chamfer
}

fn dam(d: &Dials) -> (Cost, f64, f64, f64, f64) {
    let setup = martin_moyce::ColumnSetup {
        resolution: d.resolution,
        solver: d.solver_spec(),
        ..Default::default()
    };
    let mut s = setup.scene();
    d.apply(&mut s);
    let base = counting_alloc::reset_peak();
    let mut err = 0.0;
    let mut dt = 0.0;
    let t0 = Instant::now();
    let r = martin_moyce::run_scene(&setup, &s, |w| {
        let st = w.resource::<StepStats>();
        err += st.density_error_avg as f64;
        dt += st.dt as f64;
    });
    let wall = t0.elapsed().as_secs_f64();
    let peak = counting_alloc::peak_since(base);
    let cost = Cost {
        particles: r.particles,
        steps: r.steps,
        ms_per_step: 1e3 * wall / r.steps as f64,
        wall_per_sim: wall / dt,
    };
    (
        cost,
        r.worst_fitted(),
        r.worst(),
        err / r.steps as f64,
        peak as f64 / r.particles as f64,
    )
}

fn tank(d: &Dials) -> (Cost, hydrostatic::Settled) {
    let setup = hydrostatic::TankSetup {
        spacing: 0.6 / d.resolution as f32,
        solver: d.solver_spec(),
        ..Default::default()
    };
    let mut s = setup.scene();
    d.apply(&mut s);
    let t0 = Instant::now();
    let r = hydrostatic::settle(&setup, &s, |_| {});
    let wall = t0.elapsed().as_secs_f64();
    let sim = setup.settle_time + setup.average_time;
    (
        Cost {
            particles: r.particles,
            steps: r.steps,
            ms_per_step: 1e3 * wall / r.steps as f64,
            wall_per_sim: wall / sim,
        },
        r,
    )
}

fn morph(d: &Dials) -> (Cost, f32, usize, f32) {
    let path = format!(
        "{}/scenes/morph_quick.fluid.ron",
        env!("CARGO_MANIFEST_DIR")
    );
    let mut text = std::fs::read_to_string(&path).unwrap();
    // The spacing dial: a/24 is the scene's own 0.01 m.
    text = text.replace(
        "spacing: 0.01,",
        &format!("spacing: {},", 0.24 / d.resolution as f32),
    );
    let mut s = FluidScene::from_ron_str(&text, &path, &SimulationLimits::default())
        .unwrap()
        .into_scene();
    d.apply(&mut s);
    let sim = SimulationResources::from_scene(&s, &SimulationLimits::default()).unwrap();
    let n = sim.fluid.len();
    let mut app = bevy_fluid_morph::headless_app(sim);
    let w = app.world_mut();
    let t_end = s.time.duration as f64;
    w.resource_mut::<SimulationClock>().stop_at = Some(t_end);
    let t0 = Instant::now();
    while w.resource::<SimulationClock>().time < t_end - 1e-9 {
        step::step(w);
    }
    let wall = t0.elapsed().as_secs_f64();
    let steps = w.resource::<SimulationClock>().steps;
    let m = bevy_fluid_morph::run::measure(w).unwrap();
    (
        Cost {
            particles: n,
            steps,
            ms_per_step: 1e3 * wall / steps as f64,
            wall_per_sim: wall / t_end,
        },
        m.fill_ratio,
        m.leaked,
        m.chamfer,
    )
}

/// The run with the median wall time per simulated second.
fn median_cost(costs: impl Iterator<Item = Cost>) -> Cost {
    let mut v: Vec<Cost> = costs.collect();
    v.sort_by(|a, b| a.wall_per_sim.total_cmp(&b.wall_per_sim));
    v.swap_remove(v.len() / 2)
}

fn opt<T>(v: Option<T>, f: impl Fn(T) -> String) -> String {
    v.map_or(String::new(), f)
}

fn main() {
    println!("{}", cpu::describe());
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut out = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/out/tradeoff"));
    let mut words = Vec::new();
    let mut repeat = 1usize;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        if a == "--out" {
            out = it.next().expect("--out needs a folder").into();
        } else if a == "--repeat" {
            repeat = it
                .next()
                .and_then(|n| n.parse().ok())
                .filter(|&n: &usize| n >= 1)
                .expect("--repeat needs a count of at least 1");
        } else if !a.starts_with('-') {
            words.push(a.to_lowercase());
        }
    }
    let cases: Vec<Dials> = cases()
        .into_iter()
        .filter(|c| words.is_empty() || words.iter().any(|w| c.label.to_lowercase().contains(w)))
        .collect();
    std::fs::create_dir_all(&out).unwrap();
    let mut csv = String::from(
        "case,solver,resolution,tolerance_percent,max_iterations,cfl,substeps,kernel,divergence_solve,control_spacing_factor,\
         dam_particles,dam_steps,dam_ms_per_step,dam_wall_per_sim,dam_heap_bytes_per_particle,\
         front_error_fitted,front_error_raw,dam_density_error_percent,\
         tank_particles,tank_steps,tank_ms_per_step,tank_wall_per_sim,tank_density_error_percent,\
         tank_pressure_slope_ratio,tank_pressure_rms,\
         morph_particles,morph_steps,morph_ms_per_step,morph_wall_per_sim,morph_fill_ratio,morph_leaked,morph_chamfer\n",
    );
    println!(
        "| case | dam ms/step | dam wall s / sim s | B/particle | front error (fitted) | front error (raw) | dam density error % | tank wall s / sim s | tank density error % | dp/ddepth / rho g | morph wall s / sim s | fill | leaked | Chamfer (m) |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let mut results: Vec<(Dials, Measured)> = Vec::new();
    for c in cases {
        // Accuracy is deterministic; the cost is the median over `repeat` runs.
        let runs: Vec<Measured> = (0..repeat)
            .map(|_| Measured {
                dam: c.dam.then(|| dam(&c)),
                tank: c.tank.then(|| tank(&c)),
                morph: c.morph.then(|| morph(&c)),
            })
            .collect();
        let mut m = runs[0].clone();
        if let Some(d) = m.dam.as_mut() {
            d.0 = median_cost(runs.iter().map(|r| r.dam.as_ref().unwrap().0.clone()));
        }
        if let Some(t) = m.tank.as_mut() {
            t.0 = median_cost(runs.iter().map(|r| r.tank.as_ref().unwrap().0.clone()));
        }
        if let Some(t) = m.morph.as_mut() {
            t.0 = median_cost(runs.iter().map(|r| r.morph.as_ref().unwrap().0.clone()));
        }
        println!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            c.label,
            opt(m.dam.as_ref(), |d| format!("{:.2}", d.0.ms_per_step)),
            opt(m.dam.as_ref(), |d| format!("{:.1}", d.0.wall_per_sim)),
            opt(m.dam.as_ref(), |d| format!("{:.0}", d.4)),
            opt(m.dam.as_ref(), |d| format!("{:.1} %", 100.0 * d.1)),
            opt(m.dam.as_ref(), |d| format!("{:.1} %", 100.0 * d.2)),
            opt(m.dam.as_ref(), |d| format!("{:.3}", d.3)),
            opt(m.tank.as_ref(), |t| format!("{:.1}", t.0.wall_per_sim)),
            opt(m.tank.as_ref(), |t| format!("{:.3}", t.1.density_error)),
            opt(m.tank.as_ref(), |t| {
                if t.1.pressure_slope_ratio.is_finite() {
                    format!("{:.2}", t.1.pressure_slope_ratio)
                } else {
                    "n/a (too few layers)".into()
                }
            }),
            opt(m.morph.as_ref(), |t| format!("{:.1}", t.0.wall_per_sim)),
            opt(m.morph.as_ref(), |t| format!("{:.3}", t.1)),
            opt(m.morph.as_ref(), |t| t.2.to_string()),
            opt(m.morph.as_ref(), |t| format!("{:.4}", t.3)),
        );
        let cost = |c: &Cost| {
            format!(
                "{},{},{:.4},{:.4}",
                c.particles, c.steps, c.ms_per_step, c.wall_per_sim
            )
        };
        // The settings in force (a `quality` row's own tolerance, cap and CFL); WCSPH has
        // no divergence solve (empty).
        let (solver, cfl) = c.in_force();
        let (tolerance, max_iterations, divergence) = match solver {
            SolverSpec::Dfsph {
                max_density_error,
                max_iterations,
                divergence_solve,
                ..
            } => (max_density_error, max_iterations, Some(divergence_solve)),
            SolverSpec::Wcsph { .. } => (c.tolerance, c.max_iterations, None),
        };
        let _ = writeln!(
            csv,
            "\"{}\",{},{},{},{},{},{},{:?},{},{},{},{},{}",
            c.label,
            c.solver_name(),
            c.resolution,
            tolerance,
            max_iterations,
            cfl,
            opt(c.substeps, |n| n.to_string()),
            c.kernel,
            opt(divergence, |d| d.to_string()),
            c.control_factor,
            m.dam.as_ref().map_or(",,,,,,,".into(), |d| format!(
                "{},{:.1},{:.5},{:.5},{:.5}",
                cost(&d.0),
                d.4,
                d.1,
                d.2,
                d.3
            )),
            m.tank.as_ref().map_or(",,,,,,".into(), |t| format!(
                "{},{:.5},{:.4},{:.4}",
                cost(&t.0),
                t.1.density_error,
                t.1.pressure_slope_ratio,
                t.1.pressure_rms_error
            )),
            m.morph.as_ref().map_or(",,,,,,".into(), |t| format!(
                "{},{:.4},{},{:.5}",
                cost(&t.0),
                t.1,
                t.2,
                t.3
            )),
        );
        results.push((c, m));
    }
    let csv_path = out.join("tradeoff.csv");
    std::fs::write(&csv_path, csv).unwrap();
    // Pareto plot: one panel per reference, one series per solver.
    let series = |pick: &dyn Fn(&Measured) -> Option<(f64, f64)>| -> Vec<TradeoffSeries> {
        [("WCSPH", (220, 60, 30)), ("DFSPH", (30, 90, 200))]
            .into_iter()
            .map(|(name, colour)| TradeoffSeries {
                name: name.into(),
                colour,
                points: results
                    .iter()
                    .filter(|(c, _)| c.solver_name() == name)
                    .filter_map(|(_, m)| pick(m))
                    .collect(),
            })
            .collect()
    };
    // The three presets named on every panel.
    let labels = |pick: &dyn Fn(&Measured) -> Option<(f64, f64)>| -> Vec<(String, f64, f64)> {
        results
            .iter()
            .filter_map(|(c, m)| {
                let q = c.quality?;
                pick(m).map(|(x, y)| (format!("{q:?}"), x, y))
            })
            .collect()
    };
    let dam_point = |m: &Measured| m.dam.as_ref().map(|d| (d.0.wall_per_sim, d.1));
    let tank_point = |m: &Measured| {
        m.tank
            .as_ref()
            .map(|t| (t.0.wall_per_sim, t.1.density_error as f64))
    };
    let morph_point = |m: &Measured| m.morph.as_ref().map(|t| (t.0.wall_per_sim, t.3 as f64));
    let panels = vec![
        TradeoffPanel {
            title: "dam break vs Martin & Moyce".into(),
            cost_label: "wall s per simulated s".into(),
            error_label: "worst front error (fitted delay)".into(),
            series: series(&dam_point),
            labels: labels(&dam_point),
        },
        TradeoffPanel {
            title: "hydrostatic tank".into(),
            cost_label: "wall s per simulated s".into(),
            error_label: "density error (%)".into(),
            series: series(&tank_point),
            labels: labels(&tank_point),
        },
        TradeoffPanel {
            title: "morph: ball to torus".into(),
            cost_label: "wall s per simulated s".into(),
            error_label: "Chamfer distance to target (m)".into(),
            series: series(&morph_point),
            labels: labels(&morph_point),
        },
    ];
    let png = out.join("tradeoff.png");
    write_tradeoff_png(&png, &panels).unwrap();
    println!("\nwrote {} and {}", csv_path.display(), png.display());
}
